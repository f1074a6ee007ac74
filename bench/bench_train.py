"""Benchmark: reduced (CMS, 26 DOF) versus complete (FE) flexible train, long-time response.

    python bench/bench_train.py [--Omega1 0.15] [--transient 300] [--periods 40] [--n-modes 5]

Both models run in the same process with the same numba DOP853 and tolerances. The reduced
model first integrates ``--transient`` mesh periods from the static state to reach the
long-time regime (at the nominal torque the train is whirl-unstable and settles on a
large-amplitude whirl, journal eccentricities ~0.9); that state is mapped to the complete
model's FE DOFs (``u = T q``) so that both then integrate the same ``--periods`` mesh periods
of long-time response, which are timed. Compilation is excluded (a warm-up run first).
Prints a table with the time per mesh period and the ratio complete / reduced, plus the
amplitudes both reach (a sanity check that they compute the same motion).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from scipy import linalg

from gearfmu.physics.gearpair import GearPair6
from gearfmu.physics.train.model import CompleteTrain, ReducedTrain, TrainParams


def _run(model, x0, n_periods, T):
    """Integrate n_periods mesh periods one period per advance call; returns wall time,
    integrator counts and the sampled outputs."""
    integ = model.integrator(x0, 0.0)
    w0 = model.norm.omega0
    ys = []
    t0 = time.perf_counter()
    for k in range(1, n_periods + 1):
        tau_end = k * T * w0
        r = integ.advance(tau_end, np.linspace(integ.t, tau_end, 17)[1:])
        if not r.ok:
            raise RuntimeError(f"{type(model).__name__}: {r.message} at period {k}")
        ys.append(r.y_out)
    wall = time.perf_counter() - t0
    Y = np.vstack(ys)
    t = np.linspace(0, n_periods * T, Y.shape[0] + 1)[1:]
    return wall, integ, t, model.from_kernel(Y), x_final(model, integ)


def x_final(model, integ):
    return model.from_kernel(integ.y[None, :])[0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--Omega1", type=float, default=0.15, help="normalised pinion speed")
    ap.add_argument("--transient", type=int, default=300, help="mesh periods to the long-time regime")
    ap.add_argument("--periods", type=int, default=40, help="timed mesh periods")
    ap.add_argument("--n-modes", type=int, default=5, help="kept elastic modes per component")
    a = ap.parse_args(argv)

    tp = TrainParams()
    t0 = time.perf_counter()
    red = ReducedTrain(tp, n_modes=a.n_modes)
    t_red = time.perf_counter() - t0
    t0 = time.perf_counter()
    full = CompleteTrain(tp)
    t_full = time.perf_counter() - t0
    gp = GearPair6(tp.gear)
    w0 = red.norm.omega0
    om1 = a.Omega1 * w0
    T = red.mesh_period(om1)
    Cr = tp.gear.clearance

    # warm-up (numba compilation, excluded from the timings)
    _run(red, red.static_state(om1), 1, T)
    _run(full, full.static_state(om1), 1, T)
    _run(gp, gp.static_state(om1), 1, T)

    t0 = time.perf_counter()
    _, _, _, _, xr = _run(red, red.static_state(om1), a.transient, T)
    t_trans = time.perf_counter() - t0
    n = red.n_q
    TA = linalg.block_diag(red.A.T, red.C.T)
    xc = np.concatenate([TA @ xr[:n], TA @ xr[n:]])       # same long-time state, FE DOFs
    _, _, _, _, xg = _run(gp, gp.static_state(om1), a.transient, T)

    rows = []
    for name, model, x0 in (("reduced (CMS)", red, xr), ("complete (FE)", full, xc),
                            ("gear pair, rigid shafts", gp, xg)):
        wall, integ, t, x, _ = _run(model, x0, a.periods, T)
        o = model.outputs(t, x)
        if isinstance(model, GearPair6):
            e1 = np.hypot(x[:, 0], x[:, 1]) / Cr
            e2 = np.hypot(x[:, 3], x[:, 4]) / Cr
            dof = 6
        else:
            e1 = np.hypot(o["xj1"], o["yj1"]) / Cr
            e2 = np.hypot(o["xj2"], o["yj2"]) / Cr
            dof = model.n_q
        rows.append(dict(name=name, dof=dof, wall=wall, ms=1e3 * wall / a.periods,
                         steps=integ.n_accepted / a.periods, rej=integ.n_rejected / a.periods,
                         fev=integ.n_fev / a.periods, e1=e1.max(), e2=e2.max(),
                         F=np.ptp(o["F_mesh"])))
    base = rows[0]["ms"]
    print(f"flexible train, Omega1 = {a.Omega1} (omega1 = {om1:.1f} rad/s), mesh period "
          f"T_M = {T * 1e3:.3f} ms, tolerances rtol = atol = {red.rtol:g} (normalised)")
    print(f"model build: reduced {t_red:.2f} s, complete {t_full:.2f} s; reduced transient "
          f"of {a.transient} periods: {t_trans:.2f} s")
    print(f"timed window: {a.periods} mesh periods of long-time response from the same state\n")
    hdr = (f"{'model':<26}{'DOF':>5}{'wall [s]':>10}{'ms/period':>11}{'steps/per':>11}"
           f"{'rej/per':>9}{'rhs/per':>9}{'ratio':>8}{'max eps1':>10}{'max eps2':>10}"
           f"{'F_mesh p-p [N]':>16}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['name']:<26}{r['dof']:>5}{r['wall']:>10.3f}{r['ms']:>11.3f}{r['steps']:>11.1f}"
              f"{r['rej']:>9.1f}{r['fev']:>9.0f}{r['ms'] / base:>8.2f}{r['e1']:>10.4f}"
              f"{r['e2']:>10.4f}{r['F']:>16.1f}")
    print(f"\ncomplete / reduced time per mesh period: {rows[1]['ms'] / base:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
