"""The simulator API: ``reset(course, setup, seed)`` and ``step(command)`` (Gymnasium-style contract).

One control period per ``step``: the joint command is applied, the interaction model (paper 2.2)
advances the skier frame on the terrain for ``physics_hz / control_hz`` physics steps, pybullet
advances the robot under the resulting effective gravity, and the step returns what the robot
observes (joints, IMU, speed estimate, odometry with noise and drift, the camera frame when one
is due) and the truth (pose, loads, true ZMP, gates, collisions, falls), with the episode status.

This mirrors the paper's Simulink loop (Fig. 5): "data of real turn radius are fed to the model of
interaction, where velocity and vector of gravity are calculated and returned to the skier".
Every random draw comes from one ``numpy.random.Generator`` seeded in ``reset``: the same course,
setup and seed give the same episode in any process. The conditions (``sim.conditions``: the panels in the wind,
the moving skiers, the snow texture, fog, snowfall and the camera's defects applied to each rendered frame by
``sim.camera_effects``) draw from generators of their own seeded by the same seed, so that an episode without
them draws exactly what it did before they existed. ``setup`` (``sim.config.SimulatorSetup``) holds the
sections the simulator reads; the application builds it from its config.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from autoski.foundation.physics import GRAVITY_MPS2
from sim.camera_effects import ImageEffects, RenderedFrame, angular_rate_c
from sim.config import SimulatorSetup
from sim.course import Course
from sim.dynamics import RobotDynamics, RobotState, quat_to_matrix
from sim.interaction import InteractionParams, SkiContact, SkierState, advance_steps, turn_curvature
from sim.messages import (
    CameraFrame,
    EpisodeStatus,
    JointCommand,
    Observation,
    OdometryPose,
    StepResult,
    Truth,
)
from sim.robot_model import JOINT_TRUNK
from sim.scene import CameraView, Scene, rotation_to_quaternion
from sim.terrain import LocalFrame, Terrain

UNLOADED_FRACTION = 0.02
UNLOADED_TIME_S = 0.3
MAX_ROLL_RAD = math.radians(70.0)
SETTLE_S = 0.3
STOPPED_SPEED_MPS = 0.05
STOPPED_TIME_S = 3.0
SENSOR_DRAWS = 17  # standard normals per tick: odometry, IMU, joints, speed, yaw rate
NOISE_BLOCK_TICKS = 256  # ticks of sensor noise drawn per call of the generator


@dataclass
class _Episode:
    """Mutable episode state (one per reset)."""

    course: Course
    setup: SimulatorSetup
    rng: np.random.Generator
    terrain: Terrain
    dynamics: RobotDynamics
    scene: Scene | None
    effects: ImageEffects | None
    skier: SkierState
    frame: LocalFrame
    params: InteractionParams
    tick: int = 0
    frame_index: int = 0
    next_gate: int = 0
    gates_passed: tuple[int, ...] = ()
    gates_missed: tuple[int, ...] = ()
    collisions: int = 0
    in_collision: tuple[bool, ...] = ()
    min_clearance_m: float = math.inf
    unloaded_s: float = 0.0
    stopped_s: float = 0.0
    status: EpisodeStatus = EpisodeStatus.RUNNING
    end_reason: str = ""
    odo_drift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    prev_base_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    last_kappa: float = 0.0
    last_skidding: bool = False
    last_power_w: tuple[float, float, float] = (0.0, 0.0, 0.0)  # friction, skid, drag over the last period
    work_j: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the same, summed since the start
    last_lateral_accel: float = 0.0
    last_heading_rate: float = 0.0
    last_effective_gravity: tuple[float, float, float] = (0.0, 0.0, -GRAVITY_MPS2)
    camera_rotation_before: NDArray[np.float64] | None = None  # the tick before a frame's (motion blur)
    last_frame_t_s: float = 0.0
    noise: list[list[float]] = field(default_factory=list)  # the sensor draws of the ticks to come, last first
    # per-episode constants of the event checks and the sensors
    dt_s: float = 0.01
    camera_every: int = 10
    footprint_half_length_m: float = 0.5
    footprint_half_width_m: float = 0.2
    unloaded_n: float = 0.0
    slope_limit_m: float = math.inf


def skier_rotation(frame: LocalFrame) -> NDArray[np.float64]:
    """Rotation of S in W: columns heading tangent, lateral (left), snow normal."""
    (t0, t1, t2), (l0, l1, l2), (n0, n1, n2) = frame.tangent, frame.lateral, frame.normal
    return np.array([[t0, l0, n0], [t1, l1, n1], [t2, l2, n2]])


def footprint_clearance(x: float, y: float, heading: float, half_length: float, half_width: float,
                        ox: float, oy: float, radius: float) -> float:
    """Distance from the skis' rectangle (centre x, y, heading) to an obstacle disc (negative: overlap)."""
    c, s = math.cos(heading), math.sin(heading)
    dx, dy = ox - x, oy - y
    lx = c * dx + s * dy
    ly = -s * dx + c * dy
    qx = max(abs(lx) - half_length, 0.0)
    qy = max(abs(ly) - half_width, 0.0)
    outside = math.hypot(qx, qy)
    if outside > 0.0:
        return outside - radius
    return -min(half_length - abs(lx), half_width - abs(ly)) - radius


