"""Reading a system from SSP 1.0 files: an ``.ssp`` archive, a folder holding
``SystemStructure.ssd`` or a bare ``.ssd``, each XML file parsed once (lxml) and validated
against the SSP 1.0 schemas that fmpy ships (``fmpy.ssp.ssd.validate_tree``), and the
`cosim.engine.ssp.model.System` read from those trees. Its one reason to change: the SSP
files and what this master reads of them.

An ``.ssp`` archive is unpacked into a temporary folder that is removed when the
``with`` block ends, also when reading or checking fails; `cosim.engine.archive` unpacks it,
within limits on unpacked size and compression ratio that are checked before a byte is
written (``MRSC_MAX_UNPACKED_BYTES``, ``MRSC_MAX_COMPRESSION_RATIO``).
"""
from __future__ import annotations

import errno
import os
import shutil
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterator, List, Optional
from urllib.parse import unquote, urlparse

from cosim.engine.archive import check_archive, extract
from cosim.engine.names import split_name
from cosim.engine.ssp.check import require_valid
from cosim.engine.ssp.model import (FMU_TYPE, NAMESPACES, SSD_FILE_NAME, Component, Connection,
                                    ParameterSet, Problem, System, Value, relative_label)
from cosim.errors import ArchiveError, SystemDescriptionError, UsageError

__all__ = ["open_system"]

_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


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
    ssd_root, ssd_label, bound, ssv_trees = _parse_files(path, root, ssd_file)
    problems: List[Problem] = []
    system_el = ssd_root.find("ssd:System", NAMESPACES)
    components = _components(system_el, ssd_file.parent, problems)
    inputs = tuple(c.get("name") for c in
                   system_el.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES)
                   if c.get("kind") == "input")
    connections = tuple(_connection(c) for c in
                        system_el.iterfind("ssd:Connections/ssd:Connection", NAMESPACES))
    sets = _ParameterSets(root, ssd_label, _item_values(components), problems)
    sets.read_system_bindings(system_el, bound, ssv_trees)
    sets.read_component_bindings(ssd_root)
    sets.read_files(ssv_trees)
    if problems:
        raise SystemDescriptionError(path, problems)

    return System(
        name=system_el.get("name"), root=root.absolute(), components=tuple(components),
        connections=connections, inputs=inputs, parameter_sets=sets.parameter_sets,
        default_parameter_set=sets.default, ssd_connectors=_declared_connectors(ssd_root),
        source=path, connector_units=_connector_units(ssd_root), units=_ssd_units(ssd_root))


def _parse_files(path: Path, root: Path, ssd_file: Path):
    """``(SSD root element, its label, {bound source: file}, {.ssv file: tree})``: the SSD,
    the files its parameter bindings name and every ``.ssv`` in ``resources/``, each parsed
    and validated once; `SystemDescriptionError` with every problem of any, and with the
    constructs this master does not support (`_unsupported`)."""
    problems: List[Problem] = []
    ssd_label = relative_label(ssd_file.absolute(), root)
    tree = _parse_and_validate(ssd_file, ssd_label, "SystemStructureDescription.xsd", problems)
    if tree is None:
        raise SystemDescriptionError(path, problems)
    ssd_root = tree.getroot()
    base = ssd_file.parent

    # files the SSD references through parameter bindings, and every .ssv in resources/
    bound: Dict[str, Path] = {}
    for b in ssd_root.iterfind(".//ssd:ParameterBinding[@source]", NAMESPACES):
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
    ssv_trees = {file: _parse_and_validate(file, relative_label(file, root),
                                           "SystemStructureParameterValues.xsd", problems)
                 for file in sorted(ssv_files)}
    problems += _unsupported(ssd_root, ssd_label)
    if problems:
        raise SystemDescriptionError(path, problems)
    return ssd_root, ssd_label, bound, ssv_trees


def _components(system_el, base: Path, problems: List[Problem]) -> List[Component]:
    """The SSD's FMU components, in its order; a problem for a source that is no local
    file."""
    components = []
    for element in system_el.iterfind("ssd:Elements/ssd:Component", NAMESPACES):
        fmu = _source_path(base, element.get("source"))
        if fmu is None:
            problems.append(Problem(element.get("name"), None, "component source "
                                    f"{element.get('source')!r} is not a local file"))
            continue
        components.append(Component(element.get("name"), fmu))
    return components


