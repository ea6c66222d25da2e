"""The strict hierarchical QP (taskctl.hqp), against an independent lexicographic oracle."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
from hqp_cases import FixedRows, level_rows, residual
from qpsolvers.warnings import SparseConversionWarning

from robots import baxter
from taskctl import Limit, Rows, Stack, State, Status, Task
from taskctl.backends import Backend
from taskctl.controller import Controller
from taskctl.hqp import HQP
from tasks import FramePose, standard_stack

# The oracle reports its non-optimal Clarabel terminations itself (see solve_tightly).
pytestmark = pytest.mark.filterwarnings("ignore:Clarabel.rs terminated:UserWarning")


@dataclass
class FixedBox(Limit):
    lower: np.ndarray = None
    upper: np.ndarray = None

    def bounds(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        return self.lower, self.upper


def state_for(n: int) -> State:
    return State(SimpleNamespace(nq=n), np.zeros(n), np.zeros(n), 0.01)


# ---------------------------------------------------------------------------------------------------------
# Random hierarchical problems and the oracle: one QP per level over (x, slack of the level's inequality
# rows), the previous levels' optimal equality values and relaxed inequality bounds imposed as constraints,
# solved tightly by Clarabel (interior point: another method than the HQP's daqp; no null-space reduction).


DAMPING = 1e-8


def random_task(rng: np.random.Generator, n: int, name: str) -> FixedRows:
    m = int(rng.integers(1, n + 2))
    if rng.random() < 0.4:  # rank deficient
        rank = int(rng.integers(1, max(2, min(m, n))))
        A = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
    else:
        A = rng.normal(size=(m, n))
    centre = rng.normal(scale=2.0, size=m)
    kind = rng.choice(["eq", "ineq", "mixed"])
    if kind == "eq":
        return FixedRows(name=name, A=A, lower=centre, upper=centre)
    half = rng.uniform(0.0, 1.0, size=m)
    lower, upper = centre - half, centre + half
    lower[rng.random(m) < 0.3] = -np.inf
    upper[rng.random(m) < 0.3] = np.inf
    if kind == "mixed":
        eq = rng.random(m) < 0.5
        lower[eq] = upper[eq] = centre[eq]
    return FixedRows(name=name, A=A, lower=lower, upper=upper)


def random_problem(rng: np.random.Generator) -> tuple[Stack, int]:
    n = int(rng.integers(3, 9))
    levels = []
    for k in range(int(rng.integers(2, 5))):
        tasks = [
            (random_task(rng, n, f"t{k}{i}"), float(rng.uniform(0.5, 2.0))) for i in range(rng.integers(1, 3))
        ]
        levels.append(tasks)
    half = rng.uniform(0.5, 3.0, size=n)
    return Stack(levels, limits=[FixedBox(lower=-half, upper=half)], damping=DAMPING), n


ORACLE_FALLBACKS = [0]


def solve_tightly(problem: qpsolvers.Problem) -> np.ndarray | None:
    """Clarabel at 1e-10; where a previous level pinned x to a vertex of the box the feasible set is a sliver
    that interior-point methods may call infeasible: then (counted) daqp's active set, cold, tight."""
    with warnings.catch_warnings():  # qpsolvers converts the dense matrices for Clarabel
        warnings.simplefilter("ignore", SparseConversionWarning)
        found = qpsolvers.solve_problem(
            problem, solver="clarabel", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10
        )
    if str(found.extras["status"]) in ("Solved", "AlmostSolved"):
        return found.x
    ORACLE_FALLBACKS[0] += 1
    found = qpsolvers.solve_problem(problem, solver="daqp", primal_tol=1e-10)
    return found.x if found.found else None


