"""The strict config schema loader and the file helpers every layer and the application share.

The foundation of autoski (DESIGN.md section 2): it sits below every layer and imports nothing from the project.
A config section is a frozen dataclass whose fields are declared with ``fld`` (default, allowed range, unit,
one-line documentation) or ``section`` (a nested section); ``from_mapping`` builds one from the plain mapping of
a YAML file, ``to_mapping`` gives the mapping back, ``config_reference`` lists every key with its range.

Rules (DESIGN.md sections 6 and 8):
- every key of a file maps to a field of a section; an unknown key is an error that names the key and the file;
- every number is checked against the range given in the field's metadata, every string against its choices;
- derived values (sidecut radius, camera intrinsics, ...) are properties, never stored keys;
- YAML is read with a safe loader only (YAML 1.2 floats, a key given twice is refused), files of at most
  ``MAX_YAML_BYTES``;
- files are written atomically (``atomic_output``): a failed write never leaves a half-written file.

``ConfigError`` carries the file, the dotted key and the reason; the CLI prints it as one line and exits with
code ``EXIT_BAD_INPUT`` (2); a failed write is one line (``io_error_line``) and code ``EXIT_IO_ERROR`` (74).
No paper equation is implemented here.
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
from dataclasses import field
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
    omit_none: bool = False,
) -> Any:
    """A config field with its allowed range, unit and one-line documentation; ``omit_none``: an optional key that
    ``to_mapping`` leaves out while it is None (a file written without it reads back the same, and the files
    written before the key existed keep their content)."""
    meta = {"lo": lo, "hi": hi, "unit": unit, "doc": doc, "lo_open": lo_open, "omit_none": omit_none}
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


def to_mapping(obj: Any, keep_none: bool = False) -> Any:
    """The plain YAML-ready form of a config record (tuples become lists; an ``omit_none`` field that is None is
    left out unless ``keep_none``: the form that names every key, for key checks and dotted overrides)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_mapping(getattr(obj, f.name), keep_none) for f in dataclasses.fields(obj)
                if keep_none or not (f.metadata.get("omit_none") and getattr(obj, f.name) is None)}
    if isinstance(obj, (list, tuple)):
        return [to_mapping(v, keep_none) for v in obj]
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
            raise OSError(exc.errno, error_reason(exc), str(path)) from exc
        raise


def error_reason(exc: BaseException) -> str:
    """The reason of an error in a few words: the system's text of an OSError (``No space left on device``),
    else the exception's message or, without one, its type."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return str(exc) or type(exc).__name__


def io_error_line(exc: OSError) -> str:
    """One line for a failed write or read: the file and the system's reason (``No space left on device``)."""
    reason = error_reason(exc)
    return f"{exc.filename}: {reason}" if exc.filename else reason


def check_output_file(path: Path, flag: str, force: bool) -> None:
    """Refuse (ConfigError) to write the file ``path`` where something that is no file stands, or over an existing
    file without ``--force``: nothing already written is lost by accident."""
    if path.exists() and not path.is_file():
        raise ConfigError(str(path), flag, "exists and is not a file")
    if path.exists() and not force:
        raise ConfigError(str(path), flag, "exists (use --force to overwrite)")


def check_output_dir(path: Path, flag: str, force: bool) -> None:
    """Refuse (ConfigError) to write into the folder ``path`` where a file stands, or into a folder that is not
    empty without ``--force``."""
    if path.exists() and not path.is_dir():
        raise ConfigError(str(path), flag, "exists and is not a directory")
    if path.exists() and any(path.iterdir()) and not force:
        raise ConfigError(str(path), flag, "exists and is not empty (use --force to overwrite its files)")


def write_text_atomic(path: Path, text: str) -> None:
    with atomic_output(path) as fh:
        fh.write(text)


def write_yaml(path: Path, data: Any) -> None:
    write_text_atomic(path, yaml.safe_dump(data, sort_keys=False, default_flow_style=None))


def replace_path(obj: T, dotted: str, value: Any, source: str = "override") -> T:
    """A copy of ``obj`` with the field at ``dotted`` (e.g. ``snow.friction_coefficient``) set, validated."""
    data = to_mapping(obj, keep_none=True)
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


def config_reference(cls: type[Any], prefix: str = "") -> list[tuple[str, str, str, str, str]]:
    """(key, default, unit, range, doc) for every key of the section ``cls``, nested sections flattened
    (dotted keys): the config reference."""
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
        rows.append((key, _default_text(getattr(instance, f.name)), str(meta.get("unit", "")), rng,
                     str(meta.get("doc", ""))))
    return rows


def _default_text(value: Any) -> str:
    """A default as the reference shows it: a list of records (the fuzzy variables, the rules) by their names
    or count, the whole of it being what ``autoski config show`` prints; anything else as its repr."""
    if isinstance(value, tuple) and value and all(dataclasses.is_dataclass(v) for v in value):
        names = [getattr(v, "name", None) for v in value]
        listed = ", ".join(str(n) for n in names) if all(names) else f"{len(value)} entries"
        return f"{listed} (in full: `autoski config show`)"
    return repr(value)
