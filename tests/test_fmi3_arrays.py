"""FMI 3.0 array variables: FlexibleTrain's generalised coordinates ``q`` and their rates
``q_dot`` (the Craig-Chang coordinates of the CMS-reduced train, 26 with n_modes = 5; SI,
every entry a length: fmus/_train.py ``coordinate_outputs``).

One definition, two faces: FMI 2.0 has the scalars ``q[1]`` .. ``q[26]`` (consecutive value
references), FMI 3.0 one ``<Float64 name="q"><Dimension start="26"/></Float64>`` of the value
reference of ``q[1]``, read with nValues = its 26 values. Checked:

* the model descriptions (fmpy's reader and validation): the arrays' shape, causality,
  units, ModelStructure (Output and InitialUnknown), the other variables as before;
* FMI 3.0 ``q`` == FMI 2.0 ``q[1..n]`` bit for bit after every step (the same kernel writes
  both: the faces only copy values), and the pythonfmu FMU's (the same kernels);
* q and q_dot against the direct model stepped the same way: the ReducedTrain's Radau IIA
  integrator (gearfmu.integrate.Integrator, the same kernels, p and tolerances: the FMU's
  default, gearfmu.fmus._train.TOLERANCE) advanced to
  the same communication points, its kernel state z mapped by ``x = Q z`` (the model's Q:
  diag(ell) plus the rigid rotation r in column J), ``q = w x``: bit for bit, as the same
  operations on the same numbers (the direct integrator locating the section crossings as
  the FMU's step does: a Radau step with a crossing inside is redone to end just past it;
  without them the runs part at the first crossing, at the integrator's tolerance);
  and against the model's own ``from_kernel`` (numpy's matrix product) to rounding;
* the ports that are coordinates: u1, v1, u2, v2 are the gear centres' boundary
  coordinates, phi1 / omega1 the pinion's torsion and its rate divided by the 0.1 m weight;
* the FMI 3.0 rule for nValues (the total element count) and its refusals with fmi3Error
  and a message naming the array; fmi3SetFloat64 of the output array refused;
* fmpy: ``FMU3Slave.getFloat64(vrs, nValues)`` and ``simulate_fmu`` (it records q as a
  (steps, 26) column) on the FMI 3.0 FMU, to the FMI 2.0 FMU's scalars bit for bit;
* the FMU's documentation page lists the arrays; the pythonfmu FMU refuses an n_modes that
  would change their length.
"""
from __future__ import annotations

import math
import struct
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from helpers import FmuRun      # one instance of either FMI version

from gearfmu.fmus._train import TOLERANCE
from gearfmu.models.train import ReducedTrain, TrainParams

TP = TrainParams()
P = TP.gear
OMEGA1 = 0.15 * P.omega0                 # the FMU's start speed omega1_start
TM = 2 * math.pi / (P.n1 * OMEGA1)       # one mesh period, the default step [s]
N = 26                                   # 2 x (3 rigid + 5 elastic + 5 boundary)
STEPS = 30
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """{(fmi, backend): FMU path} of FlexibleTrain, built once for this module."""
    from gearfmu.fmi.build import build_fmu

    root = tmp_path_factory.mktemp("fmi3_arrays")
    cache = {}

    def get(fmi, backend="native"):
        if (fmi, backend) not in cache:
            cache[fmi, backend] = build_fmu("FlexibleTrain", root / f"{backend}{fmi}", fmi=fmi,
                                            backend=backend, platforms=["linux64"],
                                            progress=False)
        return cache[fmi, backend]
    return get


class Slave(FmuRun):
    """An instantiated FlexibleTrain of either FMI version, its log collected, stepped by
    one mesh period."""

    def __init__(self, path, fmi):
        super().__init__(path, fmi, name="a")

    def step(self, h=TM):
        super().step(h)


def bits(a):
    return [struct.unpack("<Q", struct.pack("<d", float(x)))[0] for x in np.ravel(a)]


