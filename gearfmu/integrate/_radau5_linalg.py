r"""LU factorisations, real and complex, for the Radau IIA Newton systems: dense with partial
pivoting, or sparse in a static order with threshold pivoting (below).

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

**Sparse path.** The Newton matrices of the trains are sparse (the reduced train's 26 x 26:
205 non-zero entries; two shafts coupled through the mesh, the bearings and the rigid
rotation): eliminated in their own order they fill to 217 entries of L and U and take 352
multiply-adds, against 5525 for the dense elimination (the LU pair 1.8 us against 4.4-5.8
us, the solve pair 1.7 against 3.1 us, JIT). :func:`structure` records, in one
int64 array ``S`` (:func:`structure_array`), the filled pattern of that elimination (the
symbolic factorisation, redone only when a Jacobian has a non-zero outside it), the rows of
each column of L and the columns of each row of U, and the non-zero rows of each column of
``Jx``. :func:`decomp_real` / :func:`decomp_complex` then eliminate over those entries only,
without row interchanges, as long as every pivot passes the threshold test
``|e_kk| >= PIV_U max_i |e_ik|`` of threshold pivoting (Duff, Erisman & Reid, *Direct
Methods for Sparse Matrices*, sec. 5.4; u = 0.1 as MA48): each elimination step then grows
the entries by at most 1 + 1/u (2 with partial pivoting). A pivot that fails it (or a
matrix without a structure, or one too small or too dense to gain: :data:`SPARSE_MIN`,
:data:`SPARSE_GAIN`) is factored by the dense partial-pivoting LU instead; ``S`` records
which factorisation each matrix has, and the solves follow it.
"""
from __future__ import annotations

import numpy as np

from gearfmu._jit import jit

#: threshold of the sparse path's pivot test (threshold pivoting's u, module docstring)
PIV_U = 0.1
#: the sparse path is taken when its elimination needs at most this fraction of the dense
#: multiply-adds (with fewer gains the indexed loops are no faster than the dense ones) ...
SPARSE_GAIN = 0.25
#: ... for matrices of this order or more: the gear pairs' 5 and 6 unknowns stay dense
#: (their factorisation costs ~0.1 us either way, and their results keep their bits)
SPARSE_MIN = 16
# header of the structure array S
S_M, S_USE, S_REAL, S_CPLX, S_HDR = 0, 1, 2, 3, 8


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
def decomp_real(J, n, so, fac, E, ip, S):
    """Factor ``fac I - J`` (so False: n x n) or its second-order reduction
    ``fac I - Jv - Jx / fac`` (so True: n/2 x n/2): by the sparse path when the structure
    ``S`` allows it and every pivot passes (``S[S_REAL]`` = 1), else by :func:`lu_real`.
    Returns the :func:`lu_real` status (0 for the sparse path)."""
    m = _shifted(J, n, so, fac, 1.0 / fac, E)
    S[S_REAL] = 0
    if S[S_M] == m and S[S_USE] == 1:
        if _lu_sparse_real(E, m, ip, S):
            S[S_REAL] = 1
            return 0
        _shifted(J, n, so, fac, 1.0 / fac, E)
    return lu_real(E, m, ip)


@jit
def _shifted_complex(J, n, so, fr, fi, Er, Ei):
    """``(fr + i fi) I - J`` or its second-order reduction: the real part as the real shift
    ``fr`` with ``Re 1 / (fr + i fi)``, the imaginary part ``fi I - Jx Im 1 / (fr + i fi)``."""
    d = fr * fr + fi * fi
    ir = fr / d                      # 1 / (fr + i fi)
    ii = -fi / d
    m = _shifted(J, n, so, fr, ir, Er)
    for i in range(m):
        for k in range(m):
            Ei[i, k] = -J[m + i, k] * ii if so else 0.0
        Ei[i, i] += fi
    return m


