"""``mr-cosim run`` with the options FMPy and OMSimulator users expect (issue 26, item 3), on
the freshly built car: start and stop time, the result file named by the user (CSV, or the
MAT-file of Modelica tools, read back with scipy.io.loadmat), glob patterns in --record,
the car's sweep names in --set, and the FMI call log. Each run is a few tens of steps."""
import contextlib
import io
import re
from fnmatch import fnmatchcase

import numpy as np
import pytest
import scipy.io

pytestmark = pytest.mark.fmu

H = 0.001


def _cli(*args):
    """``mr-cosim ARGS`` in this process: (exit code, stdout, stderr)."""
    from cosim.cli.main import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def _run(system_ssp, out, *extra):
    code, _, err = _cli("run", "--system", system_ssp, "--out", out, "--no-plot", *extra)
    assert code == 0, err
    return err


def _table(path):
    """A CSV as (names, rows), read with numpy and the csv module (not our reader)."""
    import csv
    with open(path, newline="") as fh:
        names = next(csv.reader(fh))
    return names, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_start_and_stop_time_give_the_run_between_them(system_ssp, tmp_path):
    _run(system_ssp, tmp_path / "a", "--start-time", "0.5", "--stop-time", "0.52")
    _run(system_ssp, tmp_path / "b", "--start-time", "0.5", "--duration", "0.02")
    names, rows = _table(tmp_path / "a" / "timeseries.csv")
    np.testing.assert_allclose(rows[:, 0], 0.5 + np.arange(21) * H, rtol=0, atol=1e-12)
    import json
    settings = json.loads((tmp_path / "a" / "summary.json").read_text())["settings"]
    assert (settings["start_time"], settings["duration"]) == (0.5, pytest.approx(0.02))
    assert (tmp_path / "a" / "timeseries.csv").read_bytes() == \
        (tmp_path / "b" / "timeseries.csv").read_bytes()
    # the road is the one of a run from 0 s, entered at 0.5 s (seed 1, as generate_road)
    from cosim.car.road import generate_road
    road = generate_road("D", 40.0, duration=0.521, dt=H, seed=1)
    np.testing.assert_allclose(rows[:, names.index("road_FL")], road.tracks[500:521, 0],
                               rtol=1e-9, atol=1e-12)
    code, _, err = _cli("run", "--system", system_ssp, "--out", tmp_path / "c",
                        "--stop-time", "1", "--duration", "2")
    assert code == 2 and "--duration 2.0 s contradicts --start-time 0.0 s and --stop-time " \
                         "1.0 s" in err and "Traceback" not in err


def test_output_file_writes_csv_or_the_mat_file_of_modelica_tools(system_ssp, tmp_path):
    _run(system_ssp, tmp_path / "r", "--duration", "0.02", "--output-file",
         tmp_path / "copy.csv")
    _run(system_ssp, tmp_path / "m", "--duration", "0.02", "--output-file",
         tmp_path / "run.mat")
    series = tmp_path / "r" / "timeseries.csv"
    assert (tmp_path / "copy.csv").read_bytes() == series.read_bytes()
    from fmpy.util import read_csv
    assert read_csv(tmp_path / "copy.csv").dtype.names[:2] == ("time", "road_FL")
    names, rows = _table(tmp_path / "m" / "timeseries.csv")
    mat = scipy.io.loadmat(tmp_path / "run.mat", chars_as_strings=False)
    assert ["".join(mat["name"][:, j]).rstrip() for j in range(mat["name"].shape[1])] == names
    np.testing.assert_array_equal(mat["data_2"], rows.T)  # one row per variable
    described = dict(zip(names, ("".join(mat["description"][:, j]).rstrip()
                                 for j in range(len(names)))))
    assert described["vehicle.a_g"] == "[m/s2]" and described["time"] == "[s]"
    code, _, err = _cli("run", "--system", system_ssp, "--out", tmp_path / "x",
                        "--output-file", tmp_path / "run.txt")
    assert code == 2 and "the extension picks the format" in err
    assert not (tmp_path / "x").exists()  # refused before the run


def test_record_takes_glob_patterns_and_refuses_one_that_matches_nothing(system_ssp,
                                                                        tmp_path):
    from fmpy import read_model_description
    _run(system_ssp, tmp_path / "g", "--duration", "0.005", "--record", "vehicle.a_*",
         "damper_??.F")
    names, _ = _table(tmp_path / "g" / "timeseries.csv")
    md = read_model_description(str(system_ssp.parent / "VehiclePlant.fmu"))
    want = [f"vehicle.{v.name}" for v in md.modelVariables
            if v.causality in ("input", "output") and fnmatchcase(v.name, "a_*")]
    assert names == ["time"] + want + [f"damper_{c}.F" for c in ("FL", "FR", "RL", "RR")]
    code, _, err = _cli("run", "--system", system_ssp, "--out", tmp_path / "n",
                        "--duration", "0.005", "--record", "vehicle.zz*")
    assert code == 2 and "--record 'vehicle.zz*' matches no input or output" in err


def test_set_takes_the_cars_sweep_names(system_ssp, tmp_path):
    _run(system_ssp, tmp_path / "short", "--duration", "0.05", "--set", "alpha=0.3",
         "damper.c_0=2000", "i_max=0.7")
    corners = ("FL", "FR", "RL", "RR")
    _run(system_ssp, tmp_path / "long", "--duration", "0.05", "--set", "controller.alpha=0.3",
         *[f"damper_{c}.c_0=2000" for c in corners], "controller.i_max=0.7",
         *[f"damper_{c}.i_max=0.7" for c in corners])
    _run(system_ssp, tmp_path / "plain", "--duration", "0.05")
    short, long_ = (tmp_path / n / "timeseries.csv" for n in ("short", "long"))
    assert short.read_bytes() == long_.read_bytes()
    assert short.read_bytes() != (tmp_path / "plain" / "timeseries.csv").read_bytes()


def test_fmi_log_shows_every_call_and_the_log_level_is_restored(system_ssp, tmp_path):
    import logging
    before = logging.getLogger("cosim").level
    err = _run(system_ssp, tmp_path / "l", "--duration", "0.003", "--fmi-log")
    components = ("vehicle", "controller", "damper_FL", "damper_FR", "damper_RL", "damper_RR")
    for name in components:
        steps = re.findall(rf"DEBUG: {name}: fmi2DoStep\(([^,]+), ([^,]+), 1\) -> fmi2OK", err)
        # FMI 2.0: one fmi2DoStep per instance and communication step, from t_k by h
        assert [(float(a), float(b)) for a, b in steps] == [
            (pytest.approx(k * H, abs=1e-15), H) for k in range(3)], name
        assert f"DEBUG: {name}: fmi2SetDebugLogging(1, 0, <ptr>) -> fmi2OK" in err
        assert re.search(rf"DEBUG: {name}: fmi2Instantiate\(instanceName=\"{name}\"", err)
    assert logging.getLogger("cosim").level == before
    quiet = _run(system_ssp, tmp_path / "q", "--duration", "0.003")
    assert "fmi2DoStep" not in quiet
    assert (tmp_path / "l" / "timeseries.csv").read_bytes() == \
        (tmp_path / "q" / "timeseries.csv").read_bytes()  # the log changes no number
