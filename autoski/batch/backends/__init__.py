"""Where a batch's episodes run: ``local`` (a spawn process pool on this machine) or ``ray`` (Ray tasks on a
local instance or an existing cluster). Both run the same episode function through ``episode.execute`` and
hand each outcome to the runner's callback the moment it ends; neither touches the results store.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

from autoski.batch.episode import EpisodeFn, EpisodeOutcome, EpisodeTask

ResultCallback = Callable[[EpisodeTask, EpisodeOutcome], None]
BACKENDS = ("local", "ray")


class Backend(Protocol):
    name: str

    def run(self, tasks: Sequence[EpisodeTask], fn: EpisodeFn, on_result: ResultCallback) -> None:
        """Run every task; call ``on_result`` once per task (from the calling thread), in completion order."""
        ...


def make_backend(name: str, *, jobs: int, timeout_s: float, retries: int, address: str | None = None) -> Backend:
    if name == "local":
        from autoski.batch.backends.local import LocalBackend

        return LocalBackend(jobs=jobs, timeout_s=timeout_s, retries=retries)
    if name == "ray":
        from autoski.batch.backends.ray_backend import RayBackend

        return RayBackend(jobs=jobs, timeout_s=timeout_s, retries=retries, address=address)
    raise ValueError(f"unknown backend {name!r} (allowed: {', '.join(BACKENDS)})")
