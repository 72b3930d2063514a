"""cosim.studies.sweep without FMUs: names, values, grid and random expansion (CLI and TOML), run
keys, the cache, the results table and the alpha study's statistics."""
import argparse
import csv
import json
import os

import numpy as np
import pytest

from cosim.studies import sweep
from cosim.car.metrics import METRICS
from cosim.cli import sweep as sweep_cli
from cosim.studies.sweep.output import table_row
from cosim.studies.sweep import (Cache, Dimension, alpha_study, canonical, expand, fmu_parameters,
                         load_config, normalise_spec, parse_seeds, parse_values, run_key)


# ------------------------------------------------------------------------------ values
def test_values_from_cli_strings():
    d = parse_values("controller.alpha", "0.05:0.95:19")
    assert len(d.values) == 19 and d.values[0] == 0.05 and d.values[-1] == 0.95
    assert d.values[6] == 0.35  # rounded: not 0.35000000000000003
    assert parse_values("controller.alpha", "0.25,0.5,0.75").values == (0.25, 0.5, 0.75)
    r = parse_values("damper.c_0", "500:1200")
    assert r.is_range and (r.low, r.high) == (500.0, 1200.0)
    assert parse_values("scenario", "passive,combined").values == ("passive", "combined")
    assert parse_values("damper.passive", "true").values == (True,)
    assert parse_values("controller.strategy", "2").values == (2,)
    for bad in ("", "a:b:3", "1:2:3:4", "1:0", "0:1:0"):
        with pytest.raises(ValueError):
            parse_values("x.y", bad)


def test_seeds():
    assert parse_seeds(8) == tuple(range(1, 9))
    assert parse_seeds("8") == tuple(range(1, 9))
    assert parse_seeds("3:6") == (3, 4, 5, 6)
    assert parse_seeds("1,4,7") == (1, 4, 7)
    assert parse_seeds([2, 5]) == (2, 5)
    for bad in (0, -1, "6:3", True):
        with pytest.raises(ValueError):
            parse_seeds(bad)


# ------------------------------------------------------------------------------ specs
def test_normalise_fills_defaults_renames_aliases_and_fixes_types():
    spec = normalise_spec({"alpha": 0.6, "strategy": "skyhook", "seed": 3.0, "duration": 5,
                           "road_class": "e", "damper.c_0": 900})
    assert spec["controller.alpha"] == 0.6 and "alpha" not in spec
    assert spec["controller.strategy"] == 1
    assert spec["seed"] == 3 and isinstance(spec["seed"], int)
    assert spec["duration"] == 5.0 and isinstance(spec["duration"], float)
    assert spec["road_class"] == "E" and spec["scenario"] == "combined"
    assert spec["speed_kmh"] == 40.0 and spec["step"] == 0.001
    for bad in ({"seed": -1}, {"seed": 1.5}, {"duration": 0}, {"step": "x"},
                {"strategy": "sky"}, {"nonsense": 1}):
        with pytest.raises(ValueError):
            normalise_spec(bad)


def test_convenience_names_expand_to_fmu_parameters():
    params = fmu_parameters(normalise_spec({"i_max": 2.0, "damper.c_0": 900.0,
                                            "controller.gamma": 0.3, "alpha": 0.5}))
    assert params["controller.i_max"] == 2.0
    assert all(params[f"damper_{c}.i_max"] == 2.0 for c in ("FL", "FR", "RL", "RR"))
    assert all(params[f"damper_{c}.c_0"] == 900.0 for c in ("FL", "FR", "RL", "RR"))
    assert params["controller.gamma"] == 0.3 and params["controller.alpha"] == 0.5
    assert len(params) == 11
    # controller.i_max alone sets only the controller
    assert fmu_parameters(normalise_spec({"controller.i_max": 2.0})) == {"controller.i_max": 2.0}


