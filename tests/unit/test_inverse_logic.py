"""The inverse study's own logic (cosim.studies.inverse) and the band metric (cosim.car.metrics.band_rms)
against hand-worked and analytic values; no FMU runs."""
import math

import numpy as np
import pytest

from cosim.studies import inverse, inverse_report
from cosim.errors import UsageError
from cosim.car.metrics import band_metric_name, band_rms


# ------------------------------------------------------------------- the fit decision
def test_within_spread_is_the_paper_inside_mean_plus_minus_one_std():
    assert inverse.within_spread(20.0, 3.0, 22.5)
    assert inverse.within_spread(20.0, 3.0, 23.0)  # on the edge: inside
    assert inverse.within_spread(20.0, 3.0, 17.0)
    assert not inverse.within_spread(20.0, 3.0, 23.01)
    assert not inverse.within_spread(-5.9, 2.1, 19.85)  # the shipped skyhook body figure
    assert not inverse.within_spread(math.nan, 3.0, 20.0)
    assert not inverse.within_spread(20.0, math.nan, 20.0)


def test_spread_score_is_the_distance_in_standard_deviations():
    assert inverse.spread_score(20.0, 4.0, 26.0) == pytest.approx(1.5)
    assert inverse.spread_score(20.0, 4.0, 14.0) == pytest.approx(1.5)
    assert inverse.spread_score(20.0, 0.0, 20.0) == 0.0
    assert inverse.spread_score(20.0, 0.0, 21.0) == math.inf


def test_reduction_is_paired_by_seed_with_the_sample_std():
    # reductions 100 (1 - 0.8 / 1.0) = 20 and 100 (1 - 1.8 / 2.0) = 10: mean 15, and the
    # sample std sqrt((5^2 + 5^2) / 1) = 7.0711
    mean, std = inverse.reduction_stats([0.8, 1.8], [1.0, 2.0])
    assert mean == pytest.approx(15.0)
    assert std == pytest.approx(math.sqrt(50.0))
    assert inverse.reduction_stats([0.5], [1.0]) == (50.0, 0.0)
    with pytest.raises(ValueError):
        inverse.reduction_stats([0.5, 0.6], [1.0])


def test_the_targets_are_the_papers_table():
    # Sec. V.A of the paper: skyhook 19.85, 33.93, 13.22 %; combined 22.21, 37.01, 15.61 %;
    # Sec. V.B: the combined controller's right front tyre load 21 % worse
    got = {t["name"]: t["paper"] for t in inverse.paper_targets()}
    assert got == {"skyhook body_acc_rms": 19.85, "skyhook pitch_acc_rms": 33.93,
                   "skyhook roll_acc_rms": 13.22, "combined body_acc_rms": 22.21,
                   "combined pitch_acc_rms": 37.01, "combined roll_acc_rms": 15.61,
                   "combined tyre_load_rms": -21.0}


def _cfg(**kw):
    base = dict(c_eq_off=(600.0,), c_eq_on=(2700.0,), time_constant=(0.0,),
                use_observer=(True, False), road_mode=("delayed",), seeds=(1, 2))
    return inverse.StudyConfig(**{**base, **kw})


def _metrics(point, seeds, passive, reductions):
    """Run metrics whose reductions against a passive value of 1.0 (every metric) are
    ``reductions[target name]`` on seed 1 and 2 [%]."""
    out = {}
    for i, s in enumerate(seeds):
        out[point, "passive", s] = {}
        for c in ("skyhook", "combined"):
            out[point, c, s] = {}
        for t in inverse.paper_targets():
            for name in (t["metric"], band_metric_name(t["metric"], 3.0)):
                out[point, "passive", s][name] = passive
                r = reductions.get(t["name"], (0.0, 0.0))[i]
                out[point, t["controller"], s][name] = passive * (1 - r / 100)
    return out


def test_judge_fits_a_target_when_the_paper_is_within_the_spread():
    cfg = _cfg()
    point = (0.0, True, "delayed", 600.0, 2700.0)
    # skyhook body: 22 and 18 % -> 20 ± 2.83: the paper's 19.85 is inside; skyhook pitch:
    # 10 and 12 % -> 11 ± 1.41: 33.93 is 16.2 std away
    m = _metrics(point, cfg.seeds, 2.0, {"skyhook body_acc_rms": (22.0, 18.0),
                                          "skyhook pitch_acc_rms": (10.0, 12.0)})
    j = inverse.judge(cfg, point, m)
    assert set(j) == {"full", "0-3 Hz"}
    full = j["full"]
    assert full["targets"]["skyhook body_acc_rms"] == pytest.approx([20.0, math.sqrt(8)])
    assert "skyhook body_acc_rms" in full["fits"]
    assert "skyhook pitch_acc_rms" not in full["fits"]
    # the other targets: 0 ± 0 against a nonzero paper value -> score inf
    assert full["score"] == math.inf


