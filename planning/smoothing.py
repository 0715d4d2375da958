"""Online smoothing of the curvature command with ruckig (one DoF, every control cycle).

DESIGN.md section 5: "ruckig smooths kappa online (limits on its rate, acceleration and jerk) every control
cycle". The state (kappa, its rate and acceleration) is ruckig's own output fed back as the next input, so
the command is a jerk-limited trajectory sampled at the control period: every tick respects the rate,
acceleration and jerk limits because ruckig computed it. Ruckig's community version does not plan around
position limits, so the caller clips the target into the curvature bound (planning/limits.py) and ruckig
brakes toward it. Errors (an error ``Result`` or a ``RuckigError`` on invalid input) are returned, never
hidden: the state is then held with zero rate and acceleration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import ruckig

from autoski.foundation.frozen import quick_init


@quick_init
@dataclass(frozen=True)
class SmoothedCurvature:
    kappa_1pm: float
    rate_1pmps: float
    accel_1pmps2: float
    jerk_1pmps3: float
    ok: bool
    result: str  # ruckig's Result name, or the error message


class CurvatureSmoother:
    """Ruckig(1, dt) with kappa as its position."""

    def __init__(self, dt_s: float, rate_max_1pmps: float, accel_max_1pmps2: float, jerk_max_1pmps3: float) -> None:
        if not (dt_s > 0.0 and rate_max_1pmps > 0.0 and accel_max_1pmps2 > 0.0 and jerk_max_1pmps3 > 0.0):
            raise ValueError("the control period and the rate, acceleration and jerk limits must be positive")
        self._otg = ruckig.Ruckig(1, dt_s)
        self._inp = ruckig.InputParameter(1)
        self._out = ruckig.OutputParameter(1)
        self._inp.max_velocity = [rate_max_1pmps]
        self._inp.max_acceleration = [accel_max_1pmps2]
        self._inp.max_jerk = [jerk_max_1pmps3]
        self._inp.target_velocity = [0.0]
        self._inp.target_acceleration = [0.0]
        self.reset()

    def reset(self, kappa_1pm: float = 0.0) -> None:
        self._otg.reset()
        self._kappa = kappa_1pm
        self._rate = 0.0
        self._accel = 0.0
        self._target = math.nan

    @property
    def kappa_1pm(self) -> float:
        return self._kappa

    def step(self, target_1pm: float) -> SmoothedCurvature:
        """One control period toward ``target_1pm`` (already clipped to the bound by the caller)."""
        inp, out = self._inp, self._out
        inp.current_position = [self._kappa]
        inp.current_velocity = [self._rate]
        inp.current_acceleration = [self._accel]
        if target_1pm != self._target:
            inp.target_position = [target_1pm]
            self._target = target_1pm
        try:
            result = self._otg.update(inp, out)
        except ruckig.RuckigError as exc:
            self._rate = self._accel = 0.0
            self._target = math.nan
            return SmoothedCurvature(self._kappa, 0.0, 0.0, 0.0, False, str(exc).strip().replace("\n", " "))
        if result != ruckig.Result.Working and result != ruckig.Result.Finished:
            self._rate = self._accel = 0.0
            return SmoothedCurvature(self._kappa, 0.0, 0.0, 0.0, False, result.name)
        self._kappa = out.new_position[0]
        self._rate = out.new_velocity[0]
        self._accel = out.new_acceleration[0]
        return SmoothedCurvature(self._kappa, self._rate, self._accel, out.new_jerk[0], True, result.name)
