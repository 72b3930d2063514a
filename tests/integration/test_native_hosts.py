"""The native (C) twins in other hosts: libcosim on the native self-contained system, and the
native car exported as one FMU (``mr-cosim export-system --native``).

What the tests establish:

* libcosim, in a ``python -I -S`` child that can import libcosimpy and nothing else (not
  numpy, not fmpy, not this project), runs ``FullVehicleRoadNative.ssp`` as it stands over
  the whole 20 s of its road, exits cleanly, and gives our master's Jacobi numbers on the
  same file to about 1e-12 of each signal's peak (measured: at most 1.1e-12 over 20 s, 1.5e-14
  over the first second; relative, where a signal is above 1e-3 of its peak, at most 1.9e-12
  in the first second and 4.9e-10 over 20 s). Not bit for bit, for the reason
  tests/integration/test_interop.py gives for the Python system: libcosim passes each FMU a
  step size that is the difference of two double times (0.0010000000000000009 s for most
  steps), and the vehicle discretises its zero-order hold for the step it is given; that
  rounding-level perturbation grows slowly along the run. The controller's on/off currents
  are the same at every step. Tolerance asserted: 1e-10 of the peak over 20 s (100 x the
  measured difference), and over the first second the Python system's bound of
  test_interop (relative 1e-10).
* libcosim on the native system and on the Python system (``FullVehicleRoad.ssp``, the same
  child with numpy added for the Python FMUs) agree to 1e-13 of the peak over 1 s (measured
  at most 1.0e-13: the twins' own difference, the same step sizes on both sides); asserted:
  1e-11 of the peak.
* The native container FMU validates, has the Python container's interface, holds no
  binary that needs Python, has no requirements.txt, and gives our master's Jacobi numbers
  on FullVehicleNative.ssp bit for bit (states and outputs without feed-through, with and
  without the damper's current lag), which is what the Python container achieves against
  our master on FullVehicle.ssp (tests/integration/test_export.py). Native and Python
  containers agree to 1e-13 of the peak in every output (measured at most 1.03e-13, the
  damper force; asserted: 1e-11).
* A C host with no Python in the process (compiled here) runs the native container and gets
  fmpy's numbers for it bit for bit.
"""
import argparse
import collections
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_export import (ACCELERATIONS, CORNERS, FORCES, NO_LAG, STATES, _container_run,
                         _ours)
from test_interop import SIGNALS

from cosim.build.export import export_system
from cosim.cli.export import add_parser
from cosim.car.road import generate_road
from cosim.car.system import NATIVE_ROAD_SYSTEM_NAME, NATIVE_SYSTEM_NAME, ROAD_SSP_FILE_NAME

pytestmark = [pytest.mark.fmu, pytest.mark.native]

H = 0.001  # [s] communication step
T_ROAD = 20.0  # [s] the road of the self-contained systems (cosim.build.python_fmus.default_road)
N_ROAD = round(T_ROAD / H)
T = 1.0  # [s] the shorter comparisons
N = round(T / H)
#: the libcosim run of the Python system is the slow one: 1 s
T_PYTHON = 1.0


# ----------------------------------------------------------------------------- libcosim

LIBCOSIM_CHILD = r"""
import importlib.util, json, sys
from array import array
deps, ssp, n_steps, step, names, out = sys.argv[1:7]
sys.path[:0] = deps.split({sep!r})
project = [m for m in ("cosim", "fmpy", "vehicle_fmu", "damper_fmu", "controller_fmu",
                       "road_fmu")
           if importlib.util.find_spec(m) is not None]
assert not project, f"importable here: {{project}}: not a Python without the project"
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
log_output_level(CosimLogLevel.ERROR)
ex = CosimExecution.from_ssp_file(ssp_path=ssp, step_size=round(float(step) * 1e9))
observer = CosimObserver.create_last_value()
ex.add_observer(observer)
by_component = {{}}
for name in json.loads(names):
    component, variable = name.split(".")
    by_component.setdefault(component, []).append((name, variable))
plan, order = [], []
for component, items in by_component.items():
    index = ex.slave_index_from_instance_name(component)
    refs = {{v.name.decode(): v.reference for v in ex.slave_variables(index)}}
    plan.append((index, [refs[v] for _, v in items]))
    order += [n for n, _ in items]
values = array("d")
for k in range(int(n_steps)):
    assert ex.step(), f"step {{k}} failed"
    for index, refs in plan:
        values.extend(observer.last_real_values(index, refs))
with open(out, "wb") as f:
    values.tofile(f)
print(json.dumps({{"slaves": ex.num_slaves(), "order": order,
                  "numpy": importlib.util.find_spec("numpy") is not None}}), flush=True)
"""


