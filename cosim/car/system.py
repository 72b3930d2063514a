"""The full-vehicle system as data, and its SSP 1.0 files (``fmus/FullVehicle.ssp``).

This module is the single source of truth for the system: which FMU each component
instantiates (`SYSTEM_COMPONENTS`), the system's input connectors (`SYSTEM_INPUTS`, the
road), the connections (`SYSTEM_CONNECTIONS`) and the scenarios (`SCENARIOS`, one SSP
parameter set each). `write_system_ssp` turns it into an SSP archive that any SSP master
loads (``cosim.engine.ssp.open_system``, libcosim, fmpy's ``simulate_ssp``)::

    FullVehicle.ssp
      SystemStructure.ssd          components, connectors, connections, default binding
      FlatRoad.ssd                 variant without the road inputs, for libcosim
      resources/VehiclePlant.fmu   each FMU once (the four dampers share one file)
      resources/MRDamper.fmu
      resources/SuspensionController.fmu
      resources/passive.ssv        one parameter set per scenario, names <component>.<variable>
      resources/skyhook.ssv  ...

The SSD's system-level ``ParameterBinding`` applies ``resources/combined.ssv``
(`DEFAULT_SCENARIO`); a master that supports scenarios substitutes another ``.ssv``.

A second, self-contained archive, ``fmus/FullVehicleRoad.ssp`` (`build_road_system_ssp`),
carries the road too, as the component ``road`` (``RoadPlayback.fmu``, a recorded profile
played back) connected to the vehicle's road inputs, so that any SSP master runs it without
our code; see `road_ssp_bytes`.

Connector kinds, types and units are read from the FMUs' model descriptions when the
files are written, so the SSD cannot drift from the FMUs; the system is checked with
``cosim.engine.ssp.check_system`` before anything is written.

The signal flow, per corner c in FL, FR, RL, RR::

    road_c (system input) ----------------------------> vehicle.road_c
    vehicle.defl_c, vehicle.defl_rate_c --------------> damper_c.defl, damper_c.defl_rate
    damper_c.F ---------------------------------------> vehicle.F_damper_c
    controller.I_cmd_c -------------------------------> damper_c.I_cmd
    vehicle.<x> (same name) --------------------------> controller.<x>
"""
from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Dict, Optional, Tuple

from cosim.car.constants import CORNERS
from cosim.engine.ssp import (FMU_TYPE, NAMESPACES, SSD_FILE_NAME, Component, Connection,
                              System, check_system)
from cosim.engine.lifecycle import replaced_whole
from cosim.errors import SystemDescriptionError

__all__ = [
    "CORNERS",
    "SYSTEM_NAME",
    "SSP_FILE_NAME",
    "FLAT_ROAD_SSD",
    "SYSTEM_COMPONENTS",
    "SYSTEM_INPUTS",
    "CONTROLLER_SIGNALS",
    "SYSTEM_CONNECTIONS",
    "SCENARIOS",
    "SCENARIO_DESCRIPTIONS",
    "DEFAULT_SCENARIO",
    "STRATEGIES",
    "project_system",
    "ssp_bytes",
    "build_system_ssp",
    "write_system_ssp",
    "ROAD_SYSTEM_NAME",
    "ROAD_SSP_FILE_NAME",
    "ROAD_COMPONENT",
    "ROAD_FMU_FILE",
    "ROAD_SYSTEM_COMPONENTS",
    "ROAD_SYSTEM_CONNECTIONS",
    "project_road_system",
    "road_ssp_bytes",
    "build_road_system_ssp",
    "NATIVE_SYSTEM_NAME",
    "NATIVE_ROAD_SYSTEM_NAME",
    "build_native_system_ssps",
]

#: Name of the SSD and of its system; the archive is ``<SYSTEM_NAME>.ssp``.
SYSTEM_NAME = "FullVehicle"
SSP_FILE_NAME = f"{SYSTEM_NAME}.ssp"
#: A variant SSD at the root of the archive (SSP allows several): the same system without
#: system connectors, the road inputs at their start value 0, the default scenario bound
#: per component. libcosim loads it (``from_ssp_file(ssp_path=<folder>/FlatRoad.ssd)``);
#: its SSP parser requires ``startElement`` and ``endElement`` on every connection, so it
#: cannot read ``SystemStructure.ssd``'s connections from the system's road inputs.
FLAT_ROAD_SSD = "FlatRoad.ssd"

