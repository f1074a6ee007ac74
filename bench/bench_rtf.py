"""Real-time factor of the native FMUs stepped from a plain C host (issue 27 item 2).

Run from the repository root (needs a C compiler; a few minutes with the FMU builds)::

    python bench/bench_rtf.py [--steps 300] [--repeat 3] [--fmu-dir DIR] [--baseline-dir DIR]

What it measures, in one run:

* **FMU cases**: the native ``GearPair6`` (default tolerance, and rtol = atol = 1e-6) and
  ``FlexibleTrain`` (default tolerance: 1e-7 since 2026-12-25, 1e-9 before; and rtol =
  atol = 1e-9) are stepped by ``tests/c_host/host.c`` (compiled here
  with ``-O2``; it dlopens the FMU binary as a simulation tool does) at the communication
  step T_M = 2 pi / (n1 omega1_start), the inputs held at their start values (the nominal
  torques). CPU time of the host process (user + system, ``getrusage`` of the children),
  not wall time: the machine is shared. Each case runs twice, ``--steps`` and 2 ``--steps``
  steps after the same start; the difference divided by ``--steps`` is the CPU time of one
  step (loading, instantiation and initialisation cancel), from the least time of each
  run length over ``--repeat`` interleaved rounds over all cases. Real-time factor RTF =
  T_M / (CPU time per step): above 1, the FMU computes faster than the motion happens (a
  hardware-in-the-loop figure for one core of this machine). ``--baseline-dir``: the FMUs
  of another build (e.g. an earlier commit's ``gearfmu build``) in the same rounds.
* **Right-hand sides per step**: counted by the package's :class:`gearfmu.integrate.Integrator`
  on the direct model stepped the same way (each step from the state and step size the
  last one left, the FMU's method, tolerances, ``mesh_samples`` output points per mesh
  period and the section event on the mesh angle): the FMU binary does not count them.
  us/RHS = CPU time per step / RHS per step, the integrator's share included.
* **Lower bound**: a minimal C version of the GearPair6 right-hand side
  (:func:`gearfmu.physics.gearpair.kernels.rhs6` with the same closed-form finite bearing,
  :func:`gearfmu.physics.bearing.kernels.finite_force_nd`; glibc's libm; ``-O2``) timed over
  64 states of the nominal motion (sampled over one mesh period after 20), cycled; its
  derivatives are checked against the numba kernel's on those states (1e-12 of each
  state's largest derivative: libm against the portable functions of
  :mod:`gearfmu.physics.fmath`, a few ulps). The ratio us/RHS of the FMU to it is how far
  the FMU's right-hand side and integrator are from the cost of the arithmetic alone.
* **FlexibleTrain's Radau IIA work** (this tree's FMU): per step of T_M, the right-hand
  sides, Jacobians, LU pairs (real and complex Newton matrix) and Newton iterations of the
  direct model stepped as above, times the cost of each operation in this process (the
  package's numba kernels, JIT, at the state reached: the arithmetic the native FMU
  compiles), against the JIT cost of the whole step on the same model; the rest is the step
  loop (stage sums, norms, error estimate, dense output, switching and events) and the
  Python call of each step. What bounds the real-time factor: the right-hand sides alone,
  at their count per step, cost ``RHS x T_M``.
"""
from __future__ import annotations

import argparse
import math
import pathlib
import subprocess
import sys
import tempfile
import zipfile

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
HOST_C = ROOT / "tests" / "c_host" / "host.c"
N_STATES = 64

#: (label, FMU, start values set before initialisation)
CASES = (("GearPair6, default tolerance (1e-9)", "GearPair6", {}),
         ("GearPair6, rtol = atol = 1e-6", "GearPair6", {"rtol": 1e-6, "atol": 1e-6}),
         ("FlexibleTrain, default tolerance", "FlexibleTrain", {}),
         ("FlexibleTrain, rtol = atol = 1e-9", "FlexibleTrain", {"rtol": 1e-9, "atol": 1e-9}))

