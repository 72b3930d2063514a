"""The FMUs written as a third party writes them (foreign_fmus.py), each alone in fmpy,
against the closed-form semantics they are written to (the table at the top of
foreign_fixtures/typed_echo.c and the docstrings of typed_source_fmu.py and typed_sink_fmu.py)
and against the FMI 2.0.4 standard (sections named beside the checks). Expected values are
worked out by hand from those definitions, never read from the FMUs."""
import math
import shutil
import subprocess

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Discard, fmi2Error, fmi2LastSuccessfulTime, fmi2Terminated
from fmpy.validation import validate_fmu

from fmu_helpers import Instance
from foreign_fmus import ECHO_SOURCE, build_typed_echo, compile_typed_echo

pytestmark = pytest.mark.fmu

# TypedEcho.xml: value references per type
R = {"u": 0, "bias": 1, "gain": 2, "stop_time": 3, "y": 4, "v": 5, "w": 6}
I = {"n_in": 0, "n_out": 1, "steps": 2, "mode_in": 3, "mode_out": 4}
B = {"b_in": 0, "b_out": 1}
S = {"s_in": 0, "s_out": 1}


@pytest.fixture
def echo(typed_echo_fmu):
    inst = Instance(typed_echo_fmu, name="echo")
    yield inst
    inst.slave.freeInstance()
    inst._callbacks.close()
    shutil.rmtree(inst.unzip, ignore_errors=True)


def _outputs(slave):
    """Every output of TypedEcho, by name."""
    y, w = slave.getReal([R["y"], R["w"]])
    n_out, steps, mode_out = slave.getInteger([I["n_out"], I["steps"], I["mode_out"]])
    (b_out,) = slave.getBoolean([B["b_out"]])
    (s_out,) = slave.getString([S["s_out"]])
    return {"y": y, "w": w, "n_out": n_out, "steps": steps, "mode_out": mode_out,
            "b_out": bool(b_out), "s_out": s_out.decode()}


def _start(slave, start=0.0, **parameters):
    slave.setupExperiment(startTime=start)
    for name, value in parameters.items():
        slave.setReal([R[name]], [value])
    slave.enterInitializationMode()
    slave.exitInitializationMode()


def _errors(inst):
    return [m for status, m in inst.messages if status == fmi2Error]


# ------------------------------------------------------------------------------ TypedEcho


def test_typed_echo_is_clean_for_fmpy_and_compiles_with_every_warning_as_an_error(
        typed_echo_fmu, tmp_path):
    assert validate_fmu(str(typed_echo_fmu)) == []
    # the fixture was built with foreign_fmus.C_FLAGS (-std=c99 -Wall -Wextra -pedantic
    # -Werror); two more warnings on top, still as errors: the build succeeding is the check
    compile_typed_echo(tmp_path / "again.so", extra_flags=["-Wshadow", "-Wstrict-prototypes"])
    text = ECHO_SOURCE.read_text()
    includes = {line.split()[1] for line in text.splitlines() if line.startswith("#include")}
    # nothing of the project: the C library and the standard FMI 2.0 header only
    assert includes == {"<stdarg.h>", "<stdio.h>", "<string.h>", '"fmi2Functions.h"'}


def test_typed_echo_declares_the_types_units_and_structure_it_is_written_to(typed_echo_fmu):
    md = read_model_description(str(typed_echo_fmu))
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.modelExchange is None
    by_name = {v.name: v for v in md.modelVariables}
    expected = {"u": ("Real", 0, "input", "m"), "bias": ("Real", 1, "input", "m"),
                "gain": ("Real", 2, "parameter", None), "stop_time": ("Real", 3, "parameter", "s"),
                "y": ("Real", 4, "output", "m"), "v": ("Real", 5, "input", None),
                "w": ("Real", 6, "output", None), "n_in": ("Integer", 0, "input", None),
                "n_out": ("Integer", 1, "output", None), "steps": ("Integer", 2, "output", None),
                "b_in": ("Boolean", 0, "input", None), "b_out": ("Boolean", 1, "output", None),
                "s_in": ("String", 0, "input", None), "s_out": ("String", 1, "output", None),
                "mode_in": ("Enumeration", 3, "input", None),
                "mode_out": ("Enumeration", 4, "output", None)}
    assert set(by_name) == set(expected)
    for name, (type_, vr, causality, unit) in expected.items():
        v = by_name[name]
        assert (v.type, v.valueReference, v.causality, v.unit) == (type_, vr, causality, unit)
    assert [u.name for u in md.unitDefinitions] == ["m", "s"]
    assert [(i.name, i.value) for i in by_name["mode_in"].declaredType.items] == [
        ("off", "1"), ("on", "2"), ("boost", "3")]
    # the deliberate parameter in y's InitialUnknowns dependencies (as BouncingBall has)
    initial = {u.variable.name: [d.name for d in u.dependencies] for u in md.initialUnknowns}
    assert initial["y"] == ["u", "bias", "gain"]
    assert {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}["y"] == [
        "u", "bias"]


