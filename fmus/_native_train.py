"""The FlexibleTrain FMU's logic: numba kernels over the value arrays of the FMI layer
(:mod:`gearfmu.fmi.native.spec`), which both backends run (native and
:mod:`gearfmu.fmi.shell`), calling the package's numba kernels (the Radau IIA loop, the
train's right-hand side, Jacobian and outputs ``aux_train``), as
:mod:`gearfmu.fmus._native_gearpair` does for the gear pairs.

* ``init``: the tunable header entries of :meth:`TrainModel._pack`, the static state (the CMS
  reduction and its static parts are computed at build time from the start values), the
  outputs;
* ``step``: zero-order hold of M1, M2, Radau IIA (:mod:`gearfmu.integrate.radau5`, the
  method of the direct model, ``resolve_method``: the train is stiff, and an explicit method
  is held to ~T_M/240 steps by stability whatever the tolerance) to the FMU tolerance over
  [t, t + h] with the step size carried over, the mesh-force extremes from ``mesh_samples``
  points per mesh period (the collocation polynomials of the integrator's steps) and the
  Poincare-section
  crossings on the pinion's mesh angle ``n1 phi1 = 0 (mod 2 pi)`` (event location on the
  dense output), with GearPair6's rules (:mod:`gearfmu.fmus._native_gearpair`); journal
  contact -> discard.

Work array (saved with the FMU state): as the gear pairs' (``tau, h, -, omega0, Cr, k0 Cr``,
then y, p, rtol, atol).
"""
from __future__ import annotations

import math

import numpy as np

from gearfmu.physics.bearing import kernels as BK
from gearfmu.physics.bearing.journal import COEF_STEP, EPS_MAX, EQUILIBRIUM_RTOL
from gearfmu.integrate import core as IC, radau5
from gearfmu.physics.gearpair import kernels as K
from gearfmu.physics.rhs import TRAIN as TK_MODEL
from gearfmu.fmus._gearpair import N_HARMONICS, SECTION_STATES
from gearfmu.fmus._native_gearpair import (M_KSUM, M_OVERLOAD, M_SECTIONS,
                                           M_STEP_CONTACT_OUT, M_STOPPED_OTHER, M_TORQUE,
                                           M_UNBALANCED, MESSAGES, W_CR, W_FORCE, W_H, W_OMEGA0, W_RESET, W_TAU,
                                           W_Y, STOP_MESSAGES, compiled_helpers)
from gearfmu.fmus._native_helpers import harmonic_vrs
from gearfmu.fmi.native.spec import DISCARD, ERROR, OK, NativeSpec, Layout

__all__ = ["train_adapter", "TRAIN_TUNABLE"]

#: FlexibleTrain parameters that stay tunable (set before initialisation) in the native
#: build: they enter only the kernels' parameter header and the static equilibrium, which
#: the native init computes. Every other parameter (gear geometry and masses, clearance,
#: stiffness, gravity, shafts, rotor and load, zeta_s, gyroscopic, n_modes) shapes the CMS
#: reduction (scipy/LAPACK at parameter time) and is fixed at its start value.
TRAIN_TUNABLE = ("viscosity", "bearing_model", "zeta_g", "backlash", "mesh_damping", "e0",
                 "rtol", "atol", "max_steps", "omega1_start") + tuple(
    f"{h}{k + 1}" for h in ("k_cos", "k_sin", "e_cos", "e_sin") for k in range(N_HARMONICS))
TRAIN_FROZEN_REASON = ("the CMS reduction of the shafts is computed at build time; tunable "
                       "in the native build: " + ", ".join(TRAIN_TUNABLE[:10]) + ", k_cos*, "
                       "k_sin*, e_cos*, e_sin*")
TRAIN_MESSAGES = MESSAGES + (
    "bearing {0:d}: journal contact, eccentricity ratio eps = 1 >= {1:g} (t={2:.6g}); the "
    "film-force model is used only for eps < {1:g}",)
M_TRAIN_CONTACT = len(MESSAGES)


