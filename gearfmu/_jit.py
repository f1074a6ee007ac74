"""The one place where gearfmu configures numba.

``GEARFMU_NUMBA_CACHE=0`` disables the on-disk cache (useful while editing kernels: numba
does not invalidate a cached function when a function it calls, in another module, changes).
"""
import os

from numba import njit

CACHE = os.environ.get("GEARFMU_NUMBA_CACHE", "1") != "0"


def jit(fn=None, **kw):
    """``numba.njit`` with gearfmu's defaults (cache on, no fastmath: results must be
    reproducible bit for bit between runs and equal to the pure-Python twins)."""
    kw.setdefault("cache", CACHE)
    kw.setdefault("fastmath", False)
    if fn is None:
        return lambda f: njit(**kw)(f)
    return njit(**kw)(fn)
