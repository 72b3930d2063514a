"""The FMU in the child process, through fmpy: the `Context` (the FMU extracted, its model
description, the plan), an `Instance` and its calls, the FMU's logger, and the exceptions a
check ends with. One reason to change: how the child calls the FMU.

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

import bisect
import ctypes
import itertools
import math
import os
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from cosim.validation.child_protocol import emit, report_logger


OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4

STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal",
                "fmi2Pending")

#: FMI 2.0 variable types by the get/set function that reads them
_KINDS = {"Real": ("Real",), "Integer": ("Integer", "Enumeration"), "Boolean": ("Boolean",),
          "String": ("String",)}


def status_name(status: int) -> str:
    """The name of an fmi2Status (``status 7`` for one the standard does not have)."""
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"


def as_text(value) -> str:
    """A C string from fmpy (bytes) or any other value as text."""
    return value.decode(errors="replace") if isinstance(value, bytes) else str(value)


def clip(text: str, n: int = 300) -> str:
    """``text`` on one line, at most ``n`` characters long."""
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[: n - 3] + "..."


def fmt_g(x: float) -> str:
    """``x`` with 6 significant digits (the times in messages)."""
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
                         f"ended the run itself at t={fmt_g(self.time)}{log}")

    @property
    def time(self) -> float:
        """Where the run ended: fmi2LastSuccessfulTime, else the refused step's start."""
        return self.t if self.last is None else self.last

    def describe(self) -> str:
        last = "not given" if self.last is None else fmt_g(self.last)
        return (f"{self.what} returned fmi2Discard, fmi2GetBooleanStatus(fmi2Terminated) "
                f"fmi2True, fmi2LastSuccessfulTime {last}{self.log}")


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
        name = as_text(instance_name or b"")
        text = as_text(message or b"")
        cat = as_text(category or b"")
        inst = self.sinks.get(env or 0)
        if inst is None:
            report_logger(f"a message ({status_name(status)}: {clip(text, 120)!r}) came "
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
_n_logged = 0


def open_logger() -> None:
    """Make the one logger of this process (before the first `Context`)."""
    global _LOG
    _LOG = _Log()


def take_logged() -> int:
    """The messages logged since the last call (the count of one group)."""
    global _n_logged
    n, _n_logged = _n_logged, 0
    return n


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
        return ("; FMU log: " + " | ".join(clip(m) for m in lines[-3:])) if lines else ""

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
            raise CheckFailed(f"{what} returned {status_name(status)}{log}")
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
            raise CheckFailed(f"cannot load the FMU's shared library: {clip(e, 500)}")
        self.loaded = True
        self.ctx.doing("fmi2GetVersion, fmi2GetTypesPlatform")
        return as_text(self.slave.getVersion()), as_text(self.slave.getTypesPlatform())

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
        self.ok(f"fmi2SetupExperiment(startTime={fmt_g(self.ctx.t0)})",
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
        what = f"fmi2DoStep(t={fmt_g(t)}, h={h:g})"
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
            why = ("fmi2GetBooleanStatus(fmi2Terminated) returned " + status_name(st)
                   if st > WARNING else "fmi2GetBooleanStatus(fmi2Terminated) is fmi2False")
            raise CheckFailed(f"{what} returned fmi2Discard and {why}: the FMU did not end "
                              f"the run, it refused the step{log}")
        raise CheckFailed(f"{what} returned {status_name(status)}{log}")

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
            row = self.outputs(f"after the step at t={fmt_g(self.ctx.time_of(k))}", quiet=True)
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
