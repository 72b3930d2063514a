"""Paths of any characters: a TMPDIR and an output folder whose names hold a space, a
non-ASCII letter and the characters a URI escapes (``ü % # ;``), for both twins.

Before: the Python FMUs segfaulted inside fmi2Instantiate (pythonfmu 0.7 decodes nothing but
``%20`` in the resource URI, pythonfmu/fmi2.cpp), leaving no summary and ``mrsc_*`` folders.
"""
import json
import os
import subprocess
import sys

import pytest

NAME = "t ü%#;x"


@pytest.mark.fmu
@pytest.mark.subprocess
@pytest.mark.parametrize("system", ["FullVehicle.ssp", "FullVehicleNative.ssp"])
def test_a_run_works_in_folders_with_any_characters(native_fmus, tmp_path, system):
    tmp = tmp_path / f"tmp {NAME}"
    out = tmp_path / f"out {NAME}"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", "--system",
                           str(native_fmus / system), "--duration", "0.2", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "ok"
    assert (out / "timeseries.csv").stat().st_size > 0 and (out / "signals.png").is_file()
    assert list(tmp.iterdir()) == []  # every temporary folder removed


def test_the_resource_location_is_a_percent_encoded_file_uri(tmp_path):
    from urllib.parse import unquote, urlparse

    from cosim.engine.fmu import resource_location
    folder = tmp_path / NAME
    uri = resource_location(folder)
    assert uri.startswith("file:///") and "ü" not in uri and "#" not in uri
    assert unquote(urlparse(uri).path) == str(folder / "resources")  # RFC 8089 round trip
    # pythonfmu 0.7 strips "file://" and turns %20 into a space, nothing else
    python = resource_location(folder, python_fmu=True)
    assert python[len("file://"):].replace("%20", " ") == str(folder / "resources")


def test_a_folder_pythonfmu_cannot_read_is_refused_by_name(tmp_path):
    from cosim.errors import UsageError
    from cosim.engine.fmu import resource_location
    with pytest.raises(UsageError, match=r"holds '%20', which pythonfmu reads as a space"):
        resource_location(tmp_path / "a%20b", python_fmu=True)


@pytest.mark.fmu
@pytest.mark.subprocess
def test_validate_checks_our_fmus_in_folders_with_any_characters(native_fmus, tmp_path):
    # before: validate reported our own MRDamper.fmu as crashing with such a TMPDIR
    tmp = tmp_path / f"tmp {NAME}"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "validate", "--json",
                           str(native_fmus / "MRDamper.fmu"),
                           str(native_fmus / "native" / "MRDamper.fmu")],
                          capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr
    assert list(tmp.iterdir()) == []
