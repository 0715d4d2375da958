"""The bound-constrained QP solver (planning/boxqp.py) against scipy's bounded least squares, and its KKT."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from planning.boxqp import BoxQP, QPStatus, half_bandwidth, solve_box_qp


def objective(H: np.ndarray, c: np.ndarray, x: np.ndarray) -> float:
    return float(0.5 * x @ H @ x + c @ x)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 40), banded=st.booleans())
def test_matches_scipy_bounded_least_squares(seed: int, n: int, banded: bool) -> None:
    rng = np.random.default_rng(seed)
    if banded:  # like the line planner: second and third differences plus a small ridge
        d2 = np.diff(np.eye(n + 3), 2, axis=0)[:, 3:]
        H = d2.T @ d2 + 1e-3 * np.eye(n)
    else:
        A = rng.normal(size=(n + 2, n))
        H = A.T @ A + 0.1 * np.eye(n)
    c = rng.normal(scale=3.0, size=n)
    lo = rng.normal(size=n) - rng.uniform(0.0, 1.0, n)
    hi = lo + rng.uniform(0.0, 2.0, n)
    free = rng.random(n) < 0.3
    lo[free], hi[free] = -1e6, 1e6
    res = solve_box_qp(H, c, lo, hi)
    assert res.status is QPStatus.OPTIMAL
    assert np.all(res.x >= lo) and np.all(res.x <= hi)
    # scipy: min 1/2 |L' x + L^-1 c|^2 with H = L L'
    L = np.linalg.cholesky(H)
    ref = lsq_linear(L.T, -np.linalg.solve(L, c), bounds=(lo, hi), method="bvls", tol=1e-12)
    f_ours, f_ref = objective(H, c, res.x), objective(H, c, ref.x)
    assert f_ours <= f_ref + 1e-8 * (1.0 + abs(f_ref))
    # KKT: the gradient vanishes on free variables and points outward at active bounds
    g = H @ res.x + c
    scale = 1e-7 * (1.0 + np.abs(c).max() + np.abs(H).max() * (1.0 + np.abs(res.x).max()))
    inside = (res.x > lo + 1e-9) & (res.x < hi - 1e-9)
    assert np.all(np.abs(g[inside]) <= scale)
    assert np.all(g[res.x <= lo + 1e-9] >= -scale)
    assert np.all(g[res.x >= hi - 1e-9] <= scale)


def test_empty_box_is_reported() -> None:
    res = solve_box_qp(np.eye(2), np.zeros(2), np.array([0.0, 1.0]), np.array([1.0, 0.0]))
    assert res.status is QPStatus.INFEASIBLE


def test_unconstrained_minimum_and_fixed_variables() -> None:
    H = np.array([[2.0, 0.0], [0.0, 4.0]])
    c = np.array([-2.0, -4.0])  # minimum at (1, 1)
    res = solve_box_qp(H, c, np.array([-5.0, 3.0]), np.array([5.0, 3.0]))
    assert res.status is QPStatus.OPTIMAL
    assert np.allclose(res.x, [1.0, 3.0], atol=1e-12)


def _line_like(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A planner-like problem: second and third differences (half-bandwidth 3) and windows as bounds."""
    d2 = np.diff(np.eye(n + 3), 2, axis=0)[:, 3:]
    d3 = np.diff(np.eye(n + 3), 3, axis=0)[:, 3:]
    H = 8.0 * d2.T @ d2 + 2.0 * d3.T @ d3 + 1e-2 * np.eye(n)
    c = rng.normal(scale=2.0, size=n)
    lo = np.full(n, -1e6)
    hi = np.full(n, 1e6)
    nodes = rng.choice(n, size=min(n, 6), replace=False)
    lo[nodes] = rng.normal(size=nodes.size)
    hi[nodes] = lo[nodes] + rng.uniform(0.0, 0.5, nodes.size)
    return H, c, lo, hi


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 60))
def test_banded_solve_matches_dense_lu(seed: int, n: int) -> None:
    """The banded Cholesky path agrees with a dense LU active-set reference to round-off."""
    rng = np.random.default_rng(seed)
    H, c, lo, hi = _line_like(n, rng)
    assert half_bandwidth(H) == min(3, n - 1)
    res = solve_box_qp(H, c, lo, hi, bandwidth=3)
    ref = solve_box_qp(H, c, lo, hi, bandwidth=n - 1)  # a band as wide as the matrix: plain Cholesky
    assert res.status is QPStatus.OPTIMAL and ref.status is QPStatus.OPTIMAL
    # the optimum is unique (H positive definite): compare with an independent solve on its active set
    act = res.active_lower | res.active_upper
    x = np.where(res.active_lower, lo, np.where(res.active_upper, hi, 0.0))
    free = ~act
    if free.any():
        x[free] = np.linalg.solve(H[np.ix_(free, free)], -c[free] - H[np.ix_(free, act)] @ x[act])
    assert np.allclose(res.x, x, rtol=0.0, atol=1e-8)
    assert np.allclose(res.x, ref.x, rtol=0.0, atol=1e-8)
    assert np.array_equal(res.active_lower, ref.active_lower) and np.array_equal(res.active_upper, ref.active_upper)


def test_prepared_problem_reuses_and_matches_one_shot() -> None:
    """``BoxQP`` solved over several boxes gives what the one-shot solver gives for each."""
    rng = np.random.default_rng(7)
    H, c, lo, hi = _line_like(40, rng)
    qp = BoxQP(H, c, 3)
    for shift in (0.0, 0.3, -0.3, 0.0):
        a = qp.solve(lo + shift, hi + shift)
        b = solve_box_qp(H, c, lo + shift, hi + shift)
        assert a.status is b.status is QPStatus.OPTIMAL
        assert np.array_equal(a.x, b.x) and a.iterations == b.iterations
        assert np.array_equal(a.active_lower, b.active_lower) and np.array_equal(a.active_upper, b.active_upper)


def test_unconstrained_minimiser_inside_the_box() -> None:
    rng = np.random.default_rng(3)
    H, c, _, _ = _line_like(20, rng)
    res = solve_box_qp(H, c, np.full(20, -1e6), np.full(20, 1e6))
    assert res.status is QPStatus.OPTIMAL and res.iterations == 1
    assert not res.active_lower.any() and not res.active_upper.any()
    assert np.allclose(H @ res.x + c, 0.0, atol=1e-8)


def test_indefinite_block_falls_back_to_lu() -> None:
    """Not positive definite (outside the contract): the LU fallback still solves the free block."""
    H = np.array([[1.0, 2.0], [2.0, 1.0]])
    res = solve_box_qp(H, np.array([-3.0, -3.0]), np.full(2, -1e6), np.full(2, 1e6))
    assert np.allclose(H @ res.x, [3.0, 3.0])


def test_half_bandwidth() -> None:
    assert half_bandwidth(np.zeros((0, 0))) == 0
    assert half_bandwidth(np.eye(4)) == 0
    A = np.eye(5)
    A[4, 1] = A[1, 4] = 0.5
    assert half_bandwidth(A) == 3
