"""A full disk or an I/O failure during ``autoski batch``, ``compare`` or ``report``: one line on stderr naming
the file and the reason, exit 74 (EX_IOERR), no traceback; what was committed before stays, and no output
file stands half-written under its final name (a file that was there before stays as it was)."""

from __future__ import annotations

import errno
import json
import os
import resource
import signal
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from batchtools import assert_one_line_io_error, small_plan, store_synthetic, synthetic_outcome

from autoski.batch.episode import FAILURE_WORKER_DIED, failed_outcome
from autoski.batch.runner import _write_failed_run_dir
from autoski.batch.store import ResultStore

DISK_FULL = "database or disk is full"
ENOSPC = os.strerror(errno.ENOSPC)  # "No space left on device"


def no_space(_fd: int) -> None:
    raise OSError(errno.ENOSPC, ENOSPC)


@pytest.fixture()
def two_batches(tmp_path: Path) -> Path:
    db = tmp_path / "r.db"
    with ResultStore(db) as store:
        store_synthetic(store, small_plan("a", (0, 3)), [synthetic_outcome("finished")] * 3)
        store_synthetic(store, small_plan("b", (0, 3)), [synthetic_outcome("finished", rate=0.0)] * 3)
    return db


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_store_full_during_a_batch_is_one_line(tmp_path: Path, run_cli: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    db = tmp_path / "r.db"
    real_record = ResultStore.record
    calls: list[int] = []

    def record(self: ResultStore, *args: Any, **kwargs: Any) -> None:
        calls.append(1)
        if len(calls) > 1:  # the first episode is committed, the second meets a full disk
            raise sqlite3.OperationalError(DISK_FULL)
        real_record(self, *args, **kwargs)

    monkeypatch.setattr(ResultStore, "record", record)
    code, out, err = run_cli("batch", "--seeds", "0:2", "--gates", "3", "--perception", "oracle", "--jobs", "1",
                             "--db", str(db), "--name", "full", "--timeout", "120", "--quiet")
    assert_one_line_io_error(code, err, str(db), DISK_FULL)
    assert out == ""
    monkeypatch.undo()
    with ResultStore(db, create=False) as store:
        assert len(store.episodes("full")) == 1  # committed before the failure: kept
        assert store.require_batch("full").status == "failed"


def test_compare_json_on_a_full_disk(two_batches: Path, run_cli: Any, monkeypatch: pytest.MonkeyPatch,
                                     tmp_path: Path) -> None:
    target = tmp_path / "out" / "cmp.json"
    monkeypatch.setattr(os, "fsync", no_space)
    code, _out, err = run_cli("compare", "a", "b", "--db", str(two_batches), "--json", str(target))
    assert_one_line_io_error(code, err, str(target), ENOSPC)
    assert not target.exists() and leftovers(target.parent) == []
    monkeypatch.undo()
    code, _out, err = run_cli("compare", "a", "b", "--db", str(two_batches), "--json", str(target))
    assert code == 1, err  # b regressed
    before = target.read_bytes()
    monkeypatch.setattr(os, "fsync", no_space)
    code, _out, err = run_cli("compare", "a", "b", "--db", str(two_batches), "--json", str(target), "--force")
    assert_one_line_io_error(code, err, str(target), ENOSPC)
    assert target.read_bytes() == before and leftovers(target.parent) == []  # the old file stays whole


def test_report_on_a_full_disk(two_batches: Path, run_cli: Any, monkeypatch: pytest.MonkeyPatch,
                               tmp_path: Path) -> None:
    out = tmp_path / "report"
    monkeypatch.setattr(os, "fsync", no_space)
    code, _o, err = run_cli("report", "a", "--db", str(two_batches), "--out", str(out))
    assert_one_line_io_error(code, err, str(out), ENOSPC)
    assert not (out / "index.html").exists() and leftovers(out) == []
    assert [p.name for p in out.iterdir()] == []  # not even a plot: the first one already failed
    parquet = tmp_path / "a.parquet"
    monkeypatch.undo()
    pytest.importorskip("pyarrow")
    code, _o, err = run_cli("report", "a", "--db", str(two_batches), "--parquet", str(parquet))
    assert code == 0, err
    before = parquet.read_bytes()
    monkeypatch.setattr(os, "fsync", no_space)
    code, _o, err = run_cli("report", "b", "--db", str(two_batches), "--parquet", str(parquet), "--force")
    assert_one_line_io_error(code, err, str(parquet), ENOSPC)
    assert parquet.read_bytes() == before and leftovers(tmp_path) == []


def test_unreadable_store_is_one_line(two_batches: Path, run_cli: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    def episodes(self: ResultStore, name: str) -> None:
        raise sqlite3.OperationalError("disk I/O error")

    monkeypatch.setattr(ResultStore, "episodes", episodes)
    code, out, err = run_cli("compare", "a", "b", "--db", str(two_batches))
    assert_one_line_io_error(code, err, str(two_batches), "disk I/O error")
    assert out == ""
    code, _out, err = run_cli("report", "a", "--db", str(two_batches), "--out", str(two_batches.parent / "rep"))
    assert_one_line_io_error(code, err, str(two_batches), "disk I/O error")


@contextmanager
def file_size_limit(limit: int) -> Iterator[None]:
    """Writes past ``limit`` bytes fail with EFBIG (a disk that fills mid-file) instead of raising SIGXFSZ."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)


def test_run_files_of_a_failed_episode_are_never_half_written(tmp_path: Path) -> None:
    plan = small_plan("runs", (0, 1), runs_dir=tmp_path / "runs")
    task = plan.tasks[0]
    assert task.run_dir is not None
    # a long error line: metrics.json (which repeats it) and error.txt outgrow the limit, config and course do not
    outcome = failed_outcome(task, "error", FAILURE_WORKER_DIED, "x" * 200_000, 1.0)
    with file_size_limit(100_000):
        assert _write_failed_run_dir(task, outcome) is None  # the run directory is incomplete: not recorded
    run_dir = Path(task.run_dir)
    names = sorted(p.name for p in run_dir.iterdir())
    assert names == ["config.yaml", "course.yaml"], names  # written whole; metrics.json never stood half-written
    assert _write_failed_run_dir(task, outcome) == str(run_dir)  # with room, all four files
    assert json.loads((run_dir / "metrics.json").read_text(encoding="utf-8"))["status"] == "error"
    assert (run_dir / "error.txt").read_text(encoding="utf-8") == "x" * 200_000 + "\n"
