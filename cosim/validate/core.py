"""``mr-cosim validate PATH...``: a compliance checker for FMI 2.0 co-simulation FMUs and
SSP 1.0 files, ours or anybody's, for CI pipelines.

Every check has a **severity** taken from the standard and a **reference** that quotes the
section it rests on (FMI 2.0.4; for SSP the normative SSP 1.0 schemas):

- ``error``: the standard requires it of the FMU, its archive, its schema or its XML
  rules ("shall", "must");
- ``warning``: robustness the standard does not require (refusing a call that the
  importer was not allowed to make, fmi2Fatal where fmi2Error would do, a parameter among
  the dependencies of an output);
- ``info``: facts (capabilities, platforms, missing units, a run the FMU ended itself);
  an info check never fails a file, not even under ``strict``.

A check's ``status`` is ``pass``, ``fail`` or ``skip``; a file passes when no check of
severity error failed (``strict``: and no warning). `SEVERITIES` lists every check.

For an FMU, first what can be read without loading its binary (the model description
checks cover what the FMU Compliance Checker's XML parser, FMI Library 2.0.3, rejects,
and more), then, in a child process (`cosim.validate.child`), the FMU at work: the
default experiment from ``startTime`` to ``stopTime`` with its ``stepSize`` (1 s and
1 ms where it has none), as the FMU Compliance Checker simulates, plus the state,
reset, instance and probing checks. A crash of the FMU or a hang becomes a failed check;
after a crash the remaining groups run in a new child process.

An SSP (``.ssp`` archive, a folder with ``SystemStructure.ssd``, or an ``.ssd``): the
schemas and semantics of its SSDs and SSVs against its FMUs, then every distinct FMU it
references, listed as a file of its own (``<ssp>!/<path in the SSP>``).

Python::

    from cosim.validate.core import validate
    report = validate(["fmus/FullVehicle.ssp", "other.fmu"], strict=False)
    report["passed"], report["files"][0]["checks"]

``report`` is what ``--json`` prints: ``{"files": [{"path", "kind": "fmu"|"ssp",
"passed", "errors", "warnings", "checks": [{"name", "status", "severity", "reference",
"message", "seconds"}]}], "passed", "strict", "errors", "warnings", "tool_errors"}``
(``tool_errors``: what the checker itself could not do, such as writing an output CSV;
never an FMU's error, and ``mr-cosim validate`` exits 3 for it).
"""
from __future__ import annotations

import argparse
import collections
import csv
import io
import json
import math
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Tuple
from urllib.parse import unquote, urlparse
from xml.sax.saxutils import escape as _xml_escape, quoteattr as _xml_attr

from cosim.errors import ToolError, UsageError
from cosim.engine.names import did_you_mean
from cosim.validate.child import (CHECKS as BEHAVIOUR_SEVERITIES, GROUPS,
                                  MULTI_INSTANCE_GROUPS, PROBE_GROUPS)

__all__ = ["validate", "check_fmu", "check_ssp", "format_file", "format_summary",
           "write_junit", "junit_xml", "severity_table", "add_parser", "main", "UsageError",
           "STATIC_CHECKS", "BEHAVIOUR_CHECKS", "DERIVED_CHECKS", "FMU_CHECKS", "SSP_CHECKS",
           "SEVERITIES"]

#: Prefix of the temporary folders the child processes extract FMUs into.
TEMP_PREFIX = "mrsc_validate_"
DEFAULT_TIMEOUT = 60.0          # s per check
DEFAULT_FILE_TIMEOUT = 600.0    # s per file
DEFAULT_STOP = 1.0              # s after startTime, where DefaultExperiment has no stopTime
DEFAULT_STEP = 1e-3             # s, where DefaultExperiment has no stepSize
SHORT_STEPS = 50                # steps of the compared runs (reset, state, instances, ...)


# UsageError (cosim.errors): bad command-line input, a missing path, one that is neither
# an FMU nor an SSP, an option out of range, an output that cannot be written (exit code 2).


# --------------------------------------------------------------------------- severities

_STATIC: Dict[str, Tuple[str, str]] = {
    "archive": (
        "error", "FMI 2.0.4 §2.3: a ZIP file with extension \".fmu\" holding "
        "modelDescription.xml; compression 0 (store) or 8 (deflate), no encryption, "
        "\"version needed to extract\" at most 2.0, no links, \"/\" as path separator"),
    "schema": (
        "error", "FMI 2.0.4 §2.2: modelDescription.xml is defined by the schema "
        "fmi2ModelDescription.xsd (validated with the 2.0.4 schema files that fmpy ships)"),
    "co-simulation interface": (
        "error", "FMI 2.0.4 §2.2.1: fmiVersion=\"2.0\"; §4.3.1: a co-simulation FMU has a "
        "CoSimulation element"),
    "model identifier": (
        "error", "FMI 2.0.4 §4.3.1: modelIdentifier is a \"short class name according to C "
        "syntax\", also the name of the shared library (§2.1.1)"),
    "variable names": (
        "error", "FMI 2.0.4 §2.2.7: name is \"the full, unique name of the variable\"; "
        "§2.2.9: \"The names must be unique, non-empty strings\", flat names without CR, LF, "
        "TAB, structured names in the EBNF of §2.2.9"),
    "causality and variability": (
        "error", "FMI 2.0.4 §2.2.7: the allowed combinations of causality, variability and "
        "initial (the tables of §2.2.7); only Real can be \"continuous\"; at most one "
        "\"independent\" variable, of type Real; canHandleMultipleSetPerTimeInstant and "
        "reinit must not be present in a co-simulation-only FMU"),
    "start values": (
        "error", "FMI 2.0.4 §2.2.7: \"If initial = exact or approx, or causality = input, a "
        "start value must be provided. If initial = calculated, or causality = independent, "
        "it is not allowed to provide a start value\""),
    "value references": (
        "error", "FMI 2.0.4 §2.2.7 (alias variables): two variables that can both be set "
        "cannot be aliases; at most one variable of an alias set with variability != "
        "constant can have a start attribute; constants are aliases of constants only, with "
        "identical start values; all variables of a set have the same unit"),
    "types": (
        "error", "FMI 2.0.4 §2.2.3: SimpleType names unique and different from all variable "
        "names; Enumeration item values unique; §2.2.7: declaredType names a SimpleType of "
        "the same base type, required for Enumeration"),
    "units": (
        "error", "FMI 2.0.4 §2.2.2: Unit and DisplayUnit names unique; §2.2.3: a unit must be "
        "defined under UnitDefinitions; \"It is an error if displayUnit is defined ... but "
        "unit is not, or unit is not defined under <UnitDefinitions><Unit>\""),
    "display units": (
        "warning", "FMI 2.0.4 §2.2.3: a displayUnit not defined under its Unit \"is "
        "ignored\" (the FMU Compliance Checker rejects the XML); §2.2.2: a conversion factor "
        "of 0 converts nothing (FMI Library rejects it)"),
    "missing units": (
        "info", "FMI 2.0.4 §2.2.2, §2.2.3: units are optional (the unit attribute and the "
        "UnitDefinitions element may be left out); without them an importer can neither "
        "check nor convert connections"),
    "ranges": (
        "error", "FMI 2.0.4 §2.2.3: min and max bound every value of the variable (value >= "
        "min, value <= max), the start value included (§2.2.7); the value of an Enumeration "
        "is one of its Items"),
    "derivatives": (
        "error", "FMI 2.0.4 §2.2.7: derivative is the index of another Real variable (1 to "
        "the number of variables); §2.2.8: every variable listed under Derivatives has "
        "derivative; a continuous-time state has causality local or output"),
    "model structure": (
        "error", "FMI 2.0.4 §2.2.8: Unknown indices between 1 and the number of variables; "
        "Outputs lists every output once; dependencies are Knowns (or parameters, see "
        "\"dependencies on parameters\"), in ascending order; dependenciesKind only with "
        "dependencies and as many entries, in InitialUnknowns only \"dependent\" or "
        "\"constant\""),
    "dependencies on parameters": (
        "info", "FMI 2.0.4 §2.2.8 (fmi2VariableDependency.xsd), Outputs and Derivatives: "
        "\"Dependency of scalar Unknown from Knowns in Continuous-Time and Event Mode "
        "(ModelExchange), and at Communication Points (CoSimulation) ... The Knowns are "
        "\"inputs\", \"continuous states\" and \"independent variable\"\"; a parameter is "
        "none of them, but it is constant while the FMU steps, so the list is wider than "
        "the standard defines and misleads no importer (the Reference FMUs' BouncingBall "
        "lists its parameter g); InitialUnknowns: \"The Knowns are \"inputs\", \"variables "
        "with initial=exact\", and \"independent variable\"\", so a parameter with "
        "initial=exact is a Known there and passes"),
    "initial unknowns": (
        "error", "FMI 2.0.4 §2.2.8: InitialUnknowns lists initial unknowns only (outputs and "
        "continuous-time states or derivatives with initial approx or calculated, "
        "calculatedParameters); \"The resulting list is not allowed to have duplicates\"; "
        "\"The Unknowns in this list must be ordered according to their ScalarVariable "
        "index\""),
    "initial unknowns complete": (
        "warning", "FMI 2.0.4 §2.2.8: the list \"consists of all variables with (1) causality "
        "= output and (initial = approx or calculated), (2) causality = calculatedParameter "
        "and (3) all continuous-time states and all state derivatives ... with initial = "
        "approx or calculated\" (a description, no \"must\"; the schema makes the element "
        "optional); outputs stay readable in Initialization Mode (§4.2.4), but the importer "
        "does not learn their dependencies"),
    "default experiment": (
        "warning", "FMI 2.0.4 §2.2.5: DefaultExperiment gives \"meaningful\" defaults; "
        "stopTime after startTime, stepSize and tolerance > 0"),
    "implementation": (
        "error", "FMI 2.0.4 §2.3: \"The FMU must be distributed with at least one "
        "implementation\": sources/ or binaries/<platform>/<modelIdentifier>.<dll|so|dylib>"),
    "platforms": (
        "info", "FMI 2.0.4 §2.3: the binaries/ folders and sources/ in the FMU"),
    "container platforms": (
        "error", "FMI 2.0.4 §2.3: binaries/<platform> holds the FMU's implementation for that "
        "platform; a container FMU (fmpy's, resources/container.json) implements a platform "
        "only if every FMU it holds has a binary for it"),
    "capabilities": (
        "info", "FMI 2.0.4 §4.3.1: the capability flags of CoSimulation"),
    "binary for this platform": (
        "warning", "FMI 2.0.4 §2.3: binaries are optional per platform; without one for this "
        "machine the FMU is not run here"),
}

_DERIVED: Dict[str, Tuple[str, str]] = {
    "fmi2Error, not fmi2Fatal": (
        "warning", "FMI 2.0.4 §2.1.3: fmi2Fatal means \"the model computations are "
        "irreparably corrupted for all FMU instances\" and no function may be called again; "
        "a refused call needs only fmi2Error, after which \"other FMU instances are not "
        "affected\""),
    "logger": (
        "error", "FMI 2.0.4 §2.1.5: the logger gets the componentEnvironment given to "
        "fmi2Instantiate and the instanceName of the instance; categories are those of "
        "LogCategories (NULL if there are none); §2.1.2: an fmi2String input the FMU uses "
        "later must be copied"),
}

_SSP: Dict[str, Tuple[str, str]] = {
    "archive": (
        "error", "SSP 1.0: an .ssp is a ZIP archive with SystemStructure.ssd at its root"),
    "SSD schema": (
        "error", "SSP 1.0 SystemStructureDescription.xsd (normative; the copy fmpy ships): "
        "every .ssd of the SSP"),
    "SSV schema": (
        "error", "SSP 1.0 SystemStructureParameterValues.xsd: every .ssv the SSDs bind and "
        "every .ssv under resources/"),
    "components": (
        "error", "SSP 1.0 SystemStructureDescription.xsd: an element name \"shall be unique "
        "within the directly enclosing system\"; source is a URI relative to the SSD "
        "(\"mandatory\" inside an SSP); an implementation that is requested must be present "
        "in the FMU"),
    "connectors": (
        "error", "SSP 1.0 SystemStructureDescription.xsd, Connectors: \"For components the "
        "set of connectors must match variable/ports of the underlying component "
        "implementation ... by name\"; kind \"must match\" the causality (FMI 2.0); a unit "
        "\"must reference one of the unit definitions provided in the Units element\""),
    "connections": (
        "error", "SSP 1.0 SystemStructureDescription.xsd, Connection: start and end name "
        "connectors of the element or system (declared, since \"those connectors must be "
        "present which are referenced in connections\"); data flows from an output to an "
        "input of the same type and dimension; one connection per input"),
    "parameter bindings": (
        "error", "SSP 1.0 ParameterBinding: the source exists; a parameter name \"must be "
        "unique within the parameter set\", its unit must be defined in the Units of its "
        "file; its type and value must fit the FMU variable (FMI 2.0.4 §2.2.3 min/max, "
        "§2.2.7: only variables with variability != constant and initial exact or approx, "
        "or inputs, can be set)"),
    "unmatched parameters": (
        "warning", "SSP 1.0 ParameterBinding: parameter names with no matching variable \"are "
        "ignored\" (usually a typo)"),
    "unit conversions": (
        "warning", "SSP 1.0 Connection/@suppressUnitConversion, ParameterBinding: values of "
        "one dimension in different units are converted by the importer; many importers "
        "(mr-cosim run among them) do not convert"),
    "unconnected inputs": (
        "info", "FMI 2.0.4 §2.2.7: an input that is not set keeps its start value"),
    "mr-cosim run": (
        "info", "this project's master (cosim.engine.ssp.open_system, check_system): whether "
        "mr-cosim run can run the system"),
}

