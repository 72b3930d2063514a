"""The whole car as one FMU: ``mr-cosim export-system --out PATH.fmu [--scenario NAME]
[--native]``.

`export_system` packs the components of an SSP system (by default ``fmus/FullVehicle.ssp``:
the vehicle, the four dampers and the controller) and their connections into one FMI 2.0
co-simulation FMU with fmpy's container FMU (``fmpy.container_fmu``; its native
``container_fmu`` library steps the components), for tools that import a single FMU
(Simulink, Modelica tools, a C++ master).

With ``native=True`` (``--native``) it packs the native (C) twins instead
(``fmus/FullVehicleNative.ssp``, built by ``mr-cosim build`` where a C compiler is found;
see ``cosim.build.native``). The container's own library is fmpy's, compiled code that
needs libc and libgcc_s only, so with the native twins inside the exported FMU needs no
Python interpreter anywhere: no component embeds CPython, a host that is not Python needs
neither ``LD_PRELOAD`` of libpython nor a ``PYTHONPATH`` with numpy (a pythonfmu FMU
calls into libpython, which a host that is not Python has not loaded: it fails with
"undefined symbol: _Py_NoneStruct"), and the archive has no ``resources/requirements.txt``. The
Python export's components are pythonfmu FMUs, each of which embeds the host's (or a
preloaded) CPython and needs numpy. Both exports have the same interface and give the same
numbers to about 1e-13 of each output's peak (the twins' own difference), and the native
one runs in a C host without Python (tests/integration/test_native_hosts.py).

Platforms: fmpy ships its container library for linux64, win64 and darwin64, but the
container runs on a platform only where every component FMU it unpacks has a binary too.
The export keeps ``binaries/<platform>/`` only for those
(`cosim.engine.archive.missing_platforms`, from what the component FMUs hold), and
``mr-cosim validate`` checks the same of any fmpy container ("container platforms"). The
Python components are pythonfmu FMUs, whose library has two defects that crashed hosts of
the container; the components work around both themselves
(``cosim.build.fmi_glue.slave.guard_the_host``, docs/interop.md).

The container's variables:

* inputs: the system's input connectors, ``road_FL`` .. ``road_RR`` [m], each routed to the
  component inputs it drives;
* outputs: every output of every component, under its own name when no other component has
  an output of that name (``a_g``, ``theta``, ``defl_FL``, ``tyre_load_dyn_FL``,
  ``I_cmd_FL`` ...), else as ``component.variable`` (``damper_FL.F``, ``damper_FL.I_eff``);
* parameters: every parameter of every component as ``component.variable``, with the
  scenario's value (its ``.ssv``) or the FMU's own start value; the container sets them
  when it is instantiated, and a host may set them again before initialisation;
* a variable ``time`` (the container's own clock), which the container FMU requires.

How the container steps (fmpy 0.3.32's ``container_fmu``, checked by the tests)
-------------------------------------------------------------------------------------
Every host step is cut into steps of the container's fixed step (`export_system`'s
``step``, 1 ms). In each, the container calls ``fmi2DoStep`` on every component from the
same time, one after the other in one thread, then runs through the connections in their
listed order, each a ``fmi2GetReal`` on its source and a ``fmi2SetReal`` on its target.
(Its ``parallelDoStep`` option is not implemented in fmpy 0.3.32's library: ``fmi2DoStep``
panics with "not yet implemented" and aborts the host process; a test keeps the evidence,
so the export always writes ``parallelDoStep = false``.) The host's inputs go straight to
the component inputs, so the road is held over each host step.

The components step on the values of ``t_k``: Jacobi. But an output that depends directly
on an input (the vehicle's accelerations on the damper forces, the damper force on the
deflection rate) is computed when it is read, from the inputs as they stand, so the order
of the connections matters. `exchange_order` lists them so that every output is read
before any input it depends on is set: then every input gets the value its source had
right after its step, which is exactly the Jacobi exchange of libcosim and of
``cosim.car.experiment.run(..., algorithm="jacobi")``. (When no such order exists, an algebraic
loop of direct feed-through, `exchange_order` raises.)

Two differences remain, both explained and measured by the tests:

* Initialisation: the container exchanges values once, in initialisation mode, and not
  after it. The controller takes its sample of ``t0`` in ``fmi2ExitInitializationMode``
  (1 A at rest), so the dampers' first step sees 0 A, where our master and libcosim give
  them the controller's ``t0`` command. With the dampers' current lag (10 ms) the
  difference stays (``theta`` differs by up to 0.8 % of its peak in 1 s); with the lag off
  (``damper_*.time_constant = 0``) the states are ours bit for bit.
* Reading: a host reads the container's outputs after the exchange, so an output with
  direct feed-through shows the value for the inputs just set (the vehicle's ``a_g`` with
  the damper forces of ``t_{k+1}``), where our master records it right after the step
  (with the forces of ``t_k``). States and outputs without feed-through (``theta``,
  ``defl_FL``, ``tyre_load_dyn_FL``, ``I_cmd_FL`` ...) are the same numbers.
"""
from __future__ import annotations