# ----------------------------------------------------------------------------- the system

#: Component (instance) name -> FMU file name, in the SSD's order.
SYSTEM_COMPONENTS: Dict[str, str] = {
    "vehicle": "VehiclePlant.fmu",
    **{f"damper_{c}": "MRDamper.fmu" for c in CORNERS},
    "controller": "SuspensionController.fmu",
}

#: The system's input connectors: the road displacement under each tyre [m].
SYSTEM_INPUTS: Tuple[str, ...] = tuple(f"road_{c}" for c in CORNERS)

#: Vehicle outputs that the controller reads, each into its input of the same name.
CONTROLLER_SIGNALS: Tuple[str, ...] = ("a_g", "alpha_theta", "alpha_phi", "theta", "phi") + tuple(
    f"{signal}_{c}" for c in CORNERS
    for signal in ("a_s", "a_us", "defl", "v_s", "v_us", "defl_rate"))


def _connections() -> Tuple[Connection, ...]:
    out = [Connection(None, f"road_{c}", "vehicle", f"road_{c}") for c in CORNERS]
    for c in CORNERS:
        damper = f"damper_{c}"
        out += [Connection("vehicle", f"defl_{c}", damper, "defl"),
                Connection("vehicle", f"defl_rate_{c}", damper, "defl_rate"),
                Connection(damper, "F", "vehicle", f"F_damper_{c}"),
                Connection("controller", f"I_cmd_{c}", damper, "I_cmd")]
    out += [Connection("vehicle", s, "controller", s) for s in CONTROLLER_SIGNALS]
    return tuple(out)


#: Every connection of the system (``None`` element: the system's own connector).
SYSTEM_CONNECTIONS: Tuple[Connection, ...] = _connections()

# ----------------------------------------------------------------------------- with the road

#: The self-contained system (``fmus/FullVehicleRoad.ssp``): the same system with the road
#: as a component, so that any SSP master runs it without our code.
ROAD_SYSTEM_NAME = "FullVehicleRoad"
ROAD_SSP_FILE_NAME = f"{ROAD_SYSTEM_NAME}.ssp"
#: The road component and its FMU (``cosim.build.python_fmus.build_road_fmu`` builds it from a profile);
#: its outputs carry the names of the system inputs they replace (``road_FL`` ...).
ROAD_COMPONENT = "road"
ROAD_FMU_FILE = "RoadPlayback.fmu"
ROAD_SYSTEM_COMPONENTS: Dict[str, str] = {ROAD_COMPONENT: ROAD_FMU_FILE, **SYSTEM_COMPONENTS}
#: `SYSTEM_CONNECTIONS` with each system road input replaced by the road component's output.
ROAD_SYSTEM_CONNECTIONS: Tuple[Connection, ...] = tuple(
    Connection(ROAD_COMPONENT, c.start_connector, c.end_element, c.end_connector)
    if c.start_element is None else c for c in SYSTEM_CONNECTIONS)

# ----------------------------------------------------------------------------- scenarios

def _strategies() -> Dict[str, int]:
    # the items of SuspensionController.STRATEGY, without importing the slave (and
    # pythonfmu) into the master's process
    from controller_fmu.control_laws import Strategy
    return {s.name.lower(): int(s) for s in Strategy}


#: The items of the controller FMU's ``strategy`` parameter (an FMI Enumeration), name ->
#: value: the members of ``control_laws.Strategy`` in lower case, as the FMU names them.
STRATEGIES: Dict[str, int] = _strategies()


def _scenario(strategy: str, passive_dampers: bool = False, **extra) -> dict:
    """Parameter values of one scenario: the MR dampers carry all damping (the vehicle's own
    ``passive_damping`` is 0); ``passive_dampers`` switches them to plain viscous dampers.
    ``extra`` adds ``component__variable=value`` entries."""
    values = {("vehicle", "passive_damping"): 0.0}
    values.update({(f"damper_{c}", "passive"): passive_dampers for c in CORNERS})
    values[("controller", "strategy")] = STRATEGIES[strategy]
    for key, value in extra.items():
        element, _, variable = key.partition("__")
        values[(element, variable)] = value
    return values


