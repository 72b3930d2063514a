"""A ramp source written for the tests of the generic master (pythonfmu):
``u(t) = u0 + r * t`` at each communication point."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Ramp(Fmi2Slave):
    description = "u(t) = u0 + r t at each communication point"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u0 = 0.0
        self.r = 1.0
        self.u = 0.0
        self.register_variable(Real("u0", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("r", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.u = self.u0

    def do_step(self, current_time, step_size):
        self.u = self.u0 + self.r * (current_time + step_size)
        return True
