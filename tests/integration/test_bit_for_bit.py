"""Refactors keep results bit for bit: the recorded series of every scenario, in both
algorithms and both stepping loops, against fingerprints taken with an earlier version of
the code (``data/series_fingerprints.json`` says which).

The expected values come from that earlier implementation, not from the code under test.
A change that means to move results regenerates the file (``python
tests/integration/test_bit_for_bit.py fmus/FullVehicle.ssp > .../series_fingerprints.json``
after review) and its commit says by how much and why.

The SHA-256 of the series is compared where the numerical environment (Python, numpy,
scipy, machine) is the one the fingerprints were taken in; elsewhere a library may round a
last bit differently, and the metrics are compared within 1e-9 instead.
"""
import hashlib
import json
import math
import platform
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).with_name("data") / "series_fingerprints.json"
SCENARIOS = ("passive", "skyhook", "combined", "groundhook", "hybrid")
ALGORITHMS = ("gauss-seidel", "jacobi")
LOOPS = ("c", "python")


def environment() -> dict:
    """What decides the last bits: the versions, the machine and the BLAS kernel that
    OpenBLAS picked for this processor (the vehicle's matrices are formed with it; two x86_64
    machines with other kernels differ in the last bits, threadpoolctl tells which)."""
    import scipy
    from threadpoolctl import threadpool_info
    blas = sorted(f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"
                  for i in threadpool_info() if i.get("user_api") == "blas")
    return {"python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "machine": platform.machine(), "blas": blas}


def fingerprint(system, scenario, algorithm, core) -> dict:
    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    road = generate_road("D", 40.0, duration=1.01, dt=0.001, seed=1)
    result = run(system, scenario=scenario, road=road, duration=1.0, algorithm=algorithm,
                 core=core)
    data = result.data()
    h = hashlib.sha256()
    for name, values in data.items():
        h.update(name.encode())
        h.update(np.ascontiguousarray(values, dtype="<f8").tobytes())
    return {"sha256": h.hexdigest(), "columns": list(data), "metrics": result.metrics}


@pytest.fixture(scope="module")
def recorded():
    return json.loads(DATA.read_text())


@pytest.mark.fmu
@pytest.mark.parametrize("core", LOOPS)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_series_are_those_of_the_earlier_code(system_ssp, recorded, scenario, algorithm, core):
    from cosim.engine.core import compiled_core
    if core == "c" and compiled_core() is None:
        pytest.skip("the C loop is not installed (test_master says so in a failing test)")
    want = recorded["runs"][f"{scenario}/{algorithm}/{core}"]
    got = fingerprint(system_ssp, scenario, algorithm, core)
    assert got["columns"] == want["columns"]
    if environment() == recorded["environment"]:
        assert got["sha256"] == want["sha256"]
        # the metrics the fingerprints hold (runs since add the comfort figures beside them)
        assert {k: got["metrics"][k] for k in want["metrics"]} == want["metrics"]
    else:
        for name, value in want["metrics"].items():
            assert math.isclose(got["metrics"][name], value, rel_tol=1e-9, abs_tol=1e-300), name


if __name__ == "__main__":  # regenerate: python tests/integration/test_bit_for_bit.py SSP
    import sys
    runs = {f"{s}/{a}/{c}": fingerprint(sys.argv[1], s, a, c)
            for s in SCENARIOS for a in ALGORITHMS for c in LOOPS}
    print(json.dumps({"made_by": sys.argv[2] if len(sys.argv) > 2 else
                      "tests/integration/test_bit_for_bit.py", "environment":
                      environment(), "runs": runs}, indent=1, sort_keys=True))
