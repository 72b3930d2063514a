"""``mr-cosim docs`` and ``mr-cosim variables``: the commands over the generated blocks of
README.md and docs/*.md, which `cosim.studies.docs_blocks` makes, checks and rewrites."""
from __future__ import annotations

from pathlib import Path

from cosim.errors import UsageError
from cosim.studies.docs_blocks import (BLOCKS, Sources, fmu_names, stale_blocks, stale_message,
                                       variable_table, write_blocks)


def add_parser(subparsers) -> None:
    """``mr-cosim docs`` and ``mr-cosim variables``."""
    add_variables_parser(subparsers)
    p = subparsers.add_parser(
        "docs", help="check or rewrite the generated blocks of README.md and docs/*.md",
        description="Every figure of README.md and docs/*.md is in a generated block made "
                    "from the output of the command named beside it. Without --write: say "
                    "which blocks are stale (exit 1 if any). The blocks that run the FMUs "
                    "(compare, twins, libcosim) take a few minutes together and use the "
                    "FMUs in --fmus: run mr-cosim build first.")
    p.add_argument("--write", action="store_true", help="rewrite the stale blocks")
    p.add_argument("--block", action="extend", nargs="+", metavar="NAME",
                   help=f"only these blocks ({', '.join(BLOCKS)})")
    p.add_argument("--no-runs", action="store_true",
                   help="only the blocks that run no FMU (seconds)")
    p.add_argument("--show", metavar="NAME", help="print one block as it is generated now")
    p.add_argument("--root", default=".", help="the repository (default: this folder)")
    p.add_argument("--fmus", default=None, help="the FMUs mr-cosim build wrote (default: "
                                                "ROOT/fmus)")
    p.set_defaults(func=_cmd_docs)


def _cmd_docs(args) -> int:
    root = Path(args.root).resolve()
    import sys
    sources = Sources(root, args.fmus, log=lambda line: print(line, file=sys.stderr,
                                                              flush=True))
    if args.show:
        if args.show not in BLOCKS:
            raise UsageError(f"unknown block {args.show!r}; the blocks are {', '.join(BLOCKS)}")
        print(BLOCKS[args.show].make(sources).strip())
        return 0
    runs = not args.no_runs
    if args.write:
        written = write_blocks(root, args.block, runs, sources)
        for path, name in written:
            print(f"rewrote {path.relative_to(root)}: {name} (from {BLOCKS[name].command})")
        print(f"docs: {len(written)} block(s) rewritten" if written else "docs: up to date")
        return 0
    stale = stale_blocks(root, args.block, runs, sources)
    for path, name, _, _ in stale:
        print(stale_message(root, path, name))
    if stale:
        print(f"docs: {len(stale)} stale block(s); mr-cosim docs --write rewrites them")
        return 1
    print("docs: up to date")
    return 0


def add_variables_parser(sub) -> None:
    """``mr-cosim variables``."""
    p = sub.add_parser("variables", help="the FMUs' variable tables in Markdown",
                       description="The variables of each FMU (name, causality, unit, start, "
                                   "range, description) as Markdown tables, generated from "
                                   "the slaves' variable tables.")
    p.add_argument("fmu", nargs="*", help="FMU name(s) (default: all)")
    p.set_defaults(func=_cmd_variables)


def _cmd_variables(args) -> int:
    names = args.fmu or fmu_names()
    unknown = [n for n in names if n not in fmu_names()]
    if unknown:
        raise UsageError(f"unknown FMU {unknown[0]!r}; the FMUs are {', '.join(fmu_names())}")
    for name in names:
        print(f"### {name}\n\n{variable_table(name)}\n")
    return 0
