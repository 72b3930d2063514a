"""Unit tests of cosim/car/road.py and cosim/car/road_spectra.py (road excitation, paper
Sec. II.B, eq. (10)) and cosim/car/road_csv.py (measured profiles)."""

import math

import numpy as np
import pytest
from fmpy.util import read_csv  # imported here: its first import starts a process
from scipy.signal import coherence, welch

from cosim.car.road import (
    DEFAULT_WHEELBASE,
    ROAD_MODES,
    RoadProfile,
    generate_road,
    road_model_track,
)
from cosim.car.road_spectra import (
    DEFAULT_TRACK_WIDTH,
    ISO8608_G0,
    isotropic_coherence,
    isotropic_cross_ratio,
    iso8608_psd,
    iso8608_temporal_psd,
    road_model_psd,
    road_model_variance,
)
from cosim.car.road_csv import read_road_csv

V40 = 40.0 / 3.6  # 40 km/h in m/s (paper Sec. II.B speed)


@pytest.fixture(scope="module")
def long_class_d():
    """400 s of class D at 40 km/h, dt = 0.005 s, four independent tracks."""
    return generate_road("D", speed_kmh=40.0, duration=400.0, dt=0.005, seed=7, mode="independent")


# --------------------------------------------------------------------------------------
# ISO 8608 spectra
# --------------------------------------------------------------------------------------
def test_iso8608_table():
    # ISO 8608:2016 road classes: Gd(n0) = 16e-6 * 4**k m^3 for A..H (k = 0..7)
    assert list(ISO8608_G0) == list("ABCDEFGH")
    for k, cls in enumerate("ABCDEFGH"):
        assert ISO8608_G0[cls] == pytest.approx(16e-6 * 4**k, rel=1e-15)
    assert ISO8608_G0["D"] == 1024e-6  # ISO 8608 Table 1: class D Gd(n0) = 1024e-6 m^3
    with pytest.raises(TypeError):
        ISO8608_G0["D"] = 1.0  # read-only mapping


def test_iso8608_psd_values():
    # Gd(n0) = G0 at n0 = 0.1 cycle/m; slope -2: Gd(1.0) = G0 / 100
    assert iso8608_psd(0.1, "D") == pytest.approx(1024e-6, rel=1e-14)
    assert iso8608_psd(1.0, "D") == pytest.approx(1024e-8, rel=1e-14)
    np.testing.assert_allclose(iso8608_psd([0.05, 0.2], "C"), [4 * 256e-6, 256e-6 / 4], rtol=1e-14)
    # temporal: G(f) = Gd(f/v)/v; at v = 10 m/s, f = 1 Hz -> n = 0.1 -> G = G0/10
    assert iso8608_temporal_psd(1.0, "D", 10.0) == pytest.approx(1024e-7, rel=1e-14)
    # road model tends to ISO for f >> n1 v (n1 v = 0.111 Hz at 40 km/h); at 50 Hz
    # the ratio is f^2/(f^2 + (n1 v)^2) = 1 - 4.9e-6
    assert road_model_psd(50.0, "D", V40) / iso8608_temporal_psd(50.0, "D", V40) == pytest.approx(
        1.0, abs=1e-5
    )


def test_model_variance_formula():
    # sigma^2 = pi n0^2 G0 / (2 n1) (derivation in road_model_track): class D, n1 = 0.01
    expected = math.pi * 0.1**2 * 1024e-6 / (2 * 0.01)
    assert road_model_variance("D", 0.01) == pytest.approx(expected, rel=1e-14)
    assert expected == pytest.approx(1.608e-3, rel=1e-3)  # the number quoted in the docstring
    # numerical integral of the PSD agrees: substitute f = c tan(u), c = n1 v
    u = np.linspace(0.0, math.pi / 2, 200001)[:-1]
    c = 0.01 * V40
    integrand = road_model_psd(c * np.tan(u), "D", V40) * c / np.cos(u) ** 2
    du = u[1] - u[0]
    assert np.sum(integrand) * du == pytest.approx(expected, rel=1e-4)  # rectangle rule error


# --------------------------------------------------------------------------------------
# generated spectrum against ISO 8608
# --------------------------------------------------------------------------------------
def test_spectrum_matches_iso8608(long_class_d):
    fs = 1.0 / 0.005
    f, pxx = welch(long_class_d.tracks.T, fs=fs, nperseg=2048)  # one-sided, density
    pxx = pxx.mean(axis=0)  # 4 independent tracks, ~300 Welch segments in all
    _assert_spectrum_matches_iso8608(f, pxx)


def _assert_spectrum_matches_iso8608(f, pxx):
    band = (f >= 0.5) & (f <= 20.0)
    iso = iso8608_temporal_psd(f[band], "D", V40)
    # expected mean log10 ratio over these bins: model vs ISO -0.0005 (f^2/(f^2 + (n1 v)^2),
    # -0.02 at 0.5 Hz only), sampled AR(1) vs continuous PSD +0.005 (+0.014 at 20 Hz);
    # scatter over seeds ~0.004 (seeds 1, 2, 3, 7 gave -0.002..0.009). Brief's tolerance 0.05.
    mean_log = np.mean(np.log10(pxx[band] / iso))
    assert abs(mean_log) < 0.05, mean_log
    # against the model's own spectrum: the same, tighter bound 0.02 (bias 0.005 + ~3.5 scatter sd)
    model = road_model_psd(f[band], "D", V40)
    assert abs(np.mean(np.log10(pxx[band] / model))) < 0.02
    # third-octave bands 0.5..20 Hz: each band average within a factor 1.5 of ISO
    edges = 0.5 * 2.0 ** (np.arange(0, 17) / 3.0)
    edges = edges[edges <= 20.0]
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f >= lo) & (f < hi)
        ratio = pxx[sel].mean() / iso8608_temporal_psd(f[sel], "D", V40).mean()
        assert 1 / 1.5 < ratio < 1.5, (lo, hi, ratio)


