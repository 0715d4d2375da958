"""The local backend: a pool of ``spawn`` worker processes with a per-episode timeout and crash isolation.

Each worker owns a pipe to the parent and runs one episode at a time (workers are reused: starting one
costs the imports of the simulator stack). The parent waits on every pipe and every process sentinel:

- an outcome on a pipe is handed to the callback, and the worker gets the next task;
- a worker that dies (a crash, ``os._exit``, the OOM killer) is replaced; its episode is retried up to
  ``retries`` times, then recorded as ``error`` (failure ``worker_died``);
- an episode running longer than ``timeout_s`` of wall time has its worker killed (SIGKILL) and
  replaced, and is recorded as ``timeout`` (failure ``wall_timeout``); it is not retried.

Workers ignore SIGINT (Ctrl-C reaches the parent, which stops them) and exit when the parent's end of
their pipe closes, so a parent killed with SIGKILL leaves no worker behind for long (a running episode
finishes first). Their stdout goes to /dev/null, pybullet is imported with stderr muted (it prints its
build time); stderr is kept otherwise (a crash's message).

Stopping (the batch ends, Ctrl-C, an error in the parent): an idle worker is told to exit; a busy one gets
SIGTERM, on which it exits through ``SystemExit`` so that multiprocessing's exit handlers run and release
what the worker registered with the resource tracker (a SIGKILLed worker leaves its named semaphores
behind: "resource_tracker: There appear to be N leaked semaphore objects" at the parent's exit). Only a
worker still alive after ``STOP_GRACE_S`` is killed. A worker's progress bars use a thread lock, not
tqdm's default multiprocessing lock (a named semaphore in a spawned process), so that even a worker
killed on a timeout leaves no semaphore behind.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any

from autoski.batch.backends import ResultCallback
from autoski.batch.episode import (
    FAILURE_WALL_TIMEOUT,
    FAILURE_WORKER_DIED,
    EpisodeFn,
    EpisodeTask,
    execute,
    failed_outcome,
)

MAX_START_FAILURES = 3
STOP_GRACE_S = 5.0  # a busy worker sent SIGTERM has this long to exit before it is killed
THREAD_LIMITS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")
_POLL_S = 0.5


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """One math-library thread per worker (``THREAD_LIMITS``, unless the user set them): K workers on K cores
    must not each start a BLAS or OpenMP thread pool. Set in this process's environment only while a
    worker is started (a spawned child copies it at exec)."""
    added = [k for k in THREAD_LIMITS if k not in os.environ]
    for key in added:
        os.environ[key] = "1"
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def _quiet_preimport(module: str) -> None:
    """Import ``module`` (if installed) with fd 2 on /dev/null: pybullet prints its build time on import."""
    if importlib.util.find_spec(module) is None:
        return
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        importlib.import_module(module)
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def _exit_on_sigterm(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)  # unwinds the episode; multiprocessing's exit handlers then run


def _thread_lock_for_tqdm() -> None:
    """tqdm's default write lock holds a multiprocessing RLock: in a spawned process a named semaphore that
    only the process's exit handlers release. A worker's bars are disabled or go to its own stderr: a thread
    lock does."""
    if importlib.util.find_spec("tqdm") is None:
        return
    from tqdm import tqdm

    tqdm.set_lock(threading.RLock())


def _worker_main(conn: Connection, fn: EpisodeFn) -> None:
    """A worker: ready, then episodes until the parent sends None or goes away (or SIGTERM)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    with contextlib.suppress(OSError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    with contextlib.suppress(Exception):
        _quiet_preimport("pybullet")
    with contextlib.suppress(Exception):
        _thread_lock_for_tqdm()
    try:
        conn.send(("ready", os.getpid()))
        while True:
            msg = conn.recv()
            if msg is None:
                return
            index, task = msg
            outcome = execute(fn, task)
            conn.send(("done", index, outcome))
    except (EOFError, OSError):  # the parent is gone
        return


def _exit_text(code: int | None) -> str:
    if code is None:
        return "exited"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with code {code}"


@dataclass
class _Slot:
    proc: BaseProcess
    conn: Connection
    spawned_s: float
    ready: bool = False
    index: int | None = None
    started_s: float = 0.0
    pid: int = 0
    dead: bool = False


class LocalBackend:
    name = "local"

    def __init__(self, jobs: int, timeout_s: float, retries: int = 1, start_timeout_s: float = 300.0) -> None:
        if jobs < 1:
            raise ValueError("jobs must be at least 1")
        self.jobs = jobs
        self.timeout_s = timeout_s
        self.retries = retries
        self.start_timeout_s = start_timeout_s
        self._ctx = multiprocessing.get_context("spawn")

    def _spawn(self, fn: EpisodeFn) -> _Slot:
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(target=_worker_main, args=(child, fn), name="autoski-batch-worker", daemon=True)
        with _worker_environment():
            proc.start()
        child.close()
        return _Slot(proc=proc, conn=parent, spawned_s=time.monotonic())

    @staticmethod
    def _stop_all(slots: Sequence[_Slot]) -> None:
        """Stop every worker: idle ones are told to exit, busy ones (an episode running, or still starting) get
        SIGTERM; whoever is still alive after ``STOP_GRACE_S`` is killed. All of them at once, then joined."""
        for slot in slots:
            if not slot.proc.is_alive():
                continue
            if slot.ready and slot.index is None:
                try:
                    slot.conn.send(None)
                    continue
                except OSError:
                    pass
            with contextlib.suppress(OSError):
                slot.proc.terminate()
        deadline = time.monotonic() + STOP_GRACE_S
        for slot in slots:
            slot.proc.join(max(0.0, deadline - time.monotonic()))
        for slot in slots:
            if slot.proc.is_alive():
                slot.proc.kill()
                slot.proc.join(5.0)
            slot.conn.close()

    def run(self, tasks: Sequence[EpisodeTask], fn: EpisodeFn, on_result: ResultCallback) -> None:
        if not tasks:
            return
        pending: deque[int] = deque(range(len(tasks)))
        attempts = [0] * len(tasks)
        remaining = len(tasks)
        slots: list[_Slot] = []
        start_failures = 0
        try:
            for _ in range(min(self.jobs, len(tasks))):
                slots.append(self._spawn(fn))
            while remaining > 0:
                for slot in slots:
                    if slot.ready and slot.index is None and pending:
                        i = pending.popleft()
                        attempts[i] += 1
                        slot.conn.send((i, tasks[i]))
                        slot.index = i
                        slot.started_s = time.monotonic()
                now = time.monotonic()
                deadlines = [s.started_s + self.timeout_s for s in slots if s.index is not None]
                deadlines += [s.spawned_s + self.start_timeout_s for s in slots if not s.ready]
                wait_s = min([_POLL_S, *[d - now for d in deadlines]])
                objects: list[Any] = [s.conn for s in slots] + [s.proc.sentinel for s in slots]
                wait(objects, timeout=max(0.01, wait_s))
                replace: list[_Slot] = []
                for slot in slots:
                    while True:  # every message waiting on this pipe
                        try:
                            if not slot.conn.poll():
                                break
                            msg = slot.conn.recv()
                        except (EOFError, OSError):
                            slot.dead = True
                            break
                        if msg[0] == "ready":
                            slot.ready = True
                            slot.pid = int(msg[1])
                            start_failures = 0
                        elif msg[0] == "done":
                            _tag, i, outcome = msg
                            outcome.attempts = attempts[i]
                            slot.index = None
                            remaining -= 1
                            on_result(tasks[i], outcome)
                    now = time.monotonic()
                    if slot.dead or not slot.proc.is_alive():
                        slot.proc.join(5.0)
                        code = slot.proc.exitcode
                        if not slot.ready:
                            start_failures += 1
                            if start_failures >= MAX_START_FAILURES:
                                raise RuntimeError(f"batch workers fail to start (the last one {_exit_text(code)}; "
                                                   "see its stderr above)")
                        if slot.index is not None:
                            i = slot.index
                            slot.index = None
                            if attempts[i] <= self.retries:
                                pending.appendleft(i)
                            else:
                                text = (f"worker pid {slot.pid} {_exit_text(code)} while running the episode "
                                        f"(attempt {attempts[i]} of {self.retries + 1})")
                                out = failed_outcome(tasks[i], "error", FAILURE_WORKER_DIED, text,
                                                     now - slot.started_s)
                                out.attempts = attempts[i]
                                remaining -= 1
                                on_result(tasks[i], out)
                        replace.append(slot)
                    elif slot.index is not None and now - slot.started_s > self.timeout_s:
                        i = slot.index
                        slot.proc.kill()
                        slot.proc.join(5.0)
                        text = (f"episode ran past the {self.timeout_s:g} s wall-clock timeout; worker pid {slot.pid} "
                                "was killed")
                        out = failed_outcome(tasks[i], "timeout", FAILURE_WALL_TIMEOUT, text, now - slot.started_s)
                        out.attempts = attempts[i]
                        slot.index = None
                        remaining -= 1
                        on_result(tasks[i], out)
                        replace.append(slot)
                    elif not slot.ready and now - slot.spawned_s > self.start_timeout_s:
                        slot.proc.kill()
                        slot.proc.join(5.0)
                        start_failures += 1
                        if start_failures >= MAX_START_FAILURES:
                            raise RuntimeError(f"batch workers do not start within {self.start_timeout_s:g} s")
                        replace.append(slot)
                for slot in replace:
                    slots.remove(slot)
                    slot.conn.close()
                    busy = sum(1 for s in slots if s.index is not None)
                    if len(slots) < min(self.jobs, busy + len(pending)):
                        slots.append(self._spawn(fn))
        finally:
            self._stop_all(slots)
