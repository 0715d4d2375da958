"""``autoski perceive DIR``: the gate detector alone over a saved-frames dataset (DESIGN.md section 6).

Every good frame goes through ``perception.detector.GateDetector`` with the camera pose of its label (in S,
with gravity's up); the label becomes the truth (``perception.label_truth``: gates in S through the label's true
skier pose, *fully in view* when both pole bases and both panels lie inside the image, in front of the
camera). Detections are matched one-to-one per frame (``perception.metrics``). The report (JSON) has the
headline figures for gates fully in view within ``--max-range`` (default 20 m): precision, recall, F1, the
median range error (detected minus true centre range, absolute) and the median ground-position error of the
detected poles, the detector's frames per second (one OpenCV thread, decoding excluded), and the same per
range bin; obstacles (rocks, trees) are scored too. Beside them, the standard COCO detection figures by
pycocotools' ``COCOeval`` (``perception.coco``): AP (IoU 0.50:0.95), AP50, AP75 and AR (100 detections per
image), overall and per category (red and blue panels, rocks, trees), of the detector's boxes against the label's
boxes, built in memory from the labels whether or not the dataset was recorded with ``--coco``, over the
detector's own range (``perception.detector.max_range_m``: farther objects are ``iscrowd``, neither a miss nor a
false positive); the detector's boxes are those of every panel it accepted (``Detections.panels``) and of its
obstacles. Beside them, ``coco.claimed``: the same figures on what the detector claims to find
(``perception.coco.DetectorClaims``: boxes smaller than its smallest blob and panels cut at the top or bottom of the
image are ``iscrowd`` too); the headline is the figure without that rule. ``--coco-results FILE`` writes the
detections in the COCO results format (image ids are frame indices, as in the ``coco.json`` of ``frames record
--coco``). A corrupt, truncated, missing or wrong-size frame, or a
broken label, is reported with its file and reason and skipped (on stderr one line each, or one summary line
with the count and the first few names when there are many; the report lists them all); a manifest whose frame
count does not match the files on disk is clamped with one line (``perception.dataset``). A directory that is
not a dataset, a manifest out of range (e.g. a non-finite focal length) and a flag out of range are bad input
(one line naming the file or flag, the key and the allowed range, exit 2). The report and the results file are
written atomically and an existing one is kept unless ``--force``. Exit 1 when F1 is below ``--min-f1``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from autoski.config import Config, ConfigError, check_output_file, load_config, write_text_atomic
from perception.camera import PinholeCamera
from perception.coco import (
    CLAIMS_RULE,
    RANGE_RULE,
    CocoFigures,
    CocoMetrics,
    DetectorClaims,
    coco_annotations,
    coco_evaluate,
    coco_ground_truth,
    coco_image,
    coco_results,
)
from perception.dataset import Dataset, Frame, FrameProblem
from perception.detector import GateDetector
from perception.label_truth import camera_pose_s, gate_truths, obstacle_truths
from perception.messages import Detections
from perception.metrics import (
    DetectionSummary,
    FrameScore,
    MatchCriteria,
    ObstacleFrameScore,
    score_gate_frame,
    score_obstacle_frame,
    summarize,
)

REPORT_FORMAT = "autoski-perceive-report"
REPORT_VERSION = 1
RANGE_BINS_M: tuple[tuple[float, float], ...] = ((0.0, 5.0), (5.0, 10.0), (10.0, 15.0), (15.0, 20.0), (20.0, 30.0))
ERROR_MAX_RANGE_M = 15.0  # the errors are also given within this range (the issue's "within 15 m")
MIN_F1_RANGE = (0.0, 1.0)  # F1 lies in [0, 1]
MAX_RANGE_M = (1.0, RANGE_BINS_M[-1][1])  # --max-range: the headline range lies within the binned ranges
PROBLEM_LINES = 10  # more skipped frames than this: one summary line on stderr (all of them in the report)
SHOWN_PROBLEMS = 3

Transform = Callable[[Frame], NDArray[np.uint8]]


def camera_of(ds: Dataset) -> PinholeCamera:
    """The intrinsics the frames were rendered with (the manifest's)."""
    m = ds.manifest
    return PinholeCamera(m.width_px, m.height_px, m.fx_px, m.fy_px, m.cx_px, m.cy_px)


@dataclass
class Evaluation:
    """Per-frame scores and timings of one pass over a dataset."""

    gate_scores: list[FrameScore] = field(default_factory=list)  # headline criteria (``max_range_m``)
    binned_scores: list[FrameScore] = field(default_factory=list)  # every truth up to the last bin's edge
    obstacle_scores: list[ObstacleFrameScore] = field(default_factory=list)
    problems: list[FrameProblem] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)  # about the dataset as a whole (``Dataset.warnings``)
    detect_s: float = 0.0
    frames: int = 0
    detections: list[Detections] = field(default_factory=list)
    frame_s: list[float] = field(default_factory=list)  # each frame's detection time
    # COCO (``perception.coco``): the evaluated frames, their labels' boxes (range rule at ``coco_max_range_m``, the
    # detector's range) and the detector's boxes
    coco_max_range_m: float = math.inf
    coco_images: list[dict[str, Any]] = field(default_factory=list)
    coco_annotations: list[dict[str, Any]] = field(default_factory=list)
    coco_results: list[dict[str, Any]] = field(default_factory=list)
    # the same boxes and ids, with what the detector does not claim to find also iscrowd (``coco_claims``)
    coco_claims: DetectorClaims | None = None
    coco_claimed_annotations: list[dict[str, Any]] = field(default_factory=list)

    def coco_ground_truth(self) -> dict[str, Any]:
        return coco_ground_truth(self.coco_images, self.coco_annotations, self.coco_max_range_m)

    def coco_claimed_ground_truth(self) -> dict[str, Any]:
        return coco_ground_truth(self.coco_images, self.coco_claimed_annotations, self.coco_max_range_m,
                                 self.coco_claims)

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.detect_s if self.detect_s > 0.0 else math.nan


