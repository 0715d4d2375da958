"""Shared harness of the closed-loop acceptance tests.

Each course is skied in its own worker process (pybullet's client is per process): the full stack, the
stability controller with the torso controlled, perception in the given mode, under the given conditions preset
(``sim.conditions.preset``, clean by default), on
``generate_course(seed, GeneratorSpec(obstacles=seed % 3))`` (the easy tier) or the medium or hard tier's course
of the seed (``autoski.course_tiers.generate``, 8 gates, ``seed % 3`` obstacles). Episodes on the medium and hard
tiers are scored against their course's reference line: a gate the reference cannot pass does not count against
the stack.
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
    reference_gates: int = 0  # gates the course's reference line passes
    missed_possible: tuple[int, ...] = ()  # the stack's misses of those
    max_speed_mps: float = 0.0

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


def ski_course(args: tuple[int, str] | tuple[int, str, str] | tuple[int, str, str, str]) -> CourseResult:
    seed, mode = args[0], args[1]
    tier = args[2] if len(args) > 2 else "easy"
    conditions = args[3] if len(args) > 3 else "clean"
    from autoski.autonomy import Autonomy
    from autoski.config import Config, replace_path
    from autoski.course_tiers import generate
    from autoski.episode import run_autonomy
    from autoski.runner import run_episode

    config = replace_path(Config(), "perception.mode", mode)
    config = replace_path(config, "controller.torso", "controlled")
    config = replace_path(config, "sim.conditions.preset", conditions)
    course = generate(seed, tier, gates=8, obstacles=seed % 3, config=Config())  # easy: generate_course's
    if tier == "easy":  # no reference scores needed (saves a reference solve per course)
        result = run_episode(course, config, 0, Autonomy(), render=(mode == "vision"))
    else:
        result, _ = run_autonomy(course, config, 0)
    m = result.metrics
    return CourseResult(seed=seed, status=str(m["status"]), gates_passed=int(m["gates_passed"]),
                        gates_total=int(m["gates_total"]), gates_missed=tuple(int(g) for g in m["gates_missed"]),
                        collisions=int(m["obstacle_collisions"]), fell=bool(m["fell"]),
                        fall_reason=str(m.get("fall_reason", "")),
                        min_stability_index=float(m["min_stability_index"] or float("nan")),
                        error=str(result.error or ""), reference_gates=int(m.get("reference_gates_passed", 0)),
                        missed_possible=tuple(int(g) for g in m.get("gates_missed_possible", ())),
                        max_speed_mps=float(m["max_speed_mps"] or 0.0))


def ski_courses(seeds: list[int], mode: str, tier: str = "easy", conditions: str = "clean") -> list[CourseResult]:
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(WORKERS) as pool:
        return pool.map(ski_course, [(s, mode, tier, conditions) for s in seeds], chunksize=1)


def reference_rate(results: list[CourseResult]) -> float:
    """Of the gates the reference lines pass, the share the stack passed."""
    ref = sum(r.reference_gates for r in results)
    return (ref - sum(len(r.missed_possible) for r in results)) / ref if ref else 0.0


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