def test_model_descriptions_declare_the_arrays(built):
    """FMI 3.0: q [m] and q_dot [m/s], shape (26,), continuous outputs computed at
    initialisation, each one Output and one InitialUnknown; fmpy's validation reports no
    problem. FMI 2.0: their elements q[1..26], q_dot[1..26] at consecutive value references
    from the array's; the other variables the same in both."""
    f2, f3 = built(2), built(3)
    assert validate_fmu(str(f3)) == [] and validate_fmu(str(f2)) == []
    md2, md3 = read_model_description(str(f2)), read_model_description(str(f3))
    by3 = {v.name: v for v in md3.modelVariables}
    by2 = {v.name: v for v in md2.modelVariables}
    for name, unit in (("q", "m"), ("q_dot", "m/s")):
        a = by3[name]
        assert (a.shape, a.causality, a.variability, a.initial, a.unit) == (
            (N,), "output", "continuous", "calculated", unit)
        assert [d.start for d in a.dimensions] == [N]
        els = [by2[f"{name}[{k + 1}]"] for k in range(N)]
        assert [e.valueReference for e in els] == list(range(a.valueReference,
                                                             a.valueReference + N))
        assert all(e.causality == "output" and e.unit == unit for e in els)
        assert sum(u.variable is a for u in md3.outputs) == 1
        assert sum(u.variable is a for u in md3.initialUnknowns) == 1
    elements = {f"{a}[{k + 1}]" for a in ("q", "q_dot") for k in range(N)}
    assert ([(v.valueReference, v.name) for v in md3.modelVariables if not v.shape]
            == [(v.valueReference, v.name) for v in md2.modelVariables
                if v.name not in elements] + [(len(md2.modelVariables), "time")])
    # the element descriptions say what each coordinate is
    assert by2["q[11]"].description.startswith("q[11]: A.gear.x, boundary coordinate")
    assert "C.qE5" in by2["q[21]"].description and "rate of q[13]" in by2["q_dot[13]"].description


def _direct(model, steps):
    """The kernel state of the direct model after each step of TM: the ReducedTrain's
    integrator (Radau IIA, rtol = atol = the FMU's default with rtol 0 on phi1) from the
    static state at omega1_start, torques held at the FMU's start inputs, locating the
    section crossings as the FMU's step does (mesh_section_event: a Radau step with a
    crossing inside is redone to end just past it, so the crossings shape the steps)."""
    model.set_torques(P.M1.M0, P.M2.M0)
    integ = model.integrator(model.static_state(OMEGA1))
    event, none = model.mesh_section_event(), np.zeros(0)
    out, t = [], 0.0
    for _ in range(steps):
        t += TM                               # the host's communication points
        assert integ.advance_sampled(model.norm.time(t), none, event)[0] == 0
        out.append(integ.y.copy())
    return out


def _q_of(model, z):
    """q, q_dot [m, m/s] of kernel state z: x = Q z (Q's diagonal, 0 at J, and column J),
    x' = (Q z') omega0, q = w x: as many operations, in the same order, as the kernel."""
    nq, J = model.n_q, model.j
    diag = np.diag(model.Q).copy()
    diag[J] = 0.0
    col = model.Q[:, J]
    w = np.concatenate([model.A.coord_weight, model.C.coord_weight])
    q = w * (diag * z[:nq] + col * z[J])
    qd = w * ((diag * z[nq:] + col * z[nq + J]) * model.norm.omega0)
    return q, qd


