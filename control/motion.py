"""Smooth joint references: jerk-, acceleration- and rate-limited online trajectories.

No paper equation: this is DESIGN.md section 4's smoothness requirement on the joint motions.

Leg motions must be smooth: a 0.5 m/s leg-speed step throws the robot over its inner ski, 0.1 m/s does
not; and every joint acceleration moves the ZMP (about 0.1 m per 1 m/s^2 of leg acceleration, the
lean inertia about the ski midpoint is ~4 kg m^2 against the ~180 N weight). Each tick a reference
axis (value, rate, acceleration) moves toward its target along ruckig's time-optimal jerk-limited
trajectory; the state is passed in and returned, ruckig only caches. The reference never exceeds its
rate limit and never leaves [lo, hi]. Should ruckig reject an input, a second-order rate/acceleration
limited step (``ramp_step``) takes over for that tick.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ruckig import InputParameter, OutputParameter, Result, Ruckig


class AxisState(NamedTuple):
    """A reference value, its rate and acceleration (units of the joint: m, m/s, m/s^2 or rad, ...)."""

    value: float
    rate: float
    acc: float


class AxisLimits(NamedTuple):
    rate: float
    accel: float
    jerk: float
    lo: float
    hi: float


def ramp_step(state: AxisState, target: float, rate_limit: float, accel_limit: float, dt_s: float,
              lo: float, hi: float) -> AxisState:
    """Second-order limited step: v_des = sign(e) min(v_max, sqrt(2 a_max |e|), |e|/dt), |dv| <= a_max dt."""
    target = lo if target < lo else (hi if target > hi else target)
    e = target - state.value
    ae = abs(e)
    v_des = math.copysign(min(rate_limit, math.sqrt(2.0 * accel_limit * ae), ae / dt_s), e)
    dv = v_des - state.rate
    dv_max = accel_limit * dt_s
    dv = dv_max if dv > dv_max else (-dv_max if dv < -dv_max else dv)
    rate = state.rate + dv
    rate = rate_limit if rate > rate_limit else (-rate_limit if rate < -rate_limit else rate)
    value = state.value + rate * dt_s
    if value > hi:
        value, rate = hi, 0.0
    elif value < lo:
        value, rate = lo, 0.0
    return AxisState(value, rate, dv / dt_s)


class JerkLimitedAxis:
    """One joint reference driven by ruckig (jerk-limited, time-optimal, online)."""

    def __init__(self, limits: AxisLimits, dt_s: float) -> None:
        self.limits = limits
        self._otg = Ruckig(1, dt_s)
        self._in = InputParameter(1)
        self._out = OutputParameter(1)
        self._in.max_velocity = [limits.rate]
        self._in.max_acceleration = [limits.accel]
        self._in.max_jerk = [limits.jerk]
        self._in.target_velocity = [0.0]
        self._in.target_acceleration = [0.0]
        self._dt_s = dt_s
        self._active = limits

    def step(self, state: AxisState, target: float, dt_s: float, limits: AxisLimits | None = None) -> AxisState:
        """One tick toward ``target``; ``limits`` (default: the axis's own) may change from tick to tick."""
        lim = self.limits if limits is None else limits
        if lim is not self._active:
            self._in.max_velocity = [lim.rate]
            self._in.max_acceleration = [lim.accel]
            self._in.max_jerk = [lim.jerk]
            self._active = lim
        target = lim.lo if target < lim.lo else (lim.hi if target > lim.hi else target)
        if dt_s != self._dt_s:
            self._otg.delta_time = dt_s
            self._dt_s = dt_s
        rate0 = lim.rate if state.rate > lim.rate else (-lim.rate if state.rate < -lim.rate else state.rate)
        acc0 = lim.accel if state.acc > lim.accel else (-lim.accel if state.acc < -lim.accel else state.acc)
        inp = self._in
        inp.current_position = [state.value]
        inp.current_velocity = [rate0]
        inp.current_acceleration = [acc0]
        inp.target_position = [target]
        res = self._otg.update(inp, self._out)
        if res != Result.Working and res != Result.Finished:
            return ramp_step(state, target, lim.rate, lim.accel, dt_s, lim.lo, lim.hi)
        out = self._out
        value = float(out.new_position[0])
        rate = float(out.new_velocity[0])
        acc = float(out.new_acceleration[0])
        rate = lim.rate if rate > lim.rate else (-lim.rate if rate < -lim.rate else rate)
        if value > lim.hi:
            value, rate, acc = lim.hi, 0.0, 0.0
        elif value < lim.lo:
            value, rate, acc = lim.lo, 0.0, 0.0
        return AxisState(value, rate, acc)


class CriticallyDampedAxis:
    """One joint reference following its target like a critically damped second-order system, within limits.

    a_cmd = w^2 (target - value) - 2 w rate, then |a| <= accel (changing at most jerk dt per tick),
    |rate| <= rate, value within [lo, hi]. Unlike the time-optimal ruckig profile (full acceleration for
    any move, however small), the acceleration scales with the distance to go: a small move is gentle, a
    large one saturates at the limits; the approach to a fixed target does not overshoot (before the
    limits bite). Used for the trunk, whose every acceleration pushes the ZMP the wrong way.
    """

    def __init__(self, limits: AxisLimits, omega_radps: float) -> None:
        self.limits = limits
        self.omega = omega_radps

    def step(self, state: AxisState, target: float, dt_s: float) -> AxisState:
        lim = self.limits
        target = lim.lo if target < lim.lo else (lim.hi if target > lim.hi else target)
        w = self.omega
        a_cmd = w * w * (target - state.value) - 2.0 * w * state.rate
        a_cmd = lim.accel if a_cmd > lim.accel else (-lim.accel if a_cmd < -lim.accel else a_cmd)
        da = lim.jerk * dt_s
        acc = state.acc + (da if a_cmd - state.acc > da else (-da if a_cmd - state.acc < -da else a_cmd - state.acc))
        rate = state.rate + acc * dt_s
        if rate > lim.rate:
            rate, acc = lim.rate, (lim.rate - state.rate) / dt_s
        elif rate < -lim.rate:
            rate, acc = -lim.rate, (-lim.rate - state.rate) / dt_s
        value = state.value + rate * dt_s
        if value > lim.hi:
            value, rate, acc = lim.hi, 0.0, 0.0
        elif value < lim.lo:
            value, rate, acc = lim.lo, 0.0, 0.0
        return AxisState(value, rate, acc)
