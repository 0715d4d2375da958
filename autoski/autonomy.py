"""Drivers built on the stability controller: the bridge from the simulator's observation to the
controller's input, a sinusoidal-curvature open loop (the controller alone, without perception or planner), the full
autonomy stack (perception, planning, control) of the closed loop, and a track replay that skis a recorded
run's line again (the paper's second run, "in both cases performed turns were the same").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from autoski.config import Config
from autoski.perception_pipeline import PerceptionPipeline
from autoski.runner import DriverInfo
from autoski.trace import TraceRow
from control.controller import StabilityController
from control.messages import ControllerInput, ControllerOutput
from perception.messages import Detections, PerceptionMode, Pose2D, TrackList
from planning.messages import Passage, PlannerInput, PlannerOutput
from planning.planner import Planner
from planning.terrain import TerrainGrid
from sim.course import Course
from sim.messages import JointCommand, Observation, StepResult

MIN_SPEED_FOR_CURVATURE_MPS = 0.5
FloatArray = NDArray[np.float64]


def build_controller(config: Config) -> StabilityController:
    """The stability controller of ``config``: its section, the robot, the ski and the snow, at the control rate."""
    return StabilityController(controller=config.controller, robot=config.robot, ski=config.ski, snow=config.snow,
                               dt_s=1.0 / config.sim.control_hz)


def build_planner(config: Config, dt_s: float | None = None, course: Course | None = None) -> Planner:
    """The planner of ``config`` (the ski's bound at the controller's maximum edging); ``dt_s``: the control
    period (default 1 / ``sim.control_hz``); ``course``: the course whose terrain the planner predicts its speed on
    (its map: the robot knows the slope it skis, not where the gates and obstacles are; None: no prediction)."""
    terrain = None
    if course is not None:
        grid = course.terrain(config.sim.terrain_cell_m)
        terrain = TerrainGrid(xs_m=grid.xs, ys_m=grid.ys, heights_m=grid.heights)
    return Planner(planner=config.planner, robot=config.robot, ski=config.ski, snow=config.snow, air=config.air,
                   max_edging_rad=math.radians(config.controller.max_edging_deg),
                   dt_s=dt_s if dt_s is not None else 1.0 / config.sim.control_hz, terrain=terrain)


def controller_input(obs: Observation, kappa_cmd_1pm: float) -> ControllerInput:
    """What the controller reads, from what the robot observes (the measured curvature is the gyro's
    yaw rate over the speed estimate)."""
    return ControllerInput(
        t_s=obs.t_s, kappa_cmd_1pm=kappa_cmd_1pm, speed_mps=obs.speed_mps,
        kappa_meas_1pm=obs.yaw_rate_radps / max(obs.speed_mps, MIN_SPEED_FOR_CURVATURE_MPS),
        leg_left_m=obs.leg_left_m, leg_right_m=obs.leg_right_m, trunk_rad=obs.trunk_rad,
        leg_left_rate_mps=obs.leg_left_rate_mps, leg_right_rate_mps=obs.leg_right_rate_mps,
        trunk_rate_radps=obs.trunk_rate_radps, edging_rad=obs.edging_rad, phi_rad=obs.phi_rad,
        slope_rad=obs.pitch_rad)


def joint_command(out: ControllerOutput) -> JointCommand:
    return JointCommand(leg_left_m=out.leg_left_m, leg_right_m=out.leg_right_m, trunk_rad=out.trunk_rad)


def control_info(out: ControllerOutput, kappa_cmd_1pm: float, planner_status: str = "", tracks_confirmed: int = 0,
                 detections: Detections | None = None, tracks: TrackList | None = None,
                 passages: tuple[Passage, ...] = ()) -> DriverInfo:
    """The driver's report of a tick: the controller's output with the command, and for the hooks what the
    autonomy saw and planned (none for the open-loop and replay drivers)."""
    return DriverInfo(kappa_cmd_1pm=kappa_cmd_1pm, edging_cmd_rad=out.edging_cmd_rad, zmp_y_est_m=out.zmp_y_est_m,
                      stability_index=out.stability_index, planner_status=planner_status,
                      tracks_confirmed=tracks_confirmed, detections=detections, tracks=tracks, passages=passages)


class SineCurvature:
    """Open loop through the full stability controller: kappa(t) = A sin(2 pi t / T), no perception or planner."""

    def __init__(self, amplitude_1pm: float, period_s: float) -> None:
        self.amplitude_1pm = amplitude_1pm
        self.period_s = period_s
        self._controller: StabilityController | None = None

    def needs_camera(self, config: Config) -> bool:
        return False

    def reset(self, course: Course, config: Config, seed: int) -> None:
        self._controller = build_controller(config)

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]:
        assert self._controller is not None
        obs = result.observation
        kappa = self.amplitude_1pm * math.sin(2.0 * math.pi * obs.t_s / self.period_s)
        out = self._controller.step(controller_input(obs, kappa))
        return joint_command(out), control_info(out, kappa, planner_status="open_loop_sine")

    def summary(self) -> dict[str, Any]:
        return {"mode": "none"}


class PerceptionStage:
    """The closed loop's perception: the source of the config (vision or oracle) updated on every camera frame
    (vision) or every camera period (oracle: ticks 0, n, 2n, ... with n = control_hz / camera.hz), and the track
    list in force. One per episode (``reset``); ``update`` once per control tick, in tick order."""

    def __init__(self) -> None:
        self.pipeline: PerceptionPipeline | None = None
        self.tracks = TrackList(t_s=0.0, source=PerceptionMode.ORACLE, tracks=())
        self._frames_every = 10
        self._tick = 0
        self._confirmed = (self.tracks, 0)  # the last track list and its number of confirmed tracks

    def reset(self, course: Course, config: Config, seed: int) -> None:
        self.pipeline = PerceptionPipeline(course, config, np.random.default_rng([seed, 3]))
        self.tracks = self.pipeline.source.empty()
        self._frames_every = max(1, config.sim.control_hz // config.camera.hz)
        self._tick = 0
        self._confirmed = (self.tracks, 0)

    def update(self, result: StepResult, odometry: Pose2D) -> Detections | None:
        """Perceive the tick's step result when a frame or an oracle period is due; the frame's detections (vision,
        on camera ticks), else None. ``tracks`` is the track list in force after it."""
        assert self.pipeline is not None
        oracle_due = self.pipeline.mode is PerceptionMode.ORACLE and self._tick % self._frames_every == 0
        self._tick += 1
        detections = None
        if result.observation.frame is not None or oracle_due:
            report = self.pipeline.update(result, odometry)
            self.tracks, detections = report.tracks, report.detections
        return detections

    @property
    def confirmed(self) -> int:
        """The number of confirmed tracks in the track list in force (counted once per new list)."""
        if self._confirmed[0] is not self.tracks:  # the tracks change at the camera rate
            self._confirmed = (self.tracks, len(self.tracks.confirmed()))
        return self._confirmed[1]

    def summary(self) -> dict[str, Any]:
        return self.pipeline.summary() if self.pipeline is not None else {"mode": "none"}


def odometry_pose(obs: Observation) -> Pose2D:
    """The odometry's pose of S in W, as perception and the planner read it."""
    return Pose2D(obs.odometry.x_m, obs.odometry.y_m, obs.odometry.heading_rad)


