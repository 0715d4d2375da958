"""The scene renders the gate of ``perception.gate`` (the gate the detector looks for): poles and panels take
their sizes and heights from ``GateGeometryConfig``, so changing the config changes the rendered gates."""

from __future__ import annotations

import numpy as np
import pytest
from simtools import plain_course

from autoski.config import Config, replace_path
from sim.bullet import pb
from sim.course import Gate
from sim.scene import LabelKind, Scene

COURSE = plain_course(angle_deg=6.0, gates=(Gate(x_m=9.0, y_m=1.0, width_m=4.0, color="red"),), length_m=40.0)


def _rendered_gate(config: Config) -> dict[tuple[LabelKind, int], tuple[tuple[float, ...], tuple[float, ...]]]:
    """(kind, pole) -> (visual shape dimensions, body position minus its pole base) of the one gate."""
    setup = config.simulator_setup
    terrain = COURSE.terrain(setup.sim.terrain_cell_m)
    scene = Scene(COURSE, terrain, np.random.default_rng(0), sim=setup.sim, robot=setup.robot, ski=setup.ski,
                  camera=setup.camera, gate=setup.gate)
    try:
        out = {}
        for body, label in scene.labels.items():
            if label.kind in (LabelKind.POLE, LabelKind.PANEL):
                dims = tuple(pb.getVisualShapeData(body, physicsClientId=scene.cid)[0][3])
                pos = np.array(pb.getBasePositionAndOrientation(body, physicsClientId=scene.cid)[0])
                out[(label.kind, label.part)] = (dims, tuple((pos - scene.pole_bases[label.index, label.part])
                                                             .tolist()))
        return out
    finally:
        scene.close()


def test_default_gate_is_the_giant_slalom_gate() -> None:
    # DESIGN.md section 4: poles 1.8 m high and 4 cm thick, panels 0.5 m wide and 0.75 m high, bottom 1.0 m up
    gate = _rendered_gate(Config())
    for part in (0, 1):
        (length, radius, _), (dx, dy, dz) = gate[(LabelKind.POLE, part)]
        assert (length, radius) == pytest.approx((1.8, 0.02))
        assert (dx, dy, dz) == pytest.approx((0.0, 0.0, 0.9))
        dims, (dx, dy, dz) = gate[(LabelKind.PANEL, part)]
        assert dims == pytest.approx((0.01, 0.5, 0.75))
        assert dy == pytest.approx(-0.27 if part == 0 else 0.27)  # hanging toward the other pole
        assert dz == pytest.approx(1.0 + 0.75 / 2)  # no cross slope: the snow under the panel is at the base


def test_changing_perception_gate_changes_the_rendered_gate() -> None:
    config = Config()
    for key, value in (("pole_height_m", 2.2), ("pole_diameter_m", 0.06), ("panel_width_m", 0.6),
                       ("panel_height_m", 0.8), ("panel_bottom_m", 1.2), ("panel_thickness_m", 0.02)):
        config = replace_path(config, f"perception.gate.{key}", value)
    gate = _rendered_gate(config)
    (length, radius, _), (_, _, dz) = gate[(LabelKind.POLE, 0)]
    assert (length, radius, dz) == pytest.approx((2.2, 0.03, 1.1))
    dims, (_, dy, dz) = gate[(LabelKind.PANEL, 0)]
    assert dims == pytest.approx((0.02, 0.6, 0.8))
    assert dy == pytest.approx(-(0.03 + 0.3))
    assert dz == pytest.approx(1.2 + 0.8 / 2)
