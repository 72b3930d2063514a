"""mr-cosim sweep on the built system and dask.distributed: resume, failed runs, a
2-worker local cluster end to end through the command line, no temporary folder left."""
import argparse
import csv
import tempfile
from pathlib import Path

import pytest

from cosim.studies import sweep
from cosim.studies.sweep import expand, run_sweep
from cosim.cli import sweep as sweep_cli

pytestmark = pytest.mark.fmu

SHORT = {"duration": 0.2, "step": 0.001}


def _temp_folders():
    tmp = Path(tempfile.gettempdir())
    return {p.name for pattern in ("mrsc_sweep_*", "dask-scratch-space")
            for p in tmp.glob(pattern)}


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    """One in-process worker (one thread): cheap to start; the FMUs run in this process as
    in the master's own tests. The 2-process cluster is tested end to end below."""
    import dask
    from distributed import Client, LocalCluster
    scratch = tmp_path_factory.mktemp("dask")
    with dask.config.set({"temporary-directory": str(scratch)}):
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                               dashboard_address="127.0.0.1:0")
        c = Client(cluster, set_as_default=False)
        yield c
        c.close()
        cluster.close()


class CountingClient:
    """The client, counting the runs submitted to it."""

    def __init__(self, client):
        self._client = client
        self.submitted = []

    def submit(self, fn, spec, *args, **kwargs):
        self.submitted.append(spec)
        return self._client.submit(fn, spec, *args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._client, name)


def test_a_killed_sweep_resumes_without_recomputing(system_ssp, tmp_path, client):
    full = expand({"scenario": "passive,combined", "seeds": 3, **SHORT})
    assert len(full) == 6
    part = full[:2] + full[4:5]  # what a killed sweep had finished
    first = CountingClient(client)
    r1 = run_sweep(part, system_ssp, tmp_path, client=first, plots=False)
    assert len(first.submitted) == 3 and r1.n_submitted == 3 and r1.n_cached == 0
    assert len(list((tmp_path / "cache").glob("*.json"))) == 3
    second = CountingClient(client)
    r2 = run_sweep(full, system_ssp, tmp_path, client=second, plots=False)
    assert r2.n_cached == 3 and r2.n_submitted == 3
    assert sorted(map(str, second.submitted)) == sorted(map(str, full[2:4] + full[5:]))
    assert len(r2.rows) == 6 and all(r["status"] == "ok" for r in r2.rows)
    # cached rows are the same numbers as before
    before = {r["key"]: r["body_acc_rms"] for r in r1.rows}
    assert all(r["body_acc_rms"] == before[r["key"]] for r in r2.rows if r["key"] in before)
    # the rows follow the sweep's order
    assert [(r["scenario"], r["seed"]) for r in r2.rows] == [
        (s["scenario"], s["seed"]) for s in full]
    # a third time: nothing to do, no cluster needed
    third = CountingClient(client)
    assert run_sweep(full, system_ssp, tmp_path, client=third, plots=False).n_submitted == 0
    assert third.submitted == []
    # a run of the sweep is a run of the master: same metrics
    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    spec = full[3]
    road = generate_road("D", 40.0, duration=0.201, dt=0.001, seed=spec["seed"])
    direct = run(system_ssp, scenario=spec["scenario"], road=road, duration=0.2, step=0.001,
                 record=())
    assert r2.rows[3]["body_acc_rms"] == pytest.approx(direct.metrics["body_acc_rms"],
                                                       rel=1e-12)


