"""``mr-cosim bench``: the speed and memory figures of the master, in one run on one machine.

Every figure is measured when the command runs; nothing is stored. The full system
(vehicle, four dampers, controller, road) over 20 s of simulated time:

- our master at communication steps of 0.5, 1, 2 and 5 ms: wall time, microseconds per
  step, real-time factor, and the error of the RMS and of the time series of body heave,
  pitch and roll acceleration against the monolithic reference (``cosim.car.reference``);
- the same FMUs and system in libcosimpy and in fmpy's ``simulate_ssp`` at 1 ms (the
  self-contained SSP with the road as an FMU): the ratio of their wall time to ours;
- the time spent inside the FMI calls, so that the master's own overhead shows as a share
  of the loop;
- the peak memory of a one-hour simulated run with recording on (in a child process);
- the cost of loading and instantiating the FMUs, separately from stepping;
- the sweep throughput in runs per minute on one and on two Dask workers (`throughput`:
  the batch runner of ``mr-cosim sweep``, `cosim.runs.batch`);
- the native (C) twins (``FullVehicleNative.ssp`` and ``FullVehicleRoadNative.ssp`` beside
  the system, which ``mr-cosim build`` writes where a C compiler is found): our master at
  1 ms with metrics only (no recording), libcosimpy on the native self-contained SSP, and
  the sweep throughput of the native system. Without the native systems these figures are
  skipped and the report says so.

Targets for the native car: at least 300 x real time at 1 ms and at least 10 x
libcosimpy on the same FMUs. The report prints the figures against them; no test asserts
a speed.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Optional

from cosim.errors import UsageError

DEFAULT_STEPS = (0.0005, 0.001, 0.002, 0.005)
#: Beside the bench's system: the same car of native (C) twins, road as system inputs, and
#: the self-contained one with the road as an FMU (``cosim.car.system``'s native system names).
NATIVE_SSP = "FullVehicleNative.ssp"
NATIVE_ROAD_SSP = "FullVehicleRoadNative.ssp"
#: Issue 12's targets for the native car at 1 ms (printed against, never asserted).
NATIVE_RTF_TARGET = 300.0
NATIVE_LIBCOSIM_TARGET = 10.0


_TIMED_SIGNALS = ("vehicle.a_g", "vehicle.alpha_theta", "vehicle.alpha_phi")


def _best_of(system, road, duration: float, step: float, scenario: str, repeats: int,
             core: str = "auto", record=_TIMED_SIGNALS, phases: bool = False) -> dict:
    """Wall time (the whole ``run()`` call: reading the SSP, loading, initialising,
    stepping, closing) and microseconds per step (stepping only), each the best of
    ``repeats`` runs; with ``phases`` also the best of each phase of ``RunResult.timing``
    (``read_s``, ``load_s``, ``init_s``, ``step_s``, ``close_s``)."""
    from cosim.car.experiment import run
    runs = [run(system, scenario=scenario, road=road, duration=duration, step=step,
                record=record, core=core) for _ in range(repeats)]
    wall = min(r.wall_time_s for r in runs)
    out = {"wall_s": wall, "rtf": duration / wall, "loop": runs[0].loop,
           "us_per_step": 1e6 * min(r.timing["step_s"] for r in runs) / round(duration / step)}
    if phases:
        out["phases_s"] = {k: min(r.timing[k] for r in runs) for k in runs[0].timing}
    return out


def _master_figures(system, duration: float, steps, scenario: str, repeats: int) -> dict:
    """Errors from one run per step (the runs are deterministic), times from
    :func:`_best_of`."""
    from cosim.studies.compare import convergence
    from cosim.car.road import generate_road
    conv = convergence(system, steps=steps, duration=duration, scenario=scenario)
    road = generate_road("D", 40.0, duration=duration + max(steps), dt=min(min(steps), 0.001),
                         seed=1)
    rows = [{"step_ms": r["step"] * 1e3,
             **_best_of(system, road, duration, r["step"], scenario, repeats),
             **{k: v for k, v in r.items() if k.endswith("error")}}
            for r in conv["steps"]]
    return {"rows": rows, "reference_wall_s": conv["reference_wall_time_s"],
            "repeats": repeats}


def _python_loop(system, duration: float, scenario: str, repeats: int) -> dict:
    """The same run at 1 ms with the stepping loop in Python (the fallback where the C
    loop is not built): what the C loop saves."""
    from cosim.car.road import generate_road
    road = generate_road("D", 40.0, duration=duration + 0.001, dt=0.001, seed=1)
    return _best_of(system, road, duration, 0.001, scenario, repeats, core="python")


def _overhead(system, duration: float, scenario: str) -> dict:
    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    road = generate_road("D", 40.0, duration=duration + 0.001, dt=0.001, seed=1)
    plain = run(system, scenario=scenario, road=road, duration=duration, record=())
    timed = run(system, scenario=scenario, road=road, duration=duration, record=(), timed=True)
    step_s, fmi_s = timed.timing["step_s"], timed.timing["fmi_s"]
    return {"step_s": plain.timing["step_s"], "read_s": plain.timing["read_s"],
            "load_s": plain.timing["load_s"], "init_s": plain.timing["init_s"],
            "close_s": plain.timing["close_s"], "timed_step_s": step_s, "fmi_s": fmi_s,
            "overhead_share": max(0.0, 1.0 - fmi_s / step_s), "loop": timed.loop}


#: The children's own peak memory: Linux keeps ru_maxrss across fork and exec (a child
#: started from a big process reports at least the parent's size), so it is read from the
#: kernel's high-water mark of the process's own memory map, VmHWM, where there is one.
_PEAK_RSS = """
def peak_rss_mb():
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
"""

_MEMORY_CHILD = _PEAK_RSS + """
import json, resource, sys, tempfile
from cosim.car.experiment import run
from cosim.car.road import generate_road
system, duration, step = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
road = generate_road("D", 40.0, duration=duration + step, dt=step, seed=1)
with tempfile.TemporaryDirectory() as out:
    result = run(system, scenario="combined", road=road, duration=duration, step=step,
                 out_dir=out, progress=False)
    rows = result.n_steps + 1
