"""mr-suspension-cosim: FMI 2.0 co-simulation of a full vehicle with semi-active MR suspension.

The public face, all a script or a notebook needs::

    from cosim import RoadSpec, plot, run
    road = RoadSpec("D", speed_kmh=40.0, seed=1).for_run(duration=20.0, step=0.001)
    result = run("fmus/FullVehicle.ssp", scenario="combined", road=road, duration=20.0)
    result.metrics["body_acc_rms"], result.units["body_acc_rms"], result.data()["vehicle.a_g"]
    plot(result, ["vehicle.a_g", "vehicle.defl_FR"], out="combined.png")

=================  ========================================================================
`simulate`         any SSP system on the domain-free master (`cosim.engine`) -> RunResult
`Execution`        the master with its FMUs loaded once, for many runs of one system
`run`              the paper's car on a road (`cosim.car`) -> RunResult with its metrics
`RoadSpec`         an ISO 8608 road for `run`, one step longer than the run (`cosim.car.road`)
`plot`             recorded signals of runs, one per panel (`cosim.figures.signals`)
`validate`         the compliance checks of FMUs and SSPs (`cosim.validation`) -> a report
`__version__`      the installed distribution's version
=================  ========================================================================

The layers under it are drawn in docs/architecture.md. The names are imported when first
used, so that ``import cosim`` (which the console script ``mr-cosim`` does before its
signal handlers are installed) imports nothing heavy.
"""
from __future__ import annotations

__all__ = ["simulate", "Execution", "run", "RoadSpec", "plot", "validate", "__version__"]

#: Where each public name lives.
_PUBLIC = {
    "simulate": "cosim.engine.execution",
    "Execution": "cosim.engine.execution",
    "run": "cosim.car.experiment",
    "RoadSpec": "cosim.car.road",
    "plot": "cosim.figures.signals",
    "validate": "cosim.validation",
}


def __getattr__(name: str):
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version
        try:
            value = version("mr-suspension-cosim")
        except PackageNotFoundError:  # a source tree that is not installed
            value = "0+unknown"
    elif name in _PUBLIC:
        import importlib
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
    else:
        raise AttributeError(f"module 'cosim' has no attribute {name!r}")
    globals()[name] = value  # looked up once
    return value


def __dir__():
    return sorted(__all__)
