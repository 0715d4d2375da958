"""End-to-end replay: seeded closed-loop episodes reproduce their recorded outcome exactly and their continuous
metrics within tolerances measured under 1e-12 m perturbations of the start (tests/data/replay_*.json,
regenerated with tests/data/make_replay.py after an intended change of behaviour).

What is promised: on one machine the same course, config and seed give identical metrics, in this process
and in another one (tested bit for bit here); across machines (another CPU, other SIMD kernels in numpy and
pybullet) the same outcome, and the continuous figures within the recorded tolerances.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from replay_cases import CASES, deviations, replay_metrics

DATA = Path(__file__).resolve().parent / "data"


@pytest.mark.parametrize("name", sorted(CASES))
def test_recorded_episode_is_reproduced_within_tolerance(name: str) -> None:
    recorded = json.loads((DATA / f"replay_{name}.json").read_text(encoding="utf-8"))
    assert deviations(recorded, replay_metrics(name)) == []


def test_the_comparison_catches_a_changed_outcome_and_a_drift_beyond_tolerance() -> None:
    recorded = json.loads((DATA / "replay_oracle.json").read_text(encoding="utf-8"))
    metrics = dict(recorded["outcome"]) | {k: v for k, v in recorded["metrics"].items() if "." not in k}
    metrics["perception"] = {k.split(".", 1)[1]: v for k, v in recorded["metrics"].items() if "." in k}
    assert deviations(recorded, metrics) == []
    key = "max_speed_mps"
    drifted = metrics | {key: metrics[key] + 1.01 * recorded["tolerance"][key]}
    assert [p.split(":")[0] for p in deviations(recorded, drifted)] == [key]
    within = metrics | {key: metrics[key] + 0.99 * recorded["tolerance"][key]}
    assert deviations(recorded, within) == []
    missed = metrics | {"gates_passed": metrics["gates_passed"] - 1}
    assert [p.split(":")[0] for p in deviations(recorded, missed)] == ["gates_passed"]


def test_same_seed_gives_identical_metrics_in_this_process_and_another() -> None:
    """The determinism promise on one machine, bit for bit: twice here, once in a fresh interpreter."""
    first = replay_metrics("oracle")
    assert replay_metrics("oracle") == first
    code = ("import json, sys; sys.path[:0] = [sys.argv[1], sys.argv[2]]; from replay_cases import replay_metrics; "
            "print(json.dumps(replay_metrics('oracle'), sort_keys=True))")
    tests = Path(__file__).resolve().parent
    proc = subprocess.run([sys.executable, "-c", code, str(tests), str(tests.parent)], capture_output=True, text=True,
                          check=True, timeout=600)
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == json.loads(json.dumps(first, sort_keys=True))
