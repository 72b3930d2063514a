"""The evidence that the native (C) twins compute what the Python twins compute.

``mr-cosim twins`` prints it; ``tests/integration/test_native.py`` holds the bounds:

* **open loop**: each FMU alone, fed the recorded inputs of a combined run of the Python car
  (so that no on/off switching can amplify a difference), both twins through the same
  driver (`open_loop`); per FMU the largest difference of any output divided by that
  output's RMS (bound: 1e-12);
* **closed loop, passive**: ``FullVehicleNative.ssp`` against ``FullVehicle.ssp`` (Gauss-
  Seidel) and ``FullVehicleRoadNative.ssp`` against ``FullVehicleRoad.ssp`` (Jacobi), the
  largest difference of any recorded series divided by its RMS (bound: 1e-9);
* **closed loop, controlled**: skyhook and combined over several road seeds, the largest
  relative difference of the RMS metrics (bound: 0.5 %: the on/off decisions of the
  controller can flip on a difference of 1e-13 and the runs then part).

The command is `cosim.cli.twins`.
"""
from __future__ import annotations

import shutil
from pathlib import Path
from typing import Dict, Optional

import numpy as np

from cosim.errors import UsageError
from cosim.car.constants import CORNERS
from cosim.car.system import CONTROLLER_SIGNALS

NAMES = ("VehiclePlant", "MRDamper", "SuspensionController", "RoadPlayback")
METRICS = ("body_acc_rms", "pitch_acc_rms", "roll_acc_rms", "tyre_load_rms")
#: What the recorded run records: every input of every FMU.
RECORD = (tuple(f"road_{c}" for c in CORNERS)
          + tuple(f"vehicle.{s}" for s in CONTROLLER_SIGNALS)
          + tuple(f"damper_{c}.F" for c in CORNERS)
          + tuple(f"controller.I_cmd_{c}" for c in CORNERS))


def _road(seed: int, duration: float, step: float):
    from cosim.car.road import RoadSpec
    return RoadSpec("D", 40.0, seed=seed, mode="delayed").for_run(duration, step)


def recorded_run(fmu_dir: Path, seed: int = 3, duration: float = 20.0,
                 step: float = 0.001) -> dict:
    """Every input of every FMU over a combined run of the Python car (`RECORD`)."""
    from cosim.car.experiment import run
    result = run(Path(fmu_dir) / "FullVehicle.ssp", scenario="combined",
                 road=_road(seed, duration, step), duration=duration, step=step,
                 record=RECORD)
    return result.data()


def inputs_of(name: str, data: dict) -> tuple:
    """``(inputs, parameters)`` of FMU ``name`` in the combined scenario, from a
    `recorded_run` (the front-left damper stands for the four)."""
    if name == "VehiclePlant":
        return ({f"road_{c}": data[f"road_{c}"] for c in CORNERS}
                | {f"F_damper_{c}": data[f"damper_{c}.F"] for c in CORNERS},
                {"passive_damping": 0.0})
    if name == "MRDamper":
        return ({"I_cmd": data["controller.I_cmd_FL"], "defl": data["vehicle.defl_FL"],
                 "defl_rate": data["vehicle.defl_rate_FL"]}, {})
    if name == "SuspensionController":
        return {s: data[f"vehicle.{s}"] for s in CONTROLLER_SIGNALS}, {"strategy": 2}
    if name == "RoadPlayback":
        return {}, {}
    raise UsageError(f"unknown FMU {name!r}; the FMUs are {', '.join(NAMES)}")


