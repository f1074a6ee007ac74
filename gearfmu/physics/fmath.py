r"""Portable elementary functions for the numba kernels (docs/physics.md section 8).

Why: the kernels that reach the FMUs must give the same bits on every platform and in the
JIT. IEEE 754 makes ``+ - * /`` and ``sqrt`` correctly rounded everywhere, but not ``sin``,
``cos``, ``atan2``, ``pow``...: each C library (glibc, msvcrt, and glibc's own FMA and
non-FMA code paths) rounds some of them differently in the last bit, and the rattling gear
pair amplifies one bit to 1e-5 after 1000 mesh periods. These functions use only IEEE
operations, exact operations (fabs, comparisons, conversions of integral values, bit
manipulation of the representation) and constants given bit for bit, so their results are
the same wherever the same machine code or the same IR runs, and no libm symbol is left in
a compiled FMU.

What: :func:`sin`, :func:`cos`, :func:`sincos`, :func:`atan`, :func:`atan2`, :func:`asin`,
ported from fdlibm as distributed in musl (``src/math/__rem_pio2.c``,
``__rem_pio2_large.c``, ``__sin.c``, ``__cos.c``, ``sin.c``, ``cos.c``, ``sincos.c``,
``atan.c``, ``atan2.c``, ``asin.c``; origin FreeBSD msun, Sun Microsystems 1993). Their
documented accuracy is below 1 ulp; the argument reduction of sin/cos is exact for every
finite double: Cody-Waite with pi/2 in three 33-bit parts for |x| < 2^20 pi/2, Payne-Hanek
with 1584 bits of 2/pi above (the rotation angle grows without bound in long runs).
:func:`hypot` is ``sqrt(x*x + y*y)``: its callers pass normalised quantities (eccentricity
ratios, velocities in clearance units per time unit, magnitudes near 1) where the squares
can neither overflow nor underflow; it is below 2 ulp from the exact value for such
arguments, not bit for bit libm's hypot. :func:`inv_root8` is ``x**(-1/8)`` for the
DOP853 step-size controller, as 1 / sqrt(sqrt(sqrt(x))) (three correctly rounded roots and
a division: below 2.25 ulp), :func:`root8` the same without the reciprocal (below 1.75 ulp).

Not changed: the special values follow fdlibm (sin(+-inf) = nan, sin(-0) = -0, atan2's
signed zeros and infinities, asin(|x| > 1) = nan); floating-point exceptions (inexact,
invalid flags) are not raised the way fdlibm does (nothing here reads them).

The fdlibm notice, kept as its licence asks (musl's own code is MIT licensed; these files are
the Sun-copyrighted ones)::

    ====================================================
    Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.

    Developed at SunSoft, a Sun Microsystems, Inc. business.
    Permission to use, copy, modify, and distribute this
    software is freely granted, provided that this notice
    is preserved.
    ====================================================

    (e_rem_pio2.c: optimized by Bruce D. Evans.)
"""
from __future__ import annotations

import math
import struct

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from gearfmu._jit import jit

__all__ = ["sin", "cos", "sincos", "atan", "atan2", "asin", "hypot", "root8", "inv_root8", "ipow",
           "rem_pio2"]


def _w(hi: int, lo: int) -> float:
    """The double whose IEEE 754 representation has high word `hi`, low word `lo` (the hex
    values fdlibm gives for every constant)."""
    return struct.unpack("<d", struct.pack("<Q", (hi << 32) | lo))[0]


# ---- bit access: LLVM bitcasts, no memory, no library call ------------------------------
@intrinsic
def _bits(typingctx, x):
    """The 64 bits of the double `x` as a signed int64 (bit 63 = sign)."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx, i):
    """The double whose 64 bits are the int64 `i`."""
    if i != types.int64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@jit(inline="always")
def _high(x):
    """fdlibm's GET_HIGH_WORD: the signed high 32 bits (sign, exponent, top of mantissa)."""
    return _bits(x) >> 32


