"""Build a native FMU: modelDescription.xml and, per platform, one shared library with no
Python in it.

Steps (:func:`build_native_fmu`):

1. the kernels of the FMU's adapter are compiled to one object per platform, from the same
   LLVM IR, in a child process (:mod:`gearfmu.fmi.native.compile`);
2. ``model.h`` is generated from the variable table (:mod:`gearfmu.fmi.native.codegen`);
   the GUID (:func:`definition_guid`) is a hash of the model description and the sources,
   the same as the pythonfmu build of the definition has (its FMU states restore in this
   one), so an FMU with other content has another GUID and the same content the same one;
3. per platform, a C compiler compiles the generic layer: its core ``layer.c`` and
   ``state.c`` (the FMU state; both share ``layer.h``), the same for both FMI versions, and
   the face of the FMU's FMI version, ``fmi2_layer.c`` (the fmi2* functions) or
   ``fmi3_layer.c`` (fmi3*; ``fmi=3``), and
   ``runtime.c`` (numba's allocator on malloc/free, its Python error path as a flag) and
   links them with that platform's object:

   * ``linux64``: ``cc -shared -fPIC -fvisibility=hidden``, a version script exporting
     the face's ``fmi2*`` / ``fmi3*`` only, ``-Bsymbolic`` (the binary's own calls never bind to a host's symbols
     of the same names, e.g. numba's allocator in a Python host), ``-z defs`` (nothing
     left undefined but libc/libm), stripped; needs libc and libm only;
   * ``win64``: ``x86_64-w64-mingw32-gcc -shared`` (``$GEARFMU_MINGW_CC`` to choose
     another) with static libgcc, no time stamp, stripped; the DLL exports the
     ``__declspec(dllexport)`` fmi2* (fmi3*) functions only and imports from KERNEL32.dll and
     msvcrt.dll only (checked with objdump);
   * ``aarch64-linux``: ``aarch64-linux-gnu-gcc`` (``$GEARFMU_AARCH64_CC`` to choose
     another) with the flags of ``linux64`` and ``-ffp-contract=off`` (gcc's default in GNU
     C, ``fast``, would fuse the layer's multiply-adds into ``fmadd``, rounding once where
     x86-64 rounds twice); exports and needed libraries checked as for ``linux64`` with the
     cross binutils. The folder is the FMI 3.0 platform tuple: FMI 2.0.4 section 2.3 names
     ``linux64`` "64-bit x86" and says any other platform uses the FMI 3.0 tuples
     (docs/fmus.md, "ARM Linux");
4. the FMU zip: ``modelDescription.xml``, ``documentation/index.html`` and the icon
   ``model.png`` (:mod:`gearfmu.fmi.documentation`) and
   ``binaries/<platform>/<model>.so|.dll`` (no ``sources/``: the binary is built from the
   package, not from sources an importer could compile alone).

An FMU in the output folder with the GUID of the content and the same binaries is kept
(:func:`up_to_date`): a rebuild with nothing changed takes the time of the GUID.

``platforms=None`` builds every platform this machine can build (:func:`platform_status`
says which and why not). macOS would be built the same way: the object for
``x86_64-apple-darwin`` / ``arm64-apple-darwin`` (Mach-O, emitted by llvmlite as for
win64), linked by clang with ld64 (``-dynamiclib``, an ``-exported_symbols_list`` of the
fmi2* names) into ``binaries/darwin64/<model>.dylib``; it needs an Apple SDK / linker,
which this project's build machines do not have.
"""
from __future__ import annotations

import logging
import os
import platform
import re
import shutil
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

from gearfmu.errors import BuildError
from ..documentation import documentation_files
from ..model_description import (build_model_description, build_model_description3,
                                 kernel_fmu_guid)

from .codegen import model_header
from .compile import cache_dir, cache_key, compile_in_child
from .spec import adapter_for

__all__ = ["build_native_fmu", "definition_guid", "find_compiler", "find_mingw", "find_aarch64_cc",
           "platform_status", "report_stage", "up_to_date", "PLATFORM", "PLATFORMS",
           "LAYER_SOURCE", "LAYER_SOURCES", "FACES", "FMI_VERSIONS", "FMI3_FOLDER", "folder",
           "RUNTIME_SOURCE"]