def test_typed_echo_outputs_follow_the_inputs_at_initialisation_and_after_each_step(echo):
    s = echo.slave
    s.setupExperiment(startTime=0.5)
    s.setReal([R["gain"]], [3.0])
    s.enterInitializationMode()
    s.setReal([R["u"], R["v"]], [1.5, -7.25])
    s.setInteger([I["n_in"], I["mode_in"]], [41, 2])
    s.setBoolean([B["b_in"]], [True])
    s.setString([S["s_in"]], ["abc"])
    s.exitInitializationMode()
    # y = gain*u + bias = 3*1.5 + 0.25; w = v; n_out = 41+1; steps 0; mode_out = ((2-1+0)%3)+1
    assert _outputs(s) == {"y": 4.75, "w": -7.25, "n_out": 42, "steps": 0, "mode_out": 2,
                           "b_out": False, "s_out": "echo:abc"}
    t = 0.5
    for k, h in enumerate([0.1, 0.25, 0.05, 1.0], start=1):   # variable step sizes
        s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
        assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(t, abs=1e-12)
        assert not s.getBooleanStatus(fmi2Terminated)
        # mode_out = ((mode_in - 1 + steps) % 3) + 1 with mode_in = 2: 3, 1, 2, 3
        assert _outputs(s)["steps"] == k
        assert _outputs(s)["mode_out"] == [3, 1, 2, 3][k - 1]
    # direct feedthrough: a new input shows in the outputs without a step
    s.setReal([R["u"], R["bias"], R["v"]], [-2.0, 1.0, 0.125])
    s.setInteger([I["n_in"], I["mode_in"]], [-5, 3])
    s.setBoolean([B["b_in"]], [False])
    s.setString([S["s_in"]], [""])
    # y = 3*(-2) + 1; mode_out = ((3-1+4)%3)+1 = 1
    assert _outputs(s) == {"y": -5.0, "w": 0.125, "n_out": -4, "steps": 4, "mode_out": 1,
                           "b_out": True, "s_out": "echo:"}
    s.terminate()


def test_typed_echo_refuses_what_it_cannot_hold_and_calls_out_of_order(echo):
    s = echo.slave
    with pytest.raises(FMICallException, match="fmi2DoStep.*status 3"):
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)  # not initialised
    assert any("fmi2DoStep: Illegal call sequence" in m for m in _errors(echo))
    _start(s)
    # 255 characters fit (the buffer holds 256 with the NUL), 256 do not
    s.setString([S["s_in"]], ["x" * 255])
    assert _outputs(s)["s_out"] == "echo:" + "x" * 255
    with pytest.raises(FMICallException, match="fmi2SetString"):
        s.setString([S["s_in"]], ["z" * 256])
    assert any("at most 255 characters but the value has 256" in m for m in _errors(echo))
    assert _outputs(s)["s_out"] == "echo:" + "x" * 255       # the refused value is not taken
    with pytest.raises(FMICallException, match="fmi2SetInteger"):
        s.setInteger([I["mode_in"]], [4])                       # Mode has 1, 2, 3
    with pytest.raises(FMICallException, match="fmi2SetReal"):
        s.setReal([R["gain"]], [5.0])                           # fixed after initialisation
    assert any("gain is a fixed parameter" in m for m in _errors(echo))
    with pytest.raises(FMICallException, match="fmi2SetReal"):
        s.setReal([R["y"]], [1.0])                              # an output
    with pytest.raises(FMICallException, match="fmi2DoStep"):
        s.doStep(currentCommunicationPoint=0.3, communicationStepSize=0.1)  # time is 0
    assert any("must be the time reached, 0, but was 0.29" in m for m in _errors(echo))
    with pytest.raises(FMICallException, match="fmi2DoStep"):
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.0)
    assert _outputs(s) == {"y": 0.25, "w": 0.0, "n_out": 1, "steps": 0, "mode_out": 1,
                           "b_out": True, "s_out": "echo:" + "x" * 255}
    s.terminate()
    with pytest.raises(FMICallException, match="fmi2Terminate"):
        s.terminate()