@jit(inline="always")
def _low(x):
    return _bits(x) & 0xFFFFFFFF


@jit(inline="always")
def _scalbn(x, n):
    """x * 2**n, exact (n in the normal range of the callers: |n| < 1000)."""
    return x * _from_bits((n + 1023) << 52)


# ---- argument reduction: __rem_pio2 -----------------------------------------------------
_TOINT = 1.5 / 2.220446049250313e-16          # 0x1.8p52: x + TOINT - TOINT rounds to integer
_INVPIO2 = _w(0x3FE45F30, 0x6DC9C883)          # 53 bits of 2/pi
_PIO2_1 = _w(0x3FF921FB, 0x54400000)           # first 33 bits of pi/2
_PIO2_1T = _w(0x3DD0B461, 0x1A626331)          # pi/2 - PIO2_1
_PIO2_2 = _w(0x3DD0B461, 0x1A600000)           # second 33 bits of pi/2
_PIO2_2T = _w(0x3BA3198A, 0x2E037073)          # pi/2 - (PIO2_1 + PIO2_2)
_PIO2_3 = _w(0x3BA3198A, 0x2E000000)           # third 33 bits of pi/2
_PIO2_3T = _w(0x397B839A, 0x252049C1)          # pi/2 - (PIO2_1 + PIO2_2 + PIO2_3)
_TWO24 = 16777216.0
_TWON24 = 1.0 / 16777216.0

#: 2/pi in 24-bit chunks: IPIO2[i] is bits 24 i .. 24 i + 23 after the binary point
#: (1584 bits: enough for every double; tests/test_fmath.py recomputes them from pi)
IPIO2 = np.array([
    0xA2F983, 0x6E4E44, 0x1529FC, 0x2757D1, 0xF534DD, 0xC0DB62,
    0x95993C, 0x439041, 0xFE5163, 0xABDEBB, 0xC561B7, 0x246E3A,
    0x424DD2, 0xE00649, 0x2EEA09, 0xD1921C, 0xFE1DEB, 0x1CB129,
    0xA73EE8, 0x8235F5, 0x2EBB44, 0x84E99C, 0x7026B4, 0x5F7E41,
    0x3991D6, 0x398353, 0x39F49C, 0x845F8B, 0xBDF928, 0x3B1FF8,
    0x97FFDE, 0x05980F, 0xEF2F11, 0x8B5A0A, 0x6D1F6D, 0x367ECF,
    0x27CB09, 0xB74F46, 0x3F669E, 0x5FEA2D, 0x7527BA, 0xC7EBE5,
    0xF17B3D, 0x0739F7, 0x8A5292, 0xEA6BFB, 0x5FB11F, 0x8D5D08,
    0x560330, 0x46FC7B, 0x6BABF0, 0xCFBC20, 0x9AF436, 0x1DA9E3,
    0x91615E, 0xE61B08, 0x659985, 0x5F14A0, 0x68408D, 0xFFD880,
    0x4D7327, 0x310606, 0x1556CA, 0x73A8C9, 0x60E27B, 0xC08C6B,
], dtype=np.float64)

#: pi/2 cut into 24-bit chunks (each exact in a double)
PIO2 = np.array([_w(0x3FF921FB, 0x40000000), _w(0x3E74442D, 0x00000000),
                 _w(0x3CF84698, 0x80000000), _w(0x3B78CC51, 0x60000000),
                 _w(0x39F01B83, 0x80000000), _w(0x387A2520, 0x40000000),
                 _w(0x36E38222, 0x80000000), _w(0x3569F31D, 0x00000000)])


