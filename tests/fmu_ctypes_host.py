"""A ctypes FMI 2.0 co-simulation host for the binaries of the native FMUs, and the forged
FMU states of the fuzz tests (tests/test_fmu_state_fuzz.py, test_fmu_sanitizers.py).

The host calls the binary directly (ctypes releases the GIL during each call, so two
threads step two instances at once) and keeps every log message. The FMU state layout
("GFMUSTAT" v1) is the one documented in docs/fmu-state.md; :func:`reseal` writes a valid
FNV-1a checksum over a forged payload, so that every check behind the checksum is reached.

Run as a script (a child process, so that a crash is a test failure and not a dead
pytest)::

    python fmu_ctypes_host.py fuzz UNZIPDIR COUNT SEED
    python fmu_ctypes_host.py core UNZIPDIR
    python fmu_ctypes_host.py core3 UNZIPDIR       # the FMI 3.0 face, through fmpy

`fuzz` prints one JSON line: the counts of each outcome and the failures (a doStep or getReal
returning fmi2OK with a non-finite output, a refusal without a message, a call slower
than CALL_BOUND seconds: then the process exits through faulthandler with the traceback);
`core` the statuses of the FMU tests' core sequence (:func:`core`).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import json
import math
import os
import struct
import sys
import time
from pathlib import Path

import numpy as np

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
HEADER = 96
CALL_BOUND = 60.0       # seconds any one forged state's calls may take (a hang, not a timing)
INT_MIN, INT_MAX = -2 ** 31, 2 ** 31 - 1
FNV_OFFSET, FNV_PRIME = 1469598103934665603, 1099511628211

_LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                           ctypes.c_char_p, ctypes.c_char_p)
_ALLOC = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)
_FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
_STEP_FINISHED = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int)


class _Callbacks(ctypes.Structure):
    _fields_ = [("logger", _LOGGER), ("allocateMemory", _ALLOC), ("freeMemory", _FREE),
                ("stepFinished", _STEP_FINISHED), ("componentEnvironment", ctypes.c_void_p)]


_libc = ctypes.CDLL(ctypes.util.find_library("c"))
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


def fnv1a(data: bytes) -> int:
    """FNV-1a 64 of `data` (the state's checksum; a sequential loop, compiled by numba)."""
    return _fnv(np.frombuffer(data, dtype=np.uint8))


def _fnv_py(a):
    h = FNV_OFFSET
    for b in a.tolist():
        h = ((h ^ b) * FNV_PRIME) & 0xFFFFFFFFFFFFFFFF
    return h


try:
    if os.environ.get("GEARFMU_HOST_NO_NUMBA"):   # under a sanitizer runtime: plain Python
        raise ImportError
    from numba import njit

    @njit(cache=False)
    def _fnv_nb(a):
        h = np.uint64(FNV_OFFSET)
        p = np.uint64(FNV_PRIME)
        for k in range(a.shape[0]):
            h = (h ^ np.uint64(a[k])) * p
        return h

    def _fnv(a):
        return int(_fnv_nb(a))
except ImportError:  # pragma: no cover - the test environment has numba
    _fnv = _fnv_py


class Layout:
    """Offsets of the GFMUSTAT v1 fields for a binary with NV variables and NW work values."""

    def __init__(self, nv: int, nw: int):
        self.nv, self.nw = nv, nw
        self.time, self.start, self.stop, self.mode, self.stop_defined = (
            HEADER, HEADER + 8, HEADER + 16, HEADER + 24, HEADER + 28)
        self.r = HEADER + 32
        self.i = self.r + 8 * nv
        self.w = self.i + 4 * nv + (4 if nv % 2 else 0)
        self.size = self.w + 8 * nw

    def fields(self):
        """[(name, offset, 'd' or 'i')] of every payload field."""
        out = [("time", self.time, "d"), ("start_time", self.start, "d"),
               ("stop_time", self.stop, "d"), ("mode", self.mode, "i"),
               ("stop_defined", self.stop_defined, "i")]
        out += [(f"r[{k}]", self.r + 8 * k, "d") for k in range(self.nv)]
        out += [(f"i[{k}]", self.i + 4 * k, "i") for k in range(self.nv)]
        out += [(f"w[{k}]", self.w + 8 * k, "d") for k in range(self.nw)]
        return out


def reseal(b: bytearray) -> bytearray:
    """Write the FNV-1a checksum of the payload (bytes 96..) into the header."""
    if len(b) >= HEADER:
        struct.pack_into("<Q", b, 64, fnv1a(bytes(b[HEADER:])))
    return b


def layout_of(state: bytes) -> Layout:
    nv, nw = struct.unpack_from("<II", state, 72)
    return Layout(nv, nw)


class Binary:
    """The linux64 binary of an extracted native FMU."""

    def __init__(self, unzipdir):
        from fmpy import read_model_description

        d = self.dir = Path(unzipdir)
        self.md = read_model_description(str(d / "modelDescription.xml"))
        self.model = self.md.coSimulation.modelIdentifier
        self.guid = self.md.guid
        self.lib = ctypes.CDLL(str(d / "binaries" / "linux64" / f"{self.model}.so"))
        #: the resource location (the native FMUs need none; a pythonfmu FMU's binary finds
        #: its Python slave there)
        self.resources = (d / "resources").resolve().as_uri()
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.reals = [v.valueReference for v in self.md.modelVariables if v.type == "Real"]
        self.real_outputs = [v.valueReference for v in self.md.modelVariables
                             if v.type == "Real" and v.causality == "output"]
        L = self.lib
        c, vp, sz = ctypes.c_int, ctypes.c_void_p, ctypes.c_size_t
        u32p, dp, ip = (ctypes.POINTER(ctypes.c_uint), ctypes.POINTER(ctypes.c_double),
                        ctypes.POINTER(ctypes.c_int))
        sig = {
            "fmi2Instantiate": (vp, [ctypes.c_char_p, c, ctypes.c_char_p, ctypes.c_char_p,
                                     ctypes.POINTER(_Callbacks), c, c]),
            "fmi2FreeInstance": (None, [vp]),
            "fmi2SetupExperiment": (c, [vp, c, ctypes.c_double, ctypes.c_double, c,
                                        ctypes.c_double]),
            "fmi2EnterInitializationMode": (c, [vp]),
            "fmi2ExitInitializationMode": (c, [vp]),
            "fmi2DoStep": (c, [vp, ctypes.c_double, ctypes.c_double, c]),
            "fmi2GetReal": (c, [vp, u32p, sz, dp]),
            "fmi2SetReal": (c, [vp, u32p, sz, dp]),
            "fmi2GetInteger": (c, [vp, u32p, sz, ip]),
            "fmi2SetInteger": (c, [vp, u32p, sz, ip]),
            "fmi2GetFMUstate": (c, [vp, ctypes.POINTER(vp)]),
            "fmi2SetFMUstate": (c, [vp, vp]),
            "fmi2FreeFMUstate": (c, [vp, ctypes.POINTER(vp)]),
            "fmi2SerializedFMUstateSize": (c, [vp, vp, ctypes.POINTER(sz)]),
            "fmi2SerializeFMUstate": (c, [vp, vp, ctypes.c_char_p, sz]),
            "fmi2DeSerializeFMUstate": (c, [vp, ctypes.c_char_p, sz, ctypes.POINTER(vp)]),
            "fmi2Terminate": (c, [vp]),
            "fmi2Reset": (c, [vp]),
        }
        for name, (res, args) in sig.items():
            f = getattr(L, name)
            f.restype, f.argtypes = res, args


class Instance:
    """One FMU instance of `binary`; `log` collects ``(status, message)``."""

    def __init__(self, binary: Binary, name: str = "inst"):
        self.b = binary
        self.log = []

        def logger(env, inst, status, category, message):
            self.log.append((status, message.decode("utf-8", "replace")))

        self._cb = _Callbacks(_LOGGER(logger), _ALLOC(lambda n, s: _libc.calloc(n, s)),
                              _FREE(lambda p: _libc.free(p)), _STEP_FINISHED(0), None)
        self.c = binary.lib.fmi2Instantiate(name.encode(), 1, binary.guid.encode(),
                                            binary.resources.encode(),
                                            ctypes.byref(self._cb), 0, 0)
        if not self.c:
            raise RuntimeError(f"fmi2Instantiate failed: {self.log}")

    def free(self):
        if self.c:
            self.b.lib.fmi2FreeInstance(self.c)
            self.c = None

    def initialise(self, start=0.0, stop=None, reals: dict | None = None,
                   ints: dict | None = None) -> int:
        L = self.b.lib
        L.fmi2SetupExperiment(self.c, 0, 0.0, start, stop is not None,
                              0.0 if stop is None else stop)
        L.fmi2EnterInitializationMode(self.c)
        st = OK
        for name, x in (reals or {}).items():
            st = max(st, self.set_real([self.b.vars[name].valueReference], [x]))
        for name, x in (ints or {}).items():
            st = max(st, self.set_int([self.b.vars[name].valueReference], [x]))
        if st > WARNING:
            return st
        return L.fmi2ExitInitializationMode(self.c)

    def do_step(self, t, h) -> int:
        return self.b.lib.fmi2DoStep(self.c, t, h, 1)

    def get_real(self, vrs):
        a = (ctypes.c_double * len(vrs))()
        st = self.b.lib.fmi2GetReal(self.c, (ctypes.c_uint * len(vrs))(*vrs), len(vrs), a)
        return st, list(a)

    def set_real(self, vrs, xs) -> int:
        return self.b.lib.fmi2SetReal(self.c, (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                                      (ctypes.c_double * len(xs))(*xs))

    def set_int(self, vrs, xs) -> int:
        return self.b.lib.fmi2SetInteger(self.c, (ctypes.c_uint * len(vrs))(*vrs), len(vrs),
                                         (ctypes.c_int * len(xs))(*xs))

    def get_state(self) -> bytes:
        """The serialized FMU state (GetFMUstate, SerializeFMUstate, FreeFMUstate)."""
        L = self.b.lib
        s = ctypes.c_void_p()
        assert L.fmi2GetFMUstate(self.c, ctypes.byref(s)) == OK
        n = ctypes.c_size_t()
        assert L.fmi2SerializedFMUstateSize(self.c, s, ctypes.byref(n)) == OK
        buf = ctypes.create_string_buffer(n.value)
        assert L.fmi2SerializeFMUstate(self.c, s, buf, n.value) == OK
        L.fmi2FreeFMUstate(self.c, ctypes.byref(s))
        return buf.raw

    def set_state(self, data: bytes) -> int:
        """DeSerializeFMUstate + SetFMUstate of `data`: the worse status of the two."""
        L = self.b.lib
        s = ctypes.c_void_p()
        st = L.fmi2DeSerializeFMUstate(self.c, bytes(data), len(data), ctypes.byref(s))
        if st != OK:
            return st
        st = L.fmi2SetFMUstate(self.c, s)
        L.fmi2FreeFMUstate(self.c, ctypes.byref(s))
        return st


def binary_fixture():
    """The pytest fixture ``binary(name, backend="native") -> Binary`` of the session's FMU
    `name` of that backend (the ``fmu_path`` fixture; ``"pythonfmu"``: the kernel shell
    behind the C shim, loaded in this process), extracted once per test module."""
    import zipfile

    import pytest

    @pytest.fixture(scope="module")
    def binary(fmu_path, tmp_path_factory):
        loaded = {}

        def get(name, backend="native"):
            if (name, backend) not in loaded:
                d = tmp_path_factory.mktemp(f"unz_{name}_{backend}")
                with zipfile.ZipFile(fmu_path(name, backend)) as z:
                    z.extractall(d)
                loaded[name, backend] = Binary(d)
            return loaded[name, backend]

        return get

    return binary


# ---------------------------------------------------------------- forged states
DOUBLES = (math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1.0, 1e300, -1e300, 1e-300,
           5e-324, float(INT_MIN), float(INT_MAX), 1e6)
INTS = (0, -1, 1, 2, INT_MIN, INT_MAX, 1000000)


def field_cases(layout: Layout):
    """Every (field, value) pair: each payload field set to each special value."""
    for name, off, kind in layout.fields():
        for x in (DOUBLES if kind == "d" else INTS):
            yield name, off, kind, x


def forge(base: bytes, rng, case=None):
    """One forged state from `base` (re-sealed with a valid checksum) and what was done."""
    b = bytearray(base)
    L = layout_of(base)
    if case is not None:
        name, off, kind, x = case
        struct.pack_into("<d" if kind == "d" else "<i", b, off, x)
        return reseal(b), f"{name} = {x!r}"
    kind = rng.integers(6)
    if kind == 0:                                   # random bytes of the payload
        k = int(rng.integers(1, 17))
        offs = rng.integers(HEADER, len(b), size=k)
        for o in offs:
            b[o] = int(rng.integers(256))
        return reseal(b), f"{k} random bytes at {sorted(offs.tolist())[:4]}..."
    if kind == 1:                                   # a run of random doubles in r or w
        region, n = (L.w, L.nw) if (L.nw and rng.random() < 0.7) else (L.r, L.nv)
        k0 = int(rng.integers(n))
        k1 = int(min(n, k0 + rng.integers(1, 12)))
        for k in range(k0, k1):
            if rng.random() < 0.5:
                x = struct.unpack("<d", rng.bytes(8))[0]       # any bit pattern
            else:
                x = float(rng.normal() * 10.0 ** rng.uniform(-12, 12))
            struct.pack_into("<d", b, region + 8 * k, x)
        return reseal(b), f"random doubles at {region}+8*[{k0}, {k1})"
    if kind == 2:                                   # a run of random int32 in i
        k0 = int(rng.integers(L.nv))
        for k in range(k0, min(L.nv, k0 + int(rng.integers(1, 6)))):
            struct.pack_into("<i", b, L.i + 4 * k, int(rng.integers(INT_MIN, INT_MAX)))
        return reseal(b), f"random ints from i[{k0}]"
    if kind == 3:                                   # truncated
        n = int(rng.integers(0, len(b)))
        return reseal(b[:n]), f"truncated to {n} bytes"
    if kind == 4:                                   # extended
        extra = rng.bytes(int(rng.integers(1, 64)))
        if rng.random() < 0.5:                      # with a header saying so
            struct.pack_into("<Q", b, 56, len(b) - HEADER + len(extra))
        return reseal(b + bytearray(extra)), f"extended by {len(extra)} bytes"
    # a header field
    off, fmt = [(8, "<I"), (12, "<I"), (16, "<B"), (56, "<Q"), (72, "<I"), (76, "<I")][
        int(rng.integers(6))]
    x = int(rng.integers(0, 256 if fmt == "<B" else 1 << 16))
    struct.pack_into(fmt, b, off, x)
    return reseal(b), f"header byte {off} = {x}"


#: max_steps of the fuzz's base state (start value 200000): a forged state the integrator
#: cannot cross in a step (a modal coordinate of 2^31) ends at this bound; a smaller bound
#: (in the parameter's range) makes such states cheaper, and is the property under test
FUZZ_MAX_STEPS = 20000


def base_state(binary: Binary, h: float):
    """An instance initialised (stop time 1 s; max_steps = FUZZ_MAX_STEPS where the FMU has
    it) and stepped 3 times by h, and its state."""
    inst = Instance(binary, "fuzz")
    ints = {"max_steps": FUZZ_MAX_STEPS} if "max_steps" in binary.vars else {}
    assert inst.initialise(0.0, 1.0, ints=ints) == OK, inst.log
    for k in range(3):
        assert inst.do_step(k * h, h) == OK, inst.log
    return inst, inst.get_state(), 3 * h


def fuzz(unzipdir, count: int, seed: int, h: float = 1e-3) -> dict:
    """`count` forged states into one instance, each after a reset to the base state; after
    each refused state the instance must still be the base state (the same state bytes) and
    step on as an untouched twin stepped from it (the same status and state bytes)."""
    import faulthandler

    binary = Binary(unzipdir)
    inst, base, t = base_state(binary, h)
    twin = Instance(binary, "twin")         # never sees a forged state
    assert twin.set_state(base) == OK, twin.log
    ahead = (twin.do_step(t, h), twin.get_state())
    twin.free()
    L = layout_of(base)
    rng = np.random.default_rng(seed)
    cases = list(field_cases(L))
    order = rng.permutation(len(cases))
    outcome = {"refused": 0, "restored": 0, "step_ok": 0, "step_discard": 0, "step_error": 0}
    failures = []
    slowest = []
    outs = binary.real_outputs
    for j in range(count):
        # half of the states: a field at a special value (every pair once before repeats)
        case = cases[order[(j // 2) % len(cases)]] if j % 2 == 0 else None
        forged, what = forge(base, rng, case)
        faulthandler.dump_traceback_later(CALL_BOUND, exit=True)
        assert inst.set_state(base) == OK, inst.log[-3:]
        t0 = time.perf_counter()
        n_log = len(inst.log)
        st = inst.set_state(forged)
        if st != OK:
            outcome["refused"] += 1
            if st != ERROR or len(inst.log) == n_log:
                failures.append(f"{what}: status {st}, messages {inst.log[n_log:]}")
            if inst.get_state() != base:
                failures.append(f"{what}: refused, but the instance changed")
            elif (inst.do_step(t, h), inst.get_state()) != ahead:
                failures.append(f"{what}: refused, but the next step differs from the twin's")
            faulthandler.cancel_dump_traceback_later()
            del inst.log[:]
            continue
        outcome["restored"] += 1
        st = inst.do_step(t, h)
        gst, ys = inst.get_real(outs)
        faulthandler.cancel_dump_traceback_later()
        outcome[{OK: "step_ok", DISCARD: "step_discard"}.get(st, "step_error")] += 1
        slowest.append((time.perf_counter() - t0, what, st))   # reported, never asserted
        slowest = sorted(slowest, reverse=True)[:5]
        if st == OK and gst == OK and not all(math.isfinite(y) for y in ys):
            failures.append(f"{what}: fmi2OK with non-finite outputs {ys}")
        if st not in (OK, DISCARD, ERROR):
            failures.append(f"{what}: doStep status {st}")
        if st != OK and len(inst.log) == n_log:
            failures.append(f"{what}: doStep status {st} without a message")
        del inst.log[:]      # (an fmi2Error left the error state: the next reset leaves it)
    inst.free()
    return {"model": binary.model, "count": count, "outcome": outcome,
            "failures": failures[:20], "n_failures": len(failures), "slowest": slowest}


def core(unzipdir, h: float = 1e-3) -> dict:
    """The FMU tests' core sequence: instantiate, set parameters, initialise, step, get and
    set values (a bad value reference, a NaN step), FMU states (get, serialize,
    deserialize, set, free), reset, terminate, free; returns the statuses."""
    b = Binary(unzipdir)
    inst = Instance(b, "core")
    out = {"init": inst.initialise(0.0, 1.0)}
    steps = [inst.do_step(k * h, h) for k in range(5)]
    out["steps"] = steps
    out["get"] = inst.get_real(b.reals)[0]
    out["bad_vr"] = inst.get_real([len(b.md.modelVariables) + 7])[0]
    out["nan_step"] = inst.do_step(5 * h, math.nan)
    state = inst.get_state()
    more = [inst.get_real(b.reals)[1] for _ in range(1) if inst.do_step(5 * h, h) == OK]
    out["set_state"] = inst.set_state(state)
    again = [inst.get_real(b.reals)[1] for _ in range(1) if inst.do_step(5 * h, h) == OK]
    out["same_after_restore"] = more == again
    out["reset"] = b.lib.fmi2Reset(inst.c)
    out["reinit"] = inst.initialise(0.0, 1.0)
    out["terminate"] = b.lib.fmi2Terminate(inst.c)
    inst.free()
    out["messages"] = len(inst.log)
    return out


def core3(unzipdir, h: float = 1e-3) -> dict:
    """The core sequence on the FMI 3.0 face of the same C layer, through fmpy's FMU3Slave:
    initialise, step, get every Float64 output (arrays with all their elements: the nValues
    rule), nValues one short (fmi3Error), a NaN step, FMU states (get, serialize,
    deserialize, set), reset, initialise again, terminate; returns the statuses (FMI 3.0 numbers them as FMI
    2.0: 0 OK, 3 error)."""
    from fmpy import read_model_description
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(unzipdir)
    log = []
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="core3")
    s.instantiate(logMessage=lambda env, st, cat, msg: log.append((st, msg.decode())))
    outs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]
    vrs = [v.valueReference for v in outs]
    n_values = sum(math.prod(v.shape) if v.shape else 1 for v in outs)

    def status(call, *args, **kw):
        try:
            call(*args, **kw)
            return OK
        except Exception:      # fmpy raises on fmi3Error / fmi3Discard; the log says which
            return log[-1][0] if log else ERROR

    out = {"init": status(s.enterInitializationMode, startTime=0.0)}
    out["exit_init"] = status(s.exitInitializationMode)
    out["steps"] = [status(s.doStep, k * h, h) for k in range(5)]
    values = s.getFloat64(vrs, nValues=n_values)
    out["n_values"] = [len(values), n_values]
    out["arrays"] = sum(1 for v in outs if v.shape)
    out["finite"] = bool(all(math.isfinite(x) for x in values))
    out["short"] = status(s.getFloat64, vrs, nValues=n_values - 1)
    out["nan_step"] = status(s.doStep, 5 * h, math.nan)
    state = s.getFMUState()
    blob = s.serializeFMUState(state)
    s.doStep(5 * h, h)
    more = list(s.getFloat64(vrs, nValues=n_values))
    out["set_state"] = status(s.setFMUState, s.deserializeFMUState(blob))
    s.doStep(5 * h, h)
    out["same_after_restore"] = more == list(s.getFloat64(vrs, nValues=n_values))
    s.freeFMUState(state)
    out["reset"] = status(s.reset)
    out["reinit"] = status(s.enterInitializationMode, startTime=0.0)
    s.exitInitializationMode()
    out["terminate"] = status(s.terminate)
    s.freeInstance()
    out["messages"] = len(log)
    return out


if __name__ == "__main__":
    if sys.argv[1] == "fuzz":
        print(json.dumps(fuzz(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))), flush=True)
    elif sys.argv[1] == "core":
        print(json.dumps(core(sys.argv[2])), flush=True)
    elif sys.argv[1] == "core3":
        print(json.dumps(core3(sys.argv[2])), flush=True)
    os._exit(0)     # no interpreter teardown with the FMU's memory still mapped
