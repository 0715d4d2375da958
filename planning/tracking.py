"""The curvature law that follows the planned line: lag-compensated prediction, feed-forward and feedback.

The achieved curvature lags the command by about 0.2-0.4 s (the legs move slowly, edging becomes curvature
through Howe's formula, paper eq. (2)). The planner models that as a first-order lag (``curvature_lag_s``)
and predicts the pose ``preview_time_s`` ahead with it (the skier turns at heading rate v kappa); the line
is planned from that predicted pose, and the law compares the prediction with the line: the line's
curvature there is the feed-forward, plus a second-order feedback on the lateral and heading errors with
length L = max(v T, L_min)

    kappa = kappa_line(x_p) + 2 zeta sin(e_psi) / L + e_y / L^2,

which, in distance travelled, makes the error decay like a damped oscillator of length L. With no gate ahead
the law returns the heading to the course heading with time constant ``heading_hold_time_s`` (the curvature
goes to 0 with the heading error). Stateless: the lag model's state is the caller's.
"""

from __future__ import annotations

import math

from autoski.config import PathTrackingConfig
from perception.messages import Pose2D
from planning.line import PlannedLine

PREDICTION_SUBSTEPS = 4


def wrap_angle_rad(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def lagged_curvature_1pm(kappa_achieved_1pm: float, kappa_cmd_1pm: float, lag_s: float, t_s: float) -> float:
    """The achieved curvature after ``t_s`` with the command held (first-order lag)."""
    if lag_s <= 0.0:
        return kappa_cmd_1pm
    return kappa_cmd_1pm + (kappa_achieved_1pm - kappa_cmd_1pm) * math.exp(-t_s / lag_s)


def predict_pose(pose: Pose2D, speed_mps: float, kappa_achieved_1pm: float, kappa_cmd_1pm: float, lag_s: float,
                 horizon_s: float) -> tuple[Pose2D, float]:
    """The pose after ``horizon_s`` and the achieved curvature then, the command held, the speed constant."""
    x, y, psi = pose.x_m, pose.y_m, pose.heading_rad
    dt = horizon_s / PREDICTION_SUBSTEPS
    k_prev = kappa_achieved_1pm
    for i in range(1, PREDICTION_SUBSTEPS + 1):
        k_next = lagged_curvature_1pm(kappa_achieved_1pm, kappa_cmd_1pm, lag_s, i * dt)
        dpsi = speed_mps * dt * 0.5 * (k_prev + k_next)
        mid = psi + 0.5 * dpsi
        x += speed_mps * dt * math.cos(mid)
        y += speed_mps * dt * math.sin(mid)
        psi += dpsi
        k_prev = k_next
    return Pose2D(x, y, psi), k_prev


class PathTracker:
    """Curvature to follow a ``PlannedLine`` or to hold the course heading, from a predicted pose."""

    def __init__(self, config: PathTrackingConfig) -> None:
        self._cfg = config
        self._course_heading_rad = math.radians(config.course_heading_deg)

    def predict(self, pose: Pose2D, speed_mps: float, kappa_achieved_1pm: float,
                kappa_cmd_1pm: float) -> tuple[Pose2D, float]:
        return predict_pose(pose, speed_mps, kappa_achieved_1pm, kappa_cmd_1pm, self._cfg.curvature_lag_s,
                            self._cfg.preview_time_s)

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
