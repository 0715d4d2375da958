"""Oracle perception: ``TrackList`` messages made from ground-truth gates, without rendering.

The ``oracle`` perception mode (DESIGN.md section 5): gates whose centre lies within the configured range
and horizontal field of view of the true skier pose are measured with range-dependent noise, each missed
with the dropout probability; every gate seen once is remembered (as a tracker would) until it lies behind
the skier; reports come out ``delay_s`` late. Positions are expressed in the odometry's world frame (the
frame the planner pairs with the odometry pose), so a drifting odometry shifts the oracle's gates exactly
as it shifts the vision tracker's.

``OracleFusion`` folds the reports into tracks (an inverse-variance mean per id: gates and obstacles are
static), and ``OraclePerception`` is the oracle as a ``PerceptionSource`` (``perception.source``).

All randomness comes from the ``numpy.random.Generator`` passed in; the same number of draws is made per
gate and call whatever the outcome, so runs are reproducible draw for draw.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from perception.config import OracleConfig
from perception.messages import (
    GateColor,
    GateTrack,
    ObstacleEstimate,
    ObstacleKind,
    PerceptionMode,
    PerceptionReport,
    PerceptionSample,
    Pose2D,
    TrackList,
    TrackStatus,
)


@dataclass(frozen=True)
class TruthGate:
    """A gate of the course in W: centre, pole-to-pole width, colour."""

    x_m: float
    y_m: float
    width_m: float
    color: GateColor

    @staticmethod
    def from_tuple(t: tuple[float, float, float, str | GateColor]) -> TruthGate:
        return TruthGate(float(t[0]), float(t[1]), float(t[2]), GateColor(t[3]))


@dataclass
class _Memory:
    x_m: float
    y_m: float
    width_m: float
    hits: int
    first_seen_s: float
    last_seen_s: float


class OracleSource:
    """Ground truth in, ``TrackList`` out: call ``update`` once per perception tick, in time order."""

    def __init__(self, gates: Sequence[TruthGate | tuple[float, float, float, str | GateColor]], cfg: OracleConfig,
                 rng: np.random.Generator) -> None:
        self.gates = tuple(g if isinstance(g, TruthGate) else TruthGate.from_tuple(g) for g in gates)
        self.cfg = cfg
        self.rng = rng
        self._memory: dict[int, _Memory] = {}
        self._queue: deque[TrackList] = deque()
        self._current: TrackList | None = None

    def in_view(self, gate: TruthGate, pose: Pose2D) -> bool:
        """The gate centre within range and the horizontal field of view of ``pose``."""
        sx, sy = pose.to_skier((gate.x_m, gate.y_m))
        rng = math.hypot(sx, sy)
        half = math.radians(self.cfg.hfov_deg) / 2.0
        return self.cfg.min_range_m <= rng <= self.cfg.max_range_m and abs(math.atan2(sy, sx)) <= half

    def update(self, t_s: float, true_pose: Pose2D, odometry_pose: Pose2D | None = None) -> TrackList:
        """The report due at ``t_s`` (made ``delay_s`` earlier; empty until the first one is due)."""
        cfg = self.cfg
        odo = odometry_pose or true_pose
        n = len(self.gates)
        u = self.rng.random(n)
        noise = self.rng.standard_normal((n, 3))
        tracks: list[GateTrack] = []
        for i, g in enumerate(self.gates):
            sx, sy = true_pose.to_skier((g.x_m, g.y_m))
            mem = self._memory.get(i)
            if self.in_view(g, true_pose) and u[i] >= cfg.dropout_probability:
                sigma = cfg.position_sigma_m + cfg.position_sigma_per_m * math.hypot(sx, sy)
                wx, wy = odo.to_world((sx + sigma * noise[i, 0], sy + sigma * noise[i, 1]))
                width = g.width_m + cfg.width_sigma_m * noise[i, 2]
                if mem is None:
                    mem = self._memory[i] = _Memory(wx, wy, width, 0, t_s, t_s)
                mem.x_m, mem.y_m, mem.width_m = wx, wy, width
                mem.hits += 1
                mem.last_seen_s = t_s
            if mem is None:
                continue
            status = TrackStatus.CONFIRMED
            if sx < -cfg.forget_behind_m:
                status = TrackStatus.DELETED
                del self._memory[i]
            sigma = cfg.position_sigma_m + cfg.position_sigma_per_m * math.hypot(sx, sy)
            s2, w2 = sigma * sigma, cfg.width_sigma_m**2
            tracks.append(GateTrack(track_id=i, color=g.color, status=status, center_w_m=(mem.x_m, mem.y_m),
                                    width_m=mem.width_m, cov_w=((s2, 0.0, 0.0), (0.0, s2, 0.0), (0.0, 0.0, w2)),
                                    hits=mem.hits, misses=0, first_seen_s=mem.first_seen_s,
                                    last_seen_s=mem.last_seen_s))
        self._queue.append(TrackList(t_s=t_s, source=PerceptionMode.ORACLE, tracks=tuple(tracks)))
        while self._queue and self._queue[0].t_s <= t_s - cfg.delay_s + 1e-9:
            self._current = self._queue.popleft()
        if self._current is None:
            return TrackList(t_s=t_s - cfg.delay_s, source=PerceptionMode.ORACLE, tracks=())
        return self._current


class OracleObstacles:
    """Ground-truth obstacles in the oracle's field of view, as the planner's ``ObstacleEstimate`` records:
    positions with range-dependent noise in the odometry's world frame, remembered once seen until behind."""

    def __init__(self, obstacles: Sequence[tuple[float, float, float, ObstacleKind]], cfg: OracleConfig,
                 rng: np.random.Generator) -> None:
        self.obstacles = tuple(obstacles)
        self.cfg = cfg
        self.rng = rng
        self._seen: dict[int, ObstacleEstimate] = {}

    def update(self, t_s: float, true_pose: Pose2D,
               odometry_pose: Pose2D | None = None) -> tuple[ObstacleEstimate, ...]:
        cfg = self.cfg
        odo = odometry_pose or true_pose
        n = len(self.obstacles)
        noise = self.rng.standard_normal((n, 2))
        half = math.radians(cfg.hfov_deg) / 2.0
        for i, (x, y, radius, kind) in enumerate(self.obstacles):
            sx, sy = true_pose.to_skier((x, y))
            rng_m = math.hypot(sx, sy)
            if sx < -cfg.forget_behind_m:
                self._seen.pop(i, None)
                continue
            if not (cfg.min_range_m <= rng_m <= cfg.max_range_m and abs(math.atan2(sy, sx)) <= half):
                continue
            sigma = cfg.position_sigma_m + cfg.position_sigma_per_m * rng_m
            wx, wy = odo.to_world((sx + sigma * noise[i, 0], sy + sigma * noise[i, 1]))
            hits = self._seen[i].hits + 1 if i in self._seen else 1
            self._seen[i] = ObstacleEstimate(obstacle_id=i, kind=kind, center_w_m=(wx, wy), radius_m=radius, hits=hits,
                                             last_seen_s=t_s)
        return tuple(self._seen[i] for i in sorted(self._seen))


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


class OraclePerception:
    """The ``oracle`` perception source: the course's true gates and obstacles in the field of view of the true
    pose, with noise, dropout and delay (``OracleSource``, ``OracleObstacles``), fused per id (``OracleFusion``)."""

    mode = PerceptionMode.ORACLE

    def __init__(self, gates: Sequence[TruthGate], obstacles: Sequence[tuple[float, float, float, ObstacleKind]],
                 cfg: OracleConfig, rng: np.random.Generator) -> None:
        self._gates = OracleSource(gates, cfg, rng)
        self._obstacles = OracleObstacles(obstacles, cfg, rng)
        self._fusion = OracleFusion(cfg)

    def empty(self) -> TrackList:
        return TrackList(t_s=0.0, source=self.mode, tracks=())

    def update(self, sample: PerceptionSample) -> PerceptionReport:
        if sample.true_pose_w is None:
            raise ValueError("the oracle needs the true pose (PerceptionSample.true_pose_w)")
        tracks = self._gates.update(sample.t_s, sample.true_pose_w, sample.odometry_w)
        obstacles = self._obstacles.update(sample.t_s, sample.true_pose_w, sample.odometry_w)
        return PerceptionReport(tracks=self._fusion.fuse(tracks, obstacles, sample.odometry_w))
