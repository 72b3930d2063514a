"""The small FMI layer shared by the project's Python FMUs (pythonfmu slaves).

Every slave of this project declares its interface as a table of :class:`Var`
entries and calls :func:`declare` once in ``__init__``. The same table is what the
build step reads to complete ``modelDescription.xml`` (units, min/max, nominal,
``InitialUnknowns``), so the interface is written down in exactly one place.

Vendoring
---------
All Python FMUs loaded in one process share one interpreter and one ``sys.modules``.
So that two FMUs built from different versions of this project never import each
other's copy, the build step copies this file into each FMU as ``<package>/_fmi.py``
(``vehicle_fmu/_fmi.py`` and so on); in the source tree those ``_fmi.py`` files are
one-line re-exports of this module.

Errors without crashing the host
--------------------------------
pythonfmu 0.7.0 turns any Python exception raised inside an FMI call into
``fmi2Fatal`` *and releases the slave object*; a later ``fmi2Terminate`` then
dereferences freed memory and crashes the host process (reproduced: SIGSEGV in
fmpy after a raising ``do_step``). The stock binary has no path from Python to
``fmi2Error``. Our slaves therefore never raise out of an FMI call. A bad value
is logged with status ``fmi2Error`` (category ``logStatusError``) in a message that
names the variable, the allowed range and the value; the call that cannot proceed,
``fmi2DoStep``, returns ``fmi2Discard`` and leaves the state untouched, so the
instance stays valid: a master can fix the value, restore a saved FMU state, or
free the instance. See :class:`ErrorLatch`.

Two more defects of pythonfmu 0.7.0's library
---------------------------------------------
It writes into freed memory when a process exits with the library still loaded (glibc
aborts the host sometimes: "corrupted double-linked list"), and it keeps the pointer to
the host's ``fmi2CallbackFunctions`` instead of a copy, so a host that passes a struct
that does not outlive ``fmi2Instantiate`` (fmpy's container FMU does) crashes at the
instance's next log message. Every slave calls :func:`guard_the_host` in ``__init__``,
which works around both from here (see the function).
"""
from __future__ import annotations

import atexit
import ctypes
import math
import os
import platform
import sys
from dataclasses import dataclass
from operator import itemgetter
from typing import Callable, Iterable, Optional

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

__all__ = ["Var", "Item", "Enumeration", "item_list", "declare", "ErrorLatch", "check_finite",
           "install_fast_real_io", "guard_the_host", "UNITS"]

# Unit definitions used by the project's FMUs, as FMI 2.0 BaseUnit exponents.
UNITS = {
    "m": dict(m=1),
    "m/s": dict(m=1, s=-1),
    "m/s2": dict(m=1, s=-2),
    "rad": dict(rad=1),
    "rad/s": dict(rad=1, s=-1),
    "rad/s2": dict(rad=1, s=-2),
    "kg": dict(kg=1),
    "kg.m2": dict(kg=1, m=2),
    "N": dict(kg=1, m=1, s=-2),
    "N/m": dict(kg=1, s=-2),
    "N.s/m": dict(kg=1, s=-1),
    "N/A": dict(kg=1, m=1, s=-2, A=-1),
    "N.s/(m.A)": dict(kg=1, s=-1, A=-1),
    "s/m": dict(m=-1, s=1),
    "A": dict(A=1),
    "s": dict(s=1),
    "Hz": dict(s=-1),
    "1": dict(),
}


@dataclass(frozen=True)
class Item:
    """One item of an `Enumeration`: the name a user types, its value, what it means."""

    name: str
    value: int
    description: str = ""

    def __post_init__(self):
        object.__setattr__(self, "value", int(self.value))  # a plain int, not an IntEnum


