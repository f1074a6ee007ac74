"""FlexibleTrain FMU (paper section 4): validation, equality with the package's direct
ReducedTrain simulation, FMU state replay, bad input. Exactness tests (same kernels), and
the accuracy of the default tolerance against a tight reference and against the error of
the CMS reduction itself.
Every test runs on both backends; the native build fixes the structural parameters at their
start values (gearfmu.fmus._native_train.TRAIN_TUNABLE lists those that stay tunable)."""
import math

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from gearfmu.models.train import ReducedTrain, TrainParams

W0 = 4176.36358875631
OM = 0.15 * W0
TM = 2 * math.pi / (32 * OM)
CR = 76.2e-6


@pytest.fixture
def fmu_path(fmu_path, backend):
    """The session's FMU builder bound to this test's backend."""
    return lambda name, other=None: fmu_path(name, other or backend)


def vrs(path):
    return {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}


def test_validate_and_ports(fmu_path):
    path = fmu_path("FlexibleTrain")
    assert validate_fmu(str(path)) == []
    by = {v.name: v for v in read_model_description(str(path)).modelVariables}
    for o in ("u1", "v1", "u2", "v2", "w", "F_mesh", "Fb1x", "Fb2y", "omega_motor", "omega_load"):
        assert by[o].causality == "output" and by[o].unit
    for p in ("d_A", "span_C", "motor_mass", "zeta_s", "n_modes", "gyroscopic", "clearance", "k0"):
        assert by[p].causality == "parameter" and by[p].description


def test_equals_direct_reduced_train(fmu_path):
    """The FMU and the direct model, both at rtol = atol = 1e-9 (the FMU's default is 1e-7:
    test_default_tolerance_against_the_reduction_error), to 1e-7 Cr and 1e-7 of the speed:
    100x the tolerance, the global error of both runs (the FMU restarting at every step)."""
    r = simulate_fmu(str(fmu_path("FlexibleTrain")), stop_time=8 * TM, output_interval=TM / 8,
                     output=["u1", "v1", "w", "omega_motor", "F_mesh"],
                     start_values={"rtol": 1e-9, "atol": 1e-9})
    m = ReducedTrain(TrainParams(), rtol=1e-9, atol=1e-9)
    s = m.simulate(m.static_state(OM), (0, 8 * TM), t_eval=r["time"])
    o = m.outputs(s.t, s.x)
    for n in ("u1", "v1", "w"):
        assert np.abs(r[n] - o[n]).max() < 1e-7 * CR, n
    assert np.abs(r["omega_motor"] - o["omega_motor"]).max() < 1e-7 * OM


#: outputs of test_default_tolerance_against_the_reduction_error, per start speed Omega1:
#: each one's scale (Cr, omega1 or the static tooth load F) and the bound on the FMU's error
#: at its default tolerance, in units of that tolerance: 5x the error that
#: bench/bench_train_accuracy.py measured there over 20 T_M (Omega1 = 0.15: u1 4.8e-9, v1
#: 2.0e-9, u2 5.2e-10, v2 4.8e-10, w 5.4e-9 Cr; omega1, omega_motor 1.5e-11 omega1; F_mesh
#: 2.4e-8 F; the step extremes, from the collocation polynomials with their O(h^4)
#: interpolation error, F_mesh_max 7.9e-7 and F_mesh_min 1.9e-7 F. Omega1 = 0.05: u1
#: 2.3e-7, v1 6.3e-7, u2 7.5e-8, v2 2.6e-8, w 1.0e-7 Cr; omega1 4.1e-9, omega_motor 5.2e-9
#: omega1; F_mesh 3.3e-6, F_mesh_max 3.9e-6, F_mesh_min 1.0e-6 F). The error shrinks with
#: the tolerance, but not in proportion, so the bounds hold at the default only.
DEFAULT_BOUNDS = {
    0.15: {"u1": ("Cr", 0.25), "v1": ("Cr", 0.1), "u2": ("Cr", 0.026), "v2": ("Cr", 0.024),
           "w": ("Cr", 0.27), "omega1": ("omega1", 7.5e-4), "omega_motor": ("omega1", 7.5e-4),
           "F_mesh": ("F", 1.2), "F_mesh_max": ("F", 40.0), "F_mesh_min": ("F", 9.5)},
    0.05: {"u1": ("Cr", 11.5), "v1": ("Cr", 31.5), "u2": ("Cr", 3.75), "v2": ("Cr", 1.3),
           "w": ("Cr", 5.0), "omega1": ("omega1", 0.2), "omega_motor": ("omega1", 0.26),
           "F_mesh": ("F", 165.0), "F_mesh_max": ("F", 195.0), "F_mesh_min": ("F", 50.0)}}


