"""The system as data (cosim.car.system), its SSP files, and every error path of cosim.engine.ssp.

Faulty systems are made by writing the good SSP with `write_system_ssp` and editing the
text of its SSD (or of an .ssv) to inject one fault each.
"""
import re
import shutil
import tempfile
import zipfile
from pathlib import Path

import pytest

from cosim.car import system as ssp
from cosim.car.system import (CONTROLLER_SIGNALS, DEFAULT_SCENARIO, FLAT_ROAD_SSD, SCENARIOS,
                       STRATEGIES, SYSTEM_COMPONENTS, SYSTEM_CONNECTIONS, SYSTEM_INPUTS,
                       build_system_ssp, write_system_ssp)
from cosim.engine.ssp import (Component, Connection, Problem, System, check_system, open_system,
                              parameter_set)
from cosim.errors import SystemDescriptionError

pytestmark = pytest.mark.fmu
CORNERS = ("FL", "FR", "RL", "RR")


@pytest.fixture(scope="module")
def good_ssp(fmu_dir, tmp_path_factory) -> Path:
    return write_system_ssp(fmu_dir, tmp_path_factory.mktemp("ssp") / "FullVehicle.ssp")


@pytest.fixture
def system_dir(good_ssp, tmp_path) -> Path:
    """The good SSP unpacked into a folder of its own, to be edited."""
    folder = tmp_path / "system"
    with zipfile.ZipFile(good_ssp) as z:
        z.extractall(folder)
    return folder


def edit(folder: Path, old: str, new: str, file: str = "SystemStructure.ssd") -> Path:
    """Replace the first ``old`` in ``folder/file`` by ``new`` (``old`` must be there)."""
    path = folder / file
    text = path.read_text(encoding="utf-8")
    assert old in text, f"{old!r} not in {file}"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return folder


def connection(start_element, start_connector, end_element, end_connector) -> str:
    start = f'startElement="{start_element}" ' if start_element else ""
    return (f'<ssd:Connection {start}startConnector="{start_connector}" '
            f'endElement="{end_element}" endConnector="{end_connector}"/>')


def problems_of(folder: Path, **kwargs) -> list:
    with open_system(folder, check=False) as system:
        return [str(p) for p in check_system(system, **kwargs)]


def zipped(folder: Path, out: Path) -> Path:
    with zipfile.ZipFile(out, "w") as z:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                z.write(path, path.relative_to(folder).as_posix())
    return out


# --------------------------------------------------------------------------- the data


def test_the_system_has_the_six_components_and_their_fmus():
    assert SYSTEM_COMPONENTS == {
        "vehicle": "VehiclePlant.fmu", "damper_FL": "MRDamper.fmu",
        "damper_FR": "MRDamper.fmu", "damper_RL": "MRDamper.fmu",
        "damper_RR": "MRDamper.fmu", "controller": "SuspensionController.fmu"}
    assert SYSTEM_INPUTS == ("road_FL", "road_FR", "road_RL", "road_RR")


def test_connections_follow_the_signal_flow_and_drive_each_input_once():
    ends = [(c.end_element, c.end_connector) for c in SYSTEM_CONNECTIONS]
    assert len(ends) == len(set(ends))
    links = {str(c) for c in SYSTEM_CONNECTIONS}
    for c in CORNERS:
        assert {f"road_{c} -> vehicle.road_{c}",
                f"vehicle.defl_{c} -> damper_{c}.defl",
                f"vehicle.defl_rate_{c} -> damper_{c}.defl_rate",
                f"damper_{c}.F -> vehicle.F_damper_{c}",
                f"controller.I_cmd_{c} -> damper_{c}.I_cmd"} <= links
    for name in CONTROLLER_SIGNALS:  # every controller input from the output of that name
        assert f"vehicle.{name} -> controller.{name}" in links
    assert len(SYSTEM_CONNECTIONS) == 4 + 4 * 4 + len(CONTROLLER_SIGNALS)


