"""The planner: gate tracks and obstacles to a ruckig-smoothed curvature command, one call per control cycle.

DESIGN.md section 5 ("Planner"), the chain of the paper's skier: the turn radius depends only on the skis'
edging (paper eq. (2)), so the planner's output is a desired curvature kappa = 1/R for the controller to
turn into edging. Each ``step``:

1. remembers the confirmed gates and the obstacles (planning/memory.py) and which gates are behind;
2. picks the next ``lookahead_gates`` gates and their passage windows on the correct side of the turning
   pole (planning/passages.py), and, when no gate beyond them is known, the gate expected next (across the
   fall line, one spacing on: a slalom alternates), which pulls the line with ``expected_gate_weight``;
3. predicts the pose ``tracking.preview_time_s`` ahead with a first-order model of the curvature lag
   (planning/tracking.py) and, every ``replan_period_s`` (at once when the gates or obstacles ahead
   change), plans from there the smoothest line through those windows around the grown keep-out discs,
   choosing each obstacle's side from a small lattice of candidate lines (planning/line.py);
   speed-aware (``planner.speed``): with the course's terrain known, the speed along the last line (straight
   on past its end) is predicted with the simulator's energy equation (planning/speed.py), the line's
   curvature bound at each node is taken at the speed predicted there (the speed to come, not today's), and a
   gate the skier will reach faster than v_s (the speed above which the stability bound, not the ski, limits
   the curvature: 4.2 m/s on packed snow) pulls the line less toward its passage point and lets it cross
   nearer the poles (the straightest line through the windows: at speed every metre of
   offset costs v^2 kappa); without a terrain the speed is extrapolated from its low-passed rate;
4. follows the line from the predicted pose with curvature feed-forward plus feedback, or, with no gate
   ahead, returns to the course heading (curvature to 0);
5. clips that raw curvature into the bound in force (ski and v^2 kappa, planning/limits.py) and lets
   ruckig smooth it under the rate, acceleration and jerk limits (planning/smoothing.py).

Time comes in with the input; there is no clock, file or random state. ``reset`` starts a new run.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import numpy.typing as npt

from autoski.foundation.records import AirConfig, RobotConfig, SkiConfig, SnowConfig
from perception.messages import Pose2D
from planning.config import PlannerConfig
from planning.limits import CurvatureBounds
from planning.line import KeepOut, LineSettings, LineStart, LineStatus, PlannedLine, plan_line
from planning.memory import CourseMemory, Disc
from planning.messages import (
    NO_GATE_ID,
    LimitCheck,
    Passage,
    PlannerInput,
    PlannerOutput,
    PlannerStatus,
)
from planning.passages import PassageWindow, expected_gate, passage_windows
from planning.smoothing import CurvatureSmoother
from planning.speed import SpeedModel, line_speeds
from planning.terrain import TerrainField, TerrainGrid
from planning.tracking import CurvatureResponse, PathTracker

LIMIT_TOLERANCE = 1e-9
PREDICTION_STEP_M = 2.0  # node spacing of the speed prediction along the line
FloatArray = npt.NDArray[np.float64]


class Planner:
    """``Planner(planner=..., robot=..., ski=..., snow=..., air=..., max_edging_rad=..., dt_s=..., terrain=...)``;
    ``reset()``; ``step(PlannerInput) -> PlannerOutput`` once per control period.

    ``planner`` is the planner's section; the robot, its skis, the snow and ``max_edging_rad`` (the
    controller's maximum edging) give the ski's curvature bound, the robot on its skis the footprint the
    keep-out discs are grown by, the robot, the snow and the air the speed model. ``dt_s`` is the control
    period; ruckig is built for it. ``terrain``: the course's height map (a course is inspected before it is
    skied), for the speed prediction; None: the speed is extrapolated from its rate.
    """

    def __init__(self, *, planner: PlannerConfig, robot: RobotConfig, ski: SkiConfig, snow: SnowConfig,
                 air: AirConfig, max_edging_rad: float, dt_s: float, terrain: TerrainGrid | None = None) -> None:
        pc = planner
        self._pc = pc
        self._dt_s = dt_s
        self._field = TerrainField(terrain) if terrain is not None and pc.speed.predict else None
        self._speed_model = SpeedModel.from_config(robot=robot, snow=snow, air=air)
        self._bounds = CurvatureBounds.from_config(pc, robot=robot, ski=ski, snow=snow, max_edging_rad=max_edging_rad)
        self._straight_speed_mps = pc.speed.straight_speed_factor * self._bounds.stability_speed_mps
        self._half_width_m = robot.footprint_half_width_m(ski)
        self._grow_m = self._half_width_m + pc.obstacle_margin_m
        self._settings = LineSettings.from_config(pc)
        self._memory = CourseMemory(pc.gate_memory_s, pc.duplicate_gate_m)
        self._tracker = PathTracker(pc.tracking)
        self._response = CurvatureResponse.from_config(pc.tracking, self._dt_s)
        self._smoother = CurvatureSmoother(self._dt_s, self._bounds.rate_max_1pmps, self._bounds.accel_max_1pmps2,
                                           self._bounds.jerk_max_1pmps3)
        self.reset()

    @property
    def plan(self) -> PlannedLine | None:
        """The line followed now (None with no gate ahead)."""
        return self._plan

    @property
    def speed_profile(self) -> tuple[FloatArray, FloatArray] | None:
        """(x, predicted speed) along the line at the last replan; None before one or without a terrain."""
        return self._profile

    @property
    def keepouts(self) -> tuple[KeepOut, ...]:
        """The grown discs the current line was planned around."""
        return self._keepouts

    def reset(self) -> None:
        self._memory.reset()
        self._smoother.reset(0.0)
        self._plan: PlannedLine | None = None
        self._profile: tuple[FloatArray, FloatArray] | None = None
        self._plan_t_s = -math.inf
        self._plan_key: tuple[tuple[int, ...], tuple[int, ...]] = ((), ())
        self._passages: tuple[Passage, ...] = ()
        self._target_gate_id = NO_GATE_ID
        self._keepouts: tuple[KeepOut, ...] = ()
        self._sides: dict[int, int] = {}
        self._speed_mps = 0.0
        self._response.reset(0.0)  # the model of the curvature the skis carve now and the commands in flight
        self._speed_rate_mps2 = 0.0  # low-passed rate of the speed estimate
        self._last_speed: tuple[float, float] | None = None  # (t_s, speed_mps)

    # ------------------------------------------------------------------ step

    def step(self, inp: PlannerInput) -> PlannerOutput:
        pose = inp.odometry_w
        isfinite = math.isfinite
        valid = (isfinite(inp.t_s) and isfinite(pose.x_m) and isfinite(pose.y_m) and isfinite(pose.heading_rad)
                 and isfinite(inp.speed_mps))
        kappa_now = self._smoother.kappa_1pm
        obstacles: list[Disc] = []
        if not valid:
            status = PlannerStatus.INVALID_INPUT
            raw = 0.0
        else:
            self._speed_mps = speed = abs(inp.speed_mps)
            self._update_speed_rate(inp.t_s, speed)
            self._memory.update(inp.t_s, pose, inp.tracks)
            obstacles = self._memory.obstacles()
            predicted, kappa_pred = self._tracker.predict(pose, speed, self._response, kappa_now)
            upcoming = self._memory.upcoming(inp.t_s, self._pc.lookahead_gates + 1)
            if not upcoming:
                self._plan = None
                self._passages = ()
                self._plan_key = ((), ())
                finished = (self._memory.gates_passed > 0
                            and inp.t_s - self._memory.last_event_s >= self._pc.finish_timeout_s)
                status = PlannerStatus.FINISHED if finished else PlannerStatus.NO_GATE_VISIBLE
                raw = self._tracker.hold_heading(predicted, speed)
            else:
                key = (tuple(g.gate_id for g in upcoming), tuple(d.obstacle_id for d in obstacles))
                plan = self._plan
                if (plan is None or key != self._plan_key or inp.t_s - self._plan_t_s >= self._pc.replan_period_s
                        or predicted.x_m >= plan.x_end_m):
                    memory = self._memory
                    expected = (expected_gate(upcoming, memory.last_passed_w_m, memory.start_w_m,
                                              self._pc.duplicate_gate_m)
                                if self._pc.expected_gate_weight > 0.0 else None)
                    windows = passage_windows(upcoming, memory.previous_reference_w_m, self._pc.passage_margin_m,
                                              self._pc.window_margin_m, self._pc.lookahead_gates, expected)
                    self._replan(inp.t_s, predicted, speed, kappa_pred, windows, obstacles)
                    self._plan_key = key
                plan = self._plan
                assert plan is not None
                raw = self._tracker.follow(plan, predicted, speed)
                status = (PlannerStatus.AVOIDING_OBSTACLE if plan.status is not LineStatus.CLEAR
                          else PlannerStatus.TRACKING_GATE)
        limits = self._bounds.at_speed(self._speed_mps)
        bound = limits.target_bound_1pm
        target = bound if raw > bound else (-bound if raw < -bound else raw)
        sm = self._smoother.step(target)
        self._response.push(sm.kappa_1pm)
        if not sm.ok:
            status = PlannerStatus.SMOOTHER_ERROR
        check = (LimitCheck.WITHIN_LIMITS if abs(sm.kappa_1pm) <= limits.kappa_max_1pm * (1.0 + LIMIT_TOLERANCE)
                 else LimitCheck.ABOVE_CURVATURE_BOUND)
        passages = self._passages
        return PlannerOutput(
            t_s=inp.t_s, status=status, kappa_cmd_1pm=sm.kappa_1pm, kappa_rate_1pmps=sm.rate_1pmps,
            kappa_accel_1pmps2=sm.accel_1pmps2, kappa_jerk_1pmps3=sm.jerk_1pmps3, kappa_raw_1pm=raw,
            kappa_target_1pm=target, target_gate_id=self._target_gate_id if passages else NO_GATE_ID,
            passages=passages, obstacle_clearance_m=self._clearance_now_m(pose, obstacles) if valid else math.nan,
            plan_clearance_m=self._plan_clearance_m(), limits=limits, limit_check=check, ruckig_result=sm.result,
            gates_passed=self._memory.gates_passed)

    # ------------------------------------------------------------------ helpers

    def _replan(self, t_s: float, predicted: Pose2D, speed_mps: float, kappa_1pm: float, windows: list[PassageWindow],
                obstacles: list[Disc]) -> None:
        """Plan the line from the predicted pose (``kappa_1pm``: the curvature the skis carve then)."""
        pc = self._pc
        keepouts = [KeepOut(d.obstacle_id, d.center_w_m, d.radius_m + self._grow_m) for d in obstacles]
        keepouts = [k for k in keepouts if k.center_w_m[0] + k.radius_m >= predicted.x_m
                    and k.center_w_m[0] - k.radius_m <= predicted.x_m + pc.max_horizon_m]
        # the line runs past the last gate in view and past every obstacle known ahead (an obstacle can hide
        # the next gate: it must be planned around before that gate comes into view)
        x_end = max([windows[-1].x_m + pc.horizon_extension_m,
                     *(k.center_w_m[0] + k.radius_m + pc.grid_step_m for k in keepouts)])
        start = LineStart(predicted.x_m, predicted.y_m, predicted.heading_rad, kappa_1pm)
        reach = pc.reach_bound_fraction * self._bounds.at_speed(speed_mps).target_bound_1pm
        profile = self._predict_speeds(predicted, speed_mps, x_end)
        self._profile = profile
        if profile is not None:
            expected = self._bounds.along_profile(*profile, pc.line_bound_fraction)
            px, pv = profile
            at_gates = np.interp([w.x_m for w in windows], px, pv).tolist()
            windows = [self._for_speed(w, v) for w, v in zip(windows, at_gates)]
        else:
            expected = self._bounds.along_line(predicted.x_m, speed_mps, self._speed_rate_mps2,
                                               pc.line_bound_fraction)
        line = plan_line(start, windows, keepouts, x_end, self._settings, expected, reach, self._sides,
                         commit_distance_m=speed_mps * pc.side_commit_s)
        known = {d.obstacle_id for d in obstacles}
        self._sides = {k: v for k, v in {**self._sides, **line.sides}.items() if k in known}
        self._plan = line
        self._plan_t_s = t_s
        self._keepouts = tuple(keepouts)
        seen = [w for w in windows if not w.expected]
        self._target_gate_id = next((w.gate_id for w in seen if w.gate_id != line.dropped_gate_id), NO_GATE_ID)
        self._passages = tuple(Passage(w.gate_id, w.turning_pole, w.pole_w_m, w.passage_w_m, (w.lo_y_m, w.hi_y_m),
                                       (w.x_m, line.y_at(w.x_m))) for w in seen)

    def _predict_speeds(self, predicted: Pose2D, speed_mps: float, x_end_m: float,
                        ) -> tuple[FloatArray, FloatArray] | None:
        """The speed from ``predicted`` along the line followed now (straight on from the pose without one, on
        along the fall line past its end) to ``x_end_m``, every ``PREDICTION_STEP_M``; None without a terrain."""
        if self._field is None:
            return None
        x0 = predicted.x_m
        n = max(2, math.ceil((max(x_end_m, x0 + PREDICTION_STEP_M) - x0) / PREDICTION_STEP_M) + 1)
        xs: FloatArray = x0 + PREDICTION_STEP_M * np.arange(n, dtype=np.float64)
        plan = self._plan
        if plan is not None and plan.x_end_m > x0 + PREDICTION_STEP_M:
            node_x = plan.x0_m + plan.step_m * np.arange(len(plan.y_m), dtype=np.float64)
            ys = np.interp(xs, node_x, np.asarray(plan.y_m, dtype=np.float64))
            ys[0] = predicted.y_m
        else:
            limit = math.radians(self._pc.max_slope_deg)  # as the line's start heading is clamped
            slope = math.tan(max(-limit, min(limit, predicted.heading_rad)))
            ys = predicted.y_m + slope * (xs - x0)
        return xs, line_speeds(self._field, self._speed_model, xs, ys, predicted.heading_rad, speed_mps)

    def _for_speed(self, window: PassageWindow, speed_mps: float) -> PassageWindow:
        """``window`` for the speed predicted at its gate: above v_s (``straight_speed_factor`` x the speed where
        the stability bound takes over from the ski's), the passage point's pull falls as (v_s / v)^4 and the
        window margin toward ``min_window_margin_m`` as (v_s / v)^2."""
        vs = self._straight_speed_mps
        if speed_mps <= vs:
            return window
        r2 = (vs / speed_mps) ** 2
        lo_m = self._pc.min_window_margin_m
        margin = window.margin_m
        d = max((margin - lo_m) * (1.0 - r2), 0.0)  # margin -> lo_m + (margin - lo_m) r^2
        return replace(window, lo_y_m=window.lo_y_m - d, hi_y_m=window.hi_y_m + d, weight=window.weight * r2 * r2)

    def _update_speed_rate(self, t_s: float, speed_mps: float) -> None:
        if self._last_speed is not None and t_s > self._last_speed[0]:
            dt = t_s - self._last_speed[0]
            rate = (speed_mps - self._last_speed[1]) / dt
            alpha = dt / (self._pc.speed_rate_filter_s + dt)
            self._speed_rate_mps2 += alpha * (rate - self._speed_rate_mps2)
        self._last_speed = (t_s, speed_mps)

    def _clearance_now_m(self, pose: Pose2D, obstacles: list[Disc]) -> float:
        best = math.inf
        for d in obstacles:
            c = math.hypot(pose.x_m - d.center_w_m[0], pose.y_m - d.center_w_m[1]) - d.radius_m - self._half_width_m
            best = min(best, c)
        return best

    def _plan_clearance_m(self) -> float:
        if self._plan is None or not self._keepouts:
            return math.inf
        return self._plan.min_keepout_margin_m + self._pc.obstacle_margin_m
