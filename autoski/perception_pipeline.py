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
from dataclasses import replace
from typing import Any

import numpy as np

from autoski.config import Config, OracleConfig
from perception.camera import PinholeCamera
from perception.detector import GateDetector
from perception.messages import (
    CameraPose,
    Detections,
    GateTrack,
    ObstacleEstimate,
    ObstacleKind,
    PerceptionSource,
    Pose2D,
    TrackList,
)
from perception.oracle import OracleObstacles, OracleSource, TruthGate
from perception.tracker import GateTracker
from sim.course import Course
from sim.messages import CameraFrame, StepResult


class OracleFusion:
    """The oracle's reports fused into tracks: gates and obstacles are static in W, so each id's position
    (and gate width) is the inverse-variance weighted mean of its reports so far.

    The oracle draws fresh noise every report (sigma = position_sigma_m + position_sigma_per_m * range,
    about 0.25 m at 20 m); unfused, the planner's passage windows and keep-out discs jumped by that much
    between replans and the line and obstacle sides flip-flopped. Vision's tracker (a Kalman filter per
    gate) does the same for its tracks.
    """

    def __init__(self, cfg: OracleConfig) -> None:
        self._cfg = cfg
        self._gates: dict[int, tuple[float, float, float, float, float]] = {}  # id: (sum w, w x, w y, ww, ww w)
        self._obstacles: dict[int, tuple[float, float, float, float]] = {}  # id: (sum w, w x, w y, w r)
        self._obstacle_seen_s: dict[int, float] = {}
        self._last: tuple[TrackList, TrackList] | None = None  # (report, fused): a report is fused once

    def fuse(self, tracks: TrackList, obstacles: tuple[ObstacleEstimate, ...], odometry: Pose2D) -> TrackList:
        if self._last is not None and self._last[0] is tracks:
            return replace(self._last[1], obstacles=self._fuse_obstacles(obstacles, odometry))
        fused_list = TrackList(t_s=tracks.t_s, source=tracks.source, tracks=self._fuse_gates(tracks),
                               obstacles=self._fuse_obstacles(obstacles, odometry))
        self._last = (tracks, fused_list)
        return fused_list

    def _fuse_gates(self, tracks: TrackList) -> tuple[GateTrack, ...]:
        fused: list[GateTrack] = []
        for tr in tracks.tracks:
            if tr.last_seen_s < tracks.t_s:  # not reported now (dropout, out of view): keep the fused estimate
                prev = self._gates.get(tr.track_id)
            else:
                sw, sx, sy, swd, sd = self._gates.get(tr.track_id, (0.0, 0.0, 0.0, 0.0, 0.0))
                w = 1.0 / max(tr.cov_w[0][0], 1e-9)
                wd = 1.0 / max(tr.cov_w[2][2], 1e-9)
                prev = (sw + w, sx + w * tr.center_w_m[0], sy + w * tr.center_w_m[1], swd + wd, sd + wd * tr.width_m)
                self._gates[tr.track_id] = prev
            if prev is None:
                fused.append(tr)
                continue
            sw, sx, sy, swd, sd = prev
            v, vd = 1.0 / sw, 1.0 / swd
            fused.append(replace(tr, center_w_m=(sx / sw, sy / sw), width_m=sd / swd,
                                 cov_w=((v, 0.0, 0.0), (0.0, v, 0.0), (0.0, 0.0, vd))))
        return tuple(fused)

    def _fuse_obstacles(self, obstacles: tuple[ObstacleEstimate, ...],
                        odometry: Pose2D) -> tuple[ObstacleEstimate, ...]:
        obs: list[ObstacleEstimate] = []
        for ob in obstacles:
            acc = self._obstacles.get(ob.obstacle_id)
            if acc is None or ob.last_seen_s > self._obstacle_seen_s.get(ob.obstacle_id, -math.inf):
                self._obstacle_seen_s[ob.obstacle_id] = ob.last_seen_s
                rng_m = math.hypot(ob.center_w_m[0] - odometry.x_m, ob.center_w_m[1] - odometry.y_m)
                sigma = self._cfg.position_sigma_m + self._cfg.position_sigma_per_m * rng_m
                w = 1.0 / max(sigma * sigma, 1e-9)
                sw, sx, sy, sr = acc or (0.0, 0.0, 0.0, 0.0)
                acc = (sw + w, sx + w * ob.center_w_m[0], sy + w * ob.center_w_m[1], sr + w * ob.radius_m)
                self._obstacles[ob.obstacle_id] = acc
            sw, sx, sy, sr = acc
            obs.append(replace(ob, center_w_m=(sx / sw, sy / sw), radius_m=sr / sw))
        return tuple(obs)


def camera_pose_s(frame: CameraFrame) -> CameraPose:
    """The camera's pose in the skier frame S as perception reads it, with gravity's up direction in S
    (the snow normal leans downhill on a slope; gates stand vertical)."""
    up = frame.rotation_s @ frame.rotation_w[2, :]
    return CameraPose(position_s_m=(float(frame.position_s[0]), float(frame.position_s[1]), float(frame.position_s[2])),
                      rotation_s_c=tuple(tuple(float(v) for v in row) for row in frame.rotation_s),  # type: ignore[arg-type]
                      up_s=(float(up[0]), float(up[1]), float(up[2])))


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
            self._fusion = OracleFusion(pc.oracle)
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
            tracks = self._fusion.fuse(tracks, obstacles, odometry)
        else:
            frame = obs.frame
            assert frame is not None
            det = self._detector.detect(frame.rgb, camera_pose_s(frame), frame.t_s)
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
