"""Fixed-step co-simulation: the slaves, the routing of values between them, the stepping loop.

The algorithm does not own what it steps: it works on objects with the small ``Slave``
interface below, so that it is tested against fake slaves without any FMU, and runs FMUs
through :class:`FmuSlave`, a thin layer over fmpy's low-level FMI 2.0 API.

Time is an integer step count: ``t_k = t0 + k * h``, never ``t += h``.

Algorithms
----------
``gauss-seidel`` (default): the slaves step one after the other in the given order, each on
the newest values: before its step a slave's inputs are set from the outputs of the slaves
already stepped to ``t_{k+1}`` and of the others at ``t_k``. With the order vehicle,
controller, dampers, the plant steps with the damper forces of ``t_k`` held over the step
(exactly the zero-order hold its stepping assumes), the controller samples the plant at
``t_{k+1}``, and the dampers produce the forces of ``t_{k+1}`` for the next step.

``jacobi``: every slave steps from ``t_k`` on the outputs of ``t_k``; outputs are read after
all steps and set as inputs before the next one (libcosim's fixed-step algorithm does the
same, so the numbers agree with it).

Per step each slave gets one ``set`` (all its connected inputs), one ``do_step`` and one
``get`` (all its connected and recorded outputs).

Two loops, one behaviour
------------------------
:func:`run_steps` runs blocks of :data:`BLOCK` steps, after each of which the observers get
the block's values. The loop itself is :class:`_PythonLoop` (the step functions below,
on any slaves) or, where the package was installed with its C extension and every slave
is an :class:`FmuSlave`, :class:`_CoreLoop`: the same loop in C (``cosim/_stepcore.c``),
which calls the FMUs' functions itself and so removes the ctypes call and the numpy
routing from every FMI call. Both do the same floating-point operations in the same order,
so they give the same numbers bit for bit (``tests/integration/test_master.py``).
"""
from __future__ import annotations

import collections
import ctypes
import logging
import shutil
import time as _time
from ctypes import c_double, c_int, c_uint
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, Sequence

import numpy as np

from cosim.fmi import (STATUS_NAMES, Callbacks, free_python_fmu,
                       instantiate_python_fmu)
from cosim.lifecycle import check_signals

log = logging.getLogger("cosim")

ALGORITHMS = ("gauss-seidel", "jacobi")


class CosimError(RuntimeError):
    """An FMU call failed; the message names the instance, the function, the time and the
    FMU's own log text."""

    def __init__(self, instance: str, function: str, status: int, time: float, log_text: str):
        self.instance, self.function, self.status, self.time = instance, function, status, time
        self.log_text = log_text
        name = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"
        text = f"{instance}: {function} failed with status {name} at t={time:.6g} s"
        super().__init__(f"{text}: {log_text}" if log_text else text)


class Slave(Protocol):
    """What the loop needs of a slave: its name, and set, step and get on fixed index lists."""

    name: str

    def set_inputs(self, values: np.ndarray) -> None: ...

    def do_step(self, time: float, step: float) -> None: ...

    def get_outputs(self) -> np.ndarray: ...


@dataclass
class Route:
    """Where one slave's inputs come from and where its outputs go, as indices into the
    flat value vector of the system. ``buffer`` receives the gathered inputs; an
    :class:`FmuSlave` lends its own ctypes input buffer, so the gather writes straight into
    the memory that ``fmi2SetReal`` reads."""

    slave: object
    inputs: np.ndarray  # indices of the values that feed the slave's inputs, in input order
    outputs: np.ndarray  # indices of the values its outputs write, in output order
    buffer: np.ndarray = None
    #: positions (within ``inputs``) extrapolated to the step's midpoint, see
    #: :func:`step_gauss_seidel`; None: none
    extrapolate: np.ndarray = None

    def __post_init__(self):
        self.inputs = np.asarray(self.inputs, dtype=np.intp)
        self.outputs = np.asarray(self.outputs, dtype=np.intp)
        if self.buffer is None:
            lend = getattr(self.slave, "input_buffer", None)
            self.buffer = lend() if lend is not None else np.empty(len(self.inputs))
        if self.extrapolate is not None and len(self.extrapolate) == 0:
            self.extrapolate = None
        if self.extrapolate is not None:
            self.extrapolate = np.asarray(self.extrapolate, dtype=np.intp)
        self._previous = None


