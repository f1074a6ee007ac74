"""Physics of the co-simulation (issue 4): the co-simulated drivetrain converges to the
monolithic (``mode = "direct"``) integration of the same system as the communication step
shrinks, at the order of the zero-order hold, and a discarded step is recovered by rollback.

Drivetrain where the coupling matters: Motor law 2 (linear DC characteristic,
``M = M_stall (1 - omega/omega_noload)``, ``omega_noload`` = 1671 rad/s as in fmus/Motor.py)
driving GearPair6, Load ``M20 + a omega^2`` with ``a > 0``; both torques depend on the speeds
the gear pair computes. In direct mode the two laws are TorqueLaws evaluated continuously
inside the integration, so the zero-order hold of the co-simulation (inputs constant over a
communication step) is the only difference. The gear's integrator tolerance is 1e-11 on both
sides, so its error (a different step sequence: the FMU stops at every communication point)
stays well below the coupling error at every step tested (at the default 1e-9 the u1 error
levels off near 1e-7 Cr below T_M/16).

Both sides start from the static equilibrium under the torques at the start speed: the
master propagates the gear's start speed to the motor and load during initialisation and the
FMU uses the torques it is handed; direct mode evaluates the TorqueLaws at that speed.
M_stall = 2 M10 (the Motor FMU's default), so the motor torque varies with the speed.
"""
import math

import numpy as np
import pytest

from gearfmu.physics.params import GearPairParams

P = GearPairParams()
CR = P.clearance
OM = 0.15 * P.omega0                       # omega1_start: Omega1 = 0.15
TM = 2 * math.pi / (P.n1 * OM)             # mesh period, 3.134e-4 s
M10 = P.M1.M0                              # nominal torques [N m]
M20 = P.M2.M0
COUPLED = dict(motor=f"{{ law = 2, M_stall = {2 * M10!r}, omega_noload = 1671.0 }}",
               load="{ M20 = 4.0, a = 1.0e-4 }", tol=1e-11)
CONSTANT = dict(motor=f"{{ law = 1, M0 = {M10!r} }}", load=f"{{ M20 = {M20!r}, a = 0.0 }}",
                tol=1e-9)
FRACTIONS = (4, 8, 16, 32)                 # communication steps T_M / n
PERIODS = 20


@pytest.fixture(scope="module")
def env(fmu_path, tmp_path_factory):
    """Built FMUs, a work directory, a stable unzip directory; the direct runner
    registered for the module (and the previous runner restored afterwards)."""
    fmus = {n: fmu_path(n) for n in ("GearPair6", "Motor", "Load")}
    yield {"fmus": fmus, "dir": tmp_path_factory.mktemp("cosim-physics")}


def _run(env, name, *, mode="cosim", step, stop, system=COUPLED, algorithm="gauss-seidel",
         record=("gear.omega1", "gear.u1"), gear_extra="", max_rejections=4, run_extra=""):
    from gearfmu.scenario.load import load_scenario
    from gearfmu.scenario.run import run_scenario

    f = env["fmus"]
    rec = "" if record is None else "record = [" + ", ".join(f'"{r}"' for r in record) + "]"
    text = f'''name = "{name}"
mode = "{mode}"
main = "gear"
connections = ["motor.M -> gear.M1", "gear.omega1 -> motor.omega",
               "load.M -> gear.M2", "gear.omega2 -> load.omega"]
[fmus.gear]
path = "{f['GearPair6'].as_posix()}"
parameters = {{ omega1_start = {OM!r}, rtol = {system['tol']!r}, atol = {system['tol']!r}{gear_extra} }}
[fmus.motor]
path = "{f['Motor'].as_posix()}"
parameters = {system['motor']}
[fmus.load]
path = "{f['Load'].as_posix()}"
parameters = {system['load']}
[run]
start = 0.0
stop = {stop!r}
step = {step!r}
algorithm = "{algorithm}"
max_rejections = {max_rejections}
{run_extra}
{rec}
'''
    d = env["dir"]
    path = d / f"{name}.toml"
    path.write_text(text)
    return run_scenario(load_scenario(path), d / name, progress=False, unzip_dir=d / "unzipped")


