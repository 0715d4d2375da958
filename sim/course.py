"""Slalom courses: the course file of DESIGN.md section 6 (version 1), its validation, and a generator.

A course is a slope (angle profile along the fall line, cross angle, seeded bumps), a start state,
gates in order (poles at (x, y +- width/2), red and blue alternating), obstacles (keep-out discs),
a finish line and, optionally, the snow it is skied on (``snow``: a preset of
``autoski.foundation.records.SNOW_PRESETS``; unset, the config's ``snow`` section applies; the application
resolves it, ``autoski.config.for_course``) and the conditions it is seen in (``conditions``: a preset of
``sim.conditions.PRESETS``, which replaces the config's ``sim.conditions.preset``). ``load_course`` rejects
unknown keys, out-of-range values and geometry that cannot be skied (gates outside the slope or out of order, an
obstacle on a pole) with a ``ConfigError`` naming the file and the key.

``generate_course`` makes courses this robot can physically ski: slopes of 5-9 deg, gate spacing
and lateral offsets such that the sinusoidal line through the passage points needs no radius
tighter than ``min_line_radius_m`` (the carving radius at maximum edging is about 6.5 m, DESIGN.md
section 4), and obstacles placed beside the line with a clearance corridor left open. That is the
``easy`` tier; ``GeneratorSpec.for_difficulty`` adds ``medium`` and ``hard`` (a steep pitch to 12 or
16 deg, gates 10-15 m apart, larger offsets where the speed allows, obstacles 3-8 m after a gate on
the line out of it, snow drawn from the presets), each checked against a straight-run speed model
(v^2 kappa of the line within the planner's bound). ``generate_course`` takes a candidate filter
(``accept``) from the application, which holds the final test (a reference line the robot can ski).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from autoski.foundation.physics import GRAVITY_MPS2
from autoski.foundation.records import SNOW_PRESETS, SnowPreset
from autoski.foundation.schema import SEED_MAX, ConfigError, fld, from_mapping, read_yaml, to_mapping, write_yaml
from sim.conditions import ConditionsPreset
from sim.terrain import SlopeSpec, Terrain

COURSE_VERSION = 1
MAX_NAME_CHARS = 120
START_CLEARANCE_M = 1.0  # an obstacle disc keeps this far from the start point (the skis reach 0.5 m from it)


@dataclass(frozen=True)
class Bumps:
    amplitude_m: float = fld(0.0, lo=0.0, hi=1.0, unit="m", doc="RMS height of the bumps")
    wavelength_m: float = fld(8.0, lo=1.0, hi=100.0, unit="m")


EDGE_MARGIN_M = 0.5
"""The skier leaves the slope (an ``off_course`` end) this far inside its edge."""


@dataclass(frozen=True)
class Slope:
    length_m: float = fld(200.0, lo=20.0, hi=2000.0, unit="m")
    width_m: float = fld(40.0, lo=5.0, hi=500.0, unit="m")
    angle_deg: float = fld(7.0, lo=0.0, hi=30.0, unit="deg")
    cross_angle_deg: float = fld(0.0, lo=-15.0, hi=15.0, unit="deg")
    profile: tuple[tuple[float, float], ...] = fld([], doc="[[distance downhill m, angle deg], ...]")
    bumps: Bumps = field(default_factory=Bumps)

    @property
    def usable_half_width_m(self) -> float:
        """The largest |y| of the mid-ski point on the slope: beyond it an episode ends ``off_course`` (half the
        width less ``EDGE_MARGIN_M``)."""
        return self.width_m / 2.0 - EDGE_MARGIN_M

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
    snow: SnowPreset | None = fld(None, omit_none=True,
                                  doc="the snow skied (a preset of SNOW_PRESETS); unset: the config's snow section")
    conditions: ConditionsPreset | None = fld(None, omit_none=True,
                                              doc="the conditions (a preset of sim.conditions.PRESETS); unset: the "
                                                  "config's sim.conditions")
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


Difficulty = Literal["easy", "medium", "hard"]
DIFFICULTIES: tuple[str, ...] = ("easy", "medium", "hard")
GENERATOR_ATTEMPTS = 200  # candidates drawn per course before generate_course gives up


class CourseGenerationError(ConfigError):
    """No candidate of ``generate_course`` passed its own checks and the caller's ``accept`` filter in the
    attempts allowed (one line, like every bad input: a seed, a difficulty and gate/obstacle counts that do
    not make a skiable course)."""


@dataclass(frozen=True)
class GeneratorSpec:
    """How ``generate_course`` draws a course; the defaults make robot-skiable slaloms (the ``easy`` tier).

    ``for_difficulty`` gives the tiers: ``easy`` is exactly these defaults; ``medium`` and ``hard`` draw a
    steep pitch (``pitch_angle_deg``), tighter spacing, larger offsets where the speed allows them, obstacles
    ``obstacle_after_gate_m`` after a gate on the line out of it, and the snow from ``snow``."""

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
    # the tiers (easy ignores these)
    difficulty: Difficulty = "easy"
    snow: tuple[SnowPreset, ...] = ()  # presets the course's snow is drawn from (none: the course names none)
    pitch_angle_deg: tuple[float, float] = (10.0, 12.0)  # the steep pitch
    pitch_length_m: tuple[float, float] = (10.0, 25.0)  # its length at full angle (plus 10 m ramps each side)
    obstacle_after_gate_m: tuple[float, float] = (3.0, 8.0)
    obstacle_radius_m: tuple[float, float] = (0.3, 0.5)
    max_lateral_accel_mps2: float = 2.75  # the planner's bound on v^2 kappa (planner.max_lateral_accel_mps2)
    min_speed_mps: float = 3.0  # the speed model's least speed beyond the first 20 m (slower snow: steeper slopes)
    lateral_accel_use: float = 0.9  # share of that bound the line through the passage points may use
    avoid_clearance_m: float = 0.5  # line to disc edge when passing an obstacle (skis' half-width + a margin)
    drag_area_m2: float = 0.15  # speed model (air.drag_area_m2, robot mass, air density)
    mass_kg: float = 18.0
    air_density_kgpm3: float = 1.2

    @classmethod
    def for_difficulty(cls, difficulty: str, *, gates: int = 8, obstacles: int = 0) -> GeneratorSpec:
        """The tier ``difficulty`` (``easy`` | ``medium`` | ``hard``) with ``gates`` gates and ``obstacles``
        obstacles; ConfigError naming ``--difficulty`` for another name."""
        if difficulty not in DIFFICULTIES:
            raise ConfigError("--difficulty", "", f"{difficulty!r} is not one of {'|'.join(DIFFICULTIES)}")
        if difficulty == "easy":
            return cls(gates=gates, obstacles=obstacles)
        if difficulty == "medium":
            return cls(gates=gates, obstacles=obstacles, difficulty="medium", spacing_m=(11.0, 15.0),
                       offset_m=(1.6, 2.8), angle_deg=(2.0, 12.0), pitch_angle_deg=(10.0, 12.0),
                       min_line_radius_m=8.0, snow=("packed", "hard-pack", "slush"))
        return cls(gates=gates, obstacles=obstacles, difficulty="hard", spacing_m=(10.0, 14.0),
                   offset_m=(1.8, 3.2), angle_deg=(2.0, 16.0), pitch_angle_deg=(13.0, 16.0),
                   min_line_radius_m=7.5, bump_amplitude_m=(0.0, 0.06),
                   snow=("packed", "hard-pack", "slush", "ice"))


def _line_max_curvature(xs: list[float], ys: list[float]) -> float:
    """Largest curvature of the cubic spline through the passage points (a proxy for the skied line)."""
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(xs, ys, bc_type="clamped")
    xx = np.linspace(xs[0], xs[-1], 400)
    d1 = spline(xx, 1)
    d2 = spline(xx, 2)
    return float(np.max(np.abs(d2) / (1.0 + d1**2) ** 1.5))


def generate_course(seed: int, spec: GeneratorSpec | None = None, name: str | None = None,
                    accept: Callable[[Course], bool] | None = None) -> Course:
    """A seeded slalom course; the same seed and spec give the same course on every machine.

    Candidates come from one numpy Generator (seeded by ``seed``, and for the medium and hard tiers by the
    tier too) until one passes the generator's own geometric checks and ``accept`` (the caller's filter, e.g.
    a reference line the robot can ski; None: every candidate the checks pass), at most ``GENERATOR_ATTEMPTS``
    of them; then ``CourseGenerationError``. With ``accept=None`` the easy tier gives today's courses."""
    spec = spec or GeneratorSpec()
    if spec.difficulty == "easy":
        rng = np.random.default_rng(seed)
    else:
        rng = np.random.default_rng([seed, DIFFICULTIES.index(spec.difficulty)])
    rejected = 0
    for _attempt in range(GENERATOR_ATTEMPTS):
        course = _draw(rng, seed, spec, name) if spec.difficulty == "easy" else _draw_tier(rng, seed, spec, name)
        if course is None:
            continue
        if accept is None or accept(course):
            return course
        rejected += 1
    raise CourseGenerationError(
        f"--seed {seed}", "", f"no {spec.difficulty} course with {spec.gates} gates and {spec.obstacles} obstacles "
        f"in {GENERATOR_ATTEMPTS} candidates ({rejected} passed the generator's checks but not the course filter); "
        "try another seed or fewer gates or obstacles")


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


