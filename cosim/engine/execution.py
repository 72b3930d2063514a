"""The co-simulation master: runs any FMI 2.0 co-simulation system an SSP describes.

    from cosim.engine.execution import simulate
    result = simulate("fmus/MySystem.ssp", duration=10.0, step=0.01, out_dir="out")
    result.data()["plant.y"], result.units["plant.y"]

It knows no domain. An :class:`Execution` runs a system in the phases of a co-simulation,
one method each: read (the system read and checked, no FMU loaded: ``_read``), then in
:meth:`Execution.run` bind (the value vector, the recorded columns, the observers:
``_bind``), load (``_load``), initialise (``_initialise``), step (``_step``) and collect
(the result and its summary: ``_collect``). Observers watch the value vector as the run
goes (recorders, a progress bar, and whatever a layer on top adds, such as the car's
metrics in :mod:`cosim.car.experiment`). Inputs of the system itself (its SSD-level input
connectors) are fed by an input source (`cosim.engine.inputs.TableInputs`, or any
`cosim.engine.inputs.InputSource`); every other input must be connected, and each one
that is not is named before anything loads. `run_guarded` holds a run's output folder and
the signals around it. Its one reason to change: how one run goes.

The master reaches the FMUs only through the ``.fmu`` files named by the SSP system and
fmpy: it never imports the FMUs' Python packages.
"""
from __future__ import annotations

import contextlib
import logging
import math
import os
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional, Sequence

import numpy as np

from cosim.engine.algorithm import (ALGORITHMS, Route, SystemInputs, initialise, lagging_inputs,
                                    read_outputs, run_steps)
from cosim.engine.core import check_core
from cosim.engine.fmu import FmuSlave, free_slaves
from cosim.engine.lifecycle import (OutputFolder, check_signals, deferred_signals,
                                    os_error_message, temporary_directory)
from cosim.engine.limits import check_room
from cosim.engine.names import did_you_mean, parameter_key, split_name
from cosim.engine.observers import (CsvRecorder, EnvelopeObserver, MemoryRecorder, Observer,
                                    ProgressObserver, RunObserver)
from cosim.engine.params import finite, positive
from cosim.engine.results import (RunResult, RunSettings, divergence, run_files, write_refused,
                                  write_summary)
from cosim.engine.scenarios import check_parameters, scenario_values
from cosim.engine.ssp import binary_problems, check_system, open_system, replace_components
from cosim.errors import (CosimError, Diverged, Interrupted, SystemDescriptionError,
                          Terminated, UsageError)

__all__ = ["Execution", "simulate", "run_guarded", "EXTRAPOLATIONS"]

log = logging.getLogger("cosim")

EXTRAPOLATIONS = ("midpoint", "none")


def _steps(duration: float, step: float, what: str = "duration") -> int:
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > 1e-9 * max(1.0, duration):
        raise UsageError(f"{what} must be a whole number of communication steps of {step} s "
                         f"but was {duration} s")
    return n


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
            for old in run_files(out_dir):  # an earlier run's: never beside this one's
                with contextlib.suppress(FileNotFoundError):
                    old.unlink()
            try:
                return work()
            except Exception as exc:
                if getattr(exc, "result", None) is None:  # refused before it started
                    with contextlib.suppress(OSError):
                        write_refused(out_dir, str(exc))
                raise


