"""Reproduce the paper's evaluation: passive, skyhook and combined on the same roads.

``mr-cosim compare`` runs the three scenarios on N road realisations (seeds), each
controller on the same road, and reports every metric as mean and standard deviation over
the seeds beside the paper's numbers, the reductions against passive, and the paired
difference combined minus skyhook on the same road (the only meaningful comparison between
two controllers: one 20 s realisation moves the RMS reductions by a few points).
"""
from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from cosim.errors import UsageError
from cosim.car.metrics import BAND_HZ, METRIC_NAMES

CONTROLLERS = ("passive", "skyhook", "combined")

#: The paper's Sec. V.A. The combined controller's pitch RMS is printed as "1.4083"; its
#: stated reduction of 37.01 % from 0.7099 gives 0.4472 (typo: 1.4083 is the skyhook roll RMS).
PAPER = {
    "passive": {"body_acc_rms": 1.0059, "body_acc_peak": 3.4447, "pitch_acc_rms": 0.7099,
                "pitch_acc_peak": 2.5398, "roll_acc_rms": 1.6228, "roll_acc_peak": 5.5023},
    "skyhook": {"body_acc_rms": 0.8062, "body_acc_peak": 3.0844, "pitch_acc_rms": 0.4690,
                "pitch_acc_peak": 2.0699, "roll_acc_rms": 1.4083, "roll_acc_peak": 5.0529},
    "combined": {"body_acc_rms": 0.7825, "body_acc_peak": 3.0162, "pitch_acc_rms": 0.4472,
                 "pitch_acc_peak": 1.9235, "roll_acc_rms": 1.3694, "roll_acc_peak": 4.8861},
    "reductions_vs_passive_percent": {
        "skyhook": {"body_acc_rms": 19.85, "body_acc_peak": 10.46, "pitch_acc_rms": 33.93,
                    "pitch_acc_peak": 18.49, "roll_acc_rms": 13.22, "roll_acc_peak": 8.17},
        "combined": {"body_acc_rms": 22.21, "body_acc_peak": 12.44, "pitch_acc_rms": 37.01,
                     "pitch_acc_peak": 24.27, "roll_acc_rms": 15.61, "roll_acc_peak": 11.20},
    },
    "notes": {
        "tyre_load_rms": "combined vs passive: deteriorated by 21 % (Sec. V.B, right front)",
        "susp_travel_peak": "semi-active larger than passive, at most 7 cm (Sec. V.B)",
    },
}

UNITS = {"body_acc_rms": "m/s^2", "body_acc_peak": "m/s^2", "pitch_acc_rms": "rad/s^2",
         "pitch_acc_peak": "rad/s^2", "roll_acc_rms": "rad/s^2", "roll_acc_peak": "rad/s^2",
         "susp_travel_peak": "m", "tyre_load_rms": "N"}

#: The paper's typos and unclear points, with what this project decided.
PAPER_ERRATA = (
    ("Sec. V.A: combined pitch RMS \"1.4083 rad/s^2\"",
     "its stated 37.01 % reduction from 0.7099 gives 0.4472; 1.4083 is the skyhook roll RMS"),
    ("Eq. (13), last branch: |l_f theta| >= b_f/2 phi with phi < 0",
     "always true as printed; needs |b_f/2 phi| (the arc length), which we use"),
    ("Eq. (13): I = 0", "the mixing rules use I_min; we use I_min (0 A by default)"),
    ("Sec. IV.B: \"leans forward and right\" compresses the left front",
     "eq. (13) compresses the left front for theta < 0 and phi < 0, i.e. nose down and left "
     "side down; the text's \"right\" should be \"left\" (the equations are followed)"),
    ("Eq. (10): q' = -2 pi n1 q + 2 pi sqrt(G0 mu) w",
     "dimensionally incomplete; we use q' = -2 pi n1 v q + 2 pi n0 sqrt(G0 v) w "
     "(n0 = 0.1, n1 = 0.01 cycle/m), whose spectrum is ISO 8608's (tested)"),
    ("Sec. II.C: b_f, b_r \"wheelbases\"", "they are the front and rear track widths"),
    ("Sec. II.C: l_f \"distance ... to the vehicle\"", "the distances from the centre of "
     "gravity to the front and rear axles"),
    ("Sec. III: \"from 0.0 A to 1.0 A with increment of 3.0 A\"",
     "garbled; Fig. 3 is redrawn for 0 to 1 A in 0.25 A steps"),
    ("Sec. V.A: \"The mean square (RMS) values\"", "root mean square"),
    ("Sec. III: no coefficients of eq. (11)", "identified from the paper's 1200 / 2700 N*s/m "
     "optimal range (docs/equations.md)"),
)