print(json.dumps({"peak_rss_mb": peak_rss_mb(),
                  "rows": rows, "wall_s": result.wall_time_s}))
"""


def peak_memory(system, duration: float = 3600.0, step: float = 0.005) -> dict:
    """Peak resident memory of a child process that runs ``duration`` s recording every
    step to CSV (the default recording), road included."""
    proc = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, str(system), str(duration),
                           str(step)], capture_output=True, text=True, timeout=7200)
    if proc.returncode != 0:
        raise RuntimeError(f"memory run failed: {proc.stderr[-2000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out.update({"duration_s": duration, "step_s": step})
    return out


_CLI_MEMORY_CHILD = _PEAK_RSS + """
import json, resource, sys, tempfile, time
from cosim.cli.main import main
system, duration, step = sys.argv[1], sys.argv[2], sys.argv[3]
with tempfile.TemporaryDirectory() as out:
    started = time.perf_counter()
    code = main(["run", "--system", system, "--duration", duration, "--step", step,
                 "--out", out])
    wall = time.perf_counter() - started
print(json.dumps({"peak_rss_mb": peak_rss_mb(),
                  "exit_code": code, "wall_s": wall}))
"""

_ROAD_CSV_CHILD = _PEAK_RSS + """
import json, os, resource, sys, time
from cosim.car.road_csv import read_road_csv
started = time.perf_counter()
road = read_road_csv(sys.argv[1])
print(json.dumps({"peak_rss_mb": peak_rss_mb(),
                  "read_s": time.perf_counter() - started, "rows": len(road.time),
                  "file_mb": os.path.getsize(sys.argv[1]) / 1e6}))
