"""The co-simulation algorithms and the Python loop: the routing of values between the
slaves, Gauss-Seidel and Jacobi steps, and :func:`run_steps`, which runs the loop in blocks
and hands them to the observers. Its one reason to change: how the system is stepped.

The algorithm does not own what it steps: it works on objects with the small ``Slave``
interface below, so that it is tested against fake slaves without any FMU, and runs FMUs
through `cosim.engine.fmu.FmuSlave`, a thin layer over fmpy's low-level FMI 2.0 API.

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
is an `cosim.engine.fmu.FmuSlave`, `cosim.engine.core.CoreLoop`: the same loop in C
(``cosim/engine/_stepcore.c``), which calls the FMUs' functions itself and so removes the
ctypes call and the numpy routing from every FMI call. Both do the same floating-point
operations in the same order, so they give the same numbers bit for bit
(``tests/integration/test_master.py``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from cosim.errors import CosimError, Terminated, UsageError
from cosim.engine.core import CoreLoop, check_core, compiled_core
from cosim.engine.lifecycle import check_signals
from cosim.engine.observers import Observer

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
    `cosim.engine.fmu.FmuSlave` lends its own ctypes input buffer, so the gather writes
    straight into the memory that ``fmi2SetReal`` reads."""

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
        #: the inputs to extrapolate as they were at the step before (None: none yet);
        #: the C loop reads it and hands it back (`cosim.engine.core.CoreLoop`)
        self.previous = None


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
    if r.previous is not None:
        r.buffer[r.extrapolate] = 1.5 * current - 0.5 * r.previous
    r.previous = current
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


#: Steps per block: the loop hands the observers the values of this many steps at a time.
BLOCK = 1000


def run_steps(routes: Sequence[Route], values: np.ndarray, n_steps: int, step: float,
              algorithm: str = "gauss-seidel", t0: float = 0.0,
              inputs: SystemInputs | None = None, observers: Sequence[Observer] = (),
              core: str = "auto",
              block: int = BLOCK) -> str:
    """Step the system ``n_steps`` times; returns the loop that ran, "c" or "python".

    ``inputs`` writes the system inputs (the road) of communication point k into
    ``values``: for k = 0 before the loop and for k + 1 after each step, so that the
    observers see every value at the same time ``t_{k+1}``. Each observer's
    ``observe(k, times, rows)`` receives a block of consecutive points from k on: their
    times and the value vector at each (one row per point, k = 1..n_steps).

    ``core``: "c" runs the loop in C (`cosim.engine.core.compiled_core`; every slave must
    offer ``fmi_functions()``, as `cosim.engine.fmu.FmuSlave` does), "python" in Python,
    "auto" in C where it can. Both do the same floating-point operations in the same
    order: the numbers are the same bit for bit. If a slave fails, the observers have seen
    every step completed before the failure, and its `cosim.errors.CosimError` is raised.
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
    loop = CoreLoop(native, routes, values, algorithm, step, t0) if native and fit \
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
