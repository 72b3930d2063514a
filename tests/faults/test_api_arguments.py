"""The Python API checks its arguments (issue 23, item 9): `cosim.car.experiment.run` and
`cosim.engine.execution.simulate` refuse a bad argument with a `cosim.errors.UsageError` (a
``ValueError``) naming it, what it accepts and the value, the same message the command line
gives, before any FMU loads; never an OverflowError, AttributeError or TypeError from deep
inside, never a run in which time stands still."""
import math

import pytest

from cosim.errors import UsageError

HUGE = 10 ** 400  # an int with no double: math.isfinite(HUGE) raises OverflowError


def _car(system_ssp, **kw):
    from cosim.car.experiment import run
    return run(system_ssp, **{"duration": 0.01, **kw})


def _generic(system_ssp, **kw):
    from cosim.engine.execution import simulate
    return simulate(system_ssp, **{"duration": 0.01, "step": 0.001, **kw})


@pytest.fixture(params=["car.run", "master.simulate"])
def api(request, system_ssp):
    call = _car if request.param == "car.run" else _generic
    return lambda **kw: call(system_ssp, **kw)


@pytest.mark.parametrize("kw, message", [
    ({"duration": HUGE}, r"^duration must be a finite number > 0 s but was an integer of 401 "
                         r"digits \(100000000000\.\.\.\)$"),
    ({"step": HUGE}, r"^step must be a finite number > 0 s but was an integer of 401 digits"),
    ({"parameters": {"controller.alpha": HUGE}},
     r"^controller\.alpha must be a finite number in \[0\.0, 1\.0\] \(Real\) but was an "
     r"integer of 401 digits"),
    ({"scenario": 5}, r"^scenario must be the name of a parameter set or None but was 5 "
                      r"\(int\)$"),
    ({"out_dir": 5}, r"^out_dir must be a folder's path \(str or os\.PathLike\) or None .* "
                     r"but was 5 \(int\)$"),
    ({"t0": float("nan")}, r"^t0 must be a finite number \[s\] but was nan$"),
    ({"t0": HUGE}, r"^t0 must be a finite number \[s\] but was an integer of 401 digits"),
    ({"t0": 1e300}, r"^t0 must be a finite number \[s\] that a step of 0\.001 s advances "
                    r"\(t0 \+ step != t0 in double precision; \|t0\| below about 4\.5e\+12 s\) "
                    r"but was 1e\+300$"),
    ({"t0": "0"}, r"^t0 must be a finite number \[s\] but was '0'$"),
], ids=["duration", "step", "parameter", "scenario", "out_dir", "t0-nan", "t0-huge",
        "t0-1e300", "t0-text"])
def test_a_bad_argument_is_a_usage_error_naming_it(api, kw, message):
    with pytest.raises(UsageError, match=message):
        api(**kw)


def test_the_bound_on_t0_is_where_a_step_stops_advancing():
    # in double precision t + h == t once h is below half the spacing of doubles at t:
    # 2**52 * h is the first t at which a step h of 2**-10 s no longer counts
    from cosim.engine.execution import Execution
    h = 2.0 ** -10
    with pytest.raises(UsageError, match=r"that a step of 0\.0009765625 s advances"):
        Execution.__init__(Execution.__new__(Execution), "no.ssp", duration=h, step=h,
                           t0=2.0 ** 53 * h)
    assert 2.0 ** 53 * h + h == 2.0 ** 53 * h  # the independent fact the refusal rests on
    # below the bound the next check is the system's own (it does not exist)
    with pytest.raises(FileNotFoundError):
        Execution.__init__(Execution.__new__(Execution), "no.ssp", duration=h, step=h,
                           t0=2.0 ** 50 * h)


@pytest.mark.parametrize("system, shown", [(123, "123 (int)"), (None, "None (NoneType)"),
                                           (["fmus/FullVehicle.ssp"],
                                            "['fmus/FullVehicle.ssp'] (list)")])
@pytest.mark.parametrize("call", ["car.run", "master.simulate"])
def test_a_system_that_is_not_a_path_is_named(system, shown, call):
    fn = _car if call == "car.run" else _generic
    with pytest.raises(UsageError, match=r"^system must be a path \(str or os\.PathLike\) to "
                                         r"an \.ssp archive, a folder holding "
                                         r"SystemStructure\.ssd or an \.ssd file but was "
                                         + shown.replace("[", r"\[").replace("]", r"\]")
                                         .replace("(", r"\(").replace(")", r"\)") + "$"):
        fn(system)


@pytest.mark.parametrize("road, shown", [("abc", r"'abc' \(str\)"), (5, r"5 \(int\)"),
                                         ({"time": [0, 1]}, r"\{'time': \[0, 1\]\} \(dict\)")])
def test_a_road_that_is_not_a_road_profile_is_named(system_ssp, road, shown):
    with pytest.raises(UsageError, match=r"^road must be a cosim\.car\.road\.RoadProfile "
                                         r"\(generate_road, read_road_csv; or an object with "
                                         r"its time and sample\(times\)\) or None \(a flat "
                                         r"road\) but was " + shown + "$"):
        _car(system_ssp, road=road)


def test_an_integer_parameter_must_fit_an_fmi2integer():
    # fmi2Integer is a 32-bit int (FMI 2.0.4, fmi2TypesPlatform.h): -2**31 .. 2**31 - 1
    from types import SimpleNamespace

    from cosim.engine.params import check_value
    from cosim.errors import ParameterError
    var = SimpleNamespace(name="c.n", type="Integer", min=None, max=None)
    assert check_value(var, 2 ** 31 - 1) == 2 ** 31 - 1
    assert check_value(var, -2 ** 31) == -2 ** 31
    for value in (2 ** 31, -2 ** 31 - 1, HUGE):
        with pytest.raises(ParameterError, match=r"c\.n must be a whole number from "
                                                 r"-2147483648 to 2147483647 \(an fmi2Integer "
                                                 r"is 32 bits\) \(Integer\)"):
            check_value(var, value)
    # a Real takes an int that has a double
    assert check_value(SimpleNamespace(name="c.x", type="Real", min=None, max=None),
                       2 ** 1000) == math.ldexp(1.0, 1000)


def test_the_api_and_the_cli_say_the_same(system_ssp, tmp_path):
    # the CLI's message for --duration 0 is the API's for duration=0
    from test_usage import _cli
    with pytest.raises(UsageError) as caught:
        _car(system_ssp, duration=0.0)
    code, err = _cli("run", "--system", system_ssp, "--duration", "0", "--out", tmp_path / "o")
    assert code == 2 and str(caught.value) in err, (caught.value, err)
