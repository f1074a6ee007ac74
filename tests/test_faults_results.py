"""Runs under faults (issue 12): results written as they come, one-line user errors.

Toy oscillator FMUs (tests/toyfmus): a discard late in the run (``h_max_from``, standing in
for journal contact, which the gear FMU reports the same way: fmi2Discard with the reason),
an interrupt, a full disk (a fake writer), output folders that cannot be used.
"""
from __future__ import annotations

import errno
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import toyfmus
from gearfmu.atomicio import OutputError
from gearfmu.cosim.errors import StepRejectedError
from gearfmu.scenario.load import load_scenario
from gearfmu.scenario.run import run_scenario

SCN = """\
name = "osc"
main = "a"
connections = ["a.x -> b.x_in", "b.x -> a.x_in"]
[fmus.a]
path = "{fmu}"
parameters = {{ m = 1, k = 1.0, c = 0.1, kc = 0.5, v0 = 1.0, h_max = 0.01, h_max_from = {late} }}
[fmus.b]
path = "{fmu}"
parameters = {{ m = 2.0, k = 3.0, c = 0.05, kc = 0.5 }}
[run]
stop = 2.0
step = 0.0625
max_rejections = 0
record = ["a.x", "b.x"]
"""


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return toyfmus.toy_fmus(tmp_path_factory)["ToyOscillator"]


def scenario(tmp_path, fmu, late=1e9, name="osc.toml"):
    p = tmp_path / name
    p.write_text(SCN.format(fmu=fmu.as_posix(), late=late))
    return p


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "gearfmu.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_failure_late_in_a_run_writes_what_it_has(tmp_path, fmu):
    """FMU a discards every step from t = 1.25 s on (h = 0.0625 > h_max): the run fails
    there; timeseries.csv holds the samples of 0 .. 1.25 s (21 = 1.25 / 0.0625 + 1), and
    summary.json says complete false with the reason, naming FMU a and its message."""
    out = tmp_path / "out"
    with pytest.raises(StepRejectedError) as e:
        run_scenario(scenario(tmp_path, fmu, late=1.25), out, progress=False)
    assert e.value.component == "a"
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["reason"].startswith("failed at t = 1.25 s")
    assert "StepRejectedError" in s["reason"] and "FMU 'a'" in s["reason"]
    assert "h_max" in s["reason"]
    ts = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert ts.shape == (21, 3) and ts[-1, 0] == 1.25 and s["samples"] == 21
    assert [f.name for f in e.value.partial_files] == ["timeseries.csv", "summary.json"]


def test_interrupt_writes_partial_results(tmp_path, fmu, monkeypatch):
    """KeyboardInterrupt (what SIGINT raises) in the 5th call of System.step_to: the samples
    so far are written and the summary says "interrupted at t = ..." (no timing involved)."""
    from gearfmu.cosim.master import System
    real, calls = System.step_to, []

    def step_to(self, t, *a, **k):
        calls.append(t)
        if len(calls) == 5:
            raise KeyboardInterrupt
        return real(self, t, *a, **k)

    monkeypatch.setattr(System, "step_to", step_to)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_scenario(scenario(tmp_path, fmu), out, progress=False)
    s = json.loads((out / "summary.json").read_text())
    t4 = calls[3]  # the time reached by the 4th call
    assert s["complete"] is False and s["reason"] == f"interrupted at t = {t4:.9g} s"
    ts = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert ts[-1, 0] == t4 and len(ts) == round(t4 / 0.0625) + 1


