"""``mr-cosim sweep``: the command line of a sweep (`add_parser`, the options, the
messages); the work is `cosim.studies.sweep.runner.run_sweep`, the throughput benchmark
`cosim.studies.bench.throughput`."""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Dict

from cosim.car.constants import DEFAULT_SYSTEM
from cosim.cli.common import split_assignment
from cosim.errors import Interrupted, UsageError, import_extra
from cosim.runs.cache import CACHE_DIR, Cache
from cosim.runs.cluster import check_scheduler, check_workers, default_workers
from cosim.studies.sweep.runner import run_sweep
from cosim.runs.spec import (ALPHA_STUDY, METRIC_NAMES, RENAME, expand, known_name,
                              load_config, parse_values, run_key, swept_names, validate)

__all__ = ["add_parser", "sweep_from_args"]


_LIST_OPTIONS = (  # option dest -> sweep name
    ("scenario", "scenario"), ("road_class", "road_class"), ("speed_kmh", "speed_kmh"),
    ("duration", "duration"), ("step", "step"), ("road_mode", "road_mode"),
    ("algorithm", "algorithm"), ("alpha", "controller.alpha"), ("i_max", "i_max"),
    ("strategy", "controller.strategy"),
)


def add_parser(subparsers):
    """Register ``mr-cosim sweep`` on an argparse sub-parsers object."""
    p = subparsers.add_parser(
        "sweep", help="many runs on dask (grid or random; seeds, speeds, road classes, "
                      "controller and damper parameters), cached and resumable",
        description="Run a sweep of co-simulations on dask.distributed: a local cluster "
                    "(one worker per core) or an existing one (--scheduler). Every option "
                    "that takes VALUES accepts a list a,b,c or start:stop:num; --set also a "
                    "range low:high for a random sweep (--sample N). Results go to "
                    "OUT/results.csv (and .parquet), one row per run; finished runs are "
                    "cached in OUT/cache and not computed again.")
    p.add_argument("--config", metavar="TOML", help="the sweep in a TOML file; options "
                                                    "given here override its entries")
    p.add_argument("--system", default=str(DEFAULT_SYSTEM),
                   help="SSP file (default: fmus/FullVehicle.ssp)")
    p.add_argument("--scenario", metavar="VALUES", help="scenarios, e.g. passive,combined "
                                                        "(default: combined)")
    p.add_argument("--seeds", metavar="N|A:B|LIST", help="road seeds: 8 is 1..8, 3:10 is "
                                                         "3..10, 1,4,7 those (default: 1)")
    p.add_argument("--road-class", metavar="VALUES", help="ISO 8608 classes (default: D)")
    p.add_argument("--speed-kmh", metavar="VALUES", help="speeds [km/h] (default: 40)")
    p.add_argument("--duration", metavar="VALUES", help="simulated time per run [s] "
                                                        "(default: 20)")
    p.add_argument("--step", metavar="VALUES", help="communication steps [s] "
                                                    "(default: 0.001)")
    p.add_argument("--road-mode", metavar="VALUES", help="delayed, independent, coherent")
    p.add_argument("--algorithm", metavar="VALUES", help="gauss-seidel, jacobi")
    p.add_argument("--alpha", metavar="VALUES", help="controller.alpha")
    p.add_argument("--i-max", metavar="VALUES",
                   help="largest current [A]: controller.i_max and the dampers' i_max")
    p.add_argument("--strategy", metavar="VALUES",
                   help="controller.strategy: passive, skyhook, combined, groundhook, hybrid "
                        "or 0..4 (on top of the scenario)")
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="NAME=VALUES",
                   help="any swept name: component.variable, damper.<variable> (all four), "
                        "alpha, i_max, strategy, or a run field")
    p.add_argument("--sample", type=int, metavar="N",
                   help="random sweep: N draws of the ranges low:high, crossed with the lists")
    p.add_argument("--sample-seed", type=int, help="seed of the random draws (default 0)")
    p.add_argument("--alpha-study", action="store_true",
                   help="the paper's 'extensive trials': alpha 0.05:0.95:19 x 8 seeds, "
                        "combined; writes OUT/alpha_report.md")
    p.add_argument("--metric", help="metric of the alpha report (default: body_acc_rms)")
    p.add_argument("--workers", type=int, help="local cluster size (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing dask scheduler, e.g. tcp://scheduler-host:8786")
    p.add_argument("--retry-failed", action="store_true",
                   help="compute again the runs whose cached record failed")
    p.add_argument("--no-plots", action="store_true", help="write only the table")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--dry-run", action="store_true",
                   help="list the runs and how many are cached; run nothing")
    p.add_argument("--throughput", type=int, metavar="N_RUNS",
                   help="benchmark: runs per minute of N_RUNS identical runs (--duration, "
                        "default 2 s) on 1 worker and on --workers (default 2); runs no sweep")
    p.add_argument("--repeats", type=int, default=3,
                   help="--throughput: time the batch this many times, report the best "
                        "(default 3)")
    p.add_argument("--out", help="output folder (required unless --throughput)")
    from cosim.figures.style import add_figure_options
    add_figure_options(p)
    p.set_defaults(func=_cmd_sweep)
    return p


