"""Obstacle tracker: rock and tree detections in the skier frame S -> static obstacle tracks in W.

DESIGN.md section 5 ("Perception"): obstacles are static in W, like gates (perception/tracker.py), so each
has a filterpy ``KalmanFilter`` (state: centre x, y; identity transition; process noise = the odometry's drift
relative to the world). A detection's measurement is its ground position with the detector's covariance,
which grows with range and is long along the line of sight: the range comes from the obstacle's apparent
size and from the snow plane, and a rock half hidden behind a crest is ranged metres too far, with a sigma
to match (seed 112: 26 m +- 4.2 m for a rock 17.8 m away). Rotated into W and inflated by the odometry's
noise, that covariance is what lets the far, poor sightings of one obstacle fold into its track instead of
strung-out duplicates: per kind, chi-square gated Mahalanobis costs and ``scipy.optimize.linear_sum_assignment``
(gated-out cells get a large finite cost) assign detections to tracks; a detection no track can take starts
a tentative track; M of N confirms it; a track missed ``delete_misses`` times in a row while it should be in
view ends (a phantom seen a few times at range); tracks left behind are forgotten. Only confirmed obstacles
are reported, under stable ids: the planner commits its passing side per id (planning/line.py). The radius is
the detections' mean weighted by the inverse squared range (near sightings are sharper).

Roles, Stone Soup style: ``ObstacleMeasurementModel.measure``, ``ObstacleVisibility.expected``,
``ObstacleTracker.update``. No clock: time comes with the detections.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from filterpy.kalman import KalmanFilter

from perception.association import (
    GATED_OUT_COST,
    assign,
    gate_threshold,
    window_cannot_confirm,
    window_confirms,
)
from perception.camera import PinholeCamera
from perception.config import TrackerConfig
from perception.messages import CameraPose, Mat2, ObstacleDetection, ObstacleEstimate, ObstacleKind, Pose2D, Vec2

FloatArray = npt.NDArray[np.float64]

VISIBLE_HEIGHT_M = 0.2  # the point of an obstacle that must be in the image for it to be expected seen
MIN_RANGE_FOR_RADIUS_M = 1.0


def point_to_world(p_s_m: Vec2, cov_s_m2: Mat2, pose: Pose2D, heading_sigma_rad: float,
                   odometry_sigma_m: float) -> tuple[FloatArray, FloatArray]:
    """A ground point of S and its covariance in W: R C R^T for the heading rotation R, plus the heading noise
    (it moves the point across its line of sight by r sigma_psi) and the odometry's position noise."""
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    px, py = p_s_m
    wx, wy = pose.x_m + c * px - s * py, pose.y_m + s * px + c * py
    rot = np.array([[c, -s], [s, c]])
    cov = rot @ np.asarray(cov_s_m2, dtype=np.float64) @ rot.T
    lateral = np.array([-(wy - pose.y_m), wx - pose.x_m])  # r times the unit vector across the line of sight
    cov += heading_sigma_rad**2 * np.outer(lateral, lateral) + odometry_sigma_m**2 * np.eye(2)
    return np.array([wx, wy]), cov


class ObstacleMeasurementModel:
    """Maps an obstacle detection in S to a measurement (z, R) of the obstacle's centre in W."""

    def __init__(self, cfg: TrackerConfig) -> None:
        self._sig_psi = math.radians(cfg.heading_sigma_deg)
        self._sig_odo = cfg.odometry_sigma_m

    def measure(self, det: ObstacleDetection, pose: Pose2D) -> tuple[FloatArray, FloatArray]:
        return point_to_world(det.ground_s_m, det.cov_s_m2, pose, self._sig_psi, self._sig_odo)


