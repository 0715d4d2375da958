"""The run directory of DESIGN.md section 6: config.yaml, course.yaml, metrics.json, trace.csv, plots.

``prepare_out_dir`` refuses an existing directory unless forced (nothing already written is lost
by accident); ``write_run`` writes every file of one episode.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from autoski.config import Config, check_output_dir, to_mapping, write_text_atomic, write_yaml
from autoski.plots import course_map, forces_plot, speed_plot, zmp_plot
from autoski.runner import EpisodeResult
from autoski.trace import write_trace
from sim.course import Course, save_course

MAX_DIR_NAME_CHARS = 64


def path_safe_name(name: str) -> str:
    """``name`` as one folder name: letters, digits, ``.``, ``_`` and ``-`` kept, every other run of characters
    (``/``, ``..``, spaces, control characters) one ``-``, no leading dot, at most 64 characters."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.")
    safe = re.sub(r"\.{2,}", ".", safe)[:MAX_DIR_NAME_CHARS].strip("-.")
    return safe or "course"


def prepare_out_dir(path: Path, force: bool) -> None:
    check_output_dir(path, "--out", force)
    path.mkdir(parents=True, exist_ok=True)


def write_json(path: Path, data: dict[str, Any]) -> None:
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n")


def write_run(out: Path, course: Course, config: Config, result: EpisodeResult, label: str,
              passage_points: list[tuple[float, float]] | None = None) -> None:
    """Every file of one episode, each through a temporary name; ``metrics.json`` last, so a run directory with
    metrics is complete (a full disk ends the writing with an OSError and no file half written)."""
    write_yaml(out / "config.yaml", to_mapping(config))
    save_course(course, out / "course.yaml")
    write_trace(out / "trace.csv", result.rows)
    runs = [(label, result.rows)]
    course_map(course, out / "track.png", tracks=runs, passage_points=passage_points or [],
               title=f"{course.name}: {label} ({result.status.value})", cell_m=config.sim.terrain_cell_m)
    if result.rows:
        forces_plot(runs, out / "forces.png")
        zmp_plot(runs, out / "zmp.png")
        speed_plot(runs, out / "speed.png")
    write_json(out / "metrics.json", result.metrics)
