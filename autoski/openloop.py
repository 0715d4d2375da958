"""Open-loop drivers: look at the physics without the autonomy stack.

``ConstantEdging`` holds an edging angle by setting the leg lengths through the edging law of
DESIGN.md section 4, theta = atan((l_right - l_left) / spacing) with l_left + l_right constant,
reaching it with a smooth, speed-limited leg motion (a leg-speed step throws the robot over).
"""

from __future__ import annotations

from typing import Any

from autoski.config import Config
from autoski.runner import DriverInfo
from control.lateral_model import LateralModel, legs_for_edging
from sim.course import Course
from sim.messages import JointCommand, StepResult


class ConstantEdging:
    """Ramp the legs to a constant edging and hold it; trunk at zero."""

    def __init__(self, edging_rad: float, leg_rate_mps: float = 0.05) -> None:
        self.edging_rad = edging_rad
        self.leg_rate_mps = leg_rate_mps
        self._q = 0.0
        self._dt = 0.01
        self._target = 0.0

    def needs_camera(self, config: Config) -> bool:
        return False

    def reset(self, course: Course, config: Config, seed: int) -> None:
        legs = legs_for_edging(LateralModel.from_config(config.robot, config.ski), self.edging_rad)
        self._target = legs.leg_right_m
        self._q = 0.0
        self._dt = 1.0 / config.sim.control_hz

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]:
        step = self.leg_rate_mps * self._dt
        self._q += max(-step, min(step, self._target - self._q))
        cmd = JointCommand(leg_left_m=-self._q, leg_right_m=self._q, trunk_rad=0.0)
        return cmd, DriverInfo(edging_cmd_rad=self.edging_rad, planner_status="open_loop")

    def summary(self) -> dict[str, Any]:
        return {"mode": "none"}
