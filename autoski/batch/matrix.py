"""The matrix file: config variants of a batch (base overrides times the cartesian product of axes).

    version: 1
    base:                                  # overrides applied to every variant (nested or dotted keys)
      snow: {edge_grip: 0.9}
      perception.oracle.dropout_probability: 0.1
    axes:                                  # key -> list of values; the variants are their product
      controller.torso: [locked, controlled]
      snow.friction_coefficient: [0.05, 0.08]

Every key is a config key (``autoski config show --reference``), every value is checked by the config
loader: an unknown key or an out-of-range value is a ``ConfigError`` naming the matrix file and the key.
A variant is named after its axis values (``controller.torso=locked,snow.friction_coefficient=0.05``;
``base`` without axes): the base overrides belong to the batch, not to the variant name, so a batch
with different base overrides pairs with a baseline variant by variant (``autoski compare``).
"""

from __future__ import annotations

import copy
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autoski.batch.episode import plain
from autoski.config import Config, ConfigError, from_mapping, read_yaml, to_mapping

MATRIX_VERSION = 1
MAX_VARIANTS = 4096
BASE_VARIANT = "base"
_TOP_KEYS = ("version", "base", "axes")


@dataclass(frozen=True)
class Variant:
    name: str
    overrides: tuple[tuple[str, Any], ...]  # the axis values of this variant, in axis order
    config: Config

    def overrides_dict(self) -> dict[str, Any]:
        return {k: plain(v) for k, v in self.overrides}


@dataclass(frozen=True)
class Matrix:
    source: str
    base: tuple[tuple[str, Any], ...]  # dotted key -> value, applied to every variant
    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    variants: tuple[Variant, ...]

    def to_json(self) -> dict[str, Any]:
        return {"source": self.source, "base": {k: plain(v) for k, v in self.base},
                "axes": {k: [plain(v) for v in vs] for k, vs in self.axes}}


def format_value(value: Any) -> str:
    if isinstance(value, str):
        return value
    return json.dumps(plain(value), separators=(",", ":"))


def variant_name(overrides: Sequence[tuple[str, Any]]) -> str:
    if not overrides:
        return BASE_VARIANT
    return ",".join(f"{k}={format_value(v)}" for k, v in overrides)


def _allowed(node: Mapping[str, Any]) -> str:
    return ", ".join(sorted(node))


def _check_key(defaults: Mapping[str, Any], dotted: str, source: str, where: str) -> None:
    """``dotted`` must name a leaf key of the config (not a section)."""
    node: Any = defaults
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        if not isinstance(node, Mapping):
            raise ConfigError(source, dotted, f"unknown key in {where} ({'.'.join(parts[:i])} is not a section)")
        if part not in node:
            parent = ".".join(parts[:i]) or "the top level"
            raise ConfigError(source, dotted, f"unknown key in {where} (allowed in {parent}: {_allowed(node)})")
        node = node[part]
    if isinstance(node, Mapping):
        raise ConfigError(source, dotted, f"is a section, not a key, in {where} (keys: {_allowed(node)})")


def _flatten(data: Mapping[str, Any], defaults: Mapping[str, Any], source: str, prefix: str = "") -> list[
        tuple[str, Any]]:
    """Nested and dotted base overrides to (dotted key, value) pairs, every key checked."""
    out: list[tuple[str, Any]] = []
    for raw_key, value in data.items():
        if not isinstance(raw_key, str) or not raw_key:
            raise ConfigError(source, f"{prefix}{raw_key}", "keys must be non-empty strings")
        dotted = f"{prefix}{raw_key}"
        node: Any = defaults
        for part in dotted.split("."):
            node = node.get(part) if isinstance(node, Mapping) else None
        if isinstance(value, Mapping) and isinstance(node, Mapping):
            out.extend(_flatten(value, defaults, source, dotted + "."))
        else:
            _check_key(defaults, dotted, source, "base")
            out.append((dotted, value))
    return out


def _set(data: dict[str, Any], dotted: str, value: Any) -> None:
    node = data
    parts = dotted.split(".")
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = copy.deepcopy(value)


