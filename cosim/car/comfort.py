"""Ride comfort after ISO 2631-1:1997: frequency-weighted RMS, VDV, crest factor, MTVV.

What the paper uses and what vehicle engineers expect
-----------------------------------------------------
The paper (Sec. V.A) judges comfort by the **unweighted** RMS and peak of the body's heave,
pitch and roll accelerations at the centre of gravity (``cosim.car.metrics``: ``body_acc_rms``,
``pitch_acc_rms``, ``roll_acc_rms``). Every hertz counts the same there, so the wheel-hop
content near 10 Hz weighs as much as the body modes near 1-1.5 Hz.

Vehicle engineers judge ride comfort by **ISO 2631-1**: the acceleration passes through a
frequency weighting that follows human sensitivity (vertical ``Wk``, most sensitive at 4 to
8 Hz and half as sensitive at 1 Hz; rotational ``We``, most sensitive below 1 Hz), and the
weighted RMS ``a_w`` is the basic figure (its Sec. 6.1). Where the signal holds shocks
(crest factor, peak over ``a_w``, above 9; Sec. 6.2.1) the standard adds the running RMS
maximum ``MTVV`` (Sec. 6.3.1, 1 s integration) and the fourth-power vibration dose value
``VDV`` (Sec. 6.3.2); ``MTVV / a_w > 1.5`` or ``VDV / (a_w T^(1/4)) > 1.75`` flag that the
basic method underestimates (Sec. 6.3.3). Annex C.2.3 maps ``a_w`` to comfort reactions
(:data:`COMFORT_REACTIONS`).

Two cautions when reading the numbers of this model: ISO 2631-1 is defined at the
person-seat interface, and the model has no seat, so these are weighted accelerations of
the body structure (at the centre of gravity and above each wheel), comparable between
controllers but not a passenger's exposure; and the rotational values are reported in
rad/s^2 without the standard's multiplying factors (Sec. 8.2), which only matter when
rotations are summed with translations into one total value.

The weightings
--------------
Each weighting is the product of (ISO 2631-1:1997 Annex A, "Mathematical definition of
the frequency weightings", and its table of parameters; ISO 8041:2005 repeats them, as
quoted in Table 3.1 of the Larson Davis HVM200 reference manual; the parameter names are
the standard's):

- band limiting, a 2nd-order Butterworth high pass ``f1`` and low pass ``f2``
  (``Q1 = Q2 = 1/sqrt(2)``):
  ``Hh = s^2 / (s^2 + w1 s / Q1 + w1^2)``, ``Hl = w2^2 / (s^2 + w2 s / Q2 + w2^2)``;
- the acceleration-velocity transition ``Ht = (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2)``
  (``f3 = inf``: no zero; ``f4 = inf``: no transition);
- the upward step
  ``Hs = (1 + s / (Q5 w5) + s^2 / w5^2) / (1 + s / (Q6 w6) + s^2 / w6^2) * (w5 / w6)^2``
  (unity at high frequency, ``(f5 / f6)^2`` at low; ``f5 = f6 = inf``: no step);
- a gain ``K`` (1 for all of ISO 2631-1's weightings);

with ``w_i = 2 pi f_i``. The standard's own weighting factors (its Tables 3 and 4) are
listed at the **nominal** one-third-octave frequencies (0.125, 0.16, ... Hz); evaluated
there this definition reproduces them within 0.05 dB (``tests/unit/test_comfort.py``).

The digital filter
------------------
:func:`digital_sos` gives one second-order section per analogue section. Poles and
zeros are mapped exactly (``z = exp(s T)``, the matched z-transform), so every corner,
resonance and zero sits where the standard puts it, and the high pass keeps its double
zero at DC; a section with more poles than zeros (the low pass, the a-v transition) gets
as many extra zeros, fitted with the gain by linear least squares on the squared
magnitude (linear in the extra zeros' autocorrelation) against the analogue section over
its band, in relative terms, then factorised into the minimum-phase polynomial. Measured
against the analogue weighting from 0.1 to 80 Hz (``tests/unit/test_comfort.py``): within
0.012 dB at 1 kHz for Wk, Wd, We, Wc and Wj, 0.05 dB at 500 Hz, 0.1 dB at 400 Hz; in
general within 0.1 dB up to about a fifth of the sample rate (200 Hz: 38 Hz). Wf (0.02 to
4 Hz) is within 0.01 dB at 100 Hz and above.
The textbook alternative, the bilinear transform with each section pre-warped at its own
corner, compresses the frequency axis towards the Nyquist frequency: at 1 kHz it is 0.12 dB
low at 80 Hz (the 12.5 Hz a-v transition and the 100 Hz low pass both err there), outside
a 0.1 dB budget; without pre-warping it is 0.3 dB low.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields

import numpy as np

from cosim.car.constants import CORNERS

INF = math.inf
_Q_BUTTERWORTH = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class Weighting:
    """One frequency weighting of ISO 2631-1:1997 Annex A (its parameters, as ISO 8041:2005
    repeats them). Frequencies in Hz, ``inf`` where the stage is absent."""

    name: str
    f1: float  # band-limiting high-pass corner [Hz]
    f2: float  # band-limiting low-pass corner [Hz]
    f3: float = INF  # a-v transition: zero [Hz]
    f4: float = INF  # a-v transition: poles [Hz]
    q4: float = 1.0  # a-v transition: quality factor [1]
    f5: float = INF  # upward step: zeros [Hz]
    q5: float = 1.0  # upward step: zeros' quality factor [1]
    f6: float = INF  # upward step: poles [Hz]
    q6: float = 1.0  # upward step: poles' quality factor [1]
    k: float = 1.0  # gain K [1]
    q1: float = _Q_BUTTERWORTH  # band-limiting high pass: quality factor [1]
    q2: float = _Q_BUTTERWORTH  # band-limiting low pass: quality factor [1]
    use: str = ""

    def __post_init__(self):
        for f in fields(self):
            if f.name in ("name", "use"):
                continue
            value = getattr(self, f.name)
            if not (value > 0):  # also rejects nan
                raise ValueError(f"{self.name}: {f.name} must be > 0 but was {value!r}")
        if not self.f1 < self.f2:
            raise ValueError(f"{self.name}: f1 must be below f2 but f1 = {self.f1!r} Hz, "
                             f"f2 = {self.f2!r} Hz")
        if math.isinf(self.f5) != math.isinf(self.f6):
            raise ValueError(f"{self.name}: f5 and f6 must both be finite or both inf but "
                             f"were {self.f5!r} and {self.f6!r} Hz")


#: The parameters of ISO 2631-1:1997 Annex A, as ISO 8041:2005 lists them (quoted in the
#: Larson Davis HVM200 reference manual, Table 3.1, "source: ISO 8041").
WEIGHTINGS = {
    "Wk": Weighting("Wk", 0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91,
                    use="vertical (z) at the seat surface and feet; principal"),
    "Wd": Weighting("Wd", 0.4, 100.0, 2.0, 2.0, 0.63,
                    use="horizontal (x, y) at the seat surface; principal"),
    "Wf": Weighting("Wf", 0.08, 0.63, INF, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80,
                    use="vertical, motion sickness; principal"),
    "Wc": Weighting("Wc", 0.4, 100.0, 8.0, 8.0, 0.63, use="seat back, fore-and-aft (x)"),
    "We": Weighting("We", 0.4, 100.0, 1.0, 1.0, 0.63, use="rotational (roll, pitch, yaw)"),
    "Wj": Weighting("Wj", 0.4, 100.0, INF, INF, 1.0, 3.75, 0.91, 5.32, 0.91,
                    use="vertical, recumbent, under the head (x)"),
}

#: ISO 2631-1:1997 Annex C.2.3: likely reactions to a weighted RMS a_w [m/s^2] in public
#: transport; the ranges overlap as printed: (lower, upper, reaction).
COMFORT_REACTIONS = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, INF, "extremely uncomfortable"),
)


def get_weighting(weighting) -> Weighting:
    """A :class:`Weighting` from itself or its name (``"Wk"``, ``"We"``, ...)."""
    if isinstance(weighting, Weighting):
        return weighting
    try:
        return WEIGHTINGS[weighting]
    except (KeyError, TypeError):
        raise ValueError(f"unknown weighting {weighting!r}; known: "
                         f"{', '.join(WEIGHTINGS)}") from None


# ---------------------------------------------------------------------------- analogue
def analogue_sections(weighting) -> list:
    """The analogue weighting as sections ``[(b, a, f_c), ...]``: ``b``, ``a`` polynomial
    coefficients in ``s`` [rad/s], highest power first, each of degree 2 (leading zeros
    where lower); ``f_c`` [Hz] the section's characteristic frequency. Order: high pass,
    low pass, a-v transition (if any), upward step (if any); the gain K is in the first."""
    w = get_weighting(weighting)
    two_pi = 2.0 * math.pi
    w1, w2 = two_pi * w.f1, two_pi * w.f2
    out = [(np.array([w.k, 0.0, 0.0]), np.array([1.0, w1 / w.q1, w1 * w1]), w.f1),
           (np.array([0.0, 0.0, w2 * w2]), np.array([1.0, w2 / w.q2, w2 * w2]), w.f2)]
    if math.isfinite(w.f4):
        w4 = two_pi * w.f4
        # (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2), times w4^2 over and under
        zero = [0.0, w4 * w4 / (two_pi * w.f3), w4 * w4] if math.isfinite(w.f3) \
            else [0.0, 0.0, w4 * w4]
        out.append((np.array(zero), np.array([1.0, w4 / w.q4, w4 * w4]), w.f4))
    elif math.isfinite(w.f3):  # a zero without poles: not in the standard
        raise ValueError(f"{w.name}: f3 = {w.f3} Hz needs a finite f4")
    if math.isfinite(w.f5):
        w5, w6 = two_pi * w.f5, two_pi * w.f6
        # (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) * (w5/w6)^2
        out.append((np.array([1.0, w5 / w.q5, w5 * w5]), np.array([1.0, w6 / w.q6, w6 * w6]),
                    math.sqrt(w.f5 * w.f6)))
    return out


def analogue(weighting):
    """The whole analogue weighting ``(b, a)``, polynomials in ``s`` [rad/s]."""
    b, a = np.array([1.0]), np.array([1.0])
    for bs, as_, _ in analogue_sections(weighting):
        b, a = np.polymul(b, bs), np.polymul(a, as_)
    return np.trim_zeros(b, "f"), a


def weighting_factor(frequency, weighting) -> np.ndarray:
    """``|W(j 2 pi f)|`` [1] of the analogue weighting at ``frequency`` [Hz] (the weighting
    factor that ISO 2631-1 tabulates, there times 1000)."""
    f = np.asarray(frequency, dtype=float)
    s = 2j * math.pi * f
    h = np.ones_like(s)
    for b, a, _ in analogue_sections(weighting):
        h = h * np.polyval(b, s) / np.polyval(a, s)
    return np.abs(h)


def weighting_db(frequency, weighting) -> np.ndarray:
    """The weighting factor in decibels, ``20 log10 |W|`` [dB]."""
    return 20.0 * np.log10(weighting_factor(frequency, weighting))


# ----------------------------------------------------------------------------- digital
def _min_phase_factor(r: np.ndarray, w: np.ndarray) -> np.ndarray:
    """A real polynomial ``C`` in ``z^-1`` of degree ``d = len(r) - 1`` with
    ``|C(e^jw)|^2`` closest to ``r0 + 2 sum_k r_k cos(k w)``, its zeros inside or on the unit
    circle where possible (minimum phase)."""
    from itertools import combinations
    d = len(r) - 1
    target = r[0] + 2.0 * sum(r[k] * np.cos(k * w) for k in range(1, d + 1))
    if d == 0:
        return np.array([math.sqrt(max(r[0], 0.0))])
    roots = np.roots(np.concatenate([r[:0:-1], r]))  # z^d times the autocorrelation
    best, best_key = None, None
    for pick in combinations(range(len(roots)), d):
        c = np.poly(roots[list(pick)])
        if np.max(np.abs(c.imag)) > 1e-6 * np.max(np.abs(c)):
            continue  # not a real polynomial
        c = c.real
        mag2 = np.abs(np.polyval(c, np.exp(1j * w))) ** 2
        c = c * math.sqrt(max(np.sum(target * mag2), 0.0) / np.sum(mag2 * mag2))
        mag2 = np.abs(np.polyval(c, np.exp(1j * w))) ** 2
        error = float(np.max(np.abs(mag2 - target)) / np.max(np.abs(target)))
        outside = int(np.sum(np.abs(roots[list(pick)]) > 1.0 + 1e-6))
        key = (outside, round(error, 9))
        if best_key is None or key < best_key:
            best, best_key = c, key
    if best is None:  # pragma: no cover - a real autocorrelation always has a real factor
        raise ArithmeticError("no real factor of the fitted numerator")
    return best


def _fit_section(b, a, fs: float, f_c: float) -> np.ndarray:
    """One digital second-order section ``[b0, b1, b2, 1, a1, a2]`` for the analogue
    ``b(s) / a(s)``: its poles and zeros by ``z = exp(s T)`` (the matched z-transform),
    and for each pole in excess of the zeros one more zero, fitted with the gain by least
    squares on ``|H|^2`` against the analogue's (relative) over the section's band."""
    T = 1.0 / fs
    az = np.real(np.poly(np.exp(np.roots(a) * T)))
    zeros = np.roots(np.trim_zeros(np.asarray(b, dtype=float), "f"))
    bm = np.atleast_1d(np.real(np.poly(np.exp(zeros * T))))
    d = (len(az) - 1) - (len(bm) - 1)  # excess poles
    f_hi = min(0.45 * fs, 100.0 * f_c)
    f = np.geomspace(min(f_c / 100.0, f_hi / 10.0), f_hi, 400)
    w = 2.0 * math.pi * f * T
    z = np.exp(1j * w)
    s = 2j * math.pi * f
    target = np.abs(np.polyval(b, s) / np.polyval(a, s)) ** 2
    base = np.abs(np.polyval(bm, z)) ** 2 / np.abs(np.polyval(az, z)) ** 2
    # |C|^2 = r0 + 2 r1 cos w + ... + 2 r_d cos(d w): linear in the autocorrelation r
    basis = np.stack([np.ones_like(w)] + [2.0 * np.cos(k * w) for k in range(1, d + 1)],
                     axis=1)
    r, *_ = np.linalg.lstsq(basis * (base / target)[:, None], np.ones_like(w), rcond=None)
    bz = np.convolve(bm, _min_phase_factor(r, w))
    return np.concatenate([np.pad(bz, (0, 3 - len(bz))), np.pad(az, (0, 3 - len(az)))])


@functools.lru_cache(maxsize=64)
def _sos(weighting: Weighting, fs: float) -> np.ndarray:
    return np.array([_fit_section(b, a, fs, f_c) for b, a, f_c in analogue_sections(weighting)])


def digital_sos(weighting, fs: float) -> np.ndarray:
    """The weighting as second-order sections at sample rate ``fs`` [Hz], for
    ``scipy.signal.sosfilt`` (see the module docstring for the design and its accuracy).

    Within 0.1 dB of the analogue weighting up to about ``fs / 5`` (1 kHz: better than
    0.02 dB to 80 Hz); the band-limiting low pass at 100 Hz is only approximated when the
    Nyquist frequency is near or below it."""
    fs = float(fs)
    if not (fs > 0 and math.isfinite(fs)):
        raise ValueError(f"fs must be a finite sample rate > 0 Hz but was {fs!r}")
    return _sos(get_weighting(weighting), fs).copy()


def weight(signal, fs: float, weighting) -> np.ndarray:
    """``signal`` (uniformly sampled at ``fs`` [Hz]) through the weighting, from rest
    (zero initial state); the unit is the signal's. ``weighting=None``: unchanged."""
    x = np.asarray(signal, dtype=float)
    if weighting is None:
        return x.copy()
    from scipy.signal import sosfilt
    return sosfilt(digital_sos(weighting, fs), x)


