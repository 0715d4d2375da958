"""Instruction counts of the three hot paths (valgrind's callgrind): one oracle control tick of the default course
(all of it, and all but pybullet's own C++, the figure DESIGN.md section 7's "Python per tick" stands for), one
detector frame and one tracker update with 10 tracks; for this checkout and, with ``--baseline REV``, for a git
revision of it, in the same run. Prints one JSON object.

Wall-clock figures swing by tens of percent on a shared machine (docs/benchmarks.md); the number of instructions
a piece of code executes does not depend on the load, so a before/after ratio of counts is the measurement to
trust for a change of a few percent. Each workload runs twice under callgrind, with ``n0`` and ``n1``
iterations (the first ``n0`` of both the same); the difference over ``n1 - n0`` is the cost of one iteration,
without the imports and set-up. The pybullet part of a tick is the inclusive count of pybullet's Python entry points
(``pybullet.c:pybullet_*``). The detector's frames are recorded once (``benchmarks/bench_perception.py``'s
dataset: course seed 12, 5 gates, 3 obstacles, 8 skier-like distractors) and shared by both checkouts, so both
see the same pixels. Instructions are not time (the cache, the branch predictor and SIMD width differ), but
the same code on the same input executes the same instructions on any x86-64 CPU up to its libraries'
dispatch (numpy, OpenCV and glibc pick their kernels by CPU feature), so compare counts taken on one machine.

Usage: python benchmarks/bench_instructions.py [--baseline REV] [--only tick,detector,tracker]
Needs valgrind (``apt install valgrind``); without it, one line and exit 2. A run takes 5-10 minutes per
checkout (callgrind runs code about 50x slower); the two checkouts are measured in parallel.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
WORKLOADS = ("tick", "detector", "tracker")
# (n0, n1) iterations per workload: the n0 of the first run are the warm-up, the n1 - n0 more are counted
ITERATIONS = {"tick": (100, 400), "detector": (8, 65), "tracker": (1, 301)}
UNITS = {"tick": "per_tick", "detector": "per_frame", "tracker": "per_update"}

# run in the measured checkout (its modules first on the path); argv: workload, n, dataset dir
_WORKLOAD = r'''
import sys
from pathlib import Path
from autoski.config import Config
from perception.messages import Detections, Pose2D
workload, n, dataset = sys.argv[1], int(sys.argv[2]), sys.argv[3]
if workload == "tick":
    from bench_loop import oracle_loop
    loop = oracle_loop()
    for _ in range(n):
        loop.tick()
    loop.close()
elif workload == "detector":
    import cv2, numpy as np
    cv2.setNumThreads(1)
    from bench_perception import dataset_detector
    det, frames = dataset_detector(Config(), Path(dataset))
    frames = [(np.ascontiguousarray(img), pose, t) for img, pose, t in frames[::max(1, len(frames) // 57)]]
    for k in range(n):
        det.detect(*frames[k % len(frames)])
else:
    from bench_perception import _detection, tracker_fixture
    tracker, cam, gates, rng = tracker_fixture(Config())
    skier = Pose2D(0.0, 0.0, 0.0)
    sets = [tuple(_detection(skier, x, y, w, c, rng) for x, y, w, c in gates if k == 0 or x < 30.0)
            for k in range(302)]  # built whatever n is: only the updates differ between the two runs
    for k in range(n):
        tracker.update(Detections(0.1 * k, cam, sets[k], ()), skier)
'''


def _count(tree: Path, workload: str, n: int, dataset: Path, work: Path) -> tuple[int, int]:
    """(all instructions, those inside pybullet's entry points) of ``workload`` run ``n`` times in ``tree``."""
    out = work / f"{workload}.{n}.callgrind"
    stderr = _run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}"], tree, workload, n, dataset, work)
    total = int(re.findall(r"Collected : (\d+)", stderr)[-1])
    annotated = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)],
                               capture_output=True, text=True, check=True).stdout
    inside = sum(int(m.group(1).replace(",", "")) for m in
                 re.finditer(r"^\s*([\d,]+) \([^)]*\)\s+\S*pybullet\.c:pybullet_\w+ ", annotated, re.MULTILINE))
    out.unlink()
    return total, inside


def _env(tree: Path, work: Path) -> dict[str, str]:
    """The workload's environment: ``tree``'s modules first; one BLAS thread (callgrind counts every thread, and
    OpenBLAS's idle workers spin a varying number of times); numba's kernels cached in ``work`` and compiled for
    the generic x86-64 CPU, so that the cache written by the priming run outside valgrind is the one both counted
    runs load (valgrind shows the program another CPU than the machine's, and a kernel compiled under it, on a
    cache miss, would be counted in one run and not the other)."""
    return dict(os.environ, PYTHONPATH=f"{tree}{os.pathsep}{ROOT / 'benchmarks'}", PYTHONHASHSEED="0",
                OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
                NUMBA_CACHE_DIR=str(work / "numba-cache"), NUMBA_CPU_NAME="generic")