import heapq
import os
import shutil
import uuid
import zipfile
from collections import defaultdict
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from cosim.car.constants import DEFAULT_SYSTEM
from cosim.errors import UsageError
from cosim.engine.archive import binary_platforms, container_components, missing_platforms
from cosim.engine.lifecycle import temporary_directory

__all__ = ["DEFAULT_STEP", "DEFAULT_NATIVE_SYSTEM", "export_system", "exchange_order",
           "container_names", "python_components"]

#: The system ``native=True`` exports by default: the same car, the native (C) twins.
DEFAULT_NATIVE_SYSTEM = Path("fmus") / "FullVehicleNative.ssp"
#: The container's fixed internal step [s], the step of the paper's runs.
DEFAULT_STEP = 0.001
REQUIREMENTS = "resources/requirements.txt"
#: The model identifier (and library name) of fmpy's container FMU
CONTAINER_IDENTIFIER = "container_fmu"


def _depends(md) -> Dict[str, Optional[set]]:
    """``{output name: names of the inputs it depends on directly}`` from the model
    description's ``ModelStructure/Outputs``; ``None``: not declared (all inputs)."""
    out = {}
    for unknown in md.outputs:
        deps = unknown.dependencies
        out[unknown.variable.name] = None if deps is None else {v.name for v in deps}
    return out


def exchange_order(connections: Sequence, depends: Dict[str, Dict[str, Optional[set]]],
                   inputs_of: Dict[str, Sequence[str]]) -> List[int]:
    """The order in which a container that gets and sets one connection at a time must
    go through ``connections`` so that the exchange is Jacobi's.

    A connection ``A.y -> B.u`` must come before every connection that sets an input of
    ``A`` that ``y`` depends on directly: then ``y`` is read as it was right after the
    step. Ties keep the given order.

    Parameters
    ----------
    connections : sequence of cosim.engine.ssp.Connection
        Between components (no system connectors).
    depends : ``{component: {output: set of input names or None (all inputs)}}``
    inputs_of : ``{component: its input names}``, for the outputs declared as depending on
        all inputs.

    Returns
    -------
    list of int
        Indices into ``connections``.

    Raises
    ------
    ValueError
        The feed-through forms a loop (an output depends directly on an input that depends
        directly on that output): no order gives a Jacobi exchange.
    """
    setters = defaultdict(list)  # (component, input) -> connections that set it
    for j, c in enumerate(connections):
        setters[(c.end_element, c.end_connector)].append(j)
    after = defaultdict(set)  # i -> connections that must come after i
    indegree = [0] * len(connections)
    for i, c in enumerate(connections):
        deps = depends.get(c.start_element, {}).get(c.start_connector, None)
        if deps is None:
            deps = set(inputs_of.get(c.start_element, ()))
        for name in deps:
            for j in setters.get((c.start_element, name), ()):
                if j != i and j not in after[i]:
                    after[i].add(j)
                    indegree[j] += 1
    ready = [i for i, d in enumerate(indegree) if d == 0]
    heapq.heapify(ready)
    order = []
    while ready:
        i = heapq.heappop(ready)
        order.append(i)
        for j in after[i]:
            indegree[j] -= 1
            if indegree[j] == 0:
                heapq.heappush(ready, j)
    if len(order) != len(connections):
        stuck = [str(connections[i]) for i, d in enumerate(indegree) if d > 0]
        raise UsageError("the connections form a loop of direct feed-through, so no order "
                         "of a one-at-a-time exchange is Jacobi's: " + ", ".join(stuck))
    return order


def container_names(components: Dict[str, object]) -> Dict[Tuple[str, str], str]:
    """Container variable names of the component outputs ``{(component, output): name}``:
    the output's own name if no other component has an output of that name, else
    ``component.output``."""
    owners = defaultdict(list)
    for name, md in components.items():
        for v in md.modelVariables:
            if v.causality == "output":
                owners[v.name].append(name)
    return {(c, v): (v if len(owners[v]) == 1 else f"{c}.{v}")
            for v, cs in owners.items() for c in cs}