@dataclass(frozen=True)
class Enumeration:
    """An FMI 2.0 enumeration type (section 2.2.3: ``<TypeDefinitions><SimpleType
    name=...><Enumeration><Item .../>``). ``name`` is the SimpleType's name, which the
    variables of the type give as their ``declaredType``; it must differ from every
    variable name."""

    name: str
    items: tuple  # of Item
    description: str = ""

    def __post_init__(self):
        names = [i.name for i in self.items]
        values = [i.value for i in self.items]
        if not self.items or len(set(names)) != len(names) or len(set(values)) != len(values):
            raise ValueError(f"enumeration {self.name}: item names and values must be "
                             f"unique and there must be at least one: {self.items}")


def item_list(enumeration: Enumeration) -> str:
    """``"passive (0), skyhook (1), ..."``: the items of ``enumeration`` in words."""
    return ", ".join(f"{item.name} ({item.value})" for item in enumeration.items)


@dataclass(frozen=True)
class Var:
    """One FMI variable of a slave.

    ``name`` is both the FMI name and the slave attribute that holds the value.
    ``depends`` lists, for an output, the inputs it depends on directly (feed-through);
    ``None`` means "all inputs", ``()`` means "none" (it depends on states only).

    An ``"Enumeration"`` variable names its type in ``enumeration``. FMI 2.0 accesses an
    enumeration through ``fmi2GetInteger``/``fmi2SetInteger``, so the slave registers it
    with pythonfmu (which has no Enumeration class) as an Integer holding the item's value;
    the build writes the ``Enumeration`` element, its ``declaredType`` and the type
    definition into ``modelDescription.xml``.
    """

    name: str
    causality: str  # "parameter" | "input" | "output" | "local"
    unit: Optional[str] = None
    description: str = ""
    type: str = "Real"  # "Real" | "Integer" | "Boolean" | "Enumeration"
    variability: Optional[str] = None  # default: fixed for parameters, else continuous/discrete
    min: Optional[float] = None
    max: Optional[float] = None
    nominal: Optional[float] = None
    depends: Optional[tuple] = None
    enumeration: Optional[Enumeration] = None  # the type of an "Enumeration" variable

    def __post_init__(self):
        if (self.type == "Enumeration") != (self.enumeration is not None):
            raise ValueError(f"{self.name}: an Enumeration variable, and only one, names its "
                             "enumeration type")

    @property
    def fmi_variability(self) -> str:
        if self.variability is not None:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"


_CAUSALITY = {
    "parameter": Fmi2Causality.parameter,
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
    "local": Fmi2Causality.local,
}
_VARIABILITY = {v.name: v for v in Fmi2Variability}
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean,
          "Enumeration": Integer}  # FMI 2.0: an enumeration is an fmi2Integer


def declare(slave, table: Iterable[Var], setters: Optional[dict] = None,
            getters: Optional[dict] = None) -> None:
    """Register every variable of ``table`` on ``slave`` with explicit causality and variability.

    The description carries the unit too (``"... [m/s]"``), and an enumeration's items
    (``"...: passive (0), skyhook (1)"``), so that tools that show only the description
    still see them; the XML ``unit`` attribute and enumeration type are added at build time.
    """
    setters = setters or {}
    getters = getters or {}
    for var in table:
        description = f"{var.description} [{var.unit}]" if var.unit else var.description
        if var.enumeration is not None:
            description += ": " + item_list(var.enumeration)
        kind = _TYPES[var.type]
        slave.register_variable(
            kind(
                var.name,
                causality=_CAUSALITY[var.causality],
                variability=_VARIABILITY[var.fmi_variability],
                description=description,
                getter=getters.get(var.name),
                setter=setters.get(var.name),
            )
        )


def check_finite(name: str, value: float) -> Optional[str]:
    """Return an error message if ``value`` is NaN or infinite, else None."""
    if isinstance(value, float) and not math.isfinite(value):
        return f"{name} must be a finite number but was {value}"
    return None


