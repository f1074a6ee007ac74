"""gearfmu.physics.fmath: the portable sin, cos, sincos, atan, atan2, asin, hypot, root8.

Exactness against independent references:
* high precision: values computed here with ``decimal`` (pi from Machin's formula in integers,
  Taylor series at 60 digits, the argument reduced with 600-digit pi so that |x| up to 1.8e308
  is right): fdlibm's documented bound is an error below 1 ulp, asserted on each point;
* the C library (``math``, glibc here) on many random arguments: within 1 ulp. glibc's
  functions are within about 0.5 ulp (nearly correctly rounded) and fdlibm's below 1 ulp, so
  the two differ by less than 1.5 ulp, and two doubles of one binade differ by a whole number
  of ulps: at most 1;
* the tables of fdlibm (2/pi in 24-bit chunks, pi/2 in 24-bit chunks) recomputed from pi;
* special values (zeros with their sign, subnormals, infinities, nan) as fdlibm and C99
  Annex F give them, equal to ``math``'s bit for bit.
"""
from __future__ import annotations

import math
import random
import re
import struct
from decimal import Decimal, localcontext

import numpy as np
import pytest

from gearfmu.physics import fmath as F


# ---------------------------------------------------------------- references
def _pi_scaled(bits: int) -> int:
    """floor-ish(pi 2^bits) to within a few units, Machin: pi = 16 atan(1/5) - 4 atan(1/239),
    in integers with 64 guard bits."""
    one = 1 << (bits + 64)

    def atan_inv(n):
        total, term, k, n2 = 0, one // n, 1, n * n
        while term:
            total += term // k if (k // 2) % 2 == 0 else -(term // k)
            term //= n2
            k += 2
        return total

    return (16 * atan_inv(5) - 4 * atan_inv(239)) >> 64


_PI_BITS = 2200
_PI_INT = _pi_scaled(_PI_BITS)


def _pi_dec():
    return Decimal(_PI_INT) / Decimal(2 ** _PI_BITS)


def _dsin_small(r):
    """sin and cos of a Decimal |r| <= 1 by their Taylor series (context precision)."""
    s, c = Decimal(0), Decimal(0)
    term, k = r, 1
    while term != 0 and abs(term) > abs(r) * Decimal(10) ** -70:
        s += term
        term = -term * r * r / ((k + 1) * (k + 2))
        k += 2
    term, k = Decimal(1), 0
    while term != 0 and abs(term) > Decimal(10) ** -70:
        c += term
        term = -term * r * r / ((k + 1) * (k + 2))
        k += 2
    return s, c


def ref_sincos(x: float):
    """(sin x, cos x) exact to ~60 digits, for any finite double x."""
    with localcontext() as ctx:
        ctx.prec = 660                       # |x| < 2^1024 ~ 1.8e308: 309 digits + 60 + guard
        X = Decimal(x)                      # exact
        half_pi = _pi_dec() / 2
        k = (X / half_pi).to_integral_value()
        r = X - k * half_pi
        ctx.prec = 80
        s, c = _dsin_small(+r)
    q = int(k) % 4
    return [(s, c), (c, -s), (-s, -c), (-c, s)][q]


def ref_atan(x: Decimal) -> Decimal:
    with localcontext() as ctx:
        ctx.prec = 80
        scale = 1
        while abs(x) > Decimal("0.05"):      # atan x = 2 atan(x / (1 + sqrt(1 + x^2)))
            x = x / (1 + (1 + x * x).sqrt())
            scale *= 2
        total, term, k = Decimal(0), x, 1
        while term != 0 and abs(term) > abs(x) * Decimal(10) ** -75:
            total += term / k
            term = -term * x * x
            k += 2
        return total * scale


def ref_atan2(y: float, x: float) -> Decimal:
    with localcontext() as ctx:
        ctx.prec = 80
        Y, X = Decimal(y), Decimal(x)
        if X > 0:
            return ref_atan(Y / X)
        a = ref_atan(Y / X)
        return a + _pi_dec() if Y >= 0 else a - _pi_dec()


def ref_asin(x: float) -> Decimal:
    with localcontext() as ctx:
        ctx.prec = 80
        X = Decimal(x)
        return ref_atan(X / (1 - X * X).sqrt())


def ulps(value: float, exact) -> float:
    """|value - exact| in ulps of the exact value rounded to a double."""
    e = float(exact)
    return float(abs(Decimal(value) - Decimal(exact))) / math.ulp(e) if e != 0 else abs(value) / 5e-324


def _bits(x):
    return struct.unpack("<q", struct.pack("<d", x))[0]