def simulate(system, *, duration: float, step: float, scenario: Optional[str] = None,
             parameters: Optional[dict] = None, inputs=None, record=None, order=None,
             observers: Sequence[RunObserver] = (), out_dir=None,
             output_interval: Optional[float] = None,
             algorithm: str = "gauss-seidel", extrapolation: Optional[str] = None,
             progress: Optional[bool] = None, t0: float = 0.0,
             replace: Optional[dict] = None, timed: bool = False,
             core: str = "auto", fmi_log: bool = False) -> RunResult:
    """Run any FMI 2.0 co-simulation system and return its recorded result.

    ``system``: an ``.ssp``, a folder with ``SystemStructure.ssd`` or an ``.ssd``;
    ``scenario``: a parameter set of the SSP (None: the SSD's default binding, its
    system-level binding or else its components' inline bindings, as libcosim applies
    them; ``"none"``: no set, the FMUs' own start values); ``parameters``: overrides
    ``{"component.variable": value}``; ``inputs``: the source of the system's own input
    connectors (`cosim.engine.inputs.TableInputs`); ``record``: names to record (default:
    the system inputs and every output of every component but the Strings); ``order``: the
    Gauss-Seidel order (default: from the FMUs' direct feedthrough,
    `cosim.engine.connections.feedthrough_order`). The rest as :meth:`Execution.run` and
    :class:`Execution`.
    """
    def work():
        with Execution(system, duration=duration, step=step, t0=t0, algorithm=algorithm,
                       extrapolation=extrapolation, output_interval=output_interval,
                       core=core, replace=replace, fmi_log=fmi_log) as ex:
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
        The stepping loop: in C (``_mrsc_stepcore``), in Python, or in C where it is
        installed. Both give the same numbers bit for bit.
    fmi_log : bool
        Log every FMI call (arguments and status) and the FMUs' own debug messages, all
        their log categories on, at DEBUG on the ``cosim`` logger
        (`cosim.engine.fmu.LoggedCalls`); the loop is then the Python one.
    replace : dict, optional
        ``{"component": "Other.fmu"}``: another FMU in place of a component. Its interface
        must fit every connection of that component (each missing or mismatched variable
        is named); the parameter sets' values for that component are kept where the new
        FMU has a parameter of that name and dropped (logged) where it has not.
    reuse : bool
        Keep the FMUs loaded and instantiated between runs: after a run that ended (ok or
        terminated by an FMU) its instances stay, and the next run starts each with
        fmi2Reset (`cosim.engine.fmu.FmuSlave.reset`) before it sets that run's start
        values; an interrupted run frees its instances (the next one makes fresh ones). An
        FMU whose reset fails is freed and made afresh for every run after, said once in
        the log. :meth:`close` frees what is kept. The results are a fresh instance's.

    Every bad value raises ``ValueError`` naming it, before the system is read; a system
    that cannot run raises :class:`cosim.errors.SystemDescriptionError` listing every
    problem, before any FMU loads.
    """

    def __init__(self, system, *, duration: float, step: float, t0: float = 0.0,
                 algorithm: str = "gauss-seidel", extrapolation: Optional[str] = None,
                 output_interval: Optional[float] = None, core: str = "auto",
                 replace: Optional[dict] = None, fmi_log: bool = False,
                 reuse: bool = False):
        self._called = _time.perf_counter()
        self.reuse = bool(reuse)
        # reuse: the instances kept (component -> FmuSlave) and their ``timed``, where the
        # FMUs are extracted, the FMU paths whose reset failed (made afresh each run)
        self._kept, self._kept_timed, self._unzipped, self._no_reset = {}, False, {}, set()
        self._work: Optional[Path] = None
        self._runs = 0
        self.instantiated = 0  #: how many FMU instances this execution has made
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
        if fmi_log and core == "c":
            raise UsageError("core 'c' (--core c) makes the FMI calls in C, which the FMI call "
                             "log (--fmi-log) cannot see; give --core python or auto")
        if fmi_log:
            core = "python"
        self.fmi_log = bool(fmi_log)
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
        sysd, read = self._read(system)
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

    def _read(self, system):
        """The read phase: ``(system, {FMU path: model description})``, the system read and
        checked against its FMUs (no FMU loaded), with the replacements in place;
        `SystemDescriptionError` listing every problem otherwise."""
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
        return sysd, read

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
            inputs=None, record=None, order=None, observers: Sequence[RunObserver] = (),
            out_dir=None,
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
        if self._runs:  # a next run of this system: its time counts from here
            self._called = _time.perf_counter()
        self._runs += 1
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
            order_from="given" if order else "feedthrough", start_time=self.t0)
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
                             "give inputs=, such as cosim.engine.inputs.TableInputs")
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

    def _units(self, record_cols, observers: Sequence[Observer]) -> dict:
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

    def _run(self, names_order, start_values, inputs, record,
             observers: Sequence[RunObserver], out_dir, settings, progress,
             timed) -> RunResult:
        """The phases after the read: bind, load, initialise, step, collect."""
        bound = self._bind(inputs, record, observers, out_dir, settings, progress)
        started = _time.perf_counter()
        outcome = _Outcome()
        with contextlib.ExitStack() as stack:
            slaves, routes = self._load(stack, names_order, bound, timed, outcome)
            outcome.marks["loaded"] = _time.perf_counter()
            try:
                check_signals("while the FMUs were loaded")
                self._initialise(names_order, slaves, routes, start_values, bound)
                outcome.marks["initialised"] = _time.perf_counter()
                check_signals("at initialisation", self.t0)
                self._step(slaves, routes, bound, outcome)
            except CosimError as exc:
                outcome.status, outcome.error = "failed", str(exc)
                outcome.failure = exc
            except Interrupted as exc:
                outcome.status, outcome.error = "interrupted", str(exc)
                outcome.failure = exc
            except OSError as exc:  # writing the results: a full disk, a file-size limit
                outcome.status, outcome.error = "failed", os_error_message(
                    exc, "writing the results")
                outcome.failure = exc
            finally:
                for obs in bound.feed:
                    obs.close()
        ended = _time.perf_counter()
        return self._collect(bound, outcome, settings, out_dir, started, ended, timed)

    def _bind(self, inputs, record, observers: Sequence[RunObserver], out_dir, settings,
              progress) -> "_Binding":
        """The bind phase, before any FMU loads: the value vector (the system inputs first,
        then the outputs that are read), where each connection's input takes its value,
        the recorded columns and the observers' (told once), the room the rows need
        (`cosim.engine.limits.check_room`), the system inputs, and the recorders."""
        sysd = self.system
        n_steps, step, every = self.n_steps, self.step, self.every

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
        return _Binding(index, sources, strings, record_cols, values, external, recorder,
                        csv_path, display_obs, observers, feed)

    def _load(self, stack, names_order, bound: "_Binding", timed: bool, outcome: "_Outcome"):
        """The load phase: ``(slaves, routes)``; each FMU file extracted once into a
        temporary folder (its instances share it), each slave instantiated and freed when
        ``stack`` closes, and routed (`_routes`). With ``reuse``: the folder lives as long
        as this execution, the instances kept from the run before are reset
        (`_reset`), and when ``stack`` closes they are kept again or freed (`_keep`)."""
        sysd, components, mds = self.system, self.components, self.model_descriptions
        slaves: dict = {}
        if self.reuse:
            if self._work is None:
                self._work = self._stack.enter_context(temporary_directory("run"))
                self._stack.callback(lambda: free_slaves(self._kept))  # before the folder
            work, unzipped = self._work, self._unzipped
            kept, self._kept = self._kept, {}
            if timed != self._kept_timed:  # the timed calls are fixed at instantiation
                kept = free_slaves(kept)
            self._kept_timed = timed
            stack.push(lambda *exc: self._keep(slaves, kept, outcome, exc[0] is None))
        else:
            work, unzipped, kept = stack.enter_context(temporary_directory("run")), {}, {}
        for name in names_order:
            slave = kept.pop(name, None)
            if slave is not None and self._reset(slave):
                slaves[name] = slave
                continue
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
                             unzip_dir=unzipped[fmu], fmi_log=self.fmi_log)
            if not self.reuse:
                stack.callback(slave.close)
            slaves[name] = slave
            self.instantiated += 1
        string_values = [b""] * len(bound.strings)
        routes = self._routes(names_order, slaves, bound.sources, bound.index, bound.strings,
                              string_values)
        return slaves, routes

    def _reset(self, slave: FmuSlave) -> bool:
        """fmi2Reset of a kept instance; False (the instance freed) if it fails, said once
        per FMU file in the log, and the FMU then made afresh for every run."""
        try:
            slave.reset()
            return True
        except Exception as exc:  # a CosimError, or whatever a broken binary raises
            if slave.path not in self._no_reset:
                self._no_reset.add(slave.path)
                log.warning("%s: %s cannot be reset between runs (%s); each run makes a "
                            "fresh instance of it", slave.name, slave.path.name, exc)
            free_slaves({slave.name: slave})
            return False

    def _keep(self, slaves: dict, left: dict, outcome: "_Outcome", ended: bool) -> None:
        """After a run with ``reuse``: its instances kept for the next run (which resets
        them: FMI 2.0 allows fmi2Reset after fmi2Error) unless the run was interrupted or
        did not end (``ended`` False: an exception left the run) or an instance is fatal
        or cannot reset; the rest freed, and whatever was kept but not used (``left``)."""
        free_slaves(left)
        ended = ended and "loaded" in outcome.marks and outcome.status != "interrupted"
        keep = {n: s for n, s in slaves.items()
                if ended and not s.fatal and s.path not in self._no_reset}
        free_slaves({n: s for n, s in slaves.items() if n not in keep})
        self._kept = keep

    def _initialise(self, names_order, slaves, routes, start_values, bound: "_Binding"):
        """The initialise phase: set-up, start values, initialization mode with the system
        inputs of t0 and the initial exchange, and the observers' first row."""
        t0, values, external = self.t0, bound.values, bound.external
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
        for obs in bound.feed:
            obs.observe(0, np.array([t0]), values[np.newaxis, :].copy())

    def _step(self, slaves, routes, bound: "_Binding", outcome: "_Outcome") -> None:
        """The step phase: every step (`cosim.engine.algorithm.run_steps`), the observers fed
        after each block; an FMU that ends the simulation itself ends it (not an error)."""
        fmi_before = sum(sl.fmi_time for sl in slaves.values())
        try:
            outcome.loop = run_steps(routes, bound.values, self.n_steps, self.step,
                                     self.algorithm, self.t0, bound.external, bound.feed,
                                     core=self.core)
        except Terminated as exc:  # an FMU ended the simulation: not an error
            outcome.status, outcome.loop = "terminated", getattr(exc, "loop", None)
            outcome.ended_by = {"instance": exc.instance, "time": exc.time,
                                "last_successful_time": exc.last_successful,
                                "message": str(exc)}
            log.info("%s", exc)
        outcome.marks["stepped"] = _time.perf_counter()
        outcome.fmi_time = sum(sl.fmi_time for sl in slaves.values()) - fmi_before

    def _collect(self, bound: "_Binding", outcome: "_Outcome", settings, out_dir, started,
                 ended, timed) -> RunResult:
        """The collect phase: the timing, the time reached, the observers' metrics, whether
        the run diverged, the :class:`RunResult` and its ``summary.json``; the failure, if
        any, raised with the result."""
        n_steps, step, t0 = self.n_steps, self.step, self.t0
        marks, failure, ended_by = outcome.marks, outcome.failure, outcome.ended_by
        status, error = outcome.status, outcome.error
        called = self._called
        timing = {"read_s": started - called, "load_s": marks.get("loaded", ended) - started}
        if "initialised" in marks:
            timing["init_s"] = marks["initialised"] - marks["loaded"]
        if "stepped" in marks:
            timing["step_s"] = marks["stepped"] - marks["initialised"]
            timing["close_s"] = ended - marks["stepped"]
        if timed:
            timing["fmi_s"] = outcome.fmi_time
        if ended_by is not None:
            reached = ended_by["time"]
        elif failure is None:
            reached = t0 + n_steps * step
        else:
            reached = getattr(failure, "time", None)
            if reached is None or isinstance(failure, OSError):
                reached = bound.recorder.last_time
        metrics, metric_errors = _metrics(bound.observers)
        diverged = divergence(bound.display.data())
        if diverged is not None and status != "interrupted":  # (else: said beside it)
            status = "diverged"
            error = f"{diverged['message']}" + (f"; {error}" if error else "")
        done = n_steps if ended_by is None else round((reached - t0) / step)
        recorder = bound.recorder
        result = RunResult(settings=settings, metrics=metrics, n_steps=done,
                           wall_time_s=ended - called, timing=timing, status=status,
                           error=error, time_reached=reached, csv_path=bound.csv_path,
                           loop=outcome.loop or getattr(failure, "loop", None),
                           display=bound.display.data(),
                           units=self._units(bound.record_cols, bound.observers),
                           ended_by=ended_by,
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


def _metrics(observers: Sequence[Observer]) -> tuple:
    """``(metrics, metric_errors)``: what the observers with ``metrics()`` computed; a metric
    that cannot be computed (a run that diverged) is None, with the reason."""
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
    return metrics, metric_errors


@dataclass
class _Binding:
    """What the bind phase fixes for a run (see `Execution._bind`)."""

    index: dict  # (element, connector) -> its slot in the value vector
    sources: dict  # (element, connector) of an input -> that of its source
    strings: dict  # String sources -> their index in the list of String values
    record_cols: list  # [(name, slot)] of the recorded signals
    values: np.ndarray  # the value vector
    external: Optional[SystemInputs]  # the system inputs, or None
    recorder: object  # CsvRecorder or MemoryRecorder
    csv_path: Optional[Path]
    display: EnvelopeObserver
    observers: List[Observer]  # the recorder, the given ones, progress, display
    feed: List[Observer]  # what the loop feeds (the observers, behind the inputs' maps)


@dataclass
class _Outcome:
    """How the load, initialise and step phases went (see `Execution._run`)."""

    status: str = "ok"
    error: Optional[str] = None
    failure: Optional[BaseException] = None
    ended_by: Optional[dict] = None
    loop: Optional[str] = None  # the stepping loop that ran: "c" or "python"
    fmi_time: float = 0.0
    marks: dict = field(default_factory=dict)  # perf_counter at loaded, initialised, stepped


#: the marker of a value-vector slot that holds an input after its connection's map
_MAPPED = type("_Mapped", (), {"__repr__": lambda self: "<mapped input>"})()


class _MappedInputs:
    """Computes, in each block of rows, the value an input gets through its connection's
    map (``a * source + b``, as the loops compute it), then hands the rows on."""

    def __init__(self, mapped, observers: Sequence[Observer]):
        self.mapped, self.observers = mapped, observers

    def observe(self, k, times, rows):
        for dst, src, a, b in self.mapped:
            rows[:, dst] = rows[:, src] * a + b
        for obs in self.observers:
            obs.observe(k, times, rows)

    def close(self):
        for obs in self.observers:
            obs.close()
