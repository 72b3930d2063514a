"""``mr-cosim sweep``: many co-simulations on dask.distributed, from a laptop to a cluster.

A *run* is fully defined by a small dict of parameters (a *run spec*)::

    {"scenario": "combined", "seed": 3, "road_class": "D", "speed_kmh": 40.0,
     "duration": 20.0, "step": 0.001, "road_mode": "delayed", "algorithm": "gauss-seidel",
     "controller.alpha": 0.6, "damper.c_0": 900.0}

The run-level fields (`RUN_FIELDS`) are always present (`DEFAULTS` fills them); every
other entry is a parameter override on top of the scenario's parameter set, by
``component.variable`` or by one of the convenience names (`ALIASES`):

=================  ==========================================================================
name               sets
=================  ==========================================================================
``alpha``          ``controller.alpha`` (the mixing factor of rule (3))
``strategy``       ``controller.strategy``; a name (``skyhook``) or the integer (1)
``i_max``          ``controller.i_max`` **and** ``damper_FL..RR.i_max``: the largest current
                   the controller commands and the clamp of the dampers move together (with
                   only the controller's, a command above the dampers' 1 A is clamped away);
                   ``controller.i_max`` alone sets only the controller
``damper.X``       ``damper_FL.X``, ``damper_FR.X``, ``damper_RL.X``, ``damper_RR.X``
=================  ==========================================================================

A sweep is a list of run specs: the cartesian product of the swept values (`expand`,
grid) or N random draws of the parameters given as ranges crossed with the ones given as
lists (random). Each run has a stable key (`run_key`: the SHA-256 of its canonical JSON,
aliases expanded, together with the SHA-256 of the SSP archive, so new FMUs are new runs);
its record goes to ``DIR/cache/<key>.json`` (written to a temporary file and renamed, so
a kill never leaves half a record; strict JSON, a metric that is not finite written as
null and named under ``"non_finite"``), and a sweep that is run again computes only the
runs without a record. A cache file that is not a record of its run (`record_problem`) is
named and the run computed again, never trusted. A run that fails (the FMU refuses a
value, an invalid parameter) is recorded with its error and the sweep goes on.

Execution: dask.distributed, a `distributed.LocalCluster` of one single-threaded worker
process per core by default (pythonfmu FMUs embed the host's interpreter, so processes,
not threads), or an existing cluster (``scheduler="tcp://host:8786"``). The SSP archive's
bytes are scattered to the workers once; each worker writes them to its own local folder
on first use, generates the road from the seed and returns only the metrics. Workers
need only this package installed, no shared file system.

Results: ``DIR/results.csv`` (and ``DIR/results.parquet`` where pyarrow is installed),
one row per run: key, status, error, wall time, worker, the parameters and the metrics of
`cosim.metrics.METRICS`; the plots of `cosim.sweep_plots`; and, when ``controller.alpha``
is swept over at least three values, ``DIR/alpha_report.md`` (`alpha_study`).

Python API::

    from cosim.sweep import expand, run_sweep, alpha_study, throughput
    runs = expand({"scenario": ["passive", "combined"], "seed": [1, 2, 3, 4],
                   "duration": 20.0})
    result = run_sweep(runs, "fmus/FullVehicle.ssp", "results/sweep", workers=2)
    result.rows[0]["body_acc_rms"], result.paths["csv"]
"""
from __future__ import annotations

import contextlib
import csv
import hashlib
import itertools
import json
import logging
import math
import os
import shutil
import sys
import tempfile
import time as _time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from cosim.lifecycle import Interrupted, check_signals, deferred_signals, pending_signal
from cosim.metrics import METRICS

__all__ = [
    "RUN_FIELDS", "DEFAULTS", "ALIASES", "CORNERS", "Dimension", "parse_values",
    "parse_seeds", "load_config", "expand", "normalise_spec", "fmu_parameters",
    "canonical", "run_key", "Cache", "run_one", "SweepResult", "run_sweep", "open_client",
    "result_columns", "write_table", "read_table", "alpha_study", "write_alpha_report",
    "throughput", "add_parser", "ALPHA_STUDY",
]

CORNERS = ("FL", "FR", "RL", "RR")
#: The run-level fields of every run spec, in the order of the results table.
RUN_FIELDS = ("scenario", "seed", "road_class", "speed_kmh", "duration", "step", "road_mode",
              "algorithm")
#: Their values when a sweep does not give them: the paper's experiment.
DEFAULTS = {"scenario": "combined", "seed": 1, "road_class": "D", "speed_kmh": 40.0,
            "duration": 20.0, "step": 0.001, "road_mode": "delayed",
            "algorithm": "gauss-seidel"}
#: Convenience names -> the ``component.variable`` parameters they set.
ALIASES = {
    "alpha": ("controller.alpha",),
    "strategy": ("controller.strategy",),
    "i_max": ("controller.i_max",) + tuple(f"damper_{c}.i_max" for c in CORNERS),
}
#: Aliases that are only a different name for one parameter: the spec uses the long name.
_RENAME = {"alpha": "controller.alpha", "strategy": "controller.strategy"}
_METRIC_NAMES = tuple(m.name for m in METRICS)
#: The alpha study of ``mr-cosim sweep --alpha-study``: alpha 0.05 .. 0.95 in 0.05 steps,
#: 8 seeds, the combined controller.
ALPHA_STUDY = {"scenario": ["combined"], "controller.alpha": "0.05:0.95:19", "seeds": 8}
CACHE_DIR = "cache"
TEMP_PREFIX = "mrsc_sweep_"

log = logging.getLogger(__name__)


# ============================================================================ values


@dataclass(frozen=True)
class Dimension:
    """One swept name: a list of values, or a range ``[low, high]`` (random sampling)."""

    name: str
    values: tuple = ()
    low: Optional[float] = None
    high: Optional[float] = None

    @property
    def is_range(self) -> bool:
        return self.low is not None


def _round(x: float) -> float:
    """12 significant digits: 0.35000000000000003 -> 0.35 (stable keys, clean tables)."""
    return float(f"{x:.12g}")


def _scalar(text: str):
    """'true' -> True, '3' -> 3, '0.5' -> 0.5, anything else stays a string."""
    t = text.strip()
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        return t


def _linspace(name: str, start, stop, num) -> tuple:
    if isinstance(num, float) and num.is_integer():
        num = int(num)
    if not isinstance(num, int) or isinstance(num, bool) or num < 1:
        raise ValueError(f"{name}: the number of points of start:stop:num must be an integer "
                         f">= 1 but was {num!r}")
    for v in (start, stop):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{name}: start:stop:num needs numbers but got {v!r}")
    return tuple(_round(float(v)) for v in np.linspace(float(start), float(stop), num))


def parse_values(name: str, text) -> Dimension:
    """The values of one swept name, from the command line or a TOML string.

    ``"0.05:0.95:19"`` 19 points from 0.05 to 0.95 (both included); ``"0.25,0.5,0.75"`` a
    list; ``"0.05:0.95"`` a range, drawn uniformly by a random sweep (``--sample``);
    ``"combined"`` one value. Numbers, ``true``/``false`` and strings are recognised.
    """
    if not isinstance(text, str):
        return _dimension_from_value(name, text)
    text = text.strip()
    if not text:
        raise ValueError(f"{name}: no value given")
    if ":" in text and "," not in text:
        parts = [_scalar(p) for p in text.split(":")]
        if not all(isinstance(p, (int, float)) and not isinstance(p, bool) for p in parts) \
                or len(parts) not in (2, 3):
            raise ValueError(f"{name}: {text!r} is neither start:stop:num nor low:high (numbers)")
        if len(parts) == 3:
            return Dimension(name, _linspace(name, *parts))
        low, high = (float(p) for p in parts)
        if not high >= low:
            raise ValueError(f"{name}: range {text!r} needs low <= high")
        return Dimension(name, low=low, high=high)
    values = tuple(_scalar(p) for p in text.split(",") if p.strip())
    if not values:
        raise ValueError(f"{name}: no value given in {text!r}")
    return Dimension(name, values)


