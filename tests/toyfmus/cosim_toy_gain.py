"""ToyGain: ``y = k u + b``, with direct feedthrough (the output is computed on read).

The output getter evaluates ``k u + b`` whenever it is read, so ``y`` reflects an input
set at the current communication point without a ``doStep``: a true algebraic
(feedthrough) component, the case Gauss-Seidel ordering and initialisation must respect.
All its state is in registered variables, so pythonfmu's default state handling is right.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ToyGain(Fmi2Slave):
    description = "static gain y = k u + b (direct feedthrough)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.b = 0.0
        self.u = 0.0
        tunable = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        self.register_variable(Real("k", **tunable))
        self.register_variable(Real("b", **tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    getter=lambda: self.k * self.u + self.b))

    def do_step(self, current_time, step_size):
        return True
