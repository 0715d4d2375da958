"""A small solver for convex quadratic programs with bounds only: min 1/2 x'Hx + c'x, lo <= x <= hi.

The line planner (planning/line.py) casts "the smoothest line through the gate windows and around the
keep-out discs" as such a program: the unknowns are the line's lateral offsets at its nodes, a gate window
or the chosen side of an obstacle is a bound on single nodes, so no general constraint is needed.

Method: primal active set (Nocedal & Wright, Numerical Optimization, 16.5) started from the unconstrained
minimiser clipped to the box (a feasible point whose clipped components start active). Every iterate is
feasible; each iteration solves the free block exactly, takes the longest feasible step toward it and
fixes the bound that blocks, or, at a stationary point of the free block, releases the bound whose
multiplier has the wrong sign. H must be symmetric positive definite.

The free blocks are solved by LAPACK's banded Cholesky (``dpbsv``): the planner's H is banded (second and
third differences: half-bandwidth 3), and so is every principal submatrix of a banded matrix (the entry
coupling two free nodes vanishes unless they lie within the band of each other in the full H). A dense H
works too, as a band as wide as the matrix. ``BoxQP`` prepares one H and c (the band and the unconstrained
minimiser) for several boxes, as the planner's lattice of obstacle sides asks; ``solve_box_qp`` is the
one-shot form. No state beyond the prepared problem.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt
from scipy.linalg import lapack

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]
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


def half_bandwidth(H: FloatArray) -> int:
    """The largest |i - j| with H[i, j] != 0 (0 for a diagonal or empty matrix)."""
    n = int(H.shape[0])
    if n == 0:
        return 0
    offset = np.arange(n)
    return int(np.abs(offset[:, None] - offset[None, :])[H != 0.0].max(initial=0))


def _dense_solve(A: FloatArray, rhs: FloatArray) -> FloatArray:
    """LU with partial pivoting: the fallback for a block that is not positive definite to working precision."""
    z: FloatArray = np.asarray(np.linalg.solve(A, rhs), dtype=np.float64)
    return z


class BoxQP:
    """min 1/2 x'Hx + c'x for one H (symmetric positive definite) and c, over the boxes given to ``solve``.

    ``bandwidth`` is H's half-bandwidth (found from H when None; an understated one gives wrong answers).
    The minimiser over a free block depends only on which components are free and where the others are held:
    each one computed is kept (the planner's boxes for different obstacle sides share most active sets).
    """

    def __init__(self, H: FloatArray, c: FloatArray, bandwidth: int | None = None) -> None:
        self._n = n = int(c.shape[0])
        self._H: FloatArray = np.ascontiguousarray(H, dtype=np.float64)
        self._c = c
        self._flat: FloatArray = self._H.reshape(-1)
        self._bandwidth = bw = min(half_bandwidth(H) if bandwidth is None else bandwidth, max(n - 1, 0))
        self._memo: dict[tuple[bytes, bytes], tuple[FloatArray, IntArray]] = {}
        if n == 0:
            self._x_free = np.zeros(0)
            self._scale_h = self._scale_c = 0.0
            return
        self._scale_h = float(np.abs(np.diagonal(self._H)).max())
        self._scale_c = float(np.abs(c).max())
        ab = np.zeros((bw + 1, n), order="F")  # LAPACK lower band storage: ab[k, j] = H[j + k, j]
        for k in range(bw + 1):
            ab[k, :n - k] = np.diagonal(self._H, -k)
        x_free = self._factor_solve(ab, -c)
        self._x_free = x_free if x_free is not None else _dense_solve(self._H, -c)
        self._memo[(b"\x01" * n, b"\x00" * (8 * n))] = (self._x_free, np.arange(n))  # all free, none held

    @staticmethod
    def _factor_solve(ab: FloatArray, rhs: FloatArray) -> FloatArray | None:
        """Banded Cholesky solve (``ab`` is overwritten); None if the matrix is not positive definite to
        working precision."""
        _, z, info = lapack.dpbsv(ab, rhs, lower=1, overwrite_ab=1)
        return np.asarray(z, dtype=np.float64) if info == 0 else None

    def _block_solve(self, idx: IntArray, rhs: FloatArray) -> FloatArray:
        """The solution of H[idx, idx] z = rhs (``idx`` increasing, not empty)."""
        n = self._n
        m = int(idx.shape[0])
        bw = min(self._bandwidth, m - 1)
        flat = self._flat
        ab = np.empty((bw + 1, m), order="F")
        ab[0] = flat[idx * (n + 1)]
        for k in range(1, bw + 1):
            ab[k, :m - k] = flat[idx[k:] * n + idx[:m - k]]
            ab[k, m - k:] = 0.0
        z = self._factor_solve(ab, rhs)
        return z if z is not None else _dense_solve(self._H[np.ix_(idx, idx)], rhs)

    def _free_minimiser(self, lo: FloatArray, hi: FloatArray, at_lo: BoolArray, at_hi: BoolArray,
                        free: BoolArray) -> tuple[FloatArray, IntArray]:
        """(x: the active components at their bounds, the free ones minimising over the free block; the free
        indices). ``free`` is ~(at_lo | at_hi) and has a component."""
        x = np.where(at_lo, lo, np.where(at_hi, hi, 0.0))
        key = (free.tobytes(), x.tobytes())
        known = self._memo.get(key)
        if known is None:
            idx = free.nonzero()[0]
            rhs = -self._c[idx] if idx.shape[0] == self._n else -(self._c + self._H.dot(x))[idx]
            known = self._memo[key] = (self._block_solve(idx, rhs), idx)
        z, idx = known
        x[idx] = z
        return x, idx

    def solve(self, lo: FloatArray, hi: FloatArray, max_iterations: int = 0) -> QPResult:
        """Minimise over lo <= x <= hi (infinite bounds allowed)."""
        n = self._n
        H, c = self._H, self._c
        if (lo > hi).any():
            empty = np.zeros(n, dtype=bool)
            return QPResult(np.clip(np.zeros(n), lo, hi), QPStatus.INFEASIBLE, 0, empty, empty)
        if n == 0:
            empty = np.zeros(0, dtype=bool)
            return QPResult(np.zeros(0), QPStatus.OPTIMAL, 0, empty, empty)
        max_iterations = max_iterations or 4 * n + 20
        x_free = self._x_free
        x = np.clip(x_free, lo, hi)
        at_lo = x_free <= lo
        at_hi = (x_free >= hi) & ~at_lo
        if not (at_lo.any() or at_hi.any()):  # the unconstrained minimiser is inside the box: what the passes
            return QPResult(x, QPStatus.OPTIMAL, 1, at_lo, at_hi)  # below would confirm in one iteration
        fixed = lo == hi
        # warm start: a few primal-dual active-set passes (all violated bounds enter, all wrong-signed ones leave
        # at once); they usually land on the optimal active set, the primal loop below then only confirms it
        for _ in range(WARM_PASSES):
            free = ~(at_lo | at_hi)
            if not free.any():
                break
            x_try, _idx = self._free_minimiser(lo, hi, at_lo, at_hi, free)
            g = H.dot(x_try) + c
            new_lo = (free & (x_try < lo)) | (at_lo & (fixed | (g > 0.0)))
            new_hi = (free & (x_try > hi)) | (at_hi & (fixed | (g < 0.0)))
            new_hi &= ~new_lo
            done = new_lo.tobytes() == at_lo.tobytes() and new_hi.tobytes() == at_hi.tobytes()
            at_lo, at_hi = new_lo, new_hi
            if done:
                break
        x = np.where(at_lo, lo, np.where(at_hi, hi, x)).clip(lo, hi)
        x_scale = 1.0 + float(np.abs(x).max())
        tol_g = 1e-11 * (self._scale_h * x_scale + self._scale_c)
        tol_x = 1e-12 * x_scale
        status = QPStatus.MAX_ITERATIONS
        it = 0
        for it in range(1, max_iterations + 1):  # noqa: B007 - the count is returned
            free = ~(at_lo | at_hi)
            step = np.zeros(0)
            idx = np.zeros(0, dtype=np.intp)
            if free.any():
                target, idx = self._free_minimiser(lo, hi, at_lo, at_hi, free)
                step = target[idx] - x[idx]
            if step.size == 0 or float(np.abs(step).max()) <= tol_x:
                g = H.dot(x) + c
                wrong = np.where(at_lo & ~fixed, -g, 0.0) + np.where(at_hi & ~fixed, g, 0.0)
                i = int(wrong.argmax())
                if wrong[i] <= tol_g:
                    status = QPStatus.OPTIMAL
                    break
                at_lo[i] = False
                at_hi[i] = False
                continue
            xf = x[idx]
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(step < 0.0, (lo[idx] - xf) / step, np.where(step > 0.0, (hi[idx] - xf) / step, np.inf))
            k = int(ratio.argmin())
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


def solve_box_qp(H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray, max_iterations: int = 0,
                 bandwidth: int | None = None) -> QPResult:
    """Minimise 1/2 x'Hx + c'x over lo <= x <= hi (infinite bounds allowed); H symmetric positive definite,
    of half-bandwidth ``bandwidth`` (found from H when None)."""
    if np.any(lo > hi):
        n = int(c.shape[0])
        empty = np.zeros(n, dtype=bool)
        return QPResult(np.clip(np.zeros(n), lo, hi), QPStatus.INFEASIBLE, 0, empty, empty)
    return BoxQP(H, c, bandwidth).solve(lo, hi, max_iterations)