@jit
def decomp_complex(J, n, so, fr, fi, Er, Ei, ip, S):
    """Factor ``(fr + i fi) I - J`` or its second-order reduction (as :func:`decomp_real`;
    the sparse path recorded in ``S[S_CPLX]``)."""
    m = _shifted_complex(J, n, so, fr, fi, Er, Ei)
    S[S_CPLX] = 0
    if S[S_M] == m and S[S_USE] == 1:
        if _lu_sparse_complex(Er, Ei, m, ip, S):
            S[S_CPLX] = 1
            return 0
        _shifted_complex(J, n, so, fr, fi, Er, Ei)
    return lu_complex(Er, Ei, m, ip)


@jit
def _jx_times(J, m, rr, ri, wr, wi, cplx, S):
    """``w = Jx r`` (``Jx = J[m:, :m]``; r complex when ``cplx``), by columns (each row's sum
    in the order of a row-wise dot product), over the recorded non-zero rows of each column
    when ``S`` holds them."""
    for i in range(m):
        wr[i] = 0.0
        if cplx:
            wi[i] = 0.0
    if S[S_M] == m:
        oF, oLp, oUp, oXp, oLi, oUi, oXi = _offsets(m)
        for k in range(m):
            rrk = rr[k]
            rik = ri[k] if cplx else 0.0
            for a in range(S[oXp + k], S[oXp + k + 1]):
                i = S[oXi + a]
                jx = J[m + i, k]
                wr[i] += jx * rrk
                if cplx:
                    wi[i] += jx * rik
        return
    for k in range(m):
        rrk = rr[k]
        rik = ri[k] if cplx else 0.0
        for i in range(m):
            jx = J[m + i, k]
            wr[i] += jx * rrk
            if cplx:
                wi[i] += jx * rik


@jit(inline="always")
def _reduce_complex(rr, ri, wr, wi, m, i, ir, ii):
    """Row i of the reduced complex right-hand side ``w = r2 + (Jx r1) / (fr + i fi)``
    (``w`` holding ``Jx r1``; ``ir + i ii = 1 / (fr + i fi)``)."""
    ar = wr[i]
    ai = wi[i]
    wr[i] = rr[m + i] + ar * ir - ai * ii
    wi[i] = ri[m + i] + ar * ii + ai * ir


@jit(inline="always")
def _expand_complex(rr, ri, wr, wi, m, i, ir, ii):
    """Rows i and m + i of the complex solution from the reduced one ``w = dv``:
    ``dx = (r1 + dv) / (fr + i fi)``."""
    sr = rr[i] + wr[i]
    si = ri[i] + wi[i]
    rr[i] = sr * ir - si * ii
    ri[i] = sr * ii + si * ir
    rr[m + i] = wr[i]
    ri[m + i] = wi[i]


@jit
def solve_real(E, ip, J, n, so, fac, r, w, S):
    """Solve ``(fac I - J) x = r`` in place with the factors of :func:`decomp_real`
    (``w``: work vector of length >= n/2)."""
    m = n // 2 if so else n
    if not so:
        if S[S_REAL] == 1:
            _solve_sparse_real(E, m, r, S)
        else:
            lu_solve_real(E, n, ip, r)
        return
    inv = 1.0 / fac
    _jx_times(J, m, r, r, w, w, False, S)
    for i in range(m):
        w[i] = r[m + i] + w[i] * inv
    if S[S_REAL] == 1:
        _solve_sparse_real(E, m, w, S)
    else:
        lu_solve_real(E, m, ip, w)
    for i in range(m):
        r[i] = (r[i] + w[i]) * inv
        r[m + i] = w[i]


