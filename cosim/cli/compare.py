"""``mr-cosim compare``: the command line of the paper's evaluation (`cosim.studies.compare`,
its report `cosim.studies.compare_report`)."""
from __future__ import annotations

from pathlib import Path

from cosim.cli.common import DEFAULT_SYSTEM, Given, system_path


def add_parser(sub) -> None:
    """``mr-cosim compare``."""
    p = sub.add_parser("compare", help="the paper's evaluation: passive, skyhook and combined "
                                       "on the same roads, beside the paper's numbers",
                       description="Run passive, skyhook and combined on the same ISO 8608 "
                                   "roads (one per seed) and write the report beside the "
                                   "paper's numbers: statistics over the seeds, the paper's "
                                   "figures redrawn, report.md and compare.json.")
    p.add_argument("--system", default=str(DEFAULT_SYSTEM),
                   help="SSP file (default: fmus/FullVehicle.ssp)")
    p.add_argument("--seeds", type=int, default=None,
                   help="road realisations (default 5; a system with its road inside, a "
                        "RoadPlayback FMU, has one road: 1)")
    p.add_argument("--duration", type=float, default=20.0, help="per run [s] (default 20)")
    p.add_argument("--step", type=float, default=0.001, help="communication step [s]")
    p.add_argument("--road-class", default="D", action=Given,
                   help="ISO 8608 class A..H (default: D)")
    p.add_argument("--speed-kmh", type=float, default=40.0, action=Given,
                   help="vehicle speed (default: 40)")
    p.add_argument("--road-mode", default="delayed", action=Given,
                   choices=("delayed", "independent", "coherent"),
                   help="rear wheels on the front tracks delayed (default), or four "
                        "independent tracks, or left and right coherent as an isotropic "
                        "road, the rear wheels on them delayed")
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
    from cosim.figures.style import add_figure_options
    add_figure_options(p)
    p.set_defaults(func=_cmd_compare)


def _cmd_compare(args) -> int:
    import json
    import sys

    from cosim.studies.compare import CONTROLLERS, compare, convergence, evidence
    from cosim.studies.compare_report import markdown_table, write_report
    from cosim.figures.style import check_dpi
    check_dpi(args.dpi)
    out = Path(args.out)
    command = "mr-cosim " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["compare"] else \
        f"mr-cosim compare --seeds {args.seeds} --duration {args.duration:g} --out {args.out}"
    from cosim.engine.lifecycle import OutputFolder
    from cosim.runs.cache import CACHE_DIR
    given = getattr(args, "given", None) or ()  # a road option given (Given), or None

    def road(name):
        return getattr(args, name) if name in given else None
    def log(line):  # a line per stage on stderr: the runs take minutes (the bar: a terminal)
        print(line, file=sys.stderr, flush=True)
    with OutputFolder(out, command="mr-cosim compare"):  # from the first run to the report
        try:
            result = compare(system_path(args.system), seeds=args.seeds,
                             duration=args.duration, step=args.step,
                             road_class=road("road_class"), speed_kmh=road("speed_kmh"),
                             road_mode=road("road_mode"), out_dir=out, log=log)
        except KeyboardInterrupt:  # cosim.cli.main says how it stopped; here what was kept
            kept = len(list((out / CACHE_DIR).glob("*.json")))
            planned = f" of {args.seeds * len(CONTROLLERS)}" if args.seeds else ""
            print(f"mr-cosim compare: {kept}{planned} runs finished; their records are kept "
                  f"in {out / CACHE_DIR}", file=sys.stderr)
            raise
        extra = {}
        if args.evidence:
            log(f"compare: the evidence, one change at a time ({args.evidence_seeds} "
                "seeds each)")
            extra["evidence"] = evidence(args.system, seeds=args.evidence_seeds,
                                         duration=args.duration, step=args.step)
        if args.convergence:
            log(f"compare: the convergence study ({args.convergence_duration:g} s runs)")
            extra["convergence"] = convergence(args.system,
                                               duration=args.convergence_duration)
        log(f"compare: the report and figures into {out}")
        paths = write_report(result, out, command=command, format=args.format, dpi=args.dpi,
                             **extra)
    if args.json:
        doc = result.to_json()
        if "convergence" in extra:
            doc["convergence"] = extra["convergence"]
        from cosim.engine.results import strict_json
        print(json.dumps(strict_json(doc), allow_nan=False))
    else:
        print(markdown_table(result))
        print(f"\nwrote {paths['report']}, {paths['json']} and the figures in {out}")
    return 0
