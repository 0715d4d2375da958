"""The Ray backend against a local Ray instance (ray.init(num_cpus=2)): the same batch gives the same
results as the local backend; faults are recorded as on the local backend."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from batchfaults import EXITS, HANGS, RAISES, faulty_episode
from batchtools import HERE, small_plan

from autoski.batch.backends.local import LocalBackend
from autoski.batch.episode import FAILURE_EXCEPTION, FAILURE_WALL_TIMEOUT, FAILURE_WORKER_DIED, deterministic_metrics
from autoski.batch.runner import run_batch
from autoski.batch.store import ResultStore

ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'autoski[ray]'): the Ray backend is "
                                        "not tested")

from autoski.batch.backends.ray_backend import RayBackend  # noqa: E402

MATRIX = {"version": 1, "axes": {"controller.torso": ["locked", "controlled"]}}


@pytest.fixture(scope="module")
def local_ray() -> Iterator[Any]:
    path = os.pathsep.join([str(HERE), *[p for p in sys.path if p and os.path.isdir(p)]])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": {"PYTHONPATH": path}})
    yield ray
    ray.shutdown()


def results(store: ResultStore, name: str) -> dict[tuple[str, str], dict[str, Any]]:
    return {e.key: {"status": e.status, "seed": e.seed, "failure": e.failure, **deterministic_metrics(e.metrics)}
            for e in store.episodes(name)}


def test_ray_gives_the_local_results(local_ray: Any, tmp_path: Path) -> None:
    with ResultStore(tmp_path / "r.db") as store:
        local = run_batch(small_plan("local", (0, 2), MATRIX), store, LocalBackend(jobs=2, timeout_s=120.0),
                          version="test", progress=False)
        on_ray = run_batch(small_plan("ray", (0, 2), MATRIX), store, RayBackend(jobs=2, timeout_s=120.0),
                           version="test", progress=False)
        assert local.stored == on_ray.stored == 4
        assert results(store, "ray") == results(store, "local")
        assert {e.backend for e in store.episodes("ray")} == {"ray"}
        workers = {e.worker.split(":")[-1] for e in store.episodes("ray")}
        assert str(os.getpid()) not in workers  # ran in Ray's workers, not here


def test_ray_faults_are_recorded(local_ray: Any, tmp_path: Path) -> None:
    with ResultStore(tmp_path / "r.db") as store:
        # the timeout counts from submission and covers a crashed worker's restart for its retry: keep a margin
        summary = run_batch(small_plan("faults", (0, 5)), store, RayBackend(jobs=2, timeout_s=12.0, retries=1),
                            episode_fn=faulty_episode, version="test", progress=False)
        eps = {e.course_seed: e for e in store.episodes("faults")}
    assert summary.stored == 5
    assert (eps[RAISES].status, eps[RAISES].failure) == ("error", FAILURE_EXCEPTION)
    assert (eps[HANGS].status, eps[HANGS].failure) == ("timeout", FAILURE_WALL_TIMEOUT)
    assert (eps[EXITS].status, eps[EXITS].failure) == ("error", FAILURE_WORKER_DIED)
    assert eps[0].status == eps[4].status == "finished"
