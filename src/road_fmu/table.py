"""The road table of the RoadPlayback FMU: reading ``road.csv`` and looking values up.

Standard library only (the FMU must not need numpy). The file is the format that
``cosim.car.road.RoadProfile.to_csv`` writes: ``# key: value`` comment lines (metadata), the
header ``time,road_FL,road_FR,road_RL,road_RR``, then one row per sample.

Look-up (`RoadTable.value_at`): linear interpolation in time, exactly as
``RoadProfile.sample``; a time within `SNAP` of a sample interval from a sample gives that
sample exactly, so that the rounding of a master's time arithmetic (``t += h``,
nanoseconds converted to seconds) does not perturb the values on the profile's own grid.
"""
from __future__ import annotations

import bisect
import csv
import math

__all__ = ["TRACKS", "SNAP", "RoadTable", "read_table"]

#: Output order: the four tracks.
TRACKS = ("road_FL", "road_FR", "road_RL", "road_RR")
#: Times closer than this fraction of the sample interval to a sample are that sample.
SNAP = 1e-6


class RoadTable:
    """A road profile: strictly increasing ``times`` [s] and one row of four values [m]
    per time; ``meta`` holds the ``# key: value`` lines of the file."""

    def __init__(self, times, rows, meta=None):
        if len(times) < 2 or len(times) != len(rows):
            raise ValueError(f"a road table needs at least 2 rows of (time, 4 tracks); got "
                             f"{len(times)} times and {len(rows)} rows")
        for k in range(1, len(times)):
            if not times[k] > times[k - 1]:
                raise ValueError(f"road table: time must increase strictly but "
                                 f"{times[k]!r} s follows {times[k - 1]!r} s (row {k + 1})")
        self.times = list(times)
        self.rows = [tuple(r) for r in rows]
        self.meta = dict(meta or {})

    @property
    def start(self) -> float:
        return self.times[0]

    @property
    def end(self) -> float:
        return self.times[-1]

    def value_at(self, t: float):
        """The four road displacements at time ``t`` [s] (a tuple).

        Raises ValueError for a time that is not finite or lies outside the table (by more
        than `SNAP` of the first or last sample interval).
        """
        times = self.times
        if not math.isfinite(t):
            raise ValueError(f"road time must be finite but was {t!r}")
        n = len(times)
        first = times[1] - times[0]
        last = times[-1] - times[-2]
        if t <= times[0] + SNAP * first:
            if t < times[0] - SNAP * first:
                raise ValueError(f"t = {t!r} s is before the start of the road profile "
                                 f"({times[0]!r} s)")
            return self.rows[0]
        if t >= times[-1] - SNAP * last:
            if t > times[-1] + SNAP * last:
                raise ValueError(f"t = {t!r} s is after the end of the road profile "
                                 f"({times[-1]!r} s); build the road FMU with a longer "
                                 "profile or stop the run earlier")
            return self.rows[-1]
        i = min(max(bisect.bisect_right(times, t) - 1, 0), n - 2)
        w = (t - times[i]) / (times[i + 1] - times[i])
        if w <= SNAP:
            return self.rows[i]
        if w >= 1.0 - SNAP:
            return self.rows[i + 1]
        a, b = self.rows[i], self.rows[i + 1]
        return tuple(x * (1.0 - w) + y * w for x, y in zip(a, b))


def read_table(path) -> RoadTable:
    """Read ``road.csv`` (see the module docstring); ValueError naming the line if it is
    not in that format."""
    meta = {}
    header = None
    times, rows = [], []
    with open(path, newline="", encoding="utf-8") as f:
        for lineno, line in enumerate(f, start=1):
            text = line.strip()
            if not text:
                continue
            if text.startswith("#"):
                key, colon, value = text[1:].partition(":")
                if colon and header is None:
                    meta[key.strip()] = value.strip()
                continue
            fields = [c.strip() for c in next(csv.reader([text]))]
            if header is None:
                header = fields
                if header[:1] != ["time"] or sorted(header[1:]) != sorted(TRACKS):
                    raise ValueError(f"{path}, line {lineno}: the header must be time and "
                                     f"{', '.join(TRACKS)} but was {fields}")
                order = [header.index(name) for name in TRACKS]
                continue
            if len(fields) != len(header):
                raise ValueError(f"{path}, line {lineno}: {len(fields)} fields but the header "
                                 f"has {len(header)}")
            try:
                values = [float(c) for c in fields]
            except ValueError:
                raise ValueError(f"{path}, line {lineno}: a value is not a number: "
                                 f"{fields}") from None
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"{path}, line {lineno}: a value is not finite: {fields}")
            times.append(values[0])
            rows.append(tuple(values[j] for j in order))
    if header is None:
        raise ValueError(f"{path}: no header line (time,{','.join(TRACKS)})")
    return RoadTable(times, rows, meta)
