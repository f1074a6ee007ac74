"""Compile an FMU's numba kernels to one relocatable object file, no Python inside.

Each kernel of the FMU's :class:`~gearfmu.fmi.native.spec.NativeSpec` becomes a
``numba.cfunc``; its code library's LLVM IR (the function and every njit callee) is parsed
by llvmlite, the kernels' modules are linked into one, and a target machine for the
architecture's baseline CPU (x86-64: ``cpu="x86-64"``, no extra features; not the build
machine's) emits a position-independent object. The entry points keep numba's symbol
names (``cfunc._ZN...``); the generated C layer declares them with asm labels. The IR must
be strict IEEE arithmetic (:func:`strict_fp`: no fast-math flag, no fma / fmuladd; and the
kernels call no libm transcendental, :mod:`gearfmu.physics.fmath`), so that it rounds
alike on every target: the linux64 and win64 objects compute the same bits.

One object per FMU platform (:data:`TRIPLES`): ``linux64`` is the module as numba wrote
it (ELF); for ``win64`` the same IR is retargeted (:func:`retarget`: the triple
``x86_64-pc-windows-gnu``, no datalayout and no target-cpu / target-features attributes,
the data layout of a target machine for that triple) and emitted as COFF; for
``aarch64-linux`` the same with ``aarch64-unknown-linux-gnu`` and the ``generic`` CPU,
emitted as an AArch64 ELF object. The kernels are compiled by numba once; every platform's
object comes from the same IR.

No fused multiply-add on any target: AArch64 has ``fmadd`` in its base instruction set, but
LLVM fuses a multiply and an add only where the IR allows it (an ``llvm.fmuladd`` /
``llvm.fma`` call or a ``contract`` / ``fast`` flag, which :func:`strict_fp` refuses) or
where the target machine is told to fuse everything (``-fp-contract=fast``, not an option
llvmlite sets: its target machines keep LLVM's default, fusing ``fmuladd`` only);
tests/test_aarch64.py checks the object holds no fused instruction.

This runs in a child process (:func:`compile_in_child`), started with
``NUMBA_CPU_NAME=generic`` (numba then optimises for the baseline, so the IR carries no
host-only instructions) and ``GEARFMU_NUMBA_CACHE=0`` (a kernel loaded from numba's disk
cache has object code only, no IR to link); the build process's own numba state stays as
it was.

Compiled objects are cached by content (:func:`cache_key`: every source of the package
but the link step's and of the FMU definitions, the definition, numba / llvmlite / Python
versions, the machine, the target CPU and the platform) in ``$GEARFMU_CACHE_DIR`` or
``~/.cache/gearfmu/native`` (``$XDG_CACHE_HOME``):
a rebuild from the same sources, also from another environment, takes seconds instead of a
minute. ``GEARFMU_CACHE_DIR=""`` turns the cache off. Two processes missing the same object
(two test workers, two builds on a cold cache) compile it once: the compile holds a lock per
key in the folder next to the cache (:func:`lock_dir`), and the one that waited takes the
object from the cache.

What the child compiles: numba's optimised IR only, no machine code for its JIT
(:func:`_without_machine_code`), and each model-id dispatcher of the integrators only for the
models the FMU's kernels call it with (:func:`only_the_models_called`).

The child imports the ``gearfmu`` this process imported (the one :func:`cache_key` hashed:
its folder first on ``PYTHONPATH``, then this process's ``sys.path``) and runs in
:func:`python_executable`, also when this process is a Python embedded in another program
(a pythonfmu FMU in a C host). ``frozen``: the values of the parameters the native build
fixes (``NativeSpec.frozen``) when they are not their start values; the kernel shell
(:mod:`gearfmu.fmi.shell`) compiles its kernels for other values this way.

Command line (what the child runs)::

    python -m gearfmu.fmi.native.compile [--frozen=JSON] DEFINITION OUT.json PLATFORM=OUT.o...
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

__all__ = ["compile_kernels", "compile_in_child", "kernel_signatures", "TARGET_CPU", "TRIPLES",
           "retarget", "strict_fp", "cache_dir", "cache_key", "lock_dir", "python_executable"]

TARGET_CPU = {"x86_64": "x86-64", "aarch64": "generic"}
"""Baseline CPU of each architecture the objects are compiled for."""

TRIPLES = {"linux64": None, "win64": "x86_64-pc-windows-gnu",
           "aarch64-linux": "aarch64-unknown-linux-gnu"}
"""LLVM target triple of each FMU platform (None: the module's own, i.e. the build
machine's). ``aarch64-linux`` is compiled for the ``generic`` AArch64 CPU (ARMv8-A, no
optional extension). Not buildable here but the same way: ``darwin64`` ``x86_64-apple-darwin``,
``aarch64-darwin`` ``arm64-apple-darwin`` (Mach-O objects, linked with clang / ld64)."""


def kernel_signatures() -> dict:
    """numba signatures of the kernel ABI (fmi2_layer.c): ``{"enter": sig, ...}``."""
    from numba import types

    f64p = types.CPointer(types.float64)
    i32p = types.CPointer(types.int32)
    four = types.int32(f64p, i32p, f64p, f64p)
    return {"enter": four, "calc": four, "restore": four,
            "deriv": types.int32(f64p, i32p, f64p, f64p, f64p),
            "init": types.int32(f64p, i32p, f64p, types.float64, f64p),
            "step": types.int32(f64p, i32p, f64p, types.float64, types.float64, f64p)}


#: fast-math flags and fused multiply-add intrinsics: either lets LLVM round differently on
#: another target or CPU (docs/physics.md section 8); the kernels are compiled without them
_NOT_STRICT = re.compile(r"\b(?:f(?:add|sub|mul|div|rem|neg|cmp)|call)\s+(?:(?:fast|contract|reassoc|"
                         r"nnan|ninf|nsz|arcp|afn)\s+)+|@llvm\.fmuladd\.|@llvm\.fma\.")


def strict_fp(ir: str) -> str:
    """`ir` if it holds no fast-math flag and no fma / fmuladd intrinsic (then every target
    rounds each operation as IEEE 754 says); ValueError naming the first offending line."""
    m = _NOT_STRICT.search(ir)
    if m:
        line = ir[ir.rfind("\n", 0, m.start()) + 1:ir.find("\n", m.end())]
        raise ValueError(f"kernel IR is not strict IEEE arithmetic: {line.strip()[:200]!r}")
    return ir


def _baseline(ir: str, cpu: str) -> str:
    ir = re.sub(r'"target-cpu"="[^"]*"', f'"target-cpu"="{cpu}"', ir)
    return re.sub(r'"target-features"="[^"]*"', '"target-features"=""', ir)


#: x86 condition codes of ``llvm.x86.atomic.<op>.cc`` (X86 back end, X86BaseInfo.h): the
#: test of the flags after ``lock sub``, as a comparison of the old value with the operand
_X86_CC = {4: "eq", 5: "ne"}        # COND_E: the new value is 0; COND_NE: it is not
_X86_ATOMIC_CC = re.compile(r"^(\s*)(%[\w.\"]+) = (?:tail )?call i8 @llvm\.x86\.atomic\.sub\.cc\."
                            r"(i\d+)\(ptr(?: nonnull)? (%[\w.\"]+), i\d+ ([^,]+), i32 (\d+)\)\s*$",
                            re.M)


def _portable_atomics(ir: str) -> str:
    """`ir` without x86 atomic intrinsics. Where numba's JIT compiled the IR for x86-64
    before it is taken (a numba without the internals :func:`_without_machine_code`
    replaces), LLVM's atomic expansion for x86 rewrote NRT_decref's
    ``atomicrmw sub`` + ``icmp`` into ``llvm.x86.atomic.sub.cc`` (a ``lock sub`` setting
    flags), which no other back end knows; put back as the generic ``atomicrmw sub``
    (sequentially consistent, as ``lock`` is) and the comparison its condition code
    means. ValueError for any other x86 intrinsic."""
    def generic(m):
        pad, res, ty, ptr, val, cc = m.groups()
        if int(cc) not in _X86_CC:
            raise ValueError(f"x86 atomic condition code {cc} not known: {m[0].strip()!r}")
        old = f'%"{res.strip("%").strip(chr(34))}.old"'
        cmp = f'%"{res.strip("%").strip(chr(34))}.cc"'
        return (f"{pad}{old} = atomicrmw sub ptr {ptr}, {ty} {val} seq_cst\n"
                f"{pad}{cmp} = icmp {_X86_CC[int(cc)]} {ty} {old}, {val}\n"
                f"{pad}{res} = zext i1 {cmp} to i8")
    ir = _X86_ATOMIC_CC.sub(generic, ir)
    ir = re.sub(r"^declare .*@llvm\.x86\.atomic\.sub\.cc\..*\n", "", ir, flags=re.M)
    m = re.search(r".*@llvm\.x86\..*", ir)
    if m:
        raise ValueError(f"kernel IR calls an x86 intrinsic: {m[0].strip()[:200]!r}")
    return ir


def retarget(ir: str, triple: str) -> str:
    """LLVM IR `ir` for another target `triple`: its triple replaced, its datalayout and
    the functions' target-cpu / target-features attributes dropped (the data layout is set
    from the target machine after parsing); for a target that is not x86, its x86 atomic
    intrinsics made generic (:func:`_portable_atomics`)."""
    if not triple.startswith("x86_64"):
        ir = _portable_atomics(ir)
    ir = re.sub(r'^target triple = "[^"]*"', f'target triple = "{triple}"', ir, flags=re.M)
    ir = re.sub(r'^target datalayout = "[^"]*"\n', "", ir, flags=re.M)
    ir = re.sub(r' ?"target-cpu"="[^"]*"', "", ir)
    return re.sub(r' ?"target-features"="[^"]*"', "", ir)


def compile_kernels(kernels: dict, objects: dict) -> dict:
    """Compile ``{"init": fn, ...}`` to one object per platform (``objects``: ``{platform:
    path}``, platforms of :data:`TRIPLES`); returns ``{kernel: symbol}`` (the same names on
    every platform)."""
    import platform

    import llvmlite.binding as llvm
    from numba import cfunc

    sigs = kernel_signatures()
    unknown = set(kernels) - set(sigs)
    if unknown:
        raise ValueError(f"unknown kernel names {sorted(unknown)} (known: {sorted(sigs)})")
    bad = set(objects) - set(TRIPLES)
    if bad:
        raise ValueError(f"unknown platforms {sorted(bad)} (known: {sorted(TRIPLES)})")
    cpu = os.environ.get("GEARFMU_NATIVE_CPU") or TARGET_CPU.get(platform.machine(), "generic")
    symbols, irs = {}, []
    with _without_machine_code():
        for name, fn in kernels.items():
            c = cfunc(sigs[name], cache=False)(fn)
            symbols[name] = c.native_name
            irs.append(strict_fp(c._library.get_llvm_str()))
    if any(TRIPLES[p] and not TRIPLES[p].startswith("x86_64") for p in objects):
        llvm.initialize_all_targets()        # numba registers the x86 back end only
        llvm.initialize_all_asmprinters()
    for plat, obj_path in objects.items():
        triple = TRIPLES[plat]
        tcpu = cpu                       # the target's baseline, whatever builds it
        if triple is not None and not os.environ.get("GEARFMU_NATIVE_CPU"):
            tcpu = TARGET_CPU.get(triple.split("-")[0], "generic")
        module = None
        for ir in irs:
            mod = llvm.parse_assembly(_baseline(ir, tcpu) if triple is None
                                      else retarget(ir, triple))
            if module is None:
                module = mod
            else:
                module.link_in(mod)
        target = llvm.Target.from_triple(triple or module.triple)
        tm = target.create_target_machine(cpu=tcpu, features="", reloc="pic",
                                          codemodel="default", opt=3)
        if triple is not None:
            module.triple = triple
            module.data_layout = str(tm.target_data)
        module.verify()
        Path(obj_path).write_bytes(tm.emit_object(module))
    return symbols


#: numba internals :func:`_without_machine_code` replaces (numba 0.59-0.69)
_JIT_HOOKS = (("JITCPUCodegen", "_add_module"), ("JITCPUCodegen", "set_env"),
              ("JITCodeLibrary", "_finalize_specific"),
              ("JITCodeLibrary", "get_pointer_to_function"))


def _without_machine_code():
    """A context in which numba compiles to optimised LLVM IR only, without emitting machine
    code for its JIT. The objects need the IR alone; numba's JIT would otherwise emit machine
    code for every library it finalises (each cfunc and each njit callee, its callees linked
    in), about a sixth of the compile's CPU time, and its code generator would rewrite the
    IR in place (x86 intrinsics such as ``llvm.x86.atomic.sub.cc``, :func:`_portable_atomics`).
    Inside it a library is optimised as before, its module is not handed to the execution
    engine, and function addresses are a placeholder: nothing compiled in the context can be
    called, so it is used in the compile child only (:func:`main`), which exits after writing
    the objects. numba's runtime (NRT) is initialised first, with real addresses. Where
    numba lacks one of the replaced internals (:data:`_JIT_HOOKS`), nothing is replaced."""
    import contextlib

    from numba.core import codegen as cg

    if not all(name in vars(getattr(cg, cls, object)) for cls, name in _JIT_HOOKS) or \
            not hasattr(cg.JitEngine, "_load_defined_symbols"):
        return contextlib.nullcontext()
    from numba.core.registry import cpu_target
    from numba.core.runtime import nrt

    nrt.rtsys.initialize(cpu_target.target_context)

    def add_module(self, module):           # the symbols recorded, the module kept here
        self._engine._load_defined_symbols(module)

    def address(self, name):                # a placeholder for a defined symbol, else 0
        self._ensure_finalized()
        return 0x10 if self._codegen._engine.is_symbol_defined(name) else 0

    replacements = {("JITCPUCodegen", "_add_module"): add_module,
                    ("JITCPUCodegen", "set_env"): lambda self, env_name, env: None,
                    ("JITCodeLibrary", "_finalize_specific"): lambda self: None,
                    ("JITCodeLibrary", "get_pointer_to_function"): address}

    @contextlib.contextmanager
    def context():
        saved = {k: vars(getattr(cg, k[0]))[k[1]] for k in replacements}
        try:
            for (cls, name), fn in replacements.items():
                setattr(getattr(cg, cls), name, fn)
            yield
        finally:
            for (cls, name), fn in saved.items():
                setattr(getattr(cg, cls), name, fn)
    return context()


#: modules whose jitted functions dispatch on a model id, their first argument ``model``
#: (:mod:`gearfmu.physics.rhs`: every model's right-hand side by ``if model == ...``)
MODEL_DISPATCH_MODULES = ("gearfmu.physics.rhs", "gearfmu.physics.jacobian")


def only_the_models_called() -> int:
    """Compile each model-id dispatcher (:data:`MODEL_DISPATCH_MODULES`) only for the models
    the kernels call it with. The integrators call ``rhs(model, ...)`` with the FMU's model
    id, a constant of the kernels (numba types it ``Literal[int]``), but numba prunes no
    branch on a literal argument, so every FMU compiled every model's right-hand side (the
    flexible train's and the chain's in GearPair6: about a quarter of its compile). Here each
    dispatcher, in every loaded gearfmu module that holds it, is replaced by a function
    overloaded on the model's type: a literal model gets the dispatcher's own source with
    ``model`` a closure constant (numba then drops the other models' branches as dead code:
    the branch taken calls the same kernel with the same arguments, so the same bits), any
    other model the dispatcher's full body. For the compile child (:func:`main`), before the
    adapter's ``kernels()`` runs; returns the number of dispatchers replaced."""
    import ast
    import importlib
    import inspect
    import textwrap

    from numba.core import types
    from numba.core.registry import CPUDispatcher
    from numba.extending import overload

    replaced = {}
    for module_name in MODEL_DISPATCH_MODULES:
        module = importlib.import_module(module_name)
        for name, d in list(vars(module).items()):
            if not isinstance(d, CPUDispatcher) or d.py_func.__module__ != module_name:
                continue
            params = list(inspect.signature(d.py_func).parameters)
            tree = ast.parse(textwrap.dedent(inspect.getsource(d.py_func)))
            fdef = tree.body[0]
            if not params or params[0] != "model" or any(
                    isinstance(n, ast.Name) and n.id == "model" and not isinstance(n.ctx, ast.Load)
                    for n in ast.walk(fdef)):
                continue
            replaced[d] = _literal_model_overload(d, fdef, params, overload, types)
    for module in list(sys.modules.values()):
        if getattr(module, "__name__", "").startswith("gearfmu"):
            for name, value in list(vars(module).items()):
                if isinstance(value, CPUDispatcher) and value in replaced:
                    setattr(module, name, replaced[value])
    return len(replaced)