#: Scenario name -> ``{(component, variable): value}``; one ``resources/<name>.ssv`` each.
#: Add a scenario by adding an entry (and, optionally, a description below), for example
#: ``"soft": _scenario("combined", controller__alpha=0.5)``; the values' types are checked
#: against the FMUs when the archive is written.
SCENARIOS: Dict[str, Dict[Tuple[str, str], object]] = {
    "passive": _scenario("passive", passive_dampers=True),
    "skyhook": _scenario("skyhook"),
    "combined": _scenario("combined"),
    "groundhook": _scenario("groundhook"),
    "hybrid": _scenario("hybrid"),
}

SCENARIO_DESCRIPTIONS: Dict[str, str] = {
    "passive": "Passive baseline: every damper a plain viscous damper (passive_damping of "
               "the MRDamper FMU, 1800 N*s/m by default); controller strategy passive",
    "skyhook": "MR dampers with skyhook control (strategy skyhook)",
    "combined": "MR dampers with the paper's combined vertical and attitude control "
                "(strategy combined)",
    "groundhook": "MR dampers with groundhook control (strategy groundhook)",
    "hybrid": "MR dampers with hybrid skyhook-groundhook control (strategy hybrid)",
}

#: The scenario the SSD binds, so that any SSP master gets a consistent system.
DEFAULT_SCENARIO = "combined"

# ----------------------------------------------------------------------------- writing

_SSD, _SSC, _SSV = NAMESPACES["ssd"], NAMESPACES["ssc"], NAMESPACES["ssv"]  # the engine's
_CONNECTOR_KINDS = ("input", "output", "parameter", "calculatedParameter")
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed, so that equal content gives equal bytes


def project_system(fmu_dir: Path) -> System:
    """The system as `cosim.engine.ssp.System`, with the components' FMUs in ``fmu_dir``
    (what `write_system_ssp` checks before it writes)."""
    fmu_dir = Path(fmu_dir).absolute()
    return System(
        name=SYSTEM_NAME, root=fmu_dir,
        components=tuple(Component(n, fmu_dir / f) for n, f in SYSTEM_COMPONENTS.items()),
        connections=SYSTEM_CONNECTIONS, inputs=SYSTEM_INPUTS,
        parameter_sets={name: dict(values) for name, values in SCENARIOS.items()},
        default_parameter_set=DEFAULT_SCENARIO, source=fmu_dir)


def project_road_system(fmu_dir: Path, road_fmu: Optional[Path] = None) -> System:
    """The self-contained system as `cosim.engine.ssp.System`: the components' FMUs in
    ``fmu_dir``, the road FMU ``road_fmu`` (default ``fmu_dir / ROAD_FMU_FILE``)."""
    fmu_dir = Path(fmu_dir).absolute()
    road_fmu = Path(road_fmu).absolute() if road_fmu is not None else fmu_dir / ROAD_FMU_FILE
    return System(
        name=ROAD_SYSTEM_NAME, root=fmu_dir,
        components=tuple(Component(n, road_fmu if n == ROAD_COMPONENT else fmu_dir / f)
                         for n, f in ROAD_SYSTEM_COMPONENTS.items()),
        connections=ROAD_SYSTEM_CONNECTIONS, inputs=(),
        parameter_sets={name: dict(values) for name, values in SCENARIOS.items()},
        default_parameter_set=DEFAULT_SCENARIO, source=fmu_dir)


def _generation_tool() -> str:
    try:
        from importlib.metadata import version
        return f"mr-suspension-cosim {version('mr-suspension-cosim')}"
    except Exception:  # a source tree that is not installed
        return "mr-suspension-cosim"


def _item_name(var, value) -> str:
    """The name of the item of the Enumeration ``var`` (fmpy's model description) whose
    value (or name) ``value`` is."""
    items = {item.name: int(item.value) for item in var.declaredType.items}
    if isinstance(value, str) and value in items:
        return value
    for name, item_value in items.items():
        if not isinstance(value, (bool, str)) and item_value == value:
            return name
    raise ValueError(f"{var.name}: {value!r} is no item of {var.declaredType.name} ("
                     + ", ".join(f"{n} ({v})" for n, v in items.items()) + ")")


