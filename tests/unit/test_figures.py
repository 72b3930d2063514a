"""The figures (cosim.figures.compare, sweep, damper_loops, run, signals, inverse, style)
rendered from small synthetic data: every figure a command writes, in each format it writes,
has no two texts that overlap and none clipped at its edge, as that format's renderer lays
them out; axis labels carry the FMUs' units typeset; series that share a panel stay apart
for colour-blind readers; the format and dpi arguments work, and pyplot's global state is
left alone."""
import struct

import matplotlib
import numpy as np
import pytest

from controller_fmu.suspension_controller import OUTPUTS as CONTROLLER_OUTPUTS
from cosim.figures import compare as compare_plots
from cosim.figures import damper_loops
from cosim.figures import inverse as inverse_plots
from cosim.figures import run as run_plots
from cosim.figures import signals
from cosim.figures import style as figures
from cosim.figures import sweep as sweep_plots
from cosim.studies.compare import CompareResult
from cosim.studies.inverse import DISCRETE, FULL, paper_targets, point_targets
from damper_fmu import physics
from plot_helpers import min_distance, on_white
from vehicle_fmu.vehicle_plant import OUTPUTS as VEHICLE_OUTPUTS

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


def _variables():
    """What the car's FMUs say of their outputs, from their own variable tables (the
    source their model descriptions are written from)."""
    out = {f"vehicle.{v.name}": signals.Variable(v.unit, v.description)
           for v in VEHICLE_OUTPUTS}
    out.update({f"controller.{v.name}": signals.Variable(v.unit, v.description)
                for v in CONTROLLER_OUTPUTS})
    return out


#: Amplitudes of a class D road run (mr-cosim run --duration 2: a_g within 2 m/s²,
#: the tyre load within 6 kN), so that the tick labels are as wide as a real run's.
RUN_AMPLITUDES = {"vehicle.a_g": 2.0, "vehicle.alpha_theta": 2.0, "vehicle.alpha_phi": 4.0,
                  "vehicle.theta": 0.008, "vehicle.phi": 0.06, "vehicle.defl_FR": 0.04,
                  "vehicle.tyre_load_dyn_FR": 6000.0}


def _run_data(duration=2.0, step=0.001, envelope=False):
    """A run's recorded signals as mr-cosim run has them: every sample (``data()``) or the
    min/max per bin (``display``, ``envelope=True``)."""
    rng = np.random.default_rng(2)
    n = int(round(duration / step)) + 1
    t = np.arange(n) * step
    data = {"time": t}
    for _, _, names in run_plots.PANELS:
        for k, name in enumerate(names):
            if name.startswith("controller.I_cmd"):
                data[name] = np.clip(np.round(rng.uniform(-0.3, 1.3, n) * 4) / 4, 0, 1)
            else:
                data[name] = RUN_AMPLITUDES[name] * np.sin(2 * np.pi * (1.3 + k) * t
                                                           + rng.uniform(0, 6))
    if envelope:
        bins = 1500
        stride = -(-n // bins)
        starts = np.arange(0, n, stride)
        out = {"time": t[starts]}
        for name, y in data.items():
            if name != "time":
                out[name] = (np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts))
        return out
    return data


def _inverse_doc(offs=(800.0,), ons=(3000.0,), lags=(0.01,), observers=(True,)):
    """An inverse study's JSON document shaped like cosim.studies.inverse's: a point per
    grid node, each target's [mean, std] per band; one node by default (a study of a
    single point, whose figure clipped its title)."""
    targets = [{"name": t["name"], "paper": t["paper"]} for t in paper_targets()]
    grid = {"c_eq_off": list(offs), "c_eq_on": list(ons), "time_constant": list(lags),
            "use_observer": list(observers), "road_mode": ["delayed"]}
    points = []
    for lag in lags:
        for obs in observers:
            for off in offs:
                for on in ons:
                    r = [[10.0 + on / 1000 - off / 500 + k, 2.0] for k in range(len(targets))]
                    points.append({"point": [lag, obs, "delayed", off, on], "full": {"r": r},
                                   "below 3 Hz": {"r": [[m + 5, sd] for m, sd in r]}})
    return {"settings": {"grid": grid, "bands": [FULL, "below 3 Hz"], "seeds": [1, 2, 3]},
            "targets": targets, "points": points}


