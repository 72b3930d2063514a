"""The FMI 2.0.4 rules on a model description's identifier, names, causality, variability and
initial, start values, value references, types, units, ranges and default experiment
(§2.2.2-§2.2.7, §2.2.9, §4.3.1), one function per check: ``(problems, message when there
are none)``. One reason to change: how these rules are read from the standard.
"""
from __future__ import annotations

import collections
import math
import re
from typing import Dict, List, Optional

from cosim.validation.experiment import DEFAULT_STEP, DEFAULT_STOP
from cosim.validation.model import ALLOWED_INITIAL, Model, Var, as_float, as_int, unit_of


#: why a combination is not allowed (§2.2.7, the notes (a) to (e))
_WHY_NOT = {
    "a": "constant parameters, calculated parameters and inputs make no sense: they are set "
         "from the environment, a constant always has its value",
    "b": "parameters and calculated parameters do not depend on time",
    "c": "an independent variable can only be continuous",
    "d": "a fixed or tunable input is a parameter: define a parameter",
    "e": "a fixed or tunable output is a calculated parameter: define a calculatedParameter"}


def _why_not(causality: str, variability: str) -> str:
    if causality == "independent":
        return _WHY_NOT["c"]
    if variability == "constant" and causality in ("parameter", "calculatedParameter", "input"):
        return _WHY_NOT["a"]
    if variability in ("discrete", "continuous") and causality in ("parameter",
                                                                    "calculatedParameter"):
        return _WHY_NOT["b"]
    if causality == "input":
        return _WHY_NOT["d"]
    if causality == "output":
        return _WHY_NOT["e"]
    return "not among the allowed combinations"


_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_QCHAR = r"[A-Za-z0-9_!#$%&()*+,\-./:;<>=?@\[\]^{}|~ ]"
_ESCAPE = r"\\['\"?\\abfnrtv]"
_BNAME = rf"(?:[A-Za-z_][A-Za-z0-9_]*|'(?:{_QCHAR}|{_ESCAPE})+')"
_INDICES = r"(?:\[[0-9]+(?:,[0-9]+)*\])"
_IDENT = rf"{_BNAME}{_INDICES}?(?:\.{_BNAME}{_INDICES}?)*"

#: §2.2.9, variableNamingConvention = "structured"
STRUCTURED_NAME = re.compile(rf"(?:{_IDENT}|der\({_IDENT}(?:,[0-9]+)?\))\Z")


def check_model_identifier(m: Model):
    """The check "model identifier": ``(problems, message when there are none)``."""
    mid = (m.cs or {}).get("modelIdentifier")
    if mid is None:
        return ["CoSimulation has no modelIdentifier"], ""
    if not _C_IDENTIFIER.match(mid):
        return [f"modelIdentifier {mid!r} is not a valid C identifier (letters, digits and "
                "_, not starting with a digit)"], ""
    return [], f"{mid}: a valid C identifier"


def check_names(m: Model):
    """The check "variable names": ``(problems, message when there are none)``."""
    problems = []
    seen: Dict[str, Var] = {}
    for v in m.variables:
        if not v.name.strip():
            problems.append(f"variable {v.index} (line {v.line}) has an empty name")
            continue
        if v.name in seen:
            problems.append(f"{v.where()}: the name is also used by the variable in line "
                            f"{seen[v.name].line} (names must be unique)")
        seen.setdefault(v.name, v)
        if m.naming == "structured":
            if not STRUCTURED_NAME.match(v.name):
                problems.append(f"{v.where()}: not a name of variableNamingConvention="
                                "\"structured\" (§2.2.9: identifiers of letters, digits and _ "
                                "or 'quoted', separated by \".\", optional [indices], "
                                "der(...))")
        elif any(c in v.name for c in "\r\n\t"):
            problems.append(f"{v.where()}: a flat name must not contain CR, LF or TAB")
    n = len(m.variables)
    return problems, f"{n} unique name{'s' if n != 1 else ''}, naming convention {m.naming}"