_RHS_C = r"""
/* GearPair6 right-hand side (gearfmu.physics.gearpair.kernels.rhs6, finite bearing of
   gearfmu.physics.bearing.kernels.finite_force_nd), written plainly in C with libm. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
%(defines)s
static inline double torque(const double *p, int off, double tau, double phi, double Om) {
    double m = p[off] + p[off + 1] * Om + p[off + 2] * Om * Om;
    if (p[off + 3] != 0.0) m += p[off + 3] * cos(p[off + 4] * tau);
    if (p[off + 5] != 0.0) m += p[off + 5] * cos(p[off + 6] * phi);
    if (p[off + 7] != 0.0) m += p[off + 7] * (tau - p[off + 8]);
    return m;
}
static inline int finite_force(double X, double Y, double Xd, double Yd, double Om, double DL,
                               double *gx, double *gy) {
    double vx = Xd + 0.5 * Om * Y, vy = Yd - 0.5 * Om * X;
    double Vs = hypot(vx, vy), eps = hypot(X, Y);
    *gx = 0.0; *gy = 0.0;
    if (!(eps < 1.0) || Vs == 0.0) return 0;
    double cv = vx / Vs, sv = vy / Vs, cb, sb;
    if (eps > 0.0) { cb = X / eps; sb = Y / eps; } else { cb = cv; sb = sv; }
    double ca = cb * cv + sb * sv, sa = sb * cv - cb * sv;
    double a = eps * ca, b = eps * sa, DL2 = DL * DL, B = (1.0 - eps * eps) * DL2;
    double sq = sqrt(1.0 - b * b), asb = asin(b);
    double Ainv = 3.0 * (1.0 + 3.60 * B) * b / (4.0 * (1.0 + 2.12 * B) * sq);
    double dg = (1.0 - a / sq) * (asb - atan(Ainv)) - asb;
    double sd = sin(dg), cd = cos(dg);
    double cg = ca * cd - sa * sd, sg = sa * cd + ca * sd;
    double zeta = eps * cg, eta = eps * sg, omz = 1.0 - zeta, Q = omz * DL2;
    double E = 1.0 + 2.12 * Q, G = 3.0 * eta * (1.0 + 3.60 * Q) / (4.0 * omz);
    double W = 1.0 / (0.15 * hypot(E, G) * omz * sqrt(omz));
    double m = Vs * W;
    *gx = m * (cb * cg + sb * sg);
    *gy = m * (sb * cg - cb * sg);
    return 0;
}
static inline int restoring(const double *p, int off, double X, double Y, double Xd, double Yd,
                            double Om, double *fx, double *fy) {
    if ((int)p[P_BMODEL] == 2) {
        double dx = X - p[off], dy = Y - p[off + 1];
        *fx = p[off + 2] + p[off + 4] * dx + p[off + 5] * dy + p[off + 8] * Xd + p[off + 9] * Yd;
        *fy = p[off + 3] + p[off + 6] * dx + p[off + 7] * dy + p[off + 10] * Xd + p[off + 11] * Yd;
        return 0;
    }
    if (X * X + Y * Y >= p[P_EPS2]) return 1;
    double gx, gy;
    finite_force(X, Y, Xd, Yd, Om, p[P_DL], &gx, &gy);
    *fx = p[P_SIGMA] * gx;
    *fy = p[P_SIGMA] * gy;
    return 0;
}
static int rhs6(double tau, const double *y, const double *p, double *dy) {
    double mu1 = p[P_MU1], mu2 = p[P_MU2], Om1 = y[8], n1 = p[P_N1];
    double phi2 = (p[P_R1C] * y[2] - y[5]) / p[P_R2C];
    double Om2 = (p[P_R1C] * Om1 - y[11]) / p[P_R2C];
    int nh = (int)p[P_NH], mode = (int)p[P_MODE], k;
    double th = n1 * y[2], kg = 1.0, e = p[P_E0], de = 0.0;
    for (k = 0; k < nh; k++) {
        double q = k + 1.0, s = sin(q * th), c = cos(q * th);
        kg += p[P_KC + k] * c + p[P_KS + k] * s;
        e += p[P_EC + k] * c + p[P_ES + k] * s;
        de += q * (p[P_ES + k] * c - p[P_EC + k] * s);
    }
    double W = y[5] + y[1] - y[4] - e, Wd = y[11] + y[7] - y[10] - de * n1 * Om1;
    double b = p[P_B], cgw = p[P_CG] * Wd, fg;
    if (mode < 0) {
        double dz = W >= b ? W - b : (W <= -b ? W + b : 0.0);
        fg = (p[P_DAMP] == DAMPING_CONTACT && fabs(W) < b) ? kg * dz : cgw + kg * dz;
    } else if (mode == MODE_APART) {
        fg = p[P_DAMP] == DAMPING_CONTACT ? 0.0 : cgw;
    } else {
        fg = cgw + kg * (mode == MODE_DRIVE ? W - b : W + b);
    }
    double fx1, fy1, fx2, fy2;
    if (restoring(p, P_LB1, y[0], y[1], y[6], y[7], Om1, &fx1, &fy1)) return 1;
    if (restoring(p, P_LB2, y[3], y[4], y[9], y[10], -Om2, &fx2, &fy2)) return 2;
    double M1 = torque(p, P_T1, tau, y[2], Om1), M2 = torque(p, P_T2, tau, phi2, Om2);
    double Fx1 = 0.0, Fy1 = p[P_G1], Fx2 = 0.0, Fy2 = p[P_G2];
    if (p[P_EU1] != 0.0) {
        double a = mu1 * p[P_EU1] * Om1 * Om1;
        Fx1 += a * cos(y[2]); Fy1 += a * sin(y[2]);
    }
    if (p[P_EU2] != 0.0) {
        double a = mu2 * p[P_EU2] * Om2 * Om2;
        Fx2 += a * cos(phi2); Fy2 -= a * sin(phi2);
    }
    for (k = 0; k < 6; k++) dy[k] = y[6 + k];
    dy[6] = (Fx1 - fx1) / mu1;
    dy[7] = (Fy1 - fy1 - fg) / mu1;
    dy[8] = p[P_RR1] / p[P_R1C] * (M1 - fg);
    dy[9] = (Fx2 - fx2) / mu2;
    dy[10] = (Fy2 - fy2 + fg) / mu2;
    dy[11] = p[P_RR1] * M1 + p[P_RR2] * M2 - fg;
    return 0;
}
/* bench_rhs_c IN N OUT: IN holds p (P_SIZE) and N_STATES states; OUT receives the
   derivatives of each state; prints the CPU time per evaluation [us] of N evaluations. */
int main(int argc, char **argv) {
    double p[P_SIZE], Y[N_STATES][12], D[N_STATES][12], acc[12] = {0}, dy[12];
    FILE *f = fopen(argv[1], "rb");
    long n = atol(argv[2]), j;
    struct timespec t0, t1;
    int st = 0, i;
    if (!f || fread(p, sizeof p, 1, f) != 1 || fread(Y, sizeof Y, 1, f) != 1) return 3;
    fclose(f);
    for (j = 0; j < N_STATES; j++) st |= rhs6(0.0, Y[j], p, D[j]);
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t0);
    for (j = 0; j < n; j++) {
        st |= rhs6(0.01 * j, Y[j %% N_STATES], p, dy);
        for (i = 0; i < 12; i++) acc[i] += dy[i];
    }
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t1);
    if (!(f = fopen(argv[3], "wb")) || fwrite(D, sizeof D, 1, f) != 1) return 3;
    fclose(f);
    printf("%%.6f %%d %%a\n", ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / 1e3 / n,
           st, acc[0]);
    return 0;
}
"""


