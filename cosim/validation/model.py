"""modelDescription.xml read into plain data (`Model`, `Var`, `Unit`, `SimpleType`, `Unknown`):
leniently, for the checks to judge (the schema check reports what is malformed). One reason
to change: what the checks need to know of a model description.
"""
from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple


BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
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

ALLOWED_INITIAL = {"A": {"exact"}, "B": {"approx", "calculated"},
                   "C": {"exact", "approx", "calculated"}, "D": set(), "E": set()}


def as_float(text: Optional[str]) -> Optional[float]:
    """``text`` as a float; None when it is missing or not a number."""
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        return None


def as_int(text: Optional[str]) -> Optional[int]:
    """``text`` as an int; None when it is missing or not an integer."""
    if text is None:
        return None
    try:
        return int(text.strip())
    except ValueError:
        return None


@dataclass
class Unit:
    """A Unit of UnitDefinitions: its BaseUnit exponents, factor and offset, its
    DisplayUnits."""

    name: str
    line: int
    base: Optional[tuple]  # exponents of BASE_UNITS, or None without BaseUnit
    factor: float = 1.0
    offset: float = 0.0
    display: Dict[str, Tuple[float, float, int]] = field(default_factory=dict)
    duplicate_display: List[str] = field(default_factory=list)


@dataclass
class SimpleType:
    """A SimpleType of TypeDefinitions: its base type, attributes and Enumeration items."""

    name: str
    line: int
    kind: Optional[str]
    attrs: dict
    items: List[Tuple[str, Optional[int], int]] = field(default_factory=list)


@dataclass
class Var:
    """A ScalarVariable: its index (from 1), line, name, value reference, causality,
    variability, initial as written, and its type element."""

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
    declared: Optional[SimpleType] = None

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
        if self.initial is not None and self.initial in ALLOWED_INITIAL[klass]:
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
class Unknown:
    """An Unknown of ModelStructure (Outputs, Derivatives or InitialUnknowns) as written."""

    list_name: str
    line: int
    index_text: Optional[str]
    deps_text: Optional[str]
    kinds_text: Optional[str]


@dataclass
class Model:
    """The parts of modelDescription.xml the checks need (`parse_model`)."""

    root: object
    version: str
    naming: str
    cs: Optional[dict]
    me: bool
    variables: List[Var]
    units: Dict[str, Unit]
    duplicate_units: List[Tuple[str, int]]
    types: Dict[str, SimpleType]
    duplicate_types: List[Tuple[str, int]]
    unknowns: Dict[str, Optional[List[Unknown]]]
    experiment: Optional[dict]
    categories: List[str]

    def var(self, index: int) -> Optional[Var]:
        return self.variables[index - 1] if 1 <= index <= len(self.variables) else None

    @property
    def by_name(self) -> Dict[str, Var]:
        return {v.name: v for v in self.variables}


def local_name(tag) -> str:
    """An element's tag without its namespace ("" for a comment)."""
    return tag.split("}")[-1] if isinstance(tag, str) else ""


def parse_model(root) -> Model:
    """The parts of modelDescription.xml the checks need, read leniently (the schema check
    reports what is malformed)."""
    units: Dict[str, Unit] = {}
    duplicate_units = []
    for u in root.iterfind("UnitDefinitions/Unit"):
        name = u.get("name", "")
        b = u.find("BaseUnit")
        base = factor = offset = None
        if b is not None:
            base = tuple(as_int(b.get(k, "0")) or 0 for k in BASE_UNITS)
            factor = as_float(b.get("factor", "1"))
            offset = as_float(b.get("offset", "0"))
        unit = Unit(name, u.sourceline, base, 1.0 if factor is None else factor,
                    0.0 if offset is None else offset)
        for d in u.iterfind("DisplayUnit"):
            dn = d.get("name", "")
            if dn in unit.display:
                unit.duplicate_display.append(dn)
            d_factor = as_float(d.get("factor", "1"))
            unit.display[dn] = (1.0 if d_factor is None else d_factor,
                                as_float(d.get("offset", "0")) or 0.0, d.sourceline)
        if name in units:
            duplicate_units.append((name, u.sourceline))
        units[name] = unit

    types: Dict[str, SimpleType] = {}
    duplicate_types = []
    for t in root.iterfind("TypeDefinitions/SimpleType"):
        name = t.get("name", "")
        child = next((c for c in t if local_name(c.tag) in _TYPES), None)
        st = SimpleType(name, t.sourceline, local_name(child.tag) if child is not None else None,
                        dict(child.attrib) if child is not None else {})
        if child is not None and st.kind == "Enumeration":
            st.items = [(it.get("name", ""), as_int(it.get("value")), it.sourceline)
                        for it in child.iterfind("Item")]
        if name in types:
            duplicate_types.append((name, t.sourceline))
        types[name] = st

    variables = []
    for i, sv in enumerate(root.iterfind("ModelVariables/ScalarVariable"), start=1):
        child = next((c for c in sv if local_name(c.tag) in _TYPES), None)
        kind = local_name(child.tag) if child is not None else None
        attrs = dict(child.attrib) if child is not None else {}
        v = Var(i, sv.sourceline, sv.get("name", ""), as_int(sv.get("valueReference")),
                sv.get("causality", "local"), sv.get("variability", "continuous"),
                sv.get("initial"), kind, attrs, dict(sv.attrib))
        if "declaredType" in attrs:
            v.declared = types.get(attrs["declaredType"])
        variables.append(v)

    unknowns: Dict[str, Optional[List[Unknown]]] = {}
    for name in ("Outputs", "Derivatives", "InitialUnknowns"):
        el = root.find(f"ModelStructure/{name}")
        unknowns[name] = None if el is None else [
            Unknown(name, u.sourceline, u.get("index"), u.get("dependencies"),
                    u.get("dependenciesKind")) for u in el.iterfind("Unknown")]
    cs = root.find("CoSimulation")
    de = root.find("DefaultExperiment")
    return Model(
        root=root, version=root.get("fmiVersion", ""),
        naming=root.get("variableNamingConvention", "flat"),
        cs=None if cs is None else dict(cs.attrib), me=root.find("ModelExchange") is not None,
        variables=variables, units=units, duplicate_units=duplicate_units, types=types,
        duplicate_types=duplicate_types, unknowns=unknowns,
        experiment=None if de is None else dict(de.attrib),
        categories=[c.get("name", "") for c in root.iterfind("LogCategories/Category")])


def unit_of(m: Model, v: Var) -> Optional[str]:
    """The unit of a Real variable (its own or its declaredType's); None for other types."""
    return v.attr("unit") if v.kind == "Real" else None


def read_fmu_model(path: Path) -> Tuple[Optional[Model], List[str]]:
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
    return parse_model(root), []
