"""``--rerun FILE.rrd``: the episode logged for the Rerun viewer (extra ``viz``: rerun-sdk).

Timeline ``sim_time`` (seconds of simulated time). Entities:
- ``camera/image``: the trunk camera frames (10 Hz); ``camera/detections``: the detector's panel boxes
  (red or blue) and ``camera/obstacles``; ``camera/tracks``: confirmed tracks projected into the image;
- ``world/course/gates``, ``world/course/obstacles``: the course in W (static);
  ``world/track``: the line skied so far; ``world/robot``: the mid-ski point;
- ``scalars/*``: speed, edging, trunk, curvature command and achieved, ski loads, true and estimated
  ZMP, stability index (true and estimated), at the control rate.
Open with ``rerun FILE.rrd``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from autoski.config import Config
from autoski.perception_pipeline import camera_pose_s
from autoski.runner import DriverInfo
from perception.camera import PinholeCamera
from perception.messages import GateColor, Pose2D
from sim.course import Course
from sim.messages import StepResult

RGB = {GateColor.RED: (220, 30, 30), GateColor.BLUE: (30, 60, 220)}


class RerunLog:
    """Episode hook writing an .rrd recording from what each tick carries (the step result, the driver's
    ``DriverInfo`` with its detections and tracks); it logs the camera frames when there are any."""

    needs_camera = False

    def __init__(self, path: Path, course: Course, config: Config) -> None:
        import rerun as rr

        self.rr: Any = rr
        self.rec: Any = rr.RecordingStream("autoski")
        self.rec.save(str(path))
        self.camera = PinholeCamera.from_config(config.camera)
        self._track: list[tuple[float, float, float]] = []
        self._log_course(course)

    def _log_course(self, course: Course) -> None:
        rr = self.rr
        strips, colors = [], []
        for g in course.gates:
            (xl, yl), (xr, yr) = g.poles()
            strips.append([[xl, yl, 0.0], [xl, yl, 1.8]])
            strips.append([[xr, yr, 0.0], [xr, yr, 1.8]])
            col = RGB[GateColor(g.color)]
            colors += [col, col]
        if strips:
            self.rec.log("world/course/gates", rr.LineStrips3D(strips, colors=colors), static=True)
        if course.obstacles:
            self.rec.log("world/course/obstacles",
                         rr.Points3D([[o.x_m, o.y_m, 0.0] for o in course.obstacles],
                                     radii=[o.radius_m for o in course.obstacles], colors=[(90, 80, 70)]),
                         static=True)

    def on_tick(self, result: StepResult, info: DriverInfo) -> None:
        rr, rec = self.rr, self.rec
        tr, ob = result.truth, result.observation
        rec.set_time("sim_time", duration=tr.t_s)
        for name, value in (("speed_mps", tr.speed_mps), ("edging_deg", math.degrees(tr.edging_rad)),
                            ("trunk_deg", math.degrees(tr.trunk_rad)), ("kappa_cmd_1pm", info.kappa_cmd_1pm),
                            ("kappa_1pm", tr.kappa_1pm), ("f_left_n", tr.f_left_n), ("f_right_n", tr.f_right_n),
                            ("zmp_true_m", tr.zmp_y_m), ("zmp_est_m", info.zmp_y_est_m),
                            ("stability_true", tr.stability_index), ("stability_est", info.stability_index)):
            if math.isfinite(value):
                rec.log(f"scalars/{name}", rr.Scalars(value))
        self._track.append((tr.x_m, tr.y_m, 0.05))
        frame = ob.frame
        if frame is None:
            return
        rec.log("world/track", rr.LineStrips3D([self._track], colors=[(20, 120, 20)]))
        rec.log("world/robot", rr.Points3D([[tr.x_m, tr.y_m, 0.3]], radii=[0.3], colors=[(240, 140, 20)]))
        rec.log("camera/image", rr.Image(frame.rgb))
        det = info.detections
        if det is not None:
            boxes = [(p.panel_box_px.u0_px, p.panel_box_px.v0_px, p.panel_box_px.u1_px, p.panel_box_px.v1_px)
                     for g in det.gates for p in g.poles]
            cols = [RGB[g.color] for g in det.gates for _ in g.poles]
            rec.log("camera/detections", rr.Boxes2D(array=np.array(boxes).reshape(-1, 4),
                                                    array_format=rr.Box2DFormat.XYXY, colors=cols))
            obs_boxes = [(o.box_px.u0_px, o.box_px.v0_px, o.box_px.u1_px, o.box_px.v1_px) for o in det.obstacles]
            rec.log("camera/obstacles", rr.Boxes2D(array=np.array(obs_boxes).reshape(-1, 4),
                                                   array_format=rr.Box2DFormat.XYXY, colors=[(90, 90, 90)]))
        if info.tracks is None:
            return
        odo = ob.odometry
        pixels = self.camera.track_pixels(camera_pose_s(frame), Pose2D(odo.x_m, odo.y_m, odo.heading_rad),
                                          info.tracks.confirmed())
        rec.log("camera/tracks", rr.Points2D(np.array([[u, v] for _, u, v in pixels]).reshape(-1, 2),
                                             labels=[str(i) for i, _, _ in pixels], colors=[(0, 200, 0)],
                                             radii=[3.0]))

    def on_end(self, last: StepResult) -> None:
        return

    def metrics(self) -> dict[str, Any]:
        return {}

    def close(self) -> None:
        self.rec.flush()