def _literal_model_overload(d, fdef, params, overload, types):
    """A stub of dispatcher `d`'s signature, overloaded: a literal model gets `d`'s body
    (`fdef`, its ``def``) with ``model`` a closure constant, another model `d`'s body."""
    import ast

    fdef.decorator_list = []
    for node in ast.walk(fdef):                    # the body's `model`: the factory's constant
        if isinstance(node, ast.Name) and node.id == "model":   # (numba wants the overload's
            node.id = "_model_id"                               # parameters named as d's)
    factory = ast.FunctionDef(name="_factory", args=ast.arguments(
        posonlyargs=[], args=[ast.arg("_model_id")], kwonlyargs=[], kw_defaults=[],
        defaults=[]),
        body=[fdef, ast.Return(ast.Name(fdef.name, ast.Load()))], decorator_list=[])
    module = ast.fix_missing_locations(ast.Module(body=[factory], type_ignores=[]))
    ns: dict = {}
    exec(compile(module, d.py_func.__code__.co_filename, "exec"), d.py_func.__globals__, ns)
    factory, pruned = ns["_factory"], {}
    stub_ns: dict = {"_dispatcher": d}        # called from Python: the dispatcher itself
    exec(f"def {fdef.name}({', '.join(params)}):\n    return _dispatcher({', '.join(params)})",
         stub_ns)
    stub = stub_ns[fdef.name]
    options = {k: v for k, v in d.targetoptions.items()
               if k in ("fastmath", "error_model", "boundscheck", "nogil")}

    def typer(*args):
        model = args[0]
        if isinstance(model, types.IntegerLiteral):
            value = model.literal_value
            if value not in pruned:
                pruned[value] = factory(value)
            return pruned[value]
        return d.py_func

    overload(stub, jit_options=options, prefer_literal=True)(
        _with_signature(typer, params))
    return stub


