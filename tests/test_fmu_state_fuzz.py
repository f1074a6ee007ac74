"""Forged FMU states cannot break an FMU instance of either backend (issue: "FMU states:
validated on restore, never trusted"; the checks are listed in docs/fmu-state.md). The
pythonfmu FMU's binary (the C shim in front of the kernel shell gearfmu.fmi.shell) loads
through the same ctypes host as the native one, in process.

* Fuzz, every FMU and backend: forged states (random payload bytes; each field of the header
  fields, time, mode, r, i, w set to NaN, +-inf, 0, -1, huge, tiny, INT_MIN, INT_MAX; runs
  of random values; truncated and extended buffers), each re-sealed with a valid checksum,
  restored (fmi2DeSerializeFMUstate + fmi2SetFMUstate) into an instance reset to a real
  state, then fmi2DoStep and fmi2GetReal: no crash (the loop runs in a child process), no
  forged state's calls over a bound (faulthandler ends the child), no fmi2OK with a
  non-finite output, no refusal without a message; after each refusal the instance has
  the base state's bytes and steps on exactly as an untouched twin. 500 states per FMU and
  backend (the pythonfmu child's cost is mostly the kernels' compilation: the loop is a few
  ms per state); 10,000 in the slow tier.
* The forged values of the issue's report (a harmonic count of 1e6, a step size, a scale
  value, a NaN clearance) are refused with a message naming the field and its value, and
  the instance goes on bit for bit as if the call had not been made; a real state restores
  and continues bit for bit.
"""
from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import fmu_ctypes_host as H  # noqa: E402

FMUS = ("Motor", "Load", "GearPair6", "GearPair5", "FlexibleTrain")
#: both backends run the same kernels and read the same state bytes (docs/fmu-state.md); the
#: pythonfmu FMU's binary is the C shim in front of the kernel shell gearfmu.fmi.shell
BACKENDS = ("native", "pythonfmu")
DEFAULT_COUNT = 500
SLOW_COUNT = 10_000
H_STEP = 1e-3


binary = H.binary_fixture()


def _fuzz_child(unzipdir, count, seed, env=None, timeout=1800):
    proc = subprocess.run([sys.executable, str(HERE / "fmu_ctypes_host.py"), "fuzz",
                           str(unzipdir), str(count), str(seed)],
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})
    assert proc.returncode == 0, (f"the fuzz child died (exit {proc.returncode}):\n"
                                  f"{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}")
    lines = [l for l in proc.stdout.splitlines() if l.startswith("{")]
    assert lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(lines[-1]), proc.stderr


def _check(result, count):
    o = result["outcome"]
    assert result["n_failures"] == 0, result["failures"]
    assert o["refused"] + o["restored"] == count
    # both branches are exercised: forged states refused, and accepted ones stepped
    assert o["refused"] > count // 10 and o["restored"] > 0, o


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", FMUS)
def test_forged_states_fuzz(binary, name, backend):
    result, _ = _fuzz_child(binary(name, backend).dir, DEFAULT_COUNT, seed=22)
    _check(result, DEFAULT_COUNT)


@pytest.mark.slow
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", FMUS)
def test_forged_states_fuzz_slow_tier(binary, name, backend):
    result, _ = _fuzz_child(binary(name, backend).dir, SLOW_COUNT, seed=2022)
    _check(result, SLOW_COUNT)


# ---------------------------------------------------------------- named forged fields
def _work_index(name):
    """Work-array indices of the gear pairs' derived values (fmus/_native_gearpair.py)."""
    from gearfmu.fmus import _native_gearpair as G
    from gearfmu.physics.gearpair import kernels as K

    n = 12 if name == "GearPair6" else 10
    return {"h": G.W_H, "omega0": G.W_OMEGA0, "Cr": G.W_CR, "nh": G.W_Y + n + K.P_NH,
            "y0": G.W_Y}


def _set(base, off, fmt, x):
    b = bytearray(base)
    struct.pack_into(fmt, b, off, x)
    return bytes(H.reseal(b))


def _continue(inst, t, n=3):
    rows = []
    for k in range(n):
        assert inst.do_step(t + k * H_STEP, H_STEP) == H.OK, inst.log
        rows.append(inst.get_real(inst.b.reals)[1])
    return rows


def _same_bits(a, b):
    return struct.pack(f"<{len(a)}d", *a) == struct.pack(f"<{len(b)}d", *b)


