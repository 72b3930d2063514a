"""``mr-cosim plot`` (cosim.cli.plot over cosim.figures.signals) on CSV files written by
fmpy.util.write_csv from values made here (run folders of real runs:
tests/integration/test_plot_runs.py); what is drawn is checked against the values, and
every figure with the text-overlap check of cosim.figures.style."""
import math
import struct
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from fmpy.util import write_csv

from cosim.figures import style as figures

from cosim.cli import plot as plot_cmd
from cosim.figures import signals
from cosim.cli.main import main
from plot_helpers import description_only_fmu, drawn_lines, error_line, sine_csv, structured



# ------------------------------------------------------------------------- run folders


# --------------------------------------------------------------------- cross-check CSV
def test_a_cross_check_csv_is_drawn_as_written(tmp_path):
    path, cols = sine_csv(tmp_path / "sine.csv")
    assert path.read_text().startswith('"time","x","der(x)"\n')  # what fmpy writes
    fig = signals.plot(path)  # no body signals: the first columns
    assert [ax.get_title() for ax in fig.axes] == ["x", "der(x)"]
    for ax, name in zip(fig.axes, ["x", "der(x)"]):
        (line,) = drawn_lines(ax)
        assert np.array_equal(line.get_xdata(), cols["time"])
        assert np.array_equal(line.get_ydata(), cols[name])
        assert ax.get_ylabel() == "unit unknown"
    assert fig._suptitle.get_text() == "sine.csv"
    assert figures.text_overlaps(fig) == []


def test_default_selection_takes_the_body_signals_else_the_first_four(tmp_path):
    t = np.arange(5) * 0.1
    many = {"time": t, **{f"s{k}": t * k for k in range(7)}}
    write_csv(str(tmp_path / "many.csv"), structured(many))
    fig = signals.plot(tmp_path / "many.csv")
    assert [ax.get_title() for ax in fig.axes] == ["s0", "s1", "s2", "s3"]
    body = {"time": t, "other": t, "vehicle.theta": t, "vehicle.a_g": 2 * t}
    write_csv(str(tmp_path / "body.csv"), structured(body))
    fig = signals.plot(tmp_path / "body.csv")
    assert [ax.get_title() for ax in fig.axes] == ["vehicle.a_g", "vehicle.theta"]


def test_the_window_cuts_the_time_range(tmp_path):
    path, cols = sine_csv(tmp_path / "sine.csv")
    t = cols["time"]
    fig = signals.plot(path, ["x"], start=2.0, stop=3.5)
    (line,) = drawn_lines(fig.axes[0])
    keep = (t >= 2.0) & (t <= 3.5)
    assert np.array_equal(line.get_xdata(), t[keep])
    assert np.array_equal(line.get_ydata(), cols["x"][keep])
    assert fig.axes[0].get_xlim() == pytest.approx((2.0, 3.5))
    fig = signals.plot(path, ["x"], start=9.0)  # open end
    assert drawn_lines(fig.axes[0])[0].get_xdata()[-1] == t[-1]


def test_long_series_are_drawn_as_a_min_max_envelope_at_screen_resolution(tmp_path):
    n = 200_001
    t = np.arange(n) * 1e-4
    x = np.sin(2 * np.pi * 3.0 * t)
    x[123_457] = 4.0  # one sample: it must survive the thinning
    path = tmp_path / "long.csv"
    write_csv(str(path), structured({"time": t, "x": x}))
    fig = signals.plot(path, dpi=100)
    ax = fig.axes[0]
    assert not drawn_lines(ax)
    (band,) = ax.collections
    vertices = band.get_paths()[0].vertices
    assert vertices[:, 1].max() == 4.0 and vertices[:, 1].min() == pytest.approx(-1.0, abs=1e-6)
    bins = figures.screen_bins(fig, 0.85, 100)
    assert bins == int(10.0 * 0.85 * 100)
    assert len(vertices) < 4 * bins + 10 < n  # thinned: about a bin per pixel
    assert ax.get_xlim() == pytest.approx((0.0, t[-1]))


@pytest.mark.parametrize("suffix, magic", [("png", b"\x89PNG\r\n\x1a\n"), ("svg", b"<?xml"),
                                           ("pdf", b"%PDF-")])
