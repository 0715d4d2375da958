"""The report of one batch: ``index.html`` with PNG plots (matplotlib) and the table of failures, and the
episode export to Parquet.

Plots: mean gate pass rate by variant (with bootstrap 95 % intervals), the distribution of the minimum
stability index by variant, the finish times by variant. Failures (not finished, a gate missed, an
obstacle hit) link to their run directories when the batch was run with ``--runs-dir``.
"""

from __future__ import annotations

import html
import importlib
import importlib.util
import math
import os
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from autoski.batch.compare import bootstrap_intervals
from autoski.batch.episode import is_failure
from autoski.batch.store import BatchRecord, EpisodeRecord, ResultStore
from autoski.config import ConfigError

PLOTS = ("pass_rate_by_variant.png", "stability.png", "finish_times.png")


def _num(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(float(value)) else None


def _by_variant(episodes: Sequence[EpisodeRecord]) -> dict[str, list[EpisodeRecord]]:
    groups: dict[str, list[EpisodeRecord]] = defaultdict(list)
    for ep in episodes:
        groups[ep.variant_name].append(ep)
    return dict(sorted(groups.items()))


def _labels(names: Sequence[str]) -> list[str]:
    return [n if len(n) <= 60 else n[:57] + "..." for n in names]


def _pass_rate_plot(groups: Mapping[str, list[EpisodeRecord]], out: Path) -> None:
    names = list(groups)
    means: list[float] = []
    lo: list[float] = []
    hi: list[float] = []
    rng = np.random.default_rng(0)
    for name in names:
        values = [v for v in (_num(ep.metrics.get("gate_pass_rate")) for ep in groups[name]) if v is not None]
        if not values:
            means.append(0.0)
            lo.append(0.0)
            hi.append(0.0)
            continue
        arr = np.array(values, dtype=float)[:, None]
        (a, b), = bootstrap_intervals(arr, 1000, 0.95, rng)
        m = float(arr.mean())
        means.append(m)
        lo.append(m - a)
        hi.append(b - m)
    fig, ax = plt.subplots(figsize=(9.0, 1.2 + 0.45 * len(names)))
    y = np.arange(len(names))
    ax.barh(y, means, xerr=[lo, hi], color="#3a7bd5", capsize=3)
    ax.set_yticks(y, _labels(names))
    ax.set_xlim(0.0, 1.05)
    ax.invert_yaxis()
    ax.set_xlabel("mean gate pass rate (95% bootstrap interval)")
    ax.set_title("gate pass rate by variant")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def _distribution_plot(groups: Mapping[str, list[EpisodeRecord]], key: str, xlabel: str, title: str,
                       out: Path, finished_only: bool = False) -> None:
    names = list(groups)
    data: list[list[float]] = []
    for name in names:
        eps = [ep for ep in groups[name] if ep.status == "finished"] if finished_only else groups[name]
        data.append([v for v in (_num(ep.metrics.get(key)) for ep in eps) if v is not None])
    fig, ax = plt.subplots(figsize=(9.0, 1.2 + 0.45 * len(names)))
    y = np.arange(len(names))
    filled = [(i, d) for i, d in enumerate(data) if d]
    if filled:
        boxes = [d for _, d in filled]
        positions = [float(i) for i, _ in filled]
        try:  # matplotlib >= 3.10
            ax.boxplot(boxes, positions=positions, orientation="horizontal", widths=0.5, showfliers=False)
        except TypeError:
            ax.boxplot(boxes, positions=positions, vert=False, widths=0.5, showfliers=False)
        rng = np.random.default_rng(1)
        for i, d in filled:
            ax.scatter(d, i + rng.uniform(-0.15, 0.15, len(d)), s=10, color="#d5573a", alpha=0.7, zorder=3)
    else:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center")
    ax.set_yticks(y, _labels(names))
    ax.set_ylim(len(names) - 0.5, -0.5)
    ax.set_xlabel(xlabel)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape(str(value))


def _link(run_dir: str | None, out: Path) -> str:
    if not run_dir:
        return "-"
    target = Path(run_dir)
    try:
        href = os.path.relpath(target.resolve(), out.resolve())
    except ValueError:  # another drive
        href = target.resolve().as_uri()
    href_q = html.escape(Path(href).as_posix(), quote=True)
    track = f' (<a href="{href_q}/track.png">track</a>)' if (target / "track.png").exists() else ""
    return f'<a href="{href_q}/">{html.escape(target.name)}</a>{track}'


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table>\n<tr>{head}</tr>\n{body}\n</table>"


def _summary_rows(groups: Mapping[str, list[EpisodeRecord]]) -> list[list[str]]:
    rows: list[list[str]] = []
    for name, eps in groups.items():
        rates = [v for v in (_num(e.metrics.get("gate_pass_rate")) for e in eps) if v is not None]
        stab = [v for v in (_num(e.metrics.get("min_stability_index")) for e in eps) if v is not None]
        times = [v for v in (_num(e.metrics.get("finish_time_s")) for e in eps if e.status == "finished")
                 if v is not None]
        rows.append([html.escape(name), str(len(eps)), str(sum(e.status == "finished" for e in eps)),
                     str(sum(e.status == "fell" for e in eps)), str(sum(e.status == "timeout" for e in eps)),
                     str(sum(e.status == "error" for e in eps)),
                     _cell(float(np.mean(rates))) if rates else "-", _cell(float(np.min(stab))) if stab else "-",
                     _cell(float(np.median(times))) if times else "-"])
    return rows


def write_report(batch: BatchRecord, episodes: Sequence[EpisodeRecord], out: Path, db: Path) -> Path:
    """``out/index.html`` and the PNG plots of the batch; returns the page's path."""
    out.mkdir(parents=True, exist_ok=True)
    groups = _by_variant(episodes)
    _pass_rate_plot(groups, out / PLOTS[0])
    _distribution_plot(groups, "min_stability_index", "minimum stability index of the episode",
                       "stability (minimum index per episode)", out / PLOTS[1])
    _distribution_plot(groups, "finish_time_s", "finish time [s] (finished episodes)", "finish times", out / PLOTS[2],
                       finished_only=True)
    failures = [ep for ep in episodes if ep.failure or is_failure(ep.metrics)]
    fail_rows = []
    for ep in failures:
        gates = f"{ep.metrics.get('gates_passed', '-')} / {ep.metrics.get('gates_total', '-')}"
        reason = ep.error.splitlines()[0] if ep.error else str(ep.metrics.get("end_reason") or "")
        if not reason and ep.metrics.get("gates_missed"):
            reason = f"missed gates {ep.metrics.get('gates_missed')}"
        fail_rows.append([html.escape(ep.course_key), html.escape(ep.course_name), html.escape(ep.variant_name),
                          str(ep.seed), html.escape(ep.status + (f" ({ep.failure})" if ep.failure else "")), gates,
                          _cell(ep.metrics.get("obstacle_collisions")), _cell(reason), _link(ep.run_dir, out)])
    counts: dict[str, int] = defaultdict(int)
    for ep in episodes:
        counts[ep.status] += 1
    status_text = ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none"
    versions = sorted({ep.code_version for ep in episodes}) or [batch.code_version]
    meta = [["batch", html.escape(batch.name)], ["results store", html.escape(str(db))],
            ["created / updated", html.escape(f"{batch.created_at} / {batch.updated_at}")],
            ["status", html.escape(f"{batch.status}: {len(episodes)} of {batch.episodes_planned} episodes stored "
                                   f"({status_text})")],
            ["code version", html.escape(", ".join(versions))], ["backend", html.escape(batch.backend)],
            ["courses", str(len(batch.spec.get("courses", [])))], ["variants", str(len(groups))]]
    matrix = batch.spec.get("matrix", {})
    if matrix:
        meta.append(["matrix", html.escape(str(matrix.get("source", "")))])
        meta.append(["base overrides", html.escape(", ".join(f"{k}={v}" for k, v in matrix.get("base", {}).items())
                                                   or "-")])
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>autoski batch {html.escape(batch.name)}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; color: #222; }}
table {{ border-collapse: collapse; margin: 1em 0; }}
td, th {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; font-size: 0.9em; }}
th {{ background: #f0f0f0; }}
img {{ max-width: 100%; display: block; margin: 1em 0; }}
</style></head><body>
<h1>Batch {html.escape(batch.name)}</h1>
{_table(["", ""], meta)}
<h2>By variant</h2>
{_table(["variant", "episodes", "finished", "fell", "timeout", "error", "mean gate pass rate",
         "min stability index", "median finish time [s]"], _summary_rows(groups))}
<h2>Plots</h2>
<img src="{PLOTS[0]}" alt="gate pass rate by variant">
<img src="{PLOTS[1]}" alt="stability distribution">
<img src="{PLOTS[2]}" alt="finish times">
<h2>Failures ({len(failures)})</h2>
{_table(["course", "name", "variant", "seed", "status", "gates", "collisions", "reason", "run directory"], fail_rows)
 if fail_rows else "<p>none</p>"}
</body></html>
"""
    index = out / "index.html"
    index.write_text(page, encoding="utf-8")
    return index


def report_batch(store: ResultStore, name: str, out: Path) -> Path:
    batch = store.require_batch(name)
    return write_report(batch, store.episodes(name), out, store.path)


def missing_parquet_packages() -> list[str]:
    return [p for p in ("pandas", "pyarrow") if importlib.util.find_spec(p) is None]


def export_parquet(store: ResultStore, name: str, path: Path) -> int:
    """Every episode of the batch (all store columns) to a Parquet file; returns the row count."""
    missing = missing_parquet_packages()
    if missing:
        raise ConfigError(str(path), "--parquet", f"needs pandas and pyarrow; not installed: {', '.join(missing)} "
                          "(pip install pandas pyarrow)")
    pd: Any = importlib.import_module("pandas")
    rows = store.episode_rows(name)
    frame = pd.DataFrame(rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    frame.to_parquet(path, engine="pyarrow", index=False)
    return len(rows)
