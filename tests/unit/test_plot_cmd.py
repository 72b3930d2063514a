"""``mr-cosim plot`` (cosim.cli.plot over cosim.figures.signals): run folders of short real runs and CSV files written by
fmpy.util.write_csv from values made here; what is drawn is checked against the values
(read back by fmpy's own reader for the runs), the units against the FMUs' model
descriptions, and every figure with the text-overlap check of cosim.figures.style."""
import math
import struct
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from fmpy.util import read_csv, write_csv

from cosim.figures import style as figures

from cosim.cli import plot as plot_cmd
from cosim.figures import signals
from cosim.cli.main import main

DURATION = 0.5


def _structured(columns: dict) -> np.ndarray:
    names = list(columns)
    out = np.empty(len(columns["time"]), dtype=[(n, np.float64) for n in names])
    for n in names:
        out[n] = columns[n]
    return out


def _sine_csv(path, n=1001, dt=0.01, extra=None):
    """A cross-check CSV of a 1.5 Hz sine and a cosine ramp, written by fmpy."""
    t = np.arange(n) * dt
    cols = {"time": t, "x": np.sin(2 * np.pi * 1.5 * t), "der(x)": np.cos(t) * t}
    cols.update(extra or {})
    write_csv(str(path), _structured(cols))
    return path, cols


def _lines(ax):
    return [ln for ln in ax.lines if len(ln.get_xdata())]


@pytest.fixture(scope="module")
def runs(system_ssp, tmp_path_factory):
    """Run folders of a passive and a combined run on the same road (0.5 s)."""
    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    base = tmp_path_factory.mktemp("plot_runs")
    road = generate_road("D", 40.0, duration=DURATION + 0.001, dt=0.001, seed=1)
    out = {}
    for scenario in ("passive", "combined"):
        run(system_ssp, scenario=scenario, road=road, duration=DURATION,
            out_dir=base / scenario, progress=False)
        out[scenario] = base / scenario
    return out


# ------------------------------------------------------------------------- run folders
@pytest.mark.fmu
def test_a_run_folder_is_drawn_with_units_title_and_its_values(runs, fmu_dir):
    from fmpy import read_model_description
    fig = signals.plot(runs["passive"])
    expected = read_csv(str(runs["passive"] / "timeseries.csv"))  # fmpy's reader
    md = read_model_description(str(fmu_dir / "VehiclePlant.fmu"))
    unit = {v.name: v.unit for v in md.modelVariables}
    assert [ax.get_title() for ax in fig.axes] == list(signals.BODY_SIGNALS)
    for ax, signal in zip(fig.axes, signals.BODY_SIGNALS):
        (line,) = _lines(ax)  # 501 samples: drawn as they are
        assert np.array_equal(line.get_xdata(), expected["time"])
        assert np.array_equal(line.get_ydata(), expected[signal])
        assert ax.get_ylabel() == f"[{unit[signal.split('.', 1)[1]]}]"
    assert fig.axes[0].get_ylabel() == "[m/s2]"  # the vehicle FMU's declared unit
    title = fig._suptitle.get_text()
    assert title.startswith("passive damper (1800 N·s/m): passive")
    assert "seed 1 · ISO 8608 class D road, 40 km/h · step 1 ms" in title
    assert fig.axes[-1].get_xlabel() == "time [s]"
    assert figures.text_overlaps(fig) == []


@pytest.mark.fmu
def test_overlay_of_two_runs_in_distinct_styles_with_readable_names(runs):
    fig = signals.plot([runs["passive"], runs["combined"]], ["vehicle.a_g", "vehicle.defl_FR"])
    assert len(fig.axes) == 2
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend == ["passive damper (1800 N·s/m)", "combined (skyhook + attitude)"]
    title = fig._suptitle.get_text()
    assert title.startswith("passive vs combined\n") and "seed 1" in title
    for ax, signal in zip(fig.axes, ["vehicle.a_g", "vehicle.defl_FR"]):
        lines = _lines(ax)
        assert len(lines) == 2
        looks = {(ln.get_color(), ln.get_linestyle(), ln.get_linewidth()) for ln in lines}
        assert len(looks) == 2
        for ln, scenario in zip(lines, ("passive", "combined")):
            assert np.array_equal(ln.get_ydata(),
                                  read_csv(str(runs[scenario] / "timeseries.csv"))[signal])
    assert figures.text_overlaps(fig) == []


