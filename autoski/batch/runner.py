"""A batch plan through a backend into the results store, with a progress bar.

``run_batch`` takes the batch's lock (``lock.batch_lock``: one run per store and batch name at a time),
opens (or resumes) the batch in the store, skips every episode already stored (rerunning those stored as
``interrupted``, and with ``retry_errors`` those that ended in ``error`` or ``timeout``), runs the rest on the
backend and commits each outcome the moment it arrives. Statuses are counted apart (``off_course`` is not
``fell``; ``episode.counted_status``). The episode function is a parameter (tests inject faults
through it); it must be importable by name in a fresh process (spawn workers and Ray pickle it by
reference).
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import json
import sqlite3
import subprocess
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from autoski.batch.backends import Backend
from autoski.batch.episode import (
    STATUSES,
    EpisodeFn,
    EpisodeOutcome,
    EpisodeTask,
    counted_status,
    plain,
    run_autonomy_episode,
)
from autoski.batch.lock import batch_lock
from autoski.batch.plan import BatchPlan
from autoski.batch.store import ResultStore
from autoski.config import write_text_atomic

# the progress line's label of each status
_SHORT = {"finished": "fin", "fell": "fell", "off_course": "off", "timeout": "timeout", "interrupted": "int",
          "error": "err"}


def code_version() -> str:
    """``<package version>+<git describe --always --dirty>`` of the source tree (package version alone
    outside a git checkout)."""
    try:
        version = importlib.metadata.version("autoski")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    root = Path(__file__).resolve().parents[2]
    try:
        proc = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty", "--tags"],
                              capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return version
    described = proc.stdout.strip()
    return f"{version}+{described}" if proc.returncode == 0 and described else version


@dataclass
class BatchSummary:
    name: str
    planned: int
    stored_before: int
    ran: int
    stored: int
    counts: Counter[str] = field(default_factory=Counter)  # status over every stored episode
    failures: Counter[str] = field(default_factory=Counter)  # failure kind (exception, worker_died, ...)
    gate_pass_rate: float | None = None  # mean over stored episodes that report it
    wall_time_s: float = 0.0
    interrupted: bool = False

    def line(self) -> str:
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(self.counts.items())) or "none"
        rate = "-" if self.gate_pass_rate is None else f"{100.0 * self.gate_pass_rate:.1f}%"
        return (f"batch {self.name}: {self.stored} of {self.planned} episodes stored ({self.ran} run now, "
                f"{self.stored_before} before); {statuses}; mean gate pass rate {rate}; "
                f"{self.wall_time_s:.1f} s")


class _Tally:
    """Running counts for the progress bar and the summary."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()
        self.failures: Counter[str] = Counter()
        self.rates: list[float] = []

    def add(self, status: str, failure: str, metrics: dict[str, Any]) -> None:
        self.counts[counted_status(status, metrics)] += 1
        if failure:
            self.failures[failure] += 1
        rate = metrics.get("gate_pass_rate")
        if isinstance(rate, (int, float)) and not isinstance(rate, bool):
            self.rates.append(float(rate))

    @property
    def rate(self) -> float | None:
        return sum(self.rates) / len(self.rates) if self.rates else None

    def postfix(self) -> str:
        rate = "-" if self.rate is None else f"{100.0 * self.rate:.1f}%"
        shown = [k for k in STATUSES if k != "interrupted" or self.counts[k]]  # interrupted: once there is one
        counts = " ".join(f"{_SHORT[k]} {self.counts[k]}" for k in shown)
        others = "".join(f" {k} {v}" for k, v in sorted(self.counts.items()) if k not in STATUSES)
        return f"pass {rate} {counts}{others}"