# ---- the medium and hard tiers ---------------------------------------------------------------

_RAMP_M = 10.0  # the steep pitch's ramps: the angle changes linearly over this distance each side
_SPLINE_PEAK = 1.15  # the clamped spline through alternating passage points bends ~1.15x the sine's A (pi/S)^2


def _speed_along(profile: tuple[tuple[float, float], ...], spec: GeneratorSpec, mu: float, start_x: float,
                 xx: np.ndarray) -> np.ndarray:
    """Speed (m/s) at the distances ``xx`` downhill of a straight run from the start (the generator's speed
    model: gravity along the fall line, kinetic friction ``mu`` on the snow-normal load, air drag; turns only
    add friction and skids, so the real run is slower)."""
    px = np.array([p[0] for p in profile])
    pa = np.radians(np.array([p[1] for p in profile]))
    drag = 0.5 * spec.air_density_kgpm3 * spec.drag_area_m2 / spec.mass_kg
    step = 0.5
    grid = np.arange(start_x, float(xx[-1]) + step, step)
    v2 = np.empty_like(grid)
    v2[0] = spec.start_speed_mps**2
    for i in range(1, len(grid)):
        a = float(np.interp(grid[i - 1], px, pa))
        accel = GRAVITY_MPS2 * (math.sin(a) - mu * math.cos(a)) - drag * v2[i - 1]
        v2[i] = max(v2[i - 1] + 2.0 * accel * step / math.cos(a), 0.25)  # at least 0.5 m/s
    return np.asarray(np.sqrt(np.interp(xx, grid, v2)), dtype=float)


