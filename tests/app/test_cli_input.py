"""Bad input at the command line: one clear line naming the file and the key, exit code 2, no traceback,
nothing already written lost (DESIGN.md section 8)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from autoski.config import Config, ConfigError, load_config
from sim.course import generate_course, load_course, save_course


def autoski(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "autoski.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=300)


def one_line_error(proc: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


@pytest.fixture()
def course_file(tmp_path: Path) -> Path:
    path = tmp_path / "course.yaml"
    save_course(generate_course(2), path)
    return path


def test_unknown_key_in_config(tmp_path: Path, course_file: Path) -> None:
    cfg = tmp_path / "config.yaml"
    cfg.write_text("snow:\n  friction_coefficient: 0.05\n  fricton: 3\n")
    proc = autoski("run", "--open-loop", "--course", str(course_file), "--config", str(cfg), "--out",
                   str(tmp_path / "out"), cwd=tmp_path)
    one_line_error(proc, str(cfg), "snow.fricton", "unknown key")
    assert not (tmp_path / "out").exists()


def test_out_of_range_config_names_range(tmp_path: Path, course_file: Path) -> None:
    cfg = tmp_path / "config.yaml"
    cfg.write_text("snow:\n  friction_coefficient: 1.5\n")
    proc = autoski("run", "--open-loop", "--course", str(course_file), "--config", str(cfg), "--out",
                   str(tmp_path / "out"), cwd=tmp_path)
    one_line_error(proc, str(cfg), "snow.friction_coefficient", "[0, 1]")


def test_malformed_yaml(tmp_path: Path) -> None:
    bad = tmp_path / "course.yaml"
    bad.write_text("version: 1\nslope: {length_m: 100, width_m: [\n")
    proc = autoski("course", "show", str(bad), "--out", str(tmp_path / "m.png"), cwd=tmp_path)
    one_line_error(proc, str(bad), "malformed YAML")


def test_course_unknown_key_and_range(tmp_path: Path, course_file: Path) -> None:
    text = course_file.read_text()
    bad = tmp_path / "bad1.yaml"
    bad.write_text(text.replace("finish_x_m:", "finsh_x_m: 3\nfinish_x_m:"))
    one_line_error(autoski("course", "show", str(bad), "--out", str(tmp_path / "a.png"), cwd=tmp_path),
                   str(bad), "finsh_x_m")
    bad2 = tmp_path / "bad2.yaml"
    raw = yaml.safe_load(text)
    raw["slope"]["angle_deg"] = 45
    bad2.write_text(yaml.safe_dump(raw))
    one_line_error(autoski("course", "show", str(bad2), "--out", str(tmp_path / "b.png"), cwd=tmp_path),
                   str(bad2), "slope.angle_deg", "[0, 30]")
    bad3 = tmp_path / "bad3.yaml"
    data = load_course(course_file)
    bad3.write_text(text.replace(f"x_m: {data.gates[1].x_m}", "x_m: 1.0", 1))
    one_line_error(autoski("course", "show", str(bad3), "--out", str(tmp_path / "c.png"), cwd=tmp_path),
                   str(bad3), "gates[1].x_m")


def test_missing_file(tmp_path: Path) -> None:
    proc = autoski("course", "show", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "m.png"), cwd=tmp_path)
    one_line_error(proc, "nope.yaml", "file not found")


def test_existing_out_dir_is_refused_unless_forced(tmp_path: Path, course_file: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    keep = out / "notes.txt"
    keep.write_text("mine")
    proc = autoski("run", "--open-loop", "--course", str(course_file), "--out", str(out), cwd=tmp_path)
    one_line_error(proc, str(out), "--force")
    assert keep.read_text() == "mine"
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_bad_cli_values(tmp_path: Path, course_file: Path) -> None:
    one_line_error(autoski("run", "--open-loop", "--course", str(course_file), "--edging-deg", "80", "--out",
                           str(tmp_path / "o"), cwd=tmp_path), "--edging-deg", "deg")
    one_line_error(autoski("course", "generate", "--seed", "1", "--gates", "0", "--out", str(tmp_path / "g.yaml"),
                           cwd=tmp_path), "--gates")
    one_line_error(autoski("run", "--bogus", cwd=tmp_path), "--bogus")
    one_line_error(autoski("frames", "record", "--course", str(course_file), "--conditions", "storm", "--out",
                           str(tmp_path / "f"), cwd=tmp_path), "--conditions", "'storm' is not one of clean|overcast")
    assert not (tmp_path / "f").exists()


def test_bad_conditions_in_a_config_file(tmp_path: Path, course_file: Path) -> None:
    cfg = tmp_path / "config.yaml"
    cfg.write_text("sim:\n  conditions:\n    preset: fog\n    fog: {visibility_m: -5}\n", encoding="utf-8")
    one_line_error(autoski("run", "--course", str(course_file), "--config", str(cfg), "--out", str(tmp_path / "o"),
                           cwd=tmp_path), str(cfg), "sim.conditions.fog.visibility_m", "[0, 100000] m")


def test_config_errors_in_library() -> None:
    with pytest.raises(ConfigError) as err:
        from autoski.config import from_mapping

        from_mapping(Config, {"sim": {"physics_hz": 400, "control_hz": 150}}, "x.yaml")
    assert "x.yaml: sim.physics_hz" in str(err.value)
    assert load_config(None) == Config()


def test_open_loop_run_writes_the_run_directory(tmp_path: Path, course_file: Path) -> None:
    out = tmp_path / "run"
    proc = autoski("run", "--open-loop", "--edging-deg", "0", "--course", str(course_file), "--out", str(out),
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"results: {out}" in proc.stdout
    for name in ("config.yaml", "course.yaml", "metrics.json", "trace.csv", "track.png", "forces.png", "zmp.png"):
        assert (out / name).stat().st_size > 0, name
    import json

    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("status", "gates_total", "gates_passed", "gates_missed", "obstacle_collisions",
                "min_obstacle_clearance_m", "fell", "finish_time_s", "mean_speed_mps", "max_speed_mps",
                "min_stability_index", "time_single_ski_s", "min_ski_load_fraction", "wall_time_s",
                "real_time_factor", "perception"):
        assert key in metrics, key
    assert metrics["status"] == "finished"  # straight down the fall line to the finish
    header = (out / "trace.csv").read_text().splitlines()[0].split(",")
    assert header[:14] == ["t_s", "x_m", "y_m", "heading_rad", "speed_mps", "edging_rad", "trunk_rad",
                           "kappa_cmd_1pm", "radius_m", "f_left_n", "f_right_n", "zmp_y_true_m", "zmp_y_est_m",
                           "stability_index"]
    # the copied course is the exact course; the config is the resolved one
    assert load_course(out / "course.yaml") == load_course(course_file)
    assert load_config(out / "config.yaml") == Config()