@pytest.mark.parametrize("name, strategy, passive", [
    ("passive", 0, True), ("skyhook", 1, False), ("combined", 2, False),
    ("groundhook", 3, False), ("hybrid", 4, False)])
def test_each_scenario_sets_strategy_dampers_and_no_double_damping(name, strategy, passive):
    values = SCENARIOS[name]
    assert values[("controller", "strategy")] == strategy == STRATEGIES[name]
    assert values[("vehicle", "passive_damping")] == 0.0  # the dampers carry the damping
    for c in CORNERS:
        assert values[(f"damper_{c}", "passive")] is passive
    assert DEFAULT_SCENARIO == "combined"


def test_the_strategy_names_are_the_controller_fmus_items(fmu_dir):
    from fmpy import read_model_description
    md = read_model_description(str(fmu_dir / "SuspensionController.fmu"))
    strategy = next(v for v in md.modelVariables if v.name == "strategy")
    assert {i.name: int(i.value) for i in strategy.declaredType.items} == STRATEGIES


# --------------------------------------------------------------------------- writing


def test_write_system_ssp_packs_ssd_fmus_and_one_ssv_per_scenario(fmu_dir, tmp_path):
    fmus = tmp_path / "fmus"
    shutil.copytree(fmu_dir, fmus, ignore=shutil.ignore_patterns("*.ssp"))
    path = write_system_ssp(fmus)
    assert path == fmus / "FullVehicle.ssp"
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    assert names[0] == "SystemStructure.ssd"
    assert sorted(names) == sorted(
        ["SystemStructure.ssd", FLAT_ROAD_SSD, "resources/VehiclePlant.fmu",
         "resources/MRDamper.fmu", "resources/SuspensionController.fmu"]
        + [f"resources/{s}.ssv" for s in SCENARIOS])


def test_the_archive_is_rewritten_only_when_its_content_changes(fmu_dir, tmp_path,
                                                                 monkeypatch):
    out = tmp_path / "FullVehicle.ssp"
    assert build_system_ssp(fmu_dir, out) == (out, True)
    before = out.stat().st_mtime_ns
    assert build_system_ssp(fmu_dir, out) == (out, False)
    assert out.stat().st_mtime_ns == before
    assert write_system_ssp(fmu_dir, out) == out
    monkeypatch.setitem(ssp.SCENARIOS, "soft", {("controller", "strategy"): 1,
                                                ("controller", "alpha"): 0.5})
    assert build_system_ssp(fmu_dir, out) == (out, True)
    with zipfile.ZipFile(out) as z:
        assert "resources/soft.ssv" in z.namelist()
    assert [p.name for p in tmp_path.iterdir()] == ["FullVehicle.ssp"]  # no temp file left


def test_files_use_the_ssp_prefixes_and_pass_fmpys_schemas(system_dir):
    from fmpy.ssp.ssd import validate_tree
    from lxml import etree
    for name in ("SystemStructure.ssd", FLAT_ROAD_SSD):
        text = (system_dir / name).read_text()
        assert text.startswith("<?xml version='1.0' encoding='UTF-8'?>\n"
                               "<ssd:SystemStructureDescription")
        assert 'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"' in text
        assert 'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"' in text
        validate_tree(etree.parse(str(system_dir / name)).getroot(),
                      "SystemStructureDescription.xsd")
    for scenario in SCENARIOS:
        file = system_dir / "resources" / f"{scenario}.ssv"
        assert "<ssv:ParameterSet" in file.read_text()
        validate_tree(etree.parse(str(file)).getroot(), "SystemStructureParameterValues.xsd")


