"""The detector under the conditions, on saved frames: one generated course (seed 130, 5 gates, chosen before any
measurement; tuning used courses 210-213) recorded under fog, the degraded camera, wind and moving skiers,
scored like ``autoski perceive`` (gates fully in view within 20 m).

Bounds: the issue's targets (precision >= 0.95, recall >= 0.90) less a margin for one short course (a miss is
1-2 % of its gates). The hazed-colour path is what holds in fog: without it (``chroma_min`` 1, no pixel can reach
it) the recall in fog falls below 0.6, the detector before the conditions. The course's obstacle (a tree 27.8 m down)
in fog: at 80 m visibility an object keeps exp(-3.912 d / 80) of its contrast to the snow (0.48 at 15 m), so the
absolute thresholds (dark below 0.5, green saturated above 0.35) lose it beyond 7-8 m; the row-relative darkness and
the hazed-green path find it from 12 m or farther.
"""

from __future__ import annotations

import math
from pathlib import Path

from autoski.config import Config, replace_path
from autoski.frames import record_frames
from autoski.openloop import ConstantEdging
from autoski.perceive import camera_of, evaluate
from perception.dataset import Dataset
from perception.detector import GateDetector
from perception.label_truth import camera_pose_s, obstacle_truths
from perception.metrics import DetectionSummary, summarize
from sim.course import GeneratorSpec, generate_course

SEED = 130
PRESETS = ("fog", "degraded_camera", "wind", "skiers")
PRECISION_MIN = 0.92
RECALL_MIN = 0.87


def _record(tmp_path: Path) -> dict[str, Path]:
    course = generate_course(SEED, GeneratorSpec(gates=5, obstacles=1))
    out = {}
    for preset in PRESETS:
        root = tmp_path / preset
        config = replace_path(Config(), "sim.conditions.preset", preset)
        record_frames(course, config, 0, root, ConstantEdging(0.0), every=2, augment_kinds=(), coco=False,
                      progress=False)
        out[preset] = root
    return out


def _score(root: Path, config: Config) -> DetectionSummary:
    ds = Dataset(root)
    return summarize(evaluate(ds, GateDetector(camera_of(ds), config.perception.gate,
                                               config.perception.detector)).gate_scores)


def _farthest_obstacle_m(root: Path, config: Config) -> float:
    """The farthest range at which an obstacle in view is detected (matched by kind, within 10 % of its range)."""
    ds = Dataset(root)
    det = GateDetector(camera_of(ds), config.perception.gate, config.perception.detector)
    farthest = 0.0
    for fr in ds.frames():
        found = det.detect(fr.image, camera_pose_s(fr.label), fr.label.t_s).obstacles
        for t in obstacle_truths(fr.label, det.camera):
            r = math.hypot(*t.center_s_m)
            if t.in_view and any(o.kind is t.kind and math.dist(o.ground_s_m, t.center_s_m) <= 0.1 * r + t.radius_m
                                 for o in found):
                farthest = max(farthest, r)
    return farthest


def test_gates_are_found_under_the_conditions(tmp_path: Path) -> None:
    # one test (a module fixture would record the datasets once per test worker)
    datasets = _record(tmp_path)
    for preset in PRESETS:
        s = _score(datasets[preset], Config())
        assert s.true_positives >= 20, preset  # the gates were in view
        assert s.precision >= PRECISION_MIN, (preset, s)
        assert s.recall >= RECALL_MIN, (preset, s)
    # fog needs the hazed-colour path
    without = _score(datasets["fog"], replace_path(Config(), "perception.detector.chroma_min", 1.0))
    assert without.recall < 0.6, without
    # the obstacle in fog: seen from 12 m with the contrast-relative thresholds, within 8 m without them
    assert _farthest_obstacle_m(datasets["fog"], Config()) >= 12.0
    absolute = replace_path(replace_path(Config(), "perception.detector.rock_contrast_min", 0.05),
                            "perception.detector.tree_haze_saturation_min", 1.0)
    assert 0.0 < _farthest_obstacle_m(datasets["fog"], absolute) <= 8.0
