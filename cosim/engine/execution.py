"""The co-simulation master: runs any FMI 2.0 co-simulation system an SSP describes.

    from cosim.engine.execution import simulate
    result = simulate("fmus/MySystem.ssp", duration=10.0, step=0.01, out_dir="out")
    result.data()["plant.y"], result.units["plant.y"]

It knows no domain. An :class:`Execution` reads and checks the system (no FMU loaded),
then loads the FMUs, binds their connections, sets the parameters, initialises, steps and
frees them; observers watch the value vector as the run goes (recorders, a progress bar,
and whatever a layer on top adds, such as the car's metrics in :mod:`cosim.car.experiment`). Inputs
of the system itself (its SSD-level input connectors) are fed by an input source
(:class:`TableInputs`, or any object with the same four members); every other input must
be connected, and each one that is not is named before anything loads.

The master reaches the FMUs only through the ``.fmu`` files named by the SSP system and
fmpy: it never imports the FMUs' Python packages.
"""
from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import shutil
import time as _time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional, Protocol, Sequence

import numpy as np

from cosim.engine.algorithm import (ALGORITHMS, Route, SystemInputs, initialise, lagging_inputs,
                                    read_outputs, run_steps)
from cosim.engine.fmu import FmuSlave
from cosim.engine.core import check_core
from cosim.errors import (CosimError, Diverged, Interrupted, ParameterError,
                          SystemDescriptionError, Terminated, UsageError)
from cosim.engine.lifecycle import (OutputFolder, check_signals, deferred_signals,
                                    os_error_message, temporary_directory, write_whole)
from cosim.engine.observers import (CsvRecorder, EnvelopeObserver, MemoryRecorder, ProgressObserver,
                             read_result_csv)
from cosim.engine.params import finite, positive
from cosim.engine.ssp import (binary_problems, check_system, open_system, parameter_problems,
                              parameter_set)
from cosim.engine.names import did_you_mean, parameter_key, split_name

log = logging.getLogger("cosim")

EXTRAPOLATIONS = ("midpoint", "none")


class InputSource(Protocol):
    """What feeds a system's own input connectors.

    ``names``: the input connectors it gives values for; ``span``: ``(first, last)`` time
    it covers [s]; ``sample(times)``: the values at ``times`` (inside the span), an array of
    shape ``(len(times), len(names))``; ``describe()``: a JSON-able dict for
    ``summary.json``."""

    names: Sequence[str]
    span: tuple

    def sample(self, times: np.ndarray) -> np.ndarray: ...

    def describe(self) -> dict: ...


class TableInputs:
    """System inputs from a table, linearly interpolated between its rows.

    ``table``: a numpy structured array with a ``time`` field first (what
    ``fmpy.simulate_fmu`` takes as ``input`` and ``fmpy.util.read_csv`` returns), or a dict
    ``{"time": t, name: values, ...}``; times strictly increasing."""

    def __init__(self, table, source: str = "table"):
        if isinstance(table, np.ndarray) and table.dtype.names:
            names = list(table.dtype.names)
            columns = {n: np.asarray(table[n], dtype=float) for n in names}
        else:
            columns = {str(k): np.asarray(v, dtype=float) for k, v in dict(table).items()}
            names = list(columns)
        if not names or names[0] != "time":
            raise UsageError(f"input table: the first column must be 'time' but the columns "
                             f"are {names}")
        self.time = columns.pop("time")
        if self.time.ndim != 1 or len(self.time) < 2 or not np.all(np.isfinite(self.time)) \
                or np.any(np.diff(self.time) <= 0):
            raise UsageError("input table: time must hold at least two finite, strictly "
                             "increasing values")
        for name, values in columns.items():
            if values.shape != self.time.shape or not np.all(np.isfinite(values)):
                raise UsageError(f"input table: column {name!r} must hold {len(self.time)} "
                                 "finite values, one per time")
        self.names = tuple(columns)
        self._values = np.column_stack([columns[n] for n in self.names]) if self.names \
            else np.empty((len(self.time), 0))
        self.span = (float(self.time[0]), float(self.time[-1]))
        self.source = source

    def sample(self, times: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(times, self.time, self._values[:, j])
                                for j in range(len(self.names))]) if self.names \
            else np.empty((len(times), 0))

    def describe(self) -> dict:
        return {"source": self.source, "names": list(self.names),
                "span_s": [self.span[0], self.span[1]]}


