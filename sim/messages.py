"""Messages of the simulator: the joint command in, the observation and the truth out.

Frozen records with units in field names (DESIGN.md section 2). The observation is what the robot
can know (its joints, an IMU, a speed estimate, odometry with noise and drift, the camera frame
when one is due); the truth is what evaluation needs (pose, loads, true ZMP, gates, collisions,
falls). The episode runner passes observations to the autonomy layers and truth to the metrics.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from autoski.foundation.frozen import quick_init


@quick_init
@dataclass(frozen=True)
class JointCommand:
    """Position targets of the three actuated joints; leg value q = l - leg_length (extension positive)."""

    leg_left_m: float
    leg_right_m: float
    trunk_rad: float


class EpisodeStatus(Enum):
    """How an episode stands or ended: ``off_course`` (the skier left the slope) is not a fall, and
    ``interrupted`` is an episode the user stopped (Ctrl-C): the trace so far is kept."""

    RUNNING = "running"
    FINISHED = "finished"
    FELL = "fell"
    OFF_COURSE = "off_course"
    TIMEOUT = "timeout"
    INTERRUPTED = "interrupted"
    ERROR = "error"


@quick_init
@dataclass(frozen=True)
class OdometryPose:
    """The skier frame S in W as the robot's odometry believes it (noisy, drifting)."""

    x_m: float
    y_m: float
    heading_rad: float


@dataclass(frozen=True)
class CameraFrame:
    """One rendered trunk-camera frame with the camera pose (optical frame, OpenCV axes)."""

    t_s: float
    index: int
    rgb: NDArray[np.uint8]
    depth_m: NDArray[np.float32]
    segmentation: NDArray[np.int32]
    position_w: NDArray[np.float64]  # true camera position in W
    rotation_w: NDArray[np.float64]  # true optical frame in W (columns: x right, y down, z forward)
    position_s: NDArray[np.float64]  # camera in the skier frame S (from the robot's kinematics)
    rotation_s: NDArray[np.float64]


@quick_init
@dataclass(frozen=True)
class Observation:
    t_s: float
    leg_left_m: float
    leg_right_m: float
    trunk_rad: float
    leg_left_rate_mps: float
    leg_right_rate_mps: float
    trunk_rate_radps: float
    imu_quaternion_xyzw: tuple[float, float, float, float]  # base orientation in W
    imu_accel_mps2: tuple[float, float, float]  # specific force in the base frame
    imu_gyro_radps: tuple[float, float, float]  # angular rate in the base frame
    edging_rad: float  # base roll on the snow plane, from the IMU and the snow normal
    phi_rad: float  # local lateral inclination of the snow (positive: left side higher)
    pitch_rad: float  # inclination of the snow along the skis (positive: downhill)
    speed_mps: float  # speed estimate
    yaw_rate_radps: float  # heading rate about the snow normal (gyro)
    odometry: OdometryPose
    frame: CameraFrame | None


@quick_init
@dataclass(frozen=True)
class Truth:
    t_s: float
    x_m: float  # mid-ski point in W
    y_m: float
    z_m: float
    heading_rad: float  # the skis' heading (the x axis of S)
    speed_mps: float
    distance_m: float
    edging_rad: float
    trunk_rad: float
    kappa_1pm: float  # achieved curvature of the mid-ski point
    radius_m: float  # |1/kappa| (inf when straight)
    skidding: bool
    sideslip_rad: float  # from the skis' heading to the velocity, in the snow plane (positive left)
    power_friction_w: float  # dissipated over the last control period: base friction,
    power_skid_w: float  # the edges' sideslip,
    power_drag_w: float  # air drag
    work_friction_j: float  # the same powers integrated since the start of the episode
    work_skid_j: float
    work_drag_j: float
    f_left_n: float  # snow-normal ski loads
    f_right_n: float
    zmp_y_m: float  # centre of pressure relative to the mid-ski point (lateral, S)
    contact_y_left_m: float  # lateral centre of each ski's contact line relative to the mid-ski point
    contact_y_right_m: float
    com_y_m: float  # centre of mass relative to the mid-ski point (lateral, S)
    com_z_m: float  # centre of mass above the snow
    phi_rad: float
    pitch_rad: float
    lateral_accel_mps2: float
    gates_passed: tuple[int, ...]
    gates_missed: tuple[int, ...]
    next_gate: int  # index of the next gate to pass (len(gates) when all are behind)
    obstacle_collisions: int
    min_obstacle_clearance_m: float
    fell: bool
    end_reason: str

    @property
    def stability_index(self) -> float:
        """Paper eq. (14) on the true centre of pressure: 1 at the middle of the contact lines, 0 on one."""
        msp = 0.5 * (self.contact_y_left_m + self.contact_y_right_m)
        half = 0.5 * (self.contact_y_left_m - self.contact_y_right_m)
        if half <= 1e-9:
            return float("nan")
        return 1.0 - ((msp - self.zmp_y_m) / half) ** 2


@quick_init
@dataclass(frozen=True)
class StepResult:
    observation: Observation
    truth: Truth
    status: EpisodeStatus
