"""The aarch64-linux binaries of the native FMUs, cross-built on x86-64, run under QEMU.

For each of the six native FMUs, ``tests/c_host/host.c`` is built twice: with gcc (it loads
``binaries/linux64/<id>.so``) and with ``aarch64-linux-gnu-gcc`` (run by ``qemu-aarch64 -L
<aarch64 sysroot>``, it loads ``binaries/aarch64-linux/<id>.so``). Both hosts run the same
commands: instantiate, initialise, the Real outputs, N + N steps (one mesh period T_M each for
the gear pairs and the train: GearPair6 and GearPair5 over 1000 mesh periods of the nominal
rattling pair, as tests/test_win64.py; 1 ms with a ramped input for Motor, Load and Shaft),
the outputs after each half, a serialized FMU state after the first half, a bad parameter
-> fmi2Error with its message. fmpy (on x86-64, the linux64 binary) runs the same commands
and serializes its state after the first half. The outputs are printed as C99 hex floats
(``grx``: every bit) and compared as bit patterns.

Checked: the aarch64 binary computes the x86-64 outputs bit for bit; its FMU state is the
same bytes as the x86-64 one; a state serialized by fmpy on x86-64 restores in the aarch64
host, is serialized again byte for byte and continues there to the x86-64 outputs, and a
state serialized on aarch64 restores in fmpy on x86-64 and continues to the aarch64 outputs;
the error message is the same text. Why bits can be equal across two instruction sets: the
kernels are compiled from one LLVM IR without fast-math flags or fma intrinsics
(gearfmu.fmi.native.compile.strict_fp), call no libm function that rounds differently per
platform (gearfmu.physics.fmath), and neither LLVM nor gcc (``-ffp-contract=off``) may fuse
a multiply and an add into AArch64's ``fmadd`` (rounding once where x86-64 rounds twice):
checked here on the disassembly. Also: the binaries need libc, libm and the loader only and
export fmi2* only; fmpy validates the three-platform FMUs.

The FMI 3.0 GearPair6 too, with early return, in the FMI 3.0 host ``tests/c_host/host3.c``.

Skipped with the reason when the cross compiler (``aarch64-linux-gnu-gcc``, Debian
``gcc-aarch64-linux-gnu libc6-dev-arm64-cross``) or ``qemu-aarch64`` (``qemu-user``) is missing.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import pytest

from gearfmu.physics.params import GearPairParams
from helpers import host_reads, unzip_fmu     # the FMU unpacked for a C host, its value references

ROOT = Path(__file__).resolve().parents[1]
HOST_SOURCE = ROOT / "tests" / "c_host" / "host.c"
P = GearPairParams()
TM = 2 * math.pi / (P.n1 * 0.15 * P.omega0)      # one mesh period of the nominal pair [s]
NAMES = ("Motor", "Load", "GearPair6", "GearPair5", "FlexibleTrain", "Shaft")
CC = os.environ.get("GEARFMU_AARCH64_CC") or "aarch64-linux-gnu-gcc"
PREFIX = Path(CC.split()[0]).name[:-len("gcc")]            # of the cross binutils
QEMU = shutil.which("qemu-aarch64")
SYSROOT = os.environ.get("GEARFMU_AARCH64_SYSROOT") or "/usr/aarch64-linux-gnu"
#: steps per half run: GearPair6 / GearPair5 2 x 500 mesh periods (the 1000 of the issue);
#: FlexibleTrain 2 x 50 (QEMU runs its kernel ~20x slower than the machine: 2 x 100 took 90 s
#: of a 3-minute budget on a loaded machine; ``GEARFMU_QEMU_LONG=1`` runs the 2 x 500, more
#: than 15 minutes under QEMU there);
#: Motor, Load, Shaft 2 x 500 steps of 1 ms
LONG = bool(os.environ.get("GEARFMU_QEMU_LONG"))
HALF = {"Motor": 500, "Load": 500, "GearPair6": 500, "GearPair5": 500,
        "FlexibleTrain": 500 if LONG else 50, "Shaft": 500}
#: input ramped by the host for the FMUs without dynamics: (input, output read, u0, du)
RAMP = {"Motor": ("omega", "M", -100.0, 0.4), "Load": ("omega", "M", 0.0, 0.5),
        "Shaft": ("phi_a", "T", 0.0, 1e-4)}
#: a parameter per FMU set to -1 (out of range) to get fmi2Error at exitInitializationMode
BAD = {"Motor": "s_k", "Load": "a", "GearPair6": "viscosity", "GearPair5": "viscosity",
       "FlexibleTrain": "viscosity", "Shaft": "k_t"}

needs_cross = [
    pytest.mark.skipif(shutil.which(CC.split()[0]) is None,
                       reason=f"needs the aarch64 cross compiler {CC} (apt-get install "
                              "gcc-aarch64-linux-gnu libc6-dev-arm64-cross)"),
    pytest.mark.skipif(QEMU is None, reason="needs qemu-aarch64 (apt-get install qemu-user)"),
    pytest.mark.skipif(not Path(SYSROOT, "lib").is_dir(),
                       reason=f"needs the aarch64 C library in {SYSROOT} (libc6-dev-arm64-cross)"),
    pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc"),
]


def _cross(fn):
    for mark in needs_cross:
        fn = mark(fn)
    return fn


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    """The x86-64 and the aarch64 host; both without contraction (``t0 + (k + 1) h`` and
    ``u0 + k du`` would become fmadd on aarch64 under gcc's default)."""
    d = tmp_path_factory.mktemp("hosts")
    flags = ["-O1", "-Wall", "-Werror", "-ffp-contract=off"]
    subprocess.run(["gcc", *flags, "-o", str(d / "host"), str(HOST_SOURCE), "-ldl", "-lm"],
                   check=True)
    subprocess.run([*CC.split(), *flags, "-o", str(d / "host-a64"), str(HOST_SOURCE), "-ldl",
                    "-lm"], check=True)
    return d / "host", d / "host-a64"


def _outputs(md):
    return [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]


def _steps(name, vr, first, n):
    """Steps first .. first + n - 1 of a run."""
    if name in RAMP:
        inp, out, u0, du = RAMP[name]
        return [f"ramp:{n}:0.001:{vr[inp]}:{vr[out]}:{u0 + first * du!r}:{du!r}"]
    return [f"steps:{n}:{TM!r}"]


def _run_commands(name, md, vr):
    """Instance 'run': initialise, outputs, N steps, outputs, save (mine.bin), N steps,
    outputs."""
    n, gx = HALF[name], [f"grx:{r}" for r in _outputs(md)]
    return ["inst:run", "setup:0", "enter", "exit", *gx, *_steps(name, vr, 0, n), *gx,
            "save:mine.bin", *_steps(name, vr, n, n), *gx, "term", "free"]


def _cross_commands(name, md, vr, state):
    """Instance 'cross': initialise, load `state` (saved after N steps elsewhere), save it
    again (again.bin), N steps, outputs."""
    n, gx = HALF[name], [f"grx:{r}" for r in _outputs(md)]
    return ["inst:cross", "setup:0", "enter", "exit", f"load:{state}", "save:again.bin",
            *_steps(name, vr, n, n), *gx, "term", "free"]


def _bad_commands(name, vr):
    return ["inst:bad", "setup:0", "enter", f"sr:{vr[BAD[name]]}:-1", "exit=3", "free"]


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def _values(out: str) -> dict:
    """{instance: [bit patterns of its grx values in order]} of a host's output."""
    return host_reads(out, "grx", lambda hex_: _bits(float.fromhex(hex_)))


def _fmpy(unzipdir: Path, md, commands, cwd: Path) -> list:
    """Run host `commands` (one instance) in fmpy on this machine's linux64 binary, with the
    host's arithmetic for the time grid and the ramp; the bit patterns of its grx reads."""
    from fmpy.fmi2 import FMU2Slave

    slave, t, out = None, 0.0, []
    for cmd in commands:
        op, *arg = cmd.split(":")
        if op == "inst":
            slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                              modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=arg[0])
            slave.instantiate()
        elif op == "setup":
            t = float(arg[0])
            slave.setupExperiment(startTime=t)
        elif op == "enter":
            slave.enterInitializationMode()
        elif op == "exit":
            slave.exitInitializationMode()
        elif op == "grx":
            out.append(_bits(slave.getReal([int(arg[0])])[0]))
        elif op == "steps":
            n, h = int(arg[0]), float(arg[1])
            t0 = t
            for k in range(n):
                slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                t = t0 + (k + 1) * h
        elif op == "ramp":
            n, h, vin, u0, du = int(arg[0]), float(arg[1]), int(arg[2]), float(arg[4]), float(arg[5])
            t0 = t
            for k in range(n):
                slave.setReal([vin], [u0 + k * du])
                slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                t = t0 + (k + 1) * h
        elif op == "save":
            state = slave.getFMUState()
            (cwd / arg[0]).write_bytes(bytes(slave.serializeFMUState(state)))
            slave.freeFMUState(state)
        elif op == "load":
            state = slave.deSerializeFMUstate((cwd / arg[0]).read_bytes())
            slave.setFMUState(state)
            slave.freeFMUState(state)
            t = slave.getRealStatus(2)              # fmi2LastSuccessfulTime, as the host
        elif op == "term":
            slave.terminate()
        elif op == "free":
            slave.freeInstance()
            slave = None
        else:
            raise AssertionError(f"no fmpy equivalent for host command {cmd}")
    return out


