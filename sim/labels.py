"""Ground-truth labels of a rendered frame (the ``labels/NNNNNN.json`` of a saved-frames dataset).

From the segmentation mask (which body each pixel shows) and the scene's geometry: every gate with a
pole or a panel in view, its poles' bases on the snow in W, their pixels through the camera's pinhole
and whether the pole itself is visible; the pixel boxes of its visible panels; the obstacles in view
with their boxes. Format: ``perception.dataset`` (DESIGN.md section 6).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.course import Course
from sim.messages import CameraFrame
from sim.scene import CameraView, LabelKind, Scene, rotation_to_quaternion

MIN_PIXELS = 2


def _box(rows: np.ndarray, cols: np.ndarray) -> list[float]:
    return [float(cols.min()), float(rows.min()), float(cols.max()), float(rows.max())]


def frame_label(scene: Scene, course: Course, frame: CameraFrame,
                skier_xy_heading: tuple[float, float, float]) -> dict[str, Any]:
    """The label record of one frame."""
    seg = frame.segmentation
    ids, counts = np.unique(seg, return_counts=True)
    present = {int(i) for i, c in zip(ids, counts) if c >= MIN_PIXELS}
    pose = CameraView(position_w=frame.position_w, rotation_w=frame.rotation_w)
    gates: dict[int, dict[str, Any]] = {}
    panel_boxes: dict[int, list[list[float]]] = {}
    pole_visible: dict[tuple[int, int], bool] = {}
    obstacles: list[dict[str, Any]] = []
    for body, label in scene.labels.items():
        if body not in present:
            continue
        if label.kind is LabelKind.POLE:
            pole_visible[(label.index, label.part)] = True
            gates.setdefault(label.index, {})
        elif label.kind is LabelKind.PANEL:
            rows, cols = np.nonzero(seg == body)
            panel_boxes.setdefault(label.index, []).append(_box(rows, cols))
            gates.setdefault(label.index, {})
        elif label.kind is LabelKind.OBSTACLE:
            rows, cols = np.nonzero(seg == body)
            o = course.obstacles[label.index]
            w = scene.obstacle_positions[label.index]
            obstacles.append({"id": label.index, "kind": o.kind, "world_m": [float(v) for v in w],
                              "radius_m": o.radius_m, "box_px": _box(rows, cols)})
    out_gates = []
    for gi in sorted(gates):
        g = course.gates[gi]
        bases = scene.pole_bases[gi]
        uv, _front = scene.project(pose, bases)
        centre = bases.mean(axis=0)
        poles = [{"world_m": [float(v) for v in bases[k]], "base_px": [float(uv[k, 0]), float(uv[k, 1])],
                  "visible": bool(pole_visible.get((gi, k), False))} for k in range(2)]
        out_gates.append({"id": gi, "color": g.color,
                          "range_m": float(np.linalg.norm(centre - frame.position_w)),
                          "poles": poles, "panels_px": panel_boxes.get(gi, [])})
    sx, sy, sh = skier_xy_heading
    return {
        "t_s": frame.t_s,
        "camera": {"position_m": [float(v) for v in frame.position_w],
                   "quaternion_xyzw": list(rotation_to_quaternion(frame.rotation_w))},
        "camera_s": {"position_m": [float(v) for v in frame.position_s],
                     "quaternion_xyzw": list(rotation_to_quaternion(frame.rotation_s))},
        "skier": {"x_m": sx, "y_m": sy, "heading_rad": sh},
        "gates": out_gates,
        "obstacles": sorted(obstacles, key=lambda o: int(o["id"])),
    }

