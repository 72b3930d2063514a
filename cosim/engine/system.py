"""The system of FMUs as data, read from SSP 1.0 files and checked before any FMU loads.

A system is a set of FMU components, the connections between their variables, the
system's own input connectors (the road) and named parameter sets (SSP ``.ssv`` files).
`open_system` reads it from an ``.ssp`` archive, a folder holding ``SystemStructure.ssd``
or a bare ``.ssd`` file: each XML file is parsed once (lxml) and validated against the
SSP 1.0 schemas that fmpy ships (``fmpy.ssp.ssd.validate_tree``), and the `System` is read
from those trees.
`check_system` compares it with the FMUs' model descriptions (no FMU binary is loaded)
and returns **every** problem at once, each located at a component and connector, in
the style of ``fmpy.validation``::

    with open_system("fmus/FullVehicle.ssp") as system:      # checked on entry
        values = parameter_set(system, "skyhook")
        ...

An ``.ssp`` archive is unpacked into a temporary folder that is removed when the
``with`` block ends, also when reading or checking fails; `cosim.engine.archive` unpacks it,
within limits on unpacked size and compression ratio that are checked before a byte is
written (``MRSC_MAX_UNPACKED_BYTES``, ``MRSC_MAX_COMPRESSION_RATIO``), and `check_system`
holds every FMU's zip directory to the same checks before it reads its model description.

Nothing here knows the vehicle: the project's own system is defined in `cosim.car.system`.
"""
from __future__ import annotations

import difflib
import errno
import os
import shutil
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Mapping, Optional, Tuple, Union
from urllib.parse import unquote, urlparse

from cosim.engine.archive import check_archive, extract
from cosim.errors import ArchiveError, CorruptArchiveError, SystemDescriptionError, UsageError

__all__ = [
    "SSD_FILE_NAME",
    "FMU_TYPE",
    "Connection",
    "Component",
    "System",
    "Problem",
    "SystemDescriptionError",
    "open_system",
    "check_system",
    "binary_problems",
    "require_valid",
    "parameter_set",
]

#: Name of the system structure description at the root of an SSP.
SSD_FILE_NAME = "SystemStructure.ssd"
#: The SSP component type of an FMU (the default of ``ssd:Component/@type``).
FMU_TYPE = "application/x-fmu-sharedlibrary"
#: Prefix of the temporary folders that `open_system` unpacks ``.ssp`` archives into.
TEMP_PREFIX = "mrsc_ssp_"

_NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")

Value = Union[float, int, bool, str]
ParameterSet = Dict[Tuple[Optional[str], str], Value]


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class Connection:
    """One connection ``start_element.start_connector -> end_element.end_connector``.

    An element of ``None`` is the system itself: ``Connection(None, "road_FL", "vehicle",
    "road_FL")`` feeds the system input connector ``road_FL`` to the vehicle.
    """

    start_element: Optional[str]
    start_connector: str
    end_element: Optional[str]
    end_connector: str
    #: ``ssc:LinearTransformation`` (Real connections): ``end = factor * start + offset``,
    #: applied after any unit conversion (SSP 1.0, SystemStructureCommon.xsd)
    factor: float = 1.0
    offset: float = 0.0
    #: ``suppressUnitConversion="true"``: the value passes in the start's unit
    suppress_unit_conversion: bool = False

    @property
    def start(self) -> str:
        """``element.connector`` of the start, or the bare connector name of the system."""
        return _dotted(self.start_element, self.start_connector)

    @property
    def end(self) -> str:
        """``element.connector`` of the end, or the bare connector name of the system."""
        return _dotted(self.end_element, self.end_connector)

    def __str__(self) -> str:
        return f"{self.start} -> {self.end}"


@dataclass(frozen=True)
class Component:
    """One FMU instance of the system: its instance name and its ``.fmu`` file (absolute;
    inside the unpacked SSP folder when the system came from an ``.ssp``)."""

    name: str
    fmu: Path


@dataclass(frozen=True)
class System:
    """A system of FMUs as read from an SSD: plain data, no FMU loaded.

    Attributes
    ----------
    name : str
        The SSD's system name.
    root : Path
        Folder the component sources are relative to (the unpacked SSP, the folder that
        holds the SSD).
    components : tuple of Component
        In the SSD's order.
    connections : tuple of Connection
        In the SSD's order.
    inputs : tuple of str
        Names of the system's input connectors (fed by the master, e.g. the road).
    parameter_sets : dict
        ``{set name: {(component, variable): value}}``; values are ``float`` (Real),
        ``int`` (Integer; Enumeration: the value of the item an ``ssv:Enumeration`` names),
        ``bool`` (Boolean) or ``str``. Every ``.ssv`` in ``resources/`` and every set bound
        in the SSD, keyed by the ``ParameterSet``'s ``name``; a set of the component-level
        bindings and a file of the same name are one set if they agree where both give a
        value.
    default_parameter_set : str or None
        Name of the set that the SSD's system-level ``ParameterBinding`` applies.
    ssd_connectors : dict
        ``{element or None (the system): {connector: (kind, type or None)}}`` as declared
        in the SSD; `check_system` compares them with the FMUs. Empty for a system built in
        code.
    source : Path or None
        The file or folder the system was read from, for messages.
    connector_units, units : dict
        The units the SSD's connectors declare and the SSD's unit definitions, from which
        `connection_maps` converts between connectors of different units.
    """

    name: str
    root: Path
    components: tuple
    connections: tuple
    inputs: Tuple[str, ...]
    parameter_sets: Dict[str, ParameterSet]
    default_parameter_set: Optional[str]
    ssd_connectors: Mapping = field(default_factory=dict)
    source: Optional[Path] = None
    #: ``{element or None: {connector: unit name}}``: the units the SSD's connectors declare
    #: (``<ssc:Real unit="mm"/>``)
    connector_units: Mapping = field(default_factory=dict)
    #: ``{unit name: BaseUnit exponents and factor, offset}`` from the SSD's ``ssd:Units``
    #: (``{"m": 1, "factor": 0.001, "offset": 0.0}``; exponents not given are 0)
    units: Mapping = field(default_factory=dict)

    def component(self, name: str) -> Component:
        """The component called ``name``; ``KeyError`` naming the known ones otherwise."""
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(f"no component {name!r} in system {self.name!r}; components: "
                       + ", ".join(c.name for c in self.components))