@jit
def _rem_pio2_large(x0, x1, x2, nx, e0):
    """Payne-Hanek reduction (fdlibm k_rem_pio2.c, double precision: jk = jp = 4) of the
    positive x = (x0 + x1 2^-24 + x2 2^-48) 2^e0, x_i 24-bit integers: returns
    (n mod 8, y0, y1) with x - n pi/2 = y0 + y1, |y0 + y1| <= pi/4."""
    jk = 4
    jp = 4
    buf = np.empty(63)                           # two allocations: the arrays are views
    f = buf[0:20]
    q = buf[20:40]
    fq = buf[40:60]
    tx = buf[60:63]
    tx[0] = x0
    tx[1] = x1
    tx[2] = x2
    iq = np.empty(20, dtype=np.int64)
    jx = nx - 1
    jv = (e0 - 3) // 24
    if jv < 0:
        jv = 0
    q0 = e0 - 24 * (jv + 1)
    j = jv - jx
    for i in range(jx + jk + 1):                 # f[0..jx+jk] = IPIO2[jv-jx .. jv+jk]
        f[i] = 0.0 if j < 0 else IPIO2[j]
        j += 1
    for i in range(jk + 1):                      # q[i] = sum_j x_j f[jx+i-j]
        fw = 0.0
        for j in range(jx + 1):
            fw += tx[j] * f[jx + i - j]
        q[i] = fw
    jz = jk
    n = 0
    ih = 0
    z = 0.0
    while True:
        # distill q[] into iq[] reversingly
        i = 0
        j = jz
        z = q[jz]
        while j > 0:
            fw = float(int(_TWON24 * z))
            iq[i] = int(z - _TWO24 * fw)
            z = q[j - 1] + fw
            i += 1
            j -= 1
        # n: the integer part mod 8
        z = _scalbn(z, q0)
        z -= 8.0 * float(int(z * 0.125))        # z >= 0: truncation is floor
        n = int(z)
        z -= float(n)
        ih = 0
        if q0 > 0:                               # iq[jz-1] holds bits of n
            i = iq[jz - 1] >> (24 - q0)
            n += i
            iq[jz - 1] -= i << (24 - q0)
            ih = iq[jz - 1] >> (23 - q0)
        elif q0 == 0:
            ih = iq[jz - 1] >> 23
        elif z >= 0.5:
            ih = 2
        if ih > 0:                               # fraction >= 0.5: take 1 - fraction
            n += 1
            carry = 0
            for i in range(jz):
                j = iq[i]
                if carry == 0:
                    if j != 0:
                        carry = 1
                        iq[i] = 0x1000000 - j
                else:
                    iq[i] = 0xFFFFFF - j
            if q0 == 1:
                iq[jz - 1] &= 0x7FFFFF
            elif q0 == 2:
                iq[jz - 1] &= 0x3FFFFF
            if ih == 2:
                z = 1.0 - z
                if carry != 0:
                    z -= _scalbn(1.0, q0)
        # cancellation: more terms of 2/pi needed
        if z == 0.0:
            j = 0
            for i in range(jz - 1, jk - 1, -1):
                j |= iq[i]
            if j == 0:
                k = 1
                while iq[jk - k] == 0:
                    k += 1
                for i in range(jz + 1, jz + k + 1):
                    f[jx + i] = IPIO2[jv + i]
                    fw = 0.0
                    for j in range(jx + 1):
                        fw += tx[j] * f[jx + i - j]
                    q[i] = fw
                jz += k
                continue
        break
    # chop off zero terms, or break z into 24-bit chunks
    if z == 0.0:
        jz -= 1
        q0 -= 24
        while iq[jz] == 0:
            jz -= 1
            q0 -= 24
    else:
        z = _scalbn(z, -q0)
        if z >= _TWO24:
            fw = float(int(_TWON24 * z))
            iq[jz] = int(z - _TWO24 * fw)
            jz += 1
            q0 += 24
            iq[jz] = int(fw)
        else:
            iq[jz] = int(z)
    # the integer chunks as doubles, then times pi/2
    fw = _scalbn(1.0, q0)
    for i in range(jz, -1, -1):
        q[i] = fw * float(iq[i])
        fw *= _TWON24
    for i in range(jz, -1, -1):
        fw = 0.0
        k = 0
        while k <= jp and k <= jz - i:
            fw += PIO2[k] * q[i + k]
            k += 1
        fq[jz - i] = fw
    fw = 0.0
    for i in range(jz, -1, -1):
        fw += fq[i]
    y0 = fw if ih == 0 else -fw
    fw = fq[0] - fw
    for i in range(1, jz + 1):
        fw += fq[i]
    y1 = fw if ih == 0 else -fw
    return n & 7, y0, y1


