"""Reading an SSP for its checks: the SSD and SSV trees valid against the SSP 1.0 schemas, the
units of a Units element, a component and its connectors, source URIs, the walk over the
systems nested in a system. The namespaces are the engine's
(`cosim.engine.ssp.NAMESPACES`). One reason to change: how an SSP's documents are read.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple
from urllib.parse import unquote, urlparse

from cosim.engine.ssp import NAMESPACES
from cosim.validation.model import BASE_UNITS, Model, Var, as_float, as_int, unit_of
from cosim.validation.schemas import ssp_schema


SSP_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


def ssp_tree(file: Path, label: str, schema_name: str, problems: List[str]):
    """``file`` parsed and valid against the SSP 1.0 schema ``schema_name``, or None with
    why appended to ``problems``."""
    from lxml import etree
    try:
        tree = etree.parse(str(file))
    except (etree.XMLSyntaxError, OSError) as e:
        problems.append(f"{label}: not well-formed XML: {e}")
        return None
    schema = ssp_schema(schema_name)
    if not schema.validate(tree):
        problems += [f"{label} line {e.line}: {e.message}" for e in schema.error_log]
        return None
    return tree


def ssp_units(parent) -> Dict[str, Optional[tuple]]:
    """``{unit name: (exponents..., factor, offset) or None}`` of an ssc Units element."""
    units = {}
    if parent is None:
        return units
    for u in parent.iterfind("ssc:Unit", NAMESPACES):
        b = u.find("ssc:BaseUnit", NAMESPACES)
        factor = as_float(b.get("factor", "1")) if b is not None else None
        units[u.get("name", "")] = None if b is None else (
            tuple(as_int(b.get(k, "0")) or 0 for k in BASE_UNITS),
            1.0 if factor is None else factor, as_float(b.get("offset", "0")) or 0.0)
    return units


def fmu_unit(model: Model, v: Var) -> Optional[tuple]:
    """The unit of an FMU variable as ``(exponents, factor, offset)``; None without a
    unit that has a BaseUnit."""
    name = unit_of(model, v)
    if name is None or name not in model.units or model.units[name].base is None:
        return None
    u = model.units[name]
    return (u.base, u.factor, u.offset)


def connector_type(c) -> Tuple[Optional[str], Optional[str]]:
    """``(type, unit)`` of an SSP connector's type element; ``(None, None)`` without one."""
    for t in SSP_TYPES:
        el = c.find(f"ssc:{t}", NAMESPACES)
        if el is not None:
            return t, el.get("unit")
    return None, None


@dataclass
class Component:
    """An ssd:Component with its connectors, and the FMU file and model description its
    source resolves to."""

    system: str          # dotted path of the enclosing system ("" for the top)
    name: str
    line: int
    mime: str
    source: Optional[str]
    fmu: Optional[Path]
    model: Optional[Model]
    connectors: Dict[str, tuple]  # name: (kind, type, unit, line)
    implementation: str
    element: object


@dataclass
class SspDoc:
    """One SSD of the SSP: its label, file, root element and Units, read once."""

    label: str           # the SSD's path inside the SSP
    file: Path
    root: object
    units: Dict[str, Optional[tuple]]
    systems: List[tuple] = field(default_factory=list)  # (path, element)


def ssd_files(root: Path, single: Optional[Path]) -> List[Path]:
    """The SSDs to check: ``single``, or SystemStructure.ssd and the other .ssd files at
    the root."""
    if single is not None:
        return [single]
    main = root / "SystemStructure.ssd"
    return [main] + sorted(p for p in root.glob("*.ssd") if p.name != "SystemStructure.ssd")


def resolve_source(base: Path, source: str) -> Tuple[Optional[Path], bool]:
    """(local path or None, relative?) of an SSP source URI."""
    parsed = urlparse(source)
    if parsed.scheme == "file":
        return Path(unquote(parsed.path)), False
    if parsed.scheme and len(parsed.scheme) > 1:
        return None, False
    return Path(os.path.normpath(base.absolute() / unquote(source))), not source.startswith("/")


def walk_systems(system, prefix: str):
    """(dotted path, system element) of ``system`` and the systems nested in it."""
    if system is None:
        return
    yield prefix, system
    for sub in system.iterfind("ssd:Elements/ssd:System", NAMESPACES):
        yield from walk_systems(sub, dotted(prefix, sub.get("name", "")))


def dotted(a: Optional[str], b: Optional[str]) -> str:
    """``a.b``, or the one of ``a`` and ``b`` that is given."""
    return b or "" if not a else f"{a}.{b}" if b else a
