"""The worker task: one run spec in, its record out (`run_one`), in this process or on a
dask worker (`task`: the system from the scattered bytes, the log kept in the record).

A record: ``params`` (the normalised spec), ``status`` ("ok" or "failed"), ``error`` (the
exception as ``"Type: message"``, or None), ``metrics`` (`cosim.car.metrics.METRICS`, floats),
``wall_time_s`` (road and run), and ``partial_metrics`` for a run that failed part way;
``series`` (``{"time": ..., signal: ...}``) when signals were recorded; with ``band_hz``,
also the body's RMS metrics below that frequency (`cosim.car.metrics.band_metrics`, e.g.
``body_acc_rms_0_3hz``) among the ``metrics``, computed here from series that are then
dropped (memory stays that of one run); ``log`` (the
master's warnings, at most five, and their count) and ``worker`` (its address, or
"local") from `task`.

A process keeps the systems it ran (`kept_execution`): each SSP read and checked once, its FMUs
loaded once and reset between runs (`cosim.engine.execution.Execution` with ``reuse``),
one per SSP file as it is (its path, size and modification time: a rebuilt SSP is read
again) and run settings (duration, step, algorithm). ``reuse=False`` runs on a fresh
`Execution`, as `cosim.car.experiment.run` does; the records are the same bit for bit.
"""
from __future__ import annotations

import atexit
import collections
import contextlib
import hashlib
import logging
import os
import shutil
import tempfile
import threading
import time as _time
from pathlib import Path
from typing import Dict, Optional

from cosim.runs.spec import fmu_parameters, normalise_spec

__all__ = ["run_one", "task", "kept_execution", "close_executions", "TEMP_PREFIX"]

#: The prefix of the folder a run outside a dask worker keeps its system in.
TEMP_PREFIX = "mrsc_sweep_"


#: How many systems a process keeps loaded and idle (`kept_execution`); the oldest used
#: goes first.
KEEP_SYSTEMS = 4
_IDLE: "collections.OrderedDict[tuple, list]" = collections.OrderedDict()
_IDLE_LOCK = threading.Lock()


@contextlib.contextmanager
def kept_execution(system, duration: float, step: float, algorithm: str):
    """The `cosim.engine.execution.Execution` (with ``reuse``) this process keeps for
    ``system`` and these settings, for the ``with`` block: read now if none is idle or if
    the file changed since (size or modification time), kept idle again after. A thread
    that runs meanwhile gets its own (a dask worker with several threads); at most
    `KEEP_SYSTEMS` idle ones are kept."""
    from cosim.engine.execution import Execution
    path = Path(system).resolve()
    info = path.stat()
    key = (str(path), info.st_size, info.st_mtime_ns, duration, step, algorithm)
    with _IDLE_LOCK:
        stale = [_IDLE.pop(k) for k in list(_IDLE) if k[0] == key[0] and k[1:3] != key[1:3]]
        idle = _IDLE.get(key)
        ex = idle.pop() if idle else None
        if idle == []:
            del _IDLE[key]
    _close(stale)  # that file as it was: rebuilt since
    if ex is None:
        ex = Execution(system, duration=duration, step=step, algorithm=algorithm, reuse=True)
    try:
        yield ex
    finally:
        with _IDLE_LOCK:
            _IDLE.setdefault(key, []).append(ex)
            _IDLE.move_to_end(key)
            evicted = []
            while sum(len(v) for v in _IDLE.values()) > KEEP_SYSTEMS:
                oldest = next(iter(_IDLE))
                evicted.append([_IDLE[oldest].pop(0)])
                if not _IDLE[oldest]:
                    del _IDLE[oldest]
        _close(evicted)


def _close(groups) -> None:
    for group in groups:
        for ex in group:
            ex.close()


def close_executions() -> None:
    """Free every idle system this process keeps (`kept_execution`); also at its exit."""
    with _IDLE_LOCK:
        groups = list(_IDLE.values())
        _IDLE.clear()
    _close(groups)


atexit.register(close_executions)


