"""A batch killed mid-way (SIGKILL of the batch and its workers, or Ctrl-C) loses no committed episode;
rerunning the same command resumes it: every episode exactly once, metrics equal to an uninterrupted
batch (the deterministic ones). Ctrl-C stops the workers without leaking their semaphores. Real closed-loop
episodes: short generated courses, oracle perception."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

from batchtools import autoski_cli, small_plan

from autoski.batch.episode import deterministic_metrics, execute, run_autonomy_episode
from autoski.batch.store import ResultStore

SEEDS = "0:6"
EPISODES = 6


def batch_args(db: Path, name: str) -> list[str]:
    return ["batch", "--seeds", SEEDS, "--gates", "3", "--perception", "oracle", "--jobs", "2", "--db", str(db),
            "--name", name, "--timeout", "120"]


def stored(db: Path, name: str) -> int:
    if not db.exists():
        return 0
    try:
        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5.0)
        try:
            row = conn.execute("SELECT COUNT(*) FROM episodes e JOIN batches b ON e.batch_id = b.id "
                               "WHERE b.name = ?", (name,)).fetchone()
        finally:
            conn.close()
    except sqlite3.Error:
        return 0
    return int(row[0])


def start(db: Path, name: str, cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "autoski.cli", *batch_args(db, name), "--quiet"], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_default_sigint)


def _default_sigint() -> None:
    """The batch starts with Ctrl-C's default action, as from a terminal, whatever disposition the test worker's
    process has (an ignored SIGINT is inherited across exec)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def wait_for(db: Path, name: str, count: int, proc: subprocess.Popen[str], limit_s: float = 120.0) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit_s:
        n = stored(db, name)
        if n >= count:
            return n
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f"fewer than {count} episodes stored after {limit_s} s")


def by_key(db: Path, name: str) -> dict[tuple[str, str], dict[str, object]]:
    with ResultStore(db, create=False) as store:
        eps = store.episodes(name)
    keys = [e.key for e in eps]
    assert len(keys) == len(set(keys)) == EPISODES  # every episode exactly once
    return {e.key: {"status": e.status, "seed": e.seed, **deterministic_metrics(e.metrics)} for e in eps}


def test_sigkill_mid_batch_then_resume(tmp_path: Path) -> None:
    db = tmp_path / "results.db"
    proc = start(db, "killed", tmp_path)
    done = wait_for(db, "killed", 2, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # the batch and its workers, at once
    proc.wait(30)
    after_kill = stored(db, "killed")
    assert 2 <= done <= after_kill < EPISODES, "the batch ended before it could be killed mid-way"
    rerun = autoski_cli(*batch_args(db, "killed"), "--quiet", cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{EPISODES} of {EPISODES} episodes stored ({EPISODES - after_kill} run now, {after_kill} before)" \
        in rerun.stdout
    full = autoski_cli(*batch_args(db, "uninterrupted"), "--quiet", cwd=tmp_path)
    assert full.returncode == 0, full.stderr
    resumed, reference = by_key(db, "killed"), by_key(db, "uninterrupted")
    assert resumed == reference
    assert all(v["status"] == "finished" for v in reference.values())
    # and the same task run in this process gives the same deterministic metrics (any process)
    task = small_plan("uninterrupted", (0, 1)).tasks[0]
    here = execute(run_autonomy_episode, task)
    assert {"status": here.status, "seed": task.seed, **deterministic_metrics(here.metrics)} == reference[task.key]


def test_sigint_stops_cleanly_then_resume(tmp_path: Path) -> None:
    db = tmp_path / "results.db"
    proc = start(db, "ctrl-c", tmp_path)
    wait_for(db, "ctrl-c", 1, proc)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole foreground group
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "resume" in err and "Traceback" not in err
    assert "leaked semaphore" not in err and "resource_tracker" not in err  # the workers were shut down properly
    n = stored(db, "ctrl-c")
    assert 1 <= n < EPISODES
    with ResultStore(db, create=False) as store:
        assert store.require_batch("ctrl-c").status == "interrupted"
    rerun = autoski_cli(*batch_args(db, "ctrl-c"), "--quiet", cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stderr
    assert stored(db, "ctrl-c") == EPISODES
