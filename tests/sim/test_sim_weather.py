"""Wind-blown panels and moving skiers (``sim.weather``): the pendulums against their closed forms, the gusts'
statistics, the skiers' paths; and the scene moving its panels and skiers with them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from sim.conditions import Skiers, Wind
from sim.weather import (
    AIR_DENSITY_KGPM3,
    PANEL_DRAG_COEFFICIENT,
    PANEL_MASS_KG,
    SWING_STIFFNESS_NMPRAD,
    TWIST_STIFFNESS_NMPRAD,
    PanelGeometry,
    PanelWind,
    skier_paths,
    skier_position,
)

W, H = 0.5, 0.75


def _panels(n: int = 2) -> PanelGeometry:
    inward = np.array([1.0, -1.0] * (n // 2))
    return PanelGeometry(hinge_w=np.zeros((n, 3)), inward=inward, width_m=W, height_m=H)


def _steady(mean: float, direction_deg: float = 0.0) -> PanelWind:
    wind = PanelWind(_panels(), Wind(mean_speed_mps=mean, direction_deg=direction_deg, gust_intensity=0.0),
                     np.random.default_rng(0))
    for _ in range(100):
        wind.advance(0.1)
    return wind


def test_steady_wind_twists_and_swings_the_panels_to_the_torque_balance() -> None:
    # a wind at the panels' faces: k psi = (w/2) F(psi, theta), k' theta = (h/2) F cos theta with the plate's
    # normal force F = Cd rho/2 (u cos psi cos theta)^2 w h (solved independently, by root finding)
    u = 8.0
    wind = _steady(u)
    q = PANEL_DRAG_COEFFICIENT * 0.5 * AIR_DENSITY_KGPM3 * u * u * W * H
    k_swing = SWING_STIFFNESS_NMPRAD + PANEL_MASS_KG * 9.81 * H / 2.0

    def balance(psi: float) -> tuple[float, float]:
        theta = brentq(lambda t: k_swing * t - 0.5 * H * q * (math.cos(psi) * math.cos(t)) ** 2 * math.cos(t),
                       0.0, 1.5)
        return TWIST_STIFFNESS_NMPRAD * psi - 0.5 * W * q * (math.cos(psi) * math.cos(theta)) ** 2, theta

    psi = brentq(lambda p: balance(p)[0], 0.0, 1.5)
    theta = balance(psi)[1]
    # the panel hanging toward +y twists its free edge downwind (psi < 0); its mirror image the other way
    assert wind.psi[:, 0] == pytest.approx([-psi, psi], abs=1e-3)
    assert wind.theta[:, 0] == pytest.approx([-theta, -theta], abs=1e-3)  # the bottom blown downhill
    assert math.degrees(psi) == pytest.approx(25.0, abs=2.0)  # the figures the module's docstring states
    assert math.degrees(theta) == pytest.approx(5.0, abs=1.0)


def test_wind_along_the_panels_leaves_them_still_and_still_air_too() -> None:
    for wind in (_steady(8.0, direction_deg=90.0), _steady(0.0)):
        assert np.abs(wind.psi).max() < 1e-9
        assert np.abs(wind.theta).max() < 1e-9


def test_free_twist_decays_at_the_pendulums_frequency_and_damping() -> None:
    zeta = 0.15
    wind = PanelWind(_panels(), Wind(mean_speed_mps=0.0, panel_damping_ratio=zeta), np.random.default_rng(0))
    wind.psi[:, 0] = 0.1
    samples = []
    for _ in range(40):
        wind.advance(0.05)
        samples.append(wind.psi[0, 0])
    j = PANEL_MASS_KG * W * W / 3.0
    wn = math.sqrt(TWIST_STIFFNESS_NMPRAD / j)
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    t = 0.05 * np.arange(1, 41)
    closed = 0.1 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta * zeta) * np.sin(wd * t))
    assert np.array(samples) == pytest.approx(closed, abs=1e-9)  # exact discretisation of the linear pendulum


def test_gusts_have_the_configured_spread_and_correlation() -> None:
    n = 400
    wind = PanelWind(_panels(n), Wind(mean_speed_mps=8.0, gust_intensity=0.25, gust_time_s=2.0),
                     np.random.default_rng(3))
    first = wind.gust.copy()
    wind.advance(2.0)
    later = wind.gust.copy()
    sigma = 0.25 * 8.0
    assert np.std(first) == pytest.approx(sigma, rel=0.12)
    assert np.std(later) == pytest.approx(sigma, rel=0.12)
    # an Ornstein-Uhlenbeck process: correlation exp(-dt / T) after dt
    assert float(np.corrcoef(first, later)[0, 1]) == pytest.approx(math.exp(-1.0), abs=0.1)


def test_the_same_seed_gives_the_same_panels() -> None:
    runs = []
    for seed in (5, 5, 6):
        wind = PanelWind(_panels(), Wind(mean_speed_mps=8.0, gust_intensity=0.35), np.random.default_rng(seed))
        for _ in range(20):
            wind.advance(0.1)
        runs.append(wind.psi.copy())
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_panel_poses_turn_about_the_hinge() -> None:
    wind = PanelWind(_panels(), Wind(), np.random.default_rng(0))
    centres, rots = wind.poses()
    assert centres[0] == pytest.approx([0.0, W / 2, -H / 2])  # at rest: beside the pole, below the top edge
    wind.psi[:, 0] = math.pi / 2  # twisted a quarter turn: the panel now extends along -x (+y turned by +90 deg)
    centres, rots = wind.poses()
    assert centres[0] == pytest.approx([-W / 2, 0.0, -H / 2])
    for r in rots:
        assert r @ r.T == pytest.approx(np.eye(3))
        assert np.linalg.det(r) == pytest.approx(1.0)


def test_skiers_stay_on_the_slope_at_their_speed() -> None:
    spec = Skiers(count=40, min_speed_mps=4.0, max_speed_mps=8.0, across_fraction=0.5)
    x_range, half = (5.0, 195.0), 18.0
    paths = skier_paths(spec, x_range, half, np.random.default_rng(1))
    assert 10 < sum(p.across for p in paths) < 30
    dt = 0.01
    for path in paths:
        assert 4.0 <= path.speed_mps <= 8.0
        for t in np.arange(0.0, 20.0, 0.5):
            x, y, _ = skier_position(path, float(t), x_range, half)
            assert x_range[0] <= x < x_range[1] and abs(y) <= half + 1e-9
            x2, y2, _ = skier_position(path, float(t) + dt, x_range, half)
            step = math.hypot(x2 - x, y2 - y) / dt
            if path.across and abs(x2 - x) < 1.0 and abs(abs(y) - half) > 0.2:  # not wrapping or bouncing
                assert step == pytest.approx(path.speed_mps, rel=1e-6)
