"""VehiclePlant: the 7-DOF full vehicle (paper eqs. 1-5) as an FMI 2.0 co-simulation slave.

A thin wrapper: the physics is ``vehicle_fmu.physics``; this file declares the FMI
interface and moves values in and out. ``do_step`` is exact for inputs held over the
step (zero-order hold; see ``physics.discretize_zoh``).
"""
from dataclasses import fields

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Status

from vehicle_fmu import physics
from vehicle_fmu._fmi import (ErrorLatch, Var, check_finite, declare, guard_the_host,
                              install_fast_real_io)

_DESCRIPTIONS = {
    "sprung_mass": "Body (sprung) mass M",
    "pitch_inertia": "Body pitch moment of inertia I_y",
    "roll_inertia": "Body roll moment of inertia I_x",
    "unsprung_mass_front": "Front unsprung mass m_1 = m_2",
    "unsprung_mass_rear": "Rear unsprung mass m_3 = m_4",
    "cg_to_front_axle": "Distance from the centre of gravity to the front axle l_f",
    "cg_to_rear_axle": "Distance from the centre of gravity to the rear axle l_r",
    "track_front": "Front track width b_f",
    "track_rear": "Rear track width b_r",
    "spring_stiffness_front": "Front coil spring stiffness k_s1 = k_s2",
    "spring_stiffness_rear": "Rear coil spring stiffness k_s3 = k_s4",
    "tyre_stiffness_front": "Front tyre stiffness k_t1 = k_t2",
    "tyre_stiffness_rear": "Rear tyre stiffness k_t3 = k_t4",
    "passive_damping": "Passive damping c_s of eq. (5) per corner; 0 when MR dampers carry the damping",
    "gravity": "Gravitational acceleration, for the static wheel loads",
}
_UNIT = {"kg*m^2": "kg.m2", "N*s/m": "N.s/m", "m/s^2": "m/s2"}

PARAMETERS = tuple(
    Var(f.name, "parameter", _UNIT.get(physics.bounds(f.name)[2], physics.bounds(f.name)[2]),
        _DESCRIPTIONS[f.name], min=physics.bounds(f.name)[0], max=physics.bounds(f.name)[1])
    for f in fields(physics.VehicleParams)
)
INPUT_NAMES = tuple(f"road_{c}" for c in physics.CORNERS) + tuple(
    f"F_damper_{c}" for c in physics.CORNERS)
INPUTS = tuple(
    Var(name, "input", "m", f"Road displacement under the {name[-2:]} tyre, positive up",
        nominal=0.01) for name in INPUT_NAMES[:4]
) + tuple(
    Var(name, "input", "N", f"{name[-2:]} damper force, positive in extension (down on the "
        "body, up on the wheel)", nominal=1000.0) for name in INPUT_NAMES[4:]
)

_BODY_META = {
    "z_g": ("m", "Body heave at the centre of gravity, positive up"),
    "theta": ("rad", "Body pitch angle, positive nose up"),
    "phi": ("rad", "Body roll angle, positive left side up"),
    "v_g": ("m/s", "Body heave velocity at the centre of gravity"),
    "omega_theta": ("rad/s", "Body pitch rate"),
    "omega_phi": ("rad/s", "Body roll rate"),
    "a_g": ("m/s2", "Body heave acceleration at the centre of gravity"),
    "alpha_theta": ("rad/s2", "Body pitch angular acceleration"),
    "alpha_phi": ("rad/s2", "Body roll angular acceleration"),
}
_CORNER_META = {
    "z_s": ("m", "Body (sprung mass) displacement above the {c} wheel"),
    "v_s": ("m/s", "Body (sprung mass) velocity above the {c} wheel"),
    "a_s": ("m/s2", "Body (sprung mass) acceleration above the {c} wheel"),
    "z_us": ("m", "{c} wheel (unsprung mass) displacement"),
    "v_us": ("m/s", "{c} wheel (unsprung mass) velocity"),
    "a_us": ("m/s2", "{c} wheel (unsprung mass) acceleration"),
    "defl": ("m", "{c} suspension deflection z_s - z_us, positive in extension"),
    "defl_rate": ("m/s", "{c} suspension deflection rate, positive in extension"),
    "tyre_load_dyn": ("N", "{c} dynamic tyre load k_t (z_r - z_us), positive in compression"),
}


