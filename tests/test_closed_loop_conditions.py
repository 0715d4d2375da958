"""Closed loop with vision under the combined conditions (flat light and haze, wind-blown panels, moving skiers):
4 generated easy-tier courses, seeds 120-123, chosen before any measurement (tuning used courses 400-404).

At least 95 % of the gates, no fall, no obstacle collision (the conditions issue's target for the combined
preset). The sweep over every preset and 20 courses each is ``benchmarks/conditions.py``.
"""

from __future__ import annotations

import pytest
from closed_loop_common import report, ski_courses

SEEDS = list(range(120, 124))
GATE_RATE_TARGET = 0.95


@pytest.mark.slow
def test_vision_closed_loop_in_the_combined_conditions() -> None:
    results = ski_courses(SEEDS, "vision", conditions="combined")
    rate, collisions, falls = report(results, "vision, combined conditions, seeds 120-123")
    assert not [r.seed for r in results if r.error], "episodes ended in an error"
    assert falls == 0
    assert collisions == 0
    assert rate >= GATE_RATE_TARGET
