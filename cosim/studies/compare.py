"""Reproduce the paper's evaluation: passive, skyhook and combined on the same roads.

``mr-cosim compare`` runs the three scenarios on N road realisations (seeds), each
controller on the same road, and reports every metric as mean and standard deviation over
the seeds beside the paper's numbers, the reductions against passive, and the paired
difference combined minus skyhook on the same road (the only meaningful comparison between
two controllers: one 20 s realisation moves the RMS reductions by a few points).

This module computes (the runs, their statistics, the evidence variants, the convergence
study against the monolithic reference); `cosim.studies.compare_report` writes the tables
and the report, `cosim.figures.compare` draws the figures, `cosim.cli.compare` is the
command.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Callable, Optional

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
            controllers=CONTROLLERS, out_dir=None,
            log: Optional[Callable[[str], None]] = None) -> CompareResult:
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
    one seed (every seed is the same road). ``log(line)``: a line as each stage starts (the
    runs, the spectra), for a terminal where no bar is drawn."""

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
        if log is not None:
            log(f"compare: {len(jobs)} runs ({', '.join(controllers)} on {len(seed_list)} "
                f"road{'s' if len(seed_list) > 1 else ''} of {duration:g} s) in this process")
        with Batch(system, in_process=True, errors="raise", cache=cache) as batch:
            records = batch.run(jobs, on_record=reduce, progress=progress, desc="compare")
    if log is not None:
        log("compare: the metrics and spectra of the runs")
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


__all__ = ["compare", "CompareResult", "PAPER", "PAPER_ERRATA", "CONTROLLERS", "BAND_NAMES",
           "evidence", "evidence_variants", "convergence", "CONVERGENCE_STEPS",
           "CONVERGENCE_SIGNALS", "RMS_NAMES"]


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


# --------------------------------------------------------------------------- convergence
CONVERGENCE_STEPS = (0.0005, 0.001, 0.002, 0.005)
CONVERGENCE_SIGNALS = ("vehicle.a_g", "vehicle.alpha_theta", "vehicle.alpha_phi")
#: The RMS metric of each signal of the convergence study.
RMS_NAMES = {"vehicle.a_g": "body_acc_rms", "vehicle.alpha_theta": "pitch_acc_rms",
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
    from cosim.car.road import RoadSpec

    fine = min(min(steps), 0.001)
    road = RoadSpec(road_class, speed_kmh, seed=seed).for_run(duration, max(steps), dt=fine)
    # the reference takes the scenario from the same system as the runs (the same .ssv)
    ref = simulate_reference(scenario, road, duration, parameters=parameters,
                             record=CONVERGENCE_SIGNALS, system=system)
    ref_t = ref.time
    out = {"scenario": scenario, "duration": duration, "seed": seed, "algorithm": algorithm,
           "reference": {RMS_NAMES[s]: ref.metrics[RMS_NAMES[s]] for s in CONVERGENCE_SIGNALS},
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
            name = RMS_NAMES[s]
            row[f"{name}_rel_error"] = res.metrics[name] / ref.metrics[name] - 1.0
            diff = data[s][i_co] - ref.series[s][i_ref]
            row[f"{name}_series_rel_error"] = float(
                np.sqrt(np.mean(diff ** 2)) / np.sqrt(np.mean(ref.series[s][i_ref] ** 2)))
        out["steps"].append(row)
    return out
