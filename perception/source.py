"""Perception sources: one protocol, ``PerceptionSource``, for whatever turns the robot's samples into tracks
for the planner (DESIGN.md section 5), and the vision implementation.

- ``VisionPerception`` (mode ``vision``): the trunk camera's frame through the OpenCV detector
  (``perception.detector``) into the Kalman tracker (``perception.tracker``);
- ``perception.oracle.OraclePerception`` (mode ``oracle``): ground truth in the field of view, with noise.

A source is called once per camera period with a ``PerceptionSample`` and answers a ``PerceptionReport``
(the tracks, and the frame's detections where there are any). It keeps its own state (tracks, fused
estimates) and reads no clock, file or global random state.
"""

from __future__ import annotations

from typing import Protocol

from autoski.foundation.records import GateGeometryConfig
from perception.camera import PinholeCamera
from perception.config import DetectorConfig, TrackerConfig
from perception.detector import GateDetector
from perception.messages import PerceptionMode, PerceptionReport, PerceptionSample, TrackList
from perception.tracker import GateTracker


class PerceptionSource(Protocol):
    """Samples in, tracks out (one verb: ``update``); ``empty`` is the track list before the first sample."""

    mode: PerceptionMode

    def empty(self) -> TrackList: ...

    def update(self, sample: PerceptionSample) -> PerceptionReport: ...


class VisionPerception:
    """The ``vision`` perception source: detector, then tracker, on each camera frame."""

    mode = PerceptionMode.VISION

    def __init__(self, camera: PinholeCamera, *, gate: GateGeometryConfig, detector: DetectorConfig,
                 tracker: TrackerConfig) -> None:
        self._detector = GateDetector(camera, gate, detector)
        self._tracker = GateTracker(camera, gate, tracker)

    def empty(self) -> TrackList:
        return TrackList(t_s=0.0, source=self.mode, tracks=())

    def update(self, sample: PerceptionSample) -> PerceptionReport:
        if sample.image_rgb is None or sample.camera is None:
            raise ValueError("vision needs a camera frame and its pose (PerceptionSample.image_rgb, .camera)")
        detections = self._detector.detect(sample.image_rgb, sample.camera, sample.t_s)
        return PerceptionReport(tracks=self._tracker.update(detections, sample.odometry_w), detections=detections)