@dataclass(frozen=True)
class Problem:
    """One problem of a system description, located at a component (``element``) and a
    connector or variable; either may be ``None`` (``None`` element with a connector: a
    connector of the system itself; both ``None``: the file as a whole)."""

    element: Optional[str]
    connector: Optional[str]
    message: str

    def __str__(self) -> str:
        if self.element is None and self.connector is None:
            return self.message
        return f"{_dotted(self.element, self.connector)}: {self.message}"


def _dotted(element: Optional[str], connector: Optional[str]) -> str:
    if element is None:
        return connector or ""
    if connector is None:
        return element
    return f"{element}.{connector}"


def _did_you_mean(name: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


# --------------------------------------------------------------------------- reading


@contextmanager
def open_system(path, *, check: bool = True, temp_dir=None) -> Iterator[System]:
    """Read a system description; a context manager that yields a `System`.

    Parameters
    ----------
    path : str or Path
        An ``.ssp`` archive (any file that is not ``.ssd`` is read as one), a folder that
        holds ``SystemStructure.ssd``, or a bare ``.ssd`` file; component sources and
        parameter-set files are relative to the SSD.
    check : bool
        Run `check_system` on entry and raise `SystemDescriptionError` listing every
        problem (default). ``False`` yields the system as read.
    temp_dir : str or Path, optional
        Parent of the temporary folder an ``.ssp`` is unpacked into (default: the
        system's temporary folder). The folder is always removed when the block ends.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    SystemDescriptionError
        Not a zip, a truncated or corrupt one, an archive refused by `cosim.engine.archive` (its
        unpacked size or compression ratio above the limits, an absolute, ``..`` or
        symbolic-link entry), no ``SystemStructure.ssd``, XML that is not well-formed or
        fails the SSP 1.0 schemas, a parameter binding whose file is missing, a Real
        parameter value that is not finite, constructs this master does not support, and
        (with ``check``) every problem of `check_system`.
    OSError
        The archive does not fit in the free space of the temporary folder (``ENOSPC``).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise UsageError(f"system must be a path (str or os.PathLike) to an .ssp archive, a "
                         f"folder holding {SSD_FILE_NAME} or an .ssd file but was {path!r} "
                         f"({type(path).__name__})")
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(errno.ENOENT, "system description not found", str(path))
    tmp = None
    try:
        if path.is_dir():
            root, ssd_file, archive = path, path / SSD_FILE_NAME, None
            if not ssd_file.is_file():
                raise SystemDescriptionError(path, [Problem(
                    None, None, f"no {SSD_FILE_NAME} in this folder (a system folder holds "
                                f"{SSD_FILE_NAME} and the files it references)")])
        elif path.suffix.lower() == ".ssd":
            root, ssd_file, archive = path.parent, path, None
        else:
            from cosim.engine.lifecycle import make_temporary_directory
            tmp = make_temporary_directory("ssp", temp_dir)
            _unpack(path, tmp)
            root, ssd_file, archive = tmp, tmp / SSD_FILE_NAME, path
        system = _read(path, root, ssd_file, archive)
        if check:
            require_valid(system)
        yield system
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _unpack(path: Path, into: Path) -> None:
    """The archive into ``into`` through `cosim.engine.archive` (limits on unpacked size and
    compression ratio, refused entry names, truncated archives; nothing written before the
    checks pass). An operating-system error (a full disk) goes on as the ``OSError``."""
    try:
        infos = check_archive(path, path, kind="SSP")
        names = [i.filename for i in infos]
        if SSD_FILE_NAME not in names:
            shown = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
            raise SystemDescriptionError(path, [Problem(
                None, None, f"not an SSP: no {SSD_FILE_NAME} at the root of the archive "
                            f"(it holds: {shown or 'nothing'})")])
        extract(path, into, path, kind="SSP")
    except ArchiveError as e:
        raise SystemDescriptionError(path, [Problem(None, None, e.reason)]) from None


def _source_path(base: Path, source: str) -> Optional[Path]:
    """The local file an SSP source URI names, or None for a URI this reader cannot open."""
    parsed = urlparse(source)
    if parsed.scheme == "file":
        return Path(unquote(parsed.path))
    if parsed.scheme and len(parsed.scheme) > 1:  # http:, https:, ... (not C:\)
        return None
    return Path(os.path.normpath(base.absolute() / unquote(source)))


def _rel(path: Path, root: Path) -> str:
    try:
        return path.relative_to(root.absolute()).as_posix()
    except ValueError:
        return str(path)


def _parse_and_validate(file: Path, label: str, schema: str, problems: List[Problem]):
    """Parse ``file`` with lxml and validate it with fmpy's SSP schema; None on failure."""
    from fmpy.ssp.ssd import validate_tree
    from lxml import etree
    try:
        tree = etree.parse(str(file))
    except etree.XMLSyntaxError as e:
        problems.append(Problem(None, None, f"{label}: not well-formed XML: {e}"))
        return None
    except OSError as e:
        problems.append(Problem(None, None, f"{label}: cannot be read: {e}"))
        return None
    try:
        validate_tree(tree.getroot(), schema)
    except Exception as e:  # fmpy raises a bare Exception with one line per schema error
        lines = str(e).splitlines()[1:] or [str(e)]
        for line in lines:
            problems.append(Problem(None, None, f"{label}: fails the SSP 1.0 schema "
                                                f"({schema}): {line.strip()}"))
        return None
    return tree


def _read(path: Path, root: Path, ssd_file: Path, archive: Optional[Path]) -> System:
    """Parse and validate every XML file once (so that each error names its file), then read
    the system from those trees."""
    problems: List[Problem] = []
    ssd_label = _rel(ssd_file.absolute(), root)
    tree = _parse_and_validate(ssd_file, ssd_label, "SystemStructureDescription.xsd", problems)
    if tree is None:
        raise SystemDescriptionError(path, problems)
    ssd_root = tree.getroot()
    base = ssd_file.parent

    # files the SSD references through parameter bindings, and every .ssv in resources/
    bound: Dict[str, Path] = {}
    for b in ssd_root.iterfind(".//ssd:ParameterBinding[@source]", _NS):
        source = b.get("source")
        file = _source_path(base, source)
        if file is None:
            problems.append(Problem(None, None, f"{ssd_label}: ParameterBinding source "
                                                f"{source!r} is not a local file"))
        elif not file.is_file():
            problems.append(Problem(None, None, f"{ssd_label}: ParameterBinding source "
                                                f"{source!r} not found"))
        else:
            bound[source] = file
    ssv_files = {f.absolute() for f in bound.values() if f.suffix.lower() == ".ssv"}
    ssv_files |= {f.absolute() for f in (root / "resources").glob("*.ssv")}
    ssv_trees = {file: _parse_and_validate(file, _rel(file, root),
                                           "SystemStructureParameterValues.xsd", problems)
                 for file in sorted(ssv_files)}
    problems += _unsupported(ssd_root, ssd_label)
    if problems:
        raise SystemDescriptionError(path, problems)

    system_el = ssd_root.find("ssd:System", _NS)
    components = []
    for element in system_el.iterfind("ssd:Elements/ssd:Component", _NS):
        fmu = _source_path(base, element.get("source"))
        if fmu is None:
            problems.append(Problem(element.get("name"), None, "component source "
                                    f"{element.get('source')!r} is not a local file"))
            continue
        components.append(Component(element.get("name"), fmu))

    inputs = tuple(c.get("name") for c in system_el.iterfind("ssd:Connectors/ssd:Connector", _NS)
                   if c.get("kind") == "input")
    connections = tuple(_connection(c) for c in
                        system_el.iterfind("ssd:Connections/ssd:Connection", _NS))

    parameter_sets: Dict[str, ParameterSet] = {}
    origin: Dict[str, str] = {}
    origin_file: Dict[str, Optional[Path]] = {}
    item_value = _item_values(components)
    # sets from the component-level bindings, which leave out what libcosim cannot read
    # (FMI Enumerations, see cosim.car.system): a file of the same name may add to them
    partial: set = set()

    def add(ps, where: str, file: Optional[Path] = None):
        name = ps.name
        if name in parameter_sets and file is not None and origin_file.get(name) == file:
            return  # the same file, bound in the SSD and found in resources/
        first: Dict[str, _Parameter] = {}
        for p in ps.parameters:  # a parameter given twice: which value is meant is unknown
            if p.name in first:
                at = [f"line {q.line}" if q.line else f"its {k}th parameter"
                      for k, q in ((ps.parameters.index(first[p.name]) + 1, first[p.name]),
                                   (ps.parameters.index(p) + 1, p))]
                problems.append(Problem(None, None, (
                    f"parameter set {name!r} in {where} gives {p.name} twice, at {at[0]} "
                    f"({first[p.name].value!r}) and at {at[1]} ({p.value!r}); give each "
                    "parameter once")))
            first.setdefault(p.name, p)
        values = {_split_name(p.name): _checked_value(p.type, p.value, p.name, where, problems,
                                                      item_value)
                  for p in ps.parameters}
        if name in parameter_sets:
            if name in partial and _agree(parameter_sets[name], values):
                values = {**parameter_sets[name], **values}
                partial.discard(name)
            elif not _same_values(parameter_sets[name], values):
                problems.append(Problem(None, None, f"parameter set name {name!r} is used by "
                                                    f"both {origin[name]} and {where}"))
                return
        parameter_sets[name], origin[name], origin_file[name] = values, where, file

    default = None
    for binding in system_el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", _NS):
        source = binding.get("source")
        if source:
            file = bound[source]
            sets = [ssv_trees[file.absolute()].getroot()] if file.suffix.lower() == ".ssv" \
                else []
        else:
            file = None
            sets = binding.findall("ssd:ParameterValues/ssv:ParameterSet", _NS)
        for element in sets:
            ps = _ParameterSet.of(element)
            add(ps, _rel(file, root) if file is not None else f"{ssd_label} (inline)",
                None if file is None else file.absolute())
            default = ps.name
    # inline component-level bindings (what libcosim reads): one set per ParameterSet name,
    # the union over the components, names prefixed with the component
    by_component: Dict[str, ParameterSet] = {}
    for element in ssd_root.iterfind("ssd:System/ssd:Elements/ssd:Component", _NS):
        for pset in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding/"
                                     "ssd:ParameterValues/ssv:ParameterSet", _NS):
            values = by_component.setdefault(pset.get("name"), {})
            for p in pset.iterfind("ssv:Parameters/ssv:Parameter", _NS):
                type_ = next((t for t in _TYPES if p.find(f"ssv:{t}", _NS) is not None), None)
                if type_ is None:
                    continue
                values[(element.get("name"), p.get("name"))] = _checked_value(
                    type_, p.find(f"ssv:{type_}", _NS).get("value"),
                    f"{element.get('name')}.{p.get('name')}",
                    f"{ssd_label} (component-level binding of {element.get('name')!r})",
                    problems, item_value)
    for name, values in by_component.items():
        if name in parameter_sets and not _agree(parameter_sets[name], values):
            problems.append(Problem(None, None, f"parameter set name {name!r} is used by the "
                                                f"component-level bindings and by "
                                                f"{origin[name]} with other values"))
        if name in parameter_sets:
            values = {**parameter_sets[name], **values}
        else:
            partial.add(name)
        parameter_sets[name], origin[name] = values, f"{ssd_label} (component bindings)"
        origin_file[name] = None
        if default is None:
            default = name
    for file, tree_ in ssv_trees.items():
        add(_ParameterSet.of(tree_.getroot()), _rel(file, root), file.absolute())
    if problems:
        raise SystemDescriptionError(path, problems)

    return System(
        name=system_el.get("name"), root=root.absolute(), components=tuple(components),
        connections=connections, inputs=inputs, parameter_sets=parameter_sets,
        default_parameter_set=default, ssd_connectors=_declared_connectors(ssd_root),
        source=path, connector_units=_connector_units(ssd_root), units=_ssd_units(ssd_root))


