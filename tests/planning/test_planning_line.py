"""The planned line (planning/line.py): gate windows, look-ahead, keep-out discs, reach.

Clearances are recomputed here from the polyline's nodes with an independent point-to-segment distance; the
gate crossings with numpy's interpolation of the nodes; turning is read from the sign of the line's
curvature before each gate (turning around a right pole is a right turn, kappa < 0).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autoski.config import Config
from perception.messages import PoleSide
from planning.limits import CurvatureBounds
from planning.line import KeepOut, LineSettings, LineStart, LineStatus, PlannedLine, node_radius_m, plan_line
from planning.passages import GateGeometry, PassageWindow, passage_windows
from sim.course import generate_course

CFG = Config()
PC = CFG.planner
SETTINGS = LineSettings.from_config(PC)
BOUNDS = CurvatureBounds.from_config(CFG.planner, robot=CFG.robot, ski=CFG.ski, snow=CFG.snow,
                                     max_edging_rad=math.radians(CFG.controller.max_edging_deg))
GROW_M = 0.5 * (0.30 + 0.067) + PC.obstacle_margin_m


def segment_distance(p: np.ndarray, q: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from point c to the segments p[i] -> q[i] (arrays of shape (n, 2))."""
    d = q - p
    t = np.clip(np.einsum("ij,ij->i", c - p, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p + t[:, None] * d - c, axis=1)


def min_distance(line: PlannedLine, center: tuple[float, float]) -> float:
    pts = np.column_stack([line.xs(), line.y_m])
    return float(segment_distance(pts[:-1], pts[1:], np.array(center)).min())


def plan(start: LineStart, windows: list[PassageWindow], keepouts: list[KeepOut], speed: float = 4.0,
         sides: dict[int, int] | None = None, commit_distance_m: float = 0.0,
         settings: LineSettings = SETTINGS) -> PlannedLine:
    return plan_line(start, windows, keepouts, windows[-1].x_m + PC.horizon_extension_m, settings,
                     BOUNDS.along_line(start.x_m, speed, 0.0, PC.line_bound_fraction),
                     BOUNDS.at_speed(speed).target_bound_1pm, sides, commit_distance_m)


def course_windows(seed: int, k: int) -> tuple[list[GateGeometry], list[PassageWindow], LineStart]:
    """Windows of gates k, k+1 of a generated course and a start 2 m past gate k-1's passage point."""
    c = generate_course(seed)
    gs = [GateGeometry(i, (g.x_m, g.y_m), g.width_m) for i, g in enumerate(c.gates)]
    before = gs[k - 2].center_w_m if k >= 2 else (c.start.x_m, c.start.y_m)
    prev = passage_windows(gs[k - 1:k + 1], before, PC.passage_margin_m, PC.window_margin_m, 1)[0]
    ws = passage_windows(gs[k:k + 3], gs[k - 1].center_w_m, PC.passage_margin_m, PC.window_margin_m, 2)
    return gs, ws, LineStart(gs[k - 1].center_w_m[0] + 2.0, prev.passage_w_m[1], 0.0, 0.0)


# ------------------------------------------------------------------------------ keep-out geometry


def test_node_radius_keeps_every_segment_out_of_the_disc() -> None:
    """Brute force of the lemma behind ``node_radius_m``: 200000 random segments of extent h whose ends obey
    the node bounds never come closer than R to the centre."""
    rng = np.random.default_rng(7)
    worst = math.inf
    for r in (0.4, 0.8, 1.1):
        for h in (0.25, 0.5, 1.0):
            rn = node_radius_m(r, h)
            x1 = rng.uniform(-rn - h, rn, 40000)
            x2 = x1 + h
            ends = []
            for x in (x1, x2):
                floor = np.where(np.abs(x) < rn, np.sqrt(np.maximum(rn * rn - x * x, 0.0)), 0.0)
                ends.append(floor + rng.exponential(0.05, x.shape) * (rng.random(x.shape) < 0.5))
            inside = (np.abs(x1) < rn + h) | (np.abs(x2) < rn + h)
            p = np.column_stack([x1, ends[0]])[inside]
            q = np.column_stack([x2, ends[1]])[inside]
            d = segment_distance(p, q, np.zeros(2))
            worst = min(worst, float((d - r).min()))
            assert d.min() >= r - 1e-12
    assert worst < 0.01  # the bound is tight: some segment grazes the disc


# ------------------------------------------------------------------------------ gates and look-ahead


@pytest.mark.parametrize("seed", range(0, 30, 3))
def test_line_crosses_each_gate_inside_its_window_and_turns_before_it(seed: int) -> None:
    turn_lead = []
    for k in range(1, 6):
        gs, ws, start = course_windows(seed, k)
        line = plan(start, ws, [])
        assert line.status is LineStatus.CLEAR
        xs, ys = line.xs(), np.asarray(line.y_m)
        for w, g in zip(ws, gs[k:]):
            y = float(np.interp(w.x_m, xs, ys))
            assert w.lo_y_m - 1e-9 <= y <= w.hi_y_m + 1e-9
            left, right = g.center_w_m[1] + 0.5 * g.width_m, g.center_w_m[1] - 0.5 * g.width_m
            assert min(left - y, y - right) >= PC.window_margin_m - 1e-9
        w = ws[0]
        sign = -1.0 if w.turning_pole is PoleSide.RIGHT else 1.0
        kappa = np.asarray(line.kappa_1pm)
        before = np.flatnonzero(xs <= w.x_m)[::-1]
        lead = 0.0
        for j in before:
            if sign * kappa[j] <= 0.0:
                break
            lead = w.x_m - xs[j]
        turn_lead.append(lead)
    # look-ahead: the turn around the pole starts metres before the gate (measured 4.1-7.5 m on seeds 0-29)
    assert min(turn_lead) >= 3.0, turn_lead


def test_two_gate_lookahead_sets_the_line_up() -> None:
    # the same first gate, with and without the second gate in view: the line heads for the second gate
    _gs, ws, start = course_windows(4, 2)
    one = plan(start, ws[:1], [])
    two = plan(start, ws, [])
    toward = math.copysign(1.0, ws[1].passage_w_m[1] - ws[0].passage_w_m[1])
    assert toward * two.slope_at(ws[0].x_m) > toward * one.slope_at(ws[0].x_m)


# ------------------------------------------------------------------------------ obstacles


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 29), k=st.integers(1, 5), u=st.floats(0.3, 0.75), dy=st.floats(-1.2, 1.2),
       radius=st.floats(0.3, 0.6), heading_deg=st.floats(-8.0, 8.0), second=st.booleans())
