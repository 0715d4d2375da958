"""The speed along a line (planning/speed.py): the closed form on a plane, the terminal speed with drag, and the
simulator's own interaction model (sim/interaction.py, 400 Hz) on a generated hard-tier course's terrain."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autoski.config import Config
from autoski.foundation.physics import GRAVITY_MPS2
from autoski.foundation.records import AirConfig, SnowConfig
from planning.speed import SpeedModel, line_geometry, line_speeds
from planning.terrain import TerrainField, TerrainGrid
from sim.course import GeneratorSpec, generate_course
from sim.interaction import InteractionParams, SkierState, Turn, advance_steps

CFG = Config()


def plane(angle_deg: float) -> TerrainField:
    xs = np.arange(-10.0, 300.0, 1.0)
    ys = np.arange(-20.0, 21.0, 1.0)
    heights = -np.tan(math.radians(angle_deg)) * xs[:, None] + 0.0 * ys[None, :]
    return TerrainField(TerrainGrid(xs_m=xs, ys_m=ys, heights_m=heights))


def test_straight_run_without_drag_is_the_closed_form() -> None:
    angle = 12.0
    model = SpeedModel.from_config(robot=CFG.robot, snow=CFG.snow, air=AirConfig(drag_area_m2=0.0))
    xs = np.arange(0.0, 100.0, 0.5)
    v = line_speeds(plane(angle), model, xs, np.zeros_like(xs), 0.0, 2.0)
    a = math.radians(angle)
    s = xs / math.cos(a)  # snow length along the fall line
    mu = CFG.snow.friction_coefficient
    expected = np.sqrt(4.0 + 2.0 * GRAVITY_MPS2 * (math.sin(a) - mu * math.cos(a)) * s)
    np.testing.assert_allclose(v, expected, rtol=1e-9)


def test_drag_decays_toward_the_terminal_speed() -> None:
    angle = 10.0
    model = SpeedModel.from_config(robot=CFG.robot, snow=SnowConfig(friction_coefficient=0.05), air=CFG.air)
    xs = np.arange(0.0, 290.0, 1.0)
    v = line_speeds(plane(angle), model, xs, np.zeros_like(xs), 0.0, 25.0)  # from above the terminal speed
    a = math.radians(angle)
    v_inf = math.sqrt(GRAVITY_MPS2 * (math.sin(a) - 0.05 * math.cos(a)) / model.drag_per_mass_1pm)
    assert v[0] > v[50] > v[-1] > v_inf  # decelerates toward it
    s = xs / math.cos(a)
    e = v_inf**2 + (25.0**2 - v_inf**2) * np.exp(-2.0 * model.drag_per_mass_1pm * s)  # exact for constant friction
    np.testing.assert_allclose(v, np.sqrt(e), rtol=1e-9)
    assert model.drag_per_mass_1pm == pytest.approx(0.5 * 1.2 * 0.15 / 18.0)


def test_a_carved_turn_costs_speed_through_the_lateral_load() -> None:
    """Friction acts on the resultant of the normal and lateral loads: the same descent carved on an S ends
    slower than straight down, and with no friction both end at the speed of the height lost less drag."""
    xs = np.arange(0.0, 60.0, 0.5)
    ys = 2.0 * np.sin(2.0 * math.pi * xs / 20.0)
    model = SpeedModel.from_config(robot=CFG.robot, snow=CFG.snow, air=CFG.air)
    field = plane(8.0)
    straight = line_speeds(field, model, xs, np.zeros_like(xs), 0.0, 5.0)
    heading0 = math.atan(2.0 * 2.0 * math.pi / 20.0)
    curved = line_speeds(field, model, xs, ys, heading0, 5.0)
    assert curved[-1] < straight[-1] - 0.05
    geo = line_geometry(xs, ys, heading0)
    assert float(np.max(np.abs(geo.kappa_h))) == pytest.approx(2.0 * (2.0 * math.pi / 20.0) ** 2, rel=0.02)


def test_the_simulators_model_reaches_the_predicted_speeds_on_a_bumpy_steep_course() -> None:
    """Independent of the planner's integration: the simulator's interaction model (400 Hz) carves a slalom-like
    curvature schedule on a hard-tier course's terrain (a 13-16 deg pitch and bumps); the speeds predicted along
    the track it skied, sampled every metre, match its own within 1 %."""
    course = generate_course(7, GeneratorSpec.for_difficulty("hard"))
    terrain = course.terrain(CFG.sim.terrain_cell_m)
    field = TerrainField(TerrainGrid(xs_m=terrain.xs, ys_m=terrain.ys, heights_m=terrain.heights))
    params = InteractionParams(mass_kg=CFG.robot.mass_kg, ski=CFG.ski, snow=CFG.snow, air=CFG.air)
    state = SkierState(x_m=course.start.x_m, y_m=0.0, heading_rad=0.0, speed_mps=course.start.speed_mps)
    xs, ys, vs = [state.x_m], [state.y_m], [state.speed_mps]
    while state.x_m < course.start.x_m + 120.0:
        kappa = 0.03 * math.sin(2.0 * math.pi * state.distance_m / 24.0)  # v^2 kappa within the carving grip
        frame = terrain.local_frame(state.x_m, state.y_m, state.heading_rad)
        state, out, _ = advance_steps(state, Turn(kappa, 0.0, 0.0, 0.0), frame, params, 1.0 / 400.0, 1)
        assert not out.skidding
        xs.append(state.x_m)
        ys.append(state.y_m)
        vs.append(state.speed_mps)
    x_arr, y_arr, v_arr = np.array(xs), np.array(ys), np.array(vs)
    nodes = np.arange(x_arr[0], x_arr[-1], 1.0)
    model = SpeedModel.from_config(robot=CFG.robot, snow=CFG.snow, air=CFG.air)
    predicted = line_speeds(field, model, nodes, np.interp(nodes, x_arr, y_arr), 0.0, float(v_arr[0]))
    actual = np.interp(nodes, x_arr, v_arr)
    assert actual[-1] > 2.0 * actual[0]  # it gathered speed on the pitch
    np.testing.assert_allclose(predicted, actual, rtol=0.01)