class ErrorLatch:
    """Holds the first unresolved error of a slave and reports it through the FMU log.

    ``raise_`` is never used: see the module docstring. ``report`` logs with
    ``fmi2Error`` status at once (the message reaches the master's logger when the
    current FMI call returns), and ``blocked`` tells ``do_step`` to return ``False``
    (``fmi2Discard``) while an error stands.
    """

    def __init__(self, slave):
        self._slave = slave
        self.errors: dict = {}
        self.phase = "instantiated"  # -> "stepping" (after initialisation) -> "terminated"

    def refuse_step(self, current_time: float, step_size: float) -> bool:
        """True (and the reason logged) when ``fmi2DoStep`` must not advance the state: the
        call comes outside the stepping phase, the step is not a finite number > 0, or an
        error stands. ``do_step`` then returns False (fmi2Discard).

        pythonfmu 0.7.0 itself keeps no state machine: a plain slave answers fmi2OK to a
        step before initialisation, after terminate or with a negative size, and its
        ``fmi2DoStep`` can only return fmi2OK, fmi2Discard or (for an exception) fmi2Fatal.
        fmi2Discard is the refusal both twins give (cosim/build/fmi_glue/fmi2_glue.c answers the
        same calls with it and the same message)."""
        if self.phase == "stepping" and 0.0 < step_size < _INF and not self.errors:
            return False  # the usual case, decided in one test
        if self.phase != "stepping":
            self._slave.log(f"fmi2DoStep at t={current_time} s refused: the instance is "
                            f"{self.phase}; doStep is allowed only after "
                            f"fmi2ExitInitializationMode and before fmi2Terminate",
                            Fmi2Status.error)
            return True
        if not (step_size > 0.0 and math.isfinite(step_size)):
            self._slave.log(f"fmi2DoStep: communication step size must be > 0 s and finite "
                            f"but was {step_size} (at t={current_time} s)", Fmi2Status.error)
            return True
        return self.blocked(f"fmi2DoStep at t={current_time} s")

    def report(self, key: str, message: str) -> None:
        """Record an error and log it, once while it stands unchanged."""
        if self.errors.get(key) != message:
            self._slave.log(message, Fmi2Status.error)
        self.errors[key] = message

    def clear(self, key: str) -> None:
        self.errors.pop(key, None)

    def restore(self, errors: dict) -> None:
        """Replace the standing errors (FMU state restore); the dict object stays the same."""
        self.errors.clear()
        self.errors.update(errors)

    def blocked(self, where: str) -> bool:
        if not self.errors:
            return False
        text = "; ".join(self.errors.values())
        self._slave.log(f"{where} refused: {text}", Fmi2Status.error)
        return True

    def guard(self, key: str, action: Callable[[], None]) -> bool:
        """Run ``action``; a ``ValueError``, ``TypeError`` or ``ArithmeticError`` (an
        overflow) becomes a reported error instead of an exception."""
        try:
            action()
        except (ValueError, TypeError, ArithmeticError) as exc:  # an overflow too: never
            self.report(key, str(exc) or type(exc).__name__)  # fmi2Fatal from an exception
            return False
        self.clear(key)
        return True


_INF = math.inf


