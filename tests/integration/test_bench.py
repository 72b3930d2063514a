"""The benchmark runs end to end and reports the documented keys (a smoke test: speed
figures are printed by mr-cosim bench, never asserted in tests)."""
import json
import math
import shutil

import pytest

from cosim.studies.bench import native_systems, run_bench
from cosim.studies.bench_report import table

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

NATIVE_KEYS = ("native_rtf_1ms", "native_us_per_step_1ms", "native_speedup_vs_libcosim",
               "native_speedup_vs_libcosim_same_ssp",
               "native_throughput_runs_per_min_1_worker",
               "native_throughput_runs_per_min_2_workers", "native_throughput_ratio_2_to_1")


def test_bench_reports_the_documented_figures(system_ssp, native_fmus):
    pytest.importorskip("libcosimpy")
    f = run_bench(system_ssp, duration=0.2, steps=(0.001, 0.002), memory_duration=0.5,
                  memory_step=0.005, other_masters=True, throughput_runs=1, repeats=1,
                  log=lambda *_: None)
    for key in ("rtf_1ms", "us_per_step_1ms", "overhead_share", "peak_memory_mb_1h", "load_s",
                "speedup_vs_libcosim", "speedup_vs_fmpy_ssp",
                "throughput_runs_per_min_1_worker", "throughput_runs_per_min_2_workers",
                "cli_peak_memory_mb_1h", "road_csv_read_s", "road_csv_peak_memory_mb"):
        assert isinstance(f[key], float) and math.isfinite(f[key]) and f[key] >= 0, key
    assert 0.0 <= f["overhead_share"] <= 1.0
    assert f["memory"]["rows"] == 101  # 0.5 s at 5 ms, recorded every step, plus t = 0
    assert f["cli_memory"]["exit_code"] == 0
    assert f["road_csv"]["rows"] == 501  # 0.5 s at 1 ms, plus t = 0
    # the native twins, beside the system
    for key in NATIVE_KEYS:
        assert isinstance(f[key], float) and math.isfinite(f[key]) and f[key] > 0, key
    assert f["native"]["system"] == str(native_fmus / "FullVehicleNative.ssp")
    assert f["native"]["master_1ms"]["loop"] in ("c", "python")
    assert f["native"]["other_masters"]["libcosim_exit_status"] == 0
    json.dumps(f)
    text = table(f)
    assert "us/step" in text and "Native twins (FullVehicleNative.ssp" in text
    assert "libcosimpy on FullVehicleRoadNative.ssp" in text
    assert "native sweep throughput" in text


def test_without_the_native_systems_the_bench_says_so(system_ssp, tmp_path):
    lone = tmp_path / "FullVehicle.ssp"
    shutil.copy(system_ssp, lone)
    with pytest.raises(FileNotFoundError, match=r"FullVehicleNative\.ssp.*"
                                                r"FullVehicleRoadNative\.ssp.*mr-cosim build"):
        native_systems(lone)
    f = run_bench(lone, duration=0.2, steps=(0.001,), memory_duration=0.05, memory_step=0.005,
                  other_masters=False, throughput_runs=0, repeats=1, log=lambda *_: None)
    assert "native_rtf_1ms" not in f and "mr-cosim build" in f["native"]["skipped"]
    assert "Native twins: not measured" in table(f)
