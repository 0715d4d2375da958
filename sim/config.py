"""The simulator's config sections: ``sim`` (rates, pybullet contact, terrain and render detail, episode limits),
``sim.sensors`` (the noise of the robot's own sensors) and ``sim.conditions`` (light, fog, snowfall, wind, moving
skiers, the snow's look, the camera's defects: a preset of ``sim.conditions.PRESETS`` and any of its parameters),
and ``SimulatorSetup``, everything one episode of the simulator reads.

The sim layer owns these records (DESIGN.md sections 2 and 6: the key names are the config file's); the
physical records it shares with the autonomy layers (robot, ski, snow, air, camera, gate geometry) live in the
foundation (``autoski.foundation.records``). The application assembles a ``SimulatorSetup`` from its config;
the simulator reads nothing else. No paper equation is implemented here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from autoski.foundation.records import (
    AirConfig,
    CameraConfig,
    GateGeometryConfig,
    RobotConfig,
    SkiConfig,
    SnowConfig,
)
from autoski.foundation.schema import ConfigError, fld, section
from sim.conditions import Conditions, ConditionsPreset, JpegChroma, overlay, preset

_UNSET = "unset: the preset's"

Renderer = Literal["tiny", "egl"]


@dataclass(frozen=True)
class SensorsConfig:
    """Noise of the robot's own sensors (the observation; truth is exact)."""

    odometry_position_noise_m: float = fld(0.02, lo=0.0, hi=1.0, unit="m",
                                           doc="white noise on the odometry position")
    odometry_heading_noise_deg: float = fld(0.2, lo=0.0, hi=10.0, unit="deg",
                                            doc="white noise on the odometry heading")
    odometry_drift_fraction: float = fld(0.005, lo=0.0, hi=0.1, unit="m/m",
                                         doc="odometry position drift per metre travelled (random walk scale)")
    heading_drift_deg_per_s: float = fld(0.05, lo=0.0, hi=5.0, unit="deg/s",
                                         doc="odometry heading random-walk rate")
    speed_noise_mps: float = fld(0.03, lo=0.0, hi=1.0, unit="m/s", doc="white noise on the speed estimate")
    imu_accel_noise_mps2: float = fld(0.05, lo=0.0, hi=5.0, unit="m/s^2", doc="accelerometer white noise")
    imu_gyro_noise_radps: float = fld(0.002, lo=0.0, hi=1.0, unit="rad/s", doc="gyro white noise")
    joint_position_noise: float = fld(0.0, lo=0.0, hi=0.01, unit="m|rad", doc="joint encoder noise")


@dataclass(frozen=True)
class LightConfig:
    sun_elevation_deg: float | None = fld(None, lo=1.0, hi=90.0, unit="deg", omit_none=True,
                                          doc=f"the sun's elevation ({_UNSET})")
    sun_azimuth_deg: float | None = fld(None, lo=-360.0, hi=360.0, unit="deg", omit_none=True,
                                        doc=f"toward the sun, from +x (downhill) toward +y ({_UNSET})")
    color: tuple[float, float, float] | None = fld(None, lo=0.0, hi=1.5, omit_none=True,
                                                   doc=f"the light's colour, RGB ({_UNSET})")
    ambient: float | None = fld(None, lo=0.0, hi=1.5, omit_none=True, doc=f"ambient coefficient ({_UNSET})")
    diffuse: float | None = fld(None, lo=0.0, hi=1.5, omit_none=True, doc=f"diffuse coefficient ({_UNSET})")
    shadows: bool | None = fld(None, omit_none=True,
                               doc=f"cast shadows (TinyRenderer's shadow pass: about twice the render time; {_UNSET})")


@dataclass(frozen=True)
class FogConfig:
    visibility_m: float | None = fld(None, lo=0.0, hi=100000.0, unit="m", omit_none=True,
                                     doc=f"Koschmieder visibility, 0: clear ({_UNSET})")
    airlight: tuple[float, float, float] | None = fld(None, lo=0.0, hi=1.0, omit_none=True,
                                                      doc=f"the fog's colour, RGB ({_UNSET})")


@dataclass(frozen=True)
class SnowfallConfig:
    density_per_m3: float | None = fld(None, lo=0.0, hi=20.0, unit="1/m^3", omit_none=True,
                                       doc=f"falling flakes per cubic metre, 0: none ({_UNSET})")
    flake_diameter_mm: float | None = fld(None, lo=0.5, hi=30.0, unit="mm", omit_none=True, doc=f"({_UNSET})")
    fall_speed_mps: float | None = fld(None, lo=0.1, hi=5.0, unit="m/s", omit_none=True, doc=f"({_UNSET})")
    radius_m: float | None = fld(None, lo=1.0, hi=50.0, unit="m", omit_none=True,
                                 doc=f"flakes kept within this distance of the camera ({_UNSET})")


