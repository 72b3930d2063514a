"""The behavioural half of ``mr-cosim validate``: drives one FMU in a child process.

`cosim.validate.core` starts ``python -m cosim.validate.child FMU --workdir DIR --plan PLAN
--groups ...`` once per FMU (again after a crash or an fmi2Fatal, for the groups not yet
run), so that an FMU that crashes or hangs takes down this process only. The child
extracts the FMU into ``DIR`` (the parent removes it, also after a crash), runs the groups
of checks and writes one JSON object per line to its standard output, the protocol::

    {"group": "lifecycle"}                                    a group starts
    {"start": "simulation"}                                   a check starts
    {"doing": "fmi2DoStep(t=0.003, h=0.001) on validate_a"}   what it is doing (for a crash)
    {"result": "simulation", "status": "pass", "message": "...", "returned": "fmi2OK"}
    {"logger": "..."}       a log message that breaks a rule of FMI 2.0.4 §2.1.5
    {"logged": 12}          messages checked in the group that just ended
    {"tool_error": "..."}   the checker itself failed (an output CSV it cannot write): not
                            the FMU's doing; the parent exits 3
    {"group_done": "lifecycle"}
    {"fatal": "simulation"} an FMI call returned fmi2Fatal: no FMI function may be called
                            again in this process (FMI 2.0.4 §2.1.3); the child stops, the
                            parent starts a new one for the groups that remain
    {"done": true}

``returned`` (probes only) is the status the probed call returned. Whatever the FMU itself
writes to standard output goes to standard error instead (file descriptor 1 is redirected
once the protocol stream is set up).

The plan (a JSON file the parent writes) fixes the experiment: ``start``, ``step``,
``steps`` communication steps (the last one ``last_step`` long, so that it ends on the stop
time), ``short`` (the steps of the runs that are compared: reset, FMU state, two instances,
determinism), the inputs (``"start"``: held at their start values; ``"excite"``: every
Real input set to ``start + a sin(0.7 k + i)`` before step k, ``a`` 10 % of its nominal,
else 0.01; ``"table"``: read from an FMI cross-check CSV, interpolated as the FMU
Compliance Checker does) and ``csv``, the file the simulated outputs go to.

Calling sequence (FMI 2.0.4 §4.2.4): instantiate; parameters from the input table (state
*instantiated*); setupExperiment; enter initialisation; inputs (Initialization Mode: inputs
may not be set before it, §2.2.7); exit initialisation; then per step: inputs, doStep,
outputs. No fmi2Get call is made before fmi2EnterInitializationMode.
"""
from __future__ import annotations

import argparse
import bisect
import ctypes
import itertools
import json
import math
import os
import sys
from contextlib import contextmanager
from typing import Callable, Dict, List, Optional, Sequence, Tuple

#: Section numbers and rules of the FMI 2.0.4 standard that the behavioural checks rest on.
#: ``name: (severity, reference)``; severity "error": the standard requires the behaviour
#: of the FMU; "warning": robustness it does not require.
CHECKS: Dict[str, Tuple[str, str]] = {
    "exported functions": (
        "error", "FMI 2.0.4 §2.3: \"it is required that all functions specified for ... "
        "Co-Simulation are present, even if they are only needed for capabilities that the "
        "FMU does not support\" (the list of fmi2Functions.h)"),
    "version and platform": (
        "error", "FMI 2.0.4 §2.1.4: fmi2GetVersion returns fmi2Version (\"2.0\"), "
        "fmi2GetTypesPlatform returns fmi2TypesPlatform (\"default\" for the standard "
        "header)"),
    "instantiate": (
        "error", "FMI 2.0.4 §2.1.5: fmi2Instantiate returns a new instance (NULL only if "
        "instantiation failed)"),
    "setupExperiment": (
        "error", "FMI 2.0.4 §2.1.6, §4.2.4: fmi2SetupExperiment is allowed in state "
        "instantiated, and the FMU must support the calling sequences of the state "
        "machine"),
    "initialisation": (
        "error", "FMI 2.0.4 §2.1.6, §4.2.4: fmi2EnterInitializationMode, inputs set in "
        "Initialization Mode, fmi2ExitInitializationMode"),
    "outputs": (
        "error", "FMI 2.0.4 §4.2.4: variables with causality \"output\" can be retrieved "
        "with fmi2GetXXX in Initialization Mode and after it"),
    "simulation": (
        "error", "FMI 2.0.4 §4.2.2: fmi2DoStep integrates exactly to tc_i + hc_i; §2.2.5: "
        "the DefaultExperiment gives startTime, stopTime and the preferred "
        "communication step size"),
    "self-termination": (
        "info", "FMI 2.0.4 §4.2.3: fmi2Terminated \"Returns fmi2True, if the slave wants to "
        "terminate the simulation. Can be called after fmi2DoStep(..) returned fmi2Discard. "
        "Use fmi2LastSuccessfulTime to determine the time instant at which the slave "
        "terminated\": a run the FMU ends so passes, at that time; any other fmi2Discard "
        "fails the check it happened in"),
    "output values": (
        "warning", "FMI 2.0.4 §2.2.3 (non-normative): the FMU is expected to return values "
        "within min/max; the standard does not forbid NaN or infinity"),
    "terminate": (
        "error", "FMI 2.0.4 §2.1.6: fmi2Terminate informs the FMU that the simulation run "
        "is terminated (allowed after a completed step, §4.2.4)"),
    "reset": (
        "error", "FMI 2.0.4 §2.1.6: after fmi2Reset \"the FMU goes into the same state as if "
        "fmi2Instantiate would have been called\""),
    "free": (
        "error", "FMI 2.0.4 §2.1.5: fmi2FreeInstance disposes of the instance"),
    "FMU state": (
        "error", "FMI 2.0.4 §2.1.8: if canGetAndSetFMUstate, fmi2GetFMUstate makes a copy of "
        "the internal FMU state and fmi2SetFMUstate copies it back"),
    "serialized FMU state": (
        "error", "FMI 2.0.4 §2.1.8: if canSerializeFMUstate, a state serialized with "
        "fmi2SerializeFMUstate and deserialized with fmi2DeSerializeFMUstate is the same "
        "state"),
    "two instances": (
        "error", "FMI 2.0.4 §2.1.5: \"An FMU can be instantiated many times (provided "
        "capability flag canBeInstantiatedOnlyOncePerProcess = false)\"; instances are "
        "independent (§2.1.3: \"other FMU instances are not affected\")"),
    "determinism": (
        "warning", "not required by FMI 2.0.4: two runs with the same inputs give the same "
        "outputs (a reproducible FMU)"),
    "doStep before initialisation": (
        "warning", "FMI 2.0.4 §4.2.4: the state machine allows fmi2DoStep only after "
        "fmi2ExitInitializationMode; calling it earlier is forbidden to the importer "
        "(§3.2.3: the behaviour is undefined); the FMU is not required to refuse it"),
    "doStep after terminate": (
        "warning", "FMI 2.0.4 §4.2.4: fmi2DoStep is not allowed in state terminated; "
        "forbidden to the importer, not required of the FMU to refuse"),
    "negative step size": (
        "warning", "FMI 2.0.4 §4.2.2: the communication step size \"must be > 0.0\": a rule "
        "for the master; the FMU is not required to refuse a negative one"),
    "unknown value reference": (
        "error", "FMI 2.0.4 §2.1.2: a function called with a wrong fmi2ValueReference \"has "
        "to return with an error (fmi2Status = fmi2Error)\""),
}

