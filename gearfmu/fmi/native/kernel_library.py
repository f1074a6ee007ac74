"""The kernels of a kernel FMU as a small shared library, for the pythonfmu backend.

The kernel shell (:mod:`gearfmu.fmi.shell`) runs an FMU's native kernels in its own
process. Compiling them there with numba costs every process that loads the FMU the
compile time (GearPair6 about 11 s, FlexibleTrain about 60 s). Instead, :func:`load` takes
the linux64 object that the native FMU links (:func:`gearfmu.fmi.native.compile.compile_in_child`:
compiled once in a child process, cached by content), links it with ``runtime.c`` (the
allocator and the error flag of the native binary) and a few generated lines of C into a
shared library of the kernels only, caches that library too and binds its entry points with
ctypes. Each entry point ``gearfmu_shell_<kernel>`` calls its kernel as ``fmi2_layer.c``
does (the error flag cleared, the kernel, ``KERNEL_INTERNAL`` = 3 if the flag was raised on
numba's error path): the shell runs the native binary's machine code, so both backends
compute the same bits.

The cache is the native objects' (:func:`gearfmu.fmi.native.compile.cache_dir`:
``$GEARFMU_CACHE_DIR``, else the user cache ``~/.cache/gearfmu/native``): the library
``<key>.so`` and its index ``<key>.so.json`` (the kernels it holds, the SHA-256 of its
bytes), where the key covers the object's key (:func:`~gearfmu.fmi.native.compile.cache_key`:
the package's sources, this module's among them, the definition, the numba / llvmlite /
Python versions, the frozen parameters' values) and ``runtime.c``. Both are written whole
or not at all (:mod:`gearfmu.atomicio`), the library first and its index last; a library
whose bytes are not those of its index (a partial or corrupted file) is linked again, and a
cached object the linker refuses is compiled again. A pythonfmu FMU run in another tool
uses the same user cache: its first load compiles (a minute or more), later loads take
about a second.

:func:`load` raises :class:`Unavailable` (the reason in one line) where this cannot be done:
not Linux, no C compiler, the cache turned off (``GEARFMU_CACHE_DIR=""``), a class not
defined in a definition file, a failed compile or link. The shell then compiles the kernels
in process with numba and says so in the FMU log.
"""
from __future__ import annotations

import collections
import ctypes
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from gearfmu.atomicio import write_bytes, write_text
from gearfmu.errors import BuildError
from .build import RUNTIME_SOURCE, find_compiler
from .compile import cache_dir, cache_key, compile_in_child, kernel_signatures

__all__ = ["load", "definition_file", "Unavailable", "stats", "PREFIX"]

PREFIX = "gearfmu_shell_"
"""Name prefix of the library's entry points (the only symbols it exports)."""

stats = collections.Counter()
"""What :func:`load` did in this process: ``compiled`` (kernel objects compiled in a child
process), ``linked`` (libraries linked and filed in the cache), ``cached`` (libraries taken
from the cache)."""

_C = {"float64*": "double *", "int32*": "int32_t *", "float64": "double"}
_CTYPES = {"float64*": ctypes.POINTER(ctypes.c_double), "int32*": ctypes.POINTER(ctypes.c_int32),
           "float64": ctypes.c_double}


class Unavailable(Exception):
    """The kernels cannot be loaded from a library here (the message says why)."""


def definition_file(cls) -> Path | None:
    """The definition script of the FMU class `cls` (the file of its module), or None."""
    module = sys.modules.get(cls.__module__)
    path = getattr(module, "__file__", None)
    return Path(path) if path and path.endswith(".py") and Path(path).is_file() else None


