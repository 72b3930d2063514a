"""The master runs systems that have nothing to do with the car.

Two FMUs written for these tests (generic_fixtures/): a ramp source ``u(t) = u0 + r t`` in
Python (pythonfmu) and an integrator ``dy/dt = u`` in C (on the project's FMI glue),
connected ``ramp.u -> integrator.u`` in an SSP written here by hand.

Expected values, analytic: the integrator steps exactly for an input held over the step,
``y_{k+1} = y_k + h u``. With Jacobi it holds ``u(t_k)``, so ``y(t) = y0 + u0 t +
r t (t - h) / 2`` (the left Riemann sum of the ramp); with Gauss-Seidel in the order ramp,
integrator it gets ``u(t_{k+1})``, so ``y(t) = y0 + u0 t + r t (t + h) / 2``; both tend to
the continuous ``y0 + u0 t + r t^2 / 2`` as ``h r t / 2``.
"""
import json
import shutil
import subprocess
import sys
import uuid
import zipfile
from pathlib import Path

import numpy as np
import pytest

FIXTURES = Path(__file__).with_name("generic_fixtures")
U0, R, Y0 = 0.5, 2.0, 1.0

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="RampIntegrator">
  <ssd:System name="RampIntegrator">
    <ssd:Elements>
      <ssd:Component name="ramp" type="application/x-fmu-sharedlibrary" source="resources/Ramp.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="integrator" type="application/x-fmu-sharedlibrary" source="resources/Integrator.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    {connections}
  </ssd:System>
</ssd:SystemStructureDescription>
"""
CONNECTED = '<ssd:Connections><ssd:Connection startElement="ramp" startConnector="u" ' \
            'endElement="integrator" endConnector="u"/></ssd:Connections>'
SSV = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="slope">
  <ssv:Parameters>
    <ssv:Parameter name="ramp.u0"><ssv:Real value="{U0}"/></ssv:Parameter>
    <ssv:Parameter name="ramp.r"><ssv:Real value="{R}"/></ssv:Parameter>
    <ssv:Parameter name="integrator.y0"><ssv:Real value="{Y0}"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def build_integrator(out: Path) -> Path:
    """The C FMU: the fixture's model on the shared glue, compiled here."""
    from cosim.build import fmi_glue
    from cosim.build.native import (GLUE_FILES, compile_shared_library, find_compiler,
                                    platform_folder, variables_header)
    compiler = find_compiler()
    if compiler is None:
        pytest.skip("no C compiler (the native twins' tests fail loudly then)")
    guid = "{%s}" % uuid.uuid4()
    xml = (FIXTURES / "Integrator.xml").read_text().replace("{GUID}", guid).encode()
    stage = out / "integrator_build"
    src = stage / "sources"
    src.mkdir(parents=True)
    for name in GLUE_FILES:
        shutil.copy(Path(fmi_glue.SOURCE_DIR) / name, src / name)
    shutil.copy(FIXTURES / "integrator.c", src / "integrator.c")
    (src / "mr_variables.h").write_text(variables_header(xml, guid))
    folder, suffix = platform_folder()
    library = stage / f"Integrator{suffix}"
    compile_shared_library(compiler, src, library)
    fmu = out / "Integrator.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", xml)
        z.write(library, f"binaries/{folder}/{library.name}")
    return fmu


def write_ssp(path: Path, ramp: Path, integrator: Path, connections: str = CONNECTED) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", SSD.format(connections=connections))
        z.writestr("resources/slope.ssv", SSV)
        z.write(ramp, "resources/Ramp.fmu")
        z.write(integrator, "resources/Integrator.fmu")
    return path


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    from pythonfmu import FmuBuilder
    out = tmp_path_factory.mktemp("generic")
    ramp = Path(FmuBuilder.build_FMU(FIXTURES / "ramp.py", dest=out))
    return ramp, build_integrator(out)


@pytest.fixture(scope="module")
def ssp(fmus, tmp_path_factory):
    return write_ssp(tmp_path_factory.mktemp("generic_ssp") / "RampIntegrator.ssp", *fmus)


def analytic(t, h, algorithm):
    sign = -1.0 if algorithm == "jacobi" else 1.0
    return Y0 + U0 * t + R * t * (t + sign * h) / 2


@pytest.mark.fmu
@pytest.mark.native
@pytest.mark.parametrize("core", ["c", "python"])
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_ramp_into_integrator_gives_the_analytic_sum(ssp, algorithm, core):
    from cosim.engine.core import compiled_core
    from cosim.engine.execution import simulate
    if core == "c" and compiled_core() is None:
        pytest.skip("the C loop is not installed")
    h = 0.01
    result = simulate(ssp, duration=1.0, step=h, scenario="slope", algorithm=algorithm,
                      core=core)
    data = result.data()
    # every output recorded by default, nothing of the car
    assert list(data) == ["time", "ramp.u", "integrator.y"]
    assert result.metrics == {}
    t = data["time"]
    np.testing.assert_allclose(data["ramp.u"], U0 + R * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["integrator.y"], analytic(t, h, algorithm), rtol=0,
                               atol=1e-12)
    assert result.units["integrator.y"] == "m"