#: The checks each group reports, in order; the parent knows them from here.
GROUPS: Dict[str, Tuple[str, ...]] = {
    "lifecycle": ("exported functions", "version and platform", "instantiate",
                  "setupExperiment", "initialisation", "outputs", "simulation",
                  "self-termination", "output values", "terminate", "reset", "free"),
    "FMU state": ("FMU state", "serialized FMU state"),
    "two instances": ("two instances",),
    "determinism": ("determinism",),
    "doStep before initialisation": ("doStep before initialisation",),
    "doStep after terminate": ("doStep after terminate",),
    "negative step size": ("negative step size",),
    "unknown value reference": ("unknown value reference",),
}
assert set(CHECKS) == {c for checks in GROUPS.values() for c in checks}

#: Groups that need two instances in one process.
MULTI_INSTANCE_GROUPS = ("two instances", "determinism")
#: Groups whose single check probes a call the importer may not make.
PROBE_GROUPS = ("doStep before initialisation", "doStep after terminate",
                "negative step size", "unknown value reference")

#: Every function of FMI 2.0 for Co-Simulation (FMI 2.0.4 headers/fmi2Functions.h).
CS_FUNCTIONS = (
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
    "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep",
    "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus")

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal",
                "fmi2Pending")

#: FMI 2.0 variable types by the get/set function that reads them
_KINDS = {"Real": ("Real",), "Integer": ("Integer", "Enumeration"), "Boolean": ("Boolean",),
          "String": ("String",)}

_out = None  # the protocol stream (the original stdout)


def emit(obj) -> None:
    _out.write(json.dumps(obj) + "\n")
    _out.flush()


def _status_name(status: int) -> str:
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"


def _text(value) -> str:
    return value.decode(errors="replace") if isinstance(value, bytes) else str(value)


def _clip(text: str, n: int = 300) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[: n - 3] + "..."


def _g(x: float) -> str:
    return f"{x:.6g}"


class CheckFailed(Exception):
    """The check fails with this message."""


class Skipped(Exception):
    """The check cannot be made on this FMU (the message says why): skipped."""


class Terminated(CheckFailed):
    """fmi2DoStep returned fmi2Discard and fmi2GetBooleanStatus(fmi2Terminated) is true:
    the FMU ended the run itself (FMI 2.0.4 §4.2.3). ``k``: the step it refused (the steps
    done before it), ``t``: that step's start, ``last``: fmi2LastSuccessfulTime (None if the
    FMU did not give it)."""

    def __init__(self, what: str, k: int, t: float, last: Optional[float], log: str):
        self.what, self.k, self.t, self.last, self.log = what, k, t, last, log
        super().__init__(f"{what} returned fmi2Discard with fmi2Terminated true: the FMU "
                         f"ended the run itself at t={_g(self.time)}{log}")

    @property
    def time(self) -> float:
        """Where the run ended: fmi2LastSuccessfulTime, else the refused step's start."""
        return self.t if self.last is None else self.last

    def describe(self) -> str:
        last = "not given" if self.last is None else _g(self.last)
        return (f"{self.what} returned fmi2Discard, fmi2GetBooleanStatus(fmi2Terminated) "
                f"fmi2True, fmi2LastSuccessfulTime {last}{self.log}")


# --------------------------------------------------------------------------- the logger

class _Log:
    """The FMU's logger callback for every instance of this process.

    fmpy's native logger proxy (it expands the printf-style message) keeps one Python
    logger per process, so there is one here; it dispatches on the componentEnvironment
    pointer, which is unique per instance. A message whose componentEnvironment is not
    one this process gave to fmi2Instantiate breaks FMI 2.0.4 §2.1.5 and is reported as
    such (cosim.engine.fmu's logger prints such messages instead, which a check cannot see).
    """

    def __init__(self):
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackLoggerTYPE)
        self.sinks: Dict[int, "Instance"] = {}
        self.ids = itertools.count(1)
        self.logger = fmi2CallbackLoggerTYPE(self._dispatch)
        self.allocate = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.free = fmi2CallbackFreeMemoryTYPE(free)
        self.stray: List[str] = []  # problems of messages that reached no instance

    def _dispatch(self, env, instance_name, status, category, message):
        name = _text(instance_name or b"")
        text = _text(message or b"")
        cat = _text(category or b"")
        inst = self.sinks.get(env or 0)
        if inst is None:
            report_logger(f"a message ({_status_name(status)}: {_clip(text, 120)!r}) came "
                          f"with componentEnvironment {env!r}, not the pointer given to "
                          f"fmi2Instantiate (§2.1.5: it \"needs to be passed to the logger "
                          f"function\")")
            return
        inst.on_log(name, int(status), cat, text)

    def callbacks(self, inst: "Instance"):
        """A fmi2CallbackFunctions struct for ``inst`` (keep it alive with the instance)."""
        from fmpy.fmi2 import fmi2CallbackFunctions
        from fmpy.logging import addLoggerProxy
        key = next(self.ids)
        self.sinks[key] = inst
        struct = fmi2CallbackFunctions()
        struct.logger = self.logger
        struct.allocateMemory = self.allocate
        struct.freeMemory = self.free
        struct.componentEnvironment = ctypes.c_void_p(key)
        addLoggerProxy(ctypes.byref(struct))
        return key, struct


_LOG: Optional[_Log] = None
_reported_logger: set = set()
_n_logged = 0


def report_logger(problem: str) -> None:
    """Say once per process that a log message broke a rule (FMI 2.0.4 §2.1.5)."""
    if problem not in _reported_logger and len(_reported_logger) < 20:
        _reported_logger.add(problem)
        emit({"logger": problem})


# --------------------------------------------------------------------------- the FMU

