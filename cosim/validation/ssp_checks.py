"""The SSP 1.0 checks of an SSP's SSDs and SSVs against its FMUs, one function per check in
the order of the report (`ssp_checks` runs them): SSD schema, SSV schema, components,
connectors, connections, parameter bindings, unmatched parameters, unit conversions,
unconnected inputs. One reason to change: how the SSP rules are read from the standard.
"""
from __future__ import annotations

import collections
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from cosim.engine.names import did_you_mean
from cosim.engine.ssp import FMU_TYPE, NAMESPACES, SSD_FILE_NAME
from cosim.validation.catalogue import SSP_CHECKS
from cosim.validation.model import Model, Var, as_float, local_name, read_fmu_model, unit_of
from cosim.validation.records import Checks, listing
from cosim.validation.ssp_documents import (Component, SSP_TYPES, SspDoc, connector_type, dotted,
                                          fmu_unit, resolve_source, ssd_files, ssp_tree, ssp_units,
                                          walk_systems)


def ssp_checks(path: Path, root: Path, single: Optional[Path], archive: bool,
               out: Checks, fmu_models: Dict[Path, Tuple[Optional[Model], List[str]]]):
    """The SSP's own checks, in the order of `SSP_CHECKS` (but the last, "mr-cosim run");
    returns the FMU files it references with their users. ``fmu_models`` caches the model
    description of each FMU file, read once (`read_fmu_model`)."""
    docs = _ssd_schema(root, single, out)
    if single is None:  # the system mr-cosim run reads; the archive's other SSDs: the schema
        docs = [d for d in docs if d.file.name == SSD_FILE_NAME]
    bindings, ssv_roots = _ssv_schema(docs, root, single, out)
    if not docs:
        out.skip(SSP_CHECKS[3:-1], "no SSD is valid" if single is not None else
                 f"{SSD_FILE_NAME} is not valid")
        return {}
    components, fmus = _components(docs, archive, out, fmu_models)
    conversions: List[str] = []  # the unit conversions that the checks below find
    _connectors(components, out, conversions)
    connected = _connections(docs, components, out, conversions)
    bound = _parameter_bindings(bindings, ssv_roots, components, out, conversions)
    _unit_conversions(conversions, out)
    _unconnected_inputs(components, connected, bound, out)
    return fmus


def _ssd_schema(root: Path, single: Optional[Path], out: Checks) -> List[SspDoc]:
    """"SSD schema": every SSD of the SSP (or the one ``single``) valid; the valid ones."""
    docs: List[SspDoc] = []
    problems = []
    t = time.perf_counter()
    for f in ssd_files(root, single):
        label = f.name if single is None else str(f)
        tree = ssp_tree(f, label, "SystemStructureDescription.xsd", problems)
        if tree is None:
            continue
        r = tree.getroot()
        docs.append(SspDoc(label, f, r, ssp_units(r.find("ssd:Units", NAMESPACES))))
    others = [d.label for d in docs if single is None and d.file.name != SSD_FILE_NAME]
    # the SSP's other systems (variants for other masters, such as FlatRoad.ssd for
    # libcosim) are checked against the schema only: the checks below are of the system
    # mr-cosim run reads, SSP 1.0's SystemStructure.ssd
    also = (f"; the checks below are of {SSD_FILE_NAME}, the system mr-cosim run reads; "
            f"the SSP also holds {', '.join(others)}, checked against the schema only "
            "(validate one as a bare .ssd in the unpacked SSP)") if others else ""
    if problems:
        out.add("SSD schema", "fail", listing(problems) + also.replace("; ", "\n", 1),
                time.perf_counter() - t)
    else:
        out.add("SSD schema", "pass", f"{', '.join(d.label for d in docs)}: valid against "
                f"SystemStructureDescription.xsd{also}", time.perf_counter() - t)
    return docs