@jit
def solve_complex(Er, Ei, ip, J, n, so, fr, fi, rr, ri, wr, wi, S):
    """Solve ``((fr + i fi) I - J) x = rr + i ri`` in place (factors of :func:`decomp_complex`)."""
    m = n // 2 if so else n
    if not so:
        if S[S_CPLX] == 1:
            _solve_sparse_complex(Er, Ei, m, rr, ri, S)
        else:
            lu_solve_complex(Er, Ei, n, ip, rr, ri)
        return
    d = fr * fr + fi * fi
    ir = fr / d
    ii = -fi / d
    _jx_times(J, m, rr, ri, wr, wi, True, S)
    for i in range(m):
        _reduce_complex(rr, ri, wr, wi, m, i, ir, ii)
    if S[S_CPLX] == 1:
        _solve_sparse_complex(Er, Ei, m, wr, wi, S)
    else:
        lu_solve_complex(Er, Ei, m, ip, wr, wi)
    for i in range(m):
        _expand_complex(rr, ri, wr, wi, m, i, ir, ii)


@jit
def solve_pair(E1, ip1, E2r, E2i, ip2, J, n, so, fac, fr, fi, r, rr, ri, w, wr, wi, S):
    """:func:`solve_real` of ``r`` (factors E1, shift ``fac``) and :func:`solve_complex` of
    ``rr + i ri`` (factors E2, shift ``fr + i fi``), the two systems of one simplified Newton
    iteration. When both matrices took the sparse path (second-order reduction), their
    products, substitutions and reductions run in one pass over the shared pattern: the same
    operations on each value in the same order (the same bits), but three independent chains
    in each loop instead of one, so that the substitutions are not bound by the latency of a
    single chain. ``w``, ``wr``, ``wi``: work vectors of length >= n/2."""
    if not (so and S[S_REAL] == 1 and S[S_CPLX] == 1):
        solve_real(E1, ip1, J, n, so, fac, r, w, S)
        solve_complex(E2r, E2i, ip2, J, n, so, fr, fi, rr, ri, wr, wi, S)
        return
    m = n // 2
    oF, oLp, oUp, oXp, oLi, oUi, oXi = _offsets(m)
    inv = 1.0 / fac
    d = fr * fr + fi * fi
    ir = fr / d
    ii = -fi / d
    for i in range(m):
        w[i] = 0.0
        wr[i] = 0.0
        wi[i] = 0.0
    for k in range(m):                  # Jx r, Jx rr, Jx ri (as _jx_times)
        rk = r[k]
        rrk = rr[k]
        rik = ri[k]
        for a in range(S[oXp + k], S[oXp + k + 1]):
            i = S[oXi + a]
            jx = J[m + i, k]
            w[i] += jx * rk
            wr[i] += jx * rrk
            wi[i] += jx * rik
    for i in range(m):
        w[i] = r[m + i] + w[i] * inv
        _reduce_complex(rr, ri, wr, wi, m, i, ir, ii)
    for k in range(m):                  # forward (as _solve_sparse_real / _complex)
        bk = w[k]
        bkr = wr[k]
        bki = wi[k]
        for a in range(S[oLp + k], S[oLp + k + 1]):
            i = S[oLi + a]
            w[i] -= E1[i, k] * bk
            lr = E2r[i, k]
            li = E2i[i, k]
            wr[i] -= lr * bkr - li * bki
            wi[i] -= lr * bki + li * bkr
    for i in range(m - 1, -1, -1):      # backward, reciprocal pivots
        acc = w[i]
        accr = wr[i]
        acci = wi[i]
        for a in range(S[oUp + i], S[oUp + i + 1]):
            c = S[oUi + a]
            acc -= E1[i, c] * w[c]
            ur = E2r[i, c]
            ui = E2i[i, c]
            accr -= ur * wr[c] - ui * wi[c]
            acci -= ur * wi[c] + ui * wr[c]
        w[i] = acc * E1[i, i]
        pr = E2r[i, i]
        pi = E2i[i, i]
        wr[i] = accr * pr - acci * pi
        wi[i] = accr * pi + acci * pr
    for i in range(m):                  # back to the 2m unknowns (as solve_real / _complex)
        r[i] = (r[i] + w[i]) * inv
        r[m + i] = w[i]
        _expand_complex(rr, ri, wr, wi, m, i, ir, ii)


