r"""Dense LU with partial pivoting, real and complex, for the Radau IIA Newton systems.

No LAPACK: these kernels are compiled into the native FMU binaries, which link only libc and
libm, and they must give the same bits on every platform (only ``+ - * /``, no libm call;
the complex pivot is chosen by ``|re| + |im|`` as in Hairer's DECC, so no ``hypot``).
Complex matrices are held as two real arrays (``Er``, ``Ei``).

The Newton matrices of RADAU5 are ``gamma/h I - J`` (real) and ``(alpha + i beta)/h I - J``
(complex). For the mechanical models ``y = (x, v)`` and ``J = [[0, I], [Jx, Jv]]`` (rows
0..m-1 are exactly ``x' = v``, :func:`gearfmu.physics.jacobian.second_order`). Then
``(f I - J) (dx, dv) = (r1, r2)`` reduces to one system of half the size (the second-order
structure of RADAU5's ``M1 = N/2`` option, HW II sec. IV.8 "Structure of the Jacobian"):

.. math:: (f I - J_v - J_x / f)\, dv = r_2 + J_x r_1 / f, \qquad dx = (r_1 + dv) / f,

eight times cheaper to factor (the complete train: 170 instead of 340 unknowns).
"""
from __future__ import annotations

from gearfmu._jit import jit


@jit
def _pivot(Er, Ei, cplx, k, m, ip):
    """Partial pivoting of column k: the row at or below k of the largest ``|Er|`` (real
    matrix, ``cplx`` False) or ``|Er| + |Ei|`` (complex ``Er + i Ei``) goes to row k, its
    index to ``ip[k]``; True when that column is zero there (singular)."""
    piv = k
    amax = abs(Er[k, k])
    if cplx:
        amax += abs(Ei[k, k])
    for i in range(k + 1, m):
        a = abs(Er[i, k])
        if cplx:
            a += abs(Ei[i, k])
        if a > amax:
            amax = a
            piv = i
    ip[k] = piv
    if amax == 0.0:
        return True
    if piv != k:
        for c in range(m):
            tmp = Er[k, c]
            Er[k, c] = Er[piv, c]
            Er[piv, c] = tmp
        if cplx:
            for c in range(m):
                tmp = Ei[k, c]
                Ei[k, c] = Ei[piv, c]
                Ei[piv, c] = tmp
    return False


@jit
def _permute(b, m, ip):
    """The row interchanges ``ip`` of an LU factorisation applied to ``b`` in place."""
    for k in range(m):
        q = ip[k]
        if q != k:
            tmp = b[k]
            b[k] = b[q]
            b[q] = tmp


@jit
def lu_real(E, m, ip):
    """In-place LU of E[:m, :m] (Doolittle, row pivoting); returns 0, or k + 1 when the
    pivot of column k is zero (singular)."""
    for k in range(m):
        if _pivot(E, E, False, k, m, ip):
            return k + 1
        inv = 1.0 / E[k, k]
        for i in range(k + 1, m):
            lik = E[i, k] * inv
            E[i, k] = lik
            if lik != 0.0:
                for c in range(k + 1, m):
                    E[i, c] -= lik * E[k, c]
    return 0


@jit
def lu_solve_real(E, m, ip, b):
    """Solve (LU) x = b in place for the factors of :func:`lu_real`."""
    _permute(b, m, ip)
    # forward substitution by columns: b[i] -= E[i, k] b[k] for k = 0, 1, ... in the order of
    # the row-wise sum (the same bits), the rows' updates independent (no latency chain)
    for k in range(m - 1):
        bk = b[k]
        for i in range(k + 1, m):
            b[i] -= E[i, k] * bk
    for i in range(m - 1, -1, -1):
        acc = b[i]
        for k in range(i + 1, m):
            acc -= E[i, k] * b[k]
        b[i] = acc / E[i, i]


@jit
def lu_complex(Er, Ei, m, ip):
    """In-place LU of the complex matrix Er + i Ei (pivot by |re| + |im|)."""
    for k in range(m):
        if _pivot(Er, Ei, True, k, m, ip):
            return k + 1
        pr = Er[k, k]
        pi = Ei[k, k]
        d = pr * pr + pi * pi
        ir = pr / d
        ii = -pi / d
        for i in range(k + 1, m):
            ar = Er[i, k]
            ai = Ei[i, k]
            lr = ar * ir - ai * ii
            li = ar * ii + ai * ir
            Er[i, k] = lr
            Ei[i, k] = li
            if lr != 0.0 or li != 0.0:
                for c in range(k + 1, m):
                    ur = Er[k, c]
                    ui = Ei[k, c]
                    Er[i, c] -= lr * ur - li * ui
                    Ei[i, c] -= lr * ui + li * ur
    return 0


