"""Gate tracker: a synthetic run with odometry noise and drift, and the tracker's rules one by one."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import synth

from autoski.config import Config, TrackerConfig
from perception.association import GATED_OUT_COST
from perception.camera import PinholeCamera, mounted_camera_pose
from perception.detector import GateDetector
from perception.messages import (
    Detections,
    GateColor,
    GateDetection,
    GateExtent,
    PixelBox,
    PoleDetection,
    PoleSide,
    Pose2D,
    RangeSource,
    TrackList,
    TrackStatus,
)
from perception.metrics import (
    ConfirmationStatus,
    associate_tracks,
    confirmation_distances,
    count_id_switches,
    gospa,
)
from perception.tracker import GateTracker

CFG = Config()
CAM = PinholeCamera.from_config(CFG.camera)
CAM_POSE = mounted_camera_pose(0.46, 0.53, math.radians(12.0))


class Run:
    def __init__(self) -> None:
        self.history: list[tuple[Pose2D, TrackList]] = []
        self.gates_odo: list[dict[int, tuple[float, float]]] = []
        self.costs: list[np.ndarray] = []
        self.times: list[float] = []


@pytest.fixture(scope="module")
def run() -> Run:
    """Skis a 10-gate slalom at 4 m/s (camera 10 Hz) with the detector on rendered frames and a drifting,
    noisy odometry (the simulator's default sensor noise, drift exaggerated 3x)."""
    sensors = CFG.sim.sensors
    scene = synth.slalom_scene(n_gates=10, n_distractors=10, n_obstacles=8, rng=np.random.default_rng(11))
    line = synth.slalom_line(scene)
    det = GateDetector(CAM, CFG.perception.gate, CFG.perception.detector)
    trk = GateTracker(CAM, CFG.perception.gate, CFG.perception.tracker)
    rng = np.random.default_rng(12)
    out = Run()
    speed, dt = 4.0, 0.1
    drift = np.zeros(2)
    hdrift = 0.0
    x, t = 0.0, 0.0
    while x < 150.0:
        skier, cam = synth.skier_at(line, x)
        img, _ = synth.render(CAM, cam, skier, scene, synth.Degradation(noise_sigma=4 / 255, blur_sigma_px=0.7), rng)
        d = det.detect(img, cam, t)
        drift += rng.normal(0.0, 3 * sensors.odometry_drift_fraction * math.sqrt(speed * dt), 2)
        hdrift += rng.normal(0.0, 3 * math.radians(sensors.heading_drift_deg_per_s) * math.sqrt(dt))
        odo = Pose2D(skier.x_m + drift[0] + rng.normal(0.0, sensors.odometry_position_noise_m),
                     skier.y_m + drift[1] + rng.normal(0.0, sensors.odometry_position_noise_m),
                     skier.heading_rad + hdrift + rng.normal(0.0, math.radians(sensors.odometry_heading_noise_deg)))
        tl = trk.update(d, odo)
        assert trk.last_association is not None
        out.costs.append(trk.last_association.cost.copy())
        out.history.append((skier, tl))
        # the true gates where the odometry believes them (the frame the tracks live in)
        out.gates_odo.append({i: odo.to_world(skier.to_skier((g.x_m, g.y_m))) for i, g in enumerate(scene.gates)})
        x += speed * dt
        t += dt
    out.scene = scene  # type: ignore[attr-defined]
    return out


def _confirmed(tl: TrackList) -> list:  # type: ignore[type-arg]
    return [t for t in tl.tracks if t.status is TrackStatus.CONFIRMED]


def test_every_gate_confirmed_8_m_before_it_is_reached(run: Run) -> None:
    scene: synth.Scene = run.scene  # type: ignore[attr-defined]
    hist = [(Pose2D(p.x_m, p.y_m, p.heading_rad), tl) for p, tl in run.history]
    # confirmation_distances measures gate x minus skier x; use the odometry-frame gates of each instant
    first: dict[int, float] = {}
    for (skier, tl), gates in zip(hist, run.gates_odo, strict=True):
        todo = {g: p for g, p in gates.items() if g not in first}
        for gid in associate_tracks(_confirmed(tl), todo, 2.0):
            first[gid] = scene.gates[gid].x_m - skier.x_m
    print({g: round(v, 1) for g, v in sorted(first.items())})
    assert sorted(first) == list(range(len(scene.gates)))
    assert min(first.values()) >= 8.0


def test_no_id_switches_and_no_false_confirmed_tracks(run: Run) -> None:
    assocs = []
    false_tracks = set()
    for (_, tl), gates in zip(run.history, run.gates_odo, strict=True):
        conf = _confirmed(tl)
        a = associate_tracks(conf, gates, 2.0)
        assocs.append(a)
        false_tracks |= {t.track_id for t in conf} - set(a.values())
    assert count_id_switches(assocs) == 0
    assert false_tracks == set()


def test_tracks_are_accurate_and_complete(run: Run) -> None:
    errs = []
    for (skier, tl), gates in zip(run.history, run.gates_odo, strict=True):
        scene: synth.Scene = run.scene  # type: ignore[attr-defined]
        ahead = [p for g, p in gates.items() if 3.0 < scene.gates[g].x_m - skier.x_m < 15.0]
        est = [t.center_w_m for t in _confirmed(tl)]
        r = gospa(est, ahead, cutoff_m=2.0)
        if tl.t_s < 0.5:
            continue  # warm-up: M of N needs a few frames
        errs.append((r.missed_count, math.sqrt(r.localisation / max(1, r.assigned))))
    missed = sum(e[0] for e in errs)
    assert missed == 0  # after the warm-up every gate 3..15 m ahead has a confirmed track within 2 m
    assert float(np.median([e[1] for e in errs])) < 0.3


def test_cost_matrix_never_inf_or_nan(run: Run) -> None:
    assert run.costs
    for c in run.costs:
        assert np.isfinite(c).all()
        assert (c <= GATED_OUT_COST).all()


# ---------------------------------------------------------------------------------------------------
# rules, one by one, on hand-made detections


def _pole(side: PoleSide, x: float, y: float, sigma: float = 0.1) -> PoleDetection:
    return PoleDetection(side=side, ground_s_m=(x, y), cov_s_m2=((sigma**2, 0.0), (0.0, sigma**2)),
                         range_m=math.hypot(x, y), range_source=RangeSource.PANEL, base_px=(0.0, 0.0),
                         panel_box_px=PixelBox(0, 0, 1, 1), panel_height_px=10.0, touches_border=False)


def _gate(x: float, y: float, color: GateColor = GateColor.RED, w: float = 4.0) -> GateDetection:
    pl, pr = _pole(PoleSide.LEFT, x, y + w / 2), _pole(PoleSide.RIGHT, x, y - w / 2)
    return GateDetection(color, GateExtent.BOTH_POLES, (pl, pr), (x, y), w, math.hypot(x, y), 1.0)


def _single(x: float, y: float, side: PoleSide, color: GateColor = GateColor.RED) -> GateDetection:
    extent = {PoleSide.LEFT: GateExtent.LEFT_POLE, PoleSide.RIGHT: GateExtent.RIGHT_POLE,
              PoleSide.UNKNOWN: GateExtent.ONE_POLE_UNKNOWN_SIDE}[side]
    return GateDetection(color, extent, (_pole(side, x, y),), (x, y), 4.0, math.hypot(x, y), 0.5)


def _frame(t: float, *gates: GateDetection) -> Detections:
    return Detections(t, CAM_POSE, tuple(gates), ())


POSE = Pose2D(0.0, 0.0, 0.0)


def test_m_of_n_confirmation_and_stable_ids() -> None:
    trk = GateTracker(CAM, CFG.perception.gate, TrackerConfig(confirm_hits=3, confirm_window=5))
    statuses = []
    for k in range(4):
        tl = trk.update(_frame(0.1 * k, _gate(10.0, 0.5), _gate(14.0, -6.0, GateColor.BLUE)), POSE)
        statuses.append([(t.track_id, t.status) for t in tl.tracks])
    assert statuses[0] == [(0, TrackStatus.TENTATIVE), (1, TrackStatus.TENTATIVE)]
    assert statuses[1] == [(0, TrackStatus.TENTATIVE), (1, TrackStatus.TENTATIVE)]
    assert statuses[2] == [(0, TrackStatus.CONFIRMED), (1, TrackStatus.CONFIRMED)]
    assert statuses[3] == statuses[2]
    assert [t.color for t in tl.tracks] == [GateColor.RED, GateColor.BLUE]
    c = tl.tracks[0]
    assert math.dist(c.center_w_m, (10.0, 0.5)) < 1e-6 and abs(c.width_m - 4.0) < 1e-6


def test_tentative_track_that_misses_its_window_is_dropped() -> None:
    trk = GateTracker(CAM, CFG.perception.gate, TrackerConfig(confirm_hits=3, confirm_window=4))
    trk.update(_frame(0.0, _gate(10.0, 0.0)), POSE)
    for k in range(1, 3):
        tl = trk.update(_frame(0.1 * k), POSE)  # in view, not detected
    assert trk.track_count == 0 and tl.tracks == ()


def test_confirmed_track_deleted_after_misses_in_view_only() -> None:
    # still panels (no range error from wind): one detection localises the gate at 14 m well enough to confirm
    cfg = TrackerConfig(confirm_hits=1, delete_misses=4, panel_motion_range_fraction=0.0)
    trk = GateTracker(CAM, CFG.perception.gate, cfg)
    trk.update(_frame(0.0, _gate(10.0, 0.0), _gate(12.0, 14.0, GateColor.BLUE)), POSE)  # second: outside FOV
    for k in range(1, 4):
        tl = trk.update(_frame(0.1 * k), POSE)
        assert [t.status for t in tl.tracks] == [TrackStatus.CONFIRMED] * 2
        assert tl.tracks[0].misses == k and tl.tracks[1].misses == 0  # the gate out of view is not missed
    tl = trk.update(_frame(0.4), POSE)
    assert [(t.track_id, t.status) for t in tl.tracks] == [(0, TrackStatus.DELETED), (1, TrackStatus.CONFIRMED)]
    tl = trk.update(_frame(0.5), POSE)
    assert [t.track_id for t in tl.tracks] == [1]
    # a new detection of the deleted gate starts a new id, never reuses 0
    tl = trk.update(_frame(0.6, _gate(10.0, 0.0)), POSE)
    assert sorted(t.track_id for t in tl.tracks) == [1, 2]


def test_tracks_left_behind_are_forgotten() -> None:
    trk = GateTracker(CAM, CFG.perception.gate, TrackerConfig(confirm_hits=1, forget_behind_m=5.0))
    trk.update(_frame(0.0, _gate(10.0, 0.0)), POSE)
    tl = trk.update(_frame(0.1), Pose2D(14.0, 0.0, 0.0))
    assert tl.tracks[0].status is TrackStatus.CONFIRMED
    tl = trk.update(_frame(0.2), Pose2D(16.0, 0.0, 0.0))
    assert tl.tracks[0].status is TrackStatus.DELETED
    assert trk.update(_frame(0.3), Pose2D(16.5, 0.0, 0.0)).tracks == ()


def test_detections_are_moved_to_the_world_with_the_pose() -> None:
    pose = Pose2D(20.0, 3.0, math.radians(30.0))
    trk = GateTracker(CAM, CFG.perception.gate, TrackerConfig(confirm_hits=1))
    # a gate 10 m ahead of a skier heading 30 deg left: in W it lies along the heading
    det = GateDetection(GateColor.RED, GateExtent.BOTH_POLES,
                        (_pole(PoleSide.LEFT, 10.0 + 2 * math.sin(math.radians(30)), 2 * math.cos(math.radians(30))),
                         _pole(PoleSide.RIGHT, 10.0 - 2 * math.sin(math.radians(30)), -2 * math.cos(math.radians(30)))),
                        (10.0, 0.0), 4.0, 10.0, 1.0)
    tl = trk.update(_frame(0.0, det), pose)
    cx, cy = tl.tracks[0].center_w_m
    assert math.isclose(cx, 20.0 + 10 * math.cos(math.radians(30)), abs_tol=1e-9)
    assert math.isclose(cy, 3.0 + 10 * math.sin(math.radians(30)), abs_tol=1e-9)
    assert math.isclose(tl.tracks[0].width_m, 4.0, abs_tol=1e-9)


def test_one_pole_detections_update_and_start_tracks() -> None:
    trk = GateTracker(CAM, CFG.perception.gate, TrackerConfig(confirm_hits=1))
    # a right pole alone starts a track with the nominal width, centre 2 m to its left
    tl = trk.update(_frame(0.0, _single(12.0, -1.0, PoleSide.RIGHT)), POSE)
    assert math.dist(tl.tracks[0].center_w_m, (12.0, 1.0)) < 1e-9
    # a pole of unknown side never starts a track...
    tl2 = GateTracker(CAM, CFG.perception.gate, TrackerConfig(confirm_hits=1)).update(
        _frame(0.0, _single(12.0, -1.0, PoleSide.UNKNOWN)), POSE)
    assert tl2.tracks == ()
    # ...but updates the track it fits (here the panel of the right pole, 0.25 m inward of it)
    tl = trk.update(_frame(0.1, _single(12.0, -0.75, PoleSide.UNKNOWN)), POSE)
    assert len(tl.tracks) == 1 and tl.tracks[0].hits == 2
    # both poles then fix the width (the right pole stays where it was seen)
    for k in range(5):
        tl = trk.update(_frame(0.2 + 0.1 * k, _gate(12.0, 1.5, w=5.0)), POSE)
    assert abs(tl.tracks[0].width_m - 5.0) < 0.2


def test_colour_by_vote() -> None:
    trk = GateTracker(CAM, CFG.perception.gate, TrackerConfig(confirm_hits=1, color_mismatch_cost=0.0))
    trk.update(_frame(0.0, _gate(10.0, 0.0, GateColor.BLUE)), POSE)
    for k in range(3):
        tl = trk.update(_frame(0.1 * (k + 1), _gate(10.0, 0.0, GateColor.RED)), POSE)
    assert len(tl.tracks) == 1 and tl.tracks[0].color is GateColor.RED


def test_far_detections_get_a_finite_gated_out_cost() -> None:
    trk = GateTracker(CAM, CFG.perception.gate, TrackerConfig(confirm_hits=1))
    trk.update(_frame(0.0, _gate(10.0, 0.0)), POSE)
    tl = trk.update(_frame(0.1, _gate(10.05, 0.0), _gate(24.0, 0.0, GateColor.BLUE), _gate(10.0, 60.0)), POSE)
    a = trk.last_association
    assert a is not None and np.isfinite(a.cost).all()
    assert a.cost.shape == (1, 3) and a.cost[0, 0] < 1.0 and a.cost[0, 1] == a.cost[0, 2] == GATED_OUT_COST
    assert a.track_of == (0, -1, -1)
    assert len(tl.tracks) == 2  # the third lies outside the initiation range


def test_duplicate_tracks_merge() -> None:
    cfg = replace(TrackerConfig(confirm_hits=1), gate_probability=0.5)
    trk = GateTracker(CAM, CFG.perception.gate, cfg)
    trk.update(_frame(0.0, _gate(10.0, 0.0)), POSE)
    tl = trk.update(_frame(0.1, _gate(10.0, 0.0), _gate(10.0, 1.5)), POSE)  # a second gate 1.5 m away: same gate
    assert len([t for t in tl.tracks if t.status is not TrackStatus.DELETED]) == 1


def test_confirmation_distance_metric() -> None:
    gates = {0: (20.0, 0.0), 1: (33.0, 0.0)}
    hist = []
    for k in range(5):
        pose = Pose2D(2.0 * k, 0.0, 0.0)
        tracks = ()
        if k >= 2:
            from perception.messages import GateTrack
            tracks = (GateTrack(7, GateColor.RED, TrackStatus.CONFIRMED, (20.1, 0.0), 4.0,
                                ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), 3, 0, 0.0, 0.0),)
        hist.append((pose, TrackList(0.1 * k, tl_source(), tracks)))
    out = confirmation_distances(hist, gates)
    assert out[0].status is ConfirmationStatus.CONFIRMED and math.isclose(out[0].distance_m, 16.0)
    assert out[1].status is ConfirmationStatus.NEVER_CONFIRMED and math.isnan(out[1].distance_m)