@jit
def rem_pio2(x):
    """(n, y0, y1) with x - n pi/2 = y0 + y1 (y1 the tail), |y0| <= ~pi/4, for every finite
    double (fdlibm e_rem_pio2.c); inf / nan give y0 = y1 = nan. n is exact modulo 8 for
    |x| >= 2^20 pi/2 and exact below."""
    b = _bits(x)
    hx = b >> 32
    ix = hx & 0x7FFFFFFF
    if ix < 0x413921FB:                          # |x| ~< 2^20 pi/2: Cody-Waite
        fn = x * _INVPIO2 + _TOINT
        fn = fn - _TOINT
        n = int(fn)
        r = x - fn * _PIO2_1
        w = fn * _PIO2_1T                        # 1st round, good to 85 bits
        ex = ix >> 20
        y0 = r - w
        i = ex - ((_bits(y0) >> 52) & 0x7FF)
        if i > 16:                               # 2nd round, good to 118 bits
            t = r
            w = fn * _PIO2_2
            r = t - w
            w = fn * _PIO2_2T - ((t - r) - w)
            y0 = r - w
            i = ex - ((_bits(y0) >> 52) & 0x7FF)
            if i > 49:                           # 3rd round, good to 151 bits: all cases
                t = r
                w = fn * _PIO2_3
                r = t - w
                w = fn * _PIO2_3T - ((t - r) - w)
                y0 = r - w
        y1 = (r - y0) - w
        return n, y0, y1
    if ix >= 0x7FF00000:                         # inf or nan
        return 0, x - x, x - x
    # |x| split into three 24-bit integers times 2^e0, e0 = ilogb(x) - 23
    e0 = (ix >> 20) - 1046
    z = _from_bits((b & 0x7FFFFFFFFFFFFFFF) - (e0 << 52))
    x0 = float(int(z))
    z = (z - x0) * _TWO24
    x1 = float(int(z))
    x2 = (z - x1) * _TWO24
    nx = 3
    if x2 == 0.0:
        nx = 2
        if x1 == 0.0:
            nx = 1
    n, y0, y1 = _rem_pio2_large(x0, x1, x2, nx, e0)
    if hx < 0:
        return -n, -y0, -y1
    return n, y0, y1


# ---- kernels on [-pi/4, pi/4]: __sin, __cos ---------------------------------------------
_S1 = _w(0xBFC55555, 0x55555549)
_S2 = _w(0x3F811111, 0x1110F8A6)
_S3 = _w(0xBF2A01A0, 0x19C161D5)
_S4 = _w(0x3EC71DE3, 0x57B1FE7D)
_S5 = _w(0xBE5AE5E6, 0x8A2B9CEB)
_S6 = _w(0x3DE5D93A, 0x5ACFD57C)
_C1 = _w(0x3FA55555, 0x5555554C)
_C2 = _w(0xBF56C16C, 0x16C15177)
_C3 = _w(0x3EFA01A0, 0x19CB1590)
_C4 = _w(0xBE927E4F, 0x809C52AD)
_C5 = _w(0x3E21EE9E, 0xBDB4B1C4)
_C6 = _w(0xBDA8FAE9, 0xBE8838D4)


@jit(inline="always")
def _ksin(x, y):
    """sin(x + y) for |x + y| <= ~pi/4, y the tail of x (degree-13 odd polynomial, Remez
    error below 2^-58)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@jit(inline="always")
def _ksin0(x):
    """sin(x) for |x| <= ~pi/4 (no tail)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x + v * (_S1 + z * r)


