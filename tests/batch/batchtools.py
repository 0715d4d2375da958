"""Helpers of the batch tests: small plans (short generated courses, oracle perception), the CLI in a
subprocess, and the one-line error check."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from autoski.batch.matrix import build_matrix
from autoski.batch.plan import BatchPlan, build_plan, generated_courses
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
    return [ln for ln in stderr.splitlines() if ln.strip() and "pybullet build time" not in ln]


def assert_one_line_error(code: int, stderr: str, *needles: str) -> None:
    assert code == 2, stderr
    lines = error_line(stderr)
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
