"""A kinematic closed loop for the planner tests: unicycle, curvature dead time and lag, ground-truth tracks.

x' = v cos psi, y' = v sin psi, psi' = v kappa_actual, kappa_actual' = (kappa_cmd(t - dead) - kappa_actual) / tau
(dead 0.2 s, tau 0.2 s: the response fitted on the pybullet closed loop, planning/tracking.py), with
the speed rising from 2 to 6 m/s. Gates and obstacles of a generated course are reported (confirmed, exact)
when within range ahead and inside the view cone around the heading, at the camera rate. The referee is
independent of the planner: a gate counts when the mid point crosses its line x = gate.x between the poles,
an obstacle is hit when the 1.0 m x 0.367 m footprint rectangle intersects its (un-grown) disc.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from autoski.autonomy import build_planner
from autoski.config import Config
from perception.messages import (
    GateColor,
    GateTrack,
    ObstacleEstimate,
    ObstacleKind,
    PerceptionMode,
    Pose2D,
    TrackList,
    TrackStatus,
)
from planning import Planner, PlannerInput, PlannerOutput, PlannerStatus
from sim.course import Course

FOOT_LENGTH_M = 1.0
FOOT_HALF_WIDTH_M = 0.5 * (0.30 + 0.067)
COV0 = ((0.01, 0.0, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, 0.01))


@dataclass
class LoopResult:
    gates_total: int
    gates_passed: int = 0
    missed: list[int] = field(default_factory=list)
    gate_margins_m: list[float] = field(default_factory=list)  # distance inside the nearer pole at the crossing
    obstacle_margins_m: list[float] = field(default_factory=list)  # least footprint-to-disc distance per obstacle
    collisions: int = 0
    finished: bool = False
    statuses: set[PlannerStatus] = field(default_factory=set)
    outputs: int = 0
    max_abs_kappa_1pm: float = 0.0
    max_lateral_accel_mps2: float = 0.0
    min_turn_start_before_gate_m: float = math.inf


def footprint_distance_m(x: float, y: float, psi: float, cx: float, cy: float) -> float:
    """Distance from (cx, cy) to the footprint rectangle centred at (x, y) with heading psi (0 inside)."""
    c, s = math.cos(psi), math.sin(psi)
    dx, dy = cx - x, cy - y
    u, w = c * dx + s * dy, -s * dx + c * dy
    qu = max(abs(u) - 0.5 * FOOT_LENGTH_M, 0.0)
    qw = max(abs(w) - FOOT_HALF_WIDTH_M, 0.0)
    return math.hypot(qu, qw)


def visible(pose: Pose2D, px: float, py: float, range_m: float, half_fov_rad: float) -> bool:
    fx, fy = pose.to_skier((px, py))
    return fx > 0.0 and math.hypot(fx, fy) <= range_m and abs(math.atan2(fy, fx)) <= half_fov_rad


def track_list(t_s: float, pose: Pose2D, course: Course, range_m: float, half_fov_rad: float,
               gate_offsets_m: list[tuple[float, float]] | None = None) -> TrackList:
    tracks = []
    for i, g in enumerate(course.gates):
        if visible(pose, g.x_m, g.y_m, range_m, half_fov_rad):
            color = GateColor.RED if g.color == "red" else GateColor.BLUE
            ox, oy = gate_offsets_m[i] if gate_offsets_m else (0.0, 0.0)
            tracks.append(GateTrack(i, color, TrackStatus.CONFIRMED, (g.x_m + ox, g.y_m + oy), g.width_m, COV0, 10, 0,
                                    0.0, t_s))
    obstacles = []
    for k, o in enumerate(course.obstacles):
        if visible(pose, o.x_m, o.y_m, range_m, half_fov_rad):
            kind = ObstacleKind.ROCK if o.kind == "rock" else ObstacleKind.TREE
            obstacles.append(ObstacleEstimate(k, kind, (o.x_m, o.y_m), o.radius_m, 10, t_s))
    return TrackList(t_s, PerceptionMode.ORACLE, tuple(tracks), tuple(obstacles))


def speed_profile_mps(t_s: float) -> float:
    return min(6.0, 2.0 + 0.25 * t_s)


def run_course(course: Course, config: Config | None = None, tau_s: float = 0.2, dt_s: float = 0.01,
               camera_every: int = 10, range_m: float = 25.0, fov_deg: float = 80.0,
               max_time_s: float = 80.0, planner: Planner | None = None, odometry_noise_m: float = 0.0,
               gate_noise_m: float = 0.0, noise_seed: int = 0,
               record: list[tuple[PlannerInput, PlannerOutput]] | None = None,
               speed_mps: Callable[[float], float] = speed_profile_mps, dead_time_s: float = 0.2) -> LoopResult:
    """Run the loop to the finish line. Noise (seeded): white odometry position noise and per-report gate
    position errors (the planner sees them, the referee does not). ``record`` collects every (input, output)."""
    config = config or Config()
    planner = planner or build_planner(config, dt_s)
    planner.reset()
    half_fov = math.radians(fov_deg) / 2.0
    x, y = course.start.x_m, course.start.y_m
    psi = math.radians(course.start.heading_deg)
    kappa_act = 0.0
    in_flight: deque[float] = deque([0.0] * round(dead_time_s / dt_s))
    res = LoopResult(gates_total=len(course.gates))
    res.obstacle_margins_m = [math.inf] * len(course.obstacles)
    next_gate = 0
    rng = np.random.default_rng(noise_seed)

    def report(t_s: float, pose: Pose2D) -> TrackList:
        offsets = [(float(a), float(b)) for a, b in rng.normal(0.0, gate_noise_m, (len(course.gates), 2))]
        return track_list(t_s, pose, course, range_m, half_fov, offsets)

    tracks = report(0.0, Pose2D(x, y, psi))
    t = 0.0
    k = 0
    last_sign_change_x = -math.inf
    last_kappa = 0.0
    while t < max_time_s:
        v = speed_mps(t)
        pose = Pose2D(x, y, psi)
        if k % camera_every == 0:
            tracks = report(t, pose)
        if odometry_noise_m > 0.0:
            nx, ny = rng.normal(0.0, odometry_noise_m, 2)
            pose = Pose2D(x + float(nx), y + float(ny), psi)
        inp = PlannerInput(t, pose, v, tracks)
        out: PlannerOutput = planner.step(inp)
        if record is not None:
            record.append((inp, out))
        res.outputs += 1
        res.statuses.add(out.status)
        res.max_abs_kappa_1pm = max(res.max_abs_kappa_1pm, abs(out.kappa_cmd_1pm))
        res.max_lateral_accel_mps2 = max(res.max_lateral_accel_mps2, v * v * abs(out.kappa_cmd_1pm))
        if out.kappa_cmd_1pm * last_kappa < 0.0:
            last_sign_change_x = x
        last_kappa = out.kappa_cmd_1pm if out.kappa_cmd_1pm != 0.0 else last_kappa
        # unicycle with the curvature dead time and lag (exact lag, midpoint heading)
        in_flight.append(out.kappa_cmd_1pm)
        acting = in_flight.popleft()
        kappa_act += (acting - kappa_act) * (1.0 - math.exp(-dt_s / tau_s))
        dpsi = v * kappa_act * dt_s
        mid = psi + 0.5 * dpsi
        xn, yn = x + v * dt_s * math.cos(mid), y + v * dt_s * math.sin(mid)
        psi += dpsi
        while next_gate < len(course.gates) and xn >= course.gates[next_gate].x_m > x - 1e-12:
            g = course.gates[next_gate]
            yc = y + (yn - y) * (g.x_m - x) / (xn - x)
            (_, yl), (_, yr) = g.poles()
            margin = min(yl - yc, yc - yr)
            res.gate_margins_m.append(margin)
            if margin > 0.0:
                res.gates_passed += 1
            else:
                res.missed.append(next_gate)
            # the command's last change of sign toward this turn happened this far before the gate
            res.min_turn_start_before_gate_m = min(res.min_turn_start_before_gate_m, g.x_m - last_sign_change_x)
            next_gate += 1
        x, y = xn, yn
        for i, o in enumerate(course.obstacles):
            d = footprint_distance_m(x, y, psi, o.x_m, o.y_m) - o.radius_m
            res.obstacle_margins_m[i] = min(res.obstacle_margins_m[i], d)
        t += dt_s
        k += 1
        if x >= course.finish_x_m:
            res.finished = True
            break
    res.collisions = sum(1 for m in res.obstacle_margins_m if m <= 0.0)
    return res