def test_full_disk_keeps_the_earlier_good_file(tmp_path, fmu, monkeypatch):
    """A fake writer that fails with ENOSPC after 100 bytes of timeseries.csv: the earlier
    complete file stays as it was, and no temporary file is left."""
    import gearfmu.atomicio as aio
    out = tmp_path / "out"
    path = scenario(tmp_path, fmu)
    run_scenario(path, out, progress=False)
    good = (out / "timeseries.csv").read_bytes()
    assert len(good) > 1000
    real_fdopen = os.fdopen

    class Full:
        def __init__(self, fh):
            self.fh, self.n = fh, 0

        def write(self, data):
            self.n += len(data)
            if self.n > 100:
                raise OSError(errno.ENOSPC, "No space left on device")
            return self.fh.write(data)

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self.fh.__exit__(*exc)

    def fdopen(fd, mode="r", *a, **k):
        fh = real_fdopen(fd, mode, *a, **k)
        return Full(fh) if "w" in mode else fh

    monkeypatch.setattr(aio.os, "fdopen", fdopen)
    with pytest.raises(OSError, match="No space left"):
        run_scenario(path, out, progress=False)
    assert (out / "timeseries.csv").read_bytes() == good
    assert not [p.name for p in out.iterdir() if p.name.startswith(".tmp-")]


def test_folder_of_another_run_is_refused_unless_overwrite(tmp_path, fmu):
    out = tmp_path / "out"
    run_scenario(scenario(tmp_path, fmu), out, progress=False)
    (out / "orbit.png").write_bytes(b"old")  # a file of that run this one does not write
    changed = scenario(tmp_path, fmu, late=1e8, name="osc2.toml")
    with pytest.raises(OutputError, match="holds files of scenario 'osc' as it was before a "
                       "change .*use --overwrite"):
        run_scenario(changed, out, progress=False)
    res = run_scenario(changed, out, progress=False, overwrite=True)
    assert [p.name for p in res.files] == ["summary.json", "timeseries.csv"]
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "timeseries.csv"]
    # the same scenario again: the folder is its own, reused
    again = run_scenario(changed, out, progress=False)
    assert [p.name for p in again.files] == ["summary.json", "timeseries.csv"]
    # a folder with files gearfmu does not write is never emptied
    (out / "thesis.tex").write_text("x")
    with pytest.raises(OutputError, match="--overwrite refused: .*thesis.tex"):
        run_scenario(scenario(tmp_path, fmu), out, progress=False, overwrite=True)
    assert (out / "thesis.tex").exists()


