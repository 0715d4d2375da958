"""Physics of the simulator against independent computations.

- straight run on a constant slope: the speed trace against dv/dt = g sin a - mu g cos a - rho CdA v^2 / (2 m)
  integrated here with scipy;
- standing still: the ski loads carry m g cos a, split evenly;
- leg-length difference gives the edging of the atan law;
- steady carve on flat, frictionless snow: heading rate = v / R with R from Howe's formula computed
  here from the measured loads, and the outer ski's share of the load equals that of a rigid body
  under centripetal acceleration.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from simtools import plain_course

from autoski.config import AirConfig, Config, SnowConfig
from sim.messages import EpisodeStatus, JointCommand
from sim.simulator import Simulator

G = 9.81


def test_straight_run_speed_matches_ode() -> None:
    angle = 7.0
    cfg = Config()
    course = plain_course(angle_deg=angle, speed_mps=2.0)
    sim = Simulator()
    res = sim.reset(course, cfg.simulator_setup, seed=0, render=False)
    t, v = [res.truth.t_s], [res.truth.speed_mps]
    for _ in range(1500):  # 15 s
        res = sim.step(JointCommand(0.0, 0.0, 0.0))
        t.append(res.truth.t_s)
        v.append(res.truth.speed_mps)
    sim.close()
    assert res.status is EpisodeStatus.RUNNING
    m = 18.0
    a = math.radians(angle)
    mu, rho, cda = cfg.snow.friction_coefficient, cfg.air.density_kgpm3, cfg.air.drag_area_m2

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        return [G * math.sin(a) - mu * G * math.cos(a) - rho * cda / (2 * m) * y[0] ** 2]

    sol = solve_ivp(rhs, (0.0, t[-1]), [2.0], t_eval=t, rtol=1e-10, atol=1e-12)
    rel = np.abs(np.asarray(v) - sol.y[0]) / sol.y[0]
    assert rel.max() < 0.01, f"max relative speed error {rel.max():.4f}"
    assert v[-1] > 6.0  # it did accelerate: about 2 -> 7.5 m/s in 15 s on 7 deg


def test_standing_still_loads() -> None:
    angle = 3.0  # tan(3 deg) = 0.052 < mu = 0.07: static friction holds the robot
    course = plain_course(angle_deg=angle, speed_mps=0.0)
    sim = Simulator()
    res = sim.reset(course, Config().simulator_setup, seed=0, render=False)
    for _ in range(100):
        res = sim.step(JointCommand(0.0, 0.0, 0.0))
    sim.close()
    tr = res.truth
    assert tr.speed_mps == 0.0
    weight_normal = 18.0 * G * math.cos(math.radians(angle))
    total = tr.f_left_n + tr.f_right_n
    assert total == pytest.approx(weight_normal, rel=0.01)
    assert abs(tr.f_left_n - tr.f_right_n) / total < 0.02


@pytest.mark.parametrize("edging_deg", [-15.0, 6.0, 12.0])
def test_leg_difference_gives_atan_edging(edging_deg: float) -> None:
    course = plain_course(angle_deg=0.0, speed_mps=0.0)
    cfg = Config()
    spacing = cfg.robot.leg_spacing_m
    q = 0.5 * spacing * math.tan(math.radians(edging_deg))
    sim = Simulator()
    res = sim.reset(course, cfg.simulator_setup, seed=0, render=False)
    cur = 0.0
    for _ in range(300):  # ramp at 0.03 m/s, then hold
        cur += max(-0.0003, min(0.0003, q - cur))
        res = sim.step(JointCommand(-cur, cur, 0.0))
    sim.close()
    ql, qr = res.observation.leg_left_m, res.observation.leg_right_m
    atan_law = math.degrees(math.atan((qr - ql) / spacing))
    assert math.degrees(res.truth.edging_rad) == pytest.approx(atan_law, abs=0.5)
    assert math.degrees(res.truth.edging_rad) == pytest.approx(edging_deg, abs=0.5)


def _howe_radius(theta: float, d: float) -> float:
    ws, wt, ww, length = 0.100, 0.090, 0.067, 1.0
    return length**2 / (8.0 * ((ws + wt - 2 * ww) / (4.0 * math.cos(theta)) + d * math.sin(theta)))


def test_steady_carve_heading_rate_and_load_shift() -> None:
    edging = math.radians(12.0)
    cfg = Config(snow=SnowConfig(friction_coefficient=0.0), air=AirConfig(drag_area_m2=0.0))
    course = plain_course(angle_deg=0.0, speed_mps=3.0, length_m=300.0)
    q = 0.5 * cfg.robot.leg_spacing_m * math.tan(edging)
    sim = Simulator()
    res = sim.reset(course, cfg.simulator_setup, seed=0, render=False)
    cur = 0.0
    rows = []
    for k in range(500):
        cur += max(-0.0004, min(0.0004, q - cur))
        res = sim.step(JointCommand(-cur, cur, 0.0))
        if k >= 300:
            com = sim.dynamics.com_s()
            mid = sim.dynamics.state.mid_ski_s
            rows.append((res.truth, com[1] - mid[1], com[2]))
    sim.close()
    assert res.status is EpisodeStatus.RUNNING
    dt = 1.0 / cfg.sim.control_hz
    psi = np.array([r[0].heading_rad for r in rows])
    rate = np.gradient(psi, dt)[5:-5].mean()
    tr = rows[-1][0]
    # R from eq. (2) with each ski's depth from its load and the turn centre at the force-weighted point
    fl, fr = tr.f_left_n, tr.f_right_n
    kl = 1.0 / _howe_radius(tr.edging_rad, fl / cfg.snow.stiffness_npm)
    kr = 1.0 / _howe_radius(tr.edging_rad, fr / cfg.snow.stiffness_npm)
    w = fl / (fl + fr)
    yw = w * tr.contact_y_left_m + (1 - w) * tr.contact_y_right_m
    kw = w * kl + (1 - w) * kr
    radius = yw + 1.0 / kw
    v = tr.speed_mps
    assert rate == pytest.approx(v / radius, rel=0.03)
    # rigid body: ZMP = y_G - h a_c / g; the outer (right) ski carries (y_zmp - y_l) / (y_r - y_l)
    shares, predicted = [], []
    for truth, com_y, com_z in rows:
        a_c = truth.speed_mps**2 * truth.kappa_1pm
        y_zmp = com_y - com_z * a_c / G
        yl, yr = truth.contact_y_left_m, truth.contact_y_right_m
        predicted.append((y_zmp - yl) / (yr - yl))
        shares.append(truth.f_right_n / (truth.f_left_n + truth.f_right_n))
    share, pred = float(np.mean(shares)), float(np.mean(predicted))
    assert 0.05 < share < 0.5  # the outer ski is the lighter one at 3 m/s and 12 deg
    assert share == pytest.approx(pred, rel=0.10)
