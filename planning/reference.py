"""The omniscient reference line of a course: with every gate, obstacle and terrain height known and the robot's
own physical limits, the best line y(x) and speed profile v(x) through the gates. It is the upper bound on what
any perception + planner can achieve: a gate the reference cannot pass, nothing can.

Physics (the simulator's point-mass interaction model, sim/interaction.py, carving case; per unit mass, along
the snow arc length s, E = v^2):

    dE/ds = 2 (g_t - mu_k hypot(g_n + E k_n, E kappa - g_y) - (rho CdA / 2m) E)             speed
    |E kappa - g_y| <= edge_grip (g_n + E k_n)                                                grip
    E |kappa| <= a_lat  (planner.max_lateral_accel_mps2),  |kappa| <= 1 / Howe's radius at the maximum edging
    v |d kappa / ds| <= (2 v_leg / leg spacing) max_theta d kappa / d theta                  curvature rate

with g_t, g_y, g_n gravity's components along the heading, across it (in the snow plane, left) and into the
snow (from the terrain gradient), k_n the terrain's normal curvature along the heading and kappa the curvature
the skis carve in the snow plane; the horizontal line's curvature is kappa_h = kappa n_z / cos^3(pitch) (the
simulator's heading rate). The robot has no brakes; a skid (Coulomb sideslip) is the only way to dissipate more
than friction and drag, and its braking and turning share one friction circle. The edge force of a skid acts
across the skis, so the robot must balance it like a turn's: the circle's radius is the grip's or the stability
bound's, the smaller:

    a_brake^2 + (E kappa - g_y)^2 <= min(edge_grip (g_n + E k_n), a_lat)^2                   skid braking

Method: the classic two-step quasi-steady-state minimum-time scheme (line for given speeds, speeds along the
line), iterated; every line is evaluated and the best kept (``solve_reference``: the phases in detail):

1. curvature bounds at each node from a speed profile: kappa_max(x) = min(ski bound, min(stability, grip) / v^2)
   (the grip bound is signed: gravity across the slope helps one way and hinders the other);
2. the line y(x) on a grid along W x (``planner.reference.grid_step_m``), one mixed-integer linear programme
   (scipy.optimize.milp, HiGHS). Lexicographically, by weights (one gate outweighs everything else, a metre of
   clearance outweighs any saving of time): the gates passed (a binary per gate, "missed": its window
   constraint is enforced by big-M when 0), the clearance to the obstacles (a binary per obstacle for its side,
   big-M, and a shortfall below ``obstacle_margin_m``), then time (L1 terms on the curvature, the turn in rad,
   and on the lateral travel). Constraints: curvature as the second difference, bounded by the speed's bounds
   with the previous line's slope and heading for the (1 + y'^2)^1.5 and snow-plane factors; the curvature
   rate bounded at the previous line's speed; the footprint's keep-out (rectangle at the previous line's
   heading, grown by the disc and the margin) every 0.1 m along x over each obstacle; |y| <= the usable half
   width; the start position, heading and zero curvature fixed. An MILP rather than the planner's QP lattice
   over obstacle sides (planning/line.py): the gate choice is discrete too ("give this gate up to pass the next
   two") and HiGHS proves the optimum over all gate and side combinations at once. Its cost is the branching,
   so it is avoided where it cannot change the answer: every gate passed is tried first as an LP (the optimum
   whenever it is feasible), obstacles that a line planned without them passes well to one side keep that side
   (the MILP decides the others), and later iterations keep the decisions (LPs), adding back a gate given up
   where an LP admits it;
3. the speed along the new line: a forward pass from the start speed with the physics above (exact
   exponential integration of the drag term, friction at the step's midpoint); with skid braking
   (``planner.reference.skid_braking``), a backward pass from the curvature-limited speeds (ski, stability,
   grip, curvature rate) braking with the friction circle's remainder, and v = the smaller.

The line is then evaluated exactly: the curvature of the polyline (three-point circles) at the final speeds
against its bounds, each gate's window crossing (linear between nodes, the simulator's test between ticks),
the clearance of the skis' footprint rectangle (each segment's heading) to each disc every 0.1 m along x.
A gate is reachable when the line crosses its window and the curvature from the previous gate stays within
the bounds.

Optimistic approximations (all in favour of the robot, so that the reference stays an upper bound):
- the skier is a point mass on the carving model: no stability index beyond the v^2 kappa bound, no dead time
  or lag of the curvature, no fall, the edging rate of the legs at full speed;
- the lateral grip's lower speed bound (a traverse too steep to hold at low speed) is dropped;
- skid braking reaches the whole friction circle at once, with the kinetic friction still counted on top;
- the curvature-rate bound of a node is the gentler of its two segments', and the evaluation lets the
  curvature exceed its bounds by ``CURVATURE_TOLERANCE`` (2 %: the MILP's factors are the previous line's);
- the MILP's footprint keep-out takes the previous line's heading (the evaluation takes the line's own);
- with skid braking the gates are decided at the start speed's bounds (any speed can be shed before a turn);
  without, the geometry is planned at the straight run's speeds (no line on the slope is faster) and a gate
  given up is tried again as the line's own speeds widen the bounds.
The time is the least certain figure: a line either carves at its own speeds or brakes where its bounds
demand, so a line that would brake a little at one gate to carve faster elsewhere may be missed.
Not optimistic, and said so: the line is a function y(x) (headings within 90 deg of the fall line, enough for
a slalom); the line and the speeds are iterated, not optimised jointly, and obstacles passed well to one side
by the line without them keep that side (the best iterate is kept, not a proven joint optimum); the polyline
is the line (1 m steps: its chords cut a 6.5 m arc by about 2 cm).

Pure functions on records (units in the field names); no clock, file or random state.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix

from autoski.foundation.physics import carving_curvature
from autoski.foundation.records import AirConfig, RobotConfig, SkiConfig, SnowConfig
from planning.config import PlannerConfig, ReferenceConfig
from planning.limits import nominal_depth_m, ski_kappa_max_1pm
from planning.speed import LineGeometry, SpeedModel, forward_energy, line_geometry
from planning.terrain import SnowFrame, TerrainField, TerrainGrid, snow_frame

FloatArray = npt.NDArray[np.float64]

CURVATURE_TOLERANCE = 0.02
"""The evaluation lets the line's curvature exceed its bounds by this fraction (the MILP's linearised factors)."""
MARGIN_TOLERANCE_M = 1e-6
"""A gate is in its window when the margin is >= -this (the MILP's feasibility tolerance)."""
OBSTACLE_SAMPLE_M = 0.1
"""The footprint's clearance is required (MILP) and measured (evaluation) every this along x."""
STRAIGHT_1PM = 1e-4
"""A line whose curvature stays below this (radius 10 km) is straight (its tightest radius is reported as inf)."""
CONVERGED_M = 0.05
"""The iterations stop when the line moves less than this."""
MIN_PLAN_SPEED_MPS = 0.5
"""The curvature-rate bound of the MILP is taken at no less than this speed."""
SHORTFALL_TOLERANCE_M = 1e-3
"""Obstacle sides fixed from the line without obstacles are kept when they give up no more clearance than this
(the MILP's gap allows tiny shortfalls)."""
ENUMERATED_SIDES = 2
"""Up to this many obstacle sides left open are decided by one LP per combination instead of the MILP."""
MILP_TIME_LIMIT_S = 5.0
MILP_REL_GAP = 1e-3
CURVATURE_COST = 1.0
"""Cost of one radian of turning (the L1 curvature term of the time proxy)."""
LATERAL_COST_PER_M = 0.05
"""Cost of one metre travelled across the fall line (the path-length term of the time proxy, L1)."""
CLEARANCE_COST_PER_M = 1.0e4
"""Cost of one metre of clearance shortfall, against one radian of turning (clearance before time)."""


# ---- records ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReferenceStart:
    """The start: mid-ski point, heading from the fall line (positive left), speed along the snow."""

    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float


@dataclass(frozen=True)
class ReferenceGate:
    """A gate: poles at (x_m, y_m +- width_m / 2); passed when the mid-ski point crosses x = x_m between them."""

    x_m: float
    y_m: float
    width_m: float


@dataclass(frozen=True)
class ReferenceObstacle:
    """A disc; a collision when the skis' footprint rectangle overlaps it."""

    x_m: float
    y_m: float
    radius_m: float


@dataclass(frozen=True, eq=False)
class ReferenceProblem:
    """The whole course: start state, gates in order, obstacles, finish line, the usable |y| of the mid-ski point
    and the terrain."""

    start: ReferenceStart
    finish_x_m: float
    gates: tuple[ReferenceGate, ...]
    obstacles: tuple[ReferenceObstacle, ...]
    y_limit_m: float
    terrain: TerrainGrid


@dataclass(frozen=True)
class ReferenceLimits:
    """The robot's physical limits the reference respects (the same numbers as the simulator and the planner)."""

    mass_kg: float
    kappa_ski_max_1pm: float
    lateral_accel_max_mps2: float
    edge_grip: float
    friction_coefficient: float
    drag_coefficient_kgpm: float
    kappa_rate_max_1pmps: float
    footprint_half_width_m: float
    footprint_half_length_m: float

    @staticmethod
    def from_config(*, robot: RobotConfig, ski: SkiConfig, snow: SnowConfig, air: AirConfig, planner: PlannerConfig,
                    max_edging_rad: float) -> ReferenceLimits:
        """The limits of this robot, ski, snow and air; ``max_edging_rad``: the controller's maximum edging (the
        edging the leg stroke reaches caps it). The curvature rate: the edging rate of the legs moving against
        each other at full speed (2 v_leg / spacing) times the steepest d kappa / d theta up to that edging."""
        edging = min(max_edging_rad, robot.max_edging_rad)
        depth = nominal_depth_m(robot, snow)
        thetas = np.linspace(0.0, edging, 2001)
        kappas = np.array([carving_curvature(ski, float(t), depth) for t in thetas])
        dkdtheta = float(np.max(np.diff(kappas) / np.diff(thetas)))
        edging_rate = 2.0 * robot.leg_speed_limit_mps / robot.leg_spacing_m
        return ReferenceLimits(
            mass_kg=robot.mass_kg,
            kappa_ski_max_1pm=ski_kappa_max_1pm(robot=robot, ski=ski, snow=snow, max_edging_rad=max_edging_rad),
            lateral_accel_max_mps2=planner.max_lateral_accel_mps2,
            edge_grip=snow.edge_grip,
            friction_coefficient=snow.friction_coefficient,
            drag_coefficient_kgpm=0.5 * air.density_kgpm3 * air.drag_area_m2,
            kappa_rate_max_1pmps=dkdtheta * edging_rate,
            footprint_half_width_m=robot.footprint_half_width_m(ski),
            footprint_half_length_m=0.5 * ski.length_m,
        )


class ReferenceResult(StrEnum):
    ALL_GATES = "all_gates"  # every gate reachable, no obstacle touched
    GATES_MISSED = "gates_missed"  # some gate out of reach for this robot
    COLLISION = "collision"  # every gate reachable, but only through an obstacle
    STOPPED = "stopped"  # the speed falls to zero before the finish
    FAILED = "failed"  # the solver found no line (message says why)


@dataclass(frozen=True)
class GateFeasibility:
    """One gate on the reference line. ``margin_m``: distance of the crossing inside the nearer pole (negative:
    outside the window); ``tightest_radius_m``: the smallest radius of the line from the previous gate (or the
    start) to this one (inf: straight)."""

    index: int
    reachable: bool
    y_m: float
    margin_m: float
    speed_mps: float
    tightest_radius_m: float
    curvature_feasible: bool


@dataclass(frozen=True, eq=False)
class ReferenceLine:
    """The reference: nodes along W x with their snow arc length, speed, carved curvature (signed, + left), the
    curvature bound in the direction of the turn at that speed, and the time; per gate its feasibility;
    ``iterations``: the iteration that found this line (0 when none ran)."""

    x_m: FloatArray
    y_m: FloatArray
    s_m: FloatArray
    speed_mps: FloatArray
    kappa_1pm: FloatArray
    kappa_max_1pm: FloatArray
    t_s: FloatArray
    gates: tuple[GateFeasibility, ...]
    gates_passed: int
    min_obstacle_clearance_m: float
    finish_time_s: float
    max_speed_mps: float
    result: ReferenceResult
    message: str
    iterations: int

    def speed_at(self, x_m: float | FloatArray) -> FloatArray:
        """The reference speed at ``x_m`` (linear between nodes, held beyond the ends)."""
        return np.asarray(np.interp(np.asarray(x_m, dtype=float), self.x_m, self.speed_mps), dtype=float)

    @property
    def all_gates_reachable(self) -> bool:
        return all(g.reachable for g in self.gates)


# ---- geometry ---------------------------------------------------------------------------------------------


def footprint_clearance_m(x: FloatArray, y: FloatArray, heading: FloatArray, half_length_m: float,
                          half_width_m: float, obstacle: ReferenceObstacle) -> FloatArray:
    """Distance from the skis' rectangle (centre x, y, heading) to the obstacle's disc (negative: overlap); the
    simulator's test, vectorised."""
    return _rect_clearance(x, y, heading, half_length_m, half_width_m, obstacle.x_m, obstacle.y_m, obstacle.radius_m)


def _rect_clearance(x: FloatArray, y: FloatArray, heading: FloatArray, half_length_m: float, half_width_m: float,
                    ox: FloatArray | float, oy: FloatArray | float, radius: FloatArray | float) -> FloatArray:
    c, s = np.cos(heading), np.sin(heading)
    dx, dy = ox - x, oy - y
    lx = np.abs(c * dx + s * dy)
    ly = np.abs(c * dy - s * dx)
    qx = np.maximum(lx - half_length_m, 0.0)
    qy = np.maximum(ly - half_width_m, 0.0)
    outside = np.hypot(qx, qy)
    inside = -np.minimum(half_length_m - lx, half_width_m - ly)
    return np.asarray(np.where(outside > 0.0, outside, inside) - radius)


# ---- speed ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Bounds:
    lo: FloatArray  # carved curvature bounds at the nodes at the given speeds
    hi: FloatArray


def _curvature_bounds(e: FloatArray, snow: SnowFrame, limits: ReferenceLimits) -> _Bounds:
    """The carved curvature allowed at E = v^2: ski, stability and grip (the grip's lower speed bound dropped)."""
    ks = limits.kappa_ski_max_1pm
    with np.errstate(divide="ignore", invalid="ignore"):
        stab = np.where(e > 0.0, limits.lateral_accel_max_mps2 / e, np.inf)
        grip = limits.edge_grip * np.maximum(snow.g_n + e * snow.k_n, 0.0)
        hi_grip = np.where(e > 0.0, (snow.g_y + grip) / e, np.inf)
        lo_grip = np.where(e > 0.0, (snow.g_y - grip) / e, -np.inf)
    hi = np.minimum(np.minimum(ks, stab), hi_grip)
    lo = np.maximum(np.maximum(-ks, -stab), lo_grip)
    return _Bounds(lo=lo, hi=hi)


def _speed_caps(kappa: FloatArray, dkds: FloatArray, snow: SnowFrame, limits: ReferenceLimits) -> FloatArray:
    """The largest E = v^2 at each node for its curvature: stability, grip and curvature rate."""
    n = len(kappa)
    cap = np.full(n, np.inf)
    ak = np.abs(kappa)
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.where(ak > 0.0, limits.lateral_accel_max_mps2 / ak, cap)
        mu = limits.edge_grip
        for sign in (1.0, -1.0):  # sign (E kappa - g_y) <= mu (g_n + E k_n)
            a = sign * kappa - mu * snow.k_n
            b = mu * snow.g_n + sign * snow.g_y
            cap = np.where(a > 0.0, np.minimum(cap, np.maximum(b / a, 0.0)), cap)
        rate = limits.kappa_rate_max_1pmps
        cap = np.where(dkds > 0.0, np.minimum(cap, (rate / dkds) ** 2), cap)
    return np.asarray(cap)


def _backward(cap: FloatArray, ds: FloatArray, g_t: FloatArray, kappa: FloatArray, g_y: FloatArray, g_n: FloatArray,
              k_n: FloatArray, limits: ReferenceLimits) -> FloatArray:
    """The largest E at each node from which the skier can still meet every cap ahead, braking by skidding with
    the friction circle's remainder on top of friction and drag (Heun steps backward)."""
    n = len(cap)
    out = np.empty(n)
    kd = limits.drag_coefficient_kgpm / limits.mass_kg
    mu = limits.friction_coefficient
    grip = limits.edge_grip
    dsl, gtl, kl, gyl, gnl, knl = (a.tolist() for a in (ds, g_t, kappa, g_y, g_n, k_n))
    capl = cap.tolist()
    e = capl[-1]
    out[-1] = e

    a_stab = limits.lateral_accel_max_mps2

    def decel(ev: float, j: int) -> float:
        load = max(gnl[j] + ev * knl[j], 0.0)
        lat = ev * kl[j] - gyl[j]
        edge = min(grip * load, a_stab)  # the edge force across the skis: the grip's and the robot's balance's
        brake = math.sqrt(max(edge * edge - lat * lat, 0.0))
        return float(2.0 * (mu * math.hypot(load, lat) + kd * ev + brake - gtl[j]))

    for j in range(n - 2, -1, -1):
        if math.isinf(e):
            e_prev = math.inf
        else:
            d0 = decel(e, j)
            ep = max(e + d0 * dsl[j], 0.0)
            e_prev = max(e + 0.5 * (d0 + decel(ep, j)) * dsl[j], 0.0)
        e = min(capl[j], e_prev)
        out[j] = e
    return out


# ---- evaluation -------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Evaluated:
    line: ReferenceLine
    key: tuple[int, float, float]  # gates passed, clearance up to the margin, -finish time: larger is better
    carved_mps: FloatArray  # the forward pass alone (no skid braking): the speeds a carved run would reach


def _evaluate(problem: ReferenceProblem, limits: ReferenceLimits, settings: ReferenceConfig, field: TerrainField,
              x: FloatArray, y: FloatArray, iterations: int) -> _Evaluated:
    geo = line_geometry(x, y, problem.start.heading_rad)
    node = snow_frame(field, x, y, geo.node_heading)
    mx, my = 0.5 * (x[1:] + x[:-1]), 0.5 * (y[1:] + y[:-1])
    seg = snow_frame(field, mx, my, geo.seg_heading)
    kappa = geo.kappa_h * node.conv
    ds = geo.seg_horizontal_m * seg.stretch
    dk = np.abs(np.diff(kappa)) / ds
    dkds = np.empty_like(kappa)  # the gentler of the two segments at each node (optimistic)
    dkds[0] = dk[0] if len(dk) else 0.0
    dkds[-1] = dk[-1] if len(dk) else 0.0
    if len(dk) > 1:
        dkds[1:-1] = np.minimum(dk[:-1], dk[1:])
    kseg = 0.5 * (kappa[1:] + kappa[:-1])
    args = (ds, seg.g_t, kseg, seg.g_y, seg.g_n, seg.k_n, limits)
    e0 = problem.start.speed_mps**2
    model = SpeedModel(limits.friction_coefficient, limits.drag_coefficient_kgpm / limits.mass_kg)
    e_carved = forward_energy(e0, *args[:-1], model)
    if settings.skid_braking:
        cap = _speed_caps(kappa, dkds, node, limits)
        e = forward_energy(e0, *args[:-1], model, cap=_backward(cap, *args))
    else:
        e = e_carved
    v = np.sqrt(e)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    vsum = v[1:] + v[:-1]
    with np.errstate(divide="ignore"):
        dt = np.where(vsum > 0.0, 2.0 * ds / vsum, np.inf)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    # exact checks at the final speeds
    bounds = _curvature_bounds(e, node, limits)
    tol = CURVATURE_TOLERANCE
    bad = (kappa > bounds.hi + tol * np.abs(bounds.hi) + 1e-9) | (kappa < bounds.lo - tol * np.abs(bounds.lo) - 1e-9)
    bad |= v * dkds > limits.kappa_rate_max_1pmps * (1.0 + tol) + 1e-9
    kmax = np.where(kappa >= 0.0, bounds.hi, -bounds.lo)
    kmax = np.maximum(np.where(kappa == 0.0, np.minimum(bounds.hi, -bounds.lo), kmax), 0.0)
    stopped_at = math.inf
    zero = (v[1:] == 0.0) & (v[:-1] == 0.0)
    if np.any(zero):
        stopped_at = float(x[int(np.argmax(zero))])
    gates: list[GateFeasibility] = []
    prev_x = problem.start.x_m
    for k, g in enumerate(problem.gates):
        yg = float(np.interp(g.x_m, x, y))
        margin = 0.5 * g.width_m - abs(yg - g.y_m)
        approach = (x > prev_x) & (x <= g.x_m)
        if not np.any(approach):
            approach = np.abs(x - g.x_m) == np.min(np.abs(x - g.x_m))
        kmax_app = float(np.max(np.abs(kappa[approach])))
        curv_ok = not bool(np.any(bad[approach] | (x[approach] > stopped_at)))
        reachable = margin >= -MARGIN_TOLERANCE_M and curv_ok and g.x_m < stopped_at
        gates.append(GateFeasibility(index=k, reachable=bool(reachable), y_m=yg, margin_m=float(margin),
                                     speed_mps=float(np.interp(g.x_m, x, v)),
                                     tightest_radius_m=1.0 / kmax_app if kmax_app > STRAIGHT_1PM else math.inf,
                                     curvature_feasible=curv_ok))
        prev_x = g.x_m
    clearance = _clearance(problem, limits, x, y)
    passed = sum(g.reachable for g in gates)
    finish_t = float(np.interp(problem.finish_x_m, x, t)) if math.isinf(stopped_at) else math.inf
    if passed < len(gates):
        result, message = ReferenceResult.GATES_MISSED, f"{len(gates) - passed} of {len(gates)} gates out of reach"
    elif not math.isinf(stopped_at):
        result, message = ReferenceResult.STOPPED, f"the speed falls to zero at x = {stopped_at:.1f} m"
    elif clearance < 0.0:
        result, message = ReferenceResult.COLLISION, f"every gate, but through an obstacle ({clearance:.2f} m)"
    else:
        result, message = ReferenceResult.ALL_GATES, "every gate reachable"
    line = ReferenceLine(x_m=x, y_m=y, s_m=s, speed_mps=v, kappa_1pm=kappa, kappa_max_1pm=kmax, t_s=t,
                         gates=tuple(gates), gates_passed=passed, min_obstacle_clearance_m=clearance,
                         finish_time_s=finish_t, max_speed_mps=float(np.max(v)), result=result, message=message,
                         iterations=iterations)
    key = (passed, min(clearance, settings.obstacle_margin_m), -finish_t)
    return _Evaluated(line=line, key=key, carved_mps=np.sqrt(e_carved))


def _dense(x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Points every OBSTACLE_SAMPLE_M along x on the polyline, with the heading of their segment."""
    n = max(2, math.ceil((x[-1] - x[0]) / OBSTACLE_SAMPLE_M) + 1)
    xd = np.linspace(x[0], x[-1], n)
    idx = np.clip(np.searchsorted(x, xd, side="right") - 1, 0, len(x) - 2)
    yd = np.interp(xd, x, y)
    heading = np.arctan2(y[idx + 1] - y[idx], x[idx + 1] - x[idx])
    return xd, yd, heading


def _clearance(problem: ReferenceProblem, limits: ReferenceLimits, x: FloatArray, y: FloatArray) -> float:
    if not problem.obstacles:
        return math.inf
    xd, yd, hd = _dense(x, y)
    return min(float(np.min(footprint_clearance_m(xd, yd, hd, limits.footprint_half_length_m,
                                                  limits.footprint_half_width_m, o))) for o in problem.obstacles)


# ---- the line: one MILP -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Decisions:
    """The MILP's binaries: per gate 1 = missed; per obstacle 1 = passed on its left (+y), 0 = right; NaN: free
    (a binary of the MILP); ``None`` for the gates: all free."""

    missed: FloatArray | None
    sides: FloatArray


@dataclass(frozen=True)
class _LineSolution:
    y: FloatArray | None
    decisions: _Decisions | None
    shortfall_m: FloatArray | None  # per obstacle: the clearance given up
    message: str
    cost: float = math.inf


class _Rows:
    """Sparse rows lb <= A z <= ub, collected as triplets."""

    def __init__(self) -> None:
        self.r: list[npt.NDArray[np.int64]] = []
        self.c: list[npt.NDArray[np.int64]] = []
        self.v: list[FloatArray] = []
        self.lb: list[FloatArray] = []
        self.ub: list[FloatArray] = []
        self.count = 0

    def add(self, cols: npt.NDArray[np.int64], vals: FloatArray, lb: FloatArray, ub: FloatArray) -> None:
        """``cols`` and ``vals`` (rows, terms); one row per first index."""
        rows, terms = cols.shape
        idx = np.repeat(np.arange(self.count, self.count + rows), terms)
        self.r.append(idx)
        self.c.append(cols.ravel().astype(np.int64))
        self.v.append(vals.ravel())
        self.lb.append(np.broadcast_to(lb, (rows,)).astype(float))
        self.ub.append(np.broadcast_to(ub, (rows,)).astype(float))
        self.count += rows

    def constraint(self, nvars: int) -> LinearConstraint:
        a = coo_matrix((np.concatenate(self.v), (np.concatenate(self.r), np.concatenate(self.c))),
                       shape=(self.count, nvars)).tocsr()
        return LinearConstraint(a, np.concatenate(self.lb), np.concatenate(self.ub))


@dataclass(frozen=True)
class _Keepout:
    """One obstacle's keep-out at sample abscissae: the node left of each sample and the fraction to the next,
    and the lateral offsets (a, b) from the obstacle's centre between which the footprint comes closer than the
    margin to the disc."""

    node: npt.NDArray[np.int64]
    frac: FloatArray
    a: FloatArray
    b: FloatArray


def _keepouts(limits: ReferenceLimits, margin_m: float, obstacles: tuple[ReferenceObstacle, ...], x: FloatArray,
              prev_y: FloatArray) -> list[_Keepout | None]:
    """Every OBSTACLE_SAMPLE_M along x over each obstacle, the footprint at the previous iterate's heading there:
    a scan across the slice, then bisection on each edge (the keep-out is convex, its slice one interval, and
    the scan's ends at +-reach lie outside it). None: the line's nodes never come near the obstacle."""
    hl, hw = limits.footprint_half_length_m, limits.footprint_half_width_m
    h = float(x[1] - x[0])
    parts: list[tuple[int, FloatArray]] = []
    for k, o in enumerate(obstacles):
        reach = hl + hw + o.radius_m + margin_m
        xs = np.arange(math.ceil((o.x_m - reach - x[0]) / OBSTACLE_SAMPLE_M),
                       math.floor((o.x_m + reach - x[0]) / OBSTACLE_SAMPLE_M) + 1) * OBSTACLE_SAMPLE_M + x[0]
        parts.append((k, xs[(xs > x[1] + 1e-9) & (xs <= x[-1])]))
    out: list[_Keepout | None] = [None] * len(obstacles)
    if not parts or sum(len(p[1]) for p in parts) == 0:
        return out
    owner = np.concatenate([np.full(len(xs), k) for k, xs in parts])
    xs = np.concatenate([xs for _, xs in parts])
    ox = np.array([o.x_m for o in obstacles])[owner]
    oy = np.array([o.y_m for o in obstacles])[owner]
    rad = np.array([o.radius_m for o in obstacles])[owner] + margin_m
    reach = hl + hw + rad
    node = np.clip(np.searchsorted(x, xs, side="right") - 1, 0, len(x) - 2)
    heading = np.arctan2(prev_y[node + 1] - prev_y[node], h)
    scan = np.linspace(-1.0, 1.0, 25)
    offs = reach[:, None] * scan[None, :]
    inside = _rect_clearance(xs[:, None], oy[:, None] + offs, heading[:, None], hl, hw, ox[:, None], oy[:, None],
                             rad[:, None]) < 0.0
    exists = np.any(inside, axis=1)
    first = np.clip(np.argmax(inside, axis=1), 1, len(scan) - 2)
    last = np.clip(len(scan) - 1 - np.argmax(inside[:, ::-1], axis=1), 1, len(scan) - 2)
    rows = np.arange(len(xs))
    inner = np.concatenate([offs[rows, first], offs[rows, last]])
    outer = np.concatenate([offs[rows, first - 1], offs[rows, last + 1]])
    x2, h2, ox2, oy2, r2 = (np.concatenate([v, v]) for v in (xs, heading, ox, oy, rad))
    for _ in range(16):
        mid = 0.5 * (inner + outer)
        ins = _rect_clearance(x2, oy2 + mid, h2, hl, hw, ox2, oy2, r2) < 0.0
        inner = np.where(ins, mid, inner)
        outer = np.where(ins, outer, mid)
    a_all, b_all = outer[:len(xs)], outer[len(xs):]
    for k, _ in parts:
        sel = (owner == k) & exists
        if np.any(sel):
            out[k] = _Keepout(node=node[sel], frac=(xs[sel] - x[node[sel]]) / h, a=a_all[sel], b=b_all[sel])
    return out


@dataclass(frozen=True, eq=False)
class _Iterate:
    """What one iteration's MILP takes from the previous iterate: the grid, the carved curvature bounds at each
    node, y'' per carved curvature (``factor``: slope and snow-plane factors), the largest curvature change over
    each segment, and every obstacle's keep-out at the previous heading."""

    x: FloatArray
    window_margin_m: float
    k_lo: FloatArray
    k_hi: FloatArray
    factor: FloatArray
    rate_seg: FloatArray
    keepouts: list[_Keepout | None]


def _solve_line(problem: ReferenceProblem, limits: ReferenceLimits, it: _Iterate, decisions: _Decisions,
                obstacles: tuple[ReferenceObstacle, ...]) -> _LineSolution:
    """The MILP of step 2 (module docstring). ``decisions``: the binaries fixed (an LP when every one is);
    ``obstacles``: those the line must pass (all of the problem's or none), their sides in ``decisions``.
    With the gates free, every gate passed is tried first (the optimum whenever it is feasible: no gate is
    missed), the MILP over the gates only when that fails."""
    if decisions.missed is None and problem.gates:
        every = _solve_sides(problem, limits, it, _Decisions(np.zeros(len(problem.gates)), decisions.sides),
                             obstacles)
        if every.y is not None:
            return every
    return _solve_sides(problem, limits, it, decisions, obstacles)


def _solve_sides(problem: ReferenceProblem, limits: ReferenceLimits, it: _Iterate, decisions: _Decisions,
                 obstacles: tuple[ReferenceObstacle, ...]) -> _LineSolution:
    """With the gates fixed and at most ENUMERATED_SIDES sides free, one LP per combination of sides (cheaper
    than branching), the cheapest kept; else the MILP."""
    free = np.flatnonzero(np.isnan(decisions.sides)) if obstacles else np.zeros(0, dtype=np.int64)
    if decisions.missed is None or not 0 < len(free) <= ENUMERATED_SIDES:
        return _solve_milp(problem, limits, it, decisions, obstacles)
    best = _LineSolution(None, None, None, "line LP: no combination of obstacle sides is feasible")
    for combo in itertools.product((0.0, 1.0), repeat=len(free)):
        sides = decisions.sides.copy()
        sides[free] = combo
        sol = _solve_milp(problem, limits, it, _Decisions(decisions.missed, sides), obstacles)
        if sol.y is not None and sol.cost < best.cost:
            best = sol
    return best


def _solve_milp(problem: ReferenceProblem, limits: ReferenceLimits, it: _Iterate, decisions: _Decisions,
                obstacles: tuple[ReferenceObstacle, ...]) -> _LineSolution:
    x, k_lo, k_hi, factor, rate_seg = it.x, it.k_lo, it.k_hi, it.factor, it.rate_seg
    keepouts = it.keepouts if obstacles else []
    n = len(x)
    h = float(x[1] - x[0])
    ylim = problem.y_limit_m
    st = problem.start
    gates = problem.gates
    # variables: y (n) | p, q: positive and negative parts of the second difference (n - 2 each) |
    #            missed (gates) | side (obstacles, 1: left) | shortfall (obstacles) | |dy| (n - 1)
    ip, iq = n, 2 * n - 2
    im = 3 * n - 4
    iside = im + len(gates)
    ishort = iside + len(obstacles)
    iw = ishort + len(obstacles)
    nv = iw + n - 1
    lb = np.zeros(nv)
    ub = np.ones(nv)
    ub[iw:] = np.inf
    lb[:n], ub[:n] = -ylim, ylim
    y0 = min(max(st.y_m, -ylim), ylim)
    y1 = min(max(y0 + h * math.tan(st.heading_rad), -ylim), ylim)
    lb[0], ub[0], lb[1], ub[1] = y0, y0, y1, y1
    # curvature bounds as bounds of the parts: lo factor h^2 <= D2 y = p - q <= hi factor h^2
    ub[ip:ip + n - 2] = np.maximum(k_hi[1:-1], 0.0) * factor[1:-1] * h * h
    ub[iq:iq + n - 2] = np.maximum(-k_lo[1:-1], 0.0) * factor[1:-1] * h * h
    integrality = np.zeros(nv)
    if decisions.missed is None:
        integrality[im:iside] = 1
    else:
        lb[im:iside] = ub[im:iside] = decisions.missed
    free_side = np.isnan(decisions.sides)
    integrality[iside:ishort] = free_side
    fixed = np.where(free_side, 0.0, decisions.sides)
    lb[iside:ishort] = fixed
    ub[iside:ishort] = np.where(free_side, 1.0, fixed)
    rows = _Rows()
    j = np.arange(1, n - 1)
    cols = np.stack([j - 1, j, j + 1, ip + j - 1, iq + j - 1], axis=1)
    rows.add(cols, np.broadcast_to(np.array([1.0, -2.0, 1.0, -1.0, 1.0]), (n - 2, 5)), np.zeros(n - 2),
             np.zeros(n - 2))
    # w_j >= |y_(j+1) - y_j|
    jw = np.arange(n - 1)
    cols = np.stack([jw, jw + 1, iw + jw], axis=1)
    rows.add(cols, np.broadcast_to(np.array([-1.0, 1.0, -1.0]), (n - 1, 3)), np.full(n - 1, -np.inf), np.zeros(n - 1))
    rows.add(cols, np.broadcast_to(np.array([1.0, -1.0, -1.0]), (n - 1, 3)), np.full(n - 1, -np.inf), np.zeros(n - 1))
    # curvature rate: |kappa_(j+1) - kappa_j| <= rate_seg_j, kappa_0 = 0 (the start's edging is zero)
    inv = 1.0 / (factor * h * h)
    rows.add(np.array([[ip, iq]]), np.array([[inv[1], -inv[1]]]), np.array([-rate_seg[0]]), np.array([rate_seg[0]]))
    if n > 3:
        jj = np.arange(1, n - 2)
        cols = np.stack([ip + jj - 1, iq + jj - 1, ip + jj, iq + jj], axis=1)
        a, b = inv[jj], inv[jj + 1]
        rows.add(cols, np.stack([-a, a, b, -b], axis=1), -rate_seg[jj], rate_seg[jj])
    # gate windows, enforced when "missed" is 0
    for k, g in enumerate(gates):
        ig = int(np.clip(np.searchsorted(x, g.x_m, side="right") - 1, 0, n - 2))
        fg = (g.x_m - x[ig]) / h
        half = 0.5 * g.width_m - it.window_margin_m
        top, bottom = (g.y_m + half, g.y_m - half) if half > 0.0 else (g.y_m, g.y_m)
        m_up, m_lo = max(ylim - top, 0.0), max(bottom + ylim, 0.0)
        cols = np.array([[ig, ig + 1, im + k]])
        rows.add(cols, np.array([[1 - fg, fg, -m_up]]), np.array([-np.inf]), np.array([top]))
        rows.add(cols, np.array([[1 - fg, fg, m_lo]]), np.array([bottom]), np.array([np.inf]))
    # obstacles: the footprint outside the disc + margin at samples along x, on the side chosen
    short_max = np.zeros(len(obstacles))
    for k, (o, ko) in enumerate(zip(obstacles, keepouts)):
        if ko is None:
            lb[iside + k] = ub[iside + k] = ub[ishort + k] = 0.0
            continue
        i, f, a_off, b_off = ko.node, ko.frac, ko.a, ko.b
        short_max[k] = float(np.max(b_off - a_off))
        ub[ishort + k] = short_max[k]
        m = len(i)
        cols = np.stack([i, i + 1, np.full(m, ishort + k), np.full(m, iside + k)], axis=1)
        # left: y - y_o >= b - shortfall - M (1 - side)
        big_l = o.y_m + b_off + ylim
        rows.add(cols, np.stack([1 - f, f, np.ones(m), -big_l], axis=1), o.y_m + b_off - big_l, np.full(m, np.inf))
        # right: y - y_o <= a + shortfall + M side
        big_r = ylim - o.y_m - a_off
        rows.add(cols, np.stack([1 - f, f, -np.ones(m), -big_r], axis=1), np.full(m, -np.inf), o.y_m + a_off)
    cost = np.zeros(nv)
    cost[ip:im] = CURVATURE_COST / h  # |D2 y| / h: the turn, in rad
    cost[ishort:iw] = CLEARANCE_COST_PER_M
    cost[iw:] = LATERAL_COST_PER_M
    # one gate outweighs the rest: every node turning at the ski's bound, a lateral sweep of the slope per turn
    length = float(x[-1] - x[0])
    turns = limits.kappa_ski_max_1pm * length / math.pi + 1.0
    rest = (CURVATURE_COST * 2.0 * (limits.kappa_ski_max_1pm * length + 1.0) + LATERAL_COST_PER_M * 2.0 * ylim * turns
            + CLEARANCE_COST_PER_M * float(np.sum(short_max)))
    cost[im:iside] = 10.0 * (rest + 1.0)
    res = milp(cost, integrality=integrality, bounds=Bounds(lb, ub), constraints=rows.constraint(nv),
               options={"time_limit": MILP_TIME_LIMIT_S, "mip_rel_gap": MILP_REL_GAP, "presolve": True})
    if res.x is None:
        return _LineSolution(None, None, None, f"line {'MILP' if np.any(integrality) else 'LP'}: {res.message}")
    z = np.asarray(res.x, dtype=float)
    return _LineSolution(z[:n], _Decisions(np.round(z[im:iside]), np.round(z[iside:ishort])), z[ishort:iw],
                         str(res.message), float(res.fun))


# ---- the reference ----------------------------------------------------------------------------------------


def _grid(problem: ReferenceProblem, step_m: float) -> FloatArray:
    x0, x1 = problem.start.x_m, problem.finish_x_m
    n = max(4, math.ceil((x1 - x0) / step_m) + 1)
    return np.linspace(x0, x1, n)


def _initial_y(problem: ReferenceProblem, x: FloatArray, margin_m: float) -> FloatArray:
    """The first guess of the line (its slopes set the first MILP's factors): through each gate's window at the
    point nearest the line joining its neighbours' centres (inside the turning pole of a slalom)."""
    st = problem.start
    gates = problem.gates
    cx = [st.x_m, *[g.x_m for g in gates], problem.finish_x_m]
    cy = [st.y_m, *[g.y_m for g in gates], gates[-1].y_m if gates else st.y_m]
    px, py = [st.x_m], [st.y_m]
    for k, g in enumerate(gates):
        ref = float(np.interp(g.x_m, [cx[k], cx[k + 2]], [cy[k], cy[k + 2]]))
        half = max(0.5 * g.width_m - margin_m, 0.0)
        px.append(g.x_m)
        py.append(min(max(ref, g.y_m - half), g.y_m + half))
    return np.asarray(np.interp(x, px, py), dtype=float)


def _failed(problem: ReferenceProblem, x: FloatArray, message: str) -> ReferenceLine:
    nan = np.full(len(x), np.nan)
    gates = tuple(GateFeasibility(index=k, reachable=False, y_m=math.nan, margin_m=-math.inf, speed_mps=math.nan,
                                  tightest_radius_m=math.nan, curvature_feasible=False)
                  for k in range(len(problem.gates)))
    return ReferenceLine(x_m=x, y_m=nan, s_m=nan, speed_mps=nan, kappa_1pm=nan, kappa_max_1pm=nan, t_s=nan,
                         gates=gates, gates_passed=0, min_obstacle_clearance_m=math.nan, finish_time_s=math.inf,
                         max_speed_mps=math.nan, result=ReferenceResult.FAILED, message=message, iterations=0)


def _free_line_sides(problem: ReferenceProblem, limits: ReferenceLimits, margin_m: float, x: FloatArray,
                     y_free: FloatArray) -> FloatArray:
    """Each obstacle's side from the line planned without obstacles: the side it passes on, when it passes more
    than half the keep-out's half width from the centre (the other side would cost a detour of more than a
    keep-out width); NaN (the MILP decides) otherwise."""
    sides = np.full(len(problem.obstacles), np.nan)
    for k, o in enumerate(problem.obstacles):
        half = limits.footprint_half_width_m + o.radius_m + margin_m
        d = float(np.interp(o.x_m, x, y_free)) - o.y_m
        if abs(d) > 0.5 * half:
            sides[k] = 1.0 if d > 0.0 else 0.0
    return sides


def _missed(sol: _LineSolution) -> float:
    return math.inf if sol.decisions is None or sol.decisions.missed is None else float(np.sum(sol.decisions.missed))


def _first_line(problem: ReferenceProblem, limits: ReferenceLimits, obstacle_margin_m: float,
                it: _Iterate) -> _LineSolution:
    """The first iteration's line: the obstacles' sides from a line without them where it is clear which, the
    MILP deciding the rest; every side left to the MILP when the fixed ones cost a gate or clearance."""
    n_obs = len(problem.obstacles)
    all_free = _Decisions(None, np.full(n_obs, np.nan))
    if n_obs:
        free = _solve_line(problem, limits, it, _Decisions(None, np.zeros(0)), ())
        if free.y is not None:
            sides = _free_line_sides(problem, limits, obstacle_margin_m, it.x, free.y)
            if not np.all(np.isnan(sides)):
                sol = _solve_line(problem, limits, it, _Decisions(None, sides), problem.obstacles)
                shortfall = np.inf if sol.shortfall_m is None else float(np.max(sol.shortfall_m, initial=0.0))
                if sol.y is not None and shortfall <= SHORTFALL_TOLERANCE_M and _missed(sol) <= _missed(free):
                    return sol
    return _solve_line(problem, limits, it, all_free, problem.obstacles)


@dataclass
class _Search:
    """The state of the iterations: the last line (its slopes and headings set the next MILP's factors), the
    decisions, the best line evaluated so far."""

    problem: ReferenceProblem
    limits: ReferenceLimits
    settings: ReferenceConfig
    field: TerrainField
    x: FloatArray
    margin_m: float
    y: FloatArray
    geo: LineGeometry
    best: _Evaluated | None = None
    last: _Evaluated | None = None
    message: str = ""
    count: int = 0

    def iterate(self, v_plan: FloatArray) -> _Iterate:
        """The MILP's inputs: the bounds at the speeds ``v_plan``, the factors of the last line."""
        x, y, geo, field, limits = self.x, self.y, self.geo, self.field, self.limits
        node = snow_frame(field, x, y, geo.node_heading)
        bounds = _curvature_bounds(v_plan**2, node, limits)
        slope = np.tan(geo.node_heading)
        factor = (1.0 + slope * slope) ** 1.5 / node.conv
        seg_len = geo.seg_horizontal_m * snow_frame(field, 0.5 * (x[1:] + x[:-1]), 0.5 * (y[1:] + y[:-1]),
                                               geo.seg_heading).stretch
        v_seg = np.maximum(np.minimum(v_plan[1:], v_plan[:-1]), MIN_PLAN_SPEED_MPS)
        # a straight line is always allowed (the MILP stays feasible; the evaluation judges the speed)
        return _Iterate(x=x, window_margin_m=self.margin_m, k_lo=np.minimum(bounds.lo, 0.0),
                        k_hi=np.maximum(bounds.hi, 0.0), factor=factor,
                        rate_seg=limits.kappa_rate_max_1pmps * seg_len / v_seg,
                        keepouts=_keepouts(limits, self.settings.obstacle_margin_m, self.problem.obstacles, x, y))

    def accept(self, sol: _LineSolution) -> float:
        """Evaluate a solved line, keep it if it is the best; the largest move of the line."""
        assert sol.y is not None
        self.count += 1
        ev = _evaluate(self.problem, self.limits, self.settings, self.field, self.x, sol.y, self.count)
        if self.best is None or ev.key > self.best.key:
            self.best = ev
        self.last = ev
        change = float(np.max(np.abs(sol.y - self.y)))
        self.y = sol.y
        self.geo = line_geometry(self.x, sol.y, self.problem.start.heading_rad)
        return change


def _kept_or_redecided(problem: ReferenceProblem, limits: ReferenceLimits, it: _Iterate,
                       decisions: _Decisions) -> _LineSolution:
    """The line with the decisions kept (an LP), or with the gates decided again (the MILP) when they no longer
    fit the bounds."""
    sol = _solve_line(problem, limits, it, decisions, problem.obstacles)
    if sol.y is None:
        sol = _solve_line(problem, limits, it, _Decisions(None, decisions.sides), problem.obstacles)
    return sol


def _regain(problem: ReferenceProblem, limits: ReferenceLimits, it: _Iterate, sol: _LineSolution) -> _LineSolution:
    """Each gate given up, in order, tried again with the other decisions kept (an LP each): the gates passed
    only grow, one LP per gate missed instead of a MILP per iteration."""
    if sol.y is None or sol.decisions is None or sol.decisions.missed is None:
        return sol
    for k in np.flatnonzero(sol.decisions.missed > 0.5):
        missed = sol.decisions.missed.copy()
        missed[k] = 0.0
        trial = _solve_line(problem, limits, it, _Decisions(missed, sol.decisions.sides), problem.obstacles)
        if trial.y is not None:
            sol = trial
    return sol


def solve_reference(problem: ReferenceProblem, limits: ReferenceLimits, settings: ReferenceConfig,
                    window_margin_m: float | None = None) -> ReferenceLine:
    """The reference line of ``problem`` (module docstring); ``window_margin_m`` overrides
    ``settings.window_margin_m`` (the margin the line keeps inside the poles).

    Two phases of up to ``settings.iterations`` iterations each, every line evaluated and the best kept:
    1. geometry: the bounds at fixed speeds, the widest that hold: with skid braking the start speed's (any
       speed can be shed), without it the straight run's (no line is faster: more turning, more friction);
       until the slope factors settle (the line moves less than CONVERGED_M);
    2. speed: the gates kept (LPs). With skid braking, the bounds at the speeds the last line would reach
       carved (no braking: the line then gives its turns the room to keep that speed, as fast as a carved run),
       else at its braked speeds, and a line neither admits ends the phase (its gates only need slower speeds);
       without skid braking, the bounds at the line's own speeds, a gate given up tried again (the bounds widen
       as the line slows), decisions that no longer fit redone.
    The MILP decides the gates once, in the first iteration; later iterations keep its decisions (an LP), try
    each gate given up again (an LP each: gates are only added) and run the MILP again only when the kept
    decisions no longer fit the bounds.
    With obstacles, the first MILP plans a line without them; the obstacles it passes well to one side keep
    that side, the others (all of them, if the fixed sides cost a gate or clearance) are left to the MILP; the
    sides are kept from then on."""
    margin = settings.window_margin_m if window_margin_m is None else window_margin_m
    if not problem.finish_x_m > problem.start.x_m:
        raise ValueError("the finish must lie after the start")
    field = TerrainField(problem.terrain)
    x = _grid(problem, settings.grid_step_m)
    y0 = _initial_y(problem, x, margin)
    search = _Search(problem=problem, limits=limits, settings=settings, field=field, x=x, margin_m=margin, y=y0,
                     geo=line_geometry(x, y0, problem.start.heading_rad))
    if settings.skid_braking:
        v_fixed = np.full(len(x), max(problem.start.speed_mps, MIN_PLAN_SPEED_MPS))
    else:
        straight = np.full(len(x), min(max(problem.start.y_m, -problem.y_limit_m), problem.y_limit_m))
        v_fixed = _evaluate(problem, limits, settings, field, x, straight, 0).line.speed_mps
    all_free = _Decisions(None, np.full(len(problem.obstacles), np.nan))
    decisions: _Decisions | None = None
    # phase 1: geometry
    for _ in range(settings.iterations):
        it = search.iterate(v_fixed)
        if decisions is None:
            sol = _first_line(problem, limits, settings.obstacle_margin_m, it)
        else:
            sol = _kept_or_redecided(problem, limits, it, decisions)
            sol = _regain(problem, limits, it, sol)  # a gate given up for a poor slope estimate
        if sol.y is None or sol.decisions is None:
            search.message = sol.message
            break
        decisions = sol.decisions
        if search.accept(sol) < CONVERGED_M:
            break
    # phase 2: speed
    for _ in range(settings.iterations if decisions is not None else 0):
        assert decisions is not None and search.last is not None
        if settings.skid_braking:
            # first the bounds at the speeds of this line carved (no braking: a faster line if its turns hold
            # them), else at its braked speeds; if neither admits the gates, the first line's gates only need
            # slower speeds than this line's: the iterations end
            sol = _solve_line(problem, limits, search.iterate(search.last.carved_mps), decisions, problem.obstacles)
            if sol.y is None:
                it = search.iterate(search.last.line.speed_mps)
                sol = _solve_line(problem, limits, it, decisions, problem.obstacles)
            if sol.y is None:
                break
        else:
            it = search.iterate(search.last.line.speed_mps)
            sol = _regain(problem, limits, it, _kept_or_redecided(problem, limits, it, decisions))
            if sol.y is None:
                sol = _solve_line(problem, limits, it, all_free, problem.obstacles)
        if sol.y is None or sol.decisions is None:
            break
        decisions = sol.decisions
        if search.accept(sol) < CONVERGED_M:
            break
    if search.best is None:
        return _failed(problem, x, search.message or "no iteration ran")
    return search.best.line