def tl_source():  # type: ignore[no-untyped-def]
    from perception.messages import PerceptionMode

    return PerceptionMode.VISION


# ---------------------------------------------------------------------------------------------------
# far gates: confirmed only once localised


def _along_cov(x: float, y: float, sigma_along: float, sigma_across: float) -> tuple[tuple[float, float], ...]:
    r = math.hypot(x, y)
    c, s = x / r, y / r
    a2, b2 = sigma_along**2, sigma_across**2
    return ((a2 * c * c + b2 * s * s, (a2 - b2) * c * s), ((a2 - b2) * c * s, a2 * s * s + b2 * c * c))


def _far_pole(side: PoleSide, x: float, y: float, sigma_along: float) -> PoleDetection:
    return replace(_pole(side, x, y), cov_s_m2=_along_cov(x, y, sigma_along, 0.1))  # type: ignore[arg-type]


def test_far_track_stays_tentative_until_localised() -> None:
    """A gate first seen 26 m ahead, its panel 7 px tall: the detector's range sigma is 1.5 m, and the error is
    the same one frame after the other (the apparent height stays at one whole number of rows while the skier
    closes in). M of N hits do not make it confirmed 2.3 m off the gate; nearer detections do."""
    gate_x, pole_y = 26.0, 2.0  # left pole; the gate's centre lies at y = 0
    trk = GateTracker(CAM, CFG.perception.gate, CFG.perception.tracker)
    statuses, errors = [], []
    for k in range(16):
        pose = Pose2D(0.5 * k, 0.0, 0.0)
        true_x = gate_x - pose.x_m
        # the detector's range sigma grows with the square of the range (1.5 m at 23 m)
        if k < 7:  # stuck at 23.3 m while the gate comes from 26 m to 23 m
            det = _far_pole(PoleSide.LEFT, 23.3, pole_y, 0.0028 * 23.3**2)
        else:  # nearer: the apparent height grows, the range is right to its (smaller) sigma
            det = _far_pole(PoleSide.LEFT, true_x, pole_y, 0.0028 * true_x**2)
        gd = GateDetection(GateColor.RED, GateExtent.LEFT_POLE, (det,), (det.ground_s_m[0], 0.0), 4.0,
                           det.range_m, 0.5)
        tl = trk.update(_frame(0.1 * k, gd), pose)
        assert [t.track_id for t in tl.tracks] == [0]
        statuses.append(tl.tracks[0].status)
        errors.append(math.dist(tl.tracks[0].center_w_m, (gate_x, 0.0)))
    first = statuses.index(TrackStatus.CONFIRMED)
    assert first >= 3  # three hits of a far gate are not enough...
    assert all(s is TrackStatus.CONFIRMED for s in statuses[first:])  # ...but it is confirmed on the way
    assert errors[2] > 2.0  # (where it stood after three hits)
    assert max(errors[first:]) < 2.0


