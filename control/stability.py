"""Stability of the skier in the lateral plane: the stability index, paper eq. (14), its support region,
and the trunk lean that would put the ZMP back on the most stable point.

    Phi = 1 - ((y_MSP - y_ZMP) / b_sr(q))^2                                                    (14)

The skis touch the snow along their contact lines, at y = +-spacing / (2 cos theta) in S (the sole
centre lines of ``control.lateral_model``): b_sr is half their distance, sqrt(s^2 + (l_r - l_l)^2) / 2,
and the most stable point (equal loads on both skis) is midway, y_MSP = 0. Phi = 1 there, 0 on a
contact line (one ski unloaded), negative outside (the skier tips over a ski).

Standing still in its joints (no joint motion), the robot's ZMP has a closed form (``static_zmp_y``,
eq. 7 without the dynamic terms); from it, ``static_balancing_trunk`` gives the trunk lean that puts
the ZMP on the MSP, and ``stable_edging`` bounds the edging by the standing-still index of the turn
it carves (eq. 2 gives the radial acceleration v^2 kappa(theta)): at low speed a large lean tips the
robot over its inner ski.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple

from autoski.config import SkiConfig
from autoski.skigeometry import carving_curvature
from control.lateral_model import LateralModel


class SupportRegion(NamedTuple):
    msp_y_m: float
    half_width_m: float


def support_region(model: LateralModel, leg_left_m: float, leg_right_m: float) -> SupportRegion:
    """Most stable point and half width of the stable region from the current leg geometry."""
    return SupportRegion(0.0, 0.5 * math.hypot(model.spacing_m, leg_right_m - leg_left_m))


def stability_index(zmp_y_m: float, region: SupportRegion) -> float:
    """Eq. (14)."""
    e = (region.msp_y_m - zmp_y_m) / region.half_width_m
    return 1.0 - e * e


class BalanceStatus(Enum):
    OK = "ok"
    CLIPPED = "clipped"          # the balancing lean exceeds the allowed trunk range
    UNREACHABLE = "unreachable"  # no trunk angle balances: the returned angle is the best effort


class TrunkBalance(NamedTuple):
    trunk_rad: float     # within +-limit
    needed_rad: float    # unclipped (best effort when unreachable)
    status: BalanceStatus


def static_zmp_y(model: LateralModel, edging_rad: float, trunk_rad: float, gravity_y_mps2: float,
                 gravity_z_mps2: float, radial_accel_mps2: float) -> float:
    """y_ZMP of the robot standing still in its joints (eq. 7 without joint motion), uniform a_r.

    The leg/ski pairs sit symmetrically about O (soles at +-s / (2 cos theta)), so the first moments
    are sum m y = A sin theta + m_t r sin psi and sum m z = A cos theta + m_t r cos psi with
    A = m_b rho + m_t (rho + h_b/2) + m_leg L + m_ski t, psi = theta + q2 (nominal rho).
    """
    rho = model.leg_length_m + 0.5 * model.base_height_m
    a1 = (model.base_mass_kg * rho + model.trunk_mass_kg * (rho + 0.5 * model.base_height_m)
          + 2.0 * (model.leg_mass_kg * 0.5 * model.leg_length_m + model.ski_mass_kg * model.ski_com_m))
    mr = model.trunk_mass_kg * model.trunk_com_m
    psi = edging_rad + trunk_rad
    my = a1 * math.sin(edging_rad) + mr * math.sin(psi)
    mz = a1 * math.cos(edging_rad) + mr * math.cos(psi)
    return (gravity_z_mps2 * my - (gravity_y_mps2 + radial_accel_mps2) * mz) / (model.mass_kg * gravity_z_mps2)


def stable_edging(model: LateralModel, ski: SkiConfig, edging_rad: float, speed_mps: float, depth_m: float,
                  gravity_y_mps2: float, gravity_z_mps2: float, index_floor: float) -> float:
    """The edging toward ``edging_rad`` whose standing-still index keeps ``index_floor`` on the turn's inner side.

    At low speed the radial acceleration v^2 kappa(theta) of the carved turn cannot hold a large lean:
    the ZMP moves toward the inner ski (DESIGN.md: the robot tips over an edge near 23 deg at
    standstill). With e(theta) = y_ZMP / b_sr along the turn's side and kappa(theta) from eq. (2), the
    result is ``edging_rad`` if e <= sqrt(1 - floor) there, otherwise the largest |theta| below it
    where e = sqrt(1 - floor) (bisection), or 0 when even flat skis do not reach it. The outer side
    (the lean short of the radial load) is the command's business, not capped here.
    """
    if edging_rad == 0.0 or index_floor <= -1.0:
        return edging_rad
    sgn = 1.0 if edging_rad > 0.0 else -1.0
    e_max = math.sqrt(max(0.0, 1.0 - index_floor))
    gy = sgn * gravity_y_mps2   # mirror a right turn onto a left one
    v2 = speed_mps * speed_mps
    half = 0.5 * model.spacing_m

    def excess(th: float) -> float:
        a_r = v2 * carving_curvature(ski, th, depth_m)
        y = static_zmp_y(model, th, 0.0, gy, gravity_z_mps2, a_r)
        return y * math.cos(th) / half - e_max

    hi = abs(edging_rad)
    if excess(hi) <= 0.0:
        return edging_rad
    lo = 0.0
    if excess(lo) > 0.0:
        return 0.0
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        if excess(mid) > 0.0:
            hi = mid
        else:
            lo = mid
    return sgn * lo


def static_balancing_trunk(model: LateralModel, edging_rad: float, gravity_y_mps2: float, gravity_z_mps2: float,
                           radial_accel_mps2: float, limit_rad: float) -> TrunkBalance:
    """The trunk angle that centres ``static_zmp_y`` (y = 0) at this edging: closed form.

    g_z (A sin theta + m_t r sin psi) = G (A cos theta + m_t r cos psi), G = g_y + a_r, gives
    sin(psi - beta) = -(A / (m_t r)) sin(theta - beta), beta = atan2(G, g_z), q2 = psi - theta.
    """
    rho = model.leg_length_m + 0.5 * model.base_height_m
    a1 = (model.base_mass_kg * rho + model.trunk_mass_kg * (rho + 0.5 * model.base_height_m)
          + 2.0 * (model.leg_mass_kg * 0.5 * model.leg_length_m + model.ski_mass_kg * model.ski_com_m))
    mr = model.trunk_mass_kg * model.trunk_com_m
    beta = math.atan2(gravity_y_mps2 + radial_accel_mps2, gravity_z_mps2)
    arg = -(a1 / mr) * math.sin(edging_rad - beta)
    status = BalanceStatus.OK
    if arg > 1.0:
        arg, status = 1.0, BalanceStatus.UNREACHABLE
    elif arg < -1.0:
        arg, status = -1.0, BalanceStatus.UNREACHABLE
    needed = beta + math.asin(arg) - edging_rad
    q2 = min(max(needed, -limit_rad), limit_rad)
    if q2 != needed and status is BalanceStatus.OK:
        status = BalanceStatus.CLIPPED
    return TrunkBalance(q2, needed, status)