def test_class_c_vs_d_variance_factor_4():
    # analytic: sigma^2 proportional to G0, G0(D)/G0(C) = 1024/256 = 4
    assert road_model_variance("D") / road_model_variance("C") == pytest.approx(4.0, rel=1e-14)
    # the same seed uses the same N(0,1) draws scaled by sqrt(sigma^2), so the tracks are
    # exactly proportional: D = 2 C and the sample variances differ by exactly 4
    c = generate_road("C", duration=50.0, dt=0.005, seed=3)
    d = generate_road("D", duration=50.0, dt=0.005, seed=3)
    np.testing.assert_allclose(d.tracks, 2.0 * c.tracks, rtol=1e-12, atol=1e-15)
    assert d.tracks[:, 0].var() / c.tracks[:, 0].var() == pytest.approx(4.0, rel=1e-12)


# --------------------------------------------------------------------------------------
# the exact OU discretisation
# --------------------------------------------------------------------------------------
def test_stationary_variance_and_lag1_autocorrelation_exact():
    # coarse step a*dt = 1 where an Euler step would be grossly wrong (phi = 0 instead of
    # exp(-1) = 0.368, variance off by a factor 2): only an exact scheme passes
    n1, v = 0.01, V40
    a = 2 * math.pi * n1 * v
    dt = 1.0 / a
    n = 200_000
    q = road_model_track(n, dt, v, "D", n1, np.random.default_rng(11))
    assert q[0] == 0.0
    q = q[100:]  # drop the start from q(0) = 0 (transient exp(-2 a t): e^-200 left)
    var = road_model_variance("D", n1)
    # AR(1) sample variance: relative sd sqrt(2/N (1 + phi^2)/(1 - phi^2)) = 0.36 %;
    # tolerance 2 % (> 5 sd)
    assert q.var() == pytest.approx(var, rel=0.02)
    # lag-1 autocorrelation exp(-a dt) = exp(-1); sd sqrt((1 - phi^2)/N) = 0.0021;
    # tolerance 0.01 (~5 sd)
    x = q - q.mean()
    rho1 = np.dot(x[:-1], x[1:]) / np.dot(x, x)
    assert rho1 == pytest.approx(math.exp(-1.0), abs=0.01)


def test_lag1_autocorrelation_through_generate_road():
    # dt = 0.5 s at 40 km/h: a dt = 2 pi 0.01 11.11 0.5 = 0.349, phi = 0.705 (Euler: 0.651)
    p = generate_road("D", speed_kmh=40.0, duration=50_000.0, dt=0.5, seed=5, mode="independent")
    phi = math.exp(-2 * math.pi * 0.01 * V40 * 0.5)
    for j in range(4):
        x = p.tracks[:, j] - p.tracks[:, j].mean()
        rho1 = np.dot(x[:-1], x[1:]) / np.dot(x, x)
        # sd sqrt((1 - phi^2)/N) = 0.0022 with N = 1e5; tolerance 0.012 (~5 sd)
        assert rho1 == pytest.approx(phi, abs=0.012), j


def test_long_run_variance_through_generate_road():
    p = generate_road("D", speed_kmh=40.0, duration=50_000.0, dt=0.5, seed=8, mode="independent")
    var = road_model_variance("D")
    # phi = 0.705: relative sd of each track's variance sqrt(2/N (1+phi^2)/(1-phi^2)) = 0.0067;
    # mean of 4 independent tracks: 0.0034; tolerance 2 % (~6 sd)
    assert p.tracks.var(axis=0).mean() == pytest.approx(var, rel=0.02)


# --------------------------------------------------------------------------------------
# wheel geometry: delay, independence
# --------------------------------------------------------------------------------------
def test_starts_at_zero_all_wheels():
    for mode in ("delayed", "independent", "coherent"):
        p = generate_road(mode=mode)
        np.testing.assert_array_equal(p.tracks[0], np.zeros(4))  # q(0) = 0 by design
        np.testing.assert_array_equal(p.sample(0.0), np.zeros(4))


def test_delay_integer_steps():
    # 36 km/h = 10 m/s; wheelbase 2.5 m -> delay 0.25 s = 250 steps of 1 ms
    p = generate_road(speed_kmh=36.0, wheelbase=2.5, duration=5.0, dt=0.001, seed=2)
    k = 250
    np.testing.assert_array_equal(p.tracks[k:, 2], p.tracks[:-k, 0])  # exact copy
    np.testing.assert_array_equal(p.tracks[k:, 3], p.tracks[:-k, 1])
    # level road (0) before the rear wheels reach the start point
    np.testing.assert_array_equal(p.tracks[: k + 1, 2:], 0.0)
    assert np.all(p.tracks[k + 1 : k + 20, 2:] != 0.0)