def _with_signature(fn, params):
    """`fn(*args)` as a function of the parameters `params` (numba's overload typing function
    must have the signature of the function it overloads)."""
    ns = {"_fn": fn}
    exec(f"def typing({', '.join(params)}):\n    return _fn({', '.join(params)})", ns)
    return ns["typing"]


def cache_dir() -> Path | None:
    """Where compiled objects are cached (None: no cache)."""
    env = os.environ.get("GEARFMU_CACHE_DIR")
    if env is not None:
        return Path(env) if env else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gearfmu" / "native"


_LINK_ONLY = ("fmi/native/build.py", "fmi/native/codegen.py", "fmi/documentation.py")
"""Package sources that the object does not depend on (the C layer, the link, packaging,
the FMU's documentation)."""


def cache_key(definition: Path, plat: str = "linux64", frozen: tuple = ()) -> str:
    """SHA-256 of everything that determines the object of `definition` for platform
    `plat` (its target triple is part of the key), with the frozen parameters at the values
    `frozen` (``((name, value), ...)``; none: their start values)."""
    import hashlib
    import platform

    import llvmlite
    import numba

    import gearfmu
    from .. import bundle
    from ..registry import DEFINITIONS_DIR

    pkg = Path(gearfmu.__file__).parent
    h = hashlib.sha256()
    for src in bundle._sources(pkg):       # the package's sources but the link step's
        rel = src.relative_to(pkg).as_posix()
        if rel not in _LINK_ONLY:
            h.update(rel.encode() + b"\0" + src.read_bytes() + b"\0")
    for part in (bundle.source_hash(DEFINITIONS_DIR),
                 Path(definition).read_text(), numba.__version__, llvmlite.__version__,
                 platform.python_version(), platform.machine(),
                 os.environ.get("GEARFMU_NATIVE_CPU", ""), plat, TRIPLES.get(plat),
                 # the BLAS threading the compile child rounds the frozen matrices with
                 sorted((k, v) for k, v in gearfmu.BLAS_ENV_AT_IMPORT.items() if v is not None)):
        h.update(str(part).encode() + b"\0")
    if frozen:
        h.update(b"frozen\0" + json.dumps([list(f) for f in frozen]).encode())
    return h.hexdigest()[:32]