def _ssv_schema(docs: List[SspDoc], root: Path, single: Optional[Path], out: Checks):
    """"SSV schema": the .ssv files the SSDs bind and those under resources/. Returns the
    bindings ``[(doc, binding element, owner: component or None, system path)]`` and the
    root element of each valid .ssv by its path."""
    t = time.perf_counter()
    ssv_files: Dict[Path, str] = {}
    bindings = []  # (doc, binding element, owner: component or system path, system path)
    for doc in docs:
        for system_path, system in walk_systems(doc.root.find("ssd:System", NAMESPACES), ""):
            for b in system.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
                bindings.append((doc, b, None, system_path))
            for comp in system.iterfind("ssd:Elements/ssd:Component", NAMESPACES):
                for b in comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
                    bindings.append((doc, b, comp.get("name"), system_path))
    for doc, b, _, _ in bindings:
        src = b.get("source")
        if src:
            p, _rel = resolve_source(doc.file.parent, src)
            if p is not None and p.suffix.lower() == ".ssv" and p.is_file():
                ssv_files.setdefault(p, src)
    for p in sorted((root / "resources").glob("*.ssv")) if single is None else []:
        ssv_files.setdefault(p.absolute(), p.relative_to(root).as_posix())
    ssv_roots: Dict[Path, object] = {}
    problems = []
    for p, label in sorted(ssv_files.items()):
        tree = ssp_tree(p, label, "SystemStructureParameterValues.xsd", problems)
        if tree is not None:
            ssv_roots[p] = tree.getroot()
    if problems:
        out.add("SSV schema", "fail", listing(problems), time.perf_counter() - t)
    elif not docs:
        out.add("SSV schema", "skip", "not run: no SSD is valid")
    else:
        out.add("SSV schema", "pass", f"{len(ssv_roots)} parameter set file"
                f"{'s' if len(ssv_roots) != 1 else ''} valid against "
                "SystemStructureParameterValues.xsd" if ssv_roots else "no .ssv files",
                time.perf_counter() - t)
    return bindings, ssv_roots


def _components(docs: List[SspDoc], archive: bool, out: Checks, fmu_models):
    """"components": unique element names, FMU sources that resolve (relative inside an
    SSP), implementations the FMU has. Returns ``[(doc, component)]`` and the FMU files
    with the components that use them."""
    t = time.perf_counter()
    problems = []
    components: List[Tuple[SspDoc, Component]] = []
    fmus: Dict[Path, List[str]] = {}
    systems_of: Dict[Tuple[int, str], object] = {}
    for doc in docs:
        base = doc.file.parent
        for system_path, system in walk_systems(doc.root.find("ssd:System", NAMESPACES), ""):
            systems_of[(id(doc), system_path)] = system
            names = collections.Counter(e.get("name") for e in system.iterfind("ssd:Elements/*",
                                                                               NAMESPACES))
            for name, n in names.items():
                if n > 1:
                    problems.append(f"{doc.label}: element name {name!r} is used {n} times in "
                                    f"system {system_path or system.get('name')!r}")
            for comp in system.iterfind("ssd:Elements/ssd:Component", NAMESPACES):
                name = comp.get("name", "")
                mime = comp.get("type", FMU_TYPE)
                src = comp.get("source")
                where = f"{doc.label}: component {dotted(system_path, name)!r} (line " \
                        f"{comp.sourceline})"
                connectors = {}
                for c in comp.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES):
                    ty, unit = connector_type(c)
                    connectors[c.get("name", "")] = (c.get("kind"), ty, unit, c.sourceline)
                fmu = model = None
                if mime == FMU_TYPE:
                    local, relative = resolve_source(base, src or "")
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
                            fmu_models[fmu] = read_fmu_model(fmu)
                        model, errs = fmu_models[fmu]
                        if model is None:
                            problems += [f"{where}: {e}" for e in errs]
                        users = fmus.setdefault(fmu, [])
                        if dotted(system_path, name) not in users:
                            users.append(dotted(system_path, name))
                        impl = comp.get("implementation", "any")
                        if model is not None and impl == "CoSimulation" and model.cs is None:
                            problems.append(f"{where}: implementation=\"CoSimulation\" but "
                                            f"{src} has no CoSimulation element")
                        if model is not None and impl == "ModelExchange" and not model.me:
                            problems.append(f"{where}: implementation=\"ModelExchange\" but "
                                            f"{src} has no ModelExchange element")
                components.append((doc, Component(system_path, name, comp.sourceline, mime,
                                                  src, fmu, model, connectors,
                                                  comp.get("implementation", "any"), comp)))
    n = len(components)
    other = [c for _, c in components if c.mime != FMU_TYPE]
    of = f"{', '.join(d.label for d in docs)}: " if docs else ""
    out.add("components", "fail" if problems else "pass", listing(problems) if problems else
            f"{of}{n} component{'s' if n != 1 else ''}, {len(fmus)} distinct FMU"
            f"{'s' if len(fmus) != 1 else ''}" + (f"; {len(other)} of other types not checked"
                                                  if other else ""),
            time.perf_counter() - t)
    return components, fmus


