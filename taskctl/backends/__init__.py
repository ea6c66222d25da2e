"""QP backends of the HQP: ``daqp`` (default), ``proxqp``, ``osqp``, ``clarabel`` and ``qpsolvers:<name>``."""

from __future__ import annotations

from taskctl.backends.base import Backend
from taskctl.backends.clarabel_backend import ClarabelBackend
from taskctl.backends.daqp_backend import DaqpBackend
from taskctl.backends.osqp_backend import OsqpBackend
from taskctl.backends.proxqp_backend import ProxqpBackend
from taskctl.backends.qpsolvers_backend import QpsolversBackend

NATIVE: dict[str, type[Backend]] = {
    "daqp": DaqpBackend,
    "proxqp": ProxqpBackend,
    "osqp": OsqpBackend,
    "clarabel": ClarabelBackend,
}


def make_backend(name: str) -> Backend:
    """A new backend (its own workspace) by name: ``daqp``, ``proxqp``, ``osqp``, ``clarabel`` or
    ``qpsolvers:<solver>``.

    Raises:
        ValueError: for an unknown name.
    """
    if name.startswith("qpsolvers:"):
        return QpsolversBackend(name.split(":", 1)[1])
    if name not in NATIVE:
        raise ValueError(f"unknown QP backend {name!r}; use one of {sorted(NATIVE)} or 'qpsolvers:<name>'")
    return NATIVE[name]()


__all__ = [
    "NATIVE",
    "Backend",
    "ClarabelBackend",
    "DaqpBackend",
    "OsqpBackend",
    "ProxqpBackend",
    "QpsolversBackend",
    "make_backend",
]
