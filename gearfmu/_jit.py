"""The one place where gearfmu configures numba.

Every kernel is compiled with :func:`jit` (numba ``njit``, cached on disk, no fastmath:
results must be reproducible bit for bit between runs and equal to the pure-Python twins).

Cache invalidation. numba keys a cached function by its own source file only, so a cached
caller (the integrator, which inlines every model's right-hand side) would survive a change
in a callee in another module and run stale code. gearfmu therefore stamps every cached
kernel with a hash of all kernel sources (:func:`kernel_source_stamp`): any change in any of
them recompiles all of them. ``GEARFMU_NUMBA_CACHE=0`` disables the disk cache altogether.

The cache is only a cache: a read or write of it that fails (a full disk, a file-size limit, a
folder without write permission) costs a compilation, never the run. numba raises such an
OSError into the call being compiled (its guard swallows only Windows' EACCES);
:func:`_install_io_guard` turns it into one :class:`CacheWarning` per process, naming the
folder and the reason.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import warnings
from functools import lru_cache
from pathlib import Path

from numba import njit

CACHE = os.environ.get("GEARFMU_NUMBA_CACHE", "1") != "0"

_ROOT = Path(__file__).resolve().parent
#: the sources whose kernels call each other (hashed together)
_KERNEL_SOURCES = ("_jit.py", "physics", "integrate", "models")


@lru_cache(maxsize=None)
def kernel_source_stamp(root: str | None = None) -> str:
    """SHA-256 over the kernel sources of the gearfmu package at ``root`` (default: this one)."""
    base = Path(root) if root else _ROOT
    h = hashlib.sha256()
    for entry in _KERNEL_SOURCES:
        p = base / entry
        files = [p] if p.is_file() else sorted(p.rglob("*.py")) if p.is_dir() else []
        for f in files:
            if "__pycache__" in f.parts:
                continue
            h.update(str(f.relative_to(base)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def _package_root_of(py_file: str) -> Path | None:
    """The gearfmu package directory containing ``py_file`` (this tree or a bundled copy)."""
    p = Path(py_file).resolve()
    for parent in p.parents:
        if (parent / "_jit.py").is_file() and parent.name == "gearfmu":
            return parent
    return None


def _install_locators():
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    if any(getattr(c, "_gearfmu", False) for c in impl._locator_classes):
        return

    def stamped(base):
        class Locator(base):
            _gearfmu = True

            def get_source_stamp(self):
                return (super().get_source_stamp(), kernel_source_stamp(str(self._gearfmu_root)))

            @classmethod
            def from_function(cls, py_func, py_file):
                root = _package_root_of(py_file)
                if root is None:
                    return None
                self = super().from_function(py_func, py_file)
                if self is not None:
                    self._gearfmu_root = root
                return self

        Locator.__name__ = f"Gearfmu{base.__name__}"
        return Locator

    # after a locator an FMU bundle installed for itself (gearfmu.fmi.numba_cache), if any
    pos = sum(1 for c in impl._locator_classes if c.__name__ == "BundleCacheLocator")
    for base in reversed((caching.InTreeCacheLocator, caching.UserWideCacheLocator)):
        impl._locator_classes.insert(pos, stamped(base))


class CacheWarning(UserWarning):
    """numba's disk cache could not be read or written; kernels compile in memory."""


def _install_io_guard():
    """Make numba's cache I/O errors warnings (module docstring)."""
    from numba.core import caching

    if getattr(caching.Cache, "_gearfmu_guard", False):
        return
    warned = []

    @contextlib.contextmanager
    def guard(self):
        try:
            yield
        except OSError as e:
            if not warned:
                warned.append(True)
                warnings.warn(CacheWarning(
                    f"numba's kernel cache in {self._cache_path} cannot be used "
                    f"({e.strerror or e}); kernels compile in memory and the run goes on"),
                    stacklevel=2)

    caching.Cache._guard_against_spurious_io_errors = guard
    caching.Cache._gearfmu_guard = True


if CACHE:
    _install_locators()
    _install_io_guard()


def jit(fn=None, **kw):
    """``numba.njit`` with gearfmu's defaults (cache on unless GEARFMU_NUMBA_CACHE=0)."""
    kw.setdefault("cache", CACHE)
    kw.setdefault("fastmath", False)
    if fn is None:
        return lambda f: njit(**kw)(f)
    return njit(**kw)(fn)
