"""The one family of errors mr-suspension-cosim raises on purpose: every class of it is here.

- :class:`MrCosimError`: the base class; catch it to catch any of them.
- :class:`UsageError`: bad input, named (the thing, what it accepts, the value), found
  before any work: ``mr-cosim`` exits 2. It is also a ``ValueError``, so code that catches
  ``ValueError`` around a call keeps working. Its kinds: a system description that cannot
  be used (:class:`SystemDescriptionError`), a parameter value (:class:`ParameterError`),
  an archive refused (:class:`ArchiveError`, :class:`CorruptArchiveError`), an output
  folder that cannot be used as it is (:class:`OutputFolderRefused`), an optional
  dependency that is not installed (:class:`MissingExtra`, from `import_extra`: it names the
  extra to install).
- The work failed although the input was good: an FMU failed (:class:`CosimError`; a run
  that left the physical range, :class:`Diverged`), the output folder is in use
  (:class:`OutputFolderBusy`), the C compiler failed (:class:`CompileError`), the checker
  itself failed (:class:`ToolError`): ``mr-cosim`` exits 1, as for an operating-system
  error (a full disk).

Anything else that reaches the command line is a bug: exit 70, "internal error".
Not errors: a stop by SIGINT or SIGTERM is :class:`Interrupted`, a ``KeyboardInterrupt``
(exit 130 or 143); an FMU that ends the simulation itself is :class:`Terminated` (the run
ends there).
"""
from __future__ import annotations

import importlib
import signal
import zipfile
from pathlib import Path
from typing import Iterable, Optional

__all__ = ["MrCosimError", "UsageError", "ParameterError", "SystemDescriptionError",
           "ArchiveError", "CorruptArchiveError", "OutputFolderRefused", "MissingExtra",
           "import_extra", "DISTRIBUTION", "CosimError",
           "Diverged", "OutputFolderBusy", "CompileError", "ToolError", "Interrupted",
           "Terminated", "STATUS_NAMES"]

#: The names of the FMI 2.0 statuses, by value: what a :class:`CosimError` says
STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")


#: The distribution's name on the package index: what ``pip install`` takes
DISTRIBUTION = "mr-suspension-cosim"


class MrCosimError(Exception):
    """Base class of the errors mr-suspension-cosim raises on purpose."""


class UsageError(MrCosimError, ValueError):
    """Bad input, named: the thing, what it accepts and the value."""


# ----------------------------------------------------------------------------- bad input

class ParameterError(UsageError):
    """A value that the variable does not accept."""


class SystemDescriptionError(UsageError):
    """A system description that cannot be used; ``problems`` lists every reason.

    The message names the file and gives one problem per line.
    """

    def __init__(self, path, problems: Iterable):
        self.path = None if path is None else Path(path)
        self.problems = list(problems)
        n = len(self.problems)
        head = f"{self.path}: " if self.path is not None else ""
        lines = [f"{head}{n} problem{'s' if n != 1 else ''} in the system description:"]
        lines += [f"  {p}" for p in self.problems]
        super().__init__("\n".join(lines))


class ArchiveError(UsageError):
    """An archive that is refused: ``label`` names the file, ``reason`` says why."""

    def __init__(self, label: str, reason: str):
        self.label = str(label)
        self.reason = reason
        super().__init__(f"{self.label}: {reason}")


class CorruptArchiveError(ArchiveError, zipfile.BadZipFile):
    """Not a zip archive, or a truncated or corrupt one (also a ``zipfile.BadZipFile``)."""


class OutputFolderRefused(UsageError):
    """The output folder cannot be used as it is (its lock file is a link, a folder...)."""


class MissingExtra(UsageError, ImportError):
    """An optional dependency that is not installed; the message names the extra of
    pyproject.toml that installs it. Also an ``ImportError``, for code that catches that."""

    def __init__(self, module: str, extra: str, needed_by: str, reason: str = ""):
        self.module, self.extra, self.needed_by = module, extra, needed_by
        #: The command that installs what is missing
        self.install = f'pip install "{DISTRIBUTION}[{extra}]"'
        super().__init__(f"{needed_by} needs {module}, which is not installed"
                         f"{f' ({reason})' if reason else ''}: {self.install}")


def import_extra(module: str, extra: str, needed_by: str):
    """``module`` imported, or `MissingExtra` naming ``extra`` (the pyproject.toml extra
    that installs it) and ``needed_by`` (the command or function that needs it)."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        missing = getattr(exc, "name", None)
        reason = "" if missing in (None, module) else f"its dependency {missing} is missing"
        raise MissingExtra(module, extra, needed_by, reason) from None


# ----------------------------------------------------------------------------- failed work

class CosimError(MrCosimError, RuntimeError):
    """An FMU call failed; the message names the instance, the function, the time and the
    FMU's own log text."""

    def __init__(self, instance: str, function: str, status: int, time: float, log_text: str):
        self.instance, self.function, self.status, self.time = instance, function, status, time
        self.log_text = log_text
        name = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"status {status}"
        text = f"{instance}: {function} failed with status {name} at t={time:.6g} s"
        super().__init__(f"{text}: {log_text}" if log_text else text)


class Diverged(CosimError):
    """The run's values left the physical range (`cosim.engine.results.divergence`);
    ``result`` holds what was recorded, every series and the metrics that could be
    computed."""

    def __init__(self, message: str, time: Optional[float] = None):
        RuntimeError.__init__(self, message)  # no FMU call failed: none of CosimError's
        self.instance = self.function = self.status = None
        self.time, self.log_text = time, ""


class OutputFolderBusy(MrCosimError, RuntimeError):
    """Another process holds the output folder."""


class CompileError(MrCosimError, RuntimeError):
    """The C compiler failed; the message holds its output."""


class ToolError(MrCosimError, RuntimeError):
    """The checker itself failed while it ran (a temporary folder it cannot make, a report
    it cannot write): exit code 3, never an FMU's error."""


# ----------------------------------------------------------------------------- not errors

class Interrupted(KeyboardInterrupt):
    """Work stopped by SIGINT or SIGTERM at a point where it could stop cleanly.

    ``signal``: the signal's number; ``time``: the simulated time reached [s] (None where it
    does not apply); ``result``: what was computed up to there (a ``RunResult`` for a run),
    or None.
    """

    def __init__(self, signum: int, where: str = "", time: Optional[float] = None):
        self.signal = int(signum)
        self.time = time
        self.result = None
        name = signal.Signals(signum).name
        super().__init__(f"interrupted by {name}" + (f" {where}" if where else ""))

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signal).name


class Terminated(Exception):
    """An FMU ended the simulation itself: its fmi2DoStep returned fmi2Discard and
    ``fmi2GetBooleanStatus(fmi2Terminated)`` says true (FMI 2.0 §4.2.3). Not an error: the
    run ends at ``time``, the last communication point every slave completed."""

    def __init__(self, instance: str, time: float, last_successful: float | None = None):
        self.instance, self.time, self.last_successful = instance, time, last_successful
        super().__init__(f"{instance} ended the simulation at t={time:.6g} s (fmi2DoStep "
                         "returned fmi2Discard and fmi2Terminated is true)")
