"""The compiled dual active-set QP method against PIQP (an interior-point solver it shares nothing with), and
the HQP's levels through it against the same levels through daqp."""

from __future__ import annotations

import numpy as np
import piqp
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots import baxter
from taskctl import HQP, State
from taskctl.hqp_active_set import solve, workspace_size
from tasks import standard_stack


def active_set(H, g, A, lower, upper, var_lo, var_hi) -> np.ndarray | None:
    nv = H.shape[0]
    floats, ints = workspace_size(nv)
    y = np.zeros(nv)
    ok = solve(H, g, A, lower, upper, var_lo, var_hi, y, np.zeros(floats), np.zeros(ints, dtype=np.int64))
    return y if ok else None


def piqp_solve(H, g, A, lower, upper, var_lo, var_hi) -> np.ndarray:
    solver = piqp.DenseSolver()
    solver.settings.eps_abs = solver.settings.eps_rel = 1e-10
    solver.settings.eps_primal_inf = solver.settings.eps_dual_inf = 1e-14
    nv = H.shape[0]
    none = np.zeros((0, nv), order="F")
    solver.setup(
        np.asfortranarray(H), g, none, np.zeros(0), np.asfortranarray(A), lower, upper, var_lo, var_hi
    )
    assert solver.solve() == piqp.PIQP_SOLVED
    return np.array(solver.result.x)


@st.composite
def feasible_qps(draw: st.DrawFn) -> tuple[np.ndarray, ...]:
    """A strictly convex QP with a feasible point: rows scaled 1e-2..1e2, duplicated and equality rows,
    one-sided and free rows, bounds that exclude the unconstrained minimum."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    nv, m = draw(st.integers(1, 14)), draw(st.integers(0, 14))
    M = rng.normal(size=(nv, draw(st.integers(1, nv))))
    H = M @ M.T + 10.0 ** draw(st.floats(-4.0, 1.0)) * np.eye(nv)
    g = rng.normal(size=nv) * 10.0 ** rng.uniform(-2.0, 2.0)
    A = rng.normal(size=(m, nv)) * 10.0 ** rng.uniform(-2.0, 2.0, size=(m, 1))
    if m > 2 and draw(st.booleans()):
        A[1], A[2] = A[0], -3.0 * A[0]
    inside = rng.normal(size=nv)
    value = A @ inside
    lower = value - rng.uniform(0.0, 1.0, size=m) * (rng.random(m) < 0.8)  # (some rows: equalities)
    upper = value + rng.uniform(0.0, 1.0, size=m) * (rng.random(m) < 0.8)
    lower[rng.random(m) < 0.2] = -np.inf
    upper[rng.random(m) < 0.2] = np.inf
    var_lo, var_hi = inside - rng.uniform(0.0, 1.0, size=nv), inside + rng.uniform(0.0, 1.0, size=nv)
    var_lo[rng.random(nv) < 0.2] = -np.inf
    return H, g, A, lower, upper, var_lo, var_hi


@settings(max_examples=400, deadline=None, derandomize=True, database=None)
@given(qp=feasible_qps())
def test_the_optimum_is_piqps(qp: tuple[np.ndarray, ...]) -> None:
    H, g, A, lower, upper, var_lo, var_hi = qp
    y = active_set(*qp)
    assert y is not None
    reference = piqp_solve(*qp)
    scale = max(1.0, float(np.abs(A).max(initial=1.0)))
    assert np.all(A @ y >= lower - 1e-8 * scale) and np.all(A @ y <= upper + 1e-8 * scale)
    assert np.all(y >= var_lo - 1e-9) and np.all(y <= var_hi + 1e-9)
    objective = lambda x: 0.5 * x @ H @ x + g @ x  # noqa: E731
    assert objective(y) <= objective(reference) + 1e-7 * max(1.0, abs(objective(reference)))


def test_an_ill_conditioned_hessian_is_declined() -> None:
    H = np.diag([1.0, 1e-12])
    assert (
        active_set(H, np.ones(2), np.zeros((0, 2)), np.zeros(0), np.zeros(0), -np.ones(2), np.ones(2)) is None
    )


def test_an_infeasible_problem_is_declined() -> None:
    A = np.array([[1.0, 0.0], [1.0, 0.0]])  # x0 ≥ 1 and x0 ≤ −1
    lower, upper = np.array([1.0, -np.inf]), np.array([np.inf, -1.0])
    free = np.full(2, np.inf)
    assert active_set(np.eye(2), np.zeros(2), A, lower, upper, -free, free) is None


def test_the_unconstrained_minimum_when_nothing_binds() -> None:
    H, g = np.array([[2.0, 0.5], [0.5, 1.0]]), np.array([1.0, -1.0])
    free = np.full(2, np.inf)
    y = active_set(H, g, np.zeros((0, 2)), np.zeros(0), np.zeros(0), -free, free)
    np.testing.assert_allclose(y, np.linalg.solve(H, -g), atol=1e-14)


@pytest.mark.parametrize("collision", [False, True])
def test_hqp_levels_through_it_are_as_good_as_through_daqp(collision: bool) -> None:
    # A target running far ahead (velocity limits active, levels through their QP), replayed closed loop from
    # the compiled method's commands; at every tick the same state is solved with daqp alone. The tracking
    # level's optimum is nearly flat along its null space (curvature: the damping 2e-5), so the two commands
    # may differ there by a few 1e-2 rad/s; the compiled method's level objective is never the worse one.
    model, other = baxter.load("left"), baxter.load("left")
    stacks = [standard_stack(m, collision=collision) for m in (model, other)]
    compiled, backend = HQP(stacks[0]), HQP(stacks[1], active_set=False)
    damping = stacks[0].levels[1].damping
    q = np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0])
    model.update(q)
    start = model.frame_pose("left_gripper")
    for k in range(150):
        t = 0.01 * k
        target = start.copy()
        target.translation = start.translation + 0.25 * np.array(
            [0.0, np.sin(2 * np.pi * t), 1 - np.cos(2 * np.pi * t)]
        )
        for stack in stacks:
            stack.task("FramePose[left_gripper]").set_target(target)
        solutions = []
        for m, solver in ((model, compiled), (other, backend)):
            m.update(q)
            solutions.append(solver.solve(State(m, q, np.zeros(7), 0.01, t)))
        assert all(s.ok and not s.message for s in solutions)
        top = [s.levels[0].residual for s in solutions]
        assert top[0] == pytest.approx(top[1], abs=1e-9)
        tracking = [0.5 * s.levels[1].residual + 0.5 * damping * s.qdot @ s.qdot for s in solutions]
        assert tracking[0] <= tracking[1] + 1e-9 * max(1.0, tracking[1])
        q = q + 0.01 * solutions[0].qdot
    assert compiled.qp_levels > 100 and compiled.backend_levels == 0
    assert backend.backend_levels == backend.qp_levels > 100
