"""The 7-DOF plant against independent values: the paper, analytic solutions, scipy."""
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from scipy.integrate import solve_ivp

from vehicle_fmu import physics
from vehicle_fmu.physics import PlantModel, VehicleParams

P = VehicleParams()


def test_modal_frequencies_match_the_paper():
    # paper Sec. II.D: heave 1.15, pitch 1.21, roll 1.39 Hz; wheels 6.31, 6.32, 6.78, 6.79 Hz
    paper = [1.15, 1.21, 1.39, 6.31, 6.32, 6.78, 6.79]
    modes = physics.modal_analysis(P)
    got = [m.frequency_hz for m in modes]
    assert got == sorted(got)
    for f, ref in zip(got, paper):
        assert f == pytest.approx(ref, rel=0.005)
    assert [m.label for m in modes[:3]] == ["heave", "pitch", "roll"]
    assert all("wheel hop" in m.label for m in modes[3:])
    assert {m.label.split()[0] for m in modes[3:5]} == {"rear"}  # rear hop 6.31/6.32 Hz


def test_modal_frequencies_from_scipy_generalised_eigenproblem():
    # second implementation: scipy's generalised symmetric eigensolver on (K, M)
    M, _, K, _, _ = physics.system_matrices(P)
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    ref = np.sqrt(w2) / (2 * np.pi)
    got = [m.frequency_hz for m in physics.modal_analysis(P)]
    np.testing.assert_allclose(got, ref, rtol=1e-10)


def test_sign_conventions_of_the_corner_geometry():
    # theta > 0 nose up: front corners rise by l_f*theta, rear corners sink by l_r*theta;
    # phi > 0 left side up: left corners rise by b/2*phi (what eqs. 2, 3 and 13 force together)
    T = physics.corner_geometry(P)
    np.testing.assert_allclose(T @ [0, 0.01, 0], [0.012496, 0.012496, -0.014984, -0.014984])
    np.testing.assert_allclose(T @ [0, 0, 0.01], [0.008075, -0.008075, 0.00805, -0.00805])


def test_damper_force_acts_down_on_the_body_and_up_on_the_wheel():
    # eq. (1): M z_g'' = ... - sum F_MR; eq. (4): m_i z_us'' = ... + F_MR_i
    model = PlantModel(P)
    model.u[4] = 1000.0  # F_MR at FL, positive in extension
    y = dict(zip(physics.OUTPUT_NAMES, model.outputs()))
    assert y["a_g"] == pytest.approx(-1000.0 / P.sprung_mass)
    assert y["alpha_theta"] == pytest.approx(-1000.0 * P.cg_to_front_axle / P.pitch_inertia)
    assert y["alpha_phi"] == pytest.approx(-1000.0 * P.track_front / 2 / P.roll_inertia)
    assert y["a_us_FL"] == pytest.approx(1000.0 / P.unsprung_mass_front)
    assert y["a_us_FR"] == 0.0


def test_expm_against_scipy():
    rng = np.random.default_rng(0)
    A, _ = physics.state_space(P)
    for h in (1e-4, 1e-3, 0.02, 1.0):
        np.testing.assert_allclose(physics.expm(A * h), scipy.linalg.expm(A * h),
                                   rtol=1e-10, atol=1e-12)
    for _ in range(5):
        a = rng.normal(size=(9, 9)) * 3
        np.testing.assert_allclose(physics.expm(a), scipy.linalg.expm(a), rtol=1e-9, atol=1e-9)


