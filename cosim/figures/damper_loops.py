"""The paper's Fig. 3: the MR damper's force loops under harmonic excitation, sampled from
``damper_fmu.physics``, drawn, and written as a figure and a CSV.

``x(t) = A sin(2 pi f t)``, so ``v(t) = 2 pi f A cos(2 pi f t)``; the paper's test is
A = 4 mm, f = 4 Hz, currents 0 to 1 A. (Its text says "from 0.0 A to 1.0 A with
increment of 3.0 A", which cannot be right; we take 0.25 A steps, five loops.)

The loops are the figure's data, sampled here from the damper's physics alone (no study:
``mr-cosim compare``'s figures, `cosim.figures.compare.write_figures`, draw Fig. 3 too);
the energy a loop dissipates is `cosim.studies.damper_loops.dissipated_energy`, the
command ``mr-cosim damper-loops`` is `cosim.cli.damper_loops`.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from damper_fmu import physics

from cosim.figures import style as figures


def harmonic_loop(params: physics.DamperParams, current: float, amplitude: float = 0.004,
                  frequency: float = 4.0, samples: int = 2001):
    """One period of the loop: ``(t [s], x [m], v [m/s], F [N])``, constant ``current`` [A]."""
    t = np.linspace(0.0, 1.0 / frequency, samples)
    w = 2 * math.pi * frequency
    x = amplitude * np.sin(w * t)
    v = amplitude * w * np.cos(w * t)
    force = np.array([physics.mr_force(xi, vi, current, params) for xi, vi in zip(x, v)])
    return t, x, v, force


def loops_figure(loops: dict, amplitude: float = 0.004, frequency: float = 4.0):
    """Fig. 3 from ``{current [A]: harmonic_loop(...)}``: (a) force against displacement,
    (b) force against velocity; one legend beside the panels, outside both, so that it
    covers no loop. Matplotlib's object API only (``cosim.figures.style``)."""
    from matplotlib import colormaps
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    currents = sorted(loops)
    fig = figures.new_figure(11.0, 4.6)
    ax1, ax2 = fig.subplots(1, 2)
    cmap = colormaps["viridis"]
    handles = []
    for k, i in enumerate(currents):
        _, x, v, force = loops[i]
        color = cmap(0.9 * k / max(1, len(currents) - 1))
        # the 0 A loop (the off-state) drawn dashed and on top: it is the one to compare
        style = {"color": color, "linewidth": 1.4, "linestyle": "--" if i == 0 else "-",
                 "zorder": 4 if i == 0 else 3}
        ax1.plot(x * 1e3, force, **style)
        ax2.plot(v, force, **style)
        handles.append(Line2D([], [], label=f"I = {i:.2f} A", **style))
    ax1.set(xlabel="displacement [mm]", ylabel="damper force [N]")
    ax1.set_title("(a) force-displacement", fontsize=10)
    ax2.set(xlabel="velocity [m/s]", ylabel="damper force [N]")
    ax2.set_title("(b) force-velocity", fontsize=10)
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
        ax.yaxis.set_major_locator(MaxNLocator(nbins=7))
        ax.tick_params(labelsize=8)
        ax.axhline(0.0, color="0.5", linewidth=0.6, zorder=1)
        ax.axvline(0.0, color="0.5", linewidth=0.6, zorder=1)
    figures.figure_legend(fig, handles, ncol=1, where="center right")
    figures.set_title(fig, "Fig. 3: MR damper loops under harmonic excitation",
                      f"x(t) = {amplitude * 1e3:g} mm · sin(2π · {frequency:g} Hz · t), "
                      f"constant coil current {currents[0]:g} to {currents[-1]:g} A")
    return fig


def write_loops(out_dir: Path, params: physics.DamperParams = physics.DamperParams(),
                currents=(0.0, 0.25, 0.5, 0.75, 1.0), amplitude: float = 0.004,
                frequency: float = 4.0, format: str = "png", dpi: float = 150) -> dict:
    """Write ``damper_loops.csv`` and the figure ``damper_loops.<format>`` ("png", "svg"
    or "pdf", at ``dpi``) into ``out_dir``; return ``{"csv": path, "figure": path,
    <format>: path}`` (so ``["png"]`` is the figure of the default format)."""
    fmt = figures.check_format(format)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    loops = {i: harmonic_loop(params, i, amplitude, frequency, samples=401) for i in currents}
    csv_path = out_dir / "damper_loops.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["time", "defl", "defl_rate"] + [f"F_{i:.2f}A" for i in currents])
        t, x, v, _ = loops[currents[0]]
        for k in range(len(t)):
            writer.writerow([f"{t[k]:.6g}", f"{x[k]:.6g}", f"{v[k]:.6g}"]
                            + [f"{loops[i][3][k]:.6g}" for i in currents])
    fig = loops_figure(loops, amplitude, frequency)
    path = figures.save(fig, out_dir / "damper_loops", fmt, dpi)
    return {"csv": csv_path, "figure": path, fmt: path}