def test_unusable_outputs_are_one_line_errors_before_any_work(tmp_path, fmu):
    """--out a file, build --out FILE, export-ssp -o FOLDER (no .part left), --scheduler of
    a bad and of a dead address: one line naming the input, status 2, nothing written."""
    path = scenario(tmp_path, fmu)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "folder").mkdir()
    cases = [
        (("run", path, "--out", "afile"), "gearfmu run: output folder afile: exists and is "
         "not a folder"),
        (("build", "--out", "afile"), "gearfmu build: build output folder afile: exists and "
         "is not a folder"),
        (("export-ssp", path, "-o", "folder"), "gearfmu export-ssp: export-ssp output folder: "
         "is a folder; give the .ssp file to write"),
        (("campbell", "afile"), "gearfmu campbell: afile: (file): not a TOML scenario"),
    ]
    for args, msg in cases:
        r = _cli(*args, cwd=tmp_path)
        assert r.returncode == 2 and r.stderr.strip().startswith(msg), (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert sorted(p.name for p in (tmp_path / "folder").iterdir()) == []
    assert not (tmp_path / "results").exists()


def test_scheduler_address_is_checked_before_the_work():
    from gearfmu.cli import check_scheduler
    from gearfmu.sweep import SweepError
    with pytest.raises(SweepError, match=r"--scheduler 'no port': no dask scheduler reachable "
                       r"within 1 s \(ValueError"):
        check_scheduler("no port", timeout=1)
    with pytest.raises(SweepError, match=r"--scheduler 'tcp://127.0.0.1:9': no dask scheduler "
                       r"reachable within 1 s \(OSError: Timed out"):
        check_scheduler("tcp://127.0.0.1:9", timeout=1)


def test_failed_sweep_points_exit_nonzero(tmp_path, fmu, monkeypatch):
    """A sweep whose points fail: status 1 and the count on stderr (CLI in-process)."""
    from gearfmu import cli
    from gearfmu.sweep.run import SweepResult

    class R(SweepResult):
        pass

    def fake(sc, out_dir, **kw):
        from gearfmu.sweep.store import PointRecord
        recs = [PointRecord("up", 0, 0.0, "ok"), PointRecord("up", 1, 1.0, "failed", "E: x")]
        return R(out_dir, "b.F0", recs, 2, 0, True)

    import gearfmu.scenario.sweep as ss
    monkeypatch.setattr(ss, "run_scenario_sweep", fake)
    text = scenario(tmp_path, fmu).read_text() + ('[sweep]\nparameter = "b.F0"\n'
                                                  'values = [0.0, 1.0]\ndirection = "up"\n')
    p = tmp_path / "sw.toml"
    p.write_text(text)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", str(p), "--no-progress", "--out", "o"]) == 1


# ------------------------------------------------------------------------------ item 6
GEAR = """\
name = "g"
mode = "direct"
main = "gear"
[fmus.gear]
model = "GearPair5"
[fmus.gear.parameters]
{params}
[run]
start = {start}
stop = {stop}
step = {step}
{extra}
"""


def _load_error(tmp_path, params="", start=0.0, stop=0.1, step=1e-3, extra=""):
    from gearfmu.scenario.types import ScenarioError
    p = tmp_path / "g.toml"
    p.write_text(GEAR.format(params=params, start=start, stop=stop, step=step, extra=extra))
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    return str(e.value)


@pytest.mark.parametrize("params, key, text", [
    # exclusive bounds and the cross-parameter rules of GearPairParams (the FMU's own)
    ("clearance = 0.0", "fmus.gear.parameters.clearance", "valid range: 0 < clearance"),
    ("viscosity = 0.0", "fmus.gear.parameters.viscosity", "valid range: 0 < viscosity"),
    ("unbalance1 = 1e-4", "fmus.gear.parameters.unbalance1", "< Cr = 7.62e-05"),
])
def test_parameter_rules_are_checked_at_load_with_file_and_key(tmp_path, params, key, text):
    msg = _load_error(tmp_path, params)
    assert msg.startswith(f"{tmp_path / 'g.toml'}: {key}: ") and text in msg, msg
    assert "GearPair5 refuses it at initialisation" in msg


def test_the_rules_are_the_fmus_own(tmp_path):
    """One source: the same values give the same message from the FMU definition."""
    from gearfmu.fmi.build import load_definition
    cls = load_definition("GearPair5")
    assert cls.parameter_problems({"unbalance1": 1e-4})[0][1] in _load_error(
        tmp_path, "unbalance1 = 1e-4")
    assert cls.parameter_problems({}) == []


def test_step_count_and_time_resolution_fail_at_load(tmp_path):
    msg = _load_error(tmp_path, step=1e-300)
    assert "run.step: 1e-300 s gives 1e+299 communication steps" in msg and "at most 1e+09" in msg
    # start 1e20: one ulp is 16384 s; a 1 s step cannot be represented
    msg = _load_error(tmp_path, start=1e20, stop=1e20 + 2 ** 16, step=1.0)
    assert "run.step: 1.0 s is below the time resolution at t = 1e+20 s" in msg, msg
    assert "one ulp = 1.64e+04 s" in msg


def test_analysis_data_requirements_name_the_analysis_and_keys(tmp_path):
    msg = _load_error(tmp_path, stop=0.005, step=1e-3, extra="[analyses.spectrum]")
    assert "analyses.spectrum: needs at least 8 recorded samples" in msg
    assert "run.record_every give 6" in msg


def test_sweep_of_a_connected_input_fails_at_load(tmp_path, fmu):
    text = scenario(tmp_path, fmu).read_text() + (
        '[sweep]\nparameter = "b.x_in"\nvalues = [0.0, 1.0]\ncontinuation = false\n')
    p = tmp_path / "sw.toml"
    p.write_text(text)
    from gearfmu.scenario.types import ScenarioError
    with pytest.raises(ScenarioError, match=r"sweep.parameter: 'b.x_in' is an input connected "
                       r"from a.x"):
        load_scenario(p)