def check_causality(m: Model):
    """The check "causality and variability": ``(problems, message when there are none)``."""
    problems = []
    independent = [v for v in m.variables if v.causality == "independent"]
    for v in m.variables:
        if v.kind is None:
            continue  # the schema check reports a missing type element
        klass = v.combination()
        if v.kind != "Real" and v.variability == "continuous":
            explicit = "variability" in v.sv_attrs
            problems.append(f"{v.where()}: a {v.kind} variable with variability=\"continuous\""
                            + ("" if explicit else " (the default when variability is "
                               "missing)") + "; only Real variables can be continuous")
        if klass is None:
            why = _why_not(v.causality, v.variability)
            problems.append(f"{v.where()}: causality=\"{v.causality}\" with variability="
                            f"\"{v.variability}\" is not allowed ({why})")
        elif v.initial is not None and v.initial not in ALLOWED_INITIAL[klass]:
            allowed = sorted(ALLOWED_INITIAL[klass])
            problems.append(f"{v.where()}: initial=\"{v.initial}\" is not allowed for causality="
                            f"\"{v.causality}\", variability=\"{v.variability}\" ("
                            + (f"allowed: {', '.join(allowed)}" if allowed else
                               "initial must not be given") + ")")
        if "canHandleMultipleSetPerTimeInstant" in v.sv_attrs:
            if not m.me:
                problems.append(f"{v.where()}: canHandleMultipleSetPerTimeInstant is present in "
                                "a co-simulation-only FMU (it must not be)")
            elif v.causality != "input":
                problems.append(f"{v.where()}: canHandleMultipleSetPerTimeInstant on a variable "
                                "that is not an input")
        if "reinit" in v.attrs:
            if not m.me:
                problems.append(f"{v.where()}: reinit is present in a co-simulation-only FMU "
                                "(it must not be)")
            elif v.attrs.get("reinit") in ("true", "1") and v.variability != "continuous":
                problems.append(f"{v.where()}: reinit on a variable that is not a "
                                "continuous-time state")
    if len(independent) > 1:
        problems.append("more than one independent variable: "
                        + ", ".join(v.where() for v in independent))
    for v in independent:
        if v.kind not in (None, "Real"):
            problems.append(f"{v.where()}: the independent variable must be Real, not {v.kind}")
    n = len(m.variables)
    return problems, f"{n} variable{'s' if n != 1 else ''}: every combination allowed"


def check_starts(m: Model):
    """The check "start values": ``(problems, message when there are none)``."""
    problems = []
    for v in m.variables:
        if v.kind is None or v.combination() is None:
            continue  # reported by the schema or causality checks
        init = v.effective_initial()
        has = "start" in v.attrs
        if not has and (init in ("exact", "approx") or v.causality == "input"):
            why = "causality=\"input\"" if v.causality == "input" else f"initial=\"{init}\"" + (
                "" if v.initial else " (the default for its causality and variability)")
            problems.append(f"{v.where()}: no start value, but {why} requires one")
        if has and (init == "calculated" or v.causality == "independent"):
            why = "causality=\"independent\"" if v.causality == "independent" else \
                "initial=\"calculated\"" + ("" if v.initial else
                                             " (the default for its causality and variability)")
            problems.append(f"{v.where()}: start=\"{v.attrs['start']}\" is given, but {why} "
                            "does not allow one")
    return problems, "every variable that needs a start value has one, no other has"


