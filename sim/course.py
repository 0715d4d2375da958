"""Slalom courses: the course file of DESIGN.md section 6 (version 1), its validation, and a generator.

A course is a slope (angle profile along the fall line, cross angle, seeded bumps), a start state,
gates in order (poles at (x, y +- width/2), red and blue alternating), obstacles (keep-out discs)
and a finish line. ``load_course`` rejects unknown keys, out-of-range values and geometry that
cannot be skied (gates outside the slope or out of order, an obstacle on a pole) with a
``ConfigError`` naming the file and the key.

``generate_course`` makes courses this robot can physically ski: slopes of 5-9 deg, gate spacing
and lateral offsets such that the sinusoidal line through the passage points needs no radius
tighter than ``min_line_radius_m`` (the carving radius at maximum edging is about 6.5 m, DESIGN.md
section 4), and obstacles placed beside the line with a clearance corridor left open.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from autoski.foundation.schema import SEED_MAX, ConfigError, fld, from_mapping, read_yaml, to_mapping, write_yaml
from sim.terrain import SlopeSpec, Terrain

COURSE_VERSION = 1
MAX_NAME_CHARS = 120
START_CLEARANCE_M = 1.0  # an obstacle disc keeps this far from the start point (the skis reach 0.5 m from it)


@dataclass(frozen=True)
class Bumps:
    amplitude_m: float = fld(0.0, lo=0.0, hi=1.0, unit="m", doc="RMS height of the bumps")
    wavelength_m: float = fld(8.0, lo=1.0, hi=100.0, unit="m")


@dataclass(frozen=True)
class Slope:
    length_m: float = fld(200.0, lo=20.0, hi=2000.0, unit="m")
    width_m: float = fld(40.0, lo=5.0, hi=500.0, unit="m")
    angle_deg: float = fld(7.0, lo=0.0, hi=30.0, unit="deg")
    cross_angle_deg: float = fld(0.0, lo=-15.0, hi=15.0, unit="deg")
    profile: tuple[tuple[float, float], ...] = fld([], doc="[[distance downhill m, angle deg], ...]")
    bumps: Bumps = field(default_factory=Bumps)

    def validate(self) -> None:
        last = -math.inf
        for i, (x, a) in enumerate(self.profile):
            if not 0.0 <= x <= self.length_m:
                raise ConfigError("", f"profile[{i}]", f"distance {x:g} is outside [0, {self.length_m:g}] m")
            if x <= last:
                raise ConfigError("", f"profile[{i}]", "distances must increase")
            if not 0.0 <= a <= 30.0:
                raise ConfigError("", f"profile[{i}]", f"angle {a:g} is outside [0, 30] deg")
            last = x


@dataclass(frozen=True)
class Start:
    x_m: float = fld(5.0, lo=0.0, unit="m")
    y_m: float = fld(0.0, unit="m")
    heading_deg: float = fld(0.0, lo=-80.0, hi=80.0, unit="deg", doc="from the fall line, positive left")
    speed_mps: float = fld(2.0, lo=0.0, hi=30.0, unit="m/s")


@dataclass(frozen=True)
class Gate:
    x_m: float = fld(0.0, lo=0.0, unit="m")
    y_m: float = fld(0.0, unit="m")
    width_m: float = fld(4.0, lo=0.5, hi=20.0, unit="m", doc="pole to pole")
    color: Literal["red", "blue"] = fld("red")

    def poles(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(left pole, right pole) positions (x, y) in W; left is +y."""
        return (self.x_m, self.y_m + self.width_m / 2.0), (self.x_m, self.y_m - self.width_m / 2.0)


@dataclass(frozen=True)
class Obstacle:
    x_m: float = fld(0.0, lo=0.0, unit="m")
    y_m: float = fld(0.0, unit="m")
    radius_m: float = fld(0.5, lo=0.05, hi=10.0, unit="m")
    kind: Literal["rock", "tree"] = fld("rock")


