"""Every command that writes a folder holds it alone, and nothing it computed is lost: a
diverging run keeps its series, an interrupted compare its finished runs, a full disk
never leaves half a summary.json or one that says "ok" of a run that failed."""
import json
import os
import resource
import signal
import subprocess
import sys
import time

import pytest

from fault_helpers import ROOT, mr_cosim

pytestmark = [pytest.mark.subprocess]


def _wait_for(predicate, what, hang=300.0):
    """Until ``predicate()`` (an event; ``hang`` only ends a test whose child hangs)."""
    end = time.monotonic() + hang
    while not predicate():
        assert time.monotonic() < end, f"{what} did not happen"
        time.sleep(0.05)


# ----------------------------------------------------------------------------- the lock

@pytest.mark.parametrize("make", ["symlink", "dangling", "fifo", "folder", "hardlink"])
def test_the_lock_file_is_never_followed_and_a_non_regular_one_is_refused(system_ssp,
                                                                          tmp_path, make):
    """Before: a symbolic link in place of .mr-cosim.lock was followed, and its target
    emptied."""
    out = tmp_path / "o"
    out.mkdir()
    precious = tmp_path / "v.txt"
    precious.write_text("precious\n")
    lock = out / ".mr-cosim.lock"
    {"symlink": lambda: lock.symlink_to(precious),
     "dangling": lambda: lock.symlink_to(tmp_path / "nothing"),
     "fifo": lambda: os.mkfifo(lock),
     "folder": lambda: lock.mkdir(),
     "hardlink": lambda: os.link(precious, lock)}[make]()
    child = mr_cosim("run", "--system", system_ssp, "--duration", 0.1, "--no-plot",
                     "--out", out)
    _, err = child.communicate(timeout=300)
    assert child.returncode == 2, err
    assert f"the lock file {lock} of the output folder {out} is " in err, err
    assert "Traceback" not in err
    assert precious.read_text() == "precious\n"
    assert not (tmp_path / "nothing").exists()
    assert not (out / "summary.json").exists()


def test_the_lock_file_is_removed_when_the_command_ends(tmp_path):
    """Before: a .mr-cosim.lock stayed in every output folder."""
    from cosim.engine.lifecycle import OutputFolder
    out = tmp_path / "o"
    with OutputFolder(out, command="mr-cosim run"):
        assert json.loads((out / OutputFolder.LOCK).read_text())["pid"] == os.getpid()
    assert list(out.iterdir()) == []
    with pytest.raises(ZeroDivisionError):  # also when the command fails
        with OutputFolder(out, command="mr-cosim run"):
            1 / 0
    assert list(out.iterdir()) == []


_HOLD_CHILD = """
import sys
from cosim.engine.lifecycle import OutputFolder
with OutputFolder(sys.argv[1], command="mr-cosim sweep"):
    print("held", flush=True)
    sys.stdin.read()  # until the parent closes it
"""