def _deps(folder: Path, modules) -> Path:
    """A folder with links to ``modules`` (and their ``.libs`` folders), nothing else."""
    folder.mkdir()
    for mod in modules:
        src = Path(mod.__file__).parent
        (folder / src.name).symlink_to(src)
        libs = src.parent / f"{src.name}.libs"
        if libs.exists():
            (folder / libs.name).symlink_to(libs)
    return folder


def _libcosim_child(ssp: Path, deps: Path, n_steps: int, names, work: Path,
                    must_exit_cleanly: bool = True) -> dict:
    """libcosim in ``python -I -S`` with only ``deps`` on its path: ``{name: array over
    t_1..t_n}`` and the child's report under ``"_child"``."""
    script = work / "libcosim_child.py"
    script.write_text(LIBCOSIM_CHILD.format(sep=os.pathsep))
    out = work / f"{ssp.stem}.f64"
    proc = subprocess.run(
        [sys.executable, "-I", "-S", str(script), str(deps), str(ssp), str(n_steps), str(H),
         json.dumps(list(names)), str(out)],
        capture_output=True, text=True, timeout=600, cwd=work,
        env={"PATH": os.environ.get("PATH", ""), "HOME": str(work)})
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    assert lines, f"exit {proc.returncode}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}"
    if must_exit_cleanly:
        assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(lines[-1])
    report["exit_status"] = proc.returncode
    rows = np.fromfile(out, dtype=np.float64).reshape(n_steps, len(report["order"]))
    result = {name: rows[:, j] for j, name in enumerate(report["order"])}
    result["_child"] = report
    return result


@pytest.fixture(scope="module")
def libcosim_native(native_fmus, tmp_path_factory):
    """libcosim on FullVehicleRoadNative.ssp, the whole road, in a Python with only
    libcosimpy."""
    pytest.importorskip("libcosimpy")
    import libcosimpy
    work = tmp_path_factory.mktemp("libcosim_native")
    deps = _deps(work / "deps", [libcosimpy])
    return _libcosim_child(native_fmus / f"{NATIVE_ROAD_SYSTEM_NAME}.ssp", deps, N_ROAD,
                           SIGNALS, work)


def _ours_jacobi(ssp: Path, duration: float) -> dict:
    from cosim.car.experiment import run
    result = run(ssp, scenario="combined", road=None, duration=duration, step=H,
                 algorithm="jacobi", record=SIGNALS)
    assert result.status == "ok"
    return result.data()


def _table(label, ours, theirs, names, n, first=1):
    """``{name: (max abs difference / peak, max relative difference)}`` over t_1..t_n (the
    relative one where |ours| > 1e-3 of the peak), printed. ``ours[name][first]`` is the
    value at t_1 (our master's recording starts at t_0: first = 1), ``theirs[name][0]``."""
    out = {}
    print(f"\n{label}: max abs difference / peak, max relative difference")
    for name in names:
        a, b = np.asarray(ours[name][first:first + n]), np.asarray(theirs[name][:n])
        peak = float(np.max(np.abs(a)))
        diff = np.abs(a - b)
        big = np.abs(a) > 1e-3 * peak
        rel = float(np.max(diff[big] / np.abs(a[big]))) if np.any(big) else 0.0
        out[name] = (float(np.max(diff)) / peak if peak else float(np.max(diff)), rel)
        print(f"  {name:28s} {out[name][0]:9.3g} {rel:9.3g}")
    return out


