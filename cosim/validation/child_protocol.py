"""The child's protocol: one JSON object per line on the child's original standard output::

    {"group": "lifecycle"}                                    a group starts
    {"start": "simulation"}                                   a check starts
    {"doing": "fmi2DoStep(t=0.003, h=0.001) on validate_a"}   what it is doing (for a crash)
    {"result": "simulation", "status": "pass", "message": "...", "returned": "fmi2OK"}
    {"logger": "..."}       a log message that breaks a rule of FMI 2.0.4 §2.1.5
    {"logged": 12}          messages checked in the group that just ended
    {"tool_error": "..."}   the checker itself failed (an output CSV it cannot write): not
                            the FMU's doing; the parent exits 3
    {"group_done": "lifecycle"}
    {"fatal": "simulation"} an FMI call returned fmi2Fatal: no FMI function may be called
                            again in this process (FMI 2.0.4 §2.1.3); the child stops, the
                            parent starts a new one for the groups that remain
    {"done": true}

``returned`` (probes only) is the status the probed call returned. Whatever the FMU itself
writes to standard output goes to standard error instead (file descriptor 1 is redirected
once the protocol stream is set up, `open_stream`). One reason to change: the protocol.
"""
from __future__ import annotations

import json
import os
import sys


_out = None  # the protocol stream (the original stdout)


def emit(obj) -> None:
    """One event of the protocol, written and flushed at once."""
    _out.write(json.dumps(obj) + "\n")
    _out.flush()


def open_stream() -> None:
    """Keep the original standard output for the protocol; whatever else writes to it (the
    FMU's prints) goes to standard error from now on."""
    global _out
    _out = os.fdopen(os.dup(1), "w", buffering=1, encoding="utf-8")
    os.dup2(2, 1)
    sys.stdout = sys.stderr


def flush_stream() -> None:
    """Write out what the protocol stream holds (the child ends with ``os._exit``)."""
    _out.flush()


_reported_logger: set = set()


def report_logger(problem: str) -> None:
    """Say once per process that a log message broke a rule (FMI 2.0.4 §2.1.5)."""
    if problem not in _reported_logger and len(_reported_logger) < 20:
        _reported_logger.add(problem)
        emit({"logger": problem})
