"""The build step on the project's FMUs: incremental, the controller's enumerations, the
road mode."""
import json
import zipfile

import pytest

from cosim.build.common import BUILD_INFO, read_build_info
from cosim.build.python_fmus import FMUS, build_fmu, source_hash


@pytest.mark.fmu


@pytest.mark.fmu
def test_build_is_incremental_and_rebuilds_what_changed(tmp_path):
    spec = FMUS[1]  # the damper: smallest
    path, built = build_fmu(spec, tmp_path)
    assert built and path.exists()
    assert read_build_info(path)["source_hash"] == source_hash(spec)
    _, built = build_fmu(spec, tmp_path)
    assert not built  # nothing changed
    # an FMU built from other sources (here: its recorded hash altered) is rebuilt
    stale = tmp_path / "stale.fmu"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(stale, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == BUILD_INFO:
                data = json.dumps({"source_hash": "0" * 64}).encode()
            dst.writestr(item, data)
    stale.replace(path)
    _, built = build_fmu(spec, tmp_path)
    assert built
    _, built = build_fmu(spec, tmp_path, force=True)
    assert built


@pytest.mark.fmu
def test_the_controllers_choices_are_enumerations_with_the_control_laws_codes(fmu_dir):
    from fmpy import read_model_description
    md = read_model_description(str(fmu_dir / "SuspensionController.fmu"), validate=True)
    by = {v.name: v for v in md.modelVariables}
    items = {name: [(i.name, int(i.value)) for i in by[name].declaredType.items]
             for name in ("strategy", "body_input")}
    # the strategies of the paper (Sec. IV: passive baseline, skyhook eq. (12), the combined
    # controller) and of its future work (Sec. V.B), with the codes the FMU has always had
    assert items["strategy"] == [("passive", 0), ("skyhook", 1), ("combined", 2),
                                 ("groundhook", 3), ("hybrid", 4)]
    assert items["body_input"] == [("centre_of_gravity", 0), ("corners", 1)]
    assert by["strategy"].type == by["body_input"].type == "Enumeration"
    assert by["strategy"].start == "2" and by["body_input"].start == "0"  # combined, CG
    assert (by["strategy"].causality, by["strategy"].variability) == ("parameter", "fixed")
    assert [t.name for t in md.typeDefinitions] == ["Strategy", "BodyAccelerometers"]


@pytest.mark.fmu
def test_build_road_mode_sets_the_road_the_self_contained_system_plays(fmu_dir, tmp_path):
    """mr-cosim build --road-mode coherent: RoadPlayback.fmu holds the coherent road of the
    default settings, byte for byte as RoadProfile.to_csv writes it."""
    import shutil
    import zipfile

    from cosim.build.python_fmus import DEFAULT_ROAD, ROAD_TABLE, road_table_bytes
    from cosim.cli.main import main
    from cosim.car.road import generate_road
    out = tmp_path / "fmus"
    shutil.copytree(fmu_dir, out)
    assert main(["build", "--out", str(out), "--road-mode", "coherent"]) == 0
    want = road_table_bytes(generate_road(**{**DEFAULT_ROAD, "mode": "coherent"}))
    with zipfile.ZipFile(out / "RoadPlayback.fmu") as z:
        assert z.read(f"resources/{ROAD_TABLE}") == want
