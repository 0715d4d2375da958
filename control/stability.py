"""Stability of the skier in the lateral plane: the stability index, paper eq. (14), its support region,
the edging that balances a turn, and the trunk lean that puts the ZMP back on the most stable point.

    Phi = 1 - ((y_MSP - y_ZMP) / b_sr(q))^2                                                    (14)

Support region. The skis touch the snow along their contact lines. An edged ski stands on its low
edge (``control.lateral_model.edge_contact``): both contact lines lie (w/2) cos theta toward the low
side of the sole centre lines y = +-spacing / (2 cos theta) (w the ski's waist width; the shift fades
smoothly to 0 on flat skis). b_sr is half their distance, sqrt(s^2 + (l_r - l_l)^2) / 2 (the shift
is common to both skis), and the most stable point (equal loads) is midway:
y_MSP = (w/2) s(theta) cos theta, toward the turn's inside. Phi = 1 there, 0 on a contact line (one ski
unloaded), negative outside (the skier tips over a ski). On a 17 deg carve the MSP sits 3.2 cm inside
the sole midpoint; with the sole centre lines instead, a ZMP 7 cm toward the outer ski reads
Phi = 0.78 where the truth is 0.55.

ZMP on the snow. The lateral pendulum is computed about the pivot O, the sole midpoint, which stands
lift = (w/2) s(theta) sin theta above the snow. The snow's reaction (F_y, F_z) acts on the snow, so its
centre of pressure is y_ZMP = y_O - lift F_y / F_z (``zmp_on_snow``): a radial load pushes it outward.

Standing still in its joints (no joint motion), the robot's ZMP has a closed form (``static_zmp_y``
about O, eq. 7 without the dynamic terms; ``static_cop_y`` on the snow). From it:
- ``balanced_edging`` picks, within a curvature tolerance, the edging whose carve puts the upright
  robot's ZMP on the MSP (Howe's radius is nearly flat above 5 deg: at 5 m/s a 0.12 1/m turn carves
  with 11 deg, leaning short of its 3 m/s^2 radial load, or nearly balanced with 22 deg, 10 % tighter);
- ``stable_edging`` bounds the edging by the standing-still index of the turn it carves (eq. 2 gives
  the radial acceleration v^2 kappa(theta)): at low speed a large lean tips the robot over its inner ski;
- ``static_balancing_trunk`` gives the trunk lean that centres the ZMP on the MSP.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple

from autoski.foundation.physics import carving_curvature
from autoski.foundation.records import SkiConfig
from control.lateral_model import LateralModel, edge_contact


class SupportRegion(NamedTuple):
    msp_y_m: float
    half_width_m: float


def region_for_edging(model: LateralModel, edging_rad: float) -> SupportRegion:
    """Most stable point and half width of the stable region of the robot standing at ``edging_rad``."""
    return SupportRegion(edge_contact(model, edging_rad).offset_y_m, 0.5 * model.spacing_m / math.cos(edging_rad))


def support_region(model: LateralModel, leg_left_m: float, leg_right_m: float) -> SupportRegion:
    """Most stable point and half width of the stable region from the current leg geometry (edge contact)."""
    dl = leg_right_m - leg_left_m
    theta = math.atan2(dl, model.spacing_m)
    return SupportRegion(edge_contact(model, theta).offset_y_m, 0.5 * math.hypot(model.spacing_m, dl))


def stability_index(zmp_y_m: float, region: SupportRegion) -> float:
    """Eq. (14)."""
    e = (region.msp_y_m - zmp_y_m) / region.half_width_m
    return 1.0 - e * e


def zmp_on_snow(zmp_pivot_y_m: float, edging_rad: float, model: LateralModel, lateral_over_normal: float) -> float:
    """The centre of pressure on the snow from the ZMP about the pivot O (lift above the snow).

    The reaction's moment about O is -lift F_y - y_ZMP F_z, so y_ZMP = y_O - lift F_y / F_z.
    """
    return zmp_pivot_y_m - edge_contact(model, edging_rad).lift_m * lateral_over_normal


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
    """y_ZMP about the pivot O of the robot standing still in its joints (eq. 7 without joint motion), uniform a_r.

    The leg/ski pairs sit symmetrically about O (soles at +-s / (2 cos theta)), so the first moments
    are sum m y = A sin theta + m_t r sin psi and sum m z = A cos theta + m_t r cos psi with
    A = m_b rho + m_t (rho + h_b/2) + m_leg L + m_ski t, psi = theta + q2 (nominal rho).
    """
    a1 = model.link1_moment_kgm
    mr = model.trunk_moment_kgm
    psi = edging_rad + trunk_rad
    my = a1 * math.sin(edging_rad) + mr * math.sin(psi)
    mz = a1 * math.cos(edging_rad) + mr * math.cos(psi)
    return (gravity_z_mps2 * my - (gravity_y_mps2 + radial_accel_mps2) * mz) / (model.total_mass_kg * gravity_z_mps2)


def static_cop_y(model: LateralModel, edging_rad: float, trunk_rad: float, gravity_y_mps2: float,
                 gravity_z_mps2: float, radial_accel_mps2: float) -> float:
    """``static_zmp_y`` moved onto the snow (``zmp_on_snow``; at rest F_y / F_z = (g_y + a_r) / g_z)."""
    y = static_zmp_y(model, edging_rad, trunk_rad, gravity_y_mps2, gravity_z_mps2, radial_accel_mps2)
    return zmp_on_snow(y, edging_rad, model, (gravity_y_mps2 + radial_accel_mps2) / gravity_z_mps2)


def static_offset(model: LateralModel, edging_rad: float, trunk_rad: float, lateral_mps2: float,
                  gravity_z_mps2: float) -> float:
    """e = (y_ZMP - y_MSP) / b_sr of the robot standing still (``static_cop_y``; eq. 14 is 1 - e^2).

    ``lateral_mps2`` = g_y + a_r. The same numbers as ``static_cop_y`` and ``region_for_edging``, written
    out once: the controller evaluates it at several states a tick.
    """
    c = math.cos(edging_rad)
    sn = math.sin(edging_rad)
    a1 = model.link1_moment_kgm
    mr = model.trunk_moment_kgm
    psi = edging_rad + trunk_rad
    y = ((gravity_z_mps2 * (a1 * sn + mr * math.sin(psi)) - lateral_mps2 * (a1 * c + mr * math.cos(psi)))
         / (model.total_mass_kg * gravity_z_mps2))
    half_w = 0.5 * model.ski_width_m
    if half_w > 0.0 and edging_rad != 0.0:
        x = edging_rad / model.edge_contact_rad
        x2 = x * x
        h = half_w * x / math.sqrt(math.sqrt(1.0 + x2 * x2))
        y -= h * (sn * lateral_mps2 / gravity_z_mps2 + c)     # onto the snow, minus the MSP
    return y * c / (0.5 * model.spacing_m)


def trunk_sensitivity(model: LateralModel, edging_rad: float, lateral_mps2: float, gravity_z_mps2: float) -> float:
    """d e / d q2 at q2 = 0 of ``static_offset``: (m_t r / m) (cos theta + (G / g_z) sin theta) / b_sr (> 0)."""
    c = math.cos(edging_rad)
    return (model.trunk_moment_kgm / model.total_mass_kg * (c + lateral_mps2 / gravity_z_mps2 * math.sin(edging_rad))
            * c / (0.5 * model.spacing_m))


def static_index(model: LateralModel, edging_rad: float, trunk_rad: float, gravity_y_mps2: float,
                 gravity_z_mps2: float, radial_accel_mps2: float) -> float:
    """Eq. (14) of the robot standing still in its joints at this edging, trunk and radial acceleration."""
    e = static_offset(model, edging_rad, trunk_rad, gravity_y_mps2 + radial_accel_mps2, gravity_z_mps2)
    return 1.0 - e * e


def _inward_excess(model: LateralModel, ski: SkiConfig, th: float, v2: float, depth_m: float, gy: float,
                   gz: float) -> float:
    """(y_ZMP - y_MSP) / b_sr of the upright robot carving a left turn at edging th > 0 (eq. 2's curvature)."""
    return static_offset(model, th, 0.0, gy + v2 * carving_curvature(ski, th, depth_m), gz)


def stable_edging(model: LateralModel, ski: SkiConfig, edging_rad: float, speed_mps: float, depth_m: float,
                  gravity_y_mps2: float, gravity_z_mps2: float, index_floor: float) -> float:
    """The edging toward ``edging_rad`` whose standing-still index keeps ``index_floor`` on the turn's inner side.

    At low speed the radial acceleration v^2 kappa(theta) of the carved turn cannot hold a large lean:
    the ZMP moves toward the inner ski (at standstill it reaches the inner ski's low edge at ~30 deg;
    DESIGN.md's "about 23 deg" is the sole centre line). With e(theta) = (y_ZMP - y_MSP) / b_sr along
    the turn's side (upright trunk, edge contact) and kappa(theta) from eq. (2), the result is
    ``edging_rad`` if e <= sqrt(1 - floor) there,
    otherwise the largest |theta| below it where e = sqrt(1 - floor) (bisection), or 0 when even flat
    skis do not reach it. The outer side (the lean short of the radial load) is the command's business,
    not capped here.
    """
    if edging_rad == 0.0 or index_floor <= -1.0:
        return edging_rad
    sgn = 1.0 if edging_rad > 0.0 else -1.0
    e_max = math.sqrt(max(0.0, 1.0 - index_floor))
    gy = sgn * gravity_y_mps2   # mirror a right turn onto a left one
    v2 = speed_mps * speed_mps

    def excess(th: float) -> float:
        return _inward_excess(model, ski, th, v2, depth_m, gy, gravity_z_mps2) - e_max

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


def balanced_edging(model: LateralModel, ski: SkiConfig, edging_min_rad: float, edging_max_rad: float,
                    speed_mps: float, depth_m: float, gravity_y_mps2: float, gravity_z_mps2: float) -> float:
    """The edging in [edging_min, edging_max] (same sign, |min| <= |max|) closest to balancing its own carve.

    Balanced: the upright robot's standing-still ZMP on the MSP, e(theta) = 0 (``stable_edging``'s e).
    e grows with the lean (about 0.55 m per rad of theta against 0.13 m of the slightly tighter carve
    at 6 m/s), so: e(min) >= 0, the gravity-dominated turn (low speed), keeps the least lean, min;
    e(max) <= 0, the radial load dominates even at max, takes max; otherwise the root (Illinois
    regula falsi, to 1e-4 rad).
    """
    if edging_min_rad == 0.0 or abs(edging_max_rad) <= abs(edging_min_rad):
        return edging_min_rad
    sgn = 1.0 if edging_min_rad > 0.0 else -1.0
    gy = sgn * gravity_y_mps2
    v2 = speed_mps * speed_mps
    gz = gravity_z_mps2
    a, b = abs(edging_min_rad), abs(edging_max_rad)
    fa = _inward_excess(model, ski, a, v2, depth_m, gy, gz)
    if fa >= 0.0:
        return edging_min_rad
    fb = _inward_excess(model, ski, b, v2, depth_m, gy, gz)
    if fb <= 0.0:
        return edging_max_rad
    side = 0
    c = a
    for _ in range(30):
        c = (a * fb - b * fa) / (fb - fa)
        fc = _inward_excess(model, ski, c, v2, depth_m, gy, gz)
        if fc > 0.0:
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
        if b - a < 1e-4 or fc == 0.0:
            break
    return sgn * c


def static_balancing_trunk(model: LateralModel, edging_rad: float, gravity_y_mps2: float, gravity_z_mps2: float,
                           radial_accel_mps2: float, limit_rad: float) -> TrunkBalance:
    """The trunk angle that puts ``static_cop_y`` on the MSP at this edging: closed form.

    With G = g_y + a_r, R = |(g_z, G)|, beta = atan2(G, g_z) and the target Y of the ZMP about O
    (the MSP plus lift G / g_z), g_z (A sin theta + m_t r sin psi) - G (A cos theta + m_t r cos psi)
    = m g_z Y gives sin(psi - beta) = (m g_z Y / R - A sin(theta - beta)) / (m_t r), q2 = psi - theta.
    """
    a1 = model.link1_moment_kgm
    mr = model.trunk_moment_kgm
    big_g = gravity_y_mps2 + radial_accel_mps2
    beta = math.atan2(big_g, gravity_z_mps2)
    ec = edge_contact(model, edging_rad)
    target = ec.offset_y_m + ec.lift_m * big_g / gravity_z_mps2
    r = math.hypot(gravity_z_mps2, big_g)
    arg = (model.total_mass_kg * gravity_z_mps2 * target / r - a1 * math.sin(edging_rad - beta)) / mr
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
