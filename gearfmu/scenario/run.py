"""Running a scenario: the co-simulation or direct runner its mode chooses, results written as they come into a checked output folder, and the SSP export."""
from __future__ import annotations

import json
import os
import re
import sys
import time as _time
import tomllib
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from gearfmu import signals
from gearfmu.scenario.load import load_scenario
from gearfmu.scenario.types import Result, Scenario, ScenarioValueError  # noqa: F401 (Result: re-exported)


# ---------------------------------------------------------------------- running
def interrupted(exc: BaseException) -> str:
    """"interrupted", or "interrupted by SIGTERM" for a KeyboardInterrupt that carries the
    name of the signal that raised it (``signal_name``: the CLI's SIGTERM handler)."""
    name = getattr(exc, "signal_name", "")
    return f"interrupted by {name}" if name else "interrupted"


def _direct_runner(scenario, *, progress: bool):
    """``mode = "direct"``: :func:`gearfmu.scenario.direct.run_direct` (imported when used:
    it needs the kernels, which a co-simulation does not)."""
    from gearfmu.scenario.direct import run_direct
    return run_direct(scenario, progress=progress)


class _Progress:
    """tqdm on a terminal, else one line every `interval` seconds (and at the end)."""

    def __init__(self, enabled: bool, total: int, label: str, interval: float = 10.0):
        self.enabled = enabled
        self.total = max(int(total), 1)
        self.label = label
        self.interval = interval
        self.t0 = _time.perf_counter()
        self.last = self.t0
        self.bar = None
        self.done = 0
        self.first = None      # (time, done) at the first update
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm        # a dependency: no fallback for its absence
            self.bar = tqdm(total=self.total, desc=label, unit="step",
                            unit_scale=self.total > 10000, leave=True, file=sys.stderr)
        # not a terminal (a log file, CI): tqdm would redraw its bar with carriage returns,
        # one growing line in the log; a complete line every `interval` seconds reads there

    def update(self, done: int, t: float) -> None:
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(done - self.done)
        else:
            now = _time.perf_counter()
            if self.first is None:
                # the rate is measured from the first update on: the first step may include
                # one-off work (numba kernels compiled or loaded) that says nothing of the rest
                self.first = (now, done)
            if now - self.last >= self.interval:
                self.last = now
                el = now - self.t0
                frac = done / self.total
                t1, d1 = self.first
                eta = ""
                if done > d1 and now > t1:
                    eta = f", ~{(self.total - done) * (now - t1) / (done - d1):.0f} s left"
                print(f"{self.label}: {100 * frac:5.1f} % (t = {t:.6g} s, {el:.1f} s elapsed"
                      f"{eta})", file=sys.stderr, flush=True)
        self.done = done

    def close(self, t: float, stopped: str = "") -> None:
        """End the display: "done", or `stopped` (why the run ended early)."""
        if not self.enabled:
            return
        if self.bar is not None:
            if not stopped:
                self.bar.update(self.total - self.done)
            self.bar.close()
        if self.bar is None or stopped:
            what = stopped or "done"
            print(f"{self.label}: {what} (t = {t:.6g} s, {_time.perf_counter() - self.t0:.1f} s)",
                  file=sys.stderr, flush=True)