class Context:
    """One FMU, extracted, with its model description and the plan of the run."""

    def __init__(self, fmu: str, workdir: str, plan: dict):
        from fmpy import read_model_description

        from cosim.engine.archive import extract  # the limits again while writing
        self.md = read_model_description(fmu, validate=False)
        self.cs = self.md.coSimulation
        self.unzip = str(extract(fmu, os.path.join(workdir, "fmu"), kind="FMU"))
        self.plan = plan
        self.t0 = float(plan["start"])
        self.h = float(plan["step"])
        self.steps = int(plan["steps"])
        self.last_step = float(plan.get("last_step", self.h))
        self.short = max(1, min(int(plan.get("short", 50)), self.steps))
        self.tolerance = plan.get("tolerance")
        self.fatal: Optional[str] = None  # the call that returned fmi2Fatal
        self.blocked: Optional[str] = None  # why no other group can run (no library)
        self.categories = {c.name for c in self.md.logCategories} \
            if getattr(self.md, "logCategories", None) else set()
        variables = self.md.modelVariables
        self.by_name = {v.name: v for v in variables}

        # outputs, in the order of ModelVariables; read one get call per type
        self.outputs = [v for v in variables if v.causality == "output"]
        self.out_names = [v.name for v in self.outputs]
        self.out_vrs = {kind: [v.valueReference for v in self.outputs if v.type in types]
                        for kind, types in _KINDS.items()}
        order = [i for kind, types in _KINDS.items()
                 for i, v in enumerate(self.outputs) if v.type in types]
        position = {i: j for j, i in enumerate(order)}
        self._perm = [position[i] for i in range(len(self.outputs))]

        # inputs: (kind, vrs, values per step or fixed)
        self.mode = plan.get("inputs", "start")
        self._parameters: List[Tuple[str, list, list]] = []
        self._fixed: List[Tuple[str, list, list]] = []
        self._moving: List[Tuple[str, list, Callable[[int], list]]] = []
        self._setup_inputs(variables)

        real_vrs = {v.valueReference for v in variables if v.type == "Real"}
        top = max((v.valueReference for v in variables), default=-1) + 1
        self.unknown_vr = top if top < 2 ** 32 - 1 else next(
            vr for vr in range(2 ** 32 - 1) if vr not in real_vrs)

    # -- inputs

    @staticmethod
    def _start(v):
        if v.start is None:
            return None
        if v.type == "Real":
            return float(v.start)
        if v.type in ("Integer", "Enumeration"):
            return int(v.start)
        if v.type == "Boolean":
            return v.start in (True, "true", "1", 1)
        return None

    def _setup_inputs(self, variables) -> None:
        inputs = [v for v in variables if v.causality == "input" and v.type != "String"]
        table = self.plan.get("table") if self.mode == "table" else None
        driven = set()
        if table is not None:
            times = [float(t) for t in table["time"]]
            for col in table["columns"]:
                v = self.by_name[col["name"]]
                kind = "Integer" if v.type == "Enumeration" else v.type
                values = col["values"]
                if v.causality == "parameter":
                    self._parameters.append((kind, [v.valueReference],
                                             [_table_value(times, values, self.t0, v)]))
                else:
                    driven.add(v.name)
                    self._moving.append((kind, [v.valueReference], _Interpolated(
                        times, values, v, self.time_of)))
        excite = self.mode == "excite"
        for kind in ("Real", "Integer", "Boolean"):
            held = [v for v in inputs if v.name not in driven and
                    ("Integer" if v.type == "Enumeration" else v.type) == kind
                    and self._start(v) is not None]
            if not held:
                continue
            if kind == "Real" and excite:
                starts = [self._start(v) for v in held]
                amps = [0.1 * float(v.nominal) if getattr(v, "nominal", None) else 0.01
                        for v in held]
                self._moving.append(("Real", [v.valueReference for v in held],
                                     lambda k, s=starts, a=amps: [
                                         x + ai * math.sin(0.7 * k + i)
                                         for i, (x, ai) in enumerate(zip(s, a))]))
            else:
                self._fixed.append((kind, [v.valueReference for v in held],
                                    [self._start(v) for v in held]))

    def describe_inputs(self) -> str:
        n = sum(len(vrs) for _, vrs, _ in self._fixed + self._moving)
        if n == 0:
            return "no inputs"
        if self.mode == "table":
            return f"inputs from the input file ({n} set each step)"
        if self.mode == "excite":
            return f"Real inputs excited around their start values ({n} inputs)"
        return f"inputs held at their start values ({n} inputs)"

    def time_of(self, k: int) -> float:
        """Start of communication step k (an integer step count, never t += h)."""
        return self.t0 + k * self.h

    def step_of(self, k: int) -> float:
        return self.last_step if k == self.steps - 1 else self.h

    def end_of(self, k: int) -> float:
        """End of communication step k."""
        return self.time_of(k) + self.last_step if k == self.steps - 1 else self.time_of(k + 1)

    @staticmethod
    def doing(text: str) -> None:
        emit({"doing": text})


def _table_value(times: Sequence[float], values: Sequence, t: float, v):
    """The value of one input-file column at time t, as the FMU Compliance Checker 2.0.4
    interpolates (src/FMI2/fmi2_input_reader.c): before the first row the first value,
    after the last row the last; in between linear for continuous Reals, else the value of
    the last row at or before t (a row exactly at t counts)."""
    if t <= times[0]:
        return values[0]
    if t >= times[-1]:
        return values[-1]
    i2 = bisect.bisect_left(times, t)  # the first row at or after t
    t1, t2 = times[i2 - 1], times[i2]
    if v.type == "Real" and v.variability == "continuous":
        lam = (t - t1) / (t2 - t1)
        return values[i2 - 1] * (1.0 - lam) + values[i2] * lam
    return values[i2] if t2 == t else values[i2 - 1]


class _Interpolated:
    """One input-file column, evaluated at the start time of step k."""

    def __init__(self, times, values, v, time_of):
        self.times, self.values, self.v, self.time_of = times, values, v, time_of

    def __call__(self, k: int) -> list:
        return [_table_value(self.times, self.values, self.time_of(k), self.v)]


