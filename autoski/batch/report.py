"""The report of one batch: ``index.html`` with PNG plots (matplotlib) and the table of failures, and the
episode export to Parquet.

A summary per variant and per condition (the conditions preset each episode was skied in, ``metrics.json``'s
``conditions``). Plots: mean gate pass rate by variant and by condition (with bootstrap 95 % intervals), the
distribution of the minimum stability index by variant, the finish times by variant. Failures (not finished, a
gate missed, an obstacle hit) link to their run directories when the batch was run with ``--runs-dir``. Statuses are
counted apart (``off_course`` is not ``fell``; ``episode.counted_status``). Every file is written through
``autoski.foundation.schema.atomic_output`` (never half-written under its final name).

The Parquet export has a fixed schema: each column's Arrow type follows from its declared SQL type in the
store (``INTEGER`` int64, ``REAL`` float64, ``TEXT`` string; the column ``batch`` first), never from the
values, so that the exports of any two batches of a store read as one dataset (``pyarrow.dataset``) even
where a column holds only NULL in one of them.
"""

from __future__ import annotations

import html
import importlib
import importlib.util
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
from autoski.batch.episode import STATUSES, counted_status, is_failure, metric_number
from autoski.batch.store import BatchRecord, EpisodeRecord, ResultStore
from autoski.config import ConfigError, atomic_output, write_text_atomic
from autoski.plots import save_figure

PLOTS = ("pass_rate_by_variant.png", "stability.png", "finish_times.png", "pass_rate_by_condition.png")
PARQUET_PACKAGES = ("pyarrow",)
PARQUET_INSTALL = "pip install -e '.[parquet]'"
# the Arrow type of each declared SQL type of the store (``PRAGMA table_info``); anything else is text
_ARROW_TYPES = {"INTEGER": "int64", "REAL": "float64", "TEXT": "string"}


def _by_variant(episodes: Sequence[EpisodeRecord]) -> dict[str, list[EpisodeRecord]]:
    groups: dict[str, list[EpisodeRecord]] = defaultdict(list)
    for ep in episodes:
        groups[ep.variant_name].append(ep)
    return dict(sorted(groups.items()))


def _by_condition(episodes: Sequence[EpisodeRecord]) -> dict[str, list[EpisodeRecord]]:
    """Episodes by the conditions they were skied in (``metrics.json``'s ``conditions``: a preset, ``+`` when
    parameters of it were overridden; episodes stored before the conditions existed were clean)."""
    groups: dict[str, list[EpisodeRecord]] = defaultdict(list)
    for ep in episodes:
        groups[str(ep.metrics.get("conditions") or "clean")].append(ep)
    return dict(sorted(groups.items()))


def _labels(names: Sequence[str]) -> list[str]:
    return [n if len(n) <= 60 else n[:57] + "..." for n in names]


def _pass_rate_plot(groups: Mapping[str, list[EpisodeRecord]], out: Path, what: str = "variant") -> None:
    names = list(groups)
    means: list[float] = []
    lo: list[float] = []
    hi: list[float] = []
    rng = np.random.default_rng(0)
    for name in names:
        rates = (metric_number(ep.metrics.get("gate_pass_rate")) for ep in groups[name])
        values = [v for v in rates if v is not None]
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
    ax.set_title(f"gate pass rate by {what}")
    fig.tight_layout()
    save_figure(fig, out)


def _distribution_plot(groups: Mapping[str, list[EpisodeRecord]], key: str, xlabel: str, title: str,
                       out: Path, finished_only: bool = False) -> None:
    names = list(groups)
    data: list[list[float]] = []
    for name in names:
        eps = [ep for ep in groups[name] if ep.status == "finished"] if finished_only else groups[name]
        data.append([v for v in (metric_number(ep.metrics.get(key)) for ep in eps) if v is not None])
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
    save_figure(fig, out)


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


def _status(ep: EpisodeRecord) -> str:
    return counted_status(ep.status, ep.metrics)


SUMMARY_HEADER = ("variant", "episodes", *(s.replace("_", " ") for s in STATUSES), "other", "mean gate pass rate",
                  "gates vs reference", "max speed excess [m/s]", "min stability index", "median finish time [s]")


def _summary_rows(groups: Mapping[str, list[EpisodeRecord]]) -> list[list[str]]:
    """One row per group (variant or condition): episodes, the count of each status (``SUMMARY_HEADER``), pass
    rate, gates passed over the reference line's (summed over the episodes), the largest speed excess over the
    reference, stability, finish time."""
    rows: list[list[str]] = []
    for name, eps in groups.items():
        rates = [v for v in (metric_number(e.metrics.get("gate_pass_rate")) for e in eps) if v is not None]
        stab = [v for v in (metric_number(e.metrics.get("min_stability_index")) for e in eps) if v is not None]
        scored = [e for e in eps if metric_number(e.metrics.get("reference_gates_passed"))]
        ref_gates = sum(metric_number(e.metrics.get("reference_gates_passed")) or 0.0 for e in scored)
        vs_ref = sum(metric_number(e.metrics.get("gates_passed")) or 0.0 for e in scored) / ref_gates \
            if ref_gates else None
        excess = [v for v in (metric_number(e.metrics.get("speed_excess_mps")) for e in eps) if v is not None]
        times = [v for v in (metric_number(e.metrics.get("finish_time_s")) for e in eps if e.status == "finished")
                 if v is not None]
        statuses = [_status(e) for e in eps]
        counts = [str(statuses.count(k)) for k in STATUSES]
        other = str(sum(st not in STATUSES for st in statuses))
        rows.append([html.escape(name), str(len(eps)), *counts, other,
                     _cell(float(np.mean(rates))) if rates else "-", _cell(vs_ref) if vs_ref is not None else "-",
                     _cell(float(np.max(excess))) if excess else "-", _cell(float(np.min(stab))) if stab else "-",
                     _cell(float(np.median(times))) if times else "-"])
    return rows


