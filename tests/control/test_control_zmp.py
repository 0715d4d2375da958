"""ZMP of the lateral model: statics from first principles, NE vs closed form, NE vs pybullet inverse dynamics."""

from __future__ import annotations

import math
import random
from collections.abc import Iterator

import numpy as np
import pybullet as p
import pytest
from controltools import G, lateral_chain_urdf, layout, write_temp

from autoski.config import Config
from control.lateral_model import LateralModel, PendulumState, pendulum_state
from control.zmp import ZmpStatus, body_states, lateral_gravity, newton_euler, zmp_closed_form

CFG = Config()
MODEL = LateralModel.from_config(CFG.robot, CFG.ski)
RHO0 = MODEL.leg_length_m + 0.5 * MODEL.base_height_m


def _static(ql: float, qr: float, qt: float) -> PendulumState:
    return pendulum_state(MODEL, ql, qr, qt)


def _poses(n: int, seed: int) -> list[tuple[float, float, float]]:
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        d = rng.uniform(-0.12, 0.12)
        out.append((-d, d, rng.uniform(-0.6, 0.6)))
    return out


def test_model_mass_is_the_robots() -> None:
    assert MODEL.mass_kg == pytest.approx(CFG.robot.mass_kg) == pytest.approx(18.0)


def test_body_positions_match_the_urdf_layout() -> None:
    """The model's bodies sit where RobotConfig's layout (3-D transforms) puts them, soles on the snow."""
    for ql, qr, qt in [*_poses(50, 1), (-0.03, 0.05, 0.2)]:   # includes l_l + l_r != 2 L
        ref = layout(CFG.robot, CFG.ski, ql, qr, qt)
        assert ref.sole_left[2] == pytest.approx(0.0, abs=1e-12)
        assert ref.sole_right[2] == pytest.approx(0.0, abs=1e-12)
        got = body_states(MODEL, _static(ql, qr, qt))
        order = ["base", "leg_left", "ski_left", "leg_right", "ski_right", "trunk"]
        for b, name in zip(got, order, strict=True):
            k = ref.names.index(name)
            assert b.mass_kg == ref.mass[k]
            assert (b.y_m, b.z_m) == pytest.approx((ref.com[k, 1], ref.com[k, 2]), abs=1e-12)


def test_static_flat_zmp_is_com_projection() -> None:
    gy, gz = lateral_gravity(0.0)
    for ql, qr, qt in _poses(50, 2):
        com = layout(CFG.robot, CFG.ski, ql, qr, qt).com_total
        ne = newton_euler(MODEL, _static(ql, qr, qt), gy, gz, 0.0, 0.0)
        assert ne.status is ZmpStatus.OK
        assert ne.zmp_y_m == pytest.approx(com[1], abs=1e-12)
        assert ne.normal_force_n == pytest.approx(MODEL.mass_kg * G, rel=1e-12)


def test_static_incline_zmp_on_gravity_line_through_com() -> None:
    """phi > 0: the left side is uphill, gravity in S is g (0, -sin phi, -cos phi): the ZMP is where
    the vertical through the COM meets the snow plane."""
    for phi in (-0.3, -0.1, 0.05, 0.2):
        gy, gz = lateral_gravity(phi)
        gravity = np.array([0.0, -G * math.sin(phi), -G * math.cos(phi)])
        for ql, qr, qt in _poses(20, 3):
            com = layout(CFG.robot, CFG.ski, ql, qr, qt).com_total
            s = -com[2] / gravity[2]                     # com + s gravity lies on z = 0
            expected = com[1] + s * gravity[1]
            ne = newton_euler(MODEL, _static(ql, qr, qt), gy, gz, 0.0, 0.0)
            assert ne.zmp_y_m == pytest.approx(expected, abs=1e-12)


def test_steady_turn_rigid_body() -> None:
    """Uniform radial acceleration a_c (kappa -> 0 at fixed v^2 kappa): y_ZMP = y_G - h a_c / g exactly;
    leaning the whole robot by atan(a_c / g) puts the ZMP back on the pivot."""
    gy, gz = lateral_gravity(0.0)
    for a_c in (-4.0, -1.5, 0.7, 2.5, 5.0):
        for ql, qr, qt in _poses(10, 4):
            com = layout(CFG.robot, CFG.ski, ql, qr, qt).com_total
            ne = newton_euler(MODEL, _static(ql, qr, qt), gy, gz, a_c, 0.0)
            assert ne.zmp_y_m == pytest.approx(com[1] - com[2] * a_c / G, abs=1e-12)
        lean = math.atan(a_c / G)
        d = 0.5 * MODEL.spacing_m * math.tan(lean)
        ne = newton_euler(MODEL, _static(-d, d, 0.0), gy, gz, a_c, 0.0)
        assert ne.zmp_y_m == pytest.approx(0.0, abs=1e-12)


def test_per_body_radius_moves_zmp_like_eq4() -> None:
    """Eq. (4): a_ri = v^2 / R_i, R_i = 1/kappa - y_i. Against a direct sum over the independent layout."""
    gy, gz = lateral_gravity(0.0)
    for kappa in (-0.15, -0.05, 0.1, 0.2):
        v = 4.0
        for ql, qr, qt in _poses(10, 5):
            ref = layout(CFG.robot, CFG.ski, ql, qr, qt)
            a = v * v / (1.0 / kappa - ref.com[:, 1])
            expected = float((ref.mass * (G * ref.com[:, 1] - a * ref.com[:, 2])).sum() / (ref.mass.sum() * G))
            ne = newton_euler(MODEL, _static(ql, qr, qt), gy, gz, v * v * kappa, kappa)
            assert ne.zmp_y_m == pytest.approx(expected, abs=1e-12)


