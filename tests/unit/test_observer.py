"""Unit tests of controller_fmu.observer (paper Sec. IV.C)."""

import ast
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as sig

from controller_fmu import observer as ob
from controller_fmu.control_laws import corner_arms, to_corners
from controller_fmu.observer import (
    STATE_NAMES,
    BodyAccelerationInput,
    ObserverParams,
    StateObserver,
    bilinear,
    cg_from_corners,
    corner_pseudo_inverse,
    design_filters,
)

DEFAULT = ObserverParams()
# Corner geometry written out from the project conventions (control_laws docstring), so that the
# observer's own corner_arms/to_corners are checked against an independent copy.
LF, LR, BF, BR = 1.2496, 1.4984, 1.615, 1.61  # paper Sec. II.C [m]
G = np.array([[1.0, LF, BF / 2], [1.0, LF, -BF / 2], [1.0, -LR, BR / 2], [1.0, -LR, -BR / 2]])


def test_imports_only_the_standard_library():
    # The module runs inside an FMU in other people's Pythons (brief): stdlib imports only.
    tree = ast.parse(Path(ob.__file__).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots = [alias.name.split(".")[0] for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level > 0:
                continue  # relative import inside controller_fmu
            roots = [node.module.split(".")[0]]
        else:
            continue
        for root in roots:
            assert root in sys.stdlib_module_names or root == "__future__", root


# --- parameters -----------------------------------------------------------------------------------

def test_defaults():
    # brief: f_c 0.2 Hz (below the 1.15 Hz body modes), low-pass 25 Hz (above the 6-7 Hz hop)
    assert (DEFAULT.f_c, DEFAULT.f_lowpass) == (0.2, 25.0)
    assert DEFAULT.body_input is BodyAccelerationInput.CG
    assert DEFAULT.deflection_rate_from_height is False
    assert (DEFAULT.l_f, DEFAULT.l_r, DEFAULT.b_f, DEFAULT.b_r) == (LF, LR, BF, BR)


@pytest.mark.parametrize("kwargs, message", [
    (dict(sample_period=0.0), r"sample_period must be finite and > 0 s but was 0\.0"),
    (dict(sample_period=float("nan")), r"sample_period must be finite and > 0 s but was nan"),
    (dict(f_c=0.0), r"f_c must be finite and > 0 Hz but was 0\.0"),
    (dict(f_c=30.0), r"f_lowpass must be in \(f_c, 1/\(2\*sample_period\)\) = \(30\.0, 500\.0\) Hz"
                     r" but was 25\.0"),
    (dict(f_lowpass=500.0), r"f_lowpass must be in .* = \(0\.2, 500\.0\) Hz but was 500\.0"),
    (dict(sample_period=0.04), r"f_lowpass must be in .* = \(0\.2, 12\.5\) Hz but was 25\.0"),
    (dict(body_input=2), r"body_input must be one of 0 \(CG\), 1 \(CORNERS\) but was 2"),
    (dict(deflection_rate_from_height="yes"),
     r"deflection_rate_from_height must be True or False but was 'yes'"),
    (dict(l_r=0.0), r"l_r must be finite and > 0 m but was 0\.0"),
])
def test_validation_messages(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ObserverParams(**kwargs)


# --- filter coefficients against a second implementation --------------------------------------------

def _continuous(params):
    """Continuous H(s) of the module docstring, (num, den) highest power first."""
    T = params.sample_period
    wc = 2 * np.pi * params.f_c
    wp = 2 / T * np.tan(np.pi * params.f_lowpass * T)  # pre-warped Butterworth cut-off
    butter = [1.0, np.sqrt(2) * wp, wp**2]
    return dict(lowpass=([wp**2], butter), integrator=([1.0, 0.0], [1.0, 2 * wc, wc**2]),
                leaky=([1.0], [1.0, wc]), derivative=([wp**2, 0.0], butter))


@pytest.mark.parametrize("params", [DEFAULT, ObserverParams(sample_period=0.002, f_c=0.1,
                                                            f_lowpass=40.0)])
def test_coefficients_match_scipy(params):
    design = design_filters(params)
    fs = 1 / params.sample_period
    for name, (num, den) in _continuous(params).items():
        b_ref, a_ref = sig.bilinear(num, den, fs=fs)  # scipy's Tustin, a second implementation
        b, a = getattr(design, name)
        np.testing.assert_allclose(a, a_ref, rtol=1e-12, atol=1e-15, err_msg=name)
        np.testing.assert_allclose(b, b_ref, rtol=1e-10, atol=1e-15 * abs(b_ref).max(),
                                   err_msg=name)
    # the Butterworth low-pass is also scipy's own (pre-warped) design, a third source
    b_ref, a_ref = sig.butter(2, params.f_lowpass, fs=fs)
    np.testing.assert_allclose(design.lowpass[0], b_ref, rtol=1e-10)
    np.testing.assert_allclose(design.lowpass[1], a_ref, rtol=1e-12)
    # exact zero at z = 1 (DC) of the band-limited integrator and the derivative
    assert sum(design.integrator[0]) == 0.0
    assert sum(design.derivative[0]) == 0.0


def test_bilinear_general_order_matches_scipy():
    num, den = [0.5, -1.0, 2.0, 3.0], [1.0, 4.0, 6.0, 8.0]
    b_ref, a_ref = sig.bilinear(num, den, fs=200.0)
    b, a = bilinear(num, den, 1 / 200.0)
    np.testing.assert_allclose(b, b_ref, rtol=1e-12)
    np.testing.assert_allclose(a, a_ref, rtol=1e-12)


# --- sine responses ------------------------------------------------------------------------------------

F_BODY, F_WHEEL = 1.2, 6.5  # [Hz]: near the body modes (1.15-1.39 Hz) and the wheel hop (6.3-6.8 Hz)
# amplitude [m/s^2 or rad/s^2], phase [rad] of the input accelerations
BODY = dict(heave=(1.0, 0.3), pitch=(0.7, 1.1), roll=(1.6, -0.7))
WHEELS = [(10.0, 0.2), (8.0, 0.9), (12.0, -1.3), (9.0, 2.0)]
DURATION, WINDOW = 30.0, 5.0  # [s]: transients ~ (wc*t)**2*exp(-wc*t) < 1e-8 after 25 s


def _simulate(params, body, wheels, n):
    obs = StateObserver(params)
    return [obs.step(body[k], wheels[k]) for k in range(n)]


@pytest.fixture(scope="module")
def sine_run():
    T = DEFAULT.sample_period
    n = round(DURATION / T)
    t = np.arange(n) * T
    body = np.stack([A * np.sin(2 * np.pi * F_BODY * t + p) for A, p in BODY.values()], axis=1)
    wheels = np.stack([A * np.sin(2 * np.pi * F_WHEEL * t + p) for A, p in WHEELS], axis=1)
    out = _simulate(DEFAULT, body.tolist(), wheels.tolist(), n)
    return t, out


def _fit(t, y, f):
    """Least-squares amplitude and phase of y = R*sin(2*pi*f*t + psi) + c."""
    w = 2 * np.pi * f
    X = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], axis=1)
    (cs, cc, c0), *_ = np.linalg.lstsq(X, y, rcond=None)
    return np.hypot(cs, cc), np.arctan2(cc, cs), c0


def _analytic(params, f, path):
    """Discrete response at f, from the continuous H(s) at the Tustin-warped frequency
    Omega = (2/T)*tan(w*T/2) (an identity of the bilinear transform), as a ratio to the TRUE
    integral 1/(jw) (path 'velocity') or 1/(jw)**2 (path 'angle')."""
    T = params.sample_period
    w = 2 * np.pi * f
    W = 2 / T * np.tan(w * T / 2)
    wc = 2 * np.pi * params.f_c
    wp = 2 / T * np.tan(np.pi * params.f_lowpass * T)
    s = 1j * W
    h_lp = wp**2 / (s**2 + np.sqrt(2) * wp * s + wp**2)
    h = h_lp * s / (s + wc) ** 2
    if path == "velocity":
        return h * (1j * w)
    return h / (s + wc) * (1j * w) ** 2


def _freqz(params, f, path):
    """The same ratio from scipy.signal.freqz of scipy.signal.bilinear coefficients."""
    fs = 1 / params.sample_period
    c = _continuous(params)
    sections = ["lowpass", "integrator"] + (["leaky"] if path == "angle" else [])
    h = 1.0
    for name in sections:
        b, a = sig.bilinear(*c[name], fs=fs)
        h = h * sig.freqz(b, a, worN=[f], fs=fs)[1][0]
    w = 2 * np.pi * f
    return h * (1j * w if path == "velocity" else (1j * w) ** 2)


@pytest.mark.parametrize("f", [F_BODY, F_WHEEL])
@pytest.mark.parametrize("path", ["velocity", "angle"])
def test_analytic_response_equals_freqz(f, path):
    assert _analytic(DEFAULT, f, path) == pytest.approx(_freqz(DEFAULT, f, path), rel=1e-9)


def test_analytic_response_deviation_from_true_integral():
    # Module docstring, in polar form: H_v(jw)/(1/(jw)) = 1/(1 - j*wc/w)**2 has gain
    # w**2/(w**2 + wc**2) and lead 2*atan(wc/w); the angle path the power 3/2 and 3*atan(wc/w).
    # The discrete filters are these at the warped W = (2/T)*tan(w*T/2) (ratio w/W per
    # integration for the trapezoidal rule), times a Butterworth whose frequency ratio is
    # r_d = tan(w*T/2)/tan(pi*f_lowpass*T) because its cut-off is pre-warped.
    T, w = DEFAULT.sample_period, 2 * np.pi * F_BODY
    W = 2 / T * np.tan(w * T / 2)
    wc = 2 * np.pi * DEFAULT.f_c
    r_d = np.tan(w * T / 2) / np.tan(np.pi * DEFAULT.f_lowpass * T)
    lp_gain = 1 / np.sqrt((1 - r_d**2) ** 2 + 2 * r_d**2)
    lp_lag = np.arctan2(np.sqrt(2) * r_d, 1 - r_d**2)
    h = _analytic(DEFAULT, F_BODY, "velocity")
    assert abs(h) == pytest.approx(W**2 / (W**2 + wc**2) * (w / W) * lp_gain, rel=1e-12)
    assert np.angle(h) == pytest.approx(2 * np.arctan(wc / W) - lp_lag, abs=1e-12)
    h = _analytic(DEFAULT, F_BODY, "angle")
    assert abs(h) == pytest.approx((W**2 / (W**2 + wc**2)) ** 1.5 * (w / W) ** 2 * lp_gain,
                                   rel=1e-12)
    assert np.angle(h) == pytest.approx(3 * np.arctan(wc / W) - lp_lag, abs=1e-12)
    # The rounded numbers quoted in the module docstring (hand-computed: 1.2**2/(1.2**2 + 0.2**2)
    # = 0.97297, 2*atan(1/6) = 18.92 deg, 3*atan(1/6) = 28.39 deg, Butterworth lag
    # atan2(sqrt(2)*0.048, 1 - 0.048**2) = 3.89 deg); the pre-warping lowers r by about
    # tan(pi*25*T)/(pi*25*T) - 1 = 0.21 %, the trapezoidal warping W/w - 1 is only 4.7e-6.
    assert W**2 / (W**2 + wc**2) == pytest.approx(0.97297, abs=1e-5)
    assert np.degrees(2 * np.arctan(wc / W)) == pytest.approx(18.92, abs=0.005)
    assert np.degrees(3 * np.arctan(wc / W)) == pytest.approx(28.39, abs=0.005)
    assert np.degrees(lp_lag) == pytest.approx(3.89, abs=0.01)
    assert r_d / (F_BODY / DEFAULT.f_lowpass) - 1 == pytest.approx(-2.05e-3, rel=0.01)


def _check(t, y, f, amplitude, phase, true_power, path):
    """Fit the steady state of y and compare with the true integral (power 1: velocity,
    2: angle) of A*sin(w*t + phase) times the analytic filter ratio."""
    w = 2 * np.pi * f
    sel = t >= t[-1] - WINDOW
    R, psi, c0 = _fit(t[sel], np.asarray(y)[sel], f)
    ratio = _analytic(DEFAULT, f, path)
    true_amplitude = amplitude / w**true_power  # |integral| of the sine
    true_phase = phase - true_power * np.pi / 2  # each integral lags by 90 deg
    assert R == pytest.approx(true_amplitude * abs(ratio), rel=1e-7)
    assert np.angle(np.exp(1j * (psi - true_phase - np.angle(ratio)))) == pytest.approx(0, abs=1e-7)
    assert abs(c0) < 1e-8 * true_amplitude  # no offset: the integration does not drift


def test_body_sine_velocity_and_angle(sine_run):
    t, out = sine_run
    A, p = BODY["heave"]
    _check(t, [o.zdot_g for o in out], F_BODY, A, p, 1, "velocity")
    A, p = BODY["pitch"]
    _check(t, [o.theta_dot for o in out], F_BODY, A, p, 1, "velocity")
    _check(t, [o.theta for o in out], F_BODY, A, p, 2, "angle")
    A, p = BODY["roll"]
    _check(t, [o.phi_dot for o in out], F_BODY, A, p, 1, "velocity")
    _check(t, [o.phi for o in out], F_BODY, A, p, 2, "angle")


def test_wheel_sine_velocity(sine_run):
    t, out = sine_run
    for k, (A, p) in enumerate(WHEELS):
        _check(t, [o.zdot_us[k] for o in out], F_WHEEL, A, p, 1, "velocity")


def test_corner_velocities_and_deflection_rates(sine_run):
    _, out = sine_run
    cg = np.array([(o.zdot_g, o.theta_dot, o.phi_dot) for o in out])
    zdot_s = np.array([o.zdot_s for o in out])
    zdot_us = np.array([o.zdot_us for o in out])
    v = np.array([o.v for o in out])
    np.testing.assert_allclose(zdot_s, cg @ G.T, rtol=0, atol=1e-14)  # rigid-body geometry
    np.testing.assert_array_equal(v, zdot_s - zdot_us)  # paper Sec. IV.C: v = zdot_s - zdot_us


def test_deflection_rate_from_height_sensor():
    # H_x = s*H_lp: ratio to the true derivative jw is (jW/jw)*H_lp(jW) at the warped W.
    params = ObserverParams(deflection_rate_from_height=True)
    T, f, X, p0 = params.sample_period, F_BODY, 0.02, 0.4  # [s], [Hz], [m], [rad]
    n = round(4.0 / T)  # the 25 Hz Butterworth settles in < 0.1 s
    t = np.arange(n) * T
    x = X * np.sin(2 * np.pi * f * t + p0)
    obs = StateObserver(params)
    out = [obs.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), [xi, -xi, 2 * xi, 0.0]) for xi in x]
    w = 2 * np.pi * f
    W = 2 / T * np.tan(w * T / 2)
    wp = 2 / T * np.tan(np.pi * params.f_lowpass * T)
    ratio = (W / w) * wp**2 / ((1j * W) ** 2 + np.sqrt(2) * wp * 1j * W + wp**2)
    sel = t >= 2.0
    for k, scale in enumerate((1.0, -1.0, 2.0)):
        R, psi, _ = _fit(t[sel], np.array([o.v[k] for o in out])[sel], f)
        assert R == pytest.approx(abs(scale) * X * w * abs(ratio), rel=1e-7)
        true_phase = p0 + np.pi / 2 + (np.pi if scale < 0 else 0.0)  # derivative leads 90 deg
        assert np.angle(np.exp(1j * (psi - true_phase - np.angle(ratio)))) == pytest.approx(
            0, abs=1e-7)
    assert max(abs(o.v[3]) for o in out) == 0.0
    with pytest.raises(ValueError, match=r"deflection must have 4 values .* but was None"):
        obs.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))


