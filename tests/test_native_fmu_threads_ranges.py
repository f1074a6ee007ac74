"""Native FMUs: two instances on two threads at once equal a serial run bit for bit, and
every parameter at either end of its declared range (modelDescription.xml's min and max,
each alone, the others at their start values) either runs one mesh period or is refused
with a message: never fmi2OK with a non-finite output.
"""
from __future__ import annotations

import math
import struct
import sys
import threading
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import fmu_ctypes_host as H  # noqa: E402

NATIVE = ("Motor", "Load", "GearPair6", "GearPair5", "FlexibleTrain")
#: per FMU, the Real input that makes the two instances differ, and its two values
INPUTS = {"Motor": ("omega", (100.0, 150.0)), "Load": ("omega", (100.0, 150.0)),
          "GearPair6": ("M1", (80.0, 120.0)), "GearPair5": ("M1", (80.0, 120.0)),
          "FlexibleTrain": ("M1", (80.0, 120.0))}


binary = H.binary_fixture()


def mesh_period(b: H.Binary) -> float:
    """T_M = 2 pi / (n1 omega1) at the start values (a step of 1 ms for Motor and Load)."""
    v = b.vars
    if "n1" not in v:
        return 1e-3
    omega = v["omega1_start"] if "omega1_start" in v else v["omega1"]
    return 2 * math.pi / (float(v["n1"].start) * float(omega.start))


def _run(inst, u_vr, u, h, n, out):
    for k in range(n):
        assert inst.set_real([u_vr], [u]) == H.OK, inst.log
        assert inst.do_step(k * h, h) == H.OK, inst.log
        out.append(struct.pack(f"<{len(inst.b.reals)}d", *inst.get_real(inst.b.reals)[1]))


@pytest.mark.parametrize("name", NATIVE)
def test_two_instances_on_two_threads_equal_a_serial_run(binary, name):
    b = binary(name)
    u_name, us = INPUTS[name]
    u_vr = b.vars[u_name].valueReference
    h = mesh_period(b) / 4
    n = 12

    def runs(threaded):
        insts = [H.Instance(b, f"i{k}") for k in range(2)]
        for inst in insts:
            assert inst.initialise(0.0) == H.OK, inst.log
        outs = [[], []]
        if threaded:
            ts = [threading.Thread(target=_run, args=(insts[k], u_vr, us[k], h, n, outs[k]))
                  for k in range(2)]
            for t in ts:
                t.start()
            for t in ts:
                t.join()
        else:
            for k in range(2):
                _run(insts[k], u_vr, us[k], h, n, outs[k])
        for inst in insts:
            inst.free()
        return outs

    serial = runs(False)
    assert all(len(o) == n for o in serial) and serial[0] != serial[1]   # they differ
    for _ in range(3):
        assert runs(True) == serial


def _range_ends(b: H.Binary):
    for v in b.md.modelVariables:
        if v.causality != "parameter" or v.type not in ("Real", "Integer"):
            continue
        for end in ("min", "max"):
            x = getattr(v, end)
            if x is not None:
                yield v, end, (float(x) if v.type == "Real" else int(x))


@pytest.mark.parametrize("name", NATIVE)
def test_parameters_at_their_range_ends_run_or_are_refused_with_a_message(binary, name):
    b = binary(name)
    T = mesh_period(b)
    cases = list(_range_ends(b))
    assert cases
    ran = refused = 0
    for v, end, x in cases:
        what = f"{name}: {v.name} = {x!r} ({end})"
        inst = H.Instance(b, "ends")
        kw = {"reals": {v.name: x}} if v.type == "Real" else {"ints": {v.name: x}}
        st = inst.initialise(0.0, **kw)
        if st != H.OK:
            assert st == H.ERROR and any(s == H.ERROR for s, _ in inst.log), (what, inst.log)
            refused += 1
            inst.free()
            continue
        for k in range(4):                       # one mesh period in 4 steps
            st = inst.do_step(k * T / 4, T / 4)
            if st != H.OK:
                assert st in (H.DISCARD, H.ERROR) and inst.log, (what, st, inst.log)
                refused += 1
                break
            gst, ys = inst.get_real(b.real_outputs)
            assert gst == H.OK and all(math.isfinite(y) for y in ys), (what, ys)
        else:
            ran += 1
        inst.free()
    assert ran + refused == len(cases) and ran > 0


@pytest.mark.parametrize("name, reals, ints, periods, text", [
    # the integrator's bound: 100 steps cannot cover 50 mesh periods at rtol 1e-9
    ("GearPair6", {}, {"max_steps": 100}, 50,
     "maximum number of steps reached (the bound max_steps = 100 of one fmi2DoStep)"),
    ("FlexibleTrain", {}, {"max_steps": 100}, 50,
     "maximum number of steps reached (the bound max_steps = 100 of one fmi2DoStep)"),
    # round(4096 h / T_M) = 163840 samples > 2^17
    ("GearPair6", {}, {"mesh_samples": 4096}, 40,
     "mesh sampling: 163840 samples in one step of "),
    # FlexibleTrain's mesh_samples is fixed at 16 in the native build: 16 h / T_M = 160000
    ("FlexibleTrain", {}, {}, 10000, "mesh sampling: 160000 samples in one step of "),
    # ceil(1.5 h / T_M) + 2 = 150002 > 2^17 (with 100000 samples, under their bound)
    ("GearPair6", {}, {"mesh_samples": 1}, 100000,
     "section crossings: room for 150002 in one step of "),
])
def test_a_step_that_hits_a_bound_is_discarded_naming_it(binary, name, reals, ints, periods,
                                                         text):
    from gearfmu.fmus._native_gearpair import MAX_SAMPLES_PER_STEP

    b = binary(name)
    inst = H.Instance(b, "bound")
    assert inst.initialise(0.0, reals=reals, ints=ints) == H.OK, inst.log
    before = inst.get_state()
    h = periods * mesh_period(b)
    assert inst.do_step(0.0, h) == H.DISCARD
    msgs = [m for s, m in inst.log if s == H.DISCARD]
    assert len(msgs) == 1 and text in msgs[0], inst.log
    if "bound of" in text:
        assert f"bound of {MAX_SAMPLES_PER_STEP} per step" in msgs[0]
    assert inst.get_state() == before          # the step left no trace
    inst.free()
