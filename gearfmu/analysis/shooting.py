r"""Periodic orbits of the five-DOF model by shooting, monodromy matrices, Floquet multipliers.

A periodic orbit of eq. (18) with period ``T = n T_M`` (``T_M = 2 pi / (n1 Omega1)`` in
tau, eq. 13) is a fixed point of the flow map ``phi_T`` started at the forcing phase
``tau = 0 (mod T_M)``:

.. math:: G(y_0) = \varphi_T(y_0) - y_0 = 0 .

Newton's method, ``(M - I)\,\Delta y = -G``, uses the monodromy matrix
``M = \partial\varphi_T / \partial y_0``. By default (:attr:`ShootingOptions.monodromy`
``= "variational"``) ``M`` is the fundamental matrix integrated with the state by the
variational equations ``Phi' = J Phi`` (:func:`gearfmu.integrate.dop853_var.integrate_variational`,
analytic kernel Jacobians of :mod:`gearfmu.physics.jacobian`): one integration of 110
equations, its steps controlled by the local errors of the state and of ``Phi`` (the
state's alone lets the step run away on a constant solution, where the state does not
move: issue 22), instead of 20 flow maps. At the
backlash switching surfaces the vector field is continuous with linear mesh damping (the
dead-zone force vanishes on ``W = +-b`` from both sides), so the saltation matrix is the
identity and the frozen branch of each step is all that is needed; with damping only in
contact the field jumps and the saltation matrix is applied (docs/physics.md section 4.4).

``monodromy = "central"`` keeps the central differences of the flow map (the test oracle),
column j from ``phi_T(y0 +/- h e_j)`` with a stated step ``h``
(:attr:`ShootingOptions.fd_step`, in the normalised units of the
state: Cr for displacements, Cr omega0 for rates). Its truncation error is O(h^2); the
integration error enters as ``tol / h``, but it is strongly correlated between the
perturbed runs because the step-size controller is a continuous function of the state (all
runs start with the same step and the same tolerances), so ``h = 1e-6`` with tolerances
1e-11 gives the monodromy of a linear system to 1e-9 (closed form,
``tests/test_analysis_floquet.py``). On the nominal gear pair the leading multiplier scatters
by 1e-9 over ``h = 1e-7 ... 1e-5`` at Omega1 = 0.045 and 0.1 (truncation shows above 1e-5);
on the rattling orbit at Omega1 = 0.03 the scatter is ~1e-6 whatever h (the flow map is
only piecewise smooth at that level there), which bounds how well a bifurcation parameter
can be located on such orbits (~1e-6 relative); the variational monodromy has no such
floor (it converges with the tolerance, ``tests/test_variational.py``). The switching
surfaces are located by the integrator, so ``phi_T`` is smooth wherever the orbit crosses
them transversally; at a grazing orbit it is not, and Newton may stall there.

Self-check
----------
Every returned orbit carries :class:`MonodromyCheck` (:attr:`PeriodicOrbit.check`): the
monodromy applied to one fixed direction ``v`` (``||v||_inf = 1``, all components non-zero)
against a central difference of the flow map along it,
``(phi_T(y0 + h v) - phi_T(y0 - h v)) / 2h``, with ``h`` = :data:`CHECK_STEP` and the
runs at tolerance :data:`CHECK_RTOL` (independent of the variational path and of the
orbit's own tolerances). An orbit at the edge of the model's domain (a journal within
``h`` of ``eps_contact``) may have one side's run stop at the wall: then the check takes the
second-order one-sided difference ``+-(-3 phi_T(y0) + 4 phi_T(y0 +- h v) -
phi_T(y0 +- 2h v)) / 2h`` of the other side (:attr:`MonodromyCheck.formula`); if both sides
stop, the check is not made and says so in the warning (error inf). The perturbed runs
are bounded by :data:`CHECK_MAX_STEPS` times the steps of the run from ``y0``. Its error is
``max_i |(M v)_i - d_i| / max(1, ||d||_inf)``; a result above :data:`CHECK_THRESHOLD` is
tried again at the smaller steps of :data:`CHECK_STEPS` (1e-6, 1e-7), and one that fails at
all of them gets a :class:`MonodromyCheckWarning` with both columns' entries and the error
at each step. The check's own floor, measured on a constant solution, rattling and smooth
period-1 orbits, a period-2 orbit and an orbit near the Hopf point of the nominal set: 6e-8
(truncation O(h^2) and the integration error 1e-13 / h); the threshold is 1e-5, the accuracy
the multipliers are tested to. Near a grazing orbit the flow map, smooth, bends sharply: on
the nominal set's period-2 orbit at Omega1 = 0.0319180257 (zeta_g = 0.005) the central
difference is off M v by 5.2e-4, 4.9e-6 and 3.0e-8 at h = 1e-5, 1e-6, 1e-7 (forward and
backward differences apart by 1.1e-2, 1.1e-3, 1.1e-4: curvature, not a kink), while the
variational monodromy at 1e-13 equals the one at 1e-11 to 1.6e-8: the monodromy is right,
the first step too coarse. Cost: three flow maps (four one-sided; two more per step tried
again).

The Liouville value ``det M = exp(int_0^T tr J dt)`` is not used for the check: on this
model ``det M`` is dominated by a strongly damped mode (smallest multiplier ~1e-13 at
Omega1 = 0.045), so ``log det M`` of a correct monodromy differs from the integral by
5.6e-5 (the smallest multiplier's rounding) and would say nothing about the multipliers
near the unit circle, which decide stability.

The Floquet multipliers are the eigenvalues of ``M``: the orbit is asymptotically stable
when all lie inside the unit circle. A multiplier leaving through +1 is a saddle-node (or
branch point), through -1 a flip (period doubling), and a complex pair a Neimark-Sacker
("Hopf" in the paper) bifurcation.

References
----------
R. Seydel, *Practical Bifurcation and Stability Analysis*, Springer (2010), ch. 7
(shooting, monodromy matrix, Floquet multipliers). Theodossiades & Natsiavas (2001),
section 5.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from gearfmu._jit import jit
from gearfmu.errors import GearfmuError
from gearfmu.integrate import STATUS_TEXT, Integrator
from gearfmu.physics.gearpair import kernels as K

__all__ = ["ShootingOptions", "ShootingError", "PeriodicOrbit", "FloquetStability", "FlowMap",
           "shoot", "orbit_measures", "OrbitMeasures", "MonodromyCheck", "MonodromyCheckWarning",
           "check_monodromy"]

#: difference steps (normalised state units) of the monodromy self-check, tried in turn
#: while it fails: near a grazing orbit the flow map's curvature is large and the difference
#: reaches M v only at smaller steps (module notes); 1e-7 keeps the noise 1e-13 / h at 1e-6
CHECK_STEPS = (1e-5, 1e-6, 1e-7)
CHECK_STEP = CHECK_STEPS[0]
#: integrator tolerance (rtol = atol) of the self-check's two flow maps
CHECK_RTOL = 1e-13
#: a monodromy whose check error exceeds this gets a MonodromyCheckWarning
CHECK_THRESHOLD = 1e-5
#: the check's runs from perturbed states stop after this many times the steps from y0
CHECK_MAX_STEPS = 20


class ShootingError(GearfmuError):
    """Shooting or continuation failed (integration stopped, Newton did not converge).

    Attributes
    ----------
    residuals : list of float
        Newton residual norms reached.
    """

    def __init__(self, message: str, residuals=None):
        self.residuals = list(residuals or [])
        super().__init__(message)


class MonodromyCheckWarning(UserWarning):
    """A returned orbit's monodromy disagrees with central differences of its flow map
    (:class:`MonodromyCheck`): its multipliers and every verdict drawn from them are not
    trustworthy."""


@dataclass(frozen=True)
class ShootingOptions:
    """Numerical settings of shooting and monodromy (all in normalised units, eq. 13).

    Attributes
    ----------
    rtol, atol : float
        Integrator tolerances of the flow map.
    fd_step : float
        Central-difference step h of the monodromy columns.
    tol : float
        Newton converges when ``||G||_inf < tol`` (G = phi_T(y) - y).
    step_tol : float
        ... or when the Newton update ``||dy||_inf < step_tol`` after at least one update
        with ``||G||_inf < 100 tol`` (the integration noise floor).
    max_iter : int
        Newton iterations before giving up.
    max_steps : int
        Integrator steps per flow-map evaluation.
    monodromy : str
        ``"variational"`` (default): the monodromy from the variational equations;
        ``"central"``: central differences of the flow map with step ``fd_step``.
    """

    rtol: float = 1e-11
    atol: float = 1e-11
    fd_step: float = 1e-6
    tol: float = 1e-9
    step_tol: float = 1e-10
    max_iter: int = 12
    max_steps: int = 2_000_000
    monodromy: str = "variational"

    def __post_init__(self):
        if self.monodromy not in ("variational", "central"):
            raise ValueError(f"ShootingOptions.monodromy must be 'variational' or 'central', "
                             f"not {self.monodromy!r}")


class FlowMap:
    """Flow map ``phi_T`` of a kernel model over ``[0, T]`` (normalised), on the kernel
    :class:`~gearfmu.integrate.Integrator`.

    Parameters
    ----------
    model_id : int
        Model id of :mod:`gearfmu.physics.rhs`.
    p : ndarray
        Kernel parameter array (copied).
    T : float
        Integration time (tau).
    options : ShootingOptions
    """

    def __init__(self, model_id: int, p, T: float, options: ShootingOptions | None = None):
        self.model_id = int(model_id)
        self.p = np.array(p, dtype=float)
        self.T = float(T)
        self.options = options or ShootingOptions()
        self.n_evaluations = 0
        #: integrator steps (accepted + rejected) of the last call
        self.last_steps = 0

    def _integrator(self, y0):
        o = self.options
        return Integrator(self.model_id, self.p, np.array(y0, dtype=float), 0.0, rtol=o.rtol,
                          atol=o.atol, max_steps=o.max_steps)

    def __call__(self, y0) -> np.ndarray:
        """phi_T(y0)."""
        it = self._integrator(y0)
        r = it.advance(self.T)
        self.n_evaluations += 1
        self.last_steps = it.n_accepted + it.n_rejected
        if not r.ok:
            raise ShootingError(f"flow map: integration stopped at tau = {r.t:.6g} of "
                                f"{self.T:.6g}: {r.message}")
        return it.y.copy()

    def trajectory(self, y0, tau) -> np.ndarray:
        """States at the times ``tau`` (increasing, within [0, T])."""
        it = self._integrator(y0)
        r = it.advance(self.T, np.asarray(tau, dtype=float))
        self.n_evaluations += 1
        if not r.ok:
            raise ShootingError(f"trajectory: integration stopped at tau = {r.t:.6g}: {r.message}")
        return r.y_out

    def monodromy(self, y0, step: float | None = None):
        """(phi_T(y0), M): by the variational equations (``options.monodromy ==
        "variational"``, the default) or by central differences with step ``step``
        (default ``options.fd_step``) on each component,
        ``M[:, j] = (phi(y0 + h e_j) - phi(y0 - h e_j)) / 2h`` (``options.monodromy ==
        "central"``, or whenever ``step`` is given)."""
        if step is None and self.options.monodromy == "variational":
            return self.variational(y0)
        return self.central_monodromy(y0, step)

    def variational(self, y0, Phi0=None, dp=None):
        """(phi_T(y0), dphi_T/dy0 Phi0) by the variational equations (``Phi0`` default I:
        the monodromy matrix); ``dp = (p_hi, p_lo, h)``: the last column of ``Phi0`` is a
        parameter sensitivity (:meth:`gearfmu.integrate.Integrator.advance_variational`)."""
        y0 = np.asarray(y0, dtype=float)
        Phi0 = np.eye(y0.shape[0]) if Phi0 is None else Phi0
        it = self._integrator(y0)
        st, Phi, _, _, _ = it.advance_variational(self.T, Phi0, dp=dp)
        self.n_evaluations += 1
        if st != 0:
            raise ShootingError(f"flow map: integration stopped at tau = {it.t:.6g} of "
                                f"{self.T:.6g}: {STATUS_TEXT.get(st, st)}")
        return it.y.copy(), Phi

    def central_monodromy(self, y0, step: float | None = None):
        """(phi_T(y0), M) with M by central differences (see :meth:`monodromy`)."""
        h = self.options.fd_step if step is None else float(step)
        y0 = np.asarray(y0, dtype=float)
        n = y0.shape[0]
        M = np.empty((n, n))
        for j in range(n):
            yp = y0.copy()
            ym = y0.copy()
            yp[j] += h
            ym[j] -= h
            M[:, j] = (self(yp) - self(ym)) / (2.0 * h)
        return self(y0), M


@dataclass(frozen=True)
class MonodromyCheck:
    """The self-check of a monodromy (module notes, "Self-check").

    Attributes
    ----------
    direction : (n,) array
        v, with ``||v||_inf = 1``.
    step : float
        h (normalised state units).
    M_column : (n,) array
        M v from the orbit's monodromy.
    fd_column : (n,) array
        ``(phi_T(y0 + h v) - phi_T(y0 - h v)) / 2h`` at tolerance :data:`CHECK_RTOL`.
    error : float
        ``max_i |M_column_i - fd_column_i| / max(1, ||fd_column||_inf)``; inf when the check
        could not be made.
    threshold : float
    formula : str
        ``"central"``; ``"forward"`` / ``"backward"`` (second order, from ``y0``, ``y0 +- h v``
        and ``y0 +- 2h v``) when the flow map from the other side stops; ``"none"`` when the
        check could not be made (``fd_column`` NaN).
    """

    direction: np.ndarray
    step: float
    M_column: np.ndarray
    fd_column: np.ndarray
    error: float
    threshold: float = CHECK_THRESHOLD
    formula: str = "central"

    @property
    def passed(self) -> bool:
        return bool(self.error <= self.threshold)


def _check_direction(n: int) -> np.ndarray:
    # a fixed direction with no zero and no two equal components (a corruption of M
    # hides from it only if it maps exactly this v to zero)
    v = np.random.default_rng(20221224).uniform(0.5, 1.0, n)
    v[1::2] *= -1.0
    return v / np.max(np.abs(v))


def check_monodromy(flow: FlowMap, y0, M, where: str = "") -> MonodromyCheck:
    """Check ``M`` against a difference of ``flow`` at ``y0`` along one direction (module
    notes): central, or one-sided where the flow map from one side stops (an orbit at the
    edge of the model's domain), at the steps :data:`CHECK_STEPS` in turn until it passes;
    a check that fails at every step, or cannot be made, gives a
    :class:`MonodromyCheckWarning` naming ``where`` (and both columns' entries at the largest
    difference, for the first step)."""
    y0 = np.asarray(y0, dtype=float)
    M = np.asarray(M, dtype=float)
    v = _check_direction(y0.shape[0])
    o = replace(flow.options, rtol=min(flow.options.rtol, CHECK_RTOL),
                atol=min(flow.options.atol, CHECK_RTOL))
    tight = FlowMap(flow.model_id, flow.p, flow.T, o)
    at = f" at {where}" if where else ""
    Mv = M @ v
    try:
        phi0 = tight(y0)
    except ShootingError as e:
        return _check_not_made(v, CHECK_STEP, Mv, f"the flow map from y0 stopped ({e})", at)
    # the runs from the perturbed states: bounded by CHECK_MAX_STEPS x the steps from y0
    # (a run that slides along the journal-contact wall creeps at tiny steps to max_steps)
    tight = FlowMap(flow.model_id, flow.p, flow.T,
                    replace(o, max_steps=min(o.max_steps, CHECK_MAX_STEPS * tight.last_steps + 100)))
    first, errors, why = None, [], []
    for h in CHECK_STEPS:
        d, formula = _difference(tight, y0, phi0, v, h, why)
        if d is None:
            continue
        diff = np.abs(Mv - d)
        err = float(np.max(diff) / max(1.0, float(np.max(np.abs(d)))))
        chk = MonodromyCheck(v, h, Mv, d, err if np.isfinite(err) else float("inf"),
                             formula=formula)
        if chk.passed:
            return chk
        first = first or chk
        errors.append(f"{chk.error:.3g} at h = {h:g}")
    if first is None:
        return _check_not_made(v, CHECK_STEP, Mv, "; ".join(why), at)
    diff = np.abs(first.M_column - first.fd_column)
    i = int(np.argmax(np.where(np.isfinite(diff), diff, np.inf)))
    warnings.warn(MonodromyCheckWarning(
        f"monodromy check failed{at}: (M v)[{i}] = {Mv[i]:.10g} but the {first.formula} "
        f"difference of the flow map gives {first.fd_column[i]:.10g} (relative error "
        f"{first.error:.3g} > {first.threshold:g}, h = {first.step:g}; "
        f"{', '.join(errors)}); the Floquet multipliers are not those of the flow"),
        stacklevel=3)
    return first


def _difference(tight: FlowMap, y0, phi0, v, h: float, why: list):
    """``(d, formula)``: the difference of ``tight`` at ``y0`` along ``v`` with step ``h``,
    central, or the second-order one-sided one where one side's run stops; ``(None, None)``
    with the reasons appended to ``why`` where it cannot be made."""
    runs = {}
    for s in (1, -1):
        try:
            runs[s] = tight(y0 + s * h * v)
        except ShootingError as e:
            why.append(f"from y0 {'+-'[s < 0]} h v (h = {h:g}): {e}")
    if len(runs) == 2:
        return (runs[1] - runs[-1]) / (2.0 * h), "central"
    if not runs:
        return None, None
    s = next(iter(runs))
    try:
        far = tight(y0 + 2 * s * h * v)
    except ShootingError as e:
        why.append(f"from y0 {'+-'[s < 0]} 2h v (h = {h:g}): {e}")
        return None, None
    # the second-order one-sided difference on the side whose runs complete
    return s * (-3.0 * phi0 + 4.0 * runs[s] - far) / (2.0 * h), ("forward" if s > 0 else "backward")


def _check_not_made(v, h, Mv, reason: str, at: str) -> MonodromyCheck:
    """A check whose flow maps stopped: error inf (not passed), with the warning saying why."""
    warnings.warn(MonodromyCheckWarning(
        f"monodromy check could not be made{at}: {reason}; the Floquet multipliers are "
        f"unchecked"), stacklevel=4)
    return MonodromyCheck(v, h, Mv, np.full_like(Mv, np.nan), float("inf"), formula="none")


def sort_multipliers(mu) -> np.ndarray:
    """Floquet multipliers by decreasing modulus (ties: by |argument|, then Im > 0 first)."""
    mu = np.asarray(mu, dtype=complex)
    # keys rounded so that a conjugate pair (equal moduli up to rounding) stays together,
    # the member with Im > 0 first
    return mu[np.lexsort((-mu.imag, -np.round(np.abs(np.angle(mu)), 12),
                          -np.round(np.abs(mu), 12)))]


class FloquetStability:
    """What every periodic orbit of this package derives from its ``multipliers``
    (mixed into :class:`PeriodicOrbit`, ``FmiPeriodicOrbit`` and ``AutonomousOrbit``)."""

    multipliers: np.ndarray

    @property
    def max_abs_multiplier(self) -> float:
        return float(np.max(np.abs(self.multipliers)))

    @property
    def stable(self) -> bool:
        """All Floquet multipliers strictly inside the unit circle."""
        return self.max_abs_multiplier < 1.0


@dataclass
class PeriodicOrbit(FloquetStability):
    """A periodic orbit of eq. (18) (normalised units).

    Attributes
    ----------
    lam : float
        Family parameter value.
    Omega1 : float
        Normalised speed.
    period_multiple : int
        n: the period is n T_M.
    T : float
        Period in tau.
    y0 : (10,) array
        State at tau = 0 (mod T_M), normalised.
    monodromy : (10, 10) array
    multipliers : (10,) complex array
        Eigenvalues of the monodromy, by decreasing modulus.
    residuals : list of float
        Newton residual norms ||phi_T(y) - y||_inf, one per iteration (the last is at the
        returned state).
    check : MonodromyCheck or None
        The monodromy's self-check (module notes); None only for orbits built by hand or
        intermediate orbits of a bifurcation search.
    """

    lam: float
    Omega1: float
    period_multiple: int
    T: float
    y0: np.ndarray
    monodromy: np.ndarray
    multipliers: np.ndarray
    residuals: list = field(default_factory=list)
    check: MonodromyCheck | None = None


def newton(flow: FlowMap, y0, options: ShootingOptions | None = None):
    """Newton's method on ``G(y) = phi_T(y) - y``; returns (y, M, residuals).

    Raises
    ------
    ShootingError
        If it does not converge in ``options.max_iter`` iterations.
    """
    o = options or flow.options
    y = np.array(y0, dtype=float)
    n = y.shape[0]
    res = []
    eye = np.eye(n)
    for _ in range(o.max_iter + 1):
        fy, M = flow.monodromy(y)
        G = fy - y
        r = float(np.max(np.abs(G)))
        res.append(r)
        if not np.isfinite(r):
            raise ShootingError("shooting: non-finite residual", res)
        if r < o.tol:
            return y, M, res
        try:
            dy = np.linalg.solve(M - eye, -G)
        except np.linalg.LinAlgError:
            # an exact multiplier 1 (e.g. a trajectory with the teeth apart all period:
            # W is then a neutral direction, which the exact monodromy shows as such)
            raise ShootingError("shooting: M - I is singular", res) from None
        y = y + dy
        if np.max(np.abs(dy)) < o.step_tol and r < 100 * o.tol:
            fy, M = flow.monodromy(y)
            res.append(float(np.max(np.abs(fy - y))))
            return y, M, res
    raise ShootingError(f"shooting: Newton did not converge in {o.max_iter} iterations "
                        f"(residuals {', '.join(f'{x:.2e}' for x in res)})", res)


def shoot(family, lam: float, y0=None, *, period_multiple: int = 1,
          options: ShootingOptions | None = None, transient: int = 0) -> PeriodicOrbit:
    """Periodic orbit of period ``n T_M`` at parameter ``lam`` by Newton shooting.

    Parameters
    ----------
    family : ParameterFamily
        The model family (:class:`gearfmu.analysis.family.ParameterFamily`).
    lam : float
        Parameter value.
    y0 : array, optional
        Normalised initial guess at tau = 0; default: the static state.
    period_multiple : int
        n (the orbit repeats after n mesh periods; multiplied by the forcing multiple of
        unbalanced systems).
    transient : int
        Integrate this many periods from ``y0`` first (a better guess for a stable orbit).
    options : ShootingOptions

    Returns
    -------
    PeriodicOrbit
        With the monodromy at the converged state, the Newton residual history and the
        monodromy's self-check (a :class:`MonodromyCheckWarning` when it fails).
    """
    o = options or ShootingOptions()
    n = int(period_multiple) * family.forcing_multiple
    T = n * family.mesh_period(lam)
    flow = FlowMap(family.model_id, family.kernel(lam), T, o)
    y = family.static_state(lam) if y0 is None else np.array(y0, dtype=float)
    for _ in range(int(transient)):
        y = flow(y)
    y, M, res = newton(flow, y, o)
    chk = check_monodromy(flow, y, M, f"lam = {float(lam):.9g}, period {n} T_M")
    return PeriodicOrbit(float(lam), family.Omega1_at(lam), n, T, y, M,
                         sort_multipliers(np.linalg.eigvals(M)), res, chk)


@jit
def mesh_force_series(tau, Y, p, out):
    tmp = np.empty(10)
    for k in range(tau.shape[0]):
        K.aux5(tau[k], Y[k], p, tmp)
        out[k] = tmp[3]


@dataclass(frozen=True)
class OrbitMeasures:
    """Amplitudes of a periodic orbit (normalised: lengths / Cr, forces / (M1/R1)).

    Attributes
    ----------
    U1_amp, V1_amp : float
        max |U1|, max |V1| over the period: the overall displacement of the driving-gear
        centre from the bearing centre (the paper's Figs. 3, 4, 10(a): U1 -> 0 as
        Omega1 -> 0, the static journal position).
    U1_pp, V1_pp : float
        max - min over the period (the dynamic part, Fig. 10(b)).
    F_mesh_max : float
        max of the mesh force c_g w' + k_g f_g(w) (eq. 9) over the period divided by its
        static value M10/R1 (Fig. 9); NaN without driving torque.
    """

    U1_amp: float
    V1_amp: float
    U1_pp: float
    V1_pp: float
    F_mesh_max: float


def orbit_measures(family, orbit: PeriodicOrbit, *, samples_per_mesh_period: int = 256,
                   options: ShootingOptions | None = None):
    """Sample ``orbit`` over its period and return (:class:`OrbitMeasures`, tau, Y, f_g)."""
    o = options or ShootingOptions()
    p = family.kernel(orbit.lam)
    m = int(orbit.T / family.mesh_period(orbit.lam) + 0.5)
    tau = np.linspace(0.0, orbit.T, m * samples_per_mesh_period + 1)
    flow = FlowMap(family.model_id, p, orbit.T, o)
    Y = np.ascontiguousarray(flow.trajectory(orbit.y0, tau))
    fg = np.empty(tau.shape[0])
    mesh_force_series(tau, Y, p, fg)
    Fs = family.static_tooth_force(orbit.lam)
    U, V = Y[:, 0], Y[:, 1]
    meas = OrbitMeasures(float(np.max(np.abs(U))), float(np.max(np.abs(V))),
                         float(np.ptp(U)), float(np.ptp(V)),
                         float(np.max(fg) / Fs) if Fs != 0 else float("nan"))
    return meas, tau, Y, fg
