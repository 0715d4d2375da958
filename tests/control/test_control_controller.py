"""The stability controller on a quasi-static plant: limits, smoothness, the paper's torso result."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from controltools import PlantRun, config_with, run_plant

from autoski.config import Config
from control import INITIAL_STATE, ControllerInput, ControlStatus, StabilityController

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


def test_controlled_torso_helps_at_speed_with_default_config() -> None:
    locked = run_plant(config_with(controller__torso="locked"), 5.0, 0.13, 4.0, 12.0)
    controlled = run_plant(config_with(controller__torso="controlled"), 5.0, 0.13, 4.0, 12.0)
    assert controlled.index.min() > locked.index.min() + 0.03


def test_legs_keep_stability_at_low_speed() -> None:
    """At 1.5 m/s a 7 m turn needs ~27 deg: statically the robot tips (~23 deg). The edging cap and the
    fuzzy legs take edging off and keep the ZMP between the skis; without them it leaves."""
    protected = run_plant(config_with(controller__torso="locked"), 1.5, 0.14, 6.0, 12.0)
    bare = run_plant(config_with(controller__torso="locked", **SAME_TURNS), 1.5, 0.14, 6.0, 12.0)
    assert bare.index.min() < 0.0 < protected.index.min()
    flags = ControlStatus.OK
    for o in protected.outputs:
        flags |= o.status
    assert ControlStatus.EDGING_CAPPED in flags
    ff = max(abs(o.edging_ff_rad) for o in protected.outputs)
    cmd = max(abs(o.edging_cmd_rad) for o in protected.outputs)
    assert math.degrees(ff) > 25.0 and math.degrees(cmd) < 23.0


BASE_INPUT = ControllerInput(t_s=0.0, kappa_cmd_1pm=0.1, speed_mps=3.0, kappa_meas_1pm=0.05, leg_left_m=-0.01,
                             leg_right_m=0.01, trunk_rad=0.05, leg_left_rate_mps=0.0, leg_right_rate_mps=0.0,
                             trunk_rate_radps=0.0, edging_rad=math.atan2(0.02, 0.3), phi_rad=0.02)


def _input(t: float, **kw: float) -> ControllerInput:
    return dataclasses.replace(BASE_INPUT, t_s=t, **kw)


def test_advance_is_pure_and_reset_restarts() -> None:
    ctl = StabilityController(CFG)
    s1, o1 = ctl.advance(INITIAL_STATE, _input(0.0))
    s2, o2 = ctl.advance(INITIAL_STATE, _input(0.0))
    assert (s1, o1) == (s2, o2)
    a = [ctl.step(_input(0.01 * i)) for i in range(50)]
    ctl.reset()
    b = [ctl.step(_input(0.01 * i)) for i in range(50)]
    assert a == b
    assert ctl.state.started and ctl.state.t_s == pytest.approx(0.49)


def test_status_flags() -> None:
    ctl = StabilityController(CFG)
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