def test_a_failed_run_is_recorded_and_the_others_complete(system_ssp, tmp_path, client):
    # i_passive = 1.5 A lies inside its declared range (>= 0) but above i_max: the FMU
    # refuses it at its first step
    runs = expand({"controller.i_passive": "0.5,1.5,0.75", "seeds": 1, **SHORT})
    result = run_sweep(runs, system_ssp, tmp_path, client=client, plots=False)
    status = {r["controller.i_passive"]: r for r in result.rows}
    assert status[0.5]["status"] == status[0.75]["status"] == "ok"
    assert status[1.5]["status"] == "failed" and result.n_failed == 1
    assert "CosimError" in status[1.5]["error"] and "i_passive" in status[1.5]["error"]
    assert status[1.5]["body_acc_rms"] is None
    with open(result.paths["csv"], newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    # the failure is cached as a result; --retry-failed computes it again
    again = run_sweep(runs, system_ssp, tmp_path, client=client, plots=False)
    assert again.n_submitted == 0 and again.n_failed == 1
    retry = run_sweep(runs, system_ssp, tmp_path, client=client, plots=False,
                      retry_failed=True)
    assert retry.n_submitted == 1


def test_names_are_checked_against_the_system_before_any_run(system_ssp, tmp_path, client):
    counting = CountingClient(client)
    with pytest.raises(ValueError) as err:
        run_sweep(expand({"controller.alpah": "0.5", "scenario": "combined,nope", **SHORT}),
                  system_ssp, tmp_path, client=counting)
    text = str(err.value)
    assert "did you mean 'alpha'" in text and "'nope'" in text
    assert counting.submitted == []


def _cli(argv):
    parser = argparse.ArgumentParser(prog="mr-cosim")
    sweep_cli.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.mark.slow
def test_two_worker_local_cluster_end_to_end(system_ssp, tmp_path, capsys):
    before = _temp_folders()
    out = tmp_path / "sweep"
    code = _cli(["sweep", "--system", str(system_ssp), "--scenario", "combined",
                 "--alpha", "0.3,0.6,0.9", "--seeds", "2", "--duration", "0.2",
                 "--workers", "2", "--no-progress", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "6 runs: 0 cached, 6 computed, 0 failed" in printed
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6 and {r["status"] for r in rows} == {"ok"}
    assert len({r["worker"] for r in rows}) == 2  # both workers ran something
    assert {float(r["controller.alpha"]) for r in rows} == {0.3, 0.6, 0.9}
    assert all(float(r["body_acc_rms"]) > 0 for r in rows)
    for name in ("metric_vs_controller_alpha.png", "boxplots_by_scenario.png",
                 "alpha_report.md", "alpha_study.png"):
        assert (out / name).stat().st_size > 0, name
    assert "Optimum of body_acc_rms" in (out / "alpha_report.md").read_text()
    try:
        import pyarrow  # noqa: F401
    except ModuleNotFoundError:
        pass
    else:
        assert (out / "results.parquet").is_file()
    # the cluster is gone and left no folder behind
    assert _temp_folders() <= before
    # the same command again computes nothing
    assert _cli(["sweep", "--system", str(system_ssp), "--scenario", "combined",
                 "--alpha", "0.3,0.6,0.9", "--seeds", "2", "--duration", "0.2",
                 "--no-progress", "--no-plots", "--out", str(out), "--dry-run"]) == 0
    assert "6 runs, 6 cached, 0 to compute" in capsys.readouterr().out


def test_an_existing_cluster_by_its_address(system_ssp, tmp_path, client):
    """--scheduler ADDRESS: the runs go to that cluster, which stays up afterwards."""
    runs = expand({"scenario": "passive", "seeds": "1,2", **SHORT})
    result = run_sweep(runs, system_ssp, tmp_path, scheduler=client.scheduler.address,
                       plots=False)
    assert result.n_submitted == 2 and {r["status"] for r in result.rows} == {"ok"}
    assert client.submit(sum, [1, 2]).result() == 3  # the cluster was not closed


@pytest.mark.slow
def test_throughput_is_runs_per_minute(system_ssp):
    from cosim.studies.bench import throughput
    rate = throughput(system_ssp, n_runs=2, workers=1, duration=0.2)
    assert 1.0 < rate < 60_000


@pytest.mark.slow
def test_an_interrupted_sweep_closes_its_cluster_and_continues_later(system_ssp, tmp_path,
                                                                     monkeypatch, client):
    before = _temp_folders()
    runs = expand({"seeds": 4, **SHORT})
    real_put = sweep.Cache.put
    written = []

    def put_then_interrupt(self, record):  # Ctrl-C just after the second record
        path = real_put(self, record)
        written.append(record["key"])
        if len(written) == 2:
            raise KeyboardInterrupt
        return path

    monkeypatch.setattr(sweep.Cache, "put", put_then_interrupt)
    with pytest.raises(KeyboardInterrupt) as info:
        run_sweep(runs, system_ssp, tmp_path, workers=1, plots=False, progress=False)
    monkeypatch.undo()
    partial = info.value.result
    assert partial.interrupted and len(partial.rows) == 2
    assert len(list((tmp_path / "cache").glob("*.json"))) == 2
    assert (tmp_path / "results.csv").read_text().count("\n") == 3  # header + 2 rows
    assert _temp_folders() <= before  # the cluster's folder is gone
    assert not list((tmp_path / "cache").glob("*.tmp"))
    counting = CountingClient(client)
    rest = run_sweep(runs, system_ssp, tmp_path, client=counting, plots=False)
    assert rest.n_cached == 2 and len(counting.submitted) == 2 and len(rest.rows) == 4
