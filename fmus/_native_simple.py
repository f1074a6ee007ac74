"""Native adapters of the Motor and Load FMUs (:mod:`gearfmu.fmi.native.spec`).

Both are static maps from the input speed to the output torque, with direct feedthrough:
one ``calc`` kernel, run before every fmi2GetReal and after every step. Motor's kernel
calls the FMU definition's own torque law (``Motor.torque_law``, compiled by numba), so
both backends evaluate the same expression. ``deriv`` gives the output derivative
``M' = dM/domega omega'`` from the input derivative omega' in ``w[0]`` (0 unless set by
fmi2SetRealInputDerivatives since the last step).
"""
from __future__ import annotations

from gearfmu.fmi.native.spec import Layout, NativeSpec

__all__ = ["motor_adapter", "load_adapter"]


def motor_adapter(cls) -> NativeSpec:
    L = Layout(cls)
    NV = L.nv
    OMEGA, M, LAW, M0, M_STALL, OMEGA_NOLOAD, M_K, S_K, OMEGA_SYNC = (
        L[n] for n in ("omega", "M", "law", "M0", "M_stall", "omega_noload", "M_k", "s_k",
                       "omega_sync"))
    law_py, slope_py = cls.torque_law, cls.torque_slope
    W_DOMEGA = 0                                   # the input derivative omega'

    def kernels():
        from numba import carray, njit

        law = njit(law_py)
        slope = njit(slope_py)

        def calc(rp, ip, wp, info):
            r = carray(rp, (NV,))
            i = carray(ip, (NV,))
            r[M] = law(i[LAW], r[OMEGA], r[M0], r[M_STALL], r[OMEGA_NOLOAD], r[M_K], r[S_K],
                       r[OMEGA_SYNC])
            return 0

        def deriv(rp, ip, wp, dp, info):
            r = carray(rp, (NV,))
            i = carray(ip, (NV,))
            w = carray(wp, (1,))
            d = carray(dp, (NV,))
            d[M] = slope(i[LAW], r[OMEGA], r[M0], r[M_STALL], r[OMEGA_NOLOAD], r[M_K], r[S_K],
                         r[OMEGA_SYNC]) * w[W_DOMEGA]
            return 0

        return {"calc": calc, "deriv": deriv}

    return NativeSpec(n_work=1, kernels=kernels, input_derivatives=(("omega", W_DOMEGA),))


def load_adapter(cls) -> NativeSpec:
    L = Layout(cls)
    NV = L.nv
    OMEGA, M, M20, A = L["omega"], L["M"], L["M20"], L["a"]

    def kernels():
        from numba import carray

        def calc(rp, ip, wp, info):
            r = carray(rp, (NV,))
            omega = r[OMEGA]
            r[M] = r[M20] + r[A] * omega * omega     # fmus/Load.py: M20 + a omega^2
            return 0

        def deriv(rp, ip, wp, dp, info):
            r = carray(rp, (NV,))
            w = carray(wp, (1,))
            d = carray(dp, (NV,))
            d[M] = 2.0 * r[A] * r[OMEGA] * w[0]           # M' = 2 a omega omega'
            return 0

        return {"calc": calc, "deriv": deriv}

    return NativeSpec(n_work=1, kernels=kernels, input_derivatives=(("omega", 0),))
