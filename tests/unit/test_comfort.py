"""ISO 2631-1 comfort metrics (cosim.car.comfort) against the standard's own tables and closed
forms."""
import math

import numpy as np
import pytest
from scipy import signal

from cosim.car import comfort
# ISO 2631-1:1997 Table 3 (principal weightings Wk, Wd, Wf) and Table 4 (additional
# weightings Wc, We, Wj): the weighting factors x 1000 at the NOMINAL one-third-octave
# centre frequencies, as printed in the standard (transcribed; Wk and Wd agree in two
# independent public transcriptions). They are the standard's numbers, not ours.
NOMINAL = (0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0,
           2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0, 25.0, 31.5, 40.0, 50.0,
           63.0, 80.0, 100.0, 125.0, 160.0, 200.0, 250.0, 315.0, 400.0)
TABLE_3_WK = (31.2, 48.6, 79.0, 121, 182, 263, 352, 418, 459, 477, 482, 484, 494, 531, 631,
              804, 967, 1039, 1054, 1036, 988, 902, 768, 636, 513, 405, 314, 246, 186, 132,
              88.7, 54.0, 28.5, 15.2, 7.90, 3.98, 1.95)
TABLE_3_WD = (62.4, 97.3, 158, 243, 365, 530, 713, 853, 944, 992, 1011, 1008, 968, 890, 776,
              642, 512, 409, 323, 253, 212, 161, 125, 100, 80.0, 63.2, 49.4, 38.8, 29.5, 21.1,
              14.1, 8.63, 4.55, 2.43, 1.26, 0.64, 0.31)
TABLE_4_WC = (62.4, 97.2, 158, 243, 364, 527, 708, 843, 929, 972, 991, 1000, 1007, 1012,
              1017, 1022, 1024, 1013, 974, 891, 776, 647, 512, 409, 325, 256, 199, 156, 118,
              84.4)  # 0.1 to 80 Hz
TABLE_4_WE = (62.5, 97.5, 159, 245, 368, 536, 723, 862, 939, 941, 880, 772, 632, 512, 409,
              323, 253, 202, 160, 125, 100, 80.1, 62.5, 50.0, 39.9, 31.6, 24.7, 19.4, 14.8,
              10.5)  # 0.1 to 80 Hz
TABLE_4_WJ = (31.0, 48.3, 78.5, 120, 181, 262, 351, 417, 458, 478, 484, 485, 483, 482, 489,
              524, 528, 793, 946, 1017, 1030, 1026, 1018, 1012, 1007, 1001, 991, 972, 931,
              843)  # 0.1 to 80 Hz
WF_NOMINAL = (0.02, 0.025, 0.0315, 0.04, 0.05, 0.063, 0.08, 0.1, 0.125, 0.16, 0.2, 0.25,
              0.315, 0.4, 0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0)
TABLE_3_WF = (24.2, 37.7, 59.7, 97.1, 157, 267, 461, 695, 895, 1006, 992, 854, 619, 384, 224,
              116, 53.0, 23.5, 9.98, 3.77, 1.55, 0.64, 0.25, 0.097)

# Entries that contradict the standard's own definition (Annex A) and their neighbours in
# the same column, which follow the definition to 0.01 dB: Wd at 10 Hz is printed 212,
# the definition gives 201.7 (-0.43 dB; 8 and 12.5 Hz agree); Wj at 4 Hz reads 528 in the
# transcription, the definition gives 628 (a digit slip, 1.5 dB; 3.15 and 5 Hz agree).
# They are kept out of the 0.1 dB comparison and checked to be the only outliers.
MISPRINTS = {("Wd", 10.0): 201.7, ("Wj", 4.0): 628.1}

TABLES = {"Wk": (NOMINAL, TABLE_3_WK), "Wd": (NOMINAL, TABLE_3_WD), "Wf": (WF_NOMINAL, TABLE_3_WF),
          "Wc": (NOMINAL, TABLE_4_WC), "We": (NOMINAL, TABLE_4_WE), "Wj": (NOMINAL, TABLE_4_WJ)}


def _table(name):
    freqs, factors = TABLES[name]
    return np.asarray(freqs[:len(factors)]), np.asarray(factors, dtype=float) / 1000.0


@pytest.mark.parametrize("name", list(TABLES))
def test_analogue_weighting_matches_the_standards_table_within_0_1_db(name):
    f, table = _table(name)
    db = 20 * np.log10(comfort.weighting_factor(f, name) / table)
    keep = np.array([(name, x) not in MISPRINTS for x in f])
    assert np.max(np.abs(db[keep])) < 0.1, dict(zip(f[keep], np.round(db[keep], 3)))
    # measured: within 0.05 dB wherever the table prints three significant figures (the
    # entries below 1/1000 print two: up to 0.08 dB of rounding there)
    three = keep & (table >= 0.001)
    assert np.max(np.abs(db[three])) < 0.06


