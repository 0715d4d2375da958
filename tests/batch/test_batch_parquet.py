"""``autoski report --parquet``: a fixed schema (each column's Arrow type from the store's SQL type, never
from the data), so that the exports of two batches read as one dataset even where a column is all NULL in
one of them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from batchtools import small_plan, store_synthetic, synthetic_outcome

from autoski.batch.store import ResultStore

pa = pytest.importorskip("pyarrow", reason="pyarrow is not installed (pip install -e '.[parquet]')")
import pyarrow.dataset as ds  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402


def test_exports_of_two_batches_share_one_schema(tmp_path: Path, run_cli: Any) -> None:
    db = tmp_path / "r.db"
    with ResultStore(db) as store:
        # every episode finished: failure, error and run_dir are NULL in every row
        store_synthetic(store, small_plan("clean", (0, 2)), [synthetic_outcome("finished")] * 2)
        # none finished: finish_time_s is NULL in every row; failures and errors are set
        store_synthetic(store, small_plan("broken", (0, 3)),
                        [synthetic_outcome("error", failure="exception"), synthetic_outcome("timeout"),
                         synthetic_outcome("error", failure="worker_died")])
    files = []
    for name in ("clean", "broken"):
        target = tmp_path / f"{name}.parquet"
        code, out, err = run_cli("report", name, "--db", str(db), "--parquet", str(target))
        assert code == 0, err
        assert f"exported to {target}" in out
        files.append(target)
    schemas = [pq.read_schema(f) for f in files]
    assert schemas[0] == schemas[1]
    schema = schemas[0]
    assert pa.types.is_null(schema.field("failure").type) is False
    assert schema.field("failure").type == pa.string() and schema.field("m_finish_time_s").type == pa.float64()
    assert schema.field("course_seed").type == pa.int64() and schema.field("batch").type == pa.string()
    assert not any(pa.types.is_null(f.type) for f in schema)
    table = ds.dataset([str(f) for f in files]).to_table()
    assert table.num_rows == 5
    rows = table.to_pylist()
    assert sorted({r["batch"] for r in rows}) == ["broken", "clean"]
    assert sorted(r["failure"] or "" for r in rows) == ["", "", "", "exception", "worker_died"]
    assert all(r["m_finish_time_s"] is None for r in rows if r["batch"] == "broken")
    assert all(isinstance(r["m_gates_total"], int) for r in rows)