#: the compile child's wall-clock limit, in multiples of its CPU-time limit: a loaded
#: machine stretches a compile's wall time (measured: a GearPair6 compile niced under load 10
#: ran past 900 s of wall time), not its CPU time
WALL_FACTOR = 4.0


def compile_in_child(definition: Path, objects: dict, timeout: float = 900.0,
                     frozen: tuple = ()) -> dict:
    """The objects ``{platform: path}`` of `definition` (with the frozen parameters at the
    values `frozen`, see :func:`cache_key`): taken from the cache, the missing ones compiled
    by :func:`main` in one fresh interpreter; returns ``{kernel: symbol}``. ``timeout``: the
    child's CPU time [s] (``RLIMIT_CPU`` where the platform has it); its wall time, and the
    wait for another process's compile of the same objects, at most :data:`WALL_FACTOR`
    times that. A child over either limit is a BuildError naming it.

    One compile per object across processes: the missing objects are compiled under a lock
    per key (:func:`_compile_locks`); a process that waited for another's lock takes the
    objects that one filed, and compiles only what is still missing."""
    cache = cache_dir()
    extra = (tuple(frozen),) if frozen else ()
    keys = {plat: cache_key(definition, plat, *extra) for plat in objects} if cache else {}
    symbols, missing = _from_cache(cache, keys, dict(objects))
    if not missing:
        return symbols
    with _compile_locks(cache, sorted(keys[p] for p in missing) if cache else [],
                        WALL_FACTOR * timeout):
        found, missing = _from_cache(cache, keys, missing)   # filed while this one waited
        if not missing:
            return found
        symbols = _compile_in_child(definition, missing, timeout, *extra)
        _file(cache, definition, missing, keys, extra, symbols)
    return symbols


