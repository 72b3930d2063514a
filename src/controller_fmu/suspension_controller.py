"""SuspensionController: the paper's combined vertical and attitude controller as an FMI 2.0
co-simulation slave, with the state observer of Sec. IV.C. Standard library only.

Sampling: the controller samples at ``t0 + k * sample_period`` (k = 0 at the end of
initialisation) and holds its outputs between samples, as an ECU does, whatever the master's
communication step. A ``fmi2DoStep(t, h)`` processes every sample instant in ``(t, t + h]``
with the inputs the master has set (held over the step); its outputs are those of the last
sample. In a Gauss-Seidel master that sets the controller's inputs to the plant's outputs
at ``t + h`` before stepping it, the sample at ``t + h`` thus sees the plant at ``t + h``.

Speed: ``do_step`` runs once per communication step of a co-simulation whose whole step
budget is a few tens of microseconds for all FMUs, so the per-sample path (``_sample``) does no
per-call set-up: the inputs are gathered by precomputed ``operator.itemgetter`` index lists,
the observer is advanced by :meth:`observer.StateObserver.advance` (the inputs are well-formed
by construction, so ``step``'s argument checks and its named tuple are skipped), what depends
only on the observer's parameters (the sample period, which body accelerometers) is cached by
``_bind`` whenever ``_rebuild`` replaces the observer, and the outputs are written into the
output list in place. The arithmetic and the decisions are those of ``StateObserver.step`` and
``control_laws.command_currents``, so the outputs are the same bit for bit.
"""
import math
from operator import itemgetter

from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Status

from controller_fmu import control_laws as laws
from controller_fmu import observer as obs
from controller_fmu._fmi import (Enumeration, ErrorLatch, Item, Var, check_finite, declare,
                                 guard_the_host, install_fast_real_io)

CORNERS = ("FL", "FR", "RL", "RR")
#: The declared min of a parameter that must be > 0 (FMI's min is inclusive): the next
#: double above 0, so that the declared range is exactly the one the controller enforces.
_POSITIVE = math.nextafter(0.0, 1.0)

#: The control strategies as an FMI enumeration: ``--set controller.strategy=skyhook``; the
#: items are the members of `control_laws.Strategy`, named in lower case, with its codes,
#: which the FMU holds.
_STRATEGY_MEANINGS = {
    laws.Strategy.PASSIVE: "Constant current i_passive at every damper",
    laws.Strategy.SKYHOOK: "Vertical controller alone: skyhook, eq. (12), at every corner",
    laws.Strategy.COMBINED: "The paper's controller: skyhook, eq. (12), mixed with the "
                            "attitude controller, eq. (13), by rules (1)-(4) of Sec. IV.B",
    laws.Strategy.GROUNDHOOK: "Groundhook at every corner (Sec. V.B, future work)",
    laws.Strategy.HYBRID: "Skyhook-groundhook hybrid at every corner, skyhook weight gamma "
                          "(Sec. V.B, future work)",
}
STRATEGY = Enumeration("Strategy", tuple(
    Item(s.name.lower(), s, _STRATEGY_MEANINGS[s]) for s in laws.Strategy),
    "Control strategy of the suspension controller")
#: Where the body accelerometers are, as an FMI enumeration; the values are the codes of
#: `observer.BodyAccelerationInput`.
BODY_INPUT = Enumeration("BodyAccelerometers", (
    Item("centre_of_gravity", obs.BodyAccelerationInput.CG, "Heave, pitch and roll "
         "accelerations at the centre of gravity (inputs a_g, alpha_theta, alpha_phi)"),
    Item("corners", obs.BodyAccelerationInput.CORNERS, "Vertical body accelerations above the "
         "four wheels (inputs a_s_FL, a_s_FR, a_s_RL, a_s_RR)"),
), "Body accelerometers the state observer reads")