def oracle(stack: Stack, n: int) -> list[float] | None:
    box_lo, box_hi = stack.limits[0].lower, stack.limits[0].upper
    eq_A = np.zeros((0, n))
    in_A, in_lo, in_hi = np.zeros((0, n)), np.zeros(0), np.zeros(0)
    optima = []
    x_prev = np.zeros(n)
    for level in stack.levels:
        A, lower, upper, weight = level_rows(level, n)
        m = len(lower)
        # Variables (x, s): rows l ≤ A x + s ≤ u, objective ½ Σ w s² (+1e-10 ‖x‖² for a unique x).
        P = np.zeros((n + m, n + m))
        P[:n, :n] = 1e-10 * np.eye(n)
        P[n:, n:] = np.diag(weight)
        rows = np.vstack([np.hstack([A, np.eye(m)]), np.hstack([in_A, np.zeros((len(in_lo), m))])])
        lo_all, hi_all = np.concatenate([lower, in_lo]), np.concatenate([upper, in_hi])
        G = np.vstack([rows[hi_all < np.inf], -rows[lo_all > -np.inf]])
        h = np.concatenate([hi_all[hi_all < np.inf], -lo_all[lo_all > -np.inf]])
        room = 1e-9 if optima else 0.0  # previous levels may pin x to a vertex of the box: leave room
        lb = np.concatenate([box_lo - room, np.full(m, -np.inf)])
        ub = np.concatenate([box_hi + room, np.full(m, np.inf)])
        # The fixed equalities as independent rows (an orthonormal basis of their row space).
        _, s, Vt = np.linalg.svd(eq_A) if len(eq_A) else (None, np.zeros(0), np.zeros((0, n)))
        basis = Vt[: int((s > 1e-9 * max(1.0, s.max(initial=0.0))).sum())]
        E = np.hstack([basis, np.zeros((len(basis), m))]) if len(basis) else None
        b_eq = basis @ x_prev if len(basis) else None
        y = solve_tightly(qpsolvers.Problem(P, np.zeros(n + m), G, h, E, b_eq, lb, ub))
        if y is None:
            return None
        x = x_prev = y[:n]
        value = residual(A, lower, upper, weight, x)
        optima.append(value)
        is_eq = lower == upper
        eq_A = np.vstack([eq_A, A[is_eq]])
        keep = ~is_eq
        in_A = np.vstack([in_A, A[keep]])
        Ax = A[keep] @ x  # each row may not get worse than it is at this level's optimum
        in_lo = np.concatenate([in_lo, np.minimum(lower[keep], Ax) - 1e-9])
        in_hi = np.concatenate([in_hi, np.maximum(upper[keep], Ax) + 1e-9])
    return optima


def test_oracle_500_random_hierarchies() -> None:
    rng = np.random.default_rng(2026)
    compared = 0
    for _ in range(500):
        stack, n = random_problem(rng)
        solution = HQP(stack).solve(state_for(n))
        assert solution.ok, solution.message
        x = solution.qdot
        lo, hi = stack.limits[0].lower, stack.limits[0].upper
        assert np.all(x >= lo) and np.all(x <= hi)
        optima = oracle(stack, n)
        if optima is None:  # both oracle solvers gave up on a sliver-shaped level (counted below)
            continue
        compared += 1
        for level, report, best in zip(stack.levels, solution.levels, optima, strict=True):
            value = residual(*level_rows(level, n), x)
            assert report.residual == pytest.approx(value, abs=1e-9, rel=1e-9)
            assert value - best <= 1e-6 * max(1.0, best), (
                f"level optimum {value} worse than the oracle's {best}"
            )
    assert compared >= 490
    assert ORACLE_FALLBACKS[0] <= 25, f"the oracle needed daqp for {ORACLE_FALLBACKS[0]} levels"


def test_a_failing_backend_falls_back_and_says_so() -> None:
    hqp = HQP(two_level_conflict(), closed_form=False, active_set=False)
    hqp._backends[1][0] = BrokenBackend()
    solution = hqp.solve(state_for(3))
    assert solution.ok and "level 1: broken failed, solved by clarabel" in solution.message
    np.testing.assert_allclose(solution.qdot, [0.5, -1.0, -1.0], atol=1e-6)


# ---------------------------------------------------------------------------------------------------------