def test_delay_fractional_steps():
    # 10 m/s, wheelbase 2.5005 m -> delay 0.25005 s = 250.05 steps: linear interpolation
    # rear[k] = 0.05 front[k - 251] + 0.95 front[k - 250]
    p = generate_road(speed_kmh=36.0, wheelbase=2.5005, duration=5.0, dt=0.001, seed=2)
    fl, rl = p.tracks[:, 0], p.tracks[:, 2]
    k = np.arange(251, fl.size)
    expected = 0.05 * fl[k - 251] + 0.95 * fl[k - 250]
    np.testing.assert_allclose(rl[k], expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rl[:251], 0.0)  # t <= 0.250 s < delay
    # same through sample() at the grid times: RL(t_k) = FL(t_k - delay)
    t = p.time[300:4900:100]
    np.testing.assert_allclose(p.sample(t)[:, 2], p.sample(t - 0.25005)[:, 0], atol=1e-12)


def _increment_corr(x, y):
    # increments of the OU track are nearly white, so their sample correlation has sd
    # ~ 1/sqrt(N) under independence (the levels themselves are too persistent)
    return np.corrcoef(np.diff(x), np.diff(y))[0, 1]


def test_left_right_and_independent_tracks_uncorrelated(long_class_d):
    n = long_class_d.time.size - 1  # 80000 increments -> sd 0.0035; tolerance 0.02 (~5.7 sd)
    assert n == 80_000
    tr = long_class_d.tracks
    for i in range(4):
        for j in range(i + 1, 4):
            assert abs(_increment_corr(tr[:, i], tr[:, j])) < 0.02, (i, j)
    delayed = generate_road("D", duration=400.0, dt=0.005, seed=7, mode="delayed")
    assert abs(_increment_corr(delayed.tracks[:, 0], delayed.tracks[:, 1])) < 0.02  # FL vs FR
    # the front tracks use the same streams in both modes (documented)
    np.testing.assert_array_equal(delayed.tracks[:, :2], tr[:, :2])


# --------------------------------------------------------------------------------------
# the coherent road: isotropic surface (Dodds & Robson 1973)
# --------------------------------------------------------------------------------------
def _isotropic_2d(n, b, n1=0.01):
    """One-track spectrum and cross-spectrum of tracks b apart, by numerical integration of
    the isotropic 2-D spectrum S2(kappa) = (kappa^2 + n1^2)^(-3/2) across the tracks:
    S1 = int S2(sqrt(n^2 + m^2)) dm, S12 = int S2(...) cos(2 pi m b) dm, m over the line."""
    from scipy.integrate import quad
    s2 = lambda m: (n * n + n1 * n1 + m * m) ** -1.5  # noqa: E731
    s1 = 2.0 * quad(s2, 0.0, np.inf, epsabs=0.0, epsrel=1e-12, limit=200)[0]
    # QAWF (Fourier integral over [0, inf)) for the oscillating cross term
    s12 = 2.0 * quad(s2, 0.0, np.inf, weight="cos", wvar=2.0 * math.pi * b)[0]
    return s1, s12


@pytest.mark.parametrize("n", [0.0, 0.01, 0.05, 0.1, 0.2, 0.5])
def test_isotropic_model_against_2d_integral(n):
    s1, s12 = _isotropic_2d(n, DEFAULT_TRACK_WIDTH)
    # the 2-D spectrum gives the one-track PSD of eq. (10): S1 proportional to 1/(n^2 + n1^2),
    # the same shape as road_model_psd(f = n v) (whose ratio to it is constant)
    assert s1 * (n * n + 0.01**2) == pytest.approx(2.0, rel=1e-9)
    ratio_psd = road_model_psd(n * V40, "D", V40) / s1
    assert ratio_psd == pytest.approx(road_model_psd(0.0, "D", V40) / _isotropic_2d(0.0, 1.0)[0],
                                      rel=1e-9)
    assert isotropic_cross_ratio(n) == pytest.approx(s12 / s1, rel=1e-7, abs=1e-12)
    assert isotropic_coherence(n) == pytest.approx((s12 / s1) ** 2, rel=1e-7, abs=1e-12)


def test_isotropic_model_other_width_and_limits():
    # another width and cut-off, against the integral too
    from scipy.integrate import quad
    n, b, n1 = 0.07, 1.0, 0.02
    s2 = lambda m: (n * n + n1 * n1 + m * m) ** -1.5  # noqa: E731
    s1 = 2.0 * quad(s2, 0.0, np.inf, epsrel=1e-12)[0]
    s12 = 2.0 * quad(s2, 0.0, np.inf, weight="cos", wvar=2.0 * math.pi * b)[0]
    assert isotropic_cross_ratio(n, b, n1) == pytest.approx(s12 / s1, rel=1e-7)
    # long wavelengths coherent, short ones not; the narrower the track the more coherent
    g = isotropic_coherence(np.array([0.0, 0.1, 1.0]))
    assert g[0] > 0.97 and g[2] < 1e-6 and np.all(np.diff(g) < 0)
    assert isotropic_coherence(0.1, track_width=1.0) > isotropic_coherence(0.1, track_width=2.0)
    with pytest.raises(ValueError, match=r"track_width must be a finite number > 0 m but was 0.0"):
        isotropic_cross_ratio(0.1, track_width=0.0)
    with pytest.raises(ValueError, match=r"n must be finite and >= 0 cycle/m"):
        isotropic_cross_ratio(-0.1)


def test_default_track_width_is_the_front_track_of_the_vehicle():
    # the rear wheels run on the front tracks: the front track width b_f is the distance of
    # the wheel paths; the wheelbase l_f + l_r likewise from the vehicle's parameters
    from vehicle_fmu.physics import VehicleParams
    params = VehicleParams()
    assert DEFAULT_TRACK_WIDTH == params.track_front
    assert DEFAULT_WHEELBASE == pytest.approx(params.wheelbase, rel=1e-12)