@pytest.mark.libcosim
@pytest.mark.subprocess
def test_libcosim_without_the_project_runs_the_native_system_and_gives_our_jacobi_numbers(
        native_fmus, libcosim_native):
    child = libcosim_native["_child"]
    assert child["slaves"] == 7 and child["numpy"] is False and child["exit_status"] == 0
    ours = _ours_jacobi(native_fmus / f"{NATIVE_ROAD_SYSTEM_NAME}.ssp", T_ROAD)
    table = _table("libcosim (FullVehicleRoadNative.ssp, 20 s) vs our master, Jacobi", ours,
                   libcosim_native, SIGNALS, N_ROAD)
    for name in SIGNALS:
        a = np.asarray(ours[name][1:N_ROAD + 1])
        np.testing.assert_allclose(libcosim_native[name], a, rtol=1e-9,
                                   atol=1e-10 * float(np.max(np.abs(a))), err_msg=name)
    assert max(abs_ for abs_, _ in table.values()) < 1e-10
    # the first second: the bound test_interop holds libcosim to on the Python system
    first = _table("the same, first second", ours, libcosim_native, SIGNALS, N)
    assert max(rel for _, rel in first.values()) < 1e-10


@pytest.mark.libcosim
@pytest.mark.subprocess
@pytest.mark.slow
def test_libcosim_gives_the_same_numbers_on_the_native_and_the_python_system(
        native_fmus, libcosim_native, tmp_path):
    import libcosimpy
    import numpy
    deps = _deps(tmp_path / "deps", [libcosimpy, numpy])  # the Python FMUs need numpy
    # the Python FMUs release pythonfmu's state before its teardown could abort the child
    # at exit (cosim.build.fmi_glue.slave.guard_the_host): it must exit cleanly too
    python = _libcosim_child(native_fmus / ROAD_SSP_FILE_NAME, deps, round(T_PYTHON / H),
                             SIGNALS, tmp_path)
    print(f"\nlibcosim on the Python system: exit status {python['_child']['exit_status']}")
    n = round(T_PYTHON / H)
    table = _table("libcosim: native vs Python system, 1 s", python, libcosim_native,
                   SIGNALS, n, first=0)
    for name in SIGNALS:
        a = python[name]
        np.testing.assert_allclose(libcosim_native[name][:n], a, rtol=1e-9,
                                   atol=1e-11 * float(np.max(np.abs(a))), err_msg=name)
    assert max(abs_ for abs_, _ in table.values()) < 1e-11


# ----------------------------------------------------------------------------- export

@pytest.fixture(scope="module")
def native_container(native_fmus, tmp_path_factory):
    return export_system(tmp_path_factory.mktemp("export_native") / "FullVehicleNative.fmu",
                         system=native_fmus / f"{NATIVE_SYSTEM_NAME}.ssp", scenario="combined",
                         native=True)


@pytest.fixture(scope="module")
def python_container(system_ssp, tmp_path_factory):
    return export_system(tmp_path_factory.mktemp("export_python") / "FullVehicle.fmu",
                         system=system_ssp, scenario="combined")


@pytest.fixture(scope="module")
def road():
    return generate_road("D", 40.0, duration=T, dt=H, seed=1, mode="delayed")


def _interface(md):
    return [(v.name, v.causality, v.variability, v.type, v.unit, v.start, v.min, v.max)
            for v in md.modelVariables]