STATIC_CHECKS = tuple(_STATIC)
BEHAVIOUR_CHECKS = tuple(name for checks in GROUPS.values() for name in checks)
DERIVED_CHECKS = tuple(_DERIVED)
FMU_CHECKS = STATIC_CHECKS + BEHAVIOUR_CHECKS + DERIVED_CHECKS
SSP_CHECKS = tuple(_SSP)
#: ``{"fmu": {check: (severity, reference)}, "ssp": {...}}`` (an SSP also gets one check
#: ``FMU <path>`` per FMU, severity error: the FMU has no error)
SEVERITIES = {"fmu": {**_STATIC, **BEHAVIOUR_SEVERITIES, **_DERIVED}, "ssp": dict(_SSP)}
assert len(SEVERITIES["fmu"]) == len(FMU_CHECKS), "check names must be unique"
_FMU_OF_SSP = ("error", "the FMU's own checks: no error")


def _check(kind: str, name: str, status: str, message: str, seconds: float = 0.0) -> dict:
    severity, reference = (SEVERITIES[kind].get(name) or _FMU_OF_SSP)
    return {"name": name, "status": status, "severity": severity, "reference": reference,
            "message": message, "seconds": round(seconds, 6)}


def _counts(checks: List[dict]) -> Tuple[int, int]:
    errors = sum(c["status"] == "fail" and c["severity"] == "error" for c in checks)
    warnings = sum(c["status"] == "fail" and c["severity"] == "warning" for c in checks)
    return errors, warnings


def _entry(path: str, kind: str, checks: List[dict], strict: bool, **extra) -> dict:
    errors, warnings = _counts(checks)
    return {"path": path, "kind": kind, "passed": not errors and not (strict and warnings),
            "errors": errors, "warnings": warnings, "checks": checks, **extra}


def _listing(problems: List[str], limit: int = 25) -> str:
    n = len(problems)
    head = f"{n} problem{'s' if n != 1 else ''}:"
    shown = problems[:limit]
    more = [f"... and {n - limit} more"] if n > limit else []
    return "\n".join([head] + shown + more)


class _Checks:
    """Collects the checks of one file, in order, timing each."""

    def __init__(self, kind: str):
        self.kind = kind
        self.items: List[dict] = []

    def add(self, name: str, status: str, message: str, seconds: float = 0.0) -> dict:
        c = _check(self.kind, name, status, message, seconds)
        self.items.append(c)
        return c

    def run(self, name: str, fn: Callable[[], Tuple[List[str], str]]) -> dict:
        """``fn`` returns (problems, message when there are none); problems fail the check.
        An exception in a check is a failure that names it (a checker bug, or a file that
        breaks an assumption)."""
        t = time.perf_counter()
        try:
            problems, ok = fn()
        except Exception as e:  # a finding, not a crash of the checker
            problems, ok = [f"the check itself failed: {type(e).__name__}: {e}"], ""
        seconds = time.perf_counter() - t
        if problems:
            return self.add(name, "fail", _listing(problems), seconds)
        return self.add(name, "pass", ok, seconds)

    def skip(self, names: Iterable[str], reason: str) -> None:
        for n in names:
            self.add(n, "skip", f"not run: {reason}")


# --------------------------------------------------------------------------- kinds


def _kind(path: Path) -> str:
    """"fmu" or "ssp"; UsageError for a missing path or one that is neither."""
    if not path.exists():
        raise UsageError(f"no such file: {path}")
    if path.is_dir():
        if (path / "SystemStructure.ssd").is_file():
            return "ssp"
        raise UsageError(f"{path} is a folder without SystemStructure.ssd (neither an FMU "
                         "nor an SSP)")
    from cosim.engine.inputs import regular_file
    regular_file(path, "an FMU or SSP")  # not a device, a pipe, stdin: their end is unknown
    suffix = path.suffix.lower()
    if suffix == ".fmu":
        return "fmu"
    if suffix in (".ssp", ".ssd"):
        return "ssp"
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        if "modelDescription.xml" in names:
            return "fmu"
        if "SystemStructure.ssd" in names:
            return "ssp"
    raise UsageError(f"{path} is neither an FMU (.fmu) nor an SSP (.ssp, .ssd, or a folder "
                     "with SystemStructure.ssd)")


# --------------------------------------------------------------------------- the XML model

_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
#: allowed (causality, variability) and the class of the initial tables of §2.2.7
_COMBINATION = {
    ("parameter", "fixed"): "A", ("parameter", "tunable"): "A",
    ("calculatedParameter", "fixed"): "B", ("calculatedParameter", "tunable"): "B",
    ("input", "discrete"): "D", ("input", "continuous"): "D",
    ("output", "constant"): "A", ("output", "discrete"): "C", ("output", "continuous"): "C",
    ("local", "constant"): "A", ("local", "fixed"): "B", ("local", "tunable"): "B",
    ("local", "discrete"): "C", ("local", "continuous"): "C",
    ("independent", "continuous"): "E"}
_DEFAULT_INITIAL = {"A": "exact", "B": "calculated", "C": "calculated", "D": None, "E": None}
_ALLOWED_INITIAL = {"A": {"exact"}, "B": {"approx", "calculated"},
                    "C": {"exact", "approx", "calculated"}, "D": set(), "E": set()}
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


def _num(text: Optional[str]) -> Optional[float]:
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        return None


def _int(text: Optional[str]) -> Optional[int]:
    if text is None:
        return None
    try:
        return int(text.strip())
    except ValueError:
        return None


@dataclass
class _Unit:
    name: str
    line: int
    base: Optional[tuple]  # exponents of _BASE_UNITS, or None without BaseUnit
    factor: float = 1.0
    offset: float = 0.0
    display: Dict[str, Tuple[float, float, int]] = field(default_factory=dict)
    duplicate_display: List[str] = field(default_factory=list)


@dataclass
class _SimpleType:
    name: str
    line: int
    kind: Optional[str]
    attrs: dict
    items: List[Tuple[str, Optional[int], int]] = field(default_factory=list)


@dataclass
class _Var:
    index: int
    line: int
    name: str
    vr: Optional[int]
    causality: str
    variability: str
    initial: Optional[str]  # as written
    kind: Optional[str]     # Real, Integer, ...
    attrs: dict             # attributes of the type element
    sv_attrs: dict          # attributes of ScalarVariable
    declared: Optional[_SimpleType] = None

    def where(self) -> str:
        return f'"{self.name}" (line {self.line})'

    @property
    def base(self) -> str:
        return "Integer" if self.kind == "Enumeration" else (self.kind or "?")

    def combination(self) -> Optional[str]:
        return _COMBINATION.get((self.causality, self.variability))

    def effective_initial(self) -> Optional[str]:
        """initial as written or its default (§2.2.7); None for inputs, the independent
        variable and illegal combinations."""
        klass = self.combination()
        if klass is None:
            return None
        if self.initial is not None and self.initial in _ALLOWED_INITIAL[klass]:
            return self.initial
        return _DEFAULT_INITIAL[klass]

    def attr(self, name: str) -> Optional[str]:
        """An attribute of the type element, else of its declaredType."""
        if name in self.attrs:
            return self.attrs[name]
        if self.declared is not None and self.declared.kind == self.kind:
            return self.declared.attrs.get(name)
        return None

    def settable(self) -> bool:
        """Can be set with fmi2SetXXX before or during initialisation (§2.2.7)."""
        if self.causality == "input":
            return True
        return self.variability != "constant" and self.effective_initial() in ("exact",
                                                                               "approx")

    def items(self) -> Optional[List[Tuple[str, Optional[int], int]]]:
        if self.kind == "Enumeration" and self.declared is not None \
                and self.declared.kind == "Enumeration":
            return self.declared.items
        return None


@dataclass
class _Unknown:
    list_name: str
    line: int
    index_text: Optional[str]
    deps_text: Optional[str]
    kinds_text: Optional[str]


@dataclass
class _Model:
    root: object
    version: str
    naming: str
    cs: Optional[dict]
    me: bool
    variables: List[_Var]
    units: Dict[str, _Unit]
    duplicate_units: List[Tuple[str, int]]
    types: Dict[str, _SimpleType]
    duplicate_types: List[Tuple[str, int]]
    unknowns: Dict[str, Optional[List[_Unknown]]]
    experiment: Optional[dict]
    categories: List[str]

    def var(self, index: int) -> Optional[_Var]:
        return self.variables[index - 1] if 1 <= index <= len(self.variables) else None

    @property
    def by_name(self) -> Dict[str, _Var]:
        return {v.name: v for v in self.variables}


def _local(tag) -> str:
    return tag.split("}")[-1] if isinstance(tag, str) else ""


def _parse_model(root) -> _Model:
    """The parts of modelDescription.xml the checks need, read leniently (the schema check
    reports what is malformed)."""
    units: Dict[str, _Unit] = {}
    duplicate_units = []
    for u in root.iterfind("UnitDefinitions/Unit"):
        name = u.get("name", "")
        b = u.find("BaseUnit")
        base = factor = offset = None
        if b is not None:
            base = tuple(_int(b.get(k, "0")) or 0 for k in _BASE_UNITS)
            factor = _num(b.get("factor", "1"))
            offset = _num(b.get("offset", "0"))
        unit = _Unit(name, u.sourceline, base, 1.0 if factor is None else factor,
                     0.0 if offset is None else offset)
        for d in u.iterfind("DisplayUnit"):
            dn = d.get("name", "")
            if dn in unit.display:
                unit.duplicate_display.append(dn)
            d_factor = _num(d.get("factor", "1"))
            unit.display[dn] = (1.0 if d_factor is None else d_factor,
                                _num(d.get("offset", "0")) or 0.0, d.sourceline)
        if name in units:
            duplicate_units.append((name, u.sourceline))
        units[name] = unit

    types: Dict[str, _SimpleType] = {}
    duplicate_types = []
    for t in root.iterfind("TypeDefinitions/SimpleType"):
        name = t.get("name", "")
        child = next((c for c in t if _local(c.tag) in _TYPES), None)
        st = _SimpleType(name, t.sourceline, _local(child.tag) if child is not None else None,
                         dict(child.attrib) if child is not None else {})
        if child is not None and st.kind == "Enumeration":
            st.items = [(it.get("name", ""), _int(it.get("value")), it.sourceline)
                        for it in child.iterfind("Item")]
        if name in types:
            duplicate_types.append((name, t.sourceline))
        types[name] = st

    variables = []
    for i, sv in enumerate(root.iterfind("ModelVariables/ScalarVariable"), start=1):
        child = next((c for c in sv if _local(c.tag) in _TYPES), None)
        kind = _local(child.tag) if child is not None else None
        attrs = dict(child.attrib) if child is not None else {}
        v = _Var(i, sv.sourceline, sv.get("name", ""), _int(sv.get("valueReference")),
                 sv.get("causality", "local"), sv.get("variability", "continuous"),
                 sv.get("initial"), kind, attrs, dict(sv.attrib))
        if "declaredType" in attrs:
            v.declared = types.get(attrs["declaredType"])
        variables.append(v)

    unknowns: Dict[str, Optional[List[_Unknown]]] = {}
    for name in ("Outputs", "Derivatives", "InitialUnknowns"):
        el = root.find(f"ModelStructure/{name}")
        unknowns[name] = None if el is None else [
            _Unknown(name, u.sourceline, u.get("index"), u.get("dependencies"),
                     u.get("dependenciesKind")) for u in el.iterfind("Unknown")]
    cs = root.find("CoSimulation")
    de = root.find("DefaultExperiment")
    return _Model(
        root=root, version=root.get("fmiVersion", ""),
        naming=root.get("variableNamingConvention", "flat"),
        cs=None if cs is None else dict(cs.attrib), me=root.find("ModelExchange") is not None,
        variables=variables, units=units, duplicate_units=duplicate_units, types=types,
        duplicate_types=duplicate_types, unknowns=unknowns,
        experiment=None if de is None else dict(de.attrib),
        categories=[c.get("name", "") for c in root.iterfind("LogCategories/Category")])


# --------------------------------------------------------------------------- FMU: archive


def _archive_problems(path: Path, z: zipfile.ZipFile) -> List[str]:
    problems = []
    if path.suffix.lower() != ".fmu":
        problems.append(f"the file name {path.name!r} does not end in \".fmu\"")
    if "modelDescription.xml" not in z.namelist():
        problems.append("no modelDescription.xml at the root of the archive")
    for info in z.infolist():
        name = info.orig_filename
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            problems.append(f"{name}: compression method {info.compress_type} (only 0, store, "
                            "or 8, deflate, are allowed)")
        if info.flag_bits & 0x1:
            problems.append(f"{name}: encrypted")
        if info.flag_bits & 0x8 and info.compress_type != zipfile.ZIP_DEFLATED:
            problems.append(f"{name}: general purpose bit 3 set on a file not stored with "
                            "deflate")
        if info.extract_version > 20:
            problems.append(f"{name}: \"version needed to extract\" is "
                            f"{info.extract_version / 10:g} (at most 2.0 is allowed)")
        if "\\" in name:
            problems.append(f"{name}: a backslash in the path (only \"/\" is a separator)")
        if info.create_system == 3 and (info.external_attr >> 16) & 0o170000 == 0o120000:
            problems.append(f"{name}: a symbolic link (links must not be used)")
    return problems


# --------------------------------------------------------------------------- FMU: XML checks

_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_QCHAR = r"[A-Za-z0-9_!#$%&()*+,\-./:;<>=?@\[\]^{}|~ ]"
_ESCAPE = r"\\['\"?\\abfnrtv]"
_BNAME = rf"(?:[A-Za-z_][A-Za-z0-9_]*|'(?:{_QCHAR}|{_ESCAPE})+')"
_INDICES = r"(?:\[[0-9]+(?:,[0-9]+)*\])"
_IDENT = rf"{_BNAME}{_INDICES}?(?:\.{_BNAME}{_INDICES}?)*"
#: §2.2.9, variableNamingConvention = "structured"
STRUCTURED_NAME = re.compile(rf"(?:{_IDENT}|der\({_IDENT}(?:,[0-9]+)?\))\Z")


