"""Rates of measured signals for the controller: a filtered finite difference (no paper equation).

The stability index rate and the rate of the radial acceleration (fuzzy inputs, paper section 3.3) and
the joint accelerations fed to the Newton-Euler pass (eqs. 9-13) come from differencing samples
at the control rate, smoothed by a first-order low-pass of time constant tau (tau = 0: raw).
"""

from __future__ import annotations


def filtered_rate(prev_value: float, value: float, prev_rate: float, dt_s: float, tau_s: float) -> float:
    """Low-passed (value - prev_value) / dt: rate += dt / (tau + dt) (raw - rate)."""
    raw = (value - prev_value) / dt_s
    return prev_rate + dt_s / (tau_s + dt_s) * (raw - prev_rate)
