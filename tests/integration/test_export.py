"""``mr-cosim export-system``: the whole car as one FMU (fmpy's container FMU), its
validation, and its numbers against our master's Jacobi mode.

What the tests establish (see cosim.build.export): the container steps the components
Jacobi-style and, with the connections in `exchange_order`, exchanges exactly the values of
libcosim's and our Jacobi; like fmpy's simulate_ssp it exchanges values in initialisation
mode only, so the dampers' first step sees 0 A instead of the controller's command at t0
(with the shipped current lag that difference stays; without it the states agree bit for
bit); and a host reads outputs after the exchange, so outputs with direct feed-through
show the values for the next step's inputs.
"""
import argparse
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from cosim.build.export import container_names, exchange_order, export_system
from cosim.cli.export import add_parser
from cosim.car.road import generate_road
from cosim.car.system import SCENARIOS, SYSTEM_COMPONENTS
from cosim.engine.ssp import Connection

pytestmark = pytest.mark.fmu

CORNERS = ("FL", "FR", "RL", "RR")
T = 1.0
H = 0.001
N = round(T / H)
NO_LAG = {f"damper_{c}.time_constant": 0.0 for c in CORNERS}
#: container output -> the same signal in our master's recording
STATES = {**{n: f"vehicle.{n}" for n in ("theta", "phi", "z_g")},
          **{f"{k}_{c}": f"vehicle.{k}_{c}" for k in ("defl", "defl_rate", "tyre_load_dyn")
             for c in CORNERS},
          **{f"I_cmd_{c}": f"controller.I_cmd_{c}" for c in CORNERS}}
ACCELERATIONS = ("a_g", "alpha_theta", "alpha_phi")
FORCES = {f"damper_{c}.F": f"damper_{c}.F" for c in CORNERS}
REQUIRED = ("a_g", "alpha_theta", "alpha_phi", "theta", "phi") + tuple(
    f"{k}_{c}" for k in ("defl", "tyre_load_dyn", "I_cmd") for c in CORNERS)


@pytest.fixture(scope="module")
def container(system_ssp, tmp_path_factory):
    return export_system(tmp_path_factory.mktemp("export") / "FullVehicle.fmu",
                         system=system_ssp, scenario="combined")


@pytest.fixture(scope="module")
def road():
    return generate_road("D", 40.0, duration=T, dt=H, seed=1, mode="delayed")


def _signal(road):
    """The road as fmpy's simulate_fmu input: a structured array (time, road_FL..RR)."""
    names = [f"road_{c}" for c in CORNERS]
    signal = np.zeros(len(road.time), dtype=[("time", "f8")] + [(n, "f8") for n in names])
    signal["time"] = road.time
    for j, name in enumerate(names):
        signal[name] = road.tracks[:, j]
    return signal


def _container_run(container, road, start_values=None, stop=T, interval=H):
    from fmpy import simulate_fmu
    out = list(STATES) + list(ACCELERATIONS) + list(FORCES) + [
        f"damper_{c}.I_eff" for c in CORNERS]
    return simulate_fmu(str(container), stop_time=stop, step_size=interval,
                        output_interval=interval, input=_signal(road),
                        start_values=start_values or {}, output=out)


def _ours(system_ssp, road, parameters=None):
    from cosim.car.experiment import run
    record = sorted(set(STATES.values()) | set(FORCES.values())
                    | {f"vehicle.{n}" for n in ACCELERATIONS}
                    | {f"damper_{c}.I_eff" for c in CORNERS})
    return run(system_ssp, scenario="combined", road=road, duration=T, step=H,
               algorithm="jacobi", record=record, parameters=parameters).data()


def _report(label, rows):
    print(f"\n{label}: max abs difference")
    for name, (diff, peak) in rows.items():
        print(f"  {name:22s} {diff:9.3g}   (peak {peak:.3g})")


# ----------------------------------------------------------------------------- the FMU

