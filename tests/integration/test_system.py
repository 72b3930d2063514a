"""The written FullVehicle.ssp with the real FMUs: fmpy's SSD reader, our check, libcosim
and fmpy's simulate_ssp."""
import zipfile

import numpy as np
import pytest

from cosim.car.system import (FLAT_ROAD_SSD, SCENARIOS, SYSTEM_COMPONENTS, SYSTEM_CONNECTIONS,
                       SYSTEM_INPUTS, write_system_ssp)
from cosim.engine.ssp import check_system, open_system

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def ssp_path(fmu_dir, tmp_path_factory):
    return write_system_ssp(fmu_dir, tmp_path_factory.mktemp("ssp") / "FullVehicle.ssp")


@pytest.fixture(scope="module")
def ssp_folder(ssp_path, tmp_path_factory):
    folder = tmp_path_factory.mktemp("unpacked")
    with zipfile.ZipFile(ssp_path) as z:
        z.extractall(folder)
    return folder


def test_fmpys_reader_validates_and_reads_the_ssp(ssp_path):
    from fmpy.ssp.ssd import read_ssd, read_ssv
    ssd = read_ssd(str(ssp_path), validate=True)
    system = ssd.system
    assert ssd.version == "1.0" and system.name == "FullVehicle"
    assert [(e.name, e.source) for e in system.elements] == [
        (name, f"resources/{fmu}") for name, fmu in SYSTEM_COMPONENTS.items()]
    assert [(c.name, c.kind) for c in system.connectors] == [(n, "input") for n in SYSTEM_INPUTS]
    assert len(system.connections) == len(SYSTEM_CONNECTIONS)
    (binding,) = system.parameterBindings
    assert binding.source == "resources/combined.ssv"
    assert binding.parameterValues[0].name == "combined"
    for name in SCENARIOS:
        ps = read_ssv(str(ssp_path), resource=f"resources/{name}.ssv", validate=True)
        assert ps.name == name and len(ps.parameters) == len(SCENARIOS[name])


def test_the_shipped_system_checks_clean(ssp_path, ssp_folder):
    for path in (ssp_path, ssp_folder, ssp_folder / "SystemStructure.ssd"):
        with open_system(path, check=False) as system:
            assert check_system(system) == []


def test_the_archive_is_written_next_to_the_fmus_by_default(fmu_dir, tmp_path):
    import shutil
    fmus = tmp_path / "fmus"
    shutil.copytree(fmu_dir, fmus, ignore=shutil.ignore_patterns("*.ssp"))
    path = write_system_ssp(fmus)
    assert path == fmus / "FullVehicle.ssp"
    with open_system(path) as system:
        assert system.default_parameter_set == "combined"


def _libcosim():
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    return CosimExecution


@pytest.mark.libcosim
@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "libcosim's SSP parser (libcosimpy 0.0.6) requires startElement and endElement on every "
    "connection ('No such node (<xmlattr>.startElement)'), so it cannot read connections from "
    "system connectors; the archive carries FlatRoad.ssd for it"))
def test_libcosim_reads_system_structure(ssp_folder):
    CosimExecution = _libcosim()
    from libcosimpy._internal import get_last_error_message
    try:
        CosimExecution.from_ssp_file(ssp_path=str(ssp_folder), step_size=1_000_000)
    except AssertionError:  # libcosimpy's only signal; the reason is libcosim's last error
        if "startElement" not in get_last_error_message():
            pytest.fail(f"libcosim refused the SSP for another reason: "
                        f"{get_last_error_message()}")
        raise


