"""``camera.mp4``: the trunk camera's view with what perception made of it (imageio + its ffmpeg plugin).

Each camera frame is drawn with the detector's gate panels (boxes in the gate's colour, the range
underneath), obstacles (grey boxes), the confirmed tracks projected back into the image (crosses with
their ids) and a status line (time, speed, edging, planner status). Frames are 2x upscaled for
viewing.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from autoski.config import Config
from autoski.perception_pipeline import camera_pose_s
from autoski.runner import DriverInfo
from perception.camera import PinholeCamera
from perception.messages import Detections, GateColor, Pose2D
from sim.messages import StepResult

BGR = {GateColor.RED: (40, 40, 230), GateColor.BLUE: (230, 80, 40)}
SCALE = 2


def annotate(rgb: NDArray[np.uint8], *, detections: Detections | None, track_pixels: list[tuple[int, float, float]],
             status: str) -> NDArray[np.uint8]:
    """The frame (RGB in, RGB out, upscaled) with detections, tracks and a status line drawn."""
    img = cv2.resize(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), None, fx=SCALE, fy=SCALE,
                     interpolation=cv2.INTER_NEAREST)
    if detections is not None:
        for g in detections.gates:
            col = BGR[g.color]
            for p in g.poles:
                b = p.panel_box_px
                cv2.rectangle(img, (int(b.u0_px * SCALE), int(b.v0_px * SCALE)),
                              (int((b.u1_px + 1) * SCALE), int((b.v1_px + 1) * SCALE)), col, 1)
                u, v = p.base_px
                cv2.circle(img, (int(u * SCALE), int(v * SCALE)), 3, col, -1)
            top = min(p.panel_box_px.v0_px for p in g.poles)
            left = min(p.panel_box_px.u0_px for p in g.poles)
            cv2.putText(img, f"{g.range_m:.1f}m", (int(left * SCALE), int(top * SCALE) - 4), cv2.FONT_HERSHEY_SIMPLEX,
                        0.4, col, 1, cv2.LINE_AA)
        for o in detections.obstacles:
            b = o.box_px
            cv2.rectangle(img, (int(b.u0_px * SCALE), int(b.v0_px * SCALE)),
                          (int((b.u1_px + 1) * SCALE), int((b.v1_px + 1) * SCALE)), (90, 90, 90), 1)
    for track_id, u, v in track_pixels:
        if math.isfinite(u) and math.isfinite(v):
            c = (int(u * SCALE), int(v * SCALE))
            cv2.drawMarker(img, c, (0, 200, 0), cv2.MARKER_CROSS, 10, 1)
            cv2.putText(img, str(track_id), (c[0] + 4, c[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 160, 0), 1,
                        cv2.LINE_AA)
    cv2.rectangle(img, (0, 0), (img.shape[1], 18), (255, 255, 255), -1)
    cv2.putText(img, status, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (20, 20, 20), 1, cv2.LINE_AA)
    out: NDArray[np.uint8] = np.ascontiguousarray(img[:, :, ::-1])
    return out


class CameraVideo:
    """Writes annotated frames to an H.264 MP4 at the camera rate: into a temporary file beside ``path``, renamed
    to ``path`` when the video is closed complete (a write that failed, a full disk, leaves no truncated MP4)."""

    def __init__(self, path: Path, fps: int) -> None:
        import imageio.v2 as iio

        self.path = path
        self._partial = path.with_name(f".{path.stem}.partial{path.suffix}")
        self._writer: Any = iio.get_writer(str(self._partial), fps=fps, codec="libx264", quality=7,
                                           macro_block_size=8, ffmpeg_log_level="error")
        self._failed = False
        self.frames = 0

    def add(self, rgb: NDArray[np.uint8]) -> None:
        try:
            self._writer.append_data(rgb)
        except BaseException:
            self._failed = True
            raise
        self.frames += 1

    def close(self) -> None:
        try:
            self._writer.close()
            if not self._failed:
                self._partial.replace(self.path)
        finally:
            self._partial.unlink(missing_ok=True)


class CameraRecorder:
    """Episode hook: every camera frame of the episode, annotated with the detections and confirmed tracks the
    driver reports (``DriverInfo``); it needs the camera rendered."""

    needs_camera = True

    def __init__(self, path: Path, config: Config) -> None:
        self.video = CameraVideo(path, fps=config.camera.hz)
        self.camera = PinholeCamera.from_config(config.camera)

    def on_tick(self, result: StepResult, info: DriverInfo) -> None:
        frame = result.observation.frame
        if frame is None:
            return
        pixels: list[tuple[int, float, float]] = []
        if info.tracks is not None:
            odo = result.observation.odometry
            pixels = self.camera.track_pixels(camera_pose_s(frame), Pose2D(odo.x_m, odo.y_m, odo.heading_rad),
                                              info.tracks.confirmed())
        tr = result.truth
        status = (f"t {tr.t_s:5.1f} s  v {tr.speed_mps:4.1f} m/s  edging {math.degrees(tr.edging_rad):+5.1f} deg  "
                  f"trunk {math.degrees(tr.trunk_rad):+5.1f} deg  {info.planner_status}")
        self.video.add(annotate(frame.rgb, detections=info.detections, track_pixels=pixels, status=status))

    def on_end(self, last: StepResult) -> None:
        return

    def metrics(self) -> dict[str, Any]:
        return {}

    def close(self) -> None:
        self.video.close()
