"""One FMU instance through fmpy's low-level FMI 2.0 API: the FMI callbacks and their one
logger, instantiation (the resource location, pythonfmu's PyState), and :class:`FmuSlave`,
the slave the algorithm steps. Its one reason to change: how the master talks to an FMU
(fmpy, the FMI 2.0 C API).

Every FMI status of a :class:`FmuSlave` passes one choke point (``_check``) that turns a
failure into a :class:`cosim.errors.CosimError` naming the instance, the function, the
time and the FMU's own log text. The tools (validate's child, the twins study) share the
logger and the instantiation helpers.
"""
from __future__ import annotations

import collections
import ctypes
import itertools
import logging
import shutil
import threading
import time as _time
from ctypes import byref, c_double, c_int, c_uint, c_void_p
from pathlib import Path
from typing import Sequence

import numpy as np
from fmpy import calloc, free
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from cosim.errors import STATUS_NAMES, CosimError, Terminated, UsageError

log = logging.getLogger("cosim")

# fmpy's native logger proxy (it expands the printf-style message) keeps ONE Python logger
# for the whole process: the last one registered. So there is one logger here, and it
# dispatches on the componentEnvironment pointer, which is unique per instance.
_sinks: dict = {}
_ids = itertools.count(1)
_lock = threading.Lock()


def _dispatch(env, instance_name, status, category, message):
    sink = _sinks.get(env or 0)
    name = (instance_name or b"").decode(errors="replace")
    text = (message or b"").decode(errors="replace")
    cat = (category or b"").decode(errors="replace")
    if sink is None:
        print(f"[{STATUS_NAMES[status] if 0 <= status < 6 else status}] {name}: {text}")
        return
    sink(name, int(status), cat, text)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


class Callbacks:
    """FMI callbacks whose log messages reach ``sink(instance, status, category, message)``.

    Keep the object alive as long as the instance lives, and ``close()`` it after
    ``fmi2FreeInstance``.
    """

    def __init__(self, sink):
        with _lock:
            self.key = next(_ids)
            _sinks[self.key] = sink
        self.struct = fmi2CallbackFunctions()
        self.struct.logger = _LOGGER
        self.struct.allocateMemory = _ALLOCATE
        self.struct.freeMemory = _FREE
        self.struct.componentEnvironment = c_void_p(self.key)
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(byref(self.struct))

    def close(self):
        _sinks.pop(self.key, None)


# ------------------------------------------------------- pythonfmu's PyState at process exit
# pythonfmu (0.6.x to 0.7.0, since NTNU-IHB/PythonFMU#213) keeps a static
# ``std::shared_ptr<PyState>`` in every FMU library and resets it from the library's
# destructor (``__attribute__((destructor)) onLibraryUnload`` -> the exported
# ``finalizePythonInterpreter``). A library that ``dlclose`` unloads runs that destructor
# first and is fine. But the first pythonfmu library a process loads is not unloaded (the
# others bind its STB_GNU_UNIQUE symbols, which makes it NODELETE), so it is finalised at
# process exit, where glibc runs the shared_ptr's own destructor (an atexit handler, which
# frees the 128-byte control block) *before* the library's destructor, which then
# decrements a count inside the freed block. valgrind shows that write at every exit; what
# it breaks depends on the heap's layout then: usually nothing, sometimes a free chunk's
# list pointer, and glibc aborts ("corrupted double-linked list", "free(): corrupted
# unsorted chunks": NTNU-IHB/PythonFMU#228, open). Loading more libraries (scipy.signal in
# the run process) changed the layout enough to abort 2 of 40 interrupted runs.
# The workaround: when the last instance of a pythonfmu library is freed, call its
# ``finalizePythonInterpreter`` ourselves, while the shared_ptr is still alive. The PyState
# goes (in a Python host it holds nothing: the interpreter was running before it), the
# pointer is empty, and at exit the destructor and the hook both find nothing to release.
# A later instance makes a new PyState (pythonfmu does that whenever the pointer is empty).
# The project's own FMUs release it themselves too, in any host (cosim.build.fmi_glue.slave's
# guard_the_host, docs/interop.md); this stays for pythonfmu FMUs that are not ours.
_python_lock = threading.Lock()
_python_instances: dict = {}  # library handle -> instances made by instantiate_python_fmu


def _release_python_state(dll) -> None:
    try:
        release = dll.finalizePythonInterpreter
    except AttributeError:  # a pythonfmu without the hook keeps no such pointer
        return
    release.argtypes, release.restype = [], None
    release()


def instantiate_python_fmu(dll, instantiate):
    """``instantiate()`` (fmi2Instantiate of a pythonfmu FMU whose library ``dll`` is, a
    ctypes library) with the instance counted, for :func:`free_python_fmu`; returns what
    it returns. If it fails and the library has no other instance, its PyState is
    released (pythonfmu makes it before it tries the instance)."""
    with _python_lock:
        try:
            result = instantiate()
        except BaseException:
            if not _python_instances.get(dll._handle):
                _release_python_state(dll)
            raise
        _python_instances[dll._handle] = _python_instances.get(dll._handle, 0) + 1
        return result