def _fixture_detections(path: str) -> tuple[list[tuple[float, float]], list[tuple[Detections, Pose2D, Pose2D]]]:
    """Detections of recorded frames (``tests/perception/data``): the true gates in W, and per frame the
    detections, the odometry pose and the true skier pose."""
    import json
    from pathlib import Path

    from perception.messages import CameraPose

    data = json.loads((Path(__file__).resolve().parent / "data" / path).read_text(encoding="utf-8"))
    frames = []
    for f in data["frames"]:
        cam = CameraPose(tuple(f["camera"]["position_s_m"]), tuple(tuple(r) for r in f["camera"]["rotation_s_c"]),
                         tuple(f["camera"]["up_s"]))
        gates = tuple(
            GateDetection(GateColor(g["color"]), GateExtent(g["extent"]), tuple(
                PoleDetection(PoleSide(p["side"]), tuple(p["ground_s_m"]), tuple(tuple(r) for r in p["cov_s_m2"]),
                              p["range_m"], RangeSource(p["range_source"]), (0.0, 0.0), PixelBox(0, 0, 1, 1),
                              p["panel_height_px"], p["touches_border"]) for p in g["poles"]),
                tuple(g["center_s_m"]), g["width_m"], g["range_m"], g["score"]) for g in f["gates"])
        frames.append((Detections(f["t_s"], cam, gates, ()), Pose2D(*f["odometry"]), Pose2D(*f["skier"])))
    return [tuple(g) for g in data["gates_w_m"]], frames  # type: ignore[misc]


