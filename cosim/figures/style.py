"""What the project's figures share: one style per controller, min/max envelopes at screen
resolution, titles that say which run they show, saving in PNG, SVG or PDF, and a check
that no two texts overlap.

Only matplotlib's object API (:class:`matplotlib.figure.Figure`): no pyplot and no
``matplotlib.use``, so a notebook's backend is left as it is and no display is needed.
"""
from __future__ import annotations

import io
import math
import re
from pathlib import Path

import numpy as np

from cosim.errors import UsageError

FORMATS = ("png", "svg", "pdf")
DPI = 150

#: The colours of every series that shares a panel with another: Okabe and Ito's
#: palette ("Color Universal Design", 2008), made to stay apart under the three common
#: colour-vision deficiencies and in grey print; matplotlib's own 'tab10' is not (its blue
#: and purple, its red and green merge for a deuteranope). Black and yellow are left out:
#: black is the reference lines' colour, yellow is unreadable as a thin line on white.
OKABE_ITO = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9")
#: Line styles that go with :data:`OKABE_ITO`, so that series stay apart without colour.
LINESTYLES = ("-", "--", "-.", ":")
#: Further controllers: the palette's colours that no named controller takes.
_CYCLE = ("#E69F00", "#56B4E9")

#: One look per controller, the same in every figure: colour, line style, width, drawing
#: order (higher on top) and a readable name. Passive wide and grey at the back, skyhook
#: dashed, combined thin and solid on top, so that none hides another; the colours are
#: :data:`OKABE_ITO`'s (blue, vermillion, bluish green, reddish purple), which stay apart
#: for colour-blind readers, and the line styles tell them apart in grey print.
CONTROLLER_STYLES = {
    "passive": {"color": "0.45", "linestyle": "-", "linewidth": 1.7, "zorder": 2,
                "label": "passive damper (1800 N·s/m)"},
    "skyhook": {"color": "#0072B2", "linestyle": "--", "linewidth": 1.3, "zorder": 3,
                "label": "skyhook"},
    "combined": {"color": "#D55E00", "linestyle": "-", "linewidth": 0.9, "zorder": 4,
                 "label": "combined (skyhook + attitude)"},
    "groundhook": {"color": "#009E73", "linestyle": "-.", "linewidth": 1.1, "zorder": 3,
                   "label": "groundhook"},
    "hybrid": {"color": "#CC79A7", "linestyle": ":", "linewidth": 1.3, "zorder": 3,
               "label": "hybrid (sky- and groundhook)"},
}


def series_style(index: int) -> dict:
    """The look of the ``index``-th of several series in one panel: a colour of
    :data:`OKABE_ITO` and a line style of :data:`LINESTYLES`, both different for any two
    of the first four series (colour alone tells six apart)."""
    return {"color": OKABE_ITO[index % len(OKABE_ITO)],
            "linestyle": LINESTYLES[index % len(LINESTYLES)]}


# ---------------------------------------------------------------------------- units
_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def unit_text(unit) -> str:
    """A unit string as it is typeset: exponents raised, products with a middle dot.

    ``"m/s2"`` and ``"m/s^2"`` give ``m/s²``, ``"rad/s2"`` ``rad/s²``, ``"N*s/m"``,
    ``"N.s/m"`` and ``"N s/m"`` give ``N·s/m``, ``"(m/s^2)^2/Hz"`` ``(m/s²)²/Hz``,
    ``"s-1"`` ``s⁻¹``; a number that stands alone (``"1/s"``, ``"1e-3 m"``) is left as it
    is; ``None`` and ``""`` give ``""``."""
    if not unit:
        return ""
    text = str(unit).strip()
    # an exponent: digits (a minus allowed) after a letter or a closing parenthesis,
    # written with "^" or directly ("s2"); "**" as Python writes it
    text = re.sub(r"((?<!\d)[A-Za-z]+|\))(?:\^|\*\*)?(-?\d+)(?![\d.])",
                  lambda m: m.group(1) + m.group(2).translate(_SUPERSCRIPT), text)
    # a product: "*", "." or a space between two unit symbols
    after = "(?<=[A-Za-z⁰¹²³⁴⁵⁶⁷⁸⁹)])"
    text = re.sub(after + r"\s*[*.]\s*(?=[A-Za-z(])|" + after + r"\s+(?=[A-Za-z(])", "·", text)
    return text