def test_parameter_sets_carry_the_fmu_types(system_dir):
    text = (system_dir / "resources" / "passive.ssv").read_text()
    assert re.search(r'name="damper_FL.passive">\s*<ssv:Boolean value="true"/>', text)
    # an FMI Enumeration by its item's name (SSP 1.0, SystemStructureParameterValues.xsd:
    # "the value of the parameter as the enumeration item name")
    assert re.search(r'name="controller.strategy">\s*<ssv:Enumeration value="passive"/>', text)
    assert re.search(r'name="vehicle.passive_damping">\s*<ssv:Real value="0.0"/>', text)
    ssd = (system_dir / "SystemStructure.ssd").read_text()
    assert '<ssd:ParameterBinding source="resources/combined.ssv"/>' in ssd


def test_connectors_are_those_the_model_descriptions_declare(system_dir):
    from fmpy import read_model_description
    with open_system(system_dir) as system:
        for name, fmu in SYSTEM_COMPONENTS.items():
            md = read_model_description(str(system_dir / "resources" / fmu))
            # no connector for an FMI Enumeration: libcosim aborts on ssc:Enumeration
            expected = {v.name: (v.causality, v.type) for v in md.modelVariables
                        if v.causality in ("input", "output", "parameter")
                        and v.type != "Enumeration"}
            assert system.ssd_connectors[name] == expected
        assert system.ssd_connectors[None] == {n: ("input", "Real") for n in SYSTEM_INPUTS}


def test_the_writer_refuses_a_system_that_does_not_fit_the_fmus(fmu_dir, tmp_path,
                                                                monkeypatch):
    bad = SYSTEM_CONNECTIONS + (Connection("vehicle", "defl_FL", "damper_FL", "defl_rat"),)
    monkeypatch.setattr(ssp, "SYSTEM_CONNECTIONS", bad)
    out = tmp_path / "FullVehicle.ssp"
    with pytest.raises(SystemDescriptionError,
                       match=r"damper_FL\.defl_rat: unknown variable in MRDamper\.fmu .*did "
                             r"you mean 'defl_rate'\?"):
        write_system_ssp(fmu_dir, out)
    assert not out.exists()


def test_the_writer_names_a_missing_fmu_and_writes_nothing(fmu_dir, tmp_path):
    fmus = tmp_path / "fmus"
    shutil.copytree(fmu_dir, fmus, ignore=shutil.ignore_patterns("*.ssp"))
    (fmus / "SuspensionController.fmu").unlink()
    with pytest.raises(SystemDescriptionError) as info:
        write_system_ssp(fmus)
    assert "controller: FMU file not found: SuspensionController.fmu" in str(info.value)
    assert str(fmus) in str(info.value)
    assert not (fmus / "FullVehicle.ssp").exists()


# --------------------------------------------------------------------------- reading


def test_ssp_folder_and_bare_ssd_give_the_same_system(good_ssp, system_dir):
    def summary(s):
        return (s.name, [c.name for c in s.components], [c.fmu.name for c in s.components],
                s.connections, s.inputs, s.parameter_sets, s.default_parameter_set)
    with open_system(good_ssp) as a, open_system(system_dir) as b, \
            open_system(system_dir / "SystemStructure.ssd") as c:
        assert summary(a) == summary(b) == summary(c)
        assert a.connections == SYSTEM_CONNECTIONS
        assert all(comp.fmu.is_absolute() and comp.fmu.is_file() for comp in a.components)
        assert a.parameter_sets == {name: dict(v) for name, v in SCENARIOS.items()}
        assert a.default_parameter_set == "combined"


def test_the_temporary_folder_is_removed_after_use_and_after_errors(good_ssp, tmp_path):
    temp = tmp_path / "temp"
    temp.mkdir()
    with open_system(good_ssp, temp_dir=temp) as system:
        assert system.root.parent == temp and system.root.is_dir()
    assert list(temp.iterdir()) == []

    with pytest.raises(RuntimeError):
        with open_system(good_ssp, temp_dir=temp):
            raise RuntimeError("the master failed")
    assert list(temp.iterdir()) == []

    folder = tmp_path / "bad"
    with zipfile.ZipFile(good_ssp) as z:
        z.extractall(folder)
    edit(folder, 'endConnector="defl"/>', 'endConnector="defl_x"/>')
    bad = zipped(folder, tmp_path / "bad.ssp")
    with pytest.raises(SystemDescriptionError, match="defl_x"):
        with open_system(bad, temp_dir=temp):
            pass
    assert list(temp.iterdir()) == []


