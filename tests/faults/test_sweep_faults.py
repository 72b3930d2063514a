"""``mr-cosim sweep`` without surprises (workers, cache records, strict JSON and the signals):
``--workers 0``, cache files that are not records, values that are not finite, and SIGINT
or SIGTERM at random moments."""
import csv
import json
import random
import re
import signal
import time
from pathlib import Path

import pytest

from fault_helpers import mr_cosim

SHORT = {"duration": 0.2, "step": 0.001}


def _sweep_processes(own_tmp: Path) -> list:
    """The processes that a sweep started with TMPDIR=own_tmp left running (its workers
    and multiprocessing's resource tracker inherit that TMPDIR)."""
    import psutil
    found = []
    for proc in psutil.process_iter(["pid"]):
        try:
            if proc.environ().get("TMPDIR", "").startswith(str(own_tmp)) \
                    and proc.status() != psutil.STATUS_ZOMBIE:
                found.append(proc.pid)
        except (psutil.Error, OSError):
            continue
    return found


def _no_processes_left(own_tmp: Path, timeout: float = 10.0) -> list:
    deadline = time.monotonic() + timeout
    while (left := _sweep_processes(own_tmp)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


def _rows(path: Path) -> list:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# ----------------------------------------------------------------------------- --workers

@pytest.mark.parametrize("workers", ["0", "-1", "100000"])
def test_workers_outside_the_range_is_a_named_error(system_ssp, tmp_path, own_tmp, workers):
    """Before: --workers 0 silently ran on one worker per core."""
    child = mr_cosim("sweep", "--system", system_ssp, "--workers", workers, "--duration", 0.2,
                     "--out", tmp_path / "out", tmpdir=own_tmp)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 2, err
    assert "Traceback" not in err
    assert re.search(rf"workers \(--workers\) must be a whole number from 1 to \d+ .* but was "
                     rf"{re.escape(workers)}$", err.strip()), err
    assert not (tmp_path / "out" / "cache").exists()  # refused before anything
    assert list(own_tmp.iterdir()) == []


def test_workers_is_checked_in_the_api(system_ssp, tmp_path):
    from cosim.studies.sweep import check_workers, max_workers, open_client, run_sweep
    for bad in (0, -2, 2.5, True, max_workers() + 1):
        with pytest.raises(ValueError, match=rf"from 1 to {max_workers()} .* but was "
                                             rf"{re.escape(repr(bad))}"):
            run_sweep([{"seed": 1, **SHORT}], system_ssp, tmp_path, workers=bad)
    with pytest.raises(ValueError, match="but was 0"):
        with open_client(0):
            pass
    assert check_workers(None) is None and check_workers(3) == 3


# ----------------------------------------------------------------------------- the cache

def _key_of(rows, seed):
    return next(r["key"] for r in rows if int(r["seed"]) == seed)


BAD_RECORDS = {  # what a cache file holds instead of a record -> what the warning says
    "an array": ("[]", "it holds an array, not a record"),
    "a number": ("42", "it holds a number, not a record"),
    "an empty object": ("{}", "its key is None"),
    "no metrics": (lambda rec: {**rec, "metrics": "fast"}, "its metrics are str, not an object"),
    "a metric that is text": (lambda rec: {**rec, "metrics": {**rec["metrics"],
                                                              "body_acc_rms": "low"}},
                              "its metric 'body_acc_rms' is 'low', not a number"),
    "an ok record without metrics": (lambda rec: {**rec, "metrics": {}},
                                     "an 'ok' record without the metrics body_acc_rms"),
    "another run's record": (lambda rec: {**rec, "key": "0" * 32}, "its key is '000"),
    "a status of its own": (lambda rec: {**rec, "status": "fine"},
                            "its status is 'fine', not 'ok' or 'failed'"),
    "not JSON": ('{"key": "torn", "sta', "is not valid JSON"),
    # a key that matches, a content that does not (before: all five were used as they were)
    "another seed's params": (lambda rec: {**rec, "params": {**rec["params"], "seed": 99}},
                              "its params are another run's (they differ in seed: seed 99"),
    "a negative duration": (lambda rec: {**rec, "params": {**rec["params"], "duration": -7}},
                            "its params are not a run (UsageError: duration must be a "
                            "number > 0 but was -7)"),
    "a negative RMS": (lambda rec: {**rec, "metrics": {**rec["metrics"], "body_acc_rms": -5}},
                       "its metric 'body_acc_rms' is -5, outside its physical range [0, 1e+09)"),
    "an RMS of 1e308": (lambda rec: {**rec, "metrics": {**rec["metrics"],
                                                       "body_acc_rms": 1e308}},
                        "its metric 'body_acc_rms' is 1e+308, outside its physical range"),
    "a negative wall time": (lambda rec: {**rec, "wall_time_s": -1},
                             "its wall_time_s is -1, not a positive number of seconds"),
}


def test_cache_files_that_are_not_records_are_named_and_computed_again(system_ssp,
                                                                       tmp_path):
    """Before: a traceback (a list has no .get) or a blank row in results.csv."""
    from cosim.studies.sweep import expand, run_sweep
    runs = expand({"seeds": len(BAD_RECORDS), **SHORT})
    first = run_sweep(runs, system_ssp, tmp_path, workers=2, plots=False, progress=False)
    assert first.n_failed == 0
    good = {}
    for seed, (name, (bad, _)) in enumerate(BAD_RECORDS.items(), start=1):
        path = tmp_path / "cache" / f"{_key_of(first.rows, seed)}.json"
        good[seed] = path.read_text()
        record = json.loads(good[seed])
        path.write_text(bad if isinstance(bad, str) else json.dumps(bad(record)))
    again = run_sweep(runs, system_ssp, tmp_path, workers=2, plots=False, progress=False)
    assert again.n_cached == 0 and again.n_submitted == len(BAD_RECORDS)
    assert len(again.bad_records) == len(BAD_RECORDS)
    for seed, (name, (_, says)) in enumerate(BAD_RECORDS.items(), start=1):
        key = _key_of(first.rows, seed)
        line = next(b for b in again.bad_records if key in b)
        assert str(tmp_path / "cache" / f"{key}.json") in line and says in line, (name, line)
        assert line.endswith("the run is computed again")
        def same(text):
            return {k: v for k, v in json.loads(text).items()
                    if k not in ("wall_time_s", "worker")}
        # recomputed: the same record as the first time
        assert same((tmp_path / "cache" / f"{key}.json").read_text()) == same(good[seed])
    rows = _rows(tmp_path / "results.csv")
    assert len(rows) == len(BAD_RECORDS) and all(r["body_acc_rms"] for r in rows)
    third = run_sweep(runs, system_ssp, tmp_path, workers=2, plots=False, progress=False)
    assert third.n_cached == len(BAD_RECORDS) and not third.bad_records


def test_the_cli_warns_about_a_bad_record_and_writes_a_full_table(system_ssp, tmp_path,
                                                                  own_tmp):
    out = tmp_path / "out"
    args = ("sweep", "--system", system_ssp, "--workers", 1, "--seeds", 2, "--duration", 0.2,
            "--no-plots", "--no-progress", "--out", out)
    child = mr_cosim(*args, tmpdir=own_tmp)
    _, err = child.communicate(timeout=300)
    assert child.returncode == 0, err
    victim = sorted((out / "cache").glob("*.json"))[0]
    victim.write_text('["not", "a", "record"]')
    child = mr_cosim(*args, tmpdir=own_tmp)
    stdout, err = child.communicate(timeout=300)
    assert child.returncode == 0, err
    assert "Traceback" not in err
    assert f"mr-cosim sweep: warning: {victim} is not a record of this run: it holds an " \
           "array, not a record (a JSON object); the run is computed again" in err, err
    assert "2 runs: 1 cached, 1 computed, 0 failed" in stdout
    assert all(r["body_acc_rms"] and r["status"] == "ok" for r in _rows(out / "results.csv"))
    assert list(own_tmp.iterdir()) == []


def test_record_problem_accepts_a_record_and_names_what_is_wrong():
    from cosim.car.comfort import HEADLINE
    from cosim.car.metrics import METRICS
    from cosim.studies.sweep import DEFAULTS, record_problem
    rec = {"key": "k", "status": "ok", "error": None, "params": dict(DEFAULTS),
           "metrics": {m: 1.0 for m in [x.name for x in METRICS] + list(HEADLINE)},
           "wall_time_s": 0.5, "worker": "local", "system_sha256": "s"}
    assert record_problem(rec, "k", "s", complete=True) is None
    # a record from before the comfort figures were in the table is computed again
    old = {**rec, "metrics": {m.name: 1.0 for m in METRICS}}
    assert record_problem(old, "k", "s", complete=True).startswith(
        "an 'ok' record without the metrics body_acc_wk_rms")
    assert record_problem(rec, "k", "other") == "it was computed on another system " \
                                                 "(its system_sha256 differs)"
    assert record_problem({**rec, "status": "failed", "error": None}, "k") == \
        "its error is None, not a message"
    assert record_problem({**rec, "params": {}}, "k", complete=True).startswith(
        "its params lack scenario, seed")
    assert record_problem({**rec, "metrics": {"body_acc_rms": True}}, "k") == \
        "its metric 'body_acc_rms' is True, not a number"
    assert record_problem("text", "k") == "it holds a string, not a record (a JSON object)"


# ----------------------------------------------------------------------------- strict JSON

def _strict(text: str):
    def refuse(constant):
        raise ValueError(f"not strict JSON: {constant}")
    return json.loads(text, parse_constant=refuse)


def test_cache_records_are_strict_json_and_the_table_keeps_inf(tmp_path):
    """Before: ``"body_acc_rms": Infinity`` in the cache record."""
    from cosim.studies.sweep import Cache, result_columns
    from cosim.studies.sweep.output import table_row
    cache = Cache(tmp_path)
    record = {"key": "k", "status": "ok", "error": None, "wall_time_s": 1.0,
              "params": {"seed": 1, "controller.alpha": float("nan")},
              "metrics": {"body_acc_rms": float("inf"), "pitch_acc_rms": 0.5}}
    text = cache.put(record).read_text()
    stored = _strict(text)
    assert stored["metrics"] == {"body_acc_rms": None, "pitch_acc_rms": 0.5}
    assert stored["non_finite"] == {"metrics.body_acc_rms": "inf",
                                    "params.controller.alpha": "nan"}
    assert cache.get("k") == stored
    row = table_row(stored, result_columns([{"seed": 1}]))
    assert row["body_acc_rms"] == float("inf") and row["pitch_acc_rms"] == 0.5


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the mean of inf minus inf
def test_the_alpha_study_json_is_strict(tmp_path):
    from cosim.studies.sweep import write_alpha_report
    rows = []
    for alpha in (0.25, 0.5, 0.75):
        for seed in (1, 2):
            rows.append({"status": "ok", "scenario": "combined", "controller.alpha": alpha,
                         "seed": seed, "road_class": "D", "speed_kmh": 40.0, "duration": 1.0,
                         "step": 0.001, "body_acc_rms": 1.0 + alpha * seed,
                         "pitch_acc_rms": 1.0, "roll_acc_rms": 1.0,
                         "tyre_load_rms": float("inf")})
    assert write_alpha_report(rows, tmp_path) is not None
    studies = _strict((tmp_path / "alpha_study.json").read_text())
    assert studies[0]["tyre_load_rms"]["mean"][0] is None


# ----------------------------------------------------------------------------- signals

N_RUNS = 16


def _sweep_args(system_ssp, out):
    return ("sweep", "--system", system_ssp, "--workers", 2, "--seeds", N_RUNS, "--duration",
            6.0, "--no-plots", "--no-progress", "--out", out)  # about 4.5 s in all


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_at_a_random_moment_stops_the_sweep_cleanly(system_ssp, tmp_path, own_tmp,
                                                             signum):
    """Before: the sweep ran every run to the end, then exited 130/143 (and, before the
    CLI deferred signals, left mrsc_sweep_* and "leaked semaphore objects")."""
    rng = random.Random(int(signum))
    name = signal.Signals(signum).name
    attempts = 0
    for attempt in range(3):
        out = tmp_path / f"sweep{attempt}"
        child = mr_cosim(*_sweep_args(system_ssp, out), tmpdir=own_tmp)
        first = child.stderr.readline()  # the sweep has started: signals are deferred
        assert first.startswith(f"sweep: {N_RUNS} runs into"), first
        # while the cluster starts or the runs go (a signal after the sweep returned, while
        # Python shuts down, meets the default handlers again: cosim.cli.main's business)
        time.sleep(rng.uniform(0.0, 2.0))
        if child.poll() is not None:  # it ended before the signal: nothing to check here
            child.communicate()
            continue
        attempts += 1
        child.send_signal(signum)
        _, err = child.communicate(timeout=120)
        err = first + err
        assert child.returncode == 128 + signum, (attempt, child.returncode, err)
        assert "Traceback" not in err and "leaked semaphore" not in err, err
        assert f"interrupted by {name}" in err, err
        done = re.search(rf"interrupted by \w+; (\d+) of {N_RUNS} runs finished \((\d+) cached "
                         r"before, (\d+) computed now, 0 failed\)", err)
        if done is None:  # the signal came after the last run: the work finished
            assert f"{name} came while the work was finishing" in err, err
            finished = N_RUNS
        else:
            finished = int(done.group(1))
        cached = list((out / "cache").glob("*.json")) if (out / "cache").exists() else []
        assert len(cached) == finished, err  # every finished run is kept, nothing else
        if (out / "results.csv").exists():
            assert len(_rows(out / "results.csv")) == finished
        else:
            assert finished == 0
        if (out / "cache").exists():
            assert not list((out / "cache").glob("*.tmp"))
        assert list(own_tmp.iterdir()) == [], "a mrsc_* folder was left behind"
        assert _no_processes_left(own_tmp) == [], "a worker is still running"
    assert attempts >= 2, "the signal came too late every time"
    # the same command continues the sweep from what was kept
    child = mr_cosim(*_sweep_args(system_ssp, out), tmpdir=own_tmp)
    stdout, err = child.communicate(timeout=300)
    assert child.returncode == 0, err
    assert f"{N_RUNS} runs: {finished} cached, {N_RUNS - finished} computed, 0 failed" \
        in stdout
    assert list(own_tmp.iterdir()) == []


_API_CHILD = """
import json, os, signal, sys, threading
from cosim.studies import sweep
from cosim.studies.sweep import runner
from cosim.engine.lifecycle import Interrupted
system, out, when = sys.argv[1], sys.argv[2], sys.argv[3]
if when == "late":  # while the table is written, after the last run
    runs = sweep.expand({"seeds": 4, "duration": 0.5})
    real = runner.write_table
    def write_then_signal(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(*args, **kwargs)
    runner.write_table = write_then_signal
else:
    runs = sweep.expand({"seeds": 12, "duration": 2.0})  # about 5 s in all
    threading.Timer(float(when), os.kill, (os.getpid(), signal.SIGTERM)).start()
try:
    sweep.run_sweep(runs, system, out, workers=2, plots=False, progress=False)
except Interrupted as exc:
    r = exc.result
    print(json.dumps({"signal": exc.signal, "interrupted": r.interrupted, "rows": len(r.rows),
                      "message": str(exc),
                      "handler": signal.getsignal(signal.SIGTERM) == signal.SIG_DFL}))
"""


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("when", ["1.5", "late"])
def test_in_the_api_a_signal_stops_run_sweep_with_the_result(system_ssp, tmp_path, own_tmp,
                                                            when):
    """In a child: the signal's state outlives the call in the process that got it."""
    import os
    import subprocess
    import sys
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", _API_CHILD, str(system_ssp), str(out), when],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "TMPDIR": str(own_tmp)},
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["signal"] == signal.SIGTERM and got["interrupted"] and got["handler"], got
    assert got["rows"] == len(list((out / "cache").glob("*.json")))
    if when == "late":
        assert got["rows"] == 4 and "after the last run" in got["message"], got
    else:
        assert got["rows"] < 12, got
        assert "during the sweep" in got["message"] or "cluster started" in got["message"]
    assert len(_rows(out / "results.csv")) == got["rows"]
    assert list(own_tmp.iterdir()) == [] and _no_processes_left(own_tmp) == []
