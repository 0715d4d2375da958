"""Passage points: on which side of which pole the line crosses a gate (DESIGN.md section 5, "Planner").

A slalom gate is two poles on a line along W y. The skier turns around one of them, the turning pole: the
one nearer the line joining the neighbouring gates (or, at the first and last gate, nearer the one
neighbour there is: the start position before the first gate, the previous gate after the last). The
passage point lies ``margin`` inside the turning pole on the gate line; the line may cross anywhere in the
window from the passage point to ``margin`` inside the other pole. Pure geometry, no state.

Past the last gate in view a slalom goes on across the fall line: ``expected_gate`` places the next gate
one gate spacing further, at the y of the gate before the last (gates alternate sides; before the first
gate, mirrored about the start). Its window is marked ``expected``: the line planner pulls the line toward
its passage point with a small weight and bounds nothing there (a line that heads for where the next gate
will be passes an obstacle on the side toward it, before that gate is seen).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from perception.messages import PoleSide, Vec2

EXPECTED_GATE_ID = -2  # the id of ``expected_gate``'s gate (tracked gates have ids >= 0)


@dataclass(frozen=True)
class GateGeometry:
    """A gate in W: centre and pole-to-pole width (poles at (x, y +- width / 2))."""

    gate_id: int
    center_w_m: Vec2
    width_m: float


@dataclass(frozen=True)
class PassageWindow:
    """The crossing allowed at one gate: turning pole, passage point and the window of y on the gate line."""

    gate_id: int
    x_m: float
    turning_pole: PoleSide
    pole_w_m: Vec2
    passage_w_m: Vec2
    lo_y_m: float
    hi_y_m: float
    expected: bool = False  # an expected gate (``expected_gate``), not a seen one: a pull, no bound
    weight: float = 1.0  # the passage point's pull relative to ``planner.passage_weight_1pm3`` (speed-aware planning)

    @property
    def margin_m(self) -> float:
        """How far inside the turning pole the window starts."""
        return self.lo_y_m - self.pole_w_m[1] if self.turning_pole is PoleSide.RIGHT else self.pole_w_m[1] - self.hi_y_m

    def widened(self, margin_m: float) -> PassageWindow:
        """The window ``margin_m`` (no more than today's margin) inside either pole."""
        d = max(self.margin_m - margin_m, 0.0)
        return replace(self, lo_y_m=self.lo_y_m - d, hi_y_m=self.hi_y_m + d)


def reference_y_m(x_m: float, previous_w_m: Vec2 | None, next_w_m: Vec2 | None) -> float | None:
    """y at ``x_m`` of the line joining the neighbours (the one neighbour's y if only one is known)."""
    if previous_w_m is not None and next_w_m is not None:
        dx = next_w_m[0] - previous_w_m[0]
        if abs(dx) < 1e-9:
            return 0.5 * (previous_w_m[1] + next_w_m[1])
        u = (x_m - previous_w_m[0]) / dx
        return previous_w_m[1] + u * (next_w_m[1] - previous_w_m[1])
    if previous_w_m is not None:
        return previous_w_m[1]
    if next_w_m is not None:
        return next_w_m[1]
    return None


def passage_window(gate: GateGeometry, previous_w_m: Vec2 | None, next_w_m: Vec2 | None,
                   passage_margin_m: float, window_margin_m: float) -> PassageWindow:
    """The turning pole of ``gate`` (given its neighbours' centres), its passage point and crossing window.

    The passage point lies ``passage_margin_m`` inside the turning pole, the window spans from
    ``window_margin_m`` inside the turning pole to as far inside the other pole (the passage point is kept
    inside the window). With no neighbour at all the pole nearer y = 0 (the course axis) turns. Margins
    are capped at half the width (the window then shrinks to the gate's centre).
    """
    gx, gy = gate.center_w_m
    half = 0.5 * gate.width_m
    ref = reference_y_m(gx, previous_w_m, next_w_m)
    if ref is None:
        ref = 0.0
    wm = min(window_margin_m, half)
    pm = min(max(passage_margin_m, wm), gate.width_m - wm)
    if gy >= ref:  # the gate lies left of its neighbours' line: the right pole (lower y) is the nearer one
        pole = (gx, gy - half)
        lo, hi = pole[1] + wm, gy + half - wm
        side = PoleSide.RIGHT
        point = (gx, pole[1] + pm)
    else:
        pole = (gx, gy + half)
        lo, hi = gy - half + wm, pole[1] - wm
        side = PoleSide.LEFT
        point = (gx, pole[1] - pm)
    return PassageWindow(gate.gate_id, gx, side, pole, point, lo, hi)


def expected_gate(gates: list[GateGeometry], previous_gate_w_m: Vec2 | None, start_w_m: Vec2 | None,
                  min_spacing_m: float) -> GateGeometry | None:
    """The gate after the last of ``gates`` (in course order), as wide as the last, one spacing (along W x)
    past it: at the y of the gate before it (the one before in ``gates``, else ``previous_gate_w_m``, the last
    gate passed), or, with no gate before it, mirrored about the start's y (gates alternate about the
    course axis). None without that neighbour at least ``min_spacing_m`` before the last along W x."""
    if not gates:
        return None
    last = gates[-1].center_w_m
    before = gates[-2].center_w_m if len(gates) >= 2 else previous_gate_w_m
    if before is not None:
        y = before[1]
    elif start_w_m is not None:
        before = start_w_m
        y = 2.0 * start_w_m[1] - last[1]
    else:
        return None
    if last[0] - before[0] < min_spacing_m:
        return None
    return GateGeometry(EXPECTED_GATE_ID, (2.0 * last[0] - before[0], y), gates[-1].width_m)


def passage_windows(gates: list[GateGeometry], previous_w_m: Vec2 | None, passage_margin_m: float,
                    window_margin_m: float, count: int, expected: GateGeometry | None = None) -> list[PassageWindow]:
    """Windows of the first ``count`` of ``gates`` (in course order), each from its neighbours; then, if given and
    ``gates`` has no more than ``count``, the window of the ``expected`` gate (marked ``expected``)."""
    out: list[PassageWindow] = []
    prev = previous_w_m
    shown = gates[:count]
    follow = expected if expected is not None and len(gates) <= count else None
    for i, gate in enumerate(shown):
        nxt = gates[i + 1].center_w_m if i + 1 < len(gates) else (follow.center_w_m if follow else None)
        out.append(passage_window(gate, prev, nxt, passage_margin_m, window_margin_m))
        prev = gate.center_w_m
    if follow is not None:
        out.append(replace(passage_window(follow, prev, None, passage_margin_m, window_margin_m), expected=True))
    return out
