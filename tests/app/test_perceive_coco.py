"""COCO figures of ``autoski perceive`` on recorded frames and the COCO files of ``frames record --coco`` and
``perceive --coco-results``: the range rule in both, the files read back by pycocotools, the figures against
bounds measured on this recording (and on what the detector claims), the detector's panel boxes beside its gates,
and the results file's bad input (DESIGN.md section 8).

The recording is the short course of ``test_frames_dataset`` with a third gate 45 m down from the start, beyond
the detector's 30 m at first (so the range rule has boxes to mark), every second frame: about 40 frames, 4 s.
Measured on it: AP 0.69, AP50 0.79, AP75 0.74, AR100 0.70; on what the detector claims AP 0.76, AP50 0.87, AP75
0.81, AR100 0.77. Its boxes before every accepted panel was scored (the gates' panels only, with the gate's score):
AP 0.68, AP50 0.77, AP75 0.73, AR100 0.69. (With a looser colour mask the detector had for a while: AP 0.64, AP50
0.77, AP75 0.64, AR100 0.65, claimed AP50 0.85; the bounds hold for both.)
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import shutil
from pathlib import Path

import pytest
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from autoski.cli import main
from autoski.config import Config
from autoski.frames import record_frames
from autoski.openloop import ConstantEdging
from autoski.perceive import camera_of
from perception.coco import CLAIMS_RULE, coco_results
from perception.dataset import Dataset
from perception.detector import GateDetector
from perception.label_truth import camera_pose_s
from sim.course import Gate
from tests.app.test_frames_dataset import short_course
from tests.app.test_perceive_input import make_dataset, one_line, run_cli

MAX_RANGE_M = Config().perception.detector.max_range_m
REPORT_KEYS = {"ap", "ap50", "ap75", "ar100", "annotations", "ignored", "detections"}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("coco_frames")
    course = short_course()
    course = dataclasses.replace(course, gates=(*course.gates, Gate(x_m=50.0, y_m=1.5, width_m=4.0, color="red")))
    summary = record_frames(course, Config(), 3, out, ConstantEdging(0.0), every=2, augment_kinds=(), coco=True,
                            progress=False)
    assert summary["status"] == "finished"
    return out


@pytest.fixture(scope="module")
def perceived(recorded: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, object], Path, str]:
    where = tmp_path_factory.mktemp("coco_out")
    report, results = where / "report.json", where / "results.json"
    code, out = _perceive([str(recorded), "--report", str(report), "--coco-results", str(results)])
    assert code == 0
    return json.loads(report.read_text(encoding="utf-8")), results, out


def _perceive(argv: list[str]) -> tuple[int, str]:
    """``autoski perceive ARGV`` in this process (module fixtures cannot take ``capsys``): exit code, stdout."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["perceive", *argv])
    return code, buf.getvalue()


def test_coco_json_marks_what_lies_beyond_the_range(recorded: Path) -> None:
    coco = json.loads((recorded / "coco.json").read_text(encoding="utf-8"))
    assert coco["info"]["max_range_m"] == MAX_RANGE_M
    frames = {fr.index: fr.label for fr in Dataset(recorded).frames()}
    expected = []
    for index in sorted(frames):  # the rule, from the labels: a gate's range, an obstacle's distance to the camera
        lab = frames[index]
        expected += [int(g.range_m > MAX_RANGE_M) for g in lab.gates for _ in g.panels_px]
        expected += [int(math.dist(o.world_m, lab.camera_position_w_m) > MAX_RANGE_M) for o in lab.obstacles]
    assert [a["iscrowd"] for a in coco["annotations"]] == expected
    assert 5 <= sum(expected) < len(expected) // 2  # the third gate, far at first


def test_perceive_reports_coco_figures_beside_precision_and_recall(perceived: tuple[dict[str, object], Path, str]
                                                                   ) -> None:
    rep, _, out = perceived
    for key in ("precision", "recall", "f1", "range_bins", "obstacles", "frames_per_s", "passed"):
        assert key in rep
    c = rep["coco"]
    assert isinstance(c, dict)
    assert set(c) >= REPORT_KEYS and c["max_range_m"] == MAX_RANGE_M and c["images"] == rep["frames"]
    assert set(c["categories"]) == {"red_panel", "blue_panel", "rock", "tree"}
    assert all(set(f) == REPORT_KEYS for f in c["categories"].values())
    assert c["ignored"] >= 5 and c["annotations"] >= 100
    # bounds: the figures measured on this recording (module docstring) less a margin
    assert c["ap50"] >= 0.7 and c["ap"] >= 0.58 and c["ap75"] >= 0.58 and c["ar100"] >= 0.6
    assert c["categories"]["tree"]["ap"] is None  # no tree on the course
    assert "AP50" in out and "COCO" in out
    # on what the detector claims: the same boxes, some more of them ignored, and the figures beside the headline
    k = c["claimed"]
    assert k["claims_rule"] == CLAIMS_RULE and set(k) >= REPORT_KEYS | {"categories"}
    assert k["annotations"] + k["ignored"] == c["annotations"] + c["ignored"] and k["ignored"] > c["ignored"]
    assert k["detections"] == c["detections"]
    assert k["ap50"] >= 0.8 and k["ap"] >= 0.64 and k["ar100"] >= 0.65
    assert "what the detector claims" in out


