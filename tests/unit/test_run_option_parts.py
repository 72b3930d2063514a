"""The options of ``mr-cosim run`` that FMPy and OMSimulator users expect (issue 26, item
3), their parts that need no FMU: the times, ``--set`` with the car's sweep names, the
result file's format and its MAT-file, read back by scipy.io.loadmat (and DyMat, a reader
of Dymola and OpenModelica results, where it is installed), and the help of each."""
import argparse
from fnmatch import fnmatchcase

import numpy as np
import pytest
import scipy.io

from cosim.cli.common import parse_set
from cosim.cli.run import DEFAULT_DURATION, run_times
from cosim.engine.params import Text
from cosim.engine.results import result_format, write_result_mat
from cosim.errors import UsageError


def test_times_from_start_stop_and_duration():
    assert run_times(0.0, None, None) == (0.0, DEFAULT_DURATION) == (0.0, 20.0)
    assert run_times(1.0, None, 0.5) == (1.0, 0.5)
    assert run_times(1.0, 1.5, None) == (1.0, 0.5)
    assert run_times(1.0, 1.5, 0.5) == (1.0, 0.5)  # agreeing: taken


@pytest.mark.parametrize("start, stop, duration, message", [
    (0.0, 2.0, 3.0, r"--duration 3.0 s contradicts --start-time 0.0 s and --stop-time "
                    r"2.0 s, which make 2.0 s"),
    (2.0, 1.0, None, r"--stop-time must be a finite time after --start-time \(2.0 s\) but "
                     r"was 1.0 s"),
    (1.0, 1.0, None, r"--stop-time .* but was 1.0 s"),
    (0.0, float("inf"), None, r"--stop-time must be a finite time .* but was inf s"),
])
def test_times_that_contradict_are_refused_by_name(start, stop, duration, message):
    with pytest.raises(UsageError, match=message):
        run_times(start, stop, duration)


def test_set_takes_the_cars_sweep_names_as_a_sweep_expands_them():
    got = parse_set(["alpha=0.5", "i_max=0.8", "damper.c_0=900", "strategy=skyhook",
                     "vehicle.m_s=1400"], is_car=True)
    corners = ("FL", "FR", "RL", "RR")
    assert got == {"controller.alpha": Text("0.5"), "controller.strategy": Text("skyhook"),
                   "controller.i_max": Text("0.8"),
                   **{f"damper_{c}.i_max": Text("0.8") for c in corners},
                   **{f"damper_{c}.c_0": Text("900") for c in corners},
                   "vehicle.m_s": Text("1400")}


def test_set_refuses_a_car_name_on_another_system_and_a_bare_name():
    with pytest.raises(UsageError, match=r"--set alpha=1: 'alpha' is a name of the car's "
                                         r"\(alpha, strategy, i_max, damper.<variable>\), "
                                         r"and other.ssp is not the car"):
        parse_set(["alpha=1"], is_car=False, system="other.ssp")
    assert parse_set(["damper.c_0=1"], is_car=False) == {"damper.c_0": Text("1")}
    with pytest.raises(UsageError, match=r"--set expects component.variable=value or, on "
                                         r"the car, one of .* but was 'seed=3'"):
        parse_set(["seed=3"], is_car=True)


def test_the_result_files_extension_picks_its_format():
    assert result_format("a/b.csv") == "csv" and result_format("B.MAT") == "mat"
    with pytest.raises(UsageError, match=r"result file run.txt: the extension picks the "
                                         r"format, one of .csv, .mat .* but was '.txt'"):
        result_format("run.txt")
    with pytest.raises(UsageError, match=r"but was 'none'"):
        result_format("run")


def _names(char_matrix) -> list:
    """The names of a binTrans character matrix: one per column, blanks stripped."""
    return ["".join(char_matrix[:, j]).rstrip() for j in range(char_matrix.shape[1])]


def test_the_mat_file_is_the_result_format_of_modelica_tools(tmp_path):
    t = np.linspace(0.5, 1.5, 11)
    data = {"time": t, "vehicle.a_g": np.sin(t), "controller.I_cmd_FL": np.cos(t)}
    path = write_result_mat(tmp_path / "r.mat", data, {"vehicle.a_g": "[m/s2]"})
    mat = scipy.io.loadmat(path, chars_as_strings=False)
    # the layout of Dymola's and OpenModelica's dsres files (Aclass 1.1 binTrans)
    assert ["".join(r).rstrip() for r in mat["Aclass"]] == ["Atrajectory", "1.1", "",
                                                            "binTrans"]
    assert _names(mat["name"]) == list(data)
    assert _names(mat["description"]) == ["", "[m/s2]", ""]
    np.testing.assert_array_equal(mat["dataInfo"], [[0, 2, 2], [1, 2, 3], [0, 0, 0],
                                                    [-1, -1, -1]])
    np.testing.assert_array_equal(mat["data_1"], [[0.5, 1.5]])
    np.testing.assert_array_equal(mat["data_2"], np.vstack(list(data.values())))
    try:
        import DyMat  # a second reader, of Dymola and OpenModelica results
    except ImportError:
        return
    theirs = DyMat.DyMatFile(str(path))
    assert sorted(theirs.names()) == ["controller.I_cmd_FL", "vehicle.a_g"]
    np.testing.assert_array_equal(theirs.data("vehicle.a_g"), np.sin(t))
    np.testing.assert_array_equal(theirs.abscissa("vehicle.a_g", valuesOnly=True), t)
    assert theirs.description("vehicle.a_g") == "[m/s2]"


def _parser(command):
    from cosim.cli.main import make_parser
    sub = next(a for a in make_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command]


@pytest.mark.parametrize("command, option, words", [
    ("run", "--start-time", "start time"), ("run", "--stop-time", "--duration"),
    ("run", "--duration", "--stop-time"), ("run", "--output-file", ".mat"),
    ("run", "--record", "glob pattern"), ("run", "--set", "damper.X"),
    ("run", "--fmi-log", "FMI call"), ("run", "--log-level", "debug"),
    ("inverse", "--scheduler", "dask scheduler"),
])
def test_help_and_the_docs_say_each_option(command, option, words):
    from pathlib import Path
    action = next(a for a in _parser(command)._actions if option in a.option_strings)
    assert words in action.help
    page = "design.md" if command == "run" else f"{command}.md"
    text = (Path(__file__).resolve().parents[2] / "docs" / page).read_text(encoding="utf-8")
    assert option in text, f"docs/{page} does not say {option}"


def test_fnmatch_is_what_record_patterns_mean():
    # the grammar --record documents, on names as the FMUs spell them
    names = ["vehicle.a_g", "vehicle.alpha_theta", "vehicle.a_us_FL", "damper_FL.F"]
    assert [n for n in names if fnmatchcase(n, "vehicle.a_*")] == ["vehicle.a_g",
                                                                   "vehicle.a_us_FL"]
    assert [n for n in names if fnmatchcase(n, "damper_??.F")] == ["damper_FL.F"]


@pytest.mark.parametrize("extra, words", [
    (["--scheduler", "garbage"], "scheduler (--scheduler) must be a dask scheduler's address"),
    (["--scheduler", "tcp://host:8786", "--workers", "2"],
     "--workers 2 sizes a local cluster, which --scheduler tcp://host:8786 replaces"),
])
def test_inverse_refuses_a_bad_scheduler_before_anything_runs(tmp_path, extra, words):
    import contextlib
    import io

    from cosim.cli.main import main
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["inverse", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o"),
                     *extra])
    assert code == 2 and words in err.getvalue(), err.getvalue()
    assert not (tmp_path / "o").exists()