def _check_model_identifier(m: _Model):
    mid = (m.cs or {}).get("modelIdentifier")
    if mid is None:
        return ["CoSimulation has no modelIdentifier"], ""
    if not _C_IDENTIFIER.match(mid):
        return [f"modelIdentifier {mid!r} is not a valid C identifier (letters, digits and "
                "_, not starting with a digit)"], ""
    return [], f"{mid}: a valid C identifier"


def _check_names(m: _Model):
    problems = []
    seen: Dict[str, _Var] = {}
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


def _check_causality(m: _Model):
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
        elif v.initial is not None and v.initial not in _ALLOWED_INITIAL[klass]:
            allowed = sorted(_ALLOWED_INITIAL[klass])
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


def _check_starts(m: _Model):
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


def _unit_of(m: _Model, v: _Var) -> Optional[str]:
    return v.attr("unit") if v.kind == "Real" else None


def _check_value_references(m: _Model):
    problems = []
    sets: Dict[tuple, List[_Var]] = collections.defaultdict(list)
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
            units = {_unit_of(m, v) for v in vs}
            if len(units) > 1:
                problems.append(f"{head}: the variables of an alias set must have the same unit "
                                f"(or none), not {', '.join(sorted(map(str, units)))}")
    if aliases:
        return problems, f"{aliases} alias variable{'s' if aliases != 1 else ''}, every alias " \
                         "set consistent"
    return problems, "no two variables of one type share a value reference"


def _check_types(m: _Model):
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


def _check_units(m: _Model):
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


def _check_display_units(m: _Model):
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


def _check_missing_units(m: _Model):
    missing = [v for v in m.variables if v.kind == "Real" and v.attr("unit") is None
               and v.causality in ("input", "output", "parameter", "calculatedParameter")]
    problems = [f"{v.where()} ({v.causality}) has no unit (allowed; an importer cannot "
                "check or convert it)" for v in missing]
    return problems, "every Real input, output and parameter has a unit"


def _check_ranges(m: _Model):
    problems = []
    for t in m.types.values():
        if t.kind in ("Real", "Integer", "Enumeration"):
            lo, hi = _num(t.attrs.get("min")), _num(t.attrs.get("max"))
            if lo is not None and hi is not None and lo > hi:
                problems.append(f"SimpleType \"{t.name}\" (line {t.line}): min={t.attrs['min']} "
                                f"> max={t.attrs['max']}")
    for v in m.variables:
        if v.kind not in ("Real", "Integer", "Enumeration"):
            continue
        lo_t, hi_t = v.attr("min"), v.attr("max")
        lo, hi = _num(lo_t), _num(hi_t)
        if lo is not None and hi is not None and lo > hi:
            problems.append(f"{v.where()}: min={lo_t} > max={hi_t}")
            continue
        start = _num(v.attrs.get("start"))
        if start is not None:
            if lo is not None and start < lo:
                problems.append(f"{v.where()}: start={v.attrs['start']} < min={lo_t}")
            if hi is not None and start > hi:
                problems.append(f"{v.where()}: start={v.attrs['start']} > max={hi_t}")
        items = v.items()
        if items is not None and "start" in v.attrs:
            values = {value for _, value, _ in items}
            if _int(v.attrs["start"]) not in values:
                problems.append(f"{v.where()}: start={v.attrs['start']} is no item of "
                                f"Enumeration \"{v.declared.name}\" (items: "
                                + ", ".join(f"{n}={val}" for n, val, _ in items) + ")")
    return problems, "every min <= max, every start value within its range and an item where " \
                     "it must be"


def _states(m: _Model) -> List[_Var]:
    """The continuous-time states: the targets of derivative of the Derivatives list."""
    states = []
    for u in m.unknowns.get("Derivatives") or []:
        d = m.var(_int(u.index_text) or 0)
        target = m.var(_int(d.attrs.get("derivative")) or 0) if d is not None else None
        if target is not None:
            states.append(target)
    return states


def _check_derivatives(m: _Model):
    problems = []
    n = len(m.variables)
    for v in m.variables:
        text = v.attrs.get("derivative")
        if text is None:
            continue
        idx = _int(text)
        if idx is None or not 1 <= idx <= n:
            problems.append(f"{v.where()}: derivative=\"{text}\" points nowhere (it must be "
                            f"between 1 and {n}, the number of variables)")
            continue
        target = m.var(idx)
        if target is v:
            problems.append(f"{v.where()}: derivative=\"{text}\" is the variable itself")
        elif target.kind != "Real":
            problems.append(f"{v.where()}: derivative=\"{text}\" is {target.where()}, a "
                            f"variable of type {target.kind} (a derivative is of a Real)")
    listed = m.unknowns.get("Derivatives") or []
    for u in listed:
        d = m.var(_int(u.index_text) or 0)
        if d is None:
            continue  # reported by the model structure check
        if "derivative" not in d.attrs:
            problems.append(f"Derivatives (line {u.line}) lists {d.where()}, which has no "
                            "derivative attribute (it does not say which state it is the "
                            "derivative of)")
            continue
        target = m.var(_int(d.attrs["derivative"]) or 0)
        if target is not None and target is not d and target.kind == "Real":
            if target.causality not in ("local", "output"):
                problems.append(f"{target.where()}, a continuous-time state (derivative "
                                f"{d.name}), has causality \"{target.causality}\" (a state "
                                "has causality local or output)")
            if target.variability != "continuous":
                problems.append(f"{target.where()}, a continuous-time state, has variability "
                                f"\"{target.variability}\"")
    k = len(listed)
    return problems, (f"{k} state derivative{'s' if k != 1 else ''} listed, each with its "
                      "state" if k else "no state derivatives listed; every derivative "
                      "attribute points at a Real variable")


def _unknown_index(m: _Model, u: _Unknown, problems: List[str]) -> Optional[_Var]:
    idx = _int(u.index_text)
    n = len(m.variables)
    if idx is None or not 1 <= idx <= n:
        problems.append(f"{u.list_name} (line {u.line}): Unknown index=\"{u.index_text}\" points "
                        f"nowhere (it must be between 1 and {n}, the number of variables)")
        return None
    return m.var(idx)


def _check_model_structure(m: _Model):
    problems = []
    n = len(m.variables)
    states = {id(v) for v in _states(m)}
    for list_name in ("Outputs", "Derivatives", "InitialUnknowns"):
        seen = set()
        for u in m.unknowns.get(list_name) or []:
            v = _unknown_index(m, u, problems)
            if v is None:
                continue
            if list_name != "InitialUnknowns":  # its own check says so
                if v.index in seen:
                    problems.append(f"{list_name} (line {u.line}) lists {v.where()} twice")
                seen.add(v.index)
            where = f"{list_name}/Unknown {v.name!r} (line {u.line})"
            deps = None
            if u.deps_text is not None:
                deps = []
                for item in u.deps_text.split():
                    j = _int(item)
                    if j is None or not 1 <= j <= n:
                        problems.append(f"{where}: dependency \"{item}\" points nowhere (1 "
                                        f"to {n})")
                    else:
                        deps.append(j)
                if deps != sorted(set(deps)):
                    problems.append(f"{where}: dependencies \"{u.deps_text}\" are not in "
                                    "ascending order (or repeat an index)")
                for j in deps:
                    k = m.var(j)
                    if k.combination() is None:
                        continue  # an illegal causality/variability: reported there
                    if list_name == "InitialUnknowns":
                        known = (k.causality in ("input", "independent")
                                 or k.effective_initial() == "exact")
                        what = "an input, a variable with initial=\"exact\" or the " \
                               "independent variable"
                    else:
                        known = k.causality in ("input", "independent") or id(k) in states \
                            or k.causality in _PARAMETERS  # "dependencies on parameters"
                        what = "an input, a continuous-time state or the independent variable"
                    if not known:
                        problems.append(f"{where}: dependency {j} ({k.name}, {k.causality}) is "
                                        f"not a Known ({what})")
            if u.kinds_text is not None:
                kinds = u.kinds_text.split()
                if u.deps_text is None:
                    problems.append(f"{where}: dependenciesKind without dependencies")
                elif deps is not None and len(kinds) != len(u.deps_text.split()):
                    problems.append(f"{where}: {len(kinds)} dependenciesKind for "
                                    f"{len(u.deps_text.split())} dependencies")
                if list_name == "InitialUnknowns":
                    bad = [k for k in kinds if k not in ("dependent", "constant")]
                    if bad:
                        problems.append(f"{where}: dependenciesKind {', '.join(bad)}: only "
                                        "\"dependent\" and \"constant\" are allowed in "
                                        "InitialUnknowns")
    outputs = [v for v in m.variables if v.causality == "output"]
    listed = set()
    for u in m.unknowns.get("Outputs") or []:
        idx = _int(u.index_text)
        v = m.var(idx) if idx is not None else None
        if v is None:
            continue
        listed.add(v.index)
        if v.causality != "output":
            problems.append(f"Outputs (line {u.line}) lists {v.where()}, which has causality "
                            f"\"{v.causality}\" (only outputs belong there)")
    for v in outputs:
        if v.index not in listed:
            problems.append(f"the output {v.where()} is not listed under ModelStructure/Outputs "
                            "(every output must be)")
    return problems, f"{len(outputs)} output{'s' if len(outputs) != 1 else ''} listed; every " \
                     "index and dependency points at a variable that may be there"


_PARAMETERS = ("parameter", "calculatedParameter")


def _check_parameter_dependencies(m: _Model):
    """Outputs and Derivatives whose dependencies list a parameter (not a Known of
    §2.2.8 there, a warning); InitialUnknowns that depend on a parameter with
    initial=exact are named in the message (a Known in Initialization Mode)."""
    n = len(m.variables)
    problems, initial = [], []
    for list_name in ("Outputs", "Derivatives", "InitialUnknowns"):
        for u in m.unknowns.get(list_name) or []:
            v = m.var(_int(u.index_text) or 0)
            if v is None or u.deps_text is None:
                continue  # an index that points nowhere: the model structure check
            deps = [m.var(j) for j in (_int(d) for d in u.deps_text.split())
                    if j is not None and 1 <= j <= n]
            params = [k for k in deps if k.causality in _PARAMETERS]
            if not params:
                continue
            names = ", ".join(f"{k.name} ({k.causality})" for k in params)
            if list_name == "InitialUnknowns":
                exact = [k for k in params if k.effective_initial() == "exact"]
                if exact:
                    initial.append(f"{v.name} on " + ", ".join(k.name for k in exact))
                continue  # a calculatedParameter there: the model structure check
            problems.append(f"{list_name}/Unknown {v.name!r} (line {u.line}) depends on "
                            f"{names}: the Knowns of {list_name} are inputs, continuous "
                            "states and the independent variable")
    if problems:
        return problems, ""
    text = "no Outputs or Derivatives dependency on a parameter"
    if initial:
        text += ("; InitialUnknowns depend on parameters with initial=exact, Knowns in "
                 "Initialization Mode: " + "; ".join(initial))
    return [], text


def _initial_unknowns(m: _Model) -> Tuple[set, List[int]]:
    """(the indices §2.2.8 defines as initial unknowns, the indices listed)."""
    expected = {v.index for v in m.variables
                if (v.causality == "output" and v.effective_initial() in ("approx", "calculated"))
                or v.causality == "calculatedParameter"}
    for u in m.unknowns.get("Derivatives") or []:
        d = m.var(_int(u.index_text) or 0)
        if d is None:
            continue
        for v in (d, m.var(_int(d.attrs.get("derivative")) or 0)):
            if v is not None and v.effective_initial() in ("approx", "calculated"):
                expected.add(v.index)
    listed = []
    for u in m.unknowns.get("InitialUnknowns") or []:
        idx = _int(u.index_text)
        if idx is not None and m.var(idx) is not None:
            listed.append(idx)
    return expected, listed


def _check_initial_unknowns(m: _Model):
    problems = []
    expected, listed = _initial_unknowns(m)
    dupes = sorted({i for i in listed if listed.count(i) > 1})
    for i in dupes:
        problems.append(f"InitialUnknowns lists {m.var(i).where()} more than once")
    if listed != sorted(listed) and not dupes:
        problems.append("InitialUnknowns is not ordered by variable index")
    for i in sorted(set(listed) - expected):
        v = m.var(i)
        problems.append(f"InitialUnknowns lists {v.where()} ({v.causality}, initial="
                        f"{v.effective_initial()}), which is not an initial unknown")
    n = len(listed)
    return problems, f"{n} initial unknown{'s' if n != 1 else ''} listed, each one, once, in " \
                     "index order"


def _check_initial_unknowns_complete(m: _Model):
    expected, listed = _initial_unknowns(m)
    missing = sorted(expected - set(listed))
    if not missing:
        return [], f"all {len(expected)} initial unknown{'s' if len(expected) != 1 else ''} " \
                   "listed"
    what = "there is no InitialUnknowns element" if m.unknowns.get("InitialUnknowns") is None \
        else "InitialUnknowns does not list them"
    return [f"{m.var(i).where()} ({m.var(i).causality}, initial="
            f"{m.var(i).effective_initial()}) is an initial unknown, but {what}"
            for i in missing], ""


def _check_experiment(m: _Model):
    de = m.experiment
    if de is None:
        return [], f"no DefaultExperiment (the simulation uses startTime 0, stopTime " \
                   f"{DEFAULT_STOP:g} s, stepSize {DEFAULT_STEP:g} s)"
    problems = []
    start, stop = _num(de.get("startTime")), _num(de.get("stopTime"))
    step, tol = _num(de.get("stepSize")), _num(de.get("tolerance"))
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


