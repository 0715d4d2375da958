"""Planner behaviour (planning/planner.py): statuses, memory of gates and obstacles, passages, determinism.

Inputs come from the kinematic loop of planning_loop.py (unicycle, curvature lag 0.3 s) or are built by hand.
"""

from __future__ import annotations

import itertools
import math

import pytest
from planning_loop import COV0, run_course

from autoski.autonomy import build_planner
from autoski.config import Config
from perception.messages import (
    GateColor,
    GateTrack,
    ObstacleEstimate,
    PerceptionMode,
    PoleSide,
    Pose2D,
    TrackList,
    TrackStatus,
)
from planning import NO_GATE_ID, PlannerInput, PlannerOutput, PlannerStatus
from sim.course import Course, Obstacle, Start, generate_course

CFG = Config()
SM = CFG.planner.smoothing
DT = 0.01


def track(i: int, x: float, y: float, t: float, status: TrackStatus = TrackStatus.CONFIRMED) -> GateTrack:
    return GateTrack(i, GateColor.RED, status, (x, y), 4.0, COV0, 10, 0, 0.0, t)


def tracks(t: float, *gates: GateTrack, obstacles: tuple[ObstacleEstimate, ...] = ()) -> TrackList:
    return TrackList(t, PerceptionMode.ORACLE, tuple(gates), obstacles)


def test_no_gate_in_view_returns_to_the_course_heading_and_zero_curvature() -> None:
    course = Course(start=Start(x_m=5.0, y_m=0.0, heading_deg=25.0, speed_mps=2.0), gates=(), finish_x_m=120.0)
    rec: list[tuple[PlannerInput, PlannerOutput]] = []
    run_course(course, record=rec, max_time_s=20.0)
    outs = [o for _, o in rec]
    assert {o.status for o in outs} == {PlannerStatus.NO_GATE_VISIBLE}
    assert all(o.target_gate_id == NO_GATE_ID and o.passages == () for o in outs)
    # the law turns right (heading 25 deg left of the fall line), then settles
    assert min(o.kappa_cmd_1pm for o in outs) < -0.02
    final = [(i, o) for i, o in rec if i.t_s > 12.0]
    assert all(abs(o.kappa_cmd_1pm) < 1e-3 for _, o in final)
    assert all(abs(i.odometry_w.heading_rad) < math.radians(0.5) for i, _ in final)
    for (_, a), (_, b) in itertools.pairwise(rec):
        assert abs(b.kappa_cmd_1pm - a.kappa_cmd_1pm) / DT <= SM.max_rate_1pmps * (1 + 1e-6)


def test_curvature_goes_to_zero_no_faster_than_the_rate_limit() -> None:
    planner = build_planner(CFG, DT)
    empty = tracks(0.0)
    for k in range(300):  # heading 69 deg right of the course: the command saturates at the bound (left turn)
        last = planner.step(PlannerInput(k * DT, Pose2D(0.0, 0.0, -1.2), 3.0, empty))
    kappa0 = last.kappa_cmd_1pm
    assert kappa0 == pytest.approx(last.limits.target_bound_1pm, rel=1e-6)
    outs = [planner.step(PlannerInput(3.0 + k * DT, Pose2D(0.0, 0.0, 0.0), 3.0, empty)) for k in range(300)]
    assert all(o.status is PlannerStatus.NO_GATE_VISIBLE for o in outs)
    t_cross = next(k for k, o in enumerate(outs) if o.kappa_cmd_1pm <= 0.0) * DT
    # down from the bound no faster than the rate limit allows, at most that plus the acceleration ramps
    t_min = kappa0 / SM.max_rate_1pmps
    assert t_min - DT <= t_cross <= t_min + 2.0 * SM.max_rate_1pmps / SM.max_accel_1pmps2 + 0.1
    # the lag model still sees the skis carving the old curvature, so the law briefly counter-steers (the
    # pose is frozen here), then the command decays to 0
    assert all(abs(o.kappa_cmd_1pm) < 1e-3 for o in outs[200:])
    assert abs(outs[-1].kappa_cmd_1pm) < 2e-5
    for a, b in itertools.pairwise(outs):
        assert abs(b.kappa_cmd_1pm - a.kappa_cmd_1pm) / DT <= SM.max_rate_1pmps * (1 + 1e-6)


def test_finished_after_the_last_gate_and_the_timeout() -> None:
    course = generate_course(3)
    rec: list[tuple[PlannerInput, PlannerOutput]] = []
    res = run_course(course, record=rec)
    assert res.gates_passed == len(course.gates)
    last_gate_x = course.gates[-1].x_m
    t_last = next(i.t_s for i, _ in rec if i.odometry_w.x_m >= last_gate_x)
    after = [(i.t_s - t_last, o.status) for i, o in rec if i.t_s > t_last + 0.05]
    timeout = CFG.planner.finish_timeout_s
    assert all(s is PlannerStatus.NO_GATE_VISIBLE for dt, s in after if dt < timeout - 0.02)
    assert all(s is PlannerStatus.FINISHED for dt, s in after if dt > timeout + 0.02)
    assert rec[-1][1].gates_passed == len(course.gates)


