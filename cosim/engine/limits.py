"""What a run may take before it starts: the memory of rows kept in memory
(`max_memory_bytes`, ``MRSC_MAX_MEMORY_BYTES``) and the disk of its CSV (`check_room`).
Its one reason to change: the limits on a run's resources.

The readers of long inputs (`cosim.engine.inputs`, the car's road) hold themselves to the
same memory limit.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from cosim.errors import UsageError

__all__ = ["ENV_MAX_MEMORY_BYTES", "CSV_BYTES_PER_VALUE", "max_memory_bytes", "check_room"]

ENV_MAX_MEMORY_BYTES = "MRSC_MAX_MEMORY_BYTES"


#: The size of a value in timeseries.csv (``%.10g`` and a separator): 12.2 bytes measured on
#: the default recording, at most 18.
CSV_BYTES_PER_VALUE = 12


def max_memory_bytes() -> int:
    """What the rows of an in-memory run may take: ``MRSC_MAX_MEMORY_BYTES`` (``8G``,
    ``500M``, bytes), else 4 GiB or half the machine's memory, whichever is less."""
    from cosim.engine.archive import read_size
    default = 4 * 1024 ** 3
    try:
        default = min(default, os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2)
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        pass
    return read_size(ENV_MAX_MEMORY_BYTES, default)


def check_room(n_rows: int, n_columns: int, out_dir=None, interval: float = 0.0) -> None:
    """Refuse, before anything is allocated, a run whose recorded rows would not fit: in
    memory (no ``out_dir``: ``n_rows * n_columns * 8`` bytes against `max_memory_bytes`)
    or on the disk of ``out_dir`` (the CSV's estimated size against its free space). The
    ``ValueError`` names the figure, the limit and what helps."""
    from cosim.engine.archive import format_bytes
    helps = (f"record less: a longer output interval (output_interval, --output-interval; "
             f"now {interval:g} s), fewer recorded signals (record, --record), or a shorter "
             "duration")
    what = f"{n_rows:,} rows of {n_columns} columns"
    if out_dir is None:
        need, limit = n_rows * n_columns * 8, max_memory_bytes()
        if need > limit:
            raise UsageError(f"the run would keep {what} in memory, {format_bytes(need)}, "
                             f"above the limit of {format_bytes(limit)} (the environment "
                             f"variable {ENV_MAX_MEMORY_BYTES} sets it); {helps}; or give "
                             "an out_dir, so that the rows go to a CSV file as the run goes")
        return
    need = n_rows * n_columns * CSV_BYTES_PER_VALUE
    try:
        free = shutil.disk_usage(out_dir).free
    except OSError:
        return  # the folder's own error comes when the CSV is opened
    if need > free:
        raise UsageError(f"the run would write about {format_bytes(need)} to "
                         f"{Path(out_dir) / 'timeseries.csv'} ({what}, about "
                         f"{CSV_BYTES_PER_VALUE} bytes a value) but {out_dir} has "
                         f"{format_bytes(free)} free; {helps}; or free space or choose "
                         "another folder")
