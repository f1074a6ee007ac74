"""Helpers of the FMU kernels (:mod:`gearfmu.fmus._native_gearpair`,
:mod:`gearfmu.fmus._native_train`): plain Python functions over the value and work arrays,
compiled by numba in the kernels' compile step (one implementation for both FMUs)."""
from __future__ import annotations

import math

import numpy as np

from gearfmu.physics.mesh import DAMPING_CONTACT, DAMPING_LINEAR

__all__ = ["stiffness_sum", "step_statistics", "sample_times", "set_message",
           "harmonic_length", "harmonic_vrs", "pack_mesh_contact", "pack_mesh_harmonics"]


def stiffness_sum(r, kc, ks):
    """sum |k_cp| + |k_sp| of the values r[kc], r[ks] (value references), in the order of
    GearPairParams' check (the k_cos, then the k_sin): the value STIFFNESS_SUM names."""
    s = 0.0
    for k in range(len(kc)):
        s += abs(r[kc[k]])
    for k in range(len(ks)):
        s += abs(r[ks[k]])
    return s


def step_statistics(r, F_start, F, fmax_vr, fmin_vr, closs_vr, f_vr):
    """The step statistics into r: F_mesh_max, F_mesh_min and contact_loss over the force
    F_start at the step's start and the samples F [N] inside it (fewer than 2 samples: the
    start and the force r[f_vr] at the end)."""
    nout = len(F)
    if nout > 1:
        fmax = F_start
        fmin = F_start
        nz = 1 if F_start <= 0.0 else 0
        for j in range(nout):
            f = F[j]
            fmax = max(fmax, f)
            fmin = min(fmin, f)
            if f <= 0.0:
                nz += 1
        r[fmax_vr] = fmax
        r[fmin_vr] = fmin
        r[closs_vr] = nz / (nout + 1)
    else:
        Fe = r[f_vr]
        r[fmax_vr] = max(F_start, Fe)
        r[fmin_vr] = min(F_start, Fe)
        r[closs_vr] = ((1 if F_start <= 0.0 else 0) + (1 if Fe <= 0.0 else 0)) / 2


def sample_times(tau, tau1, n_s):
    """n_s equally spaced sample times up to tau1 (the last one exactly tau1)."""
    tau_s = np.empty(n_s)
    for j in range(n_s):
        tau_s[j] = tau + (tau1 - tau) * (j + 1) / n_s
    if n_s > 0:
        tau_s[n_s - 1] = tau1
    return tau_s


def set_message(info, code, a0=0.0, a1=0.0, a2=0.0, a3=0.0, a4=0.0, a5=0.0):
    """Message number `code` with its arguments into the kernels' info array."""
    info[0] = code
    info[1] = a0
    info[2] = a1
    info[3] = a2
    info[4] = a3
    info[5] = a4
    info[6] = a5


def harmonic_length(r, vrs):
    """len() of the harmonics tuple of the values r[vrs] with trailing zeros stripped
    (params_from_values)."""
    m = 0
    for k in range(len(vrs)):
        if r[vrs[k]] != 0.0:
            m = k + 1
    return m


def harmonic_vrs(L, n):
    """The value references (L: name -> value reference) of the mesh's Fourier coefficients
    k_cos1..n, k_sin1..n, e_cos1..n, e_sin1..n (eq. 7), four tuples, for
    :func:`pack_mesh_harmonics` (Python, at the kernels' build)."""
    return tuple(tuple(L[f"{c}{k + 1}"] for k in range(n))
                 for c in ("k_cos", "k_sin", "e_cos", "e_sin"))


def pack_mesh_harmonics(r, p, cr, e0, kc, ks, ec, es, at):
    """The mesh's Fourier series into the packed parameters p, as GearPairModel._pack and
    TrainModel._pack pack them: the values r[e0] and r[kc], r[ks], r[ec], r[es] (value
    references; the k per k0 already) to p[at[1]] = e0/Cr and the blocks k_cp/k0, k_sp/k0,
    e_cp/Cr, e_sp/Cr from p[at[2]], p[at[3]], p[at[4]], p[at[5]]; p[at[0]] the harmonics
    used, the longest of the four series with trailing zeros stripped (harmonic_length)."""
    p[at[1]] = r[e0] / cr
    inv = 1 / cr
    nh = 0
    for k in range(len(kc)):
        p[at[2] + k] = r[kc[k]] * 1.0
        p[at[3] + k] = r[ks[k]] * 1.0
        p[at[4] + k] = r[ec[k]] * inv
        p[at[5] + k] = r[es[k]] * inv
        if r[kc[k]] != 0.0 or r[ks[k]] != 0.0 or r[ec[k]] != 0.0 or r[es[k]] != 0.0:
            nh = k + 1
    p[at[0]] = nh


def pack_mesh_contact(r, iv, p, m, k0, w0, cr, zeta, back, damp, at):
    """The mesh's contact into the packed parameters p, as GearPairModel._pack and
    TrainModel._pack pack it: p[at[0]] = c_g w0 / k0, the damping c_g = 2 zeta_g sqrt(m k0)
    (GearPairParams.c_g) of the value r[zeta]; p[at[1]] = b / Cr of the backlash r[back];
    p[at[2]] the damping law of the integer iv[damp] (2: DAMPING_CONTACT, else linear)."""
    c_g = 2.0 * r[zeta] * math.sqrt(m * k0)
    p[at[0]] = c_g * w0 / k0
    p[at[1]] = r[back] / cr
    p[at[2]] = DAMPING_CONTACT if iv[damp] == 2 else DAMPING_LINEAR