def test_the_two_outliers_are_misprints_of_the_definition():
    for (name, f), value in MISPRINTS.items():
        freqs, table = _table(name)
        printed = table[list(freqs).index(f)] * 1000
        ours = comfort.weighting_factor(f, name) * 1000
        assert ours == pytest.approx(value, abs=0.1)
        assert abs(20 * math.log10(ours / printed)) > 0.4  # far off, unlike its neighbours


def test_the_tables_are_at_the_nominal_not_the_exact_band_centres():
    # at 10^(n/10) Hz (0.1259, 0.1585 Hz ...) Wk differs from the table by up to 0.2 dB
    # where nominal and exact differ by 1-2 %: the table was computed at the nominal ones
    _, table = _table("Wk")
    exact = 10 ** (np.arange(-10, 27) / 10)
    db_exact = 20 * np.log10(comfort.weighting_factor(exact, "Wk") / table)
    assert np.max(np.abs(db_exact)) > 0.15


def test_published_single_values():
    # ISO 8041-1:2017 Annex B, Table B.8: Wk at the exact centre 6.31 Hz is 1.054 (as the
    # phonometry project's reference data transcribe it)
    assert comfort.weighting_factor(10 ** 0.8, "Wk") == pytest.approx(1.054, abs=6e-4)
    # limits of the upward step: (f5/f6)^2 below it, 1 above (ISO 2631-1 Annex A)
    w = comfort.WEIGHTINGS["Wk"]
    assert comfort.weighting_factor(1.5, comfort.Weighting(
        "step", 1e-6, 1e6, f5=w.f5, q5=w.q5, f6=w.f6, q6=w.q6)) < 1.0
    assert comfort.weighting_factor(0.01, comfort.Weighting(
        "step", 1e-9, 1e9, f5=w.f5, q5=w.q5, f6=w.f6, q6=w.q6)) == pytest.approx(
        (w.f5 / w.f6) ** 2, rel=1e-3)


def _freqz_db(name, fs, f):
    """The digital filter's response by scipy.signal.freqz, section by section."""
    h = np.ones(len(f), dtype=complex)
    for sec in comfort.digital_sos(name, fs):
        _, hs = signal.freqz(sec[:3], sec[3:], worN=f, fs=fs)
        h *= hs
    return 20 * np.log10(np.abs(h))


@pytest.mark.parametrize("name", ["Wk", "Wd", "We", "Wc", "Wj"])
def test_digital_filter_at_1_khz_within_0_1_db_of_the_analogue_to_80_hz(name):
    f = np.geomspace(0.1, 80.0, 800)
    err = _freqz_db(name, 1000.0, f) - comfort.weighting_db(f, name)
    assert np.max(np.abs(err)) < 0.1
    assert np.max(np.abs(err)) < 0.02  # measured: 0.012 dB at most
    # and against the standard's table at its band centres up to 80 Hz
    ft, table = _table(name)
    keep = np.array([(name, x) not in MISPRINTS and x <= 80 for x in ft])
    db = _freqz_db(name, 1000.0, ft[keep]) - 20 * np.log10(table[keep])
    assert np.max(np.abs(db)) < 0.1


@pytest.mark.parametrize("fs, f_max, bound", [(500.0, 80.0, 0.06), (400.0, 80.0, 0.1),
                                              (200.0, 35.0, 0.1), (2000.0, 80.0, 0.02)])
def test_digital_filter_at_other_rates(fs, f_max, bound):
    f = np.geomspace(0.1, f_max, 400)
    for name in ("Wk", "We"):
        assert np.max(np.abs(_freqz_db(name, fs, f) - comfort.weighting_db(f, name))) < bound


def test_motion_sickness_weighting_is_exact_at_low_rates_too():
    f = np.geomspace(0.02, 4.0, 200)
    for fs in (100.0, 1000.0):
        assert np.max(np.abs(_freqz_db("Wf", fs, f) - comfort.weighting_db(f, "Wf"))) < 0.01


def test_why_not_the_bilinear_transform():
    # the bilinear transform, each section pre-warped at its own corner, is 0.12 dB low at
    # 80 Hz at 1 kHz (the module docstring's claim)
    fs = 1000.0
    h = np.ones(1, dtype=complex)
    for b, a, f_c in comfort.analogue_sections("Wk"):
        k = math.pi * f_c / math.tan(math.pi * f_c / fs)
        bz, az = signal.bilinear(b, a, fs=k)
        h = h * signal.freqz(bz, az, worN=[80.0], fs=fs)[1]
    err = 20 * math.log10(abs(h[0])) - comfort.weighting_db(80.0, "Wk")
    assert err == pytest.approx(-0.12, abs=0.01)


