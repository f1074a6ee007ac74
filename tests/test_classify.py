"""The classifier of Figs. 11-12 (gearfmu.postprocess.classify) on cases of known answer.

The orbits of the report are classified from stroboscopic points at the mesh period T_M, in
kernel units (lengths / Cr, rates / (Cr omega0)), with the default tolerance 1e-3 of the
attractor size (``classify``, step 1). Here:

* sampled period-1, -2 and -4 orbits: a continuous motion of period n T_M (Fourier series in
  t with fundamental omega_M / n) sampled at t = k T_M, with noise at the integrator's accuracy
  (rtol = atol = 1e-9 per step; ~1e3 to 1e4 steps per record, so a global error of 1e-6 at
  most: noise of 1e-6, three orders below the tolerance). Known answer: period n, n points;
* a period-4 orbit just past its flip, whose points pairs are split by delta: period-4 once
  delta exceeds the tolerance, period-2 below it (the classifier's stated resolution);
* the section near a Hopf point (the old Fig. 12 label): a ring of points turning by about
  2 pi / 64 per mesh period (a whirl near Omega1 / 2 seen every mesh period of n1 = 32 teeth) of radius
  about the tolerance. Its steps are far below the tolerance and a few balls cover it, which
  read "period-4" before; known answer: not periodic unless the whole ring is within the
  tolerance of its centre (then period-1);
* a two-frequency motion with the irrational ratio sqrt(2) sampled at one period: the section
  is a closed curve turned by 2 pi sqrt(2) per iterate: quasi-periodic, correlation dimension
  1, largest Lyapunov exponent 0;
* the Henon map (a = 1.4, b = 0.3): chaotic, largest Lyapunov exponent 0.419 per iterate
  (Sprott, Chaos and Time-Series Analysis, 2003, table A.1: 0.41922), correlation dimension
  1.21 (Grassberger & Procaccia, Phys. Rev. Lett. 50, 1983: 1.21 +- 0.01).
"""
import math

import numpy as np
import pytest

from gearfmu.postprocess import classify

INTEGRATOR_NOISE = 1e-6     # global error of a record at rtol = atol = 1e-9 (module docstring)


def sampled_orbit(n, N=400, noise=INTEGRATOR_NOISE, seed=0):
    """Stroboscopic samples x(k T_M) of a 4-D motion (U, V, U', V') of period n T_M: five
    harmonics of omega_M / n with random amplitudes and phases, size about 1."""
    rng = np.random.default_rng(seed)
    t = 2 * np.pi * np.arange(N)                      # t = k T_M with T_M = 2 pi
    X = np.zeros((N, 4))
    for j in range(1, 6):
        a, ph = rng.normal(size=(4,)) / j, rng.uniform(0, 2 * np.pi, size=4)
        X += a * np.cos(j * t[:, None] / n + ph)
    X += np.array([0.4, -0.2, 0.0, 0.0])              # the static offset of the gear centre
    return X + noise * rng.normal(size=X.shape)


@pytest.mark.parametrize("n", [1, 2, 4])
def test_sampled_period_n_orbit_with_integrator_noise(n):
    c = classify(sampled_orbit(n))
    assert c.label == f"period-{n}" and c.n_distinct == n, c
    assert c.recurrence < 0.01          # the repeat distance is the noise: ~1e-6 / tol ~1e-3


