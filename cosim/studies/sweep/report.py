"""The alpha report of a sweep: ``DIR/alpha_report.md``, ``alpha_study.json`` and
``alpha_study.png``, one study (`cosim.studies.sweep.stats.alpha_study`) per group of the other
swept names (road class, speed, a damper coefficient, ...)."""
from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from cosim.runs.spec import ALIASES, RUN_FIELDS, swept_names
from cosim.studies.sweep.stats import alpha_study

__all__ = ["write_alpha_report"]

log = logging.getLogger(__name__)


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
                       scenario: str = "combined", command: str = "", format: str = "png",
                       dpi: float = 150) -> Optional[Path]:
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
    from cosim.figures.sweep import alpha_plot
    figure = alpha_plot([s for _, s, _, _ in studies], out_dir / "alpha_study", format, dpi)
    lines += [f"![alpha study]({figure.name})", ""]
    path = out_dir / "alpha_report.md"
    path.write_text("\n".join(lines))
    from cosim.engine.results import finite_only
    (out_dir / "alpha_study.json").write_text(json.dumps(finite_only(
        [{"group": dict(g), metric: s, **o} for g, s, o, _ in studies])[0], indent=1,
        allow_nan=False) + "\n")
    return path


