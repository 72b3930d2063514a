"""``mr-cosim``: the command line of mr-suspension-cosim."""
from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from cosim.cli_common import DEFAULT_FMU_DIR, system_path
from cosim.errors import UsageError


def _version() -> str:
    try:
        from importlib.metadata import version
        return version("mr-suspension-cosim")
    except Exception:  # a source tree that is not installed
        return "(not installed)"


def _cmd_build(args) -> int:
    from cosim.build import build_all
    from cosim.ssp import build_system_ssp
    out = Path(args.out)
    build_all(out, force=args.force)
    path, written = build_system_ssp(out)
    print(f"{'built     ' if written else 'up to date'} {path}")
    from cosim.build import build_road_system
    build_road_system(out, force=args.force)
    from cosim.native_build import build_native_all
    build_native_all(out, force=args.force)
    return 0


def _cmd_variables(args) -> int:
    from cosim.docs import fmu_names, variable_table
    names = args.fmu or fmu_names()
    unknown = [n for n in names if n not in fmu_names()]
    if unknown:
        raise UsageError(f"unknown FMU {unknown[0]!r}; the FMUs are {', '.join(fmu_names())}")
    for name in names:
        print(f"### {name}\n\n{variable_table(name)}\n")
    return 0


def _cmd_compare(args) -> int:
    from cosim import compare as cmp
    out = Path(args.out)
    command = "mr-cosim " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["compare"] else \
        f"mr-cosim compare --seeds {args.seeds} --duration {args.duration:g} --out {args.out}"
    result = cmp.compare(system_path(args.system), seeds=args.seeds, duration=args.duration, step=args.step,
                         road_class=args.road_class, speed_kmh=args.speed_kmh,
                         road_mode=args.road_mode)
    extra = {}
    if args.evidence:
        extra["evidence"] = cmp.evidence(args.system, seeds=args.evidence_seeds,
                                         duration=args.duration, step=args.step)
    if args.convergence:
        extra["convergence"] = cmp.convergence(args.system, duration=args.convergence_duration)
    paths = cmp.write_report(result, out, command=command, **extra)
    if args.json:
        doc = result.to_json()
        if "convergence" in extra:
            doc["convergence"] = extra["convergence"]
        from cosim.master import strict_json
        print(json.dumps(strict_json(doc), allow_nan=False))
    else:
        print(cmp.markdown_table(result))
        print(f"\nwrote {paths['report']}, {paths['json']} and the figures in {out}")
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mr-cosim",
        description="FMI 2.0 co-simulation of a full vehicle with semi-active MR suspension: "
                    "build the FMUs and their native twins, run and compare the paper's "
                    "experiment, validate FMUs, sweep on Dask, benchmark.",
        epilog="exit codes: 0 done, 1 the work failed, 2 bad input, 70 internal error, "
               "130/143 stopped by SIGINT/SIGTERM")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an error (for a bug report)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("build", help="build the FMUs into fmus/ (only what changed)",
                       description="Build the four FMUs with pythonfmu, the SSP systems "
                                   "FullVehicle.ssp and FullVehicleRoad.ssp, and, with a C "
                                   "compiler, the native twins into fmus/native/ and their "
                                   "systems; only what changed since the last build.")
    p.add_argument("--out", default=str(DEFAULT_FMU_DIR), help="output folder (default: fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser("compare", help="the paper's evaluation: passive, skyhook and combined "
                                       "on the same roads, beside the paper's numbers",
                       description="Run passive, skyhook and combined on the same ISO 8608 "
                                   "roads (one per seed) and write the report beside the "
                                   "paper's numbers: statistics over the seeds, the paper's "
                                   "figures redrawn, report.md and compare.json.")
    p.add_argument("--system", default=str(DEFAULT_FMU_DIR / "FullVehicle.ssp"),
                   help="SSP file (default: fmus/FullVehicle.ssp)")
    p.add_argument("--seeds", type=int, default=5, help="road realisations (default 5)")
    p.add_argument("--duration", type=float, default=20.0, help="per run [s] (default 20)")
    p.add_argument("--step", type=float, default=0.001, help="communication step [s]")
    p.add_argument("--road-class", default="D", help="ISO 8608 class A..H (default: D)")
    p.add_argument("--speed-kmh", type=float, default=40.0,
                   help="vehicle speed (default: 40)")
    p.add_argument("--road-mode", default="delayed", choices=("delayed", "independent"),
                   help="rear wheels on the front tracks delayed (default), or four "
                        "independent tracks")
    p.add_argument("--out", default="results/compare", help="report folder "
                                                           "(default results/compare)")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.add_argument("--evidence", action="store_true",
                   help="also run the variants that explain the differences from the paper")
    p.add_argument("--evidence-seeds", type=int, default=3,
                   help="road seeds of each evidence variant (default 3)")
    p.add_argument("--convergence", action="store_true",
                   help="also show the co-simulation error against the communication step "
                        "(monolithic reference)")
    p.add_argument("--convergence-duration", type=float, default=5.0,
                   help="simulated time of each convergence run [s] (default 5)")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("variables", help="the FMUs' variable tables in Markdown",
                       description="The variables of each FMU (name, causality, unit, start, "
                                   "range, description) as Markdown tables, generated from "
                                   "the slaves' variable tables.")
    p.add_argument("fmu", nargs="*", help="FMU name(s) (default: all)")
    p.set_defaults(func=_cmd_variables)

    from cosim import (bench, damper_identification, damper_loops, docs, export, modes,
                       plot_cmd, run_cmd, twins, validate)
    from cosim.sweep import cli as sweep_cli
    for module in (run_cmd, plot_cmd, modes, damper_loops, damper_identification, validate,
                   sweep_cli, bench, export, twins, docs):
        module.add_parser(sub)
    return parser