@dataclass
class CompareResult:
    seeds: tuple
    settings: dict
    runs: dict  # controller -> list of metric dicts, one per seed
    psd: dict = field(default_factory=dict)  # controller -> {signal: (f, mean psd)}
    example: dict = field(default_factory=dict)  # controller -> time series of the 1st seed
    band: dict = field(default_factory=dict)  # controller -> per-seed RMS below BAND_HZ

    def stats(self, controller: str, names=METRIC_NAMES) -> dict:
        return {m: _mean_std([r[m] for r in self.runs[controller]]) for m in names}

    @property
    def comfort_names(self) -> tuple:
        """The ISO 2631-1 figures (`cosim.car.comfort.HEADLINE`) that every run has."""
        from cosim.car.comfort import HEADLINE
        return tuple(m for m in HEADLINE
                     if all(m in r for rows in self.runs.values() for r in rows))

    def reduction(self, controller: str, names=METRIC_NAMES) -> dict:
        """Per-seed reduction against passive on the same road [%], mean and std."""
        out = {}
        for m in names:
            ratios = [100.0 * (1.0 - c[m] / p[m])
                      for c, p in zip(self.runs[controller], self.runs["passive"])]
            out[m] = _mean_std(ratios)
        return out

    def paired(self, a: str = "combined", b: str = "skyhook", names=METRIC_NAMES) -> dict:
        """Paired difference a - b on the same road, mean and std over seeds."""
        return {m: _mean_std([x[m] - y[m] for x, y in zip(self.runs[a], self.runs[b])])
                for m in names}

    def band_stats(self) -> dict:
        """RMS below BAND_HZ per controller, and its reduction against passive [%]."""
        out = {}
        for c, rows in self.band.items():
            out[c] = {k: _mean_std([r[k] for r in rows]) for k in BAND_NAMES.values()}
            if c != "passive" and "passive" in self.band:
                for k in BAND_NAMES.values():
                    out[c][k + "_reduction_percent"] = _mean_std(
                        [100.0 * (1 - r[k] / p[k]) for r, p in zip(rows, self.band["passive"])])
        return out

    def to_json(self) -> dict:
        return {
            "paper": PAPER,
            "controllers": {c: self.stats(c) for c in CONTROLLERS},
            "paired_combined_minus_skyhook": self.paired(),
            "reductions_vs_passive_percent": {c: self.reduction(c)
                                              for c in ("skyhook", "combined")},
            "band_limited": {"band_hz": BAND_HZ, **self.band_stats()},
            "comfort_iso2631": self._comfort_json(),
            "seeds": list(self.seeds),
            "settings": self.settings,
        }


    def _comfort_json(self) -> dict:
        from cosim.car.comfort import UNITS as COMFORT_UNITS
        names = self.comfort_names
        if not names:
            return {}
        return {"units": {m: COMFORT_UNITS[m] for m in names},
                "controllers": {c: self.stats(c, names) for c in CONTROLLERS},
                "paired_combined_minus_skyhook": self.paired(names=names),
                "reductions_vs_passive_percent": {c: self.reduction(c, names)
                                                  for c in ("skyhook", "combined")}}


def _mean_std(values) -> dict:
    x = np.asarray(values, dtype=float)
    return {"mean": float(np.mean(x)), "std": float(np.std(x, ddof=1)) if len(x) > 1 else 0.0}


#: The body modes' band is `cosim.car.metrics.BAND_HZ`: RMS of the accelerations below it, from
#: the Welch PSD (`cosim.car.metrics.band_rms`).
BAND_NAMES = {"vehicle.a_g": "body_acc_rms_0_3hz", "vehicle.alpha_theta": "pitch_acc_rms_0_3hz",
              "vehicle.alpha_phi": "roll_acc_rms_0_3hz"}

EXAMPLE_SIGNALS = ("vehicle.a_g", "vehicle.z_g", "vehicle.theta", "vehicle.phi",
                   "vehicle.alpha_theta", "vehicle.alpha_phi", "vehicle.defl_FR",
                   "vehicle.tyre_load_dyn_FR", "controller.I_cmd_FR")
PSD_SIGNALS = ("vehicle.a_g", "vehicle.alpha_theta", "vehicle.alpha_phi")


