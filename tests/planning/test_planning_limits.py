"""The curvature command's limits (planning/limits.py, planning/smoothing.py) at every tick.

The ski bound is recomputed here from Howe's formula, paper eq. (2), with the numbers of DESIGN.md section 4;
the other limits are the config's. The long random input sequences are seeded (hypothesis draws the seeds):
poses that wander and jump, speeds whose rate stays within 2 m/s^2 plus white noise, gates and obstacles
appearing and vanishing at the camera rate, now and then an invalid input.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import ruckig
from hypothesis import given, settings
from hypothesis import strategies as st
from planning_loop import COV0

from autoski.autonomy import build_planner
from autoski.config import Config
from perception.messages import (
    GateColor,
    GateTrack,
    ObstacleEstimate,
    ObstacleKind,
    PerceptionMode,
    Pose2D,
    TrackList,
    TrackStatus,
)
from planning import LimitCheck, PlannerInput, PlannerOutput, PlannerStatus
from planning.limits import CurvatureBounds, ski_kappa_max_1pm

CFG = Config()
SM = CFG.planner.smoothing
A_LAT = CFG.planner.max_lateral_accel_mps2
DT = 0.01
TOL = 1e-9
MAX_EDGING_RAD = math.radians(CFG.controller.max_edging_deg)  # the controller's, handed to the planner
SKI_KAPPA_MAX = ski_kappa_max_1pm(robot=CFG.robot, ski=CFG.ski, snow=CFG.snow, max_edging_rad=MAX_EDGING_RAD)
BOUNDS = CurvatureBounds.from_config(CFG.planner, robot=CFG.robot, ski=CFG.ski, snow=CFG.snow,
                                     max_edging_rad=MAX_EDGING_RAD)


def howe_kappa_by_hand(theta_deg: float, load_n: float, stiffness_npm: float) -> float:
    L, ws, ww, wt = 1.00, 0.100, 0.067, 0.090
    d = load_n / stiffness_npm
    th = math.radians(theta_deg)
    return 8.0 * ((ws + wt - 2.0 * ww) / (4.0 * math.cos(th)) + d * math.sin(th)) / L**2


def test_ski_bound_is_howe_at_maximum_edging() -> None:
    # one ski carries half of 18 kg: 88.3 N; d = 88.3 / 25000 = 3.5 mm; 35 deg of edging: R = 6.54 m
    expected = howe_kappa_by_hand(35.0, 0.5 * 18.0 * 9.81, 25000.0)
    got = SKI_KAPPA_MAX
    assert got == pytest.approx(expected, rel=1e-12)
    assert 1.0 / expected == pytest.approx(6.54, abs=0.01)


@pytest.mark.parametrize(("v", "kappa"),
                         [(0.0, None), (3.0, None), (4.0, None), (5.0, 2.75 / 25.0), (6.0, 2.75 / 36.0)])
def test_bound_in_force(v: float, kappa: float | None) -> None:
    # the ski bound (1/6.54 m) holds up to v = sqrt(2.75 * 6.54) = 4.24 m/s, then 2.75 / v^2 (the default bound
    # on v^2 kappa is 2.75 m/s^2)
    assert A_LAT == 2.75
    lim = BOUNDS.at_speed(v)
    k_ski = howe_kappa_by_hand(35.0, 88.29, 25000.0)
    assert lim.kappa_max_1pm == pytest.approx(kappa if kappa is not None else k_ski, rel=1e-12)
    vb = v + SM.speed_margin_mps
    assert lim.target_bound_1pm == pytest.approx((1.0 - SM.bound_shrink) * min(k_ski, 2.75 / vb**2), rel=1e-12)
    assert lim.target_bound_1pm < lim.kappa_max_1pm
    assert (lim.rate_max_1pmps, lim.accel_max_1pmps2, lim.jerk_max_1pmps3) == (
        SM.max_rate_1pmps, SM.max_accel_1pmps2, SM.max_jerk_1pmps3)


def random_inputs(seed: int, ticks: int) -> list[PlannerInput]:
    rng = np.random.default_rng(seed)
    x, y, psi, v = 5.0, 0.0, 0.0, float(rng.uniform(1.0, 7.0))
    gates = [(20.0 + 15.0 * i + rng.uniform(-2, 2), (1.0 if i % 2 else -1.0) * rng.uniform(0.5, 3.0))
             for i in range(40)]
    obstacles = [(30.0 + 20.0 * k + rng.uniform(-5, 5), rng.uniform(-2, 2), rng.uniform(0.3, 0.6)) for k in range(30)]
    out: list[PlannerInput] = []
    tracks = TrackList(0.0, PerceptionMode.ORACLE, ())
    for k in range(ticks):
        t = k * DT
        v = float(np.clip(v + rng.uniform(-2.0, 2.0) * DT, 0.0, 9.0))  # |dv/dt| <= 2 m/s^2
        v_meas = max(0.0, v + float(rng.normal(0.0, 0.03)))
        psi += float(rng.normal(0.0, 0.01))
        x += v * DT * math.cos(psi)
        y += v * DT * math.sin(psi)
        if rng.random() < 0.002:  # an odometry jump
            y += float(rng.normal(0.0, 1.5))
            psi = float(rng.uniform(-0.6, 0.6))
        if k % 10 == 0:
            shown = [i for i, (gx, _) in enumerate(gates) if x - 5.0 < gx < x + 25.0 and rng.random() < 0.85]
            gts = tuple(GateTrack(i, GateColor.RED, TrackStatus.CONFIRMED,
                                  (gates[i][0], gates[i][1] + rng.normal(0, 0.1)), 4.0, COV0, 5, 0, 0.0, t)
                        for i in shown)
            obs = tuple(ObstacleEstimate(j, ObstacleKind.ROCK, (ox, oy), r, 5, t)
                        for j, (ox, oy, r) in enumerate(obstacles) if x < ox < x + 25.0 and rng.random() < 0.9)
            tracks = TrackList(t, PerceptionMode.ORACLE, gts if rng.random() > 0.05 else (), obs)
        pose = Pose2D(x, y, psi)
        if rng.random() < 0.002:
            pose = Pose2D(math.nan, y, psi)
        out.append(PlannerInput(t, pose, v_meas if rng.random() > 0.002 else math.inf, tracks))
    return out


def check_limits(outs: list[PlannerOutput], inputs: list[PlannerInput]) -> None:
    k_ski = SKI_KAPPA_MAX
    prev: PlannerOutput | None = None
    for o, inp in zip(outs, inputs):
        assert o.status is not PlannerStatus.SMOOTHER_ERROR, o.ruckig_result
        assert abs(o.kappa_cmd_1pm) <= k_ski * (1 + TOL)
        v = inp.speed_mps if math.isfinite(inp.speed_mps) else o.limits.speed_for_bound_mps - SM.speed_margin_mps
        assert v * v * abs(o.kappa_cmd_1pm) <= A_LAT * (1 + TOL)
        assert o.limit_check is LimitCheck.WITHIN_LIMITS
        assert abs(o.kappa_target_1pm) <= o.limits.target_bound_1pm * (1 + TOL)
        assert abs(o.kappa_rate_1pmps) <= SM.max_rate_1pmps * (1 + TOL)
        assert abs(o.kappa_accel_1pmps2) <= SM.max_accel_1pmps2 * (1 + TOL)
        assert abs(o.kappa_jerk_1pmps3) <= SM.max_jerk_1pmps3 * (1 + TOL)
        if prev is not None:  # the sampled trajectory itself, by finite differences
            assert abs(o.kappa_cmd_1pm - prev.kappa_cmd_1pm) / DT <= SM.max_rate_1pmps * (1 + 1e-6)
            assert abs(o.kappa_rate_1pmps - prev.kappa_rate_1pmps) / DT <= SM.max_accel_1pmps2 * (1 + 1e-6)
            assert abs(o.kappa_accel_1pmps2 - prev.kappa_accel_1pmps2) / DT <= SM.max_jerk_1pmps3 * (1 + 1e-6)
        prev = o


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_every_limit_holds_at_every_tick(seed: int) -> None:
    inputs = random_inputs(seed, 1500)
    planner = build_planner(CFG, DT)
    outs = [planner.step(inp) for inp in inputs]
    check_limits(outs, inputs)
    statuses = {o.status for o in outs}
    assert PlannerStatus.INVALID_INPUT in statuses or not any(
        not (math.isfinite(i.odometry_w.x_m) and math.isfinite(i.speed_mps)) for i in inputs)


def test_every_limit_holds_over_two_minutes() -> None:
    inputs = random_inputs(20240601, 12000)
    planner = build_planner(CFG, DT)
    check_limits([planner.step(inp) for inp in inputs], inputs)


def test_a_speed_jump_is_flagged_and_braked_within_the_smoothing_limits() -> None:
    planner = build_planner(CFG, DT)
    empty = TrackList(0.0, PerceptionMode.ORACLE, ())
    # hold a left turn at 3 m/s with no gate: heading far right of the course makes the law turn left
    outs = [planner.step(PlannerInput(k * DT, Pose2D(0.0, 0.0, -1.2), 3.0, empty)) for k in range(300)]
    kappa0 = outs[-1].kappa_cmd_1pm
    assert kappa0 == pytest.approx(outs[-1].limits.target_bound_1pm, rel=1e-6)
    # the speed jumps to 7 m/s: the bound drops to 2.5 / 49 at once, the command cannot follow in one tick
    jump = [planner.step(PlannerInput(3.0 + k * DT, Pose2D(0.0, 0.0, -1.2), 7.0, empty)) for k in range(200)]
    assert jump[0].limit_check is LimitCheck.ABOVE_CURVATURE_BOUND
    back = next(k for k, o in enumerate(jump) if o.limit_check is LimitCheck.WITHIN_LIMITS)
    # no faster than the rate limit allows: (kappa0 - 2.5 / 49) / rate_max
    assert back * DT >= (kappa0 - 2.5 / 49.0) / SM.max_rate_1pmps - DT
    assert all(o.limit_check is LimitCheck.WITHIN_LIMITS for o in jump[back:])
    check_rates = [*outs[-1:], *jump]
    for a, b in itertools.pairwise(check_rates):
        assert abs(b.kappa_cmd_1pm - a.kappa_cmd_1pm) / DT <= SM.max_rate_1pmps * (1 + 1e-6)
        assert abs(b.kappa_rate_1pmps - a.kappa_rate_1pmps) / DT <= SM.max_accel_1pmps2 * (1 + 1e-6)


def test_invalid_input_brakes_to_zero_within_the_limits() -> None:
    planner = build_planner(CFG, DT)
    empty = TrackList(0.0, PerceptionMode.ORACLE, ())
    for k in range(200):
        planner.step(PlannerInput(k * DT, Pose2D(0.0, 0.0, -1.2), 3.0, empty))
    outs = [planner.step(PlannerInput(2.0 + k * DT, Pose2D(math.nan, 0.0, 0.0), 3.0, empty)) for k in range(300)]
    assert all(o.status is PlannerStatus.INVALID_INPUT for o in outs)
    assert math.isnan(outs[0].obstacle_clearance_m)
    assert outs[-1].kappa_cmd_1pm == pytest.approx(0.0, abs=1e-12)
    for a, b in itertools.pairwise(outs):
        assert abs(b.kappa_cmd_1pm - a.kappa_cmd_1pm) / DT <= SM.max_rate_1pmps * (1 + 1e-6)


def test_a_ruckig_error_is_reported_not_hidden(monkeypatch: pytest.MonkeyPatch) -> None:
    planner = build_planner(CFG, DT)
    empty = TrackList(0.0, PerceptionMode.ORACLE, ())
    for k in range(100):
        last = planner.step(PlannerInput(k * DT, Pose2D(0.0, 0.0, -1.2), 3.0, empty))

    def fail(*_: object) -> ruckig.Result:
        return ruckig.Result.ErrorExecutionTimeCalculation

    monkeypatch.setattr(planner._smoother, "_otg", type("Broken", (), {"update": staticmethod(fail)})())
    out = planner.step(PlannerInput(1.0, Pose2D(0.0, 0.0, -1.2), 3.0, empty))
    assert out.status is PlannerStatus.SMOOTHER_ERROR
    assert out.ruckig_result == "ErrorExecutionTimeCalculation"
    assert out.kappa_cmd_1pm == last.kappa_cmd_1pm  # held
    assert out.kappa_rate_1pmps == 0.0
