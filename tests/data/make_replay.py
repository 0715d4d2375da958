"""Regenerate the recorded episodes of ``tests/test_replay.py`` (run after an intended behaviour change):

    .venv/bin/python tests/data/make_replay.py

Each case is skied once as recorded and once per start perturbation (``replay_cases.PERTURBATIONS_M``); the
file keeps the outcome (compared exactly), the continuous metrics and the tolerance of each (measured from the
perturbed runs). It refuses a case whose outcome a 1e-12 m perturbation changes: that case would fail on
another CPU.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent.parent))

from replay_cases import CASES, PERTURBATIONS_M, continuous, outcome, replay_metrics, tolerances


def _run(job: tuple[str, float]) -> dict[str, object]:
    return replay_metrics(*job)


if __name__ == "__main__":
    out = Path(__file__).resolve().parent
    for name in CASES:
        with ProcessPoolExecutor(2) as pool:
            nominal, *perturbed = pool.map(_run, [(name, 0.0)] + [(name, d) for d in PERTURBATIONS_M])
        changed = [d for d, p in zip(PERTURBATIONS_M, perturbed) if outcome(p) != outcome(nominal)]
        if changed:
            raise SystemExit(f"{name}: the outcome changes with a start moved by {changed} m; choose another case")
        record = {"perturbations_m": list(PERTURBATIONS_M), "outcome": outcome(nominal),
                  "metrics": continuous(nominal), "tolerance": tolerances(nominal, perturbed)}
        path = out / f"replay_{name}.json"
        path.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n", encoding="utf-8")
        print(f"wrote {path}")
