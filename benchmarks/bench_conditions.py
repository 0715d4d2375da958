"""Conditions benchmark: what the conditions add to a camera frame. Prints one JSON object.

Frames are rendered by the simulator's scene (pybullet TinyRenderer, 320x240) along a generated course (seed 3)
skied open loop with an edging S, every camera frame kept with its pose; the camera's angular rate comes from
consecutive poses. Measured, each by its own function:

- ``render_clean``: ``Scene.render`` of every recorded pose again (the robot's visual copy where the run ended),
  median and 90th percentile milliseconds per frame;
- ``frame_time``: per preset, the whole camera frame in the simulator (moving the panels and skiers, the render
  with the preset's light, shadows and snow texture, the image effects), the same open-loop run for every preset,
  each frame's best time over ``--repeats`` runs, median milliseconds per frame and its ratio to the clean
  preset's (the issue's bound: at most 1.25);
- ``image_effects``: per preset of ``sim.conditions.PRESETS``, ``ImageEffects.process`` (``sim.camera_effects``)
  over the recorded frames, each frame's best time over ``--repeats`` runs of a fresh instance (median and 90th
  percentile microseconds per frame), and the median's ratio to the render's median (the issue's bound: at most
  0.25). Wind from the preset's mean wind. ``degraded_camera_turning`` is that preset with a 0.6 rad/s yaw rate
  added to every frame (a turn's: the motion blur always on).

One core: ``cv2.setNumThreads(1)``; run it pinned: ``taskset -c 0 .venv/bin/python benchmarks/bench_conditions.py``.

Usage: python benchmarks/bench_conditions.py [--frames N] [--repeats R]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from autoski.config import Config
from sim.camera_effects import ImageEffects, RenderedFrame, angular_rate_c
from sim.conditions import PRESETS, Conditions
from sim.course import generate_course
from sim.messages import EpisodeStatus, JointCommand
from sim.scene import CameraView, Scene
from sim.simulator import Simulator

COURSE_SEED = 3
TURN_YAW_RATE_RADPS = 0.6


def record(sim: Simulator, n_frames: int) -> list[RenderedFrame]:
    """Ski the course open loop (edging +-4 deg, 8 s period) and keep up to ``n_frames`` camera frames."""
    res = sim.reset(generate_course(COURSE_SEED), Config().simulator_setup, seed=0, render=True)
    frames: list[RenderedFrame] = []
    prev = res.observation.frame
    k = 0
    while len(frames) < n_frames and res.status is EpisodeStatus.RUNNING:
        q = 0.01 * math.sin(2 * math.pi * k / 800.0)
        res = sim.step(JointCommand(-q, q, 0.0))
        k += 1
        f = res.observation.frame
        if f is None:
            continue
        if prev is not None:
            dt = f.t_s - prev.t_s
            frames.append(RenderedFrame(rgb=f.rgb, depth_m=f.depth_m, position_w=f.position_w,
                                        rotation_w=f.rotation_w,
                                        angular_rate_c=angular_rate_c(prev.rotation_w, f.rotation_w, dt),
                                        wind_w=np.zeros(2), t_s=f.t_s, dt_s=dt))
        prev = f
    return frames


def bench_frame_time(conditions: str, n_frames: int, repeats: int = 1) -> dict[str, Any]:
    """The simulator's whole camera frame (``Simulator._render``) under the preset ``conditions`` along the same
    open-loop run as ``record``: each frame's best time over ``repeats`` runs."""
    from autoski.config import replace_path

    config = replace_path(Config(), "sim.conditions.preset", conditions)
    best: list[float] = []
    for _ in range(repeats):
        sim = Simulator()
        times: list[float] = []
        try:
            res = sim.reset(generate_course(COURSE_SEED), config.simulator_setup, seed=0, render=True)
            render = sim._render  # timed around the frame's whole path: advance, render, effects

            def timed(render: Any = render, times: list[float] = times) -> Any:
                t0 = time.perf_counter()
                out = render()
                times.append(time.perf_counter() - t0)
                return out

            sim._render = timed  # type: ignore[method-assign]
            k = 0
            while len(times) < n_frames and res.status is EpisodeStatus.RUNNING:
                q = 0.01 * math.sin(2 * math.pi * k / 800.0)
                res = sim.step(JointCommand(-q, q, 0.0))
                k += 1
        finally:
            sim.close()
        best = times if not best else [min(a, b) for a, b in zip(best, times)]
    return {"median_ms": round(float(np.median(best)) * 1e3, 3),
            "p90_ms": round(float(np.percentile(best, 90)) * 1e3, 3), "frames": len(best)}


