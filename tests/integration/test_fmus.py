"""The built FMUs: compliance, state, instances, bad values, a clean Python, libcosim."""
import json
import os
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmu_helpers import Instance, clean_python_path

pytestmark = pytest.mark.fmu

PLANT, DAMPER, CONTROLLER = "VehiclePlant.fmu", "MRDamper.fmu", "SuspensionController.fmu"
ALL = (PLANT, DAMPER, CONTROLLER)


@pytest.mark.parametrize("name", ALL)
def test_validate_fmu_reports_no_problem(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / name)) == []


@pytest.mark.parametrize("name", ALL)
def test_model_description_has_units_bounds_and_a_default_experiment(fmu_dir, name):
    md = read_model_description(str(fmu_dir / name))
    assert md.defaultExperiment is not None and float(md.defaultExperiment.stepSize) == 0.001
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        assert v.variability != "continuous" or v.type == "Real"
        if v.type == "Real":
            assert v.unit in units, f"{v.name} has no declared unit"
        if v.causality == "parameter":
            assert v.variability == "fixed"
    assert len(md.outputs) == len(md.initialUnknowns) > 0


@pytest.mark.parametrize("name, expected", [(PLANT, "numpy"), (DAMPER, "standard library"),
                                            (CONTROLLER, "standard library")])
def test_runtime_requirements_are_declared_inside_the_fmu(fmu_dir, name, expected):
    with zipfile.ZipFile(fmu_dir / name) as z:
        text = z.read("resources/requirements.txt").decode()
        assert expected in text
        # the shared FMI layer is vendored under the FMU's own package name
        assert any(n.endswith("_fmi.py") and "fmi_glue" not in n for n in z.namelist())
        vendored = [n for n in z.namelist() if n.endswith("/_fmi.py")][0]
        assert "class ErrorLatch" in z.read(vendored).decode()


def _drive_plant(inst, steps, t0=0.0, h=0.001):
    out = []
    for k in range(steps):
        inst.set(road_FL=0.01 * np.sin(7 * (t0 + k * h)), F_damper_RR=200.0)
        inst.slave.doStep(t0 + k * h, h)
        out.append(inst.get("z_g", "theta", "phi", "a_us_FL", "tyre_load_dyn_RR"))
    return np.array(out)


def test_plant_get_and_set_fmu_state_restore_everything(fmu_dir):
    inst = Instance(fmu_dir / PLANT).init()
    try:
        _drive_plant(inst, 50)
        state = inst.slave.getFMUstate()
        first = _drive_plant(inst, 50, t0=0.05)
        inst.slave.setFMUstate(state)
        again = _drive_plant(inst, 50, t0=0.05)
        np.testing.assert_array_equal(first, again)
        # and through serialisation
        blob = inst.slave.serializeFMUstate(state)
        inst.slave.setFMUstate(inst.slave.deSerializeFMUstate(blob))
        np.testing.assert_array_equal(_drive_plant(inst, 50, t0=0.05), first)
        inst.slave.freeFMUstate(state)
    finally:
        inst.close()


def test_damper_state_restores_the_current_lag(fmu_dir):
    inst = Instance(fmu_dir / DAMPER).init()
    try:
        inst.set(I_cmd=1.0, defl=0.001, defl_rate=0.05)
        for k in range(5):
            inst.slave.doStep(k * 0.001, 0.001)
        state = inst.slave.getFMUstate()
        first = []
        for k in range(5):
            inst.slave.doStep(0.005 + k * 0.001, 0.001)
            first.append(inst.get("F", "I_eff"))
        inst.slave.setFMUstate(state)
        again = []
        for k in range(5):
            inst.slave.doStep(0.005 + k * 0.001, 0.001)
            again.append(inst.get("F", "I_eff"))
        assert first == again
        # the lag is exact: I_eff(10 ms) = 1 - exp(-1) for tau = 10 ms from 0 A
        assert first[-1][1] == pytest.approx(1 - np.exp(-1), rel=1e-12)
    finally:
        inst.close()


def test_damper_output_is_equation_11_and_passive_mode_is_viscous(fmu_dir):
    from damper_fmu.physics import DamperParams, mr_force
    mr = Instance(fmu_dir / DAMPER, "mr").init(time_constant=0.0)
    passive = Instance(fmu_dir / DAMPER, "passive").init(passive=True)
    try:
        mr.set(I_cmd=0.6, defl=-0.002, defl_rate=0.08)
        assert mr.get("F")[0] == pytest.approx(mr_force(-0.002, 0.08, 0.6, DamperParams()),
                                               rel=1e-12)
        passive.set(I_cmd=1.0, defl=0.01, defl_rate=0.08)
        assert passive.get("F")[0] == pytest.approx(1800 * 0.08)
    finally:
        mr.close()
        passive.close()


