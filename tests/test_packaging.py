"""The built wheel installed (not editable) into a fresh virtual environment: every import root and the
package data are in it, and its dependencies are enough for the CLI commands a new user runs first."""

from __future__ import annotations

import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*command: str | Path, cwd: Path, env: dict[str, str] | None = None) -> str:
    done = subprocess.run(
        [str(c) for c in command], cwd=cwd, env=env, capture_output=True, text=True, timeout=1800
    )
    assert done.returncode == 0, f"{' '.join(map(str, command))} failed:\n{done.stdout}\n{done.stderr}"
    return done.stdout


@pytest.mark.slow
def test_the_wheel_installed_in_a_fresh_venv_runs_the_cli(tmp_path: Path) -> None:
    wheels = tmp_path / "wheels"
    _run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", wheels, ROOT, cwd=tmp_path)
    (wheel,) = wheels.glob("taskctl-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    required_files = ("robots/baxter/baxter.xml", "taskctl/cli/__init__.py", "taskctl/cli/solvers.py")
    for required in (*required_files, "tasks/standard.py", "estimators/cli.py"):
        assert required in names, f"{required} is not in {wheel.name}"
    assert any(n.startswith("benchmarks/") for n in names)

    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    python = env_dir / "bin" / "python"
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    clean["MUJOCO_GL"] = "egl"  # (with PYTHONPATH on this checkout pip would take taskctl as installed)
    _run(python, "-m", "pip", "install", "-q", wheel, cwd=tmp_path, env=clean)  # (pip's cache: quick reruns)
    taskctl = env_dir / "bin" / "taskctl"
    where = _run(
        python,
        "-c",
        "import taskctl, robots; print(taskctl.__file__, robots.__file__)",
        cwd=tmp_path,
        env=clean,
    )
    assert str(env_dir) in where and str(ROOT) not in where  # the installed copy, not this checkout
    assert "hqp" in _run(taskctl, "solvers", cwd=tmp_path, env=clean)
    demo = _run(taskctl, "demo", "--kinematic", "--out", tmp_path / "demo", cwd=tmp_path, env=clean)
    assert "position error" in demo and (tmp_path / "demo" / "summary.json").is_file()
    tick = _run(taskctl, "bench", "tick", "--iterations", "50", "--warmup", "10", cwd=tmp_path, env=clean)
    assert "mink" in tick