# ------------------------------------------------------------------------ the figures
def _checked(x, fs: float, skip: float = 0.0) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or len(x) == 0:
        raise ValueError(f"the signal must be a non-empty 1-D series but had shape "
                         f"{x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("the signal holds nan or inf values")
    n = int(round(skip * fs))
    if not (0 <= n < len(x)):
        raise ValueError(f"skip must be >= 0 s and shorter than the signal "
                         f"({len(x) / fs:g} s) but was {skip!r} s")
    return x[n:]


def rms(x) -> float:
    """Root mean square of a series [its unit]."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def vdv_of(x, fs: float) -> float:
    """Fourth-power vibration dose value ``(int x^4 dt)^(1/4)`` of an already weighted
    series, rectangle rule at ``fs`` [Hz] (ISO 2631-1 Sec. 6.3.2) [unit * s^(1/4)]."""
    x = np.asarray(x, dtype=float)
    return float(np.sum(x ** 4) / fs) ** 0.25


def mtvv_of(x, fs: float, tau: float = 1.0) -> float:
    """Maximum transient vibration value of an already weighted series: the largest
    running RMS over ``tau`` [s] (linear integration, ISO 2631-1 Sec. 6.3.1); the series' own
    RMS when it is shorter than ``tau`` [its unit]."""
    x = np.asarray(x, dtype=float)
    n = max(1, int(round(tau * fs)))
    if len(x) <= n:
        return rms(x)
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    return float(np.sqrt(np.max(c[n:] - c[:-n]) / n))


def weighted_rms(signal, fs: float, weighting, skip: float = 0.0) -> float:
    """Frequency-weighted RMS ``a_w`` (ISO 2631-1 Sec. 6.1) of ``signal`` sampled at ``fs``
    [Hz]; ``skip`` [s] drops the first part (a filter transient) from the mean
    [the signal's unit]. ``weighting=None``: the unweighted RMS."""
    return rms(_checked(weight(_checked(signal, fs), fs, weighting), fs, skip))


def vdv(signal, fs: float, weighting=None, skip: float = 0.0) -> float:
    """Vibration dose value of the (weighted) signal [unit * s^(1/4), m/s^1.75 for an
    acceleration in m/s^2]."""
    return vdv_of(_checked(weight(_checked(signal, fs), fs, weighting), fs, skip), fs)


def crest_factor(signal, fs: float, weighting=None, skip: float = 0.0) -> float:
    """Peak of the (weighted) signal over its RMS [1] (ISO 2631-1 Sec. 6.2.1)."""
    x = _checked(weight(_checked(signal, fs), fs, weighting), fs, skip)
    r = rms(x)
    return float(np.max(np.abs(x)) / r) if r > 0 else math.nan


def mtvv(signal, fs: float, weighting=None, tau: float = 1.0, skip: float = 0.0) -> float:
    """Maximum transient vibration value of the (weighted) signal [its unit]."""
    return mtvv_of(_checked(weight(_checked(signal, fs), fs, weighting), fs, skip), fs, tau)


def evaluate(signal, fs: float, weighting, skip: float = 0.0, tau: float = 1.0) -> dict:
    """Every figure of one signal, the filter run once: ``{"rms", "vdv", "crest", "mtvv",
    "peak"}`` of the weighted signal."""
    x = _checked(weight(_checked(signal, fs), fs, weighting), fs, skip)
    r = rms(x)
    peak = float(np.max(np.abs(x)))
    return {"rms": r, "vdv": vdv_of(x, fs), "crest": peak / r if r > 0 else math.nan,
            "mtvv": mtvv_of(x, fs, tau), "peak": peak}


def comfort_reactions(a_w: float) -> list:
    """The reactions of ISO 2631-1 Annex C.2.3 whose range holds ``a_w`` [m/s^2] (one or,
    where the printed ranges overlap, two)."""
    return [text for lo, hi, text in COMFORT_REACTIONS if lo <= a_w < hi]


# --------------------------------------------------------------------------- the car

#: What :func:`metrics` evaluates: (name stem, signal, weighting, translational?).
SIGNALS = (
    ("body_acc_wk", "vehicle.a_g", "Wk", True),
    ("pitch_acc_we", "vehicle.alpha_theta", "We", False),
    ("roll_acc_we", "vehicle.alpha_phi", "We", False),
) + tuple((f"corner_acc_wk_{c}", f"vehicle.a_s_{c}", "Wk", True) for c in CORNERS)

_KINDS = ("rms", "vdv", "crest", "mtvv")


def _unit(kind: str, translational: bool) -> str:
    base = "m" if translational else "rad"
    return {"rms": f"{base}/s^2", "mtvv": f"{base}/s^2", "vdv": f"{base}/s^1.75",
            "crest": "1"}[kind]


def _name(stem: str, kind: str) -> str:
    # body_acc_wk_rms; corner figures keep the corner last: corner_acc_wk_rms_FL
    if stem.startswith("corner_"):
        head, corner = stem.rsplit("_", 1)
        return f"{head}_{kind}_{corner}"
    return f"{stem}_{kind}"


#: Every name :func:`metrics` can return, with its unit.
UNITS = {_name(stem, kind): _unit(kind, tr) for stem, _, _, tr in SIGNALS for kind in _KINDS}


def metrics(data: dict, dt: float | None = None, skip: float = 0.0, tau: float = 1.0) -> dict:
    """ISO 2631-1 comfort figures of one run: ``{name: value}``, units in :data:`UNITS`.

    ``data``: ``{"time": t, "vehicle.a_g": ..., ...}`` (``RunResult.data()``), whole series
    on a uniform grid; ``dt`` [s] the sample period (default: from ``data["time"]``).
    Evaluated where the signal is present: Wk of ``vehicle.a_g`` (``body_acc_wk_*``) and of
    the body above each wheel ``vehicle.a_s_<c>`` (``corner_acc_wk_*_<c>``), We of
    ``vehicle.alpha_theta`` and ``vehicle.alpha_phi`` (``pitch_acc_we_*``,
    ``roll_acc_we_*``); for each the weighted RMS (``_rms``), the VDV (``_vdv``), the
    crest factor (``_crest``) and the MTVV over ``tau`` [s] (``_mtvv``)."""
    if dt is None:
        t = np.asarray(data.get("time", ()), dtype=float)
        if len(t) < 2:
            raise ValueError("metrics needs dt or a 'time' series of at least two samples")
        steps = np.diff(t)
        dt = float(np.median(steps))
        if not (dt > 0) or np.max(np.abs(steps - dt)) > 1e-6 * dt + 1e-12:
            raise ValueError("metrics needs uniformly sampled series; 'time' is not "
                             f"uniform (steps from {steps.min():g} to {steps.max():g} s)")
    if not (dt > 0):
        raise ValueError(f"dt must be > 0 s but was {dt!r}")
    fs = 1.0 / dt
    out = {}
    for stem, signal, weighting, _ in SIGNALS:
        if signal not in data:
            continue
        value = data[signal]
        if isinstance(value, tuple):
            raise ValueError(f"{signal}: a (minima, maxima) envelope, not a time series; "
                             "comfort metrics need the whole series (RunResult.data())")
        figures = evaluate(value, fs, weighting, skip=skip, tau=tau)
        for kind in _KINDS:
            out[_name(stem, kind)] = figures[kind]
    return out


class ComfortObserver:
    """The comfort figures of :func:`metrics` while a run goes, in constant memory: an
    observer for :meth:`cosim.engine.execution.Execution.run` (the car adds it, `cosim.car.experiment.run_on`).

    Each of ``signals`` (those of :data:`SIGNALS` the system has) goes through its
    frequency weighting as second-order sections whose state is carried from block to block
    (from rest at the first point, as :func:`weight` filters a whole series), and the
    weighted RMS, VDV, crest factor and MTVV are accumulated. ``metrics()`` equals
    :func:`metrics` on the whole series (``tests/integration/test_master.py`` holds the
    two equal), ``units()`` gives their units."""

    def __init__(self, signals, step: float, tau: float = 1.0):
        wanted = set(signals)
        self._spec = [(stem, signal, weighting) for stem, signal, weighting, _ in SIGNALS
                      if signal in wanted]
        self.signals = tuple(signal for _, signal, _ in self._spec)
        self.fs = 1.0 / float(step)
        self._window = max(1, int(round(tau * self.fs)))
        self._items = []

    def bind(self, columns) -> None:
        self._items = []
        for (stem, signal, weighting), col in zip(self._spec, columns):
            try:
                sos = digital_sos(weighting, self.fs)
            except (ArithmeticError, ValueError) as exc:  # a sample rate the design cannot
                # take (a step of 1e-12 s): no figures for it, said once
                import logging
                logging.getLogger("cosim").warning(
                    "no ISO 2631-1 figures of %s at %g Hz: %s", signal, self.fs, exc)
                continue
            self._items.append({"stem": stem, "column": int(col), "sos": sos,
                                "zi": np.zeros((len(sos), 2)), "n": 0, "s2": 0.0,
                                "s4": 0.0, "peak": 0.0, "tail": np.zeros(0),
                                "window": -np.inf})

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None:
        from scipy.signal import sosfilt
        for it in self._items:
            x, it["zi"] = sosfilt(it["sos"], rows[:, it["column"]], zi=it["zi"])
            x2 = x * x
            it["n"] += len(x)
            it["s2"] += float(np.sum(x2))
            it["s4"] += float(np.sum(x2 * x2))
            if len(x):
                it["peak"] = max(it["peak"], float(np.max(np.abs(x))))
            joined = np.concatenate([it["tail"], x2])
            n = self._window
            if len(joined) > n:  # windows of n samples that end in this block
                c = np.concatenate([[0.0], np.cumsum(joined)])
                it["window"] = max(it["window"], float(np.max(c[n:] - c[:-n])))
            it["tail"] = joined[-n:]

    def metrics(self) -> dict:
        out = {}
        for it in self._items:
            if not it["n"]:
                continue
            r = math.sqrt(it["s2"] / it["n"])
            mtvv = r if it["n"] <= self._window else math.sqrt(it["window"] / self._window)
            figures = {"rms": r, "vdv": (it["s4"] / self.fs) ** 0.25,
                       "crest": it["peak"] / r if r > 0 else math.nan, "mtvv": mtvv}
            for kind, value in figures.items():
                out[_name(it["stem"], kind)] = value
        return out

    def units(self) -> dict:
        return {_name(it["stem"], kind): UNITS[_name(it["stem"], kind)]
                for it in self._items for kind in _KINDS}

    def close(self) -> None:
        pass


#: The comfort figures the compare report and a sweep's table show, in their order.
HEADLINE = ("body_acc_wk_rms", "pitch_acc_we_rms", "roll_acc_we_rms", "body_acc_wk_vdv",
            "pitch_acc_we_vdv", "roll_acc_we_vdv", "body_acc_wk_crest", "body_acc_wk_mtvv")


__all__ = ["Weighting", "WEIGHTINGS", "COMFORT_REACTIONS", "UNITS", "SIGNALS",
           "get_weighting", "analogue_sections", "analogue", "weighting_factor",
           "weighting_db", "digital_sos", "weight", "weighted_rms", "vdv", "crest_factor",
           "mtvv", "evaluate", "comfort_reactions", "metrics", "rms", "vdv_of", "mtvv_of",
           "ComfortObserver", "HEADLINE"]
