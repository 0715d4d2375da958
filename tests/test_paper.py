"""The paper's experiment (section 4) with the full stack, gates known as in the paper's simulation (oracle
perception): the controlled torso, replaying the locked run's curvature commands, keeps a higher minimum
stability index than the locked one on the same turns (tracks within 0.5 m), and in the first two turns of the
locked run the outer ski almost loses contact (under 10 % of the load), as the paper saw."""

from __future__ import annotations

import json
from pathlib import Path

from autoski.config import Config, replace_path
from autoski.paper import run_paper
from autoski.trace import read_trace
from sim.course import load_course

COURSE = Path(__file__).resolve().parent.parent / "courses" / "paper.yaml"


def test_paper_locked_vs_controlled(tmp_path: Path) -> None:
    comp = run_paper(load_course(COURSE), replace_path(Config(), "perception.mode", "oracle"), tmp_path,
                     progress=False)
    print(json.dumps(comp, indent=1))
    assert comp["status"] == {"locked": "finished", "controlled": "finished"}
    assert comp["min_stability_index"]["controlled"] > comp["min_stability_index"]["locked"]
    assert comp["max_track_deviation_m"] <= 0.5
    assert comp["outer_ski_min_load_fraction_first_turns"]["locked"] < 0.1
    assert comp["gates_passed"]["locked"] == comp["gates_passed"]["controlled"] == comp["gates_total"]
    # speed from 2 m/s to about 5 m/s, as in the paper
    assert 4.0 <= comp["max_speed_mps"]["locked"] <= 6.0
    # the same turns: the controlled run replays the locked run's curvature commands tick by tick
    locked = read_trace(tmp_path / "locked" / "trace.csv")["kappa_cmd_1pm"]
    controlled = read_trace(tmp_path / "controlled" / "trace.csv")["kappa_cmd_1pm"]
    n = min(len(locked), len(controlled)) - 1  # the last row of a trace is the end state (no command)
    assert n > 1000 and locked[:n] == controlled[:n]
    for name in ("comparison.json", "fig9_track.png", "fig10_forces.png", "fig11_zmp.png", "locked/metrics.json",
                 "controlled/trace.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
