"""The stability controller on a quasi-static plant: limits, smoothness, the paper's torso result."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from controltools import PlantRun, config_with, run_plant

from autoski.autonomy import build_controller
from autoski.config import Config
from autoski.foundation.physics import carving_curvature
from control import INITIAL_STATE, ControllerInput, ControlStatus

CFG = Config()
SAME_TURNS = {"controller__edging_correction_max_deg": 0.0, "controller__edging_index_floor": -1.0}


def _check_limits(run: PlantRun, cfg: Config) -> None:
    stroke = cfg.robot.leg_stroke_m
    trunk_lim = min(math.radians(cfg.controller.trunk_max_deg), math.radians(cfg.robot.trunk_range_deg))
    leg_speed = min(cfg.controller.leg_speed_mps, cfg.robot.leg_speed_limit_mps)
    trunk_speed = min(cfg.controller.trunk_speed_radps, cfg.robot.trunk_speed_limit_radps)
    q = run.q
    assert np.abs(q[:, :2]).max() <= stroke
    assert np.abs(q[:, 2]).max() <= trunk_lim
    assert np.array_equal(q[:, 0], -q[:, 1])                      # l_left + l_right = 2 leg_length
    rates = np.diff(q, axis=0) / run.dt_s
    assert np.abs(rates[:, :2]).max() <= leg_speed * (1 + 1e-9)
    assert np.abs(rates[:, 2]).max() <= trunk_speed * (1 + 1e-9)
    for out in run.outputs:
        assert abs(out.leg_left_rate_mps) <= leg_speed and abs(out.trunk_rate_radps) <= trunk_speed


@pytest.mark.parametrize("torso", ["locked", "controlled"])
@pytest.mark.parametrize(("speed", "kappa"), [(1.5, 0.14), (3.0, 0.13), (5.0, 0.3)])
def test_targets_within_limits_and_smooth(torso: str, speed: float, kappa: float) -> None:
    cfg = config_with(controller__torso=torso)
    run = run_plant(cfg, speed, kappa, 4.0, 8.0)
    _check_limits(run, cfg)
    if torso == "locked":
        assert all(o.trunk_rad == 0.0 for o in run.outputs)


def test_leg_speed_capped_by_the_robot() -> None:
    cfg = config_with(controller__leg_speed_mps=2.0, controller__leg_accel_mps2=50.0, controller__leg_jerk_mps3=5000.0,
                      controller__trunk_max_deg=80.0)
    run = run_plant(cfg, 3.0, 0.14, 2.0, 4.0)
    _check_limits(run, cfg)
    assert np.abs(np.diff(run.q[:, 1])).max() / run.dt_s == pytest.approx(cfg.robot.leg_speed_limit_mps)


@pytest.mark.parametrize(
    ("speed", "kappa", "period"),
    [(2.0, 0.13, 6.0),    # gravity dominated: the torso leans out of the turn
     (3.0, 0.14, 6.0),
     (5.0, 0.12, 6.0)],   # radial load dominated: the torso leans into the turn
)
def test_controlled_torso_raises_the_minimum_index_on_the_same_turns(speed: float, kappa: float,
                                                                     period: float) -> None:
    """Paper Fig. 11: same turns (no leg correction, no edging cap), locked vs controlled torso; the
    index is recomputed with the Newton-Euler ZMP on the plant's joint trajectories."""
    locked = run_plant(config_with(controller__torso="locked", **SAME_TURNS), speed, kappa, period, 12.0)
    controlled = run_plant(config_with(controller__torso="controlled", **SAME_TURNS), speed, kappa, period, 12.0)
    assert np.array_equal(locked.q[:, :2], controlled.q[:, :2])           # the same turns
    assert np.abs(controlled.q[:, 2]).max() > math.radians(5.0)           # the torso did move
    assert controlled.index.min() > locked.index.min() + 0.05
    # the controller's own estimate agrees with the recomputation on the plant
    est = np.array([o.stability_index for o in controlled.outputs])
    assert est.min() == pytest.approx(controlled.index.min(), abs=0.05)


