"""``mr-cosim inverse``: the command line of the inverse study (`cosim.studies.inverse`, its
report `cosim.studies.inverse_report`)."""
from __future__ import annotations

import sys
from pathlib import Path


def add_parser(sub) -> None:
    """``mr-cosim inverse``."""
    p = sub.add_parser("inverse", help="an exploration: which of the paper's open assumptions "
                                       "(damping range, current lag, observer, road, band) "
                                       "would reproduce its table",
                       description="Run the inverse study of a TOML file (docs/"
                                   "inverse_study.toml) on dask, cached in OUT/cache and "
                                   "resumable, and write OUT/inverse_study.md, .json and one "
                                   "figure per band.")
    p.add_argument("config", help="the study's TOML file")
    p.add_argument("--out", default="results/inverse", help="output folder (default "
                                                            "results/inverse)")
    p.add_argument("--system", help="SSP file (default: the study's, "
                                    "fmus/FullVehicleNative.ssp)")
    p.add_argument("--workers", type=int, help="local cluster size (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing dask scheduler instead of a local cluster, e.g. "
                        "tcp://scheduler-host:8786 (as mr-cosim sweep --scheduler)")
    p.add_argument("--copy-json", metavar="PATH",
                   help="also write the study's JSON here (docs/inverse_study.json)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    from cosim.figures.style import add_figure_options
    add_figure_options(p)
    p.set_defaults(func=_cmd_inverse)


def _cmd_inverse(args) -> int:
    import shlex

    from cosim.studies.inverse import load_study, run_study, study_system
    from cosim.studies.inverse_report import dumps, statement_markdown, write_report

    from cosim.figures.style import check_dpi, check_format
    from cosim.runs.cluster import check_scheduler, check_workers
    check_workers(args.workers)
    from cosim.errors import import_extra
    import_extra("distributed", "dask", "mr-cosim inverse")
    check_scheduler(args.scheduler)
    if args.scheduler and args.workers:
        from cosim.errors import UsageError
        raise UsageError(f"--workers {args.workers} sizes a local cluster, which --scheduler "
                         f"{args.scheduler} replaces; give one of them")
    fmt, dpi = check_format(args.format), check_dpi(args.dpi)
    cfg = load_study(args.config)
    command = " ".join(["mr-cosim"] + [shlex.quote(a) for a in sys.argv[1:]]) \
        if sys.argv[1:2] == ["inverse"] else f"mr-cosim inverse {args.config} --out {args.out}"
    from cosim.engine.lifecycle import OutputFolder
    study_system(cfg, args.system)  # a missing system is named before a folder is made
    with OutputFolder(args.out, command="mr-cosim inverse"):  # one command at a time
        doc = run_study(cfg, args.out, workers=args.workers,
                        progress=False if args.no_progress else None, system=args.system,
                        log=lambda m: print(m, file=sys.stderr), scheduler=args.scheduler)
        paths = write_report(doc, args.out, command=command, format=fmt, dpi=dpi)
    if args.copy_json:
        Path(args.copy_json).write_text(dumps(doc))
        paths["copy"] = Path(args.copy_json)
    print(statement_markdown(doc))
    print(f"\n{doc['n_runs']} runs, {doc['wall_time_s']:.0f} s")
    for path in paths.values():
        print(f"wrote {path}")
    return 0
