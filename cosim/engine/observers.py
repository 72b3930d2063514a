"""Observers watch a run; they never change it. Each has ``observe(k, times, rows)``: a
block of consecutive communication points from k on, their times and the system's value
vector at each (one row per point; the loop hands over a block of steps at a time).

- :class:`CsvRecorder` writes chosen signals every n-th communication point as the run
  goes (flushed in blocks), so a long run's memory stays flat and an interrupted run keeps
  what it had computed. The file is the CSV of the FMI cross-check rules (a quoted header
  line ``"time","vehicle.a_g",...``), readable by ``fmpy.util.read_csv`` and by pandas.
- :class:`MemoryRecorder` keeps the same rows in a preallocated array (Python API runs
  without an output folder).
- :class:`EnvelopeObserver` keeps each recorded signal's min/max over bins, for a figure.

A layer on the master adds its own observers (the car's metrics:
:class:`cosim.car.metrics.MetricsObserver`).
- :class:`ProgressObserver` drives a tqdm progress bar on an interactive terminal.

What an observer is, is the `Observer` Protocol (the loop's view: ``observe`` and
``close``) and `RunObserver` (one that `cosim.engine.execution.Execution.run` is given:
also the ``signals`` it reads and ``bind``), beside `cosim.engine.algorithm.Slave` and
`cosim.engine.inputs.InputSource`. Its one reason to change: what is watched and kept of a
run.
"""
from __future__ import annotations

import io
import os
import sys
from pathlib import Path
from typing import Protocol, Sequence

import numpy as np

__all__ = ["Observer", "RunObserver", "CsvRecorder", "MemoryRecorder", "ProgressObserver",
           "bar_size", "EnvelopeObserver", "read_result_csv", "write_result_csv"]


class Observer(Protocol):
    """What watches the loop: ``observe(k, times, rows)`` gets a block of consecutive
    communication points from k on, their times and the value vector at each (one row per
    point; it may read, never change them); ``close()`` ends the run (also when it
    failed)."""

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None: ...

    def close(self) -> None: ...


class RunObserver(Observer, Protocol):
    """An observer given to `cosim.engine.execution.Execution.run`: ``signals``, the names
    it reads (resolved like ``record``), and ``bind(columns)``, their indices into the value
    vector, called once before the run; optionally ``metrics()`` and ``units()`` (dicts
    merged into the result's ``metrics`` and ``units``)."""

    signals: Sequence[str]

    def bind(self, columns: Sequence[int]) -> None: ...



class CsvRecorder:
    """Rows of ``time`` and the signals at ``columns`` (indices into the value vector).

    The file only ever ends at a whole row: each block of rows is formatted in memory and
    written with unbuffered writes; if a write fails (a full disk, a file-size limit) the
    file is cut back to the last whole row and the ``OSError`` goes on to the run, which
    reports it. ``last_time`` is the time of the last row in the file.
    """

    def __init__(self, path: Path, names, columns, every: int = 1, block: int = 2000):
        self.path = Path(path)
        self.names = list(names)
        self.columns = np.asarray(columns, dtype=int)
        self.every = int(every)
        self._block = np.empty((block, len(self.columns) + 1))
        self._fill = 0
        self.rows = 0
        self.last_time = None
        self.failed = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "wb", buffering=0)
        self._good = 0  # bytes of whole rows in the file
        self._write((",".join('"' + n.replace('"', '""') + '"'  # RFC 4180 quoting
                             for n in ["time"] + self.names) + "\n").encode())

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        try:
            while len(view):
                n = self._fh.write(view)
                view = view[n:]
        except OSError:
            self.failed = True
            try:
                self._fh.truncate(self._good)
            except OSError:  # pragma: no cover - truncating to a shorter length does not fail
                pass
            raise
        self._good += len(data)

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None:
        first = (-k) % self.every  # the first row of the block on the recording grid
        times, rows = times[first::self.every], rows[first::self.every]
        while len(times):
            m = min(len(times), len(self._block) - self._fill)
            block = self._block[self._fill:self._fill + m]
            block[:, 0] = times[:m]
            block[:, 1:] = rows[:m, self.columns]
            self._fill += m
            times, rows = times[m:], rows[m:]
            if self._fill == len(self._block):
                self.flush()

    def flush(self) -> None:
        if self._fill and not self.failed:
            text = io.BytesIO()
            np.savetxt(text, self._block[:self._fill], delimiter=",", fmt="%.10g")
            self._write(text.getvalue())
            self.rows += self._fill
            self.last_time = float(self._block[self._fill - 1, 0])
            self._fill = 0

    def close(self) -> None:
        if not self._fh.closed:
            try:
                self.flush()
            finally:
                self._fh.close()


