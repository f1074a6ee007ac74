"""The win64 binaries of the native FMUs, cross-built with mingw-w64, run under Wine.

For each of the five FMUs, ``tests/c_host/host.c`` is built twice: with gcc (it loads
``binaries/linux64/<id>.so``) and with mingw-w64 (``host.exe``, run by Wine, loads
``binaries/win64/<id>.dll``). Both hosts run the same commands: instantiate (the Windows
host with a ``file:///C:/...`` resource URI, percent-encoded), initialise, 500 + 500 steps
of one mesh period T_M (Motor, Load: 500 + 500 steps of 1 ms with a ramped input), the Real
outputs after steps 1, 501 and 1000, a serialized FMU state at step 500, a bad parameter -> fmi2Error
with its message through the host's logger, free. Checked: the outputs of the two binaries
agree (not bit for bit: another libm), the error message is the same text, a state
serialized by one binary has the same size and header as the other's, restores into the
other binary and is serialized again byte for byte, and continues there to the same
outputs: bit for bit, also after 1000 mesh periods of the nominal rattling gear pair (the
kernels call no libm transcendental: gearfmu.physics.fmath; the objects are compiled from
one IR without fast-math or fma for the same baseline CPU), and the kernel objects import no
libm function but exact ones (floor, ceil, rint, nextafter, fmax).
Also: the DLLs import KERNEL32.dll and msvcrt.dll only and export fmi2* only, fmpy
validates the two-platform FMUs, the FMU sizes (printed with -s).

The FMI 3.0 GearPair6 too, with early return, in the FMI 3.0 host ``tests/c_host/host3.c``.

Skipped with the reason when the cross compiler (``x86_64-w64-mingw32-gcc``) or Wine is
missing. Wine runs in a prefix of its own under the test's temporary directory
(``WINEDEBUG=-all``); its wineserver is stopped at the end.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

from gearfmu.physics.params import GearPairParams
from helpers import host_reads, unzip_fmu     # the FMU unpacked for a C host, its value references

ROOT = Path(__file__).resolve().parents[1]
HOST_SOURCE = ROOT / "tests" / "c_host" / "host.c"
P = GearPairParams()
TM = 2 * math.pi / (P.n1 * 0.15 * P.omega0)
NAMES = ("Motor", "Load", "GearPair6", "GearPair5", "FlexibleTrain")
MINGW = os.environ.get("GEARFMU_MINGW_CC") or "x86_64-w64-mingw32-gcc"
WINE = shutil.which("wine") or shutil.which("wine64")
#: a parameter per FMU set to -1 (out of range) to get fmi2Error at exitInitializationMode
BAD = {"Motor": "s_k", "Load": "a", "GearPair6": "viscosity", "GearPair5": "viscosity",
       "FlexibleTrain": "viscosity"}
#: input ramped by the host for the FMUs without dynamics: (input, u0, du per step)
RAMP = {"Motor": ("omega", -100.0, 0.4), "Load": ("omega", 0.0, 0.5)}
#: The two binaries agree bit for bit: they run machine code compiled from one IR for the same
#: baseline CPU (x86-64, no FMA, no fast-math flags: gearfmu.fmi.native.compile.strict_fp),
#: and the kernels call no library function that rounds differently per platform
#: (gearfmu.physics.fmath replaces sin, cos, atan, atan2, asin, hypot, pow). Before fmath the
#: rattling gear pair amplified the last-bit differences of glibc's and msvcrt's sin/atan/...
#: to 1e-5 after 1000 periods (and FlexibleTrain differed by 7e-6 after one step). So every
#: comparison below is exact equality, the stronger statement than the 1e-12 relative that
#: issue #16 asks for.
EXACT = 0.0

pytestmark = [
    pytest.mark.skipif(shutil.which(MINGW) is None,
                       reason=f"needs the mingw-w64 cross compiler {MINGW} "
                              "(apt-get install gcc-mingw-w64-x86-64)"),
    pytest.mark.skipif(WINE is None, reason="needs Wine (apt-get install wine64 wine)"),
    pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc"),
]


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    d = tmp_path_factory.mktemp("hosts")
    subprocess.run(["gcc", "-O1", "-Wall", "-Werror", "-o", str(d / "host"), str(HOST_SOURCE),
                    "-ldl", "-lm"], check=True)
    subprocess.run([MINGW, "-O1", "-Wall", "-Werror", "-D__USE_MINGW_ANSI_STDIO=1",
                    "-static-libgcc", "-o", str(d / "host.exe"), str(HOST_SOURCE)], check=True)
    return d / "host", d / "host.exe"


@pytest.fixture(scope="module")
def wine_env(tmp_path_factory):
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": os.environ.get("HOME", "/"),
           "WINEPREFIX": str(tmp_path_factory.mktemp("wineprefix")), "WINEDEBUG": "-all",
           "WINEDLLOVERRIDES": "mscoree,mshtml="}      # no Mono / Gecko set-up in the prefix
    yield env
    server = shutil.which("wineserver") or "/usr/lib/wine/wineserver64"
    subprocess.run([server, "-k"], env=env, capture_output=True, timeout=60)


def _windows_path(path: Path) -> str:
    return "Z:" + str(path).replace("/", "\\")        # Wine maps / to Z:


def _reads(md):
    return [f"gr:{v.valueReference}" for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]


def _steps(name, vr, first, n):
    """Steps first .. first + n - 1 of a run: one mesh period each (a ramped input and 1 ms
    for Motor and Load)."""
    if name in RAMP:
        inp, u0, du = RAMP[name]
        return [f"ramp:{n}:0.001:{vr[inp]}:{vr['M']}:{u0 + first * du!r}:{du!r}"]
    return [f"steps:{n}:{TM!r}"]


def _commands(name, md, vr, other=None):
    """Host commands. Instance 'run': initialise, 1 step, outputs, 499 steps, save the state
    (mine.bin), 1 step, outputs, 499 steps, outputs. Instance 'cross' (when `other`, the
    other platform's saved state, is given): initialise, load it, save it again
    (again.bin), 1 step, outputs, 499 steps, outputs. Instance 'bad': a bad parameter,
    fmi2Error expected at exitInitializationMode."""
    gr = _reads(md)
    cmds = ["inst:run", "setup:0", "enter", "exit", *_steps(name, vr, 0, 1), *gr,
            *_steps(name, vr, 1, 499), "save:mine.bin", *_steps(name, vr, 500, 1), *gr,
            *_steps(name, vr, 501, 499), *gr, "term", "free"]
    if other:
        cmds += _cross(name, md, vr, other)
    return cmds + ["inst:bad", "setup:0", "enter", f"sr:{vr[BAD[name]]}:-1", "exit=3", "free"]


def _cross(name, md, vr, other):
    gr = _reads(md)
    return ["inst:cross", "setup:0", "enter", "exit", f"load:{other}", "save:again.bin",
            *_steps(name, vr, 500, 1), *gr, *_steps(name, vr, 501, 499), *gr, "term", "free"]


def _values(out: str) -> dict:
    """{instance: [values of its gr lines in order]} of a host's output."""
    return host_reads(out, "gr", float)


def _close(a, b, scale):
    """Largest difference of two lists of outputs relative to each output's magnitude
    (`scale`: its largest magnitude in the run, at least 1e-300)."""
    assert len(a) == len(b) == len(scale)
    return max(abs(x - y) / max(m, 1e-300) for x, y, m in zip(a, b, scale))


def _log_lines(out: str, instance: str):
    return [line for line in out.splitlines() if line.startswith(f"log {instance} ")]


@pytest.mark.parametrize("name", NAMES)
def test_win64_binary_under_wine_equals_linux64_and_states_cross_platforms(
        name, fmu_path, hosts, wine_env, tmp_path):
    host, host_exe = hosts
    fmu = fmu_path(name)
    d = tmp_path / "Gëar 100%"                        # a resource URI with %-escapes
    md, vr = unzip_fmu(fmu, d)
    so = d / "binaries" / "linux64" / f"{name}.so"
    dll = d / "binaries" / "win64" / f"{name}.dll"
    assert so.is_file() and dll.is_file()
    linux_dir, win_dir = tmp_path / "linux", tmp_path / "win"
    linux_dir.mkdir()
    win_dir.mkdir()

    def linux(*cmds):
        r = subprocess.run(["env", "-i", str(host), str(so), d.as_uri(), md.guid, *cmds],
                           cwd=linux_dir, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        return r.stdout

    # 1. linux64: run, save at the half
    lin = linux(*_commands(name, md, vr))
    shutil.copy(linux_dir / "mine.bin", win_dir / "linux.bin")
    # 2. win64 under Wine: run, save at the half, continue from the linux64 state
    uri = "file:///C:/Users/Public/G%C3%ABar%20100%25/resources"
    r = subprocess.run([WINE, str(host_exe), _windows_path(dll), uri, md.guid,
                        *_commands(name, md, vr, "linux.bin")],
                       cwd=win_dir, env=wine_env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    win = r.stdout
    shutil.copy(win_dir / "mine.bin", linux_dir / "win.bin")
    # 3. linux64 continues from the win64 state
    lin_cross = linux(*_cross(name, md, vr, "win.bin"))

    # the bad parameter: fmi2Error (the host expected status 3) and the same message
    bad_l, bad_w = _log_lines(lin, "bad"), _log_lines(win, "bad")
    assert bad_l == bad_w and len(bad_l) == 1, (bad_l, bad_w)
    assert re.match(rf"log bad 3 logStatusError: {name}: parameter '{BAD[name]}' = -1\.0 .*"
                    r"is invalid; valid range: ", bad_w[0]), bad_w

    k = len(_reads(md))
    lv, wv = _values(lin)["run"], _values(win)["run"]
    assert len(lv) == len(wv) == 3 * k and all(map(math.isfinite, lv + wv))
    lwc, wlc = _values(win)["cross"], _values(lin_cross)["cross"]   # linux->win, win->linux
    scale = [max(abs(v[j + i * k]) for v in (lv, wv) for i in range(3)) for j in range(k)]
    # the states: same size and header (magic, version, GUID, sizes) on both platforms; a
    # state restored on the other platform is saved again byte for byte
    a, b = (linux_dir / "mine.bin").read_bytes(), (win_dir / "mine.bin").read_bytes()
    assert len(a) == len(b) and a[:64] == b[:64] and a[72:96] == b[72:96]
    assert (win_dir / "again.bin").read_bytes() == a
    assert (linux_dir / "again.bin").read_bytes() == b
    if name in ("GearPair6", "GearPair5"):
        # the nominal rattling pair, the case that drifted: the teeth separate during the
        # steps read (contact_loss > 0: measured 4 of 17 samples in each of the 1000 steps)
        names = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        j = names.index("contact_loss")
        assert all(lv[j + i * k] > 0 for i in range(3)), [lv[j + i * k] for i in range(3)]
    # one step from the start, one step from a state saved by the other platform (against
    # that platform's own continuation), the end: all equal (EXACT)
    step1 = {"win64 vs linux64, step 1": _close(lv[:k], wv[:k], scale)}
    cross = {"linux64 state on win64, step 501": _close(lwc[:k], lv[k:2 * k], scale),
             "win64 state on linux64, step 501": _close(wlc[:k], wv[k:2 * k], scale)}
    last = {"win64 vs linux64, step 1000": _close(lv[2 * k:], wv[2 * k:], scale),
            "linux64 state on win64, step 1000": _close(lwc[k:], lv[2 * k:], scale),
            "win64 state on linux64, step 1000": _close(wlc[k:], wv[2 * k:], scale)}
    print(f"\n{name}: largest relative difference of the Real outputs: "
          + ", ".join(f"{key} {v:.1e}" for key, v in {**step1, **cross, **last}.items()))
    for measured in (step1, cross, last):
        assert max(measured.values()) == EXACT, measured
    assert lv == wv and lwc == lv[k:] and wlc == wv[k:]         # the same doubles, all of them


HOST3_SOURCE = ROOT / "tests" / "c_host" / "host3.c"


def test_fmi3_win64_binary_under_wine_equals_linux64_with_early_return(wine_env, tmp_path):
    """The FMI 3.0 GearPair6 (binaries x86_64-linux and x86_64-windows) in the plain FMI 3.0
    C host tests/c_host/host3.c, built with gcc and with mingw-w64 (run by Wine): 1000 mesh
    periods with early return allowed (every return resumed towards the next communication
    point; the nominal pair rattles), every Real output after every step the same on both
    (EXACT: bit for bit, as the FMI 2.0 binaries above), the same number of early returns."""
    from gearfmu.fmi.build import build_fmu

    fmu = build_fmu("GearPair6", tmp_path / "fmi3", fmi=3,
                    platforms=["linux64", "win64"], progress=False)
    d = tmp_path / "fmu"
    md, vr = unzip_fmu(fmu, d)
    subprocess.run(["gcc", "-O1", "-Wall", "-Werror", "-std=gnu11", "-o",
                    str(tmp_path / "host3"), str(HOST3_SOURCE), "-ldl"], check=True)
    subprocess.run([MINGW, "-O1", "-Wall", "-Werror", "-std=gnu11",
                    "-D__USE_MINGW_ANSI_STDIO=1", "-static-libgcc", "-o",
                    str(tmp_path / "host3.exe"), str(HOST3_SOURCE)], check=True)
    vrs = ",".join(str(v.valueReference) for v in md.modelVariables
                   if v.causality == "output" and v.type == "Float64")
    args = [md.guid, "1000", repr(TM), "1", vrs]

    def run(cmd, env=None):
        r = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=1800,
                           env=env)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        return r.stdout.splitlines()

    lin = run([str(tmp_path / "host3"), str(d / "binaries" / "x86_64-linux" / "GearPair6.so")])
    win = run([WINE, str(tmp_path / "host3.exe"),
               _windows_path(d / "binaries" / "x86_64-windows" / "GearPair6.dll")], wine_env)
    assert len(lin) == len(win) == 1001 and lin[-1].startswith("early ")
    assert int(lin[-1].split()[1]) == int(win[-1].split()[1]) >= 1000

    def values(line):       # the hex floats as numbers (mingw may normalise %a otherwise)
        return [float.fromhex(x) for x in line.split()[1:]]
    first = next((k for k in range(1000) if values(lin[k]) != values(win[k])), None)
    assert EXACT == 0.0 and first is None, f"win64 differs from linux64 after step {first}"


def test_dlls_import_kernel32_msvcrt_only_export_fmi2_only(fmu_path, tmp_path):
    from gearfmu.fmi.native.build import dll_imports_exports

    sizes = []
    for name in NAMES:
        fmu = fmu_path(name)
        with zipfile.ZipFile(fmu) as z:
            # the documentation and icon first (docs/fmus.md), aarch64-linux: test_aarch64
            assert z.namelist()[:5] == ["modelDescription.xml", "documentation/index.html",
                                        "model.png", f"binaries/linux64/{name}.so",
                                        f"binaries/win64/{name}.dll"]
            z.extractall(tmp_path / name)
            infos = {i.filename: i for i in z.infolist()}
        dll = tmp_path / name / "binaries" / "win64" / f"{name}.dll"
        imports, exports = dll_imports_exports(dll)
        assert sorted(i.lower() for i in imports) == ["kernel32.dll", "msvcrt.dll"], imports
        assert exports and all(e.startswith("fmi2") for e in exports), exports
        for fn in ("fmi2Instantiate", "fmi2DoStep", "fmi2SerializeFMUstate",
                   "fmi2DeSerializeFMUstate", "fmi2GetTypesPlatform"):
            assert fn in exports
        sizes.append((name, fmu.stat().st_size, infos[f"binaries/linux64/{name}.so"].file_size,
                      infos[f"binaries/win64/{name}.dll"].file_size))
    for name, fmu_size, so, dll in sizes:
        print(f"{name}: FMU {fmu_size / 1e3:.0f} kB (linux64 .so {so / 1e3:.0f} kB, "
              f"win64 .dll {dll / 1e3:.0f} kB, uncompressed)")
        assert fmu_size < 1_000_000


def test_fmpy_validates_the_two_platform_fmus(fmu_path):
    from fmpy.validation import validate_fmu

    for name in NAMES:
        problems = validate_fmu(str(fmu_path(name)))
        assert problems == [], (name, problems)


def test_platforms_option(tmp_path):
    from gearfmu.fmi.build import build_fmu
    from gearfmu.errors import BuildError
    from gearfmu.fmi.native.build import platform_status

    assert platform_status()["linux64"] is None and platform_status()["win64"] is None
    only = build_fmu("Load", tmp_path / "w", platforms=["win64"])
    with zipfile.ZipFile(only) as z:
        assert z.namelist() == ["modelDescription.xml", "documentation/index.html", "model.png",
                                "binaries/win64/Load.dll"]
    with pytest.raises(BuildError, match="unknown platforms.*darwin64"):
        build_fmu("Load", tmp_path / "x", platforms=["darwin64"])


def test_missing_cross_compiler_is_reported(monkeypatch):
    from gearfmu.fmi.native.build import platform_status

    monkeypatch.setenv("GEARFMU_MINGW_CC", "/nonexistent/x86_64-w64-mingw32-gcc")
    status = platform_status()
    assert status["linux64"] is None
    assert "gcc-mingw-w64-x86-64" in status["win64"]


#: what the kernel objects may still take from the C library: exactly rounded operations only
#: (IEEE 754 defines their result; no library can round them differently)
EXACT_LIBM = {"floor", "ceil", "rint", "trunc", "nextafter", "fmax", "fmin", "fabs", "sqrt",
              "copysign", "memset", "memcpy", "memmove"}
#: transcendental and power functions of the C library (rounded differently by each)
TRANSCENDENTAL = {"sin", "cos", "tan", "sincos", "asin", "acos", "atan", "atan2", "exp", "exp2",
                  "expm1", "log", "log2", "log10", "log1p", "pow", "hypot", "sinh", "cosh",
                  "tanh", "cbrt", "erf", "erfc", "tgamma", "lgamma"}


def _undefined(obj: Path) -> set:
    """Symbols an object takes from outside, less numba's own (mangled njit callees that a
    COFF object also lists, its runtime, the Python error-path stubs of runtime.c)."""
    def names(*flags):
        r = subprocess.run(["nm", *flags, str(obj)], capture_output=True, text=True, check=True)
        return {line.split()[-1] for line in r.stdout.splitlines() if line.strip()}

    out = names("-u") - names("--defined-only")
    return {s for s in out if not s.startswith(("_ZN", "NRT_", "Py", "_Py", "numba_"))} | (
        {"nextafter"} if "numba_nextafter" in out else set())


def test_no_libm_transcendental_in_the_objects_or_binaries(fmu_path, tmp_path):
    """Each FMU's kernel objects (linux64 ELF, win64 COFF, as linked) take from the C
    library exactly rounded operations only (EXACT_LIBM), and neither the .so's dynamic
    imports nor the DLL's import table names a transcendental (TRANSCENDENTAL)."""
    from gearfmu.fmi.native.compile import compile_in_child

    for name in NAMES:
        fmu = fmu_path(name)                   # built: the objects come from the cache
        objs = {"linux64": tmp_path / f"{name}-linux64.o", "win64": tmp_path / f"{name}-win64.o"}
        compile_in_child(ROOT / "fmus" / f"{name}.py", objs)
        for plat, obj in objs.items():
            assert _undefined(obj) <= EXACT_LIBM, (name, plat, _undefined(obj) - EXACT_LIBM)
        d = tmp_path / name
        with zipfile.ZipFile(fmu) as z:
            z.extractall(d)
        r = subprocess.run(["nm", "-D", "--undefined-only", str(d / "binaries" / "linux64" / f"{name}.so")],
                           capture_output=True, text=True, check=True)
        so_imports = {line.split()[-1].split("@")[0] for line in r.stdout.splitlines() if line.strip()}
        assert so_imports & TRANSCENDENTAL == set(), (name, so_imports & TRANSCENDENTAL)
        r = subprocess.run([shutil.which("x86_64-w64-mingw32-objdump") or "objdump", "-p",
                            str(d / "binaries" / "win64" / f"{name}.dll")],
                           capture_output=True, text=True, check=True)
        dll_imports = set(re.findall(r"^\s+[0-9a-f]+\s+\d+\s+(\w+)$", r.stdout, re.M))
        assert "malloc" in dll_imports                                   # the table was read
        assert {i.lstrip("_") for i in dll_imports} & TRANSCENDENTAL == set(), name