class ObstacleVisibility:
    """Which obstacles the camera should see: in range and a point just above the snow inside the image."""

    def __init__(self, camera: PinholeCamera, cfg: TrackerConfig) -> None:
        self.camera = camera
        self.cfg = cfg

    def expected(self, centres_w_m: FloatArray, pose: Pose2D, camera_pose: CameraPose) -> npt.NDArray[np.bool_]:
        n = centres_w_m.shape[0]
        out = np.zeros(n, dtype=bool)
        if n == 0:
            return out
        cfg, cam = self.cfg, self.camera
        for i, (x, y) in enumerate(centres_w_m.tolist()):
            sx, sy = pose.to_skier((x, y))
            if not cfg.visible_min_range_m <= math.hypot(sx, sy) <= cfg.visible_max_range_m:
                continue
            uv, depth = cam.project(camera_pose, np.array([[sx, sy, VISIBLE_HEIGHT_M]]))
            u, v = float(uv[0, 0]), float(uv[0, 1])
            m = cfg.visible_margin_px
            out[i] = bool(depth[0] > 0.1 and m <= u <= cam.width_px - 1 - m and m <= v <= cam.height_px - 1 - m)
        return out


@dataclass(eq=False)
class _ObstacleTrack:
    obstacle_id: int
    kind: ObstacleKind
    kf: KalmanFilter
    window: deque[bool]
    radius_sum: float  # sum of w r
    radius_weight: float  # sum of w, w = 1 / max(range, 1)^2
    first_seen_s: float
    last_seen_s: float
    hits: int = 1
    misses: int = 0
    confirmed: bool = False

    @property
    def radius_m(self) -> float:
        return self.radius_sum / self.radius_weight

    def add_radius(self, radius_m: float, range_m: float) -> None:
        w = 1.0 / max(range_m, MIN_RANGE_FOR_RADIUS_M) ** 2
        self.radius_sum += w * radius_m
        self.radius_weight += w


