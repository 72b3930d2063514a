"""The inverse study: which of the paper's open assumptions would reproduce its table.

An exploration, not the shipped configuration (which stays the paper's stated one: the
damper identified for 1200 / 2700 N*s/m, a 10 ms current lag, the observer, the rear
wheels on the delayed front tracks). The paper (Sec. V) reports RMS reductions against the
passive car of 20-37 % (heave, pitch, roll; skyhook and combined) and a tyre load 21 %
worse; our model with its stated inputs does not beat the passive car. The study asks the
inverse question: over the inputs the paper leaves open, where does our model give the
paper's numbers?

The inputs (a grid, `StudyConfig`):

- the damper's equivalent viscous damping at 0 A and at 1 A (``c_eq_off``, ``c_eq_on``;
  the coefficients of eq. (11) for each pair from `damper_fmu.physics.identify` at the
  passive car's RMS suspension velocity, as `cosim.studies.damper_identification.identify_default`
  makes the shipped ones);
- the current's time constant (``damper.time_constant``; 0: no lag);
- the controller's signals: the observer or the ideal ones (``controller.use_observer``);
- the road mode (``delayed``, ``independent``, ``coherent``);
- the evaluation band: the whole band, or below ``band_hz`` (the RMS from the Welch PSD as
  ``mr-cosim compare`` computes its 0-3 Hz figures: `cosim.car.metrics.band_rms`, computed in
  the worker, `cosim.runs.tasks.run_one`). The tyre load is always the whole band (its
  energy is at the wheel hop, about 10 Hz).

The targets (`paper_targets`): the paper's six RMS reductions and its tyre-load
deterioration, read from `cosim.studies.compare.PAPER`. A point *fits* a target when the paper's
value lies within one seed-to-seed standard deviation of our mean reduction
(`within_spread`: the paper reports one road realisation, so the spread of one
realisation is the yardstick); it fits the table when it fits all seven.

The runs go through the sweep's machinery: `cosim.runs.batch.Batch` on dask, every record
cached in ``OUT/cache`` as it arrives (`cosim.runs.cache.Cache`; a run again computes only
what is missing). First a coarse grid, then a finer grid around the best point of the
combinations that came closest (``[refine]``). The report (``OUT/inverse_study.md``,
``inverse_study.json``, one figure per band) says from the numbers which assumptions fit
and which cannot, whatever the rest.

This module computes (the targets, the grid, the runs, the judgement, the findings and their
statement); `cosim.studies.inverse_report` writes the report and the JSON,
`cosim.figures.inverse` draws the figures, `cosim.cli.inverse` is ``mr-cosim inverse``.
"""
from __future__ import annotations

import itertools
import math
import re
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from cosim.errors import UsageError

__all__ = ["StudyConfig", "load_study", "paper_targets", "within_spread", "spread_score",
           "reduction_stats", "damper_overrides", "point_specs", "run_points", "run_study",
           "judge", "analyse", "refinement", "statement_lines", "point_targets"]

#: The controllers of the paper's table.
CONTROLLERS = ("skyhook", "combined")
#: The RMS metrics of the paper's table (heave, pitch, roll).
RMS_METRICS = ("body_acc_rms", "pitch_acc_rms", "roll_acc_rms")
#: The bands a point is judged in: the whole band and below the study's ``band_hz``.
FULL = "full"
#: The discrete assumptions of a combination, in the order of the tables.
DISCRETE = ("time_constant", "use_observer", "road_mode")


# ------------------------------------------------------------------------- the targets
def paper_targets() -> List[dict]:
    """The paper's table as targets: ``{"name", "controller", "metric", "paper" [%],
    "banded"}`` (a reduction against passive, positive when better; ``banded``: judged in
    the study's band as well). From `cosim.studies.compare.PAPER`: its six RMS reductions, and the
    tyre-load deterioration of its notes (-21 %, combined, right front)."""
    from cosim.studies.compare import PAPER
    out = []
    for c in CONTROLLERS:
        for m in RMS_METRICS:
            out.append({"name": f"{c} {m}", "controller": c, "metric": m, "banded": True,
                        "paper": float(PAPER["reductions_vs_passive_percent"][c][m])})
    note = PAPER["notes"]["tyre_load_rms"]
    found = re.search(r"combined vs passive: deteriorated by ([0-9.]+) %", note)
    if not found:  # pragma: no cover - the note is a constant of cosim.studies.compare
        raise RuntimeError(f"cannot read the tyre-load deterioration from {note!r}")
    out.append({"name": "combined tyre_load_rms", "controller": "combined",
                "metric": "tyre_load_rms", "banded": False, "paper": -float(found.group(1))})
    return out