@pytest.fixture(scope="module")
def errors(env):
    """Max deviation from direct mode over the common grid points, per algorithm and step:
    ``{algorithm: (n x 2) array of (|d omega1| [rad/s], |d u1| / Cr)}``."""
    stop = PERIODS * TM
    ref = _run(env, "direct", mode="direct", step=TM / FRACTIONS[-1], stop=stop)
    out = {}
    for alg in ("gauss-seidel", "jacobi"):
        rows = []
        for n in FRACTIONS:
            r = _run(env, f"{alg}-{n}", step=TM / n, stop=stop, algorithm=alg)
            assert r.summary["rejections"] == 0
            idx = np.arange(len(r.time)) * (FRACTIONS[-1] // n)   # the common grid points
            assert len(r.time) == PERIODS * n + 1
            np.testing.assert_allclose(r.time, ref.time[idx], rtol=0, atol=1e-9 * TM)
            rows.append((np.max(np.abs(r["gear.omega1"] - ref["gear.omega1"][idx])),
                         np.max(np.abs(r["gear.u1"] - ref["gear.u1"][idx])) / CR))
        out[alg] = np.array(rows)
    # the motion is not trivial: omega1 spans 0.23 rad/s over the run (the torques do not
    # balance at the start speed), u1 runs from 0.20 to 0.27 Cr
    assert np.ptp(ref["gear.omega1"]) > 0.1
    return out


def _order(err):
    h = TM / np.array(FRACTIONS, dtype=float)
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_cosim_converges_to_direct_at_first_order(errors, algorithm):
    """Error of the co-simulation against direct mode at steps T_M/4, /8, /16, /32 over 20
    mesh periods (max over the common grid points), fitted as C h^p (least squares in log-log).

    Measured (2-core machine, 2026-12-13)::

        step                    T_M/4    T_M/8    T_M/16   T_M/32
        Gauss-Seidel omega1     2.22e-6  1.13e-6  5.66e-7  2.83e-7
                     u1 / Cr    4.67e-8  2.05e-8  1.04e-8  5.25e-9
        Jacobi       omega1     6.65e-6  3.36e-6  1.70e-6  8.48e-7
                     u1 / Cr    2.04e-7  7.70e-8  3.17e-8  1.55e-8

    (omega1 in rad/s.) Order 1 for both, as the zero-order hold gives (the input error over
    a step is O(h)); Jacobi's omega1 order approaches 1 from below on these steps.
    """
    e = errors[algorithm]
    for col, what in ((0, "omega1"), (1, "u1")):
        assert np.all(np.diff(e[:, col]) < 0), (what, e[:, col])      # shrinks at every halving
        p = _order(e[:, col])
        assert 0.8 <= p <= 1.25, (what, p, e[:, col])
        # the last halving alone is first order too (not yet at an error floor)
        assert 1.6 < e[-2, col] / e[-1, col] < 2.8, (what, e[:, col])
    # scale at T_M/32: small against the motion (0.23 rad/s speed change, u1 ~ 0.2-0.27 Cr)
    assert e[-1, 0] < 1e-6 and e[-1, 1] < 3e-7


def test_error_at_the_default_step_of_one_mesh_period(env):
    """The default communication step is the mesh period T_M (scenarios/nominal.toml): the
    gear FMU resolves the mesh dynamics inside its step, and the speed-dependent torques are
    held over one mesh period. Against direct mode over 20 mesh periods, Gauss-Seidel:
    measured |d omega1| = 8.9e-6 rad/s (1.4e-8 of omega1) and |d u1| = 1.2e-6 Cr at T_M,
    4.4e-6 rad/s and 1.4e-7 Cr at T_M/2. Not yet the first-order regime of the test above
    (holding the torques over exactly one mesh period samples the speed ripple at one mesh
    phase), but four orders of magnitude below the motion (0.23 rad/s, u1 0.2-0.27 Cr)."""
    stop = PERIODS * TM
    ref = _run(env, "direct-default", mode="direct", step=TM / 2, stop=stop)
    for n, (dw, du) in ((1, (2e-5, 3e-6)), (2, (1e-5, 5e-7))):
        r = _run(env, f"default-{n}", step=TM / n, stop=stop)
        idx = np.arange(len(r.time)) * (2 // n)
        np.testing.assert_allclose(r.time, ref.time[idx], rtol=0, atol=1e-9 * TM)
        assert np.max(np.abs(r["gear.omega1"] - ref["gear.omega1"][idx])) < dw, n
        assert np.max(np.abs(r["gear.u1"] - ref["gear.u1"][idx])) / CR < du, n


def test_gauss_seidel_error_is_smaller_than_jacobi(errors):
    """Gauss-Seidel feeds the newest outputs forward (the motor and load step after the gear
    and give it the torques of the new speeds); Jacobi's torques lag one more step. Measured
    ratio Jacobi / Gauss-Seidel: 3.0 (omega1), 3.0-4.4 (u1)."""
    ratio = errors["jacobi"] / errors["gauss-seidel"]
    assert np.all(ratio > 1.5), ratio


def test_rollback_recovers_from_discarded_first_step(env):
    """Nominal drivetrain (constant torques, as scenarios/nominal.toml) with GearPair6's
    ``max_steps = 100`` (the smallest allowed) and a communication step of 10 T_M: the first
    step from the static state needs about 102 internal DOP853 steps, so the FMU discards it
    (fmi2Discard); the master rolls all three FMUs back and redoes it as two steps of 5 T_M;
    the later steps need 81-88 and pass. Against a run at 5 T_M from the start: identical
    (bit for bit) at t = 10 T_M, and afterwards equal to integration accuracy (constant
    torques: the zero-order hold is exact; the runs only stop the integrator at other points).
    Without rollback (``max_rejections = 0``) the same run fails on the first step."""
    from gearfmu.cosim import StepRejectedError

    H = 10 * TM
    kw = dict(stop=4 * H, system=CONSTANT, record=None, gear_extra=", max_steps = 100")
    a = _run(env, "rollback", step=H, **kw)
    b = _run(env, "reference", step=H / 2, **kw)
    sa, sb = a.summary, b.summary
    assert (sa["steps"], sa["substeps"], sa["rejections"]) == (4, 5, 1)
    assert (sb["steps"], sb["substeps"], sb["rejections"]) == (8, 8, 0)
    assert np.array_equal(a.time, b.time[::2])
    # every output of the gear (14 ports, 3 step statistics, 13 section) and its 2 inputs
    assert len(a.names) == 32
    for name in a.names:
        assert a[name][1] == b[name][2], name        # t = H: the same two sub-steps
    for name in ("gear.u1", "gear.v1", "gear.u2", "gear.v2", "gear.w"):
        np.testing.assert_allclose(a[name], b[name][::2], rtol=0, atol=1e-8 * CR, err_msg=name)
    np.testing.assert_allclose(a["gear.omega1"], b["gear.omega1"][::2], rtol=0,
                               atol=1e-10 * P.omega0)     # kernel unit of phi1': omega0

    with pytest.raises(StepRejectedError) as ei:
        _run(env, "no-rollback", step=H, max_rejections=0, **kw)
    assert ei.value.component == "gear" and ei.value.time == 0.0


def test_direct_mode_records_the_points_the_cosimulation_records(env):
    """record_every = 3 with a transient of 4 steps: the co-simulation's recorder keeps the
    grid points k % 3 == 0 from the transient on (k = 6, 9, ...), and direct mode the same
    ones, with the same step-statistics and section columns (constant torques: equal to
    integration accuracy)."""
    kw = dict(step=TM, stop=40 * TM, system=CONSTANT, record=None,
              run_extra=f"transient = {4 * TM!r}\nrecord_every = 3")
    a = _run(env, "every-cosim", **kw)
    b = _run(env, "every-direct", mode="direct", **kw)
    np.testing.assert_allclose(a.time, np.arange(6, 41, 3) * TM, rtol=0, atol=1e-12 * TM)
    np.testing.assert_allclose(b.time, a.time, rtol=0, atol=1e-12 * TM)
    assert set(a.names) == set(b.names)
    F = P.M1.M0 / P.R1
    for name in ("gear.u1", "gear.v1", "gear.u1_section", "gear.v1_section_prev"):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-6 * CR, err_msg=name)
    for name in ("gear.F_mesh_max", "gear.F_mesh_min"):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=2e-3 * F, err_msg=name)
    np.testing.assert_array_equal(a["gear.n_section"], b["gear.n_section"])


def test_direct_mode_section_survives_more_crossings_than_planned(env, monkeypatch):
    """Direct mode plans room for 1.5 section crossings per mesh period at the start speed;
    a run whose speed rises beyond that (a run-up) has more. With the room cut to 0.2 per
    period (monkeypatched) the crossings of a steady run overflow it: the count must still
    follow the mesh angle, n_section = floor(n1 phi1 / 2 pi), to the end, and the crossings
    must equal those of a run with room enough."""
    import gearfmu.scenario.direct as direct_mod

    kw = dict(mode="direct", step=TM, stop=600 * TM, system=CONSTANT,
              record=("gear.phi1", "gear.n_section", "gear.t_section", "gear.u1_section"))
    ref = _run(env, "room-direct", **kw)
    monkeypatch.setattr(direct_mod, "_SECTION_ROOM", 0.2)
    r = _run(env, "overflow-direct", **kw)
    n = r["gear.n_section"]
    assert n[-1] > 0.2 * 600 + 100
    np.testing.assert_array_equal(n, np.floor(P.n1 * r["gear.phi1"] / (2 * math.pi)))
    for name in ("gear.n_section", "gear.t_section", "gear.u1_section"):
        np.testing.assert_array_equal(r[name], ref[name])