def test_the_native_container_validates_has_the_python_interface_and_needs_no_python(
        native_container, python_container, tmp_path):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(native_container)) == []
    native, python = (read_model_description(str(p))
                      for p in (native_container, python_container))
    assert _interface(native) == _interface(python)
    assert native.modelName == NATIVE_SYSTEM_NAME and native.guid != python.guid
    with zipfile.ZipFile(native_container) as z:
        names = z.namelist()
        assert "resources/requirements.txt" not in names  # nothing needs Python
        config = json.loads(z.read("resources/container.json"))
        z.extractall(tmp_path / "unpacked")
    assert config["parallelDoStep"] is False
    assert [c["name"] for c in config["components"]] == [
        "vehicle", "damper_FL", "damper_FR", "damper_RL", "damper_RR", "controller"]
    for component in ("VehiclePlant", "MRDamper", "SuspensionController"):
        md = read_model_description(str(tmp_path / "unpacked" / "resources" / component /
                                        "modelDescription.xml"))
        assert md.coSimulation.needsExecutionTool is False
    readelf, nm = shutil.which("readelf"), shutil.which("nm")
    if readelf is None or nm is None:
        pytest.skip("readelf and nm (binutils) are not installed")
    binaries = sorted((tmp_path / "unpacked").rglob("*.so"))
    assert {p.name for p in binaries} >= {"container_fmu.so", "VehiclePlant.so",
                                          "MRDamper.so", "SuspensionController.so"}
    for so in binaries:
        dynamic = subprocess.run([readelf, "-d", str(so)], capture_output=True,
                                 text=True).stdout
        needed = [line.split("[")[1].rstrip("]") for line in dynamic.splitlines()
                  if "(NEEDED)" in line]
        assert not [n for n in needed if "python" in n.lower()], (so, needed)
        undefined = subprocess.run([nm, "-D", "--undefined-only", str(so)],
                                   capture_output=True, text=True).stdout.split()
        assert not [s for s in undefined if s.startswith(("Py", "_Py"))], so


def test_the_python_container_is_still_the_pythonfmu_one(python_container):
    with zipfile.ZipFile(python_container) as z:
        assert z.read("resources/requirements.txt").decode().splitlines()[1:] == [
            "numpy>=1.22"]


@pytest.mark.parametrize("lag", ["off", "shipped"])
def test_the_native_container_gives_our_jacobi_numbers_on_the_native_system(
        native_container, native_fmus, road, lag):
    """What the Python container achieves against our master on FullVehicle.ssp
    (test_export): the states and the outputs without direct feed-through bit for bit."""
    start = NO_LAG if lag == "off" else None
    theirs = _container_run(native_container, road, start)
    ours = _ours(native_fmus / f"{NATIVE_SYSTEM_NAME}.ssp", road, start)
    assert len(theirs) == N + 1 and np.allclose(theirs["time"], np.arange(N + 1) * H)
    for name, mine in STATES.items():
        np.testing.assert_array_equal(theirs[name], ours[mine], err_msg=name)


def test_the_native_and_the_python_container_give_the_same_numbers(native_container,
                                                                   python_container, road):
    native = _container_run(native_container, road)
    python = _container_run(python_container, road)
    names = list(STATES) + list(ACCELERATIONS) + list(FORCES) + [
        f"damper_{c}.I_eff" for c in CORNERS]
    print("\nnative vs Python container, shipped lag: max abs difference / peak")
    worst = 0.0
    for name in names:
        peak = float(np.max(np.abs(python[name])))
        diff = float(np.max(np.abs(native[name] - python[name])))
        print(f"  {name:22s} {diff / peak:9.3g}")
        worst = max(worst, diff / peak)
        np.testing.assert_allclose(native[name], python[name], rtol=0, atol=1e-11 * peak,
                                   err_msg=name)
    assert worst < 1e-11


# ----------------------------------------------------------------------------- a C host