class _ParameterSets:
    """The system's parameter sets as they are read, from the system-level bindings, the
    inline component-level ones and the ``.ssv`` files, in that order: ``parameter_sets``
    ``{name: {(component, variable): value}}``, ``default`` the name of the set the SSD
    applies; every problem goes to ``problems``."""

    def __init__(self, root: Path, ssd_label: str, item_value, problems: List[Problem]):
        self.root, self.ssd_label, self.item_value, self.problems = \
            root, ssd_label, item_value, problems
        self.parameter_sets: Dict[str, ParameterSet] = {}
        self.origin: Dict[str, str] = {}
        self.origin_file: Dict[str, Optional[Path]] = {}
        # sets from the component-level bindings, which leave out what libcosim cannot read
        # (FMI Enumerations, see cosim.car.system): a file of the same name may add to them
        self.partial: set = set()
        self.default = None

    def add(self, ps, where: str, file: Optional[Path] = None):
        """One ``ssv:ParameterSet`` read from ``where`` (a file, or None: inline)."""
        parameter_sets, origin, origin_file, partial, problems, item_value = \
            self.parameter_sets, self.origin, self.origin_file, self.partial, self.problems, \
            self.item_value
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
        values = {split_name(p.name): _checked_value(p.type, p.value, p.name, where, problems,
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

    def read_system_bindings(self, system_el, bound: Dict[str, Path], ssv_trees: dict):
        """The system-level binding: its file or its inline sets; the last is the default."""
        root, ssd_label = self.root, self.ssd_label
        for binding in system_el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding",
                                          NAMESPACES):
            source = binding.get("source")
            if source:
                file = bound[source]
                sets = [ssv_trees[file.absolute()].getroot()] if file.suffix.lower() == ".ssv" \
                    else []
            else:
                file = None
                sets = binding.findall("ssd:ParameterValues/ssv:ParameterSet", NAMESPACES)
            for element in sets:
                ps = _ParameterSet.of(element)
                self.add(ps, relative_label(file, root) if file is not None
                         else f"{ssd_label} (inline)", None if file is None else file.absolute())
                self.default = ps.name

    def read_component_bindings(self, ssd_root):
        """Inline component-level bindings (what libcosim reads): one set per ParameterSet
        name, the union over the components, names prefixed with the component."""
        parameter_sets, origin, origin_file, partial, problems, item_value, ssd_label = \
            self.parameter_sets, self.origin, self.origin_file, self.partial, self.problems, \
            self.item_value, self.ssd_label
        by_component: Dict[str, ParameterSet] = {}
        for element in ssd_root.iterfind("ssd:System/ssd:Elements/ssd:Component", NAMESPACES):
            for pset in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding/"
                                         "ssd:ParameterValues/ssv:ParameterSet", NAMESPACES):
                values = by_component.setdefault(pset.get("name"), {})
                for p in pset.iterfind("ssv:Parameters/ssv:Parameter", NAMESPACES):
                    type_ = next((t for t in _TYPES
                                  if p.find(f"ssv:{t}", NAMESPACES) is not None), None)
                    if type_ is None:
                        continue
                    values[(element.get("name"), p.get("name"))] = _checked_value(
                        type_, p.find(f"ssv:{type_}", NAMESPACES).get("value"),
                        f"{element.get('name')}.{p.get('name')}",
                        f"{ssd_label} (component-level binding of {element.get('name')!r})",
                        problems, item_value)
        for name, values in by_component.items():
            if name in parameter_sets and not _agree(parameter_sets[name], values):
                problems.append(Problem(None, None, f"parameter set name {name!r} is used by "
                                                    f"the component-level bindings and by "
                                                    f"{origin[name]} with other values"))
            if name in parameter_sets:
                values = {**parameter_sets[name], **values}
            else:
                partial.add(name)
            parameter_sets[name], origin[name] = values, f"{ssd_label} (component bindings)"
            origin_file[name] = None
            if self.default is None:
                self.default = name

    def read_files(self, ssv_trees: dict):
        """Every ``.ssv`` file (those bound in the SSD again: `add` skips a file it read)."""
        for file, tree_ in ssv_trees.items():
            self.add(_ParameterSet.of(tree_.getroot()), relative_label(file, self.root),
                     file.absolute())