def _format(type_: str, value) -> str:
    if type_ == "Real":
        return repr(float(value))
    if type_ == "Integer":
        return str(int(value))
    if type_ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _xml(root) -> bytes:
    from lxml import etree
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _type_element(parent, prefix_ns: str, var) -> None:
    from lxml import etree
    if var.type not in ("Real", "Integer", "Boolean", "String"):
        raise ValueError(f"{var.name}: variables of type {var.type} cannot be written as SSP "
                         "connectors by this writer (Real, Integer, Boolean, String)")
    el = etree.SubElement(parent, f"{{{prefix_ns}}}{var.type}")
    if var.type == "Real" and var.unit:
        el.set("unit", var.unit)


def _ssd_xml(descriptions: Dict[str, object], flat_road: bool = False,
             with_road: bool = False, name: Optional[str] = None) -> bytes:
    """``SystemStructure.ssd`` from the model descriptions ``{FMU file name: md}``.

    ``flat_road``: the variant `FLAT_ROAD_SSD`: no system connectors and no connections to
    them (the road inputs keep their start value 0), and the default scenario bound to each
    component inline with the component's own variable names, which is what libcosim reads.

    ``with_road``: the SSD of `ROAD_SSP_FILE_NAME`: the road as the component `ROAD_COMPONENT`
    (`ROAD_FMU_FILE`, which needs its model description in ``descriptions``) driving the
    vehicle's road inputs, no system connectors, the default scenario bound per component
    as in the flat-road variant, and the road's time span as the default experiment.
    """
    from lxml import etree
    per_component = flat_road or with_road
    components = ROAD_SYSTEM_COMPONENTS if with_road else SYSTEM_COMPONENTS
    nsmap = {"ssd": _SSD, "ssc": _SSC}
    if per_component:
        nsmap["ssv"] = _SSV
    root = etree.Element(f"{{{_SSD}}}SystemStructureDescription", nsmap=nsmap)
    root.set("version", "1.0")
    name = name or (ROAD_SYSTEM_NAME if with_road else SYSTEM_NAME)
    root.set("name", name)
    if with_road:
        road_md = descriptions[ROAD_FMU_FILE]
        root.set("description", "Full vehicle with semi-active MR suspension on a recorded "
                                "road, self-contained: the component road (RoadPlayback.fmu) "
                                "plays the profile back into the vehicle's road inputs; the "
                                f"{DEFAULT_SCENARIO} scenario is bound per component; the "
                                "other scenarios are in resources/<name>.ssv. Road: "
                                + (road_md.description or "profile"))
    elif flat_road:
        root.set("description", "Variant of SystemStructure.ssd without system connectors: "
                                "the road inputs of the vehicle keep their start value 0 (a "
                                "flat road); the default scenario is bound per component. "
                                "For masters that cannot feed system connectors (libcosim).")
    else:
        root.set("description", "Full vehicle with semi-active MR suspension: 7-DOF vehicle, "
                                "four MR dampers, suspension controller; the road enters "
                                "through the system inputs road_FL, road_FR, road_RL, "
                                "road_RR [m]")
    root.set("generationTool", _generation_tool())
    system = etree.SubElement(root, f"{{{_SSD}}}System", name=name)

    variables = {name: {v.name: v for v in descriptions[f].modelVariables}
                 for name, f in components.items()}
    if not per_component:
        connectors = etree.SubElement(system, f"{{{_SSD}}}Connectors")
        for name in SYSTEM_INPUTS:
            # the type is that of the component input the connector drives
            target = next(variables[c.end_element][c.end_connector]
                          for c in SYSTEM_CONNECTIONS
                          if c.start_element is None and c.start_connector == name)
            connector = etree.SubElement(connectors, f"{{{_SSD}}}Connector", name=name,
                                         kind="input")
            connector.set("description", f"Road displacement under the {name[-2:]} tyre, "
                                         "positive up")
            _type_element(connector, _SSC, target)
        bindings = etree.SubElement(system, f"{{{_SSD}}}ParameterBindings")
        etree.SubElement(bindings, f"{{{_SSD}}}ParameterBinding",
                         source=f"resources/{DEFAULT_SCENARIO}.ssv")

    elements = etree.SubElement(system, f"{{{_SSD}}}Elements")
    for name, fmu in components.items():
        component = etree.SubElement(elements, f"{{{_SSD}}}Component", name=name,
                                     type=FMU_TYPE, source=f"resources/{fmu}")
        cs = etree.SubElement(component, f"{{{_SSD}}}Connectors")
        for var in descriptions[fmu].modelVariables:
            # no connector for an FMI Enumeration (see _libcosim_binding); a parameter set
            # sets a variable by name, connector or not (SSP 1.0, libcosim, fmpy, ours)
            if var.causality in _CONNECTOR_KINDS and var.type != "Enumeration":
                connector = etree.SubElement(cs, f"{{{_SSD}}}Connector", name=var.name,
                                             kind=var.causality)
                _type_element(connector, _SSC, var)
        own = _libcosim_binding(name, variables[name]) if per_component else {}
        if per_component and own:
            bindings = etree.SubElement(component, f"{{{_SSD}}}ParameterBindings")
            binding = etree.SubElement(bindings, f"{{{_SSD}}}ParameterBinding")
            values = etree.SubElement(binding, f"{{{_SSD}}}ParameterValues")
            values.append(_parameter_set(DEFAULT_SCENARIO, own, variables[name]))

    connections = etree.SubElement(system, f"{{{_SSD}}}Connections")
    for c in (ROAD_SYSTEM_CONNECTIONS if with_road else SYSTEM_CONNECTIONS):
        if flat_road and (c.start_element is None or c.end_element is None):
            continue
        attrs = {}
        if c.start_element is not None:
            attrs["startElement"] = c.start_element
        attrs["startConnector"] = c.start_connector
        if c.end_element is not None:
            attrs["endElement"] = c.end_element
        attrs["endConnector"] = c.end_connector
        etree.SubElement(connections, f"{{{_SSD}}}Connection", attrs)

    units = {}
    for fmu in dict.fromkeys(components.values()):
        for unit in descriptions[fmu].unitDefinitions:
            base = unit.baseUnit
            exponents = tuple((k, getattr(base, k, 0) if base is not None else 0)
                              for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad",
                                        "factor", "offset"))
            if units.setdefault(unit.name, exponents) != exponents:
                raise ValueError(f"unit {unit.name!r} is defined differently in {fmu} than in "
                                 "another FMU of the system")
    if units:
        element = etree.SubElement(root, f"{{{_SSD}}}Units")
        for name, exponents in units.items():
            u = etree.SubElement(element, f"{{{_SSC}}}Unit", name=name)
            b = etree.SubElement(u, f"{{{_SSC}}}BaseUnit")
            for k, v in exponents:
                if k in ("factor", "offset"):
                    if v != (1.0 if k == "factor" else 0.0):
                        b.set(k, repr(float(v)))
                elif v:
                    b.set(k, str(int(v)))
    if with_road:
        experiment = road_md.defaultExperiment
        etree.SubElement(root, f"{{{_SSD}}}DefaultExperiment",
                         startTime=repr(float(experiment.startTime)),
                         stopTime=repr(float(experiment.stopTime)))
    else:
        etree.SubElement(root, f"{{{_SSD}}}DefaultExperiment", startTime="0.0")
    return _xml(root)