def _line_fits(px: list[float], py: list[float], speed: Callable[[np.ndarray], np.ndarray],
               spec: GeneratorSpec) -> bool:
    """The clamped spline through (px, py) bends no tighter than ``min_line_radius_m`` and keeps v^2 kappa within
    ``lateral_accel_use`` of ``max_lateral_accel_mps2`` at the speed model's speeds."""
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(px, py, bc_type="clamped")
    xx = np.linspace(px[0], px[-1], 800)
    kappa = np.abs(spline(xx, 2)) / (1.0 + spline(xx, 1) ** 2) ** 1.5
    if float(kappa.max()) > 1.0 / spec.min_line_radius_m:
        return False
    return bool(np.all(speed(xx) ** 2 * kappa <= spec.lateral_accel_use * spec.max_lateral_accel_mps2))


def _tier_profile(rng: np.random.Generator, spec: GeneratorSpec, length: float,
                  mu: float) -> tuple[tuple[float, float], ...]:
    """Start pitch (to bring the start speed up), a middle section, a steep pitch somewhere between 30 % and 60 %
    of the slope (ramped in and out over ``_RAMP_M``), then a gentler run-out that bleeds speed. The gentle
    sections are set against the snow's friction angle atan(mu) (1.7 deg on ice, 5.7 deg on slush), so that the
    skier keeps going at about the same speed on any snow: 1-2.5 deg above it in the middle, 1.5 deg below to
    0.5 deg above it in the run-out, 0-1.5 deg above it at the bottom."""
    lo, hi = spec.angle_deg
    rest = math.degrees(math.atan(mu))

    def draw(a: float, b: float) -> float:
        a, b = max(lo, a), min(hi, b)
        return float(rng.uniform(a, max(a, b)))

    a0 = draw(max(6.5, rest + 2.5), 8.5)
    a1 = draw(rest + 1.0, rest + 2.5)
    ap = float(rng.uniform(*spec.pitch_angle_deg))
    a2 = draw(rest - 1.5, rest + 0.5)
    a3 = draw(rest, rest + 1.5)
    pitch = rng.uniform(*spec.pitch_length_m)
    x_in = rng.uniform(0.3, 0.6) * length
    x_in = min(x_in, length - pitch - 2.0 * _RAMP_M - 5.0)
    points = [(0.0, a0), (round(0.5 * x_in, 1), a1), (round(x_in, 1), a1), (round(x_in + _RAMP_M, 1), ap),
              (round(x_in + _RAMP_M + pitch, 1), ap), (round(x_in + 2 * _RAMP_M + pitch, 1), a2),
              (float(length), a3)]
    return tuple((x, round(a, 2)) for x, a in points)


