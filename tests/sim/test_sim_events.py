"""Truth events: gates passed or missed, obstacle collisions and clearance, falls, the episode's end."""

from __future__ import annotations

import math

import pytest
from simtools import plain_course

from autoski.config import Config
from sim.course import Course, Gate, Obstacle
from sim.messages import EpisodeStatus, JointCommand
from sim.simulator import Simulator, footprint_clearance


def test_gates_and_obstacles_on_a_straight_run() -> None:
    gates = (Gate(x_m=20.0, y_m=0.5, width_m=4.0, color="red"), Gate(x_m=35.0, y_m=3.0, width_m=4.0, color="blue"),
             Gate(x_m=50.0, y_m=-1.0, width_m=4.0, color="red"))
    base = plain_course(angle_deg=7.0, speed_mps=3.0, gates=gates, length_m=90.0)
    course = Course(name="events", seed=0, slope=base.slope, start=base.start, gates=gates,
                    obstacles=(Obstacle(x_m=42.0, y_m=0.25, radius_m=0.3), Obstacle(x_m=60.0, y_m=2.0, radius_m=0.3)),
                    finish_x_m=70.0)
    cfg = Config()
    sim = Simulator()
    res = sim.reset(course, cfg.simulator_setup, seed=0, render=False)
    while res.status is EpisodeStatus.RUNNING:
        res = sim.step(JointCommand(0.0, 0.0, 0.0))
    sim.close()
    tr = res.truth
    assert res.status is EpisodeStatus.FINISHED
    # y stays about 0: gate 1's poles are at y = 1 and 5, so it is missed
    assert abs(tr.y_m) < 0.1
    assert tr.gates_passed == (0, 2)
    assert tr.gates_missed == (1,)
    assert tr.obstacle_collisions == 1
    assert tr.min_obstacle_clearance_m < 0.0


def test_footprint_clearance_geometry() -> None:
    # skis' rectangle 1.0 m x 0.367 m at the origin heading +x; disc of radius 0.3
    half_l, half_w = 0.5, 0.1835
    assert footprint_clearance(0, 0, 0, half_l, half_w, 0.0, 2.0, 0.3) == pytest.approx(2.0 - 0.1835 - 0.3)
    assert footprint_clearance(0, 0, 0, half_l, half_w, 3.0, 0.0, 0.3) == pytest.approx(2.5 - 0.3)
    corner = math.hypot(1.0 - 0.5, 1.0 - 0.1835) - 0.3
    assert footprint_clearance(0, 0, 0, half_l, half_w, 1.0, 1.0, 0.3) == pytest.approx(corner)
    # rotated by 90 deg the long side faces y
    assert footprint_clearance(0, 0, math.pi / 2, half_l, half_w, 0.0, 2.0, 0.3) == pytest.approx(2.0 - 0.5 - 0.3)
    assert footprint_clearance(0, 0, 0, half_l, half_w, 0.1, 0.0, 0.3) < 0.0


def test_fast_leg_step_throws_the_robot() -> None:
    # DESIGN.md: a 0.5 m/s leg-speed step throws the robot over its inner ski; here a full-stroke step
    course = plain_course(angle_deg=3.0, speed_mps=0.0)
    cfg = Config()
    sim = Simulator()
    res = sim.reset(course, cfg.simulator_setup, seed=0, render=False)
    for _ in range(300):
        res = sim.step(JointCommand(-0.12, 0.12, 0.0))
        if res.status is not EpisodeStatus.RUNNING:
            break
    sim.close()
    assert res.status is EpisodeStatus.FELL
    assert res.truth.fell
    assert res.truth.end_reason


def test_stopping_ends_the_episode() -> None:
    course = plain_course(angle_deg=2.0, speed_mps=1.0)  # friction exceeds the slope: it stops
    sim = Simulator()
    res = sim.reset(course, Config().simulator_setup, seed=0, render=False)
    n = 0
    while res.status is EpisodeStatus.RUNNING and n < 2000:
        res = sim.step(JointCommand(0.0, 0.0, 0.0))
        n += 1
    sim.close()
    assert res.status is EpisodeStatus.TIMEOUT
    assert res.truth.end_reason == "stopped on the slope"
    # v0 / deceleration (mu g cos a - g sin a) to stop, plus the 3 s at rest
    decel = 9.81 * (0.07 * math.cos(math.radians(2.0)) - math.sin(math.radians(2.0)))
    assert res.truth.t_s == pytest.approx(1.0 / decel + 3.0, abs=0.3)
