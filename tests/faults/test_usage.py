"""Exit 2 for every bad input (issue 23, item 7): each refusal names the thing, what it
accepts and the value, and the option that helps; no traceback, never "internal error"
(exit 70, for our own bugs), and nothing that was bad accepted silently.

Most commands run in this process (`cosim.cli.main.main`, the same code as the console
script); the ones that start a dask cluster or could hang run as children."""
import contextlib
import io
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fault_helpers import mr_cosim
from test_sizes import damper_system  # noqa: F401 - a fixture


def _cli(*args):
    """``mr-cosim ARGS`` in this process: (exit code, stderr)."""
    from cosim.cli.main import main
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main([str(a) for a in args])
    return code, err.getvalue()


def _child(*args, guard_s=90, tmpdir=None):
    """``mr-cosim ARGS`` as a child process (a guard against a hang only)."""
    proc = mr_cosim(*args, tmpdir=tmpdir)
    try:
        _, err = proc.communicate(timeout=guard_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"mr-cosim {' '.join(map(str, args))} still ran after {guard_s} s")
    return proc.returncode, err


def _usage(result, *parts):
    code, err = result
    assert code == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert "Exception ignored" not in err, err
    for part in parts:
        assert part in err, (part, err)


# ----------------------------------------------------------------------------- sweep

SEEDS = ("seeds must be a count >= 1 (8 is 1..8), a:b with whole numbers 0 <= a <= b "
         "(3:10 is 3..10) or a list of whole numbers >= 0 (1,4,7) but was")


@pytest.mark.parametrize("seeds", ["1e3", "1.5", "1:x", "-2", "5:3"])
def test_sweep_seeds_that_are_not_whole_numbers_are_named(system_ssp, tmp_path, seeds):
    _usage(_cli("sweep", "--system", system_ssp, "--dry-run", "--seeds", seeds,
                "--out", tmp_path / "o"), SEEDS, repr(seeds))


@pytest.mark.parametrize("text, parts", [
    ("seeds = [1.5, 2.7]\n", (SEEDS, "[1.5, 2.7]")),
    ("seeds = [1\nalpha = \n", ("is not valid TOML", "line 2")),
    ("sample_seed = -1\nsamples = 2\nalpha = \"0:1\"\n",
     ("sample_seed (--sample-seed) must be a whole number >= 0 but was -1",)),
    ("samples = 2.5\nalpha = \"0:1\"\n",
     ("samples (--sample) must be a whole number >= 1 but was 2.5",)),
], ids=["float-seeds", "malformed", "negative-sample-seed", "float-samples"])
def test_a_sweep_configuration_is_checked_by_name(system_ssp, tmp_path, text, parts):
    config = tmp_path / "sweep.toml"
    config.write_text(text)
    _usage(_cli("sweep", "--system", system_ssp, "--dry-run", "--config", config,
                "--out", tmp_path / "o"), str(config) if "TOML" in parts[0] else "", *parts)


def test_a_sweep_value_outside_its_range_is_refused_before_any_run(system_ssp, tmp_path):
    """docs/results.md said such a run "is recorded with its error and the sweep goes on";
    the sweep refuses it up front (the range is the FMU's declared one: alpha in [0, 1])."""
    out = tmp_path / "o"
    _usage(_cli("sweep", "--system", system_ssp, "--set", "alpha=1.5", "--seeds", "1",
                "--duration", "0.1", "--no-progress", "--out", out),
           "the sweep does not fit the system",
           "controller.alpha: must be a finite number in [0.0, 1.0] (Real) but was 1.5")
    assert not out.exists() or list(out.iterdir()) == []  # nothing run, nothing cached


def test_sweep_sample_seed_below_zero_is_named(system_ssp, tmp_path):
    _usage(_cli("sweep", "--system", system_ssp, "--dry-run", "--sample", "2", "--alpha",
                "0:1", "--sample-seed", "-1", "--out", tmp_path / "o"),
           "sample_seed (--sample-seed) must be a whole number >= 0 but was -1")


