"""RoadPlayback: the road profile in ``resources/road.csv`` as an FMI 2.0 co-simulation slave.

Outputs ``road_FL`` .. ``road_RR`` [m]: the profile at the current communication point
(after ``fmi2DoStep(t, h)``: at ``t + h``; after initialisation: at the start time), by
linear interpolation between the rows of the table, a time within 1e-6 of a sample
interval from a row giving that row exactly (see ``road_fmu.table``). A master holds the
values over its next step, so the step from ``t_k`` sees the road of ``t_k``: the same as
the project's master feeding a ``RoadProfile`` to the system inputs.

A step whose end lies after the end of the profile is refused (``fmi2Discard``) with a
message naming the times; the outputs keep the last values. Standard library only.
"""
import os

from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Status

from road_fmu._fmi import ErrorLatch, Var, declare, guard_the_host
from road_fmu.table import TRACKS, read_table

#: File name of the profile inside the FMU's resources folder.
TABLE_FILE = "road.csv"

OUTPUTS = tuple(
    Var(name, "output", "m", f"Road displacement under the {name[-2:]} tyre, positive up",
        nominal=0.01, depends=())
    for name in TRACKS)


class RoadPlayback(Fmi2Slave):
    """Road profile playback: four road displacements from a table, held over each step."""

    author = "mr-suspension-cosim"
    license = "MIT"
    VARIABLES = OUTPUTS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        guard_the_host(self, kwargs)  # pythonfmu 0.7.0 defects (cosim.build.fmi_glue.slave)
        self._table = read_table(os.path.join(self.resources, TABLE_FILE))
        meta = self._table.meta
        source = meta.get("source") or "road profile"
        self.description = (
            f"Road profile playback, {len(self._table.times)} samples over "
            f"[{self._table.start:g}, {self._table.end:g}] s: {source}"
            + (f"; speed {meta['speed [m/s]']} m/s" if meta.get("speed [m/s]", "None") != "None"
               else "")
            + (f"; seed {meta['seed']}" if meta.get("seed", "None") != "None" else "")
            + ". Outputs the profile at the current communication point.")
        self._y = list(self._table.value_at(self._table.start))
        self._start = self._table.start
        self._errors = ErrorLatch(self)
        interval = self._table.times[1] - self._table.times[0]
        self.default_experiment = DefaultExperiment(
            start_time=self._table.start, stop_time=self._table.end, step_size=interval)
        declare(self, self.VARIABLES, getters={n: (lambda j=j: self._y[j])
                                               for j, n in enumerate(TRACKS)})

    def _move_to(self, t):
        try:
            values = self._table.value_at(t)
        except ValueError as exc:
            self.log(str(exc), Fmi2Status.error)
            return False
        self._y[:] = values
        return True

    # --- FMI ---------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start = start_time

    def enter_initialization_mode(self):
        self._move_to(self._start)

    def exit_initialization_mode(self):
        self._errors.phase = "stepping"
        self._move_to(self._start)

    def terminate(self):
        self._errors.phase = "terminated"

    def do_step(self, current_time, step_size):
        if self._errors.refuse_step(current_time, step_size):
            return False
        return self._move_to(current_time + step_size)

    def _get_fmu_state(self):
        return {"_y": list(self._y), "_start": self._start}

    def _set_fmu_state(self, state):
        self._y[:] = state["_y"]
        self._start = state["_start"]