def axis_label(quantity: str = "", unit=None) -> str:
    """``quantity [unit]`` with the unit typeset (:func:`unit_text`); ``[unit]`` without a
    quantity; ``unit=None`` (not known): ``quantity`` or ``"unit unknown"``; ``""`` (a
    number without unit): ``quantity [1]``."""
    if unit is None:
        return quantity or "unit unknown"
    shown = unit_text(unit) or "1"
    return f"{quantity} [{shown}]" if quantity else f"[{shown}]"


def plain_description(description) -> str:
    """An FMU variable's description without the unit it may end with (``"Body heave
    acceleration [m/s2]"`` gives ``"Body heave acceleration"``): the unit goes on the axis."""
    text = str(description or "").strip()
    return re.sub(r"\s*\[[^\[\]]*\]$", "", text)


def controller_style(name: str, index: int = 0) -> dict:
    """Line keyword arguments for a controller; an unknown name (the ``index``-th of the
    figure's) gets a colour of :data:`_CYCLE` and a line style of :data:`LINESTYLES`, so
    that two unknown ones in a row differ in colour and any two of four in line style."""
    if name in CONTROLLER_STYLES:
        return dict(CONTROLLER_STYLES[name])
    return {"color": _CYCLE[index % len(_CYCLE)],
            "linestyle": LINESTYLES[index % len(LINESTYLES)], "linewidth": 1.0,
            "zorder": 3, "label": name}


def label(name: str) -> str:
    """The readable name of a controller or scenario."""
    return controller_style(name)["label"]


def new_figure(width: float, height: float):
    """A :class:`~matplotlib.figure.Figure` with the constrained layout (no pyplot)."""
    from matplotlib.figure import Figure
    return Figure(figsize=(width, height), layout="constrained")


DPI_RANGE = (10, 600)


def check_dpi(dpi) -> float:
    """``dpi`` as a float if it lies in :data:`DPI_RANGE`, else ValueError naming it."""
    lo, hi = DPI_RANGE
    if not (isinstance(dpi, (int, float)) and not isinstance(dpi, bool)
            and math.isfinite(dpi) and lo <= dpi <= hi):
        shown = f"{dpi:g}" if isinstance(dpi, (int, float)) else repr(dpi)
        raise UsageError(f"--dpi must be between {lo} and {hi} but was {shown}")
    return float(dpi)


def add_figure_options(parser, formats: bool = True) -> None:
    """``--format png|svg|pdf`` (unless the command takes the format from a file name) and
    ``--dpi``, the same on every command that draws."""
    if formats:
        parser.add_argument("--format", default="png", choices=FORMATS,
                            help="figure format (default png; svg and pdf are vector)")
    parser.add_argument("--dpi", type=float, default=DPI,
                        help=f"resolution of PNG figures and of raster parts of SVG/PDF "
                             f"(default {DPI}, {DPI_RANGE[0]} to {DPI_RANGE[1]})")


def check_format(format: str) -> str:
    fmt = str(format).lower().lstrip(".")
    if fmt not in FORMATS:
        raise UsageError(f"format must be one of {', '.join(FORMATS)} but was {format!r}")
    return fmt


def output_path(path, format=None) -> Path:
    """``path`` with the suffix of ``format``; ``format=None``: the path's own suffix if it
    names a known format, else PNG."""
    path = Path(path)
    if format is None:
        suffix = path.suffix.lower().lstrip(".")
        format = suffix if suffix in FORMATS else "png"
    return path.with_suffix("." + check_format(format))