def reads_camera(config: Config) -> bool:
    """Whether the perception of ``config`` reads the trunk camera: vision does, the oracle does not."""
    return PerceptionMode(config.perception.mode) is PerceptionMode.VISION


class Guidance:
    """Perception (``PerceptionStage``) and the planner, stepped together every control tick: the closed loop's
    guidance, which ``Autonomy`` hands to the stability controller and the Gymnasium expert policy
    (``autoski.gym.policies.ExpertPolicy``) gives as its action. One per episode (``reset`` builds the planner)."""

    def __init__(self) -> None:
        self.perception = PerceptionStage()
        self._planner: Planner | None = None

    def reset(self, course: Course, config: Config, seed: int) -> None:
        self._planner = build_planner(config, course=course)
        self.perception.reset(course, config, seed)

    def step(self, result: StepResult) -> tuple[PlannerOutput, Detections | None]:
        """Perceive the tick's step result (when a frame or an oracle period is due) and plan on the tracks in
        force: the plan and the frame's detections (None off camera ticks)."""
        assert self._planner is not None
        obs = result.observation
        odo = odometry_pose(obs)
        detections = self.perception.update(result, odo)
        plan = self._planner.step(PlannerInput(t_s=obs.t_s, odometry_w=odo, speed_mps=obs.speed_mps,
                                               tracks=self.perception.tracks))
        return plan, detections


