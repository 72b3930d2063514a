"""What the checker records: a check's result (its name, status, severity, reference, message,
seconds), a file's entry, the collector `Checks` of one file (`cosim.errors.ToolError`: the checker's
own failure. One reason to change: the shape of a result in the report.
"""
from __future__ import annotations

import time
from typing import Callable, Iterable, List, Tuple

from cosim.validation.catalogue import FMU_OF_SSP, SEVERITIES


# UsageError (cosim.errors): bad command-line input, a missing path, one that is neither
# an FMU nor an SSP, an option out of range, an output that cannot be written (exit code 2).


def check_result(kind: str, name: str, status: str, message: str, seconds: float = 0.0) -> dict:
    """One check's result, with its severity and reference from the catalogue (an SSP's
    check ``FMU <path>``: `FMU_OF_SSP`)."""
    severity, reference = (SEVERITIES[kind].get(name) or FMU_OF_SSP)
    return {"name": name, "status": status, "severity": severity, "reference": reference,
            "message": message, "seconds": round(seconds, 6)}


def _counts(checks: List[dict]) -> Tuple[int, int]:
    errors = sum(c["status"] == "fail" and c["severity"] == "error" for c in checks)
    warnings = sum(c["status"] == "fail" and c["severity"] == "warning" for c in checks)
    return errors, warnings


def file_entry(path: str, kind: str, checks: List[dict], strict: bool, **extra) -> dict:
    """A file's entry in the report: its checks, the failed errors and warnings, and
    whether it passed (``strict``: a failed warning fails it too)."""
    errors, warnings = _counts(checks)
    return {"path": path, "kind": kind, "passed": not errors and not (strict and warnings),
            "errors": errors, "warnings": warnings, "checks": checks, **extra}


def listing(problems: List[str], limit: int = 25) -> str:
    """Problems as a message: how many, then one per line (at most ``limit``)."""
    n = len(problems)
    head = f"{n} problem{'s' if n != 1 else ''}:"
    shown = problems[:limit]
    more = [f"... and {n - limit} more"] if n > limit else []
    return "\n".join([head] + shown + more)


class Checks:
    """Collects the checks of one file, in order, timing each."""

    def __init__(self, kind: str):
        self.kind = kind
        self.items: List[dict] = []

    def add(self, name: str, status: str, message: str, seconds: float = 0.0) -> dict:
        c = check_result(self.kind, name, status, message, seconds)
        self.items.append(c)
        return c

    def run(self, name: str, fn: Callable[[], Tuple[List[str], str]]) -> dict:
        """``fn`` returns (problems, message when there are none); problems fail the check.
        An exception in a check is a failure that names it (a checker bug, or a file that
        breaks an assumption)."""
        t = time.perf_counter()
        try:
            problems, ok = fn()
        except Exception as e:  # a finding, not a crash of the checker
            problems, ok = [f"the check itself failed: {type(e).__name__}: {e}"], ""
        seconds = time.perf_counter() - t
        if problems:
            return self.add(name, "fail", listing(problems), seconds)
        return self.add(name, "pass", ok, seconds)

    def skip(self, names: Iterable[str], reason: str) -> None:
        for n in names:
            self.add(n, "skip", f"not run: {reason}")
