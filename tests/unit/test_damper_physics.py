"""The MR damper model (eq. 11) against analytic values and an independent Monte Carlo."""
import math

import numpy as np
import pytest

from cosim.figures.damper_loops import write_loops
from cosim.studies.damper_loops import dissipated_energy
from damper_fmu import physics
from damper_fmu.physics import DamperParams

P = DamperParams()


def test_force_is_equation_11_term_by_term():
    p = DamperParams(alpha_0=200, alpha_1=800, c_0=900, c_1=100, beta=20, delta=0.4,
                     stiffness=5000, bias_force=30)
    x, v, i = -0.003, 0.05, 0.5
    # eq. (11) by hand: alpha = 600, c = 950; tanh(20*0.05 + 0.4*(-1)) = tanh(0.6)
    expected = 600 * math.tanh(0.6) + 950 * 0.05 + 5000 * (-0.003) + 30
    assert physics.mr_force(x, v, i, p) == pytest.approx(expected, rel=1e-14)


def test_passive_mode_is_a_plain_viscous_damper():
    assert physics.passive_force(0.3, P) == pytest.approx(1800 * 0.3)


def test_energy_per_cycle_of_a_viscous_damper_is_pi_c_omega_a_squared():
    # analytic: a linear damper dissipates pi * c * omega * A^2 per harmonic cycle
    p = DamperParams(alpha_0=0, alpha_1=0, c_0=1500, c_1=0)
    w = 2 * math.pi * 4
    assert dissipated_energy(p, 0.0, 0.004, 4.0) == pytest.approx(math.pi * 1500 * w * 0.004 ** 2,
                                                                   rel=1e-6)


def test_energy_per_cycle_with_a_sharp_tanh_is_coulomb_plus_viscous():
    # beta -> infinity makes the tanh term a friction force of amplitude alpha:
    # it dissipates 4 * alpha * A per cycle, on top of pi * c * omega * A^2
    p = DamperParams(alpha_0=500, alpha_1=0, c_0=800, c_1=0, beta=5000, delta=0.0)
    w = 2 * math.pi * 4
    expected = 4 * 500 * 0.004 + math.pi * 800 * w * 0.004 ** 2
    assert dissipated_energy(p, 0.0, 0.004, 4.0) == pytest.approx(expected, rel=2e-3)


def test_dissipated_energy_grows_with_current():
    energies = [dissipated_energy(P, i) for i in (0.0, 0.25, 0.5, 0.75, 1.0)]
    assert all(b > a for a, b in zip(energies, energies[1:]))


def test_equivalent_damping_spans_the_papers_optimal_range():
    # Monte Carlo, independent of the quadrature in the code: E[F v] / E[v^2] for Gaussian v
    # at the passive car's RMS suspension velocity; targets 1200 and 2700 N*s/m (paper II.C)
    from cosim.studies.damper_identification import suspension_velocity_rms
    sigma = suspension_velocity_rms()
    rng = np.random.default_rng(7)
    v = rng.normal(0, sigma, 400_000)
    x = rng.normal(0, 0.02, v.size)
    for current, target in ((0.0, 1200.0), (1.0, 2700.0)):
        force = np.array([physics.mr_force(a, b, current, P) for a, b in zip(x[:100_000],
                                                                             v[:100_000])])
        ceq = np.mean(force * v[:100_000]) / np.mean(v[:100_000] ** 2)
        assert ceq == pytest.approx(target, rel=0.01)
        assert physics.equivalent_damping(P, current, sigma) == pytest.approx(target, rel=1e-3)


def test_shipped_defaults_are_the_identified_values():
    from cosim.studies.damper_identification import identify_default
    _, identified = identify_default()
    for name in ("alpha_0", "alpha_1", "c_0", "c_1", "beta", "delta"):
        assert getattr(P, name) == pytest.approx(getattr(identified, name), rel=1e-3), name


def test_suspension_velocity_rms_on_class_d_at_40_kmh():
    # the value the README and the module docstring quote
    from cosim.studies.damper_identification import suspension_velocity_rms
    assert suspension_velocity_rms() == pytest.approx(0.411, abs=0.001)


def test_current_lag_is_first_order():
    # analytic: from 0 towards 1 A, after one time constant 1 - 1/e of the way
    i = 0.0
    for _ in range(10):
        i = physics.lag_step(i, 1.0, 0.001, 0.010)
    assert i == pytest.approx(1 - math.exp(-1), rel=1e-12)
    assert physics.lag_step(0.2, 0.9, 0.001, 0.0) == 0.9  # tau = 0 disables the lag


def test_current_is_clamped_to_zero_and_i_max():
    assert physics.clamp_current(-0.5, P) == 0.0
    assert physics.clamp_current(1.7, P) == P.i_max
    assert physics.clamp_current(0.4, P) == 0.4


@pytest.mark.parametrize("field, value, message", [
    ("beta", 0.0, r"beta must be > 0 s/m and <= 10000 s/m but was 0.0"),
    ("i_max", -1.0, r"i_max must be > 0 A .* but was -1.0"),
    ("time_constant", float("nan"), r"time_constant must be >= 0 s .* but was nan"),
    ("c_0", -5.0, r"c_0 must be >= 0 N\*s/m .* but was -5.0"),
])
def test_parameter_validation_names_field_range_and_value(field, value, message):
    with pytest.raises(ValueError, match=message):
        DamperParams(**{field: value})


def test_damper_loops_are_written_as_csv_and_png(tmp_path):
    paths = write_loops(tmp_path)
    header = paths["csv"].read_text().splitlines()[0].split(",")
    assert header == ["time", "defl", "defl_rate", "F_0.00A", "F_0.25A", "F_0.50A", "F_0.75A",
                      "F_1.00A"]
    data = np.loadtxt(paths["csv"], delimiter=",", skiprows=1)
    assert data[:, 1].max() == pytest.approx(0.004, rel=1e-3)  # 4 mm amplitude
    assert data[:, 2].max() == pytest.approx(0.004 * 2 * math.pi * 4, rel=1e-3)  # 4 Hz
    assert paths["png"].stat().st_size > 10_000
