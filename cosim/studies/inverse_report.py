"""The report of the inverse study (`cosim.studies.inverse`): the Markdown of how it ran,
what fits and the best point of each combination, ``inverse_study.md`` and its strict JSON
``inverse_study.json``; the figures are `cosim.figures.inverse`'s."""
from __future__ import annotations

import json
from pathlib import Path

from cosim.figures.inverse import write_figures
from cosim.studies.inverse import DISCRETE, FULL, point_targets, statement_lines

__all__ = ["runs_markdown", "statement_markdown", "table_markdown", "write_report", "dumps"]


def runs_markdown(doc: dict) -> str:
    """How the study ran: its grid, the runs, the wall time."""
    s, g = doc["settings"], doc["settings"]["grid"]

    def vals(name, unit=""):
        return ", ".join(f"{v:g}" if isinstance(v, float) else str(v).lower()
                         for v in g[name]) + unit
    return "\n".join([
        f"- c_eq(0 A): {vals('c_eq_off', ' N*s/m')}; c_eq(1 A): {vals('c_eq_on', ' N*s/m')}",
        f"- damper.time_constant: {vals('time_constant', ' s')}; controller.use_observer: "
        f"{vals('use_observer')}; road_mode: {vals('road_mode')}",
        f"- judged over the whole band and below {s['band_hz']:g} Hz (the same runs)",
        f"- {doc['n_points']['coarse']} coarse points, then {doc['n_points']['refined']} "
        f"refined ones around the best point of the {s['refine']['combos']} combinations that "
        f"came closest ({s['refine']['points']} x {s['refine']['points']} from neighbour to "
        f"neighbour)",
        f"- {doc['n_runs']} runs (skyhook and combined at every point, passive once per road "
        f"and seed) of {s['duration']:g} s, seeds {', '.join(map(str, s['seeds']))}, ISO 8608 "
        f"class {s['road_class']}, {s['speed_kmh']:g} km/h, on `{s['system']}` with "
        f"{doc['workers']} dask workers: "
        + ("all computed" if doc["n_computed"] == doc["n_runs"] else
           f"{doc['n_computed']} computed, the others cached")
        + f", in {doc['wall_time_s'] / 60:.1f} min wall time"])


def statement_markdown(doc: dict) -> str:
    return "\n".join(statement_lines(doc))


def table_markdown(doc: dict) -> str:
    """One row per combination of the discrete assumptions and band: how many damping pairs
    fit all the targets, the best pair, and its reductions (mean ± std over the seeds)."""
    targets = doc["targets"]
    head = ("| current lag | signals | road | band | fit / points | best c_eq(0 A) / "
            "c_eq(1 A) [N*s/m] | worst \\|mean − paper\\| / std | most fit: figures at "
            "c_eq(0 A) / c_eq(1 A) | "
            + " | ".join(f"{t['name']} (paper {t['paper']:+.1f})" for t in targets) + " |")
    rows = [head, "|" + "---|" * (8 + len(targets))]
    for c in doc["combos"]:
        b = c["best"]
        cells = []
        for t in targets:
            mean, std = b["targets"][t["name"]]
            mark = "**" if t["name"] in b["fits"] else ""
            cells.append(f"{mark}{mean:+.1f} ± {std:.1f}{mark}")
        rows.append(f"| {c['time_constant'] * 1e3:g} ms | "
                    f"{'observer' if c['use_observer'] else 'ideal'} | {c['road_mode']} | "
                    f"{c['band']} | {c['n_fit']} / {c['n_points']} | {b['c_eq_off']:g} / "
                    f"{b['c_eq_on']:g} | {b['score']:.2f} | {len(c['most']['fits'])} at "
                    f"{c['most']['c_eq_off']:g} / {c['most']['c_eq_on']:g} | "
                    + " | ".join(cells) + " |")
    s = doc["settings"]
    rows += ["", f"Reductions against the passive car [%], positive when better, paired on the "
             f"same road; mean ± standard deviation over {len(s['seeds'])} seeds, "
             f"{s['duration']:g} s each; bold: within the spread of the paper's value. The "
             f"tyre load is the right front wheel's, always over the whole band."]
    return "\n".join(rows)


def write_report(doc: dict, out_dir, command: str = "", format: str = "png",
                 dpi: float = 150) -> dict:
    """``inverse_study.md``, ``inverse_study.json`` and the figures into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = write_figures(doc, out_dir, DISCRETE, FULL, point_targets, format=format,
                            dpi=dpi)
    lines = ["# What the paper's table needs: an inverse study", "",
             "An exploration of the inputs the paper leaves open; the shipped configuration "
             "stays the paper's stated one.", ""]
    if command:
        lines += [f"Made by `{command}`.", ""]
    lines += ["## The grid and the runs", "", runs_markdown(doc), "", "## What fits", "",
              statement_markdown(doc), "", "## The best point of each combination", "",
              table_markdown(doc), "", "## Figures", ""]
    lines += [f"![{k}]({p.name})" for k, p in figures.items()]
    report = out_dir / "inverse_study.md"
    report.write_text("\n".join(lines) + "\n")
    data = out_dir / "inverse_study.json"
    data.write_text(dumps(doc))
    return {"report": report, "json": data, **figures}


def dumps(doc: dict) -> str:
    """The study's JSON as written: strict JSON, one point to a line."""
    from cosim.engine.results import strict_json
    doc = strict_json(doc)
    head = json.dumps({k: v for k, v in doc.items() if k != "points"}, indent=1,
                      allow_nan=False)
    points = ",\n  ".join(json.dumps(p, separators=(",", ":"), allow_nan=False)
                          for p in doc.get("points", ()))
    return head[:-2] + ',\n "points": [\n  ' + points + '\n ]\n}\n'