def _dimension_from_value(name: str, value) -> Dimension:
    """A TOML value: a scalar, a list, or a table {start, stop, num} / {low, high}."""
    if isinstance(value, dict):
        keys = set(value)
        if keys == {"start", "stop", "num"}:
            return Dimension(name, _linspace(name, value["start"], value["stop"], value["num"]))
        if keys == {"low", "high"}:
            low, high = float(value["low"]), float(value["high"])
            if not high >= low:
                raise ValueError(f"{name}: range needs low <= high but was {value}")
            return Dimension(name, low=low, high=high)
        raise ValueError(f"{name}: a table must be {{start, stop, num}} (a grid axis) or "
                         f"{{low, high}} (a range for random sampling) but had {sorted(keys)}")
    if isinstance(value, (list, tuple)):
        if not value:
            raise ValueError(f"{name}: an empty list")
        return Dimension(name, tuple(value))
    if isinstance(value, str):
        return parse_values(name, value)
    return Dimension(name, (value,))


def parse_seeds(value) -> tuple:
    """Seeds: ``8`` -> 1..8; ``"3:10"`` -> 3..10; ``"1,4,7"`` or ``[1, 4, 7]`` -> those."""
    if isinstance(value, str):
        text = value.strip()
        if ":" in text:
            a, _, b = text.partition(":")
            lo, hi = int(a), int(b)
            if hi < lo:
                raise ValueError(f"seeds {text!r}: the end must not be below the start")
            return tuple(range(lo, hi + 1))
        if "," in text:
            return tuple(int(p) for p in text.split(",") if p.strip())
        value = int(text)
    if isinstance(value, (list, tuple)):
        return tuple(int(v) for v in value)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"seeds must be a count >= 1, a:b or a list but was {value!r}")
    return tuple(range(1, value + 1))


# ============================================================================ config


def _toml_load(path: Path) -> dict:
    try:
        import tomllib  # Python >= 3.11
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise ValueError(f"{path}: reading TOML on Python < 3.11 needs tomli "
                             "(pip install tomli)") from None
    with open(path, "rb") as f:
        return tomllib.load(f)


_SETTINGS = ("samples", "sample_seed", "seeds", "metric")


def _flatten(table: dict, prefix: str = "") -> dict:
    """TOML dotted keys make nested tables: {"controller": {"alpha": v}} -> {"controller.alpha": v};
    a table {start, stop, num} or {low, high} is a value, not a level."""
    out = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and not (set(value) <= {"start", "stop", "num", "low",
                                                           "high"} and value):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def load_config(path) -> dict:
    """A sweep from a TOML file: ``{"dimensions": {name: Dimension}, "samples": ..,
    "sample_seed": .., "seeds": .., "metric": ..}``.

    Top-level keys ``samples``, ``sample_seed``, ``seeds`` and ``metric`` are settings;
    every other key (dotted keys such as ``controller.alpha`` or a ``[controller]`` table
    included) is a swept name, whose value is a scalar, a list, a table ``{start, stop,
    num}`` (a grid axis), a table ``{low, high}`` (a range for a random sweep) or a string
    in the command-line syntax (``"0.05:0.95:19"``). An optional ``[sweep]`` table is read
    the same way.
    """
    path = Path(path)
    data = _toml_load(path)
    if isinstance(data.get("sweep"), dict):
        data = {**{k: v for k, v in data.items() if k != "sweep"}, **data["sweep"]}
    out = {"dimensions": {}}
    for key in _SETTINGS:
        if key in data:
            out[key] = data.pop(key)
    for name, value in _flatten(data).items():
        out["dimensions"][name] = _dimension_from_value(name, value)
    return out


# ============================================================================ specs


def _known_name(name: str) -> str:
    if name in RUN_FIELDS or name in ALIASES or "." in name:
        return name
    known = ", ".join(RUN_FIELDS + tuple(ALIASES))
    raise ValueError(f"unknown sweep name {name!r}: use one of {known}, damper.<variable> or "
                     f"<component>.<variable>")


