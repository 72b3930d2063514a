"""The signals of one run, or of several overlaid, one signal per panel: what ``mr-cosim plot``
draws (its command is `cosim.cli.plot`), and `plot` of the public face (``from cosim import
plot``). One reason to change: how recorded signals are read and drawn.

    mr-cosim plot runs/combined                                  # the body signals
    mr-cosim plot runs/passive runs/combined vehicle.a_g vehicle.defl_FR --from 2 --to 4
    mr-cosim plot result.csv der(x) --out x.svg                  # any FMI cross-check CSV
    mr-cosim plot out.csv a_g --fmu fmus/VehiclePlant.fmu        # its units and words

A RESULT is a run folder (``timeseries.csv`` and ``summary.json``, as ``mr-cosim run --out``
writes it: its summary names the system, whose FMUs' model descriptions give each panel's
description and unit; scenario, seed, road and step go into the title and the legend) or a
CSV file of the FMI cross-check rules (first column ``time``, quoted names, as
``fmpy.util.write_csv`` writes it; its units and descriptions come from ``--fmu FILE``,
``fmus=`` in Python, else they are unknown). Units are typeset (``m/s²``, ``N·s/m``:
`cosim.figures.style.unit_text`); a panel's title is the description beside the raw name.
The arguments are told apart by what they are: the first is always a RESULT; each one after
it that is an existing file or folder is another RESULT, overlaid in a style of its own; the
first that is not, and every one after it, is a SIGNAL (a column name). No SIGNAL: the
body's heave, pitch and roll accelerations and angles where the RESULTs hold them, else
their first four columns.

From Python, :func:`plot` takes paths or :class:`cosim.engine.results.RunResult` objects and
returns the :class:`matplotlib.figure.Figure` (or writes it, ``out=``). Long series are
drawn as their min/max envelope at screen resolution (:func:`cosim.figures.style.envelope`: no
peak is lost); matplotlib's object API only, so a notebook's backend is left as it is.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Optional

import numpy as np

from cosim.figures import style as figures
from cosim.errors import UsageError

#: What a car's run is drawn with when no SIGNAL is named: the body's heave, pitch and
#: roll accelerations (the paper's comfort signals), then its heave, pitch and roll.
BODY_SIGNALS = ("vehicle.a_g", "vehicle.alpha_theta", "vehicle.alpha_phi",
                "vehicle.z_g", "vehicle.theta", "vehicle.phi")
#: Columns drawn by default from a CSV that holds none of :data:`BODY_SIGNALS`.
DEFAULT_COLUMNS = 4
#: The looks of overlaid runs whose scenarios do not tell them apart: the first wide and
#: grey at the back, the second thin and vermillion on top, then dashed blue, dash-dotted
#: bluish green, dotted reddish purple (`figures.OKABE_ITO`: apart for colour-blind eyes).
RUN_STYLES = (
    {"color": "0.45", "linestyle": "-", "linewidth": 1.7, "zorder": 2},
    {"color": figures.OKABE_ITO[1], "linestyle": "-", "linewidth": 0.9, "zorder": 5},
    {"color": figures.OKABE_ITO[0], "linestyle": "--", "linewidth": 1.2, "zorder": 4},
    {"color": figures.OKABE_ITO[2], "linestyle": "-.", "linewidth": 1.2, "zorder": 3},
    {"color": figures.OKABE_ITO[3], "linestyle": ":", "linewidth": 1.4, "zorder": 3},
)
SINGLE_STYLE = {"color": figures.OKABE_ITO[0], "linestyle": "-", "linewidth": 0.8, "zorder": 3}


@dataclass
class Result:
    """One RESULT read for plotting."""

    source: str  # how errors name it: the path as given, or "RunResult 'passive'"
    name: str  # a short name: the run folder's or the file's
    data: dict  # {"time": t, name: values}
    units: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)  # summary.json's "settings" ({} for a CSV)
    folder: Optional[Path] = None  # where the default figure goes
    variables: dict = field(default_factory=dict)  # {name: Variable} of its FMUs, if known

    @property
    def columns(self) -> list:
        return [n for n in self.data if n != "time"]


# ------------------------------------------------------------------- the FMUs' words
@dataclass(frozen=True)
class Variable:
    """What an FMU's model description says of a variable: its unit (``None``: none
    declared) and its description, without a unit it may end with."""

    unit: Optional[str]
    description: str


def fmu_variables(fmu, instance: Optional[str] = None) -> dict:
    """``{name: Variable}`` of every variable of the FMU file ``fmu`` (read with fmpy's
    ``read_model_description``); names ``instance.variable`` where ``instance`` is given,
    else the bare variable names (as ``fmpy simulate`` records them). An unreadable FMU is
    refused naming it."""
    from fmpy import read_model_description
    try:
        md = read_model_description(str(fmu), validate=False)
    except Exception as exc:  # fmpy raises what zipfile and lxml raise
        raise UsageError(f"--fmu {fmu}: cannot read its modelDescription.xml "
                         f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
                         ) from None
    out = {}
    for v in md.modelVariables:
        unit = getattr(v, "unit", None)
        if unit is None and getattr(v, "declaredType", None) is not None:
            unit = getattr(v.declaredType, "unit", None)
        name = f"{instance}.{v.name}" if instance else v.name
        out[name] = Variable(unit, figures.plain_description(v.description))
    return out


def system_variables(system) -> dict:
    """``{instance.variable: Variable}`` of every component of the SSP ``system`` (a run's
    ``settings.system``); ``{}`` when the system cannot be read (a run folder moved away
    from its system): the figure then has the units summary.json records."""
    from cosim.engine.ssp import open_system
    try:
        with open_system(system, check=False) as sysd:
            out = {}
            for comp in sysd.components:
                out.update(fmu_variables(comp.fmu, comp.name))
            return out
    except Exception:  # no FMU's words: the figure keeps the recorded units
        return {}


def lookup(variables: dict, signal: str) -> Optional[Variable]:
    """The :class:`Variable` of a recorded ``signal``: by its full name, else (a CSV of one
    FMU recorded as ``instance.variable``) by the name after the instance."""
    if signal in variables:
        return variables[signal]
    if "." in signal:
        return variables.get(signal.split(".", 1)[1])
    return None


# --------------------------------------------------------------------------- reading
def _read_csv(path: Path) -> dict:
    """A cross-check CSV as ``{name: array}``: ``cosim.engine.observers.read_result_csv`` with
    one clear ``ValueError`` for whatever makes the file unusable."""
    from cosim.engine.observers import read_result_csv
    try:
        with path.open("rb") as fh:
            head = fh.readline()
            first_row = fh.readline()
        head.decode("utf-8")
    except UnicodeDecodeError:
        raise UsageError(f"{path} is not a CSV file (its first line is not text)") from None
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror or exc}") from None
    import csv
    # the header as read_result_csv reads it: a quoted name may hold commas
    names = [h.strip() for h in next(csv.reader([head.decode("utf-8-sig").rstrip("\r\n")]), [])]
    if not head.strip():
        raise UsageError(f"{path} is empty: a result CSV starts with a header line "
                         '"time","name",...')
    if names[0] != "time":
        raise UsageError(f"{path} is not a result CSV: its first column must be 'time' "
                         f"(the FMI cross-check rules) but is {names[0][:40]!r}")
    if not first_row.strip():
        raise UsageError(f"{path} holds a header but no rows")
    import warnings
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's "empty input file" warning
            data = read_result_csv(path)
    except IndexError:  # more names than columns: a header that does not fit the rows
        raise UsageError(f"{path} cannot be read as a result CSV: its header names "
                         f"{len(names)} columns but its rows hold fewer") from None
    except UnicodeDecodeError:
        raise UsageError(f"{path} is not a CSV file (it is not text)") from None
    except ValueError as exc:
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UsageError(f"{path} cannot be read as a result CSV of {len(names)} numeric "
                         f"columns: {detail}") from None
    t = data.get("time")
    if t is None or len(t) == 0:
        raise UsageError(f"{path} holds a header but no rows")
    back = np.flatnonzero(np.diff(t) < 0)
    if len(back):
        i = int(back[0])
        raise UsageError(f"{path}: time must not decrease but goes from {t[i]:g} to "
                         f"{t[i + 1]:g} s at data row {i + 2}")
    return data


def _read_summary(path: Path) -> dict:
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror or exc}") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path} is not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise UsageError(f"{path} is not a run's summary (a JSON object)")
    return doc


def read_result(source) -> Result:
    """A RESULT: a run folder, a CSV file (with the ``summary.json`` beside it when it is a
    run's ``timeseries.csv``), or a :class:`cosim.engine.results.RunResult`."""
    if hasattr(source, "data") and hasattr(source, "settings"):  # a RunResult
        from dataclasses import asdict, is_dataclass
        settings = asdict(source.settings) if is_dataclass(source.settings) else \
            dict(source.settings or {})
        name = settings.get("scenario") or "run"
        data = source.data()
        if not data or "time" not in data or not len(data["time"]):
            raise UsageError(f"RunResult {name!r} holds no recorded rows")
        folder = Path(source.csv_path).parent if getattr(source, "csv_path", None) else None
        return Result(f"RunResult {name!r}", name, data, dict(source.units or {}), settings,
                      folder, _run_variables(settings))
    path = Path(source)
    if path.is_dir():
        csv = path / "timeseries.csv"
        if not csv.is_file():
            raise FileNotFoundError(f"{path} is a folder without timeseries.csv: a RESULT "
                                    "is a run folder (mr-cosim run --out writes one) or a "
                                    "CSV file")
        folder, name = path, path.absolute().name
    elif path.is_file():
        csv, folder, name = path, None, path.name
    else:
        raise FileNotFoundError(f"no such file or folder: {path} (a RESULT is a run folder "
                                "or a CSV file)")
    summary_path = csv.parent / "summary.json"
    summary = {}
    if csv.name == "timeseries.csv" and summary_path.is_file():
        summary = _read_summary(summary_path)
        if folder is None:
            folder, name = csv.parent, csv.parent.absolute().name
    data = _read_csv(csv)
    units = summary.get("units") if isinstance(summary.get("units"), dict) else {}
    settings = summary.get("settings") if isinstance(summary.get("settings"), dict) else {}
    return Result(str(source), name, data, units, settings, folder, _run_variables(settings))


def _run_variables(settings: dict) -> dict:
    system = settings.get("system")
    return system_variables(system) if isinstance(system, str) and system else {}


# -------------------------------------------------------------------------- choosing
def _check_time(name: str, value) -> Optional[float]:
    if value is None:
        return None
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise UsageError(f"{name} must be a finite time [s] but was {value!r}")
    return float(value)


def window(results, start=None, stop=None) -> tuple:
    """``(start, stop)`` [s] checked: finite, ``start < stop``, and at least two samples of
    every result inside; ``None`` for an open end."""
    start, stop = _check_time("--from", start), _check_time("--to", stop)
    if start is not None and stop is not None and not start < stop:
        raise UsageError(f"the time window from {start:g} to {stop:g} s is "
                         f"{'empty' if start == stop else 'inverted'}: its start (--from) "
                         "must be before its end (--to)")
    for r in results:
        t = r.data["time"]
        n = int(np.count_nonzero(_keep(t, start, stop)))
        if n < 2:
            ask = (f"from {start:g} s" if start is not None else "from the start") + \
                (f" to {stop:g} s" if stop is not None else " to the end")
            raise UsageError(f"the window {ask} holds {n} sample{'s' if n != 1 else ''} of "
                             f"{r.source}, whose time runs from {t[0]:g} to {t[-1]:g} s; "
                             "a plot needs at least 2")
    return start, stop


def _keep(t, start, stop) -> np.ndarray:
    keep = np.ones(len(t), dtype=bool)
    if start is not None:
        keep &= t >= start
    if stop is not None:
        keep &= t <= stop
    return keep


def choose_signals(results, signals=None) -> list:
    """The SIGNALs to draw: those named (each in every result, else a "did you mean"
    error listing what the result has), or by default :data:`BODY_SIGNALS` held by every
    result, else the first :data:`DEFAULT_COLUMNS` columns they share."""
    from cosim.engine.names import did_you_mean
    if signals:
        out = []
        for name in signals:
            for r in results:
                if name not in r.data or name == "time":
                    path_like = any(c in name for c in "/\\") or name.endswith(".csv")
                    not_a_path = (" (nor is it a file or folder: a RESULT must exist)"
                                  if path_like else "")
                    hint = did_you_mean(name, r.columns) or "."
                    raise UsageError(f"{r.source} has no signal {name!r}{not_a_path}"
                                     f"{hint} It has: "
                                     f"{', '.join(r.columns) or 'no signal columns'}")
            if name not in out:
                out.append(name)
        return out
    shared = [c for c in results[0].columns if all(c in r.data for r in results[1:])]
    body = [s for s in BODY_SIGNALS if s in shared]
    if body:
        return body
    if not shared and len(results) == 1:
        raise UsageError(f"{results[0].source} holds no signal, only 'time'")
    if not shared:
        raise UsageError("the RESULTs share no signal: " + "; ".join(
            f"{r.source} has {', '.join(r.columns[:8]) or 'none'}" for r in results))
    return shared[:DEFAULT_COLUMNS]


# ---------------------------------------------------------------------------- naming
def _parts(r: Result) -> dict:
    """What tells a run apart, each as readable text (empty where unknown)."""
    s = r.settings
    road = s.get("inputs") if isinstance(s.get("inputs"), dict) else {}
    speed = road.get("speed")
    scenario = s.get("scenario")
    params = s.get("parameters") if isinstance(s.get("parameters"), dict) else {}
    return {
        "scenario": figures.label(scenario) if scenario else "",
        "seed": figures.seeds_text([road["seed"]]) if road.get("seed") is not None else "",
        "road": (figures.road_text(road.get("road_class"),
                                   float(speed) * 3.6 if speed is not None else None)
                 if road.get("road_class") is not None else
                 "flat road" if road.get("source") == "flat" else ""),
        "step": figures.step_text(s.get("step")) if s.get("step") is not None else "",
        "algorithm": str(s.get("algorithm") or ""),
        "parameters": ", ".join(f"{k}={v}" for k, v in sorted(params.items())),
    }


def names_and_title(results) -> tuple:
    """``(legend names, title, subtitle)``: what the runs share goes to the title, what
    differs between them to the legend (their folder or file names where nothing does)."""
    parts = [_parts(r) for r in results]
    keys = list(parts[0])
    common = {k: parts[0][k] for k in keys if all(p[k] == parts[0][k] for p in parts)}
    differ = [k for k in keys if k not in common]
    names = [", ".join(p[k] for k in differ if p[k]) for p in parts]
    if len(set(names)) < len(names) or not all(names):
        names = [r.name for r in results]
        if len(set(names)) < len(names):
            names = [r.source for r in results]
    if len(results) == 1:
        title = parts[0]["scenario"] or results[0].name
        if parts[0]["scenario"]:
            title += f": {results[0].name}"
    elif common.get("scenario"):
        title = common["scenario"]
    else:
        scenarios = [r.settings.get("scenario") for r in results]
        title = " vs ".join(s if s else r.name for s, r in zip(scenarios, results))
    subtitle = " · ".join(common[k] for k in ("seed", "road", "step")
                          if common.get(k))
    return names, title, subtitle


def styles(results) -> list:
    """A distinct style per run: each controller's own (:data:`figures.CONTROLLER_STYLES`)
    where the scenarios differ and all have one, else :data:`RUN_STYLES` in turn."""
    if len(results) == 1:
        return [dict(SINGLE_STYLE)]
    scenarios = [r.settings.get("scenario") for r in results]
    if len(set(scenarios)) == len(scenarios) and all(s in figures.CONTROLLER_STYLES
                                                    for s in scenarios):
        out = [figures.controller_style(s) for s in scenarios]
        for s in out:
            s.pop("label")
        return out
    return [dict(RUN_STYLES[k % len(RUN_STYLES)]) for k in range(len(results))]


def _unit_label(results, signal: str) -> str:
    """The y axis: the unit of ``signal`` typeset (`figures.unit_text`): what the FMUs
    declare, else what the run recorded; ``no unit declared`` where the FMU (or the run)
    knows the variable but gives it none, ``unit unknown`` where nothing describes it;
    units that differ between the RESULTs side by side."""
    units, known = [], False
    for r in results:
        var = lookup(r.variables, signal)
        unit = var.unit if var is not None and var.unit else r.units.get(signal)
        known = known or var is not None or signal in r.units
        if unit:
            units.append(figures.unit_text(unit))
    units = list(dict.fromkeys(units))
    if not units:
        return "no unit declared" if known else "unit unknown"
    return "[" + " | ".join(units) + "]"


def _panel_title(results, signal: str) -> str:
    """``description (raw name)`` where an FMU describes ``signal``, else the raw name."""
    for r in results:
        var = lookup(r.variables, signal)
        if var is not None and var.description:
            return f"{var.description} ({signal})"
    return signal


# --------------------------------------------------------------------------- drawing
def figure(results, signals=None, start=None, stop=None, dpi: float = figures.DPI):
    """The :class:`~matplotlib.figure.Figure` of ``signals`` (default: see
    :func:`choose_signals`) of ``results`` (:func:`read_result` objects) in the window
    ``[start, stop]`` [s]; ``dpi`` sets the envelopes' resolution."""
    dpi = figures.check_dpi(dpi)
    start, stop = window(results, start, stop)
    signals = choose_signals(results, signals)
    names, title, subtitle = names_and_title(results)
    looks = styles(results)
    fig = figures.new_figure(10.0, 1.2 + 1.7 * len(signals) + (0.35 if len(results) > 1
                                                                else 0.0))
    axes = fig.subplots(len(signals), 1, sharex=True, squeeze=False)[:, 0]
    bins = figures.screen_bins(fig, 0.85, dpi)
    spans = []
    for r in results:
        keep = _keep(r.data["time"], start, stop)
        t = np.asarray(r.data["time"], dtype=float)[keep]
        spans.append((t[0], t[-1]))
    for ax, signal in zip(axes, signals):
        for r, look, name in zip(results, looks, names):
            keep = _keep(r.data["time"], start, stop)
            t = np.asarray(r.data["time"], dtype=float)[keep]
            y = np.asarray(r.data[signal], dtype=float)[keep]
            figures.draw_envelope(ax, t, y, bins, {**look, "label": name}, fill=True,
                                  alpha=0.35)
        ax.set_title(_panel_title(results, signal), fontsize=9)
        ax.set_ylabel(_unit_label(results, signal), fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
        ax.locator_params(axis="y", nbins=5)
    axes[0].set_xlim(min(a for a, _ in spans), max(b for _, b in spans))
    axes[-1].set_xlabel("time [s]", fontsize=9)
    if len(results) > 1:
        from matplotlib.lines import Line2D
        handles = [Line2D([], [], label=name, **look) for name, look in zip(names, looks)]
        figures.figure_legend(fig, handles, ncol=3, where="lower center")
    figures.set_title(fig, title, subtitle)
    return fig


def default_out(results) -> Path:
    """``<run folder>/plot.png`` (``plot_vs_<second>.png`` for an overlay), else
    ``<csv>.plot.png`` beside the first CSV."""
    first = results[0]
    if first.folder is not None:
        folder, stem = first.folder, "plot"
    else:
        path = Path(first.source)
        folder, stem = path.parent, path.stem + ".plot"
    if len(results) > 1:
        other = "_".join(r.name.replace(".csv", "") for r in results[1:])
        stem += "_vs_" + "".join(c if c.isalnum() or c in "-_." else "_" for c in other)
    return folder / (stem + ".png")


def out_format(out) -> str:
    """The format named by ``out``'s extension; anything but png, svg, pdf is refused."""
    suffix = Path(out).suffix.lower().lstrip(".")
    if suffix not in figures.FORMATS:
        allowed = ", ".join("." + f for f in figures.FORMATS)
        raise UsageError(f"--out must end in {allowed} (the format comes from it) but was "
                         f"{str(out)!r}")
    return suffix


def plot(results, signals=None, start=None, stop=None, out=None, dpi: float = figures.DPI,
         fmus=()):
    """The signals of one result or several overlaid; see the module's docstring.

    results : a path (run folder or CSV), a :class:`cosim.engine.results.RunResult`, or a list
    signals : column names, default :func:`choose_signals`'s
    start, stop : float, optional
        The time window [s]; a window that holds fewer than two samples of a result is
        refused with that result's time range.
    out : path, optional
        Write the figure there (format from the extension: png, svg or pdf) and return
        the path; None returns the :class:`~matplotlib.figure.Figure`.
    dpi : resolution of PNG and of the envelopes (default 150)
    fmus : FMU files whose model descriptions give the units and descriptions of the
        signals (bare variable names, or ``instance.variable`` matched by the variable),
        for a CSV recorded elsewhere; a run's own system answers first for its names
    """
    if isinstance(results, (str, Path)) or hasattr(results, "settings"):
        results = [results]
    read = [r if isinstance(r, Result) else read_result(r) for r in results]
    if not read:
        raise UsageError("plot needs at least one RESULT")
    if isinstance(fmus, (str, Path)):
        fmus = [fmus]
    given = {}
    for fmu in fmus or ():
        if not Path(fmu).is_file():
            raise UsageError(f"--fmu {fmu}: no such FMU file")
        given.update(fmu_variables(fmu))
    if given:
        read = [replace(r, variables={**r.variables, **given}) for r in read]
    fmt = out_format(out) if out is not None else None
    fig = figure(read, signals, start, stop, dpi)
    if out is None:
        return fig
    return figures.save(fig, out, fmt, dpi)