_CAPABILITIES = ("needsExecutionTool", "canHandleVariableCommunicationStepSize",
                 "canInterpolateInputs", "maxOutputDerivativeOrder", "canRunAsynchronuously",
                 "canBeInstantiatedOnlyOncePerProcess", "canNotUseMemoryManagementFunctions",
                 "canGetAndSetFMUstate", "canSerializeFMUstate", "providesDirectionalDerivative")


def _capabilities_text(m: _Model) -> str:
    cs = m.cs or {}
    claims = [k for k in _CAPABILITIES if cs.get(k) in ("true", "1")]
    order = cs.get("maxOutputDerivativeOrder")
    text = f"modelIdentifier {cs.get('modelIdentifier')}; claims " + (", ".join(claims) or
                                                                      "no capability")
    if order not in (None, "0"):
        text += f"; maxOutputDerivativeOrder {order}"
    return text + ("; also a ModelExchange FMU (not checked)" if m.me else "")


def _binaries(names: List[str], mid: str) -> Dict[str, str]:
    """``{platform: library path}`` of ``binaries/<platform>/<mid>.<dll|so|dylib>``."""
    from cosim.build.export import binary_platforms
    return binary_platforms(names, mid)


def _check_container_platforms(names: List[str], binaries: Dict[str, str],
                               components) -> Tuple[List[str], str]:
    """Every platform of a container FMU's binaries/ in every FMU it holds."""
    from cosim.build.export import missing_platforms
    lacking: Dict[Tuple[str, str], List[str]] = {}  # (platform, binary) -> components
    for platform, name, binary in missing_platforms(names, binaries, components):
        lacking.setdefault((platform, binary), []).append(name)
    problems = [f"{platform}: the container declares it (binaries/{platform}/), but its "
                f"component{'s' if len(who) > 1 else ''} {', '.join(who)} "
                f"{'have' if len(who) > 1 else 'has'} no binary for it ({binary})"
                for (platform, binary), who in lacking.items()]
    held = ", ".join(sorted(binaries)) or "no platform"
    return problems, (f"{held}: each in all {len(components)} components "
                      f"({', '.join(str(c.get('name', c['path'])) for c in components)})")


_SCHEMA_CACHE: dict = {}


def _schema(file: Path):
    from lxml import etree
    if file not in _SCHEMA_CACHE:
        _SCHEMA_CACHE[file] = etree.XMLSchema(etree.parse(str(file)))
    return _SCHEMA_CACHE[file]