def test_no_temporary_folder_is_left_in_the_default_temp_dir(good_ssp, tmp_path):
    def ours():
        return {p.name for p in Path(tempfile.gettempdir()).glob("mrsc_ssp_*")}
    before = ours()
    (tmp_path / "x.ssp").write_bytes(b"not a zip")
    with pytest.raises(SystemDescriptionError):
        with open_system(tmp_path / "x.ssp"):
            pass
    with open_system(good_ssp):
        pass
    assert ours() == before


def test_a_missing_path_raises_file_not_found_naming_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.ssp"):
        with open_system(tmp_path / "nowhere.ssp"):
            pass


def test_a_file_that_is_not_a_zip_is_named(tmp_path):
    path = tmp_path / "FullVehicle.ssp"
    path.write_text("<xml/>")
    with pytest.raises(SystemDescriptionError,
                       match=r"FullVehicle\.ssp: 1 problem .*\n  not a zip archive"):
        with open_system(path):
            pass


def test_a_zip_without_system_structure_is_named(tmp_path):
    path = tmp_path / "empty.ssp"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("resources/MRDamper.fmu", b"")
    with pytest.raises(SystemDescriptionError,
                       match=r"empty\.ssp.*\n  not an SSP: no SystemStructure\.ssd at the root "
                             r"of the archive \(it holds: resources/MRDamper\.fmu\)"):
        with open_system(path):
            pass


def test_a_folder_without_system_structure_is_named(tmp_path):
    with pytest.raises(SystemDescriptionError, match="no SystemStructure.ssd in this folder"):
        with open_system(tmp_path):
            pass


def test_xml_that_is_not_well_formed_is_named_with_lxmls_message(system_dir, tmp_path):
    edit(system_dir, "</ssd:Elements>", "</ssd:Element>")
    with pytest.raises(SystemDescriptionError,
                       match=r"SystemStructure\.ssd: not well-formed XML: Opening and ending "
                             r"tag mismatch"):
        with open_system(zipped(system_dir, tmp_path / "bad.ssp")):
            pass


def test_xml_that_fails_the_schema_is_named_with_the_schema_message(system_dir):
    edit(system_dir, '<ssd:Connector name="F" kind="output">',
         '<ssd:Connector name="F" kind="outlet">')
    with pytest.raises(SystemDescriptionError,
                       match=r"SystemStructure\.ssd: fails the SSP 1\.0 schema "
                             r"\(SystemStructureDescription\.xsd\): ERROR \(line \d+, column "
                             r"\d+\): .*'outlet'"):
        with open_system(system_dir):
            pass


def test_a_parameter_set_that_fails_the_schema_is_named(system_dir):
    edit(system_dir, '<ssv:Boolean value="true"/>', '<ssv:Boolean value="yes"/>',
         file="resources/passive.ssv")
    with pytest.raises(SystemDescriptionError,
                       match=r"resources/passive\.ssv: fails the SSP 1\.0 schema "
                             r"\(SystemStructureParameterValues\.xsd\): .*'yes'"):
        with open_system(system_dir):
            pass


def test_a_bound_parameter_file_that_is_missing_is_named(system_dir):
    (system_dir / "resources" / "combined.ssv").unlink()
    with pytest.raises(SystemDescriptionError,
                       match=r"ParameterBinding source 'resources/combined\.ssv' not found"):
        with open_system(system_dir):
            pass


def test_a_component_that_is_not_an_fmu_is_refused(system_dir):
    edit(system_dir, 'name="controller" type="application/x-fmu-sharedlibrary"',
         'name="controller" type="application/x-ssp-package"')
    with pytest.raises(SystemDescriptionError,
                       match=r"controller: component type 'application/x-ssp-package' is not "
                             r"supported \(only 'application/x-fmu-sharedlibrary'\)"):
        with open_system(system_dir):
            pass


