"""Numerics of strong coupling, on plain numpy vectors (no FMUs here): fixed-point
accelerators, input extrapolation, the communication-step controller.

The coupling problem of one macro step ``[a, b]``: find the vector ``x`` of coupling outputs
at ``b`` such that ``x = H(x)``, where ``H`` steps every FMU from its state at ``a`` with
inputs built from ``x`` and returns the outputs it reaches at ``b``. The residual is
``r = H(x) - x``. Two accelerators of that fixed-point iteration (docs/coupling.md):

* :class:`Aitken` - dynamic under-relaxation ``x <- x + w_k r_k`` with Aitken's
  ``w_k = -w_{k-1} r_{k-1}.(r_k - r_{k-1}) / |r_k - r_{k-1}|^2`` (Irons and Tuck 1969;
  Kuettler and Wall 2008, eq. 39; preCICE's "aitken"). On a scalar linear map it is the
  secant method: exact after the second update.
* :class:`IQNILS` - interface quasi-Newton with an inverse Jacobian from least squares
  (Degroote, Bathe and Vierendeels 2009, "Performance of a new partitioned procedure versus
  a monolithic procedure in fluid-structure interaction", Comput. Struct. 87; in preCICE's
  form: differences of residuals ``V`` and of outputs ``W``, ``x <- H(x) + W a`` with
  ``a = argmin |V a + r|``, columns optionally kept from earlier macro steps and filtered
  by a QR test). On a linear map of dimension n it is exact after at most n + 1 updates.

:class:`Constant` is plain relaxation with a fixed factor (factor 1: Jacobi fixed point).

:func:`polynomial_weights` gives the extrapolation of the coupling values from past
communication points as weights on the history (value at ``b``, slope at ``a``, mean over
``[a, b]``); :class:`StepController` proposes the next communication step from an error
estimate.
"""
from __future__ import annotations

import math

import numpy as np

from gearfmu.cosim.errors import ConfigurationError

__all__ = ["Constant", "Aitken", "IQNILS", "make_accelerator", "ACCELERATORS", "COUPLINGS",
           "EXTRAPOLATIONS", "check_coupling_options", "python_loop_reason",
           "polynomial_weights", "StepController"]

ACCELERATORS = ("aitken", "iqn-ils", "constant")


class Constant:
    """``x_{k+1} = x_k + w r_k`` with a fixed relaxation factor ``w`` (0 < w <= 1 for a
    contraction ``H``; 1 is the plain fixed-point iteration). On ``H(x) = g x + c`` the
    error contracts by ``|1 - w (1 - g)|`` per iteration."""

    def __init__(self, omega: float = 1.0):
        self.omega = float(omega)

    def start_step(self) -> None:
        """A new macro step begins (nothing is kept here)."""

    def end_step(self) -> None:
        """The macro step converged."""

    def update(self, x: np.ndarray, hx: np.ndarray) -> np.ndarray:
        return x + self.omega * (hx - x)


class Aitken(Constant):
    """Aitken dynamic relaxation. ``omega`` is the factor of the first iteration of each
    macro step (preCICE starts every step from it); later factors follow Aitken's formula
    and are bounded to ``|w| <= omega_max``."""

    def __init__(self, omega: float = 0.5, omega_max: float = 10.0):
        super().__init__(omega)
        self.omega_max = float(omega_max)
        self._r = None
        self._w = self.omega

    def start_step(self) -> None:
        self._r = None
        self._w = self.omega

    def update(self, x, hx):
        r = hx - x
        if self._r is not None:
            dr = r - self._r
            den = float(dr @ dr)
            if den > 0.0:
                w = -self._w * float(self._r @ dr) / den
                self._w = max(-self.omega_max, min(self.omega_max, w))
        self._r = r
        return x + self._w * r


