"""The compiled panel measurement (``perception.panel_kernel``) against the OpenCV calls it replaces: its
morphology equals ``cv2.erode`` and ``cv2.dilate`` (OpenCV's default border), its raw moments equal
``cv2.moments`` to a few ulps, and the whole measurement equals the OpenCV implementation below (the
detector's before the kernel) on random anti-aliased panels, cut by the image border too: the same outcome
every time, the centroid and area to 1e-9, the width to 1e-9 of it, and the height to 1e-5 (the kernel sums
the tent band in double where OpenCV and BLAS summed float32). A hard-edged rectangle measures its own
size."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from perception.panel_kernel import MeasureStatus, _moments, _morph, measure_panel

_RED = np.array([1.0, -0.5, -0.5])  # the colour excess of red in an RGB frame
_K3, _K5 = np.ones((3, 3), np.uint8), np.ones((5, 5), np.uint8)


def _measure_opencv(image: np.ndarray, weights: np.ndarray, core: np.ndarray, x: int, y: int, du: float,
                    dv: float, nu: float, nv: float) -> tuple[float, ...] | None:
    """The panel measurement in OpenCV and numpy calls, step for step as the detector computed it before."""
    H, W = image.shape[:2]
    ch, cw = core.shape
    x0, y0 = max(0, 2 * x - 3), max(0, 2 * y - 3)
    x1, y1 = min(W, 2 * (x + cw) + 3), min(H, 2 * (y + ch) + 3)
    excess = cv2.transform(image[y0:y1, x0:x1].astype(np.float32), np.array([weights], np.float32))
    full = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.resize(core, (2 * cw, 2 * ch), dst=full[2 * y - y0:2 * (y + ch) - y0, 2 * x - x0:2 * (x + cw) - x0],
               interpolation=cv2.INTER_NEAREST)
    interior = x > 0 and y > 0 and 2 * (x + cw) < W and 2 * (y + ch) < H
    level = None
    if not interior or min(ch, cw) >= 3:
        inner = cv2.erode(full, _K5)
        if cv2.countNonZero(inner) >= 2:
            level = cv2.mean(excess, mask=inner)[0]
    if level is None:
        kept = full
        if not interior or min(ch, cw) >= 2:
            inner = cv2.erode(full, _K3)
            if cv2.countNonZero(inner):
                kept = inner
        level = cv2.minMaxLoc(excess, mask=kept)[1]
    support = cv2.dilate(full, _K3)
    n_out = support.size - cv2.countNonZero(support)
    bg = 0.0
    if n_out:
        bg = (cv2.sumElems(excess)[0] - cv2.mean(excess, mask=support)[0] * (support.size - n_out)) / n_out
    bg = min(bg, 0.25 * level)
    span = level - bg
    if span < 12.0:
        return None
    wts = cv2.subtract(excess, np.array([bg]), mask=support)
    m = cv2.moments(wts)
    m00 = m["m00"]
    if m00 <= 0.0:
        return None
    mu, mv = m["m10"] / m00, m["m01"] / m00
    cuu, cvv, cuv = m["mu20"] / m00, m["mu02"] / m00, m["mu11"] / m00
    area = m00 / span
    s_nn = nu * nu * cuu + 2 * nu * nv * cuv + nv * nv * cvv
    s_dd = du * du * cuu + 2 * du * dv * cuv + dv * dv * cvv
    s_nd = nu * du * cuu + (nu * dv + nv * du) * cuv + nv * dv * cvv
    diff = 12.0 * (s_dd - s_nn)
    a2 = 0.5 * (-diff + math.sqrt(diff * diff + 4.0 * (144.0 * s_nd * s_nd + area * area)))
    if a2 <= 0.25:
        return None
    a = math.sqrt(a2)
    b = 12.0 * s_nd / a
    hb = max(1, int(0.25 * a)) * max(abs(nu), abs(nv))
    rows, cols = np.mgrid[:wts.shape[0], :wts.shape[1]].astype(np.float32)
    t = cv2.addWeighted(rows, nv / hb, cols, nu / hb, -(mv * nv + mu * nu) / hb)
    t = np.minimum(np.abs(t), np.float32(1.0))
    h = (m00 - float(np.vdot(t, wts))) / (span * hb)
    if h <= 0.5:
        return None
    return x0 + mu, y0 + mv, h, a, b, area


def _random_panel(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, int, int, float, float, float, float]:
    """An RGB frame with a noisy anti-aliased red parallelogram on snow (anywhere, cut by the border too), its
    half-resolution core (the 2 x 2 means of half its colour excess or more) and the image axes (vertical and its
    normal)."""
    H, W = 120, 160
    image = np.clip(rng.normal(225.0, rng.uniform(0.5, 6.0), (H, W, 3)), 0, 255).astype(np.uint8)
    tilt = rng.normal(0.0, 0.15)
    du, dv = math.sin(tilt), -math.cos(tilt)  # the image of "up"
    nu, nv = -dv, du
    h, a, shear = rng.uniform(2.0, 50.0), rng.uniform(1.5, 30.0), rng.normal(0.0, 0.2)
    cu, cv_ = rng.uniform(-5.0, W + 5.0), rng.uniform(-5.0, H + 5.0)
    corners = []
    for sn, sd in ((-0.5, -0.5), (0.5, -0.5 + shear), (0.5, 0.5 + shear), (-0.5, 0.5)):
        corners.append((cu + sn * a * nu + sd * h * du, cv_ + sn * a * nv + sd * h * dv))
    # a red panel, or one a fifth of the time faint (an excess of 5 to 30 over the snow: some too faint to measure)
    excess = rng.uniform(5.0, 30.0) if rng.random() < 0.2 else rng.uniform(80.0, 200.0)
    colour = (225.0, 225.0 - excess, 225.0 - excess) if excess < 80.0 else (rng.uniform(150, 230), 30.0, 30.0)
    cv2.fillPoly(image, [np.round(np.array(corners) * 16).astype(np.int32)], colour, cv2.LINE_AA, shift=4)
    small = cv2.resize(image, (W // 2, H // 2), interpolation=cv2.INTER_AREA).astype(np.int32)
    red = ((small[..., 0] - (small[..., 1] + small[..., 2]) // 2) > min(60.0, 0.5 * excess)).astype(np.uint8) * 255
    if not red.any():
        red[int(rng.integers(0, H // 2)), int(rng.integers(0, W // 2))] = 255
    bx, by, bw, bh = cv2.boundingRect(red)
    core = red[by:by + bh, bx:bx + bw]  # a strided view of the mask, as the detector passes it
    if rng.random() < 0.5:
        core = np.ascontiguousarray(core)
    return image, core, bx, by, du, dv, nu, nv


def test_morphology_is_opencvs_with_its_default_border() -> None:
    rng = np.random.default_rng(5)
    for r, erode in ((2, True), (1, True), (1, False)):
        kernel = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
        for _ in range(300):
            h, w = (int(v) for v in rng.integers(1, 40, 2))
            mask = (rng.random((h, w)) < (0.8 if erode else 0.1)).astype(np.uint8)
            out, n = _morph(mask, r, erode)
            ref = (cv2.erode if erode else cv2.dilate)(mask, kernel)
            assert np.array_equal(out, ref) and n == cv2.countNonZero(ref)


def test_raw_moments_are_opencvs_to_a_few_ulps() -> None:
    rng = np.random.default_rng(6)
    for _ in range(500):
        # one tile and several (32 x 32); 3 columns or more, as every patch has 5 or more (cv2.moments takes an
        # N x 2 float array for a contour's N points)
        h, w = int(rng.integers(1, 90)), int(rng.integers(3, 90))
        excess = (rng.integers(-60, 400, (h, w)) * 0.5).astype(np.float32)
        support = (rng.random((h, w)) < 0.7).astype(np.uint8)
        bg = np.float32(rng.normal(0.0, 3.0))
        m = cv2.moments(np.where(support > 0, excess - bg, np.float32(0.0)).astype(np.float32))
        ref = np.array([m["m00"], m["m10"], m["m01"], m["m20"], m["m11"], m["m02"]])
        got = np.array(_moments(excess, support, bg))
        scale = np.abs(excess - bg).sum() * np.array([1, w, h, w * w, w * h, h * h])  # the sums' magnitudes
        assert np.all(np.abs(got - ref) <= 1e-14 * scale)


def test_measurement_is_the_opencv_one_on_random_panels() -> None:
    rng = np.random.default_rng(7)
    outcomes = {True: 0, False: 0}
    for _ in range(400):
        image, core, x, y, du, dv, nu, nv = _random_panel(rng)
        ref = _measure_opencv(image, _RED, core, x, y, du, dv, nu, nv)
        status, *got = measure_panel(image, _RED, core, x, y, du, dv, nu, nv)
        assert (status == MeasureStatus.OK) == (ref is not None)
        outcomes[ref is not None] += 1
        if ref is None:
            assert got == [0.0] * 6
            continue
        u, v, h, a, b, area = got
        assert (u, v, area) == pytest.approx((ref[0], ref[1], ref[5]), rel=1e-9)
        assert a == pytest.approx(ref[3], rel=1e-9) and b == pytest.approx(ref[4], abs=1e-9 * a)
        assert h == pytest.approx(ref[2], rel=1e-5)
    assert outcomes[True] > 200 and outcomes[False] > 10  # panels measured, and blobs rejected


def test_a_hard_edged_rectangle_measures_its_size() -> None:
    image = np.full((120, 160, 3), 230, np.uint8)
    image[40:70, 60:72] = (200, 30, 30)  # 12 px wide, 30 px tall, centred at (65.5, 54.5)
    core = np.full((15, 6), 255, np.uint8)  # its half-resolution mask at (30, 20)
    status, u, v, h, a, b, area = measure_panel(image, _RED, core, 30, 20, 0.0, -1.0, 1.0, 0.0)
    assert status == MeasureStatus.OK
    assert (u, v) == pytest.approx((65.5, 54.5), abs=1e-9)
    assert area == pytest.approx(360.0, rel=1e-9)  # every weight is the span: the area is the pixel count
    assert h == pytest.approx(30.0, rel=1e-9)  # the tent's partition of unity: exact for hard edges
    assert a == pytest.approx(12.0, rel=0.01) and abs(b) < 1e-6
