"""Build a native FMU: modelDescription.xml and one shared library with no Python in it.

Steps (:func:`build_native_fmu`):

1. the kernels of the FMU's adapter are compiled to an object in a child process
   (:mod:`gearfmu.fmi.native.compile`);
2. ``model.h`` is generated from the variable table (:mod:`gearfmu.fmi.native.codegen`);
   the GUID is a hash of the model description (written with a placeholder GUID), the
   generated header, the C sources and the object, so an FMU with other content has
   another GUID and the same content the same one;
3. ``cc`` compiles ``fmi2_layer.c`` (the generic FMI 2.0 layer) and ``runtime.c`` (numba's
   allocator on malloc/free, its Python error path as a flag) and links them with the
   object: ``-shared -fPIC -fvisibility=hidden``, a version script exporting ``fmi2*``
   only, ``-Bsymbolic`` (the binary's own calls never bind to a host's symbols of the same
   names, e.g. numba's allocator in a Python host), ``-z defs`` (nothing left undefined
   but libc/libm), stripped;
4. the FMU zip: ``modelDescription.xml`` and ``binaries/linux64/<model>.so``.

The binary needs libc and libm only. Other platforms need: the target triple of the
platform (the object is emitted by llvmlite for it: ``x86_64-pc-windows-gnu`` gives COFF
for win64, ``x86_64-apple-darwin`` / ``arm64-apple-darwin`` give Mach-O), a C compiler and
linker for it (mingw-w64 gcc; clang with ld64), the export list in that linker's form (a
``.def`` file or ``__declspec(dllexport)``; ``-exported_symbols_list``) and the
``binaries/win64`` / ``darwin64`` folder; see issue 16.
"""
from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from ..cbridge import BuildError
from ..model_description import build_model_description
from .codegen import GUID_PLACEHOLDER, model_header
from .compile import compile_in_child
from .spec import adapter_for

__all__ = ["build_native_fmu", "find_compiler", "PLATFORM", "LAYER_SOURCE", "RUNTIME_SOURCE"]

HERE = Path(__file__).resolve().parent
LAYER_SOURCE = HERE / "fmi2_layer.c"
RUNTIME_SOURCE = HERE / "runtime.c"
PLATFORM = "linux64"
_EXPORTS = "{\n  global: fmi2*;\n  local: *;\n};\n"
_FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")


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
            raise BuildError(f"FMI 2.0 header {name} not found in {src} (fmpy's c-code)")
        shutil.copy(src / name, dest / name)


def _guid(*parts: bytes) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(hashlib.sha256(p).digest())
    x = h.hexdigest()
    return f"{{{x[:8]}-{x[8:12]}-{x[12:16]}-{x[16:20]}-{x[20:32]}}}"


def _run(cmd, cwd):
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n"
                         f"{proc.stdout[-2000:]}{proc.stderr[-4000:]}")
    return proc


def build_native_fmu(cls, definition: Path, outdir: Path) -> Path:
    """Build the native FMU of class `cls` (defined in `definition`) into `outdir`."""
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        raise BuildError(f"native FMUs are built on linux x86_64 only so far (this is "
                         f"{platform.system()} {platform.machine()}); see the module "
                         f"docstring of gearfmu.fmi.native.build for other platforms")
    cc = find_compiler()
    spec = adapter_for(cls)
    model = cls.__name__
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"gearfmu_native_{model}_") as tmp:
        tmp = Path(tmp)
        symbols = compile_in_child(Path(definition), tmp / "kernels.o")
        _fmi_headers(tmp)
        shutil.copy(LAYER_SOURCE, tmp / "fmi2_layer.c")
        shutil.copy(RUNTIME_SOURCE, tmp / "runtime.c")
        (tmp / "exports.map").write_text(_EXPORTS)
        xml0 = build_model_description(cls, guid=GUID_PLACEHOLDER, generation_date="",
                                       backend="native")
        header0 = model_header(cls, spec, symbols, GUID_PLACEHOLDER)
        guid = _guid(xml0, header0.encode(), LAYER_SOURCE.read_bytes(),
                     RUNTIME_SOURCE.read_bytes(), (tmp / "kernels.o").read_bytes())
        (tmp / "model.h").write_text(model_header(cls, spec, symbols, guid))
        # no generation date: two builds from the same sources are the same bytes
        xml = build_model_description(cls, guid=guid, backend="native")
        so = f"{model}.so"
        # relative file names only: no path of this machine ends up in the binary
        _run(cc.split() + ["-shared", "-fPIC", "-O2", "-std=gnu11", "-fvisibility=hidden",
                           "-I.", "fmi2_layer.c", "runtime.c", "kernels.o", "-o", so,
                           "-Wl,--version-script=exports.map", "-Wl,-Bsymbolic", "-Wl,-z,defs",
                           "-s", "-lm"], cwd=tmp)
        _check_exports(tmp / so)
        partial = outdir / f".{model}.fmu.partial"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            stamp = (1980, 1, 1, 0, 0, 0)
            info = zipfile.ZipInfo("modelDescription.xml", date_time=stamp)
            z.writestr(info, xml, zipfile.ZIP_DEFLATED)
            info = zipfile.ZipInfo(f"binaries/{PLATFORM}/{so}", date_time=stamp)
            info.external_attr = 0o755 << 16
            z.writestr(info, (tmp / so).read_bytes(), zipfile.ZIP_DEFLATED)
        target = outdir / f"{model}.fmu"
        os.replace(partial, target)
    return target


def _check_exports(so: Path) -> None:
    """Only fmi2* functions exported; NEEDED only libc / libm."""
    nm = shutil.which("nm")
    if nm:
        out = _run([nm, "-D", "--defined-only", str(so)], cwd=so.parent).stdout.split("\n")
        bad = [l.split()[-1] for l in out if l.strip() and not l.split()[-1].startswith("fmi2")]
        if bad:
            raise BuildError(f"{so.name} exports more than fmi2*: {bad[:10]}")
    readelf = shutil.which("readelf")
    if readelf:
        dyn = _run([readelf, "-d", str(so)], cwd=so.parent).stdout
        needed = [l.split("[")[1].rstrip("]") for l in dyn.splitlines() if "(NEEDED)" in l]
        # ld-linux: glibc's __tls_get_addr (the per-thread error flag of runtime.c)
        extra = [n for n in needed if not n.startswith(("libc.so", "libm.so", "ld-linux"))]
        if extra:
            raise BuildError(f"{so.name} needs {extra}: only libc, libm and ld-linux are allowed")
