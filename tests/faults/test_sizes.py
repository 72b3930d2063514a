"""Every size decided before it is spent (issue 23, item 3): steps, durations, speeds, road
grids, sweep sizes, input files and archive contents are checked against the memory they
need before anything is allocated, and refused with exit 2 naming the figure, the limit and
the option that helps.

The children run under an address-space limit (``RLIMIT_AS``) well below the machine's
memory, so that code which allocates first fails with a MemoryError (exit 70) instead of
taking the machine; and with a time limit only as a guard against a hang (the refusal is
expected at once, before any run)."""
import os
import resource
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fault_helpers import mr_cosim

#: the address space a child may take: the interpreter, numpy, scipy and fmpy need about
#: 1 GB of it; a road or a grid that is allocated before it is checked does not fit
CHILD_ADDRESS_SPACE = 3 * 1024 ** 3
GUARD_S = 120  # a hang guard only: every refusal here comes before any work


def _limited():
    resource.setrlimit(resource.RLIMIT_AS, (CHILD_ADDRESS_SPACE, CHILD_ADDRESS_SPACE))


def _refused(*args, tmpdir=None, env=None):
    """``mr-cosim ARGS`` under the limits: (exit code, stderr)."""
    old = {}
    for k, v in (env or {}).items():
        old[k], os.environ[k] = os.environ.get(k), v
    try:
        proc = mr_cosim(*args, tmpdir=tmpdir, preexec=_limited)
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    try:
        _, err = proc.communicate(timeout=GUARD_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"mr-cosim {' '.join(map(str, args))} still ran after {GUARD_S} s")
    return proc.returncode, err


def _assert_usage(code, err, *parts):
    assert code == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    for part in parts:
        assert part in err, (part, err)


# ----------------------------------------------------------------------------- the road

def test_a_coherent_road_at_a_crawl_is_refused_before_its_grid_is_allocated(system_ssp,
                                                                             tmp_path):
    # 0.001 km/h: 20 correlation times 1 / (2 pi n1 v) are 1.15e6 s, a grid of 2**31 points
    code, err = _refused("run", "--system", system_ssp, "--road-mode", "coherent",
                         "--speed-kmh", "0.001", "--duration", "1", "--out", tmp_path / "o")
    _assert_usage(code, err, "coherent road's spectral grid of 2,147,483,648 points",
                  "above the limit of", "MRSC_MAX_MEMORY_BYTES", "--speed-kmh", "--step",
                  "--road-mode delayed")


def test_a_coherent_road_at_an_absurd_speed_is_refused_at_once(system_ssp, tmp_path):
    # 1e9 km/h: a sample every 278 km, 2.7 million aliases of the cross-spectrum to sum
    code, err = _refused("run", "--system", system_ssp, "--road-mode", "coherent",
                         "--speed-kmh", "1e9", "--duration", "1", "--out", tmp_path / "o")
    _assert_usage(code, err, "sample spacing v dt = 2.778e+05 m", "aliases",
                  f"above the limit of {2 ** 26:,}", "--speed-kmh", "--road-mode delayed")


@pytest.mark.subprocess
def test_the_coherent_grid_bound_is_the_memory_limit(monkeypatch):
    # the default road's grid: 20 s at 1 ms, 40 km/h: M = 2**16 >= 20002 + 20 / (a dt)
    from cosim.errors import UsageError
    from cosim.car.road import ROAD_BYTES_PER_SAMPLE, generate_road
    a_dt = 2 * np.pi * 0.01 * (40 / 3.6) * 0.001
    m = 1 << (20002 + int(np.ceil(20 / a_dt))).bit_length()
    assert m == 65536
    monkeypatch.setenv("MRSC_MAX_MEMORY_BYTES", str(m * ROAD_BYTES_PER_SAMPLE - 1))
    with pytest.raises(UsageError, match=r"grid of 65,536 points .* above the limit of "
                                         rf"{m * ROAD_BYTES_PER_SAMPLE - 1:,} bytes"):
        generate_road("D", 40.0, duration=20.001, dt=0.001, mode="coherent")
    monkeypatch.setenv("MRSC_MAX_MEMORY_BYTES", str(m * ROAD_BYTES_PER_SAMPLE))
    assert generate_road("D", 40.0, duration=20.001, dt=0.001, mode="coherent").time.size \
        == 20002


@pytest.mark.parametrize("args, parts", [
    (("--step", "1e-9"), ("the road of 20,000,000,001 samples", "above the limit of",
                          "--step, --duration")),
    (("--duration", "1e9"), ("the road of 1,000,000,000,001 samples", "--step, --duration")),
    (("--step", "1e-300"), ("step (--step) must advance the time", "at t0 + duration = 20.0",
                            "but was 1e-300")),
], ids=["step-1e-9", "duration-1e9", "step-1e-300"])
def test_a_run_too_long_for_memory_is_refused_before_its_road_is_made(system_ssp, tmp_path,
                                                                      args, parts):
    code, err = _refused("run", "--system", system_ssp, *args, "--out", tmp_path / "o")
    _assert_usage(code, err, *parts)