def test_far_one_panel_gate_on_real_frames_is_not_confirmed_off_the_gate() -> None:
    """Recorded detections (pybullet frames) of a gate first seen by one panel 26-28 m away, whose hard-edged
    rendering is 8 rows tall while the panel projects to 7.1-8.1 px: seven frames ranged 0.3-2.7 m short. The
    gate is confirmed at least 8 m ahead, never farther than 2 m from it, with one identity."""
    gates, frames = _fixture_detections("far_gate_seed12.json")
    trk = GateTracker(CAM, CFG.perception.gate, CFG.perception.tracker)
    assocs = []
    false_tracks: set[int] = set()
    first: dict[int, float] = {}
    for det, odo, skier in frames:
        tl = trk.update(det, odo)
        gates_odo = {i: odo.to_world(skier.to_skier(g)) for i, g in enumerate(gates)}
        a = associate_tracks(_confirmed(tl), gates_odo, 2.0)
        assocs.append(a)
        false_tracks |= {t.track_id for t in _confirmed(tl)} - set(a.values())
        for gid in a:
            first.setdefault(gid, gates[gid][0] - skier.x_m)
    assert false_tracks == set()
    assert count_id_switches(assocs) == 0
    assert first[4] >= 8.0


def test_shared_association_helpers() -> None:
    """The Hungarian assignment leaves gated-out cells unassigned; M of N confirms and gives up exactly."""
    from perception.association import assign, gate_threshold, window_cannot_confirm, window_confirms

    cost = np.array([[0.2, GATED_OUT_COST], [0.1, 0.3], [GATED_OUT_COST, GATED_OUT_COST]])
    assert assign(cost) == [(0, 0), (1, 1)]  # row 2 is gated out everywhere: no pair
    assert assign(np.full((2, 2), GATED_OUT_COST)) == []
    assert gate_threshold(0.99, 2) == pytest.approx(-2.0 * math.log(0.01))  # chi-square, 2 dof, closed form
    assert window_confirms([True, False, True], 2) and not window_confirms([True, False, False], 2)
    assert window_cannot_confirm([True, False, False, False], 3, 5)  # 1 hit + 1 left < 3
    assert not window_cannot_confirm([True, False, False], 3, 5)  # 1 hit + 2 left = 3
