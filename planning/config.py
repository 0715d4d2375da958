"""The planner's config sections: ``planner`` (passage points, the planned line, obstacle sides, the curvature
bound), ``planner.smoothing`` (the limits ruckig enforces on the curvature command), ``planner.tracking``
(the curvature law that follows the line), ``planner.speed`` (the speed predicted along the line and what the line
does with it) and ``planner.reference`` (the omniscient reference line that
``autoski course check`` draws, the upper bound on any planner).

The planning layer owns these records (DESIGN.md sections 2 and 5; the key names are the config file's). The
curvature bound also reads the robot, the ski and the snow (foundation records) and the controller's maximum
edging, which the application hands over as a number. No paper equation is implemented here (the bound is
Howe's eq. (2), ``autoski.foundation.physics``).
"""

from __future__ import annotations

from dataclasses import dataclass

from autoski.foundation.schema import ConfigError, fld, section


@dataclass(frozen=True)
class CurvatureSmoothingConfig:
    """Limits ruckig enforces on the curvature command (planning/smoothing.py), one DoF, every control cycle.

    Scale: the legs move at <= 0.1 m/s against each other over 0.30 m, about 0.67 rad/s of edging; below
    5 deg of edging that is about 0.9 1/(m s) of curvature, above it much less (Howe's radius only falls
    from 8.7 to 6.5 m between 5 and 35 deg).
    """

    max_rate_1pmps: float = fld(0.5, lo=0.001, hi=10.0, lo_open=True, unit="1/(m s)",
                                doc="largest rate of the curvature command")
    max_accel_1pmps2: float = fld(5.0, lo=0.001, hi=100.0, lo_open=True, unit="1/(m s^2)",
                                  doc="largest acceleration of the curvature command")
    max_jerk_1pmps3: float = fld(50.0, lo=0.001, hi=10000.0, lo_open=True, unit="1/(m s^3)",
                                 doc="largest jerk of the curvature command")
    speed_margin_mps: float = fld(0.3, lo=0.0, hi=5.0, unit="m/s",
                                  doc="the target is clipped to the lateral-acceleration bound at speed + this "
                                      "(room for the speed to grow while ruckig brakes the curvature)")
    bound_shrink: float = fld(0.02, lo=0.0, hi=0.5,
                              doc="the target is clipped this fraction inside the curvature bound")


@dataclass(frozen=True)
class PathTrackingConfig:
    """The curvature law that follows the planned line (planning/tracking.py)."""

    curvature_dead_time_s: float = fld(0.2, lo=0.0, hi=2.0, unit="s",
                                       doc="dead time of the achieved curvature behind the command (planner's model)")
    curvature_lag_s: float = fld(0.2, lo=0.0, hi=2.0, unit="s",
                                 doc="first-order lag of the achieved curvature after the dead time (planner's model)")
    preview_time_s: float = fld(0.4, lo=0.0, hi=2.0, unit="s",
                                doc="the pose is predicted this far ahead with the lag model; the line starts there")
    feedback_time_s: float = fld(1.2, lo=0.05, hi=10.0, unit="s",
                                 doc="length of the error feedback, as time at the current speed")
    feedback_min_distance_m: float = fld(3.0, lo=0.1, hi=50.0, unit="m",
                                         doc="shortest length of the error feedback")
    feedback_damping: float = fld(0.9, lo=0.1, hi=3.0, doc="damping ratio of the lateral-error loop")
    heading_hold_time_s: float = fld(1.5, lo=0.05, hi=20.0, unit="s",
                                     doc="no gate ahead: time constant of the return to the course heading")
    course_heading_deg: float = fld(0.0, lo=-80.0, hi=80.0, unit="deg",
                                    doc="heading held when no gate is ahead (W x is the fall line)")


