"""Gate and obstacle detector (OpenCV): one camera frame in, ``messages.Detections`` out.

Pipeline (DESIGN.md section 5). Blobs are found at half resolution (the frame 2x2-averaged: a quarter of
the pixels, half the noise) and measured on full-resolution patches, so the whole-frame work is a handful
of OpenCV calls and the per-blob work is plain floats:

1. HSV of the half-resolution frame; gate-colour masks: red (hue near 0 deg, both ends of the hue circle)
   and blue, each with saturation and value floors; dark and green masks for obstacles.
2. Contours of each gate mask. Cheap rejections first: area, the blob's top must look up at panel height
   within range, coarse size/elevation ranges. A near panel carries its pole as a thin appendage: an
   opening splits it off and gives the pole's side and foot pixel.
3. Sub-pixel measurement on the full-resolution patch: colour-excess weights (B - max(R, G) for blue,
   R - max(G, B) for red; linear in pixel coverage, signed so noise does not bias them) over the blob's
   support; weighted area and centroid are exact under anti-aliasing and blur, and the weighted second
   moments fit a parallelogram (the projected panel: height along the image of the S vertical, a sheared
   horizontal edge) plus an unknown isotropic blur.
4. Range along the centroid ray from the panel's apparent height (0.75 m), fused (inverse variance) with
   the ray's elevation (the panel centre is 1.375 m above the snow) and, where the pole's foot is seen,
   the foot back-projected onto the local snow plane z_S = 0. A panel whose size and elevation ranges
   disagree is not a panel (a skier-like distractor carries its colour lower than a panel does); nor is one
   standing on something dark when its ranges are doubtful (the distractor's dark lower half).
5. Pairing: two panels of one colour whose outer edges (the poles) stand a plausible gate width apart on
   the snow. A panel cut by the image border, or beside a bigger blob of the other colour (hidden in part),
   only vouches for its partner's side; unpaired whole panels become one-pole detections, their side from
   the pole appendage or from a cut partner, else UNKNOWN.
6. Obstacles: dark low-saturation blobs (rocks; squat, not under a gate colour) and green blobs (trees),
   their lowest point back-projected onto the snow, radius from the apparent width (half resolution).

Covariances grow with range: along the ray from the fused range variance, across it from the pixel noise.
Set ``rejections`` to a list to collect why blobs were dropped (debugging).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from cv2.typing import MatLike

from autoski.config import DetectorConfig, GateGeometryConfig
from perception.camera import FrameGeometry, PinholeCamera
from perception.messages import (
    CameraPose,
    Detections,
    GateColor,
    GateDetection,
    GateExtent,
    Mat2,
    ObstacleDetection,
    ObstacleKind,
    PixelBox,
    PoleDetection,
    PoleSide,
    RangeSource,
    Vec2,
)

U8Image = npt.NDArray[np.uint8]  # frames given to the detector

_KERNEL2 = np.ones((2, 2), np.uint8)
_KERNEL3 = np.ones((3, 3), np.uint8)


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


def _open2(mask: MatLike) -> MatLike:
    """2x2 opening without the one-pixel shift of ``cv2.morphologyEx`` with an even kernel."""
    return cv2.dilate(cv2.erode(mask, _KERNEL2, anchor=(0, 0)), _KERNEL2, anchor=(1, 1))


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


class GateDetector:
    """Detects gates (paired or one-pole) and obstacles in one RGB (or BGR) uint8 frame."""

    def __init__(self, camera: PinholeCamera, gate: GateGeometryConfig, cfg: DetectorConfig) -> None:
        self.camera = camera
        self.gate = gate
        self.cfg = cfg
        self._to_hsv = cv2.COLOR_RGB2HSV if cfg.input_order == "rgb" else cv2.COLOR_BGR2HSV
        self._rgb = cfg.input_order == "rgb"
        self._s_min = round(cfg.saturation_min * 255.0)
        self._v_min = round(cfg.value_min * 255.0)
        r = round(cfg.red_hue_max_deg / 2.0)
        self._not_red = (r + 1, 179 - r)  # OpenCV hue is 0..179 (degrees / 2)
        self._blue = (round(cfg.blue_hue_min_deg / 2.0), round(cfg.blue_hue_max_deg / 2.0))
        self._green = (round(cfg.tree_hue_min_deg / 2.0), round(cfg.tree_hue_max_deg / 2.0))
        sv_lo = (self._s_min, self._v_min)
        self._red_lo = (np.array([0, *sv_lo], np.uint8), np.array([r, 255, 255], np.uint8))
        self._red_hi = (np.array([180 - r, *sv_lo], np.uint8), np.array([180, 255, 255], np.uint8))
        self._blue_lo = np.array([self._blue[0], *sv_lo], np.uint8)
        self._blue_hi = np.array([self._blue[1], 255, 255], np.uint8)
        self._dark_v = round(cfg.dark_value_max * 255.0)
        self._rock_s = round(cfg.rock_saturation_max * 255.0)
        self._tree_s = round(cfg.tree_saturation_min * 255.0)
        self._sigma_theta = cfg.pixel_sigma_px / camera.fx_px
        self._center_height = gate.panel_bottom_m + 0.5 * gate.panel_height_m
        self.rejections: list[str] | None = None  # set to a list to collect why blobs were rejected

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
        small = cv2.resize(image, (W // 2, H // 2), interpolation=cv2.INTER_LINEAR)  # = 2x2 mean
        h, s, v = cv2.split(cv2.cvtColor(small, self._to_hsv))
        _, s_ok = cv2.threshold(s, self._s_min - 1, 255, cv2.THRESH_BINARY)
        _, v_ok = cv2.threshold(v, self._v_min - 1, 255, cv2.THRESH_BINARY)
        sv = cv2.bitwise_and(s_ok, v_ok)
        red = cv2.subtract(sv, cv2.inRange(h, *self._not_red))
        blue = cv2.bitwise_and(sv, cv2.inRange(h, *self._blue))
        _, dark = cv2.threshold(v, self._dark_v, 255, cv2.THRESH_BINARY_INV)
        panels: list[_Panel] = []
        for color, mask, other in ((GateColor.RED, red, blue), (GateColor.BLUE, blue, red)):
            contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            for cnt in contours:
                panel = self._panel(color, cnt, mask, other, image, dark, geo)
                if panel is not None:
                    panels.append(panel)
        gates = self._pair(panels, geo)
        obstacles = self._obstacles(h, s, dark, cv2.bitwise_or(red, blue), geo)
        return Detections(t_s=t_s, camera=camera_pose, gates=tuple(gates), obstacles=tuple(obstacles))

    def _reject(self, reason: str) -> _Panel | None:
        """None, noting why when ``rejections`` collects."""
        if self.rejections is not None:
            self.rejections.append(reason)
        return None

    # ---------------------------------------------------------------------------------------------
    def _panel(self, color: GateColor, cnt: MatLike, mask: MatLike, other: MatLike,
               image: U8Image, dark: MatLike, geo: FrameGeometry) -> _Panel | None:
        """One half-resolution blob to a panel measured at full resolution, or None (reason in ``rejections``)."""
        cfg = self.cfg
        x, y, w, h = cv2.boundingRect(cnt)
        if 4 * w * h < cfg.min_panel_area_px:
            return self._reject("area")
        Hs, Ws = mask.shape
        if y <= 0 or y + h >= Hs:
            return self._reject("cut top/bottom")  # cut at the top or bottom: height unknown
        touches_left, touches_right = x <= 0, x + w >= Ws
        # a panel of the other colour right beside it may hide part of it: then, like a panel cut by the image
        # border, it only vouches for its partner's side
        occluded = False
        if cv2.countNonZero(other[max(0, y - 1):y + h + 1, max(0, x - 1):x + w + 1]):
            r = max(w, h)  # the neighbour hides it if it is the bigger (nearer) one
            near = cv2.countNonZero(other[max(0, y - r):y + h + r, max(0, x - r):x + w + r])
            occluded = near > cv2.countNonZero(mask[y:y + h, x:x + w])
        touches_lr = touches_left or touches_right or occluded
        # coarse: the box's upper part (a near panel's blob may carry its pole below) must look up at a panel's
        # height within range
        ray = geo.ray(2.0 * x + w - 0.5, 2.0 * y + h - 0.5)
        if not geo.at_height(ray, self._center_height) < 2.0 * cfg.max_range_m:
            return self._reject("coarse elevation")
        gu, gv = geo.image_direction(geo.ox + ray[0], geo.oy + ray[1], geo.oz + ray[2], 0.0, 0.0, 1.0)
        g = math.hypot(gu, gv)
        if g < 1e-9:
            return self._reject("vertical")
        du, dv = gu / g, gv / g  # "up" in the image
        nu, nv = -dv, du  # "right" in the image
        core = mask[y:y + h, x:x + w]
        if cv2.countNonZero(core) < 2:
            return self._reject("area")
        # a near panel carries its pole as a thin appendage: an opening splits it off
        pole_side, base_u, base_v = PoleSide.UNKNOWN, math.nan, math.nan
        k = int(0.22 * math.sqrt(w * h)) | 1  # odd: an even kernel would shift the patch
        if k >= 3:
            opened = cv2.morphologyEx(core, cv2.MORPH_OPEN, np.ones((k, k), np.uint8))
            pole = cv2.subtract(core, opened)
            n_pole = cv2.countNonZero(pole)
            if n_pole >= 2 and cv2.countNonZero(opened) >= 4 * n_pole:
                mo = cv2.moments(opened, True)
                mp = cv2.moments(pole, True)
                cu, cv_ = mo["m10"] / mo["m00"], mo["m01"] / mo["m00"]
                side_off = (mp["m10"] / mp["m00"] - cu) * nu + (mp["m01"] / mp["m00"] - cv_) * nv
                ys, xs = np.nonzero(pole)
                down = -((xs - cu) * du + (ys - cv_) * dv)
                i = int(np.argmax(down))
                size = math.sqrt(mo["m00"])
                core = opened
                if float(down[i]) > 1.1 * size and abs(side_off) > 0.2 * size:
                    pole_side = PoleSide.LEFT if side_off < 0 else PoleSide.RIGHT
                    base_u, base_v = 2.0 * (x + float(xs[i])) + 0.5, 2.0 * (y + float(ys[i])) + 1.5
        # coarse ranges from the half-resolution blob: drop far blobs and skier-like distractors cheaply
        mc = cv2.moments(core, True)
        if mc["m00"] >= 4:
            cu_, cv2_ = 2.0 * (x + mc["m10"] / mc["m00"]) + 0.5, 2.0 * (y + mc["m01"] / mc["m00"]) + 0.5
            c_dd = 4.0 * (du * du * mc["mu20"] + 2 * du * dv * mc["mu11"] + dv * dv * mc["mu02"]) / mc["m00"]
            coarse = self._ranges(geo, geo.ray(cu_, cv2_), g, math.sqrt(12.0 * c_dd + 4.0))
            if coarse is None or coarse[4] > 2.0 * cfg.range_consistency or coarse[0] > 1.5 * cfg.max_range_m:
                return self._reject("coarse range")
        measured = self._measure(color, image, core, x, y, du, dv, nu, nv)
        if measured is None:
            return self._reject("measure")
        u, v, h_px, a, b, _area = measured
        if not touches_lr:
            aspect = h_px / a
            if not cfg.min_aspect <= aspect <= cfg.max_aspect:
                return self._reject("shape")
        elif h_px / a < 0.5 * cfg.min_aspect:
            return self._reject("shape (cut)")
        ray = geo.ray(u, v)
        ranges = self._ranges(geo, ray, g, h_px)
        if ranges is None:
            return self._reject("below panel height")
        lam_s, sig_s, lam_e, sig_e, gap = ranges
        if self.rejections is not None:
            self.rejections.append(f"lam_s={lam_s:.2f} lam_e={lam_e:.2f}")
        if gap > cfg.range_consistency * (0.7 if touches_lr else 1.0):
            return self._reject("range inconsistent")  # not a panel at panel height (e.g. a skier-like distractor)
        if touches_lr:
            lam, sig = lam_e, sig_e  # a cut panel's size says little; its centroid still sits at mid-height
        else:
            w_s, w_e = 1.0 / (sig_s * sig_s), 1.0 / (sig_e * sig_e)
            lam = (lam_s * w_s + lam_e * w_e) / (w_s + w_e)
            sig = 1.0 / math.sqrt(w_s + w_e)
        # standing on something dark (a distractor's lower half) with a doubtful range: not a panel
        hw = max(1, int(0.12 * a))  # half resolution
        hh = max(1, int(0.08 * h_px))
        iu, iv = int(0.5 * (u - du * 0.75 * h_px)), int(0.5 * (v - dv * 0.75 * h_px))
        if (gap > 0.5 * cfg.range_consistency and iv - hh >= 0 and iv + hh < Hs and iu - hw >= 0
                and iu + hw < Ws):
            below_dark = cv2.mean(dark[iv - hh:iv + hh + 1, iu - hw:iu + hw + 1])[0] / 255.0
            if below_dark > cfg.max_dark_below:
                return self._reject("dark below")
        range_source = RangeSource.PANEL
        if pole_side is not PoleSide.UNKNOWN:
            base_ray = geo.ray(base_u, base_v)
            lam_b = geo.at_height(base_ray, 0.0)
            if math.isfinite(lam_b):
                # the foot's depth predicts the panel's depth; fuse it as a range along the centroid ray
                zc = (geo.r[2] * ray[0] + geo.r[5] * ray[1] + geo.r[8] * ray[2])
                zb = (geo.r[2] * base_ray[0] + geo.r[5] * base_ray[1] + geo.r[8] * base_ray[2])
                lam_from_base = lam_b * zb / zc
                sin_b = abs(base_ray[2])
                sig_b = math.hypot(lam_b * lam_b / max(geo.oz, 1e-3) * 2.0 * self._sigma_theta,
                                   cfg.height_sigma_m / max(sin_b, 1e-3))
                w0, w1 = 1.0 / (sig * sig), 1.0 / (sig_b * sig_b)
                lam = (lam * w0 + lam_from_base * w1) / (w0 + w1)
                sig = 1.0 / math.sqrt(w0 + w1)
                range_source = RangeSource.POLE_BASE
        if not lam < cfg.max_range_m:
            return self._reject("range")
        pc = geo.point(ray, lam)
        zcam = (geo.r[2], geo.r[5], geo.r[8])
        depth = lam * (zcam[0] * ray[0] + zcam[1] * ray[1] + zcam[2] * ray[2])
        if depth <= 0.1:
            return self._reject("depth")
        eu = 0.5 * (a * nu + b * du)
        ev = 0.5 * (a * nv + b * dv)
        ground_left = self._edge_ground(geo, u - eu, v - ev, depth, zcam)
        ground_right = self._edge_ground(geo, u + eu, v + ev, depth, zcam)
        if pole_side is PoleSide.UNKNOWN:
            bu_, bv_, _ = geo.project(pc[0], pc[1], 0.0)
            base_px = (bu_, bv_)
        else:
            base_px = (base_u, base_v)
        box = PixelBox(2.0 * x, 2.0 * y, 2.0 * (x + w) - 1.0, 2.0 * (y + h) - 1.0)
        return _Panel(color, u, v, nu, nv, eu, ev, h_px, box, touches_lr, touches_left, touches_right, lam, sig,
                      depth, ground_left, ground_right, (pc[0], pc[1]), pole_side, base_px, range_source,
                      math.hypot(pc[0], pc[1]))

    def _measure(self, color: GateColor, image: U8Image, core: MatLike, x: int, y: int, du: float, dv: float,
                 nu: float, nv: float) -> tuple[float, float, float, float, float, float] | None:
        """Sub-pixel panel geometry from full-resolution colour-excess weights (B - max(R, G) for blue,
        R - max(G, B) for red; linear in pixel coverage) over the blob's support.

        Weighted moments: the area and centroid are exact under anti-aliasing and blur; the covariance is the
        parallelogram's plus an unknown isotropic blur c. With (a, b) the horizontal edge in the (n, d) basis
        and h the height along d: S_nn = a^2/12 + c, S_nd = a b / 12, S_dd = (b^2 + h^2)/12 + c, area = h a,
        which solves for a^2 in closed form. Returns (u, v, h_px, a_px, b_px, area_px2)."""
        H, W = image.shape[:2]
        x0, y0 = max(0, 2 * x - 3), max(0, 2 * y - 3)
        x1, y1 = min(W, 2 * (x + core.shape[1]) + 3), min(H, 2 * (y + core.shape[0]) + 3)
        c0, c1, c2 = cv2.split(image[y0:y1, x0:x1])
        r_, g_, b_ = (c0, c1, c2) if self._rgb else (c2, c1, c0)
        # signed (16-bit) so that noise around zero is not clipped into a bias
        if color is GateColor.RED:
            excess = cv2.subtract(r_, cv2.max(g_, b_), dtype=cv2.CV_16S)
        else:
            excess = cv2.subtract(b_, cv2.max(r_, g_), dtype=cv2.CV_16S)
        big = cv2.resize(core, (2 * core.shape[1], 2 * core.shape[0]), interpolation=cv2.INTER_NEAREST)
        full = np.zeros((y1 - y0, x1 - x0), np.uint8)
        full[2 * y - y0:2 * y - y0 + big.shape[0], 2 * x - x0:2 * x - x0 + big.shape[1]] = big
        inner = cv2.erode(full, _KERNEL3)
        support = cv2.dilate(full, _KERNEL3)
        if cv2.countNonZero(inner) < 2:
            inner = full
        level = cv2.mean(excess, mask=inner)[0]
        outside = cv2.bitwise_not(support)
        bg = cv2.mean(excess, mask=outside)[0] if cv2.countNonZero(outside) else 0.0
        bg = min(bg, 0.25 * level)
        span = level - bg
        if span < 12.0:
            return None
        # moments of (excess - bg) over the support: those of the masked excess minus bg times the support's
        me = cv2.moments(cv2.bitwise_and(excess, excess, mask=support))
        ms = cv2.moments(support, True)
        m00 = me["m00"] - bg * ms["m00"]
        if m00 <= 0.0:
            return None
        mu, mv = (me["m10"] - bg * ms["m10"]) / m00, (me["m01"] - bg * ms["m01"]) / m00
        cuu = (me["m20"] - bg * ms["m20"]) / m00 - mu * mu
        cvv = (me["m02"] - bg * ms["m02"]) / m00 - mv * mv
        cuv = (me["m11"] - bg * ms["m11"]) / m00 - mu * mv
        area = m00 / span
        u, v = x0 + mu, y0 + mv
        s_nn = nu * nu * cuu + 2 * nu * nv * cuv + nv * nv * cvv
        s_dd = du * du * cuu + 2 * du * dv * cuv + dv * dv * cvv
        s_nd = nu * du * cuu + (nu * dv + nv * du) * cuv + nv * dv * cvv
        diff = 12.0 * (s_dd - s_nn)
        q = 144.0 * s_nd * s_nd + area * area
        a2 = 0.5 * (-diff + math.sqrt(diff * diff + 4.0 * q))
        if a2 <= 0.25:
            return None
        a = math.sqrt(a2)
        return u, v, area / a, a, 12.0 * s_nd / a, area

    def _ranges(self, geo: FrameGeometry, ray: tuple[float, float, float], g: float,
                h_px: float) -> tuple[float, float, float, float, float] | None:
        """(lam_size, sigma, lam_elevation, sigma, relative gap) along ``ray``; None when the ray never reaches
        the panel centre's height."""
        cfg = self.cfg
        lam_s = self.gate.panel_height_m * g / h_px
        sig_s = lam_s * 1.5 * cfg.pixel_sigma_px / h_px
        lam_e = geo.at_height(ray, self._center_height)
        if not math.isfinite(lam_e):
            return None
        dz = self._center_height - geo.oz
        sin_e = abs(ray[2])
        cos_e = math.sqrt(max(0.0, 1.0 - sin_e * sin_e))
        sig_e = math.hypot(lam_e * lam_e * cos_e / abs(dz) * self._sigma_theta, cfg.height_sigma_m / sin_e)
        return lam_s, sig_s, lam_e, sig_e, abs(lam_s - lam_e) / lam_s

    @staticmethod
    def _edge_ground(geo: FrameGeometry, u: float, v: float, depth: float,
                     zcam: tuple[float, float, float]) -> Vec2:
        r = geo.ray(u, v)
        cz = zcam[0] * r[0] + zcam[1] * r[1] + zcam[2] * r[2]
        mu = depth / cz if cz > 1e-6 else depth
        return (geo.ox + mu * r[0], geo.oy + mu * r[1])

    # ---------------------------------------------------------------------------------------------
    def _pole(self, p: _Panel, side: PoleSide, geo: FrameGeometry) -> PoleDetection:
        ground = p.ground_left if side is PoleSide.LEFT else p.ground_right
        if side is PoleSide.UNKNOWN:
            ground = p.ground_center
        dx, dy = ground[0] - geo.ox, ground[1] - geo.oy
        rng = math.hypot(dx, dy)
        across = max(self.cfg.lateral_sigma_m, rng * self._sigma_theta * 2.0)
        cov = _cov_along_across(dx, dy, max(p.sigma_lam, self.cfg.lateral_sigma_m), across)
        if side is not PoleSide.UNKNOWN and p.pole_side is side:
            base_px = p.base_px
        else:
            bu, bv, _ = geo.project(ground[0], ground[1], 0.0)
            base_px = (bu, bv)
        return PoleDetection(side=side, ground_s_m=ground, cov_s_m2=cov, range_m=math.hypot(ground[0], ground[1]),
                             range_source=p.range_source, base_px=base_px, panel_box_px=p.box,
                             panel_height_px=p.h_px, touches_border=p.touches_lr)

    def _pair(self, panels: list[_Panel], geo: FrameGeometry) -> list[GateDetection]:
        """Pair same-colour panels into gates; a panel cut by the image border only vouches for its partner's
        side. Unpaired whole panels become one-pole detections."""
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
                continue
            if panels[i].touches_lr:
                sides[j] = PoleSide.RIGHT
                continue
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
    def _obstacles(self, h: MatLike, s: MatLike, dark: MatLike, colored: MatLike,
                   geo: FrameGeometry) -> list[ObstacleDetection]:
        """Rocks (dark, unsaturated, squat, not under a gate colour) and trees (green), at half resolution."""
        _, low_s = cv2.threshold(s, self._rock_s, 255, cv2.THRESH_BINARY_INV)
        rock = cv2.bitwise_and(dark, low_s)
        _, tree_s = cv2.threshold(s, self._tree_s - 1, 255, cv2.THRESH_BINARY)
        tree = cv2.bitwise_and(cv2.inRange(h, *self._green), tree_s)
        out: list[ObstacleDetection] = []
        for kind, mask in ((ObstacleKind.ROCK, rock), (ObstacleKind.TREE, tree)):
            contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            for cnt in contours:
                det = self._obstacle(kind, cnt, colored, geo)
                if det is not None:
                    out.append(det)
        return out

    def _obstacle(self, kind: ObstacleKind, cnt: MatLike, colored: MatLike,
                  geo: FrameGeometry) -> ObstacleDetection | None:
        cfg = self.cfg
        x, y, w, h = cv2.boundingRect(cnt)
        Hs, Ws = colored.shape
        if 4 * w * h < cfg.min_obstacle_area_px or y + h >= Hs:
            return None  # too small, or its foot is below the image
        if cv2.contourArea(cnt) * 4 < 0.5 * cfg.min_obstacle_area_px:
            return None
        if not geo.at_height(geo.ray(2.0 * x + w, 2.0 * (y + h) - 0.5), 0.0) < cfg.max_range_m:
            return None  # the foot is not on the snow within range
        cu, cv_ = 2.0 * x + w, 2.0 * y + h  # full-resolution box centre
        ray = geo.ray(cu, cv_)
        gu, gv = geo.image_direction(geo.ox + ray[0], geo.oy + ray[1], geo.oz + ray[2], 0.0, 0.0, 1.0)
        g = math.hypot(gu, gv)
        if g < 1e-9:
            return None
        du, dv = gu / g, gv / g
        pts = cnt.reshape(-1, 2) * 2.0 + 0.5  # full-resolution pixel centres
        proj = pts @ np.array([[du, -dv], [dv, du]])  # columns: up, side
        up, side = proj[:, 0], proj[:, 1]
        i_lo = int(np.argmin(up))
        lo = float(up[i_lo])
        bu, bv = float(pts[i_lo, 0]) - du, float(pts[i_lo, 1]) - dv  # the contour runs on the blob
        height_px = float(up.max()) - lo + 2.0
        width_px = float(side.max() - side.min()) + 2.0
        base_ray = geo.ray(bu, bv)
        lam = geo.at_height(base_ray, 0.0)
        if not lam < cfg.max_range_m:
            return None
        gx, gy = geo.ox + lam * base_ray[0], geo.oy + lam * base_ray[1]
        hx, hy = base_ray[0], base_ray[1]
        hn = math.hypot(hx, hy)
        if hn < 1e-9:
            return None
        hx, hy = hx / hn, hy / hn
        lat = geo.image_direction(gx, gy, 0.0, -hy, hx, 0.0)
        ver = geo.image_direction(gx, gy, 0.0, 0.0, 0.0, 1.0)
        width_m = width_px / max(math.hypot(*lat), 1e-9)
        height_m = height_px / max(math.hypot(*ver), 1e-9)
        if kind is ObstacleKind.ROCK:
            if not (0.1 <= height_m <= 2.5 * cfg.obstacle_height_m and 0.15 <= width_m <= 4.0
                    and height_m <= 1.5 * width_m):
                return None
            # a dark part under a gate colour is a skier-like distractor's legs, not a rock
            tu, tv = int(0.5 * (cu + du * (0.5 * height_px + 3.0))), int(0.5 * (cv_ + dv * (0.5 * height_px + 3.0)))
            if 0 <= tv < Hs and 0 <= tu < Ws and colored[max(0, tv - 1):tv + 2, max(0, tu - 1):tu + 2].any():
                return None
        elif not (0.5 <= height_m <= 6.0 and 0.2 <= width_m <= 5.0):
            return None
        radius = 0.5 * width_m
        cx, cy = gx + radius * hx, gy + radius * hy
        sin_b = max(abs(base_ray[2]), 1e-3)
        along = math.hypot(cfg.height_sigma_m / sin_b, lam * lam / max(geo.oz, 1e-3) * 2.0 * self._sigma_theta)
        across = max(cfg.lateral_sigma_m, 2.0 * lam * self._sigma_theta) + 0.3 * radius
        box = PixelBox(2.0 * x, 2.0 * y, 2.0 * (x + w) - 1.0, 2.0 * (y + h) - 1.0)
        return ObstacleDetection(kind=kind, box_px=box, ground_s_m=(cx, cy), radius_m=radius,
                                 cov_s_m2=_cov_along_across(hx, hy, along + 0.3 * radius, across),
                                 range_m=math.hypot(cx, cy))
