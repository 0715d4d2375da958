"""The acceptance sweep of the conditions: perception on saved frames and the closed loop with vision, per preset of
``sim.conditions.PRESETS``.

Seeds, chosen before any measurement and never used for tuning (tuning used saved frames of courses 210-213 and
closed loops on easy courses 400-404):

- saved frames: the courses of seeds 200-202 (``autoski frames record``, the open-loop straight run, every 2nd
  camera frame), scored by ``autoski perceive``: gate precision and recall within 20 m, COCO AP50 (pycocotools);
- closed loop: 20 easy-tier courses, seeds 300-319 (8 gates, ``seed % 3`` obstacles), skied with vision in the
  loop: the gates passed, collisions, falls.

Targets (the conditions issue): per preset, precision >= 0.95 and recall >= 0.90 within 20 m, COCO AP50 >= 0.85 on
clean frames; >= 97 % of the gates, 0 collisions and 0 falls in the closed loop, >= 95 % for ``combined``.
Prints one JSON object; ``--markdown FILE`` writes the summary table of docs/conditions.md. ``--workers`` processes
share the work. About 40 minutes on 2 cores for the whole sweep.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from autoski.config import Config, replace_path
from sim.conditions import PRESETS

FRAME_SEEDS = range(200, 203)
LOOP_SEEDS = range(300, 320)


def _config(preset: str, mode: str = "vision") -> Config:
    return replace_path(replace_path(Config(), "perception.mode", mode), "sim.conditions.preset", preset)


def _frames(args: tuple[str, int, str]) -> dict[str, Any]:
    """Record one course's frames under ``preset`` and score the detector on them."""
    from autoski.frames import record_frames
    from autoski.openloop import ConstantEdging
    from autoski.perceive import camera_of, coco_block, evaluate
    from perception.dataset import Dataset
    from perception.detector import GateDetector
    from perception.metrics import summarize
    from sim.course import generate_course

    preset, seed, root = args
    out = Path(root) / f"{preset}-{seed}"
    config = _config(preset)
    record_frames(generate_course(seed), config, 0, out, ConstantEdging(0.0), every=2, augment_kinds=(), coco=False,
                  progress=False)
    ds = Dataset(out)
    det = GateDetector(camera_of(ds), config.perception.gate, config.perception.detector)
    ev = evaluate(ds, det)
    s = summarize(ev.gate_scores)
    coco = coco_block(ev)
    cats = coco.get("categories", {})
    panels = [cats[c]["ap50"] for c in ("red_panel", "blue_panel") if cats.get(c, {}).get("ap50") is not None]
    return {"preset": preset, "seed": seed, "frames": ev.frames, "tp": s.true_positives, "fp": s.false_positives,
            "fn": s.false_negatives, "ap50": coco.get("ap50"), "ap": coco.get("ap"),
            "ap50_panels": sum(panels) / len(panels) if panels else None,
            "ap50_claimed": coco.get("claimed", {}).get("ap50")}


def _loop(args: tuple[str, int]) -> dict[str, Any]:
    from autoski.course_tiers import generate
    from autoski.episode import run_autonomy

    preset, seed = args
    course = generate(seed, "easy", gates=8, obstacles=seed % 3, config=Config())
    result, _ = run_autonomy(course, _config(preset), 0)
    m = result.metrics
    return {"preset": preset, "seed": seed, "gates_total": m["gates_total"], "gates_passed": m["gates_passed"],
            "gates_missed": m["gates_missed"], "collisions": m["obstacle_collisions"], "fell": m["fell"],
            "status": m["status"], "track_error_median_m": m["perception"].get("track_position_error_median_m"),
            "real_time_factor": m["real_time_factor"]}


def summary(frames: list[dict[str, Any]], loops: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    cells: dict[str, dict[str, Any]] = {}
    for preset in PRESETS:
        fr = [r for r in frames if r["preset"] == preset]
        lo = [r for r in loops if r["preset"] == preset]
        cell: dict[str, Any] = {}
        if fr:
            tp, fp, fn = (sum(r[k] for r in fr) for k in ("tp", "fp", "fn"))
            cell.update(frames=sum(r["frames"] for r in fr), precision=round(tp / max(tp + fp, 1), 3),
                        recall=round(tp / max(tp + fn, 1), 3))
            for key in ("ap50", "ap50_panels", "ap50_claimed"):  # means over the courses
                values = [r[key] for r in fr if r[key] is not None]
                cell[key] = round(sum(values) / len(values), 3) if values else None
        if lo:
            total = sum(r["gates_total"] for r in lo)
            passed = sum(r["gates_passed"] for r in lo)
            cell.update(courses=len(lo), gates=f"{passed}/{total}", gate_rate=round(passed / total, 4),
                        collisions=sum(r["collisions"] for r in lo), falls=sum(bool(r["fell"]) for r in lo),
                        misses=[(r["seed"], r["gates_missed"]) for r in lo if r["gates_missed"]])
        if cell:
            cells[preset] = cell
    return cells


def markdown(cells: dict[str, dict[str, Any]]) -> str:
    lines = ["| conditions | precision / recall within 20 m | COCO AP50 (panels only) | closed loop: gates "
             "| collisions | falls |", "|---|---|---|---|---|---|"]
    for preset, c in cells.items():
        pr = f"{c['precision']:.3f} / {c['recall']:.3f}" if "precision" in c else "-"
        ap = f"{c['ap50']:.3f} ({c['ap50_panels']:.3f})" if c.get("ap50") is not None and c.get("ap50_panels") \
            is not None else "-"
        loop = f"{c['gates']} ({100 * c['gate_rate']:.1f} %)" if "gates" in c else "-"
        lines.append(f"| {preset} | {pr} | {ap} | {loop} | {c.get('collisions', '-')} | {c.get('falls', '-')} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--presets", default=",".join(PRESETS), metavar="LIST")
    parser.add_argument("--part", choices=("frames", "loop", "both"), default="both")
    parser.add_argument("--limit", type=int, default=0, metavar="N", help="the first N seeds of each list only")
    parser.add_argument("--workers", type=int, default=2, metavar="K")
    parser.add_argument("--markdown", metavar="FILE")
    args = parser.parse_args(argv)
    presets = args.presets.split(",")
    for p in presets:
        if p not in PRESETS:
            print(f"--presets: {p!r} is not one of {'|'.join(PRESETS)}", file=sys.stderr)
            return 2
    if args.limit < 0 or args.workers < 1:
        print("--limit must be >= 0 and --workers >= 1", file=sys.stderr)
        return 2
    frame_seeds = list(FRAME_SEEDS)[:args.limit or None]
    loop_seeds = list(LOOP_SEEDS)[:args.limit or None]
    t0 = time.perf_counter()
    frames: list[dict[str, Any]] = []
    loops: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="autoski-conditions-") as root, \
            multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        if args.part in ("frames", "both"):
            jobs = [(p, s, root) for p in presets for s in frame_seeds]
            frames = list(tqdm(pool.imap(_frames, jobs), total=len(jobs), desc="frames", file=sys.stderr))
        if args.part in ("loop", "both"):
            loop_jobs = [(p, s) for p in presets for s in loop_seeds]
            loops = list(tqdm(pool.imap(_loop, loop_jobs), total=len(loop_jobs), desc="closed loop", file=sys.stderr))
    cells = summary(frames, loops)
    print(json.dumps({"benchmark": "conditions", "wall_time_s": round(time.perf_counter() - t0, 1), "cells": cells,
                      "frames": frames, "loops": loops}, indent=1))
    if args.markdown:
        Path(args.markdown).write_text(markdown(cells), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
