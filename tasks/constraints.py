"""Constraints on the joints themselves: frozen joints and linear equalities between joint positions.

Both are equality tasks: put them at the top level to make them hold before anything else.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from taskctl.model import RobotModel
from taskctl.task import Rows, State, Task
from tasks._arrays import frozen


@dataclass(eq=False)
class JointFreeze(Task):
    """Hold the named joints still: ``qdot_i = 0`` for each (one row per joint) [rad/s].

    Attributes:
        joints: joint names of the robot model.
    """

    joints: Sequence[str]

    def __post_init__(self) -> None:
        super().__post_init__()
        self.joints = tuple(self.joints)
        if not self.joints or len(set(self.joints)) != len(self.joints):
            raise ValueError(f"{self.name}: give distinct joint names, got {list(self.joints)}")
        self._cache: tuple[tuple[str, ...], np.ndarray, np.ndarray] | None = None

    def check(self, model: RobotModel) -> None:
        """``ValueError`` naming the task when a joint is not a joint of ``model``."""
        missing = [name for name in self.joints if name not in model.joint_names]
        if missing:
            raise ValueError(f"{self.name}: joints {missing} are not joints of {model.name}")

    def rows(self, state: State) -> Rows:
        """Equality rows ``qdot[i] = 0`` for the frozen joints."""
        A, zero = self._matrix(state.model)
        return Rows.equality(A, zero, jacobian=A)

    def _matrix(self, model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        if self._cache is None or self._cache[0] != model.joint_names:
            self.check(model)
            A = np.zeros((len(self.joints), model.nq))
            A[np.arange(len(self.joints)), [model.joint_names.index(name) for name in self.joints]] = 1.0
            self._cache = (model.joint_names, frozen(A), frozen(np.zeros(len(self.joints))))
        return self._cache[1], self._cache[2]


@dataclass(eq=False)
class LinearEquality(Task):
    """Drive the joint positions onto ``C·q = d`` and keep them there: ``C·qdot = K·(d − C·q)``.

    E.g. couple two joints (``C = [1, −1, 0 …]``, ``d = 0``) or fix a combination of them. ``C`` is m×n in
    the model's joint order [-], ``d`` (m,) [rad].

    Attributes:
        C: the constraint matrix; d: its right-hand side; gain: K [1/s].
    """

    C: np.ndarray
    d: np.ndarray
    gain: float = 10.0

    def __post_init__(self) -> None:
        super().__post_init__()
        C = np.atleast_2d(np.array(self.C, dtype=float))
        d = np.atleast_1d(np.array(self.d, dtype=float))
        if C.ndim != 2 or d.shape != (C.shape[0],):
            raise ValueError(f"{self.name}: C must be m×n and d of length m, got {C.shape} and {d.shape}")
        if not (np.isfinite(C).all() and np.isfinite(d).all()):
            raise ValueError(f"{self.name}: C and d must be finite")
        if not (np.isfinite(self.gain) and self.gain >= 0):
            raise ValueError(f"{self.name}: gain must be finite and non-negative, got {self.gain!r}")
        self.C, self.d = frozen(C), frozen(d)

    def error(self, model: RobotModel) -> np.ndarray:
        """``d − C·q`` at the model's last update [rad]."""
        self._check(model)
        return self.d - self.C @ model.q

    def rows(self, state: State) -> Rows:
        """Equality rows ``C·qdot = K·(d − C·q)`` [rad/s]."""
        self._check(state.model)
        error = self.d - self.C @ state.q
        return Rows.equality(self.C, self.gain * error, error=error, jacobian=self.C)

    def check(self, model: RobotModel) -> None:
        """``ValueError`` naming the task when ``C`` does not have one column per joint of ``model``."""
        self._check(model)

    def _check(self, model: RobotModel) -> None:
        if self.C.shape[1] != model.nq:
            raise ValueError(f"{self.name}: C has {self.C.shape[1]} columns, the model {model.nq} joints")
