"""Statuses counted apart wherever they are counted: ``off_course`` (left the slope) is not ``fell`` in the
progress line, the summary, the report's tables and compare (fall rate, off-course rate); an
``interrupted`` episode is no result (left out of compare, rerun on resume). Synthetic episodes."""

from __future__ import annotations

import re
from pathlib import Path

from batchfaults import fake_episode
from batchtools import small_plan, store_synthetic, synthetic_outcome

from autoski.batch.backends.local import LocalBackend
from autoski.batch.compare import compare_batches
from autoski.batch.report import SUMMARY_HEADER, report_batch
from autoski.batch.runner import _Tally, run_batch
from autoski.batch.store import ResultStore

LEFT = "left the slope"


def test_progress_line_counts_off_course_apart() -> None:
    tally = _Tally()
    for status, reason in [("finished", None), ("fell", "a ski unloaded for more than 0.3 s"),
                           ("off_course", LEFT), ("fell", LEFT),  # the last: an older store's off-course episode
                           ("timeout", None), ("interrupted", None), ("error", None)]:
        tally.add(status, "", synthetic_outcome(status, end_reason=reason).metrics)
    line = tally.postfix()
    assert "fin 1 " in line and "fell 1 " in line and "off 2 " in line and "int 1 " in line, line
    assert "timeout 1" in line and line.endswith("err 1"), line
    assert dict(tally.counts) == {"finished": 1, "fell": 1, "off_course": 2, "timeout": 1, "interrupted": 1,
                                  "error": 1}
    assert "int " not in _Tally().postfix()  # shown once there is one


def test_report_tables_count_off_course_apart(tmp_path: Path) -> None:
    plan = small_plan("mixed", (0, 6))
    outcomes = [synthetic_outcome("finished"), synthetic_outcome("fell", end_reason="base roll beyond 70 deg"),
                synthetic_outcome("off_course", end_reason=LEFT), synthetic_outcome("fell", end_reason=LEFT),
                synthetic_outcome("interrupted"), synthetic_outcome("timeout")]
    with ResultStore(tmp_path / "r.db") as store:
        store_synthetic(store, plan, outcomes)
        index = report_batch(store, "mixed", tmp_path / "report")
    page = index.read_text(encoding="utf-8")
    header = "".join(f"<th>{h}</th>" for h in SUMMARY_HEADER)
    assert header in page and "<th>off course</th>" in header and "<th>interrupted</th>" in header
    row = re.search(r"<tr><td>base</td>(.*?)</tr>", page)
    assert row is not None
    cells = re.findall(r"<td>(.*?)</td>", row.group(1))
    counts = dict(zip(SUMMARY_HEADER[1:], cells))
    assert (counts["episodes"], counts["finished"], counts["fell"], counts["off course"], counts["timeout"],
            counts["interrupted"], counts["error"]) == ("6", "1", "1", "2", "1", "1", "0")
    assert "fell 1, finished 1, interrupted 1, off_course 2, timeout 1" in page  # the batch's status line
    assert page.count("<td>off_course</td>") == 2  # the failures table


def episodes_with(store: ResultStore, name: str, statuses: list[tuple[str, str | None]]) -> None:
    plan = small_plan(name, (0, len(statuses)))
    store_synthetic(store, plan, [synthetic_outcome(s, end_reason=r) for s, r in statuses])


def test_compare_fall_rate_does_not_count_off_course(tmp_path: Path) -> None:
    n = 20
    with ResultStore(tmp_path / "r.db") as store:
        episodes_with(store, "base", [("finished", None)] * n)
        # a quarter leave the slope (half of them from an older store, where that was stored as "fell")
        episodes_with(store, "new", [("off_course", LEFT)] * 3 + [("fell", LEFT)] * 2 + [("finished", None)] * 15)
        # and a fifth of the episodes of this one were interrupted
        episodes_with(store, "stopped", [("interrupted", None)] * 4 + [("finished", None)] * 16)
        c = compare_batches(store, "base", "new")
        stopped = compare_batches(store, "base", "stopped")
    by_name = {m.spec.name: m for m in c.metrics}
    assert by_name["fall_rate"].diff_mean == 0.0 and by_name["fall_rate"].verdict == "ok"
    assert by_name["off_course_rate"].new_mean == 5 / n and by_name["off_course_rate"].spec.tracked
    assert by_name["off_course_rate"].verdict == "regressed"
    assert "off_course_rate" in [m.spec.name for m in c.regressions]
    assert stopped.interrupted == 4 and stopped.matched == n
    assert all(len(m.pairs) <= n - 4 for m in stopped.metrics)
    assert not stopped.regressed  # an interrupted episode is no result, not a failure to finish


def test_resume_reruns_interrupted_episodes(tmp_path: Path) -> None:
    plan = small_plan("resume", (0, 3))
    with ResultStore(tmp_path / "r.db") as store:
        store_synthetic(store, plan, [synthetic_outcome("finished"), synthetic_outcome("interrupted")])
        summary = run_batch(plan, store, LocalBackend(jobs=1, timeout_s=60.0), episode_fn=fake_episode,
                            version="test", progress=False)
        eps = store.episodes("resume")
    assert summary.stored_before == 2 and summary.ran == 2 and summary.stored == 3  # the interrupted one, the new
    assert "interrupted" not in {e.status for e in eps} and len(eps) == 3


def test_report_breaks_the_results_down_by_condition(tmp_path: Path) -> None:
    plan = small_plan("conditions", (0, 6))
    outcomes = []
    for k, (conditions, rate) in enumerate([("clean", 1.0), ("clean", 1.0), ("fog", 0.75), ("fog", 0.5),
                                            ("combined+", 1.0), (None, 1.0)]):
        outcome = synthetic_outcome("finished", rate=rate)
        if conditions is not None:  # the last: an episode stored before the conditions existed (clean)
            outcome.metrics["conditions"] = conditions
        outcomes.append(outcome)
        assert k < len(plan.tasks)
    with ResultStore(tmp_path / "r.db") as store:
        store_synthetic(store, plan, outcomes)
        index = report_batch(store, "conditions", tmp_path / "report")
    page = index.read_text(encoding="utf-8")
    assert "<h2>By condition</h2>" in page and (tmp_path / "report" / "pass_rate_by_condition.png").is_file()
    rows = {m.group(1): re.findall(r"<td>(.*?)</td>", m.group(2))
            for m in re.finditer(r"<tr><td>([a-z+]+)</td>(.*?)</tr>", page.split("<h2>By condition</h2>")[1])}
    assert set(rows) == {"clean", "fog", "combined+"}
    counts = {name: dict(zip(SUMMARY_HEADER[1:], cells)) for name, cells in rows.items()}
    assert counts["clean"]["episodes"] == "3" and counts["fog"]["episodes"] == "2"
    assert float(counts["fog"]["mean gate pass rate"]) == 0.625  # (0.75 + 0.5) / 2