def _plot_results():
    """Two runs' results as mr-cosim plot reads them, with their FMUs' words."""
    data = _run_data(duration=1.0)
    out = []
    for scenario in ("passive", "combined"):
        settings = {"scenario": scenario, "step": 0.001,
                    "inputs": {"seed": 1, "road_class": "D", "speed": 40 / 3.6}}
        out.append(signals.Result(scenario, scenario, data, {}, settings, None, _variables()))
    return out


def _every_figure():
    result = _compare_result()
    rows = _sweep_rows()
    study = _study()
    out = {f"compare {name}": fig
           for name, fig in compare_plots.draw_figures(result, _variables()).items()}
    out.update({
        "fig3": damper_loops.loops_figure(_loops()),
        "metric_vs_alpha": sweep_plots.metric_vs_parameter_figure(rows, "controller.alpha"),
        "boxplots": sweep_plots.boxplots_figure(rows),
        "alpha_study": sweep_plots.alpha_figure([study], rows),
        "alpha_study_two": sweep_plots.alpha_figure([study, _study()], rows),
        "signals": run_plots.run_figure(_run_data(envelope=True),
                                        "combined, ISO 8608 class D, 40 km/h, seed 1, "
                                        "step 0.001 s", _variables()),
        "signals_every_sample": run_plots.run_figure(_run_data(), "passive"),
        "plot": signals.figure(_plot_results()[:1]),
        "plot_overlay": signals.figure(_plot_results(), ["vehicle.a_g", "vehicle.defl_FR"]),
        "inverse_full_one_point": inverse_plots.band_figure(_inverse_doc(), FULL, DISCRETE,
                                                            point_targets),
        "inverse_band_one_point": inverse_plots.band_figure(_inverse_doc(), "below 3 Hz",
                                                            DISCRETE, point_targets),
        "inverse_grid": inverse_plots.band_figure(
            _inverse_doc((600.0, 800.0, 1000.0), (2000.0, 3000.0, 4000.0), (0.0, 0.01),
                         (True, False)), "below 3 Hz", DISCRETE, point_targets),
    })
    # the names the tests below use
    out["fig6"] = out["compare fig6_body_vertical"]
    out["fig7"] = out["compare fig7_pitch_angle"]
    out["right_front"] = out["compare right_front_travel_tyre_load"]
    out["fig9"] = out["compare fig9_psd"]
    return out


#: Every figure any command writes: mr-cosim compare's (and damper-loops'), sweep's and the
#: alpha study's, run's signals.png, plot's, inverse's.
EVERY = ["compare fig6_body_vertical", "compare fig7_pitch_angle", "compare fig8_roll_angle",
         "compare right_front_travel_tyre_load", "compare fig9_psd", "fig3", "metric_vs_alpha",
         "boxplots", "alpha_study", "alpha_study_two", "signals", "signals_every_sample",
         "plot", "plot_overlay", "inverse_full_one_point", "inverse_band_one_point",
         "inverse_grid"]


@pytest.fixture(scope="module")
def every_figure():
    return _every_figure()


#: The formats the commands write: PNG in the fast lane, the vector ones in the full suite.
FORMATS = ["png", pytest.param("svg", marks=pytest.mark.slow),
           pytest.param("pdf", marks=pytest.mark.slow)]


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("name", EVERY)
def test_no_two_texts_overlap_and_none_is_clipped(every_figure, name, fmt):
    assert figures.text_overlaps(every_figure[name], format=fmt) == []


@pytest.mark.parametrize("fmt", FORMATS)
def test_the_overlap_check_finds_what_the_issue_saw(fmt):
    # signals.png: a y label taller than its panel runs into the next panel's; a figure of
    # one inverse point: a title wider than the figure is clipped at both ends
    fig = figures.new_figure(10.0, 3.0)
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.set_ylabel("pitch / roll acceleration [rad/s^2]", fontsize=8)
    bottom.set_ylabel("right front: suspension deflection [m]", fontsize=8)
    assert ("axes 0 y label", "axes 1 y label") in figures.text_overlaps(fig, format=fmt)
    fig = figures.new_figure(2.9, 3.0)
    fig.subplots()
    fig.suptitle("An exploration, below 3 Hz: reduction against passive [%], mean over 3 "
                 "seeds ± std shaded; the paper's value dashed", fontsize=8)
    assert ("suptitle", "figure edge") in figures.text_overlaps(fig, format=fmt)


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


