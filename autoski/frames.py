"""Saved-frame datasets from simulated runs: ``autoski frames record`` (DESIGN.md section 6).

Runs an episode with a driver (by default the open-loop straight run; any ``Driver`` works),
renders the trunk camera at its rate and keeps every K-th frame: the RGB image (optionally
degraded: noise, exposure, blur), its ground-truth label from the segmentation mask
(``sim.labels``), and a manifest with the camera intrinsics, the course and the seed. ``--coco``
adds a COCO detection file (gate panels and obstacles as boxes) for users who train learned
detectors, built by ``perception.coco`` like the ground truth ``autoski perceive`` scores against: objects
beyond the detector's range (``perception.detector.max_range_m``, written into the file's ``info``) are
``iscrowd: 1``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from autoski.config import Config, for_course, to_mapping, write_text_atomic
from autoski.runner import Driver, DriverInfo, EpisodeInterrupted, run_episode
from perception.augment import augment
from perception.coco import coco_annotations, coco_ground_truth, coco_image
from perception.dataset import DatasetWriter, parse_label
from sim.course import Course
from sim.labels import frame_label
from sim.messages import StepResult


def record_frames(course: Course, config: Config, seed: int, out: Path, driver: Driver, *, every: int,
                  augment_kinds: tuple[str, ...], coco: bool, progress: bool) -> dict[str, Any]:
    """Record a dataset into ``out``; returns a summary (frames, gates labelled, episode status). A course that
    names its snow is skied on it, and the manifest's config says so (``autoski.config.for_course``)."""
    config = for_course(config, course)
    cam = config.camera
    max_range_m = config.perception.detector.max_range_m  # the COCO file's range rule (perception.coco)
    manifest = {
        "camera": {"width_px": cam.width_px, "height_px": cam.height_px, "fx_px": cam.fx_px, "fy_px": cam.fy_px,
                   "cx_px": cam.cx_px, "cy_px": cam.cy_px, "hfov_deg": cam.hfov_deg,
                   "pitch_down_deg": cam.pitch_down_deg},
        "course": to_mapping(course), "seed": seed, "every": every, "augment": list(augment_kinds),
        "config": to_mapping(config),
    }
    writer = DatasetWriter(out, manifest)
    rng = np.random.default_rng([seed, 7])
    seen = {"frames": 0, "gate_labels": 0}
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    sim_ref: dict[str, Any] = {}

    def on_tick(result: StepResult, _info: DriverInfo) -> None:
        frame = result.observation.frame
        if frame is None:
            return
        seen["frames"] += 1
        if frame.index % every:
            return
        scene = sim_ref["sim"].scene
        t = result.truth
        label = frame_label(scene, course, frame, (t.x_m, t.y_m, t.heading_rad))
        rgb = augment(frame.rgb, augment_kinds, rng) if augment_kinds else frame.rgb
        index = writer.add(rgb, label)
        seen["gate_labels"] += len(label["gates"])
        if coco:
            images.append(coco_image(index, cam.width_px, cam.height_px))
            annotations.extend(coco_annotations(parse_label(label), index, len(annotations) + 1, max_range_m))

    try:
        result = run_episode(course, config, seed, driver, render=True, progress=progress, on_tick=on_tick,
                             on_reset=lambda sim: sim_ref.__setitem__("sim", sim))
    except EpisodeInterrupted as stop:  # Ctrl-C: the frames so far make a valid dataset (status interrupted)
        result = stop.result
    writer.close()
    if coco:
        write_text_atomic(out / "coco.json", json.dumps(coco_ground_truth(images, annotations, max_range_m)))
    return {"frames_written": writer.count, "frames_rendered": seen["frames"], "gate_labels": seen["gate_labels"],
            "status": result.status.value}
