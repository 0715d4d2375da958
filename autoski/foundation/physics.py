"""The physics the simulator's truth and the autonomy layers' models share: gravity, Howe's carving radius,
the snow's penetration depth, box inertias.

The foundation of autoski (DESIGN.md sections 2 and 4): the simulator's interaction model (the truth), the
controller's inverse model and the planner's curvature bound all call these functions with the same records,
so that they cannot drift apart.

Howe's formula, paper eq. (2), the carving radius of a ski edged at theta with penetration depth d:

    r_Howe = L^2 / (8 [ (W_S + W_T - 2 W_W) / (4 cos theta) + d sin theta ])          (2)

Below 5 deg of edging the paper lets the radius grow inversely with |theta| (skidding dominates there;
Howe's radius stays finite at 0 but the real radius is infinite), continuous at 5 deg. The sign carries the
turn direction: theta > 0 turns left (positive curvature). Curvature (1/R, signed) is used wherever a
straight line must be representable: ``carving_curvature`` is 0 at theta = 0.

The penetration depth d of eq. (2) grows with the ski's load F on a linear snow (DESIGN.md section 4):
d = min(F / k_snow, d_max) (``penetration_depth_m``).
"""

from __future__ import annotations

import math

from autoski.foundation.records import SkiConfig, SnowConfig

GRAVITY_MPS2 = 9.81
"""The magnitude of gravity (W: (0, 0, -9.81) m/s^2, DESIGN.md section 3)."""

INVERSE_REGION_RAD = math.radians(5.0)
"""Below this edging the radius grows inversely with |theta| (paper section 2.2), above it Howe's eq. (2)."""


def howe_radius_m(ski: SkiConfig, edging_rad: float, depth_m: float = 0.0) -> float:
    """Eq. (2) as printed, for any |theta| < 90 deg (no inverse region)."""
    th = abs(edging_rad)
    denom = 8.0 * (ski.sidecut_depth_m / math.cos(th) + depth_m * math.sin(th))
    return ski.length_m**2 / denom


def carving_curvature(ski: SkiConfig, edging_rad: float, depth_m: float = 0.0) -> float:
    """Signed curvature 1/R of the ski's track: Howe above 5 deg, linear in theta below (0 at 0)."""
    th = abs(edging_rad)
    if th >= INVERSE_REGION_RAD:
        k = 1.0 / howe_radius_m(ski, th, depth_m)
    else:
        k = (th / INVERSE_REGION_RAD) / howe_radius_m(ski, INVERSE_REGION_RAD, depth_m)
    return math.copysign(k, edging_rad) if edging_rad != 0.0 else 0.0


def carving_radius_m(ski: SkiConfig, edging_rad: float, depth_m: float = 0.0) -> float:
    """Unsigned radius; ``math.inf`` at zero edging."""
    k = abs(carving_curvature(ski, edging_rad, depth_m))
    return math.inf if k == 0.0 else 1.0 / k


def edging_for_curvature(ski: SkiConfig, kappa_1pm: float, depth_m: float, max_edging_rad: float) -> float:
    """Inverse of ``carving_curvature``: the signed edging that carves ``kappa_1pm``, clipped at the maximum.

    The curvature is monotonic in |theta| (the inverse region is linear; Howe's radius falls with
    theta for any d >= 0), so a bisection on [0, max] is exact to 1e-10 rad.
    """
    target = abs(kappa_1pm)
    if target == 0.0:
        return 0.0
    k5 = 1.0 / howe_radius_m(ski, INVERSE_REGION_RAD, depth_m)
    if target <= k5:
        th = INVERSE_REGION_RAD * target / k5
        return math.copysign(min(th, max_edging_rad), kappa_1pm)
    if target >= abs(carving_curvature(ski, max_edging_rad, depth_m)):
        return math.copysign(max_edging_rad, kappa_1pm)
    # Closed form: 8 (c / cos th + d sin th) = 1/k with c = sidecut depth; solve by bisection.
    lo, hi = INVERSE_REGION_RAD, max_edging_rad
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if 1.0 / howe_radius_m(ski, mid, depth_m) < target:
            lo = mid
        else:
            hi = mid
    return math.copysign(0.5 * (lo + hi), kappa_1pm)


def min_carving_radius_m(ski: SkiConfig, max_edging_rad: float, depth_m: float) -> float:
    """The tightest radius the ski carves: Howe's radius at the maximum edging."""
    return howe_radius_m(ski, max_edging_rad, depth_m)


def penetration_depth_m(snow: SnowConfig, load_n: float) -> float:
    """Depth d of eq. (2) of a ski pressed into the snow by ``load_n`` (N, >= 0): d = min(F / k_snow, d_max)."""
    return min(load_n / snow.stiffness_npm, snow.max_penetration_m)


def box_inertia_kgm2(mass_kg: float, sx_m: float, sy_m: float, sz_m: float) -> tuple[float, float, float]:
    """Principal inertias (Ixx, Iyy, Izz) of a uniform box: the URDF and the lateral model share them."""
    k = mass_kg / 12.0
    return (k * (sy_m**2 + sz_m**2), k * (sx_m**2 + sz_m**2), k * (sx_m**2 + sy_m**2))
