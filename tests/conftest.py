"""Shared fixtures (the FMUs are built once per test session into a temporary folder), and
the lanes: every test is marked by what it uses, and the rest are ``fast``.

``python -m pytest -m fast`` is the fast lane: no FMU is built, no process is started, no
Dask cluster is opened. A test is marked

- ``fmu`` (and ``native``) when it uses a fixture that builds FMUs (`BUILDS_FMUS`, the whole
  closure of its fixtures is looked at), or when it is marked so by hand;
- ``subprocess``, ``libcosim``, ``slow``, ``dask`` when it is marked so by hand or uses a
  fixture of `USES_DASK`;
- ``fast`` when it has none of these marks.

A test under tests/unit that builds FMUs stops the collection: that folder builds none.

The lane is kept honest from here: a test marked ``fast`` that starts a process, builds an
FMU or opens a cluster fails at once, naming what it did (`_fast_lane_guard`), in every run,
so the full suite (what CI runs) proves the fast lane is what it says.
"""
import multiprocessing
import subprocess
from pathlib import Path

import pytest

#: Fixtures that build FMUs (theirs is the cost of the ``fmu`` mark), by the mark they give.
BUILDS_FMUS = {
    "fmu_dir": ("fmu",), "system_ssp": ("fmu",), "native_fmus": ("fmu", "native"),
    "twins_evidence": ("fmu", "native"), "typed_echo_fmu": ("fmu", "native"),
    "python_foreign_fmus": ("fmu",),
}
#: Fixtures that open a Dask cluster.
USES_DASK = {"client"}
#: The marks that keep a test out of the fast lane.
HEAVY = ("fmu", "native", "libcosim", "subprocess", "slow", "dask")


UNIT = Path(__file__).parent / "unit"


def pytest_collection_modifyitems(config, items):
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        for fixture, marks in BUILDS_FMUS.items():
            if fixture in names:
                for mark in marks:
                    item.add_marker(mark)
        if item.get_closest_marker("fmu") and UNIT in Path(str(item.fspath)).parents:
            raise pytest.UsageError(f"{item.nodeid} builds FMUs: tests/unit builds none "
                                    f"(move it to tests/integration)")
        if names & USES_DASK:
            item.add_marker("dask")
        if not any(item.get_closest_marker(m) for m in HEAVY):
            item.add_marker("fast")


def _refuse(what):
    def refuse(*_args, **_kwargs):
        pytest.fail(f"a test of the fast lane {what}: mark it (subprocess, fmu, dask) or "
                    f"use the fixture that does it (tests/conftest.py)", pytrace=False)
    return refuse


@pytest.fixture(autouse=True)
def _fast_lane_guard(request, monkeypatch):
    """A ``fast`` test may not start a process, build an FMU or open a cluster."""
    if request.node.get_closest_marker("fast") is None:
        yield
        return
    monkeypatch.setattr(subprocess.Popen, "__init__", _refuse("started a process"))
    monkeypatch.setattr(multiprocessing.Process, "start", _refuse("started a process"))
    try:
        from pythonfmu.builder import FmuBuilder
    except ImportError:  # pragma: no cover - pythonfmu is a core dependency
        pass
    else:
        monkeypatch.setattr(FmuBuilder, "build_FMU", _refuse("built an FMU"))
    yield


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """A folder with freshly built project FMUs (built by the code under test)."""
    from cosim.build.python_fmus import build_all
    out = tmp_path_factory.mktemp("fmus")
    build_all(out, force=True, log=lambda *_: None)
    return out


@pytest.fixture(scope="session")
def system_ssp(fmu_dir) -> Path:
    """FullVehicle.ssp written next to the freshly built FMUs."""
    from cosim.car.system import write_system_ssp
    return write_system_ssp(fmu_dir)


@pytest.fixture(scope="session")
def native_fmus(fmu_dir, system_ssp) -> Path:
    """``fmu_dir`` with the native (C) twins in ``native/`` and the native systems
    ``FullVehicleNative.ssp`` and ``FullVehicleRoadNative.ssp`` (and the RoadPlayback.fmu and
    FullVehicleRoad.ssp they are made from), built by the code under test; skipped without
    a C compiler (tests/integration/test_native.py fails loudly then)."""
    from cosim.build.python_fmus import build_road_system
    from cosim.build.native import build_native_all, find_compiler
    if find_compiler() is None:
        pytest.skip("no C compiler: the native twins are not built")
    build_road_system(fmu_dir, log=lambda *_: None)
    build_native_all(fmu_dir, log=lambda *_: None)
    return fmu_dir


@pytest.fixture(scope="session")
def twins_evidence(native_fmus) -> dict:
    """What ``mr-cosim twins`` prints (cosim.studies.twins), computed once per session: the tests of
    the native twins hold its bounds and the README's tables are checked against it."""
    from cosim.studies.twins import controlled_evidence, open_loop_evidence, passive_evidence
    return {"open_loop": open_loop_evidence(native_fmus),
            "passive": passive_evidence(native_fmus),
            "controlled": controlled_evidence(native_fmus, seeds=5), "seeds": 5}
