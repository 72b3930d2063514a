"""The one family of errors mr-suspension-cosim raises on purpose.

- :class:`MrCosimError`: the base class; catch it to catch any of them.
- :class:`UsageError`: bad input, named (the thing, what it accepts, the value), found
  before any work: ``mr-cosim`` exits 2. It is also a ``ValueError``, so code that catches
  ``ValueError`` around a call keeps working. Its kinds: a system description that cannot
  be used (:class:`cosim.engine.system.SystemDescriptionError`), a parameter value
  (:class:`cosim.engine.params.ParameterError`), an archive refused
  (:class:`cosim.engine.archive.ArchiveError`).
- The work failed although the input was good: an FMU failed
  (:class:`cosim.engine.algorithm.CosimError`), the output folder is in use
  (:class:`cosim.engine.lifecycle.OutputFolderBusy`), the C compiler failed
  (:class:`cosim.build.native.CompileError`): ``mr-cosim`` exits 1, as for an
  operating-system error (a full disk).

Anything else that reaches the command line is a bug: exit 70, "internal error".
A stop by SIGINT or SIGTERM is :class:`cosim.engine.lifecycle.Interrupted`, a
``KeyboardInterrupt`` (exit 130 or 143), not an error.
"""
from __future__ import annotations

__all__ = ["MrCosimError", "UsageError"]


class MrCosimError(Exception):
    """Base class of the errors mr-suspension-cosim raises on purpose."""


class UsageError(MrCosimError, ValueError):
    """Bad input, named: the thing, what it accepts and the value."""