@dataclass(frozen=True)
class Course:
    version: int = fld(COURSE_VERSION, lo=1, hi=1)
    name: str = fld("course")
    seed: int = fld(0, lo=0, hi=SEED_MAX, doc="terrain noise")
    slope: Slope = field(default_factory=Slope)
    start: Start = field(default_factory=Start)
    gates: tuple[Gate, ...] = fld([])
    obstacles: tuple[Obstacle, ...] = fld([])
    finish_x_m: float = fld(190.0, lo=0.0, unit="m")

    def validate(self) -> None:
        if not 1 <= len(self.name) <= MAX_NAME_CHARS or not self.name.isprintable():
            raise ConfigError("", "name", f"must be 1 to {MAX_NAME_CHARS} printable characters "
                              f"(got {len(self.name)} characters)")
        half = self.slope.width_m / 2.0
        if not 0.0 <= self.start.x_m < self.slope.length_m:
            raise ConfigError("", "start.x_m",
                              f"{self.start.x_m:g} is outside the slope [0, {self.slope.length_m:g}) m")
        if abs(self.start.y_m) > half - 1.0:
            raise ConfigError("", "start.y_m",
                              f"{self.start.y_m:g} is outside the slope [{-half + 1:g}, {half - 1:g}] m")
        if not self.start.x_m < self.finish_x_m <= self.slope.length_m:
            raise ConfigError("", "finish_x_m", f"{self.finish_x_m:g} must lie in ({self.start.x_m:g}, "
                              f"{self.slope.length_m:g}] m (after the start, on the slope)")
        last = self.start.x_m
        for i, g in enumerate(self.gates):
            if not last < g.x_m < self.finish_x_m:
                raise ConfigError("", f"gates[{i}].x_m", f"{g.x_m:g} must lie in ({last:g}, {self.finish_x_m:g}) m "
                                  "(gates in order, before the finish)")
            if abs(g.y_m) + g.width_m / 2.0 > half:
                raise ConfigError("", f"gates[{i}].y_m", f"{g.y_m:g}: a pole lies outside the slope "
                                  f"(|y| + width/2 <= {half:g} m)")
            last = g.x_m
        for i, o in enumerate(self.obstacles):
            if not 0.0 <= o.x_m <= self.slope.length_m or abs(o.y_m) > half:
                raise ConfigError("", f"obstacles[{i}]", f"({o.x_m:g}, {o.y_m:g}) is outside the slope")
            start_gap = math.hypot(o.x_m - self.start.x_m, o.y_m - self.start.y_m) - o.radius_m
            if start_gap < START_CLEARANCE_M:
                raise ConfigError("", f"obstacles[{i}]", f"reaches within {max(start_gap, 0.0):.2f} m of the start "
                                  f"point (at least {START_CLEARANCE_M:g} m: the robot starts there)")
            for j, g in enumerate(self.gates):
                for pole in g.poles():
                    if math.hypot(o.x_m - pole[0], o.y_m - pole[1]) < o.radius_m + 0.3:
                        raise ConfigError("", f"obstacles[{i}]", f"covers a pole of gates[{j}]")

    def slope_spec(self) -> SlopeSpec:
        s = self.slope
        return SlopeSpec(length_m=s.length_m, width_m=s.width_m, angle_deg=s.angle_deg,
                         cross_angle_deg=s.cross_angle_deg, profile=s.profile,
                         bump_amplitude_m=s.bumps.amplitude_m, bump_wavelength_m=s.bumps.wavelength_m)

    def terrain(self, cell_m: float) -> Terrain:
        return Terrain(self.slope_spec(), cell_m, self.seed)


def check_closed_loop_course(course: Course, source: str) -> None:
    """Refuse (ConfigError naming ``source``) a course that a closed-loop run cannot be scored on: one without
    gates would pass every one of its none (pass rate 1.0). An open-loop run on an empty slope stays valid."""
    if not course.gates:
        raise ConfigError(source, "gates", "a closed-loop episode needs at least one gate (the course has none: "
                          "it would score a gate pass rate of 1.0; an open-loop run may ski an empty slope)")


def load_course(path: Path) -> Course:
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(str(path), "", "not a course file (expected a mapping with version, slope, gates, ...)")
    if "version" not in data:
        raise ConfigError(str(path), "version", f"missing (this reader knows version {COURSE_VERSION})")
    return from_mapping(Course, data, str(path))


def save_course(course: Course, path: Path) -> None:
    write_yaml(path, to_mapping(course))


def course_from_mapping(data: dict[str, object], source: str) -> Course:
    return from_mapping(Course, data, source)


# --------------------------------------------------------------------------------------------
# Generator
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GeneratorSpec:
    """How ``generate_course`` draws a course; the defaults make robot-skiable slaloms."""

    gates: int = 8
    obstacles: int = 0
    first_gate_x_m: float = 22.0
    spacing_m: tuple[float, float] = (14.0, 17.0)
    offset_m: tuple[float, float] = (1.4, 2.2)  # |y| of the gate centre from the course axis
    gate_width_m: float = 4.0
    angle_deg: tuple[float, float] = (5.0, 9.0)
    width_m: float = 40.0
    bump_amplitude_m: tuple[float, float] = (0.0, 0.04)
    start_speed_mps: float = 2.0
    pass_margin_m: float = 0.7  # passage point inside the turning pole
    min_line_radius_m: float = 9.0


def _line_max_curvature(xs: list[float], ys: list[float]) -> float:
    """Largest curvature of the cubic spline through the passage points (a proxy for the skied line)."""
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(xs, ys, bc_type="clamped")
    xx = np.linspace(xs[0], xs[-1], 400)
    d1 = spline(xx, 1)
    d2 = spline(xx, 2)
    return float(np.max(np.abs(d2) / (1.0 + d1**2) ** 1.5))


