"""ToyOscillator: a mass-spring-damper coupled to a partner's position, exact for held inputs.

Equation of motion (SI)::

    m x'' + c x' + k x = kc (x_in - x) + F + F0

``x_in`` [m] (the partner's position) and ``F`` [N] are inputs, ``x`` [m] and ``v`` [m/s]
are outputs (no direct feedthrough). Over a communication step the inputs are held
constant (zero-order hold) and the step is integrated *exactly* with the matrix exponential
of the augmented system ``[[A, B], [0, 0]]``: the only error of a co-simulation of two of
these is the coupling error of the master.

Test hooks
----------
h_max [s] (tunable)
    ``do_step`` returns False (fmi2Discard) and logs why when ``step_size > h_max``
    and ``current_time >= h_max_from``.
h_max_from [s] (tunable, default 0)
    From when on ``h_max`` applies (a discard after many accepted steps).
flaky_after (tunable, default 1e300)
    Discard every step after this many ``do_step`` calls of the instance. The call counter
    is not part of the FMU state, so a restored state does not step as it did: the FMU is
    *not deterministic* (a test of the master's replay check).
fail_at [s] (tunable)
    ``do_step`` raises (fmi2Error) once ``current_time >= fail_at``.

State: the state vector lives in a numpy array ``_z`` that is not a registered variable,
so ``_get_fmu_state``/``_set_fmu_state`` are overridden to save and restore it (pythonfmu's
default saves only registered variables).
"""
import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from scipy.linalg import expm


class ToyOscillator(Fmi2Slave):
    description = "mass-spring-damper with a coupling spring to x_in, exact for held inputs"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m = 1.0
        self.c = 0.0
        self.k = 1.0
        self.kc = 0.0
        self.x0 = 0.0
        self.v0 = 0.0
        self.F0 = 0.0
        self.h_max = 1e300
        self.h_max_from = 0.0
        self.flaky_after = 1e300
        self._calls = 0
        self.fail_at = 1e300
        self.x_in = 0.0
        self.F = 0.0
        self.x = 0.0
        self.v = 0.0
        self._z = np.zeros(2)
        self._cache = {}
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        tunable = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        for name in ("m", "c", "k", "kc", "x0", "v0"):
            self.register_variable(Real(name, **fixed))
        for name in ("F0", "h_max", "h_max_from", "flaky_after", "fail_at"):
            self.register_variable(Real(name, **tunable))
        self.register_variable(Real("x_in", causality=Fmi2Causality.input))
        self.register_variable(Real("F", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Real("v", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self._z = np.array([self.x0, self.v0], dtype=float)
        self.x, self.v = float(self._z[0]), float(self._z[1])
        self._cache = {}

    def _propagators(self, h):
        # A drift-free master grid hands over steps t_{k+1} - t_k that differ from h in the
        # last bits; keying the cache on 12 significant digits reuses the propagator (the
        # relative change of Phi is ~1e-12 * |A| h, far below any tested tolerance).
        key = float(f"{h:.12g}")
        P = self._cache.get(key)
        if P is None:
            M = np.zeros((4, 4))
            M[0, 1] = 1.0
            M[1, 0] = -(self.k + self.kc) / self.m
            M[1, 1] = -self.c / self.m
            M[1, 2] = self.kc / self.m
            M[1, 3] = 1.0 / self.m
            E = expm(M * h)
            P = (E[:2, :2].copy(), E[:2, 2:].copy())
            self._cache[key] = P
        return P

    def do_step(self, current_time, step_size):
        self._calls += 1
        if self._calls > self.flaky_after:
            self.log(f"call {self._calls} > flaky_after = {self.flaky_after!r}",
                     Fmi2Status.discard)
            return False
        if step_size > self.h_max and current_time >= self.h_max_from:
            self.log(f"step size {step_size!r} s > h_max = {self.h_max!r} s at t = "
                     f"{current_time!r} s", Fmi2Status.discard)
            return False
        if current_time >= self.fail_at:
            raise RuntimeError(f"fail_at reached: t = {current_time!r} s")
        Phi, Gam = self._propagators(step_size)
        u = np.array([self.x_in, self.F + self.F0])
        self._z = Phi @ self._z + Gam @ u
        self.x, self.v = float(self._z[0]), float(self._z[1])
        return True

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_z"] = self._z.tolist()
        return state

    def _set_fmu_state(self, state):
        super()._set_fmu_state(state)
        self._z = np.array(state["_z"], dtype=float)
