"""Gear mesh: backlash dead zone, periodic mesh stiffness and static transmission error.

Paper eqs. (7)-(10) and the backlash function after eq. (10). The mesh force is

    f_g = c_g w' + k_g(phi1) f_g(w)                                         (9)

with the dead zone ``f_g(w) = w - b (w >= b), 0 (|w| < b), w + b (w <= -b)`` (total
backlash 2b), the mesh stiffness ``k_g = k0 + sum_p [k_cp cos(p n1 phi1) + k_sp sin(p n1 phi1)]``
(10) and the static transmission error ``e = e0 + sum_p [e_cp cos(p n1 phi1) + e_sp sin(...)]`` (8).
Option (paper Fig. 9(b)): the damping term is zero while the teeth are apart (|w| < b).

The numba kernels work on whatever units they are given (the models pass normalised
quantities); :class:`GearMesh` is the SI API over them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gearfmu._jit import jit
from gearfmu.physics import fmath
from gearfmu.errors import ParameterError

#: damping modes of the mesh (paper Fig. 9): linear everywhere, or only while in contact
DAMPING_LINEAR = 0
DAMPING_CONTACT = 1


@jit
def dead_zone(w, b):
    """Backlash function f_g(w) of the paper (after eq. 10); half-width b >= 0."""
    if w >= b:
        return w - b
    if w <= -b:
        return w + b
    return 0.0


@jit(inline="always")
def _harmonic(f, df, ddf, p, s, c, a, b):
    """Add harmonic ``p`` with coefficients ``a`` (cos), ``b`` (sin) and ``s, c = sin, cos
    (p theta)`` to the value and the first two derivatives of :func:`fourier`."""
    f += a * c + b * s
    df += p * (b * c - a * s)
    ddf -= p * p * (a * c + b * s)
    return f, df, ddf


@jit
def fourier(theta, c0, cc, cs, nh):
    """Value, first and second derivative in theta of
    ``c0 + sum_{p=1..nh} [cc[p-1] cos(p theta) + cs[p-1] sin(p theta)]`` (eqs. 8, 10)."""
    f, df, ddf = c0, 0.0, 0.0
    for k in range(nh):
        p = k + 1.0
        s, c = fmath.sincos(p * theta)
        f, df, ddf = _harmonic(f, df, ddf, p, s, c, cc[k], cs[k])
    return f, df, ddf


@jit(inline="always")
def fourier2(theta, q, a0, oac, oas, b0, obc, obs, nh):
    """Two series of :func:`fourier` in the same angle, one ``sincos`` per harmonic for both:
    ``(fa, fa', fa'', fb, fb', fb'')`` with means ``a0``, ``b0`` and the cosine / sine
    coefficients of harmonic p at ``q[oac + p - 1]``, ``q[oas + p - 1]`` (``b``: ``obc``,
    ``obs``). Offsets into one parameter array instead of slices of it: a slice is a new
    array object, reference counted in the kernels (issue 27). Each sum takes the same
    operations in the same order as :func:`fourier`, so the results are the same bits."""
    fa, dfa, ddfa = a0, 0.0, 0.0
    fb, dfb, ddfb = b0, 0.0, 0.0
    for k in range(nh):
        p = k + 1.0
        s, c = fmath.sincos(p * theta)
        fa, dfa, ddfa = _harmonic(fa, dfa, ddfa, p, s, c, q[oac + k], q[oas + k])
        fb, dfb, ddfb = _harmonic(fb, dfb, ddfb, p, s, c, q[obc + k], q[obs + k])
    return fa, dfa, ddfa, fb, dfb, ddfb


@jit
def mesh_force(w, wd, kg, b, cg, damping_mode):
    """Mesh force of eq. (9): ``c_g w' + k_g f_g(w)``; with ``damping_mode == DAMPING_CONTACT``
    the damping term vanishes while the teeth are apart (|w| < b, paper Fig. 9(b))."""
    fk = kg * dead_zone(w, b)
    if damping_mode == DAMPING_CONTACT and abs(w) < b:
        return fk
    return cg * wd + fk


def _harmonics(name, values):
    arr = np.asarray(values, dtype=float).ravel()
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, tuple(values), "finite numbers")
    return arr


@dataclass(frozen=True)
class GearMesh:
    """SI gear mesh of a spur pair (eqs. 7-10).

    Parameters
    ----------
    n1 : int
        Teeth of the driving gear; harmonics are in ``n1 phi1``.
    k0 : float
        Mean mesh stiffness [N/m].
    k_cos, k_sin : sequence of float
        Stiffness harmonics k_cp, k_sp [N/m], p = 1, 2, ...
    e0 : float
        Mean static transmission error [m].
    e_cos, e_sin : sequence of float
        Transmission-error harmonics e_cp, e_sp [m].
    c_g : float
        Mesh damping coefficient [N s/m].
    b : float
        Half backlash [m] (total backlash 2b).
    damping : {"linear", "contact"}
        "contact": no damping while the teeth are apart (paper Fig. 9(b)).
    """

    n1: int
    k0: float
    k_cos: tuple = ()
    k_sin: tuple = ()
    e0: float = 0.0
    e_cos: tuple = ()
    e_sin: tuple = ()
    c_g: float = 0.0
    b: float = 0.0
    damping: str = "linear"
    _kc: np.ndarray = field(init=False, repr=False, compare=False)
    _ks: np.ndarray = field(init=False, repr=False, compare=False)
    _ec: np.ndarray = field(init=False, repr=False, compare=False)
    _es: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if int(self.n1) != self.n1 or self.n1 < 1:
            raise ParameterError("n1", self.n1, "integer >= 1")
        if not (math.isfinite(self.k0) and self.k0 > 0):
            raise ParameterError("k0", self.k0, "> 0", "N/m")
        if not (math.isfinite(self.c_g) and self.c_g >= 0):
            raise ParameterError("c_g", self.c_g, ">= 0", "N s/m")
        if not (math.isfinite(self.b) and self.b >= 0):
            raise ParameterError("b", self.b, ">= 0", "m")
        if self.damping not in ("linear", "contact"):
            raise ParameterError("damping", self.damping, "'linear' or 'contact'")
        n = max(len(self.k_cos), len(self.k_sin), len(self.e_cos), len(self.e_sin), 1)
        for attr, name in (("_kc", "k_cos"), ("_ks", "k_sin"), ("_ec", "e_cos"), ("_es", "e_sin")):
            a = np.zeros(n)
            v = _harmonics(name, getattr(self, name))
            a[: len(v)] = v
            object.__setattr__(self, attr, a)
        kmin = self.k0 - np.sum(np.abs(self._kc) + np.abs(self._ks))
        if kmin <= 0:
            raise ParameterError("k_cos/k_sin", (self.k_cos, self.k_sin),
                                 "harmonic amplitudes summing to less than k0 (k_g must stay > 0)")

    @property
    def nh(self) -> int:
        return len(self._kc)

    def stiffness(self, phi1):
        """Mesh stiffness k_g(phi1) [N/m], eq. (10)."""
        return fourier(self.n1 * phi1, self.k0, self._kc, self._ks, self.nh)[0]

    def transmission_error(self, phi1):
        """Static transmission error e(phi1) [m] and de/dphi1 [m/rad], eq. (8)."""
        f, df, _ = fourier(self.n1 * phi1, self.e0, self._ec, self._es, self.nh)
        return f, df * self.n1

    def dynamic_transmission_error(self, phi1, phi2, v1, v2, R1, R2):
        """w = R1 phi1 - R2 phi2 + v1 - v2 - e(phi1) [m], eq. (7)."""
        return R1 * phi1 - R2 * phi2 + v1 - v2 - self.transmission_error(phi1)[0]

    def force(self, w, wdot, phi1):
        """Mesh force f_g [N], eq. (9)."""
        mode = DAMPING_CONTACT if self.damping == "contact" else DAMPING_LINEAR
        return mesh_force(w, wdot, self.stiffness(phi1), self.b, self.c_g, mode)