PARAMETERS = (
    Var("strategy", "parameter", None, "Control strategy", type="Enumeration",
        enumeration=STRATEGY),
    Var("alpha", "parameter", "1", "Mixing factor of rule (3): vertical I_max with attitude "
        "I_min gives alpha * I_max", min=0.0, max=1.0),
    Var("i_min", "parameter", "A", "Minimum coil current", min=0.0),
    Var("i_max", "parameter", "A", "Maximum coil current", min=_POSITIVE),
    Var("i_passive", "parameter", "A", "Constant current of the passive strategy, in "
        "[i_min, i_max]", min=0.0),
    Var("gamma", "parameter", "1", "Skyhook weight of the hybrid skyhook-groundhook law",
        min=0.0, max=1.0),
    Var("use_observer", "parameter", None, "true: estimate velocities and angles from the "
        "accelerometers (Sec. IV.C); false: use the ideal velocity and angle inputs",
        type="Boolean"),
    Var("body_input", "parameter", None, "Body accelerometers the observer reads: at the "
        "centre of gravity (a_g, alpha_theta, alpha_phi) or above the wheels (a_s_*)",
        type="Enumeration", enumeration=BODY_INPUT),
    Var("deflection_rate_from_height", "parameter", None, "Observer: deflection rate from the "
        "height sensors (filtered derivative) instead of body minus wheel velocity",
        type="Boolean"),
    Var("sample_period", "parameter", "s", "Controller sample period; outputs are held "
        "between samples", min=_POSITIVE),
    Var("f_c", "parameter", "Hz", "Observer integrator cut-off (no drift below it)",
        min=_POSITIVE),
    Var("f_lowpass", "parameter", "Hz", "Observer low-pass cut-off on the accelerations",
        min=_POSITIVE),
    Var("l_f", "parameter", "m", "Centre of gravity to front axle", min=_POSITIVE),
    Var("l_r", "parameter", "m", "Centre of gravity to rear axle", min=_POSITIVE),
    Var("b_f", "parameter", "m", "Front track width", min=_POSITIVE),
    Var("b_r", "parameter", "m", "Rear track width", min=_POSITIVE),
)

_MEASURED = (
    Var("a_g", "input", "m/s2", "Measured body heave acceleration at the centre of gravity"),
    Var("alpha_theta", "input", "rad/s2", "Measured body pitch angular acceleration"),
    Var("alpha_phi", "input", "rad/s2", "Measured body roll angular acceleration"),
) + tuple(
    Var(f"a_s_{c}", "input", "m/s2", f"Measured body vertical acceleration above the {c} wheel")
    for c in CORNERS
) + tuple(
    Var(f"a_us_{c}", "input", "m/s2", f"Measured {c} wheel vertical acceleration")
    for c in CORNERS
) + tuple(
    Var(f"defl_{c}", "input", "m", f"{c} height sensor: suspension deflection, positive in "
        "extension") for c in CORNERS
)
_IDEAL = (
    Var("theta", "input", "rad", "Ideal body pitch angle, positive nose up (use_observer = "
        "false)"),
    Var("phi", "input", "rad", "Ideal body roll angle, positive left side up (use_observer = "
        "false)"),
) + tuple(
    Var(f"v_s_{c}", "input", "m/s", f"Ideal body velocity above the {c} wheel") for c in CORNERS
) + tuple(
    Var(f"v_us_{c}", "input", "m/s", f"Ideal {c} wheel velocity") for c in CORNERS
) + tuple(
    Var(f"defl_rate_{c}", "input", "m/s", f"Ideal {c} suspension deflection rate, positive in "
        "extension") for c in CORNERS
)
INPUTS = _MEASURED + _IDEAL
# Every output is held between samples (see the top): variability "discrete", so that a
# master never extrapolates it (FMI 2.0 2.2.7: a discrete variable changes only at events,
# here at the sample instants).
OUTPUTS = tuple(
    Var(f"I_cmd_{c}", "output", "A", f"Commanded coil current of the {c} damper", depends=(),
        variability="discrete")
    for c in CORNERS
) + tuple(
    Var(f"I_vertical_{c}", "output", "A", f"Vertical controller's current for {c} "
        "(skyhook, groundhook or hybrid)", depends=(), variability="discrete") for c in CORNERS
) + tuple(
    Var(f"I_attitude_{c}", "output", "A", f"Attitude controller's current for {c}, eq. (13)",
        depends=(), variability="discrete") for c in CORNERS
) + (
    Var("theta_used", "output", "rad", "Pitch angle the controller used (estimated or ideal)",
        depends=(), variability="discrete"),
    Var("phi_used", "output", "rad", "Roll angle the controller used (estimated or ideal)",
        depends=(), variability="discrete"),
) + tuple(
    Var(f"defl_rate_used_{c}", "output", "m/s", f"{c} deflection rate the controller used",
        depends=(), variability="discrete") for c in CORNERS
)
INPUT_NAMES = tuple(v.name for v in INPUTS)
OUTPUT_NAMES = tuple(v.name for v in OUTPUTS)
_IN = {n: i for i, n in enumerate(INPUT_NAMES)}