def test_open_system_checks_and_reports_every_problem_at_once(system_dir):
    edit(system_dir, connection("vehicle", "defl_rate_FL", "damper_FL", "defl_rate"),
         connection("vehicle", "defl_rate_FL", "damper_FL", "defl_rat"))
    edit(system_dir, connection("damper_RR", "F", "vehicle", "F_damper_RR"),
         connection("damper_RR", "F", "vehicle", "F_damper_RX"))
    with pytest.raises(SystemDescriptionError) as info:
        with open_system(system_dir):
            pass
    lines = str(info.value).splitlines()
    assert lines[0] == f"{system_dir}: 2 problems in the system description:"
    assert [str(p) for p in info.value.problems] == [line.strip() for line in lines[1:]]
    # (the inputs the two connections no longer drive keep their start values: no problem)
    assert {(p.element, p.connector) for p in info.value.problems} == {
        ("damper_FL", "defl_rat"), ("vehicle", "F_damper_RX")}


# --------------------------------------------------------------------------- checking


def test_the_shipped_system_has_no_problem(good_ssp):
    with open_system(good_ssp, check=False) as system:
        assert check_system(system) == []


def test_a_missing_fmu_file_names_the_component_and_the_path(system_dir):
    (system_dir / "resources" / "MRDamper.fmu").unlink()
    got = problems_of(system_dir)
    assert got == [f"damper_{c}: FMU file not found: resources/MRDamper.fmu" for c in CORNERS]


def test_an_unreadable_fmu_is_named(system_dir):
    (system_dir / "resources" / "MRDamper.fmu").write_bytes(b"not a zip")
    got = problems_of(system_dir)
    assert len(got) == 4
    assert got[0].startswith("damper_FL: cannot read the model description of "
                             "resources/MRDamper.fmu: BadZipFile")


def test_an_unknown_variable_is_named_with_a_suggestion(system_dir):
    edit(system_dir, connection("vehicle", "defl_rate_FL", "damper_FL", "defl_rate"),
         connection("vehicle", "defl_rate_FL", "damper_FL", "defl_rat"))
    assert problems_of(system_dir) == [
        "damper_FL.defl_rat: unknown variable in resources/MRDamper.fmu (in connection "
        "vehicle.defl_rate_FL -> damper_FL.defl_rat); did you mean 'defl_rate'?"]


def test_an_unknown_component_is_named_with_a_suggestion(system_dir):
    edit(system_dir, connection("vehicle", "defl_FL", "damper_FL", "defl"),
         connection("vehicle", "defl_FL", "dampr_FL", "defl"))
    got = problems_of(system_dir)
    assert got[0] == (
        "dampr_FL.defl: unknown component 'dampr_FL' (in connection vehicle.defl_FL -> "
        "dampr_FL.defl); did you mean 'damper_FL'? (components: vehicle, damper_FL, "
        "damper_FR, damper_RL, damper_RR, controller)")
    assert len(got) == 1


def test_a_connection_to_an_output_is_refused_in_libcosims_words(system_dir):
    edit(system_dir, connection("vehicle", "defl_FL", "damper_FL", "defl"),
         connection("vehicle", "defl_FL", "damper_FL", "F"))
    got = problems_of(system_dir)
    assert got[0] == (
        "damper_FL.F: Only variables with causality 'input' may be used as target variables "
        "in a connection; this one has causality 'output' (in connection vehicle.defl_FL -> "
        "damper_FL.F)")


def test_a_connection_to_a_parameter_is_refused(system_dir):
    edit(system_dir, connection("vehicle", "defl_FL", "damper_FL", "defl"),
         connection("vehicle", "defl_FL", "damper_FL", "passive_damping"))
    got = problems_of(system_dir)
    assert got[0].startswith("damper_FL.passive_damping: Only variables with causality "
                             "'input' may be used as target variables in a connection; this "
                             "one has causality 'parameter'")


