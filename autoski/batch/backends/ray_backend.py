"""The Ray backend: each episode a ``ray.remote`` task (one CPU) running ``episode.execute``.

Against an instance this process already initialised, an existing cluster (``address``, e.g.
``ray://head:10001`` or ``auto``), or a local instance started here with ``jobs`` CPUs (stopped again at
the end). At most ``jobs`` tasks are in flight, so an episode's wall-clock timeout counts from its
submission; an episode past it is cancelled with ``ray.cancel(force=True)`` (its worker is killed) and
recorded as ``timeout``. A worker that dies is retried by Ray (``max_retries``); after the last retry
the episode is recorded as ``error`` (failure ``worker_died``).

On a cluster, the workers must import the same ``autoski`` (install it on every node, or start the
cluster with a ``runtime_env``) and ``--runs-dir`` is written on the node that ran the episode.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import re
import socket
import sys
import time
from collections.abc import Sequence
from typing import Any

from autoski.batch.backends import ResultCallback
from autoski.batch.episode import (
    FAILURE_EXCEPTION,
    FAILURE_WALL_TIMEOUT,
    FAILURE_WORKER_DIED,
    EpisodeFn,
    EpisodeOutcome,
    EpisodeTask,
    execute,
    failed_outcome,
)
from autoski.config import ConfigError

_POLL_S = 0.5


def ray_available() -> bool:
    return importlib.util.find_spec("ray") is not None


def _ray_execute(fn: EpisodeFn, task: EpisodeTask) -> EpisodeOutcome:
    return execute(fn, task)


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast on a ``host:port`` (or ``ray://host:port``) nobody listens on: ``ray.init`` would retry for
    minutes. ``auto`` and other forms are left to Ray."""
    match = re.fullmatch(r"(?:ray://)?\[?([A-Za-z0-9_.:-]+?)\]?:(\d{1,5})", address.strip())
    if match is None:
        return
    host, port = match.group(1), int(match.group(2))
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ConfigError(address, "--address", f"cannot reach the Ray cluster at {host}:{port} "
                          f"({exc.strerror or exc})") from None


class RayBackend:
    name = "ray"

    def __init__(self, jobs: int, timeout_s: float, retries: int = 1, address: str | None = None) -> None:
        if not ray_available():
            raise ConfigError("--backend", "--backend", "ray is not installed (pip install 'autoski[ray]')")
        if jobs < 1:
            raise ValueError("jobs must be at least 1")
        self.jobs = jobs
        self.timeout_s = timeout_s
        self.retries = retries
        self.address = address
        self.startup_s = 0.0
        if address:
            _check_reachable(address)

    def _init(self, ray: Any) -> bool:
        """Connect (or start a local instance); True when this call started it."""
        if ray.is_initialized():
            return False
        t0 = time.perf_counter()
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "logging_level": logging.WARNING}
        if self.address:
            try:
                ray.init(address=self.address, **kwargs)
            except Exception as exc:  # unreachable cluster, bad address
                raise ConfigError(self.address, "--address", f"cannot connect to the Ray cluster: "
                                  f"{type(exc).__name__}: {exc}") from None
        else:
            # workers of the local instance import what this process imports (a source checkout too)
            path = os.pathsep.join(p for p in sys.path if p and os.path.isdir(p))
            ray.init(num_cpus=self.jobs, runtime_env={"env_vars": {"PYTHONPATH": path}}, **kwargs)
        self.startup_s = time.perf_counter() - t0
        return True

    def run(self, tasks: Sequence[EpisodeTask], fn: EpisodeFn, on_result: ResultCallback) -> None:
        if not tasks:
            return
        import ray
        import ray.exceptions

        started = self._init(ray)
        remote = ray.remote(num_cpus=1, max_retries=self.retries, retry_exceptions=False)(_ray_execute)
        pending = list(range(len(tasks)))
        pending.reverse()
        in_flight: dict[Any, tuple[int, float]] = {}
        try:
            fn_ref = ray.put(fn)
            while pending or in_flight:
                while pending and len(in_flight) < self.jobs:
                    i = pending.pop()
                    in_flight[remote.remote(fn_ref, tasks[i])] = (i, time.monotonic())
                now = time.monotonic()
                next_deadline = min(t + self.timeout_s for _i, t in in_flight.values())
                wait_s = max(0.01, min(_POLL_S, next_deadline - now))
                done, _rest = ray.wait(list(in_flight), num_returns=1, timeout=wait_s)
                for ref in done:
                    i, t_submit = in_flight.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.WorkerCrashedError as exc:
                        text = (f"Ray worker died while running the episode (after {self.retries + 1} attempts): "
                                f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
                        outcome = failed_outcome(tasks[i], "error", FAILURE_WORKER_DIED, text,
                                                 time.monotonic() - t_submit)
                        outcome.attempts = self.retries + 1
                    except ray.exceptions.RayError as exc:
                        text = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                        outcome = failed_outcome(tasks[i], "error", FAILURE_EXCEPTION, text,
                                                 time.monotonic() - t_submit)
                    on_result(tasks[i], outcome)
                now = time.monotonic()
                for ref, (i, t_submit) in list(in_flight.items()):
                    if now - t_submit > self.timeout_s:
                        del in_flight[ref]
                        ray.cancel(ref, force=True)
                        text = (f"episode ran past the {self.timeout_s:g} s wall-clock timeout (from submission); "
                                "its Ray task was cancelled")
                        on_result(tasks[i], failed_outcome(tasks[i], "timeout", FAILURE_WALL_TIMEOUT, text,
                                                           now - t_submit))
        finally:
            for ref in in_flight:
                with contextlib.suppress(Exception):  # best effort while stopping
                    ray.cancel(ref, force=True)
            if started:
                ray.shutdown()
