"""The co-simulation master's Python API: load a system, pick a parameter set, give a road,
run, get a structured result.

    from cosim.master import run
    from cosim.road import generate_road
    result = run("fmus/FullVehicle.ssp", scenario="combined",
                 road=generate_road("D", 40.0, duration=20.0, seed=1), duration=20.0)
    result.metrics["body_acc_rms"], result.data()["vehicle.a_g"]

The master reaches the FMUs only through the ``.fmu`` files named by the SSP system and
fmpy: it never imports the FMUs' Python packages.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import time as _time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from cosim.algorithm import (ALGORITHMS, CosimError, FmuSlave, Route, SystemInputs, check_core,
                             initialise, lagging_inputs, run_steps)
from cosim.lifecycle import (Interrupted, OutputFolder, check_signals, deferred_signals,
                             os_error_message, temporary_directory)
from cosim.metrics import METRICS
from cosim.params import check_value
from cosim.observers import (ComfortObserver, CsvRecorder, EnvelopeObserver, MemoryRecorder,
                             MetricsObserver, ProgressObserver, read_result_csv)
from cosim.system import SystemDescriptionError, check_system, open_system, parameter_set

DEFAULT_SYSTEM = Path("fmus") / "FullVehicle.ssp"
#: Gauss-Seidel order: the plant steps on the damper forces of t_k, the controller samples
#: the plant at t_{k+1}, the dampers give the forces of t_{k+1} (see cosim.algorithm).
DEFAULT_ORDER = ("vehicle", "controller", "damper_FL", "damper_FR", "damper_RL", "damper_RR")
CORNERS = ("FL", "FR", "RL", "RR")
#: What the paper's evaluation needs, recorded by default.
DEFAULT_RECORD = (
    ("road_FL", "road_FR", "road_RL", "road_RR")
    + tuple(f"vehicle.{n}" for n in ("z_g", "theta", "phi", "a_g", "alpha_theta", "alpha_phi"))
    + tuple(f"vehicle.{k}_{c}" for k in ("defl", "defl_rate", "tyre_load_dyn") for c in CORNERS)
    + tuple(f"damper_{c}.{k}" for k in ("F", "I_eff") for c in CORNERS)
    + tuple(f"controller.I_cmd_{c}" for c in CORNERS)
)
EXTRAPOLATIONS = ("midpoint", "none")


@dataclass(frozen=True)
class RunSettings:
    """Everything that defines a run, as written to ``summary.json``."""

    system: str
    scenario: str
    duration: float  # [s]
    step: float  # communication step [s]
    algorithm: str
    extrapolation: str
    output_interval: float  # [s]
    order: tuple
    parameters: dict = field(default_factory=dict)  # overrides "component.variable" -> value
    road: dict = field(default_factory=dict)
    replaced: dict = field(default_factory=dict)  # component -> FMU path put in its place


@dataclass
class RunResult:
    settings: RunSettings
    metrics: dict
    n_steps: int
    wall_time_s: float
    #: [s]: read_s (reading and checking the system), load_s (extracting and instantiating
    #: the FMUs), init_s (initialisation), step_s (the steps), close_s; wall_time_s is the
    #: whole call of run(), their sum
    timing: dict = field(default_factory=dict)
    status: str = "ok"  # "ok", "failed" or "interrupted"
    error: Optional[str] = None
    time_reached: Optional[float] = None  # [s] the last communication point completed
    csv_path: Optional[Path] = None
    #: the recorded signals thinned for a figure while the run went (at most 2000 min/max
    #: bins each, cosim.observers.EnvelopeObserver): ``{"time": t, name: (min, max)}``
    display: Optional[dict] = None
    loop: Optional[str] = None  # the stepping loop that ran: "c" or "python"
    #: the unit of every recorded signal (from the FMUs' model descriptions) and of every
    #: metric, ``{"time": "s", "vehicle.a_g": "m/s2", "body_acc_rms": "m/s^2", ...}``
    units: dict = field(default_factory=dict)
    #: ISO 2631-1 comfort figures (cosim.comfort: Wk of the body heave, We of pitch and
    #: roll; weighted RMS, VDV, crest factor, MTVV), their units in ``units``
    comfort: dict = field(default_factory=dict)
    _data: Optional[dict] = None

    def data(self) -> dict:
        """The recorded time series ``{"time": ..., "vehicle.a_g": ..., ...}``; for a run
        that failed or was interrupted, the rows up to there."""
        if self._data is None and self.csv_path is not None:
            self._data = read_result_csv(self.csv_path)
        return self._data

    def as_array(self) -> np.ndarray:
        """The recorded rows as a numpy structured array, ``time`` first, as
        ``fmpy.simulate_fmu`` returns them: ``fmpy.util.write_csv`` and ``plot_result``
        take it."""
        data = self.data()
        names = list(data)
        out = np.empty(len(data["time"]), dtype=[(n, np.float64) for n in names])
        for n in names:
            out[n] = data[n]
        return out

    def as_dataframe(self):
        """The recorded rows as a pandas DataFrame indexed by ``time`` (pandas is not a
        dependency: an ImportError says how to get it)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("RunResult.as_dataframe needs pandas, which is not installed: "
                              "pip install pandas (or use as_array() or data())") from None
        data = self.data()
        return pd.DataFrame({k: v for k, v in data.items() if k != "time"},
                            index=pd.Index(data["time"], name="time"))

    def summary(self) -> dict:
        """What ``summary.json`` holds; strict JSON (`strict_json`): a number that is not
        finite (a metric of a run that diverged) is None, and ``"non_finite"`` names it with
        its value (``{"metrics.body_acc_rms": "inf"}``)."""
        return strict_json({
            "status": self.status, "error": self.error, "time_reached": self.time_reached,
            "settings": _jsonable(asdict(self.settings)), "metrics": self.metrics,
            "comfort": self.comfort,
            "n_steps": self.n_steps, "wall_time_s": self.wall_time_s,
            "timing": self.timing, "loop": self.loop, "units": self.units,
            "real_time_factor": (self.settings.duration / self.wall_time_s
                                 if self.wall_time_s > 0 else None)})


