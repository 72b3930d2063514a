"""The summary plots of a sweep (`cosim.studies.sweep.runner`), from its results rows.

- ``metric_vs_<name>.<format>`` for every swept numeric parameter other than the seed:
  each headline RMS metric against the parameter, one line per scenario (each scenario
  its own colour and line style), the mean over the runs at each value (over the seeds and
  any other swept name) with a band of one standard deviation, the single runs as dots;
- ``boxplots_by_scenario.<format>``: the headline metrics' distribution over the runs,
  one box per scenario, the legend saying what box, whiskers, line and marker mean;
- ``alpha_study.<format>`` (`alpha_plot`): the alpha study's mean curve, its spread and
  the optimum with its interval.

Every title names the seeds, the road and the step of the runs it shows; every function
takes ``format`` ("png", "svg", "pdf"; default: the path's suffix, else PNG) and ``dpi``
(default 150). Matplotlib's object API only (``cosim.figures.style``).
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np

from cosim.figures import style as figures
PLOT_METRICS = (("body_acc_rms", "body heave acc. RMS [m/s²]"),
                ("pitch_acc_rms", "pitch acc. RMS [rad/s²]"),
                ("roll_acc_rms", "roll acc. RMS [rad/s²]"),
                ("tyre_load_rms", "FR dyn. tyre load RMS [N]"))
COLORS = {c: s["color"] for c, s in figures.CONTROLLER_STYLES.items()}


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).replace(".", "_")


def _values(rows, key):
    return sorted({r[key] for r in rows if r.get(key) is not None}, key=str)


def rows_subtitle(rows: Sequence[dict], extra=()) -> str:
    """``seeds 1-4 · ISO 8608 class D road, 40 km/h · step 1 ms`` of the rows' runs
    (several values listed where they vary)."""
    seeds = [r["seed"] for r in rows if _number(r.get("seed"))]
    classes = _values(rows, "road_class")
    speeds = [v for v in _values(rows, "speed_kmh") if _number(v)]
    steps = [v for v in _values(rows, "step") if _number(v)]
    road = []
    if classes:
        road.append(f"ISO 8608 class {', '.join(map(str, classes))} road")
    if speeds:
        road.append(", ".join(f"{float(v):g}" for v in sorted(speeds)) + " km/h")
    step = ("step " + ", ".join(f"{float(v) * 1e3:g}" for v in sorted(steps)) + " ms"
            if steps else "")
    parts = [figures.seeds_text(seeds) if seeds else "", ", ".join(road), step, *extra]
    return " · ".join(p for p in parts if p)


def _style(scenario: str, k: int) -> dict:
    return figures.controller_style(scenario, k)


def metric_vs_parameter_figure(rows: Sequence[dict], name: str):
    ok = [r for r in rows if r.get("status") == "ok" and _number(r.get(name))]
    scenarios = list(dict.fromkeys(r["scenario"] for r in ok))
    n_seeds = len({r.get("seed") for r in ok})
    fig = figures.new_figure(11.5, 7.6)
    axes = fig.subplots(2, 2, sharex=True)
    handles = {}
    for ax, (metric, lab) in zip(axes.ravel(), PLOT_METRICS):
        for k, sc in enumerate(scenarios):
            by_x: Dict[float, List[float]] = {}
            for r in ok:
                if r["scenario"] == sc and _number(r.get(metric)):
                    by_x.setdefault(float(r[name]), []).append(float(r[metric]))
            if not by_x:
                continue
            xs = np.array(sorted(by_x))
            mean = np.array([np.mean(by_x[x]) for x in xs])
            std = np.array([np.std(by_x[x], ddof=1) if len(by_x[x]) > 1 else 0.0 for x in xs])
            style = _style(sc, k)
            color = style["color"]
            for x in xs:
                ax.plot([x] * len(by_x[x]), by_x[x], ".", color=color, alpha=0.3, ms=4)
            line = ax.plot(xs, mean, marker="o", ms=3,
                           **{k2: v for k2, v in style.items() if k2 != "label"})[0]
            ax.fill_between(xs, mean - std, mean + std, color=color, alpha=0.15, linewidth=0)
            handles.setdefault(sc, (line, style["label"]))
        ax.set_ylabel(lab, fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
    for ax in axes[-1]:
        ax.set_xlabel(name, fontsize=9)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    legend = [Line2D([], [], label=lab, **{k: getattr(h, f"get_{k}")() for k in
                                           ("color", "linestyle", "linewidth", "marker")})
              for h, lab in handles.values()]
    legend += [Patch(color="0.5", alpha=0.25, label="± 1 std over the runs at a value"),
               Line2D([], [], linestyle="", marker=".", color="0.4", alpha=0.5,
                      label="single runs")]
    figures.figure_legend(fig, legend, ncol=4, where="lower center")
    figures.set_title(fig, f"Metrics against {name}: mean over {n_seeds} seed(s) and the "
                      f"other swept names", rows_subtitle(ok))
    return fig


def metric_vs_parameter(rows: Sequence[dict], name: str, path: Path, format=None,
                        dpi: float = figures.DPI) -> Path:
    return figures.save(metric_vs_parameter_figure(rows, name), path, format, dpi)


def boxplots_figure(rows: Sequence[dict]):
    ok = [r for r in rows if r.get("status") == "ok"]
    scenarios = list(dict.fromkeys(r["scenario"] for r in ok))
    fig = figures.new_figure(max(10.0, 3.0 * len(PLOT_METRICS)), 5.2)
    axes = np.atleast_1d(fig.subplots(1, len(PLOT_METRICS)))
    for ax, (metric, lab) in zip(axes, PLOT_METRICS):
        data = [[float(r[metric]) for r in ok if r["scenario"] == sc and _number(r.get(metric))]
                for sc in scenarios]
        parts = ax.boxplot(data, showmeans=True, patch_artist=True,
                           meanprops={"marker": "^", "markerfacecolor": "white",
                                      "markeredgecolor": "black", "markersize": 6},
                           medianprops={"color": "black", "linewidth": 1.4})
        for k, (box, sc) in enumerate(zip(parts["boxes"], scenarios)):
            box.set_facecolor(_style(sc, k)["color"])
            box.set_alpha(0.45)
        ax.set_xticks(range(1, len(scenarios) + 1))
        ax.set_xticklabels(scenarios, rotation=35, ha="right", fontsize=8)
        ax.set_title(lab, fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
        ax.tick_params(axis="y", labelsize=8)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    legend = [Patch(facecolor="0.7", edgecolor="black", label="box: middle half (quartiles)"),
              Line2D([], [], color="black", linewidth=1.4, label="line: median"),
              Line2D([], [], linestyle="", marker="^", markerfacecolor="white",
                     markeredgecolor="black", label="triangle: mean"),
              Line2D([], [], color="black", linewidth=0.8,
                     label="whiskers: furthest run within 1.5 box heights"),
              Line2D([], [], linestyle="", marker="o", markerfacecolor="none",
                     markeredgecolor="black", label="circles: runs beyond the whiskers")]
    figures.figure_legend(fig, legend, ncol=3, where="lower center")
    figures.set_title(fig, f"Per scenario, over {len(ok)} successful runs", rows_subtitle(ok))
    return fig


def boxplots_by_scenario(rows: Sequence[dict], path: Path, format=None,
                         dpi: float = figures.DPI) -> Path:
    return figures.save(boxplots_figure(rows), path, format, dpi)


def write_plots(rows: Sequence[dict], swept: Sequence[str], out_dir, format: str = "png",
                dpi: float = figures.DPI) -> dict:
    """Every summary plot that the swept names allow; returns ``{name: path}``."""
    out_dir = Path(out_dir)
    fmt = figures.check_format(format)
    ok = [r for r in rows if r.get("status") == "ok"]
    if not ok:
        return {}
    paths = {}
    for name in swept:
        if name in ("seed",) or not all(_number(r.get(name)) for r in ok):
            continue
        if len({r[name] for r in ok}) < 2:
            continue
        paths[f"plot_{name}"] = metric_vs_parameter(
            rows, name, out_dir / f"metric_vs_{_safe(name)}", fmt, dpi)
    paths["plot_boxplots"] = boxplots_by_scenario(rows, out_dir / "boxplots_by_scenario",
                                                  fmt, dpi)
    return paths


def alpha_figure(studies: Sequence[dict], rows: Sequence[dict] = ()):
    """The alpha studies' figure (see :func:`alpha_plot`). Each study has two colours of
    `figures.OKABE_ITO`: one for its mean, its spread and its paired difference (a line and
    a band), the other for its optimum and that optimum's 95 % interval, hatched as well,
    so that no two shaded areas of a panel look alike, for colour-blind eyes too."""
    fig = figures.new_figure(8.5, 8.0)
    ax, bx = fig.subplots(2, 1, sharex=True)
    palette = figures.OKABE_ITO
    for k, st in enumerate(studies):
        a = np.asarray(st["alphas"])
        mean, std = np.asarray(st["mean"]), np.asarray(st["std"])
        color = palette[(2 * k) % len(palette)]
        best = palette[(2 * k + 1) % len(palette)]
        tag = f" ({k + 1})" if len(studies) > 1 else ""
        ax.plot(a, mean, "-o", ms=3, color=color,
                label=f"mean over {len(st['seeds'])} seeds{tag}")
        ax.fill_between(a, mean - std, mean + std, color=color, alpha=0.25, linewidth=0,
                        label="± 1 std over the seeds")
        d, se = np.asarray(st["paired_diff_mean"]), np.asarray(st["paired_diff_se"])
        bx.plot(a, d, "-o", ms=3, color=color, label=f"paired difference{tag}")
        bx.fill_between(a, d - se, d + se, color=color, alpha=0.25, linewidth=0,
                        label="± 1 standard error")
        for axis in (ax, bx):
            axis.axvspan(st["ci95"][0], st["ci95"][1], facecolor=best, alpha=0.15,
                         edgecolor=best, hatch="//", linewidth=0,
                         label="95 % interval of the optimum" if axis is ax else None)
            axis.axvline(st["best_alpha"], color=best, ls="--", lw=1.2,
                         label=f"optimum alpha = {st['best_alpha']:.2f}" if axis is ax
                         else None)
    for axis in (ax, bx):
        axis.axvline(0.75, color="0.3", ls=":", lw=1,
                     label="paper: alpha = 0.75" if axis is ax else None)
        axis.grid(True, alpha=0.3)
        axis.tick_params(labelsize=8)
        axis.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5), frameon=False)
    metric = dict(PLOT_METRICS).get(studies[0]["metric"], studies[0]["metric"])
    ax.set_ylabel(metric, fontsize=9)
    bx.set_xlabel("alpha (controller.alpha)", fontsize=9)
    bx.set_ylabel(f"{metric}\nminus at the optimum", fontsize=9)
    bx.axhline(0.0, color="0.5", lw=0.8)
    seeds = sorted({int(s) for st in studies for s in st["seeds"]})
    sub = rows_subtitle(rows) if rows else figures.seeds_text(seeds)
    figures.set_title(fig, f"Alpha study, {studies[0]['scenario']}", sub)
    return fig


def alpha_plot(studies: Sequence[dict], path: Path, format=None, dpi: float = figures.DPI,
               rows: Sequence[dict] = ()) -> Path:
    """The alpha studies (`cosim.studies.sweep.stats.alpha_study` results) in one figure: the metric
    (mean and spread over the roads) and the paired difference to the optimum (mean and
    standard error over the seeds, the road-to-road spread removed). ``rows``: the sweep's
    rows, for the road and step in the title (else only the seeds are named)."""
    return figures.save(alpha_figure(studies, rows), path, format, dpi)