@pytest.mark.parametrize(
    ("speed", "kappa", "period"),
    [(5.0, 0.12, 6.0),    # Howe turns at speed: the turn's exits and entries lean short of the radial load
     (6.0, 0.07, 8.0)],   # gentle turns at speed: "large radial force ... but the skier is still almost upright"
)
def test_controlled_torso_helps_at_speed_with_default_config(speed: float, kappa: float, period: float) -> None:
    locked = run_plant(config_with(controller__torso="locked"), speed, kappa, period, 12.0)
    controlled = run_plant(config_with(controller__torso="controlled"), speed, kappa, period, 12.0)
    assert np.array_equal(locked.q[:, :2], controlled.q[:, :2])           # the legs' chain ignores the torso mode
    assert controlled.index.min() > locked.index.min() + 0.1


def test_legs_keep_stability_at_low_speed() -> None:
    """At 1.5 m/s a 6.5 m turn needs ~33 deg: statically the robot tips over its inner ski's edge (~30 deg).
    The edging cap and the fuzzy legs take edging off and keep the ZMP between the skis; without them it
    leaves."""
    protected = run_plant(config_with(controller__torso="locked"), 1.5, 0.15, 6.0, 12.0)
    bare = run_plant(config_with(controller__torso="locked", **SAME_TURNS), 1.5, 0.15, 6.0, 12.0)
    assert bare.index.min() < 0.0 < protected.index.min()
    flags = ControlStatus.OK
    for o in protected.outputs:
        flags |= o.status
    assert ControlStatus.EDGING_CAPPED in flags
    ff = max(abs(o.edging_ff_rad) for o in protected.outputs)
    cmd = max(abs(o.edging_cmd_rad) for o in protected.outputs)
    assert math.degrees(ff) > 30.0 and math.degrees(cmd) < 28.0


def test_balanced_edging_in_howe_region_is_mode_independent() -> None:
    """At 5 m/s a 0.12 1/m command (least edging ~11 deg) is carved with the edging that balances it, within the
    10 % curvature band; the inverse region (gentle turns) keeps the least edging."""
    ctl = build_controller(CFG)
    ff, bal, _cap, depth, st = ctl.edging_for_command(0.12, 5.0, 0.0, 9.81)
    assert ControlStatus.EDGING_BALANCED in st and bal > ff > math.radians(5.0)
    k_cmd = carving_curvature(CFG.ski, ff, depth)
    assert k_cmd == pytest.approx(0.12, rel=1e-9)
    assert 1.0 < carving_curvature(CFG.ski, bal, depth) / k_cmd <= 1.1 + 1e-9
    ff2, bal2, _, _, st2 = ctl.edging_for_command(0.08, 5.0, 0.0, 9.81)
    assert bal2 == ff2 < math.radians(5.0) and ControlStatus.EDGING_BALANCED not in st2
    locked = build_controller(config_with(controller__torso="locked"))
    assert locked.edging_for_command(0.12, 5.0, 0.0, 9.81) == ctl.edging_for_command(0.12, 5.0, 0.0, 9.81)


BASE_INPUT = ControllerInput(t_s=0.0, kappa_cmd_1pm=0.1, speed_mps=3.0, kappa_meas_1pm=0.05, leg_left_m=-0.01,
                             leg_right_m=0.01, trunk_rad=0.05, leg_left_rate_mps=0.0, leg_right_rate_mps=0.0,
                             trunk_rate_radps=0.0, edging_rad=math.atan2(0.02, 0.3), phi_rad=0.02)


def _input(t: float, **kw: float) -> ControllerInput:
    return dataclasses.replace(BASE_INPUT, t_s=t, **kw)


