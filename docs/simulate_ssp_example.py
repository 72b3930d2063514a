"""Run the self-contained system fmus/FullVehicleRoad.ssp with fmpy's simulate_ssp and print
the RMS body accelerations our master and libcosim give; no code of this project is needed.

    python docs/simulate_ssp_example.py [fmus/FullVehicleRoad.ssp] [duration in s] [scenario]
"""
import io
import math
import sys
import zipfile

from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

ssp = sys.argv[1] if len(sys.argv) > 1 else "fmus/FullVehicleRoad.ssp"
duration = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
scenario = sys.argv[3] if len(sys.argv) > 3 else "combined"
step = 0.001  # [s] the communication step our master and libcosim use: the controller
#               samples every 1 ms (its sample_period) and the road is recorded at 1 ms

# simulate_ssp ignores the SSD's parameter bindings: without parameter_set every FMU runs on
# its own start values (the vehicle with its own passive damping, not the MR dampers), the
# a_g RMS 1.095 m/s2 of a plain call. The scenarios are the archive's resources/<name>.ssv.
parameter_set = read_ssv(ssp, resource=f"resources/{scenario}.ssv")

# read_ssv gives every value as a string, and simulate_ssp sets a Boolean as value != 0.0
# (so "false" would be true) and an Enumeration as int(value) (an item name fails): convert
# them, an Enumeration item to its value from the FMU's model description
sources = {c.name: c.source for c in read_ssd(ssp).system.elements}
convert = {"Real": float, "Integer": int, "Boolean": lambda s: s in ("true", "1")}
with zipfile.ZipFile(ssp) as archive:
    for p in parameter_set.parameters:
        if p.type == "Enumeration":
            component, name = p.name.split(".", 1)
            md = read_model_description(io.BytesIO(archive.read(sources[component])))
            variable = next(v for v in md.modelVariables if v.name == name)
            p.value = int(next(i.value for i in variable.declaredType.items
                               if i.name == p.value))
        else:
            p.value = convert.get(p.type, str)(p.value)

# simulate_ssp advances time by adding the step and steps while time < stop_time: 2000
# additions of 0.001 end just below 2, so stop_time=2 would make a 2001st step. Half a
# step below the end makes exactly n steps.
n_steps = round(duration / step)
rows = simulate_ssp(ssp, stop_time=(n_steps - 0.5) * step, step_size=step,
                    parameter_set=parameter_set)
# it records after each step but labels the row with the step's start: row j holds the
# values at t_(j+1), so the rows are t_1 .. t_n, the points after t0 our master records

for name in ("a_g", "alpha_theta", "alpha_phi"):  # heave [m/s2], pitch, roll [rad/s2]
    values = rows[f"vehicle.{name}"]
    rms = math.sqrt(sum(v * v for v in values) / len(values))
    print(f"RMS vehicle.{name} over {duration:g} s: {rms:.6g}")
