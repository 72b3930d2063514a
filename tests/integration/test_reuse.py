"""One system per worker, reused (issue 28): `cosim.runs.tasks.run_one` on the system this
process keeps (`cosim.engine.execution.Execution` with ``reuse``: the SSP read once, the FMUs
instantiated once and reset with fmi2Reset between runs) gives every record bit for bit the
record of a fresh `Execution` per run (``reuse=False``, what a fresh process runs), for the
Python FMUs and their native twins; an FMU whose fmi2Reset fails is made afresh for every
run, said once in the log."""
import logging

import numpy as np
import pytest

from cosim.runs.tasks import close_executions, kept_execution, run_one

SIGNALS = ("vehicle.a_g", "vehicle.alpha_phi", "damper_FL.F")
SHORT = {"duration": 0.3, "step": 0.001}
#: Passive dampers of 1e6 N*s/m exchanged every 10 ms: the vehicle refuses the infinite
#: damper forces with fmi2Error part way (tests/faults/test_output_folders.py explains why)
FAILS = {"scenario": "passive", "seed": 1, "duration": 2.0, "step": 0.01,
         "damper.passive_damping": 1e6}


def _sweep():
    """Mixed scenarios, seeds and parameters, in an order where each run follows one that
    left its FMUs elsewhere: a fixed parameter changed (the body's mass, the dampers' c_0),
    then the same scenario without it (the FMU's own start value must be back); a run
    that fails part way (fmi2Error), then a good run on the same settings; a run refused
    before it starts (a value out of its range); a second step size (a second system kept)."""
    return [
        {"scenario": "combined", "seed": 1, **SHORT},
        {"scenario": "passive", "seed": 2, **SHORT},
        {"scenario": "skyhook", "seed": 1, "vehicle.sprung_mass": 900.0, **SHORT},
        {"scenario": "skyhook", "seed": 1, **SHORT},
        {"scenario": "combined", "seed": 3, "alpha": 0.3, "damper.c_0": 900.0, **SHORT},
        FAILS,
        {"scenario": "passive", "seed": 1, "duration": 2.0, "step": 0.01},
        {"scenario": "combined", "seed": 2, "damper.c_0": -1.0, **SHORT},
        {"scenario": "combined", "seed": 2, "road_class": "C", **SHORT},
        {"scenario": "combined", "seed": 1, **SHORT},
    ]


def _same(fresh, reused):
    assert [r["status"] for r in reused] == [r["status"] for r in fresh]
    for a, b in zip(fresh, reused):
        assert a["params"] == b["params"]
        assert a["error"] == b["error"], a["params"]
        assert a["metrics"] == b["metrics"], a["params"]  # exact: floats compared with ==
        assert a.get("partial_metrics") == b.get("partial_metrics"), a["params"]
        assert ("series" in a) == ("series" in b)
        for name in a.get("series", {}):
            np.testing.assert_array_equal(b["series"][name], a["series"][name],
                                          err_msg=f"{name} of {a['params']}")


@pytest.mark.parametrize("ssp", ["FullVehicle.ssp", "FullVehicleNative.ssp"])
def test_a_reused_system_gives_every_run_bit_for_bit(native_fmus, ssp):
    system = native_fmus / ssp
    close_executions()
    try:
        fresh = [run_one(spec, system, SIGNALS, reuse=False) for spec in _sweep()]
        reused = [run_one(spec, system, SIGNALS) for spec in _sweep()]
        with kept_execution(system, SHORT["duration"], SHORT["step"], "gauss-seidel") as kept, \
                kept_execution(system, FAILS["duration"], FAILS["step"], "gauss-seidel") as failing:
            pass
    finally:
        close_executions()
    assert [r["status"] for r in fresh].count("failed") == 2, [r["error"] for r in fresh]
    # part way: fmi2Discard (the Python vehicle) or fmi2Error (its twin), with metrics so far
    assert fresh[5]["error"].startswith("CosimError: vehicle: fmi2") and \
        fresh[5]["partial_metrics"]
    _same(fresh, reused)
    # the FMUs were instantiated once per component: every other run reset them, the run
    # after the failed one too (FMI 2.0 allows fmi2Reset after fmi2Error and fmi2Discard)
    assert kept.instantiated == len(kept.components) == 6  # vehicle, 4 dampers, controller
    assert failing.instantiated == len(failing.components)


