"""Test helpers for control/: independent geometry, a pybullet model of the lateral chain, a quasi-static plant.

Nothing here reuses control/'s kinematics: body positions come from 3-D homogeneous transforms of
``RobotConfig``'s documented URDF layout, the pybullet chain is written from the same layout, and
the plant integrates the controller's joint targets as perfectly tracked positions.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autoski.autonomy import build_controller
from autoski.config import Config, RobotConfig, SkiConfig, replace_path
from autoski.foundation.physics import box_inertia_kgm2, carving_curvature
from control.lateral_model import LateralModel, pendulum_state
from control.messages import ControllerInput, ControllerOutput
from control.stability import stability_index, support_region
from control.zmp import newton_euler

G = 9.81


def rot_lean(angle_rad: float) -> NDArray[np.float64]:
    """Rotation leaning left by ``angle_rad``: about -x, so that z goes to (0, sin, cos)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


@dataclass
class Bodies:
    """COM positions in S (x, y, z) of the six bodies, the soles, the trunk joint, with masses."""

    names: list[str]
    mass: NDArray[np.float64]
    com: NDArray[np.float64]          # (6, 3)
    sole_left: NDArray[np.float64]
    sole_right: NDArray[np.float64]
    trunk_joint: NDArray[np.float64]

    @property
    def com_total(self) -> NDArray[np.float64]:
        out: NDArray[np.float64] = (self.mass[:, None] * self.com).sum(axis=0) / self.mass.sum()
        return out


def layout(robot: RobotConfig, ski: SkiConfig, q_left: float, q_right: float, q_trunk: float) -> Bodies:
    """The robot standing on its soles, built from RobotConfig's docstring with 3-D transforms.

    The base roll theta = atan((l_r - l_l)/s) (DESIGN.md section 4); the base origin is placed so that
    the midpoint of the two sole centres is the origin of S.
    """
    L, hb, s = robot.leg_length_m, robot.base_height_m, robot.leg_spacing_m
    l_left, l_right = L + q_left, L + q_right
    theta = math.atan2(l_right - l_left, s)
    R = rot_lean(theta)
    attach = {+1: np.array([0.0, s / 2, -hb / 2]), -1: np.array([0.0, -s / 2, -hb / 2])}
    q = {+1: q_left, -1: q_right}
    sole_off = {k: attach[k] + np.array([0.0, 0.0, -(q[k] + L)]) for k in (1, -1)}
    base = -R @ (0.5 * (sole_off[1] + sole_off[-1]))
    soles = {k: base + R @ sole_off[k] for k in (1, -1)}
    com = [base]
    names = ["base"]
    masses = [robot.base_mass_kg]
    for k, side in ((1, "left"), (-1, "right")):
        com.append(base + R @ (attach[k] + np.array([0.0, 0.0, -(q[k] + L / 2)])))
        com.append(soles[k] + R @ np.array([0.0, 0.0, ski.thickness_m / 2]))
        names += [f"leg_{side}", f"ski_{side}"]
        masses += [robot.leg_mass_kg, robot.ski_mass_kg]
    joint = base + R @ np.array([0.0, 0.0, hb / 2])
    Rt = R @ rot_lean(q_trunk)
    com.append(joint + Rt @ np.array([0.0, 0.0, robot.trunk_length_m / 2]))
    names.append("trunk")
    masses.append(robot.trunk_mass_kg)
    return Bodies(names, np.array(masses), np.array(com), soles[1], soles[-1], joint)


# ---- pybullet model of the pinned lateral tree -------------------------------------------------


def _inertial(mass: float, com_z: float, dims: tuple[float, float, float] | None) -> str:
    if dims is None:
        return ('<inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>'
                '</inertial>')
    ixx, iyy, izz = box_inertia_kgm2(mass, *dims)
    return (f'<inertial><origin xyz="0 0 {com_z!r}"/><mass value="{mass!r}"/>'
            f'<inertia ixx="{ixx!r}" iyy="{iyy!r}" izz="{izz!r}" ixy="0" ixz="0" iyz="0"/></inertial>')


def _joint(name: str, kind: str, parent: str, child: str, xyz: str, axis: str) -> str:
    extra = "" if kind == "fixed" else (f'<axis xyz="{axis}"/>'
                                        '<limit lower="-10" upper="10" effort="10000" velocity="100"/>')
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/>{extra}</joint>')