@_cross
@pytest.mark.parametrize("name", NAMES)
def test_aarch64_binary_under_qemu_equals_x86_64_bit_for_bit_and_states_cross(
        name, fmu_path, hosts, tmp_path):
    host, host_a64 = hosts
    d = tmp_path / "fmu"
    md, vr = unzip_fmu(fmu_path(name), d)
    so = d / "binaries" / "linux64" / f"{name}.so"
    so_a64 = d / "binaries" / "aarch64-linux" / f"{name}.so"
    assert so.is_file() and so_a64.is_file()
    x86, a64, py = tmp_path / "x86", tmp_path / "a64", tmp_path / "fmpy"
    for p in (x86, a64, py):
        p.mkdir()

    def run(cmd, cwd, *cmds):
        r = subprocess.run([*cmd, d.as_uri(), md.guid, *cmds], cwd=cwd, capture_output=True,
                           text=True, timeout=7200 if LONG else 900)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        return r.stdout

    run_cmds = _run_commands(name, md, vr)
    # 1. x86-64: the plain C host, and fmpy (it serializes the state the aarch64 host loads)
    lin = run([str(host), str(so)], x86, *run_cmds, *_bad_commands(name, vr))
    fmpy_run = _fmpy(d, md, [c.replace("mine.bin", "fmpy.bin") for c in run_cmds], py)
    shutil.copy(py / "fmpy.bin", a64 / "fmpy.bin")
    # 2. aarch64 under QEMU: run, save at the half, continue from fmpy's x86-64 state
    arm = run([QEMU, "-L", SYSROOT, str(host_a64), str(so_a64)], a64, *run_cmds,
              *_cross_commands(name, md, vr, "fmpy.bin"), *_bad_commands(name, vr))
    # 3. fmpy on x86-64 continues from the aarch64 state
    shutil.copy(a64 / "mine.bin", py / "a64.bin")
    fmpy_cross = _fmpy(d, md, _cross_commands(name, md, vr, "a64.bin"), py)

    k = len(_outputs(md))
    lv, av, ac = _values(lin)["run"], _values(arm)["run"], _values(arm)["cross"]
    assert len(lv) == len(av) == len(fmpy_run) == 3 * k and len(ac) == len(fmpy_cross) == k
    assert all(math.isfinite(struct.unpack("<d", b)[0]) for b in lv)
    if name in ("GearPair6", "GearPair5"):
        # the nominal rattling pair, the case that amplifies any last-bit difference: the
        # teeth separate during the steps read (contact_loss > 0 after each half)
        names = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        j = names.index("contact_loss")
        assert all(struct.unpack("<d", lv[j + i * k])[0] > 0 for i in (1, 2))
    # exact: the same bit patterns (not a tolerance; see the module docstring for why)
    first = [i for i in range(3 * k) if lv[i] != av[i]]
    assert not first, (f"aarch64 differs from x86-64 at output {first[0] % k} of read "
                       f"{first[0] // k}: {lv[first[0]].hex()} vs {av[first[0]].hex()}")
    assert fmpy_run == lv                          # fmpy ran the same commands as the host
    assert ac == lv[2 * k:], "x86-64 (fmpy) state continued on aarch64"
    assert fmpy_cross == av[2 * k:], "aarch64 state continued on x86-64 (fmpy)"
    # the states: the same bytes on both platforms (the format has no platform-dependent
    # field); the one fmpy serialized, restored on aarch64, is serialized again unchanged
    mine_x86, mine_a64 = (x86 / "mine.bin").read_bytes(), (a64 / "mine.bin").read_bytes()
    assert mine_a64 == mine_x86 == (py / "fmpy.bin").read_bytes()
    assert (a64 / "again.bin").read_bytes() == mine_x86
    # the bad parameter: fmi2Error (the host expected status 3), the same message
    bad_x86 = [l for l in lin.splitlines() if l.startswith("log bad ")]
    bad_a64 = [l for l in arm.splitlines() if l.startswith("log bad ")]
    assert bad_x86 == bad_a64 and len(bad_x86) == 1, (bad_x86, bad_a64)
    assert re.match(rf"log bad 3 logStatusError: {name}: parameter '{BAD[name]}' = -1\.0 .*"
                    r"is invalid; valid range: ", bad_a64[0]), bad_a64