class Autonomy:
    """The closed loop's brain: perception (vision or oracle) at the camera rate, the planner and the
    stability controller every control tick. One instance per episode (``reset`` builds the parts)."""

    def __init__(self) -> None:
        self._guidance = Guidance()
        self._controller: StabilityController | None = None

    def needs_camera(self, config: Config) -> bool:
        """Vision reads the trunk camera; the oracle does not."""
        return reads_camera(config)

    def reset(self, course: Course, config: Config, seed: int) -> None:
        self._guidance.reset(course, config, seed)
        self._controller = build_controller(config)

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]:
        assert self._controller is not None
        plan, detections = self._guidance.step(result)
        perception = self._guidance.perception
        kappa = plan.kappa_cmd_1pm
        out = self._controller.step(controller_input(result.observation, kappa))
        return joint_command(out), control_info(out, kappa, planner_status=str(plan.status.value),
                                                tracks_confirmed=perception.confirmed, detections=detections,
                                                tracks=perception.tracks, passages=plan.passages)

    def summary(self) -> dict[str, Any]:
        return self._guidance.perception.summary()


@dataclass(frozen=True)
class ReferenceTrack:
    """A recorded run's line, indexed by the distance downhill x: position, heading and curvature command."""

    x_m: FloatArray
    y_m: FloatArray
    heading_rad: FloatArray  # unwrapped
    kappa_cmd_1pm: FloatArray

    @classmethod
    def from_rows(cls, rows: list[TraceRow]) -> ReferenceTrack:
        """The rows' true track (x increasing: the skier goes downhill) and their curvature commands."""
        ahead = [r for r in rows if math.isfinite(r.x_m) and math.isfinite(r.y_m)]
        if len(ahead) < 2:
            raise ValueError("a track replay needs a recorded run of at least two rows")
        return cls(x_m=np.maximum.accumulate(np.array([r.x_m for r in ahead])),
                   y_m=np.array([r.y_m for r in ahead]),
                   heading_rad=np.unwrap(np.array([r.heading_rad for r in ahead])),
                   kappa_cmd_1pm=np.array([r.kappa_cmd_1pm if math.isfinite(r.kappa_cmd_1pm) else 0.0
                                           for r in ahead]))

    def curvature(self, pose: Pose2D, speed_mps: float, preview_s: float) -> float:
        """The curvature to ski the line again from ``pose``: the recorded command at this x (feedforward)
        plus the pure-pursuit correction toward the line with a preview L = v T,
        2 (e_y + L e_psi) / L^2 (e_y: lateral error to the line, e_psi: heading error; both zero on it)."""
        x = pose.x_m
        kappa_ff = float(np.interp(x, self.x_m, self.kappa_cmd_1pm))
        y_ref = float(np.interp(x, self.x_m, self.y_m))
        psi_ref = float(np.interp(x, self.x_m, self.heading_rad))
        e_y = (y_ref - pose.y_m) * math.cos(psi_ref)
        e_psi = (psi_ref - pose.heading_rad + math.pi) % (2.0 * math.pi) - math.pi
        preview_m = max(speed_mps, MIN_SPEED_FOR_CURVATURE_MPS) * preview_s
        return kappa_ff + 2.0 * (e_y + preview_m * e_psi) / (preview_m * preview_m)


class TrackReplay:
    """Skis a recorded run's line again through the stability controller: the same turns with another
    controller setting (the paper's second run: "in both cases performed turns were the same"). No perception
    or planner: the recorded curvature commands, indexed by the distance downhill, are the feedforward, and a
    pure-pursuit correction on the robot's odometry (preview ``run.replay_preview_s``) keeps it on the
    recorded track, which an open-loop replay of the commands drifts from (0.7-0.9 m over the paper's course:
    the other torso setting changes how the carved curvature answers a command)."""

    def __init__(self, rows: list[TraceRow]) -> None:
        self.reference = ReferenceTrack.from_rows(rows)
        self._controller: StabilityController | None = None
        self._preview_s = math.nan  # run.replay_preview_s, set by reset

    def needs_camera(self, config: Config) -> bool:
        return False

    def reset(self, course: Course, config: Config, seed: int) -> None:
        self._controller = build_controller(config)
        self._preview_s = config.run.replay_preview_s

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]:
        assert self._controller is not None
        obs = result.observation
        pose = Pose2D(obs.odometry.x_m, obs.odometry.y_m, obs.odometry.heading_rad)
        kappa = self.reference.curvature(pose, obs.speed_mps, self._preview_s)
        out = self._controller.step(controller_input(obs, kappa))
        return joint_command(out), control_info(out, kappa, planner_status="track_replay")

    def summary(self) -> dict[str, Any]:
        return {"mode": "track_replay"}
