"""Native adapter of the Shaft FMU (:mod:`gearfmu.fmi.native.spec`).

The shaft is a static map from the flange motions to the torque (docs/drivetrain.md eq. 1),
with direct feedthrough: ``init`` computes k_t and c_t by the definition's own
``Shaft.constants`` (eqs. 2, 3) into the work array and marks the instance initialised;
``calc`` (before every fmi2GetReal and after init) gives ``T_start`` until then and eq. (1)
by :func:`gearfmu.physics.chain.kernels.shaft_torque` after, the same numba function the
pythonfmu backend calls (the pythonfmu FMU runs these kernels: :class:`gearfmu.fmi.shell.KernelSlave`).
``deriv`` gives ``T' = k_t (omega_a - omega_b) + c_t (omega_a' - omega_b')`` and ``twist' =
omega_a - omega_b`` (the flange angles' rates are their speeds; omega' the input derivatives
set since the last step, else 0).
Work array: ``[initialised, k_t, c_t, phi_a', omega_a', phi_b', omega_b']``; ``restore`` (a state being set) accepts only 0 or 1
for the flag and, once initialised, the k_t and c_t the parameters give, bit for bit
(docs/fmu-state.md).
"""
from __future__ import annotations

from gearfmu.fmi.native.spec import Layout, NativeSpec

__all__ = ["shaft_adapter"]

W_INIT, W_K, W_C = range(3)
W_DU = 3         # the input derivatives phi_a', omega_a', phi_b', omega_b' (w[3:7])
INPUTS = ("phi_a", "omega_a", "phi_b", "omega_b")
M_INTERNAL, M_FLAG, M_DERIVED = range(3)
MESSAGES = (
    "internal error",
    "work value initialised = {0} is invalid; valid range: 0 or 1",
    "work value {0:d} (1: k_t, 2: c_t) = {1} is invalid; valid range: {2}, the value the "
    "parameters give (eqs. 2, 3)",
)


def shaft_adapter(cls) -> NativeSpec:
    L = Layout(cls)
    NV = L.nv
    (PHI_A, OM_A, PHI_B, OM_B, T, TWIST, SFROM, KT, G, D, LEN, DFROM, CT, ZETA, JREF, DELTA0,
     T_START) = (L[n] for n in ("phi_a", "omega_a", "phi_b", "omega_b", "T", "twist",
                                "stiffness_from", "k_t", "G", "d", "L", "damping_from", "c_t",
                                "zeta_t", "J_ref", "Delta0", "T_start"))
    constants_py = cls.constants
    NW = W_DU + len(INPUTS)

    def kernels():
        from numba import carray, njit

        from gearfmu.physics.chain.kernels import shaft_torque

        constants = njit(constants_py)

        def enter(rp, ip, wp, info):
            w = carray(wp, (3,))
            w[W_INIT] = 0.0
            return 0

        def init(rp, ip, wp, t0, info):
            r = carray(rp, (NV,))
            i = carray(ip, (NV,))
            w = carray(wp, (3,))
            k, c = constants(i[SFROM], r[KT], r[G], r[D], r[LEN], i[DFROM], r[CT], r[ZETA],
                             r[JREF])
            w[W_K] = k
            w[W_C] = c
            w[W_INIT] = 1.0
            return 0

        def calc(rp, ip, wp, info):
            r = carray(rp, (NV,))
            w = carray(wp, (3,))
            r[TWIST] = r[PHI_A] - r[PHI_B] - r[DELTA0]
            if w[W_INIT] == 0.0:
                r[T] = r[T_START]
            else:
                r[T] = shaft_torque(w[W_K], w[W_C], r[DELTA0], r[PHI_A], r[OM_A], r[PHI_B],
                                    r[OM_B])
            return 0

        def deriv(rp, ip, wp, dp, info):
            r = carray(rp, (NV,))
            w = carray(wp, (NW,))
            d = carray(dp, (NV,))
            dphi = r[OM_A] - r[OM_B]
            d[TWIST] = dphi
            d[T] = w[W_K] * dphi + w[W_C] * (w[W_DU + 1] - w[W_DU + 3])
            return 0

        def restore(rp, ip, wp, info):
            r = carray(rp, (NV,))
            i = carray(ip, (NV,))
            w = carray(wp, (3,))
            if not (w[W_INIT] == 0.0 or w[W_INIT] == 1.0):
                info[0] = M_FLAG
                info[1] = w[W_INIT]
                return 2
            if w[W_INIT] == 1.0:
                k, c = constants(i[SFROM], r[KT], r[G], r[D], r[LEN], i[DFROM], r[CT], r[ZETA],
                                 r[JREF])
                for j, v in ((W_K, k), (W_C, c)):
                    if not w[j] == v:
                        info[0] = M_DERIVED
                        info[1] = j
                        info[2] = w[j]
                        info[3] = v
                        return 2
            return 0

        return {"enter": enter, "init": init, "calc": calc, "deriv": deriv, "restore": restore}

    return NativeSpec(n_work=NW, kernels=kernels, messages=MESSAGES,
                      input_derivatives=tuple((name, W_DU + k) for k, name in enumerate(INPUTS)))
