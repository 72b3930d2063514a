"""One batch runner for many car runs: what ``mr-cosim compare``, ``bench`` and ``sweep`` share.

A batch is a list of `Job`\\ s, each a run spec (`cosim.runs.spec`: scenario, seed, road
class, speed, duration, step, road mode, algorithm and parameter overrides) with the
signals to record; out comes one record per job (`cosim.runs.tasks.run_one`: ``params``,
``status``, ``error``, ``metrics``, ``wall_time_s``, ``worker``, ``key``,
``system_sha256``, and ``series``, the recorded signals, when the job records any).
Where the runs go:

- ``in_process=True``: in this process, one after the other (``mr-cosim compare``); the
  logging goes where this process sends it; with ``errors="raise"`` a failed run raises
  its own exception instead of being recorded;
- otherwise on dask.distributed (`cosim.runs.cluster`): a new local cluster of
  ``workers`` single-threaded processes (default: one per core), an existing cluster by its
  ``scheduler`` address, or a given ``client`` (not closed here). The SSP archive's bytes
  are scattered to the workers once per batch; the runs are submitted in a sliding window
  (twice the workers' threads, at least 8) and recorded as they complete
  (``mr-cosim sweep``, the throughput of ``mr-cosim bench``).

With a ``cache`` (an object with ``put(record)``, `cosim.runs.cache.Cache`), every record
of a run that ran (finished or failed in the run, not a task that died) is written to it
in strict JSON as soon as it arrives, and the record returned is the one written.

Interrupts: inside `cosim.engine.lifecycle.deferred_signals` a SIGINT or SIGTERM raises
`cosim.errors.Interrupted` between two completions (in-process: between two time steps
of a run, `cosim.car.experiment.run`); the runs not done are cancelled and the cluster is closed
by the ``with`` block. What was done stays in ``batch.records`` (job index -> record) and
``batch.n_submitted`` counts the runs that were sent.

Python API::

    from cosim.runs.batch import Batch, Job
    with Batch("fmus/FullVehicle.ssp", workers=2) as batch:
        records = batch.run([Job({"scenario": s, "seed": 1, "duration": 5.0})
                             for s in ("passive", "combined")])
    records[0]["metrics"]["body_acc_rms"]
"""
from __future__ import annotations

import contextlib
import hashlib
import sys
import time as _time
import uuid
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence

from cosim.errors import UsageError
from cosim.engine.lifecycle import check_signals
from cosim.runs.cluster import check_scheduler, check_workers, default_workers, open_client
from cosim.runs.spec import normalise_spec, run_key
from cosim.runs.tasks import run_one, task

__all__ = ["Job", "Batch", "run_batch", "progress_bar"]

#: How often a dask batch looks for completed runs and noted signals [s]: a record is taken
#: (and a signal seen) within this of its coming; short beside a run, so that a timed batch
#: (`cosim.studies.bench.throughput`) is not made longer by it.
POLL_S = 0.01


@dataclass(frozen=True)
class Job:
    """One run of a batch: its run spec (normalised by `Batch.run`), the signals to record
    (``()``: metrics only), its key (default: `cosim.runs.spec.run_key` of the spec on
    the batch's system) and ``band_hz``: also the band-limited RMS metrics below it
    (`cosim.runs.tasks.run_one`; None: not)."""

    spec: dict
    record: tuple = ()
    key: Optional[str] = None
    band_hz: Optional[float] = None


