"""Gate tracker: detections of the skier frame S -> static gate tracks in the (odometry) world frame W.

Stone Soup style roles, each a small class with one verb:

- ``GateMeasurementModel.measure``: a ``GateDetection`` and the odometry pose -> measurement hypotheses in W
  (linear in the state; covariance rotated into W and inflated by the odometry's position/heading noise).
- ``VisibilityModel.expected``: which tracks the camera should see now (FOV, range, image margin).
- ``MahalanobisHungarianAssociator.associate``: chi-square gated Mahalanobis costs, colour-mismatch penalty,
  ``scipy.optimize.linear_sum_assignment`` (not run where the gated cells already pair detections and tracks
  one to one: that pairing is the optimum); gated-out cells get a large finite cost, never inf or NaN.
- ``GateInitiator.initiate``: a tentative track from an unassociated detection that knows its side.
- ``GateConfirmer.confirms``: M of N hits, and the gate localised (one pole known to ``confirm_max_sigma_m``).
- ``GateDeleter.delete``: tentative tracks that can no longer make M of N, confirmed tracks missed too often
  while in view, tracks left behind.
- obstacles: ``perception.obstacles.ObstacleTracker`` (a Kalman filter per rock or tree, the same gating).
- ``GateTracker.update``: one camera frame (``Detections`` + odometry pose) -> ``TrackList``.

Gates are static in W, so each track's filterpy ``KalmanFilter`` (state: centre x, centre y, width; the gate
line runs along W y) has an identity transition; its process noise absorbs the odometry's drift relative to
the gates. Nothing here reads a clock: time comes with the detections.

In the per-frame hot path the filters' steps are done on their ``x`` and ``P`` directly, with filterpy's own
equations and numpy calls: the predict with F = I is ``P += Q`` (x unchanged), and ``_kalman_updates`` is
``KalmanFilter.update(z, R=R, H=H)`` for every track that was hit, stacked (Joseph form, filterpy's products
in its order, so the same floats) without its bookkeeping (the residual, gain, likelihood and posterior copies it
keeps on the filter, which nothing here reads).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt
from filterpy.kalman import KalmanFilter

from autoski.foundation.frozen import quick_init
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
_I3 = np.eye(3)


def _kalman_updates(x_all: FloatArray, P_all: FloatArray, rows: list[int], measurements: list[Measurement]) -> None:
    """``KalmanFilter.update(m.z, R=m.R, H=m.H)`` of the filters whose states and covariances are the rows ``rows``
    (distinct) of ``x_all`` (T, 3) and ``P_all`` (T, 3, 3), each with its measurement, in place: filterpy's
    equations (y = z - H x, S = H P H^T + R, K = P H^T S^-1, x += K y, Joseph-form P) without its bookkeeping,
    for all the filters with measurements of one size at once (stacked ``np.matmul``: per filter the same BLAS
    products as filterpy's ``dot`` calls, so the same floats, for a fraction of the calls). A measurement of the
    whole state has H = I, whose products are exact and skipped."""
    for dim in sorted({m.z.shape[0] for m in measurements}):
        sel = [i for i, m in enumerate(measurements) if m.z.shape[0] == dim]
        ms = [measurements[i] for i in sel]
        picked = [rows[i] for i in sel]
        # a run of rows (the common case): a slice, no fancy indexing
        r: list[int] | slice = picked
        if picked == list(range(picked[0], picked[-1] + 1)):
            r = slice(picked[0], picked[-1] + 1)
        x, P = x_all[r], P_all[r]  # (n, 3), (n, 3, 3)
        z = np.array([m.z for m in ms])  # (n, dim)
        R = np.array([m.R for m in ms])  # (n, dim, dim)
        identity = all(m.H is _H_BOTH for m in ms)
        if identity:  # H = I
            y = z - x
            PHT = P
            S = P + R
        else:
            H = np.array([m.H for m in ms])  # (n, dim, 3)
            y = z - np.matmul(H, x[:, :, None])[:, :, 0]
            PHT = np.matmul(P, H.transpose(0, 2, 1))
            S = np.matmul(H, PHT) + R
        K = np.matmul(PHT, np.linalg.inv(S))
        x_all[r] = x + np.matmul(K, y[:, :, None])[:, :, 0]
        I_KH = _I3 - (K if identity else np.matmul(K, H))
        P_all[r] = (np.matmul(np.matmul(I_KH, P), I_KH.transpose(0, 2, 1))
                    + np.matmul(np.matmul(K, R), K.transpose(0, 2, 1)))


@quick_init  # built for every detection of every frame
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
        self._sig_psi2 = self._sig_psi**2
        f = cfg.panel_motion_range_fraction
        self._motion = f > 0.0
        self._motion2 = f * f

    def _pole_w(self, p_s: tuple[float, float], cov_s: Mat2, pose: Pose2D, c: float,
                s: float) -> tuple[float, float, list[float]]:
        """A pole (x, y) in W and its covariance [xx, xy, yy] (rotated, plus the heading noise across the line
        of sight); (c, s) are the cosine and sine of the pose's heading."""
        px, py = p_s
        wx, wy = pose.x_m + c * px - s * py, pose.y_m + s * px + c * py
        (a, b), (_, d) = cov_s
        # R C R^T for R = [[c, -s], [s, c]]
        xx = c * c * a - 2 * c * s * b + s * s * d
        xy = c * s * (a - d) + (c * c - s * s) * b
        yy = s * s * a + 2 * c * s * b + c * c * d
        # heading noise moves the pole across its line of sight by r sigma_psi: (r sigma_psi)^2 u u^T with
        # u = (-dy, dx) / r, i.e. sigma_psi^2 (-dy, dx)(-dy, dx)^T
        k = self._sig_psi2
        dx, dy = wx - pose.x_m, wy - pose.y_m
        xx += k * dy * dy
        xy -= k * dx * dy
        yy += k * dx * dx
        # a panel moving in the wind (swung, twisted) changes its apparent size: a range error proportional to the
        # range, along the line of sight, (f r)^2 v v^T with v = (dx, dy) / r
        if self._motion:
            ff = self._motion2
            xx += ff * dx * dx
            xy += ff * dx * dy
            yy += ff * dy * dy
        return wx, wy, [xx, xy, yy]

    def measure(self, det: GateDetection, pose: Pose2D) -> list[Measurement]:
        """One measurement per hypothesis (two for a pole of unknown side, the second with a penalty)."""
        odo = self.cfg.odometry_sigma_m**2
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        if det.extent is GateExtent.BOTH_POLES:
            pl, pr = det.poles
            lx, ly, cl = self._pole_w(pl.ground_s_m, pl.cov_s_m2, pose, c, s)
            rx, ry, cr = self._pole_w(pr.ground_s_m, pr.cov_s_m2, pose, c, s)
            z = np.array([0.5 * (lx + rx), 0.5 * (ly + ry), ly - ry])
            # z = A [pl; pr] with independent poles: R = A blockdiag(Cl, Cr) A^T
            sxx, sxy, syy = cl[0] + cr[0], cl[1] + cr[1], cl[2] + cr[2]
            R = np.array([[0.25 * sxx + odo, 0.25 * sxy, 0.5 * (cl[1] - cr[1])],
                          [0.25 * sxy, 0.25 * syy + odo, 0.5 * (cl[2] - cr[2])],
                          [0.5 * (cl[1] - cr[1]), 0.5 * (cl[2] - cr[2]), syy]])
            return [Measurement(z, _H_BOTH, R, det.color, True)]
        pole = det.poles[0]
        wx, wy, cp = self._pole_w(pole.ground_s_m, pole.cov_s_m2, pose, c, s)
        R = np.array([[cp[0] + odo, cp[1]], [cp[1], cp[2] + odo]])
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
        self.color = max(self.votes, key=self.votes.__getitem__)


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
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = (v for row in camera_pose.rotation_s_c for v in row)
        ox, oy, oz = camera_pose.position_s_m
        pz = zc - oz
        r6z, r7z, r8z = r6 * pz, r7 * pz, r8 * pz
        lo_r, hi_r = cfg.visible_min_range_m, cfg.visible_max_range_m
        fx, fy, cx, cy = cam.fx_px, cam.fy_px, cam.cx_px, cam.cy_px
        margin, half_panel = cfg.visible_margin_px, 0.5 * g.panel_height_m * cam.fy_px
        u_max, v_max = cam.width_px - 1, cam.height_px - 1
        pose_x, pose_y = pose.x_m, pose.y_m
        for i, (x, y, w) in enumerate(states.tolist()):
            for py in (y + 0.5 * w - inward, y - 0.5 * w + inward):
                dx, dy = x - pose_x, py - pose_y
                sx, sy = c * dx + s * dy, -s * dx + c * dy
                rng = math.hypot(sx, sy)
                if not lo_r <= rng <= hi_r:
                    continue
                px, py_ = sx - ox, sy - oy
                Z = r2 * px + r5 * py_ + r8z
                if Z <= 0.1:
                    continue
                X = r0 * px + r3 * py_ + r6z
                Y = r1 * px + r4 * py_ + r7z
                u = fx * X / Z + cx
                v = fy * Y / Z + cy
                m = margin + half_panel / Z
                if m <= u <= u_max - m and m <= v <= v_max - m:
                    out[i] = True
                    break
        return out


class AssociationStatus(StrEnum):
    ASSIGNED = "assigned"
    UNASSIGNED = "unassigned"


@quick_init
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
        without a Mahalanobis test: gates stand many metres apart, so only a few pairs need the algebra (plain
        floats: for the ten-odd tracks of a course that beats numpy's per-call cost). Where the gated cells pair
        each track with at most one detection and each detection with at most one track, that pairing is the
        optimal assignment (any other takes a gated-out cell) and the Hungarian solver is not run."""
        n_t, n_d = states.shape[0], len(measurements)
        cost = np.full((n_t, n_d), GATED_OUT_COST)
        gated = np.zeros(n_d, dtype=bool)
        track_of = [-1] * n_d
        hyp_of = [0] * n_d
        if n_t == 0 or n_d == 0:
            return Association(tuple(track_of), tuple(hyp_of), cost, gated)
        best: dict[tuple[int, int], tuple[float, int]] = {}  # (track, detection) -> (cost, hypothesis)
        xs = states.tolist()
        covl = covs.tolist()
        pre2 = self.prefilter_m**2
        # |ex| beyond this puts ex * ex (so ex * ex + ey * ey) above pre2 whatever the rounding: the x test alone
        pre_x = self.prefilter_m * (1.0 + 1e-9)
        mismatch = self.cfg.color_mismatch_cost
        for j, hyps in enumerate(measurements):
            for k, m in enumerate(hyps):
                z = m.z.tolist()
                dim = len(z)
                gate = self._gate[dim]
                s = float(m.H[1, 2]) if dim == 2 else 0.0
                R: list[list[float]] | None = None
                z0, z1 = z[0], z[1]
                for t, (x, y, w) in enumerate(xs):
                    ex = z0 - x
                    if ex > pre_x or ex < -pre_x:
                        continue
                    ey = z1 - (y + s * w)
                    if ex * ex + ey * ey > pre2:
                        continue
                    P = covl[t]
                    if R is None:
                        R = m.R.tolist()
                    if dim == 3:
                        d2 = _mahalanobis3(z[0] - x, z[1] - y, z[2] - w,
                                           P[0][0] + R[0][0], P[0][1] + R[0][1], P[0][2] + R[0][2],
                                           P[1][1] + R[1][1], P[1][2] + R[1][2], P[2][2] + R[2][2])
                    else:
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
                    if c < best.get((t, j), (GATED_OUT_COST, 0))[0]:
                        best[(t, j)] = (c, k)
        if not best:
            return Association(tuple(track_of), tuple(hyp_of), cost, gated)
        for (t, j), (c, _) in best.items():
            cost[t, j] = c
        # a matching already: the optimum, in the order ``assign`` returns it
        matching = len({t for t, _ in best}) == len(best) == len({j for _, j in best})
        pairs = sorted(best) if matching else assign(cost)
        for r, c_ in pairs:
            track_of[c_] = r
            hyp_of[c_] = best[(r, c_)][1]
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
        # the tracks' filter states and covariances, stacked (T, 3) and (T, 3, 3): each track's ``kf.x`` and
        # ``kf.P`` are views of its row (``_stack``), so the predict and the updates are a few array operations
        # (in place on these arrays: a ``kf.predict`` or ``kf.update`` would rebind the filter's own x and P)
        self._x = np.zeros((0, 3))
        self._P = np.zeros((0, 3, 3))
        self._next_id = 0
        self._t_s: float | None = None
        self.last_association: Association | None = None
        # the process noise per second of the predict (Q = this times dt)
        self._q_rate = np.diag([cfg.drift_sigma_m**2, cfg.drift_sigma_m**2, 1e-8])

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
            # KalmanFilter.predict with F = I is x unchanged, P + Q: every track's P at once, in place
            self._P += self._q_rate * dt
        states, covs = self._x, self._P
        meas = [self.measurement_model.measure(d, pose) for d in detections.gates]
        assoc = self.associator.associate(states, covs, [tr.color for tr in tracks], meas)
        self.last_association = assoc
        expected = self.visibility.expected(states, pose, detections.camera).tolist()
        hit = [False] * len(tracks)
        updates = [(ti, meas[j][assoc.hypothesis_of[j]]) for j, ti in enumerate(assoc.track_of) if ti >= 0]
        if updates:
            _kalman_updates(self._x, self._P, [ti for ti, _ in updates], [m for _, m in updates])
        for ti, m in updates:
            tr = tracks[ti]
            tr.vote(m.color)
            tr.hits += 1
            tr.misses = 0
            tr.last_seen_s = t
            hit[ti] = True
        for ti, tr in enumerate(tracks):
            if tr.status is TrackStatus.TENTATIVE and (hit[ti] or expected[ti]):
                tr.window.append(hit[ti])
                if self.confirmer.confirms(tr):
                    tr.status = TrackStatus.CONFIRMED
            elif not hit[ti] and expected[ti]:
                tr.misses += 1
        # delete (how far behind the skier: minus S x, as ``pose.to_skier``)
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        out: list[GateTrack] = []
        kept: list[_Track] = []
        kept_pos: list[tuple[float, float]] = []
        for tr, (x, y, _) in zip(tracks, self._x.tolist(), strict=True):
            behind = -(c * (x - pose.x_m) + s * (y - pose.y_m))
            if self.deleter.delete(tr, behind):
                if tr.status is TrackStatus.CONFIRMED:
                    tr.status = TrackStatus.DELETED
                    out.append(self._message(tr))
            else:
                kept.append(tr)
                kept_pos.append((x, y))
        # two tracks on one gate: keep the one with more hits
        moved = {tr.track_id for tr, h in zip(tracks, hit, strict=True) if h}
        kept = self._merge_duplicates(kept, out, moved, kept_pos)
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
        if kept != tracks:
            self._stack(kept)
        deleted = bool(out)
        # the kept tracks are the stacked rows, in order
        out.extend(self._message(tr, x, P) for tr, x, P in zip(kept, self._x.tolist(), self._P.tolist(), strict=True))
        if deleted:  # the kept tracks are in id order already
            out.sort(key=lambda g: g.track_id)
        obstacles = self.obstacles.update(detections.obstacles, pose, detections.camera, t)
        return TrackList(t_s=t, source=PerceptionMode.VISION, tracks=tuple(out), obstacles=obstacles)

    def _stack(self, tracks: list[_Track]) -> None:
        """Make ``tracks`` the tracks, their filters' states and covariances rows of the stacked arrays."""
        self._tracks = tracks
        self._x = np.array([tr.kf.x for tr in tracks], dtype=np.float64).reshape(-1, 3)
        self._P = np.array([tr.kf.P for tr in tracks], dtype=np.float64).reshape(-1, 3, 3)
        for tr, x, P in zip(tracks, self._x, self._P, strict=True):
            tr.kf.x = x
            tr.kf.P = P

    def _merge_duplicates(self, tracks: list[_Track], out: list[GateTrack], moved: set[int],
                          pos: list[tuple[float, float]]) -> list[_Track]:
        """Two tracks closer than ``min_separation_m`` are one gate: keep the confirmed / more often seen one.
        Only tracks that moved this frame (``moved``: track ids) can have become duplicates; ``pos`` are the
        tracks' centres (x, y)."""
        sep = self.cfg.min_separation_m
        if len(tracks) < 2 or sep <= 0.0 or not moved:
            return tracks
        drop: set[int] = set()
        for i, a in enumerate(tracks):
            if a.track_id not in moved or i in drop:
                continue
            xi, yi = pos[i]
            for j, (xj, yj) in enumerate(pos):
                dx, dy = xi - xj, yi - yj
                # (hypot is at least |dx| and |dy|: most pairs are told apart without it)
                if dx >= sep or -dx >= sep or dy >= sep or -dy >= sep:
                    continue
                if j == i or j in drop or math.hypot(dx, dy) >= sep:
                    continue
                b = tracks[j]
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
    def _message(tr: _Track, x: list[float] | None = None, P: list[list[float]] | None = None) -> GateTrack:
        """The track as a ``GateTrack``; ``x`` and ``P``: its state and covariance as lists, where at hand."""
        x = tr.kf.x.tolist() if x is None else x
        p0, p1, p2 = tr.kf.P.tolist() if P is None else P
        cov = (tuple(p0), tuple(p1), tuple(p2))
        # positional: GateTrack(track_id, color, status, center_w_m, width_m, cov_w, hits, misses, first, last)
        return GateTrack(tr.track_id, tr.color, tr.status, (x[0], x[1]), x[2], cov, tr.hits, tr.misses,
                         tr.first_seen_s, tr.last_seen_s)
