"""The evaluation metrics of the paper (Sec. V), computed while a run goes.

Each metric is the RMS or the peak (largest absolute value) of one recorded signal over
the whole run, sampled at every communication point. Names are those of
``mr-cosim compare --json``:

=================  =============================================  ========
name               signal                                         unit
=================  =============================================  ========
body_acc_rms/peak  ``vehicle.a_g``, heave acceleration at the CG  m/s^2
pitch_acc_rms/peak ``vehicle.alpha_theta``                        rad/s^2
roll_acc_rms/peak  ``vehicle.alpha_phi``                          rad/s^2
susp_travel_peak   ``vehicle.defl_FR``, right front suspension    m
tyre_load_rms      ``vehicle.tyre_load_dyn_FR``, right front      N
=================  =============================================  ========

Suspension travel and tyre load are the right front wheel's, as in the paper's Sec. V.B;
``susp_travel_peak_<corner>`` and ``tyre_load_rms_<corner>`` give every corner.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.car.constants import CORNERS


@dataclass(frozen=True)
class Metric:
    name: str
    signal: str  # "component.variable"
    kind: str  # "rms" or "peak"
    unit: str


HEADLINE = (
    Metric("body_acc_rms", "vehicle.a_g", "rms", "m/s^2"),
    Metric("pitch_acc_rms", "vehicle.alpha_theta", "rms", "rad/s^2"),
    Metric("roll_acc_rms", "vehicle.alpha_phi", "rms", "rad/s^2"),
    Metric("body_acc_peak", "vehicle.a_g", "peak", "m/s^2"),
    Metric("pitch_acc_peak", "vehicle.alpha_theta", "peak", "rad/s^2"),
    Metric("roll_acc_peak", "vehicle.alpha_phi", "peak", "rad/s^2"),
    Metric("susp_travel_peak", "vehicle.defl_FR", "peak", "m"),
    Metric("tyre_load_rms", "vehicle.tyre_load_dyn_FR", "rms", "N"),
)
PER_CORNER = tuple(
    Metric(f"susp_travel_peak_{c}", f"vehicle.defl_{c}", "peak", "m") for c in CORNERS
) + tuple(
    Metric(f"tyre_load_rms_{c}", f"vehicle.tyre_load_dyn_{c}", "rms", "N") for c in CORNERS
)
METRICS = HEADLINE + PER_CORNER
METRIC_NAMES = tuple(m.name for m in HEADLINE)


def signals_needed(metrics=METRICS) -> list:
    """The signals the metrics read, each once, in a stable order."""
    out = []
    for m in metrics:
        if m.signal not in out:
            out.append(m.signal)
    return out


class MetricsAccumulator:
    """Running sums for RMS and running maxima for peaks: memory does not grow with the run."""

    def __init__(self, signals, metrics=METRICS):
        self.metrics = tuple(metrics)
        self._column = {s: i for i, s in enumerate(signals)}
        self._sumsq = np.zeros(len(signals))
        self._peak = np.zeros(len(signals))
        self.count = 0

    def add_rows(self, rows: np.ndarray) -> None:
        """Samples of every signal (columns in the order given at construction), one row
        per sample, oldest first. The sums of squares are added in sample order
        (``np.cumsum`` from the running sum on), so a run's metrics do not depend on how
        its samples were split into blocks."""
        if not len(rows):
            return
        squares = np.empty((len(rows) + 1, rows.shape[1]))
        squares[0] = self._sumsq
        np.multiply(rows, rows, out=squares[1:])
        self._sumsq = np.cumsum(squares, axis=0)[-1]
        np.maximum(self._peak, np.abs(rows).max(axis=0), out=self._peak)
        self.count += len(rows)

    def result(self) -> dict:
        out = {}
        for m in self.metrics:
            i = self._column[m.signal]
            if m.kind == "rms":
                out[m.name] = math.sqrt(self._sumsq[i] / self.count) if self.count else math.nan
            else:
                out[m.name] = float(self._peak[i]) if self.count else math.nan
        return out


class MetricsObserver:
    """The metrics while a run goes, in constant memory: an observer for
    :meth:`cosim.engine.execution.Execution.run` (it reads ``signals``, is told their columns by
    ``bind``, and gives ``metrics()`` and their ``units()``)."""

    def __init__(self, metrics=METRICS):
        self._metrics = tuple(metrics)
        self.signals = tuple(signals_needed(self._metrics))
        self.accumulator = MetricsAccumulator(self.signals, self._metrics)
        self.columns = None

    def bind(self, columns) -> None:
        self.columns = np.asarray(columns, dtype=int)

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None:
        self.accumulator.add_rows(rows[:, self.columns])

    def metrics(self) -> dict:
        return self.accumulator.result()

    def units(self) -> dict:
        return {m.name: m.unit for m in self._metrics}

    def close(self) -> None:
        pass


def metrics_from_series(series: dict, metrics=METRICS) -> dict:
    """The same metrics from whole time series ``{signal: array}`` (for tests and reports)."""
    out = {}
    for m in metrics:
        x = np.asarray(series[m.signal], dtype=float)
        out[m.name] = float(np.sqrt(np.mean(x ** 2))) if m.kind == "rms" else float(np.max(np.abs(x)))
    return out


#: The body modes' band of ``mr-cosim compare`` [Hz]: RMS below it, from the Welch PSD.
BAND_HZ = 3.0


def welch_psd(x, step: float):
    """``(f, psd)``: the one-sided Welch PSD of a series sampled every ``step`` [s] (segments
    of 8192 samples, or the whole series if shorter; scipy's defaults otherwise)."""
    from scipy.signal import welch
    x = np.asarray(x, dtype=float)
    return welch(x, fs=1.0 / step, nperseg=min(len(x), 8192))


def band_rms_from_psd(f, psd, band_hz: float = BAND_HZ) -> float:
    """RMS of the part of a signal below ``band_hz`` (inclusive): the square root of its PSD
    summed over those bins times the bin width."""
    f, psd = np.asarray(f), np.asarray(psd)
    keep = f <= band_hz
    return float(np.sqrt(np.sum(psd[keep]) * (f[1] - f[0])))


def band_rms(x, step: float, band_hz: float = BAND_HZ) -> float:
    """RMS of a series below ``band_hz`` [Hz], as ``mr-cosim compare`` computes its 0-3 Hz
    figures (`welch_psd`, `band_rms_from_psd`)."""
    f, psd = welch_psd(x, step)
    return band_rms_from_psd(f, psd, band_hz)


def band_metric_name(metric: str, band_hz: float = BAND_HZ) -> str:
    """``body_acc_rms`` -> ``body_acc_rms_0_3hz`` (``_0_2p5hz`` for 2.5 Hz)."""
    return f"{metric}_0_{f'{band_hz:g}'.replace('.', 'p')}hz"


#: The RMS metrics whose band-limited value a run can give (`band_metrics`): the body's
#: heave, pitch and roll accelerations.
BAND_METRICS = tuple(m for m in HEADLINE if m.kind == "rms" and m.signal in (
    "vehicle.a_g", "vehicle.alpha_theta", "vehicle.alpha_phi"))


def band_metrics(series: dict, step: float, band_hz: float = BAND_HZ) -> dict:
    """``{band_metric_name(m): band_rms(series[m.signal])}`` for the body's RMS metrics."""
    return {band_metric_name(m.name, band_hz): band_rms(series[m.signal], step, band_hz)
            for m in BAND_METRICS}
