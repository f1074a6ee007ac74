"""SI API of the two gear-pair models: the six-DOF model with free rotation (eq. 12) and the
five-DOF model with prescribed mean speed (eq. 18).

States are SI at this boundary; the kernels integrate the normalised eq. (13) (conversion in
:class:`gearfmu.physics.params.Normalisation` and :func:`pack`).

Six-DOF state (12): ``u1, v1, phi1, u2, v2, phi2`` [m, m, rad, m, m, rad] and their rates
``u1_dot, v1_dot, omega1, u2_dot, v2_dot, omega2``. phi2 is measured so that rolling without
slip is ``R1 phi1 = R2 phi2`` (gear 2 physically turns clockwise for phi2 > 0).

Five-DOF state (10): ``u1, v1, w, u2, v2`` [m] and rates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gearfmu._jit import jit
from gearfmu.physics import fmath
from gearfmu.physics.bearing import JournalBearing
from gearfmu.errors import BearingContactError, IntegrationError, ParameterError
from gearfmu.integrate import Event, Integrator
from gearfmu.integrate import dop853
from gearfmu.physics.mesh import DAMPING_CONTACT, DAMPING_LINEAR
from gearfmu.physics.params import GearPairParams, Normalisation
from gearfmu.physics.gearpair import kernels as K
from gearfmu.physics.rhs import GEARPAIR5, GEARPAIR6

STATE6 = ("u1", "v1", "phi1", "u2", "v2", "phi2",
          "u1_dot", "v1_dot", "omega1", "u2_dot", "v2_dot", "omega2")
STATE5 = ("u1", "v1", "w", "u2", "v2", "u1_dot", "v1_dot", "w_dot", "u2_dot", "v2_dot")
#: derived outputs (SI) computed by :meth:`Solution.outputs`
OUTPUTS = ("w", "w_dot", "k_g", "F_mesh", "Fb1x", "Fb1y", "Fb2x", "Fb2y")


@dataclass(frozen=True)
class LinearBearing:
    """Eight-coefficient bearing of eq. (20) linearised at ``x0`` [m] where it carries ``F0`` [N]:
    restoring force ``f = F0 + K (x - x0) + C x'`` (K [N/m], C [N s/m], 2x2)."""

    K: np.ndarray
    C: np.ndarray
    x0: tuple = (0.0, 0.0)
    F0: tuple = (0.0, 0.0)