def save(fig, path, format=None, dpi: float = DPI) -> Path:
    """Write ``fig`` to ``path`` (suffix from ``format``, see :func:`output_path`); ``dpi``
    sets the resolution of PNG and of any raster part of SVG and PDF."""
    if not (float(dpi) > 0):
        raise UsageError(f"dpi must be > 0 but was {dpi!r}")
    out = output_path(path, format)
    out.parent.mkdir(parents=True, exist_ok=True)
    # no tool version or date in the file: the same figure gives the same bytes
    metadata = {".png": {"Software": None}, ".svg": {"Date": None},
                ".pdf": {"CreationDate": None}}[out.suffix]
    # and the SVG's element ids from a fixed salt instead of a random one
    from matplotlib import rc_context
    with rc_context({"svg.hashsalt": "mr-cosim"}):
        fig.savefig(out, format=out.suffix[1:], dpi=dpi, metadata=metadata)
    return out


# ---------------------------------------------------------------------------- titles
def road_text(road_class=None, speed_kmh=None) -> str:
    parts = []
    if road_class is not None:
        parts.append(f"ISO 8608 class {road_class} road")
    if speed_kmh is not None:
        parts.append(f"{float(speed_kmh):g} km/h")
    return ", ".join(parts)


def seeds_text(seeds) -> str:
    """``seed 3``, ``seeds 1-5`` (consecutive) or ``seeds 1, 4, 9``."""
    s = sorted({int(x) for x in seeds})
    if not s:
        return ""
    if len(s) == 1:
        return f"seed {s[0]}"
    if s == list(range(s[0], s[-1] + 1)):
        return f"seeds {s[0]}-{s[-1]}"
    return "seeds " + ", ".join(map(str, s))


def step_text(step) -> str:
    if step is None:
        return ""
    return f"step {float(step) * 1e3:g} ms"


def run_subtitle(seeds=None, road_class=None, speed_kmh=None, step=None, extra=()) -> str:
    """``seed 1 · ISO 8608 class D road, 40 km/h · step 1 ms`` from what is known."""
    parts = [seeds_text(seeds) if seeds is not None else "",
             road_text(road_class, speed_kmh), step_text(step), *extra]
    return " · ".join(p for p in parts if p)


def set_title(fig, title: str, subtitle: str = "") -> None:
    fig.suptitle(title + ("\n" + subtitle if subtitle else ""), fontsize=11)


def figure_legend(fig, handles, ncol: int = 5, where: str = "lower center"):
    """One legend for the whole figure outside every axes (``where``: "lower center",
    "center right", ...; "upper center" runs into a suptitle), so that it covers no data;
    the constrained layout makes room for it (matplotlib >= 3.7; before that it sits at
    the figure's edge)."""
    kw = {"handles": handles, "ncol": max(1, min(len(handles), ncol)), "fontsize": 8,
          "frameon": False}
    try:
        return fig.legend(loc="outside " + where, **kw)
    except ValueError:  # pragma: no cover - matplotlib < 3.7: no "outside" locations
        return fig.legend(loc=where, **kw)


# ------------------------------------------------------------------------- envelopes
def screen_bins(fig, fraction: float = 1.0, dpi: float = DPI) -> int:
    """About one bin per pixel across ``fraction`` of the figure's width at ``dpi``."""
    return max(100, int(fig.get_figwidth() * fraction * dpi))


def envelope(t, y, bins: int):
    """``(t_start, minima, maxima)`` of ``y`` over ``bins`` consecutive runs of samples
    (none lost: each peak is in its bin's maximum or minimum). A series already thinned,
    ``(minima, maxima)`` (``cosim.engine.observers.EnvelopeObserver``), is returned as it is;
    a series of at most ``2 * bins`` samples too (``minima == maxima``)."""
    t = np.asarray(t, dtype=float)
    if isinstance(y, tuple):
        lo, hi = (np.asarray(v, dtype=float) for v in y)
        return t, lo, hi
    y = np.asarray(y, dtype=float)
    n = len(y)
    if n <= 2 * bins:
        return t, y, y
    stride = -(-n // bins)
    starts = np.arange(0, n, stride)
    return t[starts], np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)