def two_level_conflict(kind: str = "eq") -> Stack:
    first = FixedRows(
        name="first", A=np.array([[1.0, 0.0, 0.0]]), lower=np.array([0.5]), upper=np.array([0.5])
    )
    if kind == "ineq":
        first = FixedRows(
            name="first", A=np.array([[1.0, 0.0, 0.0]]), lower=np.array([0.5]), upper=np.array([np.inf])
        )
    second = FixedRows(name="second", A=np.eye(3), lower=-np.ones(3), upper=-np.ones(3))
    box = FixedBox(lower=-2 * np.ones(3), upper=2 * np.ones(3))
    return Stack([[first], [second]], limits=[box], damping=1e-9)


@pytest.mark.parametrize("backend", ["daqp", "proxqp", "osqp", "qpsolvers:daqp"])
@pytest.mark.parametrize("closed_form", [True, False])
def test_strict_priority_every_backend(backend: str, closed_form: bool) -> None:
    for kind in ("eq", "ineq"):
        solution = HQP(two_level_conflict(kind), backend, closed_form=closed_form).solve(state_for(3))
        assert solution.ok
        np.testing.assert_allclose(solution.qdot, [0.5, -1.0, -1.0], atol=1e-5)
        assert solution.levels[0].residual == pytest.approx(0.0, abs=1e-8)
        assert solution.levels[1].residual == pytest.approx(2.25, abs=1e-4)
        assert solution.levels[0].active == (1 if kind == "ineq" else 0)


def test_slack_keeps_an_infeasible_top_level_feasible_and_reports_it() -> None:
    # Ask for 3 rad/s with a box of ±2: the level is relaxed by 1 and the box holds.
    task = FixedRows(name="fast", A=np.eye(3), lower=np.full(3, 3.0), upper=np.full(3, np.inf))
    stack = Stack([[task]], limits=[FixedBox(lower=-2 * np.ones(3), upper=2 * np.ones(3))])
    solution = HQP(stack).solve(state_for(3))
    np.testing.assert_allclose(solution.qdot, 2.0)
    assert solution.levels[0].slack == pytest.approx(1.0)
    assert solution.levels[0].active == 3


@pytest.mark.parametrize(
    ("A", "lower", "upper", "match"),
    [
        (np.array([[np.nan, 0.0, 0.0]]), [0.0], [0.0], "non-finite"),
        (np.eye(3)[:1], [np.nan], [1.0], "bad: NaN bounds at rows [0]"),
        (np.eye(3)[:1], [np.inf], [np.inf], "bad: a row with lower = +inf or upper = -inf cannot be met"),
        (np.eye(3)[:1], [1.0], [0.0], "bad: crossed bounds (lower > upper) at rows [0]"),
        (np.eye(2), [0.0, 0.0], [0.0, 0.0], "shapes"),
    ],
)
def test_bad_rows_give_a_failed_solution(A, lower, upper, match: str) -> None:
    task = FixedRows(
        name="bad", A=np.asarray(A), lower=np.asarray(lower, float), upper=np.asarray(upper, float)
    )
    solution = HQP(Stack([[task]])).solve(state_for(3))
    assert solution.status is Status.FAILED and match in solution.message
    np.testing.assert_array_equal(solution.qdot, np.zeros(3))


class BrokenBackend(Backend):
    name = "broken"

    def solve(self, H, g, A, lower, upper, box_lo, box_hi):
        return np.full(H.shape[0], np.nan), False


def test_a_level_whose_backends_all_fail_keeps_the_optimum_of_the_levels_above() -> None:
    hqp = HQP(two_level_conflict(), closed_form=False, active_set=False, fallback=None)
    hqp._backends[1] = [BrokenBackend()]
    solution = hqp.solve(state_for(3))
    assert solution.ok and "level 1: backend(s) broken failed" in solution.message
    assert [report.status for report in solution.levels] == [Status.OK, Status.FAILED]
    np.testing.assert_allclose(solution.qdot, [0.5, 0.0, 0.0], atol=1e-9)  # level 0's optimum, not zero


def test_unknown_backend_name() -> None:
    with pytest.raises(ValueError, match="unknown QP backend"):
        HQP(two_level_conflict(), "nope")