"""


def _child_json(code: str, *args, timeout: float = 7200) -> dict:
    """Run ``code`` in a fresh interpreter (its own peak memory: a child started by
    exec, not a fork of this process) and return the JSON of its last line."""
    proc = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"the measuring child failed: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def cli_peak_memory(system, duration: float = 3600.0, step: float = 0.005) -> dict:
    """Whole-process peak memory of ``mr-cosim run`` (road, run with recording to CSV,
    summary and the figure) over ``duration`` s at ``step``."""
    out = _child_json(_CLI_MEMORY_CHILD, system, duration, step)
    out.update({"duration_s": duration, "step_s": step})
    return out


def road_csv_read(duration: float = 1000.0, dt: float = 0.001) -> dict:
    """Time and peak memory of reading a measured road CSV (``duration`` s at ``dt``,
    written with full precision: about 94 MB for 1000 s at 1 ms) in a fresh process."""
    from cosim.engine.lifecycle import temporary_directory
    from cosim.car.road import generate_road
    with temporary_directory("bench") as tmp:
        path = generate_road("D", 40.0, duration=duration, dt=dt, seed=1).to_csv(
            tmp / "road.csv")
        return _child_json(_ROAD_CSV_CHILD, path)


def native_systems(system) -> tuple:
    """``(FullVehicleNative.ssp, FullVehicleRoadNative.ssp)`` beside ``system``;
    FileNotFoundError naming what is missing and what builds it."""
    folder = Path(system).parent
    paths = (folder / NATIVE_SSP, folder / NATIVE_ROAD_SSP)
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"the native systems {', '.join(missing)} are missing; "
                                f"mr-cosim build writes them where a C compiler is found")
    return paths


def _native_figures(system, duration: float, scenario: str, repeats: int,
                    other_masters: bool, throughput_runs: int, log) -> dict:
    """The native car: our master at 1 ms, metrics only (``record=()``), best of
    ``repeats``; libcosimpy on the native self-contained SSP at 1 ms and our master on that
    same file; the native sweep throughput. ``{"skipped": reason}`` without the native
    systems."""
    from cosim.car.road import generate_road
    try:
        native, native_road = native_systems(system)
    except FileNotFoundError as exc:
        log(f"native twins: skipped ({exc})")
        return {"skipped": str(exc)}
    out = {"system": str(native), "road_system": str(native_road)}
    log("the native twins in our master at 1 ms, metrics only ...")
    road = generate_road("D", 40.0, duration=duration + 0.001, dt=0.001, seed=1)
    out["master_1ms"] = _best_of(native, road, duration, 0.001, scenario, repeats,
                                 record=(), phases=True)
    if other_masters:
        log("libcosimpy on the native self-contained SSP ...")
        # the road FMU of the self-contained SSP plays 20 s (cosim.build.python_fmus.default_road)
        lc_duration = min(duration, 20.0)
        others = bench_other_masters(system, duration=lc_duration, step=0.001,
                                     road_ssp=native_road, masters=("libcosim",))
        out["other_masters"] = others
        out["master_road_ssp_1ms"] = _best_of(native_road, None, lc_duration, 0.001, scenario,
                                              repeats, record=(), phases=True)
    if throughput_runs:
        log("native sweep throughput on 1 and 2 Dask workers ...")
        out["throughput_runs_per_min_1_worker"] = throughput(native, n_runs=throughput_runs,
                                                             workers=1)
        out["throughput_runs_per_min_2_workers"] = throughput(native, n_runs=throughput_runs,
                                                              workers=2)
    return out


def throughput(system, n_runs: int = 8, workers: int = 1, duration: float = 2.0,
               step: float = 0.001, scenario: str = "combined",
               scheduler: Optional[str] = None, repeats: int = 1) -> float:
    """Runs per minute of ``n_runs`` identical runs (``duration`` s each) through the batch
    runner (`cosim.runs.batch.Batch`, the one ``mr-cosim sweep`` uses) on a fresh local cluster
    of ``workers`` workers (or on ``scheduler``), after one warm-up run per worker (the
    cluster's start and each worker's first load are not counted). With ``repeats`` > 1
    the batch is timed that many times and the best rate is returned (the usual guard
    against other load on the machine)."""
    from cosim.runs.batch import Batch, Job
    for name, value in (("n_runs (--throughput)", n_runs), ("repeats (--repeats)", repeats)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise UsageError(f"{name} must be a whole number >= 1 but was {value!r}")
    job = Job({"scenario": scenario, "duration": duration, "step": step})
    best = 0.0
    with Batch(system, workers=workers, scheduler=scheduler) as batch:
        batch.warm_up(job.spec)
        for _ in range(repeats):
            t0 = time.perf_counter()
            records = batch.run([job] * n_runs)
            elapsed = time.perf_counter() - t0
            bad = [r["error"] for r in records if r["status"] != "ok"]
            if bad:
                raise RuntimeError(f"throughput: {len(bad)} runs failed: {bad[0]}")
            best = max(best, 60.0 * n_runs / elapsed)
    return best


def run_bench(system, duration: float = 20.0, steps=DEFAULT_STEPS, scenario: str = "combined",
              memory_duration: float = 3600.0, memory_step: float = 0.005,
              other_masters: bool = True, throughput_runs: int = 8, repeats: int = 3,
              native: bool = True, log=print) -> dict:
    from cosim.engine.params import positive
    # every figure of the benchmark checked before the first run (an hour of runs later
    # is too late to hear that the last one cannot be made)
    duration = positive("duration (--duration)", duration, "s")
    memory_duration = positive("memory_duration (--memory-duration)", memory_duration, "s")
    memory_step = positive("memory_step (--memory-step)", memory_step, "s")
    if isinstance(throughput_runs, bool) or not isinstance(throughput_runs, int) \
            or throughput_runs < 0:
        raise UsageError(f"throughput_runs (--throughput-runs) must be a whole number >= 0 "
                         f"(0 skips it) but was {throughput_runs!r}")
    figures = {"system": str(system), "scenario": scenario, "duration_s": duration,
               "python": sys.version.split()[0]}
    log("master at each communication step, against the monolithic reference ...")
    figures["master"] = _master_figures(system, duration, steps, scenario, repeats)
    log("the same with the stepping loop in Python ...")
    figures["python_loop_1ms"] = _python_loop(system, duration, scenario, repeats)
    log("time inside the FMI calls ...")
    over = _overhead(system, duration, scenario)
    figures["overhead"] = over
    one_ms = next(r for r in figures["master"]["rows"] if abs(r["step_ms"] - 1.0) < 1e-9)
    figures.update({"rtf_1ms": one_ms["rtf"], "us_per_step_1ms": one_ms["us_per_step"],
                    "loop": one_ms["loop"], "overhead_share": over["overhead_share"],
                    "load_s": over["read_s"] + over["load_s"] + over["init_s"]})
    if other_masters:
        log("libcosimpy and fmpy's simulate_ssp on the self-contained SSP ...")
        others = bench_other_masters(system, duration=min(duration, 20.0), step=0.001)
        figures["other_masters"] = others
        ours = one_ms["wall_s"]
        figures["speedup_vs_libcosim"] = others["libcosim_wall_s"] / ours
        figures["speedup_vs_fmpy_ssp"] = others["fmpy_ssp_wall_s"] / ours
    log(f"peak memory of a {memory_duration:g} s run at {memory_step * 1e3:g} ms ...")
    figures["memory"] = peak_memory(system, memory_duration, memory_step)
    figures["peak_memory_mb_1h"] = figures["memory"]["peak_rss_mb"]
    log("peak memory of mr-cosim run, the whole process, over the same run ...")
    figures["cli_memory"] = cli_peak_memory(system, memory_duration, memory_step)
    figures["cli_peak_memory_mb_1h"] = figures["cli_memory"]["peak_rss_mb"]
    log("reading a measured road CSV ...")
    figures["road_csv"] = road_csv_read(duration=min(1000.0, memory_duration))
    figures["road_csv_read_s"] = figures["road_csv"]["read_s"]
    figures["road_csv_peak_memory_mb"] = figures["road_csv"]["peak_rss_mb"]
    # the native figures before any Dask cluster: its shutdown lingers a few seconds
    if native:
        nat = _native_figures(system, duration, scenario, repeats, other_masters,
                              throughput_runs, log)
        figures["native"] = nat
        if "master_1ms" in nat:
            m = nat["master_1ms"]
            figures["native_rtf_1ms"] = m["rtf"]
            figures["native_us_per_step_1ms"] = m["us_per_step"]
        if "other_masters" in nat:
            # per simulated second on both sides (libcosim's run stops at the road's end)
            lc = nat["other_masters"]
            theirs = lc["libcosim_wall_s"] / lc["duration_s"]
            figures["native_speedup_vs_libcosim"] = theirs / (nat["master_1ms"]["wall_s"]
                                                              / duration)
            same = nat["master_road_ssp_1ms"]["wall_s"] / lc["duration_s"]
            figures["native_speedup_vs_libcosim_same_ssp"] = theirs / same
        if "throughput_runs_per_min_1_worker" in nat:
            one = nat["throughput_runs_per_min_1_worker"]
            two = nat["throughput_runs_per_min_2_workers"]
            figures["native_throughput_runs_per_min_1_worker"] = one
            figures["native_throughput_runs_per_min_2_workers"] = two
            figures["native_throughput_ratio_2_to_1"] = two / one
    if throughput_runs:
        log("sweep throughput on 1 and 2 Dask workers ...")
        one = throughput(system, n_runs=throughput_runs, workers=1)
        two = throughput(system, n_runs=throughput_runs, workers=2)
        figures["throughput_runs_per_min_1_worker"] = one
        figures["throughput_runs_per_min_2_workers"] = two
        figures["throughput_ratio_2_to_1"] = two / one
    return figures


def table(f: dict) -> str:
    lines = [f"Full system (vehicle, 4 dampers, controller, road), {f['scenario']}, "
             f"{f['duration_s']:g} s simulated, Python {f['python']}", "",
             "| step [ms] | wall [s] | us/step | real-time factor | body RMS err [%] | "
             "pitch RMS err [%] | roll RMS err [%] | a_g series err [%] |",
             "|---|---|---|---|---|---|---|---|"]
    for r in f["master"]["rows"]:
        lines.append(f"| {r['step_ms']:g} | {r['wall_s']:.2f} | {r['us_per_step']:.0f} | "
                     f"{r['rtf']:.1f} | {100 * r['body_acc_rms_rel_error']:+.2f} | "
                     f"{100 * r['pitch_acc_rms_rel_error']:+.2f} | "
                     f"{100 * r['roll_acc_rms_rel_error']:+.2f} | "
                     f"{100 * r['body_acc_rms_series_rel_error']:.1f} |")
    o = f["overhead"]
    loop = {"c": "in C (cosim.engine._stepcore)", "python": "in Python (the C loop is not installed)"}
    lines += ["", f"Times: best of {f['master']['repeats']} runs; wall time is the whole run "
                  f"(reading the SSP, loading, stepping, closing); us/step is the stepping alone; the stepping loop runs "
                  f"{loop.get(f.get('loop'), f.get('loop'))}.",
              f"- inside FMI calls: {o['fmi_s']:.2f} s of {o['timed_step_s']:.2f} s of "
                  f"stepping: master overhead {100 * f['overhead_share']:.0f} % of the loop",
              f"- before the first step: {f['load_s']:.3f} s (reading and checking the SSP "
              f"{o['read_s']:.3f} s, extracting and instantiating the six FMUs "
              f"{o['load_s']:.3f} s, initialisation {o['init_s']:.3f} s); in the wall times, "
              f"not in us/step"]
    if "python_loop_1ms" in f:
        pl = f["python_loop_1ms"]
        lines += [f"- the stepping loop in Python at 1 ms: {pl['wall_s']:.2f} s, "
                  f"{pl['us_per_step']:.0f} us/step, {pl['rtf']:.1f} x real time"]
    if "other_masters" in f:
        om = f["other_masters"]
        lines += [f"- libcosimpy at 1 ms: {om['libcosim_wall_s']:.2f} s "
                  f"({f['speedup_vs_libcosim']:.1f} x our time); fmpy simulate_ssp at 1 ms: "
                  f"{om['fmpy_ssp_wall_s']:.2f} s ({f['speedup_vs_fmpy_ssp']:.1f} x our time)"]
    m = f["memory"]
    lines += [f"- peak memory, {m['duration_s']:g} s simulated at {m['step_s'] * 1e3:g} ms "
              f"with recording ({m['rows']} rows): {m['peak_rss_mb']:.0f} MB in cosim.car.experiment.run"]
    if "cli_memory" in f:
        c = f["cli_memory"]
        lines += [f"- the same run as mr-cosim run (road, CSV, summary, figure), the whole "
                  f"process: {c['peak_rss_mb']:.0f} MB peak, {c['wall_s']:.1f} s "
                  f"(target under {CLI_MEMORY_TARGET_MB:g} MB: "
                  f"{'met' if c['peak_rss_mb'] < CLI_MEMORY_TARGET_MB else 'MISSED'})"]
    if "road_csv" in f:
        r = f["road_csv"]
        lines += [f"- reading a measured road CSV of {r['file_mb']:.0f} MB ({r['rows']} rows): "
                  f"{r['read_s']:.2f} s, {r['peak_rss_mb']:.0f} MB peak (the whole process)"]
    if "throughput_runs_per_min_1_worker" in f:
        lines += [f"- sweep throughput: {f['throughput_runs_per_min_1_worker']:.1f} runs/min "
                  f"on 1 worker, {f['throughput_runs_per_min_2_workers']:.1f} on 2 "
                  f"({f['throughput_ratio_2_to_1']:.2f} x)"]
    lines += _native_table(f)
    return "\n".join(lines)


#: Issue 13: whole-process peak of a one-hour run at 5 ms with recording, through the CLI.
CLI_MEMORY_TARGET_MB = 200.0


def _against(value: float, target: float) -> str:
    return f"target >= {target:g} x: {'met' if value >= target else 'MISSED'}"


def _native_table(f: dict) -> list:
    nat = f.get("native")
    if nat is None:
        return []
    if "skipped" in nat:
        return ["", f"Native twins: not measured ({nat['skipped']})."]
    m = nat["master_1ms"]
    ph = m["phases_s"]
    lines = ["", f"Native twins ({Path(nat['system']).name}: C FMUs, libc and libm only), "
                 f"our master at 1 ms, metrics only (no recording), best of "
                 f"{f['master']['repeats']} runs:",
             f"- wall {m['wall_s']:.3f} s, {m['us_per_step']:.2f} us/step, "
             f"{m['rtf']:.0f} x real time ({_against(m['rtf'], NATIVE_RTF_TARGET)}); "
             f"reading and checking the SSP {1e3 * ph['read_s']:.1f} ms, extracting and "
             f"instantiating {1e3 * ph['load_s']:.1f} ms, initialisation "
             f"{1e3 * ph['init_s']:.1f} ms, stepping {1e3 * ph['step_s']:.1f} ms, closing "
             f"{1e3 * ph['close_s']:.1f} ms (each the best of the runs)"]
    if "native_speedup_vs_libcosim" in f:
        lc, same = nat["other_masters"], nat["master_road_ssp_1ms"]
        lines += [f"- libcosimpy on {Path(lc['road_ssp']).name} at 1 ms: "
                  f"{lc['libcosim_wall_s']:.3f} s for {lc['duration_s']:g} s "
                  f"({f['native_speedup_vs_libcosim']:.1f} x our time, "
                  f"{_against(f['native_speedup_vs_libcosim'], NATIVE_LIBCOSIM_TARGET)}); "
                  f"our master on that same file: {same['wall_s']:.3f} s "
                  f"({f['native_speedup_vs_libcosim_same_ssp']:.1f} x)"]
    if "native_throughput_runs_per_min_1_worker" in f:
        lines += [f"- native sweep throughput: "
                  f"{f['native_throughput_runs_per_min_1_worker']:.0f} runs/min on 1 worker, "
                  f"{f['native_throughput_runs_per_min_2_workers']:.0f} on 2 "
                  f"({f['native_throughput_ratio_2_to_1']:.2f} x)"]
    return lines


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


_OTHER_MASTER_CHILD = """
import json, sys, time
master, road_ssp, duration, step = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
# timed from after the imports, as our master's wall time (its modules are imported already)
if master == "libcosim":
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    started = time.perf_counter()
    execution = CosimExecution.from_ssp_file(ssp_path=road_ssp, step_size=round(step * 1e9))
    execution.add_observer(CosimObserver.create_last_value())
    ok = execution.simulate_until(round(duration * 1e9))
