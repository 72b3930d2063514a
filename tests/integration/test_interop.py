"""The self-contained system FullVehicleRoad.ssp (the road as the RoadPlayback FMU) in other
masters: libcosim and fmpy's simulate_ssp against our master in its Jacobi mode.

What the tests establish (1 s of ISO 8608 class D at 40 km/h, seed 1, 1 ms):

* libcosim runs the archive as it stands and reproduces ``run(..., algorithm="jacobi")`` to
  about 1e-12 relative (not bit for bit: libcosim passes each FMU a step size computed as
  the difference of two double times, 0.0010000000000000009 s for most steps, and the
  vehicle discretises its zero-order hold for the step size it is given).
* fmpy's simulate_ssp is the same Jacobi loop but starts every connector at 0 and does not
  exchange values after initialisation, so in the first step the dampers see 0 A instead of
  the controller's command at t0 (1 A at rest); with the damper's current lag the
  difference stays. With the lag off (``time_constant = 0``) its numbers are bit for bit
  ours.
"""
import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.build.python_fmus import build_road_fmu, build_road_system, default_road, road_table_bytes
from cosim.car.road import generate_road
from cosim.car.system import (DEFAULT_SCENARIO, ROAD_FMU_FILE, ROAD_SSP_FILE_NAME,
                       ROAD_SYSTEM_COMPONENTS, ROAD_SYSTEM_CONNECTIONS, SCENARIOS,
                       SYSTEM_COMPONENTS, build_road_system_ssp, project_road_system)
from cosim.engine.ssp import check_system

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "docs" / "libcosim_example.py"
SIMULATE_SSP_EXAMPLE = ROOT / "docs" / "simulate_ssp_example.py"
CORNERS = ("FL", "FR", "RL", "RR")
T = 1.0  # [s] of every comparison run
H = 0.001  # [s] communication step
N = round(T / H)
SIGNALS = (
    tuple(f"vehicle.{n}" for n in ("a_g", "alpha_theta", "alpha_phi", "theta", "phi", "z_g"))
    + tuple(f"vehicle.{k}_{c}" for k in ("defl", "defl_rate", "tyre_load_dyn", "a_us")
            for c in CORNERS)
    + tuple(f"damper_{c}.{k}" for k in ("F", "I_eff") for c in CORNERS)
    + tuple(f"controller.I_cmd_{c}" for c in CORNERS))
NO_LAG = {f"damper_{c}.time_constant": 0.0 for c in CORNERS}


# ----------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def road():
    return generate_road("D", 40.0, duration=T, dt=H, seed=1, mode="delayed")


@pytest.fixture(scope="module")
def road_ssp(fmu_dir, road, tmp_path_factory):
    """FullVehicleRoad.ssp with a 1 s road, next to the session's freshly built FMUs."""
    out = tmp_path_factory.mktemp("road_system")
    road_fmu, _ = build_road_fmu(out, road)
    path, written = build_road_system_ssp(fmu_dir, out / ROAD_SSP_FILE_NAME, road_fmu=road_fmu)
    assert written
    return path


@pytest.fixture(scope="module")
def road_folder(road_ssp, tmp_path_factory):
    folder = tmp_path_factory.mktemp("road_system_unpacked")
    with zipfile.ZipFile(road_ssp) as z:
        z.extractall(folder)
    return folder


def _ours(system_ssp, road, parameters=None):
    from cosim.car.experiment import run
    result = run(system_ssp, scenario="combined", road=road, duration=T, step=H,
                 algorithm="jacobi", record=SIGNALS, parameters=parameters)
    assert result.status == "ok"
    return result.data()


@pytest.fixture(scope="module")
def ours(system_ssp, road):
    """Our master, Jacobi, on FullVehicle.ssp with the same profile at its system inputs."""
    return _ours(system_ssp, road)


@pytest.fixture(scope="module")
def ours_no_lag(system_ssp, road):
    return _ours(system_ssp, road, NO_LAG)


