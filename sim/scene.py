"""The world scene and the trunk camera (DESIGN.md section 4, "World scene and camera"; paper 2.3).

A second pybullet client (DIRECT, TinyRenderer) holds what the camera sees: the terrain mesh (the
physics grid itself, cut into tiles), the gates as ``GateGeometryConfig`` (``perception.gate``, the gate the
detector looks for) describes them (by default two poles 1.8 m high and 4 cm thick, each with a
0.5 m x 0.75 m panel whose bottom edge is 1.0 m above the snow, hanging toward the other pole),
obstacles (rocks and trees), optional red/blue skier-like distractors, and a visual copy of the
robot posed from the dynamics. ``render`` draws the 320x240 view of the camera on top of the
trunk, pitched down, and returns RGB, metric depth and a segmentation mask whose ids map to
labelled objects. Only the terrain tiles the camera can see are drawn (the rest are made
transparent, which TinyRenderer skips); tiles beyond ``sim.render_lod_m`` are drawn from every 2nd
grid node, beyond twice that from every 4th (still the physics grid's nodes, at their heights: a
1 m cell there is smaller than a pixel, and TinyRenderer pays per triangle as well as per pixel).

With ``sim.renderer: egl`` the same scene is drawn by pybullet's EGL plugin (``sim.egl``: OpenGL, on a GPU where
there is one): meshes are written to OBJ files, hidden tiles are moved out of view (EGL puts zero-alpha objects
in the segmentation), the projection is shifted to TinyRenderer's principal point and the background painted
white. The segmentation and depth are TinyRenderer's to a few pixels; the shading is EGL's own.

Camera convention (shared with perception): the optical frame is OpenCV's (x right, y down,
z forward); pixel centres are integers, u = fx X/Z + cx with the principal point of
``CameraConfig`` (TinyRenderer's: (W/2, H/2 - 1)).
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from autoski.foundation.records import CameraConfig, GateGeometryConfig, RobotConfig, SkiConfig
from sim.bullet import pb
from sim.conditions import Conditions, Surface
from sim.config import SimConfig
from sim.course import Course
from sim.egl import box_mesh, load_egl_plugin, quiet_c_output, release_egl_plugin, write_obj
from sim.robot_model import LINK_NAMES, RobotGeometry, robot_urdf
from sim.terrain import Terrain
from sim.weather import PanelGeometry, PanelWind, SkierPath, skier_paths, skier_position

GATE_RGBA = {"red": (0.85, 0.10, 0.10, 1.0), "blue": (0.10, 0.20, 0.85, 1.0)}
SNOW_RGBA = (0.93, 0.95, 1.0, 1.0)
HIDDEN_SNOW_RGBA = (0.93, 0.95, 1.0, 0.0)  # zero alpha: TinyRenderer skips the object
LOD_STRIDES = (1, 2, 4)  # grid nodes kept per terrain level of detail
ROCK_RGBA = (0.35, 0.30, 0.25, 1.0)
TREE_RGBA = (0.10, 0.35, 0.12, 1.0)
DARK_RGBA = (0.15, 0.15, 0.18, 1.0)
EGL_HIDDEN_OFFSET = (0.0, 0.0, -1.0e5)  # where EGL's hidden tiles go (it draws zero alpha into the segmentation)


class LabelKind(Enum):
    TERRAIN = "terrain"
    POLE = "pole"
    PANEL = "panel"
    OBSTACLE = "obstacle"
    DISTRACTOR = "distractor"
    ROBOT = "robot"


@dataclass(frozen=True)
class Label:
    kind: LabelKind
    index: int  # gate, obstacle or distractor index (-1 for terrain and robot)
    part: int = 0  # pole 0 = left (+y), 1 = right


@dataclass(frozen=True)
class CameraView:
    """Camera optical frame (OpenCV axes) in W: position and rotation matrix (columns = camera axes in W)."""

    position_w: NDArray[np.float64]
    rotation_w: NDArray[np.float64]

    def quaternion_xyzw(self) -> tuple[float, float, float, float]:
        return rotation_to_quaternion(self.rotation_w)


@dataclass(frozen=True)
class Image:
    rgb: NDArray[np.uint8]  # (H, W, 3)
    depth_m: NDArray[np.float32]  # (H, W) distance along the optical axis
    segmentation: NDArray[np.int32]  # (H, W) pybullet body ids, -1 for background


def rotation_to_quaternion(r: NDArray[np.float64] | Sequence[Sequence[float]]) -> tuple[float, float, float, float]:
    """Rotation matrix (an array or its rows as plain floats) to (x, y, z, w), w >= 0."""
    rows = r.tolist() if isinstance(r, np.ndarray) else r
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rows
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        x, y, z, w = (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s
    elif r00 > r11 and r00 > r22:
        s = math.sqrt(1.0 + r00 - r11 - r22) * 2.0
        x, y, z, w = 0.25 * s, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s
    elif r11 > r22:
        s = math.sqrt(1.0 + r11 - r00 - r22) * 2.0
        x, y, z, w = (r01 + r10) / s, 0.25 * s, (r12 + r21) / s, (r02 - r20) / s
    else:
        s = math.sqrt(1.0 + r22 - r00 - r11) * 2.0
        x, y, z, w = (r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return (x / n, y / n, z / n, w / n)


def camera_in_trunk(pitch_down_rad: float) -> NDArray[np.float64]:
    """Rotation of the optical frame in the trunk frame (x forward, y left, z up), pitched down."""
    c, s = math.cos(pitch_down_rad), math.sin(pitch_down_rad)
    forward = np.array([c, 0.0, -s])
    right = np.array([0.0, -1.0, 0.0])
    down = np.cross(forward, right)
    return np.stack([right, down, forward], axis=1)


def gate_pole_bases(course: Course, terrain: Terrain) -> NDArray[np.float64]:
    """(n_gates, 2, 3) world positions of the pole bases on the snow (left pole first)."""
    out = np.zeros((len(course.gates), 2, 3))
    for i, g in enumerate(course.gates):
        for k, (px, py) in enumerate(g.poles()):
            out[i, k] = (px, py, float(terrain.height(px, py)))
    return out


class Scene:
    """The render client: terrain tiles, gates, obstacles, distractors and the robot's visual copy."""

    def __init__(self, course: Course, terrain: Terrain, rng: np.random.Generator, *, sim: SimConfig,
                 robot: RobotConfig, ski: SkiConfig, camera: CameraConfig, gate: GateGeometryConfig,
                 conditions: Conditions | None = None, weather_rng: np.random.Generator | None = None) -> None:
        self.sim = sim
        self.camera = camera
        self.gate = gate
        self.course = course
        self.terrain = terrain
        self.conditions = conditions if conditions is not None else sim.conditions.resolved
        weather_rng = weather_rng if weather_rng is not None else rng.spawn(1)[0]
        cam = camera
        self.cid = pb.connect(pb.DIRECT)
        cid = self.cid
        self.labels: dict[int, Label] = {}
        self._tmp = tempfile.TemporaryDirectory(prefix="autoski-scene-")
        self._egl = sim.renderer == "egl"  # pybullet's EGL plugin (sim.egl): meshes from files, tiles moved away
        if self._egl:
            try:
                load_egl_plugin(cid)
            except BaseException:
                self.close()
                raise
        # terrain tiles, one body per level of detail (every 1st, 2nd, 4th grid node), all hidden until culled
        levels = [terrain.mesh_tiles(sim.render_tile_m, stride) for stride in LOD_STRIDES]
        surface = self.conditions.surface
        texture = (-1 if surface.texture_strength <= 0.0 else
                   _snow_texture(surface, Path(self._tmp.name) / "snow.png", weather_rng, cid))
        self.tiles: list[tuple[tuple[int, ...], tuple[float, float, float, float]]] = []
        for same_tile in zip(*levels):
            bodies = []
            for verts, tris, _ in same_tile:
                if self._egl:  # opaque, out of view until culled in
                    obj = write_obj(Path(self._tmp.name) / f"tile{len(self.labels)}.obj", verts, tris,
                                    None if texture < 0 else verts[:, :2] / surface.texture_tile_m)
                    vs = pb.createVisualShape(pb.GEOM_MESH, fileName=obj, rgbaColor=SNOW_RGBA,
                                              specularColor=[0, 0, 0], physicsClientId=cid)
                    body = pb.createMultiBody(0.0, -1, vs, EGL_HIDDEN_OFFSET, physicsClientId=cid)
                else:
                    uv = {} if texture < 0 else {"uvs": (verts[:, :2] / surface.texture_tile_m).tolist()}
                    vs = pb.createVisualShape(pb.GEOM_MESH, vertices=verts.tolist(), indices=tris.tolist(),
                                              rgbaColor=HIDDEN_SNOW_RGBA, specularColor=[0, 0, 0],
                                              physicsClientId=cid, **uv)
                    body = pb.createMultiBody(0.0, -1, vs, physicsClientId=cid)
                if texture >= 0:
                    pb.changeVisualShape(body, -1, textureUniqueId=texture, physicsClientId=cid)
                self.labels[body] = Label(LabelKind.TERRAIN, -1)
                bodies.append(body)
            self.tiles.append((tuple(bodies), same_tile[0][2]))
        self._tile_level = [-1] * len(self.tiles)  # drawn level of detail per tile, -1: hidden
        # gates
        self.pole_bases = gate_pole_bases(course, terrain)
        pole_vs = {c: pb.createVisualShape(pb.GEOM_CYLINDER, radius=gate.pole_radius_m, length=gate.pole_height_m,
                                           rgbaColor=rgba, specularColor=[0, 0, 0], physicsClientId=cid)
                   for c, rgba in GATE_RGBA.items()}
        panel_half = (gate.panel_thickness_m / 2, gate.panel_width_m / 2, gate.panel_height_m / 2)
        if self._egl:
            panel_obj = self._box_obj("panel", panel_half)
            panel_vs = {c: pb.createVisualShape(pb.GEOM_MESH, fileName=panel_obj, rgbaColor=rgba,
                                                specularColor=[0, 0, 0], physicsClientId=cid)
                        for c, rgba in GATE_RGBA.items()}
        else:
            panel_vs = {c: pb.createVisualShape(pb.GEOM_BOX, halfExtents=list(panel_half), rgbaColor=rgba,
                                                specularColor=[0, 0, 0], physicsClientId=cid)
                        for c, rgba in GATE_RGBA.items()}
        self.panels: list[int] = []
        hinges, inwards = [], []
        for i, g in enumerate(course.gates):
            for k in range(2):
                base = self.pole_bases[i, k]
                pole = pb.createMultiBody(0.0, -1, pole_vs[g.color],
                                          [base[0], base[1], base[2] + gate.pole_height_m / 2], physicsClientId=cid)
                self.labels[pole] = Label(LabelKind.POLE, i, k)
                inward = -1.0 if k == 0 else 1.0  # left pole's panel hangs toward -y
                py = base[1] + inward * (gate.pole_radius_m + gate.panel_width_m / 2)
                pz = float(terrain.height(base[0], py)) + gate.panel_bottom_m + gate.panel_height_m / 2
                panel = pb.createMultiBody(0.0, -1, panel_vs[g.color], [base[0], py, pz], physicsClientId=cid)
                self.labels[panel] = Label(LabelKind.PANEL, i, k)
                self.panels.append(panel)
                hinges.append((base[0], base[1] + inward * gate.pole_radius_m, pz + gate.panel_height_m / 2))
                inwards.append(inward)
        wind = self.conditions.wind
        self.panel_wind = (PanelWind(PanelGeometry(hinge_w=np.array(hinges, dtype=float).reshape(-1, 3),
                                                   inward=np.array(inwards, dtype=float), width_m=gate.panel_width_m,
                                                   height_m=gate.panel_height_m), wind, weather_rng)
                           if wind.mean_speed_mps > 0.0 and self.panels else None)
        # obstacles
        self.obstacle_positions = np.zeros((len(course.obstacles), 3))
        for i, o in enumerate(course.obstacles):
            z = float(terrain.height(o.x_m, o.y_m))
            self.obstacle_positions[i] = (o.x_m, o.y_m, z)
            if self._egl:
                mesh = _dome_mesh(o.radius_m, 0.5) if o.kind == "rock" else _cone_mesh(o.radius_m, 2.0)
                obj = write_obj(Path(self._tmp.name) / f"obstacle{i}.obj", np.array(mesh["vertices"], dtype=float),
                                np.array(mesh["indices"], dtype=np.int32))
                vs = pb.createVisualShape(pb.GEOM_MESH, fileName=obj, meshScale=[1, 1, 1],
                                          rgbaColor=ROCK_RGBA if o.kind == "rock" else TREE_RGBA,
                                          specularColor=[0, 0, 0], physicsClientId=cid)
            elif o.kind == "rock":
                vs = pb.createVisualShape(pb.GEOM_MESH, meshScale=[1, 1, 1], rgbaColor=ROCK_RGBA,
                                          specularColor=[0, 0, 0], physicsClientId=cid,
                                          **_dome_mesh(o.radius_m, 0.5))
            else:
                vs = pb.createVisualShape(pb.GEOM_MESH, rgbaColor=TREE_RGBA, specularColor=[0, 0, 0],
                                          physicsClientId=cid, **_cone_mesh(o.radius_m, 2.0))
            body = pb.createMultiBody(0.0, -1, vs, [o.x_m, o.y_m, z - 0.05], physicsClientId=cid)
            self.labels[body] = Label(LabelKind.OBSTACLE, i)
        # distractors: skier-like figures beside the course, red or blue jackets
        self.distractor_positions = np.zeros((sim.distractors, 3))
        for i in range(sim.distractors):
            x = float(rng.uniform(course.start.x_m + 10.0, course.finish_x_m))
            side = 1.0 if rng.random() < 0.5 else -1.0
            y = side * float(rng.uniform(5.0, course.slope.width_m / 2.0 - 2.0))
            z = float(terrain.height(x, y))
            color = "red" if rng.random() < 0.5 else "blue"
            self._skier_figure(color, (x, y, z), i)
            self.distractor_positions[i] = (x, y, z)
        # moving skiers: the same figures, on paths of their own (sim.weather)
        skiers = self.conditions.skiers
        self._skier_range = (course.start.x_m, max(course.finish_x_m, course.start.x_m + 20.0))
        self._skier_half_width = max(course.slope.width_m / 2.0 - 2.0, 1.0)
        self.skier_paths: tuple[SkierPath, ...] = skier_paths(skiers, self._skier_range, self._skier_half_width,
                                                              weather_rng)
        self.skier_bodies: list[tuple[int, int]] = []
        for i, _path in enumerate(self.skier_paths):
            color = "red" if weather_rng.random() < 0.5 else "blue"
            self.skier_bodies.append(self._skier_figure(color, (0.0, 0.0, -100.8), sim.distractors + i))
        self._time_s: float | None = None
        if self.skier_paths:
            self.advance(0.0)
        # the robot's visual copy
        path = Path(self._tmp.name) / "robot.urdf"
        path.write_text(robot_urdf(robot, ski), encoding="utf-8")
        self.robot = pb.loadURDF(str(path), [course.start.x_m, course.start.y_m, 0.0], physicsClientId=cid)
        self.labels[self.robot] = Label(LabelKind.ROBOT, -1)
        self.projection = pb.computeProjectionMatrixFOV(math.degrees(cam.vfov_rad), cam.width_px / cam.height_px,
                                                        cam.near_m, cam.far_m, physicsClientId=cid)
        if self._egl:
            self.projection = _shift_principal_point(self.projection, cam)
        self._cam_rot_trunk = camera_in_trunk(math.radians(cam.pitch_down_deg))
        self._camera_offset = RobotGeometry.of(robot, cam.mount_above_trunk_m).camera_in_trunk

    def _skier_figure(self, color: str, foot_w: tuple[float, float, float], index: int) -> tuple[int, int]:
        """A skier-like figure standing at ``foot_w``: dark legs below a jacket of a gate colour, two visual boxes
        labelled as distractor ``index``; (legs, jacket) bodies."""
        cid = self.cid
        x, y, z = foot_w
        if self._egl:
            obj = self._box_obj("figure", (0.15, 0.2, 0.4))
            legs = pb.createVisualShape(pb.GEOM_MESH, fileName=obj, rgbaColor=DARK_RGBA, physicsClientId=cid)
            jacket = pb.createVisualShape(pb.GEOM_MESH, fileName=obj, rgbaColor=GATE_RGBA[color], physicsClientId=cid)
        else:
            legs = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.15, 0.2, 0.4], rgbaColor=DARK_RGBA,
                                        physicsClientId=cid)
            jacket = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.15, 0.2, 0.4], rgbaColor=GATE_RGBA[color],
                                          physicsClientId=cid)
        b1 = pb.createMultiBody(0.0, -1, legs, [x, y, z + 0.4], physicsClientId=cid)
        b2 = pb.createMultiBody(0.0, -1, jacket, [x, y, z + 1.2], physicsClientId=cid)
        self.labels[b1] = Label(LabelKind.DISTRACTOR, index)
        self.labels[b2] = Label(LabelKind.DISTRACTOR, index)
        return b1, b2

    def _box_obj(self, name: str, half_extents: tuple[float, float, float]) -> str:
        """EGL: a box with flat faces as an OBJ file in the scene's folder (written once per name)."""
        path = Path(self._tmp.name) / f"{name}.obj"
        if path.exists():
            return str(path)
        return write_obj(path, *box_mesh(half_extents))

    def close(self) -> None:
        if pb.isConnected(self.cid):
            with self._quiet():  # the EGL plugin says goodbye on stdout
                pb.disconnect(self.cid)
        if self._egl:
            release_egl_plugin(self.cid)
        self._tmp.cleanup()

    def _quiet(self) -> contextlib.AbstractContextManager[None]:
        """Around a pybullet call the EGL plugin may print from C: its output silenced (nothing with tiny)."""
        return quiet_c_output() if self._egl else contextlib.nullcontext()

    def pose_robot(self, link_poses_w: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
                   joint_values: tuple[float, float, float]) -> None:
        """Place the visual copy: base pose in W and the three joint values (legs, trunk)."""
        pos, rot = link_poses_w[0]
        pb.resetBasePositionAndOrientation(self.robot, pos.tolist(), rotation_to_quaternion(rot),
                                           physicsClientId=self.cid)
        leg_l, leg_r, trunk = joint_values
        for j, v in ((LINK_NAMES.index("leg_left"), leg_l), (LINK_NAMES.index("leg_right"), leg_r),
                     (LINK_NAMES.index("trunk"), trunk)):
            pb.resetJointState(self.robot, j, v, physicsClientId=self.cid)

    def camera_pose(self, trunk_position_w: NDArray[np.float64], trunk_rotation_w: NDArray[np.float64]) -> CameraView:
        """The optical frame in W from the trunk link frame in W."""
        offset = np.array(self._camera_offset)
        return CameraView(position_w=trunk_position_w + trunk_rotation_w @ offset,
                          rotation_w=trunk_rotation_w @ self._cam_rot_trunk)

    def _cull(self, pose: CameraView) -> None:
        cam = self.camera
        eye = pose.position_w
        fwd = pose.rotation_w[:, 2]
        heading = math.atan2(fwd[1], fwd[0])
        # the rolled camera sees at most its diagonal half-angle sideways
        diag = math.atan(math.hypot(cam.width_px, cam.height_px) / 2.0 / cam.fx_px)
        half = diag + math.radians(5.0)
        lod_m = self.sim.render_lod_m
        for k, (bodies, (x0, x1, y0, y1)) in enumerate(self.tiles):
            cx = min(max(eye[0], x0), x1)
            cy = min(max(eye[1], y0), y1)
            near = math.hypot(cx - eye[0], cy - eye[1])
            visible = near <= 1.0
            if not visible and near <= cam.far_m:
                for px, py in ((x0, y0), (x0, y1), (x1, y0), (x1, y1), (0.5 * (x0 + x1), 0.5 * (y0 + y1))):
                    a = math.atan2(py - eye[1], px - eye[0]) - heading
                    a = (a + math.pi) % (2 * math.pi) - math.pi
                    if abs(a) <= half:
                        visible = True
                        break
                if not visible:
                    # a tile straddling the view without a corner inside: test the edge midpoints' span
                    angles = [math.atan2(py - eye[1], px - eye[0]) - heading
                              for px, py in ((x0, y0), (x0, y1), (x1, y0), (x1, y1))]
                    angles = [(a + math.pi) % (2 * math.pi) - math.pi for a in angles]
                    visible = min(angles) < 0.0 < max(angles) and max(angles) - min(angles) < math.pi
            level = -1
            if visible:
                level = 0
                while lod_m > 0.0 and level + 1 < len(bodies) and near >= lod_m * 2**level:
                    level += 1
            drawn = self._tile_level[k]
            if level != drawn:
                if drawn >= 0:
                    self._show_tile(bodies[drawn], False)
                if level >= 0:
                    self._show_tile(bodies[level], True)
                self._tile_level[k] = level

    def _show_tile(self, body: int, shown: bool) -> None:
        """Draw a terrain tile or hide it: TinyRenderer skips zero alpha; EGL draws it into the segmentation, so
        there the tile is moved out of view."""
        if self._egl:
            pb.resetBasePositionAndOrientation(body, (0.0, 0.0, 0.0) if shown else EGL_HIDDEN_OFFSET,
                                               (0.0, 0.0, 0.0, 1.0), physicsClientId=self.cid)
        else:
            pb.changeVisualShape(body, -1, rgbaColor=SNOW_RGBA if shown else HIDDEN_SNOW_RGBA,
                                 physicsClientId=self.cid)

    def advance(self, t_s: float) -> None:
        """Move what moves by itself to time ``t_s``: the panels in the wind (advanced from the last call) and the
        skiers (placed on their paths). Conditions without either: nothing is done."""
        dt = 0.0 if self._time_s is None else t_s - self._time_s
        self._time_s = t_s
        cid = self.cid
        if self.panel_wind is not None and dt > 0.0:
            self.panel_wind.advance(dt)
            centres, rots = self.panel_wind.poses()
            for body, c, r in zip(self.panels, centres.tolist(), rots):
                pb.resetBasePositionAndOrientation(body, c, rotation_to_quaternion(r), physicsClientId=cid)
        for path, (legs, jacket) in zip(self.skier_paths, self.skier_bodies):
            x, y, heading = skier_position(path, t_s, self._skier_range, self._skier_half_width)
            z = float(self.terrain.height(x, y))
            quat = (0.0, 0.0, math.sin(heading / 2.0), math.cos(heading / 2.0))
            pb.resetBasePositionAndOrientation(legs, [x, y, z + 0.4], quat, physicsClientId=cid)
            pb.resetBasePositionAndOrientation(jacket, [x, y, z + 1.2], quat, physicsClientId=cid)

    def wind_at(self, index: int = 0) -> tuple[float, float]:
        """The air's horizontal velocity at a panel (the mean wind, gusting there); (0, 0) in still air."""
        if self.panel_wind is None:
            return (0.0, 0.0)
        v = self.panel_wind.air_velocity()[index]
        return (float(v[0]), float(v[1]))

    def visible_tiles(self) -> int:
        return sum(level >= 0 for level in self._tile_level)

    def tile_levels(self) -> list[int]:
        """The level of detail each terrain tile was last drawn at (index into ``LOD_STRIDES``; -1: hidden)."""
        return list(self._tile_level)

    def render(self, pose: CameraView) -> Image:
        cam = self.camera
        self._cull(pose)
        eye = pose.position_w
        fwd = pose.rotation_w[:, 2]
        up = -pose.rotation_w[:, 1]
        view = pb.computeViewMatrix(eye.tolist(), (eye + fwd).tolist(), up.tolist(), physicsClientId=self.cid)
        light = self.conditions.light
        with self._quiet():  # the EGL plugin reports its framebuffers on stdout
            w, h, rgba, zbuf, seg = pb.getCameraImage(
                cam.width_px, cam.height_px, view, self.projection, shadow=int(light.shadows),
                lightDirection=list(light.direction), lightColor=list(light.color), lightAmbientCoeff=light.ambient,
                lightDiffuseCoeff=light.diffuse, lightSpecularCoeff=0.0,
                renderer=pb.ER_BULLET_HARDWARE_OPENGL if self._egl else pb.ER_TINY_RENDERER,
                physicsClientId=self.cid)
        return self._image(w, h, rgba, zbuf, seg, white_background=self._egl)

    def _image(self, w: int, h: int, rgba: object, zbuf: object, seg: object, white_background: bool = False) -> Image:
        """RGB, metric depth and segmentation from ``getCameraImage``'s buffers; ``white_background``: the
        pixels of no object painted white, as TinyRenderer leaves them (EGL clears to a grey-blue)."""
        cam = self.camera
        rgb: NDArray[np.uint8] = np.asarray(cv2.cvtColor(np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4),
                                                         cv2.COLOR_RGBA2RGB), dtype=np.uint8)
        # metric depth from the z-buffer, far near / (far - (far - near) z), in float32, in place
        depth = np.array(zbuf, dtype=np.float32).reshape(h, w)
        near, far = cam.near_m, cam.far_m
        np.multiply(depth, far - near, out=depth)
        np.subtract(np.float32(far), depth, out=depth)
        np.divide(np.float32(far * near), depth, out=depth)
        segm = np.asarray(seg, dtype=np.int32).reshape(h, w)
        if white_background:
            rgb[segm < 0] = 255
        return Image(rgb=rgb, depth_m=depth, segmentation=segm)

    def project(self, pose: CameraView, points_w: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Pixels (u, v) of world points through the same pinhole as ``render``; and whether in front."""
        cam = self.camera
        rel = (np.asarray(points_w, dtype=float) - pose.position_w) @ pose.rotation_w
        z = rel[..., 2]
        front = z > cam.near_m
        zs = np.where(front, z, 1.0)
        u = cam.fx_px * rel[..., 0] / zs + cam.cx_px
        v = cam.fy_px * rel[..., 1] / zs + cam.cy_px
        return np.stack([u, v], axis=-1), front


def _shift_principal_point(projection: tuple[float, ...], cam: CameraConfig) -> tuple[float, ...]:
    """OpenGL's projection (column-major) moved from OpenGL's principal point, the symmetric (W/2 - 0.5, H/2 - 0.5)
    in integer pixel centres, to ``cam``'s (TinyRenderer's, W/2 and H/2 - 1): NDC shifted by whole clip w."""
    du = cam.cx_px - (0.5 * cam.width_px - 0.5)  # pixels right
    dv = cam.cy_px - (0.5 * cam.height_px - 0.5)  # pixels down (NDC y points up)
    m = list(projection)
    m[8] -= 2.0 * du / cam.width_px  # x_clip += ox w_clip with w_clip = -z_eye: m[0][2] -= ox
    m[9] += 2.0 * dv / cam.height_px
    return tuple(m)


def _snow_texture(surface: Surface, path: Path, rng: np.random.Generator, cid: int) -> int:
    """A seeded snow texture (256 x 256 px over ``texture_tile_m``): fine grain, ski ruts along the fall line and
    broad shading, darkening the snow by at most ``texture_strength``; loaded into the render client."""
    n = 256
    grain = np.asarray(cv2.GaussianBlur(rng.random((n, n)).astype(np.float32), (3, 3), 0), dtype=np.float32)
    shade = cv2.resize(rng.random((8, 8)).astype(np.float32), (n, n), interpolation=cv2.INTER_CUBIC)
    ruts = np.zeros((n, n), np.float32)  # rows: the texture's v (y on the snow); ruts run along x (columns)
    for _ in range(int(rng.integers(6, 12))):
        row = int(rng.integers(0, n))
        width = int(rng.integers(1, 4))
        ruts[max(row - width, 0):row + width, :] = 1.0
    ruts = np.asarray(cv2.GaussianBlur(ruts, (5, 5), 0), dtype=np.float32)
    pattern = 0.35 * (grain - grain.min()) / max(float(np.ptp(grain)), 1e-6) + 0.4 * np.clip(shade, 0.0, 1.0) \
        + 0.25 * ruts
    value = 255.0 * (1.0 - surface.texture_strength * np.clip(pattern, 0.0, 1.0))
    image = np.repeat(value[:, :, None], 3, axis=2).astype(np.uint8)
    cv2.imwrite(str(path), image)
    return int(pb.loadTexture(str(path), physicsClientId=cid))


def _dome_mesh(radius: float, height: float, n: int = 12) -> dict[str, object]:
    """A squat rock: a ring of vertices on the snow, a raised ring and a top."""
    verts: list[list[float]] = []
    for k in range(n):
        a = 2 * math.pi * k / n
        verts.append([radius * math.cos(a), radius * math.sin(a), 0.0])
    for k in range(n):
        a = 2 * math.pi * (k + 0.5) / n
        verts.append([0.7 * radius * math.cos(a), 0.7 * radius * math.sin(a), 0.7 * height])
    verts.append([0.0, 0.0, height])
    idx: list[int] = []
    for k in range(n):
        a, b = k, (k + 1) % n
        c, d = n + k, n + (k + 1) % n
        idx += [a, b, c, b, d, c, c, d, 2 * n]
    return {"vertices": verts, "indices": idx}


def _cone_mesh(radius: float, height: float, n: int = 12) -> dict[str, object]:
    verts = [[radius * math.cos(2 * math.pi * k / n), radius * math.sin(2 * math.pi * k / n), 0.0] for k in range(n)]
    verts.append([0.0, 0.0, height])
    idx: list[int] = []
    for k in range(n):
        idx += [k, (k + 1) % n, n]
    return {"vertices": verts, "indices": idx}