def _random_state(rng: random.Random) -> PendulumState:
    vals = [rng.uniform(-1.0, 1.0) for _ in range(15)]
    vals[0] = rng.uniform(-0.7, 0.7)
    vals[3] = RHO0 + rng.uniform(-0.05, 0.05)
    vals[6] = rng.uniform(-0.12, 0.12)
    vals[9] = rng.uniform(-0.12, 0.12)
    vals[12] = rng.uniform(-0.6, 0.6)
    return PendulumState(*vals)


def test_newton_euler_equals_closed_form() -> None:
    rng = random.Random(6)
    worst = 0.0
    for _ in range(200):
        st = _random_state(rng)
        gy, gz = lateral_gravity(rng.uniform(-0.35, 0.35), rng.uniform(0.0, 0.3))
        radius = rng.choice((-1.0, 1.0)) * rng.uniform(5.0, 50.0)
        v = rng.uniform(0.0, 8.0)
        a_r = v * v / radius
        ne = newton_euler(MODEL, st, gy, gz, a_r, 1.0 / radius)
        cf = zmp_closed_form(MODEL, st, gy, gz, a_r, 1.0 / radius)
        assert ne.status is cf.status is ZmpStatus.OK
        worst = max(worst, abs(ne.zmp_y_m - cf.zmp_y_m))
    assert worst < 1e-9


def test_closed_form_accelerations_are_derivatives() -> None:
    """body_states' accelerations are the second time derivative of its positions (central differences)."""
    rng = random.Random(7)
    h = 1e-4
    for _ in range(20):
        st = _random_state(rng)

        def at(t: float, st: PendulumState = st) -> PendulumState:
            vals = list(st)
            for k in range(0, 15, 3):    # integrate each coordinate with its rate and acceleration
                q, dq, ddq = st[k], st[k + 1], st[k + 2]
                vals[k] = q + dq * t + 0.5 * ddq * t * t
                vals[k + 1] = dq + ddq * t
            return PendulumState(*vals)

        mid = body_states(MODEL, st)
        plus = body_states(MODEL, at(h))
        minus = body_states(MODEL, at(-h))
        for b0, bp, bm in zip(mid, plus, minus, strict=True):
            assert (bp.y_m - 2 * b0.y_m + bm.y_m) / h**2 == pytest.approx(b0.acc_y_mps2, abs=1e-5)
            assert (bp.z_m - 2 * b0.z_m + bm.z_m) / h**2 == pytest.approx(b0.acc_z_mps2, abs=1e-5)


def test_no_support() -> None:
    st = _static(0.0, 0.0, 0.0)
    assert newton_euler(MODEL, st, 0.0, -1.0, 0.0, 0.0).status is ZmpStatus.NO_SUPPORT
    assert zmp_closed_form(MODEL, st, 0.0, -1.0, 0.0, 0.0).status is ZmpStatus.NO_SUPPORT


@pytest.fixture(scope="module")
def chain() -> Iterator[tuple[int, int, list[str]]]:
    path = write_temp(lateral_chain_urdf(CFG.robot, CFG.ski), ".urdf")
    cid = p.connect(p.DIRECT)
    body = p.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    names = []
    for j in range(p.getNumJoints(body, physicsClientId=cid)):
        info = p.getJointInfo(body, j, physicsClientId=cid)
        if info[2] != p.JOINT_FIXED:
            names.append(info[1].decode())
    yield cid, body, names
    p.disconnect(cid)


def test_newton_euler_equals_pybullet_inverse_dynamics(chain: tuple[int, int, list[str]]) -> None:
    """Same fixed-base chain in pybullet (URDF written in the test, inertias from file): every joint force,
    the snow's reaction (two virtual prismatic joints) and its moment at O agree within 1e-6; so does
    the ZMP built from pybullet's root wrench, y = M_0x / F_z (eq. 13)."""
    cid, body, names = chain
    rng = random.Random(8)
    worst = 0.0
    for _ in range(60):
        st = _random_state(rng)
        gy, gz = lateral_gravity(rng.uniform(-0.35, 0.35), rng.uniform(0.0, 0.3))
        a_r = rng.uniform(-5.0, 5.0)   # uniform radial acceleration: pybullet folds it into gravity
        p.setGravity(0.0, -(gy + a_r), -gz, physicsClientId=cid)
        ne = newton_euler(MODEL, st, gy, gz, a_r, 0.0)
        joints = {"py": (0.0, 0.0, 0.0), "pz": (0.0, 0.0, 0.0), "edging": st[0:3],
                  "rho": (st.base_m - RHO0, st.base_rate_mps, st.base_acc_mps2),
                  "leg_left": st[6:9], "leg_right": st[9:12], "trunk": st[12:15]}
        tau = p.calculateInverseDynamics(body, [joints[n][0] for n in names], [joints[n][1] for n in names],
                                         [joints[n][2] for n in names], physicsClientId=cid)
        got = dict(zip(names, tau, strict=True))
        mine = {"py": ne.lateral_force_n, "pz": ne.normal_force_n, "edging": ne.pivot_moment_nm,
                "rho": ne.base_force_n, "leg_left": ne.leg_left_force_n, "leg_right": ne.leg_right_force_n,
                "trunk": ne.trunk_torque_nm}
        for n in names:
            worst = max(worst, abs(got[n] - mine[n]))
        m0x = -got["edging"]           # the revolute axis is -x
        assert m0x / got["pz"] == pytest.approx(ne.zmp_y_m, abs=1e-9)
    assert worst < 1e-6