def free_python_fmu(dll, free_instance):
    """``free_instance()`` (fmi2FreeInstance of an instance made by :func:`instantiate_python_fmu`);
    after the library's last instance, its PyState is released (see above), before the
    caller unloads the library. Returns what ``free_instance()`` returns."""
    with _python_lock:
        try:
            return free_instance()
        finally:
            left = _python_instances.get(dll._handle, 0) - 1
            if left > 0:
                _python_instances[dll._handle] = left
            else:
                _python_instances.pop(dll._handle, None)
                _release_python_state(dll)


def resource_location(unzip_dir, python_fmu: bool = False) -> str:
    """The ``fmuResourceLocation`` of an FMU extracted into ``unzip_dir``: the file URI of its
    ``resources/`` folder, percent-encoded (FMI 2.0.4 §2.1.6; what fmpy passes), so that a
    path with spaces, non-ASCII or URI-special characters (ü % # ;) reaches the FMU whole.

    A pythonfmu 0.7 FMU decodes nothing but ``%20`` (its fmi2Instantiate strips ``file://``
    and replaces ``%20`` by a space, pythonfmu/fmi2.cpp) and crashes inside fmi2Instantiate on
    any other escape: with ``python_fmu`` it gets the path as it is, only its spaces encoded.
    A path that holds ``%20`` itself cannot reach it: `UsageError`, naming the folder."""
    from pathlib import Path

    from cosim.errors import UsageError
    path = Path(unzip_dir, "resources").absolute()
    if not python_fmu:
        return path.as_uri()
    posix = path.as_posix()
    if "%20" in posix:
        raise UsageError(f"a pythonfmu FMU cannot be loaded from {path}: its path holds '%20', "
                         "which pythonfmu reads as a space; set TMPDIR to another folder")
    return "file:///" + posix.lstrip("/").replace(" ", "%20")


def instantiate(fmu, callbacks, python_fmu: bool = False, logging_on: bool = True) -> None:
    """fmi2Instantiate of an ``fmpy.fmi2.FMU2Slave`` (co-simulation) with the resource
    location of :func:`resource_location`; ``RuntimeError`` if the FMU gives no instance."""
    from ctypes import byref

    from fmpy.fmi2 import fmi2CoSimulation, fmi2False, fmi2True
    location = resource_location(fmu.unzipDirectory, python_fmu)
    fmu.callbacks = callbacks
    fmu.component = fmu.fmi2Instantiate(fmu.instanceName.encode("utf-8"), fmi2CoSimulation,
                                        fmu.guid.encode("utf-8"), location.encode("utf-8"),
                                        byref(callbacks), fmi2False,
                                        fmi2True if logging_on else fmi2False)
    if not fmu.component:
        raise RuntimeError(f"{fmu.instanceName}: fmi2Instantiate returned no instance "
                           f"(resources at {location})")


# ----------------------------------------------------------------------------- the slave

def _shown(arg) -> str:
    """One argument of an FMI call as the call log shows it: a number, a string, the
    values of an array (the first 8), a pointer as ``<ptr>``."""
    if isinstance(arg, ctypes.Array):
        values = [_shown(v) for v in arg[:8]]
        return "[" + ", ".join(values) + (", ..." if len(arg) > 8 else "") + "]"
    if isinstance(arg, (bytes, str)):
        return repr(arg if isinstance(arg, str) else arg.decode(errors="replace"))
    if isinstance(arg, (int, float)):
        return repr(arg)
    value = getattr(arg, "value", None)
    return repr(value) if isinstance(value, (int, float, bytes)) else "<ptr>"


class LoggedCalls:
    """A binary's ``fmi2*`` functions that log every call, its arguments (the instance
    pointer left out) and its status on the ``cosim`` logger at DEBUG, as
    ``vehicle: fmi2DoStep(0.0, 0.001, 1) -> fmi2OK``; any other attribute is the binary's
    own (``mr-cosim run --fmi-log``)."""

    def __init__(self, dll, instance: str):
        self._dll, self._instance = dll, instance

    def __getattr__(self, name):
        function = getattr(self._dll, name)
        if not name.startswith("fmi2"):
            return function
        instance = self._instance

        def call(*args):
            status = function(*args)
            if log.isEnabledFor(logging.DEBUG):
                shown = ", ".join(_shown(a) for a in args[1:])
                log.debug("%s: %s(%s) -> %s", instance, name, shown,
                          STATUS_NAMES[status] if isinstance(status, int)
                          and 0 <= status < len(STATUS_NAMES) else status)
            return status
        call.__name__ = name
        self.__dict__[name] = call  # made once per function
        return call


#: The groups of FMI 2.0 types a slave sets and gets with one call each, in
#: `cosim.engine.connections.TYPE_RANK` order (an Enumeration is set as an Integer)
_GROUPS = (("Real", ("Real",)), ("Integer", ("Integer", "Enumeration")),
           ("Boolean", ("Boolean",)), ("String", ("String",)))
