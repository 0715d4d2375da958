"""Gate tracker: detections of the skier frame S -> static gate tracks in the (odometry) world frame W.

Stone Soup style roles, each a small class with one verb:

- ``GateMeasurementModel.measure``: a ``GateDetection`` and the odometry pose -> measurement hypotheses in W
  (linear in the state; covariance rotated into W and inflated by the odometry's position/heading noise).
- ``VisibilityModel.expected``: which tracks the camera should see now (FOV, range, image margin).
- ``MahalanobisHungarianAssociator.associate``: chi-square gated Mahalanobis costs, colour-mismatch penalty,
  ``scipy.optimize.linear_sum_assignment``; gated-out cells get a large finite cost, never inf or NaN.
- ``GateInitiator.initiate``: a tentative track from an unassociated detection that knows its side.
- ``GateConfirmer.confirms``: M of N hits, and the gate localised (one pole known to ``confirm_max_sigma_m``).
- ``GateDeleter.delete``: tentative tracks that can no longer make M of N, confirmed tracks missed too often
  while in view, tracks left behind.
- obstacles: ``perception.obstacles.ObstacleTracker`` (a Kalman filter per rock or tree, the same gating).
- ``GateTracker.update``: one camera frame (``Detections`` + odometry pose) -> ``TrackList``.

Gates are static in W, so each track's filterpy ``KalmanFilter`` (state: centre x, centre y, width; the gate
line runs along W y) has an identity transition; its process noise absorbs the odometry's drift relative to
the gates. Nothing here reads a clock: time comes with the detections.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt
from filterpy.kalman import KalmanFilter

from autoski.foundation.records import GateGeometryConfig
from perception.association import (
    GATED_OUT_COST,
    assign,
    gate_threshold,
    window_cannot_confirm,
    window_confirms,
)
from perception.camera import PinholeCamera
from perception.config import TrackerConfig
from perception.messages import (
    CameraPose,
    Detections,
    GateColor,
    GateDetection,
    GateExtent,
    GateTrack,
    Mat2,
    PerceptionMode,
    PoleSide,
    Pose2D,
    TrackList,
    TrackStatus,
)
from perception.obstacles import ObstacleTracker

FloatArray = npt.NDArray[np.float64]


_H_BOTH = np.eye(3)
_H_LEFT = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.5]])  # left pole = (x, y + w/2)
_H_RIGHT = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -0.5]])


@dataclass(frozen=True)
class Measurement:
    """One hypothesis of a detection in W: z = H x + noise(R). ``can_initiate``: the hypothesis fixes the
    gate (both poles, or one pole with its side known)."""

    z: FloatArray
    H: FloatArray
    R: FloatArray
    color: GateColor
    can_initiate: bool
    penalty: float = 0.0  # added to the association cost


class GateMeasurementModel:
    """Maps detections in S to measurements of the gate state (x, y, width) in W."""

    def __init__(self, gate: GateGeometryConfig, cfg: TrackerConfig) -> None:
        self.gate = gate
        self.cfg = cfg
        self._sig_psi = math.radians(cfg.heading_sigma_deg)

    def _pole_w(self, p_s: tuple[float, float], cov_s: Mat2, pose: Pose2D) -> tuple[float, float, list[float]]:
        """A pole (x, y) in W and its covariance [xx, xy, yy] (rotated, plus the heading noise across the line
        of sight)."""
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        px, py = p_s
        wx, wy = pose.x_m + c * px - s * py, pose.y_m + s * px + c * py
        (a, b), (_, d) = cov_s
        # R C R^T for R = [[c, -s], [s, c]]
        xx = c * c * a - 2 * c * s * b + s * s * d
        xy = c * s * (a - d) + (c * c - s * s) * b
        yy = s * s * a + 2 * c * s * b + c * c * d
        # heading noise moves the pole across its line of sight by r sigma_psi: (r sigma_psi)^2 u u^T with
        # u = (-dy, dx) / r, i.e. sigma_psi^2 (-dy, dx)(-dy, dx)^T
        k = self._sig_psi**2
        dx, dy = wx - pose.x_m, wy - pose.y_m
        xx += k * dy * dy
        xy -= k * dx * dy
        yy += k * dx * dx
        # a panel moving in the wind (swung, twisted) changes its apparent size: a range error proportional to the
        # range, along the line of sight, (f r)^2 v v^T with v = (dx, dy) / r
        f = self.cfg.panel_motion_range_fraction
        if f > 0.0:
            xx += f * f * dx * dx
            xy += f * f * dx * dy
            yy += f * f * dy * dy
        return wx, wy, [xx, xy, yy]

    def measure(self, det: GateDetection, pose: Pose2D) -> list[Measurement]:
        """One measurement per hypothesis (two for a pole of unknown side, the second with a penalty)."""
        odo = self.cfg.odometry_sigma_m**2
        if det.extent is GateExtent.BOTH_POLES:
            lx, ly, cl = self._pole_w(det.poles[0].ground_s_m, det.poles[0].cov_s_m2, pose)
            rx, ry, cr = self._pole_w(det.poles[1].ground_s_m, det.poles[1].cov_s_m2, pose)
            z = np.array([0.5 * (lx + rx), 0.5 * (ly + ry), ly - ry])
            # z = A [pl; pr] with independent poles: R = A blockdiag(Cl, Cr) A^T
            sxx, sxy, syy = cl[0] + cr[0], cl[1] + cr[1], cl[2] + cr[2]
            R = np.array([[0.25 * sxx + odo, 0.25 * sxy, 0.5 * (cl[1] - cr[1])],
                          [0.25 * sxy, 0.25 * syy + odo, 0.5 * (cl[2] - cr[2])],
                          [0.5 * (cl[1] - cr[1]), 0.5 * (cl[2] - cr[2]), syy]])
            return [Measurement(z, _H_BOTH, R, det.color, True)]
        pole = det.poles[0]
        wx, wy, c = self._pole_w(pole.ground_s_m, pole.cov_s_m2, pose)
        R = np.array([[c[0] + odo, c[1]], [c[1], c[2] + odo]])
        if pole.side is PoleSide.LEFT:
            return [Measurement(np.array([wx, wy]), _H_LEFT, R, det.color, True)]
        if pole.side is PoleSide.RIGHT:
            return [Measurement(np.array([wx, wy]), _H_RIGHT, R, det.color, True)]
        # unknown side: the point is the panel centre, half a panel inward of its pole
        half = 0.5 * self.gate.panel_width_m
        R[1, 1] += (0.5 * half) ** 2
        return [Measurement(np.array([wx, wy + half]), _H_LEFT, R, det.color, False),
                Measurement(np.array([wx, wy - half]), _H_RIGHT, R, det.color, False)]


@dataclass(eq=False)
class _Track:
    track_id: int
    kf: KalmanFilter
    first_seen_s: float
    last_seen_s: float
    votes: dict[GateColor, int]
    window: deque[bool]
    status: TrackStatus = TrackStatus.TENTATIVE
    hits: int = 1
    misses: int = 0
    t_s: float = 0.0

    color: GateColor = GateColor.RED

    def vote(self, color: GateColor) -> None:
        """Count one more sighting in ``color``; the track's colour is the most voted (ties: seen first)."""
        self.votes[color] = self.votes.get(color, 0) + 1
        self.color = max(self.votes, key=lambda c: self.votes[c])


