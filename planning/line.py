"""The planned line: the smoothest line y(x) from the skier through the next gate windows, around obstacles.

DESIGN.md section 5: passage points per gate, obstacles as keep-out discs, a desired curvature. The line is
sampled at nodes x_j = x0 + j h along W x (the course runs down the fall line, so y is a function of x).
Two nodes are fixed: the start (the skier's predicted position) and one behind it, placed so that the
start's heading and curvature continue the skier's. The free offsets minimise

    J = sum (second difference)^2 / h^3 + lambda sum (third difference)^2 / h^5 + w sum (crossing - passage)^2
      ~ int kappa^2 dx + lambda int kappa'^2 dx + w sum over gates of the squared miss of the passage point

subject to bounds on single nodes (a box-constrained QP, planning/boxqp.py):
- a gate window: both nodes bracketing the gate's x lie in [lo, hi], so the line crosses the gate line
  inside the window (planning/passages.py: at least ``window_margin_m`` inside either pole); the window of
  the gate expected after the last one in view bounds nothing, its passage term is weighted by
  ``expected_gate_weight``;
- an obstacle's keep-out disc (radius R grown by the robot's half-width and a margin), passed on a chosen
  side: the nodes over the disc lie outside a slightly inflated disc (radius R' = h/4 + sqrt(h^2/16 + R^2))
  on that side of its centre line, the nodes a step beyond it on that side, which keeps every segment of
  the polyline through the nodes out of the disc of radius R (see ``node_radius_m``);
- reach: a bound the skier cannot meet from the start with the curvature bound K (the offset from the
  straight continuation is at most K d^2 / 2 at distance d) is relaxed to that envelope, so no constraint
  asks for more than the skis can do (bounding every node by the envelope was tried: on the closed-loop
  courses it gave gates up too early). A gate whose window had to be relaxed is out of reach: its window is
  widened to ``min_window_margin_m``, then the gate is given up for the next one (``dropped_gate_id``); a
  relaxed disc is reported (``LineStatus.OBSTACLE_TOO_CLOSE``, the line passes as far as it can).

Obstacle method: a lattice over the discrete choice, a line per combination of sides of the obstacles whose
node bounds the unobstructed line would break on both sides (nearest ``max_obstacles``; the bounds, not the
disc itself, so that the line gives way continuously as a disc closes in instead of jumping by R' - R when it
first touches it), each the exact QP optimum for its sides, scored by J, the curvature beyond the bound
expected at the speed the skier will have there, and a hysteresis against switching side from the previous
plan; the cheapest line that clears every disc wins. Unlike a potential-field term (the paper's reference [7]
uses one for null-space motion), no clearance depends on a tuned repulsive gain, there are no local minima
between two discs, and the clearance of the chosen polyline is guaranteed by its constraints (and reported).
Pure functions; the caller keeps the sides.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from functools import lru_cache
from itertools import product

import numpy as np
import numpy.typing as npt

from planning.boxqp import BoxQP, QPStatus
from planning.config import PlannerConfig
from planning.passages import PassageWindow

FloatArray = npt.NDArray[np.float64]
BoundFn = Callable[[FloatArray], FloatArray]
FIXED_NODES = 2
HESSIAN_HALF_BANDWIDTH = 3  # the cost's third differences couple nodes 3 apart (the passage terms 1 apart)
BIG_M = 1.0e6
NO_ID = -1
CLEARANCE_TOLERANCE_M = 1e-9


class LineStatus(StrEnum):
    CLEAR = "clear"  # no obstacle bends the line
    BENT_BY_OBSTACLE = "bent_by_obstacle"  # a keep-out disc bound is active: the line goes round it
    OBSTACLE_TOO_CLOSE = "obstacle_too_close"  # a disc is out of reach or no side works: the line enters it


@dataclass(frozen=True)
class LineStart:
    """The skier at planning time (predicted): position and heading in W, the curvature carved then."""

    x_m: float
    y_m: float
    heading_rad: float
    kappa_1pm: float


@dataclass(frozen=True)
class KeepOut:
    """A keep-out disc: the obstacle grown by the robot's half-width and the margin."""

    obstacle_id: int
    center_w_m: tuple[float, float]
    radius_m: float  # grown


