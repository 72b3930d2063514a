"""The controller FMU: hand-worked decisions, sampling and hold, observer, state, errors."""
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmu_helpers import Instance

pytestmark = pytest.mark.fmu
CONTROLLER = "SuspensionController.fmu"
CORNERS = ("FL", "FR", "RL", "RR")


def _controller(fmu_dir, name="controller", **params):
    inst = Instance(fmu_dir / CONTROLLER, name)
    inst.slave.setupExperiment(startTime=0.0)
    for key, value in params.items():
        if isinstance(value, bool):
            inst.slave.setBoolean([inst.vr[key]], [value])
        elif isinstance(value, int):
            inst.slave.setInteger([inst.vr[key]], [value])
        else:
            inst.slave.setReal([inst.vr[key]], [value])
    return inst


def _init(inst):
    inst.slave.enterInitializationMode()
    inst.slave.exitInitializationMode()
    return inst


def test_combined_ideal_hand_worked_case(fmu_dir):
    # FL: skyhook on (v_s * (v_s - v_us) = 0.1 * 0.2 >= 0, eq. 12) -> I_max;
    # attitude: theta = -0.01 (nose down), phi = 0.002: |l_f theta| = 0.0125 >= b_f/2 phi =
    # 0.0016 -> compression; defl_rate = -0.2 < 0 keeps compressing -> I_max (eq. 13);
    # rule (1): both I_max -> 1 A.
    # FR: skyhook on; attitude: the mirrored rule sees theta = -0.01, phi = -0.002: both
    # compress FR; defl_rate = +0.2 >= 0 -> I_min; rule (3): alpha * I_max = 0.75 A.
    # RL: skyhook off (v_s = -0.1, v_s - v_us = 0.1 -> -0.01 < 0) -> I_min; rule (2)/(4) -> 0.
    inst = _init(_controller(fmu_dir, use_observer=False))
    try:
        inst.set(theta=-0.01, phi=0.002, v_s_FL=0.1, v_us_FL=-0.1, defl_rate_FL=-0.2,
                 v_s_FR=0.1, v_us_FR=-0.1, defl_rate_FR=0.2,
                 v_s_RL=-0.1, v_us_RL=-0.2, defl_rate_RL=0.1)
        inst.slave.doStep(0.0, 0.001)
        got = dict(zip(["FL", "FR", "RL"], inst.get("I_cmd_FL", "I_cmd_FR", "I_cmd_RL")))
        assert got == {"FL": 1.0, "FR": 0.75, "RL": 0.0}
        assert inst.get("I_vertical_FL", "I_attitude_FL", "I_attitude_FR") == [1.0, 1.0, 0.0]
        assert inst.get("theta_used", "phi_used") == [-0.01, 0.002]
    finally:
        inst.close()


@pytest.mark.parametrize("strategy, expected", [(0, 0.3), (1, 1.0), (3, 0.0)])
def test_strategies(fmu_dir, strategy, expected):
    # FL: v_s = 0.1, v_us = 0.05: skyhook 0.1 * 0.05 >= 0 -> on (eq. 12); groundhook
    # -v_us * (v_s - v_us) = -0.05 * 0.05 < 0 -> off; passive: the constant i_passive
    inst = _init(_controller(fmu_dir, strategy=strategy, i_passive=0.3, use_observer=False))
    try:
        inst.set(v_s_FL=0.1, v_us_FL=0.05, defl_rate_FL=0.05)
        inst.slave.doStep(0.0, 0.001)
        assert inst.get("I_cmd_FL") == [expected]
    finally:
        inst.close()


@pytest.mark.parametrize("item, reads, ignores", [
    ("centre_of_gravity", "alpha_theta", "a_s_FL"), ("corners", "a_s_FL", "alpha_theta")])
