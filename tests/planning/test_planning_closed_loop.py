"""Closed loop, kinematic: the planner skis generated courses (DESIGN.md section 5, the planner's figures).

The plant (planning_loop.py): unicycle x' = v cos psi, y' = v sin psi, psi' = v kappa_actual, kappa_actual the
command delayed by 0.2 s then lagged (tau 0.2 s), as fitted on the pybullet closed loop, v rising from 2 to
6 m/s at 0.25 m/s^2. Gates and obstacles of
``sim.course.generate_course(seed)`` (seeds 0-29, seed % 3 obstacles) are reported as confirmed tracks at
10 Hz when within 25 m ahead and +-40 deg of the heading. The referee is independent of the planner: a gate
counts when the mid point crosses its line x = gate.x between the poles; an obstacle is hit when the
1.0 m x 0.367 m footprint rectangle meets its un-grown disc. The minimum margins are printed.
"""

from __future__ import annotations

import pytest
from planning_loop import LoopResult, run_course

from autoski.config import Config, replace_path
from sim.course import GeneratorSpec, generate_course

SEEDS = range(30)


def summary(results: dict[int, LoopResult]) -> tuple[float, float, list[str]]:
    gate = min(min(r.gate_margins_m) for r in results.values())
    obstacle = min((min(r.obstacle_margins_m) for r in results.values() if r.obstacle_margins_m), default=float("inf"))
    bad = [f"seed {s}: missed {r.missed}, collisions {r.collisions}, finished {r.finished}"
           for s, r in results.items() if r.missed or r.collisions or not r.finished]
    return gate, obstacle, bad


def test_every_gate_passed_and_no_obstacle_hit_on_30_courses(capsys: pytest.CaptureFixture[str]) -> None:
    results = {s: run_course(generate_course(s, GeneratorSpec(obstacles=s % 3))) for s in SEEDS}
    gate, obstacle, bad = summary(results)
    n_gates = sum(r.gates_total for r in results.values())
    n_obst = sum(len(r.obstacle_margins_m) for r in results.values())
    with capsys.disabled():
        print(f"\n[planning closed loop] {n_gates} gates, {n_obst} obstacles on seeds 0-29: "
              f"least gate margin {gate:.3f} m (inside the nearer pole), least footprint-obstacle distance "
              f"{obstacle:.3f} m, max |kappa| {max(r.max_abs_kappa_1pm for r in results.values()):.4f} 1/m, "
              f"max v^2 kappa {max(r.max_lateral_accel_mps2 for r in results.values()):.2f} m/s^2")
    assert not bad, bad
    assert all(r.gates_passed == r.gates_total == 8 for r in results.values())
    assert gate > 0.2  # regression guard (measured 0.53 m; the planned window keeps 0.3 m from the poles)
    assert obstacle > 0.15  # regression guard (measured 0.28 m; the keep-out margin is 0.3 m)


@pytest.mark.parametrize(("dead_time_s", "tau_s", "odometry_noise_m", "gate_noise_m"),
                         [(0.1, 0.2, 0.0, 0.0), (0.3, 0.2, 0.0, 0.0), (0.2, 0.3, 0.0, 0.0), (0.0, 0.4, 0.0, 0.0),
                          (0.2, 0.2, 0.02, 0.05)])
def test_robust_to_the_lag_and_to_noise(dead_time_s: float, tau_s: float, odometry_noise_m: float,
                                        gate_noise_m: float, capsys: pytest.CaptureFixture[str]) -> None:
    """The planner models a 0.2 s dead time and a 0.2 s lag; the plant's delays depart from that by +-0.1 s, or
    the whole delay is a lag."""
    seeds = range(10)
    results = {s: run_course(generate_course(s, GeneratorSpec(obstacles=s % 3)), tau_s=tau_s,
                             dead_time_s=dead_time_s, odometry_noise_m=odometry_noise_m, gate_noise_m=gate_noise_m,
                             noise_seed=s)
               for s in seeds}
    gate, obstacle, bad = summary(results)
    with capsys.disabled():
        print(f"\n[planning closed loop] dead time {dead_time_s} s, tau {tau_s} s, odometry noise "
              f"{odometry_noise_m} m, gate noise {gate_noise_m} m, "
              f"seeds 0-9: least gate margin {gate:.3f} m, least obstacle distance "
              f"{obstacle:.3f} m")
    assert not bad, bad


def test_the_gate_expected_next_makes_up_for_a_short_view(capsys: pytest.CaptureFixture[str]) -> None:
    """Gates and obstacles seen only 16 m ahead (a gate 2.7 s away at 6 m/s, as when the camera confirms a gate
    late behind an obstacle): the line past the last gate in view heads for where the next gate will be, so
    an obstacle before it is passed on its side. Without that pull the line goes on straight past the last gate
    and the next one is often out of reach when it is seen."""
    seeds = range(100, 120)
    rates = {}
    for weight in (0.0, Config().planner.expected_gate_weight):
        cfg = replace_path(Config(), "planner.expected_gate_weight", weight)
        results = {s: run_course(generate_course(s, GeneratorSpec(obstacles=s % 3)), cfg, range_m=16.0)
                   for s in seeds}
        passed = sum(r.gates_passed for r in results.values())
        total = sum(r.gates_total for r in results.values())
        assert sum(r.collisions for r in results.values()) == 0
        rates[weight] = passed / total
    with capsys.disabled():
        print(f"\n[planning closed loop] 16 m view, seeds 100-119: gates passed {rates}")
    assert rates[Config().planner.expected_gate_weight] >= 0.98
    assert rates[0.0] < rates[Config().planner.expected_gate_weight] - 0.1