def run_one(spec: dict, system, signals=(), catch: bool = True,
            band_hz: Optional[float] = None, reuse: bool = True) -> dict:
    """Run one spec in this process and return its record; ``signals``: those whose
    series the record keeps (``()``: metrics only); ``band_hz``: also the band-limited
    RMS metrics below it (see the module's docstring); ``reuse``: on the system this
    process keeps (`kept_execution`), else on one read for this run alone. A failed run is a
    record with its error, unless ``catch`` is False: then its exception propagates."""
    from cosim.car.experiment import run, run_on
    from cosim.car.metrics import BAND_METRICS, band_metrics
    from cosim.car.road import RoadSpec

    spec = normalise_spec(spec)
    started = _time.perf_counter()
    signals = tuple(signals)
    recorded = signals
    if band_hz is not None:
        recorded = tuple(dict.fromkeys(signals + tuple(m.signal for m in BAND_METRICS)))
    record = {"params": spec, "status": "ok", "error": None, "metrics": {}}
    try:
        road = RoadSpec(spec["road_class"], spec["speed_kmh"], seed=spec["seed"],
                        mode=spec["road_mode"]).for_run(spec["duration"], spec["step"])
        settings = dict(scenario=spec["scenario"], road=road, record=recorded,
                        parameters=fmu_parameters(spec), progress=False)
        if reuse:
            from cosim.engine.execution import run_guarded
            with kept_execution(system, spec["duration"], spec["step"],
                                spec["algorithm"]) as ex:
                result = run_guarded(None, lambda: run_on(ex, **settings))
        else:
            result = run(system, duration=spec["duration"], step=spec["step"],
                         algorithm=spec["algorithm"], **settings)
        record["metrics"] = {k: float(v) for k, v in result.metrics.items()}
        if band_hz is not None:
            data = result.data()
            record["metrics"].update(band_metrics(data, spec["step"], band_hz))
            if signals:
                record["series"] = {k: v for k, v in data.items()
                                    if k == "time" or k in signals}
        elif signals:
            record["series"] = result.data()
    except Exception as exc:  # a failed run is a result, recorded with its error
        if not catch:
            raise
        record["status"] = "failed"
        record["error"] = f"{type(exc).__name__}: {exc}"
        partial = getattr(getattr(exc, "result", None), "metrics", None)
        if partial:
            record["partial_metrics"] = {k: float(v) for k, v in partial.items()}
    record["wall_time_s"] = _time.perf_counter() - started
    return record


_LOCAL_SYSTEMS: Dict[str, Path] = {}


def _local_system(data: bytes, sha: str) -> Path:
    """The SSP archive as a file in this worker's local folder, written on first use."""
    path = _LOCAL_SYSTEMS.get(sha)
    if path is not None and path.is_file():
        return path
    try:
        from distributed import get_worker
        base = Path(get_worker().local_directory)
    except (ImportError, ValueError):  # not on a dask worker: a folder of this process
        base = Path(tempfile.gettempdir())
    folder = base / f"{TEMP_PREFIX}systems"
    if base == Path(tempfile.gettempdir()):
        folder = base / f"{TEMP_PREFIX}{os.getpid()}_systems"  # lifecycle: stale-able
        if not folder.exists():
            atexit.register(shutil.rmtree, folder, True)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{sha[:16]}.ssp"
    if not path.is_file():
        if hashlib.sha256(data).hexdigest() != sha:
            raise ValueError("the system archive sent to the worker does not match its hash")
        fd, tmp = tempfile.mkstemp(prefix=".ssp.", dir=folder)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    _LOCAL_SYSTEMS[sha] = path
    return path


class _Capture(logging.Handler):
    """The master's log messages of one run, kept for its record instead of the worker's
    stderr (which would break the progress bar; the error is in the record anyway)."""

    def __init__(self, keep: int = 5):
        super().__init__(logging.WARNING)
        self.messages, self.count, self.keep = [], 0, keep

    def emit(self, rec):
        self.count += 1
        if len(self.messages) < self.keep:
            self.messages.append(f"{rec.levelname}: {rec.getMessage()}")


@contextlib.contextmanager
def _captured_log():
    logger = logging.getLogger("cosim")
    handler = _Capture()
    saved = logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        logger.propagate = saved


def task(spec: dict, data: bytes, sha: str, signals=(), band_hz: Optional[float] = None) -> dict:
    """What a worker runs: the system from the scattered bytes, the run, the record."""
    with _captured_log() as captured:
        record = run_one(spec, _local_system(data, sha), signals, band_hz=band_hz)
    if captured.count:
        record["log"] = {"messages": captured.messages, "count": captured.count}
    try:
        from distributed import get_worker
        record["worker"] = get_worker().address
    except (ImportError, ValueError):
        record["worker"] = "local"
    return record