def test_period_four_resolved_once_its_split_exceeds_the_tolerance():
    """x_k = a period-2 pair plus delta (-1)^(k // 2): the period-4 points of a flip of the
    period-2 orbit, split by 2 delta. tol = 1e-3 given: 2 delta = 3 tol -> period-4; 2 delta =
    0.5 tol (the four points pairwise within tol) -> period-2."""
    base = np.array([[0.3, -0.2], [0.5, 0.1]])
    k = np.arange(400)
    for split, label in ((3.0, "period-4"), (0.5, "period-2")):
        delta = 0.5 * split * 1e-3
        X = base[k % 2] + delta * ((-1.0) ** (k // 2))[:, None] * np.array([1.0, 0.0])
        X += INTEGRATOR_NOISE * np.random.default_rng(1).normal(size=X.shape)
        assert classify(X, tol=1e-3).label == label, split


@pytest.mark.parametrize("rho, label", [(0.4, "period-1"), (0.8, "period-1"), (1.1, "quasi-periodic"),
                                        (1.3, "quasi-periodic"), (2.0, "quasi-periodic")])
def test_small_ring_at_a_hopf_point_is_not_period_n(rho, label):
    """The section of Fig. 12's diagram at its Hopf point (zeta_g = 0.05, Omega1 = 0.075: the
    points filled a ring of diameter 4e-3 against tol 1.6e-3 and read "period-4"). A ring of
    radius rho tol (tol = 1e-3 given) turning by about 2 pi / 64 per iterate around the fixed
    point p: its steps are below 0.25 tol, and 3 to 7 balls of radius tol cover it (the old
    rule's "period-3" to "period-7" for rho = 0.6 to 1.3). Known answer at this tolerance:
    rho <= 1 is the fixed point (every point within tol of the centre), rho > 1 a motion
    that is not periodic (quasi-periodic, Lyapunov exponent 0 within 0.02)."""
    k = np.arange(512)
    th = 2 * np.pi * k * (0.5 + 0.01 * math.sqrt(2)) / 32     # whirl at 0.514 Omega1, n1 = 32
    X = np.array([0.38, -0.24]) + rho * 1e-3 * np.column_stack([np.cos(th), np.sin(th)])
    assert max(np.linalg.norm(np.diff(X, axis=0), axis=1)) < 0.25e-3
    c = classify(X, tol=1e-3)
    assert c.label == label, c
    if label == "quasi-periodic":
        assert abs(c.lyapunov) < 0.02


def test_two_frequency_motion_with_irrational_ratio_is_quasi_periodic():
    """(cos t + 0.4 cos(sqrt 2 t), sin t + 0.3 sin(sqrt 2 t + 0.5)) sampled at t = 2 pi k: an
    ellipse turned by 2 pi sqrt 2 per iterate. Dimension 1 within 0.1 (600 points on a curve:
    the fit range spans about a decade), Lyapunov exponent 0 within 0.02 (against 0.42 for
    the Henon map below), every point distinct."""
    k = np.arange(600)
    ph = 2 * np.pi * math.sqrt(2) * k
    X = np.column_stack([1 + 0.4 * np.cos(ph), 0.3 * np.sin(ph + 0.5)])
    X += INTEGRATOR_NOISE * np.random.default_rng(2).normal(size=X.shape)
    c = classify(X)
    assert c.kind == "quasi-periodic", c
    assert c.n_distinct > 0.9 * len(k)
    assert abs(c.dimension - 1.0) < 0.1
    assert abs(c.lyapunov) < 0.02 and abs(c.stretch) < 0.1


def test_henon_map_is_chaotic_with_its_lyapunov_exponent():
    """Henon map, 2000 iterates after 1000: chaotic; Rosenstein's estimate within 0.05 of
    0.419 (the estimate's spread on 2000 points: the fit over the few iterates before the
    separation saturates); correlation dimension within 0.1 of 1.21."""
    x, y, pts = 0.1, 0.1, []
    for i in range(3000):
        x, y = 1 - 1.4 * x * x + y, 0.3 * x
        if i >= 1000:
            pts.append((x, y))
    c = classify(np.array(pts))
    assert c.kind == "chaotic", c
    assert c.lyapunov == pytest.approx(0.419, abs=0.05)
    assert c.dimension == pytest.approx(1.21, abs=0.1)
    assert c.stretch > 0.8


@pytest.mark.parametrize("seed", [0, 1])
def test_numpy_neighbour_searches_match_scipy_spatial(seed):
    # classify's ball covering, nearest neighbours and pair distances are numpy (scipy.spatial
    # costs a third of a second at the start of `gearfmu run`); scipy.spatial's cKDTree and
    # pdist are the independent implementations they must agree with: the same clusters and
    # labels (a tie at the radius has probability zero on random points), the same k nearest
    # neighbours in the same order, the same distances to rounding (1e-12 relative)
    from scipy.spatial import cKDTree
    from scipy.spatial.distance import pdist

    from gearfmu.postprocess.classify import _count_distinct, _sq_distances

    rng = np.random.default_rng(seed)
    X = np.vstack([rng.normal(size=(300, 4)),
                   np.repeat(rng.normal(size=(5, 4)), 20, axis=0) + 1e-4 * rng.normal(size=(100, 4))])
    tree = cKDTree(X)
    for tol in (1e-3, 0.3, 1.0):
        labels = np.full(len(X), -1)
        c = 0
        for i in range(len(X)):                       # the greedy covering with the tree
            if labels[i] >= 0:
                continue
            nb = np.asarray(tree.query_ball_point(X[i], r=tol), dtype=int)
            labels[nb[labels[nb] < 0]] = c
            labels[i] = c
            c += 1
        n, ours = _count_distinct(X, tol)
        assert n == c and np.array_equal(ours, labels)
    D = np.sqrt(_sq_distances(X, X))
    iu, ju = np.triu_indices(len(X), 1)
    np.testing.assert_allclose(D[iu, ju], pdist(X), rtol=1e-12)
    dist, idx = tree.query(X[:50], k=8)
    order = np.argsort(D[:50], axis=1, kind="stable")[:, :8]
    assert np.array_equal(order, idx)
    np.testing.assert_allclose(np.take_along_axis(D[:50], order, axis=1), dist, rtol=1e-12)


def test_classify_imports_no_scipy():
    # structural (issue 27): the classification of `gearfmu run`'s Poincare section imports
    # no scipy in a fresh process, periodic and non-periodic paths alike
    import subprocess
    import sys
    code = ("import sys, numpy as np\n"
            "from gearfmu.postprocess import classify\n"
            "classify(np.tile([[0.1, 0.2], [0.3, 0.1]], (50, 1)))\n"
            "th = 2 * np.pi * np.sqrt(2) * np.arange(300)\n"
            "classify(np.column_stack([np.cos(th), np.sin(th)]))\n"
            "print(sorted(m for m in sys.modules if m == 'scipy' or m.startswith('scipy.')))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"