def _from_cache(cache: Path | None, keys: dict, objects: dict) -> tuple:
    """(symbols, the objects not in the cache): the cached objects of `objects` ``{platform:
    path}`` copied to their paths."""
    import shutil

    symbols, missing = None, {}
    for plat, obj_path in objects.items():
        if cache is not None:
            try:
                symbols = json.loads((cache / f"{keys[plat]}.json").read_text())
                shutil.copyfile(cache / f"{keys[plat]}.o", obj_path)
                continue
            except (OSError, ValueError):
                pass
        missing[plat] = obj_path
    return symbols, missing


def _file(cache: Path | None, definition: Path, compiled: dict, keys: dict, extra: tuple,
          symbols: dict) -> None:
    """File the objects just compiled ``{platform: path}`` in the cache, each object before
    its index, both written whole or not at all."""
    import shutil

    if cache is None:
        return
    for plat, obj_path in compiled.items():
        # stored under the key of the sources the child compiled, and only if they did not
        # change meanwhile (a key computed after the compile from edited sources would
        # file an object of the old sources under the new key: a stale build later)
        key = keys[plat]
        if cache_key(definition, plat, *extra) != key:
            continue
        obj_c, json_c = cache / f"{key}.o", cache / f"{key}.json"
        try:
            cache.mkdir(parents=True, exist_ok=True)
            tmp_o = cache / f".{key}-{os.getpid()}.o"
            tmp_j = cache / f".{key}-{os.getpid()}.json"
            shutil.copyfile(obj_path, tmp_o)
            os.replace(tmp_o, obj_c)
            tmp_j.write_text(json.dumps(symbols))
            os.replace(tmp_j, json_c)                     # the object first, then its index
        except OSError:
            pass                                          # no cache: still built


