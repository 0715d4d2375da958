"""Speed along a line: the simulator's energy equation integrated over a planned or reference line.

The paper's speed model (section 2: the skier's speed follows from the slope, the snow's friction and the air's
drag; DESIGN.md section 4), per unit mass along the snow arc length s, with E = v^2:

    dE/ds = 2 (g_t - mu_k hypot(g_n + E k_n, E kappa - g_y) - (rho CdA / 2m) E)

g_t, g_y, g_n gravity's components along the heading, across it and into the snow, k_n the snow's normal
curvature along the heading (planning/terrain.py), kappa the curvature the skis carve: kinetic friction acts on
the resultant of the normal and the lateral load (the edge holds the turn), as in sim/interaction.py's carving
case. ``forward_energy`` integrates it step by step (friction at the step's midpoint, the drag term exactly);
``line_speeds`` gives the speed at a polyline's nodes from a start speed. The planner predicts the speed of its
line with it every replan (planning/planner.py), the reference line (planning/reference.py) its forward pass.
Pure functions on arrays; no clock, file or random state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from autoski.foundation.records import AirConfig, RobotConfig, SnowConfig
from planning.terrain import TerrainField, snow_frame

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SpeedModel:
    """The snow's kinetic friction and the air drag per unit mass (rho CdA / 2m, 1/m)."""

    friction_coefficient: float
    drag_per_mass_1pm: float

    @staticmethod
    def from_config(*, robot: RobotConfig, snow: SnowConfig, air: AirConfig) -> SpeedModel:
        return SpeedModel(snow.friction_coefficient, 0.5 * air.density_kgpm3 * air.drag_area_m2 / robot.mass_kg)


def friction_mps2(e: float, kappa: float, g_y: float, g_n: float, k_n: float, mu: float) -> float:
    """Kinetic friction per unit mass at E = v^2 on the resultant of the normal and lateral loads."""
    return mu * math.hypot(max(g_n + e * k_n, 0.0), e * kappa - g_y)


def forward_energy(e0: float, ds: FloatArray, g_t: FloatArray, kappa: FloatArray, g_y: FloatArray, g_n: FloatArray,
                   k_n: FloatArray, model: SpeedModel, cap: FloatArray | None = None) -> FloatArray:
    """E = v^2 at the nodes from E0 at the first, the segments' lengths ``ds`` (snow arc) and their gravity, snow
    and carved curvature: friction at the step's midpoint, drag integrated exactly (E' = 2 (A - k E), A = g_t -
    friction), E >= 0; ``cap`` (per node) bounds E after each step (a braking profile), else None."""
    n = len(ds) + 1
    out = np.empty(n)
    out[0] = e = e0
    kd = model.drag_per_mass_1pm
    mu = model.friction_coefficient
    dsl, gtl, kl, gyl, gnl, knl = (np.asarray(a).tolist() for a in (ds, g_t, kappa, g_y, g_n, k_n))
    capl = cap.tolist() if cap is not None else None
    hypot = math.hypot
    for j in range(n - 1):
        step, gt, kj, gy, gn, kn = dsl[j], gtl[j], kl[j], gyl[j], gnl[j], knl[j]
        f0 = mu * hypot(max(gn + e * kn, 0.0), e * kj - gy)
        em = max(e + (gt - f0 - kd * e) * step, 0.0)  # Euler half step of E
        acc = gt - mu * hypot(max(gn + em * kn, 0.0), em * kj - gy)
        if kd > 0.0:
            e_inf = acc / kd
            e = e_inf + (e - e_inf) * math.exp(-2.0 * kd * step)
        else:
            e = e + 2.0 * acc * step
        e = max(e, 0.0)
        if capl is not None:
            e = min(e, capl[j + 1])
        out[j + 1] = e
    return out


@dataclass(frozen=True)
class LineGeometry:
    """A polyline through nodes (W, horizontal): node headings, segment headings and lengths, curvature."""

    node_heading: FloatArray
    seg_heading: FloatArray
    seg_horizontal_m: FloatArray
    kappa_h: FloatArray  # horizontal curvature at the nodes (0 at the start)


def line_geometry(x: FloatArray, y: FloatArray, start_heading: float) -> LineGeometry:
    """Headings (the start's given; inner nodes from the neighbours' chord) and the three-point-circle (Menger)
    curvature, signed + left, at the nodes of the polyline ``x, y``."""
    dx, dy = np.diff(x), np.diff(y)
    seg_heading = np.arctan2(dy, dx)
    seg_len = np.hypot(dx, dy)
    node_heading = np.empty_like(x)
    node_heading[0] = start_heading
    node_heading[-1] = seg_heading[-1]
    node_heading[1:-1] = np.arctan2(y[2:] - y[:-2], x[2:] - x[:-2])
    kappa_h = np.zeros_like(x)
    cross = dx[:-1] * dy[1:] - dy[:-1] * dx[1:]
    chord = np.hypot(x[2:] - x[:-2], y[2:] - y[:-2])
    kappa_h[1:-1] = 2.0 * cross / (seg_len[:-1] * seg_len[1:] * chord)
    if len(x) > 2:
        kappa_h[-1] = kappa_h[-2]
    return LineGeometry(node_heading=node_heading, seg_heading=seg_heading, seg_horizontal_m=seg_len, kappa_h=kappa_h)


def line_speeds(field: TerrainField, model: SpeedModel, x: FloatArray, y: FloatArray, start_heading: float,
                v0_mps: float) -> FloatArray:
    """The speed at the nodes of the polyline ``x, y`` (at least two nodes) carved from ``v0_mps`` at the first:
    gravity and the snow from ``field`` at each segment's midpoint along its heading, the carved curvature the
    mean of its nodes' horizontal curvature over the segment's ``SnowFrame.conv``."""
    geo = line_geometry(x, y, start_heading)
    seg = snow_frame(field, 0.5 * (x[1:] + x[:-1]), 0.5 * (y[1:] + y[:-1]), geo.seg_heading)
    kappa = 0.5 * (geo.kappa_h[1:] + geo.kappa_h[:-1]) * seg.conv
    e = forward_energy(v0_mps * v0_mps, geo.seg_horizontal_m * seg.stretch, seg.g_t, kappa, seg.g_y, seg.g_n,
                       seg.k_n, model)
    return np.sqrt(e)
