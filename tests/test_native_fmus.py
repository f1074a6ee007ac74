"""Native FMUs (gearfmu.fmi.native): no Python inside, same results as the pythonfmu FMUs.

Exactness (same kernels, same floating-point operations): every output of the native
GearPair6 / GearPair5 equals the pythonfmu FMU's bit for bit after initialisation and after
each step, at communication steps T_M and T_M/16; the numba static equilibrium equals the
scipy solution (the reference, ``JournalBearing._static_equilibrium_scipy``) to 1e-13 Cr.
Interface: the binary needs libc/libm only and exports fmi2* only, holds no path of the
build machine, runs from a copy in another folder in a C host under ``env -i`` and in a
fresh venv that has only fmpy; several FMUs loaded one after another in one process; 1000
load/free cycles; 8 instances on 8 threads; refused FMU states.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from gearfmu.physics.params import GearPairParams
from helpers import open_slave, output_refs, trajectory

P = GearPairParams()
TM = 2 * math.pi / (P.n1 * 0.15 * P.omega0)
NATIVE = ("Motor", "Load", "GearPair6", "GearPair5", "FlexibleTrain")
ERROR = 3
ROOT = Path(__file__).resolve().parents[1]


def _native(fmu_path, names):
    out = []
    for n in names:
        try:
            out.append(fmu_path(n))
        except Exception as e:  # noqa: BLE001 - an FMU without a native build yet
            if "no native adapter" in str(e):
                continue
            raise
    return out


# ---------------------------------------------------------------- exactness
@pytest.mark.parametrize("name", ["GearPair6", "GearPair5"])
@pytest.mark.parametrize("h", [TM, TM / 16])
def test_native_equals_pythonfmu_bit_for_bit(fmu_path, name, h):
    native = trajectory(fmu_path(name), h, 24)
    python = trajectory(fmu_path(name, "pythonfmu"), h, 24)
    assert native.shape == python.shape and np.all(np.isfinite(native))
    assert np.array_equal(native, python)        # same kernels, same operations
    assert np.ptp(native[:, 0]) > 0              # the state moves


def test_numba_static_equilibrium_equals_scipy():
    from gearfmu.physics.bearing import JournalBearing

    rng = np.random.default_rng(7)
    worst = 0.0
    for model in ("finite", "short"):
        b = JournalBearing(P.length, P.diameter, P.clearance, P.viscosity, model=model)
        for _ in range(60):
            W, ang = 10 ** rng.uniform(0, 3.5), rng.uniform(-math.pi, math.pi)
            spin = rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(1.5, 3.5)
            load = (W * math.cos(ang), W * math.sin(ang))
            a = b._static_equilibrium_scipy(load, spin)
            c = b.static_equilibrium(load, spin)
            worst = max(worst, abs(a[0] - c[0]) / P.clearance, abs(a[1] - c[1]) / P.clearance)
    assert worst < 1e-13, worst


# ---------------------------------------------------------------- self-contained
def test_binaries_need_libc_libm_only_export_fmi2_only_hold_no_build_path(fmu_path, tmp_path):
    from gearfmu.fmi.native.build import platform_status

    paths = _native(fmu_path, NATIVE)
    assert len(paths) >= 4
    forbidden = {str(ROOT), sys.prefix, str(Path.home()), os.path.realpath(sys.prefix)}
    for path in paths:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            # the model description, the documentation and icon (docs/fmus.md; no sources/),
            # then the binaries
            expected = ["modelDescription.xml", "documentation/index.html", "model.png",
                        f"binaries/linux64/{path.stem}.so"]
            if platform_status()["win64"] is None:            # tests/test_win64.py
                expected.append(f"binaries/win64/{path.stem}.dll")
            if platform_status()["aarch64-linux"] is None:    # tests/test_aarch64.py
                expected.append(f"binaries/aarch64-linux/{path.stem}.so")
            assert names == expected, names
            blobs = {n: z.read(n) for n in names}
            z.extractall(tmp_path / path.stem)
        for n, data in blobs.items():
            for f in forbidden:
                assert f.encode() not in data, (path.name, n, f)
            assert b"/tmp/" not in data and b"gearfmu_native_" not in data, (path.name, n)
        so = tmp_path / path.stem / "binaries" / "linux64" / f"{path.stem}.so"
        dyn = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True).stdout
        needed = re.findall(r"\(NEEDED\)\s+Shared library: \[(.+?)\]", dyn)
        assert set(needed) <= {"libc.so.6", "libm.so.6", "ld-linux-x86-64.so.2"}, needed
        assert "python" not in dyn.lower()
        syms = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True,
                              text=True).stdout.split()[2::3]
        assert syms and all(s.startswith("fmi2") for s in syms), syms
        md = read_model_description(str(path))
        assert md.coSimulation.needsExecutionTool is False


def test_guid_is_a_content_hash(fmu_path, tmp_path):
    from gearfmu.fmi.build import build_fmu

    again = build_fmu("Load", tmp_path)
    assert read_model_description(str(again)).guid == read_model_description(
        str(fmu_path("Load"))).guid
    assert read_model_description(str(fmu_path("Motor"))).guid != \
        read_model_description(str(again)).guid


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_copy_in_other_folder_runs_in_c_host_under_env_i(fmu_path, tmp_path):
    """GearPair6 from a copy in another folder in the plain C host (tests/c_host/host.c) with
    an empty environment: its outputs after 16 steps of T_M/16 equal fmpy's run of the same
    binary (the host prints 17 significant digits)."""
    exe = tmp_path / "host"
    subprocess.run(["gcc", "-O1", "-o", str(exe), str(ROOT / "tests/c_host/host.c"), "-ldl",
                    "-lm"], check=True)
    copy = tmp_path / "elsewhere" / "GP6 copy.fmu"
    copy.parent.mkdir()
    shutil.copy(fmu_path("GearPair6"), copy)
    d = tmp_path / "unz"
    with zipfile.ZipFile(copy) as z:
        z.extractall(d)
    md = read_model_description(str(copy))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    h = TM / 16
    steps = [f"step:{k * h!r}:{h!r}" for k in range(16)]
    cmd = ["env", "-i", str(exe), str(d / "binaries/linux64/GearPair6.so"), d.as_uri(), md.guid,
           "inst:g", "setup:0", "enter", "exit", *steps, f"gr:{vr['u1']}", f"gr:{vr['F_mesh']}",
           "term", "free"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    got = dict(re.findall(r"^gr (\d+) (\S+)$", r.stdout, re.M))
    ref = trajectory(copy, h, 16)
    reals, _ = output_refs(md)
    assert float(got[str(vr["u1"])]) == ref[-1][reals.index(vr["u1"])]
    assert float(got[str(vr["F_mesh"])]) == ref[-1][reals.index(vr["F_mesh"])]


_SEQUENCE = r'''
import sys, json, warnings, math
warnings.simplefilter("error")
from fmpy import simulate_fmu
out = {}
msgs = []
def logger(*a):
    msgs.append(a)
TM = float(sys.argv[1])
for k, path in enumerate(sys.argv[2:]):
    r = simulate_fmu(path, stop_time=8 * TM, output_interval=TM / 4, logger=logger,
                     debug_logging=False)
    out[f"{k}:{path}"] = [list(map(float, row)) for row in r.tolist()]
print(json.dumps({"results": out, "messages": [str(m) for m in msgs]}))
'''


def test_one_process_loads_fmus_one_after_another(fmu_path, tmp_path):
    """Motor, GearPair6, FlexibleTrain, GearPair5, Load and GearPair6 again through
    fmpy.simulate_fmu in one fresh process (fmpy frees each FMU and deletes its folder):
    all run, no message or warning, the two GearPair6 runs are equal."""
    import json

    order = [n for n in ("Motor", "GearPair6", "FlexibleTrain", "GearPair5", "Load", "GearPair6")]
    paths = []
    for n in order:
        p = _native(fmu_path, [n])
        if p:
            paths.append(str(p[0]))
    script = tmp_path / "seq.py"
    script.write_text(_SEQUENCE)
    r = subprocess.run([sys.executable, "-W", "error", str(script), repr(TM), *paths],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    data = json.loads(r.stdout)
    assert data["messages"] == []
    res = list(data["results"].values())
    assert len(res) == len(paths)
    gp6 = [v for k, v in data["results"].items() if k.endswith("GearPair6.fmu")]
    assert len(gp6) == 2 and gp6[0] == gp6[1] and len(gp6[0]) == 33


#: the start of the memory scripts: the FMU extracted, the resident set size, an instance
#: initialised at t = 0
_RSS_HEAD = r'''
import sys, resource
import fmpy
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
d = fmpy.extract(path)
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize()
def started():
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="c")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s
'''

_CYCLES = _RSS_HEAD + r'''
marks = {}
for k in range(1000):
    s = started()
    s.doStep(0.0, float(sys.argv[2]))
    st = s.getFMUstate()
    s.setFMUstate(st)
    s.freeFMUstate(st)
    s.terminate()
    s.freeInstance()
    s.freeLibrary()
    if k + 1 in (100, 1000):
        marks[k + 1] = rss()
print(marks[100], marks[1000])
'''


def test_thousand_load_free_cycles_keep_memory_bounded(fmu_path, tmp_path):
    """1000 cycles of load library / instantiate / initialise / doStep / get+set+free state /
    free / unload of GearPair6: the resident set grows by less than 4 MB between cycle 100
    and cycle 1000 (measured: 0.65 MB, 38.5 -> 39.2 MB; the pythonfmu FMUs grew by about
    65 MB per 200 cycles, issue 15)."""
    script = tmp_path / "cycles.py"
    script.write_text(_CYCLES)
    r = subprocess.run([sys.executable, str(script), str(fmu_path("GearPair6")), repr(TM / 16)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    a, b = map(int, r.stdout.split())
    assert b - a < 4 * 2**20, (a, b)


_STEPS = _RSS_HEAD + r'''
s = started()
h = float(sys.argv[2])
marks = {}
for k in range(3000):
    s.doStep(k * h, h)
    if k + 1 in (200, 3000):
        marks[k + 1] = rss()
s.terminate()
s.freeInstance()
print(marks[200], marks[3000])
'''


@pytest.mark.parametrize("name", ["GearPair6", "FlexibleTrain"])
def test_thousands_of_steps_keep_memory_bounded(fmu_path, tmp_path, name):
    """3000 steps of T_M of one instance: the resident set grows by less than 2 MB between
    step 200 and step 3000. Each step makes its work arrays (outputs, samples, crossings:
    kilobytes) and numba's reference counts free them (compiled without atomics,
    gearfmu.fmi.native.compile.plain_reference_counts: a decrement that never reached zero
    kept every one, tens of megabytes here)."""
    script = tmp_path / "steps.py"
    script.write_text(_STEPS)
    r = subprocess.run([sys.executable, str(script), str(fmu_path(name)), repr(TM)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    a, b = map(int, r.stdout.split())
    assert b - a < 2 * 2**20, (a, b)


def test_eight_instances_on_eight_threads_equal_a_serial_run(fmu_path):
    """fmpy's ctypes calls release the GIL: 8 GearPair6 instances (different M1) stepped
    concurrently on 8 threads end bit for bit where the same instances stepped one after
    another end."""
    path = fmu_path("GearPair6")
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    import fmpy
    d = fmpy.extract(str(path))
    h = TM / 8

    def run(k, out):
        s, _ = open_slave(path, f"t{k}", unzipdir=d)
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal([vr["M1"]], [P.M1.M0 * (1 + 0.02 * k)])
        s.exitInitializationMode()
        for j in range(60):
            s.doStep(j * h, h)
        out[k] = s.getReal([vr["u1"], vr["v1"], vr["F_mesh"], vr["omega1"]])
        s.freeInstance()

    serial, threaded = {}, {}
    for k in range(8):
        run(k, serial)
    threads = [threading.Thread(target=run, args=(k, threaded)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert threaded == serial and len(set(map(tuple, serial.values()))) == 8


# ---------------------------------------------------------------- FMU states
def test_bad_states_are_refused_and_the_instance_goes_on(fmu_path):
    path = fmu_path("GearPair6")
    log = []
    s, md = open_slave(path, "g", log)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, TM)
    good = bytes(s.serializeFMUstate(s.getFMUstate()))
    assert good[:8] == b"GFMUSTAT" and int.from_bytes(good[8:12], "little") == 1
    assert good[16:16 + len(md.guid)] == md.guid.encode()
    ref = s.getReal([vr["u1"], vr["F_mesh"]])

    motor, _ = open_slave(fmu_path("Motor"), "m")
    motor.setupExperiment(startTime=0.0)
    motor.enterInitializationMode()
    motor.exitInitializationMode()
    foreign = bytes(motor.serializeFMUstate(motor.getFMUstate()))
    tampered = bytearray(good)
    tampered[200] ^= 0x01
    cases = {
        "garbage": (os.urandom(len(good)), "not a gearfmu native FMU state"),
        "truncated": (good[:-9], "truncated"),
        "foreign": (foreign, "belongs to another FMU"),
        "tampered": (bytes(tampered), "checksum mismatch"),
        "empty": (b"", "not a gearfmu native FMU state"),
    }
    for what, (blob, expected) in cases.items():
        with pytest.raises(FMICallException) as e:
            s.deSerializeFMUstate(blob)
        assert e.value.status == ERROR, what
        assert expected in log[-1][1], (what, log[-1])
    # still usable: the good state restores and replays bit for bit
    s.doStep(TM, TM)
    after = s.getReal([vr["u1"], vr["F_mesh"]])
    st = s.deSerializeFMUstate(good)
    s.setFMUstate(st)
    assert s.getReal([vr["u1"], vr["F_mesh"]]) == ref
    s.doStep(TM, TM)
    assert s.getReal([vr["u1"], vr["F_mesh"]]) == after
    s.freeFMUstate(st)
    motor.freeInstance()
    s.freeInstance()


def test_use_after_free_of_a_state_and_double_free_are_refused(fmu_path):
    from fmpy.fmi2 import fmi2FMUstate
    import ctypes

    log = []
    s, _ = open_slave(fmu_path("Load"), "l", log)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    st = s.getFMUstate()
    stale = fmi2FMUstate(st.value)
    s.freeFMUstate(st)
    with pytest.raises(FMICallException):
        s.setFMUstate(stale)
    assert "not a live FMU state" in log[-1][1]
    with pytest.raises(FMICallException):
        s.fmi2FreeFMUstate(s.component, ctypes.byref(stale))
    assert "already freed" in log[-1][1]
    s.doStep(0.0, 0.1)            # the instance goes on
    s.freeInstance()


def test_nan_and_inconsistent_communication_points_are_errors(fmu_path):
    log = []
    s, _ = open_slave(fmu_path("Motor"), "m", log)
    s.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException):
        s.doStep(0.0, 0.1)                      # before initialisation
    assert "fmi2DoStep is not allowed in instantiated" in log[-1][1]
    s.enterInitializationMode()
    s.exitInitializationMode()
    for t, h, what in ((math.nan, 0.1, "currentCommunicationPoint = nan"),
                       (0.5, 0.1, "currentCommunicationPoint = 0.5"),
                       (0.0, math.nan, "step size nan"), (0.0, -1.0, "step size -1.0")):
        with pytest.raises(FMICallException):
            s.doStep(t, h)
        assert what in log[-1][1], log[-1]
    s.doStep(0.0, 0.1)
    s.doStep(0.1, 0.1)
    s.freeInstance()


@pytest.mark.slow
def test_runs_in_a_fresh_venv_with_only_fmpy(fmu_path, tmp_path):
    """A venv with fmpy and nothing of gearfmu (no numba, no numpy beyond fmpy's needs) runs
    GearPair6 from a copy, equal to this process's run."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "fmpy"], capture_output=True,
                       text=True, timeout=600)
    if r.returncode != 0:
        pytest.skip(f"pip install fmpy failed here: {r.stderr[-300:]}")
    assert subprocess.run([str(py), "-c", "import numba"], capture_output=True).returncode != 0
    copy = tmp_path / "copy" / "GearPair6.fmu"
    copy.parent.mkdir()
    shutil.copy(fmu_path("GearPair6"), copy)
    code = ("import sys, json; from fmpy import simulate_fmu; r = simulate_fmu(sys.argv[1], "
            "stop_time=float(sys.argv[2]), output_interval=float(sys.argv[3]), output=['u1', "
            "'F_mesh']); print(json.dumps([list(map(float, x)) for x in r.tolist()]))")
    r = subprocess.run(["env", "-i", str(py), "-c", code, str(copy), repr(4 * TM), repr(TM / 4)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    import json
    from fmpy import simulate_fmu
    ref = simulate_fmu(str(copy), stop_time=4 * TM, output_interval=TM / 4,
                       output=["u1", "F_mesh"])
    assert json.loads(r.stdout) == [list(map(float, x)) for x in ref.tolist()]


def test_missing_compiler_is_a_clear_build_error(monkeypatch):
    from gearfmu.errors import BuildError
    from gearfmu.fmi.native.build import find_compiler

    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(BuildError, match="needs a C compiler.*--backend pythonfmu"):
        find_compiler()


def test_non_ascii_and_percent_extraction_folder(fmu_path, tmp_path):
    """The native FMUs need no resources; an extraction folder named with non-ASCII
    characters and '%' (its resource URI percent-encoded) runs like any other."""
    import fmpy
    from fmpy import simulate_fmu

    d = tmp_path / "Gëar 100% ü"
    d.mkdir()
    path = fmu_path("Load")
    unz = fmpy.extract(str(path), unzipdir=str(d))
    r = simulate_fmu(unz, stop_time=0.3, output_interval=0.1,
                     start_values={"omega": 100.0, "a": 1e-3})
    assert list(r["M"]) == [GearPairParams().M2.M0 + 1e-3 * 100.0 ** 2] * 4


def test_reset_returns_to_the_start_values(fmu_path):
    path = fmu_path("GearPair6")
    s, md = open_slave(path, "r")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    reals, ints = output_refs(md)

    def run(M1):
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        if M1 is not None:
            s.setReal([vr["M1"]], [M1])
        s.exitInitializationMode()
        for k in range(4):
            s.doStep(k * TM, TM)
        return s.getReal(reals) + s.getInteger(ints)

    first = run(None)
    s.reset()
    changed = run(1.5 * P.M1.M0)
    s.reset()
    assert run(None) == first != changed
    s.freeInstance()
