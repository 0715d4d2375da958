"""Planner messages: what the planner takes each control cycle and what it hands to the controller.

DESIGN.md section 5 ("Planner"): the next gates and obstacles become a passage point per gate, obstacles
become keep-out discs, and the result is a desired curvature kappa = 1/R, limited by the ski and by
stability and smoothed online by ruckig. These frozen records carry that chain's inputs and results with
units in the field names (``_1pm`` is 1/m, ``_1pmps`` 1/(m s), ``_1pmps2`` 1/(m s^2), ``_1pmps3``
1/(m s^3)). Frames: W of DESIGN.md section 3 (x downhill, y left); curvature > 0 turns left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from autoski.foundation.frozen import quick_init
from perception.messages import PoleSide, Pose2D, TrackList, Vec2

NO_GATE_ID = -1
"""``PlannerOutput.target_gate_id`` when no gate is ahead."""


class PlannerStatus(StrEnum):
    """What the planner is doing this cycle."""

    TRACKING_GATE = "tracking_gate"  # the line through the next gates' passage points is followed
    AVOIDING_OBSTACLE = "avoiding_obstacle"  # as above, and the line is bent by a keep-out disc
    NO_GATE_VISIBLE = "no_gate_visible"  # nothing ahead: back to the course heading, curvature to 0
    FINISHED = "finished"  # every gate behind and none new for planner.finish_timeout_s
    INVALID_INPUT = "invalid_input"  # a non-finite pose or speed: the command brakes to 0, the input is ignored
    SMOOTHER_ERROR = "smoother_error"  # ruckig returned an error: the last command is held (see ruckig_result)


class LimitCheck(StrEnum):
    """The smoothed command checked against the limits of this cycle."""

    WITHIN_LIMITS = "within_limits"
    ABOVE_CURVATURE_BOUND = "above_curvature_bound"  # the bound fell faster than ruckig may brake (speed jump)


@quick_init
@dataclass(frozen=True)
class PlannerInput:
    """One control cycle's input: time, the odometry pose of S in W, the speed estimate, the perception output."""

    t_s: float
    odometry_w: Pose2D
    speed_mps: float
    tracks: TrackList


@dataclass(frozen=True)
class Passage:
    """How the line passes one gate.

    ``turning_pole`` is the pole the skier turns around (the one nearer the line joining the neighbouring
    gates); ``passage_w_m`` lies ``planner.passage_margin_m`` inside it on the gate line; ``crossing_w_m`` is
    where the planned line crosses the gate line (inside the window [passage point, other pole - margin]).
    """

    gate_id: int
    turning_pole: PoleSide
    pole_w_m: Vec2
    passage_w_m: Vec2
    window_y_m: tuple[float, float]
    crossing_w_m: Vec2


@quick_init
@dataclass(frozen=True)
class CommandLimits:
    """The limits in force this cycle. ``kappa_max_1pm`` = min(ski bound, lateral-acceleration bound at
    ``speed_for_bound_mps``); the target given to ruckig is clipped to ``target_bound_1pm`` (inside it)."""

    kappa_max_1pm: float
    kappa_ski_max_1pm: float
    lateral_accel_max_mps2: float
    speed_for_bound_mps: float
    target_bound_1pm: float
    rate_max_1pmps: float
    accel_max_1pmps2: float
    jerk_max_1pmps3: float


@quick_init
@dataclass(frozen=True)
class PlannerOutput:
    """The curvature command and why.

    ``kappa_raw_1pm`` is the tracking law's curvature before any limit; ``kappa_target_1pm`` that value
    clipped to the bound (ruckig's target); ``kappa_cmd_1pm`` and its derivatives are ruckig's new state,
    the command for the controller. Clearances are to the un-grown obstacle discs minus the robot's
    half-width (``math.inf`` with no obstacle): ``obstacle_clearance_m`` from the skier's position now (NaN
    when the input was invalid), ``plan_clearance_m`` the least along the planned line. ``target_gate_id`` is
    the next gate the line is drawn through (``NO_GATE_ID`` with none); ``passages`` covers the gates the
    line was planned through (a gate given up as out of reach keeps its entry but is not the target).
    ``gates_passed`` counts the gates behind the skier (not judged: the referee is elsewhere).
    """

    t_s: float
    status: PlannerStatus
    kappa_cmd_1pm: float
    kappa_rate_1pmps: float
    kappa_accel_1pmps2: float
    kappa_jerk_1pmps3: float
    kappa_raw_1pm: float
    kappa_target_1pm: float
    target_gate_id: int
    passages: tuple[Passage, ...]
    obstacle_clearance_m: float
    plan_clearance_m: float
    limits: CommandLimits
    limit_check: LimitCheck
    ruckig_result: str
    gates_passed: int

    @property
    def passage_points_w_m(self) -> tuple[Vec2, ...]:
        """The planned crossings of the next gates' lines, in order."""
        return tuple(p.crossing_w_m for p in self.passages)

    @property
    def radius_cmd_m(self) -> float:
        return 1.0 / abs(self.kappa_cmd_1pm) if self.kappa_cmd_1pm != 0.0 else math.inf