def _run(prefix: list[str], tree: Path, workload: str, n: int, dataset: Path, work: Path) -> str:
    """Run ``workload`` ``n`` times in ``tree`` under the command ``prefix`` (valgrind's, or none); its stderr."""
    script = work / "workload.py"
    script.write_text(_WORKLOAD)
    proc = subprocess.run([*prefix, sys.executable, str(script), workload, str(n), str(dataset)], cwd=tree,
                          env=_env(tree, work), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{workload} in {tree} failed:\n{proc.stderr[-2000:]}")
    return proc.stderr


def measure(tree: Path, workloads: Sequence[str], dataset: Path) -> dict[str, Any]:
    """Instructions per iteration of each workload in the checkout ``tree``."""
    result: dict[str, Any] = {"commit": _commit(tree)}
    with tempfile.TemporaryDirectory(prefix="bench-instructions-") as tmp:
        for workload in workloads:
            n0, n1 = ITERATIONS[workload]
            _run([], tree, workload, 0, dataset, Path(tmp))  # outside valgrind: compiles and caches numba's kernels
            a, pa = _count(tree, workload, n0, dataset, Path(tmp))
            b, pb = _count(tree, workload, n1, dataset, Path(tmp))
            unit = UNITS[workload]
            entry: dict[str, int | None] = {f"instructions_{unit}": round((b - a) / (n1 - n0)), "iterations": n1 - n0}
            if workload == "tick":  # None where pybullet's entry points are not found (a build without symbols)
                entry[f"outside_pybullet_{unit}"] = round(((b - pb) - (a - pa)) / (n1 - n0)) if pa and pb else None
            result[workload] = entry
    return result


def _commit(tree: Path) -> str:
    proc = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    dirty = subprocess.run(["git", "-C", str(tree), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True).stdout.strip()
    return proc.stdout.strip() + ("+changes" if dirty else "") if proc.returncode == 0 else "unknown"


def _fail(message: str) -> None:
    print(f"bench_instructions: {message}", file=sys.stderr)
    raise SystemExit(2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", metavar="REV", help="a git revision to measure beside this checkout")
    ap.add_argument("--only", default=",".join(WORKLOADS), help=f"comma-separated, of {', '.join(WORKLOADS)}")
    ap.add_argument("--dataset", metavar="DIR", help="a saved-frames dataset for the detector (default: record one)")
    args = ap.parse_args()
    workloads = [w for w in args.only.split(",") if w]
    unknown = [w for w in workloads if w not in WORKLOADS]
    if unknown or not workloads:
        _fail(f"--only: {', '.join(unknown) or 'empty'} not of {', '.join(WORKLOADS)}")
    for tool in ("valgrind", "callgrind_annotate"):
        if shutil.which(tool) is None:
            _fail(f"{tool} not found: install valgrind (apt install valgrind) to count instructions")
    if args.dataset and not (Path(args.dataset) / "manifest.json").is_file():
        _fail(f"--dataset {args.dataset}: no manifest.json there (a saved-frames dataset, autoski frames record)")
    with tempfile.TemporaryDirectory(prefix="bench-instructions-") as tmp:
        base_tree = None
        if args.baseline:
            base_tree = Path(tmp) / "baseline"
            added = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base_tree),
                                    args.baseline], capture_output=True, text=True)
            if added.returncode != 0:
                _fail(f"--baseline {args.baseline}: {added.stderr.strip().splitlines()[-1]}")
        try:
            dataset = Path(args.dataset) if args.dataset else Path(tmp) / "frames"
            if "detector" in workloads and not args.dataset:
                from bench_perception import _record

                _record(dataset, 12)
            trees = {"this": ROOT} | ({"baseline": base_tree} if base_tree is not None else {})
            with ThreadPoolExecutor(max_workers=len(trees)) as pool:
                futures = {name: pool.submit(measure, tree, workloads, dataset) for name, tree in trees.items()}
                result: dict[str, Any] = {name: f.result() for name, f in futures.items()}
        finally:
            if base_tree is not None:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base_tree)],
                               capture_output=True)
    if "baseline" in result:
        ratios: dict[str, float] = {}
        for workload in workloads:
            for key, value in result["this"][workload].items():
                before = result["baseline"][workload].get(key)
                if key.startswith(("instructions_", "outside_")) and value and before:
                    ratios[f"{workload}.{key}"] = round(before / value, 3)
        result["baseline_over_this"] = ratios
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
