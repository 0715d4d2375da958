"""``autoski perceive`` on bad input (DESIGN.md sections 6 and 8): the manifest is validated as a whole once
(frame count against the files on disk, intrinsics, size, file type), single bad frames are reported and
skipped, flags out of range are one line with the range and exit 2, and the report is written atomically and
kept unless ``--force``.

The datasets are synthesised in a few milliseconds: black 64x48 frames (no gate in view) with labels that put
the camera at the origin looking downhill, written through ``perception.dataset.DatasetWriter``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from autoski.cli import main
from perception.dataset import LABEL_MAX_BYTES, MANIFEST_MAX_BYTES, Dataset, DatasetWriter

W, H = 64, 48
CAMERA = {"width_px": W, "height_px": H, "fx_px": 45.0, "fy_px": 45.0, "cx_px": 32.0, "cy_px": 23.0}
# optical frame (x right, y down, z forward) looking down +x of S/W: columns are the optical axes in S
_Q_LOOK_X = [-0.5, 0.5, -0.5, 0.5]


def _label(k: int) -> dict[str, Any]:
    cam = {"position_m": [0.0, 0.0, 1.0], "quaternion_xyzw": _Q_LOOK_X}
    return {"t_s": 0.1 * k, "camera": cam, "camera_s": cam, "skier": {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0},
            "gates": [], "obstacles": []}


def make_dataset(root: Path, frames: int) -> Path:
    writer = DatasetWriter(root, {"camera": dict(CAMERA), "course": {}, "seed": 0})
    for k in range(frames):
        writer.add(np.zeros((H, W, 3), dtype=np.uint8), _label(k))
    writer.close()
    return root


def edit_manifest(root: Path, **changes: Any) -> None:
    path = root / "manifest.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    for key, value in changes.items():
        if key in CAMERA:
            data["camera"][key] = value
        else:
            data[key] = value
    path.write_text(json.dumps(data), encoding="utf-8")  # allow_nan: NaN and Infinity as JSON extensions


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


# ---- a. the frame count -------------------------------------------------------------------------


def test_manifest_claiming_more_frames_than_on_disk_is_one_line(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 6)
    edit_manifest(root, frames=100_000)
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 0
    line = one_line(err)
    assert "manifest.json" in line and "frames" in line and "100000" in line
    assert "000006" in line and "99994" in line  # the first missing name, the count
    rep = json.loads((root / "perceive_report.json").read_text(encoding="utf-8"))
    assert rep["frames"] == 6 and rep["frames_failed"] == 0 and rep["problems"] == []
    assert rep["warnings"] == [line.removeprefix("autoski: warning: ")]


def test_files_past_the_claim_are_ignored_with_one_line(tmp_path: Path) -> None:
    root = make_dataset(tmp_path / "ds", 8)
    edit_manifest(root, frames=5)
    ds = Dataset(root)
    assert ds.indices() == [0, 1, 2, 3, 4]
    assert len(list(ds.frames())) == 5 and ds.problems == []
    assert len(ds.warnings) == 1
    assert "manifest.json: frames: 5" in ds.warnings[0] and "3 more" in ds.warnings[0]


def test_claim_with_no_frame_on_disk_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 0)
    edit_manifest(root, frames=100)
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 2
    line = one_line(err)
    assert "manifest.json: frames: 100 claimed" in line


def test_a_gap_is_still_a_missing_frame_skipped(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 6)
    for k in (1, 3):
        (root / "frames" / f"00000{k}.png").unlink()
        (root / "labels" / f"00000{k}.json").unlink()
    (root / "frames" / "000004.png").write_bytes(b"garbage")
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 0
    lines = err.strip().splitlines()
    assert len(lines) == 3 and all("skipped" in s for s in lines)
    rep = json.loads((root / "perceive_report.json").read_text(encoding="utf-8"))
    assert rep["frames"] == 3 and rep["warnings"] == []
    assert {p["index"]: p["reason"] for p in rep["problems"]} == {
        1: "missing frame", 3: "missing frame", 4: "corrupt or truncated image"}


def test_many_skipped_frames_are_one_summary_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 30)
    for k in range(2, 27):  # 25 gaps inside the recorded range: each a missing frame, summarised on stderr
        (root / "frames" / f"{k:06d}.png").unlink()
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 0
    line = one_line(err)
    assert "skipped 25 frames" in line and "frames/000002.png: missing frame" in line
    assert "frames/000005.png" not in line  # the first few only
    rep = json.loads((root / "perceive_report.json").read_text(encoding="utf-8"))
    assert rep["frames"] == 5 and len(rep["problems"]) == 25  # the report lists them all


# ---- b. intrinsics, once ------------------------------------------------------------------------


@pytest.mark.parametrize(("key", "value", "allowed"), [
    ("fx_px", math.nan, "(0, 100000] px"),
    ("fy_px", -45.0, "(0, 100000] px"),
    ("fx_px", 0.0, "(0, 100000] px"),
    ("fx_px", math.inf, "(0, 100000] px"),
    ("cx_px", 1e9, "[0, 64] px"),
    ("cy_px", math.nan, "[0, 48] px"),
    ("width_px", 0, "[1, 8192]"),
    ("height_px", 48.5, "[1, 8192]"),
    ("frames", -1, "[0, 1000000]"),
    ("fx_px", "45", "(0, 100000] px"),
    ("fx_px", True, "(0, 100000] px"),
])
def test_bad_intrinsics_are_one_manifest_error(tmp_path: Path, capsys: pytest.CaptureFixture[str], key: str,
                                               value: Any, allowed: str) -> None:
    root = make_dataset(tmp_path / "ds", 3)
    edit_manifest(root, **{key: value})
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 2
    line = one_line(err)
    name = key if key == "frames" else f"camera.{key}"
    assert f"manifest.json: {name}:" in line and allowed in line, line
    assert "Traceback" not in err and not (root / "perceive_report.json").exists()


def test_missing_intrinsic_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 2)
    data = json.loads((root / "manifest.json").read_text(encoding="utf-8"))
    del data["camera"]["fy_px"]
    (root / "manifest.json").write_text(json.dumps(data), encoding="utf-8")
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 2 and "camera.fy_px: missing" in one_line(err)


# ---- c. flags -----------------------------------------------------------------------------------


@pytest.mark.parametrize(("flag", "value", "allowed"), [
    ("--min-f1", "2", "[0, 1]"), ("--min-f1", "-0.1", "[0, 1]"), ("--min-f1", "nan", "[0, 1]"),
    ("--min-f1", "1.01", "[0, 1]"), ("--max-range", "0.5", "[1, 30] m"), ("--max-range", "inf", "[1, 30] m"),
    ("--max-range", "31", "[1, 30] m"),
])
def test_flags_out_of_range(tmp_path: Path, capsys: pytest.CaptureFixture[str], flag: str, value: str,
                            allowed: str) -> None:
    root = make_dataset(tmp_path / "ds", 1)
    code, _, err = run_cli(["perceive", str(root), flag, value], capsys)
    assert code == 2
    line = one_line(err)
    assert line.count(flag) == 1 and allowed in line, line


def test_flags_at_the_edges_are_accepted(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 1)
    assert run_cli(["perceive", str(root), "--max-range", "30"], capsys)[0] == 0
    # no gate in view: F1 is undefined, so no bound is met (exit 1, not 2)
    for bound, max_range in (("0", "1"), ("1", "30")):
        code, _, err = run_cli(["perceive", str(root), "--min-f1", bound, "--max-range", max_range, "--force"],
                               capsys)
        assert code == 1 and f"below --min-f1 {bound}" in err


# ---- d. file types and sizes --------------------------------------------------------------------


def test_manifest_that_is_not_a_regular_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 1)
    (root / "manifest.json").unlink()
    os.mkfifo(root / "manifest.json")  # reading it would block forever
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 2 and "manifest.json: not a regular file" in one_line(err)
    (root / "manifest.json").unlink()
    (root / "manifest.json").mkdir()
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 2 and "manifest.json: not a regular file" in one_line(err)


def test_oversized_manifest_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 1)
    edit_manifest(root, padding="x" * MANIFEST_MAX_BYTES)
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 2
    line = one_line(err)
    assert "manifest.json" in line and f"limit of {MANIFEST_MAX_BYTES} bytes" in line


def test_oversized_or_special_label_is_a_skipped_frame(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 4)
    big = _label(1)
    big["padding"] = "x" * LABEL_MAX_BYTES
    (root / "labels" / "000001.json").write_text(json.dumps(big), encoding="utf-8")
    (root / "labels" / "000002.json").unlink()
    os.mkfifo(root / "labels" / "000002.json")
    (root / "frames" / "000003.png").unlink()
    os.mkfifo(root / "frames" / "000003.png")
    code, _, err = run_cli(["perceive", str(root)], capsys)
    assert code == 0
    rep = json.loads((root / "perceive_report.json").read_text(encoding="utf-8"))
    reasons = {p["index"]: p["reason"] for p in rep["problems"]}
    assert sorted(reasons) == [1, 2, 3] and rep["frames"] == 1
    assert f"limit of {LABEL_MAX_BYTES} bytes" in reasons[1]
    assert reasons[2] == "unreadable label: not a regular file"
    assert reasons[3] == "not a regular file"
    assert "000001.json" in err and "000002.json" in err and "000003.png" in err


def test_png_claiming_a_huge_size_is_not_decoded(tmp_path: Path) -> None:
    root = make_dataset(tmp_path / "ds", 1)
    png = root / "frames" / "000000.png"
    data = bytearray(png.read_bytes())
    data[16:24] = (100_000).to_bytes(4, "big") + (100_000).to_bytes(4, "big")
    png.write_bytes(bytes(data))
    ds = Dataset(root)
    assert list(ds.frames()) == []
    assert ds.problems[0].reason == f"wrong size 100000x100000, expected {W}x{H}"


def test_non_finite_label_value_is_a_broken_label(tmp_path: Path) -> None:
    root = make_dataset(tmp_path / "ds", 2)
    lab = _label(0)
    lab["skier"]["heading_rad"] = math.nan
    (root / "labels" / "000000.json").write_text(json.dumps(lab), encoding="utf-8")
    lab = _label(1)
    lab["obstacles"] = [{"id": 1e999, "kind": "rock", "world_m": [1, 0, 0], "radius_m": 0.5, "box_px": [0, 0, 1, 1]}]
    (root / "labels" / "000001.json").write_text(json.dumps(lab), encoding="utf-8")
    ds = Dataset(root)
    assert list(ds.frames()) == []
    reasons = [p.reason for p in ds.problems]
    assert "skier.heading_rad" in reasons[0] and reasons[1].startswith("broken label: malformed")


# ---- e. the report ------------------------------------------------------------------------------


def test_report_is_kept_without_force_and_written_atomically(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    root = make_dataset(tmp_path / "ds", 2)
    out = tmp_path / "report.json"
    out.write_text("precious\n", encoding="utf-8")
    code, _, err = run_cli(["perceive", str(root), "--report", str(out)], capsys)
    assert code == 2 and "exists (use --force to overwrite)" in one_line(err)
    assert out.read_text(encoding="utf-8") == "precious\n"

    # a failing write leaves the old report as it was, and no temporary file behind
    def no_space(*_args: Any, **_kwargs: Any) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", no_space)
    code, _, err = run_cli(["perceive", str(root), "--report", str(out), "--force"], capsys)
    assert code == 74 and "No space left on device" in one_line(err)
    assert out.read_text(encoding="utf-8") == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds", "report.json"]
    monkeypatch.undo()

    assert run_cli(["perceive", str(root), "--report", str(out), "--force"], capsys)[0] == 0
    assert json.loads(out.read_text(encoding="utf-8"))["frames"] == 2


def test_report_may_not_replace_a_dataset_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 1)
    manifest = (root / "manifest.json").read_text(encoding="utf-8")
    for target in (root / "manifest.json", root / "labels" / "000000.json", root / "frames" / "new.json"):
        code, _, err = run_cli(["perceive", str(root), "--report", str(target), "--force"], capsys)
        assert code == 2 and "is a file of the dataset itself" in one_line(err)
    assert (root / "manifest.json").read_text(encoding="utf-8") == manifest
    assert not (root / "frames" / "new.json").exists()