def _libcosim_binding(component: str, variables: dict) -> dict:
    """The default scenario's values for ``component``, as its inline binding in the SSDs
    that libcosim reads (`FLAT_ROAD_SSD`, `ROAD_SSP_FILE_NAME`), without the FMI
    Enumerations.

    The encoding of an enumeration parameter (``controller.strategy``,
    ``controller.body_input``): SSP 1.0 gives it by item name, ``<ssv:Enumeration
    value="combined"/>``, and so do the ``resources/<scenario>.ssv`` files, which fmpy's
    ``read_ssv``, ``mr-cosim validate`` and our master (``cosim.engine.ssp``) read. libcosim
    (libcosimpy 0.0.6, checked) cannot take one anywhere: it aborts the whole process
    ("ssp_parser.cpp: Internal error", ``std::terminate``) on an ``ssv:Enumeration`` value
    and on an ``ssc:Enumeration`` connector ("Don't know how to handle Enumeration type!"),
    and drops every FMI 2.0 Enumeration variable from the FMU ("Enumeration variable type
    not supported ... will be ignored"), so that an ``ssv:Integer`` for it is skipped with
    "No such variable" (and is a type error for SSP checkers). The bindings libcosim reads
    therefore leave the enumerations out, and no SSD has a connector for one; libcosim
    runs them at the FMU's start value, which must then be the default scenario's value
    (checked here, so that the archive means the same in every master). Our reader takes
    the binding and the ``.ssv`` of the same name as one set."""
    own = {}
    for (element, variable), value in SCENARIOS[DEFAULT_SCENARIO].items():
        if element != component:
            continue
        var = variables[variable]
        if var.type == "Enumeration":
            start = var.start
            if start is None or _item_name(var, int(start)) != _item_name(var, value):
                raise ValueError(
                    f"{component}.{variable}: the {DEFAULT_SCENARIO} scenario gives "
                    f"{_item_name(var, value)!r}, the FMU's start value is {start}; libcosim "
                    "cannot set an FMI Enumeration, so the default scenario must leave it at "
                    "its start value")
            continue
        own[variable] = value
    return own


