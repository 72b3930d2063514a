"""The report of ``mr-cosim compare`` (`cosim.studies.compare`): its Markdown tables (the
comparison beside the paper, ISO 2631-1 comfort, the evidence variants, the convergence
study), ``report.md`` and ``compare.json``; the figures are `cosim.figures.compare`'s."""
from __future__ import annotations

import json
from pathlib import Path

from cosim.car.metrics import METRIC_NAMES
from cosim.studies.compare import (BAND_NAMES, CONTROLLERS, PAPER, PAPER_ERRATA, RMS_NAMES,
                                   CompareResult)

__all__ = ["mean_std_text", "markdown_table", "comfort_table", "write_report",
           "evidence_table", "road_evidence_table", "ROAD_EVIDENCE", "convergence_table",
           "UNITS"]

UNITS = {"body_acc_rms": "m/s^2", "body_acc_peak": "m/s^2", "pitch_acc_rms": "rad/s^2",
         "pitch_acc_peak": "rad/s^2", "roll_acc_rms": "rad/s^2", "roll_acc_peak": "rad/s^2",
         "susp_travel_peak": "m", "tyre_load_rms": "N"}


def mean_std_text(stat: dict, digits: int = 4) -> str:
    """A ``{"mean", "std"}`` statistic as the tables print it: ``mean ± std``."""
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
                    + " | ".join(mean_std_text(stats[c][m]) for c in CONTROLLERS) + " | "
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
                    + " | ".join(mean_std_text(stats[c][m]) for c in CONTROLLERS) + " | "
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
        lines.append(f"| {key} | " + " | ".join(mean_std_text(band[c][key]) for c in CONTROLLERS) + " | "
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


def evidence_table(results) -> str:
    rows = ["| variant | passive body_acc_rms | skyhook | combined | skyhook vs passive [%] | "
            "combined vs passive [%] | combined − skyhook (paired) | body 0-3 Hz: combined vs "
            "passive [%] |", "|---|---|---|---|---|---|---|---|"]
    for label, r in results:
        st = {c: r.stats(c)["body_acc_rms"] for c in CONTROLLERS}
        red = {c: r.reduction(c)["body_acc_rms"] for c in ("skyhook", "combined")}
        paired = r.paired()["body_acc_rms"]
        band = r.band_stats()["combined"]["body_acc_rms_0_3hz_reduction_percent"]
        rows.append(f"| {label} | " + " | ".join(mean_std_text(st[c]) for c in CONTROLLERS) + " | "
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
        rows.append(f"| {mode}: {what} | " + " | ".join(mean_std_text(st[c]) for c in CONTROLLERS)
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


def convergence_table(conv: dict) -> str:
    rows = [f"{conv['scenario']}, {conv['duration']:g} s, seed {conv['seed']}, "
            f"{conv['algorithm']}; reference: scipy solve_ivp of the coupled system, no FMI "
            f"(`cosim.car.reference`).", "",
            "| step [ms] | body_acc_rms error [%] | pitch_acc_rms error [%] | roll_acc_rms "
            "error [%] | a_g series error [%] | alpha_theta series error [%] | alpha_phi "
            "series error [%] |", "|---|---|---|---|---|---|---|"]
    for r in conv["steps"]:
        rows.append(f"| {r['step'] * 1e3:g} | " + " | ".join(
            f"{100 * r[f'{n}_rel_error']:+.2f}" for n in RMS_NAMES.values()) + " | "
            + " | ".join(f"{100 * r[f'{n}_series_rel_error']:.1f}" for n in RMS_NAMES.values())
            + " |")
    rows += ["", "Series error: RMS of (co-simulation − reference) over the RMS of the "
             "reference, at the instants both have."]
    return "\n".join(rows)