def test_the_container_validates_and_has_the_road_inputs_outputs_and_scenario(container,
                                                                             system_ssp,
                                                                             tmp_path):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(container)) == []
    md = read_model_description(str(container))
    by = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [
        f"road_{c}" for c in CORNERS]
    assert all(by[f"road_{c}"].unit == "m" for c in CORNERS)
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert set(REQUIRED) <= outputs
    assert {f"damper_{c}.{k}" for c in CORNERS for k in ("F", "I_eff")} <= outputs
    assert by["a_g"].unit == "m/s2" and by["I_cmd_FL"].unit == "A"
    # the scenario's values are the parameters' start values; the others the FMUs' own
    for (component, variable), value in SCENARIOS["combined"].items():
        start = by[f"{component}.{variable}"].start
        assert start == ({True: "true", False: "false"}[value] if isinstance(value, bool)
                         else repr(float(value)) if isinstance(value, float) else str(value))
    assert float(by["controller.alpha"].start) == 0.75
    assert float(md.defaultExperiment.stepSize) == 0.001
    with zipfile.ZipFile(container) as z:
        names = z.namelist()
        assert "Container.zip" not in names  # fmpy's archive of itself, dropped
        assert z.read("resources/requirements.txt").decode().splitlines()[1:] == [
            "numpy>=1.22"]  # for `pythonfmu deploy -f FullVehicle.fmu`
        config = json.loads(z.read("resources/container.json"))
    assert config["parallelDoStep"] is False and config["fixedStepSize"] == 0.001
    assert [c["name"] for c in config["components"]] == list(SYSTEM_COMPONENTS)
    # another scenario: other start values
    passive = export_system(tmp_path / "Passive.fmu", system=system_ssp, scenario="passive")
    by = {v.name: v for v in read_model_description(str(passive)).modelVariables}
    assert by["damper_FL.passive"].start == "true" and by["controller.strategy"].start == "0"


def test_the_container_declares_only_the_platforms_every_component_has(container, system_ssp):
    """fmpy brings its container library for linux64, win64 and darwin64; the exported FMU
    keeps a platform only where every component FMU of the system has a binary (read here
    from the component FMUs themselves)."""
    from fmpy import read_model_description

    from cosim.engine.ssp import open_system
    held = None
    with open_system(system_ssp) as sysd:
        for component in sysd.components:
            mid = read_model_description(str(component.fmu)).coSimulation.modelIdentifier
            with zipfile.ZipFile(component.fmu) as z:
                platforms = {n.split("/")[1] for n in z.namelist()
                             if n.startswith("binaries/") and n.count("/") == 2
                             and n.rsplit("/", 1)[1].split(".")[0] == mid}
            held = platforms if held is None else held & platforms
    with zipfile.ZipFile(container) as z:
        declared = {n.split("/")[1] for n in z.namelist()
                    if n.startswith("binaries/") and n.count("/") == 2
                    and n.rsplit("/", 1)[1].startswith("container_fmu.")}
    assert declared and declared == held


def test_exchange_order_reads_every_output_before_the_inputs_it_depends_on_change():
    c = [Connection("plant", "x", "ctrl", "x"),     # 0: plant.x depends on nothing
         Connection("plant", "a", "ctrl", "a"),     # 1: plant.a depends on plant.F
         Connection("damper", "F", "plant", "F"),   # 2: damper.F depends on damper.v
         Connection("plant", "v", "damper", "v"),   # 3
         Connection("ctrl", "i", "damper", "i")]    # 4: ctrl.i depends on nothing
    depends = {"plant": {"x": set(), "a": {"F"}, "v": set()},
               "damper": {"F": {"v", "i"}}, "ctrl": {"i": set()}}
    inputs = {"plant": ["F"], "damper": ["v", "i"], "ctrl": ["x", "a"]}
    order = exchange_order(c, depends, inputs)
    assert sorted(order) == list(range(5))
    position = {i: order.index(i) for i in range(5)}
    assert position[1] < position[2]  # plant.a read before plant.F is set
    assert position[2] < position[3] and position[2] < position[4]  # damper.F before v, i
    # undeclared dependencies mean all inputs; a loop of feed-through has no Jacobi order
    depends["plant"]["v"] = None
    with pytest.raises(ValueError, match="loop of direct feed-through"):
        exchange_order(c, depends, inputs)


def test_output_names_are_the_variables_own_unless_two_components_share_them():
    from types import SimpleNamespace as NS
    mds = {"vehicle": NS(modelVariables=[NS(name="a_g", causality="output"),
                                         NS(name="mass", causality="parameter")]),
           "damper_FL": NS(modelVariables=[NS(name="F", causality="output")]),
           "damper_FR": NS(modelVariables=[NS(name="F", causality="output")])}
    assert container_names(mds) == {("vehicle", "a_g"): "a_g",
                                    ("damper_FL", "F"): "damper_FL.F",
                                    ("damper_FR", "F"): "damper_FR.F"}