def _canon_number(value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return value
    if isinstance(value, (np.integer, np.floating)):
        value = value.item()
    if isinstance(value, float):
        if not math.isfinite(value):
            return value
        if value.is_integer() and abs(value) < 2 ** 53:
            return int(value)
        return _round(value)
    return value


def normalise_spec(spec: dict) -> dict:
    """A run spec with every run field (defaults filled in), convenience names renamed
    (``alpha`` -> ``controller.alpha``), strategy names turned into their integer and the
    run fields' types fixed. Raises ValueError for an unknown name or a bad value."""
    from cosim.ssp import STRATEGIES
    out = dict(DEFAULTS)
    extra = {}
    for name, value in spec.items():
        name = _RENAME.get(_known_name(name), name)
        if isinstance(value, (np.integer, np.floating)):
            value = value.item()
        if name in RUN_FIELDS:
            out[name] = value
        else:
            extra[name] = value
    if "controller.strategy" in extra and isinstance(extra["controller.strategy"], str):
        s = extra["controller.strategy"]
        if s not in STRATEGIES:
            raise ValueError(f"strategy {s!r}: use one of {', '.join(STRATEGIES)} or 0..4")
        extra["controller.strategy"] = STRATEGIES[s]
    try:
        seed = out["seed"]
        if isinstance(seed, float) and seed.is_integer():
            seed = int(seed)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0 but was {seed!r}")
        out["seed"] = seed
        for key in ("speed_kmh", "duration", "step"):
            v = out[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 \
                    or not math.isfinite(v):
                raise ValueError(f"{key} must be a number > 0 but was {v!r}")
            out[key] = _round(float(v))
        out["road_class"] = str(out["road_class"]).upper()
        for key in ("scenario", "road_mode", "algorithm"):
            out[key] = str(out[key])
    except (TypeError, ValueError) as exc:
        raise ValueError(str(exc)) from None
    out.update(extra)
    return out


def fmu_parameters(spec: dict) -> dict:
    """The overrides of a (normalised) run spec as ``{"component.variable": value}``, the
    convenience names expanded (``i_max``, ``damper.X``)."""
    out = {}
    for name, value in spec.items():
        if name in RUN_FIELDS:
            continue
        name = _RENAME.get(name, name)
        if name in ALIASES:
            targets = ALIASES[name]
        elif name.startswith("damper."):
            targets = tuple(f"damper_{c}.{name[len('damper.'):]}" for c in CORNERS)
        else:
            targets = (name,)
        for t in targets:
            out[t] = value
    return out


def canonical(spec: dict) -> dict:
    """What identifies a run: its run fields and its expanded overrides, numbers in one
    form (20.0 and 20 alike, 0.35000000000000003 as 0.35)."""
    spec = normalise_spec(spec)
    out = {f: _canon_number(spec[f]) for f in RUN_FIELDS}
    out["parameters"] = {k: _canon_number(v) for k, v in sorted(fmu_parameters(spec).items())}
    return out


def run_key(spec: dict, system_sha: str = "") -> str:
    """Stable key of a run: SHA-256 (32 hex digits) of its canonical JSON and the system's
    SHA-256. Equal runs on equal FMUs share a key; anything else does not."""
    text = json.dumps({"run": canonical(spec), "system": system_sha}, sort_keys=True,
                      separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:32]


def expand(dimensions, samples: Optional[int] = None, sample_seed: int = 0) -> List[dict]:
    """The run specs of a sweep.

    Parameters
    ----------
    dimensions : mapping
        name -> `Dimension`, a list of values, a scalar, or a string in the command-line
        syntax (`parse_values`); ``seeds`` (count, a:b or list; `parse_seeds`) is accepted
        as a name for ``seed``.
    samples : int or None
        None: a grid, the cartesian product of every list (a range is an error).
        N: a random sweep: N points drawn uniformly in the ranges (``seed`` ranges give
        integers), crossed with every list; ``sample_seed`` seeds the draws.

    Returns
    -------
    list of normalised run specs, in a stable order, each run once.
    """
    dims: Dict[str, Dimension] = {}
    for name, value in dict(dimensions).items():
        if name == "seeds":
            dims["seed"] = Dimension("seed", parse_seeds(value))
            continue
        name = _RENAME.get(_known_name(name), name)
        dim = value if isinstance(value, Dimension) else (
            parse_values(name, value) if isinstance(value, str) else _dimension_from_value(name, value))
        dims[name] = Dimension(name, dim.values, dim.low, dim.high)
    lists = [d for d in dims.values() if not d.is_range]
    ranges = [d for d in dims.values() if d.is_range]
    if samples is None:
        if ranges:
            raise ValueError(f"{ranges[0].name}: a range low:high needs a random sweep "
                             "(--sample N); for a grid give start:stop:num or a list")
        points = [{}]
    else:
        if not isinstance(samples, int) or samples < 1:
            raise ValueError(f"samples must be an integer >= 1 but was {samples!r}")
        if not ranges:
            raise ValueError("a random sweep (--sample N) needs at least one range low:high")
        rng = np.random.default_rng(sample_seed)
        points = []
        for _ in range(samples):
            p = {}
            for d in ranges:
                if d.name == "seed":
                    p[d.name] = int(rng.integers(int(d.low), int(d.high) + 1))
                else:
                    p[d.name] = _round(float(rng.uniform(d.low, d.high)))
            points.append(p)
    names = [d.name for d in lists]
    runs, seen = [], set()
    for point in points:
        for combo in itertools.product(*(d.values for d in lists)):
            spec = normalise_spec({**dict(zip(names, combo)), **point})
            ident = json.dumps(canonical(spec), sort_keys=True)
            if ident not in seen:
                seen.add(ident)
                runs.append(spec)
    return runs


def swept_names(runs: Sequence[dict]) -> List[str]:
    """The names whose value differs between the runs, in the runs' order."""
    names = list(dict.fromkeys(k for r in runs for k in r))
    out = []
    for n in names:
        vals = {json.dumps(_canon_number(r.get(n)), default=str) for r in runs}
        if len(vals) > 1:
            out.append(n)
    return out


def validate(runs: Sequence[dict], system) -> None:
    """Check names and scenarios against the system before anything is submitted: every
    override a parameter of its component, every scenario a parameter set. Values are the
    FMUs' business (a refused value is a failed run, recorded)."""
    import difflib

    from fmpy import read_model_description

    from cosim.system import open_system
    problems = []
    with open_system(system) as sysd:
        comps = {c.name: c for c in sysd.components}
        variables = {name: {v.name: v for v in read_model_description(str(c.fmu)).modelVariables}
                     for name, c in comps.items()}
        scenarios = set(sysd.parameter_sets)
    seen = set()
    for spec in runs:
        if spec["scenario"] not in scenarios and ("scenario", spec["scenario"]) not in seen:
            seen.add(("scenario", spec["scenario"]))
            problems.append(f"scenario {spec['scenario']!r} is not a parameter set of the "
                            f"system (known: {', '.join(sorted(scenarios))})")
        for name in fmu_parameters(spec):
            if name in seen:
                continue
            seen.add(name)
            element, _, variable = name.partition(".")
            if element not in comps:
                problems.append(f"{name}: no component {element!r} (components: "
                                f"{', '.join(comps)})")
                continue
            var = variables[element].get(variable)
            if var is None or var.causality != "parameter":
                params = [v for v, x in variables[element].items() if x.causality == "parameter"]
                close = difflib.get_close_matches(variable, params, 1)
                hint = f"; did you mean {element}.{close[0]}?" if close else ""
                problems.append(f"{name}: {element} has no parameter {variable!r}{hint}")
    if problems:
        raise ValueError("the sweep does not fit the system:\n  " + "\n  ".join(problems))


# ============================================================================ the cache


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def record_problem(record, key: str, system_sha: Optional[str] = None,
                   complete: bool = False) -> Optional[str]:
    """Why ``record`` is not the cache record of run ``key`` (None when it is one).

    A record is a JSON object with ``key`` (the run's key, also its file name), ``status``
    ("ok" or "failed"), ``params`` (an object) and ``metrics`` (an object of numbers or
    nulls); ``error`` a string or null (a string when failed), ``wall_time_s`` a number or
    null, ``worker`` a string or null where present. With ``system_sha`` its
    ``system_sha256`` must be that; with ``complete``, ``params`` must hold every run
    field and an "ok" record every metric of the table (`cosim.metrics.METRICS`).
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
        missing = [m for m in _METRIC_NAMES if m not in metrics]
        if status == "ok" and missing:
            return f"an 'ok' record without the metrics {', '.join(missing)}"
    return None


class Cache:
    """One JSON record per run in ``DIR/cache/<key>.json``, written atomically, in strict
    JSON (a number that is not finite is null, named with its value under
    ``"non_finite"``: `cosim.master.strict_json`). A file that is not a record
    (`record_problem`) is never trusted: `read` says why, and the run is computed again."""

    def __init__(self, out_dir):
        self.dir = Path(out_dir) / CACHE_DIR
        self.dir.mkdir(parents=True, exist_ok=True)

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.json"

    def read(self, key: str, system_sha: Optional[str] = None,
             complete: bool = False) -> tuple:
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
        problem = record_problem(record, key, system_sha, complete)
        return (None, f"is not a record of this run: {problem}") if problem else (record, None)

    def get(self, key: str) -> Optional[dict]:
        """The record of run ``key``, or None (missing, or not a record: `read`)."""
        return self.read(key)[0]

    def put(self, record: dict) -> Path:
        from cosim.master import strict_json
        path = self.path(record["key"])
        text = json.dumps(strict_json(record), indent=1, allow_nan=False)
        fd, tmp = tempfile.mkstemp(prefix=f".{record['key']}.", suffix=".tmp", dir=self.dir)
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        return path

    def keys(self) -> set:
        return {p.stem for p in self.dir.glob("*.json")}


# ============================================================================ one run


def run_one(spec: dict, system) -> dict:
    """Run one spec in this process and return its record (never raises for a failed run)."""
    from cosim.car import run
    from cosim.road import generate_road

    spec = normalise_spec(spec)
    started = _time.perf_counter()
    record = {"params": spec, "status": "ok", "error": None, "metrics": {}}
    try:
        road = generate_road(spec["road_class"], spec["speed_kmh"],
                             duration=spec["duration"] + spec["step"], dt=spec["step"],
                             seed=spec["seed"], mode=spec["road_mode"])
        result = run(system, scenario=spec["scenario"], road=road, duration=spec["duration"],
                     step=spec["step"], algorithm=spec["algorithm"], record=(),
                     parameters=fmu_parameters(spec), progress=False)
        record["metrics"] = {k: float(v) for k, v in result.metrics.items()}
    except Exception as exc:  # a failed run is a result, recorded with its error
        record["status"] = "failed"
        record["error"] = f"{type(exc).__name__}: {exc}"
        partial = getattr(getattr(exc, "result", None), "metrics", None)
        if partial:
            record["partial_metrics"] = {k: float(v) for k, v in partial.items()}
    record["wall_time_s"] = _time.perf_counter() - started
    return record


_LOCAL_SYSTEMS: Dict[str, Path] = {}


def _local_system(data: bytes, sha: str) -> Path:
    """The SSP archive as a file in this worker's local folder, written on first use."""
    path = _LOCAL_SYSTEMS.get(sha)
    if path is not None and path.is_file():
        return path
    try:
        from distributed import get_worker
        base = Path(get_worker().local_directory)
    except (ImportError, ValueError):  # not on a dask worker: a folder of this process
        base = Path(tempfile.gettempdir())
    folder = base / f"{TEMP_PREFIX}systems"
    if base == Path(tempfile.gettempdir()):
        folder = base / f"{TEMP_PREFIX}{os.getpid()}_systems"  # lifecycle: stale-able
        if not folder.exists():
            import atexit
            atexit.register(shutil.rmtree, folder, True)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{sha[:16]}.ssp"
    if not path.is_file():
        if hashlib.sha256(data).hexdigest() != sha:
            raise ValueError("the system archive sent to the worker does not match its hash")
        fd, tmp = tempfile.mkstemp(prefix=".ssp.", dir=folder)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    _LOCAL_SYSTEMS[sha] = path
    return path


class _Capture(logging.Handler):
    """The master's log messages of one run, kept for its record instead of the worker's
    stderr (which would break the progress bar; the error is in the record anyway)."""

    def __init__(self, keep: int = 5):
        super().__init__(logging.WARNING)
        self.messages, self.count, self.keep = [], 0, keep

    def emit(self, rec):
        self.count += 1
        if len(self.messages) < self.keep:
            self.messages.append(f"{rec.levelname}: {rec.getMessage()}")


@contextlib.contextmanager
def _captured_log():
    logger = logging.getLogger("cosim")
    handler = _Capture()
    saved = logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        logger.propagate = saved


def _task(spec: dict, data: bytes, sha: str) -> dict:
    """What a worker runs: the system from the scattered bytes, the run, the record."""
    with _captured_log() as captured:
        record = run_one(spec, _local_system(data, sha))
    if captured.count:
        record["log"] = {"messages": captured.messages, "count": captured.count}
    try:
        from distributed import get_worker
        record["worker"] = get_worker().address
    except (ImportError, ValueError):
        record["worker"] = "local"
    return record


# ============================================================================ the cluster


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def max_workers() -> int:
    """The largest local cluster: 4 worker processes per core, at least 32."""
    return max(32, 4 * default_workers())


def check_workers(workers) -> Optional[int]:
    """``workers`` as an int (None stays None: one per core); ``ValueError`` naming the
    allowed range and the value for anything else (0, -1, 2.5, True, 10 000)."""
    if workers is None:
        return None
    if isinstance(workers, np.integer):
        workers = int(workers)
    if isinstance(workers, bool) or not isinstance(workers, int) \
            or not 1 <= workers <= max_workers():
        raise ValueError(f"workers (--workers) must be a whole number from 1 to "
                         f"{max_workers()} (one process each; this machine has "
                         f"{default_workers()} cores) but was {workers!r}")
    return workers


@contextlib.contextmanager
def _workers_spared_sigint():
    """While the worker processes start: SIGINT blocked in this thread. The threads that
    start the workers are made meanwhile and inherit the signal mask, and so do the worker
    processes, which then ignore SIGINT for good (`dask_setup`): a Ctrl-C at the terminal
    (sent to the whole process group) interrupts only the sweep's own process, which cancels
    the runs and closes the cluster in order. A SIGINT that comes meanwhile stays pending
    and is delivered when the block ends (ignoring it instead, SIG_IGN, would lose it).
    multiprocessing's resource tracker unblocks SIGINT when it starts, so it is started
    first."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread() \
            or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    with contextlib.suppress(Exception):
        from multiprocessing import resource_tracker
        resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def dask_setup(worker=None) -> None:
    """Worker preload of the local cluster (``preload=["cosim.sweep"]``): the worker
    process ignores SIGINT (see `_workers_spared_sigint`); SIGTERM still ends it."""
    import signal
    with contextlib.suppress(ValueError, AttributeError):  # not the main thread; not POSIX
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


@contextlib.contextmanager
def open_client(workers: Optional[int] = None, scheduler: Optional[str] = None):
    """A dask client: on an existing cluster (``scheduler`` address), else on a new
    `LocalCluster` of ``workers`` single-threaded processes (default: one per core) on
    the loopback address, its HTTP server on a free port, everything the workers write (their local folders, the runs' temporary
    folders) in one temporary folder that is removed when the block ends, also after an
    error or a KeyboardInterrupt."""
    from distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, set_as_default=False)
        try:
            yield client
        finally:
            client.close()
        return
    n = default_workers() if workers is None else check_workers(workers)
    import dask
    from cosim.lifecycle import make_temporary_directory
    tmp = str(make_temporary_directory("sweep"))
    cluster = client = None
    config = dask.config.set({"temporary-directory": tmp})  # the scheduler's scratch space
    try:
        with _workers_spared_sigint():  # Ctrl-C reaches only this process
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                   local_directory=tmp, preload=["cosim.sweep"],
                                   env={"TMPDIR": tmp}, silence_logs=logging.ERROR)
        client = Client(cluster, set_as_default=False)
        yield client
    finally:
        with contextlib.suppress(Exception):
            if client is not None:
                client.close()
        with contextlib.suppress(Exception):
            if cluster is not None:
                cluster.close()
        config.__exit__(None, None, None)
        shutil.rmtree(tmp, ignore_errors=True)


# ============================================================================ the sweep


@dataclass
class SweepResult:
    out_dir: Path
    rows: List[dict]  # one per run, in the sweep's order (the columns of results.csv)
    n_runs: int
    n_cached: int  # runs that had a record already
    n_submitted: int  # runs sent to the workers
    n_failed: int
    elapsed_s: float
    interrupted: bool = False
    paths: dict = field(default_factory=dict)
    columns: List[str] = field(default_factory=list)
    #: cache files that were not records of their run ("<path>: why"), computed again
    bad_records: List[str] = field(default_factory=list)


def result_columns(runs: Sequence[dict]) -> List[str]:
    overrides = list(dict.fromkeys(k for r in runs for k in r if k not in RUN_FIELDS))
    return (["key", "status", "error", "wall_time_s", "worker"] + list(RUN_FIELDS) + overrides
            + list(_METRIC_NAMES))


def _row(record: dict, columns: Sequence[str]) -> dict:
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


def _progress_bar(total: int, initial: int, enabled: Optional[bool]):
    if enabled is None:
        enabled = sys.stderr.isatty()
    try:
        from tqdm import tqdm
    except ModuleNotFoundError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, initial=initial, unit="run", desc="sweep", disable=not enabled,
                dynamic_ncols=True, file=sys.stderr)


def run_sweep(runs: Sequence[dict], system, out_dir, workers: Optional[int] = None,
              scheduler: Optional[str] = None, client=None, retry_failed: bool = False,
              progress: Optional[bool] = None, plots: bool = True, command: str = "",
              metric: str = "body_acc_rms", check: bool = True) -> SweepResult:
    """Run the specs that have no record in ``out_dir/cache`` on dask and write the table.

    Parameters
    ----------
    runs : sequence of run specs (`expand`)
    system : path of the SSP archive; its bytes go to the workers
    out_dir : folder of ``cache/``, ``results.csv``, ``results.parquet``, the plots
    workers : size of the local cluster (default: one per core); ignored with
        ``scheduler`` or ``client``
    scheduler : address of an existing dask scheduler
    client : an existing `distributed.Client` (not closed here)
    retry_failed : compute again the runs whose record says they failed
    progress : progress bar over runs; None: on an interactive terminal
    plots : write the summary plots (and the alpha report when alpha is swept)
    metric : the metric of the alpha report

    SIGINT and SIGTERM (`cosim.lifecycle.deferred_signals`: noted, then looked at between
    completions, every 50 ms) and a KeyboardInterrupt stop the sweep: the pending runs are
    cancelled, the cluster is closed (its workers ended, its temporary folder removed),
    the table is written for the runs done, and a `cosim.lifecycle.Interrupted` (or the
    KeyboardInterrupt) is raised with ``result`` attached. The same call later computes
    only what is missing. A cache file that is not a record of its run is named in
    ``result.bad_records`` and the run computed again.
    """
    check_workers(workers)
    with deferred_signals():
        return _run_sweep(runs, system, out_dir, workers, scheduler, client, retry_failed,
                          progress, plots, command, metric, check)


def _stopped(where: str) -> Optional[Interrupted]:
    signum = pending_signal()
    return None if signum is None else Interrupted(signum, where)


def _run_sweep(runs, system, out_dir, workers, scheduler, client, retry_failed, progress,
               plots, command, metric, check) -> SweepResult:
    out_dir = Path(out_dir)
    system = Path(system)
    started = _time.perf_counter()
    runs = [normalise_spec(r) for r in runs]
    if check:
        validate(runs, system)
    data = system.read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    cache = Cache(out_dir)
    keys = [run_key(r, sha) for r in runs]
    records: Dict[str, dict] = {}
    todo, queued = [], set()
    bad_records: List[str] = []
    for key, spec in zip(keys, runs):
        if key in records or key in queued:
            continue
        queued.add(key)
        rec, problem = cache.read(key, sha, complete=True)
        if problem:
            bad_records.append(f"{cache.path(key)} {problem}; the run is computed again")
            log.info("%s", bad_records[-1])
        if rec is not None and not (retry_failed and rec.get("status") != "ok"):
            records[key] = rec
        else:
            todo.append((key, spec))
    n_cached = len(records)
    n_unique = len(set(keys))
    columns = result_columns(runs)
    interrupted = False
    n_submitted = 0
    bar = _progress_bar(n_unique, n_cached, progress)

    def finish(record, key, spec):
        record["key"] = key
        record.setdefault("params", spec)
        record["system_sha256"] = sha
        records[key] = record
        if bar is not None:
            bar.update(1)
            failed = sum(1 for r in records.values() if r.get("status") != "ok")
            if failed:
                bar.set_postfix(failed=failed)

    counted = {"submitted": 0}
    try:
        check_signals("before the first run")
        if todo:
            ctx = contextlib.nullcontext(client) if client is not None else \
                open_client(workers, scheduler)
            with ctx as cl:
                n_submitted = _execute(cl, todo, data, sha, cache, finish, counted)
    except KeyboardInterrupt as exc:  # an Interrupted (a signal) or a KeyboardInterrupt
        interrupted = True
        interrupt = exc
        n_submitted = counted["submitted"]
    finally:
        if bar is not None:
            bar.close()
    if interrupted:  # a record may have reached the cache just before the interrupt
        for key in dict.fromkeys(keys):
            if key not in records:
                rec, _ = cache.read(key, sha, complete=True)
                if rec is not None:
                    records[key] = rec
    rows = [_row(records[k], columns) for k in dict.fromkeys(keys) if k in records]
    paths = write_table(rows, out_dir, columns)
    if not interrupted:
        interrupt = _stopped("after the last run")
        interrupted = interrupt is not None
    result = SweepResult(out_dir=out_dir, rows=rows, n_runs=n_unique, n_cached=n_cached,
                         n_submitted=n_submitted,
                         n_failed=sum(1 for r in rows if r["status"] != "ok"),
                         elapsed_s=_time.perf_counter() - started, interrupted=interrupted,
                         paths=paths, columns=columns, bad_records=bad_records)
    if interrupted:
        interrupt.result = result
        raise interrupt
    if plots:
        swept = swept_names(runs)
        from cosim import sweep_plots
        paths.update(sweep_plots.write_plots(rows, swept, out_dir))
        if "controller.alpha" in swept and len({r.get("controller.alpha") for r in runs}) >= 3:
            report = write_alpha_report(rows, out_dir, metric=metric, command=command)
            if report:
                paths["alpha_report"] = report
    interrupt = _stopped("while the plots were drawn")  # every run is done and written
    if interrupt is not None:
        result.interrupted = True
        interrupt.result = result
        raise interrupt
    return result


def _execute(client, todo, data: bytes, sha: str, cache: Cache, finish,
             counted: Optional[dict] = None) -> int:
    """Submit the runs in a sliding window, record each as it completes; returns how many
    were submitted (also kept in ``counted["submitted"]``). A run whose task itself failed
    (a worker died, the package is missing on a worker) is recorded as failed but not
    cached, so the next sweep tries it again. A signal noted meanwhile
    (`cosim.lifecycle.pending_signal`) raises `cosim.lifecycle.Interrupted` between two
    completions; the runs not done are cancelled."""
    from distributed import as_completed

    from cosim.master import strict_json
    counted = {} if counted is None else counted

    token = uuid.uuid4().hex[:8]
    data_future = client.scatter(data, broadcast=True, hash=False)
    n_threads = max(1, sum(client.nthreads().values()))
    window = max(2 * n_threads, 8)
    pending = iter(todo)
    specs = {}
    ac = as_completed(loop=client.loop)
    submitted = 0

    def submit_next() -> bool:
        nonlocal submitted
        item = next(pending, None)
        if item is None:
            return False
        key, spec = item
        fut = client.submit(_task, spec, data_future, sha, key=f"mrsc-run-{key}-{token}",
                            pure=False)
        specs[fut.key] = (key, spec)
        ac.add(fut)
        submitted += 1
        counted["submitted"] = submitted
        return True

    try:
        check_signals("while the cluster started")
        for _ in range(window):
            if not submit_next():
                break
        while not ac.is_empty():
            check_signals("during the sweep")
            if not ac.has_ready():
                _time.sleep(0.05)
                continue
            fut = next(ac)
            key, spec = specs.pop(fut.key)
            if fut.status == "finished":
                record = fut.result()
                record["key"] = key
                record["system_sha256"] = sha
                record = strict_json(record)  # as the cache holds it, the same table
                cache.put(record)
            else:
                exc = fut.exception()
                record = {"params": spec, "status": "failed", "metrics": {},
                          "error": f"{type(exc).__name__}: {exc} (the task failed; not cached)",
                          "wall_time_s": None, "worker": None}
            fut.release()
            finish(record, key, spec)
            submit_next()
    finally:
        for fut in list(ac.futures):
            with contextlib.suppress(Exception):
                fut.cancel()
        with contextlib.suppress(Exception):
            client.cancel([data_future])
    return submitted


# ============================================================================ the table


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
    fd, tmp = tempfile.mkstemp(prefix=".results.", suffix=".csv", dir=out_dir)
    with os.fdopen(fd, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([_csv_value(r.get(c)) for c in columns])
    os.replace(tmp, csv_path)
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
    fd, tmp = tempfile.mkstemp(prefix=".results.", suffix=".parquet", dir=out_dir)
    os.close(fd)
    try:
        pq.write_table(pa.table(arrays), tmp)
        os.replace(tmp, pq_path)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    paths["parquet"] = pq_path
    return paths


def read_table(path) -> List[dict]:
    """Rows of a ``results.csv``, numbers as numbers and empty cells as None."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.append({k: (None if v == "" else (_scalar(v) if k not in ("error", "key")
                                                   else v)) for k, v in r.items()})
    return rows


