"""The terrain as the planning layer knows it: a height grid of the slope (the course's map, shared with the
simulator's terrain mesh) and gravity's components on the snow along a heading.

``TerrainGrid`` is the record (heights on a regular grid in W); ``TerrainField`` answers the height, gradient and
Hessian at points, bilinear between nodes like the simulator's ``Terrain`` queries; ``snow_frame`` resolves
gravity on the snow for headings, per unit mass, as sim/interaction.py does: g_t along the heading, g_y across it
(left, in the snow plane), g_n into the snow, and the snow's normal curvature k_n along the heading. These are the
slope terms of the paper's speed model (section 2, "speed from slope, friction and air drag", the force balance of
eq. (1)'s skier along the track). Pure functions on records; no clock, file or random state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from autoski.foundation.physics import GRAVITY_MPS2

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class TerrainGrid:
    """z = h(x, y) on a regular grid: heights_m[i, j] at (xs_m[i], ys_m[j]) (W frame), bilinear between nodes;
    the gradient and the Hessian are bilinear interpolations of their central-difference grids (as the
    simulator's terrain)."""

    xs_m: FloatArray
    ys_m: FloatArray
    heights_m: FloatArray


class TerrainField:
    """Heights, gradient and Hessian of a ``TerrainGrid``, bilinear (the simulator's ``Terrain`` queries); points
    off the grid take the nearest edge's values. ValueError for a grid that is not regular, increasing and at
    least 3 x 3."""

    def __init__(self, terrain: TerrainGrid) -> None:
        xs = np.asarray(terrain.xs_m, dtype=float)
        ys = np.asarray(terrain.ys_m, dtype=float)
        h = np.asarray(terrain.heights_m, dtype=float)
        if xs.ndim != 1 or ys.ndim != 1 or h.shape != (len(xs), len(ys)) or len(xs) < 3 or len(ys) < 3:
            raise ValueError("terrain: heights_m must be (len(xs_m), len(ys_m)), at least 3 x 3 nodes")
        dx, dy = float(xs[1] - xs[0]), float(ys[1] - ys[0])
        if dx <= 0 or dy <= 0 or not (np.allclose(np.diff(xs), dx) and np.allclose(np.diff(ys), dy)):
            raise ValueError("terrain: xs_m and ys_m must be regular and increasing")
        gx, gy = (np.asarray(g, dtype=float) for g in np.gradient(h, dx, dy, edge_order=2))
        gxx, gxy = (np.asarray(g, dtype=float) for g in np.gradient(gx, dx, dy, edge_order=2))
        gyy = np.asarray(np.gradient(gy, dx, dy, edge_order=2)[1], dtype=float)
        self.grids = np.stack([h, gx, gy, gxx, gxy, gyy])
        self.x0, self.y0, self.dx, self.dy = float(xs[0]), float(ys[0]), dx, dy
        self.fx_max, self.fy_max = len(xs) - 1.000001, len(ys) - 1.000001

    def at(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """(6, n): h, h_x, h_y, h_xx, h_xy, h_yy at the points."""
        fx = np.clip((x - self.x0) / self.dx, 0.0, self.fx_max)
        fy = np.clip((y - self.y0) / self.dy, 0.0, self.fy_max)
        i = fx.astype(np.int64)
        j = fy.astype(np.int64)
        tx, ty = fx - i, fy - j
        g = self.grids
        return np.asarray((g[:, i, j] * (1 - tx) + g[:, i + 1, j] * tx) * (1 - ty)
                          + (g[:, i, j + 1] * (1 - tx) + g[:, i + 1, j + 1] * tx) * ty)


@dataclass(frozen=True)
class SnowFrame:
    """Gravity and the snow at points for headings (per unit mass): g_t along the heading, g_y across it (left,
    in the snow plane), g_n into the snow, k_n the snow's normal curvature along the heading (positive:
    concave), as in sim/interaction.py."""

    g_t: FloatArray
    g_y: FloatArray
    g_n: FloatArray
    k_n: FloatArray
    stretch: FloatArray  # T: snow length per horizontal length along the heading
    conv: FloatArray  # carved (snow-plane) curvature per horizontal curvature: cos^3(pitch) / n_z


def snow_frame(field: TerrainField, x: FloatArray, y: FloatArray, heading: FloatArray) -> SnowFrame:
    """Gravity and the snow at the points ``x, y`` (W) for the horizontal ``heading`` (rad from W x)."""
    _, gx, gy, hxx, hxy, hyy = field.at(x, y)
    c, s = np.cos(heading), np.sin(heading)
    m = gx * c + gy * s
    t = np.sqrt(1.0 + m * m)
    nrm = np.sqrt(1.0 + gx * gx + gy * gy)
    g = GRAVITY_MPS2
    h_ss = hxx * c * c + 2.0 * hxy * c * s + hyy * s * s
    return SnowFrame(g_t=-g * m / t, g_y=g * (gx * s - gy * c) / (nrm * t), g_n=g / nrm, k_n=h_ss / (t * t) / nrm,
                     stretch=t, conv=nrm / t**3)