def _connectors(components, out: Checks, conversions: List[str]) -> None:
    """"connectors": each component connector a variable of its FMU, of its causality, type
    and unit."""
    t = time.perf_counter()
    problems = []
    for doc, comp in components:
        m = comp.model
        if m is None:
            continue
        variables = m.by_name
        for cname, (kind, ty, unit, line) in comp.connectors.items():
            where = f"{doc.label}: {dotted(comp.system, comp.name)}.{cname} (line {line})"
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
                    _compare_units(where, doc.units[unit], unit, fmu_unit(m, v),
                                   unit_of(m, v), problems, conversions)
    out.add("connectors", "fail" if problems else "pass", listing(problems) if problems else
            f"{sum(len(c.connectors) for _, c in components)} component connectors, each a "
            "variable of its FMU with its causality, type and unit", time.perf_counter() - t)


def _connections(docs: List[SspDoc], components, out: Checks, conversions: List[str]) -> set:
    """"connections": declared ends, output to input, one type and dimension, one connection
    per input. Returns the component inputs connected."""
    t = time.perf_counter()
    problems = []
    connected: set = set()
    n_conn = 0
    for doc in docs:
        for system_path, system in walk_systems(doc.root.find("ssd:System", NAMESPACES), ""):
            comps = {c.name: c for d, c in components if d is doc and c.system == system_path}
            subs = {s.get("name"): s
                    for s in system.iterfind("ssd:Elements/ssd:System", NAMESPACES)}
            own = {c.get("name", ""): (c.get("kind"),) + connector_type(c)
                   for c in system.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES)}
            ends: Dict[tuple, List[str]] = collections.defaultdict(list)
            for conn in system.iterfind("ssd:Connections/ssd:Connection", NAMESPACES):
                n_conn += 1
                se, sc = conn.get("startElement"), conn.get("startConnector")
                ee, ec = conn.get("endElement"), conn.get("endConnector")
                text = f"{dotted(se, sc)} -> {dotted(ee, ec)}"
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
                    problems.append(f"{doc.label}: {dotted(ee, ec)} is the end of {len(texts)} "
                                    f"connections ({'; '.join(texts)}); an input takes one")
    out.add("connections", "fail" if problems else "pass", listing(problems) if problems else
            f"{n_conn} connection{'s' if n_conn != 1 else ''}: declared connectors, output to "
            "input, one type and dimension, one connection per input", time.perf_counter() - t)
    return connected


