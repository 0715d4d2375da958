"""Simulator speed: physics-only real-time factor, ms per rendered 320x240 frame, and the whole simulator
(physics + 10 Hz rendering) on a generated course. Prints one JSON object.

Run on one core: ``taskset -c 0 .venv/bin/python benchmarks/bench_sim.py``.
"""

from __future__ import annotations

import json
import math
import statistics
import time

from autoski.config import Config
from sim.course import generate_course
from sim.messages import EpisodeStatus, JointCommand
from sim.simulator import Simulator


def _drive(sim: Simulator, ticks: int) -> tuple[float, int]:
    """Ski a gentle +-2 deg edging S (so that the view changes) for ``ticks``; (wall seconds, ticks done)."""
    t0 = time.perf_counter()
    n = 0
    for k in range(ticks):
        q = 0.005 * math.sin(2 * math.pi * k / 500.0)
        res = sim.step(JointCommand(-q, q, 0.0))
        n += 1
        if res.status is not EpisodeStatus.RUNNING:
            break
    return time.perf_counter() - t0, n


def main() -> None:
    cfg = Config()
    course = generate_course(3)
    sim = Simulator()
    ticks = 2000  # 20 s of simulated time
    sim.reset(course, cfg.simulator_setup, seed=0, render=False)
    wall_phys, n_phys = _drive(sim, ticks)
    sim.reset(course, cfg.simulator_setup, seed=0, render=True)
    wall_full, n_full = _drive(sim, ticks)
    scene = sim.scene
    assert scene is not None
    pose = sim.camera_pose_w()
    times = []
    for _ in range(50):
        t0 = time.perf_counter()
        scene.render(pose)
        times.append(time.perf_counter() - t0)
    tiles = scene.visible_tiles()
    sim.close()
    dt = 1.0 / cfg.sim.control_hz
    print(json.dumps({
        "benchmark": "sim",
        "course": course.name,
        "physics_hz": cfg.sim.physics_hz,
        "control_hz": cfg.sim.control_hz,
        "camera_hz": cfg.camera.hz,
        "physics_only_real_time_factor": round(n_phys * dt / wall_phys, 2),
        "physics_ms_per_control_tick": round(1000 * wall_phys / n_phys, 4),
        "render_ms_per_frame_median": round(1000 * statistics.median(times), 3),
        "render_visible_tiles": tiles,
        "render_total_tiles": len(scene.tiles),
        "sim_with_camera_real_time_factor": round(n_full * dt / wall_full, 2),
        "target_sim_with_camera_real_time_factor": 12.0,
    }))


if __name__ == "__main__":
    main()