def _typed_copy(variable):
    """The component variable as the container's configuration wants it in a connection:
    fmpy 0.3.32's ``write_configuration`` writes the FMI 2 type name ("Real") for
    connections, which its container library does not parse ("Float64")."""
    from attrs import evolve
    return evolve(variable, type={"Real": "Float64", "Integer": "Int32"}.get(variable.type,
                                                                           variable.type))


def _requirements(files: Dict[str, Path]) -> str:
    """The union of the components' ``resources/requirements.txt`` (pythonfmu FMUs carry
    one), as one requirements file."""
    lines = []
    for path in dict.fromkeys(files.values()):
        try:
            with zipfile.ZipFile(path) as z:
                text = z.read(REQUIREMENTS).decode("utf-8")
        except KeyError:
            continue
        for line in text.splitlines():
            line = line.strip()
            if line and not line.startswith("#") and line not in lines:
                lines.append(line)
    head = ("# run-time requirements of the components (pythonfmu FMUs): a Python 3 with "
            "these packages\n")
    return head + "".join(f"{line}\n" for line in lines) if lines else \
        head + "# none beyond the Python standard library\n"


def _is_python_fmu(md) -> bool:
    """A pythonfmu FMU (its binary embeds CPython), as `cosim.engine.fmu.FmuSlave` tells."""
    return (md.generationTool or "").startswith("PythonFMU")


def python_components(model_descriptions: Dict[str, object]) -> List[str]:
    """The components ``{name: model description}`` whose FMU is a pythonfmu FMU."""
    return [name for name, md in model_descriptions.items() if _is_python_fmu(md)]


def _format_start(type_: str, value) -> str:
    if type_ == "Real":
        return repr(float(value))
    if type_ in ("Integer", "Enumeration"):
        return str(int(value))
    if type_ == "Boolean":
        if isinstance(value, str):
            return "true" if value.strip() in ("true", "1") else "false"
        return "true" if value else "false"
    return str(value)