class Simulator:
    """The skiing robot on a course: physics (pybullet + interaction model), scene and camera."""

    def __init__(self) -> None:
        self._ep: _Episode | None = None

    # ---- lifecycle ----------------------------------------------------------------------
    def reset(self, course: Course, setup: SimulatorSetup, seed: int, render: bool = True) -> StepResult:
        """Start an episode at the course's start; returns the first observation and truth."""
        self.close()
        rng = np.random.default_rng(seed)
        terrain = course.terrain(setup.sim.terrain_cell_m)
        dynamics = RobotDynamics(sim=setup.sim, robot=setup.robot, ski=setup.ski, camera=setup.camera)
        conditions = setup.sim.conditions.resolved
        # the conditions draw from streams of their own (the same seed): without them the episode is the same bits
        try:
            scene = (Scene(course, terrain, np.random.default_rng([seed, 1]), sim=setup.sim, robot=setup.robot,
                           ski=setup.ski, camera=setup.camera, gate=setup.gate, conditions=conditions,
                           weather_rng=np.random.default_rng([seed, 2])) if render else None)
        except BaseException:
            dynamics.close()  # no episode holds it yet: close() would not reach it
            raise
        effects = (ImageEffects(conditions, setup.camera, np.random.default_rng([seed, 3]))
                   if render and conditions.image_effects else None)
        st = course.start
        skier = SkierState(x_m=st.x_m, y_m=st.y_m, heading_rad=math.radians(st.heading_deg), speed_mps=st.speed_mps)
        frame = terrain.local_frame(skier.x_m, skier.y_m, skier.heading_rad)
        params = InteractionParams(mass_kg=dynamics.total_mass_kg, ski=setup.ski, snow=setup.snow, air=setup.air)
        ep = _Episode(course=course, setup=setup, rng=rng, terrain=terrain, dynamics=dynamics, scene=scene,
                      effects=effects, skier=skier, frame=frame, params=params,
                      in_collision=tuple(False for _ in course.obstacles),
                      dt_s=1.0 / setup.sim.control_hz, camera_every=setup.sim.control_hz // setup.camera.hz,
                      footprint_half_length_m=setup.ski.length_m / 2.0,
                      footprint_half_width_m=setup.robot.footprint_half_width_m(setup.ski),
                      unloaded_n=UNLOADED_FRACTION * dynamics.total_mass_kg * GRAVITY_MPS2,
                      slope_limit_m=course.slope.usable_half_width_m)
        self._ep = ep
        # settle on the snow under the start's static gravity before the clock starts
        dynamics.set_pose(JointCommand(0.0, 0.0, 0.0))
        g_static = (-GRAVITY_MPS2 * frame.tangent[2], -GRAVITY_MPS2 * frame.lateral[2],
                    -GRAVITY_MPS2 * frame.normal[2])
        # the start is at speed: hold the skis with the snow's friction while settling
        for _ in range(int(SETTLE_S * setup.sim.physics_hz)):
            dynamics.step([(0.0, g_static[1], g_static[2])])
        dynamics.recenter()
        ep.last_effective_gravity = g_static
        ep.prev_base_velocity = dynamics.state.base_linear_velocity_s
        return self._result(dynamics.state, render_frame=render)

    def close(self) -> None:
        if self._ep is not None:
            self._ep.dynamics.close()
            if self._ep.scene is not None:
                self._ep.scene.close()
            self._ep = None

    @property
    def terrain(self) -> Terrain:
        return self._episode.terrain

    @property
    def course(self) -> Course:
        return self._episode.course

    @property
    def scene(self) -> Scene | None:
        return self._episode.scene

    @property
    def dynamics(self) -> RobotDynamics:
        return self._episode.dynamics

    @property
    def _episode(self) -> _Episode:
        if self._ep is None:
            raise RuntimeError("call reset() first")
        return self._ep

    # ---- stepping -----------------------------------------------------------------------
    def step(self, command: JointCommand) -> StepResult:
        """Advance one control period under ``command``."""
        ep = self._episode
        if ep.status is not EpisodeStatus.RUNNING:
            raise RuntimeError(f"episode is over ({ep.status.value}); call reset()")
        dyn = ep.dynamics
        dyn.apply_targets(command)
        state = dyn.state
        contact = SkiContact(edging_rad=state.edging_rad, f_left_n=state.f_left_n, f_right_n=state.f_right_n,
                             y_left_m=state.y_left_m, y_right_m=state.y_right_m)
        turn = turn_curvature(ep.params, contact)
        prev_x, prev_y = ep.skier.x_m, ep.skier.y_m
        skier, out, gravities = advance_steps(ep.skier, turn, ep.frame, ep.params, dyn.dt_s, ep.setup.sim.substeps)
        # per-body radial acceleration beyond the frame's own (eq. 4), as a fictitious force along -y;
        # applied to the base and the trunk: the legs and skis sit symmetrically about the mid-ski
        # point, so their first-order contributions cancel
        v2k = out.lateral_accel_mps2
        link_acc = None
        if v2k != 0.0:
            coms = dyn.link_positions_s()
            v = skier.speed_mps
            link_acc = [-(out.body_radial_accel_mps2(v, coms[0][1]) - v2k),
                        -(out.body_radial_accel_mps2(v, coms[1][1]) - v2k)] + [0.0] * (len(coms) - 2)
        dyn.step(gravities, link_acc)
        dyn.recenter()
        state = dyn.state
        ep.skier = skier
        ep.tick += 1
        ep.frame = ep.terrain.local_frame(skier.x_m, skier.y_m, skier.heading_rad)
        ep.last_kappa = out.kappa_1pm
        ep.last_skidding = out.skidding
        period = ep.dt_s
        ep.last_power_w = (out.work_friction_j / period, out.work_skid_j / period, out.work_drag_j / period)
        wf, ws, wd = ep.work_j
        ep.work_j = (wf + out.work_friction_j, ws + out.work_skid_j, wd + out.work_drag_j)
        ep.last_lateral_accel = v2k
        ep.last_heading_rate = out.heading_rate_radps
        ep.last_effective_gravity = out.effective_gravity_s
        self._update_events(prev_x, prev_y, state)
        due = ep.tick % ep.camera_every == 0
        if ep.effects is not None and (ep.tick + 1) % ep.camera_every == 0:
            ep.camera_rotation_before = self.camera_pose_w().rotation_w  # the rate over the next tick: motion blur
        return self._result(state, render_frame=due and ep.scene is not None)

    # ---- events -------------------------------------------------------------------------
    def _update_events(self, prev_x: float, prev_y: float, state: RobotState) -> None:
        ep = self._episode
        cfg = ep.setup
        sk = ep.skier
        gates = ep.course.gates
        while ep.next_gate < len(gates) and sk.x_m >= gates[ep.next_gate].x_m > prev_x - 1e-9:
            g = gates[ep.next_gate]
            f = (g.x_m - prev_x) / max(sk.x_m - prev_x, 1e-12)
            y_cross = prev_y + f * (sk.y_m - prev_y)
            if abs(y_cross - g.y_m) <= g.width_m / 2.0:
                ep.gates_passed = (*ep.gates_passed, ep.next_gate)
            else:
                ep.gates_missed = (*ep.gates_missed, ep.next_gate)
            ep.next_gate += 1
        if ep.course.obstacles:
            half_len = ep.footprint_half_length_m
            half_w = ep.footprint_half_width_m
            flags = []
            for i, o in enumerate(ep.course.obstacles):
                c = footprint_clearance(sk.x_m, sk.y_m, sk.heading_rad, half_len, half_w, o.x_m, o.y_m, o.radius_m)
                ep.min_clearance_m = min(ep.min_clearance_m, c)
                hit = c < 0.0
                if hit and not ep.in_collision[i]:
                    ep.collisions += 1
                flags.append(hit)
            ep.in_collision = tuple(flags)
        dt = ep.dt_s
        if min(state.f_left_n, state.f_right_n) < ep.unloaded_n:
            ep.unloaded_s += dt
        else:
            ep.unloaded_s = 0.0
        ep.stopped_s = ep.stopped_s + dt if sk.speed_mps < STOPPED_SPEED_MPS else 0.0
        bx, by, bz = state.base_position_s
        isfinite = math.isfinite
        if not (isfinite(bx) and isfinite(by) and isfinite(bz) and isfinite(sk.x_m) and isfinite(sk.y_m)
                and isfinite(sk.speed_mps) and isfinite(sk.heading_rad) and isfinite(state.f_left_n)) \
                or abs(bz) > 100.0:
            ep.status = EpisodeStatus.ERROR
            ep.end_reason = "numerical blow-up"
        elif state.other_contact:
            ep.status, ep.end_reason = EpisodeStatus.FELL, "a link other than the skis touched the snow"
        elif abs(state.edging_rad) > MAX_ROLL_RAD:
            ep.status, ep.end_reason = EpisodeStatus.FELL, "base roll beyond 70 deg"
        elif ep.unloaded_s > UNLOADED_TIME_S:
            ep.status, ep.end_reason = EpisodeStatus.FELL, "a ski unloaded for more than 0.3 s"
        elif abs(sk.y_m) > ep.slope_limit_m:
            ep.status, ep.end_reason = EpisodeStatus.OFF_COURSE, "left the slope"
        elif sk.x_m >= ep.course.finish_x_m:
            ep.status = EpisodeStatus.FINISHED
        elif ep.tick / cfg.sim.control_hz >= cfg.sim.max_time_s:
            ep.status, ep.end_reason = EpisodeStatus.TIMEOUT, "time limit"
        elif ep.stopped_s > STOPPED_TIME_S:
            ep.status, ep.end_reason = EpisodeStatus.TIMEOUT, "stopped on the slope"

    # ---- outputs ------------------------------------------------------------------------
    def skier_pose_w(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Origin and rotation of S in W."""
        ep = self._episode
        origin = np.array([ep.skier.x_m, ep.skier.y_m, ep.frame.height_m])
        return origin, skier_rotation(ep.frame)

    def link_frames_w(self) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Every link frame of the robot in W (base first)."""
        origin, rot = self.skier_pose_w()
        out = []
        for pos, quat in self._episode.dynamics.link_frames_s():
            out.append((origin + rot @ np.asarray(pos), rot @ quat_to_matrix(quat)))
        return out

    def camera_pose_w(self) -> CameraView:
        ep = self._episode
        if ep.scene is None:
            raise RuntimeError("no scene: reset(..., render=True)")
        frames = self.link_frames_w()
        trunk_pos, trunk_rot = frames[JOINT_TRUNK + 1]
        return ep.scene.camera_pose(trunk_pos, trunk_rot)

    def _render(self) -> CameraFrame | None:
        """The frame of this tick through the conditions' effects; None when the camera drops it."""
        ep = self._episode
        assert ep.scene is not None
        frames = self.link_frames_w()
        st = ep.dynamics.state
        t_s = ep.tick / ep.setup.sim.control_hz
        ep.scene.advance(t_s)
        ep.scene.pose_robot(frames, st.joint_positions)
        pose = ep.scene.camera_pose(*frames[JOINT_TRUNK + 1])
        image = ep.scene.render(pose)
        rgb = image.rgb
        if ep.effects is not None:
            rate_c = np.zeros(3)
            before = ep.camera_rotation_before
            if before is not None:  # the camera's rotation over the last tick, in its own frame
                rate_c = angular_rate_c(before, pose.rotation_w, ep.dt_s)
            processed = ep.effects.process(RenderedFrame(
                rgb=rgb, depth_m=image.depth_m, position_w=pose.position_w, rotation_w=pose.rotation_w,
                angular_rate_c=rate_c, wind_w=np.array(ep.scene.wind_at()), t_s=t_s,
                dt_s=t_s - ep.last_frame_t_s if ep.frame_index else 1.0 / ep.setup.camera.hz))
            ep.last_frame_t_s = t_s
            if processed.rgb is None:
                ep.frame_index += 1
                return None
            rgb = processed.rgb
        origin, rot = self.skier_pose_w()
        pos_s = rot.T @ (pose.position_w - origin)
        rot_s = rot.T @ pose.rotation_w
        frame = CameraFrame(t_s=t_s, index=ep.frame_index, rgb=rgb,
                            depth_m=image.depth_m, segmentation=image.segmentation, position_w=pose.position_w,
                            rotation_w=pose.rotation_w, position_s=pos_s, rotation_s=rot_s)
        ep.frame_index += 1
        return frame

    def _result(self, state: RobotState, render_frame: bool) -> StepResult:
        ep = self._episode
        sens = ep.setup.sim.sensors
        dt = ep.dt_s
        t = ep.tick / ep.setup.sim.control_hz
        sk = ep.skier
        fr = ep.frame
        # one draw per tick for every sensor (fixed order: the seed reproduces the episode), taken from blocks of
        # ticks drawn at once (the generator's stream does not depend on how it is cut)
        if not ep.noise:
            ep.noise = ep.rng.standard_normal((NOISE_BLOCK_TICKS, SENSOR_DRAWS)).tolist()[::-1]
        z = ep.noise.pop()
        # odometry: random-walk drift (position per metre travelled, heading per second) plus white noise
        walk = sens.odometry_drift_fraction * math.sqrt(max(sk.speed_mps * dt, 0.0))
        dx, dy, dpsi = ep.odo_drift
        dx += walk * z[0]
        dy += walk * z[1]
        dpsi += math.radians(sens.heading_drift_deg_per_s) * math.sqrt(dt) * z[2]
        ep.odo_drift = (dx, dy, dpsi)
        odo = OdometryPose(
            x_m=sk.x_m + dx + sens.odometry_position_noise_m * z[3],
            y_m=sk.y_m + dy + sens.odometry_position_noise_m * z[4],
            heading_rad=sk.heading_rad + dpsi + math.radians(sens.odometry_heading_noise_deg) * z[5])
        # the base's rotation in S (row-major) and in W = R_WS R_SB, in plain floats (3x3 numpy costs more than it
        # computes)
        b00, b01, b02, b10, b11, b12, b20, b21, b22 = ep.dynamics.base_matrix_s
        (t0, t1, t2), (l0, l1, l2), (n0, n1, n2) = fr.tangent, fr.lateral, fr.normal  # the columns of R_WS
        rot_wb = ((t0 * b00 + l0 * b10 + n0 * b20, t0 * b01 + l0 * b11 + n0 * b21, t0 * b02 + l0 * b12 + n0 * b22),
                  (t1 * b00 + l1 * b10 + n1 * b20, t1 * b01 + l1 * b11 + n1 * b21, t1 * b02 + l1 * b12 + n1 * b22),
                  (t2 * b00 + l2 * b10 + n2 * b20, t2 * b01 + l2 * b11 + n2 * b21, t2 * b02 + l2 * b12 + n2 * b22))
        # IMU: specific force = relative acceleration - effective gravity, in the base frame (R_SB^T a)
        (vx, vy, vz), (px, py, pz) = state.base_linear_velocity_s, ep.prev_base_velocity
        ep.prev_base_velocity = state.base_linear_velocity_s
        gx, gy, gz = ep.last_effective_gravity
        ax, ay, az = (vx - px) / dt - gx, (vy - py) / dt - gy, (vz - pz) / dt - gz
        f_b = (b00 * ax + b10 * ay + b20 * az, b01 * ax + b11 * ay + b21 * az, b02 * ax + b12 * ay + b22 * az)
        an = sens.imu_accel_noise_mps2
        wx, wy, wz = state.base_angular_velocity_s
        wz = wz + ep.last_heading_rate
        w_b = (b00 * wx + b10 * wy + b20 * wz, b01 * wx + b11 * wy + b21 * wz, b02 * wx + b12 * wy + b22 * wz)
        gn = sens.imu_gyro_noise_radps
        jn = sens.joint_position_noise
        jp = state.joint_positions
        jv = state.joint_velocities
        frame = self._render() if render_frame else None
        obs = Observation(
            t_s=t, leg_left_m=jp[0] + jn * z[12], leg_right_m=jp[1] + jn * z[13],
            trunk_rad=jp[2] + jn * z[14], leg_left_rate_mps=jv[0],
            leg_right_rate_mps=jv[1], trunk_rate_radps=jv[2],
            imu_quaternion_xyzw=rotation_to_quaternion(rot_wb),
            imu_accel_mps2=(f_b[0] + an * z[6], f_b[1] + an * z[7], f_b[2] + an * z[8]),
            imu_gyro_radps=(w_b[0] + gn * z[9], w_b[1] + gn * z[10], w_b[2] + gn * z[11]),
            edging_rad=state.edging_rad, phi_rad=fr.phi_rad, pitch_rad=fr.pitch_rad,
            speed_mps=max(0.0, sk.speed_mps + sens.speed_noise_mps * z[15]),
            yaw_rate_radps=ep.last_heading_rate + gn * z[16],
            odometry=odo, frame=frame)
        com = ep.dynamics.com_s()
        mid = state.mid_ski_s
        kappa = ep.last_kappa
        truth = Truth(
            t_s=t, x_m=sk.x_m, y_m=sk.y_m, z_m=fr.height_m, heading_rad=sk.heading_rad, speed_mps=sk.speed_mps,
            distance_m=sk.distance_m, edging_rad=state.edging_rad, trunk_rad=jp[2], kappa_1pm=kappa,
            radius_m=math.inf if kappa == 0.0 else 1.0 / abs(kappa), skidding=ep.last_skidding,
            sideslip_rad=sk.sideslip_rad, power_friction_w=ep.last_power_w[0], power_skid_w=ep.last_power_w[1],
            power_drag_w=ep.last_power_w[2], work_friction_j=ep.work_j[0], work_skid_j=ep.work_j[1],
            work_drag_j=ep.work_j[2],
            f_left_n=state.f_left_n, f_right_n=state.f_right_n, zmp_y_m=state.zmp_y_m,
            contact_y_left_m=state.y_left_m, contact_y_right_m=state.y_right_m, com_y_m=com[1] - mid[1],
            com_z_m=com[2], phi_rad=fr.phi_rad, pitch_rad=fr.pitch_rad,
            lateral_accel_mps2=ep.last_lateral_accel, gates_passed=ep.gates_passed, gates_missed=ep.gates_missed,
            next_gate=ep.next_gate, obstacle_collisions=ep.collisions, min_obstacle_clearance_m=ep.min_clearance_m,
            fell=ep.status is EpisodeStatus.FELL, end_reason=ep.end_reason)
        return StepResult(observation=obs, truth=truth, status=ep.status)