def install_fast_real_io(slave, input_names, store, output_names, fetch, on_set=None) -> None:
    """Replace pythonfmu's per-variable ``get_real``/``set_real`` loops by list look-ups.

    pythonfmu calls ``get_real(vrs)``/``set_real(vrs, values)`` with Python lists and, per
    variable, checks its type and calls a getter or setter: that dominates a co-simulation
    step. Here the inputs live in ``store`` (a list or array in ``input_names`` order) and
    the outputs come from ``fetch()`` (a list in ``output_names`` order). A call that
    touches only inputs (or only outputs), with finite values and no error standing, takes
    the fast path; anything else (parameters, NaN, a pending error) goes through
    pythonfmu's own loop and the slave's setters, which report and clear errors. Both
    paths write the same ``store``. ``on_set()`` runs after a fast set.

    A master sets and gets the same value references at every step, so each fast path
    keeps the plan of the last list it saw (which positions, as a slice when they are
    consecutive) and compares the next list with it: one list comparison instead of a
    range check per value. The values are checked finite all at once: the sum of floats
    is finite only if every term is (a NaN or an infinity propagates; a sum that
    overflows falls back to the per-value path, which accepts the finite values).
    """
    vr_of = {v.name: v.value_reference for v in slave.vars.values()}
    in_vrs = [vr_of[n] for n in input_names]
    out_vrs = [vr_of[n] for n in output_names]
    for vrs, what in ((in_vrs, "inputs"), (out_vrs, "outputs")):
        if vrs != list(range(vrs[0], vrs[0] + len(vrs))):
            raise RuntimeError(f"{what} must be registered contiguously for the fast path")
    in_lo, in_hi = in_vrs[0], in_vrs[0] + len(in_vrs)
    out_lo, out_hi = out_vrs[0], out_vrs[0] + len(out_vrs)
    generic_get, generic_set = slave.get_real, slave.set_real
    errors = slave._errors.errors
    # the plans of the last lists seen: [vrs, picker] and [vrs, positions or slice]
    get_plan = [None, None]
    set_plan = [None, None]

    def plan(vrs, lo, hi):
        """Positions of ``vrs`` in the store (a slice if consecutive), or None if any
        value reference is outside [lo, hi)."""
        if not vrs or min(vrs) < lo or max(vrs) >= hi:
            return None
        first = vrs[0]
        if vrs == list(range(first, first + len(vrs))):
            return slice(first - lo, first - lo + len(vrs))
        return [vr - lo for vr in vrs]

    def picker(positions):
        """A function that returns the values at ``positions`` as a list (what pythonfmu
        reads), or None to return all of them as they are."""
        if positions == slice(0, len(out_vrs)):
            return None
        if type(positions) is slice:
            return lambda values: values[positions]
        if len(positions) == 1:
            only = positions[0]
            return lambda values: [values[only]]
        pick = itemgetter(*positions)
        return lambda values: list(pick(values))

    def get_real(vrs):
        if vrs != get_plan[0]:
            positions = plan(vrs, out_lo, out_hi)
            if positions is None:
                return generic_get(vrs)
            get_plan[:] = [list(vrs), picker(positions)]
        pick = get_plan[1]
        return fetch() if pick is None else pick(fetch())

    def set_real(vrs, values):
        if errors:
            return generic_set(vrs, values)
        if vrs != set_plan[0]:
            positions = plan(vrs, in_lo, in_hi)
            if positions is None:
                return generic_set(vrs, values)
            set_plan[:] = [list(vrs), positions]
        total = sum(values)
        if total - total != 0.0:  # a NaN or an infinity among them (or an overflow)
            return generic_set(vrs, values)
        positions = set_plan[1]
        if type(positions) is slice:
            store[positions] = values
        else:
            for p, value in zip(positions, values):
                store[p] = value
        if on_set is not None:
            on_set()

    slave.get_real = get_real
    slave.set_real = set_real


