"""``sim.renderer: egl`` (pybullet's EGL plugin, ``sim.egl``) draws what TinyRenderer draws: the same frames of the
default course's start through both renderers give the same segmentation on almost every pixel, the same
metric depth, the same terrain tiles at the same levels of detail, and the same gates to the detector (count,
colours, extents, panel boxes and ranges within the tolerances measured below). Where EGL is missing the choice
is refused with one line naming ``sim.renderer``; an unknown renderer is refused by the config.

The comparison runs where EGL loads (probed in a subprocess, ``sim.egl.egl_unavailable``: a crash of the plugin
cannot take pytest down) and is skipped elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import sim.egl
from autoski.cli import main
from autoski.config import Config, load_config, replace_path
from autoski.foundation.schema import ConfigError
from autoski.perception_pipeline import camera_pose_s
from perception.camera import PinholeCamera
from perception.detector import GateDetector
from perception.messages import GateDetection, PixelBox
from sim.course import load_course
from sim.egl import egl_unavailable
from sim.messages import CameraFrame, JointCommand
from sim.scene import LabelKind
from sim.simulator import Simulator

COURSE = Path(__file__).resolve().parents[2] / "courses" / "default.yaml"
FIRST_S, LAST_S = 1.0, 4.0  # the frames compared: the first gate 17 m ahead down to 8 m
GATE_RANGE_M = 15.0  # gates compared up to this range (farther ones flicker at the detector's limit in either)

# Tolerances, about 3x what was measured on this machine (Mesa llvmpipe, pybullet 3.2.7) on these frames and over
# the whole default course skied straight (301 frames; the measured figures are the course's): see
# docs/benchmarks.md, "Rendering with EGL".
SEG_AGREE_MIN = 0.995  # share of pixels with the same body id (measured >= 0.9978: tile seams, poles under a pixel)
DEPTH_REL_P99_MAX = 0.005  # 99th percentile of |depth egl - tiny| / depth where both see an object (<= 0.0017)
RANGE_REL_MAX = 0.02  # a gate's range (measured <= 0.006 within 15 m; 0.003 on these frames)
BOX_PX_MAX = 1.5  # a panel box's edges (measured <= 0.49 px; 0.19 px on these frames)


@dataclass(frozen=True)
class Pair:
    """One tick of the same episode through both renderers, with the tile levels each scene drew."""

    tiny: CameraFrame
    egl: CameraFrame
    tiny_levels: list[int]
    egl_levels: list[int]


@dataclass(frozen=True)
class Runs:
    pairs: list[Pair]
    tiles: list[tuple[int, ...]]  # the EGL scene's tile bodies, one per level of detail
    terrain: set[int]  # the EGL scene's terrain bodies


@pytest.fixture(scope="module")
def egl_here() -> None:
    """Skips where the EGL plugin does not load (probed in a subprocess)."""
    reason = egl_unavailable()
    if reason is not None:
        pytest.skip(f"EGL is not available here: {reason}")


@pytest.fixture(scope="module")
def runs(egl_here: None) -> Runs:
    course = load_course(COURSE)
    got: dict[str, list[tuple[CameraFrame, list[int]]]] = {}
    tiles: list[tuple[int, ...]] = []
    terrain: set[int] = set()
    for renderer in ("tiny", "egl"):
        cfg = replace_path(Config(), "sim.renderer", renderer)
        sim = Simulator()
        res = sim.reset(course, cfg.simulator_setup, seed=0, render=True)
        scene = sim.scene
        assert scene is not None
        tiles = [bodies for bodies, _ in scene.tiles]
        terrain = {b for b, label in scene.labels.items() if label.kind is LabelKind.TERRAIN}
        frames = []
        while res.truth.t_s < LAST_S + 1e-9:
            frame = res.observation.frame
            if frame is not None and frame.t_s >= FIRST_S - 1e-9:
                frames.append((frame, scene.tile_levels()))
            res = sim.step(JointCommand(0.0, 0.0, 0.0))
        sim.close()
        got[renderer] = frames
    pairs = [Pair(a, b, la, lb) for (a, la), (b, lb) in zip(got["tiny"], got["egl"], strict=True)]
    return Runs(pairs, tiles, terrain)


def test_same_poses_tiles_segmentation_and_depth(runs: Runs) -> None:
    cam = Config().camera
    assert len(runs.pairs) == round((LAST_S - FIRST_S) * cam.hz) + 1
    for p in runs.pairs:
        a, b = p.tiny, p.egl
        assert a.t_s == b.t_s
        np.testing.assert_array_equal(a.position_w, b.position_w)  # the renderer does not touch the physics
        assert p.tiny_levels == p.egl_levels  # the same tiles culled, at the same levels of detail
        assert a.rgb.shape == b.rgb.shape and a.rgb.dtype == b.rgb.dtype
        agree = float((a.segmentation == b.segmentation).mean())
        assert agree >= SEG_AGREE_MIN, (a.t_s, agree)
        # the sky: no object in either, white in both (EGL clears to grey-blue)
        sky = (a.segmentation < 0) & (b.segmentation < 0)
        assert sky.any() and (b.rgb[sky] == 255).all()
        both = (a.segmentation >= 0) & (b.segmentation >= 0)
        rel = np.abs(b.depth_m[both] - a.depth_m[both]) / a.depth_m[both]
        assert float(np.quantile(rel, 0.99)) <= DEPTH_REL_P99_MAX, a.t_s
        assert np.isfinite(b.depth_m).all() and float(b.depth_m.max()) <= cam.far_m * 1.001


def test_hidden_tiles_are_not_in_the_egl_mask(runs: Runs) -> None:
    """EGL draws zero-alpha objects into the segmentation: a hidden tile (or a level not drawn) must not be there."""
    for p in runs.pairs:
        drawn = {bodies[level] for bodies, level in zip(runs.tiles, p.egl_levels) if level >= 0}
        seen = set(np.unique(p.egl.segmentation).tolist()) & runs.terrain
        assert seen and seen <= drawn, (p.egl.t_s, sorted(seen - drawn))


def _box(box: PixelBox) -> tuple[float, float, float, float]:
    return (box.u0_px, box.v0_px, box.u1_px, box.v1_px)


def _same_gate(g: GateDetection, others: list[GateDetection]) -> GateDetection | None:
    """The detection of ``others`` of ``g``'s colour and extent nearest in range, if within the tolerance."""
    same = [o for o in others if o.color == g.color and o.extent == g.extent]
    best = min(same, key=lambda o: abs(o.range_m - g.range_m), default=None)
    return best if best is not None and abs(best.range_m - g.range_m) <= RANGE_REL_MAX * g.range_m else None