@dataclass(frozen=True)
class WindConfig:
    mean_speed_mps: float | None = fld(None, lo=0.0, hi=30.0, unit="m/s", omit_none=True,
                                       doc=f"mean wind speed, 0: still panels ({_UNSET})")
    direction_deg: float | None = fld(None, lo=-360.0, hi=360.0, unit="deg", omit_none=True,
                                      doc=f"where the wind blows toward, from +x toward +y ({_UNSET})")
    gust_intensity: float | None = fld(None, lo=0.0, hi=1.0, omit_none=True,
                                       doc=f"gusts' standard deviation over the mean speed ({_UNSET})")
    gust_time_s: float | None = fld(None, lo=0.1, hi=60.0, unit="s", omit_none=True,
                                    doc=f"gusts' correlation time ({_UNSET})")
    panel_damping_ratio: float | None = fld(None, lo=0.01, hi=2.0, omit_none=True,
                                            doc=f"damping ratio of a panel's swing and twist ({_UNSET})")


@dataclass(frozen=True)
class SkiersConfig:
    count: int | None = fld(None, lo=0, hi=50, omit_none=True,
                            doc=f"moving skier-like figures, seen by the camera only ({_UNSET})")
    min_speed_mps: float | None = fld(None, lo=0.5, hi=30.0, unit="m/s", omit_none=True, doc=f"({_UNSET})")
    max_speed_mps: float | None = fld(None, lo=0.5, hi=30.0, unit="m/s", omit_none=True, doc=f"({_UNSET})")
    across_fraction: float | None = fld(None, lo=0.0, hi=1.0, omit_none=True,
                                        doc=f"share that traverse the course, the others ski along it ({_UNSET})")


@dataclass(frozen=True)
class SurfaceConfig:
    texture_strength: float | None = fld(None, lo=0.0, hi=1.0, omit_none=True,
                                         doc=f"contrast of the snow's grain, ruts and shading, 0: flawless ({_UNSET})")
    texture_tile_m: float | None = fld(None, lo=2.0, hi=200.0, unit="m", omit_none=True,
                                       doc=f"the texture's repeat on the terrain ({_UNSET})")


@dataclass(frozen=True)
class CameraEffectsConfig:
    auto_exposure: bool | None = fld(None, omit_none=True, doc=f"automatic exposure over time ({_UNSET})")
    exposure_bias_ev: float | None = fld(None, lo=-4.0, hi=4.0, unit="EV", omit_none=True, doc=f"({_UNSET})")
    auto_exposure_target: float | None = fld(None, lo=0.05, hi=0.95, omit_none=True,
                                             doc=f"mean luminance the exposure settles to ({_UNSET})")
    auto_exposure_time_s: float | None = fld(None, lo=0.01, hi=10.0, unit="s", omit_none=True,
                                             doc=f"time constant of the auto-exposure ({_UNSET})")
    exposure_time_s: float | None = fld(None, lo=0.0, hi=0.1, unit="s", omit_none=True,
                                        doc=f"motion blur from the trunk's rotation during it, 0: none ({_UNSET})")
    read_noise: float | None = fld(None, lo=0.0, hi=0.2, omit_none=True,
                                   doc=f"signal-independent noise, of full scale ({_UNSET})")
    shot_noise: float | None = fld(None, lo=0.0, hi=0.1, omit_none=True,
                                   doc=f"signal-dependent noise variance per unit signal ({_UNSET})")
    vignetting: float | None = fld(None, lo=0.0, hi=0.9, omit_none=True,
                                   doc=f"brightness fall-off at the corners ({_UNSET})")
    jpeg_quality: int | None = fld(None, lo=0, hi=100, omit_none=True, doc=f"JPEG quality, 0: none ({_UNSET})")
    jpeg_chroma: JpegChroma | None = fld(None, omit_none=True,
                                         doc=f"JPEG chroma subsampling, 4:2:0 halves the colour's height too "
                                             f"({_UNSET})")
    drop_probability: float | None = fld(None, lo=0.0, hi=0.5, omit_none=True,
                                         doc=f"probability that a frame is lost ({_UNSET})")