def lock_dir(cache: Path) -> Path:
    """The folder of the compile locks of the object cache `cache`: next to it
    (``<cache>.locks``), not in it, so that the cache folder holds objects, libraries and
    their indexes only."""
    return cache.with_name(cache.name + ".locks")


def _compile_locks(cache: Path | None, keys: list, timeout: float):
    """Exclusive locks on the compile of the objects `keys` (sorted: two processes take
    shared keys in the same order), shared by every process using the cache: an
    ``fcntl.flock`` on ``<key>.lock`` in :func:`lock_dir`, released when the context ends or
    the process dies. Waits at most `timeout` seconds for a lock (the compile child's own
    limit), then goes on without it; no lock without a cache, without ``fcntl`` (Windows)
    or where the lock folder cannot be written."""
    import contextlib
    import time
    try:
        import fcntl
    except ImportError:
        fcntl = None

    @contextlib.contextmanager
    def held():
        with contextlib.ExitStack() as stack:
            for key in keys if cache is not None and fcntl is not None else ():
                try:
                    lock_dir(cache).mkdir(parents=True, exist_ok=True)
                    f = stack.enter_context(open(lock_dir(cache) / f"{key}.lock", "a"))
                except OSError:
                    continue                       # not writable: compiled unlocked
                deadline = time.monotonic() + timeout
                while True:
                    try:
                        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                        break
                    except BlockingIOError:
                        if time.monotonic() > deadline:
                            break
                        time.sleep(0.2)
                    except OSError:
                        break                      # a file system without locks
            yield
    return held()


