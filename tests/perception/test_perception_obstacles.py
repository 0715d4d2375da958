"""The obstacle tracker (perception/obstacles.py): covariance into W, folding poor far sightings into one
track, confirmation, deletion of phantoms in view, stable ids.

References: a Monte Carlo of the S -> W transform with heading and odometry noise; the information-weighted
mean of the measurements (what a static Kalman filter must converge to); the camera geometry for "in view".
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from synth import camera_pose

from autoski.config import Config, TrackerConfig
from perception.camera import PinholeCamera
from perception.messages import ObstacleDetection, ObstacleKind, PixelBox, Pose2D
from perception.obstacles import ObstacleTracker, point_to_world

CFG = Config()
TCFG = CFG.perception.tracker
CAMERA = PinholeCamera.from_config(CFG.camera)
CAM_POSE = camera_pose()
BOX = PixelBox(0.0, 0.0, 1.0, 1.0)


def along_across_cov(dx: float, dy: float, along: float, across: float) -> tuple[tuple[float, float],
                                                                                  tuple[float, float]]:
    r = math.hypot(dx, dy)
    u = np.array([dx, dy]) / r
    n = np.array([-u[1], u[0]])
    c = along**2 * np.outer(u, u) + across**2 * np.outer(n, n)
    return ((float(c[0, 0]), float(c[0, 1])), (float(c[1, 0]), float(c[1, 1])))


def detection(pose: Pose2D, world: tuple[float, float], along: float = 0.3, across: float = 0.1,
              radius: float = 0.5, kind: ObstacleKind = ObstacleKind.ROCK) -> ObstacleDetection:
    sx, sy = pose.to_skier(world)
    return ObstacleDetection(kind=kind, box_px=BOX, ground_s_m=(sx, sy), radius_m=radius,
                             cov_s_m2=along_across_cov(sx, sy, along, across), range_m=math.hypot(sx, sy))


def test_point_to_world_matches_a_monte_carlo_of_the_noise() -> None:
    rng = np.random.default_rng(3)
    pose = Pose2D(10.0, -2.0, 0.4)
    p_s, cov_s = (12.0, 3.0), ((0.8, 0.2), (0.2, 0.1))
    sig_psi, sig_odo = math.radians(2.0), 0.1
    z, R = point_to_world(p_s, cov_s, pose, sig_psi, sig_odo)
    n = 200_000
    ps = rng.multivariate_normal(p_s, cov_s, n)
    psi = pose.heading_rad + rng.normal(0.0, sig_psi, n)
    c, s = np.cos(psi), np.sin(psi)
    w = np.column_stack([pose.x_m + c * ps[:, 0] - s * ps[:, 1], pose.y_m + s * ps[:, 0] + c * ps[:, 1]])
    w += rng.normal(0.0, sig_odo, (n, 2))
    assert z == pytest.approx(w.mean(axis=0), abs=0.01)
    assert np.allclose(R, np.cov(w.T), rtol=0.03, atol=2e-3)


def test_far_poor_sightings_fold_into_one_track_at_the_weighted_mean() -> None:
    """A rock at (30, 1) approached from x = 0: first seen 8 m too far with a 4.2 m sigma along the line of
    sight (half hidden by a crest), then well. One track, one id, at the information-weighted mean."""
    tracker = ObstacleTracker(CAMERA, TCFG)
    truth = (30.0, 1.0)
    zs, infos = [], []
    ids = set()
    for k in range(12):
        pose = Pose2D(5.0 + 0.6 * k, 0.0, 0.0)
        if k < 3:
            seen, along = (truth[0] + 8.0, truth[1]), 4.2
        else:
            seen, along = truth, 0.3
        det = detection(pose, seen, along=along)
        z, R = point_to_world(det.ground_s_m, det.cov_s_m2, pose, math.radians(TCFG.heading_sigma_deg),
                              TCFG.odometry_sigma_m)
        zs.append(z)
        infos.append(np.linalg.inv(R))
        out = tracker.update((det,), pose, CAM_POSE, 0.1 * k)
        ids.update(o.obstacle_id for o in out)
    assert tracker.track_count == 1 and ids == {0}
    info = sum(infos)
    mean = np.linalg.solve(info, sum(i @ z for i, z in zip(infos, zs)))
    est = np.array(out[0].center_w_m)
    # the filter's drift process noise makes it slightly favour the recent sightings: within 5 cm of the mean
    assert est == pytest.approx(mean, abs=0.05)
    assert math.dist(out[0].center_w_m, truth) < 0.5


def test_confirmation_needs_m_of_n_and_tentative_obstacles_are_not_reported() -> None:
    tracker = ObstacleTracker(CAMERA, TCFG)
    reported = []
    for k in range(TCFG.confirm_hits):
        pose = Pose2D(0.5 * k, 0.0, 0.0)
        reported.append(tracker.update((detection(pose, (15.0, 0.5)),), pose, CAM_POSE, 0.1 * k))
    assert [len(r) for r in reported] == [0] * (TCFG.confirm_hits - 1) + [1]


def test_a_phantom_is_deleted_after_misses_in_view_and_an_unseen_obstacle_is_kept() -> None:
    """Confirmed, then never seen again: in view (12 m ahead) it is deleted after ``delete_misses`` frames;
    outside the image (10 m to the side) it is kept until left behind."""
    tracker = ObstacleTracker(CAMERA, TCFG)
    in_view, aside = (14.0, 0.0), (12.0, 10.0)
    pose = Pose2D(0.0, 0.0, 0.0)
    assert tracker.visibility.expected(np.array([in_view, aside]), pose, CAM_POSE).tolist() == [True, False]
    t = 0.0
    for _ in range(TCFG.confirm_hits):
        tracker.update((detection(pose, in_view), detection(pose, aside)), pose, CAM_POSE, t)
        t += 0.1
    counts = []
    for _ in range(TCFG.delete_misses):
        counts.append(len(tracker.update((), pose, CAM_POSE, t)))
        t += 0.1
    assert counts[:-1] == [2] * (TCFG.delete_misses - 1) and counts[-1] == 1
    far = Pose2D(12.0 + TCFG.forget_behind_m + 0.5, 0.0, 0.0)
    assert tracker.update((), far, CAM_POSE, t) == ()


def test_kinds_do_not_mix_and_two_close_obstacles_keep_their_ids() -> None:
    """A tree and a rock 1 m apart are two obstacles; two rocks 4 m apart, seen well, keep their ids."""
    tracker = ObstacleTracker(CAMERA, TCFG)
    a, b, tree = (20.0, 0.0), (24.0, 0.5), (21.0, 0.0)
    out = ()
    for k in range(6):
        pose = Pose2D(0.5 * k, 0.0, 0.0)
        dets = (detection(pose, a), detection(pose, b), detection(pose, tree, kind=ObstacleKind.TREE))
        out = tracker.update(dets, pose, CAM_POSE, 0.1 * k)
    by_id = {o.obstacle_id: o for o in out}
    assert sorted(by_id) == [0, 1, 2]
    assert by_id[0].center_w_m == pytest.approx(a, abs=0.05)
    assert by_id[1].center_w_m == pytest.approx(b, abs=0.05)
    assert by_id[2].kind is ObstacleKind.TREE


def test_radius_weights_near_sightings() -> None:
    tracker = ObstacleTracker(CAMERA, TCFG)
    radii = []
    for k, (x, r) in enumerate([(0.0, 0.9), (10.0, 0.5), (12.0, 0.5)]):
        pose = Pose2D(x, 0.0, 0.0)
        out = tracker.update((detection(pose, (20.0, 0.0), radius=r),), pose, CAM_POSE, 0.1 * k)
        radii.append(out[0].radius_m if out else math.nan)
    w = np.array([1 / 20.0**2, 1 / 10.0**2, 1 / 8.0**2])
    expected = float(w @ np.array([0.9, 0.5, 0.5]) / w.sum())
    assert radii[-1] == pytest.approx(expected, rel=1e-9)
    assert isinstance(TCFG, TrackerConfig)