def bench_render(scene: Scene, frames: list[RenderedFrame]) -> dict[str, Any]:
    """The clean render of every recorded pose."""
    times = []
    for f in frames:
        pose = CameraView(position_w=f.position_w, rotation_w=f.rotation_w)
        t0 = time.perf_counter()
        scene.render(pose)
        times.append(time.perf_counter() - t0)
    return {"median_ms": round(float(np.median(times)) * 1e3, 3),
            "p90_ms": round(float(np.percentile(times, 90)) * 1e3, 3), "frames": len(times)}


def _with(frames: list[RenderedFrame], conditions: Conditions,
          extra_rate_c: NDArray[np.float64] | None) -> list[RenderedFrame]:
    wind = conditions.wind
    a = math.radians(wind.direction_deg)
    wind_w = wind.mean_speed_mps * np.array([math.cos(a), math.sin(a)])
    extra = np.zeros(3) if extra_rate_c is None else extra_rate_c
    return [replace(f, wind_w=wind_w, angular_rate_c=f.angular_rate_c + extra) for f in frames]


def bench_effects(conditions: Conditions, frames: list[RenderedFrame], render_ms: float, repeats: int,
                  extra_rate_c: NDArray[np.float64] | None = None) -> dict[str, Any]:
    """``ImageEffects.process`` over the recorded frames: each frame's best time over ``repeats`` fresh runs."""
    cam = Config().camera
    seq = _with(frames, conditions, extra_rate_c)
    best = np.full(len(seq), np.inf)
    dropped = 0
    for r in range(repeats):
        fx = ImageEffects(conditions, cam, np.random.default_rng(r))
        for k, f in enumerate(seq):
            t0 = time.perf_counter()
            out = fx.process(f)
            best[k] = min(best[k], time.perf_counter() - t0)
            dropped += out.dropped
    t_exp = conditions.camera.exposure_time_s
    blur = [cam.fx_px * math.hypot(float(f.angular_rate_c[0]), float(f.angular_rate_c[1])) * t_exp for f in seq]
    median_us = float(np.median(best)) * 1e6
    return {"median_us": round(median_us, 1), "p90_us": round(float(np.percentile(best, 90)) * 1e6, 1),
            "ratio_to_render": round(median_us / (1e3 * render_ms), 4),
            "dropped_fraction": round(dropped / (repeats * len(seq)), 4),
            "median_blur_px": round(float(np.median(blur)), 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    sim = Simulator()
    try:
        frames = record(sim, args.frames)
        scene = sim.scene
        assert scene is not None
        render = bench_render(scene, frames)
    finally:
        sim.close()
    render_ms = render["median_ms"]
    frame_time = {name: bench_frame_time(name, args.frames, args.repeats) for name in PRESETS}
    clean_ms = frame_time["clean"]["median_ms"]
    for row in frame_time.values():
        row["ratio_to_clean"] = round(row["median_ms"] / clean_ms, 3)
    effects = {name: bench_effects(c, frames, render_ms, args.repeats) for name, c in PRESETS.items()}
    effects["degraded_camera_turning"] = bench_effects(PRESETS["degraded_camera"], frames, render_ms, args.repeats,
                                                       np.array([0.0, TURN_YAW_RATE_RADPS, 0.0]))
    cam = Config().camera
    print(json.dumps({
        "benchmark": "conditions",
        "course_seed": COURSE_SEED,
        "frames": len(frames),
        "camera": f"{cam.width_px}x{cam.height_px}",
        "render_clean": render,
        "frame_time": frame_time,
        "image_effects": effects,
        "target": {"ratio_to_render": 0.25, "frame_time_ratio_to_clean": 1.25, "fog_us": 800, "snowfall_us": 1000,
                   "degraded_camera_us": 1500},
        "cv2_threads": cv2.getNumThreads(),
    }, indent=2))


if __name__ == "__main__":
    main()
