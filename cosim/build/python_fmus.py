"""Build the project's FMUs with pythonfmu and complete their model descriptions.

pythonfmu's generated ``modelDescription.xml`` lacks units, min/max/nominal, output
dependencies and ``InitialUnknowns`` (``fmpy.validation.validate_fmu`` reports the missing
``ModelStructure/InitialUnknowns`` of every pythonfmu 0.7 FMU). Each slave declares
its interface once, as a ``VARIABLES`` table of ``cosim.build.fmi_glue.slave.Var``; this module
reads that table and writes the missing parts, so that ``fmpy.validation.validate_fmu``
reports no problem.

Builds are incremental: the FMU carries the hash of everything it was built from
(``resources/build_info.json``); an FMU whose hash matches is not rebuilt.

Besides the three FMUs of the system (`FMUS`), `build_road_fmu` builds ``RoadPlayback.fmu``
(`ROAD_FMU`), a signal source that plays a road profile back from its ``resources/road.csv``,
and `build_road_system` builds it with the default road (`default_road`) and writes the
self-contained ``FullVehicleRoad.ssp`` next to it (see ``cosim.car.system.build_road_system_ssp``).
"""
from __future__ import annotations

import hashlib
import importlib
import json
import shutil
import sys
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from cosim.build.fmi_glue import slave
from cosim.build import common
from cosim.build.common import BUILD_INFO, built_hash, project_version, xml_bytes
from cosim.engine.lifecycle import temporary_directory

@dataclass(frozen=True)
class FmuSpec:
    """One FMU of the project: its package, slave script and run-time requirements."""

    package: str  # import package inside the FMU, unique to it
    script: str  # slave module inside the package; becomes the FMU's top-level script
    class_name: str  # slave class; also the FMU's file name and modelIdentifier
    requirements: tuple  # pip requirement lines the FMU needs at run time

    @property
    def file_name(self) -> str:
        return f"{self.class_name}.fmu"


FMUS = (
    FmuSpec("vehicle_fmu", "vehicle_plant", "VehiclePlant", ("numpy>=1.22",)),
    FmuSpec("damper_fmu", "mr_damper", "MRDamper", ()),
    FmuSpec("controller_fmu", "suspension_controller", "SuspensionController", ()),
)

#: The road signal source; built with a profile (`build_road_fmu`), not by `build_all`.
ROAD_FMU = FmuSpec("road_fmu", "road_playback", "RoadPlayback", ())
#: File name of the profile inside RoadPlayback.fmu (``resources/road.csv``).
ROAD_TABLE = "road.csv"
#: The road `build_road_system` (``mr-cosim build``) puts into RoadPlayback.fmu:
#: ``cosim.car.road.generate_road`` arguments.
DEFAULT_ROAD = dict(road_class="D", speed_kmh=40.0, duration=20.0, dt=0.001, seed=1,
                    mode="delayed")


def _package_dir(spec: FmuSpec) -> Path:
    return Path(importlib.import_module(spec.package).__file__).parent


def _source_files(spec: FmuSpec):
    pkg = _package_dir(spec)
    return sorted(p for p in pkg.rglob("*.py") if "__pycache__" not in p.parts)


def source_hash(spec: FmuSpec, data_files: dict = None) -> str:
    """Hash of every input of the build: sources, the FMI layer, requirements, tools, and
    the data files packed into ``resources/`` (``{file name: bytes}``), if any."""
    import pythonfmu
    h = hashlib.sha256()
    pkg = _package_dir(spec)
    for path in _source_files(spec):
        h.update(path.relative_to(pkg).as_posix().encode())
        h.update(path.read_bytes())
    h.update(Path(slave.__file__).read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(Path(common.__file__).read_bytes())
    h.update(repr((spec, pythonfmu.__version__)).encode())
    for name in sorted(data_files or {}):
        h.update(b"\0data\0" + name.encode() + b"\0")
        h.update(hashlib.sha256(data_files[name]).digest())
    return h.hexdigest()


def _fmt(value: float) -> str:
    return f"{value:.16g}"


def complete_model_description(xml: bytes, variables, guid: str, version: str) -> bytes:
    """Add units, bounds, enumeration types, output dependencies and InitialUnknowns to
    pythonfmu's XML."""
    root = ET.fromstring(xml)
    root.set("guid", "{%s}" % guid)
    root.set("version", version)
    table = {v.name: v for v in variables}
    scalars = root.find("ModelVariables").findall("ScalarVariable")
    index = {sv.get("name"): i + 1 for i, sv in enumerate(scalars)}
    missing = set(table) - set(index)
    if missing:
        raise RuntimeError(f"variables declared but not registered: {sorted(missing)}")

    used_units = []
    enumerations = {}  # SimpleType name -> cosim.build.fmi_glue.slave.Enumeration, in first use order
    for sv in scalars:
        var = table[sv.get("name")]
        if var.type == "Enumeration":
            _enumeration_element(sv, var)
            enumerations.setdefault(var.enumeration.name, var.enumeration)
            continue
        typed = sv.find(var.type)
        if typed is None or var.type == "Boolean":
            continue
        if var.unit and var.type == "Real":
            typed.set("unit", var.unit)
            if var.unit not in used_units:
                used_units.append(var.unit)
        for attr in ("min", "max", "nominal"):
            value = getattr(var, attr)
            if value is not None and not (attr == "nominal" and var.type != "Real"):
                typed.set(attr, _fmt(value) if var.type == "Real" else str(int(value)))

    # UnitDefinitions go right after <CoSimulation> (FMI 2.0 schema order)
    units = ET.Element("UnitDefinitions")
    for name in used_units:
        unit = ET.SubElement(units, "Unit", name=name)
        exponents = slave.UNITS[name]
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in exponents.items()})
    position = list(root).index(root.find("CoSimulation")) + 1
    root.insert(position, units)
    if enumerations:  # TypeDefinitions follow UnitDefinitions
        root.insert(position + 1, _type_definitions(enumerations.values(), index))

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [v for v in variables if v.causality == "output"]

    def unknown(parent, var):
        attrs = {"index": str(index[var.name])}
        if var.depends is not None:
            deps = [index[name] for name in var.depends]
            attrs["dependencies"] = " ".join(str(d) for d in sorted(deps))
            attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
        ET.SubElement(parent, "Unknown", attrs)

    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for var in sorted(outputs, key=lambda v: index[v.name]):
            unknown(node, var)
        node = ET.SubElement(structure, "InitialUnknowns")
        for var in sorted(outputs, key=lambda v: index[v.name]):
            unknown(node, var)
    return xml_bytes(root)