def _connection(element) -> Connection:
    """An ``ssd:Connection`` with its ``ssc:LinearTransformation``, if any (the other
    transformations are refused by `_unsupported`)."""
    factor, offset = 1.0, 0.0
    linear = element.find("ssc:LinearTransformation", NAMESPACES)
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
    for unit in ssd_root.iterfind("ssd:Units/ssc:Unit", NAMESPACES):
        base = unit.find("ssc:BaseUnit", NAMESPACES)
        attrs = {} if base is None else base.attrib
        out[unit.get("name")] = {**{e: int(attrs.get(e, 0)) for e in _BASE_UNIT_EXPONENTS},
                                 "factor": float(attrs.get("factor", 1.0)),
                                 "offset": float(attrs.get("offset", 0.0))}
    return out


def _connector_units(ssd_root) -> Dict[Optional[str], Dict[str, str]]:
    def units(element):
        out = {}
        for c in element.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES):
            real = c.find("ssc:Real", NAMESPACES)
            if real is not None and real.get("unit"):
                out[c.get("name")] = real.get("unit")
        return out
    system = ssd_root.find("ssd:System", NAMESPACES)
    declared = {None: units(system)}
    for child in system.iterfind("ssd:Elements/ssd:Component", NAMESPACES):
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
        for p in element.iterfind("ssv:Parameters/ssv:Parameter", NAMESPACES):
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
    system = ssd_root.find("ssd:System", NAMESPACES)
    for child in system.iterfind("ssd:Elements/*", NAMESPACES):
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
        for b in child.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
            if b.get("source") is not None or b.find("ssd:ParameterValues", NAMESPACES) is None:
                problems.append(Problem(name, None, "component-level ParameterBindings are "
                                                    "supported inline only (ParameterValues "
                                                    "with a ParameterSet); bind files at the "
                                                    "system level with names "
                                                    "<component>.<variable>"))
            if b.find("ssd:ParameterMapping", NAMESPACES) is not None or b.get("prefix"):
                problems.append(Problem(name, None, "component-level ParameterMapping and "
                                                    "prefix are not supported"))
    for c in system.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES):
        if c.get("kind") != "input":
            problems.append(Problem(None, c.get("name"), f"system connector of kind "
                                                         f"{c.get('kind')!r} is not supported "
                                                         "(only 'input')"))
    for c in system.iterfind("ssd:Connections/ssd:Connection", NAMESPACES):
        for child in c:
            tag = child.tag.split("}")[1] if isinstance(child.tag, str) else ""
            if tag not in ("Annotations", "LinearTransformation", ""):
                problems.append(Problem(c.get("endElement"), c.get("endConnector"),
                                        f"connection transformation {tag} is not supported "
                                        "(only ssc:LinearTransformation, on Real connections)"))
    bindings = system.findall("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES)
    if len(bindings) > 1:
        problems.append(Problem(None, None, f"{label}: {len(bindings)} system-level "
                                            "ParameterBindings; one is supported"))
    for b in bindings:
        if b.find("ssd:ParameterMapping", NAMESPACES) is not None:
            problems.append(Problem(None, None, f"{label}: ParameterMapping is not supported"))
        if b.get("prefix"):
            problems.append(Problem(None, None, f"{label}: ParameterBinding prefix "
                                                f"{b.get('prefix')!r} is not supported"))
    if system.find("ssd:SignalDictionaries", NAMESPACES) is not None:
        problems.append(Problem(None, None, f"{label}: SignalDictionaries are not supported"))
    return problems


def _declared_connectors(ssd_root) -> Dict[Optional[str], Dict[str, tuple]]:
    def connectors(element):
        out = {}
        for c in element.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES):
            type_ = next((t for t in _TYPES if c.find(f"ssc:{t}", NAMESPACES) is not None), None)
            out[c.get("name")] = (c.get("kind"), type_)
        return out
    system = ssd_root.find("ssd:System", NAMESPACES)
    declared = {None: connectors(system)}
    for child in system.iterfind("ssd:Elements/ssd:Component", NAMESPACES):
        declared[child.get("name")] = connectors(child)
    return declared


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
        element, variable = split_name(name)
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