class IQNILS:
    """IQN-ILS quasi-Newton (Degroote et al. 2009; preCICE's form).

    Parameters
    ----------
    omega : float
        Relaxation of the first iteration when no secant information exists yet.
    reuse : int
        Macro steps whose difference columns are kept and used in the next ones (0: each
        step starts from scratch). Kept columns are useful when the coupling Jacobian
        changes slowly (fixed or slowly varying step, linear-ish FMUs): convergence often
        takes 1-2 iterations then.
    filter_eps : float
        QR filter: a column whose component orthogonal to the newer ones is below
        ``filter_eps`` times its norm is dropped (linearly dependent secant information).
    """

    def __init__(self, omega: float = 0.5, reuse: int = 0, filter_eps: float = 1e-10):
        self.omega = float(omega)
        self.reuse = int(reuse)
        self.filter_eps = float(filter_eps)
        self._old: list[tuple[list, list]] = []  # columns (V, W) of earlier macro steps
        self._V: list[np.ndarray] = []
        self._W: list[np.ndarray] = []
        self._r = None
        self._hx = None

    def start_step(self) -> None:
        self._V, self._W = [], []
        self._r = self._hx = None

    def end_step(self) -> None:
        if self.reuse > 0 and self._V:
            self._old.insert(0, (self._V, self._W))
            del self._old[self.reuse:]

    @property
    def kept(self) -> list:
        """The columns kept from earlier macro steps, ``[(V list, W list), ...]`` newest
        first (a copy; assign to restore)."""
        return [(list(v), list(w)) for v, w in self._old]

    @kept.setter
    def kept(self, cols) -> None:
        self._old = [(list(v), list(w)) for v, w in cols]

    def reset(self) -> None:
        """Forget the columns of earlier steps (e.g. after a rollback or a jump in time)."""
        self._old = []
        self.start_step()

    def _columns(self):
        V = list(reversed(self._V))  # newest first: the filter keeps the newest information
        W = list(reversed(self._W))
        for v_old, w_old in self._old:
            V += list(reversed(v_old))
            W += list(reversed(w_old))
        return V, W

    def update(self, x, hx):
        r = hx - x
        if self._r is not None:
            self._V.append(r - self._r)
            self._W.append(hx - self._hx)
        self._r, self._hx = r, hx
        V, W = self._columns()
        if not V:
            return x + self.omega * r
        # modified Gram-Schmidt, newest first, dropping nearly dependent columns (QR1 filter)
        Q, R_cols, keep = [], [], []
        for j, v in enumerate(V):
            nv = float(np.linalg.norm(v))
            if nv == 0.0:
                continue
            q = v.copy()
            coef = []
            for qi in Q:
                c = float(qi @ q)
                coef.append(c)
                q -= c * qi
            nq = float(np.linalg.norm(q))
            if nq <= self.filter_eps * nv:
                continue
            Q.append(q / nq)
            R_cols.append(coef + [nq])
            keep.append(j)
        if not Q:
            return x + self.omega * r
        m = len(Q)
        R = np.zeros((m, m))
        for j, col in enumerate(R_cols):
            R[:len(col), j] = col
        Qm = np.array(Q).T
        alpha = np.linalg.solve(R, -(Qm.T @ r))  # min |V alpha + r| over the kept columns
        Wm = np.array([W[j] for j in keep]).T
        return hx + Wm @ alpha


def make_accelerator(name: str, omega: float, reuse: int):
    """The accelerator called `name` (one of :data:`ACCELERATORS`)."""
    if name == "aitken":
        return Aitken(omega)
    if name == "iqn-ils":
        return IQNILS(omega, reuse)
    if name == "constant":
        return Constant(omega)
    raise ConfigurationError("MasterOptions.accelerator",
                             f"must be one of {list(ACCELERATORS)}, got {name!r}")


# ---------------------------------------------------------------------- extrapolation
def polynomial_weights(times, a: float, b: float):
    """Weights of the polynomial through the history points ``times`` (ending at ``a``).

    For coupling values ``Y`` (one row per history time) the polynomial ``p`` of degree
    ``len(times) - 1`` through ``(times[i], Y[i])`` gives ``p(b) = w_end @ Y``,
    ``p'(a) = w_slope @ Y`` and ``(1/(b-a)) int_a^b p dt = w_mean @ Y``: the Lagrange basis
    ``L_i(s) = prod_{j != i} (s - s_j) / (s_i - s_j)`` in ``s = (t - a) / (b - a)``, at
    ``s = 1``, its slope at 0 over ``b - a``, its integral over ``[0, 1]``.

    Returns
    -------
    (w_end, w_slope, w_mean) : tuple of numpy arrays, each ``len(times)`` long
    """
    h = b - a
    s = [(float(t) - a) / h for t in times]  # s <= 0 for the history, s_last = 0
    n = len(s)
    w_end, w_slope, w_mean = [], [], []
    for i in range(n):
        c = [1.0]  # coefficients (increasing powers) of prod_{j != i} (s - s_j) / (s_i - s_j)
        for j in range(n):
            if j == i:
                continue
            d = s[i] - s[j]
            c = [(c[k - 1] if k else 0.0) / d - (c[k] * s[j] / d if k < len(c) else 0.0)
                 for k in range(len(c) + 1)]
        w_end.append(sum(c))
        w_slope.append(c[1] / h if len(c) > 1 else 0.0)
        w_mean.append(sum(ck / (k + 1) for k, ck in enumerate(c)))
    return np.array(w_end), np.array(w_slope), np.array(w_mean)


