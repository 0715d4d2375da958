"""The detector and tracker on REAL rendered frames (pybullet TinyRenderer), and ``autoski perceive``.

A module fixture records a few short generated courses (5 gates, obstacles, skier-like distractors) skied by
the closed loop with oracle perception, so that the camera sees the gates from the side of a slalom line;
every camera frame (10 Hz) is saved with its label, and the observation's noisy, drifting odometry of each
frame is kept for the tracker. The figures asserted: for gates fully in view within 20 m,
precision >= 0.97 and recall >= 0.95; median ground-position error <= 0.25 m within 15 m; noise
(sigma 8/255), exposure +-30 % and a 3 px blur cost at most 0.05 of F1; along each run every gate is
confirmed at least 8 m before the robot reaches it, with no id switch and no false confirmed track.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from autoski.autonomy import Autonomy
from autoski.cli import main
from autoski.config import Config, replace_path
from autoski.frames import record_frames
from autoski.perceive import Evaluation, camera_of, evaluate, report
from autoski.runner import Driver, DriverInfo
from perception.augment import KINDS, augment
from perception.dataset import Dataset, Frame
from perception.detector import GateDetector
from perception.label_truth import camera_pose_s, obstacle_truths, skier_pose
from perception.messages import Pose2D, TrackList, TrackStatus
from perception.metrics import (
    ConfirmationStatus,
    MatchCriteria,
    associate_tracks,
    confirmation_distances,
    count_id_switches,
    score_obstacle_frame,
    summarize,
)
from perception.tracker import GateTracker
from sim.course import Course, GeneratorSpec, generate_course
from sim.messages import JointCommand, StepResult

SEEDS = (11, 12, 13, 14)
DISTRACTORS = 8


class _OdometryTap:
    """A driver wrapper that keeps the observation's odometry at every camera frame (keyed by its time)."""

    def __init__(self, inner: Driver) -> None:
        self.inner = inner
        self.odometry: dict[float, Pose2D] = {}

    def needs_camera(self, config: Config) -> bool:
        return self.inner.needs_camera(config)

    def reset(self, course: Course, config: Config, seed: int) -> None:
        self.inner.reset(course, config, seed)

    def act(self, result: StepResult) -> tuple[JointCommand, DriverInfo]:
        frame, odo = result.observation.frame, result.observation.odometry
        if frame is not None:
            self.odometry[frame.t_s] = Pose2D(odo.x_m, odo.y_m, odo.heading_rad)
        return self.inner.act(result)

    def summary(self) -> dict[str, Any]:
        return self.inner.summary()


@dataclass(frozen=True)
class Recording:
    root: Path
    course: Course
    odometry: dict[float, Pose2D]
    status: str


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> list[Recording]:
    config = replace_path(Config(), "perception.mode", "oracle")
    config = replace_path(config, "sim.distractors", DISTRACTORS)
    out = []
    for seed in SEEDS:
        course = generate_course(seed, GeneratorSpec(gates=5, obstacles=3))
        root = tmp_path_factory.mktemp(f"frames{seed}")
        tap = _OdometryTap(Autonomy())
        summary = record_frames(course, config, seed, root, tap, every=1, augment_kinds=(), coco=False,
                                progress=False)
        out.append(Recording(root, course, tap.odometry, str(summary["status"])))
    return out


def _detector(ds: Dataset) -> GateDetector:
    pc = Config().perception
    return GateDetector(camera_of(ds), pc.gate, pc.detector)


@pytest.fixture(scope="module")
def clean(recordings: list[Recording]) -> list[Evaluation]:
    out = []
    for rec in recordings:
        ds = Dataset(rec.root)
        out.append(evaluate(ds, _detector(ds), keep_detections=True))
    return out


@pytest.fixture(scope="module")
def degraded(recordings: list[Recording]) -> list[Evaluation]:
    rng = np.random.default_rng(8)

    def degrade(fr: Frame) -> np.ndarray:
        return augment(fr.image, KINDS, rng)

    out = []
    for rec in recordings:
        ds = Dataset(rec.root)
        out.append(evaluate(ds, _detector(ds), transform=degrade))
    return out


def _merged(evs: list[Evaluation]) -> Evaluation:
    m = Evaluation()
    for ev in evs:
        m.gate_scores += ev.gate_scores
        m.binned_scores += ev.binned_scores
        m.obstacle_scores += ev.obstacle_scores
        m.problems += ev.problems
        m.frames += ev.frames
        m.detect_s += ev.detect_s
        m.frame_s += ev.frame_s
    return m


def test_recorded_runs_finished_and_saw_every_gate(recordings: list[Recording], clean: list[Evaluation]) -> None:
    for rec, ev in zip(recordings, clean, strict=True):
        assert rec.status == "finished", rec.root
        assert ev.problems == []
        assert ev.frames == len(rec.odometry) > 100
        seen = {m.gate_id for s in ev.gate_scores for m in s.matches if m.outcome.value == "true_positive"}
        assert seen == set(range(len(rec.course.gates)))


