"""01: detect gates in the trunk camera's view (perception.detector, DESIGN.md section 5).

Renders the first camera frame of a generated course with the simulator, runs the OpenCV detector on it and
prints each gate it finds: colour, range, and the ground position in the skier frame S.

    .venv/bin/python examples/01_detect_gates.py [COURSE_SEED]
"""

from __future__ import annotations

import sys

from autoski.config import Config
from autoski.perception_pipeline import camera_pose_s
from perception.camera import PinholeCamera
from perception.detector import GateDetector
from sim.course import generate_course
from sim.messages import JointCommand
from sim.simulator import Simulator


def main(course_seed: int = 3) -> None:
    config = Config()
    course = generate_course(course_seed)
    sim = Simulator()
    result = sim.reset(course, config.simulator_setup, seed=0, render=True)
    hold = JointCommand(leg_left_m=0.0, leg_right_m=0.0, trunk_rad=0.0)
    while result.observation.frame is None:  # the camera runs at 10 Hz, the control loop at 100 Hz
        result = sim.step(hold)
    frame = result.observation.frame
    sim.close()
    detector = GateDetector(PinholeCamera.from_config(config.camera), config.perception.gate,
                            config.perception.detector)
    detections = detector.detect(frame.rgb, camera_pose_s(frame), frame.t_s)
    print(f"course {course.name}, frame at t = {frame.t_s:.2f} s: {len(detections.gates)} gate(s)")
    for g in detections.gates:
        print(f"  {g.color.value:4s} gate at {g.range_m:5.1f} m, centre in S ({g.center_s_m[0]:.2f}, "
              f"{g.center_s_m[1]:.2f}) m, {len(g.poles)} pole(s) seen")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