def export_system(out, system=None, scenario: Optional[str] = "combined",
                  step: float = DEFAULT_STEP, native: bool = False,
                  _parallel_do_step: bool = False) -> Path:
    """Write the system as one co-simulation FMU (fmpy's container FMU) and return its path.

    Parameters
    ----------
    out : path
        The ``.fmu`` file to write (replaced if it exists).
    system : path or None
        SSP file, folder or ``.ssd`` with system input connectors; its FMUs are packed
        into the container. None: ``fmus/FullVehicle.ssp``, or with ``native``
        ``fmus/FullVehicleNative.ssp``.
    scenario : str or None
        Parameter set of the system whose values become the start values of the
        container's parameters (``passive``, ``skyhook``, ``combined`` ...); None: the FMUs'
        own start values.
    step : float
        The container's fixed internal step [s]; a host's communication step must be a
        whole multiple of it.
    native : bool
        Export the native (C) twins: the default system becomes
        ``fmus/FullVehicleNative.ssp``, and a system with a Python (pythonfmu) component
        is refused, so that the FMU written needs no Python interpreter (see the module
        docstring).
    _parallel_do_step : bool
        Only for the test that shows why it stays off: the container's ``parallelDoStep``
        (fmpy 0.3.32 aborts the host process in ``fmi2DoStep``).

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        Unknown scenario, a step that is not > 0, connections to system outputs, an
        algebraic loop of direct feed-through (see `exchange_order`), or with ``native`` a
        component that is a Python FMU.
    cosim.errors.SystemDescriptionError
        The system does not fit its FMUs.
    """
    from fmpy import read_model_description
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import (CoSimulation, DefaultExperiment, ModelDescription,
                                        ModelVariable, Unknown)

    from cosim.engine.ssp import open_system, parameter_set

    if not (isinstance(step, (int, float)) and step > 0):
        raise UsageError(f"step must be a number > 0 [s] but was {step!r}")
    if not isinstance(out, (str, os.PathLike)):
        raise UsageError(f"out (--out) must be the path of the .fmu file to write but was "
                         f"{out!r} ({type(out).__name__})")
    out = Path(out)
    if out.suffix.lower() != ".fmu" or out.is_dir():
        folder = out.is_dir()
        what = "a folder" if folder else (f"its suffix is {out.suffix!r}" if out.suffix
                                          else "it has no suffix")
        example = out / "FullVehicle.fmu" if folder else out.with_suffix(".fmu")
        raise UsageError(f"out (--out) must be the path of the .fmu file to write (a name "
                         f"ending in .fmu, not a folder) but was {str(out)!r}: {what}; for "
                         f"example --out {example}")
    if system is None:
        system = DEFAULT_NATIVE_SYSTEM if native else DEFAULT_SYSTEM
    with open_system(system) as sysd:
        values = parameter_set(sysd, scenario) if scenario is not None else {}
        if any(c.end_element is None for c in sysd.connections):
            raise UsageError("connections to system output connectors cannot be exported")
        mds = {c.name: read_model_description(str(c.fmu)) for c in sysd.components}
        python = python_components(mds)
        if native and python:
            raise UsageError(
                f"native export: the component(s) {', '.join(python)} of {system} are Python "
                f"FMUs (pythonfmu), which need a Python interpreter; export the system of the "
                f"native twins, {DEFAULT_NATIVE_SYSTEM} (mr-cosim build writes it where a C "
                f"compiler is found)")
        variables = {n: {v.name: v for v in md.modelVariables} for n, md in mds.items()}
        files = {c.name: Path(c.fmu) for c in sysd.components}
        stems = {}
        for name, path in files.items():
            other = stems.setdefault(path.stem, path)
            if other.read_bytes() != path.read_bytes():
                raise UsageError(f"two different FMUs are both called {path.stem}.fmu; the "
                                 "container unpacks each FMU file once under its name")

        with temporary_directory("export") as tmp:
            tmp = Path(tmp)
            # the container unpacks each FMU file into resources/<file stem>; the four
            # dampers share one
            comps = {name: Component(name=name, filename=files[name],
                                     modelDescription=mds[name]) for name in files}

            container_vars: List[ModelVariable] = [ModelVariable(
                name="time", type="Real", causality="independent", variability="continuous",
                description="Simulation time")]
            container_vars[0].unit = "s"
            mappings = {}
            outputs = []

            def add(var, targets):
                container_vars.append(var)
                mappings[var] = targets

            # inputs: the system's input connectors, to every component input they drive
            for name in sysd.inputs:
                targets = [(comps[c.end_element], variables[c.end_element][c.end_connector])
                           for c in sysd.connections
                           if c.start_element is None and c.start_connector == name]
                first = targets[0][1]
                var = ModelVariable(name=name, type=first.type, causality="input",
                                    variability=first.variability or "continuous",
                                    description=first.description, start="0.0")
                var.unit = first.unit
                add(var, targets)
            # outputs: every component output
            names = container_names(mds)
            for comp in sysd.components:
                for v in mds[comp.name].modelVariables:
                    if v.causality != "output":
                        continue
                    var = ModelVariable(name=names[(comp.name, v.name)], type=v.type,
                                        causality="output", variability=v.variability,
                                        initial="calculated",
                                        description=f"{comp.name}.{v.name}: {v.description}"
                                        if v.description else f"{comp.name}.{v.name}")
                    var.unit = v.unit
                    add(var, [(comps[comp.name], v)])
                    outputs.append(var)
            # parameters: every component parameter, the scenario's value as start value
            for comp in sysd.components:
                for v in mds[comp.name].modelVariables:
                    if v.causality != "parameter":
                        continue
                    value = values.get((comp.name, v.name), v.start)
                    if value is None:
                        continue  # no start value to give it (FMI requires one)
                    # an FMI Enumeration (controller.strategy) as the Integer it is set
                    # with: the container declares no types, its library maps no Enumeration
                    type_ = "Integer" if v.type == "Enumeration" else v.type
                    var = ModelVariable(name=f"{comp.name}.{v.name}", type=type_,
                                        causality="parameter",
                                        variability=v.variability or "fixed",
                                        description=v.description,
                                        start=_format_start(v.type, value))
                    var.unit, var.min, var.max = v.unit, v.min, v.max
                    add(var, [(comps[comp.name], v)])

            depends = {n: _depends(md) for n, md in mds.items()}
            inputs_of = {n: [v.name for v in md.modelVariables if v.causality == "input"]
                         for n, md in mds.items()}
            internal = [c for c in sysd.connections if c.start_element is not None]
            order = exchange_order(internal, depends, inputs_of)
            connections = [Connection(
                startElement=comps[c.start_element],
                startConnectors=[_typed_copy(variables[c.start_element][c.start_connector])],
                endElement=comps[c.end_element],
                endConnectors=[_typed_copy(variables[c.end_element][c.end_connector])])
                for c in (internal[i] for i in order)]

            units = {}
            for md in mds.values():
                for unit in md.unitDefinitions:
                    units.setdefault(unit.name, unit)
            token = "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, "mr-suspension-cosim/container/"
                                        + repr((scenario, step, _parallel_do_step,
                                                sorted((n, md.guid) for n, md in mds.items()))))
            title = f"{sysd.name}, scenario {scenario}" if scenario else sysd.name
            md = ModelDescription(
                fmiVersion="2.0", modelName=sysd.name, instantiationToken=token,
                description=(f"{title}: the components "
                             f"{', '.join(c.name for c in sysd.components)} and their "
                             "connections in one FMU (fmpy container FMU; Jacobi steps of "
                             f"{step} s with the exchange in feed-through order)"),
                generationTool="mr-suspension-cosim (cosim.build.export with fmpy.container_fmu)",
                unitDefinitions=list(units.values()),
                defaultExperiment=DefaultExperiment(startTime="0.0", stepSize=repr(step)),
                coSimulation=CoSimulation(modelIdentifier=CONTAINER_IDENTIFIER,
                                          fixedInternalStepSize=step),
                modelVariables=container_vars,
                outputs=[Unknown(variable=v) for v in outputs],
                initialUnknowns=[Unknown(variable=v) for v in outputs])
            config = Configuration(parallelDoStep=_parallel_do_step, modelDescription=md,
                                   components=list(comps.values()), connections=connections,
                                   variableMappings=mappings)
            unzip = tmp / "container"
            unzip.mkdir()
            built = tmp / "container.fmu"
            create_container_fmu(config, unzip, built)
            # fmpy 0.3.32 zips the folder it writes its archive into, so the FMU holds a
            # truncated "Container.zip" of itself: copy everything else, and add the
            # Python components' run-time requirements for `pythonfmu deploy -f
            # <container>.fmu` (none without Python components: nothing needs Python)
            clean = tmp / "clean.fmu"
            with zipfile.ZipFile(built) as src, zipfile.ZipFile(clean, "w",
                                                               zipfile.ZIP_DEFLATED) as dst:
                dropped = _unheld_platforms(src)
                for item in src.infolist():
                    if item.filename.split("/")[:2] in (["binaries", p] for p in dropped):
                        continue
                    if item.filename not in ("Container.zip", REQUIREMENTS):
                        data = src.read(item.filename)
                        if item.filename == "modelDescription.xml":
                            data = complete_container_xml(data, mds.values())
                        dst.writestr(item, data)
                if python:
                    dst.writestr(REQUIREMENTS, _requirements(
                        {n: f for n, f in files.items() if n in python}))
            out.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(clean), str(out))
    return out