@dataclass(frozen=True)
class LineSettings:
    step_m: float
    curvature_rate_weight_m2: float
    max_slope_deg: float
    max_obstacles: int
    side_hysteresis: float
    curvature_excess_weight: float
    max_horizon_m: float
    passage_weight_1pm3: float
    min_window_margin_m: float
    end_heading_weight_1pm: float = 0.0
    commit_tolerance_m: float = 0.0
    expected_gate_weight: float = 0.0

    @staticmethod
    def from_config(pc: PlannerConfig) -> LineSettings:
        return LineSettings(step_m=pc.grid_step_m, curvature_rate_weight_m2=pc.curvature_rate_weight_m2,
                            max_slope_deg=pc.max_slope_deg, max_obstacles=pc.max_obstacles,
                            side_hysteresis=pc.side_hysteresis, curvature_excess_weight=pc.curvature_excess_weight,
                            max_horizon_m=pc.max_horizon_m, passage_weight_1pm3=pc.passage_weight_1pm3,
                            min_window_margin_m=pc.min_window_margin_m,
                            end_heading_weight_1pm=pc.end_heading_weight_1pm,
                            commit_tolerance_m=pc.side_commit_tolerance_m, expected_gate_weight=pc.expected_gate_weight)


@dataclass(frozen=True)
class PlannedLine:
    """Nodes of the line and their slope and curvature (lists: cheap per-tick interpolation).

    Node 0 lies one step behind the start (it carries the start's heading and curvature); the line is the
    polyline through the nodes, which is what the keep-out clearance holds for.
    """

    x0_m: float
    step_m: float
    y_m: list[float]
    slope: list[float]
    kappa_1pm: list[float]
    status: LineStatus
    sides: dict[int, int]  # obstacle id -> +1 passed on its left (line above it), -1 on its right
    cost: float
    min_keepout_margin_m: float  # least (distance of the polyline to a disc centre - grown radius); inf: none
    qp_iterations: int
    dropped_gate_id: int = NO_ID  # the first gate, given up as out of reach (NO_ID: none)
    unreachable_gate_ids: tuple[int, ...] = ()  # windows the reach envelope had to relax

    @property
    def x_end_m(self) -> float:
        return self.x0_m + self.step_m * (len(self.y_m) - 1)

    def xs(self) -> FloatArray:
        return self.x0_m + self.step_m * np.arange(len(self.y_m), dtype=np.float64)

    def _locate(self, x_m: float) -> tuple[int, float]:
        u = (x_m - self.x0_m) / self.step_m
        n = len(self.y_m) - 1
        if u <= 0.0:
            return 0, 0.0
        if u >= n:
            return n - 1, 1.0
        j = int(u)
        return j, u - j

    def y_at(self, x_m: float) -> float:
        """The polyline through the nodes; beyond its ends, its end slopes."""
        if x_m > self.x_end_m:
            return self.y_m[-1] + self.slope[-1] * (x_m - self.x_end_m)
        if x_m < self.x0_m:
            return self.y_m[0] + self.slope[0] * (x_m - self.x0_m)
        j, f = self._locate(x_m)
        return self.y_m[j] + f * (self.y_m[j + 1] - self.y_m[j])

    def slope_at(self, x_m: float) -> float:
        j, f = self._locate(x_m)
        return self.slope[j] + f * (self.slope[j + 1] - self.slope[j])

    def kappa_at(self, x_m: float) -> float:
        if x_m > self.x_end_m:
            return 0.0
        j, f = self._locate(x_m)
        return self.kappa_1pm[j] + f * (self.kappa_1pm[j + 1] - self.kappa_1pm[j])


# ------------------------------------------------------------------------------------------ geometry


@lru_cache(maxsize=256)
def _hessian(n: int, step_m: float, weight_m2: float) -> FloatArray:
    d2 = np.zeros((max(n - 2, 0), n))
    for i in range(n - 2):
        d2[i, i:i + 3] = (1.0, -2.0, 1.0)
    d3 = np.zeros((max(n - 3, 0), n))
    for i in range(n - 3):
        d3[i, i:i + 4] = (-1.0, 3.0, -3.0, 1.0)
    q: FloatArray = (d2.T @ d2 / step_m**3 + weight_m2 * (d3.T @ d3) / step_m**5).astype(np.float64)
    q.setflags(write=False)
    return q


