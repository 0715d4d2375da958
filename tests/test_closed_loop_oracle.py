"""Closed loop with oracle perception and the stability controller (torso controlled), 16 generated courses.

``generate_course(seed, GeneratorSpec(obstacles=seed % 3))``, seeds 0-15: at least 98 % of the gates
passed, no obstacle collision, no fall. The failures are printed with their causes (run with ``-s``).
Two worker processes; about 1-2.5 minutes on two cores. The sweep over seeds 0-49 (400/400 gates) is
``benchmarks/tiers.py``.
"""

from __future__ import annotations

import pytest
from closed_loop_common import report, ski_courses

SEEDS = list(range(16))
GATE_RATE_TARGET = 0.98
# Measured with the defaults: 400/400 gates, 0 collisions, 0 falls, least true stability index 0.32.
MAX_COLLISIONS = 0


@pytest.mark.slow
def test_oracle_closed_loop_16_courses() -> None:
    results = ski_courses(SEEDS, "oracle")
    rate, collisions, falls = report(results, "oracle, seeds 0-15")
    assert not [r.seed for r in results if r.error], "episodes ended in an error"
    assert falls == 0
    assert collisions <= MAX_COLLISIONS
    assert rate >= GATE_RATE_TARGET