def test_sweep_road_class_is_checked_before_any_run_or_cache(system_ssp, tmp_path):
    _usage(_cli("sweep", "--system", system_ssp, "--dry-run", "--road-class", "Z",
                "--out", tmp_path / "o"),
           "road_class must be one of the ISO 8608 classes A, B, C, D, E, F, G, H but was 'Z'")
    assert not (tmp_path / "o" / "cache").exists()


def test_a_malformed_scheduler_address_is_refused_at_once(system_ssp, tmp_path):
    _usage(_child("sweep", "--system", system_ssp, "--seeds", "1", "--scheduler", "garbage",
                  "--out", tmp_path / "o", guard_s=30),
           "scheduler (--scheduler) must be a dask scheduler's address [tcp://]host:port",
           "but was 'garbage'")


@pytest.mark.parametrize("address", ["garbage", "tcp://host", "tcp://host:0",
                                     "tcp://host:70000", "http://host:8786", ""])
def test_the_scheduler_check(address):
    from cosim.errors import UsageError
    from cosim.runs.cluster import check_scheduler
    with pytest.raises(UsageError, match=r"must be a dask scheduler's address"):
        check_scheduler(address)


@pytest.mark.parametrize("address", ["tcp://scheduler-host:8786", "localhost:8786",
                                     "tls://10.0.0.1:8786", "tcp://[::1]:8786",
                                     "inproc://192.0.2.2/6586/1"])
def test_the_scheduler_check_takes_dask_addresses(address):
    from cosim.runs.cluster import check_scheduler
    assert check_scheduler(address) == address


@pytest.mark.parametrize("args, option", [(("--throughput", "0"), "--throughput"),
                                          (("--throughput", "1", "--repeats", "0"),
                                           "--repeats")])
def test_throughput_options_are_checked_before_the_benchmark(system_ssp, args, option):
    _usage(_child("sweep", "--system", system_ssp, *args, guard_s=60),
           f"{option} must be a whole number >= 1 but was 0")


def test_bench_options_are_checked_before_the_first_run(system_ssp):
    _usage(_child("bench", "--system", system_ssp, "--memory-step", "0", guard_s=60),
           "memory_step (--memory-step) must be a finite number > 0 s but was 0.0")


# ----------------------------------------------------------------------------- run --input

@pytest.mark.parametrize("text, parts", [
    ("time,rate\n0,0\n1,abc\n", ("line 3, column 'rate': non-numeric value 'abc'",)),
    ("", ("is empty; expected a header 'time,<input>,...'",)),
    ("time,rate,rate\n0,0,0\n1,1,1\n", ("line 1: column 'rate' appears twice",)),
    ("time;rate\n0;0\n1;1\n", ("line 1: the columns are separated by ';', not commas",)),
    ("time,rate\n0,0\n", ("has 1 row(s) of numbers but needs at least 2",)),
    ("time,rate\n0,0,1\n1,1\n", ("line 2: 3 fields but the header has 2",)),
], ids=["text-cell", "empty", "duplicate-column", "semicolons", "one-row", "fields"])
def test_run_input_csv_problems_are_named(damper_system, tmp_path, text, parts):
    csv = tmp_path / "in.csv"
    csv.write_text(text)
    _usage(_cli("run", "--system", damper_system, "--input", csv, "--duration", "0.01",
                "--out", tmp_path / "o"), f"--input {csv}", *parts)


def test_run_input_reads_a_good_table(damper_system, tmp_path):
    csv = tmp_path / "in.csv"
    csv.write_text('"time","rate"\n0,0\n1,0.5\n')
    code, err = _cli("run", "--system", damper_system, "--input", csv, "--duration", "0.01",
                     "--out", tmp_path / "o")
    assert code == 0, err


# ----------------------------------------------------------------------------- FMUs

def _rewrite(src: Path, dst: Path, drop=(), replace=None) -> Path:
    replace = replace or {}
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zo:
        for info in zi.infolist():
            if any(info.filename.startswith(d) for d in drop):
                continue
            data = replace.get(info.filename, zi.read(info))
            zo.writestr(info.filename, data)
    return dst


