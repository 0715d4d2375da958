"""The simulator's config sections: ``sim`` (rates, pybullet contact, terrain and render detail, episode limits)
and ``sim.sensors`` (the noise of the robot's own sensors), and ``SimulatorSetup``, everything one episode of the
simulator reads.

The sim layer owns these records (DESIGN.md sections 2 and 6: the key names are the config file's); the
physical records it shares with the autonomy layers (robot, ski, snow, air, camera, gate geometry) live in the
foundation (``autoski.foundation.records``). The application assembles a ``SimulatorSetup`` from its config;
the simulator reads nothing else. No paper equation is implemented here.
"""

from __future__ import annotations

from dataclasses import dataclass

from autoski.foundation.records import (
    AirConfig,
    CameraConfig,
    GateGeometryConfig,
    RobotConfig,
    SkiConfig,
    SnowConfig,
)
from autoski.foundation.schema import ConfigError, fld, section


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
    max_time_s: float = fld(120.0, lo=1.0, hi=3600.0, unit="s", doc="episode timeout")
    sensors: SensorsConfig = section(SensorsConfig)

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
