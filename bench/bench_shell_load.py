"""Load time of the pythonfmu kernel FMUs (GearPair6, FlexibleTrain): a fresh process that
loads the FMU with fmpy (as another tool would: gearfmu not imported, the FMU runs its
bundled copy), instantiates it, initialises it and takes 10 communication steps.

Three runs per FMU, each in a fresh interpreter, wall and CPU time (children included):

* ``numba in process``: ``GEARFMU_CACHE_DIR=""`` (no kernel cache): the shell compiles
  its kernels with numba in the process, as every process did before the kernel library;
* ``first load``: an empty kernel cache: the kernels are compiled in a child process,
  linked into a library and filed in the cache;
* ``second load``: the same cache again: the library is loaded.

``python bench/bench_shell_load.py [--fmu-dir DIR] [--models GearPair6 FlexibleTrain]``
(the pythonfmu FMUs are built into DIR if absent). Several minutes on a loaded machine.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_RUN = """
import os, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
unzip = extract(path)
s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="bench")
s.instantiate()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
h = float(md.defaultExperiment.stepSize or 1e-3) if md.defaultExperiment else 1e-3
t = 0.0
for _ in range(10):
    s.doStep(t, h)
    t += h
sys.stdout.flush()
os._exit(0)      # the pythonfmu finaliser may abort at interpreter exit (docs/fmus.md)
"""


def _timed(fmu: Path, env: dict) -> tuple[float, float]:
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-c", _RUN, str(fmu)], env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.monotonic() - t0
    if status != 0:
        raise SystemExit(f"loading {fmu} failed (status {status})")
    return wall, usage.ru_utime + usage.ru_stime


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", type=Path, default=None)
    ap.add_argument("--models", nargs="+", default=["GearPair6", "FlexibleTrain"])
    args = ap.parse_args(argv)
    fmu_dir = args.fmu_dir or Path(tempfile.mkdtemp(prefix="gearfmu_bench_shell_"))
    fmus = {}
    for model in args.models:
        fmus[model] = fmu_dir / f"{model}.fmu"
        if not fmus[model].is_file():
            from gearfmu.fmi.build import build_fmu
            fmus[model] = build_fmu(model, fmu_dir, backend="pythonfmu")
    print(f"{'model':14} {'run':18} {'wall s':>8} {'CPU s':>8}")
    for model, fmu in fmus.items():
        with tempfile.TemporaryDirectory(prefix="gearfmu_bench_cache_") as cache:
            runs = [("numba in process", ""), ("first load", cache), ("second load", cache)]
            for name, cache_dir in runs:
                env = dict(os.environ, GEARFMU_CACHE_DIR=cache_dir)
                wall, cpu = _timed(fmu, env)
                print(f"{model:14} {name:18} {wall:8.1f} {cpu:8.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