class Instance:
    """One FMU instance through fmpy, with what it logged and what happened to it."""

    def __init__(self, ctx: Context, name: str):
        self.ctx, self.name = ctx, name
        self.slave = None
        self.struct = None
        self.key = None
        self.name_buffer = None
        self.log: List[str] = []  # the last 50 messages the FMU logged
        self.n_logged = 0
        self.loaded = self.instantiated = self.initialised = self.terminated = False
        self.freed = self.errored = False
        self.ended: Optional[Terminated] = None  # the FMU ended the run itself

    # -- logging

    def on_log(self, name: str, status: int, category: str, message: str) -> None:
        global _n_logged
        _n_logged += 1
        self.n_logged += 1
        self.log.append(message)
        del self.log[:-50]
        if name != self.name:
            if name and set(name) == {"?"} and len(name) == len(self.name):
                report_logger(f"{self.name}: the FMU logs with the instanceName buffer that "
                              "was passed to fmi2Instantiate (overwritten since) instead of a "
                              "copy of the string (§2.1.2: an fmi2String input the FMU uses "
                              "later \"must\" be copied)")
            else:
                report_logger(f"{self.name}: a message came with instanceName {name!r}, "
                              f"not {self.name!r} (§2.1.5: \"instanceName is the name of the "
                              "FMU instance that calls this function\")")
        if not self.ctx.categories:
            if category:
                report_logger(f"a message came with category {category!r} but the FMU "
                              "defines no LogCategories (§2.1.5: \"If the FMU does not define "
                              "any log categories, category must be NULL\")")
        elif category and category not in self.ctx.categories:
            report_logger(f"a message came with category {category!r}, which is not among "
                          f"the LogCategories ({', '.join(sorted(self.ctx.categories))}) "
                          "(§2.1.5: the allowed values are defined by LogCategories)")

    def _log_since(self, mark: int) -> str:
        new = min(self.n_logged - mark, len(self.log))
        lines = [m for m in self.log[len(self.log) - new:] if m]
        return ("; FMU log: " + " | ".join(_clip(m) for m in lines[-3:])) if lines else ""

    # -- calls

    def call(self, what: str, fn: Callable, *args, quiet: bool = False):
        """Call an fmpy wrapper: ``(status, result, log text)``; fmi2Fatal is recorded."""
        from fmpy.fmi1 import FMICallException
        mark = self.n_logged
        if not quiet:
            self.ctx.doing(f"{what} on {self.name}")
        try:
            result, status = fn(*args), OK  # fmpy raises for anything worse than a warning
        except FMICallException as e:
            status, result = int(e.status), None
        if status == FATAL:
            self.ctx.fatal = self.ctx.fatal or what
        elif status == ERROR:
            self.errored = True
        return status, result, self._log_since(mark)

    def ok(self, what: str, fn: Callable, *args, quiet: bool = False):
        """Call and require fmi2OK or fmi2Warning; the result otherwise a failed check."""
        status, result, log = self.call(what, fn, *args, quiet=quiet)
        if status > WARNING:
            raise CheckFailed(f"{what} returned {_status_name(status)}{log}")
        return result

    # -- the steps every check is made of

    def load(self) -> Tuple[str, str]:
        """Load the shared library; fmi2GetVersion and fmi2GetTypesPlatform."""
        from fmpy.fmi2 import FMU2Slave
        self.ctx.doing(f"loading the shared library for {self.name}")
        try:
            self.slave = FMU2Slave(guid=self.ctx.md.guid, unzipDirectory=self.ctx.unzip,
                                   modelIdentifier=self.ctx.cs.modelIdentifier,
                                   instanceName=self.name)
        except Exception as e:
            raise CheckFailed(f"cannot load the FMU's shared library: {_clip(e, 500)}")
        self.loaded = True
        self.ctx.doing("fmi2GetVersion, fmi2GetTypesPlatform")
        return _text(self.slave.getVersion()), _text(self.slave.getTypesPlatform())

    def instantiate(self) -> str:
        from fmpy.fmi2 import fmi2CoSimulation, fmi2False, fmi2True
        if not self.loaded:
            self.load()
        self.key, self.struct = _LOG.callbacks(self)
        self.slave.callbacks = self.struct
        # a buffer of our own, overwritten after the call: an FMU that keeps the pointer
        # instead of copying the string logs "????" later (FMI 2.0.4 §2.1.2)
        self.name_buffer = ctypes.create_string_buffer(self.name.encode())
        # a percent-encoded file URI; a pythonfmu FMU, which decodes nothing but %20 and
        # crashes on any other escape, gets its path with only the spaces encoded (the
        # master does the same: cosim.engine.fmu.resource_location)
        from cosim.engine.fmu import resource_location
        resources = resource_location(
            self.ctx.unzip, (self.ctx.md.generationTool or "").startswith("PythonFMU"))
        self.ctx.doing(f"fmi2Instantiate({self.name!r})")
        mark = self.n_logged
        component = self.slave.fmi2Instantiate(
            self.name_buffer, fmi2CoSimulation, self.ctx.md.guid.encode(),
            resources.encode(), ctypes.byref(self.struct), fmi2False, fmi2True)
        if not component:
            log = self._log_since(mark)
            self.slave.freeLibrary()
            self.loaded = False
            raise CheckFailed(f"fmi2Instantiate returned NULL{log}")
        ctypes.memset(self.name_buffer, ord("?"), len(self.name))
        self.slave.component = component
        self.instantiated = True
        return "fmi2Instantiate gave an instance"

    def set_values(self, groups, what: str, quiet: bool = False) -> None:
        setters = {"Real": self.slave.setReal, "Integer": self.slave.setInteger,
                   "Boolean": self.slave.setBoolean}
        for kind, vrs, values in groups:
            self.ok(f"fmi2Set{kind}({what})", setters[kind], list(vrs), list(values),
                    quiet=quiet)

    def set_inputs(self, k: int, quiet: bool = False) -> None:
        """The inputs before step k (k = 0 also in Initialization Mode)."""
        self.set_values(self.ctx._fixed, "inputs", quiet)
        if self.ctx._moving:
            self.set_values([(kind, vrs, fn(k)) for kind, vrs, fn in self.ctx._moving],
                            "inputs", quiet)

    def setup(self) -> None:
        self.set_values(self.ctx._parameters, "parameters from the input file")
        self.ok(f"fmi2SetupExperiment(startTime={_g(self.ctx.t0)})",
                self.slave.setupExperiment, self.ctx.tolerance, self.ctx.t0, None)

    def enter_exit(self) -> None:
        self.ok("fmi2EnterInitializationMode", self.slave.enterInitializationMode)
        self.set_inputs(0)
        self.ok("fmi2ExitInitializationMode", self.slave.exitInitializationMode)
        self.initialised = True

    def start(self) -> None:
        """setupExperiment, initialisation (inputs set in Initialization Mode)."""
        self.setup()
        self.enter_exit()

    def outputs(self, where: str, quiet: bool = False) -> tuple:
        """Every output, in the order of ModelVariables."""
        values: list = []
        for kind, getter in (("Real", self.slave.getReal), ("Integer", self.slave.getInteger),
                             ("Boolean", self.slave.getBoolean),
                             ("String", self.slave.getString)):
            vrs = self.ctx.out_vrs[kind]
            if vrs:
                got = self.ok(f"fmi2Get{kind}(outputs) {where}", getter, vrs, quiet=quiet)
                if kind == "String":
                    got = [None if s is None else s.decode(errors="replace") for s in got]
                elif kind == "Boolean":
                    got = [bool(b) for b in got]
                values += got
        return tuple(values[i] for i in self.ctx._perm)

    def step(self, k: int) -> None:
        """Communication step k; `Terminated` if the FMU ends the run itself there (fmi2Discard
        with fmi2Terminated true), `CheckFailed` for any other status worse than a warning."""
        from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated
        t, h = self.ctx.time_of(k), self.ctx.step_of(k)
        self.set_inputs(k, quiet=True)
        what = f"fmi2DoStep(t={_g(t)}, h={h:g})"
        self.ctx.doing(f"{what} on {self.name}")
        status, _, log = self.call(what, self.slave.doStep, t, h, False, quiet=True)
        if status <= WARNING:
            return
        if status == DISCARD:
            # FMI 2.0.4 §4.2.3: after fmi2Discard the master may ask whether the slave wants
            # to end the simulation, and when it stopped
            st, terminated, _ = self.call("fmi2GetBooleanStatus(fmi2Terminated)",
                                          self.slave.getBooleanStatus, fmi2Terminated)
            if st <= WARNING and terminated:
                st, last, _ = self.call("fmi2GetRealStatus(fmi2LastSuccessfulTime)",
                                        self.slave.getRealStatus, fmi2LastSuccessfulTime)
                self.ended = Terminated(what, k, t, last if st <= WARNING else None, log)
                raise self.ended
            why = ("fmi2GetBooleanStatus(fmi2Terminated) returned " + _status_name(st)
                   if st > WARNING else "fmi2GetBooleanStatus(fmi2Terminated) is fmi2False")
            raise CheckFailed(f"{what} returned fmi2Discard and {why}: the FMU did not end "
                              f"the run, it refused the step{log}")
        raise CheckFailed(f"{what} returned {_status_name(status)}{log}")

    def run(self, k0: int, n: int, on_row: Optional[Callable[[float, tuple], None]] = None
            ) -> List[tuple]:
        """Steps k0 .. k0+n-1; the outputs after each. A run the FMU ends itself stops there
        (``self.ended`` says where) with the rows of the steps done."""
        rows = []
        for k in range(k0, k0 + n):
            try:
                self.step(k)
            except Terminated:
                break
            t_end = self.ctx.end_of(k)
            row = self.outputs(f"after the step at t={_g(self.ctx.time_of(k))}", quiet=True)
            rows.append(row)
            if on_row is not None:
                on_row(t_end, row)
        return rows

    def close(self) -> None:
        """Terminate if that is allowed, then free; nothing at all after fmi2Fatal."""
        if self.ctx.fatal or not self.instantiated or self.freed:
            return
        if self.initialised and not self.terminated and not self.errored:
            self.call("fmi2Terminate", self.slave.terminate)
            self.terminated = True
            if self.ctx.fatal:
                return
        self.ctx.doing(f"fmi2FreeInstance on {self.name}")
        self.slave.freeInstance()
        self.freed = True
        _LOG.sinks.pop(self.key, None)


