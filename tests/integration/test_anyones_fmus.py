"""The master on FMUs we did not write: every FMI 2.0 type on a connection, a unit
conversion, a LinearTransformation, an unconnected input, an inline component binding and an
FMU that ends itself.

The FMUs are written as a third party writes them (foreign_fmus.py): TypedEcho in plain C,
TypedSource and TypedSink in plain pythonfmu. The system, written here by hand:

    source.count (Integer) -> echo.n_in          echo.n_out (Integer) -> sink.n
    source.odd   (Boolean) -> echo.b_in          echo.b_out (Boolean) -> sink.flag
    source.label (String)  -> echo.s_in          echo.s_out (String)  -> sink.text
    source.x_mm  [mm]      -> echo.u [m]         echo.y     [m]       -> sink.r
    source.ramp  -> (LinearTransformation 2 x + 1) -> echo.v
    echo.mode_out (Enumeration) -> echo2.mode_in

echo.bias, echo.mode_in and every other input of echo2 stay unconnected (their start values hold), and
the SSD's inline component bindings set source.rate = 500 mm/s and echo.gain = 3.

Expected values come from a second implementation: `Reference` below restates each FMU's
documented behaviour (the headers of foreign_fixtures/typed_echo.c and the pythonfmu scripts)
in plain Python and steps it with the textbook Gauss-Seidel and Jacobi algorithms.
"""
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

H, DURATION = 0.1, 2.0
RATE, GAIN, BIAS = 500.0, 3.0, 0.25  # [mm/s] (the binding), [1] (the binding), [m] (start)

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="Typed">
  <ssd:System name="Typed">
    <ssd:Elements>
      <ssd:Component name="source" type="application/x-fmu-sharedlibrary" source="resources/TypedSource.fmu">
        <ssd:Connectors>
          <ssd:Connector name="count" kind="output"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="odd" kind="output"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="label" kind="output"><ssc:String/></ssd:Connector>
          <ssd:Connector name="x_mm" kind="output"><ssc:Real unit="mm"/></ssd:Connector>
          <ssd:Connector name="ramp" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="nominal">
                <ssv:Parameters>
                  <ssv:Parameter name="rate"><ssv:Real value="{rate}"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="echo" type="application/x-fmu-sharedlibrary" source="resources/{echo}.fmu">
        <ssd:Connectors>
          <ssd:Connector name="n_in" kind="input"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="b_in" kind="input"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="s_in" kind="input"><ssc:String/></ssd:Connector>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="v" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="n_out" kind="output"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="b_out" kind="output"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="s_out" kind="output"><ssc:String/></ssd:Connector>
          <ssd:Connector name="mode_out" kind="output"><ssc:Enumeration name="Mode"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="nominal">
                <ssv:Parameters>
                  <ssv:Parameter name="gain"><ssv:Real value="{gain}"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="echo2" type="application/x-fmu-sharedlibrary" source="resources/TypedEcho.fmu">
        <ssd:Connectors>
          <ssd:Connector name="mode_in" kind="input"><ssc:Enumeration name="Mode"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="sink" type="application/x-fmu-sharedlibrary" source="resources/TypedSink.fmu">
        <ssd:Connectors>
          <ssd:Connector name="n" kind="input"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="flag" kind="input"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="text" kind="input"><ssc:String/></ssd:Connector>
          <ssd:Connector name="r" kind="input"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="source" startConnector="count" endElement="echo" endConnector="n_in"/>
      <ssd:Connection startElement="source" startConnector="odd" endElement="echo" endConnector="b_in"/>
      <ssd:Connection startElement="source" startConnector="label" endElement="echo" endConnector="s_in"/>
      <ssd:Connection startElement="source" startConnector="x_mm" endElement="echo" endConnector="u"/>
      <ssd:Connection startElement="source" startConnector="ramp" endElement="echo" endConnector="v">
        <ssc:LinearTransformation factor="2.0" offset="1.0"/>
      </ssd:Connection>
      <ssd:Connection startElement="echo" startConnector="mode_out" endElement="echo2" endConnector="mode_in"/>
      <ssd:Connection startElement="echo" startConnector="n_out" endElement="sink" endConnector="n"/>
      <ssd:Connection startElement="echo" startConnector="b_out" endElement="sink" endConnector="flag"/>
      <ssd:Connection startElement="echo" startConnector="s_out" endElement="sink" endConnector="text"/>
      <ssd:Connection startElement="echo" startConnector="y" endElement="sink" endConnector="r"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
    <ssc:Unit name="ms"><ssc:BaseUnit s="1" factor="0.001"/></ssc:Unit>
  </ssd:Units>