def _c_rhs_source():
    from gearfmu.physics import mesh
    from gearfmu.physics.gearpair import kernels as K

    names = [k for k in dir(K) if k.startswith("P_")] + ["MODE_APART", "MODE_DRIVE"]
    lines = [f"#define {k} {getattr(K, k)}" for k in names]
    lines += [f"#define DAMPING_CONTACT {mesh.DAMPING_CONTACT}", f"#define N_STATES {N_STATES}"]
    return _RHS_C % {"defines": "\n".join(lines)}


def _gearpair6_states():
    """The nominal GearPair6's kernel parameters and N_STATES kernel states over one mesh
    period after 20 (as bench/bench_rhs.py)."""
    import numpy as np

    from gearfmu.models.gearpair import GearPair6
    from gearfmu.physics.gearpair import kernels as K

    m = GearPair6()
    omega1 = 0.15 * m.norm.omega0
    TM = 2 * math.pi / (m.params.n1 * omega1)
    s = m.simulate(m.static_state(omega1), (0.0, 21 * TM),
                   t_eval=20 * TM + TM * np.arange(N_STATES) / N_STATES)
    Y = np.array([m.to_kernel(x) for x in s.x])
    p = m.p.copy()
    p[K.P_MODE] = K.MODE_FREE_W          # the branch from W (no integrator freezing it)
    return p, Y