def compare(system, seeds=None, duration: float = 20.0, step: float = 0.001,
            road_class: Optional[str] = None, speed_kmh: Optional[float] = None,
            road_mode: Optional[str] = None,
            parameters=None, algorithm: str = "gauss-seidel", progress=None,
            controllers=CONTROLLERS, out_dir=None) -> CompareResult:
    """Run the controllers on ``seeds`` roads (an int: seeds 1..N; or a sequence of seeds;
    None: 5, or 1 on a system with its road inside).

    The runs (seeds x controllers, each a run spec of `cosim.runs.spec`) go through the
    batch runner (`cosim.runs.batch.Batch`) in this process; a run that fails raises its own
    exception. ``progress``: a bar over the runs (None: on an interactive terminal).
    ``out_dir``: held by this comparison alone (`cosim.engine.lifecycle.OutputFolder`), and each
    run's record (its spec, status and metrics; `cosim.runs.cache.Cache`) is written to
    ``out_dir/cache`` as it finishes, so that an interrupt keeps the runs done.
    ``road_class``, ``speed_kmh``, ``road_mode``: the generated roads' (None: D, 40 km/h,
    delayed); a system with its road inside (a RoadPlayback FMU) takes none of them and
    one seed (every seed is the same road)."""

    from cosim.runs.batch import Batch, Job
    from cosim.car.metrics import band_rms_from_psd, welch_psd

    from cosim.engine.ssp import open_system
    with open_system(system, check=False) as sysd:
        road_inside = not sysd.inputs  # a RoadPlayback FMU plays the system's own road
    if seeds is None:
        seeds = 1 if road_inside else 5
    seed_list = tuple(range(1, int(seeds) + 1)) if isinstance(seeds, int) else tuple(seeds)
    if not seed_list:
        raise UsageError(f"seeds must be at least 1 but was {seeds!r}")
    given = [f"{name} (--{name.replace('_', '-')})" for name, value in
             (("road_class", road_class), ("speed_kmh", speed_kmh), ("road_mode", road_mode))
             if value is not None]
    if road_inside and given:
        raise UsageError(f"{', '.join(given)}: {system} has its road inside it (a RoadPlayback "
                         "FMU, no road inputs), which no road option changes; leave them out, "
                         "or give a system that takes its road as inputs (fmus/FullVehicle.ssp)")
    road_class = "D" if road_class is None else road_class
    speed_kmh = 40.0 if speed_kmh is None else speed_kmh
    road_mode = "delayed" if road_mode is None else road_mode
    if road_inside and len(seed_list) > 1:
        raise UsageError(f"seeds (--seeds) must be 1 for {system}: its road is inside it (a "
                         f"RoadPlayback FMU, no road inputs), so every seed is the same road "
                         f"and {len(seed_list)} seeds would be {len(seed_list)} copies of one "
                         "run (± 0); give --seeds 1, or a system that takes its road as "
                         "inputs (fmus/FullVehicle.ssp) for several roads")
    jobs = [Job({"scenario": c, "seed": seed, "road_class": road_class,
                 "speed_kmh": speed_kmh, "duration": duration, "step": step,
                 "road_mode": road_mode, "algorithm": algorithm, **dict(parameters or {})},
                record=EXAMPLE_SIGNALS if i == 0 else PSD_SIGNALS)
            for i, seed in enumerate(seed_list) for c in controllers]
    spectra = {}  # (controller, seed) -> {signal: (f, psd)}
    example = {}

    def reduce(job, record):  # the series of a run -> its spectra; the first seed's kept
        data = record.pop("series")
        c, seed = job.spec["scenario"], job.spec["seed"]
        if job.record == EXAMPLE_SIGNALS:
            example[c] = data
        spectra[c, seed] = {s: welch_psd(data[s], step) for s in PSD_SIGNALS}

    from cosim.engine.lifecycle import OutputFolder
    from cosim.runs.cache import Cache
    with contextlib.ExitStack() as stack:
        cache = None
        if out_dir is not None:
            stack.enter_context(OutputFolder(out_dir, command="mr-cosim compare"))
            cache = Cache(out_dir)
        with Batch(system, in_process=True, errors="raise", cache=cache) as batch:
            records = batch.run(jobs, on_record=reduce, progress=progress, desc="compare")
    runs = {c: [] for c in controllers}
    band = {c: [] for c in controllers}
    psd_sum = {c: {s: None for s in PSD_SIGNALS} for c in controllers}
    freqs = None
    for job, record in zip(jobs, records):  # in the order of the seeds: the same sums
        c, seed = job.spec["scenario"], job.spec["seed"]
        runs[c].append(record["metrics"])
        band_rms = {}
        for s in PSD_SIGNALS:
            f, p = spectra[c, seed][s]
            freqs = f
            psd_sum[c][s] = p if psd_sum[c][s] is None else psd_sum[c][s] + p
            band_rms[BAND_NAMES[s]] = band_rms_from_psd(f, p, BAND_HZ)
        band[c].append(band_rms)
    psd = {c: {s: (freqs, psd_sum[c][s] / len(seed_list)) for s in PSD_SIGNALS}
           for c in controllers}
    settings = {"duration": duration, "step": step, "road_class": road_class,
                "speed_kmh": speed_kmh, "road_mode": road_mode, "algorithm": algorithm,
                "parameters": dict(parameters or {}), "system": str(system)}
    if road_inside:  # none of the road's settings was used
        settings.update(road_class=None, speed_kmh=None, road_mode=None, road_inside=True)
    return CompareResult(seed_list, settings, runs, psd, example, band)


