"""The committed inverse study (docs/inverse_study.json) is what its command gives now: a few
of its points re-run on one seed through the study's own function, to 1e-9, and the
summary of those points is what their runs give."""
import json
from pathlib import Path

import pytest

from cosim.studies import inverse
ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "inverse_study.json"
CONFIG = ROOT / "docs" / "inverse_study.toml"


def _doc() -> dict:
    return json.loads(DOC.read_text(encoding="utf-8"))


@pytest.mark.fmu
@pytest.mark.native
def test_the_committed_study_holds_what_its_points_give_now(native_fmus):
    doc, cfg = _doc(), inverse.load_study(CONFIG)
    points = [tuple(c["point"]) for c in doc["check_runs"]]
    assert 2 <= len(points) <= 3
    assert points[0] == tuple(cfg.stated)  # the paper's stated configuration is one of them
    got = inverse.run_points(cfg, points, seeds=(1,), in_process=True,
                             system=native_fmus / "FullVehicleNative.ssp")
    for check in doc["check_runs"]:
        point = tuple(check["point"])
        for controller, runs in check["runs"].items():
            assert set(runs["1"]) == set(inverse.study_metrics(cfg))
            now = {k: got[point, controller, 1][k] for k in runs["1"]}
            # to 1e-9, not bit for bit: the native vehicle's matrices are formed with numpy
            # at build time, and two machines whose OpenBLAS picks another kernel differ in
            # the last bits (1e-14 relative seen); a changed result moves far more
            assert now == pytest.approx(runs["1"], rel=1e-9, abs=0), (point, controller)


def test_the_summary_of_the_checked_points_is_what_their_runs_give():
    doc, cfg = _doc(), inverse.load_study(CONFIG)
    assert doc["settings"]["seeds"] == list(cfg.seeds)
    assert doc["settings"]["grid"] == {n: list(getattr(cfg, n)) for n in doc["settings"]["grid"]}
    index = {tuple(p["point"]): p for p in doc["points"]}
    for check in doc["check_runs"]:
        point = tuple(check["point"])
        metrics = {(point, c, int(s)): m for c, runs in check["runs"].items()
                   for s, m in runs.items()}
        judged = inverse.judge(cfg, point, metrics)
        names = [t["name"] for t in doc["targets"]]
        for band in cfg.bands:
            stored = index[point][band]
            assert [names[i] for i in stored["fits"]] == judged[band]["fits"]
            for name, (mean, std) in judged[band]["targets"].items():
                assert inverse.point_targets(doc, index[point], band)[name] == [
                    round(mean, inverse.POINT_DECIMALS), round(std, inverse.POINT_DECIMALS)], name
    assert doc["statement"] == inverse.statement_lines(doc)


@pytest.mark.fmu
@pytest.mark.native
def test_the_band_metric_of_a_run_is_what_compare_reports(native_fmus):
    """The worker's band metrics (cosim.runs.tasks.run_one with band_hz) are compare's 0-3 Hz
    figures of the same run, bit for bit, and the record keeps no series for them."""
    from cosim.studies.compare import BAND_NAMES, compare
    from cosim.runs.tasks import run_one
    system = native_fmus / "FullVehicleNative.ssp"
    result = compare(system, seeds=[2], duration=4.0, controllers=("passive", "combined"))
    for c in ("passive", "combined"):
        record = run_one({"scenario": c, "seed": 2, "duration": 4.0}, system, band_hz=3.0)
        assert "series" not in record
        assert {k: record["metrics"][k] for k in BAND_NAMES.values()} == result.band[c][0]
        assert {k: record["metrics"][k] for k in result.runs[c][0]} == result.runs[c][0]


@pytest.mark.fmu
@pytest.mark.dask
def test_the_study_runs_on_an_existing_scheduler(system_ssp, tmp_path):
    """``mr-cosim inverse --scheduler``: the study's runs go to the cluster at that address
    (its scheduler sees them) and give what the same runs give in this process."""
    import dataclasses

    import dask
    from distributed import LocalCluster
    cfg = dataclasses.replace(inverse.load_study(CONFIG), duration=0.05, seeds=(1,))
    point = tuple(cfg.stated)
    here = inverse.run_points(cfg, [point], in_process=True, system=system_ssp)
    with dask.config.set({"temporary-directory": str(tmp_path)}):
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                          dashboard_address="127.0.0.1:0") as cluster:
            there = inverse.run_points(cfg, [point], system=system_ssp,
                                       scheduler=cluster.scheduler_address)
            ran = {key.split("-")[0] for key in cluster.scheduler.task_prefixes}
    assert ran, "the scheduler saw no task"
    assert set(there) == set(here) and len(here) == 3  # passive, skyhook, combined
    for key in here:
        assert there[key] == here[key], key
