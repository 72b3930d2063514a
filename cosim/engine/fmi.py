"""Thin helpers over fmpy's FMI 2.0 layer that the master and the tools share."""
from __future__ import annotations

import itertools
import threading
from ctypes import byref, c_void_p

from fmpy import calloc, free
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from cosim.errors import STATUS_NAMES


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
# The project's own FMUs release it themselves too, in any host (fmi_slave_support's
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