# ============================================================================ alpha study


def alpha_study(rows: Sequence[dict], metric: str = "body_acc_rms",
                scenario: str = "combined", n_boot: int = 4000, boot_seed: int = 0,
                paper_alpha: float = 0.75) -> dict:
    """The alpha that minimises ``metric`` for ``scenario``, with its uncertainty.

    The runs are paired by seed: only seeds that have a successful run at every alpha are
    used. The optimum is the argmin of the mean over seeds; its uncertainty is a bootstrap
    over seeds (resample the seeds with replacement, take the argmin of the mean curve):
    the 2.5 and 97.5 percentiles give a 95 % interval. Also: each seed's own argmin, the
    alphas whose mean is within one standard error of the minimum's (paired difference),
    and the paired difference optimum minus ``paper_alpha`` with a t interval.
    """
    from scipy import stats as _stats

    ok = [r for r in rows if r.get("status") == "ok" and r.get("scenario") == scenario
          and r.get("controller.alpha") is not None and r.get(metric) is not None]
    table: Dict[float, Dict[int, float]] = {}
    for r in ok:
        table.setdefault(float(r["controller.alpha"]), {})[int(r["seed"])] = float(r[metric])
    alphas = sorted(table)
    if len(alphas) < 2:
        raise ValueError(f"the alpha study needs at least two alphas with successful "
                         f"{scenario} runs; got {alphas}")
    seeds = sorted(set.intersection(*(set(table[a]) for a in alphas)))
    if len(seeds) < 2:
        raise ValueError("the alpha study needs at least two seeds run at every alpha")
    m = np.array([[table[a][s] for a in alphas] for s in seeds])  # seeds x alphas
    n = len(seeds)
    mean = m.mean(axis=0)
    std = m.std(axis=0, ddof=1)
    i_best = int(np.argmin(mean))
    rng = np.random.default_rng(boot_seed)
    picks = rng.integers(0, n, size=(n_boot, n))
    boot_best = np.asarray(alphas)[np.argmin(m[picks].mean(axis=1), axis=1)]
    lo, hi = np.percentile(boot_best, [2.5, 97.5])
    diff_best = m - m[:, [i_best]]  # paired: each alpha minus the optimum, per seed
    se = diff_best.std(axis=0, ddof=1) / math.sqrt(n)
    within = [a for a, d, e in zip(alphas, diff_best.mean(axis=0), se) if d <= e]
    t = float(_stats.t.ppf(0.975, n - 1))
    out = {
        "metric": metric, "scenario": scenario, "seeds": seeds, "alphas": alphas,
        "mean": mean.tolist(), "std": std.tolist(),
        "best_alpha": alphas[i_best], "best_mean": float(mean[i_best]),
        "ci95": [float(lo), float(hi)],
        "bootstrap_std": float(np.std(boot_best, ddof=1)),
        "bootstrap_share_at_best": float(np.mean(boot_best == alphas[i_best])),
        "per_seed_best": [alphas[int(j)] for j in np.argmin(m, axis=1)],
        "within_one_se": within, "n_boot": n_boot,
        "paired_diff_mean": diff_best.mean(axis=0).tolist(), "paired_diff_se": se.tolist(),
    }
    if any(abs(a - paper_alpha) < 1e-9 for a in alphas):
        j = next(k for k, a in enumerate(alphas) if abs(a - paper_alpha) < 1e-9)
        d = m[:, i_best] - m[:, j]
        half = t * float(np.std(d, ddof=1)) / math.sqrt(n)
        out["paper_alpha"] = paper_alpha
        out["paper_mean"] = float(mean[j])
        out["best_minus_paper"] = {"mean": float(np.mean(d)), "ci95": [float(np.mean(d) - half),
                                                                       float(np.mean(d) + half)],
                                   "percent": float(100.0 * np.mean(d) / mean[j])}
    return out