def pack(params: GearPairParams, *, omega1: float = 0.0, linear_bearings=None) -> np.ndarray:
    """The kernel parameter array of :mod:`gearfmu.physics.gearpair.kernels` (normalised, eq. 13).

    ``omega1`` [rad/s] is the prescribed speed of the five-DOF model; ``linear_bearings``
    an optional pair of :class:`LinearBearing` replacing the film model (eq. 20).
    """
    P = params
    n = Normalisation(P)
    Cr, k0, w0, m = P.clearance, P.k0, n.omega0, n.m
    p = np.zeros(K.P_SIZE)
    p[K.P_MODE] = K.MODE_FREE_W
    p[K.P_EPS2] = P.eps_contact * P.eps_contact
    p[K.P_MU1] = P.m1 / m
    p[K.P_MU2] = P.m2 / m
    p[K.P_R1C] = P.R1 / Cr
    p[K.P_R2C] = P.R2 / Cr
    p[K.P_RR1] = m * (P.R1 * P.R1) / P.I1
    p[K.P_RR2] = m * (P.R2 * P.R2) / P.I2
    p[K.P_N1] = P.n1
    R = P.diameter / 2
    p[K.P_SIGMA] = 2 * P.viscosity * w0 * P.length * (R * R * R) / (k0 * (Cr * Cr * Cr))   # products: no pow (fmath)
    p[K.P_DL] = P.diameter / P.length
    p[K.P_BMODEL] = {"finite": 0, "short": 1}[P.bearing_model]
    p[K.P_CG] = P.c_g * w0 / k0
    p[K.P_B] = P.backlash / Cr
    p[K.P_DAMP] = DAMPING_CONTACT if P.mesh_damping == "contact" else DAMPING_LINEAR
    (gx1, gy1), (gx2, gy2) = P.weights
    p[K.P_G1] = gy1 / (k0 * Cr)
    p[K.P_G2] = gy2 / (k0 * Cr)
    p[K.P_GX1] = gx1 / (k0 * Cr)
    p[K.P_GX2] = gx2 / (k0 * Cr)
    p[K.P_EU1] = P.unbalance1 / Cr
    p[K.P_EU2] = P.unbalance2 / Cr
    p[K.P_OMEGA1] = omega1 / w0
    nh = P.harmonic_count(K.NH_MAX)
    p[K.P_NH] = nh
    p[K.P_E0] = P.e0 / Cr
    p[K.P_T1:K.P_T1 + K.NTL] = n.torque_law(P.M1, 1)
    p[K.P_T2:K.P_T2 + K.NTL] = n.torque_law(P.M2, 2)
    for arr, off, scale in ((P.k_cos, K.P_KC, 1.0), (P.k_sin, K.P_KS, 1.0),
                            (P.e_cos, K.P_EC, 1 / Cr), (P.e_sin, K.P_ES, 1 / Cr)):
        p[off:off + len(arr)] = np.asarray(arr) * scale
    if linear_bearings is not None:
        p[K.P_BMODEL] = K.BEARING_LINEAR
        for lb, off in zip(linear_bearings, (K.P_LB1, K.P_LB2)):
            Kb = np.asarray(lb.K, dtype=float) / k0
            Cb = np.asarray(lb.C, dtype=float) * w0 / k0
            p[off:off + 2] = np.asarray(lb.x0, dtype=float) / Cr
            p[off + 2:off + 4] = np.asarray(lb.F0, dtype=float) / (k0 * Cr)
            p[off + 4:off + 8] = Kb.ravel()
            p[off + 8:off + 12] = Cb.ravel()
    return p


#: output ports of the gear-pair FMUs, in the order of :meth:`GearPairModel.port_outputs`
PORTS = ("u1", "v1", "u2", "v2", "phi1", "phi2", "omega1", "omega2", "w", "F_mesh",
         "Fb1x", "Fb1y", "Fb2x", "Fb2y")


@jit
def port_outputs(six, tau, y, p, out):
    tmp = np.empty(10)
    if six:
        st = K.aux6(tau, y, p, tmp)
        out[0] = y[0]
        out[1] = y[1]
        out[2] = y[3]
        out[3] = y[4]
        out[4] = y[2]
        out[5] = tmp[8]
        out[6] = y[8]
        out[7] = tmp[9]
    else:
        st = K.aux5(tau, y, p, tmp)
        Om1 = p[K.P_OMEGA1]
        Om2 = Om1 * p[K.P_R1C] / p[K.P_R2C]
        out[0] = y[0]
        out[1] = y[1]
        out[2] = y[3]
        out[3] = y[4]
        out[4] = Om1 * tau
        out[5] = Om2 * tau
        out[6] = Om1
        out[7] = Om2
    out[8] = tmp[0]
    for j in range(5):
        out[9 + j] = tmp[3 + j]
    return st


@jit
def _aux_series(aux_id, tau, Y, p, out):
    tmp = np.empty(10)
    for k in range(tau.shape[0]):
        if aux_id == 6:
            K.aux6(tau[k], Y[k], p, tmp)
        else:
            K.aux5(tau[k], Y[k], p, tmp)
        for j in range(10):
            out[k, j] = tmp[j]


@jit
def mesh_force_series(six, tau, Y, p, out):
    """Normalised mesh force fg (eq. 9) at each kernel state (no bearing forces)."""
    for k in range(tau.shape[0]):
        if six:
            out[k] = K.mesh6(p, Y[k])[3]
        else:
            out[k] = K.mesh5(p, tau[k], Y[k])[4]