def lateral_chain_urdf(robot: RobotConfig, ski: SkiConfig) -> str:
    """World -> prismatic y -> prismatic z (the snow's reaction force) -> revolute lean at O (its
    moment) -> prismatic rho along link 1 -> base; base -> prismatic legs (axis -z) -> fixed skis;
    base -> revolute trunk. Revolute axes are -x: positive leans left."""
    rho0 = robot.leg_length_m + robot.base_height_m / 2
    links = [("world", None, 0.0, 0.0), ("ly", None, 0.0, 0.0), ("lz", None, 0.0, 0.0), ("pivot", None, 0.0, 0.0),
             ("base", (robot.base_length_m, robot.base_width_m, robot.base_height_m), robot.base_mass_kg, 0.0),
             ("trunk", (robot.trunk_depth_m, robot.trunk_width_m, robot.trunk_length_m), robot.trunk_mass_kg,
              robot.trunk_length_m / 2)]
    for side in ("left", "right"):
        links.append((f"leg_{side}", (robot.leg_width_m, robot.leg_width_m, robot.leg_length_m), robot.leg_mass_kg,
                      -robot.leg_length_m / 2))
        links.append((f"ski_{side}", (ski.length_m, ski.waist_width_m, ski.thickness_m), robot.ski_mass_kg,
                      ski.thickness_m / 2))
    parts = [f'<link name="{n}">{_inertial(m, z, d)}</link>' for n, d, m, z in links]
    parts += [_joint("py", "prismatic", "world", "ly", "0 0 0", "0 1 0"),
              _joint("pz", "prismatic", "ly", "lz", "0 0 0", "0 0 1"),
              _joint("edging", "revolute", "lz", "pivot", "0 0 0", "-1 0 0"),
              _joint("rho", "prismatic", "pivot", "base", f"0 0 {rho0!r}", "0 0 1"),
              _joint("trunk", "revolute", "base", "trunk", f"0 0 {robot.base_height_m / 2!r}", "-1 0 0")]
    for side, sy in (("left", 1.0), ("right", -1.0)):
        parts += [_joint(f"leg_{side}", "prismatic", "base", f"leg_{side}",
                         f"0 {sy * robot.leg_spacing_m / 2!r} {-robot.base_height_m / 2!r}", "0 0 -1"),
                  _joint(f"ski_{side}_fix", "fixed", f"leg_{side}", f"ski_{side}", f"0 0 {-robot.leg_length_m!r}",
                         "0 0 1")]
    return '<?xml version="1.0"?><robot name="lateral">' + "".join(parts) + "</robot>"


def write_temp(text: str, suffix: str) -> str:
    fd, path = tempfile.mkstemp(suffix=suffix)
    os.write(fd, text.encode())
    os.close(fd)
    return path


# ---- quasi-static plant ------------------------------------------------------------------------


@dataclass
class PlantRun:
    t_s: NDArray[np.float64]
    q: NDArray[np.float64]            # (n, 3) leg_left, leg_right, trunk: the plant's joints
    outputs: list[ControllerOutput]
    index: NDArray[np.float64]        # stability index recomputed with NE on the plant states
    dt_s: float


def run_plant(config: Config, speed_mps: float, kappa_amp_1pm: float, period_s: float, duration_s: float,
              phi_rad: float = 0.0) -> PlantRun:
    """Sinusoidal curvature command; the joints follow the targets exactly (one tick late); the turn
    carves kappa = Howe(edging) (eq. 2) at constant speed. The index is recomputed afterwards with the
    Newton-Euler ZMP on the plant's joint trajectory (finite-difference rates and accelerations)."""
    ctl = build_controller(config)
    model = ctl.model
    dt = 1.0 / config.sim.control_hz
    depth = min(0.5 * model.mass_kg * G / config.snow.stiffness_npm, config.snow.max_penetration_m)
    n = round(duration_s / dt)
    q = np.zeros((n + 1, 3))
    rates = np.zeros(3)
    outs: list[ControllerOutput] = []
    for i in range(n):
        t = i * dt
        ql, qr, qt = q[i]
        theta = math.atan2(qr - ql, model.spacing_m)
        kappa = carving_curvature(config.ski, theta, depth)
        out = ctl.step(ControllerInput(t, kappa_amp_1pm * math.sin(2 * math.pi * t / period_s), speed_mps, kappa,
                                       ql, qr, qt, rates[0], rates[1], rates[2], theta, phi_rad))
        outs.append(out)
        q[i + 1] = (out.leg_left_m, out.leg_right_m, out.trunk_rad)
        rates = (q[i + 1] - q[i]) / dt
    dq = np.gradient(q, dt, axis=0)
    ddq = np.gradient(dq, dt, axis=0)
    gy, gz = G * math.sin(phi_rad), G * math.cos(phi_rad)
    index = np.empty(n + 1)
    for i in range(n + 1):
        st = pendulum_state(model, *q[i], *dq[i], *ddq[i])
        kappa = carving_curvature(config.ski, st.edging_rad, depth)
        ne = newton_euler(model, st, gy, gz, speed_mps**2 * kappa, kappa)
        index[i] = stability_index(ne.zmp_y_m, support_region(model, q[i, 0], q[i, 1]))
    return PlantRun(np.arange(n + 1) * dt, q, outs, index, dt)


def config_with(**overrides: object) -> Config:
    cfg = Config()
    for key, value in overrides.items():
        cfg = replace_path(cfg, key.replace("__", "."), value)
    return cfg


def model_of(config: Config) -> LateralModel:
    return LateralModel.from_config(config.robot, config.ski)
