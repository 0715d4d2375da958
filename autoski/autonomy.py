"""Drivers built on the stability controller: the bridge from the simulator's observation to the
controller's input, a sinusoidal-curvature open loop (issue "Stability control", item 6), the full
autonomy stack (perception, planning, control) of the closed loop, and a command replay that skis a recorded
run's curvature commands again (the paper's second run, "in both cases performed turns were the same").
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from autoski.config import Config
from autoski.perception_pipeline import PerceptionPipeline
from autoski.runner import DriverInfo
from autoski.trace import TraceRow
from control.controller import StabilityController
from control.messages import ControllerInput, ControllerOutput
from perception.messages import PerceptionSource, Pose2D, TrackList
from planning.messages import PlannerInput, PlannerOutput
from planning.planner import Planner
from sim.course import Course
from sim.messages import JointCommand, Observation, StepResult

MIN_SPEED_FOR_CURVATURE_MPS = 0.5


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


def control_info(out: ControllerOutput, kappa_cmd_1pm: float, planner_status: str = "",
                 tracks_confirmed: int = 0) -> DriverInfo:
    return DriverInfo(kappa_cmd_1pm=kappa_cmd_1pm, edging_cmd_rad=out.edging_cmd_rad, zmp_y_est_m=out.zmp_y_est_m,
                      stability_index=out.stability_index, planner_status=planner_status,
                      tracks_confirmed=tracks_confirmed)


class SineCurvature:
    """Open loop through the full stability controller: kappa(t) = A sin(2 pi t / T), no perception or planner."""

    def __init__(self, amplitude_1pm: float, period_s: float) -> None:
        self.amplitude_1pm = amplitude_1pm
        self.period_s = period_s
        self._controller: StabilityController | None = None

    def reset(self, course: Course, config: Config, seed: int, first: StepResult) -> None:
        self._controller = StabilityController(config)

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]:
        assert self._controller is not None
        obs = result.observation
        kappa = self.amplitude_1pm * math.sin(2.0 * math.pi * obs.t_s / self.period_s)
        out = self._controller.step(controller_input(obs, kappa))
        return joint_command(out), control_info(out, kappa, planner_status="open_loop_sine")

    def summary(self) -> dict[str, Any]:
        return {"mode": "none"}


class Autonomy:
    """The closed loop's brain: perception (vision or oracle) at the camera rate, the planner and the
    stability controller every control tick. One instance per episode (``reset`` builds the parts)."""

    def __init__(self) -> None:
        self._planner: Planner | None = None
        self._controller: StabilityController | None = None
        self._perception: PerceptionPipeline | None = None
        self.tracks = TrackList(t_s=0.0, source=PerceptionSource.ORACLE, tracks=())
        self.last_plan: PlannerOutput | None = None
        self.passage_points: dict[int, tuple[float, float]] = {}
        self._frames_every = 10
        self._tick = 0
        self._confirmed = (self.tracks, 0)  # the last track list and its number of confirmed tracks
        self._passages: object = None  # the last plan's passages, already in passage_points

    def reset(self, course: Course, config: Config, seed: int, first: StepResult) -> None:
        self._planner = Planner(config)
        self._controller = StabilityController(config)
        self._perception = PerceptionPipeline(course, config, np.random.default_rng([seed, 3]))
        self.tracks = self._perception.empty()
        self.passage_points = {}
        self._frames_every = max(1, config.sim.control_hz // config.camera.hz)
        self._tick = 0
        self._confirmed = (self.tracks, 0)
        self._passages = None

    @property
    def perception(self) -> PerceptionPipeline:
        assert self._perception is not None
        return self._perception

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]:
        assert self._planner is not None and self._controller is not None and self._perception is not None
        obs = result.observation
        odo = Pose2D(obs.odometry.x_m, obs.odometry.y_m, obs.odometry.heading_rad)
        oracle_due = self._perception.mode == "oracle" and self._tick % self._frames_every == 0
        self._tick += 1
        if obs.frame is not None or oracle_due:
            self.tracks = self._perception.update(result, odo)
        plan = self._planner.step(PlannerInput(t_s=obs.t_s, odometry_w=odo, speed_mps=obs.speed_mps,
                                               tracks=self.tracks))
        self.last_plan = plan
        if plan.passages is not self._passages:  # a plan between replans carries the same passages
            self._passages = plan.passages
            for p in plan.passages:
                self.passage_points[p.gate_id] = p.passage_w_m
        if self._confirmed[0] is not self.tracks:  # the tracks change at the camera rate
            self._confirmed = (self.tracks, len(self.tracks.confirmed()))
        kappa = plan.kappa_cmd_1pm
        out = self._controller.step(controller_input(obs, kappa))
        return joint_command(out), control_info(out, kappa, planner_status=str(plan.status.value),
                                                tracks_confirmed=self._confirmed[1])

    def summary(self) -> dict[str, Any]:
        return self.perception.summary() if self._perception is not None else {"mode": "none"}


class CommandReplay:
    """Skis the curvature commands of a recorded run again, tick by tick, through the stability controller:
    the same turns with another controller setting (the paper's second run: "in both cases performed turns
    were the same"). No perception or planner; past the recording the last command is held."""

    def __init__(self, rows: list[TraceRow]) -> None:
        if not rows:
            raise ValueError("a command replay needs a recorded run")
        self._kappas = [r.kappa_cmd_1pm if math.isfinite(r.kappa_cmd_1pm) else 0.0 for r in rows]
        self._controller: StabilityController | None = None
        self._tick = 0

    def reset(self, course: Course, config: Config, seed: int, first: StepResult) -> None:
        self._controller = StabilityController(config)
        self._tick = 0

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]:
        assert self._controller is not None
        kappa = self._kappas[min(self._tick, len(self._kappas) - 1)]
        self._tick += 1
        out = self._controller.step(controller_input(result.observation, kappa))
        return joint_command(out), control_info(out, kappa, planner_status="command_replay")

    def summary(self) -> dict[str, Any]:
        return {"mode": "command_replay"}
