"""Co-simulation against direct integration of the same drivetrain, and the parallel speed-up
of a dask sweep (issue 4).

Run from the repository root::

    python bench/bench_cosim.py [--periods 1000] [--repeat 2] [--fmu-dir DIR]
                                [--sweep-values 16] [--no-sweep]

Part 1. Motor (law 1, constant M0) + GearPair6 + Load (constant M20) as in
``scenarios/nominal.toml`` (Omega1 = 0.15, Gauss-Seidel), but ``--periods`` mesh periods
(default 1000) and the last 200 recorded (like the nominal scenario), at its communication
step (the project's default, one mesh period T_M): ``run_scenario`` of the co-simulation
against ``run_scenario`` of the same file with ``mode = "direct"`` (which computes the same
outputs: ports, section crossings, mesh-force extremes), in the same process, warm (numba
kernels loaded, FMUs extracted once into a stable directory). Target: co-simulation stepping
at most 2x the direct integration. Also without rollback support (``max_rejections = 0``),
with Jacobi, and at shorter steps T_M/2, T_M/4, T_M/16 (with constant torques the
zero-order hold is exact, so these give the same motion), and where the time goes:
``summary["fmus"]`` (per-FMU doStep and get/set times) plus the gear's doStep body run
in-process on the same steps (integration, section events, mesh-force samples).

Part 2 (best of ``--sweep-repeat`` rounds over every case on both clusters). ``run_sweep`` with
:class:`gearfmu.sweep.GearPair5Point` over ``--sweep-values``
Omega1 values from 0.05 to 0.3, directions up and down (two continuation chains),
``resume=False``, on a ``LocalCluster(n_workers=1)`` against ``n_workers=2`` (processes, one
thread each; clusters started and the workers' numba kernels loaded before timing), for the
point function's defaults (300 transient mesh periods + 100 section points per value) and a
heavier point (1200 + 400). Target: >= 1.7x on 2 workers.

See bench/README.md ("bench_cosim.py") for how to read the output.
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import pathlib
import shlex
import shutil
import sys
import tempfile
import time

OMEGA1 = 0.15
COSIM_TARGET = 2.0
SWEEP_TARGET = 1.7
_M10 = 10.571394630814554      # 0.0185 k0 Cr R1 [N m], scenarios/nominal.toml
_M20 = 21.142789261629108      # 0.0185 k0 Cr R2 [N m]


def _default_fraction(TM) -> int:
    """T_M / (the communication step of scenarios/nominal.toml), an integer."""
    import tomllib
    path = pathlib.Path(__file__).resolve().parents[1] / "scenarios" / "nominal.toml"
    step = tomllib.loads(path.read_text())["run"]["step"]
    frac = round(TM / step)
    if abs(frac * step - TM) > 1e-9 * TM:
        raise SystemExit(f"{path}: run.step = {step!r} s is not T_M / n (T_M = {TM!r} s)")
    return frac


def _label(frac: int) -> str:
    return "T_M" if frac == 1 else f"T_M/{frac}"


def _scenario_text(mode, fmus, TM, periods, frac, algorithm="gauss-seidel", max_rej=4,
                   recorded=200):
    fm = {n: fmus[n].as_posix() for n in fmus}
    return f'''name = "bench-{mode}"
mode = "{mode}"
main = "gear"
connections = ["motor.M -> gear.M1", "gear.omega1 -> motor.omega",
               "load.M -> gear.M2", "gear.omega2 -> load.omega"]
[fmus.gear]
path = "{fm['GearPair6']}"
parameters = {{ omega1_start = {OMEGA1 * 4176.36358875631!r} }}
[fmus.motor]
path = "{fm['Motor']}"
parameters = {{ law = 1, M0 = {_M10!r} }}
[fmus.load]
path = "{fm['Load']}"
parameters = {{ M20 = {_M20!r}, a = 0.0 }}
[run]
start = 0.0
stop = {periods * TM!r}
step = {TM / frac!r}
algorithm = "{algorithm}"
transient = {(periods - min(recorded, periods // 2)) * TM!r}
max_rejections = {max_rej}
'''


def _fmus(fmu_dir, tmp):
    out = {}
    for name in ("GearPair6", "Motor", "Load"):
        if fmu_dir:
            p = pathlib.Path(fmu_dir) / f"{name}.fmu"
            if not p.is_file():
                raise SystemExit(f"{p} not found (run `gearfmu build`, or omit --fmu-dir)")
            out[name] = p.resolve()
        else:
            from gearfmu.fmi.build import build_fmu
            out[name] = pathlib.Path(build_fmu(name, tmp)).resolve()
    return out


def bench_cosim(args, tmp):
    import numpy as np

    from gearfmu.physics.params import GearPairParams
    from gearfmu.scenario.load import load_scenario
    from gearfmu.scenario.run import run_scenario

    # the FMUs log that this process imported a gearfmu tree differing from the bundled copy
    # when files change during the run (colleagues editing); not a result of the benchmark
    logging.getLogger("gearfmu.cosim.fmu").setLevel(logging.ERROR)
    P = GearPairParams()
    TM = 2 * math.pi / (P.n1 * OMEGA1 * P.omega0)
    fmus = _fmus(args.fmu_dir, tmp / "fmus")
    unzip = tmp / "unzipped"
    Np = args.periods

    def scen(name, **kw):
        p = tmp / f"{name}.toml"
        p.write_text(_scenario_text(fmus=fmus, TM=TM, periods=Np, **kw))
        return load_scenario(p)

    def run(sc, out):
        t0 = time.perf_counter()
        r = run_scenario(sc, tmp / out, progress=False, unzip_dir=unzip)
        return time.perf_counter() - t0, r

    F = _default_fraction(TM)
    # the body of the gear's doStep (integration, section events, mesh-force samples) on the
    # same steps, in this process before the FMU runs: the FMU definition's class stepped
    # directly, no FMU
    from gearfmu.fmi.build import load_definition
    cls = load_definition("GearPair6")
    omega1_start = OMEGA1 * 4176.36358875631
    h = TM / F
    n = Np * F
    best_adv = math.inf
    for _ in range(3):
        slave = cls(instance_name="bench")
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.omega1_start = omega1_start
        slave.M1, slave.M2 = _M10, _M20
        slave.exit_initialization_mode()
        t = 0.0
        t0 = time.perf_counter()
        for k in range(n):
            t_next = (k + 1) * h
            slave.step(t, t_next - t)
            t = t_next
        best_adv = min(best_adv, time.perf_counter() - t0)
    sd = scen("direct", mode="direct", frac=F)
    warm = tmp / "warm.toml"           # extract the FMUs, load the kernels: 20 periods
    warm.write_text(_scenario_text("cosim", fmus, TM, 20, F))
    run(load_scenario(warm), "warm-cosim")
    run(sd, "warm-direct")
    best_d = None
    for _ in range(max(3, args.repeat)):
        w, r = run(sd, "direct")
        if best_d is None or r.summary["wall_time_s"] < best_d[1].summary["wall_time_s"]:
            best_d = (w, r)
    cases = [(f"{_label(F)} (default)", dict(frac=F)),
             (f"{_label(F)}, max_rejections = 0", dict(frac=F, max_rej=0)),
             (f"{_label(F)}, Jacobi", dict(frac=F, algorithm="jacobi"))]
    cases += [(_label(f), dict(frac=f)) for f in (2 * F, 4 * F, 16 * F)]
    scs = [scen(f"cosim-{kw['frac']}-{kw.get('max_rej', 4)}-{kw.get('algorithm', 'gs')}",
                mode="cosim", **kw) for _, kw in cases]
    best = [None] * len(cases)
    # rounds over all cases (and direct mode again), best per case: a passing load on the
    # machine then affects one round of every case, not all runs of one case
    for _ in range(args.repeat):
        for k, sc in enumerate(scs):
            w, r = run(sc, "cosim")
            if best[k] is None or r.summary["step_time_s"] < best[k][1].summary["step_time_s"]:
                best[k] = (w, r)
        w, r = run(sd, "direct")
        if r.summary["wall_time_s"] < best_d[1].summary["wall_time_s"]:
            best_d = (w, r)
    rows = [(label, kw, b) for (label, kw), b in zip(cases, best)]


    # what the master does before every macro step when rollback is possible: save the state
    # of every FMU (and free it after the step), timed directly on the running system
    sc = load_scenario(tmp / f"cosim-{F}-4-gs.toml")
    best_state = math.inf
    with sc.system(unzip_dir=unzip) as system:
        system.step_to(20 * TM)
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(1000):
                system.free_state(system.get_state())
            best_state = min(best_state, (time.perf_counter() - t0) / 1000)

    # agreement of the default co-simulation with direct on the recorded grid
    wd, rd = best_d
    rc = rows[0][2][1]
    Cr = P.clearance
    same_grid = np.array_equal(rc.time, rd.time)
    dev = math.nan
    if same_grid:
        dev = max(float(np.max(np.abs(rc[f"gear.{k}"] - rd[f"gear.{k}"])))
                  for k in ("u1", "v1", "u2", "v2")) / Cr
    return dict(TM=TM, Np=Np, direct=best_d, rows=rows, advance=best_adv, dev=dev,
                same_grid=same_grid, state=best_state, label=_label(F))


def report_cosim(res, repeat):
    Np = res["Np"]
    wd, rd = res["direct"]
    d_int = rd.summary["wall_time_s"]
    print(f"\nPart 1: motor + GearPair6 + load, Omega1 = {OMEGA1}, constant torques, {Np} mesh "
          f"periods (last 200 recorded), Gauss-Seidel unless noted; best of {repeat} rounds "
          f"over all cases (direct: best of {repeat + 3}).")
    print("'stepping' = co-simulation macro steps incl. recording (summary step_time_s); "
          "direct = the monolithic simulate (summary wall_time_s);")
    print("'run_scenario' = the whole call (FMU instantiation, files, output evaluation).")
    hdr = (f"{'case':28s} {'macro steps':>11s} {'stepping':>9s} {'/ direct':>9s} "
           f"{'per mesh period':>16s} {'per macro step':>15s} {'run_scenario':>13s} {'/ direct':>9s}"
           f" {'rejections':>10s}")
    print(hdr)
    print("-" * len(hdr))
    print(f"{'direct (GearPair6.simulate)':28s} {'-':>11s} {d_int:8.3f}s {1.0:8.1f}x "
          f"{d_int / Np * 1e6:13.0f} us {'-':>15s} {wd:12.3f}s {1.0:8.1f}x {'-':>10s}")
    for label, kw, (w, r) in res["rows"]:
        s = r.summary
        st = s["step_time_s"]
        print(f"{label:28s} {s['steps']:11d} {st:8.3f}s {st / d_int:8.1f}x "
              f"{st / Np * 1e6:13.0f} us {st / s['steps'] * 1e6:12.1f} us {w:12.3f}s "
              f"{w / wd:8.1f}x {s['rejections']:10d}")
    _, _, (w, r) = res["rows"][0]
    ratio = r.summary["step_time_s"] / d_int
    ok = ratio <= COSIM_TARGET
    print(f"target: co-simulation at the default step <= {COSIM_TARGET:.0f}x direct: "
          f"{'MET' if ok else 'NOT MET'} ({ratio:.1f}x)")
    if res["same_grid"]:
        print(f"check: max |u, v (cosim {res['label']}) - u, v (direct)| over the recorded samples = "
              f"{res['dev']:.1e} Cr (constant torques: the zero-order hold is exact; what is left "
              "is integration error, grown over the whirl orbit)")

    s = r.summary
    n = s["steps"]
    adv = res["advance"]
    s0 = res["rows"][1][2][1].summary          # the same without rollback support

    def parts(s):
        f = s["fmus"]
        do = {k: f[k]["do_step_s"] for k in ("gear", "motor", "load")}
        ex = {k: f[k]["exchange_s"] for k in ("gear", "motor", "load")}
        rest = s["step_time_s"] - sum(do.values()) - sum(ex.values())
        return do, ex, rest
    do, ex, rest = parts(s)
    do0, ex0, rest0 = parts(s0)
    st, st0 = s["step_time_s"], s0["step_time_s"]
    print(f"\nwhere the time of the default case goes ({n} macro steps, us per macro step; last "
          "column: the same run with max_rejections = 0):")
    hdr2 = (f"{'':34s} {'gear':>7s} {'motor':>7s} {'load':>7s} {'all':>7s} {'share':>6s} "
            f"{'max_rej=0':>10s}")
    print(hdr2)
    print("-" * len(hdr2))

    def line(name, vals, total, total0):
        cells = " ".join(f"{v / n * 1e6:7.1f}" if v is not None else f"{'':7s}" for v in vals)
        print(f"{name:34s} {cells} {total / n * 1e6:7.1f} {100 * total / st:5.0f}% "
              f"{total0 / n * 1e6:10.1f}")
    line("doStep body (in-process)", [adv, None, None], adv, adv)
    line("doStep: FMU wrapper + fmpy call", [do["gear"] - adv, do["motor"], do["load"]],
         sum(do.values()) - adv, sum(do0.values()) - adv)
    line("get/set (batched exchange)", [ex["gear"], ex["motor"], ex["load"]], sum(ex.values()),
         sum(ex0.values()))
    sv = res["state"] * s["checkpoints"]
    line("rollback checkpoints saved + freed", [None, None, None], sv, 0.0)
    line("master: loop, recording", [None, None, None], rest - sv, rest0)
    line("total", [None, None, None], st, st0)
    print(f"(checkpoint: System.get_state() + free_state() of the 3 FMUs timed directly, "
          f"{res['state'] * 1e6:.1f} us, made {s['checkpoints']} times (every "
          f"checkpoint_interval macro steps when max_rejections > 0). 'doStep body': the "
          "GearPair6 definition's step() run in this process on the same steps: DOP853 "
          "integration, section events, mesh-force samples. Direct integration of the same "
          f"span: {res['direct'][1].summary['wall_time_s'] / n * 1e6:.1f} us per macro-step "
          "interval; the body costs more because every macro step ends an internal step "
          "there and each call adds its own overhead)")
    return ok


# ------------------------------------------------------------------------------ sweeps
def _warm_worker():
    """Load the numba kernels in a worker (cache) before timing."""
    from gearfmu.sweep import GearPair5Point
    GearPair5Point(transient=2, n_points=2)(0.1, None)
    return os.getpid()


class _PointSweep:
    """A run_sweep of GearPair5Point over the bench's Omega1 values, up and down."""

    def __init__(self, point, values):
        self.point, self.values = point, values

    def __call__(self, out_dir, scheduler, resume=False):
        from gearfmu.sweep import run_sweep
        return run_sweep(self.point, self.values, out_dir=out_dir, directions=("up", "down"),
                         continuation=True, parameter="Omega1", scheduler=scheduler,
                         resume=resume, progress=False)