@pytest.mark.fmu
def test_overlay_of_the_same_scenario_is_told_apart_by_folder(runs, tmp_path):
    import shutil
    other = tmp_path / "passive_again"
    shutil.copytree(runs["passive"], other)
    fig = signals.plot([runs["passive"], other], ["vehicle.a_g"])
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["passive", "passive_again"]
    lines = _lines(fig.axes[0])
    assert lines[0].get_color() != lines[1].get_color()


@pytest.mark.fmu
def test_cli_overlay_default_out_and_a_run_result_from_python(runs, capsys, system_ssp):
    assert main(["plot", str(runs["passive"]), str(runs["combined"]), "vehicle.a_g"]) == 0
    out = runs["passive"] / "plot_vs_combined.png"
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", str(runs["combined"])]) == 0
    assert (runs["combined"] / "plot.png").stat().st_size > 10_000
    # a RunResult in memory: its own units and settings
    from cosim.car.experiment import run
    result = run(system_ssp, scenario="skyhook", road=None, duration=0.2, progress=False)
    fig = signals.plot(result, ["vehicle.defl_FR"])
    assert fig.axes[0].get_ylabel() == "[m]"
    assert np.array_equal(_lines(fig.axes[0])[0].get_ydata(), result.data()["vehicle.defl_FR"])
    assert "flat road" in fig._suptitle.get_text()


# --------------------------------------------------------------------- cross-check CSV
def test_a_cross_check_csv_is_drawn_as_written(tmp_path):
    path, cols = _sine_csv(tmp_path / "sine.csv")
    assert path.read_text().startswith('"time","x","der(x)"\n')  # what fmpy writes
    fig = signals.plot(path)  # no body signals: the first columns
    assert [ax.get_title() for ax in fig.axes] == ["x", "der(x)"]
    for ax, name in zip(fig.axes, ["x", "der(x)"]):
        (line,) = _lines(ax)
        assert np.array_equal(line.get_xdata(), cols["time"])
        assert np.array_equal(line.get_ydata(), cols[name])
        assert ax.get_ylabel() == "unit unknown"
    assert fig._suptitle.get_text() == "sine.csv"
    assert figures.text_overlaps(fig) == []


def test_default_selection_takes_the_body_signals_else_the_first_four(tmp_path):
    t = np.arange(5) * 0.1
    many = {"time": t, **{f"s{k}": t * k for k in range(7)}}
    write_csv(str(tmp_path / "many.csv"), _structured(many))
    fig = signals.plot(tmp_path / "many.csv")
    assert [ax.get_title() for ax in fig.axes] == ["s0", "s1", "s2", "s3"]
    body = {"time": t, "other": t, "vehicle.theta": t, "vehicle.a_g": 2 * t}
    write_csv(str(tmp_path / "body.csv"), _structured(body))
    fig = signals.plot(tmp_path / "body.csv")
    assert [ax.get_title() for ax in fig.axes] == ["vehicle.a_g", "vehicle.theta"]


def test_the_window_cuts_the_time_range(tmp_path):
    path, cols = _sine_csv(tmp_path / "sine.csv")
    t = cols["time"]
    fig = signals.plot(path, ["x"], start=2.0, stop=3.5)
    (line,) = _lines(fig.axes[0])
    keep = (t >= 2.0) & (t <= 3.5)
    assert np.array_equal(line.get_xdata(), t[keep])
    assert np.array_equal(line.get_ydata(), cols["x"][keep])
    assert fig.axes[0].get_xlim() == pytest.approx((2.0, 3.5))
    fig = signals.plot(path, ["x"], start=9.0)  # open end
    assert _lines(fig.axes[0])[0].get_xdata()[-1] == t[-1]


def test_long_series_are_drawn_as_a_min_max_envelope_at_screen_resolution(tmp_path):
    n = 200_001
    t = np.arange(n) * 1e-4
    x = np.sin(2 * np.pi * 3.0 * t)
    x[123_457] = 4.0  # one sample: it must survive the thinning
    path = tmp_path / "long.csv"
    write_csv(str(path), _structured({"time": t, "x": x}))
    fig = signals.plot(path, dpi=100)
    ax = fig.axes[0]
    assert not _lines(ax)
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
    path, _ = _sine_csv(tmp_path / "sine.csv", n=50)
    out = tmp_path / "figs" / f"sine.{suffix}"
    assert main(["plot", str(path), "x", "--out", str(out)]) == 0
    assert out.read_bytes()[:len(magic)] == magic
    assert capsys.readouterr().out == f"wrote {out}\n"


