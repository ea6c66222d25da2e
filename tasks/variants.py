"""The four 2020 iCAT variants on any stack: first/second-order tracking × minimum velocity / posture.

A variant resolves the stack's own levels with :class:`~taskctl.solvers.icat.ICAT` and changes two things,
using the task classes' own laws (nothing is re-implemented here):

- **tracking order** (``ik1`` / ``ik2``): every pose-tracking task of the stack (a ``tasks.FrameTarget``) is
  resolved with the ``FramePose`` (first-order CLIK) or ``FramePoseSecondOrder`` (the 2020 "IK2" law) of the
  same frame and mask. A task that already has the requested law is used as it is; otherwise a twin with the
  2020 gains (K = 10 /s; Kp = 100 /s², Kv = 20 /s) reads the original task's target at every tick, so whoever
  sets targets on the stack drives the variant.
- **optimization** (``minvel`` / ``posture``): in the last level only the ``MinJointVelocity`` or the
  ``Posture`` tasks are kept (weight 1); the posture law pulls toward the preferred configuration (the 2020
  sign, B9, is fixed in ``tasks.Posture``).

The variants are stack recipes defined by those task laws, so they live here, above the core: importing
``tasks`` registers them in the core's solver registry (:func:`taskctl.solvers.registry.register`), which
itself imports nothing of ``tasks``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

from taskctl.solvers.icat import ICAT, LevelTasks
from taskctl.solvers.registry import register
from taskctl.stack import Stack
from taskctl.task import Rows, State, Task
from tasks.optimization import MinJointVelocity, Posture
from tasks.tracking import FramePose, FramePoseSecondOrder, FrameTarget

TRACKING_LAWS: dict[str, type[FrameTarget]] = {"ik1": FramePose, "ik2": FramePoseSecondOrder}
OPTIMIZATIONS: dict[str, type[Task]] = {"minvel": MinJointVelocity, "posture": Posture}


@dataclass
class SameTarget(Task):
    """A tracking law following another task's target: before each ``rows`` it copies the source's target
    pose, twist and acceleration into ``law``."""

    law: FrameTarget
    source: FrameTarget

    def rows(self, state: State) -> Rows:
        """The law's rows for the source's current target."""
        law, source = self.law, self.source
        law.target, law.twist, law.accel = source.target, source.twist, source.accel
        return self.law.rows(state)

    def reset(self) -> None:
        """Reset the law's history."""
        self.law.reset()


def with_law(task: Task, law: type[FrameTarget]) -> Task:
    """``task`` itself if it is not a pose task or already has ``law``; else a :class:`SameTarget` twin."""
    if not isinstance(task, FrameTarget) or type(task) is law:
        return task
    return SameTarget(law(task.frame, task.mask), task, name=task.name)


def variant_levels(stack: Stack, tracking: str, optimization: str) -> list[LevelTasks]:
    """The stack's levels with the tracking law and the last level's optimization of a variant.

    Raises:
        ValueError: for an unknown tracking/optimization word, or when the last level has no task of the
            requested optimization.
    """
    if tracking not in TRACKING_LAWS or optimization not in OPTIMIZATIONS:
        raise ValueError(
            f"unknown variant {tracking!r}/{optimization!r}; tracking in {sorted(TRACKING_LAWS)}, "
            f"optimization in {sorted(OPTIMIZATIONS)}"
        )
    law, kind = TRACKING_LAWS[tracking], OPTIMIZATIONS[optimization]
    levels = [[(with_law(task, law), weight) for task, weight in level.tasks] for level in stack.levels]
    kept = [(task, 1.0) for task, _ in levels[-1] if isinstance(task, kind)]
    if not kept:
        raise ValueError(f"the last level of {stack!r} has no {kind.__name__} task ({optimization} variant)")
    return [*levels[:-1], kept]


def icat_variant(stack: Stack, tracking: str, optimization: str, **options: Any) -> ICAT:
    """The iCAT solver ``icat-<tracking>-<optimization>`` on ``stack`` (options: ``regularization``)."""
    levels = variant_levels(stack, tracking, optimization)
    return ICAT(stack, levels=levels, name=f"icat-{tracking}-{optimization}", **options)


def _register() -> None:
    """Register the four variants ``icat-<ik1|ik2>-<minvel|posture>`` in the solver registry."""
    for tracking, order in (("ik1", "first"), ("ik2", "second")):
        for optimization, kind in (("minvel", "minimum joint velocity"), ("posture", "preferred posture")):
            register(
                f"icat-{tracking}-{optimization}",
                f"iCAT, {order}-order tracking, {kind} optimization",
                partial(icat_variant, tracking=tracking, optimization=optimization),
            )


_register()