def _connection(element) -> Connection:
    """An ``ssd:Connection`` with its ``ssc:LinearTransformation``, if any (the other
    transformations are refused by `_unsupported`)."""
    factor, offset = 1.0, 0.0
    linear = element.find("ssc:LinearTransformation", _NS)
    if linear is not None:
        factor = float(linear.get("factor", "1.0"))
        offset = float(linear.get("offset", "0.0"))
    return Connection(element.get("startElement"), element.get("startConnector"),
                      element.get("endElement"), element.get("endConnector"), factor, offset,
                      element.get("suppressUnitConversion", "false").strip() in ("true", "1"))


_BASE_UNIT_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _ssd_units(ssd_root) -> Dict[str, dict]:
    """``ssd:Units``: ``{name: {"kg": 0, ..., "factor": 1.0, "offset": 0.0}}``."""
    out = {}
    for unit in ssd_root.iterfind("ssd:Units/ssc:Unit", _NS):
        base = unit.find("ssc:BaseUnit", _NS)
        attrs = {} if base is None else base.attrib
        out[unit.get("name")] = {**{e: int(attrs.get(e, 0)) for e in _BASE_UNIT_EXPONENTS},
                                 "factor": float(attrs.get("factor", 1.0)),
                                 "offset": float(attrs.get("offset", 0.0))}
    return out