# --- constant bias ---------------------------------------------------------------------------------------

def test_constant_bias_does_not_drift():
    # A plain integrator would drift to b*60 s = 3 m/s (velocity) and b*60**2/2 = 90 rad (angle).
    b = 0.05  # accelerometer bias [m/s^2] and [rad/s^2]
    T = DEFAULT.sample_period
    n = round(60.0 / T)
    obs = StateObserver()
    body, wheels = (b, -b, b), (b, b, -b, b)
    out = [obs.step(body, wheels) for _ in range(n)]
    last = out[-1]
    finals = [last.zdot_g, last.theta_dot, last.phi_dot, last.theta, last.phi,
              *last.zdot_us, *last.zdot_s, *last.v]
    # final-value theorem: zero; exp(-wc*60 s) = exp(-75) leaves only rounding
    assert max(abs(x) for x in finals) < 1e-12
    # the transients are the analytic ones of the module docstring (the 25 Hz low-pass only
    # delays them by ~9 ms, which leaves their peaks unchanged to ~1e-4)
    wc = 2 * np.pi * DEFAULT.f_c
    assert max(o.zdot_g for o in out) == pytest.approx(b / (np.e * wc), rel=1e-3)
    assert -min(o.theta for o in out) == pytest.approx(2 * b / (np.e**2 * wc**2), rel=1e-3)