HERE = Path(__file__).resolve().parent
LAYER_SOURCE = HERE / "layer.c"
FACES = {2: HERE / "fmi2_layer.c", 3: HERE / "fmi3_layer.c"}
"""The face of each FMI version: its fmi2* / fmi3* functions over the core."""
LAYER_SOURCES = (HERE / "layer.h", LAYER_SOURCE, HERE / "state.c", *FACES.values())
"""The generic layer: its shared header, the core, the FMU state, the two faces (all enter
the GUID: the FMUs of both versions of one definition have the same GUID, and their
states restore into each other)."""
FMI_VERSIONS = (2, 3)
"""The FMI versions of the native FMUs (:func:`build_native_fmu`'s ``fmi``)."""


def _c_files(fmi: int) -> list:
    """The C files of a binary of FMI version `fmi`: the core, the state, the face, runtime.c."""
    return [LAYER_SOURCE.name, "state.c", FACES[fmi].name, "runtime.c"]
RUNTIME_SOURCE = HERE / "runtime.c"
PLATFORM = "linux64"
PLATFORMS = ("linux64", "win64", "aarch64-linux")
"""FMU platforms the native backend builds (each where :func:`platform_status` allows)."""
MINGW = "x86_64-w64-mingw32-gcc"
AARCH64_CC = "aarch64-linux-gnu-gcc"
SUFFIX = {"linux64": ".so", "win64": ".dll", "aarch64-linux": ".so"}
FMI3_FOLDER = {"linux64": "x86_64-linux", "win64": "x86_64-windows",
               "aarch64-linux": "aarch64-linux"}
"""The ``binaries/`` folder of each platform in an FMI 3.0 FMU (the platform tuples of
FMI 3.0 section 2.5.1.1); FMI 2.0 FMUs use the platform names themselves."""
_EXPORTS = "{{\n  global: fmi{}*;\n  local: *;\n}};\n"
_FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h",
                "fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")


def find_compiler() -> str:
    """The C compiler (``$CC``, else ``cc``, ``gcc``, ``clang``); BuildError if none."""
    for name in [os.environ.get("CC")] + ["cc", "gcc", "clang"]:
        if name and shutil.which(name.split()[0]):
            return name
    raise BuildError("building a native FMU needs a C compiler: none of $CC, cc, gcc, clang "
                     "was found on PATH (on Debian/Ubuntu: apt-get install gcc); or build "
                     "with --backend pythonfmu")


def _fmi_headers(dest: Path) -> None:
    import fmpy

    src = Path(fmpy.__file__).resolve().parent / "c-code"
    for name in _FMI_HEADERS:
        if not (src / name).is_file():
            raise BuildError(f"FMI header {name} not found in {src} (fmpy's c-code)")
        shutil.copy(src / name, dest / name)


def definition_guid(cls, definition: Path) -> str:
    """The GUID of the kernel FMU `cls` (defined in `definition`), the same for both
    backends (:func:`gearfmu.fmi.model_description.kernel_fmu_guid`): a hash of its model
    description and of the sources its kernels and their C layer are built from (the
    package's and the definitions' Python sources, the definition, the C layer
    :data:`LAYER_SOURCES` and ``runtime.c``). Another content, another GUID; the same
    content, the same one. Both FMI versions of a definition have this GUID (FMI 3.0: the
    instantiationToken): it names the definition and the sources, and lets an FMU state of
    one version restore in the other."""
    from .. import bundle
    from ..registry import DEFINITIONS_DIR
    import gearfmu

    sources = b"\0".join((bundle.source_hash(Path(gearfmu.__file__).parent).encode(),
                          bundle.source_hash(DEFINITIONS_DIR).encode(),
                          Path(definition).read_bytes(),
                          *(src.read_bytes() for src in LAYER_SOURCES),
                          RUNTIME_SOURCE.read_bytes()))
    return kernel_fmu_guid(cls, sources)


def _run(cmd, cwd):
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n"
                         f"{proc.stdout[-2000:]}{proc.stderr[-4000:]}")
    return proc


def find_mingw() -> str:
    """The win64 cross compiler (``$GEARFMU_MINGW_CC``, else ``x86_64-w64-mingw32-gcc``);
    BuildError (with how to get it) if absent."""
    name = os.environ.get("GEARFMU_MINGW_CC") or MINGW
    if shutil.which(name.split()[0]):
        return name
    raise BuildError(f"win64 needs the mingw-w64 cross compiler {name} (not on PATH; on "
                     f"Debian/Ubuntu: apt-get install gcc-mingw-w64-x86-64)")