class VisibilityModel:
    """Which gates the camera should see: a panel centre inside the image (with margin), in range."""

    def __init__(self, camera: PinholeCamera, gate: GateGeometryConfig, cfg: TrackerConfig) -> None:
        self.camera = camera
        self.gate = gate
        self.cfg = cfg

    def expected(self, states: FloatArray, pose: Pose2D, camera_pose: CameraPose) -> npt.NDArray[np.bool_]:
        """For each state row (x, y, width) in W: should its gate be detected in this frame? (One of its
        panels in range and inside the image by the margin plus half the panel.)"""
        n = states.shape[0]
        out = np.zeros(n, dtype=bool)
        if n == 0:
            return out
        g, cfg, cam = self.gate, self.cfg, self.camera
        inward = 0.5 * g.panel_width_m
        zc = g.panel_bottom_m + 0.5 * g.panel_height_m
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        r = [v for row in camera_pose.rotation_s_c for v in row]
        ox, oy, oz = camera_pose.position_s_m
        lo_r, hi_r = cfg.visible_min_range_m, cfg.visible_max_range_m
        for i, (x, y, w) in enumerate(states.tolist()):
            for py in (y + 0.5 * w - inward, y - 0.5 * w + inward):
                dx, dy = x - pose.x_m, py - pose.y_m
                sx, sy = c * dx + s * dy, -s * dx + c * dy
                rng = math.hypot(sx, sy)
                if not lo_r <= rng <= hi_r:
                    continue
                px, py_, pz = sx - ox, sy - oy, zc - oz
                X = r[0] * px + r[3] * py_ + r[6] * pz
                Y = r[1] * px + r[4] * py_ + r[7] * pz
                Z = r[2] * px + r[5] * py_ + r[8] * pz
                if Z <= 0.1:
                    continue
                u = cam.fx_px * X / Z + cam.cx_px
                v = cam.fy_px * Y / Z + cam.cy_px
                m = cfg.visible_margin_px + 0.5 * g.panel_height_m * cam.fy_px / Z
                if m <= u <= cam.width_px - 1 - m and m <= v <= cam.height_px - 1 - m:
                    out[i] = True
                    break
        return out


