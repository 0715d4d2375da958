"""The reward of ``autoski/Slalom-v0``: the sum over a decision's control ticks of

- progress: ``progress_per_m`` x the distance the mid-ski point moved downhill (x of W), about 0.1 x 170 m on a
  generated easy course;
- gates: ``gate_passed`` per gate passed, ``gate_missed`` per gate missed (the simulator's referee: the mid-ski
  point crosses the gate line between the poles, gates in order); the gates still ahead when an episode ends
  early are not charged again (the fall or the leaving is);
- collisions: ``collision`` per new contact of the skis' footprint with an obstacle's disc;
- stability: ``stability_per_s`` x dt x max(0, s0 - s) / s0 per tick, with s the true stability index (paper eq. 14
  on the true centre of pressure, clipped to [0, 1]; undefined, with a ski in the air: 0) and s0
  ``stability_threshold``: nothing while the robot stands well on both skis, up to ``stability_per_s`` per second
  on the edge of tipping;
- once at the end: ``fall`` when the robot falls, ``off_course`` when it leaves the slope.

Every term is reported by name in ``info["reward_terms"]`` (the decision's) so that a user can reweigh them.
"""

from __future__ import annotations

import math

from autoski.gym.options import RewardWeights
from sim.messages import EpisodeStatus, Truth

TERMS = ("progress", "gates_passed", "gates_missed", "collisions", "stability", "fall", "off_course")


def zero_terms() -> dict[str, float]:
    return dict.fromkeys(TERMS, 0.0)


def add_tick(terms: dict[str, float], weights: RewardWeights, before: Truth, after: Truth, dt_s: float) -> None:
    """Add one control tick's terms (from the truth ``before`` to the truth ``after``) to ``terms``."""
    terms["progress"] += weights.progress_per_m * (after.x_m - before.x_m)
    passed = len(after.gates_passed) - len(before.gates_passed)
    if passed:
        terms["gates_passed"] += weights.gate_passed * passed
    missed = len(after.gates_missed) - len(before.gates_missed)
    if missed:
        terms["gates_missed"] += weights.gate_missed * missed
    hits = after.obstacle_collisions - before.obstacle_collisions
    if hits:
        terms["collisions"] += weights.collision * hits
    s = after.stability_index
    s = min(max(s, 0.0), 1.0) if math.isfinite(s) else 0.0
    s0 = weights.stability_threshold
    if s < s0:
        terms["stability"] += weights.stability_per_s * dt_s * (s0 - s) / s0


def add_end(terms: dict[str, float], weights: RewardWeights, status: EpisodeStatus) -> None:
    """The terms of how the episode ended (none while it runs, finishes or times out)."""
    if status is EpisodeStatus.FELL:
        terms["fall"] += weights.fall
    elif status is EpisodeStatus.OFF_COURSE:
        terms["off_course"] += weights.off_course
