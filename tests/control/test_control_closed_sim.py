"""The stability controller in the real simulation.

``autoski run --open-loop --kappa-sine AMP:PERIOD --torso locked|controlled`` drives a sinusoidal curvature
command through the full controller in pybullet. Here the same command, the same course and the same seed
run with the torso locked and controlled, and the paper's section 4 result is checked in the simulator's
truth: the turns are the same, the controlled torso keeps the true stability index (eq. 14 on the true centre
of pressure and the skis' measured contact lines) higher, no joint leaves its range, nothing falls. The
controller's ZMP estimate is compared with the simulator's centre of pressure on that slalom.

The regime (documented in control/controller.py's docstring, chosen to look like the paper's run): a
constant 5.5 deg slope, start at 2 m/s, kappa = 0.13 sin(2 pi t / 6 s), speed rising to about 4.8 m/s over
the 105 m. The first turns are carved at 2-3 m/s with ~21 deg of edging: gravity-dominated, the outer ski
keeps ~14 % of the load with the torso locked (the paper's "outer ski almost lost the contact"). At speed
the Howe turns are balanced by the edging, but every exit and entry passes the 5 deg lean with the full
radial load (Howe's radius is flat above 5 deg) and, with the heading ~45 deg across the slope, the slope's
own lateral gravity: the locked robot hits index 0 (a ski momentarily unloaded); the controlled trunk,
leaning into the turn beforehand, keeps ~0.2. The start heading of -18 deg centres the sine's heading
swing (the open-loop command turns left first).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pytest
from numpy.typing import NDArray

from autoski.autonomy import SineCurvature
from autoski.config import Config, replace_path
from autoski.runner import run_episode
from control.lateral_model import LateralModel, leg_offset_for_edging
from control.stability import region_for_edging
from sim.course import Course, Slope, Start
from sim.messages import EpisodeStatus, JointCommand
from sim.simulator import Simulator

AMPLITUDE_1PM = 0.13
PERIOD_S = 6.0
SEED = 3


def regime_course() -> Course:
    """A constant 5.5 deg slope, no gates, no bumps, 100 m wide; finish at x = 110 m."""
    return Course(name="closed-sim-regime", seed=0,
                  slope=Slope(length_m=120.0, width_m=100.0, angle_deg=5.5),
                  start=Start(x_m=5.0, y_m=0.0, heading_deg=-18.0, speed_mps=2.0),
                  gates=(), obstacles=(), finish_x_m=110.0)


class Run(NamedTuple):
    status: EpisodeStatus
    t: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    speed: NDArray[np.float64]
    edging: NDArray[np.float64]
    trunk: NDArray[np.float64]
    f_left: NDArray[np.float64]
    f_right: NDArray[np.float64]
    zmp_true: NDArray[np.float64]
    zmp_est: NDArray[np.float64]
    index_true: NDArray[np.float64]
    index_est: NDArray[np.float64]
    legs: NDArray[np.float64]       # (n, 4) measured left, right, commanded left, right
    trunk_cmd: NDArray[np.float64]
    lateral_accel: NDArray[np.float64]


def _run(torso: str) -> Run:
    config = replace_path(Config(), "controller.torso", torso)
    result = run_episode(regime_course(), config, SEED, SineCurvature(AMPLITUDE_1PM, PERIOD_S), render=False)
    rows = result.rows[:-1]     # the last row is the final state, without a controller output

    def col(name: str) -> NDArray[np.float64]:
        return np.array([getattr(r, name) for r in rows], dtype=float)

    return Run(result.status, col("t_s"), col("x_m"), col("y_m"), col("speed_mps"), col("edging_rad"),
               col("trunk_rad"), col("f_left_n"), col("f_right_n"), col("zmp_y_true_m"), col("zmp_y_est_m"),
               col("stability_index_true"), col("stability_index"),
               np.column_stack([col("leg_left_m"), col("leg_right_m"), col("leg_left_cmd_m"), col("leg_right_cmd_m")]),
               col("trunk_cmd_rad"), col("lateral_accel_mps2"))


@pytest.fixture(scope="module")
def runs() -> dict[str, Run]:
    return {torso: _run(torso) for torso in ("locked", "controlled")}


def test_the_paper_like_run_finishes_in_both_modes(runs: dict[str, Run]) -> None:
    for torso, run in runs.items():
        assert run.status is EpisodeStatus.FINISHED, torso
        assert run.speed[0] == pytest.approx(2.0, abs=0.05)
        assert 4.5 < run.speed.max() < 5.5                                   # "increases to around 5 m/s"
        first = run.t < 4.0
        assert math.degrees(np.abs(run.edging[first]).max()) > 18.0          # turns with large edging (~21 deg)
    locked = runs["locked"]
    first = locked.t < 4.0
    outer_share = np.minimum(locked.f_left, locked.f_right) / (locked.f_left + locked.f_right)
    assert outer_share[first].min() < 0.2                                    # the outer ski nearly unloaded


def test_controlled_torso_raises_the_minimum_true_index(runs: dict[str, Run]) -> None:
    locked = float(np.nanmin(runs["locked"].index_true))
    controlled = float(np.nanmin(runs["controlled"].index_true))
    print(f"\nmin true stability index: locked {locked:.3f}, controlled {controlled:.3f}")
    assert controlled > locked + 0.1
    assert controlled > 0.1
    # the torso did the work: it moved, in both directions
    trunk = runs["controlled"].trunk
    assert trunk.max() > math.radians(10.0) and trunk.min() < -math.radians(10.0)
    assert np.abs(runs["locked"].trunk).max() < math.radians(1.0)


def test_both_modes_carve_the_same_turns(runs: dict[str, Run]) -> None:
    a, b = runs["locked"], runs["controlled"]
    xs = np.linspace(max(a.x[0], b.x[0]), min(a.x[-1], b.x[-1]), 2000)
    assert np.all(np.diff(a.x) > 0.0) and np.all(np.diff(b.x) > 0.0)   # x is a valid abscissa
    deviation = float(np.abs(np.interp(xs, a.x, a.y) - np.interp(xs, b.x, b.y)).max())
    swing = float(np.ptp(a.y))
    print(f"\nmax lateral deviation locked vs controlled at equal x: {deviation:.3f} m (track swing {swing:.1f} m)")
    assert deviation <= 0.5
    assert swing > 5.0                                                   # a real slalom, not a straight run


def test_joint_limits_are_never_exceeded(runs: dict[str, Run]) -> None:
    cfg = Config()
    stroke = cfg.robot.leg_stroke_m
    trunk_cmd_limit = min(math.radians(cfg.controller.trunk_max_deg), math.radians(cfg.robot.trunk_range_deg))
    for torso, run in runs.items():
        assert np.abs(run.legs).max() <= stroke + 1e-9, torso
        assert np.abs(run.trunk_cmd).max() <= trunk_cmd_limit + 1e-12, torso
        assert np.abs(run.trunk).max() <= math.radians(cfg.robot.trunk_range_deg), torso
        # l_left + l_right = 2 leg_length: the paper's l stays constant
        assert np.abs(run.legs[:, 2] + run.legs[:, 3]).max() < 1e-12


def _rms(x: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(x * x)))


def test_zmp_estimate_against_the_true_centre_of_pressure(runs: dict[str, Run],
                                                          record_property: pytest.RecordProperty) -> None:
    """RMS of (estimated - true) ZMP; quasi-static: edging and trunk nearly still (< 3 deg/s), turns: radial
    acceleration above 1.5 m/s^2. Goals: 2 cm quasi-static, 5 cm in the turns."""
    for torso, run in runs.items():
        ok = np.isfinite(run.zmp_est) & np.isfinite(run.zmp_true)
        err = (run.zmp_est - run.zmp_true)[ok]
        dt = np.gradient(run.t)[ok]
        still = ((np.abs(np.gradient(run.edging)[ok] / dt) < math.radians(3.0))
                 & (np.abs(np.gradient(run.trunk)[ok] / dt) < math.radians(3.0)))
        turning = np.abs(run.lateral_accel[ok]) >= 1.5
        overall, quasi, turns = _rms(err), _rms(err[still]), _rms(err[turning])
        print(f"\nZMP RMS error ({torso}): overall {100 * overall:.2f} cm, quasi-static {100 * quasi:.2f} cm "
              f"({still.sum()} ticks), in the turns {100 * turns:.2f} cm ({turning.sum()} ticks)")
        record_property(f"zmp_rms_{torso}_m", {"overall": overall, "quasi_static": quasi, "turns": turns})
        assert still.sum() > 100 and turning.sum() > 300
        assert quasi <= 0.02
        assert turns <= 0.05
        assert overall <= 0.03
        # the estimated index follows the truth where it matters (within the ZMP error over b_sr ~ 0.15 m)
        assert float(np.nanmin(run.index_est)) == pytest.approx(float(np.nanmin(run.index_true)), abs=0.25)


@pytest.mark.parametrize("edging_deg", [0.5, 10.0, 20.0])
def test_support_region_matches_the_simulated_contact_lines(edging_deg: float) -> None:
    """Standing still at a constant edging: the model's MSP and b_sr against the simulator's contact lines
    (the skis stand on their low edges), and the estimated index against the true one."""
    from autoski.autonomy import build_controller, controller_input

    cfg = Config()
    course = Course(name="flat", seed=0, slope=Slope(length_m=40.0, width_m=20.0, angle_deg=0.0),
                    start=Start(x_m=5.0, speed_mps=0.0), gates=(), obstacles=(), finish_x_m=35.0)
    model = LateralModel.from_config(cfg.robot, cfg.ski, math.radians(cfg.controller.edge_contact_deg))
    theta = math.radians(edging_deg)
    d = leg_offset_for_edging(model, theta)
    ticks = max(1, round(d / 0.0005))                    # the legs move at 5 cm/s, then hold 0.7 s
    sim = Simulator()
    try:
        result = sim.reset(course, cfg.simulator_setup, 0, render=False)
        ctl = build_controller(cfg)
        for i in range(ticks + 70):
            q = d * min(1.0, i / ticks)
            result = sim.step(JointCommand(-q, q, 0.0))
            assert result.status is EpisodeStatus.RUNNING
            out = ctl.step(controller_input(result.observation, 0.0))
    finally:
        sim.close()
    truth = result.truth
    msp_true = 0.5 * (truth.contact_y_left_m + truth.contact_y_right_m)
    half_true = 0.5 * (truth.contact_y_left_m - truth.contact_y_right_m)
    region = region_for_edging(model, truth.edging_rad)
    tol = 0.004 if edging_deg < 2.0 else 0.0015          # a flat ski's centre of pressure depends on its load
    assert region.msp_y_m == pytest.approx(msp_true, abs=tol)
    assert region.half_width_m == pytest.approx(half_true, abs=0.0015)
    assert out.msp_y_m == pytest.approx(msp_true, abs=tol)
    assert out.zmp_y_est_m == pytest.approx(truth.zmp_y_m, abs=0.006)
    assert out.stability_index == pytest.approx(truth.stability_index, abs=0.06)
