r"""Largest Lyapunov exponent of the five-DOF model (eq. 18) at one speed, by the two-trajectory
method of Benettin et al. (1980).

A reference trajectory and a neighbour at distance ``d0`` (normalised state units, section
1.4 of docs/physics.md) are integrated over one forcing period T; their separation d is
measured, the neighbour is put back at distance ``d0`` along the separation, and

.. math:: \lambda_1 = \frac{1}{N}\sum_{k=1}^{N} \ln\frac{d_k}{d_0}

per forcing period (the stroboscopic map of the Poincare sections). A periodic attractor
gives lambda_1 < 0, a quasi-periodic one lambda_1 = 0 (within the estimate's spread), chaos
lambda_1 > 0. The spread is the difference between the estimates over the two halves of the
record. The backlash makes the flow piecewise smooth; the finite neighbour crosses the
switching surfaces with the reference, so no variational equations are needed.

Reference: G. Benettin, L. Galgani, A. Giorgilli, J.-M. Strelcyn, Meccanica 15 (1980) 9-20.
"""
from __future__ import annotations

import math

import numpy as np

from gearfmu.analysis.family import ParameterFamily
from gearfmu.analysis.shooting import FlowMap, ShootingOptions


def largest_lyapunov(params, Omega1: float, *, y0=None, transient: int = 2000,
                     periods: int = 1000, d0: float = 1e-7, seed: int = 1,
                     options: ShootingOptions | None = None) -> dict:
    """``{"lyapunov": per forcing period, "halves": (first, second), "spread",
    "periods", "per_tau"}`` at speed ``Omega1``, after ``transient`` forcing periods from
    ``y0`` (default: the static state)."""
    fam = ParameterFamily(params, "Omega1")
    T = fam.forcing_multiple * fam.mesh_period(Omega1)
    flow = FlowMap(fam.model_id, fam.kernel(Omega1), T, options or ShootingOptions(rtol=1e-10, atol=1e-10))
    y = fam.static_state(Omega1) if y0 is None else np.array(y0, dtype=float)
    for _ in range(int(transient)):
        y = flow(y)
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(y.shape[0])
    v *= d0 / np.linalg.norm(v)
    logs = np.empty(int(periods))
    for k in range(int(periods)):
        y1 = flow(y)
        z1 = flow(y + v)
        dv = z1 - y1
        d = float(np.linalg.norm(dv))
        if not d > 0:
            d, dv = 1e-300, v
        logs[k] = math.log(d / d0)
        v = dv * (d0 / d)
        y = y1
    h = len(logs) // 2
    lam = float(logs.mean())
    a, b = float(logs[:h].mean()), float(logs[h:].mean())
    return {"lyapunov": lam, "halves": (a, b), "spread": abs(a - b), "periods": int(periods),
            "per_tau": lam / T, "period_tau": T}
