"""The gear-pair FMUs' logic (GearPair6, GearPair5): numba kernels over the value arrays
of the FMI layer (:mod:`gearfmu.fmi.native.spec`), which both backends run: compiled ahead
of time under the generated C layer (native), compiled in process under
:mod:`gearfmu.fmi.shell` (pythonfmu). They call the package's numba kernels (the DOP853
loop, the right-hand sides, the outputs, the mesh force), in the operations of the Python
model classes (:mod:`gearfmu.models.gearpair`):

* ``init``: the cross-parameter rules of :class:`gearfmu.physics.params.GearPairParams` (the table's
  ranges are checked in C before), the normalisation of eq. (13) (:func:`pack_params`, the
  twin of :func:`gearfmu.models.gearpair.pack`), the static equilibrium under the torque
  inputs (:func:`gearfmu.physics.bearing.kernels.static_equilibrium_nd`, the solver the Python model
  uses too), the outputs;
* ``step``: zero-order hold of M1, M2, DOP853 to the FMU tolerance over [t, t + h] with the
  step size carried over, the Poincare-section crossings on the mesh angle (GearPair6) and
  the mesh-force extremes from ``mesh_samples`` points per mesh period; journal contact ->
  discard (the C layer restores the state); GearPair5's state injection (``x0_*`` at a
  rising edge of ``reset_state``); FMI 3.0's early return where the teeth separate or a
  journal reaches eps_contact, the section crossings for intermediate update (docs/fmi3.md).

* input derivatives (FMI 2.0 section 4.2.1): M1' and M2' set by fmi2SetRealInputDerivatives
  (the C layer's slots w[6], w[7]) make the torques time-linear over the step inside the
  integrator, the torque laws' term ``s_t (tau - tau_0)`` (:func:`gearfmu.physics.gearpair.
  kernels.torque`); 0 leaves the zero-order hold, bit for bit;
* ``deriv``: the output derivatives from the state and the right-hand side at the current
  point: the journal rates u', v' (state components), and (GearPair6) phi_i' = omega_i and
  omega_i' from eq. (12) with the torques of the inputs now.

Work array (saved with the FMU state): ``tau, h, reset_seen, omega0, Cr, k0 Cr, M1', M2'``,
then the kernel state y (n), the kernel parameters p (``P_SIZE``), rtol (n), atol (n).
"""
from __future__ import annotations

import math

import numpy as np

from gearfmu.physics import fmath
from gearfmu.physics.bearing import kernels as BK
from gearfmu.physics.bearing.journal import COEF_STEP, EPS_MAX, EQUILIBRIUM_RTOL
from gearfmu.integrate import dop853
from gearfmu.physics.params import (CLEARANCE, STIFFNESS_SUM, UNBALANCE, clearance_fits,
                                    stiffness_sum_fits, unbalance_fits)
from gearfmu.physics.gearpair import kernels as K
from gearfmu.models.gearpair import PORTS, STATE5, STATE6, mesh_force_series, port_outputs
from gearfmu.physics.rhs import GEARPAIR5, GEARPAIR6
from gearfmu.fmus._gearpair import N_HARMONICS, SECTION_STATES
from gearfmu.fmi.native.spec import (DISCARD, EARLY, ERROR, OK, STEP_EARLY_RETURN,
                                     STEP_SECTIONS, Layout, NativeSpec)
from gearfmu.fmus._native_helpers import (harmonic_length, harmonic_vrs, pack_mesh_contact,
                                          pack_mesh_harmonics, sample_times, set_message,
                                          step_statistics, stiffness_sum)

__all__ = ["gearpair6_adapter", "gearpair5_adapter", "MESSAGES", "MAX_SAMPLES_PER_STEP",
           "MAX_SECTIONS_PER_STEP", "check_derived_values", "check_work_values",
           "compiled_helpers", "work_of_step"]

W_TAU, W_H, W_RESET, W_OMEGA0, W_CR, W_FORCE, W_DM1, W_DM2 = range(8)
W_Y = 8

# message numbers (info[0]) and templates (see gearfmu.fmi.native.spec.NativeSpec)
(M_INTERNAL, M_CLEARANCE, M_KSUM, M_UNBALANCE1, M_UNBALANCE2, M_OVERLOAD, M_UNBALANCED,
 M_NOSPIN, M_INIT_CONTACT, M_STEP_CONTACT_OUT, M_CONTACT, M_SECTIONS, M_TORQUE,
 M_STOPPED) = range(14)
STOP_MESSAGES = {st: M_STOPPED + k for k, st in enumerate(
    (dop853.STEP_TOO_SMALL, dop853.MAX_STEPS, dop853.NONFINITE, dop853.EVENT_STOP))}
M_STOPPED_OTHER = M_STOPPED + len(STOP_MESSAGES)
(M_R_Y, M_R_TAU, M_R_H, M_R_FLAG, M_R_UNUSED, M_R_ECC, M_BOUND_SAMPLES, M_BOUND_SECTIONS,
 M_R_OMEGA0, M_R_CR, M_R_FORCE, M_R_NH, M_R_P, M_R_TOL, M_R_MODE, M_EARLY_LOSS,
 M_EARLY_CONTACT) = range(M_STOPPED_OTHER + 1, M_STOPPED_OTHER + 18)