class AssociationStatus(StrEnum):
    ASSIGNED = "assigned"
    UNASSIGNED = "unassigned"


@dataclass(frozen=True)
class Association:
    """Result of one association: ``track_of[d]`` is the track index of detection d (-1: none), with the
    hypothesis used; ``cost`` is the matrix given to the Hungarian solver (finite everywhere)."""

    track_of: tuple[int, ...]
    hypothesis_of: tuple[int, ...]
    cost: FloatArray
    gated: npt.NDArray[np.bool_]  # detection d falls inside the gate of some track

    def status(self, d: int) -> AssociationStatus:
        return AssociationStatus.ASSIGNED if self.track_of[d] >= 0 else AssociationStatus.UNASSIGNED


def _mahalanobis3(y0: float, y1: float, y2: float, a: float, b: float, c: float, d: float, e: float,
                  f: float) -> float:
    """y^T S^-1 y for S = [[a, b, c], [b, d, e], [c, e, f]] (inf when S is not positive definite)."""
    A = d * f - e * e
    B = c * e - b * f
    C = b * e - c * d
    det = a * A + b * B + c * C
    if not det > 0.0:
        return math.inf
    D = a * f - c * c
    E = b * c - a * e
    F = a * d - b * b
    return (A * y0 * y0 + D * y1 * y1 + F * y2 * y2 + 2.0 * (B * y0 * y1 + C * y0 * y2 + E * y1 * y2)) / det


