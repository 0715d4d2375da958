"""The conditions an episode is skied and seen in: light, fog, falling snow, wind, moving skiers, the snow's
surface and the camera's own defects, as resolved records, and the presets a config or a course names.

The config section ``sim.conditions`` (``sim.config.ConditionsConfig``) names a preset and may set any parameter
of it; ``resolve`` gives the records here, every value filled (a parameter left unset takes the preset's). The
presets (``PRESETS``):

- ``clean``: the default; the light every frame was rendered under before the conditions existed (sun at
  63.4 deg elevation, ambient 0.75, diffuse 0.35), no fog, no snowfall, still panels, no moving skiers, flawless
  snow, a perfect camera: its frames are the same bits as without conditions.
- ``overcast``: flat light (ambient 0.95, diffuse 0.05, a cold grey light) and a haze of 250 m visibility.
- ``low_sun``: sun 12 deg above the horizon from the side, warm, with shadows (TinyRenderer's shadow pass).
- ``fog``: 80 m visibility (Koschmieder's law).
- ``snowfall``: light snowfall (0.6 flakes per m^3, 5 mm flakes falling at 1 m/s) in a 300 m haze.
- ``wind``: 8 m/s with gusts (intensity 0.35): the panels swing and twist.
- ``skiers``: six skiers in red and blue jackets skiing across and along the course.
- ``degraded_camera``: auto-exposure, signal-dependent noise (3 % of full scale on snow), motion blur of a
  1/250 s exposure (the longest a camera takes on sunlit snow), vignetting of 30 %, JPEG at quality 70 and 3 % of
  the frames dropped.
- ``combined``: overcast, wind and moving skiers together.

Physics: fog is Koschmieder's law (extinction 3.912 / visibility; a pixel at distance d keeps exp(-3.912 d / V)
of its radiance and takes the rest from the airlight); the panels are damped pendulums driven by the wind's
dynamic pressure (``sim.weather``). No equation of the paper is implemented here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType
from typing import Any, Literal, TypeVar

ConditionsPreset = Literal["clean", "overcast", "low_sun", "fog", "snowfall", "wind", "skiers", "degraded_camera",
                           "combined"]
"""The names ``sim.conditions.preset`` and a course file's ``conditions`` key take."""

JpegChroma = Literal["420", "422", "444"]
"""JPEG chroma subsampling: 4:2:0 halves the colour's resolution both ways, 4:2:2 across only, 4:4:4 keeps it."""

KOSCHMIEDER = 3.912  # -ln(0.02): the visibility is where a black object's contrast falls to 2 %


@dataclass(frozen=True)
class Light:
    """The sun and the sky: a directional light with ambient and diffuse parts (TinyRenderer's lighting)."""

    sun_elevation_deg: float = math.degrees(math.atan2(1.0, 0.5))  # the light before conditions: (0.4, 0.3, 1.0)
    sun_azimuth_deg: float = math.degrees(math.atan2(0.3, 0.4))  # from +x (downhill) toward +y (left)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.75
    diffuse: float = 0.35
    shadows: bool = False

    @property
    def direction(self) -> tuple[float, float, float]:
        """Unit vector toward the sun in W."""
        el, az = math.radians(self.sun_elevation_deg), math.radians(self.sun_azimuth_deg)
        return (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))


@dataclass(frozen=True)
class Fog:
    """Koschmieder fog: ``visibility_m`` 0 is clear air."""

    visibility_m: float = 0.0
    airlight: tuple[float, float, float] = (0.86, 0.88, 0.91)  # the fog's own colour, 0..1

    @property
    def extinction_per_m(self) -> float:
        return 0.0 if self.visibility_m <= 0.0 else KOSCHMIEDER / self.visibility_m


@dataclass(frozen=True)
class Snowfall:
    """Falling snowflakes around the camera: ``density_per_m3`` 0 is no snowfall."""

    density_per_m3: float = 0.0
    flake_diameter_mm: float = 5.0
    fall_speed_mps: float = 1.0
    radius_m: float = 12.0  # flakes are kept within this distance of the camera (farther ones are sub-pixel)


@dataclass(frozen=True)
class Wind:
    """Wind over the course: mean speed, gusts as a first-order (Ornstein-Uhlenbeck) process."""

    mean_speed_mps: float = 0.0
    direction_deg: float = 20.0  # where it blows toward, from +x (downhill, at the panels' faces) toward +y
    gust_intensity: float = 0.0  # standard deviation of the gusts over the mean speed
    gust_time_s: float = 2.0  # correlation time of the gusts
    panel_damping_ratio: float = 0.15


