"""Terrain queries and the course generator."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from autoski.config import ConfigError
from sim.course import Course, GeneratorSpec, course_from_mapping, generate_course, load_course, save_course
from sim.terrain import SlopeSpec, Terrain


def spec(**kw: object) -> SlopeSpec:
    base = dict(length_m=100.0, width_m=30.0, angle_deg=7.0, cross_angle_deg=0.0, profile=(),
                bump_amplitude_m=0.0, bump_wavelength_m=8.0)
    base.update(kw)
    return SlopeSpec(**base)  # type: ignore[arg-type]


def test_constant_slope_height_normal_inclination() -> None:
    t = Terrain(spec(angle_deg=7.0, cross_angle_deg=2.0), cell_m=1.0, seed=0)
    x = np.array([10.0, 33.3, 71.2])
    y = np.array([-5.0, 0.4, 9.9])
    h = t.height(x, y)
    expected = -x * math.tan(math.radians(7.0)) + y * math.tan(math.radians(2.0))
    assert np.allclose(h, expected, atol=1e-9)
    n = t.normal(x, y)
    ref = np.stack([np.full(3, math.tan(math.radians(7.0))), np.full(3, -math.tan(math.radians(2.0))), np.ones(3)], -1)
    ref /= np.linalg.norm(ref, axis=-1, keepdims=True)
    assert np.allclose(n, ref, atol=1e-9)
    fr = t.local_frame(20.0, 0.0, 0.0)
    assert math.degrees(fr.pitch_rad) == pytest.approx(7.0, abs=1e-6)
    # left (+y) side higher by the cross angle: positive phi; the lateral axis n x t of the plane
    # z = -a x + b y rises by b / (sqrt(1 + a^2 + b^2) sqrt(1 + a^2)) per metre
    a, b = math.tan(math.radians(7.0)), math.tan(math.radians(2.0))
    phi = math.asin(b / (math.sqrt(1 + a * a + b * b) * math.sqrt(1 + a * a)))
    assert fr.phi_rad == pytest.approx(phi, abs=1e-9)
    assert fr.normal_curvature_1pm == pytest.approx(0.0, abs=1e-9)
    assert abs(float(np.dot(fr.tangent, fr.normal))) < 1e-12


def test_profile_angles_and_concave_curvature() -> None:
    t = Terrain(spec(profile=((0.0, 9.0), (50.0, 5.0), (100.0, 5.0))), cell_m=0.5, seed=0)
    for x, a in ((5.0, 8.6), (25.0, 7.0), (75.0, 5.0)):
        assert math.degrees(t.inclination_rad(x, 0.0)) == pytest.approx(a, abs=0.1)
    # slope flattening with x: the surface is concave (compression), curvature about d(tan a)/dx
    k = t.local_frame(25.0, 0.0, 0.0).normal_curvature_1pm
    dtan = (math.tan(math.radians(9.0)) - math.tan(math.radians(5.0))) / 50.0
    assert k == pytest.approx(dtan / (1 + math.tan(math.radians(7.0)) ** 2) ** 1.5, rel=0.05)


def test_bumps_are_seeded_and_smooth() -> None:
    a = Terrain(spec(bump_amplitude_m=0.05), cell_m=0.5, seed=3)
    b = Terrain(spec(bump_amplitude_m=0.05), cell_m=0.5, seed=3)
    c = Terrain(spec(bump_amplitude_m=0.05), cell_m=0.5, seed=4)
    assert np.array_equal(a.heights, b.heights)
    assert not np.array_equal(a.heights, c.heights)
    base = Terrain(spec(), cell_m=0.5, seed=3)
    bumps = a.heights - base.heights
    assert 0.02 < bumps.std() < 0.08
    assert np.abs(np.diff(bumps, axis=0)).max() < 0.05  # no steps between 0.5 m cells


def test_mesh_tiles_are_the_grid() -> None:
    t = Terrain(spec(bump_amplitude_m=0.03), cell_m=1.0, seed=1)
    tiles = t.mesh_tiles(10.0)
    verts = np.concatenate([v for v, _, _ in tiles])
    assert np.allclose(t.height(verts[:, 0], verts[:, 1]), verts[:, 2], atol=1e-12)
    n_tris = sum(len(tr) // 3 for _, tr, _ in tiles)
    assert n_tris == 2 * (len(t.xs) - 1) * (len(t.ys) - 1)
    # triangles wind counter-clockwise seen from above (normals up)
    v, tr, _ = tiles[0]
    a, b, c = v[tr[0::3]], v[tr[1::3]], v[tr[2::3]]
    assert (np.cross(b - a, c - a)[:, 2] > 0).all()


@pytest.mark.parametrize("stride", [2, 4])
def test_coarse_mesh_tiles_keep_grid_nodes_and_meet_their_neighbours(stride: int) -> None:
    t = Terrain(spec(bump_amplitude_m=0.03), cell_m=1.0, seed=1)
    fine = t.mesh_tiles(10.0)
    coarse = t.mesh_tiles(10.0, stride)
    assert [b for _, _, b in coarse] == [b for _, _, b in fine]
    grid = {(round(x, 9), round(y, 9)) for x in t.xs for y in t.ys}
    for (verts, tris, (x0, x1, y0, y1)), (_, ftris, _) in zip(coarse, fine):
        # a subset of the grid nodes at their heights, every node of the tile's corners kept
        assert {(round(x, 9), round(y, 9)) for x, y, _ in verts} <= grid
        assert np.allclose(t.height(verts[:, 0], verts[:, 1]), verts[:, 2], atol=1e-12)
        for corner in ((x0, y0), (x0, y1), (x1, y0), (x1, y1)):
            assert any(np.allclose(v[:2], corner) for v in verts)
        # the same area, covered by fewer triangles, all facing up
        a, b, c = verts[tris[0::3]], verts[tris[1::3]], verts[tris[2::3]]
        cross = np.cross(b - a, c - a)
        assert (cross[:, 2] > 0).all()
        assert np.isclose(0.5 * cross[:, 2].sum(), (x1 - x0) * (y1 - y0))
        assert len(tris) < len(ftris)
    # neighbours along x share their edge nodes: no gap between a coarse tile and the next one
    (va, _, ba), (vb, _, bb) = coarse[0], next(tile for tile in coarse if tile[2][0] == coarse[0][2][1]
                                               and tile[2][2] == coarse[0][2][2])
    edge_a = {round(y, 9) for x, y, _ in va if np.isclose(x, ba[1])}
    edge_b = {round(y, 9) for x, y, _ in vb if np.isclose(x, bb[0])}
    assert edge_a == edge_b


@pytest.mark.parametrize("seed", range(12))
def test_generated_courses_are_skiable(seed: int) -> None:
    course = generate_course(seed, GeneratorSpec(obstacles=seed % 3))
    course.validate()
    assert generate_course(seed, GeneratorSpec(obstacles=seed % 3)) == course
    angles = [a for _, a in course.slope.profile]
    assert all(5.0 <= a <= 9.0 for a in angles)
    colors = [g.color for g in course.gates]
    assert all(c1 != c2 for c1, c2 in itertools.pairwise(colors))
    xs = [g.x_m for g in course.gates]
    assert all(12.0 <= b - a <= 20.0 for a, b in itertools.pairwise(xs))
    # the line through the gates' turning sides needs no radius below the generator's bound
    from scipy.interpolate import CubicSpline

    pts_x = [course.start.x_m, *xs, course.finish_x_m]
    # passage points 0.7 m inside the turning pole (the pole nearer the axis)
    pts_y = [0.0] + [g.y_m - math.copysign(g.width_m / 2 - 0.7, g.y_m) for g in course.gates] + [0.0]
    sp = CubicSpline(pts_x, pts_y, bc_type="clamped")
    xx = np.linspace(pts_x[0], pts_x[-1], 2000)
    curv = np.abs(sp(xx, 2)) / (1 + sp(xx, 1) ** 2) ** 1.5
    assert 1.0 / curv.max() >= 9.0 - 1e-6
    assert len(course.obstacles) == seed % 3


def test_course_round_trip_and_validation(tmp_path) -> None:  # type: ignore[no-untyped-def]
    course = generate_course(7, GeneratorSpec(obstacles=2))
    path = tmp_path / "c.yaml"
    save_course(course, path)
    assert load_course(path) == course
    from autoski.config import to_mapping

    data = to_mapping(course)
    data["gates"][0]["color"] = "green"
    with pytest.raises(ConfigError, match=r"gates\[0\].color"):
        course_from_mapping(data, "c.yaml")
    data = to_mapping(course)
    data["gates"][2]["y_m"] = 30.0
    with pytest.raises(ConfigError, match=r"gates\[2\].y_m"):
        course_from_mapping(data, "c.yaml")
    data = to_mapping(course)
    data["obstacles"][0]["x_m"], data["obstacles"][0]["y_m"] = data["gates"][1]["x_m"], data["gates"][1]["y_m"] + 2.0
    with pytest.raises(ConfigError, match=r"obstacles\[0\]"):
        course_from_mapping(data, "c.yaml")
    assert isinstance(course, Course)