def finite_only(obj, path: str = "", found: Optional[dict] = None):
    """``(obj with every float that is not finite replaced by None, {path: "inf", ...})``;
    paths are dotted keys and list indices (``metrics.body_acc_rms``, ``rows.3.x``)."""
    found = {} if found is None else found
    if isinstance(obj, dict):
        return {k: finite_only(v, f"{path}.{k}" if path else str(k), found)[0]
                for k, v in obj.items()}, found
    if isinstance(obj, (list, tuple)):
        return [finite_only(v, f"{path}.{i}" if path else str(i), found)[0]
                for i, v in enumerate(obj)], found
    if isinstance(obj, (float, np.floating)) and not math.isfinite(obj):
        found[path] = repr(float(obj))
        return None, found
    return obj, found


def strict_json(obj: dict) -> dict:
    """``obj`` for a strict JSON writer (``allow_nan=False``): numbers that are not finite
    become None and are listed under ``"non_finite"`` with their value, so the reason stays
    beside the null (strict parsers reject the ``Infinity`` and ``NaN`` that Python's json
    writes by default)."""
    clean, found = finite_only(_jsonable(obj))
    if found:
        clean["non_finite"] = {**clean.get("non_finite", {}), **found}
    return clean


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


ENV_MAX_MEMORY_BYTES = "MRSC_MAX_MEMORY_BYTES"
#: The size of a value in timeseries.csv (``%.10g`` and a separator): 12.2 bytes measured on
#: the default recording, at most 18.
CSV_BYTES_PER_VALUE = 12


