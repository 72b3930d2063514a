"""The car: the paper's full vehicle as one layer on the domain-free master.

    from cosim.car.experiment import run
    from cosim.car.road import generate_road
    result = run("fmus/FullVehicle.ssp", scenario="combined",
                 road=generate_road("D", 40.0, duration=20.0, seed=1), duration=20.0)
    result.metrics["body_acc_rms"], result.units["body_acc_rms"], result.data()["vehicle.a_g"]

What makes a system of FMUs the car is defined here, once: its corners and component
names, the Gauss-Seidel order and what a run records by default (in
:mod:`cosim.car.constants`), how a road feeds the system's inputs (``road_FL`` ...
``road_RR``), and the paper's metrics and the ISO 2631-1 comfort figures as observers of
the run (:class:`cosim.car.metrics.MetricsObserver`,
:class:`cosim.car.comfort.ComfortObserver`). :func:`run` is a thin call on
:class:`cosim.engine.execution.Execution`, which knows none of it.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from cosim.car.comfort import SIGNALS as COMFORT_SIGNALS, ComfortObserver
from cosim.car.constants import DEFAULT_ORDER, DEFAULT_RECORD, DEFAULT_SYSTEM, TRACK_COLUMNS
from cosim.car.metrics import METRICS, MetricsObserver


class RoadInputs:
    """A :class:`cosim.car.road.RoadProfile` as the master's input source: it feeds the system
    inputs ``road_FL`` ... ``road_RR``; ``None`` is the flat road (all 0)."""

    label = "road"
    names = TRACK_COLUMNS

    def __init__(self, road=None):
        # a RoadProfile, or anything that has its time axis and samples itself like one
        if road is not None and not (callable(getattr(road, "sample", None))
                                     and np.ndim(getattr(road, "time", None)) == 1):
            from cosim.errors import UsageError
            raise UsageError(f"road must be a cosim.car.road.RoadProfile (generate_road, "
                             f"read_road_csv; or an object with its time and sample(times)) "
                             f"or None (a flat road) but was {road!r} ({type(road).__name__})")
        self.road = road
        self.span = (-np.inf, np.inf) if road is None else (float(road.time[0]),
                                                              float(road.time[-1]))

    def sample(self, times: np.ndarray) -> np.ndarray:
        if self.road is None:
            return np.zeros((len(times), len(self.names)))
        return self.road.sample(times)

    def describe(self) -> dict:
        road = self.road
        if road is None:
            return {"source": "flat"}
        info = {"source": getattr(road, "source", "") or "profile"}
        for key in ("road_class", "speed", "seed", "mode"):
            value = getattr(road, key, None)
            if value is not None:
                info[key] = value
        return info


def is_car(execution) -> bool:
    """Whether a read system (:class:`cosim.engine.execution.Execution`) is the car: it has the
    ``vehicle`` component."""
    return "vehicle" in execution.components


def run(system=DEFAULT_SYSTEM, scenario: Optional[str] = "combined", road=None,
        duration: float = 20.0, step: float = 0.001, algorithm: str = "gauss-seidel",
        out_dir=None, record=None, output_interval: Optional[float] = None,
        parameters: Optional[dict] = None, order=None, progress: Optional[bool] = None,
        t0: float = 0.0, extrapolation: Optional[str] = None,
        replace: Optional[dict] = None, timed: bool = False, core: str = "auto"):
    """Run the car on a road and return its metrics and recorded time series
    (:class:`cosim.engine.results.RunResult`).

    Parameters
    ----------
    system : path
        SSP file (or folder with ``SystemStructure.ssd``), default ``fmus/FullVehicle.ssp``.
    scenario : str or None
        Parameter set of the SSP to apply (``passive``, ``skyhook``, ``combined``, ...);
        None applies none (the FMUs' own defaults).
    road : cosim.car.road.RoadProfile
        Feeds the system inputs ``road_FL`` ... ``road_RR``; must cover
        ``[t0, t0 + duration]``. None: a flat road (all inputs 0). A system with the road
        inside (``FullVehicleRoad.ssp``) has no such inputs: a road given is not used.
    duration, step : float
        Simulated time and communication step [s]; duration a whole number of steps.
    algorithm : "gauss-seidel" or "jacobi"
    out_dir : path or None
        Where ``timeseries.csv`` and ``summary.json`` go; None keeps the rows in memory.
    record : sequence of "component.variable" names, default :data:`cosim.car.constants.DEFAULT_RECORD`
        (those of its names that the system has).
    output_interval : float, default ``step``
        Recording interval [s], a whole number of steps.
    parameters : dict, optional
        Overrides on top of the scenario, ``{"controller.alpha": 0.6, ...}``; an
        Enumeration takes its item's name or value.
    order : sequence of component names, default :data:`cosim.car.constants.DEFAULT_ORDER`
        Gauss-Seidel order; components not named step after, in the SSD's order.
    progress : bool or None
        Progress bar; None: only on an interactive terminal.
    replace, timed, core, extrapolation, t0
        As :class:`cosim.engine.execution.Execution` and :meth:`~cosim.engine.execution.Execution.run`.

    ``metrics`` holds the paper's metrics (:data:`cosim.car.metrics.METRICS`) and the ISO
    2631-1 comfort figures (:data:`cosim.car.comfort.UNITS`: Wk-weighted body heave and
    corners, We-weighted pitch and roll; RMS, VDV, crest factor, MTVV), those whose signals
    the system has; ``units`` their units.
    Faults are those of :meth:`cosim.engine.execution.Execution.run`: bad input raises
    ``ValueError`` before any FMU loads; a failed or interrupted run raises with the
    result up to there as the exception's ``result``.
    """
    from cosim.engine.execution import Execution, run_guarded

    def work():
        with Execution(system, duration=duration, step=step, t0=t0, algorithm=algorithm,
                       extrapolation=extrapolation, output_interval=output_interval,
                       core=core, replace=replace) as ex:
            return run_on(ex, scenario=scenario, road=road, record=record,
                          parameters=parameters, order=order, out_dir=out_dir,
                          progress=progress, timed=timed)
    return run_guarded(out_dir, work)


def run_on(execution, *, scenario: Optional[str] = "combined", road=None, record=None,
           parameters: Optional[dict] = None, order=None, out_dir=None,
           progress: Optional[bool] = None, timed: bool = False):
    """:func:`run` on a system already read (:class:`cosim.engine.execution.Execution`): the car's
    defaults, its road and its metrics on the generic run."""
    ex = execution
    wanted = ex.present(DEFAULT_RECORD) if record is None else record
    metrics = [m for m in METRICS if ex.has(m.signal)]
    observers = [MetricsObserver(metrics)] if metrics else []
    comfort = ex.present(signal for _, signal, _, _ in COMFORT_SIGNALS)
    if comfort:
        observers.append(ComfortObserver(comfort, ex.step))
    # a system with its road inside (a RoadPlayback FMU) has no road inputs
    inputs = RoadInputs(road) if ex.system.inputs else None
    if order is None:
        order = tuple(n for n in DEFAULT_ORDER if n in ex.components)
    return ex.run(scenario=scenario, parameters=parameters, inputs=inputs, record=wanted,
                  order=order, observers=observers,
                  out_dir=out_dir, progress=progress, timed=timed)
