"""Stability index (eq. 14), support region, standing-still balance and the stability cap on edging."""

from __future__ import annotations

import math
import random

import pytest
from controltools import G, layout

from autoski.config import Config
from autoski.skigeometry import carving_curvature
from control.lateral_model import LateralModel, leg_offset_for_edging, pendulum_state
from control.stability import (
    BalanceStatus,
    SupportRegion,
    stability_index,
    stable_edging,
    static_balancing_trunk,
    static_zmp_y,
    support_region,
)
from control.zmp import lateral_gravity, newton_euler

CFG = Config()
MODEL = LateralModel.from_config(CFG.robot, CFG.ski)


def test_index_one_at_msp_zero_on_boundary_negative_outside() -> None:
    region = SupportRegion(0.02, 0.16)
    assert stability_index(0.02, region) == 1.0
    assert stability_index(0.02 + 0.16, region) == pytest.approx(0.0, abs=1e-15)
    assert stability_index(0.02 - 0.16, region) == pytest.approx(0.0, abs=1e-15)
    assert stability_index(0.02 + 0.08, region) == pytest.approx(0.75)
    assert stability_index(0.02 + 0.24, region) == pytest.approx(1.0 - 1.5**2)
    assert stability_index(0.02 - 0.3, region) < 0.0


def test_support_region_is_half_the_distance_between_the_soles() -> None:
    for d in (0.0, 0.03, -0.07, 0.12):
        ref = layout(CFG.robot, CFG.ski, -d, d, 0.0)
        region = support_region(MODEL, -d, d)
        assert region.half_width_m == pytest.approx(0.5 * (ref.sole_left[1] - ref.sole_right[1]), abs=1e-12)
        assert region.msp_y_m == pytest.approx(0.5 * (ref.sole_left[1] + ref.sole_right[1]), abs=1e-12)
        theta = math.atan2(2 * d, MODEL.spacing_m)
        assert region.half_width_m == pytest.approx(MODEL.spacing_m / (2 * math.cos(theta)))


def test_static_zmp_matches_newton_euler_at_rest() -> None:
    rng = random.Random(1)
    for _ in range(100):
        th = rng.uniform(-0.6, 0.6)
        qt = rng.uniform(-0.6, 0.6)
        gy, gz = lateral_gravity(rng.uniform(-0.3, 0.3))
        a_r = rng.uniform(-4.0, 4.0)
        d = leg_offset_for_edging(MODEL, th)
        ne = newton_euler(MODEL, pendulum_state(MODEL, -d, d, qt), gy, gz, a_r, 0.0)
        assert static_zmp_y(MODEL, th, qt, gy, gz, a_r) == pytest.approx(ne.zmp_y_m, abs=1e-12)


def test_balancing_trunk_centres_the_zmp() -> None:
    gy, gz = lateral_gravity(0.0)
    limit = math.radians(35.0)
    seen_ok = seen_clip = 0
    for th_deg in (-20.0, -8.0, 0.0, 5.0, 12.0, 20.0):
        for a_r in (-2.0, 0.0, 1.0, 3.0):
            th = math.radians(th_deg)
            bal = static_balancing_trunk(MODEL, th, gy, gz, a_r, limit)
            d = leg_offset_for_edging(MODEL, th)
            y = newton_euler(MODEL, pendulum_state(MODEL, -d, d, bal.needed_rad), gy, gz, a_r, 0.0).zmp_y_m
            if bal.status is BalanceStatus.OK:
                seen_ok += 1
                assert y == pytest.approx(0.0, abs=1e-12)
                assert bal.trunk_rad == bal.needed_rad
            elif bal.status is BalanceStatus.CLIPPED:
                seen_clip += 1
                assert y == pytest.approx(0.0, abs=1e-12)
                assert abs(bal.trunk_rad) == pytest.approx(limit)
    assert seen_ok and seen_clip
    # nothing balances a 40 deg lean at rest with a 30 cm-half-length trunk
    assert static_balancing_trunk(MODEL, math.radians(40), gy, gz, 0.0, limit).status is BalanceStatus.UNREACHABLE


def test_standstill_tipping_edging_is_about_23_deg() -> None:
    """DESIGN.md: 'The robot tips over a ski edge at about 23 deg of roll at standstill'. With floor 0
    the cap at v = 0 is the lean whose ZMP reaches the inner sole line."""
    gy, gz = lateral_gravity(0.0)
    tip = stable_edging(MODEL, CFG.ski, math.radians(35.0), 0.0, 0.0, gy, gz, 0.0)
    assert 21.0 < math.degrees(tip) < 26.0
    d = leg_offset_for_edging(MODEL, tip)
    y = newton_euler(MODEL, pendulum_state(MODEL, -d, d, 0.0), gy, gz, 0.0, 0.0).zmp_y_m
    assert y == pytest.approx(support_region(MODEL, -d, d).half_width_m, abs=1e-4)


def test_stable_edging_keeps_the_floor_and_leaves_stable_turns_alone() -> None:
    gy, gz = lateral_gravity(0.0)
    depth = 0.5 * MODEL.mass_kg * G / CFG.snow.stiffness_npm
    for floor in (0.0, 0.4, 0.7):
        for v in (0.0, 1.0, 2.0, 3.0, 5.0):
            for th_deg in (-30.0, -15.0, 10.0, 25.0, 35.0):
                th = math.radians(th_deg)
                got = stable_edging(MODEL, CFG.ski, th, v, depth, gy, gz, floor)
                assert abs(got) <= abs(th) and got * th >= 0.0
                a_r = v * v * carving_curvature(CFG.ski, got, depth)
                d = leg_offset_for_edging(MODEL, got)
                y = newton_euler(MODEL, pendulum_state(MODEL, -d, d, 0.0), gy, gz, a_r, 0.0).zmp_y_m
                inner = y * math.copysign(1.0, th) / support_region(MODEL, -d, d).half_width_m
                if got == th:
                    assert inner <= math.sqrt(1 - floor) + 1e-12
                else:
                    assert inner == pytest.approx(math.sqrt(1 - floor), abs=2e-3)
    # at 5 m/s a 10 deg carve leans short of its radial load: nothing to cap
    assert stable_edging(MODEL, CFG.ski, math.radians(10.0), 5.0, depth, gy, gz, 0.4) == math.radians(10.0)
    assert stable_edging(MODEL, CFG.ski, math.radians(30.0), 0.0, depth, gy, gz, -1.0) == math.radians(30.0)
