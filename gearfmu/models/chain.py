"""SI API of drivetrain chains: :class:`ShaftParams` and :class:`Chain` (docs/drivetrain.md).

A chain is N six-DOF gear pairs (eq. 12) in series: gear 2 of stage i drives gear 1 of
stage i + 1 through a massless torsional shaft (eq. 1). Stage 1's driving torque is its
``M1`` law (the motor), stage N's resisting torque its ``M2`` law (the load); the other
torque laws of the stages are replaced by the shaft torques. The SI state is the
concatenation of the stages' SI states (12 each, :data:`gearfmu.physics.gearpair.STATE6`);
the kernel (model id ``CHAIN``) integrates each stage in its own normalisation, in seconds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gearfmu.errors import BearingContactError, IntegrationError, ParameterError
from gearfmu.integrate import Event, Integrator, dop853
from gearfmu.physics.chain import kernels as C
from gearfmu.physics.gearpair import kernels as K
from gearfmu.models.gearpair import PORTS, STATE6, GearPair6, simulate_model
from gearfmu.physics.params import GearPairParams
from gearfmu.physics.rhs import CHAIN

__all__ = ["ShaftParams", "Chain", "ChainStart"]


@dataclass(frozen=True)
class ShaftParams:
    """A massless torsional shaft: stiffness ``k_t`` [N m/rad] > 0, damping ``c_t``
    [N m s/rad] >= 0 (docs/drivetrain.md eq. 1). :meth:`from_geometry` computes them from a
    solid shaft's length, diameter and shear modulus (eq. 2) and a damping ratio (eq. 3)."""

    k_t: float
    c_t: float = 0.0

    def __post_init__(self):
        if not (math.isfinite(self.k_t) and self.k_t > 0):
            raise ParameterError("k_t", self.k_t, "> 0", "N m/rad")
        if not (math.isfinite(self.c_t) and self.c_t >= 0):
            raise ParameterError("c_t", self.c_t, ">= 0", "N m s/rad")

    @classmethod
    def from_geometry(cls, *, length: float, diameter: float, G: float, c_t: float | None = None,
                      zeta: float | None = None, J_ref: float | None = None) -> "ShaftParams":
        """k_t = G pi d^4 / (32 L) (eq. 2); c_t as given, or 2 zeta sqrt(k_t J_ref) (eq. 3)."""
        for name, v in (("length", length), ("diameter", diameter), ("G", G)):
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(name, v, "> 0", "Pa" if name == "G" else "m")
        k = float(C.torsional_stiffness(G, diameter, length))
        if zeta is None:
            return cls(k, 0.0 if c_t is None else c_t)
        if c_t is not None:
            raise ParameterError("c_t/zeta", (c_t, zeta), "give c_t or zeta, not both")
        if not (math.isfinite(zeta) and zeta >= 0):
            raise ParameterError("zeta", zeta, ">= 0")
        if J_ref is None or not (math.isfinite(J_ref) and J_ref > 0):
            raise ParameterError("J_ref", J_ref, "> 0 (with zeta)", "kg m2")
        return cls(k, float(C.ratio_damping(zeta, k, J_ref)))


@dataclass(frozen=True)
class ChainStart:
    """The consistent start of a chain (:meth:`Chain.start`), SI: each stage's start speed
    and angle of gear 1, each shaft's start torque and unstrained relative angle Delta0, and
    the SI start state. These are the FMU parameters of the co-simulated chain
    (GearPair6 ``omega1_start``, ``phi1_start``; Shaft ``T_start``, ``Delta0``)."""

    omega1: tuple
    phi1: tuple
    T_start: tuple
    Delta0: tuple
    x0: np.ndarray


class _Seconds:
    """The chain integrates in seconds: the identity where a model has its normalisation."""

    @staticmethod
    def time(t):
        return t

    @staticmethod
    def time_si(t):
        return t


