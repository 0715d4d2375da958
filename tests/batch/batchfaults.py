"""Episode functions the batch tests inject (importable by name in spawn workers and Ray workers).

``fake_episode`` returns metrics derived from the task's seed in a few milliseconds; ``faulty_episode``
behaves by the generator seed of the task's course: 1 raises, 2 hangs, 3 kills its worker with
``os._exit``, any other seed is a ``fake_episode``; ``gated_episode`` waits for the file named by the
environment variable ``GATE_ENV`` (inherited by spawned workers) to exist, then is a ``fake_episode``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from autoski.batch.episode import EpisodeOutcome, EpisodeTask

RAISES, HANGS, EXITS = 1, 2, 3
GATE_ENV = "AUTOSKI_TEST_EPISODE_GATE"


def fake_episode(task: EpisodeTask) -> EpisodeOutcome:
    gates = len(task.course["gates"])
    passed = gates - (task.seed % 2)
    friction = float(task.config["snow"]["friction_coefficient"])
    finished = friction < 0.15
    metrics = {"status": "finished" if finished else "timeout", "course": task.course_name, "gates_total": gates,
               "gates_passed": passed if finished else 0, "gates_missed": [] if passed == gates else [gates - 1],
               "gate_pass_rate": (passed if finished else 0) / gates, "obstacle_collisions": 0, "fell": False,
               "finish_time_s": 20.0 + (task.seed % 100) / 10.0 if finished else None,
               "min_stability_index": 0.5 + (task.seed % 7) / 20.0, "wall_time_s": 0.01, "real_time_factor": 2000.0,
               "perception": {"mode": "oracle", "track_position_error_median_m": 0.1}}
    time.sleep(0.02)
    return EpisodeOutcome(status=str(metrics["status"]), metrics=metrics, wall_time_s=0.02)


def faulty_episode(task: EpisodeTask) -> EpisodeOutcome:
    if task.course_seed == RAISES:
        raise RuntimeError(f"injected fault in {task.course_key}")
    if task.course_seed == HANGS:
        time.sleep(3600.0)
    if task.course_seed == EXITS:
        os._exit(3)
    return fake_episode(task)


def gated_episode(task: EpisodeTask) -> EpisodeOutcome:
    gate = Path(os.environ[GATE_ENV])
    deadline = time.monotonic() + 120.0
    while not gate.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    return fake_episode(task)
