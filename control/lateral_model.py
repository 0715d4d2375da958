"""Lateral model of the skiing robot: the paper's double inverted pendulum (section 3.1, Fig. 8).

Link 1 runs from the point O on the snow midway between the skis to the trunk joint J; its angle
q1 is the edging theta (positive: leaning left, toward +y of the skier frame S), its length
l = leg_length + base_height stays constant while l_left + l_right = 2 leg_length. Link 2 is the
trunk, at q2 = trunk angle relative to link 1 (positive: leans left).

The bodies sit exactly where ``RobotConfig``'s URDF layout puts them. In the base frame (unit
vectors e_y, e_z of link 1, e_z = (sin theta, cos theta) in S's (y, z)):

- base COM B = rho e_z, rho = mean leg length + base_height/2 (= l - base_height/2 nominally);
- trunk joint J = B + base_height/2 e_z, trunk COM J + trunk_length/2 e_z(theta + q2);
- leg i (prismatic, axis -e_z, joint value q_i = l_i - leg_length) attached at
  B +- spacing/2 e_y - base_height/2 e_z; its sole at attach - l_i e_z, its COM leg_length/2 above
  the sole, the ski's COM ski_thickness/2 above the sole.

With theta = atan((l_r - l_l) / spacing) (the paper's IK) both soles lie on the snow at
y = +-spacing / (2 cos theta): the legs and skis slide along link 1 as the edging changes, so link 1
is not one rigid body. The Newton-Euler pass (``control.zmp``) therefore treats it as what it is, a
small tree pinned at O: a revolute joint (theta), a prismatic joint along e_z (rho, constant when l
is), the two prismatic legs with their skis, and the revolute trunk. ``PendulumState`` holds these
coordinates; ``pendulum_state`` builds them from the measured leg and trunk joints.

Modelling choices (documented, not hidden): the pivot O is the midpoint of the two sole centre lines
(the origin of S, as in the simulator's truth), and the pendulum is computed about it, as in the
paper's Fig. 8. The skis do not touch the snow there: an edged ski stands on its low edge, so each
contact line lies (w/2) cos theta toward the low side of its sole centre line and O stands
(w/2) sin|theta| above the snow (w = ``ski_width_m``, the waist). Near theta = 0 the flat ski's load
spreads over its width; the contact offset grows smoothly from 0 and saturates at the edge within
about ``edge_contact_rad`` (``edge_contact``). ``control.stability`` turns this into the support
region and moves the pivot's ZMP down onto the snow. The penetration depth is neglected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import NamedTuple

from autoski.foundation.physics import box_inertia_kgm2
from autoski.foundation.records import RobotConfig, SkiConfig

DEFAULT_EDGE_CONTACT_RAD = math.radians(1.2)  # measured in the simulator: the ski is on its edge past ~1.2 deg


@dataclass(frozen=True, slots=True)
class LateralModel:
    """Geometry, masses and lateral inertias (about each body's COM, axis x) of the lateral pendulum."""

    spacing_m: float
    leg_length_m: float
    base_height_m: float
    leg_stroke_m: float
    trunk_com_m: float
    ski_com_m: float
    base_mass_kg: float
    leg_mass_kg: float
    ski_mass_kg: float
    trunk_mass_kg: float
    base_inertia_kgm2: float
    leg_inertia_kgm2: float
    ski_inertia_kgm2: float
    trunk_inertia_kgm2: float
    trunk_range_rad: float
    ski_width_m: float = 0.0
    edge_contact_rad: float = DEFAULT_EDGE_CONTACT_RAD
    # derived once (the standing-still ZMP of ``control.stability`` runs several times a tick)
    link1_moment_kgm: float = field(init=False, repr=False, compare=False)
    trunk_moment_kgm: float = field(init=False, repr=False, compare=False)
    total_mass_kg: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rho = self.leg_length_m + 0.5 * self.base_height_m
        # A = m_b rho + m_t (rho + h_b/2) + m_leg L + m_ski t: link 1's first mass moment about O (nominal rho)
        a1 = (self.base_mass_kg * rho + self.trunk_mass_kg * (rho + 0.5 * self.base_height_m)
              + 2.0 * (self.leg_mass_kg * 0.5 * self.leg_length_m + self.ski_mass_kg * self.ski_com_m))
        object.__setattr__(self, "link1_moment_kgm", a1)
        object.__setattr__(self, "trunk_moment_kgm", self.trunk_mass_kg * self.trunk_com_m)
        object.__setattr__(self, "total_mass_kg", self.link1_mass_kg + self.trunk_mass_kg)

    @classmethod
    def from_config(cls, robot: RobotConfig, ski: SkiConfig,
                    edge_contact_rad: float = DEFAULT_EDGE_CONTACT_RAD) -> LateralModel:
        """The model of the robot the simulator builds (same boxes, same masses, same offsets).

        ``edge_contact_rad``: the edging over which a flat ski rolls onto its edge (``edge_contact``).
        """
        base_i = box_inertia_kgm2(robot.base_mass_kg, robot.base_length_m, robot.base_width_m,
                                  robot.base_height_m)[0]
        leg_i = box_inertia_kgm2(robot.leg_mass_kg, robot.leg_width_m, robot.leg_width_m, robot.leg_length_m)[0]
        ski_i = box_inertia_kgm2(robot.ski_mass_kg, ski.length_m, ski.waist_width_m, ski.thickness_m)[0]
        trunk_i = box_inertia_kgm2(robot.trunk_mass_kg, robot.trunk_depth_m, robot.trunk_width_m,
                                   robot.trunk_length_m)[0]
        return cls(
            spacing_m=robot.leg_spacing_m,
            leg_length_m=robot.leg_length_m,
            base_height_m=robot.base_height_m,
            leg_stroke_m=robot.leg_stroke_m,
            trunk_com_m=robot.trunk_com_above_joint_m,
            ski_com_m=0.5 * ski.thickness_m,
            base_mass_kg=robot.base_mass_kg,
            leg_mass_kg=robot.leg_mass_kg,
            ski_mass_kg=robot.ski_mass_kg,
            trunk_mass_kg=robot.trunk_mass_kg,
            base_inertia_kgm2=base_i,
            leg_inertia_kgm2=leg_i,
            ski_inertia_kgm2=ski_i,
            trunk_inertia_kgm2=trunk_i,
            trunk_range_rad=math.radians(robot.trunk_range_deg),
            ski_width_m=ski.waist_width_m,
            edge_contact_rad=edge_contact_rad,
        )

    @property
    def pendulum_length_m(self) -> float:
        """The paper's l: trunk joint to the snow midway between the skis."""
        return self.leg_length_m + self.base_height_m

    @property
    def mass_kg(self) -> float:
        return self.link1_mass_kg + self.trunk_mass_kg

    @property
    def link1_mass_kg(self) -> float:
        """Base, both legs and both skis: the first link of the double pendulum."""
        return self.base_mass_kg + 2.0 * (self.leg_mass_kg + self.ski_mass_kg)

    @property
    def max_edging_rad(self) -> float:
        """Edging reachable within the leg stroke: atan(2 stroke / spacing)."""
        return math.atan2(2.0 * self.leg_stroke_m, self.spacing_m)


class PendulumState(NamedTuple):
    """Joint coordinates of the pinned lateral tree, with rates and accelerations (SI, lean-left positive).

    ``base_m`` is rho, the distance from O to the base COM along link 1.
    """

    edging_rad: float
    edging_rate_radps: float
    edging_acc_radps2: float
    base_m: float
    base_rate_mps: float
    base_acc_mps2: float
    leg_left_m: float
    leg_left_rate_mps: float
    leg_left_acc_mps2: float
    leg_right_m: float
    leg_right_rate_mps: float
    leg_right_acc_mps2: float
    trunk_rad: float
    trunk_rate_radps: float
    trunk_acc_radps2: float


def pendulum_state(model: LateralModel,
                   leg_left_m: float, leg_right_m: float, trunk_rad: float,
                   leg_left_rate_mps: float = 0.0, leg_right_rate_mps: float = 0.0, trunk_rate_radps: float = 0.0,
                   leg_left_acc_mps2: float = 0.0, leg_right_acc_mps2: float = 0.0,
                   trunk_acc_radps2: float = 0.0) -> PendulumState:
    """The tree coordinates of the robot standing on both skis, from its three joints (forward kinematics).

    theta = atan(u), u = (q_r - q_l) / spacing; rho = leg_length + (q_l + q_r)/2 + base_height/2.
    """
    s = model.spacing_m
    u = (leg_right_m - leg_left_m) / s
    du = (leg_right_rate_mps - leg_left_rate_mps) / s
    ddu = (leg_right_acc_mps2 - leg_left_acc_mps2) / s
    w = 1.0 / (1.0 + u * u)
    return PendulumState(
        math.atan(u), du * w, ddu * w - 2.0 * u * du * du * w * w,
        model.leg_length_m + 0.5 * (leg_left_m + leg_right_m) + 0.5 * model.base_height_m,
        0.5 * (leg_left_rate_mps + leg_right_rate_mps), 0.5 * (leg_left_acc_mps2 + leg_right_acc_mps2),
        leg_left_m, leg_left_rate_mps, leg_left_acc_mps2,
        leg_right_m, leg_right_rate_mps, leg_right_acc_mps2,
        trunk_rad, trunk_rate_radps, trunk_acc_radps2,
    )


def edging_for_legs(model: LateralModel, leg_left_m: float, leg_right_m: float) -> float:
    """Forward kinematics: theta = atan((l_r - l_l) / spacing)."""
    return math.atan2(leg_right_m - leg_left_m, model.spacing_m)


class IkStatus(Enum):
    OK = "ok"
    CLIPPED = "clipped"  # the edging asked for exceeds the leg stroke; the legs go to the limit


class LegTargets(NamedTuple):
    """Joint values (q = l - leg_length) of the two legs for an edging, with l kept constant."""

    leg_left_m: float
    leg_right_m: float
    edging_rad: float
    status: IkStatus


def leg_offset_for_edging(model: LateralModel, edging_rad: float) -> float:
    """delta = (spacing/2) tan(theta): the right leg's extension, the left leg's flexion (no clipping)."""
    return 0.5 * model.spacing_m * math.tan(edging_rad)


def legs_for_edging(model: LateralModel, edging_rad: float) -> LegTargets:
    """Inverse kinematics: l_r - l_l = spacing tan(theta), l_l + l_r = 2 leg_length, within the stroke."""
    lim = model.max_edging_rad
    status = IkStatus.OK
    if edging_rad > lim:
        edging_rad, status = lim, IkStatus.CLIPPED
    elif edging_rad < -lim:
        edging_rad, status = -lim, IkStatus.CLIPPED
    d = leg_offset_for_edging(model, edging_rad)
    d = min(max(d, -model.leg_stroke_m), model.leg_stroke_m)
    return LegTargets(-d, d, edging_rad, status)


class EdgeContact(NamedTuple):
    """Where an edged ski touches the snow, relative to its sole centre line (S frame, lean-left positive).

    ``offset_y_m``: lateral shift of the contact line, toward the low side (the sign of theta);
    ``lift_m``: height of the sole centre line (and of the pivot O) above the snow (>= 0).
    """

    offset_y_m: float
    lift_m: float


def edge_contact(model: LateralModel, edging_rad: float) -> EdgeContact:
    """The low edge's offset from the sole centre: (w/2) s(theta) (cos theta, sin theta).

    A ski edged by theta stands on its low edge, (w/2) (cos theta, -sin theta) from the sole centre
    along the tilted sole (w the waist width). A flat ski spreads its load over the width instead:
    the centre of pressure of a rigid sole on compliant snow moves linearly with theta until the high
    edge lifts off. s(x) = x / (1 + x^4)^(1/4), x = theta / edge_contact_rad, is odd, smooth, has slope
    1 at 0 and saturates at 1 (within 0.1 % at 4 edge_contact_rad): the simulator's contact (pybullet
    boxes on a soft plane, ~90 N per ski) shifts by 0.38, 0.78, 0.99 of w/2 at 0.48, 0.96, 1.41 deg, and
    sits on the edge from 2 deg on.
    """
    half = 0.5 * model.ski_width_m
    if half <= 0.0 or edging_rad == 0.0:
        return EdgeContact(0.0, 0.0)
    x = edging_rad / model.edge_contact_rad if model.edge_contact_rad > 0.0 else math.copysign(1e6, edging_rad)
    x2 = x * x
    sat = x / math.sqrt(math.sqrt(1.0 + x2 * x2))
    return EdgeContact(half * sat * math.cos(edging_rad), half * sat * math.sin(edging_rad))
