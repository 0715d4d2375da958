"""Timing shared by the benchmarks: the wall time spent inside a function, added up by wrapping it in place."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def time_calls(owner: Any, name: str, bucket: str, spent: dict[str, float]) -> Callable[[], None]:
    """Add the time spent in ``owner.name`` (a method of a class or a function of a module) to ``spent[bucket]``
    (which must exist or default to 0.0); returns the call that puts the original back."""
    original = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent[bucket] += time.perf_counter() - t0

    setattr(owner, name, wrapper)
    return lambda: setattr(owner, name, original)