# ---------------------------------------------------------------------------- the report
def _fmt(stat: dict, digits: int = 4) -> str:
    return f"{stat['mean']:.{digits}g} ± {stat['std']:.2g}"


def markdown_table(result: CompareResult) -> str:
    """The comparison table: the paper, then ours (mean ± std over seeds)."""
    n = len(result.seeds)
    rows = ["| metric | unit | paper passive | paper skyhook | paper combined | passive | "
            "skyhook | combined | skyhook vs passive [%] | combined vs passive [%] | "
            "combined − skyhook (paired) |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    stats = {c: result.stats(c) for c in CONTROLLERS}
    red = {c: result.reduction(c) for c in ("skyhook", "combined")}
    paired = result.paired()
    paper_red = PAPER["reductions_vs_passive_percent"]
    for m in METRIC_NAMES:
        paper = [PAPER[c].get(m) for c in CONTROLLERS]
        paper_txt = [f"{v:.4g}" if v is not None else "–" for v in paper]
        reds = []
        for c in ("skyhook", "combined"):
            ours = f"{red[c][m]['mean']:+.1f} ± {red[c][m]['std']:.1f}"
            theirs = paper_red[c].get(m)
            reds.append(ours + (f" (paper {theirs:+.1f})" if theirs is not None else ""))
        rows.append(f"| {m} | {UNITS[m]} | " + " | ".join(paper_txt) + " | "
                    + " | ".join(_fmt(stats[c][m]) for c in CONTROLLERS) + " | "
                    + " | ".join(reds) + f" | {paired[m]['mean']:+.3g} ± {paired[m]['std']:.2g} |")
    rows.append("")
    if result.settings.get("road_inside"):
        over = ("Ours: one run per controller on the road inside the system (a RoadPlayback "
                "FMU plays its own recorded road: every seed is the same road, so there is no "
                "spread over roads, ± 0)")
    else:
        over = (f"Ours: mean ± standard deviation over {n} road realisations (seeds "
                f"{', '.join(map(str, result.seeds))})")
    rows.append(over + "; reductions are positive when the controller is better than "
                "passive, paired on the same road. The paper reports one 20 s realisation; "
                "its reductions are printed as reductions.")
    return "\n".join(rows)


def comfort_table(result: CompareResult) -> str:
    """The ISO 2631-1 table beside the paper's unweighted one: frequency-weighted RMS, VDV,
    crest factor and MTVV (`cosim.car.comfort`), mean ± std over the seeds, the reductions
    against passive and the paired combined − skyhook. Empty when the runs have none."""
    from cosim.car.comfort import UNITS as COMFORT_UNITS
    names = result.comfort_names
    if not names:
        return ""
    stats = {c: result.stats(c, names) for c in CONTROLLERS}
    red = {c: result.reduction(c, names) for c in ("skyhook", "combined")}
    paired = result.paired(names=names)
    rows = ["| ISO 2631-1 figure | unit | passive | skyhook | combined | skyhook vs passive [%] | "
            "combined vs passive [%] | combined − skyhook (paired) |",
            "|---|---|---|---|---|---|---|---|"]
    for m in names:
        rows.append(f"| {m} | {COMFORT_UNITS[m]} | "
                    + " | ".join(_fmt(stats[c][m]) for c in CONTROLLERS) + " | "
                    + " | ".join(f"{red[c][m]['mean']:+.1f} ± {red[c][m]['std']:.1f}"
                                 for c in ("skyhook", "combined"))
                    + f" | {paired[m]['mean']:+.3g} ± {paired[m]['std']:.2g} |")
    rows += ["", "Wk weights the body heave at the centre of gravity, We the pitch and roll "
             "accelerations (ISO 2631-1 Table 3 and Annex A; `cosim.car.comfort`); VDV in "
             "m/s^1.75 (rad/s^1.75), the crest factor is the peak over the weighted RMS, "
             "MTVV the largest 1 s running RMS. The paper gives no weighted figures."]
    return "\n".join(rows)


def write_report(result: CompareResult, out_dir: Path, command: str = "", evidence=None,
                 convergence=None, format: str = "png", dpi: float = 150) -> dict:
    """``report.md``, ``compare.json`` and the figures (``format`` "png", "svg" or "pdf",
    at ``dpi``) into ``out_dir``; returns the paths."""
    from cosim.figures import compare as compare_plots
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = compare_plots.write_figures(result, out_dir, format=format, dpi=dpi)
    lines = ["# The paper's evaluation, reproduced", ""]
    if command:
        lines += [f"Made by `{command}`.", ""]
    s = result.settings
    road = ("The road inside the system (a RoadPlayback FMU; every seed is the same road)"
            if s.get("road_inside") else
            f"ISO 8608 class {s['road_class']}, {s['speed_kmh']:g} km/h")
    tracks = "" if s.get("road_inside") else f", rear wheels: {s['road_mode']} tracks"
    lines += [f"{road}, {s['duration']:g} s per run, communication step "
              f"{s['step'] * 1e3:g} ms ({s['algorithm']}){tracks}.", "",
              markdown_table(result), ""]
    weighted = comfort_table(result)
    if weighted:
        lines += ["## Ride comfort as ISO 2631-1 weighs it", "", weighted, ""]
    band = result.band_stats()
    lines += ["## Where the body modes are: RMS below 3 Hz", "",
              "| metric | passive | skyhook | combined | skyhook vs passive [%] | "
              "combined vs passive [%] |", "|---|---|---|---|---|---|"]
    for key in BAND_NAMES.values():
        lines.append(f"| {key} | " + " | ".join(_fmt(band[c][key]) for c in CONTROLLERS) + " | "
                     + " | ".join(f"{band[c][key + '_reduction_percent']['mean']:+.1f} ± "
                                  f"{band[c][key + '_reduction_percent']['std']:.1f}"
                                  for c in ("skyhook", "combined")) + " |")
    lines.append("")
    if evidence:
        lines += ["## Why our numbers differ from the paper's: one change at a time", "",
                  evidence_table(evidence), ""]
    if convergence:
        lines += ["## Co-simulation against the monolithic reference", "",
                  convergence_table(convergence), ""]
    lines += ["## Figures", ""]
    for key, path in figures.items():
        lines.append(f"![{key}]({path.name})")
    lines += ["", "## Typos and unclear points in the paper", ""]
    lines += [f"- **{where}**: {what}." for where, what in PAPER_ERRATA]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines) + "\n")
    data = out_dir / "compare.json"
    from cosim.engine.results import strict_json
    data.write_text(json.dumps(strict_json(result.to_json()), indent=2, allow_nan=False) + "\n")
    return {"report": report, "json": data, **figures}


