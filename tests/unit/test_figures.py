"""The figures (cosim.figures.compare, cosim.figures.sweep, cosim.figures.damper_loops, cosim.figures.style)
rendered from small synthetic data: no two texts overlap as matplotlib lays them out, the
format and dpi arguments work, and pyplot's global state is left alone."""
import struct

import matplotlib
import numpy as np
import pytest

from cosim.figures import compare as compare_plots
from cosim.figures import damper_loops
from cosim.figures import style as figures
from cosim.figures import sweep as sweep_plots
from cosim.studies.compare import CompareResult
from damper_fmu import physics

CONTROLLERS = ("passive", "skyhook", "combined")
EXAMPLE = ("vehicle.a_g", "vehicle.z_g", "vehicle.theta", "vehicle.phi", "vehicle.alpha_theta",
           "vehicle.alpha_phi", "vehicle.defl_FR", "vehicle.tyre_load_dyn_FR")


def _compare_result(duration=6.0, step=0.001, seeds=(1, 2)) -> CompareResult:
    """A CompareResult shaped like compare()'s: a smooth road response per controller
    (long enough to be drawn as an envelope), Welch-like PSDs, the settings."""
    rng = np.random.default_rng(0)
    n = int(round(duration / step)) + 1
    t = np.arange(n) * step
    kernel = np.exp(-np.arange(200) / 40.0)
    base = {s: np.convolve(rng.normal(size=n), kernel, mode="same") / 10 for s in EXAMPLE}
    scale = {"passive": 1.0, "skyhook": 0.82, "combined": 0.8}
    units = {"vehicle.z_g": 0.02, "vehicle.theta": 0.01, "vehicle.phi": 0.01,
             "vehicle.defl_FR": 0.02, "vehicle.tyre_load_dyn_FR": 1500.0}
    example = {c: {"time": t, **{s: k * units.get(s, 1.0) * (v + 0.05 * rng.normal(size=n))
                                 for s, v in base.items()}}
               for c, k in scale.items()}
    f = np.arange(0, 500.0, 1 / 16.384)
    psd = {c: {s: (f, k * 1e-2 / (1 + (f / 1.4) ** 4) + 1e-6 * k)
               for s in ("vehicle.a_g", "vehicle.alpha_theta", "vehicle.alpha_phi")}
           for c, k in scale.items()}
    settings = {"duration": duration, "step": step, "road_class": "D", "speed_kmh": 40.0,
                "road_mode": "delayed", "algorithm": "gauss-seidel", "parameters": {},
                "system": "synthetic"}
    return CompareResult(tuple(seeds), settings, {c: [{}] for c in scale}, psd, example, {})


def _sweep_rows(n_seeds=4):
    rng = np.random.default_rng(1)
    rows = []
    for scenario, k in zip(CONTROLLERS, (1.0, 0.8, 0.78)):
        for seed in range(1, n_seeds + 1):
            for alpha in (0.25, 0.5, 0.75, 1.0):
                m = k * (0.8 + 0.2 * (alpha - 0.6) ** 2) + rng.normal(0, 0.02)
                rows.append({"status": "ok", "scenario": scenario, "seed": seed,
                             "controller.alpha": alpha, "road_class": "D", "speed_kmh": 40.0,
                             "step": 0.001, "body_acc_rms": m, "pitch_acc_rms": 0.6 * m,
                             "roll_acc_rms": 1.5 * m, "tyre_load_rms": 900 * m})
    rows.append({"status": "failed", "scenario": "combined", "seed": 1, "controller.alpha": 0.5})
    return rows


def _study():
    """An alpha study shaped like cosim.studies.sweep.alpha_study's result."""
    alphas = [0.25, 0.5, 0.75, 1.0]
    mean = [0.632, 0.624, 0.631, 0.645]
    return {"metric": "body_acc_rms", "scenario": "combined", "seeds": [1, 2, 3, 4],
            "alphas": alphas, "mean": mean, "std": [0.01, 0.03, 0.006, 0.014],
            "best_alpha": 0.5, "ci95": [0.25, 0.75],
            "paired_diff_mean": [m - mean[1] for m in mean],
            "paired_diff_se": [0.015, 0.0, 0.013, 0.013]}


def _loops():
    return {i: damper_loops.harmonic_loop(physics.DamperParams(), i, samples=401)
            for i in (0.0, 0.25, 0.5, 0.75, 1.0)}


def _every_figure():
    result = _compare_result()
    rows = _sweep_rows()
    study = _study()
    out = {
        "fig6": compare_plots.time_history_figure(
            result, ["vehicle.a_g", "vehicle.z_g"],
            ["(a) heave acceleration [m/s²]", "(b) heave displacement [m]"],
            "Fig. 6: body centre, vertical"),
        "fig7": compare_plots.time_history_figure(result, ["vehicle.theta"],
                                                  ["pitch angle [rad]"], "Fig. 7: pitch angle"),
        "right_front": compare_plots.time_history_figure(
            result, ["vehicle.defl_FR", "vehicle.tyre_load_dyn_FR"],
            ["suspension travel [m]", "dynamic tyre load [N]"],
            "Sec. V.B: right front suspension travel and dynamic tyre load"),
        "fig9": compare_plots.psd_figure(result),
        "fig3": damper_loops.loops_figure(_loops()),
        "metric_vs_alpha": sweep_plots.metric_vs_parameter_figure(rows, "controller.alpha"),
        "boxplots": sweep_plots.boxplots_figure(rows),
        "alpha_study": sweep_plots.alpha_figure([study], rows),
    }
    return out


