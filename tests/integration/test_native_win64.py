"""The native twins on Windows and as source-code FMUs linked together.

* win64: where a mingw-w64 cross compiler is found, ``mr-cosim build`` puts
  ``binaries/win64/<id>.dll`` in each twin; each imports Windows system DLLs only and
  exports exactly the FMI 2.0 co-simulation functions (the list below is the standard's,
  sections 2.1 and 4.2). The C host of native_fixtures/host.c, cross-compiled, runs the
  native car from those DLLs under Wine, 20 s at 1 ms, and the same host compiled for Linux
  runs it from the linux64 binaries: the recordings are equal bit for bit, or, where the C
  libraries' math functions differ (native_fixtures/libm_probe.c, compiled for both, says
  which), within 1e-12 of each signal's RMS.
* The host's run on Linux is our master's Jacobi run (cosim.car.experiment.run) bit for bit.
* Source-code FMUs (FMI 2.0.4, 2.3): the four twins' ``sources/``, each compiled with
  ``-DFMI2_FUNCTION_PREFIX=<id>_``, link into one program with the same host (static
  binding) and give the shared libraries' run bit for bit; their objects define no
  external symbol without the prefix.

Without the cross compiler, Wine, or binutils' objdump and nm, the tests that need them
skip and name what is missing.
"""
import os
import shutil
import subprocess
import urllib.parse
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from cosim.build.native import (CFLAGS, WIN64_COMPILER, build_native_all, find_compiler,
                                find_win64_compiler)
from cosim.car.system import NATIVE_ROAD_SYSTEM_NAME

pytestmark = [pytest.mark.fmu, pytest.mark.native]

FIXTURES = Path(__file__).parent / "native_fixtures"
NAMES = ("VehiclePlant", "MRDamper", "SuspensionController", "RoadPlayback")
H = 0.001  # [s]
T = 20.0  # [s] the road of the self-contained system
N = round(T / H)
SCENARIO = "combined"
#: The controller's observer estimates: integrals of the measured accelerations, in which a
#: rounding difference of the inputs accumulates over the run (between the win64 and the
#: linux64 run it grows from 1.6e-13 at 1 s to 1.8e-12 at 20 s in defl_rate_used_FR); the
#: win64 run is held to 1e-10 of their RMS, every other signal to 1e-12.
OBSERVER_ESTIMATES = frozenset(f"controller.{name}" for name in (
    "theta_used", "phi_used", "defl_rate_used_FL", "defl_rate_used_FR", "defl_rate_used_RL",
    "defl_rate_used_RR"))

#: The functions of an FMI 2.0 co-simulation FMU (FMI 2.0.4: the common functions of
#: section 2.1 and the co-simulation functions of section 4.2.3 and 4.2.4).
FMI2_COSIMULATION_FUNCTIONS = frozenset(
    "fmi2" + name for name in (
        "GetTypesPlatform GetVersion SetDebugLogging Instantiate FreeInstance "
        "SetupExperiment EnterInitializationMode ExitInitializationMode Terminate Reset "
        "GetReal GetInteger GetBoolean GetString SetReal SetInteger SetBoolean SetString "
        "GetFMUstate SetFMUstate FreeFMUstate SerializedFMUstateSize SerializeFMUstate "
        "DeSerializeFMUstate GetDirectionalDerivative "
        "SetRealInputDerivatives GetRealOutputDerivatives DoStep CancelStep GetStatus "
        "GetRealStatus GetIntegerStatus GetBooleanStatus GetStringStatus").split())
#: What a win64 DLL of ours may import: Windows' own DLLs.
WINDOWS_SYSTEM_DLLS = {"kernel32.dll", "msvcrt.dll"}

MINGW = find_win64_compiler()
needs_mingw = pytest.mark.skipif(
    MINGW is None, reason=f"no mingw-w64 cross compiler ({WIN64_COMPILER} on the PATH or "
    "CC_WIN64; Debian: apt-get install gcc-mingw-w64-x86-64): no win64 DLLs are built")
needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def _tool(name):
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} is not installed")
    return path


def _objdump():
    return _tool("x86_64-w64-mingw32-objdump")


