"""The native (C) twins of the FMUs: interface, sources, FMI behaviour, equivalence, hosts.

The expected values come from the Python twins (a second implementation of the same
models) and from the FMI 2.0 standard's calling sequence; none from the C code.
"""
import ctypes
import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from cosim.engine.fmu import Callbacks
from cosim.build.native import CFLAGS, find_compiler

pytestmark = [pytest.mark.fmu, pytest.mark.native]

NAMES = ("VehiclePlant", "MRDamper", "SuspensionController", "RoadPlayback")
FIXTURES = Path(__file__).parent / "native_fixtures"
HAVE_CC = find_compiler() is not None
needs_cc = pytest.mark.skipif(not HAVE_CC, reason="no C compiler: the native twins are "
                              "not built (test_a_c_compiler_is_there fails and says so)")


def test_a_c_compiler_is_there():
    """Without a C compiler the native twins are not built: fail loudly, so that a CI
    machine without one is visible, rather than skip every native test in silence."""
    assert HAVE_CC, "no C compiler found (set CC, or install gcc or clang)"


@pytest.fixture(scope="session")
def native_dir(native_fmus):
    """The native twins, built by the code under test next to the session's Python FMUs."""
    return native_fmus / "native"


def _fmu(native_dir, name):
    return native_dir / f"{name}.fmu"


# ----------------------------------------------------------------------------- the files

@needs_cc
@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validation_reports_no_problem(native_dir, name):
    assert validate_fmu(str(_fmu(native_dir, name))) == []


def _tree(path):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def _canonical(element):
    """An element and its children as nested tuples (tag, sorted attributes, children)."""
    if element is None:  # not there (no TypeDefinitions but in the controller)
        return None
    return (element.tag, tuple(sorted(element.attrib.items())),
            tuple(_canonical(child) for child in element))


@needs_cc
@pytest.mark.parametrize("name", NAMES)
def test_the_interface_is_the_python_twins(native_dir, fmu_dir, name):
    """Variables (names, value references, causality, variability, initial, types, units,
    min/max, start values, descriptions), units, model structure, default experiment and
    model attributes are the same; only how the FMU is built and loaded differs."""
    native, python = _tree(_fmu(native_dir, name)), _tree(fmu_dir / f"{name}.fmu")
    for tag in ("ModelVariables", "UnitDefinitions", "TypeDefinitions", "ModelStructure",
                "DefaultExperiment"):
        assert _canonical(native.find(tag)) == _canonical(python.find(tag)), tag
    # the controller's strategy and body_input are Enumerations, declared in both
    assert (native.find("TypeDefinitions") is not None) == (name == "SuspensionController")
    for attr in ("fmiVersion", "modelName", "description", "author", "license", "version",
                 "variableNamingConvention"):
        assert native.get(attr) == python.get(attr), attr
    cs, py_cs = native.find("CoSimulation"), python.find("CoSimulation")
    assert cs.get("modelIdentifier") == py_cs.get("modelIdentifier") == name
    assert cs.get("needsExecutionTool") == "false"
    assert native.get("guid") != python.get("guid")


def _binary(native_dir, name, tmp_path):
    with zipfile.ZipFile(_fmu(native_dir, name)) as z:
        z.extractall(tmp_path / name)
    return tmp_path / name / "binaries" / "linux64" / f"{name}.so"


@needs_cc
@pytest.mark.parametrize("name", NAMES)
def test_the_binary_needs_libc_and_libm_only(native_dir, name, tmp_path):
    readelf, nm = shutil.which("readelf"), shutil.which("nm")
    if readelf is None or nm is None:
        pytest.skip("readelf and nm (binutils) are not installed")
    so = _binary(native_dir, name, tmp_path)
    dynamic = subprocess.run([readelf, "-d", str(so)], capture_output=True, text=True).stdout
    needed = sorted(line.split("[")[1].rstrip("]") for line in dynamic.splitlines()
                    if "(NEEDED)" in line)
    assert set(needed) <= {"libc.so.6", "libm.so.6"} and "libc.so.6" in needed, needed
    undefined = subprocess.run([nm, "-D", "--undefined-only", str(so)], capture_output=True,
                               text=True).stdout
    assert not [s for s in undefined.split() if s.startswith("Py") or s.startswith("_Py")]
    exported = subprocess.run([nm, "-D", "--defined-only", str(so)], capture_output=True,
                              text=True).stdout.split()
    assert {s for s in exported if s[:1].isalpha() and len(s) > 2} <= \
        {s for s in exported if s.startswith("fmi2")}, "only fmi2* functions are exported"