class _ScenarioSweep:
    """The [sweep] of a shipped scenario, as `gearfmu run` does it."""

    def __init__(self, path):
        from gearfmu.scenario.load import load_scenario
        self.scenario = load_scenario(path)

    def __call__(self, out_dir, scheduler, resume=False):
        import shutil as _sh
        from gearfmu.scenario.sweep import run_scenario_sweep
        if not resume:
            _sh.rmtree(out_dir, ignore_errors=True)
        return run_scenario_sweep(self.scenario, out_dir, scheduler=scheduler, progress=False)


def bench_sweep(args, tmp):
    import numpy as np
    from distributed import Client, LocalCluster

    from gearfmu.sweep import GearPair5Point, run_sweep

    values = [float(v) for v in np.linspace(0.05, 0.3, args.sweep_values)]
    root = pathlib.Path(__file__).resolve().parents[1]
    cases = {"speed-sweep.toml as shipped": _ScenarioSweep(root / "scenarios" / "speed-sweep.toml"),
             "heavy (1200 + 400 periods)": _PointSweep(
                 GearPair5Point(transient=1200, n_points=400), values),
             "small (300 + 100 periods)": _PointSweep(GearPair5Point(), values)}
    out = {}
    # imports of the client side (matplotlib for the diagram, ...) paid before timing
    run_sweep(GearPair5Point(transient=2, n_points=20), values[:2], out_dir=tmp / "sweep-warm",
              directions=("up", "down"), scheduler="synchronous", resume=False, progress=False)
    for k, (label, case) in enumerate(cases.items()):     # reference: in this process, no dask
        d = tmp / f"sweep-0-{k}"
        t1 = time.perf_counter()
        res = case(d, "synchronous")
        out[(0, label)] = dict(wall=time.perf_counter() - t1, res=res,
                               busy=sum(r.elapsed for r in res.records), n=len(res.records))
    # both clusters at once, and rounds over (case, cluster): a passing load on the machine
    # then hits a run of each, not all runs of one cluster size (idle clusters cost ~4 % of a
    # core each)
    clusters, start = {}, {}
    try:
        for nw in (1, 2):
            t0 = time.perf_counter()
            cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR)
            client = Client(cluster)
            clusters[nw] = (cluster, client)
            client.run(_warm_worker)
            start[nw] = time.perf_counter() - t0
        best = {}
        for _ in range(args.sweep_repeat):
            for k, (label, case) in enumerate(cases.items()):
                for nw in (1, 2):
                    client = clusters[nw][1]
                    d = tmp / f"sweep-{nw}-{k}"
                    cpu0 = client.run(time.process_time)
                    c0 = time.process_time()
                    t1 = time.perf_counter()
                    res = case(d, client)
                    wall = time.perf_counter() - t1
                    c1 = time.process_time()
                    cpu1 = client.run(time.process_time)
                    if (nw, label) not in best or wall < best[nw, label][0]:
                        # CPU the workers got: 1 per worker = a core each for the whole run
                        best[nw, label] = (wall, res, [(cpu1[q] - cpu0[q]) / wall for q in cpu0],
                                           (c1 - c0) / wall)
        for k, (label, case) in enumerate(cases.items()):
            for nw in (1, 2):
                client = clusters[nw][1]
                d = tmp / f"sweep-{nw}-{k}"
                wall, res, wcpu, ccpu = best[nw, label]
                # the serial tail: tables and diagram of the finished sweep (resume = reuse
                # every stored point; nothing is computed, no task is submitted)
                t2 = time.perf_counter()
                case(d, client, resume=True)
                tail = time.perf_counter() - t2
                branch_busy = {b: sum(r.elapsed for r in res.records if r.branch == b)
                               for b in ("up", "down")}
                out[(nw, label)] = dict(wall=wall, start=start[nw], res=res, tail=tail,
                                        wcpu=wcpu, ccpu=ccpu, load=os.getloadavg()[0],
                                        busy=sum(r.elapsed for r in res.records),
                                        branch_busy=branch_busy, n=len(res.records),
                                        failed=sum(not r.ok for r in res.records))
    finally:
        for cluster, client in clusters.values():
            client.close()
            cluster.close()
    return values, cases, out