def polyline_margin_m(xs: FloatArray, ys: FloatArray, center: tuple[float, float], radius_m: float) -> float:
    """Least distance from ``center`` to the polyline (xs, ys), minus ``radius_m``."""
    px, py = xs[:-1], ys[:-1]
    dx, dy = np.diff(xs), np.diff(ys)
    cx, cy = center
    ll = dx * dx + dy * dy
    t = np.clip(((cx - px) * dx + (cy - py) * dy) / np.where(ll > 0.0, ll, 1.0), 0.0, 1.0)
    ex, ey = px + t * dx - cx, py + t * dy - cy
    return float(np.sqrt(np.min(ex * ex + ey * ey))) - radius_m


def node_radius_m(radius_m: float, step_m: float) -> float:
    """Radius R' such that a segment of horizontal extent ``step_m`` whose ends lie outside the disc of radius R'
    and on one side of its centre line stays outside the disc of radius R.

    The worst such segment has both ends on the R' circle, one at the circle's leftmost (or rightmost) point:
    its length is sqrt(2 R' h) and its least distance to the centre sqrt(R'^2 - R' h / 2); that equals R for
    R' = h/4 + sqrt(h^2/16 + R^2).
    """
    return 0.25 * step_m + math.sqrt(step_m * step_m / 16.0 + radius_m * radius_m)


def _disc_bounds(xs: FloatArray, step_m: float, disc: KeepOut) -> tuple[npt.NDArray[np.bool_], FloatArray]:
    """(nodes the disc constrains, their least offset from the centre line on the chosen side)."""
    ox = disc.center_w_m[0]
    rn = node_radius_m(disc.radius_m, step_m)
    dx = np.abs(xs - ox)
    mask = dx < rn + step_m
    mask[:FIXED_NODES] = False
    half = np.sqrt(np.maximum(rn * rn - dx * dx, 0.0))
    return mask, half


# ------------------------------------------------------------------------------------------ the problem


@dataclass
class _Problem:
    xs: FloatArray
    fixed: FloatArray
    P: FloatArray
    b: FloatArray
    const: float
    lo: FloatArray
    hi: FloatArray
    reach_lo: FloatArray
    reach_hi: FloatArray
    window_nodes: dict[int, list[int]]


def _problem(start: LineStart, windows: list[PassageWindow], x_end_m: float, settings: LineSettings,
             reach_kappa_1pm: float) -> _Problem:
    """Grid, fixed nodes, cost y'Py - 2 b'y + const, the window bounds and the reach envelope."""
    h = settings.step_m
    length = min(max(x_end_m - start.x_m, FIXED_NODES * h), settings.max_horizon_m)
    n = math.ceil(length / h) + 2
    xs: FloatArray = start.x_m + h * np.arange(-1, n - 1, dtype=np.float64)
    max_slope = math.tan(math.radians(settings.max_slope_deg))
    s0 = max(-max_slope, min(max_slope, math.tan(start.heading_rad)))
    y0 = start.y_m
    sec3 = (1.0 + s0 * s0) ** 1.5
    fixed = np.array([y0 - h * s0 + 0.5 * h * h * start.kappa_1pm * sec3, y0])  # behind the start, the start
    P = _hessian(n, h, settings.curvature_rate_weight_m2).copy()
    if settings.end_heading_weight_1pm > 0.0 and n >= FIXED_NODES + 2:
        # the line ends along the fall line (W x): past the last gate in view the next one lies across it
        e = settings.end_heading_weight_1pm / (h * h)
        P[n - 2, n - 2] += e
        P[n - 2, n - 1] -= e
        P[n - 1, n - 2] -= e
        P[n - 1, n - 1] += e
    b = np.zeros(n)
    const = 0.0
    lo = np.full(n, -BIG_M)
    hi = np.full(n, BIG_M)
    window_nodes: dict[int, list[int]] = {}
    for w in windows:
        u = (w.x_m - float(xs[0])) / h
        j = math.floor(u)
        if j + 1 >= n or j < FIXED_NODES - 1:
            continue  # at or behind the start: nothing left to plan for this gate
        nodes = [k for k in (j, j + 1) if k >= FIXED_NODES]
        wgt = settings.passage_weight_1pm3 * w.weight
        if w.expected:  # the gate after the last one in view: a pull toward its passage point, no bound
            wgt *= settings.expected_gate_weight
        else:
            for k in nodes:
                lo[k] = max(lo[k], w.lo_y_m)
                hi[k] = min(hi[k], w.hi_y_m)
            window_nodes[w.gate_id] = nodes
        f = u - j
        a0, a1 = 1.0 - f, f  # the crossing's interpolation weights on nodes j, j + 1
        P[j, j] += wgt * (a0 * a0)
        P[j, j + 1] += wgt * (a0 * a1)
        P[j + 1, j] += wgt * (a1 * a0)
        P[j + 1, j + 1] += wgt * (a1 * a1)
        wy = wgt * w.passage_w_m[1]
        b[j] += wy * a0
        b[j + 1] += wy * a1
        const += wgt * w.passage_w_m[1] ** 2
    d = xs - start.x_m
    straight = y0 + s0 * d
    reach = 0.5 * reach_kappa_1pm * sec3 * d * d
    return _Problem(xs=xs, fixed=fixed, P=P, b=b, const=const, lo=lo, hi=hi, reach_lo=straight - reach,
                    reach_hi=straight + reach, window_nodes=window_nodes)


