"""The energy balance of whole closed-loop runs (pybullet in the loop): the potential energy the skier lost
equals the kinetic energy it gained plus the work of base friction, of skidding and of air drag, within 1 %.

The same course twice with the stack (oracle perception): generated course 3 on a constant 10 deg slope (top
speed about 12.7 m/s). On packed snow (edge grip 0.9) the skis carve; on low grip (0.1) with a stack that
believes the snow is packed (its 2.75 m/s^2 bound asks the snow for more than its 0.97 m/s^2; a stack that
knows the grip keeps within it) they skid in the turns and the skid's work appears in the budget. The budget is
read back from ``trace.csv`` columns (z_m, speed_mps, power_*_w: each power is its control period's work over the
period) and from ``metrics.json``'s energy keys.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import pytest

from autoski.autonomy import Autonomy
from autoski.config import Config, replace_path
from autoski.foundation.physics import GRAVITY_MPS2
from autoski.rundir import write_run
from autoski.runner import run_episode
from sim.course import Course, generate_course


class _BelievesPackedSnow(Autonomy):
    """The full stack planning and controlling for packed snow's grip, whatever the snow is."""

    def reset(self, course: Course, config: Config, seed: int) -> None:
        super().reset(course, replace_path(config, "snow.edge_grip", Config().snow.edge_grip), seed)


def _budget(edge_grip: float, out: Path) -> dict[str, float]:
    config = replace_path(replace_path(Config(), "perception.mode", "oracle"), "snow.edge_grip", edge_grip)
    course = generate_course(3)
    course = dataclasses.replace(course, slope=dataclasses.replace(course.slope, profile=(), angle_deg=10.0))
    result = run_episode(course, config, 0, _BelievesPackedSnow(), render=False)
    out.mkdir(parents=True)
    write_run(out, course, config, result, label=f"edge grip {edge_grip:g}")
    with (out / "trace.csv").open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    mass = config.robot.mass_kg
    dt = 1.0 / config.sim.control_hz
    z0 = float(course.terrain(config.sim.terrain_cell_m).height(course.start.x_m, course.start.y_m))
    last = rows[-1]
    works = {k: sum(float(r[f"power_{k}_w"]) * dt for r in rows) for k in ("friction", "skid", "drag")}
    for key in ("friction", "skid", "drag"):
        assert works[key] == pytest.approx(result.metrics[f"energy_{key}_j"], rel=1e-4, abs=1e-3)
    return {"potential_lost": mass * GRAVITY_MPS2 * (z0 - float(last["z_m"])),
            "kinetic_gained": 0.5 * mass * (float(last["speed_mps"]) ** 2 - course.start.speed_mps ** 2),
            **works, "skid_time": result.metrics["time_skidding_s"],
            "max_sideslip_rad": result.metrics["max_sideslip_rad"], "status": float(result.status.value == "finished")}


def _error(b: dict[str, float]) -> float:
    return abs(b["potential_lost"] - b["kinetic_gained"] - b["friction"] - b["skid"] - b["drag"]) / b["potential_lost"]


def test_closed_loop_runs_close_their_energy_balance(tmp_path: Path) -> None:
    carved = _budget(0.9, tmp_path / "packed")
    skidded = _budget(0.1, tmp_path / "low-grip")
    for b in (carved, skidded):
        assert b["status"] == 1.0 and b["potential_lost"] > 4.0e3
        assert _error(b) < 0.01
    assert carved["skid"] == 0.0 and carved["skid_time"] == 0.0 and carved["max_sideslip_rad"] == 0.0
    assert skidded["skid_time"] > 1.0 and skidded["skid"] > 1.0 and skidded["max_sideslip_rad"] > math.radians(0.5)
    print(f"skidded: {skidded['skid_time']:.2f} s, {skidded['skid']:.1f} J of {skidded['potential_lost']:.0f} J, "
          f"balance {100 * _error(skidded):.3f} %; carved balance {100 * _error(carved):.3f} %")