def within_spread(mean: float, std: float, paper: float) -> bool:
    """Whether the paper's value is within one seed-to-seed standard deviation of our mean:
    ``|mean - paper| <= std`` (a NaN mean or std: False)."""
    return bool(abs(mean - paper) <= std)


def spread_score(mean: float, std: float, paper: float) -> float:
    """``|mean - paper| / std``: at most 1 when `within_spread`; inf for std 0 and a
    difference, 0 for none; NaN stays NaN."""
    d = abs(mean - paper)
    if std == 0:
        return 0.0 if d == 0 else math.inf
    return d / std


def reduction_stats(controlled: Sequence[float], passive: Sequence[float]) -> tuple:
    """Per-seed reduction ``100 (1 - controlled / passive)`` [%], paired by seed:
    ``(mean, standard deviation with ddof 1)`` (std 0 for one seed)."""
    c, p = np.asarray(controlled, dtype=float), np.asarray(passive, dtype=float)
    if c.shape != p.shape or not c.size:
        raise ValueError(f"need the same number of seeds, at least one: {c.size}, {p.size}")
    r = 100.0 * (1.0 - c / p)
    return float(np.mean(r)), (float(np.std(r, ddof=1)) if r.size > 1 else 0.0)


# -------------------------------------------------------------------------- the config
@dataclass(frozen=True)
class StudyConfig:
    """The study: its grid, its runs and its refinement (see the module's docstring)."""

    c_eq_off: tuple = (300.0, 600.0, 900.0, 1200.0, 1500.0)
    c_eq_on: tuple = (1800.0, 2700.0, 3600.0, 4500.0, 5400.0)
    time_constant: tuple = (0.0, 0.010)
    use_observer: tuple = (True, False)
    road_mode: tuple = ("delayed", "independent", "coherent")
    seeds: tuple = (1, 2, 3, 4, 5)
    duration: float = 20.0
    step: float = 0.001
    road_class: str = "D"
    speed_kmh: float = 40.0
    band_hz: float = 3.0
    system: str = "fmus/FullVehicleNative.ssp"
    refine_combos: int = 3
    refine_points: int = 5
    #: the points whose every run the JSON keeps in full (the bit-for-bit check): the
    #: paper's stated configuration; the best point of the study is added
    stated: tuple = (0.010, True, "delayed", 1200.0, 2700.0)

    @property
    def bands(self) -> tuple:
        return (FULL, band_label(self.band_hz))

    def combos(self) -> list:
        return list(itertools.product(self.time_constant, self.use_observer, self.road_mode))


def band_label(band_hz: float) -> str:
    return f"0-{band_hz:g} Hz"


_TOP = {"system": str, "seeds": None, "duration": float, "step": float, "road_class": str,
        "speed_kmh": float, "band_hz": float}
_GRID = {"c_eq_off": float, "c_eq_on": float, "time_constant": float, "use_observer": bool,
         "road_mode": str}
_REFINE = {"combos": int, "points": int}


