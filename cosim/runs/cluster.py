"""The dask cluster of a batch (`cosim.runs.batch`): a `distributed.LocalCluster` of one
single-threaded worker process per core by default (pythonfmu FMUs embed the host's
interpreter, so processes, not threads), or an existing cluster by its scheduler address
(``tcp://host:8786``). Workers need only this package installed, no shared file system.

`check_workers` is the one check of a worker count (1 .. `max_workers`); a Ctrl-C at the
terminal reaches only the process that leads the cluster (`dask_setup`), which cancels
the runs and closes the cluster in order; everything the workers write is in one
temporary folder, removed when the cluster closes.
"""
from __future__ import annotations

import contextlib
import logging
import os
import re
import shutil
from typing import Optional

import numpy as np

from cosim.errors import UsageError

__all__ = ["default_workers", "max_workers", "check_workers", "check_scheduler", "open_client", "dask_setup"]


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def max_workers() -> int:
    """The largest local cluster: 4 worker processes per core, at least 32."""
    return max(32, 4 * default_workers())


def check_workers(workers) -> Optional[int]:
    """``workers`` as an int (None stays None: one per core); ``ValueError`` naming the
    allowed range and the value for anything else (0, -1, 2.5, True, 10 000)."""
    if workers is None:
        return None
    if isinstance(workers, np.integer):
        workers = int(workers)
    if isinstance(workers, bool) or not isinstance(workers, int) \
            or not 1 <= workers <= max_workers():
        raise UsageError(f"workers (--workers) must be a whole number from 1 to "
                         f"{max_workers()} (one process each; this machine has "
                         f"{default_workers()} cores) but was {workers!r}")
    return workers


@contextlib.contextmanager
def _workers_spared_sigint():
    """While the worker processes start: SIGINT blocked in this thread. The threads that
    start the workers are made meanwhile and inherit the signal mask, and so do the worker
    processes, which then ignore SIGINT for good (`dask_setup`): a Ctrl-C at the terminal
    (sent to the whole process group) interrupts only the sweep's own process, which cancels
    the runs and closes the cluster in order. A SIGINT that comes meanwhile stays pending
    and is delivered when the block ends (ignoring it instead, SIG_IGN, would lose it).
    multiprocessing's resource tracker unblocks SIGINT when it starts, so it is started
    first."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread() \
            or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    with contextlib.suppress(Exception):
        from multiprocessing import resource_tracker
        resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def dask_setup(worker=None) -> None:
    """Worker preload of the local cluster (``preload=["cosim.runs.cluster"]``): the worker
    process ignores SIGINT (see `_workers_spared_sigint`); SIGTERM still ends it."""
    import signal
    with contextlib.suppress(ValueError, AttributeError):  # not the main thread; not POSIX
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


_SCHEDULER = re.compile(r"^(?:(?P<scheme>tcp|tls|ws|wss|ucx)://)?"
                        r"(?P<host>[A-Za-z0-9](?:[A-Za-z0-9._-]*[A-Za-z0-9])?|\[[0-9A-Fa-f:.]+\])"
                        r":(?P<port>\d{1,5})$")


def check_scheduler(address) -> Optional[str]:
    """``address`` of a dask scheduler as given (None stays None: a local cluster), if it
    has the form ``[tcp|tls|ws|wss|ucx://]host:port`` with a port from 1 to 65535 (or is
    dask's ``inproc://`` address of a scheduler in this process); else
    a `UsageError` naming the form and the value, at once (dask would try to connect for
    its whole timeout, 60 s by default, before saying the address is wrong)."""
    if address is None:
        return None
    if isinstance(address, str) and address.startswith("inproc://") and address[9:]:
        return address  # a scheduler in this process (dask's own address for it)
    match = _SCHEDULER.match(address) if isinstance(address, str) else None
    if match is None or not 1 <= int(match.group("port")) <= 65535:
        raise UsageError(f"scheduler (--scheduler) must be a dask scheduler's address "
                         f"[tcp://]host:port (port 1 to 65535), such as "
                         f"tcp://scheduler-host:8786, but was {address!r}")
    return address


@contextlib.contextmanager
def open_client(workers: Optional[int] = None, scheduler: Optional[str] = None):
    """A dask client: on an existing cluster (``scheduler`` address), else on a new
    `LocalCluster` of ``workers`` single-threaded processes (default: one per core) on
    the loopback address, its HTTP server on a free port, everything the workers write (their local folders, the runs' temporary
    folders) in one temporary folder that is removed when the block ends, also after an
    error or a KeyboardInterrupt."""
    from cosim.errors import import_extra
    import_extra("distributed", "dask", "a Dask cluster (mr-cosim sweep, inverse, bench)")
    from distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, set_as_default=False)
        try:
            yield client
        finally:
            client.close()
        return
    n = default_workers() if workers is None else check_workers(workers)
    import dask
    from cosim.engine.lifecycle import make_temporary_directory
    tmp = str(make_temporary_directory("sweep"))
    cluster = client = None
    config = dask.config.set({"temporary-directory": tmp})  # the scheduler's scratch space
    try:
        # silence_logs: only CRITICAL from the cluster's processes. A run that fails is a
        # record and a worker that dies a KilledWorker here, so nothing a user needs is
        # lost; what is silenced is the traceback a worker logs (at ERROR) when its
        # heartbeat meets a scheduler that is closing (dask/distributed#9032), which a
        # stop by SIGINT or SIGTERM would otherwise print
        with _workers_spared_sigint():  # Ctrl-C reaches only this process
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                   local_directory=tmp, preload=["cosim.runs.cluster"],
                                   env={"TMPDIR": tmp}, silence_logs=logging.CRITICAL)
        client = Client(cluster, set_as_default=False)
        yield client
    finally:
        with contextlib.suppress(Exception):
            if client is not None:
                client.close()
        with contextlib.suppress(Exception):
            if cluster is not None:
                cluster.close()
        config.__exit__(None, None, None)
        shutil.rmtree(tmp, ignore_errors=True)