def test_nan_hard_limits_give_a_failed_solution() -> None:
    task = FixedRows(name="t", A=np.eye(3), lower=np.zeros(3), upper=np.zeros(3))
    box = FixedBox(lower=np.array([np.nan, -1.0, -1.0]), upper=np.ones(3))
    solution = HQP(Stack([[task]], limits=[box])).solve(state_for(3))
    assert solution.status is Status.FAILED and "hard limits" in solution.message


def test_joint_space_top_level_matches_the_oracle() -> None:
    # A joint-space inequality task (A = I) on top is solved joint by joint in closed form: compare it with
    # the oracle and the backend path, with bands that push (lower > 0 or upper < 0) and beyond the box.
    rng = np.random.default_rng(11)
    for _ in range(60):
        n = int(rng.integers(3, 8))
        centre = rng.normal(scale=2.0, size=n)
        half = rng.uniform(0.0, 0.5, size=n)
        top = FixedRows(name="top", A=np.eye(n), lower=centre - half, upper=centre + half)
        below = random_task(rng, n, "below")
        box = rng.uniform(0.5, 3.0, size=n)
        stack = Stack([[(top, 2.0)], [below]], limits=[FixedBox(lower=-box, upper=box)], damping=DAMPING)
        closed = HQP(stack).solve(state_for(n))
        qp = HQP(stack, closed_form=False, active_set=False).solve(state_for(n))
        assert closed.ok and qp.ok
        optima = oracle(stack, n)
        assert optima is not None
        for level, report, best in zip(stack.levels, closed.levels, optima, strict=True):
            value = residual(*level_rows(level, n), closed.qdot)
            assert report.residual == pytest.approx(value, abs=1e-9, rel=1e-9)
            assert value - best <= 1e-6 * max(1.0, best)
        assert closed.levels[0].residual == pytest.approx(qp.levels[0].residual, abs=1e-6)


@dataclass(eq=False)
class RowsOnly(Task):
    """Another task's rows without its fast path (``Task.write_rows``)."""

    inner: Task = None

    def rows(self, state: State) -> Rows:
        return self.inner.rows(state)


FRAME = "left_gripper"


def test_fast_paths_give_the_solutions_of_the_rows() -> None:
    arm = baxter.load("left")
    fast = standard_stack(arm)
    slow = Stack(
        [[(RowsOnly(inner=task, name=task.name), w) for task, w in level.tasks] for level in fast.levels],
        limits=fast.limits,
        damping=[level.damping for level in fast.levels],
        singular_damping=[level.singular_damping for level in fast.levels],
        singular_threshold=[level.singular_threshold for level in fast.levels],
    )
    q = np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0])
    arm.update(q)
    fast.task(f"FramePose[{FRAME}]").set_target(arm.frame_pose(FRAME) * pin.SE3(np.eye(3), np.full(3, 0.02)))
    hqp_fast, hqp_slow = HQP(fast), HQP(slow)
    # s0 from inside its safe interval through the band to beyond its limit (the joint-limit rows turn
    # equality rows from 0.07 rad before it) and back: the fast path's layouts change with the rows' kinds.
    for s0 in [*np.linspace(0.0, arm.q_max[0] + 0.2, 12), 0.5, 0.0]:
        q[0] = s0
        arm.update(q)
        state = State(arm, q.copy(), np.zeros(7), 0.01)
        expected, solution = hqp_slow.solve(state), hqp_fast.solve(state)
        assert solution.ok and expected.ok
        np.testing.assert_allclose(solution.qdot, expected.qdot, rtol=0, atol=1e-12)
        for report, other in zip(solution.levels, expected.levels, strict=True):
            assert report.residual == pytest.approx(other.residual, abs=1e-12)
            assert report.active == other.active