def _enumeration_element(sv, var) -> None:
    """pythonfmu registered the enumeration ``var`` as an Integer (FMI 2.0 accesses an
    enumeration with fmi2Get/SetInteger): turn its ``<Integer start=.../>`` into
    ``<Enumeration declaredType=... start=... min=... max=.../>`` (FMI 2.0.4, 2.2.7).
    min and max are those of the item values, so that an importer that checks only the
    declared range (the native twin's fmi2SetInteger does) refuses what lies outside."""
    typed = sv.find("Integer")
    if typed is None:
        raise RuntimeError(f"{var.name}: an Enumeration must be registered as an Integer")
    start = typed.get("start")
    values = [item.value for item in var.enumeration.items]
    if start is not None and int(start) not in values:
        raise RuntimeError(f"{var.name}: start value {start} is not an item of "
                           f"{var.enumeration.name} ({values})")
    typed.tag = "Enumeration"
    typed.attrib.clear()
    typed.set("declaredType", var.enumeration.name)
    if start is not None:
        typed.set("start", start)
    typed.set("min", str(min(values)))
    typed.set("max", str(max(values)))


def _type_definitions(enumerations, variable_index) -> ET.Element:
    """``<TypeDefinitions>`` with one ``<SimpleType><Enumeration>`` per enumeration (FMI
    2.0.4, 2.2.3); a type name must differ from every variable name."""
    types = ET.Element("TypeDefinitions")
    for enumeration in enumerations:
        if enumeration.name in variable_index:
            raise RuntimeError(f"type name {enumeration.name!r} is the name of a variable")
        simple = ET.SubElement(types, "SimpleType", name=enumeration.name)
        if enumeration.description:
            simple.set("description", enumeration.description)
        element = ET.SubElement(simple, "Enumeration")
        for item in enumeration.items:
            attrs = {"name": item.name, "value": str(item.value)}
            if item.description:
                attrs["description"] = item.description
            ET.SubElement(element, "Item", attrs)
    return types


