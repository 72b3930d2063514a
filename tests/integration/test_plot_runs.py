"""``mr-cosim plot`` (cosim.cli.plot over cosim.figures.signals) on run folders of short real
runs of the built FMUs: what is drawn against the values (read back by fmpy's own reader),
the units against the FMUs' model descriptions, every figure with the text-overlap check of
cosim.figures.style."""
import numpy as np
import pytest
from fmpy.util import read_csv

from cosim.figures import signals
from cosim.figures import style as figures
from cosim.cli.main import main
from plot_helpers import drawn_lines, error_line, sine_csv

DURATION = 0.5
#: The units the vehicle FMU declares, as they are typeset (SI Brochure 5.4.3).
TYPESET = {"m/s2": "m/s²", "rad/s2": "rad/s²", "m": "m", "rad": "rad"}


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


@pytest.mark.fmu
def test_a_run_folder_is_drawn_with_units_title_and_its_values(runs, fmu_dir):
    from fmpy import read_model_description
    fig = signals.plot(runs["passive"])
    expected = read_csv(str(runs["passive"] / "timeseries.csv"))  # fmpy's reader
    md = read_model_description(str(fmu_dir / "VehiclePlant.fmu"))
    unit = {v.name: v.unit for v in md.modelVariables}
    # the model description's words, without the "[unit]" the build appends to them
    words = {v.name: v.description.rsplit(" [", 1)[0] for v in md.modelVariables}
    assert [ax.get_title() for ax in fig.axes] == [
        f"{words[s.split('.', 1)[1]]} ({s})" for s in signals.BODY_SIGNALS]
    assert fig.axes[0].get_title() == \
        "Body heave acceleration at the centre of gravity (vehicle.a_g)"
    for ax, signal in zip(fig.axes, signals.BODY_SIGNALS):
        (line,) = drawn_lines(ax)  # 501 samples: drawn as they are
        assert np.array_equal(line.get_xdata(), expected["time"])
        assert np.array_equal(line.get_ydata(), expected[signal])
        assert ax.get_ylabel() == "[" + TYPESET[unit[signal.split('.', 1)[1]]] + "]"
    assert fig.axes[0].get_ylabel() == "[m/s²]"  # the vehicle FMU's m/s2, typeset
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
        lines = drawn_lines(ax)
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
    lines = drawn_lines(fig.axes[0])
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
    assert fig.axes[0].get_title().endswith(" suspension deflection z_s - z_us, positive in "
                                            "extension (vehicle.defl_FR)")
    assert np.array_equal(drawn_lines(fig.axes[0])[0].get_ydata(), result.data()["vehicle.defl_FR"])
    assert "flat road" in fig._suptitle.get_text()


@pytest.mark.fmu
def test_a_signal_missing_from_one_of_two_runs_names_that_run(runs, tmp_path, capsys):
    path, _ = sine_csv(tmp_path / "sine.csv")
    err = error_line(capsys, [str(runs["passive"]), str(path), "vehicle.a_g"])
    assert f"{path} has no signal 'vehicle.a_g'" in err
    err = error_line(capsys, [str(runs["passive"]), str(path)])
    assert "the RESULTs share no signal" in err


@pytest.mark.fmu
@pytest.mark.parametrize("fmt", ["png", "svg", "pdf"])
def test_signals_figure_of_a_run_reads_the_fmus_and_no_text_overlaps(system_ssp, fmu_dir, fmt,
                                                                     tmp_path, capsys):
    """mr-cosim run's signals.png (and .svg, .pdf) of a real run: the issue saw the y labels
    of panels 1-2 and 4-5 overlap; each panel is titled by the FMU's words."""
    from fmpy import read_model_description

    from cosim.figures.run import run_figure
    out = tmp_path / "run"
    assert main(["run", "--system", str(system_ssp), "--scenario", "combined", "--duration",
                 "0.5", "--format", fmt, "--out", str(out)]) == 0
    capsys.readouterr()
    assert (out / f"signals.{fmt}").stat().st_size > 10_000
    md = read_model_description(str(fmu_dir / "VehiclePlant.fmu"))
    words = {v.name: v.description.rsplit(" [", 1)[0] for v in md.modelVariables}
    data = read_csv(str(out / "timeseries.csv"))
    fig = run_figure({n: data[n] for n in data.dtype.names}, "combined",
                     signals.system_variables(str(system_ssp)))
    assert fig.axes[0].get_title(loc="left") == words["a_g"]
    assert fig.axes[0].get_ylabel() == "a_g [m/s²]"
    assert fig.axes[1].get_ylabel() == "[rad/s²]"
    assert figures.text_overlaps(fig, format=fmt) == []



@pytest.mark.fmu
def test_an_fmpy_result_csv_gets_its_units_and_words_from_fmu(fmu_dir, tmp_path, capsys):
    """The issue: on an fmpy CSV the axes said 'unit unknown'. fmpy simulates the vehicle
    FMU alone and writes its CSV (bare variable names); --fmu names the FMU."""
    from fmpy import read_model_description, simulate_fmu
    from fmpy.util import write_csv
    fmu = fmu_dir / "VehiclePlant.fmu"
    result = simulate_fmu(str(fmu), stop_time=0.05, step_size=0.001,
                          output=["a_g", "alpha_theta", "defl_FR"])
    csv = tmp_path / "vehicle.csv"
    write_csv(str(csv), result)
    assert signals.plot(csv, ["a_g"]).axes[0].get_ylabel() == "unit unknown"  # no FMU named
    out = tmp_path / "vehicle.png"
    assert main(["plot", str(csv), "a_g", "alpha_theta", "defl_FR", "--fmu", str(fmu),
                 "--out", str(out)]) == 0
    assert capsys.readouterr().out == f"wrote {out}\n"
    fig = signals.plot(csv, ["a_g", "alpha_theta", "defl_FR"], fmus=[fmu])
    md = read_model_description(str(fmu))
    words = {v.name: v.description.rsplit(" [", 1)[0] for v in md.modelVariables}
    assert [ax.get_title() for ax in fig.axes] == [f"{words[n]} ({n})" for n in
                                                  ("a_g", "alpha_theta", "defl_FR")]
    assert [ax.get_ylabel() for ax in fig.axes] == ["[m/s²]", "[rad/s²]", "[m]"]
    assert figures.text_overlaps(fig) == []