def _typed(where: str, value, kind):
    if kind is bool:
        if not isinstance(value, bool):
            raise UsageError(f"{where} must be true or false but was {value!r}")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise UsageError(f"{where} must be a number but was {value!r}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise UsageError(f"{where} must be an integer but was {value!r}")
        return value
    if not isinstance(value, str):
        raise UsageError(f"{where} must be a string but was {value!r}")
    return value


def load_study(path) -> StudyConfig:
    """A `StudyConfig` from a TOML file: top-level ``system``, ``seeds`` (a count, ``a:b``
    or a list), ``duration``, ``step``, ``road_class``, ``speed_kmh``, ``band_hz``; a
    ``[grid]`` table of lists (``c_eq_off``, ``c_eq_on`` [N*s/m], ``time_constant`` [s],
    ``use_observer``, ``road_mode``; a list, one value, or ``{start, stop, num}``); a
    ``[refine]`` table (``combos``, ``points``). Anything else is an error naming it."""
    from cosim.car.road import ROAD_MODES
    from cosim.runs.spec import dimension_from_value, toml_load, parse_seeds
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such study file")
    data = toml_load(path)
    kw = {}
    for key, value in data.items():
        if key == "grid":
            if not isinstance(value, dict):
                raise UsageError(f"{path}: [grid] must be a table")
            for name, v in value.items():
                if name not in _GRID:
                    raise UsageError(f"{path}: unknown grid entry {name!r}; use "
                                     f"{', '.join(_GRID)}")
                values = dimension_from_value(name, v).values
                if not values:
                    raise UsageError(f"{path}: grid.{name} must be a list of values")
                kw[name] = tuple(_typed(f"grid.{name}", x, _GRID[name]) for x in values)
        elif key == "refine":
            if not isinstance(value, dict):
                raise UsageError(f"{path}: [refine] must be a table")
            for name, v in value.items():
                if name not in _REFINE:
                    raise UsageError(f"{path}: unknown refine entry {name!r}; use "
                                     f"{', '.join(_REFINE)}")
                kw[f"refine_{name}"] = _typed(f"refine.{name}", v, int)
        elif key == "seeds":
            kw["seeds"] = parse_seeds(value)
        elif key in _TOP:
            kw[key] = _typed(key, value, _TOP[key])
        else:
            raise UsageError(f"{path}: unknown entry {key!r}; use {', '.join(_TOP)}, "
                             "[grid] or [refine]")
    cfg = StudyConfig(**kw)
    for name in ("c_eq_off", "c_eq_on"):
        bad = [v for v in getattr(cfg, name) if not v > 0]
        if bad:
            raise UsageError(f"{path}: grid.{name} must be > 0 [N*s/m] but has {bad[0]!r}")
    if min(cfg.c_eq_on) <= max(cfg.c_eq_off):  # every pair of the grid is run
        raise UsageError(f"{path}: every grid.c_eq_on must be above every grid.c_eq_off (the "
                         f"damping at 1 A above that at 0 A; the grid runs every pair, and "
                         f"its refinement stays between them) but c_eq_on {min(cfg.c_eq_on)!r} "
                         f"<= c_eq_off {max(cfg.c_eq_off)!r} [N*s/m]")
    bad = [v for v in cfg.time_constant if not 0 <= v <= 10]
    if bad:
        raise UsageError(f"{path}: grid.time_constant must be in [0, 10] s but has {bad[0]!r}")
    bad = [v for v in cfg.road_mode if v not in ROAD_MODES]
    if bad:
        raise UsageError(f"{path}: grid.road_mode must be one of {', '.join(ROAD_MODES)} but "
                         f"has {bad[0]!r}")
    if not 0 < cfg.band_hz:
        raise UsageError(f"{path}: band_hz must be > 0 [Hz] but was {cfg.band_hz!r}")
    if cfg.refine_combos < 0 or cfg.refine_points < 1:
        raise UsageError(f"{path}: refine.combos must be >= 0 and refine.points >= 1 but were "
                         f"{cfg.refine_combos!r}, {cfg.refine_points!r}")
    return cfg


# ---------------------------------------------------------------------------- the runs
def damper_overrides(c_eq_off: float, c_eq_on: float, sigma_v: Optional[float] = None) -> dict:
    """``damper.<coefficient>`` overrides (all four dampers) whose equivalent damping at the
    passive car's RMS suspension velocity is ``c_eq_off`` at 0 A and ``c_eq_on`` at 1 A
    (`damper_fmu.physics.identify`, the shares, beta and delta of the shipped
    identification)."""
    from damper_fmu.physics import identify
    if sigma_v is None:
        from cosim.studies.damper_identification import suspension_velocity_rms
        sigma_v = suspension_velocity_rms()
    p = identify(sigma_v, c_eq_off=float(c_eq_off), c_eq_on=float(c_eq_on))
    return {f"damper.{k}": float(getattr(p, k)) for k in ("alpha_0", "alpha_1", "c_0", "c_1")}


def _base(cfg: StudyConfig, seed: int, road_mode: str) -> dict:
    return {"seed": seed, "duration": cfg.duration, "step": cfg.step,
            "road_class": cfg.road_class, "speed_kmh": cfg.speed_kmh, "road_mode": road_mode}


def point_specs(cfg: StudyConfig, point: tuple, seed: int, sigma_v: float) -> dict:
    """``{controller: run spec}`` of one point ``(time_constant, use_observer, road_mode,
    c_eq_off, c_eq_on)`` on one seed, passive included (the paper's passive car: viscous
    1800 N*s/m, on which none of the point's assumptions but the road acts)."""
    tc, obs, road, c_off, c_on = point
    out = {"passive": {"scenario": "passive", **_base(cfg, seed, road)}}
    for c in CONTROLLERS:
        out[c] = {"scenario": c, **_base(cfg, seed, road), "damper.time_constant": float(tc),
                  "controller.use_observer": bool(obs), **damper_overrides(c_off, c_on,
                                                                           sigma_v)}
    return out


def study_metrics(cfg: StudyConfig) -> tuple:
    """The run metrics the study reads: the RMS metrics of the targets, whole band and
    band-limited."""
    from cosim.car.metrics import band_metric_name
    names = [t["metric"] for t in paper_targets()]
    return tuple(dict.fromkeys(names + [band_metric_name(t["metric"], cfg.band_hz)
                                        for t in paper_targets() if t["banded"]]))


def _band_names(cfg: StudyConfig) -> tuple:
    from cosim.car.metrics import band_metric_name
    return tuple(band_metric_name(m, cfg.band_hz) for m in RMS_METRICS)


def study_system(cfg: StudyConfig, system=None) -> Path:
    """The SSP the study runs (``system``, else the study's own); FileNotFoundError, named,
    if it is missing."""
    system = Path(system or cfg.system)
    if not system.is_file():
        raise FileNotFoundError(f"{system}: no such system (mr-cosim build makes "
                                "fmus/FullVehicleNative.ssp)")
    return system


def run_points(cfg: StudyConfig, points: Sequence[tuple], seeds=None, out_dir=None,
               workers: Optional[int] = None, in_process: bool = False,
               progress: Optional[bool] = False, system=None,
               counts: Optional[dict] = None,
               scheduler: Optional[str] = None) -> Dict[tuple, dict]:
    """Run every point on every seed: ``{(point, controller, seed): metrics}``.

    Each run is a `cosim.runs.batch.Job` with the band metrics (``cfg.band_hz``); with
    ``out_dir`` the records are cached in ``out_dir/cache`` (`cosim.runs.cache.Cache`) and
    the runs that have one are not run again (``counts``, a dict, gets ``"computed"`` and
    ``"cached"`` added to). A failed run raises `cosim.errors.MrCosimError`
    naming it once the batch is done (its record stays in the cache). ``scheduler``: an
    existing dask scheduler's address instead of a local cluster of ``workers``."""
    from cosim.runs.batch import Batch, Job
    from cosim.studies.damper_identification import suspension_velocity_rms
    from cosim.errors import MrCosimError
    from cosim.runs.cache import Cache
    from cosim.runs.spec import normalise_spec, run_key, validate

    system = study_system(cfg, system)
    seeds = tuple(cfg.seeds if seeds is None else seeds)
    sigma_v = suspension_velocity_rms()
    wanted = {}  # (point, controller, seed) -> spec
    for point in points:
        for seed in seeds:
            for c, spec in point_specs(cfg, point, seed, sigma_v).items():
                wanted[point, c, seed] = normalise_spec(spec)
    batch = Batch(system, workers=workers, scheduler=scheduler, in_process=in_process,
                  cache=Cache(out_dir) if out_dir is not None else None)
    keys = {k: run_key(s, batch.sha, cfg.band_hz) for k, s in wanted.items()}
    band_names = _band_names(cfg)
    records, todo = {}, {}
    for k, spec in wanted.items():
        key = keys[k]
        if key in records or key in todo:
            continue
        rec = None
        if batch.cache is not None:
            rec, _problem = batch.cache.read(key, batch.sha, complete=True)
            if rec is not None and rec["status"] == "ok" \
                    and not all(n in rec["metrics"] for n in band_names):
                rec = None
        if rec is not None:
            records[key] = rec
        else:
            todo[key] = Job(spec, key=key, band_hz=cfg.band_hz)
    if counts is not None:
        counts["computed"] = counts.get("computed", 0) + len(todo)
        counts["cached"] = counts.get("cached", 0) + len(records)
    if todo:
        validate([j.spec for j in todo.values()], system)

        def keep(job, record):
            records[job.key] = record
        with batch:
            batch.run(list(todo.values()), on_record=keep, progress=progress, desc="inverse")
    failed = [r for r in records.values() if r.get("status") != "ok"]
    if failed:
        raise MrCosimError(f"{len(failed)} run(s) failed, the first {failed[0]['params']}: "
                           f"{failed[0].get('error')}")
    return {k: records[keys[k]]["metrics"] for k in wanted}


# ---------------------------------------------------------------------------- analysis
def judge(cfg: StudyConfig, point: tuple, metrics: dict, seeds=None) -> dict:
    """One point in every band: ``{band: {"targets": {name: [mean, std]}, "fits": [names],
    "score": max over targets of spread_score}}`` from the runs' metrics."""
    from cosim.car.metrics import band_metric_name
    seeds = tuple(cfg.seeds if seeds is None else seeds)
    out = {}
    for band in cfg.bands:
        targets, fits, scores = {}, [], []
        for t in paper_targets():
            name = t["metric"] if band == FULL or not t["banded"] else \
                band_metric_name(t["metric"], cfg.band_hz)
            mean, std = reduction_stats([metrics[point, t["controller"], s][name] for s in seeds],
                                        [metrics[point, "passive", s][name] for s in seeds])
            targets[t["name"]] = [mean, std]
            if within_spread(mean, std, t["paper"]):
                fits.append(t["name"])
            scores.append(spread_score(mean, std, t["paper"]))
        out[band] = {"targets": targets, "fits": fits, "score": max(scores)}
    return out


def _refined_axis(values: Sequence[float], best: float, n: int) -> list:
    """``n`` points from the best value's lower to its upper neighbour on the coarse axis
    (one spacing beyond an end of it), positive only."""
    vs = sorted(values)
    if len(vs) < 2 or n < 2:
        return [best]
    i = vs.index(best)
    lo = vs[i - 1] if i > 0 else best - (vs[1] - vs[0])
    hi = vs[i + 1] if i < len(vs) - 1 else best + (vs[-1] - vs[-2])
    return [float(f"{v:.12g}") for v in np.linspace(lo, hi, n) if v > 0]


def refinement(cfg: StudyConfig, judged: Dict[tuple, dict]) -> list:
    """The refined points: for the ``refine_combos`` discrete combinations whose best point
    (the smallest score over points and bands) came closest, a ``refine_points`` squared
    grid from neighbour to neighbour of that point; c_eq(1 A) above c_eq(0 A)."""
    best = {}
    for point, j in judged.items():
        score = min(j[b]["score"] for b in cfg.bands)
        combo = point[:3]
        if combo not in best or score < best[combo][0]:
            best[combo] = (score, point)
    ranked = sorted(best.values(), key=lambda sp: (sp[0], sp[1][:3]))[:cfg.refine_combos]
    out = []
    for _score, point in ranked:
        for off in _refined_axis(cfg.c_eq_off, point[3], cfg.refine_points):
            for on in _refined_axis(cfg.c_eq_on, point[4], cfg.refine_points):
                p = point[:3] + (off, on)
                if on > off and p not in judged and p not in out:
                    out.append(p)
    return out


def _label(name: str, value) -> str:
    if name == "time_constant":
        return "no current lag" if value == 0 else f"a {value * 1e3:g} ms current lag"
    if name == "use_observer":
        return "the observer" if value else "ideal signals"
    if name == "road_mode":
        return f"{value} road tracks"
    return "the whole band" if value == FULL else f"the band {value}"


#: The decimals of the reductions [%] each point keeps in the JSON (the decisions are made
#: on the unrounded numbers and kept as they were made).
POINT_DECIMALS = 2


def _r(x, n=POINT_DECIMALS):
    return round(x, n) if math.isfinite(x) else None


def _point_doc(point, stage, j) -> dict:
    """A point in the JSON: ``{"point": [time_constant, use_observer, road_mode, c_eq_off,
    c_eq_on], "stage", band: {"r": [[mean, std] per target, in the targets' order], "fits":
    [indices of the targets it fits], "score"}}``."""
    names = [t["name"] for t in paper_targets()]
    out = {"point": list(point), "stage": stage}
    for b, v in j.items():
        out[b] = {"r": [[_r(v["targets"][n][0]), _r(v["targets"][n][1])] for n in names],
                  "fits": [names.index(n) for n in v["fits"]], "score": _r(v["score"])}
    return out


def point_targets(doc: dict, p: dict, band: str) -> dict:
    """``{target name: [mean, std]}`` of a point of the JSON in ``band``."""
    return {t["name"]: r for t, r in zip(doc["targets"], p[band]["r"])}


def analyse(cfg: StudyConfig, judged: Dict[tuple, dict]) -> dict:
    """The study's findings from the judged points: the best point per combination and band,
    per assumption whether any point fits, and the statement (`statement_lines`)."""
    targets = paper_targets()
    combos = []
    for combo in cfg.combos():
        for band in cfg.bands:
            pts = [p for p in judged if p[:3] == combo]
            fit = [p for p in pts if len(judged[p][band]["fits"]) == len(targets)]
            best = min(pts, key=lambda p: (judged[p][band]["score"], p))
            most = max(pts, key=lambda p: (len(judged[p][band]["fits"]),
                                           -judged[p][band]["score"]))
            combos.append({**dict(zip(DISCRETE, combo)), "band": band, "n_points": len(pts),
                           "n_fit": len(fit), "fit": [list(p[3:]) for p in sorted(fit)],
                           "most": {"c_eq_off": most[3], "c_eq_on": most[4],
                                    "fits": judged[most][band]["fits"]},
                           "best": {"c_eq_off": best[3], "c_eq_on": best[4],
                                    "score": judged[best][band]["score"],
                                    "fits": judged[best][band]["fits"],
                                    "targets": judged[best][band]["targets"]}})
    assumptions = []
    dims = [(n, getattr(cfg, n)) for n in DISCRETE] + [("band", cfg.bands)]
    for name, values in dims:
        for value in values:
            cells = [(p, b) for p in judged for b in cfg.bands
                     if (p[DISCRETE.index(name)] if name != "band" else b) == value]
            n_fit = sum(len(judged[p][b]["fits"]) == len(targets) for p, b in cells)
            per_target = {}
            for t in targets:
                closest = min(cells, key=lambda pb: (spread_score(
                    *judged[pb[0]][pb[1]]["targets"][t["name"]], t["paper"]), pb))
                mean, std = judged[closest[0]][closest[1]]["targets"][t["name"]]
                per_target[t["name"]] = {
                    "n_fit": sum(t["name"] in judged[p][b]["fits"] for p, b in cells),
                    "closest": {"point": list(closest[0]), "band": closest[1],
                                "mean": mean, "std": std}}
            assumptions.append({"name": name, "value": value, "label": _label(name, value),
                                "n_cells": len(cells), "n_fit": n_fit,
                                "targets": per_target})
    apart = []
    for band in cfg.bands:
        reached = [t["name"] for t in targets
                   if any(t["name"] in judged[p][band]["fits"] for p in judged)]
        pairs = [[a, b] for a, b in itertools.combinations(reached, 2)
                 if not any(a in judged[p][band]["fits"] and b in judged[p][band]["fits"]
                            for p in judged)]
        most = max(len(judged[p][band]["fits"]) for p in judged)
        apart.append({"band": band, "reached": reached, "never_together": pairs,
                      "most_fit": most, "shape": shape(judged, band)})
    return {"combos": combos, "assumptions": assumptions, "bands": apart}


#: `shape` looks at the points whose heave reduction is at least this [%] (the ratios of
#: smaller ones say nothing).
SHAPE_MIN_HEAVE = 5.0


def shape(judged: Dict[tuple, dict], band: str) -> dict:
    """The shape of the table: pitch and roll reductions over the heave reduction, for both
    controllers, as the paper has them and as the points have them (median, smallest and
    largest over the points whose heave reduction is at least `SHAPE_MIN_HEAVE`)."""
    paper = {t["name"]: t["paper"] for t in paper_targets()}
    out = {}
    for m in ("pitch_acc_rms", "roll_acc_rms"):
        ratios, ours = [], []
        for c in CONTROLLERS:
            ratios.append(paper[f"{c} {m}"] / paper[f"{c} body_acc_rms"])
            for j in judged.values():
                heave = j[band]["targets"][f"{c} body_acc_rms"][0]
                if heave >= SHAPE_MIN_HEAVE:
                    ours.append(j[band]["targets"][f"{c} {m}"][0] / heave)
        out[m] = {"paper": [min(ratios), max(ratios)], "n": len(ours),
                  **({"median": float(np.median(ours)), "min": min(ours), "max": max(ours)}
                     if ours else {})}
    return out


def statement_lines(doc: dict) -> List[str]:
    """The study's conclusion, one Markdown bullet per finding, from its JSON (``doc``)."""
    targets = {t["name"]: t["paper"] for t in doc["targets"]}
    n = len(targets)
    lines = []
    cells = sum(c["n_points"] for c in doc["combos"])
    fit = [c for c in doc["combos"] if c["n_fit"]]
    n_fit = sum(c["n_fit"] for c in doc["combos"])
    if fit:
        lines.append(f"- **{n_fit} of {cells}** (point, band) cells reproduce all {n} of the "
                     f"paper's figures within the seed-to-seed spread, in {len(fit)} of "
                     f"{len(doc['combos'])} combinations of the discrete assumptions:")
        for c in fit:
            pairs = ", ".join(f"{a:g}/{b:g}" for a, b in c["fit"])
            lines.append(f"  - {_combo_text(c)}: c_eq(0 A)/c_eq(1 A) = {pairs} N*s/m")
    else:
        best = min(doc["combos"], key=lambda c: c["best"]["score"])
        worst = [t for t in targets if t not in best["best"]["fits"]]
        lines.append(f"- **No** (point, band) cell of the {cells} reproduces all {n} of the "
                     f"paper's figures within the seed-to-seed spread. The closest, "
                     f"{_combo_text(best)} at {best['best']['c_eq_off']:g}/"
                     f"{best['best']['c_eq_on']:g} N*s/m, fits {len(best['best']['fits'])} "
                     f"of {n}; it misses {', '.join(worst)}.")
    for b in doc.get("bands", ()):
        unreached = [t for t in targets if t not in b["reached"]]
        text = (f"- In {_label('band', b['band'])} a cell fits at most {b['most_fit']} of "
                f"{n}" + (f"; no cell reaches {', '.join(unreached)}" if unreached else
                          "; every figure is reached by some cell"))
        if b["never_together"]:
            text += ("; never reached together: "
                     + "; ".join(f"{x} with {y}" for x, y in b["never_together"]))
        lines.append(text + ".")
        sh = b["shape"]
        if all(sh[m]["n"] for m in sh):
            lines.append(
                f"  The shape of the table in {_label('band', b['band'])}: the pitch reduction "
                f"is {_ratio(sh['pitch_acc_rms'])} times the heave reduction and the roll "
                f"reduction {_ratio(sh['roll_acc_rms'])} times, over the "
                f"{sh['pitch_acc_rms']['n']} (point, controller) pairs whose heave "
                f"reduction is at least {SHAPE_MIN_HEAVE:g} %; the paper's: "
                f"{_paper_ratio(sh['pitch_acc_rms'])} and {_paper_ratio(sh['roll_acc_rms'])}.")
    cannot = [a for a in doc["assumptions"] if a["n_fit"] == 0]
    can = [a for a in doc["assumptions"] if a["n_fit"] > 0]
    if can:
        lines.append("- Can reproduce the table (some point of the grid fits all "
                     f"{n}): " + "; ".join(f"{a['label']} ({a['n_fit']} of {a['n_cells']} "
                                            "cells)" for a in can) + ".")
    for a in cannot:
        never = [(t, v) for t, v in a["targets"].items() if v["n_fit"] == 0]
        why = "; ".join(f"{t} (paper {targets[t]:+.1f} %, closest {v['closest']['mean']:+.1f} "
                        f"± {v['closest']['std']:.1f} %)" for t, v in never)
        lines.append(f"- **Cannot**, whatever the rest: {a['label']} (no cell of "
                     f"{a['n_cells']} fits all {n})"
                     + (f"; no cell reaches {why}" if never else
                        "; each figure is reached somewhere, never all together") + ".")
    return lines


def _ratio(r: dict) -> str:
    return f"{r['median']:.2f} (median; {r['min']:.2f} to {r['max']:.2f})"


def _paper_ratio(r: dict) -> str:
    lo, hi = r["paper"]
    return f"{lo:.2f} to {hi:.2f}" if f"{lo:.2f}" != f"{hi:.2f}" else f"{lo:.2f}"


def _combo_text(c: dict) -> str:
    return (f"{_label('time_constant', c['time_constant'])}, "
            f"{_label('use_observer', c['use_observer'])}, "
            f"{_label('road_mode', c['road_mode'])}, {_label('band', c['band'])}")


# ---------------------------------------------------------------------------- the study
def run_study(cfg: StudyConfig, out_dir, workers: Optional[int] = None,
              progress: Optional[bool] = None, system=None, log=print,
              scheduler: Optional[str] = None) -> dict:
    """The coarse grid, then the refinement: the study's JSON document; on a local dask
    cluster of ``workers``, or on the existing one at ``scheduler``."""
    started = _time.perf_counter()
    coarse = [combo + pair for combo in cfg.combos()
              for pair in itertools.product(cfg.c_eq_off, cfg.c_eq_on)]
    log(f"inverse: coarse grid, {len(coarse)} points x {len(cfg.seeds)} seeds")
    counts = {}
    metrics = run_points(cfg, coarse, out_dir=out_dir, workers=workers, progress=progress,
                         system=system, counts=counts, scheduler=scheduler)
    judged = {p: judge(cfg, p, metrics) for p in coarse}
    stages = {p: "coarse" for p in coarse}
    fine = refinement(cfg, judged)
    if fine:
        log(f"inverse: refinement, {len(fine)} points x {len(cfg.seeds)} seeds")
        metrics.update(run_points(cfg, fine, out_dir=out_dir, workers=workers,
                                  progress=progress, system=system, counts=counts,
                                  scheduler=scheduler))
        judged.update({p: judge(cfg, p, metrics) for p in fine})
        stages.update({p: "refined" for p in fine})
    found = analyse(cfg, judged)
    best = min(judged, key=lambda p: (min(judged[p][b]["score"] for b in cfg.bands), p))
    checks = [tuple(cfg.stated)] if tuple(cfg.stated) in judged else []
    if best not in checks:
        checks.append(best)
    used = study_metrics(cfg)
    check_runs = [{"point": list(p), "runs": {c: {str(s): {k: metrics[p, c, s][k] for k in used}
                                                  for s in cfg.seeds}
                                              for c in ("passive",) + CONTROLLERS}}
                  for p in checks]
    n_runs = len({(p[2], s) for p in judged for s in cfg.seeds}) + \
        len(judged) * len(CONTROLLERS) * len(cfg.seeds)
    from cosim.runs.cluster import default_workers
    doc = {"what": "an exploration of the inputs the paper leaves open; not the shipped "
                   "configuration",
           "workers": workers or default_workers(),
           **({"scheduler": scheduler} if scheduler else {}),
           "n_points": {"coarse": len(coarse), "refined": len(fine)},
           "settings": {"system": Path(system or cfg.system).name, "seeds": list(cfg.seeds),
                        "duration": cfg.duration, "step": cfg.step,
                        "road_class": cfg.road_class, "speed_kmh": cfg.speed_kmh,
                        "band_hz": cfg.band_hz, "bands": list(cfg.bands),
                        "grid": {n: list(getattr(cfg, n)) for n in _GRID},
                        "refine": {"combos": cfg.refine_combos, "points": cfg.refine_points},
                        "criterion": "|mean - paper| <= std over the seeds, every target"},
           "targets": paper_targets(), "n_runs": n_runs, "n_computed": counts["computed"],
           "wall_time_s": _time.perf_counter() - started,
           "points": [_point_doc(p, stages[p], judged[p]) for p in judged],
           **_rounded(found), "check_runs": check_runs}
    doc["statement"] = statement_lines(doc)
    return doc


def _rounded(found: dict) -> dict:
    def walk(x):
        if isinstance(x, float):
            return round(x, 4) if math.isfinite(x) else None
        if isinstance(x, dict):
            return {k: walk(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [walk(v) for v in x]
        return x
    return walk(found)
