"""Oracle perception: ``TrackList`` messages made from ground-truth gates, without rendering.

The ``oracle`` perception mode (DESIGN.md section 5): gates whose centre lies within the configured range
and horizontal field of view of the true skier pose are measured with range-dependent noise, each missed
with the dropout probability; every gate seen once is remembered (as a tracker would) until it lies behind
the skier; reports come out ``delay_s`` late. Positions are expressed in the odometry's world frame (the
frame the planner pairs with the odometry pose), so a drifting odometry shifts the oracle's gates exactly
as it shifts the vision tracker's.

All randomness comes from the ``numpy.random.Generator`` passed in; the same number of draws is made per
gate and call whatever the outcome, so runs are reproducible draw for draw.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from autoski.config import OracleConfig
from perception.messages import (
    GateColor,
    GateTrack,
    ObstacleEstimate,
    ObstacleKind,
    PerceptionSource,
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
        self._queue.append(TrackList(t_s=t_s, source=PerceptionSource.ORACLE, tracks=tuple(tracks)))
        while self._queue and self._queue[0].t_s <= t_s - cfg.delay_s + 1e-9:
            self._current = self._queue.popleft()
        if self._current is None:
            return TrackList(t_s=t_s - cfg.delay_s, source=PerceptionSource.ORACLE, tracks=())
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
