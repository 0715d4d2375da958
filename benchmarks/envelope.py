"""The physical envelope: what the reference line (planning/reference.py, the whole course known) and today's
stack (oracle perception, the full planner and controller) achieve on constant slopes and on each snow preset.

For every slope angle in ``--slopes`` (default 6, 8, 10, 12, 14, 16 deg), every snow preset in ``--presets``
(default all of ``SNOW_PRESETS``) and the seeds 0 .. ``--seeds``-1 (default 20; chosen before any measurement,
nothing is tuned on them; ``--first-seed`` moves the range, for tuning on others; ``--set KEY=VALUE`` overrides
the config of every episode): the medium tier's gates of that seed (8 gates, 11-15 m apart, offsets 1.6-2.8 m: the
easy tier's gate windows overlap, a straight line passes most of them), no obstacles, on a constant slope of the
angle and on the preset's snow. The reference line is solved once per course;
the stack skis it once (episode seed 0). Per cell: the reference's and the stack's gate rate, mean top speed,
the stack's falls and time skidding, and ``gates_vs_reference`` (stack gates over reference gates).

Prints one JSON object; ``--markdown FILE`` also writes the README's compact grid (reference / stack gate rate
and the stack's top speed per slope and snow) and the full table of docs/benchmarks.md.
``--workers`` processes share the episodes (pybullet clients are per process). About 10 minutes on 2 cores for
the default 480 episodes.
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

import yaml
from tqdm import tqdm

from autoski.config import Config, replace_path
from autoski.foundation.records import SNOW_PRESETS
from autoski.foundation.schema import ConfigError
from sim.course import Course, GeneratorSpec, generate_course

SLOPES_DEG = (6.0, 8.0, 10.0, 12.0, 14.0, 16.0)


def envelope_course(seed: int, angle_deg: float, snow: str) -> Course:
    """The medium tier's gates of ``seed`` (no obstacles) on a constant ``angle_deg`` slope and ``snow``."""
    course = generate_course(seed, GeneratorSpec.for_difficulty("medium"))
    slope = dataclasses.replace(course.slope, angle_deg=angle_deg, profile=())
    return dataclasses.replace(course, slope=slope, snow=snow,  # type: ignore[arg-type]
                               name=f"envelope-{angle_deg:g}deg-{snow}-{seed}")


def _config(overrides: tuple[tuple[str, Any], ...]) -> Config:
    config = replace_path(Config(), "perception.mode", "oracle")
    for key, value in overrides:
        config = replace_path(config, key, value, "--set")
    return config


def _episode(args: tuple[int, float, str, tuple[tuple[str, Any], ...]]) -> dict[str, Any]:
    from autoski.episode import run_autonomy

    seed, angle, snow, overrides = args
    course = envelope_course(seed, angle, snow)
    config = _config(overrides)
    result, _ = run_autonomy(course, config, 0)  # the course's snow applied, scored against its reference line
    m = result.metrics
    return {"seed": seed, "slope_deg": angle, "snow": snow, "gates_total": len(course.gates),
            "reference_gates_passed": int(m["reference_gates_passed"]),
            "reference_max_speed_mps": m["reference_max_speed_mps"] or 0.0,
            "stack_gates_passed": int(m["gates_passed"]), "stack_max_speed_mps": m["max_speed_mps"],
            "stack_status": m["status"], "stack_fell": bool(m["fell"]), "stack_time_skidding_s": m["time_skidding_s"]}


def _cell(rows: list[dict[str, Any]]) -> dict[str, Any]:
    total = sum(r["gates_total"] for r in rows)
    ref = sum(r["reference_gates_passed"] for r in rows)
    stack = sum(r["stack_gates_passed"] for r in rows)
    speeds = [r["stack_max_speed_mps"] for r in rows if r["stack_max_speed_mps"] is not None]
    return {
        "courses": len(rows),
        "reference_gate_rate": round(ref / total, 4),
        "reference_courses_all_gates": sum(r["reference_gates_passed"] == r["gates_total"] for r in rows),
        "reference_mean_top_speed_mps": round(sum(r["reference_max_speed_mps"] for r in rows) / len(rows), 2),
        "stack_gate_rate": round(stack / total, 4),
        "stack_courses_all_gates": sum(r["stack_gates_passed"] == r["gates_total"] for r in rows),
        "stack_mean_top_speed_mps": round(sum(speeds) / len(speeds), 2) if speeds else None,
        "stack_falls": sum(r["stack_fell"] for r in rows),
        "stack_mean_time_skidding_s": round(sum(r["stack_time_skidding_s"] for r in rows) / len(rows), 2),
        "gates_vs_reference": round(stack / ref, 4) if ref else None,
    }


