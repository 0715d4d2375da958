"""COCO detection boxes for saved frames: the ground truth from a frame's label, the detector's boxes in the COCO
results format, and the standard metrics computed by pycocotools' ``COCOeval`` (not re-implemented here).

Categories: 1 ``red_panel``, 2 ``blue_panel`` (one box per gate panel), 3 ``rock``, 4 ``tree``. A box is
``[u, v, width, height]`` in pixels, ``u, v`` its top-left corner: a label's inclusive pixel-index box
``[u0, v0, u1, v1]`` (the pixels the segmentation mask gives the object) is ``[u0, v0, u1 - u0 + 1, v1 - v0 + 1]``,
and so is a detection's ``PixelBox`` (inclusive pixel-centre coordinates, sub-pixel). Image ids are the frame
indices of the dataset (``frames/NNNNNN.png`` is image NNNNNN), annotation ids count from 1.

**The range rule.** The detector reports nothing beyond its configured range (``perception.detector.max_range_m``),
so a ground-truth object farther than that from the camera is marked ``iscrowd: 1``: COCOeval then counts it as
no miss, and a detection that overlaps it as neither a true nor a false positive. It stays in the file (a learned
detector's training may still use it). The distance is the label's: for a gate, its ``range_m`` (camera to the
middle of its pole bases on the snow; both panels take it), for an obstacle, camera to its ``world_m``.

**What the detector claims** (``DetectorClaims``, optional: ``autoski perceive`` scores with it beside the figures
above, never instead of them). Beyond the range rule, ground truth the detector does not claim to find by its own
limits is ``iscrowd: 1`` too: a box smaller than the smallest blob it keeps (``perception.detector.min_panel_area_px``
for a panel, ``min_obstacle_area_px`` for a rock or a tree; the pixels of the box, which is what its test counts),
and a panel box on the top or bottom image row smaller than ``min_cut_panel_area_px`` (a panel cut there: its height
is unknown, and the detector keeps only the box of a big one, in no gate).

**Detections.** Every panel the detector accepted (``Detections.panels``: in a gate or not, cut by the image
border, partly hidden, or with a range that reads beyond ``max_range_m``), its box with its score (how sure the
detector is of the box: ``GateDetector._panel_score``); an ``ObstacleDetection`` its ``box_px`` with score 1 (the
detector gives obstacles no score). Detections without panel boxes (made by something other than the detector) give
the box of each pole's panel (``PoleDetection.panel_box_px``) with the gate's ``score``.
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from perception.config import DetectorConfig
from perception.dataset import FrameLabel
from perception.messages import Detections, PixelBox

CATEGORIES: tuple[dict[str, Any], ...] = (
    {"id": 1, "name": "red_panel"}, {"id": 2, "name": "blue_panel"}, {"id": 3, "name": "rock"},
    {"id": 4, "name": "tree"},
)
CATEGORY_ID: dict[str, int] = {str(c["name"]): int(c["id"]) for c in CATEGORIES}
RANGE_RULE = "ground truth farther than max_range_m from the camera is iscrowd: 1 (ignored: no miss, no false positive)"
OBSTACLE_SCORE = 1.0  # obstacle detections carry no score
CLAIMS_RULE = ("and ground truth the detector does not claim is iscrowd: 1 too: a box of fewer pixels than its "
               "smallest blob (min_panel_area_px for a panel, min_obstacle_area_px for a rock or a tree), a panel box "
               "on the top or bottom image row (cut there: its height is unknown) smaller than min_cut_panel_area_px")


@dataclass(frozen=True)
class DetectorClaims:
    """What the detector claims to find, besides its range (module docstring): boxes of at least its smallest blob,
    panels whose full height is in the image (``height_px`` rows) or, cut by its top or bottom row, at least
    ``min_cut_panel_area_px``."""

    min_panel_area_px: float
    min_obstacle_area_px: float
    height_px: int
    min_cut_panel_area_px: float

    @staticmethod
    def of(cfg: DetectorConfig, height_px: int) -> DetectorClaims:
        return DetectorClaims(float(cfg.min_panel_area_px), float(cfg.min_obstacle_area_px), height_px,
                              float(cfg.min_cut_panel_area_px))

    def claims(self, category_id: int, bbox: Sequence[float]) -> bool:
        """Whether the detector claims to find the ground-truth box ``bbox`` (COCO ``[u, v, w, h]``) of
        ``category_id``."""
        _, v, w, h = bbox
        panel = category_id in (CATEGORY_ID["red_panel"], CATEGORY_ID["blue_panel"])
        if w * h < (self.min_panel_area_px if panel else self.min_obstacle_area_px):
            return False
        cut = panel and (v <= 0.0 or v + h >= self.height_px)
        return not cut or w * h >= self.min_cut_panel_area_px


def _coco_box(u0: float, v0: float, u1: float, v1: float) -> list[float] | None:
    """COCO ``[u, v, w, h]`` of an inclusive pixel box; None when it is no box (non-finite or inverted)."""
    if not all(math.isfinite(x) for x in (u0, v0, u1, v1)) or u1 < u0 or v1 < v0:
        return None
    return [u0, v0, u1 - u0 + 1.0, v1 - v0 + 1.0]


def coco_image(index: int, width_px: int, height_px: int) -> dict[str, Any]:
    """The ``images`` record of frame ``index``."""
    return {"id": index, "file_name": f"frames/{index:06d}.png", "width": width_px, "height": height_px}


def coco_annotations(label: FrameLabel, image_id: int, next_id: int, max_range_m: float,
                     claims: DetectorClaims | None = None) -> list[dict[str, Any]]:
    """The ground-truth boxes of one frame's label (ids from ``next_id``): its gates' panels and its rocks and trees;
    those farther than ``max_range_m`` from the camera are ``iscrowd: 1`` (the range rule), and with ``claims`` so
    are those the detector does not claim to find. Obstacles of another kind and boxes that are no box are left
    out (the same boxes, the same ids with or without ``claims``)."""
    out: list[dict[str, Any]] = []
    for g in label.gates:
        for box in g.panels_px:
            bbox = _coco_box(*box)
            if bbox is not None:
                out.append({"category_id": CATEGORY_ID[f"{g.color}_panel"], "bbox": bbox,
                            "iscrowd": int(not g.range_m <= max_range_m)})
    for o in label.obstacles:
        bbox = _coco_box(*o.box_px)
        if o.kind in ("rock", "tree") and bbox is not None:
            distance = math.dist(o.world_m, label.camera_position_w_m)
            out.append({"category_id": CATEGORY_ID[o.kind], "bbox": bbox, "iscrowd": int(not distance <= max_range_m)})
    for k, a in enumerate(out):
        a.update({"id": next_id + k, "image_id": image_id, "area": a["bbox"][2] * a["bbox"][3]})
        if claims is not None and not claims.claims(a["category_id"], a["bbox"]):
            a["iscrowd"] = 1
    return out


def coco_ground_truth(images: Sequence[dict[str, Any]], annotations: Sequence[dict[str, Any]],
                      max_range_m: float, claims: DetectorClaims | None = None) -> dict[str, Any]:
    """A COCO detection ground-truth file; its ``info`` names the range rule and the range (and the claims rule
    when the annotations were made with ``claims``)."""
    info: dict[str, Any] = {"description": "autoski saved frames: gate panels, rocks and trees",
                            "max_range_m": max_range_m, "range_rule": RANGE_RULE}
    if claims is not None:
        info.update(claims_rule=CLAIMS_RULE, min_panel_area_px=claims.min_panel_area_px,
                    min_obstacle_area_px=claims.min_obstacle_area_px,
                    min_cut_panel_area_px=claims.min_cut_panel_area_px)
    return {"info": info, "images": list(images), "annotations": list(annotations),
            "categories": [dict(c) for c in CATEGORIES]}


def _result(image_id: int, category_id: int, box: PixelBox, score: float) -> dict[str, Any] | None:
    bbox = _coco_box(box.u0_px, box.v0_px, box.u1_px, box.v1_px)
    if bbox is None:
        return None
    return {"image_id": image_id, "category_id": category_id, "bbox": [round(x, 3) for x in bbox],
            "score": round(float(score), 4)}


def coco_results(detections: Detections, image_id: int) -> list[dict[str, Any]]:
    """One frame's detections in the COCO results format: a box per panel the detector accepted
    (``Detections.panels``, with its score) and per obstacle (score 1). Detections without panel boxes (made by
    something other than the detector) give the panel boxes of their gates' poles, with the gate's score."""
    out: list[dict[str, Any] | None] = []
    if detections.panels:
        out.extend(_result(image_id, CATEGORY_ID[f"{p.color.value}_panel"], p.box_px, p.score)
                   for p in detections.panels)
    else:
        for g in detections.gates:
            cat = CATEGORY_ID[f"{g.color.value}_panel"]
            out.extend(_result(image_id, cat, p.panel_box_px, g.score) for p in g.poles)
    for o in detections.obstacles:
        out.append(_result(image_id, CATEGORY_ID[o.kind.value], o.box_px, OBSTACLE_SCORE))
    return [r for r in out if r is not None]


@dataclass(frozen=True)
class CocoFigures:
    """COCOeval's figures (area "all"; None where undefined: no ground truth to score)."""

    ap: float | None  # AP averaged over IoU 0.50:0.05:0.95, maxDets 100
    ap50: float | None  # AP at IoU 0.50
    ap75: float | None  # AP at IoU 0.75
    ar100: float | None  # recall averaged over IoU 0.50:0.95, at most 100 detections per image
    annotations: int  # ground-truth boxes scored (not iscrowd)
    ignored: int  # ground-truth boxes marked iscrowd (beyond the range)
    detections: int


