"""The law of the random road (paper Sec. II.B): the ISO 8608 road classes and the spectra
of the eq. (10) model -- its displacement PSD and variance -- and the coherence of the left
and right tracks of an isotropic road surface (Dodds & Robson 1973).

One reason to change: the statistics a road should have. The tracks that realise them are
made in `cosim.car.road`.

numpy, and scipy.special for the Bessel function of the coherence model.
"""
from __future__ import annotations

import math
from types import MappingProxyType
from typing import Mapping, Union

import numpy as np

from cosim.engine.params import positive
from cosim.errors import UsageError

__all__ = [
    "ISO8608_N0",
    "ISO8608_G0",
    "DEFAULT_N1",
    "DEFAULT_TRACK_WIDTH",
    "check_road_class",
    "iso8608_psd",
    "iso8608_temporal_psd",
    "road_model_psd",
    "road_model_variance",
    "isotropic_cross_ratio",
    "isotropic_coherence",
]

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
#: Default distance B between the left and right wheel paths of the "coherent" road [m]:
#: the front track width b_f = 1.615 m of the paper's vehicle
#: (``vehicle_fmu.physics.VehicleParams.track_front``; the rear track b_r is 1.61 m).
#: Decision: the front width, because the rear wheels run on the front tracks, delayed
#: (a rear track 5 mm narrower is not modelled: the wheel paths are those of the front).
DEFAULT_TRACK_WIDTH = 1.615


def check_road_class(road_class) -> str:
    """Return the upper-case ISO 8608 class letter or raise a ValueError."""
    if isinstance(road_class, str) and road_class.upper() in ISO8608_G0:
        return road_class.upper()
    raise UsageError(
        "road_class must be one of the ISO 8608 classes 'A'..'H' "
        f"({', '.join(ISO8608_G0)}) but was {road_class!r}"
    )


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
    g0 = ISO8608_G0[check_road_class(road_class)]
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
    v = positive("speed", speed, "m/s")
    f_arr = _frequencies("f", f, "Hz")
    return _as_output(iso8608_psd(f_arr / v, road_class) / v, f)


def road_model_psd(f, road_class: str = "D", speed: float = 40.0 / 3.6, n1: float = DEFAULT_N1):
    """Temporal one-sided PSD of the filtered-white-noise road of eq. (10).

    G(f) = n0**2 * G0 * v / (f**2 + (n1 * v)**2), which tends to the ISO 8608 spectrum
    `iso8608_temporal_psd` for f >> n1 * v (derivation in `cosim.car.road.road_model_track`).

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
    g0 = ISO8608_G0[check_road_class(road_class)]
    v = positive("speed", speed, "m/s")
    n1 = positive("n1", n1, "cycle/m")
    f_arr = np.asarray(f, dtype=float)
    if not np.all(np.isfinite(f_arr)) or np.any(f_arr < 0.0):
        raise UsageError("f must be finite and >= 0 Hz")
    return _as_output(ISO8608_N0**2 * g0 * v / (f_arr**2 + (n1 * v) ** 2), f)


def road_model_variance(road_class: str = "D", n1: float = DEFAULT_N1) -> float:
    """Stationary variance of the road of eq. (10).

    sigma**2 = integral_0^inf G(f) df = pi * n0**2 * G0 / (2 * n1), independent of the
    speed (derivation in `cosim.car.road.road_model_track`).  Class D, n1 = 0.01 cycle/m:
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
    g0 = ISO8608_G0[check_road_class(road_class)]
    n1 = positive("n1", n1, "cycle/m")
    return math.pi * ISO8608_N0**2 * g0 / (2.0 * n1)


def isotropic_cross_ratio(n, track_width: float = DEFAULT_TRACK_WIDTH, n1: float = DEFAULT_N1):
    """Cross-spectrum of two parallel tracks of an isotropic road over the one-track PSD.

    Model: the isotropic road surface (Dodds & Robson 1973, "The description of road
    surface roughness", J. Sound Vib. 31(2), 175-183; Kamash & Robson 1978, "The
    application of isotropy in road surface modelling", J. Sound Vib. 57(1), 89-100): the
    surface's statistics do not depend on direction, so its two-sided 2-D displacement
    spectrum S2 depends only on the wavenumber magnitude kappa [cycle/m].  The tracks are
    lines of the surface B apart; the one-track spectrum and the cross-spectrum of the two
    tracks at wavenumber n along them are::

        S1(n)  = integral S2(sqrt(n**2 + m**2)) dm                     (m over the real line)
        S12(n) = integral S2(sqrt(n**2 + m**2)) exp(j 2 pi m B) dm     (real: S2 is even in m)

    For the one-track PSD of eq. (10), G(n) = n0**2 G0 / (n**2 + n1**2) (`road_model_psd`
    at f = n v, divided by v), S2 = D (kappa**2 + n1**2)**(-3/2) gives it:
    with nt = sqrt(n**2 + n1**2), integral (nt**2 + m**2)**(-3/2) dm = 2 / nt**2, so
    S1 = 2 D / nt**2 (D = n0**2 G0 / 4 for the one-sided G = 2 S1).  The cross-spectrum,
    with integral_0^inf cos(a m) (m**2 + nt**2)**(-3/2) dm = (a / nt) K1(a nt)
    (Basset's integral, DLMF 10.32.11, nu = 1), is S12 = 2 D a K1(a nt) / nt, and::

        gamma(n) = S12(n) / S1(n) = a nt K1(a nt),   a = 2 pi B,   nt = sqrt(n**2 + n1**2)

    K1 the modified Bessel function of the second kind, order 1.  gamma is real, in (0, 1),
    falls from 1 at long wavelengths (x K1(x) -> 1 as x -> 0) to 0 at short ones
    (~ sqrt(pi x / 2) exp(-x)); the left and right PSDs are equal, so the coherence is
    gamma**2 (`isotropic_coherence`).  B = 1.615 m, n1 = 0.01 cycle/m: gamma = 0.985 at
    n = 0, 0.594 at 0.1 cycle/m, 0.273 at 0.2, 0.019 at 0.5.  tests/unit/test_road.py
    checks gamma against the 2-D integrals done numerically.

    Parameters
    ----------
    n : float or array_like  [cycle/m]
        Spatial frequencies along the tracks, each finite and >= 0.
    track_width : float  [m]
        Distance B between the two wheel paths, > 0.
    n1 : float  [cycle/m]
        Lower spatial cut-off of eq. (10), > 0.

    Returns
    -------
    float or numpy.ndarray
        gamma(n), same shape as `n`.
    """
    from scipy.special import k1

    b = positive("track_width", track_width, "m")
    n1 = positive("n1", n1, "cycle/m")
    n_arr = np.asarray(n, dtype=float)
    if not np.all(np.isfinite(n_arr)) or np.any(n_arr < 0.0):
        raise UsageError("n must be finite and >= 0 cycle/m")
    x = 2.0 * math.pi * b * np.hypot(n_arr, n1)  # a nt > 0
    return _as_output(x * k1(x), n)


def isotropic_coherence(n, track_width: float = DEFAULT_TRACK_WIDTH, n1: float = DEFAULT_N1):
    """Coherence |S12|**2 / (S11 S22) = gamma(n)**2 of the left and right tracks of an
    isotropic road (`isotropic_cross_ratio`, same parameters); what
    ``scipy.signal.coherence`` estimates from the two tracks of a "coherent" road."""
    return _as_output(np.asarray(isotropic_cross_ratio(n, track_width, n1)) ** 2, n)
