"""Curvature limits: the ski's tightest carve and the stability bound on the lateral acceleration.

DESIGN.md section 5: R >= the minimum carving radius and v^2 kappa bounded. The ski bound is Howe's radius,
paper eq. (2), at the controller's maximum edging (capped by the edging the leg stroke reaches) and the
nominal penetration depth d = ski load / snow stiffness (one ski carries half the robot's weight, 88 N;
capped like the simulator's, ``autoski.foundation.physics``): about 1/6.5 m. The stability bound is
a_lat / v^2 with a_lat = min(``planner.max_lateral_accel_mps2``, (1 - ``planner.speed.grip_margin``) x the snow's
edge grip x g): the edges hold no more than the grip, and past it the skis skid (sim/interaction.py). The bound in
force is the smaller; the target handed to ruckig is
clipped a little inside the bound taken at a slightly higher speed (``smoothing.speed_margin_mps``,
``smoothing.bound_shrink``), so that ruckig can brake the command when the speed grows and the bound shrinks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from autoski.foundation.physics import GRAVITY_MPS2, min_carving_radius_m, penetration_depth_m
from autoski.foundation.records import RobotConfig, SkiConfig, SnowConfig
from planning.config import PlannerConfig
from planning.messages import CommandLimits


def nominal_depth_m(robot: RobotConfig, snow: SnowConfig) -> float:
    """Penetration depth of one ski under half the robot's weight (capped like the simulator's)."""
    load_n = 0.5 * robot.mass_kg * GRAVITY_MPS2
    return penetration_depth_m(snow, load_n)


def ski_kappa_max_1pm(*, robot: RobotConfig, ski: SkiConfig, snow: SnowConfig, max_edging_rad: float) -> float:
    """1 / Howe's radius at the maximum edging: the tightest curvature the ski carves. ``max_edging_rad`` is the
    controller's maximum edging; the edging the leg stroke reaches caps it."""
    edging = min(max_edging_rad, robot.max_edging_rad)
    return 1.0 / min_carving_radius_m(ski, edging, nominal_depth_m(robot, snow))


def lateral_accel_bound_mps2(planner: PlannerConfig, snow: SnowConfig) -> float:
    """min(stability bound, (1 - grip margin) x edge grip x g): the v^2 kappa the planner allows on this snow."""
    return min(planner.max_lateral_accel_mps2, (1.0 - planner.speed.grip_margin) * snow.edge_grip * GRAVITY_MPS2)


@dataclass(frozen=True)
class CurvatureBounds:
    """The configured limits; ``at_speed`` gives the ones in force at a speed."""

    kappa_ski_max_1pm: float
    lateral_accel_max_mps2: float
    speed_margin_mps: float
    bound_shrink: float
    rate_max_1pmps: float
    accel_max_1pmps2: float
    jerk_max_1pmps3: float

    @staticmethod
    def from_config(planner: PlannerConfig, *, robot: RobotConfig, ski: SkiConfig, snow: SnowConfig,
                    max_edging_rad: float) -> CurvatureBounds:
        """The bounds of ``planner`` (and its smoothing) for this robot, ski and snow; ``max_edging_rad``: the
        controller's maximum edging."""
        sm = planner.smoothing
        return CurvatureBounds(ski_kappa_max_1pm(robot=robot, ski=ski, snow=snow, max_edging_rad=max_edging_rad),
                               lateral_accel_bound_mps2(planner, snow), sm.speed_margin_mps, sm.bound_shrink,
                               sm.max_rate_1pmps, sm.max_accel_1pmps2, sm.max_jerk_1pmps3)

    @property
    def stability_speed_mps(self) -> float:
        """The speed above which the stability bound, not the ski, limits the curvature: sqrt(a_lat / kappa_ski)."""
        return math.sqrt(self.lateral_accel_max_mps2 / self.kappa_ski_max_1pm)

    def kappa_max_1pm(self, speed_mps: float) -> float:
        """min(ski bound, a_lat / v^2)."""
        v2 = speed_mps * speed_mps
        if v2 * self.kappa_ski_max_1pm <= self.lateral_accel_max_mps2:
            return self.kappa_ski_max_1pm
        return self.lateral_accel_max_mps2 / v2

    def at_speed(self, speed_mps: float) -> CommandLimits:
        v = abs(speed_mps)
        vb = v + self.speed_margin_mps
        return CommandLimits(
            kappa_max_1pm=self.kappa_max_1pm(v),
            kappa_ski_max_1pm=self.kappa_ski_max_1pm,
            lateral_accel_max_mps2=self.lateral_accel_max_mps2,
            speed_for_bound_mps=vb,
            target_bound_1pm=(1.0 - self.bound_shrink) * self.kappa_max_1pm(vb),
            rate_max_1pmps=self.rate_max_1pmps,
            accel_max_1pmps2=self.accel_max_1pmps2,
            jerk_max_1pmps3=self.jerk_max_1pmps3,
        )

    def along_line(self, x0_m: float, speed_mps: float, speed_rate_mps2: float, fraction: float = 1.0,
                   ) -> Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]:
        """``fraction`` of the target bound expected at points x ahead: v(x)^2 = v^2 + 2 a (x - x0), a >= 0 the
        speed's rate."""
        v2 = speed_mps * speed_mps
        a = max(speed_rate_mps2, 0.0)
        scale = fraction * (1.0 - self.bound_shrink)

        def bound(xs: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
            v = np.sqrt(v2 + 2.0 * a * np.maximum(xs - x0_m, 0.0)) + self.speed_margin_mps
            lat = self.lateral_accel_max_mps2 / np.maximum(v * v, 1e-12)
            return scale * np.minimum(lat, self.kappa_ski_max_1pm)

        return bound

    def along_profile(self, profile_x_m: npt.NDArray[np.float64], profile_speed_mps: npt.NDArray[np.float64],
                      fraction: float = 1.0) -> Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]:
        """``fraction`` of the target bound at points x ahead at the speeds predicted there (``profile_speed_mps``
        at the increasing ``profile_x_m``, held beyond its ends)."""
        scale = fraction * (1.0 - self.bound_shrink)
        px = np.asarray(profile_x_m, dtype=float)
        pv = np.asarray(profile_speed_mps, dtype=float)

        def bound(xs: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
            v = np.interp(xs, px, pv) + self.speed_margin_mps
            lat = self.lateral_accel_max_mps2 / np.maximum(v * v, 1e-12)
            return np.asarray(scale * np.minimum(lat, self.kappa_ski_max_1pm), dtype=np.float64)

        return bound