@pytest.fixture(scope="module")
def long_coherent_10ms():
    """10 000 s (100 km) of class D at 36 km/h = 10 m/s, dt = 0.01 s: 0.1 m spacing."""
    return generate_road("D", speed_kmh=36.0, duration=10_000.0, dt=0.01, seed=3,
                         mode="coherent")


@pytest.mark.parametrize("n", [0.03, 0.1, 0.2, 0.5])
def test_coherent_road_coherence_matches_isotropic_model(long_coherent_10ms, n):
    # Welch coherence of FL and FR, 4096-sample Hann segments (409.6 m, 488 of them with
    # 50 % overlap), bins 0.00244 cycle/m apart; estimate and model averaged over the 8 or 9 bins
    # within +-0.01 cycle/m of n. The estimate's variance, 2 g (1 - g)^2 / K for coherence g
    # and K segments, is largest near g = 1/3 (n = 0.1: sd ~0.025 per bin, ~0.01 over the
    # 8-9 partly correlated bins; seeds 1..8 gave sd 0.004..0.011 at these n) and its bias
    # (1 - g)^2 / K is ~0.002: 0.05 is more than 4 sd. The n: 0.03 (g = 0.82), 0.1 (0.35),
    # 0.2 (0.074): long to medium wavelengths where g is well inside (0, 1); 0.5 (0.0004):
    # incoherent short wavelengths. Below 0.02 cycle/m the segments hold too few waves.
    p = long_coherent_10ms
    f, cxy = coherence(p.tracks[:, 0], p.tracks[:, 1], fs=100.0, nperseg=4096)
    k = f / 10.0  # [cycle/m] at 10 m/s
    sel = np.abs(k - n) <= 0.01
    assert sel.sum() >= 8
    assert cxy[sel].mean() == pytest.approx(isotropic_coherence(k[sel]).mean(), abs=0.05)


def test_coherent_road_left_minus_right_variance(long_coherent_10ms):
    # E[(zL - zR)^2] = 2 int_0^inf G(n) (1 - gamma(n)) dn, G(n) = n0^2 G0 / (n^2 + n1^2),
    # by quad (with gamma = S12 / S1 from the 2-D integral it would be the same: tested
    # above); independent tracks give 2 sigma^2 instead
    from scipy.integrate import quad
    g = lambda n: 0.01 * 1024e-6 / (n * n + 1e-4)  # noqa: E731
    expected = 2.0 * quad(lambda n: g(n) * (1.0 - isotropic_cross_ratio(n)), 0.0, np.inf,
                          limit=400)[0]
    diff = long_coherent_10ms.tracks[:, 0] - long_coherent_10ms.tracks[:, 1]
    # the difference decorrelates within a few metres: 100 km give ~1 % scatter; 5 %
    assert diff.var() == pytest.approx(expected, rel=0.05)
    assert math.sqrt(expected) == pytest.approx(0.0175, abs=0.001)  # 17.5 mm RMS
    assert math.sqrt(2.0 * road_model_variance("D")) == pytest.approx(0.0567, abs=0.001)


def test_coherent_road_each_track_matches_iso8608():
    # 1600 s: per track as many Welch segments as the four 400 s tracks of the "independent"
    # test, so the same tolerances hold for each track alone
    p = generate_road("D", speed_kmh=40.0, duration=1600.0, dt=0.005, seed=7, mode="coherent")
    for j in (0, 1):  # FL, FR (RL, RR are their delayed copies)
        f, pxx = welch(p.tracks[:, j], fs=200.0, nperseg=2048)
        _assert_spectrum_matches_iso8608(f, pxx)


def test_coherent_road_variance_and_lag1_autocorrelation():
    # each track alone is the sampled eq. (10) process: variance sigma^2, lag-1
    # autocorrelation phi = exp(-a dt) exactly as road_model_track (test above)
    p = generate_road("D", speed_kmh=40.0, duration=200_000.0, dt=0.5, seed=5, mode="coherent")
    phi = math.exp(-2 * math.pi * 0.01 * V40 * 0.5)  # 0.705
    var = road_model_variance("D")
    for j in (0, 1):
        x = p.tracks[:, j] - p.tracks[:, j].mean()
        # N = 4e5: sd of rho1 sqrt((1 - phi^2)/N) = 0.0011, of the variance 0.34 %
        assert np.dot(x[:-1], x[1:]) / np.dot(x, x) == pytest.approx(phi, abs=0.006), j
        assert x.var() == pytest.approx(var, rel=0.02), j


def test_coherent_road_rear_on_front_delayed_and_reproducible():
    # 10 m/s, wheelbase 2.5 m -> 250 steps of 1 ms, as test_delay_integer_steps
    p = generate_road(speed_kmh=36.0, wheelbase=2.5, duration=5.0, dt=0.001, seed=2,
                      mode="coherent")
    np.testing.assert_array_equal(p.tracks[0], np.zeros(4))  # starts level
    np.testing.assert_array_equal(p.tracks[250:, 2:], p.tracks[:-250, :2])
    np.testing.assert_array_equal(p.tracks[:251, 2:], 0.0)
    assert p.mode == "coherent" and "isotropic" in p.source
    q = generate_road(speed_kmh=36.0, wheelbase=2.5, duration=5.0, dt=0.001, seed=2,
                      mode="coherent")
    np.testing.assert_array_equal(p.tracks, q.tracks)  # same seed, same road
    r = generate_road(speed_kmh=36.0, wheelbase=2.5, duration=5.0, dt=0.001, seed=3,
                      mode="coherent")
    assert not np.array_equal(p.tracks, r.tracks)