def _run_cosim(scenario: Scenario, *, progress: bool, unzip_dir=None) -> Result:
    r = scenario.run
    w0 = _time.perf_counter()
    with scenario.system(unzip_dir=unzip_dir) as system:
        init_s = _time.perf_counter() - w0
        rec = system.recorder(r.record, start_time=r.start + r.transient, every=r.record_every)
        g = system.grid
        k_end, on_grid = g.index(r.stop)
        fixed = [n for n, c in system.components.items() if not c.info.can_variable_step]
        if not on_grid and fixed:
            raise ScenarioValueError(scenario.file, "run.stop", f"{r.stop!r} s is not start + "
                                     f"k * step and FMU(s) {fixed} cannot shorten the last step "
                                     "(canHandleVariableCommunicationStepSize is false)")
        chunk = max(1, k_end // 200)
        bar = _Progress(progress, k_end, f"gearfmu run {scenario.name}")
        stopped = ""
        try:
            for k in range(chunk, k_end + chunk, chunk):
                k = min(k, k_end)
                system.step_to(g.time(k))
                signals.check()          # a signal whose exception a ctypes callback lost
                bar.update(k, system.time)
                if k == k_end:
                    break
            system.step_to(r.stop)
        except BaseException as exc:
            t_now = system.time if system.time is not None else r.start
            stopped = (f"{interrupted(exc)} at t = {t_now:.9g} s"
                       if isinstance(exc, KeyboardInterrupt)
                       else f"failed at t = {t_now:.9g} s: {type(exc).__name__}: {exc}")
            try:
                exc.partial_result = _cosim_result(scenario, system, rec, w0, init_s, stopped)
            except Exception:  # noqa: BLE001 - never hide the failure itself
                pass
            raise
        finally:
            bar.close(system.time if system.time is not None else r.start,
                      stopped.split(":", 1)[0] if stopped else "")
        return _cosim_result(scenario, system, rec, w0, init_s, "")


def _cosim_result(scenario, system, rec, w0, init_s, stopped: str) -> "Result":
    """The Result of a co-simulation (also of one that `stopped` early: what it has)."""
    r = scenario.run
    data = rec.recording()
    stats = system.stats
    timing = system.timing()
    summary = {
        "scenario": scenario.name, "file": os.fspath(scenario.file), "mode": scenario.mode,
        "description": scenario.description,
        "algorithm": r.algorithm, "start": r.start, "stop": r.stop, "step": r.step,
        "transient": r.transient, "record_every": r.record_every,
        "checkpoint_interval": r.checkpoint_interval,
        "compiled_loop": system.compiled_loop, "compiled_loop_note": system.compiled_loop_note,
        "order": list(system.order), "order_note": system.order_note,
        "steps": stats.steps, "substeps": stats.substeps, "rejections": stats.rejections,
        "checkpoints": stats.checkpoints, "replayed": stats.replayed,
        "wall_time_s": _time.perf_counter() - w0, "init_time_s": init_s,
        "step_time_s": stats.wall_time,
        "fmus": {n: {"path": os.fspath(e.path), "model": e.model, **timing[n]}
                 for n, e in scenario.fmus.items()},
        "parameters": {n: dict(e.parameters) for n, e in scenario.fmus.items()},
        "recorded": list(data.names), "samples": len(data),
        "complete": not stopped, "reason": stopped,
        "time_reached": system.time,
    }
    values = {n: data.values[:, i].copy() for i, n in enumerate(data.names)}
    return Result(scenario, data.time, values, summary)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return os.fspath(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def _write_summary(out: Path, summary: dict) -> Path:
    from gearfmu.atomicio import write_text
    write_text(out / "summary.json",
               json.dumps(summary, indent=2, default=_json_default, allow_nan=True) + "\n")
    return out / "summary.json"


def mark_summary(out, **fields) -> None:
    """Update keys of ``out/summary.json`` (rewritten whole, atomically), e.g. ``complete``
    and ``reason`` while and after a scenario's sweep runs."""
    out = Path(out)
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    _write_summary(out, {**summary, **fields})


def _write_timeseries(out: Path, result: Result) -> Path:
    from gearfmu.atomicio import atomic_open
    names = list(result.values)
    cols = [result.time] + [result.values[n] for n in names]
    header = ",".join(["time"] + names)
    with atomic_open(out / "timeseries.csv", "w") as fh:
        np.savetxt(fh, np.column_stack(cols) if cols[0].size else np.empty((0, len(cols))),
                   delimiter=",", header=header, comments="", fmt="%.17g")
    return out / "timeseries.csv"


# ---------------------------------------------------------------------- the output folder
#: what gearfmu writes into a results folder (anything else there is not ours)
_OURS = re.compile(r"(summary\.json|timeseries\.csv|report\.md|[\w.-]+\.(png|csv|json|md|txt)"
                   r"|sweep|figures|\.tmp-.*)$")


def scenario_description(scenario: "Scenario", *, for_sweep: bool = False) -> dict:
    """Everything that determines a scenario's results (the fingerprint's description): the
    parsed file, the validated system, run and sweep settings, the FMUs' GUIDs and the
    gearfmu version. `for_sweep`: without the keys that do not change sweep points
    (name, description, analyses)."""
    import dataclasses

    from gearfmu import __version__
    try:
        doc = tomllib.loads(Path(scenario.file).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        doc = None
    if for_sweep and isinstance(doc, dict):
        doc = {k: v for k, v in doc.items() if k not in ("name", "description", "analyses")}
    guids = {}
    for n, e in scenario.fmus.items():
        if e.path is not None:
            try:
                from fmpy import read_model_description
                guids[n] = read_model_description(os.fspath(e.path)).guid
            except Exception as exc:  # noqa: BLE001 - an unreadable FMU fails later, named
                guids[n] = f"unreadable: {type(exc).__name__}"
    return {"gearfmu": __version__, "file": doc, "mode": scenario.mode, "main": scenario.main,
            "fmus": {n: {"model": e.model, "parameters": dict(e.parameters)}
                     for n, e in scenario.fmus.items()},
            "fmu_guids": guids, "connections": [str(c) for c in scenario.connections],
            # the compiled loop gives the Python loop's results bit for bit
            "run": {k: v for k, v in dataclasses.asdict(scenario.run).items()
                    if k != "compiled_loop" and not (k == "coupling_options" and not v)},
            "sweep": dataclasses.asdict(scenario.sweep) if scenario.sweep else None}


def scenario_fingerprint(scenario: "Scenario", *, for_sweep: bool = False) -> str:
    import hashlib

    from gearfmu.sweep.store import describe
    text = json.dumps(describe(scenario_description(scenario, for_sweep=for_sweep)),
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def prepare_output(out, scenario: "Scenario | None" = None, *, overwrite: bool = False) -> Path:
    """Check and create the output folder before any work.

    A folder that holds files of another run (no ``summary.json`` of this scenario with the
    same fingerprint) is refused unless `overwrite`, which removes them, and only in a
    folder that looks like a gearfmu results folder (every entry a name gearfmu writes).
    A rerun of the same scenario (same fingerprint) keeps the folder: its sweep resumes.

    Raises
    ------
    gearfmu.atomicio.OutputError
        One line: the folder and the reason.
    """
    import shutil

    from gearfmu.atomicio import OutputError, check_output_dir
    out = check_output_dir(out)
    entries = sorted(p for p in out.iterdir() if not p.name.startswith(".tmp-"))
    if not entries:
        return out
    fp = scenario_fingerprint(scenario) if scenario is not None else None
    try:
        prev = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        prev = None
    if isinstance(prev, dict) and fp is not None and prev.get("fingerprint") == fp:
        return out
    if isinstance(prev, dict) and prev.get("scenario"):
        what = (f"of scenario {prev.get('scenario')!r}"
                + (" as it was before a change" if scenario is not None
                   and prev.get("scenario") == scenario.name else ""))
    else:
        what = "of another run (no summary.json of this scenario)"
    names = ", ".join(p.name for p in entries[:4]) + (", ..." if len(entries) > 4 else "")
    if not overwrite:
        raise OutputError(f"output folder {out}: holds files {what} ({names}); use --overwrite "
                          f"to remove them, or another --out")
    foreign = [p.name for p in entries if not _OURS.match(p.name)]
    if foreign:
        raise OutputError(f"output folder {out}: --overwrite refused: it holds files gearfmu "
                          f"does not write ({', '.join(foreign[:4])}); choose another --out")
    try:
        for p in entries:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
    except OSError as e:
        raise OutputError(f"output folder {out}: cannot remove {e.filename}: "
                          f"{e.strerror or e}") from None
    return out


def run_scenario(path, out_dir=None, *, fmu_dir=None, progress: bool = True,
                 analyses: Sequence[Callable] = (), unzip_dir=None,
                 runner: Callable | None = None, overwrite: bool = False) -> Result:
    """Run a scenario and write ``timeseries.csv`` and ``summary.json``.

    The output folder is checked and created first (:func:`prepare_output`: a file, an
    unwritable folder or a folder with files of another run is an
    :class:`~gearfmu.atomicio.OutputError` before any work). ``summary.json`` is written at
    the start (``"complete": false``, ``"reason": "running"``), and again at the end. A run
    that fails or is interrupted writes what it has: the samples so far in
    ``timeseries.csv`` and ``"complete": false`` with the reason in ``summary.json``, then
    the exception goes on. Every file is written to a temporary name and renamed.
    ``Result.files`` lists the files this run wrote.

    Parameters
    ----------
    path : path-like or Scenario
        The scenario file (or an already loaded :class:`Scenario`).
    out_dir : path-like or None
        Output directory; default ``results/<scenario name>/`` (relative to the working
        directory).
    fmu_dir : path-like or None
        Extra directory for relative FMU paths (see :func:`load_scenario`).
    progress : bool
        Show progress: tqdm on a terminal, else a line every 10 s on stderr.
    analyses : sequence of callables
        ``f(result, out_dir) -> dict or None``, called in order after the time series is
        written; each returned dict is merged into ``summary.json`` (a key that is already
        there is an error).
    unzip_dir : path-like or None
        Stable directory to extract the FMUs into (reused across runs).
    runner : callable or None
        ``runner(scenario, *, progress) -> Result`` instead of the one the scenario's ``mode``
        chooses (``"cosim"``: the co-simulation master; ``"direct"``:
        :func:`gearfmu.scenario.direct.run_direct`, the same drivetrain integrated
        monolithically); :func:`run_scenario` then writes the files and runs the analyses
        exactly as for those.
    overwrite : bool
        Remove the files of another run from the output folder (see :func:`prepare_output`).

    Returns
    -------
    Result

    Raises
    ------
    ScenarioError
        The scenario is invalid.
    gearfmu.cosim.CosimError
        The co-simulation failed (typed: FMU, time, log).
    """
    scenario = path if isinstance(path, Scenario) else load_scenario(path, fmu_dir=fmu_dir)
    out = Path(out_dir) if out_dir is not None else Path("results") / scenario.name
    out = prepare_output(out, scenario, overwrite=overwrite)
    fp = scenario_fingerprint(scenario)
    base = {"scenario": scenario.name, "file": os.fspath(scenario.file), "fingerprint": fp}
    _write_summary(out, {**base, "complete": False, "reason": "running (or killed)"})
    try:
        if runner is not None:
            result = runner(scenario, progress=progress)
        elif scenario.mode == "direct":
            result = _direct_runner(scenario, progress=progress)
        else:
            result = _run_cosim(scenario, progress=progress, unzip_dir=unzip_dir)
        signals.check()       # a signal lost in a ctypes callback (a compile, a logger)
    except BaseException as exc:
        partial = getattr(exc, "partial_result", None)
        if partial is None:
            why = (interrupted(exc) if isinstance(exc, KeyboardInterrupt)
                   else f"failed: {type(exc).__name__}: {exc}")
            _write_summary(out, {**base, "mode": scenario.mode, "complete": False,
                                 "reason": why, "samples": 0})
        else:
            partial.summary = {**base, **partial.summary}
            files = [_write_timeseries(out, partial), _write_summary(out, partial.summary)]
            exc.partial_files = files
        raise
    result.summary = {**base, **result.summary}
    result.summary.setdefault("complete", True)
    result.summary.setdefault("reason", "")
    result.out_dir = out
    done = result.summary      # the analyses see the keys of the ones before them
    # written with "complete": false until every file is written: a write that fails (a
    # full disk, a file-size limit) or an interrupt while writing leaves a summary that
    # says so, never one that says complete over missing files
    _write_summary(out, {**done, "complete": False, "reason": "writing results (or killed)"})
    try:
        result.files = [_write_timeseries(out, result)]
        for f in analyses:
            extra = f(result, out)
            if not extra:
                continue
            clash = sorted(set(extra) & set(done))
            if clash:
                raise ValueError(f"analysis {getattr(f, '__name__', f)!r} returned keys {clash} "
                                 "that summary.json already has")
            done.update(extra)
    except BaseException as exc:
        why = (interrupted(exc) if isinstance(exc, KeyboardInterrupt)
               else f"failed writing results: {type(exc).__name__}: {exc}")
        try:
            _write_summary(out, {**done, "complete": False, "reason": why})
        except OSError:  # the summary of "writing results" stays: it says incomplete too
            pass
        raise
    result.files.append(_write_summary(out, done))
    result.files = sorted(p for p in {*result.files, *_written_since(out, result)})
    return result


def _written_since(out: Path, result: Result) -> list[Path]:
    """Files the analyses wrote into `out` (named in the summary or newer than the run's
    timeseries.csv)."""
    ts = (out / "timeseries.csv").stat().st_mtime_ns
    return [p for p in out.iterdir() if p.is_file() and not p.name.startswith(".tmp-")
            and p.stat().st_mtime_ns >= ts]


def check_ssp_output(path) -> None:
    """An :class:`~gearfmu.atomicio.OutputError` (one line) if `path` cannot be the .ssp file
    to write: a folder, a parent that is a file, or a folder that cannot be written."""
    from gearfmu.atomicio import OutputError, check_output_dir
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"export-ssp output {p}: is a folder; give the .ssp file to write")
    try:
        check_output_dir(p.parent if str(p.parent) else Path("."), "export-ssp output folder")
    except OutputError as e:
        raise OutputError(f"export-ssp output {p}: {e}") from None


def export_ssp(scenario, path, *, fmu_dir=None, exact_ns_step: bool = False,
               osp_dir=None) -> Path:
    """Write the scenario's system as an SSP 1.0 archive: the FMUs, the connectors with
    units, the connections, one SSV parameter set per component (bound at the component,
    where libcosim and Ecos read them), start/stop as ``DefaultExperiment`` with the step as
    the OSP ``FixedStepAlgorithm`` annotation that libcosim reads, and the master settings
    as an annotation. See :mod:`gearfmu.cosim.ssp`.

    Parameters
    ----------
    scenario : Scenario or path-like
    path : path-like
        The ``.ssp`` file.
    fmu_dir : path-like or None
        As for :func:`load_scenario` (when `scenario` is a path).
    exact_ns_step : bool
        Round the step to a whole number of nanoseconds (libcosim's clock) and the stop
        time to the same number of steps (:func:`gearfmu.cosim.ssp.ns_exact_options`).
    osp_dir : path-like or None
        Also write libcosim's ``OspSystemStructure.xml`` and copies of the FMUs into this
        directory (:func:`gearfmu.cosim.ssp.write_osp_config`).
    """
    from gearfmu.cosim.ssp import write_osp_config, write_ssp

    check_ssp_output(path)
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, fmu_dir=fmu_dir)
    out = write_ssp(path, sc.component_specs(), sc.connections, name=sc.name,
                    options=sc.master_options(), exact_ns_step=exact_ns_step)
    if osp_dir is not None:
        write_osp_config(osp_dir, sc.component_specs(), sc.connections,
                         options=sc.master_options(), exact_ns_step=exact_ns_step)
    return out