@pytest.mark.parametrize("unit, typeset", [
    # SI Brochure (9th ed., 2019) 5.4.3 and 5.4.6: exponents raised, the product of units
    # with a middle dot (or a space), the quotient with a solidus
    ("m/s2", "m/s²"), ("m/s^2", "m/s²"), ("m/s**2", "m/s²"), ("rad/s2", "rad/s²"),
    ("rad/s^2", "rad/s²"), ("N*s/m", "N·s/m"), ("N.s/m", "N·s/m"), ("N s/m", "N·s/m"),
    ("N·s/m", "N·s/m"), ("(m/s^2)^2/Hz", "(m/s²)²/Hz"), ("(rad/s2)2/Hz", "(rad/s²)²/Hz"),
    ("kg.m2", "kg·m²"), ("s-1", "s⁻¹"), ("m^-1", "m⁻¹"), ("m", "m"), ("1/s", "1/s"),
    ("Hz", "Hz"), ("", ""), (None, ""),
])
def test_units_are_typeset(unit, typeset):
    assert figures.unit_text(unit) == typeset


def test_axis_labels():
    assert figures.axis_label("a_g", "m/s2") == "a_g [m/s²]"
    assert figures.axis_label("", "N*s/m") == "[N·s/m]"
    assert figures.axis_label("ratio", "") == "ratio [1]"  # a number, no unit
    assert figures.axis_label("", None) == "unit unknown"
    assert figures.plain_description("Body heave acceleration [m/s2]") == \
        "Body heave acceleration"


def _described(name):
    """The description the car's FMU source gives ``name`` (vehicle.X, controller.X)."""
    element, var = name.split(".", 1)
    table = VEHICLE_OUTPUTS if element == "vehicle" else CONTROLLER_OUTPUTS
    return next(v.description for v in table if v.name == var)


def test_signals_png_says_the_fmus_descriptions_and_units(every_figure):
    fig = every_figure["signals"]
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    assert titles == [_described("vehicle.a_g"), "body pitch and roll acceleration",
                      "body pitch and roll angle", _described("vehicle.defl_FR"),
                      _described("vehicle.tyre_load_dyn_FR"), "commanded coil current"]
    assert titles[0] == "Body heave acceleration at the centre of gravity"
    assert [ax.get_ylabel() for ax in fig.axes] == [
        "a_g [m/s²]", "[rad/s²]", "[rad]", "defl_FR [m]", "tyre_load_dyn_FR [N]", "[A]"]
    legend = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert legend == [f"{_described('vehicle.alpha_theta')} (alpha_theta)",
                      f"{_described('vehicle.alpha_phi')} (alpha_phi)"]
    assert fig.axes[-1].get_xlabel() == "time [s]"
    # without the FMUs: the panels' quantities, the units still typeset
    plain = every_figure["signals_every_sample"]
    assert plain.axes[0].get_title(loc="left") == "body heave acceleration"
    assert plain.axes[0].get_ylabel() == "a_g [m/s²]"


def test_compare_takes_the_units_the_fmus_declare(every_figure):
    fig6 = every_figure["compare fig6_body_vertical"]
    assert fig6.axes[0].get_ylabel() == "(a) heave acceleration [m/s²]"
    assert [ax.get_ylabel() for ax in every_figure["fig9"].axes[:3]] == \
        ["PSD [(m/s²)²/Hz]", "PSD [(rad/s²)²/Hz]", "PSD [(rad/s²)²/Hz]"]
    # a unit of another FMU is the one drawn
    other = {"vehicle.a_g": signals.Variable("g", "heave acceleration in g")}
    drawn = compare_plots.draw_figures(_compare_result(duration=1.0), other)
    assert drawn["fig6_body_vertical"].axes[0].get_ylabel() == "(a) heave acceleration [g]"
    assert drawn["fig9_psd"].axes[0].get_ylabel() == "PSD [(g)²/Hz]"


