"""Bad input to ``autoski batch`` / ``compare`` / ``report``: one line naming the file or flag, exit 2,
nothing written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from batchtools import assert_one_line_error

import autoski.batch.cli
import autoski.batch.episode
import autoski.config
from autoski.batch.cli import _seeds
from autoski.batch.episode import episode_seed
from autoski.config import SEED_MAX, check_seed

SEED_RANGE = f"[0, {SEED_MAX}]"


@pytest.mark.parametrize(("args", "needles"), [
    (["--seeds", "5:2"], ["--seeds", "0 <= A < B"]),
    (["--seeds=-1:3"], ["--seeds", SEED_RANGE]),
    (["--seeds=-5:-2"], ["--seeds", SEED_RANGE]),
    (["--seeds", f"0:{SEED_MAX + 2}"], ["--seeds", SEED_RANGE, f"B <= {SEED_MAX + 1}"]),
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


def test_one_seed_range() -> None:
    # the batch takes the seed range of the config, the course file and every other command
    assert autoski.batch.cli.SEED_MAX is autoski.config.SEED_MAX
    assert autoski.batch.episode.SEED_MAX is autoski.config.SEED_MAX
    assert _seeds(f"{SEED_MAX - 1}:{SEED_MAX + 1}") == (SEED_MAX - 1, SEED_MAX + 1)  # the last two seeds
    for run_seed in (0, 1, SEED_MAX):  # episode seeds stay in the range (hashed modulo SEED_MAX)
        for course in ("seed:0", f"seed:{SEED_MAX}", "sha:abc"):
            assert check_seed(episode_seed(run_seed, course, "base"), "episode") < SEED_MAX


GATE = "  - {x_m: 25, y_m: 0, width_m: 4, color: red}\n"


@pytest.mark.parametrize(("text", "needles"), [
    ("version: 1\nname: empty\ngates: []\n", ["gates", "at least one gate"]),
    ("version: 1\nname: no-gates-key\n", ["gates", "at least one gate"]),
    ("version: 1\nname: rock-at-start\nstart: {x_m: 5, y_m: 0}\ngates:\n" + GATE
     + "obstacles:\n  - {x_m: 5.2, y_m: 0.1, radius_m: 0.5}\n", ["obstacles[0]", "start"]),
])
def test_course_a_closed_loop_batch_cannot_score_is_refused(tmp_path: Path, run_cli: Any, text: str,
                                                            needles: list[str]) -> None:
    courses = tmp_path / "courses"
    courses.mkdir()
    (courses / "a-good.yaml").write_text("version: 1\nname: good\ngates:\n" + GATE, encoding="utf-8")
    bad = courses / "b-bad.yaml"
    bad.write_text(text, encoding="utf-8")
    db = tmp_path / "r.db"
    code, _out, err = run_cli("batch", "--courses", str(courses), "--db", str(db), "--name", "x")
    assert_one_line_error(code, err, str(bad), *needles)
    assert not db.exists()