def _output_vars():
    _, dy = physics.output_matrices(physics.VehicleParams())
    out = []
    for row, name in enumerate(physics.OUTPUT_NAMES):
        if name in _BODY_META:
            unit, text = _BODY_META[name]
        else:
            kind, corner = name.rsplit("_", 1)
            unit, text = _CORNER_META[kind]
            text = text.format(c=corner)
        depends = tuple(INPUT_NAMES[j] for j in np.flatnonzero(np.abs(dy[row]) > 0))
        out.append(Var(name, "output", unit, text, depends=depends))
    return tuple(out)


OUTPUTS = _output_vars()


class VehiclePlant(Fmi2Slave):
    """7-DOF full vehicle: body heave, pitch, roll and four wheel hops (paper eqs. 1-5)."""

    author = "mr-suspension-cosim"
    description = ("Linear 7-DOF full vehicle (body heave, pitch, roll, four wheel hops) of "
                   "the MR-suspension paper, eqs. (1)-(5); exact zero-order-hold stepping. "
                   "Coordinates from static equilibrium; theta > 0 nose up, phi > 0 left up.")
    license = "MIT"
    VARIABLES = PARAMETERS + INPUTS + OUTPUTS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        guard_the_host(self, kwargs)  # pythonfmu 0.7.0 defects (cosim.build.fmi_glue.slave)
        defaults = physics.VehicleParams()
        for f in fields(defaults):
            setattr(self, f.name, getattr(defaults, f.name))
        self._model = physics.PlantModel(defaults)
        self._y = self._model.outputs().tolist()
        self._stale = False
        self._errors = ErrorLatch(self)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0,
                                                    step_size=0.001)
        getters = {name: (lambda j=j: self._model.u[j]) for j, name in enumerate(INPUT_NAMES)}
        getters.update({name: (lambda i=i: self._output(i))
                        for i, name in enumerate(physics.OUTPUT_NAMES)})
        setters = {name: (lambda value, j=j, name=name: self._set_input(j, name, value))
                   for j, name in enumerate(INPUT_NAMES)}
        declare(self, self.VARIABLES, setters, getters)
        install_fast_real_io(self, INPUT_NAMES, self._model.u, physics.OUTPUT_NAMES,
                             self._outputs, on_set=self._mark_stale)

    # --- values in and out -------------------------------------------------------
    def _set_input(self, j, name, value):
        problem = check_finite(name, value)
        if problem:
            self._errors.report(name, problem)
            return
        self._errors.clear(name)
        self._model.u[j] = value
        self._stale = True

    def _mark_stale(self):
        self._stale = True

    def _outputs(self):
        if self._stale:
            self._y = self._model.outputs().tolist()
            self._stale = False
        return self._y

    def _output(self, i):
        return self._outputs()[i]

    def _params_from_attributes(self):
        return physics.VehicleParams(**{f.name: getattr(self, f.name)
                                        for f in fields(physics.VehicleParams)})

    def _rebuild(self):
        params = self._params_from_attributes()
        if params != self._model.params:
            x, u = self._model.x, self._model.u
            self._model = physics.PlantModel(params)
            self._model.x, self._model.u = x, u
        self._stale = True

    # --- FMI ---------------------------------------------------------------------
    def terminate(self):
        self._errors.phase = "terminated"

    def exit_initialization_mode(self):
        self._errors.phase = "stepping"
        self._errors.guard("parameters", self._rebuild)

    def do_step(self, current_time, step_size):
        if self._errors.refuse_step(current_time, step_size):
            return False
        try:
            self._model.step(step_size)
        except ValueError as exc:  # a step size the parameters cannot be discretised for
            self.log(f"{exc}", Fmi2Status.error)
            return False  # fmi2Discard, the state as it was: both twins
        self._stale = True
        return True

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_x"] = self._model.x.tolist()
        state["_errors"] = dict(self._errors.errors)
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        x = state.pop("_x")
        self._errors.restore(state.pop("_errors"))
        super()._set_fmu_state(state)
        self._errors.guard("parameters", self._rebuild)
        self._model.x = np.array(x, dtype=float)
        self._stale = True

