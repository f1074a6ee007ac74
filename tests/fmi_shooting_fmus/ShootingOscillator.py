"""ShootingOscillator: a forced (Duffing) oscillator FMU with the state-injection interface.

Equation of motion (dimensionless, time in s)::

    x'' + 2 zeta x' + x + beta x**3 = F0 cos(omega t) + F(t)

``F`` is an input (zero-order hold over a communication step), ``x`` and ``v = x'`` are
outputs (no direct feedthrough). For ``beta = 0`` every communication step is integrated
*exactly* (particular solution ``Re(X e^{i omega t})``, ``X = F0 / (1 - omega^2 + 2 i zeta
omega)``, plus ``F``; the homogeneous part with the closed-form matrix exponential of the
underdamped oscillator), so the periodic orbit and its Floquet multipliers are known in
closed form to rounding. For ``beta != 0`` each step is ``substeps`` classical RK4 steps.

State injection (the convention of :mod:`gearfmu.analysis.fmi_shooting`):

* tunable parameters ``x0_x``, ``x0_v``: the state to inject (also the initial state);
* Boolean input ``reset_state``: at the start of the first ``fmi2DoStep`` at which it is
  true after having been false at the previous step (a rising edge; the FMU remembers the
  value it saw in its hidden state, so a rolled-back and retried step re-injects exactly
  once), the state becomes ``(x0_x, x0_v)`` at the current communication point, then the
  step is integrated.
"""
import cmath
import math

from gearfmu.fmi import FmuSlave, input_, output, parameter
from pythonfmu.default_experiment import DefaultExperiment


class ShootingOscillator(FmuSlave):
    """Forced linear / Duffing oscillator with state injection (test FMU)."""

    description = "x'' + 2 zeta x' + x + beta x^3 = F0 cos(omega t) + F, with state injection"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=50.0, step_size=0.05)
    hidden_state = ("reset_seen",)

    variables = (
        input_("F", "Ratio", start=0.0, description="extra force, held over a step"),
        input_("reset_state", "Boolean", start=False,
               description="rising edge: the state becomes (x0_x, x0_v) at the next doStep"),
        output("x", "Ratio", depends_on=(), description="position"),
        output("v", "Ratio", depends_on=(), description="velocity x'"),
        parameter("zeta", "Ratio", start=0.1, min=0.0, max=1.0, max_open=True,
                  description="damping ratio"),
        parameter("omega", "Real", unit="rad/s", start=1.3, min=0.0, max=1e3, min_open=True,
                  description="forcing frequency"),
        parameter("F0", "Ratio", start=1.0, min=-1e3, max=1e3, description="forcing amplitude"),
        parameter("beta", "Ratio", start=0.0, min=-1e3, max=1e3,
                  description="cubic stiffness (0: linear, integrated exactly)"),
        parameter("substeps", "Integer", start=20, min=1, max=100000,
                  description="RK4 steps per communication step when beta != 0"),
        parameter("x0_x", "Ratio", start=0.0, min=-1e6, max=1e6, tunable=True,
                  description="state to inject (and initial state): x"),
        parameter("x0_v", "Ratio", start=0.0, min=-1e6, max=1e6, tunable=True,
                  description="state to inject (and initial state): v"),
    )

    def setup(self):
        self.reset_seen = False

    def initialize(self):
        self.x = float(self.x0_x)
        self.v = float(self.x0_v)
        self.reset_seen = bool(self.reset_state)

    # ---------------------------------------------------------------- integration
    def _particular(self, t):
        X = self.F0 / complex(1.0 - self.omega ** 2, 2.0 * self.zeta * self.omega)
        e = X * cmath.exp(1j * self.omega * t)
        return e.real + self.F, (1j * self.omega * e).real

    def _exact(self, t, h):
        z, wd = self.zeta, math.sqrt(1.0 - self.zeta ** 2)
        xp0, vp0 = self._particular(t)
        ex, ev = self.x - xp0, self.v - vp0
        # exp(A h), A = [[0, 1], [-1, -2 zeta]]:
        #   e^{-zeta h} (cos(wd h) I + sin(wd h)/wd (A + zeta I))
        d, c, s = math.exp(-z * h), math.cos(wd * h), math.sin(wd * h) / wd
        ex, ev = d * ((c + z * s) * ex + s * ev), d * (-s * ex + (c - z * s) * ev)
        xp1, vp1 = self._particular(t + h)
        self.x, self.v = ex + xp1, ev + vp1

    def _rhs(self, t, x, v):
        return v, (self.F0 * math.cos(self.omega * t) + self.F - 2.0 * self.zeta * v - x
                   - self.beta * x ** 3)

    def _rk4(self, t, h):
        n = int(self.substeps)
        dt = h / n
        x, v = self.x, self.v
        for k in range(n):
            tk = t + k * dt
            k1x, k1v = self._rhs(tk, x, v)
            k2x, k2v = self._rhs(tk + dt / 2, x + dt / 2 * k1x, v + dt / 2 * k1v)
            k3x, k3v = self._rhs(tk + dt / 2, x + dt / 2 * k2x, v + dt / 2 * k2v)
            k4x, k4v = self._rhs(tk + dt, x + dt * k3x, v + dt * k3v)
            x += dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        self.x, self.v = x, v

    def step(self, t, h):
        flag = bool(self.reset_state)
        if flag and not self.reset_seen:
            self.x, self.v = float(self.x0_x), float(self.x0_v)
        self.reset_seen = flag
        if self.beta == 0.0:
            self._exact(t, h)
        else:
            self._rk4(t, h)