# ----------------------------------------------------------------------------- sparse path
@jit
def structure_array(n, so):
    """An empty structure ``S`` for the Newton matrices of an n x n Jacobian (of order n/2
    with the second-order reduction ``so``): until :func:`structure` fills it, every
    factorisation is dense."""
    m = n // 2 if so else n
    return np.zeros(S_HDR + 4 * m * m + 3 * (m + 1), dtype=np.int64)


@jit(inline="always")
def _offsets(m):
    """Offsets in S of: the filled pattern (m x m), Lp, Up, Xp (m + 1 each), Li, Ui, Xi."""
    oF = S_HDR
    oLp = oF + m * m
    oUp = oLp + m + 1
    oXp = oUp + m + 1
    oLi = oXp + m + 1
    return oF, oLp, oUp, oXp, oLi, oLi + m * m, oLi + 2 * m * m


@jit
def _source(J, n, so, i, k):
    """True when entry (i, k) of the (reduced) Newton matrix can be non-zero for this J."""
    if i == k:
        return True
    if so:
        m = n // 2
        return J[m + i, m + k] != 0.0 or J[m + i, k] != 0.0
    return J[i, k] != 0.0


@jit
def structure(J, n, so, S):
    """Bring the structure ``S`` up to date for the Jacobian ``J`` (module docstring): the
    rows of each column of ``Jx`` always (second-order reduction), the symbolic factorisation
    when J has a non-zero outside the filled pattern (the pattern then grows by them)."""
    m = n // 2 if so else n
    oF, oLp, oUp, oXp, oLi, oUi, oXi = _offsets(m)
    if so:
        t = 0
        for k in range(m):
            S[oXp + k] = t
            for i in range(m):
                if J[m + i, k] != 0.0:
                    S[oXi + t] = i
                    t += 1
        S[oXp + m] = t
    fresh = S[S_M] != m
    grow = fresh
    for i in range(m):
        for k in range(m):
            if S[oF + i * m + k] == 0 and _source(J, n, so, i, k):
                S[oF + i * m + k] = 1
                grow = True
    if not grow:
        return
    S[S_M] = m
    # symbolic elimination in the natural order: eliminating k fills (i, c) for every i of
    # column k and c of row k below / right of the pivot
    macs = 0
    tl = 0
    tu = 0
    for k in range(m):
        S[oLp + k] = tl
        S[oUp + k] = tu
        for i in range(k + 1, m):
            if S[oF + i * m + k] != 0:
                S[oLi + tl] = i
                tl += 1
        for c in range(k + 1, m):
            if S[oF + k * m + c] != 0:
                S[oUi + tu] = c
                tu += 1
        for a in range(S[oLp + k], tl):
            i = S[oLi + a]
            for b in range(S[oUp + k], tu):
                S[oF + i * m + S[oUi + b]] = 1
        macs += (tl - S[oLp + k]) * (tu - S[oUp + k])
    S[oLp + m] = tl
    S[oUp + m] = tu
    dense = (m - 1) * m * (2 * m - 1) // 6
    S[S_USE] = 1 if m >= SPARSE_MIN and macs <= SPARSE_GAIN * dense else 0


@jit
def _lu_sparse_real(E, m, ip, S):
    """LU of E[:m, :m] over the recorded pattern, no interchanges, U's diagonal holding the
    reciprocal pivots (the solves multiply); False when a pivot fails the threshold test (E
    is then partly eliminated: rebuild it before the dense LU)."""
    oF, oLp, oUp, oXp, oLi, oUi, oXi = _offsets(m)
    for k in range(m):
        piv = E[k, k]
        l0 = S[oLp + k]
        l1 = S[oLp + k + 1]
        amax = 0.0
        for a in range(l0, l1):
            amax = max(amax, abs(E[S[oLi + a], k]))
        if not (abs(piv) >= PIV_U * amax) or piv == 0.0:
            return False
        ip[k] = k
        inv = 1.0 / piv
        E[k, k] = inv                # the solves multiply by the reciprocal pivot
        u0 = S[oUp + k]
        u1 = S[oUp + k + 1]
        for a in range(l0, l1):
            i = S[oLi + a]
            lik = E[i, k] * inv
            E[i, k] = lik
            for b in range(u0, u1):
                c = S[oUi + b]
                E[i, c] -= lik * E[k, c]
    return True