class MahalanobisHungarianAssociator:
    """Chi-square gating on the Mahalanobis distance, then the optimal one-to-one assignment."""

    def __init__(self, cfg: TrackerConfig) -> None:
        self.cfg = cfg
        self._gate = {k: gate_threshold(cfg.gate_probability, k) for k in (1, 2, 3)}
        self.prefilter_m = cfg.min_separation_m + 5.0

    def associate(self, states: FloatArray, covs: FloatArray, colors: list[GateColor],
                  measurements: list[list[Measurement]]) -> Association:
        """Assign detections (each a list of hypotheses) to tracks (states (T, 3), covariances (T, 3, 3)).

        Pairs farther apart than ``prefilter_m`` (Euclidean, in the measurement space) keep the gated-out cost
        without a Mahalanobis test: gates stand many metres apart, so only a few pairs need the algebra."""
        n_t, n_d = states.shape[0], len(measurements)
        cost = np.full((n_t, n_d), GATED_OUT_COST)
        gated = np.zeros(n_d, dtype=bool)
        track_of = [-1] * n_d
        hyp_of = [0] * n_d
        if n_t == 0 or n_d == 0:
            return Association(tuple(track_of), tuple(hyp_of), cost, gated)
        best_h: dict[tuple[int, int], int] = {}
        xs = states.tolist()
        covl = covs.tolist()
        pre2 = self.prefilter_m**2
        mismatch = self.cfg.color_mismatch_cost
        for j, hyps in enumerate(measurements):
            for k, m in enumerate(hyps):
                dim = m.z.shape[0]
                gate = self._gate[dim]
                z = m.z.tolist()
                s = float(m.H[1, 2]) if dim == 2 else 0.0
                for t, (x, y, w) in enumerate(xs):
                    ex, ey = z[0] - x, z[1] - (y + s * w)
                    if ex * ex + ey * ey > pre2:
                        continue
                    P = covl[t]
                    if dim == 3:
                        R = m.R.tolist()
                        d2 = _mahalanobis3(z[0] - x, z[1] - y, z[2] - w,
                                           P[0][0] + R[0][0], P[0][1] + R[0][1], P[0][2] + R[0][2],
                                           P[1][1] + R[1][1], P[1][2] + R[1][2], P[2][2] + R[2][2])
                    else:
                        R = m.R.tolist()
                        # H = [[1, 0, 0], [0, 1, s]]: H P H^T in closed form
                        a = P[0][0] + R[0][0]
                        b = P[0][1] + s * P[0][2] + R[0][1]
                        c = P[1][1] + 2.0 * s * P[1][2] + s * s * P[2][2] + R[1][1]
                        det = a * c - b * b
                        d2 = (c * ex * ex - 2.0 * b * ex * ey + a * ey * ey) / det if det > 0.0 else math.inf
                    if not (math.isfinite(d2) and d2 <= gate):
                        continue
                    gated[j] = True
                    c = d2 / gate + m.penalty + (mismatch / gate if colors[t] is not m.color else 0.0)
                    if c < cost[t, j]:
                        cost[t, j] = c
                        best_h[(t, j)] = k
        if gated.any():
            for r, c_ in assign(cost):
                track_of[c_] = r
                hyp_of[c_] = best_h[(r, c_)]
        return Association(tuple(track_of), tuple(hyp_of), cost, gated)


class GateInitiator:
    """Starts a tentative track from a measurement that fixes the gate."""

    def __init__(self, gate: GateGeometryConfig, cfg: TrackerConfig) -> None:
        self.gate = gate
        self.cfg = cfg

    def initiate(self, m: Measurement, track_id: int, t_s: float) -> _Track:
        kf = KalmanFilter(dim_x=3, dim_z=3)
        kf.F = np.eye(3)
        if m.z.shape[0] == 3:
            kf.x = m.z.copy()
            kf.P = m.R.copy()
        else:
            s = float(m.H[1, 2])  # +0.5 for a left pole, -0.5 for a right pole
            w0 = self.gate.nominal_width_m
            kf.x = np.array([m.z[0], m.z[1] - s * w0, w0])
            B = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -s], [0.0, 0.0, 1.0]])  # (pole x, pole y, w) -> state
            C = np.zeros((3, 3))
            C[:2, :2] = m.R
            C[2, 2] = self.cfg.width_sigma_m**2
            kf.P = B @ C @ B.T
        window: deque[bool] = deque([True], maxlen=self.cfg.confirm_window)
        return _Track(track_id, kf, t_s, t_s, {m.color: 1}, window, t_s=t_s, color=m.color)


