"""The medium and hard tiers only ever produce courses the reference line skis: on 40 seeds per tier (0-2
obstacles), every course's reference line crosses every gate at least ``FEASIBILITY_MARGIN_M`` inside its poles
and touches no obstacle, on the snow the course names; and the filter that guarantees it does reject a course
whose gate is out of the robot's reach.
"""

from __future__ import annotations

import dataclasses

import pytest

from autoski.config import Config, for_course
from autoski.course_check import reference_for
from autoski.course_tiers import FEASIBILITY_MARGIN_M, generate, reference_feasible

SEEDS = range(40)


@pytest.mark.parametrize("tier", ["medium", "hard"])
def test_every_tier_course_is_reference_feasible(tier: str) -> None:
    config = Config()
    snows = set()
    for seed in SEEDS:
        course = generate(seed, tier, gates=8, obstacles=seed % 3, config=config)  # through the filter
        line = reference_for(course, for_course(config, course))  # an independent solve, the default margins
        assert line.gates_passed == len(course.gates), course.name
        assert not line.min_obstacle_clearance_m < 0.0, course.name
        snows.add(course.snow)
    assert len(snows) >= 3  # the tier draws its snow from the presets


def test_the_filter_rejects_a_gate_out_of_reach() -> None:
    config = Config()
    course = generate(5, "medium", gates=8, obstacles=0, config=config)
    assert reference_feasible(course, config)
    # the fourth gate moved 9 m across, 1 m below the third: no carve at any speed gets there
    gates = list(course.gates)
    g2, g3 = gates[2], gates[3]
    y = -9.0 if g2.y_m > 0 else 9.0
    gates[3] = dataclasses.replace(g3, x_m=g2.x_m + 1.0, y_m=y)
    impossible = dataclasses.replace(course, gates=tuple(gates))
    impossible.validate()
    assert not reference_feasible(impossible, config)
    line = reference_for(impossible, for_course(config, impossible))
    assert not line.gates[3].reachable and line.gates_passed < len(gates)
    assert FEASIBILITY_MARGIN_M > 0.0