@pytest.mark.parametrize("name", ["GearPair6", "GearPair5"])
@pytest.mark.parametrize("field, value, text", [
    # the harmonic count is an array bound: 1e6 crashed the host before
    ("nh", 1e6, "work value p[18] (the number of mesh harmonics used, an array bound) = "
                "1000000.0 is invalid; valid range: "),
    ("h", -1.0, "work value h (the integrator's step size, kernel units) = -1.0 is invalid; "
                "valid range: finite, >= 0"),
    ("h", math.inf, "work value h (the integrator's step size, kernel units) = inf is "
                    "invalid"),
    # a zero scale made the FMU return zeros with fmi2OK before
    ("omega0", 0.0, "work value omega0 (the time scale sqrt(k0/m)) = 0.0 rad/s is invalid; "
                    "valid range: "),
    ("Cr", 0.0, "work value Cr (the length scale) = 0.0 m is invalid; valid range: "),
    ("y0", math.nan, "state value y[0] (kernel units) = nan is invalid; valid range: finite"),
    ("y0", 1.5, "state of bearing 1: eccentricity ratio hypot(u, v) / Cr = "),
])
@pytest.mark.parametrize("backend", BACKENDS)
def test_forged_work_values_are_refused_and_the_instance_goes_on(binary, name, field,
                                                                  value, text, backend):
    b = binary(name, backend)
    inst, base, t = H.base_state(b, H_STEP)
    L = H.layout_of(base)
    forged = _set(base, L.w + 8 * _work_index(name)[field], "<d", value)
    # the instance somewhere else than the base: one more step
    assert inst.do_step(t, H_STEP) == H.OK
    before = inst.get_state()
    # the pythonfmu FMU's in-memory state is pythonfmu's Python object, not bytes a host
    # can overwrite: there the forged bytes arrive through fmi2DeSerializeFMUstate only
    for call in ("deserialize", "set") if backend == "native" else ("deserialize",):
        inst.log.clear()
        if call == "deserialize":
            st = inst.set_state(forged)
        else:  # a live state whose bytes were changed in memory: SetFMUstate checks too
            st = _set_live_forged(inst, forged)
        assert st == H.ERROR
        msgs = [m for s, m in inst.log if s == H.ERROR]
        assert len(msgs) == 1 and text in msgs[0], inst.log
    # exactly as before the refused calls: same state bytes, same continuation
    assert inst.get_state() == before
    ref = H.Instance(b, "ref")        # an untouched twin
    assert ref.set_state(before) == H.OK
    assert all(_same_bits(x, y) for x, y in zip(_continue(inst, t + H_STEP),
                                                 _continue(ref, t + H_STEP)))
    inst.free()
    ref.free()


def _set_live_forged(inst, forged):
    """fmi2GetFMUstate, then the state's bytes overwritten in memory (the in-memory state is
    the serialized layout behind a 24-byte header of the layer's State struct), then
    fmi2SetFMUstate."""
    import ctypes

    L = inst.b.lib
    s = ctypes.c_void_p()
    assert L.fmi2GetFMUstate(inst.c, ctypes.byref(s)) == H.OK
    ctypes.memmove(s.value + 24, forged, len(forged))
    st = L.fmi2SetFMUstate(inst.c, s)
    L.fmi2FreeFMUstate(inst.c, ctypes.byref(s))
    return st