class GateConfirmer:
    """Decides when a tentative track becomes confirmed: M of its last N frames in view were hits, and the gate
    is localised (the better known of its two poles has a position sigma, along its covariance's largest axis,
    of at most ``confirm_max_sigma_m``). A gate first seen far away stays tentative, associating and being
    updated, until nearer detections (or enough far ones) pin it down.

    Why: a confirmed track says "a gate stands here" to the ~2 m the planner and the metrics associate with:
    3.3 sigma of 0.6 m. M of N hits alone do not say it far away: there the range comes from a panel a few
    pixels tall (quantized to whole rows in hard-edged renders), sigma 1.5-2.5 m per detection at 22-28 m,
    about 0.9 m after three of them, and consecutive errors share their sign (seed 12, gate 4: confirmed
    2.2 m off with the M-of-N rule alone)."""

    def __init__(self, cfg: TrackerConfig) -> None:
        self.cfg = cfg
        self.max_sigma_m = cfg.confirm_max_sigma_m

    @staticmethod
    def pole_sigma_m(P: FloatArray) -> float:
        """The smaller, over the two poles (x, y +- w/2) of a state with covariance ``P``, of the largest
        standard deviation of the pole's position."""
        p = P.tolist()
        a = p[0][0]
        best = math.inf
        for s in (0.5, -0.5):
            b = p[0][1] + s * p[0][2]
            c = p[1][1] + 2.0 * s * p[1][2] + s * s * p[2][2]
            best = min(best, 0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b))
        return math.sqrt(max(best, 0.0))

    def confirms(self, track: _Track) -> bool:
        localised = self.pole_sigma_m(track.kf.P) <= self.max_sigma_m
        return window_confirms(track.window, self.cfg.confirm_hits) and localised


class GateDeleter:
    """Decides which tracks end."""

    def __init__(self, cfg: TrackerConfig) -> None:
        self.cfg = cfg

    def delete(self, track: _Track, x_behind_m: float) -> bool:
        """True when ``track`` should be deleted; ``x_behind_m`` is how far behind the skier it lies (S x < 0)."""
        cfg = self.cfg
        if x_behind_m > cfg.forget_behind_m:
            return True
        if track.status is TrackStatus.TENTATIVE:
            return window_cannot_confirm(track.window, cfg.confirm_hits, cfg.confirm_window)
        return track.misses >= cfg.delete_misses