def test_coherent_csv_round_trip(tmp_path):
    p = generate_road(duration=2.0, dt=0.01, seed=4, mode="coherent")
    q = read_road_csv(p.to_csv(tmp_path / "c.csv"))
    np.testing.assert_array_equal(q.tracks, p.tracks)
    assert (q.mode, q.source) == ("coherent", p.source)


def test_default_road_mode_is_the_papers_delayed():
    # decision (cosim/car/road.py docstring, docs/design.md): the shipped road is the paper's
    # Sec. II.B setup, two eq. (10) tracks, rear = front delayed
    import inspect

    from cosim.build.python_fmus import DEFAULT_ROAD
    from cosim.runs.spec import DEFAULTS
    assert ROAD_MODES == ("delayed", "independent", "coherent")
    assert inspect.signature(generate_road).parameters["mode"].default == "delayed"
    assert generate_road(duration=0.1).mode == "delayed"
    assert DEFAULT_ROAD["mode"] == "delayed"
    assert DEFAULTS["road_mode"] == "delayed"


def test_cli_and_sweep_take_the_coherent_mode():
    import argparse

    from cosim.cli import compare
    from cosim.cli import run as run_cmd
    from cosim.runs.spec import normalise_spec
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    run_cmd.add_parser(sub)
    compare.add_parser(sub)
    assert parser.parse_args(["run", "--out", "x", "--road-mode", "coherent"]).road_mode == \
        "coherent"
    assert parser.parse_args(["run", "--out", "x"]).road_mode == "delayed"
    assert parser.parse_args(["compare", "--road-mode", "coherent"]).road_mode == "coherent"
    assert parser.parse_args(["compare"]).road_mode == "delayed"
    assert normalise_spec({"road_mode": "coherent"})["road_mode"] == "coherent"
    with pytest.raises(ValueError, match=r"road_mode must be one of delayed, independent, "
                                         r"coherent but was 'mirror'"):
        normalise_spec({"road_mode": "mirror"})


# --------------------------------------------------------------------------------------
# determinism, grid, metadata
# --------------------------------------------------------------------------------------
def test_determinism():
    a = generate_road(seed=4, duration=2.0)
    b = generate_road(seed=4, duration=2.0)
    c = generate_road(seed=5, duration=2.0)
    np.testing.assert_array_equal(a.tracks, b.tracks)
    assert not np.array_equal(a.tracks, c.tracks)


def test_grid_and_metadata():
    p = generate_road("d", speed_kmh=40.0, duration=20.0, dt=0.001, seed=1)
    assert p.time.size == 20001 and p.time[0] == 0.0  # t_k = k dt, k = 0..20000
    assert p.duration == pytest.approx(20.0, abs=1e-12)
    assert (p.road_class, p.seed, p.mode) == ("D", 1, "delayed")  # lower case accepted
    assert p.speed == pytest.approx(V40)
    assert "class D" in p.source
    # dt not dividing duration: the grid covers at least the duration
    q = generate_road(duration=1.0, dt=0.003)
    assert q.time[-1] >= 1.0 and q.time[-1] - 1.0 < 0.003
    with pytest.raises(ValueError):
        p.tracks[0, 0] = 1.0  # read-only arrays


def test_sample_interpolation_and_shapes():
    t = np.array([0.0, 1.0, 2.0])
    tracks = np.array([[0, 0, 0, 0], [1, 2, 3, 4], [3, 2, 1, 0]], dtype=float)
    p = RoadProfile(t, tracks)
    assert p.sample(0.5).shape == (4,)
    np.testing.assert_allclose(p.sample(0.5), [0.5, 1.0, 1.5, 2.0])  # midpoint
    np.testing.assert_allclose(p.sample(1.25), [1.5, 2.0, 2.5, 3.0])  # 3/4 of row 1 + 1/4 row 2
    np.testing.assert_array_equal(p.sample(2.0), tracks[2])  # end point exactly
    assert p.sample([0.0, 1.0, 2.0]).shape == (3, 4)
    np.testing.assert_array_equal(p.sample([0.0, 1.0, 2.0]), tracks)
    assert p.sample(np.zeros((2, 3))).shape == (2, 3, 4)


# --------------------------------------------------------------------------------------
# argument validation
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"road_class": "Z"}, r"road_class must be one of the ISO 8608 classes 'A'..'H'.*'Z'"),
        ({"road_class": 4}, r"road_class must be one of .*'A'..'H'.* but was 4"),
        ({"speed_kmh": -3.0}, r"speed_kmh must be a finite number > 0 km/h but was -3.0"),
        ({"speed_kmh": 0.0}, r"speed_kmh must be a finite number > 0 km/h but was 0.0"),
        ({"speed_kmh": float("nan")}, r"speed_kmh must be a finite number > 0 km/h but was nan"),
        ({"dt": 0.0}, r"dt must be a finite number > 0 s but was 0.0"),
        ({"dt": -0.001}, r"dt must be a finite number > 0 s but was -0.001"),
        ({"duration": 0.0}, r"duration must be a finite number > 0 s but was 0.0"),
        ({"duration": -1.0}, r"duration must be a finite number > 0 s but was -1.0"),
        ({"wheelbase": 0.0}, r"wheelbase must be a finite number > 0 m but was 0.0"),
        ({"n1": 0.0}, r"n1 must be a finite number > 0 cycle/m but was 0.0"),
        ({"seed": -1}, r"seed must be an integer >= 0 but was -1"),
        ({"seed": 1.5}, r"seed must be an integer >= 0 but was 1.5"),
        ({"mode": "mirror"},
         r"mode must be one of 'delayed', 'independent', 'coherent' but was 'mirror'"),
        ({"track_width": -1.0}, r"track_width must be a finite number > 0 m but was -1.0"),
        ({"speed_kmh": "fast"}, r"speed_kmh must be a finite number > 0 km/h but was 'fast'"),
    ],
)
def test_generate_road_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        generate_road(**kwargs)