</ssd:SystemStructureDescription>
"""


def write_ssp(path, echo, python_fmus, ssd=SSD, extra=None, rate=RATE, gain=GAIN):
    """The SSP archive of ``ssd`` with TypedEcho, the pythonfmu FMUs and ``extra``
    (``{name: .fmu}``) in resources/; ``{echo}`` in the SSD names echo's FMU."""
    extra = dict(extra or {})
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd.format(rate=rate, gain=gain,
                                                     echo=next(iter(extra), "TypedEcho")))
        z.write(echo, "resources/TypedEcho.fmu")
        for name, fmu in {**python_fmus, **extra}.items():
            z.write(fmu, f"resources/{name}.fmu")
    return path


def stopping_ssp(tmp_path, echo, python_fmus):
    """The system with echo replaced by a TypedEcho whose stop_time is 0.75 s."""
    from foreign_fmus import build_typed_echo
    stopper = build_typed_echo(tmp_path / "stop", stop_time=0.75, name="StoppingEcho")
    return write_ssp(tmp_path / "Stop.ssp", echo, python_fmus,
                     extra={"StoppingEcho": stopper})


def edited_ssp(path, echo, python_fmus, old, new):
    assert old in SSD
    return write_ssp(path, echo, python_fmus, ssd=SSD.replace(old, new))


# --------------------------------------------------------------------------- the second model

class Source:
    inputs = ()

    def __init__(self, rate):
        self.rate, self.count, self.t = rate, 0, 0.0

    def outputs(self, _):
        return {"count": self.count, "odd": self.count % 2 == 1, "label": f"k={self.count}",
                "x_mm": self.rate * self.t, "ramp": self.t}

    def step(self, t, h, _):
        self.count += 1
        self.t = t + h


class Echo:
    def __init__(self, gain):
        self.gain, self.steps = gain, 0
        self.start = {"u": 0.0, "bias": BIAS, "v": 0.0, "n_in": 0, "b_in": False,
                      "s_in": "none", "mode_in": 1}

    def outputs(self, inputs):
        i = {**self.start, **inputs}
        return {"y": self.gain * i["u"] + i["bias"], "w": i["v"], "n_out": i["n_in"] + 1,
                "steps": self.steps, "b_out": not i["b_in"], "s_out": "echo:" + i["s_in"],
                "mode_out": ((i["mode_in"] - 1 + self.steps) % 3) + 1}

    def step(self, t, h, inputs):
        self.steps += 1


class Sink:
    def __init__(self):
        self.sum_n, self.flips, self.r_copy, self.text = 0.0, 0, 0.0, ""

    def outputs(self, inputs):
        return {"sum_n": self.sum_n, "flips": self.flips, "text_len": len(inputs.get("text", "")),
                "r_copy": self.r_copy}

    def step(self, t, h, inputs):
        self.sum_n += inputs["n"]
        self.flips += bool(inputs["flag"])
        self.r_copy = inputs["r"]


# (source, output) -> [(target, input, map)]
WIRES = [("source", "count", "echo", "n_in", None), ("source", "odd", "echo", "b_in", None),
         ("source", "label", "echo", "s_in", None),
         ("source", "x_mm", "echo", "u", lambda x: x * 0.001),
         ("source", "ramp", "echo", "v", lambda x: 2.0 * x + 1.0),
         ("echo", "mode_out", "echo2", "mode_in", None), ("echo", "n_out", "sink", "n", None),
         ("echo", "b_out", "sink", "flag", None), ("echo", "s_out", "sink", "text", None),
         ("echo", "y", "sink", "r", None)]


