"""The C layer of every native FMU under AddressSanitizer and UndefinedBehaviorSanitizer.

Each native FMU is built again with ``-fsanitize=address,undefined`` on the C layer
(``gearfmu.fmi.native.build.build_native_fmu(..., cflags=...)``; the numba kernels' object
is linked as it is: numba's LLVM code is not instrumented, but every allocation, also the
kernels', goes through the sanitizer's malloc). A child Python with the ASan runtime
preloaded runs the FMU tests' core sequence (``fmu_ctypes_host.core``) and a short fuzz of
forged states (``fmu_ctypes_host.fuzz``, 150 per FMU) on it, and the FMI 3.0 build of the same
layer the core sequence through fmpy (``fmu_ctypes_host.core3``: fmi3_layer.c, FlexibleTrain's
array outputs with the nValues rule): no sanitizer report, statuses as in the uninstrumented
tests. Skips, saying why, where gcc or its sanitizer runtimes are
missing.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
NATIVE = ("Motor", "Load", "GearPair6", "GearPair5", "FlexibleTrain")
FLAGS = ("-fsanitize=address,undefined", "-fno-sanitize-recover=undefined",
         "-fno-omit-frame-pointer", "-g")
N_FUZZ = 150


def _runtime() -> str | None:
    """Path of gcc's libasan.so, or why the sanitizers cannot be used here (as a string
    starting with 'skip: ')."""
    cc = shutil.which("gcc")
    if cc is None:
        return "skip: no gcc on PATH"
    asan = subprocess.run([cc, "-print-file-name=libasan.so"], capture_output=True,
                          text=True).stdout.strip()
    if not os.path.isabs(asan) or not os.path.exists(asan):
        return "skip: gcc has no AddressSanitizer runtime (libasan.so; apt-get install libasan8)"
    probe = subprocess.run([cc, *FLAGS, "-shared", "-fPIC", "-x", "c", "-", "-o", os.devnull],
                           input="int f(int *p) { return p[1] + 1; }\n", capture_output=True,
                           text=True)
    if probe.returncode != 0:
        return f"skip: gcc cannot build with {' '.join(FLAGS[:1])}: {probe.stderr[-300:]}"
    return asan


@pytest.fixture(scope="module")
def sanitized(tmp_path_factory):
    rt = _runtime()
    if rt.startswith("skip: "):
        pytest.skip(rt[6:])
    from gearfmu.fmi.build import DEFINITIONS_DIR, load_definition
    from gearfmu.fmi.native.build import build_native_fmu

    out = tmp_path_factory.mktemp("asan")
    dirs = {}

    def get(name, fmi=2):
        if (name, fmi) not in dirs:
            path = DEFINITIONS_DIR / f"{name}.py"
            fmu = build_native_fmu(load_definition(path), path, out / f"fmi{fmi}",
                                   platforms=["linux64"], cflags=FLAGS, fmi=fmi)
            d = tmp_path_factory.mktemp(f"asan_{name}_{fmi}")
            with zipfile.ZipFile(fmu) as z:
                z.extractall(d)
            dirs[name, fmi] = d
        return dirs[name, fmi]

    get.runtime = rt
    return get


def _child(sanitized, *args):
    env = {**os.environ, "LD_PRELOAD": sanitized.runtime, "GEARFMU_HOST_NO_NUMBA": "1",
           # leaks: the interpreter's own allocations at exit are not the FMU's
           "ASAN_OPTIONS": "detect_leaks=0:exitcode=99:abort_on_error=0",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1:exitcode=98"}
    proc = subprocess.run([sys.executable, str(HERE / "fmu_ctypes_host.py"), *map(str, args)],
                          capture_output=True, text=True, timeout=1200, env=env)
    report = [l for l in proc.stderr.splitlines()
              if "AddressSanitizer" in l or "runtime error:" in l or "LeakSanitizer" in l]
    assert proc.returncode == 0 and not report, (proc.returncode, proc.stderr[-6000:])
    return json.loads([l for l in proc.stdout.splitlines() if l.startswith("{")][-1])


@pytest.mark.parametrize("name", NATIVE)
def test_core_sequence_under_sanitizers(sanitized, name):
    r = _child(sanitized, "core", sanitized(name))
    OK, ERROR = 0, 3
    assert r["init"] == OK and r["steps"] == [OK] * 5 and r["get"] == OK
    assert r["bad_vr"] == ERROR and r["nan_step"] == ERROR
    assert r["set_state"] == OK and r["same_after_restore"]
    assert r["reset"] == OK and r["reinit"] == OK and r["terminate"] == OK
    assert r["messages"] >= 2          # the two refused calls said why


@pytest.mark.parametrize("name", NATIVE)
def test_fmi3_core_sequence_under_sanitizers(sanitized, name):
    """The FMI 3.0 face (fmi3_layer.c), FlexibleTrain's array outputs q and q_dot included:
    every Float64 output read in one call with the nValues rule, one value short refused."""
    r = _child(sanitized, "core3", sanitized(name, 3))
    OK, ERROR = 0, 3
    assert r["init"] == OK and r["exit_init"] == OK and r["steps"] == [OK] * 5
    assert r["n_values"][0] == r["n_values"][1] and r["finite"]
    assert r["arrays"] == (2 if name == "FlexibleTrain" else 0)
    assert r["short"] == ERROR and r["nan_step"] == ERROR
    assert r["set_state"] == OK and r["same_after_restore"]
    assert r["reset"] == OK and r["reinit"] == OK and r["terminate"] == OK
    assert r["messages"] >= 2          # the two refused calls said why


@pytest.mark.parametrize("name", NATIVE)
def test_forged_states_under_sanitizers(sanitized, name):
    r = _child(sanitized, "fuzz", sanitized(name), N_FUZZ, 7)
    assert r["n_failures"] == 0, r["failures"]
    assert r["outcome"]["refused"] > 0 and r["outcome"]["restored"] > 0