def check_value_references(m: Model):
    """The check "value references": ``(problems, message when there are none)``."""
    problems = []
    sets: Dict[tuple, List[Var]] = collections.defaultdict(list)
    for v in m.variables:
        if v.vr is not None and v.kind is not None:
            sets[(v.base, v.vr)].append(v)
    aliases = 0
    for (base, vr), vs in sets.items():
        if len(vs) < 2:
            continue
        aliases += len(vs) - 1
        names = ", ".join(f'"{v.name}" ({v.causality}, line {v.line})' for v in vs)
        head = f"{base} value reference {vr} is shared by {names}"
        settable = [v for v in vs if v.settable()]
        if len(settable) > 1 or (settable and any(v.causality == "independent" for v in vs)):
            problems.append(f"{head}: variables that can be set with fmi2SetXXX ("
                            + ", ".join(v.name for v in settable) + ") cannot be aliases")
        starts = [v for v in vs if v.variability != "constant" and "start" in v.attrs]
        if len(starts) > 1:
            problems.append(f"{head}: variables of one type with one value reference are "
                            f"aliases of one value, and at most one variable of an alias set "
                            f"may have a start value, but {len(starts)} do")
        constants = [v for v in vs if v.variability == "constant"]
        if constants and len(constants) != len(vs):
            problems.append(f"{head}: a constant can only be an alias of constants")
        elif constants and len({v.attrs.get("start") for v in constants}) > 1:
            problems.append(f"{head}: aliased constants must have identical start values")
        if base == "Real":
            units = {unit_of(m, v) for v in vs}
            if len(units) > 1:
                problems.append(f"{head}: the variables of an alias set must have the same unit "
                                f"(or none), not {', '.join(sorted(map(str, units)))}")
    if aliases:
        return problems, f"{aliases} alias variable{'s' if aliases != 1 else ''}, every alias " \
                         "set consistent"
    return problems, "no two variables of one type share a value reference"


def check_types(m: Model):
    """The check "types": ``(problems, message when there are none)``."""
    problems = []
    for name, line in m.duplicate_types:
        problems.append(f"SimpleType \"{name}\" (line {line}) is defined twice")
    names = {v.name for v in m.variables}
    for t in m.types.values():
        if t.name in names:
            problems.append(f"SimpleType \"{t.name}\" (line {t.line}) has the name of a variable")
        if t.kind == "Enumeration":
            values: Dict[Optional[int], str] = {}
            item_names = set()
            for item, value, line in t.items:
                if value in values:
                    problems.append(f"Enumeration \"{t.name}\": items \"{values[value]}\" and "
                                    f"\"{item}\" (line {line}) have the same value {value}")
                values.setdefault(value, item)
                if item in item_names:
                    problems.append(f"Enumeration \"{t.name}\": item name \"{item}\" (line "
                                    f"{line}) is used twice")
                item_names.add(item)
    for v in m.variables:
        dt = v.attrs.get("declaredType")
        if dt is None:
            if v.kind == "Enumeration":
                problems.append(f"{v.where()}: an Enumeration variable needs a declaredType")
            continue
        t = m.types.get(dt)
        if t is None:
            problems.append(f"{v.where()}: declaredType \"{dt}\" is not defined under "
                            "TypeDefinitions")
        elif t.kind != v.kind:
            problems.append(f"{v.where()}: declaredType \"{dt}\" is a {t.kind} type, the "
                            f"variable is {v.kind}")
    return problems, f"{len(m.types)} type definition{'s' if len(m.types) != 1 else ''}, " \
                     "every declaredType defined and of the variable's type"


def check_units(m: Model):
    """The check "units": ``(problems, message when there are none)``."""
    problems = []
    for name, line in m.duplicate_units:
        problems.append(f"Unit \"{name}\" (line {line}) is defined twice")
    for u in m.units.values():
        for d in u.duplicate_display:
            problems.append(f"Unit \"{u.name}\" (line {u.line}): DisplayUnit \"{d}\" is "
                            "defined twice")

    def check(where: str, unit: Optional[str], display: Optional[str]):
        if unit is not None and unit not in m.units:
            problems.append(f"{where}: unit \"{unit}\" is not defined under UnitDefinitions")
        if display is not None and unit is None:
            problems.append(f"{where}: displayUnit \"{display}\" without a unit")

    for t in m.types.values():
        if t.kind == "Real":
            check(f"SimpleType \"{t.name}\" (line {t.line})", t.attrs.get("unit"),
                  t.attrs.get("displayUnit"))
    for v in m.variables:
        if v.kind == "Real":
            unit = v.attr("unit")
            if "unit" in v.attrs or "displayUnit" in v.attrs:
                check(v.where(), unit, v.attrs.get("displayUnit"))
    n = len(m.units)
    return problems, f"{n} unit{'s' if n != 1 else ''} defined, every unit used is defined"