@dataclass(frozen=True)
class Skiers:
    """Moving skier-like figures (red and blue jackets) on the slope; seen only by the camera."""

    count: int = 0
    min_speed_mps: float = 3.0
    max_speed_mps: float = 9.0
    across_fraction: float = 0.5  # share that traverse the course; the others ski along it


@dataclass(frozen=True)
class Surface:
    """The snow's look: a seeded texture of grain, ruts and shading; ``texture_strength`` 0 is flawless snow."""

    texture_strength: float = 0.0
    texture_tile_m: float = 20.0


@dataclass(frozen=True)
class CameraEffects:
    """The camera's defects: every one off by default."""

    auto_exposure: bool = False
    exposure_bias_ev: float = 0.0
    auto_exposure_target: float = 0.55  # mean luminance, 0..1, the exposure settles to
    auto_exposure_time_s: float = 0.5
    exposure_time_s: float = 0.0  # motion blur from the trunk's angular rate during it (0: none)
    read_noise: float = 0.0  # standard deviation of the signal-independent noise, of full scale
    shot_noise: float = 0.0  # variance of the signal-dependent noise per unit signal, of full scale
    vignetting: float = 0.0  # relative fall-off of the brightness at the image corners
    jpeg_quality: int = 0  # 0: no compression
    jpeg_chroma: JpegChroma = "422"  # chroma subsampling: 4:2:2 is what MJPEG (UVC) camera streams use
    drop_probability: float = 0.0

    @property
    def enabled(self) -> bool:
        return (self.auto_exposure or self.exposure_bias_ev != 0.0 or self.exposure_time_s > 0.0
                or self.read_noise > 0.0 or self.shot_noise > 0.0 or self.vignetting > 0.0 or self.jpeg_quality > 0
                or self.drop_probability > 0.0)


@dataclass(frozen=True)
class Conditions:
    """Every condition of an episode, resolved (``resolve``)."""

    preset: ConditionsPreset = "clean"
    light: Light = field(default_factory=Light)
    fog: Fog = field(default_factory=Fog)
    snowfall: Snowfall = field(default_factory=Snowfall)
    wind: Wind = field(default_factory=Wind)
    skiers: Skiers = field(default_factory=Skiers)
    surface: Surface = field(default_factory=Surface)
    camera: CameraEffects = field(default_factory=CameraEffects)

    @property
    def image_effects(self) -> bool:
        """Whether a rendered frame is processed at all (fog, snowfall or the camera's defects)."""
        return self.fog.visibility_m > 0.0 or self.snowfall.density_per_m3 > 0.0 or self.camera.enabled


_OVERCAST = Conditions(preset="overcast", light=Light(sun_elevation_deg=70.0, color=(0.93, 0.95, 1.0), ambient=0.95,
                                                      diffuse=0.05),
                       fog=Fog(visibility_m=250.0, airlight=(0.80, 0.82, 0.85)))
_WIND = Wind(mean_speed_mps=8.0, gust_intensity=0.35)
_SKIERS = Skiers(count=6)

PRESETS: MappingProxyType[str, Conditions] = MappingProxyType({
    "clean": Conditions(),
    "overcast": _OVERCAST,
    "low_sun": Conditions(preset="low_sun", light=Light(sun_elevation_deg=12.0, sun_azimuth_deg=100.0,
                                                        color=(1.0, 0.88, 0.72), ambient=0.6, diffuse=0.6,
                                                        shadows=True)),
    "fog": Conditions(preset="fog", fog=Fog(visibility_m=80.0)),
    "snowfall": Conditions(preset="snowfall", light=Light(ambient=0.85, diffuse=0.15),
                           fog=Fog(visibility_m=300.0), snowfall=Snowfall(density_per_m3=0.6)),
    "wind": Conditions(preset="wind", wind=_WIND),
    "skiers": Conditions(preset="skiers", skiers=_SKIERS),
    "degraded_camera": Conditions(preset="degraded_camera", camera=CameraEffects(
        auto_exposure=True, exposure_time_s=0.004, read_noise=0.01, shot_noise=0.001, vignetting=0.3,
        jpeg_quality=70, drop_probability=0.03)),
    "combined": replace(_OVERCAST, preset="combined", wind=_WIND, skiers=_SKIERS),
})
"""The presets, every parameter set (see the module's docstring)."""

R = TypeVar("R")


def overlay(base: R, overrides: Any) -> R:
    """``base`` (a record of this module) with every field of ``overrides`` (a config section with the same field
    names, None where unset) that is set."""
    values = {f.name: getattr(overrides, f.name) for f in fields(overrides)}
    return replace(base, **{k: v for k, v in values.items() if v is not None})  # type: ignore[type-var]


def preset(name: str) -> Conditions:
    """The preset ``name``; KeyError names the allowed ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise KeyError(f"{name!r} is not one of {'|'.join(PRESETS)}") from None