def _first_difference(a: Sequence[tuple], b: Sequence[tuple], names: Sequence[str],
                      with_init: bool = False) -> str:
    """The first output that differs between two runs, or "". ``with_init``: the first row
    of each run holds the outputs after initialisation."""
    for k, (ra, rb) in enumerate(zip(a, b)):
        for name, x, y in zip(names, ra, rb):
            if x != y and not (isinstance(x, float) and isinstance(y, float)
                               and math.isnan(x) and math.isnan(y)):
                when = ("after initialisation" if with_init and k == 0 else
                        f"after step {k if with_init else k + 1}")
                return f"{name} {when}: {x!r} then {y!r}"
    if len(a) != len(b):
        return f"{len(a)} rows then {len(b)}"
    return ""


class Group:
    """Runs the checks of one group and writes them to the protocol."""

    def __init__(self, ctx: Context, name: str):
        self.ctx, self.name = ctx, name
        self.passed: Dict[str, bool] = {}

    def check(self, name: str, fn: Callable[[], str], requires: Sequence[str] = (),
              unless: Optional[str] = None) -> bool:
        """Run ``fn`` as the check ``name``; ``requires`` names earlier checks that must have
        passed, ``unless`` is a reason to skip. True if it passed. ``fn`` returns the
        message, or ``(message, returned status)`` for a probe."""
        assert name in GROUPS[self.name], name
        if self.ctx.fatal:
            return self._result(name, "skip", "not run: an FMI call returned fmi2Fatal "
                                              f"(during {self.ctx.fatal}); no FMI function "
                                              "may be called again in this process")
        if self.ctx.blocked and self.name != "lifecycle":
            return self._result(name, "skip", f"not run: {self.ctx.blocked}")
        missing = [r for r in requires if not self.passed.get(r)]
        if missing:
            return self._result(name, "skip", f"not run: needs {missing[0]!r} to pass")
        if unless:
            return self._result(name, "skip", unless)
        emit({"start": name})
        returned = None
        try:
            message = fn()
            if isinstance(message, tuple):
                message, returned = message
            status = "pass"
        except Probed as e:
            status, message, returned = "fail", str(e), e.returned
        except Skipped as e:
            status, message = "skip", f"not run: {e}"
        except CheckFailed as e:
            status, message = "fail", str(e)
        except Exception as e:  # fmpy raising something else, or a checker bug: a finding
            status, message = "fail", f"{type(e).__name__}: {_clip(e, 500)}"
        return self._result(name, status, message or "", returned)

    def _result(self, name: str, status: str, message: str, returned=None) -> bool:
        self.passed[name] = status == "pass"
        event = {"result": name, "status": status, "message": message}
        if returned is not None:
            event["returned"] = returned
        emit(event)
        return status == "pass"


class Probed(CheckFailed):
    """A probe failed; ``returned`` is the status name the probed call returned."""

    def __init__(self, message: str, returned: str):
        super().__init__(message)
        self.returned = returned


# --------------------------------------------------------------------------- groups


class _OutputLimits:
    """Watches the outputs of the simulation for values the FMU is not expected to give:
    NaN or infinity, a value outside the declared [min, max], an enumeration value that
    is no item (first occurrence per output)."""

    def __init__(self, ctx: Context):
        self.names = ctx.out_names
        self.limits = []
        for v in ctx.outputs:
            dt = getattr(v, "declaredType", None)
            lo = v.min if v.min is not None else getattr(dt, "min", None)
            hi = v.max if v.max is not None else getattr(dt, "max", None)
            items = None
            if v.type == "Enumeration" and dt is not None and getattr(dt, "items", None):
                items = {int(it.value) for it in dt.items}
            numeric = v.type in ("Real", "Integer", "Enumeration")
            self.limits.append((v.type == "Real",
                                float(lo) if numeric and lo is not None else None,
                                float(hi) if numeric and hi is not None else None, items))
        self.found: Dict[str, str] = {}

    def watch(self, t: float, row: tuple) -> None:
        for name, x, (real, lo, hi, items) in zip(self.names, row, self.limits):
            if name in self.found or x is None or isinstance(x, (str, bool)):
                continue
            if real and not math.isfinite(x):
                self.found[name] = f"{name} is {x} at t={_g(t)}"
            elif lo is not None and x < lo - 1e-9 * max(1.0, abs(lo)):
                self.found[name] = f"{name} = {x!r} < min = {lo:g} at t={_g(t)}"
            elif hi is not None and x > hi + 1e-9 * max(1.0, abs(hi)):
                self.found[name] = f"{name} = {x!r} > max = {hi:g} at t={_g(t)}"
            elif items is not None and int(x) not in items:
                self.found[name] = f"{name} = {x!r} is no item of its enumeration at t={_g(t)}"