def _fmi2_schema():
    import fmpy
    return _schema(Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd")


def _read_fmu_model(path: Path) -> Tuple[Optional[_Model], List[str]]:
    """The model description of an FMU file: (model, []) or (None, problems)."""
    from lxml import etree

    from cosim.engine.archive import check_archive
    from cosim.errors import ArchiveError
    try:
        check_archive(path, kind="FMU")  # the limits before a byte is unpacked
        with zipfile.ZipFile(path) as z:
            data = z.read("modelDescription.xml")
    except ArchiveError as e:
        return None, [f"the archive is refused: {e.reason}"]
    except (zipfile.BadZipFile, KeyError, OSError) as e:
        return None, [f"cannot read modelDescription.xml: {e}"]
    try:
        root = etree.fromstring(data, parser=etree.XMLParser(resolve_entities=False))
    except etree.XMLSyntaxError as e:
        return None, [f"modelDescription.xml is not well-formed XML: {e}"]
    return _parse_model(root), []


def _static_checks(path: Path, out: _Checks):
    """The checks that need no binary. Returns (model or None, reason not to run the FMU)."""
    from lxml import etree
    import fmpy

    from cosim.engine.archive import check_archive
    from cosim.errors import ArchiveError, CorruptArchiveError

    t = time.perf_counter()
    try:  # cosim.engine.archive's rules: a whole zip archive, safe entries, the unpacking limits
        check_archive(path, kind="FMU")
        refused = None
    except CorruptArchiveError as e:  # not a zip archive, or a truncated or corrupt one
        out.add("archive", "fail", e.reason, time.perf_counter() - t)
        out.skip(STATIC_CHECKS[1:], "the file is not an FMU")
        return None, "the file is not an FMU"
    except ArchiveError as e:  # nothing of it is unpacked or read
        refused = f"the archive is refused: {e.reason}"
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        problems = _archive_problems(path, z)
    if refused:
        out.add("archive", "fail", _listing(problems + [refused]), time.perf_counter() - t)
        out.skip(STATIC_CHECKS[1:], "the archive is refused")
        return None, "the archive is refused"
    if problems:
        out.add("archive", "fail", _listing(problems), time.perf_counter() - t)
    else:
        out.add("archive", "pass", f"{len(names)} entries, modelDescription.xml at the root",
                time.perf_counter() - t)
    if "modelDescription.xml" not in names:
        out.skip(STATIC_CHECKS[1:], "the FMU has no modelDescription.xml")
        return None, "no modelDescription.xml"

    t = time.perf_counter()
    with zipfile.ZipFile(path) as z:
        data = z.read("modelDescription.xml")
    try:
        root = etree.fromstring(data, parser=etree.XMLParser(resolve_entities=False))
    except etree.XMLSyntaxError as e:
        out.add("schema", "fail", f"not well-formed XML: {e}", time.perf_counter() - t)
        out.skip(STATIC_CHECKS[2:], "the model description cannot be read")
        return None, "the model description cannot be read"
    if root.get("fmiVersion") == "2.0":
        schema = _fmi2_schema()
        if schema.validate(root):
            out.add("schema", "pass", "valid against the FMI 2.0.4 schema "
                    "(fmi2ModelDescription.xsd)", time.perf_counter() - t)
        else:
            errs = [f"line {e.line}: {e.message}" for e in schema.error_log]
            out.add("schema", "fail", _listing(errs), time.perf_counter() - t)
    else:
        out.add("schema", "skip", f"not run: fmiVersion {root.get('fmiVersion')!r}, not 2.0")

    model = _parse_model(root)
    if model.version != "2.0":
        out.add("co-simulation interface", "fail",
                f"an FMI {model.version or '(no fmiVersion)'} FMU; this checker checks FMI 2.0")
        out.skip(STATIC_CHECKS[3:], "not an FMI 2.0 FMU")
        return model, "not an FMI 2.0 FMU"
    if model.cs is None:
        out.add("co-simulation interface", "fail", "no CoSimulation element: not a "
                "co-simulation FMU" + (" (it is a model-exchange FMU)" if model.me else ""))
    else:
        out.add("co-simulation interface", "pass", "FMI 2.0 with a CoSimulation element")

    for name, fn in (("model identifier", _check_model_identifier),
                     ("variable names", _check_names),
                     ("causality and variability", _check_causality),
                     ("start values", _check_starts),
                     ("value references", _check_value_references),
                     ("types", _check_types), ("units", _check_units),
                     ("display units", _check_display_units),
                     ("missing units", _check_missing_units), ("ranges", _check_ranges),
                     ("derivatives", _check_derivatives),
                     ("model structure", _check_model_structure),
                     ("dependencies on parameters", _check_parameter_dependencies),
                     ("initial unknowns", _check_initial_unknowns),
                     ("initial unknowns complete", _check_initial_unknowns_complete),
                     ("default experiment", _check_experiment)):
        if name == "model identifier" and model.cs is None:
            out.add(name, "skip", "not run: no CoSimulation element")
            continue
        out.run(name, lambda fn=fn: fn(model))

    mid = (model.cs or {}).get("modelIdentifier", "")
    binaries = _binaries(names, mid)
    sources = any(n.startswith("sources/") and not n.endswith("/") for n in names)
    if binaries or sources:
        out.add("implementation", "pass", (f"binaries for {', '.join(sorted(binaries))}"
                                           if binaries else "no binaries") +
                ("; sources/" if sources else ""))
    else:
        out.add("implementation", "fail", f"neither sources/ nor binaries/<platform>/{mid}"
                ".<dll|so|dylib>: the FMU has no implementation")
    out.add("platforms", "pass", (", ".join(sorted(binaries)) or "no binary")
            + ("; C sources in sources/" if sources else ""))
    from cosim.build.export import container_components
    with zipfile.ZipFile(path) as z:
        components = container_components(z)
    if components is None:
        out.add("container platforms", "pass", "not a container FMU (no "
                "resources/container.json listing component FMUs): its binaries are its own")
    else:
        out.run("container platforms",
                lambda: _check_container_platforms(names, binaries, components))
    if model.cs is None:
        out.skip(STATIC_CHECKS[-2:], "no CoSimulation element")
        return model, "no FMI 2.0 co-simulation interface"
    out.add("capabilities", "pass", _capabilities_text(model))
    wanted = f"binaries/{fmpy.platform}/{mid}{fmpy.sharedLibraryExtension}"
    if wanted in names:
        out.add("binary for this platform", "pass", wanted)
        return model, None
    out.add("binary for this platform", "fail",
            f"no {wanted} in the FMU; it has binaries for "
            f"{', '.join(sorted(binaries)) or 'no platform'}"
            + ("; it has sources/, which this checker does not compile" if sources else "")
            + ": the FMU is not run")
    return model, f"no binary for this platform ({fmpy.platform})"


# --------------------------------------------------------------------------- the experiment


@dataclass(frozen=True)
class Experiment:
    """What the simulation check runs: overrides of the DefaultExperiment (None: take the
    FMU's) and where the inputs come from."""

    stop_time: Optional[float] = None
    step_size: Optional[float] = None
    steps: Optional[int] = None
    excite: bool = False
    input_file: Optional[Path] = None
    output_csv: Optional[Path] = None


def _plan(model: _Model, exp: Experiment, path_label: str) -> dict:
    """The plan of the child: start, step, steps, last_step, short, tolerance, source."""
    de = model.experiment or {}
    notes = []
    start = _num(de.get("startTime"))
    if start is None or not math.isfinite(start):
        start = 0.0
    stop = _num(de.get("stopTime"))
    if stop is not None and not (math.isfinite(stop) and stop > start):
        notes.append(f"its stopTime {de.get('stopTime')} is unusable")
        stop = None
    step = _num(de.get("stepSize"))
    if step is not None and not (math.isfinite(step) and step > 0):
        notes.append(f"its stepSize {de.get('stepSize')} is unusable")
        step = None
    tol = _num(de.get("tolerance"))
    tol = tol if tol is not None and math.isfinite(tol) and tol > 0 else None
    source = []
    if exp.step_size is not None:
        step = exp.step_size
        source.append("--step-size")
    elif step is None:
        step = DEFAULT_STEP
        source.append(f"stepSize {DEFAULT_STEP:g} s by default")
    can_vary = (model.cs or {}).get("canHandleVariableCommunicationStepSize") in ("true", "1")
    if exp.steps is not None:
        n, last = exp.steps, step
        source.append("--steps")
    else:
        if exp.stop_time is not None:
            if not exp.stop_time > start:
                raise UsageError(f"--stop-time must be after the start time of {path_label} "
                                 f"({start:g} s) but was {exp.stop_time:g}")
            stop = exp.stop_time
            source.append("--stop-time")
        elif stop is None:
            stop = start + DEFAULT_STOP
            source.append(f"stopTime {DEFAULT_STOP:g} s after the start by default")
        # the FMU Compliance Checker's loop: steps of h until the next would end within
        # 1e-3 h of the stop time or past it; that last one ends on the stop time if the
        # FMU can vary its step size
        n = max(1, math.ceil((stop - start) / step - 1e-3))
        last = stop - (start + (n - 1) * step) if can_vary else step
        if math.isclose(last, step, rel_tol=1e-9) or last <= 0:
            last = step
        end = start + (n - 1) * step + last
        if not can_vary and not math.isclose(end, stop, rel_tol=1e-9, abs_tol=1e-12):
            notes.append(f"it ends at {end:.6g} s, not on the stop time {stop:g} s: the FMU "
                         "cannot vary its communication step size")
    if model.experiment is not None and len(source) < 2:
        source.insert(0, "DefaultExperiment")
    text = ", ".join(source) if source else "DefaultExperiment"
    if notes:
        text += "; " + "; ".join(notes)
    return {"start": start, "step": step, "steps": n, "last_step": last,
            "short": min(SHORT_STEPS, n), "tolerance": tol, "source": text}


def read_input_file(path: Path, model: _Model, label: str) -> dict:
    """An FMI cross-check input CSV as the FMU Compliance Checker reads it: a header whose
    first column is ``time`` (the separator is the character after it), one column per
    input or parameter of the FMU, numbers, Booleans as 0/1 (true/false too). Returns the
    plan's ``table``; UsageError naming the line, the column and the value otherwise."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise UsageError(f"--input {path}: cannot be read: {e}") from None
    m = re.match(r'(?:"time"|time)(.)', text)
    if not m or m.group(1) in "\r\n":
        raise UsageError(f"--input {path}: the first line must be a header whose first column "
                         "is time, followed by the separator (for example time,u)")
    sep = m.group(1)
    rows = [r for r in csv.reader(io.StringIO(text), delimiter=sep) if r and any(c.strip()
                                                                               for c in r)]
    header, data = rows[0], rows[1:]
    by_name = model.by_name
    columns = []
    for name in header[1:]:
        v = by_name.get(name)
        allowed = sorted(x.name for x in model.variables if x.causality in ("input",
                                                                             "parameter"))
        if v is None:
            raise UsageError(f"--input {path}: column {name!r} is no variable of {label} "
                             f"(its inputs and parameters: {', '.join(allowed) or 'none'})")
        if v.causality not in ("input", "parameter"):
            raise UsageError(f"--input {path}: column {name!r} has causality {v.causality!r}; "
                             "only inputs and parameters can be read from an input file")
        if v.kind not in ("Real", "Integer", "Enumeration", "Boolean"):
            raise UsageError(f"--input {path}: column {name!r} is a {v.kind}; inputs must be "
                             "Real, Integer, Enumeration or Boolean")
        columns.append({"name": name, "kind": v.kind, "values": []})
    times: List[float] = []
    for line_no, row in enumerate(data, start=2):
        if len(row) != len(header):
            raise UsageError(f"--input {path}: line {line_no} has {len(row)} values, the header "
                             f"{len(header)}")
        try:
            t = float(row[0])
        except ValueError:
            raise UsageError(f"--input {path}: line {line_no}: time must be a number but was "
                             f"{row[0]!r}") from None
        if not math.isfinite(t) or (times and t < times[-1]):
            raise UsageError(f"--input {path}: line {line_no}: time must be finite and not "
                             f"decrease, but was {row[0]} after {times[-1] if times else '-'}")
        times.append(t)
        for col, cell in zip(columns, row[1:]):
            cell = cell.strip()
            try:
                if col["kind"] == "Real":
                    value = float(cell)
                elif col["kind"] == "Boolean":
                    if cell.lower() not in ("0", "1", "true", "false"):
                        raise ValueError
                    value = cell.lower() in ("1", "true")
                else:
                    value = int(cell)
            except ValueError:
                kind = {"Real": "a number", "Boolean": "0 or 1"}.get(col["kind"], "an integer")
                raise UsageError(f"--input {path}: line {line_no}, column {col['name']!r}: the "
                                 f"value must be {kind} but was {cell!r}") from None
            col["values"].append(value)
    if not times:
        raise UsageError(f"--input {path}: no data rows after the header")
    return {"time": times, "columns": [{"name": c["name"], "values": c["values"]}
                                       for c in columns]}


# --------------------------------------------------------------------------- child process


def _temporary_folder() -> Path:
    """A new temporary folder of this run; `ToolError` naming the folder if it cannot be
    made."""
    import tempfile

    from cosim.engine.lifecycle import make_temporary_directory, os_error_message
    try:
        return make_temporary_directory("validate")
    except OSError as e:
        raise ToolError(os_error_message(
            e, f"cannot make a temporary folder in {tempfile.gettempdir()}",
            "set TMPDIR to a folder you may write to")) from None


def _signal_text(returncode: int) -> str:
    try:
        return f"signal {-returncode} {signal.Signals(-returncode).name}"
    except ValueError:
        return f"signal {-returncode}"


def _pump(stream, sink: Callable[[Optional[str]], None]) -> None:
    try:
        for raw in iter(stream.readline, b""):
            sink(raw.decode("utf-8", errors="replace"))
    finally:
        sink(None)


class _ChildRun:
    """One child process over some groups: its protocol events, how it ended."""

    def __init__(self):
        self.events: List[Tuple[float, dict]] = []
        self.returncode: Optional[int] = None
        self.timed_out = False
        self.file_timed_out = False
        self.stderr_tail: collections.deque = collections.deque(maxlen=40)


def _child_env() -> dict:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])  # the folder that holds cosim/
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is not None:
        return
    try:
        if os.name == "posix":
            os.killpg(proc.pid, signal.SIGKILL)  # the child's own session: it and what it started
        else:
            proc.kill()
    except (ProcessLookupError, PermissionError):
        pass


def _run_child(fmu: Path, groups: List[str], plan: dict, timeout: float,
               file_deadline: float) -> _ChildRun:
    from cosim.engine.lifecycle import check_signals
    run = _ChildRun()
    workdir = str(_temporary_folder())
    proc = None
    try:
        plan_file = Path(workdir) / "plan.json"
        plan_file.write_text(json.dumps(plan), encoding="utf-8")
        cmd = [sys.executable, "-m", "cosim.validate.child", str(fmu.resolve()),
               "--workdir", workdir, "--plan", str(plan_file), "--groups", ",".join(groups)]
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, cwd=workdir, env=_child_env(),
                                start_new_session=(os.name == "posix"))
        lines: queue.Queue = queue.Queue()
        readers = [threading.Thread(target=_pump, args=(proc.stdout, lines.put), daemon=True),
                   threading.Thread(target=_pump, args=(proc.stderr, lambda line: line is not None
                                    and line.strip() and run.stderr_tail.append(line.rstrip())),
                                    daemon=True)]
        for r in readers:
            r.start()
        deadline = min(time.monotonic() + timeout, file_deadline)
        while True:
            # SIGINT/SIGTERM (deferred by cosim.engine.lifecycle): stop here; the finally below ends
            # the child and removes its folder
            check_signals(f"while checking {fmu.name}")
            try:
                line = lines.get(timeout=min(0.2, max(0.0, deadline - time.monotonic())))
            except queue.Empty:
                if time.monotonic() < deadline:
                    continue
                run.timed_out = True
                run.file_timed_out = deadline >= file_deadline
                _kill(proc)
                break
            if line is None:
                break
            if '"doing"' in line[:12]:  # the most frequent event: keep only the last
                try:
                    event = json.loads(line)
                except ValueError:
                    continue
                if run.events and "doing" in run.events[-1][1]:
                    run.events[-1] = (time.monotonic(), event)
                else:
                    run.events.append((time.monotonic(), event))
                continue
            try:
                event = json.loads(line)
            except ValueError:
                continue
            if not isinstance(event, dict):
                continue
            run.events.append((time.monotonic(), event))
            if "start" in event or "group" in event:
                deadline = min(time.monotonic() + timeout, file_deadline)
        try:
            run.returncode = proc.wait(timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:  # closed its stdout but does not exit
            run.timed_out = True
            _kill(proc)
            run.returncode = proc.wait()
        for r in readers:
            r.join(timeout=5)
    finally:
        if proc is not None:
            _kill(proc)
            proc.wait()
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()
        shutil.rmtree(workdir, ignore_errors=True)
    return run


def _behaviour_checks(fmu: Path, model: _Model, plan: dict, timeout: float,
                      file_timeout: float) -> Tuple[List[dict], dict]:
    """The checks of the child processes, in the order of BEHAVIOUR_CHECKS, and what the
    derived checks need (``returned`` of the probes, logger problems, messages logged)."""
    results: Dict[str, dict] = {}
    evidence = {"returned": {}, "logger": [], "logged": 0, "tool_errors": []}
    file_deadline = time.monotonic() + file_timeout
    once = (model.cs or {}).get("canBeInstantiatedOnlyOncePerProcess") in ("true", "1")
    pending = list(GROUPS)
    if once:  # one instance per process: every group in a process of its own
        for g in MULTI_INSTANCE_GROUPS:
            for c in GROUPS[g]:
                results[c] = _check("fmu", c, "skip", "not run: the FMU declares "
                                                      "canBeInstantiatedOnlyOncePerProcess")
        pending = [g for g in pending if g not in MULTI_INSTANCE_GROUPS]
    while pending:
        batch = pending[:1] if once else pending
        run = _run_child(fmu, batch, plan, timeout, file_deadline)
        started, finished = [], set()
        current = doing = None
        began = time.monotonic()
        fatal = done = False
        for t, ev in run.events:
            if "group" in ev:
                started.append(ev["group"])
            elif "start" in ev:
                current, doing, began = ev["start"], None, t
            elif "doing" in ev:
                doing = ev["doing"]
            elif "result" in ev:
                name = ev["result"]
                results[name] = _check("fmu", name, ev.get("status", "fail"),
                                       ev.get("message", ""),
                                       t - began if current == name else 0.0)
                if "returned" in ev:
                    evidence["returned"][name] = ev["returned"]
                current = doing = None
            elif "logger" in ev:
                evidence["logger"].append(ev["logger"])
            elif "tool_error" in ev:
                evidence["tool_errors"].append(ev["tool_error"])
            elif "logged" in ev:
                evidence["logged"] += int(ev["logged"])
            elif "group_done" in ev:
                finished.add(ev["group_done"])
            elif "fatal" in ev:
                fatal = True
            elif "done" in ev:
                done = True
        gate = next((c for c in ("exported functions", "version and platform", "instantiate")
                     if results.get(c, {}).get("status") == "fail"), None)
        if done or fatal:
            pending = [g for g in pending if g not in (batch if done else started)]
            if gate and pending:  # no library, no instance: nothing else can run
                for g in pending:
                    for c in GROUPS[g]:
                        results.setdefault(c, _check("fmu", c, "skip",
                                                     f"not run: {gate!r} failed"))
                break
            continue

        # the process died or hung: say so on the check that was running
        broken = [g for g in started if g not in finished]
        not_started = [g for g in batch if g not in started]
        group = broken[-1] if broken else (not_started[0] if not_started else None)
        if group is None:  # every group had finished: it died on the way out
            pending = [g for g in pending if g not in batch]
            continue
        where = current or (group if broken else
                            f"the start of {group}" if started else "start-up")
        if run.file_timed_out:
            cause = f"the file's time limit of {file_timeout:g} s ran out during {where}"
        elif run.timed_out:
            cause = f"did not finish within {timeout:g} s during {where}"
        elif run.returncode is not None and run.returncode < 0:
            cause = f"crashed the process ({_signal_text(run.returncode)}) during {where}"
        else:
            cause = f"the process exited with code {run.returncode} during {where}"
        if doing:
            cause += f" ({doing})"
        if run.timed_out:
            cause += "; the process was killed"
        if run.stderr_tail:
            cause += f"; its last output: {run.stderr_tail[-1][:300]}"

        victim = current or next((c for c in GROUPS[group] if c not in results), None)
        if victim is not None:
            results[victim] = _check("fmu", victim, "fail", cause,
                                     time.monotonic() - began if current else 0.0)
        what = "hung" if run.timed_out else "died"
        for c in GROUPS[group]:
            if c not in results:
                results[c] = _check("fmu", c, "skip", f"not run: the process {what} during "
                                                      f"{where}")
        rest = [g for g in pending if g not in started and g != group]
        if run.timed_out or not started:
            # a hang costs a timeout per group, and a child that dies before its first
            # group would die again: stop here
            for g in rest:
                for c in GROUPS[g]:
                    results.setdefault(c, _check("fmu", c, "skip", f"not run: an earlier check "
                                                                   f"{what} ({where})"))
            break
        pending = rest
    checks = [results.get(c) or _check("fmu", c, "skip", "not run") for c in BEHAVIOUR_CHECKS]
    return checks, evidence


def _derived_checks(checks: List[dict], evidence: dict, out: _Checks) -> None:
    by_name = {c["name"]: c for c in checks}
    probes = [c for g in PROBE_GROUPS for c in GROUPS[g]]
    returned = evidence["returned"]
    ran = [p for p in probes if p in returned]
    fatal = [p for p in ran if returned[p] == "fmi2Fatal"]
    if fatal:
        out.add("fmi2Error, not fmi2Fatal", "fail", "fmi2Fatal answered " + "; ".join(
            f"{by_name[p]['message'].split(' returned ')[0]} ({p})" for p in fatal)
            + "; fmi2Fatal gives up every instance of the FMU in the process where fmi2Error "
              "would do")
    elif ran:
        out.add("fmi2Error, not fmi2Fatal", "pass", "no probe answered fmi2Fatal ("
                + ", ".join(f"{p}: {returned[p]}" for p in ran) + ")")
    else:
        out.add("fmi2Error, not fmi2Fatal", "skip", "not run: no probe ran")
    ran_any = any(c["status"] != "skip" for c in checks)
    if evidence["logger"]:
        out.add("logger", "fail", _listing(evidence["logger"]))
    elif ran_any:
        n = evidence["logged"]
        out.add("logger", "pass", f"{n} message{'s' if n != 1 else ''} logged, each with the "
                "componentEnvironment and instanceName of its instance and an allowed "
                "category" if n else "the FMU logged no message")
    else:
        out.add("logger", "skip", "not run: the FMU was not run")


# --------------------------------------------------------------------------- files


def _csv_target(exp: Experiment, label: str, taken: set) -> Optional[Path]:
    """``DIR/<FMU>.csv`` (``DIR/<SSP>_<FMU>.csv`` for an FMU of an SSP), unique in the run."""
    if exp.output_csv is None:
        return None
    outer, _, inner = label.partition("!/")
    stem = Path(outer).stem + (f"_{Path(inner).stem}" if inner else "")
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem)
    name, i = f"{stem}.csv", 2
    while name in taken:
        name, i = f"{stem}_{i}.csv", i + 1
    taken.add(name)
    return Path(exp.output_csv) / name


def check_fmu(path, *, label: Optional[str] = None, experiment: Experiment = Experiment(),
              timeout: float = DEFAULT_TIMEOUT, file_timeout: float = DEFAULT_FILE_TIMEOUT,
              strict: bool = False, _csv_names: Optional[set] = None) -> dict:
    """Every check of one FMU: ``{"path", "kind": "fmu", "passed", "errors", "warnings",
    "checks"}`` (and ``output_csv`` when the outputs were written)."""
    path = Path(path)
    label = label or str(path)
    out = _Checks("fmu")
    model, reason = _static_checks(path, out)
    extra = {}
    if reason is None:
        try:  # what the child reads the FMU with
            from fmpy import read_model_description
            read_model_description(str(path), validate=False)
        except Exception as e:
            reason = f"fmpy cannot read the model description ({type(e).__name__}: {e})"
    if reason is None:
        table = None
        if experiment.input_file is not None:
            table = read_input_file(experiment.input_file, model, label)
        plan = _plan(model, experiment, label)
        plan["inputs"] = "table" if table else "excite" if experiment.excite else "start"
        if table:
            plan["table"] = table
        target = _csv_target(experiment, label, _csv_names if _csv_names is not None else set())
        if target is not None:
            plan["csv"] = str(target.absolute())  # the child runs in a folder of its own
            extra["output_csv"] = str(target)
        checks, evidence = _behaviour_checks(path, model, plan, timeout, file_timeout)
        out.items += checks
        _derived_checks(checks, evidence, out)
        if target is not None and (not target.is_file() or evidence["tool_errors"]):
            extra.pop("output_csv")
        if evidence["tool_errors"]:
            extra["tool_errors"] = list(evidence["tool_errors"])
    else:
        out.skip(BEHAVIOUR_CHECKS + DERIVED_CHECKS, reason)
    return _entry(label, "fmu", out.items, strict, **extra)


def _summary(entry: dict) -> str:
    checks = entry["checks"]
    counts = collections.Counter(c["status"] for c in checks)
    errors = [c["name"] for c in checks if c["status"] == "fail" and c["severity"] == "error"]
    warnings = [c["name"] for c in checks
                if c["status"] == "fail" and c["severity"] == "warning"]
    parts = [f"{counts['pass']} passed", f"{len(errors)} error{'s' if len(errors) != 1 else ''}"
             + (f" ({', '.join(errors)})" if errors else ""),
             f"{len(warnings)} warning{'s' if len(warnings) != 1 else ''}"
             + (f" ({', '.join(warnings)})" if warnings else ""),
             f"{counts['skip']} skipped"]
    return ", ".join(parts)


# --------------------------------------------------------------------------- SSP

_NS = {"ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
       "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
       "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
_SSP_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
_FMU_MIME = "application/x-fmu-sharedlibrary"


def _ssp_schema(name: str):
    from fmpy.ssp import ssd
    return _schema(Path(ssd.__file__).parent / "schema" / name)


def _ssp_tree(file: Path, label: str, schema_name: str, problems: List[str]):
    """``file`` parsed and valid against the SSP 1.0 schema ``schema_name``, or None with
    why appended to ``problems``."""
    from lxml import etree
    try:
        tree = etree.parse(str(file))
    except (etree.XMLSyntaxError, OSError) as e:
        problems.append(f"{label}: not well-formed XML: {e}")
        return None
    schema = _ssp_schema(schema_name)
    if not schema.validate(tree):
        problems += [f"{label} line {e.line}: {e.message}" for e in schema.error_log]
        return None
    return tree


def _ssp_units(parent) -> Dict[str, Optional[tuple]]:
    """``{unit name: (exponents..., factor, offset) or None}`` of an ssc Units element."""
    units = {}
    if parent is None:
        return units
    for u in parent.iterfind("ssc:Unit", _NS):
        b = u.find("ssc:BaseUnit", _NS)
        factor = _num(b.get("factor", "1")) if b is not None else None
        units[u.get("name", "")] = None if b is None else (
            tuple(_int(b.get(k, "0")) or 0 for k in _BASE_UNITS),
            1.0 if factor is None else factor, _num(b.get("offset", "0")) or 0.0)
    return units


def _fmu_unit(model: _Model, v: _Var) -> Optional[tuple]:
    name = _unit_of(model, v)
    if name is None or name not in model.units or model.units[name].base is None:
        return None
    u = model.units[name]
    return (u.base, u.factor, u.offset)


def _connector_type(c) -> Tuple[Optional[str], Optional[str]]:
    for t in _SSP_TYPES:
        el = c.find(f"ssc:{t}", _NS)
        if el is not None:
            return t, el.get("unit")
    return None, None


@dataclass
class _Component:
    system: str          # dotted path of the enclosing system ("" for the top)
    name: str
    line: int
    mime: str
    source: Optional[str]
    fmu: Optional[Path]
    model: Optional[_Model]
    connectors: Dict[str, tuple]  # name: (kind, type, unit, line)
    implementation: str
    element: object


@dataclass
class _SspDoc:
    label: str           # the SSD's path inside the SSP
    file: Path
    root: object
    units: Dict[str, Optional[tuple]]
    systems: List[tuple] = field(default_factory=list)  # (path, element)


def _ssd_files(root: Path, single: Optional[Path]) -> List[Path]:
    if single is not None:
        return [single]
    main = root / "SystemStructure.ssd"
    return [main] + sorted(p for p in root.glob("*.ssd") if p.name != "SystemStructure.ssd")


def _resolve(base: Path, source: str) -> Tuple[Optional[Path], bool]:
    """(local path or None, relative?) of an SSP source URI."""
    parsed = urlparse(source)
    if parsed.scheme == "file":
        return Path(unquote(parsed.path)), False
    if parsed.scheme and len(parsed.scheme) > 1:
        return None, False
    return Path(os.path.normpath(base.absolute() / unquote(source))), not source.startswith("/")


def _ssp_checks(path: Path, root: Path, single: Optional[Path], archive: bool,
                out: _Checks, fmu_models: Dict[Path, Tuple[Optional[_Model], List[str]]]):
    """The SSP's own checks; returns the FMU files it references with their users."""
    # -- SSD schema
    docs: List[_SspDoc] = []
    problems = []
    t = time.perf_counter()
    for f in _ssd_files(root, single):
        label = f.name if single is None else str(f)
        tree = _ssp_tree(f, label, "SystemStructureDescription.xsd", problems)
        if tree is None:
            continue
        r = tree.getroot()
        docs.append(_SspDoc(label, f, r, _ssp_units(r.find("ssd:Units", _NS))))
    if problems:
        out.add("SSD schema", "fail", _listing(problems), time.perf_counter() - t)
    else:
        out.add("SSD schema", "pass", f"{', '.join(d.label for d in docs)}: valid against "
                "SystemStructureDescription.xsd", time.perf_counter() - t)

    # -- SSV files: bound ones and resources/*.ssv
    t = time.perf_counter()
    ssv_files: Dict[Path, str] = {}
    bindings = []  # (doc, binding element, owner: component or system path, system path)
    for doc in docs:
        for system_path, system in _walk(doc.root.find("ssd:System", _NS), ""):
            for b in system.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", _NS):
                bindings.append((doc, b, None, system_path))
            for comp in system.iterfind("ssd:Elements/ssd:Component", _NS):
                for b in comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", _NS):
                    bindings.append((doc, b, comp.get("name"), system_path))
    for doc, b, _, _ in bindings:
        src = b.get("source")
        if src:
            p, _rel = _resolve(doc.file.parent, src)
            if p is not None and p.suffix.lower() == ".ssv" and p.is_file():
                ssv_files.setdefault(p, src)
    for p in sorted((root / "resources").glob("*.ssv")) if single is None else []:
        ssv_files.setdefault(p.absolute(), p.relative_to(root).as_posix())
    ssv_roots: Dict[Path, object] = {}
    problems = []
    for p, label in sorted(ssv_files.items()):
        tree = _ssp_tree(p, label, "SystemStructureParameterValues.xsd", problems)
        if tree is not None:
            ssv_roots[p] = tree.getroot()
    if problems:
        out.add("SSV schema", "fail", _listing(problems), time.perf_counter() - t)
    elif not docs:
        out.add("SSV schema", "skip", "not run: no SSD is valid")
    else:
        out.add("SSV schema", "pass", f"{len(ssv_roots)} parameter set file"
                f"{'s' if len(ssv_roots) != 1 else ''} valid against "
                "SystemStructureParameterValues.xsd" if ssv_roots else "no .ssv files",
                time.perf_counter() - t)
    if not docs:
        out.skip(SSP_CHECKS[3:-1], "no SSD is valid")
        return {}

    # -- components
    t = time.perf_counter()
    problems = []
    components: List[Tuple[_SspDoc, _Component]] = []
    fmus: Dict[Path, List[str]] = {}
    systems_of: Dict[Tuple[int, str], object] = {}
    for doc in docs:
        base = doc.file.parent
        for system_path, system in _walk(doc.root.find("ssd:System", _NS), ""):
            systems_of[(id(doc), system_path)] = system
            names = collections.Counter(e.get("name") for e in system.iterfind("ssd:Elements/*",
                                                                               _NS))
            for name, n in names.items():
                if n > 1:
                    problems.append(f"{doc.label}: element name {name!r} is used {n} times in "
                                    f"system {system_path or system.get('name')!r}")
            for comp in system.iterfind("ssd:Elements/ssd:Component", _NS):
                name = comp.get("name", "")
                mime = comp.get("type", _FMU_MIME)
                src = comp.get("source")
                where = f"{doc.label}: component {_dotted(system_path, name)!r} (line " \
                        f"{comp.sourceline})"
                connectors = {}
                for c in comp.iterfind("ssd:Connectors/ssd:Connector", _NS):
                    ty, unit = _connector_type(c)
                    connectors[c.get("name", "")] = (c.get("kind"), ty, unit, c.sourceline)
                fmu = model = None
                if mime == _FMU_MIME:
                    local, relative = _resolve(base, src or "")
                    if not src:
                        problems.append(f"{where}: no source")
                    elif local is None:
                        problems.append(f"{where}: source {src!r} is not a local file")
                    elif archive and not relative:
                        problems.append(f"{where}: source {src!r} is not a relative URI (inside "
                                        "an SSP relative URIs are mandatory)")
                    elif not local.is_file():
                        problems.append(f"{where}: source {src!r} not found")
                    else:
                        fmu = local.resolve()
                        if fmu not in fmu_models:
                            fmu_models[fmu] = _read_fmu_model(fmu)
                        model, errs = fmu_models[fmu]
                        if model is None:
                            problems += [f"{where}: {e}" for e in errs]
                        users = fmus.setdefault(fmu, [])
                        if _dotted(system_path, name) not in users:
                            users.append(_dotted(system_path, name))
                        impl = comp.get("implementation", "any")
                        if model is not None and impl == "CoSimulation" and model.cs is None:
                            problems.append(f"{where}: implementation=\"CoSimulation\" but "
                                            f"{src} has no CoSimulation element")
                        if model is not None and impl == "ModelExchange" and not model.me:
                            problems.append(f"{where}: implementation=\"ModelExchange\" but "
                                            f"{src} has no ModelExchange element")
                components.append((doc, _Component(system_path, name, comp.sourceline, mime,
                                                   src, fmu, model, connectors,
                                                   comp.get("implementation", "any"), comp)))
    n = len(components)
    other = [c for _, c in components if c.mime != _FMU_MIME]
    out.add("components", "fail" if problems else "pass", _listing(problems) if problems else
            f"{n} component{'s' if n != 1 else ''}, {len(fmus)} distinct FMU"
            f"{'s' if len(fmus) != 1 else ''}" + (f"; {len(other)} of other types not checked"
                                                  if other else ""),
            time.perf_counter() - t)

    conversions: List[str] = []

    # -- connectors against the FMUs
    t = time.perf_counter()
    problems = []
    for doc, comp in components:
        m = comp.model
        if m is None:
            continue
        variables = m.by_name
        for cname, (kind, ty, unit, line) in comp.connectors.items():
            where = f"{doc.label}: {_dotted(comp.system, comp.name)}.{cname} (line {line})"
            v = variables.get(cname)
            if v is None:
                problems.append(f"{where}: names no variable of {comp.source}"
                                + did_you_mean(cname, variables))
                continue
            if kind != v.causality:
                problems.append(f"{where}: kind {kind!r}, but the FMU variable has causality "
                                f"{v.causality!r}")
            if ty is not None and ty != v.kind:
                problems.append(f"{where}: type {ty}, but the FMU variable is {v.kind}")
            if unit is not None:
                if unit not in doc.units:
                    problems.append(f"{where}: unit {unit!r} is not defined in the Units of "
                                    f"{doc.label}")
                else:
                    _compare_units(where, doc.units[unit], unit, _fmu_unit(m, v),
                                   _unit_of(m, v), problems, conversions)
    out.add("connectors", "fail" if problems else "pass", _listing(problems) if problems else
            f"{sum(len(c.connectors) for _, c in components)} component connectors, each a "
            "variable of its FMU with its causality, type and unit", time.perf_counter() - t)

    # -- connections
    t = time.perf_counter()
    problems = []
    connected: set = set()
    n_conn = 0
    for doc in docs:
        for system_path, system in _walk(doc.root.find("ssd:System", _NS), ""):
            comps = {c.name: c for d, c in components if d is doc and c.system == system_path}
            subs = {s.get("name"): s for s in system.iterfind("ssd:Elements/ssd:System", _NS)}
            own = {c.get("name", ""): (c.get("kind"),) + _connector_type(c)
                   for c in system.iterfind("ssd:Connectors/ssd:Connector", _NS)}
            ends: Dict[tuple, List[str]] = collections.defaultdict(list)
            for conn in system.iterfind("ssd:Connections/ssd:Connection", _NS):
                n_conn += 1
                se, sc = conn.get("startElement"), conn.get("startConnector")
                ee, ec = conn.get("endElement"), conn.get("endConnector")
                text = f"{_dotted(se, sc)} -> {_dotted(ee, ec)}"
                where = f"{doc.label}: connection {text} (line {conn.sourceline})"
                start = _endpoint(se, sc, comps, subs, own, doc.units, where, "start",
                                  problems)
                end = _endpoint(ee, ec, comps, subs, own, doc.units, where, "end", problems)
                if end is not None:
                    ends[(ee, ec)].append(text)
                    if ee in comps:
                        connected.add((id(doc), system_path, ee, ec))
                if start is None or end is None:
                    continue
                (_, st, su, sn), (_, et, eu, en) = start, end
                if st is not None and et is not None and st != et:
                    problems.append(f"{where}: types differ ({st} -> {et})")
                if conn.get("suppressUnitConversion") not in ("true", "1"):
                    _compare_units(where, su, f"start unit {sn!r}", eu, f"end unit {en!r}",
                                   problems, conversions)
            for (ee, ec), texts in ends.items():
                if len(texts) > 1:
                    problems.append(f"{doc.label}: {_dotted(ee, ec)} is the end of {len(texts)} "
                                    f"connections ({'; '.join(texts)}); an input takes one")
    out.add("connections", "fail" if problems else "pass", _listing(problems) if problems else
            f"{n_conn} connection{'s' if n_conn != 1 else ''}: declared connectors, output to "
            "input, one type and dimension, one connection per input", time.perf_counter() - t)

    # -- parameter bindings
    t = time.perf_counter()
    problems, unmatched = [], []
    bound: set = set()
    n_values = 0
    for doc, b, owner, system_path in bindings:
        src = b.get("source")
        where = f"{doc.label}: ParameterBinding (line {b.sourceline})"
        if src:
            p, _rel = _resolve(doc.file.parent, src)
            if p is None or not p.is_file():
                problems.append(f"{where}: source {src!r} not found")
                continue
            pset = ssv_roots.get(p)
            if pset is None:
                continue  # reported by the SSV schema check, or not an .ssv
            file_label, units = src, _ssp_units(pset.find("ssv:Units", _NS))
        else:
            pset = b.find("ssd:ParameterValues/ssv:ParameterSet", _NS)
            if pset is None:
                continue
            file_label = f"{doc.label} (inline)"
            units = {**doc.units, **_ssp_units(pset.find("ssv:Units", _NS))}
        prefix = b.get("prefix") or ""
        names = collections.Counter(p.get("name") for p in pset.iterfind(
            "ssv:Parameters/ssv:Parameter", _NS))
        for name, k in names.items():
            if k > 1:
                problems.append(f"{file_label}: parameter {name!r} is given {k} times (names "
                                "must be unique within a parameter set)")
        for par in pset.iterfind("ssv:Parameters/ssv:Parameter", _NS):
            n_values += 1
            name = prefix + par.get("name", "")
            pw = f"{file_label}: parameter {par.get('name')!r} (line {par.sourceline})"
            target = _binding_target(doc, components, owner, system_path, name)
            if target is None:
                unmatched.append(f"{pw}: matches no variable"
                                 + (f" of component {owner!r}" if owner else ""))
                continue
            comp, v = target
            bound.add((id(doc), comp.system, comp.name, v.name))
            _check_value(pw, par, v, comp.model, units, problems, conversions)
    out.add("parameter bindings", "fail" if problems else "pass", _listing(problems)
            if problems else f"{len(bindings)} binding{'s' if len(bindings) != 1 else ''}, "
            f"{n_values} value{'s' if n_values != 1 else ''}: each of the type, range and unit "
            "of a variable that can be set", time.perf_counter() - t)
    out.add("unmatched parameters", "fail" if unmatched else "pass", _listing(unmatched)
            if unmatched else "every parameter names a variable")
    out.add("unit conversions", "fail" if conversions else "pass", _listing(conversions)
            if conversions else "no value needs a unit conversion")

    # -- unconnected inputs (a fact)
    loose = []
    for doc, comp in components:
        if comp.model is None:
            continue
        for v in comp.model.variables:
            key = (id(doc), comp.system, comp.name, v.name)
            if v.causality == "input" and key not in connected and key not in bound:
                loose.append(f"{doc.label}: {_dotted(comp.system, comp.name)}.{v.name}")
    out.add("unconnected inputs", "fail" if loose else "pass",
            (f"{len(loose)} input{'s' if len(loose) != 1 else ''} neither connected nor bound "
             "(each keeps its start value):\n" + "\n".join(loose[:25])
             + (f"\n... and {len(loose) - 25} more" if len(loose) > 25 else ""))
            if loose else "every FMU input is connected or bound")
    return fmus


def _walk(system, prefix: str):
    """(dotted path, system element) of ``system`` and the systems nested in it."""
    if system is None:
        return
    yield prefix, system
    for sub in system.iterfind("ssd:Elements/ssd:System", _NS):
        yield from _walk(sub, _dotted(prefix, sub.get("name", "")))


def _dotted(a: Optional[str], b: Optional[str]) -> str:
    return b or "" if not a else f"{a}.{b}" if b else a


def _compare_units(where, a, a_name, b, b_name, problems, conversions) -> None:
    """a, b: (exponents, factor, offset) or None."""
    if a is None or b is None:
        return
    if a[0] != b[0]:
        problems.append(f"{where}: units of different dimensions ({a_name} and {b_name}: "
                        "BaseUnit exponents differ)")
    elif (a[1], a[2]) != (b[1], b[2]):
        conversions.append(f"{where}: {a_name} and {b_name} need a conversion (factor/offset "
                           f"{a[1]:g}/{a[2]:g} against {b[1]:g}/{b[2]:g})")


_OUT_KINDS = ("output", "calculatedParameter", "inout")
_IN_KINDS = ("input", "parameter", "inout")


def _endpoint(element, connector, comps, subs, own, units, where, side, problems):
    """(kind, type, unit as (exponents, factor, offset) or None, unit name) of a
    connection's start or end, or None after saying why. A connector without a unit has
    the unit of its FMU variable (SSP 1.0, ssc:Real/@unit)."""
    if connector is None:
        problems.append(f"{where}: no {side}Connector")
        return None
    unit_tuple = None
    if element is None:
        if connector not in own:
            problems.append(f"{where}: the system has no connector {connector!r}"
                            + did_you_mean(connector, own))
            return None
        kind, ty, unit = own[connector]
        ok = _IN_KINDS if side == "start" else _OUT_KINDS  # seen from inside the system
    else:
        comp = comps.get(element)
        if comp is not None:
            declared = {k: v[:3] for k, v in comp.connectors.items()}
        elif element in subs:
            declared = {c.get("name", ""): (c.get("kind"),) + _connector_type(c)
                        for c in subs[element].iterfind("ssd:Connectors/ssd:Connector", _NS)}
        else:
            problems.append(f"{where}: no element {element!r} in this system"
                            + did_you_mean(element, list(comps) + list(subs)))
            return None
        if connector not in declared:
            problems.append(f"{where}: {element!r} declares no connector {connector!r}"
                            + did_you_mean(connector, declared))
            return None
        kind, ty, unit = declared[connector]
        ok = _OUT_KINDS if side == "start" else _IN_KINDS
        if unit is None and comp is not None and comp.model is not None:
            v = comp.model.by_name.get(connector)
            if v is not None:
                unit, unit_tuple = _unit_of(comp.model, v), _fmu_unit(comp.model, v)
    if kind not in ok:
        problems.append(f"{where}: the {side} {_dotted(element, connector)} has kind {kind!r} "
                        f"(a connection {'starts' if side == 'start' else 'ends'} at "
                        f"{', '.join(ok)})")
        return None
    if unit_tuple is None and unit is not None:
        unit_tuple = units.get(unit)
    return kind, ty, unit_tuple, unit


def _binding_target(doc, components, owner, system_path, name):
    """(component, FMU variable) a parameter name resolves to, or None."""
    comps = {(c.system, c.name): c for d, c in components if d is doc}
    if owner is not None:
        comp = comps.get((system_path, owner))
        if comp is None or comp.model is None:
            return None
        v = comp.model.by_name.get(name)
        return (comp, v) if v is not None else None
    # system level: <element>.<variable>, elements possibly nested systems
    path, rest = system_path, name
    while "." in rest:
        head, rest_ = rest.split(".", 1)
        comp = comps.get((path, head))
        if comp is not None:
            if comp.model is None:
                return None
            v = comp.model.by_name.get(rest_)
            return (comp, v) if v is not None else None
        path, rest = _dotted(path, head), rest_
    return None


def _check_value(where, par, v: _Var, model: _Model, units, problems, conversions) -> None:
    el = next((c for c in par if _local(c.tag) in _SSP_TYPES), None)
    if el is None:
        return
    ty = _local(el.tag)
    value = el.get("value")
    if ty != v.kind:
        problems.append(f"{where}: a {ty} value for {v.name!r}, a {v.kind} variable")
        return
    if not v.settable():
        problems.append(f"{where}: {v.name!r} (causality {v.causality}, variability "
                        f"{v.variability}, initial {v.effective_initial()}) cannot be set "
                        "with fmi2SetXXX")
    if ty == "Enumeration":
        items = v.items() or []
        if items and value not in {n for n, _, _ in items}:
            problems.append(f"{where}: {value!r} is no item of {v.declared.name} ("
                            + ", ".join(n for n, _, _ in items) + ")")
        return
    if ty not in ("Real", "Integer"):
        return
    x = _num(value)
    if x is None:
        return
    unit = el.get("unit") if ty == "Real" else None
    if unit is not None:
        if unit not in units:
            problems.append(f"{where}: unit {unit!r} is not defined in the Units of its file")
        else:
            a, b = units[unit], _fmu_unit(model, v)
            if a is not None and b is not None:
                if a[0] != b[0]:
                    problems.append(f"{where}: unit {unit!r} and the FMU unit "
                                    f"{_unit_of(model, v)!r} have different dimensions")
                    return
                if (a[1], a[2]) != (b[1], b[2]):
                    conversions.append(f"{where}: {x:g} {unit} is "
                                       f"{((a[1] * x + a[2]) - b[2]) / b[1]:g} "
                                       f"{_unit_of(model, v)} (needs a conversion)")
                    x = ((a[1] * x + a[2]) - b[2]) / b[1]
    lo, hi = _num(v.attr("min")), _num(v.attr("max"))
    if lo is not None and x < lo:
        problems.append(f"{where}: {v.name} must be >= {v.attr('min')} but was {value}")
    if hi is not None and x > hi:
        problems.append(f"{where}: {v.name} must be <= {v.attr('max')} but was {value}")


def _mrcosim_check(path: Path, out: _Checks) -> None:
    from cosim.engine.ssp import open_system
    from cosim.errors import SystemDescriptionError
    t = time.perf_counter()
    try:
        with open_system(path, check=True):
            pass
    except SystemDescriptionError as e:
        out.add("mr-cosim run", "fail", "mr-cosim run cannot run it: " + _listing(
            [str(p) for p in e.problems] or [str(e)]), time.perf_counter() - t)
        return
    except Exception as e:
        out.add("mr-cosim run", "fail", f"mr-cosim run cannot read it: {type(e).__name__}: {e}",
                time.perf_counter() - t)
        return
    out.add("mr-cosim run", "pass", "mr-cosim run reads and accepts the system",
            time.perf_counter() - t)


def check_ssp(path, *, label: Optional[str] = None, experiment: Experiment = Experiment(),
              timeout: float = DEFAULT_TIMEOUT, file_timeout: float = DEFAULT_FILE_TIMEOUT,
              strict: bool = False, on_file: Optional[Callable[[dict], None]] = None,
              _csv_names: Optional[set] = None) -> List[dict]:
    """The SSP's own entry first, then one entry per distinct FMU it references."""
    path = Path(path)
    label = label or str(path)
    out = _Checks("ssp")
    fmu_entries: List[dict] = []
    tmp = None
    try:
        t = time.perf_counter()
        single = None
        archive = False
        if path.is_dir():
            root = path
            out.add("archive", "pass", "a folder with SystemStructure.ssd")
        elif path.suffix.lower() == ".ssd":
            root, single = path.parent, path
            out.add("archive", "pass", "a bare .ssd file")
        else:
            archive = True
            problem = None
            from cosim.engine.archive import check_archive, extract
            from cosim.errors import ArchiveError, CorruptArchiveError
            try:  # cosim.engine.archive's rules, before a byte is unpacked and again while unpacking
                infos = check_archive(path, kind="SSP")
                if "SystemStructure.ssd" not in {i.filename for i in infos}:
                    problem = "no SystemStructure.ssd at the root of the archive"
                else:
                    tmp = _temporary_folder()
                    extract(path, tmp, kind="SSP")
            except ArchiveError as e:
                problem = e.reason if isinstance(e, CorruptArchiveError) else \
                    f"the archive is refused: {e.reason}"
            if problem:
                out.add("archive", "fail", problem, time.perf_counter() - t)
                out.skip(SSP_CHECKS[1:], "the file is not an SSP")
                return [_entry(label, "ssp", out.items, strict)]
            root = tmp
            out.add("archive", "pass", "a ZIP archive with SystemStructure.ssd at its root",
                    time.perf_counter() - t)
        fmu_models: Dict[Path, tuple] = {}
        fmus = _ssp_checks(path, root, single, archive, out, fmu_models)
        _mrcosim_check(path, out)
        for fmu, users in fmus.items():
            try:
                inside = fmu.relative_to(root.resolve()).as_posix()
            except ValueError:
                inside = str(fmu)
            fmu_label = f"{label}!/{inside}" if archive else str(fmu)
            entry = check_fmu(fmu, label=fmu_label, experiment=experiment, timeout=timeout,
                              file_timeout=file_timeout, strict=strict, _csv_names=_csv_names)
            fmu_entries.append(entry)
            if on_file is not None:
                on_file(entry)
            used = f"used by {', '.join(users)}"
            out.add(f"FMU {inside}", "fail" if entry["errors"] else "pass",
                    f"{used}: {_summary(entry)}")
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    entry = _entry(label, "ssp", out.items, strict)
    if on_file is not None:
        on_file(entry)
    return [entry] + fmu_entries


# --------------------------------------------------------------------------- validate


def _positive(name: str, value, unit: str = " s") -> None:
    if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value)
                                  and value > 0):
        raise UsageError(f"{name} must be > 0{unit} and finite but was {value}")


