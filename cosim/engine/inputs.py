"""Files a command reads as input, decided before they are read: `regular_file`, the one
check that a path names a regular file (not a folder, a device such as ``/dev/zero``, a
pipe such as ``/dev/stdin`` or a socket, whose end is not known before it is read), and
`read_numeric_csv`, the one reader of a table of numbers (``--input``, ``--road-csv``):
streamed in blocks of rows, each block checked against the memory a run may take
(`cosim.engine.limits.max_memory_bytes`) before it is kept, SIGINT and SIGTERM looked at between
blocks, and reading stops at the row that covers the time the run needs (``until``), so a
1 s run reads a second of a file of hours.

Every refusal is a `cosim.errors.UsageError` that names the file (and the line and column),
what is accepted and what was found.

What feeds a system's own input connectors during a run is an `InputSource`;
`TableInputs` is the one here, a table interpolated linearly between its rows (the table
`read_input_csv` reads, or any other). Its one reason to change: how a run's inputs are
read and given.
"""
from __future__ import annotations

import csv
import itertools
import os
import stat
import warnings
from pathlib import Path
from typing import Callable, List, Optional, Protocol, Sequence, Tuple

import numpy as np

from cosim.errors import UsageError

__all__ = ["regular_file", "read_numeric_csv", "read_input_csv", "BLOCK_ROWS", "InputSource",
           "TableInputs"]

#: Rows read, converted and checked at a time: the first block, then twice as many each
#: time up to `BLOCK_ROWS` (a short run reads a few thousand rows of a long file).
FIRST_BLOCK_ROWS = 4096
BLOCK_ROWS = 65536


