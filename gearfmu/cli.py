"""Command line of gearfmu.

``gearfmu demo``                  build the FMUs into ``./fmus`` if needed and run ``nominal``
``gearfmu build [--out DIR]``     build the FMUs into ``DIR`` (default ``./fmus``)
``gearfmu scenarios``             list the shipped scenarios with their descriptions
``gearfmu run [SCENARIO]``        run a scenario (co-simulation or direct; a paper scenario
                                  runs its study); default ``nominal``; writes
                                  ``results/<name>/``; a ``[sweep]`` section also runs the
                                  sweep on dask (``--scheduler ADDRESS``) into
                                  ``results/<name>/sweep/``
``gearfmu export-ssp SCENARIO -o FILE.ssp [--exact-ns-step] [--osp DIR]``  write the
                                  scenario's system as an SSP 1.0 archive that libcosim and
                                  Ecos run as the scenario means (docs/other-tools.md);
                                  ``--osp``: also libcosim's OspSystemStructure.xml
``gearfmu campbell [SCENARIO]``   linearised eigenvalues vs speed, onset (Figs. 5, 7)
``gearfmu frequency-response [SCENARIO]``  periodic branches, Floquet stability (Figs. 4, 8, 9)
``gearfmu train-modes [SCENARIO]``  reduced vs complete natural frequencies (paper Table 1)
``gearfmu reproduce [--out DIR] [--only NAME ...] [--quick]``  every figure and table of the study

A SCENARIO is a file, or the name of a shipped scenario (``whirl``, ``paper/fig5``); FMUs a
co-simulation scenario needs and cannot find are built into ``./fmus`` (or ``--fmu-dir``).

Every command ends the process through :func:`gearfmu.fmi.process.run_and_exit`, so a
process that loaded pythonfmu FMUs exits with its own status (no interpreter-exit abort).
Errors the user can fix (scenario, parameter, FMU errors) are printed as one message and
give status 2; failures of a run give status 1.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_SCENARIO = "nominal"


def _parser():
    ap = argparse.ArgumentParser(prog="gearfmu", description="Geared rotor-bearing FMUs, "
                                 "co-simulation master and analyses")
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build the FMUs (GearPair6, GearPair5, Motor, Load)")
    b.add_argument("--out", default="fmus", help="output directory (default ./fmus)")
    b.add_argument("--backend", choices=("native", "pythonfmu"), default="native",
                   help="native (default): the numba kernels compiled to machine code, no "
                        "Python at run time; pythonfmu: Python plugins that run in the "
                        "build environment")
    b.add_argument("--platforms", default=None,
                   help="native backend: comma-separated FMU platforms to build binaries for "
                        "(linux64, win64); default: every one this machine can build")
    sub.add_parser("scenarios", help="list the shipped scenarios (run them by name)")
    r = sub.add_parser("run", help="run a scenario and write results/<name>/")
    r.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                   help=f"scenario file or shipped name (default {DEFAULT_SCENARIO})")
    r.add_argument("--out", default=None, help="output directory (default results/<name>/)")
    r.add_argument("--fmu-dir", default=None, help="extra directory for relative FMU paths")
    r.add_argument("--no-progress", action="store_true", help="no progress display")
    r.add_argument("--scheduler", default=None, help="dask scheduler address for a [sweep] "
                   "(default: a local cluster of 2 workers)")
    d = sub.add_parser("demo", help="build the FMUs if needed and run scenarios/nominal.toml")
    d.add_argument("--out", default=None, help="output directory (default results/nominal/)")
    s = sub.add_parser("export-ssp", help="write the scenario's system as an SSP 1.0 archive")
    s.add_argument("scenario")
    s.add_argument("-o", "--output", required=True, help="the .ssp file to write")
    s.add_argument("--fmu-dir", default=None)
    s.add_argument("--exact-ns-step", action="store_true",
                   help="round the step to a whole number of nanoseconds (libcosim's clock) "
                   "and the stop time to the same number of steps")
    s.add_argument("--osp", default=None, metavar="DIR",
                   help="also write libcosim's OspSystemStructure.xml and the FMUs into DIR")
    c = sub.add_parser("campbell", help="eigenvalues of the linearised model vs speed, onset of "
                       "instability (paper Figs. 5, 7)")
    c.add_argument("scenario", nargs="?", default=None, help="scenario TOML (default: nominal set)")
    c.add_argument("--out", default=None, help="output directory (default results/campbell/)")
    f = sub.add_parser("frequency-response", help="periodic branches with Floquet stability and "
                       "bifurcations (paper Figs. 4, 8, 9)")
    f.add_argument("scenario", nargs="?", default=None, help="scenario TOML (default: nominal set)")
    f.add_argument("--out", default=None, help="output directory (default results/frequency-response/)")
    rp = sub.add_parser("reproduce", help="regenerate the study's figures and tables into one "
                        "report (scenarios/paper/)")
    rp.add_argument("--out", default="docs/report", help="report directory (default docs/report/)")
    rp.add_argument("--only", nargs="+", default=None, metavar="NAME",
                    help="only these scenarios (names or globs, e.g. fig4*)")
    rp.add_argument("--quick", action="store_true", help="coarse ranges (minutes, for checks)")
    t = sub.add_parser("train-modes", help="natural frequencies of the reduced and complete "
                       "flexible train (paper Table 1)")
    t.add_argument("scenario", nargs="?", default=None)
    t.add_argument("--out", default=None, help="output directory (default results/train-modes/)")
    return ap


def _missing_fmus(path: Path) -> list[str]:
    """Registered FMUs a scenario file names (``fmus.*.path`` stems) that are not built."""
    import tomllib
    from gearfmu.fmi.build import REGISTERED_FMUS
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return []
    if doc.get("mode", "cosim") != "cosim" or not isinstance(doc.get("fmus"), dict):
        return []
    stems = [Path(str(e.get("path", ""))).stem for e in doc["fmus"].values() if isinstance(e, dict)]
    return [s for s in dict.fromkeys(stems) if s in REGISTERED_FMUS]


def _load_building(scenario: Path, fmu_dir):
    """load_scenario; FMUs it misses that gearfmu ships are built into ``fmu_dir`` (default
    ``./fmus``) first, with a message."""
    from gearfmu.scenario.core import MissingFMUError, load_scenario
    try:
        return load_scenario(scenario, fmu_dir=fmu_dir)
    except MissingFMUError:
        names = _missing_fmus(scenario)
        if not names:
            raise
    from gearfmu.fmi.build import build_all
    target = Path(fmu_dir or "fmus")
    for path in build_all(target, names=names):
        print(f"built {path}")
    return load_scenario(scenario, fmu_dir=target)


def _scenarios() -> int:
    from gearfmu.scenario.catalog import describe, shipped_scenarios
    rows = [(name, describe(path)) for name, path in shipped_scenarios().items()]
    width = max(len(n) for n, _ in rows)
    for name, text in rows:
        print(f"{name:<{width}}  {text}")
    return 0


def _run(scenario, out, fmu_dir, progress, scheduler) -> int:
    from gearfmu.scenario.catalog import resolve_scenario
    from gearfmu.scenario.core import run_scenario
    from gearfmu.scenario.analyses import scenario_analyses
    path = resolve_scenario(scenario)
    if _is_paper_scenario(path):
        from gearfmu.report import reproduce_command
        return reproduce_command(out or f"results/{path.stem}", [path.stem],
                                 scenario_dir=path.parent)
    sc = _load_building(path, fmu_dir)
    out = Path(out) if out else Path("results") / sc.name
    run_scenario(sc, out, progress=progress, analyses=scenario_analyses(sc))
    print(f"wrote {out}/: " + ", ".join(sorted(p.name for p in out.iterdir() if p.is_file())))
    if sc.sweep is not None:
        from gearfmu.scenario.sweep import run_scenario_sweep
        res = run_scenario_sweep(sc, out / "sweep", scheduler=scheduler, progress=progress,
                                 fmu_dir=fmu_dir)
        print(f"sweep of {sc.sweep.parameter}: {len(res.records)} points "
              f"({res.n_computed} computed, {res.n_reused} reused, {res.n_failed} failed); "
              f"wrote {out / 'sweep'}/")
        return 0 if res.complete else 1
    return 0


def _is_paper_scenario(path: Path) -> bool:
    import tomllib
    try:
        return "study" in tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False


def main(argv=None) -> int:
    a = _parser().parse_args(argv)
    from gearfmu.cosim.errors import CosimError
    from gearfmu.errors import GearfmuError, ParameterError
    from gearfmu.scenario.core import ScenarioError
    try:
        if a.cmd == "build":
            from gearfmu.fmi.build import build_all
            platforms = None
            if a.platforms is not None:
                platforms = [p.strip() for p in a.platforms.split(",") if p.strip()]
            elif a.backend == "native":
                from gearfmu.fmi.native.build import platform_status
                for plat, why in platform_status().items():
                    if why is not None:
                        print(f"not building {plat}: {why}")
            for path in build_all(a.out, backend=a.backend, platforms=platforms):
                print(f"built {path} ({a.backend})")
            return 0
        if a.cmd == "scenarios":
            return _scenarios()
        if a.cmd == "demo":
            from gearfmu.fmi.build import REGISTERED_FMUS, build_all
            missing = [n for n in REGISTERED_FMUS if not (Path("fmus") / f"{n}.fmu").is_file()]
            if missing:
                for path in build_all("fmus", names=missing):
                    print(f"built {path}")
            return _run(DEFAULT_SCENARIO, a.out, "fmus", True, None)
        if a.cmd == "run":
            return _run(a.scenario, a.out, a.fmu_dir, not a.no_progress, a.scheduler)
        if a.cmd == "export-ssp":
            from gearfmu.scenario.catalog import resolve_scenario
            from gearfmu.scenario.core import export_ssp
            export_ssp(_load_building(resolve_scenario(a.scenario), a.fmu_dir), a.output,
                       exact_ns_step=a.exact_ns_step, osp_dir=a.osp)
            print(f"wrote {a.output}" + (f" and {Path(a.osp) / 'OspSystemStructure.xml'}"
                                         if a.osp else ""))
            return 0
        if a.cmd == "campbell":
            from gearfmu.commands import campbell_command
            out = campbell_command(a.scenario, a.out or "results/campbell")
            print(f"onset_Omega1 = {out.get('onset_Omega1')}; wrote {a.out or 'results/campbell'}/")
            return 0
        if a.cmd == "frequency-response":
            from gearfmu.commands import response_command
            out = response_command(a.scenario, a.out or "results/frequency-response")
            print(f"wrote {a.out or 'results/frequency-response'}/")
            return 0
        if a.cmd == "reproduce":
            from gearfmu.report import reproduce_command
            return reproduce_command(a.out, a.only, a.quick)
        if a.cmd == "train-modes":
            from gearfmu.commands import train_modes_command
            return train_modes_command(a.scenario, a.out)
    except (ScenarioError, ParameterError, FileNotFoundError) as e:
        print(f"gearfmu {a.cmd}: {e}", file=sys.stderr)
        return 2
    except (CosimError, GearfmuError) as e:
        print(f"gearfmu {a.cmd}: {e}", file=sys.stderr)
        return 1
    return 2


def entry() -> None:
    """Console-script entry point."""
    from gearfmu.fmi.process import run_and_exit
    run_and_exit(main)


if __name__ == "__main__":
    entry()
