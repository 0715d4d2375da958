"""Perception messages: what the detector, the tracker and the oracle hand to the rest of the stack.

Self-contained (standard library only) so that ``planning`` and ``control`` may import this module and
nothing else of ``perception``. All records are frozen dataclasses with units in the field names;
vectors are tuples of floats, covariances tuples of rows.

Frames (DESIGN.md section 3): W world (x downhill, y left, z up); S skier (origin on the snow midway
between the skis, x heading, y left, z snow normal); C camera optical (OpenCV: x right, y down,
z forward). A gate's line runs along W y (course file: poles at (x_m, y_m +- width_m / 2)); its
"left" pole is the one with the larger y (left when facing downhill).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from autoski.foundation.frozen import quick_init

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Mat2 = tuple[tuple[float, float], tuple[float, float]]
Mat3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
FloatArray = NDArray[np.float64]


class GateColor(StrEnum):
    RED = "red"
    BLUE = "blue"


class ObstacleKind(StrEnum):
    ROCK = "rock"
    TREE = "tree"


class PoleSide(StrEnum):
    """Which pole of its gate a pole is: LEFT has the larger y (S or W); UNKNOWN: not decidable."""

    LEFT = "left"
    RIGHT = "right"
    UNKNOWN = "unknown"


class GateExtent(StrEnum):
    """How much of a gate one detection saw."""

    BOTH_POLES = "both_poles"
    LEFT_POLE = "left_pole"
    RIGHT_POLE = "right_pole"
    ONE_POLE_UNKNOWN_SIDE = "one_pole_unknown_side"


class RangeSource(StrEnum):
    """Where a detection's range came from."""

    POLE_BASE = "pole_base"  # the pole's foot back-projected onto the local snow plane (fused with the panel)
    PANEL = "panel"  # the panel's apparent size and elevation only


class TrackStatus(StrEnum):
    TENTATIVE = "tentative"
    CONFIRMED = "confirmed"
    DELETED = "deleted"  # reported once, in the update that deleted the track


class PerceptionMode(StrEnum):
    """``perception.mode``: the camera, detector and tracker, or ground truth with noise (no rendering)."""

    VISION = "vision"
    ORACLE = "oracle"


@quick_init
@dataclass(frozen=True)
class Pose2D:
    """Horizontal pose of S in W: position and heading (from +x, positive to the left)."""

    x_m: float
    y_m: float
    heading_rad: float

    def to_world(self, p_s_m: Vec2) -> Vec2:
        """A point given in S (x, y) expressed in W."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return (self.x_m + c * p_s_m[0] - s * p_s_m[1], self.y_m + s * p_s_m[0] + c * p_s_m[1])

    def to_skier(self, p_w_m: Vec2) -> Vec2:
        """A point given in W (x, y) expressed in S."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        dx, dy = p_w_m[0] - self.x_m, p_w_m[1] - self.y_m
        return (c * dx + s * dy, -s * dx + c * dy)