HOST3_SOURCE = ROOT / "tests" / "c_host" / "host3.c"


@_cross
def test_fmi3_aarch64_binary_under_qemu_equals_x86_64_bit_for_bit_with_early_return(tmp_path):
    """The FMI 3.0 GearPair6 (its binaries in the FMI 3.0 platform tuples x86_64-linux and
    aarch64-linux) in the plain FMI 3.0 C host tests/c_host/host3.c, built with gcc and run
    on x86-64, built with the cross compiler and run under QEMU: 1000 mesh periods with
    early return allowed (every return resumed towards the next communication point: the
    nominal pair rattles, at least one early return per period, docs/fmi3.md), and 100
    without. Every Real output after every step is the same bits on both platforms (the
    module docstring: why), and with early return the same bits as without (the resumed
    run takes the uninterrupted run's steps, tests/test_fmi3_events.py) but for the
    statistics over a step (F_mesh_max, F_mesh_min, contact_loss: over the part after the
    last early return)."""
    from gearfmu.fmi.build import build_fmu

    fmu = build_fmu("GearPair6", tmp_path / "fmi3", fmi=3,
                    platforms=["linux64", "aarch64-linux"], progress=False)
    d = tmp_path / "fmu"
    md, vr = unzip_fmu(fmu, d)
    flags = ["-O1", "-Wall", "-Werror", "-std=gnu11", "-ffp-contract=off"]
    subprocess.run(["gcc", *flags, "-o", str(tmp_path / "host3"), str(HOST3_SOURCE), "-ldl"],
                   check=True)
    subprocess.run([*CC.split(), *flags, "-o", str(tmp_path / "host3-a64"), str(HOST3_SOURCE),
                    "-ldl"], check=True)
    outs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]
    vrs = ",".join(str(v.valueReference) for v in outs)
    # the outputs over a communication step, which an early return splits
    per_step = {i for i, v in enumerate(outs)
                if v.name in ("F_mesh_max", "F_mesh_min", "contact_loss")}

    def run(cmd, so, n, early):
        r = subprocess.run([*cmd, str(d / "binaries" / so / "GearPair6.so"), md.guid, str(n),
                            repr(TM), str(early), vrs], capture_output=True, text=True,
                           timeout=1800)
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        lines = r.stdout.splitlines()
        assert len(lines) == n + 1 and lines[-1].startswith("early ")
        return lines[:-1], int(lines[-1].split()[1])

    qemu = [QEMU, "-L", SYSROOT, str(tmp_path / "host3-a64")]
    x86, n_x86 = run([str(tmp_path / "host3")], "x86_64-linux", 1000, 1)
    arm, n_arm = run(qemu, "aarch64-linux", 1000, 1)
    assert n_x86 == n_arm >= 1000
    first = next((k for k in range(1000) if x86[k] != arm[k]), None)
    assert first is None, f"aarch64 differs from x86-64 after step {first}"
    plain_x86, n0 = run([str(tmp_path / "host3")], "x86_64-linux", 100, 0)
    plain_arm, _ = run(qemu, "aarch64-linux", 100, 0)
    assert n0 == 0 and plain_arm == plain_x86

    def state(line):
        return [x for i, x in enumerate(line.split()[1:]) if i not in per_step]
    assert [state(x) for x in plain_x86] == [state(x) for x in x86[:100]]


