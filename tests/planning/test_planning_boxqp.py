"""The bound-constrained QP solver (planning/boxqp.py) against scipy's bounded least squares, and its KKT."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from planning.boxqp import QPStatus, solve_box_qp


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
