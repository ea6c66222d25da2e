"""Stack construction (taskctl.stack): levels, weights, damping per level, validation."""

from __future__ import annotations

import numpy as np
import pytest

import robots.baxter as baxter
from taskctl import Rows, Stack, Task
from taskctl.task import State, TaskError
from tasks import FramePose, JointPositionLimits, JointVelocityLimits, MinJointVelocity, Posture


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


def test_crossed_or_nan_hard_limits_are_an_error_not_resolved() -> None:
    model = baxter.load("left")
    q = model.q_min - 0.2  # every joint below its limit: the position limit asks for +v_max at least…
    model.update(q)
    state = State(model, q, np.zeros(7), 0.01)
    stack = Stack([[MinJointVelocity()]], limits=[JointPositionLimits(), JointVelocityLimits(scale=0.5)])
    with pytest.raises(TaskError, match=r"cross at joint indices \[0, 1, 2, 3, 4, 5, 6\]"):
        stack.bounds(state)  # …which the halved velocity limit forbids: no velocity meets both
    lower, upper = Stack([[MinJointVelocity()]], limits=[JointPositionLimits()]).bounds(state)
    assert (lower <= upper).all()


def test_check_names_the_task_of_an_unknown_frame() -> None:
    model = baxter.load("left")
    with pytest.raises(ValueError, match=r"FramePose\[left_hand_typo\]: unknown frame 'left_hand_typo'"):
        Stack([[FramePose("left_hand_typo")]], model=model)
    with pytest.raises(ValueError, match="Posture: q_pref has 3 entries, the model 7 joints"):
        Stack([[FramePose("left_gripper")], [Posture([0.0] * 3)]]).check(model)
