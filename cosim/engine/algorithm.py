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
is an :class:`FmuSlave`, :class:`_CoreLoop`: the same loop in C (``cosim/engine/_stepcore.c``),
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

from cosim.errors import CosimError, Terminated, UsageError
from cosim.engine.fmi import (Callbacks, free_python_fmu, instantiate as fmi_instantiate,
                              instantiate_python_fmu)
from cosim.engine.lifecycle import check_signals

log = logging.getLogger("cosim")

ALGORITHMS = ("gauss-seidel", "jacobi")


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
    #: the affine map ``a * x + b`` of each input's connection (unit conversion, SSP
    #: LinearTransformation), applied after the gather; None: every map is the identity
    factor: np.ndarray = None
    offset: np.ndarray = None
    #: String inputs and outputs: indices into ``strings``, the system's String values
    #: (bytes), which the value vector cannot hold
    str_inputs: Sequence[int] = ()
    str_outputs: Sequence[int] = ()
    strings: list = None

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
        if self.factor is not None:
            self.factor = np.asarray(self.factor, dtype=np.float64)
            self.offset = np.asarray(self.offset, dtype=np.float64)
        self.str_inputs, self.str_outputs = list(self.str_inputs), list(self.str_outputs)
        self.n_real_in = getattr(self.slave, "n_real_inputs", len(self.inputs))
        # fixed for the run: decided once here, not at every step of the loop
        self.has_inputs = bool(len(self.inputs) or self.str_inputs)
        self.has_outputs = bool(len(self.outputs) or self.str_outputs)
        self._previous = None


def _gather(r: Route, values: np.ndarray) -> None:
    """The route's inputs from ``values`` into its buffer, through the connections' maps
    (the same operations as ``set_inputs`` in cosim/engine/_stepcore.c: ``x * a + b``)."""
    np.take(values, r.inputs, out=r.buffer)
    if r.factor is not None:
        real = r.buffer[:r.n_real_in]
        np.multiply(real, r.factor[:r.n_real_in], out=real)
        np.add(real, r.offset[:r.n_real_in], out=real)


def _set_strings(r: Route) -> None:
    if r.str_inputs:
        r.slave.set_strings([r.strings[i] for i in r.str_inputs])


def _set(r: Route, values: np.ndarray) -> None:
    _gather(r, values)
    if len(r.inputs):
        r.slave.set_inputs(r.buffer)
    _set_strings(r)


def _set_extrapolated(r: Route, values: np.ndarray) -> None:
    """Inputs known only at t_k, extrapolated linearly to t_k + h/2."""
    _gather(r, values)
    current = r.buffer[r.extrapolate]
    if r._previous is not None:
        r.buffer[r.extrapolate] = 1.5 * current - 0.5 * r._previous
    r._previous = current
    r.slave.set_inputs(r.buffer)
    _set_strings(r)


def _get(r: Route, values: np.ndarray) -> None:
    if len(r.outputs):
        values[r.outputs] = r.slave.get_outputs()
    if r.str_outputs:
        for i, text in zip(r.str_outputs, r.slave.get_strings()):
            r.strings[i] = text


def read_outputs(routes: Sequence[Route], values: np.ndarray) -> None:
    """Every route's outputs into ``values`` (its Strings into its list of strings)."""
    for r in routes:
        if r.has_outputs:
            _get(r, values)


def initialise(routes: Sequence[Route], values: np.ndarray, passes: int | None = None) -> None:
    """Propagate outputs to inputs in the given order until the chain has settled.

    Called in initialisation mode, before the first step, so that every input starts at
    its source's initial value (the system starts in static equilibrium, without a kick).
    """
    for _ in range(passes or len(routes) + 1):
        for r in routes:
            if r.has_inputs:
                _set(r, values)
            if r.has_outputs:
                _get(r, values)


