"""Batch throughput (DESIGN.md section 7): 2 local workers against 1 on a 40-episode batch (target
speed-up >= 1.8), and the Ray backend's overhead per episode against the episode's own run time (target
< 5 %). Closed-loop oracle episodes of generated courses. Prints one JSON object.

    .venv/bin/python benchmarks/bench_batch.py [--episodes 40] [--gates 8] [--ray-episodes 12] [--no-ray]

Walls include everything a user waits for: worker start-up (spawn, imports), course and config rebuild in
the worker, the episode, the commit to SQLite. Ray's overhead is measured on one CPU, one task at a time
after a warm-up task: (batch wall - sum of the episodes' own wall times) / episodes; ``ray.init`` is
reported apart. Run it on an otherwise idle 2-core machine: the load average and the speed-up the
machine gives two independent CPU-bound processes (``machine_two_process_ceiling``: 2.0 when idle, the
ceiling of any 2-worker pool) are reported with it, and ``episode_two_process_ceiling``: two bare episodes
in two processes against one, the ceiling on the batch's own work (the two share the caches and the memory
bus, which the pure-Python loop hardly touches): what a pool cannot beat, whatever the parent does.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from autoski.batch.backends.local import LocalBackend
from autoski.batch.episode import EpisodeOutcome, EpisodeTask
from autoski.batch.matrix import load_matrix
from autoski.batch.plan import BatchPlan, build_plan, generated_courses
from autoski.batch.runner import run_batch
from autoski.batch.store import ResultStore
from sim.course import GeneratorSpec


def _plan(name: str, start: int, stop: int, gates: int) -> BatchPlan:
    matrix = load_matrix(None, [("perception.mode", "oracle", "--perception")])
    return build_plan(name, generated_courses(start, stop, GeneratorSpec(gates=gates)), matrix)


def _spin(_arg: int = 0) -> float:
    """CPU-bound pure Python for about 1 s; its wall time."""
    t0 = time.perf_counter()
    x = 0
    for i in range(12_000_000):
        x += i
    return time.perf_counter() - t0


def machine_ceiling() -> float:
    """The speed-up this machine gives two independent CPU-bound processes over one right now (2.0 on two
    idle cores; less when other work shares them): the ceiling of any 2-worker pool."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        pool.map(_spin, [0, 0])  # start-up
        one = pool.apply(_spin)
        t0 = time.perf_counter()
        pool.map(_spin, [0, 0])
        two = time.perf_counter() - t0
    return round(2.0 * one / two, 3)


def _episode_wall(seed: int) -> float:
    """Wall time of one closed-loop oracle episode of generated course ``seed`` (8 gates), in this process."""
    from autoski.autonomy import Autonomy
    from autoski.config import Config, replace_path
    from autoski.runner import run_episode
    from sim.course import generate_course

    course = generate_course(seed, GeneratorSpec(gates=8))
    config = replace_path(Config(), "perception.mode", "oracle")
    t0 = time.perf_counter()
    run_episode(course, config, 0, Autonomy(), render=False)
    return time.perf_counter() - t0