def test_every_accepted_panel_has_a_box_and_the_gates_panels_are_theirs(recorded: Path) -> None:
    """``Detections.panels``: a box per accepted panel, those of the gates' poles exactly theirs (one panel per
    pole), the others cut, hidden or beyond the range and in no gate; the COCO results are these boxes and the
    obstacles'."""
    ds = Dataset(recorded)
    pc = Config().perception
    detector = GateDetector(camera_of(ds), pc.gate, pc.detector)
    outside = {"cut": 0, "hidden": 0, "beyond_range": 0}
    for fr in ds.frames():
        det = detector.detect(fr.image, camera_pose_s(fr.label), fr.label.t_s)
        in_gates = [p for p in det.panels if p.gate_index is not None]
        assert sorted((p.gate_index, p.box_px.u0_px) for p in in_gates) == \
            sorted((i, pole.panel_box_px.u0_px) for i, g in enumerate(det.gates) for pole in g.poles)
        for p in in_gates:
            assert p.gate_index is not None
            g = det.gates[p.gate_index]
            assert p.color is g.color and p.box_px in {pole.panel_box_px for pole in g.poles}
            assert not p.beyond_range
        for p in det.panels:
            assert 0.0 < p.score <= 1.0
            if p.gate_index is None:
                assert p.cut or p.hidden or p.beyond_range
                outside["cut"] += p.cut
                outside["hidden"] += p.hidden
                outside["beyond_range"] += p.beyond_range
        assert len(coco_results(det, fr.index)) == len(det.panels) + len(det.obstacles)
    # measured: 4 beyond the range, 1 cut, 1 hidden (and 82 in gates)
    assert outside["beyond_range"] >= 2 and outside["cut"] + outside["hidden"] >= 1


def test_results_file_and_coco_json_read_back_by_pycocotools(recorded: Path,
                                                             perceived: tuple[dict[str, object], Path, str]) -> None:
    rep, results, _ = perceived
    dets = json.loads(results.read_text(encoding="utf-8"))
    assert isinstance(dets, list) and dets
    assert all(set(d) == {"image_id", "category_id", "bbox", "score"} for d in dets)
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(recorded / "coco.json"))  # the file frames record --coco wrote: same image ids
        dt = gt.loadRes(str(results))
        ev = COCOeval(gt, dt, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    c = rep["coco"]
    assert isinstance(c, dict)
    # from the files alone, the figures the report computed in memory from the labels (rounded to 4 digits there)
    assert ev.stats[0] == pytest.approx(c["ap"], abs=1e-4) and ev.stats[1] == pytest.approx(c["ap50"], abs=1e-4)
    assert ev.stats[8] == pytest.approx(c["ar100"], abs=1e-4)


def test_a_dataset_recorded_without_coco_is_scored_too(recorded: Path, tmp_path: Path,
                                                       perceived: tuple[dict[str, object], Path, str]) -> None:
    root = tmp_path / "plain"
    shutil.copytree(recorded, root)
    (root / "coco.json").unlink()
    code, _ = _perceive([str(root)])
    assert code == 0
    rep = json.loads((root / "perceive_report.json").read_text(encoding="utf-8"))
    before = perceived[0]["coco"]
    assert isinstance(before, dict)
    assert {k: rep["coco"][k] for k in REPORT_KEYS} == {k: before[k] for k in REPORT_KEYS}


def test_coco_results_file_is_kept_without_force(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = make_dataset(tmp_path / "ds", 3)
    res = tmp_path / "res.json"
    res.write_text("keep me", encoding="utf-8")
    code, _, err = run_cli(["perceive", str(root), "--coco-results", str(res)], capsys)
    assert code == 2
    line = one_line(err)
    assert str(res) in line and "--coco-results" in line and "--force" in line
    assert res.read_text(encoding="utf-8") == "keep me"
    assert not (root / "perceive_report.json").exists()  # refused before anything is written
    code, out, err = run_cli(["perceive", str(root), "--coco-results", str(res), "--force"], capsys)
    assert code == 0 and err == ""
    assert json.loads(res.read_text(encoding="utf-8")) == []  # black frames: nothing detected
    rep = json.loads((root / "perceive_report.json").read_text(encoding="utf-8"))
    assert rep["coco"]["ap"] is None and rep["coco"]["images"] == 3  # nothing to score: undefined, not 0
    assert f"COCO results: {res}" in out


@pytest.mark.parametrize("target", ["coco.json", "report", "dir"])
def test_coco_results_may_not_replace_the_dataset_or_the_report(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                                target: str) -> None:
    root = make_dataset(tmp_path / "ds", 2)
    report = tmp_path / "rep.json"
    path = {"coco.json": root / "coco.json", "report": report, "dir": tmp_path}[target]
    code, _, err = run_cli(["perceive", str(root), "--report", str(report), "--coco-results", str(path), "--force"],
                           capsys)
    assert code == 2
    line = one_line(err)
    assert "--coco-results" in line
    assert not report.exists()
