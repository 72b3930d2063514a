"""Build the native (C) twins of the project's FMUs: ``fmus/native/*.fmu``.

Each Python FMU (``cosim.build.python_fmus``) has a twin in plain C99 with the same interface and no
runtime dependency beyond libc and libm, for hosts that are not Python (Modelica and
Simulink tools, C++ masters, the FMU Compliance Checker). A twin is made of

- the shared FMI 2.0 glue, ``cosim/build/fmi_glue/fmi2_glue.c`` (every ``fmi2*`` function, the
  calling-sequence state machine, FMU states, logging), written once for the four FMUs;
- the model, ``src/<package>/native/<script>.c``: the physics, with no FMI symbol
  (``cosim/build/fmi_glue/mr_model.h`` is the interface between the two);
- ``mr_variables.h``, generated here from the Python twin's completed model description,
  which `cosim.build.python_fmus` wrote from the FMU's one variable table (``VARIABLES``): value
  references, types, causalities, start values, declared min/max, and the physics' own
  parameter bounds with the messages the Python twin gives.

The twin's ``modelDescription.xml`` is the Python twin's with what differs between the two
and nothing else changed: the GUID, the generation tool, ``needsExecutionTool="false"``,
memory management, ``<SourceFiles>`` and the log categories. ``sources/`` in the archive
holds every file needed to compile the FMU elsewhere (see `SOURCE_FILES`).

Where a mingw-w64 cross compiler is found (``x86_64-w64-mingw32-gcc`` on the PATH, or the
one ``$CC_WIN64`` names), each twin also carries ``binaries/win64/<modelIdentifier>.dll``,
built from the same ``sources/`` (`WIN64_FLAGS`): it imports Windows system DLLs only
(KERNEL32.dll, msvcrt.dll; libgcc is linked statically) and exports exactly the fmi2
functions (the headers' ``__declspec(dllexport)``: ld then exports nothing else).

Without a C compiler nothing is built and `build_native_all` says so; without the cross
compiler it says so once and builds linux64 alone.
"""
from __future__ import annotations

import hashlib
import importlib
import json
import os
import platform
import re
import shutil
import subprocess
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional
from xml.etree import ElementTree as ET

from cosim.build import fmi_glue
from cosim.errors import CompileError
from cosim.engine.lifecycle import temporary_directory
from cosim.build import common
from cosim.build.common import BUILD_INFO, built_hash, project_version, xml_bytes
from cosim.build.python_fmus import FMUS, ROAD_FMU, ROAD_TABLE, FmuSpec

#: The subfolder of the FMU folder that holds the native twins.
NATIVE_DIR = "native"
#: Compiler flags of the shipped binaries; -ffp-contract=off: no fused multiply-add, so the
#: C arithmetic rounds as the Python twin's does.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off",
          "-Wall", "-Wextra", "-pedantic", "-Werror")
#: The win64 cross compiler looked for on the PATH (Debian's gcc-mingw-w64-x86-64), unless
#: ``$CC_WIN64`` names one.
WIN64_COMPILER = "x86_64-w64-mingw32-gcc"
#: Flags of the win64 DLL: `CFLAGS` without what means nothing for a PE DLL (position
#: independence, ELF visibility), libgcc linked statically (no libgcc_s DLL to ship), and
#: no symbol table (-s: a quarter of the size) and reproducible bytes (no time stamp, no
#: image base hashed from the output path).
WIN64_FLAGS = tuple(f for f in CFLAGS if f not in ("-fPIC", "-fvisibility=hidden")) + (
    "-static-libgcc", "-s", "-Wl,--no-insert-timestamp", "-Wl,--disable-auto-image-base")
#: The shared glue's files, copied into every FMU's sources/.
GLUE_FILES = ("fmi2_glue.c", "mr_model.h", "fmi2Functions.h", "fmi2FunctionTypes.h",
              "fmi2TypesPlatform.h")
