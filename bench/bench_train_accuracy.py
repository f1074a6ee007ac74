"""FlexibleTrain: the model's own error (CMS truncation) against the integration error of the
FMU at its tolerance (issue 27 item 2: which tolerance the model justifies).

Run from the repository root (a few minutes; builds the native FlexibleTrain unless given)::

    python bench/bench_train_accuracy.py [--periods 20 100] [--fmu-dir DIR] [--Omega1 0.15]

The nominal scenario: the static state at omega1_start = 0.15 omega0 (``--Omega1``) under
the nominal torques, held (the FMU's start values), over ``--periods`` mesh periods T_M.
What it compares, at the points t = k T_M / 16 (direct models) or k T_M (the FMU's
communication points), per output: the gear centres u1, v1, u2, v2 and the journal centres
xj1 .. yj2 (displacements and their speeds), the pinion and shaft-end speeds omega1,
omega_motor, omega_load, the mesh deflection w, the mesh force F_mesh and its extremes over
each step of T_M (16 samples), the journal forces, the section crossings (time, u1, v1,
omega1):

* **model error** (truncation of the Craig-Chang reduction, paper section 4, eqs. 22-24):
  the FMU's reduction (5 elastic modes per component, 26 DOF) against the complete FE model
  (:class:`~gearfmu.models.train.CompleteTrain`, every DOF: 170) and against reductions with
  more modes (10, 20), each started at its own static state and integrated by Radau IIA at
  rtol = atol = 1e-12 (their integration error far below the differences);
* **integration error**: the native FMU (Radau IIA, restarted at every doStep, as a
  simulation tool steps it) at rtol = atol = 1e-4 .. 1e-9, at its communication points,
  against the same 26-DOF model integrated once by Radau IIA at rtol = atol = 1e-12; the
  distance of DOP853 at 1e-12 (an independent method) to that reference is printed as the
  reference's error.

Errors are the largest absolute difference over the window, printed as fractions of the
clearance Cr (displacements), of Cr omega0 (their speeds), of omega1 (rotation speeds), of
the static tooth load F = M1 / R1 (F_mesh), and of the output's own peak-to-peak range in
the window (the vibration amplitude; the mean is the static deflection).
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys
import tempfile

import numpy as np

#: (output, scale name): the outputs compared, each with the scale it is printed in
OUTPUTS = (("u1", "Cr"), ("v1", "Cr"), ("u2", "Cr"), ("v2", "Cr"),
           ("xj1", "Cr"), ("yj1", "Cr"), ("xj2", "Cr"), ("yj2", "Cr"),
           ("u1_dot", "Cr w0"), ("v1_dot", "Cr w0"), ("u2_dot", "Cr w0"), ("v2_dot", "Cr w0"),
           ("xj1_dot", "Cr w0"), ("yj1_dot", "Cr w0"), ("xj2_dot", "Cr w0"),
           ("yj2_dot", "Cr w0"), ("omega1", "omega1"), ("omega_motor", "omega1"),
           ("omega_load", "omega1"), ("w", "Cr"), ("F_mesh", "F"), ("F_mesh_max", "F"),
           ("F_mesh_min", "F"), ("Fb1x", "F"), ("Fb1y", "F"), ("Fb2x", "F"), ("Fb2y", "F"),
           ("t_section", "T_M"), ("u1_section", "Cr"), ("v1_section", "Cr"),
           ("omega1_section", "omega1"))
#: outputs only at the communication points T_M: the extremes over a step (from its
#: mesh_samples = 16 points, the start included) and the section n1 phi1 = 0 (mod 2 pi)
PER_STEP = ("F_mesh_max", "F_mesh_min", "t_section", "u1_section", "v1_section",
            "omega1_section")
#: FMU coordinate (gearfmu.fmus._train.coordinate_names) of each journal / gear output
FMU_COORD = {"xj1": "A.bearing.x", "yj1": "A.bearing.y", "xj2": "C.bearing.x",
             "yj2": "C.bearing.y", "u1": "A.gear.x", "v1": "A.gear.y", "u2": "C.gear.x",
             "v2": "C.gear.y"}
TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-7, 1e-9)
SUB = 16                                     # direct models: points per mesh period


def model_outputs(m, t, x):
    """The compared outputs of SI states x (rows) of a TrainModel at times t."""
    o = m.outputs(t, x)
    n = m.n_q
    res = {k: o[k] for k, _ in OUTPUTS if k in o}
    for k in FMU_COORD:
        if k.startswith(("x", "y")):             # the journals as the FMU gives them: q
            res[k] = x[:, :n] @ m.rows[k]
        res[f"{k}_dot"] = x[:, n:] @ m.rows[k]
    res["omega1"] = x[:, n + m.j]
    return res


#: the pinion's start speed / omega0 (--Omega1)
OMEGA1 = [0.15]


def simulate(m, TM, periods, sub=SUB):
    """The compared outputs at k T_M / sub, and the per-step ones (PER_STEP) at k T_M, of
    one integration from the static state with the section event located on it."""
    P = m.params.gear
    omega1 = OMEGA1[0] * P.omega0
    t = np.arange(periods * sub + 1) * TM / sub
    s = m.simulate(m.static_state(omega1), (0.0, t[-1]), t_eval=t,
                   event=m.mesh_section_event())
    o = model_outputs(m, s.t, s.x)
    F = o["F_mesh"]
    win = np.array([F[max(k - 1, 0) * sub:k * sub + 1] for k in range(periods + 1)],
                   dtype=object)
    step = {"F_mesh_max": np.array([w.max() for w in win]),
            "F_mesh_min": np.array([w.min() for w in win])}
    oe = model_outputs(m, s.t_events, s.x_events)
    step["t_section"] = s.t_events
    for k in ("u1", "v1", "omega1"):
        step[f"{k}_section"] = oe[k]
    return o, step


def fmu_outputs(path, TM, periods, tol, omega1):
    """The native FMU started at omega1 [rad/s] and stepped at T_M with rtol = atol = tol:
    the compared outputs at its communication points (the journals and speeds from its
    coordinates q, q_dot), and the per-step ones (the section values by crossing: NaN for
    a crossing that a step with two left out)."""
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
    from helpers import open_slave
    from gearfmu.fmus._train import coordinate_names

    s, md = open_slave(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    names = coordinate_names()
    ports = ("u1", "v1", "u2", "v2", "w", "F_mesh", "omega1", "omega_motor", "omega_load",
             "Fb1x", "Fb1y", "Fb2x", "Fb2y") + PER_STEP
    refs = [vr[k] for k in ports]
    cq = [vr[f"q[{names.index(c) + 1}]"] for c in FMU_COORD.values()]
    cd = [vr[f"q_dot[{names.index(c) + 1}]"] for c in FMU_COORD.values()]
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["rtol"], vr["atol"], vr["omega1_start"]],
              [tol, tol, omega1])
    s.exitInitializationMode()
    rows, n_sec = [], []
    for k in range(periods + 1):
        if k:
            s.doStep((k - 1) * TM, TM)
        rows.append(s.getReal(refs) + s.getReal(cq) + s.getReal(cd))
        n_sec.append(s.getInteger([vr["n_section"]])[0])
    s.terminate()
    s.freeInstance()
    a = np.array(rows)
    res = {k: a[:, i] for i, k in enumerate(ports)}
    for i, k in enumerate(FMU_COORD):
        if k.startswith(("x", "y")):
            res[k] = a[:, len(ports) + i]
        res[f"{k}_dot"] = a[:, len(ports) + len(cq) + i]
    step = {k: res.pop(k) for k in PER_STEP}
    n = np.array(n_sec)
    new = np.flatnonzero(np.diff(n) >= 1) + 1
    for k in PER_STEP:
        if k.endswith("section"):
            v = np.full(n[-1], np.nan)
            v[n[new] - 1] = step[k][new]
            step[k] = v
    return res, step


def scales(P, TM):
    F = P.M1.M0 / P.R1
    return {"Cr": P.clearance, "Cr w0": P.clearance * P.omega0,
            "omega1": OMEGA1[0] * P.omega0, "F": F, "T_M": TM}


def window(r, periods, per_tm=SUB, stride=1):
    """The samples of [0, periods T_M] of a result with per_tm samples per T_M, every
    stride-th, and its per-step outputs: the extremes from step 1 on, the first
    periods - 1 section crossings."""
    o, step = r
    o = {k: v[:periods * per_tm + 1:stride] for k, v in o.items()}
    st = {k: (v[1:periods + 1] if k.startswith("F_mesh") else v[:periods - 1])
          for k, v in step.items()}
    return {**o, **st}


def errors(a, b, ref, P, TM):
    """Per output: (max |a - b| in its scale, max |a - b| / ptp(ref))."""
    sc = scales(P, TM)
    out = {}
    for k, s in OUTPUTS:
        d = float(np.nanmax(np.abs(a[k] - b[k])))
        span = float(np.ptp(ref[k])) if k != "t_section" else TM
        out[k] = (d / sc[s], d / span)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, nargs="+", default=[20, 100],
                    help="windows [0, N T_M] compared")
    ap.add_argument("--fmu-dir", help="take FlexibleTrain.fmu from here instead of building it")
    ap.add_argument("--modes", type=int, nargs="+", default=[10, 20],
                    help="elastic modes per component of the finer reductions")
    ap.add_argument("--Omega1", type=float, default=0.15,
                    help="start speed of the pinion / omega0 (the FMU's omega1_start)")
    a = ap.parse_args(argv)
    OMEGA1[0] = a.Omega1
    from gearfmu.models.train import CompleteTrain, ReducedTrain, TrainParams

    TP = TrainParams()
    P = TP.gear
    m5 = ReducedTrain(TP, n_modes=5, rtol=1e-12, atol=1e-12)
    TM = m5.mesh_period(a.Omega1 * P.omega0)
    N = max(a.periods)
    with tempfile.TemporaryDirectory(prefix="bench-acc-") as tmp:
        if a.fmu_dir:
            path = pathlib.Path(a.fmu_dir) / "FlexibleTrain.fmu"
        else:
            from gearfmu.fmi.build import build_fmu
            path = pathlib.Path(build_fmu("FlexibleTrain", pathlib.Path(tmp), backend="native"))
        ref5 = simulate(m5, TM, N)
        dop = simulate(ReducedTrain(TP, n_modes=5, rtol=1e-12, atol=1e-12, method="dop853"),
                       TM, N)
        fine = {f"{n} modes ({2 * (3 + n + 5)} DOF)":
                simulate(ReducedTrain(TP, n_modes=n, rtol=1e-12, atol=1e-12), TM, N)
                for n in a.modes}
        fine["complete FE (170 DOF)"] = simulate(CompleteTrain(TP, rtol=1e-12, atol=1e-12),
                                                 TM, N)
        fmu = {tol: fmu_outputs(path, TM, N, tol, a.Omega1 * P.omega0) for tol in TOLERANCES}
    for periods in a.periods:
        ref = window(ref5, periods)
        rows = {f"model: 5 modes vs {k}": errors(ref, window(v, periods), window(v, periods),
                                                 P, TM)
                for k, v in fine.items()}
        ref_tm = window(ref5, periods, stride=SUB)
        rows["reference: DOP853 vs Radau IIA, 1e-12, at k T_M"] = errors(
            window(dop, periods, stride=SUB), ref_tm, ref_tm, P, TM)
        for tol, r in fmu.items():
            rows[f"integration: FMU at {tol:.0e}"] = errors(window(r, periods, 1), ref_tm,
                                                            ref_tm, P, TM)
        print(f"\nWindow 0 .. {periods} T_M (T_M = {1e6 * TM:.1f} us); largest error, "
              f"in its scale / as a fraction of the output's peak-to-peak range")
        print("| output | scale | ptp / scale | " + " | ".join(rows) + " |")
        print("| --- | --- | --- | " + " | ".join("---" for _ in rows) + " |")
        sc = scales(P, TM)
        for k, s in OUTPUTS:
            cells = [f"{r[k][0]:.1e} / {r[k][1]:.1e}" for r in rows.values()]
            span = np.ptp(ref[k]) / sc[s] if k != "t_section" else 1.0
            print(f"| {k} | {s} | {span:.2e} | " + " | ".join(cells) + " |")
        worst = {tol: max(rows[f"integration: FMU at {tol:.0e}"][k][0]
                          / rows["model: 5 modes vs complete FE (170 DOF)"][k][0]
                          for k, _ in OUTPUTS) for tol in TOLERANCES}
        print("largest integration error / model error (complete FE) over the outputs: "
              + ", ".join(f"{t:.0e}: {v:.1e}" for t, v in worst.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
