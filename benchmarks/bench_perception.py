"""Perception benchmark: detector frames per second on synthetic and on REAL recorded 320x240 frames (one core,
``cv2.setNumThreads(1)``) and the median gate-tracker update time with 10 tracks. Prints one JSON object.

Synthetic frames come from the renderer of the perception tests (``tests/perception/synth.py``: a slalom of
alternating red/blue gates, with distractors and obstacles beside the course, sensor noise and blur), rendered
once before timing. Real frames are pybullet renders saved by ``autoski.frames.record_frames`` along a generated
course skied by the closed loop with oracle perception (5 gates, 3 obstacles, 8 skier-like distractors; or
``--dataset DIR``, any saved-frames dataset). They are timed two ways: as ``autoski perceive`` meets them (each
frame decoded from its PNG right before its detection, the decoding not timed: the frame is in the cache, as a
frame just rendered is in the closed loop), and preloaded (every frame decoded first, then all detected in a
loop: each frame comes from main memory). The tracker runs on detections made from the truth (no rendering)
with 10 gates ahead of the skier, 3 to 4 of them detected per frame, as in a run.

Usage: python benchmarks/bench_perception.py [--frames N] [--repeats R] [--dataset DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import cv2
import numpy as np
from testmodules import load_test_module

from autoski.config import Config
from perception.camera import PinholeCamera
from perception.detector import GateDetector
from perception.messages import (
    CameraPose,
    Detections,
    GateColor,
    GateDetection,
    GateExtent,
    PixelBox,
    PoleDetection,
    PoleSide,
    Pose2D,
    RangeSource,
)
from perception.tracker import GateTracker

ROOT = Path(__file__).resolve().parents[1]


def _synth() -> ModuleType:
    return load_test_module("perception/synth.py", "perception_synth")


def bench_detector(cfg: Config, n_frames: int, repeats: int, clutter: bool) -> dict[str, Any]:
    synth: Any = _synth()
    camera = PinholeCamera.from_config(cfg.camera)
    rng = np.random.default_rng(0)
    scene = synth.slalom_scene(n_gates=12, n_distractors=12 if clutter else 0, n_obstacles=10 if clutter else 0,
                               rng=rng)
    line = synth.slalom_line(scene)
    frames = []
    for i in range(n_frames):
        x = 150.0 * i / max(1, n_frames - 1)
        skier, cam = synth.skier_at(line, x)
        deg = synth.Degradation(noise_sigma=4 / 255, blur_sigma_px=0.7) if clutter else synth.Degradation()
        img, _ = synth.render(camera, cam, skier, scene, deg, rng)
        frames.append((img, cam))
    det = GateDetector(camera, cfg.perception.gate, cfg.perception.detector)
    for img, cam in frames[:20]:
        det.detect(img, cam, 0.0)
    best = 0.0
    n_gates = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for img, cam in frames:
            n_gates += len(det.detect(img, cam, 0.0).gates)
        best = max(best, len(frames) / (time.perf_counter() - t0))
    return {"frames_per_s": round(best, 1), "frames": len(frames),
            "gates_per_frame": round(n_gates / (repeats * len(frames)), 2)}


def _record(out: Path, seed: int) -> Path:
    from autoski.autonomy import Autonomy
    from autoski.config import replace_path
    from autoski.frames import record_frames
    from sim.course import GeneratorSpec, generate_course

    config = replace_path(replace_path(Config(), "perception.mode", "oracle"), "sim.distractors", 8)
    record_frames(generate_course(seed, GeneratorSpec(gates=5, obstacles=3)), config, seed, out, Autonomy(),
                  every=1, augment_kinds=(), coco=False, progress=False)
    return out


def dataset_detector(cfg: Config, root: Path) -> tuple[GateDetector, list[tuple[Any, CameraPose, float]]]:
    """A detector for the saved-frames dataset at ``root`` (its camera) and the dataset's frames, each with its
    camera pose and time, decoded."""
    from perception.dataset import Dataset
    from perception.label_truth import camera_pose_s

    ds = Dataset(root)
    m = ds.manifest
    camera = PinholeCamera(m.width_px, m.height_px, m.fx_px, m.fy_px, m.cx_px, m.cy_px)
    det = GateDetector(camera, cfg.perception.gate, cfg.perception.detector)
    return det, [(f.image, camera_pose_s(f.label), f.label.t_s) for f in ds.frames()]


def bench_detector_real(cfg: Config, root: Path, repeats: int) -> dict[str, Any]:
    """Frames per second on a saved dataset, three ways: ``frames_per_s`` as ``perceive`` meets the frames (each
    decoded right before its detection) with each frame's best time over the repeats (robust to other load on
    the machine); ``frames_per_s_pass``, the best whole pass so met; ``frames_per_s_preloaded``, the best pass
    over frames decoded beforehand (from main memory)."""
    from perception.dataset import Dataset

    det, frames = dataset_detector(cfg, root)
    paths = [root / "frames" / f"{i:06d}.png" for i in Dataset(root).indices()]
    for img, pose, t in frames[:20]:
        det.detect(img, pose, t)
    best = np.full(len(frames), np.inf)
    warm = cold = 0.0
    n_gates = 0
    for _ in range(repeats):
        busy = 0.0
        for k, (path, (_, pose, t)) in enumerate(zip(paths, frames, strict=True)):
            bgr = cv2.imread(str(path))
            assert bgr is not None, path
            rgb = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)  # decoded as the reader does
            t0 = time.perf_counter()
            n_gates += len(det.detect(rgb, pose, t).gates)
            dt = time.perf_counter() - t0
            busy += dt
            best[k] = min(best[k], dt)
        warm = max(warm, len(frames) / busy)
        t0 = time.perf_counter()
        for img, pose, t in frames:
            det.detect(img, pose, t)
        cold = max(cold, len(frames) / (time.perf_counter() - t0))
    return {"frames_per_s": round(len(frames) / float(best.sum()), 1), "frames_per_s_pass": round(warm, 1),
            "frames_per_s_preloaded": round(cold, 1), "median_us": round(float(np.median(best)) * 1e6, 1),
            "p90_us": round(float(np.percentile(best, 90)) * 1e6, 1), "frames": len(frames),
            "gates_per_frame": round(n_gates / (repeats * len(frames)), 2), "dataset": str(root)}


def _detection(skier: Pose2D, x_w: float, y_w: float, width: float, color: GateColor,
               rng: np.random.Generator) -> GateDetection:
    poles = []
    for side, dy in ((PoleSide.LEFT, 0.5 * width), (PoleSide.RIGHT, -0.5 * width)):
        sx, sy = skier.to_skier((x_w, y_w + dy))
        rng_m = math.hypot(sx, sy)
        sig = 0.05 + 0.01 * rng_m
        g = (sx + sig * rng.standard_normal(), sy + sig * rng.standard_normal())
        poles.append(PoleDetection(side=side, ground_s_m=g, cov_s_m2=((sig * sig, 0.0), (0.0, sig * sig)),
                                   range_m=rng_m, range_source=RangeSource.PANEL, base_px=(0.0, 0.0),
                                   panel_box_px=PixelBox(0, 0, 1, 1), panel_height_px=10.0, touches_border=False))
    (lx, ly), (rx, ry) = poles[0].ground_s_m, poles[1].ground_s_m
    c = (0.5 * (lx + rx), 0.5 * (ly + ry))
    return GateDetection(color=color, extent=GateExtent.BOTH_POLES, poles=(poles[0], poles[1]), center_s_m=c,
                         width_m=width, range_m=math.hypot(*c), score=1.0)


Gate = tuple[float, float, float, GateColor]  # x, y (W), width, colour


def tracker_fixture(cfg: Config) -> tuple[GateTracker, CameraPose, list[Gate], np.random.Generator]:
    """The tracker of ``bench_tracker``, with a long init range so that 10 gates (8 m apart, 6 to 78 m ahead)
    all become tracks; the camera pose, those gates, and the generator of the detections' noise."""
    from dataclasses import replace

    from perception.camera import mounted_camera_pose

    tcfg = replace(cfg.perception.tracker, max_init_range_m=100.0, forget_behind_m=1000.0, confirm_hits=1)
    tracker = GateTracker(PinholeCamera.from_config(cfg.camera), cfg.perception.gate, tcfg)
    cam = mounted_camera_pose(0.46, 0.53, math.radians(12.0))
    gates = [(6.0 + 8.0 * i, 1.5 * (1 if i % 2 else -1), 4.0, GateColor.RED if i % 2 else GateColor.BLUE)
             for i in range(10)]
    return tracker, cam, gates, np.random.default_rng(1)