#: bounds of one fmi2DoStep's work besides max_steps (docs/fmu-state.md): mesh-force samples
#: (round(mesh_samples h / T_M)) and room for Poincare-section crossings (ceil(1.5 h / T_M)
#: + 2); a step that needs more is discarded with a message naming the bound. 2^17 samples
#: of a 60-value state are 63 MB.
MAX_SAMPLES_PER_STEP = 1 << 17
MAX_SECTIONS_PER_STEP = 1 << 17
#: |tau - time omega0| allowed in a restored state, relative to max(1, |time omega0|):
#: tau is (t + h) omega0 after every step, the product the C layer's time is made of
TAU_RTOL = 1e-9
MESSAGES = (
    "internal error",
    # the cross-parameter rules of GearPairParams, from its rule table
    CLEARANCE.template,
    STIFFNESS_SUM.template,
    UNBALANCE[0].template,
    UNBALANCE[1].template,
    "parameter 'load' = ({0}, {1}) N is invalid; valid range: |load| < {2:.6g} N at spin = "
    "{3:.6g} rad/s (eccentricity ratio < " + str(EPS_MAX) + ")",
    "initialisation failed: JournalBearing.static_equilibrium(load=({0}, {1}), spin={2}) did "
    "not balance the load (relative residual {3:.3g})",
    "parameter 'spin' = {0} rad/s is invalid; valid range: != 0 for a nonzero load (a bearing "
    "that does not spin carries no steady load)",
    "initialisation failed: bearing {0:d}: journal contact, eccentricity ratio eps = 1 >= 1 "
    "(tau={1:.6g}); the film-force model is used only for eps < 1",
    "bearing {0:d}: journal contact, eccentricity ratio eps = 1 >= 1 (tau={1:.6g}); the "
    "film-force model is used only for eps < 1",
    "bearing {0:d}: journal contact, eccentricity ratio eps = {1:.6g} >= {2:g} (t={3:.6g}, "
    "x={4:.6g}, y={5:.6g}); the film-force model is used only for eps < {2:g}",
    "{0:d} section crossings in one step of {1} s (room for {2:d}): use a shorter "
    "communication step",
    "non-finite torque input M1 = {0}, M2 = {1}",
) + tuple(f"integration stopped at t = {{0:.9g}} s: {dop853.STATUS_TEXT[st]}"
        + (" (the bound max_steps = {1:d} of one fmi2DoStep)" if st == dop853.MAX_STEPS else "")
        for st in STOP_MESSAGES) + (
    "integration stopped at t = {0:.9g} s: status {1:d}",
    # restore kernel (a state being restored; the C layer names the call)
    "state value y[{0:d}] (kernel units) = {1} is invalid; valid range: finite",
    "work value tau (the time in kernel units) = {0} is invalid; valid range: time omega0 = "
    "{1} (to 1e-9 relative)",
    "work value h (the integrator's step size, kernel units) = {0} is invalid; valid range: "
    "finite, >= 0 (0: chosen at the next step), <= (stop_time - start_time) omega0 = {1}",
    "work value reset_seen = {0} is invalid; valid range: 0 or 1",
    "work value w[{0:d}] = {1} is invalid; valid range: 0 (unused)",
    "state of bearing {0:d}: eccentricity ratio hypot(u, v) / Cr = {1} is invalid; valid "
    "range: < 1 (journal contact)",
    "mesh sampling: {0:.6g} samples in one step of {1} s exceed the bound of {2:d} per step "
    "(round(mesh_samples h / T_M)): use a shorter communication step or fewer mesh_samples",
    "section crossings: room for {0:.6g} in one step of {1} s exceeds the bound of {2:d} per "
    "step (ceil(1.5 h / T_M) + 2): use a shorter communication step",
    "work value omega0 (the time scale sqrt(k0/m)) = {0} rad/s is invalid; valid range: {1} "
    "rad/s, its value derived from the parameters",
    "work value Cr (the length scale) = {0} m is invalid; valid range: {1} m, its value "
    "derived from the parameters",
    "work value k0 Cr (the force scale) = {0} N is invalid; valid range: {1} N, its value "
    "derived from the parameters",
    "work value p[{0:d}] (the number of mesh harmonics used, an array bound) = {1} is "
    "invalid; valid range: {2}, its value derived from the parameters",
    "work value p[{0:d}] (a packed dimensionless parameter) = {1} is invalid; valid range: "
    "{2}, its value derived from the parameters",
    "work value w[{0:d}] (a tolerance of state {1:d}) = {2} is invalid; valid range: {3}, its "
    "value derived from rtol and atol",
    "work value p[{0:d}] (the frozen backlash branch) = {1} is invalid; valid range: -1 (from "
    "the state), 0, 1 or 2 (-1 without backlash)",
    # early return (FMI 3.0, earlyReturnAllowed): the event, its time first
    "early return at t = {0} s: the teeth separate (contact loss across the backlash, "
    "mesh deflection |w| = b)",
    "early return at t = {0} s: bearing {1:d}: journal contact ahead (eccentricity ratio "
    "eps = {2:.9g}, eps_contact = {3:g}); the step beyond it is discarded",
)