def report_sweep(values, points, out):
    print(f"\nPart 2: sweeps with continuation up and down on a LocalCluster, warm workers; "
          "wall times: best of --sweep-repeat runs. Cases: the [sweep] of "
          "scenarios/speed-sweep.toml as `gearfmu run` does it, and run_sweep(GearPair5Point) "
          f"over {len(values)} Omega1 values {values[0]:g}..{values[-1]:g} with heavy and "
          "small points;")
    print("'in-process' = scheduler='synchronous' (no dask); 'busy' = sum of the point "
          "functions' own times (1 worker); 'overhead/pt' = (workers x wall - busy) / points;")
    print("'same labels': the classification of every point agrees between the three runs; "
          "'tail': writing sweep.csv, poincare.csv and bifurcation.png at the end (serial, in "
          "the client; timed as a resume of the finished sweep, 1 worker).")
    hdr = (f"{'sweep':28s} {'points':>6s} {'in-process':>10s} {'1 worker':>9s} "
           f"{'2 workers':>10s} {'speed-up':>9s} {'busy':>8s} {'overhead/pt 1|2':>16s} "
           f"{'failed':>6s} {'same labels':>11s} {'tail':>6s} {'speed-up w/o tail':>17s}")
    print(hdr)
    print("-" * len(hdr))
    ok = True
    for label in points:
        a, b = out[(1, label)], out[(2, label)]
        sp = a["wall"] / b["wall"]
        ok &= sp >= SWEEP_TARGET
        z = out[(0, label)]
        same = ([r.label for r in a["res"].records] == [r.label for r in b["res"].records]
                == [r.label for r in z["res"].records])
        o1 = (a["wall"] - a["busy"]) / a["n"] * 1e3
        o2 = (2 * b["wall"] - b["busy"]) / b["n"] * 1e3
        print(f"{label:28s} {a['n']:6d} {z['wall']:9.2f}s {a['wall']:8.2f}s {b['wall']:9.2f}s {sp:8.2f}x "
              f"{a['busy']:7.2f}s {o1:6.1f} | {o2:5.1f} ms {a['failed']:6d} {str(same):>11s} "
              f"{a['tail']:5.2f}s {(a['wall'] - a['tail']) / (b['wall'] - b['tail']):16.2f}x")
    print("\nthe point functions' own times in each run (busy, s): with 2 workers both cores "
          "compute at once, and on this VM each point then takes longer (shared core "
          "resources), which no scheduling recovers:")
    for label in points:
        print(f"  {label:28s} 1 worker {out[(1, label)]['busy']:.2f} s, 2 workers "
              f"{out[(2, label)]['busy']:.2f} s ({out[(2, label)]['busy'] / out[(1, label)]['busy']:.2f}x)")
    print("\nthe chains bound the speed-up: the two branches are sequential chains of "
          "different length, so 2 workers cannot beat (busy of both) / (busy of the longer) "
          "(1 worker's point times):")
    for label in points:
        bb = out[(1, label)]["branch_busy"]
        print(f"  {label:28s} up {bb['up']:.2f} s, down {bb['down']:.2f} s: bound "
              f"{sum(bb.values()) / max(bb.values()):.2f}x")
    print("\nCPU each worker process got during the timed run (CPU s / wall s; 1.0 = a core "
          "of its own throughout), the client + scheduler process, and the 1-min load average "
          "after the run:")
    for label in points:
        for nw in (1, 2):
            o = out[(nw, label)]
            print(f"  {label:28s} {nw} worker(s): workers "
                  + ", ".join(f"{c:.2f}" for c in o["wcpu"])
                  + f"; client {o['ccpu']:.2f}; load {o['load']:.2f}")
    print(f"(cluster start + worker warm-up, not timed: 1 worker "
          f"{out[(1, next(iter(points)))]['start']:.1f} s, 2 workers "
          f"{out[(2, next(iter(points)))]['start']:.1f} s)")
    print(f"target: >= {SWEEP_TARGET}x on 2 workers: {'MET' if ok else 'NOT MET'}")
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=1000, help="mesh periods (1000)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="rounds of co-simulation runs over all cases, best kept per case (3)")
    ap.add_argument("--fmu-dir", default=None,
                    help="take the FMUs from here (default: build the current tree into a "
                         "temporary directory)")
    ap.add_argument("--sweep-values", type=int, default=16, help="Omega1 values of the sweep (16)")
    ap.add_argument("--sweep-repeat", type=int, default=5,
                    help="rounds over every sweep on both clusters, best kept (5)")
    ap.add_argument("--no-sweep", action="store_true", help="skip part 2")
    ap.add_argument("--no-cosim", action="store_true", help="skip part 1")
    args = ap.parse_args(argv)
    print("command:", shlex.join([sys.executable, *sys.argv]))
    print(f"load average before the run {os.getloadavg()[0]:.2f} (2 cores: other processes "
          "inflate the times, and the 2-worker sweep most)")
    T0 = time.perf_counter()
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="gearfmu-bench-cosim-"))
    status = 0
    try:
        if not args.no_cosim:
            res = bench_cosim(args, tmp)
            status |= 0 if report_cosim(res, args.repeat) else 1
        if not args.no_sweep:
            values, points, out = bench_sweep(args, tmp)
            status |= 0 if report_sweep(values, points, out) else 2
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\ntotal benchmark time {time.perf_counter() - T0:.0f} s")
    print("exit status: bit 1 = co-simulation target not met, bit 2 = sweep target not met")
    return status


if __name__ == "__main__":
    from gearfmu.fmi.process import run_and_exit
    run_and_exit(main)
