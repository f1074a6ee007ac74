"""The kernel shell (gearfmu.fmi.shell.KernelSlave) on a kernel written for this test, run
in Python without building an FMU: the C layer's statuses and messages for a kernel that
raises (numba's error path: "internal error"), a discard (the values restored), and the
message templates (tests/test_fmu_state_cross.py and the FMU test modules run the shipped
FMUs on both backends)."""
import numpy as np
import pytest

from gearfmu.fmi import input_, output, parameter
from gearfmu.fmi.native.spec import DISCARD, OK, Layout, NativeSpec
from gearfmu.fmi.shell import KernelSlave, format_template
from gearfmu.fmi.variables import Mode


def divider_adapter(cls) -> NativeSpec:
    L = Layout(cls)
    NV = L.nv
    X, Q, N = L["x"], L["q"], L["n"]

    def kernels():
        from numba import carray

        def calc(rp, ip, wp, info):
            r = carray(rp, (NV,))
            i = carray(ip, (NV,))
            r[Q] = r[X] + 7 // i[N]          # n = 0: ZeroDivisionError on numba's error path
            return OK

        def step(rp, ip, wp, t, h, info):
            r = carray(rp, (NV,))
            w = carray(wp, (1,))
            w[0] += h
            if r[X] < 0.0:
                info[0] = 1
                info[1] = r[X]
                return DISCARD
            return OK

        return {"calc": calc, "step": step}

    return NativeSpec(n_work=1, kernels=kernels,
                      messages=("internal error", "negative x = {0} ({0:.2e})"))


class Divider(KernelSlave):
    """q = x + 7 // n."""

    native_adapter = "test_kernel_shell:divider_adapter"
    variables = (
        input_("x", "Torque", start=1.0, description="x"),
        output("q", "Torque", depends_on=("x",), description="x + 7 // n"),
        parameter("n", "Integer", start=2, min=0, max=9, description="divisor"),
    )


def _messages(s):
    return [m.msg for m in s.log_queue]


def _initialised(n):
    s = Divider(instance_name="d")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.set_integer([2], [n])
    s.exit_initialization_mode()
    return s


def test_a_raising_kernel_is_an_internal_error():
    assert _initialised(2).get_real([1]) == [1.0 + 3]          # 7 // 2 = 3
    s = _initialised(0)
    assert s.mode is Mode.ERROR
    assert _messages(s)[-1] == "Divider: internal error in the initialisation kernel"


def test_a_discarded_step_restores_the_values_and_says_why():
    s = _initialised(2)
    assert s.do_step(0.0, 0.5) is True and s._w[0] == 0.5
    s.set_real([0], [-2.5])
    assert s.do_step(0.5, 0.5) is False                          # fmi2Discard
    assert s._w[0] == 0.5 and s.time == 0.5                      # as before the step
    assert _messages(s)[-1] == ("Divider: step t = 0.5 s, h = 0.5 s discarded, state kept at "
                                "t = 0.5 s: negative x = -2.5 (-2.50e+00)")


@pytest.mark.parametrize("template, args, text", [
    ("{0} and {1:d}", (0.1, 7.9), "0.1 and 7"),                  # repr; C's (long long) cast
    ("{0:.3g} m", (1234.5,), "1.23e+03 m"),                       # printf %.3g
    ("{0}", (1e-5,), "1e-05"),                                    # Python's repr(float)
    ("{3}", (1.0,), "?"),                                         # no such argument
])
def test_message_templates_read_like_the_c_layer(template, args, text):
    assert format_template(template, np.array(args)) == text


def test_a_forged_state_is_refused_and_the_instance_kept():
    """A state with a valid header and checksum is still checked as the C layer checks it
    (state.c: the FMI state, the times, every value): refused, the instance unchanged."""
    from gearfmu.fmi import kernel_state

    s = _initialised(2)
    s.do_step(0.0, 0.5)
    good = kernel_state.unpack(s._get_fmu_state())
    cases = {
        "mode": (dict(mode=4), "mode = 4 is invalid; valid range: 0 (instantiated), 1 "
                 "(initialization mode), 2 (step mode), 3 (terminated): a state taken in the "
                 "error state cannot be restored"),
        "time": (dict(time=-1.0), "time = -1.0 s is invalid; valid range: start_time = 0.0 s "
                 "<= time"),
        "value": (dict(i=np.array([0, 0, 10], np.int32)), "parameter 'n' = 10 is invalid; "
                  "valid range: 0 <= n <= 9"),
    }
    for what, (change, text) in cases.items():
        forged = kernel_state.KernelState(**{**vars(good), **change})
        s._set_fmu_state(kernel_state.pack("", forged))
        assert _messages(s)[-1] == f"fmi2SetFMUstate: {text}", what
        assert s.time == 0.5 and s.mode is Mode.STEP and s._iv[2] == 2
    n = len(_messages(s))
    good.w[0] = 0.25                                # a valid state of another time: accepted
    good.time = 0.25
    s._set_fmu_state(kernel_state.pack("", good))
    assert len(_messages(s)) == n and s.time == 0.25 and s._w[0] == 0.25
