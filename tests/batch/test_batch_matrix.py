"""Matrix files: cartesian product of axes over base overrides, every key and value checked by the config
loader (an unknown key or an out-of-range value names the matrix file and the key), episode seeds."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from batchtools import assert_one_line_error, small_plan

from autoski.batch.episode import episode_seed
from autoski.batch.matrix import build_matrix, load_matrix
from autoski.config import ConfigError


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "matrix.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_cartesian_product_over_base(tmp_path: Path) -> None:
    path = write(tmp_path, """
version: 1
base: {snow: {edge_grip: 0.9}, perception.oracle.dropout_probability: 0.1}
axes:
  controller.torso: [locked, controlled]
  perception.mode: [vision, oracle]
  snow.friction_coefficient: [0.05, 0.08]
""")
    m = load_matrix(path)
    assert len(m.variants) == 8
    names = [v.name for v in m.variants]
    assert len(set(names)) == 8
    assert names[0] == "controller.torso=locked,perception.mode=vision,snow.friction_coefficient=0.05"
    for v in m.variants:
        o = v.overrides_dict()
        assert v.config.controller.torso == o["controller.torso"]
        assert v.config.perception.mode == o["perception.mode"]
        assert v.config.snow.friction_coefficient == o["snow.friction_coefficient"]
        assert v.config.snow.edge_grip == 0.9
        assert v.config.perception.oracle.dropout_probability == 0.1


def test_no_matrix_is_one_base_variant() -> None:
    m = load_matrix(None, [("perception.mode", "oracle", "--perception")])
    assert [v.name for v in m.variants] == ["base"]
    assert m.variants[0].config.perception.mode == "oracle"


@pytest.mark.parametrize(("text", "key", "needle"), [
    ("version: 1\naxes: {snow.frictoin_coefficient: [0.05]}", "snow.frictoin_coefficient", "unknown key"),
    ("version: 1\naxes: {snow.friction_coefficient: [0.05, 1.5]}", "snow.friction_coefficient", "allowed range"),
    ("version: 1\naxes: {controller.torso: [locked, floppy]}", "controller.torso", "not one of"),
    ("version: 1\nbase: {snow: {friction_coefficient: -1}}", "snow.friction_coefficient", "allowed range"),
    ("version: 1\nbase: {nosuch.key: 1}", "nosuch.key", "unknown key"),
    ("version: 1\naxes: {snow: [1, 2]}", "snow", "is a section"),
    ("version: 1\naxes: {snow.friction_coefficient: []}", "snow.friction_coefficient", "non-empty list"),
    ("version: 1\naxes: {snow.friction_coefficient: [0.05, 0.05]}", "snow.friction_coefficient", "twice"),
    ("version: 2\n", "version", "version 1"),
    ("version: 1\nvariants: []\n", "variants", "unknown key"),
])
def test_bad_matrix_names_file_and_key(tmp_path: Path, text: str, key: str, needle: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_matrix(path)
    assert info.value.source == str(path)
    assert info.value.key == key
    assert needle in str(info.value)


def test_cross_key_rule_names_the_variant(tmp_path: Path) -> None:
    path = write(tmp_path, "version: 1\naxes: {sim.contact_friction: [1.5, 0.5]}\n")
    with pytest.raises(ConfigError) as info:
        load_matrix(path)
    assert str(path) in str(info.value) and "contact_friction" in str(info.value)


def test_perception_flag_conflicts_with_axis() -> None:
    data: dict[str, Any] = {"version": 1, "axes": {"perception.mode": ["vision", "oracle"]}}
    with pytest.raises(ConfigError, match=r"conflicts with the axis perception\.mode"):
        build_matrix(data, "m.yaml", [("perception.mode", "oracle", "--perception")])


def test_bad_matrix_on_the_command_line(tmp_path: Path, run_cli: Any) -> None:
    path = write(tmp_path, "version: 1\naxes: {snow.friction_coefficient: [0.05, 3.0]}\n")
    code, _out, err = run_cli("batch", "--seeds", "0:2", "--matrix", str(path), "--db", str(tmp_path / "r.db"),
                              "--name", "x")
    assert_one_line_error(code, err, str(path), "snow.friction_coefficient", "allowed range")
    assert not (tmp_path / "r.db").exists()


def test_unsafe_yaml_is_refused(tmp_path: Path) -> None:
    path = write(tmp_path, "version: 1\nbase: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_matrix(path)


def test_episode_seeds_are_pinned_and_distinct() -> None:
    # a change here changes every stored batch's seeds: bump the plan version if it is meant
    assert episode_seed(0, "seed:1", "base") == 825768740
    plan = small_plan("s", (0, 3), {"version": 1, "axes": {"controller.torso": ["locked", "controlled"]}})
    seeds = [t.seed for t in plan.tasks]
    assert len(set(seeds)) == len(seeds) == 6
    again = small_plan("other-name", (0, 3), {"version": 1, "axes": {"controller.torso": ["locked", "controlled"]}})
    assert [t.seed for t in again.tasks] == seeds  # the batch name does not enter the seed
    assert again.spec_hash == plan.spec_hash
    assert all(t.config["run"]["seed"] == t.seed for t in plan.tasks)
    salted = small_plan("s", (0, 3), {"version": 1, "base": {"run.seed": 5},
                                      "axes": {"controller.torso": ["locked", "controlled"]}})
    assert [t.seed for t in salted.tasks] != seeds
