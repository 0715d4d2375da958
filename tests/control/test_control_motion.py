"""Smooth joint references: rate, acceleration and jerk limits hold, the reference stays in range."""

from __future__ import annotations

import math
import random

import pytest

from control.motion import AxisLimits, AxisState, CriticallyDampedAxis, JerkLimitedAxis, ramp_step

DT = 0.01


def test_jerk_limited_axis_respects_limits_and_arrives() -> None:
    lim = AxisLimits(rate=0.1, accel=0.15, jerk=1.0, lo=-0.12, hi=0.12)
    axis = JerkLimitedAxis(lim, DT)
    rng = random.Random(1)
    st = AxisState(0.0, 0.0, 0.0)
    target = 0.0
    for i in range(3000):
        if i % 150 == 0:
            target = rng.uniform(-0.2, 0.2)          # sometimes beyond the range
        nxt = axis.step(st, target, DT)
        assert abs(nxt.rate) <= lim.rate
        assert lim.lo <= nxt.value <= lim.hi
        assert abs(nxt.value - st.value) <= lim.rate * DT + 1e-15
        assert abs(nxt.acc) <= lim.accel + 1e-9
        assert abs(nxt.acc - st.acc) <= lim.jerk * DT + 1e-9
        st = nxt
    # a reachable target is reached and held
    for _ in range(600):
        st = axis.step(st, 0.05, DT)
    assert st.value == pytest.approx(0.05, abs=1e-9) and st.rate == pytest.approx(0.0, abs=1e-9)


def test_axis_limits_can_change_per_tick() -> None:
    slow = AxisLimits(0.5, 0.5, 5.0, -1.0, 1.0)
    fast = AxisLimits(0.5, 5.0, 50.0, -1.0, 1.0)
    axis = JerkLimitedAxis(slow, DT)
    a = axis.step(AxisState(0.0, 0.0, 0.0), 0.5, DT)
    b = axis.step(AxisState(0.0, 0.0, 0.0), 0.5, DT, fast)
    assert abs(b.acc) > abs(a.acc)


def test_ramp_step_fallback() -> None:
    st = AxisState(0.0, 0.0, 0.0)
    for _ in range(400):
        nxt = ramp_step(st, 0.3, 0.1, 0.5, DT, -0.12, 0.12)
        assert abs(nxt.rate) <= 0.1 and -0.12 <= nxt.value <= 0.12
        if nxt.value != 0.12:                    # reaching the joint limit stops the reference there
            assert abs(nxt.rate - st.rate) <= 0.5 * DT + 1e-15
        st = nxt
    assert st.value == pytest.approx(0.12)


def test_critically_damped_axis_limits_no_overshoot_and_gentle_small_moves() -> None:
    lim = AxisLimits(rate=1.0, accel=3.0, jerk=30.0, lo=-0.61, hi=0.61)
    axis = CriticallyDampedAxis(lim, 4.0)
    rng = random.Random(2)
    st = AxisState(0.0, 0.0, 0.0)
    target = 0.0
    for i in range(3000):
        if i % 120 == 0:
            target = rng.uniform(-0.7, 0.7)            # sometimes beyond the range
        nxt = axis.step(st, target, DT)
        assert abs(nxt.rate) <= lim.rate + 1e-12
        assert lim.lo <= nxt.value <= lim.hi
        assert abs(nxt.acc) <= lim.accel + 1e-9
        if abs(nxt.rate) < lim.rate and lim.lo < nxt.value < lim.hi:
            assert abs(nxt.acc - st.acc) <= lim.jerk * DT + 1e-9
        st = nxt

    def peak_and_overshoot(step: float) -> tuple[float, float]:
        s = AxisState(0.0, 0.0, 0.0)
        peak = over = 0.0
        for _ in range(400):
            s = axis.step(s, step, DT)
            peak = max(peak, abs(s.acc))
            over = max(over, s.value - step)
        assert s.value == pytest.approx(step, abs=1e-4) and abs(s.rate) < 1e-3
        return peak, over

    small, small_over = peak_and_overshoot(math.radians(2.0))
    large, large_over = peak_and_overshoot(math.radians(30.0))
    assert small < 0.2 * lim.accel                    # a 2 deg move: gentle (the time-optimal profile: 3 rad/s^2)
    assert large == pytest.approx(lim.accel)          # a 30 deg move uses the limit
    assert small_over < 1e-6 and large_over < math.radians(0.5)
