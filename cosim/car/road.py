"""Road excitation for the full-vehicle co-simulation (paper Sec. II.B).

The road is an *input signal*: four vertical displacements [m], positive up, one per
corner in the order FL, FR, RL, RR (left front, right front, left rear, right rear; the
paper's i = 1, 2, 3, 4).  Two sources are supported:

* a random road of an ISO 8608 class, generated from the filtered-white-noise model of
  the paper's eq. (10) in its dimensionally corrected form (see `road_model_track`)::

      q'(t) = -2*pi*n1*v*q(t) + 2*pi*n0*sqrt(G0*v)*w(t)                        (10)

  discretised exactly (it is an Ornstein-Uhlenbeck process), see `road_model_track`;
* a measured profile read from a CSV file: `cosim.car.road_csv.read_road_csv`.

Both give a `RoadProfile`, which interpolates linearly in time (`RoadProfile.sample`) and
writes itself to CSV (`RoadProfile.to_csv`: FMI cross-check CSV, its provenance in a
side file).

Left and right.  `generate_road` has three modes (details there): "delayed" (the default),
two independent tracks left and right, the rear wheels on the front tracks delayed by
wheelbase / v; "independent", four independent tracks; and "coherent", left and right
tracks whose coherence is that of an isotropic road surface (Dodds & Robson 1973,
`cosim.car.road_spectra.isotropic_cross_ratio`), the rear wheels again on the front tracks
delayed.  Each eq. (10) track wanders 4.0 cm RMS (class D) over tens of metres, so
independent left and right tracks differ by sqrt(2) times that, 5.7 cm RMS, over the
1.6 m track width: a quasi-static roll input that measured roads do not have (they are
coherent between the wheel paths at long wavelengths and incoherent at short ones).  On the
coherent road the difference is 1.75 cm RMS (tests/unit/test_road.py).

Default: "delayed".  Decision: the shipped configuration is the paper's stated setup, and
the paper (Sec. II.B) gives the road of *one single wheel* by eq. (10) and then "two
different random road profiles ... for the left and right sides", the rear ones by the
phase delay of the vehicle length: two eq. (10) tracks, with no left-right coherence model.
That is "delayed".  "coherent" is the more realistic road and is one option away
(``--road-mode coherent``); ``mr-cosim compare --evidence`` shows what it changes.

This module makes the roads (the eq. (10) tracks, the profile, the road of a run: `RoadSpec`);
the spectra they obey are in `cosim.car.road_spectra`. numpy only.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Union

import numpy as np

from cosim.car.constants import CORNERS, TRACK_COLUMNS
from cosim.car.road_spectra import (DEFAULT_N1, DEFAULT_TRACK_WIDTH, ISO8608_G0, ISO8608_N0,
                                    check_road_class, isotropic_cross_ratio, road_model_variance)
from cosim.engine.params import positive
from cosim.errors import UsageError

__all__ = [
    "DEFAULT_WHEELBASE",
    "ROAD_MODES",
    "road_model_track",
    "coherent_tracks",
    "RoadProfile",
    "RoadSpec",
    "generate_road",
    "sidecar_path",
]

# Corner order of every 4-vector and of the columns of `RoadProfile.tracks`, and the CSV
# column names of the four tracks: cosim.car.constants.CORNERS and
# cosim.car.constants.TRACK_COLUMNS.
#: CSV column names of a two-track (left/right) measured profile.
SIDE_COLUMNS = ("road_left", "road_right")

#: Default wheelbase l_f + l_r of the paper's vehicle [m] (1.2496 m + 1.4984 m).
DEFAULT_WHEELBASE = 2.748

#: The random-road modes of `generate_road`; "delayed" is the default.
ROAD_MODES = ("delayed", "independent", "coherent")
_MODES = ROAD_MODES + ("measured",)
#: Kilometres per hour in one metre per second.
KMH_PER_MPS = 3.6  # 1 m/s = 3.6 km/h

PathLike = Union[str, os.PathLike]


# --------------------------------------------------------------------------------------
# argument checks
# --------------------------------------------------------------------------------------
def _seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise UsageError(f"seed must be an integer >= 0 but was {seed!r}")
    return int(seed)


#: Peak memory of a generated road per sample [bytes]: 132 measured for 2e6 samples in
#: each mode (``ru_maxrss`` around ``generate_road(duration=2000, dt=0.001)``; the
#: innovations and the track are Python lists while the track is made), with a margin.
ROAD_BYTES_PER_SAMPLE = 160
#: The most cross-spectrum terms the "coherent" road may evaluate (frequencies x aliases):
#: 2**26, about 15 s at the 215 ns a term measured for `isotropic_cross_ratio` on 2**19
#: frequencies; the default road (20 s at 1 ms, 40 km/h) needs 1.6e5, an hour at 1 ms 1e7.
COHERENT_MAX_TERMS = 2 ** 26


def check_road_room(n_points: float, what: str, helps: str) -> None:
    """Refuse, before anything is allocated, a road of ``n_points`` samples (or grid points)
    that would not fit in the memory a run may take (`cosim.engine.limits.max_memory_bytes`)."""
    from cosim.engine.archive import format_bytes
    from cosim.engine.limits import ENV_MAX_MEMORY_BYTES, max_memory_bytes
    need, limit = n_points * ROAD_BYTES_PER_SAMPLE, max_memory_bytes()
    if need > limit:
        shown = format_bytes(need) if need < 2.0 ** 80 else f"{need:.3g} bytes"
        raise UsageError(f"{what} would take about {shown} in memory "
                         f"({ROAD_BYTES_PER_SAMPLE} bytes a sample while it is made), above the "
                         f"limit of {format_bytes(limit)} (the environment variable "
                         f"{ENV_MAX_MEMORY_BYTES} sets it); {helps}")


# --------------------------------------------------------------------------------------
# generator
# --------------------------------------------------------------------------------------
def road_model_track(
    n_steps: int,
    dt: float,
    speed: float,
    road_class: str = "D",
    n1: float = DEFAULT_N1,
    rng: Optional[np.random.Generator] = None,
) -> np.ndarray:
    """One road track of eq. (10), sampled exactly at t_k = k * dt, starting at q(0) = 0.

    Model (eq. (10) in the usual filtered-white-noise form: as printed it is dimensionally
    incomplete)::

        q'(t) = -a q(t) + b w(t),   a = 2 pi n1 v  [1/s],   b = 2 pi n0 sqrt(G0 v)

    with w a Gaussian white noise of unit *one-sided* spectral density, S_w(f) = 1 1/Hz for
    f >= 0, i.e. two-sided 1/2 and E[w(t) w(t + tau)] = delta(tau) / 2.

    Spectrum.  H(f) = b / (a + j 2 pi f), so the one-sided PSD of q is::

        G(f) = |H(f)|**2 * 1 = 4 pi**2 n0**2 G0 v / (4 pi**2 ((n1 v)**2 + f**2))
             = n0**2 G0 v / (f**2 + (n1 v)**2)                       [m^2/Hz]

    which for f >> n1 v is n0**2 G0 v / f**2 = Gd(f / v) / v, the ISO 8608 spectrum.

    Variance.  With integral_0^inf df / (f**2 + c**2) = pi / (2 c), c = n1 v::

        sigma**2 = integral_0^inf G(f) df = n0**2 G0 v * pi / (2 n1 v)
                 = pi n0**2 G0 / (2 n1)                              [m^2]

    (speed-independent).  Check in the time domain: the stationary Lyapunov equation
    0 = -2 a sigma**2 + b**2 / 2 gives sigma**2 = b**2 / (4 a), the same value.

    Exact discretisation.  Over one step::

        q(t + dt) = exp(-a dt) q(t) + integral_0^dt exp(-a (dt - s)) b w(t + s) ds

    and the integral is Gaussian, zero mean, independent of the past, with variance
    (b**2 / 2) integral_0^dt exp(-2 a s) ds = sigma**2 (1 - exp(-2 a dt)).  Hence::

        q[k+1] = phi q[k] + sqrt(sigma**2 (1 - phi**2)) N(0, 1),   phi = exp(-a dt)

    exactly, for any dt; the stationary autocorrelation is sigma**2 exp(-a |tau|), so the
    lag-1 autocorrelation is phi.

    Start.  q[0] = 0, so the vehicle starts on a level road with no step (kick).  The process
    is then not yet stationary: Var q(t) = sigma**2 (1 - exp(-2 a t)), time constant
    1 / (2 a) = 0.72 s at 40 km/h with n1 = 0.01 cycle/m.

    Parameters
    ----------
    n_steps : int
        Number of steps; the track has n_steps + 1 samples.
    dt : float  [s]
        Sample interval, > 0.
    speed : float  [m/s]
        Vehicle speed v, > 0.
    road_class : str
        ISO 8608 class 'A'..'H'.
    n1 : float  [cycle/m]
        Lower spatial cut-off, > 0.
    rng : numpy.random.Generator, optional
        Source of the N(0, 1) draws (n_steps of them); default ``default_rng()``.

    Returns
    -------
    numpy.ndarray  [m]
        q[0..n_steps], q[0] = 0.
    """
    if isinstance(n_steps, bool) or not isinstance(n_steps, numbers.Integral) or n_steps < 1:
        raise UsageError(f"n_steps must be an integer >= 1 but was {n_steps!r}")
    dt = positive("dt", dt, "s")
    v = positive("speed", speed, "m/s")
    n1 = positive("n1", n1, "cycle/m")
    var = road_model_variance(road_class, n1)  # sigma**2 = pi n0^2 G0 / (2 n1)
    check_road_room(n_steps + 1, f"a road track of {n_steps + 1:,} samples", "fewer steps")
    if rng is None:
        rng = np.random.default_rng()
    a = 2.0 * math.pi * n1 * v  # a = 2 pi n1 v  [1/s], eq. (10)
    phi = math.exp(-a * dt)  # phi = exp(-a dt)
    step_sd = math.sqrt(var * -math.expm1(-2.0 * a * dt))  # sqrt(sigma^2 (1 - exp(-2 a dt)))
    innovations = (rng.standard_normal(int(n_steps)) * step_sd).tolist()
    q = [0.0]  # q(0) = 0
    x = 0.0
    append = q.append
    for e in innovations:  # q[k+1] = phi q[k] + e[k]
        x = phi * x + e
        append(x)
    return np.asarray(q, dtype=float)


def coherent_tracks(
    n_steps: int,
    dt: float,
    speed: float,
    road_class: str = "D",
    n1: float = DEFAULT_N1,
    track_width: float = DEFAULT_TRACK_WIDTH,
    rngs=None,
) -> np.ndarray:
    """Left and right tracks of eq. (10) with the isotropic coherence, at t_k = k * dt.

    Each track alone has exactly the law of `road_model_track` (the sampled eq. (10)
    process started at 0); between them the cross-spectrum is gamma(n) times the PSD,
    gamma of `isotropic_cross_ratio` at n = f / v.

    Method: spectral synthesis of a common and two own parts, z_L = A + B_L, z_R = A + B_R,
    A, B_L, B_R independent, on a circular grid of M samples (numpy FFT):

    * the stationary sampled eq. (10) track (an AR(1) sequence, `road_model_track`) has the
      one-sided PSD, on f in [0, 1 / (2 dt)],
      S(f) = 2 dt sigma**2 (1 - phi**2) / (1 - 2 phi cos(2 pi f dt) + phi**2), which is
      the continuous G(f) of `cosim.car.road_spectra.road_model_psd` summed over its
      aliases f + j / dt;
    * the cross-spectrum of the sampled tracks is likewise C(f) = sum_j gamma G(|f + j/dt|),
      summed over the aliases while gamma is not negligible (gamma G <= G: 0 <= C <= S);
    * A gets the PSD C, B_L and B_R each S - C: each track has the PSD S, the pair the
      cross-spectrum C, i.e. the coherence (C / S)**2, which is gamma(f / v)**2 wherever
      the aliases of gamma are negligible (a sample spacing v dt below about 1 m);
    * each part is white N(0, 1) noise of M samples, rfft, times sqrt(PSD * fs / 2), irfft:
      a stationary Gaussian sequence whose covariance is the M-periodic sum of the wanted
      one.  The first n_steps + 1 samples are used; M >= n_steps + 1 + 20 / (a dt)
      (a = 2 pi n1 v), so the wrapped-around covariance is below exp(-20) of the variance.

    Start: z[k] - phi**k z[0] for each track, phi = exp(-a dt).  For an AR(1) sequence this
    is exactly the sequence started at 0 with the same innovations, as `road_model_track`
    starts: the vehicle starts on a level road.

    Cost O(M log M); M grows as 1 / speed for a given dt (about 65 000 for 20 s at 1 ms
    and 40 km/h).

    Parameters
    ----------
    n_steps, dt, speed, road_class, n1
        As `road_model_track`.
    track_width : float  [m]
        Distance between the wheel paths, > 0 (`DEFAULT_TRACK_WIDTH`).
    rngs : sequence of three numpy.random.Generator, optional
        Sources of the common, the left and the right part (M N(0, 1) draws each);
        default three ``default_rng()``.

    Returns
    -------
    numpy.ndarray  [m]
        Shape (n_steps + 1, 2): left, right; row 0 is 0.
    """
    if isinstance(n_steps, bool) or not isinstance(n_steps, numbers.Integral) or n_steps < 1:
        raise UsageError(f"n_steps must be an integer >= 1 but was {n_steps!r}")
    dt = positive("dt", dt, "s")
    v = positive("speed", speed, "m/s")
    n1 = positive("n1", n1, "cycle/m")
    track_width = positive("track_width", track_width, "m")
    var = road_model_variance(road_class, n1)
    g0 = ISO8608_G0[check_road_class(road_class)]
    if rngs is None:
        rngs = [np.random.default_rng() for _ in range(3)]
    a = 2.0 * math.pi * n1 * v  # [1/s]
    phi = math.exp(-a * dt)
    n_out = int(n_steps) + 1
    # the grid: the run and 20 correlation times 1 / a of the road beyond it (module
    # docstring), both bounded before anything is allocated
    pad = 20.0 / (a * dt)
    if n_out + pad > 2.0 ** 62:
        m = float(n_out + pad)
    else:
        m = 1 << (n_out + int(math.ceil(pad))).bit_length()  # power of 2
    helps = ("a higher speed or a longer step (--speed-kmh, --step: the grid holds 20 "
             "correlation times 1 / (2 pi n1 v) of the road beyond the run), a shorter "
             "duration, or the road mode 'delayed' (--road-mode delayed), which needs no grid")
    check_road_room(m, f"the coherent road's spectral grid of {m:,.0f} points ({n_out:,} samples "
                   f"of {dt!r} s and 20 correlation times, {20.0 / a:.4g} s, at {v:.4g} m/s)",
                helps)
    m = int(m)
    fs = 1.0 / dt
    # the sampled cross-spectrum: summed over the aliases f + j fs while gamma matters
    # (gamma(n) < exp(-45) G-relative for 2 pi B |n| > 50)
    j_max = int(math.ceil(50.0 * v / (2.0 * math.pi * track_width * fs))) + 1
    terms = (2 * j_max + 1) * (m // 2 + 1)
    if terms > COHERENT_MAX_TERMS:
        raise UsageError(
            f"the coherent road at a sample spacing v dt = {v * dt:.4g} m (speed {v:.4g} m/s, "
            f"step {dt!r} s) sums its cross-spectrum over {2 * j_max + 1:,} aliases of "
            f"{m // 2 + 1:,} frequencies, {terms:,} terms, above the limit of "
            f"{COHERENT_MAX_TERMS:,} (cosim.car.road.COHERENT_MAX_TERMS, about 15 s); a lower "
            "speed or a shorter step (--speed-kmh, --step: a spacing v dt below a metre "
            "needs 5 aliases), a shorter duration, or the road mode 'delayed' "
            "(--road-mode delayed)")
    f = np.fft.rfftfreq(m, dt)  # 0 .. fs / 2
    # the sampled track's one-sided PSD (AR(1) spectrum = aliased G)
    s_track = 2.0 * dt * var * -math.expm1(-2.0 * a * dt) / (
        1.0 - 2.0 * phi * np.cos(2.0 * math.pi * f * dt) + phi * phi)
    cross = np.zeros_like(f)
    for j in range(-j_max, j_max + 1):
        fj = np.abs(f + j * fs)
        cross += isotropic_cross_ratio(fj / v, track_width, n1) * (
            ISO8608_N0 ** 2 * g0 * v / (fj * fj + (n1 * v) ** 2))
    cross = np.minimum(cross, s_track)  # rounding only: gamma G <= G termwise
    scale = fs / 2.0
    amp_common = np.sqrt(cross * scale)
    amp_own = np.sqrt((s_track - cross) * scale)
    common, left, right = (np.fft.rfft(r.standard_normal(m)) for r in rngs)
    z_left = np.fft.irfft(amp_common * common + amp_own * left, m)[:n_out]
    z_right = np.fft.irfft(amp_common * common + amp_own * right, m)[:n_out]
    decay = phi ** np.arange(n_out, dtype=float)  # phi**k
    out = np.empty((n_out, 2))
    out[:, 0] = z_left - decay * z_left[0]
    out[:, 1] = z_right - decay * z_right[0]
    return out


def delayed_track(time: np.ndarray, track: np.ndarray, delay: float) -> np.ndarray:
    """track(t - delay) by linear interpolation; track[0] is held for t < delay.

    For a generated track track[0] = q(0) = 0, so the delayed wheel sees a level road (0)
    until it reaches the point where the leading wheel was at t = 0.  On a uniform grid the
    interpolation is done in sample index (delay = (m + frac) dt), so that a delay of a whole
    number of steps (to 1e-9 of a step) gives an exact copy of the shifted samples.
    """
    steps = np.diff(time)
    dt = steps[0]
    if not np.all(np.abs(steps - dt) <= 1e-9 * dt):
        return np.interp(time - delay, time, track, left=track[0])
    shift = delay / dt  # delay in samples
    m = int(math.floor(shift))
    frac = shift - m
    if frac < 1e-9:
        frac = 0.0
    elif frac > 1.0 - 1e-9:
        m, frac = m + 1, 0.0
    # out[k] = (1 - frac) track[k - m] + frac track[k - m - 1], track[j < 0] = track[0]
    padded = np.concatenate((np.full(m + 1, track[0]), track))
    n = track.size
    lead = padded[1 : n + 1]  # track[k - m]
    if frac == 0.0:
        return lead.copy()
    return (1.0 - frac) * lead + frac * padded[:n]  # padded[:n] = track[k - m - 1]


def generate_road(
    road_class: str = "D",
    speed_kmh: float = 40.0,
    duration: float = 20.0,
    dt: float = 0.001,
    seed: int = 1,
    wheelbase: float = DEFAULT_WHEELBASE,
    mode: str = "delayed",
    n1: float = DEFAULT_N1,
    track_width: float = DEFAULT_TRACK_WIDTH,
) -> "RoadProfile":
    """Random ISO 8608 road for the four wheels from the model of eq. (10).

    Every track alone has the law of `road_model_track`.  Random streams:
    ``numpy.random.SeedSequence(seed).spawn(4)`` gives four independent child seeds, one
    ``numpy.random.default_rng`` each.  "independent" uses them for FL, FR, RL, RR;
    "delayed" only the first two, so FL and FR are the same in both modes; "coherent" the
    first three, for its common, left and right parts (`coherent_tracks`).

    Modes
    -----
    "delayed" (the default: the paper's Sec. II.B, see the module docstring)
        The left and right tracks are independent realisations of `road_model_track`.  The
        rear wheels run on the front tracks, delayed by wheelbase / v:
        RL(t) = FL(t - delay), RR(t) = FR(t - delay), by linear interpolation for delays
        that are not a whole number of steps.  Every track starts at 0 at the point where
        the front wheels are at t = 0 (so all four wheels start at rest without a kick);
        behind that point the road is level, so the rear wheels see 0 for t < delay.
    "independent"
        Four independent tracks (no wheelbase filtering).
    "coherent"
        The left and right tracks of an isotropic road surface (Dodds & Robson 1973),
        `track_width` apart: each has the PSD of eq. (10), their coherence is
        `cosim.car.road_spectra.isotropic_coherence` (near 1 at long wavelengths, 0.35 at 0.1 cycle/m, 0 at short
        wavelengths), generated by spectral synthesis (`coherent_tracks`); the rear wheels
        on the front tracks delayed, as "delayed".

    Parameters
    ----------
    road_class : str
        ISO 8608 class 'A'..'H' (lower case accepted).
    speed_kmh : float  [km/h]
        Constant forward speed, > 0.
    duration : float  [s]
        Length covered, > 0; the grid is t_k = k * dt up to the first t_k >= duration
        (so `RoadProfile.time[-1]` >= duration, by less than dt when dt does not divide it).
    dt : float  [s]
        Sample interval, > 0.
    seed : int
        Seed >= 0; same seed, same road.
    wheelbase : float  [m]
        Distance front to rear axle (default l_f + l_r = 2.748 m), > 0; used by "delayed"
        and "coherent".
    mode : str
        "delayed", "independent" or "coherent" (`ROAD_MODES`).
    n1 : float  [cycle/m]
        Lower spatial cut-off of eq. (10), > 0.
    track_width : float  [m]
        Distance between the left and right wheel paths (default the front track width
        b_f = 1.615 m, `DEFAULT_TRACK_WIDTH`), > 0; used by "coherent".

    Returns
    -------
    RoadProfile
    """
    road_class = check_road_class(road_class)
    speed_kmh = positive("speed_kmh", speed_kmh, "km/h")
    duration = positive("duration", duration, "s")
    dt = positive("dt", dt, "s")
    seed = _seed(seed)
    wheelbase = positive("wheelbase", wheelbase, "m")
    n1 = positive("n1", n1, "cycle/m")
    track_width = positive("track_width", track_width, "m")
    if mode not in ROAD_MODES:
        raise UsageError(
            f"mode must be one of {', '.join(repr(m) for m in ROAD_MODES)} but was {mode!r}")

    v = speed_kmh / KMH_PER_MPS  # [m/s]
    n_float = duration / dt  # the size, decided before anything is allocated
    check_road_room(n_float + 1,
                f"the road of {n_float:,.0f} samples ({duration!r} s at a step of {dt!r} s)",
                "a longer step or a shorter duration (--step, --duration)")
    n_steps = max(1, int(math.ceil(n_float - 1e-9)))
    time = np.arange(n_steps + 1, dtype=float) * dt
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]

    tracks = np.empty((n_steps + 1, 4))
    if mode == "coherent":
        tracks[:, :2] = coherent_tracks(n_steps, dt, v, road_class, n1, track_width,
                                        streams[:3])
    else:
        for j in range(2 if mode == "delayed" else 4):
            tracks[:, j] = road_model_track(n_steps, dt, v, road_class, n1, streams[j])
    if mode in ("delayed", "coherent"):
        delay = wheelbase / v  # [s]
        tracks[:, 2] = delayed_track(time, tracks[:, 0], delay)  # RL(t) = FL(t - delay)
        tracks[:, 3] = delayed_track(time, tracks[:, 1], delay)  # RR(t) = FR(t - delay)
        left_right = "" if mode == "delayed" else (
            f", left and right coherent as an isotropic surface (Dodds & Robson 1973), "
            f"track width {track_width!r} m")
        source = (
            f"eq. (10) filtered white noise, ISO 8608 class {road_class}, n1 = {n1!r} cycle/m"
            f"{left_right}, rear = front delayed by wheelbase {wheelbase!r} m / speed"
        )
    else:
        source = (
            f"eq. (10) filtered white noise, ISO 8608 class {road_class}, n1 = {n1!r} cycle/m, "
            "four independent tracks"
        )
    return RoadProfile(
        time=time, tracks=tracks, road_class=road_class, speed=v, seed=seed, mode=mode,
        source=source,
    )


# --------------------------------------------------------------------------------------
# the road of a run
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RoadSpec:
    """The random road of a run (`generate_road`'s class, speed, seed and mode), and the one
    place of the rule that the road is one step longer than the run.

    A run of ``duration`` s at a communication step of ``step`` s reads the road at its
    communication points 0 .. duration; its road covers ``[0, duration + step]``
    (`length`), so that the last communication point is covered exactly. `for_run` makes
    that road; a measured road is read up to `length` (``read_road_csv(until=...)``).

    Attributes
    ----------
    road_class : str
        ISO 8608 class 'A'..'H'.
    speed_kmh : float  [km/h]
        Constant forward speed.
    seed : int
        Seed >= 0 of the random streams.
    mode : str
        "delayed", "independent" or "coherent" (`ROAD_MODES`).

    The values are checked by `generate_road`, when the road is made.
    """

    road_class: str = "D"
    speed_kmh: float = 40.0
    seed: int = 1
    mode: str = "delayed"

    @staticmethod
    def length(duration: float, step: float) -> float:
        """The time [s] the road of a run of ``duration`` s at a communication step of
        ``step`` s covers: one step more than the run."""
        return duration + step

    def for_run(self, duration: float, step: float, dt: Optional[float] = None) -> "RoadProfile":
        """The road of a run of ``duration`` s at a communication step of ``step`` s
        (`length`), sampled every ``dt`` s (default ``step``)."""
        return generate_road(self.road_class, self.speed_kmh,
                             duration=self.length(duration, step),
                             dt=step if dt is None else dt, seed=self.seed, mode=self.mode)


# --------------------------------------------------------------------------------------
# the profile
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RoadProfile:
    """Road displacement of the four wheels as a function of time.

    Attributes
    ----------
    time : numpy.ndarray  [s]
        1-D, at least 2 samples, finite, strictly increasing, time[0] = 0.
    tracks : numpy.ndarray  [m]
        Shape (len(time), 4), finite; columns FL, FR, RL, RR; positive up.
    road_class : str or None
        ISO 8608 class 'A'..'H' of a generated road, None if unknown.
    speed : float or None  [m/s]
        Vehicle speed the time axis belongs to, None if unknown.
    seed : int or None
        Seed of a generated road, None otherwise.
    mode : str
        "delayed" (rear = front delayed), "independent" (four random tracks), "coherent"
        (left and right coherent, rear = front delayed) or "measured" (four measured
        tracks).
    source : str
        One-line description of where the data come from.

    The arrays are read-only copies.  Equality is identity (``eq=False``): compare the
    arrays with numpy.
    """

    time: np.ndarray
    tracks: np.ndarray
    road_class: Optional[str] = None
    speed: Optional[float] = None
    seed: Optional[int] = None
    mode: str = "measured"
    source: str = ""

    def __post_init__(self):
        time = np.array(self.time, dtype=float, copy=True)
        tracks = np.array(self.tracks, dtype=float, copy=True)
        if time.ndim != 1:
            raise UsageError(f"RoadProfile.time must be 1-D but has shape {time.shape}")
        if time.size < 2:
            raise UsageError(f"RoadProfile.time must have at least 2 samples but has {time.size}")
        if not np.all(np.isfinite(time)):
            k = int(np.flatnonzero(~np.isfinite(time))[0])
            raise UsageError(f"RoadProfile.time must be finite but time[{k}] = {float(time[k])!r}")
        if time[0] != 0.0:
            raise UsageError(f"RoadProfile.time must start at 0 s but starts at {float(time[0])!r} s")
        steps = np.diff(time)
        if np.any(steps <= 0.0):
            k = int(np.flatnonzero(steps <= 0.0)[0]) + 1
            raise UsageError(
                "RoadProfile.time must be strictly increasing but "
                f"time[{k}] = {float(time[k])!r} s <= time[{k - 1}] = {float(time[k - 1])!r} s"
            )
        if tracks.shape != (time.size, 4):
            raise UsageError(
                f"RoadProfile.tracks must have shape ({time.size}, 4) (len(time) x FL, FR, RL, RR) "
                f"but has shape {tracks.shape}"
            )
        if not np.all(np.isfinite(tracks)):
            k, j = (int(i) for i in np.argwhere(~np.isfinite(tracks))[0])
            raise UsageError(
                f"RoadProfile.tracks must be finite but tracks[{k}, {j}] ({CORNERS[j]} at "
                f"t = {float(time[k])!r} s) = {float(tracks[k, j])!r}"
            )
        time.flags.writeable = False
        tracks.flags.writeable = False
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "tracks", tracks)
        if self.road_class is not None:
            object.__setattr__(self, "road_class", check_road_class(self.road_class))
        if self.speed is not None:
            object.__setattr__(self, "speed", positive("RoadProfile.speed", self.speed, "m/s"))
        if self.seed is not None:
            object.__setattr__(self, "seed", _seed(self.seed))
        if self.mode not in _MODES:
            raise UsageError(f"RoadProfile.mode must be one of {_MODES} but was {self.mode!r}")
        if not isinstance(self.source, str) or "\n" in self.source or "\r" in self.source:
            raise UsageError(f"RoadProfile.source must be a one-line string but was {self.source!r}")

    @property
    def duration(self) -> float:
        """Covered time span time[-1] - time[0] [s]."""
        return float(self.time[-1] - self.time[0])

    def sample(self, t) -> np.ndarray:
        """Road displacements at time(s) `t` by linear interpolation.

        Parameters
        ----------
        t : float or array_like  [s]
            Times inside [time[0], time[-1]].

        Returns
        -------
        numpy.ndarray  [m]
            Shape (4,) for a scalar `t`, ``np.shape(t) + (4,)`` otherwise; FL, FR, RL, RR.

        Raises
        ------
        ValueError
            If a time is not finite or lies outside the covered range.
        """
        t_arr = np.asarray(t, dtype=float)
        t0, t1 = float(self.time[0]), float(self.time[-1])
        bad = ~(np.isfinite(t_arr) & (t_arr >= t0) & (t_arr <= t1))
        if np.any(bad):
            first = float(t_arr[bad].ravel()[0]) if t_arr.ndim else float(t_arr)
            count = int(np.count_nonzero(bad))
            more = f" ({count} times out of range)" if count > 1 else ""
            raise UsageError(
                f"time {first!r} s is outside the road profile's range [{t0!r}, {t1!r}] s{more}"
            )
        flat = t_arr.ravel()
        i = np.clip(np.searchsorted(self.time, flat, side="right") - 1, 0, self.time.size - 2)
        w = ((flat - self.time[i]) / (self.time[i + 1] - self.time[i]))[:, None]
        out = self.tracks[i] * (1.0 - w) + self.tracks[i + 1] * w
        return out.reshape(t_arr.shape + (4,))

    def metadata(self) -> dict:
        """Where the profile comes from: ``road_class``, ``speed [m/s]``, ``seed``, ``mode``,
        ``source`` (what `to_csv` writes beside the table and `read_road_csv` reads back)."""
        return {"road_class": self.road_class, "speed [m/s]": self.speed, "seed": self.seed,
                "mode": self.mode, "source": self.source}

    def to_csv(self, path: PathLike, comments: bool = False) -> Path:
        """Write the profile to CSV and return the path.

        Format: the FMI cross-check CSV that fmpy reads (``fmpy simulate ... --input-file``,
        ``fmpy.util.read_csv``): the header ``time,road_FL,road_FR,road_RL,road_RR`` on the
        first line and one row per sample, values written with ``repr`` (round-trip exact).
        The provenance (`metadata`) goes into the side file ``<path>.json`` (`sidecar_path`),
        since a cross-check CSV has no place for comments.  `read_road_csv` reads both back.

        Parameters
        ----------
        path : str or os.PathLike
            Output file (overwritten; its side file too).
        comments : bool
            Instead of the side file, ``# key: value`` comment lines above the header (the
            older format, and the ``road.csv`` inside RoadPlayback.fmu, whose readers read
            them; fmpy does not read such a file).

        Returns
        -------
        pathlib.Path
        """
        path = Path(path)
        meta = self.metadata()
        lines = [",".join(("time",) + TRACK_COLUMNS)]
        if comments:
            lines[:0] = ["# cosim.car.road RoadProfile", f"# road_class: {self.road_class}",
                         f"# speed [m/s]: {self.speed!r}", f"# seed: {self.seed}",
                         f"# mode: {self.mode}", f"# source: {self.source}"]
        data = np.column_stack((self.time, self.tracks)).tolist()
        lines.extend(",".join(map(repr, row)) for row in data)
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        side = sidecar_path(path)
        if comments:
            side.unlink(missing_ok=True)
        else:
            side.write_text(json.dumps({"written_by": "cosim.car.road RoadProfile", **meta},
                                       indent=2) + "\n", encoding="utf-8")
        return path


def sidecar_path(path: PathLike) -> Path:
    """The side file of a road CSV written by `RoadProfile.to_csv`: ``<path>.json``."""
    path = Path(path)
    return path.with_name(path.name + ".json")