def _train_model(cls):
    """The ReducedTrain of the FMU's start values."""
    import dataclasses

    from gearfmu.physics.train.shaft import TrainGeometry
    from gearfmu.models.train import ReducedTrain, TrainParams
    from gearfmu.fmus._gearpair import params_from_values
    from gearfmu.fmus._train import GEOMETRY

    values = {v.name: v.start for v in cls.table if v.causality == "parameter"}
    gear = params_from_values(values)
    geom = dataclasses.replace(TrainGeometry(), **{k: values[k] for k in GEOMETRY})
    P = TrainParams(gear=gear, geometry=geom, zeta_s=values["zeta_s"],
                    gyroscopic=bool(values["gyroscopic"]))
    return ReducedTrain(P, n_modes=int(values["n_modes"]), rtol=values["rtol"],
                        atol=values["atol"])


def _static_parts(m):
    """The linear part of TrainModel.static_state, per component: the deflection with the
    journal held at the sleeve centre, its change per unit journal displacement x and y, and
    the journal load (the reaction, fixed: statically determinate supports)."""
    from gearfmu.models.train import static_solve

    omega1 = 1.0                                     # the torques do not depend on the speed
    _, F, loads = m.static_loads(omega1)
    parts = []
    for comp, f, S in loads:
        q0, R = static_solve(comp.K, f, S, np.zeros(3))
        qx = static_solve(comp.K, f, S, np.array([1.0, 0.0, 0.0]))[0] - q0
        qy = static_solve(comp.K, f, S, np.array([0.0, 1.0, 0.0]))[0] - q0
        parts.append((q0, qx, qy, -R[0], -R[1]))
    return F, parts


def coordinates(cls, m):
    """Where the coordinate vectors q, q_dot are in the value arrays (value references of
    ``q[1]``, ``q_dot[1]``) and the factors of ``q_k = w_k (Q_kk z_k + Q_kJ z_J)``, ``k !=
    J``, ``q_J = w_J Q_JJ z_J`` (z the kernel coordinates, J the pinion torsion): the
    diagonal of Q (0 at J), its column J, the length weights w (0.1 m on the gear torsions).
    The model's coordinates must be the table's (the arrays' length is fixed with the table;
    a parameter set that changes it has no kernels: ParameterError)."""
    from gearfmu.errors import ParameterError
    from gearfmu.fmus._train import N_RIGID, coordinate_names
    from gearfmu.models.train import BOUNDARY

    names = tuple(m.A.coord_names + m.C.coord_names)
    first, size = cls.table.arrays["q"]
    built = size // 2 - N_RIGID - len(BOUNDARY)          # the n_modes of the table
    if names != coordinate_names(built):
        raise ParameterError("n_modes", m.n_modes,
                             f"{built}: the outputs q and q_dot of this FMU have {size} "
                             f"elements each (fixed when it was built); the reduction has "
                             f"{m.n_q} coordinates {names[:3]} ...")
    diag = np.diag(m.Q).copy()
    diag[m.j] = 0.0
    weight = np.concatenate([m.A.coord_weight, m.C.coord_weight])
    return (first, cls.table.arrays["q_dot"][0], diag, np.ascontiguousarray(m.Q[:, m.j]),
            np.ascontiguousarray(weight, dtype=float))