def evaluate(ds: Dataset, detector: GateDetector, *, max_range_m: float = 20.0,
             transform: Transform | None = None, keep_detections: bool = False,
             progress: bool = False) -> Evaluation:
    """Run ``detector`` over the good frames of ``ds`` (each through ``transform`` first, e.g. a degradation)
    and score them; bad frames land in ``problems`` with their reasons."""
    camera = detector.camera
    crit = MatchCriteria(max_range_m=max_range_m)
    crit_bins = MatchCriteria(max_range_m=RANGE_BINS_M[-1][1])
    crit_obstacles = MatchCriteria(max_range_m=max_range_m, relative_distance=0.1)
    out = Evaluation(coco_max_range_m=detector.cfg.max_range_m,
                     coco_claims=DetectorClaims.of(detector.cfg, camera.height_px))
    frames: Iterable[Frame] = ds.frames()
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, total=len(ds.indices()), unit="frame", desc="perceive", leave=False)
    for fr in frames:
        try:
            pose = camera_pose_s(fr.label)
            truths = gate_truths(fr.label, camera)
            obstacles = obstacle_truths(fr.label, camera)
        except ValueError as exc:  # e.g. a zero quaternion: the label parses but is not a camera pose
            out.problems.append(FrameProblem(fr.index, str(ds.root / "labels" / f"{fr.index:06d}.json"),
                                             f"broken label: {exc}"))
            continue
        image = transform(fr) if transform is not None else fr.image
        t0 = time.perf_counter()
        try:
            det = detector.detect(image, pose, fr.label.t_s)
        except ValueError as exc:
            out.problems.append(FrameProblem(fr.index, str(ds.root / "frames" / f"{fr.index:06d}.png"), str(exc)))
            continue
        dt = time.perf_counter() - t0
        out.detect_s += dt
        out.frame_s.append(dt)
        out.frames += 1
        out.gate_scores.append(score_gate_frame(det.gates, truths, crit))
        out.binned_scores.append(score_gate_frame(det.gates, truths, crit_bins))
        out.obstacle_scores.append(score_obstacle_frame(det.obstacles, obstacles, crit_obstacles))
        out.coco_images.append(coco_image(fr.index, camera.width_px, camera.height_px))
        next_id = len(out.coco_annotations) + 1
        out.coco_annotations.extend(coco_annotations(fr.label, fr.index, next_id, out.coco_max_range_m))
        out.coco_claimed_annotations.extend(coco_annotations(fr.label, fr.index, next_id, out.coco_max_range_m,
                                                             out.coco_claims))
        out.coco_results.extend(coco_results(det, fr.index))
        if keep_detections:
            out.detections.append(det)
    out.problems = sorted([*ds.problems, *out.problems], key=lambda p: p.index)
    out.warnings = list(ds.warnings)
    return out


def _num(x: float, digits: int = 4) -> float | None:
    return round(float(x), digits) if math.isfinite(x) else None


