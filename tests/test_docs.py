"""The API reference: ``mkdocs build`` of mkdocs.yml renders every page with the documented modules."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_mkdocs_builds_the_api_reference(tmp_path: Path) -> None:
    pytest.importorskip("mkdocstrings", reason="the docs extra is not installed (pip install taskctl[docs])")
    if shutil.which("mkdocs", path=str(Path(sys.executable).parent)) is None:
        pytest.skip("mkdocs is not installed beside this Python")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [
        sys.executable,
        "-m",
        "mkdocs",
        "build",
        "-f",
        str(ROOT / "mkdocs.yml"),
        "-d",
        str(tmp_path / "site"),
    ]
    subprocess.run(command, cwd=ROOT, env=env, check=True, capture_output=True, timeout=300)
    robots = (tmp_path / "site" / "api" / "robots" / "index.html").read_text()
    assert "from_urdf" in robots and "from_mjcf" in robots
    tasks = (tmp_path / "site" / "api" / "tasks" / "index.html").read_text()
    for name in (
        "RelativeFramePose",
        "LookAt",
        "CenterOfMass",
        "JointFreeze",
        "LinearEquality",
        "FramePosition",
    ):
        assert name in tasks
