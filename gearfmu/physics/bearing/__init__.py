"""Oil journal bearings: film-force kernels (numba) and the SI :class:`JournalBearing`.

* :mod:`gearfmu.physics.bearing.kernels`: dimensionless, allocation-free numba kernels
  ``finite_force_nd``, ``short_force_nd``, ``film_force_nd`` (ids ``FINITE``, ``SHORT``);
  each kernel's ``.py_func`` is its plain-Python twin.
* :mod:`gearfmu.physics.bearing.journal`: :class:`JournalBearing` (force, static equilibrium,
  eight linearised coefficients, Sommerfeld number).

References: Childs, Moes & van Leeuwen, ASME J. Lubr. Technol. 99 (1977) 198-214;
Theodossiades & Natsiavas, J. Sound Vib. 243(4) (2001), section 2.
"""
from gearfmu.physics.bearing.journal import MODELS, EquilibriumError, JournalBearing
from gearfmu.physics.bearing.kernels import FINITE, SHORT, film_force_nd, finite_force_nd, short_force_nd

__all__ = ["JournalBearing", "EquilibriumError", "MODELS", "FINITE", "SHORT",
           "film_force_nd", "finite_force_nd", "short_force_nd"]
