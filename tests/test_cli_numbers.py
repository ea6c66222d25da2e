"""Options that take lists of numbers (``taskctl.cli.numbers``): negative values as written, for each one."""

from __future__ import annotations

import argparse
import importlib
import json
from pathlib import Path

import numpy as np
import pytest

from taskctl.cli import BENCH, COMMANDS, Parser, build_parser, main, numbers

Q0 = "-0.2,-0.3,0,1.5,-0.4,1.85,0.5"


def _commands() -> list[tuple[str, ...]]:
    return [(name,) for name in COMMANDS] + [("bench", name) for name in BENCH]


def _list_options() -> list[tuple[tuple[str, ...], argparse.Action, list[str]]]:
    """Every option of every subcommand typed ``numbers``, with the words its required arguments need."""
    found = []
    for command in _commands():
        table = COMMANDS if len(command) == 1 else BENCH
        parser = Parser()
        importlib.import_module(table[command[-1]][0]).add_arguments(parser)
        filler: list[str] = []
        for action in parser._actions:  # noqa: SLF001 - argparse lists its actions only here
            value = str(action.choices[0]) if action.choices else "x"
            if not action.option_strings:
                filler.append(value)
            elif action.required:
                filler += [action.option_strings[0], value]
        found += [(command, a, filler) for a in parser._actions if a.type is numbers]  # noqa: SLF001
    return found


LIST_OPTIONS = _list_options()


def test_the_list_options_are_found() -> None:
    names = {(command, action.option_strings[-1]) for command, action, _ in LIST_OPTIONS}
    assert {(("track",), "--q0"), (("teleop",), "--q0")} <= names


@pytest.mark.parametrize(
    ("command", "action", "filler"),
    LIST_OPTIONS,
    ids=[" ".join((*c, a.option_strings[-1])) for c, a, _ in LIST_OPTIONS],
)
@pytest.mark.parametrize(
    ("word", "expected"),
    [
        (Q0, (-0.2, -0.3, 0.0, 1.5, -0.4, 1.85, 0.5)),
        ("-1", (-1.0,)),
        ("-.5,2e-1,-3E2", (-0.5, 0.2, -300.0)),
        ("-0.2, -0.3 0.4", (-0.2, -0.3, 0.4)),
        ("0.2,-0.3", (0.2, -0.3)),
    ],
)
def test_negative_values_are_taken_as_written(
    command: tuple[str, ...],
    action: argparse.Action,
    filler: list[str],
    word: str,
    expected: tuple[float, ...],
) -> None:
    for form in ([action.option_strings[-1], word], [f"{action.option_strings[-1]}={word}"]):
        argv = [*command, *filler, *form]
        assert getattr(build_parser(argv).parse_args(argv), action.dest) == pytest.approx(expected)


@pytest.mark.parametrize("word", ["a,b", "1,,x", "nan", "1,inf", "", " , "])
def test_malformed_lists_are_refused(word: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError):
        numbers(word)


def test_an_unknown_negative_looking_option_is_still_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["track", "r.csv", "--out", "x", "--json", "y", "-z"]
    with pytest.raises(SystemExit):
        build_parser(argv).parse_args(argv)
    assert "unrecognized arguments: -z" in capsys.readouterr().err


@pytest.mark.slow
def test_track_from_the_issues_negative_q0(tmp_path: Path) -> None:
    from robots import baxter
    from taskctl.geometry import matrix_to_quat

    model = baxter.load()
    q0 = np.array(numbers(Q0))
    model.update(q0)
    pose = model.frame_pose("left_gripper")
    rows = [[t, *pose.translation, *matrix_to_quat(pose.rotation)] for t in (0.0, 0.2)]
    ref = tmp_path / "ref.csv"
    np.savetxt(ref, rows, delimiter=",", header="t,x,y,z,qw,qx,qy,qz", comments="", fmt="%.12g")
    out, summary = tmp_path / "log.csv", tmp_path / "summary.json"
    argv = ["track", str(ref), "--q0", Q0, "--kinematic", "--out", str(out), "--json", str(summary)]
    assert main(argv) == 0
    assert json.loads(summary.read_text())["pos_err_max_m"] < 1e-4  # held at its start pose