def _groups(rows: Sequence[dict]) -> List[tuple]:
    """Rows split by every swept parameter other than alpha, seed and scenario (road
    class, speed, a damper coefficient, ...)."""
    others = [n for n in swept_names(rows)
              if (n in RUN_FIELDS or "." in n or n in ALIASES)
              and n not in ("controller.alpha", "seed", "scenario")]
    groups: Dict[tuple, list] = {}
    for r in rows:
        groups.setdefault(tuple((n, r.get(n)) for n in others), []).append(r)
    return list(groups.items())


def write_alpha_report(rows: Sequence[dict], out_dir, metric: str = "body_acc_rms",
                       scenario: str = "combined", command: str = "") -> Optional[Path]:
    """``DIR/alpha_report.md`` (and ``alpha_study.json``, ``alpha_study.png``): the
    optimum of ``metric`` and its uncertainty, per group of the other swept names; the
    other RMS metrics beside it. None when no group has enough runs."""
    out_dir = Path(out_dir)
    secondary = [x for x in ("body_acc_rms", "pitch_acc_rms", "roll_acc_rms", "tyre_load_rms")
                 if x != metric]
    lines = ["# Alpha study: the mixing factor of the combined controller", ""]
    if command:
        lines += [f"Made by `{command}`.", ""]
    studies = []
    for group, group_rows in _groups(rows):
        try:
            study = alpha_study(group_rows, metric=metric, scenario=scenario)
        except ValueError as exc:
            log.warning("alpha study %s: %s", group, exc)
            continue
        others = {x: alpha_study(group_rows, metric=x, scenario=scenario) for x in secondary}
        studies.append((group, study, others, group_rows[0]))
    if not studies:
        return None
    for group, st, others, any_row in studies:
        title = ", ".join(f"{k} = {v}" for k, v in group) or "all runs"
        lines += [f"## {title}", ""]
        lines += [f"{scenario}, ISO 8608 class {any_row.get('road_class')}, "
                  f"{any_row.get('speed_kmh')} km/h, {any_row.get('duration')} s per run, "
                  f"step {any_row.get('step')} s; {len(st['seeds'])} seeds "
                  f"({', '.join(map(str, st['seeds']))}), each alpha on the same roads.", ""]
        lines += [f"**Optimum of {metric}: alpha = {st['best_alpha']:.2f}** (mean "
                  f"{st['best_mean']:.4f}); 95 % bootstrap interval over seeds of the argmin: "
                  f"[{st['ci95'][0]:.2f}, {st['ci95'][1]:.2f}] (bootstrap std "
                  f"{st['bootstrap_std']:.3f}, {100 * st['bootstrap_share_at_best']:.0f} % of "
                  f"{st['n_boot']} resamples pick {st['best_alpha']:.2f}).", ""]
        if st["ci95"][0] <= st["alphas"][0] or st["ci95"][1] >= st["alphas"][-1]:
            lines += [f"The interval reaches the end of the swept alphas "
                      f"([{st['alphas'][0]:.2f}, {st['alphas'][-1]:.2f}]): the optimum may lie "
                      f"beyond them, or the curve is flat there.", ""]
        lines += [f"- alphas within one standard error of the optimum (paired by seed): "
                  f"{', '.join(f'{a:.2f}' for a in st['within_one_se'])}",
                  f"- each seed's own optimum: "
                  f"{', '.join(f'{a:.2f}' for a in st['per_seed_best'])}"]
        if "best_minus_paper" in st:
            b = st["best_minus_paper"]
            lines.append(f"- against the paper's alpha = {st['paper_alpha']:.2f} (mean "
                         f"{st['paper_mean']:.4f}): optimum minus paper = {b['mean']:+.4f} "
                         f"({b['percent']:+.2f} %), 95 % t interval [{b['ci95'][0]:+.4f}, "
                         f"{b['ci95'][1]:+.4f}], paired by seed")
        for x, o in others.items():
            lines.append(f"- {x}: optimum alpha = {o['best_alpha']:.2f}, 95 % interval "
                         f"[{o['ci95'][0]:.2f}, {o['ci95'][1]:.2f}]")
        lines += ["", f"| alpha | {metric} mean | std | " + " | ".join(f"{x} mean"
                                                                       for x in others) + " |",
                  "|---|---|---|" + "---|" * len(others)]
        for k, a in enumerate(st["alphas"]):
            mark = " **(opt)**" if a == st["best_alpha"] else ""
            lines.append(f"| {a:.2f}{mark} | {st['mean'][k]:.4f} | {st['std'][k]:.4f} | "
                         + " | ".join(f"{o['mean'][k]:.4f}" for o in others.values()) + " |")
        lines.append("")
    lines += ["Mean and standard deviation over the seeds. The optimum is the argmin of the "
              "mean over seeds; the interval resamples the seeds with replacement and takes "
              "the argmin again, so it is on the grid of alphas.", ""]
    from cosim import sweep_plots
    png = sweep_plots.alpha_plot([s for _, s, _, _ in studies], out_dir / "alpha_study.png")
    lines += [f"![alpha study]({png.name})", ""]
    path = out_dir / "alpha_report.md"
    path.write_text("\n".join(lines))
    from cosim.master import finite_only
    (out_dir / "alpha_study.json").write_text(json.dumps(finite_only(
        [{"group": dict(g), metric: s, **o} for g, s, o, _ in studies])[0], indent=1,
        allow_nan=False) + "\n")
    return path