C_HOST = r"""
/* A minimal FMI 2.0 co-simulation host, no Python in the process: instantiate, set the
 * inputs (held), initialise, N steps of H, print the outputs after the last step.
 *   host UNZIPPED MODEL_IDENTIFIER GUID N_STEPS H N_IN VR=VALUE... VR...
 * N_STEPS < 0: instantiate with logging on, call fmi2DoStep before initialisation (a
 * call FMI 2.0 does not allow), print "early doStep: <status>", free, unload.        */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%d] %s %s: ", (int)status, name, category);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fprintf(stderr, "\n");
}

#define LOAD(NAME) \
    NAME##TYPE *NAME; \
    { void *p_ = dlsym(lib, #NAME); \
      if (p_ == NULL) { fprintf(stderr, "missing %s\n", #NAME); return 1; } \
      memcpy(&NAME, &p_, sizeof p_); }
#define CHECK(CALL) \
    do { fmi2Status s_ = (CALL); \
         if (s_ > fmi2Warning) { fprintf(stderr, "%s: %d\n", #CALL, (int)s_); return 1; } \
    } while (0)

int main(int argc, char **argv) {
    char path[4096], uri[4200];
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference in_vr[64], out_vr[64];
    fmi2Real in[64], out[64];
    int n_in, n_out, i, k, n_steps, early;
    double h;
    void *lib;
    fmi2Component c;
    if (argc < 7) return 2;
    n_steps = atoi(argv[4]);
    early = n_steps < 0;
    h = atof(argv[5]);
    n_in = atoi(argv[6]);
    n_out = argc - 7 - n_in;
    if (n_in > 64 || n_out > 64 || n_out < 1) return 2;
    for (i = 0; i < n_in; i++) {
        char *eq = strchr(argv[7 + i], '=');
        if (eq == NULL) return 2;
        in_vr[i] = (fmi2ValueReference)strtoul(argv[7 + i], NULL, 10);
        in[i] = strtod(eq + 1, NULL);
    }
    for (i = 0; i < n_out; i++)
        out_vr[i] = (fmi2ValueReference)strtoul(argv[7 + n_in + i], NULL, 10);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 1; }
    {
        LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal)
        LOAD(fmi2DoStep) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
        c = fmi2Instantiate("car", fmi2CoSimulation, argv[3], uri, &cb, fmi2False,
                            early ? fmi2True : fmi2False);
        if (c == NULL) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
        if (early) { /* then free the instance and unload, as a host that gives up */
            printf("early doStep: %d\n", (int)fmi2DoStep(c, 0.0, h, fmi2True));
            fmi2FreeInstance(c);
            dlclose(lib);
            return 0;
        }
        CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK(fmi2SetReal(c, in_vr, (size_t)n_in, in));
        CHECK(fmi2EnterInitializationMode(c));
        CHECK(fmi2ExitInitializationMode(c));
        for (k = 0; k < n_steps; k++)
            CHECK(fmi2DoStep(c, k * h, h, fmi2True));
        CHECK(fmi2GetReal(c, out_vr, (size_t)n_out, out));
        printf("%.17g", n_steps * h);
        for (i = 0; i < n_out; i++)
            printf(" %.17g", out[i]);
        printf("\n");
        CHECK(fmi2Terminate(c));
        fmi2FreeInstance(c);
    }
    dlclose(lib);
    return 0;
}
"""


