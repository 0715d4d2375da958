"""A small dense solver for convex quadratic programs with bounds only: min 1/2 x'Hx + c'x, lo <= x <= hi.

The line planner (planning/line.py) casts "the smoothest line through the gate windows and around the
keep-out discs" as such a program: the unknowns are the line's lateral offsets at its nodes, a gate window
or the chosen side of an obstacle is a bound on single nodes, so no general constraint is needed.

Method: primal active set (Nocedal & Wright, Numerical Optimization, 16.5) started from the unconstrained
minimiser clipped to the box (a feasible point whose clipped components start active). Every iterate is
feasible; each iteration solves the free block exactly, takes the longest feasible step toward it and
fixes the bound that blocks, or, at a stationary point of the free block, releases the bound whose
multiplier has the wrong sign. H must be symmetric positive definite. numpy only; no state.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
WARM_PASSES = 6


class QPStatus(StrEnum):
    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"  # some lo > hi: the box is empty
    MAX_ITERATIONS = "max_iterations"  # the returned point is feasible but may not be optimal


@dataclass(frozen=True)
class QPResult:
    x: FloatArray
    status: QPStatus
    iterations: int
    active_lower: npt.NDArray[np.bool_]
    active_upper: npt.NDArray[np.bool_]


def solve_box_qp(H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray, max_iterations: int = 0) -> QPResult:
    """Minimise 1/2 x'Hx + c'x over lo <= x <= hi (infinite bounds allowed); H symmetric positive definite."""
    n = int(c.shape[0])
    if np.any(lo > hi):
        empty = np.zeros(n, dtype=bool)
        return QPResult(np.clip(np.zeros(n), lo, hi), QPStatus.INFEASIBLE, 0, empty, empty)
    if n == 0:
        empty = np.zeros(0, dtype=bool)
        return QPResult(np.zeros(0), QPStatus.OPTIMAL, 0, empty, empty)
    max_iterations = max_iterations or 4 * n + 20
    x_free = np.linalg.solve(H, -c)
    x = np.clip(x_free, lo, hi)
    at_lo = x_free <= lo
    at_hi = (x_free >= hi) & ~at_lo
    fixed = lo == hi
    # warm start: a few primal-dual active-set passes (all violated bounds enter, all wrong-signed ones leave
    # at once); they usually land on the optimal active set, the primal loop below then only confirms it
    for _ in range(WARM_PASSES):
        free = ~(at_lo | at_hi)
        if not free.any():
            break
        act = ~free
        x_try = np.where(at_lo, lo, np.where(at_hi, hi, 0.0))
        rhs = -c[free] - H[np.ix_(free, act)] @ x_try[act] if act.any() else -c[free]
        x_try[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        g = H @ x_try + c
        new_lo = (free & (x_try < lo)) | (at_lo & (fixed | (g > 0.0)))
        new_hi = (free & (x_try > hi)) | (at_hi & (fixed | (g < 0.0)))
        new_hi &= ~new_lo
        done = bool(np.array_equal(new_lo, at_lo) and np.array_equal(new_hi, at_hi))
        at_lo, at_hi = new_lo, new_hi
        if done:
            break
    x = np.clip(np.where(at_lo, lo, np.where(at_hi, hi, x)), lo, hi)
    scale = float(np.max(np.abs(np.diag(H)))) * (1.0 + float(np.max(np.abs(x)))) + float(np.max(np.abs(c)))
    tol_g = 1e-11 * scale
    tol_x = 1e-12 * (1.0 + float(np.max(np.abs(x))))
    status = QPStatus.MAX_ITERATIONS
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007 - the count is returned
        free = ~(at_lo | at_hi)
        step = np.zeros(0)
        if free.any():
            act = ~free
            rhs = -c[free]
            if act.any():
                rhs = rhs - H[np.ix_(free, act)] @ x[act]
            target = np.linalg.solve(H[np.ix_(free, free)], rhs)
            step = target - x[free]
        if step.size == 0 or float(np.max(np.abs(step))) <= tol_x:
            g = H @ x + c
            wrong = np.where(at_lo & ~fixed, -g, 0.0) + np.where(at_hi & ~fixed, g, 0.0)
            i = int(np.argmax(wrong))
            if wrong[i] <= tol_g:
                status = QPStatus.OPTIMAL
                break
            at_lo[i] = False
            at_hi[i] = False
            continue
        idx = np.flatnonzero(free)
        xf = x[idx]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(step < 0.0, (lo[idx] - xf) / step, np.where(step > 0.0, (hi[idx] - xf) / step, np.inf))
        k = int(np.argmin(ratio))
        alpha = float(ratio[k])
        if alpha >= 1.0:
            x[idx] = xf + step
            continue
        alpha = max(alpha, 0.0)
        x[idx] = xf + alpha * step
        j = int(idx[k])
        if step[k] < 0.0:
            x[j] = lo[j]
            at_lo[j] = True
        else:
            x[j] = hi[j]
            at_hi[j] = True
    np.clip(x, lo, hi, out=x)
    return QPResult(x, status, it, at_lo.copy(), at_hi.copy())
