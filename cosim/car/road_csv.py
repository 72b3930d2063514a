"""Measured road profiles from CSV: `read_road_csv`.

The format, its metadata comments and the accepted column sets are in `read_road_csv`'s
docstring; the result is a `cosim.car.road.RoadProfile`, which writes the same format back
(`RoadProfile.to_csv`).
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Optional

import numpy as np

from cosim.car.constants import TRACK_COLUMNS
from cosim.errors import UsageError
from cosim.car.road import (DEFAULT_WHEELBASE, KMH_PER_MPS, SIDE_COLUMNS, PathLike, RoadProfile,
                            delayed_track)
from cosim.engine.params import positive

__all__ = ["read_road_csv"]

_ACCEPTED = (
    "a header with 'time' [s] or 'distance' [m], plus either the four tracks "
    "road_FL, road_FR, road_RL, road_RR [m] or the two tracks road_left, road_right [m]"
)


def _meta_value(key: str, text: str, where: str):
    if text == "None":
        return None
    try:
        if key == "speed [m/s]":
            return float(text)
        if key == "seed":
            return int(text)
    except ValueError:
        raise UsageError(f"{where}: metadata '{key}' has an unreadable value {text!r}") from None
    return text


def read_road_csv(
    path: PathLike, speed_kmh: Optional[float] = None, wheelbase: float = DEFAULT_WHEELBASE,
    until: Optional[float] = None,
) -> RoadProfile:
    """Read a measured (or previously written) road profile from CSV.

    Format: optional ``#`` comment lines, a header line (required), then numeric rows.
    Accepted column sets (any order; no other columns):

    * ``time`` [s] (must start at 0 and increase strictly) **or** ``distance`` [m] (must
      increase strictly; converted to t = (distance - distance[0]) / v, so the vehicle is at
      the first point at t = 0; `speed_kmh` required);
    * the four tracks ``road_FL, road_FR, road_RL, road_RR`` [m] **or** the two tracks
      ``road_left, road_right`` [m]; with two tracks the rear wheels run on them delayed by
      wheelbase / v (first value held before the delay, as in `generate_road`); `speed_kmh`
      required.

    The metadata ``road_class``, ``speed [m/s]``, ``seed``, ``mode``, ``source`` come from
    the side file ``<path>.json`` that `RoadProfile.to_csv` writes beside the table (FMI
    cross-check CSV, which fmpy reads too), or from comment lines ``# road_class: ...``,
    ``# speed [m/s]: ...`` ... above the header (the files written before, and
    ``to_csv(comments=True)``); comments win over the side file.  So
    ``read_road_csv(profile.to_csv(p))`` gives the same profile; an explicit `speed_kmh`
    takes precedence over the metadata speed.  Measured tracks are used as they are: no
    q(0) = 0 is imposed.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.
    speed_kmh : float, optional  [km/h]
        Vehicle speed, > 0; required for a distance column or two tracks.
    wheelbase : float  [m]
        Front-to-rear axle distance for two-track files, > 0.
    until : float, optional  [s]
        The time the road must cover: the rows after the first one at or past it are not
        read (a 1 s run reads a second of a file of hours). None reads every row.

    The file must be a regular file (`cosim.engine.inputs.regular_file`: not a device, pipe
    or stdin); it is read in blocks of rows (`cosim.engine.inputs.read_numeric_csv`), each
    checked against the memory a run may take (``MRSC_MAX_MEMORY_BYTES``) before it is
    kept, and SIGINT or SIGTERM stops the reading between blocks.

    Returns
    -------
    RoadProfile

    Raises
    ------
    ValueError
        Naming the file, the line and/or column, and the problem.
    """
    from cosim.engine.inputs import regular_file
    path = regular_file(path, "road CSV file")
    name = str(path)
    if speed_kmh is not None:
        speed_kmh = positive("speed_kmh", speed_kmh, "km/h")
    wheelbase = positive("wheelbase", wheelbase, "m")
    if until is not None:
        until = positive("until", until, "s")
    meta, header, header_line = _read_head(path, name)
    meta = {**_read_sidecar(path), **meta}
    if meta.get("speed [m/s]") is not None:
        try:
            positive("speed [m/s]", meta["speed [m/s]"], "m/s")
        except UsageError:
            raise UsageError(f"{name}, {meta['speed line']}: metadata 'speed [m/s]' must "
                             f"be a finite number > 0 m/s (or None) but was "
                             f"{meta['speed [m/s]']!r}") from None

    if header is None:
        raise UsageError(f"road CSV file {name} is empty (no header line); expected {_ACCEPTED}")
    if all(_is_number(c) for c in header):
        raise UsageError(
            f"{name}, line {header_line}: header line required but found numbers {header}; "
            f"expected {_ACCEPTED}"
        )
    columns = {}
    for j, col in enumerate(header):
        if col in columns:
            raise UsageError(f"{name}, line {header_line}: column '{col}' appears twice")
        columns[col] = j
    known = {"time", "distance", *TRACK_COLUMNS, *SIDE_COLUMNS}
    unknown = [c for c in header if c not in known]
    if unknown:
        raise UsageError(
            f"{name}, line {header_line}: unknown column(s) {unknown}; expected {_ACCEPTED}"
        )
    abscissas = [c for c in ("time", "distance") if c in columns]
    if len(abscissas) != 1:
        problem = "both 'time' and 'distance'" if abscissas else "no 'time' or 'distance' column"
        raise UsageError(f"{name}, line {header_line}: {problem}; expected {_ACCEPTED}")
    has_four = any(c in columns for c in TRACK_COLUMNS)
    has_two = any(c in columns for c in SIDE_COLUMNS)
    wanted = TRACK_COLUMNS if has_four and not has_two else SIDE_COLUMNS
    missing = [c for c in wanted if c not in columns]
    if (has_four and has_two) or not (has_four or has_two) or missing:
        detail = f"missing {missing}" if (has_four != has_two) else "mixed or no track columns"
        raise UsageError(
            f"{name}, line {header_line}: track columns {detail} (found {header}); "
            f"expected {_ACCEPTED}"
        )
    abscissa = abscissas[0]
    needs_speed = [why for why, cond in (
        ("a 'distance' column", abscissa == "distance"),
        ("two tracks road_left, road_right", wanted == SIDE_COLUMNS),
    ) if cond]
    if needs_speed and speed_kmh is None:
        raise UsageError(
            f"road CSV file {name} has {' and '.join(needs_speed)}: speed_kmh [km/h] is required "
            "but was not given"
        )

    values, lines_of = _read_values(path, name, header, header_line, columns[abscissa],
                                    abscissa, until, speed_kmh)
    if len(values) < 2:
        raise UsageError(f"road CSV file {name} has {len(values)} data row(s) but needs at "
                         "least 2")
    bad = ~np.isfinite(values)
    if bad.any():
        r, j = (int(i) for i in np.argwhere(bad)[0])
        lineno, line = _row(path, lines_of[r])
        cell = [c.strip() for c in next(csv.reader([line]))][j]
        raise UsageError(
            f"{name}, line {lineno}, column '{header[j]}': value {cell!r} is not finite"
        )

    x = values[:, columns[abscissa]]
    steps = np.diff(x)
    if np.any(steps <= 0.0):
        r = int(np.flatnonzero(steps <= 0.0)[0]) + 1
        raise UsageError(
            f"{name}, line {lines_of[r]}, column '{abscissa}': "
            f"{abscissa} must increase strictly but {float(x[r])!r} follows {float(x[r - 1])!r}"
        )
    if speed_kmh is not None:
        speed = speed_kmh / KMH_PER_MPS
    else:
        speed = meta.get("speed [m/s]")

    if abscissa == "time":
        if x[0] != 0.0:
            raise UsageError(
                f"{name}, line {lines_of[0]}, column 'time': time must "
                f"start at 0 s but starts at {float(x[0])!r} s"
            )
        time = x.copy()
    else:
        time = (x - x[0]) / speed  # t = (d - d0) / v

    if wanted == TRACK_COLUMNS:
        tracks = values[:, [columns[c] for c in TRACK_COLUMNS]]
        mode = meta.get("mode") or "measured"
    else:
        left = values[:, columns["road_left"]]
        right = values[:, columns["road_right"]]
        delay = wheelbase / speed  # [s]
        tracks = np.column_stack(
            (left, right, delayed_track(time, left, delay), delayed_track(time, right, delay))
        )
        mode = "delayed"
    source = meta.get("source") or f"measured profile from CSV file {name}"
    try:
        return RoadProfile(
            time=time, tracks=tracks, road_class=meta.get("road_class"), speed=speed,
            seed=meta.get("seed"), mode=mode, source=source,
        )
    except ValueError as exc:
        raise UsageError(f"road CSV file {name}: {exc}") from None


def _open_text(path: Path, name: str):
    try:
        return path.open(encoding="utf-8-sig", newline="")
    except FileNotFoundError:
        raise UsageError(f"road CSV file {name} does not exist") from None
    except OSError as exc:
        raise UsageError(f"road CSV file {name} cannot be read: {exc}") from None


_META_KEYS = ("road_class", "speed [m/s]", "seed", "mode", "source")


def _read_sidecar(path: Path) -> dict:
    """The metadata of the side file ``<path>.json`` (`cosim.car.road.sidecar_path`), {} if
    there is none."""
    import json

    from cosim.car.road import sidecar_path
    side = sidecar_path(path)
    if not side.is_file():
        return {}
    try:
        data = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise UsageError(f"road CSV side file {side} cannot be read as JSON: {exc}; remove "
                         "it or write the road again") from None
    if not isinstance(data, dict):
        raise UsageError(f"road CSV side file {side} must hold a JSON object but holds "
                         f"{type(data).__name__}")
    meta = {}
    for key in _META_KEYS:
        value = data.get(key)
        if value is None:
            continue
        meta[key] = _meta_value(key, str(value) if not isinstance(value, str) else value,
                                f"{side}, key '{key}'")
        if key == "speed [m/s]":
            meta["speed line"] = f"side file {side.name}"
    return meta


def _read_head(path: Path, name: str):
    """The metadata comments and the header line, read up to the header only."""
    meta, header, header_line = {}, None, 0
    try:
        with _open_text(path, name) as fh:
            for lineno, line in enumerate(fh, start=1):
                stripped = line.strip()
                if not stripped:
                    continue
                if stripped.startswith("#"):
                    if ":" in stripped:
                        key, _, value = stripped[1:].partition(":")
                        key = key.strip()
                        if key in _META_KEYS:
                            meta[key] = _meta_value(key, value.strip(), f"{name}, line {lineno}")
                            if key == "speed [m/s]":
                                meta["speed line"] = f"line {lineno}"
                    continue
                header, header_line = [c.strip() for c in next(csv.reader([line]))], lineno
                break
    except UnicodeDecodeError as exc:
        raise UsageError(f"road CSV file {name} cannot be read: {exc}") from None
    return meta, header, header_line


def _read_values(path: Path, name: str, header, header_line: int, column: int,
                 abscissa: str, until: Optional[float], speed_kmh: Optional[float]):
    """The data rows as one float array and the line number of each, streamed in blocks
    (`cosim.engine.inputs.read_numeric_csv`), up to the first row at or past ``until`` [s]."""
    from cosim.engine.inputs import read_numeric_csv
    first = []
    scale = 1.0 if abscissa == "time" else KMH_PER_MPS / (speed_kmh or 1.0)  # s per m

    def covered(block) -> bool:  # the rows so far reach ``until``
        if not first:
            first.append(block[0, column])
        return bool((block[-1, column] - first[0]) * scale >= until)
    return read_numeric_csv(path, "road CSV file", header_line=header_line, header=header,
                            until=None if until is None else covered)


def _row(path: Path, lineno: int):
    """``(line number, text)`` of line ``lineno``, for a message."""
    with path.open(encoding="utf-8-sig", newline="") as fh:
        for n, line in enumerate(fh, start=1):
            if n == lineno:
                return n, line
    raise IndexError(lineno)  # pragma: no cover - the line comes from the file read


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
