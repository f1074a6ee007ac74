"""A newcomer's first run (issue 25 item 1), stage by stage, in CPU time and wall time.

From a fresh clone of REPO at BRANCH in a new folder: ``python3 -m venv .venv``,
``.venv/bin/pip install -e .`` (the package cache warm), ``.venv/bin/gearfmu demo`` with an
empty object cache (every kernel compiles: ``GEARFMU_CACHE_DIR`` is a new folder of the work
folder), the demo again (FMUs built), and ``gearfmu build GearPair6 Motor Load --platforms
linux64`` with nothing changed. Each stage: wall time and CPU time (user + sys of the
process and every child it waited for, from ``getrusage(RUSAGE_CHILDREN)``), with the load
average before and after. With ``--children``, each FMU's compile child of the demo
(``python -m gearfmu.fmi.native.compile``, the environment the build gives it) is run once
more on its own for its CPU time.

On a shared machine wall time follows the load; CPU time much less (other jobs on the same
cores inflate it too: the same ``pip install`` took 29 s CPU at load 7 and 42 s at load 18).
The quiet-machine estimate of the first demo is its CPU time less the shorter of the two
lanes on 2 cores (GearPair6's compile child on one, Motor's and Load's on the other, as
``build_all`` schedules them): everything else, the parent's imports, links, packing and the
run included, is counted as if on the first core.

    python bench/bench_first_run.py [--repo PATH] [--branch BRANCH] [--work DIR] [--children]
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEMO_FMUS = ("GearPair6", "Motor", "Load")       # the FMUs scenarios/nominal.toml names


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _load() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def stage(rows: list, name: str, cmd: list, cwd: Path, env: dict) -> str:
    """Run `cmd`, append (name, wall, cpu, load before, load after) to `rows`; its output."""
    load0, cpu0, t0 = _load(), _cpu(), time.monotonic()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall, cpu = time.monotonic() - t0, _cpu() - cpu0
    if proc.returncode != 0:
        sys.exit(f"{name}: exit {proc.returncode}\n{proc.stdout[-2000:]}{proc.stderr[-4000:]}")
    rows.append((name, wall, cpu, load0, _load()))
    return proc.stdout + proc.stderr


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repo", default=str(Path(__file__).resolve().parents[1]))
    ap.add_argument("--branch", default=None, help="default: the repository's checked-out branch")
    ap.add_argument("--work", default=None, help="work folder (removed first; default: a new one)")
    ap.add_argument("--children", action="store_true",
                    help="also time each demo FMU's compile child on its own (CPU)")
    a = ap.parse_args()
    work = Path(a.work or tempfile.mkdtemp(prefix="gearfmu_first_run_"))
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    branch = a.branch or subprocess.run(["git", "-C", a.repo, "rev-parse", "--abbrev-ref", "HEAD"],
                                        capture_output=True, text=True, check=True).stdout.strip()
    clone = work / "clone"
    subprocess.run(["git", "clone", "-q", "-b", branch, a.repo, str(clone)], check=True)
    commit = subprocess.run(["git", "-C", str(clone), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True, check=True).stdout.strip()
    env = dict(os.environ, GEARFMU_CACHE_DIR=str(work / "objcache"))
    env.pop("NUMBA_CACHE_DIR", None)
    rows = []
    stage(rows, "python3 -m venv .venv", ["python3", "-m", "venv", ".venv"], clone, env)
    stage(rows, "pip install -e .", [".venv/bin/pip", "install", "-q", "-e", "."], clone, env)
    out = stage(rows, "gearfmu demo (first: builds its FMUs)", [".venv/bin/gearfmu", "demo"],
                clone, env)
    built = re.findall(r"gearfmu build: (\w+): built \S+ \(([\d.]+) s\)", out)
    stage(rows, "gearfmu demo (again)", [".venv/bin/gearfmu", "demo"], clone, env)
    stage(rows, "gearfmu build (nothing changed)", [".venv/bin/gearfmu", "build", *DEMO_FMUS,
                                                   "--platforms", "linux64"], clone, env)
    children, child_rows = {}, []
    if a.children:
        child_env = dict(env, NUMBA_CPU_NAME="generic", GEARFMU_NUMBA_CACHE="0")
        for name in DEMO_FMUS:
            stage(child_rows, name, [".venv/bin/python", "-m", "gearfmu.fmi.native.compile",
                                     f"fmus/{name}.py", str(work / f"{name}.json"),
                                     f"linux64={work / f'{name}.o'}"], clone, child_env)
            children[name] = child_rows[-1][2]
    print(f"bench_first_run: {branch} at {commit}; {os.cpu_count()} CPUs; python "
          f"{sys.version.split()[0]}\n")
    print("| stage | wall [s] | CPU [s] | load before / after |\n|---|---:|---:|---|")
    for name, wall, cpu, l0, l1 in rows:
        print(f"| `{name}` | {wall:.1f} | {cpu:.1f} | {l0} / {l1} |")
    for name, wall, cpu, l0, l1 in child_rows:
        print(f"| compile child of {name} alone | {wall:.1f} | {cpu:.1f} | {l0} / {l1} |")
    if built:
        print("\ndemo's FMU builds (wall from the build's start): "
              + ", ".join(f"{n} {s} s" for n, s in built))
    if len(children) > 1:
        demo_cpu = rows[2][2]
        lanes = (children["GearPair6"], children["Motor"] + children["Load"])
        print(f"\nquiet 2-core estimate of the first demo: its CPU {demo_cpu:.1f} s less the "
              f"shorter lane, which the second core takes, {min(lanes):.1f} s = "
              f"{demo_cpu - min(lanes):.1f} s (lanes: GearPair6 {lanes[0]:.1f} s, Motor + Load "
              f"{lanes[1]:.1f} s CPU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