def sweep_from_args(args) -> tuple:
    """(dimensions, samples, sample_seed, metric) from the parsed options (and the TOML)."""
    dims: Dict[str, object] = {}
    samples, sample_seed, metric = None, 0, "body_acc_rms"
    if args.alpha_study:
        dims.update(ALPHA_STUDY)
    if args.config:
        cfg = load_config(args.config)
        dims.update(cfg["dimensions"])
        if "seeds" in cfg:
            dims["seeds"] = cfg["seeds"]
        samples = cfg.get("samples", samples)
        sample_seed = cfg.get("sample_seed", sample_seed)
        metric = cfg.get("metric", metric)
    for dest, name in _LIST_OPTIONS:
        value = getattr(args, dest)
        if value is not None:
            dims[name] = parse_values(name, value)
    for item in args.set:
        name, value = split_assignment(item, form="NAME=VALUES")
        name = RENAME.get(known_name(name), name)
        dims.pop("seeds" if name == "seed" else name, None)
        dims[name] = parse_values(name, value)
    if args.seeds is not None:
        dims.pop("seed", None)
        dims["seeds"] = args.seeds
    if args.sample is not None:
        samples = args.sample
    if args.sample_seed is not None:
        sample_seed = args.sample_seed
    if args.metric:
        metric = args.metric
    if metric not in METRIC_NAMES:
        raise UsageError(f"metric {metric!r}: use one of {', '.join(METRIC_NAMES)}")
    return dims, samples, sample_seed, metric


def _command_line() -> str:
    import shlex
    argv = sys.argv[1:]
    return " ".join(["mr-cosim"] + [shlex.quote(a) for a in argv]) if argv else ""


def _cmd_sweep(args) -> int:
    check_workers(args.workers)
    check_scheduler(args.scheduler)
    if args.throughput is not None:
        import_extra("distributed", "dask", "mr-cosim sweep --throughput")
        from cosim.studies.bench import throughput
        for name, value in (("--throughput", args.throughput), ("--repeats", args.repeats)):
            if value < 1:  # before any benchmark runs
                raise UsageError(f"{name} must be a whole number >= 1 but was {value}")
        duration = float(args.duration) if args.duration else 2.0
        many = args.workers or 2
        rates = {}
        for w in dict.fromkeys((1, many)):
            rates[w] = throughput(args.system, n_runs=args.throughput, workers=w,
                                  duration=duration, scheduler=None, repeats=args.repeats)
            print(f"{w} worker{'s' if w > 1 else ''}: {rates[w]:.1f} runs/min "
                  f"({args.throughput} runs of {duration:g} s, best of {args.repeats})")
        if many != 1:
            print(f"speed-up {many} vs 1: {rates[many] / rates[1]:.2f}")
        return 0
    if not args.out:
        raise UsageError("--out DIR is required")
    dims, samples, sample_seed, metric = sweep_from_args(args)
    runs = expand(dims, samples=samples, sample_seed=sample_seed)
    out = Path(args.out)
    if args.dry_run:
        from cosim.engine.inputs import regular_file
        data = regular_file(args.system, "--system").read_bytes()
        sha = hashlib.sha256(data).hexdigest()
        validate(runs, args.system)
        n_cached = 0
        if (out / CACHE_DIR).is_dir():
            cache = Cache(out)
            for key, spec in {run_key(r, sha): r for r in runs}.items():
                rec, problem = cache.read(key, sha, complete=True, spec=spec)
                n_cached += rec is not None
                if problem:
                    print(f"mr-cosim sweep: warning: {cache.path(key)} {problem}; the run "
                          "would be computed again", file=sys.stderr)
        swept = swept_names(runs)
        from cosim.engine.results import finite_only
        for r in runs:
            print(json.dumps(finite_only({k: r[k] for k in swept} or r)[0], allow_nan=False))
        print(f"{len(runs)} runs, {n_cached} cached, {len(runs) - n_cached} to compute; "
              f"swept: {', '.join(swept) or 'nothing'}")
        return 0
    import_extra("distributed", "dask", "mr-cosim sweep (without --dry-run)")
    print(f"sweep: {len(runs)} runs into {out}"
          + (f" on {args.scheduler}" if args.scheduler else
             f" on {args.workers or default_workers()} local workers"), file=sys.stderr)
    try:
        result = run_sweep(runs, args.system, out, workers=args.workers,
                           scheduler=args.scheduler, retry_failed=args.retry_failed,
                           progress=False if args.no_progress else None,
                           plots=not args.no_plots, command=_command_line(), metric=metric,
                           format=args.format, dpi=args.dpi)
    except KeyboardInterrupt as exc:  # Interrupted: SIGINT or SIGTERM; cli.main: 130, 143
        res = getattr(exc, "result", None)
        for line in getattr(res, "bad_records", ()):
            print(f"mr-cosim sweep: warning: {line}", file=sys.stderr)
        how = f"by {exc.signal_name}" if isinstance(exc, Interrupted) else "(KeyboardInterrupt)"
        if res is None:
            done = "no run finished"
        else:
            computed = len(res.rows) - res.n_cached
            done = (f"{len(res.rows)} of {res.n_runs} runs finished ({res.n_cached} cached "
                    f"before, {computed} computed now, {res.n_failed} failed), kept in "
                    f"{out / CACHE_DIR} and {out / 'results.csv'}")
        print(f"\nmr-cosim sweep: interrupted {how}; {done}; the same command continues "
              "the sweep", file=sys.stderr)
        raise
    for line in result.bad_records:
        print(f"mr-cosim sweep: warning: {line}", file=sys.stderr)
    print(f"{result.n_runs} runs: {result.n_cached} cached, {result.n_submitted} computed, "
          f"{result.n_failed} failed, in {result.elapsed_s:.1f} s")
    for key, path in result.paths.items():
        print(f"wrote {path}")
    if result.n_failed:
        first = next(r for r in result.rows if r["status"] != "ok")
        print(f"first failure: {first['error']}", file=sys.stderr)
    return 0 if result.n_failed == 0 else 1
