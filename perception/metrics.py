"""Perception metrics: per-frame detection scoring against labels, GOSPA for track sets, id switches, and
the distance before each gate at which it was confirmed.

Truth comes in as plain records (``GateTruth``, ``ObstacleTruth``; positions in S like the detections, e.g.
made from a saved frame's labels by ``perception.label_truth``), tracks as ``messages.GateTrack`` (positions in W).
Matching is one-to-one (Hungarian, ``scipy.optimize.linear_sum_assignment``) on ground distance with a
range-relative threshold and equal colour/kind. Truth outside the scored set (not fully in view, too far)
is "ignore": a detection matched to it is neither a true nor a false positive.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from scipy.optimize import linear_sum_assignment

from perception.messages import (
    GateColor,
    GateDetection,
    GateExtent,
    GateTrack,
    ObstacleDetection,
    ObstacleKind,
    PoleSide,
    Pose2D,
    TrackList,
    TrackStatus,
    Vec2,
)

_BIG = 1.0e9


@dataclass(frozen=True)
class GateTruth:
    """A true gate as seen from one frame: poles (foot on the snow) in S, range from the S origin."""

    gate_id: int
    color: GateColor
    left_pole_s_m: Vec2
    right_pole_s_m: Vec2
    fully_in_view: bool  # both panels and both pole feet inside the image, in front of the camera

    @property
    def center_s_m(self) -> Vec2:
        return (0.5 * (self.left_pole_s_m[0] + self.right_pole_s_m[0]),
                0.5 * (self.left_pole_s_m[1] + self.right_pole_s_m[1]))

    @property
    def range_m(self) -> float:
        return math.hypot(*self.center_s_m)


@dataclass(frozen=True)
class ObstacleTruth:
    obstacle_id: int
    kind: ObstacleKind
    center_s_m: Vec2
    radius_m: float
    in_view: bool

    @property
    def range_m(self) -> float:
        return math.hypot(*self.center_s_m)


@dataclass(frozen=True)
class MatchCriteria:
    """A detection matches a truth of its colour within max(base_distance_m, relative_distance * range)."""

    base_distance_m: float = 1.0
    relative_distance: float = 0.15
    max_range_m: float = 20.0  # truths beyond are not scored (ignored)
    require_fully_in_view: bool = True  # truths not fully in view are not scored (ignored)
    detection_margin_m: float = 5.0  # unmatched detections beyond max_range_m + this are ignored


class MatchOutcome(StrEnum):
    TRUE_POSITIVE = "true_positive"
    FALSE_POSITIVE = "false_positive"
    IGNORED = "ignored"  # matched a truth that is not scored


@dataclass(frozen=True)
class GateMatch:
    """One detection's outcome; errors are NaN unless it matched a truth."""

    detection_index: int
    outcome: MatchOutcome
    gate_id: int  # -1 when unmatched
    range_m: float  # the truth's range (the detection's when unmatched)
    center_error_m: float
    pole_errors_m: tuple[float, ...]  # for each detected pole, distance to its true pole
    range_error_m: float  # detected minus true centre range (one-pole detections: pole range)


@dataclass(frozen=True)
class FrameScore:
    matches: tuple[GateMatch, ...]
    missed_gate_ids: tuple[int, ...]  # scored truths no detection matched
    scored_gate_ids: tuple[int, ...]
    missed_ranges_m: tuple[float, ...] = ()  # the ranges of the missed truths, in the same order

    @property
    def true_positives(self) -> int:
        return sum(m.outcome is MatchOutcome.TRUE_POSITIVE for m in self.matches)

    @property
    def false_positives(self) -> int:
        return sum(m.outcome is MatchOutcome.FALSE_POSITIVE for m in self.matches)

    @property
    def false_negatives(self) -> int:
        return len(self.missed_gate_ids)


