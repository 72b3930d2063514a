"""The master on the real system: short runs, rest on a flat road, errors, recording, CLI."""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.car.constants import DEFAULT_RECORD
from cosim.car.experiment import run
from cosim.car.road import generate_road

pytestmark = pytest.mark.fmu


def _road(duration=1.0, seed=1):
    return generate_road("D", 40.0, duration=duration + 0.001, dt=0.001, seed=seed)


def _leftover_run_folders():
    return {p.name for p in Path(tempfile.gettempdir()).glob("mrsc_run_*")}


def test_a_short_combined_run_gives_metrics_and_series(system_ssp, tmp_path):
    before = _leftover_run_folders()
    result = run(system_ssp, scenario="combined", road=_road(), duration=1.0, step=0.001,
                 out_dir=tmp_path)
    assert result.status == "ok" and result.n_steps == 1000
    data = result.data()
    assert len(data["time"]) == 1001 and data["time"][-1] == pytest.approx(1.0)
    assert set(DEFAULT_RECORD) <= set(data)
    assert 0.1 < result.metrics["body_acc_rms"] < 5.0
    # the road column is the road profile at the communication points
    road = _road()
    np.testing.assert_allclose(data["road_RR"], road.sample(data["time"])[:, 3], atol=1e-12)
    # summary.json carries the settings and the metrics
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["settings"]["scenario"] == "combined"
    assert summary["metrics"]["body_acc_rms"] == pytest.approx(result.metrics["body_acc_rms"])
    # the CSV is the FMI cross-check format: fmpy reads it
    from fmpy.util import read_csv
    traj = read_csv(tmp_path / "timeseries.csv")
    np.testing.assert_allclose(traj["vehicle.a_g"], data["vehicle.a_g"])
    assert _leftover_run_folders() == before  # every extracted folder removed


def test_metrics_are_those_of_the_recorded_series(system_ssp):
    from cosim.car.metrics import metrics_from_series
    result = run(system_ssp, scenario="skyhook", road=_road(0.5), duration=0.5)
    again = metrics_from_series(result.data())
    assert set(again) <= set(result.metrics)  # the comfort figures beside them
    for key, value in again.items():
        assert result.metrics[key] == pytest.approx(value, rel=1e-9), key