def plan_line(start: LineStart, windows: list[PassageWindow], keepouts: list[KeepOut], x_end_m: float,
              settings: LineSettings, kappa_bound: BoundFn, reach_kappa_1pm: float,
              previous_sides: dict[int, int] | None = None, commit_distance_m: float = 0.0) -> PlannedLine:
    """The cheapest line over the side combinations of the obstacles the unobstructed line would hit.

    An obstacle whose side was chosen before (``previous_sides``) and which lies within ``commit_distance_m``
    ahead of the start keeps that side: only if no line on the committed sides clears the discs, less
    ``settings.commit_tolerance_m``, are the other sides tried (a late switch asks for a curvature reversal
    the skis cannot carve in time; the committed side is kept at the cost of part of the margin).

    ``kappa_bound`` maps node x to the curvature the line should stay within there (the speed grows
    downhill): curvature beyond it is penalised. ``reach_kappa_1pm`` is the curvature of the reach envelope.
    When the first gate's window is out of reach it is widened to ``min_window_margin_m`` from the poles,
    then, if another gate follows, dropped (``dropped_gate_id``).
    """
    prev = previous_sides or {}
    committed = {d.obstacle_id: prev[d.obstacle_id] for d in keepouts
                 if d.obstacle_id in prev and d.center_w_m[0] - start.x_m <= commit_distance_m}
    line = _best_line(start, windows, keepouts, x_end_m, settings, kappa_bound, reach_kappa_1pm, prev, committed,
                      NO_ID)
    if not windows or windows[0].gate_id not in line.unreachable_gate_ids:
        return line
    w0 = windows[0]
    wide = w0.widened(settings.min_window_margin_m)
    line = _best_line(start, [wide, *windows[1:]], keepouts, x_end_m, settings, kappa_bound, reach_kappa_1pm,
                      prev, committed, NO_ID)
    if w0.gate_id not in line.unreachable_gate_ids or len(windows) < 2:
        return line
    return _best_line(start, windows[1:], keepouts, x_end_m, settings, kappa_bound, reach_kappa_1pm, prev,
                      committed, w0.gate_id)


def _best_line(start: LineStart, windows: list[PassageWindow], keepouts: list[KeepOut], x_end_m: float,
               settings: LineSettings, kappa_bound: BoundFn, reach_kappa_1pm: float, prev: dict[int, int],
               committed: dict[int, int], dropped_gate_id: int) -> PlannedLine:
    """The unobstructed line if it needs no side of any disc; else the best line of the search that keeps the
    ``committed`` sides, and only if that finds no line clear within ``commit_tolerance_m``, of the search over
    every side."""
    lattice = _lattice(start, windows, keepouts, x_end_m, settings, kappa_bound, reach_kappa_1pm, prev,
                       dropped_gate_id)
    base, unsided = lattice.solve({})
    if base is None:  # the windows alone are inconsistent (cannot happen for windows at distinct x)
        return _straight_line(lattice.problem.xs, lattice.problem.fixed, settings.step_m, dropped_gate_id)
    if not unsided:
        return base
    lock = {k: s for k, s in committed.items() if k in lattice.discs}
    best, fallback = lattice.search(unsided, lock)
    if best is None and lock and (fallback is None
                                  or fallback.min_keepout_margin_m < -settings.commit_tolerance_m):
        best, fallback_free = lattice.search(unsided, {})
        if fallback is None or (fallback_free is not None
                                and fallback_free.min_keepout_margin_m > fallback.min_keepout_margin_m):
            fallback = fallback_free
    if best is not None:
        return best
    return fallback if fallback is not None else base


