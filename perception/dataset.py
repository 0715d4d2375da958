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
truncated, missing or wrong-size image, or a broken label, becomes a ``FrameProblem`` naming the
file, and the frame is skipped. A directory that is not a dataset raises ``ConfigError`` (one line).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from autoski.config import ConfigError

FORMAT = "autoski-frames"
VERSION = 1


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
        ok = cv2.imwrite(str(self.root / "frames" / f"{name}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        if not ok:
            raise OSError(f"cannot write {self.root / 'frames' / name}.png")
        (self.root / "labels" / f"{name}.json").write_text(json.dumps(label, allow_nan=False), encoding="utf-8")
        self.count += 1
        return index

    def close(self) -> None:
        data = {"format": FORMAT, "version": VERSION, **self.manifest, "frames": self.count}
        (self.root / "manifest.json").write_text(json.dumps(data, indent=2, allow_nan=False) + "\n",
                                                 encoding="utf-8")


# ---- reading ------------------------------------------------------------------------------


def read_manifest(root: Path) -> Manifest:
    path = root / "manifest.json"
    if not root.is_dir():
        raise ConfigError(str(root), "", "not a directory")
    if not path.is_file():
        raise ConfigError(str(root), "manifest.json", "missing: not an autoski frames dataset")
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(str(path), "", f"unreadable manifest: {exc}") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise ConfigError(str(path), "format", f"expected {FORMAT!r}")
    if raw.get("version") != VERSION:
        raise ConfigError(str(path), "version", f"{raw.get('version')!r}: this reader knows version {VERSION}")
    cam = raw.get("camera")
    try:
        assert isinstance(cam, dict)
        manifest = Manifest(width_px=int(cam["width_px"]), height_px=int(cam["height_px"]), fx_px=float(cam["fx_px"]),
                            fy_px=float(cam["fy_px"]), cx_px=float(cam["cx_px"]), cy_px=float(cam["cy_px"]),
                            frames=int(raw["frames"]), raw=raw)
    except (AssertionError, KeyError, TypeError, ValueError):
        raise ConfigError(str(path), "camera", "needs width_px, height_px, fx_px, fy_px, cx_px, cy_px; "
                          "and frames") from None
    if manifest.width_px <= 0 or manifest.height_px <= 0 or manifest.frames < 0:
        raise ConfigError(str(path), "camera", "image size and frame count must be positive")
    return manifest


def _vec(value: Any, n: int, key: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ValueError(f"{key}: expected {n} numbers")
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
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
            gates.append(GateLabel(gate_id=int(g["id"]), color=str(g["color"]), range_m=float(g["range_m"]),
                                   poles=poles, panels_px=panels))  # type: ignore[arg-type]
        obstacles = tuple(
            ObstacleLabel(obstacle_id=int(o["id"]), kind=str(o["kind"]),
                          world_m=_vec(o["world_m"], 3, f"obstacles[{i}].world_m"),  # type: ignore[arg-type]
                          radius_m=float(o["radius_m"]), box_px=_vec(o["box_px"], 4, f"obstacles[{i}].box_px"))  # type: ignore[arg-type]
            for i, o in enumerate(data["obstacles"]))
        return FrameLabel(
            t_s=float(data["t_s"]),
            camera_position_w_m=_vec(cam["position_m"], 3, "camera.position_m"),  # type: ignore[arg-type]
            camera_quaternion_w_xyzw=_vec(cam["quaternion_xyzw"], 4, "camera.quaternion_xyzw"),  # type: ignore[arg-type]
            camera_position_s_m=_vec(cam_s["position_m"], 3, "camera_s.position_m"),  # type: ignore[arg-type]
            camera_quaternion_s_xyzw=_vec(cam_s["quaternion_xyzw"], 4, "camera_s.quaternion_xyzw"),  # type: ignore[arg-type]
            skier_x_m=float(sk["x_m"]), skier_y_m=float(sk["y_m"]), skier_heading_rad=float(sk["heading_rad"]),
            gates=tuple(gates), obstacles=obstacles)
    except KeyError as exc:
        raise ValueError(f"missing key {exc.args[0]!r}") from None
    except (TypeError, AttributeError) as exc:
        raise ValueError(f"malformed: {exc}") from None


class Dataset:
    """A frames dataset on disk; ``frames()`` yields the good frames and collects the problems."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.manifest = read_manifest(root)
        self.problems: list[FrameProblem] = []

    def indices(self) -> list[int]:
        names = {p.stem for p in (self.root / "frames").glob("*.png")} | \
            {p.stem for p in (self.root / "labels").glob("*.json")}
        found = sorted(int(n) for n in names if n.isdigit())
        return sorted(set(found) | set(range(self.manifest.frames)))

    def load(self, index: int) -> Frame | FrameProblem:
        name = frame_name(index)
        img_path = self.root / "frames" / f"{name}.png"
        lab_path = self.root / "labels" / f"{name}.json"
        if not img_path.is_file():
            return FrameProblem(index, str(img_path), "missing frame")
        if not lab_path.is_file():
            return FrameProblem(index, str(lab_path), "missing label")
        raw = np.fromfile(str(img_path), dtype=np.uint8)
        bgr = cv2.imdecode(raw, cv2.IMREAD_UNCHANGED) if raw.size else None
        if bgr is None:
            return FrameProblem(index, str(img_path), "corrupt or truncated image")
        if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
            return FrameProblem(index, str(img_path), f"not an 8-bit RGB image (shape {bgr.shape}, {bgr.dtype})")
        if bgr.shape[:2] != (self.manifest.height_px, self.manifest.width_px):
            return FrameProblem(index, str(img_path), f"wrong size {bgr.shape[1]}x{bgr.shape[0]}, expected "
                                f"{self.manifest.width_px}x{self.manifest.height_px}")
        try:
            label = parse_label(json.loads(lab_path.read_text(encoding="utf-8")))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            return FrameProblem(index, str(lab_path), f"unreadable label: {exc}")
        except ValueError as exc:
            return FrameProblem(index, str(lab_path), f"broken label: {exc}")
        rgb: NDArray[np.uint8] = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
        return Frame(index=index, image=rgb, label=label)

    def frames(self) -> Iterator[Frame]:
        for index in self.indices():
            item = self.load(index)
            if isinstance(item, FrameProblem):
                self.problems.append(item)
            else:
                yield item