def simulate_model(model, x0, t_span, *, t_eval=None, n_out=None, event=None,
                   max_steps: int = 50_000_000, hmax=None) -> "Solution":
    """The ``simulate`` of a kernel model (:class:`GearPair6`, :class:`GearPair5`,
    :class:`gearfmu.models.train.ReducedTrain`, ...): one integrator run from SI state ``x0`` over
    ``t_span`` [s] with outputs at ``t_eval`` (or ``n_out`` equally spaced points) and event
    crossings; the model supplies ``integrator``, ``norm``, ``from_kernel``, ``n`` and
    ``_raise`` (its typed error for a failed run)."""
    t0, t1 = map(float, t_span)
    if not t1 > t0:
        raise ParameterError("t_span", t_span, "t1 > t0")
    if t_eval is None:
        t_eval = np.linspace(t0, t1, 1001 if n_out is None else int(n_out))
    t_eval = np.asarray(t_eval, dtype=float)
    kw = {"max_steps": max_steps}
    if hmax is not None:
        kw["hmax"] = model.norm.time(hmax)
    integ = model.integrator(x0, t0, **kw)
    tau_out = np.clip(model.norm.time(t_eval), integ.t, model.norm.time(t1))
    r = integ.advance(model.norm.time(t1), tau_out, event)
    if not r.ok:
        model._raise(r, integ)
    x = model.from_kernel(r.y_out)
    xe = model.from_kernel(r.y_events) if r.y_events.size else np.zeros((0, model.n))
    return Solution(model, t_eval[: len(x)], x, model.norm.time_si(r.t_events), xe,
                    {"n_accepted": r.n_accepted, "n_rejected": r.n_rejected, "n_fev": r.n_fev,
                     "n_events": r.n_events_total})


@dataclass
class Solution:
    """Result of a simulation, SI: ``t`` [s] (m,), ``x`` (m, n) states named ``names``;
    event crossings ``t_events``, ``x_events``; integrator statistics."""

    model: "GearPairModel"
    t: np.ndarray
    x: np.ndarray
    t_events: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x_events: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    stats: dict = field(default_factory=dict)

    @property
    def names(self):
        return self.model.state_names

    def __getitem__(self, name):
        """A state column (``sol["u1"]``) or a derived output (``sol["F_mesh"]``)."""
        if name in self.names:
            return self.x[:, self.names.index(name)]
        return self.outputs()[name]

    def outputs(self) -> dict:
        """Derived SI outputs along the solution: w, w_dot, k_g, F_mesh, Fb1x..Fb2y
        (film force on each journal)."""
        return self.model.outputs(self.t, self.x)

    @property
    def final_state(self):
        return self.x[-1].copy()


