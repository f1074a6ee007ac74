"""How fast the command line starts and runs the nominal scenario, and what the frequency
response costs against a direct run (issue 27 items 3 and 4).

Run from the repository root, with the FMUs built (``gearfmu build``)::

    python bench/bench_cli.py [--repeat 7] [--fmu-dir fmus] [--baseline PYTHON]
                              [--response-repeat 3]

Prints, in one run, the process wall time (and the CPU time, user + system, of the child)
of

1. the bare interpreter start-up, ``python -c pass``;
2. ``python -c "import gearfmu"``;
3. ``gearfmu --help``;
4. ``gearfmu run nominal --out <tmp> --overwrite`` (the FMUs already built, progress shown:
   it loads and checks the scenario, co-simulates 0.07 s of its three native FMUs, runs the
   four analyses and writes their figures),

each the median of ``--repeat`` rounds after one warm-up round (page cache, numba's cache),
with its ratio to the bare interpreter of the same rounds. The commands run in turn within
each round, so a load that changes during the run affects them alike: on a machine shared
with other work the ratios (and the CPU times) are the figures to compare, the wall times
vary with the load (printed, from ``os.getloadavg``). Targets (issue 27): ``run nominal``
<= 1.2 s, ``--help`` <= 0.3 s of wall time on an otherwise idle 2-core machine.

``--baseline PYTHON``: also run commands 2-4 with another environment's interpreter (and
its ``gearfmu`` script), e.g. one with an earlier checkout of gearfmu installed, in the same
rounds: the before and after of a change from one run.

The children run with bytecode writing on (``PYTHONDONTWRITEBYTECODE`` removed from their
environment), so that the warm-up round leaves the ``.pyc`` files an installed package has:
without them every run compiles gearfmu's sources again (about 0.1 s CPU).

Then, unless ``--response-repeat 0``, the frequency response against a direct run (issue 27
item 4), each environment in a child process of its own (``--response-child``) that times,
in that one process and after a warm-up (numba's cache loaded), per round:

* the direct run: ``GearPair5`` of the nominal set at Omega1 = 0.15 (the nominal speed),
  3000 mesh periods from its static state, output at the end only; timed before and after
  the analyses of the round, their mean is the round's denominator;
* the nominal n = 1 branch: ``frequency_response(GearPairParams(), (0.05, 0.3),
  switch_flips=False)`` (start orbit, continuation, bifurcations, orbit measures: the branch
  of ``bench_variational.py`` and ``bench_branch.py``);
* the branches of ``gearfmu frequency-response`` (nominal set): ``frequency_response(
  GearPairParams(), (0.015, 0.2), max_period_multiple=2)``, the n = 1 branch and the n = 2
  branches switched onto at its flips, as :func:`gearfmu.commands.response_command` calls it;
* the whole command, ``response_command(None, <tmp>)``: those branches, the linearised
  model's branch, the onset speed, the CSV files and the figure.

CPU time (``time.process_time``) and wall time, median over ``--response-repeat`` rounds
(default 3), with the ratio to the direct run of the same round. Target (issue 27): the
branch <= 2.5x the 3000-mesh-period direct run.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NEEDED = ("GearPair6", "Motor", "Load")        # the FMUs of scenarios/nominal.toml
#: the children's environment: bytecode written (and then read) as in a user's installation
CHILD_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
N_PERIODS = 3000                                # the direct run of the response comparison


def gearfmu_command(python: str) -> list[str]:
    """The console script next to interpreter `python` (what a user runs), else ``-m``."""
    script = Path(python).with_name("gearfmu")
    if script.is_file():
        return [str(script)]
    return [python, "-m", "gearfmu.cli"]


def gearfmu_cases(python: str, out: Path, fmu_dir: Path, tag: str = "") -> list:
    """(label, command, target [s] or None) of commands 2-4 for interpreter `python`."""
    g = gearfmu_command(python)
    return [
        (f'python -c "import gearfmu"{tag}', [python, "-c", "import gearfmu"], None),
        (f"gearfmu --help{tag}", g + ["--help"], None if tag else 0.3),
        (f"gearfmu run nominal{tag}", g + ["run", "nominal", "--out", str(out), "--overwrite",
                                           "--fmu-dir", str(fmu_dir)],
         None if tag else 1.2),
    ]


def timed(cmd: list[str], cwd: Path) -> tuple[float, float]:
    """(wall [s], CPU user + system [s]) of one child process; fails on a non-zero status."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       env=CHILD_ENV)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit status {p.returncode}\n"
                         f"{p.stderr.decode(errors='replace')}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def uptime() -> str:
    """The load as ``uptime`` prints it (``os.getloadavg`` where there is no uptime)."""
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


RESPONSE_CASES = ("n = 1 branch, Omega1 0.05-0.3",
                  "gearfmu frequency-response: branches (n = 1, n = 2), 0.015-0.2",
                  "gearfmu frequency-response: whole command")


