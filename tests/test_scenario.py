"""Scenario files (gearfmu.scenario): loading, validation messages, running, SSP export.

Exactness (tight):
* every scenario error class names the file, the dotted key and the reason;
* ``run_scenario`` writes exactly what the master computes (CSV with 17 significant digits
  round-trips float64), honours the transient and merges the analysis hook's figures;
* the SSP archive validates against the SSP 1.0 schemas (``fmpy.ssp.ssd.read_ssd`` with
  ``validate=True``, which also validates the referenced SSV), round-trips connections and
  parameters, and fmpy's own fixed-step Jacobi ``simulate_ssp`` on it equals the master's
  Jacobi run bit for bit - after undoing fmpy's one-step label shift (its row ``t_k`` holds
  the values at ``t_{k+1}``).
"""
from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

import toyfmus
from gearfmu.cosim import simulate
from gearfmu.scenario.types import CausalityError, MissingFMUError, MissingKeyError, ScenarioError, ScenarioSyntaxError, ScenarioTypeError, ScenarioValueError, UnknownKeyError, UnknownVariableError
from gearfmu.scenario.run import Result, export_ssp, run_scenario
from gearfmu.scenario.load import load_scenario

BASE = """\
name = "osc2"
description = "two coupled oscillators"
main = "a"
connections = ["a.x -> b.x_in", "b.x -> a.x_in"]

[fmus.a]
path = "ToyOscillator.fmu"
[fmus.a.parameters]
m = 1
k = 1.0
c = 0.1
kc = 0.5
v0 = 1.0

[fmus.b]
path = "ToyOscillator.fmu"
parameters = { m = 2.0, k = 3.0, c = 0.05, kc = 0.5, F0 = 0.25 }

[run]
start = 0.0
stop = 2.0
step = 0.0625
algorithm = "jacobi"
transient = 0.5

[analyses.poincare]
section = "a.x"
[analyses.orbit]

[sweep]
parameter = "b.F0"
start = 0.0
stop = 1.0
num = 5
direction = "both"
continuation = true
"""


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    return toyfmus.toy_fmus(tmp_path_factory)


@pytest.fixture
def fmu_dir(fmus):
    return fmus["ToyOscillator"].parent