def generate_course(seed: int, spec: GeneratorSpec | None = None, name: str | None = None) -> Course:
    """A seeded slalom course; the same seed gives the same course on every machine."""
    spec = spec or GeneratorSpec()
    rng = np.random.default_rng(seed)
    for _attempt in range(200):
        course = _draw(rng, seed, spec, name)
        if course is not None:
            return course
    raise RuntimeError(f"no feasible course for seed {seed} with {spec}")


def _draw(rng: np.random.Generator, seed: int, spec: GeneratorSpec, name: str | None) -> Course | None:
    start_x = 5.0
    xs, ys = [], []
    side = 1.0 if rng.random() < 0.5 else -1.0
    x = spec.first_gate_x_m + rng.uniform(-2.0, 2.0)
    for _ in range(spec.gates):
        xs.append(x)
        ys.append(side * rng.uniform(*spec.offset_m))
        side = -side
        x += rng.uniform(*spec.spacing_m)
    finish = xs[-1] + 25.0 if xs else start_x + 60.0
    length = math.ceil(finish + 15.0)
    # passage points: inside of each gate's turning pole (the one nearer the axis) by the margin
    half_w = spec.gate_width_m / 2.0
    px = [start_x, *xs, finish]
    py = [0.0]
    for y in ys:
        turning_pole = y - math.copysign(half_w, y)
        py.append(turning_pole + math.copysign(spec.pass_margin_m, y))  # inside the gate
    py.append(0.0)
    if len(px) >= 3 and _line_max_curvature(px, py) > 1.0 / spec.min_line_radius_m:
        return None
    # slope: steeper start to accelerate from the start speed, gentler below (speed about 5 m/s)
    # (with mu 0.07 and CdA 0.15 the straight-run terminal speed is about 6 m/s at 5 deg, 8 m/s at 6 deg)
    a0 = rng.uniform(max(spec.angle_deg[0], 6.5), min(spec.angle_deg[1], 8.0))
    a1 = rng.uniform(spec.angle_deg[0], min(spec.angle_deg[1], 6.0))
    a2 = rng.uniform(spec.angle_deg[0], min(spec.angle_deg[1], 5.5))
    profile = ((0.0, round(a0, 2)), (round(0.35 * length, 1), round(a1, 2)), (float(length), round(a2, 2)))
    obstacles: list[Obstacle] = []
    tries = 0
    while len(obstacles) < spec.obstacles and tries < 500:
        tries += 1
        k = int(rng.integers(0, max(1, len(xs) - 1)))
        ox = rng.uniform(xs[k] + 5.0, xs[k + 1] - 5.0) if len(xs) >= 2 else rng.uniform(start_x + 15.0, finish - 5.0)
        line_y = float(np.interp(ox, px, py))
        radius = float(rng.uniform(0.3, 0.6))
        # the disc's edge 0-0.4 m beside the line through the passage points: the skis' footprint
        # (half-width 0.18 m) plus a margin crosses it, so the line must bend by up to about 0.5 m,
        # and the other side stays open
        oy = line_y + float(rng.choice([-1.0, 1.0])) * (radius + rng.uniform(0.0, 0.4))
        if abs(oy) > spec.width_m / 2.0 - 2.0:
            continue
        if any(math.hypot(ox - o.x_m, oy - o.y_m) < 8.0 for o in obstacles):
            continue
        if any(math.hypot(ox - gx, oy - (gy + s * half_w)) < radius + 1.5 for gx, gy in zip(xs, ys)
               for s in (-1, 1)):
            continue
        kind: Literal["rock", "tree"] = "rock" if rng.random() < 0.6 else "tree"
        obstacles.append(Obstacle(x_m=round(ox, 2), y_m=round(oy, 2), radius_m=round(radius, 2), kind=kind))
    if len(obstacles) < spec.obstacles:
        return None
    gates = tuple(
        Gate(x_m=round(gx, 2), y_m=round(gy, 2), width_m=spec.gate_width_m, color="red" if i % 2 == 0 else "blue")
        for i, (gx, gy) in enumerate(zip(xs, ys)))
    bumps = Bumps(amplitude_m=round(float(rng.uniform(*spec.bump_amplitude_m)), 3), wavelength_m=8.0)
    slope = Slope(length_m=float(length), width_m=spec.width_m, angle_deg=round(a0, 2), cross_angle_deg=0.0,
                  profile=profile, bumps=bumps)
    course = Course(version=COURSE_VERSION, name=name or f"generated-{seed}", seed=seed, slope=slope,
                    start=Start(x_m=start_x, y_m=0.0, heading_deg=0.0, speed_mps=spec.start_speed_mps),
                    gates=gates, obstacles=tuple(obstacles), finish_x_m=float(finish))
    course.validate()
    return course