def _lines(ax):
    return [ln for ln in ax.lines if len(ln.get_xdata()) > 2]


#: The smallest colour difference (CIE76 ΔE*ab) of two series in one panel, for normal
#: vision and the three dichromacies: about 2.3 is just noticeable, 10 is told apart at a
#: glance (the old alpha study's two pale blues: 2.4).
APART = 10.0


def test_series_that_share_a_panel_stay_apart_for_colour_blind_readers(every_figure):
    from matplotlib.colors import to_rgba
    for name in ("signals", "signals_every_sample"):
        for ax in every_figure[name].axes:
            artists = _lines(ax) + list(ax.collections)
            if len(artists) < 2:
                continue
            colours = [on_white(a.get_color() if hasattr(a, "get_ydata") else
                                to_rgba(a.get_edgecolor()[0])) for a in artists]
            assert min_distance(colours)[0] > APART, (name, ax.get_title(loc="left"))
            styles = [a.get_linestyle() if hasattr(a, "get_ydata") else
                      str(a.get_linestyle()[0]) for a in artists]
            assert len(set(styles)) == len(styles)  # apart in grey print too
    zoom = every_figure["fig6"].axes[1]  # compare: every controller's samples as lines
    assert min_distance([on_white(ln.get_color()) for ln in _lines(zoom)])[0] > APART
    for ax in every_figure["plot_overlay"].axes:
        assert min_distance([on_white(ln.get_color()) for ln in _lines(ax)])[0] > APART


def test_the_alpha_studys_shaded_areas_are_apart(every_figure):
    # the spread over the seeds and the optimum's interval used to be two pale blues
    for ax in every_figure["alpha_study"].axes:
        shades = [c.get_facecolor()[0] for c in ax.collections] + \
            [p.get_facecolor() for p in ax.patches]
        assert len(shades) == 2
        distance, vision, _, _ = min_distance([on_white(c) for c in shades])
        assert distance > APART, vision
        assert any(p.get_hatch() for p in ax.patches)  # the interval hatched as well
    for ax in every_figure["alpha_study_two"].axes:  # two studies: four lines apart
        colours = [on_white(ln.get_color()) for ln in ax.lines if len(ln.get_xdata()) > 2]
        assert len(colours) == 2 and min_distance(colours)[0] > APART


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
    inverse = inverse_plots.write_figures(_inverse_doc(), tmp_path / "inverse", DISCRETE, FULL,
                                          point_targets, format=fmt, dpi=80)
    assert {p.name for p in inverse.values()} == {f"inverse_full.{fmt}", f"inverse_band.{fmt}"}
    paths.update(inverse)
    paths["signals"] = run_plots.plot_run(_run_data(envelope=True), tmp_path / f"signals.{fmt}",
                                          dpi=80, variables=_variables())
    assert loops["figure"] == loops[fmt] and loops["csv"].exists()
    for path in paths.values():
        assert path.suffix == "." + fmt and path.read_bytes()[:len(magic)] == magic


@pytest.mark.parametrize("fmt", FORMATS)
def test_the_same_run_gives_the_same_figure_bytes(tmp_path, fmt):
    # signals.svg used to carry the date it was written
    a = run_plots.plot_run(_run_data(envelope=True), tmp_path / f"a.{fmt}", dpi=60)
    b = run_plots.plot_run(_run_data(envelope=True), tmp_path / f"b.{fmt}", dpi=60)
    assert a.read_bytes() == b.read_bytes()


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


def test_unknown_controllers_differ_from_each_other_and_from_the_named_ones():
    named = [on_white(s["color"]) for s in figures.CONTROLLER_STYLES.values()]
    assert min_distance(named)[0] > APART
    unknown = [figures.controller_style(f"law{k}", k) for k in range(4)]
    assert len({(s["color"], s["linestyle"]) for s in unknown}) == 4
    assert min_distance(named + [on_white(s["color"]) for s in unknown[:2]])[0] > APART