def train_adapter(cls) -> NativeSpec:
    from gearfmu.physics.train import kernels as TK

    L = Layout(cls)
    NV = L.nv
    m = _train_model(cls)
    Pg = m.params.gear
    nq = m.n_q
    n = 2 * nq
    J = m.j
    P_BASE = m.p.copy()
    PS = P_BASE.shape[0]
    W_P = W_Y + n
    W_RTOL = W_P + PS
    W_ATOL = W_RTOL + n
    NW = W_ATOL + n
    F_STATIC, parts = _static_parts(m)
    (qA0, qAx, qAy, LAx, LAy), (qC0, qCx, qCy, LCx, LCy) = parts
    Q_INV = np.ascontiguousarray(m.Qinv)
    R_RIGID = m.r.copy()
    RC_ROT = m.C.r_rot.copy()
    NA = m.A.n
    GY_A, GY_C = m.A.b("gy"), m.C.b("gy")
    CR, K0, W0 = Pg.clearance, Pg.k0, m.norm.omega0
    FORCE = m.norm.force
    R1v, R2v = Pg.R1, Pg.R2
    DIAM, LEN = Pg.diameter, Pg.length
    (VISC, BMODEL, ZETA, BACK, DAMP, E0, RTOL, ATOL, MAXST, OM1_START) = (
        L[p] for p in TRAIN_TUNABLE[:10])
    EPSC = L["eps_contact"]
    KC, KS, EC, ES = harmonic_vrs(L, N_HARMONICS)
    HARMONICS_AT = (TK.TP_NH, TK.TP_E0, TK.TP_KC, TK.TP_KS, TK.TP_EC, TK.TP_ES)
    CONTACT_AT = (TK.TP_CG, TK.TP_B, TK.TP_DAMP)
    IN_M1, IN_M2 = L["M1"], L["M2"]
    from gearfmu.fmus._train import FROM_OUTPUTS, SECTION_AUX
    PORT_VR = tuple(L[p] for p in FROM_OUTPUTS)
    # aux_train index and SI scale of each port (omega1: phi1' omega0, from the state)
    AUX = {"u1": (0, CR), "v1": (1, CR), "u2": (2, CR), "v2": (3, CR), "w": (4, CR),
           "F_mesh": (7, FORCE), "Fb1x": (8, FORCE), "Fb1y": (9, FORCE), "Fb2x": (10, FORCE),
           "Fb2y": (11, FORCE), "omega_motor": (12, W0), "omega_load": (13, W0),
           "phi1": (18, 1.0)}
    PORT_AUX = tuple(AUX[p][0] for p in FROM_OUTPUTS)
    PORT_SCALE = tuple(AUX[p][1] for p in FROM_OUTPUTS)
    OM1_VR, F_VR = L["omega1"], L["F_mesh"]
    JD = nq + J                      # phi1' in y
    # the coordinates q, q_dot (fmus/_train.py coordinate_outputs): x = Q z, x' = Q z' omega0
    # with Q = diag(ell) + r e_J^T (TrainModel._assemble; ell_J = 0), q = w x
    Q_VR, QD_VR, Q_DIAG, Q_COL, Q_W = coordinates(cls, m)
    # step statistics and section outputs (GearPair6's, fmus/_gearpair.py)
    FMAX, FMIN, CLOSS, MSAMP = (L["F_mesh_max"], L["F_mesh_min"], L["contact_loss"],
                                L["mesh_samples"])
    NSEC, TSEC, TSECP = L["n_section"], L["t_section"], L["t_section_prev"]
    SEC_VR = tuple(L[o] for o, _ in SECTION_STATES)
    SEC_PREV_VR = tuple(L[o + "_prev"] for o, _ in SECTION_STATES)
    # aux_train column of each section state and its scale; -1: omega1 from the state
    SEC_AUX = tuple(SECTION_AUX.get(st, -1) for _, st in SECTION_STATES)
    N1 = int(Pg.n1)
    TWO_PI = 2 * math.pi
    frozen = tuple(v.name for v in cls.table if v.causality == "parameter"
                   and v.name not in TRAIN_TUNABLE)
    # the start values' initial kernel state, as the Python model computes it (numpy's
    # matrix products): used when the parameters that set it have their start values, so
    # that the default FMU starts (and runs) bit for bit like the pythonfmu one
    start = {v.name: v.start for v in cls.table}
    Y0 = m.to_kernel(m.static_state(start["omega1_start"]))
    STATE_VR = tuple(L[nm] for nm in ("viscosity", "backlash", "e0", "omega1_start")
                     + tuple(f"e_{h}{k + 1}" for h in ("cos", "sin") for k in range(N_HARMONICS)))
    STATE_START = tuple(float(start[cls.table[vr].name]) for vr in STATE_VR)
    BMODEL_START = int(start["bearing_model"])
    STOP_IDS = tuple(STOP_MESSAGES.items())
    Pg_m = Pg.m
    R3 = (DIAM / 2) * (DIAM / 2) * (DIAM / 2)   # TrainModel._pack: 2 mu w0 L R^3 / (k0 Cr^3),
    CR3 = CR * CR * CR                           # same order; products, no pow (portable)

    def kernels():
        from numba import carray, njit

        (check_derived, check_work, message, harmonics_last, ksum, ksum_ok, step_stats,
         work_of_step, sample_times, pack_harmonics, pack_contact) = compiled_helpers()

        @njit
        def header(r, iv, p):
            """The tunable entries of TrainModel._pack's header."""
            p[TK.TP_SIGMA] = 2 * r[VISC] * W0 * LEN * R3 / (K0 * CR3)
            p[TK.TP_BMODEL] = iv[BMODEL] - 1
            pack_contact(r, iv, p, Pg_m, K0, W0, CR, ZETA, BACK, DAMP, CONTACT_AT)
            pack_harmonics(r, p, CR, E0, KC, KS, EC, ES, HARMONICS_AT)

        @njit
        def set_torques(p, M1, M2):
            for k in range(K.NTL):
                p[TK.TP_T1 + k] = 0.0
                p[TK.TP_T2 + k] = 0.0
            p[TK.TP_T1] = M1 / (FORCE * R1v)
            p[TK.TP_T2] = M2 / (FORCE * R2v)

        @njit
        def outputs(r, w, p, info):
            out = np.empty((1, TK.NAUX))
            Y = np.empty((1, n))
            for k in range(n):
                Y[0, k] = w[W_Y + k]
            tau = np.empty(1)
            tau[0] = w[W_TAU]
            st = TK.aux_series(tau, Y, p, out)
            if st != 0:
                message(info, M_STEP_CONTACT_OUT, st, w[W_TAU])
                return DISCARD
            for k in range(len(PORT_VR)):
                r[PORT_VR[k]] = out[0, PORT_AUX[k]] * PORT_SCALE[k]
            r[OM1_VR] = w[W_Y + JD] * W0
            zj = w[W_Y + J]
            zdj = w[W_Y + JD]
            for k in range(nq):
                r[Q_VR + k] = Q_W[k] * (Q_DIAG[k] * w[W_Y + k] + Q_COL[k] * zj)
                r[QD_VR + k] = Q_W[k] * ((Q_DIAG[k] * w[W_Y + nq + k] + Q_COL[k] * zdj) * W0)
            return OK

        @njit
        def section_values(tau, Y, p, row, vals):
            """The section states (SI, SECTION_STATES order) at row `row` of (tau, Y) into
            vals: the gear centres from aux_train, omega1 = phi1' omega0."""
            out = np.empty((1, TK.NAUX))
            Yk = np.empty((1, n))
            for k in range(n):
                Yk[0, k] = Y[row, k]
            tk = np.empty(1)
            tk[0] = tau[row]
            TK.aux_series(tk, Yk, p, out)
            for k in range(len(SEC_AUX)):
                if SEC_AUX[k] >= 0:
                    vals[k] = out[0, SEC_AUX[k]] * CR
                else:
                    vals[k] = Y[row, JD] * W0

        @njit
        def equilibrium(r, iv, lx, ly, spin, info):
            R = 0.5 * DIAM
            fs = 2.0 * r[VISC] * LEN * (R * R * R) / (CR * CR)
            if lx == 0.0 and ly == 0.0:
                return OK, 0.0, 0.0
            st, X, Y, res = BK.static_equilibrium_nd(iv[BMODEL] - 1, DIAM / LEN, spin, lx / fs,
                                                     ly / fs, EPS_MAX, EQUILIBRIUM_RTOL,
                                                     COEF_STEP)
            if st == BK.EQ_OVERLOAD:
                message(info, M_OVERLOAD, lx, ly, X * fs, spin)
                return ERROR, 0.0, 0.0
            if st != BK.EQ_OK:
                message(info, M_UNBALANCED, lx, ly, spin, res)
                return ERROR, 0.0, 0.0
            return OK, X * CR, Y * CR

        @njit
        def derived(r, iv, w, info):
            """The rule of init and the work values it derives from the parameters and
            inputs: p, omega0, Cr, k0 Cr, rtol, atol (init and restore); OK or ERROR."""
            s = ksum(r, KC, KS)
            if not ksum_ok(s):
                message(info, M_KSUM, s)
                return ERROR
            p = w[W_P:W_P + PS]
            for k in range(PS):
                p[k] = P_BASE[k]
            header(r, iv, p)
            set_torques(p, r[IN_M1], r[IN_M2])
            w[W_OMEGA0] = W0
            w[W_CR] = CR
            w[W_FORCE] = FORCE
            for k in range(n):
                w[W_RTOL + k] = r[RTOL]
                w[W_ATOL + k] = r[ATOL]
            w[W_RTOL + J] = 0.0
            return OK

        def restore(rp, ip, wp, info):
            r = carray(rp, (NV,))
            iv = carray(ip, (NV,))
            w = carray(wp, (NW,))
            saved = w.copy()
            if derived(r, iv, w, info) != OK:
                return ERROR
            if check_derived(saved, w, info, W_P, PS, TK.TP_NH, TK.TP_MODE, TK.TP_T1, TK.TP_T2,
                             K.NTL, W_RTOL, n, TK.TP_B) != OK:
                return ERROR
            if check_work(w, info, W0, n, (W_RESET, W_FORCE + 1, W_FORCE + 2)) != OK:
                return ERROR
            # the journals' eccentricity (< 1, else aux_series reports contact) and the
            # outputs of the state, as after a step
            return OK if outputs(r, w, w[W_P:W_P + PS], info) == OK else ERROR

        def init(rp, ip, wp, t0, info):
            r = carray(rp, (NV,))
            iv = carray(ip, (NV,))
            w = carray(wp, (NW,))
            if derived(r, iv, w, info) != OK:
                return ERROR
            p = w[W_P:W_P + PS]
            om1 = r[OM1_START]
            same = iv[BMODEL] == BMODEL_START
            for k in range(len(STATE_VR)):
                same = same and r[STATE_VR[k]] == STATE_START[k]
            st, xa, ya = equilibrium(r, iv, LAx, LAy, om1, info)
            if st != OK:
                return st
            st, xc, yc = equilibrium(r, iv, LCx, LCy, -(om1 * R1v / R2v), info)
            if st != OK:
                return st
            q = np.empty(nq)
            for k in range(NA):
                q[k] = qA0[k] + xa * qAx[k] + ya * qAy[k]
            for k in range(nq - NA):
                q[NA + k] = qC0[k] + xc * qCx[k] + yc * qCy[k]
            sc = 0.0
            for k in range(harmonics_last(r, EC)):
                sc = sc + r[EC[k]]          # cos(0)
            e = r[E0] + sc
            F = F_STATIC
            ws = (r[BACK] + F / K0) if F >= 0 else (-r[BACK] + F / K0)
            th2 = (q[GY_A] - q[NA + GY_C] - e - ws) / R2v
            for k in range(nq - NA):
                q[NA + k] = q[NA + k] + RC_ROT[k] * th2
            for i in range(nq):
                a = 0.0
                b = 0.0
                for j in range(nq):
                    a += Q_INV[i, j] * q[j]
                    b += Q_INV[i, j] * (R_RIGID[j] * om1)
                w[W_Y + i] = a
                w[W_Y + nq + i] = b / W0
            if same:
                for k in range(n):
                    w[W_Y + k] = Y0[k]
            w[W_TAU] = t0 * W0
            w[W_H] = 0.0
            st = outputs(r, w, p, info)
            if st != OK:
                return ERROR
            Fm = r[F_VR]
            r[FMAX] = Fm
            r[FMIN] = Fm
            r[CLOSS] = 1.0 if Fm <= 0.0 else 0.0
            iv[NSEC] = 0
            r[TSEC] = t0
            r[TSECP] = t0
            vals = np.empty(len(SEC_VR))
            tau0 = np.empty(1)
            tau0[0] = w[W_TAU]
            Y = np.empty((1, n))
            for k in range(n):
                Y[0, k] = w[W_Y + k]
            section_values(tau0, Y, p, 0, vals)
            for k in range(len(SEC_VR)):
                r[SEC_VR[k]] = vals[k]
                r[SEC_PREV_VR[k]] = vals[k]
            return OK

        def step(rp, ip, wp, t, h, info):
            r = carray(rp, (NV,))
            iv = carray(ip, (NV,))
            w = carray(wp, (NW,))
            p = w[W_P:W_P + PS]
            M1 = r[IN_M1]
            M2 = r[IN_M2]
            if not (math.isfinite(M1) and math.isfinite(M2)):
                message(info, M_TORQUE, M1, M2)
                return DISCARD
            set_torques(p, M1, M2)
            tau = w[W_TAU]
            tau1 = (t + h) * W0
            n_s, cap, st = work_of_step(iv[MSAMP], h, r[OM1_VR], N1, True, True, info)
            if st != OK:
                return st
            tau_s = sample_times(tau, tau1, n_s)
            y = w[W_Y:W_Y + n].copy()
            y_out = np.empty((n_s, n))
            t_ev = np.empty(cap)
            y_ev = np.empty((cap, n))
            ev_a = np.zeros(n)
            ev_a[J] = 1.0                     # TrainModel.mesh_section_event
            res = radau5.integrate(TK_MODEL, p, tau, y, tau1, w[W_H], w[W_ATOL:W_ATOL + n],
                                   w[W_RTOL:W_RTOL + n], np.inf, iv[MAXST], tau_s, y_out, ev_a,
                                   0.0 / N1, TWO_PI / N1, 1, t_ev, y_ev)
            status = res[0]
            if status != IC.OK:
                if status == IC.CONTACT1 or status == IC.CONTACT2:
                    message(info, M_TRAIN_CONTACT, status, r[EPSC], res[1] / W0)
                    return DISCARD
                for k in range(len(STOP_IDS)):
                    if STOP_IDS[k][0] == status:
                        message(info, STOP_IDS[k][1], res[1] / W0, iv[MAXST])
                        return DISCARD
                message(info, M_STOPPED_OTHER, res[1] / W0, status)
                return DISCARD
            n_ev = res[7]
            if n_ev > cap:
                message(info, M_SECTIONS, n_ev, h, cap)
                return DISCARD
            F_start = r[F_VR]
            for k in range(n):
                w[W_Y + k] = y[k]
            w[W_TAU] = res[1]
            w[W_H] = res[2]
            st = outputs(r, w, p, info)
            if st != OK:
                return st
            # the mesh-force extremes over the step: its start, the samples (or its end)
            nout = res[6]
            out = np.empty((nout, TK.NAUX))
            if nout > 1:
                TK.aux_series(tau_s[:nout], y_out[:nout], p, out)
            step_stats(r, F_start, out[:, 7] * FORCE, FMAX, FMIN, CLOSS, F_VR)
            # the last two section crossings (the last one before the step if it has one)
            if n_ev > 0:
                iv[NSEC] += n_ev
                vals = np.empty(len(SEC_VR))
                if n_ev >= 2:
                    r[TSECP] = t_ev[n_ev - 2] / W0
                    section_values(t_ev, y_ev, p, n_ev - 2, vals)
                    for k in range(len(SEC_VR)):
                        r[SEC_PREV_VR[k]] = vals[k]
                else:
                    r[TSECP] = r[TSEC]
                    for k in range(len(SEC_VR)):
                        r[SEC_PREV_VR[k]] = r[SEC_VR[k]]
                r[TSEC] = t_ev[n_ev - 1] / W0
                section_values(t_ev, y_ev, p, n_ev - 1, vals)
                for k in range(len(SEC_VR)):
                    r[SEC_VR[k]] = vals[k]
            return OK

        return {"init": init, "step": step, "restore": restore}

    return NativeSpec(n_work=NW, kernels=kernels, messages=TRAIN_MESSAGES, frozen=frozen,
                      frozen_reason=TRAIN_FROZEN_REASON)
