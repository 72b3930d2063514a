"""The behavioural half of ``mr-cosim validate``: drives one FMU in a child process.

`cosim.validation.behaviour` starts ``python -m cosim.validation.child FMU --workdir DIR --plan
PLAN --groups ...`` once per FMU (again after a crash or an fmi2Fatal, for the groups not
yet run), so that an FMU that crashes or hangs takes down this process only. The child
extracts the FMU into ``DIR`` (the parent removes it, also after a crash), runs the groups
of checks (`cosim.validation.child_checks`) and writes one JSON object per line to its
standard output (`cosim.validation.child_protocol`). One reason to change: how the child
process starts and ends.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

from cosim.validation.child_checks import Group, RUNNERS
from cosim.validation.child_fmu import Context, open_logger, take_logged
from cosim.validation.child_protocol import emit, flush_stream, open_stream


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m cosim.validation.child")
    p.add_argument("fmu")
    p.add_argument("--workdir", required=True)
    p.add_argument("--plan", required=True, help="the plan, a JSON file")
    p.add_argument("--groups", required=True, help="comma-separated group names")
    args = p.parse_args(argv)

    try:  # an FMU that crashes the process should not leave a core dump behind
        import resource
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    except (ImportError, ValueError, OSError):
        pass
    # the protocol keeps the original stdout; the FMU's prints go to stderr
    open_stream()

    with open(args.plan, encoding="utf-8") as f:
        plan = json.load(f)
    open_logger()
    from cosim.errors import ArchiveError
    try:
        ctx = Context(args.fmu, args.workdir, plan)
    except ArchiveError as e:  # what unpacking found that the directory did not show
        print(f"cannot unpack the FMU: {e.reason}", file=sys.stderr)
        sys.stderr.flush()
        os._exit(1)
    for name in [g for g in args.groups.split(",") if g]:
        emit({"group": name})
        take_logged()  # each group counts its own messages
        RUNNERS[name](ctx, Group(ctx, name))
        emit({"logged": take_logged()})
        emit({"group_done": name})
        if ctx.fatal:
            emit({"fatal": ctx.fatal})
            break
    else:
        emit({"done": True})
    flush_stream()
    sys.stderr.flush()
    # no interpreter shutdown: an FMU may have left things that crash at exit, and after
    # fmi2Fatal nothing of the FMU may be touched again
    os._exit(0)


if __name__ == "__main__":
    main()