@dataclass(frozen=True)
class SpeedPlanningConfig:
    """Speed-aware planning (planning/planner.py): the speed predicted along the line from the course's terrain, and
    what the line does with it."""

    predict: bool = fld(True, doc="predict the speed along the planned line with the simulator's energy equation "
                                  "on the course's terrain (slope, friction on the resultant load, drag) and take "
                                  "the curvature bound at each node from it; false, or no terrain known: the speed "
                                  "extrapolated from its low-passed rate (speed_rate_filter_s)")
    grip_margin: float = fld(0.2, lo=0.0, hi=0.9,
                             doc="the lateral-acceleration bound is min(max_lateral_accel_mps2, (1 - this) x the "
                                 "snow's edge grip x g): the line never asks the edges for more than they hold")
    straight_speed_factor: float = fld(1.0, lo=0.1, hi=20.0,
                                       doc="v_s = this x the speed at which the stability bound takes over from "
                                           "the ski's (sqrt(a_lat x Howe's radius at the maximum edging), 4.2 m/s "
                                           "on packed snow); above v_s at a gate the line favours the straightest "
                                           "line through its window: the passage point pulls with (v_s / v)^4 of "
                                           "its weight and the window margin shrinks toward min_window_margin_m as "
                                           "(v_s / v)^2 (v^2 kappa: the curvature a metre of offset costs grows "
                                           "with v^2, its square in the cost with v^4)")


@dataclass(frozen=True)
class ReferenceConfig:
    """The omniscient reference line (planning/reference.py): the best line and speed profile through the gates
    with the whole course known, the upper bound on what any perception and planner can achieve."""

    grid_step_m: float = fld(1.0, lo=0.25, hi=5.0, unit="m", doc="spacing of the reference line's nodes along W x")
    window_margin_m: float = fld(0.05, lo=0.0, hi=2.0, unit="m",
                                 doc="the reference crosses a gate at least this far inside either pole")
    obstacle_margin_m: float = fld(0.1, lo=0.0, hi=2.0, unit="m",
                                   doc="clearance the reference keeps between the skis' footprint and an obstacle "
                                       "(kept before time is saved, given up only for a gate)")
    iterations: int = fld(4, lo=1, hi=20, doc="largest number of line / speed-profile iterations of each phase (the "
                                                "geometry, then the speeds); the best line found is kept")
    skid_braking: bool = fld(True, doc="the reference may brake by skidding (friction circle of the edge grip); "
                                       "false: the speed is the forward pass only (friction and drag)")


