"""The conditions as config: ``sim.conditions`` names a preset and may set any of its parameters; a course file
may name a preset; a batch matrix takes conditions keys as axes; every bad value is one error naming the key."""

from __future__ import annotations

import math
from dataclasses import fields, replace

import pytest

from autoski.batch.matrix import build_matrix
from autoski.config import Config, ConfigError, for_course, from_mapping, replace_path, to_mapping
from sim.conditions import PRESETS, Conditions
from sim.config import ConditionsConfig
from sim.course import course_from_mapping, generate_course


def _config(conditions: dict[str, object]) -> Config:
    return from_mapping(Config, {"sim": {"conditions": conditions}}, "config.yaml")


def test_the_default_is_clean_with_the_light_frames_had_before() -> None:
    resolved = Config().sim.conditions.resolved
    assert resolved == PRESETS["clean"] == Conditions()
    direction = resolved.light.direction
    norm = math.sqrt(0.4**2 + 0.3**2 + 1.0)
    assert direction == pytest.approx((0.4 / norm, 0.3 / norm, 1.0 / norm), abs=1e-12)
    assert (resolved.light.ambient, resolved.light.diffuse, resolved.light.shadows) == (0.75, 0.35, False)
    assert not resolved.image_effects
    assert to_mapping(Config())["sim"]["conditions"]["preset"] == "clean"


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_resolves_to_its_record(name: str) -> None:
    config = _config({"preset": name})
    assert config.sim.conditions.resolved == PRESETS[name]
    assert config.sim.conditions.name == name
    # written and read back: the same config
    assert from_mapping(Config, to_mapping(config), "again.yaml") == config


def test_a_parameter_overrides_its_preset_and_keeps_the_rest() -> None:
    config = _config({"preset": "combined", "wind": {"mean_speed_mps": 4.0}})
    resolved = config.sim.conditions.resolved
    assert resolved.wind.mean_speed_mps == 4.0
    assert resolved.wind.gust_intensity == PRESETS["combined"].wind.gust_intensity
    assert resolved.light == PRESETS["overcast"].light and resolved.skiers.count == 6
    assert config.sim.conditions.name == "combined+"
    # a dotted override on the preset keeps the parameter set
    other = replace_path(config, "sim.conditions.preset", "fog")
    assert other.sim.conditions.resolved.fog.visibility_m == 80.0
    assert other.sim.conditions.resolved.wind.mean_speed_mps == 4.0


@pytest.mark.parametrize(("conditions", "message"), [
    ({"preset": "storm"}, "sim.conditions.preset: 'storm' is not one of clean|"),
    ({"fog": {"visibilty_m": 50}},
     "sim.conditions.fog.visibilty_m: unknown key (allowed here: airlight, visibility_m)"),
    ({"fog": {"visibility_m": -1}}, "sim.conditions.fog.visibility_m: -1 is outside the allowed range [0, 100000] m"),
    ({"camera": {"jpeg_quality": 101}}, "sim.conditions.camera.jpeg_quality: 101 is outside the allowed range"),
    ({"light": {"color": [1.0, 2.0, 1.0]}}, "sim.conditions.light.color[1]: 2 is outside the allowed range"),
    ({"skiers": {"min_speed_mps": 9.5}}, "sim.conditions.skiers.min_speed_mps: 9.5 exceeds skiers.max_speed_mps 9"),
])
def test_bad_conditions_name_the_file_and_the_key(conditions: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        _config(conditions)
    assert str(err.value).startswith(f"config.yaml: {message}")


def test_a_course_names_its_conditions() -> None:
    course = generate_course(2)
    data = to_mapping(course)
    data["conditions"] = "fog"
    foggy = course_from_mapping(data, "course.yaml")
    assert foggy.conditions == "fog"
    assert "conditions" not in to_mapping(course)  # unset: not written (older course files read the same)
    config = _config({"camera": {"drop_probability": 0.1}})
    resolved = for_course(config, foggy)
    assert resolved.sim.conditions.preset == "fog"
    assert resolved.sim.conditions.resolved.fog.visibility_m == 80.0
    assert resolved.sim.conditions.resolved.camera.drop_probability == 0.1  # the config's own parameter stays
    assert for_course(resolved, foggy) is resolved
    assert for_course(config, course) is config
    bad = dict(data, conditions="smog")
    with pytest.raises(ConfigError, match=r"course\.yaml: conditions: 'smog' is not one of clean\|"):
        course_from_mapping(bad, "course.yaml")


def test_a_matrix_takes_conditions_keys_as_axes() -> None:
    matrix = build_matrix({"version": 1, "axes": {"sim.conditions.preset": ["clean", "fog", "combined"],
                                                  "sim.conditions.fog.visibility_m": [60.0]}}, "matrix.yaml")
    names = [v.name for v in matrix.variants]
    assert names == ["sim.conditions.preset=clean,sim.conditions.fog.visibility_m=60.0",
                     "sim.conditions.preset=fog,sim.conditions.fog.visibility_m=60.0",
                     "sim.conditions.preset=combined,sim.conditions.fog.visibility_m=60.0"]
    for variant, preset in zip(matrix.variants, ("clean", "fog", "combined")):
        resolved = variant.config.sim.conditions.resolved
        assert resolved.fog.visibility_m == 60.0
        assert resolved.skiers == PRESETS[preset].skiers
    with pytest.raises(ConfigError, match=r"matrix\.yaml: sim\.conditions\.fog\.range_m: unknown key in axes"):
        build_matrix({"version": 1, "axes": {"sim.conditions.fog.range_m": [60.0]}}, "matrix.yaml")


def test_presets_are_what_the_issue_names() -> None:
    assert PRESETS["fog"].fog.visibility_m == 80.0
    assert PRESETS["wind"].wind.mean_speed_mps == 8.0 and PRESETS["wind"].wind.gust_intensity > 0.0
    assert PRESETS["low_sun"].light.shadows and PRESETS["low_sun"].light.sun_elevation_deg < 20.0
    combined = PRESETS["combined"]
    assert replace(combined, preset="overcast", wind=PRESETS["clean"].wind,
                   skiers=PRESETS["clean"].skiers) == PRESETS["overcast"]
    assert combined.wind == PRESETS["wind"].wind and combined.skiers == PRESETS["skiers"].skiers
    assert PRESETS["degraded_camera"].camera.enabled and not PRESETS["clean"].camera.enabled


def test_every_parameter_of_the_records_is_a_config_key() -> None:
    # each config section mirrors its record of sim.conditions field for field, every key unset by default (the
    # preset's value): a record field missing from its section could not be set from a file
    cfg = ConditionsConfig()
    record = Conditions()
    sections = [f.name for f in fields(record) if f.name != "preset"]
    assert sections == [f.name for f in fields(cfg) if f.name != "preset"]
    for name in sections:
        section, rec = getattr(cfg, name), getattr(record, name)
        assert [f.name for f in fields(section)] == [f.name for f in fields(rec)], name
        assert all(getattr(section, f.name) is None for f in fields(section)), name
