"""Shared check of the tasks' fast path (``Task.write_rows``): it turns earlier rows into the current ones."""

from __future__ import annotations

import numpy as np

from taskctl import Rows, State, Task
from taskctl.task import fast_path_rows


def buffers_of(rows: Rows) -> Rows:
    """Copies of ``rows``' A, lower and upper as a solver's buffers hold them (an identity A read-only;
    see :func:`~taskctl.task.fast_path_rows`)."""
    A = rows.A.copy()
    n = A.shape[1]
    if A.shape == (n, n) and (np.eye(n) == A).all():
        A.flags.writeable = False
    equality = np.array_equal(rows.lower, rows.upper)
    return fast_path_rows(A, rows.lower.copy(), None if equality else rows.upper.copy())


def assert_writes_its_rows(task: Task, earlier: Rows, now: State) -> None:
    """``task.write_rows`` at ``now``, on buffers holding ``earlier``, leaves exactly ``task.rows(now)``."""
    out = buffers_of(earlier)
    assert task.write_rows(now, out)
    expected = task.rows(now)
    np.testing.assert_array_equal(out.A, expected.A)
    np.testing.assert_array_equal(out.lower, expected.lower)
    np.testing.assert_array_equal(out.upper, expected.upper)