def test_run_key_is_stable_and_distinct():
    a = {"scenario": "combined", "seed": 1, "controller.alpha": 0.35, "duration": 20}
    k = run_key(a, "sha")
    assert len(k) == 32 and k == run_key(dict(a), "sha")
    # the same run written differently: order, alias, int vs float, float noise, defaults
    same = [{"duration": 20.0, "alpha": 0.35000000000000003, "seed": 1},
            dict(reversed(list(a.items()))),
            {**a, "road_class": "D", "speed_kmh": 40, "step": 0.001}]
    assert all(run_key(s, "sha") == k for s in same)
    # damper.X is the four dampers' X
    four = {f"damper_{c}.c_0": 900.0 for c in ("FL", "FR", "RL", "RR")}
    assert run_key({"damper.c_0": 900}, "") == run_key(four, "")
    # anything else is another run
    others = [{**a, "seed": 2}, {**a, "controller.alpha": 0.4}, {**a, "scenario": "skyhook"},
              {**a, "duration": 10}, {**a, "step": 0.002}, {**a, "road_mode": "independent"},
              {**a, "damper.c_0": 900.0}, {**a, "algorithm": "jacobi"}]
    keys = {run_key(o, "sha") for o in others}
    assert len(keys) == len(others) and k not in keys
    assert run_key(a, "other-fmus") != k  # new FMUs: new runs
    assert json.loads(json.dumps(canonical(a)))["parameters"] == {"controller.alpha": 0.35}


# ------------------------------------------------------------------------------ expansion
def test_grid_is_the_cartesian_product_in_a_stable_order():
    runs = expand({"scenario": "passive,combined", "controller.alpha": "0.25,0.5",
                   "seeds": 3})
    assert len(runs) == 12
    assert [(r["scenario"], r["controller.alpha"], r["seed"]) for r in runs[:4]] == [
        ("passive", 0.25, 1), ("passive", 0.25, 2), ("passive", 0.25, 3),
        ("passive", 0.5, 1)]
    assert runs == expand({"scenario": "passive,combined", "controller.alpha": "0.25,0.5",
                           "seeds": 3})
    # duplicates collapse (alpha and controller.alpha are one name)
    assert len(expand({"alpha": "0.5,0.5", "seeds": 2})) == 2
    with pytest.raises(ValueError, match="random sweep"):
        expand({"controller.alpha": "0.1:0.9"})


def test_random_sample_draws_ranges_and_crosses_lists():
    dims = {"controller.alpha": "0.1:0.9", "damper.c_0": "500:1200", "seeds": 2,
            "scenario": "skyhook,combined"}
    runs = expand(dims, samples=5, sample_seed=7)
    assert len(runs) == 5 * 2 * 2
    alphas = {r["controller.alpha"] for r in runs}
    assert len(alphas) == 5 and all(0.1 <= a <= 0.9 for a in alphas)
    assert all(500 <= r["damper.c_0"] <= 1200 for r in runs)
    assert runs == expand(dims, samples=5, sample_seed=7)  # seeded
    assert runs != expand(dims, samples=5, sample_seed=8)
    seeds = expand({"seed": "1:1000", "controller.alpha": "0.5"}, samples=4)
    assert all(isinstance(r["seed"], int) and 1 <= r["seed"] <= 1000 for r in seeds)
    with pytest.raises(ValueError, match="range"):
        expand({"controller.alpha": "0.1,0.2"}, samples=3)