def _summary_dict(s: DetectionSummary, empty: bool) -> dict[str, Any]:
    return {
        "true_positives": s.true_positives, "false_positives": s.false_positives,
        "false_negatives": s.false_negatives,
        "precision": None if empty else _num(s.precision), "recall": None if empty else _num(s.recall),
        "f1": None if empty else _num(s.f1),
        "median_range_error_m": _num(s.median_abs_range_error_m),
        "median_position_error_m": _num(s.median_pole_error_m),
        "median_center_error_m": _num(s.median_center_error_m),
        "p90_position_error_m": _num(s.p90_pole_error_m),
    }


def _coco_dict(f: CocoFigures) -> dict[str, Any]:
    return {"ap": _opt(f.ap), "ap50": _opt(f.ap50), "ap75": _opt(f.ap75), "ar100": _opt(f.ar100),
            "annotations": f.annotations, "ignored": f.ignored, "detections": f.detections}


def _opt(x: float | None) -> float | None:
    return None if x is None else _num(x)


def _coco_figures(m: CocoMetrics) -> dict[str, Any]:
    return {**_coco_dict(m.overall), "categories": {name: _coco_dict(f) for name, f in m.categories.items()}}


def coco_block(ev: Evaluation) -> dict[str, Any]:
    """The report's ``coco`` block: COCOeval over the evaluated frames (``perception.coco``) under the range rule
    (the headline), and in ``claimed`` on what the detector claims to find."""
    out = {"evaluator": "pycocotools COCOeval, bbox, area all",
           "max_range_m": ev.coco_max_range_m if math.isfinite(ev.coco_max_range_m) else None,
           "range_rule": RANGE_RULE, "images": len(ev.coco_images),
           **_coco_figures(coco_evaluate(ev.coco_ground_truth(), ev.coco_results))}
    if ev.coco_claims is not None:
        claimed = coco_evaluate(ev.coco_claimed_ground_truth(), ev.coco_results)
        out["claimed"] = {"claims_rule": CLAIMS_RULE, **_coco_figures(claimed)}
    return out


def report(ev: Evaluation, root: Path, max_range_m: float, min_f1: float | None) -> dict[str, Any]:
    """The JSON report of an evaluation (NaN-free: undefined figures are null)."""
    head = summarize(ev.gate_scores)
    near = summarize(ev.gate_scores, ERROR_MAX_RANGE_M)
    empty = head.true_positives + head.false_positives + head.false_negatives == 0
    bins = []
    for lo, hi in RANGE_BINS_M:
        s = summarize(ev.binned_scores, math.inf, (lo, hi))
        bins.append({"range_m": [lo, hi],
                     **_summary_dict(s, s.true_positives + s.false_positives + s.false_negatives == 0)})
    tp = sum(o.true_positives for o in ev.obstacle_scores)
    fp = sum(o.false_positives for o in ev.obstacle_scores)
    fn = sum(o.false_negatives for o in ev.obstacle_scores)
    errs = [e for o in ev.obstacle_scores for e in o.center_errors_m]
    out: dict[str, Any] = {
        "format": REPORT_FORMAT, "version": REPORT_VERSION, "dataset": str(root),
        "frames": ev.frames, "frames_failed": len(ev.problems), "warnings": list(ev.warnings),
        "problems": [{"index": p.index, "path": p.path, "reason": p.reason} for p in ev.problems],
        "criteria": {"max_range_m": max_range_m, "fully_in_view": True,
                     "match_distance_m": "max(1.0, 0.15 * true range), same colour, one-to-one"},
        **_summary_dict(head, empty),
        f"within_{ERROR_MAX_RANGE_M:g}_m": {k: v for k, v in _summary_dict(near, empty).items() if "error" in k},
        "frames_per_s": _num(ev.frames_per_s, 1),
        "ms_per_frame": _num(1000.0 * ev.detect_s / ev.frames, 4) if ev.frames else None,
        "median_ms_per_frame": _num(1000.0 * float(np.median(ev.frame_s)), 4) if ev.frame_s else None,
        "range_bins": bins,
        "obstacles": {"true_positives": tp, "false_positives": fp, "false_negatives": fn,
                      "precision": _num(tp / (tp + fp)) if tp + fp else None,
                      "recall": _num(tp / (tp + fn)) if tp + fn else None,
                      "median_position_error_m": _num(float(np.median(errs))) if errs else None},
        "coco": coco_block(ev),
        "min_f1": min_f1,
    }
    out["passed"] = min_f1 is None or (out["f1"] is not None and out["f1"] >= min_f1)
    return out