def test_a_connection_from_an_input_is_refused(system_dir):
    edit(system_dir, connection("vehicle", "defl_FL", "damper_FL", "defl"),
         connection("damper_FR", "I_cmd", "damper_FL", "defl"))
    got = problems_of(system_dir)
    assert got == [
        "damper_FR.I_cmd: Only variables with causality 'output' or 'calculated parameter' "
        "may be used as source variables in a connection; this one has causality 'input' "
        "(in connection damper_FR.I_cmd -> damper_FL.defl)"]


def test_a_type_mismatch_is_named(system_dir):
    edit(system_dir, '<ssd:Connector name="road_FL" kind="input" description="Road '
                     'displacement under the FL tyre, positive up">\n        <ssc:Real unit="m"/>',
         '<ssd:Connector name="road_FL" kind="input">\n        <ssc:Boolean/>')
    assert problems_of(system_dir) == [
        "vehicle.road_FL: Variable types differ: road_FL is Boolean, vehicle.road_FL is Real "
        "(in connection road_FL -> vehicle.road_FL)"]


def test_a_type_mismatch_between_components_is_named(fmu_dir):
    bad = SYSTEM_CONNECTIONS + (Connection("vehicle", "z_g", "controller", "use_observer"),)
    system = System("s", fmu_dir, ssp.project_system(fmu_dir).components, bad,
                    SYSTEM_INPUTS, {}, None)
    got = [str(p) for p in check_system(system)]
    assert ("controller.use_observer: Variable types differ: vehicle.z_g is Real, "
            "controller.use_observer is Boolean (in connection vehicle.z_g -> "
            "controller.use_observer)") in got


def test_an_input_connected_twice_is_named(system_dir):
    extra = connection("vehicle", "defl_FR", "damper_FL", "defl")
    edit(system_dir, "</ssd:Connections>", f"  {extra}\n    </ssd:Connections>")
    assert problems_of(system_dir) == [
        "damper_FL.defl: input connected 2 times, from vehicle.defl_FL, vehicle.defl_FR; an "
        "input takes exactly one connection"]


def test_an_unconnected_input_is_no_problem_and_is_listed_with_its_start(system_dir):
    # FMI 2.0 and SSP 1.0 let an input keep its start value
    from cosim.engine.connections import unconnected_inputs
    from fmpy import read_model_description
    edit(system_dir, connection("controller", "I_cmd_RL", "damper_RL", "I_cmd"), "")
    assert problems_of(system_dir) == []
    with open_system(system_dir) as system:
        variables = {c.name: {v.name: v for v in read_model_description(str(c.fmu))
                              .modelVariables} for c in system.components}
        free = unconnected_inputs(system, variables)
    assert [(c, v) for c, v, _ in free] == [("damper_RL", "I_cmd")]
    assert free[0][2] == float(variables["damper_RL"]["I_cmd"].start)


def test_a_system_input_that_drives_nothing_is_named(system_dir):
    edit(system_dir, connection(None, "road_RR", "vehicle", "road_RR"), "")
    assert problems_of(system_dir) == ["road_RR: system input connector drives nothing"]


def test_a_connection_from_an_unknown_system_connector_is_named(system_dir):
    edit(system_dir, connection(None, "road_RR", "vehicle", "road_RR"),
         connection(None, "road_XX", "vehicle", "road_RR"))
    got = problems_of(system_dir)
    assert got[0] == ("road_XX: unknown system input connector (in connection road_XX -> "
                      "vehicle.road_RR); did you mean 'road_RR'? (system inputs: road_FL, "
                      "road_FR, road_RL, road_RR)")


def test_an_ssd_connector_that_disagrees_with_the_fmu_is_named(system_dir):
    edit(system_dir, '<ssd:Connector name="F" kind="output">\n            <ssc:Real unit="N"/>',
         '<ssd:Connector name="F" kind="input">\n            <ssc:Integer/>')
    assert problems_of(system_dir) == [
        "damper_FL.F: SSD connector has kind 'input' but resources/MRDamper.fmu declares "
        "causality 'output'",
        "damper_FL.F: SSD connector has type Integer but resources/MRDamper.fmu declares Real"]


