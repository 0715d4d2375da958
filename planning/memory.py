"""The planner's memory of the course: gates and obstacles seen, which gates are behind, the start point.

Perception reports only what is in view: the gate being approached leaves the camera's field of view a
few metres before it is passed, an obstacle beside the line leaves it while the skier goes by. The planner
keeps both (a gate ahead, and an obstacle until it is behind, for ``gate_memory_s`` after last reported)
and remembers the last gate passed, the neighbour that decides the next gate's turning pole
(planning/passages.py). A gate is behind once the skier's x passes the gate's x (the gate line runs along
W y). Only confirmed gate tracks are used. State is explicit and reset by ``reset``; time comes in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from perception.messages import Pose2D, TrackList, Vec2
from planning.passages import GateGeometry


@dataclass
class _Gate:
    gate_id: int
    center_w_m: Vec2
    width_m: float
    hits: int
    last_seen_s: float
    passed: bool = False


@dataclass(frozen=True)
class Disc:
    """An obstacle as a disc in W (``radius_m`` un-grown)."""

    obstacle_id: int
    center_w_m: Vec2
    radius_m: float


class CourseMemory:
    """Gates and obstacles seen so far, relative to the skier's progress along W x."""

    def __init__(self, gate_memory_s: float, duplicate_gate_m: float, obstacle_behind_m: float = 2.0) -> None:
        self._gate_memory_s = gate_memory_s
        self._duplicate_gate_m = duplicate_gate_m
        self._obstacle_behind_m = obstacle_behind_m
        self.reset()

    def reset(self) -> None:
        self._gates: dict[int, _Gate] = {}
        self._obstacles: dict[int, tuple[Disc, float]] = {}
        self._start_w_m: Vec2 | None = None
        self._last_passed: _Gate | None = None
        self._passed_count = 0
        self._last_event_s = -math.inf
        self._tracks_seen: TrackList | None = None

    # ---------------------------------------------------------------- update

    def update(self, t_s: float, pose: Pose2D, tracks: TrackList) -> None:
        if self._start_w_m is None:
            self._start_w_m = (pose.x_m, pose.y_m)
            self._last_event_s = t_s
        if tracks is not self._tracks_seen:
            self._tracks_seen = tracks
            for tr in tracks.confirmed():
                g = self._gates.get(tr.track_id)
                if g is None:
                    self._gates[tr.track_id] = _Gate(tr.track_id, tr.center_w_m, tr.width_m, tr.hits, tracks.t_s)
                    if tr.center_w_m[0] > pose.x_m:
                        self._last_event_s = t_s
                elif not g.passed:
                    g.center_w_m, g.width_m, g.hits, g.last_seen_s = tr.center_w_m, tr.width_m, tr.hits, tracks.t_s
            for ob in tracks.obstacles:
                self._obstacles[ob.obstacle_id] = (Disc(ob.obstacle_id, ob.center_w_m, ob.radius_m), tracks.t_s)
        for g in self._gates.values():
            if not g.passed and g.center_w_m[0] <= pose.x_m:
                g.passed = True
                self._passed_count += 1
                self._last_event_s = t_s
                if self._last_passed is None or g.center_w_m[0] >= self._last_passed.center_w_m[0]:
                    self._last_passed = g
        behind = [k for k, (d, seen_s) in self._obstacles.items()
                  if d.center_w_m[0] + d.radius_m < pose.x_m - self._obstacle_behind_m
                  or t_s - seen_s > self._gate_memory_s]
        for k in behind:
            del self._obstacles[k]

    # ---------------------------------------------------------------- queries

    def upcoming(self, t_s: float, count: int) -> list[GateGeometry]:
        """The next ``count`` gates ahead in course order (duplicates merged, stale gates dropped)."""
        ahead = sorted((g for g in self._gates.values()
                        if not g.passed and t_s - g.last_seen_s <= self._gate_memory_s),
                       key=lambda g: g.center_w_m[0])
        picked: list[_Gate] = []
        for g in ahead:
            if picked and g.center_w_m[0] - picked[-1].center_w_m[0] < self._duplicate_gate_m:
                if (g.hits, g.last_seen_s) > (picked[-1].hits, picked[-1].last_seen_s):
                    picked[-1] = g
                continue
            picked.append(g)
            if len(picked) > count:
                break
        return [GateGeometry(g.gate_id, g.center_w_m, g.width_m) for g in picked[:count]]

    def obstacles(self) -> list[Disc]:
        """Obstacles not yet behind, in the order of their ids."""
        return [d for _, (d, _) in sorted(self._obstacles.items())]

    @property
    def last_passed_w_m(self) -> Vec2 | None:
        """Centre of the last gate passed (None before the first)."""
        return self._last_passed.center_w_m if self._last_passed is not None else None

    @property
    def start_w_m(self) -> Vec2 | None:
        """Where the run started (the first pose seen)."""
        return self._start_w_m

    @property
    def previous_reference_w_m(self) -> Vec2 | None:
        """The neighbour before the next gate: the last gate passed, else the start position."""
        if self._last_passed is not None:
            return self._last_passed.center_w_m
        return self._start_w_m

    @property
    def gates_passed(self) -> int:
        return self._passed_count

    @property
    def last_event_s(self) -> float:
        """When a gate was last passed or first seen ahead (or the first update)."""
        return self._last_event_s
