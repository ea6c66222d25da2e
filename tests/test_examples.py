"""The examples/ scripts, each run (shortened where it can be) and its outcome checked."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (dataclasses look their module up there)
    spec.loader.exec_module(module)
    return module


def _needs_robot_files(load):  # noqa: ANN001, ANN202
    try:
        return load()
    except FileNotFoundError as error:
        pytest.skip(str(error))


def test_custom_task_keeps_the_gripper_on_the_plane() -> None:
    result = _load("custom_task").main(seconds=2.5)
    assert result["lowest"] >= result["plane"] - 1e-4 and result["failures"] == 0


def test_custom_limit_caps_the_wrist_and_still_reaches() -> None:
    result = _load("custom_limit").main()
    assert result["fastest"] <= 0.2 + 1e-9 and result["error"] < 1e-3 and result["failures"] == 0


def test_own_robot_from_urdf_reaches_its_target() -> None:
    module = _load("own_robot")
    result = _needs_robot_files(lambda: module.main(seconds=1.5))
    assert result["error"] < 1e-4 and result["failures"] == 0


def test_own_loop_tracks_on_the_ur5e() -> None:
    module = _load("own_loop")
    result = _needs_robot_files(lambda: module.main(seconds=1.0))
    assert result["worst"] < 3e-3