def grid(cells: dict[str, dict[str, Any]]) -> str:
    """The README's compact form: one row per slope, one column per snow, each cell the reference's and the stack's
    gate rate and the stack's mean top speed."""
    slopes = list(dict.fromkeys(k.split("/")[0] for k in cells))
    snows = list(dict.fromkeys(k.split("/")[1] for k in cells))
    lines = ["| slope | " + " | ".join(snows) + " |", "|---|" + "---|" * len(snows)]
    for a in slopes:
        row = []
        for p in snows:
            c = cells[f"{a}/{p}"]
            row.append(f"{100 * c['reference_gate_rate']:.0f} / {100 * c['stack_gate_rate']:.0f} %, "
                       f"{c['stack_mean_top_speed_mps']:.1f} m/s")
        lines.append(f"| {a} deg | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def markdown(cells: dict[str, dict[str, Any]], seeds: range) -> str:
    lines = ["| slope | snow | reference gates | reference top speed | stack gates | stack top speed | stack falls "
             "| stack skidding |",
             "|---|---|---|---|---|---|---|---|"]
    for key, c in cells.items():
        angle, snow = key.split("/")
        lines.append(f"| {angle} deg | {snow} | {100 * c['reference_gate_rate']:.1f} % | "
                     f"{c['reference_mean_top_speed_mps']:.1f} m/s | {100 * c['stack_gate_rate']:.1f} % | "
                     f"{c['stack_mean_top_speed_mps']:.1f} m/s | {c['stack_falls']}/{c['courses']} | "
                     f"{c['stack_mean_time_skidding_s']:.1f} s |")
    lines.append("")
    lines.append(f"{len(seeds)} courses per row (medium-tier gates, 8 per course, no obstacles, seeds "
                 f"{seeds.start}-{seeds.stop - 1}, "
                 "constant slope); gates as the share of all gates passed; top speed as the mean over the courses of "
                 "each run's maximum; skidding as the mean time per run.")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--slopes", default=",".join(f"{a:g}" for a in SLOPES_DEG), metavar="LIST")
    parser.add_argument("--presets", default=",".join(SNOW_PRESETS), metavar="LIST")
    parser.add_argument("--seeds", type=int, default=20, metavar="N")
    parser.add_argument("--first-seed", type=int, default=0, metavar="K",
                        help="seeds K .. K+N-1 (default 0: the measured ones; tune on others)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a config override for every episode (YAML value), e.g. planner.speed.predict=false")
    parser.add_argument("--workers", type=int, default=2, metavar="K")
    parser.add_argument("--markdown", metavar="FILE")
    args = parser.parse_args(argv)
    slopes = [float(a) for a in args.slopes.split(",")]
    presets = args.presets.split(",")
    for p in presets:
        if p not in SNOW_PRESETS:
            print(f"--presets: {p!r} is not one of {'|'.join(SNOW_PRESETS)}", file=sys.stderr)
            return 2
    overrides = []
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            print(f"--set: {item!r} is not KEY=VALUE", file=sys.stderr)
            return 2
        overrides.append((key, yaml.safe_load(value)))
    try:
        _config(tuple(overrides))
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return 2
    first = args.first_seed
    seeds = range(first, first + args.seeds)
    jobs = [(seed, a, p, tuple(overrides)) for a in slopes for p in presets for seed in seeds]
    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        rows = list(tqdm(pool.imap(_episode, jobs), total=len(jobs), desc="envelope", file=sys.stderr))
    cells = {f"{a:g}/{p}": _cell([r for r in rows if r["slope_deg"] == a and r["snow"] == p])
             for a in slopes for p in presets}
    report = {"benchmark": "envelope", "seeds": args.seeds, "first_seed": first,
              "overrides": dict(overrides), "wall_time_s": round(time.perf_counter() - t0, 1),
              "cells": cells, "episodes": rows}
    print(json.dumps(report, indent=1))
    if args.markdown:
        Path(args.markdown).write_text(grid(cells) + "\n" + markdown(cells, seeds), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
