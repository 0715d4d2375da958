"""The SQLite store: WAL, unique key per (batch, course hash, variant), metric columns, plan check."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from batchtools import small_plan

from autoski.batch.episode import EpisodeOutcome
from autoski.batch.store import ResultStore
from autoski.config import ConfigError


def outcome(rate: float, extra: dict[str, object] | None = None) -> EpisodeOutcome:
    metrics: dict[str, object] = {"status": "finished", "gates_total": 3, "gates_passed": 3, "gate_pass_rate": rate,
                                  "gates_missed": [], "fell": False, "perception": {"mode": "oracle", "updates": 5}}
    metrics.update(extra or {})
    return EpisodeOutcome(status="finished", metrics=metrics, wall_time_s=0.5, worker="w")


def test_record_once_per_key_and_columns(tmp_path: Path) -> None:
    plan = small_plan("b", (0, 2))
    db = tmp_path / "r.db"
    with ResultStore(db) as store:
        assert store.journal_mode == "wal"
        batch = store.begin_batch(plan.name, plan.spec, plan.spec_hash, len(plan.tasks), "v1", "local",
                                  plan.configs, {t.course_hash: t.course for t in plan.tasks})
        t0, t1 = plan.tasks
        store.record(batch.id, t0, outcome(1.0), "v1", "local")
        store.record(batch.id, t1, outcome(0.5, {"brand_new_metric": 7.5}), "v1", "local")
        store.record(batch.id, t1, outcome(0.25), "v1", "local")  # a retried episode replaces its row
        eps = store.episodes("b")
        assert len(eps) == 2
        assert {e.key for e in eps} == {t0.key, t1.key}
        assert [e.metrics["gate_pass_rate"] for e in eps] == [1.0, 0.25]
        assert store.config_json(t0.config_hash) is not None
        assert store.course_json(t0.course_hash) == t0.course
    conn = sqlite3.connect(db)
    cols = {r[1] for r in conn.execute("PRAGMA table_info(episodes)")}
    assert {"m_gate_pass_rate", "m_perception_updates", "m_brand_new_metric", "metrics_json"} <= cols
    rows = conn.execute("SELECT m_gate_pass_rate, m_fell, m_brand_new_metric FROM episodes ORDER BY id").fetchall()
    assert rows == [(1.0, 0, None), (0.25, 0, None)]
    with pytest.raises(sqlite3.IntegrityError):
        conn.execute("INSERT INTO episodes (batch_id, course_key, course_name, course_hash, variant_name, "
                     "variant_json, config_hash, seed, code_version, backend, status, finished_at, metrics_json) "
                     "SELECT batch_id, course_key, course_name, course_hash, variant_name, variant_json, config_hash, "
                     "seed, code_version, backend, status, finished_at, metrics_json FROM episodes LIMIT 1")


def test_same_name_other_plan_is_refused(tmp_path: Path) -> None:
    plan = small_plan("b", (0, 2))
    other = small_plan("b", (0, 3))
    with ResultStore(tmp_path / "r.db") as store:
        store.begin_batch(plan.name, plan.spec, plan.spec_hash, 2, "v", "local", plan.configs, {})
        again = store.begin_batch(plan.name, plan.spec, plan.spec_hash, 2, "v", "local", plan.configs, {})
        assert again.runs == 2
        # nothing stored yet: a new plan replaces the old one
        replaced = store.begin_batch(other.name, other.spec, other.spec_hash, 3, "v", "local", other.configs, {})
        assert replaced.episodes_planned == 3
        store.record(replaced.id, other.tasks[0], outcome(1.0), "v", "local")
        with pytest.raises(ConfigError, match=r"another plan \(other courses: 1 of 3 differ"):
            store.begin_batch(plan.name, plan.spec, plan.spec_hash, 2, "v2", "local", plan.configs, {})


def test_not_a_store(tmp_path: Path) -> None:
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(ConfigError, match="not an SQLite results store"):
        ResultStore(junk)
    other = tmp_path / "other.db"
    sqlite3.connect(other).execute("CREATE TABLE t (x)").connection.commit()
    with pytest.raises(ConfigError, match="not an autoski results store"):
        ResultStore(other)
    with pytest.raises(ConfigError, match="no such results store"):
        ResultStore(tmp_path / "missing.db", create=False)
    assert not (tmp_path / "missing.db").exists()
