r"""Component mode synthesis: free-interface modes with residual flexibility, Craig-Chang form.

Paper section 4, eqs. (22)-(26); method of docs/physics.md section 6 (MacNeal 1971, Rubin 1975,
Craig & Chang 1976). For one linear component ``M u'' + C u' + Omega G u' + K u = f``
with mass-normalised free-interface modes ``Phi = [Phi_R, Phi_E]`` (``Phi^T M Phi = I``,
``Phi_E^T K Phi_E = Lambda_E``):

* inertia-relief projector ``P = I - M Phi_R Phi_R^T`` (removes the rigid-body content of
  a load);
* elastic flexibility ``G_e = P^T G_c P`` with ``G_c`` the flexibility of the component on
  a statically determinate support (one constraint per rigid-body mode; ``G_e`` does not
  depend on which); ``G_e = sum over all elastic modes phi phi^T / lambda``;
* residual flexibility of the deleted modes ``G_r = G_e - Phi_k Lambda_k^-1 Phi_k^T``
  (``Phi_k``: the kept elastic modes) and one attachment mode per boundary DOF,
  ``Psi = G_r[:, b]``;
* Craig-Chang coordinates ``(q_R, q_E, u_b)`` with the physical boundary displacements:

  .. math:: u = T \begin{pmatrix} q_R \\ q_E \\ u_b \end{pmatrix}, \qquad
            T = [\,\Phi - \Psi G_{bb}^{-1} \Phi_b,\ \Psi G_{bb}^{-1}\,], \quad
            G_{bb} = G_r[b, b],

  so the rows of ``T`` at the boundary DOFs are ``[0, I]``: bearing and mesh forces act on
  coordinates that *are* the physical boundary displacements (eq. 24);
* reduced matrices by congruence, eq. (23): ``T^T M T`` (the residual mass of Rubin's method
  is kept: nothing is dropped), ``T^T K T``, ``T^T C T``, ``T^T G T``.

Properties (tested): span(T) = span(Phi_R, Phi_k, Psi); the reduced model reproduces the
kept modes exactly and the static response to boundary loads exactly (the Craig-Chang /
MacNeal property: a static solution under boundary loads is ``G_e f + Phi_R a``, which lies
in the span); its other eigenvalues are upper bounds that converge as modes are added.

Modal damping (paper: "selected in a way that preserves the normal modes"):
``C = M Phi_E diag(2 zeta omega) Phi_E^T M`` with all elastic modes of the complete
component; projected with the same ``T`` it damps the kept modes exactly and leaves them
uncoupled from the attachment modes (``Phi_k^T M Psi = 0``).

References
----------
.. [1] R. H. MacNeal, "A hybrid method of component mode synthesis", Comput. Struct. 1 (1971)
   581-601.
.. [2] S. Rubin, "Improved component-mode representation for structural dynamic analysis",
   AIAA J. 13 (1975) 995-1006.
.. [3] R. R. Craig, C.-J. Chang, "Free-interface methods of substructure coupling for dynamic
   analysis", AIAA J. 14 (1976) 1633-1635.
.. [4] S. Theodossiades, S. Natsiavas, J. Sound Vib. 243(4) (2001), section 4, eqs. (22)-(26).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from gearfmu.errors import ParameterError

__all__ = ["ReducedComponent", "free_interface_modes", "rigid_body_modes", "determinate_support",
           "elastic_flexibility", "modal_damping", "craig_chang"]

#: eigenvalues below RB_TOL * max eigenvalue count as rigid-body modes
RB_TOL = 1e-10


def rigid_body_modes(M, K, n_rigid: int) -> np.ndarray:
    """Mass-orthonormal basis (N, n_rigid) of the null space of ``K`` (the right singular
    vectors of the ``n_rigid`` smallest singular values; exact to rounding, unlike the
    near-zero eigenvectors of ``eigh(K, M)``)."""
    if n_rigid == 0:
        return np.zeros((K.shape[0], 0))
    _, s, Vt = linalg.svd(K)
    V = Vt[-n_rigid:].T
    L = linalg.cholesky(V.T @ M @ V, lower=True)
    return linalg.solve_triangular(L, V.T, lower=True).T


def free_interface_modes(M, K, *, n_rigid: int | None = None):
    """All free-interface modes of a component.

    Returns
    -------
    omega : ndarray
        Natural frequencies [rad/s] (rigid-body ones exactly 0).
    Phi : ndarray (N, N)
        Mass-normalised modes, rigid-body modes first (cleaned by :func:`rigid_body_modes`).
    n_rigid : int
        Number of rigid-body modes (detected as eigenvalues below ``RB_TOL * max`` unless
        given).
    """
    lam, V = linalg.eigh(K, M)
    if n_rigid is None:
        n_rigid = int(np.sum(lam < RB_TOL * lam[-1]))
    Phi_R = rigid_body_modes(M, K, n_rigid)
    V = V.copy()
    V[:, :n_rigid] = Phi_R
    om = np.sqrt(np.clip(lam, 0.0, None))
    om[:n_rigid] = 0.0
    return om, V, n_rigid


def determinate_support(Phi_R) -> np.ndarray:
    """Indices of ``n_rigid`` DOFs whose constraint removes every rigid-body motion and nothing
    else (a statically determinate support): the rows of ``Phi_R`` chosen by QR with column
    pivoting of ``Phi_R^T``."""
    r = Phi_R.shape[1]
    if r == 0:
        return np.zeros(0, dtype=int)
    _, _, piv = linalg.qr(Phi_R.T, pivoting=True, mode="economic")
    return np.sort(piv[:r])


def elastic_flexibility(M, K, Phi_R, support=None) -> np.ndarray:
    """Inertia-relief elastic flexibility ``G_e = P^T G_c P``, ``P = I - M Phi_R Phi_R^T``
    (docs/physics.md section 6); ``G_c`` on the determinate ``support`` (default
    :func:`determinate_support`)."""
    N = K.shape[0]
    r = Phi_R.shape[1]
    if r == 0:
        return linalg.inv(K)
    s = determinate_support(Phi_R) if support is None else np.asarray(support, dtype=int)
    if len(s) != r:
        raise ParameterError("support", tuple(s), f"{r} DOFs (one per rigid-body mode)")
    f = np.setdiff1d(np.arange(N), s)
    Gc = np.zeros((N, N))
    Gc[np.ix_(f, f)] = linalg.inv(K[np.ix_(f, f)])
    P = np.eye(N) - M @ Phi_R @ Phi_R.T
    Ge = P.T @ Gc @ P
    return 0.5 * (Ge + Ge.T)


def modal_damping(M, Phi_E, omega_E, zeta: float) -> np.ndarray:
    """``C = M Phi_E diag(2 zeta omega_E) Phi_E^T M``: every elastic mode gets damping ratio
    ``zeta``, rigid-body modes none, modes stay uncoupled (paper section 4)."""
    MP = M @ Phi_E
    C = (MP * (2.0 * zeta * np.asarray(omega_E))) @ MP.T
    return 0.5 * (C + C.T)


@dataclass
class ReducedComponent:
    """A component reduced by :func:`craig_chang`.

    Attributes
    ----------
    T : ndarray (N, n)
        Basis: ``u = T q``, ``q = (q_R, q_E, u_b)``; rows at the boundary DOFs are ``[0, I]``.
    M, K, C, G : ndarray (n, n)
        Reduced mass, stiffness, damping and gyroscopic (per unit spin) matrices.
    n_rigid, n_flex : int
        Rigid-body and kept elastic modes.
    boundary : ndarray
        Physical DOF indices of the boundary; they are the last ``len(boundary)`` coordinates.
    omega_kept : ndarray
        Frequencies of the kept elastic modes [rad/s].
    """

    T: np.ndarray
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
    n_rigid: int
    n_flex: int
    boundary: np.ndarray
    omega_kept: np.ndarray

    @property
    def n(self) -> int:
        return self.T.shape[1]

    @property
    def boundary_coords(self) -> np.ndarray:
        """Indices of the boundary coordinates ``u_b`` in ``q``."""
        nb = len(self.boundary)
        return np.arange(self.n - nb, self.n)

    def expand(self, q):
        """Physical displacements ``u = T q`` (q may be (n,) or (m, n))."""
        return np.asarray(q) @ self.T.T


def craig_chang(M, K, boundary, n_flex: int, *, C=None, G=None, n_rigid: int | None = None,
                support=None, weights=None) -> ReducedComponent:
    r"""Reduce a component to Craig-Chang coordinates (docs/physics.md section 6, eq. 22).

    Parameters
    ----------
    M, K : ndarray (N, N)
        Component mass and stiffness (symmetric; K may be singular with rigid-body modes).
    boundary : sequence of int
        Physical boundary DOFs (where bearing and mesh forces act).
    n_flex : int
        Number of kept free-interface elastic modes (paper: 5).
    C, G : ndarray (N, N), optional
        Damping and gyroscopic matrices to project with the same ``T``.
    n_rigid : int, optional
        Number of rigid-body modes (detected if not given; paper: 3).
    support : sequence of int, optional
        Determinate support for the inertia-relief flexibility (any valid one gives the same
        ``G_e``).
    weights : ndarray (N,), optional
        Length weight per DOF (1 for translations, a length for rotations): the rigid-body and
        elastic columns of ``T`` are scaled to a largest weighted entry of 1, so that
        ``q_R, q_E`` are in metres of largest displacement. Boundary columns are not scaled.

    Returns
    -------
    ReducedComponent
    """
    M = np.asarray(M, dtype=float)
    K = np.asarray(K, dtype=float)
    N = K.shape[0]
    b = np.asarray(boundary, dtype=int)
    if len(set(b.tolist())) != len(b) or np.any(b < 0) or np.any(b >= N):
        raise ParameterError("boundary", tuple(b), f"distinct DOF indices in [0, {N})")
    om, Phi, r = free_interface_modes(M, K, n_rigid=n_rigid)
    if not 0 <= n_flex <= N - r - len(b):
        raise ParameterError("n_flex", n_flex, f"0 <= n_flex <= {N - r - len(b)}")
    Phi_R = Phi[:, :r]
    Phi_k = Phi[:, r:r + n_flex]
    om_k = om[r:r + n_flex]
    Ge = elastic_flexibility(M, K, Phi_R, support)
    Gr = Ge - (Phi_k / om_k ** 2) @ Phi_k.T
    Gr = 0.5 * (Gr + Gr.T)
    Psi = Gr[:, b]
    Gbb = Gr[np.ix_(b, b)]
    Phi_m = np.hstack([Phi_R, Phi_k])
    PsiG = linalg.solve(Gbb, Psi.T, assume_a="sym").T      # Psi Gbb^-1
    T = np.hstack([Phi_m - PsiG @ Phi_m[b], PsiG])
    T[b] = np.hstack([np.zeros((len(b), r + n_flex)), np.eye(len(b))])   # exact [0, I]
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        for c in range(r + n_flex):
            T[:, c] /= np.max(np.abs(w * T[:, c]))
    sym = lambda A: 0.5 * (A + A.T)
    Mr = sym(T.T @ M @ T)
    Kr = sym(T.T @ K @ T)
    Cr = sym(T.T @ C @ T) if C is not None else np.zeros_like(Mr)
    Gg = T.T @ G @ T if G is not None else np.zeros_like(Mr)
    Gg = 0.5 * (Gg - Gg.T)
    return ReducedComponent(T, Mr, Kr, Cr, Gg, r, n_flex, b, om_k)
