"""The simulator's truth and the autonomy layers' models call the one physics of ``autoski.foundation``: the snow's
penetration depth min(F / k, d_max), gravity and the skis' footprint half-width agree exactly between the layers."""

from __future__ import annotations

import math

import pytest

from autoski.autonomy import build_planner
from autoski.config import Config, replace_path
from autoski.foundation.physics import GRAVITY_MPS2, penetration_depth_m
from autoski.foundation.records import SnowConfig
from control.inverse_model import ski_penetration_m
from control.zmp import lateral_gravity
from perception.messages import (
    GateColor,
    GateTrack,
    ObstacleEstimate,
    ObstacleKind,
    PerceptionMode,
    Pose2D,
    TrackList,
    TrackStatus,
)
from planning.limits import nominal_depth_m
from planning.messages import PlannerInput
from sim.interaction import InteractionParams, SkiContact, turn_curvature

CFG = Config()


@pytest.mark.parametrize("load_n", [0.0, 10.0, 88.29, 749.99, 750.0, 1.0e4])
def test_penetration_depth_is_linear_then_capped(load_n: float) -> None:
    snow = SnowConfig()
    assert penetration_depth_m(snow, load_n) == min(load_n / snow.stiffness_npm, snow.max_penetration_m)


def test_the_layers_share_the_penetration_depth() -> None:
    snow = replace_path(CFG, "snow.max_penetration_m", 0.002).snow  # the cap in reach of one ski's load
    mass = CFG.robot.mass_kg
    for load in (40.0, 80.0, 200.0):
        turn = turn_curvature(InteractionParams(mass_kg=mass, ski=CFG.ski, snow=snow, air=CFG.air),
                              SkiContact(edging_rad=0.2, f_left_n=load, f_right_n=2 * load, y_left_m=0.15,
                                         y_right_m=-0.15))
        assert (turn.depth_left_m, turn.depth_right_m) == (penetration_depth_m(snow, load),
                                                           penetration_depth_m(snow, 2 * load))
    assert ski_penetration_m(snow, mass, 9.0, 4.0) == penetration_depth_m(snow, 0.5 * mass * math.hypot(9.0, 4.0))
    assert nominal_depth_m(CFG.robot, CFG.snow) == penetration_depth_m(CFG.snow, 0.5 * mass * GRAVITY_MPS2)


def test_one_gravity_and_one_footprint() -> None:
    assert GRAVITY_MPS2 == 9.81
    assert lateral_gravity(0.0) == (0.0, GRAVITY_MPS2)
    half = CFG.robot.footprint_half_width_m(CFG.ski)
    assert half == (CFG.robot.leg_spacing_m + CFG.ski.waist_width_m) / 2.0
    # the planner grows an obstacle by the same half-width (and its margin) as the simulator's footprint
    planner = build_planner(CFG)
    rock = ObstacleEstimate(obstacle_id=0, kind=ObstacleKind.ROCK, center_w_m=(20.0, 3.0), radius_m=0.5, hits=3,
                            last_seen_s=0.0)
    gate = GateTrack(track_id=0, color=GateColor.RED, status=TrackStatus.CONFIRMED, center_w_m=(30.0, 0.0),
                     width_m=4.0, cov_w=((0.01, 0.0, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, 0.01)), hits=5, misses=0,
                     first_seen_s=0.0, last_seen_s=0.0)
    planner.step(PlannerInput(t_s=0.0, odometry_w=Pose2D(5.0, 0.0, 0.0), speed_mps=4.0,
                              tracks=TrackList(t_s=0.0, source=PerceptionMode.ORACLE, tracks=(gate,),
                                               obstacles=(rock,))))
    (keepout,) = planner.keepouts
    assert keepout.radius_m == 0.5 + half + CFG.planner.obstacle_margin_m
