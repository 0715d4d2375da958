"""Detector on synthetic slalom frames: precision/recall, ground-position error, robustness, distractors."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import synth

from autoski.config import Config, DetectorConfig
from perception.camera import PinholeCamera
from perception.detector import GateDetector
from perception.messages import CameraPose, Detections, GateColor, GateExtent, ObstacleKind, PoleSide, Pose2D
from perception.metrics import (
    DetectionSummary,
    MatchCriteria,
    ObstacleTruth,
    score_gate_frame,
    score_obstacle_frame,
    summarize,
)

CFG = Config()
CAM = PinholeCamera.from_config(CFG.camera)
DET = GateDetector(CAM, CFG.perception.gate, CFG.perception.detector)
CRIT = MatchCriteria(max_range_m=20.0)
STEP_M = 0.7
X_END_M = 130.0

Frame = tuple[np.ndarray, synth.FrameTruth, Detections, Pose2D]


def _run(scene: synth.Scene, degradation: Callable[[np.random.Generator], synth.Degradation],
         seed: int) -> list[Frame]:
    rng = np.random.default_rng(seed)
    line = synth.slalom_line(scene)
    out = []
    for x in np.arange(0.0, X_END_M, STEP_M):
        skier, cam = synth.skier_at(line, float(x))
        img, truth = synth.render(CAM, cam, skier, scene, degradation(rng), rng)
        out.append((img, truth, DET.detect(img, cam, float(x)), skier))
    return out


def _summary(frames: list[Frame], error_range_m: float = 15.0) -> DetectionSummary:
    return summarize((score_gate_frame(d.gates, t.gates, CRIT) for _, t, d, _ in frames), error_range_m)


@pytest.fixture(scope="module")
def clean() -> list[Frame]:
    return _run(synth.slalom_scene(n_gates=10), lambda rng: synth.Degradation(), 0)


@pytest.fixture(scope="module")
def degraded() -> list[Frame]:
    def deg(rng: np.random.Generator) -> synth.Degradation:
        return synth.Degradation(noise_sigma=8 / 255, exposure=float(rng.choice([0.7, 1.3])), blur_sigma_px=1.0)

    return _run(synth.slalom_scene(n_gates=10), deg, 1)


@pytest.fixture(scope="module")
def cluttered() -> tuple[synth.Scene, list[Frame]]:
    scene = synth.slalom_scene(n_gates=10, n_distractors=12, n_obstacles=10, rng=np.random.default_rng(5))
    return scene, _run(scene, lambda rng: synth.Degradation(noise_sigma=4 / 255), 2)


def test_precision_recall_clean(clean: list[Frame]) -> None:
    s = _summary(clean)
    print(s)
    assert s.true_positives > 100  # every gate scored in many frames
    assert s.precision >= 0.97
    assert s.recall >= 0.95


def test_ground_position_error_within_15_m(clean: list[Frame]) -> None:
    s = _summary(clean, 15.0)
    assert s.median_pole_error_m <= 0.25
    assert s.median_center_error_m <= 0.25
    assert s.p90_pole_error_m <= 0.6


def test_noise_exposure_blur_cost_little_f1(clean: list[Frame], degraded: list[Frame]) -> None:
    a, b = _summary(clean), _summary(degraded)
    print(a, b, sep="\n")
    assert b.f1 >= a.f1 - 0.05
    assert b.median_pole_error_m <= 0.35


def test_distractors_are_not_gates(cluttered: tuple[synth.Scene, list[Frame]]) -> None:
    scene, frames = cluttered
    near = 0
    visible = 0
    for _, _, det, skier in frames:
        for dist in scene.distractors:
            ds = skier.to_skier((dist.x_m, dist.y_m))
            if 2.0 < ds[0] < 20.0 and abs(math.atan2(ds[1], ds[0])) < math.radians(30):
                visible += 1
            for g in det.gates:
                pts = [p.ground_s_m for p in g.poles] + [g.center_s_m]
                if any(math.dist(p, ds) < 1.5 for p in pts):
                    near += 1
    assert visible > 30  # the distractors were in view
    assert near == 0
    s = _summary(frames)
    assert s.precision >= 0.97 and s.recall >= 0.95


def test_obstacles_detected_by_appearance() -> None:
    scene = synth.slalom_scene(n_gates=6, n_obstacles=12, n_distractors=6, rng=np.random.default_rng(7),
                               obstacle_y_m=(1.5, 4.0))
    frames = _run(scene, lambda rng: synth.Degradation(noise_sigma=4 / 255), 3)[::2]
    crit = MatchCriteria(max_range_m=15.0, base_distance_m=1.0, relative_distance=0.1)
    tp = fp = fn = 0
    errs: list[float] = []
    for _, truth, det, _ in frames:
        rocks_trees = [o for o in truth.obstacles if o.range_m > 3.0]
        r = score_obstacle_frame(det.obstacles, [ObstacleTruth(o.obstacle_id, o.kind, o.center_s_m, o.radius_m,
                                                               o.in_view) for o in rocks_trees], crit)
        tp, fn = tp + r.true_positives, fn + r.false_negatives
        errs.extend(r.center_errors_m)
        # a false positive: within the scored range, and no obstacle of its kind (at any range) within 10 % of its
        # range nor within 3 sigma of the position it reports (a far rock's range from a blob 6 px tall is off by
        # up to a fifth, and says so in its covariance)
        for o in det.obstacles:
            if o.range_m > crit.max_range_m + crit.detection_margin_m:
                continue
            inv = np.linalg.inv(np.asarray(o.cov_s_m2))
            explained = False
            for t in truth.obstacles:
                dv = np.subtract(t.center_s_m, o.ground_s_m)
                close = float(np.hypot(*dv)) <= max(1.0, 0.1 * t.range_m) + t.radius_m
                explained |= t.kind is o.kind and (close or float(dv @ inv @ dv) <= 9.0)
            fp += not explained
    print(tp, fp, fn, np.median(errs))
    assert tp > 30
    assert tp / (tp + fn) >= 0.8
    assert tp / (tp + fp) >= 0.9
    assert float(np.median(errs)) <= 0.5


def test_partial_occlusion_keeps_the_gate() -> None:
    """A grey patch over the inner 40 % of one panel: the gate is still found, its poles within 0.5 m."""
    found = 0
    for d in (6.0, 9.0, 12.0, 15.0):
        scene = synth.Scene((synth.Gate(d, 0.3, 4.0, GateColor.RED),))
        cam = synth.camera_pose(0.0)
        _, truth = synth.render(CAM, cam, Pose2D(0, 0, 0), scene)
        u0, v0, u1, v1 = truth.panel_boxes_px[0][1]  # the right pole's panel; its inner edge is on the left
        occ = (int(u0), int(v0) - 2, int(u0 + 0.4 * (u1 - u0)), int(v1) + 2)
        img, _ = synth.render(CAM, cam, Pose2D(0, 0, 0), scene, synth.Degradation(occluders_px=(occ,)))
        det = DET.detect(img, cam, 0.0)
        g = truth.gates[0]
        for gd in det.gates:
            for p in gd.poles:
                want = g.left_pole_s_m if p.side is PoleSide.LEFT else g.right_pole_s_m
                if p.side is not PoleSide.UNKNOWN:
                    assert math.dist(p.ground_s_m, want) < 0.5
        found += bool(det.gates)
    assert found == 4


def test_gate_cut_by_the_image_border_gives_its_visible_pole_only() -> None:
    """A gate whose left panel is outside the image: only the right pole, on the right side (or unknown)."""
    for d, y in ((8.0, 5.4), (12.0, 7.6)):
        scene = synth.Scene((synth.Gate(d, y, 4.0, GateColor.BLUE),))
        cam = synth.camera_pose(0.0)
        img, truth = synth.render(CAM, cam, Pose2D(0, 0, 0), scene)
        g = truth.gates[0]
        assert not g.fully_in_view
        det = DET.detect(img, cam, 0.0)
        assert det.gates, "the visible panel is reported"
        for gd in det.gates:
            assert gd.extent is not GateExtent.BOTH_POLES
            p = gd.poles[0]
            assert p.side is not PoleSide.LEFT
            ref = g.right_pole_s_m if p.side is PoleSide.RIGHT else (g.right_pole_s_m[0], g.right_pole_s_m[1] + 0.25)
            assert math.dist(p.ground_s_m, ref) < 0.6


def test_trunk_roll_is_handled() -> None:
    """Leaning the trunk 30 deg rolls the image; the gate ahead is found at the same place."""
    scene = synth.Scene((synth.Gate(10.0, 0.0, 4.0, GateColor.RED),))
    for lean in (-0.52, 0.52):
        cam = synth.camera_pose(lean)
        img, truth = synth.render(CAM, cam, Pose2D(0, 0, 0), scene)
        det = DET.detect(img, cam, 0.0)
        both = [g for g in det.gates if g.extent is GateExtent.BOTH_POLES]
        assert len(both) == 1
        assert math.dist(both[0].center_s_m, truth.gates[0].center_s_m) < 0.45  # 4.5 % of the range
        assert abs(both[0].width_m - 4.0) < 0.3


def test_bgr_input_order_and_bad_input() -> None:
    scene = synth.Scene((synth.Gate(10.0, 0.0, 4.0, GateColor.BLUE),))
    cam = synth.camera_pose(0.0)
    img, _ = synth.render(CAM, cam, Pose2D(0, 0, 0), scene)
    bgr = GateDetector(CAM, CFG.perception.gate, DetectorConfig(input_order="bgr"))
    a = DET.detect(img, cam, 0.0).gates
    b = bgr.detect(np.ascontiguousarray(img[:, :, ::-1]), cam, 0.0).gates
    assert len(a) == len(b) == 1 and a[0].color is b[0].color is GateColor.BLUE
    assert math.dist(a[0].center_s_m, b[0].center_s_m) < 1e-9
    with pytest.raises(ValueError):
        DET.detect(img[:, :, 0], cam, 0.0)
    with pytest.raises(ValueError):
        DET.detect(img[:100], cam, 0.0)


def test_empty_scene_detects_nothing() -> None:
    cam = synth.camera_pose(0.0)
    img, _ = synth.render(CAM, cam, Pose2D(0, 0, 0), synth.Scene(()), synth.Degradation(noise_sigma=8 / 255),
                          np.random.default_rng(3))
    det = DET.detect(img, cam, 1.5)
    assert det.gates == () and det.obstacles == () and det.t_s == 1.5


def test_covariance_grows_with_range(clean: list[Frame]) -> None:
    pairs = [(p.range_m, math.sqrt(p.cov_s_m2[0][0] + p.cov_s_m2[1][1]))
             for _, _, d, _ in clean for g in d.gates for p in g.poles]
    near = [s for r, s in pairs if r < 8.0]
    far = [s for r, s in pairs if r > 16.0]
    assert near and far and np.median(far) > 2.0 * np.median(near)


def test_rock_kind() -> None:
    scene = synth.Scene((), obstacles=(synth.Obstacle(9.0, 1.0, 0.6, ObstacleKind.ROCK),
                                       synth.Obstacle(12.0, -3.0, 0.5, ObstacleKind.TREE)))
    cam = synth.camera_pose(0.0)
    img, _ = synth.render(CAM, cam, Pose2D(0, 0, 0), scene)
    det = DET.detect(img, cam, 0.0)
    got = sorted(det.obstacles, key=lambda o: o.kind.value)
    assert [o.kind for o in got] == [ObstacleKind.ROCK, ObstacleKind.TREE]
    # measured at half resolution: a pixel at the foot is ~0.3 m of range at 10 m
    assert math.dist(got[0].ground_s_m, (9.0, 1.0)) < 0.8 and math.dist(got[1].ground_s_m, (12.0, -3.0)) < 1.0
    assert 0.3 < got[0].radius_m < 0.9


def _hard_edged_panel(d_m: float, pole_y_m: float, panel_rgb: tuple[int, int, int], lean_rad: float,
                      pole_rgb: tuple[int, int, int]) -> tuple[np.ndarray, CameraPose]:
    """One right-pole panel (it hangs to the left of its pole) at ``d_m`` ahead, point-sampled without
    anti-aliasing like pybullet's TinyRenderer, its pole rasterised one pixel wide in its own colour."""
    cam = synth.camera_pose(lean_rad)
    uu, vv = np.meshgrid(np.arange(CAM.width_px, dtype=np.float64), np.arange(CAM.height_px, dtype=np.float64))
    rays = CAM.rays(cam, np.stack([uu.ravel(), vv.ravel()], 1))
    o = np.asarray(cam.position_s_m)
    lam = (d_m - o[0]) / rays[:, 0]
    y, z = o[1] + lam * rays[:, 1], o[2] + lam * rays[:, 2]
    img = np.full((CAM.height_px, CAM.width_px, 3), 245, np.uint8)
    on = ((pole_y_m <= y) & (y <= pole_y_m + 0.5) & (z >= 1.0) & (z <= 1.75)).reshape(CAM.height_px, CAM.width_px)
    img[on] = panel_rgb
    (u0, v0), (u1, v1) = CAM.project(cam, np.array([[d_m, pole_y_m, 0.0], [d_m, pole_y_m, 1.8]]))[0]
    for v in range(math.ceil(v1), math.floor(v0) + 1):
        img[v, round(u0 + (u1 - u0) * (v - v0) / (v1 - v0))] = pole_rgb
    return img, cam