def _ssp_with(system_ssp: Path, dst: Path, member: str, fmu: Path) -> Path:
    """``system_ssp`` with ``member`` (``resources/X.fmu``) replaced by ``fmu``."""
    return _rewrite(system_ssp, dst, replace={member: fmu.read_bytes()})


@pytest.fixture
def win64_only(fmu_dir, tmp_path):
    return _rewrite(fmu_dir / "SuspensionController.fmu", tmp_path / "Win64Only.fmu",
                    drop=("binaries/linux64/", "binaries/darwin64/"))


@pytest.fixture
def broken_binary(fmu_dir, tmp_path):
    from fmpy import platform, sharedLibraryExtension
    name = f"binaries/{platform}/SuspensionController{sharedLibraryExtension}"
    return _rewrite(fmu_dir / "SuspensionController.fmu", tmp_path / "Broken.fmu",
                    replace={name: b"not a shared library"})


@pytest.mark.parametrize("how", ["replace", "system"])
def test_an_fmu_without_a_binary_for_this_platform_is_named_before_any_fmu_loads(
        system_ssp, win64_only, tmp_path, how):
    from fmpy import platform
    args = (("--system", system_ssp, "--replace", f"controller={win64_only}") if how == "replace"
            else ("--system", _ssp_with(system_ssp, tmp_path / "sys.ssp",
                                        "resources/SuspensionController.fmu", win64_only)))
    _usage(_cli("run", *args, "--duration", "0.01", "--out", tmp_path / "o", "--no-plot"),
           "controller:", f"has no binary for this platform (binaries/{platform}/"
           "SuspensionController", "it has binaries for win64")


@pytest.mark.parametrize("how", ["replace", "system"])
def test_an_fmu_whose_binary_cannot_be_loaded_is_named(system_ssp, broken_binary, tmp_path,
                                                       how, own_tmp):
    args = (("--system", system_ssp, "--replace", f"controller={broken_binary}")
            if how == "replace" else
            ("--system", _ssp_with(system_ssp, tmp_path / "sys.ssp",
                                   "resources/SuspensionController.fmu", broken_binary)))
    _usage(_child("run", *args, "--duration", "0.01", "--out", tmp_path / "o", "--no-plot",
                  tmpdir=own_tmp),
           "controller: the binary of", "cannot be loaded on this platform",
           "rebuild the FMU")
    assert list(own_tmp.iterdir()) == []  # every FMU freed, every folder removed


# ----------------------------------------------------------------------------- others

@pytest.mark.subprocess
def test_inverse_refuses_c_eq_on_not_above_c_eq_off(tmp_path):
    study = tmp_path / "inverse.toml"
    study.write_text("seeds = 1\nduration = 1.0\n[grid]\nc_eq_off = [2000.0]\n"
                     "c_eq_on = [1000.0]\n")
    _usage(_child("inverse", study, "--out", tmp_path / "o", "--workers", "1", guard_s=60),
           "every grid.c_eq_on must be above every grid.c_eq_off",
           "but c_eq_on 1000.0 <= c_eq_off 2000.0 [N*s/m]")


@pytest.mark.parametrize("out, what", [("x.txt", "its suffix is '.txt'; for example "
                                                 "--out {tmp}/x.fmu"),
                                       ("DIR", "a folder; for example --out "
                                               "{tmp}/DIR/FullVehicle.fmu")])
def test_export_system_writes_only_an_fmu_file(system_ssp, tmp_path, out, what):
    target = tmp_path / out
    if out == "DIR":
        target.mkdir()
    _usage(_cli("export-system", "--system", system_ssp, "--out", target),
           "out (--out) must be the path of the .fmu file to write",
           what.format(tmp=tmp_path))
    assert not (tmp_path / "DIR" / "clean.fmu").exists()
    assert not (tmp_path / "x.txt").exists()


