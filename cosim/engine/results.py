"""What a run gives back and leaves in its folder: `RunSettings`, `RunResult`, the strict
JSON of its summary, and the one writer of the run's ``summary.json`` (`write_summary`,
`write_refused`; `run_files` lists every file a run writes), and the result file a user
names (`RunResult.save`: CSV, or the MAT-file of Modelica tools, `write_result_mat`). Its one
reason to change: what a run reports.

The rows themselves go to ``timeseries.csv`` as the run goes (`cosim.engine.observers`
``CsvRecorder``); `divergence` reads the run's envelope to tell whether its values left the
physical range.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from cosim.engine.lifecycle import write_whole
from cosim.engine.observers import read_result_csv

__all__ = ["RunSettings", "RunResult", "DIVERGED_MAGNITUDE", "divergence", "write_summary",
           "write_refused", "run_files", "finite_only", "strict_json", "RESULT_FORMATS",
           "result_format", "write_result_mat"]

#: The result files a run also writes where the user names one (``--output-file``), by
#: the file's extension: FMI cross-check CSV, or the MAT-file of Modelica tools.
RESULT_FORMATS = {".csv": "csv", ".mat": "mat"}


@dataclass(frozen=True)
class RunSettings:
    """Everything that defines a run, as written to ``summary.json``."""

    system: str
    scenario: Optional[str]  # the SSP parameter set applied (None: the FMUs' own values)
    duration: float  # [s]
    step: float  # communication step [s]
    algorithm: str
    extrapolation: str
    output_interval: float  # [s]
    order: tuple
    #: the overrides, ``"component.variable" -> value`` typed as the FMU takes it (3.0, not
    #: the text "3" of --set), an Enumeration as given (its item's name or value)
    parameters: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)  # what fed the system inputs (describe())
    replaced: dict = field(default_factory=dict)  # component -> FMU path put in its place
    #: every value set before initialisation, typed as the FMU takes it (the parameter
    #: set's, then the overrides): ``{"component.variable": 3.0, "c.strategy": 2, ...}``
    values_set: dict = field(default_factory=dict)
    #: FMU inputs no connection drives, with the start value they keep
    unconnected_inputs: dict = field(default_factory=dict)
    #: where the Gauss-Seidel order came from: "given", or "feedthrough" (the FMUs'
    #: ModelStructure, `cosim.engine.connections.feedthrough_order`)
    order_from: str = "given"
    start_time: float = 0.0  # [s] t0, the first communication point


@dataclass
class RunResult:
    settings: RunSettings
    metrics: dict
    n_steps: int
    wall_time_s: float
    #: [s]: read_s (reading and checking the system), load_s (extracting and instantiating
    #: the FMUs), init_s (initialisation), step_s (the steps), close_s; wall_time_s is the
    #: whole call of run(), their sum
    timing: dict = field(default_factory=dict)
    #: "ok", "terminated" (an FMU ended it), "failed", "interrupted" or "diverged" (a
    #: recorded value left the physical range, `divergence`; the series are kept)
    status: str = "ok"
    error: Optional[str] = None
    time_reached: Optional[float] = None  # [s] the last communication point completed
    csv_path: Optional[Path] = None
    #: the recorded signals thinned for a figure while the run went (at most 2000 min/max
    #: bins each, cosim.engine.observers.EnvelopeObserver): ``{"time": t, name: (min, max)}``
    display: Optional[dict] = None
    loop: Optional[str] = None  # the stepping loop that ran: "c" or "python"
    #: the unit of every recorded signal (from the FMUs' model descriptions) and of every
    #: metric, ``{"time": "s", "vehicle.a_g": "m/s2", "body_acc_rms": "m/s^2", ...}``
    units: dict = field(default_factory=dict)
    #: status "terminated": the FMU that ended the simulation and when (``instance``,
    #: ``time``: the last communication point completed, ``last_successful_time``: what
    #: the FMU reports, ``message``)
    ended_by: Optional[dict] = None
    #: metrics that could not be computed (they are None): ``{name: reason}``
    metric_errors: dict = field(default_factory=dict)
    #: status "diverged": where a recorded value first left the physical range
    #: (`divergence`): ``signal``, ``time``, ``value``, ``message``
    diverged: Optional[dict] = None
    _data: Optional[dict] = None

    def data(self) -> dict:
        """The recorded time series ``{"time": ..., "vehicle.a_g": ..., ...}``; for a run
        that failed or was interrupted, the rows up to there."""
        if self._data is None and self.csv_path is not None:
            self._data = read_result_csv(self.csv_path)
        return self._data

    def as_array(self) -> np.ndarray:
        """The recorded rows as a numpy structured array, ``time`` first, as
        ``fmpy.simulate_fmu`` returns them: ``fmpy.util.write_csv`` and ``plot_result``
        take it."""
        data = self.data()
        names = list(data)
        out = np.empty(len(data["time"]), dtype=[(n, np.float64) for n in names])
        for n in names:
            out[n] = data[n]
        return out

    def as_dataframe(self):
        """The recorded rows as a pandas DataFrame indexed by ``time`` (pandas is the extra
        ``[pandas]``: without it a `cosim.errors.MissingExtra`, an ImportError, names it)."""
        from cosim.errors import import_extra
        pd = import_extra("pandas", "pandas", "RunResult.as_dataframe (as_array() and data() "
                                              "need nothing more)")
        data = self.data()
        return pd.DataFrame({k: v for k, v in data.items() if k != "time"},
                            index=pd.Index(data["time"], name="time"))

    def save(self, path) -> Path:
        """The recorded rows into ``path``, in the format its extension names
        (`result_format`): ``.csv`` the run's FMI cross-check CSV as it is, ``.mat`` the
        result file of Modelica tools (`write_result_mat`), with the units as descriptions."""
        import shutil
        path = Path(path)
        if result_format(path) == "csv":
            if self.csv_path is not None:
                shutil.copyfile(self.csv_path, path)
            else:
                from cosim.engine.observers import write_result_csv
                write_result_csv(path, self.data())
        else:
            data = self.data()
            write_result_mat(path, data, {n: f"[{self.units[n]}]" for n in data
                                          if self.units.get(n)})
        return path

    def summary(self) -> dict:
        """What ``summary.json`` holds; strict JSON (`strict_json`): a number that is not
        finite (a metric of a run that diverged) is None, and ``"non_finite"`` names it with
        its value (``{"metrics.body_acc_rms": "inf"}``)."""
        return strict_json({
            "status": self.status, "error": self.error, "time_reached": self.time_reached,
            "ended_by": self.ended_by, "diverged": self.diverged,
            "settings": _jsonable(asdict(self.settings)), "metrics": self.metrics,
            "metric_errors": self.metric_errors,
            "n_steps": self.n_steps, "wall_time_s": self.wall_time_s,
            "timing": self.timing, "loop": self.loop, "units": self.units,
            "real_time_factor": (self.settings.duration / self.wall_time_s
                                 if self.wall_time_s > 0 else None)})


#: The physical range of a run's recorded values: finite, and at most this in magnitude
#: (in the FMUs' own units). Nothing of the car comes near it (its forces are below 1e5 N,
#: its accelerations below 1e3 m/s^2); a value beyond it is an unstable exchange or
#: integration growing without bound, on its way to inf and NaN.
DIVERGED_MAGNITUDE = 1e12


def divergence(display: Optional[dict], bound: float = DIVERGED_MAGNITUDE) -> Optional[dict]:
    """Where a recorded signal first left the physical range (not finite, or larger than
    ``bound`` in magnitude), from the run's envelope (``RunResult.display``); None when
    every value stayed inside."""
    if not display or "time" not in display:
        return None
    times = np.asarray(display["time"], dtype=float)
    first = None
    for name, pair in display.items():
        if name == "time":
            continue
        lo, hi = (np.asarray(x, dtype=float) for x in pair)
        bad = ~np.isfinite(lo) | ~np.isfinite(hi) | (np.abs(lo) > bound) | (np.abs(hi) > bound)
        if bad.any():
            i = int(np.argmax(bad))
            value = lo[i] if not np.isfinite(lo[i]) or abs(lo[i]) > bound else hi[i]
            if first is None or times[i] < first["time"]:
                first = {"signal": name, "time": float(times[i]), "value": repr(float(value))}
    if first is not None:
        first["message"] = (f"the run diverged: {first['signal']} reached {first['value']} "
                            f"in the bin from t={first['time']:.6g} s (the physical range: "
                            f"finite and at most {bound:g} in magnitude)")
    return first


def result_format(path) -> str:
    """``"csv"`` or ``"mat"``, from the extension of ``path`` (`RESULT_FORMATS`); a
    `UsageError` names the extension otherwise."""
    from cosim.errors import UsageError
    suffix = Path(path).suffix.lower()
    if suffix not in RESULT_FORMATS:
        raise UsageError(f"result file {path}: the extension picks the format, one of "
                         f"{', '.join(RESULT_FORMATS)} (FMI cross-check CSV, or a MAT-file "
                         f"as Modelica tools write), but was {suffix or 'none'!r}")
    return RESULT_FORMATS[suffix]


def _char_matrix(texts, transposed: bool) -> np.ndarray:
    width = max(1, max(len(t) for t in texts))
    rows = np.array([list(t.ljust(width)) for t in texts], dtype="U1")
    # contiguous: scipy.io.savemat (1.x) writes a transposed view of characters scrambled
    return np.ascontiguousarray(rows.T) if transposed else rows


def write_result_mat(path, data: dict, descriptions: Optional[dict] = None) -> Path:
    """``{"time": t, name: values, ...}`` as the MAT-file (version 4) result format of
    Dymola and OpenModelica (``Aclass`` "Atrajectory" 1.1 binTrans): ``name`` and
    ``description`` as character matrices, one column per variable; ``dataInfo`` one column
    (block, signed index, 0 interpolation, -1 extrapolation) per variable; ``data_1`` the
    start and end time; ``data_2`` one row per variable over time, ``time`` first.
    Written with ``scipy.io.savemat``; read back by ``scipy.io.loadmat`` and by readers of
    Modelica results (DyMat, OMPython)."""
    from scipy.io import savemat
    names = ["time"] + [n for n in data if n != "time"]
    descriptions = descriptions or {}
    time = np.asarray(data["time"], dtype=float)
    info = np.zeros((4, len(names)), dtype=np.int32)
    info[:, 0] = (0, 1, 0, -1)  # time: the abscissa of every block
    for j in range(1, len(names)):
        info[:, j] = (2, j + 1, 0, -1)
    rows = np.vstack([np.asarray(data[n], dtype=float) for n in names])
    ends = np.array([[time[0], time[-1]]]) if len(time) else np.zeros((1, 2))
    savemat(str(path), {
        "Aclass": _char_matrix(["Atrajectory", "1.1", "", "binTrans"], transposed=False),
        "name": _char_matrix(names, transposed=True),
        "description": _char_matrix([descriptions.get(n, "") for n in names],
                                    transposed=True),
        "dataInfo": info, "data_1": ends, "data_2": rows}, format="4")
    return Path(path)


def write_summary(out_dir, result: RunResult) -> Path:
    """``out_dir/summary.json``, whole or not at all (`cosim.engine.lifecycle.write_whole`)."""
    return write_whole(Path(out_dir) / "summary.json",
                       json.dumps(result.summary(), indent=2, allow_nan=False) + "\n")


def write_refused(out_dir, error: str) -> Path:
    """``out_dir/summary.json`` of a run refused before it started: ``"status": "refused"``
    and the reason, whole or not at all."""
    return write_whole(Path(out_dir) / "summary.json", json.dumps(
        {"status": "refused", "error": error}, indent=2, allow_nan=False) + "\n")


def run_files(out_dir) -> list:
    """The files a run writes in its folder (``summary.json``, ``timeseries.csv``, the
    figure ``signals.<png|svg|pdf>``): what a new run there removes first."""
    out_dir = Path(out_dir)
    return [out_dir / n for n in ("summary.json", "timeseries.csv", "signals.png",
                                  "signals.svg", "signals.pdf")]


def finite_only(obj, path: str = "", found: Optional[dict] = None):
    """``(obj with every float that is not finite replaced by None, {path: "inf", ...})``;
    paths are dotted keys and list indices (``metrics.body_acc_rms``, ``rows.3.x``)."""
    found = {} if found is None else found
    if isinstance(obj, dict):
        return {k: finite_only(v, f"{path}.{k}" if path else str(k), found)[0]
                for k, v in obj.items()}, found
    if isinstance(obj, (list, tuple)):
        return [finite_only(v, f"{path}.{i}" if path else str(i), found)[0]
                for i, v in enumerate(obj)], found
    if isinstance(obj, (float, np.floating)) and not math.isfinite(obj):
        found[path] = repr(float(obj))
        return None, found
    return obj, found


def strict_json(obj: dict) -> dict:
    """``obj`` for a strict JSON writer (``allow_nan=False``): numbers that are not finite
    become None and are listed under ``"non_finite"`` with their value, so the reason stays
    beside the null (strict parsers reject the ``Infinity`` and ``NaN`` that Python's json
    writes by default)."""
    clean, found = finite_only(_jsonable(obj))
    if found:
        clean["non_finite"] = {**clean.get("non_finite", {}), **found}
    return clean


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj
