"""The robot's URDF, generated from ``RobotConfig`` and ``SkiConfig`` (DESIGN.md section 4, paper 2.1).

Links: ``base`` (7 kg), ``trunk`` (5.5 kg, revolute lean joint about x on top of the base),
``leg_left`` / ``leg_right`` (1.25 kg each, prismatic extension along -z of the base, the
parallelogram keeps the ski parallel to the base), ``ski_left`` / ``ski_right`` (1.5 kg each with
the binding, fixed to the legs). The layout is the one documented in ``RobotConfig``; the
controller's lateral model reads the same numbers. Inertias are uniform boxes from
``box_inertia_kgm2`` and must be loaded with ``URDF_USE_INERTIA_FROM_FILE``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autoski.foundation.physics import box_inertia_kgm2
from autoski.foundation.records import RobotConfig, SkiConfig

LINK_NAMES = ("trunk", "leg_left", "ski_left", "leg_right", "ski_right")  # pybullet link indices 0..4
JOINT_TRUNK, JOINT_LEG_LEFT, JOINT_SKI_LEFT, JOINT_LEG_RIGHT, JOINT_SKI_RIGHT = range(5)
SKI_LINKS = (JOINT_SKI_LEFT, JOINT_SKI_RIGHT)
ACTUATED = (JOINT_LEG_LEFT, JOINT_LEG_RIGHT, JOINT_TRUNK)

COLORS = {
    "base": (0.25, 0.25, 0.28, 1.0),
    "trunk": (0.95, 0.55, 0.10, 1.0),
    "leg": (0.55, 0.55, 0.60, 1.0),
    "ski": (0.10, 0.10, 0.12, 1.0),
}


@dataclass(frozen=True)
class RobotGeometry:
    """Derived positions (metres, in the base frame B) that the dynamics and the scene need."""

    leg_attach_left: tuple[float, float, float]
    leg_attach_right: tuple[float, float, float]
    trunk_joint: tuple[float, float, float]
    camera_in_trunk: tuple[float, float, float]
    stand_height_m: float  # base origin above the snow with both legs at nominal length

    @staticmethod
    def of(robot: RobotConfig, camera_mount_m: float) -> RobotGeometry:
        half = robot.leg_spacing_m / 2.0
        zb = -robot.base_height_m / 2.0
        return RobotGeometry(
            leg_attach_left=(0.0, half, zb),
            leg_attach_right=(0.0, -half, zb),
            trunk_joint=(0.0, 0.0, robot.base_height_m / 2.0),
            # at the front edge of the trunk's top, so that the trunk itself stays out of view
            camera_in_trunk=(robot.trunk_depth_m / 2.0 + 0.02, 0.0, robot.trunk_length_m + camera_mount_m),
            stand_height_m=robot.leg_length_m + robot.base_height_m / 2.0,
        )


def _inertial(mass: float, size: tuple[float, float, float], xyz: tuple[float, float, float]) -> str:
    ixx, iyy, izz = box_inertia_kgm2(mass, *size)
    return (f'<inertial><origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}"/><mass value="{mass:.6f}"/>'
            f'<inertia ixx="{ixx:.9f}" ixy="0" ixz="0" iyy="{iyy:.9f}" iyz="0" izz="{izz:.9f}"/></inertial>')


def _box(size: tuple[float, float, float], xyz: tuple[float, float, float], color: str | None,
         collision: bool) -> str:
    geom = f'<geometry><box size="{size[0]:.6f} {size[1]:.6f} {size[2]:.6f}"/></geometry>'
    origin = f'<origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}"/>'
    out = ""
    if color is not None:
        r, g, b, a = COLORS[color]
        out += f'<visual>{origin}{geom}<material name="{color}"><color rgba="{r} {g} {b} {a}"/></material></visual>'
    if collision:
        out += f"<collision>{origin}{geom}</collision>"
    return out


def robot_urdf(robot: RobotConfig, ski: SkiConfig) -> str:
    """The URDF text for ``robot`` on ``ski``."""
    geo = RobotGeometry.of(robot, 0.0)
    base_size = (robot.base_length_m, robot.base_width_m, robot.base_height_m)
    trunk_size = (robot.trunk_depth_m, robot.trunk_width_m, robot.trunk_length_m)
    leg_size = (robot.leg_width_m, robot.leg_width_m, robot.leg_length_m)
    # the leg's collision box stops short of the ski so that only the ski touches the snow when upright
    leg_col = (robot.leg_width_m, robot.leg_width_m, robot.leg_length_m - 0.06)
    ski_size = (ski.length_m, ski.waist_width_m, ski.thickness_m)
    trunk_lim = math.radians(robot.trunk_range_deg)
    parts = ['<?xml version="1.0"?>', '<robot name="autoski">']
    parts.append('<link name="base">' + _inertial(robot.base_mass_kg, base_size, (0, 0, 0))
                 + _box(base_size, (0, 0, 0), "base", True) + "</link>")
    trunk_com = (0.0, 0.0, robot.trunk_length_m / 2.0)
    parts.append('<link name="trunk">' + _inertial(robot.trunk_mass_kg, trunk_size, trunk_com)
                 + _box(trunk_size, trunk_com, "trunk", True) + "</link>")
    tj = geo.trunk_joint
    parts.append(
        f'<joint name="trunk" type="revolute"><parent link="base"/><child link="trunk"/>'
        f'<origin xyz="{tj[0]} {tj[1]} {tj[2]}"/><axis xyz="-1 0 0"/>'
        f'<limit lower="{-trunk_lim:.6f}" upper="{trunk_lim:.6f}" effort="{robot.trunk_torque_limit_nm}" '
        f'velocity="{robot.trunk_speed_limit_radps}"/></joint>')
    for side, attach in (("left", geo.leg_attach_left), ("right", geo.leg_attach_right)):
        leg_com = (0.0, 0.0, -robot.leg_length_m / 2.0)
        leg_col_xyz = (0.0, 0.0, -(robot.leg_length_m - 0.06) / 2.0)
        parts.append(f'<link name="leg_{side}">' + _inertial(robot.leg_mass_kg, leg_size, leg_com)
                     + _box(leg_size, leg_com, "leg", False) + _box(leg_col, leg_col_xyz, None, True) + "</link>")
        parts.append(
            f'<joint name="leg_{side}" type="prismatic"><parent link="base"/><child link="leg_{side}"/>'
            f'<origin xyz="{attach[0]} {attach[1]} {attach[2]}"/><axis xyz="0 0 -1"/>'
            f'<limit lower="{-robot.leg_stroke_m}" upper="{robot.leg_stroke_m}" '
            f'effort="{robot.leg_force_limit_n}" velocity="{robot.leg_speed_limit_mps}"/></joint>')
        ski_com = (0.0, 0.0, ski.thickness_m / 2.0)
        parts.append(f'<link name="ski_{side}">' + _inertial(robot.ski_mass_kg, ski_size, ski_com)
                     + _box(ski_size, ski_com, "ski", True) + "</link>")
        parts.append(
            f'<joint name="ski_{side}" type="fixed"><parent link="leg_{side}"/><child link="ski_{side}"/>'
            f'<origin xyz="0 0 {-robot.leg_length_m}"/></joint>')
    parts.append("</robot>")
    return "\n".join(parts)