def test_typed_echo_terminates_itself_at_stop_time(echo):
    s = echo.slave
    _start(s, stop_time=0.3)
    t = 0.0
    for _ in range(3):                        # steps from 0, 0.1, 0.2: all below 0.3 - 1e-9
        s.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
        t += 0.1
    with pytest.raises(FMICallException) as raised:   # from t = 0.30000000000000004
        s.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
    assert raised.value.status == fmi2Discard
    assert s.getBooleanStatus(fmi2Terminated)
    assert s.getRealStatus(fmi2LastSuccessfulTime) == t
    assert _outputs(s)["steps"] == 3            # the discarded step did not step
    with pytest.raises(FMICallException):       # no step after the discard
        s.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
    s.terminate()


def test_fmpy_simulation_ends_where_typed_echo_stops(tmp_path):
    """stop_time from a compile-time define (ECHO_STOP_TIME) and the start value in the XML:
    fmpy's simulate_fmu stops at the fmi2Discard with fmi2Terminated (fmpy 0.3.32
    simulation.py) at the last successful time."""
    fmu = build_typed_echo(tmp_path, stop_time=0.5, name="TypedEchoStop")
    md = read_model_description(str(fmu))
    assert {v.name: v.start for v in md.modelVariables}["stop_time"] == "0.5"
    result = simulate_fmu(str(fmu), stop_time=2.0, step_size=0.1, output_interval=0.1,
                          output=["steps", "y"])
    # steps from t = 0, 0.1, ..., 0.4 succeed (5 steps); the step from 0.5 - 1e-16 is refused
    assert result["time"][-1] == pytest.approx(0.5, abs=1e-12)
    assert result["steps"][-1] == 5
    assert np.all(result["y"] == 0.25)          # gain*0 + bias, bias unconnected


def test_typed_echo_state_round_trip_in_memory_and_serialised(echo, typed_echo_fmu):
    s = echo.slave
    _start(s, gain=-1.5)
    s.setString([S["s_in"]], ["saved"])
    s.setInteger([I["mode_in"]], [3])
    t = 0.0
    for _ in range(2):
        s.doStep(currentCommunicationPoint=t, communicationStepSize=0.2)
        t += 0.2
    s.setReal([R["u"]], [2.0])
    saved_outputs = _outputs(s)
    # y = -1.5*2 + 0.25; mode_out = ((3-1+2)%3)+1 = 2
    assert saved_outputs == {"y": -2.75, "w": 0.0, "n_out": 1, "steps": 2, "mode_out": 2,
                             "b_out": True, "s_out": "echo:saved"}
    state = s.getFMUstate()
    serialised = s.serializeFMUstate(state)
    # move on: other inputs, two more steps
    s.setReal([R["u"]], [10.0])
    s.setString([S["s_in"]], ["later"])
    s.doStep(currentCommunicationPoint=t, communicationStepSize=0.3)
    s.doStep(currentCommunicationPoint=t + 0.3, communicationStepSize=0.3)
    assert _outputs(s)["steps"] == 4
    s.setFMUstate(state)
    assert _outputs(s) == saved_outputs
    assert s.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.4, abs=1e-15)
    with pytest.raises(FMICallException):                 # time is back at 0.4, not 1.0
        s.doStep(currentCommunicationPoint=t + 0.6, communicationStepSize=0.1)
    s.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
    assert _outputs(s)["steps"] == 3
    s.freeFMUstate(state)

    # the serialised bytes restore the same state into a second instance
    other = Instance(typed_echo_fmu, name="other")
    try:
        _start(other.slave)
        restored = other.slave.deSerializeFMUstate(serialised)
        other.slave.setFMUstate(restored)
        assert _outputs(other.slave) == saved_outputs
        other.slave.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
        assert _outputs(other.slave)["steps"] == 3
        other.slave.freeFMUstate(restored)
        with pytest.raises(FMICallException, match="fmi2DeSerializeFMUstate"):
            other.slave.deSerializeFMUstate(bytes(len(serialised)))   # zeros: no magic
    finally:
        other.close()


