"""Bad input without surprises (archive limits, truncated archives, NaN in a .ssv, strict JSON, the memory limit): zip
bombs, truncated archives, refused entry names, files that are not FMUs, NaN in a parameter
set, values that overflow, runs that cannot fit. Each test provokes the fault and checks
that the message names the thing, the limit or range and the value, and that nothing is
left behind."""
import io
import json
import re
import stat
import struct
import zipfile
from pathlib import Path

import pytest

from fault_helpers import mr_cosim

ZEROS_MB = 200  # the SSP of the issue: 0.9 MB holding 200 MB of zeros


# ----------------------------------------------------------------------------- helpers

def _copy_zip(src: Path, dst: Path, replace=None, add=()):
    """``src`` rewritten to ``dst``: ``replace`` {name: bytes or callable(bytes) -> bytes},
    ``add`` [(ZipInfo or name, bytes)]; each entry keeps its compression."""
    replace = replace or {}
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for info in zi.infolist():
            data = zi.read(info)
            if info.filename in replace:
                new = replace[info.filename]
                data = new(data) if callable(new) else new
            zo.writestr(info, data)
        for info, data in add:
            zo.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
    return dst


def _zeros_entry(z: zipfile.ZipFile, name: str, megabytes: int = ZEROS_MB):
    """``megabytes`` MiB of zeros, compressed as ``z`` compresses (deflate: ~1/1030)."""
    with z.open(name, "w") as f:
        block = bytes(1024 ** 2)
        for _ in range(megabytes):
            f.write(block)


def _bomb(src: Path, dst: Path, name="resources/zeros.bin", megabytes=ZEROS_MB) -> Path:
    _copy_zip(src, dst)
    with zipfile.ZipFile(dst, "a", compression=zipfile.ZIP_DEFLATED) as z:
        _zeros_entry(z, name, megabytes)
    return dst


def _left(folder: Path) -> list:
    return sorted(p.name for p in Path(folder).iterdir())


@pytest.fixture
def isolated_tmp(own_tmp, monkeypatch):
    """The API's temporary folders in a folder of the test's own."""
    import tempfile
    monkeypatch.setenv("TMPDIR", str(own_tmp))
    monkeypatch.setattr(tempfile, "tempdir", None)
    yield own_tmp
    tempfile.tempdir = None


# ----------------------------------------------------------------------------- zip bombs

def test_a_zip_bomb_ssp_is_refused_from_its_directory_before_a_byte_is_written(
        system_ssp, tmp_path, isolated_tmp, monkeypatch):
    from cosim.engine import archive
    from cosim.engine.ssp import open_system
    from cosim.errors import SystemDescriptionError
    bomb = _bomb(system_ssp, tmp_path / "bomb.ssp")
    assert bomb.stat().st_size < 3 * 1024 ** 2  # a small file...

    def no_write(*a, **k):
        raise AssertionError("an entry was written before the limits were checked")
    monkeypatch.setattr(archive, "_write_entry", no_write)
    with pytest.raises(SystemDescriptionError) as caught:
        with open_system(bomb):
            pass
    text = str(caught.value)
    assert "bomb.ssp" in text and "'resources/zeros.bin'" in text
    assert "209,715,200 bytes (200 MiB)" in text  # the figure
    assert re.search(r"compression ratio of 10\d\d, above the limit of 200\b", text), text
    assert "MRSC_MAX_COMPRESSION_RATIO" in text  # how to raise it
    assert _left(isolated_tmp) == []


def test_the_limits_are_settable_and_the_total_is_checked_too(system_ssp, tmp_path,
                                                              monkeypatch):
    from cosim.engine.archive import check_archive
    from cosim.errors import ArchiveError
    bomb = _bomb(system_ssp, tmp_path / "bomb.ssp")
    monkeypatch.setenv("MRSC_MAX_COMPRESSION_RATIO", "5000")
    assert len(check_archive(bomb)) == len(zipfile.ZipFile(system_ssp).infolist()) + 1
    monkeypatch.setenv("MRSC_MAX_UNPACKED_BYTES", "100M")
    with pytest.raises(ArchiveError) as caught:
        check_archive(bomb)
    text = str(caught.value)
    assert "unpacks to 211," in text and "above the limit of 104,857,600 bytes (100 MiB)" in text
    assert "MRSC_MAX_UNPACKED_BYTES" in text
    monkeypatch.setenv("MRSC_MAX_UNPACKED_BYTES", "lots")
    with pytest.raises(ValueError, match=r"MRSC_MAX_UNPACKED_BYTES must be a size in bytes "
                                         r"> 0 .* but was 'lots'"):
        check_archive(bomb)
    monkeypatch.setenv("MRSC_MAX_UNPACKED_BYTES", "")
    monkeypatch.setenv("MRSC_MAX_COMPRESSION_RATIO", "0.5")
    with pytest.raises(ValueError, match=r"MRSC_MAX_COMPRESSION_RATIO must be a finite "
                                         r"number >= 1 .* but was '0.5'"):
        check_archive(bomb)


