"""The omniscient reference line (planning/reference.py): the speed law against its closed form, gates out of
the ski's reach, obstacles, the slope and skid braking.

Expected numbers come from physics worked out here, never from recorded runs: the straight run's speed solves
dE/ds = 2 (g sin a - mu g cos a) - (rho CdA / m) E exactly; a gate 10 m aside 5 m after a start heading down the
fall line needs a lateral offset that no line with curvature <= 1/6.5 m reaches (at most R - sqrt(R^2 - 25)
plus the window's half width); Howe's formula gives the curvature-rate bound.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autoski.config import Config
from autoski.foundation.physics import GRAVITY_MPS2, carving_curvature, howe_radius_m
from planning.config import ReferenceConfig
from planning.limits import nominal_depth_m
from planning.reference import (
    CURVATURE_TOLERANCE,
    ReferenceGate,
    ReferenceLimits,
    ReferenceLine,
    ReferenceObstacle,
    ReferenceProblem,
    ReferenceResult,
    ReferenceStart,
    footprint_clearance_m,
    solve_reference,
)
from planning.terrain import TerrainGrid
from sim.simulator import footprint_clearance

CFG = Config()
SETTINGS = CFG.planner.reference
G = GRAVITY_MPS2


def limits(config: Config = CFG) -> ReferenceLimits:
    return ReferenceLimits.from_config(robot=config.robot, ski=config.ski, snow=config.snow, air=config.air,
                                       planner=config.planner,
                                       max_edging_rad=math.radians(config.controller.max_edging_deg))


LIMITS = limits()


def plane(angle_deg: float, length_m: float = 130.0, width_m: float = 30.0, cell_m: float = 1.0,
          cross_deg: float = 0.0) -> TerrainGrid:
    xs = np.linspace(0.0, length_m, round(length_m / cell_m) + 1)
    ys = np.linspace(-width_m / 2, width_m / 2, round(width_m / cell_m) + 1)
    heights = -xs[:, None] * math.tan(math.radians(angle_deg)) + ys[None, :] * math.tan(math.radians(cross_deg))
    return TerrainGrid(xs_m=xs, ys_m=ys, heights_m=heights)


def problem(gates: list[tuple[float, float]] | tuple[()] = (), *, angle_deg: float = 5.0, finish_x_m: float = 105.0,
            obstacles: tuple[ReferenceObstacle, ...] = (), speed_mps: float = 2.0, width_m: float = 4.0,
            length_m: float = 120.0) -> ReferenceProblem:
    return ReferenceProblem(
        start=ReferenceStart(x_m=5.0, y_m=0.0, heading_rad=0.0, speed_mps=speed_mps), finish_x_m=finish_x_m,
        gates=tuple(ReferenceGate(x_m=x, y_m=y, width_m=width_m) for x, y in gates), obstacles=obstacles,
        y_limit_m=14.5, terrain=plane(angle_deg, length_m=length_m + 10.0))


# the paper's test course (section 4): 5 deg, gates 12 m apart, the first two 4.4 m off the axis
PAPER_GATES = [(17.0, 4.4), (29.0, -4.4), (41.0, 3.4), (53.0, -3.0), (65.0, 2.8), (77.0, -2.6), (89.0, 2.6)]
# a slalom of 16 m spacing whose gates need turns of about 10 m radius (v^2 kappa <= 2.75 m/s^2: <= 5.2 m/s)
RHYTHM_GATES = [(20.0 + 16.0 * k, (5.2 if k % 2 else -5.2)) for k in range(6)]


def solve(p: ReferenceProblem, settings: ReferenceConfig = SETTINGS, lim: ReferenceLimits = LIMITS) -> ReferenceLine:
    return solve_reference(p, lim, settings)


# ---- the speed law ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("drag", [True, False])
def test_straight_run_speed_is_the_closed_form(drag: bool) -> None:
    cfg = CFG if drag else replace(CFG, air=replace(CFG.air, density_kgpm3=0.0))
    lim = limits(cfg)
    a = math.radians(8.0)
    line = solve(problem(angle_deg=8.0, finish_x_m=400.0, length_m=420.0), lim=lim)
    assert line.result is ReferenceResult.ALL_GATES and line.gates_passed == 0
    np.testing.assert_allclose(line.y_m, 0.0, atol=1e-9)  # nothing to turn for: straight down the fall line
    s = (line.x_m - 5.0) / math.cos(a)
    np.testing.assert_allclose(line.s_m, s, rtol=1e-9)
    m = cfg.robot.mass_kg
    drive = G * (math.sin(a) - cfg.snow.friction_coefficient * math.cos(a))
    e0 = 2.0**2
    if drag:
        c = 0.5 * cfg.air.density_kgpm3 * cfg.air.drag_area_m2
        terminal2 = m * drive / c  # v_inf^2 = m g (sin a - mu cos a) / c
        expected = terminal2 + (e0 - terminal2) * np.exp(-2.0 * c * s / m)
        assert line.max_speed_mps < math.sqrt(terminal2)
        assert line.speed_mps[-1] > 0.97 * math.sqrt(terminal2)  # 420 m: close to the terminal speed
    else:
        expected = e0 + 2.0 * drive * s
    np.testing.assert_allclose(line.speed_mps, np.sqrt(expected), rtol=1e-9)
    # time: dt = 2 ds / (v0 + v1) (exact for a constant acceleration, close for this smooth one)
    t_exact = float(np.trapezoid(1.0 / np.sqrt(expected), s))
    assert line.finish_time_s == pytest.approx(t_exact, rel=1e-3)
    np.testing.assert_allclose(line.speed_at(line.x_m), line.speed_mps)
    assert float(line.speed_at(100.0)) == pytest.approx(float(np.interp(100.0, line.x_m, line.speed_mps)))


def test_a_flat_slope_stops_the_robot() -> None:
    line = solve(problem(angle_deg=2.0, finish_x_m=105.0))  # tan 2 deg = 0.035 < mu_k = 0.07
    assert line.result is ReferenceResult.STOPPED
    assert math.isinf(line.finish_time_s)
    # the distance it coasts: E drops from 4 m^2/s^2 at 2 (g (mu cos a - sin a)) per metre at least
    decel = G * (CFG.snow.friction_coefficient * math.cos(math.radians(2.0)) - math.sin(math.radians(2.0)))
    stop_x = 5.0 + 4.0 / (2.0 * decel) * math.cos(math.radians(2.0))
    assert float(line.x_m[np.argmax(line.speed_mps == 0.0)]) <= stop_x + 1.0


# ---- limits -------------------------------------------------------------------------------------------


def test_limits_come_from_the_robot_ski_snow_and_air() -> None:
    ski = CFG.ski
    depth = nominal_depth_m(CFG.robot, CFG.snow)
    assert LIMITS.mass_kg == pytest.approx(18.0)
    assert LIMITS.kappa_ski_max_1pm == pytest.approx(1.0 / howe_radius_m(ski, math.radians(35.0), depth))
    assert 1.0 / LIMITS.kappa_ski_max_1pm == pytest.approx(6.5, abs=0.15)  # DESIGN.md: about 6.5 m
    assert LIMITS.drag_coefficient_kgpm == pytest.approx(0.5 * 1.2 * 0.15)
    assert LIMITS.footprint_half_width_m == pytest.approx(0.5 * (0.30 + 0.067))
    # d kappa / d theta is steepest in the inverse region below 5 deg (Howe's radius only falls from 8.7 to
    # 6.5 m above it): kappa(5 deg) / 5 deg, times the edging rate of the legs, 2 x 0.25 m/s over 0.30 m
    k5 = carving_curvature(ski, math.radians(5.0), depth)
    assert LIMITS.kappa_rate_max_1pmps == pytest.approx(k5 / math.radians(5.0) * 2.0 * 0.25 / 0.30, rel=1e-3)


# ---- gates --------------------------------------------------------------------------------------------


def test_a_gate_beyond_the_skis_reach_is_unreachable_and_the_others_are_not() -> None:
    # 10 m aside, 5 m after a start heading down the fall line: a line that starts straight and turns at
    # 1/R_min reaches at most R - sqrt(R^2 - 5^2) = 2.3 m aside, far short of the window's edge at 8 m
    r_min = 1.0 / LIMITS.kappa_ski_max_1pm
    assert r_min - math.sqrt(r_min**2 - 25.0) + 2.0 < 10.0 - 1.0
    gates = [(10.0, 10.0), (25.0, -2.0), (40.0, 2.0), (55.0, -2.0), (70.0, 2.0)]
    line = solve(problem(gates))
    assert line.result is ReferenceResult.GATES_MISSED
    assert [g.reachable for g in line.gates] == [False, True, True, True, True]
    assert line.gates[0].margin_m < -1.0
    assert line.gates_passed == 4


def test_the_paper_course_passes_every_gate_within_the_limits() -> None:
    line = solve(problem(PAPER_GATES))
    assert line.result is ReferenceResult.ALL_GATES, line.message
    assert all(g.reachable and g.margin_m >= SETTINGS.window_margin_m - 1e-6 for g in line.gates)
    for g, (gx, gy) in zip(line.gates, PAPER_GATES):
        assert g.y_m == pytest.approx(float(np.interp(gx, line.x_m, line.y_m)))
        assert abs(g.y_m - gy) <= 2.0 - SETTINGS.window_margin_m + 1e-6
        assert g.speed_mps == pytest.approx(float(line.speed_at(gx)))
        assert g.tightest_radius_m >= (1.0 - CURVATURE_TOLERANCE) / LIMITS.kappa_ski_max_1pm
    # the carved curvature stays within the ski, stability and grip bounds at the speed skied there
    k = np.abs(line.kappa_1pm)
    assert np.all(k <= line.kappa_max_1pm * (1.0 + CURVATURE_TOLERANCE) + 1e-9)
    assert np.all(line.speed_mps**2 * k <= CFG.planner.max_lateral_accel_mps2 * (1.0 + CURVATURE_TOLERANCE) + 1e-9)
    # the first two gates, 4.4 m off the axis 12 m apart, need turns at the ski's limit (the paper: about 6.6 m)
    assert line.gates[1].tightest_radius_m < 7.0
    # the run speeds up from 2 m/s as in the paper (about 5 m/s later), never beyond the straight run's speed
    straight = solve(problem())
    assert 3.5 < line.max_speed_mps < 6.0
    assert np.all(line.speed_mps <= straight.speed_mps + 1e-9)
    assert line.finish_time_s > straight.finish_time_s
    assert math.isinf(line.min_obstacle_clearance_m)


def test_a_wider_window_margin_is_kept_or_the_gate_given_up() -> None:
    line = solve_reference(problem(PAPER_GATES), LIMITS, SETTINGS, window_margin_m=1.0)
    for g in line.gates:
        assert g.margin_m >= 1.0 - 1e-6 or not g.reachable or g.margin_m >= 0.0


# ---- obstacles ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("radius_m", [0.3, 0.6])
def test_an_obstacle_on_the_straight_line_is_passed_on_one_side(radius_m: float) -> None:
    line = solve(problem(obstacles=(ReferenceObstacle(x_m=40.0, y_m=0.0, radius_m=radius_m),)))
    assert line.result is ReferenceResult.ALL_GATES, line.message
    assert line.min_obstacle_clearance_m >= SETTINGS.obstacle_margin_m - 2e-3
    y40 = float(np.interp(40.0, line.x_m, line.y_m))
    assert abs(y40) >= radius_m + LIMITS.footprint_half_width_m + SETTINGS.obstacle_margin_m - 2e-3
    assert abs(y40) < radius_m + LIMITS.footprint_half_width_m + SETTINGS.obstacle_margin_m + 0.2  # no detour
    side = np.sign(y40)
    near = np.abs(line.x_m - 40.0) <= radius_m + 0.5
    assert np.all(np.sign(line.y_m[near]) == side)


def test_obstacles_beside_the_gates_keep_their_clearance() -> None:
    obstacles = tuple(ReferenceObstacle(x_m=x, y_m=y, radius_m=r)
                      for x, y, r in [(23.0, 0.2, 0.5), (47.0, 0.3, 0.4), (59.0, -0.2, 0.6), (83.0, 0.0, 0.5)])
    line = solve(problem(PAPER_GATES, obstacles=obstacles))
    assert line.result is ReferenceResult.ALL_GATES, line.message
    assert line.min_obstacle_clearance_m >= SETTINGS.obstacle_margin_m - 2e-3


# ---- slope and skid braking -------------------------------------------------------------------------------


def test_a_steeper_slope_is_faster_and_never_passes_more_gates() -> None:
    for braking in (False, True):
        settings = replace(SETTINGS, skid_braking=braking)
        lines = [solve(problem(RHYTHM_GATES, angle_deg=a), settings) for a in (5.0, 8.0, 11.0, 14.0)]
        speeds = [ln.max_speed_mps for ln in lines]
        passed = [ln.gates_passed for ln in lines]
        assert speeds == sorted(speeds) and len(set(speeds)) == len(speeds), speeds
        assert passed == sorted(passed, reverse=True), (braking, passed)
        if braking:
            assert passed[-1] == len(RHYTHM_GATES)  # skidding sheds the speed the turns cannot carry
        else:
            assert passed[0] == len(RHYTHM_GATES) > passed[-1]  # 14 deg: too fast to carve 10 m turns


def test_without_skid_braking_never_more_gates_and_never_slower() -> None:
    off = replace(SETTINGS, skid_braking=False)
    fewer = 0
    for angle in (6.0, 12.0):
        for gates in (PAPER_GATES, RHYTHM_GATES):
            p = problem(gates, angle_deg=angle)
            on_line, off_line = solve(p), solve(p, off)
            assert off_line.gates_passed <= on_line.gates_passed
            fewer += off_line.gates_passed < on_line.gates_passed
            # skidding only takes speed away: never faster than the straight run without it
            assert np.all(on_line.speed_mps <= solve(problem(angle_deg=angle), off).speed_mps + 1e-9)
    assert fewer >= 1  # the steep rhythm course: too fast to carve its turns without skidding


@pytest.mark.parametrize("cross_deg", [0.0, 8.0, -8.0])
def test_skid_braking_is_never_slower_when_carving_passes_as_many_gates(cross_deg: float) -> None:
    p = replace(problem(PAPER_GATES, angle_deg=7.0), terrain=plane(7.0, length_m=130.0, cross_deg=cross_deg))
    on = solve(p)
    off = solve(p, replace(SETTINGS, skid_braking=False))
    assert on.gates_passed >= off.gates_passed
    if on.gates_passed == off.gates_passed:
        assert on.finish_time_s <= off.finish_time_s * 1.005  # braking is a choice, never forced


def test_skid_braking_keeps_the_turns_within_the_stability_bound() -> None:
    p = problem(RHYTHM_GATES, angle_deg=14.0)
    line = solve(p)
    k = np.abs(line.kappa_1pm)
    a_lat = CFG.planner.max_lateral_accel_mps2
    assert np.all(line.speed_mps**2 * k <= a_lat * (1.0 + CURVATURE_TOLERANCE) + 1e-9)
    # the turns at the ski's limit are skied at about sqrt(a_lat R_min), far below the carved run's speed
    turning = k > 0.9 * LIMITS.kappa_ski_max_1pm
    assert np.any(turning)
    assert np.all(line.speed_mps[turning] <= math.sqrt(a_lat / (0.9 * LIMITS.kappa_ski_max_1pm)) + 1e-6)
    carved = solve(p, replace(SETTINGS, skid_braking=False))
    assert line.max_speed_mps < carved.max_speed_mps
    assert line.finish_time_s > carved.finish_time_s  # braking costs time; the carved run misses gates instead
    assert line.gates_passed > carved.gates_passed


# ---- input ----------------------------------------------------------------------------------------


def test_an_irregular_terrain_grid_is_refused() -> None:
    t = plane(5.0)
    xs = t.xs_m.copy()
    xs[3] += 0.3
    bad = replace(problem(), terrain=TerrainGrid(xs_m=xs, ys_m=t.ys_m, heights_m=t.heights_m))
    with pytest.raises(ValueError, match="regular"):
        solve(bad)


def test_the_footprint_clearance_is_the_simulators() -> None:
    """The reference's vectorised footprint test and the simulator's per-tick one (sim/simulator.py) are one rule
    in two forms: they agree everywhere, inside, outside and at the corners."""
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-3.0, 3.0, 400), rng.uniform(-3.0, 3.0, 400)
    heading = rng.uniform(-math.pi, math.pi, 400)
    obstacle = ReferenceObstacle(x_m=0.2, y_m=-0.1, radius_m=0.4)
    got = footprint_clearance_m(x, y, heading, 0.6, 0.2, obstacle)
    want = [footprint_clearance(a, b, h, 0.6, 0.2, 0.2, -0.1, 0.4) for a, b, h in zip(x, y, heading)]
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert (got < 0.0).sum() > 10 and (got > 0.0).sum() > 100  # both sides sampled
