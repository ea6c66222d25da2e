"""QP backends (taskctl.backends): agreement, warm-started updates, kept workspaces, failures, silence."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from taskctl.backends import NATIVE, make_backend

pytestmark = pytest.mark.filterwarnings("ignore:Clarabel.rs terminated:UserWarning")

NAMES = [*NATIVE, "qpsolvers:daqp", "qpsolvers:clarabel"]


def random_qp(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, ...]:
    M = rng.normal(size=(n, n))
    H = M @ M.T + 0.1 * np.eye(n)
    g = rng.normal(size=n)
    A = rng.normal(size=(m, n))
    half = rng.uniform(0.2, 1.0, n)
    centre = A @ rng.uniform(-half, half)  # feasible by construction
    lower, upper = centre - rng.uniform(0, 1, m), centre + rng.uniform(0, 1, m)
    lower[rng.random(m) < 0.3] = -np.inf
    upper[rng.random(m) < 0.3] = np.inf
    return H, g, A, lower, upper, -half, half


def objective(H: np.ndarray, g: np.ndarray, x: np.ndarray) -> float:
    return 0.5 * x @ H @ x + g @ x


@pytest.mark.parametrize("name", NAMES)
def test_backends_agree_with_daqp_and_keep_their_workspace(name: str) -> None:
    rng = np.random.default_rng(5)
    backend, reference = make_backend(name), make_backend("daqp")
    for n, m in [(7, 5)] * 10 + [(9, 3)] * 5 + [(7, 0)] * 3:  # same size (updates), a new size, no rows
        qp = random_qp(rng, n, m)
        x, ok = backend.solve(*qp)
        x_ref, ok_ref = reference.solve(*qp)
        assert ok and ok_ref
        H, g, A, lower, upper, box_lo, box_hi = qp
        tol = 1e-5 if "osqp" in name or "clarabel" in name else 1e-7
        assert objective(H, g, x) == pytest.approx(objective(H, g, x_ref), abs=tol)
        assert np.all(A @ x >= lower - tol) and np.all(A @ x <= upper + tol)
        assert np.all(x >= box_lo - tol) and np.all(x <= box_hi + tol)


@pytest.mark.parametrize("name", NAMES)
def test_an_infeasible_problem_is_reported_not_raised(name: str) -> None:
    H, g = np.eye(2), np.zeros(2)
    A = np.array([[1.0, 0.0]])  # x0 ≥ 2 but the box says x0 ≤ 1
    x, ok = make_backend(name).solve(H, g, A, np.array([2.0]), np.array([np.inf]), -np.ones(2), np.ones(2))
    assert not ok


def related_qps(rng: np.random.Generator, n: int, m: int, steps: int) -> Iterator[tuple[np.ndarray, ...]]:
    """A sequence of feasible QPs of one structure (which sides are free stays), each a perturbation of the
    one before, as the ticks of a controller give."""
    H, g, A, lower, upper, box_lo, box_hi = random_qp(rng, n, m)
    for _ in range(steps):
        M = rng.normal(scale=0.05, size=(n, n))
        yield H + M @ M.T, g + rng.normal(scale=0.3, size=n), A, lower, upper, box_lo, box_hi


@pytest.mark.parametrize("name", NAMES)
def test_unconstrained_problems_are_solved(name: str) -> None:
    H, g = np.diag([2.0, 4.0]), np.array([2.0, -4.0])
    free = np.full(2, np.inf)
    x, ok = make_backend(name).solve(H, g, np.zeros((0, 2)), np.zeros(0), np.zeros(0), -free, free)
    assert ok
    np.testing.assert_allclose(x, [-1.0, 1.0], atol=1e-6)


def test_clarabel_updates_its_kept_solver_and_agrees_with_a_fresh_one() -> None:
    rng = np.random.default_rng(3)
    backend, kept = make_backend("clarabel"), None
    for qp in related_qps(rng, 7, 4, 20):
        x, ok = backend.solve(*qp)
        x_fresh, ok_fresh = make_backend("clarabel").solve(*qp)
        assert ok and ok_fresh
        np.testing.assert_allclose(x, x_fresh, atol=1e-6)
        kept = kept or backend._solver
        assert backend._solver is kept
    backend.solve(*next(related_qps(rng, 7, 4, 1)))  # another structure: a new solver
    assert backend._solver is not kept


def test_daqp_updates_box_only_problems_in_its_kept_workspace() -> None:
    rng = np.random.default_rng(8)
    backend, reference, kept = make_backend("daqp"), make_backend("clarabel"), None
    for H, g, _, _, _, box_lo, box_hi in related_qps(rng, 7, 0, 30):
        qp = (H, g, np.zeros((0, 7)), np.zeros(0), np.zeros(0), box_lo, box_hi)
        (x, ok), (x_ref, ok_ref) = backend.solve(*qp), reference.solve(*qp)
        assert ok and ok_ref
        np.testing.assert_allclose(x, x_ref, atol=1e-6)
        kept = kept or backend._model
        assert backend._model is kept


def test_proxqp_warm_starts_give_optima_not_stale_multipliers() -> None:
    """Box-only, badly conditioned levels (eigenvalues 2e-5 … 5, as the HQP's first QP level): with a warm
    start, ProxQP reports success at points up to 1e-2 worse than the optimum unless complementarity is
    checked."""
    backend, reference = make_backend("proxqp"), make_backend("daqp")
    for seed in range(5):
        rng = np.random.default_rng(seed)
        Q, _ = np.linalg.qr(rng.normal(size=(7, 7)))
        H = Q @ np.diag(np.geomspace(2e-5, 5.0, 7)) @ Q.T
        g, half = rng.normal(scale=5.0, size=7), np.full(7, 1.5)
        backend.reset()
        for _ in range(300):
            g = g + rng.normal(scale=0.5, size=7)
            qp = (H, g, np.zeros((0, 7)), np.zeros(0), np.zeros(0), -half, half)
            x, ok = backend.solve(*qp)
            if ok:
                assert objective(H, g, x) <= objective(H, g, reference.solve(*qp)[0]) + 1e-6


@pytest.mark.parametrize("name", NATIVE)
def test_levels_pinned_to_a_sliver_are_mostly_solved(name: str) -> None:
    """One variable confined to a sliver 2.6e-9 wide by rows widened by 1e-9 (as the HQP's fixed rows do):
    ProxQP used to call most of these infeasible."""
    A = np.array([[-0.174], [0.026], [-0.609], [0.0057], [0.771], [-0.057], [-0.018]])
    lower = np.array([-1.48, -1e-9, -3.0, -1.5, -8.0, -1e-9, -8.0])
    upper = np.array([1.52, 3.0, 1e-9, 1e-9, 1e-9, 8.0, 1e-9])
    free = np.array([np.inf])
    rng = np.random.default_rng(4)
    backend, solved = make_backend(name), 0
    for _ in range(50):
        A_k, g = A + rng.normal(scale=0.01, size=A.shape), np.array([5.28 + rng.normal(scale=0.3)])
        x, ok = backend.solve(np.array([[1.01]]), g, A_k, lower, upper, -free, free)
        if ok:
            solved += 1
            assert x[0] == pytest.approx(1e-9 / A_k[2, 0], abs=1e-7)  # on row 2's side a·x ≤ 1e-9, a < 0
    assert solved >= 40


def test_osqp_prints_nothing(capfd: pytest.CaptureFixture[str]) -> None:
    """OSQP 1.1 prints "Polishing not needed" on an optimum with no active row, through sys.stdout."""
    backend = make_backend("osqp")
    no_rows, wide = (np.zeros((0, 2)), np.zeros(0), np.zeros(0)), np.full(2, 10.0)
    for shift in (0.0, 0.1, 0.2):  # a set-up, then updates
        assert backend.solve(np.eye(2), np.full(2, shift), *no_rows, -wide, wide)[1]
    rng = np.random.default_rng(1)
    for _ in range(3):
        backend.solve(*random_qp(rng, 5, 2))
    assert capfd.readouterr().out == ""


def test_reset_forgets_the_workspace() -> None:
    backend = make_backend("proxqp")
    qp = random_qp(np.random.default_rng(2), 4, 2)
    x1, _ = backend.solve(*qp)
    backend.reset()
    x2, _ = backend.solve(*qp)
    np.testing.assert_allclose(x1, x2, atol=1e-8)


@pytest.mark.parametrize("name", ["nope", "qpsolvers:nope"])
def test_unknown_backends(name: str) -> None:
    with pytest.raises(ValueError):
        make_backend(name)