@pytest.fixture(scope="module")
def every_figure():
    return _every_figure()


@pytest.mark.parametrize("name", ["fig6", "fig7", "right_front", "fig9", "fig3",
                                  "metric_vs_alpha", "boxplots", "alpha_study"])
def test_no_two_texts_overlap(every_figure, name):
    assert figures.text_overlaps(every_figure[name]) == []


def test_the_overlap_check_finds_overlaps():
    # the check itself: crowded tick labels and a label over a title are found
    fig = figures.new_figure(2.0, 2.0)
    ax = fig.subplots()
    ax.set_xticks(np.arange(0, 1.0001, 0.02))
    ax.set_xticklabels([f"{x:.2f}" for x in np.arange(0, 1.0001, 0.02)])
    found = figures.text_overlaps(fig)
    assert any("x tick" in a and "x tick" in b for a, b in found)
    fig = figures.new_figure(4.0, 3.0)
    ax = fig.subplots()
    ax.set_title("a title")
    ax.text(0.5, 1.03, "a text on the title", transform=ax.transAxes, ha="center")
    assert ("axes 0 title", "axes 0 text") in figures.text_overlaps(fig)


def _axes_boxes(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    return renderer, [ax.get_window_extent(renderer) for ax in fig.axes]


def _overlap(a, b):
    return min(a.x1, b.x1) > max(a.x0, b.x0) and min(a.y1, b.y1) > max(a.y0, b.y0)


@pytest.mark.parametrize("name", ["fig3", "fig6", "fig9", "metric_vs_alpha", "boxplots"])
def test_legends_cover_no_data(every_figure, name):
    # the damper loops' legend used to sit on the 0 A loop: every legend is outside the axes
    fig = every_figure[name]
    renderer, boxes = _axes_boxes(fig)
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    assert legends
    for leg in legends:
        lb = leg.get_window_extent(renderer)
        assert not any(_overlap(lb, ab) for ab in boxes)


def test_damper_loop_tick_labels_are_apart_and_the_legend_names_the_currents(every_figure):
    fig = every_figure["fig3"]
    renderer, _ = _axes_boxes(fig)
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        labels = [t.label1 for t in ax.xaxis.get_major_ticks()
                  if lo <= t.get_loc() <= hi and t.label1.get_text()]
        extents = sorted((lab.get_window_extent(renderer) for lab in labels),
                         key=lambda b: b.x0)
        assert len(extents) >= 4
        assert all(b.x0 - a.x1 > 2.0 for a, b in zip(extents, extents[1:]))  # > 2 px apart
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert texts == ["I = 0.00 A", "I = 0.25 A", "I = 0.50 A", "I = 0.75 A", "I = 1.00 A"]


def test_titles_name_seed_road_and_step(every_figure):
    for name in ("fig6", "fig7", "right_front"):
        title = every_figure[name]._suptitle.get_text()
        assert "seed 1" in title and "ISO 8608 class D road, 40 km/h" in title
        assert "step 1 ms" in title
    assert "seeds 1-2" in every_figure["fig9"]._suptitle.get_text()
    for name in ("metric_vs_alpha", "boxplots", "alpha_study"):
        title = every_figure[name]._suptitle.get_text()
        assert "seeds 1-4" in title and "class D" in title and "step 1 ms" in title


def test_every_controller_is_drawn_in_its_own_style(every_figure):
    fig = every_figure["fig6"]
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[:3] == [figures.label(c) for c in CONTROLLERS]
    zoom = fig.axes[1]  # the first row's zoom window: every sample as a line
    styles = {(ln.get_color(), ln.get_linestyle(), ln.get_linewidth()) for ln in zoom.lines}
    assert len(styles) == 3
    # the combined - skyhook difference has its own panel
    assert any("comb. − sky." in ax.get_ylabel() for ax in fig.axes)


def test_psd_figure_is_log_to_25_hz_with_units_and_the_papers_view(every_figure):
    fig = every_figure["fig9"]
    top = [ax for ax in fig.axes if ax.get_xscale() == "log"]
    bottom = [ax for ax in fig.axes if ax.get_xscale() == "linear"]
    assert len(top) == 3 and len(bottom) == 3
    for ax in top:
        assert ax.get_yscale() == "log" and ax.get_xlim()[1] == pytest.approx(25.0)
        assert ax.get_xlabel() == "frequency [Hz]" and ax.get_ylabel().startswith("PSD [(")
    for ax in bottom:
        assert ax.get_xlim() == pytest.approx((0.0, 5.0))
    assert "Welch, 0.061 Hz bins" in fig._suptitle.get_text()


def test_long_series_are_drawn_as_envelopes_at_screen_resolution():
    t = np.arange(20001) * 0.001
    y = np.sin(2 * np.pi * 3 * t)
    y[12345] = 7.0  # a one-sample spike must survive the thinning
    tb, lo, hi = figures.envelope(t, y, 1000)
    assert len(tb) <= 1001 and hi.max() == 7.0 and lo.min() == pytest.approx(-1.0, abs=1e-3)
    short = figures.envelope(t[:500], y[:500], 1000)
    assert np.array_equal(short[1], short[2])  # short: drawn as it is
    ready = figures.envelope(t[:3], (np.zeros(3), np.ones(3)), 1000)  # EnvelopeObserver data
    assert np.array_equal(ready[2], np.ones(3))


def _png_size(path):
    with open(path, "rb") as fh:
        head = fh.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


@pytest.mark.slow  # draws every figure of compare, sweep and damper-loops, in each format
@pytest.mark.parametrize("fmt, magic", [("svg", b"<?xml"), ("pdf", b"%PDF"), ("png", b"\x89PNG")])
def test_every_writer_takes_format(tmp_path, fmt, magic):
    result = _compare_result()
    paths = compare_plots.write_figures(result, tmp_path / "compare", format=fmt, dpi=80)
    assert set(paths) == {"fig6_body_vertical", "fig7_pitch_angle", "fig8_roll_angle",
                          "right_front_travel_tyre_load", "fig9_psd", "fig3_damper_loops"}
    rows = _sweep_rows()
    paths.update(sweep_plots.write_plots(rows, ["controller.alpha", "seed"], tmp_path / "sweep",
                                         format=fmt, dpi=80))
    paths["alpha"] = sweep_plots.alpha_plot([_study()],
                                            tmp_path / "sweep" / "alpha_study.png", format=fmt,
                                            dpi=80)
    loops = damper_loops.write_loops(tmp_path / "loops", format=fmt, dpi=80)
    paths["loops"] = loops[fmt]
    assert loops["figure"] == loops[fmt] and loops["csv"].exists()
    for path in paths.values():
        assert path.suffix == "." + fmt and path.read_bytes()[:len(magic)] == magic


def test_dpi_sets_the_png_resolution(tmp_path):
    a = damper_loops.write_loops(tmp_path / "a", dpi=60)["png"]
    b = damper_loops.write_loops(tmp_path / "b")["png"]  # default 150 dpi
    (wa, ha), (wb, hb) = _png_size(a), _png_size(b)
    assert wb == pytest.approx(wa * 150 / 60, rel=0.02) and hb == pytest.approx(ha * 2.5, rel=0.02)
    rows = _sweep_rows()
    p = sweep_plots.boxplots_by_scenario(rows, tmp_path / "box.png", dpi=50)
    assert _png_size(p)[0] == pytest.approx(12.0 * 50, rel=0.02)  # 12 in wide at 50 dpi


@pytest.mark.slow  # draws every figure of compare, sweep and damper-loops
def test_old_call_signatures_still_work(tmp_path):
    # the callers' forms: compare.write_report, sweep.run_sweep, sweep.write_alpha_report,
    # cli damper-loops
    paths = compare_plots.write_figures(_compare_result(), tmp_path)
    assert all(p.suffix == ".png" and p.stat().st_size > 10_000 for p in paths.values())
    assert damper_loops.write_loops(tmp_path, amplitude=0.004, frequency=4.0)["png"].exists()
    rows = _sweep_rows()
    assert sweep_plots.write_plots(rows, ["controller.alpha"], tmp_path)["plot_boxplots"] == \
        tmp_path / "boxplots_by_scenario.png"
    assert sweep_plots.alpha_plot([_study()], tmp_path / "alpha_study.png") == \
        tmp_path / "alpha_study.png"


def test_bad_format_and_dpi_are_refused(tmp_path):
    with pytest.raises(ValueError, match="format must be one of png, svg, pdf but was 'jpg'"):
        damper_loops.write_loops(tmp_path, format="jpg")
    with pytest.raises(ValueError, match="dpi must be > 0 but was 0"):
        figures.save(figures.new_figure(2, 2), tmp_path / "x", dpi=0)


@pytest.mark.slow  # draws every figure of compare, sweep and damper-loops
def test_drawing_leaves_pyplot_alone(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    def refuse(*args, **kwargs):
        raise AssertionError("matplotlib.use called while drawing")

    old = matplotlib.get_backend()
    plt.switch_backend("svg")  # as a notebook's own backend would be
    try:
        monkeypatch.setattr(matplotlib, "use", refuse)
        figures_before = plt.get_fignums()
        compare_plots.write_figures(_compare_result(), tmp_path, format="png", dpi=50)
        rows = _sweep_rows()
        sweep_plots.write_plots(rows, ["controller.alpha"], tmp_path, dpi=50)
        sweep_plots.alpha_plot([_study()], tmp_path / "a.png", dpi=50)
        _every_figure()
        assert matplotlib.get_backend() == "svg"
        assert plt.get_fignums() == figures_before  # no pyplot figure was opened
    finally:
        monkeypatch.undo()
        plt.switch_backend(old)
