"""Data association shared by the gate tracker (``perception.tracker``) and the obstacle tracker
(``perception.obstacles``): chi-square gates on Mahalanobis distances, the Hungarian assignment of tracks to
detections (``scipy.optimize.linear_sum_assignment``) and M-of-N confirmation (DESIGN.md section 5).

Gated-out cells carry ``GATED_OUT_COST``, a large finite cost (the solver must never see inf or NaN), and an
assignment to such a cell is no assignment.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

GATED_OUT_COST = 1.0e6


def gate_threshold(probability: float, dof: int) -> float:
    """The squared Mahalanobis distance within which a true measurement lies with ``probability``."""
    return float(chi2.ppf(probability, dof))


def assign(cost: npt.NDArray[np.float64]) -> list[tuple[int, int]]:
    """(track row, detection column) pairs of the least-cost assignment, gated-out cells left out."""
    if not (cost < GATED_OUT_COST).any():
        return []
    rows, cols = linear_sum_assignment(cost)
    return [(r, c) for r, c in zip(rows.tolist(), cols.tolist(), strict=True) if cost[r, c] < GATED_OUT_COST]


def window_confirms(window: Sequence[bool], confirm_hits: int) -> bool:
    """M of N: at least ``confirm_hits`` hits in the window of the last N expected sightings."""
    return sum(window) >= confirm_hits


def window_cannot_confirm(window: Sequence[bool], confirm_hits: int, confirm_window: int) -> bool:
    """A tentative track that could not reach M hits even if every sighting left in its window were a hit."""
    return sum(window) + confirm_window - len(window) < confirm_hits
