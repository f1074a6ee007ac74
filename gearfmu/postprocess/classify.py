"""Classification of a motion from its Poincare points: period-n, quasi-periodic, chaotic (correlation dimension, largest Lyapunov exponent)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gearfmu.errors import ParameterError

# ------------------------------------------------------------------------------------------
# classification of section points
# ------------------------------------------------------------------------------------------
#: kinds returned by :func:`classify`
KINDS = ("periodic", "quasi-periodic", "chaotic", "transient", "noisy", "unresolved")


@dataclass(frozen=True)
class Classification:
    """What a sequence of Poincare points says about the motion (:func:`classify`).

    Attributes
    ----------
    kind : str
        ``"periodic"`` (period-n, n = ``period``); ``"quasi-periodic"`` (many distinct points,
        nearby points stay nearby: a torus section); ``"chaotic"`` (nearby points separate to
        the attractor size, continuously: a deterministic map); ``"transient"`` (the points
        still drift: the motion has not settled, lengthen the transient); ``"noisy"``
        (neighbours scatter after one iterate: noise above ``tol``); ``"unresolved"`` (too
        few points to decide).
    period : int or None
        n for a period-n motion, else None.
    n_distinct : int
        Distinct points: clusters covering the set with balls of radius ``tol``.
    n_points : int
        Points analysed.
    size : float
        Attractor size: diameter of the point set (bounding-box diagonal, after ``scale``).
    tol : float
        Distance tolerance used.
    recurrence : float
        Smallest max_k |x_{k+n} - x_k| over n <= max_period, in units of ``tol``.
    stretch : float or None
        Where the separation of initially nearest neighbours ends after ``horizon`` iterates,
        on a log scale from their initial separation (0) to the random-pair distance (1):
        about 0 for quasi-periodic, about 1 for chaotic motion.
    growth : float or None
        Median growth factor of those separations over ``horizon`` iterates.
    lyapunov : float or None
        Largest Lyapunov exponent estimate of the section map [per iterate] (Rosenstein [2]):
        about 0 for quasi-periodic motion, > 0 for chaos. Reported, not used to decide.
    dimension : float or None
        Correlation dimension estimate [3] (about 1 on a torus section). Reported only.
    drift : float or None
        Ratio of the median recurrence distance in the last and first quarters of the
        sequence (about 1 for settled motion).
    horizon : int or None
        Iterates used by the divergence test.
    """

    kind: str
    period: int | None
    n_distinct: int
    n_points: int
    size: float
    tol: float
    recurrence: float
    stretch: float | None = None
    growth: float | None = None
    lyapunov: float | None = None
    dimension: float | None = None
    drift: float | None = None
    horizon: int | None = None

    @property
    def label(self) -> str:
        """``"period-n"`` for periodic motion, else the kind."""
        return f"period-{self.period}" if self.kind == "periodic" else self.kind

    def __str__(self):
        return self.label

    def as_dict(self) -> dict:
        """Plain-type fields plus ``label`` (for tables and JSON)."""
        keys = ("kind", "period", "n_distinct", "n_points", "size", "tol", "recurrence", "stretch",
                "growth", "lyapunov", "dimension", "drift", "horizon")
        d = {k: getattr(self, k) for k in keys}
        d["label"] = self.label
        return d


def _sq_distances(A, B):
    """Squared Euclidean distances (m, n) between the rows of A (m, d) and B (n, d), summed
    coordinate by coordinate from the differences (not from |a|^2 + |b|^2 - 2 a.b, which
    loses the small distances to cancellation). In numpy, not ``scipy.spatial``: importing
    that costs a third of a second at the start of every ``gearfmu run`` (issue 27), and the
    point sets classified here are small (hundreds to a few thousand points)."""
    D = np.zeros((A.shape[0], B.shape[0]))
    for k in range(A.shape[1]):
        D += (A[:, k, None] - B[None, :, k]) ** 2
    return D


def _row_blocks(m, n, size=1 << 21):
    """Slices of ``range(m)`` whose (rows x n) distance blocks hold at most ~`size` values."""
    step = max(1, size // max(n, 1))
    return [slice(i, min(i + step, m)) for i in range(0, m, step)]


def _count_distinct(X, tol):
    """Greedy covering by balls of radius tol: number of clusters and labels (each point,
    in order, not yet covered opens a cluster holding every uncovered point within tol)."""
    n = X.shape[0]
    labels = np.full(n, -1, dtype=int)
    free = np.arange(n)                 # the points not yet covered, in order
    tol2 = tol * tol
    c = 0
    while free.size:
        i = free[0]
        near = _sq_distances(X[i:i + 1], X[free])[0] <= tol2
        near[0] = True                  # the point itself (tol may be below its rounding)
        labels[free[near]] = c
        free = free[~near]
        c += 1
    return c, labels


def _classes_within(X, n, tol):
    """Whether each residue class x_j, x_{j+n}, x_{j+2n}, ... lies within ``tol`` of its mean:
    the n points of a period-n motion each repeat for the whole record, not only from one
    iterate to the next (a slowly turning ring of points, as at a Hopf point, has small steps
    |x_{k+n} - x_k| but classes spread around the ring)."""
    for j in range(n):
        C = X[j::n]
        if float(np.max(np.linalg.norm(C - C.mean(axis=0), axis=1))) > tol:
            return False
    return True


def correlation_dimension(points, *, max_points: int = 1500, q_hi: float = 0.1) -> float:
    """Correlation dimension of a point set (Grassberger-Procaccia [3]).

    The slope of log C(r) against log r between the distances where the correlation sum
    C reaches ``q_lo`` = max(10 / pairs, 4 / N) (above the discreteness of N points) and
    ``q_hi``. About 1 for points on a smooth curve, 0 for a few clusters.

    Parameters
    ----------
    points : (N, d) array_like
    max_points : int
        At most this many (evenly spaced) points are used.
    q_hi : float
        Upper correlation-sum level of the fit.

    Returns
    -------
    float
        NaN if the distances do not span the fit range.
    """
    X = np.asarray(points, dtype=float)
    X = X[:, None] if X.ndim == 1 else X
    if X.shape[0] > max_points:
        X = X[np.linspace(0, X.shape[0] - 1, max_points).astype(int)]
    n = X.shape[0]
    iu, ju = np.triu_indices(n, 1)
    d = np.sqrt(_sq_distances(X, X)[iu, ju])          # every pair once
    d = d[d > 0]
    if d.size < 20:
        return float("nan")
    q_lo = max(10.0 / d.size, 4.0 / n)
    if q_lo >= q_hi:
        return float("nan")
    r_lo, r_hi = np.quantile(d, [q_lo, q_hi])
    if not r_hi > r_lo > 0:
        return float("nan")
    # the pair counts below r_lo, r_hi are q_lo, q_hi of all pairs by construction
    return float(math.log(q_hi / q_lo) / math.log(r_hi / r_lo))


def _divergence(X, horizon, n_ref, rng):
    """Follow nearest-neighbour pairs for ``horizon`` iterates (after Rosenstein [2])."""
    N = X.shape[0]
    base = X[: N - horizon]
    refs = np.unique(np.linspace(0, N - horizon - 1, min(n_ref, N - horizon)).astype(int))
    kq = min(8, base.shape[0])
    # the kq nearest points of base to each reference, nearest first
    dist = np.empty((refs.size, kq))
    idx = np.empty((refs.size, kq), dtype=int)
    for blk in _row_blocks(refs.size, base.shape[0]):
        D2 = _sq_distances(X[refs[blk]], base)
        part = np.argpartition(D2, kq - 1, axis=1)[:, :kq]
        d2 = np.take_along_axis(D2, part, axis=1)
        order = np.argsort(d2, axis=1, kind="stable")
        idx[blk] = np.take_along_axis(part, order, axis=1)
        dist[blk] = np.sqrt(np.take_along_axis(d2, order, axis=1))
    R, J = [], []
    for r, ds, js in zip(refs, np.atleast_2d(dist), np.atleast_2d(idx)):
        for dd, j in zip(ds, js):
            if j != r and j < base.shape[0] and dd > 0:
                R.append(r)
                J.append(j)
                break
    if len(R) < 5:
        return None
    R, J = np.array(R), np.array(J)
    m = np.arange(horizon + 1)
    D = np.linalg.norm(X[R[:, None] + m[None, :]] - X[J[:, None] + m[None, :]], axis=-1)
    a, b = rng.integers(0, N, 4000), rng.integers(0, N, 4000)
    typical = float(np.median(np.linalg.norm(X[a] - X[b], axis=-1)))
    if typical <= 0:
        return None
    logd = np.log(np.maximum(D, 1e-300))
    log_room = float(np.median(math.log(typical) - logd[:, 0]))      # log(typical / d0)
    log_growth = float(np.median(logd[:, -1] - logd[:, 0]))
    mean_log = logd.mean(axis=0)
    # Rosenstein: slope of the mean log separation while it still grows: fit over the
    # iterates before it first comes within a factor 3 of its saturation level (the size of
    # the attractor, or of one band of a banded attractor)
    sat = np.flatnonzero(mean_log >= mean_log.max() - math.log(3.0))
    m_end = max(int(sat[0]) if sat.size else horizon, min(3, horizon))
    lyap = float(np.polyfit(m[: m_end + 1], mean_log[: m_end + 1], 1)[0])
    return {"stretch": log_growth / log_room if log_room > 0 else float("nan"),
            "growth": math.exp(log_growth), "one": float(np.median(D[:, 1]) / typical), "lyap": lyap}


def classify(points, *, rtol: float = 1e-3, tol: float | None = None, scale=None,
             max_period: int = 32, horizon: int | None = None, qp_stretch: float = 0.5,
             drift_factor: float = 2.0, noise_jump: float = 0.3, min_points: int = 40,
             seed: int = 0) -> Classification:
    """Classify motion from its Poincare points: period-n, quasi-periodic, chaotic.

    1. **Tolerance.** ``tol = rtol * max(size, magnitude)``: relative to the attractor size
       (the diameter of the point set); the magnitude of the points (largest norm) is a floor,
       so that a fixed point, whose diameter is only the residual transient or noise, still
       has a meaningful tolerance. Points should be in comparable units (e.g. normalised by
       Cr: :func:`kernel_points`), or pass ``scale``.
    2. **Periodic.** The smallest n <= ``max_period`` with max_k |x_{k+n} - x_k| <= tol
       (each of the n points repeats from one period to the next) and each residue class
       x_j, x_{j+n}, x_{j+2n}, ... within ``tol`` of its mean over the whole record (each
       of the n points stays put). A slowly turning curve has steps below tol but spread
       classes: not periodic. (Counting clusters instead, as before, read a ring of
       diameter about 2 tol turning slowly, the section of the small motion born at a Hopf
       point, as period-3 to period-7: a few balls of radius tol cover it.)
       ``n_distinct`` is the number of clusters of radius ``tol`` covering the points
       (n for a period-n motion whose points are more than 2 tol apart).
    3. **Settled?** If the median recurrence distance |x_{k+n} - x_k| (at the n <=
       ``max_period`` where its median is smallest) changes by
       more than ``drift_factor`` (2) between the first and last quarter of the sequence, the
       motion is still converging or growing: ``"transient"`` (settled motion, periodic,
       quasi-periodic or chaotic, is stationary; its quarter medians agree within about 30 %
       with a few hundred points).
    4. **Quasi-periodic or chaotic.** Many distinct points. On a torus section the section map
       is conjugate to a rotation of a closed curve by a smooth change of coordinates h: it
       does not stretch, so two nearby points stay within the distortion Lip(h) Lip(h^-1) of
       their initial separation for ever (largest Lyapunov exponent 0). Chaos stretches: the
       separation grows like exp(lambda m) until it saturates at the attractor size. The test
       follows each reference point and its nearest neighbour for ``horizon`` iterates
       (default N/4, clipped to 10..200) and measures, on a log scale, how far their median
       separation has moved from its initial value (0) towards the random-pair distance (1):
       the *stretch*. Below ``qp_stretch`` (0.5) -> quasi-periodic, else chaotic. The two
       cases sit near the two ends of that scale (about 0.1 against about 1 on the tests'
       examples), which makes the test robust where thresholding a Lyapunov slope is not: a
       slope near zero is noise-sensitive, while a weak exponent still saturates once
       lambda * horizon exceeds log(size / spacing). Measuring the growth relative to the
       available room also keeps it valid for high-dimensional chaotic sets (little room
       between neighbours and the attractor size) and for banded chaos (saturation at a
       band's size). The Rosenstein exponent [2] and the correlation dimension [3] (about 1
       on a closed curve) are reported alongside, not used. If neighbours already scatter
       after one iterate (median separation > ``noise_jump`` of the random-pair distance)
       there is no continuous map at this resolution: ``"noisy"`` (noise above ``tol``).

    Parameters
    ----------
    points : (N,) or (N, d) array_like
        Successive section points, in iteration order, after the transient.
    rtol : float
        Tolerance relative to the attractor size (default 1e-3).
    tol : float, optional
        Absolute tolerance (overrides ``rtol``), in the units of the scaled points.
    scale : float or (d,) array_like, optional
        Divide the points by this first (per column).
    max_period : int
        Largest period reported as periodic (a longer locked orbit reads quasi-periodic).
    horizon : int, optional
        Iterates of the divergence test.
    qp_stretch : float
        Stretch below which many distinct points are quasi-periodic.
    drift_factor : float
        Change of the recurrence distance between first and last quarter that means
        "not settled".
    noise_jump : float
        One-iterate separation (relative to the random-pair distance) above which the points
        are called noisy.
    min_points : int
        Fewer points than this, and not periodic: ``"unresolved"``.
    seed : int
        Seed of the random pair sample (results are deterministic).

    Returns
    -------
    Classification

    Examples
    --------
    >>> import numpy as np
    >>> x = [0.5]
    >>> for _ in range(600):
    ...     x.append(3.2 * x[-1] * (1 - x[-1]))
    >>> classify(np.array(x[400:])).label
    'period-2'
    """
    X = np.asarray(points, dtype=float)
    X = X[:, None] if X.ndim == 1 else X
    if X.ndim != 2 or X.shape[0] < 2:
        raise ParameterError("points", X.shape, "(N, d) with N >= 2")
    if not np.all(np.isfinite(X)):
        raise ParameterError("points", "non-finite values", "finite section points")
    if scale is not None:
        s = np.asarray(scale, dtype=float)
        if np.any(~(s > 0)):
            raise ParameterError("scale", scale, "> 0")
        X = X / s
    N = X.shape[0]
    size = float(np.linalg.norm(np.ptp(X, axis=0)))
    magnitude = float(np.max(np.linalg.norm(X, axis=1)))
    if tol is None:
        if not rtol > 0:
            raise ParameterError("rtol", rtol, "> 0")
        tol = rtol * max(size, magnitude)
    tol = float(tol)
    if tol <= 0:                 # every point exactly zero: a fixed point at the origin
        tol = np.finfo(float).tiny
    n_distinct, _ = _count_distinct(X, tol)
    best_r, period = math.inf, None
    for n in range(1, min(int(max_period), N - 1) + 1):
        if n > 1 and N < 2 * n:
            break
        dn = np.linalg.norm(X[n:] - X[:-n], axis=1)
        r = float(dn.max())
        best_r = min(best_r, r)
        if r <= tol and _classes_within(X, n, tol):
            period = n
            break
    if period is not None:
        return Classification("periodic", period, n_distinct, N, size, tol, best_r / tol)
    dim = correlation_dimension(X) if N >= 20 else None
    if N < min_points:
        return Classification("unresolved", None, n_distinct, N, size, tol, best_r / tol, dimension=dim)
    # settled? the recurrence distance must be stationary, at the n where it is smallest
    # in the median (not the maximum: that would pick a short episode near a periodic orbit)
    meds = [float(np.median(np.linalg.norm(X[n:] - X[:-n], axis=1)))
            for n in range(1, min(int(max_period), N // 2) + 1)]
    n_star = int(np.argmin(meds)) + 1
    dn = np.linalg.norm(X[n_star:] - X[:-n_star], axis=1)
    q = max(1, dn.size // 4)
    first, last = float(np.median(dn[:q])), float(np.median(dn[-q:]))
    drift = last / first if first > 0 else (math.inf if last > 0 else 1.0)
    hz = int(horizon) if horizon is not None else int(np.clip(N // 4, 10, 200))
    hz = max(1, min(hz, N // 2))
    info = _divergence(X, hz, 400, np.random.default_rng(seed))
    if info is None:
        return Classification("unresolved", None, n_distinct, N, size, tol, best_r / tol,
                              dimension=dim, drift=drift, horizon=hz)
    if info["one"] > noise_jump:
        kind = "noisy"
    elif not (1.0 / drift_factor <= drift <= drift_factor):
        kind = "transient"
    elif info["stretch"] < qp_stretch:
        kind = "quasi-periodic"
    else:
        kind = "chaotic"
    return Classification(kind, None, n_distinct, N, size, tol, best_r / tol, info["stretch"],
                          info["growth"], info["lyap"], dim, drift, hz)