def validate(paths: Iterable, *, experiment: Experiment = Experiment(),
             timeout: float = DEFAULT_TIMEOUT, file_timeout: float = DEFAULT_FILE_TIMEOUT,
             strict: bool = False, on_file: Optional[Callable[[dict], None]] = None) -> dict:
    """Check every path; the report that ``--json`` prints.

    Raises `UsageError` (before checking anything) for a missing path, one that is neither
    an FMU nor an SSP, or an option out of range. ``on_file(entry)`` is called as each
    file's entry is done (an SSP's FMUs before the SSP itself).
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise UsageError("no FMU or SSP file given")
    exp = experiment
    if exp.steps is not None and (isinstance(exp.steps, bool) or not isinstance(exp.steps, int)
                                  or exp.steps < 1):
        raise UsageError(f"--steps must be an integer >= 1 but was {exp.steps}")
    _positive("--step-size", exp.step_size)
    if exp.stop_time is not None and not math.isfinite(exp.stop_time):
        raise UsageError(f"--stop-time must be finite but was {exp.stop_time}")
    if exp.steps is not None and exp.stop_time is not None:
        raise UsageError("--steps and --stop-time both set the length of the simulation: give "
                         f"one (were {exp.steps} and {exp.stop_time:g})")
    _positive("--timeout", timeout)
    _positive("--file-timeout", file_timeout)
    kinds = [(p, _kind(p)) for p in paths]
    if exp.input_file is not None:
        if exp.excite:
            raise UsageError("--input and --excite both drive the inputs: give one")
        if not Path(exp.input_file).is_file():
            raise UsageError(f"--input: no such file: {exp.input_file}")
        if len(kinds) != 1 or kinds[0][1] != "fmu":
            raise UsageError("--input reads the inputs of one FMU: give exactly one .fmu "
                             f"(were {len(kinds)} path{'s' if len(kinds) != 1 else ''}"
                             + (", an SSP among them" if any(k == "ssp" for _, k in kinds)
                                else "") + ")")
    if exp.output_csv is not None:
        d = Path(exp.output_csv)
        if d.exists() and not d.is_dir():
            raise UsageError(f"--output-csv must be a folder but {d} is a file")
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UsageError(f"--output-csv {d}: cannot be created: {e}") from None
    files: List[dict] = []
    csv_names: set = set()
    for path, kind in kinds:
        if kind == "fmu":
            entry = check_fmu(path, experiment=exp, timeout=timeout, file_timeout=file_timeout,
                              strict=strict, _csv_names=csv_names)
            if on_file is not None:
                on_file(entry)
            files.append(entry)
        else:
            files += check_ssp(path, experiment=exp, timeout=timeout,
                               file_timeout=file_timeout, strict=strict, on_file=on_file,
                               _csv_names=csv_names)
    return {"files": files, "passed": all(f["passed"] for f in files), "strict": strict,
            "errors": sum(f["errors"] for f in files),
            "warnings": sum(f["warnings"] for f in files),
            "tool_errors": [f"{f['path']}: {e}" for f in files
                            for e in f.get("tool_errors", [])]}


# --------------------------------------------------------------------------- output

_RESULT = {("pass", "error"): "pass", ("pass", "warning"): "pass", ("pass", "info"): "info",
           ("fail", "error"): "ERROR", ("fail", "warning"): "WARNING", ("fail", "info"): "info",
           ("skip", "error"): "skip", ("skip", "warning"): "skip", ("skip", "info"): "skip"}


def format_file(entry: dict) -> str:
    """One file's table: check, result (pass, ERROR, WARNING, info, skip), message; a failed
    check's reference on the line after its message."""
    width = max([len(c["name"]) for c in entry["checks"]] + [5])
    lines = [f"{entry['path']} ({entry['kind'].upper()})",
             f"  {'check':<{width}}  {'result':<7}  message"]
    for c in entry["checks"]:
        result = _RESULT[(c["status"], c["severity"])]
        message = (c["message"] or "").splitlines() or [""]
        lines.append(f"  {c['name']:<{width}}  {result:<7}  {message[0]}")
        lines += [f"  {'':<{width}}  {'':<7}    {m}" for m in message[1:]]
        if c["status"] == "fail" and c["severity"] != "info":
            lines.append(f"  {'':<{width}}  {'':<7}    reference: {c['reference']}")
    lines.append(f"  -> {'passed' if entry['passed'] else 'FAILED'}: {_summary(entry)}")
    return "\n".join(lines)