@dataclass(frozen=True)
class RunSettings:
    """Everything that defines a run, as written to ``summary.json``."""

    system: str
    scenario: Optional[str]  # the SSP parameter set applied (None: the FMUs' own values)
    duration: float  # [s]
    step: float  # communication step [s]
    algorithm: str
    extrapolation: str
    output_interval: float  # [s]
    order: tuple
    #: the overrides, ``"component.variable" -> value`` typed as the FMU takes it (3.0, not
    #: the text "3" of --set), an Enumeration as given (its item's name or value)
    parameters: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)  # what fed the system inputs (describe())
    replaced: dict = field(default_factory=dict)  # component -> FMU path put in its place
    #: every value set before initialisation, typed as the FMU takes it (the parameter
    #: set's, then the overrides): ``{"component.variable": 3.0, "c.strategy": 2, ...}``
    values_set: dict = field(default_factory=dict)
    #: FMU inputs no connection drives, with the start value they keep
    unconnected_inputs: dict = field(default_factory=dict)
    #: where the Gauss-Seidel order came from: "given", or "feedthrough" (the FMUs'
    #: ModelStructure, `cosim.engine.connections.feedthrough_order`)
    order_from: str = "given"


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
    #: "ok", "terminated" (an FMU ended it), "failed", "interrupted" or "diverged" (a
    #: recorded value left the physical range, `divergence`; the series are kept)
    status: str = "ok"
    error: Optional[str] = None
    time_reached: Optional[float] = None  # [s] the last communication point completed
    csv_path: Optional[Path] = None
    #: the recorded signals thinned for a figure while the run went (at most 2000 min/max
    #: bins each, cosim.engine.observers.EnvelopeObserver): ``{"time": t, name: (min, max)}``
    display: Optional[dict] = None
    loop: Optional[str] = None  # the stepping loop that ran: "c" or "python"
    #: the unit of every recorded signal (from the FMUs' model descriptions) and of every
    #: metric, ``{"time": "s", "vehicle.a_g": "m/s2", "body_acc_rms": "m/s^2", ...}``
    units: dict = field(default_factory=dict)
    #: status "terminated": the FMU that ended the simulation and when (``instance``,
    #: ``time``: the last communication point completed, ``last_successful_time``: what
    #: the FMU reports, ``message``)
    ended_by: Optional[dict] = None
    #: metrics that could not be computed (they are None): ``{name: reason}``
    metric_errors: dict = field(default_factory=dict)
    #: status "diverged": where a recorded value first left the physical range
    #: (`divergence`): ``signal``, ``time``, ``value``, ``message``
    diverged: Optional[dict] = None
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
            "ended_by": self.ended_by, "diverged": self.diverged,
            "settings": _jsonable(asdict(self.settings)), "metrics": self.metrics,
            "metric_errors": self.metric_errors,
            "n_steps": self.n_steps, "wall_time_s": self.wall_time_s,
            "timing": self.timing, "loop": self.loop, "units": self.units,
            "real_time_factor": (self.settings.duration / self.wall_time_s
                                 if self.wall_time_s > 0 else None)})


#: The physical range of a run's recorded values: finite, and at most this in magnitude
#: (in the FMUs' own units). Nothing of the car comes near it (its forces are below 1e5 N,
#: its accelerations below 1e3 m/s^2); a value beyond it is an unstable exchange or
#: integration growing without bound, on its way to inf and NaN.
DIVERGED_MAGNITUDE = 1e12


def divergence(display: Optional[dict], bound: float = DIVERGED_MAGNITUDE) -> Optional[dict]:
    """Where a recorded signal first left the physical range (not finite, or larger than
    ``bound`` in magnitude), from the run's envelope (``RunResult.display``); None when
    every value stayed inside."""
    if not display or "time" not in display:
        return None
    times = np.asarray(display["time"], dtype=float)
    first = None
    for name, pair in display.items():
        if name == "time":
            continue
        lo, hi = (np.asarray(x, dtype=float) for x in pair)
        bad = ~np.isfinite(lo) | ~np.isfinite(hi) | (np.abs(lo) > bound) | (np.abs(hi) > bound)
        if bad.any():
            i = int(np.argmax(bad))
            value = lo[i] if not np.isfinite(lo[i]) or abs(lo[i]) > bound else hi[i]
            if first is None or times[i] < first["time"]:
                first = {"signal": name, "time": float(times[i]), "value": repr(float(value))}
    if first is not None:
        first["message"] = (f"the run diverged: {first['signal']} reached {first['value']} "
                            f"in the bin from t={first['time']:.6g} s (the physical range: "
                            f"finite and at most {bound:g} in magnitude)")
    return first


