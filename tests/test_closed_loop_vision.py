"""Closed loop with vision in the loop (camera, detector, tracker), 10 generated courses.

``generate_course(seed, GeneratorSpec(obstacles=seed % 3))``, seeds 100-109: at least 95 % of the gates
passed, no fall, no obstacle collision. The failures are printed with their causes (run with ``-s``). Two
worker processes; a vision episode takes about 6-10 s of wall time, so about 1-2 minutes on two cores. The
sweep over seeds 100-119 (160/160 gates) is ``benchmarks/tiers.py``.
"""

from __future__ import annotations

import pytest
from closed_loop_common import report, ski_courses

SEEDS = list(range(100, 110))
# Measured with the defaults on these seeds: 80/80, no collision, no fall (seeds 100-119 before the obstacles'
# contrast-relative thresholds: 160/160; before the speed-aware planner 159/160, a turn back to a gate right after
# an obstacle passed on the side away from it, carved too late at 6 m/s). The target:
GATE_RATE_TARGET = 0.95


@pytest.mark.slow
def test_vision_closed_loop_10_courses() -> None:
    results = ski_courses(SEEDS, "vision")
    rate, collisions, falls = report(results, "vision, seeds 100-109")
    assert not [r.seed for r in results if r.error], "episodes ended in an error"
    assert falls == 0
    assert collisions == 0
    assert rate >= GATE_RATE_TARGET
