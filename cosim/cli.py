"""``mr-cosim``: the command line of mr-suspension-cosim."""
from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

DEFAULT_FMU_DIR = Path("fmus")


def _version() -> str:
    try:
        from importlib.metadata import version
        return version("mr-suspension-cosim")
    except Exception:  # a source tree that is not installed
        return "(not installed)"


def _system_path(path: str) -> str:
    """The SSP to run; a missing default names the folder looked in and what builds it."""
    p = Path(path)
    if not p.exists():
        default = p == DEFAULT_FMU_DIR / p.name
        hint = (f"; run mr-cosim build in {Path.cwd()} first (it writes {p}), or give "
                "--system" if default else "")
        raise FileNotFoundError(f"no system file {p.absolute()}{hint}")
    return path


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


def _parse_set(items) -> dict:
    """``--set component.variable=value`` as ``{name: Text(value)}``: the value is read as
    the variable's type when the run checks it (cosim.params)."""
    from cosim.params import Text
    out = {}
    for item in items or ():
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ValueError(f"--set expects component.variable=value but was {item!r}")
        key, value = item.split("=", 1)
        out[key.strip()] = Text(value.strip())
    return out


def _parse_replace(items) -> dict:
    out = {}
    for item in items or ():
        if "=" not in item:
            raise ValueError(f"--replace expects COMPONENT=PATH.fmu but was {item!r}")
        name, path = item.split("=", 1)
        out[name.strip()] = path.strip()
    return out


def _road_from_args(args, duration: float):
    from cosim.master import _positive
    from cosim.road import generate_road, read_road_csv
    _positive("step", args.step, "s")  # named as the user gave it, before the road uses it
    _positive("duration", duration, "s")
    if args.road_csv:
        return read_road_csv(args.road_csv, speed_kmh=args.speed_kmh)
    # one step more than the run, so that the last communication point is covered exactly
    return generate_road(args.road_class, args.speed_kmh, duration=duration + args.step,
                         dt=args.step, seed=args.seed, mode=args.road_mode)


def _cmd_run(args) -> int:
    from cosim.algorithm import CosimError
    from cosim.lifecycle import Interrupted, exit_code
    from cosim.master import run
    from cosim.plots import plot_run
    out = Path(args.out)
    road = _road_from_args(args, args.duration)
    try:
        result = run(_system_path(args.system), scenario=args.scenario, road=road,
                     duration=args.duration,
                     step=args.step, algorithm=args.algorithm, out_dir=out,
                     extrapolation=args.extrapolation,
                     output_interval=args.output_interval, parameters=_parse_set(args.set),
                     record=args.record or None, progress=False if args.no_progress else None,
                     replace=_parse_replace(args.replace), core=args.core)
    except (CosimError, Interrupted, OSError) as exc:
        partial = getattr(exc, "result", None)
        if partial is None:
            raise
        if isinstance(exc, Interrupted):
            print(f"mr-cosim run: {exc}", file=sys.stderr)
        else:
            print(f"mr-cosim run: error: {partial.error}", file=sys.stderr)
        reached = partial.time_reached
        print(f"results up to t={reached:.6g} s are in {out} (summary.json: "
              f"\"status\": \"{partial.status}\")" if reached is not None else
              f"summary.json in {out} says \"status\": \"{partial.status}\"", file=sys.stderr)
        return exit_code(exc) if isinstance(exc, Interrupted) else 1
    if not args.no_plot:
        road_text = (f"road {args.road_csv}" if args.road_csv else
                     f"ISO 8608 class {args.road_class}, {args.speed_kmh:g} km/h, seed "
                     f"{args.seed}")
        display = result.display if result.display is not None else result.data()
        plot_run(display, out / "signals.png",
                 title=f"{args.scenario}, {road_text}, step {args.step:g} s")
    if args.json:
        print(json.dumps(result.summary(), allow_nan=False))
    else:
        m = result.metrics
        print(f"{args.scenario}: {result.n_steps} steps in {result.wall_time_s:.2f} s "
              f"({args.duration / result.wall_time_s:.1f} x real time, loop in "
              f"{'C' if result.loop == 'c' else 'Python'})")
        for key in ("body_acc_rms", "pitch_acc_rms", "roll_acc_rms", "body_acc_peak",
                    "pitch_acc_peak", "roll_acc_peak", "susp_travel_peak", "tyre_load_rms"):
            if key in m:
                print(f"  {key:<18} {m[key]:.4g}")
        print(f"wrote {out / 'timeseries.csv'}, {out / 'summary.json'}"
              + ("" if args.no_plot else f", {out / 'signals.png'}"))
    return 0