def test_far_panel_range_ignores_a_brighter_pole() -> None:
    """A rasteriser may shade the lit pole brighter than its flat panel (the simulator's blue: colour excess 189
    on the pole, 134 on the panel). A far panel only a few pixels wide takes its colour level from pixels off
    its outline, not from the pole strip along its edge, which would shrink its measured height by that ratio
    and put it a third too far (29 m for 22 m on a recorded run). Its range stays within the pixel
    quantisation of an 8-10 px tall hard-edged panel, as with a pole darker than the panel."""
    for lean in (-0.1, 0.0, 0.1):
        for d in np.arange(18.0, 22.01, 1.0):
            for y in (-2.0, -3.0, -4.0):
                ranges = []
                for pole_rgb in ((26, 54, 229), (14, 30, 130)):  # brighter, darker than the panel
                    img, cam = _hard_edged_panel(float(d), y, (18, 38, 162), lean, pole_rgb)
                    det = DET.detect(img, cam, 0.0)
                    case = (lean, float(d), y, pole_rgb)
                    assert len(det.gates) == 1 and len(det.gates[0].poles) == 1, case
                    p = det.gates[0].poles[0]
                    want = math.hypot(d, y) if p.side is PoleSide.RIGHT else math.hypot(d, y + 0.25)
                    assert abs(p.range_m - want) < 0.15 * want, (case, p.range_m, want)
                    ranges.append(p.range_m)
                assert abs(ranges[0] - ranges[1]) < 0.05 * d, (lean, float(d), y, ranges)