def _draw_tier(rng: np.random.Generator, seed: int, spec: GeneratorSpec, name: str | None) -> Course | None:
    """One candidate of the medium or hard tier, None when it fails the generator's own checks.

    Order of the draws (one stream): snow, gate spacings, slope profile, then per gate its side-alternating
    offset, bounded by what the speed model allows there (the larger offsets where the skier is slow), then the
    obstacles, then the bumps."""
    start_x = 5.0
    snow: SnowPreset | None = spec.snow[int(rng.integers(0, len(spec.snow)))] if spec.snow else None
    mu = SNOW_PRESETS[snow or "packed"].friction_coefficient
    xs: list[float] = []
    x = spec.first_gate_x_m + rng.uniform(-2.0, 2.0)
    for _ in range(spec.gates):
        xs.append(x)
        x += rng.uniform(*spec.spacing_m)
    finish = xs[-1] + 25.0 if xs else start_x + 60.0
    length = math.ceil(finish + 15.0)
    if length < 2 * _RAMP_M + spec.pitch_length_m[1] + 40.0:
        length = math.ceil(2 * _RAMP_M + spec.pitch_length_m[1] + 40.0)
    profile = _tier_profile(rng, spec, float(length), mu)

    grid = np.arange(start_x, finish + 1.0, 0.5)
    v_grid = _speed_along(profile, spec, mu, start_x, grid)

    def speed(xx: np.ndarray) -> np.ndarray:
        return np.asarray(np.interp(xx, grid, v_grid), dtype=float)

    # the skier keeps going: the straight run's speed stays above min_speed_mps once under way (turns are slower)
    if float(speed(np.arange(start_x + 20.0, finish, 1.0)).min()) < spec.min_speed_mps:
        return None

    v_gates = speed(np.array(xs)) if xs else np.array([])
    half_w = spec.gate_width_m / 2.0
    inset = half_w - spec.pass_margin_m  # passage amplitude = offset - inset
    ys: list[float] = []
    side = 1.0 if rng.random() < 0.5 else -1.0
    for i, gx in enumerate(xs):
        gap = min(gx - (xs[i - 1] if i else start_x), (xs[i + 1] if i + 1 < len(xs) else finish) - gx)
        kappa_ok = min(1.0 / spec.min_line_radius_m,
                       spec.lateral_accel_use * spec.max_lateral_accel_mps2 / float(v_gates[i]) ** 2)
        amp_max = kappa_ok * (gap / math.pi) ** 2 / _SPLINE_PEAK
        hi = min(spec.offset_m[1], inset + amp_max)
        lo = min(spec.offset_m[0], hi)
        ys.append(side * rng.uniform(lo, hi))
        side = -side
    px = [start_x, *xs, finish]
    py = [0.0, *(y - math.copysign(inset, y) for y in ys), 0.0]
    if len(px) >= 3 and not _line_fits(px, py, speed, spec):
        return None
    obstacles = _tier_obstacles(rng, spec, xs, ys, px, py, speed)
    if obstacles is None:
        return None
    gates = tuple(
        Gate(x_m=round(gx, 2), y_m=round(gy, 2), width_m=spec.gate_width_m, color="red" if i % 2 == 0 else "blue")
        for i, (gx, gy) in enumerate(zip(xs, ys)))
    bumps = Bumps(amplitude_m=round(float(rng.uniform(*spec.bump_amplitude_m)), 3), wavelength_m=8.0)
    slope = Slope(length_m=float(length), width_m=spec.width_m, angle_deg=profile[0][1], cross_angle_deg=0.0,
                  profile=profile, bumps=bumps)
    course = Course(version=COURSE_VERSION, name=name or f"generated-{spec.difficulty}-{seed}", seed=seed,
                    snow=snow, slope=slope,
                    start=Start(x_m=start_x, y_m=0.0, heading_deg=0.0, speed_mps=spec.start_speed_mps),
                    gates=gates, obstacles=tuple(obstacles), finish_x_m=float(finish))
    course.validate()
    return course