# ------------------------------------------------------------------------------------------ the side lattice

BoolArray = npt.NDArray[np.bool_]
DiscBounds = tuple[BoolArray, FloatArray]  # ``_disc_bounds``: the nodes a disc constrains, their least offset
SidesKey = tuple[tuple[int, int], ...]  # a side combination as ``tuple(sides.items())``


@dataclass
class _Lattice:
    """The side combinations of one planning problem: each solved once (the searches with and without the
    committed sides meet), all on one factorisation of the QP."""

    start: LineStart
    settings: LineSettings
    problem: _Problem
    qp: BoxQP
    bound: FloatArray  # the curvature the line should stay within at the nodes
    relevant: list[KeepOut]  # the discs over the grid
    discs: dict[int, DiscBounds]  # their node bounds, by obstacle id
    sticky: set[int]  # the obstacles whose side chosen before (``prev``) holds with ``side_hysteresis``
    prev: dict[int, int]
    dropped_gate_id: int
    no_disc: BoolArray  # nodes bounded by a disc, before any is (never written: compared by identity)
    solved: dict[SidesKey, tuple[PlannedLine | None, list[int]]]  # the combinations solved so far

    def solve(self, sides: dict[int, int]) -> tuple[PlannedLine | None, list[int]]:
        """(the line on these sides, None if their bounds are inconsistent; the discs without a side whose node
        bounds it breaks on both sides), each combination computed once."""
        key = tuple(sides.items())
        known = self.solved.get(key)
        if known is None:
            known = self.solved[key] = self._compute(sides)
        return known[0], list(known[1])

    def _compute(self, sides: dict[int, int]) -> tuple[PlannedLine | None, list[int]]:
        """The QP optimum within the windows and the sided discs' node bounds (relaxed to the reach envelope),
        scored, and measured against every disc."""
        pr = self.problem
        lo, hi, by_disc_lo, by_disc_hi = _side_bounds(pr.lo, pr.hi, self.relevant, self.discs, sides, self.no_disc)
        relax_lo = lo > pr.reach_hi
        relax_hi = hi < pr.reach_lo
        lo = np.where(relax_lo, pr.reach_hi, lo)
        hi = np.where(relax_hi, pr.reach_lo, hi)
        res = self.qp.solve(lo[FIXED_NODES:], hi[FIXED_NODES:])
        if res.status is QPStatus.INFEASIBLE:
            return None, []
        y = np.concatenate([pr.fixed, res.x])
        cost, kappa, slope = self._score(y, sides)
        margins = {d.obstacle_id: polyline_margin_m(pr.xs, y, d.center_w_m, d.radius_m) for d in self.relevant}
        hit = [k for k, m in margins.items() if m < -CLEARANCE_TOLERANCE_M]
        # a disc without a side needs one unless the line meets one side's node bounds already: a line that
        # clears the disc itself but not the bounds would jump by the bounds' inflation once it is given a side
        unsided = [d.obstacle_id for d in self.relevant if d.obstacle_id not in sides
                   and not _meets_a_side(y, d.center_w_m[1], *self.discs[d.obstacle_id])]
        relaxed = relax_lo | relax_hi
        unreachable = (tuple(g for g, nodes in pr.window_nodes.items() if relaxed[nodes].any()) if relaxed.any()
                       else ())
        no_disc = self.no_disc
        bent = (by_disc_lo is not no_disc or by_disc_hi is not no_disc) and bool(
            ((res.active_lower & by_disc_lo[FIXED_NODES:]) | (res.active_upper & by_disc_hi[FIXED_NODES:])).any())
        status = LineStatus.BENT_BY_OBSTACLE if bent else LineStatus.CLEAR
        if hit:
            status = LineStatus.OBSTACLE_TOO_CLOSE
        line = PlannedLine(x0_m=float(pr.xs[0]), step_m=self.settings.step_m, y_m=y.tolist(), slope=slope.tolist(),
                           kappa_1pm=kappa.tolist(), status=status,
                           sides={k: v for k, v in sides.items() if k in self.sticky}, cost=cost,
                           min_keepout_margin_m=min(margins.values()) if margins else math.inf,
                           qp_iterations=res.iterations, dropped_gate_id=self.dropped_gate_id,
                           unreachable_gate_ids=unreachable)
        return line, unsided

    def _score(self, y: FloatArray, sides: dict[int, int]) -> tuple[float, FloatArray, FloatArray]:
        """(J, plus the curvature beyond the bound, times the hysteresis if a sticky side changed; the nodes'
        curvature and slope)."""
        pr, settings = self.problem, self.settings
        h = settings.step_m
        cost = max(float(y @ pr.P @ y - 2.0 * pr.b @ y) + pr.const, 0.0)
        kappa, slope = _curvature(y, h, self.start.kappa_1pm)
        excess = np.maximum(np.abs(kappa) - self.bound, 0.0)
        cost += settings.curvature_excess_weight * float(excess @ excess) * h
        if any(self.prev.get(k, s) != s for k, s in sides.items() if k in self.sticky):
            cost *= 1.0 + settings.side_hysteresis
        return cost, kappa, slope

    def search(self, unsided: list[int], lock: dict[int, int]) -> tuple[PlannedLine | None, PlannedLine | None]:
        """(cheapest clear line, widest-margin line that enters a disc) over the combinations that keep the sides
        in ``lock``: of the discs ``unsided`` (the unobstructed line's), then of those the lines found need too,
        nearest ``max_obstacles`` of them, for up to three rounds."""
        considered: list[int] = []
        best: PlannedLine | None = None
        fallback: PlannedLine | None = None
        found = list(unsided)
        for _round in range(3):
            new = [k for k in found if k not in considered]
            if not new:
                break
            considered = _nearest([*considered, *new], self.relevant, self.settings.max_obstacles)
            found = []
            for combo in product((1, -1), repeat=len(considered)):
                sides = dict(zip(considered, combo))
                if any(sides.get(k, s) != s for k, s in lock.items()):
                    continue
                line, line_unsided = self.solve(sides)
                if line is None:
                    continue
                found.extend(k for k in line_unsided if k not in found)
                if line.status is LineStatus.OBSTACLE_TOO_CLOSE:
                    if fallback is None or line.min_keepout_margin_m > fallback.min_keepout_margin_m:
                        fallback = line
                elif best is None or _preference(line) < _preference(best):
                    best = line
            if best is not None:
                break
        return best, fallback


