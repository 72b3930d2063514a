"""The paper's figures, redrawn from a :class:`cosim.studies.compare.CompareResult`.

Time histories (Figs. 6-8 and the right-front travel and tyre load): per signal, the whole
run as each controller's min/max envelope at screen resolution (one band per controller,
passive grey at the back, skyhook blue, combined vermillion on top), a zoom window beside
it with every sample as lines (passive wide grey, skyhook dashed blue, combined thin
vermillion: none hides another), and under both the paired difference combined minus
skyhook on the same road, the only place where those two can be told apart over the whole
run.

The y axes carry the units the FMUs declare, typeset (`cosim.figures.style.unit_text`).
Fig. 9: the PSDs on log axes to 25 Hz, units on the axes, with the paper's linear 0-5 Hz
view as a second row; the bin width is in the title (it is set where ``compare`` runs
Welch's method).

Every title names the seed(s), the road and the communication step; every drawing function
takes ``format`` ("png", "svg", "pdf") and ``dpi``; all legends sit outside the axes.
Matplotlib's object API only (see ``cosim.figures.style``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.figures import style as figures
from cosim.figures.signals import system_variables

#: The controllers' colours (kept for callers of the old module); styles in
#: ``cosim.figures.style.CONTROLLER_STYLES``.
COLORS = {c: s["color"] for c, s in figures.CONTROLLER_STYLES.items()}

#: The paired difference combined minus skyhook: the palette's reddish purple, apart from
#: every controller's colour.
DIFFERENCE_COLOR = figures.OKABE_ITO[3]
ZOOM_S = 2.0  # default zoom window [s]
PSD_MAX_HZ = 25.0
PAPER_PSD_MAX_HZ = 5.0

#: Fig. 9's panels: the signal, its caption and its unit where the FMUs do not say one.
PSD_PANELS = (("vehicle.a_g", "(a) vertical acceleration", "m/s2"),
              ("vehicle.alpha_theta", "(b) pitch acceleration", "rad/s2"),
              ("vehicle.alpha_phi", "(c) roll acceleration", "rad/s2"))
#: The time-history figures: file name, signals, their captions and units (the FMUs'
#: units where the system can be read, these where not), title.
HISTORIES = {
    "fig6_body_vertical": (["vehicle.a_g", "vehicle.z_g"],
                           [("(a) heave acceleration", "m/s2"),
                            ("(b) heave displacement", "m")],
                           "Fig. 6: body centre, vertical"),
    "fig7_pitch_angle": (["vehicle.theta"], [("pitch angle", "rad")], "Fig. 7: pitch angle"),
    "fig8_roll_angle": (["vehicle.phi"], [("roll angle", "rad")], "Fig. 8: roll angle"),
    "right_front_travel_tyre_load": (
        ["vehicle.defl_FR", "vehicle.tyre_load_dyn_FR"],
        [("suspension travel", "m"), ("dynamic tyre load", "N")],
        "Sec. V.B: right front suspension travel and dynamic tyre load"),
}


def unit_of(variables: dict, signal: str, default: str) -> str:
    """The unit the FMUs declare for ``signal`` (``variables``:
    `cosim.figures.signals.system_variables`), else ``default``."""
    var = variables.get(signal)
    return var.unit if var is not None and var.unit is not None else default


def _subtitle(result, seeds=None, extra=()) -> str:
    s = getattr(result, "settings", {}) or {}
    return figures.run_subtitle(seeds if seeds is not None else result.seeds[:1],
                                s.get("road_class"), s.get("speed_kmh"), s.get("step"),
                                extra)


def _controllers(data_by_controller: dict) -> list:
    order = list(figures.CONTROLLER_STYLES)
    return sorted(data_by_controller, key=lambda c: order.index(c) if c in order else 99)


def _zoom_window(example: dict, signal: str, width: float):
    """A ``width`` [s] window around the largest excursion of the first controller's
    ``signal`` (passive where present), inside the run."""
    first = _controllers(example)[0]
    t = np.asarray(example[first]["time"], dtype=float)
    y = example[first][signal]
    y = np.maximum(np.abs(y[0]), np.abs(y[1])) if isinstance(y, tuple) else np.abs(y)
    t_peak = float(t[int(np.argmax(y))])
    t0 = min(max(t[0], t_peak - width / 2), max(t[0], t[-1] - width))
    return t0, min(t[-1], t0 + width)


def _series(data: dict, signal: str):
    return np.asarray(data["time"], dtype=float), data[signal]


def time_history_figure(result, signals, labels, title: str, zoom=None, dpi: float = 150,
                        seeds=None):
    """The time-history figure of ``signals`` (each with its axis ``labels``, units in
    brackets) of ``result.example``; ``zoom``: ``(t0, t1)`` [s] or ``None`` (a
    :data:`ZOOM_S` window around the first signal's largest excursion)."""
    example = result.example
    controllers = _controllers(example)
    paired = "combined" in example and "skyhook" in example
    rows = []
    for signal, lab in zip(signals, labels):
        rows.append(("signal", signal, lab))
        if paired:
            rows.append(("difference", signal, lab))
    heights = [1.0 if kind == "signal" else 0.5 for kind, _, _ in rows]
    fig = figures.new_figure(11.5, 0.9 + 2.2 * sum(heights))
    grid = fig.add_gridspec(len(rows), 2, width_ratios=(3.0, 1.25), height_ratios=heights)
    t0, t1 = zoom if zoom is not None else _zoom_window(example, signals[0], ZOOM_S)
    bins = figures.screen_bins(fig, 3.0 / 4.25 * 0.9, dpi)
    full_axes, zoom_axes = [], []
    for r, (kind, signal, lab) in enumerate(rows):
        ax = fig.add_subplot(grid[r, 0], sharex=full_axes[0] if full_axes else None)
        az = fig.add_subplot(grid[r, 1], sharex=zoom_axes[0] if zoom_axes else None)
        full_axes.append(ax)
        zoom_axes.append(az)
        unit = lab[lab.rfind("["):] if "[" in lab else ""
        if kind == "signal":
            for k, c in enumerate(controllers):
                t, y = _series(example[c], signal)
                style = figures.controller_style(c, k)
                figures.draw_envelope(ax, t, y, bins, style, fill=True,
                                      alpha=0.55 if c == "passive" else 0.45)
                keep = (t >= t0) & (t <= t1)
                if isinstance(y, tuple):
                    az.fill_between(t[keep], y[0][keep], y[1][keep], color=style["color"],
                                    alpha=0.4, linewidth=0)
                else:
                    az.plot(t[keep], np.asarray(y)[keep],
                            **{k2: v for k2, v in style.items() if k2 != "label"})
            ax.set_ylabel(lab, fontsize=9)
            ax.axvspan(t0, t1, color="gold", alpha=0.18, linewidth=0, zorder=0)
        else:
            t, yc = _series(example["combined"], signal)
            _, ys = _series(example["skyhook"], signal)
            if isinstance(yc, tuple) or isinstance(ys, tuple):
                ax.text(0.5, 0.5, "difference needs the full series", transform=ax.transAxes,
                        ha="center", va="center", fontsize=8)
                az.set_axis_off()
            else:
                n = min(len(yc), len(ys))
                diff = np.asarray(yc[:n]) - np.asarray(ys[:n])
                style = {"color": DIFFERENCE_COLOR, "linestyle": "-", "linewidth": 0.8,
                         "zorder": 3, "label": "combined − skyhook (same road)"}
                figures.draw_envelope(ax, t[:n], diff, bins, style, fill=True, alpha=0.8)
                keep = (t[:n] >= t0) & (t[:n] <= t1)
                az.plot(t[:n][keep], diff[keep], color=DIFFERENCE_COLOR, linewidth=0.8)
            for a in (ax, az):
                a.axhline(0.0, color="0.3", linewidth=0.6, zorder=1)
            ax.set_ylabel(f"comb. − sky.\n{unit}", fontsize=8)
        for a in (ax, az):
            a.grid(True, alpha=0.3)
            a.tick_params(labelsize=8)
            a.locator_params(axis="y", nbins=4)
    for a in full_axes[:-1] + zoom_axes[:-1]:
        a.tick_params(labelbottom=False)
    full_axes[-1].set_xlabel("time [s]", fontsize=9)
    zoom_axes[-1].set_xlabel("time [s] (zoom)", fontsize=9)
    full_axes[0].set_title("whole run: min/max envelope of the samples", fontsize=9)
    zoom_axes[0].set_title(f"zoom {t0:.2f}-{t1:.2f} s: every sample", fontsize=9)
    zoom_axes[0].set_xlim(t0, t1)
    zoom_axes[0].locator_params(axis="x", nbins=4)
    handles = [_legend_handle(c, k) for k, c in enumerate(controllers)]
    if paired:
        from matplotlib.lines import Line2D
        handles.append(Line2D([], [], color=DIFFERENCE_COLOR, linewidth=3, alpha=0.6,
                              label="combined − skyhook on the same road"))
    handles.append(_zoom_handle())
    _figure_legend(fig, handles)
    figures.set_title(fig, title, _subtitle(result, seeds))
    return fig


def _legend_handle(controller: str, index: int):
    from matplotlib.lines import Line2D
    style = figures.controller_style(controller, index)
    return Line2D([], [], **style)


def _zoom_handle():
    from matplotlib.patches import Patch
    return Patch(color="gold", alpha=0.35, label="zoom window")


def _figure_legend(fig, handles):
    figures.figure_legend(fig, handles, ncol=5, where="lower center")


def psd_figure(result, max_hz: float = PSD_MAX_HZ, paper_hz: float = PAPER_PSD_MAX_HZ,
               variables=None):
    """Fig. 9: the PSDs of ``result.psd`` on log axes to ``max_hz``, and the paper's linear
    view to ``paper_hz`` under them; the units are the FMUs' (``variables``), squared per
    hertz and typeset."""
    variables = variables or {}
    controllers = _controllers(result.psd)
    fig = figures.new_figure(13.0, 7.6)
    axes = fig.subplots(2, len(PSD_PANELS), squeeze=False)
    df = None
    for j, (signal, name, unit) in enumerate(PSD_PANELS):
        top, bottom = axes[0, j], axes[1, j]
        for k, c in enumerate(controllers):
            if signal not in result.psd[c]:
                continue
            f, p = (np.asarray(v, dtype=float) for v in result.psd[c][signal])
            df = float(f[1] - f[0]) if len(f) > 1 else df
            style = figures.controller_style(c, k)
            style.pop("label")
            keep = (f > 0) & (f <= max_hz) & (p > 0)
            top.loglog(f[keep], p[keep], **style)
            near = f <= paper_hz
            bottom.plot(f[near], p[near], **style)
        top.set_xlim(left=max(df or 0.05, 0.05), right=max_hz)
        bottom.set_xlim(0.0, paper_hz)
        bottom.set_ylim(bottom=0.0)
        top.set_title(f"{name}, to {max_hz:g} Hz (log)", fontsize=9)
        bottom.set_title(f"{name}, 0-{paper_hz:g} Hz (the paper's view)", fontsize=9)
        for a in (top, bottom):
            a.set_xlabel("frequency [Hz]", fontsize=9)
            a.set_ylabel(figures.axis_label(
                "PSD", f"({unit_of(variables, signal, unit)})^2/Hz"), fontsize=9)
            a.grid(True, which="major", alpha=0.35)
            a.tick_params(labelsize=8)
        top.grid(True, which="minor", alpha=0.12)
        bottom.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
    _figure_legend(fig, [_legend_handle(c, k) for k, c in enumerate(controllers)])
    extra = (f"Welch, {df:.3g} Hz bins",) if df else ()
    figures.set_title(fig, f"Fig. 9: PSD of the body centre accelerations, mean over "
                      f"{len(result.seeds)} road(s)", _subtitle(result, result.seeds, extra))
    return fig


def draw_figures(result, variables=None, zoom=None, dpi: float = figures.DPI) -> dict:
    """``{name: Figure}`` of the time histories (:data:`HISTORIES`) and Fig. 9, as
    :func:`write_figures` writes them; ``variables``: ``{name: Variable}`` of the FMUs, for
    the units (default: read from the system that ``result.settings["system"]`` names)."""
    if variables is None:
        system = (getattr(result, "settings", None) or {}).get("system")
        variables = system_variables(system) if isinstance(system, str) else {}
    out = {}
    for name, (signals, captions, title) in HISTORIES.items():
        labels = [figures.axis_label(caption, unit_of(variables, signal, unit))
                  for signal, (caption, unit) in zip(signals, captions)]
        out[name] = time_history_figure(result, signals, labels, title, zoom=zoom, dpi=dpi)
    out["fig9_psd"] = psd_figure(result, variables=variables)
    return out


def write_figures(result, out_dir: Path, format: str = "png", dpi: float = figures.DPI,
                  zoom=None, variables=None) -> dict:
    """Every figure into ``out_dir``; returns ``{name: path}`` (the report links them).
    ``format``: "png", "svg" or "pdf"; ``dpi``: resolution [dots per inch]; ``zoom``:
    ``(t0, t1)`` [s] of the time histories' zoom window (default: around the largest
    passive excursion); ``variables``: see :func:`draw_figures`."""
    out_dir = Path(out_dir)
    fmt = figures.check_format(format)
    paths = {}
    for name, fig in draw_figures(result, variables, zoom, dpi).items():
        paths[name] = figures.save(fig, out_dir / name, fmt, dpi)
    from cosim.figures.damper_loops import write_loops
    paths["fig3_damper_loops"] = write_loops(out_dir, format=fmt, dpi=dpi)["figure"]
    return paths
