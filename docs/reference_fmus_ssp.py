"""An SSP of the official FMI 2.0 Reference FMUs, run by our master and by libcosim.

    python docs/reference_fmus_ssp.py $REF/build2/fmus

Dahlquist's x feeds Feedthrough's continuous Float64 input, Stair's counter its Int32
input; Feedthrough's other inputs (a discrete Float64, Boolean, String, Enumeration) stay
unconnected (their start values hold). (libcosimpy 0.0.6 refused the same system with
VanDerPol's x0 also wired to the discrete Float64 input: "Unable to create execution", no
reason given.) Both masters run it with Jacobi at 0.1 s for 5 s
(Stair ends itself at 9 s) and the script prints the largest difference of every
Feedthrough output. Not a test: the Reference FMUs are built from their own repository,
which CI cannot fetch (docs/validate.md says how to build them).
"""
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="Ref">
  <ssd:System name="Ref">
    <ssd:Elements>
      <ssd:Component name="dahlquist" type="application/x-fmu-sharedlibrary" source="resources/Dahlquist.fmu">
        <ssd:Connectors><ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="stair" type="application/x-fmu-sharedlibrary" source="resources/Stair.fmu">
        <ssd:Connectors><ssd:Connector name="counter" kind="output"><ssc:Integer/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="feedthrough" type="application/x-fmu-sharedlibrary" source="resources/Feedthrough.fmu">
        <ssd:Connectors>
          <ssd:Connector name="Float64_continuous_input" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="Int32_input" kind="input"><ssc:Integer/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="dahlquist" startConnector="x" endElement="feedthrough" endConnector="Float64_continuous_input"/>
      <ssd:Connection startElement="stair" startConnector="counter" endElement="feedthrough" endConnector="Int32_input"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"""
OUTPUTS = ("Float64_continuous_output", "Int32_output", "Boolean_output")
H, DURATION = 0.1, 5.0


def main(fmus: Path) -> None:
    from cosim.engine.execution import simulate
    with tempfile.TemporaryDirectory() as tmp:
        ssp = Path(tmp) / "Reference.ssp"
        with zipfile.ZipFile(ssp, "w") as z:
            z.writestr("SystemStructure.ssd", SSD)
            for name in ("Dahlquist", "Stair", "Feedthrough"):
                z.write(fmus / f"{name}.fmu", f"resources/{name}.fmu")
        ours = simulate(ssp, duration=DURATION, step=H, algorithm="jacobi",
                        record=[f"feedthrough.{o}" for o in OUTPUTS])
        print(f"ours: status {ours.status}, unconnected inputs kept at their starts: "
              f"{sorted(ours.settings.unconnected_inputs)}")
        theirs = _libcosim(ssp, round(DURATION / H))
        for name, values in theirs.items():
            diff = np.max(np.abs(ours.data()[name][1:] - values))
            print(f"{name}: largest |ours - libcosim| = {diff:.3g} over {len(values)} steps")


def _libcosim(ssp: Path, n: int) -> dict:
    from libcosimpy.CosimEnums import CosimVariableType as T
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=round(H * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    index = ex.slave_index_from_instance_name("feedthrough")
    read = {T.REAL.value: obs.last_real_values, T.INTEGER.value: obs.last_integer_values,
            T.BOOLEAN.value: obs.last_boolean_values}
    refs = {v.name.decode(): (v.reference, v.type) for v in ex.slave_variables(index)}
    out = {f"feedthrough.{o}": np.empty(n) for o in OUTPUTS}
    for k in range(n):
        ex.step()
        for o in OUTPUTS:
            ref, kind = refs[o]
            out[f"feedthrough.{o}"][k] = float(read[kind](index, [ref])[0])
    return out


if __name__ == "__main__":
    main(Path(sys.argv[1]))
