"""Two runs of one batch (same store, same name) at the same time: the second is refused with one line
(exit 2) while the first one runs every episode exactly once; other names run side by side; the lock
goes when its holder ends."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from batchfaults import GATE_ENV, fake_episode, gated_episode
from batchtools import assert_one_line_error, autoski_cli, small_plan

from autoski.batch.backends.local import LocalBackend
from autoski.batch.lock import batch_lock, lock_path
from autoski.batch.runner import BatchSummary, run_batch
from autoski.batch.store import ResultStore
from autoski.config import ConfigError


def test_concurrent_run_of_the_same_batch_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    gate = tmp_path / "gate"
    monkeypatch.setenv(GATE_ENV, str(gate))  # the first run's episodes wait for it (its workers inherit it)
    db = tmp_path / "r.db"
    plan = small_plan("same", (0, 3))
    first: dict[str, Any] = {}

    def run_first() -> None:
        try:
            with ResultStore(db) as store:
                first["summary"] = run_batch(plan, store, LocalBackend(jobs=1, timeout_s=120.0),
                                             episode_fn=gated_episode, version="test", progress=False)
        except BaseException as exc:  # reported by the assertions below
            first["error"] = exc

    thread = threading.Thread(target=run_first)
    thread.start()
    try:
        for _ in range(3000):
            if lock_path(db, "same").exists() or not thread.is_alive():
                break
            time.sleep(0.01)
        assert thread.is_alive(), first
        with ResultStore(db) as store, pytest.raises(ConfigError, match="already running") as info:
            run_batch(plan, store, LocalBackend(jobs=1, timeout_s=120.0), episode_fn=fake_episode, version="test",
                      progress=False)
        assert info.value.source == str(db) and info.value.key == "--name"
        with ResultStore(db) as store:  # another name on the same store is not held up
            other = run_batch(small_plan("other", (0, 1)), store, LocalBackend(jobs=1, timeout_s=120.0),
                              episode_fn=fake_episode, version="test", progress=False)
        assert other.ran == 1
    finally:
        gate.touch()
        thread.join(120.0)
    assert "error" not in first, first
    summary: BatchSummary = first["summary"]
    assert summary.ran == summary.stored == summary.planned == 3
    with ResultStore(db, create=False) as store:
        eps = store.episodes("same")
    assert len(eps) == len({e.key for e in eps}) == 3  # every episode once, by the first run
    assert not lock_path(db, "same").exists()  # gone with its holder


def test_second_process_is_refused_in_one_line(tmp_path: Path) -> None:
    db = tmp_path / "store" / "r.db"
    args = ["batch", "--seeds", "0:2", "--gates", "3", "--perception", "oracle", "--jobs", "1", "--db", str(db),
            "--name", "nightly", "--quiet"]
    with batch_lock(db, "nightly") as held:  # this process runs batch "nightly" on the store
        assert held.exists() and f"pid {os.getpid()}" in held.read_text(encoding="utf-8")
        proc = autoski_cli(*args, cwd=tmp_path)
        assert_one_line_error(proc.returncode, proc.stderr, str(db), "--name", "'nightly' is already running",
                              f"pid {os.getpid()}")
        assert not db.exists()  # refused before it opened (or created) the store
        with pytest.raises(ConfigError, match="already running"), batch_lock(db, "nightly"):
            pass  # the same process taking it again is refused too
        with batch_lock(db, "weekly"):  # another name
            pass
    assert not lock_path(db, "nightly").exists()
    with batch_lock(db, "nightly"):  # free again once released
        pass
