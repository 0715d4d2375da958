"""The robot's multibody dynamics in pybullet, in the co-moving skier frame (DESIGN.md section 4).

The robot stands on the local snow plane z_S = 0 of a private pybullet client (DIRECT). Each
physics step the client's gravity is set to the effective gravity from the interaction model
(true gravity in S minus the frame's tangential, centripetal and normal accelerations), and the
radial acceleration of each body beyond the frame's own (paper eq. 4: a_i = v^2 / R_i) is applied
as an external force at the link's centre of mass. The three actuated joints (two prismatic legs,
the trunk lean) are servoed to their targets within the force/torque and speed limits of
``RobotConfig``. Ski normal loads come from pybullet's contact points; the true ZMP is their
centre of pressure.

This class owns the pybullet client and nothing else: no terrain, no course, no camera.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from autoski.foundation.frozen import quick_init
from autoski.foundation.records import CameraConfig, RobotConfig, SkiConfig
from sim.bullet import pb
from sim.config import SimConfig
from sim.messages import JointCommand
from sim.robot_model import (
    ACTUATED,
    JOINT_LEG_LEFT,
    JOINT_LEG_RIGHT,
    JOINT_SKI_LEFT,
    JOINT_SKI_RIGHT,
    JOINT_TRUNK,
    LINK_NAMES,
    RobotGeometry,
    robot_urdf,
)

BASE = -1
ALL_LINKS = list(range(len(LINK_NAMES)))


@quick_init
@dataclass(frozen=True)
class RobotState:
    """What pybullet says after a physics step, in the skier frame S."""

    base_position_s: tuple[float, float, float]
    base_quaternion_s: tuple[float, float, float, float]
    base_linear_velocity_s: tuple[float, float, float]
    base_angular_velocity_s: tuple[float, float, float]
    joint_positions: tuple[float, float, float]  # leg_left_m, leg_right_m, trunk_rad
    joint_velocities: tuple[float, float, float]
    edging_rad: float  # base roll on the snow plane, positive leaning left
    f_left_n: float
    f_right_n: float
    y_left_m: float  # lateral centre of each ski's contact (or its sole centre when unloaded), from mid-ski
    y_right_m: float
    mid_ski_s: tuple[float, float]  # point midway between the ski soles, (x, y) in S
    zmp_y_m: float  # centre of pressure, lateral, relative to the mid-ski point
    other_contact: bool  # a link other than the skis touches the snow


def quat_to_matrix(q: Sequence[float]) -> NDArray[np.float64]:
    return np.array(pb.getMatrixFromQuaternion(q), dtype=float).reshape(3, 3)


class RobotDynamics:
    """pybullet multibody of the robot on a local snow plane; ``step`` advances physics steps."""

    def __init__(self, *, sim: SimConfig, robot: RobotConfig, ski: SkiConfig, camera: CameraConfig) -> None:
        self.robot = robot
        self.geometry = RobotGeometry.of(robot, camera.mount_above_trunk_m)
        self.dt_s = 1.0 / sim.physics_hz
        self._tmp = tempfile.TemporaryDirectory(prefix="autoski-urdf-")
        urdf_path = Path(self._tmp.name) / "autoski.urdf"
        urdf_path.write_text(robot_urdf(robot, ski), encoding="utf-8")
        self.cid = pb.connect(pb.DIRECT)
        cid = self.cid
        pb.setTimeStep(self.dt_s, physicsClientId=cid)
        pb.setPhysicsEngineParameter(numSolverIterations=sim.solver_iterations,
                                     deterministicOverlappingPairs=1, physicsClientId=cid)
        plane_shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
        self.plane = pb.createMultiBody(0.0, plane_shape, physicsClientId=cid)
        pb.changeDynamics(self.plane, BASE, lateralFriction=1.0, restitution=0.0, physicsClientId=cid)
        start_z = self.geometry.stand_height_m + 1e-4
        self.body = pb.loadURDF(str(urdf_path), [0.0, 0.0, start_z], [0.0, 0.0, 0.0, 1.0],
                                flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        names = tuple(pb.getJointInfo(self.body, j, physicsClientId=cid)[12].decode()
                      for j in range(pb.getNumJoints(self.body, physicsClientId=cid)))
        if names != LINK_NAMES:
            raise RuntimeError(f"URDF link order {names} differs from {LINK_NAMES}")
        for link in (JOINT_SKI_LEFT, JOINT_SKI_RIGHT):
            pb.changeDynamics(self.body, link, lateralFriction=sim.contact_friction, restitution=0.0,
                              contactStiffness=sim.contact_stiffness_npm,
                              contactDamping=sim.contact_damping_nspm, physicsClientId=cid)
        for j in ALL_LINKS:
            pb.setJointMotorControl2(self.body, j, pb.VELOCITY_CONTROL, force=0.0, physicsClientId=cid)
        self.masses = [float(pb.getDynamicsInfo(self.body, link, physicsClientId=cid)[0])
                       for link in range(-1, len(LINK_NAMES))]
        self.total_mass_kg = float(sum(self.masses))
        self._targets = JointCommand(0.0, 0.0, 0.0)
        self._com_positions: list[tuple[float, float, float]] = []
        self._base_matrix: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        self.apply_targets(self._targets)
        self.state = self._read_state()

    def close(self) -> None:
        if pb.isConnected(self.cid):
            pb.disconnect(self.cid)
        self._tmp.cleanup()

    # ---- actuation ----------------------------------------------------------------------
    def apply_targets(self, targets: JointCommand) -> JointCommand:
        """Servo the legs and the trunk to the targets, clipped to the joint ranges; returns the clipped targets."""
        r = self.robot
        cid = self.cid
        stroke = r.leg_stroke_m
        lim = math.radians(r.trunk_range_deg)
        self._targets = JointCommand(min(max(targets.leg_left_m, -stroke), stroke),
                                     min(max(targets.leg_right_m, -stroke), stroke),
                                     min(max(targets.trunk_rad, -lim), lim))
        for joint, target, force, speed in (
            (JOINT_LEG_LEFT, self._targets.leg_left_m, r.leg_force_limit_n, r.leg_speed_limit_mps),
            (JOINT_LEG_RIGHT, self._targets.leg_right_m, r.leg_force_limit_n, r.leg_speed_limit_mps),
            (JOINT_TRUNK, self._targets.trunk_rad, r.trunk_torque_limit_nm, r.trunk_speed_limit_radps),
        ):
            pb.setJointMotorControl2(self.body, joint, pb.POSITION_CONTROL, targetPosition=target, force=force,
                                     maxVelocity=speed, positionGain=r.actuator_position_gain,
                                     velocityGain=r.actuator_velocity_gain, physicsClientId=cid)
        return self._targets

    def set_pose(self, command: JointCommand) -> None:
        """Place the robot at rest with these joint values, both skis on the snow, the mid-ski point at 0."""
        cid = self.cid
        r = self.robot
        for joint, value in ((JOINT_LEG_LEFT, command.leg_left_m), (JOINT_LEG_RIGHT, command.leg_right_m),
                             (JOINT_TRUNK, command.trunk_rad)):
            pb.resetJointState(self.body, joint, value, 0.0, physicsClientId=cid)
        roll = -math.atan2(command.leg_right_m - command.leg_left_m, r.leg_spacing_m)
        # the base origin sits above the mid-ski point along the tilted base axis
        axis = r.leg_length_m + 0.5 * (command.leg_left_m + command.leg_right_m) + r.base_height_m / 2.0
        q = pb.getQuaternionFromEuler([roll, 0.0, 0.0])
        pb.resetBasePositionAndOrientation(self.body, [0.0, -math.sin(roll) * axis, math.cos(roll) * axis + 1e-4],
                                           q, physicsClientId=cid)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        self.apply_targets(command)
        self.state = self._read_state()

    # ---- stepping -----------------------------------------------------------------------
    def step(self, gravities_s: Sequence[tuple[float, float, float]],
             link_accel_y: Sequence[float] | None = None) -> RobotState:
        """One physics step per effective gravity in ``gravities_s`` (in S); ``link_accel_y``: per-link
        extra fictitious acceleration along y_S (base first), applied at the link COMs every step."""
        cid = self.cid
        body = self.body
        forces: list[tuple[int, list[float], tuple[float, float, float]]] = []
        if link_accel_y is not None:
            for link, (mass, acc, pos) in enumerate(zip(self.masses, link_accel_y, self._com_positions)):
                if acc != 0.0:
                    forces.append((link - 1, [0.0, mass * acc, 0.0], pos))
        set_gravity = pb.setGravity
        apply_force = pb.applyExternalForce
        step_simulation = pb.stepSimulation
        world = pb.WORLD_FRAME
        for gx, gy, gz in gravities_s:
            set_gravity(gx, gy, gz, cid)
            for link, force, pos in forces:
                apply_force(body, link, force, pos, world, cid)
            step_simulation(cid)
        self.state = self._read_state()
        return self.state

    def link_positions_s(self) -> list[tuple[float, float, float]]:
        """Centre of mass of every link (base first) in S, as of the last step."""
        return self._com_positions

    def link_frames_s(self) -> list[tuple[tuple[float, float, float], tuple[float, float, float, float]]]:
        """Link frame (not COM) poses in S, base first: for the scene's visual copy and the camera."""
        cid = self.cid
        states = pb.getLinkStates(self.body, ALL_LINKS, physicsClientId=cid)
        base = pb.getBasePositionAndOrientation(self.body, physicsClientId=cid)
        return [(tuple(base[0]), tuple(base[1]))] + [(tuple(st[4]), tuple(st[5])) for st in states]

    def com_s(self) -> tuple[float, float, float]:
        """Centre of mass of the whole robot in S."""
        total = self.total_mass_kg
        cx = cy = cz = 0.0
        for m, (x, y, z) in zip(self.masses, self._com_positions):
            cx += m * x
            cy += m * y
            cz += m * z
        return (cx / total, cy / total, cz / total)

    def _read_state(self) -> RobotState:
        cid = self.cid
        body = self.body
        pos, quat = pb.getBasePositionAndOrientation(body, cid)
        lin, ang = pb.getBaseVelocity(body, cid)
        js = pb.getJointStates(body, ACTUATED, cid)
        links = pb.getLinkStates(body, ALL_LINKS, physicsClientId=cid)
        self._com_positions = [pos] + [st[0] for st in links]
        rot = pb.getMatrixFromQuaternion(quat)
        self._base_matrix = rot
        edging = -math.atan2(rot[7], rot[4])  # base y axis (column 1): (rot[1], rot[4], rot[7])
        fl = fr = 0.0
        yl = yr = 0.0
        other = False
        for c in pb.getContactPoints(body, self.plane, physicsClientId=cid):
            link = c[3]
            f = c[9]
            if link == JOINT_SKI_LEFT:
                fl += f
                yl += f * c[6][1]
            elif link == JOINT_SKI_RIGHT:
                fr += f
                yr += f * c[6][1]
            elif f > 0.0:
                other = True
        sole_l = links[JOINT_SKI_LEFT][4]
        sole_r = links[JOINT_SKI_RIGHT][4]
        mid = (0.5 * (sole_l[0] + sole_r[0]), 0.5 * (sole_l[1] + sole_r[1]))
        total = fl + fr
        zmp_y = ((yl + yr) / total - mid[1]) if total > 1e-9 else 0.0
        y_left = yl / fl if fl > 1e-9 else sole_l[1]
        y_right = yr / fr if fr > 1e-9 else sole_r[1]
        jl, jr, jt = js
        return RobotState(
            base_position_s=pos, base_quaternion_s=quat, base_linear_velocity_s=lin, base_angular_velocity_s=ang,
            joint_positions=(jl[0], jr[0], jt[0]), joint_velocities=(jl[1], jr[1], jt[1]),
            edging_rad=edging, f_left_n=fl, f_right_n=fr, y_left_m=y_left - mid[1], y_right_m=y_right - mid[1],
            mid_ski_s=mid, zmp_y_m=zmp_y, other_contact=other)

    @property
    def base_matrix_s(self) -> tuple[float, ...]:
        """The base's rotation in S as of the last step, row-major (pybullet's ``getMatrixFromQuaternion``)."""
        return self._base_matrix

    def recenter(self) -> None:
        """Shift the robot so that the mid-ski point is at the origin of S (velocities kept)."""
        cid = self.cid
        mx, my = self.state.mid_ski_s
        if abs(mx) < 0.01 and abs(my) < 0.01:
            return
        pos, quat = pb.getBasePositionAndOrientation(self.body, physicsClientId=cid)
        lin, ang = pb.getBaseVelocity(self.body, physicsClientId=cid)
        pb.resetBasePositionAndOrientation(self.body, [pos[0] - mx, pos[1] - my, pos[2]], quat,
                                           physicsClientId=cid)
        pb.resetBaseVelocity(self.body, lin, ang, physicsClientId=cid)
        self.state = self._read_state()

    @property
    def targets(self) -> JointCommand:
        return self._targets
