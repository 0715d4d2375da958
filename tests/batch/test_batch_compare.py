"""``autoski compare`` and ``autoski report`` on real batches (short courses, oracle perception): a worse
snow friction and a degraded oracle are flagged as regressions (exit 1), an identical rerun passes
(exit 0); the report has its plots and links failures to their run directories."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from batchtools import assert_one_line_error, small_plan

from autoski.batch.backends.local import LocalBackend
from autoski.batch.compare import Tolerances, bootstrap_intervals, compare_episodes
from autoski.batch.report import PLOTS, missing_parquet_packages
from autoski.batch.runner import run_batch
from autoski.batch.store import EpisodeRecord, ResultStore

SEEDS = (0, 3)


@dataclass(frozen=True)
class Batches:
    db: Path
    runs: Path


@pytest.fixture(scope="module")
def batches(tmp_path_factory: pytest.TempPathFactory) -> Batches:
    root = tmp_path_factory.mktemp("compare")
    db, runs = root / "results.db", root / "runs"
    plans = [
        small_plan("base", SEEDS),
        small_plan("base-rerun", SEEDS),
        small_plan("slow-snow", SEEDS, {"version": 1, "base": {"snow.friction_coefficient": 0.2}}, runs_dir=runs),
        small_plan("noisy-oracle", SEEDS, {"version": 1, "base": {"perception.oracle.position_sigma_m": 2.0,
                                                                  "perception.oracle.dropout_probability": 0.3}}),
    ]
    with ResultStore(db) as store:
        for plan in plans:
            run_batch(plan, store, LocalBackend(jobs=2, timeout_s=120.0), version="test", progress=False)
    return Batches(db=db, runs=runs)


def test_identical_rerun_passes(batches: Batches, run_cli: Any) -> None:
    code, out, err = run_cli("compare", "base", "base-rerun", "--db", str(batches.db))
    assert code == 0, out + err
    assert "3 paired by course hash + variant" in out
    assert "no tracked metric regressed" in out
    for metric in ("gate_pass_rate", "fall_rate", "min_stability_index", "finish_time_s", "perception_error_m",
                   "real_time_factor"):
        assert metric in out


def test_worse_snow_friction_is_a_regression(batches: Batches, run_cli: Any, tmp_path: Path) -> None:
    report = tmp_path / "cmp.json"
    code, out, _err = run_cli("compare", "base", "slow-snow", "--db", str(batches.db), "--json", str(report))
    assert code == 1, out
    assert "REGRESSION:" in out and "gate_pass_rate" in out.split("REGRESSION:")[1]
    assert "finish_rate" in out.split("REGRESSION:")[1]
    assert "seed:0" in out  # the per-episode paired differences
    assert report.exists() and '"regressed": true' in report.read_text()


def test_degraded_oracle_is_a_regression(batches: Batches, run_cli: Any) -> None:
    code, out, _err = run_cli("compare", "base", "noisy-oracle", "--db", str(batches.db))
    assert code == 1, out
    assert "perception_error_m" in out.split("REGRESSION:")[1]


def test_tolerances_file(batches: Batches, run_cli: Any, tmp_path: Path) -> None:
    tol = tmp_path / "tol.yaml"
    tol.write_text("version: 1\nmetrics:\n" + "".join(f"  {m}: {{tracked: false}}\n" for m in (
        "gate_pass_rate", "finish_rate", "min_stability_index", "finish_time_s", "perception_error_m",
        "real_time_factor")), encoding="utf-8")
    code, out, _err = run_cli("compare", "base", "slow-snow", "--db", str(batches.db), "--tolerances", str(tol))
    assert code == 0, out
    assert "worse (untracked)" in out
    tol.write_text("version: 1\nmetrics: {gate_pass_rate: {tolerence: 0.1}}\n", encoding="utf-8")
    code, _out, err = run_cli("compare", "base", "slow-snow", "--db", str(batches.db), "--tolerances", str(tol))
    assert_one_line_error(code, err, str(tol), "metrics.gate_pass_rate.tolerence", "unknown key")
    tol.write_text("version: 1\nconfidence: 1.5\n", encoding="utf-8")
    code, _out, err = run_cli("compare", "base", "slow-snow", "--db", str(batches.db), "--tolerances", str(tol))
    assert_one_line_error(code, err, str(tol), "confidence")


def test_unknown_batch_is_one_line(batches: Batches, run_cli: Any) -> None:
    code, _out, err = run_cli("compare", "base", "nosuch", "--db", str(batches.db))
    assert_one_line_error(code, err, "NEW", "nosuch", "stored: base")
    code, _out, err = run_cli("report", "nosuch", "--db", str(batches.db), "--out", str(batches.db.parent / "x"))
    assert_one_line_error(code, err, "nosuch")


def test_report(batches: Batches, run_cli: Any, tmp_path: Path) -> None:
    out = tmp_path / "report"
    code, stdout, err = run_cli("report", "slow-snow", "--db", str(batches.db), "--out", str(out))
    assert code == 0, err
    assert "index.html" in stdout
    for png in PLOTS:
        assert (out / png).stat().st_size > 1000
    page = (out / "index.html").read_text(encoding="utf-8")
    assert "Failures (3)" in page
    with ResultStore(batches.db, create=False) as store:
        eps = store.episodes("slow-snow")
    assert all(e.status == "timeout" and e.run_dir for e in eps)
    for e in eps:
        assert e.run_dir is not None and (Path(e.run_dir) / "track.png").exists()
        assert Path(e.run_dir).name in page
    code, _o, err = run_cli("report", "slow-snow", "--db", str(batches.db), "--out", str(out))
    assert_one_line_error(code, err, str(out), "--force")
    code, _o, err = run_cli("report", "base", "--db", str(batches.db), "--out", str(out), "--force")
    assert code == 0 and "Failures (0)" in (out / "index.html").read_text(encoding="utf-8")


def test_parquet_export(batches: Batches, run_cli: Any, tmp_path: Path) -> None:
    target = tmp_path / "episodes.parquet"
    code, _out, err = run_cli("report", "base", "--db", str(batches.db), "--parquet", str(target))
    if missing_parquet_packages():
        assert_one_line_error(code, err, "--parquet", "pip install -e '.[parquet]'")
        assert not target.exists()
    else:
        assert code == 0, err
        import pandas as pd

        frame = pd.read_parquet(target)
        assert len(frame) == 3 and "m_gate_pass_rate" in frame.columns


# ---- the statistics on synthetic episodes ------------------------------------------------------


def episode(i: int, rate: float, status: str = "finished", t: float = 20.0) -> EpisodeRecord:
    return EpisodeRecord(batch="x", course_key=f"seed:{i}", course_name=f"c{i}", course_hash=f"h{i}",
                         course_seed=i, variant_name="base", variant_overrides={}, config_hash="c", seed=i,
                         code_version="v", backend="local", worker="w", status=status, failure="", error="",
                         wall_time_s=1.0, attempts=1, run_dir=None, finished_at="",
                         metrics={"gate_pass_rate": rate, "fell": False, "finish_time_s": t,
                                  "min_stability_index": 0.8, "real_time_factor": 50.0})


def test_bootstrap_is_seeded_and_covers_the_mean() -> None:
    data = np.random.default_rng(5).normal(1.0, 0.5, size=(40, 1))
    a = bootstrap_intervals(data, 2000, 0.95, np.random.default_rng(0))
    b = bootstrap_intervals(data, 2000, 0.95, np.random.default_rng(0))
    assert a == b
    lo, hi = a[0]
    assert lo < float(data.mean()) < hi and hi - lo < 0.5


def test_one_flipped_episode_in_forty_is_noise_not_a_regression() -> None:
    base = [episode(i, 1.0) for i in range(40)]
    new = [episode(i, 0.0 if i == 7 else 1.0) for i in range(40)]
    c = compare_episodes("a", base, "b", new, Tolerances())
    rate = next(m for m in c.metrics if m.spec.name == "gate_pass_rate")
    assert rate.diff_mean == pytest.approx(-1 / 40) and rate.diff_ci is not None and rate.diff_ci[1] == 0.0
    assert rate.verdict == "ok" and not c.regressed
    slower = [episode(i, 1.0, t=20.0 * 1.2) for i in range(40)]
    c = compare_episodes("a", base, "b", slower, Tolerances())
    assert [m.spec.name for m in c.regressions] == ["finish_time_s"]
    assert c.matched == 40