else:
    from fmpy.ssp.simulation import simulate_ssp
    from cosim.car.system import fmpy_parameter_set
    started = time.perf_counter()
    simulate_ssp(road_ssp, stop_time=duration, step_size=step,
                 parameter_set=fmpy_parameter_set(road_ssp))
    ok = True
print(json.dumps({"wall_s": time.perf_counter() - started, "ok": bool(ok)}), flush=True)
"""


def bench_other_masters(system, duration: float = 20.0, step: float = 0.001, road_ssp=None,
                        masters=("libcosim", "fmpy_ssp")) -> dict:
    """Wall time of libcosimpy and of fmpy's ``simulate_ssp`` on the self-contained system
    (``road_ssp``, default ``FullVehicleRoad.ssp`` beside ``system``: the same FMUs with the
    road as an FMU) for ``duration`` s at ``step``: reading the SSP, loading and stepping,
    timed from after the imports, as our master's wall time. ``masters``: which of the two.

    Each runs in a child process: with pythonfmu FMUs inside, libcosim's teardown at
    interpreter exit can abort the process ("corrupted double-linked list", seen here
    after a complete run); a result printed before that still counts, and the exit status
    is reported.
    """
    road_ssp = Path(system).with_name("FullVehicleRoad.ssp") if road_ssp is None \
        else Path(road_ssp)
    if not road_ssp.is_file():
        raise FileNotFoundError(f"the self-contained system {road_ssp} is missing; "
                                f"mr-cosim build writes it")
    out = {"road_ssp": str(road_ssp), "step_s": step, "duration_s": duration}
    for master in masters:
        proc = subprocess.run([sys.executable, "-c", _OTHER_MASTER_CHILD, master,
                               str(road_ssp), str(duration), str(step)],
                              capture_output=True, text=True, timeout=3600)
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
        if not lines:
            raise RuntimeError(f"{master} run failed (exit {proc.returncode}): "
                               f"{proc.stderr[-2000:]}")
        result = json.loads(lines[-1])
        if not result["ok"]:
            raise RuntimeError(f"{master} did not finish the run")
        out[f"{master}_wall_s"] = result["wall_s"]
        out[f"{master}_exit_status"] = proc.returncode
    return out
