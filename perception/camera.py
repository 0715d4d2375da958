"""Camera geometry: pinhole intrinsics, projection S -> pixels, pixel rays, the local snow plane.

The intrinsics are the ones of ``autoski.foundation.records.CameraConfig`` (the simulator renders with the same
numbers): u = fx X/Z + cx, v = fy Y/Z + cy in the OpenCV optical frame C (x right, y down, z forward),
pixel centres at integer coordinates. The camera pose in the skier frame S comes from the observation
(``messages.CameraPose``); the local snow plane is z_S = 0.

Two interfaces: vectorised numpy functions on (N, 3) / (N, 2) arrays (``PinholeCamera``), and
``FrameGeometry``, plain-float helpers for one frame, used per blob by the detector where numpy's per-call
overhead would dominate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from autoski.foundation.records import CameraConfig
from perception.messages import CameraPose, GateTrack, Pose2D, Vec2, Vec3

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def rotation_matrix(pose: CameraPose) -> FloatArray:
    """The 3x3 rotation C -> S of ``pose`` as an array."""
    return np.asarray(pose.rotation_s_c, dtype=np.float64)


def mounted_camera_pose(pivot_height_m: float, pivot_to_camera_m: float, pitch_down_rad: float,
                        lean_rad: float = 0.0) -> CameraPose:
    """Camera on a trunk that leans about the S x axis (positive: to the left) at ``pivot_height_m``.

    With zero lean the optical axis points along +x_S, pitched down by ``pitch_down_rad``, image x to -y_S.
    """
    sp, cp = math.sin(pitch_down_rad), math.cos(pitch_down_rad)
    r0 = np.array([[0.0, -sp, cp], [-1.0, 0.0, 0.0], [0.0, -cp, -sp]])  # columns: x_c, y_c, z_c in S
    sl, cl = math.sin(lean_rad), math.cos(lean_rad)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cl, -sl], [0.0, sl, cl]])
    rot = rx @ r0
    pos = np.array([0.0, 0.0, pivot_height_m]) + rx @ np.array([0.0, 0.0, pivot_to_camera_m])
    return CameraPose(
        (float(pos[0]), float(pos[1]), float(pos[2])),
        tuple(tuple(float(v) for v in row) for row in rot),  # type: ignore[arg-type]
    )


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of the trunk camera and vectorised projection / back-projection."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    @staticmethod
    def from_config(cfg: CameraConfig) -> PinholeCamera:
        return PinholeCamera(cfg.width_px, cfg.height_px, cfg.fx_px, cfg.fy_px, cfg.cx_px, cfg.cy_px)

    def project_camera(self, points_c: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Pixels (N, 2) and depths Z (N,) of points (N, 3) in C; pixels of points with Z <= 0 are NaN."""
        p = np.atleast_2d(np.asarray(points_c, dtype=np.float64))
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(z > 0.0, 1.0 / z, np.nan)
        uv = np.empty((p.shape[0], 2))
        uv[:, 0] = self.fx_px * p[:, 0] * inv + self.cx_px
        uv[:, 1] = self.fy_px * p[:, 1] * inv + self.cy_px
        return uv, z

    def project(self, pose: CameraPose, points_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Pixels (N, 2) and depths (N,) of points (N, 3) given in S."""
        rot = rotation_matrix(pose)
        p = np.atleast_2d(np.asarray(points_s, dtype=np.float64)) - np.asarray(pose.position_s_m)
        return self.project_camera(p @ rot)  # (R^T p^T)^T = p R

    def track_pixels(self, pose: CameraPose, odometry: Pose2D,
                     tracks: Sequence[GateTrack]) -> list[tuple[int, float, float]]:
        """(id, u, v) of each track's centre on the ground in front of the camera: the tracks (in W, the
        odometry's frame) drawn back into the image they came from (video and Rerun overlays)."""
        pixels: list[tuple[int, float, float]] = []
        for t in tracks:
            sx, sy = odometry.to_skier(t.center_w_m)
            uv, depth = self.project(pose, np.array([[sx, sy, 0.0]]))
            if depth[0] > 0.0:
                pixels.append((t.track_id, float(uv[0, 0]), float(uv[0, 1])))
        return pixels

    def rays_camera(self, uv: FloatArray) -> FloatArray:
        """Unit ray directions (N, 3) in C through pixels (N, 2)."""
        q = np.atleast_2d(np.asarray(uv, dtype=np.float64))
        d = np.empty((q.shape[0], 3))
        d[:, 0] = (q[:, 0] - self.cx_px) / self.fx_px
        d[:, 1] = (q[:, 1] - self.cy_px) / self.fy_px
        d[:, 2] = 1.0
        return d / np.linalg.norm(d, axis=1, keepdims=True)  # type: ignore[no-any-return]

    def rays(self, pose: CameraPose, uv: FloatArray) -> FloatArray:
        """Unit ray directions (N, 3) in S through pixels (N, 2)."""
        return self.rays_camera(uv) @ rotation_matrix(pose).T

    def in_image(self, uv: FloatArray, margin_px: float = 0.0) -> BoolArray:
        """Pixels inside the image by at least ``margin_px`` (NaN pixels are outside)."""
        q = np.atleast_2d(np.asarray(uv, dtype=np.float64))
        with np.errstate(invalid="ignore"):
            ok = ((q[:, 0] >= -0.5 + margin_px) & (q[:, 0] <= self.width_px - 0.5 - margin_px)
                  & (q[:, 1] >= -0.5 + margin_px) & (q[:, 1] <= self.height_px - 0.5 - margin_px))
        return ok

    def pixels_to_plane(self, pose: CameraPose, uv: FloatArray,
                        height_m: float = 0.0) -> tuple[FloatArray, BoolArray]:
        """Points (N, 3) in S where the rays through ``uv`` meet the plane z_S = height_m, and a hit mask
        (the ray goes toward the plane, in front of the camera); missed rows are NaN."""
        d = self.rays(pose, uv)
        return intersect_plane(np.asarray(pose.position_s_m, dtype=np.float64), d, height_m)

    def ground_range_from_height(self, apparent_height_px: float, true_height_m: float) -> float:
        """Depth (m along the optical axis) of an upright object of ``true_height_m`` spanning
        ``apparent_height_px`` rows near the image centre: the fallback range of a panel."""
        if apparent_height_px <= 0.0:
            return math.inf
        return self.fy_px * true_height_m / apparent_height_px


def intersect_plane(origin_s_m: FloatArray, rays_s: FloatArray, height_m: float = 0.0) -> tuple[FloatArray, BoolArray]:
    """Intersections of rays from ``origin_s_m`` with the plane z_S = height_m (see ``pixels_to_plane``)."""
    d = np.atleast_2d(rays_s)
    dz = d[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (height_m - origin_s_m[2]) / dz
    hit = np.isfinite(lam) & (lam > 0.0)
    pts = origin_s_m + np.where(hit, lam, np.nan)[:, None] * d
    return pts, hit


class FrameGeometry:
    """Plain-float projection helpers for one camera pose (fast per-blob arithmetic in the detector)."""

    __slots__ = ("cx", "cy", "fx", "fy", "ox", "oy", "oz", "r", "up", "xh", "yh")

    def __init__(self, camera: PinholeCamera, pose: CameraPose) -> None:
        self.fx, self.fy, self.cx, self.cy = camera.fx_px, camera.fy_px, camera.cx_px, camera.cy_px
        self.r = tuple(float(v) for row in pose.rotation_s_c for v in row)  # row-major R_s_c
        self.ox, self.oy, self.oz = (float(v) for v in pose.position_s_m)
        # gravity up in S and the horizontal heading frame: xh the skis' direction levelled, yh = up x xh
        ux, uy, uz = (float(v) for v in pose.up_s)
        n = math.sqrt(ux * ux + uy * uy + uz * uz)
        if not n > 0.5 or uz / n < 0.5:
            raise ValueError(f"camera pose: implausible gravity up {pose.up_s} (S's z is the snow normal)")
        ux, uy, uz = ux / n, uy / n, uz / n
        self.up: Vec3 = (ux, uy, uz)
        hx, hy, hz = 1.0 - ux * ux, -ux * uy, -ux * uz  # x_S minus its component along up
        m = math.sqrt(hx * hx + hy * hy + hz * hz)
        self.xh: Vec3 = (hx / m, hy / m, hz / m)
        self.yh: Vec3 = (uy * self.xh[2] - uz * self.xh[1], uz * self.xh[0] - ux * self.xh[2],
                         ux * self.xh[1] - uy * self.xh[0])

    def level(self, x: float, y: float, z: float) -> Vec2:
        """Horizontal offsets (along the levelled heading, to its left) of a point of S from the S origin."""
        xh, yh = self.xh, self.yh
        return (x * xh[0] + y * xh[1] + z * xh[2], x * yh[0] + y * yh[1] + z * yh[2])

    def unlevel(self, gx: float, gy: float) -> Vec3:
        """The point of the snow plane z_S = 0 whose horizontal offsets (``level``) are (gx, gy)."""
        xh, yh, up = self.xh, self.yh, self.up
        t = -(gx * xh[2] + gy * yh[2]) / up[2]
        return (gx * xh[0] + gy * yh[0] + t * up[0], gx * xh[1] + gy * yh[1] + t * up[1], 0.0)

    def foot(self, x: float, y: float, z: float, height_m: float) -> Vec3:
        """The point ``height_m`` below (x, y, z) along gravity."""
        up = self.up
        return (x - height_m * up[0], y - height_m * up[1], z - height_m * up[2])

    def ray(self, u: float, v: float) -> Vec3:
        """Unit ray in S through pixel (u, v)."""
        a = (u - self.cx) / self.fx
        b = (v - self.cy) / self.fy
        r = self.r
        dx = r[0] * a + r[1] * b + r[2]
        dy = r[3] * a + r[4] * b + r[5]
        dz = r[6] * a + r[7] * b + r[8]
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        return (dx / n, dy / n, dz / n)

    def to_camera(self, x: float, y: float, z: float) -> Vec3:
        """A point of S in C."""
        r = self.r
        px, py, pz = x - self.ox, y - self.oy, z - self.oz
        return (r[0] * px + r[3] * py + r[6] * pz, r[1] * px + r[4] * py + r[7] * pz,
                r[2] * px + r[5] * py + r[8] * pz)

    def project(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """(u, v, depth) of a point of S; u, v are NaN behind the camera."""
        cx_, cy_, cz_ = self.to_camera(x, y, z)
        if cz_ <= 1e-9:
            return (math.nan, math.nan, cz_)
        return (self.fx * cx_ / cz_ + self.cx, self.fy * cy_ / cz_ + self.cy, cz_)

    def image_direction(self, x: float, y: float, z: float, dx: float, dy: float, dz: float) -> Vec2:
        """Pixel displacement per metre moved along (dx, dy, dz) in S from the point (x, y, z)."""
        X, Y, Z = self.to_camera(x, y, z)
        r = self.r
        ex, ey, ez = r[0] * dx + r[3] * dy + r[6] * dz, r[1] * dx + r[4] * dy + r[7] * dz, \
            r[2] * dx + r[5] * dy + r[8] * dz
        iz = 1.0 / Z
        return (self.fx * (ex - X * iz * ez) * iz, self.fy * (ey - Y * iz * ez) * iz)

    def at_height(self, ray: Vec3, height_m: float) -> float:
        """Ray parameter (m from the camera) where ``ray`` reaches z_S = height_m; inf if never."""
        dz = ray[2]
        if abs(dz) < 1e-12:
            return math.inf
        lam = (height_m - self.oz) / dz
        return lam if lam > 0.0 else math.inf

    def point(self, ray: Vec3, lam: float) -> Vec3:
        return (self.ox + lam * ray[0], self.oy + lam * ray[1], self.oz + lam * ray[2])
