"""Journal orbits of the gear centres, normalised by the clearance (paper Figs. 11, 12)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gearfmu.errors import ParameterError
from gearfmu.postprocess.records import columns, window


# ------------------------------------------------------------------------------------------
# orbits
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Orbit:
    """A gear-centre orbit normalised by the radial clearance: U = u/Cr, V = v/Cr.

    Attributes
    ----------
    t : ndarray
        Time [s].
    U, V : ndarray
        Normalised displacements normal to and along the line of action.
    """

    t: np.ndarray
    U: np.ndarray
    V: np.ndarray

    @property
    def eccentricity(self) -> np.ndarray:
        """Eccentricity ratio |(U, V)| along the orbit (1 = the journal touches the sleeve)."""
        return np.hypot(self.U, self.V)

    @property
    def max_eccentricity(self) -> float:
        """Largest eccentricity ratio reached."""
        return float(self.eccentricity.max())

    @property
    def centre(self) -> tuple[float, float]:
        """Mean position (U, V)."""
        return float(self.U.mean()), float(self.V.mean())

    @property
    def amplitude(self) -> float:
        """Largest distance from the mean position (the orbit's radius for a circular whirl)."""
        cu, cv = self.centre
        return float(np.hypot(self.U - cu, self.V - cv).max())

    @property
    def peak_to_peak(self) -> tuple[float, float]:
        """Peak-to-peak excursions of U and V (the paper's response diagrams plot these)."""
        return float(np.ptp(self.U)), float(np.ptp(self.V))


def orbit(t, u, v, clearance: float, *, t_start: float | None = None) -> Orbit:
    """The orbit (u, v) / Cr of one gear centre after ``t_start``.

    Parameters
    ----------
    t, u, v : (m,) array_like
        Time [s] and displacements [m].
    clearance : float
        Radial clearance Cr [m].
    t_start : float, optional
        Start of the analysed window [s] (skip the transient).

    Returns
    -------
    Orbit
    """
    if not clearance > 0:
        raise ParameterError("clearance", clearance, "> 0", "m")
    t, u, v = window(t, u, v, t_start=t_start)
    return Orbit(t, u / clearance, v / clearance)


def gear_orbits(record, clearance: float, *, t_start: float | None = None,
                prefix: str = "") -> tuple[Orbit, Orbit]:
    """Orbits of both gear centres, normalised by Cr (columns ``u1, v1, u2, v2``).

    Parameters
    ----------
    record : Solution, mapping or structured array
        See :func:`columns`.
    clearance : float
        Radial clearance Cr [m].
    t_start : float, optional
        Start of the analysed window [s].
    prefix : str
        Column prefix of a co-simulation record (e.g. ``"gear."``).

    Returns
    -------
    (Orbit, Orbit)
        Driving gear, driven gear.
    """
    t, u1, v1, u2, v2 = columns(record, "time", "u1", "v1", "u2", "v2", prefix=prefix)
    return (orbit(t, u1, v1, clearance, t_start=t_start), orbit(t, u2, v2, clearance, t_start=t_start))