def test_the_line_never_enters_a_grown_disc(seed: int, k: int, u: float, dy: float, radius: float,
                                            heading_deg: float, second: bool) -> None:
    _gs, ws, start = course_windows(seed, k)
    start = LineStart(start.x_m, start.y_m, math.radians(heading_deg), 0.0)
    clear = plan(start, ws, [])
    # an obstacle beside the unobstructed line between the two gates (like the course generator's)
    ox = ws[0].x_m + u * (ws[1].x_m - ws[0].x_m)
    keepouts = [KeepOut(0, (ox, clear.y_at(ox) + dy), radius + GROW_M)]
    if second:  # and one between the start and the first gate
        ox2 = start.x_m + 0.6 * (ws[0].x_m - start.x_m)
        keepouts.append(KeepOut(1, (ox2, clear.y_at(ox2) - 0.5 * dy), radius + GROW_M))
    line = plan(start, ws, keepouts)
    assert line.status is not LineStatus.OBSTACLE_TOO_CLOSE
    for d in keepouts:
        assert min_distance(line, d.center_w_m) >= d.radius_m - 1e-9
        if min_distance(clear, d.center_w_m) < d.radius_m:  # a disc on the unobstructed line: a side was chosen
            assert line.sides[d.obstacle_id] in (-1, 1)
    assert line.min_keepout_margin_m >= -1e-9
    xs, ys = line.xs(), np.asarray(line.y_m)
    for w in ws:  # the gates are still made
        assert w.lo_y_m - 1e-9 <= float(np.interp(w.x_m, xs, ys)) <= w.hi_y_m + 1e-9


def test_obstacle_on_the_line_bends_it_and_sides_stick() -> None:
    _gs, ws, start = course_windows(1, 2)
    clear = plan(start, ws, [])
    ox = 0.5 * (ws[0].x_m + ws[1].x_m)
    disc = KeepOut(5, (ox, clear.y_at(ox)), 0.5 + GROW_M)
    line = plan(start, ws, [disc])
    assert line.status is LineStatus.BENT_BY_OBSTACLE
    side = line.sides[5]
    assert side * (line.y_at(ox) - disc.center_w_m[1]) >= disc.radius_m - 1e-9
    # a disc exactly on the line: both sides cost about the same, the previous choice is kept either way
    for prev in (-1, 1):
        assert plan(start, ws, [disc], sides={5: prev}).sides[5] == prev


