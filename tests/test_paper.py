"""The paper's experiment (section 4) with the full stack, vision in the loop: the controlled torso keeps a
higher minimum stability index than the locked one on the same trajectory (tracks within 0.5 m)."""

from __future__ import annotations

import json
from pathlib import Path

from autoski.config import Config
from autoski.paper import run_paper
from sim.course import load_course

COURSE = Path(__file__).resolve().parent.parent / "courses" / "paper.yaml"


def test_paper_locked_vs_controlled(tmp_path: Path) -> None:
    comp = run_paper(load_course(COURSE), Config(), tmp_path, progress=False)
    print(json.dumps(comp, indent=1))
    assert comp["status"] == {"locked": "finished", "controlled": "finished"}
    assert comp["min_stability_index"]["controlled"] > comp["min_stability_index"]["locked"]
    assert comp["max_track_deviation_m"] <= 0.5
    assert comp["gates_passed"]["locked"] == comp["gates_passed"]["controlled"] == comp["gates_total"]
    # speed from 2 m/s to about 5 m/s, as in the paper
    assert 4.0 <= comp["max_speed_mps"]["locked"] <= 6.0
    for name in ("comparison.json", "fig9_track.png", "fig10_forces.png", "fig11_zmp.png", "locked/metrics.json",
                 "controlled/trace.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