def test_q_fmi3_equals_fmi2_and_the_direct_model(built):
    """After every one of 30 steps of TM: FMI 3.0 q, q_dot == FMI 2.0 q[k], q_dot[k] bit for
    bit, and == the direct model's state mapped to q bit for bit (module docstring); the
    model's own SI state (from_kernel, numpy's matrix product, which may fuse or reorder the
    two nonzero products of a row) to 4 ulp of each entry's terms."""
    m = ReducedTrain(TP, rtol=TOLERANCE, atol=TOLERANCE)
    assert m.n_q == N and m.state_names[:N][10] == "A.gear.x"
    ref = _direct(m, STEPS)
    r2, r3 = Slave(built(2), 2), Slave(built(3), 3)
    try:
        r2.start(), r3.start()
        for k in range(STEPS):
            r2.step(), r3.step()
            q2, q3 = r2.vector("q"), r3.vector("q")
            qd2, qd3 = r2.vector("q_dot"), r3.vector("q_dot")
            assert bits(q3) == bits(q2) and bits(qd3) == bits(qd2), k
            q, qd = _q_of(m, ref[k])
            assert bits(q2) == bits(q) and bits(qd2) == bits(qd), k
        x = m.from_kernel(ref[-1])
        w = np.concatenate([m.A.coord_weight, m.C.coord_weight])
        z = ref[-1]
        scale = np.abs(np.diag(m.Q)) * np.abs(z[:N]) + np.abs(m.Q[:, m.j]) * abs(z[m.j])
        assert np.all(np.abs(q2 - w * x[:N]) <= 4 * EPS * w * scale)
        assert np.abs(q2).max() > 0 and np.abs(qd2).max() > 0
    finally:
        r2.close(), r3.close()


def test_ports_that_are_coordinates_equal_q(built):
    """u1, v1 are A's gear-centre boundary coordinates q[11], q[12], u2, v2 C's q[24],
    q[25] (the Craig-Chang rows at the boundary are [0, I]); phi1 and omega1 the pinion
    torsion q[13] and its rate over the 0.1 m weight, times r_J (1 to rounding). Equal to
    rounding: the port is a row
    of the kernel's output matrix times Cr, q the same coordinate by x = Q z, whose rigid
    rotation column r adds r_k phi1 (r_k = 0 to rounding on lateral coordinates, the
    least-squares solution of T r = rotation): |port - q| <= |r_k phi1| + 4 eps |port|."""
    m = ReducedTrain(TP)
    r3 = Slave(built(3), 3)
    try:
        r3.start()
        for _ in range(20):
            r3.step()
        q, qd = r3.vector("q"), r3.vector("q_dot")
        u1, v1, u2, v2, phi1, omega1 = r3.real("u1", "v1", "u2", "v2", "phi1", "omega1")
        r = m.Q[:, m.j]
        for port, k in ((u1, 10), (v1, 11), (u2, 23), (v2, 24)):
            assert abs(port - q[k]) <= abs(r[k] * phi1) + 4 * EPS * abs(port), k
            assert abs(port) > 1e-10                     # a displacement, not a zero
        assert phi1 > 2 * math.pi * 20 / P.n1 * 0.99      # the pinion has turned
        # q[13] = 0.1 m r_J phi1: r_J = 1 to the least-squares rounding (measured -4.9e-15)
        rel = abs(r[m.j] - 1) + 4 * EPS
        assert abs(q[12] / 0.1 - phi1) <= rel * phi1
        assert abs(qd[12] / 0.1 - omega1) <= rel * omega1
    finally:
        r3.close()


def test_nvalues_rule_and_refusals(built):
    """fmi3GetFloat64 with several value references counts every array's elements: [omega1,
    q, u1] is 28 values, the same as read one by one; nValues = 25 for q, or the value
    reference of q[2] (no FMI 3.0 variable), give fmi3Error and a message naming 'q';
    fmi3SetFloat64 of the output q is refused naming it; the instance goes on."""
    r3 = Slave(built(3), 3)
    try:
        r3.start()
        r3.step()
        vq = r3.vr["q"]
        mixed = r3.s.getFloat64([r3.vr["omega1"], vq, r3.vr["u1"]], nValues=N + 2)
        assert bits(mixed) == bits([*r3.real("omega1"), *r3.vector("q"), *r3.real("u1")])
        with pytest.raises(FMICallException):
            r3.s.getFloat64([vq], nValues=N - 1)
        st, msg = r3.log[-1]
        assert st == 3 and msg.startswith(f"fmi3GetFloat64: nValues = {N - 1}, but the 1 "
                                          f"value reference holds {N} values")
        assert f"'q' ({N} values)" in msg
        with pytest.raises(FMICallException):
            r3.s.getFloat64([r3.vr["omega1"], vq], nValues=2)
        assert "nValues = 2, but the 2 value references hold 27 values" in r3.log[-1][1]
        with pytest.raises(FMICallException):
            r3.s.getFloat64([vq + 1], nValues=1)
        assert r3.log[-1] == (3, f"fmi3GetFloat64: no variable with value reference {vq + 1} "
                                 "(it is element 'q[2]' of the array 'q', whose value "
                                 "reference is that of its first element)")
        with pytest.raises(FMICallException):
            r3.s.setFloat64([vq], [0.0] * N)
        assert r3.log[-1] == (3, f"fmi3SetFloat64 refused: output 'q' (an array of {N} "
                                 "values) cannot be set in step mode")
        before = bits(r3.vector("q"))
        r3.step()
        assert bits(r3.vector("q")) != before             # still stepping
    finally:
        r3.close()


