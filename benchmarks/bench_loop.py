"""Real-time factor of the whole closed loop (DESIGN.md section 7): vision (320x240 at 10 Hz) and oracle
perception on the default course, and where the time goes (render, physics, detector, tracker,
planner, controller); and the ceiling, the factor if all but pybullet's own physics step and camera
render took no time (a target above the ceiling is out of reach on that machine, whatever the Python
does). Each mode runs ``REPEATS`` times; the fastest run is reported (the others only slowed by what
else the machine did), with every run's factor beside it.

``python_per_tick`` is the cost of the Python of one control tick of the oracle loop (everything a tick does
but the pybullet calls, each of which is timed and taken off): its median over the ticks of an episode, the
lowest of ``REPEATS`` episodes. ``cpu_reference_s`` times a fixed pure-Python loop, to scale the figures of
one machine (or one moment of a shared machine) to another. Prints one JSON object. Run on one core of an
otherwise idle machine: ``taskset -c 0 python benchmarks/bench_loop.py``.
"""

from __future__ import annotations

import json
import statistics
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import cv2
import pybullet as pb
from timing import time_calls

from autoski.autonomy import Autonomy
from autoski.config import Config, for_course, replace_path
from autoski.runner import EpisodeLoop, run_episode
from control.controller import StabilityController
from perception.detector import GateDetector
from perception.tracker import GateTracker
from planning.planner import Planner
from sim.course import load_course
from sim.dynamics import RobotDynamics
from sim.scene import Scene

COURSE = Path(__file__).resolve().parent.parent / "courses" / "default.yaml"
REPEATS = 3


def measure(mode: str) -> dict[str, Any]:
    config = replace_path(Config(), "perception.mode", mode)
    course = load_course(COURSE)
    spent: dict[str, float] = defaultdict(float)
    floor: dict[str, float] = defaultdict(float)
    undo = [
        time_calls(Scene, "render", "render", spent),
        time_calls(RobotDynamics, "step", "physics", spent),
        time_calls(GateDetector, "detect", "detector", spent),
        time_calls(GateTracker, "update", "tracker", spent),
        time_calls(Planner, "step", "planner", spent),
        time_calls(StabilityController, "step", "controller", spent),
        # pybullet's own C++ (inside the physics and render buckets): what no Python change can remove
        time_calls(pb, "stepSimulation", "pybullet stepSimulation", floor),
        time_calls(pb, "getCameraImage", "pybullet getCameraImage", floor),
    ]
    try:
        t0 = time.perf_counter()
        result = run_episode(course, config, 0, Autonomy(), render=mode == "vision")
        wall = time.perf_counter() - t0
    finally:
        for u in undo:
            u()
    sim_s = result.metrics["sim_time_s"]
    other = wall - sum(spent.values())
    return {
        "status": result.metrics["status"],
        "gates_passed": result.metrics["gates_passed"],
        "sim_time_s": sim_s,
        "wall_time_s": round(wall, 3),
        "real_time_factor": round(sim_s / wall, 2),
        "ms_per_sim_second": {k: round(1000 * v / sim_s, 2) for k, v in sorted(spent.items())}
        | {"other (sim bookkeeping, trace, interaction model)": round(1000 * other / sim_s, 2)},
        "pybullet_ms_per_sim_second": {k: round(1000 * v / sim_s, 2) for k, v in sorted(floor.items())},
        # the factor if everything but pybullet's physics step and camera render took no time
        "ceiling_real_time_factor": round(sim_s / sum(floor.values()), 2),
    }


def oracle_loop() -> EpisodeLoop:
    """The oracle closed loop on the default course, seed 0, without the camera, started."""
    course = load_course(COURSE)
    loop = EpisodeLoop(course, for_course(replace_path(Config(), "perception.mode", "oracle"), course), 0,
                       Autonomy(), render=False)
    loop.start()
    return loop


def python_per_tick(ticks: int = 2000) -> dict[str, Any]:
    """Median Python time of an oracle control tick (wall minus every pybullet call), lowest of the repeats."""
    spent = {"pybullet": 0.0}
    undo = [time_calls(pb, name, "pybullet", spent) for name in dir(pb)
            if not name.startswith("_") and callable(getattr(pb, name)) and not isinstance(getattr(pb, name), type)]
    medians = []
    try:
        for _ in range(REPEATS):
            loop = oracle_loop()
            per_tick = []
            for _ in range(ticks):
                p0 = spent["pybullet"]
                t0 = time.perf_counter()
                loop.tick()
                per_tick.append(time.perf_counter() - t0 - (spent["pybullet"] - p0))
            loop.close()
            medians.append(1e6 * statistics.median(per_tick))
    finally:
        for u in undo:
            u()
    return {"median_us": round(min(medians), 1), "median_us_all_runs": [round(m, 1) for m in medians],
            "ticks": ticks}


def cpu_reference_s() -> float:
    """Seconds of a fixed pure-Python loop (5 million additions), the fastest of three."""
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        total = 0
        for i in range(5_000_000):
            total += i
        best = min(best, time.perf_counter() - t0)
    return round(best, 3)


def fastest(mode: str) -> dict[str, Any]:
    runs = [measure(mode) for _ in range(REPEATS)]
    best = max(runs, key=lambda r: float(r["real_time_factor"]))
    return best | {"real_time_factor_all_runs": [r["real_time_factor"] for r in runs]}


def main() -> None:
    cv2.setNumThreads(1)
    vision = fastest("vision")
    oracle = fastest("oracle")
    out = {"benchmark": "closed_loop", "course": str(COURSE.name), "cpu_reference_s": cpu_reference_s(),
           "vision": vision, "oracle": oracle, "python_per_tick": python_per_tick(),
           "vision_fraction_of_ceiling": round(vision["real_time_factor"] / vision["ceiling_real_time_factor"], 3),
           "oracle_fraction_of_ceiling": round(oracle["real_time_factor"] / oracle["ceiling_real_time_factor"], 3),
           "targets": {"oracle_real_time_factor": 40.0, "vision_fraction_of_ceiling": 0.85,
                       "python_per_tick_median_us": 60.0}}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