def format_summary(report: dict) -> str:
    """The final line: ``validate: passed: ...`` or ``validate: FAILED: ...``."""
    files = report["files"]
    failed = [f["path"] for f in files if not f["passed"]]
    n = len(files)
    e, w = report["errors"], report["warnings"]
    counts = f"{e} error{'s' if e != 1 else ''}, {w} warning{'s' if w != 1 else ''}"
    mode = "--strict: warnings fail" if report.get("strict") else ""
    if not failed:
        return f"validate: passed: {n} file{'s' if n != 1 else ''}, {counts}" + (
            f" ({mode})" if mode else "")
    return (f"validate: FAILED: {len(failed)} of {n} file{'s' if n != 1 else ''} failed "
            f"({counts}{'; ' + mode if mode else ''}): {', '.join(failed)}")


def junit_xml(report: dict) -> str:
    """The report as JUnit XML: one testsuite per file, one testcase per check; a failure
    for a failed error (and, under ``strict``, a failed warning), skipped for a skipped
    check; the message, severity and reference in each testcase's system-out."""
    strict = report.get("strict", False)
    suites = []
    tot = collections.Counter()
    for f in report["files"]:
        cases = []
        n_fail = n_skip = 0
        seconds = 0.0
        for c in f["checks"]:
            seconds += c.get("seconds", 0.0)
            failing = c["status"] == "fail" and (c["severity"] == "error"
                                                 or (strict and c["severity"] == "warning"))
            body = []
            first = (c["message"] or "").splitlines()[0] if c["message"] else ""
            if failing:
                n_fail += 1
                detail = f"{c['message']}\nreference: {c['reference']}"
                body.append(f"      <failure type={_xml_attr(c['severity'])} "
                            f"message={_xml_attr(first)}>{_xml_escape(detail)}</failure>")
            elif c["status"] == "skip":
                n_skip += 1
                body.append(f"      <skipped message={_xml_attr(first)}/>")
            verdict = _RESULT[(c["status"], c["severity"])]
            text = (f"{verdict} ({c['severity']} check): {c['message']}\n"
                    f"reference: {c['reference']}")
            body.append(f"      <system-out>{_xml_escape(text)}</system-out>")
            cases.append(f"    <testcase classname={_xml_attr(f['path'])} "
                         f"name={_xml_attr(c['name'])} time=\"{c.get('seconds', 0.0):.3f}\">\n"
                         + "\n".join(body) + "\n    </testcase>")
        n = len(f["checks"])
        tot.update(tests=n, failures=n_fail, skipped=n_skip)
        suites.append(f"  <testsuite name={_xml_attr(f['path'])} tests=\"{n}\" "
                      f"failures=\"{n_fail}\" errors=\"0\" skipped=\"{n_skip}\" "
                      f"time=\"{seconds:.3f}\">\n"
                      f"    <properties>\n"
                      f"      <property name=\"kind\" value={_xml_attr(f['kind'])}/>\n"
                      f"      <property name=\"errors\" value=\"{f['errors']}\"/>\n"
                      f"      <property name=\"warnings\" value=\"{f['warnings']}\"/>\n"
                      f"    </properties>\n" + "\n".join(cases) + "\n  </testsuite>")
    return ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            f"<testsuites name=\"mr-cosim validate\" tests=\"{tot['tests']}\" "
            f"failures=\"{tot['failures']}\" errors=\"0\" skipped=\"{tot['skipped']}\">\n"
            + "\n".join(suites) + "\n</testsuites>\n")