def step_gauss_seidel(routes: Sequence[Route], values: np.ndarray, time: float,
                      step: float) -> None:
    """One Gauss-Seidel step. An input whose source steps later in the sweep is only known
    at t_k; with ``Route.extrapolate`` naming it, it is extrapolated linearly to the
    midpoint, ``u(t_k + h/2) ~ 1.5 u_k - 0.5 u_{k-1}``, which makes its zero-order hold
    second-order accurate for a smooth signal (see :func:`lagging_inputs`)."""
    for r in routes:
        if r.extrapolate is not None:
            _set_extrapolated(r, values)
        elif r.has_inputs:
            _set(r, values)
        r.slave.do_step(time, step)
        if r.has_outputs:
            _get(r, values)


def step_jacobi(routes: Sequence[Route], values: np.ndarray, time: float, step: float) -> None:
    for r in routes:
        if r.has_inputs:
            _set(r, values)
    for r in routes:
        r.slave.do_step(time, step)
    for r in routes:
        if r.has_outputs:
            _get(r, values)


STEPPERS = {"gauss-seidel": step_gauss_seidel, "jacobi": step_jacobi}


def lagging_inputs(order: Sequence[str], input_sources: Sequence[Sequence],
                   held: Sequence[Sequence[bool]] | None = None) -> list:
    """For each slave in Gauss-Seidel ``order``, the positions of its inputs whose source
    slave steps at the same place or later in the sweep (so the value it gets is from t_k,
    not t_{k+1}). ``input_sources[i][j]`` is the source slave name of input j of slave i,
    or None for a system input (a signal the master knows at every time: not lagging).
    ``held[i][j]`` true: a value that is held, never extrapolated (a discrete signal,
    `cosim.engine.connections.held`), so not lagging either."""
    position = {name: i for i, name in enumerate(order)}
    out = []
    for i, sources in enumerate(input_sources):
        keep = held[i] if held is not None else [False] * len(sources)
        out.append([j for j, src in enumerate(sources)
                    if src is not None and not keep[j] and position.get(src, -1) >= i])
    return out


class SystemInputs:
    """The system's inputs (the road) as the loop needs them: ``slots``, the indices into
    the value vector they write, and ``rows(start, stop)``, their values at communication
    points ``start .. stop - 1`` as an array of shape ``(stop - start, len(slots))``."""

    def __init__(self, slots, rows):
        self.slots = np.asarray(slots, dtype=np.int64)
        self.rows = rows


#: The groups of FMI 2.0 types a slave sets and gets with one call each, in
#: `cosim.engine.connections.TYPE_RANK` order (an Enumeration is set as an Integer)
_GROUPS = (("Real", ("Real",)), ("Integer", ("Integer", "Enumeration")),
           ("Boolean", ("Boolean",)), ("String", ("String",)))
#: fmi2StatusKind: fmi2LastSuccessfulTime, fmi2Terminated
_FMI2_LAST_SUCCESSFUL_TIME, _FMI2_TERMINATED = 2, 3

#: Steps per block: the loop hands the observers the values of this many steps at a time.
BLOCK = 1000
CORES = ("auto", "c", "python")


def compiled_core():
    """The C loop (``cosim.engine._stepcore``, built from ``cosim/engine/_stepcore.c`` when
    the package is installed), or None where it was not built (no C compiler)."""
    try:
        from cosim.engine import _stepcore
    except ImportError:
        return None
    return _stepcore