def test_gates_fully_in_view_within_20_m_are_found(clean: list[Evaluation]) -> None:
    s = summarize(_merged(clean).gate_scores)
    print(s)
    assert s.true_positives > 400
    assert s.precision >= 0.97
    assert s.recall >= 0.95


def test_ground_position_error_within_15_m(clean: list[Evaluation]) -> None:
    s = summarize(_merged(clean).gate_scores, 15.0)
    print(s)
    assert s.median_pole_error_m <= 0.25
    assert s.median_center_error_m <= 0.25
    assert s.median_abs_range_error_m <= 0.25


def test_noise_exposure_blur_cost_little_f1(clean: list[Evaluation], degraded: list[Evaluation]) -> None:
    a, b = summarize(_merged(clean).gate_scores), summarize(_merged(degraded).gate_scores)
    print(a, b, sep="\n")
    assert b.f1 >= a.f1 - 0.05
    assert b.precision >= 0.95
    assert summarize(_merged(degraded).gate_scores, 15.0).median_pole_error_m <= 0.3


def test_report_bins_by_range(recordings: list[Recording], clean: list[Evaluation]) -> None:
    rep = report(_merged(clean), recordings[0].root, 20.0, None)
    json.dumps(rep, allow_nan=False)
    bins = {tuple(b["range_m"]): b for b in rep["range_bins"]}
    assert list(bins) == [(0.0, 5.0), (5.0, 10.0), (10.0, 15.0), (15.0, 20.0), (20.0, 30.0)]
    for lo in (5.0, 10.0, 15.0):
        assert bins[(lo, lo + 5.0)]["true_positives"] > 50
    # position errors grow with range
    errs = [bins[(lo, lo + 5.0)]["median_position_error_m"] for lo in (5.0, 10.0, 15.0)]
    assert errs == sorted(errs)
    assert rep["frames_per_s"] > 0 and rep["passed"] is True


def _tracker_run(rec: Recording, ev: Evaluation) -> tuple[list[tuple[Pose2D, TrackList]], list[Pose2D],
                                                         list[dict[int, tuple[float, float]]]]:
    """The frames' detections -> GateTracker with the observation's odometry. Returns the true skier pose with
    each track list, the odometry poses, and the true gates where the odometry believes them (the frame the
    tracks live in)."""
    ds = Dataset(rec.root)
    pc = Config().perception
    tracker = GateTracker(camera_of(ds), pc.gate, pc.tracker)
    gates = [(g.x_m, g.y_m) for g in rec.course.gates]
    history, odometry, gates_odo = [], [], []
    for fr, det in zip(ds.frames(), ev.detections, strict=True):
        assert det.t_s == fr.label.t_s
        odo = rec.odometry[fr.label.t_s]
        skier = skier_pose(fr.label)
        history.append((skier, tracker.update(det, odo)))
        odometry.append(odo)
        gates_odo.append({i: odo.to_world(skier.to_skier(g)) for i, g in enumerate(gates)})
    return history, odometry, gates_odo


def test_tracker_along_closed_loop_runs(recordings: list[Recording], clean: list[Evaluation]) -> None:
    """Every gate confirmed at least 8 m before the robot reaches it, no id switches, no false confirmed tracks
    (vision: the recorded frames -> detector -> tracker with the observation's noisy, drifting odometry)."""
    for rec, ev in zip(recordings, clean, strict=True):
        history, odometry, gates_odo = _tracker_run(rec, ev)
        # confirmation: the odometry pose with its track list against the course's gates (the odometry's drift,
        # a few decimetres over a run, stays well inside the 2 m association)
        gates_w = {i: (g.x_m, g.y_m) for i, g in enumerate(rec.course.gates)}
        conf = confirmation_distances(zip(odometry, (tl for _, tl in history), strict=True), gates_w, 2.0)
        print(rec.root.name, {c.gate_id: round(c.distance_m, 1) for c in conf})
        assert all(c.status is ConfirmationStatus.CONFIRMED for c in conf)
        assert min(c.distance_m for c in conf) >= 8.0
        # identities: each frame's confirmed tracks against the true gates in the odometry's frame
        assocs = []
        false_tracks: set[int] = set()
        for (_, tl), gates in zip(history, gates_odo, strict=True):
            confirmed = [t for t in tl.tracks if t.status is TrackStatus.CONFIRMED]
            a = associate_tracks(confirmed, gates, 2.0)
            assocs.append(a)
            false_tracks |= {t.track_id for t in confirmed} - set(a.values())
        assert count_id_switches(assocs) == 0
        assert false_tracks == set()


