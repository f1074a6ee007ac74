r"""The flexible geared train of paper section 4 (Fig. 2): reduced (CMS) and complete (FE) models.

Components (paper section 4): A = motor + driving shaft + pinion (+ journal node),
B = the gear-pair super-element (gear mesh with backlash and periodic stiffness, eqs. 7-10,
and the two non-linear journal bearings, eq. 11), C = driven gear + driven shaft + load.
A and C are linear FE models (:mod:`gearfmu.physics.train.shaft`, eq. 21); :class:`ReducedTrain` reduces
each by component mode synthesis in Craig-Chang form (:mod:`gearfmu.physics.train.cms`, eqs. 22-24: per
component 3 rigid-body + ``n_modes`` elastic free-interface modes + 5 boundary DOFs, the
paper's 26 DOF for ``n_modes = 5``); :class:`CompleteTrain` keeps every FE DOF. Both are
coupled by B on the physical boundary coordinates (eqs. 25-26: the energies add, and the
virtual work of the mesh and bearing forces acts on the boundary DOFs) and integrated by
the same numba DOP853 kernel (:mod:`gearfmu.physics.train.kernels`, model id ``TRAIN``).

Conventions
-----------
* Fixed frame as the gear pair: ``x`` horizontal, ``y`` along the line of action, gravity
  ``+y``; both shafts along ``+z``. Lateral DOFs ``(x, theta_y)``, ``(y, theta_x)``
  (:mod:`gearfmu.physics.train.shaft`).
* Torsion: shaft A positive about +z (``phi1``); shaft C positive in its own sense of
  rotation, about -z (``phi2``), so that rolling without slip is ``R1 phi1 = R2 phi2`` as in
  the gear-pair models. (Torsion is decoupled from bending in M, K and G, so the sign
  convention of a whole component's torsion is free.) The gyroscopic matrix of C is built with
  its physical spin ``-omega1 R1/R2`` about +z.
* Mesh, eq. (7): ``w = R1 theta_g1 - R2 theta_g2 + v1 - v2 - e(phi1)`` with ``v_i`` the gear
  centres' y; the mesh force ``fg`` acts as ``-fg`` on (v1, R1 theta_g1) and ``+fg`` on
  (v2, R2 theta_g2), eqs. (2), (3), (5), (6).
* Inputs: motor torque ``M1`` on the motor node (shaft A's far end), load torque ``M2``
  resisting on the load node (shaft C's far end), both :class:`~gearfmu.physics.params.TorqueLaw`
  of that node's angle and speed, stored as coefficients in ``p`` (``set_torques`` makes them
  constants for an FMU's zero-order hold).
* Journal spin: bearing 1 turns with the pinion (+phi1'), bearing 2 with the driven gear
  (-phi2' about +z). (The journal and its gear differ only by the twist of 60 mm of shaft.)

Why normalised kernel units (eq. 13 style) rather than SI with per-component tolerances: the
film-force kernels are dimensionless in ``Cr`` and take velocities and spin in one time unit,
the mesh and torque kernels of the gear pair are normalised by ``k0 Cr`` and ``omega0`` — reusing
them unchanged keeps one implementation of each non-linear element; and scaling *every*
coordinate (translations, rotations, modal amplitudes) to "one clearance of displacement"
makes a single ``atol`` mean the same physical accuracy for all 2n states and for the
gear-pair models (SI would mix 1e-6 m, 1e-4 rad and 1e3 rad/s in one error norm). The
rigid rotation ``phi1`` is kept in radians, absolute tolerance only (as in ``GearPair6``).
SI stays at this API: states, outputs, parameters.

SI state vector: the model's generalised coordinates and their rates, ``x = (q, q_dot)``:
for :class:`CompleteTrain` the FE DOFs of A then C [m, rad]; for :class:`ReducedTrain` per
component ``(q_R, q_E, u_b)`` with ``q_R, q_E`` in metres of the mode's largest displacement
(rotations weighted by 0.1 m) and ``u_b`` the physical boundary DOFs (journal x, y; gear
x, y, torsion). :attr:`TrainModel.state_names` names them.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy import linalg

from gearfmu.physics import fmath
from gearfmu.physics.train import cms
from gearfmu.physics.bearing import JournalBearing
from gearfmu.errors import BearingContactError, IntegrationError, ParameterError
from gearfmu.integrate import Event, Integrator, resolve_method
from gearfmu.integrate import dop853
from gearfmu.physics.mesh import DAMPING_CONTACT, DAMPING_LINEAR
from gearfmu.physics.gearpair import kernels as K
from gearfmu.physics.train import kernels as TK
from gearfmu.physics.rhs import TRAIN
from gearfmu.physics.params import GearPairParams, Normalisation
from gearfmu.physics.train.shaft import ShaftModel, TrainGeometry

__all__ = ["TrainParams", "TrainModel", "ReducedTrain", "CompleteTrain", "TRAIN_OUTPUTS",
           "train_modes"]

#: length that scales rotations to displacements in the kernel coordinates and in the
#: column scaling of the CMS basis [m] (a rotation of Cr/ROT_LENGTH is "one clearance")
ROT_LENGTH = 0.1
#: boundary DOFs of each component, in the order of its u_b
BOUNDARY = (("bearing", "x"), ("bearing", "y"), ("gear", "x"), ("gear", "y"), ("gear", "tz"))
#: SI outputs of :meth:`TrainModel.outputs`
TRAIN_OUTPUTS = ("u1", "v1", "u2", "v2", "w", "w_dot", "k_g", "F_mesh", "Fb1x", "Fb1y", "Fb2x",
                 "Fb2y", "omega_motor", "omega_load", "xj1", "yj1", "xj2", "yj2", "phi1")


@dataclass(frozen=True)
class TrainParams:
    """SI parameters of the flexible train (paper section 4, Fig. 2).

    Attributes
    ----------
    gear : GearPairParams
        Gears, journal bearings, mesh, gravity and the torque laws (``M1`` acts on the motor
        node, ``M2`` on the load node): the nominal gear pair by default.
    geometry : TrainGeometry
        Shafts, motor rotor, load, supports (documented defaults in :class:`TrainGeometry`).
    zeta_s : float
        Modal damping ratio of every elastic mode of components A and C (choice: 0.02, a
        typical value for a bolted/keyed steel shaft assembly; the paper gives none).
    gyroscopic : bool
        Gyroscopic terms of shafts and disks (paper Fig. 10 curve 3). Default False: the
        paper's basic comparison (Table 1, curves 1-2) is without them.
    """

    gear: GearPairParams = field(default_factory=GearPairParams)
    geometry: TrainGeometry = field(default_factory=TrainGeometry)
    zeta_s: float = 0.02
    gyroscopic: bool = False

    def __post_init__(self):
        if not (0.0 <= self.zeta_s < 1.0):
            raise ParameterError("zeta_s", self.zeta_s, "0 <= zeta_s < 1")
        if not isinstance(self.gear, GearPairParams):
            raise ParameterError("gear", self.gear, "a GearPairParams")
        if self.gear.gravity_angle != 0.0:
            raise ParameterError("gear.gravity_angle", self.gear.gravity_angle,
                                 "0 (the flexible train applies gravity along the line of action)", "rad")
        if not isinstance(self.geometry, TrainGeometry):
            raise ParameterError("geometry", self.geometry, "a TrainGeometry")

    def replace(self, **changes) -> "TrainParams":
        return replace(self, **changes)


class _Component:
    """One linear component in its model coordinates q (FE DOFs or Craig-Chang)."""

    def __init__(self, fe: ShaftModel, name: str, zeta: float, R: float, n_modes: int | None):
        self.fe = fe
        self.name = name
        self.R = R
        om, Phi, r = cms.free_interface_modes(fe.M, fe.K)
        self.n_rigid = r
        Cphys = cms.modal_damping(fe.M, Phi[:, r:], om[r:], zeta)
        self.bdofs = np.array([fe.dof(nd, c) for nd, c in BOUNDARY])
        w = np.where(fe.kind() == 0, 1.0, ROT_LENGTH)
        if n_modes is None:
            self.T = np.eye(fe.n_dof)
            self.M, self.K, self.C, self.G = fe.M, fe.K, Cphys, fe.G
            self.coord_names = tuple(f"{name}.{s}" for s in fe.dof_names())
            self.coord_weight = w                         # SI size of "1 m" per coordinate
            self.bidx = self.bdofs.copy()
        else:
            red = cms.craig_chang(fe.M, fe.K, self.bdofs, n_modes, C=Cphys, G=fe.G, weights=w)
            self.red = red
            self.T, self.M, self.K, self.C, self.G = red.T, red.M, red.K, red.C, red.G
            nb = len(self.bdofs)
            self.coord_names = (tuple(f"{name}.qR{i + 1}" for i in range(r))
                                + tuple(f"{name}.qE{i + 1}" for i in range(n_modes))
                                + tuple(f"{name}.{nd}.{c}" for nd, c in BOUNDARY))
            cw = np.ones(red.n)
            cw[-nb:] = w[self.bdofs]
            self.coord_weight = cw
            self.bidx = red.boundary_coords
        self.n = self.T.shape[1]
        # rigid rotation (unit torsion) in q: T r = 1 on every torsion DOF. lstsq leaves
        # round-off (~1e-13) on the coordinates that have no part in it (lateral DOFs, the
        # interface-fixed modes): those entries would add r_k phi1, growing with the angle, to
        # the coordinate outputs q (fmus/_train.py); they are exact zeros
        r_rot = linalg.lstsq(self.T, fe.rotation())[0]
        r_rot[np.abs(r_rot) <= 1e-9 * np.abs(r_rot).max()] = 0.0
        self.r_rot = r_rot

    def row(self, node, comp) -> np.ndarray:
        """Physical DOF as a row over q (``u_dof = row . q``)."""
        return self.T[self.fe.dof(node, comp)].copy()

    def b(self, key) -> int:
        """q-index of boundary DOF ``key`` in {'bx', 'by', 'gx', 'gy', 'gt'}."""
        return int(self.bidx[("bx", "by", "gx", "gy", "gt").index(key)])


class TrainModel:
    """Common part of :class:`ReducedTrain` and :class:`CompleteTrain` (SI API).

    Parameters
    ----------
    params : TrainParams, optional
        Defaults: the nominal gear pair on the default train geometry.
    rtol, atol : float
        Integrator tolerances in kernel units (``atol`` in clearances; phi1: ``atol`` rad,
        absolute only).
    linear_bearings : pair of LinearBearing, optional
        Replace the film model by the eight-coefficient bearing of eq. (20) (tests).
    method : {"auto", "radau5", "dop853"}
        Integration method of :meth:`integrator` and :meth:`simulate`
        (:class:`~gearfmu.integrate.Integrator`); ``"auto"`` is Radau IIA (order 5): the
        film damping on the light journal nodes makes the train stiff (an eigenvalue near
        -500 omega0), where the explicit DOP853 is held to ~240 steps per mesh period.
    """

    model_id = TRAIN
    n_modes: int | None = None

    def __init__(self, params: TrainParams | None = None, *, rtol: float = 1e-9,
                 atol: float = 1e-9, linear_bearings=None, method: str = "auto"):
        self.method = resolve_method(method, TRAIN)
        self.params = params if params is not None else TrainParams()
        P = self.params.gear
        self.norm = Normalisation(P)
        if not (rtol >= 0 and atol > 0):
            raise ParameterError("rtol/atol", (rtol, atol), "rtol >= 0, atol > 0 (normalised units)")
        self.rtol, self.atol = float(rtol), float(atol)
        self.linear_bearings = linear_bearings
        self.bearing = JournalBearing(P.length, P.diameter, P.clearance, P.viscosity,
                                      model=P.bearing_model)
        g = self.params.geometry
        self.A = _Component(g.component_A(P), "A", self.params.zeta_s, P.R1, self.n_modes)
        self.C = _Component(g.component_C(P), "C", self.params.zeta_s, P.R2, self.n_modes)
        self._assemble()
        self.p = self._pack()

    # ------------------------------------------------------------------ assembly
    def _assemble(self):
        P = self.params.gear
        A, C = self.A, self.C
        nA, nC = A.n, C.n
        n = nA + nC
        self.n_q = n
        self.sA = slice(0, nA)
        self.sC = slice(nA, n)
        bd = linalg.block_diag
        self.M = bd(A.M, C.M)
        self.K = bd(A.K, C.K)
        self.Cd = bd(A.C, C.C)
        ratio = P.R1 / P.R2
        # G per rad/s of omega1: shaft A spins at +omega1, shaft C at -omega1 R1/R2 about +z
        self.G = bd(A.G, -ratio * C.G)
        self.r = np.concatenate([A.r_rot, ratio * C.r_rot])
        self.j = A.b("gt")

        def glob(comp, row):
            v = np.zeros(n)
            v[self.sA if comp is A else self.sC] = row
            return v

        self.glob = glob
        self.rows = {
            "xj1": glob(A, A.row("bearing", "x")), "yj1": glob(A, A.row("bearing", "y")),
            "xj2": glob(C, C.row("bearing", "x")), "yj2": glob(C, C.row("bearing", "y")),
            "u1": glob(A, A.row("gear", "x")), "v1": glob(A, A.row("gear", "y")),
            "u2": glob(C, C.row("gear", "x")), "v2": glob(C, C.row("gear", "y")),
            "tm": glob(A, A.row("motor", "tz")), "tl": glob(C, C.row("load", "tz")),
            "t1": glob(A, A.row("gear", "tz")), "t2": glob(C, C.row("gear", "tz")),
        }
        # dw/dq, eq. (7) (without e)
        self.gw = (self.rows["v1"] - self.rows["v2"] + P.R1 * self.rows["t1"]
                   - P.R2 * self.rows["t2"])
        grav = P.g if P.gravity else 0.0
        self.f_grav = np.concatenate([A.T.T @ A.fe.gravity(grav), C.T.T @ C.fe.gravity(grav)])
        # kernel coordinates: q = Q z (see train_kernels)
        Cr = P.clearance
        ell = Cr / np.concatenate([A.coord_weight, C.coord_weight])
        ell[self.j] = 0.0
        Q = np.diag(ell)
        Q[:, self.j] += self.r
        self.Q = Q
        self.Qinv = linalg.inv(Q)
        self.ell = ell
        # the rigid rotation must be a null vector of K, C, G (else phi1 would enter)
        for name, Mx in (("K", self.K), ("C", self.Cd)):
            res = np.linalg.norm(Mx @ self.r) / (np.linalg.norm(Mx) * np.linalg.norm(self.r))
            if res > 1e-9:
                raise RuntimeError(f"rigid rotation is not a null vector of {name} ({res:.2e})")

    # ------------------------------------------------------------------ packing
    def _pack(self) -> np.ndarray:
        P = self.params.gear
        nrm = self.norm
        Cr, k0, w0 = P.clearance, P.k0, nrm.omega0
        n = self.n_q
        Q, Qi = self.Q, self.Qinv
        # z'' = Q^-1 q'': (Q^T M Q)^-1 Q^T K Q = Q^-1 M^-1 K Q. Forming it this way loses only
        # cond(M); inverting Q^T M Q would square cond(Q) (phi1 in rad, the rest in Cr) into it.
        Mc = linalg.cho_factor(self.M)
        MiK = linalg.cho_solve(Mc, self.K)
        MiC = linalg.cho_solve(Mc, self.Cd)
        MiG = linalg.cho_solve(Mc, self.G)
        AK = -Qi @ MiK @ Q / w0 ** 2
        AC = -Qi @ MiC @ Q / w0
        AG = -Qi @ MiG @ Q
        for Ax in (AK, AC, AG):
            Ax[:, self.j] = 0.0            # exact: r is a null vector (checked in _assemble)
        p = np.zeros(TK.size(n))
        p[TK.TP_N] = n
        p[TK.TP_J] = self.j
        p[TK.TP_N1] = P.n1
        R = P.diameter / 2
        p[TK.TP_SIGMA] = 2 * P.viscosity * w0 * P.length * (R * R * R) / (k0 * (Cr * Cr * Cr))
        p[TK.TP_DL] = P.diameter / P.length
        p[TK.TP_BMODEL] = {"finite": 0, "short": 1}[P.bearing_model]
        p[TK.TP_CG] = P.c_g * w0 / k0
        p[TK.TP_B] = P.backlash / Cr
        p[TK.TP_DAMP] = DAMPING_CONTACT if P.mesh_damping == "contact" else DAMPING_LINEAR
        p[TK.TP_GYRO] = 1.0 if self.params.gyroscopic else 0.0
        p[TK.TP_MODE] = K.MODE_FREE_W
        nh = P.harmonic_count(K.NH_MAX)
        p[TK.TP_NH] = nh
        p[TK.TP_E0] = P.e0 / Cr
        for arr, off, scale in ((P.k_cos, TK.TP_KC, 1.0), (P.k_sin, TK.TP_KS, 1.0),
                                (P.e_cos, TK.TP_EC, 1 / Cr), (P.e_sin, TK.TP_ES, 1 / Cr)):
            p[off:off + len(arr)] = np.asarray(arr) * scale
        p[TK.TP_T1:TK.TP_T1 + K.NTL] = nrm.torque_law(P.M1, 1)
        p[TK.TP_T2:TK.TP_T2 + K.NTL] = nrm.torque_law(P.M2, 2)
        if self.linear_bearings is not None:
            p[TK.TP_BMODEL] = TK.BEARING_LINEAR
            for lb, off in zip(self.linear_bearings, (TK.TP_LB1, TK.TP_LB2)):
                p[off:off + 2] = np.asarray(lb.x0, dtype=float) / Cr
                p[off + 2:off + 4] = np.asarray(lb.F0, dtype=float) / (k0 * Cr)
                p[off + 4:off + 8] = (np.asarray(lb.K, dtype=float) / k0).ravel()
                p[off + 8:off + 12] = (np.asarray(lb.C, dtype=float) * w0 / k0).ravel()
        oA, oH, oB, o0 = TK.offsets(n)
        p[oA:oH] = np.hstack([AK, AC, AG]).T.ravel()       # by columns (kernels.py)
        rw = self.rows
        hrows = {TK.R_X1: rw["xj1"] / Cr, TK.R_Y1: rw["yj1"] / Cr, TK.R_X2: rw["xj2"] / Cr,
                 TK.R_Y2: rw["yj2"] / Cr, TK.R_W: self.gw / Cr, TK.R_U1: rw["u1"] / Cr,
                 TK.R_V1: rw["v1"] / Cr, TK.R_U2: rw["u2"] / Cr, TK.R_V2: rw["v2"] / Cr,
                 TK.R_TM: rw["tm"], TK.R_TL: rw["tl"], TK.R_T2: rw["t2"]}
        for k, a in hrows.items():
            h = Q.T @ a
            if k not in (TK.R_TM, TK.R_TL, TK.R_T2):
                h[self.j] = 0.0             # lateral rows and w do not see phi1 (exactly)
            p[oH + k * n: oH + (k + 1) * n] = h
        F = k0 * Cr / w0 ** 2
        cols = {TK.C_FX1: rw["xj1"] * F, TK.C_FY1: rw["yj1"] * F, TK.C_FX2: rw["xj2"] * F,
                TK.C_FY2: rw["yj2"] * F, TK.C_MESH: -self.gw * F, TK.C_M1: rw["tm"] * F * P.R1,
                TK.C_M2: rw["tl"] * F * P.R2}
        for k, a in cols.items():
            p[oB + k * n: oB + (k + 1) * n] = Qi @ linalg.cho_solve(Mc, a)
        p[o0:o0 + n] = Qi @ linalg.cho_solve(Mc, self.f_grav) / w0 ** 2
        TK.write_ranges(p)
        return p

    # ------------------------------------------------------------------ SI <-> kernel
    @property
    def state_names(self) -> tuple:
        q = self.A.coord_names + self.C.coord_names
        return q + tuple(s + "_dot" for s in q)

    @property
    def n(self) -> int:
        return 2 * self.n_q

    def to_kernel(self, x):
        """Kernel state ``(z, z')`` from SI ``(q, q_dot)`` (``q = Q z``, ``' = d/dtau``)."""
        x = np.asarray(x, dtype=float)
        n = self.n_q
        y = np.empty(x.shape)
        y[..., :n] = x[..., :n] @ self.Qinv.T
        y[..., n:] = x[..., n:] @ self.Qinv.T / self.norm.omega0
        return y

    def from_kernel(self, y):
        y = np.asarray(y, dtype=float)
        n = self.n_q
        x = np.empty(y.shape)
        x[..., :n] = y[..., :n] @ self.Q.T
        x[..., n:] = y[..., n:] @ self.Q.T * self.norm.omega0
        return x

    def _tolerances(self):
        rtol = np.full(self.n, self.rtol)
        atol = np.full(self.n, self.atol)
        rtol[self.j] = 0.0                  # phi1 grows without bound: absolute error only
        return rtol, atol

    def integrator(self, x0, t0: float = 0.0, **kw) -> Integrator:
        """An :class:`~gearfmu.integrate.Integrator` in kernel units started at SI state ``x0``
        (``method`` from the model unless given in ``kw``)."""
        kw.setdefault("method", self.method)
        rtol, atol = self._tolerances()
        return Integrator(self.model_id, self.p, self.to_kernel(np.asarray(x0, float)),
                          self.norm.time(t0), rtol=rtol, atol=atol, **kw)

    def simulate(self, x0, t_span, *, t_eval=None, n_out: int | None = None,
                 event: Event | None = None, max_steps: int = 50_000_000,
                 hmax: float | None = None):
        """Integrate from SI state ``x0`` over ``t_span = (t0, t1)`` [s] (as
        :meth:`gearfmu.models.gearpair.GearPair6.simulate`); returns a
        :class:`gearfmu.models.gearpair.Solution` whose ``outputs()`` are :data:`TRAIN_OUTPUTS`.
        Raises :class:`BearingContactError` on journal contact."""
        from gearfmu.models.gearpair import simulate_model
        return simulate_model(self, x0, t_span, t_eval=t_eval, n_out=n_out, event=event,
                              max_steps=max_steps, hmax=hmax)

    def _raise(self, r, integ):
        t_si = self.norm.time_si(r.t)
        if r.status in (dop853.CONTACT1, dop853.CONTACT2):
            i = r.status
            o = self.outputs(t_si, self.from_kernel(integ.y[None, :]))
            st = {"t": t_si, "x": float(o[f"xj{i}"][0]), "y": float(o[f"yj{i}"][0])}
            eps = math.hypot(st["x"], st["y"]) / self.params.gear.clearance
            raise BearingContactError(eps, st, where=f"bearing {i}")
        raise IntegrationError(f"integration stopped: {r.message}", t_si)

    def outputs(self, t, x) -> dict:
        """SI outputs along a trajectory: gear centres ``u1, v1, u2, v2`` [m], ``w``,
        ``w_dot``, ``k_g``, ``F_mesh`` (eq. 9) [N], film forces on the journals ``Fb1x ..
        Fb2y`` [N], shaft-end speeds ``omega_motor`` (about +z) and ``omega_load`` (in the
        driven shaft's sense) [rad/s], journal centres ``xj1 .. yj2`` [m], ``phi1`` [rad]."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        Y = np.ascontiguousarray(self.to_kernel(x))
        tau = np.ascontiguousarray(self.norm.time(np.atleast_1d(np.asarray(t, dtype=float))))
        out = np.empty((Y.shape[0], TK.NAUX))
        TK.aux_series(tau, Y, self.p, out)
        P = self.params.gear
        Cr, F, w0 = P.clearance, self.norm.force, self.norm.omega0
        o = {"u1": out[:, 0] * Cr, "v1": out[:, 1] * Cr, "u2": out[:, 2] * Cr,
             "v2": out[:, 3] * Cr, "w": out[:, 4] * Cr, "w_dot": out[:, 5] * Cr * w0,
             "k_g": out[:, 6] * P.k0, "F_mesh": out[:, 7] * F}
        for k, name in enumerate(("Fb1x", "Fb1y", "Fb2x", "Fb2y")):
            o[name] = out[:, 8 + k] * F
        o["omega_motor"] = out[:, 12] * w0
        o["omega_load"] = out[:, 13] * w0
        for k, name in enumerate(("xj1", "yj1", "xj2", "yj2")):
            o[name] = out[:, 14 + k] * Cr
        o["phi1"] = out[:, 18]
        return o

    def set_torques(self, M1: float, M2: float) -> None:
        """Make both shaft-end torques constant [N m] (an FMU's zero-order-hold inputs):
        ``M1`` drives the motor node, ``M2`` resists on the load node."""
        n = self.norm
        self.p[TK.TP_T1:TK.TP_T1 + K.NTL] = 0.0
        self.p[TK.TP_T2:TK.TP_T2 + K.NTL] = 0.0
        self.p[TK.TP_T1] = n.torque(M1, 1)
        self.p[TK.TP_T2] = n.torque(M2, 2)

    def mesh_period(self, omega1: float) -> float:
        """T_M = 2 pi / (n1 omega1) [s]."""
        return 2 * math.pi / (self.params.gear.n1 * omega1)

    def mesh_section_event(self, phase: float = 0.0, capacity: int = 100000) -> Event:
        """Stroboscopic section ``n1 phi1 = phase (mod 2 pi)`` (kernel units), phi1 increasing."""
        a = np.zeros(self.n)
        a[self.j] = 1.0
        n1 = self.params.gear.n1
        return Event(a, c=phase / n1, period=2 * math.pi / n1, direction=1, capacity=capacity)

    # ------------------------------------------------------------------ statics
    def static_loads(self, omega1: float):
        """The static loading of steady rotation at ``omega1`` [rad/s] (SI): the steady part
        ``M1`` of the motor torque, the tooth load ``F = M1/R1``, and per component (A, C)
        its reduced load vector ``f = T^T f_ext`` (gravity, the tooth load on the gear, the
        motor torque on A, the load torque ``R2 F`` on C) with the indices ``S`` of the
        journal x, y and the gear rotation: ``(M1, F, ((A, f_A, S_A), (C, f_C, S_C)))``,
        what :meth:`static_state` solves (and the native train FMU at build time)."""
        P = self.params.gear
        M1 = P.M1.M0 + P.M1.c1 * omega1 + P.M1.c2 * omega1 ** 2
        F = M1 / P.R1
        loads = []
        for comp, sgn in ((self.A, -1.0), (self.C, +1.0)):
            fe = comp.fe
            fext = fe.gravity(P.g if P.gravity else 0.0)
            fext[fe.dof("gear", "y")] += sgn * F
            fext[fe.dof("gear", "tz")] += sgn * comp.R * F
            if comp is self.A:
                fext[fe.dof("motor", "tz")] += M1
            else:
                fext[fe.dof("load", "tz")] -= P.R2 * F
            loads.append((comp, comp.T.T @ fext, [comp.b("bx"), comp.b("by"), comp.b("gt")]))
        return M1, F, tuple(loads)

    def static_state(self, omega1: float, phi1: float = 0.0) -> np.ndarray:
        r"""SI state of steady rotation at ``omega1`` [rad/s]: every component in static
        equilibrium under gravity, the static tooth load ``F = M1/R1`` (``M1`` the steady part
        of the motor torque at ``omega1``; the load torque is taken as ``R2 F``, the value at
        which the speed is steady), the journals at their film equilibria, the mesh deflected
        to ``w = b + F/k0`` (``-b + F/k0`` for ``F < 0``) and the rigid rotation ``phi1``.

        Each component in each plane is supported statically determinately (its support spring
        and its journal), so the journal loads follow from statics alone; the journal positions
        from :meth:`JournalBearing.static_equilibrium` (or the linear bearings' ``x0``), and
        the deflections from one linear solve with those positions prescribed.
        """
        P = self.params.gear
        if not (math.isfinite(omega1) and omega1 > 0):
            raise ParameterError("omega1", omega1, "> 0", "rad/s")
        _, F, loads = self.static_loads(omega1)
        omega2 = omega1 * P.R1 / P.R2
        qs = []
        for (comp, f, S), spin, lb in zip(loads, (omega1, -omega2), (0, 1)):
            q0, R = static_solve(comp.K, f, S, np.zeros(3))
            if self.linear_bearings is not None:
                xb, yb = self.linear_bearings[lb].x0
            else:
                xb, yb = self.bearing.static_equilibrium((-R[0], -R[1]), spin)
            q, _ = static_solve(comp.K, f, S, np.array([xb, yb, 0.0]))
            qs.append(q)
        qA, qC = qs
        qA = qA + self.A.r_rot * phi1
        th = P.n1 * phi1
        e = P.e0 + sum(c * fmath.cos((k + 1) * th) for k, c in enumerate(P.e_cos)) \
            + sum(s * fmath.sin((k + 1) * th) for k, s in enumerate(P.e_sin))
        ws = (P.backlash + F / P.k0) if F >= 0 else (-P.backlash + F / P.k0)
        v1 = qA[self.A.b("gy")]
        v2 = qC[self.C.b("gy")]
        th2 = (P.R1 * phi1 + v1 - v2 - e - ws) / P.R2
        qC = qC + self.C.r_rot * th2
        q = np.concatenate([qA, qC])
        return np.concatenate([q, self.r * omega1])

    def bearing_equilibria(self, omega1: float):
        """Static journal positions ((x1, y1), (x2, y2)) [m] at ``omega1``."""
        o = self.outputs(0.0, self.static_state(omega1))
        return (float(o["xj1"][0]), float(o["yj1"][0])), (float(o["xj2"][0]), float(o["yj2"][0]))

    # ------------------------------------------------------------------ linearisation
    def linearised(self, omega1: float):
        r"""Linearised train at the static state of ``omega1``, in the model coordinates q (SI):
        ``M q'' + C q' + K q = 0`` with the eight bearing coefficients of eq. (20) at the
        journal equilibria, the mean mesh stiffness ``k0`` and damping ``c_g`` (teeth in
        contact, eq. 19), the modal damping and, if enabled, the gyroscopic terms at
        ``omega1``. Returns ``(M, C, K)``."""
        P = self.params.gear
        (x1, y1), (x2, y2) = self.bearing_equilibria(omega1)
        omega2 = omega1 * P.R1 / P.R2
        Kl = self.K + P.k0 * np.outer(self.gw, self.gw)
        Cl = self.Cd + P.c_g * np.outer(self.gw, self.gw)
        if self.params.gyroscopic:
            Cl = Cl + omega1 * self.G
        for (x, y), spin, keys in (((x1, y1), omega1, ("xj1", "yj1")),
                                   ((x2, y2), -omega2, ("xj2", "yj2"))):
            if self.linear_bearings is not None:
                lb = self.linear_bearings[0 if keys[0] == "xj1" else 1]
                Kb, Cb = np.asarray(lb.K, float), np.asarray(lb.C, float)
            else:
                Kb, Cb = self.bearing.coefficients(x, y, spin)
            E = np.vstack([self.rows[keys[0]], self.rows[keys[1]]]).T
            Kl = Kl + E @ Kb @ E.T
            Cl = Cl + E @ Cb @ E.T
        return self.M, Cl, Kl

    def natural_frequencies(self, omega1: float, *, damped: bool = False) -> np.ndarray:
        r"""Natural frequencies [rad/s] of the linearised train at ``omega1``, ascending.

        ``damped=False`` (Table 1): the undamped problem ``K v = omega^2 M v`` with the
        bearing stiffness coefficients (non-symmetric: ``omega = Re sqrt(lambda)``), one value
        per DOF (the free rigid rotation of the train gives 0); damping and gyroscopic terms
        are left out. ``damped=True``: moduli ``|lambda|`` of the eigenvalues with
        ``Im lambda > 0`` of the full linearised system (film and modal damping, mesh damping,
        gyroscopics if enabled; the paper's "undamped natural frequency" of Fig. 5).
        """
        M, C, Kl = self.linearised(omega1)
        if not damped:
            lam = linalg.eigvals(Kl, M)
            om = np.sqrt(lam.astype(complex)).real
            return np.sort(np.abs(om))
        n = M.shape[0]
        Minv = linalg.inv(M)
        Asys = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Kl, -Minv @ C]])
        lam = linalg.eigvals(Asys)
        return np.sort(np.abs(lam[lam.imag > 1e-9 * np.abs(lam).max()]))


