"""Scores against the reference line: how far an episode is from what the robot could physically do on its course.

The reference (planning/reference.py, through ``autoski.course_check.reference_for``) knows the whole course and
skis it within the robot's limits: Howe's radius at the maximum edging, the stability bound, the snow's grip
(with skid braking on its friction circle) and the curvature rate the legs allow. It is an upper bound on any
perception and planner. ``reference_scores`` reads the episode's trace (the mid-ski point's x and speed per tick)
and gives what ``metrics.json`` adds:

- ``reference_gates_passed``: gates the reference line passes (a gate it cannot pass is impossible for this
  robot on this course and snow);
- ``gates_vs_reference``: of the gates the reference passes, the fraction the episode passed too (1.0: everything
  physically possible was done; null when the reference passes none). A gate only counts against the stack if the
  reference passes it: a gate the episode passed and the reference did not adds nothing;
- ``gates_missed_possible``: the gates the episode missed (or never reached) that the reference passes, the
  stack's own misses; ``gates_impossible``: the gates the reference cannot pass (a miss there is proven
  impossible for this robot on this course and snow); ``misses_vs_reference``: for each of the stack's own misses,
  what happened at the gate against what the reference does there (the gate, the episode's lateral position and
  speed when it crossed the gate's x, the reference's crossing, margin inside the poles and speed; null position
  and speed for a gate never reached);
- ``speed_excess_mps``: the largest excess of the episode's speed over the reference's at the same x (negative:
  the episode was slower everywhere; over-speed is what makes a planner miss the turns the reference makes);
- ``reference_max_speed_mps``, ``reference_finish_time_s``, ``reference_result`` (``all_gates``,
  ``gates_missed`` or ``failed``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from autoski.config import Config
from autoski.course_check import reference_for
from autoski.trace import TraceRow
from sim.course import Course


def _round(value: float, digits: int = 4) -> float | None:
    return round(float(value), digits) if math.isfinite(value) else None


def reference_scores(course: Course, config: Config, rows: Sequence[TraceRow],
                     gates_missed: Sequence[int]) -> dict[str, Any]:
    """The episode of ``rows`` (its trace) that missed (or never reached) the gates ``gates_missed``, scored
    against the reference line of ``course``; ``config`` must be the episode's resolved config (the course's snow
    applied)."""
    line = reference_for(course, config)
    ref_gates = line.gates_passed
    possible = [g.index for g in line.gates if g.reachable]
    missed = set(int(k) for k in gates_missed)
    missed_possible = [k for k in possible if k in missed]
    excess = None
    xs = np.asarray([r.x_m for r in rows], dtype=float)
    finite = np.isfinite(xs)
    ys = np.asarray([r.y_m for r in rows], dtype=float)[finite]
    vs = np.asarray([r.speed_mps for r in rows], dtype=float)[finite]
    xf = xs[finite]
    misses = []
    for k in missed_possible:
        gate, ref = course.gates[k], line.gates[k]
        crossed = np.nonzero(xf >= gate.x_m)[0]
        at = int(crossed[0]) if len(crossed) else -1
        misses.append({"gate": k, "y_m": _round(ys[at], 3) if at >= 0 else None,
                       "speed_mps": _round(vs[at], 2) if at >= 0 else None,
                       "reference_y_m": _round(ref.y_m, 3), "reference_margin_m": _round(ref.margin_m, 3),
                       "reference_speed_mps": _round(ref.speed_mps, 2)})
    if finite.any():
        excess = _round(float(np.max(vs - line.speed_at(xf))))
    return {
        "reference_result": line.result.value,
        "reference_gates_passed": ref_gates,
        "gates_vs_reference": round((ref_gates - len(missed_possible)) / ref_gates, 4) if ref_gates else None,
        "gates_missed_possible": missed_possible,
        "gates_impossible": [g.index for g in line.gates if not g.reachable],
        "misses_vs_reference": misses,
        "speed_excess_mps": excess,
        "reference_max_speed_mps": _round(line.max_speed_mps),
        "reference_finish_time_s": _round(line.finish_time_s),
    }