def _cmd_modes(args) -> int:
    from vehicle_fmu.physics import modal_analysis
    modes = modal_analysis()
    if args.json:
        print(json.dumps({"frequencies_hz": [m.frequency_hz for m in modes],
                          "modes": [m.label for m in modes]}))
        return 0
    names = ("z_g", "theta", "phi", "z_us_FL", "z_us_FR", "z_us_RL", "z_us_RR")
    print("Undamped natural frequencies of the 7-DOF vehicle (paper Sec. II.D)")
    print(f"{'#':>2} {'f [Hz]':>8}  {'mode':<26}" + "".join(f"{n:>9}" for n in names))
    for k, m in enumerate(modes, 1):
        print(f"{k:>2} {m.frequency_hz:8.3f}  {m.label:<26}"
              + "".join(f"{v:9.3f}" for v in m.shape))
    print("mode shapes normalised to a largest entry of 1 (m for heave and wheels, rad for "
          "pitch and roll)")
    return 0


def _cmd_damper_loops(args) -> int:
    from cosim.damper_loops import write_loops
    paths = write_loops(Path(args.out), amplitude=args.amplitude, frequency=args.frequency)
    print(f"wrote {paths['csv']}\nwrote {paths['png']}")
    return 0


def _cmd_identify_damper(args) -> int:
    from cosim.damper_identification import identify_default
    from damper_fmu.physics import DamperParams, equivalent_damping
    sigma_v, identified = identify_default()
    shipped = DamperParams()
    ceq = {f"{i:.2f}": equivalent_damping(shipped, i, sigma_v)
           for i in (0.0, 0.25, 0.5, 0.75, 1.0)}
    result = {
        "suspension_velocity_rms_m_per_s": sigma_v,
        "identified": {k: getattr(identified, k) for k in ("alpha_0", "alpha_1", "c_0", "c_1",
                                                           "beta", "delta")},
        "shipped_equivalent_damping_N_s_per_m": ceq,
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"RMS suspension velocity, passive car, ISO 8608 class D, 40 km/h: {sigma_v:.4f} m/s")
    print("identified coefficients: " + ", ".join(
        f"{k} = {v:.6g}" for k, v in result["identified"].items()))
    print("equivalent viscous damping of the shipped defaults [N*s/m]: " + ", ".join(
        f"{k} A: {v:.0f}" for k, v in ceq.items()))
    return 0


def _cmd_variables(args) -> int:
    from cosim.docs import fmu_names, variable_table
    names = args.fmu or fmu_names()
    unknown = [n for n in names if n not in fmu_names()]
    if unknown:
        raise ValueError(f"unknown FMU {unknown[0]!r}; the FMUs are {', '.join(fmu_names())}")
    for name in names:
        print(f"### {name}\n\n{variable_table(name)}\n")
    return 0