def test_targets_and_passages_follow_the_course() -> None:
    course = generate_course(5)
    rec: list[tuple[PlannerInput, PlannerOutput]] = []
    run_course(course, record=rec)
    for i, o in rec:
        if o.status is not PlannerStatus.TRACKING_GATE:
            continue
        x = i.odometry_w.x_m
        ahead = [k for k, g in enumerate(course.gates) if g.x_m > x]
        assert o.target_gate_id == ahead[0]  # the next gate, also once it has left the field of view
        for p in o.passages:
            g = course.gates[p.gate_id]
            # the turning pole is the one nearer the axis (neighbours alternate), the crossing is inside
            assert p.turning_pole is (PoleSide.RIGHT if g.y_m > 0 else PoleSide.LEFT)
            assert abs(p.pole_w_m[1]) < abs(g.y_m)
            lo, hi = p.window_y_m
            assert g.y_m - 2.0 < lo <= p.crossing_w_m[1] <= hi < g.y_m + 2.0


def test_gate_left_the_view_is_remembered() -> None:
    planner = build_planner(CFG, DT)
    g = track(3, 20.0, 1.5, 0.0)
    out = planner.step(PlannerInput(0.0, Pose2D(5.0, 0.0, 0.0), 3.0, tracks(0.0, g)))
    assert out.target_gate_id == 3 and out.status is PlannerStatus.TRACKING_GATE
    # the gate is no longer reported (out of the field of view): still the target until passed
    out = planner.step(PlannerInput(1.0, Pose2D(17.0, 0.5, 0.0), 3.0, tracks(1.0)))
    assert out.target_gate_id == 3
    out = planner.step(PlannerInput(2.0, Pose2D(20.5, 0.6, 0.0), 3.0, tracks(2.0)))
    assert out.status is PlannerStatus.NO_GATE_VISIBLE and out.gates_passed == 1
    # a gate ahead not seen for longer than the memory is dropped (a false track)
    planner.reset()
    planner.step(PlannerInput(0.0, Pose2D(5.0, 0.0, 0.0), 3.0, tracks(0.0, g)))
    out = planner.step(PlannerInput(CFG.planner.gate_memory_s + 0.1, Pose2D(6.0, 0.0, 0.0), 3.0, tracks(5.0)))
    assert out.status is PlannerStatus.NO_GATE_VISIBLE and out.gates_passed == 0


def test_tentative_tracks_are_ignored_and_duplicates_merged() -> None:
    planner = build_planner(CFG, DT)
    out = planner.step(PlannerInput(0.0, Pose2D(5.0, 0.0, 0.0), 3.0,
                                    tracks(0.0, track(1, 20.0, 1.5, 0.0, TrackStatus.TENTATIVE))))
    assert out.status is PlannerStatus.NO_GATE_VISIBLE
    a, b = track(1, 20.0, 1.5, 0.0), track(2, 20.6, 1.6, 0.0)
    out = planner.step(PlannerInput(0.1, Pose2D(5.3, 0.0, 0.0), 3.0, tracks(0.1, a, b, track(3, 35.0, -1.5, 0.0))))
    assert [p.gate_id for p in out.passages] == [1, 3]


def test_obstacle_on_the_line_is_avoided_then_tracking_resumes() -> None:
    base = generate_course(6)
    clear = run_course(base)
    assert clear.gates_passed == len(base.gates)
    g1, g2 = base.gates[1], base.gates[2]
    ox = 0.5 * (g1.x_m + g2.x_m)
    course = Course(slope=base.slope, start=base.start, gates=base.gates, finish_x_m=base.finish_x_m,
                    obstacles=(Obstacle(x_m=ox, y_m=0.0, radius_m=0.5),))
    rec: list[tuple[PlannerInput, PlannerOutput]] = []
    res = run_course(course, record=rec)
    assert res.gates_passed == len(course.gates) and res.collisions == 0
    statuses = [(i.odometry_w.x_m, o.status) for i, o in rec]
    avoiding = [x for x, s in statuses if s is PlannerStatus.AVOIDING_OBSTACLE]
    assert avoiding and min(avoiding) < ox - 10.0 and max(avoiding) < ox + 3.0
    assert all(s is PlannerStatus.TRACKING_GATE for x, s in statuses if ox + 3.0 < x < g2.x_m)
    near = [o for i, o in rec if abs(i.odometry_w.x_m - ox) < 0.1]
    # reported clearance (disc edge minus half-width from the skier's centre) matches the referee's numbers
    assert min(o.obstacle_clearance_m for o in near) >= res.obstacle_margins_m[0] - 0.5
    assert all(o.plan_clearance_m >= CFG.planner.obstacle_margin_m - 1e-6 for i, o in rec
               if o.status is PlannerStatus.AVOIDING_OBSTACLE and i.odometry_w.x_m < ox - 6.0)


def test_same_inputs_give_the_same_outputs_after_reset() -> None:
    course = generate_course(7)
    planner = build_planner(CFG, DT)
    rec: list[tuple[PlannerInput, PlannerOutput]] = []
    run_course(course, planner=planner, record=rec, max_time_s=15.0)
    planner.reset()
    again = [planner.step(i) for i, _ in rec]
    assert again == [o for _, o in rec]
