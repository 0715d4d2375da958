"""Passage geometry: which pole turns, where the passage point and the window lie (planning/passages.py).

Expected numbers come from the slalom geometry by hand: poles at (x, y +- w/2); the turning pole is the one
nearer the line joining the neighbouring gates' centres (one neighbour: nearer that neighbour).
"""

from __future__ import annotations

import pytest

from perception.messages import PoleSide
from planning.passages import (
    EXPECTED_GATE_ID,
    GateGeometry,
    expected_gate,
    passage_window,
    passage_windows,
    reference_y_m,
)

W = 4.0
PM = 0.7  # passage margin
WM = 0.3  # window margin


def gate(i: int, x: float, y: float, width: float = W) -> GateGeometry:
    return GateGeometry(i, (x, y), width)


def test_left_gate_turns_around_its_right_pole() -> None:
    # gate left of the line joining its neighbours: the right pole (y - 2) is nearer that line
    w = passage_window(gate(1, 36.0, 1.6), (22.0, -1.5), (52.0, -1.8), PM, WM)
    assert w.turning_pole is PoleSide.RIGHT
    assert w.pole_w_m == pytest.approx((36.0, 1.6 - 2.0))
    assert w.passage_w_m == pytest.approx((36.0, 1.6 - 2.0 + PM))
    assert (w.lo_y_m, w.hi_y_m) == pytest.approx((1.6 - 2.0 + WM, 1.6 + 2.0 - WM))


def test_right_gate_turns_around_its_left_pole() -> None:
    w = passage_window(gate(2, 52.0, -1.8), (36.0, 1.6), (67.0, 2.0), PM, WM)
    assert w.turning_pole is PoleSide.LEFT
    assert w.pole_w_m == pytest.approx((52.0, -1.8 + 2.0))
    assert w.passage_w_m == pytest.approx((52.0, -1.8 + 2.0 - PM))
    assert (w.lo_y_m, w.hi_y_m) == pytest.approx((-1.8 - 2.0 + WM, -1.8 + 2.0 - WM))


@pytest.mark.parametrize(("gy", "side"), [(1.5, PoleSide.RIGHT), (-1.5, PoleSide.LEFT)])
def test_first_gate_uses_the_start_position(gy: float, side: PoleSide) -> None:
    # before the first gate the only neighbour is the start (on the course axis)
    w = passage_window(gate(0, 22.0, gy), (5.0, 0.0), None, PM, WM)
    assert w.turning_pole is side
    assert abs(w.pole_w_m[1]) == pytest.approx(0.5)  # the pole nearer y = 0


@pytest.mark.parametrize(("prev_y", "gy", "side"), [(-1.7, 1.9, PoleSide.RIGHT), (2.1, -1.6, PoleSide.LEFT)])
def test_last_gate_uses_the_previous_gate(prev_y: float, gy: float, side: PoleSide) -> None:
    w = passage_window(gate(7, 128.0, gy), (113.0, prev_y), None, PM, WM)
    assert w.turning_pole is side


def test_reference_is_the_neighbours_line_not_the_axis() -> None:
    # both neighbours far left (y = 3): a gate at y = 1 lies right of their line, its left pole (y = 3) turns
    assert reference_y_m(20.0, (10.0, 3.0), (30.0, 3.0)) == pytest.approx(3.0)
    w = passage_window(gate(3, 20.0, 1.0), (10.0, 3.0), (30.0, 3.0), PM, WM)
    assert w.turning_pole is PoleSide.LEFT
    assert w.pole_w_m == pytest.approx((20.0, 3.0))
    # interpolation along a slanted neighbour line: y_ref = -2 + (20 - 10) / 20 * 4 = 0
    assert reference_y_m(20.0, (10.0, -2.0), (30.0, 2.0)) == pytest.approx(0.0)


def test_margins_are_capped_by_the_width() -> None:
    w = passage_window(gate(0, 20.0, 1.0, width=1.0), (5.0, 0.0), None, 2.0, 2.0)
    assert w.lo_y_m == pytest.approx(1.0)
    assert w.hi_y_m == pytest.approx(1.0)
    assert w.passage_w_m[1] == pytest.approx(1.0)


def test_windows_of_a_slalom_alternate() -> None:
    gates = [gate(i, 22.0 + 15.0 * i, (1.8 if i % 2 == 0 else -1.8)) for i in range(5)]
    ws = passage_windows(gates, (5.0, 0.0), PM, WM, 4)
    assert [w.turning_pole for w in ws] == [PoleSide.RIGHT, PoleSide.LEFT, PoleSide.RIGHT, PoleSide.LEFT]
    for w, g in zip(ws, gates):
        # every passage point lies inside its gate, PM from the turning pole, and inside its window
        left, right = g.center_w_m[1] + 2.0, g.center_w_m[1] - 2.0
        assert right < w.passage_w_m[1] < left
        assert min(abs(w.passage_w_m[1] - left), abs(w.passage_w_m[1] - right)) == pytest.approx(PM)
        assert w.lo_y_m <= w.passage_w_m[1] <= w.hi_y_m


def test_the_gate_expected_next_alternates_one_spacing_on() -> None:
    gates = [gate(3, 40.0, -1.5), gate(4, 55.0, 1.7)]
    nxt = expected_gate(gates, (25.0, 1.9), (5.0, 0.0), min_spacing_m=2.0)
    assert nxt is not None
    assert nxt.gate_id == EXPECTED_GATE_ID
    assert nxt.center_w_m == pytest.approx((70.0, -1.5))  # 55 + (55 - 40), at the y of the gate before
    assert nxt.width_m == pytest.approx(4.0)
    # one gate in view: the gate passed before it sets the spacing and the side
    after = expected_gate([gate(4, 55.0, 1.7)], (40.0, -1.5), (5.0, 0.0), 2.0)
    assert after is not None and after.center_w_m == pytest.approx((70.0, -1.5))
    # the first gate: mirrored about the start's y, one start-to-gate distance on
    first = expected_gate([gate(0, 22.0, 1.8)], None, (5.0, 0.2), 2.0)
    assert first is not None and first.center_w_m == pytest.approx((39.0, -1.4))
    # nothing before the gate, or a neighbour closer along W x than the least spacing: nothing is expected
    assert expected_gate([gate(0, 22.0, 1.8)], None, None, 2.0) is None
    assert expected_gate([gate(0, 22.0, 1.8)], (21.0, 0.0), None, 2.0) is None
    assert expected_gate([], (5.0, 0.0), None, 2.0) is None


def test_the_expected_window_follows_the_seen_ones_and_changes_none_of_them() -> None:
    gates = [gate(i, 22.0 + 15.0 * i, (1.8 if i % 2 == 0 else -1.8)) for i in range(2)]
    nxt = expected_gate(gates, None, (5.0, 0.0), 2.0)
    plain = passage_windows(gates, (5.0, 0.0), PM, WM, 2)
    with_next = passage_windows(gates, (5.0, 0.0), PM, WM, 2, nxt)
    assert with_next[:2] == plain  # the last seen gate's neighbour line keeps its side
    assert len(with_next) == 3 and with_next[2].expected and not any(w.expected for w in plain)
    assert with_next[2].turning_pole is PoleSide.RIGHT  # expected on the left (y = 1.8): turned around its right pole
    # more gates known than planned through: the next one is known, nothing is expected
    three = [*gates, gate(2, 52.0, 1.8)]
    assert not any(w.expected for w in passage_windows(three, (5.0, 0.0), PM, WM, 2, nxt))