def _connector_units(ssd_root) -> Dict[Optional[str], Dict[str, str]]:
    def units(element):
        out = {}
        for c in element.iterfind("ssd:Connectors/ssd:Connector", _NS):
            real = c.find("ssc:Real", _NS)
            if real is not None and real.get("unit"):
                out[c.get("name")] = real.get("unit")
        return out
    system = ssd_root.find("ssd:System", _NS)
    declared = {None: units(system)}
    for child in system.iterfind("ssd:Elements/ssd:Component", _NS):
        declared[child.get("name")] = units(child)
    return declared


@dataclass(frozen=True)
class _Parameter:
    name: str
    type: Optional[str]
    value: Optional[str]
    line: Optional[int] = None  # in its file (lxml's sourceline), for messages


@dataclass(frozen=True)
class _ParameterSet:
    """An ``ssv:ParameterSet`` element as read: its name and its parameters (the type is the
    tag of the value element, ``Real``, ``Integer``, ``Boolean``, ``String``,
    ``Enumeration``; the value the attribute's text)."""

    name: str
    parameters: tuple

    @classmethod
    def of(cls, element) -> "_ParameterSet":
        params = []
        for p in element.iterfind("ssv:Parameters/ssv:Parameter", _NS):
            typed = next((c for c in p if isinstance(c.tag, str)
                          and c.tag.split("}")[-1] in _SSV_TYPES), None)
            params.append(_Parameter(p.get("name"),
                                     None if typed is None else typed.tag.split("}")[-1],
                                     None if typed is None else typed.get("value"),
                                     getattr(p, "sourceline", None)))
        return cls(element.get("name"), tuple(params))