def test_the_line_moves_continuously_as_a_disc_closes_in() -> None:
    """A disc above the straight line to a gate 30 m ahead, lowered 1 cm at a time from 0.3 m clear of the line
    to 0.1 m into it: the line gives way as smoothly as the disc comes (no step when the free line first
    touches the disc: it is given a side as soon as its nodes enter the disc's node bounds, which are wider
    than the disc by R' - R = 0.13 m here) and always clears it."""
    ws = passage_windows([GateGeometry(0, (30.0, 0.0), 4.0)], (0.0, 0.0), PC.passage_margin_m,
                         PC.window_margin_m, 1)
    start = LineStart(0.0, 0.0, 0.0, 0.0)
    radius = 0.6 + GROW_M
    free = plan(start, ws, [])
    ox = 14.0
    at_disc = []
    for k in range(41):
        cy = free.y_at(ox) + radius + 0.3 - 0.01 * k
        disc = KeepOut(3, (ox, cy), radius)
        line = plan(start, ws, [disc])
        assert min_distance(line, disc.center_w_m) >= radius - 1e-9
        at_disc.append(line.y_at(ox))
    steps = np.abs(np.diff(at_disc))
    assert steps.max() <= 0.0101  # the line moves at most as far as the disc did
    assert at_disc[0] == pytest.approx(free.y_at(ox), abs=1e-9)  # far enough, the free line is untouched
    assert at_disc[-1] < free.y_at(ox) - 0.05


def test_a_committed_side_is_kept_unless_it_cannot_clear_the_disc() -> None:
    """A disc 0.5 m above the straight line to a gate 30 m ahead: free, the line passes below it. Chosen above
    before and within the commit distance, the line keeps above (and clears it); beyond the commit distance
    the cheaper side wins despite the hysteresis."""
    ws = passage_windows([GateGeometry(0, (30.0, 0.0), 4.0)], (0.0, 0.0), PC.passage_margin_m,
                         PC.window_margin_m, 1)
    start = LineStart(0.0, 0.0, 0.0, 0.0)
    disc = KeepOut(3, (14.0, 0.5), 0.6 + GROW_M)
    assert plan(start, ws, [disc]).sides[3] == -1
    assert plan(start, ws, [disc], sides={3: 1}, commit_distance_m=10.0).sides[3] == -1  # not committed yet
    kept = plan(start, ws, [disc], sides={3: 1}, commit_distance_m=15.0)
    assert kept.sides[3] == 1 and kept.status is LineStatus.BENT_BY_OBSTACLE
    assert min_distance(kept, disc.center_w_m) >= disc.radius_m - 1e-9


def test_a_committed_side_the_skis_cannot_reach_is_given_up() -> None:
    """5 m before a disc just above the line at 6 m/s (the skis move the line at most kappa d^2 / 2 = 0.87 m
    sideways there): above is out of reach, below is not. The committed side yields, unless the tolerance
    accepts the whole shortfall."""
    ws = passage_windows([GateGeometry(0, (30.0, 0.0), 4.0)], (0.0, 0.0), PC.passage_margin_m,
                         PC.window_margin_m, 1)
    start = LineStart(0.0, 0.0, 0.0, 0.0)
    disc = KeepOut(4, (5.0, 0.6), 1.0)
    switched = plan(start, ws, [disc], speed=6.0, sides={4: 1}, commit_distance_m=20.0)
    assert switched.sides[4] == -1 and switched.status is not LineStatus.OBSTACLE_TOO_CLOSE
    assert min_distance(switched, disc.center_w_m) >= disc.radius_m - 1e-9
    tolerant = replace(SETTINGS, commit_tolerance_m=5.0)
    stubborn = plan(start, ws, [disc], speed=6.0, sides={4: 1}, commit_distance_m=20.0, settings=tolerant)
    assert stubborn.sides[4] == 1 and stubborn.status is LineStatus.OBSTACLE_TOO_CLOSE