def test_digital_filter_is_stable_and_cached_copies_are_independent():
    sos = comfort.digital_sos("Wk", 1000.0)
    assert sos.shape == (4, 6) and np.all(sos[:, 3] == 1.0)
    for sec in sos:
        assert np.max(np.abs(np.roots(sec[3:]))) < 1.0
    sos[:] = 0.0
    assert np.any(comfort.digital_sos("Wk", 1000.0) != 0.0)
    assert comfort.digital_sos("We", 1000.0).shape == (3, 6)  # no upward step


@pytest.mark.parametrize("f", [0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 31.5, 63.0])
@pytest.mark.parametrize("name", ["Wk", "We"])
def test_weighted_rms_of_a_unit_sine_is_the_factor_over_sqrt2(name, f):
    fs = 1000.0
    t = np.arange(int(30 * fs)) / fs
    x = np.sin(2 * math.pi * f * t)
    # the first 10 s let the 0.4 Hz high pass settle; the last 20 s hold whole periods
    aw = comfort.weighted_rms(x, fs, name, skip=10.0)
    assert aw == pytest.approx(comfort.weighting_factor(f, name) / math.sqrt(2), rel=2.5e-3)


def test_vdv_of_a_sine_and_of_a_pulse_in_closed_form():
    fs = 1000.0
    A, f, T = 1.7, 2.0, 8.0
    t = np.arange(int(T * fs)) / fs
    x = A * np.sin(2 * math.pi * f * t)
    # int_0^T (A sin)^4 dt = 3 A^4 T / 8 over whole periods (also exact for the sum)
    assert comfort.vdv(x, fs) == pytest.approx(A * (3 * T / 8) ** 0.25, rel=1e-12)
    pulse = np.zeros(5000)
    pulse[1000:1250] = 2.0  # 0.25 s at 2 m/s^2: VDV = 2 * 0.25^(1/4)
    assert comfort.vdv(pulse, fs) == pytest.approx(2.0 * 0.25 ** 0.25, rel=1e-12)
    # weighted: the weighting factor times the closed form, after the transient
    x = np.sin(2 * math.pi * 4.0 * np.arange(int(28 * fs)) / fs)
    assert comfort.vdv(x, fs, "Wk", skip=8.0) == pytest.approx(
        comfort.weighting_factor(4.0, "Wk") * (3 * 20.0 / 8) ** 0.25, rel=2.5e-3)


def test_crest_factor_and_mtvv():
    fs = 1000.0
    t = np.arange(int(20 * fs)) / fs
    x = np.sin(2 * math.pi * 5.0 * t)
    assert comfort.crest_factor(x, fs) == pytest.approx(math.sqrt(2), rel=1e-6)
    assert comfort.mtvv(x, fs) == pytest.approx(1 / math.sqrt(2), rel=1e-6)
    shock = 0.1 * x.copy()
    shock[5000:5100] += 5.0  # 0.1 s at 5 m/s^2 on a quiet signal
    # the running 1 s RMS over the shock: sqrt(0.1 * 25 / 1) plus the background, roughly
    assert comfort.mtvv(shock, fs) == pytest.approx(math.sqrt(2.5), rel=0.02)
    assert comfort.crest_factor(shock, fs) > 9  # where ISO 2631-1 wants VDV and MTVV
    ev = comfort.evaluate(shock, fs, None)
    assert ev["rms"] == pytest.approx(comfort.weighted_rms(shock, fs, None))
    assert ev["peak"] == pytest.approx(np.max(np.abs(shock)))


def test_comfort_reactions_follow_annex_c():
    assert comfort.comfort_reactions(0.2) == ["not uncomfortable"]
    assert comfort.comfort_reactions(0.55) == ["a little uncomfortable", "fairly uncomfortable"]
    assert comfort.comfort_reactions(3.0) == ["extremely uncomfortable"]


def _run_data(corners=True, n=20001, dt=0.001):
    t = np.arange(n) * dt
    data = {"time": t, "vehicle.a_g": np.sin(2 * math.pi * 4.0 * t),
            "vehicle.alpha_theta": 0.5 * np.sin(2 * math.pi * 1.0 * t),
            "vehicle.alpha_phi": 0.3 * np.sin(2 * math.pi * 0.8 * t)}
    if corners:
        for k, c in enumerate(comfort.CORNERS):
            data[f"vehicle.a_s_{c}"] = (1 + k) * np.sin(2 * math.pi * 8.0 * t)
    return data