#: AArch64 instructions that round a multiply and an add once (scalar and vector forms)
FUSED = re.compile(r"\s(f(?:n)?m(?:add|sub)|fml[as])\s")


@_cross
def test_aarch64_binaries_are_aarch64_need_libc_libm_only_export_fmi2_only_no_fma(
        fmu_path, tmp_path):
    for name in NAMES:
        fmu = fmu_path(name)
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            assert f"binaries/aarch64-linux/{name}.so" in names, names
            z.extractall(tmp_path / name)
        so = tmp_path / name / "binaries" / "aarch64-linux" / f"{name}.so"
        head = so.read_bytes()[:20]
        assert head[:4] == b"\x7fELF" and struct.unpack("<H", head[18:20])[0] == 183  # EM_AARCH64
        dyn = subprocess.run([f"{PREFIX}readelf", "-d", str(so)], capture_output=True,
                             text=True, check=True).stdout
        needed = re.findall(r"\(NEEDED\)\s+Shared library: \[(.+?)\]", dyn)
        assert set(needed) <= {"libc.so.6", "libm.so.6", "ld-linux-aarch64.so.1"}, needed
        syms = subprocess.run([f"{PREFIX}nm", "-D", "--defined-only", str(so)],
                              capture_output=True, text=True, check=True).stdout.split()[2::3]
        assert syms and all(s.startswith("fmi2") for s in syms), syms
        asm = subprocess.run([f"{PREFIX}objdump", "-d", str(so)], capture_output=True,
                             text=True, check=True).stdout
        assert re.search(r"\sfmul\s", asm) and re.search(r"\sfadd\s", asm)   # it was read
        fused = FUSED.findall(asm)
        assert not fused, (name, sorted(set(fused)))


@_cross
def test_fmpy_validates_the_three_platform_fmus(fmu_path):
    from fmpy.validation import validate_fmu

    for name in NAMES:
        problems = validate_fmu(str(fmu_path(name)))
        assert problems == [], (name, problems)


def test_missing_aarch64_cross_compiler_is_reported(monkeypatch, tmp_path):
    from gearfmu.errors import BuildError
    from gearfmu.fmi.build import build_fmu
    from gearfmu.fmi.native.build import platform_status

    monkeypatch.setenv("GEARFMU_AARCH64_CC", "/nonexistent/aarch64-linux-gnu-gcc")
    status = platform_status()
    assert "gcc-aarch64-linux-gnu" in status["aarch64-linux"]
    with pytest.raises(BuildError, match="aarch64-linux: .*gcc-aarch64-linux-gnu"):
        build_fmu("Load", tmp_path, platforms=["aarch64-linux"])