def test_body_input_items_choose_the_accelerometers_they_name(fmu_dir, item, reads, ignores):
    """The body_input Enumeration, set with fmi2SetInteger as FMI 2.0 sets one, by the value
    of the item its model description gives: centre_of_gravity reads a_g, alpha_theta and
    alpha_phi; corners reads a_s_FL .. a_s_RR."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_dir / CONTROLLER))
    var = next(v for v in md.modelVariables if v.name == "body_input")
    value = next(int(i.value) for i in var.declaredType.items if i.name == item)

    def pitch_after(**acc):
        inst = _init(_controller(fmu_dir, body_input=value))
        try:
            inst.set(**acc)
            for k in range(20):
                inst.slave.doStep(k * 0.001, 0.001)
            return inst.get("theta_used")[0]
        finally:
            inst.close()
    # a nose-down pitch acceleration, as the CG sensor and as the front corners see it
    # (a_s = a_g + l_f * alpha_theta at the front, sign of eq. 2)
    seen = {"alpha_theta": dict(alpha_theta=-1.0),
            "a_s_FL": dict(a_s_FL=-1.2, a_s_FR=-1.2, a_s_RL=1.5, a_s_RR=1.5)}
    assert pitch_after(**seen[reads]) < 0.0  # integrated into a nose-down angle
    assert pitch_after(**seen[ignores]) == 0.0  # the other sensors are not read


def test_outputs_are_held_between_samples(fmu_dir):
    # skyhook off for v_s = -0.1, v_us = -0.2 (-0.1 * 0.1 < 0), on for v_s = 0.1, v_us = 0
    inst = _controller(fmu_dir, use_observer=False, strategy=1, sample_period=0.01)
    inst.set(v_s_FL=-0.1, v_us_FL=-0.2)
    _init(inst)
    try:
        history = []
        for k in range(25):
            if k == 3:
                inst.set(v_s_FL=0.1, v_us_FL=0.0)
            inst.slave.doStep(k * 0.001, 0.001)
            history.append(inst.get("I_cmd_FL")[0])
        # samples at 10 ms and 20 ms (steps ending at k = 9, 19): the change at k = 3 shows
        # only from the sample at 10 ms on
        assert history[:9] == [0.0] * 9
        assert history[9:] == [1.0] * 16
    finally:
        inst.close()


def test_observer_results_do_not_depend_on_the_communication_step(fmu_dir):
    def run(h, n):
        inst = _init(_controller(fmu_dir, sample_period=0.001))
        try:
            inst.set(a_g=0.5, alpha_theta=-0.3, alpha_phi=0.2, a_us_FL=2.0, a_us_RR=-1.0)
            for k in range(n):
                inst.slave.doStep(k * h, h)
            return inst.get("theta_used", "phi_used", *[f"defl_rate_used_{c}" for c in CORNERS])
        finally:
            inst.close()
    ref = run(0.001, 50)
    np.testing.assert_allclose(run(0.005, 10), ref, rtol=1e-12)
    np.testing.assert_allclose(run(0.01, 5), ref, rtol=1e-12)
    assert ref[0] < 0 < ref[1]  # pitch acceleration < 0 integrates to theta < 0


def test_controller_state_round_trip_includes_the_observer(fmu_dir):
    inst = _init(_controller(fmu_dir))
    try:
        def drive(t0, n):
            out = []
            for k in range(n):
                t = t0 + k * 0.001
                inst.set(a_g=np.sin(7 * t), alpha_phi=np.cos(5 * t), a_us_FL=3 * np.sin(40 * t))
                inst.slave.doStep(t, 0.001)
                out.append(inst.get("I_cmd_FL", "theta_used", "phi_used", "defl_rate_used_FL"))
            return out
        drive(0.0, 30)
        state = inst.slave.getFMUstate()
        first = drive(0.03, 30)
        inst.slave.setFMUstate(state)
        assert drive(0.03, 30) == first
    finally:
        inst.close()


def test_two_controllers_are_independent(fmu_dir):
    a = _init(_controller(fmu_dir, "a", use_observer=False, strategy=1))
    b = _init(_controller(fmu_dir, "b", use_observer=False, strategy=0, i_passive=0.5))
    try:
        a.set(v_s_FL=0.1)
        b.set(v_s_FL=0.1)
        a.slave.doStep(0, 0.001)
        b.slave.doStep(0, 0.001)
        assert a.get("I_cmd_FL") == [1.0] and b.get("I_cmd_FL") == [0.5]
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("params, message", [
    (dict(strategy=7), "strategy must be one of 0 .* but was 7"),
    (dict(alpha=1.5), r"alpha must be in \[0, 1\] but was 1.5"),
    (dict(i_passive=2.0), r"i_passive must be in \[i_min, i_max\]"),
    (dict(sample_period=0.0), "sample_period must be finite and > 0 s but was 0.0"),
])
def test_bad_parameters_are_refused_with_a_message(fmu_dir, params, message):
    import re
    inst = _init(_controller(fmu_dir, **params))
    try:
        with pytest.raises(FMICallException):
            inst.slave.doStep(0.0, 0.001)
        assert any(re.search(message, m) for m in inst.errors()), inst.errors()
        # logged once while it stands, then named again by the refused step
        assert sum(bool(re.fullmatch(message, m)) for m in inst.errors()) <= 1
    finally:
        inst.close()


def test_nan_input_is_refused(fmu_dir):
    inst = _init(_controller(fmu_dir))
    try:
        inst.set(a_us_RR=float("nan"))
        assert any("a_us_RR must be a finite number but was nan" in m for m in inst.errors())
        with pytest.raises(FMICallException):
            inst.slave.doStep(0.0, 0.001)
    finally:
        inst.close()


@pytest.mark.libcosim
def test_controller_runs_in_libcosim(fmu_dir):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(step_size=1_000_000)
    c = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_dir / CONTROLLER),
                                           instance_name="controller"))
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(c)}
    ex.boolean_initial_value(c, vr["use_observer"], False)
    ex.real_initial_value(c, vr["v_s_FL"], 0.1)
    ex.real_initial_value(c, vr["v_us_FL"], -0.1)
    ex.real_initial_value(c, vr["v_s_FR"], -0.1)
    ex.real_initial_value(c, vr["v_us_FR"], -0.2)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    assert ex.simulate_until(10_000_000)
    # FL: skyhook on, attitude (theta = phi = 0, v = 0 >= 0: extension side) on -> 1 A;
    # FR: skyhook off (-0.1 * 0.1 < 0) -> rule (4): I_min = 0 A
    assert obs.last_real_values(c, [vr["I_cmd_FL"], vr["I_cmd_FR"]]) == [1.0, 0.0]
