"""Checking a system against its FMUs' model descriptions before any FMU loads: every
problem at once, each located at a component and connector, in the style of
``fmpy.validation``; and the one check of parameter values. Its one reason to change: what
makes a system runnable.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Mapping, Optional, Tuple

from cosim.engine.archive import check_archive
from cosim.engine.names import did_you_mean, parameter_key
from cosim.engine.ssp.model import Connection, ParameterSet, Problem, System, relative_label
from cosim.errors import ArchiveError, CorruptArchiveError, SystemDescriptionError, UsageError

__all__ = ["check_system", "binary_problems", "parameter_problems", "require_valid",
           "parameter_set"]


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
    problems: List[Problem] = []
    read_cache: Dict[Path, object] = {} if model_descriptions is None else model_descriptions
    variables, fmu_of = _component_problems(system, read_cache, problems)
    _connection_problems(system, variables, fmu_of, problems)
    _connector_problems(system, variables, fmu_of, problems)
    if not problems:  # once the connections are otherwise sound
        problems += _unit_problems(system, variables, read_cache)
    problems += _parameter_set_problems(system, variables)
    return problems


def _component_problems(system: System, read_cache: Dict[Path, object],
                        problems: List[Problem]):
    """``(variables, fmu_of)``: ``{component: {variable name: fmpy ScalarVariable}}`` (None:
    FMU missing or unreadable) and ``{component: its FMU's label}``, the model descriptions
    read into ``read_cache``; the problems of each component go to ``problems``."""
    from fmpy import read_model_description

    root = Path(system.root)
    variables: Dict[str, Optional[dict]] = {}
    fmu_of: Dict[str, str] = {}
    for comp in system.components:
        if comp.name in variables:
            problems.append(Problem(comp.name, None, "component name is used more than once"))
            continue
        fmu = Path(comp.fmu)
        fmu_of[comp.name] = label = relative_label(fmu.absolute(), root)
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
    return variables, fmu_of


def _lookup(variables: dict, fmu_of: dict, problems: List[Problem], element, connector,
            where):
    """The FMU variable, or None after reporting why (None also: FMU unreadable)."""
    if element not in variables:
        problems.append(Problem(element, connector, f"unknown component {element!r} {where}"
                                f"{did_you_mean(element, variables)} (components: "
                                f"{', '.join(variables) or 'none'})"))
        return None
    table = variables[element]
    if table is None:
        return None  # already reported: missing or unreadable FMU
    if connector not in table:
        problems.append(Problem(element, connector, f"unknown variable in "
                                f"{fmu_of[element]} {where}"
                                f"{did_you_mean(connector, table)}"))
        return None
    return table[connector]


def _connection_problems(system: System, variables: dict, fmu_of: dict,
                         problems: List[Problem]) -> None:
    """Each connection: its ends known, their causalities, their types, a
    LinearTransformation only on Real; then inputs connected twice and system inputs that
    drive nothing."""
    def lookup(element, connector, where):
        return _lookup(variables, fmu_of, problems, element, connector, where)

    system_types = {name: t for name, (kind, t) in system.ssd_connectors.get(None, {}).items()}

    driven: Dict[Tuple[Optional[str], str], List[Connection]] = {}
    used_inputs = set()
    for conn in system.connections:
        where = f"(in connection {conn})"
        start_type = end_type = None
        if conn.start_element is None:
            if conn.start_connector not in system.inputs:
                problems.append(Problem(None, conn.start_connector, f"unknown system input "
                                        f"connector {where}"
                                        f"{did_you_mean(conn.start_connector, system.inputs)} "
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


def _connector_problems(system: System, variables: dict, fmu_of: dict,
                        problems: List[Problem]) -> None:
    """The SSD's connector declarations against the FMUs."""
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
                                        f"{fmu_of[element]}{did_you_mean(name, table)}"))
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


def _unit_problems(system: System, variables: dict, read_cache: dict) -> List[Problem]:
    """A conversion for every connection between connectors of different units
    (`cosim.engine.connections.connection_maps`)."""
    from cosim.engine.connections import connection_maps, unit_definitions
    definitions = {c.name: unit_definitions(read_cache[Path(c.fmu)])
                   for c in system.components}
    return connection_maps(system, variables, definitions)[1]


def _parameter_set_problems(system: System, variables: dict) -> List[Problem]:
    """The default parameter set known, and every set's values (`parameter_problems`)."""
    problems: List[Problem] = []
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
    grid, the reference's scenario (`cosim.engine.scenarios.check_parameters`).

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
    fmu_of = {c.name: relative_label(Path(c.fmu), Path(system.root)) for c in system.components}
    at = f" {where}" if where else ""
    lead = f"{where}: " if where else ""
    problems: List[Problem] = []
    for key, value in values.items():
        element, name = parameter_key(key)
        if element is None:
            problems.append(Problem(None, name, f"{lead}names no component (names are "
                                    "<component>.<variable>)"))
            continue
        if element not in variables:
            problems.append(Problem(element, name, f"unknown component {element!r}{at}"
                                    f"{did_you_mean(element, variables)} (components: "
                                    f"{', '.join(variables) or 'none'})"))
            continue
        table = variables[element]
        if table is None:
            continue  # reported by check_system: a missing or unreadable FMU
        var = table.get(name)
        if var is None:
            settable = [v for v, d in table.items() if d.causality == "parameter"]
            problems.append(Problem(element, name, f"unknown variable in {fmu_of[element]}{at}"
                                    f"{did_you_mean(name, settable)}"))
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
                         f"{did_you_mean(name, system.parameter_sets)}; known: {known}")
    return dict(system.parameter_sets[name])