def python_executable() -> str:
    """The Python interpreter to run the compile child in: ``sys.executable``, unless this
    is a Python embedded in another program (a C host loading a pythonfmu FMU: there it
    names the host), then the interpreter of this installation (``sys.prefix``) or
    ``pythonX.Y`` on PATH; BuildError if none is found."""
    import shutil

    from gearfmu.errors import BuildError

    version = f"{sys.version_info[0]}.{sys.version_info[1]}"
    candidates = [sys.executable, getattr(sys, "_base_executable", ""),
                  os.path.join(sys.prefix, "bin", f"python{version}"),
                  os.path.join(sys.base_prefix, "bin", f"python{version}"),
                  shutil.which(f"python{version}") or ""]
    for exe in candidates:
        if exe and re.fullmatch(r"python(\d+(\.\d+)?)?", Path(exe).name) and \
                os.access(exe, os.X_OK):
            return exe
    raise BuildError(f"no Python {version} interpreter found to compile the kernels in "
                     f"(sys.executable = {sys.executable!r}, sys.prefix = {sys.prefix!r})")


def _compile_in_child(definition: Path, objects: dict, timeout: float,
                      frozen: tuple = ()) -> dict:
    from gearfmu.errors import BuildError

    import gearfmu

    json_path = Path(next(iter(objects.values()))).with_suffix(".json")
    env = dict(os.environ, NUMBA_CPU_NAME=os.environ.get("GEARFMU_NATIVE_CPU") or "generic",
               GEARFMU_NUMBA_CACHE="0")
    env.pop("NUMBA_CPU_FEATURES", None)
    # the gearfmu whose sources the key hashed, then what this process imports from
    path = [str(Path(gearfmu.__file__).resolve().parent.parent)] + [p for p in sys.path if p]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(path))
    for k, v in gearfmu.BLAS_ENV_AT_IMPORT.items():     # this process's BLAS threading, not
        if v is None:                                  # what was set in os.environ since
            env.pop(k, None)
        else:
            env[k] = v
    try:
        proc = subprocess.run([python_executable(), "-m", "gearfmu.fmi.native.compile",
                               f"--cpu={timeout:g}",
                               *([f"--frozen={json.dumps([list(f) for f in frozen])}"]
                                 if frozen else []),
                               str(definition), str(json_path),
                               *(f"{plat}={path}" for plat, path in objects.items())],
                              env=env, capture_output=True, text=True,
                              timeout=WALL_FACTOR * timeout)
    except subprocess.TimeoutExpired:
        raise BuildError(f"compiling the numba kernels of {definition} exceeded its wall-time "
                         f"limit of {WALL_FACTOR * timeout:g} s") from None
    if proc.returncode != 0:
        import signal
        if proc.returncode == -getattr(signal, "SIGXCPU", -1) or \
                proc.returncode == -getattr(signal, "SIGKILL", -1):
            raise BuildError(f"compiling the numba kernels of {definition} exceeded its "
                             f"CPU-time limit of {timeout:g} s (timeout)")
        raise BuildError(f"compiling the numba kernels of {definition} failed "
                         f"(exit {proc.returncode}):\n{proc.stderr[-4000:]}")
    return json.loads(json_path.read_text())


