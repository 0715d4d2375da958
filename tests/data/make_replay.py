"""Regenerate the recorded episodes of ``tests/test_replay.py`` (run after an intended behaviour change):

    .venv/bin/python tests/data/make_replay.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from replay_cases import CASES, replay_metrics

if __name__ == "__main__":
    out = Path(__file__).resolve().parent
    for name in CASES:
        path = out / f"replay_{name}.json"
        path.write_text(json.dumps(replay_metrics(name), indent=2, sort_keys=True) + "\n", encoding="utf-8")
        print(f"wrote {path}")
