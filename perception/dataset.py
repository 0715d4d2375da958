"""Saved-frame datasets (DESIGN.md section 6, format version 1): writer, validating reader.

Layout of a dataset directory::

    manifest.json          {"format": "autoski-frames", "version": 1, "camera": {...intrinsics...},
                            "course": {...course file...}, "seed": N, "frames": K, ...}
    frames/NNNNNN.png      the RGB frame (8-bit, width x height of the manifest)
    labels/NNNNNN.json     {"t_s", "camera": {"position_m", "quaternion_xyzw"},      # optical frame in W
                            "camera_s": {"position_m", "quaternion_xyzw"},           # optical frame in S
                            "skier": {"x_m", "y_m", "heading_rad"},                  # S in W (truth)
                            "gates": [{"id", "color", "range_m",
                                       "poles": [{"world_m", "base_px", "visible"}, ...],
                                       "panels_px": [[u0, v0, u1, v1], ...]}],
                            "obstacles": [{"id", "kind", "world_m", "radius_m", "box_px"}]}

``world_m`` of a pole is its base on the snow. The reader never raises for one bad frame: a corrupt,
truncated, missing, oversized or wrong-size image, or a broken or oversized label, becomes a ``FrameProblem``
naming the file, and the frame is skipped. A directory that is not a dataset raises ``ConfigError`` (one line):
no ``manifest.json``, or one that is not a regular file, is over ``MANIFEST_MAX_BYTES``, or has a key out of
its range (the intrinsics are checked once, here, not per frame).

The manifest's ``frames`` is checked against the files on disk as a whole, once: frames are numbered from 0
up to ``frames - 1``; a claim past the last frame on disk is clamped to it, and files numbered past the claim
(e.g. left over from an earlier recording into the same folder) are ignored, each with ONE line in
``Dataset.warnings`` naming ``manifest.json`` and ``frames``; a claim with no frame of it on disk at all is
refused. Only a gap inside the recorded range is a missing frame of its own.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from autoski.foundation.schema import ConfigError, atomic_output, read_input_bytes, write_text_atomic

FORMAT = "autoski-frames"
VERSION = 1
MANIFEST_MAX_BYTES = 1 << 20  # a manifest is a few kB (intrinsics, course, config)
LABEL_MAX_BYTES = 256 << 10  # a label is a few kB even with dozens of gates in view
MAX_FRAMES = 1_000_000  # frame names have six digits
IMAGE_SIDE_RANGE_PX = (1, 8192)
FOCAL_MAX_PX = 1.0e5  # focal lengths lie in (0, FOCAL_MAX_PX]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_SHOWN_NAMES = 3  # names listed in a one-line summary


@dataclass(frozen=True)
class PoleLabel:
    world_m: tuple[float, float, float]
    base_px: tuple[float, float]
    visible: bool


@dataclass(frozen=True)
class GateLabel:
    gate_id: int
    color: str
    range_m: float
    poles: tuple[PoleLabel, ...]
    panels_px: tuple[tuple[float, float, float, float], ...]


@dataclass(frozen=True)
class ObstacleLabel:
    obstacle_id: int
    kind: str
    world_m: tuple[float, float, float]
    radius_m: float
    box_px: tuple[float, float, float, float]


@dataclass(frozen=True)
class FrameLabel:
    t_s: float
    camera_position_w_m: tuple[float, float, float]
    camera_quaternion_w_xyzw: tuple[float, float, float, float]
    camera_position_s_m: tuple[float, float, float]
    camera_quaternion_s_xyzw: tuple[float, float, float, float]
    skier_x_m: float
    skier_y_m: float
    skier_heading_rad: float
    gates: tuple[GateLabel, ...]
    obstacles: tuple[ObstacleLabel, ...]


@dataclass(frozen=True)
class FrameProblem:
    """One frame that could not be used, and why."""

    index: int
    path: str
    reason: str


@dataclass(frozen=True)
class Manifest:
    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    frames: int
    raw: dict[str, Any]


@dataclass(frozen=True)
class Frame:
    index: int
    image: NDArray[np.uint8]  # RGB
    label: FrameLabel


def frame_name(index: int) -> str:
    return f"{index:06d}"


# ---- writing ------------------------------------------------------------------------------


class DatasetWriter:
    """Writes frames and labels as they come; the manifest last (its frame count)."""

    def __init__(self, root: Path, manifest: dict[str, Any]) -> None:
        self.root = root
        self.manifest = dict(manifest)
        (root / "frames").mkdir(parents=True, exist_ok=True)
        (root / "labels").mkdir(parents=True, exist_ok=True)
        self.count = 0

    def add(self, rgb: NDArray[np.uint8], label: dict[str, Any]) -> int:
        index = self.count
        name = frame_name(index)
        ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        if not ok:
            raise ValueError(f"cannot encode frame {name} as PNG")
        # each file through a temporary name: a full disk leaves no truncated frame or label behind
        with atomic_output(self.root / "frames" / f"{name}.png", "wb") as fh:
            fh.write(png.tobytes())
        write_text_atomic(self.root / "labels" / f"{name}.json", json.dumps(label, allow_nan=False))
        self.count += 1
        return index

    def close(self) -> None:
        data = {"format": FORMAT, "version": VERSION, **self.manifest, "frames": self.count}
        write_text_atomic(self.root / "manifest.json", json.dumps(data, indent=2, allow_nan=False) + "\n")


# ---- reading ------------------------------------------------------------------------------


def _manifest_int(obj: dict[str, Any], key: str, name: str, path: Path, lo: int, hi: int) -> int:
    value = obj.get(key)
    if key not in obj:
        raise ConfigError(str(path), name, f"missing (an integer in [{lo}, {hi}])")
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(str(path), name, f"{value!r} is not an integer in [{lo}, {hi}]")
    if not lo <= value <= hi:
        raise ConfigError(str(path), name, f"{value} is outside the allowed range [{lo}, {hi}]")
    return value


def _manifest_float(obj: dict[str, Any], key: str, name: str, path: Path, lo: float, hi: float,
                    lo_open: bool = False) -> float:
    allowed = f"{'(' if lo_open else '['}{lo:g}, {hi:g}] px"
    if key not in obj:
        raise ConfigError(str(path), name, f"missing (a number in {allowed})")
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(str(path), name, f"{value!r} is not a number in {allowed}")
    number = float(value)
    if not (math.isfinite(number) and (lo < number if lo_open else lo <= number) and number <= hi):
        raise ConfigError(str(path), name, f"{number:g} is outside the allowed range {allowed}")
    return number


def read_manifest(root: Path) -> Manifest:
    """The validated manifest of the dataset in ``root``; ConfigError (one line: the file, the key and the
    allowed range) when it is missing, not a regular file, oversized, malformed or out of range."""
    path = root / "manifest.json"
    if not root.is_dir():
        raise ConfigError(str(root), "", "not a directory")
    if not path.exists() and not path.is_symlink():
        raise ConfigError(str(root), "manifest.json", "missing: not an autoski frames dataset")
    data = read_input_bytes(path, MANIFEST_MAX_BYTES)
    try:
        raw = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(str(path), "", f"unreadable manifest: {exc}") from None
    except RecursionError:
        raise ConfigError(str(path), "", "unreadable manifest: nested too deeply") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise ConfigError(str(path), "format", f"expected {FORMAT!r}")
    if raw.get("version") != VERSION:
        raise ConfigError(str(path), "version", f"{raw.get('version')!r}: this reader knows version {VERSION}")
    cam = raw.get("camera")
    if not isinstance(cam, dict):
        raise ConfigError(str(path), "camera", "missing: an object with width_px, height_px, fx_px, fy_px, cx_px, "
                          "cy_px")
    lo, hi = IMAGE_SIDE_RANGE_PX
    width = _manifest_int(cam, "width_px", "camera.width_px", path, lo, hi)
    height = _manifest_int(cam, "height_px", "camera.height_px", path, lo, hi)
    return Manifest(
        width_px=width, height_px=height,
        fx_px=_manifest_float(cam, "fx_px", "camera.fx_px", path, 0.0, FOCAL_MAX_PX, lo_open=True),
        fy_px=_manifest_float(cam, "fy_px", "camera.fy_px", path, 0.0, FOCAL_MAX_PX, lo_open=True),
        cx_px=_manifest_float(cam, "cx_px", "camera.cx_px", path, 0.0, float(width)),
        cy_px=_manifest_float(cam, "cy_px", "camera.cy_px", path, 0.0, float(height)),
        frames=_manifest_int(raw, "frames", "frames", path, 0, MAX_FRAMES), raw=raw)


def _names(indices: Iterable[int], total: int) -> str:
    """``000085, 000086, 000087, ...``: the first few of ``total`` frame names."""
    shown = [frame_name(i) for _, i in zip(range(_SHOWN_NAMES), indices)]
    return ", ".join(shown) + (", ..." if total > len(shown) else "")


def _numbered(folder: Path, suffix: str) -> set[int]:
    """Indices of the ``NNNNNN<suffix>`` files in ``folder`` (none when it is not a folder)."""
    out: set[int] = set()
    for p in folder.glob(f"*{suffix}"):
        stem = p.name[:-len(suffix)]
        if len(stem) == 6 and stem.isascii() and stem.isdigit():
            out.add(int(stem))
    return out


def _png_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's header, None when ``data`` does not start like a PNG."""
    if len(data) < 24 or data[:8] != PNG_SIGNATURE or data[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


def _vec(value: Any, n: int, key: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ValueError(f"{key}: expected {n} numbers")
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{key}: not finite")
    return out


def _finite(value: Any, key: str) -> float:
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{key}: not finite")
    return out


def parse_label(data: Any) -> FrameLabel:
    """A label record from its JSON form; ValueError names the bad key."""
    if not isinstance(data, dict):
        raise ValueError("label: expected an object")
    try:
        cam, cam_s, sk = data["camera"], data["camera_s"], data["skier"]
        gates = []
        for i, g in enumerate(data["gates"]):
            poles = tuple(PoleLabel(world_m=_vec(p["world_m"], 3, f"gates[{i}].world_m"),  # type: ignore[arg-type]
                                    base_px=_vec(p["base_px"], 2, f"gates[{i}].base_px"),  # type: ignore[arg-type]
                                    visible=bool(p["visible"])) for p in g["poles"])
            if len(poles) != 2:
                raise ValueError(f"gates[{i}].poles: expected 2")
            if g["color"] not in ("red", "blue"):
                raise ValueError(f"gates[{i}].color: {g['color']!r} is not red|blue")
            panels = tuple(_vec(b, 4, f"gates[{i}].panels_px") for b in g["panels_px"])
            gates.append(GateLabel(gate_id=int(g["id"]), color=str(g["color"]),
                                   range_m=_finite(g["range_m"], f"gates[{i}].range_m"),
                                   poles=poles, panels_px=panels))  # type: ignore[arg-type]
        obstacles = tuple(
            ObstacleLabel(obstacle_id=int(o["id"]), kind=str(o["kind"]),
                          world_m=_vec(o["world_m"], 3, f"obstacles[{i}].world_m"),  # type: ignore[arg-type]
                          radius_m=_finite(o["radius_m"], f"obstacles[{i}].radius_m"),
                          box_px=_vec(o["box_px"], 4, f"obstacles[{i}].box_px"))  # type: ignore[arg-type]
            for i, o in enumerate(data["obstacles"]))
        return FrameLabel(
            t_s=_finite(data["t_s"], "t_s"),
            camera_position_w_m=_vec(cam["position_m"], 3, "camera.position_m"),  # type: ignore[arg-type]
            camera_quaternion_w_xyzw=_vec(cam["quaternion_xyzw"], 4, "camera.quaternion_xyzw"),  # type: ignore[arg-type]
            camera_position_s_m=_vec(cam_s["position_m"], 3, "camera_s.position_m"),  # type: ignore[arg-type]
            camera_quaternion_s_xyzw=_vec(cam_s["quaternion_xyzw"], 4, "camera_s.quaternion_xyzw"),  # type: ignore[arg-type]
            skier_x_m=_finite(sk["x_m"], "skier.x_m"), skier_y_m=_finite(sk["y_m"], "skier.y_m"),
            skier_heading_rad=_finite(sk["heading_rad"], "skier.heading_rad"),
            gates=tuple(gates), obstacles=obstacles)
    except KeyError as exc:
        raise ValueError(f"missing key {exc.args[0]!r}") from None
    except (TypeError, AttributeError, OverflowError) as exc:  # OverflowError: int() of an infinite id
        raise ValueError(f"malformed: {exc}") from None


class Dataset:
    """A frames dataset on disk; ``frames()`` yields the good frames and collects the problems.

    ``warnings`` holds the one-line findings about the dataset as a whole (the manifest's frame count against
    the files on disk), made once when it is opened."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.manifest = read_manifest(root)
        self.problems: list[FrameProblem] = []
        self.warnings: list[str] = []
        self._indices = self._check_frame_count()

    def _check_frame_count(self) -> list[int]:
        path = self.root / "manifest.json"
        claimed = self.manifest.frames
        on_disk = _numbered(self.root / "frames", ".png") | _numbered(self.root / "labels", ".json")
        inside = sorted(i for i in on_disk if i < claimed)
        beyond = sorted(i for i in on_disk if i >= claimed)
        if claimed and not inside:
            raise ConfigError(str(path), "frames", f"{claimed} claimed, but none of frames/000000.png .. "
                              f"{frame_name(claimed - 1)}.png (or their labels) is on disk")
        count = inside[-1] + 1 if inside else 0
        if count < claimed:
            self.warnings.append(
                f"{path}: frames: {claimed} claimed, but the last frame on disk is {frame_name(count - 1)}: "
                f"{claimed - count} frames from {frame_name(count)} on are not there "
                f"({_names(range(count, claimed), claimed - count)}), evaluating {count}")
        if beyond:
            self.warnings.append(
                f"{path}: frames: {claimed} claimed, but {len(beyond)} more frames are on disk past the claim "
                f"({_names(beyond, len(beyond))}): ignored")
        return list(range(count))

    def indices(self) -> list[int]:
        """The frame numbers of the dataset: 0 up to the manifest's count (clamped to the files on disk)."""
        return list(self._indices)

    def load(self, index: int) -> Frame | FrameProblem:
        name = frame_name(index)
        img_path = self.root / "frames" / f"{name}.png"
        lab_path = self.root / "labels" / f"{name}.json"
        if not img_path.exists():
            return FrameProblem(index, str(img_path), "missing frame")
        if not lab_path.exists():
            return FrameProblem(index, str(lab_path), "missing label")
        m = self.manifest
        try:  # a PNG is at most about the raw size; twice that plus slack is generous
            data = read_input_bytes(img_path, 6 * m.width_px * m.height_px + (1 << 20))
        except ConfigError as exc:
            return FrameProblem(index, str(img_path), exc.reason)
        size = _png_size(data)
        if size is None:
            return FrameProblem(index, str(img_path), "corrupt or truncated image")
        if size != (m.width_px, m.height_px):  # before decoding: a small file may claim a huge image
            return FrameProblem(index, str(img_path), f"wrong size {size[0]}x{size[1]}, expected "
                                f"{m.width_px}x{m.height_px}")
        bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
        if bgr is None:
            return FrameProblem(index, str(img_path), "corrupt or truncated image")
        if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
            return FrameProblem(index, str(img_path), f"not an 8-bit RGB image (shape {bgr.shape}, {bgr.dtype})")
        if bgr.shape[:2] != (m.height_px, m.width_px):
            return FrameProblem(index, str(img_path), f"wrong size {bgr.shape[1]}x{bgr.shape[0]}, expected "
                                f"{m.width_px}x{m.height_px}")
        try:
            text = read_input_bytes(lab_path, LABEL_MAX_BYTES).decode("utf-8")
            label = parse_label(json.loads(text))
        except ConfigError as exc:
            return FrameProblem(index, str(lab_path), f"unreadable label: {exc.reason}")
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            return FrameProblem(index, str(lab_path), f"unreadable label: {exc}")
        except RecursionError:
            return FrameProblem(index, str(lab_path), "unreadable label: nested too deeply")
        except ValueError as exc:
            return FrameProblem(index, str(lab_path), f"broken label: {exc}")
        rgb: NDArray[np.uint8] = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
        return Frame(index=index, image=rgb, label=label)

    def frames(self) -> Iterator[Frame]:
        for index in self._indices:
            item = self.load(index)
            if isinstance(item, FrameProblem):
                self.problems.append(item)
            else:
                yield item