def test_fmpy_simulate_fmu_records_the_arrays(built):
    """fmpy's simulate_fmu on the FMI 3.0 FMU records q as a (steps + 1, 26) column, equal
    to the FMI 2.0 FMU's q[1] .. q[26] bit for bit."""
    out = dict(stop_time=20 * TM, output_interval=TM)
    r3 = simulate_fmu(str(built(3)), output=["q", "q_dot", "u1"], **out)
    r2 = simulate_fmu(str(built(2)), output=[f"q[{k + 1}]" for k in range(N)] + ["u1"], **out)
    assert r3["q"].shape == (21, N) and r3["q_dot"].shape == (21, N)
    assert bits(r3["q"]) == bits(np.column_stack([r2[f"q[{k + 1}]"] for k in range(N)]))
    assert bits(r3["u1"]) == bits(r2["u1"])


def test_documentation_lists_the_arrays(built):
    """documentation/index.html: FMI 3.0 one row per array (Float64[26]) with the element
    meanings, FMI 2.0 a row per element."""
    def page(path):
        with zipfile.ZipFile(path) as z:
            return z.read("documentation/index.html").decode()
    p3, p2 = page(built(3)), page(built(2))
    assert '<tr id="var-q"><td><code>q</code>' in p3 and "<td>Float64[26]</td>" in p3
    assert "q[11]: A.gear.x" in p3 and 'id="var-q[1]"' not in p3
    assert 'id="var-q[1]"' in p2 and 'id="var-q_dot[26]"' in p2 and 'id="var-q"' not in p2


def test_pythonfmu_backend_same_q_and_fixed_length(built):
    """The pythonfmu FMU (the same table and kernels, FMI 2.0) gives the native FMU's q bit
    for bit; n_modes = 6 would make 28 coordinates, not the table's 26: fmi2Error at
    fmi2ExitInitializationMode naming n_modes."""
    a, b = Slave(built(2), 2), Slave(built(2, "pythonfmu"), 2)
    try:
        a.start(), b.start()
        for k in range(5):
            a.step(), b.step()
            assert bits(b.vector("q")) == bits(a.vector("q")), k
            assert bits(b.vector("q_dot")) == bits(a.vector("q_dot")), k
    finally:
        a.close(), b.close()
    c = Slave(built(2, "pythonfmu"), 2)
    try:
        with pytest.raises(FMICallException):
            c.start(ints=[("n_modes", 6)])
        assert any(st == 3 and "parameter 'n_modes' = 6 is invalid" in msg
                   and "q and q_dot of this FMU have 26 elements" in msg for st, msg in c.log)
    finally:
        c.close()


def test_master_leaves_the_arrays_out(built):
    """gearfmu's co-simulation master exchanges scalars: the FMI 3.0 FMU's arrays are not
    among the outputs it connects or records by default, and naming an element of one is a
    configuration error that says to use the FMI 2.0 FMU's elements."""
    from gearfmu.cosim.model import read_info
    from gearfmu.cosim.errors import ConfigurationError

    info3, info2 = read_info(built(3)), read_info(built(2))
    assert info3.arrays == {"q": (N,), "q_dot": (N,)} and "q" not in info3.outputs
    assert info3.outputs == [n for n in info2.outputs if not n.endswith("]")]
    with pytest.raises(ConfigurationError, match="'q' is an FMI 3.0 array of 26 values"):
        info3.variable("q[3]", "run.record")
    assert info2.variable("q[3]", "run.record").causality == "output"