def _fmpy(road_ssp, extra=None):
    """fmpy's simulate_ssp on the archive; row j holds the values at t_{j+1} (its loop
    records after the step but labels the row with the step's start time)."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter

    from cosim.car.system import fmpy_parameter_set
    ps = fmpy_parameter_set(road_ssp, DEFAULT_SCENARIO)
    for name, value in (extra or {}).items():
        ps.parameters.append(Parameter(name=name, type="Real", value=value))
    rows = simulate_ssp(str(road_ssp), stop_time=T, step_size=H, parameter_set=ps)
    assert len(rows) >= N
    return {name: rows[name][:N] for name in SIGNALS}  # t_1 .. t_N


@pytest.fixture(scope="module")
def fmpy_default(road_ssp):
    return _fmpy(road_ssp)


def _agreement(ours, theirs, names, first=1):
    """``{name: (max abs difference, max relative difference, peak)}`` over t_first..t_N;
    the relative difference only where |ours| > 1e-3 * peak (away from zero crossings)."""
    out = {}
    for name in names:
        a = np.asarray(ours[name][first:N + 1])
        b = np.asarray(theirs[name])[first - 1:N]
        diff = np.abs(a - b)
        peak = float(np.max(np.abs(a)))
        big = np.abs(a) > 1e-3 * peak
        rel = float(np.max(diff[big] / np.abs(a[big]))) if np.any(big) else 0.0
        out[name] = (float(np.max(diff)), rel, peak)
    return out


def _assert_agree(ours, theirs, names, rtol, first=1, label=""):
    table = _agreement(ours, theirs, names, first)
    print(f"\n{label}: max abs / max rel difference (rel where |value| > 1e-3 peak)")
    for name, (abs_, rel, peak) in table.items():
        print(f"  {name:28s} {abs_:9.3g} {rel:9.3g}   (peak {peak:.3g})")
    for name in names:
        a = np.asarray(ours[name][first:N + 1])
        b = np.asarray(theirs[name])[first - 1:N]
        peak = float(np.max(np.abs(a)))
        np.testing.assert_allclose(b, a, rtol=rtol, atol=rtol * peak, err_msg=name)
    return table


# ----------------------------------------------------------------------------- the road FMU

def test_the_road_fmu_validates_and_plays_the_profile_back_exactly(road_ssp, road_folder,
                                                                    road):
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu
    fmu = road_folder / "resources" / ROAD_FMU_FILE
    assert validate_fmu(str(fmu)) == []
    tracks = [f"road_{c}" for c in CORNERS]
    on_grid = simulate_fmu(str(fmu), stop_time=T, step_size=H, output_interval=H,
                           output=tracks)
    assert len(on_grid) == N + 1
    got = np.column_stack([on_grid[t] for t in tracks])
    np.testing.assert_array_equal(got, road.tracks)  # every sample, bit for bit
    # off the grid: linear interpolation, exactly RoadProfile.sample
    half = simulate_fmu(str(fmu), stop_time=0.1, step_size=H / 2, output_interval=H / 2,
                        output=tracks)
    want = road.sample(np.arange(len(half)) * (H / 2))
    np.testing.assert_allclose(np.column_stack([half[t] for t in tracks]), want,
                               rtol=1e-12, atol=1e-15)


def test_the_road_fmu_refuses_a_step_past_the_end_of_its_profile(road_folder):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from cosim.engine.fmu import Callbacks
    fmu = road_folder / "resources" / ROAD_FMU_FILE
    md = read_model_description(str(fmu))
    messages = []
    callbacks = Callbacks(lambda name, status, category, text: messages.append((status, text)))
    unzip = extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="road")
    try:
        slave.instantiate(callbacks=callbacks.struct, loggingOn=True)
        slave.setupExperiment(startTime=T - 2 * H)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        vr = [v.valueReference for v in md.modelVariables if v.name == "road_FL"]
        slave.doStep(currentCommunicationPoint=T - 2 * H, communicationStepSize=H)  # fine
        last = slave.getReal(vr)[0]
        with pytest.raises(Exception, match=r"status 2 \(discard\)"):
            slave.doStep(currentCommunicationPoint=T - H, communicationStepSize=2 * H)
        assert any(status == 3 and "after the end of the road profile" in text
                   for status, text in messages), messages
        assert slave.getReal(vr)[0] == last  # the outputs keep their values
        slave.terminate()
    finally:
        slave.freeInstance()
        callbacks.close()
        shutil.rmtree(unzip, ignore_errors=True)


# ----------------------------------------------------------------------------- the archive

def test_the_self_contained_archive_is_valid_ssp_and_checks_clean(road_ssp, road_folder,
                                                                   fmu_dir):
    from fmpy.ssp.ssd import read_ssd, read_ssv
    ssd = read_ssd(str(road_ssp), validate=True)
    system = ssd.system
    assert system.name == "FullVehicleRoad" and system.connectors == []
    assert [(e.name, e.source) for e in system.elements] == [
        (name, f"resources/{fmu}") for name, fmu in ROAD_SYSTEM_COMPONENTS.items()]
    # libcosim's parser needs both ends named on every connection
    assert all(c.startElement and c.endElement for c in system.connections)
    assert [(c.startElement, c.startConnector, c.endElement, c.endConnector)
            for c in system.connections] == [
        (c.start_element, c.start_connector, c.end_element, c.end_connector)
        for c in ROAD_SYSTEM_CONNECTIONS]
    # the default scenario bound per component (libcosim ignores system-level bindings)
    convert = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}
    bound = {}
    for element in system.elements:
        for binding in element.parameterBindings:
            for ps in binding.parameterValues:
                assert ps.name == DEFAULT_SCENARIO
                bound.update({(element.name, p.name): convert[p.type](p.value)
                              for p in ps.parameters})
    # but the FMI Enumeration controller.strategy: libcosim aborts on an ssv:Enumeration and
    # cannot set the variable, which stays at its start value, the default's (cosim.car.system)
    want = {k: v for k, v in SCENARIOS[DEFAULT_SCENARIO].items()
            if k != ("controller", "strategy")}
    assert bound == want and all(type(bound[k]) is type(v) for k, v in want.items())
    for name in SCENARIOS:  # every scenario, with system-level names, for simulate_ssp
        assert len(read_ssv(str(road_ssp), resource=f"resources/{name}.ssv").parameters) \
            == len(SCENARIOS[name])
    problems = check_system(project_road_system(fmu_dir, road_folder / "resources" /
                                                ROAD_FMU_FILE))
    assert problems == []


def test_mr_cosim_builds_the_default_road_into_the_self_contained_archive(fmu_dir, tmp_path):
    for fmu in dict.fromkeys(SYSTEM_COMPONENTS.values()):
        shutil.copy2(fmu_dir / fmu, tmp_path / fmu)
    said = []
    (road_fmu, built), (ssp, written) = build_road_system(tmp_path, log=said.append)
    assert built and written
    assert road_fmu == tmp_path / ROAD_FMU_FILE and ssp == tmp_path / ROAD_SSP_FILE_NAME
    assert said == [f"built      {road_fmu}", f"built      {ssp}"]
    with zipfile.ZipFile(road_fmu) as z:  # class D, 40 km/h, seed 1, 20 s at 1 ms, delayed
        assert z.read("resources/road.csv") == road_table_bytes(default_road())
    from fmpy import read_model_description
    experiment = read_model_description(str(road_fmu)).defaultExperiment
    assert (float(experiment.startTime), float(experiment.stopTime),
            float(experiment.stepSize)) == (0.0, 20.0, 0.001)
    # incremental, as the rest of mr-cosim build
    assert build_road_system(tmp_path, log=said.append) == [(road_fmu, False), (ssp, False)]
    assert said[-2:] == [f"up to date {road_fmu}", f"up to date {ssp}"]
    # another road: both rebuilt
    (_, built), (_, written) = build_road_system(
        tmp_path, road=generate_road("C", 60.0, duration=2.0, seed=3), log=said.append)
    assert built and written


# ----------------------------------------------------------------------------- libcosim

def _libcosim_run(path, names, n_steps):
    """Step libcosim one communication step at a time and read ``names`` after each:
    ``{name: array over t_1..t_n}``."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(ssp_path=str(path), step_size=round(H * 1e9))
    assert ex.num_slaves() == len(ROAD_SYSTEM_COMPONENTS)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    by_component = {}
    for name in names:
        component, variable = name.split(".")
        by_component.setdefault(component, []).append((name, variable))
    plan = []
    for component, items in by_component.items():
        index = ex.slave_index_from_instance_name(component)
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(index)}
        plan.append((index, [n for n, _ in items], [refs[v] for _, v in items]))
    out = {name: np.empty(n_steps) for name in names}
    for k in range(n_steps):
        assert ex.step()
        for index, keys, refs in plan:
            for key, value in zip(keys, obs.last_real_values(index, refs)):
                out[key][k] = value
    return out