__all__ = ["compare", "CompareResult", "PAPER", "PAPER_ERRATA", "markdown_table",
           "write_report", "CONTROLLERS", "evidence", "evidence_table", "evidence_variants",
           "road_evidence_table", "ROAD_EVIDENCE",
           "convergence", "convergence_table"]


# ------------------------------------------------------------------------------ evidence
def _damper_overrides(params) -> dict:
    """``damper_<c>.<field>`` overrides for all four dampers from a DamperParams."""
    from dataclasses import fields
    return {f"damper_{c}.{f.name}": getattr(params, f.name) for c in ("FL", "FR", "RL", "RR")
            for f in fields(params) if f.name in ("alpha_0", "alpha_1", "c_0", "c_1")}


def evidence_variants() -> list:
    """What might explain a difference from the paper, one change at a time:
    ``(label, compare keyword arguments)``."""
    from cosim.studies.damper_identification import suspension_velocity_rms
    from damper_fmu.physics import DamperParams, identify
    sigma = suspension_velocity_rms()
    soft = identify(sigma, c_eq_off=600.0)
    return [
        ("as shipped: observer, rear wheels on the delayed front tracks", {}),
        ("ideal velocities and angles (controller.use_observer = false)",
         {"parameters": {"controller.use_observer": False}}),
        ("four independent road tracks", {"road_mode": "independent"}),
        ("left and right tracks coherent as an isotropic road, rear wheels delayed",
         {"road_mode": "coherent"}),
        ("viscous MR damper without the tanh term, 1200..2700 N*s/m",
         {"parameters": _damper_overrides(DamperParams(alpha_0=0.0, alpha_1=0.0, c_0=1200.0,
                                                       c_1=1500.0))}),
        ("softer off-state: damper re-identified for c_eq(0 A) = 600 N*s/m",
         {"parameters": _damper_overrides(soft)}),
        ("softer off-state and ideal signals",
         {"parameters": {**_damper_overrides(soft), "controller.use_observer": False}}),
    ]