def test_rows_are_asked_once_per_tick_when_the_layout_changes() -> None:
    class Counting(FixedRows):
        calls = 0

        def rows(self, state: State) -> Rows:
            self.calls += 1
            return super().rows(state)

    task = Counting(A=np.eye(2), lower=-np.ones(2), upper=np.ones(2), name="counting")
    hqp = HQP(Stack([[task]]))
    for k, upper in enumerate([np.ones(2), np.array([1.0, -1.0]), np.ones(2)], start=1):
        task.upper = upper  # the second tick turns a row into an equality row: a new layout
        task.lower = np.minimum(task.lower, upper)
        assert hqp.solve(state_for(2)).ok
        assert task.calls == k


def test_a_joint_beyond_its_limit_is_pushed_back_at_its_speed_limit() -> None:
    arm = baxter.load("left")
    stack = standard_stack(arm)
    q = np.array([0.0, -0.6, 0.0, 1.2, 0.0, 0.6, 0.0])
    arm.update(q)
    stack.task(f"FramePose[{FRAME}]").set_target(arm.frame_pose(FRAME))
    q[0] = arm.q_max[0] + 0.05  # the hard limits leave one velocity for s0: -v_max
    arm.update(q)
    solution = HQP(stack).solve(State(arm, q, np.zeros(7), 0.01))
    assert solution.ok, solution.message
    assert solution.qdot[0] == pytest.approx(-arm.v_max[0], abs=1e-9)
    assert np.all(np.abs(solution.qdot) <= arm.v_max + 1e-12)


def test_a_level_optimum_on_the_box_after_a_regularised_retry_is_not_a_failure() -> None:
    # A random-reach goal of last session (pinned: the scenario's goals have changed since) with the standard
    # stack's damping of then (uniform 2e-4): the tracking level pins e1 at its speed limit and the posture
    # level's QP, solved by daqp's proximal retry, strays ≈2e-6 rad/s outside the box; with a 1e-6 tolerance
    # that failed 62 of these 260 ticks (zero velocity held: the arm froze). The command is clamped anyway.
    start = [1.5040794548660927, -1.7897276355944867, 1.6442635248020085, 0.00385745662993116,
             -1.6131901804530355, 1.6196042251208933, -0.917057611154545]  # fmt: skip
    goal_q = [-0.2717548902600486, 0.6770351701895039, 1.984067904003246, 1.9968024054639202,
              -0.8349847961555867, 1.3170056495263207, 0.696191401044215]  # fmt: skip
    model = baxter.load("left")
    model.update(np.array(goal_q))
    goal = model.frame_pose("left_gripper")
    stack = standard_stack(model, damping=2e-4, singular_damping=0.0)
    controller = Controller(stack, HQP(stack), model)
    stack.task("FramePose[left_gripper]").set_target(goal)
    q = np.array(start)
    for k in range(260):
        step = controller.step(q, 0.01 * k)
        assert np.all(step.qdot >= -model.v_max) and np.all(step.qdot <= model.v_max)
        q = step.q_next
    assert controller.failures == 0


@pytest.mark.parametrize(("threshold", "damped"), [(0.02, False), (0.05, True)])
def test_singular_damping_acts_only_below_its_threshold(threshold: float, damped: bool) -> None:
    """At q = 0 (the stretched arm) the gripper's smallest singular value is 0.024: the singular damping
    changes the command only when its threshold lies above that, and then damps it."""
    model = baxter.load("left")
    q = model.neutral()
    model.update(q)
    assert np.linalg.svd(model.frame_jacobian("left_gripper"), compute_uv=False)[-1] == pytest.approx(
        0.0243, abs=1e-3
    )
    target = model.frame_pose("left_gripper")
    target.translation = target.translation + np.array([0.01, 0.0, 0.0])  # along the stretched arm
    qdots = []
    for singular_damping in (0.0, 1e-3):
        task = FramePose("left_gripper", gain=10.0)
        task.set_target(target)
        stack = Stack([[task]], damping=1e-9, singular_damping=singular_damping, singular_threshold=threshold)
        solution = HQP(stack).solve(State(model, q, np.zeros(7), 0.01))
        assert solution.ok
        qdots.append(solution.qdot)
    undamped, with_damping = qdots
    if damped:
        assert np.linalg.norm(with_damping) < 0.9 * np.linalg.norm(undamped)
    else:
        np.testing.assert_allclose(with_damping, undamped, rtol=1e-12, atol=1e-12)


