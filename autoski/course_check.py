"""``autoski course check``: the omniscient reference line of a course, gate by gate, as a table, a JSON report
and a plot; and the feasibility test the course generator uses.

The application side of planning/reference.py (the physics and the method are described there: the speed law
dv/dt = g_t - mu_k N / m - rho CdA v^2 / (2 m), the grip, stability, ski and curvature-rate bounds, the
friction-circle skid braking): this module builds the ``ReferenceProblem`` from a course and its terrain (the
grid the simulator skis on, ``sim.terrain_cell_m``) and the ``ReferenceLimits`` from the config (robot, ski,
snow, air, ``planner`` and the controller's maximum edging, as ``autoski.autonomy.build_planner``), and reports.

Exit codes of the command: 0 every gate reachable (no obstacle touched), 1 some gate is not or only through an
obstacle (like a linter), 2 bad input.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
from collections.abc import Iterator
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from autoski.config import Config, check_output_dir, for_course, to_mapping, write_text_atomic
from planning.reference import (
    ReferenceGate,
    ReferenceLimits,
    ReferenceLine,
    ReferenceObstacle,
    ReferenceProblem,
    ReferenceResult,
    ReferenceStart,
    solve_reference,
)
from planning.terrain import TerrainGrid
from sim.course import Course

REPORT_VERSION = 1
PROFILE_STEP_M = 1.0
"""Spacing along x of the speed profile in ``check.json``."""
EXIT_GATES_UNREACHABLE = 1


def reference_problem(course: Course, config: Config) -> ReferenceProblem:
    """The course as the reference sees it: start, gates, obstacles, finish, usable |y| and the terrain grid."""
    terrain = course.terrain(config.sim.terrain_cell_m)
    st = course.start
    return ReferenceProblem(
        start=ReferenceStart(x_m=st.x_m, y_m=st.y_m, heading_rad=math.radians(st.heading_deg), speed_mps=st.speed_mps),
        finish_x_m=course.finish_x_m,
        gates=tuple(ReferenceGate(x_m=g.x_m, y_m=g.y_m, width_m=g.width_m) for g in course.gates),
        obstacles=tuple(ReferenceObstacle(x_m=o.x_m, y_m=o.y_m, radius_m=o.radius_m) for o in course.obstacles),
        y_limit_m=course.slope.usable_half_width_m,  # the simulator's off-course limit
        terrain=TerrainGrid(xs_m=terrain.xs, ys_m=terrain.ys, heights_m=terrain.heights),
    )


def reference_limits(config: Config) -> ReferenceLimits:
    """The robot's limits of ``config`` (the controller's maximum edging, as the planner's bound)."""
    return ReferenceLimits.from_config(robot=config.robot, ski=config.ski, snow=config.snow, air=config.air,
                                       planner=config.planner,
                                       max_edging_rad=math.radians(config.controller.max_edging_deg))


