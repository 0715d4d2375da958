"""Inverse of the skier-snow interaction model: the edging that carves a commanded curvature (paper eq. 2).

    r_Howe = L^2 / (8 [ (W_S + W_T - 2 W_W) / (4 cos theta) + d sin theta ])                  (2)

The forward model is ``autoski.foundation.physics.carving_curvature`` (the simulator's truth uses the same
function): Howe above 5 deg, curvature linear in theta below. ``edging_for_curvature_fast`` solves the
same equation as ``autoski.foundation.physics.edging_for_curvature`` (the tests hold them within 1e-9 rad) by
a bracketed Newton iteration instead of a 60-step bisection (about 2 us instead of 23 us: the control
tick budget is 100 us). The penetration depth d comes from the nominal ski load, the robot's weight and
radial load shared equally by the two skis, over the snow stiffness, capped at ``max_penetration_m``
(``autoski.foundation.physics.penetration_depth_m``, the simulator's own).
"""

from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple

from autoski.foundation.physics import (
    INVERSE_REGION_RAD,
    carving_curvature,
    edging_for_curvature,
    howe_radius_m,
    penetration_depth_m,
)
from autoski.foundation.records import SkiConfig, SnowConfig


def ski_penetration_m(snow: SnowConfig, mass_kg: float, normal_accel_mps2: float, radial_accel_mps2: float) -> float:
    """d = (nominal load of one ski) / stiffness, capped: the load is half of m |(g_n, a_r)|."""
    load_n = 0.5 * mass_kg * math.hypot(normal_accel_mps2, radial_accel_mps2)
    return penetration_depth_m(snow, load_n)


def edging_for_curvature_fast(ski: SkiConfig, kappa_1pm: float, depth_m: float, max_edging_rad: float) -> float:
    """The signed edging carving ``kappa_1pm`` with penetration ``depth_m``, clipped at ``max_edging_rad``.

    Same result as ``autoski.foundation.physics.edging_for_curvature``. Above 5 deg it solves
    f(theta) = c / cos theta + d sin theta - L^2 |kappa| / 8 = 0 (c the sidecut depth), f increasing on
    (0, pi/2), by Newton steps from the d = 0 root (where f >= 0), kept inside a bisection bracket.
    """
    target = abs(kappa_1pm)
    if target == 0.0:
        return 0.0
    k5 = 1.0 / howe_radius_m(ski, INVERSE_REGION_RAD, depth_m)
    if target <= k5:
        return math.copysign(min(INVERSE_REGION_RAD * target / k5, max_edging_rad), kappa_1pm)
    if target >= abs(carving_curvature(ski, max_edging_rad, depth_m)):
        return math.copysign(max_edging_rad, kappa_1pm)
    cdepth = ski.sidecut_depth_m
    rhs = ski.length_m * ski.length_m * target / 8.0
    lo, hi = INVERSE_REGION_RAD, max_edging_rad
    th = math.acos(cdepth / rhs) if rhs > cdepth else hi
    th = min(max(th, lo), hi)
    for _ in range(40):
        ct = math.cos(th)
        st = math.sin(th)
        f = cdepth / ct + depth_m * st - rhs
        if f > 0.0:
            hi = th
        else:
            lo = th
        step = f / (cdepth * st / (ct * ct) + depth_m * ct)
        nxt = th - step
        if not lo < nxt < hi:
            nxt = 0.5 * (lo + hi)
        if abs(nxt - th) < 1e-13:
            th = nxt
            break
        th = nxt
    else:  # pragma: no cover - Newton with bracketing converges in a handful of steps
        return edging_for_curvature(ski, kappa_1pm, depth_m, max_edging_rad)
    return math.copysign(th, kappa_1pm)


class EdgingStatus(Enum):
    OK = "ok"
    SATURATED = "saturated"  # the command asks for more than the maximum edging


class EdgingCommand(NamedTuple):
    edging_rad: float
    depth_m: float
    status: EdgingStatus


class InverseInteractionModel:
    """Curvature command to edging: the inverse of eq. (2) for this ski, snow and robot mass."""

    def __init__(self, ski: SkiConfig, snow: SnowConfig, mass_kg: float, max_edging_rad: float) -> None:
        self.ski = ski
        self.snow = snow
        self.mass_kg = mass_kg
        self.max_edging_rad = max_edging_rad

    def edging(self, kappa_1pm: float, speed_mps: float, normal_accel_mps2: float) -> EdgingCommand:
        """The edging for ``kappa_1pm`` at ``speed_mps`` (the radial load v^2 kappa deepens the ski's cut)."""
        depth = ski_penetration_m(self.snow, self.mass_kg, normal_accel_mps2, speed_mps * speed_mps * kappa_1pm)
        th = edging_for_curvature_fast(self.ski, kappa_1pm, depth, self.max_edging_rad)
        status = EdgingStatus.OK
        if kappa_1pm != 0.0 and abs(th) >= self.max_edging_rad:
            top = abs(carving_curvature(self.ski, self.max_edging_rad, depth))
            if abs(kappa_1pm) >= top:
                status = EdgingStatus.SATURATED
        return EdgingCommand(th, depth, status)