@pytest.fixture(scope="module")
def c_host(native_fmus, tmp_path_factory):
    """`C_HOST`, compiled (native_fmus: a C compiler is there)."""
    from cosim.build import fmi_glue

    from cosim.build.native import find_compiler
    work = tmp_path_factory.mktemp("c_host")
    host = work / "host"
    (work / "host.c").write_text(C_HOST)
    proc = subprocess.run([find_compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-O1",
                           "-I", str(fmi_glue.SOURCE_DIR), str(work / "host.c"),
                           "-o", str(host), "-ldl"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return host


@pytest.mark.subprocess
def test_a_c_host_without_python_runs_the_native_container(native_container, c_host,
                                                           tmp_path):
    """The whole native car in a process that has no Python: a step of 5 mm under the
    front left wheel, 0.2 s; fmpy's numbers for the same input, bit for bit."""
    from fmpy import read_model_description, simulate_fmu
    host = c_host
    md = read_model_description(str(native_container))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = ["theta", "phi", "z_g", "defl_FL", "tyre_load_dyn_RR", "I_cmd_FL"]
    unpacked = tmp_path / "car"
    with zipfile.ZipFile(native_container) as z:
        z.extractall(unpacked)
    steps, bump = 200, 0.005
    proc = subprocess.run([str(host), str(unpacked), md.coSimulation.modelIdentifier, md.guid,
                           str(steps), repr(H), "1", f"{vr['road_FL']}={bump!r}",
                           *[str(vr[n]) for n in outputs]],
                          capture_output=True, text=True, timeout=120,
                          env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = [float(x) for x in proc.stdout.split()]
    assert got[0] == pytest.approx(steps * H)
    theirs = simulate_fmu(str(native_container), stop_time=steps * H, step_size=H,
                          output_interval=H, start_values={"road_FL": bump}, output=outputs)
    want = [float(theirs[n][-1]) for n in outputs]
    assert got[1:] == want
    assert got[1] != 0.0  # the bump moved the car


def _python_host_env(deps: Path) -> dict:
    """The environment a host that is not Python needs for a pythonfmu FMU
    (docs/interop.md): this Python's libpython preloaded, its home, numpy on the path."""
    import sysconfig
    library = Path(sysconfig.get_config_var("LIBDIR") or "") / (
        sysconfig.get_config_var("LDLIBRARY") or "")
    if not library.is_file() or library.suffix == ".a":
        pytest.skip(f"this Python has no shared libpython ({library}) to preload into a C host")
    return {"PATH": "/usr/bin:/bin", "LD_PRELOAD": str(library), "PYTHONHOME": sys.base_prefix,
            "PYTHONPATH": str(deps)}


@pytest.mark.subprocess
@pytest.mark.slow
def test_a_c_host_runs_the_python_container_without_a_crash(python_container,
                                                            native_container, c_host,
                                                            tmp_path):
    """The Python container in the C host (libpython preloaded), 20 runs of each:

    * 200 steps, free, unload, exit: exit status 0 every time (pythonfmu 0.7.0's library
      wrote into freed memory at exit: glibc aborted this host in 1 of 20 runs, fmuCheck
      2.0.4 in 20 of 20, before the FMUs released its state themselves), and the numbers
      of the native container (the twins' difference, 1e-13 of the peak: test_export);
    * with logging on, fmi2DoStep before initialisation: fmi2Error, exit status 0 (it was
      SIGSEGV in 20 of 20: pythonfmu called the container's callbacks after they were
      gone, and the FMUs now log through a copy of their own)."""
    import numpy
    from fmpy import read_model_description
    env = _python_host_env(_deps(tmp_path / "deps", [numpy]))
    outputs = ["theta", "phi", "z_g", "defl_FL", "tyre_load_dyn_RR", "I_cmd_FL"]

    def run(container, steps):
        md = read_model_description(str(container))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        unpacked = tmp_path / container.stem
        if not unpacked.exists():
            with zipfile.ZipFile(container) as z:
                z.extractall(unpacked)
        return subprocess.run([str(c_host), str(unpacked), md.coSimulation.modelIdentifier,
                               md.guid, str(steps), repr(H), "1", f"{vr['road_FL']}=0.005",
                               *[str(vr[n]) for n in outputs]],
                              capture_output=True, text=True, timeout=300, env=env)

    native = [float(x) for x in run(native_container, 200).stdout.split()]
    statuses, early = collections.Counter(), collections.Counter()
    for _ in range(20):
        proc = run(python_container, 200)
        statuses[proc.returncode] += 1
        if proc.returncode == 0:
            got = [float(x) for x in proc.stdout.split()]
            np.testing.assert_allclose(got, native, rtol=1e-9, atol=1e-15)
        proc = run(python_container, -1)
        early[(proc.returncode, proc.stdout.strip())] += 1
    assert statuses == {0: 20}, (dict(statuses), proc.stderr[-2000:])
    assert early == {(0, "early doStep: 3"): 20}, dict(early)  # 3: fmi2Error


# ----------------------------------------------------------------------------- the command

def _cli():
    parser = argparse.ArgumentParser(prog="mr-cosim")
    add_parser(parser.add_subparsers(dest="command", required=True))
    return parser


def test_export_system_native_command(native_fmus, system_ssp, tmp_path, capsys):
    from fmpy.validation import validate_fmu
    out = tmp_path / "Car.fmu"
    args = _cli().parse_args(["export-system", "--native", "--out", str(out), "--system",
                              str(native_fmus / f"{NATIVE_SYSTEM_NAME}.ssp")])
    assert args.native is True and args.func(args) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    assert validate_fmu(str(out)) == []
    # the Python system with --native: refused, naming the Python components, nothing written
    bad = tmp_path / "Bad.fmu"
    args = _cli().parse_args(["export-system", "--native", "--out", str(bad), "--system",
                              str(system_ssp)])
    with pytest.raises(ValueError, match=r"vehicle, damper_FL.*are Python FMUs.*"
                                         r"FullVehicleNative\.ssp"):
        args.func(args)
    assert not bad.exists()
    # the default systems, by name
    assert _cli().parse_args(["export-system", "--out", "x.fmu"]).system is None
    from cosim.build.export import DEFAULT_NATIVE_SYSTEM
    assert DEFAULT_NATIVE_SYSTEM.name == f"{NATIVE_SYSTEM_NAME}.ssp"


def test_the_native_container_passes_our_compliance_checker_strictly(native_container):
    """fmpy's container writer puts canHandleMultipleSetPerTimeInstant (Model Exchange only,
    FMI 2.0.4 section 2.2.7) on every variable and logs in categories it does not declare
    (section 2.1.5); the export corrects both, so the checker finds no error and no
    warning."""
    from cosim.validation import Experiment, validate
    from xml.etree import ElementTree as ET
    with zipfile.ZipFile(native_container) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    assert not [sv for sv in root.iter("ScalarVariable")
                if "canHandleMultipleSetPerTimeInstant" in sv.attrib]
    assert {"logFMICalls", "logStatusError"} <= {c.get("name") for c in root.iter("Category")}
    entry = validate([native_container], experiment=Experiment(steps=100))["files"][0]
    bad = [(c["name"], c["message"]) for c in entry["checks"]
           if c["status"] == "fail" and c["severity"] in ("error", "warning")]
    assert bad == []


def test_our_road_csv_fed_to_fmpy_gives_our_masters_result_on_the_native_car(
        native_container, native_fmus, tmp_path):
    """The road CSV that mr-cosim writes (RoadProfile.to_csv) is what fmpy reads as
    ``--input-file`` (``fmpy.util.read_csv``, the reader behind it): fed to fmpy's
    simulate_fmu on the native car exported as one FMU, it gives the road we wrote bit for
    bit, and our master's result on the same road: the container steps Jacobi-style
    (test_export), so against our master's Jacobi the states are bit for bit, their RMS
    the same, and the body acceleration RMS within 1.5 % (measured -1.0 % over 4 s: a host
    reads a_g after the exchange, with the next step's damper forces fed through;
    test_export holds that relation exactly)."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    from cosim.car.experiment import run
    duration = 4.0
    road = generate_road("D", 40.0, duration=duration, dt=H, seed=2)
    signal = read_csv(road.to_csv(tmp_path / "road.csv"))
    for j, c in enumerate(CORNERS):
        np.testing.assert_array_equal(signal[f"road_{c}"], road.tracks[:, j])
    theirs = simulate_fmu(str(native_container), stop_time=duration, step_size=H,
                          output_interval=H, input=signal,
                          output=["a_g", "road_FL"] + list(STATES))
    # fmpy sets the inputs of t_k, steps to t_k+1 and records there: the input it shows at
    # t_k+1 is the road at t_k, the road of the step
    np.testing.assert_array_equal(theirs["road_FL"][1:], road.tracks[:-1, 0])
    ours = run(native_fmus / f"{NATIVE_SYSTEM_NAME}.ssp", scenario="combined", road=road,
               duration=duration, step=H, algorithm="jacobi", record=sorted(
                   set(STATES.values()) | {"vehicle.a_g"})).data()
    for name, mine in STATES.items():
        np.testing.assert_array_equal(theirs[name], ours[mine], err_msg=name)

    def rms(x):
        return float(np.sqrt(np.mean(np.square(x))))
    assert rms(theirs["defl_FL"]) == rms(ours["vehicle.defl_FL"])
    print(f"\na_g RMS over {duration} s: fmpy on our road CSV {rms(theirs['a_g']):.6f}, "
          f"our master (Jacobi) {rms(ours['vehicle.a_g']):.6f} m/s^2 "
          f"({100 * (rms(theirs['a_g']) / rms(ours['vehicle.a_g']) - 1):+.3f} %)")
    assert rms(theirs["a_g"]) == pytest.approx(rms(ours["vehicle.a_g"]), rel=0.015)