def test_zoh_matches_scipy_cont2discrete():
    A, B = physics.state_space(P)
    phi, gamma = physics.discretize_zoh(A, B, 0.001)
    ref = scipy.signal.cont2discrete((A, B, np.eye(14), np.zeros((14, 8))), 0.001, "zoh")
    np.testing.assert_allclose(phi, ref[0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(gamma, ref[1], rtol=1e-9, atol=1e-15)


def test_zoh_step_is_exact_for_held_inputs():
    # a tight-tolerance ODE solution of x' = A x + B u with u held is the reference
    A, B = physics.state_space(P)
    u = np.array([0.01, -0.005, 0.002, 0.0, 300.0, -200.0, 0.0, 50.0])
    model = PlantModel(P)
    model.u[:] = u
    for _ in range(50):
        model.step(0.004)
    sol = solve_ivp(lambda t, x: A @ x + B @ u, (0, 0.2), np.zeros(14), method="DOP853",
                    rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(model.x, sol.y[:, -1], rtol=1e-7, atol=1e-11)


def test_results_do_not_depend_on_how_time_is_split_into_steps():
    u = np.array([0.02, 0.0, 0.01, 0.0, 0.0, 100.0, 0.0, 0.0])
    runs = []
    for steps in ([0.01] * 10, [0.001] * 100, [0.003, 0.007] * 10, [0.1]):
        m = PlantModel(P)
        m.u[:] = u
        for h in steps:
            m.step(h)
        runs.append(m.x.copy())
    for x in runs[1:]:
        np.testing.assert_allclose(x, runs[0], rtol=1e-10, atol=1e-14)


def test_road_step_on_all_wheels_lifts_the_car_rigidly():
    # analytic steady state: every wheel and the body rise by the road step, no rotation
    m = PlantModel(P)
    m.u[:4] = 0.05
    for _ in range(600):
        m.step(0.05)  # 30 s: many time constants of the slowest damped mode
    y = dict(zip(physics.OUTPUT_NAMES, m.outputs()))
    for name in ("z_g", "z_s_FL", "z_s_RR", "z_us_FL", "z_us_RL"):
        assert y[name] == pytest.approx(0.05, rel=1e-6)
    for name in ("theta", "phi", "defl_FL", "tyre_load_dyn_RR", "a_g"):
        assert y[name] == pytest.approx(0.0, abs=1e-7)


def test_free_undamped_mode_oscillates_at_its_natural_frequency():
    # x(t) = shape * cos(w t) exactly for an undamped linear system started in a mode
    params = VehicleParams(passive_damping=0.0)
    for mode in physics.modal_analysis(params)[:4]:
        m = PlantModel(params)
        m.x[:7] = mode.shape
        w = 2 * math.pi * mode.frequency_hz
        h = 0.0013
        for _ in range(500):
            m.step(h)
        np.testing.assert_allclose(m.x[:7], np.array(mode.shape) * math.cos(w * 500 * h),
                                   atol=1e-9)


def test_static_equilibrium_under_gravity():
    q0, loads = physics.static_equilibrium(P)
    g = P.gravity
    L = P.wheelbase
    # statics of a rigid body on two axles (lever rule), left-right symmetric:
    front = P.sprung_mass * g * P.cg_to_rear_axle / L / 2 + P.unsprung_mass_front * g
    rear = P.sprung_mass * g * P.cg_to_front_axle / L / 2 + P.unsprung_mass_rear * g
    np.testing.assert_allclose(loads, [front, front, rear, rear], rtol=1e-9)
    total = (P.sprung_mass + 2 * P.unsprung_mass_front + 2 * P.unsprung_mass_rear) * g
    assert loads.sum() == pytest.approx(total, rel=1e-12)
    # in the absolute frame, gravity plus the springs at q0 give no acceleration
    M, _, K, _, _ = physics.system_matrices(P)
    fg = -g * np.diag(M)
    fg[1:3] = 0
    np.testing.assert_allclose(-K @ q0 + fg, 0, atol=1e-6)


def test_stationary_response_on_class_d_road_is_the_papers_passive_magnitude():
    # covariance analysis of the passive car on ISO class D at 40 km/h against the paper's
    # passive RMS values (Sec. V.A): 1.0059 m/s^2, 0.7099 rad/s^2, 1.6228 rad/s^2.
    # The paper's 20 s realisation and its unstated road details leave a few percent.
    from cosim.studies.damper_identification import stationary_covariance
    rms = stationary_covariance(P)
    assert rms["a_g"] == pytest.approx(1.0059, rel=0.05)
    assert rms["alpha_theta"] == pytest.approx(0.7099, rel=0.05)
    assert rms["alpha_phi"] == pytest.approx(1.6228, rel=0.05)


def test_covariance_analysis_agrees_with_a_time_domain_run():
    # two code paths: Lyapunov equation vs. stepping the ZOH plant on a generated road
    from cosim.studies.damper_identification import stationary_covariance
    from cosim.car.road import generate_road
    road = generate_road("D", 40.0, duration=300.0, dt=0.002, seed=3, mode="independent")
    m = PlantModel(P)
    out = np.empty((len(road.time), len(physics.OUTPUT_NAMES)))
    for k, row in enumerate(road.tracks):
        m.u[:4] = row
        out[k] = m.outputs()
        m.step(0.002)
    keep = road.time > 20.0  # drop the start from rest
    sim = np.sqrt(np.mean(out[keep] ** 2, axis=0))
    ref = stationary_covariance(P)
    for name in ("a_g", "alpha_theta", "alpha_phi", "defl_rate_FL", "tyre_load_dyn_RR"):
        i = physics.OUTPUT_NAMES.index(name)
        assert sim[i] == pytest.approx(ref[name], rel=0.08), name


@pytest.mark.parametrize("field, value, message", [
    ("sprung_mass", -3.0, r"sprung_mass must be > 0 kg and <= 100000 kg but was -3.0"),
    ("pitch_inertia", 0.0, r"pitch_inertia must be > 0 kg\*m\^2"),
    ("tyre_stiffness_rear", float("nan"), r"tyre_stiffness_rear must be > 0 N/m .* but was nan"),
    ("passive_damping", -1.0, r"passive_damping must be >= 0 N\*s/m .* but was -1.0"),
    ("track_front", 50.0, r"track_front must be > 0 m and <= 5 m but was 50.0"),
])
def test_parameter_validation_names_field_range_and_value(field, value, message):
    with pytest.raises(ValueError, match=message):
        VehicleParams(**{field: value})


@pytest.mark.parametrize("h", [0.0, -0.001, float("nan")])
def test_discretisation_rejects_a_bad_step(h):
    A, B = physics.state_space(P)
    with pytest.raises(ValueError, match="step size must be > 0 s"):
        physics.discretize_zoh(A, B, h)
