"""Recorded episodes for the replay test: a seeded closed-loop episode's metrics, stored in tests/data/."""

from __future__ import annotations

from typing import Any

from autoski.autonomy import Autonomy
from autoski.config import Config, replace_path
from autoski.runner import run_episode
from sim.course import GeneratorSpec, generate_course

# metrics that depend on the machine, not on the episode
VOLATILE = ("wall_time_s", "real_time_factor")
VOLATILE_PERCEPTION = ("ms_per_update",)

CASES: dict[str, tuple[str, int, int]] = {  # name: (perception mode, course seed, episode seed)
    "oracle": ("oracle", 5, 11),
    "vision": ("vision", 6, 12),
}


def replay_metrics(name: str) -> dict[str, Any]:
    mode, course_seed, seed = CASES[name]
    config = replace_path(Config(), "perception.mode", mode)
    course = generate_course(course_seed, GeneratorSpec(gates=4, obstacles=1))
    result = run_episode(course, config, seed, Autonomy(), render=mode == "vision")
    metrics = {k: v for k, v in result.metrics.items() if k not in VOLATILE}
    metrics["perception"] = {k: v for k, v in metrics["perception"].items() if k not in VOLATILE_PERCEPTION}
    return metrics
