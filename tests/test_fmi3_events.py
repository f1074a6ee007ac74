"""FMI 3.0 early return at the gear pair's events and intermediate update at its Poincare-section
crossings (docs/fmi3.md), through fmpy's FMU3Slave.

GearPair6 (FMI 3.0, linux64) instantiated with ``earlyReturnAllowed = true`` returns from
fmi3DoStep at the event with ``earlyReturn = true`` and ``lastSuccessfulTime`` = the
event's time when

* the teeth separate: the mesh deflection leaves drive-side contact, w = b (the nominal
  pair rattles: the first separation is inside the first mesh period);
* a journal reaches ``eps_contact`` (0.922 here, just above bearing 2's static 0.9206:
  reached in the first mesh period, before the first separation).

Checked: the event times against an independent location, scipy's DOP853 (rtol = atol =
1e-12) on the paper's normalised right-hand side from the direct model's static state, its
events located by scipy's own root finder; the state at the event on the event's surface;
a run resumed at every early return (next doStep from lastSuccessfulTime to the next
communication point) ends on the outputs of the run without early return bit for bit; a
resumed journal contact is discarded, as without early return.
"""
from __future__ import annotations

import math
import struct
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave

from gearfmu.physics.params import GearPairParams

P = GearPairParams()
OMEGA1 = 0.15 * P.omega0                       # the FMU's omega1_start [rad/s]
TM = 2 * math.pi / (P.n1 * OMEGA1)             # mesh period [s]
RTOL = ATOL = 1e-9                             # the FMU's tolerances (start values)
DISCARD = 2
#: the state outputs (not the step statistics F_mesh_max/min, contact_loss: those are over
#: a communication step, which an early return splits)
STATE_OUTPUTS = ("u1", "v1", "u2", "v2", "phi1", "phi2", "omega1", "omega2", "w", "F_mesh",
                 "Fb1x", "Fb1y", "Fb2x", "Fb2y", "t_section", "t_section_prev")


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    from gearfmu.fmi.build import build_fmu
    return build_fmu("GearPair6", tmp_path_factory.mktemp("fmi3ev"), fmi=3,
                     platforms=["linux64"], progress=False)


class Slave:
    """An FMI 3.0 instance of the FMU with its log and variables by name."""

    def __init__(self, path, early_return, reals=()):
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.log = []
        self.s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName="g")
        self.s.instantiate(earlyReturnAllowed=early_return, loggingOn=True,
                           logMessage=lambda env, st, cat, msg: self.log.append(
                               (st, msg.decode())))
        self.s.enterInitializationMode(startTime=0.0)
        for name, x in reals:
            self.s.setFloat64([self.vr[name]], [x])
        self.s.exitInitializationMode()

    def get(self, *names):
        return list(self.s.getFloat64([self.vr[n] for n in names]))

    def step(self, t, h):
        """fmi3DoStep: (earlyReturn, lastSuccessfulTime)."""
        _, _, early, t_last = self.s.doStep(t, h)
        return early, t_last

    def close(self):
        self.s.freeInstance()


def bits(values):
    return [struct.unpack("<Q", struct.pack("<d", x))[0] for x in values]


def reference_events(stop, events, t_end):
    """scipy DOP853 (rtol = atol = 1e-12) on the normalised six-DOF right-hand side
    (gearfmu.physics.rhs, branch from the state) from the direct model's static state at
    OMEGA1 under the nominal torques, to the first terminal event: (t [s], y) of the event
    `stop` (a function of the kernel state, its zero the event) with scipy's direction
    `events`."""
    from scipy.integrate import solve_ivp

    from gearfmu.models.gearpair import GearPair6
    from gearfmu.physics.rhs import GEARPAIR6, rhs

    m = GearPair6(P)
    m.set_torques(P.M1.M0, P.M2.M0)
    p = m.p.copy()
    w0 = m.norm.omega0

    def f(tau, y):
        dy = np.empty(12)
        rhs(GEARPAIR6, tau, y, p, dy)
        return dy

    def g(tau, y):
        return stop(p, y)
    g.terminal, g.direction = True, events
    sol = solve_ivp(f, (0.0, t_end * w0), m.to_kernel(m.static_state(OMEGA1)),
                    method="DOP853", rtol=1e-12, atol=1e-12, events=g)
    assert sol.t_events[0].size == 1, "the reference run met no event"
    y = sol.y_events[0][0]
    return sol.t_events[0][0] / w0, y, p, f(0.0, y) * w0, w0


def mesh_deflection(p, y):
    """W = w/Cr of the kernel state (eq. 7 with the transmission error)."""
    from gearfmu.physics.gearpair import kernels as K
    return K.mesh6(p, y, -1)[0]


