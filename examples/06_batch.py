"""06: a small batch regression (autoski.batch: plan, local backend, SQLite store, compare).

Runs two generated courses under two variants of the config (the torso locked and controlled) on one local
worker into a results store, then compares the variants' episodes as ``autoski compare`` would.

    .venv/bin/python examples/06_batch.py [DB_FILE]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from autoski.batch.backends.local import LocalBackend
from autoski.batch.matrix import build_matrix
from autoski.batch.plan import build_plan, generated_courses
from autoski.batch.runner import run_batch
from autoski.batch.store import ResultStore
from sim.course import GeneratorSpec


def main(db: Path) -> None:
    courses = generated_courses(0, 2, GeneratorSpec(gates=3))
    for torso in ("locked", "controlled"):
        matrix = build_matrix({"version": 1, "base": {"perception.mode": "oracle", "controller.torso": torso}},
                              "example")
        plan = build_plan(f"example-{torso}", courses, matrix)
        store = ResultStore(db)
        summary = run_batch(plan, store, LocalBackend(jobs=1, timeout_s=300.0), progress=False)
        print(f"{plan.name}: {summary.stored} episodes stored, gate pass rate {summary.gate_pass_rate}")
        for ep in store.episodes(plan.name):
            print(f"  {ep.course_key}: {ep.status}, gates {ep.metrics.get('gates_passed')}/"
                  f"{ep.metrics.get('gates_total')}, least index {ep.metrics.get('min_stability_index')}")
        store.close()
    print(f"store: {db}")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
        print(f"compare them: autoski compare example-locked example-controlled --db {sys.argv[1]}")
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp) / "example.db")