def _parameter_set(name: str, values: dict, variables: dict):
    """An ``ssv:ParameterSet`` element; ``values`` maps parameter names (as written) to
    values, ``variables`` the FMU variables that give their types."""
    from lxml import etree
    root = etree.Element(f"{{{_SSV}}}ParameterSet", nsmap={"ssv": _SSV, "ssc": _SSC})
    root.set("version", "1.0")
    root.set("name", name)
    if name in SCENARIO_DESCRIPTIONS:
        root.set("description", SCENARIO_DESCRIPTIONS[name])
    parameters = etree.SubElement(root, f"{{{_SSV}}}Parameters")
    for written, value in values.items():
        var = variables[written]
        type_ = var.type
        p = etree.SubElement(parameters, f"{{{_SSV}}}Parameter", name=written)
        # an FMI Enumeration by its item's name, as SSP 1.0 writes it (see _libcosim_binding)
        text = _item_name(var, value) if type_ == "Enumeration" else _format(type_, value)
        etree.SubElement(p, f"{{{_SSV}}}{type_}", value=text)
    return root


def _ssv_xml(name: str, values: dict, descriptions: Dict[str, object]) -> bytes:
    """``resources/<name>.ssv``: the scenario with hierarchical names ``component.variable``
    (it is bound at the system level)."""
    variables = {}
    written = {}
    for (element, variable), value in values.items():
        md = descriptions[SYSTEM_COMPONENTS[element]]
        variables[f"{element}.{variable}"] = next(v for v in md.modelVariables
                                                  if v.name == variable)
        written[f"{element}.{variable}"] = value
    root = _parameter_set(name, written, variables)
    root.set("generationTool", _generation_tool())
    return _xml(root)


def ssp_bytes(fmu_dir: Path, name: str = SYSTEM_NAME) -> bytes:
    """The SSP archive for the FMUs in ``fmu_dir``, as bytes (deterministic: equal FMUs
    give equal bytes). ``name``: the system's name (`NATIVE_SYSTEM_NAME` for the native
    twins).

    Raises
    ------
    SystemDescriptionError
        The system does not fit the FMUs (a missing FMU, an unknown variable, ...); every
        problem is listed and nothing is written.
    """
    from fmpy import read_model_description

    fmu_dir = Path(fmu_dir)
    system = project_system(fmu_dir)
    problems = check_system(system)
    if problems:
        raise SystemDescriptionError(fmu_dir, problems)
    files = list(dict.fromkeys(SYSTEM_COMPONENTS.values()))
    descriptions = {f: read_model_description(str(fmu_dir / f)) for f in files}

    entries = [(SSD_FILE_NAME, _ssd_xml(descriptions, name=name), zipfile.ZIP_DEFLATED),
               (FLAT_ROAD_SSD, _ssd_xml(descriptions, flat_road=True, name=name),
                zipfile.ZIP_DEFLATED)]
    entries += [(f"resources/{f}", (fmu_dir / f).read_bytes(), zipfile.ZIP_STORED)
                for f in files]  # an FMU is a zip already
    entries += [(f"resources/{name}.ssv", _ssv_xml(name, values, descriptions),
                 zipfile.ZIP_DEFLATED) for name, values in SCENARIOS.items()]
    return _zip(entries)