_SSV_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


def _unsupported(ssd_root, label: str) -> List[Problem]:
    """SSP constructs that are valid but that this master does not implement."""
    problems = []
    system = ssd_root.find("ssd:System", _NS)
    for child in system.iterfind("ssd:Elements/*", _NS):
        tag = child.tag.split("}")[1]
        name = child.get("name")
        if tag != "Component":
            problems.append(Problem(name, None, f"{tag} elements are not supported (only FMU "
                                                "components)"))
            continue
        kind = child.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            problems.append(Problem(name, None, f"component type {kind!r} is not supported "
                                                f"(only {FMU_TYPE!r})"))
        for b in child.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", _NS):
            if b.get("source") is not None or b.find("ssd:ParameterValues", _NS) is None:
                problems.append(Problem(name, None, "component-level ParameterBindings are "
                                                    "supported inline only (ParameterValues "
                                                    "with a ParameterSet); bind files at the "
                                                    "system level with names "
                                                    "<component>.<variable>"))
            if b.find("ssd:ParameterMapping", _NS) is not None or b.get("prefix"):
                problems.append(Problem(name, None, "component-level ParameterMapping and "
                                                    "prefix are not supported"))
    for c in system.iterfind("ssd:Connectors/ssd:Connector", _NS):
        if c.get("kind") != "input":
            problems.append(Problem(None, c.get("name"), f"system connector of kind "
                                                         f"{c.get('kind')!r} is not supported "
                                                         "(only 'input')"))
    for c in system.iterfind("ssd:Connections/ssd:Connection", _NS):
        for child in c:
            tag = child.tag.split("}")[1] if isinstance(child.tag, str) else ""
            if tag not in ("Annotations", "LinearTransformation", ""):
                problems.append(Problem(c.get("endElement"), c.get("endConnector"),
                                        f"connection transformation {tag} is not supported "
                                        "(only ssc:LinearTransformation, on Real connections)"))
    bindings = system.findall("ssd:ParameterBindings/ssd:ParameterBinding", _NS)
    if len(bindings) > 1:
        problems.append(Problem(None, None, f"{label}: {len(bindings)} system-level "
                                            "ParameterBindings; one is supported"))
    for b in bindings:
        if b.find("ssd:ParameterMapping", _NS) is not None:
            problems.append(Problem(None, None, f"{label}: ParameterMapping is not supported"))
        if b.get("prefix"):
            problems.append(Problem(None, None, f"{label}: ParameterBinding prefix "
                                                f"{b.get('prefix')!r} is not supported"))
    if system.find("ssd:SignalDictionaries", _NS) is not None:
        problems.append(Problem(None, None, f"{label}: SignalDictionaries are not supported"))
    return problems


def _declared_connectors(ssd_root) -> Dict[Optional[str], Dict[str, tuple]]:
    def connectors(element):
        out = {}
        for c in element.iterfind("ssd:Connectors/ssd:Connector", _NS):
            type_ = next((t for t in _TYPES if c.find(f"ssc:{t}", _NS) is not None), None)
            out[c.get("name")] = (c.get("kind"), type_)
        return out
    system = ssd_root.find("ssd:System", _NS)
    declared = {None: connectors(system)}
    for child in system.iterfind("ssd:Elements/ssd:Component", _NS):
        declared[child.get("name")] = connectors(child)
    return declared


def _split_name(name: str) -> Tuple[Optional[str], str]:
    """``"damper_FL.passive"`` -> ``("damper_FL", "passive")``; no dot -> ``(None, name)``."""
    element, dot, rest = name.partition(".")
    return (element, rest) if dot else (None, name)


def _parameter_key(key) -> Tuple[Optional[str], str]:
    """An override's key, ``"component.variable"`` (`_split_name`) or a ``(component,
    variable)`` pair."""
    return _split_name(key) if isinstance(key, str) else tuple(key)


def _item_values(components):
    """A function ``(name, text) -> value`` that gives the value of the ``ssv:Enumeration``
    item ``text`` (SSP 1.0 writes an enumeration parameter by its item's name) from the
    model description of the component that ``name`` (``component.variable``) names; the
    text itself when the component, its FMU or the variable is unknown, the variable is no
    FMI Enumeration or the text no item's name: `check_system` then reports it (a wrong
    name as a value that is not one of the items, which it lists)."""
    fmus = {c.name: c.fmu for c in components}
    variables: Dict[str, Optional[dict]] = {}

    def value(name: str, text: str) -> Value:
        element, variable = _split_name(name)
        if element not in fmus:
            return text
        if element not in variables:
            from fmpy import read_model_description
            try:
                md = read_model_description(str(fmus[element]), validate=False)
                variables[element] = {v.name: v for v in md.modelVariables}
            except Exception:  # a missing or broken FMU: check_system names it
                variables[element] = None
        var = (variables[element] or {}).get(variable)
        if var is None or var.type != "Enumeration":
            return text
        from cosim.engine.params import check_value
        from cosim.errors import ParameterError
        try:
            return check_value(var, text.strip(), name)
        except ParameterError:
            return text

    return value