#: fmi2StatusKind: fmi2LastSuccessfulTime, fmi2Terminated
_FMI2_LAST_SUCCESSFUL_TIME, _FMI2_TERMINATED = 2, 3


class FmuSlave:
    """One FMI 2.0 co-simulation instance, driven through fmpy's low-level API.

    Value references are resolved by name once; the value buffers are allocated once
    (:meth:`connect`), and every FMI status passes :meth:`_check`, the one choke point
    that turns a failure into a :class:`CosimError`.
    """

    def __init__(self, name: str, fmu_path: Path, work_dir: Path, model_description=None,
                 timed: bool = False, unzip_dir: Path | None = None, fmi_log: bool = False):
        """``unzip_dir``: the FMU already extracted there (instances of one FMU share it,
        and the one loaded binary); it is the caller's to remove. Otherwise the FMU is
        extracted into ``work_dir / name``, removed by :meth:`close`. ``fmi_log``: every
        FMI call logged (`LoggedCalls`) and the FMU's debug logging on for all its log
        categories (fmi2SetDebugLogging), its messages on the ``cosim`` logger; the C loop
        cannot make such calls (:meth:`fmi_functions` refuses)."""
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
                                  instanceName=name, fmiCallLogger=(
                                      lambda text, instance=name: log.debug("%s: %s", instance, text))
                                  if fmi_log else None)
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
        self.fmi_log = fmi_log
        self._dll = LoggedCalls(self._fmu.dll, name) if fmi_log else self._fmu.dll

        def make_instance():
            instantiate(self._fmu, self._callbacks.struct, self.python_fmu)
        try:
            if self.python_fmu:  # counted: see above on pythonfmu at process exit
                instantiate_python_fmu(self._dll, make_instance)
            else:
                make_instance()
        except RuntimeError as exc:  # no instance: the FMU's own words, if it logged any
            self._callbacks.close()
            self._fmu.freeLibrary()
            if self._own_unzip:
                shutil.rmtree(self.unzip, ignore_errors=True)
            said = " | ".join(m for _, m in self.log_tail)
            raise CosimError(name, "fmi2Instantiate", 3, self.time, said or str(exc)) from None
        self._state = "instantiated"
        self._c = self._fmu.component
        if fmi_log:  # nCategories = 0: every category the FMU has (FMI 2.0, 2.1.5)
            self._check(self._dll.fmi2SetDebugLogging(self._c, 1, 0, None),
                        "fmi2SetDebugLogging")
        self._in_vr = self._out_vr = None
        #: seconds spent inside fmi2SetReal, fmi2DoStep and fmi2GetReal (timed=True only)
        self.fmi_time = 0.0
        self.timed = timed
        calls = self._dll
        if self.python_fmu:
            raw = self._fmu.dll
            calls = ctypes.PyDLL(raw._name, handle=raw._handle)
            for name in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal"):
                theirs, ours = getattr(raw, name), getattr(calls, name)
                ours.argtypes, ours.restype = theirs.argtypes, theirs.restype
            if fmi_log:
                calls = LoggedCalls(calls, self.name)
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
        else:  # the FMU's own debug messages (--fmi-log turns them on)
            log.debug("%s [%s]: %s", self.name, category, message)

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
        if self.fmi_log:
            raise UsageError("the C loop makes the FMI calls itself, which the FMI call log "
                             "cannot see: --fmi-log runs the Python loop (--core python)")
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

    # --- a next run on the same instance ------------------------------------------------
    @property
    def fatal(self) -> bool:
        """Whether a call returned fmi2Fatal: the instance can only be freed."""
        return self._state == "fatal"

    def reset(self) -> None:
        """fmi2Reset: the instance back in the state right after fmi2Instantiate (FMI 2.0.4
        §2.1.6), for the next run of a reused system (`cosim.engine.execution.Execution`
        with ``reuse``); its log tail and error count start again. A failure raises
        :class:`CosimError` (the caller then frees it and makes a fresh instance)."""
        if self._state in ("loaded", "freed", "fatal"):
            raise CosimError(self.name, "fmi2Reset", 3, self.time,
                             f"the instance is {self._state}")
        self.log_tail.clear()
        self.errors_logged = 0
        self._check(self._dll.fmi2Reset(self._c), "fmi2Reset")
        if self.errors_logged:  # a reset that says fmi2OK but logged an error failed
            raise CosimError(self.name, "fmi2Reset", 3, self.time,
                             " | ".join(m for s, m in self.log_tail if s >= 3))
        self._state = "instantiated"
        self.time = 0.0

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


def free_slaves(slaves: dict) -> dict:
    """Free every slave of ``slaves`` (``{name: FmuSlave}``), each one even if another
    fails; returns ``{}``."""
    for slave in slaves.values():
        try:
            slave.close()
        except Exception:  # pragma: no cover - the others must still be freed
            log.exception("%s: freeing the instance failed", slave.name)
    return {}
