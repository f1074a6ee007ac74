"""The gear-pair models: six-DOF free rotation (eq. 12) and five-DOF prescribed speed (eq. 18).

The SI classes are imported lazily: the integrator imports this package's numba kernels
(:mod:`.rhs`) and the classes import the integrator.
"""
_PUBLIC = ("GearPair5", "GearPair6", "LinearBearing", "Solution", "pack", "STATE5", "STATE6", "OUTPUTS")
__all__ = list(_PUBLIC)


def __getattr__(name):
    if name in _PUBLIC:
        from . import gearpair
        return getattr(gearpair, name)
    raise AttributeError(name)