def _zip(entries) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as z:
        for arcname, data, compression in entries:
            info = zipfile.ZipInfo(arcname, date_time=_ZIP_TIME)
            info.compress_type = compression
            info.external_attr = 0o644 << 16
            z.writestr(info, data)
    return buffer.getvalue()


def road_ssp_bytes(fmu_dir: Path, road_fmu: Optional[Path] = None,
                   name: str = ROAD_SYSTEM_NAME) -> bytes:
    """The self-contained archive `ROAD_SSP_FILE_NAME` as bytes (deterministic)::

        FullVehicleRoad.ssp
          SystemStructure.ssd          road + vehicle, dampers, controller; every connection
                                       between components; the default scenario bound per
                                       component (libcosim reads only those)
          resources/RoadPlayback.fmu   the road profile, played back (cosim.build.python_fmus.build_road_fmu)
          resources/VehiclePlant.fmu, MRDamper.fmu, SuspensionController.fmu
          resources/<scenario>.ssv     one parameter set per scenario, names
                                       <component>.<variable> (for masters that take one,
                                       e.g. fmpy's simulate_ssp(parameter_set=...))

    Parameters
    ----------
    fmu_dir : Path
        Folder with the system's FMUs (and, by default, ``RoadPlayback.fmu``).
    road_fmu : Path, optional
        The road FMU to pack (default ``fmu_dir / ROAD_FMU_FILE``).

    Raises
    ------
    SystemDescriptionError
        The FMUs do not fit the system (a missing road FMU, ...); nothing is written.
    """
    from fmpy import read_model_description

    fmu_dir = Path(fmu_dir)
    system = project_road_system(fmu_dir, road_fmu)
    problems = check_system(system)
    if problems:
        raise SystemDescriptionError(fmu_dir, problems)
    paths = {ROAD_FMU_FILE: system.component(ROAD_COMPONENT).fmu}
    paths.update({f: fmu_dir / f for f in dict.fromkeys(SYSTEM_COMPONENTS.values())})
    descriptions = {f: read_model_description(str(path)) for f, path in paths.items()}
    entries = [(SSD_FILE_NAME, _ssd_xml(descriptions, with_road=True, name=name),
                zipfile.ZIP_DEFLATED)]
    entries += [(f"resources/{f}", path.read_bytes(), zipfile.ZIP_STORED)
                for f, path in paths.items()]
    entries += [(f"resources/{name}.ssv", _ssv_xml(name, values, descriptions),
                 zipfile.ZIP_DEFLATED) for name, values in SCENARIOS.items()]
    return _zip(entries)


def _write_if_changed(out: Path, data: bytes) -> bool:
    """Write ``data`` to ``out`` atomically unless the file holds those bytes already."""
    try:
        if out.read_bytes() == data:
            return False
    except OSError:
        pass
    out.parent.mkdir(parents=True, exist_ok=True)
    with replaced_whole(out, binary=True) as f:
        f.write(data)
    return True


def build_system_ssp(fmu_dir: Path, out: Optional[Path] = None) -> Tuple[Path, bool]:
    """Write the system's SSP archive unless an identical one is there already.

    Parameters
    ----------
    fmu_dir : Path
        Folder with the FMUs of `SYSTEM_COMPONENTS` (as ``mr-cosim build`` writes them).
    out : Path, optional
        The archive to write (default ``fmu_dir / "FullVehicle.ssp"``).

    Returns
    -------
    (Path, bool)
        The archive and whether it was written (``False``: its bytes were already those
        it would get), like ``cosim.build.python_fmus.build_fmu``.
    """
    fmu_dir = Path(fmu_dir)
    out = Path(out) if out is not None else fmu_dir / SSP_FILE_NAME
    return out, _write_if_changed(out, ssp_bytes(fmu_dir))