def _judged(fits_a: bool):
    """Two points, one per use_observer value, whose every target is 'fit' or not."""
    def band(fit):
        targets = {t["name"]: [t["paper"] + (0.5 if fit else 5.0), 1.0]
                   for t in inverse.paper_targets()}
        fits = [n for n in targets if fit]
        return {"targets": targets, "fits": fits, "score": 0.5 if fit else 5.0}
    a = (0.0, True, "delayed", 600.0, 2700.0)
    b = (0.0, False, "delayed", 600.0, 2700.0)
    return {a: {"full": band(fits_a), "0-3 Hz": band(False)},
            b: {"full": band(False), "0-3 Hz": band(False)}}


def test_the_statement_says_which_assumptions_fit_and_which_cannot():
    cfg = _cfg()
    judged = _judged(fits_a=True)
    found = inverse.analyse(cfg, judged)
    by = {(a["name"], a["value"]): a for a in found["assumptions"]}
    assert by["use_observer", True]["n_fit"] == 1  # the observer, whole band
    assert by["use_observer", False]["n_fit"] == 0
    assert by["band", "0-3 Hz"]["n_fit"] == 0
    doc = {"targets": inverse.paper_targets(), **found}
    text = inverse_report.statement_markdown(doc)
    assert "**1 of 4** (point, band) cells reproduce all 7" in text
    assert "- **Cannot**, whatever the rest: ideal signals (no cell of 2 fits all 7); no " \
           "cell reaches skyhook body_acc_rms (paper +19.9 %, closest +24.9 ± 1.0 %)" in text
    assert "- **Cannot**, whatever the rest: the band 0-3 Hz" in text
    assert "Can reproduce the table (some point of the grid fits all 7): no current lag " \
           "(1 of 4 cells); the observer (1 of 2 cells)" in text


def test_the_statement_without_any_fit_names_the_closest_point_and_what_it_misses():
    cfg = _cfg()
    found = inverse.analyse(cfg, _judged(fits_a=False))
    text = inverse_report.statement_markdown({"targets": inverse.paper_targets(), **found})
    assert text.startswith("- **No** (point, band) cell of the 4 reproduces all 7")
    assert "fits 0 of 7; it misses skyhook body_acc_rms" in text
    assert "Can reproduce" not in text


def test_the_refined_axis_goes_from_neighbour_to_neighbour():
    assert inverse._refined_axis([300, 600, 900], 600, 5) == [300, 450, 600, 750, 900]
    assert inverse._refined_axis([300, 600, 900], 900, 3) == [600, 900, 1200]  # beyond the end
    assert inverse._refined_axis([300, 600, 900], 300, 3) == [300, 600]  # positive only
    assert inverse._refined_axis([300], 300, 5) == [300]


def test_the_refinement_takes_the_closest_combinations(tmp_path):
    cfg = _cfg(c_eq_off=(300.0, 600.0, 900.0), refine_combos=1, refine_points=3)
    judged = {}
    for obs, score in ((True, 2.0), (False, 0.7)):
        for off in cfg.c_eq_off:
            s = score if off == 600.0 else 9.0
            judged[(0.0, obs, "delayed", off, 2700.0)] = {b: {"score": s} for b in cfg.bands}
    fine = inverse.refinement(cfg, judged)
    # around ideal signals' 600 N*s/m: 300..900 in 3 points are on the coarse grid already
    # in c_eq_off; c_eq_on one value; so nothing new
    assert fine == []
    cfg = _cfg(c_eq_off=(300.0, 600.0, 900.0), c_eq_on=(2700.0, 3600.0), refine_combos=1,
               refine_points=3)
    judged = {(0.0, obs, "delayed", off, on): {b: {"score": 0.7 if (not obs and off == 600.0
                                                                    and on == 2700.0) else 3.0}
                                                for b in cfg.bands}
              for obs in (True, False) for off in cfg.c_eq_off for on in cfg.c_eq_on}
    fine = inverse.refinement(cfg, judged)
    assert fine and all(p[:3] == (0.0, False, "delayed") for p in fine)
    assert {p[4] for p in fine} <= {1800.0, 2700.0, 3600.0} and 1800.0 in {p[4] for p in fine}


