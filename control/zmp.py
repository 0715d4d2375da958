"""ZMP of the lateral pendulum on an inclined, turning snow plane: recursive Newton-Euler (paper eqs. 9-13)
and the closed form (eqs. 6-7).

Everything is planar in the (y, z) plane of the skier frame S (z the snow normal, y to the left);
angles, angular rates and moments are about the lean axis (-x: positive leans left), so
cross(a, b) = a_z b_y - a_y b_z. Each body i feels, per unit mass, its acceleration relative to S plus
the paper's g (minus gravity, expressed in S: ``lateral_gravity``) plus its radial acceleration
(eq. 4) a_ri = v^2 / R_i along +y, with R_i from the body's lateral offset y_i from the mid-ski point:
a_ri = a_r / (1 - kappa y_i), a_r = v^2 kappa the radial acceleration at the mid-ski point.

``newton_euler`` runs the forward pass (joint positions, velocities, accelerations from O outward
through the base, the legs with their skis and the trunk), then the backward pass (eqs. 9-10: the
force and moment each joint transmits, leaves to root). The root wrench (F_0, M_0) is the snow's
reaction; the ZMP is its by-product (eqs. 12-13): y_ZMP = M_0x / F_0z (M_0x about +x = minus the
lean-axis moment). The joint forces are those of the fixed-base chain (a pin at O), comparable to any
inverse-dynamics code.

``zmp_closed_form`` evaluates eq. (7) over the same bodies, with their accelerations from direct
(non-recursive) differentiation of their positions. Note on signs: eq. (7) as printed subtracts
sum (T_x)_i; the moment balance (5) gives y_ZMP = [sum m (z''+g_z) y - sum m (y''+g_y+a_r) z
+ sum (T_x)_i] / sum m (z''+g_z) (Kajita's form), which is what both functions implement (T_x is
about +x, i.e. minus I alpha_lean). The pybullet test confirms it. Eq. (13)'s x-component has the
mirrored misprint (x_ZMP = -M_0y / F_0z); only y matters here.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple

from autoski.foundation.physics import GRAVITY_MPS2
from control.lateral_model import LateralModel, PendulumState

_MIN_RADIUS_FACTOR = 0.1  # 1 - kappa y_i is floored here: no body at or beyond the turn centre


def lateral_gravity(phi_rad: float, slope_rad: float = 0.0, g_mps2: float = GRAVITY_MPS2) -> tuple[float, float]:
    """The paper's g (minus gravity) in S's (y, z): (g sin phi, g sqrt(1 - sin^2 phi - sin^2 slope)).

    phi > 0 when the snow rises toward +y (the skier's left is uphill): gravity then pulls toward -y.
    ``slope_rad`` is the snow's inclination along the skis (the fall-line share of gravity), which only
    shortens the normal component.
    """
    sp = math.sin(phi_rad)
    ss = math.sin(slope_rad)
    return g_mps2 * sp, g_mps2 * math.sqrt(max(0.0, 1.0 - sp * sp - ss * ss))


class ZmpStatus(Enum):
    OK = "ok"
    NO_SUPPORT = "no_support"  # the snow's normal force is not positive: the ZMP is undefined


class NewtonEulerResult(NamedTuple):
    """Root wrench, ZMP and joint forces of one Newton-Euler pass (S frame, lean-axis moments).

    ``pivot_moment_nm`` is M_0 about O (lean axis); the joint forces are those of the pinned chain:
    ``base_force_n`` along e_z at the virtual rho joint, the legs along their axes (-e_z),
    ``trunk_torque_nm`` about the trunk joint.
    """

    zmp_y_m: float
    status: ZmpStatus
    normal_force_n: float
    lateral_force_n: float
    pivot_moment_nm: float
    base_force_n: float
    leg_left_force_n: float
    leg_right_force_n: float
    trunk_torque_nm: float


def newton_euler(model: LateralModel, st: PendulumState, gravity_y_mps2: float, gravity_z_mps2: float,
                 radial_accel_mps2: float, kappa_1pm: float) -> NewtonEulerResult:
    """Recursive Newton-Euler over the pinned lateral tree; the ZMP from the root wrench (eqs. 9-13).

    Vectors are resolved in link 1's frame (components along e_y, e_z); plain floats, no allocation.
    ``gravity_*`` is the paper's g in S (``lateral_gravity``); ``radial_accel_mps2`` = v^2 kappa at the
    mid-ski point; ``kappa_1pm`` (signed curvature) spreads it over the bodies (eq. 4).
    """
    th = st.edging_rad
    c = math.cos(th)
    sn = math.sin(th)
    w = st.edging_rate_radps
    al = st.edging_acc_radps2
    w2 = w * w
    rho = st.base_m
    hb2 = 0.5 * model.base_height_m
    s2 = 0.5 * model.spacing_m
    L = model.leg_length_m
    L2 = 0.5 * L
    hs = L - model.ski_com_m
    # paper's g and the radial direction (+y of S) in link-1 coordinates
    GY = gravity_y_mps2 * c - gravity_z_mps2 * sn
    GZ = gravity_y_mps2 * sn + gravity_z_mps2 * c
    ar = radial_accel_mps2
    k = kappa_1pm

    def radial(y_s: float) -> float:
        d = 1.0 - k * y_s
        return ar / (d if d > _MIN_RADIUS_FACTOR else _MIN_RADIUS_FACTOR)

    # ---- forward pass -------------------------------------------------------------------------
    # pivot link (revolute theta at O), prismatic rho along e_z: the base COM B = rho e_z
    aBY = 2.0 * w * st.base_rate_mps + al * rho
    aBZ = st.base_acc_mps2 - w2 * rho
    # trunk joint J = B + hb/2 e_z
    jz = rho + hb2
    aJY = aBY + al * hb2
    aJZ = aBZ - w2 * hb2
    # trunk (revolute q2 at J): COM at J + r_t u_t, u_t = (sin q2, cos q2) in link-1 coordinates
    qt = st.trunk_rad
    st_ = math.sin(qt)
    ct = math.cos(qt)
    wt = w + st.trunk_rate_radps
    at = al + st.trunk_acc_radps2
    rt = model.trunk_com_m
    tY = rt * st_
    tZ = rt * ct
    atY = aJY + at * tZ - wt * wt * tY
    atZ = aJZ - at * tY - wt * wt * tZ
    # legs (prismatic along -e_z at B +- s/2 e_y - hb/2 e_z), each with its ski
    ql = st.leg_left_m
    qr = st.leg_right_m
    plZ = -hb2 - ql
    prZ = -hb2 - qr
    aPlY = aBY + al * plZ - w2 * s2 - 2.0 * w * st.leg_left_rate_mps
    aPlZ = aBZ - al * s2 - w2 * plZ - st.leg_left_acc_mps2
    aPrY = aBY + al * prZ + w2 * s2 - 2.0 * w * st.leg_right_rate_mps
    aPrZ = aBZ + al * s2 - w2 * prZ - st.leg_right_acc_mps2

    # ---- backward pass ------------------------------------------------------------------------
    # net force each body needs, m (a + g + a_r), and its Euler moment I alpha
    mt = model.trunk_mass_kg
    yS = tY * c + (jz + tZ) * sn
    a_i = radial(yS)
    ftY = mt * (atY + GY + a_i * c)
    ftZ = mt * (atZ + GZ + a_i * sn)
    MJ = model.trunk_inertia_kgm2 * at + tZ * ftY - tY * ftZ   # eq. (9), trunk on the base at J
    ml = model.leg_mass_kg
    ms = model.ski_mass_kg
    Ils = (model.leg_inertia_kgm2 + model.ski_inertia_kgm2) * al
    # left leg + ski
    zl = rho + plZ
    a_l = radial(s2 * c + (zl - L2) * sn)
    a_s = radial(s2 * c + (zl - hs) * sn)
    flY = ml * (aPlY - al * L2 + GY + a_l * c)
    flZ = ml * (aPlZ + w2 * L2 + GZ + a_l * sn)
    fsY = ms * (aPlY - al * hs + GY + a_s * c)
    fsZ = ms * (aPlZ + w2 * hs + GZ + a_s * sn)
    FlY = flY + fsY
    FlZ = flZ + fsZ
    Ml = Ils - L2 * flY - hs * fsY
    # right leg + ski
    zr = rho + prZ
    a_l = radial(-s2 * c + (zr - L2) * sn)
    a_s = radial(-s2 * c + (zr - hs) * sn)
    frY = ml * (aPrY - al * L2 + GY + a_l * c)
    frZ = ml * (aPrZ + w2 * L2 + GZ + a_l * sn)
    gsY = ms * (aPrY - al * hs + GY + a_s * c)
    gsZ = ms * (aPrZ + w2 * hs + GZ + a_s * sn)
    FrY = frY + gsY
    FrZ = frZ + gsZ
    Mr = Ils - L2 * frY - hs * gsY
    # base: eq. (10), everything above and below it lumped at B
    mb = model.base_mass_kg
    a_b = radial(rho * sn)
    FBY = mb * (aBY + GY + a_b * c) + ftY + FlY + FrY
    FBZ = mb * (aBZ + GZ + a_b * sn) + ftZ + FlZ + FrZ
    MB = (model.base_inertia_kgm2 * al + MJ + hb2 * ftY
          + Ml + plZ * FlY - s2 * FlZ
          + Mr + prZ * FrY + s2 * FrZ)
    # pin at O: the snow's reaction
    MO = MB + rho * FBY
    Fy = FBY * c + FBZ * sn
    Fz = -FBY * sn + FBZ * c
    if Fz > 1e-9:
        zmp, status = -MO / Fz, ZmpStatus.OK
    else:
        zmp, status = 0.0, ZmpStatus.NO_SUPPORT
    return NewtonEulerResult(zmp, status, Fz, Fy, MO, FBZ, -FlZ, -FrZ, MJ)


class BodyState(NamedTuple):
    """One rigid body of the lateral model in S: mass, lateral inertia, COM, its acceleration, lean acceleration."""

    mass_kg: float
    inertia_kgm2: float
    y_m: float
    z_m: float
    acc_y_mps2: float
    acc_z_mps2: float
    ang_acc_radps2: float


def body_states(model: LateralModel, st: PendulumState) -> tuple[BodyState, ...]:
    """Base, left leg, left ski, right leg, right ski, trunk: positions and accelerations in S.

    Direct differentiation: a point fixed at (a, b(t)) of link 1's frame accelerates by
    (2 b' w + b alpha - a w^2) e_y + (b'' - a alpha - b w^2) e_z; the trunk COM adds
    r_t (psi'' e_y(psi) - psi'^2 e_z(psi)), psi = theta + q2.
    """
    th = st.edging_rad
    c = math.cos(th)
    sn = math.sin(th)
    w = st.edging_rate_radps
    al = st.edging_acc_radps2
    hb2 = 0.5 * model.base_height_m
    s2 = 0.5 * model.spacing_m

    def point(a: float, b: float, db: float, ddb: float) -> tuple[float, float, float, float]:
        ay = 2.0 * db * w + b * al - a * w * w
        az = ddb - a * al - b * w * w
        return a * c + b * sn, -a * sn + b * c, ay * c + az * sn, -ay * sn + az * c

    rho, drho, ddrho = st.base_m, st.base_rate_mps, st.base_acc_mps2
    out: list[BodyState] = []
    y, z, ay, az = point(0.0, rho, drho, ddrho)
    out.append(BodyState(model.base_mass_kg, model.base_inertia_kgm2, y, z, ay, az, al))
    for side, q, dq, ddq in ((1.0, st.leg_left_m, st.leg_left_rate_mps, st.leg_left_acc_mps2),
                             (-1.0, st.leg_right_m, st.leg_right_rate_mps, st.leg_right_acc_mps2)):
        b_leg = rho - hb2 - q - 0.5 * model.leg_length_m
        y, z, ay, az = point(side * s2, b_leg, drho - dq, ddrho - ddq)
        out.append(BodyState(model.leg_mass_kg, model.leg_inertia_kgm2, y, z, ay, az, al))
        b_ski = rho - hb2 - q - model.leg_length_m + model.ski_com_m
        y, z, ay, az = point(side * s2, b_ski, drho - dq, ddrho - ddq)
        out.append(BodyState(model.ski_mass_kg, model.ski_inertia_kgm2, y, z, ay, az, al))
    jy, jz, ajy, ajz = point(0.0, rho + hb2, drho, ddrho)
    psi = th + st.trunk_rad
    dpsi = w + st.trunk_rate_radps
    ddpsi = al + st.trunk_acc_radps2
    r = model.trunk_com_m
    sp, cp = math.sin(psi), math.cos(psi)
    out.append(BodyState(model.trunk_mass_kg, model.trunk_inertia_kgm2,
                         jy + r * sp, jz + r * cp,
                         ajy + r * (ddpsi * cp - dpsi * dpsi * sp),
                         ajz + r * (-ddpsi * sp - dpsi * dpsi * cp), ddpsi))
    return tuple(out)


class ZmpResult(NamedTuple):
    zmp_y_m: float
    status: ZmpStatus


def zmp_closed_form(model: LateralModel, st: PendulumState, gravity_y_mps2: float, gravity_z_mps2: float,
                    radial_accel_mps2: float, kappa_1pm: float) -> ZmpResult:
    """Eq. (7) over the bodies of ``body_states``, with a_ri = a_r / (1 - kappa y_i) (eq. 4)."""
    num = 0.0
    den = 0.0
    for b in body_states(model, st):
        d = max(1.0 - kappa_1pm * b.y_m, _MIN_RADIUS_FACTOR)
        a_r = radial_accel_mps2 / d
        fz = b.mass_kg * (b.acc_z_mps2 + gravity_z_mps2)
        fy = b.mass_kg * (b.acc_y_mps2 + gravity_y_mps2 + a_r)
        t_x = -b.inertia_kgm2 * b.ang_acc_radps2     # I omega_dot about +x
        num += fz * b.y_m - fy * b.z_m + t_x
        den += fz
    if den > 1e-9:
        return ZmpResult(num / den, ZmpStatus.OK)
    return ZmpResult(0.0, ZmpStatus.NO_SUPPORT)
