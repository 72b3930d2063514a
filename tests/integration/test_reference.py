"""The monolithic reference (cosim/car/reference.py) against independent results.

Independent checks: eq. (11) as damper_fmu.physics.mr_force evaluates it; the exact
zero-order-hold PlantModel at a small step; the covariance analysis of the passive car
(cosim.studies.damper_identification.stationary_covariance); solve_ivp on the plain discontinuous
equations; a nearly rigid suspension for a locked (stuck) one; the paper's Sec. V.A.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.car import reference as ref
from cosim.car import reference_model as model
from cosim.studies.damper_identification import stationary_covariance
from cosim.car.reference import simulate_reference
from cosim.car.reference_setup import resolve_parameters
from cosim.car.road import RoadProfile, generate_road
from cosim.car.system import SCENARIOS
from damper_fmu.physics import DamperParams, mr_force
from vehicle_fmu import physics as vehicle
from vehicle_fmu.physics import PlantModel, VehicleParams

CORNERS = ("FL", "FR", "RL", "RR")  # written out: the tests' own, not the code's
VEHICLE = [f"vehicle.{n}" for n in vehicle.OUTPUT_NAMES]


@pytest.fixture(autouse=True, scope="module")
def scenarios_of_the_built_system(system_ssp):
    """A scenario name is read from the system's parameter sets, as the master reads it:
    here those of the freshly built FullVehicle.ssp (for the module's fixtures too)."""
    from cosim.car import constants
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(constants, "DEFAULT_SYSTEM", system_ssp)
        yield


def profile(t, tracks):
    return RoadProfile(time=t, tracks=np.column_stack(tracks))


def zoh_outputs(plant, road, t, h):
    """The plant's outputs at the instants t, stepped exactly (ZOH) at h, each sub-step
    holding the mean of the piecewise linear road over it (its value at the midpoint)."""
    sub = round((t[1] - t[0]) / h)
    mids = (t[:-1, None] + (np.arange(sub) + 0.5) * h).ravel()
    held = road.sample(mids).reshape(t.size - 1, sub, 4)
    at = road.sample(t)
    out = np.empty((t.size, len(vehicle.OUTPUT_NAMES)))
    for k in range(t.size):
        plant.u[:4] = at[k]
        out[k] = plant.outputs()
        if k < t.size - 1:
            for j in range(sub):
                plant.u[:4] = held[k, j]
                plant.step(h)
    return out


# --- eq. (11) ---------------------------------------------------------------------------

@pytest.mark.parametrize("params", [
    DamperParams(),  # the identified defaults
    DamperParams(alpha_0=50.0, alpha_1=300.0, c_0=500.0, c_1=-200.0, beta=40.0, delta=0.8,
                 stiffness=2000.0, bias_force=-35.0, i_max=2.0),
])
def test_vectorised_force_is_mr_force(params):
    # reference: damper_fmu.physics.mr_force (eq. 11, scalar, sign(0) = 0), point by point
    rng = np.random.default_rng(5)
    x = rng.normal(0.0, 0.02, 400)
    v = rng.normal(0.0, 0.5, 400)
    i = rng.uniform(0.0, params.i_max, 400)
    x[:40] = 0.0  # sign(0) = 0: no hysteresis term
    v[20:60] = 0.0
    want = [mr_force(a, b, c, params) for a, b, c in zip(x, v, i)]
    np.testing.assert_allclose(model.mr_force_array(x, v, i, params), want, rtol=1e-13,
                               atol=1e-9)


def test_right_hand_side_force_is_mr_force_off_zero():
    # reference: mr_force. The right-hand side evaluates eq. (11) with sign(defl) from the
    # corner's mode (the sign the deflection keeps on a piece), per corner coefficients
    values = {(f"damper_{c}", "alpha_1"): a for c, a in zip(CORNERS, (700.0, 650.0, 720.0,
                                                                       800.0))}
    values[("damper_RR", "stiffness")] = 1500.0
    values[("damper_RL", "time_constant")] = 0.0  # no lag: the clamped command itself
    setup = resolve_parameters("combined", values)
    system = model.ContinuousSystem(setup)
    rng = np.random.default_rng(7)
    i_cmd = np.array([0.3, 1.4, -0.2, 0.8])  # clamped to [0, 1]
    seg = system.segment(0.0, np.zeros(4), np.zeros(4), system.clamp(i_cmd))
    for _ in range(50):
        s = rng.normal(0.0, 0.01, system.N)
        s[vehicle.N_DOF:vehicle.N_STATE] *= 30.0  # velocities
        s[system.n:] = rng.uniform(0.0, 1.0, 4)  # lag states
        mode = model.Mode(side=np.sign(system.Gd @ s), stuck=np.zeros(4, dtype=bool))
        ds, f, cur = system.evaluate(0.0, s, mode, seg)
        d, v = system.Gd @ s, system.Gv @ s
        want_i = np.where(system.lagged, s[system.n:], system.clamp(i_cmd))
        np.testing.assert_allclose(cur, want_i, rtol=0, atol=0)
        want = [mr_force(d[j], v[j], want_i[j], setup.dampers[j]) for j in range(4)]
        np.testing.assert_allclose(f, want, rtol=1e-12, atol=1e-9)
        # the solve_ivp right-hand side is the same function
        np.testing.assert_allclose(system.rhs(mode, seg)(0.0, s), ds, rtol=1e-12, atol=1e-9)


# --- parameters ---------------------------------------------------------------------------

def test_scenarios_map_onto_the_dataclasses():
    # cosim.car.system: the MR dampers carry all damping; passive: viscous dampers of the damper
    # FMU's passive_damping (1800 N*s/m, paper Sec. II.C), the plant's own damping 0
    passive = resolve_parameters("passive")
    assert passive.vehicle.passive_damping == 0.0
    assert passive.passive == (True,) * 4
    assert [d.passive_damping for d in passive.dampers] == [1800.0] * 4
    assert int(passive.controller.strategy) == 0
    combined = resolve_parameters(SCENARIOS["combined"], {"controller.use_observer": False,
                                                          ("damper_RL", "c_0"): 900.0})
    assert combined.passive == (False,) * 4 and int(combined.controller.strategy) == 2
    assert combined.use_observer is False and combined.sample_period == 0.001
    assert [d.c_0 for d in combined.dampers] == [840.0, 840.0, 900.0, 840.0]


@pytest.mark.parametrize("scenario, parameters, message", [
    # a scenario name: the system's parameter set, checked as the master checks it
    ("sporty", None, r"unknown parameter set 'sporty' in system 'FullVehicle'"),
    ("combined", {"controller.alhpa": 0.5},
     r"controller.alhpa: unknown variable in resources/SuspensionController.fmu; did you "
     r"mean 'alpha'"),
    ("combined", {"damper_FR.passive": "yes"}, r"damper_FR\.passive must be true or false"),
    ("combined", {"nodot": 1.0}, r"nodot: names no component \(names are <component>\.<variable>\)"),
    # the values themselves: the reference's own checks
    (SCENARIOS["combined"], {"controller.alhpa": 0.5, ("damper_XX", "c_0"): 1.0},
     r"unknown parameter\(s\) controller\.alhpa, damper_XX\.c_0"),
    (SCENARIOS["combined"], {"vehicle.sprung_mass": -3.0},
     r"vehicle: sprung_mass must be > 0 kg and <= 100000 kg but was -3\.0"),
    (SCENARIOS["combined"], {"damper_FR.passive": "yes"}, r"damper_FR\.passive must be a Boolean"),
    (SCENARIOS["combined"], {"controller.strategy": 7}, r"controller: strategy must be one of"),
    (SCENARIOS["combined"], {"nodot": 1.0}, r"parameter key must be"),
])
def test_bad_parameters_are_named(scenario, parameters, message):
    with pytest.raises(ValueError, match=message):
        resolve_parameters(scenario, parameters)


@pytest.mark.parametrize("kwargs, message", [
    (dict(duration=0.0), r"duration must be a finite number > 0 s but was 0\.0"),
    (dict(duration=float("nan")), r"duration must be a finite number > 0 s"),
    (dict(duration=0.0105), r"duration must be a whole number of sample periods of 0\.001 s"),
    (dict(duration=0.2), r"the road covers \[0\.0, 0\.1\] s but the run needs \[0, 0\.2\] s"),
    (dict(record=["vehicle.a_x"]), r"cannot record 'vehicle\.a_x'"),
    (dict(rtol=-1.0), r"rtol must be a finite number > 0"),
    (dict(sample_period=0.002, parameters={"controller.sample_period": 0.001}),
     r"sample_period = 0\.002 s disagrees with the parameter controller\.sample_period"),
    (dict(road="flat"), r"road must be a cosim\.car\.road\.RoadProfile or None"),
])
def test_bad_arguments_are_named(kwargs, message):
    args = dict(scenario="combined", road=generate_road(duration=0.1), duration=0.01)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        simulate_reference(**args)


# --- at rest --------------------------------------------------------------------------------

@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_flat_road_stays_at_rest(scenario):
    # static equilibrium is the origin of every coordinate (vehicle.physics): on a level
    # road nothing moves, whatever the controller commands
    for road in (None, profile(np.linspace(0.0, 0.2, 201), [np.zeros(201)] * 4)):
        result = simulate_reference(scenario, road, 0.2, record=ref.RECORDABLE)
        assert result.time[0] == 0.0 and result.time[-1] == pytest.approx(0.2)
        assert result.time.size == 201
        for name in VEHICLE + [f"damper_{c}.F" for c in CORNERS]:
            assert np.all(result.series[name] == 0.0), name
        assert all(v == 0.0 for v in result.metrics.values())
        for c in CORNERS:  # currents: skyhook commands I_max at rest (z_s' (z_s' - z_us') = 0)
            i_eff = result.series[f"damper_{c}.I_eff"]
            assert np.all((0.0 <= i_eff) & (i_eff <= 1.0))


# --- the linear (passive) car -------------------------------------------------------------

@pytest.mark.parametrize("road_dt, duration", [(0.001, 2.0), (0.0004, 1.0)])
def test_passive_car_agrees_with_the_exact_zero_order_hold_plant(road_dt, duration):
    # reference: PlantModel (exact ZOH, vehicle.physics) with the plant's own 1800 N*s/m
    # damping, which is what the passive scenario's viscous dampers add. Each sub-step holds
    # the mean of the (piecewise linear) road over it, so the hold's error is O(h^2): 1.6e-6
    # of the largest value at h = 1e-4 s, 4.1e-7 at 5e-5 s; Richardson extrapolation of the two
    # removes it (4.3e-10 left). Road: slow sines on two wheels, started at 0, sampled at the
    # controller's samples or between them (the reference then cuts its intervals).
    T = 0.001
    t = np.arange(round(duration / T) + 1) * T
    tr = np.arange(round(duration / road_dt) + 1) * road_dt
    road = profile(tr, [0.02 * np.sin(2 * np.pi * 1.3 * tr), np.zeros_like(tr),
                        0.01 * np.sin(2 * np.pi * 6.5 * tr) * (tr > 0.5), np.zeros_like(tr)])
    got = simulate_reference("passive", road, duration, record=VEHICLE)  # default tolerances
    np.testing.assert_array_equal(got.time, t)
    coarse, fine = (zoh_outputs(PlantModel(VehicleParams(passive_damping=1800.0)), road, t, h)
                    for h in (1e-4, 5e-5))
    want = (4.0 * fine - coarse) / 3.0
    for i, name in enumerate(VEHICLE):
        scale = np.max(np.abs(want[:, i]))
        assert scale > 0.0, name
        np.testing.assert_allclose(got.series[name], want[:, i], rtol=0, atol=1e-8 * scale,
                                   err_msg=name)


def test_passive_car_matches_the_covariance_analysis():
    # reference: stationary_covariance (Lyapunov equation of the plant with the road filter
    # of eq. 10, four independent tracks), 1800 N*s/m in the plant; the time domain with
    # generate_road(mode="independent") as that analysis assumes. 120 s, one realisation:
    # statistical scatter of a few % (3 seeds gave within 3.5 %), hence ~8 %.
    # The controller is constant in the passive scenario, so a 10 ms sample period (and a
    # road sampled at 10 ms; DOP853, one step per interval) changes little but the speed.
    setup = resolve_parameters("passive")
    assert setup.vehicle.passive_damping + setup.dampers[0].passive_damping == 1800.0
    rms = stationary_covariance(VehicleParams(passive_damping=1800.0))
    duration, T = 120.0, 0.01
    road = generate_road("D", 40.0, duration=duration, dt=T, seed=11, mode="independent")
    m = simulate_reference("passive", road, duration, sample_period=T, method="DOP853",
                           parameters={"controller.use_observer": False}).metrics
    assert m["body_acc_rms"] == pytest.approx(rms["a_g"], rel=0.08)
    assert m["pitch_acc_rms"] == pytest.approx(rms["alpha_theta"], rel=0.08)
    assert m["roll_acc_rms"] == pytest.approx(rms["alpha_phi"], rel=0.08)


# --- the MR dampers' hysteresis term: crossings and sticking ------------------------------

def test_deflection_crossings_agree_with_the_plain_discontinuous_equations():
    # reference: solve_ivp on x' = A x + B u with eq. (11) evaluated by mr_force_array,
    # sign(defl) and all, at tight tolerance (the adaptive step resolves each jump). The
    # reference instead integrates with sign(defl) fixed per piece and switches it at the
    # located zero crossings. 0 A (the widest swings), lagging current, a moving road.
    setup = resolve_parameters("combined")
    system = model.ContinuousSystem(setup)
    run = model.EventIntegrator(system, "RK45", 1e-10, 1e-13)
    rng = np.random.default_rng(3)
    s0 = np.zeros(system.N)
    s0[3:7] = rng.normal(0.0, 0.004, 4)  # wheels displaced ...
    s0[10:14] = rng.normal(0.0, 0.3, 4)  # ... and moving
    s0[system.n:] = 0.4  # lag states, decaying towards the 0 A command
    i_cl = np.zeros(4)
    T, n = 0.001, 300
    tt = np.arange(n + 1) * T
    road = 0.01 * np.sin(2 * np.pi * np.outer(tt, [2.0, 2.7, 3.1, 1.7]) + [0, 1, 2, 3])
    mode = model.Mode(side=np.sign(system.Gd @ s0), stuck=np.zeros(4, dtype=bool))
    s_ref, s_plain = s0.copy(), s0.copy()
    p = system.p
    for k in range(n):
        slope = (road[k + 1] - road[k]) / T
        seg = system.segment(tt[k], road[k], slope, i_cl)
        s_ref = run.advance(tt[k], tt[k + 1], s_ref, mode, seg)

        def plain(t, s, seg=seg):
            d, v = system.Gd @ s, system.Gv @ s
            f = model.mr_force_array(d, v, s[system.n:], p)
            return system.Aa @ s + seg.c0 + seg.c1 * (t - seg.ta) + system.Bfa @ f

        s_plain = solve_ivp(plain, (tt[k], tt[k + 1]), s_plain, method="DOP853", rtol=1e-11,
                            atol=1e-14).y[:, -1]
        err = np.max(np.abs(s_ref - s_plain) / (1e-3 + np.abs(s_plain)))
        assert err < 1e-7, (tt[k + 1], err)  # 1.4e-8 seen
    assert run.n_events >= 8 and run.n_stick == 0  # crossings happened, none stuck


def test_a_locked_suspension_moves_like_a_rigid_one():
    # At rest sign(defl) = 0 and the hysteresis term alpha tanh(delta sign(x)) can hold any
    # force in [-alpha tanh(delta), +alpha tanh(delta)] (263 N at 1 A): a small bump (0.3 mm,
    # 83 N through the tyre) leaves every suspension locked, defl = defl_rate = 0, the body
    # rides on the tyres. Reference: the exact ZOH plant with springs 1e8 N/m (nearly rigid,
    # no damping) at 1e-4 s; it differs by O(k_s / 1e8) from a locked suspension (0.5 % seen).
    values = dict(SCENARIOS["passive"])
    values.update({(f"damper_{c}", "passive"): False for c in CORNERS})
    values[("controller", "i_passive")] = 1.0  # strategy 0 at a constant 1 A
    T, duration = 0.001, 0.5
    t = np.arange(round(duration / T) + 1) * T
    bump = 0.0003 * 0.5 * (1.0 - np.cos(2 * np.pi * np.minimum(t / 0.2, 1.0)))
    road = profile(t, [bump, 0 * t, 0 * t, 0 * t])
    got = simulate_reference(values, road, duration, record=ref.RECORDABLE)
    for c in CORNERS:
        assert np.all(got.series[f"reference.stuck_{c}"] == 1.0)
        assert np.max(np.abs(got.series[f"vehicle.defl_{c}"])) < 1e-15
        assert np.max(np.abs(got.series[f"vehicle.defl_rate_{c}"])) < 1e-12
        band = (185.12 + 717.35) * math.tanh(0.3)  # alpha(1 A) tanh(delta), README table
        assert np.max(np.abs(got.series[f"damper_{c}.F"])) < band
    rigid = PlantModel(VehicleParams(passive_damping=0.0, spring_stiffness_front=1e8,
                                     spring_stiffness_rear=1e8))
    y = zoh_outputs(rigid, road, t, 1e-4)
    for name in ("z_g", "theta", "phi"):
        want = y[:, vehicle.OUTPUT_NAMES.index(name)]
        np.testing.assert_allclose(got.series[f"vehicle.{name}"], want, rtol=0,
                                   atol=0.01 * np.max(np.abs(want)), err_msg=name)


# --- the controllers --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def class_d_runs():
    # 20 s on the project's default road: ISO 8608 class D, 40 km/h, seed 1, rear = front
    # delayed (generate_road defaults, paper Sec. II.B)
    road = generate_road("D", 40.0, duration=20.0, seed=1)
    out = {sc: simulate_reference(sc, road, 20.0) for sc in ("skyhook", "combined")}
    # strategy 0 reads no signal, so its observer can be left out (same run, 10 % faster)
    out["passive"] = simulate_reference("passive", road, 20.0,
                                        parameters={"controller.use_observer": False})
    return out


def test_semi_active_runs_smoke(class_d_runs):
    # a smoke check on one road, not a statistic
    m = {sc: r.metrics for sc, r in class_d_runs.items()}
    for sc, r in class_d_runs.items():
        assert all(math.isfinite(v) and v > 0 for v in r.metrics.values()), sc
        for c in CORNERS:
            assert np.all((r.series[f"controller.I_cmd_{c}"] >= 0.0)
                          & (r.series[f"controller.I_cmd_{c}"] <= 1.0))
    i_sky = class_d_runs["skyhook"].series["controller.I_cmd_FL"]
    assert 0.2 < np.mean(i_sky == 1.0) < 0.8  # skyhook switches, both ways
    # paper Sec. V.A: the combined controller below skyhook alone (0.7825 < 0.8062 m/s^2)
    assert m["combined"]["body_acc_rms"] < m["skyhook"]["body_acc_rms"]


@pytest.mark.xfail(strict=True, reason=(
    "paper Sec. V.A: skyhook and the combined controller lower the body acceleration RMS "
    "by 19.9 % and 22.2 % against the passive 1800 N*s/m damper. With the shipped damper "
    "coefficients and the observer the reference gives the opposite on this road: passive "
    "0.867, skyhook 0.934, combined 0.910 m/s^2 (seeds 1-3, delayed tracks: +3 to +8 %); "
    "the co-simulation shows the same. Reported, not fixed here."))
def test_semi_active_controllers_lower_the_body_acceleration(class_d_runs):
    m = {sc: r.metrics["body_acc_rms"] for sc, r in class_d_runs.items()}
    assert m["skyhook"] < m["passive"] and m["combined"] < m["passive"]


def test_observer_changes_the_run_but_not_wildly():
    # Sec. IV.C: the observer's velocities and angles differ from the true ones (gain 0.973
    # and 18.9 deg lead on the velocities at 1.2 Hz, README), so the currents differ (in 25
    # to 33 % of the samples here); the metrics stay within some 15 % (3 to 7 % here, 4 to
    # 6 % on 20 s runs).
    road = generate_road("D", 40.0, duration=2.0, seed=2)
    on = simulate_reference("combined", road, 2.0)
    off = simulate_reference("combined", road, 2.0, parameters={"controller.use_observer": False})
    assert on.setup.use_observer and not off.setup.use_observer
    differ = np.mean(on.series["controller.I_cmd_FL"] != off.series["controller.I_cmd_FL"])
    assert 0.01 < differ < 0.6
    for name in ("body_acc_rms", "pitch_acc_rms", "roll_acc_rms", "tyre_load_rms"):
        assert on.metrics[name] != off.metrics[name]
        assert on.metrics[name] == pytest.approx(off.metrics[name], rel=0.15), name
