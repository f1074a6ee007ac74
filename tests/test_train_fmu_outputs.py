"""FlexibleTrain FMU outputs that do not depend on the communication step (GearPair6's, see
tests/test_fmu_step_outputs.py): the Poincare section on the pinion's mesh angle
(n_section, t_section, *_section, *_section_prev) and the mesh-force extremes over each step
(F_mesh_max, F_mesh_min, contact_loss), on both backends; the co-simulation of the flexible
train at one step per mesh period; the shipped speed sweep.

Exactness against independent routes (same kernels):
* the section count is the number of times n1 phi1 has passed a multiple of 2 pi:
  ``n_section == floor(n1 phi1 / 2 pi)`` at every communication point (phi1, the train's
  rigid rotation coordinate, from its own output), at a step of 0.7 T_M that is
  incommensurate with the mesh period;
* the crossings equal the event crossings of one direct ``ReducedTrain.simulate`` with
  ``mesh_section_event`` (one integration instead of one per step): to the integrator
  tolerance (rtol = atol = 1e-9 set in both, the FMU's default being 1e-7, docs/fmus.md;
  both integrate with Radau IIA, the FMU stopping at every
  communication point, the direct run not; measured 3e-12 T_M, 2e-10 Cr, 3e-13 of omega1
  over 40 mesh periods; with DOP853 in the FMU before issue 27: 2e-13 T_M, 5e-13 Cr);
* F_mesh_max / F_mesh_min at a step of T_M with mesh_samples = 16 (rtol = atol = 1e-9;
  samples at t + j T_M/16
  from the collocation polynomials of the Radau IIA steps) equal the extremes of F_mesh read
  at the ends of a run at step T_M/16 (the same instants, reached as step ends) to the
  interpolation error, O(h^4) in the integrator step h (the degree-3 polynomial): GearPair6's
  1.8e-4 of the static force on steps of T_M/13 scales to ~3e-7 on the train's ~T_M/67
  (measured 6e-8; 1.1e-8 with DOP853's cubic Hermite interpolants on ~T_M/240 before);
* the two backends give the same bits (they run the same kernels, gearfmu.fmi.shell).

Direct mode (``mode = "direct"``: one ReducedTrain integration of the same drivetrain) gives
the FMU's columns; with constant torques (the zero-order hold exact) equal to the
integrator tolerance. The co-simulations here set rtol = atol = 1e-9 (their bounds and
measurements are at that tolerance; the coupling error must dominate the integrator's).

Validation of the co-simulation (Motor law 2 + FlexibleTrain + Load M20 + a omega^2, both
torques depending on the speeds the train computes): the zero-order hold makes the coupling
error first order in the step h, e(h) ~ C h, against direct mode (the laws evaluated inside
the integration): e(T_M) / e(T_M/16) = 16, e(T_M/16) / e(T_M/32) = 2; and the difference of
the runs at T_M and T_M/16, C (1 - 1/16) T_M, is 30 times that of the runs at T_M/16 and
T_M/32, C (1/16 - 1/32) T_M.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from gearfmu.models.train import ReducedTrain, TrainParams

TP = TrainParams()
P = TP.gear
CR = P.clearance
OMEGA1 = 0.15 * P.omega0          # the FMU's default start speed
TM = 2 * math.pi / (P.n1 * OMEGA1)
F_STATIC = P.M1.M0 / P.R1                    # static tooth load at the nominal torque [N]
SECTION = ["phi1", "n_section", "t_section", "u1_section", "v1_section", "u2_section",
           "v2_section", "omega1_section", "t_section_prev", "u1_section_prev"]
PERIODS = 40


@pytest.fixture
def fmu_path(fmu_path, backend):
    """The session's FMU builder bound to this test's backend."""
    return lambda name, other=None: fmu_path(name, other or backend)


#: the tolerance the comparisons with direct runs are made at (the FMU's default is 1e-7)
TIGHT = {"rtol": 1e-9, "atol": 1e-9}


def _run(fmu_path, step, stop, output, **start):
    return simulate_fmu(str(fmu_path("FlexibleTrain")), stop_time=stop, output_interval=step,
                        output=output, start_values=start)


def test_section_count_follows_the_mesh_angle(fmu_path):
    r = _run(fmu_path, 0.7 * TM, PERIODS * TM, ["phi1", "n_section"])
    n = r["n_section"]
    assert n[-1] >= PERIODS - 1                             # about one crossing per T_M
    np.testing.assert_array_equal(n, np.floor(P.n1 * r["phi1"] / (2 * math.pi)))


def test_section_crossings_equal_direct_event_crossings(fmu_path):
    r = _run(fmu_path, 0.7 * TM, PERIODS * TM, SECTION, **TIGHT)
    n = np.rint(r["n_section"]).astype(int)
    new = np.flatnonzero(np.diff(n) == 1) + 1               # points that carry a new crossing
    assert np.all(np.diff(n) <= 1) and len(new) == n[-1]    # step < T_M: none missed
    m = ReducedTrain(TP)
    s = m.simulate(m.static_state(OMEGA1), (0, PERIODS * TM), n_out=2,
                   event=m.mesh_section_event())
    k = n[new] - 1                                          # index of each crossing
    assert len(s.t_events) >= n[-1]
    te, xe = s.t_events[k], s.x_events[k]
    o = m.outputs(te, xe)
    assert np.abs(r["t_section"][new] - te).max() < 1e-8 * TM
    for name in ("u1", "v1", "u2", "v2"):
        assert np.abs(r[f"{name}_section"][new] - o[name]).max() < 1e-7 * CR, name
    omega1 = xe[:, m.n_q + m.j]                             # phi1' of the SI state
    assert np.abs(r["omega1_section"][new] - omega1).max() < 1e-8 * OMEGA1
    # the previous crossing is the one before (at the first: the start)
    prev = np.concatenate([[0.0], te[:-1]])
    assert np.abs(r["t_section_prev"][new] - prev).max() < 1e-8 * TM
    assert np.abs(r["u1_section_prev"][new][1:] - o["u1"][:-1]).max() < 1e-7 * CR
    # the crossings are one mesh period apart (measured speed ripple 1.3e-4)
    assert np.diff(te) == pytest.approx(TM, rel=1e-3)


def test_mesh_force_extremes_over_a_step_equal_fine_step_samples(fmu_path):
    coarse = _run(fmu_path, TM, PERIODS * TM, ["F_mesh", "F_mesh_max", "F_mesh_min",
                                               "contact_loss"], mesh_samples=16, **TIGHT)
    fine = _run(fmu_path, TM / 16, PERIODS * TM, ["F_mesh"], **TIGHT)
    assert len(fine["time"]) == 16 * PERIODS + 1 and len(coarse["time"]) == PERIODS + 1
    F = fine["F_mesh"]
    windows = np.stack([F[16 * (k - 1):16 * k + 1] for k in range(1, PERIODS + 1)])
    tol = 1e-6 * F_STATIC                  # interpolant inside the step (docstring)
    np.testing.assert_allclose(coarse["F_mesh_max"][1:], windows.max(axis=1), rtol=0, atol=tol)
    np.testing.assert_allclose(coarse["F_mesh_min"][1:], windows.min(axis=1), rtol=0, atol=tol)
    # the end of each step is an integrator step end, not interpolated (measured 6e-10)
    np.testing.assert_allclose(coarse["F_mesh"][1:], windows[:, -1], rtol=0,
                               atol=1e-8 * F_STATIC)
    # the teeth separate for part of every mesh period here (tooth rattle)
    loss = np.mean(windows <= 0.0, axis=1)
    assert 0.0 < loss.min() < loss.max() < 1.0              # measured: 0.18 .. 0.47
    np.testing.assert_allclose(coarse["contact_loss"][1:], loss, rtol=0, atol=1e-12)
    # the extremes are not the end samples: a step of T_M sees the force at one mesh phase
    assert np.max(coarse["F_mesh_max"] - coarse["F_mesh"]) > 1.0 * F_STATIC   # measured 5.5


def test_native_equals_pythonfmu_at_one_step_per_mesh_period(fmu_path, backend):
    """Every output (the new ones included) of 12 steps of T_M, native against pythonfmu:
    the same bits (both backends run the same kernels: the pythonfmu FMU compiles them in
    process, gearfmu.fmi.shell)."""
    if backend != "native":
        pytest.skip("compares the two backends once")
    from helpers import trajectory_with as _trajectory_with
    a = _trajectory_with(fmu_path("FlexibleTrain"), TM, 12, {})
    b = _trajectory_with(fmu_path("FlexibleTrain", "pythonfmu"), TM, 12, {})
    assert a.shape == b.shape
    assert a[-1, -1] == b[-1, -1] >= 11                    # n_section: the only Integer output
    assert np.array_equal(a, b)


# ---------------------------------------------------------------- co-simulation
COUPLED_MOTOR = f"{{ law = 2, M_stall = {2 * P.M1.M0!r}, omega_noload = 1671.0 }}"
COUPLED_LOAD = "{ M20 = 4.0, a = 1.0e-4 }"
COSIM_PERIODS = 20


def _cosim(fmu_path, tmp, name, frac, motor=COUPLED_MOTOR, load=COUPLED_LOAD, mode="cosim",
           record=True):
    from gearfmu.scenario.load import load_scenario
    from gearfmu.scenario.run import run_scenario

    f = {n: fmu_path(n, "native").as_posix() for n in ("FlexibleTrain", "Motor", "Load")}
    rec = ('record = ["train.omega1", "train.u1", "train.v1", "train.n_section", '
           '"train.t_section", "train.u1_section"]') if record else ""
    text = f'''name = "{name}"
mode = "{mode}"
main = "train"
connections = ["motor.M -> train.M1", "train.omega_motor -> motor.omega",
               "load.M -> train.M2", "train.omega_load -> load.omega"]
[fmus.train]
path = "{f['FlexibleTrain']}"
parameters = {{ omega1_start = {OMEGA1!r}, rtol = 1e-9, atol = 1e-9 }}
[fmus.motor]
path = "{f['Motor']}"
parameters = {motor}
[fmus.load]
path = "{f['Load']}"
parameters = {load}
[run]
stop = {COSIM_PERIODS * TM!r}
step = {TM / frac!r}
{rec}
'''
    path = tmp / f"{name}.toml"
    path.write_text(text)
    return run_scenario(load_scenario(path), tmp / name, progress=False, unzip_dir=tmp / "unzipped")


def test_cosim_at_one_step_per_mesh_period_against_T_M_over_16(fmu_path, backend, tmp_path):
    """Motor law 2 (M = M_stall (1 - omega/omega_noload), M_stall = 2 M10) + FlexibleTrain +
    Load (M20 = 4 N m, a = 1e-4 N m s^2): the torques do not balance at the start speed and
    the train accelerates (omega1 spans 0.30 rad/s over 20 mesh periods). At the points
    every T_M, difference of the runs at T_M and at T_M/16 (d1) and of the runs at T_M/16
    and T_M/32 (d2), and error e of each against direct mode (at T_M/32: the same points).
    Measured (2026-12-17, native FMUs, rtol = atol = 1e-9)::

                      d1 (T_M - T_M/16)   d2 (T_M/16 - T_M/32)   d1 / d2
        omega1        2.06e-6 rad/s       6.7e-8 rad/s           31
        u1 / Cr       5.8e-7              1.6e-8                 36

                      e(T_M)       e(T_M/4)    e(T_M/16)   e(T_M/32)
        omega1        2.18e-6      5.3e-7      1.35e-7     6.8e-8  rad/s
        u1 / Cr       6.1e-7       1.3e-7      3.2e-8      1.6e-8

    First order (e ~ C h, the zero-order hold's input error over a step): d1 / d2 = 30,
    asserted between 20 and 50; e(T_M) / e(T_M/16) = 16, asserted between 10 and 25, and
    e(T_M/16) / e(T_M/32) = 2, between 1.6 and 2.8 (tests/test_cosim_physics.py's bound for a
    halving). The integrator's own error (1e-9) is below: the last halving is still first
    order. The section (located inside the FMU's steps) is the same at both steps to the
    coupling error."""
    if backend != "native":
        pytest.skip("the co-simulation is backend-independent (compared once, native)")
    runs = {n: _cosim(fmu_path, tmp_path, f"coupled-{n}", n) for n in (1, 16, 32)}
    ref = _cosim(fmu_path, tmp_path, "coupled-direct", 32, mode="direct")
    assert np.ptp(ref["train.omega1"]) > 0.2               # the motion is not trivial
    for name, scale, bound in (("omega1", 1.0, 5e-6), ("u1", CR, 2e-6)):
        e = {}
        for n, r in runs.items():
            i = np.arange(len(r.time)) * (32 // n)
            np.testing.assert_allclose(r.time, ref.time[i], rtol=0, atol=1e-9 * TM)
            e[n] = np.max(np.abs(r[f"train.{name}"] - ref[f"train.{name}"][i])) / scale
        assert 10 < e[1] / e[16] < 25 and 1.6 < e[16] / e[32] < 2.8, (name, e)
        assert e[1] < bound, (name, e)

    def diff(a, b, name):
        ra, rb = runs[a], runs[b]
        ia = np.arange(0, len(ra.time), a)                  # the points every T_M
        ib = np.arange(0, len(rb.time), b)
        np.testing.assert_allclose(ra.time[ia], rb.time[ib], rtol=0, atol=1e-9 * TM)
        return np.max(np.abs(ra[f"train.{name}"][ia] - rb[f"train.{name}"][ib]))

    for name, scale, bound in (("omega1", 1.0, 5e-6), ("u1", CR, 2e-6)):
        d1, d2 = diff(1, 16, name) / scale, diff(16, 32, name) / scale
        assert 20 < d1 / d2 < 50, (name, d1, d2)
        assert d1 < bound, (name, d1)                       # 1e-5 of the speed change
    # the section is the FMU's: the same crossings at both steps
    a, b = runs[1], runs[16]
    np.testing.assert_array_equal(a["train.n_section"], b["train.n_section"][::16])
    assert a["train.n_section"][-1] >= COSIM_PERIODS - 1
    np.testing.assert_allclose(a["train.t_section"], b["train.t_section"][::16], rtol=0,
                               atol=1e-6 * TM)
    np.testing.assert_allclose(a["train.u1_section"], b["train.u1_section"][::16], rtol=0,
                               atol=2e-6 * CR)


def test_flexible_train_scenario_steps_once_per_mesh_period():
    """scenarios/flexible-train.toml's communication step is the mesh period at its start
    speed (it was T_M/16 before the FMU had its section and extreme outputs)."""
    import tomllib
    from pathlib import Path
    doc = tomllib.loads((Path(__file__).resolve().parents[1] / "scenarios"
                         / "flexible-train.toml").read_text())
    om = doc["fmus"]["train"]["parameters"]["omega1_start"]
    assert doc["run"]["step"] == pytest.approx(2 * math.pi / (P.n1 * om), rel=1e-12)
    assert {"poincare", "mesh_force"} <= set(doc["analyses"])


# ---------------------------------------------------------------- the speed sweep
def test_flexible_train_speed_sweep(fmu_path, backend, tmp_path):
    """scenarios/flexible-train-sweep.toml (6 speeds, Omega1 = 0.05 .. 0.15, each started
    afresh; run in this process here, on dask by `gearfmu run`): every point completes;
    the balanced constant torques keep the speed (mean omega1 = the swept start speed to
    1e-4: the whirl's speed ripple); the FMU's section gives one point per mesh period at
    the point's own speed, 60 T_M(0.15) x value / omega1(0.15) (+-1 at the window's ends);
    the pinion journal's orbit grows with the speed (measured max eccentricity 0.10 at
    0.05 to 0.79 at 0.15: the train is above its whirl onset at the nominal torque, as
    scenarios/flexible-train.toml says) and at 0.15 the section points spread over more
    than half a clearance (not a period-1 orbit)."""
    if backend != "native":
        pytest.skip("the sweep runs once, on the native FMUs")
    from pathlib import Path
    from gearfmu.scenario.load import load_scenario
    from gearfmu.scenario.sweep import run_scenario_sweep

    for name in ("FlexibleTrain", "Motor", "Load"):
        d = fmu_path(name).parent
    sc = load_scenario(Path(__file__).resolve().parents[1] / "scenarios"
                       / "flexible-train-sweep.toml", fmu_dir=d)
    base = sc.fmus["train"].parameters["omega1_start"]
    assert sc.sweep.parameter == "train.omega1_start" and len(sc.sweep.values) == 6
    res = run_scenario_sweep(sc, tmp_path / "out", scheduler="synchronous", progress=False,
                             fmu_dir=d)
    assert res.complete and res.n_failed == 0
    recs = sorted(res.records, key=lambda r: r.value)
    assert len(recs) == 6
    eps = []
    for r in recs:
        assert r.result["mean_omega1"] == pytest.approx(r.value, rel=1e-4)
        assert abs(len(r.points) - sc.sweep.points * r.value / base) <= 1, r.value
        eps.append(r.result["max_eccentricity1"])
    assert np.all(np.diff(eps) > 0) and eps[0] < 0.2 and eps[-1] > 0.5, eps
    assert np.ptp(recs[-1].points[:, 1]) > 0.5


def test_direct_mode_gives_the_fmu_columns(fmu_path, backend, tmp_path):
    """Constant torques (scenarios/flexible-train.toml's system, the zero-order hold exact)
    at T_M over 20 mesh periods, every column the FMU records: direct mode has the same
    names, the same section count, and equals the co-simulation to the integrator tolerance
    (rtol = atol = 1e-9; as tests/test_fmu_train.py: 1e-7 Cr for the displacements; measured
    2e-12 of the largest v1, 1e-14 of the speeds, 1.5e-9 of the largest F_mesh_max). The
    journal forces, which the stiff train amplifies (1e-4 of the largest Fb2x), are held to
    their bound in tests/test_peers.py."""
    if backend != "native":
        pytest.skip("direct mode runs no FMU")
    motor = f"{{ law = 1, M0 = {P.M1.M0!r} }}"
    load = f"{{ M20 = {P.M2.M0!r}, a = 0.0 }}"
    a = _cosim(fmu_path, tmp_path, "const-cosim", 1, motor, load, record=False)
    b = _cosim(fmu_path, tmp_path, "const-direct", 1, motor, load, mode="direct", record=False)
    # 30 outputs, the 2 x 26 coordinates q[k], q_dot[k], M1, M2
    assert set(a.names) == set(b.names) and len(a.names) == 32 + 52
    np.testing.assert_allclose(a.time, b.time, rtol=0, atol=1e-12 * TM)
    np.testing.assert_array_equal(a["train.n_section"], b["train.n_section"])
    assert a["train.n_section"][-1] >= COSIM_PERIODS - 1
    for q in ("u1", "v1", "u2", "v2", "w"):
        for name in (f"train.{q}", f"train.{q}_section", f"train.{q}_section_prev"):
            if name in a.names:
                np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-7 * CR,
                                           err_msg=name)
    # the coordinates q_k = w_k (l_k z_k + r_k phi1): the displacements' bound, plus the
    # rigid rotation's share r_k w_k of phi1's error (atol 1e-9 rad, absolute) and of
    # omega1's (its bound above) for the rates, the rest of the rates 1e-7 Cr omega0
    m = ReducedTrain(TP)
    rw = np.abs(m.Q[:, m.j]) * np.concatenate([m.A.coord_weight, m.C.coord_weight])
    for k in range(m.n_q):
        name = f"train.q[{k + 1}]"
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-7 * CR + rw[k] * 1e-9,
                                   err_msg=name)
        name = f"train.q_dot[{k + 1}]"
        np.testing.assert_allclose(a[name], b[name], rtol=0, err_msg=name,
                                   atol=1e-7 * CR * P.omega0 + rw[k] * 1e-8 * OMEGA1)
    for name in ("train.omega1", "train.omega_motor", "train.omega1_section"):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-8 * OMEGA1, err_msg=name)
    for name in ("train.t_section", "train.t_section_prev"):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-8 * TM, err_msg=name)
    for name in ("train.F_mesh", "train.F_mesh_max", "train.F_mesh_min"):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-6 * F_STATIC, err_msg=name)
    np.testing.assert_allclose(a["train.contact_loss"], b["train.contact_loss"], rtol=0,
                               atol=1e-12)