# --- corner accelerometers --------------------------------------------------------------------------------

def test_pseudo_inverse_matches_numpy():
    a, s = G[:, 1], G[:, 2]
    P = np.array(corner_pseudo_inverse(a.tolist(), s.tolist()))
    np.testing.assert_allclose(P, np.linalg.pinv(G), rtol=1e-12, atol=1e-14)


def test_corner_input_recovers_a_rigid_body_field_exactly():
    rng = np.random.default_rng(4)
    pinv = corner_pseudo_inverse(G[:, 1].tolist(), G[:, 2].tolist())
    for cg in rng.normal(0.0, [2.0, 1.5, 3.0], size=(200, 3)):
        corners = G @ cg  # consistent rigid-body field: z''_s_i = z''_g + a_i*theta'' + s_i*phi''
        np.testing.assert_allclose(cg_from_corners(corners.tolist(), pinv), cg,
                                   rtol=0, atol=1e-14 * np.abs(cg).max() * 10)
    # and an inconsistent (twisting) field gives the least-squares solution
    corners = np.array([1.0, -2.0, 0.5, 3.0])
    np.testing.assert_allclose(cg_from_corners(corners.tolist(), pinv),
                               np.linalg.lstsq(G, corners, rcond=None)[0], rtol=1e-12)