@pytest.mark.parametrize("Omega1", sorted(DEFAULT_BOUNDS))
def test_default_tolerance_against_the_reduction_error(fmu_path, backend, Omega1):
    """The FMU at its default tolerance (rtol = atol = 1e-7, fmus/_train.py TOLERANCE),
    started at Omega1 (0.15: its start value; 0.05: the low end of the shipped speed sweep,
    where the integration error is largest) and stepped at T_M over 20 mesh periods under
    the nominal torques: its outputs against the same reduction integrated once at rtol =
    atol = 1e-12 within DEFAULT_BOUNDS (the measured error), and those bounds at most 1/100
    of the error of the reduction itself in every output (5 modes against the complete FE
    model, 170 DOF, also at 1e-12; measured at 0.15: 1.2e-5 .. 2.9e-3 Cr, 1.8e-6 .. 8.6e-6
    omega1, 0.09 .. 0.15 F; at 0.05: 1.0e-4 .. 2.2e-3 Cr, 1.6e-5 .. 1.9e-5 omega1, 0.015 ..
    0.079 F): why the default may be this loose, and not looser (at 1e-5 the error at 0.05
    is up to 9x the model's, docs/fmus.md). The step extremes F_mesh_max / F_mesh_min are
    the maxima of the reference at the FMU's mesh_samples = 16 points per step."""
    if backend != "native":
        pytest.skip("the backends are the same bits (test_native_equals_pythonfmu)")
    from fmpy import read_model_description as _md
    from gearfmu.models.train import CompleteTrain

    path = fmu_path("FlexibleTrain")
    start = {v.name: v.start for v in _md(str(path)).modelVariables}
    tol = float(start["rtol"])
    assert tol == float(start["atol"]) == 1e-7
    n = 20
    bounds = DEFAULT_BOUNDS[Omega1]
    names = list(bounds)
    P = TrainParams().gear
    om = Omega1 * P.omega0
    tm = 2 * math.pi / (P.n1 * om)
    r = simulate_fmu(str(path), stop_time=n * tm, output_interval=tm, output=names,
                     start_values={"omega1_start": om})
    scale = {"Cr": CR, "omega1": om, "F": P.M1.M0 / P.R1}
    t = np.arange(16 * n + 1) * tm / 16

    def outputs(m):
        s = m.simulate(m.static_state(om), (0, t[-1]), t_eval=t)
        o = m.outputs(s.t, s.x)
        o["omega1"] = s.x[:, m.n_q + m.j]
        win = o["F_mesh"][np.arange(1, n + 1)[:, None] * 16 - np.arange(17)[None, :]]
        o = {k: v[::16] for k, v in o.items()}
        o["F_mesh_max"] = np.concatenate([[np.nan], win.max(axis=1)])
        o["F_mesh_min"] = np.concatenate([[np.nan], win.min(axis=1)])
        return o

    ref = outputs(ReducedTrain(TrainParams(), rtol=1e-12, atol=1e-12))
    full = outputs(CompleteTrain(TrainParams(), rtol=1e-12, atol=1e-12))
    np.testing.assert_allclose(r["time"], np.arange(n + 1) * tm, rtol=0, atol=1e-12 * tm)
    for k, (sc, c) in bounds.items():
        err = np.nanmax(np.abs(r[k] - ref[k])) / scale[sc]
        model = np.nanmax(np.abs(full[k] - ref[k])) / scale[sc]
        assert err <= c * tol, (k, err, c * tol)
        assert 100 * c * tol <= model, (k, c * tol, model)


