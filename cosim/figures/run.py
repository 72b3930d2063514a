"""Figures of a run (matplotlib's object API: no pyplot, so a notebook's backend is left as
it is, and no display is needed)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.errors import UsageError

PANELS = (
    ("body heave acceleration [m/s^2]", ["vehicle.a_g"]),
    ("pitch / roll acceleration [rad/s^2]", ["vehicle.alpha_theta", "vehicle.alpha_phi"]),
    ("pitch / roll angle [rad]", ["vehicle.theta", "vehicle.phi"]),
    ("right front: suspension deflection [m]", ["vehicle.defl_FR"]),
    ("right front: dynamic tyre load [N]", ["vehicle.tyre_load_dyn_FR"]),
    ("commanded current [A]", [f"controller.I_cmd_{c}" for c in ("FL", "FR")]),
)


def plot_run(data: dict, path: Path, title: str = "", dpi: float = 150) -> Path:
    """The main signals of one run: body accelerations, angles, right front wheel, currents.

    ``data``: ``{"time": t, name: values}`` (``RunResult.data()``), or the thinned form of
    ``RunResult.display`` / ``cosim.engine.observers.EnvelopeObserver``, where a signal is
    ``(minima, maxima)`` per bin, drawn as the band between them."""
    from matplotlib.figure import Figure
    t = np.asarray(data["time"])
    panels = [(label, [n for n in names if n in data]) for label, names in PANELS]
    panels = [p for p in panels if p[1]]
    if not panels:
        raise UsageError("plot_run: the data hold none of the signals it draws "
                         f"({', '.join(n for _, names in PANELS for n in names)})")
    fig = Figure(figsize=(10, 1.9 * len(panels)))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (label, names) in zip(axes, panels):
        for k, name in enumerate(names):
            value = data[name]
            short = name.split(".", 1)[-1]
            color = f"C{k}"
            if isinstance(value, tuple):
                lo, hi = (np.asarray(v) for v in value)
                if np.array_equal(lo, hi):
                    ax.plot(t, lo, lw=0.7, color=color, label=short)
                else:  # edged: a band of zero height is still a line
                    ax.fill_between(t, lo, hi, step="post", alpha=0.35, color=color,
                                    edgecolor=color, linewidth=0.5, label=short)
            else:
                ax.plot(t, value, lw=0.7, color=color, label=short)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        if len(names) > 1:
            ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time [s]")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi, metadata={"Software": None} if path.suffix == ".png" else None)
    return path