def test_corner_mode_observer_equals_cg_mode():
    rng = np.random.default_rng(5)
    cg_obs = StateObserver(DEFAULT)
    corner_obs = StateObserver(ObserverParams(body_input=BodyAccelerationInput.CORNERS))
    for cg, wheels in zip(rng.normal(size=(2000, 3)), rng.normal(size=(2000, 4))):
        a = cg_obs.step(cg.tolist(), wheels.tolist())
        b = corner_obs.step((G @ cg).tolist(), wheels.tolist())
        np.testing.assert_allclose(np.hstack([np.ravel(x) for x in b]),
                                   np.hstack([np.ravel(x) for x in a]), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match=r"body_acc must have 4 values for body_input CORNERS "
                                         r"but had 3"):
        corner_obs.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))


# --- state ---------------------------------------------------------------------------------------------------

def test_state_round_trip_gives_identical_outputs():
    params = ObserverParams(deflection_rate_from_height=True)
    rng = np.random.default_rng(6)
    inputs = [(rng.normal(size=3).tolist(), rng.normal(size=4).tolist(),
               rng.normal(size=4).tolist()) for _ in range(800)]
    obs = StateObserver(params)
    for u in inputs[:500]:
        obs.step(*u)
    state = obs.get_state()
    assert len(state) == StateObserver.STATE_SIZE == len(STATE_NAMES) == 38
    assert all(type(x) is float for x in state) and any(x != 0.0 for x in state)
    first = [obs.step(*u) for u in inputs[500:]]
    obs.set_state(state)  # rollback
    again = [obs.step(*u) for u in inputs[500:]]
    fresh = StateObserver(params)
    fresh.set_state(list(state))  # restored into another instance
    other = [fresh.step(*u) for u in inputs[500:]]
    assert first == again == other