class GearPairModel:
    """Common part of :class:`GearPair6` and :class:`GearPair5`."""

    model_id: int = -1
    state_names: tuple = ()

    def __init__(self, params: GearPairParams | None = None, *, rtol: float = 1e-9,
                 atol: float = 1e-9, linear_bearings=None):
        self.params = params if params is not None else GearPairParams()
        self.norm = Normalisation(self.params)
        self.linear_bearings = linear_bearings
        self.bearing = JournalBearing(self.params.length, self.params.diameter,
                                      self.params.clearance, self.params.viscosity,
                                      model=self.params.bearing_model)
        if not (rtol >= 0 and atol > 0):
            raise ParameterError("rtol/atol", (rtol, atol), "rtol >= 0, atol > 0 (normalised units)")
        self.rtol = rtol
        self.atol = atol
        self.p = self._pack()

    # --- to be provided by subclasses ---------------------------------------------------
    def _pack(self):
        raise NotImplementedError

    def to_kernel(self, x):
        raise NotImplementedError

    def from_kernel(self, y):
        raise NotImplementedError

    def _tolerances(self):
        n = len(self.state_names)
        return np.full(n, self.rtol), np.full(n, self.atol)

    # --- shared ---------------------------------------------------------------------------
    @property
    def n(self):
        return len(self.state_names)

    def integrator(self, x0, t0: float = 0.0, **kw) -> Integrator:
        """An :class:`~gearfmu.integrate.Integrator` in kernel units started at SI state ``x0``."""
        rtol, atol = self._tolerances()
        return Integrator(self.model_id, self.p, self.to_kernel(np.asarray(x0, float)),
                          self.norm.time(t0), rtol=rtol, atol=atol, **kw)

    def simulate(self, x0, t_span, *, t_eval=None, n_out: int | None = None, event: Event | None = None,
                 max_steps: int = 50_000_000, hmax: float | None = None) -> Solution:
        """Integrate from SI state ``x0`` over ``t_span = (t0, t1)`` [s].

        Output: at ``t_eval`` [s] if given, else ``n_out`` equally spaced points (default 1001),
        both exact (dense output of order 7, or step ends). ``event`` is in kernel units
        (see :meth:`section_event`). Raises :class:`BearingContactError` on journal contact
        and :class:`IntegrationError` on other failures.
        """
        return simulate_model(self, x0, t_span, t_eval=t_eval, n_out=n_out, event=event,
                              max_steps=max_steps, hmax=hmax)

    def _raise(self, r, integ):
        t_si = self.norm.time_si(r.t)
        if r.status in (dop853.CONTACT1, dop853.CONTACT2):
            x = self.from_kernel(integ.y[None, :])[0]
            i = r.status
            names = self.state_names
            st = {"t": t_si, "x": x[names.index(f"u{i}")], "y": x[names.index(f"v{i}")]}
            eps = math.hypot(st["x"], st["y"]) / self.params.clearance
            raise BearingContactError(eps, st, where=f"bearing {i}", limit=self.params.eps_contact)
        raise IntegrationError(f"integration stopped: {r.message}", t_si)

    def outputs(self, t, x) -> dict:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        Y = np.ascontiguousarray(self.to_kernel(x))
        tau = np.ascontiguousarray(self.norm.time(np.atleast_1d(np.asarray(t, dtype=float))))
        out = np.empty((Y.shape[0], 10))
        _aux_series(6 if self.model_id == GEARPAIR6 else 5, tau, Y, self.p, out)
        Cr, F, w0 = self.params.clearance, self.norm.force, self.norm.omega0
        return {"w": out[:, 0] * Cr, "w_dot": out[:, 1] * Cr * w0, "k_g": out[:, 2] * self.params.k0,
                "F_mesh": out[:, 3] * F, "Fb1x": out[:, 4] * F, "Fb1y": out[:, 5] * F,
                "Fb2x": out[:, 6] * F, "Fb2y": out[:, 7] * F}

    def set_torques(self, M1: float, M2: float) -> None:
        """Make both applied torques constant [N m] (the FMU's zero-order-hold inputs)."""
        n = self.norm
        self.p[K.P_T1:K.P_T1 + K.NTL] = 0.0
        self.p[K.P_T2:K.P_T2 + K.NTL] = 0.0
        self.p[K.P_T1] = n.torque(M1, 1)
        self.p[K.P_T2] = n.torque(M2, 2)

    def tooth_force_of(self, M1: float, M2: float) -> float:
        """Static tooth load [N] under constant torques M1, M2 [N m]: M1/R1 for free rotation
        (torque balance of gear 1); eq. (15)'s m (R1 M1/I1 + R2 M2/I2) at prescribed speed."""
        P = self.params
        if self.model_id == GEARPAIR6:
            return M1 / P.R1
        return P.m * (P.R1 * M1 / P.I1 + P.R2 * M2 / P.I2)

    def output_scales(self) -> np.ndarray:
        """SI scale of each entry of :func:`port_outputs` (kernel units -> SI)."""
        Cr, F, w0 = self.params.clearance, self.norm.force, self.norm.omega0
        return np.array([Cr, Cr, Cr, Cr, 1.0, 1.0, w0, w0, Cr, F, F, F, F, F])

    def port_outputs(self, tau: float, y: np.ndarray, out: np.ndarray) -> int:
        """The FMU output ports at kernel state ``y`` (kernel units, order of
        :data:`PORTS`), written into ``out``; multiply by :meth:`output_scales` for SI.
        Returns the kernel status (non-zero: a journal at eps >= 1)."""
        return port_outputs(self.model_id == GEARPAIR6, tau, y, self.p, out)

    def static_tooth_force(self) -> float:
        """Static tooth load F = M1/R1 [N] of the constant part of the driving torque (the
        mean mesh force of the free-rotation model in steady state: torque balance of gear 1)."""
        return self.params.M1.M0 / self.params.R1

    def bearing_equilibria(self, omega1: float, tooth_force: float | None = None):
        """Static journal positions (x1, y1), (x2, y2) [m] under weight and tooth load at
        speed omega1 [rad/s] (bearing 2 spins at -omega1 R1/R2)."""
        P = self.params
        F = self.static_tooth_force() if tooth_force is None else tooth_force
        (gx1, gy1), (gx2, gy2) = P.weights
        omega2 = omega1 / P.gear_ratio
        if self.linear_bearings is not None:
            return tuple(tuple(lb.x0) for lb in self.linear_bearings)
        e1 = self.bearing.static_equilibrium((gx1, gy1 - F), omega1)
        e2 = self.bearing.static_equilibrium((gx2, gy2 + F), -omega2)
        return e1, e2


