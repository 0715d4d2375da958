"""Camera geometry: projection and back-projection onto the snow plane round-trip, quaternions, mounting."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from autoski.config import CameraConfig
from perception.camera import FrameGeometry, PinholeCamera, intersect_plane, mounted_camera_pose
from perception.messages import CameraPose, Pose2D

CAM = PinholeCamera.from_config(CameraConfig())


def test_intrinsics_follow_the_config() -> None:
    cfg = CameraConfig()
    assert (CAM.fx_px, CAM.fy_px, CAM.cx_px, CAM.cy_px) == (cfg.fx_px, cfg.fy_px, cfg.cx_px, cfg.cy_px)
    # 70 deg horizontal field of view: 35 deg off axis is half the image width from the principal point
    uv, _ = CAM.project_camera(np.array([[math.tan(math.radians(35.0)), 0.0, 1.0]]))
    assert math.isclose(uv[0, 0] - CAM.cx_px, 160.0, abs_tol=1e-9)


def test_mounted_pose_is_a_rotation_and_looks_down_the_heading() -> None:
    pose = mounted_camera_pose(0.46, 0.53, math.radians(12.0))
    R = np.asarray(pose.rotation_s_c)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and math.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(R[:, 2], [math.cos(math.radians(12)), 0.0, -math.sin(math.radians(12))])  # optical axis
    assert np.allclose(R[:, 0], [0.0, -1.0, 0.0])  # image right is S -y
    assert math.isclose(pose.position_s_m[2], 0.99)
    # the horizon of a level camera pitched 12 deg down sits fy tan(12 deg) above the centre row
    uv, _ = CAM.project(pose, np.array([[1.0e6, 0.0, 0.99]]))
    assert math.isclose(uv[0, 1], CAM.cy_px - CAM.fy_px * math.tan(math.radians(12.0)), abs_tol=1e-3)


poses = st.builds(
    lambda pitch, lean, h: mounted_camera_pose(0.46, h, math.radians(pitch), math.radians(lean)),
    st.floats(-10.0, 40.0), st.floats(-35.0, 35.0), st.floats(0.2, 0.8))


@settings(max_examples=200, deadline=None)
@given(pose=poses, x=st.floats(1.0, 40.0), y=st.floats(-15.0, 15.0))
def test_ground_point_round_trip(pose: CameraPose, x: float, y: float) -> None:
    """A snow point projected to pixels and back-projected onto z_S = 0 comes back within 1e-9 m."""
    uv, depth = CAM.project(pose, np.array([[x, y, 0.0]]))
    if depth[0] <= 0.05:
        return
    pts, hit = CAM.pixels_to_plane(pose, uv, 0.0)
    assert hit[0]
    assert np.max(np.abs(pts[0] - [x, y, 0.0])) < 1e-9
    # the plain-float path agrees with the vectorised one
    geo = FrameGeometry(CAM, pose)
    u, v, z = geo.project(x, y, 0.0)
    assert abs(u - uv[0, 0]) < 1e-9 and abs(v - uv[0, 1]) < 1e-9 and abs(z - depth[0]) < 1e-9
    ray = geo.ray(u, v)
    lam = geo.at_height(ray, 0.0)
    p = geo.point(ray, lam)
    assert max(abs(p[0] - x), abs(p[1] - y), abs(p[2])) < 1e-9


@settings(max_examples=100, deadline=None)
@given(pose=poses, u=st.floats(0.0, 319.0), v=st.floats(0.0, 239.0), h=st.floats(-0.5, 2.0))
def test_pixel_round_trip_through_any_plane(pose: CameraPose, u: float, v: float, h: float) -> None:
    pts, hit = CAM.pixels_to_plane(pose, np.array([[u, v]]), h)
    if not hit[0]:
        return
    uv, depth = CAM.project(pose, pts)
    assert depth[0] > 0 and np.max(np.abs(uv[0] - [u, v])) < 1e-6


def test_rays_that_miss_the_snow_are_reported() -> None:
    pose = mounted_camera_pose(0.46, 0.53, math.radians(12.0))
    pts, hit = CAM.pixels_to_plane(pose, np.array([[160.0, 5.0], [160.0, 230.0]]))  # sky, snow
    assert not hit[0] and hit[1] and np.isnan(pts[0]).all() and np.isfinite(pts[1]).all()
    _, hit2 = intersect_plane(np.array([0.0, 0.0, 1.0]), np.array([[1.0, 0.0, 0.0]]))
    assert not hit2[0]  # parallel ray: no intersection, no inf


@settings(max_examples=100, deadline=None)
@given(pose=poses)
def test_quaternion_round_trip(pose: CameraPose) -> None:
    q = pose.quaternion_xyzw()
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
    back = CameraPose.from_quaternion_xyzw(pose.position_s_m, q)
    assert np.allclose(back.rotation_s_c, pose.rotation_s_c, atol=1e-12)


def test_range_from_apparent_height() -> None:
    # a 0.75 m panel 10 m ahead of a level camera spans fy * 0.075 px
    assert math.isclose(CAM.ground_range_from_height(CAM.fy_px * 0.075, 0.75), 10.0)
    assert CAM.ground_range_from_height(0.0, 0.75) == math.inf


@settings(max_examples=100, deadline=None)
@given(x=st.floats(-50, 50), y=st.floats(-50, 50), h=st.floats(-3.2, 3.2), px=st.floats(-30, 30), py=st.floats(-30, 30))
def test_pose2d_world_skier_round_trip(x: float, y: float, h: float, px: float, py: float) -> None:
    p = Pose2D(x, y, h)
    w = p.to_world((px, py))
    s = p.to_skier(w)
    assert abs(s[0] - px) < 1e-9 and abs(s[1] - py) < 1e-9