# ---------------------------------------------------------------------- step control
class StepController:
    """Communication-step control on a scaled error estimate ``e`` (1 = on the tolerance).

    The estimate of a step of size ``h`` made with a predictor of order ``q`` is ``O(h^(q+1))``;
    the next step is ``h safety e^(-1/(q+1))``, limited to a growth of ``grow`` and a
    shrink of ``shrink`` per step and to ``[h_min, h_max]``. A step with ``e > 1`` is
    rejected unless it is already ``h_min``.
    """

    def __init__(self, h_min: float, h_max: float, safety: float = 0.8, grow: float = 2.0,
                 shrink: float = 0.2):
        self.h_min, self.h_max = float(h_min), float(h_max)
        self.safety, self.grow, self.shrink = float(safety), float(grow), float(shrink)

    def propose(self, h: float, e: float, q: int) -> float:
        if not math.isfinite(e):
            f = self.shrink
        elif e == 0.0:
            f = self.grow
        else:
            f = min(self.grow, max(self.shrink, self.safety * e ** (-1.0 / (q + 1))))
        return min(self.h_max, max(self.h_min, h * f))

    def accept(self, h: float, e: float) -> bool:
        return e <= 1.0 or h <= self.h_min * (1 + 1e-12)


# ---------------------------------------------------------------------- options
COUPLINGS = ("explicit", "iterative")
EXTRAPOLATIONS = ("hold", "derivative", "polynomial")
ON_NO_CONVERGENCE = ("error", "halve")
ITERATION_ORDERS = ("jacobi", "gauss-seidel")


def check_coupling_options(o) -> None:
    """Validate the strong-coupling fields of a ``MasterOptions`` (ConfigurationError naming
    the field, its value and the valid range)."""
    def bad(name, reason):
        raise ConfigurationError(f"MasterOptions.{name}", reason)

    def number(name, lo, hi, lo_open=True):
        v = getattr(o, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or not ((v > lo) if lo_open else (v >= lo)) or v > hi:
            bad(name, f"must be a number in {'(' if lo_open else '['}{lo}, {hi}], got {v!r}")

    def integer(name, lo):
        v = getattr(o, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            bad(name, f"must be an integer >= {lo}, got {v!r}")

    for name, allowed in (("coupling", COUPLINGS), ("extrapolation", EXTRAPOLATIONS),
                          ("accelerator", ACCELERATORS),
                          ("on_no_convergence", ON_NO_CONVERGENCE),
                          ("iteration_order", ITERATION_ORDERS)):
        if getattr(o, name) not in allowed:
            bad(name, f"must be one of {list(allowed)}, got {getattr(o, name)!r}")
    if o.extrapolation_order not in (1, 2) or isinstance(o.extrapolation_order, bool):
        bad("extrapolation_order", f"must be 1 or 2, got {o.extrapolation_order!r}")
    number("relaxation", 0.0, 1.0)
    number("coupling_tolerance", 0.0, 1.0)
    number("step_tolerance", 0.0, 1.0)
    integer("iqn_reuse", 0)
    integer("max_iterations", 1)
    if not isinstance(o.iterate_slopes, bool):
        bad("iterate_slopes", f"must be true or false, got {o.iterate_slopes!r}")
    if not isinstance(o.step_control, bool):
        bad("step_control", f"must be true or false, got {o.step_control!r}")
    for name, default in (("step_min", o.step / 1000.0), ("step_max", 100.0 * o.step)):
        v = getattr(o, name)
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v <= 0:
            bad(name, f"must be a number > 0 or None, got {v!r}")
    lo = o.step / 1000.0 if o.step_min is None else o.step_min
    hi = 100.0 * o.step if o.step_max is None else o.step_max
    if not lo <= o.step <= hi:
        bad("step", f"must lie in [step_min, step_max] = [{lo!r}, {hi!r}] s, got {o.step!r}")


def python_loop_reason(o) -> str | None:
    """Why these options need the master's Python loop (the compiled loop does plain
    explicit zero-order-hold steps only), or None."""
    why = []
    if o.coupling != "explicit":
        why.append(f"coupling = {o.coupling!r}")
    if o.extrapolation != "hold":
        why.append(f"extrapolation = {o.extrapolation!r}")
    if o.step_control:
        why.append("step_control = true")
    return ("the strong-coupling options " + ", ".join(why) + " run in the Python loop") \
        if why else None