def write_report(batch: BatchRecord, episodes: Sequence[EpisodeRecord], out: Path, db: Path) -> Path:
    """``out/index.html`` and the PNG plots of the batch; returns the page's path."""
    out.mkdir(parents=True, exist_ok=True)
    groups = _by_variant(episodes)
    conditions = _by_condition(episodes)
    _pass_rate_plot(groups, out / PLOTS[0])
    _pass_rate_plot(conditions, out / PLOTS[3], what="condition")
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
                          str(ep.seed), html.escape(_status(ep) + (f" ({ep.failure})" if ep.failure else "")), gates,
                          _cell(ep.metrics.get("obstacle_collisions")), _cell(reason), _link(ep.run_dir, out)])
    counts: dict[str, int] = defaultdict(int)
    for ep in episodes:
        counts[_status(ep)] += 1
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
{_table(SUMMARY_HEADER, _summary_rows(groups))}
<h2>By condition</h2>
{_table(("condition", *SUMMARY_HEADER[1:]), _summary_rows(conditions))}
<h2>Plots</h2>
<img src="{PLOTS[0]}" alt="gate pass rate by variant">
<img src="{PLOTS[3]}" alt="gate pass rate by condition">
<img src="{PLOTS[1]}" alt="stability distribution">
<img src="{PLOTS[2]}" alt="finish times">
<h2>Failures ({len(failures)})</h2>
{_table(["course", "name", "variant", "seed", "status", "gates", "collisions", "reason", "run directory"], fail_rows)
 if fail_rows else "<p>none</p>"}
</body></html>
"""
    index = out / "index.html"
    write_text_atomic(index, page)
    return index


def report_batch(store: ResultStore, name: str, out: Path) -> Path:
    batch = store.require_batch(name)
    return write_report(batch, store.episodes(name), out, store.path)


def missing_parquet_packages() -> list[str]:
    """The packages the Parquet export needs that are not installed (the ``parquet`` extra)."""
    return [p for p in PARQUET_PACKAGES if importlib.util.find_spec(p) is None]


def parquet_missing_reason(missing: Sequence[str]) -> str:
    return f"needs {', '.join(PARQUET_PACKAGES)}; not installed: {', '.join(missing)} ({PARQUET_INSTALL})"


def export_columns(column_types: Mapping[str, str]) -> list[tuple[str, str]]:
    """(column, Arrow type name) of the export: ``batch`` (string), then every store column by its SQL type."""
    return [("batch", "string"), *((n, _ARROW_TYPES.get(t, "string")) for n, t in column_types.items())]


def arrow_schema(pa: Any, column_types: Mapping[str, str]) -> Any:
    """The fixed Arrow schema of the export (``export_columns``)."""
    return pa.schema([pa.field(n, getattr(pa, kind)()) for n, kind in export_columns(column_types)])


def _column_value(value: Any, arrow_type: str, path: Path, column: str, row: Mapping[str, Any]) -> Any:
    """``value`` as the column's type (SQLite keeps what it is given: an integral REAL in an INTEGER column, a
    number in a TEXT one); a value that does not fit is a ``ConfigError`` naming the column and the episode."""
    if value is None:
        return None
    if arrow_type == "string":
        return value if isinstance(value, str) else str(value)
    if arrow_type == "int64" and isinstance(value, float) and value.is_integer():
        return int(value)
    if arrow_type == "float64" and isinstance(value, int):
        return float(value)
    if isinstance(value, (int, float)) and (arrow_type == "int64") == isinstance(value, int):
        return value
    raise ConfigError(str(path), column, f"{value!r} of episode {row.get('course_key')} / {row.get('variant_name')} "
                      f"is not of the column's type {arrow_type} (the metric changed type within the store)")


def export_parquet(store: ResultStore, name: str, path: Path) -> int:
    """Every episode of the batch (all store columns, the fixed schema of ``arrow_schema``) to a Parquet file;
    returns the row count."""
    missing = missing_parquet_packages()
    if missing:
        raise ConfigError(str(path), "--parquet", parquet_missing_reason(missing))
    pa: Any = importlib.import_module("pyarrow")
    pq: Any = importlib.import_module("pyarrow.parquet")
    column_types = store.episode_column_types()
    schema = arrow_schema(pa, column_types)
    rows = store.episode_rows(name)
    columns = [pa.array([_column_value(r.get(n), kind, store.path, n, r) for r in rows], type=getattr(pa, kind)())
               for n, kind in export_columns(column_types)]
    table = pa.Table.from_arrays(columns, schema=schema)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path, "wb") as fh:
        pq.write_table(table, fh)
    return len(rows)
