"""Run specs: what defines a run, and the grammar of a sweep (lists, grids, ranges, TOML).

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
lists (random). Values come from the command line (`parse_values`, `parse_seeds`) or a
TOML file (`load_config`). Each run has a stable key (`run_key`: the SHA-256 of its
canonical JSON, aliases expanded, together with the SHA-256 of the SSP archive, so new
FMUs are new runs). `validate` checks the names and scenarios against the system before
anything runs.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from cosim.car.constants import CORNERS, SWEEP_ALIASES, SWEEP_RENAME
from cosim.car.comfort import HEADLINE as COMFORT_HEADLINE
from cosim.errors import UsageError
from cosim.car.metrics import METRICS
from cosim.car.road import ROAD_MODES
from cosim.car.road_spectra import ISO8608_G0

__all__ = ["RUN_FIELDS", "DEFAULTS", "ALIASES", "ALPHA_STUDY", "METRIC_NAMES", "Dimension",
           "parse_values", "parse_seeds", "load_config", "known_name", "normalise_spec",
           "fmu_parameters", "canonical", "run_key", "expand", "swept_names", "validate",
           "scalar", "dimension_from_value", "toml_load"]

#: The run-level fields of every run spec, in the order of the results table.
RUN_FIELDS = ("scenario", "seed", "road_class", "speed_kmh", "duration", "step", "road_mode",
              "algorithm")
#: Their values when a sweep does not give them: the paper's experiment.
DEFAULTS = {"scenario": "combined", "seed": 1, "road_class": "D", "speed_kmh": 40.0,
            "duration": 20.0, "step": 0.001, "road_mode": "delayed",
            "algorithm": "gauss-seidel"}
#: Convenience names -> the ``component.variable`` parameters they set, and the aliases
#: that are only another name for one parameter (the spec uses the long name): the car's
#: (cosim.car.experiment).
ALIASES, RENAME = SWEEP_ALIASES, SWEEP_RENAME
#: The metrics of every run, in the order of the results table: the paper's, then the ISO
#: 2631-1 comfort figures (cosim.car.comfort.HEADLINE); any of them can be the alpha study's.
METRIC_NAMES = tuple(m.name for m in METRICS) + COMFORT_HEADLINE
#: The alpha study of ``mr-cosim sweep --alpha-study``: alpha 0.05 .. 0.95 in 0.05 steps,
#: 8 seeds, the combined controller.
ALPHA_STUDY = {"scenario": ["combined"], "controller.alpha": "0.05:0.95:19", "seeds": 8}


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


def scalar(text: str):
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
        raise UsageError(f"{name}: the number of points of start:stop:num must be an integer "
                         f">= 1 but was {num!r}")
    for v in (start, stop):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise UsageError(f"{name}: start:stop:num needs numbers but got {v!r}")
    _check_count(f"{num:,} points of {name}", num)
    return tuple(_round(float(v)) for v in np.linspace(float(start), float(stop), num))


def parse_values(name: str, text) -> Dimension:
    """The values of one swept name, from the command line or a TOML string.

    ``"0.05:0.95:19"`` 19 points from 0.05 to 0.95 (both included); ``"0.25,0.5,0.75"`` a
    list; ``"0.05:0.95"`` a range, drawn uniformly by a random sweep (``--sample``);
    ``"combined"`` one value. Numbers, ``true``/``false`` and strings are recognised.
    """
    if not isinstance(text, str):
        return dimension_from_value(name, text)
    text = text.strip()
    if not text:
        raise UsageError(f"{name}: no value given")
    if ":" in text and "," not in text:
        parts = [scalar(p) for p in text.split(":")]
        if not all(isinstance(p, (int, float)) and not isinstance(p, bool) for p in parts) \
                or len(parts) not in (2, 3):
            raise UsageError(f"{name}: {text!r} is neither start:stop:num nor low:high (numbers)")
        if len(parts) == 3:
            return Dimension(name, _linspace(name, *parts))
        low, high = (float(p) for p in parts)
        if not high >= low:
            raise UsageError(f"{name}: range {text!r} needs low <= high")
        return Dimension(name, low=low, high=high)
    values = tuple(scalar(p) for p in text.split(",") if p.strip())
    if not values:
        raise UsageError(f"{name}: no value given in {text!r}")
    return Dimension(name, values)


def dimension_from_value(name: str, value) -> Dimension:
    """A TOML value: a scalar, a list, or a table {start, stop, num} / {low, high}."""
    if isinstance(value, dict):
        keys = set(value)
        if keys == {"start", "stop", "num"}:
            return Dimension(name, _linspace(name, value["start"], value["stop"], value["num"]))
        if keys == {"low", "high"}:
            low, high = float(value["low"]), float(value["high"])
            if not high >= low:
                raise UsageError(f"{name}: range needs low <= high but was {value}")
            return Dimension(name, low=low, high=high)
        raise UsageError(f"{name}: a table must be {{start, stop, num}} (a grid axis) or "
                         f"{{low, high}} (a range for random sampling) but had {sorted(keys)}")
    if isinstance(value, (list, tuple)):
        if not value:
            raise UsageError(f"{name}: an empty list")
        return Dimension(name, tuple(value))
    if isinstance(value, str):
        return parse_values(name, value)
    return Dimension(name, (value,))


_SEEDS_ACCEPTED = ("a count >= 1 (8 is 1..8), a:b with whole numbers 0 <= a <= b (3:10 is "
                   "3..10) or a list of whole numbers >= 0 (1,4,7)")


def _seed_number(text, whole: str):
    """One seed (or count) of ``--seeds``/``seeds =``: a whole number, else a `UsageError`
    naming ``whole`` (what was given) and what is accepted."""
    if isinstance(text, str):
        t = text.strip()
        if re.fullmatch(r"[+-]?\d+", t):
            return int(t)
    elif isinstance(text, (int, np.integer)) and not isinstance(text, bool):
        return int(text)
    raise UsageError(f"seeds must be {_SEEDS_ACCEPTED} but was {whole!r}")


def parse_seeds(value) -> tuple:
    """Seeds: ``8`` -> 1..8; ``"3:10"`` -> 3..10; ``"1,4,7"`` or ``[1, 4, 7]`` -> those.
    Anything else (``1e3``, ``1.5``, ``1:x``, ``[1.5, 2.7]``, a negative seed) is a
    `UsageError`; so is a count above `max_runs` (the seeds are a list)."""
    whole = value
    if isinstance(value, str):
        text = value.strip()
        if ":" in text:
            a, _, b = text.partition(":")
            lo, hi = _seed_number(a, whole), _seed_number(b, whole)
            if lo < 0 or hi < lo:
                raise UsageError(f"seeds must be {_SEEDS_ACCEPTED} but was {whole!r}")
            _check_count(f"{hi - lo + 1:,} seeds", hi - lo + 1)
            return tuple(range(lo, hi + 1))
        if "," in text:
            seeds = tuple(_seed_number(p, whole) for p in text.split(",") if p.strip())
            value = list(seeds)
        else:
            value = _seed_number(text, whole)
    if isinstance(value, (list, tuple)):
        seeds = tuple(_seed_number(v, whole) for v in value)
        if not seeds or any(s < 0 for s in seeds):
            raise UsageError(f"seeds must be {_SEEDS_ACCEPTED} but was {whole!r}")
        return seeds
    count = _seed_number(value, whole)
    if count < 1:
        raise UsageError(f"seeds must be {_SEEDS_ACCEPTED} but was {whole!r}")
    _check_count(f"{count:,} seeds", count)
    return tuple(range(1, count + 1))


#: The most runs one sweep may have, unless ``MRSC_MAX_SWEEP_RUNS`` says otherwise.
#: A run spec takes about 0.7 kB in memory while the sweep is expanded, its key and its
#: row as much again; 100 000 runs are 10^5 x 2 s at least (more than two days on two
#: cores for the paper's 20 s runs), and the table of their results is still read whole
#: by the report. A larger study is several sweeps (fewer seeds or fewer points each).
DEFAULT_MAX_RUNS = 100_000
ENV_MAX_RUNS = "MRSC_MAX_SWEEP_RUNS"


def max_runs() -> int:
    """The most runs one sweep may have: ``MRSC_MAX_SWEEP_RUNS`` or `DEFAULT_MAX_RUNS`."""
    import os
    text = os.environ.get(ENV_MAX_RUNS, "").strip()
    if not text:
        return DEFAULT_MAX_RUNS
    if not re.fullmatch(r"\d+", text) or int(text) < 1:
        raise UsageError(f"the environment variable {ENV_MAX_RUNS} must be a whole number "
                         f">= 1 (such as 200000) but was {text!r}")
    return int(text)


def _check_count(what: str, n: int) -> None:
    limit = max_runs()
    if n > limit:
        raise UsageError(f"the sweep would have {n:,} runs ({what}), above the limit of "
                         f"{limit:,} runs a sweep may have; sweep fewer seeds or points "
                         f"(--seeds, start:stop:num, --sample), or split it into several "
                         f"sweeps, or raise the limit with the environment variable "
                         f"{ENV_MAX_RUNS}")


def toml_load(path: Path) -> dict:
    """The TOML file at ``path`` as a dict; a `UsageError` naming the file where it is not
    UTF-8 or not TOML (or where tomli is missing on Python 3.10)."""
    try:
        import tomllib  # Python >= 3.11
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise UsageError(f"{path}: reading TOML on Python < 3.11 needs tomli "
                             "(pip install tomli)") from None
    with open(path, "rb") as f:
        try:
            return tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise UsageError(f"sweep configuration {path} is not valid TOML: {exc}") from None
        except UnicodeDecodeError as exc:
            raise UsageError(f"sweep configuration {path} is not UTF-8 text (TOML must be): "
                             f"{exc}") from None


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
    data = toml_load(path)
    if isinstance(data.get("sweep"), dict):
        data = {**{k: v for k, v in data.items() if k != "sweep"}, **data["sweep"]}
    out = {"dimensions": {}}
    for key in _SETTINGS:
        if key in data:
            out[key] = data.pop(key)
    for name, value in _flatten(data).items():
        out["dimensions"][name] = dimension_from_value(name, value)
    return out




def known_name(name: str) -> str:
    if name in RUN_FIELDS or name in ALIASES or "." in name:
        return name
    known = ", ".join(RUN_FIELDS + tuple(ALIASES))
    raise UsageError(f"unknown sweep name {name!r}: use one of {known}, damper.<variable> or "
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
    from cosim.car.system import STRATEGIES
    out = dict(DEFAULTS)
    extra = {}
    for name, value in spec.items():
        name = RENAME.get(known_name(name), name)
        if isinstance(value, (np.integer, np.floating)):
            value = value.item()
        if name in RUN_FIELDS:
            out[name] = value
        else:
            extra[name] = value
    if "controller.strategy" in extra and isinstance(extra["controller.strategy"], str):
        s = extra["controller.strategy"]
        if s not in STRATEGIES:
            raise UsageError(f"strategy {s!r}: use one of {', '.join(STRATEGIES)} or 0..4")
        extra["controller.strategy"] = STRATEGIES[s]
    try:
        seed = out["seed"]
        if isinstance(seed, float) and seed.is_integer():
            seed = int(seed)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise UsageError(f"seed must be an integer >= 0 but was {seed!r}")
        out["seed"] = seed
        for key in ("speed_kmh", "duration", "step"):
            v = out[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 \
                    or not math.isfinite(v):
                raise UsageError(f"{key} must be a number > 0 but was {v!r}")
            out[key] = _round(float(v))
        road_class = out["road_class"]
        if not isinstance(road_class, str) or road_class.upper() not in ISO8608_G0:
            raise UsageError(f"road_class must be one of the ISO 8608 classes "
                             f"{', '.join(ISO8608_G0)} but was {road_class!r}")
        out["road_class"] = road_class.upper()
        for key in ("scenario", "road_mode", "algorithm"):
            out[key] = str(out[key])
        if out["road_mode"] not in ROAD_MODES:
            raise UsageError(f"road_mode must be one of {', '.join(ROAD_MODES)} but was "
                             f"{out['road_mode']!r}")
    except (TypeError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    out.update(extra)
    return out


def fmu_parameters(spec: dict) -> dict:
    """The overrides of a (normalised) run spec as ``{"component.variable": value}``, the
    convenience names expanded (``i_max``, ``damper.X``)."""
    out = {}
    for name, value in spec.items():
        if name in RUN_FIELDS:
            continue
        name = RENAME.get(name, name)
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


def run_key(spec: dict, system_sha: str = "", band_hz: Optional[float] = None) -> str:
    """Stable key of a run: SHA-256 (32 hex digits) of its canonical JSON and the system's
    SHA-256. Equal runs on equal FMUs share a key; anything else does not. ``band_hz``: a
    run whose record also holds the band-limited metrics below it
    (`cosim.runs.tasks.run_one`) has its own key (without it, the key is as it was)."""
    doc = {"run": canonical(spec), "system": system_sha}
    if band_hz is not None:
        doc["band_hz"] = _canon_number(float(band_hz))
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=True)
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
        name = RENAME.get(known_name(name), name)
        dim = value if isinstance(value, Dimension) else (
            parse_values(name, value) if isinstance(value, str) else dimension_from_value(name, value))
        dims[name] = Dimension(name, dim.values, dim.low, dim.high)
    lists = [d for d in dims.values() if not d.is_range]
    ranges = [d for d in dims.values() if d.is_range]
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int)
                                or samples < 1):
        raise UsageError(f"samples (--sample) must be a whole number >= 1 but was {samples!r}")
    if isinstance(sample_seed, bool) or not isinstance(sample_seed, (int, np.integer)) \
            or sample_seed < 0:
        raise UsageError(f"sample_seed (--sample-seed) must be a whole number >= 0 but was "
                         f"{sample_seed!r}")
    # the size is a product: decided before anything is expanded
    n_runs = math.prod(len(d.values) for d in lists) * (1 if samples is None else samples)
    _check_count(" x ".join([f"{len(d.values)} {d.name}" for d in lists]
                            + ([f"{samples} samples"] if samples is not None else [])), n_runs)
    if samples is None:
        if ranges:
            raise UsageError(f"{ranges[0].name}: a range low:high needs a random sweep "
                             "(--sample N); for a grid give start:stop:num or a list")
        points = [{}]
    else:
        if not ranges:
            raise UsageError("a random sweep (--sample N) needs at least one range low:high")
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
    """Check the runs against the system before anything is submitted, with the master's
    one parameter check (`cosim.engine.ssp.parameter_problems`): every scenario a parameter set,
    every override a parameter of its component with a value of its type inside its
    declared range. What only the FMU knows (``i_passive`` above ``i_max``, say) is the
    FMU's business: a refused value is a failed run, recorded."""
    from fmpy import read_model_description

    from cosim.engine.ssp import open_system, parameter_problems
    problems = []
    with open_system(system) as sysd:
        variables = {c.name: {v.name: v for v in read_model_description(str(c.fmu)).modelVariables}
                     for c in sysd.components}
        scenarios = set(sysd.parameter_sets)
        seen = set()
        for spec in runs:
            if spec["scenario"] not in scenarios and ("scenario", spec["scenario"]) not in seen:
                seen.add(("scenario", spec["scenario"]))
                problems.append(f"scenario {spec['scenario']!r} is not a parameter set of the "
                                f"system (known: {', '.join(sorted(scenarios))})")
            for problem in parameter_problems(sysd, variables, fmu_parameters(spec))[1]:
                if str(problem) not in seen:
                    seen.add(str(problem))
                    problems.append(str(problem))
    if problems:
        raise UsageError("the sweep does not fit the system:\n  " + "\n  ".join(problems))


