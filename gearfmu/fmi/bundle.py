"""The Python packages an FMU carries in ``resources/``, and its build manifest.

Every gearfmu FMU bundles a copy of the ``gearfmu`` package (so the gear FMUs can import the
kernels) and writes ``resources/gearfmu_bundle.json``: which model, which gearfmu source
(a content hash), which interpreter and site-packages it was built for.

Python keeps one module per name per process. When a process has already imported
``gearfmu`` (a test run, a master written in Python), an FMU loaded into it runs *that*
copy, not the bundled one. :func:`imported_package_mismatch` detects when the two differ, so
the slave can say so in the log instead of silently running other code.

No compiled code is bundled: the kernels of a kernel FMU (:mod:`gearfmu.fmi.shell`) are
compiled on the machine that runs it, once, into the user's cache (``~/.cache/gearfmu/native``,
or ``$GEARFMU_CACHE_DIR``; :mod:`gearfmu.fmi.native.kernel_library`), keyed by the content of
the gearfmu the process imported (this bundled copy in another tool): the first load of the
FMU compiles (a minute or more), later loads, also from other extractions or other tools,
take the library from there.
"""
from __future__ import annotations

import functools
import hashlib
import json
import shutil
import sys
from pathlib import Path

__all__ = ["MANIFEST", "source_hash", "copy_package", "write_manifest", "read_manifest",
           "find_manifest", "imported_package_mismatch"]

MANIFEST = "gearfmu_bundle.json"
"""File name of the build manifest inside ``resources/``."""

_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo", "*.nbi", "*.nbc", "*.so",
                                 ".*")


#: subpackages mapped from the top of the source tree (fmus/, scenarios/): outside the
#: package folder in an editable install, inside it in a wheel, so not hashed
_MAPPED = ("fmus", "scenarios")


def _sources(package_dir: Path):
    package_dir = Path(package_dir)
    return sorted(p for p in package_dir.rglob("*.py") if "__pycache__" not in p.parts
                  and p.relative_to(package_dir).parts[0] not in _MAPPED)


def source_hash(package_dir: str | Path) -> str:
    """SHA-256 (first 16 hex digits) over the relative paths and contents of a package's .py files.

    Parameters
    ----------
    package_dir : str or Path
        Directory of the package (the folder holding ``__init__.py``).
    """
    package_dir = Path(package_dir)
    h = hashlib.sha256()
    for p in _sources(package_dir):
        h.update(p.relative_to(package_dir).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


@functools.cache
def _cached_hash(package_dir: str) -> str:
    # One process imports one gearfmu: hashing it once per process is enough.
    return source_hash(package_dir)


def copy_package(src: str | Path, dest_parent: str | Path) -> Path:
    """Copy a package directory into `dest_parent`, without caches and compiled files."""
    src = Path(src)
    dest = Path(dest_parent) / src.name
    shutil.copytree(src, dest, ignore=_IGNORE)
    return dest


def write_manifest(resources: str | Path, **info) -> Path:
    """Write ``gearfmu_bundle.json`` into a resources directory and return its path."""
    path = Path(resources) / MANIFEST
    path.write_text(json.dumps(info, indent=2, sort_keys=True) + "\n")
    return path


def read_manifest(resources: str | Path) -> dict | None:
    """The manifest of an (extracted) FMU's resources directory, or ``None`` if absent."""
    try:
        return json.loads((Path(resources) / MANIFEST).read_text())
    except (OSError, ValueError):
        return None


def find_manifest(path: str | Path, levels: int = 8) -> Path | None:
    """The ``resources`` directory holding a manifest among the parents of `path`, or ``None``."""
    p = Path(path).resolve()
    for parent in list(p.parents)[:levels]:
        if (parent / MANIFEST).is_file():
            return parent
    return None


def imported_package_mismatch(resources: str | Path | None) -> str | None:
    """Explain why the imported ``gearfmu`` is not the copy bundled in this FMU, or ``None``.

    Parameters
    ----------
    resources : str, Path or None
        The FMU's resources directory (``Fmi2Slave.resources``).

    Returns
    -------
    str or None
        ``None`` when the imported package is the bundled copy or has the same source hash;
        otherwise a one-line explanation for the FMU log.
    """
    manifest = read_manifest(resources) if resources else None
    if not manifest or "gearfmu_hash" not in manifest:
        return None
    pkg = sys.modules.get("gearfmu")
    if pkg is None or not getattr(pkg, "__file__", None):
        return None
    imported = Path(pkg.__file__).resolve().parent
    if imported == (Path(resources) / "gearfmu").resolve():
        return None
    if _cached_hash(str(imported)) == manifest["gearfmu_hash"]:
        return None
    return (f"this process had already imported gearfmu from {imported}, whose source "
            f"differs from the copy bundled in the FMU (gearfmu {manifest.get('gearfmu_version')}"
            f", hash {manifest['gearfmu_hash']}); the FMU runs the imported copy")
