"""Helpers of the batch tests: small plans (short generated courses, oracle perception), synthetic episodes
in a store, the CLI in a subprocess, and the one-line error checks."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from autoski.batch.episode import EpisodeOutcome
from autoski.batch.matrix import build_matrix
from autoski.batch.plan import BatchPlan, build_plan, generated_courses
from autoski.batch.store import ResultStore
from sim.course import GeneratorSpec

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
GATES = 3  # short courses: about 1 s of wall time per oracle episode


def small_plan(name: str, seeds: tuple[int, int], matrix: dict[str, Any] | None = None,
               perception: str | None = "oracle", runs_dir: Path | None = None, gates: int = GATES) -> BatchPlan:
    extra = [("perception.mode", perception, "--perception")] if perception else []
    m = build_matrix(matrix or {"version": 1}, "test-matrix.yaml", extra)
    courses = generated_courses(seeds[0], seeds[1], GeneratorSpec(gates=gates))
    return build_plan(name, courses, m, runs_dir, {"seeds": list(seeds), "gates": gates})


def autoski_cli(*args: str, cwd: Path, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "autoski.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env=dict(os.environ), timeout=timeout)


def error_line(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.strip()]


def assert_one_line_error(code: int, stderr: str, *needles: str, expected: int = 2) -> None:
    """Exit ``expected`` (2: bad input), one line on stderr, no traceback, every needle in the line."""
    assert code == expected, stderr
    lines = error_line(stderr)
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


def assert_one_line_io_error(code: int, stderr: str, *needles: str) -> None:
    """Exit 74 (EX_IOERR), one line on stderr, no traceback, every needle in the line."""
    assert_one_line_error(code, stderr, *needles, expected=74)


def synthetic_outcome(status: str, *, failure: str = "", end_reason: str | None = None, rate: float = 1.0,
                      finish_time_s: float | None = 20.0) -> EpisodeOutcome:
    """An episode's outcome without running it: ``status`` with plausible metrics."""
    finished = status == "finished"
    metrics: dict[str, Any] = {"status": status, "gates_total": GATES, "gates_passed": round(rate * GATES),
                               "gate_pass_rate": rate, "gates_missed": [], "obstacle_collisions": 0,
                               "fell": status == "fell", "end_reason": end_reason,
                               "finish_time_s": finish_time_s if finished else None, "min_stability_index": 0.6,
                               "real_time_factor": 100.0, "perception": {"mode": "oracle", "updates": 10}}
    return EpisodeOutcome(status=status, metrics=metrics, error="injected" if failure else "", failure=failure,
                          wall_time_s=0.1, worker="test:0")


def store_synthetic(store: ResultStore, plan: BatchPlan, outcomes: list[EpisodeOutcome]) -> None:
    """Batch ``plan.name`` in ``store`` with ``outcomes[i]`` recorded for the plan's i-th episode."""
    assert len(outcomes) <= len(plan.tasks)
    batch = store.begin_batch(plan.name, plan.spec, plan.spec_hash, len(plan.tasks), "test", "local", plan.configs,
                              {t.course_hash: t.course for t in plan.tasks})
    for task, outcome in zip(plan.tasks, outcomes):
        store.record(batch.id, task, outcome, "test", "local")
