"""SIGINT and SIGTERM stop a run cleanly, whenever they come."""
import json
import random
import signal
import time

import pytest

from fault_helpers import HeldStdout, mr_cosim, wait_for_handler

pytestmark = [pytest.mark.subprocess, pytest.mark.slow]


def _whole_rows(csv):
    lines = csv.read_text().splitlines()
    width = len(lines[0].split(","))
    assert all(len(line.split(",")) == width for line in lines), "a row was cut"
    return len(lines) - 1


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_at_a_random_moment_stops_the_run_cleanly_20_times(system_ssp, tmp_path,
                                                                     own_tmp, signum):
    """Python FMUs (pythonfmu turns a KeyboardInterrupt inside an FMU call into fmi2Fatal,
    and the host sometimes crashes): the signal is delivered between blocks of steps."""
    rng = random.Random(signum)
    for attempt in range(20):
        out = tmp_path / f"run{attempt}"
        child = mr_cosim("run", "--system", system_ssp, "--duration", 600, "--out", out,
                         tmpdir=own_tmp)
        wait_for_handler(child)
        time.sleep(rng.uniform(0.0, 2.0))  # while importing, loading, initialising or stepping
        child.send_signal(signum)
        _, err = child.communicate(timeout=120)
        assert child.returncode == 128 + signum, (attempt, child.returncode, err)
        assert "Traceback" not in err and "fmi2Fatal" not in err, err
        assert f"interrupted by {signal.Signals(signum).name}" in err
        if "before the work started" in err:  # while the command's modules were imported
            assert not (out / "summary.json").exists()
            assert list(own_tmp.iterdir()) == []
            continue
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] in ("interrupted", "refused"), summary
        if summary["status"] == "interrupted":
            rows = _whole_rows(out / "timeseries.csv")
            reached = summary["time_reached"]  # None: stopped before the first point
            assert rows == (0 if reached is None else round(reached / 0.001) + 1)
        assert list(own_tmp.iterdir()) == [], "a temporary folder was left behind"


def test_in_the_api_the_interrupt_is_a_keyboard_interrupt_with_the_result(system_ssp, tmp_path):
    import os
    import threading

    from cosim.errors import CosimError, Interrupted
    from cosim.car.experiment import run
    csv = tmp_path / "timeseries.csv"
    stop = threading.Event()

    def signal_once_stepping():  # the event (rows after the first block), not a time: on
        # a loaded machine a timer of 1 s came while the FMUs were initialised
        while not stop.is_set():
            if csv.exists() and csv.stat().st_size > 100_000:
                os.kill(os.getpid(), signal.SIGINT)
                return
            time.sleep(0.01)
    sender = threading.Thread(target=signal_once_stepping, daemon=True)
    sender.start()
    try:
        with pytest.raises(KeyboardInterrupt) as caught:
            run(system_ssp, scenario="combined", duration=600.0, out_dir=tmp_path)
    finally:
        stop.set()
        sender.join()
    exc = caught.value
    assert isinstance(exc, Interrupted) and not isinstance(exc, CosimError)
    assert exc.result.status == "interrupted" and exc.result.time_reached > 0
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "interrupted"
    # the handler is restored: a later SIGINT is Python's KeyboardInterrupt again
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("command", ["validate", "compare", "export-system"])
def test_other_commands_stop_cleanly_too(system_ssp, fmu_dir, tmp_path, own_tmp, command,
                                         signum):
    """validate ends its child processes, compare its runs, export-system its folder; the
    exit code is 128 + the signal whether the work had a point to stop at or finished."""
    args = {"validate": ["validate", fmu_dir / "VehiclePlant.fmu",
                         fmu_dir / "SuspensionController.fmu"],
            "compare": ["compare", "--system", system_ssp, "--seeds", 3, "--duration", 20,
                        "--out", tmp_path / "cmp"],
            "export-system": ["export-system", "--system", system_ssp, "--out",
                              tmp_path / "car.fmu"]}[command]
    rng = random.Random(f"{command}{signum}")
    delivered = 0
    # export-system takes about 0.6 s in all: its signals come earlier
    window = (0.15, 0.7) if command == "export-system" else (0.6, 1.5)
    for attempt in range(8):
        child = mr_cosim(*args, tmpdir=own_tmp)
        wait_for_handler(child)
        time.sleep(rng.uniform(*window))
        if child.poll() is None:  # still working: the signal reaches it
            child.send_signal(signum)
            delivered += 1
        _, err = child.communicate(timeout=120)
        # -signum: it came after cosim.cli.main's main had returned, while Python shut down,
        # and the default action ended the process (a shell shows 128 + the signal)
        code = 128 - child.returncode if child.returncode < 0 else child.returncode
        expected = 128 + signum if code != 0 else 0
        assert code == expected, (command, attempt, child.returncode, err)
        assert "Traceback" not in err, err
        if child.returncode > 0:
            assert signal.Signals(signum).name in err, err
        assert list(own_tmp.iterdir()) == [], "a temporary folder was left behind"
        if delivered >= 3:
            break
    assert delivered, "the command always finished before the signal"


