"""End-to-end replay: seeded closed-loop episodes reproduce their recorded metrics exactly.

The recorded files are tests/data/replay_*.json (regenerate with tests/data/make_replay.py after an
intended change of behaviour; the diff then shows what the change did to the episode).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from replay_cases import CASES, replay_metrics

DATA = Path(__file__).resolve().parent / "data"


@pytest.mark.parametrize("name", sorted(CASES))
def test_recorded_episode_is_reproduced_exactly(name: str) -> None:
    recorded = json.loads((DATA / f"replay_{name}.json").read_text(encoding="utf-8"))
    assert replay_metrics(name) == recorded