def test_many_small_entries_are_held_to_the_ratio_as_a_whole(tmp_path):
    from cosim.engine.archive import LARGE_ENTRY_BYTES, check_archive
    from cosim.errors import ArchiveError
    path = tmp_path / "many.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for k in range(8):
            z.writestr(f"part{k}.bin", bytes(LARGE_ENTRY_BYTES // 2))  # each below 1 MiB
    with pytest.raises(ArchiveError, match=r"its 8 entries unpack to 4,194,304 bytes .* "
                                           r"above the limit of 200"):
        check_archive(path)


def test_a_zip_bomb_fmu_in_an_ssp_is_refused_before_any_fmu_loads(system_ssp, tmp_path,
                                                                  isolated_tmp):
    from cosim.car.experiment import run
    from cosim.errors import SystemDescriptionError

    def bomb_fmu(data: bytes) -> bytes:
        buffer = io.BytesIO(data)
        with zipfile.ZipFile(buffer, "a", compression=zipfile.ZIP_DEFLATED) as z:
            _zeros_entry(z, "resources/zeros.bin")
        return buffer.getvalue()
    ssp = _copy_zip(system_ssp, tmp_path / "fmu_bomb.ssp",
                    replace={"resources/VehiclePlant.fmu": bomb_fmu})
    with pytest.raises(SystemDescriptionError) as caught:
        run(ssp, duration=0.01, out_dir=tmp_path / "out")
    text = str(caught.value)
    assert "vehicle: resources/VehiclePlant.fmu: entry 'resources/zeros.bin' unpacks to " \
           "209,715,200 bytes" in text, text
    assert "above the limit of 200" in text and "MRSC_MAX_COMPRESSION_RATIO" in text
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "refused"
    assert _left(isolated_tmp) == []


def test_a_lying_header_is_caught_while_writing_and_nothing_is_kept(tmp_path):
    """The directory says 1000 bytes; the deflate stream holds 10 MB."""
    from cosim.engine.archive import extract
    from cosim.errors import ArchiveError
    data = bytes(10 * 1024 ** 2)
    path = tmp_path / "liar.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", b"<x/>")
        z.writestr("big.bin", data)
    raw = bytearray(path.read_bytes())
    real = struct.pack("<L", len(data))
    # the uncompressed size in the local header (offset 22) and in the directory (24)
    for sig, offset in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        pos = -1
        while (pos := raw.find(sig, pos + 1)) >= 0:
            if raw[pos + offset:pos + offset + 4] == real:
                raw[pos + offset:pos + offset + 4] = struct.pack("<L", 1000)
    path.write_bytes(bytes(raw))
    into = tmp_path / "into"
    with pytest.raises(ArchiveError, match=r"liar\.zip: corrupt: entry 'big\.bin' cannot be "
                                           r"unpacked \(BadZipFile: Bad CRC-32"):
        extract(path, into)
    assert not into.exists()


def test_the_running_total_stops_an_archive_that_passes_the_limit(tmp_path):
    """The count while writing, against the limit, whatever the directory said."""
    from cosim.engine import archive
    from cosim.errors import ArchiveError
    path = tmp_path / "a.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("a.bin", bytes(3 * 1024 ** 2))
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("a.bin")
        with pytest.raises(ArchiveError, match=r"unpacks to more than the limit of "
                                                       r"4,194,304 bytes .*MRSC_MAX_UNPACKED"):
            archive._write_entry(z, info, tmp_path / "out.bin", "a.zip",
                                 archive.Limits(4 * 1024 ** 2, 1e9), written=2 * 1024 ** 2)


def test_an_archive_that_does_not_fit_the_free_space_is_refused_before_writing(
        tmp_path, monkeypatch):
    import collections
    import shutil

    from cosim.engine.archive import extract
    path = tmp_path / "a.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("a.txt", b"x" * 5000)
    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10 ** 6, 10 ** 6, 100))
    with pytest.raises(OSError, match=r"unpacking .*a\.zip needs 5,000 bytes \(4.88 KiB\) but "
                                      r"the folder has 100 bytes free") as caught:
        extract(path, tmp_path / "into")
    assert caught.value.errno == 28 and not (tmp_path / "into").exists()