@dataclass(frozen=True)
class CocoMetrics:
    overall: CocoFigures
    categories: dict[str, CocoFigures]  # by category name


def _mean(values: np.ndarray) -> float | None:
    kept = values[values > -1]
    return float(np.mean(kept)) if kept.size else None


def _stat(x: float) -> float | None:
    return float(x) if x > -1 else None


def coco_evaluate(ground_truth: Mapping[str, Any], results: Iterable[Mapping[str, Any]]) -> CocoMetrics:
    """COCOeval (bbox) of ``results`` against ``ground_truth`` (a COCO detection file as a mapping), overall
    (``COCOeval.stats``) and per category (its ``eval`` arrays: precision [IoU, recall, category, area, maxDets],
    recall [IoU, category, area, maxDets], area "all", maxDets 100). Neither argument is changed; pycocotools'
    progress messages are swallowed."""
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    if not ground_truth["images"]:  # no frame: nothing to score
        none = CocoFigures(None, None, None, None, 0, 0, 0)
        return CocoMetrics(none, {str(c["name"]): none for c in ground_truth["categories"]})
    gt_anns = [dict(a) for a in ground_truth["annotations"]]
    res = [dict(r, bbox=list(r["bbox"])) for r in results]  # loadRes writes into its records
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO()
        gt.dataset = {"info": dict(ground_truth.get("info", {})), "images": [dict(i) for i in ground_truth["images"]],
                      "annotations": gt_anns, "categories": [dict(c) for c in ground_truth["categories"]]}
        gt.createIndex()
        if res:
            dt = gt.loadRes(res)
        else:  # loadRes cannot take an empty list
            dt = COCO()
            dt.dataset = {"images": list(gt.dataset["images"]), "annotations": [],
                          "categories": list(gt.dataset["categories"])}
            dt.createIndex()
        ev = COCOeval(gt, dt, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    stats = ev.stats
    precision, recall = ev.eval["precision"], ev.eval["recall"]
    iou50 = int(np.argmin(np.abs(ev.params.iouThrs - 0.5)))
    iou75 = int(np.argmin(np.abs(ev.params.iouThrs - 0.75)))
    area_all = ev.params.areaRngLbl.index("all")
    m100 = ev.params.maxDets.index(100)

    def counts(cat: int | None) -> tuple[int, int, int]:
        anns = [a for a in gt_anns if cat is None or a["category_id"] == cat]
        crowd = sum(1 for a in anns if a.get("iscrowd", 0))
        return len(anns) - crowd, crowd, sum(1 for r in res if cat is None or r["category_id"] == cat)

    overall = CocoFigures(_stat(stats[0]), _stat(stats[1]), _stat(stats[2]), _stat(stats[8]), *counts(None))
    cats: dict[str, CocoFigures] = {}
    for k, cat_id in enumerate(ev.params.catIds):
        name = str(gt.cats[cat_id]["name"])
        p = precision[:, :, k, area_all, m100]
        cats[name] = CocoFigures(_mean(p), _mean(p[iou50]), _mean(p[iou75]), _mean(recall[:, k, area_all, m100]),
                                 *counts(cat_id))
    return CocoMetrics(overall, cats)
