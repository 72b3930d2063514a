"""The build step without building an FMU: how an enumeration is declared in the completed
model description (the FMUs themselves: tests/integration/test_build.py)."""
import pytest


# ------------------------------------------------------------------------ enumerations

# pythonfmu 0.7's XML for a slave with an Integer parameter (it has no Enumeration class),
# a Real parameter and an output, as cosim.build.python_fmus receives it
_PYTHONFMU_XML = b"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{0}" generationTool="PythonFMU 0.7.0"
    variableNamingConvention="structured">
  <CoSimulation modelIdentifier="M" needsExecutionTool="true"/>
  <LogCategories><Category name="logAll"/></LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="mode" valueReference="0" causality="parameter" variability="fixed">
      <Integer start="{start}"/>
    </ScalarVariable>
    <ScalarVariable name="k" valueReference="1" causality="parameter" variability="fixed">
      <Real start="1.0"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>
"""


def _mode_table(start_items=(("slow", 1), ("fast", 2), ("off", 5)), type_name="Mode"):
    from cosim.build.fmi_glue.slave import Enumeration, Item, Var
    mode = Enumeration(type_name, tuple(Item(n, v, f"{n} mode") for n, v in start_items),
                       "Operating mode")
    return (Var("mode", "parameter", None, "Mode", type="Enumeration", enumeration=mode),
            Var("k", "parameter", "1", "Gain"), Var("y", "output", "m", "Out", depends=()))


def _completed(tmp_path, start=2, **table):
    from fmpy import read_model_description

    from cosim.build.python_fmus import complete_model_description
    xml = _PYTHONFMU_XML.replace(b"{start}", str(start).encode())
    out = complete_model_description(xml, _mode_table(**table), "0" * 8 + "-0000-0000-0000-"
                                     + "0" * 12, "1.0")
    path = tmp_path / "modelDescription.xml"
    path.write_bytes(out)
    # fmpy's reader checks the XML against the FMI 2.0 schema
    return out, read_model_description(str(path), validate=True)


def test_an_enumeration_is_declared_as_fmi_2_0_4_section_2_2_3_writes_it(tmp_path):
    from lxml import etree
    xml, md = _completed(tmp_path)
    root = etree.fromstring(xml)
    # schema order: UnitDefinitions, TypeDefinitions, LogCategories, DefaultExperiment, ...
    assert [c.tag for c in root] == ["CoSimulation", "UnitDefinitions", "TypeDefinitions",
                                     "LogCategories", "DefaultExperiment", "ModelVariables",
                                     "ModelStructure"]
    (simple,) = root.findall("TypeDefinitions/SimpleType")
    assert simple.get("name") == "Mode" and simple.get("description") == "Operating mode"
    assert [(i.get("name"), i.get("value"), i.get("description"))
            for i in simple.findall("Enumeration/Item")] == [
        ("slow", "1", "slow mode"), ("fast", "2", "fast mode"), ("off", "5", "off mode")]
    (typed,) = root.find("ModelVariables/ScalarVariable[@name='mode']")
    # the variable names its type; min and max are the item values' range
    assert typed.tag == "Enumeration" and dict(typed.attrib) == {
        "declaredType": "Mode", "start": "2", "min": "1", "max": "5"}
    mode = next(v for v in md.modelVariables if v.name == "mode")
    assert mode.type == "Enumeration" and mode.declaredType.name == "Mode"
    assert [(i.name, int(i.value)) for i in mode.declaredType.items] == [
        ("slow", 1), ("fast", 2), ("off", 5)]
    assert next(v for v in md.modelVariables if v.name == "k").type == "Real"


def test_an_enumeration_the_standard_does_not_allow_is_not_built(tmp_path):
    from cosim.build.fmi_glue.slave import Enumeration, Item, Var
    with pytest.raises(RuntimeError, match=r"mode: start value 3 is not an item of Mode"):
        _completed(tmp_path, start=3)  # FMI 2.0.4 2.2.7: the start value is an item
    with pytest.raises(RuntimeError, match=r"type name 'k' is the name of a variable"):
        _completed(tmp_path, type_name="k")  # 2.2.3: type names differ from variable names
    with pytest.raises(ValueError, match=r"item names and values must be unique"):
        Enumeration("Mode", (Item("a", 1), Item("b", 1)))  # 2.2.3: item values are unique
    with pytest.raises(ValueError, match=r"item names and values must be unique"):
        Enumeration("Mode", (Item("a", 1), Item("a", 2)))
    with pytest.raises(ValueError, match=r"names its enumeration type"):
        Var("mode", "parameter", type="Enumeration")


