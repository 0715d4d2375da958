"""The camera's two renderers (``sim.renderer``: tiny, pybullet's TinyRenderer; egl, its EGL plugin) on the same
frames: ms per frame of pybullet's ``getCameraImage`` alone and of the whole ``Scene.render`` (culling, the
call, the buffers to RGB, metric depth and segmentation), the fastest of ``REPEATS`` passes over the poses of
the default course's first ``SECONDS`` (skied straight, every camera frame). The OpenGL renderer EGL drew with
is reported too (a GPU, or Mesa's llvmpipe on the CPU). Prints one JSON object. Run on one core:
``taskset -c 0 .venv/bin/python benchmarks/bench_renderer.py``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from timing import time_calls

from autoski.config import Config, replace_path
from sim.bullet import pb
from sim.course import load_course
from sim.egl import egl_gl_renderer, egl_unavailable
from sim.messages import JointCommand
from sim.robot_model import JOINT_TRUNK
from sim.simulator import Simulator

COURSE = Path(__file__).resolve().parent.parent / "courses" / "default.yaml"
SECONDS = 6.0
REPEATS = 3

Pose = tuple[float, list[tuple[NDArray[np.float64], NDArray[np.float64]]], tuple[float, float, float]]


def poses() -> list[Pose]:
    """(time, link frames in W, joint values) of every camera frame of the first SECONDS, skied straight."""
    sim = Simulator()
    res = sim.reset(load_course(COURSE), Config().simulator_setup, seed=0, render=False)
    out: list[Pose] = []
    every = Config().sim.control_hz // Config().camera.hz
    tick = 0
    while res.truth.t_s < SECONDS - 1e-9:
        if tick % every == 0:
            out.append((res.truth.t_s, sim.link_frames_w(), sim.dynamics.state.joint_positions))
        res = sim.step(JointCommand(0.0, 0.0, 0.0))
        tick += 1
    sim.close()
    return out


def measure(renderer: str, frames: list[Pose]) -> dict[str, Any]:
    cfg = replace_path(Config(), "sim.renderer", renderer)
    sim = Simulator()
    sim.reset(load_course(COURSE), cfg.simulator_setup, seed=0, render=True)
    scene = sim.scene
    assert scene is not None
    spent = {"getCameraImage": 0.0}
    passes = []
    undo = time_calls(pb, "getCameraImage", "getCameraImage", spent)
    try:
        for _ in range(REPEATS):
            spent["getCameraImage"] = 0.0
            wall = 0.0
            for t_s, links, joints in frames:
                scene.advance(t_s)
                scene.pose_robot(links, joints)
                pose = scene.camera_pose(*links[JOINT_TRUNK + 1])
                t0 = time.perf_counter()
                scene.render(pose)
                wall += time.perf_counter() - t0
            passes.append((1000.0 * spent["getCameraImage"] / len(frames), 1000.0 * wall / len(frames)))
    finally:
        undo()
        sim.close()
    best = min(passes, key=lambda p: p[1])
    return {"getCameraImage_ms": round(best[0], 2), "render_ms": round(best[1], 2),
            "render_ms_all_repeats": [round(p[1], 2) for p in passes],
            "getCameraImage_ms_all_repeats": [round(p[0], 2) for p in passes]}


def main() -> None:
    frames = poses()
    out: dict[str, Any] = {"benchmark": "renderer", "course": COURSE.name, "frames": len(frames),
                           "repeats": REPEATS, "tiny": measure("tiny", frames)}
    reason = egl_unavailable()
    if reason is None:
        out["egl"] = measure("egl", frames) | {"gl_renderer": egl_gl_renderer()}
        out["egl_over_tiny_render"] = round(out["egl"]["render_ms"] / out["tiny"]["render_ms"], 2)
    else:
        out["egl"] = {"unavailable": reason}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