def open_loop(fmu: Path, inputs: Dict[str, np.ndarray], parameters: dict, n_steps: int,
              step: float) -> Dict[str, np.ndarray]:
    """Drive one FMU alone through fmpy: the parameters and row 0 of the inputs before
    initialisation, then before the step from ``t_k`` row ``k``; every output after
    initialisation (row 0) and after every step."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    from cosim.engine.archive import extract
    from cosim.engine.fmu import free_python_fmu, instantiate_python_fmu
    from cosim.engine.lifecycle import make_temporary_directory
    md = read_model_description(str(fmu))
    python_fmu = (md.generationTool or "").startswith("PythonFMU")
    unzip = extract(fmu, make_temporary_directory("twins") / "fmu", kind="FMU")
    inst = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName="twin")
    try:
        if python_fmu:  # counted: pythonfmu's PyState at process exit (cosim.engine.fmu)
            instantiate_python_fmu(inst.dll, inst.instantiate)
        else:
            inst.instantiate()
        variables = {v.name: v for v in md.modelVariables}
        for name, value in parameters.items():
            var = variables[name]
            if var.type == "Boolean":
                inst.setBoolean([var.valueReference], [bool(value)])
            elif var.type in ("Integer", "Enumeration"):  # FMI 2.0: an fmi2Integer
                inst.setInteger([var.valueReference], [int(value)])
            else:
                inst.setReal([var.valueReference], [float(value)])
        in_vrs = [variables[n].valueReference for n in inputs]
        table = (np.column_stack([np.asarray(v, dtype=float) for v in inputs.values()])
                 if inputs else None)
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        out_vrs = [v.valueReference for v in outputs]
        inst.setupExperiment(startTime=0.0)
        if in_vrs:
            inst.setReal(in_vrs, table[0].tolist())
        inst.enterInitializationMode()
        inst.exitInitializationMode()
        rows = [inst.getReal(out_vrs)]
        for k in range(n_steps):
            if in_vrs:
                inst.setReal(in_vrs, table[k].tolist())
            inst.doStep(k * step, step)
            rows.append(inst.getReal(out_vrs))
        inst.terminate()
        # fmi2FreeInstance itself: fmpy's freeInstance also closes the library, before the
        # PyState could be released
        if python_fmu:
            free_python_fmu(inst.dll, lambda: inst.fmi2FreeInstance(inst.component))
        else:
            inst.fmi2FreeInstance(inst.component)
    finally:
        inst.freeLibrary()
        shutil.rmtree(unzip.parent, ignore_errors=True)
    rows = np.array(rows)
    return {v.name: rows[:, j] for j, v in enumerate(outputs)}


def relative_differences(expected: Dict[str, np.ndarray], actual: Dict[str, np.ndarray]) -> dict:
    """``{name: max |actual - expected| / RMS(expected)}`` (0 where both are all zero; inf
    where only the expected series is)."""
    out = {}
    for name, a in expected.items():
        diff = float(np.max(np.abs(np.asarray(actual[name]) - a)))
        rms = float(np.sqrt(np.mean(np.square(a))))
        out[name] = diff / rms if rms > 0 else (0.0 if diff == 0 else float("inf"))
    return out


def open_loop_evidence(fmu_dir: Path, native_dir: Optional[Path] = None, seed: int = 3,
                       duration: float = 20.0, step: float = 0.001) -> dict:
    """Per FMU ``{"output": worst output, "difference_over_rms": its figure, "outputs": n}``."""
    fmu_dir = Path(fmu_dir)
    native_dir = Path(native_dir) if native_dir is not None else fmu_dir / "native"
    data = recorded_run(fmu_dir, seed, duration, step)
    n_steps = int(round(duration / step))
    out = {}
    for name in NAMES:
        inputs, parameters = inputs_of(name, data)
        python = open_loop(fmu_dir / f"{name}.fmu", inputs, parameters, n_steps, step)
        native = open_loop(native_dir / f"{name}.fmu", inputs, parameters, n_steps, step)
        rel = relative_differences(python, native)
        worst = max(rel, key=rel.get)
        out[name] = {"output": worst, "difference_over_rms": rel[worst], "outputs": len(rel),
                     "largest_std": max(float(np.std(v)) for v in python.values())}
    return out


def _run(system: Path, scenario: str, seed: int, duration: float, step: float, **kw):
    from cosim.car.experiment import run
    road = None if "Road" in Path(system).name else _road(seed, duration, step)
    return run(system, scenario=scenario, road=road, duration=duration, step=step, **kw)


def passive_evidence(fmu_dir: Path, seed: int = 1, duration: float = 20.0,
                     step: float = 0.001) -> dict:
    """``{system pair: (worst series, max difference / RMS)}`` of the passive car."""
    fmu_dir = Path(fmu_dir)
    out = {}
    for python, native, algorithm in (("FullVehicle.ssp", "FullVehicleNative.ssp",
                                       "gauss-seidel"),
                                      ("FullVehicleRoad.ssp", "FullVehicleRoadNative.ssp",
                                       "jacobi")):
        a = _run(fmu_dir / python, "passive", seed, duration, step, algorithm=algorithm).data()
        b = _run(fmu_dir / native, "passive", seed, duration, step, algorithm=algorithm).data()
        rel = relative_differences(a, b)
        worst = max(rel, key=rel.get)
        out[f"{native} vs {python} ({algorithm})"] = (worst, rel[worst])
    return out


def controlled_evidence(fmu_dir: Path, seeds: int = 5, duration: float = 20.0,
                        step: float = 0.001, scenarios=("skyhook", "combined")) -> dict:
    """``{scenario: {metric: largest |native - python| / |python| over the seeds}}``."""
    fmu_dir = Path(fmu_dir)
    out = {}
    for scenario in scenarios:
        worst = dict.fromkeys(METRICS, 0.0)
        for seed in range(1, seeds + 1):
            a = _run(fmu_dir / "FullVehicle.ssp", scenario, seed, duration, step,
                     record=()).metrics
            b = _run(fmu_dir / "FullVehicleNative.ssp", scenario, seed, duration, step,
                     record=()).metrics
            for key in METRICS:
                worst[key] = max(worst[key], abs(b[key] - a[key]) / abs(a[key]))
        out[scenario] = worst
    return out


def markdown(open_loop_: dict, passive: dict, controlled: dict, seeds: int) -> str:
    """The three tables of ``mr-cosim twins``, figures to one significant digit."""
    lines = ["| FMU, open loop | outputs | largest difference / RMS | at |",
             "|---|---|---|---|"]
    for name, e in open_loop_.items():
        lines.append(f"| {name} | {e['outputs']} | {e['difference_over_rms']:.0e} | "
                     f"{e['output']} |")
    lines += ["", "| closed loop, passive | largest difference / RMS | at |", "|---|---|---|"]
    for pair, (series, figure) in passive.items():
        lines.append(f"| {pair} | {figure:.0e} | {series} |")
    lines += ["", f"| closed loop, {seeds} seeds | " + " | ".join(METRICS) + " |",
              "|---|" + "---|" * len(METRICS)]
    for scenario, worst in controlled.items():
        lines.append(f"| {scenario} | " + " | ".join(f"{worst[k]:.0e}" for k in METRICS)
                     + " |")
    return "\n".join(lines)