def progress_bar(total: int, initial: int = 0, enabled: Optional[bool] = None,
                 desc: str = "runs"):
    """A tqdm bar over runs on stderr; ``enabled`` None: on an interactive terminal."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    try:
        from tqdm import tqdm
    except ModuleNotFoundError:  # pragma: no cover - tqdm is a dependency
        return None
    from cosim.engine.observers import bar_size
    size = bar_size(sys.stderr)  # a terminal of no size: 80 columns (else: follow it)
    return tqdm(total=total, initial=initial, unit="run", desc=desc, disable=not enabled,
                dynamic_ncols=not size, file=sys.stderr, **size)


class Batch:
    """Runs jobs on one system, in this process or on dask (see the module's docstring).

    Use it as a context manager: entering opens the cluster (or takes ``client``) and
    scatters the system, leaving cancels what is left and closes what it opened, also
    after an error or an interrupt."""

    def __init__(self, system, *, workers: Optional[int] = None,
                 scheduler: Optional[str] = None, client=None, in_process: bool = False,
                 cache=None, errors: str = "record"):
        if errors not in ("record", "raise"):
            raise UsageError(f"errors must be 'record' or 'raise' but was {errors!r}")
        if errors == "raise" and not in_process:
            raise UsageError("errors='raise' needs in_process=True (a worker's exception "
                             "comes back as a failed record)")
        self.workers = check_workers(workers)
        self.scheduler, self.in_process = check_scheduler(scheduler), in_process
        self.cache, self.errors = cache, errors
        from cosim.engine.inputs import regular_file
        self.system = regular_file(system, "system")
        self.data = self.system.read_bytes()
        #: The SHA-256 of the SSP archive: in every key and record.
        self.sha = hashlib.sha256(self.data).hexdigest()
        self.records: Dict[int, dict] = {}
        self.n_submitted = 0
        self._client, self._given = client, client is not None
        self._stack: Optional[contextlib.ExitStack] = None
        self._data_future = None

    # ------------------------------------------------------------------ the executor
    def __enter__(self) -> "Batch":
        if self.in_process:
            return self
        self._stack = contextlib.ExitStack()
        try:
            if not self._given:
                self._client = self._stack.enter_context(open_client(self.workers,
                                                                     self.scheduler))
            self._data_future = self._client.scatter(self.data, broadcast=True, hash=False)
            self._stack.callback(self._release_data)
        except BaseException:
            self._stack.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self._stack is not None:
            self._stack.close()
            self._stack = None
            if not self._given:
                self._client = None

    def _release_data(self) -> None:
        with contextlib.suppress(Exception):
            self._client.cancel([self._data_future])
        self._data_future = None

    # ------------------------------------------------------------------ the runs
    def key(self, job: Job) -> str:
        return job.key if job.key is not None else run_key(job.spec, self.sha, job.band_hz)

    def _finish(self, i: int, job: Job, key: str, record: dict, ran: bool) -> dict:
        record["key"] = key
        record.setdefault("params", job.spec)
        record["system_sha256"] = self.sha
        if ran and self.cache is not None:  # as the cache holds it: the same table after
            from cosim.engine.results import strict_json
            series = record.pop("series", None)
            record = strict_json(record)
            self.cache.put(record)
            if series is not None:
                record["series"] = series
        self.records[i] = record
        return record

    def run(self, jobs: Sequence[Job], on_record: Optional[Callable] = None,
            progress: Optional[bool] = False, desc: str = "runs", done_before: int = 0,
            failed_before: int = 0) -> List[dict]:
        """Run ``jobs``; returns their records in the jobs' order.

        ``on_record(job, record)`` is called as each record arrives (in completion order on
        dask); it may take things out of the record (a long series it has reduced).
        ``progress``: a bar over the runs (None: on an interactive terminal), counting
        ``done_before`` runs done already, ``failed_before`` of them failed."""
        jobs = [Job(normalise_spec(j.spec), tuple(j.record), j.key, j.band_hz) for j in jobs]
        self.records = {}
        bar = progress_bar(done_before + len(jobs), done_before, progress, desc)
        failed = failed_before

        def done(i, job, key, record, ran):
            nonlocal failed
            record = self._finish(i, job, key, record, ran)
            if on_record is not None:
                on_record(job, record)
            if bar is not None:
                bar.update(1)
                if record.get("status") != "ok":
                    failed += 1
                    bar.set_postfix(failed=failed)

        try:
            if self.in_process:
                self._run_here(jobs, done)
            else:
                if self._client is None:
                    raise RuntimeError("a dask batch runs inside its with block")
                self._run_on_dask(jobs, done, desc)
        finally:
            if bar is not None:
                bar.close()
        return [self.records[i] for i in range(len(jobs))]

    def _run_here(self, jobs: List[Job], done) -> None:
        catch = self.errors == "record"
        for i, job in enumerate(jobs):
            check_signals("between two runs")
            self.n_submitted += 1
            record = run_one(job.spec, self.system, job.record, catch=catch,
                             band_hz=job.band_hz)
            record["worker"] = "local"
            done(i, job, self.key(job), record, True)

    def _run_on_dask(self, jobs: List[Job], done, desc: str) -> None:
        """The sliding window. A run whose task itself failed (a worker died, the package
        is missing on a worker) is recorded as failed but not cached, so that it is tried
        again next time. A signal noted meanwhile (`cosim.engine.lifecycle.pending_signal`)
        raises `cosim.errors.Interrupted` between two completions; the runs not done
        are cancelled."""
        from distributed import as_completed

        client = self._client
        token = uuid.uuid4().hex[:8]
        n_threads = max(1, sum(client.nthreads().values()))
        window = max(2 * n_threads, 8)
        pending = iter(enumerate(jobs))
        running = {}
        ac = as_completed(loop=client.loop)

        def submit_next() -> bool:
            item = next(pending, None)
            if item is None:
                return False
            i, job = item
            key = self.key(job)
            extra = () if job.band_hz is None else (job.band_hz,)
            fut = client.submit(task, job.spec, self._data_future, self.sha, job.record,
                                *extra, key=f"mrsc-run-{key}-{token}-{i}", pure=False)
            running[fut.key] = (i, job, key)
            ac.add(fut)
            self.n_submitted += 1
            return True

        try:
            check_signals("while the cluster started")
            for _ in range(window):
                if not submit_next():
                    break
            while not ac.is_empty():
                check_signals(f"during the {desc}")
                if not ac.has_ready():
                    _time.sleep(POLL_S)
                    continue
                fut = next(ac)
                i, job, key = running.pop(fut.key)
                if fut.status == "finished":
                    record, ran = fut.result(), True
                else:
                    exc = fut.exception()
                    record = {"params": job.spec, "status": "failed", "metrics": {},
                              "error": f"{type(exc).__name__}: {exc} (the task failed; "
                                       "not cached)", "wall_time_s": None, "worker": None}
                    ran = False
                fut.release()
                done(i, job, key, record, ran)
                submit_next()
        finally:
            for fut in list(ac.futures):
                with contextlib.suppress(Exception):
                    fut.cancel()

    def warm_up(self, spec: dict) -> None:
        """One run of ``spec`` on every worker (each worker's first load of the FMUs), so
        that a timed batch after it counts neither the cluster's start nor that; on an
        existing cluster at least one worker is awaited. RuntimeError if a run fails."""
        spec = normalise_spec(spec)
        if self.in_process:
            records = [run_one(spec, self.system)]
        else:
            client = self._client
            client.wait_for_workers(1 if self.scheduler or self._given
                                    else self.workers or default_workers())
            records = client.gather([
                client.submit(task, spec, self._data_future, self.sha, (), workers=[w],
                              pure=False, allow_other_workers=False)
                for w in client.nthreads()])
        for rec in records:
            if rec["status"] != "ok":
                raise RuntimeError(f"the warm-up run failed: {rec['error']}")


def run_batch(jobs: Sequence[Job], system, **options) -> List[dict]:
    """`Batch` ``(system, **options)``: open it, run ``jobs``, close it; the records."""
    run_options = {k: options.pop(k) for k in ("on_record", "progress", "desc")
                   if k in options}
    with Batch(system, **options) as batch:
        return batch.run(jobs, **run_options)
