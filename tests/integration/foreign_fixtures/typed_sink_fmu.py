"""TypedSink: a pythonfmu FMU written as any pythonfmu user writes it (no code of the project
that tests it, no to_xml override), with inputs of four FMI types.

    n       Integer input, start 0      sum_n     Real     sum of n over the steps (n as set
    flag    Boolean input, start false                     when each do_step runs)
    text    String  input, start ""     flips     Integer  steps at which flag was true
    r       Real    input, start 0      text_len  Integer  len(text), as it is now
                                        r_copy    Real     r as it was at the last do_step

The module's name is unique to this FMU (all Python FMUs share one interpreter)."""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class TypedSink(Fmi2Slave):

    description = "Integer, Boolean, String and Real inputs summed and counted"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.n = 0
        self.flag = False
        self.text = ""
        self.r = 0.0
        self.sum_n = 0.0
        self.flips = 0
        self.r_copy = 0.0
        self.register_variable(Integer("n", causality=Fmi2Causality.input,
                                       variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("flag", causality=Fmi2Causality.input,
                                       variability=Fmi2Variability.discrete))
        self.register_variable(String("text", causality=Fmi2Causality.input,
                                      variability=Fmi2Variability.discrete))
        self.register_variable(Real("r", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous))
        self.register_variable(Real("sum_n", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous,
                                    description="sum of n over the steps"))
        self.register_variable(Integer("flips", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       description="steps at which flag was true"))
        self.register_variable(Integer("text_len", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete,
                                       getter=lambda: len(self.text),
                                       description="len(text)"))
        self.register_variable(Real("r_copy", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous,
                                    description="r at the last step"))

    def do_step(self, current_time, step_size):
        self.sum_n += self.n
        if self.flag:
            self.flips += 1
        self.r_copy = self.r
        return True
