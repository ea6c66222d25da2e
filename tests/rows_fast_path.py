"""Shared check of the tasks' fast path (``Task.write_rows``): it turns earlier rows into the current ones."""

from __future__ import annotations

import numpy as np

from taskctl import Rows, State, Task


def buffers_of(rows: Rows) -> Rows:
    """Copies of ``rows``' A, lower and upper as a solver's buffers hold them (an identity A read-only,
    ``upper is lower`` for equality rows)."""
    A = rows.A.copy()
    n = A.shape[1]
    if A.shape == (n, n) and (np.eye(n) == A).all():
        A.flags.writeable = False
    lower = rows.lower.copy()
    upper = lower if rows.upper is rows.lower else rows.upper.copy()
    return Rows(A, lower, upper, lower, lower)


def assert_writes_its_rows(task: Task, earlier: Rows, now: State) -> None:
    """``task.write_rows`` at ``now``, on buffers holding ``earlier``, leaves exactly ``task.rows(now)``."""
    out = buffers_of(earlier)
    assert task.write_rows(now, out)
    expected = task.rows(now)
    np.testing.assert_array_equal(out.A, expected.A)
    np.testing.assert_array_equal(out.lower, expected.lower)
    np.testing.assert_array_equal(out.upper, expected.upper)