def test_each_format_from_the_extension(tmp_path, capsys, suffix, magic):
    path, _ = sine_csv(tmp_path / "sine.csv", n=50)
    out = tmp_path / "figs" / f"sine.{suffix}"
    assert main(["plot", str(path), "x", "--out", str(out)]) == 0
    assert out.read_bytes()[:len(magic)] == magic
    assert capsys.readouterr().out == f"wrote {out}\n"


def test_dpi_sets_the_png_size_and_the_default_out_sits_beside_the_csv(tmp_path):
    path, _ = sine_csv(tmp_path / "sine.csv", n=50)
    assert main(["plot", str(path), "--dpi", "60"]) == 0
    png = tmp_path / "sine.plot.png"
    head = png.read_bytes()[:24]
    width, _height = struct.unpack(">II", head[16:24])
    assert width == pytest.approx(10.0 * 60, abs=2)  # 10 in wide
    assert main(["plot", str(path)]) == 0
    width150, _ = struct.unpack(">II", png.read_bytes()[16:24])
    assert width150 == pytest.approx(10.0 * 150, abs=2)  # the default 150 dpi


def test_arguments_are_results_while_they_exist_then_signals(tmp_path):
    a, _ = sine_csv(tmp_path / "a.csv")
    b, _ = sine_csv(tmp_path / "b.csv")
    assert plot_cmd.split_arguments([str(a), str(b), "x", "der(x)"]) == \
        ([str(a), str(b)], ["x", "der(x)"])
    assert plot_cmd.split_arguments([str(a), "x", str(b)]) == ([str(a)], ["x", str(b)])
    fig = signals.plot([a, b], ["x"])
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["a.csv", "b.csv"]
    assert figures.text_overlaps(fig) == []