# ----------------------------------------------------------------------------- sweeps

def test_a_sweep_grid_is_counted_as_a_product_before_it_is_expanded(system_ssp, tmp_path):
    code, err = _refused("sweep", "--system", system_ssp, "--dry-run", "--seeds", "2000",
                         "--alpha", "0:1:2000", "--out", tmp_path / "o")
    _assert_usage(code, err, "4,000,000 runs (2000 controller.alpha x 2000 seed)",
                  "above the limit of 100,000 runs", "MRSC_MAX_SWEEP_RUNS", "--seeds")


def test_the_sweep_limit_is_settable_and_counts_samples(monkeypatch):
    from cosim.errors import UsageError
    from cosim.runs.spec import expand
    monkeypatch.setenv("MRSC_MAX_SWEEP_RUNS", "6")
    assert len(expand({"seeds": 3, "controller.alpha": [0.2, 0.4]})) == 6
    with pytest.raises(UsageError, match=r"7 runs \(7 seeds\), above the limit of 6 runs"):
        expand({"seeds": 7})
    with pytest.raises(UsageError, match=r"8 runs \(2 seed x 4 samples\)"):
        expand({"seeds": 2, "controller.alpha": "0:1"}, samples=4)
    monkeypatch.setenv("MRSC_MAX_SWEEP_RUNS", "many")
    with pytest.raises(UsageError, match=r"MRSC_MAX_SWEEP_RUNS must be a whole number >= 1 "
                                         r".* but was 'many'"):
        expand({"seeds": 2})


# ----------------------------------------------------------------------------- input files

@pytest.mark.subprocess
def test_validate_refuses_a_device(tmp_path):
    code, err = _refused("validate", "/dev/zero", tmpdir=None)
    _assert_usage(code, err, "/dev/zero cannot be read: it is a device", "regular file")


@pytest.mark.subprocess
def test_sweep_dry_run_refuses_a_device_as_its_system(tmp_path):
    code, err = _refused("sweep", "--system", "/dev/zero", "--dry-run", "--out", tmp_path / "o")
    _assert_usage(code, err, "--system /dev/zero cannot be read: it is a device")


