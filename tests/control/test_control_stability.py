"""Stability index (eq. 14), support region on the skis' low edges, standing-still balance, the balance-aware
edging and the stability cap on edging."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from controltools import G, layout, rot_lean

from autoski.config import Config
from autoski.foundation.physics import carving_curvature
from control.lateral_model import LateralModel, edge_contact, leg_offset_for_edging, pendulum_state
from control.stability import (
    BalanceStatus,
    SupportRegion,
    balanced_edging,
    region_for_edging,
    stability_index,
    stable_edging,
    static_balancing_trunk,
    static_cop_y,
    static_index,
    static_offset,
    static_zmp_y,
    support_region,
    trunk_sensitivity,
    zmp_on_snow,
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


def _low_edges(d: float) -> tuple[np.ndarray, np.ndarray]:
    """Each ski's lower edge in S, from the 3-D layout: the sole centre +- (w/2) along the tilted sole."""
    ref = layout(CFG.robot, CFG.ski, -d, d, 0.0)
    theta = math.atan2(2 * d, CFG.robot.leg_spacing_m)
    across = rot_lean(theta) @ np.array([0.0, 0.5 * CFG.ski.waist_width_m, 0.0])
    out = []
    for sole in (ref.sole_left, ref.sole_right):
        a, b = sole + across, sole - across
        out.append(a if a[2] < b[2] else b)
    return out[0], out[1]


def test_support_region_is_between_the_low_edges_of_the_skis() -> None:
    """An edged ski stands on its low edge: the contact lines are the lower edges of the tilted soles, the MSP
    midway between them, b_sr half their distance (which equals half the sole-centre distance)."""
    for d in (0.03, -0.07, 0.12, 0.02):    # |theta| >= 7.6 deg: on the edge (within 0.03 %)
        left, right = _low_edges(d)
        region = support_region(MODEL, -d, d)
        ref = layout(CFG.robot, CFG.ski, -d, d, 0.0)
        assert region.half_width_m == pytest.approx(0.5 * (left[1] - right[1]), abs=1e-12)
        assert region.half_width_m == pytest.approx(0.5 * (ref.sole_left[1] - ref.sole_right[1]), abs=1e-12)
        assert region.msp_y_m == pytest.approx(0.5 * (left[1] + right[1]), abs=2e-5)
        # the soles' centres stand above the snow by the edge's lift: (w/2) sin|theta|
        lift = edge_contact(MODEL, math.atan2(2 * d, MODEL.spacing_m)).lift_m
        assert ref.sole_left[2] - left[2] == pytest.approx(lift, abs=2e-5)
    # the edges sit 3.35 cm toward the low side at 10 deg: the MSP moves into the turn by (w/2) cos theta
    th = math.radians(10.0)
    assert region_for_edging(MODEL, th).msp_y_m == pytest.approx(0.0335 * math.cos(th), abs=1e-5)


def test_edge_contact_is_smooth_through_flat_skis() -> None:
    """Flat skis: the contact offset is 0 and grows linearly (slope (w/2) / edge_contact_rad) into the edge."""
    assert support_region(MODEL, 0.0, 0.0) == SupportRegion(0.0, 0.5 * MODEL.spacing_m)
    half_w = 0.5 * CFG.ski.waist_width_m
    ths = np.radians(np.linspace(-6.0, 6.0, 1201))
    msp = np.array([region_for_edging(MODEL, t).msp_y_m for t in ths])
    near = np.abs(ths) <= math.radians(3.0)
    assert np.all(np.diff(msp[near]) > 0.0)                           # rising through 0 (then (w/2) cos theta)
    assert np.allclose(msp, -msp[::-1], atol=1e-15)
    assert np.all(np.abs(msp) <= half_w)
    slope = np.diff(msp) / np.diff(ths)
    assert slope.max() == pytest.approx(half_w / MODEL.edge_contact_rad, rel=1e-3)   # at 0, no kink
    assert np.abs(np.diff(slope)).max() < 0.02 * slope.max()                          # no jump in slope
    assert abs(msp[-1]) == pytest.approx(half_w * math.cos(math.radians(6.0)), rel=1e-3)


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


def _cop(th: float, qt: float, gy: float, gz: float, a_r: float) -> float:
    """Newton-Euler's ZMP about the pivot, moved onto the snow under the low edges."""
    d = leg_offset_for_edging(MODEL, th)
    ne = newton_euler(MODEL, pendulum_state(MODEL, -d, d, qt), gy, gz, a_r, 0.0)
    return zmp_on_snow(ne.zmp_y_m, th, MODEL, ne.lateral_force_n / ne.normal_force_n)


def test_balancing_trunk_puts_the_zmp_on_the_msp() -> None:
    gy, gz = lateral_gravity(0.0)
    limit = math.radians(35.0)
    seen_ok = seen_clip = 0
    for th_deg in (-20.0, -8.0, 0.0, 5.0, 12.0, 20.0):
        for a_r in (-2.0, 0.0, 1.0, 3.0):
            th = math.radians(th_deg)
            bal = static_balancing_trunk(MODEL, th, gy, gz, a_r, limit)
            y = _cop(th, bal.needed_rad, gy, gz, a_r)
            msp = region_for_edging(MODEL, th).msp_y_m
            if bal.status is BalanceStatus.OK:
                seen_ok += 1
                assert y == pytest.approx(msp, abs=1e-12)
                assert bal.trunk_rad == bal.needed_rad
            elif bal.status is BalanceStatus.CLIPPED:
                seen_clip += 1
                assert y == pytest.approx(msp, abs=1e-12)
                assert abs(bal.trunk_rad) == pytest.approx(limit)
            assert static_cop_y(MODEL, th, bal.needed_rad, gy, gz, a_r) == pytest.approx(y, abs=1e-12)
    assert seen_ok and seen_clip
    # nothing balances a 40 deg lean at rest with a 30 cm-half-length trunk
    assert static_balancing_trunk(MODEL, math.radians(40), gy, gz, 0.0, limit).status is BalanceStatus.UNREACHABLE