@pytest.mark.libcosim
def test_libcosim_runs_the_archive_and_gives_our_jacobi_numbers(road_ssp, road_folder, ours):
    # the archive itself, and the SSD of its unpacked folder: the same system
    from_archive = _libcosim_run(road_ssp, SIGNALS, N)
    table = _assert_agree(ours, from_archive, SIGNALS, rtol=1e-9,
                          label="libcosim (FullVehicleRoad.ssp) vs our master, Jacobi")
    # not bit for bit, see the module docstring: libcosim's step sizes are differences of
    # double times; the vehicle's states then agree to about 1e-12 relative
    assert max(rel for _, rel, _ in table.values()) < 1e-10
    from_ssd = _libcosim_run(road_folder / "SystemStructure.ssd", SIGNALS[:6], 100)
    for name in SIGNALS[:6]:
        np.testing.assert_array_equal(from_ssd[name], from_archive[name][:100])


# ----------------------------------------------------------------------------- fmpy

def test_fmpys_simulate_ssp_gives_our_jacobi_numbers_bit_for_bit_without_the_current_lag(
        road_ssp, ours_no_lag):
    theirs = _fmpy(road_ssp, NO_LAG)
    # damper I_eff = the commanded current as it stands: at t_1 it still shows the 0 A that
    # simulate_ssp starts every connector with (ours: the controller's 1 A of t0)
    same = [s for s in SIGNALS if not s.endswith(".I_eff")]
    table = _assert_agree(ours_no_lag, theirs, same, rtol=1e-9,
                          label="fmpy simulate_ssp vs our master, Jacobi, damper lag off")
    assert all(abs_ == 0.0 for abs_, _, _ in table.values())  # bit for bit
    lagged = [s for s in SIGNALS if s.endswith(".I_eff")]
    _assert_agree(ours_no_lag, theirs, lagged, rtol=1e-9, first=2,
                  label="fmpy simulate_ssp, damper I_eff from t_2")
    for name in lagged:
        assert theirs[name][0] == 0.0 and ours_no_lag[name][1] == 1.0


