"""Perception benchmark: detector frames per second on synthetic 320x240 frames (one core) and the median
gate-tracker update time with 10 tracks. Prints one JSON object.

The frames come from the synthetic renderer of the perception tests (``tests/perception/synth.py``: a
slalom of alternating red/blue gates, with distractors and obstacles beside the course, sensor noise and
blur), rendered once before timing. The tracker runs on detections made from the truth (no rendering) with
10 gates ahead of the skier, 3 to 4 of them detected per frame, as in a run.

Usage: python benchmarks/bench_perception.py [--frames N] [--repeats R]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import cv2
import numpy as np

from autoski.config import Config
from perception.camera import PinholeCamera
from perception.detector import GateDetector
from perception.messages import (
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
    path = ROOT / "tests" / "perception" / "synth.py"
    spec = importlib.util.spec_from_file_location("perception_synth", path)
    if spec is None or spec.loader is None:
        raise ImportError(path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["perception_synth"] = module
    spec.loader.exec_module(module)
    return module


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


def bench_tracker(cfg: Config, n_updates: int) -> dict[str, Any]:
    from perception.camera import mounted_camera_pose

    camera = PinholeCamera.from_config(cfg.camera)
    tcfg = cfg.perception.tracker
    # long init range so that 10 gates (8 m apart, 6 to 78 m ahead) all become tracks
    from dataclasses import replace

    tcfg = replace(tcfg, max_init_range_m=100.0, forget_behind_m=1000.0, confirm_hits=1)
    tracker = GateTracker(camera, cfg.perception.gate, tcfg)
    cam = mounted_camera_pose(0.46, 0.53, math.radians(12.0))
    rng = np.random.default_rng(1)
    gates = [(6.0 + 8.0 * i, 1.5 * (1 if i % 2 else -1), 4.0, GateColor.RED if i % 2 else GateColor.BLUE)
             for i in range(10)]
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
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cfg = Config()
    result = {
        "detector_clean": bench_detector(cfg, args.frames, args.repeats, clutter=False),
        "detector_cluttered": bench_detector(cfg, args.frames, args.repeats, clutter=True),
        "tracker_10_tracks": bench_tracker(cfg, args.updates),
        "cv2_threads": cv2.getNumThreads(),
        "target": {"detector_frames_per_s": 2000, "tracker_median_update_us": 200},
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