def check_core(core: str) -> None:
    """ValueError unless ``core`` is one of :data:`CORES` and, for "c", the C loop is
    installed."""
    if core not in CORES:
        raise UsageError(f"core must be one of {', '.join(CORES)} but was {core!r}")
    if core == "c" and compiled_core() is None:
        raise UsageError("core 'c': the compiled loop cosim.engine._stepcore is not installed (pip "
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
        raise UsageError(f"algorithm must be one of {', '.join(ALGORITHMS)} but was "
                         f"{algorithm!r}")
    native = compiled_core() if core != "python" else None
    fit = all(hasattr(r.slave, "fmi_functions") for r in routes)
    if core == "c" and not fit:
        raise UsageError("core 'c': every slave must offer fmi_functions(), as FmuSlave does")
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
            except (CosimError, Terminated) as exc:
                return j, exc
            if rows is not None:
                values[slots] = rows[j]
            rec[j] = values
        return n, None

    def close(self):
        pass


class _CoreLoop:
    """The same loop in C: the routes flattened into the arrays ``cosim.engine._stepcore.run``
    reads (see ``cosim/engine/_stepcore.c``); the extrapolation history is handed back to the
    routes at the end, as the Python loop would have left it."""

    name = "c"
    #: positions in a route's row of ``meta``, as the enum in cosim/engine/_stepcore.c
    N_EXT, HAVE_PREV, WIDTH = 4, 6, 17
    #: the functions of the failure codes FN_* in cosim/engine/_stepcore.c
    FUNCTIONS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2SetInteger",
                 "fmi2GetInteger", "fmi2SetBoolean", "fmi2GetBoolean", "fmi2SetString",
                 "fmi2GetString")

    def __init__(self, native, routes, values, algorithm, step, t0):
        self.native, self.routes, self.values = native, routes, values
        self.algorithm, self.step, self.t0 = (0 if algorithm == "gauss-seidel" else 1), step, t0
        meta, ptrs = [], []
        in_idx, in_vr, out_idx, out_vr, ext_pos, prev = [], [], [], [], [], []
        factor, offset, str_idx, str_vr = [], [], [], []
        self.functions = [r.slave.fmi_functions() for r in routes]
        self.strings = next((r.strings for r in routes if r.strings is not None), [])
        for r, f in zip(routes, self.functions):
            ext = [] if (r.extrapolate is None or self.algorithm == 1) else list(r.extrapolate)
            n_si, n_so = len(r.str_inputs), len(r.str_outputs)
            meta.append([len(r.inputs), len(in_idx), len(r.outputs), len(out_idx), len(ext),
                         len(ext_pos), int(r._previous is not None), int(f["release_gil"]),
                         f["n_inputs_of"]["Integer"], f["n_inputs_of"]["Boolean"],
                         f["n_outputs_of"]["Integer"], f["n_outputs_of"]["Boolean"],
                         n_si, len(str_idx), n_so, len(str_idx) + n_si,
                         int(r.factor is not None)])
            ptrs.append([f["set"], f["step"], f["get"], f["component"], f["set_integer"],
                         f["get_integer"], f["set_boolean"], f["get_boolean"],
                         f["set_string"], f["get_string"]])
            if len(f["input_vrs"]) != len(r.inputs) or len(f["output_vrs"]) != len(r.outputs) \
                    or len(f["string_input_vrs"]) != n_si \
                    or len(f["string_output_vrs"]) != n_so:
                raise ValueError(f"{r.slave.name}: the route has {len(r.inputs)} inputs and "
                                 f"{len(r.outputs)} outputs but the slave is connected with "
                                 f"{len(f['input_vrs'])} and {len(f['output_vrs'])}")
            in_idx += list(r.inputs)
            in_vr += list(f["input_vrs"])
            out_idx += list(r.outputs)
            out_vr += list(f["output_vrs"])
            ext_pos += ext
            prev += list(r._previous) if r._previous is not None else [0.0] * len(ext)
            factor += list(r.factor) if r.factor is not None else [1.0] * len(r.inputs)
            offset += list(r.offset) if r.offset is not None else [0.0] * len(r.inputs)
            str_idx += r.str_inputs + r.str_outputs
            str_vr += list(f["string_input_vrs"]) + list(f["string_output_vrs"])
        self.meta = np.array(meta, dtype=np.int64).reshape(len(routes), self.WIDTH)
        self.ptrs = np.array(ptrs, dtype=np.uint64).reshape(len(routes), 10)
        self.in_factor = np.array(factor, dtype=np.float64)
        self.in_offset = np.array(offset, dtype=np.float64)
        self.str_idx = np.array(str_idx, dtype=np.int64)
        self.str_vr = np.array(str_vr, dtype=np.uint32)
        self.int_work = np.zeros(max([len(r.inputs) + len(r.outputs) for r in routes],
                                     default=0) + 1, dtype=np.int32)
        self.str_work = np.zeros(max([len(r.str_inputs) + len(r.str_outputs) for r in routes],
                                     default=0) + 1, dtype=np.uint64)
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
            self.timed, self.in_factor, self.in_offset, self.int_work, self.str_idx,
            self.str_vr, self.str_work, self.strings)
        if route < 0:
            return done, None
        slave = self.routes[route].slave
        time = self.t0 + (k0 + done) * self.step
        try:
            slave.failed(status, self.FUNCTIONS[function], time)
        except (CosimError, Terminated) as exc:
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

        from cosim.engine.archive import extract

        self.name = name
        self.path = Path(fmu_path)
        self.md = model_description or read_model_description(str(self.path))
        if self.md.coSimulation is None:
            raise UsageError(f"{name}: {self.path} is not a co-simulation FMU")
        self.variables = {v.name: v for v in self.md.modelVariables}
        self._own_unzip = unzip_dir is None
        self.unzip = extract(self.path, Path(work_dir) / name, f"{name}: {self.path}",
                             kind="FMU") if unzip_dir is None else Path(unzip_dir)
        self.log_tail = collections.deque(maxlen=20)
        #: messages the FMU logged with status fmi2Error or worse
        self.errors_logged = 0
        self.time = 0.0
        try:
            self._fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self.unzip),
                                  modelIdentifier=self.md.coSimulation.modelIdentifier,
                                  instanceName=name)
        except Exception as exc:  # fmpy: "Failed to load shared library ...", OSError
            if self._own_unzip:
                shutil.rmtree(self.unzip, ignore_errors=True)
            text = str(exc).replace(str(self.unzip), "<the FMU>")
            raise UsageError(f"{name}: the binary of {self.path} cannot be loaded on this "
                             f"platform ({type(exc).__name__}: {text}); rebuild the FMU for "
                             "this platform, or use another FMU") from None
        self._callbacks = Callbacks(self._log)
        self._state = "loaded"
        #: a Python FMU (pythonfmu) takes the GIL in every call: the per-step calls keep
        #: it held (ctypes.PyDLL) rather than release it (ctypes.CDLL) only to have it
        #: taken back; any other FMU is called with the GIL released, as fmpy does
        self.python_fmu = (self.md.generationTool or "").startswith("PythonFMU")
        self._dll = self._fmu.dll

        def instantiate():
            fmi_instantiate(self._fmu, self._callbacks.struct, self.python_fmu)
        try:
            if self.python_fmu:  # counted: see cosim.engine.fmi on pythonfmu at process exit
                instantiate_python_fmu(self._dll, instantiate)
            else:
                instantiate()
        except RuntimeError as exc:  # no instance: the FMU's own words, if it logged any
            self._callbacks.close()
            self._fmu.freeLibrary()
            if self._own_unzip:
                shutil.rmtree(self.unzip, ignore_errors=True)
            said = " | ".join(m for _, m in self.log_tail)
            raise CosimError(name, "fmi2Instantiate", 3, self.time, said or str(exc)) from None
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
        self._typed = False
        self.n_real_inputs = 0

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
        if status >= 3:
            self.errors_logged += 1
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
            # an FMU that ends the simulation: a discarded step, fmi2Terminated true and no
            # error logged (pythonfmu reports fmi2Terminated true after any step its slave
            # refuses, and a refusal logs its reason as an error: that is a failure)
            if status == 2 and function == "fmi2DoStep" and not self.errors_logged \
                    and self._terminated():
                raise Terminated(self.name, self.time, self._last_successful_time())
            if status >= 4:
                self._state = "fatal"
            text = " | ".join(m for s, m in self.log_tail if s >= 2) or \
                " | ".join(m for _, m in self.log_tail)
            raise CosimError(self.name, function, status, self.time, text)

    def _terminated(self) -> bool:
        """fmi2GetBooleanStatus(fmi2Terminated), after a discarded step (False if the FMU
        cannot tell)."""
        flag = c_int(0)
        try:
            status = self._dll.fmi2GetBooleanStatus(self._c, _FMI2_TERMINATED,
                                                    ctypes.byref(flag))
        except Exception:  # pragma: no cover - a library without the function
            return False
        return status <= 1 and bool(flag.value)

    def _last_successful_time(self) -> float | None:
        value = c_double(0.0)
        try:
            status = self._dll.fmi2GetRealStatus(self._c, _FMI2_LAST_SUCCESSFUL_TIME,
                                                 ctypes.byref(value))
        except Exception:  # pragma: no cover
            return None
        return value.value if status <= 1 else None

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
            elif var.type == "String":
                text = (ctypes.c_char_p * 1)(str(value).encode("utf-8"))
                self._check(self._dll.fmi2SetString(self._c, vr, 1, text),
                            f"fmi2SetString({name})")
            else:
                raise ValueError(f"{self.name}.{name}: type {var.type} cannot be set here")

    def connect(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """Fix the inputs set and the outputs got at every step, and allocate their buffers.

        ``inputs`` and ``outputs`` come in the order of `cosim.engine.connections.TYPE_RANK`:
        the Reals, the Integers and Enumerations, the Booleans, the Strings. All but the
        Strings travel in the value vector as doubles (:meth:`set_inputs`,
        :meth:`get_outputs`); the Strings as bytes (:meth:`set_strings`,
        :meth:`get_strings`)."""
        from cosim.engine.connections import TYPE_RANK
        for names in (inputs, outputs):
            ranks = [TYPE_RANK[self.variables[n].type] for n in names]
            if ranks != sorted(ranks):
                raise ValueError(f"{self.name}: connect() takes the variables sorted by type "
                                 f"(Real, Integer, Boolean, String), not {list(names)}")

        def of(names, *types):
            return [n for n in names if self.variables[n].type in types]

        def vrs(names):
            return (c_uint * len(names))(*[self.value_reference(v) for v in names])

        def buffers(names):
            n = len(names)
            data = (c_double * n)()
            return vrs(names), data, (np.ctypeslib.as_array(data) if n else np.zeros(0))

        def ints(n):
            data = (c_int * n)()
            return data, (np.ctypeslib.as_array(data) if n else np.zeros(0, dtype=np.intc))

        numeric_in = [n for n in inputs if self.variables[n].type != "String"]
        numeric_out = [n for n in outputs if self.variables[n].type != "String"]
        self._in_vr, self._in_buf, self._in_np = buffers(numeric_in)
        self._out_vr, self._out_buf, self._out_np = buffers(numeric_out)
        self._n_in, self._n_out = len(numeric_in), len(numeric_out)
        self.n_inputs_of = {t: len(of(inputs, *ts)) for t, ts in _GROUPS}
        self.n_outputs_of = {t: len(of(outputs, *ts)) for t, ts in _GROUPS}
        self.n_real_inputs = self.n_inputs_of["Real"]
        self._typed = any(self.n_inputs_of[t] or self.n_outputs_of[t]
                          for t in ("Integer", "Boolean", "String"))
        # per type: value references (views into the ones above) and integer buffers
        self._groups_in, self._groups_out = self._groups(numeric_in, ints), \
            self._groups(numeric_out, ints)
        self._str_in_vr, self._str_out_vr = vrs(of(inputs, "String")), \
            vrs(of(outputs, "String"))
        self._str_in_buf = (ctypes.c_char_p * len(self._str_in_vr))()
        self._str_out_buf = (ctypes.c_char_p * len(self._str_out_vr))()

    def _groups(self, names, ints):
        """``[(type, start, stop, value references, c_int buffer, its numpy view)]`` for the
        Integer and Boolean parts of ``names`` (the Reals are the head of the buffer)."""
        out, start = [], 0
        for type_, types in _GROUPS:
            n = sum(1 for v in names if self.variables[v].type in types)
            if type_ != "Real" and n:
                vr = (c_uint * n)(*[self.value_reference(v) for v in names[start:start + n]])
                out.append((type_, start, start + n, vr) + ints(n))
            start += n
        return out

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
                "set_integer": address(dll.fmi2SetInteger),
                "get_integer": address(dll.fmi2GetInteger),
                "set_boolean": address(dll.fmi2SetBoolean),
                "get_boolean": address(dll.fmi2GetBoolean),
                "set_string": address(dll.fmi2SetString),
                "get_string": address(dll.fmi2GetString),
                "input_vrs": list(self._in_vr) if self._n_in else [],
                "output_vrs": list(self._out_vr) if self._n_out else [],
                "n_inputs_of": self.n_inputs_of, "n_outputs_of": self.n_outputs_of,
                "string_input_vrs": list(self._str_in_vr),
                "string_output_vrs": list(self._str_out_vr),
                "release_gil": not self.python_fmu, "timed": self.timed,
                "add_fmi_time": add_fmi_time}

    def input_buffer(self) -> np.ndarray:
        """The numpy view of the ctypes buffer that :meth:`set_inputs` sends."""
        return self._in_np

    def set_inputs(self, values: np.ndarray) -> None:
        if values is not self._in_np:
            self._in_np[:] = values
        if not self._typed:
            status = self._fn_set(self._c, self._in_vr, self._n_in, self._in_buf)
            if status > 1:
                self._check(status, "fmi2SetReal")
            return
        if self.n_real_inputs:
            status = self._fn_set(self._c, self._in_vr, self.n_real_inputs, self._in_buf)
            if status > 1:
                self._check(status, "fmi2SetReal")
        dll = self._dll
        for type_, start, stop, vr, buf, view in self._groups_in:
            if type_ == "Integer":  # as nearbyint() in cosim/engine/_stepcore.c
                np.rint(self._in_np[start:stop], out=view, casting="unsafe")
                status, function = dll.fmi2SetInteger(self._c, vr, stop - start, buf), \
                    "fmi2SetInteger"
            else:
                view[:] = self._in_np[start:stop] != 0.0
                status, function = dll.fmi2SetBoolean(self._c, vr, stop - start, buf), \
                    "fmi2SetBoolean"
            if status > 1:
                self._check(status, function)

    def set_strings(self, values: Sequence[bytes]) -> None:
        """fmi2SetString of the String inputs of :meth:`connect`, as UTF-8 bytes."""
        for j, text in enumerate(values):
            self._str_in_buf[j] = text
        status = self._dll.fmi2SetString(self._c, self._str_in_vr, len(values),
                                         self._str_in_buf)
        if status > 1:
            self._check(status, "fmi2SetString")

    def get_strings(self) -> list:
        """fmi2GetString of the String outputs of :meth:`connect`, copied as bytes (the
        FMU's buffers are valid only until its next call)."""
        n = len(self._str_out_vr)
        status = self._dll.fmi2GetString(self._c, self._str_out_vr, n, self._str_out_buf)
        if status > 1:
            self._check(status, "fmi2GetString")
        return [self._str_out_buf[j] or b"" for j in range(n)]

    def do_step(self, time: float, step: float) -> None:
        self.time = time
        status = self._fn_step(self._c, time, step, 1)
        if status > 1:
            self._check(status, "fmi2DoStep")

    def get_outputs(self) -> np.ndarray:
        if not self._typed:
            status = self._fn_get(self._c, self._out_vr, self._n_out, self._out_buf)
            if status > 1:
                self._check(status, "fmi2GetReal")
            return self._out_np
        n_real = self.n_outputs_of["Real"]
        if n_real:
            status = self._fn_get(self._c, self._out_vr, n_real, self._out_buf)
            if status > 1:
                self._check(status, "fmi2GetReal")
        dll = self._dll
        for type_, start, stop, vr, buf, view in self._groups_out:
            get, function = (dll.fmi2GetInteger, "fmi2GetInteger") if type_ == "Integer" \
                else (dll.fmi2GetBoolean, "fmi2GetBoolean")
            status = get(self._c, vr, stop - start, buf)
            if status > 1:
                self._check(status, function)
            self._out_np[start:stop] = view if type_ == "Integer" else (view != 0)
        return self._out_np

    # --- the end ---------------------------------------------------------------------
    def close(self) -> None:
        """Terminate (an instance that reached the stepping state: FMI 2.0.4, 4.2.4 allows
        fmi2Terminate there, not in initialization mode), free, remove the extracted
        folder."""
        try:
            if self._state == "stepping":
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
