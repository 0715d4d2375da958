"""Closed loop with oracle perception on the medium and hard course tiers (steeper pitches, tighter and wider
gates, obstacles on the line out of a gate, snow from the presets; every course passes the reference-line
filter), scored against each course's reference line: a gate counts against the stack only if the reference
passes it.

Seeds 1000-1003 of each tier, ``seed % 3`` obstacles: the first four of the acceptance seeds 1000-1049, chosen
before any measurement and never tuned on (tuning used seeds 500-529). The full acceptance sweep, with vision and
every miss's cause, is ``benchmarks/tiers.py`` (docs/benchmarks.md: medium 399/400 of the reference's gates, hard
398/400 with one collision, 0 falls). Two worker processes; about 30 s on two cores.
"""

from __future__ import annotations

import pytest
from closed_loop_common import reference_rate, report, ski_courses

SEEDS = list(range(1000, 1004))
# Measured with the defaults on these seeds: medium 32/32 of the reference's gates, hard 32/32, no collision, no
# fall (over the 50 acceptance seeds: 399/400 and 398/400, one collision on hard seed 1007). The targets leave one
# miss for another CPU's last bits.
TARGETS = {"medium": 0.96, "hard": 0.96}


@pytest.mark.slow
@pytest.mark.parametrize("tier", ["medium", "hard"])
def test_oracle_closed_loop_on_the_steeper_tiers(tier: str) -> None:
    results = ski_courses(SEEDS, "oracle", tier)
    report(results, f"oracle, {tier} tier, seeds {SEEDS[0]}-{SEEDS[-1]}")
    assert not [r.seed for r in results if r.error], "episodes ended in an error"
    assert sum(r.fell for r in results) == 0
    assert sum(r.collisions for r in results) == 0
    rate = reference_rate(results)
    print(f"{tier}: {100 * rate:.1f} % of the reference's gates; top speed "
          f"{max(r.max_speed_mps for r in results):.1f} m/s")
    assert rate >= TARGETS[tier]