def write_summary(out_dir, result: "RunResult") -> Path:
    """``out_dir/summary.json``, whole or not at all (`cosim.engine.lifecycle.write_whole`)."""
    return write_whole(Path(out_dir) / "summary.json",
                       json.dumps(result.summary(), indent=2, allow_nan=False) + "\n")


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
    from cosim.engine.archive import read_size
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
    from cosim.engine.archive import format_bytes
    helps = (f"record less: a longer output interval (output_interval, --output-interval; "
             f"now {interval:g} s), fewer recorded signals (record, --record), or a shorter "
             "duration")
    what = f"{n_rows:,} rows of {n_columns} columns"
    if out_dir is None:
        need, limit = n_rows * n_columns * 8, max_memory_bytes()
        if need > limit:
            raise UsageError(f"the run would keep {what} in memory, {format_bytes(need)}, "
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
        raise UsageError(f"the run would write about {format_bytes(need)} to "
                         f"{Path(out_dir) / 'timeseries.csv'} ({what}, about "
                         f"{CSV_BYTES_PER_VALUE} bytes a value) but {out_dir} has "
                         f"{format_bytes(free)} free; {helps}; or free space or choose "
                         "another folder")


def _steps(duration: float, step: float, what: str = "duration") -> int:
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > 1e-9 * max(1.0, duration):
        raise UsageError(f"{what} must be a whole number of communication steps of {step} s "
                         f"but was {duration} s")
    return n


def check_parameters(system, variables: dict, values: dict) -> dict:
    """`cosim.engine.ssp.parameter_problems`, raising a `ParameterError` that lists every
    problem (one per line, ``parameter component.variable: ...``); returns the start
    values ``{component: {variable: value}}``."""
    start, problems = parameter_problems(system, variables, values)
    if problems:  # "c.v must be ... but was ...", or "parameter c.v: unknown ..."
        raise ParameterError("\n".join(
            f"{p.element}.{p.connector} {p.message}" if p.message.startswith("must be ")
            else f"parameter {p}" for p in problems))
    return start


#: ``scenario`` that applies no parameter set, not even the SSD's default binding
NO_SCENARIO = "none"


def scenario_values(system, scenario: Optional[str]):
    """``(name of the set applied or None, its values)``: ``scenario`` None is the SSD's
    default binding (system-level, else the components' inline bindings, as libcosim
    applies them), :data:`NO_SCENARIO` ("none") no set at all, any other name that set
    (a `UsageError` lists the known ones)."""
    if scenario is not None and not isinstance(scenario, str):
        raise UsageError(f"scenario must be the name of a parameter set or None but was "
                         f"{scenario!r} ({type(scenario).__name__})")
    if scenario == NO_SCENARIO:
        return None, {}
    name = system.default_parameter_set if scenario is None else scenario
    if name is None:
        return None, {}
    return name, dict(parameter_set(system, name))


def system_parameters(system, scenario: Optional[str] = None,
                      parameters: Optional[dict] = None) -> dict:
    """The parameter values a run of ``system`` sets: parameter set ``scenario``
    (`scenario_values`: None the SSD's default, "none" none) with ``parameters`` on top,
    checked against the FMUs (`check_parameters`), as ``{(component, variable): value as
    the FMU takes it}``."""
    read = {}
    with open_system(system, check=False) as sysd:
        problems = check_system(sysd, model_descriptions=read)
        if problems:
            raise SystemDescriptionError(str(system), problems)
        variables = {c.name: {v.name: v for v in read[Path(c.fmu)].modelVariables}
                     for c in sysd.components}
        values = scenario_values(sysd, scenario)[1]
        for key, value in (parameters or {}).items():
            values[parameter_key(key)] = value
        start = check_parameters(sysd, variables, values)
    return {(c, v): value for c, given in start.items() for v, value in given.items()}


def run_guarded(out_dir, work, command: str = "mr-cosim run"):
    """``work()`` with SIGINT/SIGTERM held to the points between blocks of steps, and
    ``out_dir`` (if any) held by this run alone (:class:`cosim.engine.lifecycle.OutputFolder`): a
    second run into it is refused, naming the first. A run refused before it starts leaves
    ``summary.json`` with ``"status": "refused"`` and the reason, never the "ok" of an
    earlier run."""
    if out_dir is not None and not isinstance(out_dir, (str, os.PathLike)):
        raise UsageError(f"out_dir must be a folder's path (str or os.PathLike) or None (the "
                         f"rows kept in memory) but was {out_dir!r} ({type(out_dir).__name__})")
    with deferred_signals():
        if out_dir is None:
            return work()
        with OutputFolder(out_dir, command=command):
            summary = Path(out_dir) / "summary.json"
            for old in run_files(out_dir):  # an earlier run's: never beside this one's
                with contextlib.suppress(FileNotFoundError):
                    old.unlink()
            try:
                return work()
            except Exception as exc:
                if getattr(exc, "result", None) is None:  # refused before it started
                    with contextlib.suppress(OSError):
                        write_whole(summary, json.dumps(
                            {"status": "refused", "error": str(exc)}, indent=2,
                            allow_nan=False) + "\n")
                raise


def run_files(out_dir) -> list:
    """The files a run writes in its folder (``summary.json``, ``timeseries.csv``, the
    figure ``signals.<png|svg|pdf>``): what a new run there removes first."""
    out_dir = Path(out_dir)
    return [out_dir / n for n in ("summary.json", "timeseries.csv", "signals.png",
                                  "signals.svg", "signals.pdf")]


def simulate(system, *, duration: float, step: float, scenario: Optional[str] = None,
             parameters: Optional[dict] = None, inputs=None, record=None, order=None,
             observers=(), out_dir=None, output_interval: Optional[float] = None,
             algorithm: str = "gauss-seidel", extrapolation: Optional[str] = None,
             progress: Optional[bool] = None, t0: float = 0.0,
             replace: Optional[dict] = None, timed: bool = False,
             core: str = "auto") -> RunResult:
    """Run any FMI 2.0 co-simulation system and return its recorded result.

    ``system``: an ``.ssp``, a folder with ``SystemStructure.ssd`` or an ``.ssd``;
    ``scenario``: a parameter set of the SSP (None: the SSD's default binding, its
    system-level binding or else its components' inline bindings, as libcosim applies
    them; ``"none"``: no set, the FMUs' own start values); ``parameters``: overrides
    ``{"component.variable": value}``; ``inputs``: the source of the system's own input
    connectors (:class:`TableInputs`); ``record``: names to record (default: the system
    inputs and every output of every component but the Strings); ``order``: the
    Gauss-Seidel order (default: from the FMUs' direct feedthrough,
    `cosim.engine.connections.feedthrough_order`). The rest as :meth:`Execution.run` and
    :class:`Execution`.
    """
    def work():
        with Execution(system, duration=duration, step=step, t0=t0, algorithm=algorithm,
                       extrapolation=extrapolation, output_interval=output_interval,
                       core=core, replace=replace) as ex:
            return ex.run(scenario=scenario, parameters=parameters, inputs=inputs,
                          record=record, order=order, observers=observers, out_dir=out_dir,
                          progress=progress, timed=timed)
    return run_guarded(out_dir, work)


class Execution:
    """One run of a system, in the phases of a co-simulation: read and check (here, no FMU
    loaded), then :meth:`run`: load and bind the FMUs, set the parameters, initialise,
    step, free. A context manager: leaving it removes the system's temporary folder.

    Parameters
    ----------
    system : path
        SSP file, folder with ``SystemStructure.ssd``, or ``.ssd``.
    duration, step : float
        Simulated time and communication step [s]; duration a whole number of steps.
    t0 : float
        Start time [s].
    algorithm : "gauss-seidel" or "jacobi"
    extrapolation : "midpoint" or "none"
        Gauss-Seidel only (default "midpoint"): inputs whose source steps later in the sweep
        are extrapolated linearly to the middle of the step; Jacobi always holds the values
        of t_k, as libcosim does.
    output_interval : float, default ``step``
        Recording interval [s], a whole number of steps.
    core : "auto", "c" or "python"
        The stepping loop: in C (``cosim.engine._stepcore``), in Python, or in C where it is
        installed. Both give the same numbers bit for bit.
    replace : dict, optional
        ``{"component": "Other.fmu"}``: another FMU in place of a component. Its interface
        must fit every connection of that component (each missing or mismatched variable
        is named); the parameter sets' values for that component are kept where the new
        FMU has a parameter of that name and dropped (logged) where it has not.

    Every bad value raises ``ValueError`` naming it, before the system is read; a system
    that cannot run raises :class:`cosim.errors.SystemDescriptionError` listing every
    problem, before any FMU loads.
    """

    def __init__(self, system, *, duration: float, step: float, t0: float = 0.0,
                 algorithm: str = "gauss-seidel", extrapolation: Optional[str] = None,
                 output_interval: Optional[float] = None, core: str = "auto",
                 replace: Optional[dict] = None):
        self._called = _time.perf_counter()
        self.step = positive("step", step, "s")
        self.duration = positive("duration", duration, "s")
        if algorithm not in ALGORITHMS:
            raise UsageError(f"algorithm must be one of {', '.join(ALGORITHMS)} but was "
                             f"{algorithm!r}")
        if extrapolation is None:
            extrapolation = "midpoint" if algorithm == "gauss-seidel" else "none"
        if extrapolation not in EXTRAPOLATIONS:
            raise UsageError(f"extrapolation must be one of {', '.join(EXTRAPOLATIONS)} but "
                             f"was {extrapolation!r}")
        if algorithm == "jacobi" and extrapolation != "none":
            raise UsageError("extrapolation 'midpoint' is for gauss-seidel; jacobi holds the "
                             "values of t_k (libcosim's algorithm)")
        check_core(core)
        t0 = finite("t0", t0, "s")
        for t in (t0, t0 + self.duration):  # the time must advance at every step
            if t + self.step == t:
                smallest = math.ulp(t) * 2.0
                raise UsageError(
                    f"t0 must be a finite number [s] that a step of {self.step!r} s advances "
                    f"(t0 + step != t0 in double precision; |t0| below about "
                    f"{self.step * 2.0 ** 52:.3g} s) but was {t0!r}" if t == t0 else
                    f"step (--step) must advance the time at every step, which at t0 + "
                    f"duration = {t!r} s in double precision needs a step above "
                    f"{smallest:.3g} s, but was {self.step!r} s")
        self.algorithm, self.extrapolation, self.core, self.t0 = algorithm, extrapolation, \
            core, t0
        self.n_steps = _steps(self.duration, self.step)
        self.every = 1 if output_interval is None else _steps(
            positive("output_interval", output_interval, "s"), self.step, "output_interval")
        self.source = system
        self.replace = dict(replace or {})
        self._stack = contextlib.ExitStack()
        try:
            sysd = self._stack.enter_context(open_system(system, check=False))
            if self.replace:
                sysd = replace_components(sysd, self.replace)
            read = {}  # FMU path -> model description, read once
            problems = check_system(sysd, model_descriptions=read)
            problems += binary_problems(sysd, read)
            if problems:
                raise SystemDescriptionError(str(system), problems)
        except BaseException:
            self._stack.close()
            raise
        self.system = sysd
        self.components = {c.name: c for c in sysd.components}
        self.model_descriptions = {name: read[Path(c.fmu)] for name, c in self.components.items()}
        self.variables = {name: {v.name: v for v in md.modelVariables}
                          for name, md in self.model_descriptions.items()}
        from cosim.engine.connections import connection_maps, unconnected_inputs, unit_definitions
        #: ``{(component, input): (a, b)}``: the affine map of each Real connection that
        #: changes its value (unit conversion, LinearTransformation)
        self.connection_maps = connection_maps(
            sysd, self.variables, {n: unit_definitions(md)
                                   for n, md in self.model_descriptions.items()})[0]
        #: FMU inputs left unconnected, which keep their start values
        self.unconnected = unconnected_inputs(sysd, self.variables)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        self._stack.close()

    # ----------------------------------------------------------------- what the system has

    def has(self, name: str) -> bool:
        """Whether ``name`` (``"component.variable"``, or a system input) can be recorded."""
        element, connector = split_name(name)
        if element is None:
            return connector in self.system.inputs
        var = self.variables.get(element, {}).get(connector)
        return var is not None and var.causality in ("output", "input")

    def present(self, names) -> tuple:
        """The names among ``names`` that this system has (:meth:`has`)."""
        return tuple(n for n in names if self.has(n))

    def all_signals(self) -> tuple:
        """The system inputs, then every output of every component but the Strings (the
        recorded rows are numbers: an Integer or Enumeration as its value, a Boolean as 0 or
        1), in the SSD's order."""
        return tuple(self.system.inputs) + tuple(
            f"{c.name}.{v.name}" for c in self.system.components
            for v in self.model_descriptions[c.name].modelVariables
            if v.causality == "output" and v.type != "String")

    # ----------------------------------------------------------------------------- the run

    def run(self, *, scenario: Optional[str] = None, parameters: Optional[dict] = None,
            inputs=None, record=None, order=None, observers=(), out_dir=None,
            progress: Optional[bool] = None, timed: bool = False) -> RunResult:
        """Load, bind, set, initialise, step and free; returns the :class:`RunResult`.

        ``observers``: objects that watch the run besides the recorders, each with
        ``signals`` (the names it reads, resolved like ``record``), ``bind(columns)`` (their
        indices into the value vector, called once before the run), ``observe(k, times,
        rows)`` and ``close()`` (:mod:`cosim.engine.observers`), and optionally ``metrics()`` and
        ``units()`` (dicts merged into the result's ``metrics`` and ``units``).
        ``timed``: also measure the time spent inside the per-step FMI calls
        (``timing["fmi_s"]``).

        Faults: an FMU that fails raises :class:`cosim.errors.CosimError`; an
        operating-system error while the results are written (a full disk) raises that
        ``OSError``; SIGINT or SIGTERM during the run stops it after the current block of
        steps and raises :class:`cosim.errors.Interrupted`. In these three cases the
        exception's ``result`` is the :class:`RunResult` up to there (``status`` "failed"
        or "interrupted"), the CSV ends at a whole row, every FMU is freed and every
        temporary folder removed. Everything else is refused before any FMU loads.
        """
        sysd, components = self.system, self.components
        applied, values_set = scenario_values(sysd, scenario)
        overrides = dict(parameters or {})
        for key, value in overrides.items():
            values_set[parameter_key(key)] = value
        unknown = [n for n in (order or ()) if n not in components]
        if unknown:
            raise UsageError(f"order names unknown component(s) {unknown}; the system has "
                             f"{sorted(components)}")
        if order:
            names_order = list(order)
            names_order += [c.name for c in sysd.components if c.name not in names_order]
        else:
            from cosim.engine.connections import feedthrough_order
            names_order = list(feedthrough_order(sysd, self.model_descriptions))
        out_dir = None if out_dir is None else Path(out_dir)
        record = self.all_signals() if record is None else tuple(record)
        start_values = check_parameters(sysd, self.variables, values_set)
        settings = RunSettings(
            system=str(self.source), scenario=applied, duration=self.duration, step=self.step,
            algorithm=self.algorithm, extrapolation=self.extrapolation,
            output_interval=self.every * self.step, order=tuple(names_order),
            replaced={k: str(v) for k, v in self.replace.items()},
            parameters={"{}.{}".format(*parameter_key(k)): self._typed(k, v, start_values)
                        for k, v in overrides.items()},
            inputs=inputs.describe() if inputs is not None else {},
            values_set={f"{c}.{v}": value for c, given in start_values.items()
                        for v, value in given.items()},
            unconnected_inputs={f"{c}.{v}": start for c, v, start in self.unconnected},
            order_from="given" if order else "feedthrough")
        return self._run(names_order, start_values, inputs, record, list(observers), out_dir,
                         settings, progress, timed)

    def _typed(self, key, given, start_values):
        """An override for summary.json: as the FMU takes it, an Enumeration as given."""
        element, name = parameter_key(key)
        if self.variables[element][name].type == "Enumeration":
            return given
        return start_values[element][name]

    def _type_of(self, key) -> str:
        """The FMI type of a connection's source (a system input is Real)."""
        element, connector = key
        if element is None:
            return "Real"
        return self.variables[element][connector].type

    def _routes(self, names_order, slaves, sources, index, strings, string_values) -> list:
        """One :class:`cosim.engine.algorithm.Route` per slave in ``names_order``: its inputs and
        outputs sorted by type (each type has its own fmi2Set/fmi2Get call), the affine
        map of each Real connection (units, LinearTransformation), the Strings apart, and
        the lagging Real inputs that Gauss-Seidel extrapolates: never a held value
        (`cosim.engine.connections.held`: discrete or not Real)."""
        from cosim.engine.connections import held, type_sorted
        maps = self.connection_maps
        plan = []
        for name in names_order:
            table = self.variables[name]
            ins = type_sorted([c for (e, c) in sources if e == name], table)
            outs = type_sorted([c for (e, c) in index if e == name] +
                               [c for (e, c) in strings if e == name], table)
            plan.append((name, table, ins, outs,
                         [sources[(name, c)] for c in ins if table[c].type != "String"]))
        lagging = lagging_inputs(
            names_order, [[e for e, _ in src] for *_, src in plan],
            [[held(None if e is None else self.variables[e][c]) for e, c in src]
             for *_, src in plan])
        routes = []
        for (name, table, ins, outs, src), lag in zip(plan, lagging):
            slaves[name].connect(ins, outs)
            numeric_in = [c for c in ins if table[c].type != "String"]
            numeric_out = [c for c in outs if table[c].type != "String"]
            ab = [maps.get((name, c), (1.0, 0.0)) for c in numeric_in]
            mapped = any(m != (1.0, 0.0) for m in ab)
            routes.append(Route(
                slaves[name], [index[s] for s in src], [index[(name, c)] for c in numeric_out],
                extrapolate=lag if self.extrapolation == "midpoint" else None,
                factor=[a for a, _ in ab] if mapped else None,
                offset=[b for _, b in ab] if mapped else None,
                str_inputs=[strings[sources[(name, c)]] for c in ins
                            if table[c].type == "String"],
                str_outputs=[strings[(name, c)] for c in outs if table[c].type == "String"],
                strings=string_values))
        return routes

    def _resolve(self, name: str, what: str, index: dict, sources: dict, slot) -> int:
        """The value-vector slot of a recorded signal (an input: the value that drives it)."""
        element, connector = split_name(name)
        key = (element, connector)
        if element is not None and element not in self.components:
            raise UsageError(f"{what} {name}: unknown component {element!r}; the system has "
                             f"{sorted(self.components)}")
        if element is None and connector not in self.system.inputs:
            raise UsageError(f"{what} {name}: the system has no input {connector!r}")
        if element is not None:
            var = self.variables[element].get(connector)
            if var is None:
                raise UsageError(f"{what} {name}: {element} has no variable {connector!r}"
                                 + did_you_mean(name, [f"{element}.{v}" for v in
                                                        self.variables[element]]))
            if var.type == "String":
                raise UsageError(f"{what} {name}: a String cannot be recorded (the recorded "
                                 "rows are numbers); record the numbers it is made from")
            if var.causality == "input":
                if key not in sources:
                    raise UsageError(f"{what} {name}: an input that no connection drives "
                                     f"keeps its start value ({var.start}); nothing to record")
                if key in self.connection_maps:  # the value after the connection's map
                    return slot((_MAPPED, key))
                key = sources[key]  # an input is recorded as the value that drives it
            elif var.causality != "output":
                raise UsageError(f"{what} {name}: only outputs and inputs can be recorded, "
                                 f"not a {var.causality}")
        return slot(key)

    def _feed(self, inputs, index: dict):
        """The system inputs as the loop needs them (`SystemInputs`), or None."""
        fed = set(inputs.names) if inputs is not None else set()
        missing = [n for n in self.system.inputs if n not in fed]
        if missing:
            given = f"the inputs give {', '.join(inputs.names)}" if inputs is not None else \
                "no inputs were given"
            raise UsageError(f"the system has inputs {missing} and nothing feeds them ({given}); "
                             "give inputs=, such as cosim.engine.execution.TableInputs")
        if inputs is None:
            return None
        slots, cols = [], []
        for j, name in enumerate(inputs.names):
            if (None, name) in index:
                slots.append(index[(None, name)])
                cols.append(j)
        t0, t_end = self.t0, self.t0 + self.n_steps * self.step
        first, last = inputs.span
        if first > t0 + 1e-12 or last < t_end - 1e-9:
            what = getattr(inputs, "label", "input table")
            raise UsageError(f"the {what} covers [{first}, {last}] s but the run needs "
                             f"[{t0}, {t_end}] s")
        cols = np.array(cols, dtype=int)
        step = self.step

        def rows(start, stop):
            """The system inputs at communication points start .. stop - 1."""
            times = np.minimum(t0 + np.arange(start, stop) * step, last)
            return inputs.sample(times)[:, cols]
        return SystemInputs(slots, rows)

    def _units(self, record_cols, observers) -> dict:
        """The unit of each recorded signal (its FMU variable's, or that of the input a
        system connector drives), and those the observers give."""
        units = {"time": "s"}
        for name, _ in record_cols:
            element, connector = split_name(name)
            var = self.variables.get(element, {}).get(connector) if element is not None \
                else None
            if var is None and element is None:  # a system input: the unit of what it drives
                for con in self.system.connections:
                    if con.start_element is None and con.start_connector == connector:
                        var = self.variables.get(con.end_element, {}).get(con.end_connector)
                        break
            units[name] = (getattr(var, "unit", None) or "") if var is not None else ""
        for obs in observers:
            if hasattr(obs, "units"):
                units.update(obs.units())
        return units

    def _run(self, names_order, start_values, inputs, record, observers, out_dir, settings,
             progress, timed) -> RunResult:
        sysd, components, mds = self.system, self.components, self.model_descriptions
        n_steps, step, t0, every = self.n_steps, self.step, self.t0, self.every

        # the value vector: system inputs first, then the outputs that are read
        index = {}

        def slot(key):
            if key not in index:
                index[key] = len(index)
            return index[key]

        for name in sysd.inputs:
            slot((None, name))
        sources = {}  # (element, connector) of an input -> (element, connector) of its source
        strings: dict = {}  # String sources -> their index in the list of String values
        for con in sysd.connections:
            if con.end_element is None:
                continue  # a system output: nothing to drive
            source = (con.start_element, con.start_connector)
            sources[(con.end_element, con.end_connector)] = source
            if self._type_of(source) == "String":
                strings.setdefault(source, len(strings))
            else:
                slot(source)
        record_cols = [(n, self._resolve(n, "record", index, sources, slot)) for n in record]
        columns_of = [[self._resolve(n, "signal", index, sources, slot) for n in obs.signals]
                      for obs in observers]
        check_room(n_steps // every + 1, len(record_cols) + 1, out_dir, step * every)
        for obs, cols in zip(observers, columns_of):
            obs.bind(cols)
        mapped = [(i, index[sources[key]]) + self.connection_maps[key]
                  for (marker, key), i in index.items() if marker is _MAPPED]
        values = np.zeros(len(index))
        external = self._feed(inputs, index)

        names, columns = [n for n, _ in record_cols], [i for _, i in record_cols]
        csv_path = None
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            csv_path = out_dir / "timeseries.csv"
            recorder = CsvRecorder(csv_path, names, columns, every)
        else:
            recorder = MemoryRecorder(names, columns, every, n_steps // every + 1)
        progress_obs = ProgressObserver(n_steps, settings.scenario or "run", enabled=progress)
        display_obs = EnvelopeObserver(names, columns, n_steps + 1)
        observers = [recorder] + observers + [progress_obs, display_obs]
        # what the loop feeds: the observers, behind the maps of recorded inputs that pass
        # a unit conversion or LinearTransformation
        feed = [_MappedInputs(mapped, observers)] if mapped else observers
        ended_by = None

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
                    from cosim.engine.archive import extract  # limits, refused entries
                    try:
                        inside = fmu.relative_to(Path(sysd.root)).as_posix()
                        label = f"{inside} in {sysd.source}" if sysd.source else str(fmu)
                    except ValueError:
                        label = str(fmu)
                    unzipped[fmu] = extract(fmu, work / f"fmu{len(unzipped)}", label,
                                            kind="FMU")
                slave = FmuSlave(name, fmu, work, mds[name], timed=timed,
                                 unzip_dir=unzipped[fmu])
                stack.callback(slave.close)
                slaves[name] = slave
            string_values = [b""] * len(strings)
            routes = self._routes(names_order, slaves, sources, index, strings, string_values)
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
                read_outputs(routes, values)
                for obs in feed:
                    obs.observe(0, np.array([t0]), values[np.newaxis, :].copy())
                marks["initialised"] = _time.perf_counter()
                check_signals("at initialisation", t0)
                fmi_before = sum(sl.fmi_time for sl in slaves.values())
                try:
                    loop = run_steps(routes, values, n_steps, step, self.algorithm, t0,
                                     external, feed, core=self.core)
                except Terminated as exc:  # an FMU ended the simulation: not an error
                    status, loop = "terminated", getattr(exc, "loop", None)
                    ended_by = {"instance": exc.instance, "time": exc.time,
                                "last_successful_time": exc.last_successful,
                                "message": str(exc)}
                    log.info("%s", exc)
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
                for obs in feed:
                    obs.close()
        ended = _time.perf_counter()
        called = self._called
        timing = {"read_s": started - called, "load_s": marks.get("loaded", ended) - started}
        if "initialised" in marks:
            timing["init_s"] = marks["initialised"] - marks["loaded"]
        if "stepped" in marks:
            timing["step_s"] = marks["stepped"] - marks["initialised"]
            timing["close_s"] = ended - marks["stepped"]
        if timed:
            timing["fmi_s"] = fmi_time
        if ended_by is not None:
            reached = ended_by["time"]
        elif failure is None:
            reached = t0 + n_steps * step
        else:
            reached = getattr(failure, "time", None)
            if reached is None or isinstance(failure, OSError):
                reached = recorder.last_time
        metrics, metric_errors = {}, {}
        for obs in observers:
            if hasattr(obs, "metrics"):
                try:
                    with np.errstate(all="ignore"):
                        metrics.update(obs.metrics())
                except Exception as exc:  # a run that diverged: its series are kept
                    reason = f"{type(exc).__name__}: {exc}"
                    names = list(obs.units()) if hasattr(obs, "units") else []
                    for name in names or [type(obs).__name__]:
                        if names:
                            metrics[name] = None
                        metric_errors[name] = f"cannot be computed ({reason})"
        diverged = divergence(display_obs.data())
        if diverged is not None and status != "interrupted":  # (else: said beside it)
            status = "diverged"
            error = f"{diverged['message']}" + (f"; {error}" if error else "")
        done = n_steps if ended_by is None else round((reached - t0) / step)
        result = RunResult(settings=settings, metrics=metrics, n_steps=done,
                           wall_time_s=ended - called, timing=timing, status=status,
                           error=error, time_reached=reached, csv_path=csv_path,
                           loop=loop or getattr(failure, "loop", None),
                           display=display_obs.data(),
                           units=self._units(record_cols, observers), ended_by=ended_by,
                           _data=recorder.data() if isinstance(recorder, MemoryRecorder)
                           else None, metric_errors=metric_errors, diverged=diverged)
        if out_dir is not None:
            try:
                write_summary(out_dir, result)
            except OSError as exc:  # a full disk: no summary.json rather than half a one
                result.status = "failed"
                result.error = os_error_message(exc, "writing summary.json") + \
                    (f"; before that: {result.error}" if result.error else "")
                failure = failure or exc
        if failure is None and diverged is not None:
            failure = Diverged(diverged["message"], time=diverged["time"])
        if failure is not None:
            failure.result = result
            raise failure
        return result


#: the marker of a value-vector slot that holds an input after its connection's map
_MAPPED = type("_Mapped", (), {"__repr__": lambda self: "<mapped input>"})()


class _MappedInputs:
    """Computes, in each block of rows, the value an input gets through its connection's
    map (``a * source + b``, as the loops compute it), then hands the rows on."""

    def __init__(self, mapped, observers):
        self.mapped, self.observers = mapped, observers

    def observe(self, k, times, rows):
        for dst, src, a, b in self.mapped:
            rows[:, dst] = rows[:, src] * a + b
        for obs in self.observers:
            obs.observe(k, times, rows)

    def close(self):
        for obs in self.observers:
            obs.close()


def replace_components(sysd, replace: dict):
    """The system with other FMUs in place of some components (see :class:`Execution`)."""
    import dataclasses
    import logging

    from fmpy import read_model_description

    from cosim.engine.ssp import Component

    names = {c.name for c in sysd.components}
    unknown = sorted(set(replace) - names)
    if unknown:
        raise UsageError(f"replace: unknown component(s) {unknown}; the system has "
                         f"{sorted(names)}")
    components, parameters_of = [], {}
    for c in sysd.components:
        if c.name in replace:
            path = Path(replace[c.name]).expanduser().absolute()
            if not path.is_file():
                raise FileNotFoundError(f"replace {c.name}: no such FMU file: {path}")
            from cosim.engine.archive import check_archive
            check_archive(path, f"replace {c.name}: {path}", kind="FMU")  # ArchiveError
            try:
                md = read_model_description(str(path))
            except Exception as exc:  # fmpy: KeyError, lxml errors, its ValidationError
                raise UsageError(f"replace {c.name}: {path} is not a usable FMU: its "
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
