"""The conditions in the simulator's loop: the same seed gives the same frames under every condition, the clean
preset leaves the episode as it was, wind moves the panels and the labels follow them, moving skiers move and are
never labelled gates, the camera drops frames at its rate, the snow texture and the low sun change the picture."""

from __future__ import annotations

import numpy as np
import pytest
from simtools import plain_course

from autoski.config import Config, replace_path
from sim.course import Gate
from sim.labels import frame_label
from sim.messages import CameraFrame, JointCommand, StepResult
from sim.scene import LabelKind
from sim.simulator import Simulator

GATES = tuple(Gate(x_m=14.0 + 9.0 * k, y_m=1.5 if k % 2 else -1.5, width_m=4.0, color="red" if k % 2 else "blue")
              for k in range(5))
COURSE = plain_course(angle_deg=7.0, gates=GATES, length_m=80.0)


def _config(**keys: object) -> Config:
    config = Config()
    for key, value in keys.items():
        config = replace_path(config, f"sim.conditions.{key.replace('__', '.')}", value)
    return config


def _frames(config: Config, seed: int = 0, ticks: int = 120) -> tuple[list[CameraFrame | None], list[StepResult],
                                                                      Simulator]:
    sim = Simulator()
    res = sim.reset(COURSE, config.simulator_setup, seed)
    frames: list[CameraFrame | None] = [res.observation.frame]
    results = [res]
    for k in range(1, ticks + 1):
        res = sim.step(JointCommand(0.0, 0.0, 0.0))
        results.append(res)
        if k % 10 == 0:
            frames.append(res.observation.frame)
    return frames, results, sim


def _bits(frames: list[CameraFrame | None]) -> list[bytes | None]:
    return [None if f is None else f.rgb.tobytes() for f in frames]


def test_same_seed_same_frames_under_the_combined_and_degraded_conditions() -> None:
    for preset in ("combined", "degraded_camera"):
        config = _config(preset=preset)
        runs = []
        for seed in (3, 3, 4):
            frames, _, sim = _frames(config, seed, ticks=60)
            sim.close()
            runs.append(_bits(frames))
        assert runs[0] == runs[1]
        assert runs[0] != runs[2]


def test_conditions_do_not_touch_the_physics() -> None:
    # the conditions draw from streams of their own: the robot skis the same episode under any of them
    traces = []
    for preset in ("clean", "combined"):
        _, results, sim = _frames(_config(preset=preset), 5, ticks=60)
        sim.close()
        traces.append([(r.truth.x_m, r.truth.y_m, r.observation.odometry.x_m, r.observation.imu_gyro_radps)
                       for r in results])
    assert traces[0] == traces[1]


def test_wind_moves_the_panels_and_their_labels_follow_while_the_poles_stand() -> None:
    frames, results, sim = _frames(_config(preset="wind"), 1, ticks=60)
    try:
        scene = sim.scene
        assert scene is not None and scene.panel_wind is not None
        twist = np.abs(scene.panel_wind.psi[:, 0])
        assert float(np.degrees(twist).max()) > 5.0  # 8 m/s with gusts twists the panels by tens of degrees
        frame = frames[-1]
        assert frame is not None
        truth = results[-1].truth
        label = frame_label(scene, COURSE, frame, (truth.x_m, truth.y_m, truth.heading_rad))
        seen = [g for g in label["gates"] if g["panels_px"]]
        assert seen
        # every labelled panel box is where its (moved) body's pixels are in the segmentation mask
        for body, lab in scene.labels.items():
            if lab.kind is LabelKind.PANEL and lab.index == seen[0]["id"]:
                rows, cols = np.nonzero(frame.segmentation == body)
                if len(rows) >= 2:
                    assert [float(cols.min()), float(rows.min()), float(cols.max()), float(rows.max())] in \
                        seen[0]["panels_px"]
        # the poles' labels are the fixed bases on the snow
        for g in label["gates"]:
            for k, pole in enumerate(g["poles"]):
                assert pole["world_m"] == pytest.approx(scene.pole_bases[g["id"], k].tolist())
    finally:
        sim.close()


def test_moving_skiers_move_and_are_never_gates() -> None:
    config = replace_path(_config(preset="skiers"), "sim.conditions.skiers.count", 12)
    _, _, sim = _frames(config, 2, ticks=40)
    try:
        scene = sim.scene
        assert scene is not None and len(scene.skier_paths) == 12
        import pybullet as pb

        legs = scene.skier_bodies[0][0]
        before = pb.getBasePositionAndOrientation(legs, physicsClientId=scene.cid)[0]
        scene.advance(10.0)
        after = pb.getBasePositionAndOrientation(legs, physicsClientId=scene.cid)[0]
        speed = scene.skier_paths[0].speed_mps
        moved = float(np.hypot(after[0] - before[0], after[1] - before[1]))
        assert moved > 0.0  # it moved (wrapping or bouncing at the slope's edges keeps it within speed x time)
        assert moved <= speed * (10.0 - 0.4) + 1e-6 or moved > 0.5 * COURSE.slope.length_m
        kinds = {scene.labels[b].kind for pair in scene.skier_bodies for b in pair}
        assert kinds == {LabelKind.DISTRACTOR}
    finally:
        sim.close()


def test_the_camera_drops_frames_at_its_rate_and_the_loop_goes_on() -> None:
    config = _config(preset="degraded_camera", camera__drop_probability=0.5)
    frames, _, sim = _frames(config, 0, ticks=400)
    sim.close()
    dropped = sum(f is None for f in frames[1:])
    n = len(frames) - 1
    assert abs(dropped - 0.5 * n) <= 3.0 * (0.25 * n) ** 0.5  # binomial, 3 sigma
    indices = [f.index for f in frames if f is not None]
    assert indices == sorted(set(indices))  # a dropped frame still takes its index


def test_snow_texture_and_low_sun_change_the_snow() -> None:
    def snow_pixels(config: Config) -> np.ndarray:
        frames, _, sim = _frames(config, 0, ticks=10)
        sim.close()
        frame = frames[-1]
        assert frame is not None
        return frame.rgb[-60:].reshape(-1, 3).astype(float)  # the snow just ahead of the skis

    clean = snow_pixels(Config())
    textured = snow_pixels(_config(surface__texture_strength=0.3))
    # grain, ruts and shading of contrast 0.3 (the pattern's spread is about 0.1: about 7 levels on the snow)
    assert textured.std(axis=0).mean() > max(2.0 * clean.std(axis=0).mean(), 4.0)
    assert textured.mean() < clean.mean()  # the texture only darkens
    low_sun = snow_pixels(_config(preset="low_sun"))
    # a sun 12 deg above the horizon lights the snow at a grazing angle, under a dimmer sky: darker snow
    assert low_sun.mean() < 0.85 * clean.mean()