# ============================================================================ throughput


def throughput(system, n_runs: int = 8, workers: int = 1, duration: float = 2.0,
               step: float = 0.001, scenario: str = "combined",
               scheduler: Optional[str] = None, repeats: int = 1) -> float:
    """Runs per minute of ``n_runs`` identical runs (``duration`` s each) on a fresh local
    cluster of ``workers`` workers (or on ``scheduler``), after one warm-up run per worker
    (the cluster's start and each worker's first load are not counted). With ``repeats``
    > 1 the batch is timed that many times and the best rate is returned (the usual guard
    against other load on the machine)."""
    spec = normalise_spec({"scenario": scenario, "duration": duration, "step": step})
    data = Path(system).read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    best = 0.0
    with open_client(workers, scheduler) as client:
        client.wait_for_workers(workers if not scheduler else 1)
        ssp = client.scatter(data, broadcast=True, hash=False)
        warm = [client.submit(_task, spec, ssp, sha, workers=[w], pure=False,
                              allow_other_workers=False) for w in client.nthreads()]
        for rec in client.gather(warm):
            if rec["status"] != "ok":
                raise RuntimeError(f"throughput: the warm-up run failed: {rec['error']}")
        for _ in range(max(1, int(repeats))):
            t0 = _time.perf_counter()
            futures = [client.submit(_task, spec, ssp, sha, pure=False)
                       for _ in range(n_runs)]
            records = client.gather(futures)
            elapsed = _time.perf_counter() - t0
            del futures
            bad = [r["error"] for r in records if r["status"] != "ok"]
            if bad:
                raise RuntimeError(f"throughput: {len(bad)} runs failed: {bad[0]}")
            best = max(best, 60.0 * n_runs / elapsed)
    return best