def _first_second_args(command, system_ssp, fmu_dir, out):
    return {"modes": ["modes"],
            "run": ["run", "--system", system_ssp, "--duration", 1.0, "--no-plot",
                    "--no-progress", "--out", out],
            "validate": ["validate", fmu_dir / "SuspensionController.fmu"],
            "sweep": ["sweep", "--system", system_ssp, "--workers", 1, "--seeds", 2,
                      "--duration", 0.2, "--no-plots", "--no-progress", "--out", out],
            }[command]


def _signal_in_the_first_second(args, signum, rng_seed, tmpdir):
    """One child: wait for its handler (the event), then the signal at a random moment
    within the next second; its stdout is held full (fault_helpers.HeldStdout), so whatever the
    moment, the child is still there to get it."""
    rng = random.Random(rng_seed)
    held = HeldStdout()
    child = mr_cosim(*args, tmpdir=tmpdir, stdout=held.write_fd)
    held.started()
    try:
        wait_for_handler(child)
        time.sleep(rng.uniform(0.0, 1.0))
        alive = child.poll() is None
        child.send_signal(signum)
    finally:
        held.release()
        _, err = child.communicate(timeout=300)
    code = child.returncode
    # ended by the signal's default action (after cosim.cli.main's main returned, while Python
    # shut down): a shell shows 128 + the signal, as it does for our own exit code
    return alive, (128 - code if code < 0 else code), err, held.text()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("command", ["modes", "run", "validate", "sweep"])
def test_a_signal_in_the_first_second_stops_every_command_60_times(
        system_ssp, fmu_dir, tmp_path, own_tmp, command, signum):
    """Before: a signal while Python imported the command's modules was dropped (``modes``
    exited 0 in 6 of 150 tries) or the handler failed inside that import ("ImportError:
    cannot import name 'Interrupted' from partially initialized module
    'cosim.engine.lifecycle'", exit 1). The moment is drawn after the child has installed its
    handler (cosim.cli.main's first line): before that Python's own start runs with the default
    dispositions (docs/faults.md says what happens then)."""
    from concurrent.futures import ThreadPoolExecutor
    jobs = [(_first_second_args(command, system_ssp, fmu_dir, tmp_path / f"o{i}"), signum,
             f"{command}{signum}{i}", own_tmp) for i in range(60)]
    with ThreadPoolExecutor(8) as pool:
        outcomes = list(pool.map(lambda job: _signal_in_the_first_second(*job), jobs))
    wrong = [(i, code, err[-400:]) for i, (alive, code, err, _) in enumerate(outcomes)
             if code != 128 + signum or "Traceback" in err or "internal error" in err]
    assert not wrong, wrong
    assert all(alive for alive, *_ in outcomes), "a child ended before its signal"
    assert list(own_tmp.iterdir()) == [], "a temporary folder was left behind"