def check_display_units(m: Model):
    """The check "display units": ``(problems, message when there are none)``."""
    problems = []
    for u in m.units.values():
        if u.base is not None and u.factor == 0:
            problems.append(f"Unit \"{u.name}\" (line {u.line}): BaseUnit factor 0")
        for d, (factor, _offset, line) in u.display.items():
            if factor == 0:
                problems.append(f"Unit \"{u.name}\": DisplayUnit \"{d}\" (line {line}) has "
                                "factor 0")
    for v in m.variables:
        if v.kind != "Real":
            continue
        display, unit = v.attr("displayUnit"), v.attr("unit")
        if display is not None and unit in m.units and display not in m.units[unit].display:
            problems.append(f"{v.where()}: displayUnit \"{display}\" is not a DisplayUnit of "
                            f"\"{unit}\" (an importer ignores it)")
    return problems, "every displayUnit defined, every conversion factor non-zero"


def check_missing_units(m: Model):
    """The check "missing units": ``(problems, message when there are none)``."""
    missing = [v for v in m.variables if v.kind == "Real" and v.attr("unit") is None
               and v.causality in ("input", "output", "parameter", "calculatedParameter")]
    problems = [f"{v.where()} ({v.causality}) has no unit (allowed; an importer cannot "
                "check or convert it)" for v in missing]
    return problems, "every Real input, output and parameter has a unit"


def check_ranges(m: Model):
    """The check "ranges": ``(problems, message when there are none)``."""
    problems = []
    for t in m.types.values():
        if t.kind in ("Real", "Integer", "Enumeration"):
            lo, hi = as_float(t.attrs.get("min")), as_float(t.attrs.get("max"))
            if lo is not None and hi is not None and lo > hi:
                problems.append(f"SimpleType \"{t.name}\" (line {t.line}): min={t.attrs['min']} "
                                f"> max={t.attrs['max']}")
    for v in m.variables:
        if v.kind not in ("Real", "Integer", "Enumeration"):
            continue
        lo_t, hi_t = v.attr("min"), v.attr("max")
        lo, hi = as_float(lo_t), as_float(hi_t)
        if lo is not None and hi is not None and lo > hi:
            problems.append(f"{v.where()}: min={lo_t} > max={hi_t}")
            continue
        start = as_float(v.attrs.get("start"))
        if start is not None:
            if lo is not None and start < lo:
                problems.append(f"{v.where()}: start={v.attrs['start']} < min={lo_t}")
            if hi is not None and start > hi:
                problems.append(f"{v.where()}: start={v.attrs['start']} > max={hi_t}")
        items = v.items()
        if items is not None and "start" in v.attrs:
            values = {value for _, value, _ in items}
            if as_int(v.attrs["start"]) not in values:
                problems.append(f"{v.where()}: start={v.attrs['start']} is no item of "
                                f"Enumeration \"{v.declared.name}\" (items: "
                                + ", ".join(f"{n}={val}" for n, val, _ in items) + ")")
    return problems, "every min <= max, every start value within its range and an item where " \
                     "it must be"


def check_experiment(m: Model):
    """The check "default experiment": ``(problems, message when there are none)``."""
    de = m.experiment
    if de is None:
        return [], f"no DefaultExperiment (the simulation uses startTime 0, stopTime " \
                   f"{DEFAULT_STOP:g} s, stepSize {DEFAULT_STEP:g} s)"
    problems = []
    start, stop = as_float(de.get("startTime")), as_float(de.get("stopTime"))
    step, tol = as_float(de.get("stepSize")), as_float(de.get("tolerance"))
    for key, value in (("startTime", start), ("stopTime", stop)):
        if value is not None and not math.isfinite(value):
            problems.append(f"{key}={de[key]} is not finite")
    if start is not None and stop is not None and not stop > start:
        problems.append(f"stopTime={de['stopTime']} is not after startTime={de['startTime']}")
    if step is not None and not (step > 0 and math.isfinite(step)):
        problems.append(f"stepSize={de['stepSize']} is not > 0")
    if tol is not None and not (tol > 0 and math.isfinite(tol)):
        problems.append(f"tolerance={de['tolerance']} is not > 0")
    return problems, ", ".join(f"{k}={v}" for k, v in de.items()) or "empty DefaultExperiment"
