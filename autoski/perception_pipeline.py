"""The perception stage of the closed loop: ``vision`` (trunk camera -> OpenCV detector -> Kalman tracker)
or ``oracle`` (ground truth in the field of view, with noise, dropout and delay; no rendering), both
ending in the same ``TrackList`` for the planner (DESIGN.md section 5).

It also keeps the numbers a run reports about perception: frames processed, detections, confirmed
tracks, and the error of the confirmed gate tracks against the true gates (the odometry's drift
included: that is the error the planner lives with).
"""

from __future__ import annotations

import math
import statistics
import time
from typing import Any

import numpy as np

from autoski.config import Config
from perception.camera import PinholeCamera
from perception.detector import GateDetector
from perception.messages import CameraPose, Detections, ObstacleKind, PerceptionSource, Pose2D, TrackList
from perception.oracle import OracleObstacles, OracleSource, TruthGate
from perception.tracker import GateTracker
from sim.course import Course
from sim.messages import StepResult


class PerceptionPipeline:
    """``update`` once per camera frame (vision) or camera period (oracle)."""

    def __init__(self, course: Course, config: Config, rng: np.random.Generator) -> None:
        self.mode = config.perception.mode
        self.course = course
        pc = config.perception
        self._gates = [(g.x_m, g.y_m) for g in course.gates]
        self.frames = 0
        self.detections = 0
        self.last_detections: Detections | None = None
        self._errors: list[float] = []
        self._busy_s = 0.0
        if self.mode == "oracle":
            truth = [TruthGate(g.x_m, g.y_m, g.width_m, g.color) for g in course.gates]  # type: ignore[arg-type]
            self._oracle = OracleSource(truth, pc.oracle, rng)
            self._oracle_obstacles = OracleObstacles(
                [(o.x_m, o.y_m, o.radius_m, ObstacleKind(o.kind)) for o in course.obstacles], pc.oracle, rng)
        else:
            camera = PinholeCamera.from_config(config.camera)
            self._detector = GateDetector(camera, pc.gate, pc.detector)
            self._tracker = GateTracker(camera, pc.gate, pc.tracker)

    def empty(self) -> TrackList:
        src = PerceptionSource.ORACLE if self.mode == "oracle" else PerceptionSource.VISION
        return TrackList(t_s=0.0, source=src, tracks=())

    def update(self, result: StepResult, odometry: Pose2D) -> TrackList:
        t0 = time.perf_counter()
        obs, truth = result.observation, result.truth
        self.frames += 1
        if self.mode == "oracle":
            true_pose = Pose2D(truth.x_m, truth.y_m, truth.heading_rad)
            tracks = self._oracle.update(obs.t_s, true_pose, odometry)
            obstacles = self._oracle_obstacles.update(obs.t_s, true_pose, odometry)
            tracks = TrackList(t_s=tracks.t_s, source=tracks.source, tracks=tracks.tracks, obstacles=obstacles)
        else:
            frame = obs.frame
            assert frame is not None
            pose = CameraPose(position_s_m=tuple(float(v) for v in frame.position_s),  # type: ignore[arg-type]
                              rotation_s_c=tuple(tuple(float(v) for v in row) for row in frame.rotation_s))  # type: ignore[arg-type]
            det = self._detector.detect(frame.rgb, pose, frame.t_s)
            self.last_detections = det
            self.detections += len(det.gates)
            tracks = self._tracker.update(det, odometry)
        self._busy_s += time.perf_counter() - t0
        for tr in tracks.confirmed():
            d = min(math.hypot(tr.center_w_m[0] - gx, tr.center_w_m[1] - gy) for gx, gy in self._gates) \
                if self._gates else math.inf
            if math.isfinite(d):
                self._errors.append(d)
        return tracks

    def summary(self) -> dict[str, Any]:
        errs = self._errors
        return {
            "mode": self.mode,
            "updates": self.frames,
            "gate_detections": self.detections,
            "track_position_error_median_m": round(statistics.median(errs), 4) if errs else None,
            "track_position_error_p95_m": round(float(np.percentile(errs, 95)), 4) if errs else None,
            "ms_per_update": round(1000.0 * self._busy_s / self.frames, 3) if self.frames else None,
        }
