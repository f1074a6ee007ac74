"""Command line of gearfmu.

``gearfmu demo``                  build the FMUs ``nominal`` needs into ``./fmus`` if needed
                                  (in parallel, one line per stage on stderr) and run it
``gearfmu build [NAME ...] [--out DIR] [--jobs N]``  build the FMUs (default all) into ``DIR``
                                  (default ``./fmus``) for other tools; up-to-date ones kept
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

``gearfmu run`` flags: ``--out DIR``; ``--overwrite`` (an output folder holding files of
another run, or of this scenario before a change, is refused unless this is given; it
removes them, in a folder that holds only files gearfmu writes); ``--fresh`` (recompute the
sweep's points, discarding the stored ones; implies ``--overwrite``); ``--retry-failed``
(recompute the stored failed points of the sweep); ``--scheduler ADDRESS`` (checked before
any work, 5 s timeout).

Every command ends the process through :func:`gearfmu.fmi.process.run_and_exit`, so a
process that loaded pythonfmu FMUs exits with its own status (no interpreter-exit abort).
Exit statuses:

* 0: done.
* 1: a run failed (co-simulation or FMU error; a sweep with failed points, or incomplete);
  what was computed is written (``summary.json``: ``"complete": false`` and the reason).
* 2: an error the user can fix, before any work: scenario file, key, value or parameter
  rule; an output location that is a file, not writable, or holds another run's files; a
  bad or unreachable scheduler address. One line on stderr naming the input.
* 130: interrupted (Ctrl-C); what was computed is written; a sweep resumes on a rerun;
  one line on stderr.
* 143: terminated (SIGTERM): the same as Ctrl-C.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gearfmu.signals import Terminated

DEFAULT_SCENARIO = "nominal"


def _parser():
    ap = argparse.ArgumentParser(prog="gearfmu", description="Geared rotor-bearing FMUs, "
                                 "co-simulation master and analyses")
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build the FMUs (GearPair6, GearPair5, Motor, Load, "
                       "FlexibleTrain)")
    b.add_argument("names", nargs="*", metavar="NAME",
                   help="the FMUs to build (default: all)")
    b.add_argument("--out", default=None, help="output directory (default ./fmus, with --fmi "
                   "3 ./fmus/fmi3: the FMUs of both versions have the same file names); an "
                   "FMU there built from the same sources is kept as it is")
    b.add_argument("--jobs", type=int, default=None, help="native backend: FMUs built at "
                   "the same time (default: one per core)")
    b.add_argument("--backend", choices=("native", "pythonfmu"), default="native",
                   help="native (default): the numba kernels compiled to machine code, no "
                        "Python at run time; pythonfmu: Python plugins that run in the "
                        "build environment")
    b.add_argument("--platforms", default=None,
                   help="native backend: comma-separated FMU platforms to build binaries for "
                        "(linux64, win64, aarch64-linux); default: every one this machine "
                        "can build")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version: 2 (default, FMI 2.0) or 3 (FMI 3.0 co-simulation, "
                        "native backend only: the FMI 3.0 face of the same C layer)")
    sub.add_parser("scenarios", help="list the shipped scenarios (run them by name)")
    r = sub.add_parser("run", help="run a scenario and write results/<name>/")
    r.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                   help=f"scenario file or shipped name (default {DEFAULT_SCENARIO})")
    r.add_argument("--out", default=None, help="output directory (default results/<name>/)")
    r.add_argument("--fmu-dir", default=None, help="extra directory for relative FMU paths")
    r.add_argument("--no-progress", action="store_true", help="no progress display")
    r.add_argument("--scheduler", default=None, help="dask scheduler address for a [sweep] "
                   "(default: a local cluster of 2 workers)")
    r.add_argument("--overwrite", action="store_true", help="remove the files of another run "
                   "from the output folder (default: refuse to mix)")
    r.add_argument("--fresh", action="store_true", help="recompute the sweep's points "
                   "(discard stored ones; implies --overwrite)")
    r.add_argument("--retry-failed", action="store_true", help="recompute the sweep's "
                   "stored failed points")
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
    from gearfmu.fmi.registry import REGISTERED_FMUS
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
    from gearfmu.scenario.types import MissingFMUError
    from gearfmu.scenario.load import load_scenario
    try:
        return load_scenario(scenario, fmu_dir=fmu_dir)
    except MissingFMUError:
        names = _missing_fmus(scenario)
        if not names:
            raise
    from gearfmu.fmi.build import build_all
    from gearfmu.fmi.native.build import PLATFORM
    target = Path(fmu_dir or "fmus")
    # only the FMUs this scenario names, in parallel, for this machine (the run is here;
    # `gearfmu build` makes every platform); the ones already built from the same sources
    # are kept
    for path in build_all(target, names=names, platforms=[PLATFORM]):
        print(f"built {path}")
    return load_scenario(scenario, fmu_dir=target)


def _scenarios() -> int:
    from gearfmu.scenario.catalog import describe, shipped_scenarios
    rows = [(name, describe(path)) for name, path in shipped_scenarios().items()]
    width = max(len(n) for n, _ in rows)
    for name, text in rows:
        print(f"{name:<{width}}  {text}")
    return 0


def check_scheduler(address: str, timeout: float = 5.0) -> None:
    """Connect to a dask scheduler once (`timeout` seconds) before any work.

    Raises
    ------
    gearfmu.sweep.SweepError
        One line: the address and why it cannot be used.
    """
    from gearfmu.sweep import SweepError
    try:
        from distributed.comm import parse_address
        parse_address(address, strict=False)
    except Exception as e:  # noqa: BLE001 - distributed raises ValueError/TypeError
        raise SweepError(f"--scheduler {address!r}: not a scheduler address ({e}); e.g. "
                         "tcp://host:8786") from None
    import asyncio

    async def probe():
        # a connection with the handshake of distributed's protocol, and no Client: a
        # Client that fails to connect blocks later in its finaliser
        from distributed.comm import connect
        comm = await connect(address, timeout=timeout)
        await comm.close()

    try:
        asyncio.run(probe())
    except Exception as e:  # noqa: BLE001 - OSError, TimeoutError, ValueError, ...
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise SweepError(f"--scheduler {address!r}: no dask scheduler reachable within "
                         f"{timeout:g} s ({type(e).__name__}: {why})") from None


def _scenario_name(path: Path) -> str:
    import tomllib
    try:
        name = tomllib.loads(path.read_text(encoding="utf-8")).get("name")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        name = None
    return name if isinstance(name, str) and name else path.stem


def _run(scenario, out, fmu_dir, progress, scheduler, *, overwrite=False, fresh=False,
         retry_failed=False) -> int:
    from gearfmu.atomicio import check_output_dir
    from gearfmu.scenario.catalog import resolve_scenario
    from gearfmu.scenario.run import prepare_output, run_scenario
    from gearfmu.scenario.analyses import scenario_analyses
    path = resolve_scenario(scenario)
    # the output location first: a file or an unwritable folder fails before any work
    out = Path(out) if out else Path("results") / _scenario_name(path)
    check_output_dir(out)
    if _is_paper_scenario(path):
        from gearfmu.report import reproduce_command
        return reproduce_command(out, [path.stem], scenario_dir=path.parent)
    sc = _load_building(path, fmu_dir)
    prepare_output(out, sc, overwrite=overwrite or fresh)
    if scheduler is not None and sc.sweep is not None:
        check_scheduler(scheduler)
    try:
        res = run_scenario(sc, out, progress=progress, analyses=scenario_analyses(sc),
                           overwrite=overwrite or fresh)
    except BaseException as e:
        files = getattr(e, "partial_files", None)
        if files:
            print(f"wrote {out}/ (incomplete): " + ", ".join(p.name for p in files),
                  file=sys.stderr)
        raise
    print(f"wrote {out}/: " + ", ".join(p.name for p in res.files))
    if sc.sweep is not None:
        from gearfmu.scenario.run import interrupted, mark_summary
        from gearfmu.scenario.sweep import run_scenario_sweep
        # the scenario is complete when its sweep is: until then summary.json says not
        mark_summary(out, complete=False, reason="sweep running (or killed)")
        try:
            res = run_scenario_sweep(sc, out / "sweep", scheduler=scheduler, progress=progress,
                                     fmu_dir=fmu_dir, resume=not fresh,
                                     retry_failed=retry_failed)
        except BaseException as e:
            why = (f"sweep {interrupted(e)}: rerun to resume" if isinstance(e, KeyboardInterrupt)
                   else f"sweep failed: {type(e).__name__}: {e}")
            try:
                mark_summary(out, complete=False, reason=why)
            except OSError:
                pass   # it says "sweep running (or killed)": incomplete too
            if isinstance(e, KeyboardInterrupt):
                print(f"gearfmu run: {why} (finished points are in "
                      f"{out / 'sweep' / 'points'}/)", file=sys.stderr)
                e.reported = True
            raise
        mark_summary(out, complete=res.complete, reason="" if res.complete else
                     "sweep incomplete: rerun to resume")
        for p, why in res.rejected:
            print(f"gearfmu run: {why}; recomputed", file=sys.stderr)
        print(f"sweep of {sc.sweep.parameter}: {len(res.records)} points "
              f"({res.n_computed} computed, {res.n_reused} reused, {res.n_failed} failed); "
              f"wrote {out / 'sweep'}/")
        if res.n_failed:
            print(f"gearfmu run: {res.n_failed} sweep point(s) failed (reasons in "
                  f"{out / 'sweep' / 'sweep.csv'}); rerun with --retry-failed to retry them",
                  file=sys.stderr)
        return 0 if res.complete and not res.n_failed else 1
    return 0


def install_signal_handlers() -> None:
    """:func:`gearfmu.signals.install` (kept by this name for callers of the CLI module)."""
    from gearfmu.signals import install
    install()


def _is_paper_scenario(path: Path) -> bool:
    import tomllib
    try:
        return "study" in tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False


# The error types main() reports, imported when an exception reaches its handlers (an except
# clause's expression is evaluated only then): a command imports only the layers it uses
# (gearfmu.cosim imports fmpy, gearfmu.sweep the sweep machinery; issue 27).
def _input_errors() -> tuple:
    """Bad input: one line, status 2."""
    from gearfmu.atomicio import OutputError
    from gearfmu.errors import ParameterError
    from gearfmu.scenario.types import ScenarioError
    from gearfmu.sweep.store import FingerprintError
    return (ScenarioError, ParameterError, FileNotFoundError, OutputError, FingerprintError)


def _sweep_error() -> type:
    from gearfmu.sweep import SweepError
    return SweepError


def _run_errors() -> tuple:
    """A run that failed: one line, status 1."""
    from gearfmu.cosim.errors import CosimError
    from gearfmu.errors import GearfmuError
    return (CosimError, GearfmuError)


def main(argv=None) -> int:
    a = _parser().parse_args(argv)
    try:
        if a.cmd == "build":
            from gearfmu.atomicio import check_output_dir
            from gearfmu.fmi.build import build_all
            if a.out is None:
                a.out = "fmus/fmi3" if a.fmi == 3 else "fmus"
            check_output_dir(a.out, "build output folder")
            platforms = None
            if a.platforms is not None:
                platforms = [p.strip() for p in a.platforms.split(",") if p.strip()]
            elif a.backend == "native":
                from gearfmu.fmi.native.build import platform_status
                for plat, why in platform_status().items():
                    if why is not None:
                        print(f"not building {plat}: {why}")
            from gearfmu.fmi.registry import REGISTERED_FMUS
            unknown = [n for n in a.names if n not in REGISTERED_FMUS]
            if unknown:
                print(f"gearfmu build: no shipped FMU {unknown[0]!r} (the shipped FMUs are "
                      f"{', '.join(REGISTERED_FMUS)})", file=sys.stderr)
                return 2
            for path in build_all(a.out, names=a.names or None, backend=a.backend,
                                  platforms=platforms, jobs=a.jobs, fmi=a.fmi):
                print(f"built {path} ({a.backend}, FMI {a.fmi}.0)")
            return 0
        if a.cmd == "scenarios":
            return _scenarios()
        if a.cmd == "demo":        # builds the FMUs the scenario needs (_load_building)
            return _run(DEFAULT_SCENARIO, a.out, "fmus", True, None)
        if a.cmd == "run":
            return _run(a.scenario, a.out, a.fmu_dir, not a.no_progress, a.scheduler,
                        overwrite=a.overwrite, fresh=a.fresh, retry_failed=a.retry_failed)
        if a.cmd == "export-ssp":
            from gearfmu.scenario.catalog import resolve_scenario
            from gearfmu.scenario.run import check_ssp_output, export_ssp
            check_ssp_output(a.output)  # before building any FMU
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
    except KeyboardInterrupt as e:   # Ctrl-C (SIGINT), or SIGTERM as Terminated
        from gearfmu.signals import clear
        clear()
        if not getattr(e, "reported", False):
            what = (f"terminated by {e.signal_name}" if isinstance(e, Terminated)
                    else "interrupted")
            print(f"gearfmu {a.cmd}: {what}; what was computed is written (summary.json: "
                  "\"complete\": false)", file=sys.stderr)
        # an interrupt can land inside a library's constructor (numba compiling, llvmlite):
        # the half-built object's destructor then fails when it is collected, at exit
        # ("Exception ignored in ...", after the line above); that noise is dropped, so the
        # line saying what happened stays the last one
        sys.unraisablehook = lambda unraisable: None
        return 128 + getattr(e, "signum", 2)     # 130 for SIGINT (signal 2)
    except _input_errors() as e:
        print(f"gearfmu {a.cmd}: {e}", file=sys.stderr)
        return 2
    except _sweep_error() as e:
        print(f"gearfmu {a.cmd}: {e}", file=sys.stderr)
        return 2 if str(e).startswith("--scheduler") else 1
    except _run_errors() as e:
        print(f"gearfmu {a.cmd}: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # e.g. a full disk while writing results: one line, not a traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"gearfmu {a.cmd}: {where}{e.strerror or e}", file=sys.stderr)
        return 1
    return 2


def entry() -> None:
    """Console-script entry point."""
    from gearfmu.fmi.process import run_and_exit
    install_signal_handlers()
    run_and_exit(main)


if __name__ == "__main__":
    entry()
