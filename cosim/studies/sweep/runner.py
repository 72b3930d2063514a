"""The sweep: run specs in, ``DIR/cache`` records, ``DIR/results.csv`` and the plots out.

`run_sweep` looks up every run's record in the cache (`cosim.runs.cache`), runs the
others on dask through the batch runner (`cosim.runs.batch.Batch`, each record cached as it
arrives), writes the table (`cosim.studies.sweep.output`), the summary plots
(`cosim.figures.sweep`) and, when ``controller.alpha`` is swept over at least three values,
the alpha report (`cosim.studies.sweep.report`). Resumable: a sweep that is run again computes
only the runs without a record; one that is interrupted keeps what it computed.
"""
from __future__ import annotations

import logging
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from cosim.engine.lifecycle import check_signals, deferred_signals, pending_signal
from cosim.errors import Interrupted
from cosim.runs.cache import Cache
from cosim.runs.cluster import check_workers
from cosim.studies.sweep.output import result_columns, table_row, write_table
from cosim.runs.spec import normalise_spec, run_key, swept_names, validate

__all__ = ["SweepResult", "run_sweep"]

log = logging.getLogger(__name__)


@dataclass
class SweepResult:
    """What `run_sweep` did: the rows of the table and how many runs were cached, computed
    and failed; ``paths``: what it wrote (``csv``, ``parquet``, ``plot_*``,
    ``alpha_report``)."""


    out_dir: Path
    rows: List[dict]  # one per run, in the sweep's order (the columns of results.csv)
    n_runs: int
    n_cached: int  # runs that had a record already
    n_submitted: int  # runs sent to the workers
    n_failed: int
    elapsed_s: float
    interrupted: bool = False
    paths: dict = field(default_factory=dict)
    columns: List[str] = field(default_factory=list)
    #: cache files that were not records of their run ("<path>: why"), computed again
    bad_records: List[str] = field(default_factory=list)


def run_sweep(runs: Sequence[dict], system, out_dir, workers: Optional[int] = None,
              scheduler: Optional[str] = None, client=None, retry_failed: bool = False,
              progress: Optional[bool] = None, plots: bool = True, command: str = "",
              metric: str = "body_acc_rms", check: bool = True, format: str = "png",
              dpi: float = 150) -> SweepResult:
    """Run the specs that have no record in ``out_dir/cache`` on dask and write the table.

    Parameters
    ----------
    runs : sequence of run specs (`expand`)
    system : path of the SSP archive; its bytes go to the workers
    out_dir : folder of ``cache/``, ``results.csv``, ``results.parquet``, the plots
    workers : size of the local cluster (default: one per core); ignored with
        ``scheduler`` or ``client``
    scheduler : address of an existing dask scheduler
    client : an existing `distributed.Client` (not closed here)
    retry_failed : compute again the runs whose record says they failed
    progress : progress bar over runs; None: on an interactive terminal
    plots : write the summary plots (and the alpha report when alpha is swept)
    metric : the metric of the alpha report
    format, dpi : the plots' format ("png", "svg" or "pdf") and resolution

    ``out_dir`` is held by this sweep alone (`cosim.engine.lifecycle.OutputFolder`): a second
    sweep, a run or a compare into it is refused, naming this one.

    SIGINT and SIGTERM (`cosim.engine.lifecycle.deferred_signals`: noted, then looked at between
    completions, every `cosim.runs.batch.POLL_S`) and a KeyboardInterrupt stop the sweep: the
    pending runs are cancelled, the cluster is closed (its workers ended, its temporary
    folder removed), the table is written for the runs done, and a
    `cosim.errors.Interrupted` (or the KeyboardInterrupt) is raised with ``result``
    attached. The same call later computes only what is missing. A cache file that is not a record of its run is named in
    ``result.bad_records`` and the run computed again.
    """
    check_workers(workers)
    from cosim.figures.style import check_dpi, check_format
    format, dpi = check_format(format), check_dpi(dpi)
    from cosim.engine.lifecycle import OutputFolder
    with deferred_signals(), OutputFolder(out_dir, command="mr-cosim sweep"):
        return _run_sweep(runs, system, out_dir, workers, scheduler, client, retry_failed,
                          progress, plots, command, metric, check, format, dpi)


