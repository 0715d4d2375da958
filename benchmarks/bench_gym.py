"""Speed of the Gymnasium environment against the loop it wraps: the oracle ``autoski run``
(``autoski.episode.run_autonomy``) and ``autoski/Slalom-v0`` at its default 10 Hz decision rate with the ``state``
observation and the ``curvature`` action, on the same generated courses (easy tier, 8 gates, seeds 0-2) and seeds.

Through the environment two policies: the expert (``autoski.gym.policies.ExpertPolicy``: the stack's oracle
perception and planner every control tick, as in the run, so the two do the same work and the difference is what
the environment adds: observations, reward, info, the action's hold) and a constant zero curvature (the
environment with no planner: what an agent pays besides its own inference). Each figure is the simulated seconds
per wall second over the courses (one decision is 0.1 s) and per second of this process's CPU time (the figure a
busy machine disturbs less), the fastest of ``REPEATS`` rounds; the three are measured in turn within each round,
so that a change of the machine's load hits them alike. ``env_vs_run`` is the expert's figure over the run's in the
same round (the median over the rounds), which the target asks to be >= 0.8. Prints one JSON object. Run on one
core: ``taskset -c 0 python benchmarks/bench_gym.py``.
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from autoski.config import Config, replace_path
from autoski.course_tiers import generate
from autoski.episode import run_autonomy
from autoski.gym.env import SlalomEnv
from autoski.gym.policies import ExpertPolicy, Policy
from sim.course import Course

SEEDS = (0, 1, 2)
GATES = 8
REPEATS = 3
TARGET_ENV_VS_RUN = 0.8


def _courses() -> list[tuple[int, Course]]:
    return [(s, generate(s, "easy", gates=GATES, obstacles=0, config=Config())) for s in SEEDS]


def run_rate(courses: list[tuple[int, Course]], config: Config) -> dict[str, Any]:
    sim_s = wall = cpu = 0.0
    gates = 0
    for seed, course in courses:
        t0, c0 = time.perf_counter(), time.process_time()
        episode, _ = run_autonomy(course, config, seed)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        sim_s += episode.metrics["sim_time_s"]
        gates += episode.metrics["gates_passed"]
    return {"sim_s_per_s": round(sim_s / wall, 2), "sim_s_per_cpu_s": round(sim_s / cpu, 2),
            "sim_time_s": round(sim_s, 2), "gates_passed": gates}


def env_rate(courses: list[tuple[int, Course]], config: Config,
             policy_for: Callable[[SlalomEnv], Policy]) -> dict[str, Any]:
    sim_s = wall = cpu = 0.0
    steps = gates = 0
    for seed, course in courses:
        env = SlalomEnv(config=config, course=course)
        policy = policy_for(env)
        t0, c0 = time.perf_counter(), time.process_time()
        obs, info = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            steps += 1
            done = terminated or truncated
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        sim_s += info["metrics"]["sim_time_s"]
        gates += info["metrics"]["gates_passed"]
        env.close()
    return {"steps_per_s": round(steps / wall, 1), "sim_s_per_s": round(sim_s / wall, 2),
            "steps_per_cpu_s": round(steps / cpu, 1), "sim_s_per_cpu_s": round(sim_s / cpu, 2), "steps": steps,
            "sim_time_s": round(sim_s, 2), "gates_passed": gates}


def _best(runs: list[dict[str, Any]]) -> dict[str, Any]:
    best = max(runs, key=lambda r: float(r["sim_s_per_s"]))
    return best | {"sim_s_per_s_all_rounds": [r["sim_s_per_s"] for r in runs]}


def main() -> None:
    config = replace_path(Config(), "perception.mode", "oracle")
    courses = _courses()
    runs: list[dict[str, Any]] = []
    experts: list[dict[str, Any]] = []
    zeros: list[dict[str, Any]] = []
    for _ in range(REPEATS):
        runs.append(run_rate(courses, config))
        experts.append(env_rate(courses, config, ExpertPolicy))
        zeros.append(env_rate(courses, config, lambda env: (lambda obs: np.zeros(1))))
    ratios = [e["sim_s_per_s"] / r["sim_s_per_s"] for e, r in zip(experts, runs, strict=True)]
    cpu_ratios = [e["sim_s_per_cpu_s"] / r["sim_s_per_cpu_s"] for e, r in zip(experts, runs, strict=True)]
    out = {"benchmark": "gym_env", "courses": f"easy, {GATES} gates, seeds {SEEDS[0]}-{SEEDS[-1]}",
           "decision_hz": 10, "observation": "state", "action": "curvature",
           "oracle_run": _best(runs), "env_expert": _best(experts), "env_zero_curvature": _best(zeros),
           "env_vs_run": round(statistics.median(ratios), 3), "env_vs_run_all_rounds": [round(r, 3) for r in ratios],
           "env_vs_run_cpu": round(statistics.median(cpu_ratios), 3),
           "targets": {"env_vs_run": TARGET_ENV_VS_RUN}}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