def find_aarch64_cc() -> str:
    """The aarch64-linux cross compiler (``$GEARFMU_AARCH64_CC``, else
    ``aarch64-linux-gnu-gcc``); BuildError (with how to get it) if absent."""
    name = os.environ.get("GEARFMU_AARCH64_CC") or AARCH64_CC
    if shutil.which(name.split()[0]):
        return name
    raise BuildError(f"aarch64-linux needs the cross compiler {name} (not on PATH; on "
                     f"Debian/Ubuntu: apt-get install gcc-aarch64-linux-gnu "
                     f"libc6-dev-arm64-cross)")


def platform_status() -> dict:
    """``{platform: None if this machine can build it, else the reason why not}``."""
    status = {}
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        status["linux64"] = (f"native FMUs are built on linux x86_64 only so far (this is "
                             f"{platform.system()} {platform.machine()})")
    else:
        try:
            find_compiler()
            status["linux64"] = None
        except BuildError as e:
            status["linux64"] = str(e)
    try:
        find_mingw()
        status["win64"] = None
    except BuildError as e:
        status["win64"] = str(e)
    try:
        find_aarch64_cc()
        status["aarch64-linux"] = None
    except BuildError as e:
        status["aarch64-linux"] = str(e)
    return status


def _platforms(platforms) -> list:
    status = platform_status()
    if platforms is None:
        chosen = [p for p in PLATFORMS if status[p] is None]
        if not chosen:
            raise BuildError("no platform can be built here: " + "; ".join(
                f"{p}: {why}" for p, why in status.items()))
        return chosen
    platforms = list(dict.fromkeys(platforms))
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown or not platforms:
        raise BuildError(f"unknown platforms {unknown} (known: {', '.join(PLATFORMS)})")
    for p in platforms:
        if status[p] is not None:
            raise BuildError(f"{p}: {status[p]}")
    return [p for p in PLATFORMS if p in platforms]


