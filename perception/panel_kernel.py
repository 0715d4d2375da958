"""Compiled sub-pixel measurement of one gate panel (numba): the per-blob step 3 of ``perception.detector``.

One call per blob does what about twenty OpenCV and numpy calls did, each paying its binding on a patch of a
few hundred pixels: the colour-excess weights (R - (G + B) / 2 for red, B - (R + G) / 2 for blue), the blob's
full-resolution mask (each half-resolution pixel a 2 x 2 block), the colour's level from the mask eroded by
5 x 5 (else 3 x 3, else the strongest pixel), the background level outside the 3 x 3 dilated support, the
weighted moments of the excess less that background over the support, the parallelogram fit of the moments
and the tent-weighted height band (the equations are in ``GateDetector._measure``, which calls this).

Every step before the moments reproduces OpenCV's arithmetic, bit for bit: the excess of 8-bit channels with
weights 1 and -1/2 is exact in float32, ``cv2.mean`` is a sum in double times the reciprocal of the count, and
``cv2.subtract`` of a scalar is a float32 subtraction of the scalar rounded to float32. The moments are summed
in ``cv2.moments``' order (each row in double, each 32 x 32 tile's moments shifted to the patch's origin), but
may differ from OpenCV's in the last bits, raw and central: its build fuses multiply-adds where the CPU has
FMA, and this rounds each product. The tent band is summed in double (the OpenCV and BLAS float32 path
it replaces rounded each term and depended on the CPU's vector width), so the height differs from theirs by
float32 rounding only.

The kernel has one signature, its arrays of any strides (a blob's mask is a view of the frame's mask, a frame
may be a view too): it is compiled when this module is imported and cached on disk (``cache=True``: beside
this file, or in numba's user cache where that is read-only), so a process loads it in about a second,
where compiling takes about 10 s once per machine (and CPU).
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
import numpy.typing as npt
from numba import njit

_TILE = 32  # cv2.moments' tile size


class MeasureStatus(IntEnum):
    """Outcome of ``measure_panel``: OK, or why the blob has no panel geometry."""

    OK = 0
    LOW_CONTRAST = 1  # the colour's level is less than 12 above the background
    NO_WEIGHT = 2  # the weights sum to zero or less
    TOO_NARROW = 3  # the fitted width is half a pixel or less
    TOO_SHORT = 4  # the band's height is half a pixel or less


# the statuses as plain ints inside the kernel
_OK, _LOW_CONTRAST, _NO_WEIGHT, _TOO_NARROW, _TOO_SHORT = (int(s) for s in MeasureStatus)


@njit(cache=True, nogil=True)
def _morph(full: npt.NDArray[np.uint8], r: int, erode: bool) -> tuple[npt.NDArray[np.uint8], int]:
    """``cv2.erode`` (or ``cv2.dilate``) of a 0/1 mask by a (2r + 1) square, with OpenCV's default border (pixels
    outside the patch neither erode nor dilate: the window is clipped to the patch), and the count of what is
    set. Two separable passes, each counting the set pixels of its window from running sums: a pixel of the
    erosion has its whole window set, one of the dilation any of it."""
    ph, pw = full.shape
    rows = np.empty((ph, pw), np.uint8)
    acc = np.empty(pw + 1, np.int64)  # acc[j] = set pixels of the row left of column j
    for i in range(ph):
        acc[0] = 0
        for j in range(pw):
            acc[j + 1] = acc[j] + full[i, j]
        for j in range(pw):
            lo, hi = max(0, j - r), min(pw, j + r + 1)
            ones = acc[hi] - acc[lo]
            rows[i, j] = (ones == hi - lo) if erode else (ones > 0)
    col = np.empty((ph + 1, pw), np.int64)  # col[i, j] = set pixels of the row pass above row i in column j
    for j in range(pw):
        col[0, j] = 0
    for i in range(ph):
        for j in range(pw):
            col[i + 1, j] = col[i, j] + rows[i, j]
    out = np.empty((ph, pw), np.uint8)
    n = 0
    for i in range(ph):
        lo, hi = max(0, i - r), min(ph, i + r + 1)
        for j in range(pw):
            ones = col[hi, j] - col[lo, j]
            v = 1 if ((ones == hi - lo) if erode else (ones > 0)) else 0
            out[i, j] = v
            n += v
    return out, n


@njit(cache=True, nogil=True)
def _moments(excess: npt.NDArray[np.float32], support: npt.NDArray[np.uint8],
             bg: np.float32) -> tuple[float, float, float, float, float, float]:
    """The raw moments (m00, m10, m01, m20, m11, m02) of the weights ``excess - bg`` on the support (float32, zero
    off it), summed in ``cv2.moments``' order."""
    ph, pw = excess.shape
    a00 = a10 = a01 = a20 = a11 = a02 = 0.0
    for ty in range(0, ph, _TILE):
        for tx in range(0, pw, _TILE):
            m00 = m10 = m01 = m20 = m11 = m02 = 0.0
            for y in range(min(_TILE, ph - ty)):
                x0 = x1 = x2 = 0.0
                for x in range(min(_TILE, pw - tx)):
                    p = float(excess[ty + y, tx + x] - bg) if support[ty + y, tx + x] else 0.0
                    xp = x * p
                    x0 += p
                    x1 += xp
                    x2 += xp * x
                py = y * x0
                sy = float(y * y)
                m02 += x0 * sy
                m11 += x1 * y
                m20 += x2
                m01 += py
                m10 += x1
                m00 += x0
            xm, ym = tx * m00, ty * m00
            a00 += m00
            a10 += m10 + xm
            a01 += m01 + ym
            a20 += m20 + tx * (m10 * 2 + xm)
            a11 += m11 + tx * (m01 + ym) + ty * m10
            a02 += m02 + ty * (m01 * 2 + ym)
    return a00, a10, a01, a20, a11, a02