def test_static_offset_and_trunk_sensitivity() -> None:
    """e = (y_ZMP - y_MSP) / b_sr of the standing robot, and its derivative in the trunk angle."""
    rng = random.Random(3)
    for _ in range(50):
        th, qt = rng.uniform(-0.6, 0.6), rng.uniform(-0.5, 0.5)
        gy, gz = lateral_gravity(rng.uniform(-0.2, 0.2))
        a_r = rng.uniform(-3.0, 3.0)
        region = region_for_edging(MODEL, th)
        e = static_offset(MODEL, th, qt, gy + a_r, gz)
        assert e == pytest.approx((_cop(th, qt, gy, gz, a_r) - region.msp_y_m) / region.half_width_m, abs=1e-12)
        assert static_index(MODEL, th, qt, gy, gz, a_r) == pytest.approx(1.0 - e * e, abs=1e-12)
        h = 1e-6
        numeric = (static_offset(MODEL, th, h, gy + a_r, gz) - static_offset(MODEL, th, -h, gy + a_r, gz)) / (2 * h)
        assert trunk_sensitivity(MODEL, th, gy + a_r, gz) == pytest.approx(numeric, rel=1e-6)


def test_standstill_tipping_edging() -> None:
    """With floor 0 the cap at v = 0 is the lean whose ZMP (the centre of mass, at rest) reaches the inner ski's
    low edge: found here from the 3-D layout alone. On the edges it is ~30 deg; DESIGN.md's 'about 23 deg'
    is the sole centre line (the simulator stands at 24 deg, index 0.31, and tips at ~26 deg when the legs move
    there at 5 cm/s: tests/control/test_control_closed_sim.py measures the standing index)."""
    gy, gz = lateral_gravity(0.0)
    tip = stable_edging(MODEL, CFG.ski, math.radians(35.0), 0.0, 0.0, gy, gz, 0.0)

    def margin(d: float) -> float:
        ref = layout(CFG.robot, CFG.ski, -d, d, 0.0)
        return float(_low_edges(d)[0][1] - ref.com_total[1])

    lo, hi = 0.03, 0.12
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if margin(mid) > 0.0 else (lo, mid)
    ref_tip = math.atan2(2 * lo, MODEL.spacing_m)
    assert math.degrees(tip) == pytest.approx(math.degrees(ref_tip), abs=0.02)
    assert 28.0 < math.degrees(tip) < 32.0


def test_balanced_edging_balances_within_the_band() -> None:
    """Howe's radius is nearly flat: the edging in [least, band top] whose carve balances the upright robot."""
    gy, gz = lateral_gravity(0.0)
    depth = 0.5 * MODEL.mass_kg * G / CFG.snow.stiffness_npm
    lo, hi = math.radians(10.0), math.radians(22.0)
    for v, expect in ((2.0, "least"), (3.0, "root"), (4.0, "root"), (6.0, "top")):
        got = balanced_edging(MODEL, CFG.ski, lo, hi, v, depth, gy, gz)
        e = static_offset(MODEL, got, 0.0, gy + v * v * carving_curvature(CFG.ski, got, depth), gz)
        if expect == "least":
            assert got == lo and e > 0.0           # gravity dominated: leaning in already
        elif expect == "top":
            assert got == hi and e < 0.0           # the radial load dominates even at the top
        else:
            assert lo < got < hi and e == pytest.approx(0.0, abs=2e-3)
        assert balanced_edging(MODEL, CFG.ski, -lo, -hi, v, depth, gy, gz) == pytest.approx(-got, abs=1e-12)
    # at 5 m/s the balanced carve leans 23.5 deg (17 deg without the edges) and is only ~15 % tighter than at 6 deg
    k6, k23 = (carving_curvature(CFG.ski, math.radians(6.0), depth),
               carving_curvature(CFG.ski, math.radians(23.5), depth))
    assert 1.10 < k23 / k6 < 1.20
    assert math.degrees(balanced_edging(MODEL, CFG.ski, math.radians(5.01), math.radians(35.0), 5.0, depth, gy, gz)) \
        == pytest.approx(23.5, abs=0.3)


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
                region = region_for_edging(MODEL, got)
                inner = (_cop(got, 0.0, gy, gz, a_r) - region.msp_y_m) * math.copysign(1.0, th) / region.half_width_m
                if got == th:
                    assert inner <= math.sqrt(1 - floor) + 1e-12
                else:
                    assert inner == pytest.approx(math.sqrt(1 - floor), abs=2e-3)
    # at 5 m/s a 10 deg carve leans short of its radial load: nothing to cap
    assert stable_edging(MODEL, CFG.ski, math.radians(10.0), 5.0, depth, gy, gz, 0.4) == math.radians(10.0)
    assert stable_edging(MODEL, CFG.ski, math.radians(30.0), 0.0, depth, gy, gz, -1.0) == math.radians(30.0)