# ----------------------------------------------------------------------------- truncated

def _controller_end(ssp: Path) -> int:
    """Where the stored SuspensionController.fmu ends inside the SSP (its own end record)."""
    with zipfile.ZipFile(ssp) as z:
        info = z.getinfo("resources/SuspensionController.fmu")
    raw = ssp.read_bytes()
    (name_len, extra_len) = struct.unpack("<HH", raw[info.header_offset + 26:
                                                     info.header_offset + 30])
    return info.header_offset + 30 + name_len + extra_len + info.compress_size


@pytest.mark.parametrize("cut", ["after_fmu", "at_fmu_end", "half", "last_byte"])
def test_a_truncated_ssp_is_diagnosed_as_truncated_not_as_an_fmu(system_ssp, tmp_path,
                                                                 isolated_tmp, cut):
    from cosim.engine.ssp import open_system
    from cosim.errors import SystemDescriptionError
    raw = system_ssp.read_bytes()
    with zipfile.ZipFile(system_ssp) as z:
        assert z.getinfo("resources/SuspensionController.fmu").compress_type == 0
    end = _controller_end(system_ssp)
    size = {"after_fmu": end + 500, "at_fmu_end": end, "half": len(raw) // 2,
            "last_byte": len(raw) - 1}[cut]
    short = tmp_path / "FullVehicle.ssp"
    short.write_bytes(raw[:size])
    if cut == "after_fmu":  # the fault of the issue: Python's zipfile reads the FMU's list
        assert "resources/suspension_controller.py" in zipfile.ZipFile(short).namelist()
    with pytest.raises(SystemDescriptionError) as caught:
        with open_system(short):
            pass
    text = str(caught.value)
    assert "FullVehicle.ssp" in text and "truncated or corrupt" in text, text
    assert "not an SSP" not in text and "suspension_controller" not in text
    assert f"{size:,} bytes" in text or "not this file's own" in text
    assert _left(isolated_tmp) == []


