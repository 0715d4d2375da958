"""The perception stage of the closed loop, on the application side: the perception source of the config
(``perception.source.VisionPerception`` or ``perception.oracle.OraclePerception``, DESIGN.md section 5) fed
with samples made from the simulator's step results, and the numbers a run reports about perception: samples
processed, detections, and the error of the confirmed gate tracks against the true gates (the odometry's
drift included: that is the error the planner lives with).
"""

from __future__ import annotations

import math
import statistics
import time
from typing import Any

import numpy as np

from autoski.config import Config
from perception.camera import PinholeCamera
from perception.messages import CameraPose, ObstacleKind, PerceptionMode, PerceptionReport, PerceptionSample, Pose2D
from perception.oracle import OraclePerception, TruthGate
from perception.source import PerceptionSource, VisionPerception
from sim.course import Course
from sim.messages import CameraFrame, StepResult


def camera_pose_s(frame: CameraFrame) -> CameraPose:
    """The camera's pose in the skier frame S as perception reads it, with gravity's up direction in S
    (the snow normal leans downhill on a slope; gates stand vertical)."""
    return CameraPose.from_rotations(frame.position_s, frame.rotation_s, frame.rotation_w)


def perception_source(course: Course, config: Config, rng: np.random.Generator) -> PerceptionSource:
    """The source ``perception.mode`` names: vision (the camera of ``config``) or the oracle on ``course``."""
    pc = config.perception
    if PerceptionMode(pc.mode) is PerceptionMode.ORACLE:
        gates = [TruthGate(g.x_m, g.y_m, g.width_m, g.color) for g in course.gates]  # type: ignore[arg-type]
        obstacles = [(o.x_m, o.y_m, o.radius_m, ObstacleKind(o.kind)) for o in course.obstacles]
        return OraclePerception(gates, obstacles, pc.oracle, rng)
    return VisionPerception(PinholeCamera.from_config(config.camera), gate=pc.gate, detector=pc.detector,
                            tracker=pc.tracker)


def perception_sample(result: StepResult, odometry: Pose2D) -> PerceptionSample:
    """The sample of a step: the camera frame when there is one, and the true pose (for the oracle)."""
    obs, truth = result.observation, result.truth
    frame = obs.frame
    return PerceptionSample(t_s=obs.t_s, odometry_w=odometry,
                            image_rgb=frame.rgb if frame is not None else None,
                            camera=camera_pose_s(frame) if frame is not None else None,
                            true_pose_w=Pose2D(truth.x_m, truth.y_m, truth.heading_rad))


class PerceptionPipeline:
    """``update`` once per camera frame (vision) or camera period (oracle)."""

    def __init__(self, course: Course, config: Config, rng: np.random.Generator) -> None:
        self.source = perception_source(course, config, rng)
        self.mode = self.source.mode
        self._gates = [(g.x_m, g.y_m) for g in course.gates]
        self.frames = 0
        self.detections = 0
        self._errors: list[float] = []
        self._busy_s = 0.0

    def update(self, result: StepResult, odometry: Pose2D) -> PerceptionReport:
        t0 = time.perf_counter()
        self.frames += 1
        report = self.source.update(perception_sample(result, odometry))
        if report.detections is not None:
            self.detections += len(report.detections.gates)
        self._busy_s += time.perf_counter() - t0
        for tr in report.tracks.confirmed():
            d = min(math.hypot(tr.center_w_m[0] - gx, tr.center_w_m[1] - gy) for gx, gy in self._gates) \
                if self._gates else math.inf
            if math.isfinite(d):
                self._errors.append(d)
        return report

    def summary(self) -> dict[str, Any]:
        errs = self._errors
        return {
            "mode": self.mode.value,
            "updates": self.frames,
            "gate_detections": self.detections,
            "track_position_error_median_m": round(statistics.median(errs), 4) if errs else None,
            "track_position_error_p95_m": round(float(np.percentile(errs, 95)), 4) if errs else None,
            "ms_per_update": round(1000.0 * self._busy_s / self.frames, 3) if self.frames else None,
        }