def _set(r: Route, values: np.ndarray) -> None:
    np.take(values, r.inputs, out=r.buffer)
    r.slave.set_inputs(r.buffer)


def _set_extrapolated(r: Route, values: np.ndarray) -> None:
    """Inputs known only at t_k, extrapolated linearly to t_k + h/2."""
    np.take(values, r.inputs, out=r.buffer)
    current = r.buffer[r.extrapolate]
    if r._previous is not None:
        r.buffer[r.extrapolate] = 1.5 * current - 0.5 * r._previous
    r._previous = current
    r.slave.set_inputs(r.buffer)


def initialise(routes: Sequence[Route], values: np.ndarray, passes: int | None = None) -> None:
    """Propagate outputs to inputs in the given order until the chain has settled.

    Called in initialisation mode, before the first step, so that every input starts at
    its source's initial value (the system starts in static equilibrium, without a kick).
    """
    for _ in range(passes or len(routes) + 1):
        for r in routes:
            if len(r.inputs):
                _set(r, values)
            if len(r.outputs):
                values[r.outputs] = r.slave.get_outputs()


def step_gauss_seidel(routes: Sequence[Route], values: np.ndarray, time: float,
                      step: float) -> None:
    """One Gauss-Seidel step. An input whose source steps later in the sweep is only known
    at t_k; with ``Route.extrapolate`` naming it, it is extrapolated linearly to the
    midpoint, ``u(t_k + h/2) ~ 1.5 u_k - 0.5 u_{k-1}``, which makes its zero-order hold
    second-order accurate for a smooth signal (see :func:`lagging_inputs`)."""
    for r in routes:
        if r.extrapolate is not None:
            _set_extrapolated(r, values)
        elif len(r.inputs):
            _set(r, values)
        r.slave.do_step(time, step)
        if len(r.outputs):
            values[r.outputs] = r.slave.get_outputs()


def step_jacobi(routes: Sequence[Route], values: np.ndarray, time: float, step: float) -> None:
    for r in routes:
        if len(r.inputs):
            _set(r, values)
    for r in routes:
        r.slave.do_step(time, step)
    for r in routes:
        if len(r.outputs):
            values[r.outputs] = r.slave.get_outputs()


STEPPERS = {"gauss-seidel": step_gauss_seidel, "jacobi": step_jacobi}


def lagging_inputs(order: Sequence[str], input_sources: Sequence[Sequence]) -> list:
    """For each slave in Gauss-Seidel ``order``, the positions of its inputs whose source
    slave steps at the same place or later in the sweep (so the value it gets is from t_k,
    not t_{k+1}). ``input_sources[i][j]`` is the source slave name of input j of slave i,
    or None for a system input (a signal the master knows at every time: not lagging)."""
    position = {name: i for i, name in enumerate(order)}
    out = []
    for i, sources in enumerate(input_sources):
        out.append([j for j, src in enumerate(sources)
                    if src is not None and position.get(src, -1) >= i])
    return out


class SystemInputs:
    """The system's inputs (the road) as the loop needs them: ``slots``, the indices into
    the value vector they write, and ``rows(start, stop)``, their values at communication
    points ``start .. stop - 1`` as an array of shape ``(stop - start, len(slots))``."""

    def __init__(self, slots, rows):
        self.slots = np.asarray(slots, dtype=np.int64)
        self.rows = rows


#: Steps per block: the loop hands the observers the values of this many steps at a time.
BLOCK = 1000
CORES = ("auto", "c", "python")


def compiled_core():
    """The C loop (``_mrsc_stepcore``, built from ``cosim/_stepcore.c`` when the package is
    installed), or None where it was not built (no C compiler)."""
    try:
        import _mrsc_stepcore
    except ImportError:
        return None
    return _mrsc_stepcore