def _fmt(x: Any, spec: str = ".3f") -> str:
    return "-" if x is None else format(x, spec)


def summary_lines(rep: dict[str, Any]) -> Iterator[str]:
    yield (f"{rep['frames']} frames evaluated, {rep['frames_failed']} skipped; detector "
           f"{_fmt(rep['frames_per_s'], '.0f')} frames/s, one thread ({_fmt(rep['ms_per_frame'])} ms/frame mean, "
           f"{_fmt(rep['median_ms_per_frame'])} median)")
    yield (f"  gates fully in view within {rep['criteria']['max_range_m']:g} m: precision {_fmt(rep['precision'])}  "
           f"recall {_fmt(rep['recall'])}  F1 {_fmt(rep['f1'])}  ({rep['true_positives']} TP, "
           f"{rep['false_positives']} FP, {rep['false_negatives']} FN)")
    near = rep[f"within_{ERROR_MAX_RANGE_M:g}_m"]
    yield (f"  median range error {_fmt(rep['median_range_error_m'])} m, position error "
           f"{_fmt(rep['median_position_error_m'])} m (within {ERROR_MAX_RANGE_M:g} m: "
           f"{_fmt(near['median_range_error_m'])} m, {_fmt(near['median_position_error_m'])} m)")
    yield "  range [m]   precision  recall  F1     range err [m]  position err [m]"
    for b in rep["range_bins"]:
        lo, hi = b["range_m"]
        yield (f"  {lo:>4g}-{hi:<5g}  {_fmt(b['precision']):>9}  {_fmt(b['recall']):>6}  {_fmt(b['f1']):>5}  "
               f"{_fmt(b['median_range_error_m']):>13}  {_fmt(b['median_position_error_m']):>16}")
    o = rep["obstacles"]
    if o["true_positives"] + o["false_positives"] + o["false_negatives"]:
        yield (f"  obstacles: precision {_fmt(o['precision'])}  recall {_fmt(o['recall'])}  median position "
               f"error {_fmt(o['median_position_error_m'])} m")
    c = rep["coco"]
    yield (f"  COCO boxes within {_fmt(c['max_range_m'], 'g')} m (pycocotools): AP {_fmt(c['ap'])}  "
           f"AP50 {_fmt(c['ap50'])}  AP75 {_fmt(c['ap75'])}  AR100 {_fmt(c['ar100'])}  ({c['annotations']} boxes, "
           f"{c['ignored']} farther ignored, {c['detections']} detections)")
    yield from _category_line(c)
    k = c.get("claimed")
    if k is not None:
        yield (f"  COCO on what the detector claims (boxes below its smallest blob, panels cut at the top or bottom "
               f"also ignored): AP {_fmt(k['ap'])}  AP50 {_fmt(k['ap50'])}  AP75 {_fmt(k['ap75'])}  AR100 "
               f"{_fmt(k['ar100'])}  ({k['annotations']} boxes, {k['ignored']} ignored)")
        yield from _category_line(k)


def _category_line(c: dict[str, Any]) -> Iterator[str]:
    cats = [f"{name} {_fmt(f['ap'], '.2f')}/{_fmt(f['ap50'], '.2f')}/{_fmt(f['ar100'], '.2f')}"
            for name, f in c["categories"].items() if f["annotations"] or f["detections"]]
    if cats:
        yield "    AP/AP50/AR100 by category: " + "  ".join(cats)


def _check_flag(flag: str, value: float, lo: float, hi: float, unit: str = "") -> None:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(flag, flag, f"{value:g} is outside the allowed range [{lo:g}, {hi:g}]{unit}")


def _short(path: str, root: Path) -> str:
    p = Path(path)
    return str(p.relative_to(root)) if p.is_relative_to(root) else path


def problem_lines(problems: list[FrameProblem], root: Path, report_path: Path) -> Iterator[str]:
    """The stderr warnings of the skipped frames: one line each, or one summary line when there are many."""
    if len(problems) <= PROBLEM_LINES:
        for p in problems:
            yield f"autoski: warning: skipped {p.path}: {p.reason}"
        return
    first = "; ".join(f"{_short(p.path, root)}: {p.reason}" for p in problems[:SHOWN_PROBLEMS])
    yield (f"autoski: warning: skipped {len(problems)} frames in {root} (first {first}; ...); "
           f"all are listed in {report_path}")