def reference(order, algorithm, n_steps, rate=RATE, gain=GAIN):
    """The recorded rows ``{"comp.var": [values at t_0 .. t_n]}`` of the textbook
    algorithms on the restated FMUs: Gauss-Seidel sets each slave's inputs from the newest
    outputs in ``order``; Jacobi from the outputs of t_k."""
    comps = {"source": Source(rate), "echo": Echo(gain), "echo2": Echo(2.0), "sink": Sink()}
    outs = {n: {} for n in comps}
    ins = {n: {} for n in comps}

    def inputs_of(name):
        got = {}
        for a, y, b, u, f in WIRES:
            if b == name and y in outs[a]:
                got[u] = f(outs[a][y]) if f else outs[a][y]
        return got

    for _ in range(len(comps) + 1):  # initialisation: propagate in order until settled
        for n in order:
            ins[n] = inputs_of(n)
            outs[n] = comps[n].outputs(ins[n])
    rows = {f"{n}.{k}": [v] for n in comps for k, v in outs[n].items()}
    for k in range(n_steps):
        t = k * H
        if algorithm == "gauss-seidel":
            for n in order:
                ins[n] = inputs_of(n)
                comps[n].step(t, H, ins[n])
                outs[n] = comps[n].outputs(ins[n])
        else:
            ins = {n: inputs_of(n) for n in comps}
            for n in order:
                comps[n].step(t, H, ins[n])
            outs = {n: comps[n].outputs(ins[n]) for n in comps}
        for n in comps:
            for key, v in outs[n].items():
                rows[f"{n}.{key}"].append(v)
    return rows


# --------------------------------------------------------------------------- the tests

@pytest.fixture(scope="module")
def typed_ssp(typed_echo_fmu, python_foreign_fmus, tmp_path_factory):
    return write_ssp(tmp_path_factory.mktemp("typed") / "Typed.ssp", typed_echo_fmu,
                     python_foreign_fmus)


def _compare(result, order, algorithm):
    data = result.data()
    want = reference(order, algorithm, round(DURATION / H))
    numeric = [k for k, v in want.items() if not isinstance(v[0], str)]
    assert set(numeric) <= set(data), sorted(set(numeric) - set(data))
    for name in numeric:
        np.testing.assert_allclose(data[name], np.asarray(want[name], dtype=float), rtol=0,
                                   atol=1e-12, err_msg=name)
    return data, want