def test_early_return_where_the_teeth_separate(fmu):
    """The first early return of the nominal (rattling) pair: at the first separation,
    w = b there, and its time is scipy's crossing of W = b (decreasing) to the integrator's
    tolerance."""
    from gearfmu.physics.gearpair import kernels as K

    s = Slave(fmu, early_return=True)
    try:
        early, t_e = s.step(0.0, TM)
        assert early and 0.0 < t_e < TM
        assert "the teeth separate" in s.log[-1][1] and repr(t_e) in s.log[-1][1]
        # the state is on the switching surface w = b: located on the dense output to the
        # bracket's X_TOL = 4e-16 of a step (gearfmu.integrate.core), i.e. to rounding of
        # w (~1e-16 b); 1e-12 b leaves room for the cancellation in W = y5 + y1 - y4 - e
        (w,) = s.get("w")
        assert abs(w - P.backlash) <= 1e-12 * P.backlash
        assert s.get("time") == [t_e]
    finally:
        s.close()
    t_ref, y, p, dy, w0 = reference_events(
        lambda p, y: mesh_deflection(p, y) - p[K.P_B], -1, TM)
    # the time error of a crossing is the error of W there over its rate: the FMU's state
    # error after a fraction of a period is a few local errors of its tolerance, atol +
    # rtol |W| in kernel units (Cr); 10 of them. (Measured: 4.6e-13 s, 0.05 of the bound.)
    W_dot = (mesh_deflection(p, y + 1e-7 * dy / w0) - mesh_deflection(p, y)) / 1e-7  # 1/s
    bound = 10 * (ATOL + RTOL * abs(mesh_deflection(p, y))) / abs(W_dot)
    assert abs(t_e - t_ref) <= bound, (t_e, t_ref, bound)


def test_early_return_at_journal_contact_and_a_resumed_step_is_discarded(fmu):
    """eps_contact = 0.922: bearing 2 reaches it at 0.69 T_M. The FMU returns early at the
    last state before it (eps < 0.922, closer than the integrator's last step of 1e3 min
    step), at scipy's crossing of eps2 = 0.922 to tolerance; a doStep from there is
    discarded with the contact message, the state kept (as the step is without early
    return)."""
    eps_c = 0.922
    s = Slave(fmu, early_return=True, reals=[("eps_contact", eps_c)])
    plain = Slave(fmu, early_return=False, reals=[("eps_contact", eps_c)])
    try:
        early, t_c = s.step(0.0, TM)
        assert early and 0.0 < t_c < TM and "journal contact ahead" in s.log[-1][1]
        u2, v2 = s.get("u2", "v2")
        eps2 = math.hypot(u2, v2) / P.clearance
        # just before the wall: eps < eps_c, by less than the integrator's tolerance
        assert eps_c - 10 * RTOL <= eps2 < eps_c
        kept = s.get(*STATE_OUTPUTS)
        with pytest.raises(FMICallException) as e:
            s.step(t_c, TM - t_c)
        assert e.value.status == DISCARD and "journal contact" in s.log[-1][1]
        assert s.get(*STATE_OUTPUTS) == kept and s.get("time") == [t_c]
        with pytest.raises(FMICallException) as e:      # without early return: a discard
            plain.step(0.0, TM)
        assert e.value.status == DISCARD
    finally:
        s.close(), plain.close()

    def eps_2(p, y):
        return math.hypot(y[3], y[4]) - eps_c
    t_ref, y, p, dy, w0 = reference_events(eps_2, 1, TM)
    # as for the separation: the error of eps over its rate, plus the stop short of the
    # wall (the integrator's last steps: below 1e3 min step, 1e4 ulp of tau ~ 1e-12 s)
    rate = (y[3] * dy[3] + y[4] * dy[4]) / math.hypot(y[3], y[4])
    bound = 10 * (ATOL + RTOL * eps_c) / abs(rate) + 1e-12
    assert abs(t_c - t_ref) <= bound, (t_c, t_ref, bound)


@pytest.fixture(scope="module")
def fmu5(tmp_path_factory):
    from gearfmu.fmi.build import build_fmu
    return build_fmu("GearPair5", tmp_path_factory.mktemp("fmi3ev5"), fmi=3,
                     platforms=["linux64"], progress=False)