def build_fmu(spec: FmuSpec, out_dir: Path, force: bool = False,
              data_files: dict = None) -> tuple:
    """Build one FMU into ``out_dir``. Returns ``(path, built)``; ``built`` is False when
    the FMU there is already up to date. ``data_files`` (``{file name: bytes}``) are packed
    into the FMU's ``resources/`` folder and are part of its hash."""
    from pythonfmu import FmuBuilder

    out_dir = Path(out_dir)
    target = out_dir / spec.file_name
    data_files = dict(data_files or {})
    digest = source_hash(spec, data_files)
    if not force and target.exists() and built_hash(target) == digest:
        return target, False
    out_dir.mkdir(parents=True, exist_ok=True)
    pkg = _package_dir(spec)
    slave_module = importlib.import_module(f"{spec.package}.{spec.script}")
    variables = getattr(slave_module, spec.class_name).VARIABLES
    with temporary_directory("build") as tmp:
        stage = Path(tmp)
        staged_pkg = stage / spec.package
        # native/: the C twin's model (cosim.build.native), not part of the Python FMU
        shutil.copytree(pkg, staged_pkg,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "native"))
        script = stage / f"{spec.script}.py"
        shutil.move(staged_pkg / f"{spec.script}.py", script)
        shutil.copy2(slave.__file__, staged_pkg / "_fmi.py")  # vendored copy
        requirements = stage / "requirements.txt"
        requirements.write_text(
            f"# run-time requirements of {spec.class_name}\n"
            + ("".join(f"{line}\n" for line in spec.requirements)
               or "# none beyond the Python standard library\n"))
        extra = []
        for name, data in sorted(data_files.items()):
            if Path(name).name != name or name in (spec.package, f"{spec.script}.py",
                                                   "requirements.txt"):
                raise ValueError(f"data file name {name!r} must be a plain file name that is "
                                 "not a file of the build")
            (stage / name).write_bytes(data)
            extra.append(stage / name)
        raw = stage / "raw"
        raw.mkdir()
        built = FmuBuilder.build_FMU(
            script, dest=raw, project_files=[staged_pkg, requirements, *extra],
            canGetAndSetFMUstate=True, canSerializeFMUstate=True,
        )
        sys.modules.pop(spec.script, None)  # the builder imported the staged script
        guid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"mr-suspension-cosim/{spec.class_name}/{digest}"))
        info = {"source_hash": digest, "project_version": project_version(),
                "fmu": spec.class_name}
        tmp_target = stage / spec.file_name
        with zipfile.ZipFile(built) as src, zipfile.ZipFile(tmp_target, "w",
                                                           zipfile.ZIP_DEFLATED) as dst:
            packed = {f"resources/{name}" for name in data_files}
            for item in src.infolist():
                data = src.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = complete_model_description(data, variables, guid, info["project_version"])
                if item.filename in packed:  # pythonfmu stores files uncompressed
                    item.compress_type = zipfile.ZIP_DEFLATED
                dst.writestr(item, data)
            dst.writestr(BUILD_INFO, json.dumps(info, indent=2))
        shutil.move(str(tmp_target), target)
    return target, True


def build_all(out_dir: Path, force: bool = False, log=print) -> list:
    """Build every FMU of the project into ``out_dir``, saying what was built."""
    results = []
    for spec in FMUS:
        path, built = build_fmu(spec, out_dir, force)
        log(f"{'built     ' if built else 'up to date'} {path}")
        results.append((path, built))
    return results


def default_road():
    """The road of `DEFAULT_ROAD`: ISO 8608 class D, 40 km/h, seed 1, 20 s at 1 ms, rear
    wheels on the front tracks delayed by wheelbase / speed (a ``cosim.car.road.RoadProfile``)."""
    from cosim.car.road import generate_road
    return generate_road(**DEFAULT_ROAD)


def road_table_bytes(road) -> bytes:
    """``road`` (a ``cosim.car.road.RoadProfile``) as the ``road.csv`` RoadPlayback reads:
    ``RoadProfile.to_csv``'s format with the provenance in ``#`` comment lines (the FMU's
    description quotes them), values written with ``repr`` (round-trip exact)."""
    with temporary_directory("road") as tmp:
        return road.to_csv(Path(tmp) / ROAD_TABLE, comments=True).read_bytes()


def build_road_fmu(out_dir: Path, road=None, force: bool = False) -> tuple:
    """Build ``RoadPlayback.fmu`` into ``out_dir`` playing ``road`` back.

    Parameters
    ----------
    out_dir : Path
    road : cosim.car.road.RoadProfile, optional
        The profile (default `default_road`). The FMU outputs it at every communication
        point, so it must cover the runs it is used for (20 s for the default).
    force : bool
        Rebuild even if the FMU there was built from the same sources and profile.

    Returns
    -------
    (Path, bool)
        The FMU and whether it was built, as `build_fmu`.
    """
    road = default_road() if road is None else road
    return build_fmu(ROAD_FMU, out_dir, force, data_files={ROAD_TABLE: road_table_bytes(road)})


def build_road_system(out_dir: Path, road=None, force: bool = False, log=print) -> list:
    """Build ``RoadPlayback.fmu`` with ``road`` (default `default_road`) and write the
    self-contained ``FullVehicleRoad.ssp`` next to the system's FMUs in ``out_dir`` (which
    `build_all` must have built); says what it built, like `build_all`.

    Returns ``[(path, built), (path, written)]``.
    """
    from cosim.car.system import build_road_system_ssp
    path, built = build_road_fmu(out_dir, road, force)
    log(f"{'built     ' if built else 'up to date'} {path}")
    ssp, written = build_road_system_ssp(out_dir)
    log(f"{'built     ' if written else 'up to date'} {ssp}")
    return [(path, built), (ssp, written)]


__all__ = ["FMUS", "FmuSpec", "build_fmu", "build_all", "complete_model_description",
           "source_hash", "ROAD_FMU", "ROAD_TABLE", "DEFAULT_ROAD",
           "default_road", "road_table_bytes", "build_road_fmu", "build_road_system"]