def test_a_truncated_fmu_is_named_by_the_check(system_ssp, tmp_path):
    from cosim.engine.ssp import open_system
    from cosim.errors import SystemDescriptionError
    ssp = _copy_zip(system_ssp, tmp_path / "s.ssp",
                    replace={"resources/MRDamper.fmu": lambda d: d[:len(d) // 2]})
    with pytest.raises(SystemDescriptionError) as caught:
        with open_system(ssp):
            pass
    text = str(caught.value)
    assert "damper_FL: cannot read the model description of resources/MRDamper.fmu: " \
           "BadZipFile: truncated or corrupt" in text, text


# ----------------------------------------------------------------------------- entry names

def _symlink(name):
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info


@pytest.mark.parametrize("entry, reason", [
    ("/etc/evil", "an absolute name"),
    ("C:/Windows/evil.dll", "a drive letter"),
    ("resources/../../evil", "a '..' component"),
    ("binaries\\win64\\x.dll", "a backslash"),
    (_symlink("resources/link"), "a symbolic link"),
])
def test_refused_entry_names_are_named(tmp_path, entry, reason):
    from cosim.engine.archive import check_archive
    from cosim.errors import ArchiveError
    path = tmp_path / "x.fmu"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", b"<x/>")
        z.writestr(entry, b"/etc/passwd")
    name = entry if isinstance(entry, str) else entry.filename
    with pytest.raises(ArchiveError) as caught:
        check_archive(path)
    assert str(caught.value).startswith(f"{path}: entry {name!r} is refused: {reason}"), \
        str(caught.value)


def test_an_ssp_with_an_absolute_entry_name_is_refused(system_ssp, tmp_path, isolated_tmp):
    from cosim.engine.ssp import open_system
    from cosim.errors import SystemDescriptionError
    ssp = _copy_zip(system_ssp, tmp_path / "abs.ssp", add=[("/tmp/evil.txt", b"x")])
    with pytest.raises(SystemDescriptionError, match=r"abs\.ssp: 1 problem.*\n  entry "
                                                     r"'/tmp/evil\.txt' is refused: an "
                                                     r"absolute name"):
        with open_system(ssp):
            pass
    assert _left(isolated_tmp) == []


def test_an_fmu_in_an_ssp_with_an_absolute_entry_name_is_a_named_error(system_ssp, tmp_path,
                                                                       own_tmp):
    """Before: a traceback from fmpy ("Illegal path /etc/evil found in ...")."""
    def add_absolute(data: bytes) -> bytes:
        buffer = io.BytesIO(data)
        with zipfile.ZipFile(buffer, "a") as z:
            z.writestr("/etc/evil", b"x")
        return buffer.getvalue()
    ssp = _copy_zip(system_ssp, tmp_path / "abs_fmu.ssp",
                    replace={"resources/SuspensionController.fmu": add_absolute})
    child = mr_cosim("run", "--system", ssp, "--duration", 0.01, "--out", tmp_path / "out",
                     tmpdir=own_tmp)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 2, err
    assert "Traceback" not in err and "Illegal path" not in err
    assert "controller: resources/SuspensionController.fmu: entry '/etc/evil' is refused: " \
           "an absolute name" in err, err
    assert _left(own_tmp) == []


# ----------------------------------------------------------------------------- --replace

def test_replace_with_a_file_that_is_not_an_fmu_is_a_named_error(system_ssp, tmp_path,
                                                                 own_tmp):
    """Before: a BadZipFile traceback from fmpy."""
    notzip = tmp_path / "notzip.fmu"
    notzip.write_text("this is not an FMU\n")
    child = mr_cosim("run", "--system", system_ssp, "--duration", 0.01, "--replace",
                     f"controller={notzip}", "--out", tmp_path / "out", tmpdir=own_tmp)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 2, err
    assert "Traceback" not in err and "BadZipFile" not in err, err
    assert f"replace controller: {notzip}: not a zip archive (an FMU is a zip archive with " \
           "modelDescription.xml at its root)" in err, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "refused" and "notzip.fmu" in summary["error"]
    assert _left(own_tmp) == []


def test_replace_with_a_zip_that_has_no_model_description_is_named(system_ssp, tmp_path):
    from cosim.car.experiment import run
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", b"hello")
    with pytest.raises(ValueError, match=r"replace controller: .*empty\.fmu is not a usable "
                                         r"FMU: its modelDescription\.xml cannot be read "
                                         r"\(KeyError"):
        run(system_ssp, duration=0.01, replace={"controller": empty})


# ----------------------------------------------------------------------------- NaN in .ssv

SCENARIOS = ("passive", "skyhook", "combined", "groundhook", "hybrid")


@pytest.mark.parametrize("value", ["NaN", "INF", "-INF"])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_a_value_that_is_not_finite_in_each_ssv_is_named(system_ssp, tmp_path, scenario,
                                                        value):
    """Before: in the bound combined.ssv "parameter set name 'combined' is used by both
    resources/combined.ssv and resources/combined.ssv"; in passive.ssv it passed."""
    from cosim.engine.ssp import open_system
    from cosim.errors import SystemDescriptionError
    found = {}

    def poison(data: bytes) -> bytes:
        text = data.decode()
        match = re.search(r'<ssv:Parameter name="([^"]+)">\s*<ssv:Real value="([^"]+)"', text)
        found["name"] = match.group(1)
        return (text[:match.start(2)] + value + text[match.end(2):]).encode()
    ssp = _copy_zip(system_ssp, tmp_path / "nan.ssp",
                    replace={f"resources/{scenario}.ssv": poison})
    with pytest.raises(SystemDescriptionError) as caught:
        with open_system(ssp, check=False):  # refused while reading, before any check
            pass
    text = str(caught.value)
    assert f"resources/{scenario}.ssv: parameter {found['name']} must be a finite number " \
           f"(Real) but was {value!r}" in text, text
    assert "is used by both" not in text
    assert text.count(found["name"]) == 1  # once, though combined.ssv is read twice


def test_a_parameter_set_named_twice_with_other_values_is_still_named(system_ssp, tmp_path):
    from cosim.engine.ssp import open_system
    from cosim.errors import SystemDescriptionError

    def rename(data: bytes) -> bytes:
        return data.replace(b'name="skyhook"', b'name="passive"', 1)
    ssp = _copy_zip(system_ssp, tmp_path / "twice.ssp",
                    replace={"resources/skyhook.ssv": rename})
    with pytest.raises(SystemDescriptionError, match=r"parameter set name 'passive' is used "
                                                     r"by both resources/passive.ssv and "
                                                     r"resources/skyhook.ssv"):
        with open_system(ssp, check=False):
            pass


# ----------------------------------------------------------------------------- strict JSON

def _strict(text: str):
    def refuse(constant):
        raise ValueError(f"not strict JSON: {constant}")
    return json.loads(text, parse_constant=refuse)


def test_a_road_value_of_1e300_gives_strict_json_with_the_reason(system_ssp, tmp_path,
                                                                 own_tmp):
    """Before: ``"body_acc_rms": Infinity`` in summary.json."""
    road = tmp_path / "road.csv"
    road.write_text("time,road_FL,road_FR,road_RL,road_RR\n0,0,0,0,0\n0.05,1e300,0,0,0\n"
                    "1,0,0,0,0\n")
    out = tmp_path / "out"
    child = mr_cosim("run", "--system", system_ssp, "--road-csv", road, "--duration", 0.1,
                     "--out", out, "--json", tmpdir=own_tmp)
    stdout, err = child.communicate(timeout=120)
    # a road 1e300 m high takes the car out of its physical range: the run diverged
    # (docs/faults.md), exit 1, its rows and strict summary kept
    assert child.returncode == 1, err
    assert "the run diverged" in err and "Traceback" not in err
    summary = _strict((out / "summary.json").read_text())
    assert summary["status"] == "diverged"
    assert summary["metrics"]["body_acc_rms"] is None
    assert summary["non_finite"]["metrics.body_acc_rms"] == "inf"
    assert _left(own_tmp) == []


def test_run_result_summary_is_strict(system_ssp):
    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    result = run(system_ssp, duration=0.01, road=generate_road(duration=0.02))
    result.metrics["body_acc_rms"] = float("nan")
    summary = result.summary()
    _strict(json.dumps(summary, allow_nan=False))
    assert summary["metrics"]["body_acc_rms"] is None
    assert summary["non_finite"] == {"metrics.body_acc_rms": "nan"}


# ----------------------------------------------------------------------------- memory

def test_a_step_of_1e_12_is_refused_with_the_figure_and_what_helps(system_ssp, tmp_path,
                                                                   own_tmp):
    """Before: "MemoryError: Unable to allocate 7.28 TiB". (A road CSV: the road that the
    CLI generates for such a step is another matter.)"""
    road = tmp_path / "flat.csv"
    road.write_text("time,road_FL,road_FR,road_RL,road_RR\n0,0,0,0,0\n1,0,0,0,0\n")
    out = tmp_path / "out"
    child = mr_cosim("run", "--system", system_ssp, "--road-csv", road, "--step", "1e-12",
                     "--duration", 0.1, "--out", out, tmpdir=own_tmp)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 2, err
    assert "MemoryError" not in err and "Traceback" not in err
    assert re.search(r"the run would write about [\d,]+ bytes \([\d.]+ TiB\) to .*"
                     r"timeseries\.csv \(100,000,000,001 rows of 35 columns", err), err
    assert re.search(r"has [\d,]+ bytes \([\d.]+ \w+\) free", err)
    assert "--output-interval" in err and "now 1e-12 s" in err and "--record" in err
    assert json.loads((out / "summary.json").read_text())["status"] == "refused"
    assert not (out / "timeseries.csv").exists()
    assert _left(own_tmp) == []


@pytest.mark.parametrize("duration, step", [(0.1, 1e-12), (1e9, 1e-3)])
def test_an_in_memory_run_that_would_not_fit_is_refused(system_ssp, duration, step,
                                                        isolated_tmp):
    from cosim.car.experiment import run
    with pytest.raises(ValueError) as caught:
        run(system_ssp, duration=duration, step=step)
    text = str(caught.value)
    rows = f"{round(duration / step) + 1:,} rows of 35 columns in memory"
    assert rows in text and "TiB" in text, text
    assert re.search(r"above the limit of [\d,]+ bytes", text)
    assert "MRSC_MAX_MEMORY_BYTES" in text and "output_interval" in text
    assert _left(isolated_tmp) == []


def test_the_memory_limit_is_settable(system_ssp, monkeypatch):
    from cosim.car.experiment import run
    monkeypatch.setenv("MRSC_MAX_MEMORY_BYTES", "1K")
    with pytest.raises(ValueError, match=r"101 rows of 35 columns in memory, 28,280 bytes "
                                         r"\(27.6 KiB\), above the limit of 1,024 bytes"):
        run(system_ssp, duration=0.1)
    assert run(system_ssp, duration=0.1, record=(), output_interval=0.1).n_steps == 100
    monkeypatch.setenv("MRSC_MAX_MEMORY_BYTES", "-3")
    with pytest.raises(ValueError, match=r"MRSC_MAX_MEMORY_BYTES must be a size in bytes > 0 "
                                         r".* but was '-3'"):
        run(system_ssp, duration=0.1)


# ----------------------------------------------------------------------------- choices by name

#: The controller's choices as FMI 2.0 Enumerations: item names and the codes of
#: control_laws.Strategy and observer.BodyAccelerationInput (the paper's strategies, Sec. IV
#: and V.B; the accelerometers of Sec. IV.C)
STRATEGY_ITEMS = "passive (0), skyhook (1), combined (2), groundhook (3), hybrid (4)"
BODY_ITEMS = "centre_of_gravity (0), corners (1)"
SHORT = dict(duration=0.05, step=0.001)


def _refusal(name, items, shown):
    return f"{name} must be one of {items} (Enumeration) but was {shown}"


def _same_run(a, b):
    import numpy as np
    da, db = a.data(), b.data()
    assert set(da) == set(db)
    for key in da:
        np.testing.assert_array_equal(np.asarray(da[key]), np.asarray(db[key]), err_msg=key)


def test_the_cli_sets_the_controllers_choices_by_name(system_ssp, tmp_path, own_tmp):
    out = tmp_path / "D"
    ok = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out", out, "--no-plot",
                  "--set", "controller.strategy=skyhook", "controller.body_input=corners",
                  tmpdir=own_tmp)
    _, err = ok.communicate(timeout=120)
    assert ok.returncode == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert summary["settings"]["parameters"] == {"controller.strategy": "skyhook",
                                                 "controller.body_input": "corners"}
    assert _left(own_tmp) == []


@pytest.mark.parametrize("name, text, items", [
    ("controller.strategy", "sky_hook", STRATEGY_ITEMS),
    ("controller.strategy", "true", STRATEGY_ITEMS),  # once ran skyhook
    ("controller.strategy", "2.5", STRATEGY_ITEMS),  # once ran as 2
    ("controller.strategy", "Combined", STRATEGY_ITEMS),  # FMI names are case-sensitive
    ("controller.strategy", "7", STRATEGY_ITEMS),
    ("controller.body_input", "cg", BODY_ITEMS)])
def test_the_cli_refuses_a_wrong_name_and_lists_the_items(system_ssp, tmp_path, own_tmp, name,
                                                          text, items):
    out = tmp_path / "D"
    refused = mr_cosim("run", "--system", system_ssp, "--duration", 0.05, "--out", out,
                       "--no-plot", "--set", f"{name}={text}", tmpdir=own_tmp)
    _, err = refused.communicate(timeout=120)
    assert refused.returncode == 2
    shown = repr(int(text)) if text == "7" else repr(text)
    assert f"mr-cosim run: error: {_refusal(name, items, shown)}" in err, err
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "refused" and name in summary["error"]
    assert _left(own_tmp) == []


def test_the_api_takes_an_items_name_or_its_value_for_the_same_run(system_ssp):
    from cosim.car.experiment import run
    # the skyhook scenario is the combined one with the skyhook strategy (cosim.car.system)
    by_scenario = run(system_ssp, scenario="skyhook", **SHORT)
    by_name = run(system_ssp, scenario="combined", parameters={"controller.strategy": "skyhook"},
                  **SHORT)
    by_value = run(system_ssp, scenario="combined", parameters={"controller.strategy": 1},
                   **SHORT)
    _same_run(by_scenario, by_name)
    _same_run(by_name, by_value)
    corners = run(system_ssp, parameters={"controller.body_input": "corners"}, **SHORT)
    _same_run(corners, run(system_ssp, parameters={"controller.body_input": 1}, **SHORT))


@pytest.mark.parametrize("name, value, items", [
    ("controller.strategy", "sky hook", STRATEGY_ITEMS),
    ("controller.strategy", True, STRATEGY_ITEMS),
    ("controller.strategy", 2.5, STRATEGY_ITEMS),
    ("controller.strategy", 5, STRATEGY_ITEMS),
    ("controller.body_input", "CORNERS", BODY_ITEMS)])
def test_the_api_refuses_a_wrong_name_with_a_parameter_error_listing_the_items(
        system_ssp, name, value, items):
    from cosim.car.experiment import run
    from cosim.errors import ParameterError
    with pytest.raises(ParameterError) as caught:
        run(system_ssp, parameters={name: value}, **SHORT)
    assert str(caught.value) == _refusal(name, items, repr(value))


def _ssv_strategy(system_ssp, tmp_path, scenario, item):
    def rewrite(data: bytes) -> bytes:
        text, n = re.subn(r'(<ssv:Parameter name="controller\.strategy">\s*'
                          r'<ssv:Enumeration value=")[^"]*(")', rf"\g<1>{item}\g<2>",
                          data.decode())
        assert n == 1
        return text.encode()
    return _copy_zip(system_ssp, tmp_path / f"{scenario}-{item}.ssp",
                     replace={f"resources/{scenario}.ssv": rewrite})


def test_an_ssv_gives_the_strategy_by_its_items_name(system_ssp, tmp_path):
    from cosim.car.experiment import run
    assert '<ssv:Enumeration value="hybrid"/>' in zipfile.ZipFile(system_ssp).read(
        "resources/hybrid.ssv").decode()  # as SSP 1.0 writes an enumeration
    edited = _ssv_strategy(system_ssp, tmp_path, "skyhook", "groundhook")
    _same_run(run(edited, scenario="skyhook", **SHORT),
              run(system_ssp, scenario="groundhook", **SHORT))


def test_an_ssv_with_a_wrong_name_is_refused_with_the_items(system_ssp, tmp_path, own_tmp):
    from cosim.car.experiment import run
    from cosim.errors import SystemDescriptionError
    edited = _ssv_strategy(system_ssp, tmp_path, "hybrid", "hybrd")
    with pytest.raises(SystemDescriptionError) as caught:
        run(edited, scenario="combined", **SHORT)  # every set is checked, not just the one run
    assert ("controller.strategy: in parameter set 'hybrid': "
            + _refusal("the value", STRATEGY_ITEMS, "'hybrd'")) in str(caught.value)
    refused = mr_cosim("run", "--system", edited, "--duration", 0.05, "--out", tmp_path / "D",
                       "--no-plot", tmpdir=own_tmp)
    _, err = refused.communicate(timeout=120)
    assert refused.returncode != 0 and "Traceback" not in err
    assert _refusal("the value", STRATEGY_ITEMS, "'hybrd'") in err, err
    assert _left(own_tmp) == []


def test_a_sweep_specification_takes_the_names(system_ssp, tmp_path):
    from cosim.studies.sweep import expand, load_config, run_one
    spec = tmp_path / "sweep.toml"
    spec.write_text('duration = 0.05\nstrategy = ["passive", "skyhook"]\n'
                    '[controller]\nbody_input = "corners"\n')
    runs = expand(load_config(spec)["dimensions"])
    assert [(r["controller.strategy"], r["controller.body_input"]) for r in runs] == [
        (0, "corners"), (1, "corners")]
    records = [run_one(r, system_ssp) for r in runs]
    assert [r["status"] for r in records] == ["ok", "ok"], records
    assert records[0]["metrics"] != records[1]["metrics"]


def test_a_sweep_specification_with_a_wrong_name_names_the_items(system_ssp, tmp_path):
    from cosim.studies.sweep import expand, load_config, run_one
    spec = tmp_path / "sweep.toml"
    spec.write_text('duration = 0.05\nstrategy = ["skyhok"]\n')
    with pytest.raises(ValueError, match=r"strategy 'skyhok': use one of passive, skyhook, "
                                         r"combined, groundhook, hybrid"):
        expand(load_config(spec)["dimensions"])
    spec.write_text('duration = 0.05\n"controller.body_input" = ["corner"]\n')
    (bad,) = expand(load_config(spec)["dimensions"])
    record = run_one(bad, system_ssp)  # a refused value is a failed run, recorded
    assert record["status"] == "failed"
    assert record["error"] == "ParameterError: " + _refusal("controller.body_input", BODY_ITEMS,
                                                            "'corner'")
