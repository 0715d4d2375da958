"""The planner's config section: defaults load, ranges and cross-field rules are enforced with the key named."""

from __future__ import annotations

import pytest

from autoski.config import Config, ConfigError, replace_path


def test_defaults_are_consistent() -> None:
    pc = Config().planner
    assert pc.min_window_margin_m <= pc.window_margin_m <= pc.passage_margin_m
    assert pc.max_lateral_accel_mps2 == 2.75
    assert pc.side_commit_tolerance_m <= pc.obstacle_margin_m


@pytest.mark.parametrize(("key", "value", "words"), [
    ("planner.window_margin_m", 0.9, "passage_margin_m"),
    ("planner.min_window_margin_m", 0.5, "window_margin_m"),
    ("planner.smoothing.max_rate_1pmps", 0.0, "outside the allowed range"),
    ("planner.tracking.curvature_lag_s", -0.1, "outside the allowed range"),
    ("planner.tracking.curvature_dead_time_s", 2.5, "outside the allowed range"),
    ("planner.side_commit_tolerance_m", 0.4, "obstacle_margin_m"),
])
def test_bad_values_name_the_key(key: str, value: float, words: str) -> None:
    with pytest.raises(ConfigError) as err:
        replace_path(Config(), key, value)
    assert key in str(err.value) and words in str(err.value)