def test_obstacles_on_real_frames(recordings: list[Recording]) -> None:
    """Rocks (dark grey-brown domes) and trees (dark green cones) in view within 15 m (ranges from their apparent
    size and from the foot on the local snow plane; the snow's relief limits both)."""
    crit = MatchCriteria(max_range_m=15.0, relative_distance=0.1)
    tp = fp = fn = 0
    errs: list[float] = []
    for rec in recordings:
        ds = Dataset(rec.root)
        det = _detector(ds)
        for fr in ds.frames():
            r = score_obstacle_frame(det.detect(fr.image, camera_pose_s(fr.label), fr.label.t_s).obstacles,
                                     obstacle_truths(fr.label, det.camera), crit)
            tp, fp, fn = tp + r.true_positives, fp + r.false_positives, fn + r.false_negatives
            errs.extend(r.center_errors_m)
    print(tp, fp, fn, np.median(errs))
    assert tp > 150
    assert tp / (tp + fp) >= 0.7
    assert tp / (tp + fn) >= 0.8
    assert float(np.median(errs)) <= 0.5


# ---------------------------------------------------------------------------------------------------------------
# the command


def _damaged_copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    png = dst / "frames" / "000002.png"
    png.write_bytes(png.read_bytes()[:300])  # truncated
    (dst / "frames" / "000003.png").write_bytes(b"\x89PNG but not really")  # corrupt
    (dst / "frames" / "000004.png").unlink()  # missing
    cv2.imwrite(str(dst / "frames" / "000005.png"), np.zeros((12, 16, 3), np.uint8))  # wrong size
    (dst / "labels" / "000006.json").write_text('{"t_s": 0.6, "gates": [', encoding="utf-8")  # broken label
    lab = json.loads((dst / "labels" / "000007.json").read_text(encoding="utf-8"))
    lab["camera_s"]["quaternion_xyzw"] = [0.0, 0.0, 0.0, 0.0]  # parses, but is no rotation
    (dst / "labels" / "000007.json").write_text(json.dumps(lab), encoding="utf-8")
    return dst


def test_perceive_reports_and_skips_bad_files(recordings: list[Recording], tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    root = _damaged_copy(recordings[0].root, tmp_path / "damaged")
    out = tmp_path / "report.json"
    assert main(["perceive", str(root), "--report", str(out), "--min-f1", "0.9"]) == 0
    captured = capsys.readouterr()
    rep = json.loads(out.read_text(encoding="utf-8"))
    total = len(recordings[0].odometry)
    assert rep["frames_failed"] == 6 and rep["frames"] == total - 6
    reasons = {p["index"]: (Path(p["path"]).name, p["reason"]) for p in rep["problems"]}
    assert sorted(reasons) == [2, 3, 4, 5, 6, 7]
    assert reasons[2] == ("000002.png", "corrupt or truncated image")
    assert reasons[3] == ("000003.png", "corrupt or truncated image")
    assert reasons[4] == ("000004.png", "missing frame")
    assert reasons[5][0] == "000005.png" and "wrong size" in reasons[5][1]
    assert reasons[6][0] == "000006.json" and "unreadable label" in reasons[6][1]
    assert reasons[7][0] == "000007.json" and "quaternion" in reasons[7][1]
    for name, _ in reasons.values():
        assert name in captured.err  # each skipped file is named on stderr too
    for key in ("precision", "recall", "f1", "median_range_error_m", "median_position_error_m", "frames_per_s"):
        assert isinstance(rep[key], float), key
    assert rep["f1"] >= 0.9 and rep["passed"] is True
    assert "F1" in captured.out and str(out) in captured.out
    # an existing report is not overwritten without --force
    with pytest.raises(SystemExit) as exc:
        main(["perceive", str(root), "--report", str(out)])
    assert exc.value.code == 2


def test_perceive_not_a_dataset_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "frames").mkdir()
    with pytest.raises(SystemExit) as exc:
        main(["perceive", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "manifest.json" in err
    with pytest.raises(SystemExit) as exc:
        main(["perceive", str(tmp_path / "nowhere")])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    with pytest.raises(SystemExit) as exc:
        main(["perceive", str(tmp_path), "--min-f1", "nan"])
    assert exc.value.code == 2


def test_perceive_below_min_f1_exits_1(recordings: list[Recording], tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """A copy of a recording with the frames that show gates blacked out: those gates are missed, F1 < 1."""
    root = tmp_path / "copy"
    shutil.copytree(recordings[1].root, root)
    blacked = 0
    for label in sorted((root / "labels").glob("*.json")):
        if json.loads(label.read_text(encoding="utf-8"))["gates"] and blacked < 5:
            png = root / "frames" / f"{label.stem}.png"
            cv2.imwrite(str(png), np.zeros_like(cv2.imread(str(png))))
            blacked += 1
    assert blacked == 5
    out = tmp_path / "r.json"
    assert main(["perceive", str(root), "--report", str(out), "--min-f1", "1.0"]) == 1
    rep = json.loads(out.read_text(encoding="utf-8"))
    assert rep["passed"] is False and rep["min_f1"] == 1.0
    assert "below --min-f1" in capsys.readouterr().err
    assert math.isfinite(rep["f1"]) and rep["f1"] < 1.0