@pytest.mark.subprocess
def test_a_lock_another_process_holds_is_never_removed(tmp_path):
    from cosim.engine.lifecycle import OutputFolder
    from cosim.errors import OutputFolderBusy
    out = tmp_path / "o"
    child = subprocess.Popen([sys.executable, "-c", _HOLD_CHILD, str(out)], cwd=ROOT,
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "held"  # the event: the child holds it
        lock = out / OutputFolder.LOCK
        inode = lock.stat().st_ino
        with pytest.raises(OutputFolderBusy, match=rf"in use by mr-cosim sweep \(pid "
                                                   rf"{child.pid}"):
            with OutputFolder(out, command="mr-cosim run"):
                pass
        assert lock.stat().st_ino == inode  # the refused command left the holder's file
        assert json.loads(lock.read_text())["pid"] == child.pid
    finally:
        child.stdin.close()
        child.wait(timeout=120)
    assert child.returncode == 0
    assert list(out.iterdir()) == []  # removed by its holder as it ended


def test_a_lock_file_removed_between_open_and_lock_is_taken_anew(tmp_path, monkeypatch):
    """The race the removal opens: a command opens the lock file, its holder ends (removes
    the file, releases the lock), the command locks the file that no longer has the name.
    It must notice and lock the new file, or two commands would hold "the" lock."""
    from cosim.engine.lifecycle import OutputFolder
    out = tmp_path / "o"
    out.mkdir()
    (out / OutputFolder.LOCK).write_text("{}\n")
    real_open = OutputFolder._open_lock
    opened = []

    def open_then_the_holder_ends(self, lock):
        fh = real_open(self, lock)
        opened.append(os.fstat(fh.fileno()).st_ino)
        if len(opened) == 1:
            os.unlink(lock)  # what the holder's end does between our open and our lock
        return fh
    monkeypatch.setattr(OutputFolder, "_open_lock", open_then_the_holder_ends)
    with OutputFolder(out, command="mr-cosim run"):
        assert len(opened) == 2  # tried again on the new file
        held = (out / OutputFolder.LOCK).stat().st_ino
        assert held == opened[1]
        # the file of that name is locked: another open file description cannot take it
        import fcntl
        with open(out / OutputFolder.LOCK) as other:
            with pytest.raises(BlockingIOError):
                fcntl.flock(other.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    assert list(out.iterdir()) == []


def _other_commands(system_ssp, out):
    return {"run": ["run", "--system", system_ssp, "--duration", 0.1, "--no-plot",
                    "--out", out],
            "compare": ["compare", "--system", system_ssp, "--seeds", 1, "--duration", 0.1,
                        "--out", out],
            "sweep": ["sweep", "--system", system_ssp, "--workers", 1, "--seeds", 1,
                      "--duration", 0.1, "--no-plots", "--no-progress", "--out", out],
            "inverse": ["inverse", ROOT / "docs" / "inverse_study.toml", "--system",
                        system_ssp, "--workers", 1, "--no-progress", "--out", out],
            "export-system": ["export-system", "--system", system_ssp, "--out",
                              out / "car.fmu"]}


@pytest.mark.slow
def test_every_command_that_writes_a_folder_is_refused_while_a_run_holds_it(
        system_ssp, tmp_path, own_tmp):
    """Before: only run locked its folder; sweep and compare wrote into a folder a run
    held, and two sweeps into one --out computed every seed twice."""
    out = tmp_path / "D"
    holder = mr_cosim("run", "--system", system_ssp, "--duration", 600, "--out", out,
                      tmpdir=own_tmp)
    try:
        _wait_for((out / "timeseries.csv").exists, "the first run's start")
        for command, args in _other_commands(system_ssp, out).items():
            if command == "run":
                continue
            child = mr_cosim(*args, tmpdir=own_tmp)
            _, err = child.communicate(timeout=300)
            assert child.returncode == 1, (command, err)
            assert f"the output folder {out} is in use by mr-cosim run (pid {holder.pid}" \
                in err, (command, err)
            assert "Traceback" not in err
            assert holder.poll() is None, "the first run goes on"
        assert sorted(p.name for p in out.iterdir()) == [".mr-cosim.lock", "timeseries.csv"]
    finally:
        holder.send_signal(signal.SIGTERM)
        holder.communicate(timeout=300)
    assert holder.returncode == 143


@pytest.mark.slow
def test_a_sweep_holds_its_folder_against_a_second_sweep(system_ssp, tmp_path, own_tmp):
    out = tmp_path / "S"
    args = _other_commands(system_ssp, out)["sweep"]
    args[args.index("--seeds") + 1] = 40
    first = mr_cosim(*args, tmpdir=own_tmp)
    try:
        _wait_for(lambda: (out / "cache").is_dir(), "the first sweep's start")
        second = mr_cosim(*args, tmpdir=own_tmp)
        _, err = second.communicate(timeout=300)
        assert second.returncode == 1, err
        assert f"is in use by mr-cosim sweep (pid {first.pid}" in err, err
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=300)
    assert first.returncode == 143


# ----------------------------------------------------------------------------- nothing lost

def test_a_diverging_run_keeps_its_series_and_says_diverged(native_fmus, tmp_path):
    """Passive dampers of 1e6 N*s/m exchanged explicitly (Jacobi) every 10 ms: the
    exchange is unstable, as c*dt/m = 1e6 * 0.01 / 40 kg (the paper's unsprung mass) is
    far above 2, the explicit stability limit of a damper on a mass. Before: "internal
    error: ValueError: math domain error" (exit 70) and summary.json "refused"."""
    out = tmp_path / "div"
    sets = [f"damper_{c}.passive_damping=1e6" for c in ("FL", "FR", "RL", "RR")]
    child = mr_cosim("run", "--system", native_fmus / "FullVehicleNative.ssp", "--scenario",
                     "passive", "--algorithm", "jacobi", "--step", 0.01, "--duration", 5,
                     "--no-progress", "--set", *sets, "--out", out)
    _, err = child.communicate(timeout=300)
    assert child.returncode == 1, err
    assert "internal error" not in err and "Traceback" not in err
    assert "the run diverged" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "diverged", summary["status"]
    where = summary["diverged"]
    assert where["signal"] and where["time"] < summary["time_reached"]
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert len(rows) - 1 == round(summary["time_reached"] / 0.01) + 1, "rows were lost"
    assert summary["metric_errors"], "no reason for the metrics that are null"
    for name, reason in summary["metric_errors"].items():
        assert summary["metrics"][name] is None and reason
    assert summary["metrics"]["body_acc_rms"] is None  # inf, named under non_finite
    assert summary["non_finite"]["metrics.body_acc_rms"] == "inf"


@pytest.mark.slow
def test_an_interrupted_compare_keeps_the_runs_that_finished(system_ssp, tmp_path, own_tmp):
    """Before: Ctrl-C after some runs of mr-cosim compare had finished left the folder
    empty."""
    out = tmp_path / "cmp"
    child = mr_cosim("compare", "--system", system_ssp, "--seeds", 3, "--duration", 3,
                     "--out", out, tmpdir=own_tmp)
    records = lambda: sorted((out / "cache").glob("*.json")) if (out / "cache").is_dir() \
        else []  # noqa: E731
    _wait_for(lambda: records() or child.poll() is not None, "a finished run")
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=300)
    assert child.returncode == 130, err
    kept = records()
    assert kept, err
    assert f"{len(kept)} of 9 runs finished; their records are kept in {out / 'cache'}" \
        in err, err
    for path in kept:
        record = json.loads(path.read_text())
        assert record["status"] == "ok" and record["metrics"]["body_acc_rms"] > 0
        assert record["params"]["scenario"] in ("passive", "skyhook", "combined")
    assert not list((out / "cache").glob("*.tmp"))
    assert list(own_tmp.iterdir()) == []