def test_toml_config(tmp_path):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text("""
seeds = 3
duration = 0.5
scenario = ["passive", "combined"]
speed_kmh = "30,40"
controller.alpha = { start = 0.25, stop = 0.75, num = 3 }
damper.c_0 = { low = 600, high = 1100 }
samples = 4
sample_seed = 2
metric = "pitch_acc_rms"

[vehicle]
mass = 1500.0
""")
    c = load_config(cfg)
    assert c["seeds"] == 3 and c["samples"] == 4 and c["sample_seed"] == 2
    assert c["metric"] == "pitch_acc_rms"
    dims = c["dimensions"]
    assert dims["controller.alpha"].values == (0.25, 0.5, 0.75)
    assert dims["damper.c_0"] == Dimension("damper.c_0", low=600.0, high=1100.0)
    assert dims["speed_kmh"].values == (30, 40)
    assert dims["vehicle.mass"].values == (1500.0,)
    runs = expand({**dims, "seeds": c["seeds"]}, samples=c["samples"],
                  sample_seed=c["sample_seed"])
    assert len(runs) == 4 * 2 * 2 * 3 * 3
    assert {r["duration"] for r in runs} == {0.5}
    bad = tmp_path / "bad.toml"
    bad.write_text('controller.alpha = { start = 0.1, stop = 0.2 }\n')
    with pytest.raises(ValueError, match="start, stop, num"):
        load_config(bad)


def _args(argv):
    parser = argparse.ArgumentParser(prog="mr-cosim")
    sweep_cli.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["sweep"] + argv)


def test_cli_options_and_toml_combine(tmp_path):
    args = _args(["--scenario", "passive,combined", "--seeds", "8", "--duration", "20",
                  "--workers", "2", "--out", str(tmp_path)])
    assert args.func is sweep_cli._cmd_sweep
    dims, samples, _, metric = sweep_cli.sweep_from_args(args)
    runs = expand(dims, samples)
    assert len(runs) == 16 and samples is None and metric == "body_acc_rms"
    # --set: any name, repeated or several at once; the command line overrides the TOML
    cfg = tmp_path / "s.toml"
    cfg.write_text('seeds = 2\nscenario = "skyhook"\ncontroller.alpha = [0.1, 0.2]\n')
    args = _args(["--config", str(cfg), "--set", "alpha=0.3,0.4,0.5", "damper.c_0=800",
                  "--set", "speed_kmh=30:50:3", "--out", "x"])
    runs = expand(*sweep_cli.sweep_from_args(args)[:2])
    assert len(runs) == 2 * 3 * 3
    assert {r["controller.alpha"] for r in runs} == {0.3, 0.4, 0.5}
    assert {r["scenario"] for r in runs} == {"skyhook"}
    assert {r["speed_kmh"] for r in runs} == {30.0, 40.0, 50.0}
    # the alpha study shortcut
    args = _args(["--alpha-study", "--out", "x"])
    runs = expand(*sweep_cli.sweep_from_args(args)[:2])
    assert len(runs) == 19 * 8 and {r["scenario"] for r in runs} == {"combined"}
    assert sorted({r["controller.alpha"] for r in runs})[:3] == [0.05, 0.1, 0.15]
    args = _args(["--sample", "3", "--set", "alpha=0.1:0.9", "--out", "x"])
    assert len(expand(*sweep_cli.sweep_from_args(args)[:2])) == 3
    with pytest.raises(ValueError):
        sweep_cli.sweep_from_args(_args(["--set", "alpha", "--out", "x"]))
    with pytest.raises(ValueError):
        sweep_cli.sweep_from_args(_args(["--metric", "nope", "--out", "x"]))


# ------------------------------------------------------------------------------ cache, table
def test_cache_writes_atomically_and_reads_back(tmp_path):
    cache = Cache(tmp_path)
    rec = {"key": "abc", "status": "ok", "metrics": {"body_acc_rms": 0.8}, "params": {}}
    cache.put(rec)
    assert cache.get("abc") == rec and cache.keys() == {"abc"}
    assert cache.get("missing") is None
    (cache.dir / "torn.json").write_text('{"key": "torn", "sta')  # not ours, but never fatal
    assert cache.get("torn") is None
    assert not [p for p in os.listdir(cache.dir) if p.endswith(".tmp")]


