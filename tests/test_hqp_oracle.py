"""The HQP's QP path against an independent lexicographic solve, on random hierarchies (hypothesis).

The oracle shares nothing with the HQP: one QP per level in the full joint space (no null-space basis), with
an explicit slack per row of the level, the higher levels' equality values and inequality rows (widened to
contain what they reached) imposed as constraints, solved by PIQP (a proximal interior-point method, a solver
none of the HQP's backends uses). The hierarchies are those on which the HQP used to fail: 1-5 levels of
weighted equality, inequality, mixed and joint-space tasks, rank-deficient and duplicated rows, rows scaled
from 1e-2 to 1e2, a box that may exclude 0, zero damping; every level is solved through its backend's QP
(``closed_form=False``) or only where its closed form is not optimal; by each backend alone, and by the
compiled active-set method (with daqp where it declines).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import piqp
import pytest
from hqp_cases import FixedRows, level_rows, residual
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.internal.conjecture import providers

from taskctl import Limit, Stack, State, Status
from taskctl.hqp import HQP

# The same 250 examples a backend at every run (no example database: a run replays nothing of another run).
settings.register_profile(
    "hqp-oracle",
    max_examples=250,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


@pytest.fixture(scope="module", autouse=True)
def examples_independent_of_loaded_modules():
    """Hypothesis (≥ 6.131) now and then draws a constant found in the source of the local modules loaded
    (``sys.modules``: taskctl, robots, tasks …), so the derandomized examples depended on what the process had
    imported before: after ``tests/test_hqp.py`` (which imports ``robots.baxter``) they were others, and a few
    of those failed. The local-constant pool is emptied here (a private hook: a missing one fails the setup)
    and its cache cleared before and after, so that the examples are the same whatever ran before, under
    xdist too. (The pool only fed the structure's integers, the seed and the weights, not the row values.)"""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(providers, "_get_local_constants", providers.Constants)
        providers.CONSTANTS_CACHE.cache.clear()
        yield
    providers.CONSTANTS_CACHE.cache.clear()


ROOM = 1e-9
"""How far [rad/s, row units] the oracle lets a higher level's fixed rows and the box move (the HQP's
tolerance): a higher level may pin x to a vertex of the box, where an interior-point method needs room."""


@dataclass(eq=False)
class FixedBox(Limit):
    lower: np.ndarray = None
    upper: np.ndarray = None

    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        return self.lower, self.upper


KINDS = ("equality", "inequality", "mixed", "joint")
SHAPES = ("full", "rank-deficient", "duplicated")


def make_task(rng: np.random.Generator, n: int, kind: str, shape: str, name: str) -> FixedRows:
    """Random rows of a kind and shape, each row scaled by a factor from 1e-2 to 1e2."""
    if kind == "joint":  # the joint velocities themselves (A = I) or some of them
        A = (
            np.eye(n)
            if rng.random() < 0.6
            else np.eye(n)[np.sort(rng.choice(n, rng.integers(1, n + 1), False))]
        )
    else:
        m = int(rng.integers(1, n + 2))
        if shape == "rank-deficient":
            rank = int(rng.integers(1, max(2, min(m, n))))
            A = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        else:
            A = rng.normal(size=(m, n))
        if shape == "duplicated" and m > 1:
            A[rng.integers(1, m)] = A[0]
    m = A.shape[0]
    centre = rng.normal(scale=1.5, size=m)
    if kind != "joint":
        scale = 10.0 ** rng.uniform(-2.0, 2.0, size=m)
        A, centre = A * scale[:, None], centre * scale
    if kind == "equality":
        return FixedRows(name=name, A=A, lower=centre, upper=centre)
    half = rng.uniform(0.05, 1.0, size=m) * np.abs(centre).clip(0.1)
    lower, upper = centre - half, centre + half
    lower[rng.random(m) < 0.3] = -np.inf
    upper[(rng.random(m) < 0.3) & np.isfinite(lower)] = np.inf
    if kind == "mixed":
        eq = rng.random(m) < 0.5
        lower[eq] = upper[eq] = centre[eq]
    return FixedRows(name=name, A=A, lower=lower, upper=upper)


@st.composite
def hierarchies(draw: st.DrawFn) -> tuple[Stack, int]:
    """A random stack: structure drawn by hypothesis, numbers by a generator seeded by it."""
    n = draw(st.integers(2, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    levels = []
    for k in range(draw(st.integers(1, 5))):
        tasks = []
        for i in range(draw(st.integers(1, 3))):
            kind, shape = draw(st.sampled_from(KINDS)), draw(st.sampled_from(SHAPES))
            tasks.append((make_task(rng, n, kind, shape, f"t{k}{i}"), draw(st.floats(0.1, 10.0))))
        levels.append(tasks)
    half = rng.uniform(0.3, 3.0, size=n)
    centre = np.zeros(n)
    if draw(st.booleans()):  # a box that excludes 0 on some joints
        shifted = rng.random(n) < 0.5
        centre[shifted] = rng.choice([-1.0, 1.0], shifted.sum()) * half[shifted] * rng.uniform(1.1, 2.0)
    box = FixedBox(lower=centre - half, upper=centre + half)
    damping = draw(st.sampled_from([0.0, 1e-12, 1e-9]))
    return Stack(levels, limits=[box], damping=damping), n


def piqp_solve(P, c, A_eq, b_eq, G, g_lo, g_hi, x_lo, x_hi) -> np.ndarray | None:
    """PIQP's dense solver, tight (then, if it fails, at 1e-8); None unless it reports success."""
    for eps in (1e-9, 1e-8):
        solver = piqp.DenseSolver()
        solver.settings.eps_abs = solver.settings.eps_rel = eps
        solver.settings.check_duality_gap = False  # (its gap test stalls on slivers that the residuals pass)
        # Every level is feasible by construction (a slack per row): PIQP's infeasibility test, at its default
        # 1e-8, called some of them infeasible; at 1e-14 it no longer fires on them.
        solver.settings.eps_primal_inf = solver.settings.eps_dual_inf = 1e-14
        solver.settings.iterative_refinement_always_enabled = True
        solver.settings.max_iter = 1000
        matrices = [np.asfortranarray(M) for M in (P, A_eq, G)]
        solver.setup(matrices[0], c, matrices[1], b_eq, matrices[2], g_lo, g_hi, x_lo, x_hi)
        if solver.solve() == piqp.PIQP_SOLVED:
            return np.array(solver.result.x)
    return None


def lexicographic_optima(
    stack: Stack, n: int, anchor: np.ndarray | None = None, room: float = ROOM
) -> list[float] | None:
    """Each level's optimal residual given the higher levels at their optima, or (``anchor``) at what they
    reach at the anchor, their rows and the box widened by ``room``; None if PIQP failed."""
    box_lo, box_hi = stack.limits[0].lower, stack.limits[0].upper
    eq_rows, at = np.zeros((0, n)), np.zeros(n)
    fixed, fixed_lo, fixed_hi = np.zeros((0, n)), np.zeros(0), np.zeros(0)
    optima = []
    for k, level in enumerate(stack.levels):
        raw, raw_lower, raw_upper, raw_weight = level_rows(level, n)
        norm = np.linalg.norm(raw, axis=1)  # unit rows, the same residual: better conditioned
        A, lower, upper = raw / norm[:, None], raw_lower / norm, raw_upper / norm
        weight = raw_weight * norm**2
        m = len(lower)
        # Variables (x, s): lower ≤ A·x + s ≤ upper, objective ½ Σ w s² (+ ½·1e-12 ‖x‖²: unique x), scaled
        # so that the largest w is 1 (the same optimum; with weights of 1e-5, PIQP reported feasible
        # problems primal infeasible).
        P = np.diag(np.concatenate([np.full(n, 1e-12), weight / weight.max()]))
        G = np.vstack([np.hstack([A, np.eye(m)]), np.hstack([fixed, np.zeros((len(fixed_lo), m))])])
        box_room = room if k else 0.0
        x_lo = np.concatenate([box_lo - box_room, np.full(m, -np.inf)])
        x_hi = np.concatenate([box_hi + box_room, np.full(m, np.inf)])
        # The fixed equality rows as independent ones: an orthonormal basis of their row space.
        if len(eq_rows):
            _, sv, Vt = np.linalg.svd(eq_rows)
            basis = Vt[: int((sv > 1e-9 * max(1.0, sv[0])).sum())]
        else:
            basis = np.zeros((0, n))
        A_eq = np.hstack([basis, np.zeros((len(basis), m))])
        y = piqp_solve(
            P, np.zeros(n + m), A_eq, basis @ at, G, np.concatenate([lower, fixed_lo]),
            np.concatenate([upper, fixed_hi]), x_lo, x_hi,
        )  # fmt: skip
        if y is None:
            return None
        x = y[:n]
        optima.append(residual(raw, raw_lower, raw_upper, raw_weight, x))
        equal = raw_lower == raw_upper
        eq_rows = np.vstack([eq_rows, A[equal]])
        # No row may get worse than at this level's optimum (widened by ROOM in the task's own units).
        at = x if anchor is None else anchor
        reached = raw[~equal] @ at
        fixed = np.vstack([fixed, A[~equal]])
        fixed_lo = np.concatenate([fixed_lo, (np.minimum(raw_lower[~equal], reached) - room) / norm[~equal]])
        fixed_hi = np.concatenate([fixed_hi, (np.maximum(raw_upper[~equal], reached) + room) / norm[~equal]])
    return optima


def well_conditioned(stack: Stack, n: int, anchor: np.ndarray | None, optima: list[float], k: int) -> bool:
    """Whether the optima down to level k stay within 1e-7 (relative) when the higher levels' rows get ten
    times the room (else a higher level's tolerance moves a lower level's optimum: no reference within
    1e-6). The top level's room is that of the box only: it is always well-conditioned."""
    roomier = lexicographic_optima(stack, n, anchor, room=10 * ROOM)
    assert roomier is not None, "the oracle failed"
    return np.allclose(optima[: k + 1], roomier[: k + 1], rtol=1e-7, atol=1e-7)


def check_against_oracle(stack: Stack, n: int, backend: str, closed_form: bool, active_set: bool) -> None:
    """The HQP's solution is within the box and no level failed; the top level's residual is within 1e-6
    (relative) of its optimum and every level's within 1e-6 of its optimum given what the higher levels
    reach at the solution, unless the hierarchy is ill-conditioned (see :func:`well_conditioned`).

    (A lower level's optimum given the oracle's own higher-level solutions is no reference: where a higher
    level's optimum is flat, points equally optimal to 1e-11 differ by 1e-6 in x and fix the rows below
    differently.)"""
    state = State(SimpleNamespace(nq=n), np.zeros(n), np.zeros(n), 0.01)
    solution = HQP(stack, backend, closed_form=closed_form, active_set=active_set).solve(state)
    assert solution.ok and all(report.status is Status.OK for report in solution.levels), solution.message
    x, box = solution.qdot, stack.limits[0]
    assert np.all(x >= box.lower) and np.all(x <= box.upper)
    values = [residual(*level_rows(level, n), x) for level in stack.levels]
    for anchor in (None, x):
        optima = lexicographic_optima(stack, n, anchor)
        assert optima is not None, "the oracle failed"
        levels = len(values) if anchor is not None else 1
        for k, (value, best) in enumerate(zip(values[:levels], optima, strict=False)):
            widened = "widened" in solution.message  # (strict priority relaxed by up to 1e-6, reported)
            if (
                value > best + 1e-6 * max(1.0, best)
                and not widened
                and well_conditioned(stack, n, anchor, optima, k)
            ):
                given = " given the levels above" if anchor is not None else ""
                raise AssertionError(
                    f"level {k}: residual {value} above its optimum {best}{given}; {solution.message}"
                )


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["daqp", "proxqp", "osqp", "clarabel"])
@settings(settings.get_profile("hqp-oracle"))
@given(problem=hierarchies(), closed_form=st.booleans())
def test_every_backend_reaches_the_lexicographic_optimum(backend: str, problem, closed_form: bool) -> None:
    check_against_oracle(*problem, backend, closed_form, active_set=False)


@pytest.mark.slow
@settings(settings.get_profile("hqp-oracle"))
@given(problem=hierarchies(), closed_form=st.booleans())
def test_the_compiled_active_set_path_reaches_the_lexicographic_optimum(problem, closed_form: bool) -> None:
    check_against_oracle(*problem, "daqp", closed_form, active_set=True)
