"""The checker's entry: `validate` over paths, `check_fmu` and `check_ssp` for one file, which
checks each file gets and in which order, and the checks of the options a caller gives. One
reason to change: what a run of the checker does with the files it is given.
"""
from __future__ import annotations

import math
import re
import shutil
import time
import zipfile
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional

from cosim.errors import UsageError
from cosim.validation.behaviour import behaviour_checks, derived_checks, temporary_folder
from cosim.validation.catalogue import BEHAVIOUR_CHECKS, DERIVED_CHECKS, SSP_CHECKS
from cosim.validation.experiment import Experiment, make_plan, read_input_file
from cosim.validation.records import Checks, file_entry, listing
from cosim.validation.reports import summary
from cosim.validation.ssp_checks import ssp_checks
from cosim.validation.static import static_checks


DEFAULT_TIMEOUT = 60.0          # s per check
DEFAULT_FILE_TIMEOUT = 600.0    # s per file


def _kind(path: Path) -> str:
    """"fmu" or "ssp"; UsageError for a missing path or one that is neither."""
    if not path.exists():
        raise UsageError(f"no such file: {path}")
    if path.is_dir():
        if (path / "SystemStructure.ssd").is_file():
            return "ssp"
        raise UsageError(f"{path} is a folder without SystemStructure.ssd (neither an FMU "
                         "nor an SSP)")
    from cosim.engine.inputs import regular_file
    regular_file(path, "an FMU or SSP")  # not a device, a pipe, stdin: their end is unknown
    suffix = path.suffix.lower()
    if suffix == ".fmu":
        return "fmu"
    if suffix in (".ssp", ".ssd"):
        return "ssp"
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
        if "modelDescription.xml" in names:
            return "fmu"
        if "SystemStructure.ssd" in names:
            return "ssp"
    raise UsageError(f"{path} is neither an FMU (.fmu) nor an SSP (.ssp, .ssd, or a folder "
                     "with SystemStructure.ssd)")


def _csv_target(exp: Experiment, label: str, taken: set) -> Optional[Path]:
    """``DIR/<FMU>.csv`` (``DIR/<SSP>_<FMU>.csv`` for an FMU of an SSP), unique in the run."""
    if exp.output_csv is None:
        return None
    outer, _, inner = label.partition("!/")
    stem = Path(outer).stem + (f"_{Path(inner).stem}" if inner else "")
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem)
    name, i = f"{stem}.csv", 2
    while name in taken:
        name, i = f"{stem}_{i}.csv", i + 1
    taken.add(name)
    return Path(exp.output_csv) / name


def check_fmu(path, *, label: Optional[str] = None, experiment: Experiment = Experiment(),
              timeout: float = DEFAULT_TIMEOUT, file_timeout: float = DEFAULT_FILE_TIMEOUT,
              strict: bool = False, _csv_names: Optional[set] = None) -> dict:
    """Every check of one FMU: ``{"path", "kind": "fmu", "passed", "errors", "warnings",
    "checks"}`` (and ``output_csv`` when the outputs were written)."""
    path = Path(path)
    label = label or str(path)
    out = Checks("fmu")
    model, reason = static_checks(path, out)
    extra = {}
    if reason is None:
        try:  # what the child reads the FMU with
            from fmpy import read_model_description
            read_model_description(str(path), validate=False)
        except Exception as e:
            reason = f"fmpy cannot read the model description ({type(e).__name__}: {e})"
    if reason is None:
        table = None
        if experiment.input_file is not None:
            table = read_input_file(experiment.input_file, model, label)
        plan = make_plan(model, experiment, label)
        plan["inputs"] = "table" if table else "excite" if experiment.excite else "start"
        if table:
            plan["table"] = table
        target = _csv_target(experiment, label, _csv_names if _csv_names is not None else set())
        if target is not None:
            plan["csv"] = str(target.absolute())  # the child runs in a folder of its own
            extra["output_csv"] = str(target)
        checks, evidence = behaviour_checks(path, model, plan, timeout, file_timeout)
        out.items += checks
        derived_checks(checks, evidence, out)
        if target is not None and (not target.is_file() or evidence["tool_errors"]):
            extra.pop("output_csv")
        if evidence["tool_errors"]:
            extra["tool_errors"] = list(evidence["tool_errors"])
    else:
        out.skip(BEHAVIOUR_CHECKS + DERIVED_CHECKS, reason)
    return file_entry(label, "fmu", out.items, strict, **extra)


def _mrcosim_check(path: Path, out: Checks) -> None:
    from cosim.engine.ssp import open_system
    from cosim.errors import SystemDescriptionError
    t = time.perf_counter()
    try:
        with open_system(path, check=True):
            pass
    except SystemDescriptionError as e:
        out.add("mr-cosim run", "fail", "mr-cosim run cannot run it: " + listing(
            [str(p) for p in e.problems] or [str(e)]), time.perf_counter() - t)
        return
    except Exception as e:
        out.add("mr-cosim run", "fail", f"mr-cosim run cannot read it: {type(e).__name__}: {e}",
                time.perf_counter() - t)
        return
    out.add("mr-cosim run", "pass", "mr-cosim run reads and accepts the system",
            time.perf_counter() - t)