@jit(inline="always")
def _kcos(x, y):
    """cos(x + y) for |x + y| <= ~pi/4 (degree-14 even polynomial, error below 2^-58)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@jit(inline="always")
def _sin_quadrant(x, ix, shift):
    """``sin(x + shift pi/2)`` for ``|x| > pi/4`` (``ix``: the high word of ``|x|``), fdlibm's
    path through the argument reduction: with ``x = n pi/2 + y``, the kernel of quadrant
    ``(n + shift) mod 4``; ``shift = 1`` is cos (s_cos.c's table is s_sin.c's shifted by
    one). nan for inf and nan."""
    if ix >= 0x7FF00000:
        return x - x
    n, y0, y1 = rem_pio2(x)
    n = (n + shift) & 3
    if n == 0:
        return _ksin(y0, y1)
    if n == 1:
        return _kcos(y0, y1)
    if n == 2:
        return -_ksin(y0, y1)
    return -_kcos(y0, y1)


@jit
def sin(x):
    """sin(x), fdlibm s_sin.c: error below 1 ulp for every double."""
    ix = _high(x) & 0x7FFFFFFF
    if ix <= 0x3FE921FB:                         # |x| ~<= pi/4
        if ix < 0x3E500000:                      # |x| < 2^-26: sin x = x to the last bit
            return x
        return _ksin0(x)
    return _sin_quadrant(x, ix, 0)


@jit
def cos(x):
    """cos(x), fdlibm s_cos.c: error below 1 ulp for every double."""
    ix = _high(x) & 0x7FFFFFFF
    if ix <= 0x3FE921FB:
        if ix < 0x3E46A09E:                      # |x| < 2^-27 sqrt(2): cos x = 1 rounded
            return 1.0
        return _kcos(x, 0.0)
    return _sin_quadrant(x, ix, 1)


@jit
def sincos(x):
    """(sin x, cos x) with one argument reduction (musl sincos.c); each equals
    :func:`sin` / :func:`cos` bit for bit."""
    ix = _high(x) & 0x7FFFFFFF
    if ix <= 0x3FE921FB:                         # the thresholds of sin and cos
        s = x if ix < 0x3E500000 else _ksin0(x)
        c = 1.0 if ix < 0x3E46A09E else _kcos(x, 0.0)
        return s, c
    if ix >= 0x7FF00000:
        return x - x, x - x
    n, y0, y1 = rem_pio2(x)
    s = _ksin(y0, y1)
    c = _kcos(y0, y1)
    n &= 3
    if n == 0:
        return s, c
    if n == 1:
        return c, -s
    if n == 2:
        return -s, -c
    return -c, s


# ---- atan, atan2 ------------------------------------------------------------------------
_ATANHI = (_w(0x3FDDAC67, 0x0561BB4F), _w(0x3FE921FB, 0x54442D18),
           _w(0x3FEF730B, 0xD281F69B), _w(0x3FF921FB, 0x54442D18))   # atan(0.5, 1, 1.5, inf)
_ATANLO = (_w(0x3C7A2B7F, 0x222F65E2), _w(0x3C81A626, 0x33145C07),
           _w(0x3C700788, 0x7AF0CBBD), _w(0x3C91A626, 0x33145C07))
_AT0 = _w(0x3FD55555, 0x5555550D)
_AT1 = _w(0xBFC99999, 0x9998EBC4)
_AT2 = _w(0x3FC24924, 0x920083FF)
_AT3 = _w(0xBFBC71C6, 0xFE231671)
_AT4 = _w(0x3FB745CD, 0xC54C206E)
_AT5 = _w(0xBFB3B0F2, 0xAF749A6D)
_AT6 = _w(0x3FB10D66, 0xA0D03D51)
_AT7 = _w(0xBFADDE2D, 0x52DEFD9A)
_AT8 = _w(0x3FA97B4B, 0x24760DEB)
_AT9 = _w(0xBFA2B444, 0x2C6A6C2F)
_AT10 = _w(0x3F90AD3A, 0xE322DA11)
_ATANHI_0, _ATANHI_1, _ATANHI_2, _ATANHI_3 = _ATANHI
_ATANLO_0, _ATANLO_1, _ATANLO_2, _ATANLO_3 = _ATANLO


@jit
def atan(x):
    """atan(x), fdlibm s_atan.c: error below 1 ulp."""
    hx = _high(x)
    ix = hx & 0x7FFFFFFF
    if ix >= 0x44100000:                         # |x| >= 2^66 or nan
        if x != x:
            return x + x
        if hx > 0:
            return _ATANHI_3 + _ATANLO_3
        return -_ATANHI_3 - _ATANLO_3
    ident = -1
    if ix < 0x3FDC0000:                          # |x| < 0.4375
        if ix < 0x3E400000:                      # |x| < 2^-27
            return x
    else:
        x = abs(x)
        if ix < 0x3FF30000:                      # |x| < 1.1875
            if ix < 0x3FE60000:                  # 7/16 <= |x| < 11/16
                ident = 0
                x = (2.0 * x - 1.0) / (2.0 + x)
            else:                                # 11/16 <= |x| < 19/16
                ident = 1
                x = (x - 1.0) / (x + 1.0)
        elif ix < 0x40038000:                    # |x| < 2.4375
            ident = 2
            x = (x - 1.5) / (1.0 + 1.5 * x)
        else:                                    # 2.4375 <= |x| < 2^66
            ident = 3
            x = -1.0 / x
    z = x * x
    w = z * z
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    if ident < 0:
        return x - x * (s1 + s2)
    if ident == 0:
        hi, lo = _ATANHI_0, _ATANLO_0
    elif ident == 1:
        hi, lo = _ATANHI_1, _ATANLO_1
    elif ident == 2:
        hi, lo = _ATANHI_2, _ATANLO_2
    else:
        hi, lo = _ATANHI_3, _ATANLO_3
    z = hi - (x * (s1 + s2) - lo - x)
    return -z if hx < 0 else z


_PI_O_4 = _w(0x3FE921FB, 0x54442D18)
_PI_O_2 = _w(0x3FF921FB, 0x54442D18)
_PI = _w(0x400921FB, 0x54442D18)
_PI_LO = _w(0x3CA1A626, 0x33145C07)


@jit
def atan2(y, x):
    """atan2(y, x), fdlibm e_atan2.c (its special cases for zeros, infinities, nan)."""
    if x != x or y != y:
        return x + y
    if x == 1.0:
        return atan(y)
    hx = _high(x)
    hy = _high(y)
    ix = hx & 0x7FFFFFFF
    iy = hy & 0x7FFFFFFF
    m = (1 if hy < 0 else 0) | (2 if hx < 0 else 0)      # 2 sign(x) + sign(y)
    if y == 0.0:
        if m <= 1:
            return y                             # atan(+-0, +anything) = +-0
        return _PI if m == 2 else -_PI           # atan(+-0, -anything) = +-pi
    if x == 0.0:
        return -_PI_O_2 if hy < 0 else _PI_O_2
    if ix == 0x7FF00000:                         # x infinite
        if iy == 0x7FF00000:
            if m == 0:
                return _PI_O_4
            if m == 1:
                return -_PI_O_4
            if m == 2:
                return 3.0 * _PI_O_4
            return -3.0 * _PI_O_4
        if m == 0:
            return 0.0
        if m == 1:
            return -0.0
        return _PI if m == 2 else -_PI
    if iy == 0x7FF00000:
        return -_PI_O_2 if hy < 0 else _PI_O_2
    k = (iy - ix) >> 20
    if k > 60:                                   # |y/x| > 2^60
        z = _PI_O_2 + 0.5 * _PI_LO
        m &= 1
    elif hx < 0 and k < -60:                     # 0 > |y|/x > -2^-60
        z = 0.0
    else:
        z = atan(abs(y / x))
    if m == 0:
        return z
    if m == 1:
        return -z
    if m == 2:
        return _PI - (z - _PI_LO)
    return (z - _PI_LO) - _PI


# ---- asin ---------------------------------------------------------------------------------
_PIO2_HI = _w(0x3FF921FB, 0x54442D18)
_PIO2_LO = _w(0x3C91A626, 0x33145C07)
_PIO4_HI = _w(0x3FE921FB, 0x54442D18)
_PS0 = _w(0x3FC55555, 0x55555555)
_PS1 = _w(0xBFD4D612, 0x03EB6F7D)
_PS2 = _w(0x3FC9C155, 0x0E884455)
_PS3 = _w(0xBFA48228, 0xB5688F3B)
_PS4 = _w(0x3F49EFE0, 0x7501B288)
_PS5 = _w(0x3F023DE1, 0x0DFDF709)
_QS1 = _w(0xC0033A27, 0x1C8A2D4B)
_QS2 = _w(0x40002AE5, 0x9C598AC8)
_QS3 = _w(0xBFE6066C, 0x1B8D0159)
_QS4 = _w(0x3FB3B8C5, 0xB12E9282)


@jit(inline="always")
def _asin_r(t):
    """R(t) = p(t) / q(t), the rational approximation of (asin(x) - x) / x^3, t = x^2
    (Remez error below 2^-58.75); returned as (p, q)."""
    p = t * (_PS0 + t * (_PS1 + t * (_PS2 + t * (_PS3 + t * (_PS4 + t * _PS5)))))
    q = 1.0 + t * (_QS1 + t * (_QS2 + t * (_QS3 + t * _QS4)))
    return p, q


@jit
def asin(x):
    """asin(x), fdlibm e_asin.c: error below 1 ulp; nan for |x| > 1."""
    hx = _high(x)
    ix = hx & 0x7FFFFFFF
    if ix >= 0x3FF00000:                         # |x| >= 1 or nan
        if abs(x) == 1.0:
            return x * _PIO2_HI + x * _PIO2_LO
        return x if x != x else np.nan          # asin(|x| > 1) is nan
    if ix < 0x3FE00000:                          # |x| < 0.5
        if ix < 0x3E500000:                      # |x| < 2^-26
            return x
        t = x * x
        p, q = _asin_r(t)
        return x + x * (p / q)
    w = 1.0 - abs(x)                             # 0.5 <= |x| < 1
    t = w * 0.5
    p, q = _asin_r(t)
    s = math.sqrt(t)
    if ix >= 0x3FEF3333:                         # |x| > 0.975
        w = p / q
        t = _PIO2_HI - (2.0 * (s + s * w) - _PIO2_LO)
    else:
        w = _from_bits(_bits(s) & -4294967296)   # s with its low word cleared
        c = (t - w * w) / (s + w)
        r = p / q
        p = 2.0 * s * r - (_PIO2_LO - 2.0 * c)
        q = _PIO4_HI - 2.0 * w
        t = _PIO4_HI - (p - q)
    return t if hx > 0 else -t


# ---- algebraic helpers --------------------------------------------------------------------
@jit(inline="always")
def hypot(x, y):
    """sqrt(x^2 + y^2) with IEEE operations only. For the kernels' normalised arguments
    (|x|, |y| between 1e-150 and 1e150) the squares neither overflow nor underflow and the
    result is below 2 ulp from the exact one; not a general replacement of libm's hypot."""
    return math.sqrt(x * x + y * y)


@jit(inline="always")
def root8(x):
    """x^(1/8) as sqrt(sqrt(sqrt(x))), x >= 0: three correctly rounded square roots."""
    return math.sqrt(math.sqrt(math.sqrt(x)))


@jit(inline="always")
def inv_root8(x):
    """x^(-1/8) for x > 0 (the DOP853 controller's err^(-1/8)): 1 / root8(x)."""
    return 1.0 / math.sqrt(math.sqrt(math.sqrt(x)))


@jit
def ipow(x, k):
    """x^k for an integer k >= 0 by k multiplications (the same bits everywhere; k = 0: 1)."""
    r = 1.0
    for _ in range(k):
        r *= x
    return r