def response_child(rounds: int) -> dict:
    """In this process: per round the direct run, the three analyses, the direct run again;
    {case: [(cpu, wall), ...]} with ``"direct"`` the mean of each round's two direct runs."""
    import numpy as np

    from gearfmu.analysis import frequency_response
    from gearfmu.commands import response_command
    from gearfmu.models.gearpair import GearPair5
    from gearfmu.physics.params import GearPairParams

    P = GearPairParams()
    model = GearPair5(P, omega1=0.15 * P.omega0)
    x0, t_end = model.static_state(), N_PERIODS * model.mesh_period
    tmp = Path(tempfile.mkdtemp(prefix="bench-response-"))
    cases = {
        "direct": lambda: model.simulate(x0, (0.0, t_end), t_eval=np.array([t_end])),
        RESPONSE_CASES[0]: lambda: frequency_response(P, (0.05, 0.3), switch_flips=False,
                                                      progress=False),
        RESPONSE_CASES[1]: lambda: frequency_response(P, (0.015, 0.2), max_period_multiple=2,
                                                      progress=False),
        RESPONSE_CASES[2]: lambda: response_command(None, tmp / "response", progress=False),
    }

    def clock(fn):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        return time.process_time() - c0, time.perf_counter() - w0

    # warm-up: numba's cache loaded, every code path run once
    model.simulate(x0, (0.0, 5 * model.mesh_period))
    frequency_response(P, (0.05, 0.052), switch_flips=False, progress=False, transient=5)
    out = {name: [] for name in cases}
    import warnings
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # the branches' monodromy-check warnings
            for _ in range(rounds):
                first = clock(cases["direct"])
                for name in RESPONSE_CASES:
                    out[name].append(clock(cases[name]))
                last = clock(cases["direct"])
                out["direct"].append(tuple((a + b) / 2 for a, b in zip(first, last)))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def response_rounds(python: str, rounds: int) -> dict:
    """:func:`response_child` run by interpreter `python` (this file, its gearfmu)."""
    p = subprocess.run([python, str(Path(__file__).resolve()), "--response-child",
                        str(rounds)], cwd=tempfile.gettempdir(), capture_output=True,
                       text=True, env=CHILD_ENV)
    if p.returncode != 0:
        raise SystemExit(f"{python} --response-child: exit status {p.returncode}\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def print_response(results: dict, rounds: int) -> None:
    print(f"\nfrequency response against a direct run of {N_PERIODS} mesh periods (GearPair5, "
          f"nominal set, Omega1 = 0.15), each environment in one process, median of {rounds} "
          "rounds; ratio = analysis / direct run of the same round")
    print("| environment | analysis | CPU [s] | CPU / direct | wall [s] | wall / direct | "
          "target |")
    print("|---|---|---:|---:|---:|---:|---|")
    for env, res in results.items():
        dc = [c for c, _ in res["direct"]]
        dw = [w for _, w in res["direct"]]
        print(f"| {env} | direct run, {N_PERIODS} T_M | {statistics.median(dc):.3f} | 1.0 | "
              f"{statistics.median(dw):.3f} | 1.0 | |")
        for i, name in enumerate(RESPONSE_CASES):
            c = [x for x, _ in res[name]]
            w = [x for _, x in res[name]]
            rc = statistics.median([a / b for a, b in zip(c, dc)])
            rw = statistics.median([a / b for a, b in zip(w, dw)])
            tgt = "<= 2.5x" if i == 0 else ""
            print(f"| {env} | {name} | {statistics.median(c):.3f} | {rc:.2f} | "
                  f"{statistics.median(w):.3f} | {rw:.2f} | {tgt} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="timed rounds (median; default 7)")
    ap.add_argument("--fmu-dir", default=str(ROOT / "fmus"),
                    help="folder holding the built FMUs (default ./fmus)")
    ap.add_argument("--baseline", default=None, metavar="PYTHON",
                    help="also time the gearfmu commands with this interpreter's gearfmu")
    ap.add_argument("--response-repeat", type=int, default=3,
                    help="rounds of the frequency-response comparison (0: skip it; default 3)")
    ap.add_argument("--response-child", type=int, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.response_child is not None:
        print(json.dumps(response_child(a.response_child)))
        return 0
    fmu_dir = Path(a.fmu_dir).resolve()
    missing = [n for n in NEEDED if not (fmu_dir / f"{n}.fmu").is_file()]
    if missing:
        raise SystemExit(f"{fmu_dir}: missing {', '.join(m + '.fmu' for m in missing)}; "
                         "build them first (gearfmu build)")
    out = Path(tempfile.mkdtemp(prefix="bench-cli-"))
    py = sys.executable
    cases = [("python -c pass", [py, "-c", "pass"], None)]
    cases += gearfmu_cases(py, out / "nominal", fmu_dir)
    if a.baseline:
        cases += gearfmu_cases(a.baseline, out / "nominal-baseline", fmu_dir, " (baseline)")
    walls = {name: [] for name, _, _ in cases}
    cpus = {name: [] for name, _, _ in cases}
    load0, up0 = os.getloadavg(), uptime()
    try:
        for rnd in range(a.repeat + 1):
            for name, cmd, _ in cases:
                wall, cpu = timed(cmd, out)   # not the source tree: -c imports from cwd
                if rnd:                          # round 0 warms the caches
                    walls[name].append(wall)
                    cpus[name].append(cpu)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    load1, up1 = os.getloadavg(), uptime()
    base_w = statistics.median(walls[cases[0][0]])
    base_c = statistics.median(cpus[cases[0][0]])
    print(f"bench_cli: median of {a.repeat} rounds; load average {load0[0]:.1f} at the start, "
          f"{load1[0]:.1f} at the end ({os.cpu_count()} CPUs); python {sys.version.split()[0]}")
    print(f"uptime before: {up0}\nuptime after:  {up1}")
    print(f"| command | wall [s] | wall / bare | CPU [s] | CPU / bare | target (idle machine) |")
    print("|---|---:|---:|---:|---:|---|")
    for name, _, target in cases:
        w, c = statistics.median(walls[name]), statistics.median(cpus[name])
        tgt = f"<= {target} s wall" if target else ""
        print(f"| `{name}` | {w:.3f} | {w / base_w:.1f} | {c:.3f} | {c / base_c:.1f} | {tgt} |")
    if a.response_repeat > 0:
        envs = {"this tree": py, **({"baseline": a.baseline} if a.baseline else {})}
        results = {}
        for env, python in envs.items():
            results[env] = response_rounds(python, a.response_repeat)
        print(f"uptime: {uptime()}")
        print_response(results, a.response_repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
