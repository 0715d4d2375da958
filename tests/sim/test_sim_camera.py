"""The trunk camera: pixels predicted from the camera pose and the intrinsics match the rendered
segmentation; what is behind the camera is not in the frame; depth is metric."""

from __future__ import annotations

import math

import numpy as np
from simtools import plain_course

from autoski.config import Config, replace_path
from sim.course import Gate
from sim.messages import JointCommand
from sim.scene import LabelKind
from sim.simulator import Simulator


def _pinhole(cfg: Config, position: np.ndarray, rotation: np.ndarray, point: np.ndarray) -> tuple[float, float, float]:
    """Project a world point with the intrinsics written out here (u = fx X / Z + cx; TinyRenderer's
    principal point is (W/2, H/2 - 1))."""
    cam = cfg.camera
    fx = (cam.width_px / 2.0) / math.tan(math.radians(cam.hfov_deg) / 2.0)
    p = rotation.T @ (point - position)
    return fx * p[0] / p[2] + cam.width_px / 2.0, fx * p[1] / p[2] + cam.height_px / 2.0 - 1.0, p[2]


def test_pole_bases_match_segmentation_and_behind_is_not_seen() -> None:
    gates = (Gate(x_m=9.0, y_m=1.0, width_m=4.0, color="red"), Gate(x_m=17.0, y_m=-1.5, width_m=4.0, color="blue"),
             Gate(x_m=26.0, y_m=1.5, width_m=4.0, color="red"))
    course = plain_course(angle_deg=6.0, speed_mps=4.0, gates=gates, length_m=80.0)
    cfg = Config()
    sim = Simulator()
    res = sim.reset(course, cfg.simulator_setup, seed=0, render=True)
    checked = 0
    behind_checked = 0
    for _ in range(150):
        res = sim.step(JointCommand(0.0, 0.0, 0.0))
        frame = res.observation.frame
        if frame is None:
            continue
        scene = sim.scene
        assert scene is not None
        seg = frame.segmentation
        ids = set(np.unique(seg).tolist())
        for body, label in scene.labels.items():
            if label.kind is not LabelKind.POLE:
                continue
            base = scene.pole_bases[label.index, label.part]
            u, v, depth = _pinhole(cfg, frame.position_w, frame.rotation_w, base)
            if depth <= 0.0:
                assert body not in ids, "a pole behind the camera is in the frame"
                behind_checked += 1
                continue
            in_frame = 2 <= u < cfg.camera.width_px - 2 and 2 <= v < cfg.camera.height_px - 2
            # poles thinner than a pixel (beyond about 9 m) render as broken lines: check the nearer ones
            if not in_frame or depth > 9.0:
                continue
            assert body in ids, f"pole {label} at {depth:.1f} m is not in the frame"
            rows, cols = np.nonzero(seg == body)
            bottom = rows.max()
            u_mask = cols[rows == bottom].mean()
            assert abs(u_mask - u) <= 2.0, (label, u_mask, u)
            assert abs(bottom - v) <= 2.0, (label, bottom, v)
            # depth of the pole pixels is the distance along the optical axis (within the pole's radius)
            assert abs(float(frame.depth_m[bottom, round(u_mask)]) - depth) < 0.15
            checked += 1
    sim.close()
    assert checked >= 6
    assert behind_checked >= 2


def test_frame_rate_and_size() -> None:
    course = plain_course(angle_deg=6.0, speed_mps=3.0, length_m=60.0)
    cfg = Config()
    sim = Simulator()
    res = sim.reset(course, cfg.simulator_setup, seed=0, render=True)
    frames = [res.observation.frame]
    for _ in range(50):
        frames.append(sim.step(JointCommand(0.0, 0.0, 0.0)).observation.frame)
    sim.close()
    got = [f for f in frames if f is not None]
    assert len(got) == 1 + 50 // (cfg.sim.control_hz // cfg.camera.hz)
    assert got[0].rgb.shape == (cfg.camera.height_px, cfg.camera.width_px, 3)
    # the lower half is snow (bright), the camera looks down the slope
    lower = got[-1].rgb[cfg.camera.height_px // 2:].astype(float)
    assert lower.mean() > 150.0


def test_distant_terrain_detail_is_coarser_and_changes_almost_no_pixel() -> None:
    """The terrain's level of detail (``sim.render_lod_m``): far tiles are drawn from fewer grid nodes,
    near ones from all; the frame differs from the full-detail one in a few horizon pixels only."""
    gates = (Gate(x_m=20.0, y_m=1.0, width_m=4.0, color="red"), Gate(x_m=34.0, y_m=-1.5, width_m=4.0, color="blue"))
    course = plain_course(angle_deg=6.0, speed_mps=4.0, gates=gates, length_m=80.0)
    frames = {}
    for lod in (0.0, 15.0):
        cfg = replace_path(Config(), "sim.render_lod_m", lod)
        sim = Simulator()
        res = sim.reset(course, cfg.simulator_setup, seed=0, render=True)
        frame = res.observation.frame
        scene = sim.scene
        assert frame is not None and scene is not None
        levels = scene.tile_levels()
        eye = frame.position_w
        for (_, (x0, x1, y0, y1)), level in zip(scene.tiles, levels):
            if level < 0:
                continue
            near = math.hypot(min(max(eye[0], x0), x1) - eye[0], min(max(eye[1], y0), y1) - eye[1])
            expected = 0 if lod == 0.0 or near < lod else (1 if near < 2 * lod else 2)
            assert level == expected, ((x0, x1, y0, y1), near, level)
        if lod > 0.0:
            assert {1, 2} <= set(levels)
        frames[lod] = frame.rgb.astype(int)
        sim.close()
    diff = np.abs(frames[0.0] - frames[15.0]).max(axis=2)
    assert (diff > 10).mean() < 0.002