def _inputs(*names):
    """A function of the input list that returns the tuple of the named inputs."""
    return itemgetter(*(_IN[n] for n in names))


_BODY_CG = _inputs("a_g", "alpha_theta", "alpha_phi")
_BODY_CORNERS = _inputs(*(f"a_s_{c}" for c in CORNERS))
_WHEEL_ACC = _inputs(*(f"a_us_{c}" for c in CORNERS))
_DEFL = _inputs(*(f"defl_{c}" for c in CORNERS))
_V_S = _inputs(*(f"v_s_{c}" for c in CORNERS))
_V_US = _inputs(*(f"v_us_{c}" for c in CORNERS))
_DEFL_RATE = _inputs(*(f"defl_rate_{c}" for c in CORNERS))
_THETA, _PHI = _IN["theta"], _IN["phi"]
_floor = math.floor
#: Samples one fmi2DoStep takes at most; a sample_period that would need more in one
#: communication step is refused (an endless loop otherwise: 1e-300 s gives 1e297 samples)
MAX_SAMPLES_PER_STEP = 1_000_000


class SuspensionController(Fmi2Slave):
    """Combined skyhook and attitude controller for four MR dampers (paper Sec. IV)."""

    author = "mr-suspension-cosim"
    description = ("Combined vertical (skyhook, eq. 12) and attitude (eq. 13) controller with "
                   "the mixing rules of Sec. IV.B and the state observer of Sec. IV.C; also "
                   "passive, skyhook, groundhook and hybrid strategies. Outputs damper currents. "
                   "Python standard library only.")
    license = "MIT"
    VARIABLES = PARAMETERS + INPUTS + OUTPUTS

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        guard_the_host(self, kwargs)  # pythonfmu 0.7.0 defects (cosim.build.fmi_glue.slave)
        cp, op = laws.ControllerParams(), obs.ObserverParams()
        self.strategy = int(cp.strategy)
        self.alpha, self.i_min, self.i_max, self.gamma = cp.alpha, cp.i_min, cp.i_max, cp.gamma
        self.i_passive = cp.passive_current
        self.use_observer = True
        self.body_input = int(op.body_input)
        self.deflection_rate_from_height = op.deflection_rate_from_height
        self.sample_period, self.f_c, self.f_lowpass = op.sample_period, op.f_c, op.f_lowpass
        self.l_f, self.l_r, self.b_f, self.b_r = cp.l_f, cp.l_r, cp.b_f, cp.b_r
        self._u = [0.0] * len(INPUT_NAMES)
        self._y = [0.0] * len(OUTPUT_NAMES)
        self._params = cp
        self._observer = obs.StateObserver(op)
        self._t0 = 0.0
        self._samples = 0  # samples taken after the one at t0
        self._errors = ErrorLatch(self)
        self._bind()
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0,
                                                    step_size=0.001)
        getters = {n: (lambda i=i: self._u[i]) for i, n in enumerate(INPUT_NAMES)}
        getters.update({n: (lambda i=i: self._outputs()[i]) for i, n in enumerate(OUTPUT_NAMES)})
        setters = {n: (lambda value, i=i, n=n: self._set_input(i, n, value))
                   for i, n in enumerate(INPUT_NAMES)}
        declare(self, self.VARIABLES, setters, getters)
        install_fast_real_io(self, INPUT_NAMES, self._u, OUTPUT_NAMES, self._outputs)

    def _set_input(self, i, name, value):
        problem = check_finite(name, value)
        if problem:
            self._errors.report(name, problem)
            return
        self._errors.clear(name)
        self._u[i] = value

    def _rebuild(self):
        self._params = laws.ControllerParams(
            strategy=self.strategy, alpha=self.alpha, i_min=self.i_min, i_max=self.i_max,
            i_passive=self.i_passive, gamma=self.gamma, l_f=self.l_f, l_r=self.l_r,
            b_f=self.b_f, b_r=self.b_r)
        params = obs.ObserverParams(
            sample_period=self.sample_period, f_c=self.f_c, f_lowpass=self.f_lowpass,
            body_input=self.body_input,
            deflection_rate_from_height=self.deflection_rate_from_height,
            l_f=self.l_f, l_r=self.l_r, b_f=self.b_f, b_r=self.b_r)
        if params != self._observer.params:
            self._observer = obs.StateObserver(params)
        self._bind()

    def _bind(self):
        """Cache what the per-sample code needs of the current observer (it changes only in
        :meth:`_rebuild`): the sample period and the body accelerometer inputs."""
        params = self._observer.params
        self._period = params.sample_period
        corners = params.body_input == obs.BodyAccelerationInput.CORNERS
        self._body_acc = _BODY_CORNERS if corners else _BODY_CG

    def _sample(self):
        """One controller sample from the inputs as they stand.

        The observer runs whether or not its estimates are used (as it always has: its state
        is part of the FMU state and ``use_observer`` is read at every sample)."""
        u = self._u
        est = self._observer.advance(self._body_acc(u), _WHEEL_ACC(u), _DEFL(u))
        if self.use_observer:
            zs, zus, v, theta, phi = est[0], est[1], est[2], est[3], est[4]
        else:
            theta, phi = u[_THETA], u[_PHI]
            zs, zus, v = _V_S(u), _V_US(u), _DEFL_RATE(u)
        params = self._params
        i_cmd, i_vert, i_att = laws.command_currents(params.strategy, params,
                                                     theta, phi, zs, zus, v)
        # outputs in OUTPUT_NAMES order: I_cmd x4, I_vertical x4, I_attitude x4, theta, phi,
        # defl_rate_used x4
        self._y[:] = [*i_cmd, *i_vert, *i_att, theta, phi, *v]

    # --- FMI ---------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = start_time

    def terminate(self):
        self._errors.phase = "terminated"

    def _outputs(self):
        """The outputs; in initialisation mode, those of the sample at t0 taken from the
        inputs as they stand, so that a master that propagates values before the first
        step gives the dampers the controller's t0 command (no current transient)."""
        if self._errors.phase == "initialising":
            self._initial_sample()
        return self._y

    def _initial_sample(self):
        if self._errors.guard("parameters", self._rebuild) and not self._errors.errors:
            self._observer.reset()
            self._samples = 0
            self._sample()  # the sample at t0

    def enter_initialization_mode(self):
        self._errors.phase = "initialising"

    def exit_initialization_mode(self):
        self._errors.phase = "stepping"
        self._initial_sample()

    def do_step(self, current_time, step_size):
        if self._errors.refuse_step(current_time, step_size):
            return False
        # sample instants t0 + k*T in (t, t + h]; the tolerance absorbs rounding of t + h
        ratio = (current_time + step_size - self._t0) / self._period + 1e-9
        if not ratio - self._samples <= MAX_SAMPLES_PER_STEP:  # also inf and NaN
            self.log(f"fmi2DoStep at t={current_time!r} s: sample_period = {self._period!r} s "
                     f"would take {ratio - self._samples:.6g} samples in a step of "
                     f"{step_size!r} s; at most 1e+06 are taken in one step (a larger "
                     "sample_period, or a smaller step)", Fmi2Status.error)
            return False  # fmi2Discard, the state as it was: both twins
        last = _floor(ratio)
        samples = self._samples
        while samples < last:
            samples += 1
            self._samples = samples
            self._sample()
        return True

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_observer"] = self._observer.get_state()
        state["_samples"] = self._samples
        state["_t0"] = self._t0
        state["_y"] = list(self._y)
        state["_errors"] = dict(self._errors.errors)
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        observer_state = state.pop("_observer")
        samples, t0, y = state.pop("_samples"), state.pop("_t0"), state.pop("_y")
        self._errors.restore(state.pop("_errors"))
        super()._set_fmu_state(state)
        self._errors.guard("parameters", self._rebuild)
        self._observer.set_state(observer_state)
        self._samples, self._t0 = samples, t0
        self._y[:] = y