def compiled_helpers():
    """The helpers the gear-pair and the train kernels share, compiled by numba (in the
    compile step): check_derived_values, check_work_values, set_message, harmonic_length,
    stiffness_sum, the STIFFNESS_SUM predicate, step_statistics, work_of_step, sample_times
    pack_mesh_harmonics and pack_mesh_contact."""
    from numba import njit
    return tuple(njit(f) for f in (check_derived_values, check_work_values, set_message,
                                   harmonic_length, stiffness_sum, stiffness_sum_fits,
                                   step_statistics, work_of_step, sample_times,
                                   pack_mesh_harmonics, pack_mesh_contact))


def work_of_step(msamp, h, omega1, n1, stats, section, info):
    """The work of one step of h [s] at the speed omega1 [rad/s] (T_M = 2 pi/(n1 |omega1|),
    h when omega1 = 0): `stats`: mesh-force samples round(msamp h / T_M) (0 when fewer than
    2); `section`: room for ceil(1.5 h / T_M) + 2 section crossings. (samples, room, OK), or
    (0, 0, DISCARD) with the message naming the bound in info when one exceeds its bound
    (MAX_SAMPLES_PER_STEP, MAX_SECTIONS_PER_STEP)."""
    if not (stats or section):
        return 0, 0, OK
    om = abs(omega1)
    T_M = 2 * math.pi / (n1 * om) if om > 0 else h
    n_s = 0
    cap = 0
    if stats:
        kf = np.rint(msamp * h / T_M)
        if not kf <= MAX_SAMPLES_PER_STEP:
            info[0], info[1], info[2], info[3] = M_BOUND_SAMPLES, kf, h, MAX_SAMPLES_PER_STEP
            return 0, 0, DISCARD
        kk = int(kf)
        if kk > 1:
            n_s = kk
    if section:
        cf = math.ceil(1.5 * h / T_M) + 2
        if not cf <= MAX_SECTIONS_PER_STEP:
            info[0], info[1], info[2], info[3] = M_BOUND_SECTIONS, cf, h, MAX_SECTIONS_PER_STEP
            return 0, 0, DISCARD
        cap = int(cf)
    return n_s, cap, OK


def check_derived_values(saved, w, info, w_p, ps, nh, mode, t1, t2, ntl, w_rtol, n, b):
    """The restore kernels' check of a state's derived work values `saved` against those
    `w` recomputed from its parameters (bit for bit: the same operations on the same
    values). Not compared: the torque laws p[t1 : t1 + ntl], p[t2 : t2 + ntl] (set from the
    inputs at every step) and the frozen backlash branch p[mode] (set by the integrator at
    every step; checked to be a branch, and kept). 0 or ERROR with the message in info."""
    names = (M_R_OMEGA0, M_R_CR, M_R_FORCE)
    for k in range(3):
        if saved[W_OMEGA0 + k] != w[W_OMEGA0 + k]:
            info[0] = names[k]
            info[1] = saved[W_OMEGA0 + k]
            info[2] = w[W_OMEGA0 + k]
            return ERROR
    for k in range(ps):
        if k == mode or t1 <= k < t1 + ntl or t2 <= k < t2 + ntl:
            continue
        if saved[w_p + k] != w[w_p + k]:
            info[0] = M_R_NH if k == nh else M_R_P
            info[1] = k
            info[2] = saved[w_p + k]
            info[3] = w[w_p + k]
            return ERROR
    m = saved[w_p + mode]
    if not (m == -1.0 or ((m == 0.0 or m == 1.0 or m == 2.0) and w[w_p + b] > 0.0)):
        info[0] = M_R_MODE
        info[1] = mode
        info[2] = m
        return ERROR
    w[w_p + mode] = m
    for k in range(2 * n):
        if saved[w_rtol + k] != w[w_rtol + k]:
            info[0] = M_R_TOL
            info[1] = w_rtol + k
            info[2] = k % n
            info[3] = saved[w_rtol + k]
            info[4] = w[w_rtol + k]
            return ERROR
    return OK


def check_work_values(w, info, w0, n, unused):
    """The restore kernels' checks of the work values that cannot be recomputed: the
    `unused` slots 0; tau = time omega0 (to TAU_RTOL); the step size h finite, >= 0 and at
    most the experiment's span (stop - start) in kernel units; the kernel state y (n)
    finite. The times are info[1:4] as restore received them. 0 or ERROR with the message
    in info."""
    time = info[1]
    span = info[3] - info[2]
    for k in unused:
        if w[k] != 0.0:
            info[0] = M_R_UNUSED
            info[1] = k
            info[2] = w[k]
            return ERROR
    tau_ref = time * w0
    if not abs(w[W_TAU] - tau_ref) <= TAU_RTOL * max(1.0, abs(tau_ref)):
        info[0] = M_R_TAU
        info[1] = w[W_TAU]
        info[2] = tau_ref
        return ERROR
    h_max = span * w0
    if not (w[W_H] >= 0.0 and w[W_H] <= h_max and math.isfinite(w[W_H])):
        info[0] = M_R_H
        info[1] = w[W_H]
        info[2] = h_max
        return ERROR
    for k in range(n):
        if not math.isfinite(w[W_Y + k]):
            info[0] = M_R_Y
            info[1] = k
            info[2] = w[W_Y + k]
            return ERROR
    return OK