class GearPair6(GearPairModel):
    """Six-DOF gear pair with free rotation and torque inputs, eq. (12)."""

    model_id = GEARPAIR6
    state_names = STATE6

    def _pack(self):
        return pack(self.params, linear_bearings=self.linear_bearings)

    def _tolerances(self):
        rtol, atol = super()._tolerances()
        rtol[2] = 0.0          # phi1 grows without bound: absolute error only
        return rtol, atol

    def to_kernel(self, x):
        x = np.asarray(x, dtype=float)
        P, Cr, w0 = self.params, self.params.clearance, self.norm.omega0
        y = np.empty(x.shape)
        y[..., [0, 1, 3, 4]] = x[..., [0, 1, 3, 4]] / Cr
        y[..., 2] = x[..., 2]
        y[..., 5] = (P.R1 * x[..., 2] - P.R2 * x[..., 5]) / Cr
        y[..., [6, 7, 9, 10]] = x[..., [6, 7, 9, 10]] / (Cr * w0)
        y[..., 8] = x[..., 8] / w0
        y[..., 11] = (P.R1 * x[..., 8] - P.R2 * x[..., 11]) / (Cr * w0)
        return y

    def from_kernel(self, y):
        y = np.asarray(y, dtype=float)
        P, Cr, w0 = self.params, self.params.clearance, self.norm.omega0
        x = np.empty(y.shape)
        x[..., [0, 1, 3, 4]] = y[..., [0, 1, 3, 4]] * Cr
        x[..., 2] = y[..., 2]
        x[..., 5] = (P.R1 * y[..., 2] - Cr * y[..., 5]) / P.R2
        x[..., [6, 7, 9, 10]] = y[..., [6, 7, 9, 10]] * Cr * w0
        x[..., 8] = y[..., 8] * w0
        x[..., 11] = (P.R1 * y[..., 8] * w0 - Cr * w0 * y[..., 11]) / P.R2
        return x

    def static_state(self, omega1: float, phi1: float = 0.0, tooth_force: float | None = None) -> np.ndarray:
        """SI state at speed omega1 [rad/s] with both journals at their static equilibria and
        the mesh deflected by the static tooth load ``tooth_force`` [N] (default
        :meth:`static_tooth_force`); a good start for a long-time run."""
        P = self.params
        F = self.static_tooth_force() if tooth_force is None else float(tooth_force)
        (x1, y1), (x2, y2) = self.bearing_equilibria(omega1, F)
        w0 = (P.backlash + F / P.k0) if F >= 0 else (-P.backlash + F / P.k0)
        e = P.e0 + sum(c * fmath.cos((k + 1) * P.n1 * phi1) for k, c in enumerate(P.e_cos)) \
            + sum(s * fmath.sin((k + 1) * P.n1 * phi1) for k, s in enumerate(P.e_sin))
        delta = w0 - y1 + y2 + e           # R1 phi1 - R2 phi2, eq. (7)
        phi2 = (P.R1 * phi1 - delta) / P.R2
        return np.array([x1, y1, phi1, x2, y2, phi2, 0, 0, omega1, 0, 0, omega1 / P.gear_ratio])

    def mesh_section_event(self, phase: float = 0.0, capacity: int = 100000) -> Event:
        """Stroboscopic Poincare section of the torque-driven model on the mesh angle:
        ``n1 phi1 = phase (mod 2 pi)``, crossed with phi1 increasing."""
        a = np.zeros(self.n)
        a[2] = 1.0
        n1 = self.params.n1
        return Event(a, c=phase / n1, period=2 * math.pi / n1, direction=1, capacity=capacity)