@pytest.fixture
def damper_system(fmu_dir, tmp_path) -> Path:
    """A system that is not the car: one MR damper whose deflection rate is the system's
    input ``rate``."""
    ssd = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="Damper">
  <ssd:System name="Damper">
    <ssd:Connectors><ssd:Connector name="rate" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors>
    <ssd:Elements>
      <ssd:Component name="damper" type="application/x-fmu-sharedlibrary" source="resources/MRDamper.fmu">
        <ssd:Connectors>
          <ssd:Connector name="defl_rate" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="F" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startConnector="rate" endElement="damper" endConnector="defl_rate"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"""
    path = tmp_path / "Damper.ssp"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.write(fmu_dir / "MRDamper.fmu", "resources/MRDamper.fmu")
    return path


def test_run_input_refuses_a_device(damper_system, tmp_path):
    code, err = _refused("run", "--system", damper_system, "--input", "/dev/zero",
                         "--duration", "0.01", "--out", tmp_path / "o")
    _assert_usage(code, err, "--input /dev/zero cannot be read: it is a device")


def test_a_road_csv_that_is_a_pipe_is_refused_without_waiting_for_a_writer(system_ssp,
                                                                           tmp_path):
    fifo = tmp_path / "road.csv"
    os.mkfifo(fifo)  # opening it for reading would wait for a writer forever
    code, err = _refused("run", "--system", system_ssp, "--road-csv", fifo, "--duration",
                         "0.01", "--out", tmp_path / "o")
    _assert_usage(code, err, f"road CSV file {fifo} cannot be read: it is a pipe")


def _road_csv(path: Path, rows: int, bad_row=None) -> Path:
    """A four-track road CSV of ``rows`` rows at 1 ms; row ``bad_row`` has a text cell."""
    t = (np.arange(rows) * 0.001).tolist()
    lines = ["time,road_FL,road_FR,road_RL,road_RR"]
    lines += [f"{x!r},0.001,0.002,0.003,0.004" for x in t]
    if bad_row is not None:
        lines[1 + bad_row] = f"{t[bad_row]!r},0.001,oops,0.003,0.004"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.subprocess
def test_a_road_csv_is_read_only_up_to_the_time_the_run_needs(tmp_path):
    from cosim.errors import UsageError
    from cosim.car.road_csv import read_road_csv
    path = _road_csv(tmp_path / "long.csv", 200_000, bad_row=150_000)  # line 150,002
    road = read_road_csv(path, until=1.0)
    assert road.time[-1] >= 1.0 and road.time.size < 20_000  # a few blocks, not 200 000 rows
    np.testing.assert_array_equal(road.time, np.arange(road.time.size) * 0.001)
    with pytest.raises(UsageError, match=r"line 150002, column 'road_FR': non-numeric value "
                                         r"'oops'"):
        read_road_csv(path)  # the whole file: the bad row is reached


def test_ctrl_c_stops_the_reading_of_a_road_csv(system_ssp, tmp_path):
    """SIGINT once the child has the CSV open (seen in /proc/<pid>/fd: an event, not a
    delay): it stops between two blocks of rows, with the file named, not after the whole
    file (exit 130)."""
    import signal
    rows = 400_000
    path = tmp_path / "long.csv"
    t = np.arange(rows) * 0.001
    np.savetxt(path, np.column_stack([t] + [np.sin(t * k) * 0.01 for k in (1, 2, 3, 4)]),
               delimiter=",", header="time,road_FL,road_FR,road_RL,road_RR", comments="",
               fmt="%.17g")
    proc = mr_cosim("run", "--system", system_ssp, "--road-csv", path, "--duration",
                    f"{(rows - 2) * 0.001:.3f}", "--out", tmp_path / "o", "--no-plot",
                    tmpdir=tmp_path)
    fds = Path(f"/proc/{proc.pid}/fd")
    try:
        while proc.poll() is None:  # the event: the child has the CSV open
            try:
                if any(os.path.realpath(fd) == str(path) for fd in fds.iterdir()):
                    break
            except OSError:  # a descriptor closed while it was looked at
                continue
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=GUARD_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert f"interrupted by SIGINT while {path} was read" in err, err
    assert "Traceback" not in err


@pytest.mark.subprocess
def test_a_road_csv_above_the_memory_limit_is_refused_as_it_is_read(tmp_path, monkeypatch):
    from cosim.errors import UsageError
    from cosim.car.road_csv import read_road_csv
    path = _road_csv(tmp_path / "big.csv", 100_000)  # 100 000 x 5 doubles = 4 MB
    monkeypatch.setenv("MRSC_MAX_MEMORY_BYTES", "1M")
    with pytest.raises(UsageError, match=r"big.csv: its rows up to line [\d,]+ already take "
                                         r".* above the limit of 1,048,576 bytes .*"
                                         r"MRSC_MAX_MEMORY_BYTES"):
        read_road_csv(path)
    assert read_road_csv(path, until=2.0).time[-1] >= 2.0  # a short run still reads it


# ----------------------------------------------------------------------------- archives

def test_a_padded_zip_bomb_is_refused_on_its_total(system_ssp, tmp_path):
    """400 entries of 1 MiB of zeros (each just not a "large" entry) and incompressible
    padding that keeps the whole archive under the ratio: refused by the total of the
    entries compressed above the ratio, before a byte is written. (40 entries here: the
    same shape, ten times smaller.)"""
    from cosim.engine.archive import check_archive
    from cosim.errors import ArchiveError
    bomb = tmp_path / "padded.ssp"
    with zipfile.ZipFile(system_ssp) as zi, zipfile.ZipFile(bomb, "w") as zo:
        for info in zi.infolist():
            zo.writestr(info, zi.read(info))
        for k in range(40):
            zo.writestr(zipfile.ZipInfo(f"resources/pad/z{k}.bin"), bytes(1024 ** 2),
                        compress_type=zipfile.ZIP_DEFLATED)
        zo.writestr(zipfile.ZipInfo("resources/pad/random.bin"),
                    np.random.default_rng(1).bytes(1_200_000), compress_type=zipfile.ZIP_STORED)
    infos = zipfile.ZipFile(bomb).infolist()
    total = sum(i.file_size for i in infos)
    # no entry alone trips the ratio: those compressed above it are not "large"
    assert all(i.file_size <= 1024 ** 2 for i in infos if i.file_size > 200 * i.compress_size)
    assert total / sum(i.compress_size for i in infos) < 200  # the whole is under the ratio
    with pytest.raises(ArchiveError, match=r"40 of its entries are compressed above the ratio "
                                           r"limit of 200 .* unpack together to 41,943,040 "
                                           r"bytes \(40 MiB\), above the 1,048,576 bytes"):
        check_archive(bomb)
    code, err = _refused("run", "--system", bomb, "--duration", "0.01",
                         "--out", tmp_path / "o", tmpdir=tmp_path)
    _assert_usage(code, err, "40 of its entries are compressed above the ratio limit",
                  "MRSC_MAX_COMPRESSION_RATIO")
    assert not any(p.name.startswith("mrsc_") for p in tmp_path.iterdir())
