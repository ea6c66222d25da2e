"""Stack construction (taskctl.stack): levels, weights, damping per level, validation."""

from __future__ import annotations

import numpy as np
import pytest

from taskctl import Rows, Stack, Task


class Constant(Task):
    """A task with fixed equality rows."""

    def rows(self, state: object) -> Rows:
        return Rows.equality(np.eye(2), np.zeros(2))


def test_damping_values_are_given_to_every_level_or_one_per_level() -> None:
    stack = Stack(
        [[Constant(name="a")], [Constant(name="b")]],
        damping=1e-5,
        singular_damping=[0.0, 2e-4],
        singular_threshold=[0.01, 0.05],
    )
    assert [lvl.damping for lvl in stack.levels] == [1e-5, 1e-5]
    assert [lvl.singular_damping for lvl in stack.levels] == [0.0, 2e-4]
    assert [lvl.singular_threshold for lvl in stack.levels] == [0.01, 0.05]
    assert isinstance(stack.levels[0].tasks, tuple)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"damping": -1.0}, "damping must be finite and non-negative"),
        ({"singular_damping": np.nan}, "singular_damping must be finite and non-negative"),
        ({"singular_threshold": 0.0}, "singular_threshold must be finite and positive"),
        ({"damping": [1e-6]}, "1 damping values for 2 levels"),
    ],
)
def test_bad_damping_is_refused_with_its_name(options: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Stack([[Constant(name="a")], [Constant(name="b")]], **options)
