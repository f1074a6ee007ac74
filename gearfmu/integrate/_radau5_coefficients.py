r"""Coefficients of the 3-stage Radau IIA method (order 5) as used by RADAU5.

Hairer & Wanner, *Solving Ordinary Differential Equations II*, 2nd ed., section IV.8
(implementation of implicit Runge-Kutta methods) and Table IV.5.6 (the Radau IIA tableau):

* nodes ``c = ((4 - sqrt 6)/10, (4 + sqrt 6)/10, 1)`` and the matrix ``A`` below;
* ``A^-1`` has one real eigenvalue ``gamma`` and a complex pair ``alpha +- i beta``;
  ``T^-1 A^-1 T = [[gamma, 0, 0], [0, alpha, -beta], [0, beta, alpha]]`` (eq. IV.8.18):
  the simplified Newton system of size ``3n`` splits into one real and one complex system
  of size ``n``;
* the error estimate (eq. IV.8.19-8.20) uses ``gamma0 = 1/gamma`` and the weights
  ``e = gamma0 (b^ - b) applied through A^-1`` of an embedded formula of order 3, which on
  the stage increments ``Z`` are ``(DD1, DD2, DD3) / h`` (RADAU5's ESTRAD).

``T`` is computed here from the eigen-decomposition of ``A^-1`` (any scaling of the
eigenvectors works) instead of being copied as 20-digit literals; tests check
``T^-1 A^-1 T`` against the block form to 1e-14. This runs once at import; the numba
kernels see only the resulting constants.
"""
from __future__ import annotations

import math

import numpy as np

S6 = math.sqrt(6.0)
C1 = (4.0 - S6) / 10.0
C2 = (4.0 + S6) / 10.0
C1M1 = C1 - 1.0
C2M1 = C2 - 1.0
C1MC2 = C1 - C2

#: Butcher matrix of Radau IIA, s = 3 (HW II, Table IV.5.6)
A = np.array([
    [(88.0 - 7.0 * S6) / 360.0, (296.0 - 169.0 * S6) / 1800.0, (-2.0 + 3.0 * S6) / 225.0],
    [(296.0 + 169.0 * S6) / 1800.0, (88.0 + 7.0 * S6) / 360.0, (-2.0 - 3.0 * S6) / 225.0],
    [(16.0 - S6) / 36.0, (16.0 + S6) / 36.0, 1.0 / 9.0],
])
C = np.array([C1, C2, 1.0])

#: error-estimate weights on Z / h (RADAU5 ESTRAD: HEE_i = DD_i / h)
DD1 = -(13.0 + 7.0 * S6) / 3.0
DD2 = (-13.0 + 7.0 * S6) / 3.0
DD3 = -1.0 / 3.0


def _transformation():
    Ainv = np.linalg.inv(A)
    lam, V = np.linalg.eig(Ainv)
    k_real = int(np.argmin(np.abs(lam.imag)))
    k_cplx = int(np.argmin(lam.imag))               # alpha - i beta: Ainv (a + ib) = (alpha - i beta)(a + ib)
    v1 = V[:, k_real].real
    v = V[:, k_cplx]
    T = np.column_stack([v1, v.real, v.imag])
    gamma = float(lam[k_real].real)
    alpha = float(lam[k_cplx].real)
    beta = float(-lam[k_cplx].imag)
    return T, np.linalg.inv(T), gamma, alpha, beta


T, TI, GAMMA, ALPHA, BETA = _transformation()
#: the block form T^-1 A^-1 T (checked by the tests)
LAMBDA = np.array([[GAMMA, 0.0, 0.0], [0.0, ALPHA, -BETA], [0.0, BETA, ALPHA]])

T11, T12, T13 = (float(v) for v in T[0])
T21, T22, T23 = (float(v) for v in T[1])
T31, T32, T33 = (float(v) for v in T[2])
TI11, TI12, TI13 = (float(v) for v in TI[0])
TI21, TI22, TI23 = (float(v) for v in TI[1])
TI31, TI32, TI33 = (float(v) for v in TI[2])