def bench_tracker(cfg: Config, n_updates: int) -> dict[str, Any]:
    tracker, cam, gates, rng = tracker_fixture(cfg)
    skier = Pose2D(0.0, 0.0, 0.0)
    seed = tuple(_detection(skier, x, y, w, c, rng) for x, y, w, c in gates)
    tracker.update(Detections(0.0, cam, seed, ()), skier)
    times = []
    for k in range(n_updates):
        t = 0.1 * (k + 1)
        skier = Pose2D(0.0, 0.0, 0.0)  # standing: every update sees the same 10 gates
        dets = tuple(_detection(skier, x, y, w, c, rng) for x, y, w, c in gates if x < 30.0)
        d = Detections(t, cam, dets, ())
        t0 = time.perf_counter()
        out = tracker.update(d, skier)
        times.append(time.perf_counter() - t0)
    assert len(out.tracks) == 10, len(out.tracks)
    return {"median_update_us": round(float(np.median(times)) * 1e6, 1), "tracks": len(out.tracks),
            "detections_per_update": len(dets)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--updates", type=int, default=2000)
    ap.add_argument("--dataset", metavar="DIR", help="a saved-frames dataset (default: record one)")
    ap.add_argument("--seed", type=int, default=12, help="course seed of the recorded dataset")
    args = ap.parse_args()
    cfg = Config()
    with tempfile.TemporaryDirectory(prefix="bench-perception-") as tmp:
        root = Path(args.dataset) if args.dataset else _record(Path(tmp) / "frames", args.seed)
        cv2.setNumThreads(1)
        result = {
            "detector_real": bench_detector_real(cfg, root, args.repeats),
            "detector_clean": bench_detector(cfg, args.frames, args.repeats, clutter=False),
            "detector_cluttered": bench_detector(cfg, args.frames, args.repeats, clutter=True),
            "tracker_10_tracks": bench_tracker(cfg, args.updates),
            "cv2_threads": cv2.getNumThreads(),
            "target": {"detector_frames_per_s": 2000, "tracker_median_update_us": 200},
        }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