def _output_path(out: Path, flag: str, root: Path, force: bool) -> Path:
    """``out`` checked as a file to write: not a directory, not a file of the dataset, existing only with
    ``force``."""
    if out.is_dir():
        raise ConfigError(str(out), flag, "is a directory (give a file name)")
    if out.parent.exists() and not out.parent.is_dir():
        raise ConfigError(str(out), flag, "its parent is not a directory")
    try:
        where = out.resolve()
        own = {(root / "manifest.json").resolve(), (root / "coco.json").resolve()}
        folders = {(root / "frames").resolve(), (root / "labels").resolve()}
    except (OSError, RuntimeError):  # a symlink loop: the write below says so
        return out
    if where in own or where.parent in folders:
        raise ConfigError(str(out), flag, "is a file of the dataset itself (give another file name)")
    check_output_file(out, flag, force)
    return out


def _report_path(args: argparse.Namespace, root: Path) -> Path:
    return _output_path(Path(args.report) if args.report else root / "perceive_report.json", "--report", root,
                        args.force)


def _coco_results_path(args: argparse.Namespace, root: Path, report_path: Path) -> Path | None:
    if args.coco_results is None:
        return None
    out = _output_path(Path(args.coco_results), "--coco-results", root, args.force)
    try:
        same = out.resolve() == report_path.resolve()
    except (OSError, RuntimeError):
        same = False
    if same:
        raise ConfigError(str(out), "--coco-results", "is the --report file (give another file name)")
    return out


def cmd_perceive(args: argparse.Namespace) -> int:
    root = Path(args.dir)
    min_f1: float | None = args.min_f1
    if min_f1 is not None:
        _check_flag("--min-f1", min_f1, *MIN_F1_RANGE)
    _check_flag("--max-range", args.max_range, *MAX_RANGE_M, " m")
    ds = Dataset(root)  # ConfigError (one line, exit 2) when DIR is not a dataset or its manifest is out of range
    out = _report_path(args, root)
    results_out = _coco_results_path(args, root, out)
    config: Config = load_config(Path(args.config) if args.config else None)
    pc = config.perception
    detector = GateDetector(camera_of(ds), pc.gate, pc.detector)
    for line in ds.warnings:
        sys.stderr.write(f"autoski: warning: {line}\n")
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # the detector's figure is per core (DESIGN.md section 7)
    try:
        ev = evaluate(ds, detector, max_range_m=args.max_range, progress=sys.stderr.isatty())
    finally:
        cv2.setNumThreads(threads)
    rep = report(ev, root, args.max_range, min_f1)
    for line in problem_lines(ev.problems, root, out):
        sys.stderr.write(line + "\n")
    if results_out is not None:  # the COCO results format: a list of {image_id, category_id, bbox, score}
        results_out.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(results_out, json.dumps(ev.coco_results, allow_nan=False) + "\n")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, json.dumps(rep, indent=2, allow_nan=False) + "\n")  # OSError: one line, exit 74 (cli)
    print(f"perceive {root}")
    for line in summary_lines(rep):
        print(line)
    if results_out is not None:
        print(f"COCO results: {results_out}")
    print(f"report: {out}")
    if not rep["passed"]:
        sys.stderr.write(f"autoski: F1 {_fmt(rep['f1'])} is below --min-f1 {min_f1:g}\n")
        return 1
    return 0


def register(sub: Any, parser_class: type[argparse.ArgumentParser]) -> None:
    """Add ``perceive`` to the ``autoski`` subcommands."""
    p = sub.add_parser("perceive", help="evaluate the gate detector on a saved-frames dataset",
                       description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("dir", metavar="DIR", help="dataset directory (autoski frames record --out DIR)")
    p.add_argument("--report", metavar="FILE", help="JSON report (default DIR/perceive_report.json)")
    p.add_argument("--min-f1", type=float, metavar="X", help="exit 1 when the headline F1 is below X (X in [0, 1])")
    p.add_argument("--max-range", type=float, default=20.0, metavar="M",
                   help=f"headline figures for gates within M metres (default 20; M in [{MAX_RANGE_M[0]:g}, "
                        f"{MAX_RANGE_M[1]:g}])")
    p.add_argument("--config", metavar="FILE", help="config file (the perception section is used)")
    p.add_argument("--coco-results", metavar="FILE",
                   help="write the detections as COCO results (a JSON list of image_id, category_id, bbox, score; "
                        "image ids are frame indices, as in frames record --coco)")
    p.add_argument("--force", action="store_true", help="overwrite an existing report or --coco-results file")
    p.set_defaults(func=cmd_perceive)
