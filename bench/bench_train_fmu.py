"""The flexible-train co-simulation at one communication step per mesh period against T_M/16
(issue 14): Motor + FlexibleTrain (CMS-reduced, 26 DOF) + Load with gearfmu's master.

Run from the repository root::

    python bench/bench_train_fmu.py [--periods 300] [--repeat 3] [--backend native]
                                    [--fmu-dir DIR]

Two drivetrains, each at the steps T_M (the default of scenarios/flexible-train.toml since
the FMU reports its Poincare section and mesh-force extremes) and T_M/16 (its step before),
in the same process, warm (FMUs built or taken from ``--fmu-dir``, extracted once into a
stable directory, a first run discarded), best of ``--repeat`` rounds over all cases:

* ``nominal``: scenarios/flexible-train.toml's system (constant, balanced torques, so the
  zero-order hold is exact and both steps compute the same motion);
* ``coupled``: Motor law 2 (M_stall = 2 M10, omega_noload = 1671 rad/s) and Load
  M20 = 4 N m + 1e-4 omega^2, both torques depending on the train's speeds (the zero-order
  hold's first-order coupling error, tests/test_train_fmu_outputs.py), with the error of
  omega1 and u1 at the points every T_M against ``mode = "direct"`` (one ReducedTrain
  integration with the laws inside, no zero-order hold), which is timed too.

The table gives the wall time per mesh period and its ratio to the run at T_M/16, for the
section and extreme outputs the number of section crossings (the same at both steps) and
the largest F_mesh_max over the run (at T_M: 16 samples per mesh period inside each step; at
T_M/16: the step ends, the same instants).
"""
from __future__ import annotations

import argparse
import logging
import math
import pathlib
import sys
import tempfile
import time

W0 = 4176.36358875631
OMEGA1 = 626.4545383134464            # scenarios/flexible-train.toml, Omega1 = 0.15
TM = 2 * math.pi / (32 * OMEGA1)
CR = 76.2e-6
M10 = 10.571394630814554
M20 = 21.142789261629108
SYSTEMS = {
    "nominal": (f"{{ law = 1, M0 = {M10!r} }}", f"{{ M20 = {M20!r}, a = 0.0 }}"),
    "coupled": (f"{{ law = 2, M_stall = {2 * M10!r}, omega_noload = 1671.0 }}",
                "{ M20 = 4.0, a = 1.0e-4 }"),
}
RECORD = ("train.omega1", "train.u1", "train.n_section", "train.F_mesh_max")


def _text(name, fmus, system, frac, periods, mode="cosim"):
    motor, load = SYSTEMS[system]
    return f'''name = "{name}"
mode = "{mode}"
main = "train"
connections = ["motor.M -> train.M1", "train.omega_motor -> motor.omega",
               "load.M -> train.M2", "train.omega_load -> load.omega"]
[fmus.train]
path = "{fmus['FlexibleTrain']}"
parameters = {{ omega1_start = {OMEGA1!r} }}
[fmus.motor]
path = "{fmus['Motor']}"
parameters = {motor}
[fmus.load]
path = "{fmus['Load']}"
parameters = {load}
[run]
stop = {periods * TM!r}
step = {TM / frac!r}
record = [{", ".join(f'"{r}"' for r in RECORD)}]
'''


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=300, help="mesh periods per run")
    ap.add_argument("--repeat", type=int, default=3, help="rounds over all cases (best kept)")
    ap.add_argument("--backend", default="native", choices=("native", "pythonfmu"))
    ap.add_argument("--fmu-dir", help="take the FMUs from here instead of building them")
    a = ap.parse_args(argv)

    import numpy as np

    from gearfmu.scenario.load import load_scenario
    from gearfmu.scenario.run import run_scenario

    # the FMUs log that this process imported a gearfmu tree differing from the bundled
    # copy when files change during the run; not a result of the benchmark
    logging.getLogger("gearfmu.cosim.fmu").setLevel(logging.ERROR)
    with tempfile.TemporaryDirectory(prefix="bench-train-fmu-") as tmp:
        tmp = pathlib.Path(tmp)
        fmus = {}
        for name in ("FlexibleTrain", "Motor", "Load"):
            if a.fmu_dir:
                p = pathlib.Path(a.fmu_dir) / f"{name}.fmu"
                if not p.is_file():
                    raise SystemExit(f"{p} not found (run `gearfmu build`, or omit --fmu-dir)")
            else:
                from gearfmu.fmi.build import build_fmu
                p = pathlib.Path(build_fmu(name, tmp / "fmus", backend=a.backend))
            fmus[name] = p.resolve().as_posix()
        count = [0]

        def run(system, frac, mode="cosim"):
            count[0] += 1
            name = f"{system}-{frac}-{count[0]}"
            path = tmp / f"{name}.toml"
            path.write_text(_text(name, fmus, system, frac, a.periods, mode))
            sc = load_scenario(path)
            t0 = time.perf_counter()
            r = run_scenario(sc, tmp / name, progress=False, unzip_dir=tmp / "unzipped")
            return time.perf_counter() - t0, r

        run("nominal", 1)                                     # warm-up: extraction, loading
        run("nominal", 1, "direct")                           # numba kernels loaded
        cases = [(s, f) for s in SYSTEMS for f in (1, 16, "direct")]
        best = {c: math.inf for c in cases}
        results = {}
        for _ in range(a.repeat):
            for c in cases:
                s, f = c
                wall, r = run(s, 1, "direct") if f == "direct" else run(s, f)
                if wall < best[c]:
                    best[c], results[c] = wall, r
        ref = results["coupled", "direct"]

        def err(r, frac, var, scale):
            i = np.arange(0, len(r.time), 1 if frac == "direct" else frac)
            return float(np.max(np.abs(r[var][i] - ref[var]))) / scale

        print(f"Flexible-train co-simulation, {a.backend} FMUs, {a.periods} mesh periods, "
              f"best of {a.repeat} (same process)")
        print()
        print("| system | step | wall | per mesh period | ratio to T_M/16 | section crossings "
              "| max F_mesh_max | err omega1 [rad/s] | err u1 / Cr |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for s, f in cases:
            r = results[s, f]
            e = (f"{err(r, f, 'train.omega1', 1.0):.2e}", f"{err(r, f, 'train.u1', CR):.2e}") \
                if s == "coupled" and f != "direct" else ("-", "-")
            step = {1: "T_M", "direct": "direct"}.get(f, f"T_M/{f}")
            print(f"| {s} | {step} | {best[s, f]:.3f} s | "
                  f"{1e3 * best[s, f] / a.periods:.3f} ms | {best[s, f] / best[s, 16]:.2f}x | "
                  f"{int(r['train.n_section'][-1])} | {float(np.max(r['train.F_mesh_max'])):.2f} N "
                  f"| {e[0]} | {e[1]} |")
        print()
        print("err: against direct mode, at the points every T_M (first order in the step: the "
              "zero-order hold of the speed-dependent torques)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