def test_drawing_leaves_pyplot_alone(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt
    path, _ = sine_csv(tmp_path / "sine.csv", n=50)
    old = matplotlib.get_backend()
    plt.switch_backend("svg")
    try:
        monkeypatch.setattr(matplotlib, "use", lambda *a, **k: pytest.fail("matplotlib.use"))
        before = plt.get_fignums()
        signals.plot(path, out=tmp_path / "x.png")
        assert matplotlib.get_backend() == "svg" and plt.get_fignums() == before
    finally:
        monkeypatch.undo()
        plt.switch_backend(old)


# ------------------------------------------------------------------------------ errors


def test_errors_are_one_line_and_exit_2(tmp_path, capsys):
    sine, _ = sine_csv(tmp_path / "sine.csv")
    err = error_line(capsys, [str(tmp_path / "nowhere")])
    assert f"no such file or folder: {tmp_path / 'nowhere'}" in err
    assert "is a folder without timeseries.csv" in error_line(capsys, [str(tmp_path)])
    # unknown signal: "did you mean" and what the file has
    err = error_line(capsys, [str(sine), "xx"])
    assert "has no signal 'xx'; did you mean 'x'? It has: x, der(x)" in err
    err = error_line(capsys, [str(sine), "runs/passve"])
    assert "nor is it a file or folder" in err
    # window
    err = error_line(capsys, [str(sine), "--from", "3", "--to", "2"])
    assert "from 3 to 2 s is inverted" in err
    assert "from 2 to 2 s is empty" in error_line(capsys, [str(sine), "--from", "2", "--to", "2"])
    err = error_line(capsys, [str(sine), "--from", "20", "--to", "30"])
    assert "from 20 s to 30 s holds 0 samples" in err and "runs from 0 to 10 s" in err
    assert "--to must be a finite time [s] but was inf" in error_line(capsys, [str(sine), "--to",
                                                                           "inf"])
    # format and dpi
    for out in ("x.jpg", "x"):
        err = error_line(capsys, [str(sine), "--out", str(tmp_path / out)])
        assert "--out must end in .png, .svg, .pdf" in err and repr(str(tmp_path / out)) in err
    assert not (tmp_path / "x.jpg").exists()
    assert "--dpi must be between 10 and 600 but was 0" in error_line(capsys, [str(sine), "--dpi",
                                                                           "0"])


@pytest.mark.parametrize("content, message", [
    (b"", "is empty"),
    (b"\x89PNG\r\n\x1a\n\x00\x00", "is not a CSV file"),
    (b'"t","x"\n0,1\n', "its first column must be 'time'"),
    (b'"time","x"\n', "holds a header but no rows"),
    (b'"time","x"\n0,1\n0.1\n', "cannot be read as a result CSV of 2 numeric columns"),
    (b'"time","x"\n0,1\n0.1,abc\n', "cannot be read as a result CSV"),
    (b'"time","x","y"\n0,1\n0.1,2\n', "its header names 3 columns but its rows hold fewer"),
    (b'"time"\n0\n0.1\n', "holds no signal, only 'time'"),
    (b'"time","x"\n0,1\n0.1,\xff\xfe\n', "is not a CSV file (it is not text)"),
    (b'"time","x"\n0,1\n0.2,2\n0.1,3\n', "time must not decrease but goes from 0.2 to 0.1 s"),
])
def test_an_unreadable_csv_is_named(tmp_path, capsys, content, message):
    path = tmp_path / "bad.csv"
    path.write_bytes(content)
    err = error_line(capsys, [str(path)])
    assert str(path) in err and message in err


@pytest.mark.subprocess
def test_the_command_line_refuses_without_a_traceback(tmp_path):
    sine, _ = sine_csv(tmp_path / "sine.csv", n=20)
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "plot", str(sine), "--out",
                           str(tmp_path / "f.gif")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert "--out must end in .png, .svg, .pdf" in proc.stderr


def test_python_api_checks_the_same_things(tmp_path):
    path, _ = sine_csv(tmp_path / "sine.csv", n=20)
    with pytest.raises(ValueError, match="--from must be a finite time"):
        signals.plot(path, start=math.nan)
    with pytest.raises(ValueError, match="--out must end in"):
        signals.plot(path, out=tmp_path / "a.eps")
    assert signals.plot(path, out=tmp_path / "a.svg") == tmp_path / "a.svg"
    with pytest.raises(FileNotFoundError):
        signals.plot(Path(tmp_path / "none.csv"))


# ----------------------------------------------------------------- --fmu: the FMU's words
def test_fmu_gives_an_outside_csvs_units_and_descriptions(tmp_path, capsys):
    path, cols = sine_csv(tmp_path / "sine.csv")
    fmu = description_only_fmu(tmp_path / "Sine.fmu", [
        ("x", "m/s2", "Acceleration of the mass [m/s2]"),
        ("der(x)", "N.s/m", "Damping rate")])
    fig = signals.plot(path, fmus=[fmu])
    assert [ax.get_title() for ax in fig.axes] == ["Acceleration of the mass (x)",
                                                  "Damping rate (der(x))"]
    assert [ax.get_ylabel() for ax in fig.axes] == ["[m/s²]", "[N·s/m]"]
    assert figures.text_overlaps(fig) == []
    # the command: --fmu, repeatable; a CSV of instance.variable names matches by variable
    other = description_only_fmu(tmp_path / "Other.fmu", [("y", "rad/s^2", "Pitch rate")])
    csv, _ = sine_csv(tmp_path / "inst.csv", extra={"plant.y": np.zeros(1001)})
    out = tmp_path / "inst.svg"
    assert main(["plot", str(csv), "x", "plant.y", "--fmu", fmu, "--fmu", other,
                 "--out", str(out)]) == 0
    assert capsys.readouterr().out == f"wrote {out}\n"
    fig = signals.plot(csv, ["x", "plant.y"], fmus=[fmu, other])
    assert [ax.get_ylabel() for ax in fig.axes] == ["[m/s²]", "[rad/s²]"]
    assert fig.axes[1].get_title() == "Pitch rate (plant.y)"


def test_fmu_without_a_unit_for_a_signal_says_it_declares_none(tmp_path):
    path, _ = sine_csv(tmp_path / "sine.csv")
    fmu = description_only_fmu(tmp_path / "Sine.fmu", [("x", None, "A ratio")])
    fig = signals.plot(path, fmus=[fmu])
    assert fig.axes[0].get_ylabel() == "no unit declared"  # the FMU knows x, gives none
    assert fig.axes[1].get_ylabel() == "unit unknown"  # der(x): no FMU says


def test_a_bad_fmu_is_named(tmp_path, capsys):
    path, _ = sine_csv(tmp_path / "sine.csv", n=20)
    err = error_line(capsys, [str(path), "--fmu", str(tmp_path / "none.fmu")])
    assert f"--fmu {tmp_path / 'none.fmu'}: no such FMU file" in err
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    err = error_line(capsys, [str(path), "--fmu", str(bad)])
    assert f"--fmu {bad}: cannot read its modelDescription.xml" in err
