"""COCO detection metrics (``perception.coco``): pycocotools' COCOeval on synthetic cases whose figures follow by
hand (and from an independent 101-point interpolated AP written here), the range rule (ground truth beyond the
detector's range is no miss and no false positive), the claims rule (boxes below the detector's smallest blob and
panels cut at the top or bottom are ignored when asked for), the box convention and the results format: a box per
panel of ``Detections.panels`` with its score (the gates' pole boxes for detections without panels)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
from pycocotools.coco import COCO

from perception.coco import (
    CATEGORY_ID,
    CLAIMS_RULE,
    OBSTACLE_SCORE,
    DetectorClaims,
    coco_annotations,
    coco_evaluate,
    coco_ground_truth,
    coco_image,
    coco_results,
)
from perception.config import DetectorConfig
from perception.dataset import FrameLabel, GateLabel, ObstacleLabel, PoleLabel
from perception.messages import (
    CameraPose,
    Detections,
    GateColor,
    GateDetection,
    GateExtent,
    ObstacleDetection,
    ObstacleKind,
    PanelBoxDetection,
    PixelBox,
    PoleDetection,
    PoleSide,
    RangeSource,
)

W, H = 320, 240
Box = tuple[float, float, float, float]  # inclusive pixel indices u0, v0, u1, v1


def _gate(gid: int, color: str, range_m: float, panels: Sequence[Box]) -> GateLabel:
    pole = PoleLabel((range_m, 0.0, 0.0), (0.0, 0.0), True)
    return GateLabel(gid, color, range_m, (pole, pole), tuple(panels))


def _label(gates: Sequence[GateLabel] = (), obstacles: Sequence[ObstacleLabel] = ()) -> FrameLabel:
    q = (0.0, 0.0, 0.0, 1.0)
    return FrameLabel(0.0, (0.0, 0.0, 1.0), q, (0.0, 0.0, 1.0), q, 0.0, 0.0, 0.0, tuple(gates), tuple(obstacles))


def _ground_truth(labels: Sequence[FrameLabel], max_range_m: float = 30.0) -> dict[str, Any]:
    images: list[dict[str, Any]] = []
    anns: list[dict[str, Any]] = []
    for i, lab in enumerate(labels):
        images.append(coco_image(i, W, H))
        anns.extend(coco_annotations(lab, i, len(anns) + 1, max_range_m))
    return coco_ground_truth(images, anns, max_range_m)


def _result(image_id: int, category: str, box: Box, score: float) -> dict[str, Any]:
    u0, v0, u1, v1 = box
    return {"image_id": image_id, "category_id": CATEGORY_ID[category], "bbox": [u0, v0, u1 - u0 + 1, v1 - v0 + 1],
            "score": score}


def _iou(a: Box, b: Box) -> float:
    """IoU of two inclusive pixel boxes (their pixel areas)."""
    iw = min(a[2], b[2]) - max(a[0], b[0]) + 1
    ih = min(a[3], b[3]) - max(a[1], b[1]) + 1
    inter = max(0.0, iw) * max(0.0, ih)

    def area(x: Box) -> float:
        return (x[2] - x[0] + 1) * (x[3] - x[1] + 1)

    return inter / (area(a) + area(b) - inter)


def _ap_101(hits_by_score: Sequence[bool], n_truth: int) -> float:
    """AP as COCO defines it, computed here without pycocotools: detections in descending score, precision made
    non-increasing from the right, read at the recalls 0, 0.01, ..., 1 (0 past the last recall reached)."""
    tp = fp = 0
    points: list[tuple[float, float]] = []
    for hit in hits_by_score:
        tp, fp = tp + hit, fp + (not hit)
        points.append((tp / n_truth, tp / (tp + fp)))
    total = 0.0
    for k in range(101):
        r = k / 100
        total += max((p for rc, p in points if rc >= r - 1e-12), default=0.0)
    return total / 101


# four red panels 10 x 12 px, two on each of two frames
PANELS: tuple[tuple[Box, Box], ...] = ((100, 50, 109, 61), (150, 50, 159, 61)), ((60, 40, 69, 51), (200, 45, 209, 56))


def _shift(b: Box, du: float) -> Box:
    return (b[0] + du, b[1], b[2] + du, b[3])


def _four_panels() -> dict[str, Any]:
    return _ground_truth([_label([_gate(0, "red", 10.0, pair)]) for pair in PANELS])


def test_perfect_detections_score_one() -> None:
    gt = _four_panels()
    res = [_result(i, "red_panel", b, 0.9) for i, pair in enumerate(PANELS) for b in pair]
    m = coco_evaluate(gt, res)
    assert m.overall.ap == pytest.approx(1.0) and m.overall.ap50 == pytest.approx(1.0)
    assert m.overall.ar100 == pytest.approx(1.0)
    red = m.categories["red_panel"]
    assert red.ap == pytest.approx(1.0) and (red.annotations, red.ignored, red.detections) == (4, 0, 4)
    assert m.categories["rock"].ap is None  # no ground truth of that category: undefined, not 0


@pytest.mark.parametrize("shifted_scores_higher", [False, True])
def test_half_the_boxes_shifted_below_iou_half(shifted_scores_higher: bool) -> None:
    gt = _four_panels()
    res, hits = [], []
    for i, (exact, moved) in enumerate(PANELS):
        assert _iou(_shift(moved, 6), moved) < 0.5
        s_exact, s_moved = (0.6, 0.8) if shifted_scores_higher else (0.8, 0.6)
        res += [_result(i, "red_panel", exact, s_exact - 0.01 * i), _result(i, "red_panel", _shift(moved, 6), s_moved)]
    for r in sorted(res, key=lambda r: -r["score"]):
        u, v, w, h = r["bbox"]
        hits.append(any(_iou((u, v, u + w - 1, v + h - 1), b) >= 0.5 for b in PANELS[r["image_id"]]))
    expected = _ap_101(hits, 4)
    # by hand: exact boxes first -> precision 1 up to recall 0.5, 51 of the 101 recall points; shifted first -> 1/2
    assert expected == pytest.approx(51 / 101 if not shifted_scores_higher else 0.5 * 51 / 101)
    m = coco_evaluate(gt, res)
    assert m.overall.ap50 == pytest.approx(expected, abs=1e-9)
    # the exact boxes match at every IoU threshold and the shifted ones at none: AP = AP50 = AP75, recall 1/2
    assert m.overall.ap == pytest.approx(expected, abs=1e-9) and m.overall.ap75 == pytest.approx(expected, abs=1e-9)
    assert m.overall.ar100 == pytest.approx(0.5, abs=1e-9)


def test_overall_is_the_mean_over_categories_with_truth() -> None:
    gt = _ground_truth([_label([_gate(0, "red", 10.0, PANELS[0]), _gate(1, "blue", 12.0, PANELS[1])])])
    res = [_result(0, "red_panel", b, 0.9) for b in PANELS[0]]  # the blue gate goes undetected
    m = coco_evaluate(gt, res)
    assert m.categories["red_panel"].ap == pytest.approx(1.0)
    assert m.categories["blue_panel"].ap == pytest.approx(0.0) and m.categories["blue_panel"].ar100 == 0.0
    assert m.overall.ap == pytest.approx(0.5) and m.overall.ap50 == pytest.approx(0.5)


def test_ground_truth_beyond_the_range_is_no_miss_and_no_false_positive() -> None:
    near, far = PANELS
    rock_near = ObstacleLabel(0, "rock", (20.0, 0.0, 1.0), 0.5, (10, 100, 29, 119))  # 20 m from the camera
    rock_far = ObstacleLabel(1, "rock", (0.0, 35.0, 1.0), 0.5, (250, 60, 255, 64))  # 35 m
    label = _label([_gate(0, "red", 12.0, near), _gate(1, "red", 31.0, far)], [rock_near, rock_far])
    anns = coco_annotations(label, 0, 1, 30.0)
    assert [a["iscrowd"] for a in anns] == [0, 0, 1, 1, 0, 1]
    assert [a["id"] for a in anns] == [1, 2, 3, 4, 5, 6]
    gt = _ground_truth([label])
    assert gt["info"]["max_range_m"] == 30.0
    found = [_result(0, "red_panel", b, 0.7) for b in near] + [_result(0, "rock", rock_near.box_px, 1.0)]
    m = coco_evaluate(gt, found)
    assert (m.overall.annotations, m.overall.ignored) == (3, 3)
    assert m.overall.ap50 == pytest.approx(1.0) and m.overall.ar100 == pytest.approx(1.0)
    # a detection of a far panel, even the best scored one, is no false positive
    m = coco_evaluate(gt, [*found, _result(0, "red_panel", far[0], 0.99), _result(0, "rock", rock_far.box_px, 1.0)])
    assert m.overall.ap == pytest.approx(1.0)
    # without the rule the far objects are misses: recall 1/2 of the panels and of the rocks
    m = coco_evaluate(_ground_truth([label], math.inf), found)
    assert m.overall.ignored == 0
    assert m.categories["red_panel"].ar100 == pytest.approx(0.5) and m.categories["rock"].ar100 == pytest.approx(0.5)


def test_no_detection_and_no_frame() -> None:
    m = coco_evaluate(_four_panels(), [])
    assert m.overall.ap == 0.0 and m.overall.ar100 == 0.0 and m.overall.detections == 0
    empty = coco_evaluate(coco_ground_truth([], [], 30.0), [])
    assert empty.overall.ap is None and empty.categories["red_panel"].ap50 is None
    blank = coco_evaluate(_ground_truth([_label()]), [])  # frames without any object
    assert blank.overall.ap is None and blank.overall.annotations == 0


def _pole(side: PoleSide, box: PixelBox) -> PoleDetection:
    return PoleDetection(side, (10.0, 0.0), ((0.01, 0.0), (0.0, 0.01)), 10.0, RangeSource.PANEL, (0.0, 0.0), box,
                         12.0, False)


def test_results_of_detections_without_panel_boxes_are_their_gates_pole_boxes_and_round_trip(tmp_path: Path
                                                                                               ) -> None:
    left, right = PixelBox(100.25, 50.0, 109.75, 61.5), PixelBox(150.0, 50.0, 159.0, 61.0)
    camera = CameraPose((0.0, 0.0, 1.0), ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    poles = (_pole(PoleSide.LEFT, left), _pole(PoleSide.RIGHT, right))
    gate = GateDetection(GateColor.RED, GateExtent.BOTH_POLES, poles, (10.0, 0.0), 4.0, 10.0, 0.83)
    rock = ObstacleDetection(ObstacleKind.ROCK, PixelBox(10.0, 100.0, 29.0, 119.0), (20.0, 0.0), 0.5,
                             ((0.01, 0.0), (0.0, 0.01)), 20.0)
    res = coco_results(Detections(0.0, camera, (gate,), (rock,)), 7)
    assert res == [
        {"image_id": 7, "category_id": 1, "bbox": [100.25, 50.0, 10.5, 12.5], "score": 0.83},
        {"image_id": 7, "category_id": 1, "bbox": [150.0, 50.0, 10.0, 12.0], "score": 0.83},
        {"image_id": 7, "category_id": 3, "bbox": [10.0, 100.0, 20.0, 20.0], "score": OBSTACLE_SCORE},
    ]
    # the label's inclusive boxes [u0, v0, u1, v1] -> [u0, v0, u1 - u0 + 1, v1 - v0 + 1], like the detections'
    label = _label([_gate(0, "red", 10.0, ((150, 50, 159, 61),))])
    gt = coco_ground_truth([coco_image(7, W, H)], coco_annotations(label, 7, 1, 30.0), 30.0)
    assert gt["annotations"][0]["bbox"] == [150, 50, 10, 12] and gt["annotations"][0]["area"] == 120
    gt_file, res_file = tmp_path / "gt.json", tmp_path / "res.json"
    gt_file.write_text(json.dumps(gt))
    res_file.write_text(json.dumps(res))
    coco_gt = COCO(str(gt_file))
    loaded = coco_gt.loadRes(str(res_file))
    assert sorted(loaded.getImgIds()) == [7] and len(loaded.getAnnIds()) == 3
    assert loaded.loadAnns(loaded.getAnnIds(catIds=[3]))[0]["bbox"] == [10.0, 100.0, 20.0, 20.0]
    # coco_evaluate leaves its arguments as they were (loadRes writes ids and areas into its records)
    before = json.dumps(res)
    coco_evaluate(gt, res)
    assert json.dumps(res) == before


CAMERA = CameraPose((0.0, 0.0, 1.0), ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))


def _panel(color: GateColor, box: PixelBox, score: float, gate_index: int | None = None, *, cut: bool = False,
           hidden: bool = False, beyond: bool = False) -> PanelBoxDetection:
    return PanelBoxDetection(color, box, score, 12.0, cut, hidden, beyond, gate_index)


def test_results_are_the_panel_boxes_whether_in_a_gate_or_not() -> None:
    left, right = PixelBox(100.25, 50.0, 109.75, 61.5), PixelBox(150.0, 50.0, 159.0, 61.0)
    poles = (_pole(PoleSide.LEFT, left), _pole(PoleSide.RIGHT, right))
    gate = GateDetection(GateColor.RED, GateExtent.BOTH_POLES, poles, (10.0, 0.0), 4.0, 10.0, 0.83)
    cut = PixelBox(0.0, 40.0, 6.0, 60.0)
    panels = (_panel(GateColor.RED, left, 0.97, 0), _panel(GateColor.RED, right, 0.95, 0),
              _panel(GateColor.BLUE, cut, 0.4, cut=True), _panel(GateColor.BLUE, PixelBox(200.0, 60.0, 203.0, 66.0),
                                                                 0.2, beyond=True))
    rock = ObstacleDetection(ObstacleKind.ROCK, PixelBox(10.0, 100.0, 29.0, 119.0), (20.0, 0.0), 0.5,
                             ((0.01, 0.0), (0.0, 0.01)), 20.0)
    res = coco_results(Detections(0.0, CAMERA, (gate,), (rock,), panels), 3)
    # one box per panel with the panel's own score (not the gate's), the cut and the far one too; obstacles score 1
    assert res == [
        {"image_id": 3, "category_id": 1, "bbox": [100.25, 50.0, 10.5, 12.5], "score": 0.97},
        {"image_id": 3, "category_id": 1, "bbox": [150.0, 50.0, 10.0, 12.0], "score": 0.95},
        {"image_id": 3, "category_id": 2, "bbox": [0.0, 40.0, 7.0, 21.0], "score": 0.4},
        {"image_id": 3, "category_id": 2, "bbox": [200.0, 60.0, 4.0, 7.0], "score": 0.2},
        {"image_id": 3, "category_id": 3, "bbox": [10.0, 100.0, 20.0, 20.0], "score": OBSTACLE_SCORE},
    ]


def test_a_badly_placed_box_scored_low_costs_less_ap_than_scored_high() -> None:
    """pycocotools ranks a category's boxes by score over all images: a wrong box ranked below every right one
    leaves AP at the right ones' precision, ranked above them it halves the first recall points."""
    gt = _four_panels()
    right = [_panel(GateColor.RED, PixelBox(*b), 0.9) for pair in PANELS for b in pair]
    wrong = PixelBox(*_shift(PANELS[0][0], 6))

    def ap50(wrong_score: float) -> float:
        res = [r for i, pair in enumerate(PANELS)
               for r in coco_results(Detections(0.0, CAMERA, (), (), tuple(right[2 * i:2 * i + 2])), i)]
        res += coco_results(Detections(0.0, CAMERA, (), (), (_panel(GateColor.RED, wrong, wrong_score),)), 0)
        m = coco_evaluate(gt, res).overall
        assert m.ap50 is not None
        return m.ap50

    assert ap50(0.1) == pytest.approx(1.0)
    assert ap50(0.95) < 0.9