def _stopped(where: str) -> Optional[Interrupted]:
    signum = pending_signal()
    return None if signum is None else Interrupted(signum, where)


def _run_sweep(runs, system, out_dir, workers, scheduler, client, retry_failed, progress,
               plots, command, metric, check, format, dpi) -> SweepResult:
    # cosim.runs.batch is built on this package's spec, tasks and cluster: imported when used
    from cosim.runs.batch import Batch, Job

    out_dir = Path(out_dir)
    system = Path(system)
    started = _time.perf_counter()
    runs = [normalise_spec(r) for r in runs]
    if check:
        validate(runs, system)
    cache = Cache(out_dir)
    batch = Batch(system, workers=workers, scheduler=scheduler, client=client, cache=cache)
    sha = batch.sha
    keys = [run_key(r, sha) for r in runs]
    records: Dict[str, dict] = {}
    todo, queued = [], set()
    bad_records: List[str] = []
    for key, spec in zip(keys, runs):
        if key in records or key in queued:
            continue
        queued.add(key)
        rec, problem = cache.read(key, sha, complete=True, spec=spec)
        if problem:
            bad_records.append(f"{cache.path(key)} {problem}; the run is computed again")
            log.info("%s", bad_records[-1])
        if rec is not None and not (retry_failed and rec.get("status") != "ok"):
            records[key] = rec
        else:
            todo.append(Job(spec, key=key))
    n_cached = len(records)
    n_unique = len(set(keys))
    columns = result_columns(runs)
    interrupted = False

    def finish(job, record):
        records[job.key] = record

    try:
        check_signals("before the first run")
        if todo:
            with batch:
                batch.run(todo, on_record=finish, progress=progress, desc="sweep",
                          done_before=n_cached,
                          failed_before=sum(1 for r in records.values()
                                            if r.get("status") != "ok"))
    except KeyboardInterrupt as exc:  # an Interrupted (a signal) or a KeyboardInterrupt
        interrupted = True
        interrupt = exc
    n_submitted = batch.n_submitted
    if interrupted:  # a record may have reached the cache just before the interrupt
        for key, spec in dict(zip(keys, runs)).items():
            if key not in records:
                rec, _ = cache.read(key, sha, complete=True, spec=spec)
                if rec is not None:
                    records[key] = rec
    rows = [table_row(records[k], columns) for k in dict.fromkeys(keys) if k in records]
    paths = write_table(rows, out_dir, columns)
    if not interrupted:
        interrupt = _stopped("after the last run")
        interrupted = interrupt is not None
    result = SweepResult(out_dir=out_dir, rows=rows, n_runs=n_unique, n_cached=n_cached,
                         n_submitted=n_submitted,
                         n_failed=sum(1 for r in rows if r["status"] != "ok"),
                         elapsed_s=_time.perf_counter() - started, interrupted=interrupted,
                         paths=paths, columns=columns, bad_records=bad_records)
    if interrupted:
        interrupt.result = result
        raise interrupt
    if plots:
        swept = swept_names(runs)
        from cosim.figures import sweep as sweep_plots
        from cosim.studies.sweep.report import write_alpha_report
        paths.update(sweep_plots.write_plots(rows, swept, out_dir, format=format, dpi=dpi))
        if "controller.alpha" in swept and len({r.get("controller.alpha") for r in runs}) >= 3:
            report = write_alpha_report(rows, out_dir, metric=metric, command=command,
                                        format=format, dpi=dpi)
            if report:
                paths["alpha_report"] = report
    interrupt = _stopped("while the plots were drawn")  # every run is done and written
    if interrupt is not None:
        result.interrupted = True
        interrupt.result = result
        raise interrupt
    return result