def test_several_instances_keep_independent_state(fmu_dir):
    a = Instance(fmu_dir / PLANT, "a").init()
    b = Instance(fmu_dir / PLANT, "b").init(sprung_mass=1500.0)
    alone = Instance(fmu_dir / PLANT, "alone").init()
    try:
        for k in range(100):
            a.set(road_FL=0.02)
            b.set(road_FR=0.03)
            alone.set(road_FL=0.02)
            for inst in (a, b, alone):
                inst.slave.doStep(k * 0.001, 0.001)
        assert a.get("z_g", "phi", "z_us_FL") == alone.get("z_g", "phi", "z_us_FL")
        assert b.get("phi")[0] < 0 < a.get("phi")[0]  # a's left road rose, b's right road rose
    finally:
        for inst in (a, b, alone):
            inst.close()


def test_plant_fmu_matches_the_physics_module(fmu_dir):
    from vehicle_fmu.physics import OUTPUT_NAMES, PlantModel
    inst = Instance(fmu_dir / PLANT).init()
    model = PlantModel()
    try:
        for k in range(200):
            u = [0.01 * np.sin(3 * k * 0.001), 0, 0, 0.005, 0, -50.0, 0, 10.0]
            inst.set(**dict(zip(["road_FL", "road_FR", "road_RL", "road_RR", "F_damper_FL",
                                 "F_damper_FR", "F_damper_RL", "F_damper_RR"], u)))
            model.u[:] = u
            inst.slave.doStep(k * 0.001, 0.001)
            model.step(0.001)
        np.testing.assert_allclose(inst.get(*OUTPUT_NAMES), model.outputs(), rtol=1e-12,
                                   atol=1e-15)
    finally:
        inst.close()


# --- bad values: an error status and a message naming the thing; the host lives on ---
def test_negative_mass_is_refused_with_a_message(fmu_dir):
    inst = Instance(fmu_dir / PLANT).init(sprung_mass=-3.0)
    try:
        with pytest.raises(FMICallException, match="fmi2DoStep"):
            inst.slave.doStep(0.0, 0.001)
        assert any("sprung_mass must be > 0 kg" in m and "-3.0" in m for m in inst.errors())
    finally:
        inst.close()  # terminate and free must still work


def test_nan_input_is_refused_and_the_instance_recovers(fmu_dir):
    inst = Instance(fmu_dir / PLANT).init()
    try:
        inst.set(road_FL=0.01)
        inst.slave.doStep(0.0, 0.001)
        before = inst.get("z_us_FL")
        inst.set(F_damper_RL=float("nan"))
        assert any("F_damper_RL must be a finite number but was nan" in m for m in inst.errors())
        with pytest.raises(FMICallException):
            inst.slave.doStep(0.001, 0.001)
        assert inst.get("z_us_FL") == before  # nothing computed is lost or corrupted
        inst.set(F_damper_RL=0.0)
        inst.slave.doStep(0.001, 0.001)  # a finite value clears the error
    finally:
        inst.close()


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("step", [0.0, -0.001])
def test_zero_or_negative_step_is_refused(fmu_dir, name, step):
    inst = Instance(fmu_dir / name).init()
    try:
        with pytest.raises(FMICallException):
            inst.slave.doStep(0.0, step)
        assert any("step size must be > 0 s" in m and str(step) in m for m in inst.errors())
        inst.slave.doStep(0.0, 0.001)
    finally:
        inst.close()


def test_out_of_range_current_is_clamped_with_a_warning(fmu_dir):
    inst = Instance(fmu_dir / DAMPER).init(time_constant=0.0)
    try:
        inst.set(I_cmd=1.7)
        assert inst.get("I_eff") == [1.0]
        warnings = [m for s, m in inst.messages if s == 1]
        assert any("I_cmd = 1.7 A is outside [0, 1.0] A" in m for m in warnings)
        inst.set(I_cmd=-0.2)
        assert inst.get("I_eff") == [0.0]
    finally:
        inst.close()


