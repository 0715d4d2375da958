"""02: track gates over camera frames (perception.source.VisionPerception: detector + Kalman tracker).

Skis a generated course straight down for a few seconds, feeds every camera frame with the odometry pose to
the vision perception source, and prints the confirmed gate tracks against the course's true gates.

    .venv/bin/python examples/02_track.py [SECONDS]
"""

from __future__ import annotations

import math
import sys

import numpy as np

from autoski.config import Config
from autoski.perception_pipeline import perception_sample, perception_source
from perception.messages import Pose2D
from sim.course import generate_course
from sim.messages import JointCommand
from sim.simulator import Simulator


def main(seconds: float = 4.0) -> None:
    config = Config()
    course = generate_course(3)
    source = perception_source(course, config, np.random.default_rng(0))
    sim = Simulator()
    result = sim.reset(course, config.simulator_setup, seed=0, render=True)
    hold = JointCommand(leg_left_m=0.0, leg_right_m=0.0, trunk_rad=0.0)
    tracks = source.empty()
    while result.observation.t_s < seconds:
        if result.observation.frame is not None:
            odo = result.observation.odometry
            tracks = source.update(perception_sample(result, Pose2D(odo.x_m, odo.y_m, odo.heading_rad))).tracks
        result = sim.step(hold)
    sim.close()
    print(f"after {seconds:g} s: {len(tracks.confirmed())} confirmed gate track(s)")
    for t in tracks.confirmed():
        gate = min(course.gates, key=lambda g: math.hypot(g.x_m - t.center_w_m[0], g.y_m - t.center_w_m[1]))
        error = math.hypot(gate.x_m - t.center_w_m[0], gate.y_m - t.center_w_m[1])
        print(f"  track {t.track_id}: {t.color.value:4s} at ({t.center_w_m[0]:6.2f}, {t.center_w_m[1]:5.2f}) m, "
              f"true gate at ({gate.x_m:6.2f}, {gate.y_m:5.2f}) m: {error:.2f} m off")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 4.0)