def c_rhs_lower_bound(tmp, n_eval, repeat):
    """(us per C right-hand side, best of repeat; max relative difference from the numba
    kernel over the states)."""
    import numpy as np

    from gearfmu.physics.rhs import GEARPAIR6, rhs

    src = tmp / "rhs6.c"
    src.write_text(_c_rhs_source())
    exe = tmp / "rhs6"
    subprocess.run(["gcc", "-O2", "-o", str(exe), str(src), "-lm"], check=True)
    p, Y = _gearpair6_states()
    inp = tmp / "rhs6.in"
    inp.write_bytes(p.astype("<f8").tobytes() + Y.astype("<f8").tobytes())
    out = tmp / "rhs6.out"
    best = math.inf
    for _ in range(repeat):
        r = subprocess.run([str(exe), str(inp), str(n_eval), str(out)], check=True,
                           capture_output=True, text=True)
        us, st = r.stdout.split()[:2]
        if int(st) != 0:
            raise RuntimeError("the C right-hand side reported journal contact")
        best = min(best, float(us))
    D = np.frombuffer(out.read_bytes(), dtype="<f8").reshape(N_STATES, 12)
    dev = 0.0
    for k in range(N_STATES):
        d = np.empty(12)
        rhs(GEARPAIR6, 0.0, Y[k].copy(), p, d)
        dev = max(dev, float(np.max(np.abs(D[k] - d)) / np.max(np.abs(d))))
    return best, dev


