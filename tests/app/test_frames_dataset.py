"""Saved-frame datasets: recording along a run, labels consistent with the pixels, the reader's handling
of corrupt, truncated, missing or wrong-size frames and broken labels."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from autoski.config import Config, ConfigError
from autoski.frames import record_frames
from autoski.openloop import ConstantEdging
from perception.dataset import Dataset
from sim.course import Bumps, Course, Gate, Obstacle, Slope, Start


def short_course() -> Course:
    gates = (Gate(x_m=18.0, y_m=1.6, width_m=4.0, color="red"), Gate(x_m=33.0, y_m=-1.7, width_m=4.0, color="blue"))
    return Course(name="short", seed=1, slope=Slope(length_m=60.0, width_m=30.0, angle_deg=7.0, profile=(),
                                                    bumps=Bumps(amplitude_m=0.02)),
                  start=Start(x_m=5.0, y_m=0.0, heading_deg=0.0, speed_mps=3.0), gates=gates,
                  obstacles=(Obstacle(x_m=26.0, y_m=2.5, radius_m=0.5, kind="rock"),), finish_x_m=40.0)


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("frames")
    summary = record_frames(short_course(), Config(), 3, out, ConstantEdging(0.0), every=1, augment_kinds=(),
                            coco=True, progress=False)
    assert summary["status"] == "finished"
    return out


def test_recorded_dataset_reads_back_and_labels_match_pixels(dataset_dir: Path) -> None:
    ds = Dataset(dataset_dir)
    frames = list(ds.frames())
    assert ds.problems == []
    # about 8 s of skiing at 10 Hz
    assert len(frames) == ds.manifest.frames >= 40
    checked = 0
    for fr in frames:
        hsv = cv2.cvtColor(fr.image, cv2.COLOR_RGB2HSV)
        boxes = [(g.gate_id, b) for g in fr.label.gates for b in g.panels_px]

        def overlaps(gid: int, b: tuple[float, float, float, float],
                     boxes: list[tuple[int, tuple[float, float, float, float]]] = boxes) -> bool:
            return any(o != gid and not (c[0] > b[2] or c[2] < b[0] or c[1] > b[3] or c[3] < b[1]) for o, c in boxes)

        for g in fr.label.gates:
            for u0, v0, u1, v1 in g.panels_px:
                # small boxes, and boxes of panels seen behind another gate's panel, are skipped
                if (u1 - u0 + 1) * (v1 - v0 + 1) < 20 or overlaps(g.gate_id, (u0, v0, u1, v1)):
                    continue
                patch = hsv[int(v0):int(v1) + 1, int(u0):int(u1) + 1].reshape(-1, 3)
                hue, sat = patch[:, 0], patch[:, 1]
                saturated = sat > 120
                assert saturated.mean() > 0.5
                h = hue[saturated]
                frac = ((h < 10) | (h > 170)).mean() if g.color == "red" else ((h > 100) & (h < 135)).mean()
                assert frac > 0.9, (fr.index, g.gate_id, g.color, frac)
                checked += 1
    assert checked >= 40
    coco = json.loads((dataset_dir / "coco.json").read_text())
    n_boxes = sum(len(g.panels_px) for fr in frames for g in fr.label.gates) + \
        sum(len(fr.label.obstacles) for fr in frames)
    assert len(coco["annotations"]) == n_boxes
    assert len(coco["images"]) == len(frames)


def test_reader_reports_and_skips_bad_frames(dataset_dir: Path, tmp_path: Path) -> None:
    import shutil

    root = tmp_path / "copy"
    shutil.copytree(dataset_dir, root)
    png = root / "frames" / "000002.png"
    png.write_bytes(png.read_bytes()[:200])  # truncated
    (root / "frames" / "000003.png").write_bytes(b"not a png at all")  # corrupt
    (root / "frames" / "000004.png").unlink()  # missing
    small = np.zeros((10, 12, 3), dtype=np.uint8)
    cv2.imwrite(str(root / "frames" / "000005.png"), small)  # wrong size
    (root / "labels" / "000006.json").write_text('{"t_s": 1.0, "camera": ')  # broken JSON
    lab = json.loads((root / "labels" / "000007.json").read_text())
    del lab["skier"]
    (root / "labels" / "000007.json").write_text(json.dumps(lab))  # missing key
    ds = Dataset(root)
    good = list(ds.frames())
    bad = {p.index: p.reason for p in ds.problems}
    assert sorted(bad) == [2, 3, 4, 5, 6, 7]
    assert "corrupt" in bad[2] and "corrupt" in bad[3]
    assert bad[4] == "missing frame"
    assert "wrong size" in bad[5]
    assert "unreadable label" in bad[6]
    assert "skier" in bad[7]
    assert len(good) == ds.manifest.frames - 6


def test_not_a_dataset(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"manifest\.json"):
        Dataset(tmp_path)
    (tmp_path / "manifest.json").write_text('{"format": "something-else"}')
    with pytest.raises(ConfigError, match="format"):
        Dataset(tmp_path)