class ObstacleTracker:
    """``update`` once per camera frame, in time order; ``reset`` starts a new run."""

    def __init__(self, camera: PinholeCamera, cfg: TrackerConfig) -> None:
        self.cfg = cfg
        self.measurement_model = ObstacleMeasurementModel(cfg)
        self.visibility = ObstacleVisibility(camera, cfg)
        self._gate_d2 = gate_threshold(cfg.gate_probability, 2)
        self.reset()

    def reset(self) -> None:
        self._tracks: list[_ObstacleTrack] = []
        self._next_id = 0
        self._t_s: float | None = None

    @property
    def track_count(self) -> int:
        return len(self._tracks)

    def update(self, detections: tuple[ObstacleDetection, ...], pose: Pose2D, camera_pose: CameraPose,
               t_s: float) -> tuple[ObstacleEstimate, ...]:
        """Fold one frame's obstacle detections (in S) into the tracks; ``pose`` is the odometry pose of S in W
        at ``t_s``, ``camera_pose`` the camera in S then. Returns the confirmed obstacles, by id."""
        cfg = self.cfg
        dt = 0.0 if self._t_s is None else max(0.0, t_s - self._t_s)
        self._t_s = t_s
        tracks = self._tracks
        if not tracks and not detections:
            return ()
        if dt > 0.0:
            q = cfg.drift_sigma_m**2 * dt
            for tr in tracks:
                tr.kf.P += q * np.eye(2)
        meas = [self.measurement_model.measure(d, pose) for d in detections]
        track_of = self._associate(tracks, detections, meas)
        centres = np.array([tr.kf.x for tr in tracks], dtype=np.float64).reshape(-1, 2)
        expected = self.visibility.expected(centres, pose, camera_pose)
        hit = np.zeros(len(tracks), dtype=bool)
        for j, ti in enumerate(track_of):
            if ti < 0:
                continue
            tr = tracks[ti]
            z, R = meas[j]
            tr.kf.update(z, R=R)
            tr.add_radius(detections[j].radius_m, detections[j].range_m)
            tr.hits += 1
            tr.misses = 0
            tr.last_seen_s = t_s
            hit[ti] = True
        kept: list[_ObstacleTrack] = []
        for ti, tr in enumerate(tracks):
            if not tr.confirmed and (hit[ti] or expected[ti]):
                tr.window.append(bool(hit[ti]))
                if window_confirms(tr.window, cfg.confirm_hits):
                    tr.confirmed = True
            elif not hit[ti] and expected[ti]:
                tr.misses += 1
            if not self._ends(tr, pose):
                kept.append(tr)
        kept = self._merge_duplicates(kept)
        for j, ti in enumerate(track_of):
            if ti >= 0 or detections[j].range_m > cfg.max_init_range_m:
                continue
            kept.append(self._initiate(detections[j], meas[j], t_s))
        self._tracks = kept
        return tuple(ObstacleEstimate(tr.obstacle_id, tr.kind, (float(tr.kf.x[0]), float(tr.kf.x[1])), tr.radius_m,
                                      tr.hits, tr.last_seen_s)
                     for tr in sorted(kept, key=lambda k: k.obstacle_id) if tr.confirmed)

    # ------------------------------------------------------------------ roles

    def _associate(self, tracks: list[_ObstacleTrack], detections: tuple[ObstacleDetection, ...],
                   meas: list[tuple[FloatArray, FloatArray]]) -> list[int]:
        """Detection j -> track index (or -1): gated Mahalanobis costs, same kind only, Hungarian."""
        track_of = [-1] * len(detections)
        if not tracks or not detections:
            return track_of
        cost = np.full((len(tracks), len(detections)), GATED_OUT_COST)
        for t, tr in enumerate(tracks):
            x, P = tr.kf.x, tr.kf.P
            for j, (z, R) in enumerate(meas):
                if detections[j].kind is not tr.kind:
                    continue
                e = z - x
                S = P + R
                d2 = float(e @ np.linalg.solve(S, e))
                if math.isfinite(d2) and d2 <= self._gate_d2:
                    cost[t, j] = d2 / self._gate_d2
        for r, c in assign(cost):
            track_of[c] = r
        return track_of

    def _initiate(self, det: ObstacleDetection, m: tuple[FloatArray, FloatArray], t_s: float) -> _ObstacleTrack:
        kf = KalmanFilter(dim_x=2, dim_z=2)
        kf.F = np.eye(2)
        kf.H = np.eye(2)
        kf.x = m[0].copy()
        kf.P = m[1].copy()
        tr = _ObstacleTrack(self._next_id, det.kind, kf, deque([True], maxlen=self.cfg.confirm_window), 0.0, 0.0,
                            t_s, t_s, confirmed=self.cfg.confirm_hits <= 1)
        tr.add_radius(det.radius_m, det.range_m)
        self._next_id += 1
        return tr

    def _ends(self, tr: _ObstacleTrack, pose: Pose2D) -> bool:
        cfg = self.cfg
        if -pose.to_skier((float(tr.kf.x[0]), float(tr.kf.x[1])))[0] > cfg.forget_behind_m:
            return True
        if not tr.confirmed:
            return window_cannot_confirm(tr.window, cfg.confirm_hits, cfg.confirm_window)
        return tr.misses >= cfg.delete_misses

    def _merge_duplicates(self, tracks: list[_ObstacleTrack]) -> list[_ObstacleTrack]:
        """Two tracks of one kind whose centres agree (Mahalanobis, or closer than ``obstacle_merge_m``) are one
        obstacle: the older id is kept, its filter updated with the other's estimate."""
        out: list[_ObstacleTrack] = []
        for tr in sorted(tracks, key=lambda k: k.obstacle_id):
            for keep in out:
                if keep.kind is not tr.kind:
                    continue
                e = tr.kf.x - keep.kf.x
                close = math.hypot(float(e[0]), float(e[1])) < self.cfg.obstacle_merge_m
                if close or float(e @ np.linalg.solve(keep.kf.P + tr.kf.P, e)) <= self._gate_d2:
                    keep.kf.update(tr.kf.x.copy(), R=tr.kf.P.copy())
                    keep.radius_sum += tr.radius_sum
                    keep.radius_weight += tr.radius_weight
                    keep.hits += tr.hits
                    keep.confirmed = keep.confirmed or tr.confirmed
                    keep.last_seen_s = max(keep.last_seen_s, tr.last_seen_s)
                    break
            else:
                out.append(tr)
        return out