# ============================================================================ the CLI


_LIST_OPTIONS = (  # option dest -> sweep name
    ("scenario", "scenario"), ("road_class", "road_class"), ("speed_kmh", "speed_kmh"),
    ("duration", "duration"), ("step", "step"), ("road_mode", "road_mode"),
    ("algorithm", "algorithm"), ("alpha", "controller.alpha"), ("i_max", "i_max"),
    ("strategy", "controller.strategy"),
)


def add_parser(subparsers):
    """Register ``mr-cosim sweep`` on an argparse sub-parsers object."""
    p = subparsers.add_parser(
        "sweep", help="many runs on dask (grid or random; seeds, speeds, road classes, "
                      "controller and damper parameters), cached and resumable",
        description="Run a sweep of co-simulations on dask.distributed: a local cluster "
                    "(one worker per core) or an existing one (--scheduler). Every option "
                    "that takes VALUES accepts a list a,b,c or start:stop:num; --set also a "
                    "range low:high for a random sweep (--sample N). Results go to "
                    "OUT/results.csv (and .parquet), one row per run; finished runs are "
                    "cached in OUT/cache and not computed again.")
    p.add_argument("--config", metavar="TOML", help="the sweep in a TOML file; options "
                                                    "given here override its entries")
    p.add_argument("--system", default=str(Path("fmus") / "FullVehicle.ssp"),
                   help="SSP file (default: fmus/FullVehicle.ssp)")
    p.add_argument("--scenario", metavar="VALUES", help="scenarios, e.g. passive,combined "
                                                        "(default: combined)")
    p.add_argument("--seeds", metavar="N|A:B|LIST", help="road seeds: 8 is 1..8, 3:10 is "
                                                         "3..10, 1,4,7 those (default: 1)")
    p.add_argument("--road-class", metavar="VALUES", help="ISO 8608 classes (default: D)")
    p.add_argument("--speed-kmh", metavar="VALUES", help="speeds [km/h] (default: 40)")
    p.add_argument("--duration", metavar="VALUES", help="simulated time per run [s] "
                                                        "(default: 20)")
    p.add_argument("--step", metavar="VALUES", help="communication steps [s] "
                                                    "(default: 0.001)")
    p.add_argument("--road-mode", metavar="VALUES", help="delayed, independent")
    p.add_argument("--algorithm", metavar="VALUES", help="gauss-seidel, jacobi")
    p.add_argument("--alpha", metavar="VALUES", help="controller.alpha")
    p.add_argument("--i-max", metavar="VALUES",
                   help="largest current [A]: controller.i_max and the dampers' i_max")
    p.add_argument("--strategy", metavar="VALUES",
                   help="controller.strategy: passive, skyhook, combined, groundhook, hybrid "
                        "or 0..4 (on top of the scenario)")
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="NAME=VALUES",
                   help="any swept name: component.variable, damper.<variable> (all four), "
                        "alpha, i_max, strategy, or a run field")
    p.add_argument("--sample", type=int, metavar="N",
                   help="random sweep: N draws of the ranges low:high, crossed with the lists")
    p.add_argument("--sample-seed", type=int, help="seed of the random draws (default 0)")
    p.add_argument("--alpha-study", action="store_true",
                   help="the paper's 'extensive trials': alpha 0.05:0.95:19 x 8 seeds, "
                        "combined; writes OUT/alpha_report.md")
    p.add_argument("--metric", help="metric of the alpha report (default: body_acc_rms)")
    p.add_argument("--workers", type=int, help="local cluster size (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing dask scheduler, e.g. tcp://scheduler-host:8786")
    p.add_argument("--retry-failed", action="store_true",
                   help="compute again the runs whose cached record failed")
    p.add_argument("--no-plots", action="store_true", help="write only the table")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--dry-run", action="store_true",
                   help="list the runs and how many are cached; run nothing")
    p.add_argument("--throughput", type=int, metavar="N_RUNS",
                   help="benchmark: runs per minute of N_RUNS identical runs (--duration, "
                        "default 2 s) on 1 worker and on --workers (default 2); runs no sweep")
    p.add_argument("--repeats", type=int, default=3,
                   help="--throughput: time the batch this many times, report the best "
                        "(default 3)")
    p.add_argument("--out", help="output folder (required unless --throughput)")
    p.set_defaults(func=_cmd_sweep)
    return p