def _scored(t: GateTruth | ObstacleTruth, criteria: MatchCriteria) -> bool:
    visible = t.fully_in_view if isinstance(t, GateTruth) else t.in_view
    return t.range_m <= criteria.max_range_m and (visible or not criteria.require_fully_in_view)


def _assign(cost: np.ndarray) -> list[tuple[int, int]]:
    if cost.size == 0:
        return []
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if cost[r, c] < _BIG]


def _gate_distance(d: GateDetection, t: GateTruth) -> float:
    """Centre distance for two-pole detections; pole distance (to the pole of its side, or the nearer pole when
    the side is unknown) for one-pole detections, whose centre is only a guess."""
    if d.extent is GateExtent.BOTH_POLES:
        return math.dist(d.center_s_m, t.center_s_m)
    p = d.poles[0]
    if p.side is PoleSide.LEFT:
        return math.dist(p.ground_s_m, t.left_pole_s_m)
    if p.side is PoleSide.RIGHT:
        return math.dist(p.ground_s_m, t.right_pole_s_m)
    return min(math.dist(p.ground_s_m, t.left_pole_s_m), math.dist(p.ground_s_m, t.right_pole_s_m))


def score_gate_frame(detections: Sequence[GateDetection], truths: Sequence[GateTruth],
                     criteria: MatchCriteria = MatchCriteria()) -> FrameScore:
    """Match one frame's gate detections to its truth (one-to-one, nearest centres, same colour)."""
    cost = np.full((len(detections), len(truths)), _BIG)
    for i, d in enumerate(detections):
        for j, t in enumerate(truths):
            if d.color is not t.color:
                continue
            dist = _gate_distance(d, t)
            if dist <= max(criteria.base_distance_m, criteria.relative_distance * t.range_m):
                cost[i, j] = dist
    pairs = dict(_assign(cost))
    matches: list[GateMatch] = []
    matched_truths: set[int] = set()
    for i, d in enumerate(detections):
        if i not in pairs:
            far = d.range_m > criteria.max_range_m + criteria.detection_margin_m
            outcome = MatchOutcome.IGNORED if far else MatchOutcome.FALSE_POSITIVE
            matches.append(GateMatch(i, outcome, -1, d.range_m, math.nan, (), math.nan))
            continue
        t = truths[pairs[i]]
        matched_truths.add(pairs[i])
        outcome = MatchOutcome.TRUE_POSITIVE if _scored(t, criteria) else MatchOutcome.IGNORED
        errs = []
        for p in d.poles:
            if p.side is PoleSide.LEFT:
                errs.append(math.dist(p.ground_s_m, t.left_pole_s_m))
            elif p.side is PoleSide.RIGHT:
                errs.append(math.dist(p.ground_s_m, t.right_pole_s_m))
        if d.extent is GateExtent.BOTH_POLES:
            center_err = math.dist(d.center_s_m, t.center_s_m)
            range_err = d.range_m - t.range_m
        else:  # one pole: its range against its true pole's (the nearer one when its side is unknown)
            center_err = math.nan
            p = d.poles[0]
            if p.side is PoleSide.UNKNOWN:
                ref = min((t.left_pole_s_m, t.right_pole_s_m), key=lambda q: math.dist(p.ground_s_m, q))
            else:
                ref = t.left_pole_s_m if p.side is PoleSide.LEFT else t.right_pole_s_m
            range_err = math.hypot(*p.ground_s_m) - math.hypot(*ref)
        matches.append(GateMatch(i, outcome, t.gate_id, t.range_m, center_err, tuple(errs), range_err))
    scored = [j for j, t in enumerate(truths) if _scored(t, criteria)]
    missed = [j for j in scored if j not in matched_truths]
    return FrameScore(tuple(matches), tuple(truths[j].gate_id for j in missed),
                      tuple(truths[j].gate_id for j in scored), tuple(truths[j].range_m for j in missed))