# ------------------------------------------------------- pythonfmu's PyState at process exit
# pythonfmu 0.7.0 (since NTNU-IHB/PythonFMU#213) keeps a static ``std::shared_ptr<PyState>``
# in its library and resets it from the library's destructor (``onLibraryUnload`` ->
# the exported ``finalizePythonInterpreter``). A library that dlclose unloads runs that
# destructor first and is fine. The first pythonfmu library of a process is never unloaded
# (its STB_GNU_UNIQUE symbols make it NODELETE), so it is finalised at exit, where glibc
# runs the shared_ptr's own destructor (an exit handler: it frees the control block)
# before the library's destructor, which then decrements a count in the freed block: a
# write into a free chunk that glibc may later find corrupt and abort on
# (NTNU-IHB/PythonFMU#228). The FMU itself can prevent it: Python's atexit callbacks run
# inside ``Py_FinalizeEx``, and
#
# * in a Python host (fmpy, libcosimpy, ...) that is before the process's exit handlers,
#   with every shared_ptr alive: resetting it there (``finalizePythonInterpreter``) frees
#   the PyState once, properly, and leaves nothing for the exit handlers to free again;
# * in a host that is not Python, pythonfmu's own PyState made the interpreter, and
#   finalises it from the shared_ptr's destructor: resetting the pointer from inside
#   (the count is already 0: nothing is freed twice) leaves it empty, so the library's
#   destructor finds nothing.
#
# The callback must call into the library only while it is loaded where it was when the
# instance was made; it asks /proc/self/maps rather than dlopen, which could wait forever
# on the loader's lock if a host thread unloads a library and waits for this finalisation.
#
# That leaves one case: a host that is not Python and exits with a pythonfmu library loaded
# that did not make the interpreter (the container's second component, when the host never
# frees the container): its shared_ptr's exit handler runs before the interpreter is
# finalised, so no Python code can come first. There (no ``sys.orig_argv``: the process
# did not start as a Python program) the slave also registers the library's own
# ``finalizePythonInterpreter`` as a C exit handler: registered after the library's static
# destructor, it runs before it, with no Python needed; the library is made NODELETE
# (dlopen RTLD_NOLOAD | RTLD_NODELETE), so the handler's code is there at exit.
_exit_hooks: set = set()  # (address of finalizePythonInterpreter, inode, file of its mapping)


def _mappings() -> list:
    """``[(low, high, inode, file)]`` of /proc/self/maps ([] where there is none)."""
    out = []
    try:
        with open("/proc/self/maps") as maps:
            for line in maps:
                fields = line.split(maxsplit=5)
                if len(fields) == 6:
                    low, high = (int(x, 16) for x in fields[0].split("-"))
                    # a host may delete the unpacked FMU while it is loaded (fmuCheck does)
                    out.append((low, high, fields[4],
                                fields[5].strip().removesuffix(" (deleted)")))
    except OSError:
        pass
    return out


def _mapping(address: int, mappings=None):
    """``(inode, file)`` of the mapping that holds ``address``, or None."""
    for low, high, inode, file in _mappings() if mappings is None else mappings:
        if low <= address < high:
            return inode, file
    return None


def _release_python_states() -> None:
    mappings = _mappings()
    for hook in sorted(_exit_hooks):
        address, inode, file = hook
        if _mapping(address, mappings) != (inode, file):
            continue  # the library was unloaded (its destructor ran first: nothing to do)
        ctypes.CFUNCTYPE(None)(address)()  # pythonfmu: ``pyState = nullptr``
        _exit_hooks.discard(hook)


def _library_of(slave, keep: bool = False):
    """The loaded pythonfmu library of ``slave`` (``binaries/linux64/<class name>.so``
    beside its ``resources/`` folder), as a ctypes library, or None; ``keep``: made
    NODELETE (never unloaded before the process exits)."""
    resources = getattr(slave, "resources", None)
    if not resources:
        return None
    path = os.path.join(os.path.dirname(os.path.normpath(resources)), "binaries", "linux64",
                        type(slave).__name__ + ".so")
    try:
        return ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY
                           | (os.RTLD_NODELETE if keep else 0))
    except OSError:  # not there, or not loaded (a slave made without its FMU)
        return None


