"""Output files of the batch commands, and the one line an I/O failure becomes.

Every file a batch, ``compare`` or ``report`` writes (a failed episode's run files, the ``--json``
comparison, ``index.html`` and its plots, the Parquet export) goes through ``output_file``: written to a
temporary file beside it and renamed over the final name only when complete (``autoski.config.atomic_output``),
so a full disk or a crash never leaves a half-written file under its final name and a file that was
there before stays as it was. A failure names the final file, never the temporary one.

``io_failure`` turns an ``OSError`` or an ``sqlite3.OperationalError`` (database or disk full, unable to
open the database file, a read-only database) into the file and the reason: the command prints them as
one line and exits with ``autoski.config.EXIT_IO_ERROR``.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from autoski.config import atomic_output


@contextmanager
def output_file(path: Path, mode: str = "w") -> Iterator[IO[Any]]:
    """``path`` opened for writing through a temporary file, renamed into place when the block ends without
    error; an ``OSError`` names ``path``."""
    try:
        with atomic_output(path, mode) as fh:
            yield fh
    except OSError as exc:
        if exc.filename is not None and Path(exc.filename) == path:
            raise
        raise OSError(exc.errno, exc.strerror or str(exc) or type(exc).__name__, str(path)) from exc


def write_output_text(path: Path, text: str) -> None:
    """``text`` to ``path`` through ``output_file``."""
    with output_file(path) as fh:
        fh.write(text)


def io_failure(exc: OSError | sqlite3.OperationalError, db: Path | str | None) -> str:
    """``FILE: REASON`` (one line) for an I/O failure; an SQLite error names the results store ``db``."""
    if isinstance(exc, sqlite3.OperationalError):
        where: str | None = None if db is None else str(db)
        reason = str(exc) or type(exc).__name__
    else:
        where = str(exc.filename) if exc.filename is not None else None
        reason = exc.strerror or str(exc) or type(exc).__name__
        if exc.filename2 is not None:
            where = f"{where} -> {exc.filename2}"
    reason = " ".join(reason.split())  # one line whatever the reason holds
    return f"{where}: {reason}" if where else reason
