"""The curvature law that follows the planned line: lag-compensated prediction, feed-forward and feedback.

The achieved curvature lags the command (the legs move slowly under their jerk limit, edging becomes
curvature through Howe's formula, paper eq. (2)): fitted on closed-loop runs, a dead time of 0.2-0.25 s then
a first-order lag of 0.15-0.2 s (RMS error 0.0063 1/m, against 0.0085 for a single 0.4 s lag). The planner
models exactly that (``CurvatureResponse``: ``curvature_dead_time_s``, ``curvature_lag_s``). The commands
still inside the dead time are known, so the pose ``preview_time_s`` ahead is predicted from them (a Smith
predictor; the skier turns at heading rate v kappa); the line is planned from that predicted pose, and the
law compares the prediction with the line: the line's
curvature there is the feed-forward, plus a second-order feedback on the lateral and heading errors with
length L = max(v T, L_min)

    kappa = kappa_line(x_p) + 2 zeta sin(e_psi) / L + e_y / L^2,

which, in distance travelled, makes the error decay like a damped oscillator of length L. With no gate ahead
the law returns the heading to the course heading with time constant ``heading_hold_time_s`` (the curvature
goes to 0 with the heading error). ``PathTracker`` is stateless; ``CurvatureResponse`` holds the model's
state (the achieved curvature and the commands in flight), owned by the planner.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from functools import lru_cache

from perception.messages import Pose2D
from planning.config import PathTrackingConfig
from planning.line import PlannedLine

PREDICTION_STEP_S = 0.05  # integration step of the pose prediction (the dead time's commands are sampled)


def wrap_angle_rad(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def lag_decay(t_s: float, lag_s: float) -> float:
    """How much of the gap between the achieved curvature and a held command a first-order lag ``lag_s``
    leaves after ``t_s`` (0: no lag)."""
    return math.exp(-t_s / lag_s) if lag_s > 0.0 else 0.0


class CurvatureResponse:
    """The planner's model of the curvature the skis carve: the command delayed by ``dead_time_s`` (rounded to
    whole ticks of ``dt_s``), then a first-order lag ``lag_s``. ``push`` advances it one tick with the command
    issued then; ``in_flight`` are the commands issued but not yet acting, oldest first."""

    def __init__(self, dead_time_s: float, lag_s: float, dt_s: float) -> None:
        self.dt_s = dt_s
        self.lag_s = lag_s
        self._delay_ticks = max(0, round(dead_time_s / dt_s))
        self._decay = lag_decay(dt_s, lag_s)  # per tick
        self._in_flight: deque[float] = deque(maxlen=self._delay_ticks or 1)
        self.kappa_1pm = 0.0
        self.reset()

    @staticmethod
    def from_config(config: PathTrackingConfig, dt_s: float) -> CurvatureResponse:
        return CurvatureResponse(config.curvature_dead_time_s, config.curvature_lag_s, dt_s)

    @property
    def dead_time_s(self) -> float:
        return self._delay_ticks * self.dt_s

    def reset(self, kappa_1pm: float = 0.0) -> None:
        self.kappa_1pm = kappa_1pm
        self._in_flight.clear()
        self._in_flight.extend([kappa_1pm] * self._delay_ticks)

    def push(self, kappa_cmd_1pm: float) -> None:
        if self._delay_ticks:
            acting = self._in_flight[0]
            self._in_flight.append(kappa_cmd_1pm)  # maxlen: the acting command leaves
        else:
            acting = kappa_cmd_1pm
        self.kappa_1pm = acting + (self.kappa_1pm - acting) * self._decay

    @property
    def in_flight(self) -> Sequence[float]:
        """Oldest first (a live view: do not keep it across ``push``)."""
        return self._in_flight if self._delay_ticks else ()


@lru_cache(maxsize=64)
def _prediction_steps(horizon_s: float, lag_s: float, dt_s: float) -> tuple[float, float, tuple[int, ...]]:
    """(step length, lag decay per step, tick index of each step's midpoint) of a prediction over
    ``horizon_s`` (constant per planner: computed once)."""
    steps = max(1, math.ceil(horizon_s / PREDICTION_STEP_S - 1e-9))
    dt = horizon_s / steps
    decay = lag_decay(dt, lag_s)
    return dt, decay, tuple(int((i + 0.5) * dt / dt_s) for i in range(steps))


def predict_pose(pose: Pose2D, speed_mps: float, response: CurvatureResponse, kappa_cmd_1pm: float,
                 horizon_s: float) -> tuple[Pose2D, float]:
    """The pose after ``horizon_s`` and the achieved curvature then: the commands in flight, then
    ``kappa_cmd_1pm`` held; the speed constant."""
    x, y, psi = pose.x_m, pose.y_m, pose.heading_rad
    dt, decay, ticks = _prediction_steps(horizon_s, response.lag_s, response.dt_s)
    in_flight = response.in_flight
    n = len(in_flight)
    k = response.kappa_1pm
    ds = speed_mps * dt
    for i in ticks:
        u = in_flight[i] if i < n else kappa_cmd_1pm
        k_next = u + (k - u) * decay
        dpsi = ds * 0.5 * (k + k_next)
        mid = psi + 0.5 * dpsi
        x += ds * math.cos(mid)
        y += ds * math.sin(mid)
        psi += dpsi
        k = k_next
    return Pose2D(x, y, psi), k


class PathTracker:
    """Curvature to follow a ``PlannedLine`` or to hold the course heading, from a predicted pose."""

    def __init__(self, config: PathTrackingConfig) -> None:
        self._cfg = config
        self._course_heading_rad = math.radians(config.course_heading_deg)

    def predict(self, pose: Pose2D, speed_mps: float, response: CurvatureResponse,
                kappa_cmd_1pm: float) -> tuple[Pose2D, float]:
        return predict_pose(pose, speed_mps, response, kappa_cmd_1pm, self._cfg.preview_time_s)

    def _length_m(self, speed_mps: float) -> float:
        return max(self._cfg.feedback_min_distance_m, abs(speed_mps) * self._cfg.feedback_time_s)

    def follow(self, line: PlannedLine, predicted: Pose2D, speed_mps: float) -> float:
        y_line = line.y_at(predicted.x_m)
        slope = line.slope_at(predicted.x_m)
        psi_line = math.atan(slope)
        e_y = (y_line - predicted.y_m) * math.cos(psi_line)
        e_psi = wrap_angle_rad(psi_line - predicted.heading_rad)
        length = self._length_m(speed_mps)
        return (line.kappa_at(predicted.x_m) + 2.0 * self._cfg.feedback_damping * math.sin(e_psi) / length
                + e_y / length**2)

    def hold_heading(self, predicted: Pose2D, speed_mps: float) -> float:
        e_psi = wrap_angle_rad(self._course_heading_rad - predicted.heading_rad)
        return e_psi / max(self._cfg.feedback_min_distance_m, abs(speed_mps) * self._cfg.heading_hold_time_s)
