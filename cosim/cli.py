"""``mr-cosim``: the command line of mr-suspension-cosim."""
from __future__ import annotations

import argparse
import signal
import sys

from cosim.errors import UsageError


def _version() -> str:
    try:
        from importlib.metadata import version
        return version("mr-suspension-cosim")
    except Exception:  # a source tree that is not installed
        return "(not installed)"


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

    from cosim import (bench, build, compare, damper_identification, damper_loops, docs,
                       export, inverse, modes, plot_cmd, run_cmd, twins, validate)
    from cosim.sweep import cli as sweep_cli
    for module in (build, run_cmd, compare, plot_cmd, modes, damper_loops,
                   damper_identification, validate, sweep_cli, bench, export, twins, docs,
                   inverse):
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