@dataclass(frozen=True)
class DetectionSummary:
    true_positives: int
    false_positives: int
    false_negatives: int
    precision: float
    recall: float
    f1: float
    median_center_error_m: float
    median_pole_error_m: float
    p90_pole_error_m: float
    median_abs_range_error_m: float


def summarize(frames: Iterable[FrameScore], error_max_range_m: float = math.inf,
              range_bin_m: tuple[float, float] | None = None) -> DetectionSummary:
    """Precision, recall, F1 over frames; position errors of true positives within ``error_max_range_m``.

    With ``range_bin_m`` = (lo, hi) only what lies in lo <= range < hi counts: true positives and misses by
    the truth's range, false positives by the detection's."""
    lo, hi = range_bin_m if range_bin_m is not None else (-math.inf, math.inf)
    tp = fp = fn = 0
    center: list[float] = []
    pole: list[float] = []
    rng: list[float] = []
    for f in frames:
        if range_bin_m is None:
            tp += f.true_positives
            fp += f.false_positives
            fn += f.false_negatives
        else:
            fn += sum(lo <= r < hi for r in f.missed_ranges_m)
            for m in f.matches:
                if lo <= m.range_m < hi:
                    tp += m.outcome is MatchOutcome.TRUE_POSITIVE
                    fp += m.outcome is MatchOutcome.FALSE_POSITIVE
        for m in f.matches:
            if m.outcome is MatchOutcome.TRUE_POSITIVE and m.range_m <= error_max_range_m and lo <= m.range_m < hi:
                if not math.isnan(m.center_error_m):
                    center.append(m.center_error_m)
                pole.extend(m.pole_errors_m)
                rng.append(abs(m.range_error_m))
    precision = tp / (tp + fp) if tp + fp else 1.0
    recall = tp / (tp + fn) if tp + fn else 1.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0

    def med(x: list[float]) -> float:
        return float(np.median(x)) if x else math.nan

    return DetectionSummary(tp, fp, fn, precision, recall, f1, med(center), med(pole),
                            float(np.percentile(pole, 90)) if pole else math.nan, med(rng))


@dataclass(frozen=True)
class ObstacleFrameScore:
    true_positives: int
    false_positives: int
    false_negatives: int
    center_errors_m: tuple[float, ...]


def score_obstacle_frame(detections: Sequence[ObstacleDetection], truths: Sequence[ObstacleTruth],
                         criteria: MatchCriteria = MatchCriteria()) -> ObstacleFrameScore:
    """Obstacles matched by kind and distance like gates; unscored truth is ignored, and so are unmatched
    detections beyond ``max_range_m + detection_margin_m``."""
    cost = np.full((len(detections), len(truths)), _BIG)
    for i, d in enumerate(detections):
        for j, t in enumerate(truths):
            if d.kind is t.kind:
                dist = math.dist(d.ground_s_m, t.center_s_m)
                if dist <= max(criteria.base_distance_m, criteria.relative_distance * t.range_m) + t.radius_m:
                    cost[i, j] = dist
    pairs = dict(_assign(cost))
    tp = fp = 0
    errs: list[float] = []
    for i, d in enumerate(detections):
        if i not in pairs:
            fp += d.range_m <= criteria.max_range_m + criteria.detection_margin_m  # far ones are ignored
        elif _scored(truths[pairs[i]], criteria):
            tp += 1
            errs.append(cost[i, pairs[i]])
    matched = set(pairs.values())
    fn = sum(1 for j, t in enumerate(truths) if _scored(t, criteria) and j not in matched)
    return ObstacleFrameScore(tp, fp, fn, tuple(errs))


# ----------------------------------------------------------------------------------------------------
# Track-level metrics


@dataclass(frozen=True)
class GospaResult:
    """GOSPA (alpha = 2) and its split: distance^p = localisation + missed + false."""

    distance: float
    localisation: float  # sum of d^p over assigned pairs
    missed: float  # c^p / 2 per missed truth
    false: float  # c^p / 2 per false track
    assigned: int
    missed_count: int
    false_count: int


