"""Plots people look at (matplotlib, Agg, PNG): the course map and the paper's figures.

- ``course_map``: gates (poles and gate line), obstacles (keep-out discs), contour lines of the
  terrain, optionally the line skied and passage points (paper Fig. 9);
- ``forces_plot``: the forces perpendicular to each ski (paper Fig. 10);
- ``zmp_plot``: true and estimated ZMP with the edging angle in degrees / 20 (paper Fig. 11);
- ``speed_plot``: speed over time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from autoski.config import atomic_output
from autoski.trace import TraceRow
from sim.course import Course

GATE_COLORS = {"red": "#d62020", "blue": "#2040d8"}



def save_figure(fig: Figure, out: Path) -> None:
    """Save ``fig`` as PNG at ``out`` (through a temporary file: a full disk leaves no truncated PNG) and close it."""
    try:
        with atomic_output(out, "wb") as fh:
            fig.savefig(fh, dpi=110, format="png")
    finally:
        plt.close(fig)

def course_map(course: Course, out: Path, *, tracks: Sequence[tuple[str, Sequence[TraceRow]]] = (),
               passage_points: Sequence[tuple[float, float]] = (), title: str | None = None,
               cell_m: float = 1.0) -> None:
    """The course seen from above, x downhill to the right; y left is up on the page."""
    terrain = course.terrain(cell_m)
    span_y = course.slope.width_m
    ys = [g.y_m + g.width_m / 2 for g in course.gates] + [g.y_m - g.width_m / 2 for g in course.gates]
    ys += [o.y_m for o in course.obstacles] + [0.0]
    for _, rows in tracks:
        ys += [r.y_m for r in rows]
    half = min(max(6.0, max(abs(v) for v in ys) + 2.5), span_y / 2)
    fig_w = 13.0
    # y is drawn 2x exaggerated so that the line between the gates can be read
    fig_h = min(9.0, 1.6 + fig_w * (2 * half) / course.slope.length_m * 2.0)
    fig, ax = plt.subplots(figsize=(fig_w, fig_h))
    X, Y = np.meshgrid(terrain.xs, terrain.ys, indexing="ij")
    cs = ax.contour(X, Y, terrain.heights, levels=15, colors="#9aa7b8", linewidths=0.6)
    ax.clabel(cs, fontsize=6, fmt="%.0f m")
    for i, g in enumerate(course.gates):
        (xl, yl), (xr, yr) = g.poles()
        col = GATE_COLORS[g.color]
        ax.plot([xl, xr], [yl, yr], color=col, lw=0.8, ls=":")
        ax.plot([xl, xr], [yl, yr], "o", color=col, ms=4)
        ax.annotate(str(i), (g.x_m, g.y_m + g.width_m / 2 + 0.6), ha="center", fontsize=7, color=col)
    for o in course.obstacles:
        ax.add_patch(Circle((o.x_m, o.y_m), o.radius_m, color="#6b5a45" if o.kind == "rock" else "#1f6b2a",
                                alpha=0.8))
    ax.axvline(course.finish_x_m, color="k", lw=1.0, ls="--")
    ax.plot([course.start.x_m], [course.start.y_m], "k>", ms=7)
    for label, rows in tracks:
        if rows:
            ax.plot([r.x_m for r in rows], [r.y_m for r in rows], lw=1.4, label=label)
    if passage_points:
        pp = np.asarray(passage_points)
        ax.plot(pp[:, 0], pp[:, 1], "kx", ms=5, label="passage points")
    ax.set_xlim(0, course.slope.length_m)
    ax.set_ylim(-half, half)
    ax.set_aspect(2.0)
    ax.set_xlabel("x downhill [m]")
    ax.set_ylabel("y left [m] (x2)")
    ax.set_title(title or f"{course.name}: {len(course.gates)} gates, {len(course.obstacles)} obstacles")
    if tracks or passage_points:
        ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    save_figure(fig, out)


def _t(rows: Sequence[TraceRow]) -> list[float]:
    return [r.t_s for r in rows]


def forces_plot(runs: Sequence[tuple[str, Sequence[TraceRow]]], out: Path) -> None:
    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 3.2 * len(runs)), squeeze=False)
    for ax, (label, rows) in zip(axes[:, 0], runs):
        ax.plot(_t(rows), [r.f_left_n for r in rows], label="left ski", lw=1.0)
        ax.plot(_t(rows), [r.f_right_n for r in rows], label="right ski", lw=1.0)
        ax.set_ylabel("force perpendicular to ski [N]")
        ax.set_title(f"Forces on the skis ({label})")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    save_figure(fig, out)


def zmp_plot(runs: Sequence[tuple[str, Sequence[TraceRow]]], out: Path) -> None:
    """True (and estimated, when present) lateral ZMP; edging angle in degrees / 20 as in the paper."""
    fig, ax = plt.subplots(figsize=(10, 4))
    for label, rows in runs:
        t = _t(rows)
        ax.plot(t, [r.zmp_y_true_m for r in rows], lw=1.0, label=f"ZMP true ({label}) [m]")
        est = [r.zmp_y_est_m for r in rows]
        if any(math.isfinite(v) for v in est):
            ax.plot(t, est, lw=0.9, ls="--", label=f"ZMP estimate ({label}) [m]")
    label, rows = runs[0]
    ax.plot(_t(rows), [math.degrees(r.edging_rad) / 20.0 for r in rows], color="0.4", lw=0.8,
            label="edging [deg / 20]")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_title("Lateral ZMP relative to the mid-ski point")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, out)


def speed_plot(runs: Sequence[tuple[str, Sequence[TraceRow]]], out: Path) -> None:
    fig, ax = plt.subplots(figsize=(10, 3))
    for label, rows in runs:
        ax.plot(_t(rows), [r.speed_mps for r in rows], label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("speed [m/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out)