#: The generated header.
VARIABLES_HEADER = "mr_variables.h"
#: Log categories of the native twins (FMI 2.0.4, section 2.2.4, the standard's
#: recommended names, plus logCalls, a trace of every FMI call).
LOG_CATEGORIES = (
    ("logStatusWarning", "Log messages with fmi2Warning status."),
    ("logStatusDiscard", "Log messages with fmi2Discard status."),
    ("logStatusError", "Log messages with fmi2Error status."),
    ("logStatusFatal", "Log messages with fmi2Fatal status."),
    ("logCalls", "Trace every FMI function call (off unless loggingOn or the category is "
                 "switched on)."),
    ("logAll", "All of the above."),
)


def _vehicle_bounds():
    from vehicle_fmu import physics
    return dict(physics.VehicleParams._BOUNDS)


def _damper_bounds():
    from damper_fmu import physics
    return dict(physics.DamperParams._BOUNDS)


@dataclass(frozen=True)
class NativeSpec:
    """The native twin of one Python FMU."""

    python: FmuSpec  # the twin; its class name is this FMU's modelIdentifier too
    model_source: str  # the model's C file, relative to the package folder
    bounds: Optional[Callable[[], dict]] = None  # physics bounds {name: (lo, strict, hi, unit)}

    @property
    def model_identifier(self) -> str:
        return self.python.class_name

    @property
    def file_name(self) -> str:
        return self.python.file_name

    def model_path(self) -> Path:
        pkg = Path(importlib.import_module(self.python.package).__file__).parent
        return pkg / self.model_source


NATIVE_FMUS = (
    NativeSpec(FMUS[0], "native/vehicle_plant.c", _vehicle_bounds),
    NativeSpec(FMUS[1], "native/mr_damper.c", _damper_bounds),
    NativeSpec(FMUS[2], "native/suspension_controller.c"),
)
NATIVE_ROAD = NativeSpec(ROAD_FMU, "native/road_playback.c")


# ----------------------------------------------------------------------------- the header

def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(value: float) -> str:
    if value != value or value in (float("inf"), float("-inf")):
        raise ValueError(f"a start value or bound must be finite but was {value!r}")
    return repr(float(value))


def variables_header(model_description: bytes, guid: str, bounds: Optional[dict] = None) -> str:
    """``mr_variables.h`` for a model description (the Python twin's completed XML).

    Every ScalarVariable becomes a ``VR_<name>`` constant and an entry of
    ``mr_variables[]`` (compiled into the glue only, under ``MR_VARIABLE_TABLE``).
    """
    root = ET.fromstring(model_description)
    identifier = root.find("CoSimulation").get("modelIdentifier")
    bounds = bounds or {}
    rows, defines = [], []
    for k, sv in enumerate(root.find("ModelVariables").findall("ScalarVariable")):
        name = sv.get("name")
        vr = int(sv.get("valueReference"))
        if vr != k:
            raise ValueError(f"{identifier}: value references must be 0, 1, 2, ... in order "
                             f"for the native twin, but {name} has {vr} at position {k}")
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
            raise ValueError(f"{identifier}: variable name {name!r} is not a C identifier")
        typed = next(iter(sv))
        # an Enumeration is accessed with fmi2Get/SetInteger (FMI 2.0.4, 2.2.7) and stored
        # as its item's value; the declared min and max (the item values' range) are checked
        type_ = "Integer" if typed.tag == "Enumeration" else typed.tag
        start_text = typed.get("start")
        if type_ == "Boolean":
            start = 1.0 if start_text == "true" else 0.0
        else:
            start = float(start_text) if start_text is not None else 0.0
        has_min, has_max = typed.get("min") is not None, typed.get("max") is not None
        lo_, strict, hi, unit = bounds.get(name, (0.0, False, 0.0, ""))
        rows.append("    {%s, MR_%s, MR_%s, %s, %d, %s, %d, %s, %d, %s, %d, %s, %s}," % (
            _c_string(name), type_.upper(), sv.get("causality").upper(), _c_double(start),
            has_min, _c_double(float(typed.get("min", 0.0))),
            has_max, _c_double(float(typed.get("max", 0.0))),
            int(name in bounds), _c_double(lo_), int(bool(strict)), _c_double(hi),
            _c_string(unit)))
        defines.append(f"#define VR_{name} {vr}")
    n = len(rows)
    return "\n".join([
        f"/* mr_variables.h: the variables of {identifier}, generated by "
        "cosim/build/native.py from",
        "   the FMU's variable table (its modelDescription.xml). Do not edit. */",
        "#ifndef MR_VARIABLES_H",
        "#define MR_VARIABLES_H",
        "",
        '#include "mr_model.h"',
        "",
        f"#define MR_MODEL_IDENTIFIER {identifier}",
        f"#define MR_MODEL_NAME {_c_string(identifier)}",
        f"#define MR_GUID {_c_string(guid)}",
        f"#define MR_N_VARIABLES {n}",
        "",
        *defines,
        "",
        "#ifdef MR_VARIABLE_TABLE",
        "/* name, type, causality, start, has_min, min, has_max, max,",
        "   checked, lo, lo_strict, hi, unit */",
        "static const mr_variable mr_variables[MR_N_VARIABLES] = {",
        *rows,
        "};",
        "#endif",
        "",
        "#endif",
        "",
    ])


