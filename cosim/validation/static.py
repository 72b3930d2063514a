"""An FMU's checks that need no binary, in the order of the report: the archive, the schema,
the co-simulation interface, the rules of `cosim.validation.rules` and
`cosim.validation.structure`, the implementation and platforms (a container FMU's
components too), the capabilities, a binary for this machine. One reason to change: which
static checks an FMU gets, in which order, and when the rest is skipped.
"""
from __future__ import annotations

import time
import zipfile
from pathlib import Path
from typing import Dict, List, Tuple

from cosim.validation.catalogue import STATIC_CHECKS
from cosim.validation.model import Model, parse_model
from cosim.validation.records import Checks, listing
from cosim.validation.rules import (check_causality, check_display_units, check_experiment,
                                  check_missing_units, check_model_identifier, check_names,
                                  check_ranges, check_starts, check_types, check_units,
                                  check_value_references)
from cosim.validation.schemas import fmi2_schema
from cosim.validation.structure import (check_derivatives, check_initial_unknowns,
                                      check_initial_unknowns_complete, check_model_structure,
                                      check_parameter_dependencies)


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


_CAPABILITIES = ("needsExecutionTool", "canHandleVariableCommunicationStepSize",
                 "canInterpolateInputs", "maxOutputDerivativeOrder", "canRunAsynchronuously",
                 "canBeInstantiatedOnlyOncePerProcess", "canNotUseMemoryManagementFunctions",
                 "canGetAndSetFMUstate", "canSerializeFMUstate", "providesDirectionalDerivative")


def _capabilities_text(m: Model) -> str:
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
    from cosim.engine.archive import binary_platforms
    return binary_platforms(names, mid)


def _check_container_platforms(names: List[str], binaries: Dict[str, str],
                               components) -> Tuple[List[str], str]:
    """Every platform of a container FMU's binaries/ in every FMU it holds."""
    from cosim.engine.archive import missing_platforms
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


def static_checks(path: Path, out: Checks):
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
        out.add("archive", "fail", listing(problems + [refused]), time.perf_counter() - t)
        out.skip(STATIC_CHECKS[1:], "the archive is refused")
        return None, "the archive is refused"
    if problems:
        out.add("archive", "fail", listing(problems), time.perf_counter() - t)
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
        schema = fmi2_schema()
        if schema.validate(root):
            out.add("schema", "pass", "valid against the FMI 2.0.4 schema "
                    "(fmi2ModelDescription.xsd)", time.perf_counter() - t)
        else:
            errs = [f"line {e.line}: {e.message}" for e in schema.error_log]
            out.add("schema", "fail", listing(errs), time.perf_counter() - t)
    else:
        out.add("schema", "skip", f"not run: fmiVersion {root.get('fmiVersion')!r}, not 2.0")

    model = parse_model(root)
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

    for name, fn in (("model identifier", check_model_identifier),
                     ("variable names", check_names),
                     ("causality and variability", check_causality),
                     ("start values", check_starts),
                     ("value references", check_value_references),
                     ("types", check_types), ("units", check_units),
                     ("display units", check_display_units),
                     ("missing units", check_missing_units), ("ranges", check_ranges),
                     ("derivatives", check_derivatives),
                     ("model structure", check_model_structure),
                     ("dependencies on parameters", check_parameter_dependencies),
                     ("initial unknowns", check_initial_unknowns),
                     ("initial unknowns complete", check_initial_unknowns_complete),
                     ("default experiment", check_experiment)):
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
    from cosim.engine.archive import container_components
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