def load(cls, frozen: tuple = ()) -> dict:
    """``{kernel: ctypes function}`` of FMU class `cls`, its frozen parameters at the values
    `frozen` (``((name, value), ...)``; none: their start values), from the cached library
    (linked first if it is not there); :class:`Unavailable` if that cannot be done here."""
    if not sys.platform.startswith("linux"):
        raise Unavailable(f"kernel libraries are built on Linux only (this is {sys.platform})")
    cache = cache_dir()
    if cache is None:
        raise Unavailable("the kernel cache is turned off (GEARFMU_CACHE_DIR is empty)")
    definition = definition_file(cls)
    if definition is None:
        raise Unavailable(f"{cls.__name__} is not defined in a definition file")
    frozen = tuple(frozen)
    try:
        key = cache_key(definition, "linux64", frozen)
        lib_key = hashlib.sha256(f"{key}\0".encode() + RUNTIME_SOURCE.read_bytes()).hexdigest()[:32]
    except (OSError, ImportError) as e:
        raise Unavailable(f"the sources of {cls.__name__} cannot be read: {e}") from None
    so, index = cache / f"{lib_key}.so", cache / f"{lib_key}.so.json"
    kernels = _indexed(so, index)
    if kernels is not None:
        try:
            fns = _bind(ctypes.CDLL(str(so)), kernels)
            stats["cached"] += 1
            return fns
        except (OSError, AttributeError, KeyError):
            pass                                  # does not load: linked again below
    try:
        cc = find_compiler()
    except BuildError:
        raise Unavailable("no C compiler to link the kernel library with (none of $CC, cc, "
                          "gcc, clang is on PATH)") from None
    with tempfile.TemporaryDirectory(prefix="gearfmu_shell_") as tmp:
        tmp = Path(tmp)
        try:
            kernels = _link(cc, definition, frozen, cache / f"{key}.o", tmp)
        except (BuildError, OSError, subprocess.SubprocessError) as e:
            raise Unavailable(f"the kernels of {definition.name} could not be built: "
                              f"{str(e)[-2000:]}") from None
        data = (tmp / "kernels.so").read_bytes()
        try:
            cache.mkdir(parents=True, exist_ok=True)
            write_bytes(so, data)
            write_text(index, json.dumps({"kernels": kernels,
                                          "sha256": hashlib.sha256(data).hexdigest()}))
        except OSError:
            so = tmp / "kernels.so"               # not filed: loaded from here, this once
        stats["linked"] += 1
        try:
            return _bind(ctypes.CDLL(str(so)), kernels)
        except (OSError, AttributeError) as e:
            raise Unavailable(f"the kernel library {so} does not load: {e}") from None


def _indexed(so: Path, index: Path):
    """The kernels of the cached library `so` if its bytes are those its index says."""
    try:
        meta = json.loads(index.read_text())
        if hashlib.sha256(so.read_bytes()).hexdigest() == meta["sha256"]:
            return list(meta["kernels"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return None


def _link(cc: str, definition: Path, frozen: tuple, cached_object: Path, tmp: Path) -> list:
    """Link the kernels of `definition` into ``tmp/kernels.so``; their names. An object
    from the cache that does not link is dropped from the cache and compiled again."""
    for attempt in (1, 2):
        was_cached = cached_object.is_file()
        symbols = compile_in_child(definition, {"linux64": tmp / "kernels.o"}, frozen=frozen)
        if not was_cached:
            stats["compiled"] += 1
        (tmp / "runtime.c").write_bytes(RUNTIME_SOURCE.read_bytes())
        (tmp / "entry.c").write_text(entry_points(symbols))
        (tmp / "exports.map").write_text(f"{{\n  global: {PREFIX}*;\n  local: *;\n}};\n")
        # the linux64 binary's flags (gearfmu.fmi.native.build): hidden but for the entry
        # points, the kernels bound to this runtime.c (-Bsymbolic), nothing undefined
        cmd = cc.split() + ["-shared", "-fPIC", "-O2", "-std=gnu11", "-fvisibility=hidden",
                            "runtime.c", "entry.c", "kernels.o", "-o", "kernels.so",
                            "-Wl,--version-script=exports.map", "-Wl,-Bsymbolic",
                            "-Wl,-z,defs", "-s", "-lm"]
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        if proc.returncode == 0:
            return sorted(symbols)
        if not was_cached or attempt == 2:
            raise BuildError(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n"
                             f"{proc.stderr[-2000:]}")
        for stale in (cached_object, cached_object.with_suffix(".json")):
            stale.unlink(missing_ok=True)               # compiled again on the second pass


def entry_points(symbols: dict) -> str:
    """C source of the library's entry points: ``gearfmu_shell_<kernel>`` for each kernel
    ``{kernel: symbol}``, with the kernel ABI's signature (:func:`kernel_signatures`)."""
    sigs = kernel_signatures()
    lines = ["#include <stdint.h>", "int gf_take_python_error(void);   /* runtime.c */",
             "#define KERNEL_INTERNAL 3   /* layer.h */"]
    for name, sym in sorted(symbols.items()):
        types = [_C[str(a)] for a in sigs[name].args]
        params = ", ".join(f"{t} a{j}" for j, t in enumerate(types))
        args = ", ".join(f"a{j}" for j in range(len(types)))
        lines += [f"extern int32_t gf_kernel_{name}({', '.join(types)}) __asm__({json.dumps(sym)});",
                  f"__attribute__((visibility(\"default\"))) int32_t {PREFIX}{name}({params}) {{",
                  "    int32_t st;",
                  "    gf_take_python_error();",
                  f"    st = gf_kernel_{name}({args});",
                  "    return gf_take_python_error() ? KERNEL_INTERNAL : st;",
                  "}"]
    return "\n".join(lines) + "\n"


def _bind(lib, kernels) -> dict:
    sigs = kernel_signatures()
    fns = {}
    for name in kernels:
        fn = getattr(lib, PREFIX + name)
        fn.restype = ctypes.c_int32
        fn.argtypes = [_CTYPES[str(a)] for a in sigs[name].args]
        fns[name] = fn
    return fns
