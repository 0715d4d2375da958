"""Gate and obstacle detector (OpenCV): one camera frame in, ``messages.Detections`` out.

Pipeline (DESIGN.md section 5). Blobs are found at half resolution (the frame 2x2-averaged: a quarter of
the pixels, half the noise) and measured on full-resolution patches, so the whole-frame work is a handful
of OpenCV calls and the per-blob work is plain floats:

1. HSV of the half-resolution frame; gate-colour masks (single-channel thresholds): red (hue near 0 deg,
   both ends of the hue circle) and blue, each with saturation and value floors; dark-grey and green masks
   for obstacles.
2. Contours of each gate mask. A near panel carries its pole as a thin appendage: an opening splits it off
   and gives the pole's side and foot pixel. Cheap rejections from the half-resolution blob before any
   full-resolution work: area, shape (a pole fragment is thin), coarse size range, and a dark grey patch
   right below it (a skier-like distractor's legs under its jacket).
3. Sub-pixel measurement on the full-resolution patch: colour-excess weights (R - (G + B) / 2 for red,
   B - (R + G) / 2 for blue; linear in pixel coverage, signed so noise does not bias them) over the blob's
   support; weighted area and centroid are exact under anti-aliasing and blur, the weighted second moments
   fit a parallelogram (the projected panel: its height along the image of the vertical, a sheared
   horizontal edge), and the height itself comes from a tent-weighted band across the panel's middle, which
   neither the pole strip at its outer edge nor the pole's stubs reach (hard-edged renders too).
4. Range along the centroid ray from the panel's apparent height (0.75 m), fused (inverse variance) with
   the ray's elevation (the panel centre is 1.375 m above the snow) and, where the pole's foot is seen, the
   foot back-projected onto the local snow plane z_S = 0. The snow between the skier and a gate lies off that
   plane (bumps, slope changes: ``height_sigma_m`` plus ``terrain_tilt_sigma_deg`` per metre), so beyond a
   few metres the size dominates. A panel whose size range puts its centre far off panel height is not a
   panel. Gates stand vertical: "up" is the camera pose's ``up_s`` (gravity; the snow normal leans downhill by
   the slope), the foot of a pole lies ``panel centre height`` below its panel along it, and ground
   positions are horizontal offsets in the heading frame (``FrameGeometry.level``).
5. Pairing: two panels of one colour whose outer edges (the poles) stand a plausible gate width apart on
   the snow. A panel cut by the image border, or beside a bigger blob of the other colour (hidden in part),
   only vouches for its partner's side; unpaired whole panels become one-pole detections, their side from
   the pole appendage or from a cut partner, else UNKNOWN. Every accepted panel's box, in a gate or not, goes
   to ``Detections.panels`` with a score (box-level evaluation, not read by the tracker), and so do panels whose
   range reads up to ``_PANEL_BOX_RANGE_MARGIN`` times ``max_range_m`` (their box is right where their size
   range is off), which make no gate.
6. Obstacles: dark low-saturation blobs (rocks; squat, not under a gate colour) and green blobs (trees),
   measured on their full-resolution pixels: range from the apparent size (apex and front foot of a dome or
   cone of the configured height, independent of the snow's height there) fused with the foot on the snow
   plane, which wins when the size is the outlier (two obstacles merged in the image); radius from the width.

Covariances grow with range: along the ray from the fused range variance, across it from the pixel noise.
Set ``rejections`` to a list to collect why blobs were dropped (debugging).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, cast

import cv2
import numpy as np
import numpy.typing as npt
from cv2.typing import MatLike, Moments

from autoski.foundation.records import GateGeometryConfig
from perception.camera import FrameGeometry, PinholeCamera
from perception.config import DetectorConfig
from perception.messages import (
    CameraPose,
    Detections,
    GateColor,
    GateDetection,
    GateExtent,
    Mat2,
    ObstacleDetection,
    ObstacleKind,
    PanelBoxDetection,
    PixelBox,
    PoleDetection,
    PoleSide,
    RangeSource,
    Vec2,
    Vec3,
)

if TYPE_CHECKING:
    from perception.panel_kernel import MeasureStatus

U8Image = npt.NDArray[np.uint8]  # frames given to the detector

_KERNEL3 = np.ones((3, 3), np.uint8)
_ZERO3 = np.zeros(3, np.uint8)
_SIZE_OUTLIER_SIGMAS = 0.75  # an obstacle's size range this far off its snow-plane range is not trusted
# a panel whose range reads beyond max_range_m, up to this factor of it, is still reported as a panel box
# (``Detections.panels``: its box is right even where its size range is off), never in a gate
_PANEL_BOX_RANGE_MARGIN = 1.25
_COARSE_RANGE_FACTOR = 1.15  # the half-resolution blob's rough size range: beyond this factor of the range
# a panel box's score (``_panel_score``): by what the panel made (a gate with both poles: 1), and the fit's quality
_SCORE_ONE_POLE = 0.9  # a one-pole gate's panel, or one cut by the image border
_SCORE_HIDDEN = 0.6  # beside a bigger blob of the other colour: partly hidden, or that blob's fringe
_SCORE_BEYOND = 0.5  # its range reads beyond max_range_m
_SCORE_CUT_TB = 0.7  # cut by the top or bottom image border (its height unknown): a box only
_SCORE_SHEAR = 0.6  # shear of the fitted parallelogram (over its height) that halves the score
_SCORE_WIDTH_PX = 4.0  # fitted width that halves the score


class _DarkLevels(NamedTuple):
    """A frame's levels for the obstacles, at half resolution: the mean value of each row (the snow at that
    distance), the value at most of a dark pixel in each row, and the saturated green pixels."""

    row_v: npt.NDArray[np.float32]
    dark_v: npt.NDArray[np.float32]
    tree_strict: MatLike


@dataclass(slots=True)
class _Panel:
    """One gate-colour blob that passed the shape filters, with its geometry (internal)."""

    color: GateColor
    u: float  # centroid
    v: float
    nu: float  # unit image direction "right" (perpendicular to the image of the vertical)
    nv: float
    eu: float  # half the panel's horizontal edge vector in the image (centroid -> right edge midpoint)
    ev: float
    h_px: float
    box: PixelBox
    touches_lr: bool  # touches the left or right image border, or another colour (may be cut or hidden)
    touches_left: bool
    touches_right: bool
    lam: float  # fused range along the centroid ray
    sigma_lam: float
    depth: float  # camera-frame Z of the panel centre
    ground_left: Vec2  # foot of the panel's left edge on the snow, in S
    ground_right: Vec2
    ground_center: Vec2
    pole_side: PoleSide  # the pole seen as an appendage (LEFT: at the panel's left edge)
    base_px: Vec2
    range_source: RangeSource
    range_m: float  # horizontal distance from the S origin to the panel centre
    beyond_range: bool = False  # its range reads beyond max_range_m (within the margin): a panel box, in no gate


def _hue_band(hue: MatLike, lo: int, hi: int) -> MatLike:
    """255 where lo <= hue <= hi: two single-channel thresholds (half the cost of ``cv2.inRange``)."""
    if lo <= 0:
        return cv2.threshold(hue, hi, 255, cv2.THRESH_BINARY_INV)[1]
    kept = cv2.threshold(hue, hi, 0, cv2.THRESH_TOZERO_INV)[1]  # above hi -> 0
    return cv2.threshold(kept, lo - 1, 255, cv2.THRESH_BINARY)[1]


def _nonzero_box(mask: MatLike) -> tuple[int, int, int, int] | None:
    """``cv2.boundingRect(mask)`` of a mask's nonzero pixels, None for an empty mask (counting them takes a tenth of
    the time the box takes, and the box takes longest on an empty mask: it scans every row to its end)."""
    if not cv2.countNonZero(mask):
        return None
    x, y, w, h = cv2.boundingRect(mask)
    return x, y, w, h


def _minus_grown(mask: MatLike, seeds: MatLike) -> MatLike:
    """``cv2.subtract(mask, cv2.dilate(seeds, 3x3))`` for 0/255 masks, the pixels of ``mask`` not next to a seed
    pixel, with the dilation taken only over the box of ``mask``'s pixels grown by one (outside it the difference
    is 0 whatever the seeds): the same mask for a fraction of the cost. Changes ``mask`` in place."""
    box = _nonzero_box(mask)
    if box is not None:
        x, y, w, h = box
        x0, y0 = max(x - 1, 0), max(y - 1, 0)
        grown = cv2.dilate(seeds[y0:y + h + 1, x0:x + w + 1], _KERNEL3)
        inside = mask[y:y + h, x:x + w]
        cv2.subtract(inside, grown[y - y0:y - y0 + h, x - x0:x - x0 + w], dst=inside)
    return mask


def _at_most_per_row(image: MatLike, row_max: U8Image) -> U8Image:
    """255 where ``image[r, c] <= row_max[r]``, else 0 (a per-row ``cv2.compare(..., CMP_LE)``): numpy's broadcast
    comparison, without building the threshold image."""
    return np.negative(np.less_equal(np.asarray(image), row_max[:, None]).view(np.uint8))  # True -> 1 -> -1 = 255


def _row_means(plane: MatLike) -> npt.NDArray[np.float32]:
    """Each row's mean of a uint8 plane rounded to an integer, as float32: ``cv2.resize(plane, (1, rows),
    interpolation=cv2.INTER_AREA)`` (its whole-number scale's path: the int row sum times the float 1 / width,
    rounded half to even) from one row-sum reduction, half the cost."""
    sums = cv2.reduce(plane, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S)[:, 0].astype(np.float32)
    return np.rint(np.multiply(sums, np.float32(1.0) / np.float32(plane.shape[1]), out=sums), out=sums)


def _external_contours(mask: MatLike, box: tuple[int, int, int, int] | None) -> Sequence[MatLike]:
    """``cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)``'s contours, traced only in ``box``, a
    box that holds every pixel of the mask (``_nonzero_box`` of it or of a mask that covers it; None: the mask is
    empty): the same contours in the same order (outside that box the mask is empty, and the tracing pads its image
    with zeros), for a fraction of the scan."""
    if box is None:
        return ()
    x, y, w, h = box
    return cv2.findContours(mask[y:y + h, x:x + w], cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE, offset=(x, y))[0]


def _cov_along_across(dx: float, dy: float, sigma_along: float, sigma_across: float) -> Mat2:
    """2x2 covariance with ``sigma_along`` along the horizontal direction (dx, dy) and ``sigma_across`` across."""
    n = math.hypot(dx, dy)
    if n < 1e-12:
        s2 = max(sigma_along, sigma_across) ** 2
        return ((s2, 0.0), (0.0, s2))
    c, s = dx / n, dy / n
    a2, b2 = sigma_along * sigma_along, sigma_across * sigma_across
    xy = (a2 - b2) * c * s
    return ((a2 * c * c + b2 * s * s, xy), (xy, a2 * s * s + b2 * c * c))


IndexArray = npt.NDArray[np.intp]  # pixel indices (np.nonzero)
_amin, _amax = np.minimum.reduce, np.maximum.reduce  # an array's min and max, without ndarray.min's wrappers


def _panel_box(u: float, v: float, eu: float, ev: float, h_px: float, nu: float, nv: float,
               cut: float = 0.0) -> PixelBox:
    """The pixel box of a measured panel parallelogram (centroid (u, v), (eu, ev) half its horizontal edge toward
    its right side, ``h_px`` tall along the image of the vertical (nv, -nu), (nu, nv) the image "right") in
    inclusive pixel-centre coordinates like the labels' boxes (pixel i spans i - 0.5 .. i + 0.5). ``cut`` > 0
    takes that share of the horizontal edge off its left end, < 0 off its right end (a pole's strip)."""
    cu, cv_ = u + cut * eu, v + cut * ev
    keep = 1.0 - abs(cut)
    hu = keep * abs(eu) + 0.5 * h_px * abs(nv)
    hv = keep * abs(ev) + 0.5 * h_px * abs(nu)
    return PixelBox(cu - hu + 0.5, cv_ - hv + 0.5, cu + hu - 0.5, cv_ + hv - 0.5)


@dataclass(slots=True)
class _Blob:
    """A half-resolution gate-colour blob's bounding box, and whether it may be cut or hidden at a side."""

    x: int
    y: int
    w: int
    h: int
    touches_left: bool  # touches the left image border
    touches_right: bool
    touches_lr: bool  # either, or beside a bigger blob of the other colour
    cut_tb: bool = False  # touches the top or bottom image border: its height is unknown, a box only


@dataclass(slots=True)
class _ImageAxes:
    """The image of the vertical (``up_s``) at a pixel: unit "up" (du, dv) and "right" (nu, nv) = (-dv, du)."""

    g: float  # pixels per metre along up, 1 m along the ray (the scale of the range from a size)
    du: float
    dv: float
    nu: float
    nv: float


@dataclass(slots=True)
class _Appendage:
    """A near panel's pole, split off its blob by an opening."""

    core: MatLike  # the blob's half-resolution mask, without the pole where one was split off
    side: PoleSide  # UNKNOWN: none seen
    base_u: float  # the pole's foot pixel at full resolution (nan: none seen)
    base_v: float
    moments: Moments | None = None  # the binary moments of ``core``, where the opening computed them


@dataclass(slots=True)
class _Extent:
    """An obstacle blob's extent along the image of the vertical and across it, at full resolution."""

    height_px: float
    width_px: float
    foot: Vec3  # the ray to the middle of its foot
    tan_f: float  # depression below the horizontal of the foot's ray
    tan_t: float  # and of the apex's
    w_ang: float  # the angle across the blob at its foot (chord of unit rays)


@dataclass(slots=True)
class _ObstacleRange:
    """Where an obstacle stands: horizontal distance from the camera along a horizontal unit direction."""

    d_size: float  # the distance from the apparent size alone
    d_m: float  # the fused distance
    sigma_m: float
    radius_m: float
    hx: float  # unit horizontal direction of the foot's ray
    hy: float


def _image_axes(geo: FrameGeometry, ray: Vec3) -> _ImageAxes | None:
    """The image of the vertical where ``ray`` points (None where it degenerates to a point)."""
    gu, gv = geo.image_direction(geo.ox + ray[0], geo.oy + ray[1], geo.oz + ray[2], *geo.up)
    g = math.hypot(gu, gv)
    if g < 1e-9:
        return None
    du, dv = gu / g, gv / g
    return _ImageAxes(g, du, dv, -dv, du)


def _obstacle_extent(geo: FrameGeometry, axes: _ImageAxes, xs: IndexArray, ys: IndexArray, x0: int,
                     y0: int) -> _Extent:
    """The extent of the pixels (``xs`` + x0, ``ys`` + y0) along "up" (d) and "right" (n), and the rays to its
    foot, apex and the sides of its foot."""
    du, dv, nu, nv = axes.du, axes.dv, axes.nu, axes.nv
    px, py = xs + x0, ys + y0
    sd = px * du + py * dv  # along "up"
    sn = px * nu + py * nv  # along "right"
    # (ufunc reductions: ndarray.min and .max go through numpy's Python wrappers, a few times slower here)
    foot_d, top_d = float(_amin(sd)) - 0.5, float(_amax(sd)) + 0.5
    left_n, right_n = float(_amin(sn)) - 0.5, float(_amax(sn)) + 0.5
    mid_n = 0.5 * (left_n + right_n)
    foot = geo.ray(mid_n * nu + foot_d * du, mid_n * nv + foot_d * dv)
    top = geo.ray(mid_n * nu + top_d * du, mid_n * nv + top_d * dv)
    side_l = geo.ray(left_n * nu + foot_d * du, left_n * nv + foot_d * dv)
    side_r = geo.ray(right_n * nu + foot_d * du, right_n * nv + foot_d * dv)
    up = geo.up
    sf = foot[0] * up[0] + foot[1] * up[1] + foot[2] * up[2]  # sines of the rays' elevations
    st = top[0] * up[0] + top[1] * up[1] + top[2] * up[2]
    return _Extent(height_px=top_d - foot_d, width_px=right_n - left_n, foot=foot,
                   tan_f=-sf / math.sqrt(max(1e-12, 1.0 - sf * sf)), tan_t=-st / math.sqrt(max(1e-12, 1.0 - st * st)),
                   w_ang=math.dist(side_l, side_r))


class GateDetector:
    """Detects gates (paired or one-pole) and obstacles in one RGB (or BGR) uint8 frame."""

    def __init__(self, camera: PinholeCamera, gate: GateGeometryConfig, cfg: DetectorConfig) -> None:
        self.camera = camera
        self.gate = gate
        self.cfg = cfg
        self._to_hsv = cv2.COLOR_RGB2HSV if cfg.input_order == "rgb" else cv2.COLOR_BGR2HSV
        self._rgb = cfg.input_order == "rgb"
        # colour-excess weights of the frame's three channels
        red_w, blue_w = [1.0, -0.5, -0.5], [-0.5, -0.5, 1.0]
        if not self._rgb:
            red_w, blue_w = red_w[::-1], blue_w[::-1]
        self._excess = {GateColor.RED: np.array(red_w), GateColor.BLUE: np.array(blue_w)}
        # the compiled panel measurement, imported here: loading it (numba and the cached kernel, about 1.5 s) is
        # paid only by a process that builds a detector, and before its first frame
        from perception import panel_kernel

        self._measure_panel = panel_kernel.measure_panel
        self._measured: MeasureStatus = panel_kernel.MeasureStatus.OK
        self._s_min = round(cfg.saturation_min * 255.0)
        self._c_min = round(cfg.chroma_min * 255.0)
        self._s_haze = round(cfg.haze_saturation_min * 255.0)
        self._v_min = round(cfg.value_min * 255.0)
        self._red_hue = round(cfg.red_hue_max_deg / 2.0)  # OpenCV hue is 0..179 (degrees / 2)
        self._blue = (round(cfg.blue_hue_min_deg / 2.0), round(cfg.blue_hue_max_deg / 2.0))
        self._green = (round(cfg.tree_hue_min_deg / 2.0), round(cfg.tree_hue_max_deg / 2.0))
        self._dark_v = round(cfg.dark_value_max * 255.0)
        self._legs_hi = np.full(3, max(0, round(cfg.legs_value_max * 255.0) - 1), np.uint8)
        self._rock_s = round(cfg.rock_saturation_max * 255.0)  # rocks: dark and at most this saturated
        self._tree_s = round(cfg.tree_saturation_min * 255.0)  # trees: green and at least this saturated
        self._rock_keep = 1.0 - cfg.rock_contrast_min
        self._tree_haze_s = round(cfg.tree_haze_saturation_min * 255.0)
        self._obstacle_hsv = {  # a rock's value bound is its blob's (``_obstacle_pixels``)
            ObstacleKind.ROCK: (np.array([0, 0, 0], np.uint8), np.array([255, self._rock_s, 255], np.uint8)),
            ObstacleKind.TREE: (np.array([self._green[0], self._tree_s, 0], np.uint8),
                                np.array([self._green[1], 255, 255], np.uint8)),
        }
        self._sigma_theta = cfg.pixel_sigma_px / camera.fx_px
        self._tilt = math.tan(math.radians(cfg.terrain_tilt_sigma_deg))
        self._center_height = gate.panel_bottom_m + 0.5 * gate.panel_height_m
        self._coarse_aspect = 1.3 * cfg.max_aspect  # the half-resolution blob's: a margin for its coarseness
        self._coarse_far = _COARSE_RANGE_FACTOR * cfg.max_range_m
        self._coarse_box_far = _PANEL_BOX_RANGE_MARGIN * self._coarse_far
        self.rejections: list[str] | None = None  # set to a list to collect why blobs were rejected
        H, W = camera.height_px, camera.width_px
        self._kernels: dict[int, npt.NDArray[np.uint8]] = {}  # square opening kernels by size
        # the half-resolution frame's H, S and V planes (``cv2.split`` into them: a third of its cost)
        self._planes = [np.empty((H // 2, W // 2), np.uint8) for _ in range(3)]

    # ---------------------------------------------------------------------------------------------
    def detect(self, image: U8Image, camera_pose: CameraPose, t_s: float) -> Detections:
        """All gates and obstacles in ``image`` (H x W x 3 uint8, the configured channel order)."""
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"expected an HxWx3 uint8 image, got {image.shape} {image.dtype}")
        H, W = image.shape[:2]
        if (self.camera.width_px, self.camera.height_px) != (W, H):
            raise ValueError(f"expected a {self.camera.width_px}x{self.camera.height_px} frame, got {W}x{H}")
        geo = FrameGeometry(self.camera, camera_pose)
        # blobs are found at half resolution (area-averaged: quarter the cost, half the noise) and measured on
        # full-resolution patches
        small = cv2.resize(image, (W // 2, H // 2), interpolation=cv2.INTER_LINEAR_EXACT)  # = 2x2 mean
        hsv = cv2.cvtColor(small, self._to_hsv)
        # single-channel thresholds (much cheaper than 3-channel inRange)
        hue, sat, val = cv2.split(hsv, self._planes)
        # a gate colour: saturated (S >= saturation_min) and not dark; or, in a blob with no saturated pixel at all
        # (a panel seen through fog or haze, which adds the airlight to every channel and so lowers its saturation
        # but not its chroma, max - min = S V), chroma >= chroma_min at a lower saturation floor. The mixed pixels
        # around a saturated blob have that colour too: they are left out (a blob's support is its saturated core)
        bright = cv2.threshold(val, self._v_min - 1, 255, cv2.THRESH_BINARY)[1]
        strict = cv2.bitwise_and(cv2.threshold(sat, self._s_min - 1, 255, cv2.THRESH_BINARY)[1], bright)
        chroma = cv2.multiply(sat, val, scale=1.0 / 255.0)
        hazy = cv2.bitwise_and(cv2.bitwise_and(cv2.threshold(sat, self._s_haze - 1, 255, cv2.THRESH_BINARY)[1],
                                               cv2.threshold(chroma, self._c_min - 1, 255, cv2.THRESH_BINARY)[1]),
                               bright)
        hazy = _minus_grown(hazy, strict)  # and not next to a saturated pixel
        sv = cv2.bitwise_or(strict, hazy)
        red_hue = cv2.bitwise_or(cv2.threshold(hue, self._red_hue, 255, cv2.THRESH_BINARY_INV)[1],
                                 cv2.threshold(hue, 179 - self._red_hue, 255, cv2.THRESH_BINARY)[1])
        blue_hue = _hue_band(hue, *self._blue)
        red = cv2.bitwise_and(sv, red_hue)
        blue = cv2.bitwise_and(sv, blue_hue)
        # what may hide a panel, and what no rock is: the saturated pixels of a gate colour
        red_strict, blue_strict = cv2.bitwise_and(strict, red_hue), cv2.bitwise_and(strict, blue_hue)
        colored_box = _nonzero_box(cv2.bitwise_or(red, blue))  # holds both colours' blobs: one box for their contours
        panels: list[_Panel] = []
        boxes_only: list[PanelBoxDetection] = []
        min_area = self.cfg.min_panel_area_px
        for color, mask, other in ((GateColor.RED, red, blue_strict), (GateColor.BLUE, blue, red_strict)):
            for cnt in _external_contours(mask, colored_box):
                bx, by, bw, bh = cv2.boundingRect(cnt)
                if 4 * bw * bh < min_area:  # most contours are specks: dropped before any per-blob work
                    self._reject("area")
                    continue
                panel = self._panel(color, (bx, by, bw, bh), mask, other, image, geo)
                if isinstance(panel, PanelBoxDetection):
                    boxes_only.append(panel)
                elif panel is not None:
                    panels.append(panel)
        in_range = [p for p in panels if not p.beyond_range]  # only these make gates
        owner: dict[int, tuple[int | None, PoleSide]] = {}
        gates = self._pair(in_range, geo, owner)
        obstacles = self._obstacles(hue, sat, val, red_strict, blue_strict, image, geo)  # not a fringe: a rock
        return Detections(t_s=t_s, camera=camera_pose, gates=tuple(gates), obstacles=tuple(obstacles),
                          panels=self._panel_boxes(panels, gates, owner) + tuple(boxes_only))

    def _panel_boxes(self, panels: list[_Panel], gates: list[GateDetection],
                     owner: dict[int, tuple[int | None, PoleSide]]) -> tuple[PanelBoxDetection, ...]:
        """The box of every accepted panel (``owner``: by index among the in-range panels, the gate it went to and
        its pole's side, from ``_pair``), scored by ``_panel_score``."""
        out: list[PanelBoxDetection] = []
        k = 0  # index among the in-range panels (what ``_pair`` was given)
        for p in panels:
            gate_index, side = None, p.pole_side
            if not p.beyond_range:
                gate_index, side = owner.get(k, (None, p.pole_side))
                k += 1
            gate = gates[gate_index] if gate_index is not None else None
            cut = p.touches_left or p.touches_right
            out.append(PanelBoxDetection(color=p.color, box_px=self._box_without_pole(p, side),
                                         score=self._panel_score(p, gate), range_m=p.range_m, cut=cut,
                                         hidden=p.touches_lr and not cut, beyond_range=p.beyond_range,
                                         gate_index=gate_index))
        return tuple(out)

    def _cut_panel_box(self, color: GateColor, blob: _Blob, pole: _Appendage) -> PanelBoxDetection | None:
        """The box of a blob cut by the top or bottom image border (its height, so its range, unknown): its core
        without the pole's appendage, at full resolution; None when smaller than ``min_cut_panel_area_px`` (a
        cut fringe of a panel, or of anything of a gate colour)."""
        ys, xs = pole.core.nonzero()
        if ys.size == 0:
            self._reject("cut top/bottom")
            return None
        u0, v0 = 2 * (blob.x + int(xs.min())), 2 * (blob.y + int(ys.min()))
        u1, v1 = 2 * (blob.x + int(xs.max())) + 1, 2 * (blob.y + int(ys.max())) + 1
        if (u1 - u0 + 1) * (v1 - v0 + 1) < self.cfg.min_cut_panel_area_px:
            self._reject("cut top/bottom")
            return None
        self._reject("cut top/bottom (a panel box only)")
        return PanelBoxDetection(color=color, box_px=PixelBox(float(u0), float(v0), float(u1), float(v1)),
                                 score=_SCORE_CUT_TB, range_m=math.nan, cut=True, hidden=False, beyond_range=False,
                                 gate_index=None)

    @staticmethod
    def _panel_score(p: _Panel, gate: GateDetection | None) -> float:
        """How sure the detector is of a panel's box, 0..1 (COCO ranks boxes by it): by what the panel made (a
        gate with both poles; a one-pole gate or a panel cut by the image border; a partly hidden panel; a panel
        beyond the range) times how well the parallelogram fits. A face-on panel's horizontal edge stands square
        to the vertical: a fit sheared by more than ``_SCORE_SHEAR`` of its height took in something else (its
        pole below it, a neighbour) and its box is stretched; a fit narrower than ``_SCORE_WIDTH_PX`` is a few
        pixels off its box's size."""
        if p.beyond_range:
            base = _SCORE_BEYOND
        elif gate is not None and gate.extent is GateExtent.BOTH_POLES:
            base = 1.0
        elif gate is not None or p.touches_left or p.touches_right:
            base = _SCORE_ONE_POLE
        else:
            base = _SCORE_HIDDEN
        a = 2.0 * (p.eu * p.nu + p.ev * p.nv)  # the fit's horizontal edge, across the vertical and along it
        b = 2.0 * (p.eu * p.nv - p.ev * p.nu)
        shear = abs(b) / p.h_px
        return base / (1.0 + (shear / _SCORE_SHEAR) ** 2) / (1.0 + (_SCORE_WIDTH_PX / max(a, 1e-3)) ** 3)

    def _reject(self, reason: str) -> _Panel | None:
        """None, noting why when ``rejections`` collects."""
        if self.rejections is not None:
            self.rejections.append(reason)
        return None

    # ---------------------------------------------------------------------------------------------
    def _panel(self, color: GateColor, box: tuple[int, int, int, int], mask: MatLike, other: MatLike,
               image: U8Image, geo: FrameGeometry) -> _Panel | PanelBoxDetection | None:
        """One half-resolution blob (its bounding ``box``, of ``min_panel_area_px`` or more) to a panel measured at
        full resolution, a panel box only (cut at the top or bottom of the image), or None (reason in
        ``rejections``)."""
        cfg = self.cfg
        blob = self._panel_blob(box, mask, other)
        x, y, w, h = blob.x, blob.y, blob.w, blob.h
        # the image of the S vertical at the blob
        ray = geo.ray(2.0 * x + w - 0.5, 2.0 * y + h - 0.5)
        if ray[2] < -0.9:
            return self._reject("coarse elevation")  # looks steeply down at the snow
        axes = _image_axes(geo, ray)
        if axes is None:
            return self._reject("vertical")
        if w * h < 2:  # one pixel (a blob whose box is bigger has at least two)
            return self._reject("area")
        core = mask[y:y + h, x:x + w]
        pole = self._pole_appendage(core, blob, axes)
        if blob.cut_tb:
            return self._cut_panel_box(color, blob, pole)
        # coarse geometry from the half-resolution blob: drop pole fragments, far blobs and skier-like
        # distractors before the full-resolution measurement
        mc: Moments | None = None  # (a box of fewer than 4 pixels holds fewer than 4 of the blob's: not coarse)
        if w * h >= 4:
            mc = pole.moments if pole.moments is not None else cv2.moments(pole.core, True)
        coarse = mc is not None and mc["m00"] >= 4
        beyond = False  # its range reads beyond max_range_m (within the margin): a panel box only
        if coarse and mc is not None:
            reason, beyond = self._coarse_rejection(mc, blob, axes, image, geo)
            if reason is not None:
                return self._reject(reason)
        measured = self._measure(color, image, pole.core, x, y, axes.du, axes.dv, axes.nu, axes.nv)
        if measured is None:
            return self._reject("measure")
        u, v, h_px, a, _b, _area = measured
        if not blob.touches_lr:
            aspect = h_px / a
            if not cfg.min_aspect <= aspect <= cfg.max_aspect:
                return self._reject("shape")
        elif h_px / a < 0.5 * cfg.min_aspect:
            return self._reject("shape (cut)")
        ray = geo.ray(u, v)
        ranged = self._panel_range(geo, ray, axes, u, v, h_px, a, pole, image, check_dark=not coarse)
        if isinstance(ranged, str):
            return self._reject(ranged)
        lam, sig, range_source, far = ranged
        panel = self._panel_on_snow(color, blob, axes, pole, measured, ray, lam, sig, range_source, geo)
        if isinstance(panel, str):
            return self._reject(panel)
        if beyond or far:
            self._reject("range (a panel box only)")
            panel.beyond_range = True
        return panel

    def _panel_blob(self, box: tuple[int, int, int, int], mask: MatLike, other: MatLike) -> _Blob:
        """The blob's box and sides."""
        x, y, w, h = box
        Hs, Ws = mask.shape
        touches_left, touches_right = x <= 0, x + w >= Ws
        if y <= 0 or y + h >= Hs:  # height unknown: a panel box at most
            return _Blob(x, y, w, h, touches_left, touches_right, True, cut_tb=True)
        # a panel of the other colour right beside it may hide part of it: then, like a panel cut by the image
        # border, it only vouches for its partner's side
        occluded = False
        if cv2.countNonZero(other[max(0, y - 1):y + h + 1, max(0, x - 1):x + w + 1]):
            r = max(w, h)  # the neighbour hides it if it is the bigger (nearer) one
            near = cv2.countNonZero(other[max(0, y - r):y + h + r, max(0, x - r):x + w + r])
            occluded = near > cv2.countNonZero(mask[y:y + h, x:x + w])
        return _Blob(x, y, w, h, touches_left, touches_right, touches_left or touches_right or occluded)

    def _pole_appendage(self, core: MatLike, blob: _Blob, axes: _ImageAxes) -> _Appendage:
        """A near panel carries its pole as a thin appendage: an opening splits it off (the core keeps the
        rest), and a pole reaching well below the panel, off to one side, gives the side and its foot pixel."""
        x, y, w, h = blob.x, blob.y, blob.w, blob.h
        k = int(0.22 * math.sqrt(w * h)) | 1  # odd: an even kernel would shift the patch
        if k < 3:  # too small to carry a pole that an opening could split off
            return _Appendage(core, PoleSide.UNKNOWN, math.nan, math.nan)
        du, dv, nu, nv = axes.du, axes.dv, axes.nu, axes.nv
        pole_side, base_u, base_v = PoleSide.UNKNOWN, math.nan, math.nan
        core_moments: Moments | None = None
        kernel = self._kernels.get(k)
        if kernel is None:
            kernel = self._kernels[k] = np.ones((k, k), np.uint8)
        opened = cv2.morphologyEx(core, cv2.MORPH_OPEN, kernel)
        pole = cv2.subtract(core, opened)
        n_pole = cv2.countNonZero(pole)
        if n_pole >= 2 and cv2.countNonZero(opened) >= 4 * n_pole:
            mo = cv2.moments(opened, True)
            mp = cv2.moments(pole, True)
            cu, cv_ = mo["m10"] / mo["m00"], mo["m01"] / mo["m00"]
            side_off = (mp["m10"] / mp["m00"] - cu) * nu + (mp["m01"] / mp["m00"] - cv_) * nv
            ys, xs = pole.nonzero()
            down = -((xs - cu) * du + (ys - cv_) * dv)
            i = int(down.argmax())
            size = math.sqrt(mo["m00"])
            core, core_moments = opened, mo
            if float(down[i]) > 1.1 * size and abs(side_off) > 0.2 * size:
                pole_side = PoleSide.LEFT if side_off < 0 else PoleSide.RIGHT
                base_u, base_v = 2.0 * (x + float(xs[i])) + 0.5, 2.0 * (y + float(ys[i])) + 1.5
        return _Appendage(core, pole_side, base_u, base_v, core_moments)

    def _coarse_rejection(self, mc: Moments, blob: _Blob, axes: _ImageAxes, image: U8Image,
                          geo: FrameGeometry) -> tuple[str | None, bool]:
        """Why the half-resolution blob (its moments ``mc``, at least 4 pixels) is no panel, before any
        full-resolution work: too tall for its width (a pole fragment), a range from its size inconsistent with
        panel height or too far even for a panel box, or something dark and grey right below it (a skier-like
        distractor's legs); and whether its range is too far for a gate (``_COARSE_RANGE_FACTOR`` times
        ``max_range_m``) but not for a panel box (that times ``_PANEL_BOX_RANGE_MARGIN``)."""
        cfg = self.cfg
        x, y = blob.x, blob.y
        du, dv, nu, nv = axes.du, axes.dv, axes.nu, axes.nv
        cu_, cv2_ = 2.0 * (x + mc["m10"] / mc["m00"]) + 0.5, 2.0 * (y + mc["m01"] / mc["m00"]) + 0.5
        c_dd = 4.0 * (du * du * mc["mu20"] + 2 * du * dv * mc["mu11"] + dv * dv * mc["mu02"]) / mc["m00"]
        c_nn = 4.0 * (nu * nu * mc["mu20"] + 2 * nu * nv * mc["mu11"] + nv * nv * mc["mu02"]) / mc["m00"]
        h_c, a_c = math.sqrt(12.0 * c_dd + 4.0), math.sqrt(12.0 * c_nn + 4.0)
        if not blob.touches_lr and h_c > self._coarse_aspect * a_c:
            return "coarse shape", False
        lam_c, _, _, gap_c = self._ranges(geo, geo.ray(cu_, cv2_), axes.g, h_c, 2.0)
        far = self._coarse_far
        if gap_c > 2.0 * cfg.range_consistency or lam_c > self._coarse_box_far:
            return "coarse range", False
        if self._dark_below(image, cu_, cv2_, du, dv, h_c, a_c):
            return "dark below", False
        return None, lam_c > far

    def _panel_range(self, geo: FrameGeometry, ray: Vec3, axes: _ImageAxes, u: float, v: float, h_px: float,
                     a_px: float, pole: _Appendage, image: U8Image,
                     check_dark: bool) -> tuple[float, float, RangeSource, bool] | str:
        """(range along the centroid ray, its sigma, source, whether beyond ``max_range_m``): from the panel's
        height and elevation (``_ranges``), fused with the pole's foot where seen; or why it is no panel: not at
        panel height (e.g. a skier-like distractor), standing on something dark (``check_dark``: the coarse check
        did not run), or beyond ``_PANEL_BOX_RANGE_MARGIN`` times ``max_range_m`` (up to that: a panel box only,
        in no gate)."""
        cfg = self.cfg
        lam_s, lam, sig, gap = self._ranges(geo, ray, axes.g, h_px)
        if self.rejections is not None:
            self.rejections.append(f"lam_s={lam_s:.2f} lam={lam:.2f} gap={gap:.2f}")
        if gap > cfg.range_consistency:
            return "range inconsistent"
        if check_dark and self._dark_below(image, u, v, axes.du, axes.dv, h_px, a_px):
            return "dark below"
        range_source = RangeSource.PANEL
        if pole.side is not PoleSide.UNKNOWN:
            lam, sig, range_source = self._fuse_pole_base(geo, ray, pole, lam, sig)
        if not lam < _PANEL_BOX_RANGE_MARGIN * cfg.max_range_m:
            return "range"
        return lam, sig, range_source, not lam < cfg.max_range_m

    def _fuse_pole_base(self, geo: FrameGeometry, ray: Vec3, pole: _Appendage, lam: float,
                        sig: float) -> tuple[float, float, RangeSource]:
        """The range ``lam`` (sigma ``sig``) along the centroid ray fused (inverse variance) with the one the
        pole's foot on the snow plane predicts (the foot's depth is the panel's), where its ray meets the plane."""
        base_ray = geo.ray(pole.base_u, pole.base_v)
        lam_b = geo.at_height(base_ray, 0.0)
        if not math.isfinite(lam_b):
            return lam, sig, RangeSource.PANEL
        zc = (geo.r[2] * ray[0] + geo.r[5] * ray[1] + geo.r[8] * ray[2])
        zb = (geo.r[2] * base_ray[0] + geo.r[5] * base_ray[1] + geo.r[8] * base_ray[2])
        lam_from_base = lam_b * zb / zc
        sin_b = abs(base_ray[2])
        sig_b = math.hypot(lam_b * lam_b / max(geo.oz, 1e-3) * 2.0 * self._sigma_theta,
                           self._terrain_sigma(lam_b) / max(sin_b, 1e-3))
        if abs(lam_from_base - lam) > self.cfg.range_consistency * math.hypot(sig, sig_b):
            return lam, sig, RangeSource.PANEL  # the "foot" is something else's (a pole behind, a merged blob)
        w0, w1 = 1.0 / (sig * sig), 1.0 / (sig_b * sig_b)
        return (lam * w0 + lam_from_base * w1) / (w0 + w1), 1.0 / math.sqrt(w0 + w1), RangeSource.POLE_BASE

    def _panel_on_snow(self, color: GateColor, blob: _Blob, axes: _ImageAxes, pole: _Appendage,
                       measured: tuple[float, float, float, float, float, float], ray: Vec3, lam: float, sig: float,
                       range_source: RangeSource, geo: FrameGeometry) -> _Panel | str:
        """The panel at range ``lam`` along ``ray``: its camera depth, the feet of its edges and centre on the
        snow, its pole's foot pixel (projected from the centre's foot when no pole was seen); "depth" if it
        stands at or behind the camera."""
        u, v, h_px, a, b, _area = measured
        du, dv, nu, nv = axes.du, axes.dv, axes.nu, axes.nv
        pc = geo.point(ray, lam)
        zcam = (geo.r[2], geo.r[5], geo.r[8])
        depth = lam * (zcam[0] * ray[0] + zcam[1] * ray[1] + zcam[2] * ray[2])
        if depth <= 0.1:
            return "depth"
        eu = 0.5 * (a * nu + b * du)
        ev = 0.5 * (a * nv + b * dv)
        ch = self._center_height
        ground_left = self._edge_ground(geo, u - eu, v - ev, depth, zcam, ch)
        ground_right = self._edge_ground(geo, u + eu, v + ev, depth, zcam, ch)
        foot = geo.foot(pc[0], pc[1], pc[2], ch)
        ground_center = geo.level(*foot)
        if pole.side is PoleSide.UNKNOWN:
            bu_, bv_, _ = geo.project(*foot)
            base_px = (bu_, bv_)
        else:
            base_px = (pole.base_u, pole.base_v)
        box = _panel_box(u, v, eu, ev, h_px, nu, nv)  # the measured parallelogram's, its pole's strip included
        return _Panel(color=color, u=u, v=v, nu=nu, nv=nv, eu=eu, ev=ev, h_px=h_px, box=box,
                      touches_lr=blob.touches_lr, touches_left=blob.touches_left, touches_right=blob.touches_right,
                      lam=lam, sigma_lam=sig, depth=depth, ground_left=ground_left, ground_right=ground_right,
                      ground_center=ground_center, pole_side=pole.side, base_px=base_px, range_source=range_source,
                      range_m=math.hypot(*ground_center))

    def _measure(self, color: GateColor, image: U8Image, core: MatLike, x: int, y: int, du: float, dv: float,
                 nu: float, nv: float) -> tuple[float, float, float, float, float, float] | None:
        """Sub-pixel panel geometry from full-resolution colour-excess weights (R - (G + B) / 2 for red,
        B - (R + G) / 2 for blue: linear in pixel coverage, signed so that noise is not clipped into a bias)
        over the blob's support, less the background level.

        Weighted moments: the area and centroid are exact under anti-aliasing and blur; the covariance is the
        parallelogram's plus an unknown isotropic blur c. With (a, b) the horizontal edge in the (n, d) basis
        and h the height along d: S_nn = a^2/12 + c, S_nd = a b / 12, S_dd = (b^2 + h^2)/12 + c, area = h a,
        which solves for a^2 in closed form. The height itself comes from a tent-weighted band across the
        panel's middle, where neither the pole strip nor the pole's stubs enter. The colour's level is taken
        well inside the blob and the background's outside its support. All of it is one compiled call
        (``perception.panel_kernel``, where each step is explained). Returns (u, v, h_px, a_px, b_px, area_px2),
        or None where the blob has too little contrast, weight, width or height for a panel."""
        status, u, v, h, a, b, area = self._measure_panel(image, self._excess[color], cast(U8Image, core), x, y, du,
                                                          dv, nu, nv)
        return (u, v, h, a, b, area) if status == self._measured else None

    def _dark_below(self, image: U8Image, u: float, v: float, du: float, dv: float, h_px: float, a_px: float) -> bool:
        """Whether a panel centred at (u, v), ``h_px`` tall and ``a_px`` wide stands on something dark and grey (a
        skier-like distractor's legs): more than ``max_dark_below`` of the full-resolution pixels from 0.55 to
        0.95 panel heights below its centre, across its middle 40 %, are darker than ``legs_value_max``, and
        their mean colour is less saturated than ``legs_saturation_max`` (snow, sky, a pole, a farther panel, a
        green tree behind are not)."""
        bu, bv = u - du * 0.75 * h_px, v - dv * 0.75 * h_px
        hu, hv = max(0.5, 0.2 * a_px), 0.2 * h_px
        c0, c1 = int(bu - hu + 0.5), int(bu + hu + 0.5) + 1
        r0, r1 = int(bv - hv + 0.5), int(bv + hv + 0.5) + 1
        H, W = image.shape[:2]
        if not (0 <= c0 < c1 <= W and 0 <= r0 < r1 <= H):
            return False
        patch = image[r0:r1, c0:c1]
        dark = cv2.inRange(patch, _ZERO3, self._legs_hi)  # every channel below legs_value_max
        if not cv2.countNonZero(dark) > self.cfg.max_dark_below * dark.size:
            return False
        mean = cv2.mean(patch, mask=dark)  # their mean colour: grey, or (a tree) green; averaged against noise
        hi, lo = max(mean[:3]), min(mean[:3])
        return hi <= 0.0 or hi - lo <= self.cfg.legs_saturation_max * hi

    def _terrain_sigma(self, distance_m: float) -> float:
        """Sigma of the snow's height at ``distance_m`` off the local plane z_S = 0 (bumps, slope changes)."""
        return self.cfg.height_sigma_m + distance_m * self._tilt

    def _ranges(self, geo: FrameGeometry, ray: tuple[float, float, float], g: float, h_px: float,
                size_scale: float = 1.0) -> tuple[float, float, float, float]:
        """(lam_size, lam, sigma, gap) along ``ray``: the range from the panel's apparent height, fused (inverse
        variance) with its elevation (the panel centre stands ``panel_bottom + panel_height / 2`` above the snow,
        which lies off the local plane by ``_terrain_sigma``), and how many sigmas the centre the size range
        places lies off that height (a skier-like distractor carries its colour lower than a panel does)."""
        cfg = self.cfg
        lam_s = self.gate.panel_height_m * g / h_px
        sig_s = size_scale * lam_s * 1.5 * cfg.pixel_sigma_px / h_px
        rz = ray[2]
        dz = self._center_height * geo.up[2] - geo.oz
        sig_z = math.hypot(self._terrain_sigma(lam_s), lam_s * self._sigma_theta)
        gap = abs(lam_s * rz - dz) / math.hypot(sig_z, sig_s * rz)
        w_s, w_e = 1.0 / (sig_s * sig_s), rz * rz / (sig_z * sig_z)
        lam = (lam_s * w_s + dz * rz / (sig_z * sig_z)) / (w_s + w_e)
        return lam_s, lam, 1.0 / math.sqrt(w_s + w_e), gap

    @staticmethod
    def _edge_ground(geo: FrameGeometry, u: float, v: float, depth: float, zcam: tuple[float, float, float],
                     height_m: float) -> Vec2:
        """Horizontal offsets of the foot, ``height_m`` below along gravity, of the point at pixel (u, v) and
        camera depth ``depth``."""
        r0, r1, r2 = geo.ray(u, v)
        cz = zcam[0] * r0 + zcam[1] * r1 + zcam[2] * r2
        mu = depth / cz if cz > 1e-6 else depth
        return geo.level(*geo.foot(geo.ox + mu * r0, geo.oy + mu * r1, geo.oz + mu * r2, height_m))

    # ---------------------------------------------------------------------------------------------
    def _pole(self, p: _Panel, side: PoleSide, geo: FrameGeometry) -> PoleDetection:
        ground = p.ground_left if side is PoleSide.LEFT else p.ground_right
        if side is PoleSide.UNKNOWN:
            ground = p.ground_center
        cx, cy = geo.level(geo.ox, geo.oy, geo.oz)
        dx, dy = ground[0] - cx, ground[1] - cy
        rng = math.hypot(dx, dy)
        across = max(self.cfg.lateral_sigma_m, rng * self._sigma_theta * 2.0)
        cov = _cov_along_across(dx, dy, max(p.sigma_lam, self.cfg.lateral_sigma_m), across)
        if side is not PoleSide.UNKNOWN and p.pole_side is side:
            base_px = p.base_px
        else:
            bu, bv, _ = geo.project(*geo.unlevel(ground[0], ground[1]))
            base_px = (bu, bv)
        return PoleDetection(side=side, ground_s_m=ground, cov_s_m2=cov, range_m=math.hypot(ground[0], ground[1]),
                             range_source=p.range_source, base_px=base_px, panel_box_px=self._box_without_pole(p, side),
                             panel_height_px=p.h_px, touches_border=p.touches_lr)

    def _box_without_pole(self, p: _Panel, side: PoleSide) -> PixelBox:
        """The panel's box without its pole's strip where the pole's side is known (at the left edge: a left
        pole), else the measured parallelogram's box."""
        if side is PoleSide.UNKNOWN:
            return p.box
        share = self.gate.pole_diameter_m / (self.gate.panel_width_m + self.gate.pole_diameter_m)
        return _panel_box(p.u, p.v, p.eu, p.ev, p.h_px, p.nu, p.nv, share if side is PoleSide.LEFT else -share)

    def _pair(self, panels: list[_Panel], geo: FrameGeometry,
              owner: dict[int, tuple[int | None, PoleSide]] | None = None) -> list[GateDetection]:
        """Pair same-colour panels into gates; a panel cut by the image border only vouches for its partner's
        side. Unpaired whole panels become one-pole detections. ``owner`` (when given) receives, by panel index,
        the index of the gate the panel went to and its pole's side (a cut panel that vouched: None and its
        side)."""
        if owner is None:
            owner = {}
        gate = self.gate
        cands: list[tuple[float, int, int, float]] = []
        for i, pi in enumerate(panels):
            for j, pj in enumerate(panels):
                if i == j or pi.color is not pj.color or (pi.touches_lr and pj.touches_lr):
                    continue
                # pi left of pj along the image "right" axis
                if (pj.u - pi.u) * pi.nu + (pj.v - pi.v) * pi.nv <= 0.0:
                    continue
                lx, ly = pi.ground_left
                rx, ry = pj.ground_right
                width = math.hypot(lx - rx, ly - ry)
                if not gate.min_width_m <= width <= gate.max_width_m:
                    continue
                ratio = pi.h_px / pj.h_px
                if not (0.5 <= ratio <= 2.0 or pi.touches_lr or pj.touches_lr):
                    continue
                cost = abs(width - gate.nominal_width_m) / gate.nominal_width_m + abs(math.log(ratio))
                cands.append((cost, i, j, width))
        cands.sort()
        used: set[int] = set()
        out: list[GateDetection] = []
        sides: dict[int, PoleSide] = {}
        for cost, i, j, width in cands:
            if i in used or j in used:
                continue
            used.add(i)
            used.add(j)
            if panels[j].touches_lr:
                sides[i] = PoleSide.LEFT
                owner[j] = (None, PoleSide.RIGHT)
                continue
            if panels[i].touches_lr:
                sides[j] = PoleSide.RIGHT
                owner[i] = (None, PoleSide.LEFT)
                continue
            owner[i], owner[j] = (len(out), PoleSide.LEFT), (len(out), PoleSide.RIGHT)
            pl = self._pole(panels[i], PoleSide.LEFT, geo)
            pr = self._pole(panels[j], PoleSide.RIGHT, geo)
            cx = 0.5 * (pl.ground_s_m[0] + pr.ground_s_m[0])
            cy = 0.5 * (pl.ground_s_m[1] + pr.ground_s_m[1])
            out.append(GateDetection(color=panels[i].color, extent=GateExtent.BOTH_POLES, poles=(pl, pr),
                                     center_s_m=(cx, cy), width_m=width, range_m=math.hypot(cx, cy),
                                     score=max(0.0, 1.0 - cost)))
        for i, p in enumerate(panels):
            if p.touches_lr or (i in used and i not in sides):
                continue
            side = sides.get(i, p.pole_side)
            owner[i] = (len(out), side)
            pole = self._pole(p, side, geo)
            half = 0.5 * gate.nominal_width_m
            if side is PoleSide.UNKNOWN:
                extent = GateExtent.ONE_POLE_UNKNOWN_SIDE
                center = pole.ground_s_m
            else:
                # the gate extends across the line of sight, toward the panel's free edge
                fx_, fy_ = (p.ground_right if side is PoleSide.LEFT else p.ground_left)
                ox, oy = pole.ground_s_m
                ddx, ddy = fx_ - ox, fy_ - oy
                n = math.hypot(ddx, ddy)
                if n < 1e-6:
                    ddx, ddy, n = 0.0, (-1.0 if side is PoleSide.LEFT else 1.0), 1.0
                center = (ox + half * ddx / n, oy + half * ddy / n)
                extent = GateExtent.LEFT_POLE if side is PoleSide.LEFT else GateExtent.RIGHT_POLE
            out.append(GateDetection(color=p.color, extent=extent, poles=(pole,), center_s_m=center,
                                     width_m=gate.nominal_width_m, range_m=math.hypot(*center), score=0.5))
        return out

    # ---------------------------------------------------------------------------------------------
    def _obstacles(self, hue: MatLike, sat: MatLike, val: MatLike, red: MatLike, blue: MatLike, image: U8Image,
                   geo: FrameGeometry) -> list[ObstacleDetection]:
        """Rocks (dark, unsaturated, squat, not under a gate colour) and trees (green), at half resolution."""
        # dark: below an absolute value, or a contrast below the row's mean (the snow at that distance)
        row_v = _row_means(val)
        dark_v = np.maximum(row_v * self._rock_keep, self._dark_v)
        # val <= dark_v (per row) for the integer values: val <= floor(dark_v), as one comparison with that image
        # (0 <= dark_v <= 255: the row means are, and rock_contrast_min and dark_value_max keep it below 255, so
        # the cast to uint8 is the floor)
        row_max = dark_v.astype(np.uint8)
        dark = _at_most_per_row(val, row_max)
        rock = cv2.bitwise_and(dark, cv2.threshold(sat, self._rock_s, 255, cv2.THRESH_BINARY_INV)[1])
        # green and saturated; or, away from those (a hazed tree: fog lowers the saturation, not the hue), green,
        # dark and less saturated
        green = _hue_band(hue, *self._green)
        if cv2.countNonZero(green):
            tree_strict = cv2.bitwise_and(green, cv2.threshold(sat, self._tree_s - 1, 255, cv2.THRESH_BINARY)[1])
            tree_hazy = cv2.bitwise_and(cv2.bitwise_and(green, dark),
                                        cv2.threshold(sat, self._tree_haze_s - 1, 255, cv2.THRESH_BINARY)[1])
            tree = cv2.bitwise_or(tree_strict, _minus_grown(tree_hazy, tree_strict))
            rock = cv2.subtract(rock, tree)  # and not a tree (0/255 masks)
            tree_box = _nonzero_box(tree)
        else:  # no green pixel (most frames without trees): no tree pixel either
            tree_strict = tree = green
            tree_box = None
        levels = _DarkLevels(row_v, dark_v, tree_strict)
        colored = cv2.bitwise_or(red, blue)
        out: list[ObstacleDetection] = []
        for kind, mask, box in ((ObstacleKind.ROCK, rock, _nonzero_box(rock)), (ObstacleKind.TREE, tree, tree_box)):
            for cnt in _external_contours(mask, box):
                det = self._obstacle(kind, cnt, mask, colored, image, geo, levels)
                if det is not None:
                    out.append(det)
        return out

    def _obstacle(self, kind: ObstacleKind, cnt: MatLike, mask: MatLike, colored: MatLike, image: U8Image,
                  geo: FrameGeometry, levels: _DarkLevels) -> ObstacleDetection | None:
        """One half-resolution blob of ``kind``'s colour to an obstacle on the snow, or None."""
        cfg = self.cfg
        x, y, w, h = cv2.boundingRect(cnt)
        if not self._obstacle_blob_ok(kind, cnt, colored, x, y, w, h, geo):
            return None
        cu, cv_ = 2.0 * x + w, 2.0 * y + h  # full-resolution box centre
        axes = _image_axes(geo, geo.ray(cu, cv_))
        if axes is None:
            return None
        hazed = kind is ObstacleKind.TREE and not cv2.countNonZero(levels.tree_strict[y:y + h, x:x + w])
        # (the rows' mean as ndarray.mean takes it, float32 sum over the count, without its wrappers)
        pixels = self._obstacle_pixels(kind, mask, image, (x, y, w, h), int(_amax(levels.dark_v[y:y + h])),
                                       float(np.add.reduce(levels.row_v[y:y + h]) / h), hazed)
        if pixels is None:
            return None
        ext = _obstacle_extent(geo, axes, *pixels)
        size_h = cfg.obstacle_height_m if kind is ObstacleKind.ROCK else cfg.tree_height_m
        rng = self._obstacle_range(ext, size_h, geo)
        if rng is None or not 0.0 < rng.d_m < cfg.max_range_m:
            return None
        if not self._obstacle_plausible(kind, ext, rng, cu, cv_, axes, colored):
            return None
        d_cam, radius = rng.d_m, rng.radius_m
        ox, oy = geo.level(geo.ox, geo.oy, geo.oz)
        cx, cy = ox + d_cam * rng.hx, oy + d_cam * rng.hy
        across = max(cfg.lateral_sigma_m, 2.0 * d_cam * self._sigma_theta) + 0.3 * radius
        xs, ys, x0, y0 = pixels  # the box of its own full-resolution pixels (inclusive, like the labels')
        box = PixelBox(float(x0 + _amin(xs)), float(y0 + _amin(ys)), float(x0 + _amax(xs)), float(y0 + _amax(ys)))
        return ObstacleDetection(kind=kind, box_px=box, ground_s_m=(cx, cy), radius_m=radius,
                                 cov_s_m2=_cov_along_across(rng.hx, rng.hy, rng.sigma_m + 0.3 * radius, across),
                                 range_m=math.hypot(cx, cy))

    def _obstacle_blob_ok(self, kind: ObstacleKind, cnt: MatLike, colored: MatLike, x: int, y: int, w: int, h: int,
                          geo: FrameGeometry) -> bool:
        """Whether the blob (box x, y, w, h) is big enough, its foot inside the image and on the snow within
        range, and, for a rock, no gate colour right on top (a skier-like distractor's legs; checked again in
        ``_obstacle_plausible``)."""
        cfg = self.cfg
        if 4 * w * h < cfg.min_obstacle_area_px or y + h >= colored.shape[0]:
            return False  # too small, or its foot is below the image
        if cv2.contourArea(cnt) * 4 < 0.5 * cfg.min_obstacle_area_px:
            return False
        if kind is ObstacleKind.ROCK and y >= 2 and cv2.countNonZero(colored[y - 2:y, x:x + w]):
            return False
        return bool(geo.at_height(geo.ray(2.0 * x + w, 2.0 * (y + h) - 0.5), 0.0) < cfg.max_range_m)

    def _obstacle_pixels(self, kind: ObstacleKind, mask: MatLike, image: U8Image, box: tuple[int, int, int, int],
                         value_max: int, snow_v: float,
                         hazed: bool) -> tuple[IndexArray, IndexArray, int, int] | None:
        """(columns, rows, patch left, patch top): the blob's (half-resolution ``box``) own full-resolution pixels
        of ``kind``'s colour in a patch around its box (``value_max``: the value at most of a dark pixel there); a
        rock's are those darker than half-way between its darkest pixel and the snow's value ``snow_v`` (half
        covered: its outline, whatever its contrast); a ``hazed`` tree's those green and dark at a lower saturation;
        None if fewer than 3."""
        x, y, w, h = box
        H, W = image.shape[:2]
        x0, y0 = max(0, 2 * x - 2), max(0, 2 * y - 2)
        x1, y1 = min(W, 2 * (x + w) + 2), min(H, 2 * (y + h) + 2)
        lo, hi = self._obstacle_hsv[kind]
        hsv = cv2.cvtColor(image[y0:y1, x0:x1], self._to_hsv)
        if kind is ObstacleKind.ROCK:
            sel = cv2.inRange(hsv, lo, np.array([hi[0], hi[1], value_max], np.uint8))
        elif hazed:
            sel = cv2.inRange(hsv, np.array([lo[0], self._tree_haze_s, 0], np.uint8),
                              np.array([hi[0], 255, value_max], np.uint8))
        else:
            sel = cv2.inRange(hsv, lo, hi)
        # only this blob's pixels (grown by one): a gate pole or another obstacle in the box does not count
        big = cv2.resize(mask[y:y + h, x:x + w], (2 * w, 2 * h), interpolation=cv2.INTER_NEAREST)
        own = cv2.dilate(cv2.copyMakeBorder(big, 2 * y - y0, y1 - 2 * (y + h), 2 * x - x0, x1 - 2 * (x + w),
                                            cv2.BORDER_CONSTANT, value=0), _KERNEL3)
        sel = cv2.bitwise_and(sel, own)
        if kind is ObstacleKind.ROCK and cv2.countNonZero(sel):
            v = cv2.extractChannel(hsv, 2)
            half = 0.5 * (cv2.minMaxLoc(v, mask=sel)[0] + snow_v)
            sel = cv2.bitwise_and(cv2.inRange(hsv, lo, np.array([hi[0], hi[1], int(half)], np.uint8)), own)
        ys, xs = sel.nonzero()
        if ys.size < 3:
            return None
        return xs, ys, x0, y0

    def _obstacle_range(self, ext: _Extent, size_h: float, geo: FrameGeometry) -> _ObstacleRange | None:
        """The distance from the apparent size of a dome or cone ``size_h`` tall, fused with the foot on the snow
        plane, which wins when the size is the outlier; the radius from the width. None where the size gives no
        distance or the foot's ray is vertical."""
        cfg = self.cfg
        tan_f, tan_t, w_ang = ext.tan_f, ext.tan_t, ext.w_ang
        # range from the apparent size, whatever the snow's height there: a dome or cone of height H and radius
        # r at horizontal distance D has its foot (the front of its base) at D - r and its apex at D, so with the
        # camera c above its base, (D - r) tan_f = c and D tan_t = c - H; with 2 r = w_ang D,
        # D = H / (tan_f - tan_t - w_ang tan_f / 2)
        den = tan_f - tan_t - 0.5 * w_ang * tan_f
        if not (den > 1e-6 and tan_f > 0.0):
            return None
        d_size = size_h / den
        # pixel noise at both ends, and the shape (heights vary) at 8 %
        sig_size = d_size * math.hypot(1.5 * cfg.pixel_sigma_px * 2.0 / max(ext.height_px, 1.0), 0.08)
        # the foot back-projected onto the local snow plane, off by the snow's height there
        foot = ext.foot
        lam_f = geo.at_height(foot, 0.0)
        fh = geo.level(foot[0], foot[1], foot[2])
        fhn = math.hypot(*fh)
        if fhn < 1e-9:
            return None
        hx, hy = fh[0] / fhn, fh[1] / fhn
        d_cam = d_size
        sig = sig_size
        radius = 0.5 * w_ang * d_size
        if math.isfinite(lam_f):
            d_plane = lam_f * fhn + radius
            sig_plane = self._terrain_sigma(d_plane) / tan_f + lam_f * self._sigma_theta * 2.0
            if abs(d_size - d_plane) > _SIZE_OUTLIER_SIGMAS * math.hypot(sig_size, sig_plane):
                # the size is the outlier (two obstacles merged in the image, one partly hidden): the snow plane's
                # error is bounded by the terrain
                d_cam, sig = d_plane, sig_plane
            else:
                w0, w1 = 1.0 / (sig_size * sig_size), 1.0 / (sig_plane * sig_plane)
                d_cam = (d_size * w0 + d_plane * w1) / (w0 + w1)
                sig = 1.0 / math.sqrt(w0 + w1)
            radius = 0.5 * w_ang * d_cam
        return _ObstacleRange(d_size=d_size, d_m=d_cam, sigma_m=sig, radius_m=radius, hx=hx, hy=hy)

    def _obstacle_plausible(self, kind: ObstacleKind, ext: _Extent, rng: _ObstacleRange, cu: float, cv_: float,
                            axes: _ImageAxes, colored: MatLike) -> bool:
        """Whether the size fits ``kind``: a rock 0.15-4 m wide, squat, with no gate colour above it (a skier-like
        distractor's legs under its jacket); a tree 0.2-5 m wide."""
        cfg = self.cfg
        height_px, width_px = ext.height_px, ext.width_px
        width_m = 2.0 * rng.radius_m
        if self.rejections is not None:
            self.rejections.append(f"{kind.value} d_size={rng.d_size:.2f} d={rng.d_m:.2f} w={width_m:.2f} "
                                   f"aspect={height_px / width_px:.2f}")
        if kind is not ObstacleKind.ROCK:
            return 0.2 <= width_m <= 5.0
        if not (0.15 <= width_m <= 4.0 and height_px <= cfg.rock_max_aspect * width_px):
            return False
        # a dark part under a gate colour is a skier-like distractor's legs, not a rock
        du, dv = axes.du, axes.dv
        tu, tv = int(0.5 * (cu + du * (0.5 * height_px + 3.0))), int(0.5 * (cv_ + dv * (0.5 * height_px + 3.0)))
        Hs, Ws = colored.shape
        if not (0 <= tv < Hs and 0 <= tu < Ws):
            return True
        return not cv2.countNonZero(colored[max(0, tv - 1):tv + 2, max(0, tu - 1):tu + 2])