def static_solve(Kq, f, S, uS):
    """Solve K q = f + R with q[S] = uS prescribed; returns (q, R[S]) (R: support reactions)."""
    n = Kq.shape[0]
    S = np.asarray(S)
    Fr = np.setdiff1d(np.arange(n), S)
    q = np.zeros(n)
    q[S] = uS
    q[Fr] = linalg.solve(Kq[np.ix_(Fr, Fr)], f[Fr] - Kq[np.ix_(Fr, S)] @ uS, assume_a="sym")
    R = Kq[S] @ q - f[S]
    return q, R


class ReducedTrain(TrainModel):
    """Train reduced by CMS (Craig-Chang), ``n_modes`` kept elastic modes per component
    (paper: 5, giving 2 x (3 + 5 + 5) = 26 DOF)."""

    def __init__(self, params: TrainParams | None = None, *, n_modes: int = 5, **kw):
        if int(n_modes) != n_modes or n_modes < 0:
            raise ParameterError("n_modes", n_modes, "integer >= 0")
        self.n_modes = int(n_modes)
        super().__init__(params, **kw)


class CompleteTrain(TrainModel):
    """Train with every FE DOF of components A and C (the paper's "complete model")."""

    n_modes = None


# ---------------------------------------------------------------------- Table 1 / CLI
def train_modes(params: TrainParams | None = None, *, Omega1: float = 0.207, n_modes: int = 5,
                n_report: int = 18, out=None, damped: bool = False) -> dict:
    r"""Natural frequencies of the linearised complete and reduced trains, normalised by
    ``omega0`` of the gear pair as the paper's Table 1 (there at ``Omega1 = 0.207``).

    Parameters
    ----------
    params : TrainParams, optional
    Omega1 : float
        Normalised pinion speed ``omega1 / omega0``.
    n_modes : int
        Kept elastic modes per component of the reduced model.
    n_report : int
        Number of lowest frequencies reported (paper: 18).
    out : str or Path, optional
        Directory; ``modes.csv`` (columns ``mode, complete, reduced``) is written there.
    damped : bool
        See :meth:`TrainModel.natural_frequencies`.

    Returns
    -------
    dict
        ``mode`` (1-based), ``complete``, ``reduced`` (normalised), ``rel_diff``,
        ``n_dof_complete``, ``n_dof_reduced``, ``path`` (or None).
    """
    params = params if params is not None else TrainParams()
    w0 = params.gear.omega0
    omega1 = Omega1 * w0
    full = CompleteTrain(params)
    red = ReducedTrain(params, n_modes=n_modes)
    fc = full.natural_frequencies(omega1, damped=damped) / w0
    fr = red.natural_frequencies(omega1, damped=damped) / w0
    k = min(n_report, len(fc), len(fr))
    res = {"mode": np.arange(1, k + 1), "complete": fc[:k], "reduced": fr[:k],
           # the free rotation (0) carries eigen-solver noise ~1e-7: no relative difference
           "rel_diff": np.where(fc[:k] > 1e-6, fr[:k] / np.where(fc[:k] > 1e-6, fc[:k], 1) - 1, 0.0),
           "n_dof_complete": full.n_q, "n_dof_reduced": red.n_q, "Omega1": Omega1, "path": None}
    if out is not None:
        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        path = d / "modes.csv"
        from gearfmu.atomicio import atomic_open
        with atomic_open(path, "w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(["mode", "complete", "reduced"])
            for i in range(k):
                wr.writerow([i + 1, f"{fc[i]:.6f}", f"{fr[i]:.6f}"])
        res["path"] = path
    return res