def _cmd_compare(args) -> int:
    from cosim import compare as cmp
    out = Path(args.out)
    command = "mr-cosim " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["compare"] else \
        f"mr-cosim compare --seeds {args.seeds} --duration {args.duration:g} --out {args.out}"
    result = cmp.compare(_system_path(args.system), seeds=args.seeds, duration=args.duration, step=args.step,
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

    p = sub.add_parser("build", help="build the FMUs into fmus/ (only what changed)")
    p.add_argument("--out", default=str(DEFAULT_FMU_DIR), help="output folder (default: fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser("run", help="run the full vehicle system on a road")
    p.add_argument("--system", default=str(DEFAULT_FMU_DIR / "FullVehicle.ssp"),
                   help="SSP file (default: fmus/FullVehicle.ssp)")
    p.add_argument("--scenario", default="combined",
                   help="parameter set of the SSP: passive, skyhook, combined, groundhook, "
                        "hybrid (default: combined)")
    p.add_argument("--road-class", default="D", help="ISO 8608 class A..H (default: D)")
    p.add_argument("--speed-kmh", type=float, default=40.0, help="vehicle speed (default: 40)")
    p.add_argument("--seed", type=int, default=1, help="road seed (default: 1)")
    p.add_argument("--road-mode", default="delayed", choices=("delayed", "independent"),
                   help="rear wheels on the front tracks delayed, or four independent tracks")
    p.add_argument("--road-csv", help="a measured road profile (CSV) instead of ISO 8608")
    p.add_argument("--duration", type=float, default=20.0, help="simulated time [s] (default 20)")
    p.add_argument("--step", type=float, default=0.001, help="communication step [s] "
                                                             "(default 0.001)")
    p.add_argument("--algorithm", default="gauss-seidel", choices=("gauss-seidel", "jacobi"))
    p.add_argument("--extrapolation", default=None, choices=("midpoint", "none"),
                   help="gauss-seidel: extrapolate the inputs that lag a step (the damper "
                        "forces) to the step's midpoint (default midpoint; jacobi: none)")
    p.add_argument("--output-interval", type=float, default=None,
                   help="recording interval [s] (default: every step)")
    p.add_argument("--core", default="auto", choices=("auto", "c", "python"),
                   help="the stepping loop: in C where it is installed (default), or "
                        "always C, or Python; the numbers are the same")
    p.add_argument("--record", action="extend", nargs="+", metavar="COMPONENT.VARIABLE",
                   help="variables to record, repeatable (default: what the paper's "
                        "evaluation needs)")
    p.add_argument("--set", action="extend", nargs="+", metavar="COMPONENT.VARIABLE=VALUE",
                   help="parameter overrides on top of the scenario, repeatable; each value "
                        "is read as its variable's type (true/false, a whole number, a "
                        "number)")
    p.add_argument("--replace", action="append", metavar="COMPONENT=PATH.fmu",
                   help="run with another FMU in place of a component, e.g. "
                        "controller=MyController.fmu (repeatable)")
    p.add_argument("--out", required=True, help="output folder (one run at a time)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--no-plot", action="store_true", help="do not draw signals.png")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (there is none when stderr is not a terminal)")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("compare", help="the paper's evaluation: passive, skyhook and combined "
                                       "on the same roads, beside the paper's numbers")
    p.add_argument("--system", default=str(DEFAULT_FMU_DIR / "FullVehicle.ssp"))
    p.add_argument("--seeds", type=int, default=5, help="road realisations (default 5)")
    p.add_argument("--duration", type=float, default=20.0, help="per run [s] (default 20)")
    p.add_argument("--step", type=float, default=0.001, help="communication step [s]")
    p.add_argument("--road-class", default="D")
    p.add_argument("--speed-kmh", type=float, default=40.0)
    p.add_argument("--road-mode", default="delayed", choices=("delayed", "independent"))
    p.add_argument("--out", default="results/compare", help="report folder "
                                                           "(default results/compare)")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.add_argument("--evidence", action="store_true",
                   help="also run the variants that explain the differences from the paper")
    p.add_argument("--evidence-seeds", type=int, default=3)
    p.add_argument("--convergence", action="store_true",
                   help="also show the co-simulation error against the communication step "
                        "(monolithic reference)")
    p.add_argument("--convergence-duration", type=float, default=5.0)
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("modes", help="undamped natural frequencies and mode shapes")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_modes)

    p = sub.add_parser("damper-loops", help="force-displacement and force-velocity loops "
                                            "(the paper's Fig. 3) as PNG and CSV")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--amplitude", type=float, default=0.004, help="amplitude [m] (default 0.004)")
    p.add_argument("--frequency", type=float, default=4.0, help="frequency [Hz] (default 4)")
    p.set_defaults(func=_cmd_damper_loops)

    p = sub.add_parser("identify-damper", help="identify the MR damper coefficients and "
                                               "print the equivalent damping they give")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_identify_damper)

    p = sub.add_parser("variables", help="the FMUs' variable tables in Markdown")
    p.add_argument("fmu", nargs="*", help="FMU name(s) (default: all)")
    p.set_defaults(func=_cmd_variables)

    from cosim.bench import add_parser as add_bench_parser
    from cosim.export import add_parser as add_export_system_parser
    from cosim.sweep.cli import add_parser as add_sweep_parser
    from cosim.validate import add_parser as add_validate_parser
    add_validate_parser(sub)
    add_sweep_parser(sub)
    add_bench_parser(sub)
    add_export_system_parser(sub)
    from cosim.twins import add_parser as add_twins_parser
    add_twins_parser(sub)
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
    from cosim.algorithm import CosimError
    from cosim.lifecycle import (Interrupted, OutputFolderBusy, deferred_signals, exit_code,
                                 os_error_message, pending_signal)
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
        if isinstance(exc, (ValueError, FileNotFoundError)) and not isinstance(exc, OSError) \
                or isinstance(exc, FileNotFoundError):
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if isinstance(exc, OSError):
            print(f"{prog}: error: {os_error_message(exc)}", file=sys.stderr)
            return EXIT_FAILED
        if isinstance(exc, (CosimError, OutputFolderBusy)):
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
