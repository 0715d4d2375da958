"""Speed-aware planning (planning/planner.py with ``planner.speed``): the speed predicted along the line from the
course's terrain, the gates' windows for the speed to come, and the snow's grip in the lateral bound."""

from __future__ import annotations

import math

import numpy as np
import pytest
from planning_loop import COV0

from autoski.config import Config, replace_path
from autoski.foundation.physics import GRAVITY_MPS2
from autoski.foundation.records import snow_preset
from perception.messages import GateColor, GateTrack, PerceptionMode, PoleSide, Pose2D, TrackList, TrackStatus
from planning import Planner, PlannerInput, PlannerOutput
from planning.limits import lateral_accel_bound_mps2, ski_kappa_max_1pm
from planning.speed import SpeedModel, line_speeds
from planning.terrain import TerrainField, TerrainGrid

CFG = Config()
PC = CFG.planner
DT = 0.01


def plane(angle_deg: float) -> TerrainGrid:
    xs = np.arange(-10.0, 200.0, 1.0)
    ys = np.arange(-20.0, 21.0, 1.0)
    return TerrainGrid(xs_m=xs, ys_m=ys, heights_m=-np.tan(math.radians(angle_deg)) * xs[:, None] + 0.0 * ys)


def planner(config: Config, terrain: TerrainGrid | None) -> Planner:
    return Planner(planner=config.planner, robot=config.robot, ski=config.ski, snow=config.snow, air=config.air,
                   max_edging_rad=math.radians(config.controller.max_edging_deg), dt_s=DT, terrain=terrain)


def slalom(t: float) -> TrackList:
    gates = tuple(GateTrack(i, GateColor.RED if i % 2 else GateColor.BLUE, TrackStatus.CONFIRMED, (x, y), 4.0, COV0,
                            10, 0, 0.0, t)
                  for i, (x, y) in enumerate([(20.0, 2.0), (34.0, -2.0), (48.0, 2.0)]))
    return TrackList(t, PerceptionMode.ORACLE, gates, ())


def first_step(p: Planner, speed_mps: float) -> PlannerOutput:
    return p.step(PlannerInput(0.0, Pose2D(5.0, 0.0, 0.0), speed_mps, slalom(0.0)))


def margin_m(out: PlannerOutput, k: int) -> float:
    """How far inside the turning pole passage k's window starts."""
    ps = out.passages[k]
    lo, hi = ps.window_y_m
    return lo - ps.pole_w_m[1] if ps.turning_pole is PoleSide.RIGHT else ps.pole_w_m[1] - hi


def test_the_speed_is_predicted_along_the_line_with_the_terrains_slope() -> None:
    p = planner(CFG, plane(14.0))
    first_step(p, 8.0)
    profile = p.speed_profile
    assert profile is not None
    xs, vs = profile
    assert xs[0] == pytest.approx(p.plan.x0_m + p.plan.step_m, abs=0.6)  # from the predicted pose
    assert vs[0] == pytest.approx(8.0)
    assert vs[-1] > vs[0] + 3.0  # 14 deg: the skier gathers speed toward the gates
    # the first replan has no line yet: straight on from the pose, the simulator's equation along it
    model = SpeedModel.from_config(robot=CFG.robot, snow=CFG.snow, air=CFG.air)
    expected = line_speeds(TerrainField(plane(14.0)), model, xs, np.zeros_like(xs), 0.0, 8.0)
    np.testing.assert_allclose(vs, expected, rtol=1e-9)
    # the next replan predicts along the line planned (it swings through the gates: slower than straight)
    for k in range(1, 12):
        p.step(PlannerInput(k * DT, Pose2D(5.0 + 8.0 * k * DT, 0.0, 0.0), 8.0, slalom(k * DT)))
    assert p.speed_profile is not None and p.speed_profile[0][0] > xs[0]
    plan = p.plan
    assert plan is not None
    x2, v2 = p.speed_profile
    node_x = plan.x0_m + plan.step_m * np.arange(len(plan.y_m))
    y2 = np.interp(x2, node_x, plan.y_m)
    assert float(np.max(np.abs(y2))) > 1.0
    assert float(v2[-1]) < float(np.interp(x2[-1], xs, vs))


def test_without_a_terrain_or_with_prediction_off_no_speed_is_predicted() -> None:
    for p in (planner(CFG, None), planner(replace_path(CFG, "planner.speed.predict", False), plane(14.0))):
        out = first_step(p, 8.0)
        assert p.speed_profile is None
        assert [margin_m(out, k) for k in range(len(out.passages))] == pytest.approx([PC.window_margin_m] * 2)


def test_gates_reached_fast_get_the_straightest_line_through_their_windows() -> None:
    k_ski = ski_kappa_max_1pm(robot=CFG.robot, ski=CFG.ski, snow=CFG.snow,
                              max_edging_rad=math.radians(CFG.controller.max_edging_deg))
    vs_ = PC.speed.straight_speed_factor * math.sqrt(PC.max_lateral_accel_mps2 / k_ski)
    assert vs_ == pytest.approx(4.24, abs=0.02)  # the stability bound takes over from the ski's there
    slow = planner(CFG, plane(1.0))
    out = first_step(slow, 2.0)
    assert slow.speed_profile is not None and float(np.max(slow.speed_profile[1])) < vs_
    assert [margin_m(out, k) for k in range(2)] == pytest.approx([PC.window_margin_m] * 2)
    fast = planner(CFG, plane(16.0))
    out = first_step(fast, 12.0)
    assert fast.speed_profile is not None
    px, pv = fast.speed_profile
    for k, x_gate in enumerate((20.0, 34.0)):
        v = float(np.interp(x_gate, px, pv))
        assert v > vs_
        expected = PC.min_window_margin_m + (PC.window_margin_m - PC.min_window_margin_m) * (vs_ / v) ** 2
        assert margin_m(out, k) == pytest.approx(expected, rel=1e-6)
        assert margin_m(out, k) < PC.window_margin_m
    # the faster the skier reaches the gate, the nearer its pole the line may cross
    assert margin_m(out, 1) < margin_m(out, 0)


def test_the_lateral_bound_never_asks_the_edges_for_more_than_the_snow_holds() -> None:
    m = PC.speed.grip_margin
    for name in ("packed", "hard-pack", "slush"):
        assert lateral_accel_bound_mps2(PC, snow_preset(name)) == PC.max_lateral_accel_mps2
    ice = snow_preset("ice")
    assert lateral_accel_bound_mps2(PC, ice) == pytest.approx(min(PC.max_lateral_accel_mps2,
                                                                  (1 - m) * ice.edge_grip * GRAVITY_MPS2))
    slippery = replace_path(CFG, "snow.edge_grip", 0.2)
    bound = lateral_accel_bound_mps2(slippery.planner, slippery.snow)
    assert bound == pytest.approx((1 - m) * 0.2 * GRAVITY_MPS2)
    out = first_step(planner(slippery, None), 8.0)
    assert out.limits.lateral_accel_max_mps2 == pytest.approx(bound)
    assert out.limits.kappa_max_1pm == pytest.approx(bound / 64.0)
