"""Fixtures of the batch tests."""

from __future__ import annotations

from typing import Any

import pytest


@pytest.fixture()
def run_cli(capsys: pytest.CaptureFixture[str]) -> Any:
    """``autoski`` in-process: (exit code, stdout, stderr)."""
    from autoski.cli import main

    def run(*args: str) -> tuple[int, str, str]:
        try:
            code = main(list(args))
        except SystemExit as exc:
            code = int(exc.code or 0)
        out = capsys.readouterr()
        return code, out.out, out.err

    return run
