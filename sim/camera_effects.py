"""The image side of the conditions (``sim.conditions``): fog, falling snow and the camera's own defects applied to
a rendered frame, in this order, by ``ImageEffects.process``.

Laws and models:

- Fog, Koschmieder's law: a pixel whose ray meets the scene at the distance d (the depth along the optical axis
  times the ray's length factor sqrt(1 + ((u - cx)/fx)^2 + ((v - cy)/fy)^2), precomputed per pixel) keeps the
  transmission t = exp(-beta d) of its radiance and takes the rest from the airlight A: I = I0 t + A (1 - t),
  beta = 3.912 / visibility (``Fog.extinction_per_m``), so that a black object at the visibility distance keeps
  2 % contrast against the airlight. Sky pixels (depth at the far plane) are at d = infinity: pure airlight.
- Snowfall: round(density x 4/3 pi R^3) flakes in a sphere of radius R (``Snowfall.radius_m``) around the camera,
  each falling at ``fall_speed_mps`` and drifting with the wind plus its own seeded velocity jitter (standard
  deviation ``FLAKE_JITTER`` of the fall speed, per axis). A flake that leaves the sphere re-enters it where the
  air flows in relative to the camera (a point drawn uniformly on the sphere's cross-section across the relative
  velocity, projected onto the upstream hemisphere and advanced by a uniform share of this frame's travel: the
  entry points of a uniform flow), so that the density stays uniform. A flake at depth Z is drawn as a soft white
  disc of fx D / Z pixels (D its diameter); below ``BIG_FLAKE_PX`` it is splatted bilinearly with its disc's area
  as coverage (alpha), larger ones as an anti-aliased disc with a soft rim. Every pixel is tested against the
  depth buffer (a flake behind the scene is not drawn), flakes are fogged like the scene (a flake at distance d
  shows I = white t + A (1 - t)) and, with ``exposure_time_s`` > 0, streaked along their image motion during the
  exposure from their velocity relative to the camera (the camera's rotation blurs them with the whole image).
- Camera: the exposure gain is 2^exposure_bias_ev times, with ``auto_exposure``, an automatic gain that holds the
  frame's mean luminance (Rec. 709 weights, vignetting included) at
  ``auto_exposure_target``: it follows the holding gain with a first-order lag of time constant
  ``auto_exposure_time_s`` (the first frame starts at the holding gain; clamped to ``AUTO_GAIN_RANGE``; frames
  dropped are not metered). Vignetting multiplies the brightness by 1 - vignetting (r / r_corner)^2, r from the
  image centre (a precomputed map, applied in the same multiply as the gain). Motion blur: a line kernel of the
  image motion the angular rate causes during the exposure centred on the frame's instant, (du, dv) =
  (-fx w_y, fy w_x) T (roll is ignored: it blurs the image's edges only), applied with ``cv2.filter2D`` when
  longer than ``MIN_BLUR_PX``; for speed it follows the vignetting (both linear: they commute up to the map's
  variation over the kernel, below 1e-3). Noise: signal-dependent Gaussian of variance
  read_noise^2 + shot_noise I, I the signal in 0..1 after the gain, drawn from a bank of standard-normal numbers
  (``NOISE_BANK_FRAMES`` frames of them, drawn once at construction) at a seeded random offset and sign per
  frame: within a frame every sample is independent, frames are shifted copies of one stream. Then the frame is
  rounded and clipped to uint8, compressed as JPEG at ``jpeg_quality`` with the chroma subsampling
  ``jpeg_chroma`` (``cv2.imencode``/``imdecode``; 4:2:2 by default, as MJPEG camera streams) and
  dropped with ``drop_probability``; the drop is drawn first every frame, so the stream of draws stays aligned.

Every draw comes from the generator given (no global state): the same seed and the same inputs give the same
bits. All image arithmetic is in float32 in preallocated buffers. With no effect on (``Conditions.image_effects``
false) ``process`` returns the input array itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import cv2
import numpy as np
from numpy.typing import NDArray

from autoski.foundation.records import CameraConfig
from sim.conditions import Conditions

F32 = np.float32
SKY_DEPTH_FRACTION = 0.999  # depth at or beyond this share of the far plane: nothing was hit (sky)
LUMA_WEIGHTS = (0.2126, 0.7152, 0.0722)  # Rec. 709
AUTO_GAIN_RANGE = (0.25, 4.0)
MIN_BLUR_PX = 0.5
NOISE_BANK_FRAMES = 3
FLAKE_JITTER = 0.2  # per-flake velocity jitter, per axis, of the fall speed (floor: FLAKE_JITTER_MIN_MPS)
FLAKE_JITTER_MIN_MPS = 0.05
BIG_FLAKE_PX = 2.0  # flakes at least this wide are drawn as discs, smaller ones splatted
FLAKE_RIM = 0.3  # width of a big flake's soft rim, of its radius (at least one pixel)
MAX_STREAK_SAMPLES = 24  # positions a flake is drawn at along its streak, at most
CULL_MARGIN_PX = 7.0  # flakes centred up to this far outside the image are drawn (the big ones reach in)
_IMREAD_COLOR_RGB: int | None = getattr(cv2, "IMREAD_COLOR_RGB", None)


_JPEG_SAMPLING = {"420": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_420, "422": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422,
                  "444": cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444}


class FrameStatus(Enum):
    DELIVERED = "delivered"
    DROPPED = "dropped"


def _zeros3() -> NDArray[np.float64]:
    return np.zeros(3)


def _zeros2() -> NDArray[np.float64]:
    return np.zeros(2)


@dataclass(frozen=True)
class RenderedFrame:
    """A frame as the scene rendered it, with what the effects need to know about the moment."""

    rgb: NDArray[np.uint8]  # (H, W, 3)
    depth_m: NDArray[np.float32]  # (H, W) along the optical axis; the far plane where nothing was hit (sky)
    position_w: NDArray[np.float64]  # (3,) the optical centre in W
    rotation_w: NDArray[np.float64]  # (3, 3) columns: optical x right, y down, z forward, in W
    angular_rate_c: NDArray[np.float64] = field(default_factory=_zeros3)  # (3,) the camera's, in its frame, rad/s
    wind_w: NDArray[np.float64] = field(default_factory=_zeros2)  # (2,) the air's horizontal velocity in W, m/s
    t_s: float = 0.0
    dt_s: float = 0.0  # since the previous frame


@dataclass(frozen=True)
class ProcessedFrame:
    """What the camera delivers: the image, or None when the frame was dropped; and the exposure gain used."""

    rgb: NDArray[np.uint8] | None
    status: FrameStatus
    exposure_gain: float

    @property
    def dropped(self) -> bool:
        return self.status is FrameStatus.DROPPED


def angular_rate_c(r_prev: NDArray[np.float64], r_cur: NDArray[np.float64], dt_s: float) -> NDArray[np.float64]:
    """The camera's angular velocity (rad/s, optical frame) that turns the rotation ``r_prev`` into ``r_cur`` (camera
    to world) in ``dt_s``: the axis times the angle of the relative rotation (the axis is the same in both frames),
    over ``dt_s``. Small and moderate angles; zero when ``dt_s`` is not positive."""
    if dt_s <= 0.0:
        return np.zeros(3)
    rel = r_prev.T @ r_cur
    angle = math.acos(max(-1.0, min(1.0, (float(np.trace(rel)) - 1.0) / 2.0)))
    axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
    s = math.sin(angle)
    return axis * (0.5 if s < 1e-9 else angle / (2.0 * s)) / dt_s


def ray_length_factor(camera: CameraConfig) -> NDArray[np.float32]:
    """(H, W) the distance along each pixel's ray per metre of depth along the optical axis."""
    u = (np.arange(camera.width_px, dtype=np.float64) - camera.cx_px) / camera.fx_px
    v = (np.arange(camera.height_px, dtype=np.float64) - camera.cy_px) / camera.fy_px
    return np.sqrt(1.0 + v[:, None] ** 2 + u[None, :] ** 2).astype(F32)


