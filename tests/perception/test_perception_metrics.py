"""Perception metrics: frame scoring, GOSPA and its split, id switches."""

from __future__ import annotations

import math

from perception.messages import (
    GateColor,
    GateDetection,
    GateExtent,
    PixelBox,
    PoleDetection,
    PoleSide,
    RangeSource,
)
from perception.metrics import (
    GateTruth,
    MatchCriteria,
    MatchOutcome,
    count_id_switches,
    gospa,
    score_gate_frame,
    summarize,
)


def _det(x: float, y: float, color: GateColor = GateColor.RED,
         extent: GateExtent = GateExtent.BOTH_POLES) -> GateDetection:
    def pole(side: PoleSide, py: float) -> PoleDetection:
        return PoleDetection(side, (x, py), ((0.01, 0.0), (0.0, 0.01)), math.hypot(x, py), RangeSource.PANEL,
                             (0.0, 0.0), PixelBox(0, 0, 1, 1), 10.0, False)
    if extent is GateExtent.BOTH_POLES:
        poles = (pole(PoleSide.LEFT, y + 2.0), pole(PoleSide.RIGHT, y - 2.0))
    else:
        poles = (pole(PoleSide.RIGHT, y - 2.0),)
    return GateDetection(color, extent, poles, (x, y), 4.0, math.hypot(x, y), 1.0)


def _truth(gid: int, x: float, y: float, color: GateColor = GateColor.RED, full: bool = True) -> GateTruth:
    return GateTruth(gid, color, (x, y + 2.0), (x, y - 2.0), full)


def test_frame_score_counts_and_ignores() -> None:
    truths = [_truth(0, 10.0, 0.0), _truth(1, 12.0, 8.0, GateColor.BLUE), _truth(2, 9.0, -6.0, full=False),
              _truth(3, 30.0, 0.0)]
    dets = [_det(10.2, 0.1), _det(12.0, 8.0), _det(9.0, -6.1, extent=GateExtent.RIGHT_POLE), _det(5.0, 3.0),
            _det(40.0, 0.0)]
    s = score_gate_frame(dets, truths, MatchCriteria(max_range_m=20.0))
    outcomes = [m.outcome for m in s.matches]
    assert outcomes == [MatchOutcome.TRUE_POSITIVE, MatchOutcome.FALSE_POSITIVE,  # wrong colour
                        MatchOutcome.IGNORED,  # partial truth
                        MatchOutcome.FALSE_POSITIVE, MatchOutcome.IGNORED]  # nothing there / beyond range
    assert s.missed_gate_ids == (1,) and s.scored_gate_ids == (0, 1)
    m = s.matches[0]
    assert math.isclose(m.center_error_m, math.hypot(0.2, 0.1)) and len(m.pole_errors_m) == 2
    summary = summarize([s])
    assert (summary.true_positives, summary.false_positives, summary.false_negatives) == (1, 2, 1)
    assert math.isclose(summary.precision, 1 / 3) and math.isclose(summary.recall, 0.5)
    assert math.isclose(summary.f1, 2 * (1 / 3) * 0.5 / (1 / 3 + 0.5))


def test_gospa_split() -> None:
    assert gospa([], []).distance == 0.0
    r = gospa([(0.0, 0.0), (10.0, 0.0)], [(0.3, 0.4), (10.0, 0.0)], cutoff_m=2.0)
    assert math.isclose(r.localisation, 0.25) and r.missed == r.false == 0.0 and r.assigned == 2
    assert math.isclose(r.distance, 0.5)
    r = gospa([(0.0, 0.0)], [(0.0, 0.0), (5.0, 5.0)], cutoff_m=2.0)
    assert r.missed_count == 1 and math.isclose(r.missed, 2.0) and math.isclose(r.distance, math.sqrt(2.0))
    r = gospa([(0.0, 0.0)], [(3.0, 0.0)], cutoff_m=2.0)  # beyond the cutoff: one missed plus one false
    assert r.assigned == 0 and r.missed_count == r.false_count == 1 and math.isclose(r.distance, 2.0)


def test_id_switches() -> None:
    frames = [{0: 5}, {0: 5, 1: 6}, {1: 6}, {0: 7, 1: 6}, {0: 7}, {0: 5}]
    assert count_id_switches(frames) == 2