def test_a_figure_that_does_not_fit_makes_the_summary_say_failed(system_ssp, tmp_path,
                                                                 own_tmp):
    """A file-size limit stands for a disk that fills while the figure is drawn: above
    every file of the system (the largest FMU is below 0.8 MB), the CSV (6 rows) and the
    summary, below the figure at 600 dpi (about 2.5 MB). Before: exit 1, but
    summary.json said "ok"."""
    out = tmp_path / "D"
    limit = 1_200_000

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    child = mr_cosim("run", "--system", system_ssp, "--duration", 0.5, "--output-interval",
                     0.1, "--dpi", 600, "--out", out, tmpdir=own_tmp, preexec=small_files)
    _, err = child.communicate(timeout=300)
    assert child.returncode == 1, err
    assert "File too large" in err and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed", summary["status"]
    assert "writing the figure signals.png" in summary["error"]
    assert summary["metrics"]["body_acc_rms"] > 0  # the run itself is complete
    assert not (out / "signals.png").exists(), "half a figure was left"
    assert len((out / "timeseries.csv").read_text().splitlines()) == 1 + 6
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


_WHOLE_CHILD = """
import resource, sys
from pathlib import Path
from cosim.engine.lifecycle import write_whole
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))  # a disk with 4 kB left
path = Path(sys.argv[1])
write_whole(path, "x" * 1000)  # fits
try:
    write_whole(path, "y" * 10000)  # does not
except OSError as exc:
    print(exc.errno)
"""


def test_a_file_written_whole_is_whole_or_as_it_was(tmp_path):
    """Before: summary.json was left at 0 bytes when the disk filled while it was
    written."""
    import errno
    path = tmp_path / "summary.json"
    proc = subprocess.run([sys.executable, "-c", _WHOLE_CHILD, str(path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(errno.EFBIG)]
    assert path.read_text() == "x" * 1000
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"], "a temporary file left"
    assert oct(path.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_a_refused_run_leaves_no_file_of_the_run_before(system_ssp, tmp_path):
    """Before: the previous run's signals.png and timeseries.csv stayed beside the new
    "refused" summary, and mr-cosim plot drew them."""
    out = tmp_path / "D"
    ok = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out", out)
    _, err = ok.communicate(timeout=300)
    assert ok.returncode == 0, err
    assert {"signals.png", "timeseries.csv", "summary.json"} <= {p.name for p in
                                                                 out.iterdir()}
    (out / "notes.txt").write_text("mine\n")  # not a file of a run: stays
    refused = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out", out,
                       "--set", "controller.strategy=2.5")
    _, err = refused.communicate(timeout=300)
    assert refused.returncode == 2, err
    # the lock file goes with the command that held it
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "summary.json"]
    assert json.loads((out / "summary.json").read_text())["status"] == "refused"
    plot = mr_cosim("plot", out, "--out", tmp_path / "p.png")
    _, err = plot.communicate(timeout=300)
    assert plot.returncode != 0 and not (tmp_path / "p.png").exists()


def test_the_docs_give_the_physical_range_the_code_checks():
    from cosim.engine.results import DIVERGED_MAGNITUDE
    text = (ROOT / "docs" / "faults.md").read_text()
    import re
    said = re.search(r"`cosim\.engine\.results\.DIVERGED_MAGNITUDE` \(([0-9.e+]+)\)", text)
    assert said and float(said.group(1)) == DIVERGED_MAGNITUDE