def guard_the_host(slave, kwargs: dict) -> None:
    """Work around pythonfmu 0.7.0's two defects that can crash the host: call it in
    ``__init__`` right after ``super().__init__(**kwargs)``, with those ``kwargs``.

    * The library's state goes before its destructor can write into freed memory at the
      host's exit (see above). Linux only: on Windows the library's ``DllMain`` runs
      before its static destructors.
    * The instance logs through a copy of the host's callbacks (see `_own_callbacks`;
      linux64 only, where the layout of pythonfmu's logger object is known).

    Nothing happens for a slave made outside an FMU (no library loaded for it)."""
    _own_callbacks(kwargs.get("logger"), kwargs.get("instance_name"))
    if not sys.platform.startswith("linux"):
        return
    embedded = getattr(sys, "orig_argv", None) == []  # the interpreter not a program's
    library = _library_of(slave, keep=embedded)
    if library is None:
        return
    try:
        address = ctypes.cast(library.finalizePythonInterpreter, ctypes.c_void_p).value
    except AttributeError:  # a pythonfmu without the hook keeps no such pointer
        address = None
    finally:
        import _ctypes
        _ctypes.dlclose(library._handle)  # RTLD_NOLOAD counted a reference: give it back
    where = None if address is None else _mapping(address)
    if where is None or (address, *where) in _exit_hooks:
        return
    if not _exit_hooks:  # the first library of this FMU in the process
        atexit.register(_release_python_states)
    _exit_hooks.add((address, *where))  # one per library loaded: a few bytes each
    if embedded:
        cxa_atexit = ctypes.CDLL(None).__cxa_atexit
        cxa_atexit.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        cxa_atexit.restype = ctypes.c_int
        cxa_atexit(address, None, None)  # void (void) called with one ignored argument


# ------------------------------------------------ the host's callbacks, copied for the FMU
# pythonfmu 0.7.0's fmi2Instantiate makes a logger object (``Fmi2Logger``, which the slave
# receives as the ``logger`` keyword: its address) that keeps the host's
# ``const fmi2CallbackFunctions*`` and calls ``f_->logger`` for every message it forwards.
# fmpy 0.3.32's container FMU passes a struct on its own stack, which is gone when
# fmi2Instantiate returns: the next message of the instance calls whatever lies there
# (with logging on: SIGSEGV on a refused fmi2DoStep). The struct is valid while the
# slave's ``__init__`` runs, so the slave copies it into memory of its own and points the
# logger at the copy. The layout of pythonfmu 0.7.0's ``Fmi2Logger`` (g++ on x86_64):
# vtable pointer, ``bool debugLogging_``, ``std::string instanceName_`` at 16 (data
# pointer, length), ``std::vector<std::string> categories_`` at 48, ``f_`` at 72. It is
# checked before anything is written: the pythonfmu version, and the instance name where
# that string must be.
_PYTHONFMU_LOGGER_LAYOUT = {"0.7.0": (16, 72)}  # version -> offsets of instanceName_, f_
_CALLBACK_FIELDS = 5  # logger, allocateMemory, freeMemory, stepFinished, componentEnvironment
_callback_copies: dict = {}  # logger address -> the copy its f_ points at


def _own_callbacks(logger, instance_name) -> bool:
    """Point pythonfmu's logger object (address ``logger``) at a copy of the host's
    callbacks that lives as long as this process; True if it does (now or already)."""
    try:
        from pythonfmu import __version__ as version
    except ImportError:
        return False
    layout = _PYTHONFMU_LOGGER_LAYOUT.get(version)
    if not (sys.platform.startswith("linux") and platform.machine() == "x86_64"):
        return False  # the layout is g++'s on x86_64 (MSVC lays std::string out otherwise)
    if (layout is None or not isinstance(logger, int) or logger <= 0
            or not isinstance(instance_name, str) or ctypes.sizeof(ctypes.c_void_p) != 8):
        return False
    name_at, callbacks_at = layout
    data = ctypes.c_void_p.from_address(logger + name_at).value
    length = ctypes.c_size_t.from_address(logger + name_at + 8).value
    name = instance_name.encode("utf-8")
    if not data or length != len(name) or ctypes.string_at(data, length) != name:
        return False  # not the layout this code knows: leave the object alone
    field = ctypes.c_void_p.from_address(logger + callbacks_at)
    copy = _callback_copies.get(logger)
    if copy is not None and field.value == ctypes.addressof(copy):
        return True  # fmi2Reset: a new slave for the same instance
    if not field.value:
        return False
    copy = (ctypes.c_void_p * _CALLBACK_FIELDS).from_buffer_copy(
        ctypes.string_at(field.value, _CALLBACK_FIELDS * ctypes.sizeof(ctypes.c_void_p)))
    _callback_copies[logger] = copy
    field.value = ctypes.addressof(copy)
    return True