@jit
def lu_solve_complex(Er, Ei, m, ip, br, bi):
    _permute(br, m, ip)
    _permute(bi, m, ip)
    for k in range(m - 1):          # by columns, as lu_solve_real (the same bits)
        bkr = br[k]
        bki = bi[k]
        for i in range(k + 1, m):
            lr = Er[i, k]
            li = Ei[i, k]
            br[i] -= lr * bkr - li * bki
            bi[i] -= lr * bki + li * bkr
    for i in range(m - 1, -1, -1):
        accr = br[i]
        acci = bi[i]
        for k in range(i + 1, m):
            ur = Er[i, k]
            ui = Ei[i, k]
            accr -= ur * br[k] - ui * bi[k]
            acci -= ur * bi[k] + ui * br[k]
        pr = Er[i, i]
        pi = Ei[i, i]
        d = pr * pr + pi * pi
        br[i] = (accr * pr + acci * pi) / d
        bi[i] = (acci * pr - accr * pi) / d


@jit
def _shifted(J, n, so, fac, inv, E):
    """``E = fac I - J`` (so False: n x n) or its second-order reduction
    ``fac I - Jv - Jx inv`` (so True: n/2 x n/2, ``inv = 1 / fac``, or the real part of
    ``1 / fac`` for the complex shift); returns the order m of ``E``."""
    if so:
        m = n // 2
        for i in range(m):
            for k in range(m):
                E[i, k] = -J[m + i, m + k] - J[m + i, k] * inv
            E[i, i] += fac
    else:
        m = n
        for i in range(m):
            for k in range(m):
                E[i, k] = -J[i, k]
            E[i, i] += fac
    return m


@jit
def decomp_real(J, n, so, fac, E, ip):
    """Factor ``fac I - J`` (so False: n x n) or its second-order reduction
    ``fac I - Jv - Jx / fac`` (so True: n/2 x n/2). Returns the :func:`lu_real` status."""
    m = _shifted(J, n, so, fac, 1.0 / fac, E)
    return lu_real(E, m, ip)


@jit
def decomp_complex(J, n, so, fr, fi, Er, Ei, ip):
    """Factor ``(fr + i fi) I - J`` or its second-order reduction (as :func:`decomp_real`):
    the real part as the real shift ``fr`` with ``Re 1 / (fr + i fi)``, the imaginary part
    ``fi I - Jx Im 1 / (fr + i fi)``."""
    d = fr * fr + fi * fi
    ir = fr / d                      # 1 / (fr + i fi)
    ii = -fi / d
    m = _shifted(J, n, so, fr, ir, Er)
    for i in range(m):
        for k in range(m):
            Ei[i, k] = -J[m + i, k] * ii if so else 0.0
        Ei[i, i] += fi
    return lu_complex(Er, Ei, m, ip)


@jit
def solve_real(E, ip, J, n, so, fac, r, w):
    """Solve ``(fac I - J) x = r`` in place with the factors of :func:`decomp_real`
    (``w``: work vector of length >= n/2)."""
    if not so:
        lu_solve_real(E, n, ip, r)
        return
    m = n // 2
    inv = 1.0 / fac
    for i in range(m):
        w[i] = 0.0
    for k in range(m):              # Jx r by columns (each row's sum in the same order)
        rk = r[k]
        for i in range(m):
            w[i] += J[m + i, k] * rk
    for i in range(m):
        w[i] = r[m + i] + w[i] * inv
    lu_solve_real(E, m, ip, w)
    for i in range(m):
        r[i] = (r[i] + w[i]) * inv
        r[m + i] = w[i]


@jit
def solve_complex(Er, Ei, ip, J, n, so, fr, fi, rr, ri, wr, wi):
    """Solve ``((fr + i fi) I - J) x = rr + i ri`` in place (factors of :func:`decomp_complex`)."""
    if not so:
        lu_solve_complex(Er, Ei, n, ip, rr, ri)
        return
    m = n // 2
    d = fr * fr + fi * fi
    ir = fr / d
    ii = -fi / d
    for i in range(m):
        wr[i] = 0.0
        wi[i] = 0.0
    for k in range(m):              # Jx (rr, ri) by columns (as solve_real)
        rrk = rr[k]
        rik = ri[k]
        for i in range(m):
            jx = J[m + i, k]
            wr[i] += jx * rrk
            wi[i] += jx * rik
    for i in range(m):
        ar = wr[i]
        ai = wi[i]
        wr[i] = rr[m + i] + ar * ir - ai * ii
        wi[i] = ri[m + i] + ar * ii + ai * ir
    lu_solve_complex(Er, Ei, m, ip, wr, wi)
    for i in range(m):
        sr = rr[i] + wr[i]
        si = ri[i] + wi[i]
        rr[i] = sr * ir - si * ii
        ri[i] = sr * ii + si * ir
        rr[m + i] = wr[i]
        ri[m + i] = wi[i]