def test_psd_validation():
    with pytest.raises(ValueError, match=r"road_class must be one of .*'Z'"):
        iso8608_psd(0.1, "Z")
    with pytest.raises(ValueError, match=r"n must be finite and > 0 cycle/m but contained 0.0"):
        iso8608_psd([0.1, 0.0], "D")
    with pytest.raises(ValueError, match=r"speed must be a finite number > 0 m/s but was -1.0"):
        iso8608_temporal_psd(1.0, "D", -1.0)
    with pytest.raises(ValueError, match=r"n_steps must be an integer >= 1 but was 0"):
        road_model_track(0, 0.001, V40)


def test_sample_out_of_range():
    p = generate_road(duration=2.0, dt=0.01)
    with pytest.raises(ValueError, match=r"time 2.5 s is outside the road profile's range \[0.0, 2.0"):
        p.sample(2.5)
    with pytest.raises(ValueError, match=r"time -0.1 s is outside .*\(2 times out of range\)"):
        p.sample([0.0, -0.1, 3.0])
    with pytest.raises(ValueError, match=r"time nan s is outside"):
        p.sample(float("nan"))


@pytest.mark.parametrize(
    "time, tracks, message",
    [
        ([[0.0, 1.0]], np.zeros((2, 4)), r"RoadProfile.time must be 1-D but has shape \(1, 2\)"),
        ([0.0], np.zeros((1, 4)), r"RoadProfile.time must have at least 2 samples but has 1"),
        ([0.0, np.inf], np.zeros((2, 4)), r"RoadProfile.time must be finite but time\[1\] = inf"),
        ([1.0, 2.0], np.zeros((2, 4)), r"RoadProfile.time must start at 0 s but starts at 1.0 s"),
        ([0.0, 1.0, 1.0], np.zeros((3, 4)), r"strictly increasing but time\[2\] = 1.0 s <= time\[1\]"),
        ([0.0, 1.0], np.zeros((2, 3)), r"RoadProfile.tracks must have shape \(2, 4\).*\(2, 3\)"),
        ([0.0, 1.0], [[0, 0, 0, 0], [0, 0, np.nan, 0]], r"tracks\[1, 2\] \(RL at t = 1.0 s\) = nan"),
    ],
)
def test_profile_validation(time, tracks, message):
    with pytest.raises(ValueError, match=message):
        RoadProfile(time, tracks)


def test_profile_metadata_validation():
    t, z = [0.0, 1.0], np.zeros((2, 4))
    with pytest.raises(ValueError, match=r"RoadProfile.mode must be one of .* but was 'x'"):
        RoadProfile(t, z, mode="x")
    with pytest.raises(ValueError, match=r"RoadProfile.speed must be a finite number > 0 m/s but was -1.0"):
        RoadProfile(t, z, speed=-1.0)
    with pytest.raises(ValueError, match=r"RoadProfile.source must be a one-line string"):
        RoadProfile(t, z, source="a\nb")


# --------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------
def test_csv_round_trip(tmp_path):
    p = generate_road("C", speed_kmh=50.0, duration=3.0, dt=0.002, seed=9, wheelbase=2.6)
    path = p.to_csv(tmp_path / "road.csv")
    lines = path.read_text().splitlines()
    assert "time,road_FL,road_FR,road_RL,road_RR" in lines  # header line
    q = read_road_csv(path)
    np.testing.assert_array_equal(q.time, p.time)  # repr() is round-trip exact
    np.testing.assert_array_equal(q.tracks, p.tracks)
    assert (q.road_class, q.speed, q.seed, q.mode, q.source) == (
        p.road_class, p.speed, p.seed, p.mode, p.source
    )
    # a measured profile (no metadata) round-trips too
    m = RoadProfile([0.0, 0.5, 1.0], np.arange(12.0).reshape(3, 4) * 1e-3)
    r = read_road_csv(m.to_csv(tmp_path / "m.csv"))
    np.testing.assert_array_equal(r.tracks, m.tracks)
    assert (r.road_class, r.speed, r.seed, r.mode) == (None, None, None, "measured")


def test_csv_distance_column(tmp_path):
    path = tmp_path / "dist.csv"
    path.write_text(
        "distance,road_FL,road_FR,road_RL,road_RR\n"
        "100.0,0.0,0.0,0.0,0.0\n"
        "110.0,0.01,0.02,0.03,0.04\n"
        "125.0,0.02,0.01,0.00,-0.01\n"
    )
    p = read_road_csv(path, speed_kmh=36.0)  # 10 m/s
    # t = (d - d0) / v: 0, 10 m / 10 m/s = 1 s, 25 m / 10 m/s = 2.5 s
    np.testing.assert_allclose(p.time, [0.0, 1.0, 2.5], rtol=1e-15)
    np.testing.assert_allclose(p.tracks[1], [0.01, 0.02, 0.03, 0.04])
    assert p.speed == pytest.approx(10.0) and p.mode == "measured"
    assert str(path) in p.source


