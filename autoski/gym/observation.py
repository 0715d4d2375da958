"""The observation spaces of ``autoski/Slalom-v0`` and the observations built from a step result.

Every space is a ``gymnasium.spaces.Dict`` of fixed shapes, float32 values (the RGB frame uint8, the masks int8):

- ``state``: ``proprio`` (``PROPRIO_FIELDS``: the joints and their rates, the IMU, the edging, the snow's
  inclinations, the speed estimate and the gyro's yaw rate), ``odometry`` (x, y, heading of the odometry's pose
  in W, heading wrapped to [-pi, pi]), ``gates`` (the next ``observed_gates`` gates of the course, one row each:
  the gate centre ahead and to the left of the robot in m, its width in m and its colour, +1 red / -1 blue, in the
  robot's frame from its true pose), ``gates_mask`` (1 for a row that holds a gate), ``obstacles`` (the nearest
  ``observed_obstacles`` obstacles not behind the robot: ahead, left, radius in m) and ``obstacles_mask``;
- ``tracks``: the same keys, the gates and obstacles from the stack's perception (vision or oracle: confirmed gate
  tracks ahead, nearest first, and the obstacle estimates) relative to the odometry's pose, as the planner sees
  them;
- ``camera``: ``rgb`` (the last trunk-camera frame, height x width x 3, uint8; zeros before the first) and
  ``proprio``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from autoski.config import Config
from perception.messages import GateColor, Pose2D, TrackList
from sim.course import Course
from sim.messages import Observation, StepResult

PROPRIO_FIELDS = (
    "leg_left_m", "leg_right_m", "trunk_rad", "leg_left_rate_mps", "leg_right_rate_mps", "trunk_rate_radps",
    "imu_qx", "imu_qy", "imu_qz", "imu_qw", "imu_accel_x_mps2", "imu_accel_y_mps2", "imu_accel_z_mps2",
    "imu_gyro_x_radps", "imu_gyro_y_radps", "imu_gyro_z_radps", "edging_rad", "phi_rad", "pitch_rad", "speed_mps",
    "yaw_rate_radps")
ODOMETRY_FIELDS = ("x_m", "y_m", "heading_rad")
GATE_FIELDS = ("ahead_m", "left_m", "width_m", "color")
OBSTACLE_FIELDS = ("ahead_m", "left_m", "radius_m")
OBSTACLE_BEHIND_M = 2.0  # an obstacle this far behind the robot is no longer observed
GATE_BEHIND_M = 0.0  # a gate track behind the robot is no longer observed (tracks)
COLOR_CODE = {GateColor.RED.value: 1.0, GateColor.BLUE.value: -1.0}

Obs = dict[str, NDArray[Any]]


def _box(*shape: int) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, shape=shape, dtype=np.float32)


def observation_space(kind: str, config: Config, gates: int, obstacles: int) -> spaces.Dict:
    """The space of the observation ``kind`` (state | tracks | camera) under ``config``."""
    if kind == "camera":
        cam = config.camera
        return spaces.Dict({
            "rgb": spaces.Box(0, 255, shape=(cam.height_px, cam.width_px, 3), dtype=np.uint8),
            "proprio": _box(len(PROPRIO_FIELDS))})
    return spaces.Dict({
        "proprio": _box(len(PROPRIO_FIELDS)),
        "odometry": _box(len(ODOMETRY_FIELDS)),
        "gates": _box(gates, len(GATE_FIELDS)),
        "gates_mask": spaces.MultiBinary(gates),
        "obstacles": _box(obstacles, len(OBSTACLE_FIELDS)),
        "obstacles_mask": spaces.MultiBinary(obstacles)})


def _finite(values: list[float]) -> NDArray[np.float32]:
    """float32, a non-finite value as 0 (a space's bounds never hold NaN)."""
    out = np.asarray(values, dtype=np.float32)
    return np.where(np.isfinite(out), out, np.float32(0.0)).astype(np.float32)


def proprio(obs: Observation) -> NDArray[np.float32]:
    q, a, g = obs.imu_quaternion_xyzw, obs.imu_accel_mps2, obs.imu_gyro_radps
    return _finite([obs.leg_left_m, obs.leg_right_m, obs.trunk_rad, obs.leg_left_rate_mps, obs.leg_right_rate_mps,
                    obs.trunk_rate_radps, q[0], q[1], q[2], q[3], a[0], a[1], a[2], g[0], g[1], g[2], obs.edging_rad,
                    obs.phi_rad, obs.pitch_rad, obs.speed_mps, obs.yaw_rate_radps])


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _rows(items: list[list[float]], n: int, width: int) -> tuple[NDArray[np.float32], NDArray[np.int8]]:
    table = np.zeros((n, width), dtype=np.float32)
    mask = np.zeros(n, dtype=np.int8)
    for i, row in enumerate(items[:n]):
        table[i] = _finite(row)
        mask[i] = 1
    return table, mask


def _obstacle_rows(pose: Pose2D, discs: list[tuple[float, float, float]]) -> list[list[float]]:
    near = []
    for x, y, r in discs:
        ahead, left = pose.to_skier((x, y))
        if ahead >= -OBSTACLE_BEHIND_M:
            near.append((math.hypot(ahead, left), [ahead, left, r]))
    near.sort(key=lambda item: item[0])
    return [row for _, row in near]


def _scene(obs: Observation, pose: Pose2D, gate_rows: list[list[float]], discs: list[tuple[float, float, float]],
           gates: int, obstacles: int) -> Obs:
    odo = obs.odometry
    g, gm = _rows(gate_rows, gates, len(GATE_FIELDS))
    o, om = _rows(_obstacle_rows(pose, discs), obstacles, len(OBSTACLE_FIELDS))
    return {"proprio": proprio(obs), "odometry": _finite([odo.x_m, odo.y_m, _wrap(odo.heading_rad)]),
            "gates": g, "gates_mask": gm, "obstacles": o, "obstacles_mask": om}


def state_observation(result: StepResult, course: Course, gates: int, obstacles: int) -> Obs:
    """The ``state`` observation: the course's next gates and nearest obstacles from the robot's true pose."""
    tr = result.truth
    pose = Pose2D(tr.x_m, tr.y_m, tr.heading_rad)
    rows = []
    for gate in course.gates[tr.next_gate:tr.next_gate + gates]:
        ahead, left = pose.to_skier((gate.x_m, gate.y_m))
        rows.append([ahead, left, gate.width_m, COLOR_CODE.get(gate.color, 0.0)])
    discs = [(o.x_m, o.y_m, o.radius_m) for o in course.obstacles]
    return _scene(result.observation, pose, rows, discs, gates, obstacles)


def tracks_observation(result: StepResult, tracks: TrackList, gates: int, obstacles: int) -> Obs:
    """The ``tracks`` observation: the confirmed gate tracks ahead (nearest first) and the obstacle estimates of the
    stack's perception, from the odometry's pose."""
    odo = result.observation.odometry
    pose = Pose2D(odo.x_m, odo.y_m, odo.heading_rad)
    ahead_rows = []
    for t in tracks.confirmed():
        ahead, left = pose.to_skier(t.center_w_m)
        if ahead > GATE_BEHIND_M:
            ahead_rows.append([ahead, left, t.width_m, COLOR_CODE.get(str(t.color), 0.0)])
    ahead_rows.sort(key=lambda row: row[0])
    discs = [(o.center_w_m[0], o.center_w_m[1], o.radius_m) for o in tracks.obstacles]
    return _scene(result.observation, pose, ahead_rows, discs, gates, obstacles)


def camera_observation(result: StepResult, last_rgb: NDArray[np.uint8]) -> Obs:
    """The ``camera`` observation: the last frame the trunk camera rendered and the proprioception."""
    return {"rgb": last_rgb, "proprio": proprio(result.observation)}