def test_fmpys_simulate_ssp_starts_the_damper_current_lag_one_step_late(fmpy_default, ours):
    """With the shipped current lag (time_constant 10 ms) the difference of the first step
    stays: simulate_ssp does not exchange values in or after initialisation, so its
    dampers start from 0 A; our master propagates the controller's command at t0 (1 A at
    rest) during initialisation, so ours start at 1 A, without a current transient."""
    tau = 0.01
    for c in CORNERS:
        assert ours[f"controller.I_cmd_{c}"][0] == 1.0
        assert ours[f"damper_{c}.I_eff"][0] == 1.0  # started at the t0 command
        assert fmpy_default[f"damper_{c}.I_eff"][0] == 0.0  # t_1: nothing commanded yet
        # then the lag from 0 A towards 1 A, one step late: 1 - exp(-h / tau) at t_2
        assert fmpy_default[f"damper_{c}.I_eff"][1] == pytest.approx(
            1.0 - math.exp(-H / tau), rel=1e-12)
    table = _agreement(ours, fmpy_default, SIGNALS)
    print("\nfmpy simulate_ssp vs our master, Jacobi, shipped damper lag: max abs difference")
    for name, (abs_, _, peak) in table.items():
        print(f"  {name:28s} {abs_:9.3g}   (peak {peak:.3g})")
    theta, _, peak = table["vehicle.theta"]
    assert theta > 1e-3 * peak  # a real difference, not rounding


# ----------------------------------------------------------------------------- the guide

@pytest.mark.libcosim
@pytest.mark.subprocess
def test_the_libcosim_example_of_the_guide_runs_and_gives_our_numbers(road_ssp, ours):
    pytest.importorskip("libcosimpy")
    proc = subprocess.run([sys.executable, str(EXAMPLE), str(road_ssp), str(T)],
                          capture_output=True, text=True, timeout=300,
                          cwd=road_ssp.parent, env={**os.environ, "PYTHONPATH": ""})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    printed = dict(re.findall(r"RMS (vehicle\.\w+) over [\d.]+ s: (\S+)", proc.stdout))
    assert sorted(printed) == ["vehicle.a_g", "vehicle.alpha_phi", "vehicle.alpha_theta"]
    for name, text in printed.items():
        want = math.sqrt(np.mean(np.asarray(ours[name][1:N + 1]) ** 2))
        assert float(text) == pytest.approx(want, rel=1e-9), name


