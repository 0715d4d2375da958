"""Recorded episodes for the replay test: seeded closed-loop episodes, their outcome and metrics, stored in
tests/data/ with the tolerance each continuous metric is compared within.

A closed loop amplifies the last bit: numpy and pybullet pick SIMD kernels by CPU (AVX-512 or not), so the
same episode on another machine drifts like an episode whose start was moved by 1e-12 m. The tolerances are
therefore measured, not guessed: ``make_replay.py`` skis each case again with its start moved sideways by
``PERTURBATIONS_M`` and stores, per metric, a multiple of the largest deviation seen (with a floor). The
discrete outcome (status, gates passed and missed, collisions, fall) must be the same in every perturbed run;
a case where it is not cannot be a golden test and ``make_replay.py`` refuses it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from autoski.autonomy import Autonomy
from autoski.config import Config, replace_path
from autoski.runner import run_episode
from sim.course import Course, GeneratorSpec, generate_course

# metrics that depend on the machine's speed, not on the episode
VOLATILE = ("wall_time_s", "real_time_factor")
VOLATILE_PERCEPTION = ("ms_per_update",)
# compared exactly on any machine: what the episode achieved
OUTCOME = ("version", "course", "status", "gates_total", "gates_passed", "gates_missed", "gate_pass_rate",
           "obstacle_collisions", "fell", "fall_reason", "end_reason")

CASES: dict[str, tuple[str, int, int]] = {  # name: (perception mode, course seed, episode seed)
    "oracle": ("oracle", 5, 11),
    "vision": ("vision", 6, 12),
}

# sideways moves of the start that stand for another machine's last-bit differences
PERTURBATIONS_M = (1e-12, -1e-12, 3e-12, -3e-12, 1e-11, -1e-11)
TOLERANCE_FACTOR = 2.0  # the stored tolerance: this times the largest deviation seen under the perturbations
RELATIVE_FLOOR = 0.005  # and at least 0.5 % of the value (a metric that happened not to move at all)


def replay_course(name: str, start_shift_m: float = 0.0) -> Course:
    _, course_seed, _ = CASES[name]
    course = generate_course(course_seed, GeneratorSpec(gates=4, obstacles=1))
    return dataclasses.replace(course, start=dataclasses.replace(course.start, y_m=course.start.y_m + start_shift_m))


def replay_metrics(name: str, start_shift_m: float = 0.0) -> dict[str, Any]:
    mode, _, seed = CASES[name]
    config = replace_path(Config(), "perception.mode", mode)
    result = run_episode(replay_course(name, start_shift_m), config, seed, Autonomy(), render=mode == "vision")
    metrics = {k: v for k, v in result.metrics.items() if k not in VOLATILE}
    metrics["perception"] = {k: v for k, v in metrics["perception"].items() if k not in VOLATILE_PERCEPTION}
    return metrics


def flatten(metrics: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"perception": {"updates": 3}}`` as ``{"perception.updates": 3}``."""
    flat: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            flat |= flatten(value, f"{prefix}{key}.")
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def outcome(metrics: dict[str, Any]) -> dict[str, Any]:
    return {k: metrics[k] for k in OUTCOME}


def continuous(metrics: dict[str, Any]) -> dict[str, float | None]:
    """Every number of the metrics that is not part of the outcome (perception counts included: they follow
    the line skied), as floats; None where the metric has no value."""
    flat = flatten({k: v for k, v in metrics.items() if k not in OUTCOME})
    out: dict[str, float | None] = {}
    for key, value in flat.items():
        if isinstance(value, bool) or not isinstance(value, (int, float, type(None))):
            continue
        out[key] = None if value is None else float(value)
    return out


def tolerances(nominal: dict[str, Any], perturbed: list[dict[str, Any]]) -> dict[str, float]:
    """Per continuous metric: TOLERANCE_FACTOR x the largest deviation from ``nominal`` under the perturbations,
    at least RELATIVE_FLOOR of the value (and 1e-6 absolute)."""
    base = continuous(nominal)
    tol: dict[str, float] = {}
    for key, value in base.items():
        if value is None:
            continue
        others = [continuous(p)[key] for p in perturbed]
        spread = max(abs((math.nan if other is None else other) - value) for other in others)
        if not math.isfinite(spread):
            raise ValueError(f"{key}: a perturbed run has no value where the nominal run has {value}")
        tol[key] = round(max(TOLERANCE_FACTOR * spread, RELATIVE_FLOOR * abs(value), 1e-6), 6)
    return tol


def deviations(recorded: dict[str, Any], metrics: dict[str, Any]) -> list[str]:
    """What differs between a recorded case and a new run of it: outcome keys not equal, continuous metrics
    beyond their tolerance, a metric missing on one side. Empty when the run reproduces the recording."""
    problems = [f"{k}: {recorded['outcome'][k]!r} recorded, {v!r} now"
                for k, v in outcome(metrics).items() if recorded["outcome"].get(k) != v]
    now = continuous(metrics)
    for key, value in recorded["metrics"].items():
        got = now.get(key, math.nan)
        if value is None or got is None:
            if value is not got:
                problems.append(f"{key}: {value!r} recorded, {got!r} now")
            continue
        tol = recorded["tolerance"][key]
        if not abs(got - value) <= tol:
            problems.append(f"{key}: {value} recorded +- {tol}, {got} now")
    problems += [f"{key}: new metric {now[key]!r} not recorded" for key in sorted(set(now) - set(recorded["metrics"]))]
    return problems
