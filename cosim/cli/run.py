"""``mr-cosim run``: one run of an SSP system, the car or any other."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from cosim.cli.common import (DEFAULT_SYSTEM, Given, given_options, parse_replace, parse_set,
                              system_path)
from cosim.errors import UsageError

#: The levels of --log-level, from the most to the least said.
LOG_LEVELS = ("debug", "info", "warning", "error")
#: What --duration is when neither it nor --stop-time is given [s].
DEFAULT_DURATION = 20.0


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="run an SSP system: the full vehicle on a road, or any "
                                   "FMI 2.0 co-simulation system",
                       description="Run an SSP system of FMI 2.0 co-simulation FMUs. The "
                                   "car (a system with a 'vehicle' component) is driven over "
                                   "a road and gets the paper's metrics; any other system "
                                   "runs as it is, its own inputs fed by --input, recording "
                                   "every output.")
    p.add_argument("--system", default=str(DEFAULT_SYSTEM),
                   help="SSP file (default: fmus/FullVehicle.ssp)")
    p.add_argument("--scenario", default=None,
                   help="parameter set of the SSP; the car's: passive, skyhook, combined, "
                        "groundhook, hybrid; 'none' applies no set (default: combined for "
                        "the car; for any other system the SSD's default binding, its "
                        "system-level ParameterBinding or else its components' inline "
                        "bindings, as libcosim applies them)")
    p.add_argument("--input", metavar="CSV",
                   help="a system that is not the car: a CSV (time first, one column per "
                        "system input) that feeds the system's own inputs, linearly "
                        "interpolated")
    p.add_argument("--road-class", default="D", action=Given,
                   help="ISO 8608 class A..H (default: D)")
    p.add_argument("--speed-kmh", type=float, default=40.0, action=Given,
                   help="vehicle speed (default: 40)")
    p.add_argument("--seed", type=int, default=1, action=Given, help="road seed (default: 1)")
    p.add_argument("--road-mode", default="delayed", action=Given,
                   choices=("delayed", "independent", "coherent"),
                   help="independent left and right tracks, the rear wheels on the front "
                        "tracks delayed (default, the paper's); or four independent tracks; "
                        "or left and right coherent as an isotropic road (Dodds & Robson "
                        "1973), the rear wheels on them delayed")
    p.add_argument("--road-csv", action=Given, help="a measured road profile (CSV) instead of ISO 8608")
    p.add_argument("--start-time", type=float, default=0.0, metavar="T0",
                   help="start time [s] (default 0); the car's road is the one of the run "
                        "from 0, entered at T0")
    p.add_argument("--stop-time", type=float, default=None, metavar="T1",
                   help="stop time [s] (default: start time + duration); with --duration, "
                        "the two must agree")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time [s], stop time minus start time (default 20, or "
                        "what --stop-time gives)")
    p.add_argument("--step", type=float, default=0.001, help="communication step [s] "
                                                             "(default 0.001)")
    p.add_argument("--algorithm", default="gauss-seidel", choices=("gauss-seidel", "jacobi"),
                   help="co-simulation algorithm: the FMUs one after the other on the newest "
                        "values (default), or all from the values of t_k (libcosim's)")
    p.add_argument("--extrapolation", default=None, choices=("midpoint", "none"),
                   help="gauss-seidel: extrapolate the inputs that lag a step (the damper "
                        "forces) to the step's midpoint (default midpoint; jacobi: none)")
    p.add_argument("--output-interval", type=float, default=None,
                   help="recording interval [s] (default: every step)")
    p.add_argument("--core", default="auto", choices=("auto", "c", "python"),
                   help="the stepping loop: in C where it is installed (default), or "
                        "always C, or Python; the numbers are the same")
    p.add_argument("--record", action="extend", nargs="+", metavar="COMPONENT.VARIABLE",
                   help="variables to record, repeatable; a glob pattern ('vehicle.a_*', "
                        "'damper_??.F', quoted for the shell) stands for every input and "
                        "output it matches, and one that matches none is refused (default: "
                        "the car: what the paper's evaluation needs; any other system: every "
                        "output)")
    p.add_argument("--set", action="extend", nargs="+", metavar="COMPONENT.VARIABLE=VALUE",
                   help="parameter overrides on top of the scenario, repeatable; each value "
                        "is read as its variable's type (true/false, a whole number, a "
                        "number); on the car also its names as sweeps take them: alpha, "
                        "strategy, i_max (controller and dampers), damper.X (the four "
                        "dampers)")
    p.add_argument("--output-file", metavar="PATH",
                   help="also write the recorded rows to PATH, its extension picking the "
                        "format: .csv FMI cross-check CSV (as timeseries.csv), .mat the "
                        "MAT-file of Modelica tools (Dymola, OpenModelica)")
    p.add_argument("--fmi-log", action="store_true",
                   help="log every FMI call with its arguments and status, and the FMUs' "
                        "own messages with every log category on, to stderr (at debug; the "
                        "Python loop runs)")
    p.add_argument("--log-level", choices=LOG_LEVELS, default=None,
                   help="what the master logs to stderr: debug, info, warning, error "
                        "(default: warnings and errors only; debug with --fmi-log)")
    p.add_argument("--replace", action="append", metavar="COMPONENT=PATH.fmu",
                   help="run with another FMU in place of a component, e.g. "
                        "controller=MyController.fmu (repeatable)")
    p.add_argument("--out", required=True, help="output folder (one run at a time)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--no-plot", action="store_true", help="do not draw signals.png")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (there is none when stderr is not a terminal)")
    from cosim.figures.style import add_figure_options
    add_figure_options(p)
    p.set_defaults(func=_cmd_run)



#: The options that make the car's road.
_ROAD_OPTIONS = ("road_class", "speed_kmh", "seed", "road_mode", "road_csv")


def _road_from_args(args, until: float):
    """The car's road from time 0 up to ``until`` [s] (the run's stop time) and one step."""
    from cosim.car.road import RoadSpec
    from cosim.car.road_csv import read_road_csv
    if args.road_csv:
        return read_road_csv(args.road_csv, speed_kmh=args.speed_kmh,
                             until=RoadSpec.length(until, args.step))
    return RoadSpec(args.road_class, args.speed_kmh, seed=args.seed,
                    mode=args.road_mode).for_run(until, args.step)


def run_times(start: float, stop, duration) -> tuple:
    """``(start time, duration)`` [s] from --start-time, --stop-time and --duration (either
    of the last two may be None); a stop time not after the start, or a duration that
    contradicts the two times, is refused naming the options."""
    import math
    if stop is None:
        return start, DEFAULT_DURATION if duration is None else duration
    if not math.isfinite(stop) or not stop > start:
        raise UsageError(f"--stop-time must be a finite time after --start-time ({start!r} "
                         f"s) but was {stop!r} s")
    span = stop - start
    if duration is not None and not math.isclose(duration, span, rel_tol=1e-12,
                                                 abs_tol=1e-12):
        raise UsageError(f"--duration {duration!r} s contradicts --start-time {start!r} s "
                         f"and --stop-time {stop!r} s, which make {span!r} s; give "
                         "--stop-time or --duration, or values that agree")
    return start, span


def expand_record(patterns, ex) -> list:
    """--record's names, each glob pattern (``*``, ``?``, ``[...]``, `fnmatch`) replaced by
    the system's inputs and outputs it matches, in the system's order, each name once; a
    pattern that matches nothing is refused, naming it."""
    from fnmatch import fnmatchcase
    if not patterns:
        return None
    candidates = list(ex.system.inputs) + [
        f"{c.name}.{v.name}" for c in ex.system.components
        for v in ex.model_descriptions[c.name].modelVariables
        if v.causality in ("input", "output") and v.type != "String"]
    out = []
    for pattern in patterns:
        if not any(ch in pattern for ch in "*?["):
            matched = [pattern]  # a plain name: checked, with "did you mean", by the run
        else:
            matched = [n for n in candidates if fnmatchcase(n, pattern)]
            if not matched:
                raise UsageError(f"--record {pattern!r} matches no input or output of "
                                 f"{ex.source} ({len(candidates)} of them, e.g. "
                                 f"{', '.join(candidates[:3])}); the pattern is matched as "
                                 "fnmatch does, case-sensitive")
        out.extend(n for n in matched if n not in out)
    return out


def _logging_to_stderr(level):
    """A context: the ``cosim`` logger to stderr at ``level`` (one of `LOG_LEVELS`), as it
    was afterwards; None changes nothing."""
    import contextlib
    import logging

    @contextlib.contextmanager
    def context():
        if level is None:
            yield
            return
        logger = logging.getLogger("cosim")
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("mr-cosim run: %(levelname)s: %(message)s"))
        before = logger.level
        logger.addHandler(handler)
        logger.setLevel(getattr(logging, level.upper()))
        try:
            yield
        finally:
            logger.removeHandler(handler)
            logger.setLevel(before)
    return context()


def _figure_failed(result, out: Path, figure: Path, exc: OSError) -> None:
    """The figure could not be written: summary.json says "failed" and why (the series and
    metrics are complete); no half-written figure is left."""
    import contextlib

    from cosim.engine.lifecycle import os_error_message
    from cosim.engine.results import write_summary
    with contextlib.suppress(OSError):
        figure.unlink()
    result.status = "failed"
    result.error = os_error_message(exc, f"writing the figure {figure.name}")
    try:
        write_summary(out, result)
    except OSError:  # no room for the new one either: no summary rather than the old "ok"
        with contextlib.suppress(OSError):
            (out / "summary.json").unlink()


def _cmd_run(args) -> int:
    """Any FMI 2.0 co-simulation SSP; the car (a system with a ``vehicle`` component) gets
    its road, its default recording and its metrics (cosim.car.experiment)."""
    from cosim.car import experiment as car
    from cosim.errors import CosimError, Interrupted
    from cosim.engine.lifecycle import exit_code
    from cosim.engine.execution import Execution, run_guarded
    from cosim.engine.inputs import TableInputs
    from cosim.figures.style import check_dpi
    from cosim.engine.results import result_format
    out = Path(args.out)
    given = given_options(args, _ROAD_OPTIONS)
    check_dpi(args.dpi)
    t0, duration = run_times(args.start_time, args.stop_time, args.duration)
    if args.output_file:
        result_format(args.output_file)  # a wrong extension is named before the run
    level = args.log_level or ("debug" if args.fmi_log else None)
    if args.fmi_log and level != "debug":
        raise UsageError(f"--fmi-log logs at debug, which --log-level {level} hides; leave "
                         "out --log-level or give --log-level debug")
    system = system_path(args.system)
    kind = {}

    def work():
        with Execution(system, duration=duration, step=args.step, t0=t0,
                       algorithm=args.algorithm, extrapolation=args.extrapolation,
                       output_interval=args.output_interval, core=args.core,
                       replace=parse_replace(args.replace), fmi_log=args.fmi_log) as ex:
            is_car = car.is_car(ex)
            common = dict(parameters=parse_set(args.set, is_car, system),
                          record=expand_record(args.record, ex),
                          out_dir=out, progress=False if args.no_progress else None)
            if is_car:
                kind["car"] = True
                if args.input:
                    where = ("comes from --road-class, --seed, --road-mode or --road-csv"
                             if ex.system.inputs else "is inside it (a RoadPlayback FMU)")
                    raise UsageError(f"--input {args.input}: {system} is the car, whose road "
                                     f"{where}; --input feeds a system that is not the car")
                if not ex.system.inputs and given:
                    raise UsageError(f"{', '.join(given)}: {system} has "
                                     "its road inside it (a RoadPlayback FMU, no road "
                                     "inputs), which no road option changes; leave them out, "
                                     "or run a system that takes its road as inputs "
                                     "(fmus/FullVehicle.ssp)")
                road = _road_from_args(args, t0 + duration) if ex.system.inputs else None
                return car.run_on(ex, scenario=args.scenario or "combined", road=road,
                                  **common)
            kind["car"] = False
            if given:
                raise UsageError(f"{', '.join(given)}: {system} is not the "
                                 "car (it has no 'vehicle' component), so it has no road; feed "
                                 "its inputs with --input CSV")
            inputs = None
            if args.input:
                from cosim.engine.inputs import read_input_csv
                inputs = TableInputs(read_input_csv(args.input, until=t0 + duration + args.step),
                                     source=str(args.input))
            return ex.run(scenario=args.scenario, inputs=inputs, **common)

    try:
        with _logging_to_stderr(level):
            result = run_guarded(out, work)
    except (CosimError, Interrupted, OSError) as exc:
        partial = getattr(exc, "result", None)
        if partial is None:
            raise
        if isinstance(exc, Interrupted):
            print(f"mr-cosim run: {exc}", file=sys.stderr)
        else:
            print(f"mr-cosim run: error: {partial.error}", file=sys.stderr)
        reached = partial.time_reached
        said = (f"summary.json: \"status\": \"{partial.status}\""
                if (out / "summary.json").exists() else "no summary.json: it could not be "
                "written")
        print(f"results up to t={reached:.6g} s are in {out} ({said})" if reached is not None
              else f"{said} in {out}", file=sys.stderr)
        return exit_code(exc) if isinstance(exc, Interrupted) else 1
    is_car = kind.get("car", False)
    scenario = result.settings.scenario
    free = result.settings.unconnected_inputs
    if free:
        print("mr-cosim run: info: inputs that no connection drives keep their start values: "
              + ", ".join(f"{k} = {v!r}" for k, v in free.items()), file=sys.stderr)
    if result.status == "terminated":
        print(f"mr-cosim run: {result.ended_by['message']}; the run ends there, everything "
              "recorded up to it is kept", file=sys.stderr)
    drawn = is_car and not args.no_plot
    if drawn:
        from cosim.figures.run import plot_run
        from cosim.figures.signals import system_variables
        road = result.settings.inputs
        road_text = (f"road {args.road_csv}" if args.road_csv else
                     f"ISO 8608 class {args.road_class}, {args.speed_kmh:g} km/h, seed "
                     f"{args.seed}" if road.get("source") not in (None, "flat") else
                     "road inside the system")
        display = result.display if result.display is not None else result.data()
        figure = out / f"signals.{args.format}"
        try:
            figure = plot_run(display, figure, dpi=args.dpi,
                              title=f"{scenario}, {road_text}, step {args.step:g} s",
                              variables=system_variables(result.settings.system))
        except OSError as exc:  # a full disk: the run is kept, summary.json says so
            _figure_failed(result, out, figure, exc)
            raise
    if args.output_file:
        result.save(Path(args.output_file))
    if args.json:
        print(json.dumps(result.summary(), allow_nan=False))
    else:
        m = result.metrics
        ended = f" (ended at t={result.time_reached:.6g} s)" \
            if result.status == "terminated" else ""
        print(f"{scenario or 'run'}{ended}: {result.n_steps} steps in {result.wall_time_s:.2f} s "
              f"({duration / result.wall_time_s:.1f} x real time, loop in "
              f"{'C' if result.loop == 'c' else 'Python'})")
        for key in ("body_acc_rms", "pitch_acc_rms", "roll_acc_rms", "body_acc_peak",
                    "pitch_acc_peak", "roll_acc_peak", "susp_travel_peak", "tyre_load_rms"):
            if key in m:
                print(f"  {key:<18} {m[key]:.4g} {result.units.get(key, '')}")
        if not is_car:
            print(f"  recorded {len(result.units) - 1} signals (mr-cosim plot {out} "
                  "draws them)")
        print(f"wrote {out / 'timeseries.csv'}, {out / 'summary.json'}"
              + (f", {figure}" if drawn else "")
              + (f", {args.output_file}" if args.output_file else ""))
    return 0