def build_native_fmu(cls, definition: Path, outdir: Path, platforms=None, cflags=(),
                     progress: bool = True, fmi: int = 2) -> Path:
    """Build the native FMU of class `cls` (defined in `definition`) into `outdir`, with a
    binary for each of `platforms` (default: every one :func:`platform_status` allows).

    `fmi`: the FMI version, 2 (FMI 2.0) or 3 (FMI 3.0: the fmi3 face of the same layer,
    the FMI 3.0 model description, binaries in the platform-tuple folders of
    :data:`FMI3_FOLDER`); both have the same GUID and the same kernels.

    `cflags`: extra flags for compiling and linking the C layer of the linux64 binary, for
    instrumented test builds (``-fsanitize=address,undefined``, tests/test_fmu_sanitizers.py):
    they enter the GUID, and such a binary is neither stripped nor checked for its exports
    and libraries (a sanitizer runtime is one more of them).

    An FMU already in `outdir` built from the same content (:func:`up_to_date`) is kept
    as it is (no cflags only). `progress`: one line per stage on stderr
    (:func:`report_stage`)."""
    if fmi not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi!r} is not one of {FMI_VERSIONS}")
    platforms = _platforms(platforms)
    c_files = _c_files(fmi)
    model = cls.__name__
    outdir = Path(outdir)
    target = outdir / f"{model}.fmu"
    t0 = time.monotonic()
    guid = definition_guid(cls, definition)
    if not cflags and up_to_date(target, guid, platforms, fmi):
        report_stage(progress, model, "up to date", t0)
        return target
    spec = adapter_for(cls)
    outdir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"gearfmu_native_{model}_") as tmp:
        tmp = Path(tmp)
        objects = {p: tmp / f"kernels-{p}.o" for p in platforms}
        cache = cache_dir()
        cached = cache is not None and all(
            (cache / f"{cache_key(Path(definition), p)}.o").is_file() for p in platforms)
        report_stage(progress, model, f"kernels ({', '.join(platforms)}) from the object "
                     f"cache" if cached else f"compiling the kernels ({', '.join(platforms)}) "
                     f"in a child process (a minute or more)", t0)
        symbols = compile_in_child(Path(definition), objects)
        _fmi_headers(tmp)
        for src in LAYER_SOURCES:
            shutil.copy(src, tmp / src.name)
        shutil.copy(RUNTIME_SOURCE, tmp / "runtime.c")
        (tmp / "exports.map").write_text(_EXPORTS.format(fmi))
        (tmp / "model.h").write_text(model_header(cls, spec, symbols, guid))
        # no generation date: two builds from the same sources are the same bytes
        xml = (build_model_description(cls, guid=guid, backend="native") if fmi == 2 else
               build_model_description3(cls, guid=guid))
        binaries = {}
        for plat in platforms:
            out = f"{model}{SUFFIX[plat]}"
            report_stage(progress, model, f"linking {plat}", t0)
            # relative file names only: no path of this machine ends up in the binary
            if plat == "linux64":
                _run(find_compiler().split() + [
                    "-shared", "-fPIC", "-O2", "-std=gnu11", "-fvisibility=hidden", "-I.",
                    *cflags, *c_files, objects[plat].name, "-o", out,
                    "-Wl,--version-script=exports.map", "-Wl,-Bsymbolic", "-Wl,-z,defs",
                    *(() if cflags else ("-s",)), "-lm"], cwd=tmp)
                if not cflags:
                    _check_exports(tmp / out, fmi=fmi)
            elif plat == "aarch64-linux":
                cc = find_aarch64_cc()
                _run(cc.split() + [
                    "-shared", "-fPIC", "-O2", "-std=gnu11", "-ffp-contract=off",
                    "-fvisibility=hidden", "-I.", *c_files, objects[plat].name, "-o", out,
                    "-Wl,--version-script=exports.map", "-Wl,-Bsymbolic", "-Wl,-z,defs",
                    "-s", "-lm"], cwd=tmp)
                _check_exports(tmp / out, prefix=_tool_prefix(cc), fmi=fmi)
            else:
                _run(find_mingw().split() + [
                    "-shared", "-O2", "-std=gnu11", "-I.", *c_files,
                    objects[plat].name, "-o", out, "-static-libgcc", "-Wl,--no-insert-timestamp",
                    "-s", "-lm"], cwd=tmp)
                _check_dll(tmp / out, fmi=fmi)
            binaries[f"binaries/{folder(plat, fmi)}/{out}"] = (tmp / out).read_bytes()
        report_stage(progress, model, "documentation and icon", t0)
        docs = documentation_files(cls, "native", definition, fmi)
        partial = outdir / f".{model}.fmu.partial"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            stamp = (1980, 1, 1, 0, 0, 0)
            info = zipfile.ZipInfo("modelDescription.xml", date_time=stamp)
            z.writestr(info, xml, zipfile.ZIP_DEFLATED)
            for name, data in docs.items():
                info = zipfile.ZipInfo(name, date_time=stamp)
                info.external_attr = 0o644 << 16
                z.writestr(info, data, zipfile.ZIP_DEFLATED)
            for name, data in binaries.items():
                info = zipfile.ZipInfo(name, date_time=stamp)
                info.external_attr = 0o755 << 16
                z.writestr(info, data, zipfile.ZIP_DEFLATED)
        os.replace(partial, target)
    report_stage(progress, model, f"built {target}", t0)
    return target


def report_stage(progress: bool, model: str, stage: str, t0: float) -> None:
    """One line per build stage: which FMU, which stage, the time since its build began
    (``gearfmu build: GearPair6: linking linux64 (41.2 s)``), logged at INFO on the logger
    ``gearfmu.build``; when no logging is configured, that logger writes to stderr."""
    if not progress:
        return
    logger = logging.getLogger("gearfmu.build")
    if not logger.hasHandlers():
        handler = logging.StreamHandler()                 # stderr
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)
    if logger.getEffectiveLevel() > logging.INFO:
        logger.setLevel(logging.INFO)
    logger.info(f"gearfmu build: {model}: {stage} ({time.monotonic() - t0:.1f} s)")


def folder(plat: str, fmi: int = 2) -> str:
    """The ``binaries/`` folder of platform `plat` in an FMU of FMI version `fmi`."""
    return FMI3_FOLDER[plat] if fmi == 3 else plat