@dataclass(frozen=True)
class PlannerConfig:
    """Gates and obstacles to a ruckig-smoothed curvature command (planning/, DESIGN.md section 5)."""

    max_lateral_accel_mps2: float = fld(2.75, lo=0.1, hi=30.0, unit="m/s^2", doc="stability bound on v^2 kappa")
    passage_margin_m: float = fld(0.7, lo=0.0, hi=5.0, unit="m",
                                  doc="passage point: this far inside the turning pole (the line is drawn to it)")
    window_margin_m: float = fld(0.3, lo=0.0, hi=5.0, unit="m",
                                 doc="the planned line crosses a gate at least this far inside either pole")
    min_window_margin_m: float = fld(0.05, lo=0.0, hi=5.0, unit="m",
                                     doc="a gate out of reach: its window is first widened to this margin")
    reach_bound_fraction: float = fld(1.0, lo=0.1, hi=2.0,
                                      doc="reach envelope: bounds the skier cannot meet with this fraction of the "
                                          "curvature bound are relaxed (a gate out of reach is given up)")
    passage_weight_1pm3: float = fld(2.0, lo=0.0, hi=1.0e6, unit="1/m^3",
                                     doc="cost of the crossing's distance^2 from the passage point, against "
                                         "int kappa^2 dx")
    lookahead_gates: int = fld(2, lo=1, hi=5, doc="upcoming gates the line is planned through")
    horizon_extension_m: float = fld(6.0, lo=0.0, hi=50.0, unit="m", doc="line planned past the last gate")
    expected_gate_weight: float = fld(0.1, lo=0.0, hi=1.0,
                                      doc="past the last gate in view the next is expected one gate spacing on, "
                                          "at the y of the gate before (a slalom alternates): its passage point "
                                          "pulls the line with this fraction of passage_weight_1pm3 (0: off)")
    end_heading_weight_1pm: float = fld(0.0, lo=0.0, hi=1.0e4, unit="1/m",
                                        doc="cost of the line's slope^2 at its end (past the last gate in view), "
                                            "against int kappa^2 dx: the line leaves that gate turning back")
    max_horizon_m: float = fld(45.0, lo=5.0, hi=200.0, unit="m", doc="longest planned line")
    grid_step_m: float = fld(0.5, lo=0.1, hi=2.0, unit="m", doc="spacing of the line's nodes along W x")
    curvature_rate_weight_m2: float = fld(4.0, lo=0.0, hi=1000.0, unit="m^2",
                                          doc="weight of the integral of (dkappa/dx)^2 against that of kappa^2")
    max_slope_deg: float = fld(60.0, lo=10.0, hi=85.0, unit="deg",
                               doc="start heading relative to W x is clamped to this for the line")
    obstacle_margin_m: float = fld(0.3, lo=0.0, hi=5.0, unit="m",
                                   doc="keep-out disc = obstacle radius + robot half-width + this")
    max_obstacles: int = fld(3, lo=0, hi=6, doc="nearest obstacles whose side is chosen (2^n lines compared)")
    side_hysteresis: float = fld(0.3, lo=0.0, hi=10.0,
                                 doc="relative cost added to a line that passes an obstacle on the other side "
                                     "than the last plan")
    side_commit_s: float = fld(2.0, lo=0.0, hi=20.0, unit="s",
                               doc="an obstacle closer than this (as time at the current speed) keeps the side "
                                   "chosen before, unless no line on that side clears it")
    side_commit_tolerance_m: float = fld(0.15, lo=0.0, hi=5.0, unit="m",
                                         doc="a committed side is kept while its line enters the keep-out disc by "
                                             "less than this (part of obstacle_margin_m)")
    line_bound_fraction: float = fld(0.8, lo=0.1, hi=1.0,
                                     doc="the line is drawn within this fraction of the curvature bound (the rest "
                                         "is authority left for tracking)")
    curvature_excess_weight: float = fld(1.0e4, lo=0.0, hi=1.0e6,
                                         doc="cost of the line's curvature beyond line_bound_fraction of the bound "
                                             "expected at the speed the skier will have there")
    replan_period_s: float = fld(0.1, lo=0.0, hi=5.0, unit="s",
                                 doc="the line is replanned this often (and whenever the gates or obstacles change)")
    speed_rate_filter_s: float = fld(1.0, lo=0.0, hi=60.0, unit="s",
                                     doc="low-pass of the speed's rate (the line expects the curvature bound of "
                                         "the speed it will have)")
    gate_memory_s: float = fld(4.0, lo=0.0, hi=60.0, unit="s",
                               doc="a gate ahead that left the track list is kept this long")
    duplicate_gate_m: float = fld(2.0, lo=0.0, hi=10.0, unit="m",
                                  doc="gates closer than this along W x are one gate (the better track is kept)")
    finish_timeout_s: float = fld(3.0, lo=0.0, hi=60.0, unit="s",
                                  doc="all gates behind and none new for this long: finished")
    smoothing: CurvatureSmoothingConfig = section(CurvatureSmoothingConfig)
    tracking: PathTrackingConfig = section(PathTrackingConfig)
    speed: SpeedPlanningConfig = section(SpeedPlanningConfig)
    reference: ReferenceConfig = section(ReferenceConfig)

    def validate(self) -> None:
        if self.window_margin_m > self.passage_margin_m:
            raise ConfigError("", "window_margin_m", f"{self.window_margin_m:g} must not exceed passage_margin_m "
                              f"{self.passage_margin_m:g} (the passage point lies inside the window)")
        if self.side_commit_tolerance_m > self.obstacle_margin_m:
            raise ConfigError("", "side_commit_tolerance_m", f"{self.side_commit_tolerance_m:g} must not exceed "
                              f"obstacle_margin_m {self.obstacle_margin_m:g} (a kept side must still clear the "
                              "obstacle)")
        if self.min_window_margin_m > self.window_margin_m:
            raise ConfigError("", "min_window_margin_m", f"{self.min_window_margin_m:g} must not exceed "
                              f"window_margin_m {self.window_margin_m:g}")