def test_far_obstacles_do_not_bend_the_line() -> None:
    _gs, ws, start = course_windows(2, 2)
    clear = plan(start, ws, [])
    ox = 0.5 * (ws[0].x_m + ws[1].x_m)
    line = plan(start, ws, [KeepOut(0, (ox, clear.y_at(ox) + 3.0), 0.9)])
    assert line.status is LineStatus.CLEAR
    assert line.y_m == pytest.approx(clear.y_m, abs=1e-9)
    assert line.min_keepout_margin_m > 1.0


# ------------------------------------------------------------------------------ reach


def test_gate_out_of_reach_is_given_up_for_the_next() -> None:
    # 4 m before a gate whose window starts 2.8 m to the left: at 6 m/s (kappa <= 0.07 1/m) the skis can move
    # the line at most 0.07 * 4^2 / 2 = 0.56 m sideways there
    g0 = GateGeometry(0, (30.0, 4.5), 4.0)
    g1 = GateGeometry(1, (45.0, -1.8), 4.0)
    ws = passage_windows([g0, g1], (10.0, 0.0), PC.passage_margin_m, PC.window_margin_m, 2)
    assert ws[0].lo_y_m == pytest.approx(2.8)
    line = plan(LineStart(26.0, 0.0, 0.0, 0.0), ws, [], speed=6.0)
    assert line.dropped_gate_id == 0
    xs, ys = line.xs(), np.asarray(line.y_m)
    assert ws[1].lo_y_m - 1e-9 <= float(np.interp(45.0, xs, ys)) <= ws[1].hi_y_m + 1e-9
    assert np.abs(line.kappa_1pm).max() <= 1.5 * BOUNDS.at_speed(6.0).target_bound_1pm
    # alone (no next gate) the gate is not dropped: flagged out of reach, the line still heads for it
    alone = plan(LineStart(26.0, 0.0, 0.0, 0.0), ws[:1], [], speed=6.0)
    assert alone.dropped_gate_id == -1 and 0 in alone.unreachable_gate_ids
    assert alone.y_at(30.0) >= 0.5 * BOUNDS.at_speed(6.0).target_bound_1pm * 4.0**2 - 1e-9


def test_the_expected_gate_pulls_the_line_and_bounds_nothing() -> None:
    """One gate in view and the gate expected after it (planning/passages.py, ``expected``): the line past the seen
    gate bends toward the expected passage point and is not held inside the expected window, which a seen gate's
    window would do."""
    g0 = GateGeometry(0, (30.0, -1.8), 4.0)
    nxt = GateGeometry(-2, (45.0, 1.8), 4.0)
    start = LineStart(18.0, 0.0, 0.0, 0.0)
    seen_only = passage_windows([g0], (15.0, 1.8), PC.passage_margin_m, PC.window_margin_m, 1)
    w0, expected = passage_windows([g0], (15.0, 1.8), PC.passage_margin_m, PC.window_margin_m, 1, nxt)
    assert expected.expected and expected.lo_y_m <= expected.passage_w_m[1] <= expected.hi_y_m
    # a window that leaves the passage point out: held to it only when it is a seen gate's
    narrow = replace(expected, lo_y_m=expected.passage_w_m[1] + 1.0)
    x_end = nxt.center_w_m[0] + PC.horizon_extension_m

    def line_for(windows: list[PassageWindow]) -> PlannedLine:
        return plan_line(start, windows, [], x_end, SETTINGS, BOUNDS.along_line(start.x_m, 4.0, 0.0,
                         PC.line_bound_fraction), BOUNDS.at_speed(4.0).target_bound_1pm)

    plain, pulled = line_for(seen_only), line_for([w0, expected])
    free, held = line_for([w0, narrow]), line_for([w0, replace(narrow, expected=False)])
    x, target = nxt.center_w_m[0], expected.passage_w_m[1]
    assert abs(pulled.y_at(x) - target) < 0.5 * abs(plain.y_at(x) - target)  # toward the expected passage point
    assert free.y_at(x) == pytest.approx(pulled.y_at(x), abs=1e-9)  # the expected window's bounds count for nothing
    assert held.y_at(x) >= narrow.lo_y_m - 1e-9  # a seen gate's window holds the line in
    for line in (plain, pulled, free):  # the seen gate's crossing stays inside its window
        assert w0.lo_y_m - 1e-9 <= line.y_at(w0.x_m) <= w0.hi_y_m + 1e-9