def _pe(dll: Path):
    """``(imported DLL names, exported names)`` of a PE file, as objdump -p lists them."""
    text = subprocess.run([_objdump(), "-p", str(dll)], capture_output=True, text=True,
                          check=True).stdout
    imports = [line.split(":", 1)[1].strip() for line in text.splitlines()
               if line.strip().startswith("DLL Name:")]
    exports, in_table = [], False
    for line in text.splitlines():
        if line.startswith("[Ordinal/Name Pointer] Table"):
            in_table = True
        elif in_table and line.strip().startswith("["):
            exports.append(line.split("]", 1)[1].strip())
        elif in_table:
            break
    return imports, exports


def _unpack(fmu: Path, into: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(into)
    return into


# ----------------------------------------------------------------------------- the DLLs

@needs_mingw
@pytest.mark.parametrize("name", NAMES)
def test_each_twin_has_a_win64_dll_that_imports_windows_only_and_exports_fmi2_only(
        native_fmus, name, tmp_path):
    unpacked = _unpack(native_fmus / "native" / f"{name}.fmu", tmp_path / name)
    dll = unpacked / "binaries" / "win64" / f"{name}.dll"
    assert dll.is_file() and (unpacked / "binaries" / "linux64" / f"{name}.so").is_file()
    imports, exports = _pe(dll)
    print(f"\n{name}.dll imports {imports}, exports {len(exports)} names")
    assert imports and {i.lower() for i in imports} <= WINDOWS_SYSTEM_DLLS, imports
    assert sorted(exports) == sorted(FMI2_COSIMULATION_FUNCTIONS)


@needs_mingw
@needs_cc
@pytest.mark.slow
def test_the_build_rebuilds_when_the_cross_compiler_comes_or_goes_and_says_so_once(
        native_fmus, tmp_path, monkeypatch):
    fmus = tmp_path / "fmus"
    shutil.copytree(native_fmus, fmus, ignore=shutil.ignore_patterns("native"))
    said = []
    monkeypatch.setenv("CC_WIN64", str(tmp_path / "no-such-compiler"))
    results = build_native_all(fmus, log=said.append)
    twins = [(p, built) for p, built in results if p.suffix == ".fmu"]
    assert len(twins) == 4 and all(built for _, built in twins)
    missing = [s for s in said if "CC_WIN64" in s]
    assert len(missing) == 1 and "no-such-compiler" in missing[0] and "linux64" in missing[0]
    for path, _ in twins:
        assert not [n for n in zipfile.ZipFile(path).namelist() if "win64" in n]
    monkeypatch.delenv("CC_WIN64")
    said.clear()
    again = build_native_all(fmus, log=said.append)
    assert [built for p, built in again if p.suffix == ".fmu"] == [True] * 4  # now with DLLs
    assert not [s for s in said if "cross compiler" in s]
    for path, _ in twins:
        assert f"binaries/win64/{path.stem}.dll" in zipfile.ZipFile(path).namelist()
    assert [built for p, built in build_native_all(fmus, log=said.append)
            if p.suffix == ".fmu"] == [False] * 4


@needs_mingw
def test_the_native_container_carries_each_components_win64_dll(native_fmus, tmp_path):
    """mr-cosim export-system --native: the container's own library is fmpy's (it ships a
    win64 one); each component inside is a native twin with its DLL."""
    from cosim.build.export import export_system
    from cosim.car.system import NATIVE_SYSTEM_NAME
    out = export_system(tmp_path / "Car.fmu", system=native_fmus / f"{NATIVE_SYSTEM_NAME}.ssp",
                        native=True)
    names = zipfile.ZipFile(out).namelist()
    assert "binaries/win64/container_fmu.dll" in names
    for name in ("VehiclePlant", "MRDamper", "SuspensionController"):
        assert f"resources/{name}/binaries/win64/{name}.dll" in names


# ----------------------------------------------------------------------------- the host

def _compile(compiler, sources, out, *flags):
    from cosim.build import fmi_glue
    libraries = [f for f in flags if f.startswith("-l")]
    command = [compiler, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2",
               "-ffp-contract=off", "-I", str(fmi_glue.SOURCE_DIR),
               *[f for f in flags if f not in libraries], *map(str, sources), "-o", str(out),
               *libraries]
    proc = subprocess.run(command, capture_output=True, text=True)
    assert proc.returncode == 0, f"{' '.join(command)}\n{proc.stderr}"
    return out


def _bits(x: float) -> str:
    return np.float64(x).view(np.uint64).item().to_bytes(8, "big").hex()


def _wine_path(path: Path) -> str:
    """A file of this machine as a Windows program under Wine sees it (drive Z: is /)."""
    return "Z:" + str(path).replace("/", "\\")


class Car:
    """The native self-contained car (FullVehicleRoadNative.ssp) as host.c's plan: its
    components, the combined scenario's parameters, the connections, every Real output
    recorded."""

    def __init__(self, native_fmus: Path, work: Path):
        from cosim.engine.ssp import open_system, parameter_set
        self.work = work
        self.unpacked, self.fmus, self.instances = {}, [], []
        with open_system(native_fmus / f"{NATIVE_ROAD_SYSTEM_NAME}.ssp") as sysd:
            assert not sysd.inputs  # self-contained: the road is a component
            values = parameter_set(sysd, SCENARIO)
            for comp in sysd.components:
                stem = comp.fmu.stem
                if stem not in self.unpacked:
                    self.unpacked[stem] = _unpack(native_fmus / "native" / comp.fmu.name,
                                                  work / "fmus" / stem)
                    md = read_model_description(str(self.unpacked[stem] /
                                                    "modelDescription.xml"))
                    self.fmus.append((stem, md))
                self.instances.append((comp.name, [s for s, _ in self.fmus].index(stem)))
            self.connections = [c for c in sysd.connections if c.start_element is not None]
            self.values = values
        self.index = {name: k for k, (name, _) in enumerate(self.instances)}
        self.variables = {name: {v.name: v for v in self.fmus[f][1].modelVariables}
                          for name, f in self.instances}
        self.records = [(name, v.name) for name, _ in self.instances
                        for v in self.fmus[self.index_fmu(name)][1].modelVariables
                        if v.causality == "output" and v.type == "Real"]

    def index_fmu(self, instance):
        return dict(self.instances)[instance]

    def plan(self, platform: str) -> Path:
        """The plan for ``platform``: linux64 and static read the linux64 paths, win64 the
        DLLs as Wine sees them."""
        lines = []
        for stem, md in self.fmus:
            root = self.unpacked[stem]
            if platform == "win64":
                binary = _wine_path(root / "binaries" / "win64" / f"{stem}.dll")
                uri = "file:///Z:" + urllib.parse.quote(str(root / "resources"))
            else:
                binary = str(root / "binaries" / "linux64" / f"{stem}.so")
                uri = (root / "resources").as_uri()
            lines.append(f"fmu\t{md.coSimulation.modelIdentifier}\t{binary}\t{uri}\t{md.guid}")
        for name, f in self.instances:
            lines.append(f"instance\t{f}\t{name}")
        for (comp, var), value in self.values.items():
            v = self.variables[comp][var]
            if v.type == "Real":
                text, code = _bits(float(value)), "R"
            elif v.type == "Boolean":
                text, code = str(int(value in (True, "true", 1))), "B"
            else:
                text, code = str(int(value)), "I"
            lines.append(f"start\t{self.index[comp]}\t{code}\t{v.valueReference}\t{text}")
        for c in self.connections:
            src = self.variables[c.start_element][c.start_connector]
            dst = self.variables[c.end_element][c.end_connector]
            assert src.type == dst.type == "Real", c
            lines.append(f"connect\t{self.index[c.start_element]}\t{src.valueReference}\t"
                         f"{self.index[c.end_element]}\t{dst.valueReference}")
        for comp, var in self.records:
            lines.append(f"record\t{self.index[comp]}\t{self.variables[comp][var].valueReference}")
        lines.append(f"run\t{N}\t{_bits(H)}")
        path = self.work / f"plan_{platform}.txt"
        path.write_text("\n".join(lines) + "\n")
        return path

    def result(self, out: Path) -> dict:
        rows = np.fromfile(out, dtype="<f8").reshape(N, len(self.records))
        return {f"{c}.{v}": rows[:, j] for j, (c, v) in enumerate(self.records)}


@pytest.fixture(scope="module")
def car(native_fmus, tmp_path_factory):
    return Car(native_fmus, tmp_path_factory.mktemp("car"))


@pytest.fixture(scope="module")
def linux_run(car):
    """The car from the linux64 shared libraries, host.c compiled for this machine."""
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    host = _compile(cc, [FIXTURES / "host.c"], car.work / "host", "-ldl")
    out = car.work / "linux64.f64"
    proc = subprocess.run([str(host), "--plan", str(car.plan("linux64")), str(out)],
                          capture_output=True, text=True, timeout=300,
                          env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    return car.result(out)


@needs_cc
def test_the_hosts_run_is_our_masters_jacobi_run(native_fmus, linux_run):
    """The host's plan mode, against a second implementation of the same exchange: our
    master (cosim.car.experiment.run, Jacobi) on the same SSP, bit for bit in every recorded signal."""
    from cosim.car.experiment import run
    result = run(native_fmus / f"{NATIVE_ROAD_SYSTEM_NAME}.ssp", scenario=SCENARIO, road=None,
                 duration=T, step=H, algorithm="jacobi", record=list(linux_run))
    assert result.status == "ok"
    ours = result.data()
    assert [n for n in linux_run
            if not np.array_equal(np.asarray(ours[n][1:N + 1]), linux_run[n])] == []


@pytest.fixture(scope="session")
def wine(tmp_path_factory):
    """``run(exe, *args)`` under Wine in a prefix of this session's own (a new prefix takes
    about 20 s), removed afterwards with its wineserver."""
    wine_exe = shutil.which("wine")
    if wine_exe is None:
        pytest.skip("wine is not installed (Debian: apt-get install wine)")
    prefix = tmp_path_factory.mktemp("wineprefix")
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(prefix),
           "WINEPREFIX": str(prefix), "WINEDEBUG": "-all",
           "WINEDLLOVERRIDES": "mscoree,mshtml="}  # no Mono or Gecko installer

    def run(exe: Path, *args: str):
        return subprocess.run([wine_exe, str(exe), *args], capture_output=True, text=True,
                              timeout=600, env=env, cwd=prefix)
    yield run
    server = shutil.which("wineserver")
    if server is not None:
        subprocess.run([server, "-k"], env=env, capture_output=True, timeout=60)
    shutil.rmtree(prefix, ignore_errors=True)


@pytest.fixture(scope="module")
def libm_differences(car, wine):
    """``{function: (arguments whose result differs, largest difference in ulp)}``:
    native_fixtures/libm_probe.c for linux64 and for win64, on the same arguments."""
    cc = find_compiler()
    linux = _compile(cc, [FIXTURES / "libm_probe.c"], car.work / "libm_probe", "-lm")
    win = _compile(MINGW, [FIXTURES / "libm_probe.c"], car.work / "libm_probe.exe",
                   "-static-libgcc")
    runs = {}
    for label, command in (("linux64", lambda out: subprocess.run(
            [str(linux), str(out)], capture_output=True, text=True)),
            ("win64", lambda out: wine(win, _wine_path(out)))):
        out = car.work / f"libm_{label}.f64"
        proc = command(out)
        assert proc.returncode == 0, proc.stderr[-2000:]
        names = proc.stdout.split()
        runs[label] = dict(zip(names, np.fromfile(out, dtype="<f8").reshape(len(names), -1)))
    assert list(runs["linux64"]) == list(runs["win64"]) and len(runs["linux64"]) >= 9
    differences = {}
    for name, a in runs["linux64"].items():
        ulps = np.abs(a.view(np.int64) - runs["win64"][name].view(np.int64))
        if ulps.any():
            differences[name] = (int(np.count_nonzero(ulps)), int(ulps.max()))
    print("\nlibm, win64 (mingw-w64) against linux64 (glibc), "
          f"{len(runs['linux64']['exp'])} arguments each: "
          + (", ".join(f"{f} differs in {n} (by at most {u} ulp)"
                       for f, (n, u) in differences.items()) or "no difference"))
    return differences


@needs_mingw
@pytest.mark.subprocess
def test_the_win64_dlls_run_the_car_under_wine_as_the_linux64_binaries_do(
        car, linux_run, wine, libm_differences):
    host = _compile(MINGW, [FIXTURES / "host.c"], car.work / "host.exe", "-static-libgcc")
    out = car.work / "win64.f64"
    proc = wine(host, "--plan", _wine_path(car.plan("win64")), _wine_path(out))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert proc.stdout.split()[:2] == [str(N), "steps,"]
    win = car.result(out)
    moving = [n for n, a in linux_run.items() if np.std(a) > 0]
    assert len(moving) > 20, "the car moves"
    equal = [n for n in linux_run if np.array_equal(win[n], linux_run[n])]
    differ = {n: float(np.max(np.abs(win[n] - linux_run[n])) / np.sqrt(np.mean(linux_run[n] ** 2)))
              for n in linux_run if n not in equal}
    print(f"\nwin64 under Wine against linux64, {T} s at {H} s: {len(equal)} of "
          f"{len(linux_run)} signals bit for bit" + "".join(
              f"\n  {n:32s} max |difference| / RMS {d:.3g}" for n, d in sorted(differ.items())))
    if differ:
        # not bit for bit: only where the C libraries' functions differ, and by rounding
        assert libm_differences, f"{sorted(differ)} differ, but no libm function does"
        print("the math functions that differ: " + ", ".join(sorted(libm_differences)))
        integrated = {n: d for n, d in differ.items() if n in OBSERVER_ESTIMATES}
        others = {n: d for n, d in differ.items() if n not in OBSERVER_ESTIMATES}
        assert max(others.values(), default=0.0) <= 1e-12, others
        assert max(integrated.values(), default=0.0) <= 1e-10, integrated


# ----------------------------------------------------------------------------- static

def _prefixed_objects(native_fmus, work, cc):
    """Each twin's sources/ compiled with FMI2_FUNCTION_PREFIX=<id>_: ``{id: [objects]}``."""
    objects = {}
    for name in NAMES:
        src = _unpack(native_fmus / "native" / f"{name}.fmu", work / name) / "sources"
        objects[name] = []
        for c in sorted(src.glob("*.c")):
            obj = work / f"{name}_{c.stem}.o"
            proc = subprocess.run([cc, *[f for f in CFLAGS if f != "-fPIC"],
                                   f"-DFMI2_FUNCTION_PREFIX={name}_", "-I", str(src), "-c",
                                   str(c), "-o", str(obj)], capture_output=True, text=True)
            assert proc.returncode == 0, proc.stderr
            objects[name].append(obj)
    return objects


@pytest.fixture(scope="module")
def prefixed(native_fmus, car):
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    work = car.work / "static"
    work.mkdir()
    return _prefixed_objects(native_fmus, work, cc)


def _symbols(nm, obj, *flags):
    text = subprocess.run([nm, *flags, str(obj)], capture_output=True, text=True,
                          check=True).stdout
    return [line.split()[-1] for line in text.splitlines() if line.strip()]


@needs_cc
def test_prefixed_sources_define_only_prefixed_symbols(prefixed):
    nm = _tool("nm")
    for name, objects in prefixed.items():
        defined = [s for obj in objects for s in _symbols(nm, obj, "-g", "--defined-only")]
        assert defined and all(s.startswith(f"{name}_") for s in defined), (
            name, [s for s in defined if not s.startswith(f"{name}_")])
        fmi2 = {s[len(name) + 1:] for s in defined if s.startswith(f"{name}_fmi2")}
        assert fmi2 == FMI2_COSIMULATION_FUNCTIONS, name
        undefined = [s for obj in objects for s in _symbols(nm, obj, "-u")]
        # what one object needs of the others is prefixed too; the rest is libc and libm
        assert not [s for s in undefined if s.startswith(("fmi2", "mr_"))], (name, undefined)


@needs_cc
@pytest.mark.subprocess
def test_the_four_source_fmus_linked_into_one_host_give_the_shared_libraries_run(
        car, prefixed, linux_run):
    models = " ".join(f"X({name})" for name in NAMES)
    objects = [obj for objs in prefixed.values() for obj in objs]
    host = _compile(find_compiler(), [FIXTURES / "host.c", *objects],
                    car.work / "static" / "host_static", "-DHOST_STATIC",
                    f"-DHOST_MODELS={models}", "-lm")
    nm = shutil.which("nm")
    if nm is not None:  # one program with all four: no dlopen, every model inside
        defined = set(_symbols(nm, host, "--defined-only"))
        assert {f"{n}_fmi2DoStep" for n in NAMES} <= defined
    out = car.work / "static.f64"
    proc = subprocess.run([str(host), "--plan", str(car.plan("static")), str(out)],
                          capture_output=True, text=True, timeout=300,
                          env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    static = car.result(out)
    assert [n for n in linux_run if not np.array_equal(static[n], linux_run[n])] == []
    assert np.std(static["vehicle.theta"]) > 0
