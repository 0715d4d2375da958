"""Bad input to ``autoski batch`` / ``compare`` / ``report``: one line naming the file or flag, exit 2,
nothing written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from batchtools import assert_one_line_error


@pytest.mark.parametrize(("args", "needles"), [
    (["--seeds", "5:2"], ["--seeds", "0 <= A < B"]),
    (["--seeds", "abc"], ["--seeds", "expected A:B"]),
    ([], ["--seeds", "--courses DIR"]),
    (["--seeds", "0:2", "--jobs", "0"], ["--jobs", "allowed range"]),
    (["--seeds", "0:2", "--gates", "0"], ["--gates", "allowed range"]),
    (["--seeds", "0:2", "--timeout", "0"], ["--timeout", "allowed range"]),
    (["--seeds", "0:2", "--address", "auto"], ["--address", "needs --backend ray"]),
    (["--courses", "no/such/dir"], ["no/such/dir", "--courses", "not a directory"]),
    (["--seeds", "0:2", "--matrix", "no/such.yaml"], ["no/such.yaml", "file not found"]),
])
def test_bad_batch_arguments(tmp_path: Path, run_cli: Any, args: list[str], needles: list[str]) -> None:
    db = tmp_path / "r.db"
    code, _out, err = run_cli("batch", *args, "--db", str(db), "--name", "x")
    assert_one_line_error(code, err, *needles)
    assert not db.exists()


def test_bad_name_and_empty_courses_dir(tmp_path: Path, run_cli: Any) -> None:
    code, _out, err = run_cli("batch", "--seeds", "0:1", "--db", str(tmp_path / "r.db"), "--name", "a b/c")
    assert_one_line_error(code, err, "--name")
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _out, err = run_cli("batch", "--courses", str(empty), "--db", str(tmp_path / "r.db"), "--name", "x")
    assert_one_line_error(code, err, str(empty), "no course files")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "c.yaml").write_text("version: 1\nslope: {angle_deg: 95}\n", encoding="utf-8")
    code, _out, err = run_cli("batch", "--courses", str(bad), "--db", str(tmp_path / "r.db"), "--name", "x")
    assert_one_line_error(code, err, str(bad / "c.yaml"), "slope.angle_deg")


def test_compare_and_report_need_an_existing_store(tmp_path: Path, run_cli: Any) -> None:
    db = tmp_path / "missing.db"
    code, _out, err = run_cli("compare", "a", "b", "--db", str(db))
    assert_one_line_error(code, err, str(db), "no such results store")
    code, _out, err = run_cli("report", "a", "--db", str(db), "--out", str(tmp_path / "rep"))
    assert_one_line_error(code, err, str(db), "no such results store")
    code, _out, err = run_cli("report", "a", "--db", str(db))
    assert_one_line_error(code, err, "--out", "--parquet")
    assert not db.exists()