# ---------------------------------------------------------------- tables
def test_tables_are_the_bits_of_2_over_pi_and_pi_over_2():
    """IPIO2[i] = bits 24 i .. 24 i + 23 of 2/pi after the point; PIO2[k] = the (k+1)-th 24
    bits of pi/2 (its first one the leading bit): recomputed from Machin's pi, exactly."""
    n = len(F.IPIO2)
    nbits = 24 * n
    two_over_pi = (1 << (nbits + 1 + _PI_BITS)) // _PI_INT          # floor(2/pi 2^nbits) +- 1
    for i in range(n):
        assert int(F.IPIO2[i]) == (two_over_pi >> (nbits - 24 * (i + 1))) & 0xFFFFFF, i
    half_pi = _PI_INT >> 1                                          # pi/2 2^_PI_BITS
    for k, v in enumerate(F.PIO2):
        chunk = (half_pi >> (_PI_BITS - 23 - 24 * k)) & 0xFFFFFF if k else half_pi >> (_PI_BITS - 23)
        assert v == math.ldexp(chunk, -23 - 24 * k), k
    assert n * 24 >= 1584                   # covers e0 <= 1000 + jk: every double


# ---------------------------------------------------------------- against high precision
SIN_POINTS = ([0.1, 0.5, 0.7853981633974483, 1.0, 1.5707963267948966, 2.0, 3.141592653589793,
               4.71238898038469, 6.283185307179586, 10.0, 100.0, 355.0, 1e5, 1e6, 12345678.9,
               2.0 ** 20 * 1.5707963267948966, 1e9, 1e12, 1e15, 1e22, 2.0 ** 60, 1e100,
               2.0 ** 1000, 1.7976931348623157e308,
               math.ldexp(6381956970095103, 797),      # the hardest reduction (Kahan-McDonald)
               math.ldexp(5261692873635770, 499)]
              + [k * math.pi / 2 for k in (1, 2, 3, 4, 7, 100, 1001, 10 ** 5 + 1, 10 ** 6 + 3)]
              + [random.Random(3).uniform(-50, 50) for _ in range(12)])


@pytest.mark.parametrize("x", SIN_POINTS + [-v for v in SIN_POINTS[:8]])
def test_sin_cos_within_one_ulp_of_60_digit_values(x):
    s, c = ref_sincos(x)
    assert ulps(F.sin(x), s) < 1.0, (x, F.sin(x), float(s))      # fdlibm: error < 1 ulp
    assert ulps(F.cos(x), c) < 1.0, (x, F.cos(x), float(c))
    assert F.sincos(x) == (F.sin(x), F.cos(x))


def test_exact_values():
    """Values with a known correctly rounded result: sin(pi/6) with pi/6 rounded is 0.5 to
    within 1 ulp of 0.5 (exact value 0.49999999999999994...), the identities at zero, atan(1)
    = pi/4 rounded, asin(1) = pi/2 rounded, atan2(1, -1) = 3 pi/4 rounded."""
    assert ulps(F.sin(math.pi / 6), ref_sincos(math.pi / 6)[0]) < 1.0
    assert abs(F.sin(math.pi / 6) - 0.5) <= math.ulp(0.5)
    assert F.cos(0.0) == 1.0 and F.sin(0.0) == 0.0 and F.atan(0.0) == 0.0 and F.asin(0.0) == 0.0
    assert F.atan(1.0) == math.pi / 4
    assert F.asin(1.0) == math.pi / 2 and F.asin(-1.0) == -math.pi / 2
    assert F.atan2(1.0, -1.0) == float(3 * _pi_dec() / 4)
    assert F.sin(math.pi) == float(ref_sincos(math.pi)[0])       # 1.2246467991473532e-16


@pytest.mark.parametrize("x", [1e-300, 1e-20, 1e-9, 0.01, 0.3, 0.4375, 0.5, 0.6875, 0.9, 1.0,
                               1.1875, 1.5, 2.4375, 3.0, 10.0, 1e3, 1e8, 1e20, 2.0 ** 66, 1e300])
def test_atan_within_one_ulp_of_60_digit_values(x):
    for v in (x, -x):
        assert ulps(F.atan(v), ref_atan(Decimal(v))) < 1.0, v


@pytest.mark.parametrize("x", [1e-300, 1e-9, 0.1, 0.25, 0.4999, 0.5, 0.6, 0.8, 0.97, 0.975,
                               0.98, 0.999, 0.999999, 1 - 2 ** -52])
def test_asin_within_one_ulp_of_60_digit_values(x):
    for v in (x, -x):
        assert ulps(F.asin(v), ref_asin(v)) < 1.0, v


@pytest.mark.parametrize("y,x", [(1.0, 2.0), (2.0, 1.0), (1.0, -2.0), (-1.0, -2.0), (-3.0, 0.5),
                                 (1e-10, -1.0), (1e-20, 1.0), (1.0, 1e-20), (0.3, -0.4),
                                 (-0.7, 0.7000001), (1e200, 1e-100), (5.0, -1e15)])
