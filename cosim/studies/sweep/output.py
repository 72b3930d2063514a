"""The sweep's table: ``DIR/results.csv`` (always) and ``DIR/results.parquet`` (where
pyarrow is installed), one row per run (`table_row`): key, status, error, wall time,
worker, the run fields, the overrides and the metrics of `cosim.car.metrics.METRICS`
(`result_columns`). Both are written to a temporary file and renamed; `read_table` reads
the CSV back, numbers as numbers.
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import List, Sequence

from cosim.engine.lifecycle import replaced_whole
from cosim.runs.spec import METRIC_NAMES, RUN_FIELDS, scalar

__all__ = ["result_columns", "table_row", "write_table", "read_table"]


def result_columns(runs: Sequence[dict]) -> List[str]:
    """The columns of the table: the record's fields, the run fields, the overrides of
    ``runs`` in their order, the metrics."""
    overrides = list(dict.fromkeys(k for r in runs for k in r if k not in RUN_FIELDS))
    return (["key", "status", "error", "wall_time_s", "worker"] + list(RUN_FIELDS) + overrides
            + list(METRIC_NAMES))


def table_row(record: dict, columns: Sequence[str]) -> dict:
    """One row of the table; a metric that was not finite (null in the record, named
    under ``"non_finite"``) is ``inf`` or ``nan`` again."""
    row = {c: None for c in columns}
    row.update({k: record.get(k) for k in ("key", "status", "error", "wall_time_s", "worker")})
    for k, v in record.get("params", {}).items():
        if k in row:
            row[k] = v
    non_finite = record.get("non_finite") if isinstance(record.get("non_finite"), dict) else {}
    for k, v in record.get("metrics", {}).items():
        if k in row:
            text = non_finite.get(f"metrics.{k}") if v is None else None
            row[k] = float(text) if text in ("inf", "-inf", "nan") else v
    return row



def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return v


def write_table(rows: Sequence[dict], out_dir, columns: Sequence[str]) -> dict:
    """``results.csv`` (always) and ``results.parquet`` (where pyarrow is importable)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    csv_path = out_dir / "results.csv"
    with replaced_whole(csv_path, newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([_csv_value(r.get(c)) for c in columns])
    paths["csv"] = csv_path
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ModuleNotFoundError:
        return paths
    arrays = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and float in kinds:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else str(v) for v in values]
        arrays[c] = pa.array(values) if kinds else pa.array(values, type=pa.string())
    pq_path = out_dir / "results.parquet"
    with replaced_whole(pq_path, binary=True) as f:
        pq.write_table(pa.table(arrays), f)
    paths["parquet"] = pq_path
    return paths


def read_table(path) -> List[dict]:
    """Rows of a ``results.csv``, numbers as numbers and empty cells as None."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.append({k: (None if v == "" else (scalar(v) if k not in ("error", "key")
                                                   else v)) for k, v in r.items()})
    return rows