def test_load_study_names_what_is_wrong(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text("seeds = 3\nduration = 5\n[grid]\nc_eq_off = [600, 900]\n"
                    "c_eq_on = {start = 1800, stop = 3600, num = 3}\nuse_observer = false\n")
    cfg = inverse.load_study(good)
    assert cfg.seeds == (1, 2, 3) and cfg.duration == 5.0
    assert cfg.c_eq_on == (1800.0, 2700.0, 3600.0) and cfg.use_observer == (False,)
    for text, words in (("colour = 1\n", "unknown entry 'colour'"),
                        ("[grid]\nc_eq_of = [600]\n", "unknown grid entry 'c_eq_of'"),
                        ("[grid]\nroad_mode = ['bumpy']\n", "road_mode must be one of"),
                        ("[grid]\nc_eq_off = [0]\n", "grid.c_eq_off must be > 0"),
                        ("[grid]\nuse_observer = [1]\n", "grid.use_observer must be true or false"),
                        ("[refine]\npoints = 0\n", "refine.points >= 1")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(UsageError, match=words.replace("(", r"\(").replace("[", r"\[")):
            inverse.load_study(bad)
    with pytest.raises(FileNotFoundError, match="no such study file"):
        inverse.load_study(tmp_path / "missing.toml")


def test_damper_overrides_give_the_asked_equivalent_damping():
    from cosim.studies.damper_identification import suspension_velocity_rms
    from damper_fmu.physics import DamperParams, equivalent_damping
    sigma = suspension_velocity_rms()
    over = inverse.damper_overrides(600.0, 4500.0, sigma)
    p = DamperParams(**{k.split(".", 1)[1]: v for k, v in over.items()})
    assert equivalent_damping(p, 0.0, sigma) == pytest.approx(600.0, rel=1e-9)
    assert equivalent_damping(p, 1.0, sigma) == pytest.approx(4500.0, rel=1e-9)


# ----------------------------------------------------------------------- the band metric
def test_band_rms_of_two_sines_keeps_only_the_one_below_the_band():
    # a sine of amplitude A has RMS A / sqrt(2): 1.0 at 1 Hz and 0.5 at 10 Hz
    step = 0.001
    t = np.arange(0.0, 20.0, step)
    x = 1.0 * np.sin(2 * np.pi * 1.0 * t) + 0.5 * np.sin(2 * np.pi * 10.0 * t)
    assert band_rms(x, step, 3.0) == pytest.approx(1 / math.sqrt(2), rel=0.01)
    assert band_rms(x, step, 500.0) == pytest.approx(math.sqrt(1.25 / 2), rel=0.01)
    assert band_rms(0.5 * np.sin(2 * np.pi * 10.0 * t), step, 3.0) < 0.01


def test_band_rms_of_white_noise_is_its_share_of_the_variance():
    # white noise of variance 1 sampled at 1 kHz: the band 0..3 Hz holds 3 / 500 of it
    rng = np.random.default_rng(0)
    x = rng.standard_normal(200_000)
    assert band_rms(x, 0.001, 3.0) ** 2 == pytest.approx(3.0 / 500.0, rel=0.15)


def test_band_metric_names():
    assert band_metric_name("body_acc_rms") == "body_acc_rms_0_3hz"  # compare's name
    assert band_metric_name("roll_acc_rms", 2.5) == "roll_acc_rms_0_2p5hz"
    from cosim.studies.compare import BAND_NAMES
    assert set(BAND_NAMES.values()) == {band_metric_name(m) for m in inverse.RMS_METRICS}


def test_a_band_key_differs_and_leaves_the_plain_key_as_it_was():
    from cosim.runs.spec import run_key
    import hashlib
    import json

    from cosim.runs.spec import canonical
    spec = {"scenario": "combined", "seed": 1}
    before = json.dumps({"run": canonical(spec), "system": "abc"}, sort_keys=True,
                        separators=(",", ":"))  # the key as every cache so far holds it
    assert run_key(spec, "abc") == hashlib.sha256(before.encode()).hexdigest()[:32]
    assert run_key(spec, "abc", 3.0) != run_key(spec, "abc")
    assert run_key(spec, "abc", 3.0) == run_key(spec, "abc", 3)


def test_the_command_names_a_bad_study_without_a_traceback(tmp_path, capsys):
    from cosim.cli.main import main
    bad = tmp_path / "study.toml"
    bad.write_text("[grid]\nroad_mode = ['bumpy']\n")
    assert main(["inverse", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "mr-cosim inverse: error:" in err and "grid.road_mode must be one of" in err
    bad.write_text("system = 'nowhere.ssp'\n")
    assert main(["inverse", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "nowhere.ssp: no such system" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing written for a study that did not run


def test_figures_reached_apart_but_never_together_are_named():
    cfg = _cfg()
    names = [t["name"] for t in inverse.paper_targets()]

    def band(fit):
        targets = {n: [t["paper"] + (0.5 if n in fit else 5.0), 1.0]
                   for n, t in zip(names, inverse.paper_targets())}
        return {"targets": targets, "fits": [n for n in names if n in fit],
                "score": 5.0}
    a = (0.0, True, "delayed", 600.0, 2700.0)
    b = (0.0, False, "delayed", 600.0, 2700.0)
    judged = {a: {"full": band(names[:2]), "0-3 Hz": band([])},
              b: {"full": band(names[2:3]), "0-3 Hz": band([])}}
    found = inverse.analyse(cfg, judged)
    full = next(x for x in found["bands"] if x["band"] == "full")
    assert full["reached"] == names[:3] and full["most_fit"] == 2
    assert full["never_together"] == [[names[0], names[2]], [names[1], names[2]]]
    text = inverse_report.statement_markdown({"targets": inverse.paper_targets(), **found})
    assert (f"- In the whole band a cell fits at most 2 of 7; no cell reaches "
            f"{', '.join(names[3:])}; never reached together: {names[0]} with {names[2]}; "
            f"{names[1]} with {names[2]}.") in text