def test_the_claims_rule_ignores_what_the_detector_does_not_claim() -> None:
    claims = DetectorClaims.of(DetectorConfig(), H)
    assert (claims.min_panel_area_px, claims.min_obstacle_area_px, claims.height_px,
            claims.min_cut_panel_area_px) == (10.0, 24.0, H, 400.0)
    whole = (100, 50, 109, 61)
    sliver = (120, 50, 120, 58)  # 1 x 9 px: below the smallest blob (10 px)
    # cut by the top image row, 11 x 11 px: below the smallest cut box kept (400 px); cut by the bottom row, 40 x 40
    top, bottom = (150, 0, 160, 10), (200, 200, 239, H - 1)
    left = (0, 60, 5, 75)  # cut by the left border: the detector reports those
    rock_small = ObstacleLabel(0, "rock", (15.0, 0.0, 1.0), 0.3, (10, 100, 14, 103))  # 5 x 4 = 20 px < 24
    rock = ObstacleLabel(1, "rock", (12.0, 0.0, 1.0), 0.5, (30, 100, 39, 107))
    far = _gate(1, "blue", 35.0, [(60, 40, 64, 46)])
    label = _label([_gate(0, "red", 10.0, [whole, sliver, top, bottom, left]), far], [rock_small, rock])
    plain = coco_annotations(label, 0, 1, 30.0)
    ruled = coco_annotations(label, 0, 1, 30.0, claims)
    assert [a["iscrowd"] for a in plain] == [0, 0, 0, 0, 0, 1, 0, 0]
    assert [a["iscrowd"] for a in ruled] == [0, 1, 1, 0, 0, 1, 1, 0]
    # the same boxes with the same ids either way: only the iscrowd marks differ
    assert [{k: v for k, v in a.items() if k != "iscrowd"} for a in plain] == \
        [{k: v for k, v in a.items() if k != "iscrowd"} for a in ruled]
    gt = coco_ground_truth([coco_image(0, W, H)], ruled, 30.0, claims)
    assert gt["info"]["claims_rule"] == CLAIMS_RULE and gt["info"]["min_panel_area_px"] == 10.0
    assert "claims_rule" not in coco_ground_truth([coco_image(0, W, H)], plain, 30.0)["info"]
    found = [_result(0, "red_panel", whole, 0.9), _result(0, "red_panel", left, 0.8),
             _result(0, "red_panel", bottom, 0.7), _result(0, "rock", rock.box_px, 1.0)]
    # what the detector found is all it claims: no miss under the rule, four of seven in range without it
    m = coco_evaluate(gt, found)
    assert m.overall.ap50 == pytest.approx(1.0) and (m.overall.annotations, m.overall.ignored) == (4, 4)
    without = coco_evaluate(coco_ground_truth([coco_image(0, W, H)], plain, 30.0), found)
    assert without.categories["red_panel"].ar100 == pytest.approx(0.6)
    assert without.categories["rock"].ar100 == pytest.approx(0.5)
