"""Crash isolation of the local backend: an episode that raises, one that hangs past its timeout and a
worker that dies with os._exit are recorded as error / timeout and the batch completes."""

from __future__ import annotations

import time
from pathlib import Path

from batchfaults import EXITS, HANGS, RAISES, faulty_episode
from batchtools import small_plan

from autoski.batch.backends.local import LocalBackend
from autoski.batch.episode import FAILURE_EXCEPTION, FAILURE_WALL_TIMEOUT, FAILURE_WORKER_DIED
from autoski.batch.runner import run_batch
from autoski.batch.store import ResultStore


def test_faults_are_recorded_and_the_batch_completes(tmp_path: Path) -> None:
    plan = small_plan("faults", (0, 6), runs_dir=tmp_path / "runs")
    backend = LocalBackend(jobs=2, timeout_s=3.0, retries=1)
    t0 = time.perf_counter()
    with ResultStore(tmp_path / "r.db") as store:
        summary = run_batch(plan, store, backend, episode_fn=faulty_episode, version="test", progress=False)
        eps = {e.course_seed: e for e in store.episodes("faults")}
        batch = store.require_batch("faults")
    assert time.perf_counter() - t0 < 60.0
    assert summary.stored == summary.planned == 6 and summary.ran == 6
    assert batch.status == "complete"
    assert (eps[RAISES].status, eps[RAISES].failure) == ("error", FAILURE_EXCEPTION)
    assert "RuntimeError: injected fault in seed:1" in eps[RAISES].error
    assert (eps[HANGS].status, eps[HANGS].failure) == ("timeout", FAILURE_WALL_TIMEOUT)
    assert "wall-clock timeout" in eps[HANGS].error
    assert (eps[EXITS].status, eps[EXITS].failure) == ("error", FAILURE_WORKER_DIED)
    assert "exited with code 3" in eps[EXITS].error and eps[EXITS].attempts == 2  # retried once
    for seed in (0, 4, 5):
        assert eps[seed].status == "finished" and not eps[seed].failure
    # the hung and the dead episodes left a reproducible run directory (config, course, metrics, error)
    for seed in (HANGS, EXITS):
        run_dir = eps[seed].run_dir
        assert run_dir is not None
        assert {"config.yaml", "course.yaml", "metrics.json", "error.txt"} <= {p.name for p in Path(run_dir).iterdir()}


def test_resume_skips_stored_and_retry_errors_reruns_them(tmp_path: Path) -> None:
    plan = small_plan("r", (0, 4))  # seeds 1, 2, 3 raise, hang, exit
    with ResultStore(tmp_path / "r.db") as store:
        first = run_batch(plan, store, LocalBackend(jobs=2, timeout_s=3.0, retries=0), episode_fn=faulty_episode,
                          version="test", progress=False)
        assert first.ran == 4 and first.counts["error"] == 2 and first.counts["timeout"] == 1
        again = run_batch(plan, store, LocalBackend(jobs=2, timeout_s=3.0), episode_fn=faulty_episode,
                          version="test", progress=False)
        assert again.ran == 0 and again.stored == 4
        from batchfaults import fake_episode

        retried = run_batch(plan, store, LocalBackend(jobs=2, timeout_s=3.0), episode_fn=fake_episode,
                            version="test", progress=False, retry_errors=True)
        assert retried.ran == 3 and retried.stored == 4  # the errors and the timeout, rerun, not duplicated
        eps = store.episodes("r")
        assert len(eps) == 4 and all(e.status == "finished" and not e.failure and not e.error for e in eps)
