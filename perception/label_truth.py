"""Truth for the perception metrics from a saved frame's label (``perception.dataset.FrameLabel``).

A label gives the poles' bases and the obstacles in W, the true skier pose (S in W) and the camera pose in W
and in S. ``gate_truths`` expresses each labelled gate in S (left pole: the larger y_S) and decides whether it
is *fully in view*: both poles' base pixels inside the image (by a margin) and in front of the camera, and
both panels' pixel boxes inside the image without touching its border. ``obstacle_truths`` does the same
for rocks and trees (in view: the box does not touch the image border).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from perception.camera import PinholeCamera
from perception.dataset import FrameLabel, GateLabel
from perception.messages import CameraPose, GateColor, ObstacleKind, Pose2D
from perception.metrics import GateTruth, ObstacleTruth

BORDER_MARGIN_PX = 2.0
_KINDS = frozenset(k.value for k in ObstacleKind)


def skier_pose(label: FrameLabel) -> Pose2D:
    """The true pose of S in W at the frame."""
    return Pose2D(label.skier_x_m, label.skier_y_m, label.skier_heading_rad)


def camera_pose_s(label: FrameLabel) -> CameraPose:
    """The camera optical frame in S (what the detector is given), with gravity's up in S from the camera's
    rotations in W and in S (up_S = R_SC R_WC^T e_z)."""
    pose = CameraPose.from_quaternion_xyzw(label.camera_position_s_m, label.camera_quaternion_s_xyzw)
    r_wc = camera_pose_w(label).rotation_s_c
    up_c = (r_wc[2][0], r_wc[2][1], r_wc[2][2])  # W's z in C
    r = pose.rotation_s_c
    up = tuple(r[i][0] * up_c[0] + r[i][1] * up_c[1] + r[i][2] * up_c[2] for i in range(3))
    return CameraPose(pose.position_s_m, pose.rotation_s_c, up)  # type: ignore[arg-type]


def camera_pose_w(label: FrameLabel) -> CameraPose:
    """The camera optical frame in W (the "S" of the returned pose is W)."""
    return CameraPose.from_quaternion_xyzw(label.camera_position_w_m, label.camera_quaternion_w_xyzw)


def _depth(cam_w: CameraPose, p_w: Sequence[float]) -> float:
    """Optical-axis depth of a world point."""
    (_, _, r02), (_, _, r12), (_, _, r22) = cam_w.rotation_s_c
    ox, oy, oz = cam_w.position_s_m
    return (p_w[0] - ox) * r02 + (p_w[1] - oy) * r12 + (p_w[2] - oz) * r22


def _inside(u: float, v: float, camera: PinholeCamera, margin_px: float) -> bool:
    return (margin_px <= u <= camera.width_px - 1 - margin_px) and (margin_px <= v <= camera.height_px - 1 - margin_px)


def gate_fully_in_view(gate: GateLabel, camera: PinholeCamera, cam_w: CameraPose, near_m: float = 0.1,
                       margin_px: float = BORDER_MARGIN_PX) -> bool:
    """Both pole bases in front of the camera and inside the image, both panels inside without touching the
    border (and in front of the camera)."""
    for p in gate.poles:
        if not _depth(cam_w, p.world_m) > near_m or not _inside(p.base_px[0], p.base_px[1], camera, margin_px):
            return False
    if len(gate.panels_px) != 2:
        return False
    return all(b[0] > 0 and b[1] > 0 and b[2] < camera.width_px - 1 and b[3] < camera.height_px - 1
               for b in gate.panels_px)


def gate_truths(label: FrameLabel, camera: PinholeCamera) -> list[GateTruth]:
    """Every labelled gate of the frame, in S."""
    skier = skier_pose(label)
    cam_w = camera_pose_w(label)
    out: list[GateTruth] = []
    for g in label.gates:
        a = skier.to_skier((g.poles[0].world_m[0], g.poles[0].world_m[1]))
        b = skier.to_skier((g.poles[1].world_m[0], g.poles[1].world_m[1]))
        left, right = (a, b) if a[1] >= b[1] else (b, a)
        out.append(GateTruth(g.gate_id, GateColor(g.color), left, right, gate_fully_in_view(g, camera, cam_w)))
    return out


def obstacle_truths(label: FrameLabel, camera: PinholeCamera) -> list[ObstacleTruth]:
    """Every labelled obstacle of the frame, in S; in view when its box does not touch the image border."""
    skier = skier_pose(label)
    out: list[ObstacleTruth] = []
    for o in label.obstacles:
        c = skier.to_skier((o.world_m[0], o.world_m[1]))
        u0, v0, u1, v1 = o.box_px
        in_view = u0 > 0 and v0 > 0 and u1 < camera.width_px - 1 and v1 < camera.height_px - 1
        if o.kind not in _KINDS or not math.isfinite(o.radius_m):
            continue
        kind = ObstacleKind(o.kind)
        out.append(ObstacleTruth(o.obstacle_id, kind, c, o.radius_m, in_view))
    return out