@pytest.mark.parametrize("name", ["GearPair6", "GearPair5"])
def test_resumed_run_ends_on_the_run_without_early_return_bit_for_bit(request, name):
    """50 communication steps of T_M (GearPair5: its prescribed speed omega1 = 0.15 omega0,
    the same T_M). With early return, every return is resumed by a
    doStep from lastSuccessfulTime to the next communication point. The state outputs at
    every communication point are those without early return, bit for bit: the early
    return stops DOP853 on the switching surface where the uninterrupted run truncates its
    step and restarts anyway, and the integrator's state (t, y, h) is carried in the work
    array, so the resumed run takes the same steps (dop853.integrate_to_switch); the
    communication point is reached exactly (t_e + (t_k - t_e) = t_k, Sterbenz: checked)."""
    fmu = request.getfixturevalue("fmu" if name == "GearPair6" else "fmu5")
    a, b = Slave(fmu, early_return=False), Slave(fmu, early_return=True)
    md = read_model_description(str(fmu))
    # the Real outputs but the statistics over a communication step, which an early
    # return splits (GearPair6: STATE_OUTPUTS)
    outs = [v.name for v in md.modelVariables if v.causality == "output"
            and v.type == "Float64" and v.name not in ("F_mesh_max", "F_mesh_min",
                                                       "contact_loss")]
    assert name == "GearPair5" or set(STATE_OUTPUTS) <= set(outs)
    ints = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Int32"]
    n_early = 0
    try:
        t = 0.0
        for k in range(50):
            t_k = (k + 1) * TM      # both runs step to exactly these points
            assert k * TM + (t_k - k * TM) == t_k
            a.step(k * TM, t_k - k * TM)
            while True:
                assert t + (t_k - t) == t_k
                early, t_last = b.step(t, t_k - t)
                if not early:
                    break
                assert t < t_last < t_k
                n_early += 1
                t = t_last
            t = t_k
            assert bits(b.get(*outs)) == bits(a.get(*outs)), k
            if ints:
                assert list(b.s.getInt32(ints)) == list(a.s.getInt32(ints))
    finally:
        a.close(), b.close()
    # the pair rattles: at least one separation per mesh period after the first
    assert n_early >= 50


SECTION_OUT = ("t_section", "t_section_prev", "omega1_section", "u1_section")