def test_get_state_is_a_copy_and_reset_zeroes():
    obs = StateObserver()
    obs.step((1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0))
    state = obs.get_state()
    state[0] = 123.0
    assert obs.get_state()[0] != 123.0
    obs.reset()
    assert obs.get_state() == [0.0] * 38
    assert obs.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)).theta == 0.0


def test_set_state_rejects_a_wrong_length():
    with pytest.raises(ValueError, match=r"state must have 38 floats but had 5"):
        StateObserver().set_state([0.0] * 5)


def test_step_rejects_wrong_input_lengths():
    obs = StateObserver()
    with pytest.raises(ValueError, match=r"body_acc must have 3 values for body_input CG but had 4"):
        obs.step((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"wheel_acc must have 4 values but had 2"):
        obs.step((0.0, 0.0, 0.0), (0.0, 0.0))


# --- the fast step against one section at a time -----------------------------------------------------------

def _exact(values):
    """Floats as hex strings: equal iff bit for bit equal (0.0 and -0.0 differ)."""
    out = []
    for x in values:
        out.extend(_exact(x) if isinstance(x, tuple) else [float(x).hex()])
    return out


class _SectionBySection:
    """StateObserver.step written the plain way, as the specification of its arithmetic: one
    call per filter section in direct form II transposed, the state a flat list in STATE_NAMES
    order, the corner map by control_laws.to_corners."""

    def __init__(self, params):
        self.params = params
        self.filters = design_filters(params)
        self.a, self.s = corner_arms(params.l_f, params.l_r, params.b_f, params.b_r)
        self.pinv = corner_pseudo_inverse(self.a, self.s)
        self.z = [0.0] * len(STATE_NAMES)

    def section(self, coefficients, k, x):
        (b0, *b), (_, *a) = coefficients
        z = self.z
        y = b0 * x + z[k]
        if len(b) == 2:  # second order: state z[k], z[k + 1]
            z[k] = b[0] * x - a[0] * y + z[k + 1]
            z[k + 1] = b[1] * x - a[1] * y
        else:  # first order: state z[k]
            z[k] = b[0] * x - a[0] * y
        return y

    def step(self, body, wheels, deflection):
        f = self.filters
        if self.params.body_input == BodyAccelerationInput.CORNERS:
            body = cg_from_corners(body, self.pinv)
        rates = [self.section(f.integrator, 4 * k + 2, self.section(f.lowpass, 4 * k, x))
                 for k, x in enumerate(list(body) + list(wheels))]
        theta = self.section(f.leaky, 28, rates[1])
        phi = self.section(f.leaky, 29, rates[2])
        zdot_s = to_corners(rates[0], rates[1], rates[2], self.a, self.s)
        zdot_us = tuple(rates[3:])
        if self.params.deflection_rate_from_height:
            v = tuple(self.section(f.derivative, 30 + 2 * k, deflection[k]) for k in range(4))
        else:
            v = tuple(zdot_s[k] - zdot_us[k] for k in range(4))
        return (zdot_s, zdot_us, v, theta, phi, rates[0], rates[1], rates[2])


@pytest.mark.parametrize("body_input", list(BodyAccelerationInput))
@pytest.mark.parametrize("from_height", [False, True])
@pytest.mark.parametrize("extra", [{}, dict(sample_period=0.0005, f_c=0.5, f_lowpass=40.0,
                                            l_f=1.1, l_r=1.6, b_f=1.5, b_r=1.55)])
def test_step_equals_one_section_at_a_time_bit_for_bit(body_input, from_height, extra):
    # StateObserver keeps its state by delay and runs the sections in one loop (its docstring);
    # the results, the state and its STATE_NAMES order must be those of the plain cascade.
    params = ObserverParams(body_input=body_input, deflection_rate_from_height=from_height,
                            **extra)
    rng = np.random.default_rng(7)
    n_body = 4 if body_input == BodyAccelerationInput.CORNERS else 3
    ref, obs = _SectionBySection(params), StateObserver(params)
    for k in range(1500):
        body = rng.normal(0.0, 3.0, n_body).tolist()
        wheels = rng.normal(0.0, 30.0, 4).tolist()
        deflection = rng.normal(0.0, 0.02, 4).tolist()
        want = ref.step(body, wheels, deflection)
        if k % 2:
            got = obs.step(body, wheels, deflection)
            assert type(got) is ob.ObserverOutput
        else:  # the FMU's call: the same estimates as a plain tuple
            got = obs.advance(body, wheels, deflection)
        assert _exact(got) == _exact(want), k
        if k % 300 == 0:
            assert _exact(obs.get_state()) == _exact(ref.z), k
            restored = StateObserver(params)  # the state round-trips through the flat list
            restored.set_state(obs.get_state())
            obs = restored


def test_step_refuses_a_missing_deflection_without_touching_the_state():
    obs = StateObserver(ObserverParams(deflection_rate_from_height=True))
    obs.step((1.0, 2.0, 3.0), (1.0, 1.0, 1.0, 1.0), (0.1, 0.2, 0.3, 0.4))
    before = obs.get_state()
    with pytest.raises(ValueError, match=r"deflection must have 4 values"):
        obs.step((1.0, 2.0, 3.0), (1.0, 1.0, 1.0, 1.0), (0.1, 0.2))
    assert obs.get_state() == before
