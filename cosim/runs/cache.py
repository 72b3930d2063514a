"""The sweep's cache: one JSON record per run in ``DIR/cache/<key>.json``.

A record is written to a temporary file and renamed (a kill never leaves half a record),
in strict JSON (a metric that is not finite is null, named under ``"non_finite"``). A
sweep that runs again computes only the runs without a record; a file that is not a
record of its run (`record_problem`) is named and the run computed again, never trusted.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

from cosim.runs.spec import METRIC_NAMES, RUN_FIELDS

__all__ = ["CACHE_DIR", "Cache", "record_problem"]

#: The cache's folder inside a sweep's output folder.
CACHE_DIR = "cache"


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


#: The physical range every per-run metric lies in, in its SI unit (m/s^2, rad/s^2, m, N,
#: m/s^1.75): RMS, peaks, VDV, MTVV and travel are magnitudes (>= 0), and a body that
#: accelerates at 1e9 m/s^2 or a tyre load of 1e9 N is no car's; a crest factor (peak over
#: RMS) is at least 1.
METRIC_RANGE = (0.0, 1e9)
CREST_MIN = 1.0 - 1e-9


def _metric_problem(name: str, value) -> Optional[str]:
    if not _is_number(value) or not math.isfinite(value):
        return f"its metric {name!r} is {value!r}, not a finite number"
    low, high = (CREST_MIN, METRIC_RANGE[1]) if "crest" in name else METRIC_RANGE
    if not low <= value < high:
        return (f"its metric {name!r} is {value!r}, outside its physical range "
                f"[{low:g}, {high:g})")
    return None


def record_problem(record, key: str, system_sha: Optional[str] = None,
                   complete: bool = False, spec: Optional[dict] = None) -> Optional[str]:
    """Why ``record`` is not the cache record of run ``key`` (None when it is one).

    A record is a JSON object with ``key`` (the run's key, also its file name), ``status``
    ("ok" or "failed"), ``params`` (an object) and ``metrics`` (an object of numbers or
    nulls); ``error`` a string or null (a string when failed), ``wall_time_s`` a number or
    null, ``worker`` a string or null where present. With ``system_sha`` its
    ``system_sha256`` must be that; with ``complete``, ``params`` must hold every run
    field and an "ok" record every metric of the table (`cosim.runs.spec.METRIC_NAMES`: the
    paper's and the ISO 2631-1 figures; a record from before the latter is computed again),
    each a finite number inside its physical range (`METRIC_RANGE`), and a positive
    ``wall_time_s``. With ``spec`` (the run's), its ``params`` must be that run
    (`cosim.runs.spec.canonical`): a record whose key matches but whose content does not
    is not trusted.
    """
    if not isinstance(record, dict):
        kind = {list: "an array", str: "a string", bool: "a boolean", type(None): "null"}.get(
            type(record), "a number")
        return f"it holds {kind}, not a record (a JSON object)"
    if record.get("key") != key:
        return f"its key is {record.get('key')!r}, not {key!r} (its file name)"
    status = record.get("status")
    if status not in ("ok", "failed"):
        return f"its status is {status!r}, not 'ok' or 'failed'"
    params, metrics = record.get("params"), record.get("metrics")
    if not isinstance(params, dict):
        return f"its params are {type(params).__name__}, not an object"
    if not isinstance(metrics, dict):
        return f"its metrics are {type(metrics).__name__}, not an object"
    bad = [k for k, v in metrics.items() if v is not None and not _is_number(v)]
    if bad:
        return f"its metric {bad[0]!r} is {metrics[bad[0]]!r}, not a number"
    error = record.get("error")
    if (error is not None and not isinstance(error, str)) or (status == "failed" and not error):
        return f"its error is {error!r}, not a message"
    if record.get("wall_time_s") is not None and not _is_number(record["wall_time_s"]):
        return f"its wall_time_s is {record['wall_time_s']!r}, not a number"
    if record.get("worker") is not None and not isinstance(record["worker"], str):
        return f"its worker is {record['worker']!r}, not a string"
    if system_sha is not None and record.get("system_sha256") != system_sha:
        return "it was computed on another system (its system_sha256 differs)"
    if complete:
        missing = [f for f in RUN_FIELDS if f not in params]
        if missing:
            return f"its params lack {', '.join(missing)}"
        missing = [m for m in METRIC_NAMES if m not in metrics]
        if status == "ok" and missing:
            return f"an 'ok' record without the metrics {', '.join(missing)}"
        if status == "ok":
            for name, value in metrics.items():
                problem = _metric_problem(name, value)
                if problem:
                    return problem
        wall = record.get("wall_time_s")
        if not _is_number(wall) or not math.isfinite(wall) or wall <= 0:
            return f"its wall_time_s is {wall!r}, not a positive number of seconds"
    if spec is not None:
        from cosim.runs.spec import canonical
        try:
            same = canonical(params) == canonical(spec)
        except Exception as exc:  # params that are no run at all
            return f"its params are not a run ({type(exc).__name__}: {exc})"
        if not same:
            theirs, ours = canonical(params), canonical(spec)
            diff = sorted(k for k in set(theirs) | set(ours) if theirs.get(k) != ours.get(k))
            return (f"its params are another run's (they differ in {', '.join(diff)}: "
                    + ", ".join(f"{k} {theirs.get(k)!r} instead of {ours.get(k)!r}"
                                for k in diff[:3]) + ")")
    return None


class Cache:
    """One JSON record per run in ``DIR/cache/<key>.json``, written atomically, in strict
    JSON (a number that is not finite is null, named with its value under
    ``"non_finite"``: `cosim.engine.results.strict_json`). A file that is not a record
    (`record_problem`) is never trusted: `read` says why, and the run is computed again."""

    def __init__(self, out_dir):
        self.dir = Path(out_dir) / CACHE_DIR
        self.dir.mkdir(parents=True, exist_ok=True)

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.json"

    def read(self, key: str, system_sha: Optional[str] = None,
             complete: bool = False, spec: Optional[dict] = None) -> tuple:
        """``(record, None)``, ``(None, None)`` when there is no record, or ``(None, why)``
        for a file that is not a record of this run (see `record_problem`)."""
        try:
            text = self.path(key).read_text()
        except FileNotFoundError:
            return None, None
        except (OSError, UnicodeDecodeError) as exc:
            return None, f"cannot be read ({exc})"
        try:
            record = json.loads(text)
        except ValueError as exc:
            return None, f"is not valid JSON ({exc})"
        problem = record_problem(record, key, system_sha, complete, spec)
        return (None, f"is not a record of this run: {problem}") if problem else (record, None)

    def get(self, key: str) -> Optional[dict]:
        """The record of run ``key``, or None (missing, or not a record: `read`)."""
        return self.read(key)[0]

    def put(self, record: dict) -> Path:
        from cosim.engine.lifecycle import write_whole
        from cosim.engine.results import strict_json
        text = json.dumps(strict_json(record), indent=1, allow_nan=False)
        return write_whole(self.path(record["key"]), text)

    def keys(self) -> set:
        return {p.stem for p in self.dir.glob("*.json")}


