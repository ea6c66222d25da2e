"""Shared read-only constant arrays for task rows (identity matrices, ones, zeros), cached per size."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=32)
def identity(n: int) -> np.ndarray:
    """The read-only n×n identity."""
    return frozen(np.eye(n))


@lru_cache(maxsize=32)
def ones(n: int) -> np.ndarray:
    """A read-only vector of n ones (the activation of fully active rows)."""
    return frozen(np.ones(n))


@lru_cache(maxsize=32)
def zeros(n: int) -> np.ndarray:
    """A read-only vector of n zeros."""
    return frozen(np.zeros(n))


def frozen(array: np.ndarray) -> np.ndarray:
    """``array``, made read-only."""
    array.flags.writeable = False
    return array
