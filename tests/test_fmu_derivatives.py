"""Input and output derivatives of the kernel FMUs (FMI 2.0 section 4.2.1; issue 24 part 1).

Motor, Load and Shaft declare ``canInterpolateInputs`` and ``maxOutputDerivativeOrder = 1``
(their definitions' ``input_derivatives`` / ``output_derivatives``): an input derivative set
by fmi2SetRealInputDerivatives makes the input vary linearly over the next fmi2DoStep, and
fmi2GetRealOutputDerivatives gives the outputs' time derivatives from the kernels' closed
forms. Checked here: each output derivative against a central difference of the output over
a step with a linear input (exact for the linear maps, O(h^2) for the others), the output
after a step with a linear input against the definition's own law evaluated at the input's
end value, the slots cleared after a step, the refusals, both backends bit for bit, and
``fmpy validate`` with the new flags. The gear pairs declare no derivatives (yet): their
descriptions keep the flags false.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from gearfmu.fmus.Motor import motor_torque

EPS = np.finfo(float).eps


def _start(open_fmu, path, params=None, ints=None):
    from fmpy import read_model_description

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s, log = open_fmu(path)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for k, x in (params or {}).items():
        s.setReal([vr[k]], [x])
    for k, x in (ints or {}).items():
        s.setInteger([vr[k]], [x])
    s.exitInitializationMode()
    return s, vr, md, log


def _central(s, vr, inputs, rates, outputs, h, t=0.0):
    """(y at the centre by fmi2GetRealOutputDerivatives, the central difference of y):
    the inputs at the centre `inputs` and their rates `rates`; the difference steps once
    over 2h from the inputs at centre - h with the rates set as input derivatives."""
    names = list(inputs)
    s.setReal([vr[n] for n in names], [inputs[n] for n in names])
    s.setRealInputDerivatives([vr[n] for n in names], [1] * len(names), [rates[n] for n in names])
    d = s.getRealOutputDerivatives([vr[o] for o in outputs], [1] * len(outputs))
    s.setReal([vr[n] for n in names], [inputs[n] - rates[n] * h for n in names])
    s.setRealInputDerivatives([vr[n] for n in names], [1] * len(names), [rates[n] for n in names])
    y0 = np.array(s.getReal([vr[o] for o in outputs]))
    s.doStep(t, 2 * h)
    y1 = np.array(s.getReal([vr[o] for o in outputs]))
    return np.array(d), (y1 - y0) / (2 * h), np.maximum(abs(y0), abs(y1))


@pytest.mark.parametrize("law", [1, 2, 3])
def test_motor_output_derivative(fmu_path, open_fmu, backend, law):
    s, vr, md, _ = _start(open_fmu, fmu_path("Motor", backend), ints={"law": law})
    assert md.coSimulation.canInterpolateInputs and md.coSimulation.maxOutputDerivativeOrder == 1
    omega, alpha, h = 800.0, 50.0, 1e-4
    d, fd, scale = _central(s, vr, {"omega": omega}, {"omega": alpha}, ["M"], h)
    # central difference: truncation h^2 |M'''| / 6 with M''' = M_omega''' alpha^3; for the
    # Kloss curve near slip s ~ 0.09, |d^3M/domega^3| <= 6 M_k / (s_k omega_sync)^3 ~ 3e-5,
    # i.e. ~6e-13 here; rounding of the difference: 4 eps |M| / (2h)
    tol = 4 * EPS * scale / (2 * h) + 1e-9 * abs(d)
    assert abs(d - fd) <= tol, (d, fd)
    if law == 1:
        assert d[0] == 0.0                 # a constant torque has no rate


def test_load_output_derivative(fmu_path, open_fmu, backend):
    s, vr, _, _ = _start(open_fmu, fmu_path("Load", backend), params={"a": 3e-5})
    omega, alpha, h = 400.0, -20.0, 1e-3
    d, fd, scale = _central(s, vr, {"omega": omega}, {"omega": alpha}, ["M"], h)
    # M = M20 + a omega^2 is quadratic: the central difference is exact up to rounding
    assert d[0] == pytest.approx(2 * 3e-5 * omega * alpha, rel=1e-15)
    assert abs(d - fd) <= 4 * EPS * scale / (2 * h)


def test_shaft_output_derivatives(fmu_path, open_fmu, backend):
    s, vr, _, _ = _start(open_fmu, fmu_path("Shaft", backend), params={"c_t": 2.0},
                         ints={"damping_from": 1})
    om_a, om_b = 100.0, 99.5
    inputs = {"phi_a": 3.0, "omega_a": om_a, "phi_b": 2.999, "omega_b": om_b}
    rates = {"phi_a": om_a, "omega_a": 40.0, "phi_b": om_b, "omega_b": -10.0}
    h = 1e-4
    d, fd, scale = _central(s, vr, inputs, rates, ["T", "twist"], h)
    k_t = s.getReal([vr["k_t"]])[0]
    # closed form (docs/drivetrain.md eq. 1 differentiated): T' = k_t (omega_a - omega_b)
    # + c_t (omega_a' - omega_b'), twist' = omega_a - omega_b
    assert d[0] == pytest.approx(k_t * (om_a - om_b) + 2.0 * 50.0, rel=1e-14)
    assert d[1] == om_a - om_b
    # the inputs are linear over the step and T linear in them: the difference is exact up
    # to rounding of the inputs (|phi| eps k_t) and of T
    tol = 8 * EPS * (scale + k_t * 3.1) / (2 * h)
    assert np.all(abs(d - fd) <= tol), (d, fd, tol)


def test_linear_input_equals_the_law_at_the_step_end(fmu_path, open_fmu, backend):
    """A step with a linear input ends on the output of the input's end value (the direct
    evaluation of the definition's law at omega + omega' h), and clears the derivative."""
    s, vr, _, _ = _start(open_fmu, fmu_path("Motor", backend), ints={"law": 3})
    M_k, s_k, w_s = (s.getReal([vr[n]])[0] for n in ("M_k", "s_k", "omega_sync"))
    omega, alpha, h = 700.0, 300.0, 0.25
    s.setReal([vr["omega"]], [omega])
    s.setRealInputDerivatives([vr["omega"]], [1], [alpha])
    s.doStep(0.0, h)
    end = omega + alpha * h
    assert s.getReal([vr["omega"]])[0] == end
    # the same IEEE operations in the kernel (numba, no contraction) and here
    # (law 3 reads M_k, s_k, omega_sync only)
    assert s.getReal([vr["M"]])[0] == motor_torque(3, end, 0.0, 1.0, 1.0, M_k, s_k, w_s)
    s.doStep(h, h)                         # cleared after the step: held now
    assert s.getReal([vr["omega"]])[0] == end


def test_refusals(fmu_path, open_fmu, backend):
    s, vr, _, log = _start(open_fmu, fmu_path("Shaft", backend))
    from fmpy.fmi1 import FMICallException

    for call in (lambda: s.setRealInputDerivatives([vr["omega_a"]], [2], [1.0]),
                 lambda: s.setRealInputDerivatives([vr["T"]], [1], [1.0]),
                 lambda: s.setRealInputDerivatives([vr["omega_a"]], [1], [math.nan]),
                 lambda: s.getRealOutputDerivatives([vr["phi_a"]], [1]),
                 lambda: s.getRealOutputDerivatives([vr["T"]], [2])):
        with pytest.raises(FMICallException):
            call()
    msgs = [m for _, _, m in log]
    assert any("order 2 of input 'omega_a': only first derivatives" in m for m in msgs)
    assert any("derivative of input 'omega_a' = nan is not finite" in m for m in msgs)
    assert any("order 2 of output 'T': maxOutputDerivativeOrder is 1" in m for m in msgs)


def _trace(open_fmu, path):
    s, vr, _, _ = _start(open_fmu, path, ints={"damping_from": 1}, params={"c_t": 3.0})
    out = []
    t, h = 0.0, 1e-3
    for k in range(20):
        s.setReal([vr["phi_a"], vr["omega_a"]], [0.01 * k, 1.0 + 0.1 * k])
        s.setRealInputDerivatives([vr["phi_a"], vr["omega_a"], vr["omega_b"]], [1, 1, 1],
                                  [1.0 + 0.1 * k, 37.0 * k, -3.0])
        out += s.getRealOutputDerivatives([vr["T"], vr["twist"]], [1, 1])
        s.doStep(t, h)
        t += h
        out += s.getReal([vr["T"], vr["twist"], vr["phi_b"], vr["omega_b"]])
        state = s.serializeFMUstate(s.getFMUstate())
        out.append(len(state))
    return np.array(out)


def test_backends_bit_for_bit(fmu_path, open_fmu):
    a = _trace(open_fmu, fmu_path("Shaft", "native"))
    b = _trace(open_fmu, fmu_path("Shaft", "pythonfmu"))
    assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("name", ["Motor", "Load", "Shaft", "GearPair6", "GearPair5"])
def test_fmpy_validate(fmu_path, name, backend):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu_path(name, backend))) == []


def test_flexible_train_declares_no_derivatives():
    from gearfmu.fmi.model_description import build_model_description
    from gearfmu.fmi.registry import load_definition

    for name in ("FlexibleTrain",):
        xml = build_model_description(load_definition(name), backend="native").decode()
        assert 'canInterpolateInputs="false"' in xml and 'maxOutputDerivativeOrder="0"' in xml


# ------------------------------------------------------------------ gear pairs
_GP_OUT = {"GearPair6": ["u1", "v1", "u2", "v2", "phi1", "phi2", "omega1", "omega2"],
           "GearPair5": ["u1", "v1", "u2", "v2"]}
RTOL, ATOL = 1e-12, 1e-14          # the FMUs' integrator tolerances here (kernel units)


def _gear_pair(open_fmu, path):
    return _start(open_fmu, path, params={"rtol": RTOL, "atol": ATOL})


@pytest.mark.parametrize("name", ["GearPair6", "GearPair5"])
def test_gear_pair_output_derivatives(fmu_path, open_fmu, backend, name):
    """fmi2GetRealOutputDerivatives (state rates, eq. 12's right-hand side) against central
    differences of the outputs over two steps 2h and 6h (Richardson: the difference's
    truncation c h^2 is (D(3h) - D(h)) / 8; the integrator adds (rtol |y| + atol) / h)."""
    s, vr, md, _ = _gear_pair(open_fmu, fmu_path(name, backend))
    assert md.coSimulation.canInterpolateInputs and md.coSimulation.maxOutputDerivativeOrder == 1
    ov = [vr[o] for o in _GP_OUT[name]]
    t = 2e-4
    s.doStep(0.0, t)                   # off the static start
    h = 1e-6
    fds, ys = [], []
    for hh in (3 * h, h):              # both stencils centred on t + 3h
        state = s.getFMUstate()
        if hh == h:
            s.doStep(t, 2 * h)
        a = t + 3 * h - hh
        y_m = np.array(s.getReal(ov))
        s.doStep(a, hh)
        d = np.array(s.getRealOutputDerivatives(ov, [1] * len(ov)))
        c = np.array(s.getReal(ov))
        s.doStep(a + hh, hh)
        y_p = np.array(s.getReal(ov))
        s.setFMUstate(state)
        fds.append((y_p - y_m) / (2 * hh))
        ys.append((d, c))
    d, c = ys[1]
    trunc = abs(fds[0] - fds[1]) / 8
    integ = 8 * (RTOL * abs(c) + ATOL * 1e-4) / h   # atol in kernel units (Cr ~ 1e-4 m)
    assert np.all(abs(d - fds[1]) <= 2 * trunc + integ), (d, fds[1], trunc, integ)
    if name == "GearPair6":
        i = _GP_OUT[name].index
        assert d[i("phi1")] == c[i("omega1")] and d[i("phi2")] == c[i("omega2")]


@pytest.mark.parametrize("name", ["GearPair6", "GearPair5"])
def test_gear_pair_linear_torque_equals_direct_model(fmu_path, open_fmu, backend, name):
    """One step with the torques M_i + M_i' (t - t0) set by fmi2SetRealInputDerivatives
    against the direct model (gearfmu.models.gearpair) integrated with the time-linear torque
    law s_t (tau - tau_0) over the same interval: equal to the integrator tolerance, while
    the held torques end off by far more (the input is used inside the integrator)."""
    from gearfmu.models.gearpair import GearPair5 as D5, GearPair6 as D6
    from gearfmu.physics.gearpair import kernels as K

    s, vr, _, _ = _gear_pair(open_fmu, fmu_path(name, backend))
    ov = [vr[o] for o in _GP_OUT[name]]
    M1, M2 = s.getReal([vr["M1"], vr["M2"]])
    dM1, dM2 = 40.0 * M1, -25.0 * M2                  # N m / s
    t1 = 2e-3
    state = s.getFMUstate()
    s.doStep(0.0, t1)
    held = np.array(s.getReal(ov))
    s.setFMUstate(state)
    s.setRealInputDerivatives([vr["M1"], vr["M2"]], [1, 1], [dM1, dM2])
    s.doStep(0.0, t1)
    fmu = np.array(s.getReal(ov))
    assert s.getReal([vr["M1"], vr["M2"]]) == [M1 + dM1 * t1, M2 + dM2 * t1]

    if name == "GearPair6":
        m = D6(rtol=RTOL, atol=ATOL)
        x0 = m.static_state(s.getReal([vr["omega1_start"]])[0], s.getReal([vr["phi1_start"]])[0])
    else:
        m = D5(omega1=s.getReal([vr["omega1"]])[0], rtol=RTOL, atol=ATOL)
        x0 = m.static_state()
    m.set_torques(M1, M2)
    n = m.norm
    m.p[K.P_T1 + K.NTL - 2] = n.torque(dM1, 1) / n.omega0      # dM_hat/dtau
    m.p[K.P_T2 + K.NTL - 2] = n.torque(dM2, 2) / n.omega0
    sol = m.simulate(x0, (0.0, t1), t_eval=[t1])
    x = sol.x[-1]
    names = m.state_names                   # every output compared is a state component
    direct = np.array([x[names.index(o)] for o in _GP_OUT[name]])
    # both are DOP853 to rtol = 1e-12 on the same equations, started from the same state
    # (measured: 2e-15 relative): 100 rtol allows for the global error of different step
    # sequences
    tol = 100 * RTOL * abs(direct)
    assert np.all(abs(fmu - direct) <= tol), (fmu, direct)
    # the linear input matters: the held torques end off by far more (measured 3e-6 to
    # 3e-2 relative for GearPair6)
    assert np.max(abs(held - direct) / tol) > 100


def _gp_trace(open_fmu, path):
    s, vr, _, _ = _gear_pair(open_fmu, path)
    ov = [vr[o] for o in _GP_OUT["GearPair6"]]
    out = []
    t, h = 0.0, 5e-5
    for k in range(10):
        s.setRealInputDerivatives([vr["M1"], vr["M2"]], [1, 1], [30.0 * k, -12.0])
        s.doStep(t, h)
        t += h
        out += s.getReal(ov) + s.getRealOutputDerivatives(ov, [1] * len(ov))
    return np.array(out)


def test_gear_pair_backends_bit_for_bit(fmu_path, open_fmu):
    a = _gp_trace(open_fmu, fmu_path("GearPair6", "native"))
    b = _gp_trace(open_fmu, fmu_path("GearPair6", "pythonfmu"))
    assert a.tobytes() == b.tobytes()
