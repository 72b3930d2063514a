"""The fast get/set paths of fmi_slave_support against pythonfmu's own per-variable loops
(the independent implementation), on the damper and vehicle slaves in-process."""
import math

import pytest
from pythonfmu import Fmi2Slave

from damper_fmu.mr_damper import MRDamper
from vehicle_fmu import physics
from vehicle_fmu.vehicle_plant import INPUT_NAMES, VehiclePlant


def _started(cls):
    slave = cls(instance_name="s", resources="/tmp", visible=False)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return slave


def _vr(slave, names):
    by_name = {v.name: v.value_reference for v in slave.vars.values()}
    return [by_name[n] for n in names]


def test_fast_get_of_any_subset_in_any_order_equals_pythonfmus_loop():
    plant = _started(VehiclePlant)
    plant.set_real(_vr(plant, INPUT_NAMES), [0.01, -0.02, 0.005, 0.0, 120.0, -80.0, 40.0, 5.0])
    plant.do_step(0.0, 0.001)
    names = list(physics.OUTPUT_NAMES)
    for subset in (names, names[5:17], names[::-3], [names[7]], names[3:4] + names[:2]):
        vrs = _vr(plant, subset)
        for _ in range(2):  # the first call makes the plan, the second uses it
            assert plant.get_real(list(vrs)) == Fmi2Slave.get_real(plant, vrs)


def test_fast_set_of_a_subset_out_of_order_stores_like_pythonfmus_loop():
    fast, slow = _started(MRDamper), _started(MRDamper)
    names = ["defl_rate", "I_cmd"]
    for values in ([0.3, 0.7], [-0.1, 0.2]):
        fast.set_real(_vr(fast, names), values)
        Fmi2Slave.set_real(slow, _vr(slow, names), values)
        assert fast._in == slow._in
        outs = _vr(fast, ["F", "I_eff"])
        assert fast.get_real(outs) == Fmi2Slave.get_real(slow, outs)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_input_is_refused_by_name_and_the_step_discarded(bad):
    damper = _started(MRDamper)
    vrs = _vr(damper, ["I_cmd", "defl", "defl_rate"])
    damper.set_real(vrs, [0.5, 0.01, 0.1])
    damper.set_real(vrs, [0.5, 0.01, bad])
    assert damper._in == [0.5, 0.01, 0.1]  # the bad value is not stored
    assert "defl_rate must be a finite number" in damper._errors.errors["defl_rate"]
    assert damper.do_step(0.0, 0.001) is False  # fmi2Discard
    damper.set_real(vrs, [0.5, 0.01, 0.2])  # fixed: the error clears, stepping resumes
    assert not damper._errors.errors and damper.do_step(0.0, 0.001) is True


def test_finite_values_whose_sum_overflows_are_still_accepted():
    plant = _started(VehiclePlant)
    vrs = _vr(plant, INPUT_NAMES[4:6])
    plant.set_real(vrs, [1.5e308, 1.5e308])  # sum = inf: the per-value path takes them
    assert list(plant._model.u[4:6]) == [1.5e308, 1.5e308]
    assert not plant._errors.errors


def test_a_step_outside_the_stepping_phase_or_not_positive_is_refused():
    damper = MRDamper(instance_name="s", resources="/tmp", visible=False)
    assert damper.do_step(0.0, 0.001) is False  # not initialised
    damper.enter_initialization_mode()
    damper.exit_initialization_mode()
    for h in (0.0, -0.001, math.nan, math.inf):
        assert damper.do_step(0.0, h) is False, h
    assert damper.do_step(0.0, 0.001) is True
