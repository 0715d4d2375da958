"""The detector's and the tracker's shortcuts give what the plain calls they replace give: contours traced in the
box of a mask's pixels or in a box that covers them (the same contours), the box of a mask (None when empty), a mask
less its seeds grown by one computed in its box, the per-row comparison by broadcasting, the row means from one
row-sum reduction (``INTER_AREA``'s rounded means, every row sum of several widths), the frame halved by
``INTER_LINEAR_EXACT`` (the 2x2 mean rounded half up, as ``INTER_LINEAR`` gives it and as computed here in
integers), the stacked Kalman updates against filterpy's ``KalmanFilter.update`` (the same floats to a few ulps:
numpy may take other kernels on another CPU), and the assignment of gated cells that already pair tracks and
detections one to one against the Hungarian solver."""

from __future__ import annotations

import cv2
import numpy as np
from filterpy.kalman import KalmanFilter

from perception.association import GATED_OUT_COST, assign
from perception.detector import _at_most_per_row, _external_contours, _minus_grown, _nonzero_box, _row_means
from perception.messages import GateColor
from perception.tracker import _H_BOTH, _H_LEFT, _H_RIGHT, Measurement, _kalman_updates


def _random_mask(rng: np.random.Generator) -> np.ndarray:
    mask = np.zeros((120, 160), np.uint8)
    for _ in range(int(rng.integers(0, 8))):
        x, y = int(rng.integers(-10, 160)), int(rng.integers(-10, 120))
        w, h = int(rng.integers(1, 40)), int(rng.integers(1, 40))
        thickness = -1 if rng.random() < 0.6 else int(rng.integers(1, 4))  # rings hold blobs inside: not external
        cv2.rectangle(mask, (x, y), (x + w, y + h), 255, thickness)
        if rng.random() < 0.3:
            cv2.circle(mask, (int(rng.integers(0, 160)), int(rng.integers(0, 120))), int(rng.integers(1, 20)), 255, -1)
    if rng.random() < 0.3:  # specks
        mask |= ((rng.random(mask.shape) > 0.995) * 255).astype(np.uint8)
    return mask


def test_contours_in_the_box_of_the_pixels_are_the_contours() -> None:
    rng = np.random.default_rng(3)
    empty = 0
    for _ in range(300):
        mask, other = _random_mask(rng), _random_mask(rng)
        plain = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[0]
        box = _nonzero_box(mask)
        if box is None:
            empty += 1
            assert not mask.any() and not plain
        else:
            assert box == cv2.boundingRect(mask)
        # in the mask's own box, and in the box of it and another mask (the red and blue masks share one)
        for boxed in (_external_contours(mask, box), _external_contours(mask, _nonzero_box(mask | other))):
            assert len(plain) == len(boxed)
            assert all(np.array_equal(a, b) for a, b in zip(plain, boxed, strict=True))
    assert 0 < empty < 300  # both cases met


def test_row_means_are_the_area_resize_to_one_column() -> None:
    for width in (1, 7, 160, 320):
        # every row sum of that width, 0 to 255 x width: a base level 0..254 and 0..width pixels one above it
        rows = np.arange(255 * (width + 1))
        base, extra = rows // (width + 1), rows % (width + 1)
        plane = np.vstack([base[:, None] + (np.arange(width)[None, :] < extra[:, None]),
                           np.full((1, width), 255)]).astype(np.uint8)
        plain = cv2.resize(plane, (1, plane.shape[0]), interpolation=cv2.INTER_AREA)[:, 0].astype(np.float32)
        means = _row_means(plane)
        assert means.dtype == np.float32 and np.array_equal(means, plain)


def _spd(rng: np.random.Generator, n: int, scale: float) -> np.ndarray:
    a = rng.normal(size=(n, n)) * scale
    return a @ a.T + np.eye(n) * 0.1 * scale


