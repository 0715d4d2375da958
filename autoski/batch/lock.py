"""One running batch per (results store, batch name): an exclusive ``flock`` on a lock file beside the store.

``batch_lock(db, name)`` holds ``<store>-batch-<name>.lock`` (in the store's folder) for the batch's
lifetime; a second ``autoski batch`` of the same name on the same store, from another process or from
this one, is refused with a ``ConfigError`` (one line, exit 2) that names the holder, instead of running
every episode again and overwriting the first one's rows. Batches of other names on the same store run
side by side (SQLite's WAL serialises their commits).

The kernel drops the lock when its holder exits, however it exits (SIGKILL too): a killed batch can be
resumed at once. The lock file is removed when the batch ends; a contender that opened it just before
checks, once it holds the lock, that the file it locked is still the one at the path, and starts over
otherwise. The descriptor is not inherited by workers (``O_CLOEXEC``).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from autoski.config import ConfigError

_ATTEMPTS = 20


def lock_path(db: Path, name: str) -> Path:
    """The lock file of batch ``name`` on the results store ``db`` (beside the store's real file)."""
    real = db.resolve()
    return real.with_name(f"{real.name}-batch-{name}.lock")


def _same_file(fd: int, path: Path) -> bool:
    try:
        on_disk = path.stat()
    except FileNotFoundError:
        return False
    held = os.fstat(fd)
    return (held.st_dev, held.st_ino) == (on_disk.st_dev, on_disk.st_ino)


def _holder(fd: int) -> str:
    with contextlib.suppress(OSError):
        text = os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
        if text:
            return " ".join(text.split())
    return "another process"


@contextmanager
def batch_lock(db: Path, name: str) -> Iterator[Path]:
    """Hold the lock of batch ``name`` on ``db`` for the block; ``ConfigError`` if it is held elsewhere."""
    path = lock_path(db, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = -1
    for _ in range(_ATTEMPTS):
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise ConfigError(str(db), "--name", f"batch {name!r} is already running on this results store "
                              f"({holder}; lock file {path}): wait for it to end, or choose another --name") from None
        except BaseException:
            os.close(fd)
            raise
        if _same_file(fd, path):
            break
        os.close(fd)  # its last holder removed the file between our open and our lock: start over
        fd = -1
    if fd < 0:
        raise ConfigError(str(db), "--name", f"cannot take the lock file {path} of batch {name!r}: it keeps being "
                          "replaced")
    try:
        with contextlib.suppress(OSError):  # who holds it, for the message of a refused second run
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        yield path
    finally:
        with contextlib.suppress(OSError):
            path.unlink()  # while still holding the lock (see the module docstring)
        os.close(fd)