class GateTracker:
    """Multi-gate tracker: call ``update`` once per camera frame, in time order."""

    def __init__(self, camera: PinholeCamera, gate: GateGeometryConfig, cfg: TrackerConfig) -> None:
        self.cfg = cfg
        self.measurement_model = GateMeasurementModel(gate, cfg)
        self.visibility = VisibilityModel(camera, gate, cfg)
        self.associator = MahalanobisHungarianAssociator(cfg)
        self.initiator = GateInitiator(gate, cfg)
        self.confirmer = GateConfirmer(cfg)
        self.deleter = GateDeleter(cfg)
        self.obstacles = ObstacleTracker(camera, cfg)
        self._tracks: list[_Track] = []
        self._next_id = 0
        self._t_s: float | None = None
        self.last_association: Association | None = None

    @property
    def track_count(self) -> int:
        return len(self._tracks)

    def update(self, detections: Detections, pose: Pose2D) -> TrackList:
        """Fold one frame's detections (in S) into the tracks, with ``pose`` the odometry pose of S in W at
        ``detections.t_s``."""
        t = detections.t_s
        dt = 0.0 if self._t_s is None else max(0.0, t - self._t_s)
        self._t_s = t
        cfg = self.cfg
        tracks = self._tracks
        # predict (static gates: identity transition, P grows by the drift)
        if dt > 0.0 and tracks:
            # KalmanFilter.predict with F = I is x unchanged, P + Q: done in place (a tenth of the cost)
            q = cfg.drift_sigma_m**2 * dt
            Q = np.diag([q, q, 1e-8 * dt])
            for tr in tracks:
                tr.kf.P += Q
        states = np.array([tr.kf.x for tr in tracks]).reshape(-1, 3)
        covs = np.array([tr.kf.P for tr in tracks]).reshape(-1, 3, 3)
        meas = [self.measurement_model.measure(d, pose) for d in detections.gates]
        assoc = self.associator.associate(states, covs, [tr.color for tr in tracks], meas)
        self.last_association = assoc
        expected = self.visibility.expected(states, pose, detections.camera)
        hit = np.zeros(len(tracks), dtype=bool)
        for j, ti in enumerate(assoc.track_of):
            if ti < 0:
                continue
            m = meas[j][assoc.hypothesis_of[j]]
            tr = tracks[ti]
            tr.kf.update(m.z, R=m.R, H=m.H)
            tr.vote(m.color)
            tr.hits += 1
            tr.misses = 0
            tr.last_seen_s = t
            hit[ti] = True
        for ti, tr in enumerate(tracks):
            if tr.status is TrackStatus.TENTATIVE and (hit[ti] or expected[ti]):
                tr.window.append(bool(hit[ti]))
                if self.confirmer.confirms(tr):
                    tr.status = TrackStatus.CONFIRMED
            elif not hit[ti] and expected[ti]:
                tr.misses += 1
        # delete
        out: list[GateTrack] = []
        kept: list[_Track] = []
        for tr in tracks:
            behind = -pose.to_skier((float(tr.kf.x[0]), float(tr.kf.x[1])))[0]
            if self.deleter.delete(tr, behind):
                if tr.status is TrackStatus.CONFIRMED:
                    tr.status = TrackStatus.DELETED
                    out.append(self._message(tr))
            else:
                kept.append(tr)
        # two tracks on one gate: keep the one with more hits
        kept = self._merge_duplicates(kept, out, {tracks[i].track_id for i in np.flatnonzero(hit).tolist()})
        # initiate from detections no track claimed nor gated, away from every track
        for j, ti in enumerate(assoc.track_of):
            if ti >= 0 or assoc.gated[j]:
                continue
            m = meas[j][0]
            if not m.can_initiate or detections.gates[j].range_m > cfg.max_init_range_m:
                continue
            new = self.initiator.initiate(m, self._next_id, t)
            if any(math.hypot(new.kf.x[0] - k.kf.x[0], new.kf.x[1] - k.kf.x[1]) < cfg.min_separation_m for k in kept):
                continue
            if self.confirmer.confirms(new):  # M = 1
                new.status = TrackStatus.CONFIRMED
            kept.append(new)
            self._next_id += 1
        self._tracks = kept
        out.extend(self._message(tr) for tr in kept)
        out.sort(key=lambda g: g.track_id)
        obstacles = self.obstacles.update(detections.obstacles, pose, detections.camera, t)
        return TrackList(t_s=t, source=PerceptionMode.VISION, tracks=tuple(out), obstacles=obstacles)

    def _merge_duplicates(self, tracks: list[_Track], out: list[GateTrack], moved: set[int]) -> list[_Track]:
        """Two tracks closer than ``min_separation_m`` are one gate: keep the confirmed / more often seen one.
        Only tracks that moved this frame (``moved``: track ids) can have become duplicates."""
        sep = self.cfg.min_separation_m
        if len(tracks) < 2 or sep <= 0.0 or not moved:
            return tracks
        pos = [(float(tr.kf.x[0]), float(tr.kf.x[1])) for tr in tracks]
        drop: set[int] = set()
        for i, a in enumerate(tracks):
            if a.track_id not in moved or i in drop:
                continue
            for j, b in enumerate(tracks):
                if j == i or j in drop or math.hypot(pos[i][0] - pos[j][0], pos[i][1] - pos[j][1]) >= sep:
                    continue
                rank_a = (a.status is TrackStatus.CONFIRMED, a.hits, -a.track_id)
                rank_b = (b.status is TrackStatus.CONFIRMED, b.hits, -b.track_id)
                drop.add(j if rank_a >= rank_b else i)
        for k in sorted(drop):
            tr = tracks[k]
            if tr.status is TrackStatus.CONFIRMED:
                tr.status = TrackStatus.DELETED
                out.append(self._message(tr))
        return [tr for k, tr in enumerate(tracks) if k not in drop]

    @staticmethod
    def _message(tr: _Track) -> GateTrack:
        x = tr.kf.x.tolist()
        p = tr.kf.P.ravel().tolist()
        cov = ((p[0], p[1], p[2]), (p[3], p[4], p[5]), (p[6], p[7], p[8]))
        # positional: GateTrack(track_id, color, status, center_w_m, width_m, cov_w, hits, misses, first, last)
        return GateTrack(tr.track_id, tr.color, tr.status, (x[0], x[1]), x[2], cov, tr.hits, tr.misses,
                         tr.first_seen_s, tr.last_seen_s)