def _fmu_files(fmu, tmp):
    """(binary, resource URI, GUID, value references by name, start values by name)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    d = tmp / ("x-" + md.coSimulation.modelIdentifier)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    binary = d / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {v.name: float(v.start) for v in md.modelVariables
             if v.start is not None and v.type in ("Real", "Integer")}
    return binary, (d / "resources").as_uri(), md.guid, vr, start


def host_runs_cpu(host, binary, uri, guid, vr, values, h, steps):
    """CPU times of one run of `steps` doSteps of h and one of 2 `steps` (one round). The
    CPU time of a step is the least time of the longer runs over the rounds minus the least
    of the shorter, over `steps`: each least time estimates a run without the machine's
    noise (the least of the per-round differences would pick the round whose shorter run
    was slowed most)."""
    import resource

    base = ["inst:bench", "setup:0"] + [f"sr:{vr[k]}:{v!r}" for k, v in values.items()] + [
        "enter", "exit"]

    def cpu(n):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        r = subprocess.run([str(host), str(binary), uri, guid] + base + [f"steps:{n}:{h!r}"],
                           capture_output=True, text=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if r.returncode != 0 or f"steps {n} " not in r.stdout:
            raise RuntimeError(f"host failed ({r.returncode}): {r.stdout[-2000:]}")
        return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)

    return cpu(steps), cpu(2 * steps)


def rhs_per_step(name, values, start, steps, train_method):
    """Right-hand sides per step of the direct model stepped as the FMU steps (module
    docstring): the mean over steps 'steps' .. 2 'steps' - 1 (the timed ones)."""
    import numpy as np

    from gearfmu.models.gearpair import GearPair6
    from gearfmu.models.train import ReducedTrain, TrainParams

    rtol = values.get("rtol", start["rtol"])
    atol = values.get("atol", start["atol"])
    omega1 = start["omega1_start"]
    if name == "GearPair6":
        m = GearPair6(rtol=rtol, atol=atol)
        cubic = True
    else:
        m = ReducedTrain(TrainParams(), rtol=rtol, atol=atol, method=train_method)
        cubic = m.method == "dop853"
    w0 = m.norm.omega0
    n1 = m.params.n1 if name == "GearPair6" else m.params.gear.n1
    TM = 2 * math.pi / (n1 * omega1)
    integ = m.integrator(m.static_state(omega1))
    ev = m.mesh_section_event(capacity=4)
    ns = int(start["mesh_samples"])
    fev = []
    for k in range(2 * steps):
        tau0, tau1 = k * TM * w0, (k + 1) * TM * w0
        t_s = tau0 + (tau1 - tau0) * np.arange(1, ns + 1) / ns
        t_s[-1] = tau1
        before = integ.n_fev
        if k == steps:
            work0 = (integ.n_accepted, integ.n_rejected, *integ.radau_stats[:3])
        st = integ.advance_sampled(tau1, t_s, ev, cubic=cubic)[0]
        if st != 0:
            raise RuntimeError(f"{name}: the direct model stopped with status {st}")
        fev.append(integ.n_fev - before)
    work1 = (integ.n_accepted, integ.n_rejected, *integ.radau_stats[:3])
    #: per step: accepted, rejected integrator steps, Jacobians, LU pairs, Newton iterations
    work = tuple((b - a) / steps for a, b in zip(work0, work1))
    return float(np.mean(fev[steps:])), TM, integ.method, work, (m, integ, ns, ev)


def radau_costs(m, y, repeat, n_op=20_000):
    """JIT cost in us (best of `repeat`) of the operations of one Radau IIA step on the train
    (the package's kernels, which the native FMU compiles): a right-hand side, a Jacobian, the
    LU pair of the two Newton matrices (real and complex, second-order reduced) and the pair
    of solves with them of one Newton iteration, at the state ``y`` and h = T_M / 60."""
    import time

    import numpy as np
    from numba import njit

    from gearfmu.integrate import _radau5_coefficients as co, _radau5_linalg as la
    from gearfmu.physics.jacobian import jac
    from gearfmu.physics.rhs import TRAIN, rhs, set_mode

    @njit
    def ops(op, N, p, y, h):
        n = y.shape[0]
        mm = n // 2
        J = np.empty((n, n))
        dy = np.empty(n)
        E1 = np.empty((mm, mm))
        E2r = np.empty((mm, mm))
        E2i = np.empty((mm, mm))
        ip1 = np.empty(mm, dtype=np.int64)
        ip2 = np.empty(mm, dtype=np.int64)
        r = np.empty(n)
        cr = np.empty(n)
        ci = np.empty(n)
        wr = np.empty(mm)
        wi = np.empty(mm)
        f1, fr, fi = co.GAMMA / h, co.ALPHA / h, co.BETA / h
        jac(TRAIN, 0.0, y, p, J)
        S = la.structure_array(n, True)      # the sparse path, as the integrator takes it
        la.structure(J, n, True, S)
        la.decomp_real(J, n, True, f1, E1, ip1, S)
        la.decomp_complex(J, n, True, fr, fi, E2r, E2i, ip2, S)
        acc = 0.0
        for it in range(N):
            if op == 0:
                rhs(TRAIN, 0.0, y, p, dy)
                acc += dy[n - 1]
            elif op == 1:
                jac(TRAIN, 0.0, y, p, J)
                la.structure(J, n, True, S)
                acc += J[n - 1, n - 1]
            elif op == 2:
                la.decomp_real(J, n, True, f1, E1, ip1, S)
                la.decomp_complex(J, n, True, fr, fi, E2r, E2i, ip2, S)
                acc += E1[mm - 1, mm - 1]
            else:
                for i in range(n):
                    r[i] = dy[i] * 1e-3
                    cr[i] = r[i]
                    ci[i] = -r[i]
                la.solve_real(E1, ip1, J, n, True, f1, r, wr, S)
                la.solve_complex(E2r, E2i, ip2, J, n, True, fr, fi, cr, ci, wr, wi, S)
                acc += r[0] + cr[0]
        return acc

    p = m.p.copy()
    y = np.array(y, dtype=float)
    set_mode(TRAIN, 0.0, y, p)
    h = 2 * np.pi / (m.params.gear.n1 * y[m.n_q + m.j]) / 60
    best = [math.inf] * 4
    for _ in range(repeat):
        for op in range(4):
            ops(op, 1, p, y, h)
            c = time.process_time()
            ops(op, n_op, p, y, h)
            best[op] = min(best[op], 1e6 * (time.process_time() - c) / n_op)
    return best


def print_radau_work(count, steps, repeat):
    """The FlexibleTrain's Radau IIA work per step of T_M (counts of the direct model) times
    the JIT cost of each operation (:func:`radau_costs`), against the JIT cost of the whole
    step measured on the same direct model."""
    import time

    import numpy as np

    nfev, TM, _, work, (m, integ, ns, ev) = count
    acc, rej, njac, nlu, nnewt = work
    rhs_us, jac_us, lu_us, sol_us = radau_costs(m, integ.y, repeat)
    w0 = m.norm.omega0
    k0 = round(integ.t / (TM * w0))
    best = math.inf
    for _ in range(repeat):
        c = time.process_time()
        for k in range(k0, k0 + steps):
            tau0, tau1 = k * TM * w0, (k + 1) * TM * w0
            t_s = tau0 + (tau1 - tau0) * np.arange(1, ns + 1) / ns
            t_s[-1] = tau1
            integ.advance_sampled(tau1, t_s, ev)
        best = min(best, 1e6 * (time.process_time() - c) / steps)
        k0 += steps
    rows = (("right-hand side", nfev, rhs_us), ("Jacobian (analytic)", njac, jac_us),
            ("LU pair (real + complex, 26 unknowns)", nlu, lu_us),
            ("Newton iteration's solve pair", nnewt, sol_us))
    print()
    print(f"FlexibleTrain, Radau IIA work per step of T_M (direct model, {acc:.1f} accepted + "
          f"{rej:.1f} rejected steps) and its cost in this process (JIT, best of {repeat}):")
    print()
    print("| operation | per T_M | us each | us per T_M |")
    print("| --- | --- | --- | --- |")
    total = 0.0
    for nm, cnt, us in rows:
        print(f"| {nm} | {cnt:.1f} | {us:.2f} | {cnt * us:.0f} |")
        total += cnt * us
    print(f"| rest (step loop, error estimate, dense output, events) | - | - | "
          f"{best - total:.0f} |")
    print(f"| whole step of T_M (JIT, measured) | - | - | {best:.0f} |")
    print()
    print(f"Right-hand sides alone: {nfev * rhs_us:.0f} us per T_M = {1e6 * TM:.1f} us "
          f"x {nfev * rhs_us / (1e6 * TM):.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300, help="timed steps of T_M per case")
    ap.add_argument("--repeat", type=int, default=3, help="rounds over all cases (best kept)")
    ap.add_argument("--fmu-dir", help="take the FMUs from here instead of building them")
    ap.add_argument("--baseline-dir", help="also time the FMUs of this directory (e.g. built "
                                           "from an earlier commit), in the same rounds")
    ap.add_argument("--baseline-train-method", default="dop853", choices=("radau5", "dop853"),
                    help="the baseline FlexibleTrain's integrator, for its count of "
                         "right-hand sides (dop853 before issue 27)")
    ap.add_argument("--n-rhs", type=int, default=2_000_000,
                    help="evaluations of the C right-hand side per timing")
    ap.add_argument("--baseline-src", help="the package tree (a checkout's root) the "
                                           "baseline FMUs were built from: their right-hand "
                                           "sides per step are counted with its integrators "
                                           "(default: this tree's)")
    ap.add_argument("--counts-json", help=argparse.SUPPRESS)     # child of --baseline-src
    a = ap.parse_args(argv)
    if a.counts_json:
        import json

        start, method = json.loads(a.counts_json)
        print(json.dumps([rhs_per_step(name, values, start[name], a.steps, method)[:3]
                          for _, name, values in CASES if name in start]))
        return 0

    with tempfile.TemporaryDirectory(prefix="bench-rtf-") as tmp:
        tmp = pathlib.Path(tmp)
        host = tmp / "host"
        subprocess.run(["gcc", "-O2", "-o", str(host), str(HOST_C), "-ldl", "-lm"], check=True)
        names = sorted({c[1] for c in CASES})
        sets = [("this tree", a.fmu_dir, "radau5")]
        if a.baseline_dir:
            sets.append(("baseline", a.baseline_dir, a.baseline_train_method))
        fmus = {}
        for tag, d, _ in sets:
            for name in names:
                if d:
                    p = pathlib.Path(d) / f"{name}.fmu"
                    if not p.is_file():
                        raise SystemExit(f"{p} not found (run `gearfmu build`, or omit the "
                                         "directory)")
                else:
                    from gearfmu.fmi.build import build_fmu
                    p = pathlib.Path(build_fmu(name, tmp / "fmus", backend="native"))
                fmus[tag, name] = _fmu_files(p, tmp / tag.replace(" ", "-"))
        counts = {}
        for tag, _, method in sets:
            cases = CASES
            if tag == "baseline" and a.baseline_src:
                # the integrator's counts from the baseline's own sources (the gear pair's
                # DOP853 is counted here: the baseline's FMUs may differ only in the train)
                import json
                import os

                arg = json.dumps([{"FlexibleTrain": fmus[tag, "FlexibleTrain"][4]}, method])
                env = dict(os.environ, PYTHONPATH=str(pathlib.Path(a.baseline_src).resolve()))
                r = subprocess.run([sys.executable, str(pathlib.Path(__file__).resolve()),
                                    "--steps", str(a.steps), "--counts-json", arg],
                                   env=env, check=True, capture_output=True, text=True)
                train = [c for c in CASES if c[1] == "FlexibleTrain"]
                for (label, _, _), c in zip(train, json.loads(r.stdout.splitlines()[-1])):
                    counts[tag, label] = tuple(c)
                cases = [c for c in CASES if c[1] != "FlexibleTrain"]
            for label, name, values in cases:
                counts[tag, label] = rhs_per_step(name, values, fmus[tag, name][4], a.steps,
                                                  method)
        runs = {}
        c_us = math.inf
        for _ in range(a.repeat):               # interleaved rounds: the load moves
            us, c_dev = c_rhs_lower_bound(tmp, a.n_rhs, 1)
            c_us = min(c_us, us)
            for label, name, values in CASES:
                for tag, _, _ in sets:
                    binary, uri, guid, vr, _ = fmus[tag, name]
                    TM = counts[tag, label][1]
                    c1, c2 = host_runs_cpu(host, binary, uri, guid, vr, values, TM, a.steps)
                    lo, hi = runs.get((tag, label), (math.inf, math.inf))
                    runs[tag, label] = (min(lo, c1), min(hi, c2))
        best = {k: (hi - lo) / a.steps for k, (lo, hi) in runs.items()}
    print(f"Native FMUs stepped at T_M by tests/c_host/host.c (-O2), CPU time per step "
          f"(steps {a.steps + 1}-{2 * a.steps}: the least time of {a.repeat} interleaved rounds of "
          f"{2 * a.steps} steps minus the least of {a.steps}); "
          f"nominal torques held")
    print()
    print("| case | FMUs | method | T_M | CPU per step | RTF | RHS per step | us per RHS "
          "| / C lower bound |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, name, _ in CASES:
        for tag, _, _ in sets:
            nfev, TM, method = counts[tag, label][:3]
            cpu = best[tag, label]
            us = 1e6 * cpu / nfev
            ratio = f"{us / c_us:.1f}x" if name == "GearPair6" else "-"
            print(f"| {label} | {tag} | {method} | {1e6 * TM:.1f} us | {1e6 * cpu:.1f} us | "
                  f"**{TM / cpu:.2f}** | {nfev:.0f} | {us:.3f} | {ratio} |")
    print()
    print(f"C lower bound: GearPair6 right-hand side in plain C (-O2, glibc libm): "
          f"{c_us:.3f} us per evaluation (best of {a.repeat} x {a.n_rhs}; max deviation from "
          f"the numba kernel {c_dev:.1e} of the largest derivative)")
    train = [(tag, label) for tag, _, method in sets for label, name, _ in CASES
             if name == "FlexibleTrain" and counts[tag, label][2] == "radau5"]
    if train:
        print_radau_work(counts[train[0]], a.steps, a.repeat)
    if c_dev > 1e-12:
        print("WARNING: the C right-hand side differs from the numba kernel")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
