"""The numbered examples run as written and print what they promise (each in its own interpreter, from a
folder outside the repository)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def run_example(name: str, *args: str, cwd: Path) -> str:
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, cwd=cwd,
                          timeout=600, env=os.environ | {"PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_the_examples_are_numbered_and_each_is_tested() -> None:
    names = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert names == ["01_detect_gates.py", "02_track.py", "03_plan_line.py", "04_stability_controller.py",
                     "05_episode.py", "06_batch.py", "07_gym_expert_vs_random.py", "08_gym_train_sb3.py"]


def test_01_detects_the_first_gate(tmp_path: Path) -> None:
    out = run_example("01_detect_gates.py", cwd=tmp_path)
    gates = re.findall(r"gate at +([\d.]+) m", out)
    assert gates and all(5.0 < float(r) < 30.0 for r in gates), out


def test_02_tracks_gates_within_half_a_metre(tmp_path: Path) -> None:
    out = run_example("02_track.py", "4", cwd=tmp_path)
    errors = [float(e) for e in re.findall(r"([\d.]+) m off", out)]
    assert errors and max(errors) < 0.5, out


def test_03_plans_through_both_gates_clear_of_the_rock(tmp_path: Path) -> None:
    out = run_example("03_plan_line.py", cwd=tmp_path)
    assert re.search(r"gate 0: pass at", out) and re.search(r"gate 1: pass at", out), out
    clearances = [float(c) for c in re.findall(r"clearance (-?[\d.]+) m", out)]
    assert clearances and min(clearances) > 0.0, out


def test_04_the_controller_edges_into_the_turn_and_stays_stable(tmp_path: Path) -> None:
    out = run_example("04_stability_controller.py", "0.12", cwd=tmp_path)
    edging = [float(e) for e in re.findall(r"edging +([\d.]+) deg", out)]
    index = [float(i) for i in re.findall(r"index ([+-][\d.]+)", out)]
    assert edging[-1] > 5.0 and index[-1] > 0.5, out


@pytest.mark.slow
def test_05_skis_the_course_and_writes_the_run(tmp_path: Path) -> None:
    out = run_example("05_episode.py", "oracle", str(tmp_path / "run"), cwd=tmp_path)
    assert "finished, gates 4/4, collisions 0" in out, out
    assert (tmp_path / "run" / "metrics.json").exists() and (tmp_path / "run" / "track.png").exists()


@pytest.mark.slow
def test_06_runs_both_variants_into_the_store(tmp_path: Path) -> None:
    out = run_example("06_batch.py", str(tmp_path / "r.db"), cwd=tmp_path)
    assert out.count("2 episodes stored") == 2, out
    assert (tmp_path / "r.db").exists()


def test_07_the_expert_passes_every_gate_and_scores_above_the_random_policy(tmp_path: Path) -> None:
    out = run_example("07_gym_expert_vs_random.py", "1", "3", cwd=tmp_path)
    expert = re.search(r"expert: return ([-\d.]+) .* gates (\d+)/(\d+)", out)
    random = re.search(r"random: return ([-\d.]+) .* gates (\d+)/(\d+)", out)
    assert expert and random, out
    assert expert.group(2) == expert.group(3) == "3", out
    assert float(random.group(1)) < float(expert.group(1)), out


def test_08_trains_with_stable_baselines3_when_the_extra_is_installed(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")  # the optional extra sb3: not installed by make test
    out = run_example("08_gym_train_sb3.py", "1024", "2", cwd=tmp_path)
    assert re.search(r"PPO, 1024 steps", out) and re.search(r"trained: return", out), out