def gospa(estimates: Sequence[Vec2], truths: Sequence[Vec2], cutoff_m: float = 2.0, order: float = 2.0) -> GospaResult:
    """Generalised OSPA (Rahmathullah et al. 2017, alpha = 2) between two point sets in one frame."""
    if cutoff_m <= 0.0 or order < 1.0:
        raise ValueError("cutoff_m must be positive and order >= 1")
    cp = cutoff_m**order
    n_e, n_t = len(estimates), len(truths)
    assigned = 0
    loc = 0.0
    if n_e and n_t:
        e = np.asarray(estimates, dtype=np.float64).reshape(n_e, 2)
        t = np.asarray(truths, dtype=np.float64).reshape(n_t, 2)
        d = np.linalg.norm(e[:, None, :] - t[None, :, :], axis=2)
        cost = np.minimum(d, cutoff_m) ** order
        rows, cols = linear_sum_assignment(cost)
        for r, c in zip(rows, cols, strict=True):
            if d[r, c] < cutoff_m:
                assigned += 1
                loc += float(cost[r, c])
    missed = 0.5 * cp * (n_t - assigned)
    false = 0.5 * cp * (n_e - assigned)
    return GospaResult((loc + missed + false) ** (1.0 / order), loc, missed, false, assigned, n_t - assigned,
                       n_e - assigned)


def associate_tracks(tracks: Sequence[GateTrack], gates_w: Mapping[int, Vec2],
                     max_distance_m: float = 2.0) -> dict[int, int]:
    """gate id -> track id: one-to-one nearest (Hungarian) within ``max_distance_m``, tracks' centres in W."""
    ids = list(gates_w)
    cost = np.full((len(ids), len(tracks)), _BIG)
    for i, gid in enumerate(ids):
        for j, tr in enumerate(tracks):
            dist = math.dist(gates_w[gid], tr.center_w_m)
            if dist <= max_distance_m:
                cost[i, j] = dist
    return {ids[i]: tracks[j].track_id for i, j in _assign(cost)}


def count_id_switches(associations: Iterable[Mapping[int, int]]) -> int:
    """Times a gate's associated track id changed to a different id (gaps do not count)."""
    last: dict[int, int] = {}
    switches = 0
    for frame in associations:
        for gid, tid in frame.items():
            if gid in last and last[gid] != tid:
                switches += 1
            last[gid] = tid
    return switches


class ConfirmationStatus(StrEnum):
    CONFIRMED = "confirmed"
    NEVER_CONFIRMED = "never_confirmed"


@dataclass(frozen=True)
class GateConfirmation:
    gate_id: int
    status: ConfirmationStatus
    distance_m: float  # gate x minus skier x (along the fall line) when first confirmed; NaN if never
    t_s: float


def confirmation_distances(history: Iterable[tuple[Pose2D, TrackList]], gates_w: Mapping[int, Vec2],
                           max_distance_m: float = 2.0) -> list[GateConfirmation]:
    """For each gate: how far ahead (W x) it was when a confirmed track first lay within ``max_distance_m``
    of it. ``history`` pairs the true skier pose with the track list of the same instant."""
    first: dict[int, tuple[float, float]] = {}
    for pose, tracks in history:
        confirmed = [t for t in tracks.tracks if t.status is TrackStatus.CONFIRMED]
        for gid, _tid in associate_tracks(confirmed, {g: p for g, p in gates_w.items() if g not in first},
                                          max_distance_m).items():
            first[gid] = (gates_w[gid][0] - pose.x_m, tracks.t_s)
    out = []
    for gid in gates_w:
        if gid in first:
            out.append(GateConfirmation(gid, ConfirmationStatus.CONFIRMED, first[gid][0], first[gid][1]))
        else:
            out.append(GateConfirmation(gid, ConfirmationStatus.NEVER_CONFIRMED, math.nan, math.nan))
    return out