class _CsvWriter:
    """The simulated outputs as an FMI cross-check CSV, in the FMU Compliance Checker's
    format: quoted names, "time" first, Reals as %.16E, Booleans 1/0, CR LF.

    A file it cannot write (no such folder, no permission, a full disk) is the checker's
    failure, not the FMU's: ``error`` says what went wrong, writing stops, and the
    simulation goes on."""

    def __init__(self, path: str, ctx: Context):
        self.path, self.error, self.file = path, None, None
        self.kinds = [v.type for v in ctx.outputs]
        names = ["time"] + ctx.out_names
        try:
            self.file = open(path, "w", encoding="utf-8", newline="")
        except OSError as e:
            self._failed(e)
            return
        self._write(",".join('"' + n.replace('"', '""') + '"' for n in names) + "\r\n")

    def _failed(self, e: OSError) -> None:
        from cosim.engine.lifecycle import os_error_message
        self.error = os_error_message(e, f"cannot write the output CSV {self.path}")
        if self.file is not None:
            try:
                self.file.close()
            except OSError:
                pass
            self.file = None

    def _write(self, text: str) -> None:
        if self.file is None:
            return
        try:
            self.file.write(text)
        except OSError as e:
            self._failed(e)

    def row(self, t: float, values: tuple) -> None:
        if self.file is None:
            return
        cells = ["%.16E" % t]
        for kind, x in zip(self.kinds, values):
            if kind == "Real":
                cells.append("%.16E" % x)
            elif kind == "Boolean":
                cells.append("1" if x else "0")
            elif kind == "String":
                cells.append('"' + (x or "").replace('"', '""') + '"')
            else:
                cells.append("%d" % x)
        self._write(",".join(cells) + "\r\n")

    def close(self) -> None:
        if self.file is not None:
            try:
                self.file.close()
            except OSError as e:
                self.file = None
                self._failed(e)
            self.file = None


def lifecycle(ctx: Context, g: Group) -> None:
    a = Instance(ctx, "validate_a")
    first: List[tuple] = []  # outputs after initialisation, then after each step
    limits = _OutputLimits(ctx)
    n, short = ctx.steps, ctx.short

    def exported():
        from fmpy import platform, sharedLibraryExtension
        path = os.path.join(ctx.unzip, "binaries", platform,
                            ctx.cs.modelIdentifier + sharedLibraryExtension)
        ctx.doing(f"loading {os.path.basename(path)} with ctypes")
        try:
            lib = ctypes.CDLL(path)
        except OSError as e:
            raise CheckFailed(f"cannot load the shared library: {_clip(e, 500)}")
        missing = [f for f in CS_FUNCTIONS if not hasattr(lib, f)]
        if missing:
            raise CheckFailed(f"{len(missing)} of the {len(CS_FUNCTIONS)} functions of FMI 2.0 "
                              f"for Co-Simulation are not exported: {', '.join(missing)}")
        return f"all {len(CS_FUNCTIONS)} functions of FMI 2.0 for Co-Simulation are exported"

    def version():
        v, p = a.load()
        problems = []
        if v != "2.0":
            problems.append(f"fmi2GetVersion returned {v!r}, not '2.0'")
        if p != "default":
            problems.append(f"fmi2GetTypesPlatform returned {p!r}, not 'default' (the "
                            "standard fmi2TypesPlatform.h, which this checker uses)")
        if problems:
            raise CheckFailed("; ".join(problems))
        return f"fmi2GetVersion {v}, fmi2GetTypesPlatform {p}"

    def initialise():
        a.enter_exit()
        return (f"fmi2EnterInitializationMode, {ctx.describe_inputs()} in Initialization "
                "Mode, fmi2ExitInitializationMode: fmi2OK")

    def outputs():
        first.append(a.outputs("after initialisation"))
        limits.watch(ctx.t0, first[0])
        k = len(first[0])
        return "the FMU has no outputs" if not k else \
            f"{k} output{'s' if k != 1 else ''} read after initialisation"

    def simulate():
        writer = _CsvWriter(ctx.plan["csv"], ctx) if ctx.plan.get("csv") else None

        def on_row(t, row):
            limits.watch(t, row)
            if writer is not None:
                writer.row(t, row)
        try:
            if writer is not None and first:
                writer.row(ctx.t0, first[0])
            first.extend(a.run(0, n, on_row))
            e = a.ended
            if e is not None and e.last is not None and e.last > e.t + 1e-12 * max(1.0, abs(e.t)):
                # the FMU got past the refused step's start: its outputs at the time it
                # reached (what fmpy's simulate_fmu records too)
                on_row(e.last, a.outputs(f"after fmi2Discard at t={_g(e.last)}", quiet=True))
        finally:
            if writer is not None:
                writer.close()
                if writer.error:  # the checker's failure: the parent exits 3, the FMU passes
                    emit({"tool_error": writer.error})
        stop = ctx.end_of(n - 1)
        text = (f"{n} step{'s' if n != 1 else ''} of {ctx.h:g} s from t={_g(ctx.t0)} to "
                f"{_g(stop)} s ({ctx.plan.get('source', 'plan')})")
        if ctx.last_step != ctx.h and n > 1:
            text += f", the last {ctx.last_step:.6g} s long to end on the stop time"
        if a.ended is not None:
            e = a.ended
            text += (f"; the FMU ended the run itself at t={_g(e.time)}, in the step from "
                     f"t={_g(e.t)} after {e.k} of these steps (fmi2Discard with "
                     "fmi2Terminated, §4.2.3)")
        return f"{text}; {ctx.describe_inputs()}; outputs read after each step"

    def self_termination():
        e = a.ended
        if e is None:
            return "the FMU did not end the run itself (no fmi2Discard)"
        text = (f"the FMU ended the run itself at t={_g(e.time)}, after {e.k} steps: "
                f"{e.describe()}")
        if e.last is not None and not (e.t - 1e-9 * max(1.0, abs(e.t)) <= e.last
                                       <= e.t + ctx.step_of(e.k) * (1 + 1e-9)):
            text += (f"; fmi2LastSuccessfulTime {_g(e.last)} lies outside the refused step "
                     f"[{_g(e.t)}, {_g(e.t + ctx.step_of(e.k))}]")
        return text

    def output_values():
        if limits.found:
            shown = list(limits.found.values())
            raise CheckFailed(f"{len(shown)} output{'s' if len(shown) != 1 else ''} took a "
                              f"value the FMU is not expected to return: " + "; ".join(shown[:10]))
        return "every Real output finite, every output within its min/max"

    def terminate():
        a.terminated = True  # whatever it returns, not again
        a.ok("fmi2Terminate", a.slave.terminate)
        return "fmi2OK after the simulation"

    def reset():
        sim_end = a.ended
        a.ok("fmi2Reset", a.slave.reset)  # allowed after fmi2Error and when terminated too
        a.initialised = a.errored = a.terminated = False
        a.ended = None
        a.start()
        again = [a.outputs("after initialisation")] + a.run(0, short)
        again_end = a.ended
        if again_end is not None and (sim_end is None or again_end.k != sim_end.k):
            before = (f"the first run went on to step {min(short, n)}" if sim_end is None
                      else f"the first run ended itself after {sim_end.k} steps")
            raise CheckFailed(f"after fmi2Reset the FMU ended the run itself after "
                              f"{again_end.k} steps ({again_end.describe()}); {before}")
        diff = _first_difference(first[:short + 1], again, ctx.out_names, with_init=True)
        if diff:
            raise CheckFailed(f"after fmi2Reset the same inputs gave other outputs than the "
                              f"first run: {diff}")
        return (f"fmi2Reset, setupExperiment, initialisation and {short} steps again: the "
                "same outputs as the simulation")

    def free():
        a.close()
        return "fmi2FreeInstance returned"

    for name, fn, needs in (("exported functions", exported, ()),
                            ("version and platform", version, ("exported functions",)),
                            ("instantiate", a.instantiate, ("version and platform",))):
        if not g.check(name, fn, requires=needs) and not ctx.blocked:
            ctx.blocked = f"{name!r} failed"
    g.check("setupExperiment", lambda: (a.setup(), "fmi2OK")[1], requires=("instantiate",))
    g.check("initialisation", initialise, requires=("setupExperiment",))
    g.check("outputs", outputs, requires=("initialisation",))
    g.check("simulation", simulate, requires=("outputs",))
    g.check("self-termination", self_termination, requires=("simulation",))
    g.check("output values", output_values, requires=("simulation",))
    g.check("terminate", terminate, unless=(
        "not run: the instance is not initialised" if not a.initialised else
        "not run: an earlier call returned fmi2Error, after which fmi2Terminate may not be "
        "called (§2.1.6)" if a.errored else None))
    g.check("reset", reset, requires=("simulation",))
    g.check("free", free, unless=None if a.instantiated else
            "not run: there is no instance to free")


