"""The acceptance sweep of speed-aware planning: every course tier skied by the full stack, scored against the
reference line, every miss with its cause.

Seeds, chosen before any measurement and never used for tuning (tuning used seeds 500-529 of the tiers and the
envelope's constant-slope courses of seeds 100-119):

- oracle perception: easy seeds 0-49, medium and hard seeds 1000-1049;
- vision: easy seeds 100-119, medium and hard seeds 1100-1119;
- each course has ``seed % 3`` obstacles and 8 gates (``autoski.course_tiers.generate``: medium and hard
  courses pass the reference-line filter); ``--snow NAME`` skis them all on that preset instead of the snow
  the course names (the issue's "ice on easy courses").

Per tier and perception: the gates the stack passed of those the reference passes (a gate the reference cannot
pass does not count against the stack), collisions, falls, the top speeds, and each miss the reference could
make (``misses_vs_reference`` of metrics.json): course, gate, the stack's crossing and speed at the gate against
the reference's crossing, margin and speed there.
Prints one JSON object; ``--markdown FILE`` writes the summary table of docs/benchmarks.md. ``--workers``
processes share the episodes. About 15 minutes on 2 cores for the default sweep.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from autoski.config import Config, replace_path
from autoski.foundation.records import SNOW_PRESETS

TIERS = ("easy", "medium", "hard")
ORACLE_SEEDS = {"easy": range(0, 50), "medium": range(1000, 1050), "hard": range(1000, 1050)}
VISION_SEEDS = {"easy": range(100, 120), "medium": range(1100, 1120), "hard": range(1100, 1120)}


def _episode(args: tuple[str, int, str, str]) -> dict[str, Any]:
    from autoski.course_tiers import generate
    from autoski.episode import run_autonomy

    tier, seed, mode, snow = args
    config = replace_path(Config(), "perception.mode", mode)
    course = generate(seed, tier, gates=8, obstacles=seed % 3, config=Config())
    if snow:
        course = dataclasses.replace(course, snow=snow)  # type: ignore[arg-type]
    result, _ = run_autonomy(course, config, 0)
    m = result.metrics
    misses = []
    for miss in m["misses_vs_reference"]:
        gate = course.gates[miss["gate"]]
        misses.append({**miss, "x_m": gate.x_m, "window_y_m": [gate.y_m - gate.width_m / 2,
                                                              gate.y_m + gate.width_m / 2]})
    return {"tier": tier, "seed": seed, "mode": mode, "snow": course.snow or "packed", "status": m["status"],
            "gates_total": len(course.gates), "gates_passed": int(m["gates_passed"]),
            "reference_gates_passed": int(m["reference_gates_passed"]), "gates_impossible": m["gates_impossible"],
            "misses": misses, "collisions": int(m["obstacle_collisions"]), "fell": bool(m["fell"]),
            "max_speed_mps": m["max_speed_mps"], "reference_max_speed_mps": m["reference_max_speed_mps"],
            "time_skidding_s": m["time_skidding_s"]}


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ref = sum(r["reference_gates_passed"] for r in rows)
    own = sum(len(r["misses"]) for r in rows)
    return {
        "courses": len(rows),
        "gates_total": sum(r["gates_total"] for r in rows),
        "reference_gates": ref,
        "stack_gates_of_reference": ref - own,
        "gates_vs_reference": round((ref - own) / ref, 4) if ref else None,
        "gates_passed": sum(r["gates_passed"] for r in rows),
        "collisions": sum(r["collisions"] for r in rows),
        "falls": sum(r["fell"] for r in rows),
        "mean_top_speed_mps": round(float(np.mean([r["max_speed_mps"] or 0.0 for r in rows])), 2),
        "misses": [{"seed": r["seed"], **mi} for r in rows for mi in r["misses"]],
    }


def markdown(cells: dict[str, dict[str, Any]]) -> str:
    lines = ["| tier | perception | snow | courses | gates of the reference's | collisions | falls | top speed |",
             "|---|---|---|---|---|---|---|---|"]
    for key, c in cells.items():
        tier, mode, snow = key.split("/")
        rate = 100.0 * c["gates_vs_reference"] if c["gates_vs_reference"] is not None else float("nan")
        lines.append(f"| {tier} | {mode} | {snow} | {c['courses']} | {c['stack_gates_of_reference']}/"
                     f"{c['reference_gates']} ({rate:.1f} %) | {c['collisions']} | {c['falls']} | "
                     f"{c['mean_top_speed_mps']:.1f} m/s |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--tiers", default=",".join(TIERS), metavar="LIST")
    parser.add_argument("--perception", choices=("oracle", "vision", "both"), default="both")
    parser.add_argument("--snow", default="", help=f"ski every course on this preset ({'|'.join(SNOW_PRESETS)})")
    parser.add_argument("--limit", type=int, default=0, metavar="N", help="the first N seeds of each list only")
    parser.add_argument("--workers", type=int, default=2, metavar="K")
    parser.add_argument("--markdown", metavar="FILE")
    args = parser.parse_args(argv)
    tiers = args.tiers.split(",")
    for t in tiers:
        if t not in TIERS:
            print(f"--tiers: {t!r} is not one of {'|'.join(TIERS)}", file=sys.stderr)
            return 2
    if args.snow and args.snow not in SNOW_PRESETS:
        print(f"--snow: {args.snow!r} is not one of {'|'.join(SNOW_PRESETS)}", file=sys.stderr)
        return 2
    modes = ("oracle", "vision") if args.perception == "both" else (args.perception,)
    jobs = []
    for tier in tiers:
        for mode in modes:
            seeds = list((ORACLE_SEEDS if mode == "oracle" else VISION_SEEDS)[tier])
            jobs += [(tier, s, mode, args.snow) for s in (seeds[:args.limit] if args.limit > 0 else seeds)]
    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        rows = list(tqdm(pool.imap(_episode, jobs), total=len(jobs), desc="tiers", file=sys.stderr))
    cells: dict[str, dict[str, Any]] = {}
    for tier in tiers:
        for mode in modes:
            sel = [r for r in rows if r["tier"] == tier and r["mode"] == mode]
            if sel:
                cells[f"{tier}/{mode}/{args.snow or 'course'}"] = summary(sel)
    report = {"benchmark": "tiers", "wall_time_s": round(time.perf_counter() - t0, 1), "cells": cells,
              "episodes": rows}
    print(json.dumps(report, indent=1))
    if args.markdown:
        Path(args.markdown).write_text(markdown(cells), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