def test_clarabel_reaches_the_optimum_of_a_level_whose_hessian_spans_17_decades() -> None:
    """Five equality rows (norms 0.02 to 310) on seven joints, zero damping, a box that excludes their
    solution: native Clarabel (as the fallback of osqp and proxqp, which fail here) used to stop 8 % above
    the optimum that daqp (active set) reaches; Hypothesis found it in tests/test_hqp_oracle.py."""
    A = np.array(
        [
            [
                0.6784317389876019,
                0.0660197230610297,
                -1.729244720442278,
                0.720494237518437,
                0.1563698122538702,
                0.1965692183147003,
                -0.01841554542372336,
            ],
            [
                -0.012921319337886756,
                0.002659878490886987,
                -0.007490781728932494,
                -0.004315846898169486,
                -0.008177122430866152,
                -1.905206795973438e-05,
                0.006869842082846325,
            ],
            [
                -113.82942041129539,
                -200.52156485936726,
                126.81730887632808,
                -83.47169183963534,
                11.297275816938065,
                12.359620178272619,
                141.08539107956886,
            ],
            [
                0.007755201777641203,
                -0.04038975114452093,
                -0.01716400110337657,
                -0.002208171262500376,
                -0.0019036510881072705,
                -0.010336766502296065,
                0.029404784199643975,
            ],
            [
                -0.3986000638638686,
                0.3490148166709861,
                -0.17527154031151712,
                0.42290689093613154,
                0.9490755396493233,
                0.07435534875185063,
                -0.6817630529549196,
            ],
        ]
    )
    b = np.array([-1.2964274574617982, -0.004363895983311366, -143.8410410338345, 0.019952107946880172,
                  -0.14084754290018733])  # fmt: skip
    half = np.array([2.1324031955318095, 0.3871642693008127, 2.789925007477493, 2.3061512591977027,
                     0.6760641506219252, 1.171167005423967, 0.6674354524507422])  # fmt: skip
    box = FixedBox(lower=-half, upper=half)
    stack = Stack([[FixedRows(name="t", A=A, lower=b, upper=b)]], limits=[box], damping=0.0)
    residuals = {}
    for backend in ("daqp", "clarabel"):
        solution = HQP(stack, backend, closed_form=False, active_set=False, fallback=None).solve(state_for(7))
        assert solution.ok and not solution.message, solution.message
        residuals[backend] = float(np.sum((A @ solution.qdot - b) ** 2))
    assert residuals["daqp"] == pytest.approx(0.0023404027, rel=1e-6)  # (PIQP: 0.00234040277)
    assert residuals["clarabel"] == pytest.approx(residuals["daqp"], rel=1e-6)


@dataclass(eq=False)
class CountingRows(Task):
    """Inequality rows ``x_i ≥ 0.2`` on the first ``count`` joints, as many as the state's time says."""

    def rows(self, state: State) -> Rows:
        count = int(state.t)
        return Rows.inequality(np.eye(3)[:count], np.full(count, 0.2), np.full(count, np.inf))


def test_a_task_whose_row_count_comes_back_reuses_its_layout() -> None:
    pull = FixedRows(name="pull", A=np.eye(3), lower=-np.ones(3), upper=-np.ones(3))
    stack = Stack([[CountingRows(name="rows")], [pull]])
    hqp = HQP(stack)
    for count in [1, 2, 1, 2, 0, 1, 2, 0]:
        state = State(SimpleNamespace(nq=3), np.zeros(3), np.zeros(3), 0.01, float(count))
        solution, fresh = hqp.solve(state), HQP(stack).solve(state)
        assert solution.ok and fresh.ok
        np.testing.assert_allclose(solution.qdot, fresh.qdot, atol=1e-12)
        np.testing.assert_allclose(solution.qdot, [0.2] * count + [-1.0] * (3 - count), atol=1e-6)
    assert len(hqp._known) == 3  # one layout per row count, each derived once
