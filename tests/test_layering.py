"""One-way layering: the core of taskctl imports nothing of ``tasks``, ``robots`` or ``estimators``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
UPPER = ("tasks", "robots", "estimators")
#: The application layer (and the CLI) of taskctl, which may reach up.
APPLICATION = ("taskctl.teleop", "taskctl.cli")

#: Imports every core module with the upper packages made unimportable; prints what failed.
PROBE = """
import importlib, pathlib, sys

class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {upper!r}:
            raise ImportError(f"blocked: the core imported {{name}}")
        return None

sys.meta_path.insert(0, Blocker())
files = sorted(pathlib.Path("taskctl").rglob("*.py"))  # (from the files: walking packages imports them)
modules = [".".join(f.with_suffix("").parts).removesuffix(".__init__") for f in files]
core = [m for m in modules if not m.startswith({application!r})]
failed = []
for name in core:
    try:
        importlib.import_module(name)
    except ImportError as exc:
        failed.append(f"{{name}}: {{exc}}")
print(len(core))
print("\\n".join(failed))
"""


def test_the_core_imports_nothing_of_the_layers_above() -> None:
    code = PROBE.format(upper=UPPER, application=APPLICATION)
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300, check=True
    )
    count, *failed = result.stdout.strip().split("\n")
    assert int(count) >= 25  # model, task, stack, solution, hqp*, backends, solvers, controller, geometry…
    assert not [line for line in failed if line], "\n".join(failed)


def test_the_probe_catches_a_module_that_reaches_up() -> None:
    # the blocker itself works: importing tasks under it fails
    code = PROBE.format(upper=UPPER, application=APPLICATION) + "\nimport tasks\n"
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert result.returncode != 0 and "blocked: the core imported tasks" in result.stderr