def test_csv_two_tracks_delayed(tmp_path):
    path = tmp_path / "two.csv"
    t = np.arange(0.0, 2.001, 0.01)
    left, right = np.sin(3 * t) * 0.01, np.cos(2 * t) * 0.01
    rows = "\n".join(
        f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), left.tolist(), right.tolist())
    )
    path.write_text("time,road_left,road_right\n" + rows + "\n")
    p = read_road_csv(path, speed_kmh=36.0, wheelbase=2.5)  # delay 0.25 s = 25 samples
    np.testing.assert_array_equal(p.tracks[:, 0], left)
    np.testing.assert_allclose(p.tracks[25:, 2], left[:-25], atol=1e-15)
    np.testing.assert_allclose(p.tracks[25:, 3], right[:-25], atol=1e-15)
    np.testing.assert_array_equal(p.tracks[:25, 2], left[0])  # first value held before delay
    assert p.mode == "delayed"


def test_csv_two_tracks_nonuniform_time(tmp_path):
    # non-uniform grid: rear(t) = left(t - delay) by linear interpolation in time
    path = tmp_path / "nonuniform.csv"
    path.write_text(
        "time,road_left,road_right\n0,0,0\n0.1,0.01,-0.01\n0.3,0.03,-0.03\n0.35,0.02,0.0\n"
    )
    p = read_road_csv(path, speed_kmh=36.0, wheelbase=1.5)  # delay 1.5 m / 10 m/s = 0.15 s
    # RL at t = 0, 0.1: before the delay -> left[0] = 0; t = 0.3 -> left(0.15), a quarter of
    # the way from 0.1 to 0.3: 0.01 + 0.25 * 0.02 = 0.015; t = 0.35 -> left(0.2) = 0.02
    np.testing.assert_allclose(p.tracks[:, 2], [0.0, 0.0, 0.015, 0.02], atol=1e-15)
    np.testing.assert_allclose(p.tracks[:, 3], [0.0, 0.0, -0.015, -0.02], atol=1e-15)


def _write(tmp_path, text, name="bad.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD_HEADER = "time,road_FL,road_FR,road_RL,road_RR\n"


@pytest.mark.parametrize(
    "text, kwargs, message",
    [
        ("", {}, r"bad.csv is empty \(no header line\); expected a header with 'time'"),
        ("# only a comment\n\n", {}, r"bad.csv is empty"),
        ("0,0,0,0,0\n1,0,0,0,0\n", {}, r"bad.csv, line 1: header line required"),
        (GOOD_HEADER, {}, r"bad.csv has 0 data row\(s\) but needs at least 2"),
        (GOOD_HEADER + "0,0,0,0,0\n", {}, r"has 1 data row\(s\) but needs at least 2"),
        ("time,road_FL,road_FR,road_RL,road_XX\n0,0,0,0,0\n1,0,0,0,0\n", {},
         r"line 1: unknown column\(s\) \['road_XX'\]; expected .*road_left, road_right"),
        ("time,road_FL,road_FR,road_RL\n0,0,0,0\n1,0,0,0\n", {},
         r"line 1: track columns missing \['road_RR'\]"),
        ("time,road_FL,road_FR,road_left,road_right\n0,0,0,0,0\n1,0,0,0,0\n", {},
         r"line 1: track columns mixed or no track columns"),
        ("time\n0\n1\n", {}, r"line 1: track columns mixed or no track columns"),
        ("road_FL,road_FR,road_RL,road_RR\n0,0,0,0\n1,0,0,0\n", {},
         r"line 1: no 'time' or 'distance' column"),
        ("time,distance,road_left,road_right\n0,0,0,0\n1,1,0,0\n", {},
         r"line 1: both 'time' and 'distance'"),
        ("time,road_FL,road_FR,road_RL,road_FL\n0,0,0,0,0\n1,0,0,0,0\n", {},
         r"line 1: column 'road_FL' appears twice"),
        (GOOD_HEADER + "0,0,0,0,0\n1,0,abc,0,0\n", {},
         r"bad.csv, line 3, column 'road_FR': non-numeric value 'abc'"),
        (GOOD_HEADER + "0,0,0,0,0\n1,0,0,,0\n", {},
         r"line 3, column 'road_RL': non-numeric value ''"),
        (GOOD_HEADER + "0,0,0,0,0\n1,0,0,0,nan\n", {},
         r"line 3, column 'road_RR': value 'nan' is not finite"),
        (GOOD_HEADER + "0,0,0,0,0\n1,inf,0,0,0\n", {},
         r"line 3, column 'road_FL': value 'inf' is not finite"),
        (GOOD_HEADER + "0,0,0,0,0\n1,0,0,0\n", {}, r"line 3: 4 fields but the header has 5"),
        (GOOD_HEADER + "0,0,0,0,0\n1,0,0,0,0\n1,0,0,0,0\n", {},
         r"line 4, column 'time': time must increase strictly but 1.0 follows 1.0"),
        (GOOD_HEADER + "0,0,0,0,0\n2,0,0,0,0\n1,0,0,0,0\n", {},
         r"line 4, column 'time': time must increase strictly but 1.0 follows 2.0"),
        ("distance,road_left,road_right\n5,0,0\n4,0,0\n", {"speed_kmh": 36.0},
         r"line 3, column 'distance': distance must increase strictly but 4.0 follows 5.0"),
        (GOOD_HEADER + "0.5,0,0,0,0\n1,0,0,0,0\n", {},
         r"line 2, column 'time': time must start at 0 s but starts at 0.5 s"),
        ("distance,road_FL,road_FR,road_RL,road_RR\n0,0,0,0,0\n1,0,0,0,0\n", {},
         r"bad.csv has a 'distance' column: speed_kmh \[km/h\] is required but was not given"),
        ("time,road_left,road_right\n0,0,0\n1,0,0\n", {},
         r"has two tracks road_left, road_right: speed_kmh \[km/h\] is required"),
        ("# seed: abc\n" + GOOD_HEADER + "0,0,0,0,0\n1,0,0,0,0\n", {},
         r"bad.csv, line 1: metadata 'seed' has an unreadable value 'abc'"),
        ("# mode: sideways\n" + GOOD_HEADER + "0,0,0,0,0\n1,0,0,0,0\n", {},
         r"bad.csv: RoadProfile.mode must be one of"),
        (GOOD_HEADER + "0,0,0,0,0\n1,0,0,0,0\n", {"speed_kmh": -3.0},
         r"speed_kmh must be a finite number > 0 km/h but was -3.0"),
    ],
)
def test_csv_errors(tmp_path, text, kwargs, message):
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=message):
        read_road_csv(path, **kwargs)


