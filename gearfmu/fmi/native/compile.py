"""Compile an FMU's numba kernels to one relocatable object file, no Python inside.

Each kernel of the FMU's :class:`~gearfmu.fmi.native.spec.NativeSpec` becomes a
``numba.cfunc``; its code library's LLVM IR (the function and every njit callee) is parsed
by llvmlite, the kernels' modules are linked into one, and a target machine for the
architecture's baseline CPU (x86-64: ``cpu="x86-64"``, no extra features; not the build
machine's) emits a position-independent object. The entry points keep numba's symbol
names (``cfunc._ZN...``); the generated C layer declares them with asm labels.

This runs in a child process (:func:`compile_in_child`), started with
``NUMBA_CPU_NAME=generic`` (numba then optimises for the baseline, so the IR carries no
host-only instructions) and ``GEARFMU_NUMBA_CACHE=0`` (a kernel loaded from numba's disk
cache has object code only, no IR to link); the build process's own numba state stays as
it was.

Compiled objects are cached by content (:func:`cache_key`: every source of the package and
of the FMU definitions, the definition, numba / llvmlite / Python versions, the machine and
the target CPU) in ``$GEARFMU_CACHE_DIR`` or ``~/.cache/gearfmu/native`` (``$XDG_CACHE_HOME``):
a rebuild from the same sources, also from another environment, takes seconds instead of a
minute. ``GEARFMU_CACHE_DIR=""`` turns the cache off.

Command line (what the child runs)::

    python -m gearfmu.fmi.native.compile DEFINITION OUT.o OUT.json
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

__all__ = ["compile_kernels", "compile_in_child", "TARGET_CPU"]

TARGET_CPU = {"x86_64": "x86-64", "aarch64": "generic"}
"""Baseline CPU of each architecture the objects are compiled for."""


def _signatures():
    from numba import types

    f64p = types.CPointer(types.float64)
    i32p = types.CPointer(types.int32)
    four = types.int32(f64p, i32p, f64p, f64p)
    return {"enter": four, "calc": four,
            "init": types.int32(f64p, i32p, f64p, types.float64, f64p),
            "step": types.int32(f64p, i32p, f64p, types.float64, types.float64, f64p)}


def _baseline(ir: str, cpu: str) -> str:
    ir = re.sub(r'"target-cpu"="[^"]*"', f'"target-cpu"="{cpu}"', ir)
    return re.sub(r'"target-features"="[^"]*"', '"target-features"=""', ir)


def compile_kernels(kernels: dict, obj_path: Path) -> dict:
    """Compile ``{"init": fn, ...}`` to the object `obj_path`; returns ``{kernel: symbol}``."""
    import platform

    import llvmlite.binding as llvm
    from numba import cfunc

    sigs = _signatures()
    unknown = set(kernels) - set(sigs)
    if unknown:
        raise ValueError(f"unknown kernel names {sorted(unknown)} (known: {sorted(sigs)})")
    cpu = os.environ.get("GEARFMU_NATIVE_CPU") or TARGET_CPU.get(platform.machine(), "generic")
    symbols, module = {}, None
    for name, fn in kernels.items():
        c = cfunc(sigs[name], cache=False)(fn)
        symbols[name] = c.native_name
        mod = llvm.parse_assembly(_baseline(c._library.get_llvm_str(), cpu))
        if module is None:
            module = mod
        else:
            module.link_in(mod)
    module.verify()
    target = llvm.Target.from_triple(module.triple)
    tm = target.create_target_machine(cpu=cpu, features="", reloc="pic", codemodel="default",
                                      opt=3)
    Path(obj_path).write_bytes(tm.emit_object(module))
    return symbols


def cache_dir() -> Path | None:
    """Where compiled objects are cached (None: no cache)."""
    env = os.environ.get("GEARFMU_CACHE_DIR")
    if env is not None:
        return Path(env) if env else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gearfmu" / "native"


def cache_key(definition: Path) -> str:
    """SHA-256 of everything that determines the object of `definition`."""
    import hashlib
    import platform

    import llvmlite
    import numba

    import gearfmu
    import gearfmu.fmus
    from .. import bundle

    h = hashlib.sha256()
    for part in (bundle.source_hash(Path(gearfmu.__file__).parent),
                 bundle.source_hash(Path(gearfmu.fmus.__file__).parent),
                 Path(definition).read_text(), numba.__version__, llvmlite.__version__,
                 platform.python_version(), platform.machine(),
                 os.environ.get("GEARFMU_NATIVE_CPU", "")):
        h.update(str(part).encode() + b"\0")
    return h.hexdigest()[:32]


def compile_in_child(definition: Path, obj_path: Path, timeout: float = 900.0) -> dict:
    """Run :func:`main` in a fresh interpreter (or take the object from the cache); returns
    ``{kernel: symbol}``."""
    import shutil

    cache = cache_dir()
    key = cache_key(definition) if cache is not None else None
    if key is not None:
        obj_c, json_c = cache / f"{key}.o", cache / f"{key}.json"
        try:
            symbols = json.loads(json_c.read_text())
            shutil.copyfile(obj_c, obj_path)
            return symbols
        except (OSError, ValueError):
            pass
    symbols = _compile_in_child(definition, obj_path, timeout)
    if key is not None:
        try:
            cache.mkdir(parents=True, exist_ok=True)
            tmp_o, tmp_j = cache / f".{key}-{os.getpid()}.o", cache / f".{key}-{os.getpid()}.json"
            shutil.copyfile(obj_path, tmp_o)
            os.replace(tmp_o, obj_c)
            tmp_j.write_text(json.dumps(symbols))
            os.replace(tmp_j, json_c)                         # the object first, then its index
        except OSError:
            pass                                              # no cache: still built
    return symbols


def _compile_in_child(definition: Path, obj_path: Path, timeout: float) -> dict:
    from ..cbridge import BuildError

    json_path = Path(obj_path).with_suffix(".json")
    env = dict(os.environ, NUMBA_CPU_NAME=os.environ.get("GEARFMU_NATIVE_CPU") or "generic",
               GEARFMU_NUMBA_CACHE="0")
    env.pop("NUMBA_CPU_FEATURES", None)
    proc = subprocess.run([sys.executable, "-m", "gearfmu.fmi.native.compile",
                           str(definition), str(obj_path), str(json_path)],
                          env=env, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise BuildError(f"compiling the numba kernels of {definition} failed "
                         f"(exit {proc.returncode}):\n{proc.stderr[-4000:]}")
    return json.loads(json_path.read_text())


def main(argv=None) -> int:
    from ..build import load_definition
    from .spec import adapter_for

    definition, obj, out = (argv or sys.argv[1:])[:3]
    cls = load_definition(definition)
    spec = adapter_for(cls)
    symbols = compile_kernels(spec.kernels(), Path(obj))
    Path(out).write_text(json.dumps(symbols))
    return 0


if __name__ == "__main__":
    sys.exit(main())