@pytest.mark.fmu
@pytest.mark.native
def test_the_result_tends_to_the_continuous_solution_as_h_r_t_over_2(ssp):
    from cosim.engine.execution import simulate
    for h in (0.1, 0.01, 0.001):
        y = simulate(ssp, duration=1.0, step=h, scenario="slope",
                     algorithm="jacobi").data()["integrator.y"][-1]
        assert y - (Y0 + U0 + R / 2) == pytest.approx(-h * R / 2, abs=1e-10)


@pytest.mark.fmu
@pytest.mark.native
def test_overrides_and_the_fmus_own_defaults(ssp):
    from cosim.engine.execution import simulate
    # no parameter set: the FMUs' own start values (u0 = 0, r = 1, y0 = 0)
    y = simulate(ssp, duration=1.0, step=0.5, algorithm="jacobi").data()["integrator.y"]
    assert list(y) == [0.0, 0.0, 0.25]  # 0.5 * u(0) = 0, then + 0.5 * u(0.5) = 0.25
    y = simulate(ssp, duration=1.0, step=0.5, algorithm="jacobi", scenario="slope",
                 parameters={"integrator.y0": -1.0}).data()["integrator.y"]
    assert list(y) == [-1.0, -1.0 + 0.5 * U0, -1.0 + 0.5 * U0 + 0.5 * (U0 + R * 0.5)]


@pytest.mark.fmu
@pytest.mark.native
def test_an_unconnected_input_keeps_its_start_value_and_is_listed(fmus, tmp_path):
    # FMI 2.0 and SSP 1.0 let an input stay unconnected: it keeps its start value (u = 0 in
    # Integrator.xml), so dy/dt = 0 and y stays at y0 while the ramp runs on
    from cosim.engine.execution import simulate
    free = write_ssp(tmp_path / "dangling.ssp", *fmus, connections="")
    result = simulate(free, duration=0.1, step=0.01, scenario="slope", out_dir=tmp_path / "o")
    data = result.data()
    assert result.status == "ok"
    assert np.all(data["integrator.y"] == Y0)
    np.testing.assert_allclose(data["ramp.u"], U0 + R * data["time"], rtol=0, atol=1e-9)
    assert result.settings.unconnected_inputs == {"integrator.u": 0.0}
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["settings"]["unconnected_inputs"] == {"integrator.u": 0.0}
    assert summary["settings"]["values_set"] == {"ramp.u0": U0, "ramp.r": R,
                                                 "integrator.y0": Y0}


@pytest.mark.fmu
@pytest.mark.native
@pytest.mark.subprocess
def test_mr_cosim_run_takes_any_system(ssp, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", "--system", str(ssp),
                           "--scenario", "slope", "--algorithm", "jacobi", "--duration", "1",
                           "--step", "0.01", "--out", str(out), "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["status"] == "ok" and summary["metrics"] == {}
    from fmpy.util import read_csv
    rows = read_csv(out / "timeseries.csv")
    assert rows.dtype.names == ("time", "ramp.u", "integrator.y")
    np.testing.assert_allclose(rows["integrator.y"], analytic(rows["time"], 0.01, "jacobi"),
                               rtol=0, atol=1e-9)  # the CSV holds 10 significant digits
    assert not (out / "signals.png").exists()  # the car's figure is the car's


@pytest.mark.fmu
@pytest.mark.native
@pytest.mark.subprocess
def test_run_refuses_the_options_of_the_other_kind_of_system(ssp, system_ssp, tmp_path):
    # --road-csv for a system that is not the car, --input for the car: named, exit 2,
    # never silently ignored
    def run(*args):
        return subprocess.run([sys.executable, "-m", "cosim.cli", "run", "--duration", "0.1",
                               "--no-plot", *map(str, args)],
                              capture_output=True, text=True, timeout=300)
    proc = run("--system", ssp, "--road-csv", tmp_path / "road.csv", "--out", tmp_path / "a")
    assert proc.returncode == 2 and "is not the car" in proc.stderr and \
        "--input CSV" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    proc = run("--system", system_ssp, "--input", tmp_path / "x.csv", "--out", tmp_path / "b")
    assert proc.returncode == 2 and "is the car" in proc.stderr and \
        "Traceback" not in proc.stderr, proc.stderr