def evidence(system, seeds=3, duration: float = 20.0, step: float = 0.001, progress=None,
             variants=None) -> list:
    """Run every variant on the same ``seeds`` roads: ``[(label, CompareResult)]``."""
    out = []
    for label, kwargs in (variants or evidence_variants()):
        out.append((label, compare(system, seeds=seeds, duration=duration, step=step,
                                   progress=progress, **kwargs)))
    return out


def evidence_table(results) -> str:
    rows = ["| variant | passive body_acc_rms | skyhook | combined | skyhook vs passive [%] | "
            "combined vs passive [%] | combined − skyhook (paired) | body 0-3 Hz: combined vs "
            "passive [%] |", "|---|---|---|---|---|---|---|---|"]
    for label, r in results:
        st = {c: r.stats(c)["body_acc_rms"] for c in CONTROLLERS}
        red = {c: r.reduction(c)["body_acc_rms"] for c in ("skyhook", "combined")}
        paired = r.paired()["body_acc_rms"]
        band = r.band_stats()["combined"]["body_acc_rms_0_3hz_reduction_percent"]
        rows.append(f"| {label} | " + " | ".join(_fmt(st[c]) for c in CONTROLLERS) + " | "
                    + " | ".join(f"{red[c]['mean']:+.1f} ± {red[c]['std']:.1f}"
                                 for c in ("skyhook", "combined"))
                    + f" | {paired['mean']:+.3g} ± {paired['std']:.2g} | "
                    f"{band['mean']:+.1f} ± {band['std']:.1f} |")
    seeds = results[0][1].seeds if results else ()
    rows += ["", f"body_acc_rms [m/s^2], mean ± std over seeds {', '.join(map(str, seeds))}; "
             f"each variant changes one thing against the first row."]
    roads = road_evidence_table(results)
    return "\n".join(rows + (["", roads] if roads else []))


#: The road modes of `road_evidence_table`, in its order, and what each means.
ROAD_EVIDENCE = (("independent", "four independent tracks"),
                 ("delayed", "left, right independent; rear = front delayed (as shipped)"),
                 ("coherent", "left, right coherent (isotropic road); rear = front delayed"))


def road_evidence_table(results) -> str:
    """The roll results of the evidence variants that change only the road mode (no
    parameter overrides), one row per mode of `ROAD_EVIDENCE` present; "" if none is."""
    by_mode = {}
    for _label, r in results:
        if not r.settings.get("parameters"):
            by_mode.setdefault(r.settings["road_mode"], r)
    present = [(m, what) for m, what in ROAD_EVIDENCE if m in by_mode]
    if not present:
        return ""
    rows = ["| road | passive roll_acc_rms | skyhook | combined | skyhook vs passive [%] | "
            "combined vs passive [%] | combined − skyhook (paired) | roll 0-3 Hz: combined vs "
            "passive [%] |", "|---|---|---|---|---|---|---|---|"]
    for mode, what in present:
        r = by_mode[mode]
        st = {c: r.stats(c)["roll_acc_rms"] for c in CONTROLLERS}
        red = {c: r.reduction(c)["roll_acc_rms"] for c in ("skyhook", "combined")}
        paired = r.paired()["roll_acc_rms"]
        band = r.band_stats()["combined"]["roll_acc_rms_0_3hz_reduction_percent"]
        rows.append(f"| {mode}: {what} | " + " | ".join(_fmt(st[c]) for c in CONTROLLERS)
                    + " | " + " | ".join(f"{red[c]['mean']:+.1f} ± {red[c]['std']:.1f}"
                                         for c in ("skyhook", "combined"))
                    + f" | {paired['mean']:+.3g} ± {paired['std']:.2g} | "
                    f"{band['mean']:+.1f} ± {band['std']:.1f} |")
    seeds = by_mode[present[0][0]].seeds
    rows += ["", f"roll_acc_rms [rad/s^2] of the variants above that change only the road, "
             f"mean ± std over seeds {', '.join(map(str, seeds))}; the same seed gives the "
             f"same front tracks in the delayed and independent modes, not in the "
             f"coherent one."]
    return "\n".join(rows)