def test_dpi_sets_the_png_size_and_the_default_out_sits_beside_the_csv(tmp_path):
    path, _ = _sine_csv(tmp_path / "sine.csv", n=50)
    assert main(["plot", str(path), "--dpi", "60"]) == 0
    png = tmp_path / "sine.plot.png"
    head = png.read_bytes()[:24]
    width, _height = struct.unpack(">II", head[16:24])
    assert width == pytest.approx(10.0 * 60, abs=2)  # 10 in wide
    assert main(["plot", str(path)]) == 0
    width150, _ = struct.unpack(">II", png.read_bytes()[16:24])
    assert width150 == pytest.approx(10.0 * 150, abs=2)  # the default 150 dpi


def test_arguments_are_results_while_they_exist_then_signals(tmp_path):
    a, _ = _sine_csv(tmp_path / "a.csv")
    b, _ = _sine_csv(tmp_path / "b.csv")
    assert plot_cmd.split_arguments([str(a), str(b), "x", "der(x)"]) == \
        ([str(a), str(b)], ["x", "der(x)"])
    assert plot_cmd.split_arguments([str(a), "x", str(b)]) == ([str(a)], ["x", str(b)])
    fig = signals.plot([a, b], ["x"])
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["a.csv", "b.csv"]
    assert figures.text_overlaps(fig) == []


def test_drawing_leaves_pyplot_alone(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt
    path, _ = _sine_csv(tmp_path / "sine.csv", n=50)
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
def _error(capsys, argv) -> str:
    """The one line on stderr of a refused command (exit 2)."""
    code = main(["plot", *argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("mr-cosim plot: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


def test_errors_are_one_line_and_exit_2(tmp_path, capsys):
    sine, _ = _sine_csv(tmp_path / "sine.csv")
    err = _error(capsys, [str(tmp_path / "nowhere")])
    assert f"no such file or folder: {tmp_path / 'nowhere'}" in err
    assert "is a folder without timeseries.csv" in _error(capsys, [str(tmp_path)])
    # unknown signal: "did you mean" and what the file has
    err = _error(capsys, [str(sine), "xx"])
    assert "has no signal 'xx'; did you mean 'x'? It has: x, der(x)" in err
    err = _error(capsys, [str(sine), "runs/passve"])
    assert "nor is it a file or folder" in err
    # window
    err = _error(capsys, [str(sine), "--from", "3", "--to", "2"])
    assert "from 3 to 2 s is inverted" in err
    assert "from 2 to 2 s is empty" in _error(capsys, [str(sine), "--from", "2", "--to", "2"])
    err = _error(capsys, [str(sine), "--from", "20", "--to", "30"])
    assert "from 20 s to 30 s holds 0 samples" in err and "runs from 0 to 10 s" in err
    assert "--to must be a finite time [s] but was inf" in _error(capsys, [str(sine), "--to",
                                                                           "inf"])
    # format and dpi
    for out in ("x.jpg", "x"):
        err = _error(capsys, [str(sine), "--out", str(tmp_path / out)])
        assert "--out must end in .png, .svg, .pdf" in err and repr(str(tmp_path / out)) in err
    assert not (tmp_path / "x.jpg").exists()
    assert "--dpi must be between 10 and 600 but was 0" in _error(capsys, [str(sine), "--dpi",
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
    err = _error(capsys, [str(path)])
    assert str(path) in err and message in err


@pytest.mark.fmu
def test_a_signal_missing_from_one_of_two_runs_names_that_run(runs, tmp_path, capsys):
    path, _ = _sine_csv(tmp_path / "sine.csv")
    err = _error(capsys, [str(runs["passive"]), str(path), "vehicle.a_g"])
    assert f"{path} has no signal 'vehicle.a_g'" in err
    err = _error(capsys, [str(runs["passive"]), str(path)])
    assert "the RESULTs share no signal" in err


@pytest.mark.subprocess
def test_the_command_line_refuses_without_a_traceback(tmp_path):
    sine, _ = _sine_csv(tmp_path / "sine.csv", n=20)
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "plot", str(sine), "--out",
                           str(tmp_path / "f.gif")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert "--out must end in .png, .svg, .pdf" in proc.stderr


def test_python_api_checks_the_same_things(tmp_path):
    path, _ = _sine_csv(tmp_path / "sine.csv", n=20)
    with pytest.raises(ValueError, match="--from must be a finite time"):
        signals.plot(path, start=math.nan)
    with pytest.raises(ValueError, match="--out must end in"):
        signals.plot(path, out=tmp_path / "a.eps")
    assert signals.plot(path, out=tmp_path / "a.svg") == tmp_path / "a.svg"
    with pytest.raises(FileNotFoundError):
        signals.plot(Path(tmp_path / "none.csv"))