def test_a_road_csv_with_a_negative_speed_is_refused(system_ssp, tmp_path):
    csv = tmp_path / "road.csv"
    csv.write_text("# speed [m/s]: -5\ntime,road_FL,road_FR,road_RL,road_RR\n"
                   "0,0,0,0,0\n1,0,0,0,0\n")
    _usage(_cli("run", "--system", system_ssp, "--road-csv", csv, "--duration", "0.01",
                "--out", tmp_path / "o", "--no-plot"),
           f"{csv}, line 1: metadata 'speed [m/s]' must be a finite number > 0 m/s",
           "but was -5.0")


def test_a_parameter_given_twice_in_one_ssv_is_refused_with_both_places(system_ssp,
                                                                         tmp_path):
    def twice(xml: bytes) -> bytes:
        return xml.replace(b"  </ssv:Parameters>", b"""    <ssv:Parameter name="controller.strategy">
      <ssv:Enumeration value="skyhook"/>
    </ssv:Parameter>
  </ssv:Parameters>""")
    with zipfile.ZipFile(system_ssp) as z:
        ssv = z.read("resources/combined.ssv")
    lines = ssv.decode().splitlines()
    first = next(i + 1 for i, line in enumerate(lines) if '"controller.strategy"' in line)
    # the new one starts where </ssv:Parameters> was
    second = next(i + 1 for i, line in enumerate(lines) if line.strip() == "</ssv:Parameters>")
    ssp = _rewrite(system_ssp, tmp_path / "twice.ssp",
                   replace={"resources/combined.ssv": twice(ssv)})
    _usage(_cli("run", "--system", ssp, "--duration", "0.01", "--out", tmp_path / "o",
                "--no-plot"),
           "parameter set 'combined' in resources/combined.ssv gives controller.strategy "
           f"twice, at line {first} ('combined') and at line {second} ('skyhook')")


@pytest.fixture(scope="module")
def road_inside(fmu_dir):
    """FullVehicleRoad.ssp: the car with its road inside (a RoadPlayback FMU)."""
    from cosim.build.python_fmus import build_road_system
    return build_road_system(fmu_dir, log=lambda *_: None)[1][0]


@pytest.mark.parametrize("option", [("--road-csv", "road.csv"), ("--seed", "3"),
                                    ("--road-class", "A"), ("--speed-kmh", "60.0")])
def test_road_options_on_a_system_whose_road_is_inside_are_refused(road_inside, tmp_path,
                                                                   option):
    _usage(_cli("run", "--system", road_inside, *option, "--duration", "0.01",
                "--out", tmp_path / "o", "--no-plot"),
           f"{option[0]} {option[1]}: {road_inside} has its road inside it (a RoadPlayback FMU")


def test_compare_on_a_system_whose_road_is_inside_takes_one_seed_and_says_so(road_inside,
                                                                             tmp_path):
    _usage(_cli("compare", "--system", road_inside, "--seeds", "3", "--duration", "0.01",
                "--out", tmp_path / "o"),
           "seeds (--seeds) must be 1", "every seed is the same road",
           "3 seeds would be 3 copies of one run")
    _usage(_cli("compare", "--system", road_inside, "--road-class", "A", "--duration", "0.01",
                "--out", tmp_path / "o"), "road_class (--road-class)", "has its road inside")
    code, err = _cli("compare", "--system", road_inside, "--duration", "0.05",
                     "--out", tmp_path / "o")
    assert code == 0, err
    report = (tmp_path / "o" / "report.md").read_text()
    assert "The road inside the system (a RoadPlayback FMU; every seed is the same road)" \
        in report
    assert "road realisations" not in report


@pytest.mark.subprocess
@pytest.mark.parametrize("args", [["variables"], ["modes", "--json"]])
def test_a_reader_that_goes_away_ends_the_command_quietly(args):
    """``mr-cosim variables | head``: the pipe's reader is gone before the command writes (the
    read end is closed at once, so the first write fails whatever the timing): exit 141, as
    a command that SIGPIPE ends, and nothing on stderr. Before: 'error: Broken pipe', 1."""
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 141
    assert err == b""