def test_atan2_within_one_ulp_of_60_digit_values(y, x):
    assert ulps(F.atan2(y, x), ref_atan2(y, x)) < 1.0, (y, x)


def test_rem_pio2_remainder_to_68_bits_and_quadrant_exact():
    """x - n pi/2 = y0 + y1: n mod 8 exact and y0 + y1 within 2^-68 of the exact remainder
    (relative). The double-double y0 + y1 carries about 70 bits of the remainder (measured
    2^-71 worst over 3000 points, both paths): y1 is the rounding error of y0 computed from
    terms that are exact to 2^-53 of themselves (Cody-Waite: the products fn * pio2_*t;
    Payne-Hanek: the sums fq[1..]), 2^-17 below y0's last bit, which is what the kernels
    __sin / __cos need (the tail enters their result at the 1-ulp level only)."""
    rng = random.Random(11)
    xs = [rng.uniform(0.8, 2e6) for _ in range(40)] + [10 ** rng.uniform(6.2, 308) for _ in range(40)]
    xs += [k * math.pi / 2 for k in (3, 1000, 10 ** 6)] + [math.ldexp(6381956970095103, 797)]
    for x in xs + [-v for v in xs[:10]]:
        n, y0, y1 = F.rem_pio2(x)
        with localcontext() as ctx:
            ctx.prec = 700
            half_pi = _pi_dec() / 2
            k = (Decimal(x) / half_pi).to_integral_value()
            r = Decimal(x) - k * half_pi
            assert (int(k) - n) % 8 == 0, x
            err = abs(Decimal(y0) + Decimal(y1) - r) / abs(r)
        assert err < Decimal(2) ** -68, (x, err)
        assert abs(y0) <= math.pi / 4 * (1 + 1e-15)


# ---------------------------------------------------------------- against the C library
def _max_ulps(f, g, xs):
    worst = 0.0
    for x in xs:
        a, b = f(x), g(x)
        if a != b:
            worst = max(worst, abs(a - b) / math.ulp(b))
    return worst


def test_sin_cos_within_one_ulp_of_libm_on_random_arguments():
    rng = np.random.default_rng(5)
    xs = np.concatenate([
        rng.uniform(-math.pi / 4, math.pi / 4, 4000),         # no reduction
        rng.uniform(-10, 10, 4000),                           # the bearing's angles
        rng.uniform(-3000, 3000, 4000),                       # n1 phi1 and harmonics of it
        rng.uniform(-1e6, 1e6, 4000),                         # long runs
        np.round(rng.uniform(-1e6, 1e6, 2000)) * (math.pi / 2),   # near multiples of pi/2
        rng.choice([-1, 1], 4000) * 10 ** rng.uniform(6, 308, 4000),   # Payne-Hanek
    ]).tolist()
    xs += [np.nextafter(v, np.inf) for v in xs[-6000:-4000]]
    assert _max_ulps(F.sin, math.sin, xs) <= 1.0
    assert _max_ulps(F.cos, math.cos, xs) <= 1.0
    assert all(F.sincos(x) == (F.sin(x), F.cos(x)) for x in xs[::7])


def test_atan_atan2_asin_within_one_ulp_of_libm_on_random_arguments():
    rng = np.random.default_rng(6)
    t = (rng.choice([-1, 1], 8000) * 10 ** rng.uniform(-12, 12, 8000)).tolist()
    assert _max_ulps(F.atan, math.atan, t + rng.uniform(-3, 3, 4000).tolist()) <= 1.0
    u = rng.uniform(-1, 1, 8000).tolist() + (1 - 10 ** rng.uniform(-16, -1, 2000)).tolist()
    assert _max_ulps(F.asin, math.asin, u) <= 1.0
    pairs = list(zip(t, rng.permutation(t).tolist())) + list(zip(rng.uniform(-1, 1, 4000).tolist(),
                                                                  rng.uniform(-1, 1, 4000).tolist()))
    worst = 0.0
    for y, x in pairs:
        a, b = F.atan2(y, x), math.atan2(y, x)
        if a != b:
            worst = max(worst, abs(a - b) / math.ulp(b))
    assert worst <= 1.0