@contextlib.contextmanager
def _native_stdout_silenced() -> Iterator[None]:
    """HiGHS 1.12 prints a debug line (``HighsMipSolverData::transformNewIntegerFeasibleSolution ...``) to the
    process's stdout from C++ on some MILPs: the file descriptor is pointed at the null device meanwhile (Python's
    own ``sys.stdout`` is flushed first; output of other threads in that time is lost too)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real stdout (captured in memory): nothing to silence
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            try:
                yield
            finally:
                os.dup2(saved, fd)
    finally:
        os.close(saved)


def _solve(course: Course, config: Config, window_margin_m: float | None = None) -> ReferenceLine:
    config = for_course(config, course)  # the snow the course names, if it names one
    with _native_stdout_silenced():
        return solve_reference(reference_problem(course, config), reference_limits(config), config.planner.reference,
                               window_margin_m=window_margin_m)


def reference_for(course: Course, config: Config) -> ReferenceLine:
    """The reference line of ``course`` for the robot of ``config`` (``planner.reference`` settings; the snow the
    course names, if it names one)."""
    return _solve(course, config)


def feasible_with_margin(course: Course, config: Config, margin_m: float) -> bool:
    """Every gate reachable by a line crossing each at least ``margin_m`` inside its poles, and no obstacle
    touched (the course generator's test)."""
    line = _solve(course, config, window_margin_m=max(margin_m, 0.0))
    return (line.all_gates_reachable and all(g.margin_m >= margin_m - 1e-6 for g in line.gates)
            and not line.min_obstacle_clearance_m < 0.0)


# ---- report -----------------------------------------------------------------------------------------------


def _num(value: float, digits: int = 3) -> float | None:
    """JSON has no inf or nan: None."""
    return round(float(value), digits) if math.isfinite(value) else None


def check_report(course: Course, config: Config, line: ReferenceLine) -> dict[str, Any]:
    """The content of ``check.json``."""
    config = for_course(config, course)
    limits = reference_limits(config)
    x = line.x_m
    grid = np.arange(x[0], x[-1] + 1e-9, PROFILE_STEP_M) if np.all(np.isfinite(line.speed_mps)) else np.array([])
    profile = {
        "x_m": [round(float(v), 2) for v in grid],
        "y_m": [round(float(v), 3) for v in np.interp(grid, x, line.y_m)],
        "speed_mps": [round(float(v), 3) for v in np.interp(grid, x, line.speed_mps)],
        "kappa_1pm": [round(float(v), 5) for v in np.interp(grid, x, line.kappa_1pm)],
        "kappa_max_1pm": [round(float(v), 5) for v in np.interp(grid, x, line.kappa_max_1pm)],
    }
    return {
        "format_version": REPORT_VERSION,
        "course": course.name,
        "status": line.result.value,
        "message": line.message,
        "gates_total": len(line.gates),
        "gates_reachable": line.gates_passed,
        "gates_unreachable": [g.index for g in line.gates if not g.reachable],
        "finish_time_s": _num(line.finish_time_s),
        "max_speed_mps": _num(line.max_speed_mps),
        "min_obstacle_clearance_m": _num(line.min_obstacle_clearance_m),
        "iterations": line.iterations,
        "limits": {k: _num(v, 6) for k, v in asdict(limits).items()},
        "reference": to_mapping(config.planner.reference),
        "gates": [{"index": g.index, "reachable": g.reachable, "y_m": _num(g.y_m), "margin_m": _num(g.margin_m),
                   "speed_mps": _num(g.speed_mps), "tightest_radius_m": _num(g.tightest_radius_m, 2),
                   "curvature_feasible": g.curvature_feasible} for g in line.gates],
        "profile": profile,
    }


def gate_table(line: ReferenceLine) -> list[str]:
    """One line per gate: reachable, margin inside the window, speed, tightest radius of its approach."""
    out = [f"  {'gate':>4}  {'reachable':>9}  {'margin [m]':>10}  {'speed [m/s]':>11}  {'tightest R [m]':>14}"]
    for g in line.gates:
        radius = "straight" if math.isinf(g.tightest_radius_m) else f"{g.tightest_radius_m:.1f}"
        note = "" if g.curvature_feasible or not math.isfinite(g.margin_m) else "  (approach beyond the limits)"
        out.append(f"  {g.index:>4}  {'yes' if g.reachable else 'NO':>9}  {g.margin_m:>10.2f}  {g.speed_mps:>11.2f}  "
                   f"{radius:>14}{note}")
    return out


def summary_line(course: Course, line: ReferenceLine) -> str:
    finish = "-" if math.isinf(line.finish_time_s) else f"{line.finish_time_s:.1f} s"
    clearance = ("" if math.isinf(line.min_obstacle_clearance_m) or math.isnan(line.min_obstacle_clearance_m)
                 else f", min obstacle clearance {line.min_obstacle_clearance_m:.2f} m")
    return (f"{course.name}: {line.result.value}: {line.gates_passed} / {len(line.gates)} gates reachable, "
            f"finish {finish}, max speed {line.max_speed_mps:.1f} m/s{clearance} ({line.message})")


def check_plot(course: Course, line: ReferenceLine, out: Path) -> None:
    """Top: the course map with poles, obstacles and the reference line coloured by speed, unreachable gates
    marked with a red X; bottom: speed over x, and |kappa| against its bound."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    from autoski.plots import GATE_COLORS, save_figure

    fig, (ax, axv, axk) = plt.subplots(3, 1, figsize=(12.0, 9.0), sharex=True,
                                       gridspec_kw={"height_ratios": [2.2, 1.0, 1.0]})
    for i, g in enumerate(course.gates):
        (xl, yl), (xr, yr) = g.poles()
        col = GATE_COLORS[g.color]
        ax.plot([xl, xr], [yl, yr], color=col, lw=0.8, ls=":")
        ax.plot([xl, xr], [yl, yr], "o", color=col, ms=4)
        ax.annotate(str(i), (g.x_m, yl + 0.6), ha="center", fontsize=7, color=col)
        if i < len(line.gates) and not line.gates[i].reachable:
            ax.plot([g.x_m], [g.y_m], "x", color="red", ms=14, mew=3)
    for o in course.obstacles:
        ax.add_patch(Circle((o.x_m, o.y_m), o.radius_m, color="#6b5a45" if o.kind == "rock" else "#1f6b2a", alpha=0.8))
    ax.axvline(course.finish_x_m, color="k", lw=1.0, ls="--")
    ax.plot([course.start.x_m], [course.start.y_m], "k>", ms=7)
    ok = np.all(np.isfinite(line.y_m))
    if ok:
        pts = np.stack([line.x_m, line.y_m], axis=1)
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        lc = LineCollection(list(segs), cmap="viridis", linewidths=2.0)
        lc.set_array(0.5 * (line.speed_mps[1:] + line.speed_mps[:-1]))
        ax.add_collection(lc)
        cax = ax.inset_axes((1.01, 0.0, 0.015, 1.0))  # outside the map: the three panels keep one x scale
        fig.colorbar(lc, cax=cax, label="reference speed [m/s]")
        axv.plot(line.x_m, line.speed_mps, color="#1f77b4")
        axk.plot(line.x_m, np.abs(line.kappa_1pm), color="#1f77b4", label="|kappa| of the line")
        axk.plot(line.x_m, line.kappa_max_1pm, color="#d62020", lw=0.9, ls="--", label="kappa bound at the speed")
        axk.legend(loc="upper right", fontsize=7)
    ys = [g.y_m + g.width_m / 2 for g in course.gates] + [g.y_m - g.width_m / 2 for g in course.gates] + [0.0]
    ys += [o.y_m for o in course.obstacles]
    half = min(max(6.0, max(abs(v) for v in ys) + 2.5), course.slope.width_m / 2)
    ax.set_xlim(0, course.slope.length_m)
    ax.set_ylim(-half, half)
    ax.set_ylabel("y left [m]")
    ax.set_title(f"{course.name}: reference line, {line.gates_passed} / {len(line.gates)} gates reachable "
                 f"({line.result.value})")
    axv.set_ylabel("speed [m/s]")
    axk.set_ylabel("curvature [1/m]")
    axk.set_xlabel("x downhill [m]")
    for a in (axv, axk):
        a.grid(True, lw=0.3)
    fig.tight_layout()
    save_figure(fig, out)


def check_course(course: Course, config: Config, out: Path | None, force: bool) -> int:
    """The command: print the gate table and the summary, write ``check.json`` and ``check.png`` into ``out``
    (refused when it is not empty, unless ``force``); 0 when every gate is reachable without touching an
    obstacle, else 1."""
    if out is not None:
        check_output_dir(out, "--out", force)
    line = reference_for(course, config)
    for row in gate_table(line):
        print(row)
    print(summary_line(course, line))
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        report = check_report(course, config, line)
        write_text_atomic(out / "check.json", json.dumps(report, indent=2, allow_nan=False) + "\n")
        check_plot(course, line, out / "check.png")
        print(f"results: {out}")
    return 0 if line.result is ReferenceResult.ALL_GATES else EXIT_GATES_UNREACHABLE


def with_reference(config: Config, **changes: Any) -> Config:
    """``config`` with ``planner.reference`` fields changed (tests and the generator)."""
    return replace(config, planner=replace(config.planner, reference=replace(config.planner.reference, **changes)))