_PARAMS = ("n1", "R1", "R2", "m1", "m2", "I1", "I2", "length", "diameter", "clearance",
           "viscosity", "eps_contact", "bearing_model", "k0", "e0", "zeta_g", "backlash",
           "mesh_damping", "gravity", "g", "unbalance1", "unbalance2", "rtol", "atol",
           "max_steps", "mesh_samples")


def gearpair6_adapter(cls) -> NativeSpec:
    return _gearpair_adapter(cls, six=True)


def gearpair5_adapter(cls) -> NativeSpec:
    return _gearpair_adapter(cls, six=False)


def _gearpair_adapter(cls, six: bool) -> NativeSpec:
    L = Layout(cls)
    NV = L.nv
    n = 12 if six else 10
    PS = K.P_SIZE
    W_P = W_Y + n
    W_RTOL = W_P + PS
    W_ATOL = W_RTOL + n
    NW = W_ATOL + n
    names = STATE6 if six else STATE5
    (N1, R1, R2, M1_, M2_, I1, I2, LEN, DIAM, CR, VISC, EPSC, BMODEL, K0, E0, ZETA, BACK,
     DAMP, GRAV, G, EU1, EU2, RTOL, ATOL, MAXST, MSAMP) = (L[p] for p in _PARAMS)
    KC, KS, EC, ES = harmonic_vrs(L, N_HARMONICS)
    HARMONICS_AT = (K.P_NH, K.P_E0, K.P_KC, K.P_KS, K.P_EC, K.P_ES)
    CONTACT_AT = (K.P_CG, K.P_B, K.P_DAMP)
    IN_M1, IN_M2 = L["M1"], L["M2"]
    PORT_VR = tuple(L[name] for name in cls.ports)
    PORT_IX = tuple(PORTS.index(name) for name in cls.ports)
    F_VR = L["F_mesh"]
    STATS = bool(cls.step_statistics)
    SECTION = bool(cls.section_outputs)
    INJECT = bool(cls.injectable)
    if STATS:
        FMAX, FMIN, CLOSS = L["F_mesh_max"], L["F_mesh_min"], L["contact_loss"]
    else:
        FMAX = FMIN = CLOSS = -1
    if SECTION:
        NSEC, TSEC, TSECP = L["n_section"], L["t_section"], L["t_section_prev"]
        SEC_VR = tuple(L[o] for o, _ in SECTION_STATES)
        SEC_PREV_VR = tuple(L[o + "_prev"] for o, _ in SECTION_STATES)
        SEC_IX = tuple(names.index(s) for _, s in SECTION_STATES)
    else:
        NSEC = TSEC = TSECP = -1
        SEC_VR = SEC_PREV_VR = SEC_IX = (0,)
    if six:
        OM1_START, PHI1_START = L["omega1_start"], L["phi1_start"]
        OM1_OUT, OM2_OUT, PHI1_OUT = L["omega1"], L["omega2"], L["phi1"]
        OMEGA1_PAR = -1
    else:
        OMEGA1_PAR = L["omega1"]
        OM1_START = PHI1_START = OM1_OUT = OM2_OUT = PHI1_OUT = -1
    if INJECT:
        X0_VR = tuple(L[f"x0_{s}"] for s in names)
        RESET_VR = L["reset_state"]
        RATE_VR = tuple(L[s] for s in names if s.endswith("_dot"))
        RATE_IX = tuple(k for k, s in enumerate(names) if s.endswith("_dot"))
    else:
        X0_VR = RATE_VR = RATE_IX = (0,)
        RESET_VR = -1
    MODEL = GEARPAIR6 if six else GEARPAIR5
    NPORT = len(PORTS)
    # output derivatives (cls.output_derivatives): journal displacements from their rates in
    # y (index into y), and GearPair6's rotations and speeds
    RATE_OF = {"u1": 6, "v1": 7, "u2": 9, "v2": 10} if six else {"u1": 5, "v1": 6, "u2": 8,
                                                                  "v2": 9}
    DPOS_VR = tuple(L[name] for name in RATE_OF)
    DPOS_IX = tuple(RATE_OF.values())
    PHI2_OUT = L["phi2"] if six else -1
    DM = K.NTL - 2                                 # the time-linear term's slope, then tau_0
    TWO_PI = 2 * math.pi
    STOP_IDS = tuple(STOP_MESSAGES.items())

    def kernels():
        from numba import carray, njit

        from gearfmu.fmus._native_events import integrate_events
        from gearfmu.physics.rhs import rhs

        (check_derived, check_work, message, harmonics_last, ksum, ksum_ok, step_stats,
         work_of_step, sample_times, pack_harmonics, pack_contact) = compiled_helpers()
        clearance_ok = njit(clearance_fits)
        unbalance_ok = njit(unbalance_fits)

        @njit
        def check_rules(r, info):
            """GearPairParams' cross-parameter rules: its predicates and message templates
            (gearfmu.physics.params; the ranges, the fields' Bounds, are checked by the C
            layer). Returns 0 or ERROR (message in info)."""
            if not clearance_ok(r[CR], r[DIAM]):
                message(info, M_CLEARANCE, r[CR], r[DIAM] / 2)
                return ERROR
            s = ksum(r, KC, KS)
            if not ksum_ok(s):
                message(info, M_KSUM, s)
                return ERROR
            if not unbalance_ok(r[EU1], r[CR]):
                message(info, M_UNBALANCE1, r[EU1], r[CR])
                return ERROR
            if not unbalance_ok(r[EU2], r[CR]):
                message(info, M_UNBALANCE2, r[EU2], r[CR])
                return ERROR
            return OK

        @njit
        def mass(r):
            # GearPairParams.m: I1 I2 / (I1 R2^2 + I2 R1^2)
            return r[I1] * r[I2] / (r[I1] * (r[R2] * r[R2]) + r[I2] * (r[R1] * r[R1]))

        @njit
        def pack_params(r, iv, p, omega1):
            """gearfmu.models.gearpair.pack, operation for operation."""
            Cr = r[CR]
            k0 = r[K0]
            m = mass(r)
            w0 = math.sqrt(k0 / m)
            for k in range(PS):
                p[k] = 0.0
            p[K.P_MODE] = K.MODE_FREE_W
            p[K.P_EPS2] = r[EPSC] * r[EPSC]
            p[K.P_MU1] = r[M1_] / m
            p[K.P_MU2] = r[M2_] / m
            p[K.P_R1C] = r[R1] / Cr
            p[K.P_R2C] = r[R2] / Cr
            p[K.P_RR1] = m * (r[R1] * r[R1]) / r[I1]
            p[K.P_RR2] = m * (r[R2] * r[R2]) / r[I2]
            p[K.P_N1] = iv[N1]
            R = r[DIAM] / 2
            p[K.P_SIGMA] = 2 * r[VISC] * w0 * r[LEN] * (R * R * R) / (k0 * (Cr * Cr * Cr))
            p[K.P_DL] = r[DIAM] / r[LEN]
            p[K.P_BMODEL] = iv[BMODEL] - 1
            pack_contact(r, iv, p, m, k0, w0, Cr, ZETA, BACK, DAMP, CONTACT_AT)
            g = r[G] if iv[GRAV] != 0 else 0.0
            p[K.P_G1] = r[M1_] * g / (k0 * Cr)
            p[K.P_G2] = r[M2_] * g / (k0 * Cr)
            p[K.P_EU1] = r[EU1] / Cr
            p[K.P_EU2] = r[EU2] / Cr
            p[K.P_OMEGA1] = omega1 / w0
            pack_harmonics(r, p, Cr, E0, KC, KS, EC, ES, HARMONICS_AT)
            return w0

        @njit
        def set_torques(r, w, p, M1, M2):
            # GearPairModel.set_torques: Normalisation.torque(M, i) = M / (force R_i)
            for k in range(K.NTL):
                p[K.P_T1 + k] = 0.0
                p[K.P_T2 + k] = 0.0
            p[K.P_T1] = M1 / (w[W_FORCE] * r[R1])
            p[K.P_T2] = M2 / (w[W_FORCE] * r[R2])

        @njit
        def equilibrium(r, iv, load_y, spin, info):
            """JournalBearing.static_equilibrium((0, load_y), spin) [m]: (status, x, y)."""
            Cr = r[CR]
            R = 0.5 * r[DIAM]
            fs = 2.0 * r[VISC] * r[LEN] * (R * R * R) / (Cr * Cr)
            if load_y == 0.0:
                return OK, 0.0, 0.0
            if spin == 0.0:
                message(info, M_NOSPIN, spin)
                return ERROR, 0.0, 0.0
            st, X, Y, res = BK.static_equilibrium_nd(iv[BMODEL] - 1, r[DIAM] / r[LEN], spin,
                                                     0.0 / fs, load_y / fs, EPS_MAX,
                                                     EQUILIBRIUM_RTOL, COEF_STEP)
            if st == BK.EQ_OVERLOAD:
                message(info, M_OVERLOAD, 0.0, load_y, X * fs, spin)
                return ERROR, 0.0, 0.0
            if st != BK.EQ_OK:
                message(info, M_UNBALANCED, 0.0, load_y, spin, res)
                return ERROR, 0.0, 0.0
            return OK, X * Cr, Y * Cr

        @njit
        def update_outputs(r, w, p, info, init):
            """The port outputs (SI) of the kernel state; 0 or DISCARD/ERROR (journal contact)."""
            out = np.empty(NPORT)
            y = w[W_Y:W_Y + n]
            st = port_outputs(MODEL == GEARPAIR6, w[W_TAU], y, p, out)
            if st != 0:
                message(info, M_INIT_CONTACT if init else M_STEP_CONTACT_OUT, st, w[W_TAU])
                return ERROR if init else DISCARD
            Cr = w[W_CR]
            F = w[W_FORCE]
            w0 = w[W_OMEGA0]
            scales = (Cr, Cr, Cr, Cr, 1.0, 1.0, w0, w0, Cr, F, F, F, F, F)
            for k in range(len(PORT_VR)):
                j = PORT_IX[k]
                r[PORT_VR[k]] = out[j] * scales[j]
            if INJECT:
                for k in range(len(RATE_VR)):
                    r[RATE_VR[k]] = y[RATE_IX[k]] * Cr * w0
            return OK

        @njit
        def to_kernel(r, w, x, y):
            """GearPair6/5.to_kernel of the SI state x into y."""
            Cr = w[W_CR]
            w0 = w[W_OMEGA0]
            if MODEL == GEARPAIR6:
                for k in (0, 1, 3, 4):
                    y[k] = x[k] / Cr
                y[2] = x[2]
                y[5] = (r[R1] * x[2] - r[R2] * x[5]) / Cr
                for k in (6, 7, 9, 10):
                    y[k] = x[k] / (Cr * w0)
                y[8] = x[8] / w0
                y[11] = (r[R1] * x[8] - r[R2] * x[11]) / (Cr * w0)
            else:
                for k in range(5):
                    y[k] = x[k] / Cr
                for k in range(5, 10):
                    y[k] = x[k] / (Cr * w0)

        def enter(rp, ip, wp, info):
            r = carray(rp, (NV,))
            if MODEL == GEARPAIR6:
                om = r[OM1_START]
                r[OM1_OUT] = om
                r[OM2_OUT] = om * r[R1] / r[R2]
                r[PHI1_OUT] = r[PHI1_START]
            return OK

        @njit
        def derived(r, iv, w, info):
            """The rules of init and the work values it derives from the parameters and
            inputs: p, omega0, Cr, k0 Cr, rtol, atol (init and restore); (OK or ERROR,
            omega1, omega0)."""
            st = check_rules(r, info)
            if st != OK:
                return st, 0.0, 0.0
            p = w[W_P:W_P + PS]
            omega1 = 0.0 if MODEL == GEARPAIR6 else r[OMEGA1_PAR]
            w0 = pack_params(r, iv, p, omega1)
            w[W_OMEGA0] = w0
            w[W_CR] = r[CR]
            w[W_FORCE] = r[K0] * r[CR]
            set_torques(r, w, p, r[IN_M1], r[IN_M2])
            for k in range(n):
                w[W_RTOL + k] = r[RTOL]
                w[W_ATOL + k] = r[ATOL]
            if MODEL == GEARPAIR6:
                w[W_RTOL + 2] = 0.0      # phi1 grows without bound: absolute error only
            return OK, omega1, w0

        def restore(rp, ip, wp, info):
            r = carray(rp, (NV,))
            iv = carray(ip, (NV,))
            w = carray(wp, (NW,))
            saved = w.copy()
            st, omega1, w0 = derived(r, iv, w, info)
            if st != OK:
                return st
            if check_derived(saved, w, info, W_P, PS, K.P_NH, K.P_MODE, K.P_T1, K.P_T2, K.NTL,
                             W_RTOL, n, K.P_B) != OK:
                return ERROR
            if not (w[W_RESET] == 0.0 or w[W_RESET] == 1.0):
                message(info, M_R_FLAG, w[W_RESET])
                return ERROR
            if check_work(w, info, w0, n, np.zeros(0, np.int64)) != OK:
                return ERROR
            for b in range(2):
                e = fmath.hypot(w[W_Y + 3 * b], w[W_Y + 3 * b + 1])
                if not e < 1.0:
                    message(info, M_R_ECC, b + 1, e)
                    return ERROR
            st = update_outputs(r, w, w[W_P:W_P + PS], info, False)
            return OK if st == OK else ERROR

        def init(rp, ip, wp, t0, info):
            r = carray(rp, (NV,))
            iv = carray(ip, (NV,))
            w = carray(wp, (NW,))
            st, omega1, w0 = derived(r, iv, w, info)
            if st != OK:
                return st
            p = w[W_P:W_P + PS]
            M1 = r[IN_M1]
            M2 = r[IN_M2]
            # static state (GearPair6.static_state / GearPair5.static_state)
            if MODEL == GEARPAIR6:
                F = M1 / r[R1]
                om1 = r[OM1_START]
            else:
                F = mass(r) * (r[R1] * M1 / r[I1] + r[R2] * M2 / r[I2])
                om1 = omega1
            g = r[G] if iv[GRAV] != 0 else 0.0
            omega2 = om1 / (r[R2] / r[R1])
            st, x1, y1 = equilibrium(r, iv, r[M1_] * g - F, om1, info)
            if st != OK:
                return st
            st, x2, y2 = equilibrium(r, iv, r[M2_] * g + F, -omega2, info)
            if st != OK:
                return st
            ws = (r[BACK] + F / r[K0]) if F >= 0 else (-r[BACK] + F / r[K0])
            x = np.zeros(n)
            x[0] = x1            # the journals: slots 0, 1, 3, 4 of both STATE6 and STATE5
            x[1] = y1
            x[3] = x2
            x[4] = y2
            if MODEL == GEARPAIR6:
                phi1 = r[PHI1_START]
                nh_c = harmonics_last(r, EC)
                nh_s = harmonics_last(r, ES)
                sc = 0
                for k in range(nh_c):
                    sc = sc + r[EC[k]] * fmath.cos((k + 1) * iv[N1] * phi1)
                ss = 0
                for k in range(nh_s):
                    ss = ss + r[ES[k]] * fmath.sin((k + 1) * iv[N1] * phi1)
                e = r[E0] + sc + ss
                delta = ws - y1 + y2 + e
                phi2 = (r[R1] * phi1 - delta) / r[R2]
                x[2] = phi1
                x[5] = phi2
                x[8] = om1
                x[11] = om1 / (r[R2] / r[R1])
            else:
                x[2] = ws
            y = w[W_Y:W_Y + n]
            to_kernel(r, w, x, y)
            w[W_TAU] = t0 * w0
            w[W_H] = 0.0
            w[W_RESET] = 1.0 if (INJECT and iv[RESET_VR] != 0) else 0.0
            st = update_outputs(r, w, p, info, True)
            if st != OK:
                return st
            if STATS:
                Fm = r[F_VR]
                r[FMAX] = Fm
                r[FMIN] = Fm
                r[CLOSS] = 1.0 if Fm <= 0.0 else 0.0
            if SECTION:
                iv[NSEC] = 0
                r[TSEC] = t0
                r[TSECP] = t0
                for k in range(len(SEC_VR)):
                    r[SEC_VR[k]] = x[SEC_IX[k]]
                    r[SEC_PREV_VR[k]] = x[SEC_IX[k]]
            return OK

        def step(rp, ip, wp, t, h, info):
            r = carray(rp, (NV,))
            iv = carray(ip, (NV,))
            w = carray(wp, (NW,))
            p = w[W_P:W_P + PS]
            flags = int(info[1])
            early = (flags & STEP_EARLY_RETURN) != 0
            report = SECTION and (flags & STEP_SECTIONS) != 0
            rep = int(info[2]) if report else 0     # the crossing to show, 0: the last
            info[1] = 0.0
            info[2] = 0.0
            if INJECT:
                flag = iv[RESET_VR] != 0
                if flag and not w[W_RESET] != 0.0:
                    x0 = np.empty(n)
                    for k in range(n):
                        x0[k] = r[X0_VR[k]]
                    to_kernel(r, w, x0, w[W_Y:W_Y + n])
                    w[W_TAU] = t * w[W_OMEGA0]
                    w[W_H] = 0.0
                    st = update_outputs(r, w, p, info, False)
                    if st != OK:
                        return st
                w[W_RESET] = 1.0 if flag else 0.0
            M1 = r[IN_M1]
            M2 = r[IN_M2]
            if not (math.isfinite(M1) and math.isfinite(M2)):
                message(info, M_TORQUE, M1, M2)
                return DISCARD
            set_torques(r, w, p, M1, M2)
            if w[W_DM1] != 0.0 or w[W_DM2] != 0.0:
                # linear inputs: dM_hat/dtau = (dM/dt) / (k0 Cr R_i omega0) from tau_0 = tau
                f = w[W_FORCE] * w[W_OMEGA0]
                p[K.P_T1 + DM] = w[W_DM1] / (f * r[R1])
                p[K.P_T1 + DM + 1] = w[W_TAU]
                p[K.P_T2 + DM] = w[W_DM2] / (f * r[R2])
                p[K.P_T2 + DM + 1] = w[W_TAU]
            tau = w[W_TAU]
            tau1 = (t + h) * w[W_OMEGA0]
            n_s, cap, st = work_of_step(iv[MSAMP], h,
                                        r[OM1_OUT] if MODEL == GEARPAIR6 else r[OMEGA1_PAR],
                                        iv[N1], STATS, SECTION, info)
            if st != OK:
                return st
            tau_s = sample_times(tau, tau1, n_s)
            y = w[W_Y:W_Y + n].copy()
            y_out = np.empty((n_s, n))
            # with early return one more: the sub-runs' buffers (t_ev[n_ev:]) then still
            # count the crossing that exceeds cap (the step is discarded for it)
            n_buf = cap + 1 if (early and cap > 0) else cap
            t_ev = np.empty(n_buf)
            y_ev = np.empty((n_buf, n))
            ev_a = np.zeros(n)
            ev_per = 0.0
            ev_dir = 0
            if SECTION:
                ev_a[2] = 1.0
                ev_per = TWO_PI / iv[N1]
                ev_dir = 1
            rtol = w[W_RTOL:W_RTOL + n]
            atol = w[W_ATOL:W_ATOL + n]
            lost = False
            contact = 0
            if early:
                status, t_stop, h_next, nout, n_ev, lost = integrate_events(
                    MODEL, p, tau, y, tau1, w[W_H], atol, rtol, iv[MAXST], tau_s, y_out, ev_a,
                    ev_per, ev_dir, t_ev, y_ev, n_s > 0 or SECTION)
            else:
                if n_s > 0 or SECTION:
                    res = dop853.integrate_cubic_out(MODEL, p, tau, y, tau1, w[W_H], atol,
                                                     rtol, np.inf, iv[MAXST], tau_s, y_out,
                                                     ev_a, 0.0, ev_per, ev_dir, t_ev, y_ev)
                else:
                    res = dop853.integrate(MODEL, p, tau, y, tau1, w[W_H], atol, rtol, np.inf,
                                           iv[MAXST], tau_s, y_out, ev_a, 0.0, 0.0, 0, t_ev,
                                           y_ev)
                status, t_stop, h_next, nout, n_ev = res[0], res[1], res[2], res[6], res[7]
            if (early and t_stop > tau and
                    (status == dop853.CONTACT1 or status == dop853.CONTACT2)):
                # early return at the last state before the contact (the integrator
                # closed in on it down to steps of 1e3 min_step): the step up to there
                # is kept, the host may resume (and is discarded at once) or stop
                contact = status
                status = dop853.OK
            if status != dop853.OK:
                w0 = w[W_OMEGA0]
                if status == dop853.CONTACT1 or status == dop853.CONTACT2:
                    iu = 0 if status == 1 else 3
                    ui = y[iu] * w[W_CR]
                    vi = y[iu + 1] * w[W_CR]
                    message(info, M_CONTACT, status, fmath.hypot(ui, vi) / r[CR], r[EPSC],
                            t_stop / w0, ui, vi)
                    return DISCARD
                for k in range(len(STOP_IDS)):
                    if STOP_IDS[k][0] == status:
                        message(info, STOP_IDS[k][1], t_stop / w0, iv[MAXST])
                        return DISCARD
                message(info, M_STOPPED_OTHER, t_stop / w0, status)
                return DISCARD
            F_start = r[F_VR]
            for k in range(n):
                w[W_Y + k] = y[k]
            w[W_TAU] = t_stop
            w[W_H] = h_next
            st = update_outputs(r, w, p, info, False)
            if st != OK:
                return st
            if STATS:
                fg = np.empty(nout)
                if nout > 1:
                    mesh_force_series(MODEL == GEARPAIR6, tau_s[:nout], y_out[:nout], p, fg)
                step_stats(r, F_start, fg * w[W_FORCE], FMAX, FMIN, CLOSS, F_VR)
            if SECTION:
                if n_ev > 0:
                    if n_ev > cap:
                        message(info, M_SECTIONS, n_ev, h, cap)
                        return DISCARD
                    n_all = n_ev
                    if rep > 0:
                        n_ev = min(rep, n_ev)           # the section outputs at crossing rep
                    iv[NSEC] += n_ev
                    w0 = w[W_OMEGA0]
                    Cr = w[W_CR]
                    if n_ev >= 2:
                        r[TSECP] = t_ev[n_ev - 2] / w0
                        for k in range(len(SEC_VR)):
                            j = SEC_IX[k]
                            r[SEC_PREV_VR[k]] = y_ev[n_ev - 2, j] * (w0 if j == 8 else Cr)
                    else:
                        r[TSECP] = r[TSEC]
                        for k in range(len(SEC_VR)):
                            r[SEC_PREV_VR[k]] = r[SEC_VR[k]]
                    r[TSEC] = t_ev[n_ev - 1] / w0
                    for k in range(len(SEC_VR)):
                        j = SEC_IX[k]
                        r[SEC_VR[k]] = y_ev[n_ev - 1, j] * (w0 if j == 8 else Cr)
                    n_ev = n_all
                if report:
                    info[14] = n_ev
                    info[15] = r[TSEC]
            if lost:
                message(info, M_EARLY_LOSS, t_stop / w[W_OMEGA0])
                return EARLY
            if contact != 0:
                iu = 0 if contact == 1 else 3
                message(info, M_EARLY_CONTACT, t_stop / w[W_OMEGA0], contact,
                        fmath.hypot(y[iu], y[iu + 1]), r[EPSC])
                return EARLY
            return OK

        def deriv(rp, ip, wp, dp, info):
            r = carray(rp, (NV,))
            w = carray(wp, (NW,))
            d = carray(dp, (NV,))
            y = w[W_Y:W_Y + n]
            scale = w[W_CR] * w[W_OMEGA0]
            for k in range(len(DPOS_VR)):
                d[DPOS_VR[k]] = y[DPOS_IX[k]] * scale
            if MODEL == GEARPAIR6:
                pc = w[W_P:W_P + PS].copy()
                set_torques(r, w, pc, r[IN_M1], r[IN_M2])      # the torques now
                pc[K.P_MODE] = -1.0                            # the branch of the state
                dy = np.empty(n)
                st = rhs(MODEL, w[W_TAU], y, pc, dy)
                if st != 0:
                    message(info, M_STEP_CONTACT_OUT, st, w[W_TAU])
                    return ERROR
                w2 = w[W_OMEGA0] * w[W_OMEGA0]
                d[OM1_OUT] = dy[8] * w2
                d[OM2_OUT] = (pc[K.P_R1C] * dy[8] - dy[11]) / pc[K.P_R2C] * w2
                d[PHI1_OUT] = r[OM1_OUT]
                d[PHI2_OUT] = r[OM2_OUT]
            return OK

        return {"enter": enter, "init": init, "step": step, "restore": restore, "deriv": deriv}

    return NativeSpec(n_work=NW, kernels=kernels, messages=MESSAGES,
                      input_derivatives=(("M1", W_DM1), ("M2", W_DM2)))
