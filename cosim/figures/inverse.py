"""The figures of the inverse study (``mr-cosim inverse``), drawn from its JSON document;
how to read the document (its discrete assumptions, its whole band, a point's targets) is
handed in by the study's report (`cosim.studies.inverse_report`), so no study is imported."""
from __future__ import annotations

import itertools
from pathlib import Path
from typing import Callable, Sequence

import numpy as np


def write_figures(doc: dict, out_dir, discrete: Sequence[str], full: str,
                  point_targets: Callable, format: str = "png", dpi: float = 150) -> dict:
    """One figure per band of the study's JSON ``doc``: rows = targets, columns =
    combinations of the discrete assumptions (``discrete``: their names in the grid, in the
    order of a point); each reduction against c_eq(1 A), a line per c_eq(0 A) (the coarse
    grid), its seed-to-seed spread shaded, the paper's value dashed. ``full``: the name of
    the whole band; ``point_targets(doc, point, band)``: a point's ``{target: [mean, std]}``
    (`cosim.studies.inverse.point_targets`, which the report passes)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    s = doc["settings"]
    offs, ons = s["grid"]["c_eq_off"], s["grid"]["c_eq_on"]
    combos = list(itertools.product(*(s["grid"][n] for n in discrete)))
    index = {tuple(p["point"]): p for p in doc["points"]}
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.9, len(offs)))
    paths = {}
    for band in s["bands"]:
        n_r, n_c = len(doc["targets"]), len(combos)
        fig, axes = plt.subplots(n_r, n_c, figsize=(1.9 * n_c + 1, 1.45 * n_r + 1),
                                 sharex=True, sharey="row", squeeze=False)
        for j, combo in enumerate(combos):
            axes[0, j].set_title(f"{combo[0] * 1e3:g} ms, "
                                 f"{'observer' if combo[1] else 'ideal'},\n{combo[2]}",
                                 fontsize=7)
            for i, t in enumerate(doc["targets"]):
                ax = axes[i, j]
                ax.axhline(t["paper"], color="k", ls="--", lw=0.8)
                for off, col in zip(offs, colours):
                    vals = [point_targets(doc, index[combo + (off, on)], band)[t["name"]]
                            for on in ons if combo + (off, on) in index]
                    xs = [on for on in ons if combo + (off, on) in index]
                    if not vals:
                        continue
                    m = np.array([v[0] for v in vals], dtype=float)
                    sd = np.array([v[1] for v in vals], dtype=float)
                    ax.plot(xs, m, "o-", color=col, ms=2, lw=0.8,
                            label=f"{off:g}" if (i, j) == (0, 0) else None)
                    ax.fill_between(xs, m - sd, m + sd, color=col, alpha=0.12, lw=0)
                ax.tick_params(labelsize=6)
                if j == 0:
                    ax.set_ylabel(t["name"].replace(" ", "\n") + "\n[%]", fontsize=6)
                if i == n_r - 1:
                    ax.set_xlabel("c_eq(1 A) [N*s/m]", fontsize=6)
        fig.legend(title="c_eq(0 A) [N*s/m]", loc="lower center", fontsize=6, title_fontsize=6,
                   ncol=len(offs))
        fig.suptitle(f"An exploration, {band}: reduction against passive [%], mean over "
                     f"{len(s['seeds'])} seeds ± std shaded; the paper's value dashed",
                     fontsize=8)
        fig.tight_layout(rect=(0, 0.05, 1, 0.96))
        slug = "full" if band == full else "band"
        path = out_dir / f"inverse_{slug}.{format}"
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths[f"figure_{slug}"] = path
    return paths