#: Exit codes: 0 done, 1 the work failed (an FMU, the disk, a busy folder), 2 bad input,
#: 70 an internal error (a bug: please report it with --debug's traceback), 128 + the
#: signal's number when SIGINT (130) or SIGTERM (143) stopped it.
EXIT_FAILED, EXIT_USAGE, EXIT_INTERNAL = 1, 2, 70


def _stop_before_work(signum, _frame):
    """SIGINT/SIGTERM while the command is read and its modules imported: nothing has been
    computed or written yet; stop at once, with the same message and exit code."""
    from cosim.lifecycle import Interrupted
    raise Interrupted(signum, "before the work started")


def main(argv=None) -> int:
    previous = {s: signal.signal(s, _stop_before_work) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _main(argv)
    except KeyboardInterrupt as exc:  # while the parser was made (imports) or argv read
        name = getattr(exc, "signal_name", "SIGINT")
        print(f"mr-cosim: interrupted by {name} before the work started", file=sys.stderr)
        return 128 + getattr(exc, "signal", signal.SIGINT)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _main(argv=None) -> int:
    from cosim.errors import MrCosimError
    from cosim.lifecycle import (Interrupted, deferred_signals, exit_code, os_error_message,
                                 pending_signal)
    parser = make_parser()
    args = parser.parse_args(argv)
    prog = f"mr-cosim {args.command}"
    try:
        with deferred_signals():
            code = args.func(args)
            late = pending_signal()
        if late is not None and code != 128 + late:  # it came when the work had no point
            # left to stop at (a command that stopped for it has said so already)
            name = signal.Signals(late).name
            print(f"{prog}: {name} came while the work was finishing; it finished, then "
                  "stopped", file=sys.stderr)
            return 128 + late
        return code
    except Exception as exc:
        if args.debug:
            raise
        if isinstance(exc, (UsageError, FileNotFoundError)):  # bad input, or a path
            # that does not exist
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if isinstance(exc, OSError):
            print(f"{prog}: error: {os_error_message(exc)}", file=sys.stderr)
            return EXIT_FAILED
        if isinstance(exc, MrCosimError):  # the work failed: an FMU, a busy folder, ...
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return EXIT_FAILED
        print(f"{prog}: internal error: {type(exc).__name__}: {exc} (run it again with "
              "--debug for the traceback, and please report it)", file=sys.stderr)
        return EXIT_INTERNAL
    except Interrupted as exc:
        print(f"{prog}: {exc}; stopped cleanly", file=sys.stderr)
        return exit_code(exc)
    except KeyboardInterrupt:  # before the work started (while Python imported it)
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