def test_typed_echo_state_taken_before_a_discard_undoes_the_termination(echo):
    s = echo.slave
    _start(s, stop_time=0.1)
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    state = s.getFMUstate()
    with pytest.raises(FMICallException):
        s.doStep(currentCommunicationPoint=0.1, communicationStepSize=0.1)
    assert s.getBooleanStatus(fmi2Terminated)
    s.setFMUstate(state)
    assert not s.getBooleanStatus(fmi2Terminated)
    assert _outputs(s)["steps"] == 1
    s.freeFMUstate(state)


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_typed_echo_is_clean_under_valgrind(tmp_path):
    """A C host (foreign_fixtures/echo_host.c) drives every function of TypedEcho under
    valgrind memcheck: no invalid access, no leak."""
    from cosim.build.native import find_compiler
    from cosim.build import fmi_glue
    compiler = find_compiler()
    library = compile_typed_echo(tmp_path / "TypedEcho.so", extra_flags=["-g", "-O0"])
    host = tmp_path / "echo_host"
    subprocess.run([compiler, "-std=c99", "-g", "-Wall", "-Wextra", "-pedantic", "-Werror",
                    f"-I{fmi_glue.SOURCE_DIR}", str(ECHO_SOURCE.parent / "echo_host.c"),
                    str(library), f"-Wl,-rpath,{tmp_path}", "-o", str(host)],
                   check=True, capture_output=True)
    run = subprocess.run(["valgrind", "--error-exitcode=99", "--leak-check=full",
                          "--errors-for-leak-kinds=definite,indirect", str(host)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "echo_host: all checks passed" in run.stdout
    assert "ERROR SUMMARY: 0 errors" in run.stderr


# ------------------------------------------------------------------ plain pythonfmu FMUs


def test_plain_pythonfmu_fmus_have_only_the_known_initial_unknowns_complaint(
        python_foreign_fmus):
    # pythonfmu 0.7.0 writes no <InitialUnknowns> (established by running it); fmpy's
    # validator says so for the outputs, and nothing else is wrong with these two
    expected = {"TypedSource": "{count, label, odd, ramp, x_mm}",
                "TypedSink": "{flips, r_copy, sum_n, text_len}"}
    for name, fmu in python_foreign_fmus.items():
        assert validate_fmu(str(fmu)) == [
            "ModelStructure/InitialUnknowns does not contain the expected set of variables. "
            f"Expected {expected[name]} but was {{}}."]
        md = read_model_description(str(fmu))
        assert all(v.unit is None for v in md.modelVariables)   # plain pythonfmu: no units
        assert md.unitDefinitions == []


def test_typed_source_counts_its_steps_in_four_types(python_foreign_fmus):
    fmu = python_foreign_fmus["TypedSource"]
    result = simulate_fmu(str(fmu), stop_time=0.5, step_size=0.1, output_interval=0.1,
                          start_values={"rate": 2.5},
                          output=["count", "odd", "x_mm", "ramp"])
    k = np.arange(6)
    assert list(result["count"]) == list(k)
    assert list(result["odd"]) == [bool(i % 2) for i in k]
    # x_mm = rate*t at the end of each step; the FMU adds the step size to the time fmpy gives
    np.testing.assert_allclose(result["x_mm"], 2.5 * 0.1 * k, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["ramp"], 0.1 * k, rtol=0, atol=1e-12)

    inst = Instance(fmu, name="source").init()
    try:
        vr = {v.name: v.valueReference for v in inst.md.modelVariables}
        assert inst.slave.getString([vr["label"]]) == [b"k=0"]
        for step in range(3):
            inst.slave.doStep(currentCommunicationPoint=step * 0.2, communicationStepSize=0.2)
        assert inst.slave.getString([vr["label"]]) == [b"k=3"]
        assert inst.slave.getInteger([vr["count"]]) == [3]
        assert inst.slave.getBoolean([vr["odd"]]) == [True]
        # rate's start 1.0: x_mm = 1.0 * 0.6
        assert inst.get("x_mm")[0] == pytest.approx(0.6, abs=1e-12)
    finally:
        inst.close()


def test_typed_sink_sums_counts_and_measures_its_inputs(python_foreign_fmus):
    inst = Instance(python_foreign_fmus["TypedSink"], name="sink").init()
    s = inst.slave
    vr = {v.name: v.valueReference for v in inst.md.modelVariables}
    try:
        assert s.getReal([vr["sum_n"], vr["r_copy"]]) == [0.0, 0.0]
        assert s.getInteger([vr["flips"], vr["text_len"]]) == [0, 0]
        inputs = [(3, True, "ab", 0.5), (-1, False, "", 1.5), (10, True, "héllo", -2.0)]
        for k, (n, flag, text, r) in enumerate(inputs):
            s.setInteger([vr["n"]], [n])
            s.setBoolean([vr["flag"]], [flag])
            s.setString([vr["text"]], [text])
            s.setReal([vr["r"]], [r])
            # text_len follows text without a step; r_copy waits for the step
            assert s.getInteger([vr["text_len"]]) == [len(text)]
            s.doStep(currentCommunicationPoint=0.1 * k, communicationStepSize=0.1)
            assert s.getReal([vr["r_copy"]]) == [r]
        # sum_n = 3 - 1 + 10; flips: the first and the third step
        assert s.getReal([vr["sum_n"]]) == [12.0]
        assert s.getInteger([vr["flips"]]) == [2]
        assert math.isclose(s.getReal([vr["r_copy"]])[0], -2.0)
    finally:
        inst.close()