def test_advance_is_pure_and_reset_restarts() -> None:
    ctl = build_controller(CFG)
    s1, o1 = ctl.advance(INITIAL_STATE, _input(0.0))
    s2, o2 = ctl.advance(INITIAL_STATE, _input(0.0))
    assert (s1, o1) == (s2, o2)
    a = [ctl.step(_input(0.01 * i)) for i in range(50)]
    ctl.reset()
    b = [ctl.step(_input(0.01 * i)) for i in range(50)]
    assert a == b
    assert ctl.state.started and ctl.state.t_s == pytest.approx(0.49)


def test_status_flags() -> None:
    ctl = build_controller(CFG)
    ctl.step(_input(0.0))
    assert ControlStatus.TIME_STEP_INVALID in ctl.step(_input(0.0)).status        # time did not advance
    assert ControlStatus.EDGING_MISMATCH in ctl.step(_input(0.02, edging_rad=0.3)).status
    assert ControlStatus.EDGING_SATURATED in ctl.step(_input(0.03, kappa_cmd_1pm=0.5)).status
    out = ctl.step(_input(0.04))
    assert ControlStatus.LEGS_RATE_LIMITED in out.status
    assert out.leg_left_m == -out.leg_right_m


def test_deterministic() -> None:
    a = run_plant(CFG, 3.0, 0.13, 4.0, 3.0)
    b = run_plant(CFG, 3.0, 0.13, 4.0, 3.0)
    assert a.outputs == b.outputs


def test_minimax_lean_keeps_every_state_furthest_inside() -> None:
    from control.controller import _minimax_lean

    rng = np.random.default_rng(4)
    for _ in range(200):
        n = int(rng.integers(1, 5))
        es = list(rng.uniform(-1.2, 1.2, n))
        ks = list(rng.uniform(0.3, 0.6, n))
        q = _minimax_lean(es, ks)
        grid = np.linspace(-10.0, 10.0, 20001)
        brute = np.max(np.abs(np.array(es)[:, None] + np.array(ks)[:, None] * grid[None, :]), axis=0).min()
        assert max(abs(e + k * q) for e, k in zip(es, ks)) == pytest.approx(brute, abs=1e-3)
    assert _minimax_lean([0.4], [0.5]) == pytest.approx(-0.8)
    assert _minimax_lean([0.4, -0.4], [0.5, 0.5]) == pytest.approx(0.0)


def test_roll_deficit_is_made_up_by_the_legs() -> None:
    """The snow gives under the more loaded ski: the base rolls 1 deg short of the leg kinematics. The legs'
    targets add the low-passed deficit (within its cap); a mismatch beyond edging_mismatch_deg (a ski off the
    snow) is not taken for compliance."""
    ctl = build_controller(CFG)
    s = CFG.robot.leg_spacing_m
    q = 0.5 * s * math.tan(math.radians(10.0))
    def inp(t: float, roll_deg: float) -> ControllerInput:
        return dataclasses.replace(BASE_INPUT, t_s=t, kappa_cmd_1pm=0.0, speed_mps=0.5, kappa_meas_1pm=0.0,
                                   leg_left_m=-q, leg_right_m=q, trunk_rad=0.0, edging_rad=math.radians(roll_deg),
                                   phi_rad=0.0)
    outs = [ctl.step(inp(0.01 * i, 9.0)) for i in range(200)]
    delta = 0.5 * (outs[-1].leg_right_m - outs[-1].leg_left_m)
    ref = ctl.state.legs.value
    assert math.degrees(math.atan2(2 * (delta - ref), s)) == pytest.approx(1.0, abs=0.02)
    assert ctl.state.roll_deficit_rad == pytest.approx(math.radians(1.0), rel=1e-3)
    capped = build_controller(CFG)
    for i in range(200):
        capped.step(inp(0.01 * i, 8.0))
    assert capped.state.roll_deficit_rad == pytest.approx(math.radians(CFG.controller.roll_deficit_max_deg), rel=1e-3)
    lifted = build_controller(CFG)
    for i in range(50):
        out = lifted.step(inp(0.01 * i, 3.0))                     # 7 deg apart: a ski off the snow
    assert lifted.state.roll_deficit_rad == 0.0 and ControlStatus.EDGING_MISMATCH in out.status
