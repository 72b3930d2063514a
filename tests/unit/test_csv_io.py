"""The engine's CSV reading and writing against FMI cross-check CSV as other tools write
it: quoted names that hold commas (RFC 4180, read with Python's `csv` module as the second
implementation), our recorder's file read back by fmpy's reader."""
import csv

import numpy as np
from fmpy.util import read_csv  # imported here: its first import starts a process

from cosim.engine.inputs import read_input_csv
from cosim.engine.observers import CsvRecorder, read_result_csv


def test_read_result_csv_keeps_a_quoted_name_that_holds_a_comma(tmp_path):
    path = tmp_path / "fmpy.csv"
    path.write_text('"time","der(x, y)","b"\n0,1,2\n0.5,3,4\n')
    data = read_result_csv(path)
    assert list(data) == ["time", "der(x, y)", "b"]
    np.testing.assert_array_equal(data["der(x, y)"], [1.0, 3.0])
    np.testing.assert_array_equal(data["b"], [2.0, 4.0])


def test_read_input_csv_keeps_a_quoted_name_that_holds_a_comma(tmp_path):
    path = tmp_path / "in.csv"
    path.write_text('time,"u[1,2]",v\n0,1,2\n1,3,4\n')
    data = read_input_csv(path)
    assert list(data) == ["time", "u[1,2]", "v"]
    np.testing.assert_array_equal(data["u[1,2]"], [1.0, 3.0])


def test_the_recorder_quotes_names_as_rfc_4180_and_reads_them_back(tmp_path):
    names = ["a,b", 'say "hi"', "vehicle.a_g"]
    rec = CsvRecorder(tmp_path / "r.csv", names, [0, 1, 2])
    rec.observe(0, np.array([0.0, 0.5]), np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]))
    rec.close()
    with open(tmp_path / "r.csv", newline="") as fh:
        assert next(csv.reader(fh)) == ["time"] + names  # the standard library's reading
    data = read_result_csv(tmp_path / "r.csv")
    assert list(data) == ["time"] + names
    np.testing.assert_array_equal(data['say "hi"'], [2.0, 5.0])
    plain = CsvRecorder(tmp_path / "p.csv", ["vehicle.a_g"], [0])
    plain.observe(0, np.array([0.0, 0.5]), np.array([[1.0], [4.0]]))
    plain.close()
    np.testing.assert_array_equal(read_csv(tmp_path / "p.csv")["vehicle.a_g"], [1.0, 4.0])
