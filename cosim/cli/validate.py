"""``mr-cosim validate PATH...`` and ``python -m cosim.validation PATH...``: the options, the
output and the exit codes of the validator (`cosim.validation`). One reason to change: the
validator's command line.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import List

from cosim.errors import ToolError, UsageError
from cosim.validation import (DEFAULT_FILE_TIMEOUT, DEFAULT_STEP, DEFAULT_STOP, DEFAULT_TIMEOUT,
                            Experiment, format_file, format_summary, validate,
                            write_junit)


def _writable(path: Path, option: str) -> None:
    """`UsageError` unless ``path`` can be opened for writing (tried before the checks run,
    the file left as it was)."""
    from cosim.engine.lifecycle import os_error_message
    existed = path.exists()
    try:
        with open(path, "a", encoding="utf-8"):
            pass
    except OSError as e:
        raise UsageError(os_error_message(e, f"{option} {path} cannot be written")) from None
    if not existed:
        path.unlink(missing_ok=True)


def _cmd_validate(args) -> int:
    """Exit code 0: no error (with --strict: no warning either); 1: an error (or a warning
    under --strict); 2: a usage error (an output that cannot be written among them); 3: the
    checker itself failed (a temporary folder or an output it could not write while it
    ran: named on standard error, never counted as an FMU's error)."""
    from cosim.engine.lifecycle import os_error_message
    tool_errors: List[str] = []
    try:
        experiment = Experiment(stop_time=args.stop_time, step_size=args.step_size,
                                steps=args.steps, excite=args.excite,
                                input_file=Path(args.input) if args.input else None,
                                output_csv=Path(args.output_csv) if args.output_csv else None)

        def show(entry):
            if not args.json:
                print(format_file(entry) + "\n", flush=True)

        if args.junit:
            junit = Path(args.junit)
            if junit.is_dir() or not junit.absolute().parent.is_dir():
                raise UsageError(f"--junit must be a file in an existing folder but was {junit}")
            _writable(junit, "--junit")
        report = validate(args.paths, experiment=experiment, timeout=args.timeout,
                          file_timeout=args.file_timeout, strict=args.strict, on_file=show)
        tool_errors += report.get("tool_errors", [])
        if args.junit:
            try:
                write_junit(report, args.junit)
            except OSError as e:
                tool_errors.append(os_error_message(e, f"cannot write the JUnit report "
                                                       f"{args.junit}"))
    except UsageError as e:
        print(f"mr-cosim validate: error: {e}", file=sys.stderr)
        return 2
    except ToolError as e:
        print(f"mr-cosim validate: error: the checker itself failed: {e}", file=sys.stderr)
        return 3
    except KeyboardInterrupt as e:
        from cosim.errors import Interrupted
        if isinstance(e, Interrupted):
            raise  # the CLI's main says so and exits 128 + the signal's number
        print("mr-cosim validate: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # no traceback for a CLI user; the cause in one line
        print(f"mr-cosim validate: internal error: {type(e).__name__}: {e}", file=sys.stderr)
        return 3
    if args.json:
        from cosim.engine.results import strict_json
        print(json.dumps(strict_json(report), indent=2, allow_nan=False))
    else:
        print(format_summary(report))
    if tool_errors:  # the verdict above stands; the checker's own output is incomplete
        for e in tool_errors:
            print(f"mr-cosim validate: error: the checker itself failed: {e}", file=sys.stderr)
        return 3
    return 0 if report["passed"] else 1


def _number(kind, name):
    def parse(text):
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be {'an integer' if kind is int else 'a number'} but was "
                f"{text!r}") from None
    return parse


def _configure(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("paths", nargs="+", metavar="PATH",
                   help="FMI 2.0 co-simulation FMU (.fmu) or SSP (.ssp, .ssd, or a folder "
                        "with SystemStructure.ssd)")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument("--junit", metavar="FILE", help="also write the report as JUnit XML")
    p.add_argument("--strict", action="store_true",
                   help="warnings fail too (exit code 1, JUnit failures)")
    p.add_argument("--output-csv", metavar="DIR",
                   help="write each FMU's simulated outputs as an FMI cross-check CSV into DIR")
    g = p.add_argument_group("the simulation (default: the DefaultExperiment; stopTime "
                             f"{DEFAULT_STOP:g} s after the start and stepSize "
                             f"{DEFAULT_STEP:g} s where it has none)")
    g.add_argument("--stop-time", type=_number(float, "--stop-time"), metavar="SECONDS",
                   help="simulate until this time")
    g.add_argument("--step-size", type=_number(float, "--step-size"), metavar="SECONDS",
                   help="communication step size")
    g.add_argument("--steps", type=_number(int, "--steps"), metavar="N",
                   help="simulate N communication steps (instead of until the stop time)")
    g.add_argument("--excite", action="store_true",
                   help="drive every Real input with a small deterministic signal around its "
                        "start value instead of holding the start value")
    g.add_argument("--input", metavar="CSV",
                   help="read the inputs (and parameters) of the one FMU from an FMI "
                        "cross-check CSV, interpolated as the FMU Compliance Checker does")
    p.add_argument("--timeout", type=_number(float, "--timeout"), default=DEFAULT_TIMEOUT,
                   metavar="SECONDS",
                   help="seconds a single check may take before the FMU counts as hung "
                        f"(default {DEFAULT_TIMEOUT:g})")
    p.add_argument("--file-timeout", type=_number(float, "--file-timeout"),
                   default=DEFAULT_FILE_TIMEOUT, metavar="SECONDS",
                   help="seconds the run checks of one FMU may take together "
                        f"(default {DEFAULT_FILE_TIMEOUT:g})")
    p.set_defaults(func=_cmd_validate)
    return p


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``validate`` on ``mr-cosim``'s subparsers; ``args.func(args)`` is the exit
    code."""
    return _configure(subparsers.add_parser(
        "validate", help="check FMI 2.0 co-simulation FMUs and SSP files for compliance",
        description="Model description and archive checks, then the default experiment and "
                    "the behavioural checks of every FMU in a child process; every check has "
                    "a severity from the FMI 2.0.4 standard. Exit code 0: no error (--strict: "
                    "and no warning), 1: an error, 2: usage error, 3: internal error."))


def main(argv=None) -> int:
    """``python -m cosim.validation PATH...`` (the same as ``mr-cosim validate``)."""
    from cosim.engine.lifecycle import deferred_signals, exit_code
    from cosim.errors import Interrupted
    parser = _configure(argparse.ArgumentParser(prog="mr-cosim validate"))
    args = parser.parse_args(argv)
    try:
        with deferred_signals():
            return args.func(args)
    except Interrupted as e:
        print(f"mr-cosim validate: {e}; stopped cleanly", file=sys.stderr)
        return exit_code(e)