def ssv_edit(system_dir, old, new, scenario="passive"):
    return edit(system_dir, old, new, file=f"resources/{scenario}.ssv")


def test_a_parameter_of_an_unknown_component_is_named(system_dir):
    ssv_edit(system_dir, 'name="damper_RR.passive"', 'name="gearbox.passive"')
    assert problems_of(system_dir) == [
        "gearbox.passive: unknown component 'gearbox' in parameter set 'passive' (components: "
        "vehicle, damper_FL, damper_FR, damper_RL, damper_RR, controller)"]


def test_an_unknown_parameter_is_named_with_a_suggestion(system_dir):
    ssv_edit(system_dir, 'name="damper_RR.passive"', 'name="damper_RR.pasive"')
    assert problems_of(system_dir) == [
        "damper_RR.pasive: unknown variable in resources/MRDamper.fmu in parameter set "
        "'passive'; did you mean 'passive'?"]


def test_a_parameter_set_that_sets_a_non_parameter_is_named(system_dir):
    ssv_edit(system_dir, 'name="vehicle.passive_damping"', 'name="vehicle.z_g"')
    assert problems_of(system_dir) == [
        "vehicle.z_g: in parameter set 'passive': not a parameter (causality 'output', "
        "variability 'continuous'); only variables with causality 'parameter' may be set"]


def test_a_parameter_value_of_the_wrong_type_is_named(system_dir):
    ssv_edit(system_dir, '<ssv:Boolean value="true"/>', '<ssv:Real value="1.0"/>')
    ssv_edit(system_dir, '<ssv:Enumeration value="passive"/>', '<ssv:Boolean value="false"/>')
    assert problems_of(system_dir) == [
        "damper_FL.passive: in parameter set 'passive': the value must be true or false "
        "(Boolean) but was 1.0",
        "controller.strategy: in parameter set 'passive': the value must be one of passive "
        "(0), skyhook (1), combined (2), groundhook (3), hybrid (4) (Enumeration) but was False"]


def test_a_parameter_value_out_of_range_is_named(system_dir):
    ssv_edit(system_dir, '<ssv:Real value="0.0"/>', '<ssv:Real value="-3.0"/>')
    ssv_edit(system_dir, '<ssv:Enumeration value="combined"/>',
             '<ssv:Enumeration value="sporty"/>', scenario="combined")
    ssv_edit(system_dir, '<ssv:Enumeration value="skyhook"/>', '<ssv:Integer value="7"/>',
             scenario="skyhook")
    items = "passive (0), skyhook (1), combined (2), groundhook (3), hybrid (4)"
    assert problems_of(system_dir) == [  # the bound (default) set comes first
        f"controller.strategy: in parameter set 'combined': the value must be one of {items} "
        "(Enumeration) but was 'sporty'",
        "vehicle.passive_damping: in parameter set 'passive': the value must be a finite "
        "number in [0.0, 1000000.0] (Real) but was -3.0",
        f"controller.strategy: in parameter set 'skyhook': the value must be one of {items} "
        "(Enumeration) but was 7"]


@pytest.mark.parametrize("text, value", [
    ('<ssv:Enumeration value="groundhook"/>', 3),  # SSP 1.0: the item's name
    ('<ssv:Enumeration value=" hybrid "/>', 4),
    ('<ssv:Integer value="1"/>', 1)])  # fmi2SetInteger's value, which other writers give
def test_an_enumeration_parameter_is_read_as_its_items_value(system_dir, text, value):
    # the item values of the paper's strategies, as control_laws.Strategy numbers them
    ssv_edit(system_dir, '<ssv:Enumeration value="skyhook"/>', text, scenario="skyhook")
    with open_system(system_dir) as system:
        assert system.parameter_sets["skyhook"][("controller", "strategy")] == value
        assert system.parameter_sets["passive"][("controller", "strategy")] == 0