def _lattice(start: LineStart, windows: list[PassageWindow], keepouts: list[KeepOut], x_end_m: float,
             settings: LineSettings, kappa_bound: BoundFn, reach_kappa_1pm: float, prev: dict[int, int],
             dropped_gate_id: int) -> _Lattice:
    """The problem (``_problem``) with its QP factorised, the discs over the grid with their node bounds, and the
    obstacles whose earlier side is sticky."""
    pr = _problem(start, windows, x_end_m, settings, reach_kappa_1pm)
    xs, P = pr.xs, pr.P
    H = 2.0 * P[FIXED_NODES:, FIXED_NODES:]
    c = 2.0 * (P[FIXED_NODES:, :FIXED_NODES] @ pr.fixed - pr.b[FIXED_NODES:])
    qp = BoxQP(H, c, HESSIAN_HALF_BANDWIDTH)  # one factorisation, shared by the side combinations
    bound = kappa_bound(xs)
    relevant = [d for d in keepouts
                if d.center_w_m[0] + d.radius_m >= xs[1] and d.center_w_m[0] - d.radius_m <= xs[-1]]
    # a side chosen before is sticky only up to the last gate in view, or the gate expected after it (beyond
    # that the line is a guess: the gate after may call for the other side)
    committed_x = windows[-1].x_m if windows else -math.inf
    return _Lattice(start=start, settings=settings, problem=pr, qp=qp, bound=bound, relevant=relevant,
                    discs={d.obstacle_id: _disc_bounds(xs, settings.step_m, d) for d in relevant},
                    sticky={d.obstacle_id for d in relevant if d.center_w_m[0] <= committed_x}, prev=prev,
                    dropped_gate_id=dropped_gate_id, no_disc=np.zeros(xs.shape[0], dtype=bool), solved={})