@njit(cache=True, nogil=True)
def _central(m00: float, m10: float, m01: float, m20: float, m11: float,
             m02: float) -> tuple[float, float, float]:
    """(mu20, mu11, mu02) from the raw moments, as ``cv2.Moments`` computes them (which, built with fused
    multiply-adds, rounds once where this rounds twice: a difference in the last bit)."""
    cx = cy = 0.0
    if abs(m00) > 2.220446049250313e-16:
        inv = 1.0 / m00
        cx, cy = m10 * inv, m01 * inv
    return m20 - m10 * cx, m11 - m10 * cy, m02 - m01 * cy


@njit("Tuple((int64, float64, float64, float64, float64, float64, float64))(uint8[:, :, :], float64[:], uint8[:, :], "
      "int64, int64, float64, float64, float64, float64)", cache=True, nogil=True)
def measure_panel(image: npt.NDArray[np.uint8], weights: npt.NDArray[np.float64], core: npt.NDArray[np.uint8],
                  x: int, y: int, du: float, dv: float, nu: float,
                  nv: float) -> tuple[int, float, float, float, float, float, float]:
    """(status, u, v, h_px, a_px, b_px, area_px2) of the blob whose half-resolution mask ``core`` (non-zero on
    the blob) has its top-left corner at half-resolution pixel (x, y) of the full-resolution ``image``
    (H x W x 3 uint8); ``weights`` are the colour excess' weights of the image's three channels, (du, dv) the
    image of the vertical at the blob and (nu, nv) its normal. The values are those of ``GateDetector._measure``
    (zeros unless the status is OK)."""
    H, W = image.shape[0], image.shape[1]
    ch, cw = core.shape
    x0, y0 = max(0, 2 * x - 3), max(0, 2 * y - 3)
    x1, y1 = min(W, 2 * (x + cw) + 3), min(H, 2 * (y + ch) + 3)
    ph, pw = y1 - y0, x1 - x0
    excess = np.empty((ph, pw), np.float32)
    full = np.zeros((ph, pw), np.uint8)
    oy, ox = 2 * y - y0, 2 * x - x0
    w0, w1, w2 = np.float32(weights[0]), np.float32(weights[1]), np.float32(weights[2])
    s_all = 0.0
    for i in range(ph):
        for j in range(pw):
            e = (w0 * np.float32(image[y0 + i, x0 + j, 0]) + w1 * np.float32(image[y0 + i, x0 + j, 1])
                 + w2 * np.float32(image[y0 + i, x0 + j, 2]))
            excess[i, j] = e
            s_all += float(e)
    for i in range(2 * ch):
        for j in range(2 * cw):
            if core[i // 2, j // 2] != 0:
                full[oy + i, ox + j] = 1
    # the colour's level from pixels well inside the blob (its half-resolution border pixels may be mixed);
    # a blob too small for that takes its strongest pixel off its outline (a 3x3 erosion), and only then its
    # strongest pixel at all: the pole runs along a panel's outer edge and may be shaded brighter than the
    # panel (a lit cylinder beside a flat panel), and a level taken from it shrinks the measured area and
    # height by the ratio of the two (a far panel then looks a third farther than it is)
    # (away from the image border the mask has a zero margin of 2 px or more: an erosion by k x k then keeps
    # nothing of a blob fewer than k + 1 half-resolution pixels across, 2 for 3 x 3, 3 for 5 x 5)
    interior = x > 0 and y > 0 and 2 * (x + cw) < W and 2 * (y + ch) < H
    level = 0.0
    found = False
    if not interior or min(ch, cw) >= 3:
        inner, n = _morph(full, 2, True)
        if n >= 2:
            s = 0.0
            for i in range(ph):
                for j in range(pw):
                    if inner[i, j]:
                        s += excess[i, j]
            level = s * (1.0 / n)
            found = True
    if not found:
        kept = full
        if not interior or min(ch, cw) >= 2:
            inner, n = _morph(full, 1, True)
            if n:
                kept = inner
        best = -np.inf
        for i in range(ph):
            for j in range(pw):
                if kept[i, j] and excess[i, j] > best:
                    best = float(excess[i, j])
        level = best if best > -np.inf else 0.0
    # the background: the mean excess outside the support (the blob dilated by 3 x 3)
    support, n_sup = _morph(full, 1, False)
    n_out = ph * pw - n_sup
    bg = 0.0
    if n_out:
        s_sup = 0.0
        for i in range(ph):
            for j in range(pw):
                if support[i, j]:
                    s_sup += excess[i, j]
        mean_sup = s_sup * (1.0 / n_sup) if n_sup else 0.0
        bg = (s_all - mean_sup * n_sup) / n_out
    bg = min(bg, 0.25 * level)
    span = level - bg
    if span < 12.0:
        return _LOW_CONTRAST, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # the weights: the excess less the background (float32, as cv2.subtract) on the support, zero off it
    bg32 = np.float32(bg)
    m00, m10, m01, m20, m11, m02 = _moments(excess, support, bg32)
    if m00 <= 0.0:
        return _NO_WEIGHT, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    mu20, mu11, mu02 = _central(m00, m10, m01, m20, m11, m02)
    mu, mv = m10 / m00, m01 / m00
    cuu, cvv, cuv = mu20 / m00, mu02 / m00, mu11 / m00
    area = m00 / span
    s_nn = nu * nu * cuu + 2 * nu * nv * cuv + nv * nv * cvv
    s_dd = du * du * cuu + 2 * du * dv * cuv + dv * dv * cvv
    s_nd = nu * du * cuu + (nu * dv + nv * du) * cuv + nv * dv * cvv
    diff = 12.0 * (s_dd - s_nn)
    q = 144.0 * s_nd * s_nd + area * area
    a2 = 0.5 * (-diff + math.sqrt(diff * diff + 4.0 * q))
    if a2 <= 0.25:
        return _TOO_NARROW, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    a = math.sqrt(a2)
    b = 12.0 * s_nd / a
    # the height along d from a tent-weighted band across the panel's middle (following d), where neither
    # the pole strip at the outer edge nor the pole's stubs above and below the panel enter:
    # sum_p tent(s_n) w_p = h * span * hb (the tent's integral), exactly per row for a tent whose half-width
    # is a whole number k of pixels along the dominant image axis (a partition of unity). With
    # tent = 1 - min(|s_n| / hb, 1), s_n the pixel's offset from the centroid along n, the sum is
    # m00 - sum_p min(|s_n| / hb, 1) w_p
    k = max(1, int(0.25 * a))
    hb = k * max(abs(nu), abs(nv))
    fr, fc, f0 = nv / hb, nu / hb, -(mv * nv + mu * nu) / hb
    band = 0.0
    for i in range(ph):
        for j in range(pw):
            if support[i, j]:
                band += min(abs(i * fr + j * fc + f0), 1.0) * float(excess[i, j] - bg32)
    h = (m00 - band) / (span * hb)
    if h <= 0.5:
        return _TOO_SHORT, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return _OK, x0 + mu, y0 + mv, h, a, b, area