def test_a_component_binding_and_a_file_of_its_name_are_one_set_if_they_agree(system_dir):
    # FlatRoad.ssd binds the default scenario per component but the FMI Enumerations (the
    # controller's strategy, which libcosim cannot set); resources/combined.ssv has them
    with open_system(system_dir / FLAT_ROAD_SSD, check=False) as system:
        assert system.parameter_sets["combined"] == SCENARIOS["combined"]
        assert system.default_parameter_set == "combined"
    # a value the two give differently is still a conflict, named with both origins
    edit(system_dir, '<ssv:Real value="0.0"/>', '<ssv:Real value="5.0"/>', file=FLAT_ROAD_SSD)
    with pytest.raises(SystemDescriptionError, match=r"parameter set name 'combined' is used "
                                                     r"by both FlatRoad\.ssd \(component "
                                                     r"bindings\) and resources/combined\.ssv"):
        with open_system(system_dir / FLAT_ROAD_SSD, check=False):
            pass


def test_the_default_scenario_must_leave_an_enumeration_at_its_start_for_libcosim(
        fmu_dir, tmp_path, monkeypatch):
    combined = {**SCENARIOS["combined"], ("controller", "strategy"): 1}
    monkeypatch.setitem(ssp.SCENARIOS, "combined", combined)
    with pytest.raises(ValueError, match=r"controller\.strategy: the combined scenario gives "
                                         r"'skyhook', the FMU's start value is 2; libcosim "
                                         r"cannot set an FMI Enumeration"):
        write_system_ssp(fmu_dir, tmp_path / "FullVehicle.ssp")
    assert not (tmp_path / "FullVehicle.ssp").exists()


def test_a_parameter_without_a_component_is_named(system_dir):
    ssv_edit(system_dir, 'name="vehicle.passive_damping"', 'name="passive_damping"')
    assert problems_of(system_dir) == [
        "passive_damping: in parameter set 'passive': names no component (names are "
        "<component>.<variable>)"]


def test_parameter_set_returns_a_copy_and_names_the_known_sets(good_ssp):
    with open_system(good_ssp) as system:
        values = parameter_set(system, "skyhook")
        assert values == SCENARIOS["skyhook"]
        values.clear()
        assert parameter_set(system, "skyhook") == SCENARIOS["skyhook"]
        assert parameter_set(system) == SCENARIOS["combined"]  # the SSD's default
        with pytest.raises(ValueError, match=r"unknown parameter set 'skyhok' in system "
                                             r"'FullVehicle'; did you mean 'skyhook'\?; known: "
                                             r"combined, groundhook, hybrid, passive, skyhook"):
            parameter_set(system, "skyhok")


# --------------------------------------------------------------------------- the data types


def test_problem_and_error_messages_name_the_location():
    assert str(Problem("damper_FL", "defl", "x")) == "damper_FL.defl: x"
    assert str(Problem("damper_FL", None, "x")) == "damper_FL: x"
    assert str(Problem(None, "road_FL", "x")) == "road_FL: x"
    assert str(Problem(None, None, "x")) == "x"
    error = SystemDescriptionError("a/b.ssp", [Problem("c", "v", "one"), Problem(None, None,
                                                                               "two")])
    assert str(error) == "a/b.ssp: 2 problems in the system description:\n  c.v: one\n  two"
    assert isinstance(error, ValueError) and len(error.problems) == 2
    assert str(Connection(None, "road_FL", "vehicle", "road_FL")) == "road_FL -> vehicle.road_FL"


def test_data_classes_are_frozen():
    c = Component("vehicle", Path("/x/VehiclePlant.fmu"))
    with pytest.raises(AttributeError):
        c.name = "other"
    with pytest.raises(AttributeError):
        Connection(None, "a", "b", "c").end_connector = "d"