class Chain:
    """N gear stages (six-DOF, eq. 12) coupled by N - 1 shafts, one state vector.

    Parameters
    ----------
    stages : sequence of GearPairParams
        Stage 1 first; its ``M1`` drives, the last stage's ``M2`` resists.
    shafts : sequence of ShaftParams
        ``len(stages) - 1`` shafts, shaft i between stages i and i + 1.
    rtol, atol : float
        Integrator tolerances in each stage's kernel units (as :class:`GearPair6`).
    """

    model_id = CHAIN

    def __init__(self, stages, shafts=(), *, rtol: float = 1e-9, atol: float = 1e-9):
        stages = list(stages)
        shafts = list(shafts)
        if not stages or not all(isinstance(s, GearPairParams) for s in stages):
            raise ParameterError("stages", stages, "one or more GearPairParams")
        if len(shafts) != len(stages) - 1 or not all(isinstance(s, ShaftParams) for s in shafts):
            raise ParameterError("shafts", shafts, f"{len(stages) - 1} ShaftParams (one between "
                                 "consecutive stages)")
        self.stages = [GearPair6(P, rtol=rtol, atol=atol) for P in stages]
        self.shafts = shafts
        self.n_stages = len(stages)
        self.rtol, self.atol = rtol, atol
        self.norm = _Seconds()
        self.state_names = tuple(f"{k + 1}.{s}" for k in range(self.n_stages) for s in STATE6)
        self.p = self._pack()

    @property
    def n(self) -> int:
        return C.NY * self.n_stages

    def _pack(self, delta0=None) -> np.ndarray:
        N = self.n_stages
        p = np.zeros(C.size(N))
        p[C.C_N] = N
        p[C.C_CONTACT] = -1
        for i, m in enumerate(self.stages):
            o = C.C_HEAD + i * C.STAGE_SIZE
            F = m.norm.force
            p[o + C.S_OMEGA0] = m.norm.omega0
            p[o + C.S_TQ1] = F * m.params.R1
            p[o + C.S_TQ2] = F * m.params.R2
            q = m.p.copy()
            if i > 0:           # M1 from the shaft before
                q[K.P_T1:K.P_T1 + K.NTL] = 0.0
            if i < N - 1:       # M2 from the shaft after
                q[K.P_T2:K.P_T2 + K.NTL] = 0.0
            p[o + C.S_P:o + C.S_P + K.P_SIZE] = q
        for j, s in enumerate(self.shafts):
            h = C.C_HEAD + N * C.STAGE_SIZE + j * C.SHAFT_SIZE
            p[h + C.SH_KT] = s.k_t
            p[h + C.SH_CT] = s.c_t
            p[h + C.SH_DELTA0] = 0.0 if delta0 is None else delta0[j]
        return p

    # ------------------------------------------------------------------ state
    def _by_stage(self, a, method: str):
        """``a`` (states along the last axis) converted stage by stage by each stage's model
        ``method`` (``"to_kernel"`` or ``"from_kernel"``)."""
        a = np.asarray(a, dtype=float)
        out = np.empty(a.shape)
        for i, m in enumerate(self.stages):
            sl = slice(C.NY * i, C.NY * (i + 1))
            out[..., sl] = getattr(m, method)(a[..., sl])
        return out

    def to_kernel(self, x):
        return self._by_stage(x, "to_kernel")

    def from_kernel(self, y):
        return self._by_stage(y, "from_kernel")

    def start(self, omega1: float, phi1: float = 0.0, t0: float = 0.0) -> ChainStart:
        """The chain at rest relative to its mean rotation: stage 1 at speed ``omega1``
        [rad/s] and angle ``phi1``, each following stage at the speed of the gear driving it
        (angle 0), every stage at its static equilibrium (:meth:`GearPair6.static_state`)
        under the torque it transmits at steady state (shaft i: T_i = M1_i R2_i / R1_i, the
        torque balance of gear 2, M1_1 the motor law at the start), every shaft twisted by
        T_i / k_t. Sets the shafts' Delta0 in this chain's parameters."""
        om, ph = float(omega1), float(phi1)
        M1 = self.stages[0].params.M1(t0, ph, om)
        oms, phs, Ts, deltas = [om], [ph], [], []
        for i, m in enumerate(self.stages[:-1]):
            P = m.params
            x = m.static_state(om, ph, M1 / P.R1)
            T = M1 * P.R2 / P.R1
            ph_next = 0.0
            deltas.append(float(x[5] - ph_next - T / self.shafts[i].k_t))
            Ts.append(float(T))
            M1, om, ph = T, float(x[11]), ph_next
            oms.append(om)
            phs.append(ph)
        return self.start_from(oms, phs, Ts, deltas, t0)

    def start_from(self, omega1, phi1, T_start, Delta0, t0: float = 0.0) -> ChainStart:
        """The start the co-simulated chain computes from these FMU parameters: stage i's
        static state at its ``omega1_start``, ``phi1_start`` under the torque its M1 input
        sees during initialisation (the motor law for stage 1, the shaft's ``T_start`` for
        the others: the Shaft FMU's output then); shafts with ``Delta0``. Sets Delta0 in
        this chain's parameters."""
        N = self.n_stages
        omega1, phi1 = [float(v) for v in omega1], [float(v) for v in phi1]
        T_start, Delta0 = [float(v) for v in T_start], [float(v) for v in Delta0]
        if not (len(omega1) == len(phi1) == N and len(T_start) == len(Delta0) == N - 1):
            raise ParameterError("start", (omega1, phi1, T_start, Delta0),
                                 f"{N} speeds and angles, {N - 1} shaft torques and angles")
        xs = []
        for i, m in enumerate(self.stages):
            M1 = m.params.M1(t0, phi1[0], omega1[0]) if i == 0 else T_start[i - 1]
            xs.append(m.static_state(omega1[i], phi1[i], M1 / m.params.R1))
        self.p = self._pack(Delta0)
        return ChainStart(tuple(omega1), tuple(phi1), tuple(T_start), tuple(Delta0),
                          np.concatenate(xs))

    # ------------------------------------------------------------------ integration
    def _tolerances(self):
        rtol = np.full(self.n, float(self.rtol))
        atol = np.full(self.n, float(self.atol))
        rtol[2::C.NY] = 0.0        # every stage's phi1 grows without bound: absolute error only
        return rtol, atol

    def integrator(self, x0, t0: float = 0.0, **kw) -> Integrator:
        """An :class:`~gearfmu.integrate.Integrator` (DOP853: the chain has no Jacobian for
        Radau IIA) in the chain's kernel units, time in seconds."""
        rtol, atol = self._tolerances()
        return Integrator(CHAIN, self.p, self.to_kernel(np.asarray(x0, float)), t0, rtol=rtol,
                          atol=atol, method="dop853", **kw)

    def simulate(self, x0, t_span, *, t_eval=None, n_out=None, event: Event | None = None,
                 max_steps: int = 50_000_000, hmax=None):
        """Integrate from SI state ``x0`` (call :meth:`start` first for its Delta0) over
        ``t_span`` [s]; a :class:`gearfmu.physics.gearpair.Solution`."""
        return simulate_model(self, x0, t_span, t_eval=t_eval, n_out=n_out, event=event,
                              max_steps=max_steps, hmax=hmax)

    def mesh_section_event(self, stage: int = 0, capacity: int = 100000) -> Event:
        """Poincare section of stage ``stage`` (0-based) on its mesh angle n1 phi1 = 0 (mod 2 pi)."""
        a = np.zeros(self.n)
        a[C.NY * stage + 2] = self.stages[stage].params.n1
        return Event(a=a, c=0.0, period=2 * math.pi, direction=1, capacity=capacity)

    def _raise(self, r, integ):
        if r.status in (dop853.CONTACT1, dop853.CONTACT2):
            i = int(self.p[C.C_CONTACT])
            x = self.from_kernel(integ.y[None, :])[0][C.NY * i:C.NY * (i + 1)]
            b = r.status
            st = {"t": r.t, "x": x[STATE6.index(f"u{b}")], "y": x[STATE6.index(f"v{b}")]}
            P = self.stages[i].params
            eps = math.hypot(st["x"], st["y"]) / P.clearance
            raise BearingContactError(eps, st, where=f"stage {i + 1}, bearing {b}",
                                      limit=P.eps_contact)
        raise IntegrationError(f"integration stopped: {r.message}", r.t)

    # ------------------------------------------------------------------ outputs
    def outputs(self, t, x) -> dict:
        """Per stage k (1-based) the gear-pair FMU ports ``"k.u1"``, ... (:data:`PORTS`,
        SI) and per shaft j the torque ``"shaft j.T"`` and twist, at SI states ``x``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        Y = np.ascontiguousarray(self.to_kernel(np.atleast_2d(x)))
        out = {}
        tmp = np.empty(len(PORTS))
        for i, m in enumerate(self.stages):
            sc = m.output_scales()
            cols = np.empty((len(t), len(PORTS)))
            tau = m.norm.time(t)
            for k in range(len(t)):
                m.port_outputs(tau[k], np.ascontiguousarray(Y[k, C.NY * i:C.NY * (i + 1)]), tmp)
                cols[k] = tmp * sc
            for j, name in enumerate(PORTS):
                out[f"{i + 1}.{name}"] = cols[:, j]
        p = self.p.copy()
        for j in range(self.n_stages - 1):
            T = np.array([C.chain_shaft_torque(Y[k], p, j) for k in range(len(t))])
            out[f"shaft{j + 1}.T"] = T
            d0 = p[C.C_HEAD + self.n_stages * C.STAGE_SIZE + j * C.SHAFT_SIZE + C.SH_DELTA0]
            out[f"shaft{j + 1}.twist"] = out[f"{j + 1}.phi2"] - out[f"{j + 2}.phi1"] - d0
        return out