@quick_init
@dataclass(frozen=True)
class CameraPose:
    """The camera optical frame C in S: ``rotation_s_c`` maps C vectors to S, ``position_s_m`` is C's origin.

    ``up_s`` is the gravity "up" direction in S (unit). S's z is the snow normal, which on a slope leans
    downhill from the vertical by the slope angle; gates stand vertical, and positions on the ground are
    reported as horizontal offsets in the heading frame (what ``Pose2D`` maps to W). Default: the snow normal
    (a level slope)."""

    position_s_m: Vec3
    rotation_s_c: Mat3
    up_s: Vec3 = (0.0, 0.0, 1.0)

    @staticmethod
    def from_quaternion_xyzw(position_s_m: Vec3, quaternion_xyzw: tuple[float, float, float, float],
                             up_s: Vec3 = (0.0, 0.0, 1.0)) -> CameraPose:
        x, y, z, w = quaternion_xyzw
        n = math.sqrt(x * x + y * y + z * z + w * w)
        if not n > 0.0:
            raise ValueError("zero quaternion")
        x, y, z, w = x / n, y / n, z / n, w / n
        rot: Mat3 = (
            (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
        )
        return CameraPose(tuple(float(v) for v in position_s_m), rot, up_s)  # type: ignore[arg-type]

    @staticmethod
    def from_rotations(position_s_m: Sequence[float] | FloatArray, rotation_s_c: FloatArray,
                       rotation_w_c: FloatArray) -> CameraPose:
        """The pose from the optical frame's rotations in S and in W (3x3, columns C's axes), with gravity's up in
        S: up_S = R_SC (R_WC^T e_z), W's z expressed in C and then in S."""
        up = rotation_s_c @ rotation_w_c[2, :]
        return CameraPose(position_s_m=(float(position_s_m[0]), float(position_s_m[1]), float(position_s_m[2])),
                          rotation_s_c=tuple(tuple(float(v) for v in row) for row in rotation_s_c),  # type: ignore[arg-type]
                          up_s=(float(up[0]), float(up[1]), float(up[2])))

    def quaternion_xyzw(self) -> tuple[float, float, float, float]:
        """The rotation as a unit quaternion (x, y, z, w) with w >= 0."""
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = self.rotation_s_c
        tr = m00 + m11 + m22
        if tr > 0.0:
            s = 2.0 * math.sqrt(tr + 1.0)
            q = ((m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s)
        elif m00 > m11 and m00 > m22:
            s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
            q = (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
        elif m11 > m22:
            s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
            q = ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
        else:
            s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
            q = ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)
        return (-q[0], -q[1], -q[2], -q[3]) if q[3] < 0 else q


@quick_init
@dataclass(frozen=True)
class PixelBox:
    """Axis-aligned pixel box, inclusive pixel-centre coordinates (u right, v down)."""

    u0_px: float
    v0_px: float
    u1_px: float
    v1_px: float


@quick_init
@dataclass(frozen=True)
class PoleDetection:
    """One pole, seen through its panel: ground position of its foot in S and how it was found."""

    side: PoleSide
    ground_s_m: Vec2
    cov_s_m2: Mat2
    range_m: float
    range_source: RangeSource
    base_px: Vec2  # the pole's foot in the image (measured or predicted from the panel)
    panel_box_px: PixelBox
    panel_height_px: float
    touches_border: bool  # the panel's blob touches the image border (may be cut)


@quick_init
@dataclass(frozen=True)
class GateDetection:
    """A gate in one frame. ``poles`` is ordered left (larger y_S) to right; one pole when ``extent`` is not
    BOTH_POLES. ``center_s_m`` / ``width_m`` assume the nominal width when only one pole was seen."""

    color: GateColor
    extent: GateExtent
    poles: tuple[PoleDetection, ...]
    center_s_m: Vec2
    width_m: float
    range_m: float
    score: float  # 0..1, shape and pairing quality


@quick_init
@dataclass(frozen=True)
class ObstacleDetection:
    kind: ObstacleKind
    box_px: PixelBox
    ground_s_m: Vec2  # centre of the obstacle's footprint
    radius_m: float
    cov_s_m2: Mat2
    range_m: float


@quick_init
@dataclass(frozen=True)
class PanelBoxDetection:
    """One gate-colour blob the detector accepted as a panel, whether or not it made a gate detection: for
    box-level evaluation (COCO), never read by the tracker. ``box_px`` is the visible panel's box, without its
    pole's strip where the pole's side is known (a panel of a gate: its pole's ``panel_box_px``). ``cut``: it
    touches the left or right image border; ``hidden``: a bigger blob of the other colour beside it may hide part
    of it (either way it only vouches for its partner's side in a gate); ``beyond_range``: its range reads beyond
    the detector's ``max_range_m`` (kept up to a margin; in no gate). ``gate_index`` is the index in
    ``Detections.gates`` of the gate it is a panel of, None when in none."""

    color: GateColor
    box_px: PixelBox
    score: float  # 0..1, how sure the detector is that this box is a panel (ranks boxes for AP)
    range_m: float  # horizontal distance in S to the panel centre's foot, as estimated
    cut: bool
    hidden: bool
    beyond_range: bool
    gate_index: int | None


@quick_init
@dataclass(frozen=True)
class Detections:
    """Everything the detector found in one frame, with the camera pose it used. ``panels``: the box of every
    panel it accepted (in a gate or not; for box-level evaluation, not read by the tracker)."""

    t_s: float
    camera: CameraPose
    gates: tuple[GateDetection, ...]
    obstacles: tuple[ObstacleDetection, ...]
    panels: tuple[PanelBoxDetection, ...] = ()


@quick_init
@dataclass(frozen=True)
class GateTrack:
    """A tracked gate in W (the odometry's world frame). State: centre (x, y) and width; the poles follow
    from the gate line along W y. ``cov_w`` is the 3x3 covariance of (x_m, y_m, width_m)."""

    track_id: int
    color: GateColor
    status: TrackStatus
    center_w_m: Vec2
    width_m: float
    cov_w: Mat3
    hits: int
    misses: int  # consecutive misses while the gate should have been seen
    first_seen_s: float
    last_seen_s: float


@quick_init
@dataclass(frozen=True)
class ObstacleEstimate:
    """An obstacle in W, averaged over its detections."""

    obstacle_id: int
    kind: ObstacleKind
    center_w_m: Vec2
    radius_m: float
    hits: int
    last_seen_s: float


@quick_init
@dataclass(frozen=True)
class TrackList:
    """The perception output at ``t_s``: gate tracks (ordered by id) and obstacles, in W."""

    t_s: float
    source: PerceptionMode
    tracks: tuple[GateTrack, ...]
    obstacles: tuple[ObstacleEstimate, ...] = ()

    def confirmed(self) -> tuple[GateTrack, ...]:
        return tuple(t for t in self.tracks if t.status is TrackStatus.CONFIRMED)


@quick_init
@dataclass(frozen=True)
class PerceptionSample:
    """What a perception source is given once per camera period: the time, the odometry pose, and either the
    camera image with the camera's pose (vision) or the true skier pose (oracle: a simulation's ground truth)."""

    t_s: float
    odometry_w: Pose2D
    image_rgb: NDArray[np.uint8] | None = None
    camera: CameraPose | None = None
    true_pose_w: Pose2D | None = None


@quick_init
@dataclass(frozen=True)
class PerceptionReport:
    """What a perception source made of a sample: the tracks for the planner, and the detections of the frame
    (vision; None for the oracle)."""

    tracks: TrackList
    detections: Detections | None = None
