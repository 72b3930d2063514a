"""MRDamper: the hyperbolic-tangent MR damper (paper eq. 11) as an FMI 2.0 co-simulation slave.

One FMU, instantiated once per corner. A thin wrapper over ``damper_fmu.physics``.
"""
from dataclasses import fields

from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Status

from damper_fmu import physics
from damper_fmu._fmi import (ErrorLatch, Var, check_finite, declare, guard_the_host,
                             install_fast_real_io)

_DESCRIPTIONS = {
    "alpha_0": "Amplitude of the tanh term of eq. (11) at 0 A",
    "alpha_1": "Growth of the tanh-term amplitude per ampere",
    "c_0": "Viscous coefficient c of eq. (11) at 0 A",
    "c_1": "Growth of the viscous coefficient per ampere",
    "beta": "Slope coefficient beta of the tanh term, eq. (11)",
    "delta": "Hysteresis half-width delta of eq. (11)",
    "stiffness": "Stiffness k of eq. (11)",
    "bias_force": "Bias force f0 of eq. (11)",
    "i_max": "Largest coil current; commands are clamped to [0, i_max]",
    "time_constant": "Time constant of the lag from commanded to effective current; 0 disables it",
    "passive_damping": "Viscous coefficient used in passive mode",
}
_UNIT = {"N*s/m": "N.s/m", "N*s/(m*A)": "N.s/(m.A)"}

PARAMETERS = tuple(
    Var(f.name, "parameter", _UNIT.get(physics.bounds(f.name)[2], physics.bounds(f.name)[2]),
        _DESCRIPTIONS[f.name], min=physics.bounds(f.name)[0], max=physics.bounds(f.name)[1])
    for f in fields(physics.DamperParams)
) + (
    Var("passive", "parameter", None, "true: a plain viscous damper F = passive_damping * "
        "defl_rate (the passive baseline); false: the MR damper of eq. (11)", type="Boolean"),
)
INPUTS = (
    Var("I_cmd", "input", "A", "Commanded coil current", nominal=1.0),
    Var("defl", "input", "m", "Damper deflection, positive in extension", nominal=0.01),
    Var("defl_rate", "input", "m/s", "Damper deflection rate, positive in extension",
        nominal=0.1),
)
INPUT_NAMES = tuple(v.name for v in INPUTS)
OUTPUTS = (
    Var("F", "output", "N", "Damper force, positive in extension (down on the body, up on "
        "the wheel)", depends=("I_cmd", "defl", "defl_rate")),
    Var("I_eff", "output", "A", "Effective coil current after the lag and the clamp",
        min=0.0, depends=("I_cmd",)),
)
OUTPUT_NAMES = tuple(v.name for v in OUTPUTS)


class MRDamper(Fmi2Slave):
    """Semi-active MR damper, hyperbolic-tangent model (paper eq. 11), with a current lag."""

    author = "mr-suspension-cosim"
    description = ("MR damper, hyperbolic-tangent model of eq. (11) with current-dependent "
                   "coefficients, a first-order lag from commanded to effective current, "
                   "a clamp to [0, i_max] and a passive (viscous) mode.")
    license = "MIT"
    VARIABLES = PARAMETERS + INPUTS + OUTPUTS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        guard_the_host(self, kwargs)  # pythonfmu 0.7.0 defects (cosim.build.fmi_glue.slave)
        defaults = physics.DamperParams()
        for f in fields(defaults):
            setattr(self, f.name, getattr(defaults, f.name))
        self.passive = False
        self._in = [0.0, 0.0, 0.0]  # I_cmd [A], defl [m], defl_rate [m/s]
        self._params = defaults
        self._i_eff = 0.0  # lag state [A]
        self._lag = (None, 0.0)  # (step size [s], its physics.lag_decay)
        self._clamped = False
        self._errors = ErrorLatch(self)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0,
                                                    step_size=0.001)
        setters = {name: (lambda value, j=j, name=name: self._set_input(j, name, value))
                   for j, name in enumerate(INPUT_NAMES)}
        getters = {name: (lambda j=j: self._in[j]) for j, name in enumerate(INPUT_NAMES)}
        getters.update({name: (lambda k=k: self._outputs()[k])
                        for k, name in enumerate(OUTPUT_NAMES)})
        declare(self, self.VARIABLES, setters, getters)
        install_fast_real_io(self, INPUT_NAMES, self._in, OUTPUT_NAMES, self._outputs,
                             on_set=self._check_clamp)

    # --- values in and out -------------------------------------------------------
    def _set_input(self, j, name, value):
        problem = check_finite(name, value)
        if problem:
            self._errors.report(name, problem)
            return
        self._errors.clear(name)
        self._in[j] = value
        if j == 0:
            self._check_clamp()

    def _check_clamp(self):
        value = self._in[0]
        outside = not (0.0 <= value <= self._params.i_max)
        if outside and not self._clamped:
            self.log(f"I_cmd = {value} A is outside [0, {self._params.i_max}] A; clamped",
                     Fmi2Status.warning)
        self._clamped = outside

    def _outputs(self):
        """F and I_eff, in OUTPUT_NAMES order."""
        if self.passive:
            return [physics.passive_force(self._in[2], self._params), 0.0]
        current = self._effective_current()
        return [physics.mr_force(self._in[1], self._in[2], current, self._params), current]

    def _commanded(self):
        return physics.clamp_current(self._in[0], self._params)

    def _effective_current(self):
        if self.passive:
            return 0.0
        if self._params.time_constant <= 0.0:
            return self._commanded()
        return self._i_eff

    def _rebuild(self):
        self._params = physics.DamperParams(**{f.name: getattr(self, f.name)
                                               for f in fields(physics.DamperParams)})
        self._lag = (None, 0.0)

    # --- FMI ---------------------------------------------------------------------
    def terminate(self):
        self._errors.phase = "terminated"

    def exit_initialization_mode(self):
        self._errors.phase = "stepping"
        if self._errors.guard("parameters", self._rebuild):
            self._i_eff = self._commanded()  # start at the commanded current: no transient

    def do_step(self, current_time, step_size):
        if self._errors.refuse_step(current_time, step_size):
            return False
        h, decay = self._lag
        if h != step_size:
            decay = physics.lag_decay(step_size, self._params.time_constant)
            self._lag = (step_size, decay)
        self._i_eff = physics.lag_step(self._i_eff, self._commanded(), step_size,
                                       self._params.time_constant, decay)
        return True

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_i_eff"] = self._i_eff
        state["_clamped"] = self._clamped
        state["_errors"] = dict(self._errors.errors)
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        i_eff, clamped = state.pop("_i_eff"), state.pop("_clamped")
        self._errors.restore(state.pop("_errors"))
        super()._set_fmu_state(state)
        self._errors.guard("parameters", self._rebuild)
        self._i_eff, self._clamped = i_eff, clamped