def draw_envelope(ax, t, y, bins: int, style: dict, fill: bool = True, alpha: float = 0.35):
    """The min/max band of ``y`` (``fill``), or its two edges as lines (``fill=False``), in
    a controller's style; a series short enough is drawn as a line."""
    tb, lo, hi = envelope(t, y, bins)
    kw = {k: v for k, v in style.items() if k in ("color", "zorder", "label")}
    if np.array_equal(lo, hi):
        return ax.plot(tb, lo, **{k: v for k, v in style.items()})[0]
    if fill:  # edged in the controller's width: a band of zero height is still a line
        return ax.fill_between(tb, lo, hi, step="post", alpha=alpha, edgecolor=style["color"],
                               linewidth=0.7 * style.get("linewidth", 1.0), **kw)
    line = ax.plot(tb, hi, drawstyle="steps-post", linewidth=0.6, **kw)[0]
    kw.pop("label", None)
    ax.plot(tb, lo, drawstyle="steps-post", linewidth=0.6, **kw)
    return line


# ------------------------------------------------------------------ the overlap check
def _boxes(fig, renderer):
    """(description, bbox) of every text a reader reads: titles, axis labels, the tick
    labels that are drawn, offset texts, free texts, and each legend as a whole."""
    out = []

    def text(desc, t):
        if t is not None and t.get_visible() and t.get_text().strip():
            out.append((desc, t.get_window_extent(renderer)))

    suptitle = getattr(fig, "_suptitle", None)
    if suptitle is not None:
        text("suptitle", suptitle)
    for t in fig.texts:
        if t is not suptitle:
            text("figure text", t)
    for k, leg in enumerate(fig.legends):
        if leg.get_visible():
            out.append((f"figure legend {k}", leg.get_window_extent(renderer)))
    for i, ax in enumerate(fig.axes):
        if not ax.get_visible():
            continue
        where = f"axes {i}"
        for name in ("title", "_left_title", "_right_title"):
            text(f"{where} title", getattr(ax, name, None))
        for axis_name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            if not axis.get_visible() or not ax.axison:
                continue
            text(f"{where} {axis_name} label", axis.label)
            text(f"{where} {axis_name} offset", axis.get_offset_text())
            lo, hi = sorted(axis.get_view_interval())
            span = hi - lo
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                loc = tick.get_loc()
                if loc is None or not (lo - 1e-9 * span <= loc <= hi + 1e-9 * span):
                    continue
                for lab in (tick.label1, tick.label2):
                    if lab.get_visible() and lab.get_text().strip():
                        text(f"{where} {axis_name} tick {lab.get_text()!r}", lab)
        for t in ax.texts:
            text(f"{where} text", t)
        leg = ax.get_legend()
        if leg is not None and leg.get_visible():
            out.append((f"{where} legend", leg.get_window_extent(renderer)))
    return out


def _pairs(boxes, edge, tolerance: float) -> list:
    found = []
    for i in range(len(boxes)):
        a_name, a = boxes[i]
        if (a.x0 < edge.x0 - tolerance or a.y0 < edge.y0 - tolerance
                or a.x1 > edge.x1 + tolerance or a.y1 > edge.y1 + tolerance):
            found.append((a_name, "figure edge"))  # clipped: part of it is not drawn
        for b_name, b in boxes[i + 1:]:
            dx = min(a.x1, b.x1) - max(a.x0, b.x0)
            dy = min(a.y1, b.y1) - max(a.y0, b.y0)
            if dx > tolerance and dy > tolerance:
                found.append((a_name, b_name))
    return found


def text_overlaps(fig, tolerance: float = 0.5, format: str = "png", dpi: float = DPI) -> list:
    """Pairs of texts of ``fig`` whose boxes overlap by more than ``tolerance`` pixels
    each way, and ``(text, "figure edge")`` for a text that runs off the figure (its ends
    are clipped), as the figure is laid out when it is written in ``format`` ("png", "svg"
    or "pdf", at ``dpi``): the figure is saved (into memory) by that format's own renderer
    and measured while it draws, so the fonts' metrics and the layout are the file's.
    ``[(a, b), ...]``; empty when every text can be read."""
    fmt = check_format(format)
    found = []

    def measure(event):  # the last draw is the file's (a layout may draw before it)
        found[:] = _pairs(_boxes(fig, event.renderer), fig.bbox, tolerance)

    cid = fig.canvas.mpl_connect("draw_event", measure)
    try:
        fig.savefig(io.BytesIO(), format=fmt, dpi=dpi)
    finally:
        fig.canvas.mpl_disconnect(cid)
    return found