def test_panel_cut_by_the_top_of_the_image_gives_a_box_only() -> None:
    """A gate 2-2.5 m ahead: its panels reach above the image (their height, so their range, unknown). The one in
    view gives a panel box (for box-level evaluation) matching its visible part, in no gate."""
    for d in (2.0, 2.5):
        scene = synth.Scene((synth.Gate(d, 0.3, 4.0, GateColor.RED),))
        cam = synth.camera_pose(0.0)
        img, truth = synth.render(CAM, cam, Pose2D(0, 0, 0), scene)
        u0, v0, u1, v1 = truth.panel_boxes_px[0][1]  # the right pole's panel, cut by the top of the image
        assert v0 < 0.0 < v1 and u0 < CAM.width_px - 1
        visible = (max(u0, 0.0), 0.0, min(u1, CAM.width_px - 1.0), v1)
        det = DET.detect(img, cam, 0.0)
        assert det.gates == ()
        assert len(det.panels) == 1
        p = det.panels[0]
        assert p.cut and p.gate_index is None and p.color is GateColor.RED
        b = p.box_px
        iw = min(b.u1_px, visible[2]) - max(b.u0_px, visible[0]) + 1.0
        ih = min(b.v1_px, visible[3]) - max(b.v0_px, visible[1]) + 1.0
        area_b = (b.u1_px - b.u0_px + 1.0) * (b.v1_px - b.v0_px + 1.0)
        area_t = (visible[2] - visible[0] + 1.0) * (visible[3] - visible[1] + 1.0)
        assert iw * ih / (area_b + area_t - iw * ih) >= 0.8, (d, b, visible)