def check_core(core: str) -> None:
    """ValueError unless ``core`` is one of :data:`CORES` and, for "c", the C loop is
    installed."""
    if core not in CORES:
        raise ValueError(f"core must be one of {', '.join(CORES)} but was {core!r}")
    if core == "c" and compiled_core() is None:
        raise ValueError("core 'c': the compiled loop _mrsc_stepcore is not installed (pip "
                         "install . builds it; it needs a C compiler); core 'auto' or "
                         "'python' runs the same loop in Python")


def run_steps(routes: Sequence[Route], values: np.ndarray, n_steps: int, step: float,
              algorithm: str = "gauss-seidel", t0: float = 0.0,
              inputs: SystemInputs | None = None, observers=(), core: str = "auto",
              block: int = BLOCK) -> str:
    """Step the system ``n_steps`` times; returns the loop that ran, "c" or "python".

    ``inputs`` writes the system inputs (the road) of communication point k into
    ``values``: for k = 0 before the loop and for k + 1 after each step, so that the
    observers see every value at the same time ``t_{k+1}``. Each observer's
    ``observe(k, times, rows)`` receives a block of consecutive points from k on: their
    times and the value vector at each (one row per point, k = 1..n_steps).

    ``core``: "c" runs the loop in C (:func:`compiled_core`; every slave must offer
    ``fmi_functions()``, as :class:`FmuSlave` does), "python" in Python, "auto" in C where
    it can. Both do the same floating-point operations in the same order: the numbers
    are the same bit for bit. If a slave fails, the observers have seen every step
    completed before the failure, and its :class:`CosimError` is raised.
    """
    check_core(core)
    if algorithm not in STEPPERS:
        raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)} but was "
                         f"{algorithm!r}")
    native = compiled_core() if core != "python" else None
    fit = all(hasattr(r.slave, "fmi_functions") for r in routes)
    if core == "c" and not fit:
        raise ValueError("core 'c': every slave must offer fmi_functions(), as FmuSlave does")
    if inputs is not None and len(inputs.slots):
        values[inputs.slots] = inputs.rows(0, 1)[0]
    loop = _CoreLoop(native, routes, values, algorithm, step, t0) if native and fit \
        else _PythonLoop(routes, values, algorithm, step, t0)
    try:
        for k in range(0, n_steps, block):
            m = min(block, n_steps - k)
            rows = inputs.rows(k + 1, k + 1 + m) if inputs is not None and len(inputs.slots) \
                else None
            rec = np.empty((m, len(values)))
            done, failure = loop.run(k, m, inputs.slots if rows is not None else None, rows, rec)
            if done:
                times = t0 + np.arange(k + 1, k + 1 + done) * step
                for obs in observers:
                    obs.observe(k + 1, times, rec[:done])
            if failure is not None:
                failure.loop = loop.name
                raise failure
            if k + m < n_steps:  # a signal stops the run here, between blocks (lifecycle)
                check_signals(f"at t={t0 + (k + m) * step:.6g} s", t0 + (k + m) * step)
    finally:
        loop.close()
    return loop.name


class _PythonLoop:
    name = "python"

    def __init__(self, routes, values, algorithm, step, t0):
        self.routes, self.values, self.step, self.t0 = routes, values, step, t0
        self.stepper = STEPPERS[algorithm]

    def run(self, k0, n, slots, rows, rec):
        """Steps k0 .. k0+n-1; returns (steps done, the CosimError that stopped it or None)."""
        routes, values, step, t0, stepper = self.routes, self.values, self.step, self.t0, \
            self.stepper
        for j in range(n):
            try:
                stepper(routes, values, t0 + (k0 + j) * step, step)
            except CosimError as exc:
                return j, exc
            if rows is not None:
                values[slots] = rows[j]
            rec[j] = values
        return n, None

    def close(self):
        pass


