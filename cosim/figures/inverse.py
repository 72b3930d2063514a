"""The figures of the inverse study (``mr-cosim inverse``), drawn from its JSON document;
how to read the document (its discrete assumptions, its whole band, a point's targets) is
handed in by the study's report (`cosim.studies.inverse_report`), so no study is imported.
Matplotlib's object API only (`cosim.figures.style`)."""
from __future__ import annotations

import itertools
import textwrap
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from cosim.figures import style as figures

#: The narrowest figure [in]: a grid of one combination is still wide enough for its
#: title, its legend and its labels.
MIN_WIDTH = 6.0
TITLE_PT = 8.0


def wrapped(text: str, width_in: float, fontsize: float = TITLE_PT) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``fontsize`` points (a
    character of the default sans-serif font is at most about 0.6 of the size wide)."""
    per_line = max(20, int(width_in * 72.0 / (0.6 * fontsize)))
    return "\n".join(textwrap.wrap(text, per_line))


def band_figure(doc: dict, band: str, discrete: Sequence[str], point_targets: Callable):
    """The figure of one band of the study's JSON ``doc`` (see :func:`write_figures`)."""
    from matplotlib import colormaps
    from matplotlib.lines import Line2D

    s = doc["settings"]
    offs, ons = s["grid"]["c_eq_off"], s["grid"]["c_eq_on"]
    combos = list(itertools.product(*(s["grid"][n] for n in discrete)))
    index = {tuple(p["point"]): p for p in doc["points"]}
    # viridis: ordered (c_eq(0 A) grows), colour-blind safe and readable in grey
    colours = colormaps["viridis"](np.linspace(0, 0.9, len(offs)))
    n_r, n_c = len(doc["targets"]), len(combos)
    width = max(MIN_WIDTH, 1.9 * n_c + 1.3)
    fig = figures.new_figure(width, 1.45 * n_r + 1.6)
    axes = fig.subplots(n_r, n_c, sharex=True, sharey="row", squeeze=False)
    for j, combo in enumerate(combos):
        axes[0, j].set_title(f"{combo[0] * 1e3:g} ms, "
                             f"{'observer' if combo[1] else 'ideal'},\n{combo[2]}",
                             fontsize=7)
        for i, t in enumerate(doc["targets"]):
            ax = axes[i, j]
            ax.axhline(t["paper"], color="k", ls="--", lw=0.8)
            for off, col in zip(offs, colours):
                xs = [on for on in ons if combo + (off, on) in index]
                vals = [point_targets(doc, index[combo + (off, on)], band)[t["name"]]
                        for on in xs]
                if not vals:
                    continue
                m = np.array([v[0] for v in vals], dtype=float)
                sd = np.array([v[1] for v in vals], dtype=float)
                ax.plot(xs, m, "o-", color=col, ms=2, lw=0.8)
                ax.fill_between(xs, m - sd, m + sd, color=col, alpha=0.12, lw=0)
            ax.tick_params(labelsize=6)
            ax.locator_params(axis="x", nbins=4)
            if j == 0:
                ax.set_ylabel(t["name"].replace(" ", "\n") + "\n[%]", fontsize=6)
            if i == n_r - 1:
                ax.set_xlabel(figures.axis_label("c_eq(1 A)", "N.s/m"), fontsize=6)
    handles = [Line2D([], [], color=col, marker="o", ms=2, lw=0.8, label=f"{off:g}")
               for off, col in zip(offs, colours)]
    handles.append(Line2D([], [], color="k", ls="--", lw=0.8, label="the paper's value"))
    legend = figures.figure_legend(fig, handles, ncol=min(len(handles), 6))
    legend.set_title(figures.axis_label("c_eq(0 A)", "N.s/m"), prop={"size": 6})
    for text in legend.get_texts():
        text.set_fontsize(6)
    title = (f"An exploration, {band}: reduction against passive [%], mean over "
             f"{len(s['seeds'])} seeds ± std shaded; the paper's value dashed")
    fig.suptitle(wrapped(title, width - 0.4), fontsize=TITLE_PT)
    return fig


def write_figures(doc: dict, out_dir, discrete: Sequence[str], full: str,
                  point_targets: Callable, format: str = "png", dpi: float = 150) -> dict:
    """One figure per band of the study's JSON ``doc``: rows = targets, columns =
    combinations of the discrete assumptions (``discrete``: their names in the grid, in the
    order of a point); each reduction against c_eq(1 A), a line per c_eq(0 A) (the coarse
    grid), its seed-to-seed spread shaded, the paper's value dashed. ``full``: the name of
    the whole band; ``point_targets(doc, point, band)``: a point's ``{target: [mean, std]}``
    (`cosim.studies.inverse.point_targets`, which the report passes)."""
    out_dir = Path(out_dir)
    fmt = figures.check_format(format)
    paths = {}
    for band in doc["settings"]["bands"]:
        slug = "full" if band == full else "band"
        fig = band_figure(doc, band, discrete, point_targets)
        paths[f"figure_{slug}"] = figures.save(fig, out_dir / f"inverse_{slug}", fmt, dpi)
    return paths
