"""The report of ``mr-cosim bench`` (`cosim.studies.bench`): its figures as Markdown, each
beside its target (printed against, never asserted)."""
from __future__ import annotations

from pathlib import Path

from cosim.studies.bench import NATIVE_LIBCOSIM_TARGET, NATIVE_RTF_TARGET

__all__ = ["table", "CLI_MEMORY_TARGET_MB"]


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
    loop = {"c": "in C (_mrsc_stepcore)", "python": "in Python (the C loop is not installed)"}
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
