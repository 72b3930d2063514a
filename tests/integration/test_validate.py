"""``mr-cosim validate``: the compliance checker on our FMUs (native and pythonfmu), on a
plain third-party pythonfmu FMU, on a C FMU compiled here against the FMI 2.0 headers that
fmpy ships (Lag, with deliberately broken variants) and on broken model descriptions, SSPs
and command lines.

Expected values come from the FMI 2.0.4 standard (its sections are named beside them),
from the fixtures' own definitions (lag.c, lag_modelDescription.xml) or from facts
established about pythonfmu 0.7.0 by running it, never from the code under test."""
import argparse
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
import pytest

from cosim.cli.validate import add_parser
from cosim.validation import (BEHAVIOUR_CHECKS, DERIVED_CHECKS, FMU_CHECKS, SEVERITIES, SSP_CHECKS,
                            STATIC_CHECKS, Experiment, format_file, junit_xml, severity_table,
                            validate)

pytestmark = [pytest.mark.fmu, pytest.mark.subprocess]

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = Path(__file__).parent / "validate_fixtures"
SWAP_FIXTURES = Path(__file__).parent / "swap_fixtures"
LAG_XML = (FIXTURES / "lag_modelDescription.xml").read_text()
# lag_modelDescription.xml: DefaultExperiment startTime 0, stopTime 1, stepSize 0.01
LAG_STEPS = round((1 - 0) / 0.01)


def _env(tmpdir: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT)]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["TMPDIR"] = str(tmpdir)
    return env


def _cli(*args, tmpdir: Path, timeout=300):
    """``python -m cosim.validation ARGS`` (what ``mr-cosim validate`` runs)."""
    tmpdir.mkdir(parents=True, exist_ok=True)
    return subprocess.run([sys.executable, "-m", "cosim.validation", *map(str, args)],
                          capture_output=True, text=True, env=_env(tmpdir), cwd=ROOT,
                          timeout=timeout)


def _checks(entry) -> dict:
    return {c["name"]: c for c in entry["checks"]}


def _failed(entry, severity=None) -> dict:
    return {c["name"]: c for c in entry["checks"] if c["status"] == "fail"
            and (severity is None or c["severity"] == severity)}


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """An empty temporary folder that tempfile uses in this process: after a run it must be
    empty again."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d


# --------------------------------------------------------------------------- fixture FMUs


@pytest.fixture(scope="module")
def lag(tmp_path_factory):
    """``lag(name, *defines, xml=..., binary=True, extra={}, suffix=".fmu")`` -> the Lag FMU
    compiled with gcc (``defines``: the broken variants of lag.c; ``extra``: more archive
    entries, name -> bytes; ``binary=False``: no binary)."""
    if fmpy.platform != "linux64" or shutil.which("gcc") is None:
        pytest.skip("compiling the C fixture needs gcc on linux64")
    headers = Path(fmpy.__file__).parent / "c-code"
    assert (headers / "fmi2Functions.h").is_file()
    root = tmp_path_factory.mktemp("lag")
    compiled = {}

    def build(name, *defines, xml=LAG_XML, binary=True, extra=None, suffix=".fmu"):
        if binary and defines not in compiled:
            so = root / f"Lag_{len(compiled)}.so"
            subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-Wall", "-Werror",
                            f"-I{headers}", *[f"-D{d}" for d in defines],
                            str(FIXTURES / "lag.c"), "-o", str(so), "-lm"],
                           check=True, capture_output=True)
            compiled[defines] = so
        fmu = root / f"{name}{suffix}"
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            if binary:
                z.write(compiled[defines], "binaries/linux64/Lag.so")
            for entry, data in (extra or {}).items():
                z.writestr(entry, data)
        return fmu

    return build


@pytest.fixture(scope="module")
def python_fmus(tmp_path_factory):
    """pythonfmu fixtures: Raiser (do_step raises), Aborter (aborts the process) and the
    plain third-party ConstantCurrentController (swap_fixtures)."""
    out = tmp_path_factory.mktemp("pyfmus")
    for script in (FIXTURES / "Raiser.py", FIXTURES / "Aborter.py",
                   SWAP_FIXTURES / "ConstantCurrentController.py"):
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script),
                        "-d", str(out)], check=True, capture_output=True, timeout=120)
    return out





# --------------------------------------------------------------------------- severities


def test_every_check_has_a_severity_and_a_reference_to_the_standard():
    for kind, checks in SEVERITIES.items():
        for name, (severity, reference) in checks.items():
            assert severity in ("error", "warning", "info"), name
            assert reference.startswith(("FMI 2.0.4 §", "SSP 1.0", "not required by FMI 2.0.4",
                                         "this project's")), (name, reference)
    assert list(SEVERITIES["fmu"]) == list(FMU_CHECKS)
    assert list(SEVERITIES["ssp"]) == list(SSP_CHECKS)


@pytest.mark.parametrize("name, severity, section", [
    # §4.2.4: the state machine forbids the importer to call fmi2DoStep before
    # initialisation or after terminate; nothing requires the FMU to refuse it
    ("doStep before initialisation", "warning", "§4.2.4"),
    ("doStep after terminate", "warning", "§4.2.4"),
    # §4.2.2: "The latter must be > 0.0": a rule for the caller
    ("negative step size", "warning", "§4.2.2"),
    # §2.1.2: a wrong value reference "has to return with an error (fmi2Error)"
    ("unknown value reference", "error", "§2.1.2"),
    # §2.1.3: fmi2Fatal gives up all instances; fmi2Error would do
    ("fmi2Error, not fmi2Fatal", "warning", "§2.1.3"),
    # §2.2.2: units are optional: a fact, not a failure (--strict passes FMUs without)
    ("missing units", "info", "§2.2.2"),
    # §4.2.3: fmi2Terminated "Returns fmi2True, if the slave wants to terminate the
    # simulation": a run the FMU ends so is a fact, not a failure
    ("self-termination", "info", "§4.2.3"),
    # §2.2.8: the Knowns of Outputs and Derivatives are inputs, continuous states and the
    # independent variable; a parameter is none, but constant while the FMU steps
    ("dependencies on parameters", "info", "§2.2.8"),
    # §2.2.7 tables of allowed causality/variability/initial
    ("causality and variability", "error", "§2.2.7"),
    ("start values", "error", "§2.2.7"),
    ("value references", "error", "§2.2.7"),
    ("ranges", "error", "§2.2.3"),
    ("derivatives", "error", "§2.2.8"),
    ("model structure", "error", "§2.2.8"),
    ("variable names", "error", "§2.2.9"),
    # §2.2.3: "If the corresponding displayUnit is not defined ... then displayUnit is
    # ignored"
    ("display units", "warning", "§2.2.3"),
    ("units", "error", "§2.2.3"),
    # §2.3: "all functions specified for ... Co-Simulation are present"
    ("exported functions", "error", "§2.3"),
    ("capabilities", "info", "§4.3.1"),
    ("platforms", "info", "§2.3"),
])
def test_severity_follows_the_standard(name, severity, section):
    got, reference = SEVERITIES["fmu"][name]
    assert got == severity
    assert section in reference


def test_the_readme_severity_table_is_the_one_the_code_has():
    readme = (ROOT / "docs" / "validate.md").read_text()
    section = readme.split("<!-- validate-severities:begin -->")[1].split(
        "<!-- validate-severities:end -->")[0]
    assert section.strip() == severity_table().strip(), \
        "paste cosim.validation.severity_table() into the README"


# --------------------------------------------------------------------------- our FMUs


def test_the_native_fmus_pass_with_no_warning(native_fmus, tmp_path):
    native = native_fmus / "native"
    fmus = sorted(native.glob("*.fmu"))
    assert [f.stem for f in fmus] == ["MRDamper", "RoadPlayback", "SuspensionController",
                                      "VehiclePlant"]
    proc = _cli("--json", "--strict", *fmus, native_fmus / "FullVehicleNative.ssp",
                tmpdir=tmp_path / "tmp")
    report = json.loads(proc.stdout)
    assert proc.returncode == 0, [(f["path"], c["name"], c["message"]) for f in report["files"]
                                  for c in f["checks"] if c["status"] == "fail"
                                  and c["severity"] != "info"]
    assert report["errors"] == report["warnings"] == 0
    for f in report["files"]:
        if f["kind"] != "fmu":
            continue
        checks = _checks(f)
        assert list(checks) == list(FMU_CHECKS)
        assert {n for n, c in checks.items() if c["status"] == "skip"} == set(), f["path"]
        # the DefaultExperiment of the twin, read here from its modelDescription.xml
        with zipfile.ZipFile(native / Path(f["path"].split("!/")[-1]).name) as z:
            de = ET.fromstring(z.read("modelDescription.xml")).find("DefaultExperiment")
        n = round((float(de.get("stopTime")) - float(de.get("startTime")))
                  / float(de.get("stepSize")))
        assert checks["simulation"]["message"].startswith(
            f"{n} steps of {float(de.get('stepSize')):g} s from t=0 to 20 s (DefaultExperiment)")
        # the glue refuses a step with fmi2Discard, as the Python twins do, and an unknown
        # value reference with fmi2Error (cosim/build/fmi_glue/fmi2_glue.c)
        for probe in ("doStep before initialisation", "doStep after terminate",
                      "negative step size"):
            assert "returned fmi2Discard" in checks[probe]["message"], (f["path"], probe)
        assert "returned fmi2Error" in checks["unknown value reference"]["message"], f["path"]
    assert list((tmp_path / "tmp").iterdir()) == []


@pytest.fixture(scope="module")
def our_run(system_ssp, tmp_path_factory):
    tmpdir = tmp_path_factory.mktemp("validate_tmp")
    proc = _cli("--json", system_ssp, tmpdir=tmpdir)
    return proc, json.loads(proc.stdout), tmpdir


def test_our_pythonfmu_fmus_pass_with_only_the_warning_pythonfmu_causes(our_run, system_ssp):
    proc, report, tmpdir = our_run
    assert proc.returncode == 0, proc.stderr
    ssp, *fmus = report["files"]
    assert ssp["kind"] == "ssp" and ssp["path"] == str(system_ssp) and ssp["passed"]
    assert _failed(ssp, "error") == _failed(ssp, "warning") == {}
    assert sorted(f["path"] for f in fmus) == sorted(
        f"{system_ssp}!/resources/{n}.fmu"
        for n in ("VehiclePlant", "MRDamper", "SuspensionController"))
    assert "used by damper_FL, damper_FR, damper_RL, damper_RR" in \
        _checks(ssp)["FMU resources/MRDamper.fmu"]["message"]
    for f in fmus:
        assert list(_checks(f)) == list(FMU_CHECKS)
        assert _failed(f, "error") == {}, f["path"]
        # pythonfmu 0.7.0 answers an unknown value reference with fmi2Fatal
        assert set(_failed(f, "warning")) == {"fmi2Error, not fmi2Fatal"}, f["path"]
        unknown = _checks(f)["unknown value reference"]
        assert unknown["status"] == "pass" and "returned fmi2Fatal" in unknown["message"]
        assert "PyObject_CallMethod" in unknown["message"]  # pythonfmu's own words
        # our slaves refuse a step outside the stepping phase with fmi2Discard (README)
        assert "fmi2Discard" in _checks(f)["doStep before initialisation"]["message"]
        assert "fmi2Discard" in _checks(f)["negative step size"]["message"]
        assert _checks(f)["simulation"]["message"].startswith(
            "20000 steps of 0.001 s from t=0 to 20 s (DefaultExperiment)")
    assert list(tmpdir.iterdir()) == []  # every extracted FMU and the unpacked SSP removed


def test_an_ssp_is_reported_as_the_system_mr_cosim_run_reads(our_run, system_ssp):
    """Before: 12 components and 4 unconnected inputs, FlatRoad.ssd's (the libcosim variant
    inside FullVehicle.ssp) counted with SystemStructure.ssd's."""
    from cosim.engine.ssp import open_system
    _, report, _ = our_run
    checks = _checks(report["files"][0])
    with open_system(system_ssp, check=False) as system:  # what mr-cosim run reads
        n_components, n_connections = len(system.components), len(system.connections)
    assert checks["components"]["message"].startswith(
        f"SystemStructure.ssd: {n_components} components, 3 distinct FMUs")
    assert checks["connections"]["message"].startswith(f"{n_connections} connections")
    assert checks["unconnected inputs"]["message"] == "every FMU input is connected or bound"
    # the other SSD is named, and said to be checked against the schema only
    assert "the system mr-cosim run reads; the SSP also holds FlatRoad.ssd, checked " \
        "against the schema only" in checks["SSD schema"]["message"]
    with zipfile.ZipFile(system_ssp) as z:
        assert sorted(n for n in z.namelist() if n.endswith(".ssd")) == [
            "FlatRoad.ssd", "SystemStructure.ssd"]


