"""Road excitation for the full-vehicle co-simulation (paper Sec. II.B).

The road is an *input signal*: four vertical displacements [m], positive up, one per
corner in the order FL, FR, RL, RR (left front, right front, left rear, right rear; the
paper's i = 1, 2, 3, 4).  Two sources are supported:

* a random road of an ISO 8608 class, generated from the filtered-white-noise model of
  the paper's eq. (10) in its dimensionally corrected form (see `road_model_track`)::

      q'(t) = -2*pi*n1*v*q(t) + 2*pi*n0*sqrt(G0*v)*w(t)                        (10)

  discretised exactly (it is an Ornstein-Uhlenbeck process), see `road_model_track`;
* a measured profile read from a CSV file: `cosim.road_csv.read_road_csv`.

Both give a `RoadProfile`, which interpolates linearly in time (`RoadProfile.sample`) and
writes itself to CSV (`RoadProfile.to_csv`).

Only numpy is needed.
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Mapping, Optional, Union

import numpy as np

from cosim.car import CORNERS, TRACK_COLUMNS
from cosim.errors import UsageError

__all__ = [
    "CORNERS",
    "TRACK_COLUMNS",
    "ISO8608_N0",
    "ISO8608_G0",
    "DEFAULT_N1",
    "DEFAULT_WHEELBASE",
    "iso8608_psd",
    "iso8608_temporal_psd",
    "road_model_psd",
    "road_model_variance",
    "road_model_track",
    "RoadProfile",
    "generate_road",
]

# Corner order of every 4-vector and of the columns of `RoadProfile.tracks`, and the CSV
# column names of the four tracks: cosim.car.CORNERS and cosim.car.TRACK_COLUMNS.
#: CSV column names of a two-track (left/right) measured profile.
SIDE_COLUMNS = ("road_left", "road_right")

#: Reference spatial frequency n0 of ISO 8608 [cycle/m].
ISO8608_N0 = 0.1

#: Geometric-mean displacement PSD Gd(n0) of the ISO 8608 road classes at n0 = 0.1 cycle/m
#: [m^3] (ISO 8608:2016, table of road classes A..H: Gd(n0) = 16e-6 * 4**k m^3, k = 0..7).
ISO8608_G0: Mapping[str, float] = MappingProxyType(
    {
        "A": 16e-6,
        "B": 64e-6,
        "C": 256e-6,
        "D": 1024e-6,
        "E": 4096e-6,
        "F": 16384e-6,
        "G": 65536e-6,
        "H": 262144e-6,
    }
)

#: Default lower spatial cut-off n1 of eq. (10) [cycle/m]. Decision: the paper's eq. (10)
#: as printed is dimensionally incomplete; read as the usual filtered-white-noise form
#: (`road_model_track`) with n1 = 0.01 cycle/m it gives passive accelerations of the
#: paper's magnitude (read as a 0.01 Hz temporal cut-off instead it would not).
DEFAULT_N1 = 0.01
#: Default wheelbase l_f + l_r of the paper's vehicle [m] (1.2496 m + 1.4984 m).
DEFAULT_WHEELBASE = 2.748

_MODES = ("delayed", "independent", "measured")
_KMH_PER_MPS = 3.6  # 1 m/s = 3.6 km/h

PathLike = Union[str, os.PathLike]


# --------------------------------------------------------------------------------------
# argument checks
# --------------------------------------------------------------------------------------
def _real(name: str, value, unit: str) -> float:
    """Return `value` as a finite float or raise a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise UsageError(f"{name} must be a real number [{unit}] but was {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise UsageError(f"{name} must be a finite number [{unit}] but was {value!r}")
    return value


def _positive(name: str, value, unit: str) -> float:
    """Return `value` as a finite float > 0 or raise a ValueError naming it."""
    value = _real(name, value, unit)
    if not value > 0.0:
        raise UsageError(f"{name} must be > 0 {unit} but was {value!r}")
    return value


def _road_class(road_class) -> str:
    """Return the upper-case ISO 8608 class letter or raise a ValueError."""
    if isinstance(road_class, str) and road_class.upper() in ISO8608_G0:
        return road_class.upper()
    raise UsageError(
        "road_class must be one of the ISO 8608 classes 'A'..'H' "
        f"({', '.join(ISO8608_G0)}) but was {road_class!r}"
    )


def _seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise UsageError(f"seed must be an integer >= 0 but was {seed!r}")
    return int(seed)


def _frequencies(name: str, values, unit: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        bad = float(arr[~(np.isfinite(arr) & (arr > 0.0))].ravel()[0])
        raise UsageError(f"{name} must be finite and > 0 {unit} but contained {bad!r}")
    return arr


def _as_output(arr: np.ndarray, like) -> Union[float, np.ndarray]:
    return float(arr) if np.ndim(like) == 0 else arr


# --------------------------------------------------------------------------------------
# spectra
# --------------------------------------------------------------------------------------
def iso8608_psd(n, road_class: str = "D"):
    """Spatial one-sided displacement PSD of an ISO 8608 road class.

    Gd(n) = Gd(n0) * (n / n0)**-2, n0 = 0.1 cycle/m (ISO 8608:2016, waviness w = 2).

    Parameters
    ----------
    n : float or array_like  [cycle/m]
        Spatial frequencies, each finite and > 0.
    road_class : str
        ISO 8608 class 'A'..'H'.

    Returns
    -------
    float or numpy.ndarray  [m^3]
        Gd(n), same shape as `n`.
    """
    g0 = ISO8608_G0[_road_class(road_class)]
    n_arr = _frequencies("n", n, "cycle/m")
    return _as_output(g0 * (n_arr / ISO8608_N0) ** -2, n)


def iso8608_temporal_psd(f, road_class: str = "D", speed: float = 40.0 / 3.6):
    """Temporal one-sided displacement PSD of an ISO 8608 road driven at `speed`.

    G(f) = Gd(f / v) / v = Gd(n0) * n0**2 * v / f**2 (ISO 8608:2016, n = f / v).

    Parameters
    ----------
    f : float or array_like  [Hz]
        Temporal frequencies, each finite and > 0.
    road_class : str
        ISO 8608 class 'A'..'H'.
    speed : float  [m/s]
        Vehicle speed v, > 0.

    Returns
    -------
    float or numpy.ndarray  [m^2/Hz]
        G(f), same shape as `f`.
    """
    v = _positive("speed", speed, "m/s")
    f_arr = _frequencies("f", f, "Hz")
    return _as_output(iso8608_psd(f_arr / v, road_class) / v, f)


def road_model_psd(f, road_class: str = "D", speed: float = 40.0 / 3.6, n1: float = DEFAULT_N1):
    """Temporal one-sided PSD of the filtered-white-noise road of eq. (10).

    G(f) = n0**2 * G0 * v / (f**2 + (n1 * v)**2), which tends to the ISO 8608 spectrum
    `iso8608_temporal_psd` for f >> n1 * v (derivation in `road_model_track`).

    Parameters
    ----------
    f : float or array_like  [Hz]
        Temporal frequencies, each finite and >= 0.
    road_class : str
        ISO 8608 class 'A'..'H' (gives G0 = Gd(n0)).
    speed : float  [m/s]
        Vehicle speed v, > 0.
    n1 : float  [cycle/m]
        Lower spatial cut-off, > 0.

    Returns
    -------
    float or numpy.ndarray  [m^2/Hz]
        G(f), same shape as `f`.
    """
    g0 = ISO8608_G0[_road_class(road_class)]
    v = _positive("speed", speed, "m/s")
    n1 = _positive("n1", n1, "cycle/m")
    f_arr = np.asarray(f, dtype=float)
    if not np.all(np.isfinite(f_arr)) or np.any(f_arr < 0.0):
        raise UsageError("f must be finite and >= 0 Hz")
    return _as_output(ISO8608_N0**2 * g0 * v / (f_arr**2 + (n1 * v) ** 2), f)


def road_model_variance(road_class: str = "D", n1: float = DEFAULT_N1) -> float:
    """Stationary variance of the road of eq. (10).

    sigma**2 = integral_0^inf G(f) df = pi * n0**2 * G0 / (2 * n1), independent of the
    speed (derivation in `road_model_track`).  Class D, n1 = 0.01 cycle/m:
    1.608e-3 m^2 (sigma = 40.1 mm).

    Parameters
    ----------
    road_class : str
        ISO 8608 class 'A'..'H'.
    n1 : float  [cycle/m]
        Lower spatial cut-off, > 0.

    Returns
    -------
    float  [m^2]
    """
    g0 = ISO8608_G0[_road_class(road_class)]
    n1 = _positive("n1", n1, "cycle/m")
    return math.pi * ISO8608_N0**2 * g0 / (2.0 * n1)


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
    dt = _positive("dt", dt, "s")
    v = _positive("speed", speed, "m/s")
    n1 = _positive("n1", n1, "cycle/m")
    var = road_model_variance(road_class, n1)  # sigma**2 = pi n0^2 G0 / (2 n1)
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


def _delayed(time: np.ndarray, track: np.ndarray, delay: float) -> np.ndarray:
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
) -> "RoadProfile":
    """Random ISO 8608 road for the four wheels from the model of eq. (10).

    The left and right tracks are independent realisations of `road_model_track`.  Random
    streams: ``numpy.random.SeedSequence(seed).spawn(4)`` gives four independent child
    seeds, one ``numpy.random.default_rng`` each, used for FL, FR, RL, RR; in "delayed" mode
    only the first two are used, so FL and FR are the same in both modes.

    Modes
    -----
    "delayed" (the paper's Sec. II.B)
        The rear wheels run on the front tracks, delayed by wheelbase / v:
        RL(t) = FL(t - delay), RR(t) = FR(t - delay), by linear interpolation for delays
        that are not a whole number of steps.  Every track starts at 0 at the point where
        the front wheels are at t = 0 (so all four wheels start at rest without a kick);
        behind that point the road is level, so the rear wheels see 0 for t < delay.
    "independent"
        Four independent tracks (no wheelbase filtering).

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
        Distance front to rear axle (default l_f + l_r = 2.748 m), > 0; used by "delayed".
    mode : str
        "delayed" or "independent".
    n1 : float  [cycle/m]
        Lower spatial cut-off of eq. (10), > 0.

    Returns
    -------
    RoadProfile
    """
    road_class = _road_class(road_class)
    speed_kmh = _positive("speed_kmh", speed_kmh, "km/h")
    duration = _positive("duration", duration, "s")
    dt = _positive("dt", dt, "s")
    seed = _seed(seed)
    wheelbase = _positive("wheelbase", wheelbase, "m")
    n1 = _positive("n1", n1, "cycle/m")
    if mode not in ("delayed", "independent"):
        raise UsageError(f"mode must be 'delayed' or 'independent' but was {mode!r}")

    v = speed_kmh / _KMH_PER_MPS  # [m/s]
    n_steps = max(1, int(math.ceil(duration / dt - 1e-9)))
    time = np.arange(n_steps + 1, dtype=float) * dt
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]

    n_tracks = 2 if mode == "delayed" else 4
    tracks = np.empty((n_steps + 1, 4))
    for j in range(n_tracks):
        tracks[:, j] = road_model_track(n_steps, dt, v, road_class, n1, streams[j])
    if mode == "delayed":
        delay = wheelbase / v  # [s]
        tracks[:, 2] = _delayed(time, tracks[:, 0], delay)  # RL(t) = FL(t - delay)
        tracks[:, 3] = _delayed(time, tracks[:, 1], delay)  # RR(t) = FR(t - delay)
        source = (
            f"eq. (10) filtered white noise, ISO 8608 class {road_class}, n1 = {n1!r} cycle/m, "
            f"rear = front delayed by wheelbase {wheelbase!r} m / speed"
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
        "delayed" (rear = front delayed), "independent" (four random tracks) or
        "measured" (four measured tracks).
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
            object.__setattr__(self, "road_class", _road_class(self.road_class))
        if self.speed is not None:
            object.__setattr__(self, "speed", _positive("RoadProfile.speed", self.speed, "m/s"))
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

    def to_csv(self, path: PathLike) -> Path:
        """Write the profile to CSV and return the path.

        Format: ``#`` comment lines with the metadata (``# key: value``), then the header
        ``time,road_FL,road_FR,road_RL,road_RR`` and one row per sample, values written with
        ``repr`` (round-trip exact).  `read_road_csv` reads it back.

        Parameters
        ----------
        path : str or os.PathLike
            Output file (overwritten).

        Returns
        -------
        pathlib.Path
        """
        path = Path(path)
        lines = [
            "# cosim.road RoadProfile",
            f"# road_class: {self.road_class}",
            f"# speed [m/s]: {self.speed!r}",
            f"# seed: {self.seed}",
            f"# mode: {self.mode}",
            f"# source: {self.source}",
            ",".join(("time",) + TRACK_COLUMNS),
        ]
        data = np.column_stack((self.time, self.tracks)).tolist()
        lines.extend(",".join(map(repr, row)) for row in data)
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        return path