def regular_file(path, what: str) -> Path:
    """``path`` as a `Path` if it names a regular file (or a link to one); else a
    `UsageError` naming ``what`` (``"--input"``, ``"road CSV file"``) and what it is (or
    that it does not exist)."""
    if not isinstance(path, (str, os.PathLike)):
        raise UsageError(f"{what} must be a file's path (str or os.PathLike) but was {path!r} "
                         f"({type(path).__name__})")
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise UsageError(f"{what} {path} does not exist") from None
    except OSError as exc:
        raise UsageError(f"{what} {path} cannot be read: {exc.strerror}") from None
    if not stat.S_ISREG(mode):
        kind = ("a folder" if stat.S_ISDIR(mode) else "a device" if
                stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a pipe" if stat.S_ISFIFO(mode)
                else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
        raise UsageError(f"{what} {path} cannot be read: it is {kind}, and {what} must be a "
                         "regular file (a device, a pipe or stdin has no end known before it "
                         "is read); save the data to a file and give its path")
    return path


def _open(path: Path, what: str):
    try:
        return path.open(encoding="utf-8-sig", newline="")
    except OSError as exc:
        raise UsageError(f"{what} {path} cannot be read: {exc.strerror}") from None


def _bad_cell(what: str, path: Path, lineno: int, header: Sequence[str], line: str,
              delimiter: str) -> Optional[UsageError]:
    """The first cell of ``line`` that is not a number, or the wrong field count; None if
    the line is a row of numbers."""
    fields = [c.strip() for c in line.rstrip("\r\n").split(delimiter)]
    if len(fields) != len(header):
        return UsageError(f"{what} {path}, line {lineno}: {len(fields)} fields but the header "
                          f"has {len(header)} ({', '.join(header)})")
    for name, cell in zip(header, fields):
        try:
            float(cell)
        except ValueError:
            return UsageError(f"{what} {path}, line {lineno}, column '{name}': non-numeric "
                              f"value {cell!r} (every cell below the header must be a number)")
    return None


def read_numeric_csv(path, what: str, *, header_line: int, header: Sequence[str],
                     until: Optional[Callable[[np.ndarray], bool]] = None,
                     delimiter: str = ",") -> Tuple[np.ndarray, List[int]]:
    """The rows of numbers after line ``header_line`` of ``path`` (blank lines and ``#``
    lines skipped), as an array of ``len(header)`` columns, and the line number of each
    row. ``until(block)``: True once the rows read so far cover what is needed (it sees
    the last block); reading stops there. Between blocks SIGINT and SIGTERM stop the
    reading (`cosim.engine.lifecycle.check_signals`)."""
    from cosim.engine.archive import format_bytes
    from cosim.engine.lifecycle import check_signals
    from cosim.engine.limits import ENV_MAX_MEMORY_BYTES, max_memory_bytes
    path = Path(path)
    limit = max_memory_bytes()
    blocks, lines_of = [], []
    kept = 0
    with _open(path, what) as fh:
        numbered = ((n, line) for n, line in enumerate(fh, start=1)
                    if n > header_line and line.strip() and not line.lstrip().startswith("#"))
        size = FIRST_BLOCK_ROWS
        while True:
            try:
                chunk = list(itertools.islice(numbered, size))
                size = min(2 * size, BLOCK_ROWS)
            except UnicodeDecodeError as exc:
                raise UsageError(f"{what} {path} is not UTF-8 text: {exc}") from None
            if not chunk:
                break
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    block = np.loadtxt([line for _, line in chunk], delimiter=delimiter,
                                       ndmin=2, dtype=float, comments=None)
            except ValueError:
                block = None
            if block is None or block.shape[1] != len(header):
                for lineno, line in chunk:
                    exc = _bad_cell(what, path, lineno, header, line, delimiter)
                    if exc is not None:
                        raise exc
                raise UsageError(f"{what} {path}, lines {chunk[0][0]} to {chunk[-1][0]}: the "
                                 "rows cannot be read as numbers")
            kept += block.nbytes
            if kept > limit:
                raise UsageError(f"{what} {path}: its rows up to line {chunk[-1][0]:,} already "
                                 f"take {format_bytes(kept)} in memory, above the limit of "
                                 f"{format_bytes(limit)} (the environment variable "
                                 f"{ENV_MAX_MEMORY_BYTES} sets it); a shorter run reads "
                                 "fewer rows, or thin the file out")
            blocks.append(block)
            lines_of.extend(n for n, _ in chunk)
            check_signals(f"while {path} was read")
            if until is not None and until(block):
                break
    values = np.concatenate(blocks) if blocks else np.empty((0, len(header)))
    return values, lines_of


def read_input_csv(path, until: Optional[float] = None) -> dict:
    """The table of a system's inputs (``mr-cosim run --input``): a header ``time,name,...``
    (names unique, separated by commas, optionally in double quotes, which may then hold
    commas; read with the `csv` module), then one row of
    numbers per time; ``{"time": array, name: array, ...}`` for
    `TableInputs`. ``until`` [s]: rows after the first one at or past it are
    not read."""
    what = "--input"
    path = regular_file(path, what)
    header, header_line = None, 0
    with _open(path, what) as fh:
        try:
            for header_line, line in enumerate(fh, start=1):
                if line.strip() and not line.lstrip().startswith("#"):
                    header = [c.strip() for c in next(csv.reader([line]))]
                    break
        except UnicodeDecodeError as exc:
            raise UsageError(f"{what} {path} is not UTF-8 text: {exc}") from None
    accepted = ("a header 'time,<input>,...' (comma-separated, each name once), then one row "
                "of numbers per time")
    if header is None:
        raise UsageError(f"{what} {path} is empty; expected {accepted}")
    if len(header) == 1 and (";" in header[0] or "\t" in header[0]):
        sep = "';'" if ";" in header[0] else "tabs"
        raise UsageError(f"{what} {path}, line {header_line}: the columns are separated by "
                         f"{sep}, not commas; expected {accepted}")
    seen = set()
    for name in header:
        if not name:
            raise UsageError(f"{what} {path}, line {header_line}: an empty column name; "
                             f"expected {accepted}")
        if name in seen:
            raise UsageError(f"{what} {path}, line {header_line}: column '{name}' appears "
                             f"twice; expected {accepted}")
        seen.add(name)
    if header[0] != "time":
        raise UsageError(f"{what} {path}, line {header_line}: the first column must be 'time' "
                         f"but was '{header[0]}'; expected {accepted}")
    values, lines_of = read_numeric_csv(
        path, what, header_line=header_line, header=header,
        until=None if until is None else (lambda block: bool(block[-1, 0] >= until)))
    if len(values) < 2:
        raise UsageError(f"{what} {path} has {len(values)} row(s) of numbers but needs at "
                         f"least 2; expected {accepted}")
    return {name: values[:, j] for j, name in enumerate(header)}


class InputSource(Protocol):
    """What feeds a system's own input connectors.

    ``names``: the input connectors it gives values for; ``span``: ``(first, last)`` time
    it covers [s]; ``sample(times)``: the values at ``times`` (inside the span), an array of
    shape ``(len(times), len(names))``; ``describe()``: a JSON-able dict for
    ``summary.json``."""

    names: Sequence[str]
    span: tuple

    def sample(self, times: np.ndarray) -> np.ndarray: ...

    def describe(self) -> dict: ...


class TableInputs:
    """System inputs from a table, linearly interpolated between its rows.

    ``table``: a numpy structured array with a ``time`` field first (what
    ``fmpy.simulate_fmu`` takes as ``input`` and ``fmpy.util.read_csv`` returns), or a dict
    ``{"time": t, name: values, ...}``; times strictly increasing."""

    def __init__(self, table, source: str = "table"):
        if isinstance(table, np.ndarray) and table.dtype.names:
            names = list(table.dtype.names)
            columns = {n: np.asarray(table[n], dtype=float) for n in names}
        else:
            columns = {str(k): np.asarray(v, dtype=float) for k, v in dict(table).items()}
            names = list(columns)
        if not names or names[0] != "time":
            raise UsageError(f"input table: the first column must be 'time' but the columns "
                             f"are {names}")
        self.time = columns.pop("time")
        if self.time.ndim != 1 or len(self.time) < 2 or not np.all(np.isfinite(self.time)) \
                or np.any(np.diff(self.time) <= 0):
            raise UsageError("input table: time must hold at least two finite, strictly "
                             "increasing values")
        for name, values in columns.items():
            if values.shape != self.time.shape or not np.all(np.isfinite(values)):
                raise UsageError(f"input table: column {name!r} must hold {len(self.time)} "
                                 "finite values, one per time")
        self.names = tuple(columns)
        self._values = np.column_stack([columns[n] for n in self.names]) if self.names \
            else np.empty((len(self.time), 0))
        self.span = (float(self.time[0]), float(self.time[-1]))
        self.source = source

    def sample(self, times: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(times, self.time, self._values[:, j])
                                for j in range(len(self.names))]) if self.names \
            else np.empty((len(times), 0))

    def describe(self) -> dict:
        return {"source": self.source, "names": list(self.names),
                "span_s": [self.span[0], self.span[1]]}
