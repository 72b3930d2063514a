"""TypedSource: a pythonfmu FMU written as any pythonfmu user writes it (no code of the project
that tests it, no to_xml override), with outputs of four FMI types.

    count  Integer  steps done (0 at initialisation)
    odd    Boolean  count is odd
    label  String   "k=<count>"
    x_mm   Real     rate * t [mm], t the time at the end of the step (0 at t = 0)
    ramp   Real     t [s]
    rate   Real     parameter [mm/s], start 1.0

Plain pythonfmu writes no units: the units above are in the descriptions only.
The module's name is unique to this FMU (all Python FMUs share one interpreter)."""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class TypedSource(Fmi2Slave):

    description = "Integer, Boolean, String and Real outputs counting the steps"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.rate = 1.0
        self.count = 0
        self.odd = False
        self.label = "k=0"
        self.x_mm = 0.0
        self.ramp = 0.0
        self.register_variable(Real("rate", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed,
                                    description="slope of x_mm [mm/s]"))
        self.register_variable(Integer("count", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="steps done"))
        self.register_variable(Boolean("odd", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="count is odd"))
        self.register_variable(String("label", causality=Fmi2Causality.output,
                                      variability=Fmi2Variability.discrete,
                                      description="k=<count>"))
        self.register_variable(Real("x_mm", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous,
                                    description="rate * t [mm]"))
        self.register_variable(Real("ramp", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous,
                                    description="t [s]"))

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        self.count += 1
        self.odd = self.count % 2 == 1
        self.label = f"k={self.count}"
        self.x_mm = self.rate * t
        self.ramp = t
        return True