# --------------------------------------------------------------------------- convergence
CONVERGENCE_STEPS = (0.0005, 0.001, 0.002, 0.005)
CONVERGENCE_SIGNALS = ("vehicle.a_g", "vehicle.alpha_theta", "vehicle.alpha_phi")
_RMS_NAMES = {"vehicle.a_g": "body_acc_rms", "vehicle.alpha_theta": "pitch_acc_rms",
              "vehicle.alpha_phi": "roll_acc_rms"}


def convergence(system, steps=CONVERGENCE_STEPS, duration: float = 5.0, seed: int = 1,
                scenario: str = "combined", road_class: str = "D", speed_kmh: float = 40.0,
                parameters=None, algorithm: str = "gauss-seidel") -> dict:
    """The co-simulation against the monolithic reference (``cosim.car.reference``), per step.

    For each communication step: the relative error of the RMS metrics, and the RMS of the
    difference of the time series at the instants both have (multiples of the larger of
    the step and the controller's 1 ms sample period), relative to the reference's RMS.
    """
    from cosim.car.experiment import run
    from cosim.car.reference import simulate_reference
    from cosim.car.road import generate_road

    fine = min(min(steps), 0.001)
    road = generate_road(road_class, speed_kmh, duration=duration + max(steps), dt=fine,
                         seed=seed)
    # the reference takes the scenario from the same system as the runs (the same .ssv)
    ref = simulate_reference(scenario, road, duration, parameters=parameters,
                             record=CONVERGENCE_SIGNALS, system=system)
    ref_t = ref.time
    out = {"scenario": scenario, "duration": duration, "seed": seed, "algorithm": algorithm,
           "reference": {_RMS_NAMES[s]: ref.metrics[_RMS_NAMES[s]] for s in CONVERGENCE_SIGNALS},
           "reference_wall_time_s": ref.wall_time_s, "steps": []}
    for h in steps:
        res = run(system, scenario=scenario, road=road, duration=duration, step=h,
                  algorithm=algorithm, record=CONVERGENCE_SIGNALS, parameters=parameters)
        data = res.data()
        grid = max(h, ref_t[1] - ref_t[0])
        common = np.arange(0.0, duration + 1e-12, grid)
        i_co = np.rint(common / h).astype(int)
        i_ref = np.rint(common / (ref_t[1] - ref_t[0])).astype(int)
        row = {"step": h, "wall_time_s": res.wall_time_s}
        for s in CONVERGENCE_SIGNALS:
            name = _RMS_NAMES[s]
            row[f"{name}_rel_error"] = res.metrics[name] / ref.metrics[name] - 1.0
            diff = data[s][i_co] - ref.series[s][i_ref]
            row[f"{name}_series_rel_error"] = float(
                np.sqrt(np.mean(diff ** 2)) / np.sqrt(np.mean(ref.series[s][i_ref] ** 2)))
        out["steps"].append(row)
    return out


def convergence_table(conv: dict) -> str:
    rows = [f"{conv['scenario']}, {conv['duration']:g} s, seed {conv['seed']}, "
            f"{conv['algorithm']}; reference: scipy solve_ivp of the coupled system, no FMI "
            f"(`cosim.car.reference`).", "",
            "| step [ms] | body_acc_rms error [%] | pitch_acc_rms error [%] | roll_acc_rms "
            "error [%] | a_g series error [%] | alpha_theta series error [%] | alpha_phi "
            "series error [%] |", "|---|---|---|---|---|---|---|"]
    for r in conv["steps"]:
        rows.append(f"| {r['step'] * 1e3:g} | " + " | ".join(
            f"{100 * r[f'{n}_rel_error']:+.2f}" for n in _RMS_NAMES.values()) + " | "
            + " | ".join(f"{100 * r[f'{n}_series_rel_error']:.1f}" for n in _RMS_NAMES.values())
            + " |")
    rows += ["", "Series error: RMS of (co-simulation − reference) over the RMS of the "
             "reference, at the instants both have."]
    return "\n".join(rows)


