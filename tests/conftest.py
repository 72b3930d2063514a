"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""
from pathlib import Path

import pytest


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