def max_memory_bytes() -> int:
    """What the rows of an in-memory run may take: ``MRSC_MAX_MEMORY_BYTES`` (``8G``,
    ``500M``, bytes), else 4 GiB or half the machine's memory, whichever is less."""
    from cosim.archive import read_size
    default = 4 * 1024 ** 3
    try:
        default = min(default, os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2)
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        pass
    return read_size(ENV_MAX_MEMORY_BYTES, default)


def check_room(n_rows: int, n_columns: int, out_dir=None, interval: float = 0.0) -> None:
    """Refuse, before anything is allocated, a run whose recorded rows would not fit: in
    memory (no ``out_dir``: ``n_rows * n_columns * 8`` bytes against `max_memory_bytes`)
    or on the disk of ``out_dir`` (the CSV's estimated size against its free space). The
    ``ValueError`` names the figure, the limit and what helps."""
    from cosim.archive import format_bytes
    helps = (f"record less: a longer output interval (output_interval, --output-interval; "
             f"now {interval:g} s), fewer recorded signals (record, --record), or a shorter "
             "duration")
    what = f"{n_rows:,} rows of {n_columns} columns"
    if out_dir is None:
        need, limit = n_rows * n_columns * 8, max_memory_bytes()
        if need > limit:
            raise ValueError(f"the run would keep {what} in memory, {format_bytes(need)}, "
                             f"above the limit of {format_bytes(limit)} (the environment "
                             f"variable {ENV_MAX_MEMORY_BYTES} sets it); {helps}; or give "
                             "an out_dir, so that the rows go to a CSV file as the run goes")
        return
    need = n_rows * n_columns * CSV_BYTES_PER_VALUE
    try:
        free = shutil.disk_usage(out_dir).free
    except OSError:
        return  # the folder's own error comes when the CSV is opened
    if need > free:
        raise ValueError(f"the run would write about {format_bytes(need)} to "
                         f"{Path(out_dir) / 'timeseries.csv'} ({what}, about "
                         f"{CSV_BYTES_PER_VALUE} bytes a value) but {out_dir} has "
                         f"{format_bytes(free)} free; {helps}; or free space or choose "
                         "another folder")


