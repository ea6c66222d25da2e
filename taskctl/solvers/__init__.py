"""Closed-form solver plug-ins working on the same stacks as the HQP, and the solver registry.

``make(name, stack, **options)`` builds any solver of the project by name (``names()`` lists them,
``describe()`` describes them): ``hqp`` (+ ``-proxqp``, ``-osqp``), ``icat``, ``analytic6``, ``jtranspose``,
the ``weighter`` fallback chain and, once ``tasks`` is imported, the four 2020 iCAT variants.
"""

from taskctl.solvers.analytic import Analytic6Dof
from taskctl.solvers.base import ClosedFormSolver, PoseFollower
from taskctl.solvers.icat import ICAT, icat_level
from taskctl.solvers.jtranspose import JacobianTranspose
from taskctl.solvers.registry import DEFAULT_CHAIN, describe, make, names, register
from taskctl.solvers.regpinv import DEFAULT, SOFAR_2020, Regularization, damped_pinv
from taskctl.solvers.weighter import Weighter

__all__ = [
    "DEFAULT",
    "DEFAULT_CHAIN",
    "SOFAR_2020",
    "ICAT",
    "Analytic6Dof",
    "ClosedFormSolver",
    "PoseFollower",
    "JacobianTranspose",
    "Regularization",
    "Weighter",
    "damped_pinv",
    "describe",
    "icat_level",
    "make",
    "names",
    "register",
]