# --- the FMUs are complete: a Python without the project runs them ---
CLEAN_SCRIPT = textwrap.dedent("""
    import importlib.util, sys
    sys.path[:0] = sys.argv[2].split('{sep}')
    for mod in ("vehicle_fmu", "damper_fmu", "controller_fmu", "cosim"):
        assert importlib.util.find_spec(mod) is None, mod + " is importable: not a clean Python"
    from fmpy import read_model_description, extract
    from fmpy.fmi2 import FMU2Slave
    out = []
    for path in sys.argv[1].split('{sep}'):
        md = read_model_description(path)
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
        vr = {{v.name: v.valueReference for v in md.modelVariables}}
        s.instantiate(); s.setupExperiment(startTime=0)
        s.enterInitializationMode(); s.exitInitializationMode()
        first_input = [v.name for v in md.modelVariables if v.causality == "input"][0]
        s.setReal([vr[first_input]], [0.01])
        for k in range(10):
            s.doStep(k * 0.001, 0.001)
        outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        out.append(s.getReal(outputs)[0])
        s.terminate(); s.freeInstance()
    print(out)
""")


@pytest.mark.subprocess
def test_fmus_run_in_a_python_without_the_project(fmu_dir, tmp_path):
    """The FMUs in a Python that has fmpy and nothing of this project, which exits cleanly:
    pythonfmu 0.7.0's library writes into freed memory at exit unless the FMU released its
    state first (cosim.build.fmi_glue.slave.guard_the_host); with glibc's per-thread cache off the
    free chunks that write hits are list chunks, so an FMU without the guard aborts this
    child ("corrupted double-linked list") in some heap layouts: 10 of 10 runs with the
    FMUs in a folder of one such path length, 0 of 10 with the guard."""
    deps = clean_python_path(tmp_path)  # only fmpy and what it and the FMUs need
    script = tmp_path / "clean.py"
    script.write_text(CLEAN_SCRIPT.format(sep=os.pathsep))
    env = {"PATH": os.environ.get("PATH", ""), "HOME": str(tmp_path),
           "GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"}
    proc = subprocess.run(
        [sys.executable, "-I", "-S", str(script),
         os.pathsep.join(str(fmu_dir / name) for name in ALL), str(deps)],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    values = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(values) == len(ALL)
    assert values[0] != 0.0  # the plant moved


# --- a second master ---
@pytest.mark.libcosim
def test_plant_and_dampers_run_in_libcosim(fmu_dir):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from vehicle_fmu.physics import OUTPUT_NAMES, PlantModel, VehicleParams

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(step_size=1_000_000)  # 1 ms in ns
    plant = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_dir / PLANT),
                                               instance_name="vehicle"))
    pv = {v.name.decode(): v.reference for v in ex.slave_variables(plant)}
    dampers = {}
    for c in ("FL", "FR", "RL", "RR"):
        d = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_dir / DAMPER),
                                               instance_name=f"damper_{c}"))
        dv = {v.name.decode(): v.reference for v in ex.slave_variables(d)}
        ex.connect_real_variables(plant, pv[f"defl_{c}"], d, dv["defl"])
        ex.connect_real_variables(plant, pv[f"defl_rate_{c}"], d, dv["defl_rate"])
        ex.connect_real_variables(d, dv["F"], plant, pv[f"F_damper_{c}"])
        ex.boolean_initial_value(d, dv["passive"], True)
        dampers[c] = d
    ex.real_initial_value(plant, pv["passive_damping"], 0.0)
    ex.real_initial_value(plant, pv["road_FL"], 0.01)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    assert ex.simulate_until(200_000_000)  # 0.2 s
    got = obs.last_real_values(plant, [pv[n] for n in OUTPUT_NAMES])

    # reference: the same Jacobi coupling computed with the physics modules, no FMI at all.
    # In Jacobi every slave steps on the values of the last communication point, and the
    # damper's force is read right after its step, before its new inputs are set: the
    # plant sees the damper force of the deflection rate one communication step back.
    model = PlantModel(VehicleParams(passive_damping=0.0))
    model.u[0] = 0.01
    rate_rows = [list(OUTPUT_NAMES).index(f"defl_rate_{c}") for c in ("FL", "FR", "RL", "RR")]
    damper_input = np.zeros(4)
    for _ in range(200):
        model.u[4:] = 1800.0 * damper_input
        damper_input = model.outputs()[rate_rows]
        model.step(0.001)
    np.testing.assert_allclose(got, model.outputs(), rtol=1e-6, atol=1e-9)