class GearPair5(GearPairModel):
    """Five-DOF gear pair with prescribed mean speed omega1 [rad/s], eq. (18)."""

    model_id = GEARPAIR5
    state_names = STATE5

    def __init__(self, params: GearPairParams | None = None, omega1: float = 0.0, **kw):
        if not (math.isfinite(omega1) and omega1 >= 0):
            raise ParameterError("omega1", omega1, ">= 0", "rad/s")
        self.omega1 = float(omega1)
        super().__init__(params, **kw)

    def _pack(self):
        return pack(self.params, omega1=self.omega1, linear_bearings=self.linear_bearings)

    def static_tooth_force(self) -> float:
        """Mean mesh force F = m (R1 M1/I1 + R2 M2/I2) [N] of eq. (15) with the torques' constant
        parts (and the speed terms at the prescribed speed); equals M1/R1 when M1/R1 = M2/R2."""
        P = self.params
        om1 = self.omega1
        om2 = om1 / P.gear_ratio
        M1 = P.M1(0.0, 0.0, om1) - P.M1.A_t - P.M1.A_phi
        M2 = P.M2(0.0, 0.0, om2) - P.M2.A_t - P.M2.A_phi
        return P.m * (P.R1 * M1 / P.I1 + P.R2 * M2 / P.I2)

    @property
    def mesh_period(self) -> float:
        """T_M = 2 pi / (n1 omega1) [s]."""
        return 2 * math.pi / (self.params.n1 * self.omega1)

    def to_kernel(self, x):
        x = np.asarray(x, dtype=float)
        Cr, w0 = self.params.clearance, self.norm.omega0
        y = np.empty(x.shape)
        y[..., :5] = x[..., :5] / Cr
        y[..., 5:] = x[..., 5:] / (Cr * w0)
        return y

    def from_kernel(self, y):
        y = np.asarray(y, dtype=float)
        Cr, w0 = self.params.clearance, self.norm.omega0
        x = np.empty(y.shape)
        x[..., :5] = y[..., :5] * Cr
        x[..., 5:] = y[..., 5:] * Cr * w0
        return x

    def static_state(self, tooth_force: float | None = None) -> np.ndarray:
        """SI state with both journals at static equilibrium and the static mesh deflection
        under ``tooth_force`` [N] (default :meth:`static_tooth_force`)."""
        P = self.params
        F = self.static_tooth_force() if tooth_force is None else float(tooth_force)
        (x1, y1), (x2, y2) = self.bearing_equilibria(self.omega1, F)
        w0 = (P.backlash + F / P.k0) if F >= 0 else (-P.backlash + F / P.k0)
        return np.array([x1, y1, w0, x2, y2, 0, 0, 0, 0, 0], dtype=float)

    def stroboscopic(self, x0, n_periods: int, *, transient: int = 0, period_multiple: int = 1):
        """Poincare points at t = k T_M (exact step ends) after ``transient`` mesh periods."""
        T = self.mesh_period * period_multiple
        t_eval = np.arange(transient, n_periods + 1) * T
        sol = self.simulate(x0, (0.0, n_periods * T), t_eval=t_eval)
        return sol
