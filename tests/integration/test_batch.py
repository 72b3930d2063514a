"""cosim.runs.batch, the one batch runner of compare, bench and sweep: its records are those of
cosim.car.experiment.run called directly, in process and on dask alike; failures are recorded or
raised; identical jobs all run; the series come back and stay out of the cache."""
import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.runs.batch import Batch, Job, run_batch
from cosim.runs.cache import Cache

pytestmark = pytest.mark.fmu

SHORT = {"duration": 0.2, "step": 0.001}
SIGNALS = ("vehicle.a_g", "vehicle.alpha_phi")


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    """One in-process worker (one thread): cheap to start."""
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


def _direct(system, scenario, seed, parameters=None):
    """The same run without the batch: the road and cosim.car.experiment.run called here."""
    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    road = generate_road("D", 40.0, duration=SHORT["duration"] + SHORT["step"],
                         dt=SHORT["step"], seed=seed, mode="delayed")
    return run(system, scenario=scenario, road=road, record=SIGNALS, parameters=parameters,
               progress=False, **SHORT)


def _jobs():
    return [Job({"scenario": s, "seed": seed, **SHORT}, record=SIGNALS)
            for seed in (1, 2) for s in ("passive", "combined")]


def test_in_process_records_are_the_direct_runs_bit_for_bit(system_ssp):
    records = run_batch(_jobs(), system_ssp, in_process=True)
    assert [(r["params"]["scenario"], r["params"]["seed"]) for r in records] == \
        [("passive", 1), ("combined", 1), ("passive", 2), ("combined", 2)]
    for r in records:
        direct = _direct(system_ssp, r["params"]["scenario"], r["params"]["seed"])
        assert r["status"] == "ok" and r["worker"] == "local"
        assert r["metrics"] == {k: float(v) for k, v in direct.metrics.items()}
        data = direct.data()
        for s in ("time",) + SIGNALS:
            np.testing.assert_array_equal(r["series"][s], data[s])


def test_on_dask_the_records_equal_those_in_process(system_ssp, client):
    here = run_batch(_jobs(), system_ssp, in_process=True)
    with Batch(system_ssp, client=client) as batch:
        there = batch.run(_jobs())
        assert batch.n_submitted == 4
    assert [r["key"] for r in there] == [r["key"] for r in here]
    for a, b in zip(here, there):
        assert a["metrics"] == b["metrics"] and b["worker"].startswith(("inproc", "tcp"))
        for s in SIGNALS:
            np.testing.assert_array_equal(a["series"][s], b["series"][s])
    assert client.submit(sum, [1, 2]).result() == 3  # a given client stays open


def test_identical_jobs_all_run(system_ssp, client):
    job = Job({"scenario": "passive", **SHORT})
    with Batch(system_ssp, client=client) as batch:
        batch.warm_up(job.spec)
        records = batch.run([job] * 3)
    assert batch.n_submitted == 3 and len(records) == 3
    assert len({r["key"] for r in records}) == 1
    assert records[0]["metrics"] == records[2]["metrics"]


def test_a_failed_run_is_recorded_or_raises_its_own_error(system_ssp):
    # i_passive = 1.5 A is inside its declared range but above i_max: the FMU refuses it
    bad = Job({"scenario": "passive", "controller.i_passive": 1.5, **SHORT})
    good = Job({"scenario": "passive", **SHORT})
    records = run_batch([bad, good], system_ssp, in_process=True)
    assert records[0]["status"] == "failed" and "CosimError" in records[0]["error"]
    assert records[1]["status"] == "ok"
    with pytest.raises(CosimError, match="i_passive"):
        run_batch([bad, good], system_ssp, in_process=True, errors="raise")
    with pytest.raises(ValueError, match="errors='raise' needs in_process=True"):
        Batch(system_ssp, errors="raise")


def test_records_go_to_the_cache_without_their_series(system_ssp, tmp_path):
    cache = Cache(tmp_path)
    [record] = run_batch(_jobs()[:1], system_ssp, in_process=True, cache=cache)
    stored = cache.get(record["key"])
    assert stored is not None and "series" not in stored and "series" in record
    assert stored["metrics"] == record["metrics"]
    assert stored["system_sha256"] == record["system_sha256"]


@pytest.mark.parametrize("workers", [0, -1, 2.5, True, 10_000])
def test_the_worker_count_is_checked(system_ssp, workers):
    with pytest.raises(ValueError, match=r"workers \(--workers\) must be a whole number from "
                                         r"1 to \d+ .* but was"):
        Batch(system_ssp, workers=workers)
