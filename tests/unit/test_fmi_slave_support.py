"""The fast get/set paths of cosim.build.fmi_glue.slave against pythonfmu's own per-variable loops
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


# ------------------------------------------------ the host's callbacks, copied (guard_the_host)

def _fake_pythonfmu_logger(name: bytes):
    """Memory laid out as pythonfmu 0.7.0's Fmi2Logger (g++, x86_64: std::string
    instanceName_ at 16 as data pointer and length, the callbacks pointer f_ at 72), and
    the host's callbacks struct it points at (five pointers)."""
    import ctypes
    logger = (ctypes.c_char * 80)()
    text = ctypes.create_string_buffer(name)
    host = (ctypes.c_void_p * 5)(0x1111, 0x2222, 0x3333, 0, 0x5555)
    base = ctypes.addressof(logger)
    ctypes.c_void_p.from_address(base + 16).value = ctypes.addressof(text)
    ctypes.c_size_t.from_address(base + 24).value = len(name)
    ctypes.c_void_p.from_address(base + 72).value = ctypes.addressof(host)
    return logger, text, host


def test_the_logger_is_pointed_at_a_copy_of_the_hosts_callbacks():
    import ctypes

    import pythonfmu

    from cosim.build.fmi_glue.slave import _own_callbacks
    if pythonfmu.__version__ != "0.7.0":
        pytest.skip(f"the layout is known for pythonfmu 0.7.0, not {pythonfmu.__version__}")
    logger, text, host = _fake_pythonfmu_logger(b"damper_FL")
    base = ctypes.addressof(logger)
    f = ctypes.c_void_p.from_address(base + 72)
    assert _own_callbacks(base, "damper_FL")
    assert f.value != ctypes.addressof(host)
    copy = (ctypes.c_void_p * 5).from_address(f.value)
    host[0] = 0xdead  # the host's struct goes (fmpy's container: it was on its stack)
    assert list(copy) == [0x1111, 0x2222, 0x3333, None, 0x5555]
    # fmi2Reset makes a new slave for the same logger: it keeps the copy
    kept = f.value
    assert _own_callbacks(base, "damper_FL") and f.value == kept
    # not the layout: a name that is not where pythonfmu 0.7.0 keeps it; nothing written
    other, _, other_host = _fake_pythonfmu_logger(b"vehicle")
    address = ctypes.addressof(other)
    assert not _own_callbacks(address, "damper_FR")
    assert ctypes.c_void_p.from_address(address + 72).value == ctypes.addressof(other_host)
    assert not _own_callbacks(None, "x") and not _own_callbacks(0, "x")