def _checked_value(type_: str, text: str, name: str, where: str,
                   problems: List[Problem], item_value=None) -> Value:
    """`_value`, and a problem naming the file, the parameter and the value for a Real that
    is not finite (``NaN``, ``INF`` and ``-INF`` are valid xs:double, but no parameter takes
    them: `cosim.engine.params.check_value` refuses them on every path). An Enumeration's item
    name becomes the item's value through ``item_value`` (`_item_values`)."""
    if type_ == "Enumeration" and item_value is not None:
        return item_value(name, text)
    value = _value(type_, text)
    if type_ == "Real":
        from types import SimpleNamespace

        from cosim.engine.params import check_value, describe_accepted
        from cosim.errors import ParameterError
        var = SimpleNamespace(type="Real", min=None, max=None, name=name)
        try:
            check_value(var, value, name)
        except ParameterError:
            problems.append(Problem(None, None, f"{where}: parameter {name} must be "
                                                f"{describe_accepted(var)} (Real) but was "
                                                f"{text.strip()!r}"))
    return value


def _agree(a: ParameterSet, b: ParameterSet) -> bool:
    """Equal values wherever both sets give one (one set may give more)."""
    common = a.keys() & b.keys()
    return _same_values({k: a[k] for k in common}, {k: b[k] for k in common})


def _same_values(a: ParameterSet, b: ParameterSet) -> bool:
    """Equal parameter sets, a NaN equal to a NaN (it is refused on its own, once)."""
    def key(values):
        return {k: repr(v) for k, v in values.items()}
    return key(a) == key(b)


def _value(type_: str, text: str) -> Value:
    if type_ == "Real":
        return float(text)
    if type_ == "Integer":
        return int(text)
    if type_ == "Boolean":
        return text.strip() in ("true", "1")
    return text


# --------------------------------------------------------------------------- checking

def binary_problems(system: System, model_descriptions: dict) -> List[Problem]:
    """The components whose FMU has no co-simulation binary for this platform
    (``binaries/<platform>/<modelIdentifier><extension>``, fmpy's platform: linux64,
    win64, darwin64): what `check_system` leaves to the master that loads them, told
    before any FMU loads. ``model_descriptions``: ``{FMU path: model description}`` as
    `check_system` fills it."""
    import zipfile

    from fmpy import platform, sharedLibraryExtension
    problems = []
    for comp in system.components:
        md = model_descriptions.get(Path(comp.fmu))
        if md is None or isinstance(md, Exception) or md.coSimulation is None:
            continue
        binary = f"binaries/{platform}/{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
        try:
            with zipfile.ZipFile(comp.fmu) as z:
                names = z.namelist()
        except (OSError, zipfile.BadZipFile):
            continue  # check_system has named it
        if binary not in names:
            have = sorted({n.split("/")[1] for n in names
                           if n.startswith("binaries/") and n.count("/") >= 2 and
                           n.split("/")[2]})
            problems.append(Problem(comp.name, None, (
                f"{Path(comp.fmu).name} has no binary for this platform ({binary} is missing; "
                f"it has binaries for {', '.join(have) if have else 'no platform'}): build "
                f"the FMU for {platform}, or run it where it was built")))
    return problems


