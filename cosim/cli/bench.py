"""``mr-cosim bench``: the command line of the speed and memory figures
(`cosim.studies.bench`)."""
from __future__ import annotations

import json
import sys
import time


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("bench", help="speed and memory figures of the master",
                              description="Measure on this machine: real-time factors and "
                                          "time per step of the Python and native systems, "
                                          "the overhead against other masters (libcosimpy, "
                                          "fmpy's simulate_ssp), the peak memory of a long "
                                          "recorded run, reading a large road CSV, and sweep "
                                          "throughput; each beside its target. Run it on a "
                                          "quiet machine.")
    from cosim.car.experiment import DEFAULT_SYSTEM
    p.add_argument("--system", default=str(DEFAULT_SYSTEM),
                   help="SSP file (default: fmus/FullVehicle.ssp)")
    p.add_argument("--duration", type=float, default=20.0,
                   help="simulated time of each timed run [s] (default 20)")
    p.add_argument("--memory-duration", type=float, default=3600.0,
                   help="simulated time of the memory run [s] (default one hour)")
    p.add_argument("--memory-step", type=float, default=0.005,
                   help="communication step of the memory run [s] (default 5 ms)")
    p.add_argument("--no-other-masters", action="store_true",
                   help="skip libcosimpy and fmpy simulate_ssp")
    p.add_argument("--throughput-runs", type=int, default=8,
                   help="runs per throughput measurement (0: skip)")
    p.add_argument("--no-native", action="store_true",
                   help="skip the native twins (FullVehicleNative.ssp beside --system)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.set_defaults(func=_cmd_bench)


def _cmd_bench(args) -> int:
    from cosim.studies.bench import run_bench
    from cosim.studies.bench_report import table
    if args.throughput_runs:
        from cosim.errors import import_extra
        import_extra("distributed", "dask", "mr-cosim bench's sweep throughput "
                     "(--throughput-runs 0 skips it)")
    started = time.perf_counter()
    figures = run_bench(args.system, duration=args.duration,
                        memory_duration=args.memory_duration, memory_step=args.memory_step,
                        other_masters=not args.no_other_masters,
                        throughput_runs=args.throughput_runs, native=not args.no_native,
                        log=(lambda *_: None) if args.json else
                        (lambda m: print(m, file=sys.stderr)))
    figures["bench_wall_s"] = time.perf_counter() - started
    if args.json:
        from cosim.engine.results import strict_json
        print(json.dumps(strict_json(figures), allow_nan=False))
    else:
        print(table(figures))
    return 0