# ----------------------------------------------------------------------------- the command

def add_parser(sub) -> None:
    """``mr-cosim compare``."""
    from cosim.cli.common import DEFAULT_SYSTEM, Given
    p = sub.add_parser("compare", help="the paper's evaluation: passive, skyhook and combined "
                                       "on the same roads, beside the paper's numbers",
                       description="Run passive, skyhook and combined on the same ISO 8608 "
                                   "roads (one per seed) and write the report beside the "
                                   "paper's numbers: statistics over the seeds, the paper's "
                                   "figures redrawn, report.md and compare.json.")
    p.add_argument("--system", default=str(DEFAULT_SYSTEM),
                   help="SSP file (default: fmus/FullVehicle.ssp)")
    p.add_argument("--seeds", type=int, default=None,
                   help="road realisations (default 5; a system with its road inside, a "
                        "RoadPlayback FMU, has one road: 1)")
    p.add_argument("--duration", type=float, default=20.0, help="per run [s] (default 20)")
    p.add_argument("--step", type=float, default=0.001, help="communication step [s]")
    p.add_argument("--road-class", default="D", action=Given,
                   help="ISO 8608 class A..H (default: D)")
    p.add_argument("--speed-kmh", type=float, default=40.0, action=Given,
                   help="vehicle speed (default: 40)")
    p.add_argument("--road-mode", default="delayed", action=Given,
                   choices=("delayed", "independent", "coherent"),
                   help="rear wheels on the front tracks delayed (default), or four "
                        "independent tracks, or left and right coherent as an isotropic "
                        "road, the rear wheels on them delayed")
    p.add_argument("--out", default="results/compare", help="report folder "
                                                           "(default results/compare)")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.add_argument("--evidence", action="store_true",
                   help="also run the variants that explain the differences from the paper")
    p.add_argument("--evidence-seeds", type=int, default=3,
                   help="road seeds of each evidence variant (default 3)")
    p.add_argument("--convergence", action="store_true",
                   help="also show the co-simulation error against the communication step "
                        "(monolithic reference)")
    p.add_argument("--convergence-duration", type=float, default=5.0,
                   help="simulated time of each convergence run [s] (default 5)")
    from cosim.figures.style import add_figure_options
    add_figure_options(p)
    p.set_defaults(func=_cmd_compare)


def _cmd_compare(args) -> int:
    import json
    import sys

    from cosim.cli.common import system_path
    from cosim.figures.style import check_dpi
    check_dpi(args.dpi)
    out = Path(args.out)
    command = "mr-cosim " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["compare"] else \
        f"mr-cosim compare --seeds {args.seeds} --duration {args.duration:g} --out {args.out}"
    from cosim.engine.lifecycle import OutputFolder
    from cosim.runs.cache import CACHE_DIR
    given = getattr(args, "given", None) or ()  # a road option given (Given), or None

    def road(name):
        return getattr(args, name) if name in given else None
    with OutputFolder(out, command="mr-cosim compare"):  # from the first run to the report
        try:
            result = compare(system_path(args.system), seeds=args.seeds,
                             duration=args.duration, step=args.step,
                             road_class=road("road_class"), speed_kmh=road("speed_kmh"),
                             road_mode=road("road_mode"), out_dir=out)
        except KeyboardInterrupt:  # cosim.cli.main says how it stopped; here what was kept
            kept = len(list((out / CACHE_DIR).glob("*.json")))
            planned = f" of {args.seeds * len(CONTROLLERS)}" if args.seeds else ""
            print(f"mr-cosim compare: {kept}{planned} runs finished; their records are kept "
                  f"in {out / CACHE_DIR}", file=sys.stderr)
            raise
        extra = {}
        if args.evidence:
            extra["evidence"] = evidence(args.system, seeds=args.evidence_seeds,
                                         duration=args.duration, step=args.step)
        if args.convergence:
            extra["convergence"] = convergence(args.system,
                                               duration=args.convergence_duration)
        paths = write_report(result, out, command=command, format=args.format, dpi=args.dpi,
                             **extra)
    if args.json:
        doc = result.to_json()
        if "convergence" in extra:
            doc["convergence"] = extra["convergence"]
        from cosim.engine.results import strict_json
        print(json.dumps(strict_json(doc), allow_nan=False))
    else:
        print(markdown_table(result))
        print(f"\nwrote {paths['report']}, {paths['json']} and the figures in {out}")
    return 0