def test_strict_fails_our_pythonfmu_fmus_on_that_warning_as_the_readme_shows(fmu_dir,
                                                                            tmp_path):
    junit = tmp_path / "validate.xml"
    proc = _cli("--strict", "--junit", junit, fmu_dir / "MRDamper.fmu", tmpdir=tmp_path / "tmp")
    assert proc.returncode == 1
    assert proc.stdout.rstrip().splitlines()[-1].startswith("validate: FAILED: 1 of 1 file")
    # every line of the README's JUnit excerpt is in the file ("…" stands for anything)
    readme = (ROOT / "docs" / "validate.md").read_text()
    excerpt = readme.split("--junit validate.xml fmus/MRDamper.fmu` (exit 1;")[1]
    excerpt = excerpt.split("```xml\n")[1].split("```")[0]
    text = junit.read_text().replace(str(fmu_dir / "MRDamper.fmu"), "fmus/MRDamper.fmu")
    for line in excerpt.splitlines():
        line = line.strip()
        if line.startswith("</"):
            continue
        pattern = "[^<]*".join(re.escape(part) for part in line.split("…"))
        assert re.search(pattern, text), line


def test_a_plain_third_party_pythonfmu_fmu_passes_with_warnings(python_fmus, tmp_path):
    fmu = python_fmus / "ConstantCurrentController.fmu"
    junit = tmp_path / "junit.xml"
    proc = _cli("--json", "--junit", junit, fmu, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 0, proc.stdout[-3000:]
    entry = json.loads(proc.stdout)["files"][0]
    assert _failed(entry, "error") == {}
    # what pythonfmu 0.7.0 does: fmi2OK to doStep before initialisation, after
    # terminate and with a negative step, fmi2Fatal for an unknown value reference; its
    # XML has no InitialUnknowns; and no units, which FMI 2.0 allows (info)
    assert set(_failed(entry, "warning")) == {
        "doStep before initialisation", "doStep after terminate", "negative step size",
        "fmi2Error, not fmi2Fatal", "initial unknowns complete"}
    assert set(_failed(entry, "info")) == {"missing units"}
    for probe in ("doStep before initialisation", "doStep after terminate",
                  "negative step size"):
        assert "returned fmi2OK" in _checks(entry)[probe]["message"]
    assert re.search(r'"I_cmd_FL" \(line \d+\) \(output, initial=calculated\) is an initial '
                     r"unknown, but there is no InitialUnknowns element",
                     _checks(entry)["initial unknowns complete"]["message"])
    suite = ET.parse(junit).getroot().find("testsuite")
    assert int(suite.get("failures")) == 0 and int(suite.get("tests")) == len(FMU_CHECKS)
    # --strict: the five warnings are failures, the missing units are not
    proc = _cli("--strict", "--junit", junit, "--steps", "3", fmu, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 1
    failures = [c.get("name") for c in ET.parse(junit).getroot().iter("testcase")
                if c.find("failure") is not None]
    assert len(failures) == 5 and "negative step size" in failures
    assert "missing units" not in failures


# --------------------------------------------------------------------- an FMU from elsewhere


def test_c_fmu_from_elsewhere_passes_every_check(lag, tmp_path):
    fmu = lag("Lag")
    proc = _cli("--strict", fmu, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == f"{fmu} (FMU)"
    for name in FMU_CHECKS:
        row = next(line for line in lines if line.startswith(f"  {name} "))
        result = row[2 + len(name):].split()[0]
        assert result == ("info" if SEVERITIES["fmu"][name][0] == "info" else "pass"), row
    assert "serialized to 44 bytes" in proc.stdout
    assert f"{LAG_STEPS} steps of 0.01 s from t=0 to 1 s (DefaultExperiment)" in proc.stdout
    assert lines[-1] == "validate: passed: 1 file, 0 errors, 0 warnings (--strict: warnings fail)"
    assert list((tmp_path / "tmp").iterdir()) == []


def test_the_default_experiment_is_simulated_so_a_late_crash_is_caught(lag, private_tmp):
    fmu = lag("LagCrashLate", "LAG_CRASH_LATE")  # lag.c: a null write from t = 0.1 s on
    report = validate([fmu])
    assert not report["passed"]
    sim = _checks(report["files"][0])["simulation"]
    assert sim["status"] == "fail" and sim["severity"] == "error"
    # step 10 of 0.01 s starts at t = 0.1 s
    assert sim["message"] == ("crashed the process (signal 11 SIGSEGV) during simulation "
                              "(fmi2DoStep(t=0.1, h=0.01) on validate_a)")
    # the 10 steps that `validate` used to run do not reach it
    short = validate([fmu], experiment=Experiment(steps=10))
    assert _checks(short["files"][0])["simulation"]["status"] == "pass"
    assert list(private_tmp.iterdir()) == []


def test_a_segfault_in_doStep_is_a_failed_check_not_a_dead_checker(lag, private_tmp):
    report = validate([lag("LagCrash", "LAG_CRASH_IN_DOSTEP")])
    checks = _checks(report["files"][0])
    for name in ("schema", "instantiate", "setupExperiment", "initialisation", "outputs"):
        assert checks[name]["status"] == "pass", checks[name]
    msg = checks["simulation"]["message"]
    assert msg.startswith("crashed the process (signal 11 SIGSEGV) during simulation"), msg
    assert "fmi2DoStep(t=0, h=0.01) on validate_a" in msg
    for name in ("output values", "terminate", "reset", "free"):
        assert checks[name]["status"] == "skip"
        assert "the process died during simulation" in checks[name]["message"]
    # the other groups ran in new child processes, and crashed on their own
    assert "SIGSEGV) during two instances" in checks["two instances"]["message"]
    assert "SIGSEGV) during negative step size" in checks["negative step size"]["message"]
    # fmi2GetReal never steps: the probe of an unknown value reference still works
    assert checks["unknown value reference"]["status"] == "pass"
    assert list(private_tmp.iterdir()) == []


def test_fmi2Error_in_doStep_fails_and_the_instance_is_only_freed(lag, private_tmp):
    report = validate([lag("LagError", "LAG_ERROR_IN_DOSTEP")])
    checks = _checks(report["files"][0])
    assert checks["simulation"]["status"] == "fail"
    assert checks["simulation"]["message"] == (
        "fmi2DoStep(t=0, h=0.01) returned fmi2Error; FMU log: fmi2DoStep: deliberate error of "
        "the LAG_ERROR_IN_DOSTEP variant")
    assert checks["reset"]["status"] == "skip"
    assert "fmi2Terminate may not be called" in checks["terminate"]["message"]
    assert checks["free"]["status"] == "pass"
    assert "could not get to the state" in checks["doStep after terminate"]["message"]
    assert list(private_tmp.iterdir()) == []


def test_a_hanging_doStep_times_out(lag, private_tmp):
    report = validate([lag("LagHang", "LAG_HANG_IN_DOSTEP")], timeout=2.0)
    checks = _checks(report["files"][0])
    assert checks["simulation"]["status"] == "fail"
    assert checks["simulation"]["message"].startswith(
        "did not finish within 2 s during simulation")
    assert "the process was killed" in checks["simulation"]["message"]
    assert checks["determinism"]["status"] == "skip"  # no timeout per remaining group
    assert not report["passed"]
    assert list(private_tmp.iterdir()) == []


def test_the_timeout_applies_to_the_whole_file_too(lag, private_tmp):
    # 10**8 steps take far longer than the file's second, each far less than a check's 60 s
    report = validate([lag("Lag")], experiment=Experiment(steps=10 ** 8), file_timeout=1.0)
    sim = _checks(report["files"][0])["simulation"]
    assert sim["status"] == "fail"
    assert sim["message"].startswith("the file's time limit of 1 s ran out during simulation")
    assert list(private_tmp.iterdir()) == []


def test_instances_that_share_state_fail_the_two_instance_check(lag, private_tmp):
    checks = _checks(validate([lag("LagShared", "LAG_SHARED_STATE")])["files"][0])
    assert checks["two instances"]["status"] == "fail"
    assert checks["two instances"]["message"].startswith(
        "stepping validate_a changed the outputs of validate_b: y:")
    assert checks["determinism"]["status"] == "pass"  # one at a time it is deterministic


def test_a_nondeterministic_fmu_gets_a_warning(lag, private_tmp):
    entry = validate([lag("LagRandom", "LAG_NONDETERMINISTIC")])["files"][0]
    assert _failed(entry, "warning").keys() == {"determinism"}
    assert _failed(entry, "error").keys() == {"two instances"}


def test_nan_outputs_are_a_warning_and_fail_under_strict(lag, private_tmp):
    fmu = lag("LagNaN", "LAG_NAN_LATE")  # lag.c: y is NaN from t = 0.5 s on
    entry = validate([fmu])["files"][0]
    assert entry["passed"] and set(_failed(entry)) == {"output values"}
    assert _checks(entry)["output values"]["message"].endswith("y is nan at t=0.5")
    assert not validate([fmu], strict=True)["passed"]


def test_state_checks_are_skipped_when_the_fmu_does_not_claim_them(lag, private_tmp):
    xml = LAG_XML.replace('canGetAndSetFMUstate="true" canSerializeFMUstate="true"',
                          'canGetAndSetFMUstate="false" canSerializeFMUstate="false"')
    entry = validate([lag("LagNoState", xml=xml)], experiment=Experiment(steps=2))["files"][0]
    checks = _checks(entry)
    assert checks["FMU state"]["status"] == "skip"
    assert checks["FMU state"]["message"] == "the FMU does not claim canGetAndSetFMUstate"
    assert checks["serialized FMU state"]["status"] == "skip"
    assert entry["passed"]  # a skip is not a failure


def test_an_fmu_that_can_be_instantiated_once_per_process_gets_a_process_per_group(
        lag, private_tmp):
    xml = LAG_XML.replace('canSerializeFMUstate="true"', 'canSerializeFMUstate="true" '
                          'canBeInstantiatedOnlyOncePerProcess="true"')
    entry = validate([lag("LagOnce", xml=xml)])["files"][0]
    checks = _checks(entry)
    assert checks["two instances"]["status"] == checks["determinism"]["status"] == "skip"
    for name in ("simulation", "reset", "FMU state", "unknown value reference",
                 "doStep after terminate"):
        assert checks[name]["status"] == "pass", checks[name]
    assert entry["passed"]


# ----------------------------------------------------------------- behaviour and the standard


def test_an_unknown_value_reference_answered_fmi2OK_is_an_error(lag, private_tmp):
    entry = validate([lag("LagOkVr", "LAG_OK_UNKNOWN_VR")])["files"][0]
    assert set(_failed(entry)) == {"unknown value reference"}
    assert _checks(entry)["unknown value reference"]["message"] == (
        "fmi2GetReal(vr=3) of a value reference no variable has returned fmi2OK, not an "
        "error status")  # Lag's value references: 0, 1, 2 (lag.c)
    assert not entry["passed"]


def test_fmi2Fatal_to_an_unknown_value_reference_is_a_warning(lag, private_tmp):
    entry = validate([lag("LagFatalVr", "LAG_FATAL_UNKNOWN_VR")])["files"][0]
    assert entry["passed"]
    assert set(_failed(entry)) == {"fmi2Error, not fmi2Fatal"}
    assert _checks(entry)["unknown value reference"]["status"] == "pass"


def test_an_fmu_that_accepts_calls_out_of_sequence_passes_with_warnings(lag, tmp_path):
    fmu = lag("LagAnyState", "LAG_ANY_STATE")
    proc = _cli("--json", fmu, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 0
    entry = json.loads(proc.stdout)["files"][0]
    assert set(_failed(entry, "warning")) == {"doStep before initialisation",
                                              "doStep after terminate", "negative step size"}
    assert _cli("--strict", fmu, tmpdir=tmp_path / "tmp").returncode == 1


def test_a_missing_function_fails_and_stops_the_run(lag, private_tmp):
    entry = validate([lag("LagNoCancel", "LAG_NO_CANCEL_STEP")])["files"][0]
    check = _checks(entry)["exported functions"]
    assert check["status"] == "fail" and check["message"].endswith(": fmi2CancelStep")
    assert set(_failed(entry)) == {"exported functions"}
    assert _checks(entry)["two instances"]["message"] == \
        "not run: 'exported functions' failed"


def test_a_types_platform_other_than_default_fails(lag, private_tmp):
    check = _checks(validate([lag("LagPlatform", "LAG_OTHER_PLATFORM")])["files"][0])[
        "version and platform"]
    assert check["status"] == "fail" and "'lagPlatform', not 'default'" in check["message"]


@pytest.mark.parametrize("variant, xml_change, fragment", [
    # lag.c keeps the pointer fmi2Instantiate got; the checker overwrote its buffer
    ("LAG_KEEP_NAME_POINTER", None, "instead of a copy of the string"),
    ("LAG_NULL_ENVIRONMENT", None, "came with componentEnvironment None"),
    # lag.c logs categories logStatusError and logAll: without LogCategories, NULL is due
    (None, ("  <LogCategories>", "  <!--LogCategories>"), "defines no LogCategories"),
])
def test_the_logger_callback_is_used_as_the_standard_says(lag, private_tmp, variant,
                                                          xml_change, fragment):
    xml = LAG_XML
    if xml_change:
        xml = xml.replace(*xml_change).replace("</LogCategories>", "</LogCategories-->")
    fmu = lag(f"LagLog{variant}", *([variant] if variant else []), xml=xml)
    entry = validate([fmu])["files"][0]
    assert set(_failed(entry)) == {"logger"}
    assert fragment in _checks(entry)["logger"]["message"]
    assert not entry["passed"]


# --------------------------------------------------------------------- broken pythonfmu FMUs


def test_a_pythonfmu_fmu_that_raises_fails_without_crashing(python_fmus, private_tmp):
    entry = validate([python_fmus / "Raiser.fmu"])["files"][0]
    checks = _checks(entry)
    msg = checks["simulation"]["message"]
    assert checks["simulation"]["status"] == "fail"
    assert "returned fmi2Fatal" in msg and "deliberate failure in do_step" in msg
    # after fmi2Fatal nothing of the FMU is called again in that process
    for name in ("output values", "reset", "terminate", "free"):
        assert "returned fmi2Fatal" in checks[name]["message"]
        assert checks[name]["status"] == "skip"
    assert not any("crashed" in c["message"] for c in checks.values())
    assert checks["two instances"]["status"] == "fail"
    assert not entry["passed"]


def test_an_fmu_that_aborts_the_process(python_fmus, private_tmp):
    entry = validate([python_fmus / "Aborter.fmu"])["files"][0]
    checks = _checks(entry)
    assert checks["instantiate"]["status"] == "pass"
    assert checks["initialisation"]["message"].startswith(
        "crashed the process (signal 6 SIGABRT) during initialisation "
        "(fmi2ExitInitializationMode on validate_a)")
    assert checks["simulation"]["status"] == "skip"
    assert not entry["passed"]
    assert list(private_tmp.iterdir()) == []


# --------------------------------------------------------------------- broken model descriptions

_ENUM = '''  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration>
      <Item name="slow" value="1"/><Item name="fast" value="2"/>
    </Enumeration></SimpleType>
  </TypeDefinitions>
  <LogCategories>'''
_MODE = '''    <!-- index 5 -->
    <ScalarVariable name="mode" valueReference="1" causality="parameter" variability="fixed">
      <Enumeration declaredType="Mode" start="{start}"/>
    </ScalarVariable>
  </ModelVariables>'''


def _xml(*pairs):
    xml = LAG_XML
    for old, new in pairs:
        assert old in xml, old
        xml = xml.replace(old, new)
    return xml


TAU = 'name="tau" valueReference="1" causality="parameter" variability="fixed"'
TAU_REAL = '<Real start="0.1" unit="s"/>'

# (id, the change to lag_modelDescription.xml, the check that must fail, a fragment of its
# message); every defect is one the FMU Compliance Checker's XML parser (FMI Library,
# src/XML/src/FMI2) or the standard names
XML_DEFECTS = [
    ("parameter-continuous", [(TAU, TAU.replace("fixed", "continuous"))],
     "causality and variability", 'causality="parameter" with variability="continuous"'),
    ("input-with-initial", [('causality="input" variability="continuous"',
                             'causality="input" variability="continuous" initial="exact"')],
     "causality and variability", 'initial="exact" is not allowed'),
    ("integer-continuous", [('causality="output" variability="discrete"',
                             'causality="output" variability="continuous"')],
     "causality and variability", "only Real variables can be continuous"),
    ("two-independents", [('<Real start="1" unit="V"/>', '<Real unit="V"/>'),
                          ('causality="input" variability="continuous"',
                           'causality="independent" variability="continuous"'),
                          (TAU, 'name="tau" valueReference="1" causality="independent" '
                                'variability="continuous"'), (TAU_REAL, '<Real unit="s"/>')],
     "causality and variability", "more than one independent variable"),
    ("input-without-start", [('<Real start="1" unit="V"/>', '<Real unit="V"/>')],
     "start values", '"u" (line {line}): no start value, but causality="input" requires one'),
    ("calculated-with-start", [('<Real unit="V" displayUnit="mV"/>',
                                '<Real start="0" unit="V" displayUnit="mV"/>')],
     "start values", 'initial="calculated" does not allow one'),
    ("alias-with-two-starts", [(TAU, TAU.replace('valueReference="1"', 'valueReference="0"'))],
     "value references", 'Real value reference 0 is shared by "u" (input, line {line}), "tau"'),
    ("derivative-nowhere", [('<Real unit="V" displayUnit="mV"/>',
                             '<Real unit="V" displayUnit="mV" derivative="9"/>')],
     "derivatives", 'derivative="9" points nowhere (it must be between 1 and 4'),
    ("derivative-of-integer", [('<Real unit="V" displayUnit="mV"/>',
                                '<Real unit="V" displayUnit="mV" derivative="4"/>')],
     "derivatives", "a variable of type Integer"),
    ("output-index-nowhere", [('<Unknown index="4" dependencies="" />\n    </Outputs>',
                               '<Unknown index="7" dependencies="" />\n    </Outputs>')],
     "model structure", 'Unknown index="7" points nowhere'),
    ("dependency-nowhere", [('<Unknown index="3" dependencies="1 2" />',
                             '<Unknown index="3" dependencies="1 9" />')],
     "model structure", 'dependency "9" points nowhere'),
    ("dependency-not-a-known", [('<Unknown index="3" dependencies="1 2" />',
                                 '<Unknown index="3" dependencies="1 4" />')],
     "model structure", "dependency 4 (n, output) is not a Known"),
    ("parameter-among-outputs", [('<Unknown index="4" dependencies="" />\n    </Outputs>',
                                  '<Unknown index="4" dependencies="" />\n'
                                  '      <Unknown index="2" dependencies="" />\n    </Outputs>')],
     "model structure", 'which has causality "parameter"'),
    ("initial-unknown-twice", [('<Unknown index="4" dependencies="" />\n    </InitialUnknowns>',
                                '<Unknown index="4" dependencies="" />\n'
                                '      <Unknown index="4" dependencies="" />\n'
                                '    </InitialUnknowns>')],
     "initial unknowns", "more than once"),
    ("unit-not-defined", [(TAU_REAL, '<Real start="0.1" unit="ms"/>')],
     "units", 'unit "ms" is not defined under UnitDefinitions'),
    ("display-unit-without-unit", [(TAU_REAL, '<Real start="0.1" displayUnit="ms"/>')],
     "units", 'displayUnit "ms" without a unit'),
    ("min-above-max", [(TAU_REAL, '<Real start="0.1" unit="s" min="1" max="0.5"/>')],
     "ranges", "min=1 > max=0.5"),
    ("start-above-max", [(TAU_REAL, '<Real start="0.1" unit="s" max="0.05"/>')],
     "ranges", "start=0.1 > max=0.05"),
    ("enumeration-start-no-item", [("  <LogCategories>", _ENUM),
                                   ("  </ModelVariables>", _MODE.format(start=3))],
     "ranges", 'start=3 is no item of Enumeration "Mode" (items: slow=1, fast=2)'),
    # FMI 2.0.4 2.2.3: "The values of the items must be unique"
    ("enumeration-item-values-not-unique", [("  <LogCategories>", _ENUM.replace(
        '"fast" value="2"', '"fast" value="1"')), ("  </ModelVariables>", _MODE.format(start=1))],
     "types", 'Enumeration "Mode": items "slow" and "fast" (line {line}) have the same value 1'),
    ("enumeration-without-declared-type", [("  <LogCategories>", _ENUM),
                                           ("  </ModelVariables>", _MODE.format(start=1)
                                            .replace('declaredType="Mode" ', ""))],
     "types", '"mode" (line {line}): an Enumeration variable needs a declaredType'),
    ("declared-type-undefined", [("  <LogCategories>", _ENUM),
                                 ("  </ModelVariables>", _MODE.format(start=1)
                                  .replace('"Mode"', '"Speed"'))],
     "types", 'declaredType "Speed" is not defined'),
    ("structured-name", [('variableNamingConvention="flat"',
                          'variableNamingConvention="structured"'),
                         ('name="tau"', 'name="tau constant"')],
     "variable names", '"tau constant" (line {line}): not a name of variableNamingConvention='
                       '"structured"'),
    ("duplicate-name", [('name="tau"', 'name="u"')],
     "variable names", "the name is also used by the variable in line {line}"),
    ("model-identifier", [('modelIdentifier="Lag"', 'modelIdentifier="Lag-2"')],
     "model identifier", "'Lag-2' is not a valid C identifier"),
]


@pytest.mark.parametrize("defect, changes, check, fragment", XML_DEFECTS,
                         ids=[d[0] for d in XML_DEFECTS])
def test_each_model_description_defect_fails_with_the_check_named(lag, private_tmp, defect,
                                                                  changes, check, fragment):
    # no binary: the model description checks alone must fail the file
    entry = validate([lag(f"Bad_{defect}", xml=_xml(*changes), binary=False)])["files"][0]
    failed = _failed(entry, "error")
    assert check in failed, _failed(entry)
    # the line numbers are libxml2's (the line where a start tag ends)
    pattern = re.escape(fragment).replace(re.escape("{line}"), r"\d+")
    assert re.search(pattern, failed[check]["message"]), failed[check]["message"]
    assert not entry["passed"]
    # nothing else of the model description fails (the missing binary is the
    # implementation check's business)
    assert set(failed) <= {check, "implementation", "schema"}, set(failed)


def test_the_lag_model_description_itself_has_no_defect(lag, private_tmp):
    entry = validate([lag("LagXmlOnly", binary=False)])["files"][0]
    # neither binaries nor sources
    assert set(_failed(entry)) == {"implementation", "binary for this platform"}


def test_a_display_unit_that_is_not_defined_is_a_warning(lag, private_tmp):
    # §2.2.3: "If the corresponding displayUnit is not defined under <UnitDefinitions>
    # <Unit><DisplayUnit>, then displayUnit is ignored": a warning, not an error
    xml = _xml(('displayUnit="mV"', 'displayUnit="kV"'))
    entry = validate([lag("LagKV", xml=xml)], experiment=Experiment(steps=2))["files"][0]
    assert set(_failed(entry)) == {"display units"}
    assert 'displayUnit "kV" is not a DisplayUnit of "V"' in \
        _checks(entry)["display units"]["message"]
    assert entry["passed"]


def test_xml_that_is_not_well_formed(lag, private_tmp):
    fmu = lag("BadXml", xml=LAG_XML.replace("</ModelVariables>", "</ModelVariable>"))
    entry = validate([fmu])["files"][0]
    checks = _checks(entry)
    assert not entry["passed"]
    assert checks["schema"]["status"] == "fail"
    assert "mismatch" in checks["schema"]["message"].lower()
    for name in STATIC_CHECKS[2:] + BEHAVIOUR_CHECKS + DERIVED_CHECKS:
        assert checks[name]["status"] == "skip"
        assert "the model description cannot be read" in checks[name]["message"]


def test_xml_that_fails_the_schema(lag, private_tmp):
    fmu = lag("BadSchema", xml=LAG_XML.replace('<DefaultExperiment', '<DefaultExperimen'
                                               't bogus="1"'), binary=False)
    check = _checks(validate([fmu])["files"][0])["schema"]
    assert check["status"] == "fail" and "bogus" in check["message"]


def test_an_fmu_without_any_implementation(lag, private_tmp):
    checks = _checks(validate([lag("NoBinary", binary=False)])["files"][0])
    assert checks["implementation"]["status"] == "fail"
    assert checks["binary for this platform"]["status"] == "fail"
    assert checks["binary for this platform"]["severity"] == "warning"
    assert checks["binary for this platform"]["message"] == (
        "no binaries/linux64/Lag.so in the FMU; it has binaries for no platform: the FMU is "
        "not run")
    assert all(checks[n]["status"] == "skip" for n in BEHAVIOUR_CHECKS)


def test_an_fmu_for_another_platform_only_is_a_warning(lag, private_tmp):
    fmu = lag("WinOnly", binary=False, extra={"binaries/win64/Lag.dll": b"MZ"})
    entry = validate([fmu])["files"][0]
    assert set(_failed(entry, "warning")) == {"binary for this platform"}
    assert _failed(entry, "error") == {} and entry["passed"]
    assert _checks(entry)["platforms"]["message"] == "win64"


def test_archive_defects(lag, private_tmp):
    fmu = lag("Lag", suffix=".zip", extra={"resources\\data.txt": b"x"})
    check = _checks(validate([fmu])["files"][0])["archive"]
    assert check["status"] == "fail"
    assert "does not end in \".fmu\"" in check["message"]
    assert "resources\\data.txt: a backslash in the path" in check["message"]


def test_a_file_that_is_not_a_zip(tmp_path, private_tmp):
    fmu = tmp_path / "junk.fmu"
    fmu.write_text("not a zip")
    checks = _checks(validate([fmu])["files"][0])
    assert checks["archive"]["status"] == "fail"
    assert "not a zip archive" in checks["archive"]["message"]


# cosim/engine/archive.py's rules (its module docstring): an entry that unpacks to more than 1 MiB
# at a compression ratio above 200 (MRSC_MAX_COMPRESSION_RATIO) is refused, so is a name
# with a '..' component, and a copy cut short is named as truncated; nothing is unpacked.
_ARCHIVE_REFERENCE = {"fmu": "FMI 2.0.4 §2.3", "ssp": "SSP 1.0"}


def _refused(entry, kind):
    """The archive check of ``entry``: failed, an error with the standard's reference, and
    every other check skipped (nothing of the archive was unpacked or read)."""
    checks = _checks(entry)
    archive = checks["archive"]
    assert archive["status"] == "fail" and archive["severity"] == "error"
    assert archive["reference"].startswith(_ARCHIVE_REFERENCE[kind])
    assert not entry["passed"] and entry["errors"] == 1
    assert {c["status"] for n, c in checks.items() if n != "archive"} == {"skip"}
    return archive["message"]


def test_a_zip_bomb_fmu_is_an_archive_error_and_is_not_unpacked(lag, private_tmp):
    zeros = 8 * 1024 ** 2  # deflate packs zeros about 1000 to 1: far above 200
    fmu = lag("Bomb", extra={"resources/zeros.bin": bytes(zeros)})
    with zipfile.ZipFile(fmu) as z:
        info = z.getinfo("resources/zeros.bin")
    assert info.file_size / info.compress_size > 200  # the fixture is what it should be
    message = _refused(validate([fmu])["files"][0], "fmu")
    assert "'resources/zeros.bin'" in message and "compression ratio" in message
    assert "above the limit of 200" in message and "MRSC_MAX_COMPRESSION_RATIO" in message
    assert list(private_tmp.iterdir()) == []


def test_an_fmu_entry_that_would_leave_its_folder_is_refused(lag, private_tmp, tmp_path):
    fmu = lag("Escape", extra={"resources/../../escaped.txt": b"out"})
    with zipfile.ZipFile(fmu) as z:
        assert "resources/../../escaped.txt" in z.namelist()  # zipfile kept the name
    message = _refused(validate([fmu])["files"][0], "fmu")
    assert "'resources/../../escaped.txt'" in message and "'..'" in message
    assert not (fmu.parent.parent / "escaped.txt").exists()
    assert list(private_tmp.iterdir()) == []


def test_a_truncated_fmu_is_named_as_truncated(lag, private_tmp, tmp_path):
    whole = lag("Lag").read_bytes()
    fmu = tmp_path / "Cut.fmu"
    fmu.write_bytes(whole[:len(whole) // 2])  # a copy cut short: no zip directory at its end
    message = _refused(validate([fmu])["files"][0], "fmu")
    assert "truncated" in message
    assert list(private_tmp.iterdir()) == []


def test_a_zip_bomb_ssp_is_an_archive_error_and_is_not_unpacked(system_ssp, tmp_path,
                                                                private_tmp):
    bomb = tmp_path / "Bomb.ssp"
    with zipfile.ZipFile(system_ssp) as src, zipfile.ZipFile(bomb, "w",
                                                             zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", src.read("SystemStructure.ssd"))
        z.writestr("resources/zeros.bin", bytes(8 * 1024 ** 2))
    files = validate([bomb])["files"]
    assert [f["kind"] for f in files] == ["ssp"]  # no FMU of it was looked at
    message = _refused(files[0], "ssp")
    assert "'resources/zeros.bin'" in message and "above the limit of 200" in message
    assert list(private_tmp.iterdir()) == []


def test_an_ssp_entry_that_would_leave_its_folder_is_refused(system_ssp, tmp_path,
                                                             private_tmp):
    escape = tmp_path / "Escape.ssp"
    with zipfile.ZipFile(system_ssp) as src, zipfile.ZipFile(escape, "w") as z:
        for info in src.infolist():
            z.writestr(info, src.read(info))
        z.writestr("../escaped.txt", b"out")
    message = _refused(validate([escape])["files"][0], "ssp")
    assert "'../escaped.txt'" in message and "'..'" in message
    assert not (tmp_path.parent / "escaped.txt").exists()
    assert list(private_tmp.iterdir()) == []


# --------------------------------------------------------------------------- the experiment


def _simulation(entry) -> str:
    return _checks(entry)["simulation"]["message"]


@pytest.mark.parametrize("experiment, xml_change, expected", [
    # lag_modelDescription.xml: 0 to 1 s, stepSize 0.01
    (Experiment(), None, f"{LAG_STEPS} steps of 0.01 s from t=0 to 1 s (DefaultExperiment)"),
    (Experiment(stop_time=0.5), None, "50 steps of 0.01 s from t=0 to 0.5 s"),
    (Experiment(step_size=0.1), None, "10 steps of 0.1 s from t=0 to 1 s"),
    (Experiment(steps=3), None, "3 steps of 0.01 s from t=0 to 0.03 s"),
    # no DefaultExperiment: 1 s at 1 ms
    (Experiment(), ('<DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>', ""),
     "1000 steps of 0.001 s from t=0 to 1 s"),
    # 0.25 s at 0.1 s: the checker's loop steps at 0, 0.1, 0.2, the last one 0.05 s long
    # because Lag canHandleVariableCommunicationStepSize
    (Experiment(stop_time=0.25, step_size=0.1), None,
     "3 steps of 0.1 s from t=0 to 0.25 s (--step-size, --stop-time), the last 0.05 s long"),
])
def test_the_experiment_follows_the_default_experiment_and_the_options(
        lag, private_tmp, experiment, xml_change, expected):
    xml = _xml(xml_change) if xml_change else LAG_XML
    entry = validate([lag(f"LagExp{len(expected)}", xml=xml)], experiment=experiment)["files"][0]
    assert _simulation(entry).startswith(expected), _simulation(entry)
    assert entry["passed"]


def _lag_by_hand(u_at, n, h=0.01, tau=0.1):
    """y of lag.c after each step: the exact solution for u held over the step."""
    y, out = 0.0, []
    for k in range(n):
        u = u_at(k * h)
        y = u + (y - u) * math.exp(-h / tau)
        out.append(y)
    return out


def _interp(times, values, t):
    if t <= times[0]:
        return values[0]
    if t >= times[-1]:
        return values[-1]
    i = next(i for i, ti in enumerate(times) if ti >= t)
    lam = (t - times[i - 1]) / (times[i] - times[i - 1])
    return values[i - 1] * (1 - lam) + values[i] * lam


def _hold(times, values, t):
    return next(v for ti, v in zip(reversed(times), reversed(values)) if ti <= t) \
        if t >= times[0] else values[0]


@pytest.mark.parametrize("variability, rule", [("continuous", _interp), ("discrete", _hold)])
def test_inputs_from_a_csv_are_interpolated_as_the_checker_does(lag, tmp_path, variability,
                                                                rule):
    # FMU Compliance Checker 2.0.4, fmi2_input_reader.c: continuous Reals linear between
    # the rows, discrete ones the last row at or before t, the end rows held outside
    times, values = [0.0, 0.255, 0.8], [1.0, 3.0, -1.0]
    inputs = tmp_path / "inputs.csv"
    inputs.write_text("time,u\n" + "".join(f"{t},{v}\n" for t, v in zip(times, values)))
    xml = _xml(('causality="input" variability="continuous"',
                f'causality="input" variability="{variability}"'))
    fmu = lag(f"LagIn{variability}", xml=xml)
    out = tmp_path / "out"
    proc = _cli("--input", inputs, "--output-csv", out, fmu, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 0, proc.stdout
    rows = (out / f"{fmu.stem}.csv").read_bytes().decode().split("\r\n")
    assert rows[0] == '"time","y","n"'  # outputs in the order of ModelVariables
    data = [[float(x) for x in r.split(",")] for r in rows[1:] if r]
    assert len(data) == 1 + LAG_STEPS and data[0] == [0.0, 0.0, 0.0]
    expected = _lag_by_hand(lambda t: rule(times, values, t), LAG_STEPS)
    for k, (row, y) in enumerate(zip(data[1:], expected), start=1):
        assert row[0] == pytest.approx(k * 0.01, abs=1e-12)
        assert row[1] == pytest.approx(y, rel=1e-12, abs=1e-12), k
        assert row[2] == k  # n counts the steps


def test_output_csv_for_several_fmus_and_an_ssp(system_ssp, lag, tmp_path):
    out = tmp_path / "out"
    proc = _cli("--output-csv", out, "--steps", "2", "--json", lag("Lag"), system_ssp,
                tmpdir=tmp_path / "tmp")
    report = json.loads(proc.stdout)
    assert sorted(p.name for p in out.iterdir()) == [
        "FullVehicle_MRDamper.csv", "FullVehicle_SuspensionController.csv",
        "FullVehicle_VehiclePlant.csv", "Lag.csv"]
    lag_entry = report["files"][0]
    assert lag_entry["output_csv"] == str(out / "Lag.csv")
    assert len((out / "Lag.csv").read_bytes().decode().split("\r\n")) == 1 + 1 + 2 + 1  # +""


# --------------------------------------------------------------------------- SSP


def _ssp_folder(system_ssp, tmp_path) -> Path:
    folder = tmp_path / "system"
    with zipfile.ZipFile(system_ssp) as z:
        z.extractall(folder)
    return folder


def _edit(file: Path, *pairs) -> None:
    text = file.read_text()
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, 1)
    file.write_text(text)


def test_an_ssp_with_a_defect_in_each_check(system_ssp, tmp_path, private_tmp):
    folder = _ssp_folder(system_ssp, tmp_path)
    ssd = folder / "SystemStructure.ssd"
    _edit(ssd,
          # a component connector that names no variable of VehiclePlant.fmu
          ('<ssd:Connector name="sprung_mass" kind="parameter">',
           '<ssd:Connector name="sprung_mas" kind="parameter">'),
          # a connection to a connector its element does not declare
          ('<ssd:Connection startConnector="road_FL" endElement="vehicle" '
           'endConnector="road_FL"/>',
           '<ssd:Connection startConnector="road_FL" endElement="vehicle" '
           'endConnector="road_XX"/>'))
    _edit(folder / "resources" / "combined.ssv",
          # SuspensionController.strategy: an Enumeration, passive .. hybrid
          ('<ssv:Enumeration value="combined"/>', '<ssv:Enumeration value="sporty"/>'),
          # MRDamper.passive is a Boolean
          ('<ssv:Parameter name="damper_FL.passive">\n      <ssv:Boolean value="false"/>',
           '<ssv:Parameter name="damper_FL.passive">\n      <ssv:Real value="0"/>'),
          # a unit that the file does not define, and a name that matches nothing
          ('<ssv:Real value="0.0"/>', '<ssv:Real value="0.0" unit="N.s/m"/>'),
          ('</ssv:Parameters>', '  <ssv:Parameter name="vehicle.no_such_parameter">\n'
                                '      <ssv:Real value="1"/>\n    </ssv:Parameter>\n'
                                '  </ssv:Parameters>'))
    files = validate([folder], experiment=Experiment(steps=2))["files"]
    ssp = files[0]
    checks = _checks(ssp)
    assert not ssp["passed"]
    assert checks["SSD schema"]["status"] == checks["SSV schema"]["status"] == "pass"
    assert "vehicle.sprung_mas (line" in checks["connectors"]["message"]
    assert "did you mean 'sprung_mass'?" in checks["connectors"]["message"]
    assert "'vehicle' declares no connector 'road_XX'" in checks["connections"]["message"]
    bindings = checks["parameter bindings"]["message"]
    assert ("'sporty' is no item of Strategy (passive, skyhook, combined, groundhook, "
            "hybrid)") in bindings
    assert "a Real value for 'passive', a Boolean variable" in bindings
    assert "unit 'N.s/m' is not defined in the Units of its file" in bindings
    assert checks["unmatched parameters"]["severity"] == "warning"
    assert "'vehicle.no_such_parameter'" in checks["unmatched parameters"]["message"]
    for name in ("connectors", "connections", "parameter bindings"):
        assert checks[name]["severity"] == "error" and checks[name]["status"] == "fail"
    assert checks["mr-cosim run"]["severity"] == "info"
    assert [f["kind"] for f in files] == ["ssp", "fmu", "fmu", "fmu"]
    assert list(private_tmp.iterdir()) == []


def test_an_ssp_folder_with_a_missing_fmu(system_ssp, tmp_path, private_tmp):
    folder = _ssp_folder(system_ssp, tmp_path)
    (folder / "resources" / "MRDamper.fmu").unlink()
    files = validate([folder], experiment=Experiment(steps=2))["files"]
    ssp = _checks(files[0])
    assert files[0]["kind"] == "ssp" and not files[0]["passed"]
    assert ssp["SSD schema"]["status"] == "pass"
    assert "component 'damper_FL' (line" in ssp["components"]["message"]
    assert "source 'resources/MRDamper.fmu' not found" in ssp["components"]["message"]
    assert [f["path"] for f in files[1:]] == [
        str(folder / "resources" / "VehiclePlant.fmu"),
        str(folder / "resources" / "SuspensionController.fmu")]


def test_an_ssd_that_fails_the_schema(system_ssp, tmp_path, private_tmp):
    folder = _ssp_folder(system_ssp, tmp_path)
    _edit(folder / "SystemStructure.ssd", ('<ssd:System name="FullVehicle">',
                                           '<ssd:System name="FullVehicle" bogus="1">'))
    files = validate([folder], experiment=Experiment(steps=2))["files"]
    check = _checks(files[0])["SSD schema"]
    assert check["status"] == "fail" and "SystemStructure.ssd line" in check["message"]
    assert "bogus" in check["message"]


# --------------------------------------------------------------------------- CLI, JSON, JUnit


def test_json_document_and_exit_code_of_a_failure(lag, tmp_path):
    good, bad = lag("Lag"), lag("LagError", "LAG_ERROR_IN_DOSTEP")
    proc = _cli("--json", "--steps", "3", good, bad, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 1, proc.stderr
    report = json.loads(proc.stdout)
    assert set(report) == {"files", "passed", "strict", "errors", "warnings", "tool_errors"}
    assert report["tool_errors"] == []
    assert report["passed"] is False and report["errors"] >= 1
    assert [(f["path"], f["kind"], f["passed"]) for f in report["files"]] == [
        (str(good), "fmu", True), (str(bad), "fmu", False)]
    for f in report["files"]:
        assert [c["name"] for c in f["checks"]] == list(FMU_CHECKS)
        for c in f["checks"]:
            assert set(c) == {"name", "status", "severity", "reference", "message", "seconds"}
            assert c["status"] in ("pass", "fail", "skip")
            assert c["severity"] in ("error", "warning", "info")
    assert "3 steps of 0.01 s" in _checks(report["files"][0])["simulation"]["message"]


def test_junit_has_a_testsuite_per_file_and_a_testcase_per_check(lag, tmp_path):
    good, warned = lag("Lag"), lag("LagAnyState", "LAG_ANY_STATE")
    junit = tmp_path / "report.xml"
    proc = _cli("--junit", junit, "--steps", "3", good, warned, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 0
    root = ET.parse(junit).getroot()
    assert root.tag == "testsuites"
    suites = root.findall("testsuite")
    assert [s.get("name") for s in suites] == [str(good), str(warned)]
    for s in suites:
        cases = s.findall("testcase")
        assert [c.get("name") for c in cases] == list(FMU_CHECKS)
        assert int(s.get("tests")) == len(cases)
    assert int(root.get("failures")) == 0  # warnings are no failures without --strict
    out = next(c for c in suites[1] if c.get("name") == "negative step size").find("system-out")
    assert out.text.startswith("WARNING (warning check): fmi2DoStep(t=0, h=-0.01)")
    proc = _cli("--junit", junit, "--strict", "--steps", "3", good, warned,
                tmpdir=tmp_path / "tmp")
    assert proc.returncode == 1
    root = ET.parse(junit).getroot()
    assert int(root.get("failures")) == 3
    failed = [c for c in root.iter("testcase") if c.find("failure") is not None]
    assert {c.get("classname") for c in failed} == {str(warned)}
    failure = failed[0].find("failure")
    assert failure.get("type") == "warning" and "reference: FMI 2.0.4 §4.2.4" in failure.text


def test_junit_counts_skips_and_errors(lag, private_tmp):
    report = validate([lag("LagError", "LAG_ERROR_IN_DOSTEP")], experiment=Experiment(steps=2))
    root = ET.fromstring(junit_xml(report))
    suite = root.find("testsuite")
    failures = [c.get("name") for c in suite.iter("testcase") if c.find("failure") is not None]
    assert failures == [c["name"] for c in report["files"][0]["checks"]
                        if c["status"] == "fail" and c["severity"] == "error"]
    assert "simulation" in failures
    assert int(suite.get("skipped")) == sum(c["status"] == "skip"
                                            for c in report["files"][0]["checks"])


@pytest.mark.parametrize("args, message", [
    (["--steps", "0"], "--steps must be an integer >= 1 but was 0"),
    (["--steps", "two"], "--steps must be an integer but was 'two'"),
    (["--step-size", "0"], "--step-size must be > 0 s and finite but was 0.0"),
    (["--step-size", "nan"], "--step-size must be > 0 s and finite but was nan"),
    (["--timeout", "-1"], "--timeout must be > 0 s and finite but was -1.0"),
    (["--file-timeout", "0"], "--file-timeout must be > 0 s and finite but was 0.0"),
    (["--steps", "5", "--stop-time", "1"], "--steps and --stop-time both set the length"),
    (["--stop-time", "-1"], "--stop-time must be after the start time of"),
    (["--excite", "--input", "{inputs}"], "--input and --excite both drive the inputs"),
    (["--input", "{missing}"], "--input: no such file:"),
    (["--input", "{bad_column}"], "column 'w' is no variable of"),
    (["--input", "{bad_value}"], "line 3, column 'u': the value must be a number but was 'x'"),
    (["--output-csv", "{a_file}"], "--output-csv must be a folder but"),
])
def test_bad_options_exit_2_and_name_the_option_the_range_and_the_value(lag, tmp_path, args,
                                                                       message):
    files = {"inputs": "time,u\n0,1\n", "bad_column": "time,w\n0,1\n",
             "bad_value": "time,u\n0,1\n1,x\n", "a_file": "x"}
    for name, text in files.items():
        (tmp_path / f"{name}.csv").write_text(text)
    args = [a.format(missing=tmp_path / "nowhere.csv",
                     **{n: tmp_path / f"{n}.csv" for n in files}) for a in args]
    proc = _cli(*args, lag("Lag"), tmpdir=tmp_path / "tmp")
    assert proc.returncode == 2, proc.stdout
    assert message in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def test_input_needs_exactly_one_fmu(lag, tmp_path):
    inputs = tmp_path / "in.csv"
    inputs.write_text("time,u\n0,1\n")
    proc = _cli("--input", inputs, lag("Lag"), lag("LagB"), tmpdir=tmp_path / "tmp")
    assert proc.returncode == 2
    assert "--input reads the inputs of one FMU: give exactly one .fmu (were 2 paths)" in \
        proc.stderr


def test_usage_errors_exit_2_and_name_the_file(tmp_path):
    missing = tmp_path / "nowhere.fmu"
    proc = _cli(missing, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.strip() == f"mr-cosim validate: error: no such file: {missing}"
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    proc = _cli(text, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 2 and str(text) in proc.stderr
    assert _cli(tmpdir=tmp_path / "tmp").returncode == 2  # no path at all: argparse


def test_add_parser_registers_the_validate_subcommand(lag, capsys, private_tmp):
    parser = argparse.ArgumentParser(prog="mr-cosim")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    fmu = lag("Lag")
    args = parser.parse_args(["validate", str(fmu), "--steps", "2", "--timeout", "30"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert out.rstrip().endswith("validate: passed: 1 file, 0 errors, 0 warnings")
    entry = validate([fmu], experiment=Experiment(steps=2))["files"][0]
    # the table is the same but for the timings, which are not shown
    assert re.sub(r"\d+ bytes", "", format_file(entry)) in re.sub(r"\d+ bytes", "", out)


def test_excite_drives_the_inputs_and_our_fmus_still_pass(fmu_dir, lag, tmp_path):
    # with --excite the plant and the dampers move, so state, reset, two-instance and
    # determinism compare non-trivial outputs; ours and the C FMU have no error
    paths = [fmu_dir / "VehiclePlant.fmu", fmu_dir / "MRDamper.fmu", lag("Lag")]
    proc = _cli(*paths, "--excite", "--steps", "500", "--json", tmpdir=tmp_path / "tmp")
    report = json.loads(proc.stdout)
    assert proc.returncode == 0 and report["errors"] == 0, [
        (f["path"], c["name"], c["message"]) for f in report["files"] for c in f["checks"]
        if c["status"] == "fail" and c["severity"] == "error"]
    assert "Real inputs excited around their start values" in \
        _checks(report["files"][1])["simulation"]["message"]


# ------------------------------------------------------------------------- anyone's FMUs
# TypedEcho (foreign_fixtures/typed_echo.c, written from the standard alone): fmi2DoStep(t, h)
# with t >= stop_time - 1e-9 returns fmi2Discard, after which fmi2Terminated is true and
# fmi2LastSuccessfulTime is t. Its DefaultExperiment: 0 to 1 s in steps of 0.01 s.

ECHO_STEP = 0.01


def _echo_steps_before(stop_time: float) -> int:
    """The steps TypedEcho does before it refuses one (typed_echo.c: the step from
    t = k*h is refused once t >= stop_time - 1e-9)."""
    k = 0
    while not k * ECHO_STEP >= stop_time - 1e-9:
        k += 1
    return k


@pytest.mark.parametrize("how", ["compiled", "input file"])
def test_an_fmu_that_ends_the_run_itself_passes_at_that_time(how, typed_echo_fmu, tmp_path):
    from foreign_fmus import build_typed_echo
    if how == "compiled":  # stop_time's start value 0.5 (ECHO_STOP_TIME)
        stop, fmu, extra = 0.5, build_typed_echo(tmp_path, stop_time=0.5,
                                                 name="TypedEchoStop"), []
    else:  # the parameter set from an input file, before initialisation
        stop, fmu = 0.3, typed_echo_fmu
        inputs = tmp_path / "inputs.csv"
        inputs.write_text("time,stop_time\n0,0.3\n1,0.3\n")
        extra = ["--input", inputs]
    out = tmp_path / "csv"
    proc = _cli("--json", "--strict", "--output-csv", out, *extra, fmu, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr
    entry = json.loads(proc.stdout)["files"][0]
    checks = _checks(entry)
    k = _echo_steps_before(stop)
    assert checks["simulation"]["status"] == "pass"
    assert f"the FMU ended the run itself at t={stop:g}, in the step from t={stop:g} after " \
           f"{k} of these steps" in checks["simulation"]["message"]
    term = checks["self-termination"]
    assert term["severity"] == "info" and term["status"] == "pass"
    assert f"fmi2LastSuccessfulTime {stop:g}" in term["message"]
    assert "stop_time = " in term["message"]  # the FMU's own log message
    # the state probes save before the FMU ends the run, on instances of their own
    for name in ("FMU state", "serialized FMU state", "reset", "two instances", "determinism"):
        assert checks[name]["status"] == "pass", (name, checks[name]["message"])
    assert f"both runs ended by the FMU itself at t={stop:g}" in checks["FMU state"]["message"]
    # the CSV ends where the FMU did: the row after initialisation and one per step done;
    # steps counts them, y = gain*u + bias = 2*0 + 0.25 (typed_echo.c, start values)
    with open(out / f"{Path(fmu).stem}.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert len(body) == k + 1
    assert [int(r[header.index("steps")]) for r in body] == list(range(k + 1))
    assert {float(r[header.index("y")]) for r in body} == {0.25}
    assert float(body[-1][0]) == pytest.approx(stop, abs=1e-12)


def test_a_discard_that_does_not_end_the_run_is_an_error(lag, private_tmp):
    # lag.c LAG_DISCARD_LATE: fmi2Discard from t = 0.5 s on, fmi2Terminated false
    entry = validate([lag("LagDiscard", "LAG_DISCARD_LATE")])["files"][0]
    sim = _checks(entry)["simulation"]
    assert sim["status"] == "fail" and sim["severity"] == "error"
    assert sim["message"].startswith("fmi2DoStep(t=0.5, h=0.01) returned fmi2Discard and "
                                     "fmi2GetBooleanStatus(fmi2Terminated) is fmi2False")
    assert _checks(entry)["self-termination"]["status"] == "skip"


def test_a_parameter_among_the_dependencies(typed_echo_fmu, tmp_path, private_tmp):
    # InitialUnknowns: y depends on u, bias and gain (TypedEcho.xml); gain is a parameter
    # with initial=exact, a Known in Initialization Mode (fmi2ModelDescription.xsd: "The
    # Knowns are "inputs", "variables with initial=exact", and "independent variable"")
    entry = validate([typed_echo_fmu], experiment=Experiment(steps=3))["files"][0]
    deps = _checks(entry)["dependencies on parameters"]
    assert deps["status"] == "pass"
    assert "InitialUnknowns depend on parameters with initial=exact" in deps["message"]
    assert "y on gain" in deps["message"]
    assert _checks(entry)["model structure"]["status"] == "pass"
    # Outputs: the Knowns are inputs, continuous states and the independent variable
    # (fmi2VariableDependency.xsd): gain there is information (fmuCheck and fmpy accept
    # it, and a parameter is constant while the FMU steps), neither an error nor a warning
    with zipfile.ZipFile(typed_echo_fmu) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    xml = entries["modelDescription.xml"].decode()
    outputs = xml.split("<Outputs>")[1].split("</Outputs>")[0]
    entries["modelDescription.xml"] = xml.replace(
        outputs, outputs.replace('index="5" dependencies="1 2"',
                                 'index="5" dependencies="1 2 3"')).encode()
    assert entries["modelDescription.xml"] != xml.encode()
    changed = tmp_path / "TypedEchoParam.fmu"
    with zipfile.ZipFile(changed, "w") as z:
        for n, data in entries.items():
            z.writestr(n, data)
    entry = validate([changed], experiment=Experiment(steps=3))["files"][0]
    assert _failed(entry, "error") == {} and _failed(entry, "warning") == {}
    assert "dependencies on parameters" in _failed(entry, "info")
    assert "Outputs/Unknown 'y'" in _checks(entry)["dependencies on parameters"]["message"]
    assert "depends on gain (parameter)" in \
        _checks(entry)["dependencies on parameters"]["message"]


def test_strict_passes_fmus_without_units(typed_echo_fmu, python_foreign_fmus, tmp_path):
    # TypedEcho declares no unit for gain, v and w; FMI 2.0.4 §2.2.2 makes units optional
    proc = _cli("--json", "--strict", typed_echo_fmu, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 0, proc.stdout[-3000:]
    entry = json.loads(proc.stdout)["files"][0]
    units = _checks(entry)["missing units"]
    assert units["severity"] == "info" and units["status"] == "fail"
    assert [line.split('"')[1] for line in units["message"].splitlines()[1:]] == [
        "gain", "v", "w"]
    # plain pythonfmu FMUs have no unit at all: info too; what --strict still fails them on
    # is pythonfmu 0.7.0's own doing (no state machine, fmi2Fatal, no InitialUnknowns)
    proc = _cli("--json", "--strict", "--steps", "5", *python_foreign_fmus.values(),
                tmpdir=tmp_path / "tmp")
    report = json.loads(proc.stdout)
    assert proc.returncode == 1
    for entry in report["files"]:
        assert _failed(entry, "error") == {}, entry["path"]
        assert set(_failed(entry, "info")) == {"missing units"}
        assert set(_failed(entry, "warning")) == {
            "doStep before initialisation", "doStep after terminate", "negative step size",
            "fmi2Error, not fmi2Fatal", "initial unknowns complete"}, entry["path"]


def _cli_in(folder: Path, *args, timeout=300):
    """``python -m cosim.validation ARGS`` run in ``folder`` (relative paths are its)."""
    return subprocess.run([sys.executable, "-m", "cosim.validation", *map(str, args)],
                          capture_output=True, text=True, env=_env(folder / "tmp"),
                          cwd=folder, timeout=timeout)


def test_relative_output_csv_and_junit_paths(typed_echo_fmu, tmp_path):
    (tmp_path / "tmp").mkdir()
    (tmp_path / "fmus").mkdir()
    shutil.copy(typed_echo_fmu, tmp_path / "fmus" / "TypedEcho.fmu")
    proc = _cli_in(tmp_path, "--strict", "--junit", "validate.xml", "--output-csv",
                   "validate-csv", "fmus/TypedEcho.fmu")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr
    assert proc.stdout.rstrip().splitlines()[-1].startswith("validate: passed: 1 file")
    suite = ET.parse(tmp_path / "validate.xml").getroot().find("testsuite")
    assert suite.get("name") == "fmus/TypedEcho.fmu" and suite.get("failures") == "0"
    with open(tmp_path / "validate-csv" / "TypedEcho.csv", newline="") as f:
        rows = list(csv.reader(f))
    # DefaultExperiment 0 to 1 s, 0.01 s: the row after initialisation and 100 steps
    assert len(rows) == 1 + 101 and rows[0][0] == "time"
    assert [int(r[rows[0].index("steps")]) for r in rows[1:]] == list(range(101))
    assert list((tmp_path / "tmp").iterdir()) == []


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs the /dev/full device")
def test_a_report_that_cannot_be_written_is_the_checkers_failure(typed_echo_fmu, tmp_path):
    # /dev/full opens but every write fails with ENOSPC: a full disk
    proc = _cli("--junit", "/dev/full", "--steps", "3", typed_echo_fmu, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 3, proc.stdout[-2000:] + proc.stderr
    assert proc.stdout.rstrip().splitlines()[-1].startswith("validate: passed: 1 file")
    assert "the checker itself failed: cannot write the JUnit report /dev/full" in proc.stderr
    assert "No space left on device" in proc.stderr
    # the output CSV on a full disk: the FMU's checks pass, the checker says what failed
    out = tmp_path / "csv"
    out.mkdir()
    (out / "TypedEcho.csv").symlink_to("/dev/full")
    proc = _cli("--json", "--output-csv", out, "--steps", "3", typed_echo_fmu,
                tmpdir=tmp_path / "tmp")
    assert proc.returncode == 3, proc.stdout[-2000:] + proc.stderr
    report = json.loads(proc.stdout)
    assert report["passed"] and report["errors"] == 0
    assert _checks(report["files"][0])["simulation"]["status"] == "pass"
    assert "output_csv" not in report["files"][0]
    [error] = report["tool_errors"]
    assert "cannot write the output CSV" in error and "No space left on device" in error
    assert "the checker itself failed: " in proc.stderr


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="a read-only file stops only a user who is not root")
def test_a_read_only_junit_target_is_refused_before_the_run(typed_echo_fmu, tmp_path):
    junit = tmp_path / "validate.xml"
    junit.write_text("old")
    junit.chmod(0o444)
    proc = _cli("--junit", junit, "--steps", "3", typed_echo_fmu, tmpdir=tmp_path / "tmp")
    assert proc.returncode == 2 and proc.stdout == ""
    assert f"--junit {junit} cannot be written" in proc.stderr
    assert junit.read_text() == "old"


def test_no_temporary_folder_is_the_checkers_failure(typed_echo_fmu, tmp_path, monkeypatch,
                                                     capsys):
    from cosim.cli.validate import main
    missing = tmp_path / "no such folder"
    monkeypatch.setattr(tempfile, "tempdir", str(missing))
    assert main(["--steps", "2", str(typed_echo_fmu)]) == 3
    err = capsys.readouterr().err
    assert f"the checker itself failed: cannot make a temporary folder in {missing}" in err
    assert "set TMPDIR" in err
def test_a_container_that_declares_a_platform_one_of_its_fmus_lacks(lag, private_tmp):
    """An fmpy container FMU (resources/container.json) with its library for win64 and
    darwin64, whose component b has no darwin64 binary: an error naming the platform and
    the component; win64, which both components have, is no problem."""
    config = {"components": [
        {"name": "a", "path": "A", "modelIdentifier": "Inner", "fmiMajorVersion": "2"},
        {"name": "b", "path": "B", "modelIdentifier": "Inner", "fmiMajorVersion": "2"}]}
    fmu = lag("Box", binary=False, extra={
        "binaries/win64/Lag.dll": b"MZ", "binaries/darwin64/Lag.dylib": b"\xcf\xfa",
        "resources/container.json": json.dumps(config),
        "resources/A/binaries/win64/Inner.dll": b"MZ",
        "resources/A/binaries/darwin64/Inner.dylib": b"\xcf\xfa",
        "resources/B/binaries/win64/Inner.dll": b"MZ"})
    entry = validate([fmu])["files"][0]
    assert set(_failed(entry, "error")) == {"container platforms"}
    message = _checks(entry)["container platforms"]["message"]
    assert message.splitlines()[1:] == [
        "darwin64: the container declares it (binaries/darwin64/), but its component b has "
        "no binary for it (resources/B/binaries/darwin64/Inner.dylib)"]
    # the same container with b's darwin64 binary: nothing to report
    fmu = lag("Box2", binary=False, extra={
        "binaries/win64/Lag.dll": b"MZ", "resources/container.json": json.dumps(config),
        "resources/A/binaries/win64/Inner.dll": b"MZ",
        "resources/B/binaries/win64/Inner.dll": b"MZ"})
    check = _checks(validate([fmu])["files"][0])["container platforms"]
    assert check["status"] == "pass" and check["message"].startswith("win64: each in all 2")


def test_an_fmu_that_is_no_container_passes_the_container_check(lag, private_tmp):
    check = _checks(validate([lag("Plain")])["files"][0])["container platforms"]
    assert check["status"] == "pass" and check["message"].startswith("not a container FMU")