def limit_cpu(seconds: float) -> None:
    """Limit this process's CPU time to ``seconds`` (SIGXCPU, then SIGKILL one second
    later); nothing where there is no ``resource`` module (Windows)."""
    try:
        import resource
    except ImportError:
        return
    soft = max(1, int(seconds + 0.999))
    resource.setrlimit(resource.RLIMIT_CPU, (soft, soft + 1))


def plain_reference_counts() -> bool:
    """Compile numba's reference counting (``NRT_incref`` / ``NRT_decref``, which the kernels
    call for every array they pass to a function that is not inlined) with a plain load, add
    and store instead of an atomic read-modify-write: numba's runtime module builds the two
    from ``nrt_atomic_add`` / ``nrt_atomic_sub`` (``nrtdynmod._define_atomic_inc_dec``,
    called when the runtime is built, so before the first compile of the process), here
    replaced by the same functions without atomics, returning the new count as numba's do.
    (numba's own switch ``_disable_atomicity`` returns the old count, so NRT_decref would
    never free: not used.) A kernel's arrays are its own: made by ``np.empty`` inside one
    kernel call, on the thread that runs it, or views of the caller's buffers and constants
    without a count, so no count is ever touched by two threads and the atomics buy nothing
    (the FlexibleTrain step spent ~11 % of its time in them, a ``lock`` instruction each).
    For the compile child only (:func:`main`): numba's JIT in that process counts the same
    way, and the child is single-threaded. Returns whether the replacement was made (numba
    0.59-0.69 have the function; not once the runtime is built)."""
    from llvmlite import ir
    from numba.core.runtime import nrt, nrtdynmod

    if not callable(getattr(nrtdynmod, "_define_atomic_inc_dec", None)) or \
            getattr(nrt.rtsys, "_init", True):
        return False

    def define_inc_dec(module, op, ordering):
        word = nrtdynmod._word_type
        fn = ir.Function(module, ir.FunctionType(word, [word.as_pointer()]),
                         name=f"nrt_atomic_{op}")
        [ptr] = fn.args
        builder = ir.IRBuilder(fn.append_basic_block())
        new = getattr(builder, op)(builder.load(ptr), ir.Constant(word, 1))
        builder.store(new, ptr)
        builder.ret(new)                 # the new count, as numba's atomic version returns
        return fn

    nrtdynmod._define_atomic_inc_dec = define_inc_dec
    return True


def main(argv=None) -> int:
    from ..registry import load_definition
    from .spec import adapter_for

    plain_reference_counts()
    args = list(argv or sys.argv[1:])
    if args and args[0].startswith("--cpu="):
        limit_cpu(float(args.pop(0).partition("=")[2]))
    frozen = ()
    if args and args[0].startswith("--frozen="):
        frozen = tuple(tuple(f) for f in json.loads(args.pop(0).partition("=")[2]))
    definition, out, *targets = args
    objects = dict(t.split("=", 1) for t in targets)
    cls = load_definition(definition)
    only_the_models_called()
    spec = adapter_for(cls, frozen)
    symbols = compile_kernels(spec.kernels(), {k: Path(v) for k, v in objects.items()})
    Path(out).write_text(json.dumps(symbols))
    return 0


if __name__ == "__main__":
    sys.exit(main())
