"""What the simulation check runs: the `Experiment` a caller asks for, the plan the child gets
(`make_plan`: start, step, steps, the last step, as the FMU Compliance Checker steps) and an
FMI cross-check input file read as the plan's table (`read_input_file`). One reason to
change: how the simulation of an FMU is set up.
"""
from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

from cosim.errors import UsageError
from cosim.validation.model import Model, as_float


DEFAULT_STOP = 1.0              # s after startTime, where DefaultExperiment has no stopTime
DEFAULT_STEP = 1e-3             # s, where DefaultExperiment has no stepSize
SHORT_STEPS = 50                # steps of the compared runs (reset, state, instances, ...)


@dataclass(frozen=True)
class Experiment:
    """What the simulation check runs: overrides of the DefaultExperiment (None: take the
    FMU's) and where the inputs come from."""

    stop_time: Optional[float] = None
    step_size: Optional[float] = None
    steps: Optional[int] = None
    excite: bool = False
    input_file: Optional[Path] = None
    output_csv: Optional[Path] = None


def make_plan(model: Model, exp: Experiment, path_label: str) -> dict:
    """The plan of the child: start, step, steps, last_step, short, tolerance, source."""
    de = model.experiment or {}
    notes = []
    start = as_float(de.get("startTime"))
    if start is None or not math.isfinite(start):
        start = 0.0
    stop = as_float(de.get("stopTime"))
    if stop is not None and not (math.isfinite(stop) and stop > start):
        notes.append(f"its stopTime {de.get('stopTime')} is unusable")
        stop = None
    step = as_float(de.get("stepSize"))
    if step is not None and not (math.isfinite(step) and step > 0):
        notes.append(f"its stepSize {de.get('stepSize')} is unusable")
        step = None
    tol = as_float(de.get("tolerance"))
    tol = tol if tol is not None and math.isfinite(tol) and tol > 0 else None
    source = []
    if exp.step_size is not None:
        step = exp.step_size
        source.append("--step-size")
    elif step is None:
        step = DEFAULT_STEP
        source.append(f"stepSize {DEFAULT_STEP:g} s by default")
    can_vary = (model.cs or {}).get("canHandleVariableCommunicationStepSize") in ("true", "1")
    if exp.steps is not None:
        n, last = exp.steps, step
        source.append("--steps")
    else:
        if exp.stop_time is not None:
            if not exp.stop_time > start:
                raise UsageError(f"--stop-time must be after the start time of {path_label} "
                                 f"({start:g} s) but was {exp.stop_time:g}")
            stop = exp.stop_time
            source.append("--stop-time")
        elif stop is None:
            stop = start + DEFAULT_STOP
            source.append(f"stopTime {DEFAULT_STOP:g} s after the start by default")
        # the FMU Compliance Checker's loop: steps of h until the next would end within
        # 1e-3 h of the stop time or past it; that last one ends on the stop time if the
        # FMU can vary its step size
        n = max(1, math.ceil((stop - start) / step - 1e-3))
        last = stop - (start + (n - 1) * step) if can_vary else step
        if math.isclose(last, step, rel_tol=1e-9) or last <= 0:
            last = step
        end = start + (n - 1) * step + last
        if not can_vary and not math.isclose(end, stop, rel_tol=1e-9, abs_tol=1e-12):
            notes.append(f"it ends at {end:.6g} s, not on the stop time {stop:g} s: the FMU "
                         "cannot vary its communication step size")
    if model.experiment is not None and len(source) < 2:
        source.insert(0, "DefaultExperiment")
    text = ", ".join(source) if source else "DefaultExperiment"
    if notes:
        text += "; " + "; ".join(notes)
    return {"start": start, "step": step, "steps": n, "last_step": last,
            "short": min(SHORT_STEPS, n), "tolerance": tol, "source": text}


def read_input_file(path: Path, model: Model, label: str) -> dict:
    """An FMI cross-check input CSV as the FMU Compliance Checker reads it: a header whose
    first column is ``time`` (the separator is the character after it), one column per
    input or parameter of the FMU, numbers, Booleans as 0/1 (true/false too). Returns the
    plan's ``table``; UsageError naming the line, the column and the value otherwise."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise UsageError(f"--input {path}: cannot be read: {e}") from None
    m = re.match(r'(?:"time"|time)(.)', text)
    if not m or m.group(1) in "\r\n":
        raise UsageError(f"--input {path}: the first line must be a header whose first column "
                         "is time, followed by the separator (for example time,u)")
    sep = m.group(1)
    rows = [r for r in csv.reader(io.StringIO(text), delimiter=sep) if r and any(c.strip()
                                                                               for c in r)]
    header, data = rows[0], rows[1:]
    by_name = model.by_name
    columns = []
    for name in header[1:]:
        v = by_name.get(name)
        allowed = sorted(x.name for x in model.variables if x.causality in ("input",
                                                                             "parameter"))
        if v is None:
            raise UsageError(f"--input {path}: column {name!r} is no variable of {label} "
                             f"(its inputs and parameters: {', '.join(allowed) or 'none'})")
        if v.causality not in ("input", "parameter"):
            raise UsageError(f"--input {path}: column {name!r} has causality {v.causality!r}; "
                             "only inputs and parameters can be read from an input file")
        if v.kind not in ("Real", "Integer", "Enumeration", "Boolean"):
            raise UsageError(f"--input {path}: column {name!r} is a {v.kind}; inputs must be "
                             "Real, Integer, Enumeration or Boolean")
        columns.append({"name": name, "kind": v.kind, "values": []})
    times: List[float] = []
    for line_no, row in enumerate(data, start=2):
        if len(row) != len(header):
            raise UsageError(f"--input {path}: line {line_no} has {len(row)} values, the header "
                             f"{len(header)}")
        try:
            t = float(row[0])
        except ValueError:
            raise UsageError(f"--input {path}: line {line_no}: time must be a number but was "
                             f"{row[0]!r}") from None
        if not math.isfinite(t) or (times and t < times[-1]):
            raise UsageError(f"--input {path}: line {line_no}: time must be finite and not "
                             f"decrease, but was {row[0]} after {times[-1] if times else '-'}")
        times.append(t)
        for col, cell in zip(columns, row[1:]):
            cell = cell.strip()
            try:
                if col["kind"] == "Real":
                    value = float(cell)
                elif col["kind"] == "Boolean":
                    if cell.lower() not in ("0", "1", "true", "false"):
                        raise ValueError
                    value = cell.lower() in ("1", "true")
                else:
                    value = int(cell)
            except ValueError:
                kind = {"Real": "a number", "Boolean": "0 or 1"}.get(col["kind"], "an integer")
                raise UsageError(f"--input {path}: line {line_no}, column {col['name']!r}: the "
                                 f"value must be {kind} but was {cell!r}") from None
            col["values"].append(value)
    if not times:
        raise UsageError(f"--input {path}: no data rows after the header")
    return {"time": times, "columns": [{"name": c["name"], "values": c["values"]}
                                       for c in columns]}