def _state_round_trip(ctx: Context, name: str, save: Callable, restore: Callable,
                      what: str) -> str:
    """Run ``n`` steps, ``save(inst)``, ``n`` steps, ``restore(inst, saved)``, the same ``n``
    steps again; the two runs must agree. Each check has an instance of its own, so no
    earlier check leaves it at a time it does not expect. An FMU that ends the run itself
    during the first ``n`` steps (after ``m``) is saved after ``m // 2`` steps instead, in a
    new instance; both runs after the save must then end at the same step."""
    n = ctx.short
    lead = n
    for attempt in (1, 2, 3):
        inst = Instance(ctx, name)
        try:
            with _getting_there():
                inst.instantiate()
                inst.start()
                inst.run(0, lead)
            if inst.ended is not None:
                done = inst.ended.k
                if attempt == 1 and done >= 2:
                    lead = done // 2
                    continue
                raise Skipped(f"the FMU ended the run itself after {done} step"
                              f"{'s' if done != 1 else ''}, too early to save a state in "
                              "between")
            saved = save(inst)
            once = inst.run(lead, n)
            once_end, inst.ended = inst.ended, None
            if once_end is not None and not once and attempt < 3 and lead >= 2:
                lead //= 2  # it ended right after the save: save earlier
                continue
            restore(inst, saved)
            again = inst.run(lead, n)
            again_end = inst.ended
            diff = _first_difference(once, again, ctx.out_names)
            if diff:
                raise CheckFailed(f"after {what} the same {n} steps gave other outputs: "
                                  f"{diff}")
            if (once_end is None) != (again_end is None):
                first, second = (("ended itself", "did not") if once_end is not None else
                                 ("did not end itself", "did"))
                raise CheckFailed(f"after {what} the FMU {second} where the first run "
                                  f"{first}")
            text = (f"saved after {lead} steps, {len(once)} steps, restored, the same "
                    f"{len(again)} steps: identical outputs")
            if once_end is not None:
                text += f", both runs ended by the FMU itself at t={_g(once_end.time)}"
            return text
        finally:
            inst.close()
    raise AssertionError("unreachable")


def fmu_state(ctx: Context, g: Group) -> None:
    def save_state(inst):
        return inst.ok("fmi2GetFMUstate", inst.slave.getFMUstate)

    def restore_state(inst, saved):
        inst.ok("fmi2SetFMUstate", inst.slave.setFMUstate, saved)
        inst.ok("fmi2FreeFMUstate", inst.slave.freeFMUstate, saved)

    def save_serialized(inst):
        saved = inst.ok("fmi2GetFMUstate", inst.slave.getFMUstate)
        blob = inst.ok("fmi2SerializeFMUstate", inst.slave.serializeFMUstate, saved)
        inst.ok("fmi2FreeFMUstate", inst.slave.freeFMUstate, saved)
        return blob

    def restore_serialized(inst, blob):
        restored = inst.ok("fmi2DeSerializeFMUstate", inst.slave.deSerializeFMUstate, blob)
        inst.ok("fmi2SetFMUstate", inst.slave.setFMUstate, restored)
        inst.ok("fmi2FreeFMUstate", inst.slave.freeFMUstate, restored)

    def state():
        return _state_round_trip(ctx, "validate_state", save_state, restore_state,
                                 "fmi2SetFMUstate")

    def serialized():
        size = []

        def save(inst):
            blob = save_serialized(inst)
            size.append(len(blob))
            return blob
        text = _state_round_trip(ctx, "validate_serialized", save, restore_serialized,
                                 "a serialize/deserialize round trip")
        return text.replace("saved after", f"serialized to {size[-1]} bytes after", 1)

    g.check("FMU state", state, unless=None if ctx.cs.canGetAndSetFMUstate else
            "the FMU does not claim canGetAndSetFMUstate")
    g.check("serialized FMU state", serialized, unless=(
        "the FMU does not claim both canGetAndSetFMUstate and canSerializeFMUstate"
        if not (ctx.cs.canSerializeFMUstate and ctx.cs.canGetAndSetFMUstate) else None))


def _once_per_process(ctx: Context) -> Optional[str]:
    if ctx.cs.canBeInstantiatedOnlyOncePerProcess:
        return "the FMU declares canBeInstantiatedOnlyOncePerProcess"
    return None


