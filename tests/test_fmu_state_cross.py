"""One FMU state format for both backends (docs/fmu-state.md): the pythonfmu FMU (the shell
gearfmu.fmi.shell over the native kernels) and the native FMU serialize the same GFMUSTAT
bytes at the same point of the same run, and a state serialized by one restores in the
other, where the run continues bit for bit as it would have in the first. Exactness tests:
both backends run the same kernels, so every compared number is equal, not close."""
import math

import numpy as np
import pytest
from fmpy import read_model_description

from gearfmu.fmi import kernel_state

W0 = 4176.36358875631
TM = 2 * math.pi / (32 * 0.15 * W0)          # mesh period at Omega1 = 0.15

#: FMU -> (communication step [s], inputs set before each step {name: value(k)})
RUNS = {
    "Motor": (1e-3, {"omega": lambda k: 100.0 + 37.0 * k}),
    "Load": (1e-3, {"omega": lambda k: 250.0 - 11.0 * k}),
    "GearPair6": (TM / 4, {}),
    "GearPair5": (TM / 4, {}),
    "FlexibleTrain": (TM / 8, {}),
}


def _start(open_fmu, path, name):
    s, log = open_fmu(path, instance_name=name)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, log


def _steps(s, md, name, k0, n):
    """n steps from step k0; the outputs (all Reals and Integers) after each."""
    h, inputs = RUNS[name]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    reals = [v.valueReference for v in md.modelVariables
             if v.causality == "output" and v.type == "Real"]
    ints = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Integer"]
    out = []
    for k in range(k0, k0 + n):
        for n_, f in inputs.items():
            s.setReal([vr[n_]], [f(k)])
        s.doStep(k * h, h)          # fmpy raises on a status other than OK
        out.append(list(s.getReal(reals)) + list(s.getInteger(ints)))
    return np.array(out)


def _serialized(s):
    st = s.getFMUstate()
    b = bytes(s.serializeFMUstate(st))
    s.freeFMUstate(st)
    return b


@pytest.mark.parametrize("name", list(RUNS))
def test_states_cross_backends_bit_for_bit(fmu_path, open_fmu, name):
    native, python = fmu_path(name, "native"), fmu_path(name, "pythonfmu")
    md = read_model_description(str(native))
    assert read_model_description(str(python)).guid == md.guid    # one FMU, two binaries
    a, _ = _start(open_fmu, native, "a")
    b, _ = _start(open_fmu, python, "b")
    _steps(a, md, name, 0, 3)
    _steps(b, md, name, 0, 3)
    sa, sb = _serialized(a), _serialized(b)
    assert sa[:8] == b"GFMUSTAT"
    assert sa == sb                      # the same bytes: header, times, mode, r, i, w
    ref = _steps(a, md, name, 3, 3)      # how the run goes on
    for path, state in ((python, sa), (native, sb)):
        c, log = open_fmu(path, instance_name="c")
        st = c.deSerializeFMUstate(state)
        c.setFMUstate(st)
        c.freeFMUstate(st)
        assert np.array_equal(_steps(c, md, name, 3, 3), ref), (path, log)


def test_shell_refuses_a_damaged_state_as_the_native_layer_does(fmu_path, open_fmu):
    """A state with a flipped payload byte, or of another FMU, is refused with fmi2Error by
    both backends, and the instance is unchanged."""
    from fmpy.fmi1 import FMICallException

    good = {}
    for backend in ("native", "pythonfmu"):
        s, _ = _start(open_fmu, fmu_path("Load", backend), f"l-{backend}")
        good[backend] = _serialized(s)
    other, _ = _start(open_fmu, fmu_path("Motor", "native"), "m")
    foreign = _serialized(other)
    for backend in ("native", "pythonfmu"):
        s, log = _start(open_fmu, fmu_path("Load", backend), f"x-{backend}")
        bad = bytearray(good[backend])
        bad[kernel_state.HEADER_SIZE + 40] ^= 1
        for data, why in ((bytes(bad), "checksum mismatch"), (foreign, "another FMU")):
            with pytest.raises(FMICallException):
                st = s.deSerializeFMUstate(data)
                s.setFMUstate(st)
            assert why in log[-1][2], (backend, log[-1])
        s.doStep(0.0, 1e-3)                  # still usable (fmpy raises otherwise)


def test_python_twin_reads_what_the_native_layer_wrote(fmu_path, open_fmu):
    """kernel_state.unpack of a native state gives the values the FMU reports, and
    kernel_state.pack of them gives the same bytes back."""
    path = fmu_path("Motor", "native")
    md = read_model_description(str(path))
    s, _ = _start(open_fmu, path, "m")
    _steps(s, md, "Motor", 0, 2)
    data = _serialized(s)
    # Motor's work array: one value, the input derivative omega' (docs/fmu-state.md)
    assert kernel_state.problem(data, md.guid, "Motor", len(md.modelVariables), 1) == ""
    st = kernel_state.unpack(data)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert st.time == 2e-3 and st.mode == 2            # two steps of 1e-3 s, step mode
    assert st.r[vr["omega"]] == 137.0 and st.r[vr["M"]] == s.getReal([vr["M"]])[0]
    assert kernel_state.pack(md.guid, st) == data