def build_road_system_ssp(fmu_dir: Path, out: Optional[Path] = None,
                          road_fmu: Optional[Path] = None) -> Tuple[Path, bool]:
    """Write the self-contained `ROAD_SSP_FILE_NAME` (see `road_ssp_bytes`) unless an
    identical one is there already.

    Parameters
    ----------
    fmu_dir : Path
        Folder with the system's FMUs and, by default, ``RoadPlayback.fmu`` (``mr-cosim
        build`` writes them; ``cosim.build.python_fmus.build_road_fmu`` builds the road FMU from any
        ``cosim.car.road.RoadProfile``).
    out : Path, optional
        The archive to write (default ``fmu_dir / "FullVehicleRoad.ssp"``).
    road_fmu : Path, optional
        The road FMU to pack (default ``fmu_dir / "RoadPlayback.fmu"``).

    Returns
    -------
    (Path, bool)
        The archive and whether it was written.
    """
    fmu_dir = Path(fmu_dir)
    out = Path(out) if out is not None else fmu_dir / ROAD_SSP_FILE_NAME
    return out, _write_if_changed(out, road_ssp_bytes(fmu_dir, road_fmu))


#: The systems of the native (C) twins (``cosim.build.native``): the same systems, with the
#: FMUs of ``fmus/native``.
NATIVE_SYSTEM_NAME = "FullVehicleNative"
NATIVE_ROAD_SYSTEM_NAME = "FullVehicleRoadNative"


def build_native_system_ssps(fmu_dir: Path) -> list:
    """Write ``fmu_dir/FullVehicleNative.ssp`` and ``fmu_dir/FullVehicleRoadNative.ssp``
    from the native twins in ``fmu_dir/native`` (unless identical ones are there);
    ``[(path, written), (path, written)]``."""
    fmu_dir = Path(fmu_dir)
    native = fmu_dir / "native"
    out = fmu_dir / f"{NATIVE_SYSTEM_NAME}.ssp"
    road_out = fmu_dir / f"{NATIVE_ROAD_SYSTEM_NAME}.ssp"
    return [(out, _write_if_changed(out, ssp_bytes(native, name=NATIVE_SYSTEM_NAME))),
            (road_out, _write_if_changed(road_out, road_ssp_bytes(
                native, name=NATIVE_ROAD_SYSTEM_NAME)))]


def write_system_ssp(fmu_dir: Path, out: Optional[Path] = None) -> Path:
    """Write ``fmu_dir / "FullVehicle.ssp"`` (or ``out``) and return its path.

    The file is rewritten only if its bytes would change; `build_system_ssp` also says
    whether it was. Raises `cosim.errors.SystemDescriptionError` when the FMUs do not fit
    the system.
    """
    return build_system_ssp(fmu_dir, out)[0]


def fmpy_parameter_set(ssp_path, scenario: str = DEFAULT_SCENARIO):
    """A scenario's ``.ssv`` as fmpy's ``simulate_ssp(parameter_set=...)`` needs it.

    fmpy's ``read_ssv`` gives every value as a string and ``simulate_ssp`` sets a Boolean
    as ``value != 0.0``, so the string "false" would become true, and an Enumeration as
    ``int(value)``, which an item name is not: the values are converted to Python types
    here, an item name to its value (from the archive's FMUs, through `cosim.engine.ssp`).
    """
    from fmpy.ssp.ssd import read_ssv

    from cosim.engine.ssp import open_system
    parameter_set = read_ssv(str(ssp_path), resource=f"resources/{scenario}.ssv")
    convert = {"Real": float, "Integer": int, "Boolean": lambda s: s in ("true", "1")}
    items = {}
    if any(p.type == "Enumeration" for p in parameter_set.parameters):
        with open_system(ssp_path, check=False) as system:
            items = {f"{e}.{v}": value for (e, v), value in
                     system.parameter_sets[scenario].items()}
    for p in parameter_set.parameters:
        p.value = items[p.name] if p.type == "Enumeration" else convert.get(p.type, str)(p.value)
    return parameter_set