def test_intermediate_update_at_every_section_crossing(fmu):
    """Steps of 5 T_M (about 5 crossings each: the replays of the crossings before a step's
    last are exercised) over 100 T_M, a callback recording what it can read. It is called
    once per crossing the counter counts (n_section = 1, 2, ... in the callbacks, as many
    as the final count), in time order inside its step, with intermediateUpdateTime =
    t_section = time; the last callback of a step shows the section outputs the step then
    reports, bit for bit, the one before its t_section_prev; the times are the crossings a
    run with steps of T_M reports (to the integrator's tolerance) and one mesh period
    2 pi / (n1 omega1) apart (to the speed ripple). A variable that is not intermediate is
    refused in the callback."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with zipfile.ZipFile(fmu) as z:         # (fmpy 0.3.32 does not read the attribute)
        xml = ET.fromstring(z.read("modelDescription.xml"))
    inter = {e.get("name") for e in xml.find("ModelVariables")
             if e.get("intermediateUpdate") == "true"}
    assert md.coSimulation.providesIntermediateUpdate and set(SECTION_OUT) <= inter
    assert "u1" not in inter and "n_section" in inter
    seen, refused = [], []
    s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="g")

    def update(env, t, set_requested, get_allowed, finished, can_return, request, when):
        try:
            x = list(s.getFloat64([vr[n] for n in SECTION_OUT + ("time",)]))
            k = list(s.getInt32([vr["n_section"]]))[0]
            seen.append((t, k, x, (set_requested, get_allowed, finished, can_return)))
            if len(seen) == 3:
                try:
                    s.getFloat64([vr["u1"]])
                except FMICallException as e:
                    refused.append(e.status)
        except Exception as e:          # an exception cannot cross the C callback
            seen.append(("error", repr(e)))

    log = []
    s.instantiate(intermediateUpdate=update, loggingOn=True,
                  requiredIntermediateVariables=[vr[n] for n in SECTION_OUT + ("n_section",)],
                  logMessage=lambda env, st, cat, msg: log.append(msg.decode()))
    H, n_steps = 5 * TM, 20
    post = []
    try:
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        for k in range(n_steps):
            n_before = len(seen)
            s.doStep(k * H, H)
            assert all(k * H <= x[0] <= (k + 1) * H for x in seen[n_before:])
            post.append((list(s.getInt32([vr["n_section"]]))[0],
                         bits(s.getFloat64([vr[n] for n in SECTION_OUT])), len(seen)))
    finally:
        s.freeInstance()
    assert not [x for x in seen if x[0] == "error"], seen
    assert refused == [DISCARD + 1] and any("not an intermediate variable" in m for m in log)
    n = post[-1][0]
    assert n >= 95 and [x[1] for x in seen] == list(range(1, n + 1))
    T = np.array([x[0] for x in seen])
    assert np.all(np.diff(T) > 0)
    for t, k, x, flags in seen:
        assert x[0] == t and x[4] == t and flags == (False, True, True, False)
    for count, out, n_seen in post:        # the last crossing of a step: the step's outputs
        t, k, x, _ = seen[n_seen - 1]
        assert k == count and bits(x[:4]) == out
        assert bits([seen[n_seen - 2][2][0]]) == [out[1]]       # t_section_prev
    # the crossings of a run with steps of T_M (at most 2 per step: t_section_prev and
    # t_section), with omega1 sampled 8 times per period for the ripple
    a = Slave(fmu, early_return=False)
    ref, omega, last = [], [], 0
    try:
        for k in range(8 * 100):
            a.step(k * TM / 8, TM / 8)
            omega += a.get("omega1")
            count = list(a.s.getInt32([a.vr["n_section"]]))[0]
            assert count - last <= 2
            if count - last == 2:
                ref += a.get("t_section_prev")
            if count > last:
                ref += a.get("t_section")
            last = count
    finally:
        a.close()
    assert len(ref) == n
    # crossing times of two runs on other communication grids: the phase error of each,
    # atol on phi1 (rtol 0 on it) over 100 periods' accumulation (100 local errors), over
    # the speed (measured: 5e-14 s, 0.01 of the bound)
    assert np.max(np.abs(np.array(ref) - T)) <= 100 * ATOL / OMEGA1
    # one mesh period apart: Delta t = integral of dphi/omega over 2 pi / n1, within the
    # speed's ripple of 2 pi / (n1 omega1_start); the ripple (a mesh-frequency oscillation)
    # sampled 8 times per period is seen to cos(pi / 8) = 0.92 of its peak: twice it
    ripple = np.max(np.abs(np.array(omega) / OMEGA1 - 1))
    assert np.max(np.abs(np.diff(T) / TM - 1)) <= 2 * ripple / (1 - 2 * ripple)


def test_fmi3_documentation_names_the_fmi3_calls(fmu):
    """The FMI 3.0 FMU's documentation/index.html names FMI 3.0 functions and types in its
    generated text and says what FMI 3.0 adds; only the model's own text (its docstrings,
    here the FMI 2.0 input derivatives) keeps an FMI 2.0 name. The FMI 2.0 page has none of
    that."""
    import re

    from gearfmu.fmi.documentation import documentation_html
    from gearfmu.fmus.GearPair6 import GearPair6

    with zipfile.ZipFile(fmu) as z:
        html = z.read("documentation/index.html").decode()
    assert html == documentation_html(GearPair6, fmi=3)
    assert set(re.findall(r"fmi2\w*", html)) <= {"fmi2SetRealInputDerivatives"}
    for word in ("FMI 3.0 co-simulation FMU", "fmi3DoStep", "fmi3EnterInitializationMode",
                 "fmi3SetFloat64", "<td>Float64</td>", "<td>Int32</td>", 'id="fmi3"',
                 "earlyReturn = true", "intermediateUpdateTime"):
        assert word in html, word
    html2 = documentation_html(GearPair6, fmi=2)
    assert "FMI 2.0 co-simulation FMU" in html2
    assert not re.findall(r"fmi3[A-Z]\w*", html2) and 'id="fmi3"' not in html2
    with pytest.raises(ValueError):
        documentation_html(GearPair6, fmi=4)


def test_fmpy_simulate_fmu_with_early_return_records_the_events(fmu):
    """fmpy's own master (simulate_fmu, early_return_allowed=True, 20 T_M, an output every
    T_M): a row at every early return (w = +-b there) between the output points, and at
    the output points the rows of the run without early return bit for bit (fmpy resumes
    towards its next output point: the same steps, test above)."""
    from fmpy import simulate_fmu

    out = ["u1", "v1", "u2", "v2", "phi1", "omega1", "w", "F_mesh"]
    kw = dict(stop_time=20 * TM, output_interval=TM, output=out)
    a = simulate_fmu(str(fmu), early_return_allowed=False, **kw)
    b = simulate_fmu(str(fmu), early_return_allowed=True, **kw)
    on_grid = np.isin(b["time"], a["time"])
    assert on_grid.sum() == len(a) == 21 and len(b) > len(a)
    for name in out:
        assert bits(b[name][on_grid]) == bits(a[name])
    w = b["w"][~on_grid]
    assert np.all(np.abs(np.abs(w) - P.backlash) <= 1e-12 * P.backlash)  # as above
