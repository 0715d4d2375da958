"""The image side of the conditions (sim.camera_effects): Koschmieder fog, falling snow and the camera's defects,
checked against numbers computed here from the laws, not recorded outputs."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from autoski.foundation.records import CameraConfig
from sim.camera_effects import FrameStatus, ImageEffects, ProcessedFrame, RenderedFrame, angular_rate_c
from sim.conditions import KOSCHMIEDER, PRESETS, CameraEffects, Conditions, Fog, Snowfall

CAM = CameraConfig()
H, W = CAM.height_px, CAM.width_px
FORWARD_X = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # optical x right (-y), y down, z = +x


def _frame(rgb: np.ndarray, depth: float | np.ndarray | None = None, *,
           position: tuple[float, float, float] = (0.0, 0.0, 0.0), omega: tuple[float, float, float] = (0.0, 0.0, 0.0),
           wind: tuple[float, float] = (0.0, 0.0),
           t_s: float = 0.0, dt_s: float = 0.1, camera: CameraConfig = CAM) -> RenderedFrame:
    shape = rgb.shape[:2]
    d = np.full(shape, camera.far_m if depth is None else 0.0, np.float32)
    if depth is not None:
        d[:] = depth
    return RenderedFrame(rgb=rgb, depth_m=d, position_w=np.array(position, float), rotation_w=FORWARD_X,
                         angular_rate_c=np.array(omega, float), wind_w=np.array(wind, float), t_s=t_s, dt_s=dt_s)


def _flat(level: int | tuple[int, int, int], shape: tuple[int, int] = (H, W)) -> np.ndarray:
    return np.broadcast_to(np.array(level, np.uint8), (*shape, 3)).copy()


def _textured(seed: int = 0) -> np.ndarray:
    """A smooth, colourful test image (no two neighbouring pixels equal)."""
    y, x = np.mgrid[0:H, 0:W].astype(float)
    r = 128 + 80 * np.sin(x / 17.0 + seed) * np.cos(y / 23.0)
    g = 128 + 70 * np.sin((x + y) / 29.0)
    b = 128 + 60 * np.cos(x / 11.0 - y / 31.0 + seed)
    out: np.ndarray = np.clip(np.stack([r, g, b], axis=2), 0, 255).astype(np.uint8)
    return out


def _effects(conditions: Conditions, seed: int = 0, camera: CameraConfig = CAM) -> ImageEffects:
    return ImageEffects(conditions, camera, np.random.default_rng(seed))


def _delivered(res: ProcessedFrame) -> np.ndarray:
    assert res.status is FrameStatus.DELIVERED and not res.dropped and res.rgb is not None
    return res.rgb


# ---- everything off -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["clean", "wind", "skiers", "low_sun"])
def test_presets_without_image_effects_leave_the_bits(name: str) -> None:
    rgb = _textured()
    fx = _effects(PRESETS[name])
    for k in range(3):
        out = _delivered(fx.process(_frame(rgb, 5.0 + k)))
        assert out.dtype == np.uint8 and np.array_equal(out, rgb)
    assert np.array_equal(_delivered(_effects(Conditions()).process(_frame(rgb))), rgb)


def test_explicit_zero_parameters_leave_the_bits() -> None:
    c = Conditions(fog=Fog(visibility_m=0.0), snowfall=Snowfall(density_per_m3=0.0), camera=CameraEffects())
    rgb = _textured(1)
    assert np.array_equal(_delivered(_effects(c).process(_frame(rgb, 3.0))), rgb)


# ---- fog ------------------------------------------------------------------------------------------------------
def test_fog_koschmieder_at_centre_and_corner_and_sky() -> None:
    vis, air = 60.0, (0.80, 0.85, 0.90)
    cond = Conditions(fog=Fog(visibility_m=vis, airlight=air))
    i0 = np.array([50.0, 100.0, 150.0])
    depth = np.full((H, W), 20.0, np.float32)
    depth[5, 300] = CAM.far_m  # a sky pixel
    out = _delivered(_effects(cond).process(_frame(_flat((50, 100, 150)), depth))).astype(float)
    beta = 3.912 / vis
    a255 = 255.0 * np.array(air)
    fx = 0.5 * W / math.tan(math.radians(70.0) / 2.0)  # the intrinsics written out: cx = W/2, cy = H/2 - 1
    for v, u in ((119, 160), (0, 0), (H - 1, W - 1)):
        ray = math.sqrt(1.0 + ((u - W / 2) / fx) ** 2 + ((v - (H / 2 - 1)) / fx) ** 2)
        t = math.exp(-beta * 20.0 * ray)
        expected = i0 * t + a255 * (1.0 - t)
        assert np.all(np.abs(out[v, u] - expected) <= 0.6), (v, u, out[v, u], expected)
    # the corner's ray is longer: more airlight than at the centre
    assert out[0, 0, 0] > out[119, 160, 0] + 5
    assert np.all(np.abs(out[5, 300] - a255) <= 0.6)


def test_black_object_at_the_visibility_has_two_percent_contrast() -> None:
    vis = 100.0
    cam = replace(CAM, far_m=300.0)
    cond = Conditions(fog=Fog(visibility_m=vis, airlight=(0.9, 0.9, 0.9)))
    depth = np.full((H, W), cam.far_m, np.float32)
    depth[119, 160] = vis  # on the optical axis: the ray's length is the depth
    out = _delivered(_effects(cond, camera=cam).process(_frame(_flat(0), depth, camera=cam))).astype(float)
    air = out[0, 0]
    assert np.all(np.abs(air - 0.9 * 255.0) <= 0.6)
    contrast = (air - out[119, 160]) / air
    assert math.isclose(math.exp(-KOSCHMIEDER), 0.02, abs_tol=1e-4)
    assert np.all(np.abs(contrast - 0.02) < 0.004), contrast


# ---- seeding --------------------------------------------------------------------------------------------------
def _everything() -> Conditions:
    deg = PRESETS["degraded_camera"]
    return replace(deg, fog=Fog(visibility_m=80.0), snowfall=Snowfall(density_per_m3=2.0, radius_m=8.0))


def _run(seed: int, n: int = 6) -> list[np.ndarray | None]:
    fx = _effects(_everything(), seed)
    rgb = _textured()
    depth = np.linspace(2.0, 40.0, H, dtype=np.float32)[:, None].repeat(W, axis=1)
    outs = []
    for k in range(n):
        res = fx.process(_frame(rgb, depth, position=(2.0 * k, 0.0, 0.0), omega=(0.1, 0.8, 0.05), wind=(1.0, 3.0),
                                t_s=0.1 * k, dt_s=0.1))
        outs.append(res.rgb)
    return outs


def test_same_seed_same_bits_other_seed_differs() -> None:
    a, b, c = _run(3), _run(3), _run(4)
    for x, y in zip(a, b, strict=True):
        assert (x is None) == (y is None)
        if x is not None and y is not None:
            assert np.array_equal(x, y)
    assert any(x is not None and y is not None and not np.array_equal(x, y) for x, y in zip(a, c, strict=True))


# ---- snowfall -------------------------------------------------------------------------------------------------
def _snow(density: float, radius: float = 6.0, fall: float = 1.0) -> Conditions:
    return Conditions(snowfall=Snowfall(density_per_m3=density, radius_m=radius, fall_speed_mps=fall))


def test_flakes_behind_a_near_surface_are_not_drawn() -> None:
    cam = replace(CAM, near_m=0.5)  # flakes nearer than the near plane are not drawn either
    depth = np.full((H, W), cam.far_m, np.float32)
    depth[:, : W // 2] = 0.505  # a wall just beyond the near plane on the left half
    rgb = _flat(90)
    fx = _effects(_snow(20.0), camera=cam)
    for k in range(3):
        out = _delivered(fx.process(_frame(rgb, depth, position=(0.5 * k, 0, 0), camera=cam)))
        changed = np.any(out != rgb, axis=2)
        assert not changed[:, : W // 2].any()
        assert changed[:, W // 2:].sum() > 200
        assert np.all(out[changed] > 90)  # white flakes brighten


def _reference_coverage(offsets_w: np.ndarray, diameter_m: float, cam: CameraConfig) -> np.ndarray:
    """Each flake in front of the camera as a disc of fx D / Z pixels at its projection, rasterised here with 8x8
    samples per pixel; the coverage summed per pixel."""
    fx = 0.5 * W / math.tan(math.radians(70.0) / 2.0)
    acc = np.zeros((H, W))
    sub = (np.arange(8) + 0.5) / 8.0 - 0.5
    for p in offsets_w @ FORWARD_X:  # the optical frame: FORWARD_X^T p
        x, y, z = p
        if z <= cam.near_m:
            continue
        u, v, r = fx * x / z + W / 2, fx * y / z + H / 2 - 1.0, 0.5 * fx * diameter_m / z
        x0, x1 = max(math.floor(u - r) - 1, 0), min(math.ceil(u + r) + 2, W)
        y0, y1 = max(math.floor(v - r) - 1, 0), min(math.ceil(v + r) + 2, H)
        if x0 >= x1 or y0 >= y1:
            continue
        gx = (np.arange(x0, x1)[:, None] + sub[None, :]).reshape(-1)
        gy = (np.arange(y0, y1)[:, None] + sub[None, :]).reshape(-1)
        inside = (gy[:, None] - v) ** 2 + (gx[None, :] - u) ** 2 <= r * r
        acc[y0:y1, x0:x1] += inside.reshape(y1 - y0, 8, x1 - x0, 8).mean(axis=(1, 3))
    return acc


@pytest.mark.parametrize("diameter_mm", [5.0, 25.0])
def test_flakes_are_discs_of_fx_d_over_z(diameter_mm: float) -> None:
    """The image of the flakes (white on black) against discs rasterised here from the flakes' positions: the same
    light (the coverage summed over the image) and the same places."""
    cond = Conditions(snowfall=Snowfall(density_per_m3=40.0 if diameter_mm < 10 else 8.0, radius_m=3.0,
                                        flake_diameter_mm=diameter_mm))
    fx = _effects(cond, seed=5)
    offsets = fx.flake_offsets_w.astype(float)  # the first frame does not move them
    out = _delivered(fx.process(_frame(_flat(0)))).astype(float)[:, :, 0] / 255.0
    ref = np.minimum(_reference_coverage(offsets, diameter_mm * 1e-3, CAM), 1.0)
    assert ref.sum() > 20.0
    assert abs(out.sum() / ref.sum() - 1.0) < 0.05, (out.sum(), ref.sum())
    k = np.ones(5) / 5.0
    blur = [np.apply_along_axis(np.convolve, 0, np.apply_along_axis(np.convolve, 1, a, k, "same"), k, "same")
            for a in (out, ref)]
    assert np.corrcoef(blur[0].ravel(), blur[1].ravel())[0, 1] > 0.9


def test_flake_pixels_grow_with_density() -> None:
    rgb = _flat(60)
    counts = []
    for density in (0.5, 2.0, 8.0):
        out = _delivered(_effects(_snow(density)).process(_frame(rgb)))
        counts.append(int(np.any(out != rgb, axis=2).sum()))
    assert 0 < counts[0] < counts[1] < counts[2]
    assert counts[2] > 2.5 * counts[0]


def test_flakes_drift_with_the_wind_and_keep_their_density() -> None:
    fx = _effects(_snow(3.0, radius=6.0, fall=1.0))
    rgb = _flat(60)
    wind = (4.0, -2.0)
    first = _delivered(fx.process(_frame(rgb, wind=wind)))
    before = fx.flake_offsets_w.astype(float)
    second = _delivered(fx.process(_frame(rgb, wind=wind, dt_s=0.1)))
    after = fx.flake_offsets_w.astype(float)
    assert not np.array_equal(first, second)
    step = after - before
    stayed = np.linalg.norm(step, axis=1) < 1.0  # the respawned ones jumped across the sphere
    assert stayed.mean() > 0.9
    expected = np.array([wind[0], wind[1], -1.0]) * 0.1
    jitter = 0.2 * 1.0 * 0.1  # per-axis standard deviation of the step from the per-flake jitter
    mean = step[stayed].mean(axis=0)
    assert np.all(np.abs(mean - expected) < 4.0 * jitter / math.sqrt(stayed.sum()) + 1e-4), (mean, expected)
    # the camera skiing at 12 m/s through the snow for 5 s: the flakes stay uniform in the sphere
    for k in range(50):
        fx.process(_frame(rgb, position=(1.2 * (k + 1), 0.1 * k, -0.2 * k), wind=wind, dt_s=0.1))
    rel = fx.flake_offsets_w.astype(float)
    r = np.linalg.norm(rel, axis=1) / 6.0
    assert len(rel) == round(3.0 * 4.0 / 3.0 * math.pi * 6.0**3)
    assert r.max() <= 1.0
    n = len(rel)
    # uniform in a ball: r^3 uniform on [0, 1] (mean 1/2) and no side preferred
    assert abs(np.mean(r**3) - 0.5) < 4.0 * math.sqrt(1.0 / 12.0 / n)
    assert np.all(np.abs(rel.mean(axis=0)) < 4.0 * 6.0 * math.sqrt(0.2 / n))


def test_flakes_streak_during_the_exposure_and_keep_their_light() -> None:
    """The camera moving sideways at 10 m/s through the snow: with a 1/50 s exposure each flake's light is spread
    along its motion (more pixels touched, the same light) instead of drawn at one place."""
    rgb = _flat(40)
    lit = []
    for exposure in (0.0, 0.02):
        cond = Conditions(snowfall=Snowfall(density_per_m3=20.0, radius_m=3.0, flake_diameter_mm=8.0),
                          camera=CameraEffects(exposure_time_s=exposure))
        fx = _effects(cond, seed=11)
        fx.process(_frame(rgb))
        out = _delivered(fx.process(_frame(rgb, position=(0.0, 0.5, 0.0), dt_s=0.05))).astype(float)
        lit.append(out[:, :, 0] - 40.0)
    still, streaked = lit
    assert abs(streaked.sum() / still.sum() - 1.0) < 0.06  # less the faintest streak pixels rounded to 0
    assert (streaked > 0.5).sum() > 1.5 * (still > 0.5).sum()
    # sideways motion (along W's y, the image's -u): streaks run along the rows, so columns differ more
    assert np.abs(np.diff(streaked, axis=0)).sum() > 1.5 * np.abs(np.diff(streaked, axis=1)).sum()


# ---- exposure and vignetting ----------------------------------------------------------------------------------
def test_auto_exposure_follows_a_darker_frame_with_its_lag() -> None:
    tau, target = 0.5, 0.55
    cond = Conditions(camera=CameraEffects(auto_exposure=True, auto_exposure_target=target, auto_exposure_time_s=tau))
    fx = _effects(cond)
    bright, dark = _flat(120), _flat(60)
    first = fx.process(_frame(bright))
    hold = target / (120.0 / 255.0)
    assert math.isclose(first.exposure_gain, hold, rel_tol=1e-6)  # the first frame starts at the holding gain
    assert abs(float(_delivered(first).mean()) - 255.0 * target) < 1.0
    res = first
    for _ in range(5):
        res = fx.process(_frame(bright, dt_s=0.1))
    assert math.isclose(res.exposure_gain, hold, rel_tol=1e-6)
    gains = [fx.process(_frame(dark, dt_s=0.1)).exposure_gain for _ in range(16)]
    # a first-order lag: after one frame 1 - exp(-0.1 / 0.5) = 18 % of the way
    assert math.isclose(gains[0], hold * (1.0 + (1.0 - math.exp(-0.2))), rel_tol=1e-6)
    assert gains[0] < 1.3 * hold
    three_tau = gains[14]  # 15 frames of 0.1 s = 3 time constants: 95 % of the way
    assert abs(three_tau / (2.0 * hold) - 1.0) < 0.03
    assert all(b >= a for a, b in itertools.pairwise(gains))


def test_auto_exposure_gain_is_clamped_and_bias_multiplies() -> None:
    fx = _effects(Conditions(camera=CameraEffects(auto_exposure=True)))
    assert math.isclose(fx.process(_frame(_flat(2))).exposure_gain, 4.0)
    bias = _effects(Conditions(camera=CameraEffects(exposure_bias_ev=1.0)))
    res = bias.process(_frame(_flat(50)))
    assert res.exposure_gain == 2.0 and np.all(_delivered(res) == 100)


def test_vignetting_corner_over_centre() -> None:
    vig = 0.3
    out = _delivered(_effects(Conditions(camera=CameraEffects(vignetting=vig))).process(_frame(_flat(200))))
    centre = float(out[H // 2, W // 2, 0])
    assert centre == 200.0
    for v, u in ((0, 0), (0, W - 1), (H - 1, 0), (H - 1, W - 1)):
        assert np.all(np.abs(out[v, u] / centre - (1.0 - vig)) <= 0.6 / 200.0), out[v, u]


# ---- motion blur ----------------------------------------------------------------------------------------------
def test_yaw_rate_blurs_a_column_horizontally_over_f_omega_t() -> None:
    exposure, omega = 0.02, 2.0
    cond = Conditions(camera=CameraEffects(exposure_time_s=exposure))
    rgb = _flat(0)
    rgb[80:160, 100] = 250
    out = _delivered(_effects(cond).process(_frame(rgb, omega=(0.0, omega, 0.0)))).astype(float)
    fx = 0.5 * W / math.tan(math.radians(70.0) / 2.0)
    length = fx * omega * exposure  # 9.1 px
    row = out[120, :, 1]
    lit = np.flatnonzero(row > 0)
    assert length - 1.0 <= lit.size <= length + 2.0
    assert abs(row.sum() - 250.0) <= 0.6 * lit.size  # energy kept, up to rounding
    cols = np.arange(W)
    mean = (row * cols).sum() / row.sum()
    std = math.sqrt((row * (cols - mean) ** 2).sum() / row.sum())
    assert abs(mean - 100.0) < 0.3
    assert abs(std - length / math.sqrt(12.0)) < 0.1 * length / math.sqrt(12.0)
    # not vertically: rows away from the segment stay black, every row of it has the same profile
    assert not out[:78].any() and not out[162:].any()
    assert np.array_equal(out[90], out[150])
    # below half a pixel of motion: no blur at all
    slow = _delivered(_effects(cond).process(_frame(rgb, omega=(0.0, 0.5 / (fx * exposure) * 0.9, 0.0))))
    assert np.array_equal(slow, rgb)


# ---- noise, JPEG, drops ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(("read", "shot", "level"), [(0.02, 0.01, 128), (0.02, 0.01, 51), (0.03, 0.0, 128)])
def test_noise_variance_is_read_squared_plus_shot_times_signal(read: float, shot: float, level: int) -> None:
    fx = _effects(Conditions(camera=CameraEffects(read_noise=read, shot_noise=shot)))
    rgb = _flat(level)
    outs = [_delivered(fx.process(_frame(rgb))).astype(float) / 255.0 for _ in range(2)]
    signal = level / 255.0
    expected = read**2 + shot * signal + (1.0 / 255.0) ** 2 / 12.0  # plus the uint8 rounding
    for out in outs:
        assert abs(out.var() / expected - 1.0) < 0.05, (out.var(), expected)
        assert abs(out.mean() - signal) < 0.002
    assert not np.array_equal(outs[0], outs[1])


def test_jpeg_changes_bits_keeps_the_mean() -> None:
    rgb = _textured(2)
    out = _delivered(_effects(Conditions(camera=CameraEffects(jpeg_quality=60))).process(_frame(rgb)))
    assert out.shape == rgb.shape and out.dtype == np.uint8
    assert not np.array_equal(out, rgb)
    assert np.all(np.abs(out.mean(axis=(0, 1)) - rgb.mean(axis=(0, 1))) < 1.0)
    assert np.abs(out.astype(float) - rgb).mean() < 4.0


def test_drop_rate_within_three_sigma() -> None:
    p, n = 0.03, 2000
    rgb = _flat(77, (24, 32))
    small = replace(CAM, width_px=32, height_px=24)
    fx = ImageEffects(Conditions(camera=CameraEffects(drop_probability=p)), small, np.random.default_rng(7))
    dropped = 0
    for _ in range(n):
        res = fx.process(_frame(rgb, camera=small))
        if res.dropped:
            assert res.rgb is None and res.status is FrameStatus.DROPPED
            dropped += 1
        else:
            assert res.rgb is not None and np.array_equal(res.rgb, rgb)
    assert abs(dropped - p * n) <= 3.0 * math.sqrt(n * p * (1.0 - p))


def test_angular_rate_from_two_rotations_is_the_rotation_rate() -> None:
    # the camera turned at omega (optical frame) for dt: R_cur = R_prev expm([omega dt]x), by Rodrigues' formula
    rng = np.random.default_rng(5)
    for _ in range(5):
        omega = rng.normal(0.0, 0.8, 3)
        dt = 0.1
        theta = float(np.linalg.norm(omega)) * dt
        k = omega / np.linalg.norm(omega)
        kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        rel = np.eye(3) + math.sin(theta) * kx + (1.0 - math.cos(theta)) * kx @ kx
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        r_prev = q * np.sign(np.linalg.det(q))  # a proper rotation
        np.testing.assert_allclose(angular_rate_c(r_prev, r_prev @ rel, dt), omega, atol=1e-9)
    assert not angular_rate_c(np.eye(3), np.eye(3), 0.1).any()
    assert not angular_rate_c(np.eye(3), rel, 0.0).any()