def _write_failed_run_dir(task: EpisodeTask, outcome: EpisodeOutcome) -> str | None:
    """The run directory of an episode that left no trace (dead or hung worker): config, course, metrics,
    the error, enough to reproduce it with ``autoski run --config --course``."""
    if task.run_dir is None:
        return None
    from autoski.config import write_yaml

    out = Path(task.run_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_yaml(out / "config.yaml", task.config)
        write_yaml(out / "course.yaml", task.course)
        write_text_atomic(out / "metrics.json", json.dumps(plain(outcome.metrics), indent=2) + "\n")
        write_text_atomic(out / "error.txt", outcome.error + "\n")
    except OSError:  # the episode's row still goes to the store; only its run directory is incomplete
        return None
    return str(out)


def _retryable(status: str, failure: str) -> bool:
    return status == "error" or bool(failure)


def _rerun(stored: tuple[str, str], retry_errors: bool) -> bool:
    """Whether a stored episode runs again: an interrupted one always (it is no result), errors on request."""
    return stored[0] == "interrupted" or (retry_errors and _retryable(*stored))


def run_batch(plan: BatchPlan, store: ResultStore, backend: Backend, *, episode_fn: EpisodeFn = run_autonomy_episode,
              version: str | None = None, retry_errors: bool = False, progress: bool = True,
              lock: bool = True) -> BatchSummary:
    """Run the plan's episodes that are not stored yet; each one committed when it ends.

    ``lock``: hold the batch's lock (``lock.batch_lock``) while it runs; a batch of the same name already
    running on the store is a ``ConfigError``. False: the caller holds it.
    """
    with batch_lock(store.path, plan.name) if lock else contextlib.nullcontext(store.path):
        return _run_batch(plan, store, backend, episode_fn=episode_fn, version=version, retry_errors=retry_errors,
                          progress=progress)


@contextlib.contextmanager
def _best_effort() -> Iterator[None]:
    """Bookkeeping while a batch already fails (a full disk, Ctrl-C): its own error must not hide the first."""
    with contextlib.suppress(sqlite3.Error, OSError):
        yield


def _run_batch(plan: BatchPlan, store: ResultStore, backend: Backend, *, episode_fn: EpisodeFn, version: str | None,
               retry_errors: bool, progress: bool) -> BatchSummary:
    t0 = time.perf_counter()
    version = version or code_version()
    configs: dict[str, Any] = {}
    courses: dict[str, Any] = {}
    configs.update(plan.configs)
    for t in plan.tasks:
        courses.setdefault(t.course_hash, t.course)
    batch = store.begin_batch(plan.name, plan.spec, plan.spec_hash, len(plan.tasks), version, backend.name,
                              configs, courses)
    stored = store.completed(batch.id)
    todo = [t for t in plan.tasks if t.key not in stored or _rerun(stored[t.key], retry_errors)]
    tally = _Tally()
    todo_keys = {t.key for t in todo}
    for ep in store.episodes(plan.name):
        if ep.key not in todo_keys:
            tally.add(ep.status, ep.failure, ep.metrics)
    summary = BatchSummary(name=plan.name, planned=len(plan.tasks), stored_before=len(stored), ran=0,
                           stored=len(stored))
    bar = tqdm(total=len(plan.tasks), initial=len(plan.tasks) - len(todo), unit="ep", desc=plan.name,
               disable=not progress, dynamic_ncols=True, smoothing=0.1)
    bar.set_postfix_str(tally.postfix())

    def on_result(task: EpisodeTask, outcome: EpisodeOutcome) -> None:
        if outcome.run_dir is None and outcome.failure:
            outcome.run_dir = _write_failed_run_dir(task, outcome)
        store.record(batch.id, task, outcome, version, backend.name)
        summary.ran += 1
        tally.add(outcome.status, outcome.failure, outcome.metrics)
        bar.update(1)
        bar.set_postfix_str(tally.postfix())

    try:
        backend.run(todo, episode_fn, on_result)
    except BaseException as exc:
        summary.interrupted = isinstance(exc, KeyboardInterrupt)
        with _best_effort():
            store.set_batch_status(batch.id, "interrupted" if summary.interrupted else "failed")
        raise
    finally:
        bar.close()
        with _best_effort():
            summary.stored = store.count(plan.name)
        summary.counts = tally.counts
        summary.failures = tally.failures
        summary.gate_pass_rate = tally.rate
        summary.wall_time_s = time.perf_counter() - t0
    store.set_batch_status(batch.id, "complete" if summary.stored >= summary.planned else "incomplete")
    return summary
