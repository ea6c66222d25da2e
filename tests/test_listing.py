"""``taskctl solvers``: one line per registered solver."""

from __future__ import annotations

import pytest

from taskctl.cli import main
from taskctl.solvers import describe


def test_lists_every_solver_with_its_description(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solvers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(describe())
    for line, (name, description) in zip(lines, describe().items(), strict=True):
        assert line.split()[0] == name and line.endswith(description)


def test_names_only(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solvers", "--names"]) == 0
    assert capsys.readouterr().out.splitlines() == list(describe())
