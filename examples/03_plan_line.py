"""03: plan the line through two gates and an obstacle (planning.planner.Planner).

Hands the planner a track list as perception would (two confirmed gates, one rock between them) and
prints its status, the passage points and the curvature command, smoothed by ruckig, over one second.

    .venv/bin/python examples/03_plan_line.py
"""

from __future__ import annotations

from autoski.autonomy import build_planner
from autoski.config import Config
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
from planning.messages import PlannerInput


def gate(track_id: int, x_m: float, y_m: float, color: GateColor) -> GateTrack:
    return GateTrack(track_id=track_id, color=color, status=TrackStatus.CONFIRMED, center_w_m=(x_m, y_m), width_m=4.0,
                     cov_w=((0.01, 0.0, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, 0.01)), hits=10, misses=0,
                     first_seen_s=0.0, last_seen_s=0.0)


def main() -> None:
    config = Config()
    planner = build_planner(config)
    rock = ObstacleEstimate(obstacle_id=0, kind=ObstacleKind.ROCK, center_w_m=(25.0, 0.5), radius_m=0.6, hits=5,
                            last_seen_s=0.0)
    tracks = TrackList(t_s=0.0, source=PerceptionMode.ORACLE, tracks=(gate(0, 15.0, 2.5, GateColor.RED),
                                                                        gate(1, 30.0, -2.5, GateColor.BLUE)),
                       obstacles=(rock,))
    for k in range(0, 101, 20):
        t = k / config.sim.control_hz
        out = planner.step(PlannerInput(t_s=t, odometry_w=Pose2D(5.0 + 5.0 * t, 0.0, 0.0), speed_mps=5.0,
                                        tracks=tracks))
        print(f"t {t:4.2f} s  {out.status.value:16s} kappa_cmd {out.kappa_cmd_1pm:+.4f} 1/m  "
              f"clearance {out.plan_clearance_m:.2f} m")
    for p in out.passages:
        print(f"  gate {p.gate_id}: pass at ({p.passage_w_m[0]:.2f}, {p.passage_w_m[1]:.2f}) m")


if __name__ == "__main__":
    main()
