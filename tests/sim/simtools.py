"""Shared builders for the simulator tests: simple courses with exactly known slopes."""

from __future__ import annotations

from sim.course import Bumps, Course, Gate, Slope, Start


def plain_course(angle_deg: float = 7.0, speed_mps: float = 2.0, gates: tuple[Gate, ...] = (),
                 length_m: float = 200.0, cross_deg: float = 0.0, name: str = "plain") -> Course:
    """A constant slope without bumps: the terrain's angle is exactly ``angle_deg`` everywhere."""
    return Course(name=name, seed=0,
                  slope=Slope(length_m=length_m, width_m=60.0, angle_deg=angle_deg, cross_angle_deg=cross_deg,
                              profile=(), bumps=Bumps(amplitude_m=0.0)),
                  start=Start(x_m=5.0, y_m=0.0, heading_deg=0.0, speed_mps=speed_mps), gates=gates,
                  obstacles=(), finish_x_m=length_m - 5.0)
