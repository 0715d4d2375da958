"""The application's configuration: the config file's sections composed into ``Config``, loaded from YAML.

Each layer owns the schema of its sections (DESIGN.md section 2): ``sim.config`` (``sim``), ``perception.config``
(``perception``), ``planning.config`` (``planner``), ``control.config`` (``controller``); the physical records
several layers share (``robot``, ``ski``, ``snow``, ``air``, ``camera`` and the gate geometry
``perception.gate``) and the strict loader are the foundation's (``autoski.foundation``). This module only
composes them with the application's own ``run`` section, checks what spans sections (``Config.validate``),
loads files (``load_config``), resolves the snow a course names (``for_course``: the one place that does) and
hands each part of the system the sections it reads (``Config.simulator_setup``).

The config file's rules (DESIGN.md sections 6 and 8, enforced by ``autoski.foundation.schema``): every key
maps to a field of a section; an unknown key is an error that names the key and the file; every number is
checked against its range, every string against its choices; derived values are properties, never stored keys;
YAML is read with safe loading only. ``ConfigError`` carries the file, the dotted key and the reason; the CLI
prints it as one line and exits with code 2.

The names users' scripts import from here keep working: ``Config``, ``load_config``, ``replace_path``,
``ConfigError``, ``to_mapping``, ``from_mapping``, ``config_reference`` and every section class; so do the
file helpers the application modules use (``read_yaml``, ``write_yaml``, ``atomic_output``, ...).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autoski.foundation import schema
from autoski.foundation.records import (
    AirConfig,
    CameraConfig,
    GateGeometryConfig,
    RobotConfig,
    SkiConfig,
    SnowConfig,
    snow_preset,
)
from autoski.foundation.schema import (
    EXIT_BAD_INPUT,
    EXIT_IO_ERROR,
    SEED_MAX,
    ConfigError,
    atomic_output,
    check_output_dir,
    check_output_file,
    check_seed,
    error_reason,
    fld,
    from_mapping,
    io_error_line,
    read_yaml,
    replace_path,
    section,
    to_mapping,
    write_text_atomic,
    write_yaml,
)
from control.config import (
    ControllerConfig,
    FuzzyConfig,
    FuzzyRuleConfig,
    FuzzyTermConfig,
    FuzzyVariableConfig,
)
from perception.config import DetectorConfig, OracleConfig, PerceptionConfig, TrackerConfig
from planning.config import CurvatureSmoothingConfig, PathTrackingConfig, PlannerConfig
from sim.config import SensorsConfig, SimConfig, SimulatorSetup
from sim.course import Course

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_IO_ERROR",
    "SEED_MAX",
    "AirConfig",
    "CameraConfig",
    "Config",
    "ConfigError",
    "ControllerConfig",
    "CurvatureSmoothingConfig",
    "DetectorConfig",
    "FuzzyConfig",
    "FuzzyRuleConfig",
    "FuzzyTermConfig",
    "FuzzyVariableConfig",
    "GateGeometryConfig",
    "OracleConfig",
    "PathTrackingConfig",
    "PerceptionConfig",
    "PlannerConfig",
    "RobotConfig",
    "RunConfig",
    "SensorsConfig",
    "SimConfig",
    "SimulatorSetup",
    "SkiConfig",
    "SnowConfig",
    "TrackerConfig",
    "atomic_output",
    "check_output_dir",
    "check_output_file",
    "check_seed",
    "config_reference",
    "error_reason",
    "for_course",
    "from_mapping",
    "io_error_line",
    "load_config",
    "read_yaml",
    "replace_path",
    "to_mapping",
    "write_text_atomic",
    "write_yaml",
]


@dataclass(frozen=True)
class RunConfig:
    seed: int = fld(0, lo=0, hi=SEED_MAX, doc="episode seed (noise, dropout); course seeds are separate")
    replay_preview_s: float = fld(3.0, lo=0.5, hi=20.0, unit="s",
                                  doc="`autoski paper`: preview time of the second run's pure pursuit of the "
                                      "first run's track (lookahead = speed x this)")


@dataclass(frozen=True)
class Config:
    sim: SimConfig = section(SimConfig)
    robot: RobotConfig = section(RobotConfig)
    ski: SkiConfig = section(SkiConfig)
    snow: SnowConfig = section(SnowConfig)
    air: AirConfig = section(AirConfig)
    camera: CameraConfig = section(CameraConfig)
    perception: PerceptionConfig = section(PerceptionConfig)
    planner: PlannerConfig = section(PlannerConfig)
    controller: ControllerConfig = section(ControllerConfig)
    run: RunConfig = section(RunConfig)

    def validate(self) -> None:
        if self.sim.control_hz % self.camera.hz:
            raise ConfigError("", "camera.hz", f"{self.camera.hz} does not divide sim.control_hz "
                              f"{self.sim.control_hz}")
        if self.sim.contact_friction <= self.snow.edge_grip:
            raise ConfigError("", "sim.contact_friction", f"{self.sim.contact_friction:g} must exceed "
                              f"snow.edge_grip {self.snow.edge_grip:g}")

    @property
    def simulator_setup(self) -> SimulatorSetup:
        """The sections the simulator reads (the gate geometry is ``perception.gate``: the scene renders the gate
        the detector looks for)."""
        return SimulatorSetup(sim=self.sim, robot=self.robot, ski=self.ski, snow=self.snow, air=self.air,
                              camera=self.camera, gate=self.perception.gate)


def for_course(config: Config, course: Course) -> Config:
    """The config an episode on ``course`` runs with: ``config`` itself, unless the course names its snow
    (``snow: ice`` in its file), then with that preset (``SNOW_PRESETS``) as the whole ``snow`` section, or its
    conditions (``conditions: fog``), then with that preset as ``sim.conditions.preset`` (parameters the config
    sets itself keep their values). Applying it twice changes nothing. A preset that breaks a rule across
    sections (``sim.contact_friction`` must exceed ``snow.edge_grip``) is a ConfigError naming the course."""
    resolved = config
    if course.snow is not None:
        snow = snow_preset(course.snow)
        if resolved.snow != snow:
            resolved = dataclasses.replace(resolved, snow=snow)
    if course.conditions is not None and resolved.sim.conditions.preset != course.conditions:
        conditions = dataclasses.replace(resolved.sim.conditions, preset=course.conditions)
        resolved = dataclasses.replace(resolved, sim=dataclasses.replace(resolved.sim, conditions=conditions))
    if resolved is config:
        return config
    try:
        resolved.validate()
        resolved.sim.conditions.validate()
    except ConfigError as exc:
        what = f"snow: {course.snow}" if exc.key and not exc.key.startswith("skiers") else \
            f"conditions: {course.conditions}"
        raise ConfigError(f"course {course.name}", what, f"{exc.key}: {exc.reason}") from None
    return resolved


def load_config(path: Path | None) -> Config:
    """The config in ``path`` over the defaults (a missing key takes its default); None: the defaults."""
    if path is None:
        return Config()
    data = read_yaml(path)
    if data is None:
        data = {}
    return from_mapping(Config, data, str(path))


def config_reference(cls: type[Any] = Config, prefix: str = "") -> list[tuple[str, str, str, str, str]]:
    """(key, default, unit, range, doc) for every key (default: every key of the config file): the config
    reference."""
    return schema.config_reference(cls, prefix)
