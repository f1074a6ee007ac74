"""A linear test system ``y' = A y + f cos(omega t)`` for integrator and Floquet checks.

Parameter layout: ``p = [n, omega, A (n*n, row-major), f (n)]``.
"""

import numpy as np

from gearfmu._jit import jit
from gearfmu.physics import fmath


@jit
def rhs_linear(t, y, p, dydt):
    n = int(p[0])
    c = fmath.cos(p[1] * t)
    for i in range(n):
        acc = p[2 + n * n + i] * c
        for j in range(n):
            acc += p[2 + i * n + j] * y[j]
        dydt[i] = acc
    return 0


def pack_linear(A, f=None, omega=0.0):
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    f = np.zeros(n) if f is None else np.asarray(f, dtype=float)
    return np.concatenate([[n, omega], A.ravel(), f])