def instances(ctx: Context, g: Group) -> None:
    def two():
        a, b = Instance(ctx, "validate_a"), Instance(ctx, "validate_b")
        n = ctx.short
        try:
            for inst in (a, b):
                inst.instantiate()
            for inst in (a, b):
                inst.start()
            b0 = b.outputs("of validate_b after initialisation")
            a_rows = a.run(0, n)
            b1 = b.outputs(f"of validate_b after {n} steps of validate_a")
            diff = _first_difference([b0], [b1], ctx.out_names)
            if diff:
                raise CheckFailed(f"stepping validate_a changed the outputs of validate_b: "
                                  f"{diff.replace(' after step 1', '')}")
            b_rows = b.run(0, n)
            diff = _first_difference(a_rows, b_rows, ctx.out_names)
            if diff:
                raise CheckFailed(f"two instances given the same inputs gave different "
                                  f"outputs: {diff}")
        finally:
            for inst in (a, b):
                inst.close()
        ended = "" if a.ended is None else f" (the FMU ended both runs itself at t=" \
                                           f"{_g(a.ended.time)})"
        return (f"validate_a and validate_b at once: stepping one leaves the other's outputs "
                f"alone, and both give the same outputs over {len(a_rows)} steps{ended}")

    g.check("two instances", two, unless=_once_per_process(ctx))


def determinism(ctx: Context, g: Group) -> None:
    def fresh_run(name):
        inst = Instance(ctx, name)
        try:
            inst.instantiate()
            inst.start()
            return [inst.outputs("after initialisation")] + inst.run(0, ctx.short)
        finally:
            inst.close()

    def check():
        one = fresh_run("validate_run1")
        two = fresh_run("validate_run2")
        diff = _first_difference(one, two, ctx.out_names, with_init=True)
        if diff:
            raise CheckFailed(f"two fresh runs with the same inputs gave different outputs: "
                              f"{diff}")
        return f"two fresh runs of {ctx.short} steps with the same inputs: identical outputs"

    g.check("determinism", check, unless=_once_per_process(ctx))


@contextmanager
def _getting_there():
    """The calls that lead to the state a probe is about: their failure says so."""
    try:
        yield
    except CheckFailed as e:
        raise CheckFailed(f"could not get to the state to probe: {e}") from None


def _expect_refusal(inst: Instance, what: str, fn: Callable, *args, when: str):
    """A probe: the call must return an error status (fmi2Discard, fmi2Error or fmi2Fatal);
    ``(message, status name)``, or `Probed`."""
    status, _, log = inst.call(what, fn, *args)
    name = _status_name(status)
    if status <= WARNING:
        raise Probed(f"{what} {when} returned {name}, not an error status{log}", name)
    note = (" (an error status, but fmi2Fatal gives up every instance of the FMU in the "
            "process where fmi2Error would do)" if status == FATAL else "")
    return f"{what} {when} returned {name}{note}{log}", name


def doStep_before_initialisation(ctx: Context, g: Group) -> None:
    def before_init():
        inst = Instance(ctx, "validate_wrong_state")
        try:
            with _getting_there():
                inst.instantiate()
            return _expect_refusal(inst, "fmi2DoStep", inst.slave.doStep, ctx.t0, ctx.h, False,
                                   when="right after fmi2Instantiate")
        finally:
            inst.close()

    g.check("doStep before initialisation", before_init)


def doStep_after_terminate(ctx: Context, g: Group) -> None:
    def after_terminate():
        inst = Instance(ctx, "validate_wrong_state")
        try:
            with _getting_there():
                inst.instantiate()
                inst.start()
                inst.step(0)
                inst.ok("fmi2Terminate", inst.slave.terminate)
                inst.terminated = True
            return _expect_refusal(inst, "fmi2DoStep", inst.slave.doStep,
                                   ctx.end_of(0), ctx.h, False,
                                   when="after fmi2Terminate")
        finally:
            inst.close()

    g.check("doStep after terminate", after_terminate)


def negative_step_size(ctx: Context, g: Group) -> None:
    def negative_step():
        inst = Instance(ctx, "validate_invalid")
        try:
            with _getting_there():
                inst.instantiate()
                inst.start()
            return _expect_refusal(inst, f"fmi2DoStep(t={_g(ctx.t0)}, h={-ctx.h:g})",
                                   inst.slave.doStep, ctx.t0, -ctx.h, False,
                                   when="with a negative step size")
        finally:
            inst.close()

    g.check("negative step size", negative_step)


def unknown_value_reference(ctx: Context, g: Group) -> None:
    def unknown_vr():
        inst = Instance(ctx, "validate_invalid")
        try:
            with _getting_there():
                inst.instantiate()
                inst.start()
            return _expect_refusal(inst, f"fmi2GetReal(vr={ctx.unknown_vr})",
                                   inst.slave.getReal, [ctx.unknown_vr],
                                   when="of a value reference no variable has")
        finally:
            inst.close()

    g.check("unknown value reference", unknown_vr)


RUNNERS = {"lifecycle": lifecycle, "FMU state": fmu_state, "two instances": instances,
           "determinism": determinism,
           "doStep before initialisation": doStep_before_initialisation,
           "doStep after terminate": doStep_after_terminate,
           "negative step size": negative_step_size,
           "unknown value reference": unknown_value_reference}
assert set(RUNNERS) == set(GROUPS)


def main(argv=None) -> int:
    global _out, _LOG, _n_logged
    p = argparse.ArgumentParser(prog="python -m cosim.validate.child")
    p.add_argument("fmu")
    p.add_argument("--workdir", required=True)
    p.add_argument("--plan", required=True, help="the plan, a JSON file")
    p.add_argument("--groups", required=True, help="comma-separated group names")
    args = p.parse_args(argv)

    try:  # an FMU that crashes the process should not leave a core dump behind
        import resource
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    except (ImportError, ValueError, OSError):
        pass
    # the protocol keeps the original stdout; the FMU's prints go to stderr
    _out = os.fdopen(os.dup(1), "w", buffering=1, encoding="utf-8")
    os.dup2(2, 1)
    sys.stdout = sys.stderr

    with open(args.plan, encoding="utf-8") as f:
        plan = json.load(f)
    _LOG = _Log()
    from cosim.errors import ArchiveError
    try:
        ctx = Context(args.fmu, args.workdir, plan)
    except ArchiveError as e:  # what unpacking found that the directory did not show
        print(f"cannot unpack the FMU: {e.reason}", file=sys.stderr)
        sys.stderr.flush()
        os._exit(1)
    for name in [g for g in args.groups.split(",") if g]:
        emit({"group": name})
        _n_logged = 0
        RUNNERS[name](ctx, Group(ctx, name))
        emit({"logged": _n_logged})
        emit({"group_done": name})
        if ctx.fatal:
            emit({"fatal": ctx.fatal})
            break
    else:
        emit({"done": True})
    _out.flush()
    sys.stderr.flush()
    # no interpreter shutdown: an FMU may have left things that crash at exit, and after
    # fmi2Fatal nothing of the FMU may be touched again
    os._exit(0)


if __name__ == "__main__":
    main()
