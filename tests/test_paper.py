"""The paper's experiment (section 4) with the full stack, gates known as in the paper's simulation (oracle
perception): the controlled torso, skiing the locked run's line again, keeps a higher minimum stability index
than the locked one on the same turns (tracks within 1 m), and in the first two turns of the locked run the
outer ski almost loses contact (under 10 % of the load), as the paper saw. The second run's guidance
(``TrackReplay``) is checked alone against a kinematic skier with the skis' curvature response."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from autoski.autonomy import ReferenceTrack
from autoski.config import Config, replace_path
from autoski.courses import shipped_courses
from autoski.paper import run_paper
from autoski.trace import COLUMNS, TraceRow, trace_row
from perception.messages import Pose2D
from sim.course import load_course

COURSE = shipped_courses()["paper"]


def test_paper_locked_vs_controlled(tmp_path: Path) -> None:
    comp = run_paper(load_course(COURSE), replace_path(Config(), "perception.mode", "oracle"), tmp_path,
                     progress=False)
    print(json.dumps(comp, indent=1))
    assert comp["status"] == {"locked": "finished", "controlled": "finished"}
    # The paper's claims with margins over the spread measured on episode seeds 0-4 and starts moved by
    # +-1e-12 m (what another CPU does to a closed loop): least index 0.10-0.22 locked, 0.40-0.42 controlled;
    # tracks 0.10-0.66 m apart (the same turns: gates 12 m apart, 4 m wide); outer ski 3.2-6.0 % locked.
    assert comp["min_stability_index"]["controlled"] > comp["min_stability_index"]["locked"] + 0.1
    assert comp["max_track_deviation_m"] <= 1.0
    assert comp["outer_ski_min_load_fraction_first_turns"]["locked"] < 0.1
    assert comp["gates_passed"]["locked"] == comp["gates_passed"]["controlled"] == comp["gates_total"]
    # speed from 2 m/s to about 5 m/s, as in the paper
    assert 4.0 <= comp["max_speed_mps"]["locked"] <= 6.0
    # the second run skied the first one's line, not a plan of its own
    with (tmp_path / "controlled" / "trace.csv").open(newline="", encoding="utf-8") as fh:
        statuses = {rec["planner_status"] for rec in csv.DictReader(fh)}
    assert statuses - {""} == {"track_replay"}  # the last row is the end state (no command)
    for name in ("comparison.json", "fig9_track.png", "fig10_forces.png", "fig11_zmp.png", "locked/metrics.json",
                 "controlled/trace.csv"):
        assert (tmp_path / name).stat().st_size > 0, name


def _row(**values: float) -> TraceRow:
    """A trace row with these values (NaN elsewhere: the replay reads x, y, heading and the command only)."""
    blank: dict[str, object] = {c: math.nan for c in COLUMNS}
    return trace_row(blank | {"skidding": 0, "next_gate": 0, "planner_status": "", "tracks_confirmed": 0} | values)


def _reference(kappa: float = 0.05, length_m: float = 120.0) -> ReferenceTrack:
    """A circular arc of curvature ``kappa`` from the origin heading +x, recorded every 5 cm."""
    rows: list[TraceRow] = []
    for s_m in np.arange(0.0, length_m, 0.05):
        psi = kappa * s_m
        rows.append(_row(x_m=math.sin(psi) / kappa, y_m=(1.0 - math.cos(psi)) / kappa, heading_rad=psi,
                         kappa_cmd_1pm=kappa))
    return ReferenceTrack.from_rows(rows)


def test_track_replay_law_on_and_beside_the_line() -> None:
    ref = _reference(kappa=0.05, length_m=30.0)  # a quarter of the arc stays well below 90 deg of heading
    s_m = 10.0
    psi = 0.05 * s_m
    on = Pose2D(math.sin(psi) / 0.05, (1.0 - math.cos(psi)) / 0.05, psi)
    assert ref.curvature(on, 4.0, 3.0) == pytest.approx(0.05, abs=1e-4)
    # 0.3 m to the right of the line (y lower at the same x), heading along it: turn left by 2 e cos(psi) / L^2
    right = Pose2D(on.x_m, on.y_m - 0.3, psi)
    assert ref.curvature(right, 4.0, 3.0) == pytest.approx(0.05 + 2.0 * 0.3 * math.cos(psi) / 144.0, abs=1e-4)
    # on the line but heading 0.1 rad to its left: turn right by 2 L 0.1 / L^2
    askew = Pose2D(on.x_m, on.y_m, psi + 0.1)
    assert ref.curvature(askew, 4.0, 3.0) == pytest.approx(0.05 - 2.0 * 0.1 / 12.0, abs=1e-4)


def test_track_replay_converges_with_the_skis_curvature_response() -> None:
    """A unicycle whose curvature follows the command after the skis' dead time and lag (planner.tracking's
    fitted response) starts 0.5 m beside an S line and ends on it: the default preview is stable there."""
    cfg = Config()
    dead_s, lag_s = cfg.planner.tracking.curvature_dead_time_s, cfg.planner.tracking.curvature_lag_s
    dt = 0.01

    State = tuple[float, float, float, float]  # x, y, heading, achieved curvature

    def plant(kappa: float, state: State, pending: list[float]) -> State:
        x, y, psi, k = state
        pending.append(kappa)
        k += (pending.pop(0) - k) * dt / lag_s
        psi += 5.0 * k * dt
        return (x + 5.0 * dt * math.cos(psi), y + 5.0 * dt * math.sin(psi), psi, k)

    # the recorded run: an S line, commands 0.06 sin(2 pi t / 6) at 5 m/s through the same response
    rows: list[TraceRow] = []
    state: State = (0.0, 0.0, 0.0, 0.0)
    pending = [0.0] * round(dead_s / dt)
    for k in range(int(60.0 / dt)):
        kappa = 0.06 * math.sin(2.0 * math.pi * k * dt / 6.0)
        rows.append(_row(x_m=state[0], y_m=state[1], heading_rad=state[2], kappa_cmd_1pm=kappa))
        state = plant(kappa, state, pending)
    ref = ReferenceTrack.from_rows(rows)
    # the replay starts 0.5 m to the right of it
    state = (0.0, -0.5, 0.0, 0.0)
    pending = [0.0] * round(dead_s / dt)
    errors = []
    for _ in range(int(55.0 / dt)):
        x, y, psi, _k = state
        state = plant(ref.curvature(Pose2D(x, y, psi), 5.0, cfg.run.replay_preview_s), state, pending)
        errors.append(abs(state[1] - float(np.interp(state[0], ref.x_m, ref.y_m))))
    assert max(errors[: int(2.0 / dt)]) >= 0.4  # it did start beside the line
    assert max(errors[-int(20.0 / dt):]) < 0.03