@jit
def _lu_sparse_complex(Er, Ei, m, ip, S):
    """:func:`_lu_sparse_real` for Er + i Ei (the pivot test on |re| + |im|)."""
    oF, oLp, oUp, oXp, oLi, oUi, oXi = _offsets(m)
    for k in range(m):
        pr = Er[k, k]
        pi = Ei[k, k]
        l0 = S[oLp + k]
        l1 = S[oLp + k + 1]
        amax = 0.0
        for a in range(l0, l1):
            i = S[oLi + a]
            amax = max(amax, abs(Er[i, k]) + abs(Ei[i, k]))
        ap = abs(pr) + abs(pi)
        if not (ap >= PIV_U * amax) or ap == 0.0:
            return False
        ip[k] = k
        d = pr * pr + pi * pi
        ir = pr / d
        ii = -pi / d
        Er[k, k] = ir                # the reciprocal pivot, for the solves
        Ei[k, k] = ii
        u0 = S[oUp + k]
        u1 = S[oUp + k + 1]
        for a in range(l0, l1):
            i = S[oLi + a]
            ar = Er[i, k]
            ai = Ei[i, k]
            lr = ar * ir - ai * ii
            li = ar * ii + ai * ir
            Er[i, k] = lr
            Ei[i, k] = li
            for b in range(u0, u1):
                c = S[oUi + b]
                ur = Er[k, c]
                ui = Ei[k, c]
                Er[i, c] -= lr * ur - li * ui
                Ei[i, c] -= lr * ui + li * ur
    return True


@jit
def _solve_sparse_real(E, m, b, S):
    """Solve (LU) x = b in place for the factors of :func:`_lu_sparse_real` (U's diagonal
    holds the reciprocal pivots)."""
    oF, oLp, oUp, oXp, oLi, oUi, oXi = _offsets(m)
    for k in range(m):
        bk = b[k]
        for a in range(S[oLp + k], S[oLp + k + 1]):
            i = S[oLi + a]
            b[i] -= E[i, k] * bk
    for i in range(m - 1, -1, -1):
        acc = b[i]
        for a in range(S[oUp + i], S[oUp + i + 1]):
            c = S[oUi + a]
            acc -= E[i, c] * b[c]
        b[i] = acc * E[i, i]         # the reciprocal pivot (_lu_sparse_real)


@jit
def _solve_sparse_complex(Er, Ei, m, br, bi, S):
    """Solve (LU) x = br + i bi in place for the factors of :func:`_lu_sparse_complex`."""
    oF, oLp, oUp, oXp, oLi, oUi, oXi = _offsets(m)
    for k in range(m):
        bkr = br[k]
        bki = bi[k]
        for a in range(S[oLp + k], S[oLp + k + 1]):
            i = S[oLi + a]
            lr = Er[i, k]
            li = Ei[i, k]
            br[i] -= lr * bkr - li * bki
            bi[i] -= lr * bki + li * bkr
    for i in range(m - 1, -1, -1):
        accr = br[i]
        acci = bi[i]
        for a in range(S[oUp + i], S[oUp + i + 1]):
            c = S[oUi + a]
            ur = Er[i, c]
            ui = Ei[i, c]
            accr -= ur * br[c] - ui * bi[c]
            acci -= ur * bi[c] + ui * br[c]
        ir = Er[i, i]                # the reciprocal pivot (_lu_sparse_complex)
        ii = Ei[i, i]
        br[i] = accr * ir - acci * ii
        bi[i] = accr * ii + acci * ir