def write(tmp_path, text, name="scn.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_load_valid_scenario(tmp_path, fmu_dir):
    sc = load_scenario(write(tmp_path, BASE), fmu_dir=fmu_dir)
    assert sc.name == "osc2" and sc.mode == "cosim" and sc.main == "a"
    assert [str(c) for c in sc.connections] == ["a.x -> b.x_in", "b.x -> a.x_in"]
    assert sc.fmus["a"].parameters["m"] == 1.0 and isinstance(sc.fmus["a"].parameters["m"], float)
    assert sc.fmus["a"].model == "ToyOscillator"
    assert sc.fmus["a"].path == (fmu_dir / "ToyOscillator.fmu").resolve()
    # default: every output of main, then its Real inputs
    assert sc.run.record == ("a.x", "a.v", "a.x_in", "a.F")
    assert (sc.run.stop, sc.run.step, sc.run.transient) == (2.0, 0.0625, 0.5)
    assert sc.analyses == {"poincare": {"section": "a.x"}, "orbit": {}}
    assert sc.sweep.values == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert sc.sweep.sequence() == (0.0, 0.25, 0.5, 0.75, 1.0, 0.75, 0.5, 0.25, 0.0)
    opts = sc.master_options()
    assert (opts.algorithm, opts.step, opts.stop, opts.max_rejections) == ("jacobi", 0.0625, 2.0, 4)
    assert opts.checkpoint_interval == 32
    sc1 = load_scenario(write(tmp_path, BASE.replace("transient = 0.5",
                                                     "transient = 0.5\ncheckpoint_interval = 1"),
                              "ck.toml"), fmu_dir=fmu_dir)
    assert sc1.master_options().checkpoint_interval == 1


def test_connection_tables_and_paths_relative_to_the_file(tmp_path, fmus):
    shutil.copy(fmus["ToyOscillator"], tmp_path / "ToyOscillator.fmu")
    text = BASE.replace('connections = ["a.x -> b.x_in", "b.x -> a.x_in"]\n', "") + """
[[connections]]
from = "a.x"
to = "b.x_in"
[[connections]]
from = "b.x"
to = "a.x_in"
"""
    sc = load_scenario(write(tmp_path, text))  # no fmu_dir: next to the scenario
    assert [str(c) for c in sc.connections] == ["a.x -> b.x_in", "b.x -> a.x_in"]
    assert sc.fmus["b"].path == (tmp_path / "ToyOscillator.fmu").resolve()


# (replace old -> new in BASE, error class, key, fragment of the reason)
ERROR_CASES = [
    ('main = "a"', 'main = "a"\nrun = [', ScenarioSyntaxError, "line 5, column 1",
     "invalid TOML: Invalid value"),
    ('main = "a"', 'main = "a"\nnmae = "x"', UnknownKeyError, "nmae", "did you mean 'name'"),
    ("step = 0.0625", "stepp = 0.0625", UnknownKeyError, "run.stepp", "did you mean 'step'"),
    ("[analyses.orbit]", "[analyses.orbt]", UnknownKeyError, "analyses.orbt",
     "did you mean 'orbit'"),
    ("direction =", "directon =", UnknownKeyError, "sweep.directon", "did you mean 'direction'"),
    ('path = "ToyOscillator.fmu"\n[fmus.a', 'path = "ToyOscillator.fmu"\nparams = {}\n[fmus.a',
     UnknownKeyError, "fmus.a.params", "did you mean 'parameters'"),
    ("step = 0.0625", "", MissingKeyError, "run.step", "required"),
    ("step = 0.0625", 'step = "fast"', ScenarioTypeError, "run.step", "must be a number"),
    ("k = 1.0", 'k = "stiff"', ScenarioTypeError, "fmus.a.parameters.k", "expects a Real"),
    ("step = 0.0625", "step = -0.0625", ScenarioValueError, "run.step", "must be > 0"),
    ('"jacobi"', '"jakobi"', ScenarioValueError, "run.algorithm", "did you mean 'jacobi'"),
    ("transient = 0.5", "transient = 2.5", ScenarioValueError, "run.transient",
     "shorter than the run"),
    ("transient = 0.5", "transient = 0.5\ncheckpoint_interval = 0", ScenarioValueError,
     "run.checkpoint_interval", ">= 1"),
    ('name = "osc2"', 'name = "osc 2/x"', ScenarioValueError, "name", "directory name"),
    ("num = 5", "num = 5\nvalues = [1.0]", ScenarioValueError, "sweep", "either 'values'"),
    ('"b.x -> a.x_in"', '"b.x -> a.x_in", "a.v -> b.x_in"', ScenarioValueError,
     "connections[2]", "already connected"),
    ("v0 = 1.0", "v0 = 1.0\nx_in = 0.5", ScenarioValueError, "fmus.a.parameters.x_in",
     "would be overwritten"),
    ('path = "ToyOscillator.fmu"\n[fmus.a', 'path = "Nope.fmu"\n[fmus.a', MissingFMUError,
     "fmus.a.path", "'Nope.fmu' not found"),
    ('"a.x -> b.x_in"', '"a.xx -> b.x_in"', UnknownVariableError, "connections[0]",
     "no variable 'xx' (did you mean 'x'"),
    ('"a.x -> b.x_in"', '"c.x -> b.x_in"', UnknownVariableError, "connections[0]",
     "no FMU 'c'"),
    ("k = 1.0", "kk = 1.0", UnknownVariableError, "fmus.a.parameters.kk", "no variable 'kk'"),
    ('main = "a"', 'main = "a"\n[run2]', UnknownKeyError, "run2", "did you mean 'run'"),
    ("algorithm =", 'record = ["a.x", "a.q"]\nalgorithm =', UnknownVariableError,
     "run.record[1]", "no variable 'q'"),
    ('"a.x -> b.x_in"', '"a.x_in -> b.x_in"', CausalityError, "connections[0]",
     "must start at an output"),
    ('"a.x -> b.x_in"', '"a.x -> b.v"', CausalityError, "connections[0]", "must end at an input"),
    ("k = 1.0", "x = 1.0", CausalityError, "fmus.a.parameters.x", "cannot be set"),
    ('parameter = "b.F0"', 'parameter = "b.k"', CausalityError, "sweep.continuation",
     "not 'tunable'"),
    ('parameter = "b.F0"', 'parameter = "b.x"', CausalityError, "sweep.parameter",
     "only a parameter or an input"),
]


@pytest.mark.parametrize("old,new,cls,key,reason", ERROR_CASES,
                         ids=[f"{c[2].__name__}-{c[3]}" for c in ERROR_CASES])
def test_every_error_names_file_key_and_reason(tmp_path, fmu_dir, old, new, cls, key, reason):
    assert old in BASE
    path = write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(cls) as ei:
        load_scenario(path, fmu_dir=fmu_dir)
    e = ei.value
    assert isinstance(e, ScenarioError) and type(e) is cls
    assert e.file == path and e.key == key and reason in e.reason, (e.key, e.reason)
    msg = str(e)
    assert msg.startswith(f"{path}: {key}: ") and reason in msg


def test_direct_mode_is_parsed_and_needs_a_runner(tmp_path, monkeypatch):
    # the loader also looks in ./fmus (where `gearfmu build` puts them): from tmp_path, so that
    # FMUs built into the checkout's fmus/ by an earlier run do not resolve Motor.fmu
    monkeypatch.chdir(tmp_path)
    text = """mode = "direct"
main = "gear"
[fmus.gear]
model = "GearPair6"
parameters = { k_g = 1.0e8 }
[fmus.motor]
path = "Motor.fmu"
[run]
stop = 0.01
step = 1e-5
"""
    path = write(tmp_path, text, "direct.toml")
    sc = load_scenario(path)       # FMU files not needed, not checked
    assert sc.mode == "direct" and sc.fmus["gear"].model == "GearPair6"
    assert sc.fmus["motor"].path is None and sc.fmus["motor"].model == "Motor"
    assert sc.fmus["gear"].parameters == {"k_g": 1.0e8} and sc.run.record == ()

    def fake(scenario, *, progress):
        t = np.linspace(0.0, 0.01, 3)
        return Result(scenario, t, {"gear.u1": 2 * t}, {"scenario": scenario.name, "steps": 2})

    # a runner given to run_scenario replaces the one the mode chooses
    res = run_scenario(sc, tmp_path / "out", progress=False, runner=fake)
    assert (tmp_path / "out" / "timeseries.csv").read_text().splitlines()[0] == "time,gear.u1"
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["steps"] == 2
    assert res.out_dir == tmp_path / "out"


def test_run_scenario_writes_what_the_master_computes(tmp_path, fmu_dir, monkeypatch, capsys):
    path = write(tmp_path, BASE.replace("algorithm =", 'record = ["a.x", "b.x", "a.x_in"]\n'
                                                       "algorithm =").replace(
        "transient = 0.5", "transient = 0.5\nrecord_every = 2"))
    sc = load_scenario(path, fmu_dir=fmu_dir)
    calls = []

    def peak(result, out_dir):
        calls.append(out_dir)
        assert (out_dir / "timeseries.csv").is_file()
        return {"peak_a_x": float(np.max(result["a.x"]))}

    monkeypatch.chdir(tmp_path)
    res = run_scenario(path, fmu_dir=fmu_dir, progress=True, analyses=[peak])
    out = tmp_path / "results" / "osc2"
    assert res.out_dir == Path("results") / "osc2" and calls == [res.out_dir]
    assert "gearfmu run osc2: done" in capsys.readouterr().err  # not a TTY: plain lines

    ref = simulate(sc.component_specs(), sc.connections, options=sc.master_options(),
                   record=["a.x", "b.x", "a.x_in"], start_time=0.5, every=2)
    data = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header == "time,a.x,b.x,a.x_in"
    assert np.array_equal(data[:, 0], ref.time) and np.array_equal(data[:, 1:], ref.values)
    assert ref.time[0] == 0.5 and np.allclose(np.diff(ref.time), 0.125, rtol=0, atol=1e-15)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 32 and summary["rejections"] == 0
    assert summary["samples"] == len(ref) == 13
    assert summary["peak_a_x"] == float(np.max(ref["a.x"]))
    assert set(summary["fmus"]) == {"a", "b"} and summary["fmus"]["a"]["do_step_calls"] == 32
    assert summary["order"] == ["a", "b"] and summary["order_note"] is None

    with pytest.raises(ValueError, match="already has"):
        run_scenario(path, tmp_path / "again", fmu_dir=fmu_dir, progress=False,
                     analyses=[lambda r, d: {"steps": 1}])


def test_export_ssp_round_trip_and_fmpy_simulation(tmp_path, fmu_dir):
    from fmpy.ssp.ssd import read_ssd
    from fmpy.ssp.simulation import simulate_ssp
    from gearfmu.cosim.ssp import parameter_set_for_fmpy

    # x(0) = 0 for both: fmpy's simulate_ssp starts every connector at 0.0, not at the
    # FMUs' initial outputs, so only then do the first steps see the same inputs
    path = write(tmp_path, BASE)
    sc = load_scenario(path, fmu_dir=fmu_dir)
    ssp = export_ssp(sc, tmp_path / "osc2.ssp")
    ssd = read_ssd(ssp, validate=True)             # SSD and the referenced SSV validate
    system = ssd.system
    assert [e.name for e in system.elements] == ["a", "b"]
    assert {(c.startElement, c.startConnector, c.endElement, c.endConnector)
            for c in system.connections} == {("a", "x", "b", "x_in"), ("b", "x", "a", "x_in")}
    # one binding per component, variable names of the FMU (where libcosim and Ecos look);
    # none at the system level
    assert system.parameterBindings == []
    for el in system.elements:
        (b,) = el.parameterBindings
        assert b.source == f"resources/osc2.{el.name}.ssv"
        (ps,) = b.parameterValues
        assert ps.name == "osc2"
        assert {p.name: (p.type, float(p.value)) for p in ps.parameters} == {
            k: ("Real", v) for k, v in sc.fmus[el.name].parameters.items()}
    pset = parameter_set_for_fmpy(ssd)          # the system-level form fmpy applies
    got = {p.name: (p.type, float(p.value)) for p in pset.parameters}
    want = {f"{n}.{k}": ("Real", v) for n, e in sc.fmus.items() for k, v in e.parameters.items()}
    assert got == want
    with zipfile.ZipFile(ssp) as zf:
        src = system.elements[0].source
        assert zf.read(src) == (fmu_dir / "ToyOscillator.fmu").read_bytes()
        ssd_xml = zf.read("SystemStructure.ssd").decode()
    assert 'algorithm="jacobi"' in ssd_xml and 'step="0.0625"' in ssd_xml

    fm = simulate_ssp(ssp, stop_time=2.0, step_size=0.0625, parameter_set=pset)
    ours = simulate(sc.component_specs(), sc.connections, options=sc.master_options(),
                    record=["a.x", "a.v", "b.x", "b.v"])
    assert fm.shape == (32,) and np.array_equal(fm["time"], ours.time[:-1])
    for name in ("a.x", "a.v", "b.x", "b.v"):
        assert np.array_equal(fm[name], ours[name][1:]), name   # label shift, then equal


def test_progress_estimate_leaves_out_the_first_step(monkeypatch, capsys):
    """The periodic progress line estimates the time left from the rate since the first
    update, not since the start: the first macro step of a run can hold seconds of one-off
    work (numba kernels loaded or compiled). Fake clock: start at 0, first step done at
    100 s, 10 more steps by 111 s -> 1.1 s per step, 89 steps left -> about 98 s (the rate
    since the start would say 898 s)."""
    import gearfmu.scenario.run as S

    clock = iter([0.0, 100.0, 111.0])
    monkeypatch.setattr(S._time, "perf_counter", lambda: next(clock))
    monkeypatch.setattr(S.sys.stderr, "isatty", lambda: False, raising=False)
    p = S._Progress(True, 100, "run", interval=10.0)
    p.update(1, 0.01)
    p.update(11, 0.11)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2
    assert "left" not in lines[0]
    assert "~98 s left" in lines[1]


GEOMETRY_SCENARIO = """mode = "direct"
main = "gear"
[fmus.gear]
model = "GearPair6"
[fmus.gear.parameters]
clearance = 5e-05
[fmus.gear.geometry]
module = 3e-3
z1 = 21
z2 = 74
face_width = 0.030
specific_load = 25600.0
[run]
stop = 0.01
step = 1e-5
"""


def test_geometry_table_defines_the_gear_pair_parameters(tmp_path):
    """``[fmus.gear.geometry]``: the loader turns the geometry into GearPair6's n1, R1, R2,
    masses, inertias, k0 and k_cos1..3 (design_gear_pair, 3 harmonics: what the FMU
    carries); the other parameters stay as given."""
    import math

    from gearfmu.physics.params import design_gear_pair
    sc = load_scenario(write(tmp_path, GEOMETRY_SCENARIO, "geo.toml"))
    p = sc.fmus["gear"].parameters
    assert p["clearance"] == 5e-05 and p["n1"] == 21
    # ISO 21771 base radii m z cos(20 deg) / 2 (closed form), solid steel discs of the
    # reference radius m z / 2 and the face width (7850 kg/m^3)
    assert p["R1"] == pytest.approx(3e-3 * 21 * math.cos(math.radians(20)) / 2, rel=1e-15)
    assert p["R2"] == pytest.approx(3e-3 * 74 * math.cos(math.radians(20)) / 2, rel=1e-15)
    assert p["m1"] == pytest.approx(7850 * math.pi * (3e-3 * 21 / 2) ** 2 * 0.030, rel=1e-14)
    # the same design as the Python API with the FMU's 3 harmonics, value for value
    d = design_gear_pair(module=3e-3, z1=21, z2=74, face_width=0.030, specific_load=25600.0,
                         harmonics=3)
    assert p["k0"] == d.params.k0
    assert [p[f"k_cos{k}"] for k in (1, 2, 3)] == list(d.params.k_cos)
    assert all(p[f"k_sin{k}"] == 0.0 for k in (1, 2, 3))
    assert set(p) == {"clearance", "n1", "R1", "R2", "m1", "m2", "I1", "I2", "k0",
                      "k_cos1", "k_cos2", "k_cos3", "k_sin1", "k_sin2", "k_sin3"}


@pytest.mark.parametrize("old, new, key, reason", [
    ("z1 = 21", "z1 = 4", "fmus.gear.geometry.z1", "'z1' = 4"),                 # z < 5
    ("z1 = 21", "z1 = 12", "fmus.gear.geometry.z1", "undercut"),                # z < 17.1
    ("face_width = 0.030", "face_width = -0.03", "fmus.gear.geometry.face_width", "> 0"),
    ("z2 = 74", "z2 = 74\nx1 = 2.0", "fmus.gear.geometry.x1", "x1"),            # pointed tip
    ("z2 = 74", "z2 = 74\nharmonics = 8", "fmus.gear.geometry.harmonics", "<= 3"),
    ("z2 = 74", "z2 = 74\nteeth = 3", "fmus.gear.geometry.teeth", "unknown key"),
    ("clearance = 5e-05", "clearance = 5e-05\nk0 = 1e8", "fmus.gear.parameters.k0",
     "derived from"),
    ("model = \"GearPair6\"", "model = \"Shaft\"", "fmus.gear.geometry", "gear-pair FMUs"),
])
def test_bad_geometry_is_a_scenario_error_naming_the_key(tmp_path, old, new, key, reason):
    assert old in GEOMETRY_SCENARIO
    path = write(tmp_path, GEOMETRY_SCENARIO.replace(old, new), "bad.toml")
    with pytest.raises(ScenarioError) as e:
        load_scenario(path)
    assert e.value.file == path and e.value.key == key, (e.value.key, e.value.reason)
    assert reason in e.value.reason, e.value.reason