def check_system(system: System, *,
                 model_descriptions: Optional[dict] = None) -> List[Problem]:
    """Every problem of ``system`` against its FMUs' model descriptions, at once.

    Reads each FMU's ``modelDescription.xml`` with ``fmpy.read_model_description``; no
    binary is loaded. An empty list means the system can be instantiated. An FMU input
    that no connection drives is no problem: it keeps its start value (FMI 2.0, SSP 1.0;
    `cosim.engine.connections.unconnected_inputs` lists them).

    Parameters
    ----------
    system : System
    model_descriptions : dict, optional
        ``{FMU path: fmpy ModelDescription}``, filled with what is read here (and used where
        already there), so that a caller reads each model description once.

    Returns
    -------
    list of Problem
        Missing or unreadable FMU files; components named twice; connections with an
        unknown component, system connector or variable (with a suggestion when one is
        close), a wrong causality, differing types, a LinearTransformation on a connection
        that is not Real; inputs connected twice; system inputs that drive nothing; SSD
        connectors that disagree with the FMU; connectors of different units that cannot
        be converted (`connection_maps`);
        parameter sets naming an unknown component or variable, a variable that is not a
        parameter, or a value of the wrong type or out of range.
    """
    from fmpy import read_model_description

    problems: List[Problem] = []
    root = Path(system.root)

    # -- components and their model descriptions
    # component -> {variable name: fmpy ScalarVariable}; None: FMU missing or unreadable
    variables: Dict[str, Optional[dict]] = {}
    fmu_of: Dict[str, str] = {}
    read_cache: Dict[Path, object] = {} if model_descriptions is None else model_descriptions
    for comp in system.components:
        if comp.name in variables:
            problems.append(Problem(comp.name, None, "component name is used more than once"))
            continue
        fmu = Path(comp.fmu)
        fmu_of[comp.name] = label = _rel(fmu.absolute(), root)
        if not fmu.is_file():
            problems.append(Problem(comp.name, None, f"FMU file not found: {label}"))
            variables[comp.name] = None
            continue
        if fmu not in read_cache:
            try:  # its zip directory first: a zip bomb, a refused entry, a truncated file
                check_archive(fmu, label, kind="FMU")
                read_cache[fmu] = read_model_description(str(fmu))
            except Exception as e:
                read_cache[fmu] = e
        md = read_cache[fmu]
        if isinstance(md, ArchiveError):
            problems.append(Problem(comp.name, None, (
                f"cannot read the model description of {label}: BadZipFile: {md.reason}"
                if isinstance(md, CorruptArchiveError) else str(md))))
            variables[comp.name] = None
            continue
        if isinstance(md, Exception):
            problems.append(Problem(comp.name, None, f"cannot read the model description of "
                                                     f"{label}: {type(md).__name__}: {md}"))
            variables[comp.name] = None
            continue
        if md.fmiVersion != "2.0":
            problems.append(Problem(comp.name, None, f"{label} is an FMI {md.fmiVersion} FMU; "
                                                     "only FMI 2.0 is supported"))
        if md.coSimulation is None:
            problems.append(Problem(comp.name, None, f"{label} does not support "
                                                     "co-simulation"))
        variables[comp.name] = {v.name: v for v in md.modelVariables}

    def lookup(element, connector, where):
        """The FMU variable, or None after reporting why (None also: FMU unreadable)."""
        if element not in variables:
            problems.append(Problem(element, connector, f"unknown component {element!r} {where}"
                                    f"{_did_you_mean(element, variables)} (components: "
                                    f"{', '.join(variables) or 'none'})"))
            return None
        table = variables[element]
        if table is None:
            return None  # already reported: missing or unreadable FMU
        if connector not in table:
            problems.append(Problem(element, connector, f"unknown variable in "
                                    f"{fmu_of[element]} {where}"
                                    f"{_did_you_mean(connector, table)}"))
            return None
        return table[connector]

    system_types = {name: t for name, (kind, t) in system.ssd_connectors.get(None, {}).items()}

    # -- connections
    driven: Dict[Tuple[Optional[str], str], List[Connection]] = {}
    used_inputs = set()
    for conn in system.connections:
        where = f"(in connection {conn})"
        start_type = end_type = None
        if conn.start_element is None:
            if conn.start_connector not in system.inputs:
                problems.append(Problem(None, conn.start_connector, f"unknown system input "
                                        f"connector {where}"
                                        f"{_did_you_mean(conn.start_connector, system.inputs)} "
                                        f"(system inputs: {', '.join(system.inputs) or 'none'})"))
            else:
                used_inputs.add(conn.start_connector)
                start_type = system_types.get(conn.start_connector)
        else:
            var = lookup(conn.start_element, conn.start_connector, where)
            if var is not None:
                start_type = var.type
                if var.causality not in ("output", "calculatedParameter"):
                    problems.append(Problem(conn.start_element, conn.start_connector,
                                            "Only variables with causality 'output' or "
                                            "'calculated parameter' may be used as source "
                                            f"variables in a connection; this one has causality "
                                            f"{var.causality!r} {where}"))
        if conn.end_element is None:
            problems.append(Problem(None, conn.end_connector, "connections to system "
                                    f"connectors are not supported {where}"))
        else:
            var = lookup(conn.end_element, conn.end_connector, where)
            if var is not None:
                end_type = var.type
                if var.causality != "input":
                    problems.append(Problem(conn.end_element, conn.end_connector,
                                            "Only variables with causality 'input' may be used "
                                            "as target variables in a connection; this one has "
                                            f"causality {var.causality!r} {where}"))
            driven.setdefault((conn.end_element, conn.end_connector), []).append(conn)
        if start_type is not None and end_type is not None and start_type != end_type:
            problems.append(Problem(conn.end_element, conn.end_connector,
                                    f"Variable types differ: {conn.start} is {start_type}, "
                                    f"{conn.end} is {end_type} {where}"))
        elif (conn.factor, conn.offset) != (1.0, 0.0) and "Real" not in (start_type, end_type) \
                and (start_type or end_type) is not None:
            problems.append(Problem(conn.end_element, conn.end_connector,
                                    f"a LinearTransformation applies to Real connections; "
                                    f"this one is {start_type or end_type} {where}"))

    for (element, connector), conns in driven.items():
        if len(conns) > 1:
            problems.append(Problem(element, connector, f"input connected {len(conns)} times, "
                                    f"from {', '.join(c.start for c in conns)}; an input takes "
                                    "exactly one connection"))
    for name in system.inputs:
        if name not in used_inputs:
            problems.append(Problem(None, name, "system input connector drives nothing"))

    # -- the SSD's connector declarations against the FMUs
    for element, declared in system.ssd_connectors.items():
        if element is None:
            continue
        table = variables.get(element)
        if not table:
            continue
        for name, (kind, type_) in declared.items():
            var = table.get(name)
            if var is None:
                problems.append(Problem(element, name, f"SSD connector names no variable of "
                                        f"{fmu_of[element]}{_did_you_mean(name, table)}"))
                continue
            if kind != var.causality:
                problems.append(Problem(element, name, f"SSD connector has kind {kind!r} but "
                                        f"{fmu_of[element]} declares causality "
                                        f"{var.causality!r}"))
            if type_ is not None and type_ != var.type:
                problems.append(Problem(element, name, f"SSD connector has type {type_} but "
                                        f"{fmu_of[element]} declares {var.type}"))
        if declared:
            for conn in system.connections:
                for el, cn in ((conn.start_element, conn.start_connector),
                               (conn.end_element, conn.end_connector)):
                    if el == element and cn in table and cn not in declared:
                        problems.append(Problem(el, cn, f"connected but not declared among the "
                                                f"SSD connectors of {el!r} (in connection "
                                                f"{conn})"))

    # -- units: a conversion for every connection between connectors of different units
    if not problems:  # once the connections are otherwise sound
        from cosim.engine.connections import connection_maps, unit_definitions
        definitions = {c.name: unit_definitions(read_cache[Path(c.fmu)])
                       for c in system.components}
        problems += connection_maps(system, variables, definitions)[1]

    # -- parameter sets
    if (system.default_parameter_set is not None
            and system.default_parameter_set not in system.parameter_sets):
        problems.append(Problem(None, None, f"default parameter set "
                                f"{system.default_parameter_set!r} is not among the parameter "
                                f"sets ({', '.join(system.parameter_sets) or 'none'})"))
    for set_name, values in system.parameter_sets.items():
        problems += parameter_problems(system, variables, values,
                                       f"in parameter set {set_name!r}")[1]
    return problems