# ---------------------------------------------------------------- special values
def test_special_values_as_fdlibm():
    inf, nan = math.inf, math.nan
    tiny = 5e-324
    for f in (F.sin, F.atan, F.asin):
        assert _bits(f(0.0)) == _bits(0.0) and _bits(f(-0.0)) == _bits(-0.0)   # signed zeros
        assert f(tiny) == tiny and f(-tiny) == -tiny and f(1e-310) == 1e-310    # subnormals
    assert F.cos(-0.0) == 1.0 and F.cos(tiny) == 1.0 and F.cos(1e-310) == 1.0
    for f in (F.sin, F.cos):
        assert math.isnan(f(inf)) and math.isnan(f(-inf)) and math.isnan(f(nan))
    assert all(math.isnan(v) for v in F.sincos(inf))
    assert F.atan(inf) == math.pi / 2 and F.atan(-inf) == -math.pi / 2 and math.isnan(F.atan(nan))
    assert math.isnan(F.asin(1.5)) and math.isnan(F.asin(-inf)) and math.isnan(F.asin(nan))
    vals = [0.0, -0.0, tiny, -tiny, 1.0, -1.0, 2.5, -2.5, inf, -inf, nan]
    special = (0.0, -0.0, inf, -inf, nan)
    for y in vals:
        for x in vals:
            if y not in special and x not in special and y == y and x == x:
                continue                                     # ordinary: 1 ulp, above
            a, b = F.atan2(y, x), math.atan2(y, x)           # C99 Annex F = fdlibm's table
            assert (math.isnan(a) and math.isnan(b)) or _bits(a) == _bits(b), (y, x, a, b)


# ---------------------------------------------------------------- algebraic helpers
def test_root8_inv_root8_hypot_against_exact_values():
    """root8 = sqrt(sqrt(sqrt x)): each correctly rounded sqrt halves the relative error it
    inherits, so the error is below (1/4 + 1/2 + 1) 2^-53 relative = 1.75 ulp at most;
    inv_root8 adds one rounded division: 2.25 ulp. hypot = sqrt(x^2 + y^2): the two squares and
    the sum carry 2^-52 relative, halved by sqrt, plus its own rounding: below 2 ulp."""
    rng = np.random.default_rng(8)
    worst = [0.0, 0.0, 0.0]
    with localcontext() as ctx:
        ctx.prec = 60
        for x in 10 ** rng.uniform(-30, 30, 300):
            r = Decimal(float(x)).sqrt().sqrt().sqrt()
            worst[0] = max(worst[0], ulps(F.root8(float(x)), r))
            worst[1] = max(worst[1], ulps(F.inv_root8(float(x)), 1 / r))
        for a, b in rng.standard_normal((300, 2)) * 10 ** rng.uniform(-5, 5, (300, 1)):
            exact = (Decimal(float(a)) ** 2 + Decimal(float(b)) ** 2).sqrt()
            worst[2] = max(worst[2], ulps(F.hypot(float(a), float(b)), exact))
    assert worst[0] < 1.75 and worst[1] < 2.25 and worst[2] < 2.0, worst
    assert F.root8(256.0) == 2.0 and F.inv_root8(2.0 ** -24) == 8.0        # exact cases
    assert F.hypot(3.0, 4.0) == 5.0 and F.hypot(0.0, 0.0) == 0.0


# ---------------------------------------------------------------- compiled code
_LIBM = re.compile(r"declare [^@]*@\"?((?:llvm\.)?(?:sin|cos|sincos|tan|asin|acos|atan|atan2|exp|exp2|"
                   r"expm1|log|log2|log10|log1p|pow|powi|hypot|sinh|cosh|tanh|cbrt|erf|erfc|"
                   r"tgamma|lgamma|fmod)(?:\.f64)?)\"?\(")


def test_compiled_code_calls_no_libm_transcendental():
    """The IR numba writes for a kernel using every function here declares no libm
    transcendental (sin, pow, atan2, ...; what the native build links) and carries no
    fast-math flag or fma (gearfmu.fmi.native.compile.strict_fp); the same check finds
    math.sin and a float power in a control kernel."""
    from numba import cfunc, types

    from gearfmu.fmi.native.compile import strict_fp

    def uses_fmath(x, y):
        s, c = F.sincos(x)
        return (s + c + F.sin(y) + F.cos(y) + F.atan2(y, x) + F.asin(0.5 * s) + F.atan(y)
                + F.inv_root8(abs(x) + 1.0) + F.root8(abs(y)) + F.hypot(x, y))

    def uses_libm(x, y):
        return math.sin(x) + abs(y) ** 0.3

    sig = types.float64(types.float64, types.float64)
    ir = strict_fp(cfunc(sig, cache=False)(uses_fmath)._library.get_llvm_str())
    assert _LIBM.findall(ir) == []
    control = cfunc(sig, cache=False)(uses_libm)._library.get_llvm_str()
    assert {"llvm.sin.f64", "llvm.pow.f64"} <= set(_LIBM.findall(control))
    with pytest.raises(ValueError, match="not strict IEEE"):
        strict_fp(ir.replace("fadd double", "fadd contract double", 1))
