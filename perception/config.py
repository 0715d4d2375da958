"""The perception layer's config sections: ``perception`` (the mode) with ``perception.detector`` (the OpenCV
gate and obstacle detector), ``perception.tracker`` (Kalman gate tracks, Hungarian assignment, M-of-N
confirmation) and ``perception.oracle`` (ground-truth gates with noise, dropout and delay).

The perception layer owns these records (DESIGN.md sections 2 and 5; the key names are the config file's).
``perception.gate``, the gate geometry, is a foundation record (``autoski.foundation.records``): the simulator
renders the same gate the detector looks for. No paper equation is implemented here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from autoski.foundation.records import GateGeometryConfig
from autoski.foundation.schema import fld, section


@dataclass(frozen=True)
class DetectorConfig:
    """OpenCV gate/obstacle detector: HSV thresholds, shape filters, range noise model."""

    input_order: Literal["rgb", "bgr"] = fld("rgb", doc="channel order of the frames given to the detector")
    saturation_min: float = fld(0.45, lo=0.05, hi=1.0, doc="HSV saturation (0..1) of gate colour pixels")
    haze_saturation_min: float = fld(0.25, lo=0.05, hi=1.0,
                                     doc="HSV saturation (0..1) of gate colour pixels in a blob with no pixel above "
                                         "saturation_min (a panel seen through fog or haze)")
    chroma_min: float = fld(0.16, lo=0.0, hi=1.0,
                            doc="chroma (max - min of the channels, 0..1) of those pixels: fog does not lower it")
    value_min: float = fld(0.25, lo=0.0, hi=1.0, doc="HSV value (0..1) of gate colour pixels")
    red_hue_max_deg: float = fld(18.0, lo=1.0, hi=60.0, unit="deg", doc="red: hue <= this or >= 360 - this")
    blue_hue_min_deg: float = fld(200.0, lo=150.0, hi=260.0, unit="deg")
    blue_hue_max_deg: float = fld(260.0, lo=200.0, hi=300.0, unit="deg")
    min_panel_area_px: int = fld(10, lo=1, hi=10000, unit="px", doc="smallest colour blob kept")
    min_cut_panel_area_px: int = fld(400, lo=1, hi=100000, unit="px",
                                     doc="smallest box of a blob cut by the top or bottom image border kept as a "
                                         "panel box (its height unknown: in no gate)")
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
    legs_value_max: float = fld(0.45, lo=0.01, hi=1.0,
                                doc="HSV value (0..1) below which a pixel under a panel is dark (a distractor's legs)")
    legs_saturation_max: float = fld(0.5, lo=0.0, hi=1.0,
                                     doc="saturation (0..1) of the dark pixels' mean colour below which they are "
                                         "grey (legs; a tree behind is green)")
    dark_value_max: float = fld(0.5, lo=0.05, hi=0.95, doc="HSV value (0..1) below which a pixel is dark")
    rock_contrast_min: float = fld(0.3, lo=0.05, hi=0.95,
                                   doc="or darker than this fraction below the mean value of its image row (the "
                                       "snow at that distance: in fog a rock's contrast fades with range while the "
                                       "snow and the airlight stay bright)")
    rock_saturation_max: float = fld(0.45, lo=0.05, hi=1.0, doc="dark pixels less saturated than this are rock")
    tree_hue_min_deg: float = fld(70.0, lo=30.0, hi=180.0, unit="deg")
    tree_hue_max_deg: float = fld(170.0, lo=60.0, hi=200.0, unit="deg")
    tree_saturation_min: float = fld(0.35, lo=0.05, hi=1.0)
    tree_haze_saturation_min: float = fld(0.1, lo=0.0, hi=1.0,
                                          doc="or at least this saturated where dark (a tree hazed by fog)")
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
    panel_motion_range_fraction: float = fld(0.05, lo=0.0, hi=1.0,
                                             doc="range sigma over range of a gate measured from a panel that may "
                                                 "swing and twist in the wind (along the line of sight)")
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
