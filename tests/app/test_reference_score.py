"""Scores against the reference line (``autoski.reference_score``): a gate counts against the stack only if the
reference passes it, and the speed excess is measured against the reference's own speed profile."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from autoski.config import Config
from autoski.course_check import reference_for
from autoski.courses import course_path
from autoski.reference_score import reference_scores
from autoski.trace import COLUMNS, TraceRow, trace_row
from sim.course import load_course
from tests.app.test_course_check import impossible_course

CFG = Config()


def rows_at(xs: np.ndarray, speeds: np.ndarray) -> list[TraceRow]:
    """Trace rows with x, speed and y = 0.01 x set (everything else NaN, as a run that does not produce it)."""
    rows = []
    for x, v in zip(xs, speeds):
        values: dict[str, object] = {c: math.nan for c in COLUMNS}
        values.update(x_m=float(x), y_m=0.01 * float(x), speed_mps=float(v), planner_status="", skidding=0)
        rows.append(trace_row(values))
    return rows


def test_a_gate_the_reference_cannot_pass_does_not_count_against_the_stack(tmp_path: Path) -> None:
    course = load_course(impossible_course(tmp_path))
    line = reference_for(course, CFG)
    impossible = [g.index for g in line.gates if not g.reachable]
    assert 0 in impossible  # the gate 10 m aside 5 m after the start
    possible = [g.index for g in line.gates if g.reachable]
    assert len(possible) == line.gates_passed >= 3
    # the stack missed the impossible gate and one the reference passes
    own_miss = possible[1]
    s = reference_scores(course, CFG, [], [0, own_miss])
    assert s["gates_impossible"] == impossible
    assert s["gates_missed_possible"] == [own_miss]
    assert s["reference_gates_passed"] == line.gates_passed
    assert s["gates_vs_reference"] == pytest.approx((line.gates_passed - 1) / line.gates_passed, abs=1e-4)
    assert s["speed_excess_mps"] is None  # no trace
    assert [m["gate"] for m in s["misses_vs_reference"]] == [own_miss]
    ref = line.gates[own_miss]
    assert s["misses_vs_reference"][0] == {"gate": own_miss, "y_m": None, "speed_mps": None,  # never reached
                                           "reference_y_m": pytest.approx(ref.y_m, abs=1e-3),
                                           "reference_margin_m": pytest.approx(ref.margin_m, abs=1e-3),
                                           "reference_speed_mps": pytest.approx(ref.speed_mps, abs=0.01)}
    # only the impossible gate missed: everything physically possible was done
    assert reference_scores(course, CFG, [], [0])["gates_vs_reference"] == 1.0
    assert reference_scores(course, CFG, [], impossible)["gates_missed_possible"] == []


def test_speed_excess_is_measured_against_the_reference_profile() -> None:
    course = load_course(course_path("paper"))
    line = reference_for(course, CFG)
    assert line.all_gates_reachable
    xs = np.linspace(course.start.x_m + 1.0, float(line.x_m[-1]) - 1.0, 200)
    v_ref = line.speed_at(xs)
    bump = np.where(np.abs(xs - xs[120]) < 1e-9, 0.8, -0.3)  # 0.3 m/s slower, except 0.8 faster at one point
    s = reference_scores(course, CFG, rows_at(xs, v_ref + bump), [])
    assert s["speed_excess_mps"] == pytest.approx(0.8, abs=1e-3)
    assert s["misses_vs_reference"] == []
    # a miss of a gate the trace crossed: the speed and position at the first row at or past the gate's x
    g = 2
    gate_x = course.gates[g].x_m
    first = int(np.nonzero(xs >= gate_x)[0][0])
    miss = reference_scores(course, CFG, rows_at(xs, v_ref + bump), [g])["misses_vs_reference"]
    assert miss[0]["gate"] == g and miss[0]["speed_mps"] == pytest.approx(v_ref[first] + bump[first], abs=0.01)
    assert miss[0]["y_m"] == pytest.approx(0.01 * xs[first], abs=1e-3)
    assert s["gates_vs_reference"] == 1.0 and s["gates_missed_possible"] == [] and s["gates_impossible"] == []
    slower = reference_scores(course, CFG, rows_at(xs, v_ref - 0.3), [])
    assert slower["speed_excess_mps"] == pytest.approx(-0.3, abs=1e-3)
    assert s["reference_max_speed_mps"] == pytest.approx(float(np.max(line.speed_mps)), abs=1e-3)