class _CoreLoop:
    """The same loop in C: the routes flattened into the arrays ``_mrsc_stepcore.run``
    reads (see ``cosim/_stepcore.c``); the extrapolation history is handed back to the
    routes at the end, as the Python loop would have left it."""

    name = "c"
    #: positions in a route's row of ``meta``, as the enum in cosim/_stepcore.c
    N_EXT, HAVE_PREV = 4, 6

    def __init__(self, native, routes, values, algorithm, step, t0):
        self.native, self.routes, self.values = native, routes, values
        self.algorithm, self.step, self.t0 = (0 if algorithm == "gauss-seidel" else 1), step, t0
        meta, ptrs = [], []
        in_idx, in_vr, out_idx, out_vr, ext_pos, prev = [], [], [], [], [], []
        self.functions = [r.slave.fmi_functions() for r in routes]
        for r, f in zip(routes, self.functions):
            ext = [] if (r.extrapolate is None or self.algorithm == 1) else list(r.extrapolate)
            meta.append([len(r.inputs), len(in_idx), len(r.outputs), len(out_idx), len(ext),
                         len(ext_pos), int(r._previous is not None), int(f["release_gil"])])
            ptrs.append([f["set"], f["step"], f["get"], f["component"]])
            if len(f["input_vrs"]) != len(r.inputs) or len(f["output_vrs"]) != len(r.outputs):
                raise ValueError(f"{r.slave.name}: the route has {len(r.inputs)} inputs and "
                                 f"{len(r.outputs)} outputs but the slave is connected with "
                                 f"{len(f['input_vrs'])} and {len(f['output_vrs'])}")
            in_idx += list(r.inputs)
            in_vr += list(f["input_vrs"])
            out_idx += list(r.outputs)
            out_vr += list(f["output_vrs"])
            ext_pos += ext
            prev += list(r._previous) if r._previous is not None else [0.0] * len(ext)
        self.meta = np.array(meta, dtype=np.int64).reshape(len(routes), 8)
        self.ptrs = np.array(ptrs, dtype=np.uint64).reshape(len(routes), 4)
        self.in_idx = np.array(in_idx, dtype=np.int64)
        self.in_vr = np.array(in_vr, dtype=np.uint32)
        self.out_idx = np.array(out_idx, dtype=np.int64)
        self.out_vr = np.array(out_vr, dtype=np.uint32)
        self.ext_pos = np.array(ext_pos, dtype=np.int64)
        self.prev = np.array(prev, dtype=np.float64)
        self.in_work = np.zeros(max([len(r.inputs) for r in routes], default=0) + 1)
        self.out_work = np.zeros(max([len(r.outputs) for r in routes], default=0) + 1)
        self.fmi_ns = np.zeros(len(routes), dtype=np.int64)
        self.timed = any(f["timed"] for f in self.functions)
        self.no_slots = np.zeros(0, dtype=np.int64)

    def run(self, k0, n, slots, rows, rec):
        if rows is None:
            slots, rows = self.no_slots, np.zeros((n, 0))
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        slots = np.ascontiguousarray(slots, dtype=np.int64)
        done, status, route, function = self.native.run(
            self.ptrs, self.meta, self.in_idx, self.in_vr, self.out_idx, self.out_vr,
            self.ext_pos, self.prev, self.in_work, self.out_work, self.values,
            self.algorithm, self.t0, self.step, k0, n, slots, rows, rec, self.fmi_ns,
            self.timed)
        if route < 0:
            return done, None
        slave = self.routes[route].slave
        time = self.t0 + (k0 + done) * self.step
        try:
            slave.failed(status, ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")[function], time)
        except CosimError as exc:
            return done, exc
        return done, None  # pragma: no cover - failed() always raises

    def close(self):
        for r, f, ns in zip(self.routes, self.functions, self.fmi_ns):
            f["add_fmi_time"](ns * 1e-9)
        offset = 0
        for r, m in zip(self.routes, self.meta):
            n_ext = int(m[self.N_EXT])
            if n_ext and m[self.HAVE_PREV]:
                r._previous = self.prev[offset:offset + n_ext].copy()
            offset += n_ext


class FmuSlave:
    """One FMI 2.0 co-simulation instance, driven through fmpy's low-level API.

    Value references are resolved by name once; the value buffers are allocated once
    (:meth:`connect`), and every FMI status passes :meth:`_check`, the one choke point
    that turns a failure into a :class:`CosimError`.
    """

    def __init__(self, name: str, fmu_path: Path, work_dir: Path, model_description=None,
                 timed: bool = False, unzip_dir: Path | None = None):
        """``unzip_dir``: the FMU already extracted there (instances of one FMU share it,
        and the one loaded binary); it is the caller's to remove. Otherwise the FMU is
        extracted into ``work_dir / name``, removed by :meth:`close`."""
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        from cosim.archive import extract

        self.name = name
        self.path = Path(fmu_path)
        self.md = model_description or read_model_description(str(self.path))
        if self.md.coSimulation is None:
            raise ValueError(f"{name}: {self.path} is not a co-simulation FMU")
        self.variables = {v.name: v for v in self.md.modelVariables}
        self._own_unzip = unzip_dir is None
        self.unzip = extract(self.path, Path(work_dir) / name, f"{name}: {self.path}",
                             kind="FMU") if unzip_dir is None else Path(unzip_dir)
        self.log_tail = collections.deque(maxlen=20)
        self.time = 0.0
        self._fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self.unzip),
                              modelIdentifier=self.md.coSimulation.modelIdentifier,
                              instanceName=name)
        self._callbacks = Callbacks(self._log)
        self._state = "loaded"
        #: a Python FMU (pythonfmu) takes the GIL in every call: the per-step calls keep
        #: it held (ctypes.PyDLL) rather than release it (ctypes.CDLL) only to have it
        #: taken back; any other FMU is called with the GIL released, as fmpy does
        self.python_fmu = (self.md.generationTool or "").startswith("PythonFMU")
        self._dll = self._fmu.dll

        def instantiate():
            self._fmu.instantiate(callbacks=self._callbacks.struct, loggingOn=True)
        if self.python_fmu:  # counted: see cosim.fmi on pythonfmu at process exit
            instantiate_python_fmu(self._dll, instantiate)
        else:
            instantiate()
        self._state = "instantiated"
        self._c = self._fmu.component
        self._in_vr = self._out_vr = None
        #: seconds spent inside fmi2SetReal, fmi2DoStep and fmi2GetReal (timed=True only)
        self.fmi_time = 0.0
        self.timed = timed
        calls = self._dll
        if self.python_fmu:
            calls = ctypes.PyDLL(self._dll._name, handle=self._dll._handle)
            for name in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal"):
                theirs, ours = getattr(self._dll, name), getattr(calls, name)
                ours.argtypes, ours.restype = theirs.argtypes, theirs.restype
        self._fn_set, self._fn_step, self._fn_get = (
            self._timed(f) if timed else f
            for f in (calls.fmi2SetReal, calls.fmi2DoStep, calls.fmi2GetReal))

    def _timed(self, function):
        clock = _time.perf_counter

        def call(*args):
            start = clock()
            status = function(*args)
            self.fmi_time += clock() - start
            return status
        return call

    # --- logging and the one status check -----------------------------------------
    def _log(self, _instance, status, category, message):
        self.log_tail.append((status, message))
        if status >= 1:
            log.log(logging.WARNING if status == 1 else logging.ERROR,
                    "%s [%s]: %s", self.name, category, message)

    def failed(self, status: int, function: str, time: float) -> None:
        """Raise the :class:`CosimError` of a per-step call that returned ``status`` at
        ``time`` (the C loop reports failures this way)."""
        self.time = time
        self._check(status, function)

    def _check(self, status: int, function: str) -> None:
        if status > 1:
            if status >= 4:
                self._state = "fatal"
            text = " | ".join(m for s, m in self.log_tail if s >= 2) or \
                " | ".join(m for _, m in self.log_tail)
            raise CosimError(self.name, function, status, self.time, text)

    # --- set-up -------------------------------------------------------------------
    def value_reference(self, variable: str) -> int:
        try:
            return self.variables[variable].valueReference
        except KeyError:
            raise ValueError(f"{self.name}: unknown variable {variable!r}") from None

    def set_start_values(self, values: dict) -> None:
        """Set parameters or inputs by name, with the call their type needs."""
        for name, value in values.items():
            var = self.variables.get(name)
            if var is None:
                raise ValueError(f"{self.name}: unknown variable {name!r}")
            vr = (c_uint * 1)(var.valueReference)
            if var.type == "Real":
                self._check(self._dll.fmi2SetReal(self._c, vr, 1, (c_double * 1)(float(value))),
                            f"fmi2SetReal({name})")
            elif var.type in ("Integer", "Enumeration"):
                self._check(self._dll.fmi2SetInteger(self._c, vr, 1, (c_int * 1)(int(value))),
                            f"fmi2SetInteger({name})")
            elif var.type == "Boolean":
                self._check(self._dll.fmi2SetBoolean(self._c, vr, 1, (c_int * 1)(bool(value))),
                            f"fmi2SetBoolean({name})")
            else:
                raise ValueError(f"{self.name}.{name}: type {var.type} cannot be set here")

    def connect(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """Fix the inputs set and the outputs got at every step, and allocate their buffers."""
        def buffers(names):
            n = len(names)
            vr = (c_uint * n)(*[self.value_reference(v) for v in names])
            data = (c_double * n)()
            return vr, data, (np.ctypeslib.as_array(data) if n else np.zeros(0))
        self._in_vr, self._in_buf, self._in_np = buffers(inputs)
        self._out_vr, self._out_buf, self._out_np = buffers(outputs)
        self._n_in, self._n_out = len(inputs), len(outputs)

    def setup(self, start_time: float) -> None:
        self.time = start_time
        self._check(self._dll.fmi2SetupExperiment(self._c, 0, 0.0, start_time, 0, 0.0),
                    "fmi2SetupExperiment")

    def enter_initialization_mode(self) -> None:
        self._check(self._dll.fmi2EnterInitializationMode(self._c), "fmi2EnterInitializationMode")
        self._state = "initialising"

    def exit_initialization_mode(self) -> None:
        self._check(self._dll.fmi2ExitInitializationMode(self._c), "fmi2ExitInitializationMode")
        self._state = "stepping"

    # --- the per-step calls ---------------------------------------------------------
    def fmi_functions(self) -> dict:
        """What the C loop needs to make the per-step calls itself: the addresses of
        fmi2SetReal, fmi2DoStep and fmi2GetReal and of the instance, the value references
        of :meth:`connect`, whether to release the GIL around the calls, and where to add
        the time spent in them."""
        def address(f):
            return ctypes.cast(f, ctypes.c_void_p).value
        dll = self._dll

        def add_fmi_time(seconds):
            self.fmi_time += seconds
        return {"set": address(dll.fmi2SetReal), "step": address(dll.fmi2DoStep),
                "get": address(dll.fmi2GetReal), "component": self._c,
                "input_vrs": list(self._in_vr) if self._n_in else [],
                "output_vrs": list(self._out_vr) if self._n_out else [],
                "release_gil": not self.python_fmu, "timed": self.timed,
                "add_fmi_time": add_fmi_time}

    def input_buffer(self) -> np.ndarray:
        """The numpy view of the ctypes buffer that :meth:`set_inputs` sends."""
        return self._in_np

    def set_inputs(self, values: np.ndarray) -> None:
        if values is not self._in_np:
            self._in_np[:] = values
        status = self._fn_set(self._c, self._in_vr, self._n_in, self._in_buf)
        if status > 1:
            self._check(status, "fmi2SetReal")

    def do_step(self, time: float, step: float) -> None:
        self.time = time
        status = self._fn_step(self._c, time, step, 1)
        if status > 1:
            self._check(status, "fmi2DoStep")

    def get_outputs(self) -> np.ndarray:
        status = self._fn_get(self._c, self._out_vr, self._n_out, self._out_buf)
        if status > 1:
            self._check(status, "fmi2GetReal")
        return self._out_np

    # --- the end ---------------------------------------------------------------------
    def close(self) -> None:
        """Terminate (unless the instance failed fatally), free, remove the extracted folder."""
        try:
            if self._state in ("initialising", "stepping"):
                try:
                    self._dll.fmi2Terminate(self._c)
                except Exception:  # pragma: no cover - the free below must still happen
                    log.exception("%s: fmi2Terminate raised", self.name)
            if self._state != "loaded":
                if self.python_fmu:  # and its PyState, before the library is closed
                    free_python_fmu(self._dll, lambda: self._dll.fmi2FreeInstance(self._c))
                else:
                    self._dll.fmi2FreeInstance(self._c)
            self._state = "freed"
            self._fmu.freeLibrary()
        finally:
            self._callbacks.close()
            if self._own_unzip:
                shutil.rmtree(self.unzip, ignore_errors=True)