def _parameter_bindings(bindings, ssv_roots, components, out: Checks,
                        conversions: List[str]) -> set:
    """"parameter bindings" and "unmatched parameters": every parameter value against the
    variable it names. Returns the variables bound."""
    t = time.perf_counter()
    problems, unmatched = [], []
    bound: set = set()
    n_values = 0
    for doc, b, owner, system_path in bindings:
        src = b.get("source")
        where = f"{doc.label}: ParameterBinding (line {b.sourceline})"
        if src:
            p, _rel = resolve_source(doc.file.parent, src)
            if p is None or not p.is_file():
                problems.append(f"{where}: source {src!r} not found")
                continue
            pset = ssv_roots.get(p)
            if pset is None:
                continue  # reported by the SSV schema check, or not an .ssv
            file_label, units = src, ssp_units(pset.find("ssv:Units", NAMESPACES))
        else:
            pset = b.find("ssd:ParameterValues/ssv:ParameterSet", NAMESPACES)
            if pset is None:
                continue
            file_label = f"{doc.label} (inline)"
            units = {**doc.units, **ssp_units(pset.find("ssv:Units", NAMESPACES))}
        prefix = b.get("prefix") or ""
        names = collections.Counter(p.get("name") for p in pset.iterfind(
            "ssv:Parameters/ssv:Parameter", NAMESPACES))
        for name, k in names.items():
            if k > 1:
                problems.append(f"{file_label}: parameter {name!r} is given {k} times (names "
                                "must be unique within a parameter set)")
        for par in pset.iterfind("ssv:Parameters/ssv:Parameter", NAMESPACES):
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
    out.add("parameter bindings", "fail" if problems else "pass", listing(problems)
            if problems else f"{len(bindings)} binding{'s' if len(bindings) != 1 else ''}, "
            f"{n_values} value{'s' if n_values != 1 else ''}: each of the type, range and unit "
            "of a variable that can be set", time.perf_counter() - t)
    out.add("unmatched parameters", "fail" if unmatched else "pass", listing(unmatched)
            if unmatched else "every parameter names a variable")
    return bound


def _unit_conversions(conversions: List[str], out: Checks) -> None:
    """"unit conversions": the values the checks before found to need one."""
    out.add("unit conversions", "fail" if conversions else "pass", listing(conversions)
            if conversions else "no value needs a unit conversion")


def _unconnected_inputs(components, connected: set, bound: set, out: Checks) -> None:
    """"unconnected inputs" (a fact): FMU inputs neither connected nor bound."""
    loose = []
    for doc, comp in components:
        if comp.model is None:
            continue
        for v in comp.model.variables:
            key = (id(doc), comp.system, comp.name, v.name)
            if v.causality == "input" and key not in connected and key not in bound:
                loose.append(f"{doc.label}: {dotted(comp.system, comp.name)}.{v.name}")
    out.add("unconnected inputs", "fail" if loose else "pass",
            (f"{len(loose)} input{'s' if len(loose) != 1 else ''} neither connected nor bound "
             "(each keeps its start value):\n" + "\n".join(loose[:25])
             + (f"\n... and {len(loose) - 25} more" if len(loose) > 25 else ""))
            if loose else "every FMU input is connected or bound")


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
            declared = {c.get("name", ""): (c.get("kind"),) + connector_type(c)
                        for c in subs[element].iterfind("ssd:Connectors/ssd:Connector", NAMESPACES)}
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
                unit, unit_tuple = unit_of(comp.model, v), fmu_unit(comp.model, v)
    if kind not in ok:
        problems.append(f"{where}: the {side} {dotted(element, connector)} has kind {kind!r} "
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
        path, rest = dotted(path, head), rest_
    return None


def _check_value(where, par, v: Var, model: Model, units, problems, conversions) -> None:
    el = next((c for c in par if local_name(c.tag) in SSP_TYPES), None)
    if el is None:
        return
    ty = local_name(el.tag)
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
    x = as_float(value)
    if x is None:
        return
    unit = el.get("unit") if ty == "Real" else None
    if unit is not None:
        if unit not in units:
            problems.append(f"{where}: unit {unit!r} is not defined in the Units of its file")
        else:
            a, b = units[unit], fmu_unit(model, v)
            if a is not None and b is not None:
                if a[0] != b[0]:
                    problems.append(f"{where}: unit {unit!r} and the FMU unit "
                                    f"{unit_of(model, v)!r} have different dimensions")
                    return
                if (a[1], a[2]) != (b[1], b[2]):
                    conversions.append(f"{where}: {x:g} {unit} is "
                                       f"{((a[1] * x + a[2]) - b[2]) / b[1]:g} "
                                       f"{unit_of(model, v)} (needs a conversion)")
                    x = ((a[1] * x + a[2]) - b[2]) / b[1]
    lo, hi = as_float(v.attr("min")), as_float(v.attr("max"))
    if lo is not None and x < lo:
        problems.append(f"{where}: {v.name} must be >= {v.attr('min')} but was {value}")
    if hi is not None and x > hi:
        problems.append(f"{where}: {v.name} must be <= {v.attr('max')} but was {value}")