def _config(defaults: Mapping[str, Any], overrides: Sequence[tuple[str, Any]], source: str) -> Config:
    data = copy.deepcopy(dict(defaults))
    for key, value in overrides:
        _set(data, key, value)
    return from_mapping(Config, data, source)


def build_matrix(data: Any, source: str, extra_base: Sequence[tuple[str, Any, str]] = ()) -> Matrix:
    """Variants from a parsed matrix mapping (None: one ``base`` variant of the defaults).

    ``extra_base`` holds (dotted key, value, source) overrides from the command line (``--perception``),
    applied after the file's base; an axis on the same key is an error.
    """
    defaults = to_mapping(Config(), keep_none=True)  # every key, the optional ones too
    if data is None:
        data = {"version": MATRIX_VERSION}
    if not isinstance(data, Mapping):
        raise ConfigError(source, "", f"not a matrix file (expected a mapping with {', '.join(_TOP_KEYS)})")
    for key in data:
        if key not in _TOP_KEYS:
            raise ConfigError(source, str(key), f"unknown key (allowed here: {', '.join(_TOP_KEYS)})")
    version = data.get("version")
    if version != MATRIX_VERSION:
        raise ConfigError(source, "version", f"{version!r}: this reader knows version {MATRIX_VERSION}")
    base_data = data.get("base") or {}
    if not isinstance(base_data, Mapping):
        raise ConfigError(source, "base", f"expected a mapping of config overrides, got {type(base_data).__name__}")
    base = _flatten(base_data, defaults, source)
    axes_data = data.get("axes") or {}
    if not isinstance(axes_data, Mapping):
        raise ConfigError(source, "axes", f"expected a mapping of key -> list of values, got "
                          f"{type(axes_data).__name__}")
    axes: list[tuple[str, tuple[Any, ...]]] = []
    for key, values in axes_data.items():
        if not isinstance(key, str) or not key:
            raise ConfigError(source, f"axes.{key}", "keys must be non-empty strings")
        _check_key(defaults, key, source, "axes")
        if not isinstance(values, list) or not values:
            raise ConfigError(source, key, "an axis needs a non-empty list of values")
        seen: set[str] = set()
        for v in values:
            text = format_value(v)
            if text in seen:
                raise ConfigError(source, key, f"value {text} appears twice in the axis")
            seen.add(text)
        axes.append((key, tuple(values)))
    for key, _value, extra_source in extra_base:
        if any(k == key for k, _ in axes):
            raise ConfigError(extra_source, extra_source, f"conflicts with the axis {key} of {source}")
    base_all = [*base, *[(k, v) for k, v, _ in extra_base]]
    _config(defaults, base_all, source)  # the base alone (names a bad base key or value)
    for key, values in axes:  # each axis value alone over the base (names the bad key and value)
        for v in values:
            _config(defaults, [*base_all, (key, v)], source)
    count = 1
    for _key, values in axes:
        count *= len(values)
    if count > MAX_VARIANTS:
        raise ConfigError(source, "axes", f"{count} variants: at most {MAX_VARIANTS}")
    variants: list[Variant] = []
    for combo in itertools.product(*[values for _key, values in axes]):
        overrides = tuple((key, value) for (key, _values), value in zip(axes, combo))
        name = variant_name(overrides)
        try:
            cfg = _config(defaults, [*base_all, *overrides], source)
        except ConfigError as exc:  # a cross-key rule (e.g. sim.contact_friction > snow.edge_grip)
            raise ConfigError(source, exc.key, f"{exc.reason} (variant {name})") from None
        variants.append(Variant(name=name, overrides=overrides, config=cfg))
    return Matrix(source=source, base=tuple(base_all), axes=tuple(axes), variants=tuple(variants))


def load_matrix(path: Path | None, extra_base: Sequence[tuple[str, Any, str]] = ()) -> Matrix:
    """The matrix in ``path`` (safe-loaded YAML); None: the defaults as one ``base`` variant."""
    if path is None:
        return build_matrix(None, "defaults", extra_base)
    return build_matrix(read_yaml(path), str(path), extra_base)