@pytest.mark.parametrize("scenario", ["passive", "combined"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_flat_road_leaves_the_car_at_rest(system_ssp, scenario, algorithm):
    # initialisation propagates the outputs first: no kick at t = 0, nothing moves
    result = run(system_ssp, scenario=scenario, road=None, duration=0.2, algorithm=algorithm)
    data = result.data()
    for name in ("vehicle.z_g", "vehicle.theta", "vehicle.phi", "vehicle.a_g",
                 "vehicle.defl_FL", "damper_RR.F", "vehicle.tyre_load_dyn_RL"):
        assert np.max(np.abs(data[name])) == 0.0, name


def test_gauss_seidel_is_closer_to_the_reference_than_jacobi(system_ssp):
    # the monolithic reference (scipy, no FMI) is the independent yardstick; Jacobi steps
    # the plant on damper forces one more step old, so its error is the larger
    from cosim.car.reference import simulate_reference
    road = _road(2.0)
    ref = simulate_reference("passive", road, 2.0, record=("vehicle.a_g",),
                             system=system_ssp).metrics
    errors = {}
    for algorithm in ("gauss-seidel", "jacobi"):
        got = run(system_ssp, scenario="passive", road=road, duration=2.0, step=0.001,
                  algorithm=algorithm, record=()).metrics
        errors[algorithm] = abs(got["body_acc_rms"] / ref["body_acc_rms"] - 1)
    assert errors["gauss-seidel"] < errors["jacobi"] < 0.05
    assert errors["gauss-seidel"] < 0.01


def test_parameter_overrides_reach_the_fmus(system_ssp):
    road = _road(0.5)
    soft = run(system_ssp, scenario="passive", road=road, duration=0.5,
               parameters={f"damper_{c}.passive_damping": 500.0 for c in "FL FR RL RR".split()})
    hard = run(system_ssp, scenario="passive", road=road, duration=0.5)
    assert soft.metrics["susp_travel_peak"] > hard.metrics["susp_travel_peak"]
    assert soft.settings.parameters["damper_FL.passive_damping"] == 500.0


def test_a_parameter_outside_its_declared_range_is_refused_before_any_fmu_loads(system_ssp):
    from cosim.errors import ParameterError
    before = _leftover_run_folders()
    for value in (-3.0, 0.0):
        with pytest.raises(ParameterError, match=r"^vehicle.sprung_mass must be a finite number "
                                                 r"in \(0.0, 100000.0\] \(Real\) but was "
                                                 f"{value}$"):
            run(system_ssp, scenario="passive", road=_road(), duration=1.0,
                parameters={"vehicle.sprung_mass": value})
    assert _leftover_run_folders() == before


def test_a_bad_parameter_stops_the_run_with_the_fmus_message(system_ssp, tmp_path):
    before = _leftover_run_folders()
    # i_passive = 1.5 A is inside its declared range (>= 0) but above i_max = 1 A: a check
    # across parameters, made by the FMU
    with pytest.raises(CosimError, match=r"controller: fmi2DoStep failed with status "
                                         r"fmi2Discard at t=0 s: .*i_passive must be in "
                                         r"\[i_min, i_max\] = \[0.0, 1.0\] A but was 1.5"):
        run(system_ssp, scenario="passive", road=_road(), duration=1.0, out_dir=tmp_path,
            parameters={"controller.i_passive": 1.5})
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "i_passive" in summary["error"]
    assert _leftover_run_folders() == before


class _RoadGoingBad:
    """A road that turns NaN at t = 0.3 s (a broken measured profile, say)."""

    def __init__(self, road):
        self.road, self.time = road, road.time

    def sample(self, t):
        out = self.road.sample(t)
        out[np.asarray(t) >= 0.3] = np.nan
        return out


def test_a_failure_mid_run_keeps_the_results_up_to_it(system_ssp, tmp_path):
    with pytest.raises(CosimError, match=r"vehicle: fmi2DoStep failed .* at t=0.3 s: "
                                         r"road_FL must be a finite number but was nan") as info:
        run(system_ssp, scenario="combined", road=_RoadGoingBad(_road()), duration=1.0,
            out_dir=tmp_path)
    assert info.value.instance == "vehicle" and info.value.function == "fmi2DoStep"
    data = info.value.result.data()
    assert data["time"][-1] == pytest.approx(0.3)  # everything up to the failure is on disk
    assert np.all(np.isfinite(data["vehicle.a_g"]))


@pytest.mark.parametrize("kwargs, message", [
    (dict(step=0.0), "step must be a finite number > 0 s but was 0.0"),
    (dict(step=-0.001), "step must be a finite number > 0 s but was -0.001"),
    (dict(step=float("nan")), "step must be a finite number > 0 s but was nan"),
    (dict(duration=0.0105), "duration must be a whole number of communication steps"),
    (dict(algorithm="rk4"), "algorithm must be one of gauss-seidel, jacobi but was 'rk4'"),
    (dict(core="fast"), "core must be one of auto, c, python but was .fast."),
    (dict(scenario="sporty"), "sporty"),
    (dict(record=["vehicle.a_gg"]), r"vehicle has no variable 'a_gg'; did you mean .vehicle.a_g."),
    (dict(record=["chassis.a_g"]), "unknown component 'chassis'"),
    (dict(parameters={"controller.alfa": 0.5}),
     r"controller.alfa: unknown variable in resources/SuspensionController.fmu; did you "
     r"mean 'alpha'\?"),
    (dict(parameters={"vehicle.sprung_mass": float("nan")}),
     "vehicle.sprung_mass must be a finite number"),
    (dict(road=generate_road("D", 40.0, duration=0.05)), r"the road covers \[0.0, 0.05"),
])
def test_bad_arguments_are_refused_before_any_fmu_loads(system_ssp, kwargs, message):
    args = dict(scenario="passive", road=None, duration=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        run(system_ssp, **args)


def test_a_missing_system_file_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.ssp"):
        run(tmp_path / "nowhere.ssp", road=None, duration=0.1)


@pytest.mark.subprocess
def test_cli_run_writes_series_summary_and_plot_quietly(system_ssp, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", "--system", str(system_ssp), "--scenario",
         "combined", "--road-class", "D", "--speed-kmh", "40", "--duration", "0.5", "--step",
         "0.001", "--seed", "1", "--out", str(out), "--json"],
        capture_output=True, text=True, timeout=300, cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["status"] == "ok" and summary["settings"]["inputs"]["road_class"] == "D"
    assert proc.stderr == ""  # no progress bar when stderr is not a terminal
    for name in ("timeseries.csv", "summary.json", "signals.png"):
        assert (out / name).stat().st_size > 0


@pytest.mark.subprocess
def test_cli_run_reports_an_fmu_failure_and_exits_nonzero(system_ssp, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", "--system", str(system_ssp), "--duration",
         "0.1", "--set", "controller.i_passive=1.5", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300, cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 1
    assert "controller: fmi2DoStep failed with status fmi2Discard at t=0 s" in proc.stderr
    assert "i_passive must be in [i_min, i_max] = [0.0, 1.0] A but was 1.5" in proc.stderr


@pytest.mark.subprocess
def test_cli_run_on_a_measured_road_from_csv(system_ssp, tmp_path):
    # a profile written to CSV and read back is the same road: the same metrics as the API
    road = _road(0.3, seed=5)
    csv = road.to_csv(tmp_path / "road.csv")
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", "--system", str(system_ssp), "--road-csv",
         str(csv), "--duration", "0.3", "--out", str(out), "--json"],
        capture_output=True, text=True, timeout=300, cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stderr
    direct = run(system_ssp, scenario="combined", road=road, duration=0.3)
    assert json.loads(proc.stdout)["metrics"]["body_acc_rms"] == pytest.approx(
        direct.metrics["body_acc_rms"], rel=1e-12)


@pytest.mark.subprocess
def test_cli_run_names_a_malformed_road_csv(system_ssp, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,road_FL\n0,0\n0.001,0.1\n")
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", "--system", str(system_ssp), "--road-csv",
         str(bad), "--duration", "0.001", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=300, cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 2
    assert "bad.csv" in proc.stderr


def test_the_compiled_stepping_loop_is_installed():
    # pip install . builds it (cosim/engine/_stepcore.c); it is optional so that a machine without
    # a C compiler still installs the package, which is why this test says it plainly
    from cosim.engine.core import compiled_core
    assert compiled_core() is not None, (
        "_mrsc_stepcore is not importable: install the package (pip install .) with a C "
        "compiler; without it the master runs its stepping loop in Python, about 2 x slower")


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_c_and_the_python_loop_give_the_same_numbers_bit_for_bit(system_ssp, algorithm):
    from cosim.engine.core import compiled_core
    if compiled_core() is None:
        pytest.skip("the compiled loop is not installed (see the test above)")
    runs = {core: run(system_ssp, scenario="combined", road=_road(0.6, seed=4), duration=0.6,
                      algorithm=algorithm, core=core, timed=True)
            for core in ("c", "python")}
    assert runs["c"].loop == "c" and runs["python"].loop == "python"
    c, py = runs["c"].data(), runs["python"].data()
    assert set(c) == set(py)
    for name in c:
        np.testing.assert_array_equal(c[name], py[name], err_msg=name)  # equal, not close
    assert runs["c"].metrics == runs["python"].metrics
    for r in runs.values():  # both measure the time inside the FMI calls
        assert 0 < r.timing["fmi_s"] < r.timing["step_s"]


@pytest.mark.parametrize("core", ["c", "python"])
def test_a_failure_mid_run_is_reported_alike_by_both_loops(system_ssp, tmp_path, core):
    from cosim.engine.core import compiled_core
    if core == "c" and compiled_core() is None:
        pytest.skip("the compiled loop is not installed")
    with pytest.raises(CosimError, match=r"vehicle: fmi2DoStep failed with status fmi2Discard "
                                         r"at t=0.3 s: road_FL must be a finite") as info:
        run(system_ssp, scenario="combined", road=_RoadGoingBad(_road()), duration=1.0,
            out_dir=tmp_path, core=core)
    assert info.value.result.loop == core
    data = info.value.result.data()
    assert len(data["time"]) == 301 and data["time"][-1] == pytest.approx(0.3)


def test_the_result_as_fmpy_takes_it_with_units(system_ssp, tmp_path):
    """as_array() is fmpy's structured result: written by fmpy.util.write_csv and read back
    by fmpy.util.read_csv unchanged; every signal and metric has its unit, the signals'
    from the FMUs' model descriptions, in summary.json too."""
    import fmpy.util
    from fmpy import read_model_description
    result = run(system_ssp, scenario="combined", road=_road(0.3), duration=0.3,
                 out_dir=tmp_path / "run")
    array = result.as_array()
    assert array.dtype.names[0] == "time" and len(array) == 301
    fmpy.util.write_csv(str(tmp_path / "fmpy.csv"), array)
    back = fmpy.util.read_csv(str(tmp_path / "fmpy.csv"))
    for name in array.dtype.names:
        assert np.allclose(back[name], array[name], rtol=1e-9, atol=0), name
    plant = {v.name: v.unit for v in
             read_model_description(str(Path(system_ssp).parent / "VehiclePlant.fmu"))
             .modelVariables}
    assert result.units["vehicle.a_g"] == plant["a_g"] == "m/s2"
    assert result.units["road_FL"] == plant["road_FL"] == "m"
    assert set(result.units) == set(array.dtype.names) | set(result.metrics)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["units"] == result.units


def test_as_dataframe_names_what_it_needs(system_ssp, monkeypatch):
    import sys
    result = run(system_ssp, scenario="passive", road=_road(0.05), duration=0.05)
    monkeypatch.setitem(sys.modules, "pandas", None)  # pandas hidden: import pandas fails
    with pytest.raises(ImportError, match=r"RunResult.as_dataframe .* needs pandas, which is "
                                          r"not installed: pip install "
                                          r'"mr-suspension-cosim\[pandas\]"'):
        result.as_dataframe()


def test_comfort_figures_while_the_run_goes_equal_those_of_the_whole_series(system_ssp,
                                                                             tmp_path):
    """ISO 2631-1 figures accumulated block by block (cosim.car.comfort.ComfortObserver, which
    the car adds) against cosim.car.comfort.metrics on the whole recorded series."""
    from cosim.car import comfort
    record = DEFAULT_RECORD + tuple(f"vehicle.a_s_{c}" for c in ("FL", "FR", "RL", "RR"))
    result = run(system_ssp, scenario="combined", road=_road(3.0, seed=4), duration=3.0,
                 out_dir=tmp_path / "run", record=record)
    batch = comfort.metrics(result.data(), dt=0.001)
    assert set(batch) == set(comfort.UNITS)  # heave, pitch, roll and the four corners
    for name, value in batch.items():
        assert result.metrics[name] == pytest.approx(value, rel=1e-9), name
        assert result.units[name] == comfort.UNITS[name]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["metrics"] == pytest.approx(result.metrics, rel=1e-15)
    # the paper's metrics are not moved by the comfort observer beside them
    plain = run(system_ssp, scenario="combined", road=_road(3.0, seed=4), duration=3.0)
    assert {k: plain.metrics[k] for k in ("body_acc_rms", "tyre_load_rms")} == \
        {k: result.metrics[k] for k in ("body_acc_rms", "tyre_load_rms")}
