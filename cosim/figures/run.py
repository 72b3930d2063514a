"""The figure of one run of the car: ``mr-cosim run``'s ``signals.png`` (matplotlib's object
API: no pyplot, so a notebook's backend is left as it is, and no display is needed).

Each panel is titled with what it shows (the FMU variable's description where the run's
FMUs are known, else the quantity below) and its y axis says the short name and the unit,
typeset (`cosim.figures.style.axis_label`); where two signals share a panel they differ in
colour and line style (`cosim.figures.style.series_style`) and a legend outside the panel
names them in the title's row."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.errors import UsageError
from cosim.figures import style as figures

#: The panels: the quantity (a panel's title where the FMUs' descriptions are not known),
#: the unit the car's FMUs declare, and the signals drawn in it.
PANELS = (
    ("body heave acceleration", "m/s2", ["vehicle.a_g"]),
    ("body pitch and roll acceleration", "rad/s2", ["vehicle.alpha_theta",
                                                    "vehicle.alpha_phi"]),
    ("body pitch and roll angle", "rad", ["vehicle.theta", "vehicle.phi"]),
    ("right front suspension deflection", "m", ["vehicle.defl_FR"]),
    ("right front dynamic tyre load", "N", ["vehicle.tyre_load_dyn_FR"]),
    ("commanded coil current", "A", [f"controller.I_cmd_{c}" for c in ("FL", "FR")]),
)
PANEL_HEIGHT = 1.75  # [in]


def _short(name: str) -> str:
    return name.split(".", 1)[-1]


def plot_run(data: dict, path: Path, title: str = "", dpi: float = 150,
             variables=None, format=None) -> Path:
    """The main signals of one run: body accelerations, angles, right front wheel, currents.

    ``data``: ``{"time": t, name: values}`` (``RunResult.data()``), or the thinned form of
    ``RunResult.display`` / ``cosim.engine.observers.EnvelopeObserver``, where a signal is
    ``(minima, maxima)`` per bin, drawn as the band between them. ``variables``: ``{name:
    Variable}`` of the run's FMUs (`cosim.figures.signals.system_variables`), for the
    descriptions and units; without it the quantities and units of :data:`PANELS`.
    ``format``: png, svg or pdf (default: the path's suffix)."""
    fig = run_figure(data, title, variables)
    return figures.save(fig, path, format, dpi)


def run_figure(data: dict, title: str = "", variables=None):
    """The :class:`~matplotlib.figure.Figure` that :func:`plot_run` writes."""
    variables = variables or {}
    t = np.asarray(data["time"])
    panels = [(q, u, [n for n in names if n in data]) for q, u, names in PANELS]
    panels = [p for p in panels if p[2]]
    if not panels:
        raise UsageError("plot_run: the data hold none of the signals it draws "
                         f"({', '.join(n for _, _, names in PANELS for n in names)})")
    fig = figures.new_figure(10.0, 0.9 + PANEL_HEIGHT * len(panels))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (quantity, unit, names) in zip(axes, panels):
        known = [variables.get(n) for n in names]
        units = {v.unit for v in known if v is not None and v.unit is not None}
        unit = units.pop() if len(units) == 1 else unit
        for k, name in enumerate(names):
            value = data[name]
            var = variables.get(name)
            text = var.description if var is not None and var.description else ""
            label = f"{text} ({_short(name)})" if text else _short(name)
            look = figures.series_style(k)
            if isinstance(value, tuple):
                lo, hi = (np.asarray(v) for v in value)
                if np.array_equal(lo, hi):
                    ax.plot(t, lo, lw=0.7, label=label, **look)
                else:  # edged: a band of zero height is still a line
                    ax.fill_between(t, lo, hi, step="post", alpha=0.55, color=look["color"],
                                    edgecolor=look["color"], linestyle=look["linestyle"],
                                    linewidth=0.6, label=label)
            else:
                ax.plot(t, value, lw=0.7, label=label, **look)
        if len(names) == 1:
            var = known[0]
            ax.set_title(var.description if var is not None and var.description
                         else quantity, fontsize=8, loc="left")
            ax.set_ylabel(figures.axis_label(_short(names[0]), unit), fontsize=8)
        else:
            ax.set_title(quantity, fontsize=8, loc="left")
            ax.set_ylabel(figures.axis_label("", unit), fontsize=8)
            # in the title's row, right of the title: it covers no data
            ax.legend(fontsize=7, loc="lower right", bbox_to_anchor=(1.0, 1.0),
                      ncol=len(names), frameon=False, borderaxespad=0.1)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
        ax.locator_params(axis="y", nbins=4)
    axes[-1].set_xlabel(figures.axis_label("time", "s"), fontsize=8)
    fig.align_ylabels(axes)
    if title:
        figures.set_title(fig, title)
    return fig
