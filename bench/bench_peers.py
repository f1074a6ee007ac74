"""gearfmu's co-simulation master against two engines nobody here wrote, libcosim
(libcosimpy) and Ecos (ecospy), on the same FMUs (issue 13).

Run from the repository root (needs ``pip install -e ".[peers]"``)::

    python bench/bench_peers.py [--steps 2000] [--repeat 3] [--fmu-dir DIR]

The nominal drivetrain of ``scenarios/nominal.toml`` (Motor + GearPair6 + Load, one
communication step per mesh period T_M), ``--steps`` macro steps, in one run:

* **gearfmu**: :class:`gearfmu.cosim.System` (Gauss-Seidel, as the scenario says), the
  FMUs through fmpy in this process;
* **libcosim**: the SSP from ``gearfmu export-ssp``, ``CosimExecution.from_ssp_file`` with
  the step from the archive (fixed-step Jacobi; its clock truncates T_M to 313429 ns), with
  a last-value observer (it reads every variable of every FMU after each step: 70+ for
  GearPair6) for the whole run, and attached for the last step only;
* **Ecos**: the same SSP, ``EcosSimulation(step_size, ssp_path=...)`` (fixed-step Jacobi);
* **Ecos proxyfmu**: Ecos's API with each FMU in its own process.

Each engine runs in a child process (:func:`gearfmu.peers.run_subprocess`). Timed: steps
2 to N, best of ``--repeat`` runs; the first macro step apart (median): libcosim
initialises the FMUs inside it, and the engines extract the FMUs into fresh directories,
where the FMUs' numba kernels are compiled again on first use (gearfmu's master reuses its
extraction and the kernels' cache). "process" is the child's whole wall time (Python
start, FMU extraction, initialisation, all steps), median. With constant torques the Jacobi and Gauss-Seidel
schemes give the same results; the table's last column is the difference of u1 at the end
from gearfmu's master at the engine's own step.
"""
from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fmu-dir", default=None, help="directory with Motor/GearPair6/Load.fmu "
                    "(default: build them from the current tree into a temporary directory)")
    a = ap.parse_args()

    from gearfmu import peers
    from gearfmu.fmi.build import build_fmu
    from gearfmu.scenario import export_ssp, load_scenario

    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench_peers_"))
    fmu_dir = pathlib.Path(a.fmu_dir) if a.fmu_dir else tmp / "fmus"
    if not a.fmu_dir:
        for n in ("Motor", "Load", "GearPair6"):
            build_fmu(n, fmu_dir)
    sc = load_scenario(ROOT / "scenarios" / "nominal.toml", fmu_dir=fmu_dir)
    n = a.steps
    h = sc.run.step
    ssp = export_ssp(sc, tmp / "nominal.ssp")
    read = ["gear.u1", "gear.omega1"]

    def master(step):
        best, first, end = float("inf"), [], None
        for _ in range(a.repeat):
            with sc.system(step=step, stop=None) as system:
                rec = system.recorder(read)
                t0 = time.perf_counter()
                system.step()
                t1 = time.perf_counter()
                for _k in range(n - 1):
                    system.step()
                best = min(best, time.perf_counter() - t1)
                first.append(t1 - t0)
                end = float(rec.recording()["gear.u1"][-1])
        return best, end, statistics.median(first)

    rows = []
    t_master, u1_master, first_master = master(h)
    rows.append(("gearfmu master (fmpy, Gauss-Seidel)", t_master, first_master, None, 0.0))
    ref_ns = {h: u1_master}

    def engine_row(label, spec, ref_step):
        walls, firsts, procs, res = [], [], [], None
        for _ in range(a.repeat):
            w0 = time.perf_counter()
            rc, res, out = peers.run_subprocess(spec, cwd=tmp)   # proxyfmu writes logs/
            procs.append(time.perf_counter() - w0)
            if rc != 0 or res is None:
                print(f"{label}: failed (exit {rc})\n{out[-2000:]}", file=sys.stderr)
                return
            walls.append(res["wall_time"])
            firsts.append(res["first_step_time"])
        if ref_step not in ref_ns:
            ref_ns[ref_step] = master(ref_step)[1]
        rows.append((label, min(walls), statistics.median(firsts), statistics.median(procs),
                     res["values"]["gear.u1"] - ref_ns[ref_step]))

    ns = int(h * 1e9) * 1e-9        # libcosim truncates the SSP's step to whole nanoseconds
    for eng, label, spec, ref in (
            ("libcosim", "libcosim (SSP)", dict(engine="libcosim", route="ssp", ssp=str(ssp),
                                                steps=n, read=read), ns),
            ("libcosim", "libcosim (SSP), observer on the last step only",
             dict(engine="libcosim", route="ssp", ssp=str(ssp), steps=n, read=read,
                  observe="last"), ns),
            ("ecos", "Ecos (SSP)", dict(engine="ecos", route="ssp", ssp=str(ssp), steps=n,
                                        read=read), h),
            ("ecos", "Ecos proxyfmu (API)", dict(
                engine="ecos", route="api", proxy=True, step=h, steps=n, read=read,
                components=[{"name": e.name, "path": str(e.path),
                             "parameters": dict(e.parameters)} for e in sc.fmus.values()],
                connections=[str(c) for c in sc.connections]), h)):
        try:
            (peers.setup_libcosim if eng == "libcosim" else peers.setup_ecos)()
        except peers.PeerUnavailable as e:
            print(f"{label}: skipped ({e})", file=sys.stderr)
            continue
        engine_row(label, spec, ref)

    print(f"nominal drivetrain (Motor + GearPair6 + Load), {n} macro steps of T_M = "
          f"{h * 1e6:.4f} us, best of {a.repeat}\n")
    print(f"| host | steps 2-{n} [s] | per macro step [us] | ratio to gearfmu | first step [s] "
          "| process [s] | u1 at end minus master at the same step [m] |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for label, wall, first, proc, du in rows:
        print(f"| {label} | {wall:.3f} | {wall / (n - 1) * 1e6:.0f} | {wall / t_master:.2f} | "
              f"{first:.2f} | {'-' if proc is None else f'{proc:.1f}'} | {du:.1e} |")
    return 0


if __name__ == "__main__":
    from gearfmu.fmi.process import run_and_exit
    run_and_exit(main)