def up_to_date(target: Path, guid: str, platforms, fmi: int = 2) -> bool:
    """Whether the FMU file `target` is the build of the content `guid` (its
    modelDescription's GUID, FMI 3.0: instantiationToken) for FMI version `fmi` with its
    documentation and the binaries of `platforms` (at least: an FMU with more platforms
    serves too): then a rebuild is skipped."""
    try:
        with zipfile.ZipFile(target) as z:
            names = set(z.namelist())
            xml = z.read("modelDescription.xml").decode("utf-8")
    except (OSError, KeyError, zipfile.BadZipFile, UnicodeDecodeError):
        return False
    m = re.search(r'\b(?:guid|instantiationToken)="([^"]+)"', xml)
    version = re.search(r'\bfmiVersion="([^"]+)"', xml)
    binaries = {n for n in names if n.startswith("binaries/")}
    model = target.stem
    return (m is not None and m[1] == guid and version is not None
            and version[1] == ("3.0" if fmi == 3 else "2.0")
            and "documentation/index.html" in names and "model.png" in names
            and binaries >= {f"binaries/{folder(p, fmi)}/{model}{SUFFIX[p]}" for p in platforms})


WIN64_IMPORTS = {"kernel32.dll", "msvcrt.dll"}
"""The only DLLs a win64 binary may import (no mingw runtime DLL)."""


def dll_imports_exports(dll: Path) -> tuple[list, list]:
    """(imported DLL names, exported symbol names) of a PE DLL, read with mingw's objdump."""
    objdump = shutil.which("x86_64-w64-mingw32-objdump") or shutil.which("objdump")
    if not objdump:
        raise BuildError("no objdump to check the win64 DLL with")
    text = _run([objdump, "-p", str(dll)], cwd=dll.parent).stdout
    imports = re.findall(r"^\s*DLL Name: (\S+)", text, re.M)
    exports, in_table = [], False
    for line in text.splitlines():
        if line.startswith("[Ordinal/Name Pointer] Table"):
            in_table = True
            continue
        if in_table:
            m = re.match(r"\s*\[\s*\d+\]\s+(\S+)", line)
            if not m:
                break
            exports.append(m[1])
    return imports, exports


def _check_dll(dll: Path, fmi: int = 2) -> None:
    """Only fmi2* (FMI 3.0: fmi3*) exported; imports from KERNEL32.dll and msvcrt.dll only."""
    imports, exports = dll_imports_exports(dll)
    bad = [e for e in exports if not e.startswith(f"fmi{fmi}")]
    if bad or not exports:
        raise BuildError(f"{dll.name} exports {bad[:10] or 'nothing'}: fmi{fmi}* only expected")
    extra = [i for i in imports if i.lower() not in WIN64_IMPORTS]
    if extra:
        raise BuildError(f"{dll.name} imports {extra}: only {sorted(WIN64_IMPORTS)} allowed")


def _tool_prefix(cc: str) -> str:
    """``aarch64-linux-gnu-`` of ``aarch64-linux-gnu-gcc`` (its binutils' prefix)."""
    name = Path(cc.split()[0]).name
    return name[:name.rfind("-") + 1] if "-" in name else ""


def _check_exports(so: Path, prefix: str = "", fmi: int = 2) -> None:
    """Only fmi2* (FMI 3.0: fmi3*) functions exported; NEEDED only libc / libm (`prefix`: of the cross
    binutils, e.g. ``aarch64-linux-gnu-``)."""
    nm = shutil.which(prefix + "nm")
    if nm:
        out = _run([nm, "-D", "--defined-only", str(so)], cwd=so.parent).stdout.split("\n")
        bad = [l.split()[-1] for l in out
               if l.strip() and not l.split()[-1].startswith(f"fmi{fmi}")]
        if bad:
            raise BuildError(f"{so.name} exports more than fmi{fmi}*: {bad[:10]}")
    readelf = shutil.which(prefix + "readelf")
    if readelf:
        dyn = _run([readelf, "-d", str(so)], cwd=so.parent).stdout
        needed = [l.split("[")[1].rstrip("]") for l in dyn.splitlines() if "(NEEDED)" in l]
        # ld-linux: glibc's __tls_get_addr (the per-thread error flag of runtime.c)
        extra = [n for n in needed if not n.startswith(("libc.so", "libm.so", "ld-linux"))]
        if extra:
            raise BuildError(f"{so.name} needs {extra}: only libc, libm and ld-linux are allowed")
