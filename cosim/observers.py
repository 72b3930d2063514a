"""Observers watch a run; they never change it. Each has ``observe(k, times, rows)``: a
block of consecutive communication points from k on, their times and the system's value
vector at each (one row per point; the loop hands over a block of steps at a time).

- :class:`CsvRecorder` writes chosen signals every n-th communication point as the run
  goes (flushed in blocks), so a long run's memory stays flat and an interrupted run keeps
  what it had computed. The file is the CSV of the FMI cross-check rules (a quoted header
  line ``"time","vehicle.a_g",...``), readable by ``fmpy.util.read_csv`` and by pandas.
- :class:`MemoryRecorder` keeps the same rows in a preallocated array (Python API runs
  without an output folder).
- :class:`MetricsObserver` feeds :class:`cosim.metrics.MetricsAccumulator` with every
  communication point.
- :class:`ProgressObserver` drives a tqdm progress bar on an interactive terminal.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from cosim.metrics import MetricsAccumulator


class CsvRecorder:
    """Rows of ``time`` and the signals at ``columns`` (indices into the value vector)."""

    def __init__(self, path: Path, names, columns, every: int = 1, block: int = 2000):
        self.path = Path(path)
        self.names = list(names)
        self.columns = np.asarray(columns, dtype=int)
        self.every = int(every)
        self._block = np.empty((block, len(self.columns) + 1))
        self._fill = 0
        self.rows = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("w", newline="")
        self._fh.write(",".join(f'"{n}"' for n in ["time"] + self.names) + "\n")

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
        if self._fill:
            np.savetxt(self._fh, self._block[:self._fill], delimiter=",", fmt="%.10g")
            self.rows += self._fill
            self._fill = 0
            self._fh.flush()

    def close(self) -> None:
        if not self._fh.closed:
            self.flush()
            self._fh.close()


class MemoryRecorder:
    """The same rows as :class:`CsvRecorder`, in memory; ``data()`` gives ``{name: array}``."""

    def __init__(self, names, columns, every: int, n_rows: int):
        self.names = list(names)
        self.columns = np.asarray(columns, dtype=int)
        self.every = int(every)
        self._rows = np.empty((n_rows, len(self.columns) + 1))
        self.rows = 0

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None:
        first = (-k) % self.every
        times, rows = times[first::self.every], rows[first::self.every]
        block = self._rows[self.rows:self.rows + len(times)]
        block[:, 0] = times
        block[:, 1:] = rows[:, self.columns]
        self.rows += len(times)

    def data(self) -> dict:
        rows = self._rows[:self.rows]
        out = {"time": rows[:, 0].copy()}
        for j, name in enumerate(self.names):
            out[name] = rows[:, j + 1].copy()
        return out

    def close(self) -> None:
        pass


class MetricsObserver:
    """``metrics`` over ``signals``, read from the value vector at ``columns``."""

    def __init__(self, signals, columns, metrics):
        self.columns = np.asarray(columns, dtype=int)
        self.accumulator = MetricsAccumulator(signals, metrics)

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None:
        self.accumulator.add_rows(rows[:, self.columns])

    def result(self) -> dict:
        return self.accumulator.result()

    def close(self) -> None:
        pass


class ProgressObserver:
    """A progress bar over communication points; quiet when stderr is not a terminal."""

    def __init__(self, n_steps: int, description: str = "", enabled=None):
        if enabled is None:
            enabled = sys.stderr.isatty()
        self._bar = None
        if enabled:
            from tqdm import tqdm
            self._bar = tqdm(total=n_steps, desc=description, unit="step", leave=False,
                             mininterval=0.2)

    def observe(self, k: int, times: np.ndarray, rows: np.ndarray) -> None:
        if self._bar is not None and k > 0:  # k = 0: the initial point, not a step
            self._bar.update(len(times))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def read_result_csv(path: Path) -> dict:
    """A recorder's CSV back as ``{name: array}`` (header names without quotes)."""
    path = Path(path)
    with path.open() as fh:
        header = [h.strip().strip('"') for h in fh.readline().rstrip("\n").split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, j] for j, name in enumerate(header)}