@pytest.mark.libcosim
def test_libcosim_runs_the_flat_road_variant_with_the_default_scenario(ssp_folder):
    CosimExecution = _libcosim()
    from libcosimpy.CosimObserver import CosimObserver
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp_folder / FLAT_ROAD_SSD),
                                      step_size=1_000_000)  # 1 ms in ns
    assert ex.num_slaves() == len(SYSTEM_COMPONENTS)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    assert ex.simulate_until(100_000_000)  # 0.1 s

    def refs(name):
        index = ex.slave_index_from_instance_name(name)
        return index, {v.name.decode(): v.reference for v in ex.slave_variables(index)}

    vehicle, v = refs("vehicle")
    damper, d = refs("damper_FL")
    controller, c = refs("controller")
    # the default scenario (combined), bound per component in the variant, was applied
    assert obs.last_real_values(vehicle, [v["passive_damping"]]) == [0.0]
    assert obs.last_boolean_values(damper, [d["passive"]]) == [False]
    # libcosim drops FMI 2.0 Enumeration variables ("Enumeration variable type not
    # supported ... will be ignored"): the variant leaves them out of its bindings and the
    # controller runs at their start values, the default scenario's (cosim.car.system)
    assert "strategy" not in c and "body_input" not in c and "alpha" in c
    # flat road, static equilibrium: nothing moves
    z = obs.last_real_values(vehicle, [v[n] for n in ("z_g", "theta", "phi", "z_us_FL")])
    assert np.allclose(z, 0.0, atol=1e-12)


def test_the_variant_for_libcosim_binds_no_enumeration(ssp_folder):
    """libcosim (libcosimpy 0.0.6) aborts the process on an ssv:Enumeration value or an
    ssc:Enumeration connector: neither may be in the SSDs it reads."""
    from lxml import etree
    text = (ssp_folder / FLAT_ROAD_SSD).read_text()
    assert "Enumeration" not in text and 'name="strategy"' not in text
    assert "Enumeration" not in (ssp_folder / "SystemStructure.ssd").read_text()
    # what it binds is the default scenario but the enumerations, the controller's strategy
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    root = etree.parse(str(ssp_folder / FLAT_ROAD_SSD)).getroot()
    bound = {(c.get("name"), p.get("name"))
             for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", ns)
             for p in c.iterfind(".//ssv:Parameter", ns)}
    assert bound == set(SCENARIOS["combined"]) - {("controller", "strategy")}
    # our reader takes the binding and resources/combined.ssv, which has the strategy, as
    # one set
    with open_system(ssp_folder / FLAT_ROAD_SSD, check=False) as system:
        assert system.parameter_sets["combined"] == SCENARIOS["combined"]


def test_fmpy_parameter_set_gives_simulate_ssp_the_item_values(ssp_path):
    from fmpy.ssp.ssd import read_ssv

    from cosim.car.system import fmpy_parameter_set
    # the file has the item's name; simulate_ssp sets an Enumeration with int(value)
    raw = {p.name: (p.type, p.value)
           for p in read_ssv(str(ssp_path), resource="resources/groundhook.ssv").parameters}
    assert raw["controller.strategy"] == ("Enumeration", "groundhook")
    converted = {p.name: p.value for p in fmpy_parameter_set(ssp_path, "groundhook").parameters}
    assert converted["controller.strategy"] == 3  # control_laws.Strategy.GROUNDHOOK
    assert converted["damper_FL.passive"] is False


def test_fmpys_simulate_ssp_runs_the_system(ssp_path):
    from fmpy.ssp.simulation import simulate_ssp

    from cosim.car.system import fmpy_parameter_set

    def run(scenario, road):
        ps = fmpy_parameter_set(ssp_path, scenario)
        return simulate_ssp(str(ssp_path), stop_time=0.05, step_size=0.001, parameter_set=ps,
                            input={"road_FL": lambda t: road})

    flat = run("passive", 0.0)
    assert np.allclose(flat["vehicle.z_g"], 0.0, atol=1e-12)  # at rest on a flat road
    passive, combined = run("passive", 0.01), run("combined", 0.01)
    assert passive["vehicle.road_FL"][-1] == 0.01
    assert passive["vehicle.z_us_FL"][-1] > 0.0  # the wheel rides up the step
    # passive: a viscous damper; combined: the MR damper under control, not the same force
    assert passive["damper_FL.F"][-1] != pytest.approx(combined["damper_FL.F"][-1], rel=1e-3)
    # the strategy named in the .ssv reaches the FMU: passive commands i_passive (0 A)
    assert np.all(passive["controller.I_cmd_FL"] == 0.0)
    assert np.any(combined["controller.I_cmd_FL"] > 0.0)