def _positive(name, value, unit):
    """``value`` as a float if it is a finite number > 0, else ValueError naming it."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0 {unit} but was {value}")
    return float(value)


def _steps(duration: float, step: float, what: str = "duration") -> int:
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"{what} must be a whole number of communication steps of {step} s "
                         f"but was {duration} s")
    return n


def _split(name: str):
    """'vehicle.a_g' -> ('vehicle', 'a_g'); 'road_FL' -> (None, 'road_FL')."""
    if "." in name:
        element, connector = name.split(".", 1)
        return element, connector
    return None, name


def run(system=DEFAULT_SYSTEM, scenario: Optional[str] = "combined", road=None,
        duration: float = 20.0, step: float = 0.001, algorithm: str = "gauss-seidel",
        out_dir=None, record=None, output_interval: Optional[float] = None,
        parameters: Optional[dict] = None, order=None, progress: Optional[bool] = None,
        t0: float = 0.0, extrapolation: Optional[str] = None,
        replace: Optional[dict] = None, timed: bool = False, core: str = "auto") -> RunResult:
    """Run the system and return its metrics and recorded time series.

    Parameters
    ----------
    system : path
        SSP file (or folder with ``SystemStructure.ssd``), default ``fmus/FullVehicle.ssp``.
    scenario : str or None
        Parameter set of the SSP to apply (``passive``, ``skyhook``, ``combined``, ...);
        None applies none (the FMUs' own defaults).
    road : cosim.road.RoadProfile
        Feeds the system's input connectors of the same names (``road_FL`` ...); must cover
        ``[t0, t0 + duration]``. None: a flat road (all inputs 0).
    duration, step : float
        Simulated time and communication step [s]; duration a whole number of steps.
    algorithm : "gauss-seidel" or "jacobi"
    out_dir : path or None
        Where ``timeseries.csv`` and ``summary.json`` go; None keeps the rows in memory.
    record : sequence of "component.variable" names, default :data:`DEFAULT_RECORD`
    output_interval : float, default ``step``
        Recording interval [s], a whole number of steps.
    parameters : dict, optional
        Overrides on top of the scenario, ``{"controller.alpha": 0.6, ...}``.
    order : sequence of component names, default :data:`DEFAULT_ORDER`
        Gauss-Seidel order; components not named step after, in the SSD's order.
    progress : bool or None
        Progress bar; None: only on an interactive terminal.
    replace : dict, optional
        ``{"controller": "Other.fmu"}``: run the system with another FMU in place of a
        component. Its interface must fit every connection of that component (each missing
        or mismatched variable is named); the scenario's values for that component are
        applied where the new FMU has a parameter of that name and dropped (logged) where
        it has not.
    timed : bool
        Also measure the time spent inside the per-step FMI calls (``timing["fmi_s"]``);
        for the benchmark, it adds a little overhead of its own.
    core : "auto", "c" or "python"
        The stepping loop: in C (``_mrsc_stepcore``, built when the package is installed),
        in Python, or in C where it is installed ("auto"). Both give the same numbers bit
        for bit; ``RunResult.loop`` tells which ran.
    extrapolation : "midpoint" or "none"
        Gauss-Seidel only (default "midpoint"): inputs whose source steps later in the sweep
        (the damper forces the plant steps on) are extrapolated linearly to the middle of
        the step; Jacobi always holds the values of t_k, as libcosim does.

    Faults
    ------
    A value that the run cannot take (a parameter of the wrong type or outside its declared
    range, an unknown name, a road too short), recorded rows that would not fit (in memory
    without ``out_dir``: `max_memory_bytes`, ``MRSC_MAX_MEMORY_BYTES``; on the disk of
    ``out_dir``: `check_room`) and an FMU that `cosim.archive` refuses (a zip bomb, an
    absolute or ``..`` entry, not a zip) raise ``ValueError`` before any FMU loads;
    an FMU that fails raises :class:`cosim.algorithm.CosimError`; an operating-system
    error while the results are written (a full disk) raises that ``OSError``; SIGINT or
    SIGTERM during the run stops it after the current block of steps and raises
    :class:`cosim.lifecycle.Interrupted` (a KeyboardInterrupt, never a CosimError: the
    signal is kept out of the FMU calls). In the last three cases the exception's
    ``result`` is the :class:`RunResult` up to there (``status`` "failed" or
    "interrupted"), the CSV ends at a whole row, every FMU is freed and every temporary
    folder removed.

    ``out_dir`` belongs to one run at a time (:class:`cosim.lifecycle.OutputFolder`; a
    second run into it is refused, naming the first). A run refused before it starts
    leaves ``summary.json`` with ``"status": "refused"`` and the reason, never the "ok" of
    an earlier run.
    """
    args = (system, scenario, road, duration, step, algorithm, out_dir, record,
            output_interval, parameters, order, progress, t0, extrapolation, replace, timed,
            core)
    with deferred_signals():
        if out_dir is None:
            return _run(*args)
        with OutputFolder(out_dir, command="mr-cosim run"):
            summary = Path(out_dir) / "summary.json"
            with contextlib.suppress(FileNotFoundError):
                summary.unlink()
            try:
                return _run(*args)
            except Exception as exc:
                if not summary.exists():  # refused before it started
                    with contextlib.suppress(OSError):
                        summary.write_text(json.dumps(
                            {"status": "refused", "error": str(exc)}, indent=2,
                            allow_nan=False) + "\n")
                raise


def _run(system, scenario, road, duration, step, algorithm, out_dir, record, output_interval,
         parameters, order, progress, t0, extrapolation, replace, timed, core) -> RunResult:
    called = _time.perf_counter()
    step = _positive("step", step, "s")
    duration = _positive("duration", duration, "s")
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)} but was {algorithm!r}")
    if extrapolation is None:
        extrapolation = "midpoint" if algorithm == "gauss-seidel" else "none"
    if extrapolation not in EXTRAPOLATIONS:
        raise ValueError(f"extrapolation must be one of {', '.join(EXTRAPOLATIONS)} but was "
                         f"{extrapolation!r}")
    if algorithm == "jacobi" and extrapolation != "none":
        raise ValueError("extrapolation 'midpoint' is for gauss-seidel; jacobi holds the "
                         "values of t_k (libcosim's algorithm)")
    check_core(core)
    n_steps = _steps(duration, step)
    every = 1 if output_interval is None else _steps(
        _positive("output_interval", output_interval, "s"), step, "output_interval")
    default_record = record is None
    record = tuple(DEFAULT_RECORD if record is None else record)
    overrides = dict(parameters or {})
    out_dir = None if out_dir is None else Path(out_dir)

    with open_system(system, check=False) as sysd:
        if replace:
            sysd = replace_components(sysd, replace)
        read = {}  # FMU path -> model description, read once
        problems = check_system(sysd, model_descriptions=read)
        if problems:
            raise SystemDescriptionError(str(system), problems)
        values_set = dict(parameter_set(sysd, scenario)) if scenario is not None else {}
        for key, value in overrides.items():
            element, variable = _split(key) if isinstance(key, str) else key
            values_set[(element, variable)] = value
        components = {c.name: c for c in sysd.components}
        names_order = [n for n in (order or DEFAULT_ORDER) if n in components]
        unknown = [n for n in (order or ()) if n not in components]
        if unknown:
            raise ValueError(f"order names unknown component(s) {unknown}; the system has "
                             f"{sorted(components)}")
        names_order += [c.name for c in sysd.components if c.name not in names_order]
        settings = RunSettings(
            system=str(system), scenario=scenario, duration=duration, step=step,
            algorithm=algorithm, extrapolation=extrapolation, output_interval=every * step,
            order=tuple(names_order),
            replaced={k: str(v) for k, v in (replace or {}).items()},
            parameters={f"{e}.{v}": val for (e, v), val in
                        ((_split(k) if isinstance(k, str) else k, val)
                         for k, val in overrides.items())},
            road=_road_info(road))
        mds = {name: read[Path(c.fmu)] for name, c in components.items()}
        if default_record:  # the default names what this system has (a road FMU, say)
            record = _present(sysd, components, record, mds)
        return _run_loaded(sysd, components, names_order, values_set, road, n_steps, step,
                           algorithm, out_dir, record, every, settings, progress, t0,
                           extrapolation, timed, mds, core, called)


def _present(sysd, components, names, mds) -> tuple:
    """The names among ``names`` that this system has (system inputs, component variables)."""
    variables = {name: {v.name for v in md.modelVariables} for name, md in mds.items()}
    out = []
    for name in names:
        element, connector = _split(name)
        if element is None:
            if connector in sysd.inputs:
                out.append(name)
        elif element in components and connector in variables[element]:
            out.append(name)
    return tuple(out)


def replace_components(sysd, replace: dict):
    """The system with other FMUs in place of some components (see :func:`run`)."""
    import dataclasses
    import logging

    from fmpy import read_model_description

    from cosim.system import Component

    names = {c.name for c in sysd.components}
    unknown = sorted(set(replace) - names)
    if unknown:
        raise ValueError(f"replace: unknown component(s) {unknown}; the system has "
                         f"{sorted(names)}")
    components, parameters_of = [], {}
    for c in sysd.components:
        if c.name in replace:
            path = Path(replace[c.name]).expanduser().absolute()
            if not path.is_file():
                raise FileNotFoundError(f"replace {c.name}: no such FMU file: {path}")
            from cosim.archive import check_archive
            check_archive(path, f"replace {c.name}: {path}", kind="FMU")  # ArchiveError
            try:
                md = read_model_description(str(path))
            except Exception as exc:  # fmpy: KeyError, lxml errors, its ValidationError
                raise ValueError(f"replace {c.name}: {path} is not a usable FMU: its "
                                 f"modelDescription.xml cannot be read ({type(exc).__name__}: "
                                 f"{exc})") from None
            parameters_of[c.name] = {v.name for v in md.modelVariables
                                     if v.causality == "parameter"}
            components.append(Component(c.name, path))
        else:
            components.append(c)
    parameter_sets = {}
    for set_name, values in sysd.parameter_sets.items():
        kept = {}
        for (element, variable), value in values.items():
            if element in parameters_of and variable not in parameters_of[element]:
                logging.getLogger("cosim").info(
                    "parameter set %s: %s.%s dropped, the replacement FMU has no such "
                    "parameter", set_name, element, variable)
                continue
            kept[(element, variable)] = value
        parameter_sets[set_name] = kept
    declared = {k: v for k, v in getattr(sysd, "ssd_connectors", {}).items()
                if k not in parameters_of}
    return dataclasses.replace(sysd, components=tuple(components),
                               parameter_sets=parameter_sets, ssd_connectors=declared)


def _units(record_cols, mds, sysd, metrics_obs, comfort_figures=()) -> dict:
    """The unit of each recorded signal (its FMU variable's, or that of the input a system
    connector drives) and of each metric."""
    from cosim.metrics import METRICS
    by_name = {name: {v.name: v for v in md.modelVariables} for name, md in mds.items()}
    units = {"time": "s"}
    for name, _ in record_cols:
        element, connector = _split(name)
        var = by_name.get(element, {}).get(connector) if element is not None else None
        if var is None and element is None:  # a system input: the unit of what it drives
            for con in sysd.connections:
                if con.start_element is None and con.start_connector == connector:
                    var = by_name.get(con.end_element, {}).get(con.end_connector)
                    break
        units[name] = (getattr(var, "unit", None) or "") if var is not None else ""
    computed = set(metrics_obs.result())
    units.update({m.name: m.unit for m in METRICS if m.name in computed})
    from cosim.comfort import UNITS as COMFORT_UNITS
    units.update({name: COMFORT_UNITS[name] for name in comfort_figures})
    return units


def _road_info(road) -> dict:
    if road is None:
        return {"source": "flat"}
    info = {"source": getattr(road, "source", "") or "profile"}
    for key in ("road_class", "speed", "seed", "mode"):
        value = getattr(road, key, None)
        if value is not None:
            info[key] = value
    return info


def _run_loaded(sysd, components, names_order, values_set, road, n_steps, step, algorithm,
                out_dir, record, every, settings, progress, t0, extrapolation, timed, mds, core,
                called):
    variables = {name: {v.name: v for v in md.modelVariables} for name, md in mds.items()}

    # every parameter of the set must be a parameter of its component (checked before load)
    start_values = {name: {} for name in components}
    for (element, variable), value in values_set.items():
        if element not in components:
            raise ValueError(f"parameter {element}.{variable}: unknown component {element!r}; "
                             f"the system has {sorted(components)}")
        var = variables[element].get(variable)
        if var is None or var.causality not in ("parameter", "input"):
            import difflib
            settable = [v for v, d in variables[element].items()
                        if d.causality in ("parameter", "input")]
            close = difflib.get_close_matches(variable, settable, 1)
            hint = f"; did you mean {element}.{close[0]}?" if close else ""
            raise ValueError(f"parameter {element}.{variable}: {element} has no parameter "
                             f"{variable!r}{hint}")
        start_values[element][variable] = check_value(var, value, f"{element}.{variable}")

    # the value vector: system inputs first, then the outputs that are read
    index = {}

    def slot(key):
        if key not in index:
            index[key] = len(index)
        return index[key]

    for name in sysd.inputs:
        slot((None, name))
    sources = {}  # (element, connector) of an input -> (element, connector) of its source
    for con in sysd.connections:
        if con.end_element is None:
            continue  # a system output: nothing to drive
        sources[(con.end_element, con.end_connector)] = (con.start_element, con.start_connector)
        slot((con.start_element, con.start_connector))
    wanted = []
    for name in list(record) + [m.signal for m in METRICS]:
        element, connector = _split(name)
        key = (element, connector)
        if element is not None and element not in components:
            raise ValueError(f"record {name}: unknown component {element!r}; the system has "
                             f"{sorted(components)}")
        if element is None and connector not in sysd.inputs:
            raise ValueError(f"record {name}: the system has no input {connector!r}")
        if element is not None:
            var = variables[element].get(connector)
            if var is None:
                import difflib
                close = difflib.get_close_matches(connector, list(variables[element]), 1)
                hint = f"; did you mean {element}.{close[0]}?" if close else ""
                raise ValueError(f"record {name}: {element} has no variable {connector!r}{hint}")
            if var.causality == "input":
                key = sources[key]  # an input is recorded as the value that drives it
            elif var.causality != "output":
                raise ValueError(f"record {name}: only outputs and inputs can be recorded, "
                                 f"not a {var.causality}")
        wanted.append((name, slot(key)))
    record_cols = [(n, i) for n, i in wanted[:len(record)]]
    metric_cols = {name: i for name, i in wanted[len(record):]}
    metrics = [m for m in METRICS if m.signal in metric_cols]
    check_room(n_steps // every + 1, len(record_cols) + 1, out_dir, step * every)
    values = np.zeros(len(index))

    # the road feeds the system inputs of the same names
    road_slots, road_cols = [], []
    if road is not None:
        from cosim.road import TRACK_COLUMNS
        for j, name in enumerate(TRACK_COLUMNS):
            if (None, name) in index:
                road_slots.append(index[(None, name)])
                road_cols.append(j)
        missing = [n for n in sysd.inputs if n not in TRACK_COLUMNS]
        if missing:
            raise ValueError(f"the road gives {', '.join(TRACK_COLUMNS)} but the system also "
                             f"has inputs {missing}")
        t_end = t0 + n_steps * step
        if road.time[0] > t0 + 1e-12 or road.time[-1] < t_end - 1e-9:
            raise ValueError(f"the road covers [{road.time[0]}, {road.time[-1]}] s but the run "
                             f"needs [{t0}, {t_end}] s")
    road_cols = np.array(road_cols, dtype=int)

    def road_rows(start, stop):
        """The road under the four tyres at communication points start .. stop - 1."""
        times = np.minimum(t0 + np.arange(start, stop) * step, road.time[-1])
        return road.sample(times)[:, road_cols]
    external = SystemInputs(road_slots, road_rows) if road is not None else None

    csv_path = None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        csv_path = out_dir / "timeseries.csv"
        recorder = CsvRecorder(csv_path, [n for n, _ in record_cols], [i for _, i in record_cols],
                               every)
    else:
        recorder = MemoryRecorder([n for n, _ in record_cols], [i for _, i in record_cols],
                                  every, n_steps // every + 1)
    signals = list(dict.fromkeys(m.signal for m in metrics))
    metrics_obs = MetricsObserver(signals, [metric_cols[s] for s in signals], metrics)
    progress_obs = ProgressObserver(n_steps, settings.scenario or "run", enabled=progress)
    display_obs = EnvelopeObserver([n for n, _ in record_cols], [i for _, i in record_cols],
                                   n_steps + 1)
    comfort_obs = ComfortObserver(dict(wanted), step)
    observers = [recorder, metrics_obs, progress_obs, display_obs, comfort_obs]

    started = _time.perf_counter()
    marks = {}
    loop = None
    fmi_time = 0.0
    status, error = "ok", None
    with contextlib.ExitStack() as stack:
        work = stack.enter_context(temporary_directory("run"))
        slaves, unzipped = {}, {}
        for name in names_order:
            fmu = Path(components[name].fmu)
            if fmu not in unzipped:  # once per FMU file: its instances share it
                from cosim.archive import extract  # limits, refused entries (cosim.archive)
                try:
                    inside = fmu.relative_to(Path(sysd.root)).as_posix()
                    label = f"{inside} in {sysd.source}" if sysd.source else str(fmu)
                except ValueError:
                    label = str(fmu)
                unzipped[fmu] = extract(fmu, work / f"fmu{len(unzipped)}", label, kind="FMU")
            slave = FmuSlave(name, fmu, work, mds[name], timed=timed, unzip_dir=unzipped[fmu])
            stack.callback(slave.close)
            slaves[name] = slave
        inputs_of = {name: [(e, c) for (e, c) in sources if e == name] for name in names_order}
        lagging = lagging_inputs(names_order, [[sources[key][0] for key in inputs_of[name]]
                                               for name in names_order])
        routes = []
        for name, lag in zip(names_order, lagging):
            inputs = inputs_of[name]
            outputs = [key for key in index if key[0] == name]
            slaves[name].connect([c for _, c in inputs], [c for _, c in outputs])
            routes.append(Route(slaves[name], [index[sources[key]] for key in inputs],
                                [index[key] for key in outputs],
                                extrapolate=lag if extrapolation == "midpoint" else None))
        marks["loaded"] = _time.perf_counter()
        try:
            check_signals("while the FMUs were loaded")
            for name in names_order:
                slaves[name].setup(t0)
                slaves[name].set_start_values(start_values[name])
            for name in names_order:
                slaves[name].enter_initialization_mode()
            if external is not None:
                values[external.slots] = external.rows(0, 1)[0]
            initialise(routes, values)
            for name in names_order:
                slaves[name].exit_initialization_mode()
            for r in routes:
                if len(r.outputs):
                    values[r.outputs] = r.slave.get_outputs()
            for obs in observers:
                obs.observe(0, np.array([t0]), values[np.newaxis, :])
            marks["initialised"] = _time.perf_counter()
            check_signals("at initialisation", t0)
            fmi_before = sum(sl.fmi_time for sl in slaves.values())
            loop = run_steps(routes, values, n_steps, step, algorithm, t0, external, observers,
                             core=core)
            marks["stepped"] = _time.perf_counter()
            fmi_time = sum(sl.fmi_time for sl in slaves.values()) - fmi_before
        except CosimError as exc:
            status, error = "failed", str(exc)
            failure = exc
        except Interrupted as exc:
            status, error = "interrupted", str(exc)
            failure = exc
        except OSError as exc:  # writing the results: a full disk, a file-size limit
            status, error = "failed", os_error_message(exc, "writing the results")
            failure = exc
        else:
            failure = None
        finally:
            for obs in observers:
                obs.close()
    ended = _time.perf_counter()
    wall = ended - called
    timing = {"read_s": started - called, "load_s": marks.get("loaded", ended) - started}
    if "initialised" in marks:
        timing["init_s"] = marks["initialised"] - marks["loaded"]
    if "stepped" in marks:
        timing["step_s"] = marks["stepped"] - marks["initialised"]
        timing["close_s"] = ended - marks["stepped"]
    if timed:
        timing["fmi_s"] = fmi_time
    if failure is None:
        reached = t0 + n_steps * step
    else:
        reached = getattr(failure, "time", None)
        if reached is None or isinstance(failure, OSError):
            reached = recorder.last_time
    comfort_figures = comfort_obs.result()
    result = RunResult(settings=settings, metrics=metrics_obs.result(), n_steps=n_steps,
                       wall_time_s=wall, timing=timing, status=status, error=error,
                       time_reached=reached,
                       csv_path=csv_path, loop=loop or getattr(failure, "loop", None),
                       display=display_obs.data(), comfort=comfort_figures,
                       units=_units(record_cols, mds, sysd, metrics_obs, comfort_figures),
                       _data=recorder.data() if isinstance(recorder, MemoryRecorder) else None)
    if out_dir is not None:
        (out_dir / "summary.json").write_text(json.dumps(result.summary(), indent=2,
                                                         allow_nan=False) + "\n")
    if failure is not None:
        failure.result = result
        raise failure
    return result
