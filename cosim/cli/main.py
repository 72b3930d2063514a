"""``mr-cosim``: the command line of mr-suspension-cosim.

Signals from the first instant
------------------------------
The first line of `main` (the console script's entry, and ``python -m cosim.cli``'s)
installs a SIGINT/SIGTERM handler that only records the signal: nothing is imported before
it (``_signal`` is built into the interpreter) and it raises nothing, so it cannot fire
inside someone's import. The command's modules are then imported with signals recorded,
and `cosim.engine.lifecycle.deferred_signals` takes over: a signal recorded so far is handed to it
(`cosim.engine.lifecycle.note_signal`) in the same block, so there is no moment when a signal is
dropped. The work then stops at its own points (`cosim.engine.lifecycle.check_signals`), or, when
it came before the work started, at once with "interrupted by SIGINT before the work
started", exit 130 (143 for SIGTERM). After `main` has returned, `console` sets the default
dispositions again: a signal that comes while Python shuts down ends the process by the
signal's default action (a shell shows 130 or 143), never a traceback.

Before the first line, the interpreter's own start (and the console script's ``import re``)
runs with Python's defaults: SIGTERM ends the process (143 in a shell) and SIGINT raises
KeyboardInterrupt in whatever Python runs then, with a traceback. docs/faults.md gives
how long that takes.
"""
from __future__ import annotations

import _signal  # built in: installing the first handler imports nothing
import sys

_SIGNALS = (_signal.SIGINT, _signal.SIGTERM)
#: The signals that came while this process's own handler (`_record`) was installed.
_recorded: list = []


def _record(signum, _frame) -> None:
    """SIGINT/SIGTERM before the work's own handler took over: remember the first one (no
    import, no raise: it may run inside any import)."""
    if not _recorded:
        _recorded.append(signum)


def _take_recorded():
    """The signal recorded by `_record` (None if none came), forgotten here."""
    signum = _recorded[0] if _recorded else None
    _recorded.clear()
    return signum


def _version() -> str:
    import cosim  # one way: the installed distribution's version, cosim.__version__
    return cosim.__version__


def make_parser(between=None):
    """The parser of every command; ``between()`` is called after each command's module
    is imported (the CLI stops there for a signal that came meanwhile)."""
    import argparse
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

    import importlib
    for name in _COMMAND_MODULES:
        module = importlib.import_module(name)
        if between is not None:
            between()
        module.add_parser(sub)
    return parser


#: The modules of the commands, in the order of ``mr-cosim --help``.
_COMMAND_MODULES = tuple(f"cosim.{m}" for m in (
    "cli.build", "cli.run", "cli.compare", "cli.plot", "cli.modes",
    "cli.damper_loops", "cli.identify_damper", "cli.validate", "cli.sweep",
    "cli.bench", "cli.export", "cli.twins", "cli.docs", "cli.inverse"))


#: Exit codes: 0 done, 1 the work failed (an FMU, the disk, a busy folder), 2 bad input,
#: 70 an internal error (a bug: please report it with --debug's traceback), 128 + the
#: signal's number when SIGINT (130) or SIGTERM (143) stopped it.
EXIT_FAILED, EXIT_USAGE, EXIT_INTERNAL = 1, 2, 70
#: The reader of the output went away (``mr-cosim variables | head``): 128 + SIGPIPE, what a
#: shell shows for a command that the signal's default action ended, and no message.
EXIT_BROKEN_PIPE = 141


def _reader_gone() -> bool:
    """True when standard output is a pipe whose reader has gone (poll says POLLERR: not some
    other pipe of the work, such as a child's); the output is then pointed at the null
    device, so that the interpreter's last flush does not fail again."""
    import os
    import select
    import stat
    try:
        fd = sys.stdout.fileno()
        if not stat.S_ISFIFO(os.fstat(fd).st_mode):
            return False
        poller = select.poll()  # not on Windows: the message is said there
        poller.register(fd, select.POLLOUT)
        if not any(events & select.POLLERR for _, events in poller.poll(0)):
            return False
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, fd)
        os.close(null)
    except (OSError, ValueError, AttributeError):
        return False
    return True


def main(argv=None) -> int:
    """``mr-cosim ARGS`` (``argv``: default ``sys.argv[1:]``): the exit code. The handlers
    it found are restored when it returns (it may be called inside another program)."""
    previous = {s: _signal.signal(s, _record) for s in _SIGNALS}  # the first thing it does
    try:
        return _main(argv)
    finally:
        for s, handler in previous.items():
            _signal.signal(s, handler)


def console() -> int:
    """The console script ``mr-cosim``: `main`, then the default dispositions for the
    rest of the process's life (see the module docstring)."""
    _signal.signal(_signal.SIGINT, _record)  # before anything else
    _signal.signal(_signal.SIGTERM, _record)
    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):  # closed, or a broken pipe
            pass
    for s in _SIGNALS:
        _signal.signal(s, _signal.SIG_DFL)
    late = _take_recorded()  # came after main's last look: act as the default would
    if late is not None and code != 128 + late:
        name = "SIGINT" if late == _signal.SIGINT else "SIGTERM"
        with_name = f"mr-cosim: {name} came as the command ended; stopped\n"
        try:
            sys.stderr.write(with_name)
            sys.stderr.flush()
        except (OSError, ValueError, AttributeError):
            pass
        return 128 + late
    return code


def _main(argv=None) -> int:
    import signal

    from cosim.errors import Interrupted, MrCosimError, UsageError
    from cosim.engine.lifecycle import (check_signals, deferred_signals, exit_code, note_signal,
                                        os_error_message, pending_signal)
    prog = "mr-cosim"
    args = None
    try:
        with deferred_signals():
            early = _take_recorded()  # while the modules were imported: handed over, no gap
            if early is not None:
                note_signal(early)
            check_signals("before the work started")
            parser = make_parser(lambda: check_signals("before the work started"))
            try:
                args = parser.parse_args(argv)
            except SystemExit:  # --help, --version or a usage error: unless a signal came
                check_signals("before the work started")
                raise
            prog = f"mr-cosim {args.command}"
            check_signals("before the work started")
            code = args.func(args)
            late = pending_signal()
        if late is None:
            late = _take_recorded()  # between the end of the work and here
        if late is not None and code != 128 + late:  # it came when the work had no point
            # left to stop at (a command that stopped for it has said so already)
            name = signal.Signals(late).name
            print(f"{prog}: {name} came while the work was finishing; it finished, then "
                  "stopped", file=sys.stderr)
            return 128 + late
        return code
    except Exception as exc:
        if args is not None and args.debug:
            raise
        if isinstance(exc, (UsageError, FileNotFoundError)):  # bad input, or a path
            # that does not exist
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if isinstance(exc, BrokenPipeError) and _reader_gone():
            return EXIT_BROKEN_PIPE  # quietly, as a command that SIGPIPE ends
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
    except KeyboardInterrupt:  # raised by the work itself, not by a signal of ours
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(console())
