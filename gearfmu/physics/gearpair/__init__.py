"""The gear-pair models: six-DOF free rotation (eq. 12) and five-DOF prescribed speed (eq. 18).

:mod:`.kernels` holds the numba right-hand sides (normalised, eq. 13); :mod:`.model` the SI
classes. The classes are imported lazily: the integrator imports the kernels (through
:mod:`gearfmu.physics.rhs`) and the classes import the integrator.
"""
_PUBLIC = ("GearPair5", "GearPair6", "GearPairModel", "LinearBearing", "Solution", "pack",
           "STATE5", "STATE6", "OUTPUTS", "PORTS", "simulate_model")
__all__ = list(_PUBLIC)


def __getattr__(name):
    if name in _PUBLIC:
        from gearfmu.physics.gearpair import model
        return getattr(model, name)
    raise AttributeError(name)