def test_rollback_replays_bit_for_bit(open_fmu, fmu_path):
    path = fmu_path("FlexibleTrain")
    v = vrs(path)
    slave, _ = open_fmu(path)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    h = TM / 8
    for k in range(4):
        slave.doStep(k * h, h)
    s = slave.getFMUstate()
    out = [v[n] for n in ("u1", "v1", "w", "omega_load")]
    ref = []
    for k in range(4, 8):
        slave.doStep(k * h, h)
        ref.append(slave.getReal(out))
    slave.setFMUstate(s)
    again = []
    for k in range(4, 8):
        slave.doStep(k * h, h)
        again.append(slave.getReal(out))
    assert again == ref


def test_bad_geometry_fails_initialisation(open_fmu, fmu_path, backend):
    path = fmu_path("FlexibleTrain")
    v = vrs(path)
    slave, log = open_fmu(path)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    if backend == "native":
        # the shafts are reduced at build time: d_A is fixed, a set to another value is refused
        slave.setReal([v["d_A"]], [0.04])               # its start value: accepted
        with pytest.raises(FMICallException) as e:
            slave.setReal([v["d_A"]], [-0.01])
        assert e.value.status == 3
        assert log[-1][2].startswith("fmi2SetReal refused: parameter 'd_A' = -0.01: it is "
                                     "fixed at 0.04 in the native build of FlexibleTrain"), log
        slave.setReal([v["viscosity"]], [-1.0])        # a tunable one: checked at exit
        with pytest.raises(FMICallException):
            slave.exitInitializationMode()
        assert "parameter 'viscosity' = -1.0 Pa.s is invalid; valid range" in log[-1][2], log
        return
    slave.setReal([v["d_A"]], [-0.01])
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    assert any("'d_A'" in m and "valid range" in m for _, _, m in log), log


def _kernel_states(path, h, n):
    """The integrator's kernel state y after initialisation and after each of n steps of h,
    read from the serialized FMU state (both backends: GFMUSTAT, gearfmu.fmi.kernel_state;
    the work array from W_Y = 8 on, y first)."""
    from gearfmu.fmi import kernel_state
    from helpers import open_slave as _open

    s, md = _open(path)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    ys = []
    for k in range(n + 1):
        if k:
            s.doStep((k - 1) * h, h)
        st = s.getFMUstate()
        b = bytes(s.serializeFMUstate(st))
        s.freeFMUstate(st)
        ys.append(kernel_state.unpack(b).w[8:])
    s.terminate()
    s.freeInstance()
    return ys


def test_native_equals_pythonfmu(fmu_path, backend):
    """Native against pythonfmu at the start values and at another omega1_start and
    viscosity (both computed by the init kernel): both backends run the same kernels (the
    pythonfmu FMU compiles them in process, gearfmu.fmi.shell), with no libm transcendental
    (gearfmu.physics.fmath), so the kernel state after initialisation and after every step,
    and every output, are the same bits."""
    if backend != "native":
        pytest.skip("compares the two backends once")
    from helpers import trajectory_with as _trajectory_with
    ya = _kernel_states(fmu_path("FlexibleTrain"), TM / 8, 8)
    yb = _kernel_states(fmu_path("FlexibleTrain", "pythonfmu"), TM / 8, 8)
    assert len(ya) == len(yb) == 9
    assert all(np.array_equal(p, q) for p, q in zip(ya, yb))
    for start in ({}, {"omega1_start": 700.0, "viscosity": 0.008}):
        a = _trajectory_with(fmu_path("FlexibleTrain"), TM / 8, 8, start)
        b = _trajectory_with(fmu_path("FlexibleTrain", "pythonfmu"), TM / 8, 8, start)
        assert np.array_equal(a, b), start