def episode_ceiling() -> dict[str, float]:
    """The speed-up two independent processes give on the batch's own work (an episode each, no batch code
    around it) over one: what the machine allows a 2-worker pool on this load, memory and caches shared
    (``machine_ceiling``'s pure-Python loop touches almost no memory)."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        pool.map(_episode_wall, [0, 0])  # start-up: imports, first episode
        one = min(pool.apply(_episode_wall, (1,)) for _ in range(2))
        t0 = time.perf_counter()
        both = pool.map(_episode_wall, [1, 1])
        two = time.perf_counter() - t0
    return {"episode_alone_s": round(one, 3), "episode_two_at_once_s": round(statistics.fmean(both), 3),
            "speedup": round(2.0 * one / two, 3)}


def _noop_episode(task: EpisodeTask) -> EpisodeOutcome:
    return EpisodeOutcome(status="finished", metrics={"status": "finished"}, wall_time_s=1e-9)


def _run(plan: BatchPlan, db: Path, backend: Any, fn: Any = None) -> tuple[float, list[float], dict[str, int]]:
    with ResultStore(db) as store:
        t0 = time.perf_counter()
        kwargs = {"episode_fn": fn} if fn is not None else {}
        summary = run_batch(plan, store, backend, version="bench", progress=False, **kwargs)
        wall = time.perf_counter() - t0
        walls = [float(e.wall_time_s or 0.0) for e in store.episodes(plan.name)]
    return wall, walls, dict(summary.counts)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--gates", type=int, default=8)
    p.add_argument("--ray-episodes", type=int, default=12)
    p.add_argument("--no-ray", action="store_true")
    args = p.parse_args()
    out: dict[str, Any] = {"benchmark": "batch", "episodes": args.episodes, "gates": args.gates,
                           "perception": "oracle", "cpus": os.cpu_count(), "load_average_before": os.getloadavg(),
                           "machine_two_process_ceiling_before": machine_ceiling()}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        plan = _plan("bench", 0, args.episodes, args.gates)
        local: dict[str, Any] = {}
        for jobs in (1, 2):
            wall, walls, counts = _run(plan, root / f"local{jobs}.db", LocalBackend(jobs=jobs, timeout_s=600.0))
            local[f"jobs{jobs}"] = {"wall_s": round(wall, 2), "episodes_per_s": round(len(walls) / wall, 3),
                                    "episode_wall_mean_s": round(statistics.fmean(walls), 3),
                                    "episode_wall_sum_s": round(sum(walls), 2), "statuses": counts}
        out["local"] = local
        out["speedup_2_vs_1"] = round(local["jobs1"]["wall_s"] / local["jobs2"]["wall_s"], 3)
        out["speedup_target"] = 1.8
        out["machine_two_process_ceiling_between"] = machine_ceiling()
        out["episode_two_process_ceiling"] = episode_ceiling()
        one = local["jobs1"]
        out["local_overhead_per_episode_s"] = round((one["wall_s"] - one["episode_wall_sum_s"]) / args.episodes, 4)
        if not args.no_ray:
            out["ray"] = _bench_ray(root, args)
    out["load_average_after"] = os.getloadavg()
    out["machine_two_process_ceiling_after"] = machine_ceiling()
    print(json.dumps(out, indent=2))


def _bench_ray(root: Path, args: argparse.Namespace) -> dict[str, Any]:
    try:
        import ray
    except ImportError:
        return {"skipped": "ray is not installed (pip install 'autoski[ray]')"}
    from autoski.batch.backends.ray_backend import RayBackend

    t0 = time.perf_counter()
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    init_s = time.perf_counter() - t0
    try:
        warm = _plan("ray-warm", 1000, 1001, args.gates)
        warm_wall, _w, _c = _run(warm, root / "ray.db", RayBackend(jobs=1, timeout_s=600.0))
        n = args.ray_episodes
        plan = _plan("ray", 0, n, args.gates)
        wall, walls, counts = _run(plan, root / "ray.db", RayBackend(jobs=1, timeout_s=600.0))
        noop = _plan("ray-noop", 0, n, args.gates)
        noop_wall, _w2, _c2 = _run(noop, root / "ray.db", RayBackend(jobs=1, timeout_s=600.0), _noop_episode)
    finally:
        ray.shutdown()
    overhead = (wall - sum(walls)) / n
    mean = statistics.fmean(walls)
    return {"init_s": round(init_s, 2), "first_episode_wall_s": round(warm_wall, 2), "episodes": n,
            "wall_s": round(wall, 2), "episode_wall_mean_s": round(mean, 3), "statuses": counts,
            "overhead_per_episode_s": round(overhead, 4), "overhead_fraction": round(overhead / mean, 4),
            "overhead_target_fraction": 0.05, "noop_task_round_trip_ms": round(1000 * noop_wall / n, 2)}


if __name__ == "__main__":
    main()
