"""The results store: one SQLite file (WAL), one row per episode committed the moment it ends.

Tables (``PRAGMA user_version`` = ``SCHEMA_VERSION``):

- ``batches``: one row per batch name: its plan (``spec_json``, ``spec_hash``), the code version and
  backend of its last run, its status (``running`` | ``complete`` | ``incomplete`` | ``interrupted`` |
  ``failed``), episodes planned.
- ``episodes``: one row per (batch, course hash, variant name), the unique key a rerun resumes on:
  course key/name/hash/seed, variant name and JSON, config hash, episode seed, code version, backend,
  worker, status, failure kind (``exception`` | ``worker_died`` | ``wall_timeout`` or NULL), error text,
  wall time, attempts, run directory, the full ``metrics_json`` and every scalar metric as a column
  ``m_<key>`` (nested ``perception`` values as ``m_perception_<key>``; a metric key the store has not seen
  yet gets its column when it first appears).
- ``configs`` and ``courses``: the variant configs and the courses by hash, so that any episode can be
  reproduced (its config with ``run.seed`` = the episode seed, its course).

Only the batch's parent process writes, one process per batch name at a time (``lock.batch_lock``); an
I/O failure (``sqlite3.OperationalError``: disk full, unable to open the file) rolls back the transaction
it hit and is raised as it was, never as bad input. ``synchronous=FULL``: a batch killed with SIGINT or SIGKILL (or
the machine losing power) loses no committed episode.
"""

from __future__ import annotations

import datetime as _dt
import json
import re
import sqlite3
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autoski.batch.episode import EpisodeOutcome, EpisodeTask, canonical_json
from autoski.config import ConfigError

SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS batches (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL UNIQUE,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    status TEXT NOT NULL,
    code_version TEXT NOT NULL,
    backend TEXT NOT NULL,
    episodes_planned INTEGER NOT NULL,
    runs INTEGER NOT NULL DEFAULT 0,
    spec_hash TEXT NOT NULL,
    spec_json TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS configs (
    config_hash TEXT PRIMARY KEY,
    config_json TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS courses (
    course_hash TEXT PRIMARY KEY,
    course_json TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS episodes (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    batch_id INTEGER NOT NULL REFERENCES batches(id),
    course_key TEXT NOT NULL,
    course_name TEXT NOT NULL,
    course_hash TEXT NOT NULL,
    course_seed INTEGER,
    variant_name TEXT NOT NULL,
    variant_json TEXT NOT NULL,
    config_hash TEXT NOT NULL,
    seed INTEGER NOT NULL,
    code_version TEXT NOT NULL,
    backend TEXT NOT NULL,
    worker TEXT,
    status TEXT NOT NULL,
    failure TEXT,
    error TEXT,
    wall_time_s REAL,
    attempts INTEGER NOT NULL DEFAULT 1,
    run_dir TEXT,
    finished_at TEXT NOT NULL,
    metrics_json TEXT NOT NULL,
    m_version INTEGER,
    m_status TEXT,
    m_course TEXT,
    m_gates_total INTEGER,
    m_gates_passed INTEGER,
    m_gate_pass_rate REAL,
    m_obstacle_collisions INTEGER,
    m_min_obstacle_clearance_m REAL,
    m_fell INTEGER,
    m_end_reason TEXT,
    m_fall_reason TEXT,
    m_finish_time_s REAL,
    m_sim_time_s REAL,
    m_distance_m REAL,
    m_mean_speed_mps REAL,
    m_max_speed_mps REAL,
    m_min_stability_index REAL,
    m_min_stability_index_est REAL,
    m_zmp_rms_error_m REAL,
    m_time_single_ski_s REAL,
    m_min_ski_load_fraction REAL,
    m_max_lateral_accel_mps2 REAL,
    m_time_skidding_s REAL,
    m_wall_time_s REAL,
    m_real_time_factor REAL,
    m_error TEXT,
    m_perception_mode TEXT,
    m_perception_updates INTEGER,
    m_perception_gate_detections INTEGER,
    m_perception_track_position_error_median_m REAL,
    m_perception_track_position_error_p95_m REAL,
    m_perception_ms_per_update REAL,
    UNIQUE (batch_id, course_hash, variant_name)
);
CREATE INDEX IF NOT EXISTS episodes_by_variant ON episodes (batch_id, variant_name);
"""

_EPISODE_FIELDS = ("batch_id", "course_key", "course_name", "course_hash", "course_seed", "variant_name",
                   "variant_json", "config_hash", "seed", "code_version", "backend", "worker", "status", "failure",
                   "error", "wall_time_s", "attempts", "run_dir", "finished_at", "metrics_json")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def metric_columns(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """Every scalar metric as ``m_<key>`` (one nested level as ``m_<key>_<sub>``); lists stay in the JSON."""
    out: dict[str, Any] = {}

    def put(key: str, value: Any) -> None:
        name = f"m_{key}"
        if not _IDENT.fullmatch(name):
            return
        if isinstance(value, bool):
            out[name] = int(value)
        elif value is None or isinstance(value, (int, float, str)):
            out[name] = value

    for key, value in metrics.items():
        if isinstance(value, Mapping):
            for sub, v in value.items():
                put(f"{key}_{sub}", v)
        else:
            put(str(key), value)
    return out


def plan_difference(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    """What differs between two batch plans (``plan.BatchPlan.spec``), in words."""
    old_courses = [c.get("hash") for c in old.get("courses", [])]
    new_courses = [c.get("hash") for c in new.get("courses", [])]
    if old_courses != new_courses:
        differ = sum(a != b for a, b in zip(old_courses, new_courses)) + abs(len(old_courses) - len(new_courses))
        return (f"other courses: {differ} of {max(len(old_courses), len(new_courses))} differ, by seed or content "
                "(the course files or the course generator changed)")
    old_variants = {v.get("name"): v.get("config_hash") for v in old.get("variants", [])}
    new_variants = {v.get("name"): v.get("config_hash") for v in new.get("variants", [])}
    if set(old_variants) != set(new_variants):
        return f"other variants: {len(old_variants)} stored, {len(new_variants)} now"
    changed = [n for n in new_variants if old_variants[n] != new_variants[n]]
    if changed:
        return (f"the config of variant {changed[0]} differs (matrix base overrides, --perception, or the config "
                "defaults of the code changed)")
    return "other episode seeds"


@dataclass(frozen=True)
class BatchRecord:
    id: int
    name: str
    created_at: str
    updated_at: str
    status: str
    code_version: str
    backend: str
    episodes_planned: int
    runs: int
    spec_hash: str
    spec: dict[str, Any]


@dataclass(frozen=True)
class EpisodeRecord:
    batch: str
    course_key: str
    course_name: str
    course_hash: str
    course_seed: int | None
    variant_name: str
    variant_overrides: dict[str, Any]
    config_hash: str
    seed: int
    code_version: str
    backend: str
    worker: str
    status: str
    failure: str
    error: str
    wall_time_s: float | None
    attempts: int
    run_dir: str | None
    finished_at: str
    metrics: dict[str, Any]

    @property
    def key(self) -> tuple[str, str]:
        return (self.course_hash, self.variant_name)


class ResultStore:
    """The SQLite results store; ``create=False`` opens an existing store only (compare, report)."""

    def __init__(self, path: Path, *, create: bool = True) -> None:
        self.path = path
        if not create and not path.is_file():
            raise ConfigError(str(path), "--db", "no such results store")
        if create:
            if path.exists() and not path.is_file():
                raise ConfigError(str(path), "--db", "exists and is not a file")
            path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._conn = sqlite3.connect(str(path), timeout=30.0, isolation_level=None)
            self._conn.row_factory = sqlite3.Row
            self._conn.execute("BEGIN")  # one snapshot: a batch creating the store meanwhile is seen whole or not
            try:
                version = int(self._conn.execute("PRAGMA user_version").fetchone()[0])
                tables = {r[0] for r in self._conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            finally:
                if self._conn.in_transaction:
                    with suppress(sqlite3.Error):
                        self._conn.execute("COMMIT")
        except sqlite3.OperationalError:
            raise  # unable to open the file, disk I/O error: an I/O failure, not bad input
        except sqlite3.DatabaseError as exc:
            raise ConfigError(str(path), "--db", f"not an SQLite results store ({exc})") from None
        if version not in (0, SCHEMA_VERSION) or (version == 0 and tables) or (
                version == SCHEMA_VERSION and not {"batches", "episodes"} <= tables):
            self._conn.close()
            raise ConfigError(str(path), "--db", f"not an autoski results store of schema version {SCHEMA_VERSION} "
                              f"(user_version {version}, tables {', '.join(sorted(tables)) or 'none'})")
        if version == 0:
            if not create:
                self._conn.close()
                raise ConfigError(str(path), "--db", "empty: no batches stored")
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.executescript(f"BEGIN IMMEDIATE;\n{_SCHEMA}\nPRAGMA user_version = {SCHEMA_VERSION};\nCOMMIT;")
        self._conn.execute("PRAGMA synchronous=FULL")
        self._conn.execute("PRAGMA busy_timeout=30000")
        self._columns = self._episode_columns()

    # ---- plumbing ---------------------------------------------------------------------------

    @contextmanager
    def _tx(self) -> Iterator[None]:
        """One write transaction; on any error (a full disk at COMMIT too) it is rolled back and the error
        raised as it was: what was committed before stays."""
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            yield
            self._conn.execute("COMMIT")
        except BaseException:
            if self._conn.in_transaction:
                with suppress(sqlite3.Error):
                    self._conn.execute("ROLLBACK")
            raise

    def _episode_columns(self) -> set[str]:
        return {str(r[1]) for r in self._conn.execute("PRAGMA table_info(episodes)")}

    def _ensure_columns(self, columns: Mapping[str, Any]) -> None:
        for name, value in columns.items():
            if name in self._columns:
                continue
            sql_type = "TEXT" if isinstance(value, str) else "INTEGER" if isinstance(value, int) else "REAL"
            try:
                self._conn.execute(f'ALTER TABLE episodes ADD COLUMN "{name}" {sql_type}')
            except sqlite3.OperationalError as exc:
                if "duplicate column" not in str(exc):
                    raise
            self._columns.add(name)

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def journal_mode(self) -> str:
        return str(self._conn.execute("PRAGMA journal_mode").fetchone()[0])

    # ---- batches ----------------------------------------------------------------------------

    def begin_batch(self, name: str, spec: dict[str, Any], spec_hash: str, planned: int, code_version: str,
                    backend: str, configs: Mapping[str, Any], courses: Mapping[str, Any]) -> BatchRecord:
        """Create batch ``name`` or resume it; a stored batch of that name with another plan is refused."""
        now = _now()
        with self._tx():
            row = self._conn.execute("SELECT * FROM batches WHERE name = ?", (name,)).fetchone()
            if row is None:
                self._conn.execute(
                    "INSERT INTO batches (name, created_at, updated_at, status, code_version, backend, "
                    "episodes_planned, runs, spec_hash, spec_json) VALUES (?, ?, ?, 'running', ?, ?, ?, 1, ?, ?)",
                    (name, now, now, code_version, backend, planned, spec_hash, canonical_json(spec)))
            elif row["spec_hash"] != spec_hash and not self._conn.execute(
                    "SELECT 1 FROM episodes WHERE batch_id = ? LIMIT 1", (row["id"],)).fetchone():
                self._conn.execute(  # nothing stored yet: the new plan replaces the old one
                    "UPDATE batches SET updated_at = ?, status = 'running', code_version = ?, backend = ?, "
                    "episodes_planned = ?, runs = runs + 1, spec_hash = ?, spec_json = ? WHERE name = ?",
                    (now, code_version, backend, planned, spec_hash, canonical_json(spec), name))
            elif row["spec_hash"] != spec_hash:
                what = plan_difference(json.loads(row["spec_json"]), spec)
                raise ConfigError(str(self.path), "--name",
                                  f"batch {name!r} is stored with another plan ({what}; stored by code "
                                  f"{row['code_version']}, now {code_version}): choose another --name")
            else:
                self._conn.execute("UPDATE batches SET updated_at = ?, status = 'running', code_version = ?, "
                                   "backend = ?, runs = runs + 1 WHERE name = ?", (now, code_version, backend, name))
            self._conn.executemany("INSERT OR IGNORE INTO configs (config_hash, config_json) VALUES (?, ?)",
                                   [(h, canonical_json(c)) for h, c in configs.items()])
            self._conn.executemany("INSERT OR IGNORE INTO courses (course_hash, course_json) VALUES (?, ?)",
                                   [(h, canonical_json(c)) for h, c in courses.items()])
        batch = self.batch(name)
        assert batch is not None
        return batch

    def set_batch_status(self, batch_id: int, status: str) -> None:
        with self._tx():
            self._conn.execute("UPDATE batches SET status = ?, updated_at = ? WHERE id = ?", (status, _now(), batch_id))

    def _batch(self, row: sqlite3.Row) -> BatchRecord:
        return BatchRecord(id=int(row["id"]), name=str(row["name"]), created_at=str(row["created_at"]),
                           updated_at=str(row["updated_at"]), status=str(row["status"]),
                           code_version=str(row["code_version"]), backend=str(row["backend"]),
                           episodes_planned=int(row["episodes_planned"]), runs=int(row["runs"]),
                           spec_hash=str(row["spec_hash"]), spec=json.loads(row["spec_json"]))

    def batch(self, name: str) -> BatchRecord | None:
        row = self._conn.execute("SELECT * FROM batches WHERE name = ?", (name,)).fetchone()
        return None if row is None else self._batch(row)

    def batches(self) -> list[BatchRecord]:
        return [self._batch(r) for r in self._conn.execute("SELECT * FROM batches ORDER BY id")]

    def require_batch(self, name: str, what: str = "NAME") -> BatchRecord:
        batch = self.batch(name)
        if batch is None:
            known = ", ".join(b.name for b in self.batches()) or "none"
            raise ConfigError(str(self.path), what, f"no batch named {name!r} (stored: {known})")
        return batch

    # ---- episodes ---------------------------------------------------------------------------

    def completed(self, batch_id: int) -> dict[tuple[str, str], tuple[str, str]]:
        """(course hash, variant name) -> (status, failure kind or "") of every stored episode of the batch."""
        rows = self._conn.execute("SELECT course_hash, variant_name, status, failure FROM episodes "
                                  "WHERE batch_id = ?", (batch_id,))
        return {(str(r[0]), str(r[1])): (str(r[2]), str(r[3] or "")) for r in rows}

    def record(self, batch_id: int, task: EpisodeTask, outcome: EpisodeOutcome, code_version: str,
               backend: str) -> None:
        """Commit one episode (replacing a stored row of the same key: a retried error)."""
        values: dict[str, Any] = {
            "batch_id": batch_id, "course_key": task.course_key, "course_name": task.course_name,
            "course_hash": task.course_hash, "course_seed": task.course_seed, "variant_name": task.variant_name,
            "variant_json": canonical_json(task.variant_overrides), "config_hash": task.config_hash,
            "seed": task.seed, "code_version": code_version, "backend": backend, "worker": outcome.worker,
            "status": outcome.status, "failure": outcome.failure or None, "error": outcome.error or None,
            "wall_time_s": round(outcome.wall_time_s, 4), "attempts": outcome.attempts, "run_dir": outcome.run_dir,
            "finished_at": _now(), "metrics_json": canonical_json(outcome.metrics)}
        columns = metric_columns(outcome.metrics)
        values.update(columns)
        names = list(values)
        quoted = ", ".join(f'"{n}"' for n in names)
        marks = ", ".join("?" for _ in names)
        updates = ", ".join(f'"{n}" = excluded."{n}"' for n in names if n not in ("batch_id", "course_hash",
                                                                                  "variant_name"))
        stale = [c for c in self._columns if c.startswith("m_") and c not in columns]
        resets = "".join(f', "{c}" = NULL' for c in stale)
        with self._tx():
            self._ensure_columns(columns)
            self._conn.execute(f"INSERT INTO episodes ({quoted}) VALUES ({marks}) "
                               f"ON CONFLICT (batch_id, course_hash, variant_name) DO UPDATE SET {updates}{resets}",
                               [values[n] for n in names])
            self._conn.execute("UPDATE batches SET updated_at = ? WHERE id = ?", (values["finished_at"], batch_id))

    def episodes(self, name: str) -> list[EpisodeRecord]:
        batch = self.require_batch(name)
        rows = self._conn.execute("SELECT * FROM episodes WHERE batch_id = ? ORDER BY id", (batch.id,))
        return [EpisodeRecord(
            batch=name, course_key=str(r["course_key"]), course_name=str(r["course_name"]),
            course_hash=str(r["course_hash"]), course_seed=r["course_seed"], variant_name=str(r["variant_name"]),
            variant_overrides=json.loads(r["variant_json"]), config_hash=str(r["config_hash"]), seed=int(r["seed"]),
            code_version=str(r["code_version"]), backend=str(r["backend"]), worker=str(r["worker"] or ""),
            status=str(r["status"]), failure=str(r["failure"] or ""), error=str(r["error"] or ""),
            wall_time_s=r["wall_time_s"], attempts=int(r["attempts"]), run_dir=r["run_dir"],
            finished_at=str(r["finished_at"]), metrics=json.loads(r["metrics_json"])) for r in rows]

    def episode_rows(self, name: str) -> list[dict[str, Any]]:
        """Every column of the batch's episodes (for export), with the batch name."""
        batch = self.require_batch(name)
        rows = self._conn.execute("SELECT * FROM episodes WHERE batch_id = ? ORDER BY id", (batch.id,))
        return [{"batch": name, **dict(zip(r.keys(), tuple(r)))} for r in rows]

    def episode_column_types(self) -> dict[str, str]:
        """Every column of ``episodes`` in table order with its declared SQL type (``INTEGER``, ``REAL``,
        ``TEXT``): the fixed schema of ``_SCHEMA`` first, then the metric columns added since."""
        return {str(r[1]): str(r[2]).upper() for r in self._conn.execute("PRAGMA table_info(episodes)")}

    def count(self, name: str) -> int:
        batch = self.require_batch(name)
        return int(self._conn.execute("SELECT COUNT(*) FROM episodes WHERE batch_id = ?", (batch.id,)).fetchone()[0])

    def config_json(self, config_hash: str) -> dict[str, Any] | None:
        row = self._conn.execute("SELECT config_json FROM configs WHERE config_hash = ?", (config_hash,)).fetchone()
        return None if row is None else dict(json.loads(row[0]))

    def course_json(self, course_hash: str) -> dict[str, Any] | None:
        row = self._conn.execute("SELECT course_json FROM courses WHERE course_hash = ?", (course_hash,)).fetchone()
        return None if row is None else dict(json.loads(row[0]))
