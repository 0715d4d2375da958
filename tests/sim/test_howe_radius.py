"""Howe's radius, paper eq. (2), with the 0-5 deg inverse region; numbers computed here from the formula."""

from __future__ import annotations

import math

import pytest

from autoski.config import SkiConfig
from autoski.foundation.physics import (
    carving_curvature,
    carving_radius_m,
    edging_for_curvature,
    howe_radius_m,
    min_carving_radius_m,
)

SKI = SkiConfig()
L, WS, WT, WW = 1.00, 0.100, 0.090, 0.067


def howe_by_hand(theta_deg: float, d: float) -> float:
    th = math.radians(theta_deg)
    return L**2 / (8.0 * ((WS + WT - 2.0 * WW) / (4.0 * math.cos(th)) + d * math.sin(th)))


@pytest.mark.parametrize("theta_deg", [5.0, 20.0, 35.0])
@pytest.mark.parametrize("depth", [0.0, 0.0036, 0.01])
def test_howe_equation_2(theta_deg: float, depth: float) -> None:
    expected = howe_by_hand(theta_deg, depth)
    assert carving_radius_m(SKI, math.radians(theta_deg), depth) == pytest.approx(expected, rel=1e-12)
    assert carving_radius_m(SKI, -math.radians(theta_deg), depth) == pytest.approx(expected, rel=1e-12)


def test_numbers_of_the_design() -> None:
    # sidecut radius L^2 / (2 (W_S + W_T - 2 W_W)) = 1 / 0.112 = 8.93 m: "about 9 m"
    assert SKI.sidecut_radius_m == pytest.approx(1.0 / 0.112, rel=1e-12)
    assert 8.5 < SKI.sidecut_radius_m < 9.5
    # with a few millimetres of penetration: about 8.7 m at 5 deg, about 6.5 m at maximum edging
    assert howe_by_hand(5.0, 0.0036) == pytest.approx(8.7, abs=0.05)
    assert min_carving_radius_m(SKI, math.radians(35.0), 0.0036) == pytest.approx(6.5, abs=0.1)


@pytest.mark.parametrize("theta_deg", [0.0, 10.0, 20.0, 30.0, 45.0])
def test_zero_depth_is_sidecut_times_cos(theta_deg: float) -> None:
    th = math.radians(theta_deg)
    assert howe_radius_m(SKI, th, 0.0) == pytest.approx(SKI.sidecut_radius_m * math.cos(th), rel=1e-12)


def test_inverse_region_below_5_deg() -> None:
    r5 = howe_by_hand(5.0, 0.004)
    for theta in (0.5, 1.0, 2.5, 4.0, 4.999):
        assert carving_radius_m(SKI, math.radians(theta), 0.004) == pytest.approx(r5 * 5.0 / theta, rel=1e-9)
    # continuous at 5 deg from both sides, infinite at 0
    below = carving_radius_m(SKI, math.radians(5.0 - 1e-9), 0.004)
    above = carving_radius_m(SKI, math.radians(5.0 + 1e-9), 0.004)
    assert below == pytest.approx(above, rel=1e-6)
    assert carving_radius_m(SKI, 0.0, 0.004) == math.inf
    assert carving_curvature(SKI, 0.0, 0.004) == 0.0


def test_curvature_sign_follows_edging() -> None:
    assert carving_curvature(SKI, math.radians(12.0), 0.003) > 0.0
    assert carving_curvature(SKI, math.radians(-12.0), 0.003) < 0.0


@pytest.mark.parametrize("theta_deg", [-30.0, -12.0, -3.0, 0.7, 4.0, 5.0, 8.0, 20.0, 34.0])
def test_inverse_recovers_edging(theta_deg: float) -> None:
    k = carving_curvature(SKI, math.radians(theta_deg), 0.004)
    back = edging_for_curvature(SKI, k, 0.004, math.radians(35.0))
    assert math.degrees(back) == pytest.approx(theta_deg, abs=1e-7)


def test_inverse_clips_at_maximum() -> None:
    assert edging_for_curvature(SKI, 1.0, 0.004, math.radians(35.0)) == pytest.approx(math.radians(35.0))
    assert edging_for_curvature(SKI, -1.0, 0.004, math.radians(35.0)) == pytest.approx(-math.radians(35.0))