@pytest.mark.subprocess
def test_the_simulate_ssp_recipe_of_the_guide_gives_our_numbers(road_ssp, ours):
    """docs/simulate_ssp_example.py (fmpy's simulate_ssp, in a Python without the project)
    gives our master's Jacobi RMS over t_1..t_N to 2 % (measured over this 1 s: a_g +0.5 %,
    alpha_theta +0.1 %, alpha_phi -1.0 %; simulate_ssp's dampers start from 0 A, the
    module docstring); the plain call the recipe replaces is more than 10 % off (+29 % over 2 s)."""
    from fmpy.ssp.simulation import simulate_ssp
    proc = subprocess.run([sys.executable, str(SIMULATE_SSP_EXAMPLE), str(road_ssp), str(T)],
                          capture_output=True, text=True, timeout=300,
                          cwd=road_ssp.parent, env={**os.environ, "PYTHONPATH": ""})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    printed = dict(re.findall(r"RMS (vehicle\.\w+) over [\d.]+ s: (\S+)", proc.stdout))
    assert sorted(printed) == ["vehicle.a_g", "vehicle.alpha_phi", "vehicle.alpha_theta"]
    want = {name: math.sqrt(np.mean(np.asarray(ours[name][1:N + 1]) ** 2)) for name in printed}
    print("\nsimulate_ssp recipe vs our master (Jacobi), RMS over 1 s:")
    for name, text in printed.items():
        print(f"  {name:22s} {float(text):.6g} {want[name]:.6g} "
              f"({100 * (float(text) / want[name] - 1):+.2f} %)")
        assert float(text) == pytest.approx(want[name], rel=0.02), name
    plain = simulate_ssp(str(road_ssp), stop_time=T, step_size=H)["vehicle.a_g"][:N]
    assert math.sqrt(np.mean(plain ** 2)) > 1.1 * want["vehicle.a_g"]  # what the recipe fixes


def test_the_readme_quotes_the_tested_example():
    readme = (ROOT / "docs" / "interop.md").read_text(encoding="utf-8")
    if "docs/libcosim_example.py" not in readme:
        pytest.skip("the README does not show docs/libcosim_example.py (yet)")
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert EXAMPLE.read_text(encoding="utf-8") in blocks, (
        "the README's copy of docs/libcosim_example.py differs from the tested file")
    assert SIMULATE_SSP_EXAMPLE.read_text(encoding="utf-8") in blocks, (
        "docs/interop.md's copy of docs/simulate_ssp_example.py differs from the tested file")


def test_our_master_runs_the_self_contained_archive_with_the_same_numbers(road_ssp, ours):
    # our reader takes the component-level bindings (the combined scenario) of the archive;
    # in Jacobi the road FMU's output at t_k is the profile at t_k, as our system input is
    from cosim.car.experiment import run
    theirs = run(road_ssp, scenario=DEFAULT_SCENARIO, road=None, duration=T, step=H,
                 algorithm="jacobi", record=SIGNALS).data()
    for name in SIGNALS:
        np.testing.assert_array_equal(theirs[name], ours[name], err_msg=name)


def test_the_archives_component_bindings_are_its_default_parameter_set(road_ssp):
    from cosim.car.system import SCENARIOS
    from cosim.engine.ssp import open_system
    with open_system(road_ssp) as system:
        assert system.default_parameter_set == DEFAULT_SCENARIO
        assert system.parameter_sets[DEFAULT_SCENARIO] == SCENARIOS[DEFAULT_SCENARIO]


def test_a_component_binding_to_a_file_is_named(road_folder, tmp_path):
    import shutil

    from cosim.engine.ssp import open_system
    from cosim.errors import SystemDescriptionError
    folder = tmp_path / "edited"
    shutil.copytree(road_folder, folder)
    shutil.copy(folder / "resources" / "combined.ssv", folder / "resources" / "vehicle.ssv")
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    start = text.index("<ssd:ParameterBinding>")
    end = text.index("</ssd:ParameterBinding>", start) + len("</ssd:ParameterBinding>")
    ssd.write_text(text[:start] + '<ssd:ParameterBinding source="resources/vehicle.ssv"/>'
                   + text[end:])
    with pytest.raises(SystemDescriptionError, match="vehicle: component-level "
                                                     "ParameterBindings are supported inline"):
        with open_system(folder):
            pass