# ----------------------------------------------------------------------------- numbers

def test_the_container_gives_our_jacobi_numbers(container, system_ssp, road):
    """With the damper lag off (so that the initialisation cannot matter, see the module
    docstring): the states and every output without direct feed-through are bit for bit
    ours; the accelerations differ exactly by the vehicle's feed-through of the force
    change; the damper forces are ours one sample later."""
    from vehicle_fmu import physics
    theirs = _container_run(container, road, NO_LAG)
    ours = _ours(system_ssp, road, NO_LAG)
    assert len(theirs) == N + 1 and np.allclose(theirs["time"], np.arange(N + 1) * H)
    rows = {}
    for name, mine in STATES.items():
        peak = float(np.max(np.abs(ours[mine])))
        np.testing.assert_allclose(theirs[name], ours[mine], rtol=1e-9, atol=1e-9 * peak,
                                   err_msg=name)
        rows[name] = (float(np.max(np.abs(theirs[name] - ours[mine]))), peak)
    assert all(diff == 0.0 for diff, _ in rows.values())  # bit for bit
    # a host reads a_g after the exchange: with the forces of t_{k+1} as inputs, where our
    # master records it right after the step, with the forces of t_k. The difference is
    # the vehicle's feed-through D (a linear plant) times the force change.
    dy = physics.output_matrices(physics.VehicleParams(passive_damping=0.0))[1]
    names = list(physics.OUTPUT_NAMES)
    force = np.column_stack([ours[f"damper_{c}.F"] for c in CORNERS])
    change = np.zeros_like(force)
    change[1:] = force[1:] - force[:-1]
    from vehicle_fmu.vehicle_plant import INPUT_NAMES
    columns = [INPUT_NAMES.index(f"F_damper_{c}") for c in CORNERS]
    for name in ACCELERATIONS:
        expected = ours[f"vehicle.{name}"] + change @ dy[names.index(name)][columns]
        peak = float(np.max(np.abs(expected)))
        np.testing.assert_allclose(theirs[name], expected, rtol=1e-9, atol=1e-12 * peak,
                                   err_msg=name)
        rows[f"{name} (corrected)"] = (float(np.max(np.abs(theirs[name] - expected))), peak)
        rows[f"{name} (as recorded)"] = (
            float(np.max(np.abs(theirs[name] - ours[f"vehicle.{name}"]))), peak)
    # without the lag the force depends on the inputs only: the container shows at t_k
    # the force of the next step's inputs, which our master records at t_{k+1}
    for name, mine in FORCES.items():
        peak = float(np.max(np.abs(ours[mine])))
        np.testing.assert_allclose(theirs[name][:-1], ours[mine][1:], rtol=1e-9,
                                   atol=1e-9 * peak, err_msg=name)
        rows[f"{name} (shifted)"] = (float(np.max(np.abs(theirs[name][:-1] - ours[mine][1:]))),
                                     peak)
    _report("container (fmpy simulate_fmu, 1 ms) vs our master, Jacobi, damper lag off", rows)


def test_the_container_with_the_shipped_lag_starts_like_our_master(container, system_ssp,
                                                                    road):
    """With the shipped current lag: the container propagates values in initialisation
    mode as our master does, and the controller's outputs there are its t0 sample, so the
    dampers of both start at the t0 command (1 A at rest) and the states are the same."""
    theirs = _container_run(container, road)
    ours = _ours(system_ssp, road)
    assert theirs["damper_FL.I_eff"][0] == ours["damper_FL.I_eff"][0] == 1.0
    rows = {}
    for name, mine in STATES.items():
        peak = float(np.max(np.abs(ours[mine])))
        np.testing.assert_allclose(theirs[name], ours[mine], rtol=1e-9, atol=1e-9 * peak,
                                   err_msg=name)
        rows[name] = (float(np.max(np.abs(theirs[name] - ours[mine]))), peak)
    _report("container vs our master, Jacobi, shipped damper lag", rows)


