"""Image degradations for robustness evaluation: sensor noise, exposure change, blur (seeded, no global state).

``augment(rgb, kinds, rng)`` applies, in this order, an exposure gain drawn in [1 - 0.3, 1 + 0.3], a
3 px Gaussian blur and additive Gaussian noise of sigma 8/255 per channel, each only when named in
``kinds``; the defaults are the degradations the detector must tolerate.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

KINDS = ("noise", "exposure", "blur")


@dataclass(frozen=True)
class Degradation:
    noise_sigma: float = 8.0 / 255.0  # of full scale, per channel
    exposure_range: float = 0.30  # gain drawn in [1 - r, 1 + r]
    blur_px: int = 3  # Gaussian kernel size (odd)


def parse_kinds(text: str) -> tuple[str, ...]:
    """``"noise,exposure"`` -> ("noise", "exposure"); ValueError names an unknown kind."""
    kinds = tuple(k.strip() for k in text.split(",") if k.strip())
    for k in kinds:
        if k not in KINDS:
            raise ValueError(f"unknown augmentation {k!r} (allowed: {', '.join(KINDS)})")
    return kinds


def augment(rgb: NDArray[np.uint8], kinds: Iterable[str], rng: np.random.Generator,
            spec: Degradation = Degradation()) -> NDArray[np.uint8]:
    kinds = set(kinds)
    img = rgb.astype(np.float32)
    if "exposure" in kinds:
        img *= float(rng.uniform(1.0 - spec.exposure_range, 1.0 + spec.exposure_range))
    if "blur" in kinds and spec.blur_px > 1:
        k = spec.blur_px | 1
        img = np.asarray(cv2.GaussianBlur(img, (k, k), 0), dtype=np.float32)
    if "noise" in kinds:
        img += rng.normal(0.0, 255.0 * spec.noise_sigma, img.shape).astype(np.float32)
    out: NDArray[np.uint8] = np.clip(img + 0.5, 0, 255).astype(np.uint8)
    return out
