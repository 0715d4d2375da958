"""The detector under the conditions, on saved frames: one generated course (seed 130, 5 gates, chosen before any
measurement; tuning used courses 210-213) recorded under fog, the degraded camera, wind and moving skiers,
scored like ``autoski perceive`` (gates fully in view within 20 m).

Bounds: the issue's targets (precision >= 0.95, recall >= 0.90) less a margin for one short course (a miss is
1-2 % of its gates). The hazed-colour path is what holds in fog: without it (``chroma_min`` 1, no pixel can reach
it) the recall in fog falls below 0.6, the detector before the conditions.
"""

from __future__ import annotations

from pathlib import Path

from autoski.config import Config, replace_path
from autoski.frames import record_frames
from autoski.openloop import ConstantEdging
from autoski.perceive import camera_of, evaluate
from perception.dataset import Dataset
from perception.detector import GateDetector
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
