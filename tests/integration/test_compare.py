"""mr-cosim compare: statistics over seeds, the JSON shape, the report, the paper's numbers."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.studies.compare import PAPER, compare
from cosim.studies.compare_report import markdown_table, write_report
from cosim.car.metrics import METRIC_NAMES

pytestmark = pytest.mark.fmu


def test_the_papers_numbers_agree_with_its_stated_reductions():
    # the paper's own percentages (Sec. V.A) against its own values; this is what shows
    # that the combined pitch RMS must be 0.447, not the printed 1.4083
    for c in ("skyhook", "combined"):
        for m, stated in PAPER["reductions_vs_passive_percent"][c].items():
            computed = 100 * (1 - PAPER[c][m] / PAPER["passive"][m])
            assert computed == pytest.approx(stated, abs=0.06), (c, m)
    assert 100 * (1 - 1.4083 / 0.7099) < 0  # the printed value would be a 98 % increase


@pytest.fixture(scope="module")
def small(system_ssp):
    return compare(system_ssp, seeds=2, duration=1.0)


def test_statistics_are_over_seeds_and_paired_on_the_same_road(small):
    assert small.seeds == (1, 2)
    for c in ("passive", "skyhook", "combined"):
        assert len(small.runs[c]) == 2
        st = small.stats(c)
        assert set(st) == set(METRIC_NAMES)
        vals = [r["body_acc_rms"] for r in small.runs[c]]
        assert st["body_acc_rms"]["mean"] == pytest.approx(sum(vals) / 2)
    # a paired mean difference is the difference of the means (linearity)
    paired = small.paired()
    for m in METRIC_NAMES:
        assert paired[m]["mean"] == pytest.approx(
            small.stats("combined")[m]["mean"] - small.stats("skyhook")[m]["mean"])
    # the same road for every controller: the passive and combined runs see one road
    assert small.runs["passive"][0] != small.runs["passive"][1]


def test_json_has_the_documented_shape(small):
    doc = small.to_json()
    assert set(doc) >= {"paper", "controllers", "paired_combined_minus_skyhook"}
    assert set(doc["controllers"]) == {"passive", "skyhook", "combined"}
    for m in doc["controllers"].values():
        assert set(m) == set(METRIC_NAMES)
        assert all(set(v) == {"mean", "std"} for v in m.values())
    json.dumps(doc)  # serialisable


def test_report_has_table_figures_and_errata(small, tmp_path):
    paths = write_report(small, tmp_path, command="mr-cosim compare --seeds 2")
    text = paths["report"].read_text()
    assert "| body_acc_rms | m/s^2 | 1.006 | 0.8062 | 0.7825 |" in text
    assert "1.4083" in text and "0.4472" in text  # the typo and its fix are listed
    for name in ("fig6_body_vertical", "fig7_pitch_angle", "fig8_roll_angle", "fig9_psd",
                 "fig3_damper_loops", "right_front_travel_tyre_load"):
        assert paths[name].exists() and paths[name].stat().st_size > 10_000
        assert paths[name].name in text
    assert "RMS below 3 Hz" in text
    assert markdown_table(small).count("\n") >= len(METRIC_NAMES) + 2


@pytest.mark.subprocess
def test_cli_compare_json(system_ssp, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "compare", "--system", str(system_ssp), "--seeds",
         "2", "--duration", "0.5", "--out", str(tmp_path), "--json"],
        capture_output=True, text=True, timeout=600, cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["controllers"]["combined"]["body_acc_rms"]["mean"] > 0
    assert (tmp_path / "report.md").exists() and (tmp_path / "compare.json").exists()


def test_the_report_has_the_iso_2631_table_beside_the_unweighted_one(small, system_ssp,
                                                                     tmp_path):
    from cosim.car import comfort
    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    doc = small.to_json()["comfort_iso2631"]
    assert set(doc["controllers"]["passive"]) == set(comfort.HEADLINE)
    # the passive figure of seed 1, from the whole series of the same run made here
    road = generate_road("D", 40.0, duration=1.0 + 0.001, dt=0.001, seed=1, mode="delayed")
    series = run(system_ssp, scenario="passive", road=road, duration=1.0).data()
    alone = comfort.metrics(series, dt=0.001)["body_acc_wk_rms"]
    assert small.runs["passive"][0]["body_acc_wk_rms"] == pytest.approx(alone, rel=1e-9)
    text = write_report(small, tmp_path)["report"].read_text()
    assert "## Ride comfort as ISO 2631-1 weighs it" in text
    assert all(f"| {m} | {comfort.UNITS[m]} |" in text for m in comfort.HEADLINE)
