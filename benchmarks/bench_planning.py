"""Benchmark of one planner tick (planning/, target <= 50 us median on one core; DESIGN.md section 7 budgets
100 us for the whole control tick).

One tick = ``Planner.step``: course memory, passage windows, the line (replanned every
``planner.replan_period_s`` and whenever the gates or obstacles ahead change), the tracking law, the limits
and the ruckig update. The inputs are recorded from a kinematic closed loop (unicycle, curvature lag 0.3 s,
speed 2 -> 6 m/s) on generated courses with 0, 1 and 2 obstacles, the tracks reported at the camera rate
(10 Hz) within 25 m and +-40 deg; the recorded inputs are then replayed into a fresh planner and each step
timed. The planner knows each course's terrain (``build_planner(..., course=...)``), so every replan predicts the
speed along its line (planning/speed.py; target <= 1 ms median for the replan with it). Prints one JSON object: the
median, percentiles, the medians of ticks with and without a replan and of the speed prediction alone (a 45 m line
with the planner's node spacing, on a hard-tier course's terrain).
"""

from __future__ import annotations

import json
import math
import os
import statistics
import time

import numpy as np
from testmodules import load_test_module

from autoski.autonomy import build_planner
from autoski.config import Config
from perception.messages import (
    Pose2D,
    TrackList,
)
from planning import PlannerInput
from planning.planner import PREDICTION_STEP_M
from planning.speed import SpeedModel, line_speeds
from planning.terrain import TerrainField, TerrainGrid
from sim.course import Course, GeneratorSpec, generate_course

SEEDS = (1, 2, 3)  # 1, 2 and 0 obstacles
REPEATS = 3


# the kinematic planner loop of the planning tests: the track lists an oracle with a 25 m, +-40 deg view hands
# the planner, and the speed profile
LOOP = load_test_module("planning/planning_loop.py", "planning_loop")
VIEW_RANGE_M = 25.0
VIEW_HALF_FOV_RAD = math.radians(40.0)


def _tracks(t_s: float, pose: Pose2D, course: Course) -> TrackList:
    tracks: TrackList = LOOP.track_list(t_s, pose, course, VIEW_RANGE_M, VIEW_HALF_FOV_RAD)
    return tracks


def _record(cfg: Config, course: Course) -> list[PlannerInput]:
    planner = build_planner(cfg, course=course)
    dt = 1.0 / cfg.sim.control_hz
    x, y, psi, kappa, t = course.start.x_m, course.start.y_m, 0.0, 0.0, 0.0
    tracks = _tracks(0.0, Pose2D(x, y, psi), course)
    out: list[PlannerInput] = []
    k = 0
    while x < course.finish_x_m and t < 90.0:
        v = LOOP.speed_profile_mps(t)
        pose = Pose2D(x, y, psi)
        if k % (cfg.sim.control_hz // cfg.camera.hz) == 0:
            tracks = _tracks(t, pose, course)
        inp = PlannerInput(t, pose, v, tracks)
        out.append(inp)
        cmd = planner.step(inp).kappa_cmd_1pm
        kappa += (cmd - kappa) * (1.0 - math.exp(-dt / 0.3))
        dpsi = v * kappa * dt
        x += v * dt * math.cos(psi + 0.5 * dpsi)
        y += v * dt * math.sin(psi + 0.5 * dpsi)
        psi += dpsi
        t += dt
        k += 1
    return out


def _prediction_us(cfg: Config) -> float:
    """Median time of one speed prediction along a 45 m slalom-like line on a hard-tier course's terrain, with
    the planner's node spacing."""
    course = generate_course(7, GeneratorSpec.for_difficulty("hard"))
    grid = course.terrain(cfg.sim.terrain_cell_m)
    field = TerrainField(TerrainGrid(xs_m=grid.xs, ys_m=grid.ys, heights_m=grid.heights))
    model = SpeedModel.from_config(robot=cfg.robot, snow=cfg.snow, air=cfg.air)
    xs = 40.0 + PREDICTION_STEP_M * np.arange(round(45.0 / PREDICTION_STEP_M) + 1, dtype=np.float64)
    ys = 2.0 * np.sin(2.0 * math.pi * xs / 24.0)
    times = []
    for _ in range(300):
        t0 = time.perf_counter_ns()
        line_speeds(field, model, xs, ys, 0.5, 8.0)
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) / 1000.0


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    cfg = Config()
    courses = [generate_course(seed, GeneratorSpec(obstacles=seed % 3)) for seed in SEEDS]
    runs = [_record(cfg, course) for course in courses]
    clock = time.perf_counter_ns
    best: tuple[list[int], list[bool]] | None = None
    for _ in range(REPEATS):
        samples: list[int] = []
        replans: list[bool] = []
        for course, inputs in zip(courses, runs):
            planner = build_planner(cfg, course=course)
            for inp in inputs:
                before = planner.plan
                t0 = clock()
                planner.step(inp)
                samples.append(clock() - t0)
                replans.append(planner.plan is not before)
        if best is None or statistics.median(samples) < statistics.median(best[0]):
            best = (samples, replans)
    assert best is not None
    samples, replans = best
    prediction = _prediction_us(cfg)
    ordered = sorted(samples)
    with_plan = [s for s, r in zip(samples, replans) if r]
    without = [s for s, r in zip(samples, replans) if not r]

    def pct(p: float) -> float:
        return ordered[min(len(ordered) - 1, int(p * len(ordered)))] / 1000.0

    result: dict[str, float | int | str | bool] = {
        "benchmark": "planner_tick",
        "ticks": len(samples),
        "median_us": statistics.median(samples) / 1000.0,
        "p90_us": pct(0.90),
        "p99_us": pct(0.99),
        "max_us": ordered[-1] / 1000.0,
        "mean_us": statistics.fmean(samples) / 1000.0,
        "replan_fraction": len(with_plan) / len(samples),
        "median_without_replan_us": statistics.median(without) / 1000.0 if without else math.nan,
        "median_replan_us": statistics.median(with_plan) / 1000.0 if with_plan else math.nan,
        "median_prediction_us": prediction,
        "target_median_us": 50.0,
        "target_median_replan_us": 1000.0,
    }
    result["meets_target"] = statistics.median(samples) / 1000.0 <= 50.0
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