@needs_cc
@pytest.mark.parametrize("name", NAMES)
def test_the_sources_compile_alone_and_give_the_shipped_binarys_numbers(native_dir, name,
                                                                          tmp_path):
    """sources/ holds everything: compiled on its own, strictly, it loads and steps like
    the binary in the archive."""
    unpacked = tmp_path / "fmu"
    with zipfile.ZipFile(_fmu(native_dir, name)) as z:
        z.extractall(unpacked)
        listed = [f.get("name") for f in
                  ET.fromstring(z.read("modelDescription.xml")).iter("File")]
    sources = sorted(p.name for p in (unpacked / "sources").glob("*.c"))
    assert sorted(listed) == sources
    so = unpacked / "binaries" / "linux64" / f"{name}.so"
    shipped = _drive(unpacked, name, 200)
    so.unlink()
    cmd = [find_compiler(), "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2",
           "-fPIC", "-ffp-contract=off", "-shared", "-I", str(unpacked / "sources"),
           *[str(unpacked / "sources" / s) for s in sources], "-o", str(so), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert np.array_equal(_drive(unpacked, name, 200), shipped)


def _drive(unpacked, name, steps):
    """Outputs of an unpacked FMU over ``steps`` steps of 1 ms with moving inputs."""
    md = read_model_description(str(unpacked / "modelDescription.xml"))
    inst = FMU2Slave(guid=md.guid, unzipDirectory=str(unpacked), modelIdentifier=name,
                     instanceName="x")
    inst.instantiate()
    inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    rows = []
    for k in range(steps):
        if inputs:
            inst.setReal(inputs, [0.01 * np.sin(0.01 * k + j) for j in range(len(inputs))])
        inst.doStep(k * 1e-3, 1e-3)
        rows.append(inst.getReal(outputs))
    inst.terminate()
    inst.freeInstance()
    inst.freeLibrary()
    return np.array(rows)


# ----------------------------------------------------------------------------- FMI behaviour

class Raw:
    """An instance of a native FMU through fmpy's raw ctypes functions, with its log."""

    def __init__(self, path, name="i"):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.unzip = extract(str(path))
        self.messages = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.cb = Callbacks(lambda _n, status, cat, msg: self.messages.append((status, cat, msg)))
        self.fmu.instantiate(callbacks=self.cb.struct, loggingOn=True)
        self.dll, self.c = self.fmu.dll, self.fmu.component

    def set_real(self, name_or_vr, value):
        vr = self.vr[name_or_vr] if isinstance(name_or_vr, str) else name_or_vr
        return self.dll.fmi2SetReal(self.c, (ctypes.c_uint * 1)(vr), 1,
                                    (ctypes.c_double * 1)(value))

    def get_real(self, name_or_vr):
        vr = self.vr[name_or_vr] if isinstance(name_or_vr, str) else name_or_vr
        out = (ctypes.c_double * 1)()
        status = self.dll.fmi2GetReal(self.c, (ctypes.c_uint * 1)(vr), 1, out)
        return status, out[0]

    def set_int(self, name, value):
        return self.dll.fmi2SetInteger(self.c, (ctypes.c_uint * 1)(self.vr[name]), 1,
                                       (ctypes.c_int * 1)(value))

    def init(self, t0=0.0):
        assert self.dll.fmi2SetupExperiment(self.c, 0, 0.0, t0, 0, 0.0) == 0
        assert self.dll.fmi2EnterInitializationMode(self.c) == 0
        return self.dll.fmi2ExitInitializationMode(self.c)

    def step(self, t, h):
        return self.dll.fmi2DoStep(self.c, t, h, 1)

    def last(self):
        return self.messages[-1][2] if self.messages else ""

    def close(self):
        self.dll.fmi2FreeInstance(self.c)
        self.fmu.freeLibrary()
        self.cb.close()
        shutil.rmtree(self.unzip, ignore_errors=True)


OK, DISCARD, ERROR = 0, 2, 3


@pytest.fixture
def damper(native_dir):
    inst = Raw(_fmu(native_dir, "MRDamper"))
    yield inst
    inst.close()


@needs_cc
def test_calls_out_of_sequence_are_errors_that_say_why(damper):
    assert damper.step(0.0, 1e-3) == DISCARD  # before initialisation (FMI 2.0.4, 4.2.4)
    assert damper.last() == ("fmi2DoStep at t=0.0 s refused: the instance is instantiated; "
                             "doStep is allowed only after fmi2ExitInitializationMode and "
                             "before fmi2Terminate")
    assert damper.get_real("F")[0] == ERROR  # getReal before initialisation mode
    assert "fmi2GetReal refused: the instance is instantiated" in damper.last()
    assert damper.dll.fmi2ExitInitializationMode(damper.c) == ERROR
    assert damper.init() == OK
    assert damper.step(0.0, 1e-3) == OK
    assert damper.dll.fmi2Terminate(damper.c) == OK
    assert damper.step(1e-3, 1e-3) == DISCARD  # after terminate
    assert "the instance is terminated" in damper.last()
    assert damper.get_real("F")[0] == OK  # getting values after terminate is allowed
    assert damper.dll.fmi2Reset(damper.c) == OK
    assert damper.init() == OK and damper.step(0.0, 1e-3) == OK


@needs_cc
@pytest.mark.parametrize("name", NAMES)
def test_a_step_that_cannot_be_taken_gets_one_answer_from_both_twins(fmu_dir, native_dir,
                                                                    name):
    """fmi2DoStep before initialisation, in initialization mode, after terminate, or with a
    step size that is not > 0: fmi2Discard from the Python twin (pythonfmu, through our
    cosim/build/fmi_glue/slave.py) and from the native twin (cosim/build/fmi_glue/fmi2_glue.c), the
    same message logged with status fmi2Error, the state unchanged; FMI 2.0.4, 2.1.3 lists
    fmi2Discard for fmi2DoStep (a plain pythonfmu FMU answers fmi2OK to all of these)."""
    from fmu_helpers import Instance
    answers = {}
    for twin, folder in (("python", fmu_dir), ("native", native_dir)):
        inst = Instance(folder / f"{name}.fmu", name=twin)
        dll, c = inst.slave.dll, inst.slave.component
        got = []
        try:
            got.append(("before initialisation", dll.fmi2DoStep(c, 0.0, 1e-3, 1),
                        inst.messages[-1]))
            inst.slave.setupExperiment(startTime=0.0)
            inst.slave.enterInitializationMode()
            got.append(("in initialization mode", dll.fmi2DoStep(c, 0.0, 1e-3, 1), None))
            inst.slave.exitInitializationMode()
            for h in (0.0, -1e-3, float("nan")):
                got.append((f"h = {h}", dll.fmi2DoStep(c, 0.0, h, 1), inst.messages[-1]))
            assert dll.fmi2DoStep(c, 0.0, 1e-3, 1) == OK
            got.append(("a step", OK, None))
            if twin == "native":  # the refused steps left the time where it was
                last = ctypes.c_double()
                last_successful_time = 2  # fmi2StatusKind
                assert dll.fmi2GetRealStatus(c, last_successful_time, ctypes.byref(last)) == OK
                assert last.value == 1e-3
            inst.slave.terminate()
            got.append(("after terminate", dll.fmi2DoStep(c, 1e-3, 1e-3, 1), inst.messages[-1]))
        finally:
            inst.close(terminate=False)
        answers[twin] = got
    assert answers["python"] == answers["native"]
    assert [status for _, status, _ in answers["native"]] == [DISCARD] * 5 + [OK, DISCARD]
    _, _, (level, text) = answers["native"][0]
    assert level == ERROR and text == ("fmi2DoStep at t=0.0 s refused: the instance is "
                                       "instantiated; doStep is allowed only after "
                                       "fmi2ExitInitializationMode and before fmi2Terminate")


@needs_cc
def test_bad_values_are_refused_with_the_python_twins_message(damper):
    assert damper.init() == OK
    for h in (0.0, -1e-3, float("nan")):
        assert damper.step(0.0, h) == DISCARD
        assert damper.last() == (f"fmi2DoStep: communication step size must be > 0 s and "
                                 f"finite but was {h!r} (at t=0.0 s)")
    assert damper.set_real("defl_rate", float("nan")) == ERROR
    assert damper.last() == "defl_rate must be a finite number but was nan"
    assert damper.set_real("I_cmd", 0.5) == OK
    assert damper.set_real("F", 1.0) == ERROR and "F is an output" in damper.last()
    assert damper.set_real("c_0", 100.0) == ERROR  # a fixed parameter after initialisation
    assert "c_0 is a fixed parameter" in damper.last()
    # an unknown value reference: fmi2Error, never fmi2Fatal, and the instance lives on
    assert damper.set_real(999, 1.0) == ERROR and "unknown value reference 999" in damper.last()
    assert damper.get_real(999)[0] == ERROR
    assert damper.set_int("I_cmd", 1) == ERROR and "is a Real variable" in damper.last()
    assert damper.step(0.0, 1e-3) == OK


@needs_cc
def test_parameters_are_checked_against_the_declared_and_the_physics_bounds(native_dir):
    plant = Raw(_fmu(native_dir, "VehiclePlant"))
    try:
        from vehicle_fmu.physics import VehicleParams
        md = {v.name: v for v in plant.md.modelVariables}
        # the declared min of a mass is the next double above 0: the physics' "> 0"
        assert float(md["sprung_mass"].min) == np.nextafter(0.0, 1.0)
        for bad in (-5.0, 0.0, 2e5):
            assert plant.set_real("sprung_mass", bad) == ERROR
            with pytest.raises(ValueError) as python:
                VehicleParams(sprung_mass=bad)
            assert plant.last() == str(python.value)  # the Python twin's message
        assert plant.set_real("sprung_mass", 1500.0) == OK
        assert plant.init() == OK
    finally:
        plant.close()


@needs_cc
def test_the_controllers_cross_checks_give_the_python_twins_messages(native_dir):
    """Checks across parameters (inside each one's declared range) are the FMU's own. The
    reason is logged at initialisation, which goes on (fmi2OK), and every step is then
    refused with fmi2Discard and the reason, until fmi2Reset: the Python twins' answer
    (tests/integration/test_twins_edges.py runs both)."""
    from controller_fmu.control_laws import ControllerParams
    from controller_fmu.observer import ObserverParams
    for name, value, python_params in (("i_passive", 1.5, ControllerParams),
                                       ("f_lowpass", 600.0, ObserverParams),
                                       ("i_min", 2.0, ControllerParams)):
        inst = Raw(_fmu(native_dir, "SuspensionController"))
        try:
            with pytest.raises(ValueError) as python:
                python_params(**{name: value})
            assert inst.set_real(name, value) == OK
            assert inst.init() == OK
            assert inst.last() == str(python.value)
            for t in (0.0, 0.0):  # refused, and the state stays at t = 0
                assert inst.step(t, 1e-3) == DISCARD
                assert inst.last() == f"fmi2DoStep at t=0.0 s refused: {python.value}"
            assert inst.dll.fmi2Reset(inst.c) == OK  # the start values again: steps go
            assert inst.init() == OK and inst.step(0.0, 1e-3) == OK
        finally:
            inst.close()


@needs_cc
def test_the_controllers_enumerations_are_set_as_integers_within_their_items(native_dir):
    """FMI 2.0.4, 2.2.7: an Enumeration is set and got with fmi2SetInteger/fmi2GetInteger;
    the twin refuses a value outside its items' range when it is set, and a Real."""
    inst = Raw(_fmu(native_dir, "SuspensionController"))
    try:
        md = {v.name: v for v in inst.md.modelVariables}
        assert md["strategy"].type == "Enumeration"
        for item in md["strategy"].declaredType.items:
            assert inst.set_int("strategy", int(item.value)) == OK
        assert inst.set_int("strategy", 5) == ERROR  # items 0 (passive) .. 4 (hybrid)
        assert inst.last() == "fmi2SetInteger: strategy must be in [0, 4] but was 5"
        assert inst.set_int("body_input", -1) == ERROR
        assert inst.last() == "fmi2SetInteger: body_input must be in [0, 1] but was -1"
        assert inst.set_real("strategy", 1.0) == ERROR
        assert "strategy (value reference 0) is a Integer variable, not a Real" in inst.last()
        assert inst.set_int("strategy", 1) == OK and inst.set_int("body_input", 1) == OK
        assert inst.init() == OK
        out = (ctypes.c_int * 2)()
        vrs = (ctypes.c_uint * 2)(inst.vr["strategy"], inst.vr["body_input"])
        assert inst.dll.fmi2GetInteger(inst.c, vrs, 2, out) == OK
        assert list(out) == [1, 1]  # skyhook, corners
    finally:
        inst.close()


@needs_cc
def test_fmu_state_get_set_serialize_and_reset(native_dir):
    """A restored state gives the same future, in the same and in another instance, and
    fmi2Reset gives a fresh instance's numbers."""
    fmu = _fmu(native_dir, "SuspensionController")
    a, b = Raw(fmu, "a"), Raw(fmu, "b")
    try:
        outs = [v.valueReference for v in a.md.modelVariables if v.causality == "output"]

        def run(inst, k0, n):
            rows = []
            for k in range(k0, k0 + n):
                for name, f in (("a_g", 1.0), ("a_us_FL", 3.0), ("defl_FR", 0.5),
                                ("alpha_phi", 2.0)):
                    assert inst.set_real(name, np.sin(f * k * 1e-2)) == OK
                assert inst.step(k * 1e-3, 1e-3) == OK
                rows.append([inst.get_real(vr)[1] for vr in outs])
            return np.array(rows)
        assert a.init() == OK and b.init() == OK
        run(a, 0, 300)
        state = ctypes.c_void_p()
        assert a.dll.fmi2GetFMUstate(a.c, ctypes.byref(state)) == OK
        first = run(a, 300, 300)
        assert first.std(axis=0).max() > 0, "the outputs move"
        assert a.dll.fmi2SetFMUstate(a.c, state) == OK
        assert np.array_equal(run(a, 300, 300), first)
        size = ctypes.c_size_t()
        assert a.dll.fmi2SerializedFMUstateSize(a.c, state, ctypes.byref(size)) == OK
        data = (ctypes.c_char * size.value)()
        assert a.dll.fmi2SerializeFMUstate(a.c, state, data, size) == OK
        other = ctypes.c_void_p()
        assert b.dll.fmi2DeSerializeFMUstate(b.c, data, size, ctypes.byref(other)) == OK
        assert b.dll.fmi2SetFMUstate(b.c, other) == OK
        assert np.array_equal(run(b, 300, 300), first)
        # a state of another FMU is refused
        assert b.dll.fmi2DeSerializeFMUstate(b.c, data, ctypes.c_size_t(size.value - 1),
                                             ctypes.byref(other)) == ERROR
        assert a.dll.fmi2FreeFMUstate(a.c, ctypes.byref(state)) == OK
        assert b.dll.fmi2FreeFMUstate(b.c, ctypes.byref(other)) == OK
        fresh = Raw(fmu, "fresh")
        try:
            assert fresh.init() == OK
            expected = run(fresh, 0, 100)
        finally:
            fresh.close()
        assert a.dll.fmi2Reset(a.c) == OK and a.init() == OK
        assert np.array_equal(run(a, 0, 100), expected)
    finally:
        a.close()
        b.close()


@needs_cc
def test_many_instances_in_one_process_are_independent(native_dir):
    fmu = _fmu(native_dir, "MRDamper")
    instances = [Raw(fmu, f"d{k}") for k in range(8)]
    try:
        for k, inst in enumerate(instances):
            assert inst.set_real("alpha_0", 100.0 * (k + 1)) == OK
            assert inst.init() == OK
            assert inst.set_real("defl_rate", 0.2) == OK and inst.set_real("defl", 0.01) == OK
        forces = [inst.get_real("F")[1] for inst in instances]
        from damper_fmu.physics import DamperParams, mr_force
        expected = [mr_force(0.01, 0.2, 0.0, DamperParams(alpha_0=100.0 * (k + 1)))
                    for k in range(8)]
        assert forces == expected
    finally:
        for inst in instances:
            inst.close()


@needs_cc
def test_debug_logging_categories(damper):
    cats = (ctypes.c_char_p * 1)(b"logCalls")
    assert damper.dll.fmi2SetDebugLogging(damper.c, 1, 1, cats) == OK
    damper.init()
    assert any(cat == "logCalls" and "fmi2ExitInitializationMode" in msg
               for _, cat, msg in damper.messages)
    assert damper.dll.fmi2SetDebugLogging(damper.c, 0, 1, cats) == OK
    n = len(damper.messages)
    damper.step(0.0, 1e-3)
    assert len(damper.messages) == n, "logCalls is off again"
    # errors are logged whatever logCalls says, and an unknown category is named
    bad = (ctypes.c_char_p * 1)(b"logEverything")
    assert damper.dll.fmi2SetDebugLogging(damper.c, 1, 1, bad) == ERROR
    assert 'unknown log category "logEverything"' in damper.last()
    off = (ctypes.c_char_p * 1)(b"logStatusError")
    assert damper.dll.fmi2SetDebugLogging(damper.c, 0, 1, off) == OK
    n = len(damper.messages)
    assert damper.step(0.0, -1.0) == DISCARD
    assert len(damper.messages) == n, "logStatusError switched off"


@needs_cc
def test_the_road_refuses_a_step_past_its_end_with_the_python_twins_message(native_dir):
    road = Raw(_fmu(native_dir, "RoadPlayback"))
    try:
        assert road.init(t0=19.5) == OK
        assert road.step(19.5, 0.5) == OK
        before = road.get_real("road_FL")[1]
        assert road.step(20.0, 0.5) == DISCARD
        assert road.last().startswith("t = 20.5 s is after the end of the road profile (20.0")
        assert road.get_real("road_FL")[1] == before
    finally:
        road.close()


# ----------------------------------------------------------------------------- other hosts

@pytest.fixture(scope="session")
def c_host(tmp_path_factory):
    """The C host of native_fixtures/host.c, compiled against the FMI 2.0 headers."""
    if not HAVE_CC:
        pytest.skip("no C compiler")
    from cosim.build import fmi_glue
    out = tmp_path_factory.mktemp("host") / "host"
    proc = subprocess.run([find_compiler(), "-std=c99", "-Wall", "-Wextra", "-pedantic",
                           "-Werror", "-O1", "-g", "-I", str(fmi_glue.SOURCE_DIR),
                           str(FIXTURES / "host.c"), "-o", str(out), "-ldl"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


def _host_args(native_dir, name, tmp_path, steps=1000):
    unpacked = tmp_path / name
    with zipfile.ZipFile(_fmu(native_dir, name)) as z:
        z.extractall(unpacked)
    md = read_model_description(str(unpacked / "modelDescription.xml"))
    outs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"][:8]
    return [str(unpacked), name, md.guid, str(steps), *outs]


@needs_cc
def test_a_c_host_runs_the_native_controller_without_python(native_dir, c_host, tmp_path):
    proc = subprocess.run([str(c_host), *_host_args(native_dir, "SuspensionController",
                                                    tmp_path)],
                          capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[0] == "1"


@needs_cc
@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_valgrind_memcheck_finds_no_error(native_dir, c_host, tmp_path, name):
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed")
    proc = subprocess.run([valgrind, "--tool=memcheck", "--error-exitcode=99",
                           "--leak-check=full", "--errors-for-leak-kinds=definite,indirect",
                           str(c_host), *_host_args(native_dir, name, tmp_path, steps=200)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr


# ----------------------------------------------------------------------------- equivalence

@needs_cc
@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_open_loop_each_native_fmu_gives_the_python_twins_outputs(native_dir, twins_evidence,
                                                                  name):
    """Fed the recorded inputs of a 20 s combined run, alone (so that no on/off switching
    can amplify a difference), each twin gives the Python twin's outputs: the largest
    difference of each output at most 1e-12 times its RMS (cosim.studies.twins)."""
    evidence = twins_evidence["open_loop"][name]
    md = read_model_description(str(_fmu(native_dir, name)))
    assert evidence["outputs"] == len([v for v in md.modelVariables if v.causality == "output"])
    assert evidence["largest_std"] > 0, "the outputs move"
    assert evidence["difference_over_rms"] <= 1e-12, evidence


@needs_cc
@pytest.mark.slow
def test_closed_loop_passive_series_agree_within_1e_9(twins_evidence):
    assert len(twins_evidence["passive"]) == 2
    for pair, (series, figure) in twins_evidence["passive"].items():
        assert figure <= 1e-9, (pair, series, figure)


@needs_cc
@pytest.mark.slow
def test_closed_loop_controlled_rms_agree_within_half_a_percent_over_5_seeds(twins_evidence):
    from cosim.studies.twins import METRICS
    assert twins_evidence["seeds"] == 5
    assert set(twins_evidence["controlled"]) == {"skyhook", "combined"}
    for scenario, worst in twins_evidence["controlled"].items():
        assert set(worst) == set(METRICS)
        assert max(worst.values()) <= 0.005, (scenario, worst)


def _metrics(system, seed=2, **kw):
    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    road = generate_road("D", 40.0, duration=20.001, dt=0.001, seed=seed, mode="delayed")
    result = run(system, scenario="combined", road=road, duration=20.0, record=(), **kw)
    assert result.status == "ok"
    return result.metrics


@needs_cc
@pytest.mark.slow
def test_mixed_systems_native_controller_in_the_python_car_and_back(fmu_dir, native_dir):
    from cosim.studies.twins import METRICS
    python = _metrics(fmu_dir / "FullVehicle.ssp")
    mixed = [_metrics(fmu_dir / "FullVehicle.ssp",
                      replace={"controller": str(_fmu(native_dir, "SuspensionController"))}),
             _metrics(fmu_dir / "FullVehicleNative.ssp",
                      replace={"controller": str(fmu_dir / "SuspensionController.fmu")})]
    for metrics in mixed:
        for key in METRICS:
            assert abs(metrics[key] - python[key]) <= 0.005 * abs(python[key]), key


@needs_cc
def test_numbers_in_messages_are_written_as_python_writes_them(native_dir, tmp_path):
    """mr_repr (the glue's formatting of numbers in messages) against Python's repr."""
    with zipfile.ZipFile(_fmu(native_dir, "MRDamper")) as z:
        z.extractall(tmp_path)
    src = tmp_path / "sources"
    exe = tmp_path / "repr"
    proc = subprocess.run([find_compiler(), *[f for f in CFLAGS if f != "-fPIC"], "-I", str(src),
                           *map(str, src.glob("*.c")), str(FIXTURES / "repr_main.c"),
                           "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    rng = np.random.default_rng(7)
    values = [0.0, -0.0, 1.0, -1.5, 1800.0, 0.001, 1e-5, 1e-4, 1e16, 1e15, 123456789012345678.0,
              0.1 + 0.2, 5e-324, 1.7976931348623157e308, float("nan"), float("inf"),
              float("-inf"), 100000.0, 2.5e-7, 9.999999999999999e15]
    values += list(rng.standard_normal(300) * 10.0 ** rng.integers(-30, 30, 300))
    values += [float(v) for v in rng.integers(-10**6, 10**6, 50)]
    out = subprocess.run([str(exe)], input="".join(f"{float(v).hex()}\n" for v in values),
                         capture_output=True, text=True).stdout.split("\n")[:-1]
    assert out == [repr(float(v)) for v in values]