@dataclass(frozen=True)
class ConditionsConfig:
    """A preset of ``sim.conditions.PRESETS`` and any of its parameters (unset: the preset's)."""

    preset: ConditionsPreset = fld("clean", doc="the conditions preset (a course's `conditions` key replaces it)")
    light: LightConfig = section(LightConfig)
    fog: FogConfig = section(FogConfig)
    snowfall: SnowfallConfig = section(SnowfallConfig)
    wind: WindConfig = section(WindConfig)
    skiers: SkiersConfig = section(SkiersConfig)
    surface: SurfaceConfig = section(SurfaceConfig)
    camera: CameraEffectsConfig = section(CameraEffectsConfig)

    def validate(self) -> None:
        r = self.resolved
        if r.skiers.min_speed_mps > r.skiers.max_speed_mps:
            raise ConfigError("", "skiers.min_speed_mps", f"{r.skiers.min_speed_mps:g} exceeds skiers.max_speed_mps "
                              f"{r.skiers.max_speed_mps:g}")

    @property
    def resolved(self) -> Conditions:
        """The conditions with every parameter filled: the preset's, overridden by those set here."""
        base = preset(self.preset)
        return Conditions(preset=self.preset, light=overlay(base.light, self.light), fog=overlay(base.fog, self.fog),
                          snowfall=overlay(base.snowfall, self.snowfall), wind=overlay(base.wind, self.wind),
                          skiers=overlay(base.skiers, self.skiers), surface=overlay(base.surface, self.surface),
                          camera=overlay(base.camera, self.camera))

    @property
    def name(self) -> str:
        """The preset's name, with ``+`` when parameters of it are overridden (reports break results down by it)."""
        return self.preset if self.resolved == preset(self.preset) else f"{self.preset}+"


@dataclass(frozen=True)
class SimConfig:
    physics_hz: int = fld(400, lo=100, hi=4000, unit="Hz", doc="pybullet step rate")
    control_hz: int = fld(100, lo=10, hi=1000, unit="Hz", doc="rate of observations and commands")
    solver_iterations: int = fld(30, lo=5, hi=500, doc="pybullet constraint-solver iterations")
    contact_friction: float = fld(1.5, lo=0.1, hi=5.0,
                                  doc="pybullet ski-snow contact friction (must exceed snow.edge_grip)")
    contact_stiffness_npm: float = fld(30000.0, lo=1000.0, hi=1.0e7, unit="N/m",
                                       doc="ski-snow contact stiffness per contact point (soft snow)")
    contact_damping_nspm: float = fld(1000.0, lo=1.0, hi=1.0e5, unit="N s/m", doc="ski-snow contact damping")
    terrain_cell_m: float = fld(1.0, lo=0.1, hi=5.0, unit="m", doc="terrain grid spacing")
    render_tile_m: float = fld(10.0, lo=2.0, hi=100.0, unit="m", doc="terrain render tile size")
    render_lod_m: float = fld(15.0, lo=0.0, hi=500.0, unit="m",
                              doc="terrain tiles farther than this are drawn from every 2nd grid node, farther "
                                  "than twice it from every 4th (0: all at full detail)")
    distractors: int = fld(0, lo=0, hi=50, doc="red/blue skier-like distractor objects placed beside the course")
    renderer: Renderer = fld("tiny", doc="the camera's renderer: tiny (pybullet's TinyRenderer, CPU) or egl "
                                         "(pybullet's EGL plugin, OpenGL: a GPU where there is one)")
    max_time_s: float = fld(120.0, lo=1.0, hi=3600.0, unit="s", doc="episode timeout")
    sensors: SensorsConfig = section(SensorsConfig)
    conditions: ConditionsConfig = section(ConditionsConfig)

    def validate(self) -> None:
        if self.physics_hz % self.control_hz:
            raise ConfigError("", "physics_hz", f"{self.physics_hz} is not a multiple of control_hz "
                              f"{self.control_hz}")
        if self.contact_friction <= 0:
            raise ConfigError("", "contact_friction", "must be positive")

    @property
    def substeps(self) -> int:
        return self.physics_hz // self.control_hz


@dataclass(frozen=True)
class SimulatorSetup:
    """What one episode of the simulator reads: its own section, the robot on its skis, the snow and the air
    of the interaction model, the camera and the gates of the rendered scene (``perception.gate`` in the
    config file). Not a config section: the application builds it from its config."""

    sim: SimConfig
    robot: RobotConfig
    ski: SkiConfig
    snow: SnowConfig
    air: AirConfig
    camera: CameraConfig
    gate: GateGeometryConfig
