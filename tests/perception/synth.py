"""Synthetic trunk-camera frames for the perception tests (OpenCV drawing, no pybullet).

Draws the scene of DESIGN.md section 4 with perception's own camera projection, so that the labels
are exact: snow below the horizon (shaded), a gradient sky above, gates (two 4 cm poles, 0.5 x 0.75 m
panels from 1.0 m, hanging toward the other pole, red/blue), rocks (the simulator's domes), trees and
skier-like distractors.
Polygons are painted far to near at 4x resolution and area-averaged down (anti-aliasing), then the
optional degradations: exposure gain, Gaussian blur, pixel noise, occluding patches.

The world is flat (z_W = 0), so S is W rotated by the heading about z. Everything is deterministic given
the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from perception.camera import PinholeCamera, mounted_camera_pose
from perception.messages import CameraPose, GateColor, ObstacleKind, Pose2D
from perception.metrics import GateTruth, ObstacleTruth

SNOW = (0.93, 0.95, 1.0)
SKY_LOW = (0.82, 0.87, 0.95)
SKY_HIGH = (0.62, 0.74, 0.93)
RED = (0.85, 0.10, 0.10)
BLUE = (0.10, 0.20, 0.85)
ROCK = (0.35, 0.30, 0.25)
TREE = (0.10, 0.35, 0.12)
DARK = (0.15, 0.15, 0.17)

SS = 4  # supersampling factor
PIVOT_HEIGHT_M = 0.46
PIVOT_TO_CAMERA_M = 0.53
PITCH_DOWN_RAD = math.radians(12.0)


@dataclass(frozen=True)
class Gate:
    x_m: float
    y_m: float
    width_m: float
    color: GateColor


@dataclass(frozen=True)
class Obstacle:
    x_m: float
    y_m: float
    radius_m: float
    kind: ObstacleKind


@dataclass(frozen=True)
class Distractor:
    x_m: float
    y_m: float
    color: GateColor
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class Scene:
    gates: tuple[Gate, ...]
    obstacles: tuple[Obstacle, ...] = ()
    distractors: tuple[Distractor, ...] = ()


@dataclass(frozen=True)
class Degradation:
    noise_sigma: float = 0.0  # in 0..1 units per channel
    exposure: float = 1.0
    blur_sigma_px: float = 0.0
    occluders_px: tuple[tuple[int, int, int, int], ...] = ()  # (u0, v0, u1, v1) painted grey


@dataclass(frozen=True)
class FrameTruth:
    gates: tuple[GateTruth, ...]
    obstacles: tuple[ObstacleTruth, ...]
    panel_boxes_px: dict[int, list[tuple[float, float, float, float]]] = field(default_factory=dict)


def camera_pose(lean_rad: float = 0.0) -> CameraPose:
    return mounted_camera_pose(PIVOT_HEIGHT_M, PIVOT_TO_CAMERA_M, PITCH_DOWN_RAD, lean_rad)


def slalom_scene(n_gates: int = 10, spacing_m: float = 13.0, offset_m: float = 2.0, width_m: float = 4.0,
                 first_x_m: float = 15.0, n_distractors: int = 0, n_obstacles: int = 0,
                 rng: np.random.Generator | None = None,
                 obstacle_y_m: tuple[float, float] = (5.0, 7.5)) -> Scene:
    """Gates alternating red/blue at +-offset_m; distractors and obstacles beside the course."""
    gates = tuple(Gate(first_x_m + i * spacing_m, offset_m * (1 if i % 2 == 0 else -1), width_m,
                       GateColor.RED if i % 2 == 0 else GateColor.BLUE) for i in range(n_gates))
    rng = rng or np.random.default_rng(0)
    distractors = []
    for k in range(n_distractors):
        x = first_x_m + (k % n_gates + 0.5) * spacing_m + rng.uniform(-3, 3)
        side = 1 if k % 2 == 0 else -1
        y = side * rng.uniform(6.5, 9.0)
        distractors.append(Distractor(x, y, GateColor.RED if k % 3 else GateColor.BLUE, rng.uniform(-0.5, 0.5)))
    obstacles = []
    for k in range(n_obstacles):
        x = first_x_m + (k % n_gates + 0.5) * spacing_m + rng.uniform(-2, 2)
        side = 1 if k % 2 else -1
        kind = ObstacleKind.ROCK if k % 3 != 2 else ObstacleKind.TREE
        obstacles.append(Obstacle(x, side * rng.uniform(*obstacle_y_m), rng.uniform(0.3, 0.8), kind))
    return Scene(gates, tuple(obstacles), tuple(distractors))


def slalom_line(scene: Scene, spacing_m: float = 13.0, offset_m: float = 2.0,
                first_x_m: float = 15.0) -> Callable[[float], tuple[float, float, float]]:
    """x -> (y, heading, curvature) of a line through the gate centres."""
    k = math.pi / spacing_m

    def line(x: float) -> tuple[float, float, float]:
        y = offset_m * math.cos(k * (x - first_x_m))
        dy = -offset_m * k * math.sin(k * (x - first_x_m))
        ddy = -offset_m * k * k * math.cos(k * (x - first_x_m))
        return y, math.atan(dy), ddy / (1 + dy * dy) ** 1.5

    return line


def skier_at(line: Callable[[float], tuple[float, float, float]], x_m: float,
             lean_per_curvature: float = 3.0) -> tuple[Pose2D, CameraPose]:
    y, heading, kappa = line(x_m)
    lean = max(-0.6, min(0.6, lean_per_curvature * kappa))
    return Pose2D(x_m, y, heading), camera_pose(lean)


# ----------------------------------------------------------------------------------------------------


class _Painter:
    def __init__(self, camera: PinholeCamera, cam: CameraPose, skier: Pose2D) -> None:
        self.camera = camera
        self.rot = np.asarray(cam.rotation_s_c, dtype=np.float64)
        self.pos = np.asarray(cam.position_s_m, dtype=np.float64)
        self.skier = skier
        self.items: list[tuple[float, npt.NDArray[np.float64], tuple[float, float, float]]] = []

    def to_s(self, pts_w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        c, s = math.cos(self.skier.heading_rad), math.sin(self.skier.heading_rad)
        dx = pts_w[:, 0] - self.skier.x_m
        dy = pts_w[:, 1] - self.skier.y_m
        return np.stack([c * dx + s * dy, -s * dx + c * dy, pts_w[:, 2]], axis=1)

    def to_cam(self, pts_w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return (self.to_s(pts_w) - self.pos) @ self.rot

    def add_polygon(self, pts_w: npt.NDArray[np.float64], color: tuple[float, float, float]) -> None:
        pc = _clip_near(self.to_cam(pts_w), 0.05)
        if len(pc) < 3:
            return
        self.items.append((float(np.mean(pc[:, 2])), pc, color))

    def add_hull(self, pts_w: npt.NDArray[np.float64], color: tuple[float, float, float]) -> None:
        pc = self.to_cam(pts_w)
        if np.any(pc[:, 2] < 0.05):
            return
        self.items.append((float(np.mean(pc[:, 2])), -pc, color))  # negative: hull marker

    def paint(self, img: npt.NDArray[np.float64]) -> None:
        cam = self.camera
        for _, pc, color in sorted(self.items, key=lambda it: -it[0]):
            hull = pc[0, 2] < 0
            p = -pc if hull else pc
            u = cam.fx_px * p[:, 0] / p[:, 2] + cam.cx_px
            v = cam.fy_px * p[:, 1] / p[:, 2] + cam.cy_px
            pts = np.stack([(u + 0.5) * SS - 0.5, (v + 0.5) * SS - 0.5], axis=1)
            pts = np.clip(pts, -1e5, 1e5)
            if hull:
                pts = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2).astype(np.float64)
            ipts = np.round(_shrink(pts, 0.5) * 16).astype(np.int32)
            cv2.fillConvexPoly(img, ipts.reshape(-1, 1, 2), color, lineType=cv2.LINE_8, shift=4)


def _shrink(pts: npt.NDArray[np.float64], delta: float) -> npt.NDArray[np.float64]:
    """Move the edges of a convex polygon inward by ``delta`` (fillConvexPoly paints about half a pixel
    beyond the true edges)."""
    n = len(pts)
    if n < 3:
        return pts
    x, y = pts[:, 0], pts[:, 1]
    area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    if abs(area2) < 1e-9:
        return pts
    sign = 1.0 if area2 > 0 else -1.0
    e = np.roll(pts, -1, axis=0) - pts  # edge i: from vertex i to i+1
    ln = np.linalg.norm(e, axis=1, keepdims=True)
    ln[ln < 1e-12] = 1.0
    inward = sign * np.stack([-e[:, 1], e[:, 0]], axis=1) / ln
    n_prev = np.roll(inward, 1, axis=0)  # edge ending at vertex i
    denom = 1.0 + np.sum(inward * n_prev, axis=1, keepdims=True)
    denom[denom < 0.2] = 0.2
    return pts + delta * (inward + n_prev) / denom  # type: ignore[no-any-return]


def _clip_near(pc: npt.NDArray[np.float64], z_near: float) -> npt.NDArray[np.float64]:
    out = []
    n = len(pc)
    for i in range(n):
        a, b = pc[i], pc[(i + 1) % n]
        ina, inb = a[2] >= z_near, b[2] >= z_near
        if ina:
            out.append(a)
        if ina != inb:
            t = (z_near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.asarray(out).reshape(-1, 3)


def _shade(color: tuple[float, float, float], k: float) -> tuple[float, float, float]:
    return (color[0] * k, color[1] * k, color[2] * k)


def _pole_quad(painter: _Painter, x: float, y: float, height: float, radius: float) -> npt.NDArray[np.float64]:
    cam_w = _camera_world(painter)
    dx, dy = x - cam_w[0], y - cam_w[1]
    n = math.hypot(dx, dy) or 1.0
    px, py = -dy / n * radius, dx / n * radius
    return np.array([[x - px, y - py, 0.0], [x + px, y + py, 0.0], [x + px, y + py, height],
                     [x - px, y - py, height]])


def _camera_world(painter: _Painter) -> tuple[float, float]:
    c, s = math.cos(painter.skier.heading_rad), math.sin(painter.skier.heading_rad)
    return (painter.skier.x_m + c * painter.pos[0] - s * painter.pos[1],
            painter.skier.y_m + s * painter.pos[0] + c * painter.pos[1])


def _box(x: float, y: float, z0: float, z1: float, sx: float, sy: float, yaw: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    pts = []
    for ex in (-0.5, 0.5):
        for ey in (-0.5, 0.5):
            for z in (z0, z1):
                pts.append([x + c * ex * sx - s * ey * sy, y + s * ex * sx + c * ey * sy, z])
    return np.asarray(pts)


def _background(camera: PinholeCamera, cam: CameraPose) -> npt.NDArray[np.float64]:
    H, W = camera.height_px, camera.width_px
    uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    rays_c = np.stack([(uu - camera.cx_px) / camera.fx_px, (vv - camera.cy_px) / camera.fy_px, np.ones_like(uu)], -1)
    rays = rays_c @ np.asarray(cam.rotation_s_c).T
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    dz = rays[..., 2]
    img = np.empty((H, W, 3))
    ground = dz < -1e-4
    with np.errstate(divide="ignore"):
        dist = np.where(ground, cam.position_s_m[2] / np.maximum(-dz, 1e-4), 0.0)
    shade = 0.86 + 0.06 * np.exp(-dist / 15.0) + 0.02 * np.sin(dist * 1.3) * np.exp(-dist / 25.0)
    elev = np.clip(dz / 0.6, 0.0, 1.0)
    for ch in range(3):
        sky = SKY_LOW[ch] * (1 - elev) + SKY_HIGH[ch] * elev
        img[..., ch] = np.where(ground, SNOW[ch] * shade, sky)
    return img


def render(camera: PinholeCamera, cam: CameraPose, skier: Pose2D, scene: Scene,
           degradation: Degradation = Degradation(), rng: np.random.Generator | None = None,
           max_range_m: float = 60.0) -> tuple[npt.NDArray[np.uint8], FrameTruth]:
    """An RGB uint8 frame and its truth (gates and obstacles in S; panel boxes in pixels)."""
    painter = _Painter(camera, cam, skier)
    cam_w = _camera_world(painter)
    for g in scene.gates:
        if math.hypot(g.x_m - cam_w[0], g.y_m - cam_w[1]) > max_range_m:
            continue
        col = RED if g.color is GateColor.RED else BLUE
        for sign in (1, -1):
            py = g.y_m + sign * 0.5 * g.width_m
            painter.add_polygon(_pole_quad(painter, g.x_m, py, 1.8, 0.02), _shade(col, 0.8))
            y_in = py - sign * 0.5
            painter.add_polygon(np.array([[g.x_m - 0.01, py, 1.0], [g.x_m - 0.01, y_in, 1.0],
                                          [g.x_m - 0.01, y_in, 1.75], [g.x_m - 0.01, py, 1.75]]), _shade(col, 0.9))
    for o in scene.obstacles:
        if math.hypot(o.x_m - cam_w[0], o.y_m - cam_w[1]) > max_range_m:
            continue
        ang = np.linspace(0, 2 * math.pi, 24, endpoint=False)
        if o.kind is ObstacleKind.ROCK:
            # the simulator's dome (sim/scene.py): rings at r (snow) and 0.7 r (0.7 H) and an apex at H = 0.5 m,
            # sunk 5 cm into the snow
            pts = [[o.x_m + 0.957 * o.radius_m * math.cos(a), o.y_m + 0.957 * o.radius_m * math.sin(a), 0.0]
                   for a in ang]
            pts += [[o.x_m + 0.7 * o.radius_m * math.cos(a), o.y_m + 0.7 * o.radius_m * math.sin(a), 0.30]
                    for a in ang]
            pts.append([o.x_m, o.y_m, 0.45])
            painter.add_hull(np.asarray(pts), _shade(ROCK, 0.95))
        else:
            pts = [[o.x_m + o.radius_m * math.cos(a), o.y_m + o.radius_m * math.sin(a), 0.0] for a in ang]
            pts.append([o.x_m, o.y_m, 2.0])
            painter.add_hull(np.asarray(pts), _shade(TREE, 0.95))
    for d in scene.distractors:
        if math.hypot(d.x_m - cam_w[0], d.y_m - cam_w[1]) > max_range_m:
            continue
        col = RED if d.color is GateColor.RED else BLUE
        painter.add_hull(_box(d.x_m, d.y_m, 0.0, 0.8, 0.3, 0.4, d.yaw_rad), DARK)
        painter.add_hull(_box(d.x_m + 1e-3, d.y_m, 0.8, 1.6, 0.3, 0.4, d.yaw_rad), _shade(col, 0.9))

    bg = _background(camera, cam)
    big = np.ascontiguousarray(np.repeat(np.repeat(bg, SS, axis=0), SS, axis=1))
    painter.paint(big)
    img = cv2.resize(big, (camera.width_px, camera.height_px), interpolation=cv2.INTER_AREA)
    for (u0, v0, u1, v1) in degradation.occluders_px:
        img[max(0, v0):max(0, v1 + 1), max(0, u0):max(0, u1 + 1)] = (0.55, 0.55, 0.58)
    img = img * degradation.exposure
    if degradation.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), degradation.blur_sigma_px)
    if degradation.noise_sigma > 0:
        if rng is None:
            raise ValueError("noise needs a Generator")
        img = img + rng.normal(0.0, degradation.noise_sigma, img.shape)
    out = np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)
    return out, truth(camera, cam, skier, scene)


def truth(camera: PinholeCamera, cam: CameraPose, skier: Pose2D, scene: Scene) -> FrameTruth:
    gates = []
    boxes: dict[int, list[tuple[float, float, float, float]]] = {}
    for gid, g in enumerate(scene.gates):
        poles_w = [(g.x_m, g.y_m + 0.5 * g.width_m), (g.x_m, g.y_m - 0.5 * g.width_m)]
        poles_s = [skier.to_skier(p) for p in poles_w]
        corners = []
        for sign, (px, py) in zip((1, -1), poles_w, strict=True):
            y_in = py - sign * 0.5
            corners += [[px, py, 1.0], [px, y_in, 1.0], [px, y_in, 1.75], [px, py, 1.75]]
        feet = [[p[0], p[1], 0.0] for p in poles_w]
        pts_w = np.asarray(corners + feet)
        c, s = math.cos(skier.heading_rad), math.sin(skier.heading_rad)
        dx, dy = pts_w[:, 0] - skier.x_m, pts_w[:, 1] - skier.y_m
        pts_s = np.stack([c * dx + s * dy, -s * dx + c * dy, pts_w[:, 2]], axis=1)
        uv, z = camera.project(cam, pts_s)
        inside = bool(np.all(z > 0.1) and np.all(camera.in_image(uv, 0.5)))
        if np.all(z > 0.1):
            boxes[gid] = [(float(uv[k:k + 4, 0].min()), float(uv[k:k + 4, 1].min()),
                           float(uv[k:k + 4, 0].max()), float(uv[k:k + 4, 1].max())) for k in (0, 4)]
        gates.append(GateTruth(gid, g.color, poles_s[0], poles_s[1], inside))
    obstacles = []
    for oid, o in enumerate(scene.obstacles):
        cs = skier.to_skier((o.x_m, o.y_m))
        uv, z = camera.project(cam, np.array([[cs[0], cs[1], 0.0], [cs[0], cs[1], 0.5]]))
        obstacles.append(ObstacleTruth(oid, o.kind, cs, o.radius_m,
                                       bool(np.all(z > 0.1) and np.all(camera.in_image(uv, 2.0)))))
    return FrameTruth(tuple(gates), tuple(obstacles), boxes)


def run_poses(scene: Scene, x_start_m: float, x_end_m: float, step_m: float,
              line: Callable[[float], tuple[float, float, float]] | None = None
              ) -> Sequence[tuple[Pose2D, CameraPose]]:
    line = line or slalom_line(scene)
    n = round((x_end_m - x_start_m) / step_m) + 1
    return [skier_at(line, x_start_m + i * step_m) for i in range(n)]