def _tier_obstacles(rng: np.random.Generator, spec: GeneratorSpec, xs: list[float], ys: list[float],
                    px: list[float], py: list[float],
                    speed: Callable[[np.ndarray], np.ndarray]) -> list[Obstacle] | None:
    """``spec.obstacles`` discs, each ``obstacle_after_gate_m`` after a gate (at most one per gate) on the line
    from that gate's passage point toward the next one (the line runs through the disc or within 0.1 m of its
    edge: with the skis' half-width it must be avoided), each with a way round: passing ``avoid_clearance_m``
    beside the disc on the nearer side is a side step D, in and out of it along half-cosines from the passage
    points around it (a before the disc, b after it), which bends the line by up to D pi^2 / (2 min(a, b)^2) more,
    within the curvature and v^2 kappa bounds at the speed model's speed there. None when they cannot all be
    placed."""
    if spec.obstacles == 0:
        return []
    if not xs:
        return None
    from scipy.interpolate import CubicSpline

    base = CubicSpline(px, py, bc_type="clamped")
    kappa_max = 1.0 / spec.min_line_radius_m
    accel_max = spec.lateral_accel_use * spec.max_lateral_accel_mps2
    half_w = spec.gate_width_m / 2.0
    obstacles: list[Obstacle] = []
    free = list(range(len(xs)))
    tries = 0
    while len(obstacles) < spec.obstacles and free and tries < 20 * spec.obstacles:
        tries += 1
        k = free[int(rng.integers(0, len(free)))]
        ox = xs[k] + rng.uniform(*spec.obstacle_after_gate_m)
        radius = float(rng.uniform(*spec.obstacle_radius_m))
        off = float(rng.uniform(-1.0, 1.0)) * (radius + 0.1)  # disc centre off the line
        after, before = ox - px[k + 1], px[k + 2] - ox  # passage point of gate k, then of the next gate or finish
        if before < 4.0:
            continue
        line_y = float(base(ox))
        oy = line_y + off
        if abs(oy) > spec.width_m / 2.0 - 3.0:
            continue
        if any(math.hypot(ox - o.x_m, oy - o.y_m) < 8.0 or abs(ox - o.x_m) < 1.0 for o in obstacles):
            continue
        if any(math.hypot(ox - gx, oy - (gy + s * half_w)) < radius + 1.5 for gx, gy in zip(xs, ys)
               for s in (-1, 1)):
            continue
        step = radius + spec.avoid_clearance_m - abs(off)  # the side step on the nearer side
        kappa = abs(float(base(ox, 2))) + 0.5 * math.pi**2 * step / min(after, before) ** 2
        if kappa > kappa_max or float(speed(np.array([ox]))[0]) ** 2 * kappa > accel_max:
            continue
        kind: Literal["rock", "tree"] = "rock" if rng.random() < 0.6 else "tree"
        obstacles.append(Obstacle(x_m=round(ox, 2), y_m=round(oy, 2), radius_m=round(radius, 2), kind=kind))
        free.remove(k)
    if len(obstacles) < spec.obstacles:
        return None
    obstacles.sort(key=lambda o: o.x_m)
    return obstacles
