"""Lateral model kinematics (IK/FK, l constant, limits) and the inverse interaction model (eq. 2)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from controltools import G, layout

from autoski.config import Config
from autoski.foundation.physics import carving_curvature, edging_for_curvature
from control.inverse_model import EdgingStatus, InverseInteractionModel, edging_for_curvature_fast, ski_penetration_m
from control.lateral_model import IkStatus, LateralModel, edging_for_legs, legs_for_edging, pendulum_state

CFG = Config()
MODEL = LateralModel.from_config(CFG.robot, CFG.ski)


def test_ik_round_trip_and_constant_l() -> None:
    for deg in np.linspace(-38.0, 38.0, 77):
        th = math.radians(float(deg))
        legs = legs_for_edging(MODEL, th)
        assert legs.status is IkStatus.OK
        assert legs.leg_left_m + legs.leg_right_m == 0.0
        assert edging_for_legs(MODEL, legs.leg_left_m, legs.leg_right_m) == pytest.approx(th, abs=1e-14)
        ref = layout(CFG.robot, CFG.ski, legs.leg_left_m, legs.leg_right_m, 0.0)
        # base roll of the layout = edging; trunk joint at l from the snow midway between the soles
        mid = 0.5 * (ref.sole_left + ref.sole_right)
        assert np.linalg.norm(ref.trunk_joint - mid) == pytest.approx(MODEL.pendulum_length_m, abs=1e-12)
        lean = math.atan2(ref.trunk_joint[1] - mid[1], ref.trunk_joint[2] - mid[2])
        assert lean == pytest.approx(th, abs=1e-12)
        assert max(abs(legs.leg_left_m), abs(legs.leg_right_m)) <= CFG.robot.leg_stroke_m


def test_ik_limits() -> None:
    top = math.atan2(2 * CFG.robot.leg_stroke_m, CFG.robot.leg_spacing_m)
    assert MODEL.max_edging_rad == pytest.approx(top)
    for th in (top + 0.01, 1.2, -top - 0.2):
        legs = legs_for_edging(MODEL, th)
        assert legs.status is IkStatus.CLIPPED
        assert legs.leg_right_m == pytest.approx(math.copysign(CFG.robot.leg_stroke_m, th))
        assert legs.leg_left_m == -legs.leg_right_m
        assert abs(legs.edging_rad) == pytest.approx(top)


def test_pendulum_state_rates_are_derivatives() -> None:
    """theta(t) = atan((q_r - q_l)/s): the state's rates equal central differences of the positions."""
    rng = random.Random(2)
    h = 1e-5
    for _ in range(50):
        q0 = [rng.uniform(-0.1, 0.1) for _ in range(3)]
        dq = [rng.uniform(-0.3, 0.3) for _ in range(3)]
        ddq = [rng.uniform(-2.0, 2.0) for _ in range(3)]

        def at(t: float, q0: list[float] = q0, dq: list[float] = dq, ddq: list[float] = ddq) -> list[float]:
            return [q0[k] + dq[k] * t + 0.5 * ddq[k] * t * t for k in range(3)]

        st = pendulum_state(MODEL, *q0, *dq, *ddq)
        th = [pendulum_state(MODEL, *at(t)).edging_rad for t in (-h, 0.0, h)]
        rho = [pendulum_state(MODEL, *at(t)).base_m for t in (-h, 0.0, h)]
        assert (th[2] - th[0]) / (2 * h) == pytest.approx(st.edging_rate_radps, abs=1e-8)
        assert (th[2] - 2 * th[1] + th[0]) / h**2 == pytest.approx(st.edging_acc_radps2, abs=1e-4)
        assert (rho[2] - rho[0]) / (2 * h) == pytest.approx(st.base_rate_mps, abs=1e-8)


def test_fast_inverse_equals_the_bisection() -> None:
    rng = random.Random(3)
    for _ in range(3000):
        kappa = rng.uniform(-0.25, 0.25)
        depth = rng.uniform(0.0, 0.03)
        top = math.radians(rng.uniform(1.0, 60.0))
        assert edging_for_curvature_fast(CFG.ski, kappa, depth, top) == pytest.approx(
            edging_for_curvature(CFG.ski, kappa, depth, top), abs=1e-9)
    assert edging_for_curvature_fast(CFG.ski, 0.0, 0.003, 0.5) == 0.0


def test_inverse_model_round_trip_and_saturation() -> None:
    inv = InverseInteractionModel(CFG.ski, CFG.snow, MODEL.mass_kg, math.radians(35.0))
    for kappa in (-0.15, -0.12, -0.05, 0.0, 0.02, 0.11, 0.13, 0.15):
        cmd = inv.edging(kappa, 3.0, G)
        assert cmd.status is EdgingStatus.OK
        assert carving_curvature(CFG.ski, cmd.edging_rad, cmd.depth_m) == pytest.approx(kappa, abs=1e-10)
    cmd = inv.edging(0.3, 3.0, G)             # tighter than Howe's radius at 35 deg
    assert cmd.status is EdgingStatus.SATURATED and cmd.edging_rad == pytest.approx(math.radians(35.0))


def test_penetration_depth_from_nominal_load() -> None:
    # half the weight on a ski over the snow stiffness; the radial load adds in quadrature; capped
    assert ski_penetration_m(CFG.snow, 18.0, G, 0.0) == pytest.approx(9.0 * G / CFG.snow.stiffness_npm)
    assert ski_penetration_m(CFG.snow, 18.0, G, 3.0) == pytest.approx(9.0 * math.hypot(G, 3.0)
                                                                      / CFG.snow.stiffness_npm)
    assert ski_penetration_m(CFG.snow, 1.0e4, G, 0.0) == CFG.snow.max_penetration_m