def test_stacked_kalman_updates_are_filterpys() -> None:
    rng = np.random.default_rng(4)
    for _ in range(200):
        n = int(rng.integers(1, 6))
        x_all = rng.normal(size=(n + 2, 3)) * 30.0
        P_all = np.array([_spd(rng, 3, rng.uniform(0.01, 3.0)) for _ in range(n + 2)])
        # a run of rows (a slice) or any rows, in any order
        rows = list(range(1, n + 1)) if rng.random() < 0.5 else rng.permutation(n + 2)[:n].tolist()
        meas = []
        for r in rows:
            H = (_H_BOTH, _H_LEFT, _H_RIGHT)[int(rng.integers(3))]
            z = H @ x_all[r] + rng.normal(size=H.shape[0])
            meas.append(Measurement(z, H, _spd(rng, H.shape[0], rng.uniform(0.01, 1.0)), GateColor.RED, True))
        expected = []
        for r, m in zip(rows, meas, strict=True):
            kf = KalmanFilter(dim_x=3, dim_z=3)
            kf.x, kf.P = x_all[r].copy(), P_all[r].copy()
            kf.update(m.z, R=m.R, H=m.H)
            expected.append((kf.x, kf.P))
        _kalman_updates(x_all, P_all, rows, meas)
        for r, (x, P) in zip(rows, expected, strict=True):
            # the same equations; equal here bit for bit, but a stacked matmul and filterpy's dot may take other
            # BLAS kernels on another CPU: within a few ulps of the values' scale
            np.testing.assert_allclose(x_all[r], x, rtol=1e-12, atol=1e-12 * float(np.abs(x).max()))
            np.testing.assert_allclose(P_all[r], P, rtol=1e-12, atol=1e-12 * float(np.abs(P).max()))


def test_gated_cells_that_pair_one_to_one_are_the_optimal_assignment() -> None:
    rng = np.random.default_rng(5)
    for _ in range(300):
        n_t, n_d = int(rng.integers(1, 12)), int(rng.integers(1, 6))
        cost = np.full((n_t, n_d), GATED_OUT_COST)
        k = int(rng.integers(0, min(n_t, n_d) + 1))
        cells = sorted(zip(rng.permutation(n_t)[:k].tolist(), rng.permutation(n_d)[:k].tolist(), strict=True))
        for t, d in cells:
            cost[t, d] = rng.uniform(0.0, 3.0)
        assert assign(cost) == cells


def test_a_mask_less_its_grown_seeds_in_its_box_is_the_whole_frame_difference() -> None:
    rng = np.random.default_rng(6)
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(300):
        mask, seeds = _random_mask(rng), _random_mask(rng)
        plain = cv2.subtract(mask, cv2.dilate(seeds, kernel))
        assert np.array_equal(_minus_grown(mask.copy(), seeds), plain)


def test_the_per_row_comparison_by_broadcasting_is_the_comparison_with_the_threshold_image() -> None:
    rng = np.random.default_rng(7)
    for _ in range(100):
        image = rng.integers(0, 256, (120, 160), dtype=np.uint8)
        row_max = rng.integers(0, 256, 120, dtype=np.uint8)
        plain = cv2.compare(image, np.repeat(row_max[:, None], 160, axis=1), cv2.CMP_LE)
        out = _at_most_per_row(image, row_max)
        assert out.dtype == np.uint8 and np.array_equal(out, plain)


def test_the_half_resolution_frame_is_the_2x2_mean_rounded_half_up() -> None:
    rng = np.random.default_rng(8)
    for k in range(40):
        frame = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
        if k % 2:  # flat regions and edges as in a render, where the residues of the 2x2 sums are not uniform
            frame = cv2.GaussianBlur(frame, (0, 0), 3.0)
        sums = frame.reshape(120, 2, 160, 2, 3).astype(np.int32).sum(axis=(1, 3))
        mean = ((sums + 2) // 4).astype(np.uint8)
        exact = cv2.resize(frame, (160, 120), interpolation=cv2.INTER_LINEAR_EXACT)
        assert np.array_equal(exact, mean)
        assert np.array_equal(cv2.resize(frame, (160, 120), interpolation=cv2.INTER_LINEAR), mean)
