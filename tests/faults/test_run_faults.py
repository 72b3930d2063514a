"""A run's output folder, full disks, leftovers of killed processes, operating-system
errors: named, never a traceback, nothing computed lost."""
import json
import os
import resource
import signal
import time

import pytest

from fault_helpers import mr_cosim

pytestmark = [pytest.mark.subprocess]


def _wait_for(path, timeout=60.0):
    end = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < end, f"{path} did not appear"
        time.sleep(0.05)


def test_an_output_folder_belongs_to_one_run_at_a_time(system_ssp, tmp_path, own_tmp):
    out = tmp_path / "D"
    first = mr_cosim("run", "--system", system_ssp, "--duration", 600, "--out", out,
                     tmpdir=own_tmp)
    try:
        _wait_for(out / "timeseries.csv")
        second = mr_cosim("run", "--system", system_ssp, "--scenario", "passive",
                          "--duration", 0.1, "--out", out, tmpdir=own_tmp)
        _, err = second.communicate(timeout=120)
        assert second.returncode == 1, err
        assert f"the output folder {out} is in use by mr-cosim run (pid {first.pid}" in err
        assert "Traceback" not in err
        assert first.poll() is None, "the first run goes on"
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=120)
    assert first.returncode == 143
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["settings"]["scenario"] == "combined"
    # once the first has ended, the folder is free again
    third = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out", out,
                     tmpdir=own_tmp)
    _, err = third.communicate(timeout=120)
    assert third.returncode == 0, err


def test_a_run_refused_before_it_starts_does_not_leave_an_earlier_ok(system_ssp, tmp_path):
    out = tmp_path / "D"
    ok = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out", out)
    assert ok.wait(timeout=120) == 0
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"
    refused = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out", out,
                       "--set", "controller.strategy=2.5")
    _, err = refused.communicate(timeout=120)
    assert refused.returncode == 2
    assert ("controller.strategy must be one of passive (0), skyhook (1), combined (2), "
            "groundhook (3), hybrid (4) (Enumeration) but was '2.5'") in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "refused" and "controller.strategy" in summary["error"]


def test_a_full_disk_fails_the_run_with_the_reason_and_whole_rows(system_ssp, tmp_path,
                                                                   own_tmp):
    """A file-size limit stands for a full disk (Python ignores SIGXFSZ and gets EFBIG)."""
    out = tmp_path / "D"
    limit = 3_000_000  # bytes: above every file of the system, the CSV reaches it at ~7 s

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    child = mr_cosim("run", "--system", system_ssp, "--duration", 20, "--out", out,
                     "--no-plot", tmpdir=own_tmp, preexec=small_files)
    _, err = child.communicate(timeout=300)
    assert child.returncode == 1, err
    assert "Traceback" not in err and "writing the results" in err
    assert "File too large" in err and "ulimit -f" in err
    csv = out / "timeseries.csv"
    assert csv.stat().st_size <= limit
    lines = csv.read_text().splitlines()
    assert lines[-1] and all(len(line.split(",")) == len(lines[0].split(",")) for line in lines)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "File too large" in summary["error"]
    assert summary["time_reached"] == pytest.approx(float(lines[-1].split(",")[0]))
    assert list(own_tmp.iterdir()) == []


def test_leftovers_of_a_killed_process_are_removed_at_the_next_start(system_ssp, tmp_path,
                                                                      own_tmp):
    child = mr_cosim("run", "--system", system_ssp, "--duration", 600, "--out",
                     tmp_path / "D", tmpdir=own_tmp)
    _wait_for(tmp_path / "D" / "timeseries.csv")
    left = [p.name for p in own_tmp.iterdir()]
    assert left and all(p.startswith("mrsc_") and f"_{child.pid}_" in p for p in left)
    child.kill()  # SIGKILL: nothing can clean up
    child.communicate(timeout=60)
    assert [p.name for p in own_tmp.iterdir()] == left
    alive = own_tmp / f"mrsc_run_{os.getpid()}_ours"  # a live process's folder stays
    alive.mkdir()
    again = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out",
                     tmp_path / "E", tmpdir=own_tmp)
    _, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    assert [p.name for p in own_tmp.iterdir()] == [alive.name]


@pytest.mark.parametrize("make, what", [
    (lambda d: (d / "file").write_text("x") and d / "file", "the output folder is a file"),
    (lambda d: (d / "file").write_text("x") and d / "file" / "sub", "Not a directory"),
])
def test_an_output_path_that_cannot_be_a_folder_is_one_named_line(system_ssp, tmp_path, make,
                                                                   what):
    out = make(tmp_path)
    child = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out", out)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 1
    assert "Traceback" not in err and what in err and str(out) in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_a_read_only_output_folder_is_named(system_ssp, tmp_path):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        child = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out", out)
        _, err = child.communicate(timeout=120)
    finally:
        out.chmod(0o755)
    assert child.returncode == 1 and "not writable" in err and "Traceback" not in err


def test_a_missing_default_system_says_to_build(tmp_path):
    child = mr_cosim("run", "--duration", 0.05, "--out", tmp_path / "D", cwd=tmp_path)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 2
    assert "run mr-cosim build" in err and str(tmp_path) in err and "Traceback" not in err
