"""What the native compile child compiles (gearfmu.fmi.native.compile.main): a kernel that
integrates one model compiles that model's right-hand side only (the model-id dispatchers are
pruned to the literal model the kernel passes), and numba's JIT emits no machine code (the
object needs the optimised IR only). Both cut the child's CPU time (bench/README.md,
bench_first_run.py); the FMU outputs are checked bit for bit by the FMU test modules, which
build through this child.

Run in a fresh interpreter, as the child is: nothing compiled there can be called."""
import json
import os
import subprocess
import sys

CHILD = r"""
import json, sys
import numpy as np
from numba import carray
from numba.core import codegen as cg
from numba.core.registry import cpu_target
from numba.core.runtime import nrt

from gearfmu.fmi.native import compile as C

replaced = C.only_the_models_called()
nrt.rtsys.initialize(cpu_target.target_context)      # numba's runtime: JIT-compiled here
libraries, emitted = [], []
init = cg.CPUCodeLibrary.__init__
def recording_init(self, codegen, name):
    libraries.append(name)
    init(self, codegen, name)
cg.CPUCodeLibrary.__init__ = recording_init
finalize = cg.JitEngine.finalize_object
def recording_finalize(self):
    emitted.append(1)
    return finalize(self)
cg.JitEngine.finalize_object = recording_finalize

from gearfmu.physics import rhs as R
GP6, N, PS = R.GEARPAIR6, 12, 64      # compiled only, never run: any lengths

def calc(rp, ip, wp, info):
    y = carray(rp, (N,))
    p = carray(wp, (PS,))
    dydt = np.empty(N)
    return R.rhs(GP6, 0.0, y, p, dydt)

symbols = C.compile_kernels({"calc": calc}, {"linux64": sys.argv[1]})
print(json.dumps({"replaced": replaced, "libraries": libraries, "emitted": len(emitted),
                  "symbols": symbols}))
"""


def test_the_child_compiles_the_called_model_only_and_emits_no_jit_code(tmp_path):
    env = dict(os.environ, NUMBA_CPU_NAME="generic", GEARFMU_NUMBA_CACHE="0")
    proc = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path / "k.o")], env=env,
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    # physics.rhs: rhs, set_mode, switch_value, clear_mode; physics.jacobian: jac and more
    assert out["replaced"] >= 5
    names = " ".join(out["libraries"])
    assert "_factory.<locals>.rhs" in names               # the dispatcher pruned to GP6
    for other in ("rhs_train", "rhs_chain", "rhs_linear", "mesh_train"):
        assert other not in names, f"{other} compiled for a GearPair6-only kernel"
    assert out["emitted"] == 0                            # no machine code for the JIT
    obj = (tmp_path / "k.o").read_bytes()
    assert obj[:4] == b"\x7fELF" and out["symbols"]["calc"].encode() in obj


PLAIN = r"""
import json, sys
import numpy as np
from numba import njit
from numba.core.runtime import _nrt_python, nrt

from gearfmu.fmi.native import compile as C

_nrt_python.memsys_enable_stats()
before = C.plain_reference_counts() if sys.argv[1] == "plain" else None

@njit
def first(a):                     # not inlined: the caller counts a reference to a
    return a[0]

@njit
def calls(n):
    s = 0.0
    for i in range(n):
        a = np.ones(5)
        s += first(a)
    return s

s0 = nrt.rtsys.get_allocation_stats()
total = calls(1000)
s1 = nrt.rtsys.get_allocation_stats()
ir = nrt.rtsys.library.get_llvm_str()
print(json.dumps({"set": before, "late": C.plain_reference_counts(), "sum": total,
                  "alloc": s1.mi_alloc - s0.mi_alloc, "free": s1.mi_free - s0.mi_free,
                  "incref": "@NRT_incref" in ir, "atomic": "atomicrmw" in ir}))
"""


def _plain(mode):
    env = dict(os.environ, GEARFMU_NUMBA_CACHE="0")
    proc = subprocess.run([sys.executable, "-c", PLAIN, mode], env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_child_counts_references_without_atomics_and_frees_every_array():
    """The compile child builds numba's NRT_incref / NRT_decref with plain loads and stores
    (a kernel's arrays never cross threads; the atomics were ~11 % of a FlexibleTrain step):
    its runtime module then holds the two functions and no atomic read-modify-write (numba's
    default module has them: the control run), every one of 1000 arrays passed to a function
    that is not inlined is freed (numba's own switch ``_disable_atomicity`` frees none of
    them: its decrement returns the old count), and the replacement is refused once the
    runtime is built (it would not reach the kernels any more)."""
    out = _plain("plain")
    assert out == {"set": True, "late": False, "sum": 1000.0, "alloc": 1000, "free": 1000,
                   "incref": True, "atomic": False}
    control = _plain("atomic")
    assert control["atomic"] is True and control["free"] == control["alloc"] == 1000
