"""Shared harness of the closed-loop acceptance tests (issues "Planning" and "Closed-loop autonomy").

Each course is skied in its own worker process (pybullet's client is per process): the full stack, the
stability controller with the torso controlled, perception in the given mode, on
``generate_course(seed, GeneratorSpec(obstacles=seed % 3))``.
"""

from __future__ import annotations

import multiprocessing
from dataclasses import dataclass

WORKERS = 2


@dataclass(frozen=True)
class CourseResult:
    seed: int
    status: str
    gates_passed: int
    gates_total: int
    gates_missed: tuple[int, ...]
    collisions: int
    fell: bool
    fall_reason: str
    min_stability_index: float
    error: str

    @property
    def clean(self) -> bool:
        return (self.status == "finished" and not self.gates_missed and self.collisions == 0 and not self.fell
                and not self.error)

    def cause(self) -> str:
        causes = []
        if self.error:
            causes.append(f"error: {self.error.splitlines()[0]}")
        if self.fell:
            causes.append(f"fell ({self.fall_reason})")
        if self.collisions:
            causes.append(f"{self.collisions} obstacle collision(s)")
        if self.gates_missed:
            causes.append(f"gate(s) {list(self.gates_missed)} missed")
        if self.status != "finished" and not causes:
            causes.append(f"status {self.status}")
        return "; ".join(causes)


def ski_course(args: tuple[int, str]) -> CourseResult:
    seed, mode = args
    from autoski.autonomy import Autonomy
    from autoski.config import Config, replace_path
    from autoski.runner import run_episode
    from sim.course import GeneratorSpec, generate_course

    config = replace_path(Config(), "perception.mode", mode)
    config = replace_path(config, "controller.torso", "controlled")
    course = generate_course(seed, GeneratorSpec(obstacles=seed % 3))
    result = run_episode(course, config, 0, Autonomy(), render=(mode == "vision"))
    m = result.metrics
    return CourseResult(seed=seed, status=str(m["status"]), gates_passed=int(m["gates_passed"]),
                        gates_total=int(m["gates_total"]), gates_missed=tuple(int(g) for g in m["gates_missed"]),
                        collisions=int(m["obstacle_collisions"]), fell=bool(m["fell"]),
                        fall_reason=str(m.get("fall_reason", "")),
                        min_stability_index=float(m["min_stability_index"] or float("nan")),
                        error=str(result.error or ""))


def ski_courses(seeds: list[int], mode: str) -> list[CourseResult]:
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(WORKERS) as pool:
        return pool.map(ski_course, [(s, mode) for s in seeds], chunksize=1)


def report(results: list[CourseResult], title: str) -> tuple[float, int, int]:
    passed = sum(r.gates_passed for r in results)
    total = sum(r.gates_total for r in results)
    rate = passed / total if total else 0.0
    print(f"\n{title}: {passed}/{total} gates = {100.0 * rate:.1f} %, "
          f"{sum(r.collisions for r in results)} collision(s), {sum(r.fell for r in results)} fall(s)")
    bad = [r for r in results if not r.clean]
    if bad:
        print(f"{'seed':>5} {'status':>9} {'gates':>6} {'min SI':>7}  cause")
        for r in bad:
            print(f"{r.seed:5d} {r.status:>9} {r.gates_passed:3d}/{r.gates_total:<2d} {r.min_stability_index:7.3f}  "
                  f"{r.cause()}")
    return rate, sum(r.collisions for r in results), sum(r.fell for r in results)