def test_a_rebuilt_ssp_is_read_again_and_a_system_in_use_is_not_shared(native_fmus,
                                                                        tmp_path):
    """The kept system is the file as it was: a new file at the same path (another system:
    the Python FMUs where the native twins were) is read and loaded again. One in use (by
    another thread of a dask worker) is not handed out twice."""
    import shutil
    system = tmp_path / "car.ssp"
    shutil.copy(native_fmus / "FullVehicleNative.ssp", system)
    settings = (system, SHORT["duration"], SHORT["step"], "gauss-seidel")
    close_executions()
    try:
        spec = {"scenario": "combined", "seed": 1, **SHORT}
        with kept_execution(*settings) as first:
            with kept_execution(*settings) as meanwhile:
                assert meanwhile is not first
        with kept_execution(*settings) as again:
            assert again in (first, meanwhile)
        native = run_one(spec, system, SIGNALS)
        shutil.copy(native_fmus / "FullVehicle.ssp", system)
        python = run_one(spec, system, SIGNALS)
        with kept_execution(*settings) as after:
            assert after not in (first, meanwhile)
            assert after.instantiated == 6  # the Python FMUs, loaded for the run above
    finally:
        close_executions()
    expected = run_one(spec, native_fmus / "FullVehicle.ssp", SIGNALS, reuse=False)
    _same([expected], [python])
    assert native["status"] == python["status"] == "ok"


def test_an_fmu_that_cannot_reset_is_made_afresh_said_once(tmp_path, python_foreign_fmus,
                                                           typed_echo_fmu, caplog):
    """TypedEcho built with ECHO_RESET_FAILS (its fmi2Reset returns fmi2Error) as ``echo`` in
    the typed system of test_anyones_fmus.py, beside the plain TypedEcho ``echo2`` and the
    pythonfmu FMUs, which reset: three runs, each with another gain, give the records of
    fresh runs; echo is instantiated for every run, the others once; one warning."""
    from foreign_fmus import build_typed_echo
    from test_anyones_fmus import write_ssp

    from cosim.engine.execution import Execution
    no_reset = build_typed_echo(tmp_path, name="TypedEchoNoReset",
                                extra_flags=["-DECHO_RESET_FAILS"])
    ssp = write_ssp(tmp_path / "typed.ssp", typed_echo_fmu, python_foreign_fmus,
                    extra={"TypedEchoNoReset": no_reset})
    settings = {"duration": 1.0, "step": 0.1}
    gains = (3.0, -1.5, 0.5)

    fresh = []
    for gain in gains:
        with Execution(ssp, **settings) as ex:
            fresh.append(ex.run(parameters={"echo.gain": gain}, progress=False).data())
    with caplog.at_level(logging.WARNING, logger="cosim"):
        with Execution(ssp, reuse=True, **settings) as ex:
            reused = [ex.run(parameters={"echo.gain": g}, progress=False).data()
                      for g in gains]
            made = ex.instantiated
    for a, b in zip(fresh, reused):
        assert a.keys() == b.keys()
        for name in a:
            np.testing.assert_array_equal(b[name], a[name], err_msg=name)
    assert not np.array_equal(fresh[0]["echo.y"], fresh[1]["echo.y"])  # the gain is used
    said = [r.getMessage() for r in caplog.records if "cannot be reset" in r.getMessage()]
    assert len(said) == 1 and said[0].startswith("echo: TypedEchoNoReset.fmu"), said
    assert "fmi2Reset" in said[0]
    assert made == 4 + (len(gains) - 1)  # source, echo, echo2, sink; then echo each run


@pytest.mark.parametrize("core", ["python", "c"])
def test_the_engine_reuses_its_instances_with_either_loop(native_fmus, core):
    """`Execution` with ``reuse`` on its own, with the Python stepping loop and the C one
    (skipped where the extension is not built): four runs of the native car, each on
    another road and controller, bit for bit those of a fresh `Execution` each."""
    from cosim.car.experiment import run_on
    from cosim.car.road import RoadSpec
    from cosim.engine.core import compiled_core
    from cosim.engine.execution import Execution
    if core == "c" and compiled_core() is None:
        pytest.skip("the C stepping loop (_mrsc_stepcore) is not built")
    system = native_fmus / "FullVehicleNative.ssp"
    cases = [("combined", 1, {}), ("passive", 2, {"vehicle.sprung_mass": 1200.0}),
             ("skyhook", 3, {}), ("combined", 1, {"controller.alpha": 0.9})]
    settings = {"duration": 0.5, "step": 0.001, "core": core}

    def once(ex, scenario, seed, parameters):
        road = RoadSpec("D", 40.0, seed=seed).for_run(0.5, 0.001)
        result = run_on(ex, scenario=scenario, road=road, parameters=parameters,
                        record=SIGNALS, progress=False)
        assert result.loop == core
        return result

    fresh = []
    for case in cases:
        with Execution(system, **settings) as ex:
            fresh.append(once(ex, *case))
    with Execution(system, reuse=True, **settings) as ex:
        reused = [once(ex, *case) for case in cases]
        assert ex.instantiated == 6
    for a, b in zip(fresh, reused):
        assert a.metrics == b.metrics
        for name, series in a.data().items():
            np.testing.assert_array_equal(b.data()[name], series, err_msg=name)
