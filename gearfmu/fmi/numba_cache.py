"""A numba cache location that survives fresh FMU extractions.

Where numba (0.68) puts the ``@njit(cache=True)`` cache of a kernel module imported from an
FMU, measured (see ``tests/test_fmi_infra.py::test_numba_cache_is_reused_across_extractions``):

* by default: ``<unzipdir>/resources/<package>/__pycache__`` (numba's in-tree locator).
  A host that extracts the FMU once and reuses the directory reuses the cache (numba's
  source stamp is a content hash, so re-extracting into the *same* directory is fine too);
  fmpy's ``simulate_fmu`` extracts into a fresh temporary directory each time and so
  recompiles every time.
* ``NUMBA_CACHE_DIR`` does not help: numba keys that cache by the source file's directory
  path, which differs for every extraction.
* with :func:`install` (what an FMU with ``uses_numba = True`` does before importing its
  kernels): kernels of an FMU bundle are cached under :func:`cache_root`, keyed by the
  module's path inside the bundle and a hash of its source, so every extraction of the same
  source shares one cache.

``cache_root()`` is ``$GEARFMU_NUMBA_CACHE_DIR`` if set, else ``$NUMBA_CACHE_DIR/gearfmu``,
else ``$XDG_CACHE_HOME/gearfmu/numba`` or ``~/.cache/gearfmu/numba``. If it cannot be
created, numba falls back to its own locators.

This uses numba's cache-locator interface (``numba.core.caching._CacheLocator`` and
``CacheImpl._locator_classes``), which is internal: the test above pins the behaviour.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

from gearfmu.fmi import bundle

__all__ = ["install", "cache_root", "BundleCacheLocator"]


def cache_root() -> Path:
    """Directory under which FMU-bundled kernels are cached (see module docstring)."""
    if os.environ.get("GEARFMU_NUMBA_CACHE_DIR"):
        return Path(os.environ["GEARFMU_NUMBA_CACHE_DIR"])
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / "gearfmu"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gearfmu" / "numba"


def _make_locator_class():
    from numba.core.caching import _CacheLocator, _SourceFileBackedLocatorMixin

    class BundleCacheLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
        """Cache kernels of an FMU bundle by content, not by extraction path."""

        def __init__(self, py_func, py_file, resources):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            rel = Path(py_file).resolve().relative_to(Path(resources).resolve())
            self._package_root = Path(resources).resolve() / "gearfmu"
            digest = hashlib.sha256(Path(py_file).read_bytes()).hexdigest()[:16]
            self._cache_path = str(cache_root() / f"{'.'.join(rel.with_suffix('').parts)}-{digest}")

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            # every kernel of the bundle is stamped with the hash of all its kernel
            # sources: a cached integrator must not outlive a change in a model it inlines
            from gearfmu._jit import kernel_source_stamp
            return (super().get_source_stamp(), kernel_source_stamp(str(self._package_root)))

        @classmethod
        def from_function(cls, py_func, py_file):
            if not os.path.isfile(py_file):
                return None
            resources = bundle.find_manifest(py_file)
            if resources is None:
                return None  # not inside an FMU: numba's own locators apply
            self = cls(py_func, py_file, resources)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    return BundleCacheLocator


BundleCacheLocator = None
"""The locator class (created by :func:`install`, so that importing this module does not
import numba)."""


def install() -> type:
    """Put ``BundleCacheLocator`` first in numba's locator list (idempotent).

    Must run before the kernel modules are imported: numba picks the locator when a
    ``cache=True`` function is decorated.

    Returns
    -------
    type
        The locator class.
    """
    global BundleCacheLocator
    from numba.core import caching

    if BundleCacheLocator is None:
        BundleCacheLocator = _make_locator_class()
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # name before 0.60
    locators = impl._locator_classes
    if not any(getattr(c, "__name__", "") == "BundleCacheLocator"
               and c.__module__ == __name__ for c in locators):
        locators.insert(0, BundleCacheLocator)
    return BundleCacheLocator
