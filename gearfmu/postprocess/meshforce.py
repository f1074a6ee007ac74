"""The mesh force over its static value M10/R1 (paper Fig. 9)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gearfmu.errors import ParameterError
from gearfmu.postprocess.records import window


# ------------------------------------------------------------------------------------------
# mesh force (Fig. 9)
# ------------------------------------------------------------------------------------------
def static_mesh_force(params) -> float:
    """Static tooth load M10 / R1 [N] of a :class:`~gearfmu.physics.params.GearPairParams` (constant
    part of the driving torque over the base radius), the normalising value of Fig. 9."""
    return float(params.M1.M0 / params.R1)


def mesh_force_ratio(F_mesh, static_force: float) -> np.ndarray:
    """Mesh force history normalised by its static value: ``F_mesh / (M10 / R1)``.

    Parameters
    ----------
    F_mesh : array_like
        Mesh force c_g w' + k_g f(w) of eq. (9) [N].
    static_force : float
        M10 / R1 [N] (:func:`static_mesh_force`); must be non-zero.

    Returns
    -------
    ndarray
    """
    if not (math.isfinite(static_force) and static_force != 0):
        raise ParameterError("static_force", static_force, "finite, non-zero (M10/R1)", "N")
    return np.asarray(F_mesh, dtype=float) / static_force


@dataclass(frozen=True)
class MeshForceStats:
    """Mesh force over a window, normalised by the static value M10/R1 (paper Fig. 9).

    Attributes
    ----------
    max_ratio : float
        Maximum of F / (M10/R1): the quantity plotted in Fig. 9.
    min_ratio, mean_ratio : float
        Minimum and mean of the ratio.
    dynamic_ratio : float
        Half the peak-to-peak ratio.
    contact_loss_fraction : float
        Share of samples with F <= 0 (teeth apart or back-side impacts).
    """

    max_ratio: float
    min_ratio: float
    mean_ratio: float
    dynamic_ratio: float
    contact_loss_fraction: float


def mesh_force_stats(t, F_mesh, static_force: float, *, t_start: float | None = None) -> MeshForceStats:
    """Statistics of the normalised mesh force after ``t_start`` (see :class:`MeshForceStats`).

    Parameters
    ----------
    t : (m,) array_like
        Time [s].
    F_mesh : (m,) array_like
        Mesh force [N].
    static_force : float
        M10 / R1 [N].
    t_start : float, optional
        Start of the window [s].

    Returns
    -------
    MeshForceStats
    """
    _, F = window(t, F_mesh, t_start=t_start)
    r = mesh_force_ratio(F, static_force)
    return MeshForceStats(float(r.max()), float(r.min()), float(r.mean()),
                          float(0.5 * np.ptp(r)), float(np.mean(F <= 0.0)))
