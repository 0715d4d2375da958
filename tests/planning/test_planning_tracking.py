"""The planner's model of the curvature response (planning/tracking.py): dead time, lag, pose prediction.

References are independent: the closed-form step response of a delayed first-order lag, the exact circular arc
of a steady turn, and scipy's ODE integration of the unicycle with the delayed, lagged curvature.
"""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from autoski.config import Config
from perception.messages import Pose2D
from planning.tracking import CurvatureResponse, predict_pose

DT = 0.01


def test_step_response_is_the_delayed_first_order_lag() -> None:
    dead, lag = 0.2, 0.15
    r = CurvatureResponse(dead, lag, DT)
    assert r.dead_time_s == pytest.approx(dead)
    got = []
    for _ in range(100):
        r.push(0.05)
        got.append(r.kappa_1pm)
    t = DT * np.arange(1, 101)
    expected = np.where(t > dead, 0.05 * (1.0 - np.exp(-(t - dead) / lag)), 0.0)
    assert np.asarray(got) == pytest.approx(expected, abs=1e-12)
    assert r.in_flight == pytest.approx([0.05] * 20)


def test_without_dead_time_or_lag_the_command_acts_at_once() -> None:
    r = CurvatureResponse(0.0, 0.0, DT)
    r.push(0.03)
    assert r.kappa_1pm == 0.03 and r.in_flight == ()
    r.reset(0.01)
    assert r.kappa_1pm == 0.01


def test_steady_turn_is_predicted_on_its_circle() -> None:
    """Carving kappa with kappa in flight: the pose over the dead time is on the arc of radius 1/kappa, whatever
    the new command."""
    k, v, dead = 0.06, 5.0, 0.3
    r = CurvatureResponse(dead, 0.2, DT)
    r.reset(k)
    pose, k_end = predict_pose(Pose2D(1.0, 2.0, 0.0), v, r, -0.07, dead)
    phi = v * k * dead
    assert k_end == pytest.approx(k, abs=1e-12)
    assert pose.heading_rad == pytest.approx(phi, abs=1e-12)
    # midpoint-heading steps of 0.05 s: the arc is met to the chord error, below 0.1 mm
    assert pose.x_m == pytest.approx(1.0 + math.sin(phi) / k, abs=1e-4)
    assert pose.y_m == pytest.approx(2.0 + (1.0 - math.cos(phi)) / k, abs=1e-4)


def test_prediction_matches_the_ode_with_commands_in_flight() -> None:
    """Commands issued over the last dead time (a ramp), then a new one held: 0.4 s ahead, the predicted pose
    agrees with scipy's integration of the delayed lag within 2 mm, the curvature within 1e-4 1/m."""
    cfg = Config().planner.tracking
    r = CurvatureResponse.from_config(cfg, DT)
    history = [0.002 * i for i in range(40)]  # 0 -> 0.078 over 0.4 s
    for c in history:
        r.push(c)
    k0 = r.kappa_1pm
    in_flight = list(r.in_flight)
    new_cmd, v, horizon = -0.05, 5.5, cfg.preview_time_s
    pose, k_end = predict_pose(Pose2D(0.0, 0.0, 0.1), v, r, new_cmd, horizon)

    def command(t: float) -> float:
        i = int(t / DT + 1e-9)
        return in_flight[i] if i < len(in_flight) else new_cmd

    def rhs(t: float, s: np.ndarray) -> list[float]:
        _, _, psi, k = s
        return [v * math.cos(psi), v * math.sin(psi), v * k, (command(t) - k) / cfg.curvature_lag_s]

    edges = DT * np.arange(0, round(horizon / DT) + 1)
    s = np.array([0.0, 0.0, 0.1, k0])
    for a, b in pairwise(edges):  # piecewise-constant input: integrate tick by tick
        s = solve_ivp(rhs, (a, b), s, rtol=1e-10, atol=1e-12, first_step=1e-4).y[:, -1]
    assert math.hypot(pose.x_m - s[0], pose.y_m - s[1]) < 2e-3
    assert pose.heading_rad == pytest.approx(s[2], abs=1e-3)
    assert k_end == pytest.approx(s[3], abs=1e-4)