def _side_bounds(lo: FloatArray, hi: FloatArray, relevant: list[KeepOut], discs: dict[int, DiscBounds],
                 sides: dict[int, int], no_disc: BoolArray) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray]:
    """(lo, hi) with the node bounds of each disc given a side (+1: above it, -1: below it), and the nodes whose
    lower and upper bound a disc raised or lowered (``no_disc`` itself where no disc did)."""
    by_disc_lo = by_disc_hi = no_disc
    for d in relevant:
        side = sides.get(d.obstacle_id)
        if side is None:
            continue
        mask, half = discs[d.obstacle_id]
        oy = d.center_w_m[1]
        if side > 0:
            need = np.where(mask, oy + half, -BIG_M)
            by_disc_lo = by_disc_lo | (need > lo)
            lo = np.maximum(lo, need)
        else:
            need = np.where(mask, oy - half, BIG_M)
            by_disc_hi = by_disc_hi | (need < hi)
            hi = np.minimum(hi, need)
    return lo, hi, by_disc_lo, by_disc_hi


def _straight_line(xs: FloatArray, fixed: FloatArray, step_m: float, dropped_gate_id: int) -> PlannedLine:
    """The straight line on from the two fixed nodes, reported as entering a disc at infinite cost."""
    y = fixed[1] + (fixed[1] - fixed[0]) / step_m * (xs - xs[1])
    kappa, slope = _curvature(y, step_m, 0.0)
    return PlannedLine(x0_m=float(xs[0]), step_m=step_m, y_m=y.tolist(), slope=slope.tolist(), kappa_1pm=kappa.tolist(),
                       status=LineStatus.OBSTACLE_TOO_CLOSE, sides={}, cost=math.inf, min_keepout_margin_m=-math.inf,
                       qp_iterations=0, dropped_gate_id=dropped_gate_id)


def _meets_a_side(y: FloatArray, center_y_m: float, mask: npt.NDArray[np.bool_], half: FloatArray) -> bool:
    """Whether the nodes ``y`` lie outside the disc's node bounds on one side of its centre line."""
    ym = y[mask]
    hm = half[mask]
    tol = CLEARANCE_TOLERANCE_M
    return bool(np.all(ym >= center_y_m + hm - tol) or np.all(ym <= center_y_m - hm + tol))


def _preference(line: PlannedLine) -> tuple[int, float]:
    """Side combinations compare first by the gates they leave out of reach, then by cost (a cheaper line
    that gives a gate up must not win over one that still makes it)."""
    return len(line.unreachable_gate_ids), line.cost


def _nearest(ids: list[int], relevant: list[KeepOut], count: int) -> list[int]:
    by_id = {d.obstacle_id: d for d in relevant}
    ordered = sorted(set(ids), key=lambda k: (by_id[k].center_w_m[0], k))
    return ordered[:count]


def _curvature(y: FloatArray, step_m: float, kappa0: float) -> tuple[FloatArray, FloatArray]:
    """Curvature and slope at the nodes from central differences (ends: one-sided slope, end curvature held)."""
    n = y.shape[0]
    slope = np.empty(n)
    kappa = np.empty(n)
    if n >= 3:
        slope[1:-1] = (y[2:] - y[:-2]) / (2.0 * step_m)
        d2 = (y[2:] - 2.0 * y[1:-1] + y[:-2]) / step_m**2
        kappa[1:-1] = d2 / (1.0 + slope[1:-1] ** 2) ** 1.5
        slope[0] = (y[1] - y[0]) / step_m
        slope[-1] = (y[-1] - y[-2]) / step_m
        kappa[0] = kappa0
        kappa[-1] = kappa[-2]
    else:
        slope[:] = (y[-1] - y[0]) / step_m if n > 1 else 0.0
        kappa[:] = 0.0
    return kappa, slope