def vignetting_map(camera: CameraConfig, vignetting: float) -> NDArray[np.float32]:
    """(H, W) 1 - vignetting (r / r_corner)^2, r from the image centre, r_corner its distance to a corner pixel."""
    w, h = camera.width_px, camera.height_px
    x = np.arange(w, dtype=np.float64) - 0.5 * (w - 1)
    y = np.arange(h, dtype=np.float64) - 0.5 * (h - 1)
    r2 = (y[:, None] ** 2 + x[None, :] ** 2) / (0.25 * ((w - 1) ** 2 + (h - 1) ** 2))
    return (1.0 - vignetting * r2).astype(F32)


def line_kernel(du_px: float, dv_px: float) -> NDArray[np.float32]:
    """A normalised kernel spreading a point uniformly along the segment (du, dv) centred on it (bilinear)."""
    length = math.hypot(du_px, dv_px)
    n = max(2, math.ceil(4.0 * length) + 1)
    half_w = math.floor(0.5 * abs(du_px)) + 1
    half_h = math.floor(0.5 * abs(dv_px)) + 1
    s = np.linspace(-0.5, 0.5, n)
    x = half_w + s * du_px
    y = half_h + s * dv_px
    x0 = np.floor(x).astype(np.int64)
    y0 = np.floor(y).astype(np.int64)
    fx, fy = x - x0, y - y0
    kw, kh = 2 * half_w + 1, 2 * half_h + 1
    idx = np.concatenate([y0 * kw + x0, y0 * kw + x0 + 1, (y0 + 1) * kw + x0, (y0 + 1) * kw + x0 + 1])
    wts = np.concatenate([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy])
    k = np.bincount(idx, wts, minlength=kw * kh).reshape(kh, kw)
    # trim all-zero borders symmetrically (the kernel is point-symmetric about its centre)
    while k.shape[0] > 1 and not k[0].any() and not k[-1].any():
        k = k[1:-1]
    while k.shape[1] > 1 and not k[:, 0].any() and not k[:, -1].any():
        k = k[:, 1:-1]
    out: NDArray[np.float32] = (k / k.sum()).astype(F32)
    return out