def _unheld_platforms(archive: zipfile.ZipFile) -> List[str]:
    """The platforms fmpy's container brings its library for (``binaries/<platform>/``)
    that some component lacks (`cosim.engine.archive.missing_platforms`): the export leaves
    them out, so that the container declares a platform only where all of it runs. Raises
    `UsageError` when no platform is left."""
    names = archive.namelist()
    components = container_components(archive)
    have = binary_platforms(names, CONTAINER_IDENTIFIER)
    missing = missing_platforms(names, have, components)
    dropped = sorted({platform for platform, _, _ in missing})
    if have and set(dropped) == set(have):
        lacking = "; ".join(f"{name} has no {path}" for _, name, path in missing)
        raise UsageError("no platform of the container (" + ", ".join(sorted(have)) +
                         ") has a binary in every component FMU: " + lacking)
    return dropped


#: The categories fmpy 0.3.32's container library logs in (its binary's strings).
CONTAINER_LOG_CATEGORIES = ("logFMICalls", "logStatusError")


def complete_container_xml(xml: bytes, component_mds) -> bytes:
    """fmpy's container model description, made what FMI 2.0.4 requires of it:

    * no ``canHandleMultipleSetPerTimeInstant`` on the variables (section 2.2.7: "only for
      Model Exchange"; the container is a co-simulation FMU);
    * ``<LogCategories>`` declaring every category the FMU logs in (section 2.1.5: the
      categories of the messages must be among them): the container library's own and
      those of the components, whose messages it forwards.
    """
    from xml.etree import ElementTree as ET
    root = ET.fromstring(xml)
    for sv in root.iter("ScalarVariable"):
        sv.attrib.pop("canHandleMultipleSetPerTimeInstant", None)
    names = dict.fromkeys(CONTAINER_LOG_CATEGORIES)
    for md in component_mds:
        for category in md.logCategories:
            names.setdefault(category.name)
    categories = root.find("LogCategories")
    if categories is None:
        categories = ET.Element("LogCategories")
        after = [t for t in ("UnitDefinitions", "TypeDefinitions") if root.find(t) is not None]
        position = (list(root).index(root.find(after[-1])) + 1 if after
                    else list(root).index(root.find("CoSimulation")) + 1)
        root.insert(position, categories)
    have = {c.get("name") for c in categories}
    for name in names:
        if name not in have:
            ET.SubElement(categories, "Category", name=name)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
