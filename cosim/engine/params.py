"""The one check of a value for an FMU variable, wherever parameters enter.

``--set`` on the command line, ``run(parameters=...)`` in the Python API, ``.ssv`` parameter
sets and sweep specifications all pass here (`check_value`), so that a value is accepted or
refused the same way on every path:

* Real: a finite number (``int`` or ``float``, not ``bool``);
* Integer: a whole number (``int``, or a ``float`` with no fraction such as ``2.0``; not
  ``bool``, not ``2.5``);
* Boolean: ``True`` or ``False`` only (not ``1``, not ``"yes"``);
* Enumeration: an item's name or its value;
* String: a string;

and a number inside the variable's declared ``min`` and ``max``. Text (the command line,
TOML strings) is `Text`: it is read as the variable's type first (`parse_text`), so that
``--set controller.use_observer=5`` is refused where ``run(parameters={...: "5"})`` in the
API is refused too, as a string where a Boolean belongs.

Every refusal is a `ParameterError` (a ``ValueError``) that names the variable, what it
accepts and the value.
"""
from __future__ import annotations

import math
import numbers
import re
from typing import Optional

from cosim.errors import ParameterError, UsageError

__all__ = ["Text", "check_value", "parse_text", "describe_accepted",
           "positive", "finite"]


class Text(str):
    """A value given as text (the command line, a file), to be read as the variable's type."""


_INTEGER = re.compile(r"^[+-]?\d+$")
_ABOVE_ZERO = math.nextafter(0.0, 1.0)
_INT32 = (-2 ** 31, 2 ** 31 - 1)


def _shown(value) -> str:
    """``value`` for a message; a huge ``int`` (``10**400``) by its size, not 400 digits."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10 ** 30:
        return f"an integer of {len(str(abs(value)))} digits ({str(value)[:12]}...)"
    return repr(value)


def _items(var) -> dict:
    """``{name: value}`` of an Enumeration variable's items (fmpy's model description)."""
    declared = getattr(var, "declaredType", None)
    items = getattr(declared, "items", None) or []
    return {item.name: int(item.value) for item in items}


def describe_accepted(var) -> str:
    """What ``var`` accepts, in words: "a finite number in [0, 1]", "true or false", ..."""
    lo, hi = getattr(var, "min", None), getattr(var, "max", None)
    if var.type == "Enumeration":
        items = _items(var)
        return "one of " + ", ".join(f"{n} ({v})" for n, v in items.items()) if items else \
            "an enumeration value"
    kind = {"Real": "a finite number", "Integer": "a whole number", "Boolean": "true or false",
            "String": "a string"}.get(var.type, var.type)
    if var.type in ("Real", "Integer") and (lo is not None or hi is not None):
        fmt = (lambda x: repr(float(x))) if var.type == "Real" else (lambda x: str(int(float(x))))
        # a min of the smallest double above 0 is how an FMU declares "> 0"
        open_lo = lo is not None and var.type == "Real" and float(lo) == _ABOVE_ZERO
        if lo is not None and hi is not None:
            kind += (f" in (0.0, {fmt(hi)}]" if open_lo else f" in [{fmt(lo)}, {fmt(hi)}]")
        elif lo is not None:
            kind += " > 0.0" if open_lo else f" >= {fmt(lo)}"
        else:
            kind += f" <= {fmt(hi)}"
    return kind


def _refuse(name: str, var, value) -> ParameterError:
    shown = _shown(value) if not isinstance(value, Text) else f"{str(value)!r}"
    return ParameterError(f"{name} must be {describe_accepted(var)} ({var.type}) but was {shown}")


def parse_text(var, text: str, name: Optional[str] = None):
    """``text`` read as ``var``'s type; `ParameterError` if it is not one."""
    name = name or var.name
    t = str(text).strip()
    if var.type == "Real":
        try:
            value = float(t)
        except ValueError:
            raise _refuse(name, var, Text(text)) from None
        return value
    if var.type == "Integer":
        if not _INTEGER.match(t):
            raise _refuse(name, var, Text(text))
        return int(t)
    if var.type == "Boolean":
        if t.lower() not in ("true", "false"):
            raise _refuse(name, var, Text(text))
        return t.lower() == "true"
    if var.type == "Enumeration":
        if _INTEGER.match(t):
            return int(t)
        return t
    return str(text)


def check_value(var, value, name: Optional[str] = None):
    """``value`` as ``var`` takes it (``float``, ``int``, ``bool`` or ``str``; an Enumeration
    name becomes its value), or `ParameterError` naming ``name`` (default ``var.name``),
    what it accepts and the value. ``var``: a variable of fmpy's model description (its
    ``type``, ``min``, ``max`` and, for an Enumeration, ``declaredType``)."""
    name = name or var.name
    if isinstance(value, Text):
        value = parse_text(var, value, name)
    try:  # numpy scalars from sweep grids
        import numpy as np
        if isinstance(value, np.generic):
            value = value.item()
    except ImportError:  # pragma: no cover
        pass
    type_ = var.type
    if type_ == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not _finite(value):
            raise _refuse(name, var, value)
        value = float(value)
    elif type_ == "Integer":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _refuse(name, var, value)
        if isinstance(value, float):
            if not (math.isfinite(value) and value.is_integer()):
                raise _refuse(name, var, value)
            value = int(value)
    elif type_ == "Boolean":
        if not isinstance(value, bool):
            raise _refuse(name, var, value)
        return value
    elif type_ == "Enumeration":
        items = _items(var)
        if isinstance(value, str) and value in items:
            return items[value]
        if isinstance(value, bool) or not isinstance(value, int) or \
                (items and value not in items.values()):
            raise _refuse(name, var, value)
        return value
    elif type_ == "String":
        if not isinstance(value, str):
            raise _refuse(name, var, value)
        return value
    else:
        raise ParameterError(f"{name}: variables of type {type_} cannot be set")
    lo, hi = getattr(var, "min", None), getattr(var, "max", None)
    if (lo is not None and value < float(lo)) or (hi is not None and value > float(hi)):
        raise _refuse(name, var, value)
    if type_ == "Integer" and not _INT32[0] <= value <= _INT32[1]:  # an fmi2Integer's range
        raise ParameterError(f"{name} must be a whole number from {_INT32[0]} to {_INT32[1]} "
                             f"(an fmi2Integer is 32 bits) ({type_}) but was {_shown(value)}")
    return value


def _finite(value) -> bool:
    """Whether the number ``value`` is finite as a double (an ``int`` such as ``10**400``
    is not: it has no double)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def positive(name: str, value, unit: str = "") -> float:
    """``value`` as a float if it is a finite number > 0 (an ``int`` or ``float``, not a
    ``bool``), else a `UsageError` naming it, its unit and the value: the one check of a
    step, a duration, a speed, a tolerance, wherever they enter."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not _finite(value) or not value > 0:
        raise UsageError(f"{name} must be a finite number > 0{' ' + unit if unit else ''} "
                         f"but was {_shown(value)}")
    return float(value)


def finite(name: str, value, unit: str = "") -> float:
    """``value`` as a float if it is a finite number (an ``int`` or ``float``, not a
    ``bool``), else a `UsageError` naming it, its unit and the value (a start time)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not _finite(value):
        raise UsageError(f"{name} must be a finite number{' [' + unit + ']' if unit else ''} "
                         f"but was {_shown(value)}")
    return float(value)
