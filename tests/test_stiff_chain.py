"""The stiff two-stage drivetrain (issue 24, part 3; docs/coupling.md "The stiff two-stage
chain"): the reducer of ``scenarios/two-stage.toml`` with its shaft 100 times stiffer
(k_t = 2.49e7 N m/rad, c_t 10 times larger: the same 2 % damping ratio), co-simulated as
five native FMUs, against the monolithic chain (:meth:`Chain.simulate`, DOP853 at 1e-11).

The torsional mode of the shaft is then at omega_t = 1.48e5 rad/s (period 42 us), and the
communication step T_M of stage 1 (0.965 ms, one mesh period) is 23 of its periods:
omega_t T_M = 143. The chain starts at its static equilibrium, which the mesh-stiffness
ripple leaves at once: the start rings the torsional mode (decay time 1 / (zeta omega_t) =
0.34 ms). Errors are the largest deviation of the shaft torque and of both mesh forces at
the communication points, over their dynamic range (peak to peak) in the reference,
* "after the start": over [4 T_M, 8 T_M] (the ringing of the start decayed by e^-11),
* "whole run": over [0, 8 T_M], which includes that ringing.

Measured (docs/coupling.md has the table and the orders):
* explicit zero-order hold is unstable (stage 2 discards its step: journal contact) at
  every step from T_M to T_M/512 (Gauss-Seidel; Jacobi from T_M/128 to T_M/2048), and at
  T_M/1024 (Gauss-Seidel) 1.1e3 times the shaft torque's range off: no order;
* explicit, inputs from the FMUs' output derivatives (first order, input derivatives set):
  stable from T_M/256; whole-run orders 1.87 / 1.63 (torque, T_M/256 -> /512 -> /1024);
* iterated (IQN-ILS, Jacobi, inputs along the line from the step start to the iterate):
  diverges at T_M (a stage FMU discards); while the stages held the line's mean it
  reached 1 % after the start at T_M/32 (0.80 %, 6.9 iterations per step, order 2.03);
  with the interpolating stages it is 329 times the range off there;
* explicit polynomial extrapolation (order 1): stable from T_M/512 (T_M/256: 30 % off),
  whole-run order 2.06 (T_M/512 -> /1024);
* iterated with the values *and slopes* at the step end as unknowns (``iterate_slopes``,
  Gauss-Seidel iteration: stages, then the shaft with their new values; IQN-ILS on the
  shaft torque only): runs at T_M but 49 % off (out of reach of any input that is a line
  over the step: the torque has its mesh-frequency content inside one step, see
  ``test_the_shaft_torque_is_no_line_over_T_M``); 1 % after the start first at T_M/16
  (0.66 %, 4.5 iterations per step: the issue's <= 5), orders 3.1 (torque), 5.9, 5.0 (mesh
  forces) from T_M/8 to T_M/16, then the iteration tolerance's floor (2e-4 to 6e-4 from
  T_M/32 on);
* step control with that iteration reaches 1 % over the whole run (start ringing
  included) with 18 530 doStep calls; no fixed step of any scheme does with fewer than
  40 960 (explicit, derivatives, T_M/1024: 1.23 %).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from gearfmu.cosim.errors import CouplingError, StepRejectedError
from gearfmu.models.chain import Chain, ShaftParams
from gearfmu.scenario.chain import chain_toml, two_stage_reducer

#: iterated, unknowns the values and slopes of the step end (docs/coupling.md "The stiff
#: two-stage chain"): the Gauss-Seidel iteration leaves the shaft torque (and the constant
#: motor and load torques) as the only unknowns; the first update of a step is a small probe
#: (relaxation 1e-4: the loop gain through the stiff shaft is about (omega_t h)^2 / 6 =
#: 3400 at T_M), then IQN-ILS's secants; tolerance 1e-6 (of |T| ~ 90 N m: 1e-4 N m)
SLOPES = dict(coupling="iterative", iterate_slopes=True, iteration_order="gauss-seidel",
              extrapolation="derivative", relaxation=1e-4, coupling_tolerance=1e-6,
              max_iterations=50, max_rejections=0)
RECORD = ["shaft1.T", "stage1.F_mesh", "stage2.F_mesh"]
REF = {"shaft1.T": "shaft1.T", "stage1.F_mesh": "1.F_mesh", "stage2.F_mesh": "2.F_mesh"}
#: the FMUs' and the reference's integration tolerance: the coupling error of the angles is
#: multiplied by k_t = 2.49e7 N m/rad; at the GearPair6 default 1e-9 the FMUs' own error in
#: phi would already be a few tenths of a percent of the shaft torque's range
TOL = 1e-11
#: the iteration's tolerance (relative to |phi| ~ 5 rad: 5e-10 rad, 0.01 N m of torque)
ITERATED = dict(coupling="iterative", coupling_tolerance=1e-10, max_iterations=50,
                on_no_convergence="halve")
MESH_PERIODS = 8.0
AFTER_START = 4.0      # mesh periods


def stiff_chain():
    """The reducer of scenarios/two-stage.toml with k_t x 100 and c_t x 10 (c_t = 2 zeta
    sqrt(k_t J_ref), eq. 3 of docs/drivetrain.md: the same zeta = 0.02)."""
    stages, (shaft,), omega1 = two_stage_reducer()
    return stages, [ShaftParams(100.0 * shaft.k_t, 10.0 * shaft.c_t)], omega1


def stiff_runner(fmu_dir, tmp):
    """``run(steps_per_mesh, mesh_periods, **MasterOptions fields)`` of the stiff chain made
    of the native FMUs in `fmu_dir` (GearPair6, Shaft, Motor, Load), scenarios written to
    `tmp`; ``run.T_M`` the mesh period of stage 1 (also used by bench/bench_coupling.py)."""
    import time

    from gearfmu.scenario.core import load_scenario

    stages, shafts, om = stiff_chain()
    T_M = 2 * math.pi / (stages[0].n1 * om)
    ch = Chain(stages, shafts, rtol=TOL, atol=TOL)
    start = ch.start(om)

    def run(steps_per_mesh, mesh_periods=MESH_PERIODS, **options):
        """Errors after the start and over the whole run (per RECORD name), the mean
        iterations per step (recorded by the master), the doStep calls of all FMUs, the
        wall time of the run (FMU instantiation included)."""
        text = chain_toml(stages, shafts, om, name="stiff", description="stiff shaft",
                          mesh_periods=mesh_periods, steps_per_mesh=steps_per_mesh,
                          transient_fraction=0.0, fmu_dir=str(fmu_dir), analyses=(),
                          record=RECORD)
        for k in (1, 2):
            head = f"[fmus.stage{k}.parameters]\n"
            text = text.replace(head, f"{head}rtol = {TOL!r}\natol = {TOL!r}\n")
        path = tmp / f"s{steps_per_mesh}.toml"
        path.write_text(text)
        t0 = time.perf_counter()
        with load_scenario(path).system(**options) as s:
            rec = s.recorder(RECORD)
            s.run()
            r = rec.recording()
            calls = sum(v["do_step_calls"] for v in s.timing().values())
        wall = time.perf_counter() - t0
        sol = ch.simulate(start.x0, (0.0, r.time[-1]), t_eval=r.time)
        out = ch.outputs(sol.t, sol.x)
        late = r.time >= AFTER_START * T_M * (1 - 1e-12)
        after, whole = {}, {}
        for n in RECORD:
            d = np.abs(r[n] - out[REF[n]])
            whole[n] = np.max(d) / np.ptp(out[REF[n]])
            if late.any():
                after[n] = np.max(d[late]) / np.ptp(out[REF[n]][late])
        return dict(after=after, whole=whole, iterations=float(np.mean(r.iterations[1:])),
                    calls=calls, steps=len(r.time) - 1, wall=wall)

    run.T_M = T_M
    return run


@pytest.fixture(scope="module")
def stiff(fmu_path, tmp_path_factory):
    fmu_dir = fmu_path("GearPair6").parent
    for name in ("Shaft", "Motor", "Load"):
        fmu_path(name)
    return stiff_runner(fmu_dir, tmp_path_factory.mktemp("stiff"))


def _fails(stiff, steps_per_mesh, limit, mesh_periods=4.0, **options):
    """True if the run stops (a stage FMU discards a step it cannot integrate, or the
    coupling iteration does not converge) or its whole-run error of the shaft torque exceeds
    `limit` times its range."""
    try:
        res = stiff(steps_per_mesh, mesh_periods, **options)
    except (StepRejectedError, CouplingError):
        return True
    return res["whole"]["shaft1.T"] > limit


@pytest.mark.slow
def test_explicit_hold_fails_on_the_stiff_shaft(stiff):
    # Zero-order hold across a massless stiff shaft: Gauss-Seidel feeds the shaft the new
    # angle of stage 1 with the old one of stage 2, a torque offset k_t omega h (2e3 N m at
    # T_M/1024 against a range of 38.5 N m), and the held torque's one-step delay is a
    # negative damping of the torsional mode larger than its 2 %: measured, stage 2 discards
    # (journal contact) within 2 T_M at T_M and T_M/256 (and at every step down to T_M/512;
    # at T_M/1024 it runs, 1.1e3 times the range off)
    for steps_per_mesh in (1, 256):
        assert _fails(stiff, steps_per_mesh, 0.10), steps_per_mesh


@pytest.mark.slow
def test_iterated_coupling_misses_one_percent_at_T_M(stiff):
    # The line from the step start's values to the iterate (Jacobi) at T_M (omega_t h =
    # 143): the converged step leaves the relative speed of the shaft's ends free (measured
    # 0.25 rad/s after the first step: k_t h times that is 6e3 N m in the next), a stage FMU
    # discards within 2 T_M
    assert _fails(stiff, 1, 0.01, mesh_periods=2.0, **ITERATED)


def test_the_shaft_torque_is_no_line_over_T_M():
    # Why 1 % at T_M is out of reach of any coupling whose inputs are lines over the step
    # (FMI input derivatives of order 1): the reference shaft torque after the start has
    # components at 1.0 and 1.25 / T_M (the stage-1 mesh frequency; amplitudes 5.4 and
    # 7.3 N m, range 33.8 N m), a full period inside each step. Its piecewise-linear
    # interpolation through the communication points is off by 66 % of its range at T_M and
    # 1.4 % at T_M/16 (measured, 512 points per T_M), matching the coupled errors (49 % at
    # T_M, 0.66 % at T_M/16 with iterate_slopes)
    stages, shafts, om = stiff_chain()
    T_M = 2 * math.pi / (stages[0].n1 * om)
    ch = Chain(stages, shafts, rtol=TOL, atol=TOL)
    t = np.linspace(0.0, MESH_PERIODS * T_M, int(MESH_PERIODS) * 512 + 1)
    sol = ch.simulate(ch.start(om).x0, (0.0, t[-1]), t_eval=t)
    T = ch.outputs(sol.t, sol.x)["shaft1.T"]
    late = t >= AFTER_START * T_M * (1 - 1e-12)
    miss = {}
    for n in (1, 16):
        nodes = slice(None, None, 512 // n)
        miss[n] = np.max(np.abs(np.interp(t, t[nodes], T[nodes]) - T)[late]) / np.ptp(T[late])
    assert miss[1] > 0.3 and miss[16] < 0.03, miss


@pytest.mark.slow
def test_iterated_slopes_at_T_M_stable_but_one_percent_only_at_T_M_over_16(stiff):
    res = {n: stiff(n, **SLOPES) for n in (1, 8, 16)}
    # at T_M the iteration on values and slopes runs the 8 mesh periods (the line scheme
    # above diverges) but is 49 %, 48 %, 49 % (torque, mesh forces) of the ranges off after
    # the start: the within-step content of the previous test (measured 7.3 it/step)
    r1 = res[1]
    assert r1["steps"] == 8 and all(0.2 < r1["after"][n] < 1.0 for n in RECORD), r1
    # T_M/16, the largest power-of-two step reaching 1 % after the start (T_M/8: 5.8 %):
    # measured 0.66 %, 0.011 %, 0.18 % with 4.52 iterations per step (recorded; the old
    # line scheme needed T_M/32 and 6.9)
    r16 = res[16]
    assert max(r16["after"].values()) < 0.01, r16
    assert res[8]["after"]["shaft1.T"] > 0.01, res[8]
    assert 1.0 < r16["iterations"] <= 5.0, r16["iterations"]
    # order (the formal one of a line input: 2): measured 3.1 (torque), 5.9, 5.0 (mesh
    # forces) from T_M/8 to T_M/16 (pre-asymptotic; finer steps reach the floor the
    # iteration tolerance sets)
    for n in RECORD:
        order = math.log2(res[8]["after"][n] / res[16]["after"][n])
        assert order > 2.0, (n, order)


@pytest.mark.slow
def test_explicit_derivatives_order_and_iterated_step_control_saves_fmu_steps(stiff):
    # explicit Gauss-Seidel with the inputs from the FMUs' output derivatives (value and
    # slope at the step start; stable from T_M/256): whole-run orders measured 1.63
    # (torque), 1.64, 1.63 (mesh forces) from T_M/512 to T_M/1024 (1.84-1.87 from T_M/256),
    # below the 2 of the non-stiff pair (tests/test_cosim_coupling.py): the start's ringing
    # (omega_t h = 0.27 at T_M/512) is still being resolved
    e = {n: stiff(n, extrapolation="derivative") for n in (512, 1024)}
    for n in RECORD:
        order = math.log2(e[512]["whole"][n] / e[1024]["whole"][n])
        assert 1.4 < order < 2.2, (n, order)
    # the best fixed steps for 1 % over the whole run: explicit derivatives T_M/1024 still
    # 1.23 % with 40 960 doStep calls (explicit polynomial 1.53 %, the next test; the
    # iterated schemes 18 % and more at T_M/128: no step this coarse follows the 42 us
    # ringing); step control on the iteration with slopes (first step T_M/16,
    # step_tolerance 1e-3): measured 0.72 % (torque), 0.0024 %, 0.039 % with 18 530 calls
    fixed = e[1024]
    assert fixed["whole"]["shaft1.T"] > 0.01 and fixed["calls"] == 5 * 8 * 1024
    ctrl = stiff(16, step_control=True, step_tolerance=1e-3, **SLOPES)
    assert max(ctrl["whole"].values()) < 0.01, ctrl
    assert ctrl["calls"] < 0.6 * fixed["calls"], (ctrl["calls"], fixed["calls"])
    # iterations per accepted step (recorded): measured 3.55
    assert ctrl["iterations"] <= 5.0, ctrl["iterations"]


@pytest.mark.slow
def test_explicit_polynomial_second_order_and_step_control_saves_fmu_steps(stiff):
    # explicit Gauss-Seidel with inputs extrapolated linearly from the last two points (the
    # partner's angle is then exact for a constant speed): stable from T_M/256 on; order 2
    # (docs/coupling.md): measured whole-run orders 2.06 (torque), 2.06, 2.05 (mesh forces)
    # from T_M/512 to T_M/1024
    e = {n: stiff(n, extrapolation="polynomial") for n in (512, 1024)}
    for n in RECORD:
        order = math.log2(e[512]["whole"][n] / e[1024]["whole"][n])
        assert abs(order - 2.0) < 0.2, (n, order)
    # the whole run (start ringing included) at a fixed step: T_M/1024 still misses 1 % of
    # the shaft torque's range (measured 1.65 %; by the order 2 the best fixed step
    # reaching 1 % is near T_M/1320, about 10 500 steps, 53 000 doStep calls)
    fixed = e[1024]
    assert fixed["whole"]["shaft1.T"] > 0.01 and fixed["calls"] == 5 * 8 * 1024
    # step control (first step T_M/512, step_tolerance 1e-4): fine steps while the start
    # rings, coarser after; measured 0.17 % with 20 170 doStep calls (rejected tries
    # included), half of what the fixed T_M/1024 spends for 1.65 %
    ctrl = stiff(512, extrapolation="polynomial", step_control=True, step_tolerance=1e-4)
    assert max(ctrl["whole"].values()) < 0.01, ctrl
    assert ctrl["calls"] < 0.8 * fixed["calls"], (ctrl["calls"], fixed["calls"])