# ----------------------------------------------------------------------------- the XML

def _native_generation_tool() -> str:
    return f"mr-suspension-cosim {project_version()} (native C twin)"


def native_model_description(python_xml: bytes, guid: str, source_files) -> bytes:
    """The twin's ``modelDescription.xml`` from the Python twin's: the same variables,
    units, default experiment and model structure; the attributes that describe how the
    FMU is built and loaded are the twin's own."""
    root = ET.fromstring(python_xml)
    root.set("guid", guid)
    root.set("generationTool", _native_generation_tool())
    root.attrib.pop("generationDateAndTime", None)  # equal sources give equal bytes
    cs = root.find("CoSimulation")
    identifier = cs.get("modelIdentifier")
    cs.attrib.clear()
    cs.attrib.update({
        "modelIdentifier": identifier,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    for child in list(cs):
        cs.remove(child)
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files:
        if name.endswith(".c"):
            ET.SubElement(files, "File", name=name)
    categories = root.find("LogCategories")
    if categories is None:
        categories = ET.Element("LogCategories")
        root.insert(list(root).index(root.find("ModelVariables")), categories)
    for child in list(categories):
        categories.remove(child)
    for name, description in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=name, description=description)
    return xml_bytes(root)


# ----------------------------------------------------------------------------- compiling

def find_compiler() -> Optional[str]:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH; None if none."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc) or (cc if Path(cc).is_file() else None)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def find_win64_compiler() -> Optional[str]:
    """The mingw-w64 cross compiler: ``$CC_WIN64``, else `WIN64_COMPILER` on the PATH; None
    if there is none (or this machine builds win64 binaries natively)."""
    if platform_folder()[0] == "win64":
        return None
    cc = os.environ.get("CC_WIN64")
    if cc:
        return shutil.which(cc) or (cc if Path(cc).is_file() else None)
    return shutil.which(WIN64_COMPILER)


def platform_folder() -> tuple:
    """``(binaries/<platform> folder, shared-library suffix)`` of this machine (FMI 2.0.4,
    2.1.1: linux64, darwin64, win64)."""
    system = platform.system()
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    if system == "Linux":
        return f"linux{bits}", ".so"
    if system == "Darwin":
        return f"darwin{bits}", ".dylib"
    if system == "Windows":
        return f"win{bits}", ".dll"
    raise RuntimeError(f"native FMUs are not built on {system}")


def compile_shared_library(compiler: str, source_dir: Path, output: Path,
                           flags=CFLAGS, extra=()) -> None:
    """Compile every ``.c`` file of ``source_dir`` into the shared library ``output``."""
    sources = sorted(str(p) for p in Path(source_dir).glob("*.c"))
    command = [compiler, *flags, *extra, "-shared", "-I", str(source_dir), *sources,
               "-o", str(output), "-lm"]
    proc = subprocess.run(command, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CompileError(f"{' '.join(command)}\n{proc.stdout}{proc.stderr}".strip())


# ----------------------------------------------------------------------------- building

def _sources(spec: NativeSpec, header: str) -> dict:
    """``{file name: bytes}`` of the FMU's ``sources/`` folder."""
    files = {name: (Path(fmi_glue.SOURCE_DIR) / name).read_bytes() for name in GLUE_FILES}
    model = spec.model_path()
    files[model.name] = model.read_bytes()
    files[VARIABLES_HEADER] = header.encode()
    return files


def _data_files(spec: NativeSpec, python_fmu: Path) -> dict:
    """The Python twin's data files that the native twin needs too (the road profile)."""
    if spec is not NATIVE_ROAD:
        return {}
    with zipfile.ZipFile(python_fmu) as z:
        return {ROAD_TABLE: z.read(f"resources/{ROAD_TABLE}")}


def native_hash(spec: NativeSpec, python_xml: bytes, data_files: dict, compiler: str,
                win64_compiler: Optional[str] = None) -> str:
    """Hash of everything the twin is built from, the compilers included (a cross compiler
    that appears or goes away makes the twin stale). The Python twin's model description
    enters without its generationDateAndTime (a rebuild of the Python FMU from the same
    sources does not make the twin stale)."""
    h = hashlib.sha256()
    h.update(re.sub(rb'generationDateAndTime="[^"]*"', b"", python_xml))
    for name in GLUE_FILES:
        h.update(name.encode() + b"\0" + (Path(fmi_glue.SOURCE_DIR) / name).read_bytes())
    h.update(spec.model_path().read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(Path(common.__file__).read_bytes())
    h.update(repr((spec.model_source, CFLAGS, compiler, spec.bounds() if spec.bounds else None))
             .encode())
    if win64_compiler is not None:
        h.update(repr(("win64", WIN64_FLAGS, win64_compiler)).encode())
    for name in sorted(data_files):
        h.update(b"\0data\0" + name.encode() + hashlib.sha256(data_files[name]).digest())
    return h.hexdigest()


def build_native_fmu(spec: NativeSpec, python_fmu: Path, out_dir: Path, compiler: str,
                     force: bool = False, win64_compiler: Optional[str] = None) -> tuple:
    """Build the native twin of ``python_fmu`` into ``out_dir``, with a win64 DLL too if
    ``win64_compiler`` is given; ``(path, built)`` as `cosim.build.python_fmus.build_fmu`."""
    python_fmu, out_dir = Path(python_fmu), Path(out_dir)
    target = out_dir / spec.file_name
    with zipfile.ZipFile(python_fmu) as z:
        python_xml = z.read("modelDescription.xml")
    data_files = _data_files(spec, python_fmu)
    digest = native_hash(spec, python_xml, data_files, compiler, win64_compiler)
    if not force and target.exists() and built_hash(target) == digest:
        return target, False
    guid = "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL,
                               f"mr-suspension-cosim/native/{spec.model_identifier}/{digest}")
    header = variables_header(python_xml, guid, spec.bounds() if spec.bounds else None)
    sources = _sources(spec, header)
    folder, suffix = platform_folder()
    out_dir.mkdir(parents=True, exist_ok=True)
    with temporary_directory("native") as tmp:
        stage = Path(tmp)
        src = stage / "sources"
        src.mkdir()
        for name, data in sources.items():
            (src / name).write_bytes(data)
        library = stage / f"{spec.model_identifier}{suffix}"
        compile_shared_library(compiler, src, library,
                               flags=tuple(f for f in CFLAGS if f != "-Werror"))
        binaries = [(f"binaries/{folder}/{library.name}", library.read_bytes())]
        info = {"source_hash": digest, "project_version": project_version(),
                "fmu": spec.model_identifier, "twin": f"../{spec.file_name}",
                "compiler": Path(compiler).name, "cflags": list(CFLAGS)}
        if win64_compiler is not None:
            dll = stage / "win64" / f"{spec.model_identifier}.dll"
            dll.parent.mkdir()
            compile_shared_library(win64_compiler, src, dll,
                                   flags=tuple(f for f in WIN64_FLAGS if f != "-Werror"))
            binaries.append((f"binaries/win64/{dll.name}", dll.read_bytes()))
            info.update(compiler_win64=Path(win64_compiler).name, cflags_win64=list(WIN64_FLAGS))
        entries = [("modelDescription.xml",
                    native_model_description(python_xml, guid, sorted(sources)))]
        entries += binaries
        entries += [(f"sources/{name}", data) for name, data in sorted(sources.items())]
        entries += [(f"resources/{name}", data) for name, data in sorted(data_files.items())]
        entries += [(BUILD_INFO, json.dumps(info, indent=2).encode())]
        tmp_target = stage / spec.file_name
        with zipfile.ZipFile(tmp_target, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in entries:
                item = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                item.compress_type = zipfile.ZIP_DEFLATED
                item.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
                z.writestr(item, data)
        shutil.move(str(tmp_target), target)
    return target, True


def native_dir(fmu_dir: Path) -> Path:
    return Path(fmu_dir) / NATIVE_DIR


def build_native_all(fmu_dir: Path, force: bool = False, log=print) -> list:
    """Build the native twins of the FMUs in ``fmu_dir`` (which `cosim.build.python_fmus` must have
    built, RoadPlayback.fmu included) into ``fmu_dir/native``, and the native systems
    ``FullVehicleNative.ssp`` and ``FullVehicleRoadNative.ssp`` into ``fmu_dir``; says what
    it built. Without a C compiler it says so and builds nothing; without a win64 cross
    compiler (`find_win64_compiler`) it says so once and builds the twins for this
    platform alone."""
    from cosim.car.system import build_native_system_ssps
    compiler = find_compiler()
    if compiler is None:
        log("no C compiler (set CC, or install gcc or clang): the native twins in "
            f"{native_dir(fmu_dir)} are not built; the Python FMUs are")
        return []
    win64 = find_win64_compiler()
    if win64 is None and platform_folder()[0] != "win64":
        named = os.environ.get("CC_WIN64")
        what = (f"CC_WIN64={named} is neither on the PATH nor a file" if named else
                f"no mingw-w64 cross compiler ({WIN64_COMPILER} on the PATH, or set CC_WIN64)")
        log(f"{what}: the native twins carry {platform_folder()[0]} binaries only, no win64 "
            "DLL")
    results = []
    for spec in NATIVE_FMUS + (NATIVE_ROAD,):
        path, built = build_native_fmu(spec, Path(fmu_dir) / spec.file_name,
                                       native_dir(fmu_dir), compiler, force, win64)
        log(f"{'built     ' if built else 'up to date'} {path}")
        results.append((path, built))
    for path, written in build_native_system_ssps(fmu_dir):
        log(f"{'built     ' if written else 'up to date'} {path}")
        results.append((path, written))
    return results


__all__ = ["NATIVE_DIR", "NATIVE_FMUS", "NATIVE_ROAD", "NativeSpec", "CFLAGS", "GLUE_FILES",
           "WIN64_COMPILER", "WIN64_FLAGS", "find_win64_compiler",
           "variables_header", "native_model_description", "find_compiler",
           "platform_folder", "compile_shared_library", "build_native_fmu",
           "build_native_all", "native_dir"]
