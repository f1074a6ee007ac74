"""ToyClock: reports the communication points the master hands to ``doStep``.

Outputs ``t_last`` (the last ``currentCommunicationPoint`` [s]), ``h_last`` (the last
``communicationStepSize`` [s]), ``t_end = t_last + h_last`` [s] and ``n`` (Integer, number
of completed steps). ``tick`` (Boolean) toggles every step. Used to check that the
master's time grid is ``t0 + k h`` exactly, and the Integer/Boolean exchange paths.
"""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class ToyClock(Fmi2Slave):
    description = "records the communication points it is stepped with"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t_last = -1.0
        self.h_last = 0.0
        self.t_end = -1.0
        self.n = 0
        self.tick = False
        self.n_in = 0
        self.tick_in = False
        self.register_variable(Real("t_last", causality=Fmi2Causality.output))
        self.register_variable(Real("h_last", causality=Fmi2Causality.output))
        self.register_variable(Real("t_end", causality=Fmi2Causality.output))
        self.register_variable(Integer("n", causality=Fmi2Causality.output,
                                               variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("tick", causality=Fmi2Causality.output,
                                               variability=Fmi2Variability.discrete))
        self.register_variable(Integer("n_in", causality=Fmi2Causality.input,
                                               variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("tick_in", causality=Fmi2Causality.input,
                                               variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        self.t_last = current_time
        self.h_last = step_size
        self.t_end = current_time + step_size
        self.n += 1
        self.tick = not self.tick
        return True
