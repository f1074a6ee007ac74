"""The master's coupling schemes at equal accuracy on a stiff coupling (issue 24).

Run from the repository root::

    python bench/bench_coupling.py [--target 0.01] [--T 5] [--repeat 3] [--ratio 25]
    python bench/bench_coupling.py --stiff [--repeat 1]

The case is the one of tests/test_cosim_coupling.py: two oscillators (the C toy FMU
tests/toyfmus/cosim_toy_interp.c, exact for held and for linearly varying inputs, with
``canInterpolateInputs`` and output derivatives) coupled by a spring whose mode has period
``T_c = ratio * 0.1 s``, started on the slow mode; the error is the largest deviation of the
coupling force ``kc (x_b - x_a)`` from the monolithic solution over ``T`` seconds, relative to
its range. For every scheme the largest communication step reaching ``--target`` is found by
bisection on the number of steps (fixed step) or on the tolerance (step control, on a
logarithmic ladder); the table gives, at that step, the doStep calls (all FMUs, rejected
tries included) and the wall time per simulated second (best of ``--repeat`` runs of
``10 T``, in this process, FMUs extracted once). The plain explicit zero-order hold runs in the compiled loop;
every other scheme in the Python loop.

``--stiff``: the stiff two-stage chain of tests/test_stiff_chain.py (five native FMUs, the
shaft 100 times stiffer than in scenarios/two-stage.toml), each scheme at the largest
power-of-two step reaching 1 % of the ranges of the shaft torque and both mesh forces
after the start (measured there, docs/coupling.md "The stiff two-stage chain"), and the
step control reaching 1 % over the whole run: the errors, iterations per step, doStep calls
and wall time (FMU instantiation included, best of ``--repeat``) per mesh period of stage 1.

See docs/coupling.md for the schemes and bench/README.md for the numbers.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

M1, K1, C1, M2, K2, C2 = 1.0, 1.0, 0.02, 2.0, 1.0, 0.02
COUPLED = ["a.x -> b.x_in", "b.x -> a.x_in"]

SCHEMES = [  # label, MasterOptions keywords, fixed step (True) or step control (False)
    ("explicit hold, Gauss-Seidel", dict(), True),
    ("explicit hold, Jacobi", dict(algorithm="jacobi"), True),
    ("explicit polynomial 1", dict(extrapolation="polynomial"), True),
    ("explicit polynomial 2", dict(extrapolation="polynomial", extrapolation_order=2), True),
    ("explicit derivative (input derivatives)", dict(extrapolation="derivative"), True),
    ("iterative IQN-ILS", dict(coupling="iterative"), True),
    ("iterative IQN-ILS, reuse 4", dict(coupling="iterative", iqn_reuse=4), True),
    ("iterative Aitken", dict(coupling="iterative", accelerator="aitken"), True),
    ("step control, explicit derivative", dict(extrapolation="derivative"), False),
    ("step control, iterative IQN-ILS reuse 4",
     dict(coupling="iterative", iqn_reuse=4, extrapolation="derivative"), False),
]


def case(fmu, ratio):
    wc = 2 * math.pi / (ratio * 0.1)
    kc = wc ** 2 / (1 / M1 + 1 / M2)
    A = np.array([[0, 1, 0, 0], [-(K1 + kc) / M1, -C1 / M1, kc / M1, 0], [0, 0, 0, 1],
                  [kc / M2, 0, -(K2 + kc) / M2, -C2 / M2]])
    w, V = np.linalg.eig(A)
    z0 = np.real(V[:, np.argmin(np.abs(w.imag))])
    z0 = z0 / z0[0]
    comps = {"a": (fmu, dict(m=M1, k=K1, c=C1, kc=kc, x0=z0[0], v0=z0[1])),
             "b": (fmu, dict(m=M2, k=K2, c=C2, kc=kc, x0=z0[2], v0=z0[3]))}
    return comps, A, z0, kc


def exact(A, z0, times):
    w, V = np.linalg.eig(A)
    c = np.linalg.solve(V, z0)
    return np.real((V[None] * np.exp(np.outer(times, w))[:, None, :]) @ c)


def run(comps, A, z0, kc, T, unzip, **kw):
    from gearfmu.cosim import MasterOptions, System

    with System(comps, COUPLED, options=MasterOptions(stop=T, **kw), unzip_dir=unzip) as s:
        rec = s.recorder(["a.x", "b.x"])
        t0 = time.perf_counter()
        s.run()
        wall = time.perf_counter() - t0
        calls = sum(v["do_step_calls"] for v in s.timing().values())
        r = rec.recording()
    ref = exact(A, z0, r.time)
    f_ref = kc * (ref[:, 2] - ref[:, 0])
    err = np.max(np.abs(kc * (r["b.x"] - r["a.x"]) - f_ref)) / np.ptp(f_ref)
    return err, calls, wall


#: the stiff chain's schemes and their steps (steps per mesh period; the largest power of
#: two reaching 1 % after the start, docs/coupling.md), MasterOptions keywords. The Jacobi
#: line iteration is not in it: with the interpolating stage FMUs it misses 1 % at every
#: step tried (329 times the torque's range at T_M/32, 8 minutes of halvings)
STIFF = [
    ("explicit hold (fails: discard)", 256, dict()),
    ("explicit polynomial 1", 512, dict(extrapolation="polynomial")),
    ("explicit derivative", 256, dict(extrapolation="derivative")),
    ("iterated, values and slopes", 16, "SLOPES"),
    ("step control, values and slopes (tol 1e-3)", 16, "SLOPES_CONTROL"),
]


def stiff(repeat):
    import test_stiff_chain as tsc
    from gearfmu.fmi.build import build_fmu

    tmp = Path(tempfile.mkdtemp(prefix="bench-coupling-stiff-"))
    for name in ("GearPair6", "Shaft", "Motor", "Load"):
        build_fmu(name, tmp, backend="native")
    run = tsc.stiff_runner(tmp, tmp)
    periods = tsc.MESH_PERIODS
    print("| scheme | step | shaft T after / whole | F_mesh 1 after | F_mesh 2 after | "
          "iterations per step | doStep calls per T_M | wall [ms] per T_M |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, n, kw in STIFF:
        if kw == "SLOPES":
            kw = tsc.SLOPES
        elif kw == "SLOPES_CONTROL":
            kw = dict(tsc.SLOPES, step_control=True, step_tolerance=1e-3)
        best, res = math.inf, None
        for _ in range(repeat):
            try:
                res = run(n, **kw)
            except Exception as e:  # the explicit hold: a stage FMU discards
                res = type(e).__name__
                break
            best = min(best, res["wall"])
        if isinstance(res, str):
            print(f"| {label} | T_M/{n} | {res} | | | | | |", flush=True)
            continue
        a, w = res["after"], res["whole"]
        print(f"| {label} | T_M/{n} | {a['shaft1.T']:.2g} / {w['shaft1.T']:.2g} | "
              f"{a['stage1.F_mesh']:.2g} | {a['stage2.F_mesh']:.2g} | "
              f"{res['iterations']:.2f} | {res['calls'] / periods:.0f} | "
              f"{1e3 * best / periods:.1f} |", flush=True)
    os._exit(0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--target", type=float, default=0.01)
    ap.add_argument("--T", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ratio", type=float, default=25.0,
                    help="coupling-mode period / 0.1 s")
    ap.add_argument("--stiff", action="store_true",
                    help="the stiff two-stage chain of tests/test_stiff_chain.py instead")
    a = ap.parse_args(argv)
    if a.stiff:
        stiff(a.repeat)
    import toyfmus

    tmp = Path(tempfile.mkdtemp(prefix="bench-coupling-"))
    fmu = toyfmus.build_interp(tmp)
    comps, A, z0, kc = case(fmu, a.ratio)
    unzip = tmp / "unzip"
    T = a.T
    rows = []
    for label, kw, fixed in SCHEMES:
        if fixed:  # bisection on the number of steps: the fewest reaching the target
            lo, hi = 1, 8
            while run(comps, A, z0, kc, T, unzip, step=T / hi, **kw)[0] > a.target:
                lo, hi = hi, hi * 2
                if hi > 200000:
                    break
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if run(comps, A, z0, kc, T, unzip, step=T / mid, **kw)[0] <= a.target:
                    hi = mid
                else:
                    lo = mid
            opts = dict(step=T / hi, **kw)
            setting = f"h = {T / hi:.4g} s"
        else:  # the loosest step tolerance on a ladder reaching the target
            opts = None
            for tol in np.geomspace(0.3, 1e-5, 31):
                o = dict(step=0.05, step_control=True, step_tolerance=float(tol),
                         step_max=T / 4, **kw)
                if run(comps, A, z0, kc, T, unzip, **o)[0] <= a.target:
                    opts = o
                    break
            if opts is None:
                rows.append((label, "target not reached", "-", "-", "-"))
                continue
            setting = f"step_tolerance = {opts['step_tolerance']:.3g}"
        err, calls, _ = run(comps, A, z0, kc, T, unzip, **opts)
        best = math.inf  # wall time over a 10x longer run (a few ms are noise here)
        for _ in range(a.repeat):
            best = min(best, run(comps, A, z0, kc, 10 * T, unzip, **opts)[2] / 10)
        rows.append((label, setting, f"{err:.4f}", f"{calls / T:.0f}", f"{1e3 * best / T:.2f}"))
        print(*rows[-1], sep=" | ", flush=True)
    print()
    print(f"Stiff pair, coupling-mode period {a.ratio:g} x 0.1 s, {T:g} s simulated, "
          f"target {a.target:g} of the coupling force's range")
    print()
    print("| scheme | setting | error / range | doStep calls per s | wall [ms] per s |")
    print("| --- | --- | --- | --- | --- |")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    sys.stdout.flush()
    os._exit(0)  # FMU libraries freed late can abort at interpreter exit


if __name__ == "__main__":
    main()