class MemoryRecorder:
    """The same rows as :class:`CsvRecorder`, in memory; ``data()`` gives ``{name: array}``."""

    def __init__(self, names, columns, every: int, n_rows: int):
        self.names = list(names)
        self.columns = np.asarray(columns, dtype=int)
        self.every = int(every)
        self._rows = np.empty((n_rows, len(self.columns) + 1))
        self.rows = 0
        self.last_time = None

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None:
        first = (-k) % self.every
        times, rows = times[first::self.every], rows[first::self.every]
        block = self._rows[self.rows:self.rows + len(times)]
        block[:, 0] = times
        block[:, 1:] = rows[:, self.columns]
        self.rows += len(times)
        if len(times):
            self.last_time = float(times[-1])

    def data(self) -> dict:
        rows = self._rows[:self.rows]
        out = {"time": rows[:, 0].copy()}
        for j, name in enumerate(self.names):
            out[name] = rows[:, j + 1].copy()
        return out

    def close(self) -> None:
        pass


def bar_size(stream) -> dict:
    """tqdm's ``ncols`` and ``nrows`` for a bar on ``stream``: {} (tqdm follows the terminal)
    unless the terminal reports no size (some CI consoles, a serial line, ``stty cols 0``),
    where tqdm would draw a bar of 0 columns and hide it below row 0, that is nothing:
    then 80 columns and 24 rows. The size is the stream's own (``shutil.get_terminal_size``
    asks stdout and puts its fallback in place of a 0, so a 0 never came through it)."""
    try:
        size = os.get_terminal_size(stream.fileno())
    except (AttributeError, ValueError, OSError):
        size = os.terminal_size((0, 0))
    out = {}
    if size.columns <= 0:
        out["ncols"] = 80
    if size.lines <= 0:
        out["nrows"] = 24
    return out


class ProgressObserver:
    """A progress bar over communication points; quiet when stderr is not a terminal."""

    def __init__(self, n_steps: int, description: str = "", enabled=None):
        if enabled is None:
            enabled = sys.stderr.isatty()
        self._bar = None
        if enabled:
            from tqdm import tqdm
            self._bar = tqdm(total=n_steps, desc=description, unit="step", leave=False,
                             mininterval=0.2, file=sys.stderr, **bar_size(sys.stderr))

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None:
        if self._bar is not None and k > 0:  # k = 0: the initial point, not a step
            self._bar.update(len(times))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def read_result_csv(path: Path) -> dict:
    """A recorder's CSV (or any FMI cross-check CSV) back as ``{name: array}``: the header
    read with the `csv` module, so a quoted name may hold commas (``"a,b"``)."""
    import csv
    path = Path(path)
    with path.open(encoding="utf-8-sig", newline="") as fh:
        header = [h.strip() for h in next(csv.reader(fh), [])]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, j] for j, name in enumerate(header)}


def write_result_csv(path: Path, data: dict) -> Path:
    """``{"time": t, name: values}`` (a run kept in memory) as the recorder writes it."""
    names = [n for n in data if n != "time"]
    rec = CsvRecorder(path, names, list(range(1, len(names) + 1)))
    try:
        rows = np.column_stack([np.asarray(data["time"], float)]
                               + [np.asarray(data[n], float) for n in names])
        rec.observe(0, rows[:, 0], rows)
    finally:
        rec.close()
    return Path(path)


class EnvelopeObserver:
    """The recorded signals thinned for display while the run goes: at most ``bins``
    points per signal, each the minimum and the maximum over its bin of consecutive
    communication points (so no peak is lost), in constant memory whatever the run's
    length. The figure of a run is drawn from it, not by reading the CSV back.
    ``data()`` gives ``{"time": bin start times, name: (minima, maxima)}``."""

    def __init__(self, names, columns, n_points: int, bins: int = 2000):
        self.names = list(names)
        self.columns = np.asarray(columns, dtype=int)
        self.stride = max(1, -(-int(n_points) // int(bins)))  # ceil
        n_bins = -(-int(n_points) // self.stride)
        self._time = np.full(n_bins, np.nan)
        self._lo = np.full((n_bins, len(self.columns)), np.inf)
        self._hi = np.full((n_bins, len(self.columns)), -np.inf)
        self._n = 0  # points seen

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None:
        if not len(times) or not len(self.columns):
            self._n += len(times)
            return
        values = rows[:, self.columns]
        index = (self._n + np.arange(len(times))) // self.stride
        starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]])
        bins = index[starts]
        np.minimum.at(self._lo, bins, np.minimum.reduceat(values, starts, axis=0))
        np.maximum.at(self._hi, bins, np.maximum.reduceat(values, starts, axis=0))
        first = np.isnan(self._time[bins])
        self._time[bins[first]] = times[starts[first]]
        self._n += len(times)

    def data(self) -> dict:
        used = int(np.count_nonzero(~np.isnan(self._time)))
        out = {"time": self._time[:used].copy()}
        for j, name in enumerate(self.names):
            out[name] = (self._lo[:used, j].copy(), self._hi[:used, j].copy())
        return out

    def close(self) -> None:
        pass