def test_detector_sees_the_same_gates(runs: Runs) -> None:
    cfg = Config()
    detector = GateDetector(PinholeCamera.from_config(cfg.camera), cfg.perception.gate, cfg.perception.detector)
    compared = 0
    for p in runs.pairs:
        da = detector.detect(p.tiny.rgb, camera_pose_s(p.tiny), p.tiny.t_s).gates
        db = detector.detect(p.egl.rgb, camera_pose_s(p.egl), p.egl.t_s).gates
        # every gate within GATE_RANGE_M in one renderer is in the other (where it may read just beyond it)
        for near, other in ((da, db), (db, da)):
            for g in near:
                if g.range_m <= GATE_RANGE_M:
                    assert _same_gate(g, list(other)) is not None, (p.tiny.t_s, g.color, g.extent, g.range_m)
        for ga in da:
            gb = _same_gate(ga, list(db))
            if ga.range_m > GATE_RANGE_M or gb is None:
                continue
            for pa, pb_ in zip(ga.poles, gb.poles, strict=True):
                assert pa.side == pb_.side
                err = max(abs(x - y) for x, y in zip(_box(pa.panel_box_px), _box(pb_.panel_box_px)))
                assert err <= BOX_PX_MAX, (p.tiny.t_s, ga.range_m, _box(pa.panel_box_px), _box(pb_.panel_box_px))
            compared += 1
    assert compared >= 20


def test_plugin_output_stays_off_stdout(egl_here: None, capfd: pytest.CaptureFixture[str]) -> None:
    """The plugin prints its OpenGL strings and framebuffers from C; a command's stdout must not carry them."""
    cfg = replace_path(Config(), "sim.renderer", "egl")
    sim = Simulator()
    sim.reset(load_course(COURSE), cfg.simulator_setup, seed=0, render=True)
    for _ in range(10):
        sim.step(JointCommand(0.0, 0.0, 0.0))
    sim.close()
    out, err = capfd.readouterr()
    assert "GL_" not in out + err and "EGL" not in out + err and "ven =" not in out


def test_one_egl_scene_per_process(egl_here: None) -> None:
    """Two clients with the plugin in one process draw empty frames: the second is refused, the first keeps
    working, and once it is closed another may open."""
    cfg = replace_path(Config(), "sim.renderer", "egl")
    course = load_course(COURSE)
    first, second = Simulator(), Simulator()
    first.reset(course, cfg.simulator_setup, seed=0, render=True)
    with pytest.raises(ConfigError, match=r"^sim\.renderer: egl draws one scene per process"):
        second.reset(course, cfg.simulator_setup, seed=0, render=True)
    res = first.step(JointCommand(0.0, 0.0, 0.0))
    for _ in range(9):
        res = first.step(JointCommand(0.0, 0.0, 0.0))
    assert res.observation.frame is not None and len(np.unique(res.observation.frame.segmentation)) > 5
    first.close()
    res = second.reset(course, cfg.simulator_setup, seed=0, render=True)
    assert res.observation.frame is not None and len(np.unique(res.observation.frame.segmentation)) > 5
    second.close()


def test_unknown_renderer_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "config.yaml"
    path.write_text("sim:\n  renderer: vulkan\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"sim\.renderer: 'vulkan' is not one of tiny\|egl"):
        load_config(path)
    assert Config().sim.renderer == "tiny"


def test_missing_egl_is_one_line_and_exit_code_2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """Where the plugin does not load (here: the probe's answer replaced), the command stops before it writes
    anything, with one line naming sim.renderer; a simulator asked for egl raises the same ConfigError."""
    monkeypatch.setattr(sim.egl, "egl_unavailable", lambda: "pybullet's EGL plugin failed (exit code 1)")
    path = tmp_path / "config.yaml"
    path.write_text("sim:\n  renderer: egl\n", encoding="utf-8")
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as stop:
        main(["run", "--config", str(path), "--out", str(out)])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("autoski: error: sim.renderer: egl is not available here"), err
    assert not out.exists()
    cfg = replace_path(Config(), "sim.renderer", "egl")
    with pytest.raises(ConfigError, match=r"^sim\.renderer: egl is not available here"):
        Simulator().reset(load_course(COURSE), cfg.simulator_setup, seed=0, render=True)