def write_junit(report: dict, path) -> Path:
    path = Path(path)
    path.write_text(junit_xml(report), encoding="utf-8")
    return path


def severity_table() -> str:
    """The Markdown table of every check: kind, check, severity, reference (the README's)."""
    rows = ["| file | check | severity | reference |", "|---|---|---|---|"]
    for kind, checks in (("FMU", SEVERITIES["fmu"]), ("SSP", SEVERITIES["ssp"])):
        for name, (severity, reference) in checks.items():
            rows.append(f"| {kind} | {name} | {severity} | {reference.replace('|', '/')} |")
    rows.append(f"| SSP | FMU *path* | {_FMU_OF_SSP[0]} | {_FMU_OF_SSP[1]} |")
    return "\n".join(rows)


# --------------------------------------------------------------------------- command line


def _writable(path: Path, option: str) -> None:
    """`UsageError` unless ``path`` can be opened for writing (tried before the checks run,
    the file left as it was)."""
    from cosim.engine.lifecycle import os_error_message
    existed = path.exists()
    try:
        with open(path, "a", encoding="utf-8"):
            pass
    except OSError as e:
        raise UsageError(os_error_message(e, f"{option} {path} cannot be written")) from None
    if not existed:
        path.unlink(missing_ok=True)


def _cmd_validate(args) -> int:
    """Exit code 0: no error (with --strict: no warning either); 1: an error (or a warning
    under --strict); 2: a usage error (an output that cannot be written among them); 3: the
    checker itself failed (a temporary folder or an output it could not write while it
    ran: named on standard error, never counted as an FMU's error)."""
    from cosim.engine.lifecycle import os_error_message
    tool_errors: List[str] = []
    try:
        experiment = Experiment(stop_time=args.stop_time, step_size=args.step_size,
                                steps=args.steps, excite=args.excite,
                                input_file=Path(args.input) if args.input else None,
                                output_csv=Path(args.output_csv) if args.output_csv else None)

        def show(entry):
            if not args.json:
                print(format_file(entry) + "\n", flush=True)

        if args.junit:
            junit = Path(args.junit)
            if junit.is_dir() or not junit.absolute().parent.is_dir():
                raise UsageError(f"--junit must be a file in an existing folder but was {junit}")
            _writable(junit, "--junit")
        report = validate(args.paths, experiment=experiment, timeout=args.timeout,
                          file_timeout=args.file_timeout, strict=args.strict, on_file=show)
        tool_errors += report.get("tool_errors", [])
        if args.junit:
            try:
                write_junit(report, args.junit)
            except OSError as e:
                tool_errors.append(os_error_message(e, f"cannot write the JUnit report "
                                                       f"{args.junit}"))
    except UsageError as e:
        print(f"mr-cosim validate: error: {e}", file=sys.stderr)
        return 2
    except ToolError as e:
        print(f"mr-cosim validate: error: the checker itself failed: {e}", file=sys.stderr)
        return 3
    except KeyboardInterrupt as e:
        from cosim.errors import Interrupted
        if isinstance(e, Interrupted):
            raise  # the CLI's main says so and exits 128 + the signal's number
        print("mr-cosim validate: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # no traceback for a CLI user; the cause in one line
        print(f"mr-cosim validate: internal error: {type(e).__name__}: {e}", file=sys.stderr)
        return 3
    if args.json:
        from cosim.engine.results import strict_json
        print(json.dumps(strict_json(report), indent=2, allow_nan=False))
    else:
        print(format_summary(report))
    if tool_errors:  # the verdict above stands; the checker's own output is incomplete
        for e in tool_errors:
            print(f"mr-cosim validate: error: the checker itself failed: {e}", file=sys.stderr)
        return 3
    return 0 if report["passed"] else 1


def _number(kind, name):
    def parse(text):
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be {'an integer' if kind is int else 'a number'} but was "
                f"{text!r}") from None
    return parse


def _configure(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("paths", nargs="+", metavar="PATH",
                   help="FMI 2.0 co-simulation FMU (.fmu) or SSP (.ssp, .ssd, or a folder "
                        "with SystemStructure.ssd)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument("--junit", metavar="FILE", help="also write the report as JUnit XML")
    p.add_argument("--strict", action="store_true",
                   help="warnings fail too (exit code 1, JUnit failures)")
    p.add_argument("--output-csv", metavar="DIR",
                   help="write each FMU's simulated outputs as an FMI cross-check CSV into DIR")
    g = p.add_argument_group("the simulation (default: the DefaultExperiment; stopTime "
                             f"{DEFAULT_STOP:g} s after the start and stepSize "
                             f"{DEFAULT_STEP:g} s where it has none)")
    g.add_argument("--stop-time", type=_number(float, "--stop-time"), metavar="SECONDS",
                   help="simulate until this time")
    g.add_argument("--step-size", type=_number(float, "--step-size"), metavar="SECONDS",
                   help="communication step size")
    g.add_argument("--steps", type=_number(int, "--steps"), metavar="N",
                   help="simulate N communication steps (instead of until the stop time)")
    g.add_argument("--excite", action="store_true",
                   help="drive every Real input with a small deterministic signal around its "
                        "start value instead of holding the start value")
    g.add_argument("--input", metavar="CSV",
                   help="read the inputs (and parameters) of the one FMU from an FMI "
                        "cross-check CSV, interpolated as the FMU Compliance Checker does")
    p.add_argument("--timeout", type=_number(float, "--timeout"), default=DEFAULT_TIMEOUT,
                   metavar="SECONDS",
                   help="seconds a single check may take before the FMU counts as hung "
                        f"(default {DEFAULT_TIMEOUT:g})")
    p.add_argument("--file-timeout", type=_number(float, "--file-timeout"),
                   default=DEFAULT_FILE_TIMEOUT, metavar="SECONDS",
                   help="seconds the run checks of one FMU may take together "
                        f"(default {DEFAULT_FILE_TIMEOUT:g})")
    p.set_defaults(func=_cmd_validate)
    return p


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``validate`` on ``mr-cosim``'s subparsers; ``args.func(args)`` is the exit
    code."""
    return _configure(subparsers.add_parser(
        "validate", help="check FMI 2.0 co-simulation FMUs and SSP files for compliance",
        description="Model description and archive checks, then the default experiment and "
                    "the behavioural checks of every FMU in a child process; every check has "
                    "a severity from the FMI 2.0.4 standard. Exit code 0: no error (--strict: "
                    "and no warning), 1: an error, 2: usage error, 3: internal error."))


def main(argv=None) -> int:
    """``python -m cosim.validate.core PATH...`` (the same as ``mr-cosim validate``)."""
    from cosim.engine.lifecycle import deferred_signals, exit_code
    from cosim.errors import Interrupted
    parser = _configure(argparse.ArgumentParser(prog="mr-cosim validate"))
    args = parser.parse_args(argv)
    try:
        with deferred_signals():
            return args.func(args)
    except Interrupted as e:
        print(f"mr-cosim validate: {e}; stopped cleanly", file=sys.stderr)
        return exit_code(e)


if __name__ == "__main__":
    sys.exit(main())