def check_ssp(path, *, label: Optional[str] = None, experiment: Experiment = Experiment(),
              timeout: float = DEFAULT_TIMEOUT, file_timeout: float = DEFAULT_FILE_TIMEOUT,
              strict: bool = False, on_file: Optional[Callable[[dict], None]] = None,
              _csv_names: Optional[set] = None) -> List[dict]:
    """The SSP's own entry first, then one entry per distinct FMU it references."""
    path = Path(path)
    label = label or str(path)
    out = Checks("ssp")
    fmu_entries: List[dict] = []
    tmp = None
    try:
        t = time.perf_counter()
        single = None
        archive = False
        if path.is_dir():
            root = path
            out.add("archive", "pass", "a folder with SystemStructure.ssd")
        elif path.suffix.lower() == ".ssd":
            root, single = path.parent, path
            out.add("archive", "pass", "a bare .ssd file")
        else:
            archive = True
            problem = None
            from cosim.engine.archive import (ArchiveError, CorruptArchiveError,
                                              check_archive, extract)
            # cosim.engine.archive's rules, before a byte is unpacked and again while unpacking
            try:
                infos = check_archive(path, kind="SSP")
                if "SystemStructure.ssd" not in {i.filename for i in infos}:
                    problem = "no SystemStructure.ssd at the root of the archive"
                else:
                    tmp = temporary_folder()
                    extract(path, tmp, kind="SSP")
            except ArchiveError as e:
                problem = e.reason if isinstance(e, CorruptArchiveError) else \
                    f"the archive is refused: {e.reason}"
            if problem:
                out.add("archive", "fail", problem, time.perf_counter() - t)
                out.skip(SSP_CHECKS[1:], "the file is not an SSP")
                return [file_entry(label, "ssp", out.items, strict)]
            root = tmp
            out.add("archive", "pass", "a ZIP archive with SystemStructure.ssd at its root",
                    time.perf_counter() - t)
        fmu_models: Dict[Path, tuple] = {}
        fmus = ssp_checks(path, root, single, archive, out, fmu_models)
        _mrcosim_check(path, out)
        for fmu, users in fmus.items():
            try:
                inside = fmu.relative_to(root.resolve()).as_posix()
            except ValueError:
                inside = str(fmu)
            fmu_label = f"{label}!/{inside}" if archive else str(fmu)
            entry = check_fmu(fmu, label=fmu_label, experiment=experiment, timeout=timeout,
                              file_timeout=file_timeout, strict=strict, _csv_names=_csv_names)
            fmu_entries.append(entry)
            if on_file is not None:
                on_file(entry)
            used = f"used by {', '.join(users)}"
            out.add(f"FMU {inside}", "fail" if entry["errors"] else "pass",
                    f"{used}: {summary(entry)}")
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    entry = file_entry(label, "ssp", out.items, strict)
    if on_file is not None:
        on_file(entry)
    return [entry] + fmu_entries


def _positive(name: str, value, unit: str = " s") -> None:
    if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value)
                                  and value > 0):
        raise UsageError(f"{name} must be > 0{unit} and finite but was {value}")


def validate(paths: Iterable, *, experiment: Experiment = Experiment(),
             timeout: float = DEFAULT_TIMEOUT, file_timeout: float = DEFAULT_FILE_TIMEOUT,
             strict: bool = False, on_file: Optional[Callable[[dict], None]] = None) -> dict:
    """Check every path; the report that ``--json`` prints.

    Raises `UsageError` (before checking anything) for a missing path, one that is neither
    an FMU nor an SSP, or an option out of range. ``on_file(entry)`` is called as each
    file's entry is done (an SSP's FMUs before the SSP itself).
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise UsageError("no FMU or SSP file given")
    exp = experiment
    if exp.steps is not None and (isinstance(exp.steps, bool) or not isinstance(exp.steps, int)
                                  or exp.steps < 1):
        raise UsageError(f"--steps must be an integer >= 1 but was {exp.steps}")
    _positive("--step-size", exp.step_size)
    if exp.stop_time is not None and not math.isfinite(exp.stop_time):
        raise UsageError(f"--stop-time must be finite but was {exp.stop_time}")
    if exp.steps is not None and exp.stop_time is not None:
        raise UsageError("--steps and --stop-time both set the length of the simulation: give "
                         f"one (were {exp.steps} and {exp.stop_time:g})")
    _positive("--timeout", timeout)
    _positive("--file-timeout", file_timeout)
    kinds = [(p, _kind(p)) for p in paths]
    if exp.input_file is not None:
        if exp.excite:
            raise UsageError("--input and --excite both drive the inputs: give one")
        if not Path(exp.input_file).is_file():
            raise UsageError(f"--input: no such file: {exp.input_file}")
        if len(kinds) != 1 or kinds[0][1] != "fmu":
            raise UsageError("--input reads the inputs of one FMU: give exactly one .fmu "
                             f"(were {len(kinds)} path{'s' if len(kinds) != 1 else ''}"
                             + (", an SSP among them" if any(k == "ssp" for _, k in kinds)
                                else "") + ")")
    if exp.output_csv is not None:
        d = Path(exp.output_csv)
        if d.exists() and not d.is_dir():
            raise UsageError(f"--output-csv must be a folder but {d} is a file")
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UsageError(f"--output-csv {d}: cannot be created: {e}") from None
    files: List[dict] = []
    csv_names: set = set()
    for path, kind in kinds:
        if kind == "fmu":
            entry = check_fmu(path, experiment=exp, timeout=timeout, file_timeout=file_timeout,
                              strict=strict, _csv_names=csv_names)
            if on_file is not None:
                on_file(entry)
            files.append(entry)
        else:
            files += check_ssp(path, experiment=exp, timeout=timeout,
                               file_timeout=file_timeout, strict=strict, on_file=on_file,
                               _csv_names=csv_names)
    return {"files": files, "passed": all(f["passed"] for f in files), "strict": strict,
            "errors": sum(f["errors"] for f in files),
            "warnings": sum(f["warnings"] for f in files),
            "tool_errors": [f"{f['path']}: {e}" for f in files
                            for e in f.get("tool_errors", [])]}
