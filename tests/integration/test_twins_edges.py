"""The twins agree at the edges: the same refusals and the same statuses for the same values,
one table run against both (the Python FMUs and their native twins).

Before: ``vehicle.sprung_mass = 1e-300`` (inside its declared range) ran "ok" with zeros in
the Python twin and was refused by the native one; ``controller.sample_period = 5e-324``
gave fmi2Fatal from the Python twin and fmi2Error from the native one. Each row's expected
outcome is written here from the FMUs' documented behaviour (docs/equations.md: a step the
model cannot take is refused with fmi2Discard and the reason logged), not taken from either
twin.
"""
import pytest

# (parameter, value, the function that refuses, the words of the refusal; None: the run is
# ok in both twins)
TABLE = [
    ("vehicle.sprung_mass", 1e-300, "fmi2DoStep",
     "cannot discretise the plant for the step size 0.001 s"),
    ("vehicle.sprung_mass", 200.0, None, None),  # a light body, still a car
    ("controller.sample_period", 5e-324, "fmi2DoStep",
     "sample_period = 5e-324 s would take inf samples in a step of 0.001 s"),
    ("controller.sample_period", 1e-3, None, None),  # one sample a step
    ("controller.sample_period", 5e-4, None, None),  # two
    # parameters inside their own ranges that cannot be used together: the reason is logged
    # at initialisation and the first step is refused with it (docs/faults.md)
    ("controller.i_passive", 1.5, "fmi2DoStep",
     "fmi2DoStep at t=0.0 s refused: i_passive must be in [i_min, i_max] = [0.0, 1.0] A "
     "but was 1.5"),
    ("controller.f_lowpass", 600.0, "fmi2DoStep",
     "refused: f_lowpass must be in (f_c, 1/(2*sample_period)) = (0.2, 500.0) Hz but was "
     "600.0"),
    ("damper_FL.c_1", -1e6, "fmi2DoStep",
     "refused: c_0 + c_1 * i_max must be >= 0 N*s/m but was -"),
]


def _outcome(system, name, value):
    from cosim.errors import CosimError
    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    road = generate_road("D", 40.0, duration=0.02, dt=0.001, seed=1)
    try:
        result = run(system, scenario="combined", road=road, duration=0.01,
                     parameters={name: value})
    except CosimError as exc:
        return ("failed", exc.function, exc.status, str(exc).split(" s: ", 1)[-1])
    return (result.status, None, None, None)


@pytest.mark.fmu
@pytest.mark.native
@pytest.mark.parametrize("name, value, function, words", TABLE)
def test_both_twins_give_the_same_answer(native_fmus, name, value, function, words):
    python = _outcome(native_fmus / "FullVehicle.ssp", name, value)
    native = _outcome(native_fmus / "FullVehicleNative.ssp", name, value)
    assert python == native  # the same status, function, FMI status and words
    if function is None:
        assert python[0] == "ok"
    else:
        assert python[:3] == ("failed", function, 2)  # fmi2Discard
        assert words in python[3]