def test_table_columns(tmp_path):
    runs = expand({"scenario": "passive,combined", "controller.alpha": "0.5", "seeds": 1})
    columns = sweep.result_columns(runs)
    assert columns[:5] == ["key", "status", "error", "wall_time_s", "worker"]
    assert columns[5:13] == list(sweep.RUN_FIELDS)
    assert columns[13] == "controller.alpha"
    from cosim.car.comfort import HEADLINE  # the ISO 2631-1 figures after the paper's metrics
    assert columns[14:] == [m.name for m in METRICS] + list(HEADLINE)
    rows = [table_row({"key": "k1", "status": "ok", "error": None, "wall_time_s": 1.5,
                        "worker": "w", "params": runs[0],
                        "metrics": {"body_acc_rms": 0.9}}, columns),
            table_row({"key": "k2", "status": "failed", "error": "CosimError: no, really",
                        "params": runs[1], "metrics": {}}, columns)]
    paths = sweep.write_table(rows, tmp_path, columns)
    with open(paths["csv"], newline="") as f:
        table = list(csv.reader(f))
    assert table[0] == columns and len(table) == 3
    back = sweep.read_table(paths["csv"])
    assert back[0]["body_acc_rms"] == 0.9 and back[0]["controller.alpha"] == 0.5
    assert back[1]["status"] == "failed" and back[1]["error"] == "CosimError: no, really"
    assert back[1]["body_acc_rms"] is None
    if "parquet" in paths:
        import pyarrow.parquet as pq
        t = pq.read_table(paths["parquet"])
        assert t.column_names == columns and t.num_rows == 2


# ------------------------------------------------------------------------------ alpha study
def _synthetic_rows(best=0.55, n_seeds=8, noise=0.002, seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(1, n_seeds + 1):
        offset = rng.normal(0, 0.05)  # the road moves the whole curve: pairing removes it
        for a in np.round(np.arange(0.05, 0.951, 0.05), 2):
            rows.append({"status": "ok", "scenario": "combined", "seed": s,
                         "controller.alpha": float(a), "road_class": "D",
                         "body_acc_rms": 0.8 + offset + 0.2 * (a - best) ** 2
                         + rng.normal(0, noise)})
    rows.append({"status": "failed", "scenario": "combined", "seed": 1,
                 "controller.alpha": 0.5, "body_acc_rms": None})
    return rows


def test_alpha_study_finds_the_optimum_with_an_interval():
    st = alpha_study(_synthetic_rows(best=0.55))
    assert st["best_alpha"] == pytest.approx(0.55, abs=0.051)
    lo, hi = st["ci95"]
    assert lo <= st["best_alpha"] <= hi and hi - lo < 0.35
    assert st["seeds"] == list(range(1, 9)) and len(st["alphas"]) == 19
    assert st["best_alpha"] in st["within_one_se"]
    assert st["best_minus_paper"]["mean"] < 0  # 0.55 beats 0.75 on this curve
    # no structure at all: a wide interval
    flat = [dict(r, body_acc_rms=0.8 + np.random.default_rng(i).normal(0, 0.01))
            for i, r in enumerate(_synthetic_rows()) if r["status"] == "ok"]
    assert np.diff(alpha_study(flat)["ci95"])[0] > 0.2
    with pytest.raises(ValueError):
        alpha_study([r for r in _synthetic_rows() if r.get("seed") == 1])


def test_alpha_report_is_written(tmp_path):
    path = sweep.write_alpha_report(
        [dict(r, pitch_acc_rms=r["body_acc_rms"], roll_acc_rms=r["body_acc_rms"],
              tyre_load_rms=r["body_acc_rms"]) for r in _synthetic_rows()],
        tmp_path, command="mr-cosim sweep --alpha-study --out x")
    text = path.read_text()
    assert "Optimum of body_acc_rms: alpha = 0.5" in text  # 0.50 or 0.55 or ...
    assert "mr-cosim sweep --alpha-study" in text and "95 %" in text
    assert (tmp_path / "alpha_study.png").stat().st_size > 1000
    assert json.loads((tmp_path / "alpha_study.json").read_text())[0]["body_acc_rms"]