@pytest.mark.parametrize("name", ["GearPair6", "FlexibleTrain"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_forged_parameters_are_refused_with_the_set_real_message(binary, name, backend):
    b = binary(name, backend)
    inst, base, t = H.base_state(b, H_STEP)
    L = H.layout_of(base)
    vr = b.vars["clearance"].valueReference
    # the message fmi2SetReal / fmi2ExitInitializationMode give for the same value
    probe = H.Instance(b, "probe")
    assert probe.initialise(0.0, 1.0, reals={"clearance": math.nan}) == H.ERROR
    expected = [m for s, m in probe.log if s == H.ERROR][0]
    probe.free()
    inst.log.clear()
    assert inst.set_state(_set(base, L.r + 8 * vr, "<d", math.nan)) == H.ERROR
    msg = [m for s, m in inst.log if s == H.ERROR][0]
    expected = expected.split(": ", 1)[1]       # without the model name prefix
    assert msg.endswith(expected), (msg, expected)
    assert "clearance" in msg and "nan" in msg
    # refused, not fatal (the pythonfmu FlexibleTrain compiled its kernels for the forged
    # value before it checked it, which raised: fmi2Fatal, the instance dead): unchanged
    assert inst.get_state() == base
    inst.free()


#: a clearance in its range (0 < clearance <= 0.01 m) other than FlexibleTrain's start value
OTHER_CLEARANCE = 1.7e-4


def test_pythonfmu_train_refuses_fixed_values_it_has_no_kernels_for(binary):
    """The pythonfmu FlexibleTrain runs kernels compiled for the values of the parameters the
    native build fixes (the shafts' reduction); fmi2SetFMUstate does not compile them (a
    minute or more per forged value): a state with values whose kernels this process has
    not compiled is refused with a message naming the parameter, the instance unchanged."""
    b = binary("FlexibleTrain", "pythonfmu")
    inst, base, t = H.base_state(b, H_STEP)
    L = H.layout_of(base)
    vr = b.vars["clearance"].valueReference
    inst.log.clear()
    assert inst.set_state(_set(base, L.r + 8 * vr, "<d", OTHER_CLEARANCE)) == H.ERROR
    (msg,) = [m for s, m in inst.log if s == H.ERROR]
    assert msg.startswith(f"fmi2SetFMUstate: parameter 'clearance' = {OTHER_CLEARANCE!r} "
                          f"differs from its start value "), msg
    assert "fmi2SetFMUstate does not compile" in msg, msg
    assert inst.get_state() == base
    inst.free()


@pytest.mark.slow
def test_pythonfmu_train_restores_fixed_values_of_an_instance_of_this_process(binary):
    """... and restores (bit for bit) a state with such values once an instance of this
    process was initialised with them (their kernels compiled): one more compilation."""
    b = binary("FlexibleTrain", "pythonfmu")
    a = H.Instance(b, "a")
    assert a.initialise(0.0, 1.0, reals={"clearance": OTHER_CLEARANCE}) == H.OK, a.log
    assert a.do_step(0.0, H_STEP) == H.OK, a.log
    state = a.get_state()
    c, _, _ = H.base_state(b, H_STEP)            # an instance on the start values' kernels
    assert c.set_state(state) == H.OK, c.log
    assert c.get_state() == state
    assert all(_same_bits(x, y) for x, y in zip(_continue(c, H_STEP), _continue(a, H_STEP)))
    a.free()
    c.free()


@pytest.mark.parametrize("name", FMUS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_real_state_restores_and_continues_bit_for_bit(binary, name, backend):
    b = binary(name, backend)
    inst, base, t = H.base_state(b, H_STEP)
    ahead = _continue(inst, t)
    other = H.Instance(b, "other")
    assert other.set_state(base) == H.OK, other.log
    assert other.get_state() == base
    assert all(_same_bits(x, y) for x, y in zip(ahead, _continue(other, t)))
    inst.free()
    other.free()


@pytest.mark.parametrize("mode, text", [
    (4, "mode = 4 is invalid; valid range: 0 (instantiated), 1 (initialization mode), 2 "
        "(step mode), 3 (terminated): a state taken in the error state cannot be restored"),
    (7, "mode = 7 is invalid"),
])
@pytest.mark.parametrize("backend", BACKENDS)
def test_forged_mode_is_refused(binary, mode, text, backend):
    b = binary("Motor", backend)
    inst, base, t = H.base_state(b, H_STEP)
    L = H.layout_of(base)
    assert inst.set_state(_set(base, L.mode, "<i", mode)) == H.ERROR
    assert any(text in m for _, m in inst.log), inst.log
    inst.free()


@pytest.mark.parametrize("field, value, text", [
    ("time", math.nan, "time = nan s is invalid; valid range: start_time = 0.0 s <= time <= "
                       "stop_time = 1.0 s"),
    ("time", 2.0, "time = 2.0 s is invalid"),
    ("time", -1.0, "time = -1.0 s is invalid"),
    ("stop", 1e-4, "time = 0.003 s is invalid; valid range: start_time = 0.0 s <= time <= "
                   "stop_time = 0.0001 s"),
    ("start", math.inf, "start_time = inf s is invalid; valid range: finite"),
])
@pytest.mark.parametrize("backend", BACKENDS)
def test_forged_times_are_refused(binary, field, value, text, backend):
    b = binary("Load", backend)
    inst, base, t = H.base_state(b, H_STEP)
    L = H.layout_of(base)
    off = {"time": L.time, "start": L.start, "stop": L.stop}[field]
    assert inst.set_state(_set(base, off, "<d", value)) == H.ERROR
    assert any(text in m for _, m in inst.log), inst.log
    inst.free()


def test_a_work_array_without_restore_kernel_is_a_build_error():
    from gearfmu.fmi.build import DEFINITIONS_DIR, load_definition
    from gearfmu.fmi.native.codegen import GUID_PLACEHOLDER, model_header
    from gearfmu.fmi.native.spec import adapter_for

    cls = load_definition(DEFINITIONS_DIR / "GearPair6.py")
    spec = adapter_for(cls)
    symbols = {"enter": "e", "init": "i", "step": "s", "deriv": "d"}     # no restore
    with pytest.raises(ValueError, match="needs a restore kernel"):
        model_header(cls, spec, symbols, GUID_PLACEHOLDER)
    assert "#define HAS_RESTORE 1" in model_header(cls, spec, {**symbols, "restore": "r"},
                                                   GUID_PLACEHOLDER)