def test_a_host_step_of_ten_internal_steps_holds_the_road_over_it(container, system_ssp,
                                                                  road):
    """A host step of 10 ms: the container makes ten 1 ms steps on the road the host set at
    the start of the host step. Our master, fed that staircase road, gives the same."""
    from cosim.car.road import RoadProfile
    theirs = _container_run(container, road, NO_LAG, stop=0.5, interval=0.01)
    held = road.tracks[(np.arange(len(road.time)) // 10) * 10]
    staircase = RoadProfile(time=road.time, tracks=held)
    ours = _ours(system_ssp, staircase, NO_LAG)
    for name, mine in STATES.items():
        want = np.asarray(ours[mine])[:501:10]
        np.testing.assert_allclose(theirs[name], want, rtol=1e-9,
                                   atol=1e-9 * float(np.max(np.abs(want))), err_msg=name)


@pytest.mark.subprocess
def test_the_containers_parallel_do_step_aborts_the_host_so_it_stays_off(system_ssp,
                                                                       tmp_path):
    """Evidence for ``parallelDoStep = false``: fmpy 0.3.32's container library panics
    ("not yet implemented") in fmi2DoStep and aborts the process when it is on."""
    fmu = export_system(tmp_path / "Parallel.fmu", system=system_ssp, _parallel_do_step=True)
    script = ("import sys; from fmpy import simulate_fmu; "
              "simulate_fmu(sys.argv[1], stop_time=0.01, step_size=0.001); print('ran')")
    proc = subprocess.run([sys.executable, "-c", script, str(fmu)], capture_output=True,
                          text=True, timeout=120)
    if proc.returncode == 0 and "ran" in proc.stdout:
        pytest.fail("the container ran with parallelDoStep = true: fmpy's container library "
                    "has changed; check the numbers and consider allowing it")
    assert "not yet implemented" in proc.stderr


# ----------------------------------------------------------------------------- the command

def _cli():
    parser = argparse.ArgumentParser(prog="mr-cosim")
    add_parser(parser.add_subparsers(dest="command", required=True))
    return parser


def test_export_system_command_writes_a_valid_fmu(system_ssp, tmp_path, capsys):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    out = tmp_path / "out" / "Car.fmu"
    args = _cli().parse_args(["export-system", "--out", str(out), "--scenario", "skyhook",
                              "--system", str(system_ssp)])
    assert args.func(args) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    assert validate_fmu(str(out)) == []
    by = {v.name: v for v in read_model_description(str(out)).modelVariables}
    assert by["controller.strategy"].start == "1"
    # an unknown scenario: a ValueError naming the known ones (mr-cosim's main prints it
    # and exits with status 2), nothing written
    bad = tmp_path / "Bad.fmu"
    args = _cli().parse_args(["export-system", "--out", str(bad), "--scenario", "skyhok",
                              "--system", str(system_ssp)])
    with pytest.raises(ValueError, match="skyhok.*did you mean 'skyhook'"):
        args.func(args)
    assert not bad.exists()


CLEAN_SCRIPT = """
import importlib.util, json, sys
sys.path[:0] = sys.argv[2].split({sep!r})
for mod in ("vehicle_fmu", "damper_fmu", "controller_fmu", "road_fmu", "cosim"):
    assert importlib.util.find_spec(mod) is None, mod + " is importable: not a clean Python"
from fmpy import simulate_fmu
container, road = sys.argv[1].split({sep!r})
roads = simulate_fmu(road, stop_time=0.05, step_size=0.001, output_interval=0.001)
car = simulate_fmu(container, stop_time=0.05, step_size=0.001, output_interval=0.001,
                   input=roads, output=["theta", "a_g"])
print(json.dumps([float(roads["road_FL"][-1]), float(car["theta"][-1])]))
"""


@pytest.mark.subprocess
def test_the_container_and_the_road_fmu_run_in_a_python_without_the_project(
        container, road, tmp_path):
    """Both FMUs are complete: a Python with only fmpy and its dependencies (numpy, which
    the vehicle needs too) runs the road FMU's profile through the whole car."""
    import os

    from fmu_helpers import clean_python_path

    from cosim.build.python_fmus import build_road_fmu
    road_fmu, _ = build_road_fmu(tmp_path, road)
    deps = clean_python_path(tmp_path)
    script = tmp_path / "clean.py"
    script.write_text(CLEAN_SCRIPT.format(sep=os.pathsep))
    proc = subprocess.run(
        [sys.executable, "-I", "-S", str(script), os.pathsep.join([str(container),
                                                                   str(road_fmu)]),
         str(deps)], capture_output=True, text=True, timeout=120, cwd=tmp_path,
        env={"PATH": os.environ.get("PATH", ""), "HOME": str(tmp_path)})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    road_value, theta = json.loads(proc.stdout.strip().splitlines()[-1])
    assert road_value == road.tracks[50, 0] and theta != 0.0