def test_metrics_of_a_run_with_units():
    data = _run_data()
    m = comfort.metrics(data, skip=5.0)
    assert set(m) == set(comfort.UNITS)
    assert m["body_acc_wk_rms"] == pytest.approx(
        comfort.weighting_factor(4.0, "Wk") / math.sqrt(2), rel=3e-3)
    assert m["pitch_acc_we_rms"] == pytest.approx(
        0.5 * comfort.weighting_factor(1.0, "We") / math.sqrt(2), rel=3e-3)
    assert m["corner_acc_wk_rms_RR"] == pytest.approx(4 * m["corner_acc_wk_rms_FL"], rel=1e-9)
    assert comfort.UNITS["body_acc_wk_rms"] == "m/s^2"
    assert comfort.UNITS["body_acc_wk_vdv"] == "m/s^1.75"
    assert comfort.UNITS["roll_acc_we_vdv"] == "rad/s^1.75"
    assert comfort.UNITS["pitch_acc_we_crest"] == "1"
    assert comfort.UNITS["corner_acc_wk_mtvv_FL"] == "m/s^2"
    # dt given explicitly: the same numbers (to the rounding of the time column)
    assert comfort.metrics(data, dt=0.001, skip=5.0) == pytest.approx(m, rel=1e-9)
    # without the corners: only the centre figures
    assert not any(k.startswith("corner") for k in comfort.metrics(_run_data(corners=False)))


def test_errors_say_what_is_wrong():
    with pytest.raises(ValueError, match="unknown weighting 'Wz'; known: Wk, Wd"):
        comfort.weighting_factor(1.0, "Wz")
    with pytest.raises(ValueError, match=r"Wx: f1 must be > 0 but was -1"):
        comfort.Weighting("Wx", -1.0, 100.0)
    with pytest.raises(ValueError, match="fs must be a finite sample rate > 0 Hz but was 0.0"):
        comfort.digital_sos("Wk", 0.0)
    with pytest.raises(ValueError, match="holds nan"):
        comfort.weighted_rms([0.0, float("nan")], 1000.0, "Wk")
    with pytest.raises(ValueError, match="skip must be >= 0 s and shorter"):
        comfort.weighted_rms(np.zeros(100), 1000.0, "Wk", skip=1.0)
    data = _run_data(corners=False, n=100)
    data["time"] = data["time"] ** 2
    with pytest.raises(ValueError, match="not uniform"):
        comfort.metrics(data)
    with pytest.raises(ValueError, match="envelope, not a time series"):
        comfort.metrics({"time": np.arange(3.0), "vehicle.a_g": (np.zeros(3), np.ones(3))})


@pytest.mark.parametrize("blocks", [(1000,), (1, 7, 993, 1000, 250), (300,) * 9])
def test_the_observer_block_by_block_equals_metrics_on_the_whole_series(blocks):
    """ComfortObserver (the filter state carried from block to block, the figures
    accumulated in constant memory) against comfort.metrics on the whole series at once;
    blocks shorter than the 1 s MTVV window included, and a shock late in the run."""
    from cosim.car.comfort import ComfortObserver
    dt = 1e-3
    n = 1 + sum(blocks)  # the initial point, then the blocks, as the master hands them
    rng = np.random.default_rng(3)
    t = np.arange(n) * dt
    heave = rng.normal(0.0, 1.0, n) + np.sin(2 * np.pi * 5.0 * t)
    heave[int(0.8 * n)] += 40.0  # a shock: crest factor and MTVV move
    pitch = rng.normal(0.0, 0.3, n)
    rows = np.column_stack([pitch, np.zeros(n), heave])  # columns as the value vector has them
    obs = ComfortObserver(["vehicle.a_g", "vehicle.alpha_theta", "other"], dt)
    # the master binds the signals it takes (SIGNALS' order: heave, then pitch) to columns
    assert obs.signals == ("vehicle.a_g", "vehicle.alpha_theta")
    obs.bind([2, 0])
    obs.observe(0, t[:1], rows[:1])
    k = 1
    for m in blocks:
        obs.observe(k, t[k:k + m], rows[k:k + m])
        k += m
    got = obs.metrics()
    want = comfort.metrics({"time": t, "vehicle.a_g": heave, "vehicle.alpha_theta": pitch},
                           dt=dt)
    assert set(got) == set(want) == {f"{stem}_{kind}" for stem in ("body_acc_wk",
                                                                    "pitch_acc_we")
                                     for kind in ("rms", "vdv", "crest", "mtvv")}
    for name, value in want.items():
        assert got[name] == pytest.approx(value, rel=1e-12), name