def sweep_from_args(args) -> tuple:
    """(dimensions, samples, sample_seed, metric) from the parsed options (and the TOML)."""
    dims: Dict[str, object] = {}
    samples, sample_seed, metric = None, 0, "body_acc_rms"
    if args.alpha_study:
        dims.update(ALPHA_STUDY)
    if args.config:
        cfg = load_config(args.config)
        dims.update(cfg["dimensions"])
        if "seeds" in cfg:
            dims["seeds"] = cfg["seeds"]
        samples = cfg.get("samples", samples)
        sample_seed = cfg.get("sample_seed", sample_seed)
        metric = cfg.get("metric", metric)
    for dest, name in _LIST_OPTIONS:
        value = getattr(args, dest)
        if value is not None:
            dims[name] = parse_values(name, value)
    for item in args.set:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise ValueError(f"--set expects NAME=VALUES but was {item!r}")
        name = _RENAME.get(_known_name(name.strip()), name.strip())
        dims.pop("seeds" if name == "seed" else name, None)
        dims[name] = parse_values(name, value)
    if args.seeds is not None:
        dims.pop("seed", None)
        dims["seeds"] = args.seeds
    if args.sample is not None:
        samples = args.sample
    if args.sample_seed is not None:
        sample_seed = args.sample_seed
    if args.metric:
        metric = args.metric
    if metric not in _METRIC_NAMES:
        raise ValueError(f"metric {metric!r}: use one of {', '.join(_METRIC_NAMES)}")
    return dims, samples, sample_seed, metric


def _command_line() -> str:
    import shlex
    argv = sys.argv[1:]
    return " ".join(["mr-cosim"] + [shlex.quote(a) for a in argv]) if argv else ""


def _cmd_sweep(args) -> int:
    check_workers(args.workers)
    if args.throughput is not None:
        duration = float(args.duration) if args.duration else 2.0
        many = args.workers or 2
        rates = {}
        for w in dict.fromkeys((1, many)):
            rates[w] = throughput(args.system, n_runs=args.throughput, workers=w,
                                  duration=duration, scheduler=None, repeats=args.repeats)
            print(f"{w} worker{'s' if w > 1 else ''}: {rates[w]:.1f} runs/min "
                  f"({args.throughput} runs of {duration:g} s, best of {args.repeats})")
        if many != 1:
            print(f"speed-up {many} vs 1: {rates[many] / rates[1]:.2f}")
        return 0
    if not args.out:
        raise ValueError("--out DIR is required")
    dims, samples, sample_seed, metric = sweep_from_args(args)
    runs = expand(dims, samples=samples, sample_seed=sample_seed)
    out = Path(args.out)
    if args.dry_run:
        data = Path(args.system).read_bytes()
        sha = hashlib.sha256(data).hexdigest()
        validate(runs, args.system)
        n_cached = 0
        if (out / CACHE_DIR).is_dir():
            cache = Cache(out)
            for key in dict.fromkeys(run_key(r, sha) for r in runs):
                rec, problem = cache.read(key, sha, complete=True)
                n_cached += rec is not None
                if problem:
                    print(f"mr-cosim sweep: warning: {cache.path(key)} {problem}; the run "
                          "would be computed again", file=sys.stderr)
        swept = swept_names(runs)
        from cosim.master import finite_only
        for r in runs:
            print(json.dumps(finite_only({k: r[k] for k in swept} or r)[0], allow_nan=False))
        print(f"{len(runs)} runs, {n_cached} cached, {len(runs) - n_cached} to compute; "
              f"swept: {', '.join(swept) or 'nothing'}")
        return 0
    print(f"sweep: {len(runs)} runs into {out}"
          + (f" on {args.scheduler}" if args.scheduler else
             f" on {args.workers or default_workers()} local workers"), file=sys.stderr)
    try:
        result = run_sweep(runs, args.system, out, workers=args.workers,
                           scheduler=args.scheduler, retry_failed=args.retry_failed,
                           progress=False if args.no_progress else None,
                           plots=not args.no_plots, command=_command_line(), metric=metric)
    except KeyboardInterrupt as exc:  # Interrupted: SIGINT or SIGTERM; cli.main: 130, 143
        res = getattr(exc, "result", None)
        for line in getattr(res, "bad_records", ()):
            print(f"mr-cosim sweep: warning: {line}", file=sys.stderr)
        how = f"by {exc.signal_name}" if isinstance(exc, Interrupted) else "(KeyboardInterrupt)"
        if res is None:
            done = "no run finished"
        else:
            computed = len(res.rows) - res.n_cached
            done = (f"{len(res.rows)} of {res.n_runs} runs finished ({res.n_cached} cached "
                    f"before, {computed} computed now, {res.n_failed} failed), kept in "
                    f"{out / CACHE_DIR} and {out / 'results.csv'}")
        print(f"\nmr-cosim sweep: interrupted {how}; {done}; the same command continues "
              "the sweep", file=sys.stderr)
        raise
    for line in result.bad_records:
        print(f"mr-cosim sweep: warning: {line}", file=sys.stderr)
    print(f"{result.n_runs} runs: {result.n_cached} cached, {result.n_submitted} computed, "
          f"{result.n_failed} failed, in {result.elapsed_s:.1f} s")
    for key, path in result.paths.items():
        print(f"wrote {path}")
    if result.n_failed:
        first = next(r for r in result.rows if r["status"] != "ok")
        print(f"first failure: {first['error']}", file=sys.stderr)
    return 0 if result.n_failed == 0 else 1
