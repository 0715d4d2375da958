"""05: one closed-loop episode (autoski.episode.run_autonomy: the assembly autoski run uses).

Generates a course, skis it with the full stack (oracle perception by default: no rendering, fast) and prints
the metrics that metrics.json would hold; with an output folder, writes the run directory there.

    .venv/bin/python examples/05_episode.py [vision|oracle] [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

from autoski.config import Config, replace_path
from autoski.episode import run_autonomy
from sim.course import GeneratorSpec, generate_course


def main(mode: str = "oracle", out: Path | None = None) -> None:
    config = replace_path(Config(), "perception.mode", mode)
    course = generate_course(7, GeneratorSpec(gates=4, obstacles=1))
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    result, passages = run_autonomy(course, config, seed=0, out=out)
    m = result.metrics
    print(f"{course.name} ({mode}): {m['status']}, gates {m['gates_passed']}/{m['gates_total']}, "
          f"collisions {m['obstacle_collisions']}, max speed {m['max_speed_mps']} m/s, "
          f"least stability index {m['min_stability_index']}, {len(passages)} passage points")
    if out is not None:
        print(f"results: {out}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "oracle", Path(sys.argv[2]) if len(sys.argv) > 2 else None)