@pytest.mark.fmu
@pytest.mark.parametrize("core", ["c", "python"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_every_type_unit_and_transformation_reaches_its_input(typed_ssp, algorithm, core,
                                                              tmp_path):
    from cosim.engine.core import compiled_core
    from cosim.engine.execution import simulate
    if core == "c" and compiled_core() is None:
        pytest.skip("the C loop is not installed")
    result = simulate(typed_ssp, duration=DURATION, step=H, algorithm=algorithm, core=core,
                      out_dir=tmp_path / "run")
    assert result.status == "ok" and result.loop == core
    # the order from direct feedthrough: echo after source, echo2 and sink after echo
    assert result.settings.order == ("source", "echo", "echo2", "sink")
    assert result.settings.order_from == "feedthrough"
    data, want = _compare(result, result.settings.order, algorithm)
    # spot checks against the closed forms, independent of the restated model
    t = data["time"]
    if algorithm == "gauss-seidel":
        np.testing.assert_allclose(data["echo.y"][1:], GAIN * RATE * 1e-3 * t[1:] + BIAS,
                                   rtol=0, atol=1e-12)  # mm -> m, then gain, plus the bias
        np.testing.assert_allclose(data["echo.w"][1:], 2.0 * t[1:] + 1.0, rtol=0, atol=1e-12)
    # the Strings went through: len("echo:k=<count>") reached the sink
    assert data["sink.text_len"][-1] == len(want["echo.s_out"][-1]) > len("echo:k=")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["settings"]["scenario"] == "nominal"  # the inline bindings, by default
    assert summary["settings"]["values_set"] == {"source.rate": RATE, "echo.gain": GAIN}
    assert summary["settings"]["unconnected_inputs"]["echo.bias"] == BIAS
    assert set(summary["settings"]["unconnected_inputs"]) == {
        "echo.bias", "echo.mode_in", "echo2.u", "echo2.bias", "echo2.v", "echo2.n_in", "echo2.b_in",
        "echo2.s_in"}


@pytest.mark.fmu
def test_the_loops_agree_bit_for_bit_on_typed_systems(typed_ssp):
    from cosim.engine.core import compiled_core
    from cosim.engine.execution import simulate
    if compiled_core() is None:
        pytest.skip("the C loop is not installed")
    for algorithm in ("gauss-seidel", "jacobi"):
        c, py = (simulate(typed_ssp, duration=DURATION, step=H, algorithm=algorithm,
                          core=core).data() for core in ("c", "python"))
        for name in c:
            assert np.array_equal(c[name], py[name]), name


@pytest.mark.fmu
def test_an_inline_binding_changes_the_result_and_none_applies_no_set(typed_ssp):
    from cosim.engine.execution import simulate
    default = simulate(typed_ssp, duration=DURATION, step=H)
    none = simulate(typed_ssp, duration=DURATION, step=H, scenario="none")
    assert none.settings.scenario is None and none.settings.values_set == {}
    # the FMUs' own values: rate 1 mm/s, gain 2
    t = none.data()["time"]
    np.testing.assert_allclose(none.data()["echo.y"][1:], 2.0 * 1.0e-3 * t[1:] + BIAS,
                               rtol=0, atol=1e-12)
    assert default.data()["echo.y"][-1] != none.data()["echo.y"][-1]
    over = simulate(typed_ssp, duration=DURATION, step=H, parameters={"echo.gain": 4.0})
    np.testing.assert_allclose(over.data()["echo.y"][1:], 4.0 * RATE * 1e-3 * t[1:] + BIAS,
                               rtol=0, atol=1e-12)  # an override on top of the default set
    assert over.settings.values_set == {"source.rate": RATE, "echo.gain": 4.0}


@pytest.mark.fmu
@pytest.mark.parametrize("core", ["c", "python"])
def test_an_fmu_that_ends_itself_ends_the_run_cleanly(typed_echo_fmu, python_foreign_fmus,
                                                      tmp_path, core):
    from cosim.engine.core import compiled_core
    from cosim.engine.execution import simulate
    if core == "c" and compiled_core() is None:
        pytest.skip("the C loop is not installed")
    ssp = stopping_ssp(tmp_path, typed_echo_fmu, python_foreign_fmus)
    result = simulate(ssp, duration=DURATION, step=H, core=core, out_dir=tmp_path / "run")
    # fmi2DoStep(t >= 0.75) is refused: the last step done is 0.7 -> 0.8
    assert result.status == "terminated" and result.error is None
    assert result.ended_by["instance"] == "echo"
    assert result.ended_by["time"] == pytest.approx(0.8)
    assert result.time_reached == pytest.approx(0.8)
    assert result.n_steps == 8
    data = result.data()
    np.testing.assert_allclose(data["time"], np.arange(9) * H, rtol=0, atol=1e-12)
    assert list(data["echo.steps"]) == list(range(9))
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "terminated" and summary["ended_by"]["instance"] == "echo"


@pytest.mark.fmu
@pytest.mark.subprocess
def test_mr_cosim_run_ends_with_0_on_a_self_termination(typed_echo_fmu, python_foreign_fmus,
                                                        tmp_path):
    ssp = stopping_ssp(tmp_path, typed_echo_fmu, python_foreign_fmus)
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", "--system", str(ssp),
                           "--duration", "2", "--step", "0.1", "--out", str(tmp_path / "o"),
                           "--set", "echo.gain=4"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    # typed: the number 4.0, not the text "4" of --set; on top of the default (inline) set
    assert summary["settings"]["parameters"] == {"echo.gain": 4.0}
    assert summary["settings"]["values_set"] == {"source.rate": RATE, "echo.gain": 4.0}
    assert summary["settings"]["scenario"] == "nominal"
    assert "echo ended the simulation at t=0.8 s" in proc.stderr
    assert "keep their start values: echo.bias = 0.25" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.fmu
def test_a_connection_between_two_types_is_refused_before_loading(typed_echo_fmu,
                                                                 python_foreign_fmus, tmp_path):
    from cosim.engine.execution import simulate
    from cosim.errors import SystemDescriptionError
    bad = SSD.replace('startConnector="count" endElement="echo" endConnector="n_in"',
                      'startConnector="count" endElement="echo" endConnector="b_in"')
    bad = bad.replace('<ssd:Connection startElement="source" startConnector="odd" '
                      'endElement="echo" endConnector="b_in"/>', "")
    path = write_ssp(tmp_path / "bad.ssp", typed_echo_fmu, python_foreign_fmus, ssd=bad)
    with pytest.raises(SystemDescriptionError, match=r"echo\.b_in: Variable types differ: "
                                                     r"source\.count is Integer, echo\.b_in is "
                                                     r"Boolean"):
        simulate(path, duration=0.2, step=H)


@pytest.mark.fmu
@pytest.mark.parametrize("replace, message", [
    # milliseconds into metres: different dimensions
    (('<ssc:Real unit="mm"/>', '<ssc:Real unit="ms"/>'),
     r"echo\.u: units of different dimensions: source\.x_mm is in ms \(s\), echo\.u in m "
     r"\(m\)"),
    # a unit nobody defines
    (('<ssc:Real unit="mm"/>', '<ssc:Real unit="furlong"/>'),
     r"cannot convert source\.x_mm \[furlong\] into echo\.u \[m\]: unit 'furlong' has no "
     r"definition"),
    # a LinearTransformation on an Integer connection
    (('endElement="echo" endConnector="n_in"/>',
      'endElement="echo" endConnector="n_in"><ssc:LinearTransformation factor="2"/>'
      '</ssd:Connection>'),
     r"echo\.n_in: a LinearTransformation applies to Real connections; this one is Integer"),
    # a mapping transformation: named with its element
    (('<ssc:LinearTransformation factor="2.0" offset="1.0"/>',
      '<ssc:IntegerMappingTransformation><ssc:MapEntry source="1" target="2"/>'
      '</ssc:IntegerMappingTransformation>'),
     r"echo\.v: connection transformation IntegerMappingTransformation is not supported"),
])
def test_what_cannot_be_converted_is_refused_by_name(typed_echo_fmu, python_foreign_fmus,
                                                     tmp_path, replace, message):
    from cosim.engine.execution import simulate
    from cosim.errors import SystemDescriptionError
    path = edited_ssp(tmp_path / "bad.ssp", typed_echo_fmu, python_foreign_fmus, *replace)
    with pytest.raises(SystemDescriptionError, match=message):
        simulate(path, duration=0.2, step=H)


@pytest.mark.fmu
def test_a_recorded_input_is_recorded_after_its_map(typed_ssp):
    from cosim.engine.execution import simulate
    result = simulate(typed_ssp, duration=DURATION, step=H,
                      record=["source.ramp", "echo.v", "source.x_mm", "echo.u"])
    data = result.data()
    np.testing.assert_allclose(data["echo.v"], 2.0 * data["source.ramp"] + 1.0, rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(data["echo.u"], data["source.x_mm"] * 1e-3, rtol=0, atol=1e-15)
    assert result.units["echo.u"] == "m"


# --------------------------------------------------------------------------- libcosim

def _without_enumerations(ssd):
    """The SSD as libcosimpy 0.0.6 reads it: it ignores FMI Enumeration variables and aborts
    the process on an ``ssc:Enumeration`` connector, so the Enumeration connection and its
    connectors are left out."""
    import re
    lines = [line for line in ssd.splitlines(keepends=True)
             if "Enumeration" not in line and "mode_out" not in line]
    return re.sub(r"<ssd:Connectors>\s*</ssd:Connectors>", "", "".join(lines))


@pytest.mark.libcosim
@pytest.mark.fmu
def test_libcosim_gives_our_jacobi_numbers_on_every_type(typed_echo_fmu, python_foreign_fmus,
                                                          tmp_path):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from cosim.engine.execution import simulate
    ssp = write_ssp(tmp_path / "Typed.ssp", typed_echo_fmu, python_foreign_fmus,
                    ssd=_without_enumerations(SSD))
    n = round(DURATION / H)
    ours = simulate(ssp, duration=DURATION, step=H, algorithm="jacobi",
                    record=["echo.y", "echo.w", "echo.n_out", "echo.b_out", "sink.sum_n",
                            "sink.flips", "sink.text_len", "sink.r_copy"]).data()
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=round(H * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    from libcosimpy.CosimEnums import CosimVariableType as T
    read = {T.REAL.value: obs.last_real_values, T.INTEGER.value: obs.last_integer_values,
            T.BOOLEAN.value: obs.last_boolean_values}
    plan = []
    for name in ours:
        if name == "time":
            continue
        element, variable = name.split(".")
        index = ex.slave_index_from_instance_name(element)
        ref, kind = next((v.reference, v.type) for v in ex.slave_variables(index)
                         if v.name.decode() == variable)
        plan.append((name, index, ref, read[kind]))
    theirs = {name: np.empty(n) for name, *_ in plan}
    for k in range(n):
        assert ex.step()
        for name, index, ref, get in plan:
            theirs[name][k] = float(get(index, [ref])[0])
    for name in theirs:
        # libcosim applies the LinearTransformation and the inline bindings as we do; it
        # converts no units, so what passes the mm -> m connection differs by its factor
        scale = 1e3 if name in ("echo.y", "sink.r_copy") else 1.0
        expect = ours[name][1:]
        if scale != 1.0:  # y = gain * u + bias: libcosim's u is 1000 times ours
            expect = (expect - BIAS) * scale + BIAS
        np.testing.assert_allclose(theirs[name], expect, rtol=1e-12, atol=1e-12, err_msg=name)