def parameter_problems(system: System, variables: Mapping, values: Mapping,
                       where: Optional[str] = None):
    """The one check of parameter values against a system, wherever they come from: a
    ``.ssv`` parameter set (`check_system`), ``--set``, ``run(parameters=...)``, a sweep's
    grid, the reference's scenario (`cosim.engine.execution.check_parameters`).

    ``variables``: ``{component: {name: fmpy ModelVariable}}`` (None for a component whose
    FMU could not be read: its values are not checked); ``values``: ``{(component,
    variable) or "component.variable": value}``; ``where``: what the values are, for the
    messages (``"in parameter set 'passive'"``). Returns ``(start values {component:
    {variable: value as the FMU takes it}}, [Problem, ...])``, each problem located at its
    component and variable: no component named, an unknown component or variable (with the
    closest name), a variable that is not a parameter, a value of the wrong type or
    outside the declared range (`cosim.engine.params.check_value`)."""
    from cosim.engine.params import check_value
    from cosim.errors import ParameterError
    start = {c.name: {} for c in system.components}
    fmu_of = {c.name: _rel(Path(c.fmu), Path(system.root)) for c in system.components}
    at = f" {where}" if where else ""
    lead = f"{where}: " if where else ""
    problems: List[Problem] = []
    for key, value in values.items():
        element, name = _parameter_key(key)
        if element is None:
            problems.append(Problem(None, name, f"{lead}names no component (names are "
                                    "<component>.<variable>)"))
            continue
        if element not in variables:
            problems.append(Problem(element, name, f"unknown component {element!r}{at}"
                                    f"{_did_you_mean(element, variables)} (components: "
                                    f"{', '.join(variables) or 'none'})"))
            continue
        table = variables[element]
        if table is None:
            continue  # reported by check_system: a missing or unreadable FMU
        var = table.get(name)
        if var is None:
            settable = [v for v, d in table.items() if d.causality == "parameter"]
            problems.append(Problem(element, name, f"unknown variable in {fmu_of[element]}{at}"
                                    f"{_did_you_mean(name, settable)}"))
            continue
        if var.causality != "parameter" or var.variability == "constant":
            problems.append(Problem(element, name, f"{lead}not a parameter (causality "
                                    f"{var.causality!r}, variability {var.variability!r}); "
                                    "only variables with causality 'parameter' may be set"))
            continue
        try:
            start[element][name] = check_value(var, value, "the value")
        except ParameterError as exc:  # "the value must be ... but was ..."
            text = str(exc)
            problems.append(Problem(element, name, f"{lead}{text}" if where
                                    else text.replace("the value ", "", 1)))
    return start, problems


def require_valid(system: System, **kwargs) -> System:
    """``system`` if `check_system` finds nothing, else `SystemDescriptionError` listing
    every problem. Keyword arguments go to `check_system`."""
    problems = check_system(system, **kwargs)
    if problems:
        raise SystemDescriptionError(system.source, problems)
    return system


def parameter_set(system: System, name: Optional[str] = None) -> ParameterSet:
    """The values of parameter set ``name`` (default: the SSD's default set).

    Returns a new dict ``{(component, variable): value}``; empty when ``name`` is None and
    the system has no default set.

    Raises
    ------
    ValueError
        ``name`` is not a parameter set of the system; the message lists the known ones.
    """
    if name is None:
        name = system.default_parameter_set
        if name is None:
            return {}
    if name not in system.parameter_sets:
        known = ", ".join(sorted(system.parameter_sets)) or "none"
        raise UsageError(f"unknown parameter set {name!r} in system {system.name!r}"
                         f"{_did_you_mean(name, system.parameter_sets)}; known: {known}")
    return dict(system.parameter_sets[name])
