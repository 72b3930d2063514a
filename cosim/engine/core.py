"""The bridge to the C loop: the extension ``_mrsc_stepcore`` (built from
``cosim/engine/_stepcore.c`` by ``pip install``), whether it is there, and
:class:`CoreLoop`, which flattens the routes into the arrays it reads and turns its
failure codes back into the slave's error. Its one reason to change: the C loop's
interface.

The C loop runs the same loop as the Python one in `cosim.engine.algorithm`, with the
same floating-point operations in the same order: the numbers are the same bit for bit.
"""
from __future__ import annotations

import numpy as np

from cosim.errors import CosimError, Terminated, UsageError

#: The loops :func:`cosim.engine.algorithm.run_steps` can run: "c" where it can, in C, in Python
CORES = ("auto", "c", "python")


def compiled_core():
    """The C loop (the extension ``_mrsc_stepcore``, built from ``cosim/engine/_stepcore.c``
    when the package is installed), or None where it was not built (no C compiler).

    It is a top-level module, not ``cosim.engine._stepcore``: the README's test command
    (``python -m pytest`` at the root of a checkout) imports ``cosim`` from the checkout, which
    comes first on ``sys.path``, and pip puts a compiled extension only into site-packages;
    a module of ``cosim.engine`` would be missing there, a top-level one is found either
    way. The ``_mrsc`` prefix is the project's."""
    try:
        import _mrsc_stepcore
    except ImportError:
        return None
    return _mrsc_stepcore


def check_core(core: str) -> None:
    """ValueError unless ``core`` is one of :data:`CORES` and, for "c", the C loop is
    installed."""
    if core not in CORES:
        raise UsageError(f"core must be one of {', '.join(CORES)} but was {core!r}")
    if core == "c" and compiled_core() is None:
        raise UsageError("core 'c': the compiled loop _mrsc_stepcore is not installed (pip "
                         "install . builds it; it needs a C compiler); core 'auto' or "
                         "'python' runs the same loop in Python")


class CoreLoop:
    """The same loop in C: the routes flattened into the arrays ``_mrsc_stepcore.run``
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
                         len(ext_pos), int(r.previous is not None), int(f["release_gil"]),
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
            prev += list(r.previous) if r.previous is not None else [0.0] * len(ext)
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
                r.previous = self.prev[offset:offset + n_ext].copy()
            offset += n_ext