class ImageEffects:
    """Fog, falling snow and the camera's defects applied to a rendered frame, in this order. State: the
    auto-exposure gain, the snowflakes, a bank of noise. Every draw from the generator given (no global state):
    the same generator seed and the same inputs give the same bits."""

    def __init__(self, conditions: Conditions, camera: CameraConfig, rng: np.random.Generator) -> None:
        self.conditions = conditions
        self.camera = camera
        self._rng = rng
        self._active = conditions.image_effects
        h, w = camera.height_px, camera.width_px
        self._shape = (h, w, 3)
        ce = conditions.camera
        self._ce = ce
        # fog
        beta = conditions.fog.extinction_per_m
        self._fog = beta > 0.0
        self._beta = beta
        self._airlight = np.array(conditions.fog.airlight, dtype=np.float64) * 255.0
        self._sky_depth = F32(SKY_DEPTH_FRACTION * camera.far_m)
        if self._fog:
            self._neg_beta_ray = (-beta * ray_length_factor(camera)).astype(F32)
            self._air_img = np.empty(self._shape, F32)
            self._air_img[:] = self._airlight.astype(F32)
            self._trans = np.empty((h, w), F32)
            self._one_minus_trans = np.empty((h, w), F32)
        # snowfall
        sf = conditions.snowfall
        self._snow = sf.density_per_m3 > 0.0
        self._n_flakes = round(sf.density_per_m3 * 4.0 / 3.0 * math.pi * sf.radius_m**3) if self._snow else 0
        self._radius = sf.radius_m
        self._flake_d = sf.flake_diameter_mm * 1e-3
        self._rel = np.zeros((3, 0), F32)  # flakes relative to the camera, W's axes, one row per axis
        self._jitter = np.zeros((3, 0), F32)
        self._step = np.zeros((3, 0), F32)
        self._col = np.zeros((3, 1), F32)  # a column: the flakes' common step relative to the camera
        self._base = (0.0, 0.0, -sf.fall_speed_mps)
        self._v_cam = (0.0, 0.0, 0.0)
        self._last_pos: tuple[float, float, float] | None = None
        if self._snow:
            self._rel = self._uniform_in_sphere(self._n_flakes)
            sigma = max(FLAKE_JITTER * sf.fall_speed_mps, FLAKE_JITTER_MIN_MPS)
            self._jitter = (sigma * rng.standard_normal((3, self._n_flakes))).astype(F32)
            self._step = np.empty_like(self._jitter)
            self._pixel_max = np.array([w - 1, h - 1, w - 1, h - 1], np.int64)[:, None]
            self._flake_acc = np.zeros(h * w, F32)  # float32 like the coverages: np.add.at's fast path
            self._flake_acc_t = np.zeros(h * w, F32)
            # rows n of the frustum (optical frame): n . c > min for a flake in front of the near plane whose
            # centre lies within CULL_MARGIN_PX of the image (u > -m, u < w - 1 + m, the same for v)
            m = CULL_MARGIN_PX
            fx, fy, cx, cy = camera.fx_px, camera.fy_px, camera.cx_px, camera.cy_px
            self._frustum = np.array([[fx, 0.0, cx + m], [-fx, 0.0, w - 1.0 + m - cx], [0.0, fy, cy + m],
                                      [0.0, -fy, h - 1.0 + m - cy], [0.0, 0.0, 1.0]])
            self._frustum_min = np.array([0.0, 0.0, 0.0, 0.0, camera.near_m], F32)[:, None]
            self._intrinsics = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        # camera
        self._bias_gain: float = 2.0 ** float(ce.exposure_bias_ev)
        self._gain_auto: float = 1.0
        self._metered = False
        self._ae_dt = 0.0
        self._vig = ce.vignetting > 0.0
        self._vig_mean = 1.0
        if self._vig:
            vmap = vignetting_map(camera, ce.vignetting)
            self._vig_mean = float(vmap.mean(dtype=np.float64))
            self._vig3 = np.ascontiguousarray(np.repeat(vmap[:, :, None], 3, axis=2))
        self._blur = ce.exposure_time_s > 0.0
        self._noise = ce.read_noise > 0.0 or ce.shot_noise > 0.0
        self._n_px = h * w * 3
        if self._noise:
            self._bank = rng.standard_normal(NOISE_BANK_FRAMES * self._n_px, dtype=F32)
            self._noise_buf = np.empty(self._shape, F32)
        self._float = (self._fog or self._snow or self._vig or self._blur or self._noise or ce.auto_exposure
                       or self._bias_gain != 1.0)
        self._work = np.empty(self._shape, F32) if self._float else np.empty((0, 0, 3), F32)
        self._tmp = np.empty(self._shape, F32) if self._blur else np.empty((0, 0, 3), F32)

    # ---- state ------------------------------------------------------------------------------
    @property
    def exposure_gain(self) -> float:
        """The gain the last delivered frame was exposed with (1 before the first)."""
        return self._bias_gain * self._gain_auto

    @property
    def flake_offsets_w(self) -> NDArray[np.float32]:
        """(N, 3) the snowflakes relative to the camera, in W's axes, m (a copy)."""
        return np.ascontiguousarray(self._rel.T)

    # ---- the frame ---------------------------------------------------------------------------
    def process(self, frame: RenderedFrame) -> ProcessedFrame:
        if not self._active:
            return ProcessedFrame(frame.rgb, FrameStatus.DELIVERED, 1.0)
        if frame.rgb.shape != self._shape or frame.rgb.dtype != np.uint8:
            raise ValueError(f"frame is {frame.rgb.shape} {frame.rgb.dtype}, the camera makes {self._shape} uint8")
        ce = self._ce
        dropped = ce.drop_probability > 0.0 and float(self._rng.random()) < ce.drop_probability
        dt = max(float(frame.dt_s), 0.0)
        if self._snow:
            self._advance_flakes(frame, dt)
        self._ae_dt += dt
        if dropped:
            return ProcessedFrame(None, FrameStatus.DROPPED, self.exposure_gain)
        img: NDArray[np.uint8] | NDArray[np.float32] = frame.rgb
        if self._fog:
            img = self._apply_fog(frame.rgb, frame.depth_m)
        if self._snow:
            if img.dtype != F32:
                np.copyto(self._work, img)
                img = self._work
            self._draw_snow(self._work, frame)
        gain = self._expose(img)
        out: NDArray[np.uint8]
        if self._float:
            work = self._work
            if self._vig:
                cv2.multiply(img, self._vig3, dst=work, scale=gain, dtype=cv2.CV_32F)
            elif img is work:
                if gain != 1.0:
                    np.multiply(work, F32(gain), out=work)
            else:
                np.multiply(img, F32(gain), out=work)
            if self._blur:
                work = self._motion_blur(work, frame.angular_rate_c)
            out = self._add_noise(work) if self._noise else np.asarray(cv2.convertScaleAbs(work), dtype=np.uint8)
        else:
            out = frame.rgb
        if ce.jpeg_quality > 0:
            out = self._jpeg(out, ce.jpeg_quality, ce.jpeg_chroma)
        return ProcessedFrame(out, FrameStatus.DELIVERED, gain)

    # ---- fog ---------------------------------------------------------------------------------
    def _apply_fog(self, rgb: NDArray[np.uint8], depth: NDArray[np.float32]) -> NDArray[np.float32]:
        t = self._trans
        np.multiply(depth, self._neg_beta_ray, out=t)
        np.copyto(t, F32(-np.inf), where=depth >= self._sky_depth)
        np.exp(t, out=t)
        np.subtract(F32(1.0), t, out=self._one_minus_trans)
        work = self._work
        np.copyto(work, rgb)
        cv2.blendLinear(work, self._air_img, t, self._one_minus_trans, dst=work)
        return work

    # ---- snowfall ----------------------------------------------------------------------------
    # Flakes are (3, N) arrays, one row per axis (numpy is slow on a trailing axis of length 3), and the code
    # below counts its numpy calls: on few hundred elements each costs more than its arithmetic.
    def _uniform_in_sphere(self, n: int) -> NDArray[np.float32]:
        d = self._rng.standard_normal((3, n))
        d *= self._radius * np.cbrt(self._rng.random(n)) / np.maximum(np.sqrt(np.einsum("ij,ij->j", d, d)), 1e-12)
        return d.astype(F32)

    def _advance_flakes(self, frame: RenderedFrame, dt: float) -> None:
        px, py, pz = (float(x) for x in frame.position_w)
        last = self._last_pos
        self._last_pos = (px, py, pz)
        wx, wy = (float(x) for x in frame.wind_w)
        base = (wx, wy, -self.conditions.snowfall.fall_speed_mps)  # the air's motion, the jitter on top
        self._base = base
        if last is None:
            return
        dx, dy, dz = px - last[0], py - last[1], pz - last[2]
        self._v_cam = (dx / dt, dy / dt, dz / dt) if dt > 0.0 else (0.0, 0.0, 0.0)
        radius = self._radius
        r2 = radius * radius
        if dx * dx + dy * dy + dz * dz > r2:  # a jump: a fresh volume of flakes
            self._rel = self._uniform_in_sphere(self._n_flakes)
            return
        rel, step, col = self._rel, self._step, self._col
        col[:, 0] = (base[0] * dt - dx, base[1] * dt - dy, base[2] * dt - dz)
        np.multiply(self._jitter, F32(dt), out=step)
        step += col
        rel += step
        out = np.flatnonzero(np.einsum("ij,ij->j", rel, rel) > r2)
        if out.size == 0:
            return
        vx, vy, vz = (b - v for b, v in zip(base, self._v_cam, strict=True))
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed < 1e-6:
            rel[:, out] = self._uniform_in_sphere(out.size)
            return
        e3 = (vx / speed, vy / speed, vz / speed)
        # e1 perpendicular to e3 (crossed with the axis it is least aligned with), e2 = e3 x e1
        e1 = (0.0, e3[2], -e3[1]) if abs(e3[0]) < 0.9 else (-e3[2], 0.0, e3[0])
        n1 = math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
        e1 = (e1[0] / n1, e1[1] / n1, e1[2] / n1)
        e2 = (e3[1] * e1[2] - e3[2] * e1[1], e3[2] * e1[0] - e3[0] * e1[2], e3[0] * e1[1] - e3[1] * e1[0])
        # entry points of a uniform flow: uniform on the cross-section, on the upstream hemisphere, advanced by
        # a uniform share of this frame's travel
        u = self._rng.random((3, out.size))
        rho2 = r2 * u[0]
        half_chord = np.sqrt(r2 - rho2)
        along = u[2] * np.minimum(speed * dt, 2.0 * half_chord)
        along -= half_chord
        rho = np.sqrt(rho2)
        theta = (2.0 * math.pi) * u[1]
        coords = np.stack([rho * np.cos(theta), rho * np.sin(theta), along])
        basis = np.array([e1, e2, e3]).T * (1.0 - 1e-6)
        rel[:, out] = basis @ coords

    def _draw_snow(self, img: NDArray[np.float32], frame: RenderedFrame) -> None:
        exposure = self._ce.exposure_time_s
        if exposure > 0.0:
            points, weight = self._streak_samples(frame, exposure)
            to_camera = np.eye(3)
        else:
            points, weight = self._rel, None
            to_camera = np.asarray(frame.rotation_w, dtype=np.float64).T
        self._splat(img, points, to_camera, weight, frame.depth_m)

    def _splat(self, img: NDArray[np.float32], points: NDArray[np.float32], to_camera: NDArray[np.float64],
               weight: NDArray[np.float32] | None, depth: NDArray[np.float32]) -> None:
        """Composite flakes at ``points`` (3, n) (``to_camera`` @ points: in the optical frame), each with its
        ``weight`` of a whole flake's light, onto ``img`` where they are nearer than ``depth``."""
        cam = self.camera
        w = cam.width_px
        # cull first, in one product: in front of the near plane and centred within CULL_MARGIN_PX of the image
        seen = np.flatnonzero(((self._frustum @ to_camera).astype(F32) @ points > self._frustum_min).all(axis=0))
        if seen.size == 0:
            return
        points = points[:, seen]
        if weight is not None:
            weight = weight[seen]
        uvz = (self._intrinsics @ to_camera).astype(F32) @ points  # (u z, v z, z)
        z = uvz[2]
        inv_z = F32(1.0) / z
        uv = uvz[:2] * inv_z
        uv0 = np.floor(uv)
        frac = uv - uv0
        ij = uv0.astype(np.int64)
        d_px = inv_z * F32(cam.fx_px * self._flake_d)
        mass = d_px * d_px
        mass *= F32(0.25 * math.pi)  # the disc's area in pixels: its coverage
        if weight is not None:
            mass *= weight
        ij2 = np.concatenate([ij, ij + 1])  # rows x0, y0, x1 = x0 + 1, y1 = y0 + 1
        b = np.concatenate([F32(1.0) - frac, frac])  # their bilinear weights: 1 - fu, 1 - fv, fu, fv
        b *= (ij2 >= 0) & (ij2 <= self._pixel_max)  # nothing outside the image
        np.minimum(np.maximum(ij2, 0, out=ij2), self._pixel_max, out=ij2)
        # the 2x2 pixels: (y0, x0), (y0, x1), (y1, x0), (y1, x1)
        pix = (ij2[1::2, None] * w + ij2[None, 0::2]).reshape(4, -1)
        wts = (b[1::2, None] * b[None, 0::2]).reshape(4, -1)
        wts *= mass
        wts *= depth.reshape(-1)[pix] > z
        big = np.flatnonzero(d_px >= F32(BIG_FLAKE_PX))
        big_flakes = []
        if big.size:
            wts[:, big] = 0.0
            for i in big.tolist():
                big_flakes.append((float(uv[0, i]), float(uv[1, i]), float(z[i]), float(d_px[i]),
                                   1.0 if weight is None else float(weight[i])))
        keep = np.flatnonzero(wts)
        pix = pix.reshape(-1)[keep]
        alpha = wts.reshape(-1)[keep]
        z_pix = np.broadcast_to(z, (4, z.size)).reshape(-1)[keep] if self._fog else z[:0]
        if big_flakes:
            pix, alpha, z_big = self._big_flakes(big_flakes, pix, alpha, depth)
            z_pix = np.concatenate([z_pix, z_big])
        if pix.size == 0:
            return
        # coverage summed per pixel (in a persistent buffer, zeroed again after), composited where it is (a pixel
        # under several flakes several times, with the same values)
        acc = self._flake_acc
        np.add.at(acc, pix, alpha)
        cover = acc[pix]
        acc[pix] = 0.0
        flat = img.reshape(-1, 3)
        px = np.take(flat, pix, axis=0)
        if self._fog:
            # a flake at the distance d shows white t + A (1 - t) (Koschmieder), d = z times the pixel's ray length
            # factor; t is the coverage-weighted mean over the pixel's flakes
            acc_t = self._flake_acc_t
            np.add.at(acc_t, pix, alpha * np.exp(self._neg_beta_ray.reshape(-1)[pix] * z_pix))
            tbar = acc_t[pix]
            acc_t[pix] = 0.0
            tbar /= cover
            colour = self._airlight + (255.0 - self._airlight) * tbar[:, None]
            colour -= px
        else:
            colour = 255.0 - px
        colour *= np.minimum(cover, 1.0)[:, None]
        px += colour
        flat[pix] = px

    def _streak_samples(self, frame: RenderedFrame, exposure: float) -> tuple[NDArray[np.float32],
                                                                              NDArray[np.float32]]:
        """Every flake in front as positions in the optical frame along its motion during the exposure (centred
        on the frame's instant), each with its share of the flake's light."""
        cam = self.camera
        near = F32(cam.near_m)
        fx, fy = F32(cam.fx_px), F32(cam.fy_px)
        rot_t = np.asarray(frame.rotation_w, dtype=F32).T
        c = rot_t @ self._rel
        front = np.flatnonzero(c[2] > near)
        c = c[:, front]
        # dc/dt = R^T (v_flake - v_camera) - omega x c: the rotation's part blurs the flakes with the whole image
        # (the motion blur), the translation's part streaks them here
        v_rel = np.array([b - v for b, v in zip(self._base, self._v_cam, strict=True)], F32)[:, None]
        cdot = rot_t @ (self._jitter[:, front] + v_rel)
        a = c + F32(0.5 * exposure) * cdot
        b = c - F32(0.5 * exposure) * cdot
        za, zb = np.maximum(a[2], near), np.maximum(b[2], near)
        streak = np.hypot(fx * (a[0] / za - b[0] / zb), fy * (a[1] / za - b[1] / zb))
        spacing = np.maximum(F32(0.5 * self._flake_d) * fx / c[2], F32(1.0))
        k = np.minimum(1 + np.ceil(streak / spacing).astype(np.int64), MAX_STREAK_SAMPLES)
        rep = np.repeat(np.arange(front.size), k)
        krep = k[rep]
        j = np.arange(rep.size) - np.repeat(np.cumsum(k) - k, k)
        frac = (j / np.maximum(krep - 1, 1) - 0.5 * (krep > 1)).astype(F32)
        samples = c[:, rep] - (frac * F32(exposure)) * cdot[:, rep]
        weight = (1.0 / krep).astype(F32)
        return samples, weight

    def _big_flakes(self, flakes: list[tuple[float, float, float, float, float]], pix: NDArray[np.int64],
                    alpha: NDArray[np.float32], depth: NDArray[np.float32]
                    ) -> tuple[NDArray[np.int64], NDArray[np.float32], NDArray[np.float32]]:
        """The flakes (u, v, z, diameter px, weight) of ``BIG_FLAKE_PX`` and more: anti-aliased discs with a soft
        rim, tested per pixel against the depth; appended to the small flakes' pixels and coverages, with the
        depth of each pixel's flake."""
        h, w = self.camera.height_px, self.camera.width_px
        pixs, alphas, depths = [pix], [alpha], [np.zeros(0, F32)]
        for ui, vi, zi, di, wi in flakes:
            r = 0.5 * di
            x_lo, x_hi = max(math.floor(ui - r - 1.0), 0), min(math.ceil(ui + r + 1.0) + 1, w)
            y_lo, y_hi = max(math.floor(vi - r - 1.0), 0), min(math.ceil(vi + r + 1.0) + 1, h)
            if x_lo >= x_hi or y_lo >= y_hi:
                continue
            gx = np.arange(x_lo, x_hi, dtype=F32) - F32(ui)
            gy = np.arange(y_lo, y_hi, dtype=F32) - F32(vi)
            rim = max(1.0, FLAKE_RIM * r)
            disc = (F32(r + 0.5 * rim) - np.sqrt(gy[:, None] ** 2 + gx[None, :] ** 2)) * F32(1.0 / rim)
            np.clip(disc, 0.0, 1.0, out=disc)
            disc *= (depth[y_lo:y_hi, x_lo:x_hi] > zi) * F32(wi)
            yy, xx = np.nonzero(disc)
            pixs.append((yy + y_lo) * w + (xx + x_lo))
            alphas.append(disc[yy, xx])
            depths.append(np.full(yy.size, zi, F32))
        return np.concatenate(pixs), np.concatenate(alphas), np.concatenate(depths)

    # ---- camera ------------------------------------------------------------------------------
    def _expose(self, img: NDArray[np.uint8] | NDArray[np.float32]) -> float:
        """The exposure gain of this frame (auto-exposure metered on ``img``, before the gain)."""
        ce = self._ce
        if ce.auto_exposure:
            mean = cv2.mean(img)
            lum = float(LUMA_WEIGHTS[0] * mean[0] + LUMA_WEIGHTS[1] * mean[1] + LUMA_WEIGHTS[2] * mean[2]) / 255.0
            lum *= self._vig_mean
            lo, hi = AUTO_GAIN_RANGE
            hold = min(max(ce.auto_exposure_target / max(lum, 1e-6), lo), hi)
            if not self._metered or ce.auto_exposure_time_s <= 0.0:
                self._gain_auto = hold
                self._metered = True
            else:
                alpha = 1.0 - math.exp(-self._ae_dt / ce.auto_exposure_time_s)
                self._gain_auto += alpha * (hold - self._gain_auto)
            self._ae_dt = 0.0
        return self.exposure_gain

    def _motion_blur(self, work: NDArray[np.float32], omega_c: NDArray[np.float64]) -> NDArray[np.float32]:
        cam = self.camera
        wx, wy = float(omega_c[0]), float(omega_c[1])
        t = self._ce.exposure_time_s
        du, dv = -cam.fx_px * wy * t, cam.fy_px * wx * t
        if math.hypot(du, dv) <= MIN_BLUR_PX:
            return work
        out = self._tmp
        cv2.filter2D(work, -1, line_kernel(du, dv), dst=out, borderType=cv2.BORDER_REPLICATE)
        self._tmp, self._work = work, out
        return out

    def _add_noise(self, work: NDArray[np.float32]) -> NDArray[np.uint8]:
        """``work`` plus noise of variance read^2 + shot I (I in 0..1), rounded and clipped to uint8."""
        ce = self._ce
        n = self._n_px
        draw = int(self._rng.integers(0, 2 * (self._bank.size - n + 1)))
        offset, sign = draw // 2, 1.0 - 2.0 * (draw % 2)
        z = self._bank[offset:offset + n].reshape(self._shape)
        if ce.shot_noise <= 0.0:
            return np.asarray(cv2.addWeighted(work, 1.0, z, sign * 255.0 * ce.read_noise, 0.0, dtype=cv2.CV_8U),
                              dtype=np.uint8)
        sigma = self._noise_buf
        # sigma^2 in 0..255 units: (255 read)^2 + 255 shot x, x the signal in 0..255
        cv2.addWeighted(work, 255.0 * ce.shot_noise, work, 0.0, (255.0 * ce.read_noise) ** 2, dst=sigma)
        cv2.sqrt(sigma, dst=sigma)
        cv2.multiply(sigma, z, dst=sigma, scale=sign)
        return np.asarray(cv2.add(work, sigma, dtype=cv2.CV_8U), dtype=np.uint8)

    @staticmethod
    def _jpeg(rgb: NDArray[np.uint8], quality: int, chroma: str = "422") -> NDArray[np.uint8]:
        params = [cv2.IMWRITE_JPEG_QUALITY, quality, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, _JPEG_SAMPLING[chroma]]
        ok, enc = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params)
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        dec = cv2.imdecode(enc, cv2.IMREAD_COLOR if _IMREAD_COLOR_RGB is None else _IMREAD_COLOR_RGB)
        if dec is None:
            raise RuntimeError("JPEG decoding failed")
        if _IMREAD_COLOR_RGB is None:
            dec = cv2.cvtColor(dec, cv2.COLOR_BGR2RGB)
        return np.asarray(dec, dtype=np.uint8)