def test_csv_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"road CSV file .*nope.csv does not exist"):
        read_road_csv(tmp_path / "nope.csv")
    with pytest.raises(ValueError, match=r"road CSV file .* cannot be read"):
        read_road_csv(tmp_path)  # a directory


def test_csv_tolerates_comments_blank_lines_and_spaces(tmp_path):
    path = _write(
        tmp_path,
        "# measured on test track\n\n road_FL , time,road_FR,road_RL,road_RR\n"
        "0.001, 0 ,0.002,0,0\n\n# gap\n0.003,0.5,0.004,0,0\n",
        name="ok.csv",
    )
    p = read_road_csv(path)  # columns in any order
    np.testing.assert_array_equal(p.time, [0.0, 0.5])
    np.testing.assert_array_equal(p.tracks[:, 0], [0.001, 0.003])
    np.testing.assert_array_equal(p.tracks[:, 1], [0.002, 0.004])


def test_csv_is_fmi_cross_check_csv_that_fmpy_reads_with_the_provenance_beside_it(tmp_path):
    """RoadProfile.to_csv writes the header on line 1 and numbers below (what fmpy's
    cross-check reader, behind ``fmpy simulate --input-file``, requires); the metadata go
    into road.csv.json, which read_road_csv reads back."""
    import json

    p = generate_road("C", speed_kmh=50.0, duration=0.5, dt=0.01, seed=4)
    path = p.to_csv(tmp_path / "road.csv")
    assert not any(line.startswith("#") for line in path.read_text().splitlines())
    theirs = read_csv(path)  # fmpy's own reader (the second implementation)
    assert theirs.dtype.names == ("time", "road_FL", "road_FR", "road_RL", "road_RR")
    np.testing.assert_array_equal(theirs["time"], p.time)
    np.testing.assert_array_equal(theirs["road_RR"], p.tracks[:, 3])
    side = json.loads((tmp_path / "road.csv.json").read_text())
    assert (side["road_class"], side["seed"], side["mode"]) == ("C", 4, "delayed")
    assert side["speed [m/s]"] == p.speed
    q = read_road_csv(path)
    assert (q.road_class, q.speed, q.seed, q.mode, q.source) == (
        p.road_class, p.speed, p.seed, p.mode, p.source)
    (tmp_path / "road.csv.json").unlink()  # without its side file: a measured profile
    r = read_road_csv(path)
    np.testing.assert_array_equal(r.tracks, p.tracks)
    assert (r.road_class, r.speed, r.seed, r.mode) == (None, None, None, "measured")


def test_csv_of_the_older_format_with_comment_lines_is_still_read(tmp_path):
    p = generate_road("B", speed_kmh=30.0, duration=0.5, dt=0.01, seed=2, mode="independent")
    path = p.to_csv(tmp_path / "old.csv", comments=True)
    text = path.read_text()
    assert text.startswith("# cosim.car.road RoadProfile\n# road_class: B\n")
    assert not (tmp_path / "old.csv.json").exists()
    q = read_road_csv(path)
    np.testing.assert_array_equal(q.tracks, p.tracks)
    assert (q.road_class, q.speed, q.seed, q.mode) == ("B", p.speed, 2, "independent")


@pytest.mark.parametrize("side, message", [
    ("{not json", r"road CSV side file .*r\.csv\.json cannot be read as JSON"),
    ("[1, 2]", r"road CSV side file .*r\.csv\.json must hold a JSON object but holds list"),
    ('{"seed": "x"}', r"metadata 'seed' has an unreadable value 'x'"),
    ('{"speed [m/s]": -3}', r"side file r\.csv\.json: metadata 'speed \[m/s\]' must be a "
                            r"finite number > 0 m/s \(or None\) but was -3\.0"),
])
def test_csv_side_file_errors_name_the_file_and_the_problem(tmp_path, side, message):
    path = RoadProfile([0.0, 1.0], np.zeros((2, 4))).to_csv(tmp_path / "r.csv")
    (tmp_path / "r.csv.json").write_text(side)
    with pytest.raises(ValueError, match=message):
        read_road_csv(path)
