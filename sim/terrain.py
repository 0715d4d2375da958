"""Slope terrain: one height grid for physics queries and for the rendered mesh.

The paper: "mesh of the skiing ground which is used in visualization is also used in the
environment model". Here the grid z = h(x, y) (DESIGN.md section 3: x downhill, y left, z up) is
built once from the course's slope (an angle profile along the fall line, a cross angle and smooth
seeded bumps); heights are bilinear on the grid, and the gradient and Hessian are bilinear
interpolations of their central-difference grids, so normals and curvatures are continuous.

Queries are vectorised (arrays in, arrays out). ``local_frame`` gives what the interaction model
needs at the skier: the snow normal, the tangent heading, the local inclination (the paper's phi)
and the normal curvature along the heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autoski.foundation.frozen import quick_init

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SlopeSpec:
    """What the course file says about the slope (see ``sim.course.Slope``)."""

    length_m: float
    width_m: float
    angle_deg: float
    cross_angle_deg: float
    profile: tuple[tuple[float, float], ...]
    bump_amplitude_m: float
    bump_wavelength_m: float


@quick_init
@dataclass(frozen=True)
class LocalFrame:
    """The snow under the skier: normal, heading tangent, lateral axis, inclinations, curvature."""

    height_m: float
    normal: Vec3  # unit snow normal in W
    tangent: Vec3  # unit heading direction in the snow plane, in W
    lateral: Vec3  # normal x tangent (left), in W
    pitch_rad: float  # downhill inclination along the heading (positive: going down)
    phi_rad: float  # local lateral inclination (positive: the left side is higher)
    normal_curvature_1pm: float  # curvature of the surface along the heading (positive: concave)


class Terrain:
    """A regular height grid with bilinear queries; x in [0, length], y in [-width/2, width/2]."""

    def __init__(self, spec: SlopeSpec, cell_m: float, seed: int) -> None:
        self.spec = spec
        self.cell_m = cell_m
        nx = max(2, math.ceil(spec.length_m / cell_m) + 1)
        ny = max(2, math.ceil(spec.width_m / cell_m) + 1)
        self.xs = np.linspace(0.0, spec.length_m, nx)
        self.ys = np.linspace(-spec.width_m / 2.0, spec.width_m / 2.0, ny)
        self.dx = float(self.xs[1] - self.xs[0])
        self.dy = float(self.ys[1] - self.ys[0])
        X, Y = np.meshgrid(self.xs, self.ys, indexing="ij")
        self.heights = self._build(X, Y, np.random.default_rng(seed))
        gx, gy = (np.asarray(g, dtype=float) for g in np.gradient(self.heights, self.dx, self.dy, edge_order=2))
        self._gx: FloatArray = gx
        self._gy: FloatArray = gy
        gxx, gxy = (np.asarray(g, dtype=float) for g in np.gradient(gx, self.dx, self.dy, edge_order=2))
        gyy = np.asarray(np.gradient(gy, self.dx, self.dy, edge_order=2)[1], dtype=float)
        self._gxx: FloatArray = gxx
        self._gxy: FloatArray = gxy
        self._gyy: FloatArray = gyy
        # scalar queries (``local_frame``): grid origin and index limits, and the last cell's corner values
        self._x0 = float(self.xs[0])
        self._y0 = float(self.ys[0])
        self._fx_max = len(self.xs) - 1.000001
        self._fy_max = len(self.ys) - 1.000001
        self._cell: tuple[tuple[int, int], list[tuple[float, float, float, float]]] = ((-1, -1), [])

    # ---- construction -----------------------------------------------------------------
    def _build(self, X: FloatArray, Y: FloatArray, rng: np.random.Generator) -> FloatArray:
        spec = self.spec
        profile = spec.profile or ((0.0, spec.angle_deg), (spec.length_m, spec.angle_deg))
        px = np.array([p[0] for p in profile], dtype=float)
        pa = np.radians(np.array([p[1] for p in profile], dtype=float))
        xs = self.xs
        # h(x) = -integral tan(angle(x)) dx, angle piecewise linear in x (trapezoid on a fine grid)
        fine = np.linspace(0.0, spec.length_m, max(2, 20 * len(xs)))
        slope = np.tan(np.interp(fine, px, pa))
        h_fine = -np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(fine))])
        h_x = np.interp(xs, fine, h_fine)
        heights = h_x[:, None] + Y * math.tan(math.radians(spec.cross_angle_deg))
        if spec.bump_amplitude_m > 0.0:
            heights = heights + self._bumps(X, Y, rng)
        return np.asarray(heights, dtype=float)

    def _bumps(self, X: FloatArray, Y: FloatArray, rng: np.random.Generator) -> FloatArray:
        """Smooth seeded bumps: a sum of plane waves of about the given wavelength, RMS = amplitude."""
        n = 12
        lam = self.spec.bump_wavelength_m * rng.uniform(0.7, 1.4, n)
        ang = rng.uniform(0.0, 2.0 * math.pi, n)
        phase = rng.uniform(0.0, 2.0 * math.pi, n)
        k = 2.0 * math.pi / lam
        z = np.zeros_like(X)
        for i in range(n):
            z += np.cos(k[i] * (math.cos(ang[i]) * X + math.sin(ang[i]) * Y) + phase[i])
        return np.asarray(self.spec.bump_amplitude_m * z * math.sqrt(2.0 / n), dtype=float)

    # ---- queries ------------------------------------------------------------------------
    def _interp(self, grid: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
        fx = np.clip((np.asarray(x, dtype=float) - self.xs[0]) / self.dx, 0.0, len(self.xs) - 1.000001)
        fy = np.clip((np.asarray(y, dtype=float) - self.ys[0]) / self.dy, 0.0, len(self.ys) - 1.000001)
        i = fx.astype(np.int64)
        j = fy.astype(np.int64)
        tx = fx - i
        ty = fy - j
        g00 = grid[i, j]
        g10 = grid[i + 1, j]
        g01 = grid[i, j + 1]
        g11 = grid[i + 1, j + 1]
        return np.asarray((g00 * (1 - tx) + g10 * tx) * (1 - ty) + (g01 * (1 - tx) + g11 * tx) * ty)

    def height(self, x: FloatArray | float, y: FloatArray | float) -> FloatArray:
        return self._interp(self.heights, np.asarray(x, dtype=float), np.asarray(y, dtype=float))

    def gradient(self, x: FloatArray | float, y: FloatArray | float) -> tuple[FloatArray, FloatArray]:
        xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        return self._interp(self._gx, xa, ya), self._interp(self._gy, xa, ya)

    def normal(self, x: FloatArray | float, y: FloatArray | float) -> FloatArray:
        """Unit normals, shape (..., 3)."""
        gx, gy = self.gradient(x, y)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        return np.asarray(n / np.linalg.norm(n, axis=-1, keepdims=True))

    def inclination_rad(self, x: FloatArray | float, y: FloatArray | float) -> FloatArray:
        """Angle of the snow plane to the horizontal (the fall-line slope)."""
        gx, gy = self.gradient(x, y)
        return np.asarray(np.arctan(np.hypot(gx, gy)))

    def local_frame(self, x: float, y: float, heading_rad: float) -> LocalFrame:
        """The skier frame's axes and the snow's local inclinations at (x, y) for a heading."""
        fx = min(max((x - self._x0) / self.dx, 0.0), self._fx_max)
        fy = min(max((y - self._y0) / self.dy, 0.0), self._fy_max)
        i, j = int(fx), int(fy)
        tx, ty = fx - i, fy - j
        w00, w10, w01, w11 = (1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty
        # the skier stays in one cell for many ticks: its corner values are read from the grids once
        if self._cell[0] != (i, j):
            self._cell = ((i, j), [(float(g[i, j]), float(g[i + 1, j]), float(g[i, j + 1]), float(g[i + 1, j + 1]))
                                   for g in (self.heights, self._gx, self._gy, self._gxx, self._gxy, self._gyy)])
        (h00, h10, h01, h11), (x00, x10, x01, x11), (y00, y10, y01, y11), \
            (a00, a10, a01, a11), (b00, b10, b01, b11), (c00, c10, c01, c11) = self._cell[1]
        h = w00 * h00 + w10 * h10 + w01 * h01 + w11 * h11
        gx = w00 * x00 + w10 * x10 + w01 * x01 + w11 * x11
        gy = w00 * y00 + w10 * y10 + w01 * y01 + w11 * y11
        hxx = w00 * a00 + w10 * a10 + w01 * a01 + w11 * a11
        hxy = w00 * b00 + w10 * b10 + w01 * b01 + w11 * b11
        hyy = w00 * c00 + w10 * c10 + w01 * c01 + w11 * c11
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        nrm = math.sqrt(gx * gx + gy * gy + 1.0)
        m = gx * c + gy * s  # height change per horizontal metre along the heading
        tn = math.sqrt(1.0 + m * m)
        n0, n1, n2 = -gx / nrm, -gy / nrm, 1.0 / nrm
        t0, t1, t2 = c / tn, s / tn, m / tn
        l2 = n0 * t1 - n1 * t0
        lateral = (n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, l2)
        pitch = math.atan(-m)
        phi = math.asin(max(-1.0, min(1.0, l2)))
        # normal curvature along the heading: second directional derivative over (1 + m^2)^(3/2),
        # scaled by the normal's vertical component (Euler's formula for a graph surface)
        h_ss = hxx * c * c + 2.0 * hxy * c * s + hyy * s * s
        kn = h_ss / (tn**2) / nrm
        return LocalFrame(height_m=h, normal=(n0, n1, n2), tangent=(t0, t1, t2), lateral=lateral, pitch_rad=pitch,
                          phi_rad=phi, normal_curvature_1pm=kn)

    # ---- the render mesh ----------------------------------------------------------------
    def mesh_tiles(self, tile_m: float, stride: int = 1) -> list[tuple[FloatArray, NDArray[np.int32],
                                                                     tuple[float, float, float, float]]]:
        """The grid cut into square tiles (vertices, triangle indices, bounds x0, x1, y0, y1).

        The vertices are the grid nodes themselves: the rendered snow is the physics surface. With
        ``stride`` k > 1 a tile keeps every k-th node (and its last row and column, so neighbouring
        tiles meet at shared nodes): the level of detail for distant tiles, where a 1 m cell is
        smaller than a pixel.
        """
        step = max(1, round(tile_m / self.dx))
        stepy = max(1, round(tile_m / self.dy))
        tiles = []
        for i0 in range(0, len(self.xs) - 1, step):
            i1 = min(i0 + step, len(self.xs) - 1)
            ii = np.unique(np.append(np.arange(i0, i1, stride), i1))
            for j0 in range(0, len(self.ys) - 1, stepy):
                j1 = min(j0 + stepy, len(self.ys) - 1)
                jj = np.unique(np.append(np.arange(j0, j1, stride), j1))
                X, Y = np.meshgrid(self.xs[ii], self.ys[jj], indexing="ij")
                Z = self.heights[np.ix_(ii, jj)]
                verts = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
                nx, ny = len(ii), len(jj)
                a, b = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
                v00 = (a * ny + b).ravel()
                v10 = v00 + ny
                # counter-clockwise seen from above (normals up)
                tris = np.stack([v00, v10, v00 + 1, v00 + 1, v10, v10 + 1], axis=-1).ravel().astype(np.int32)
                tiles.append((verts, tris, (float(self.xs[i0]), float(self.xs[i1]), float(self.ys[j0]),
                                            float(self.ys[j1]))))
        return tiles
