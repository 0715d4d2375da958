"""Configuration: nested frozen dataclasses loaded from YAML, validated strictly.

This is a foundation module: every layer (sim, perception, planning, control) reads its
parameters from these records, so that the robot the controller models is the robot the simulator
builds (DESIGN.md section 2). It imports nothing from the project.

Rules (DESIGN.md sections 6 and 8):
- every key of the config file maps to a field of a section below; an unknown key is an error that
  names the key and the file;
- every number is checked against the range given in the field's metadata, every string against
  its choices;
- derived values (sidecut radius, camera intrinsics, ...) are properties, never stored keys;
- YAML is read with ``yaml.safe_load`` only.

``ConfigError`` carries the file, the dotted key and the reason; the CLI prints it as one line and
exits with code 2.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
import stat
import types
import typing
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Literal, TypeVar, get_args, get_origin

import yaml

T = TypeVar("T")

SEED_MAX = 2**31 - 1
"""The largest seed anywhere (course, episode, batch): seeds are stored as 32-bit signed integers."""

MAX_YAML_BYTES = 1_000_000
"""The largest config, course or matrix file read (1 MB): a course of 60 gates is about 5 kB."""

EXIT_BAD_INPUT = 2
EXIT_IO_ERROR = 74  # sysexits.h EX_IOERR: a file could not be written (disk full, permissions)


class ConfigError(ValueError):
    """A config, course or dataset file that does not validate: one line, file and key named."""

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source = source
        self.key = key
        self.reason = reason
        where = source if key in ("", source) else f"{source}: {key}"  # a flag is its own source: named once
        super().__init__(f"{where}: {reason}")


def fld(
    default: Any,
    *,
    lo: float | None = None,
    hi: float | None = None,
    unit: str = "",
    doc: str = "",
    lo_open: bool = False,
) -> Any:
    """A config field with its allowed range, unit and one-line documentation."""
    meta = {"lo": lo, "hi": hi, "unit": unit, "doc": doc, "lo_open": lo_open}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


def section(cls: type[T], doc: str = "") -> Any:
    """A nested section field (default: the section's own defaults)."""
    return field(default_factory=cls, metadata={"doc": doc})


# --------------------------------------------------------------------------------------------
# Generic strict loader
# --------------------------------------------------------------------------------------------


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp: Any, source: str, key: str, meta: Mapping[str, Any]) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(value, Mapping):
            raise ConfigError(source, key, f"expected a mapping (section), got {type(value).__name__}")
        return from_mapping(tp, value, source, prefix=key)
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices:
            allowed = "|".join(str(c) for c in choices)
            raise ConfigError(source, key, f"{value!r} is not one of {allowed}")
        return value
    if origin in (types.UnionType, typing.Union):
        args = [a for a in get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(value, args[0], source, key, meta)
    if origin is tuple:
        args = list(get_args(tp))
        if not isinstance(value, (list, tuple)):
            raise ConfigError(source, key, f"expected a list, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], source, f"{key}[{i}]", meta) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(source, key, f"expected {len(args)} values, got {len(value)}")
        return tuple(_convert(v, a, source, f"{key}[{i}]", meta) for i, (v, a) in enumerate(zip(value, args)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(source, key, f"expected an integer, got {value!r}")
        _check_range(float(value), source, key, meta)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, key, f"expected a number, got {value!r}")
        fvalue = float(value)
        if not math.isfinite(fvalue):
            raise ConfigError(source, key, f"expected a finite number, got {value!r}")
        _check_range(fvalue, source, key, meta)
        return fvalue
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(source, key, f"expected a string, got {value!r}")
        return value
    raise ConfigError(source, key, f"unsupported field type {_type_name(tp)}")


def _check_range(value: float, source: str, key: str, meta: Mapping[str, Any]) -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    unit = meta.get("unit") or ""
    lo_open = bool(meta.get("lo_open"))
    below = lo is not None and (value <= lo if lo_open else value < lo)
    if below or (hi is not None and value > hi):
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        bracket = "(" if lo_open else "["
        message = f"{value:g} is outside the allowed range {bracket}{lo_s}, {hi_s}] {unit}"
        raise ConfigError(source, key, message.rstrip())


def from_mapping(cls: type[T], data: Mapping[str, Any], source: str, prefix: str = "") -> T:
    """Build the frozen dataclass ``cls`` from ``data``; unknown keys and bad values raise ConfigError."""
    if not isinstance(data, Mapping):
        raise ConfigError(source, prefix, f"expected a mapping, got {type(data).__name__}")
    assert dataclasses.is_dataclass(cls)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else str(name)
        if name not in fields:
            allowed = ", ".join(sorted(fields))
            raise ConfigError(source, key, f"unknown key (allowed here: {allowed})")
        kwargs[name] = _convert(value, hints[name], source, key, fields[name].metadata)
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if callable(validate):
        try:
            validate()
        except ConfigError as exc:
            raise ConfigError(source, f"{prefix}.{exc.key}" if prefix and exc.key else exc.key or prefix,
                              exc.reason) from None
    return obj


def to_mapping(obj: Any) -> Any:
    """The plain YAML-ready form of a config record (tuples become lists)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_mapping(v) for v in obj]
    return obj


def check_seed(value: int, source: str, key: str = "") -> int:
    """``value`` if it is a seed in [0, SEED_MAX]; ConfigError with the range otherwise."""
    if not 0 <= value <= SEED_MAX:
        raise ConfigError(source, key, f"{value} is outside the allowed range [0, {SEED_MAX}]")
    return value


def read_input_bytes(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, refused (ConfigError) when it is missing, not a regular file
    (a FIFO, a device, a folder) or larger than ``limit`` bytes; never blocks or reads past the limit."""
    try:
        info = path.stat()
    except FileNotFoundError:
        raise ConfigError(str(path), "", "file not found") from None
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read: {exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(str(path), "", "not a regular file")
    if info.st_size > limit:
        raise ConfigError(str(path), "", f"{info.st_size} bytes: larger than the limit of {limit} bytes")
    try:
        with path.open("rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise ConfigError(str(path), "", f"larger than the limit of {limit} bytes")
    return data


# YAML 1.2 floats: ``1e5`` and ``1.0e308`` are numbers (YAML 1.1, PyYAML's default, wants a dot and a signed
# exponent and reads them as strings); ``.inf`` and ``.nan`` stay floats so that the range check refuses them.
_FLOAT_RE = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X)


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats that refuses a key given twice in one mapping."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: the base constructor says so
                break
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_StrictLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:float"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_RE, list("-+0123456789."))


def parse_yaml(text: str, source: str) -> Any:
    """Safe-load YAML text (YAML 1.2 floats, duplicate keys refused); errors raise ConfigError naming ``source``."""
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "malformed YAML"
        raise ConfigError(source, "", f"malformed YAML{where}: {problem}") from None


def read_yaml(path: Path, limit: int = MAX_YAML_BYTES) -> Any:
    """Safe-load a YAML file of at most ``limit`` bytes; unreadable, oversized, non-regular or malformed files
    raise ConfigError naming the file."""
    data = read_input_bytes(path, limit)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(str(path), "", "cannot read: not UTF-8 text") from None
    return parse_yaml(text, str(path))


@contextlib.contextmanager
def atomic_output(path: Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Write ``path`` through a temporary file beside it, renamed over ``path`` only when the block ends
    without error: a full disk or an exception never leaves a half-written file under the final name (the
    file that was there before stays as it was)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        text_args: dict[str, Any] = {} if "b" in mode else {"encoding": "utf-8", "newline": ""}
        with open(tmp, mode, **text_args) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and exc.filename != str(path):  # name the file the user knows, not the temporary
            raise OSError(exc.errno, exc.strerror or str(exc) or type(exc).__name__, str(path)) from exc
        raise


def io_error_line(exc: OSError) -> str:
    """One line for a failed write or read: the file and the system's reason (``No space left on device``)."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return f"{exc.filename}: {reason}" if exc.filename else reason


def write_text_atomic(path: Path, text: str) -> None:
    with atomic_output(path) as fh:
        fh.write(text)


def write_yaml(path: Path, data: Any) -> None:
    write_text_atomic(path, yaml.safe_dump(data, sort_keys=False, default_flow_style=None))


def replace_path(obj: T, dotted: str, value: Any, source: str = "override") -> T:
    """A copy of ``obj`` with the field at ``dotted`` (e.g. ``snow.friction_coefficient``) set, validated."""
    data = to_mapping(obj)
    node = data
    parts = dotted.split(".")
    for part in parts[:-1]:
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(source, dotted, "unknown key")
        node = node[part]
    if not isinstance(node, dict) or parts[-1] not in node:
        raise ConfigError(source, dotted, "unknown key")
    node[parts[-1]] = value
    return from_mapping(type(obj), data, source)


def box_inertia_kgm2(mass_kg: float, sx_m: float, sy_m: float, sz_m: float) -> tuple[float, float, float]:
    """Principal inertias (Ixx, Iyy, Izz) of a uniform box: the URDF and the lateral model share them."""
    k = mass_kg / 12.0
    return (k * (sy_m**2 + sz_m**2), k * (sx_m**2 + sz_m**2), k * (sx_m**2 + sy_m**2))


# --------------------------------------------------------------------------------------------
# The schema (DESIGN.md section 6: sections sim, robot, ski, snow, air, camera, perception,
# planner, controller, run)
# --------------------------------------------------------------------------------------------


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
class RobotConfig:
    """The 18 kg robot of DESIGN.md section 4; the URDF and the controller's lateral model use these numbers.

    Kinematic layout (the URDF of ``sim.robot_model`` is generated from it; link frames in metres):
    - base: box base_length x base_width x base_height, mass base_mass, COM at the base origin B.
    - legs: prismatic joints ``leg_left`` / ``leg_right`` at B + (0, +-leg_spacing/2, -base_height/2),
      axis -z_B; joint value q = l - leg_length (extension positive, range +-leg_stroke). Each leg
      link (box leg_width x leg_width x leg_length, mass leg_mass) has its COM at
      (0, 0, -leg_length/2) of the joint frame, so the leg COM sits at attach - (q + leg_length/2) z_B.
    - skis: fixed to the leg at (0, 0, -leg_length) of the leg frame (the ski sole); ski box
      ski.length x ski.waist_width x ski.thickness, mass ski_mass, COM ski.thickness/2 above the sole.
      The parallelogram keeps the ski parallel to the base, so edging = base roll on the snow:
      theta = atan((l_right - l_left) / leg_spacing).
    - trunk: revolute joint ``trunk`` at B + (0, 0, base_height/2), axis -x_B (positive leans left);
      box trunk_depth x trunk_width x trunk_length, mass trunk_mass, COM at (0, 0, trunk_length/2);
      the camera sits at (trunk_depth/2 + 0.02, 0, trunk_length + camera.mount_above_trunk_m) of the
      trunk frame (front edge of the top, the trunk out of its view), pitched down camera.pitch_down_deg.
    - the paper's l (trunk joint to the snow midway between the skis) = leg_length + base_height,
      kept constant by l_left + l_right = 2 leg_length.
    Inertias: uniform boxes (``box_inertia_kgm2``).
    """

    base_mass_kg: float = fld(7.0, lo=0.1, hi=100.0, unit="kg")
    trunk_mass_kg: float = fld(5.5, lo=0.1, hi=100.0, unit="kg", doc="trunk with the camera on top")
    leg_mass_kg: float = fld(1.25, lo=0.01, hi=20.0, unit="kg", doc="one leg (moving part)")
    ski_mass_kg: float = fld(1.5, lo=0.01, hi=20.0, unit="kg", doc="one ski with its binding")
    leg_spacing_m: float = fld(0.30, lo=0.1, hi=1.0, unit="m", doc="lateral distance between the legs")
    leg_length_m: float = fld(0.36, lo=0.1, hi=1.0, unit="m",
                              doc="nominal leg length, attachment to ski sole (l_left + l_right = 2x this)")
    leg_stroke_m: float = fld(0.12, lo=0.01, hi=0.5, unit="m", doc="leg extension range +- about nominal")
    leg_width_m: float = fld(0.05, lo=0.01, hi=0.3, unit="m", doc="leg link box section")
    base_length_m: float = fld(0.30, lo=0.05, hi=1.0, unit="m")
    base_width_m: float = fld(0.36, lo=0.05, hi=1.0, unit="m")
    base_height_m: float = fld(0.10, lo=0.02, hi=0.5, unit="m")
    trunk_length_m: float = fld(0.50, lo=0.05, hi=1.5, unit="m", doc="trunk joint to trunk top")
    trunk_width_m: float = fld(0.25, lo=0.02, hi=1.0, unit="m")
    trunk_depth_m: float = fld(0.20, lo=0.02, hi=1.0, unit="m")
    leg_force_limit_n: float = fld(400.0, lo=1.0, hi=1.0e4, unit="N")
    leg_speed_limit_mps: float = fld(0.25, lo=0.01, hi=5.0, unit="m/s")
    trunk_torque_limit_nm: float = fld(40.0, lo=0.1, hi=1.0e3, unit="N m")
    trunk_speed_limit_radps: float = fld(2.0, lo=0.01, hi=50.0, unit="rad/s")
    trunk_range_deg: float = fld(35.0, lo=1.0, hi=90.0, unit="deg", doc="trunk lean limit +-")
    actuator_position_gain: float = fld(0.03, lo=0.001, hi=1.0,
                                        doc="pybullet position-control gain (low: a compliant knee servo)")
    actuator_velocity_gain: float = fld(1.0, lo=0.0, hi=10.0, doc="pybullet velocity-control gain")

    @property
    def mass_kg(self) -> float:
        return self.base_mass_kg + self.trunk_mass_kg + 2 * (self.leg_mass_kg + self.ski_mass_kg)

    @property
    def trunk_com_above_joint_m(self) -> float:
        return 0.5 * self.trunk_length_m

    @property
    def max_edging_rad(self) -> float:
        """Edging reachable with the leg stroke: atan(2 stroke / spacing)."""
        return math.atan2(2.0 * self.leg_stroke_m, self.leg_spacing_m)


@dataclass(frozen=True)
class SkiConfig:
    length_m: float = fld(1.00, lo=0.3, hi=2.5, unit="m", doc="contact length L of eq. (2)")
    tip_width_m: float = fld(0.100, lo=0.02, hi=0.3, unit="m", doc="W_S of eq. (2)")
    waist_width_m: float = fld(0.067, lo=0.02, hi=0.3, unit="m", doc="W_W of eq. (2)")
    tail_width_m: float = fld(0.090, lo=0.02, hi=0.3, unit="m", doc="W_T of eq. (2)")
    thickness_m: float = fld(0.02, lo=0.005, hi=0.1, unit="m")

    def validate(self) -> None:
        if self.waist_width_m >= min(self.tip_width_m, self.tail_width_m):
            raise ConfigError("", "waist_width_m", f"{self.waist_width_m:g} must be narrower than the tip "
                              "and the tail (a carving ski has a sidecut)")

    @property
    def sidecut_depth_m(self) -> float:
        return (self.tip_width_m + self.tail_width_m - 2.0 * self.waist_width_m) / 4.0

    @property
    def sidecut_radius_m(self) -> float:
        return self.length_m**2 / (8.0 * self.sidecut_depth_m)


@dataclass(frozen=True)
class SnowConfig:
    friction_coefficient: float = fld(0.07, lo=0.0, hi=1.0, doc="kinetic friction mu_k of ski on snow")
    edge_grip: float = fld(0.9, lo=0.05, hi=3.0, doc="lateral grip: lateral/normal load beyond which skis skid")
    stiffness_npm: float = fld(25000.0, lo=100.0, hi=1.0e7, unit="N/m",
                               doc="snow stiffness: penetration depth d = ski load / stiffness")
    max_penetration_m: float = fld(0.03, lo=0.0, hi=0.2, unit="m", doc="cap on the penetration depth d")


@dataclass(frozen=True)
class AirConfig:
    drag_area_m2: float = fld(0.15, lo=0.0, hi=2.0, unit="m^2", doc="Cd * A")
    density_kgpm3: float = fld(1.2, lo=0.0, hi=2.0, unit="kg/m^3")


@dataclass(frozen=True)
class CameraConfig:
    hz: int = fld(10, lo=1, hi=100, unit="Hz")
    width_px: int = fld(320, lo=32, hi=1920, unit="px")
    height_px: int = fld(240, lo=24, hi=1080, unit="px")
    hfov_deg: float = fld(70.0, lo=10.0, hi=150.0, unit="deg", doc="horizontal field of view")
    pitch_down_deg: float = fld(12.0, lo=-30.0, hi=60.0, unit="deg")
    mount_above_trunk_m: float = fld(0.03, lo=0.0, hi=0.5, unit="m", doc="lens above the trunk top")
    near_m: float = fld(0.1, lo=0.01, hi=5.0, unit="m")
    far_m: float = fld(45.0, lo=5.0, hi=500.0, unit="m", doc="render range")

    @property
    def fx_px(self) -> float:
        return 0.5 * self.width_px / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def fy_px(self) -> float:
        return self.fx_px

    # Principal point. Pixel (u, v) is the pixel in column u and row v (integer = pixel centre),
    # u = fx X/Z + cx and v = fy Y/Z + cy in the optical frame (x right, y down, z forward).
    # pybullet's TinyRenderer samples pixel centres at integer screen coordinates and flips rows, so
    # its principal point is (W/2, H/2 - 1), not the symmetric (W/2 - 0.5, H/2 - 0.5): measured
    # from the centroids of rendered spheres (tests/sim/test_sim_camera.py checks it to 2 px).
    @property
    def cx_px(self) -> float:
        return 0.5 * self.width_px

    @property
    def cy_px(self) -> float:
        return 0.5 * self.height_px - 1.0

    @property
    def vfov_rad(self) -> float:
        return 2.0 * math.atan(0.5 * self.height_px / self.fy_px)


@dataclass(frozen=True)
class GateGeometryConfig:
    """The gate the perception layer looks for (DESIGN.md section 4: giant-slalom poles and panels)."""

    pole_height_m: float = fld(1.8, lo=0.5, hi=3.0, unit="m")
    pole_diameter_m: float = fld(0.04, lo=0.005, hi=0.2, unit="m")
    panel_width_m: float = fld(0.5, lo=0.1, hi=2.0, unit="m", doc="panel width, outer edge at the pole")
    panel_height_m: float = fld(0.75, lo=0.1, hi=2.0, unit="m")
    panel_bottom_m: float = fld(1.0, lo=0.0, hi=2.5, unit="m", doc="panel bottom edge above the snow")
    nominal_width_m: float = fld(4.0, lo=1.0, hi=12.0, unit="m", doc="pole-to-pole width assumed for one pole")
    min_width_m: float = fld(2.5, lo=0.5, hi=12.0, unit="m", doc="narrowest plausible gate (pairing)")
    max_width_m: float = fld(7.0, lo=1.0, hi=20.0, unit="m", doc="widest plausible gate (pairing)")

    def validate(self) -> None:
        if self.panel_bottom_m + self.panel_height_m > self.pole_height_m:
            raise ConfigError("", "panel_height_m", "the panel must end below the pole top")
        if not self.min_width_m <= self.nominal_width_m <= self.max_width_m:
            raise ConfigError("", "nominal_width_m", "must lie between min_width_m and max_width_m")


@dataclass(frozen=True)
class DetectorConfig:
    """OpenCV gate/obstacle detector: HSV thresholds, shape filters, range noise model."""

    input_order: Literal["rgb", "bgr"] = fld("rgb", doc="channel order of the frames given to the detector")
    saturation_min: float = fld(0.45, lo=0.05, hi=1.0, doc="HSV saturation (0..1) of gate colour pixels")
    value_min: float = fld(0.25, lo=0.0, hi=1.0, doc="HSV value (0..1) of gate colour pixels")
    red_hue_max_deg: float = fld(18.0, lo=1.0, hi=60.0, unit="deg", doc="red: hue <= this or >= 360 - this")
    blue_hue_min_deg: float = fld(200.0, lo=150.0, hi=260.0, unit="deg")
    blue_hue_max_deg: float = fld(260.0, lo=200.0, hi=300.0, unit="deg")
    min_panel_area_px: int = fld(10, lo=1, hi=10000, unit="px", doc="smallest colour blob kept")
    max_range_m: float = fld(30.0, lo=2.0, hi=200.0, unit="m", doc="farthest gate reported")
    min_fill: float = fld(0.6, lo=0.0, hi=1.0, doc="blob area over its fitted parallelogram (rectangularity)")
    min_aspect: float = fld(0.9, lo=0.1, hi=10.0, doc="panel height/width, lower bound")
    max_aspect: float = fld(2.8, lo=0.5, hi=20.0,
                             doc="panel height/width, upper bound (1.5 seen face on; a pole fragment is thinner)")
    range_consistency: float = fld(3.0, lo=0.5, hi=20.0, unit="sigma",
                                   doc="largest gap between the height a panel's size range puts its centre at and "
                                       "the panel-centre height, in sigmas (skier-like distractors)")
    max_dark_below: float = fld(0.5, lo=0.0, hi=1.0,
                                doc="largest fraction of dark grey pixels right below a panel (skier-like distractors)")
    legs_value_max: float = fld(0.3, lo=0.01, hi=1.0,
                                doc="HSV value (0..1) below which a pixel under a panel is dark (a distractor's legs)")
    legs_saturation_max: float = fld(0.5, lo=0.0, hi=1.0,
                                     doc="saturation (0..1) of the dark pixels' mean colour below which they are "
                                         "grey (legs; a tree behind is green)")
    dark_value_max: float = fld(0.5, lo=0.05, hi=0.95, doc="HSV value (0..1) below which a pixel is dark")
    rock_saturation_max: float = fld(0.45, lo=0.05, hi=1.0, doc="dark pixels less saturated than this are rock")
    tree_hue_min_deg: float = fld(70.0, lo=30.0, hi=180.0, unit="deg")
    tree_hue_max_deg: float = fld(170.0, lo=60.0, hi=200.0, unit="deg")
    tree_saturation_min: float = fld(0.35, lo=0.05, hi=1.0)
    min_obstacle_area_px: int = fld(24, lo=1, hi=10000, unit="px")
    obstacle_height_m: float = fld(0.45, lo=0.05, hi=5.0, unit="m",
                                   doc="rock height assumed for its range from its apparent size")
    tree_height_m: float = fld(1.95, lo=0.2, hi=30.0, unit="m",
                               doc="tree height assumed for its range from its apparent size")
    rock_max_aspect: float = fld(1.2, lo=0.1, hi=10.0, doc="rock blob height/width in the image, upper bound")
    pixel_sigma_px: float = fld(0.35, lo=0.01, hi=5.0, unit="px", doc="edge/centroid localisation noise")
    height_sigma_m: float = fld(0.06, lo=0.0, hi=1.0, unit="m",
                                doc="gate base off the local snow plane (bumps, slope change), 1 sigma at zero range")
    terrain_tilt_sigma_deg: float = fld(1.2, lo=0.0, hi=20.0, unit="deg",
                                        doc="the snow between the skier and a gate off the local plane: the height "
                                            "sigma grows by tan(this) per metre of range")
    lateral_sigma_m: float = fld(0.05, lo=0.0, hi=1.0, unit="m", doc="floor of the lateral position sigma")


@dataclass(frozen=True)
class TrackerConfig:
    """Gate tracker: one Kalman filter per gate, Hungarian assignment, M-of-N confirmation."""

    gate_probability: float = fld(0.999, lo=0.5, hi=0.999999, doc="chi-square gate of the Mahalanobis test")
    confirm_hits: int = fld(3, lo=1, hi=50, doc="M of M-of-N confirmation")
    confirm_window: int = fld(5, lo=1, hi=50, doc="N of M-of-N confirmation")
    confirm_max_sigma_m: float = fld(0.6, lo=0.01, hi=100.0, unit="m",
                                     doc="and a gate track is confirmed only once a pole's position sigma (largest "
                                         "axis) is this small")
    delete_misses: int = fld(10, lo=1, hi=100, doc="consecutive misses in view that delete a confirmed track")
    visible_margin_px: float = fld(12.0, lo=0.0, hi=200.0, unit="px", doc="in view: panel this far inside")
    visible_min_range_m: float = fld(3.0, lo=0.0, hi=50.0, unit="m", doc="closer gates are not expected seen")
    visible_max_range_m: float = fld(18.0, lo=1.0, hi=200.0, unit="m", doc="farther gates are not expected seen")
    max_init_range_m: float = fld(25.0, lo=1.0, hi=200.0, unit="m", doc="farthest detection that starts a track")
    forget_behind_m: float = fld(6.0, lo=0.0, hi=100.0, unit="m", doc="tracks this far behind are dropped")
    drift_sigma_m: float = fld(0.05, lo=0.0, hi=5.0, unit="m/sqrt(s)",
                               doc="process noise: odometry drift relative to the gates")
    odometry_sigma_m: float = fld(0.05, lo=0.0, hi=5.0, unit="m", doc="odometry position noise per frame")
    heading_sigma_deg: float = fld(0.5, lo=0.0, hi=20.0, unit="deg", doc="odometry heading noise per frame")
    width_sigma_m: float = fld(0.6, lo=0.01, hi=10.0, unit="m", doc="prior sigma of a gate width seen alone")
    color_mismatch_cost: float = fld(9.0, lo=0.0, hi=1000.0, doc="added to the assignment cost (chi^2 units)")
    obstacle_merge_m: float = fld(1.5, lo=0.1, hi=10.0, unit="m", doc="obstacle detections this close merge")
    min_separation_m: float = fld(3.0, lo=0.0, hi=50.0, unit="m",
                                  doc="gate centres closer than this are one gate (no new track; duplicates merge)")


@dataclass(frozen=True)
class OracleConfig:
    """Oracle perception: ground-truth gates in the field of view, noisy, with dropout and delay."""

    max_range_m: float = fld(25.0, lo=1.0, hi=500.0, unit="m")
    min_range_m: float = fld(1.0, lo=0.0, hi=50.0, unit="m")
    hfov_deg: float = fld(70.0, lo=1.0, hi=360.0, unit="deg", doc="field of view around the heading")
    position_sigma_m: float = fld(0.05, lo=0.0, hi=10.0, unit="m", doc="position noise at zero range")
    position_sigma_per_m: float = fld(0.01, lo=0.0, hi=1.0, unit="m/m", doc="noise growth with range")
    width_sigma_m: float = fld(0.05, lo=0.0, hi=5.0, unit="m")
    dropout_probability: float = fld(0.0, lo=0.0, hi=1.0, doc="chance a gate in view is missed in a report")
    delay_s: float = fld(0.0, lo=0.0, hi=5.0, unit="s", doc="report latency")
    forget_behind_m: float = fld(6.0, lo=0.0, hi=100.0, unit="m", doc="gates this far behind are dropped")


@dataclass(frozen=True)
class PerceptionConfig:
    mode: Literal["vision", "oracle"] = fld("vision", doc="vision: camera+detector+tracker; oracle: truth+noise")
    gate: GateGeometryConfig = section(GateGeometryConfig)
    detector: DetectorConfig = section(DetectorConfig)
    tracker: TrackerConfig = section(TrackerConfig)
    oracle: OracleConfig = section(OracleConfig)


@dataclass(frozen=True)
class CurvatureSmoothingConfig:
    """Limits ruckig enforces on the curvature command (planning/smoothing.py), one DoF, every control cycle.

    Scale: the legs move at <= 0.1 m/s against each other over 0.30 m, about 0.67 rad/s of edging; below
    5 deg of edging that is about 0.9 1/(m s) of curvature, above it much less (Howe's radius only falls
    from 8.7 to 6.5 m between 5 and 35 deg).
    """

    max_rate_1pmps: float = fld(0.5, lo=0.001, hi=10.0, lo_open=True, unit="1/(m s)",
                                doc="largest rate of the curvature command")
    max_accel_1pmps2: float = fld(5.0, lo=0.001, hi=100.0, lo_open=True, unit="1/(m s^2)",
                                  doc="largest acceleration of the curvature command")
    max_jerk_1pmps3: float = fld(50.0, lo=0.001, hi=10000.0, lo_open=True, unit="1/(m s^3)",
                                 doc="largest jerk of the curvature command")
    speed_margin_mps: float = fld(0.3, lo=0.0, hi=5.0, unit="m/s",
                                  doc="the target is clipped to the lateral-acceleration bound at speed + this "
                                      "(room for the speed to grow while ruckig brakes the curvature)")
    bound_shrink: float = fld(0.02, lo=0.0, hi=0.5,
                              doc="the target is clipped this fraction inside the curvature bound")


@dataclass(frozen=True)
class PathTrackingConfig:
    """The curvature law that follows the planned line (planning/tracking.py)."""

    curvature_dead_time_s: float = fld(0.2, lo=0.0, hi=2.0, unit="s",
                                       doc="dead time of the achieved curvature behind the command (planner's model)")
    curvature_lag_s: float = fld(0.2, lo=0.0, hi=2.0, unit="s",
                                 doc="first-order lag of the achieved curvature after the dead time (planner's model)")
    preview_time_s: float = fld(0.4, lo=0.0, hi=2.0, unit="s",
                                doc="the pose is predicted this far ahead with the lag model; the line starts there")
    feedback_time_s: float = fld(1.2, lo=0.05, hi=10.0, unit="s",
                                 doc="length of the error feedback, as time at the current speed")
    feedback_min_distance_m: float = fld(3.0, lo=0.1, hi=50.0, unit="m",
                                         doc="shortest length of the error feedback")
    feedback_damping: float = fld(0.9, lo=0.1, hi=3.0, doc="damping ratio of the lateral-error loop")
    heading_hold_time_s: float = fld(1.5, lo=0.05, hi=20.0, unit="s",
                                     doc="no gate ahead: time constant of the return to the course heading")
    course_heading_deg: float = fld(0.0, lo=-80.0, hi=80.0, unit="deg",
                                    doc="heading held when no gate is ahead (W x is the fall line)")


@dataclass(frozen=True)
class PlannerConfig:
    """Gates and obstacles to a ruckig-smoothed curvature command (planning/, DESIGN.md section 5)."""

    max_lateral_accel_mps2: float = fld(2.75, lo=0.1, hi=30.0, unit="m/s^2", doc="stability bound on v^2 kappa")
    passage_margin_m: float = fld(0.7, lo=0.0, hi=5.0, unit="m",
                                  doc="passage point: this far inside the turning pole (the line is drawn to it)")
    window_margin_m: float = fld(0.3, lo=0.0, hi=5.0, unit="m",
                                 doc="the planned line crosses a gate at least this far inside either pole")
    min_window_margin_m: float = fld(0.05, lo=0.0, hi=5.0, unit="m",
                                     doc="a gate out of reach: its window is first widened to this margin")
    reach_bound_fraction: float = fld(1.0, lo=0.1, hi=2.0,
                                      doc="reach envelope: bounds the skier cannot meet with this fraction of the "
                                          "curvature bound are relaxed (a gate out of reach is given up)")
    passage_weight_1pm3: float = fld(2.0, lo=0.0, hi=1.0e6, unit="1/m^3",
                                     doc="cost of the crossing's distance^2 from the passage point, against "
                                         "int kappa^2 dx")
    lookahead_gates: int = fld(2, lo=1, hi=5, doc="upcoming gates the line is planned through")
    horizon_extension_m: float = fld(6.0, lo=0.0, hi=50.0, unit="m", doc="line planned past the last gate")
    expected_gate_weight: float = fld(0.1, lo=0.0, hi=1.0,
                                      doc="past the last gate in view the next is expected one gate spacing on, "
                                          "at the y of the gate before (a slalom alternates): its passage point "
                                          "pulls the line with this fraction of passage_weight_1pm3 (0: off)")
    end_heading_weight_1pm: float = fld(0.0, lo=0.0, hi=1.0e4, unit="1/m",
                                        doc="cost of the line's slope^2 at its end (past the last gate in view), "
                                            "against int kappa^2 dx: the line leaves that gate turning back")
    max_horizon_m: float = fld(45.0, lo=5.0, hi=200.0, unit="m", doc="longest planned line")
    grid_step_m: float = fld(0.5, lo=0.1, hi=2.0, unit="m", doc="spacing of the line's nodes along W x")
    curvature_rate_weight_m2: float = fld(4.0, lo=0.0, hi=1000.0, unit="m^2",
                                          doc="weight of the integral of (dkappa/dx)^2 against that of kappa^2")
    max_slope_deg: float = fld(60.0, lo=10.0, hi=85.0, unit="deg",
                               doc="start heading relative to W x is clamped to this for the line")
    obstacle_margin_m: float = fld(0.3, lo=0.0, hi=5.0, unit="m",
                                   doc="keep-out disc = obstacle radius + robot half-width + this")
    max_obstacles: int = fld(3, lo=0, hi=6, doc="nearest obstacles whose side is chosen (2^n lines compared)")
    side_hysteresis: float = fld(0.3, lo=0.0, hi=10.0,
                                 doc="relative cost added to a line that passes an obstacle on the other side "
                                     "than the last plan")
    side_commit_s: float = fld(2.0, lo=0.0, hi=20.0, unit="s",
                               doc="an obstacle closer than this (as time at the current speed) keeps the side "
                                   "chosen before, unless no line on that side clears it")
    side_commit_tolerance_m: float = fld(0.15, lo=0.0, hi=5.0, unit="m",
                                         doc="a committed side is kept while its line enters the keep-out disc by "
                                             "less than this (part of obstacle_margin_m)")
    line_bound_fraction: float = fld(0.8, lo=0.1, hi=1.0,
                                     doc="the line is drawn within this fraction of the curvature bound (the rest "
                                         "is authority left for tracking)")
    curvature_excess_weight: float = fld(1.0e4, lo=0.0, hi=1.0e6,
                                         doc="cost of the line's curvature beyond line_bound_fraction of the bound "
                                             "expected at the speed the skier will have there")
    replan_period_s: float = fld(0.1, lo=0.0, hi=5.0, unit="s",
                                 doc="the line is replanned this often (and whenever the gates or obstacles change)")
    speed_rate_filter_s: float = fld(1.0, lo=0.0, hi=60.0, unit="s",
                                     doc="low-pass of the speed's rate (the line expects the curvature bound of "
                                         "the speed it will have)")
    gate_memory_s: float = fld(4.0, lo=0.0, hi=60.0, unit="s",
                               doc="a gate ahead that left the track list is kept this long")
    duplicate_gate_m: float = fld(2.0, lo=0.0, hi=10.0, unit="m",
                                  doc="gates closer than this along W x are one gate (the better track is kept)")
    finish_timeout_s: float = fld(3.0, lo=0.0, hi=60.0, unit="s",
                                  doc="all gates behind and none new for this long: finished")
    smoothing: CurvatureSmoothingConfig = section(CurvatureSmoothingConfig)
    tracking: PathTrackingConfig = section(PathTrackingConfig)

    def validate(self) -> None:
        if self.window_margin_m > self.passage_margin_m:
            raise ConfigError("", "window_margin_m", f"{self.window_margin_m:g} must not exceed passage_margin_m "
                              f"{self.passage_margin_m:g} (the passage point lies inside the window)")
        if self.side_commit_tolerance_m > self.obstacle_margin_m:
            raise ConfigError("", "side_commit_tolerance_m", f"{self.side_commit_tolerance_m:g} must not exceed "
                              f"obstacle_margin_m {self.obstacle_margin_m:g} (a kept side must still clear the "
                              "obstacle)")
        if self.min_window_margin_m > self.window_margin_m:
            raise ConfigError("", "min_window_margin_m", f"{self.min_window_margin_m:g} must not exceed "
                              f"window_margin_m {self.window_margin_m:g}")


@dataclass(frozen=True)
class FuzzyTermConfig:
    """One membership function: the trapezoid (a, b, c, d), a <= b <= c <= d, a < d.

    Membership rises from 0 at a to 1 at b, stays 1 up to c, falls to 0 at d; a triangle has b == c, a
    shoulder at the universe's edge has a == b (left) or c == d (right).
    """

    name: str = fld("", doc="term label used by the rules")
    points: tuple[float, float, float, float] = fld((0.0, 0.0, 0.0, 1.0), doc="trapezoid corners a, b, c, d")


@dataclass(frozen=True)
class FuzzyVariableConfig:
    """A fuzzy input or output: its universe [lo, hi] (crisp inputs are clipped to it) and its terms."""

    name: str = fld("", doc="variable name used by the rules")
    lo: float = fld(0.0, doc="universe lower bound")
    hi: float = fld(1.0, doc="universe upper bound")
    terms: tuple[FuzzyTermConfig, ...] = fld((), doc="membership functions")

    def validate(self) -> None:
        if not self.name.isidentifier():
            raise ConfigError("", "name", f"{self.name!r} is not an identifier")
        if not self.hi > self.lo:
            raise ConfigError("", "hi", f"{self.hi:g} must exceed lo {self.lo:g}")
        if not self.terms:
            raise ConfigError("", "terms", "at least one term is needed")
        names = [t.name for t in self.terms]
        for i, term in enumerate(self.terms):
            a, b, c, d = term.points
            if not term.name.isidentifier() or names.count(term.name) > 1:
                raise ConfigError("", f"terms[{i}].name", f"{term.name!r} must be a unique identifier")
            if not (self.lo <= a <= b <= c <= d <= self.hi and a < d):
                raise ConfigError("", f"terms[{i}].points", f"{list(term.points)} must satisfy lo <= a <= b "
                                  f"<= c <= d <= hi with a < d (universe [{self.lo:g}, {self.hi:g}])")


@dataclass(frozen=True)
class FuzzyRuleConfig:
    """One Mamdani rule: every ``when`` clause must hold (min), then each ``then`` clause is clipped to it."""

    when: tuple[str, ...] = fld((), doc='antecedent clauses "input is term", combined with AND (min)')
    then: tuple[str, ...] = fld((), doc='consequent clauses "output is term"')


def _tri(name: str, a: float, b: float, c: float) -> FuzzyTermConfig:
    return FuzzyTermConfig(name, (a, b, b, c))


def _trap(name: str, a: float, b: float, c: float, d: float) -> FuzzyTermConfig:
    return FuzzyTermConfig(name, (a, b, c, d))


@dataclass(frozen=True)
class FuzzyConfig:
    """The fuzzy regulator of paper section 3.3: membership functions and rules are data.

    Inputs (names fixed, the controller feeds them): ``index`` (stability index, eq. 14), ``index_rate``
    (its rate, 1/s), ``movement`` (|rate of the radial acceleration|, m/s^3), ``torso_saturation``
    (the balancing trunk lean as a fraction of the allowed range: 1, the torso alone cannot centre the ZMP;
    a locked torso counts as 1). Outputs: ``trunk`` (authority of the torso: 0 trunk back to zero, 1 trunk
    to the balancing lean) and ``legs`` (edging reduction, fraction of ``edging_correction_max_deg``);
    both are clipped to [0, 1].
    Paper rule: index below 0.5, slow torso motion toward stability; above 0.5, trunk returns to zero
    and the legs keep stability; torso saturated, the legs reduce edging.
    """

    INPUT_NAMES: typing.ClassVar[tuple[str, ...]] = ("index", "index_rate", "movement", "torso_saturation")
    OUTPUT_NAMES: typing.ClassVar[tuple[str, ...]] = ("trunk", "legs")

    inputs: tuple[FuzzyVariableConfig, ...] = fld((
        FuzzyVariableConfig("index", -1.0, 1.0, (_trap("critical", -1.0, -1.0, -0.1, 0.1),
                                                 _trap("low", -0.1, 0.1, 0.4, 0.6),
                                                 _trap("high", 0.4, 0.6, 1.0, 1.0))),
        FuzzyVariableConfig("index_rate", -4.0, 4.0, (_trap("falling", -4.0, -4.0, -0.8, 0.0),
                                                      _tri("steady", -0.8, 0.0, 0.8),
                                                      _trap("rising", 0.0, 0.8, 4.0, 4.0))),
        FuzzyVariableConfig("movement", 0.0, 10.0, (_trap("steady", 0.0, 0.0, 0.5, 2.0),
                                                    _trap("transition", 0.5, 2.0, 10.0, 10.0))),
        FuzzyVariableConfig("torso_saturation", 0.0, 1.0, (_trap("free", 0.0, 0.0, 0.8, 1.0),
                                                           _trap("saturated", 0.8, 1.0, 1.0, 1.0))),
    ), doc="input variables (names fixed)")
    outputs: tuple[FuzzyVariableConfig, ...] = fld((
        FuzzyVariableConfig("trunk", -0.5, 1.5, (_tri("zero", -0.5, 0.0, 0.5), _tri("half", 0.0, 0.5, 1.0),
                                                 _tri("full", 0.5, 1.0, 1.5))),
        FuzzyVariableConfig("legs", -0.5, 1.5, (_tri("none", -0.5, 0.0, 0.5), _tri("some", 0.0, 0.5, 1.0),
                                                _tri("strong", 0.5, 1.0, 1.5))),
    ), doc="output variables (names fixed); universes reach past [0, 1]: a lone term's centroid is its peak")
    rules: tuple[FuzzyRuleConfig, ...] = fld((
        FuzzyRuleConfig(("index is high",), ("trunk is zero", "legs is none")),
        FuzzyRuleConfig(("index is low", "index_rate is falling"), ("trunk is full",)),
        FuzzyRuleConfig(("index is low", "index_rate is steady"), ("trunk is full",)),
        FuzzyRuleConfig(("index is low", "index_rate is rising"), ("trunk is half",)),
        FuzzyRuleConfig(("index is high", "index_rate is falling", "movement is transition"),
                        ("trunk is half",)),
        FuzzyRuleConfig(("index is low", "torso_saturation is free"), ("legs is none",)),
        FuzzyRuleConfig(("index is low", "torso_saturation is saturated"), ("legs is strong",)),
        FuzzyRuleConfig(("index is low", "index_rate is falling", "movement is transition"),
                        ("legs is some",)),
        FuzzyRuleConfig(("index is critical",), ("trunk is full", "legs is strong")),
    ), doc="Mamdani rules (min AND, min implication, max aggregation)")
    grid_points: int = fld(201, lo=11, hi=10001,
                           doc="samples of each output universe (centroid defuzzification)")

    def validate(self) -> None:
        for key, variables, expected in (("inputs", self.inputs, self.INPUT_NAMES),
                                         ("outputs", self.outputs, self.OUTPUT_NAMES)):
            names = [v.name for v in variables]
            if sorted(names) != sorted(expected):
                raise ConfigError("", key, f"names {names} must be exactly {list(expected)}")
            for i, var in enumerate(variables):
                try:
                    var.validate()
                except ConfigError as exc:
                    raise ConfigError("", f"{key}[{i}].{exc.key}", exc.reason) from None
        terms_in = {v.name: {t.name for t in v.terms} for v in self.inputs}
        terms_out = {v.name: {t.name for t in v.terms} for v in self.outputs}
        if not self.rules:
            raise ConfigError("", "rules", "at least one rule is needed")
        for i, rule in enumerate(self.rules):
            for part, clauses, terms in (("when", rule.when, terms_in), ("then", rule.then, terms_out)):
                if not clauses:
                    raise ConfigError("", f"rules[{i}].{part}", "needs at least one clause")
                for clause in clauses:
                    words = clause.split()
                    if len(words) != 3 or words[1] != "is" or words[2] not in terms.get(words[0], ()):
                        allowed = "; ".join(f"{k}: {'|'.join(sorted(v))}" for k, v in terms.items())
                        raise ConfigError("", f"rules[{i}].{part}", f"{clause!r} is not 'variable is term' "
                                          f"({allowed})")


@dataclass(frozen=True)
class ControllerConfig:
    """The stability controller (control/, paper section 3; DESIGN.md section 5)."""

    torso: Literal["locked", "controlled"] = fld("controlled", doc="trunk held at zero, or fuzzy-controlled")
    max_edging_deg: float = fld(35.0, lo=1.0, hi=60.0, unit="deg")
    leg_speed_mps: float = fld(0.10, lo=0.001, hi=5.0, unit="m/s",
                               doc="leg reference speed limit (capped at robot.leg_speed_limit_mps)")
    leg_accel_mps2: float = fld(0.15, lo=0.01, hi=100.0, unit="m/s^2",
                                doc="leg reference acceleration limit (1 m/s^2 moves the ZMP about 0.1 m)")
    leg_jerk_mps3: float = fld(1.0, lo=0.01, hi=1.0e4, unit="m/s^3", doc="leg reference jerk limit")
    trunk_speed_radps: float = fld(1.0, lo=0.01, hi=50.0, unit="rad/s",
                                   doc="slow torso motion (capped at robot.trunk_speed_limit_radps)")
    trunk_accel_radps2: float = fld(3.0, lo=0.01, hi=1000.0, unit="rad/s^2",
                                    doc="trunk reference acceleration limit (its reaction moves the ZMP)")
    trunk_omega_radps: float = fld(4.0, lo=0.1, hi=100.0, unit="rad/s",
                                   doc="the trunk reference follows its target as a critically damped second-order "
                                       "system of this natural frequency (within the rate/accel/jerk limits)")
    trunk_jerk_radps3: float = fld(30.0, lo=0.01, hi=1.0e5, unit="rad/s^3", doc="trunk reference jerk limit")
    trunk_preview_s: float = fld(0.7, lo=0.0, hi=5.0, unit="s",
                                 doc="the trunk balances the state the legs reach this much later (their reference "
                                     "at its rate, up to the target): about the trunk's own response time")
    trunk_release_s: float = fld(1.0, lo=0.0, hi=10.0, unit="s",
                                 doc="the fuzzy trunk authority falls from 1 to 0 no faster than over this time")
    trunk_max_deg: float = fld(30.0, lo=0.0, hi=90.0, unit="deg",
                               doc="trunk lean the regulator may use (capped at robot.trunk_range_deg)")
    edging_correction_max_deg: float = fld(8.0, lo=0.0, hi=60.0, unit="deg",
                                           doc="edging the legs remove at full fuzzy leg output")
    edging_curvature_tolerance: float = fld(0.10, lo=0.0, hi=0.5,
                                            doc="in Howe's region the edging may carve up to this fraction "
                                                "tighter than commanded to balance the turn (0: least edging)")
    edge_contact_deg: float = fld(1.2, lo=0.01, hi=10.0, unit="deg",
                                  doc="edging over which a flat ski rolls onto its low edge (support region)")
    edging_index_floor: float = fld(0.25, lo=-1.0, hi=0.99,
                                    doc="standing-still stability index the edging target keeps at the "
                                        "current speed (inner side); -1 disables the cap")
    rate_filter_tau_s: float = fld(0.05, lo=0.0, hi=5.0, unit="s",
                                   doc="low-pass of the stability-index rate and of the radial jerk")
    accel_filter_tau_s: float = fld(0.03, lo=0.0, hi=5.0, unit="s",
                                    doc="low-pass of the joint accelerations estimated from measured rates")
    edging_mismatch_deg: float = fld(4.0, lo=0.1, hi=90.0, unit="deg",
                                     doc="base roll vs leg kinematics beyond which a ski is off the snow")
    roll_compliance_tau_s: float = fld(0.2, lo=0.0, hi=10.0, unit="s",
                                       doc="low-pass of the base roll's deficit on the leg kinematics (snow "
                                           "compliance under the more loaded ski), added to the leg targets")
    roll_deficit_max_deg: float = fld(1.5, lo=0.0, hi=10.0, unit="deg",
                                      doc="largest roll deficit the leg targets make up (0: none)")
    fuzzy: FuzzyConfig = section(FuzzyConfig)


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


def load_config(path: Path | None) -> Config:
    """The config in ``path`` over the defaults (a missing key takes its default); None: the defaults."""
    if path is None:
        return Config()
    data = read_yaml(path)
    if data is None:
        data = {}
    return from_mapping(Config, data, str(path))


def config_reference(cls: type[Any] = Config, prefix: str = "") -> list[tuple[str, str, str, str, str]]:
    """(key, default, unit, range, doc) for every key: the README's config reference."""
    rows: list[tuple[str, str, str, str, str]] = []
    hints = typing.get_type_hints(cls)
    instance = cls()
    for f in dataclasses.fields(cls):
        key = f"{prefix}{f.name}"
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            rows.extend(config_reference(tp, key + "."))  # type: ignore[arg-type]
            continue
        meta = f.metadata
        if get_origin(tp) is Literal:
            rng = "|".join(str(c) for c in get_args(tp))
        elif meta.get("lo") is not None or meta.get("hi") is not None:
            lo = "-inf" if meta.get("lo") is None else f"{meta['lo']:g}"
            hi = "inf" if meta.get("hi") is None else f"{meta['hi']:g}"
            rng = f"{'(' if meta.get('lo_open') else '['}{lo}, {hi}]"
        else:
            rng = ""
        rows.append((key, repr(getattr(instance, f.name)), str(meta.get("unit", "")), rng,
                     str(meta.get("doc", ""))))
    return rows
