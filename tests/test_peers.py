"""gearfmu's FMUs and its exported SSP in two co-simulation engines nobody here wrote:
libcosim (``libcosimpy``) and Ecos (``ecospy`` + ``tbb``); ``pip install -e ".[test,peers]"``.

Every engine run is a child process (:func:`gearfmu.peers.run_subprocess`, which does not
import gearfmu): libcosim aborts its process on an FMU error, and a run must not take the
test process with it. Tests of an engine skip, with the reason, when it does not import.

The FMU set comes from the ``fmus`` fixture, parametrized by backend: ``native`` (the default
FMUs, compiled from the numba kernels) and ``pythonfmu``. The pythonfmu FMUs cannot be loaded
one after another in one process (the second and later ones fail to import their modules,
libcosim then segfaults): that case is skipped for them, with that reason; the native ones
run it.

Tolerances, and why
-------------------
* Parameters read back from the engines: exactly the scenario's values.
* End time: Ecos adds ``h`` 600 times, within 1e-9 relative of the master's ``t0 + N h``
  (measured 5e-15). libcosim truncates the SSP's step to whole nanoseconds: T_M =
  313429.83 ns runs as 313429 ns, the end is exactly ``600 * 313429 ns``, 499 ns (2.7e-6
  relative) before the scenario's stop. With ``--exact-ns-step`` it ends exactly on the
  exported stop time (``600 * 313430 ns``).
* States at the end, against gearfmu's master run with the same step: displacements to
  1e-10 m (1.3e-6 of the clearance), speeds to 1e-9 relative. Not tighter, because the
  engines pass communication points that differ from the master's ``t0 + k h`` in the last
  bits (Ecos accumulates ``t += h``; libcosim converts integer nanoseconds); the gear FMU's
  adaptive DOP853 (rtol 1e-9) then takes other sub-steps, and over 600 mesh periods of the
  whirl orbit that shows as ~1e-11 m: changing the master's step by one ulp moves u1 by
  1.4e-12 m; measured engine-master differences 0.9e-11 m (Ecos) and 1.8e-11 m (libcosim).
* Same engine, same inputs (two instances vs each alone, OSP config vs SSP, Ecos's
  proxyfmu vs in-process): bit for bit.
"""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from gearfmu.physics.params import GearPairParams

from gearfmu import peers
from gearfmu.cosim import ComponentSpec, MasterOptions, simulate
from gearfmu.cosim.ssp import NS, ns_exact_options, parameter_set_for_fmpy
from gearfmu.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "nominal.toml"
FIVE = ("GearPair6", "GearPair5", "Motor", "Load", "FlexibleTrain")
STATES = ("gear.u1", "gear.v1", "gear.u2", "gear.v2", "gear.omega1", "gear.omega2")
X_ATOL = 1e-10          # m, displacements (see the module docstring)
W_RTOL = 1e-9           # speeds


# ---------------------------------------------------------------------------- fixtures
@dataclasses.dataclass
class FmuSet:
    """The FMUs under test: ``paths[name]``; what the backend cannot do (reason or None)."""
    backend: str
    paths: dict
    sequential_problem: str | None = None

    @property
    def dir(self) -> Path:
        return self.paths["Motor"].parent


BACKENDS = ["native", "pythonfmu"]


@pytest.fixture(scope="module", params=BACKENDS)
def fmus(request, fmu_path):
    if request.param == "pythonfmu":
        return FmuSet("pythonfmu", {n: fmu_path(n, "pythonfmu") for n in FIVE},
                      sequential_problem="pythonfmu FMUs loaded one after another in one "
                      "process break from the second on (issue #15)")
    if request.param == "native":
        return FmuSet("native", {n: fmu_path(n, "native") for n in FIVE})
    raise AssertionError(request.param)


_AVAILABLE: dict = {}


def _engine_problem(engine: str) -> str | None:
    """Why `engine` cannot run here (checked once, in a child process), or None."""
    if engine not in _AVAILABLE:
        setup = "setup_libcosim" if engine == "libcosim" else "setup_ecos"
        p = subprocess.run([sys.executable, "-c", f"import gearfmu.peers as p; p.{setup}()"],
                           capture_output=True, text=True, timeout=120)
        _AVAILABLE[engine] = None if p.returncode == 0 else (
            (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[-1])
    return _AVAILABLE[engine]


@pytest.fixture(params=peers.ENGINES)
def engine(request):
    problem = _engine_problem(request.param)
    if problem:
        pytest.skip(f"{request.param} does not run here: {problem}")
    return request.param


def _run(spec, **kw):
    rc, res, out = peers.run_subprocess(spec, **kw)
    assert rc == 0 and res is not None, f"exit {rc}\n{out[-4000:]}"
    return res


@pytest.fixture(scope="module")
def nominal(fmus):
    return load_scenario(NOMINAL, fmu_dir=fmus.dir)


def _master_end(sc, **overrides):
    opts = sc.master_options(**overrides)
    rec = simulate(sc.component_specs(), sc.connections, options=opts, record=STATES)
    return float(rec.time[-1]), {k: float(rec[k][-1]) for k in STATES}, opts


@pytest.fixture(scope="module")
def master_nominal(nominal):
    return _master_end(nominal)


def _export(sc_path, out, fmus, *extra):
    from gearfmu.cli import main
    assert main(["export-ssp", str(sc_path), "-o", str(out), "--fmu-dir", str(fmus.dir),
                 *extra]) == 0
    return out


def _assert_states(got: dict, want: dict, what: str):
    for k in STATES:
        if k.split(".")[1].startswith("omega"):
            assert got[k] == pytest.approx(want[k], rel=W_RTOL, abs=0), (what, k)
        else:
            assert abs(got[k] - want[k]) <= X_ATOL, (what, k, got[k] - want[k])


READ_PARAMS = {"gear.omega1_start": "omega1_start", "motor.law": "law", "motor.M0": "M0",
               "load.M20": "M20", "load.a": "a"}


def _scenario_param(sc, name):
    comp, var = name.split(".")
    return sc.fmus[comp].parameters[var]


# ---------------------------------------------------------------------------- the export
def test_exported_ssp_is_what_the_engines_read(tmp_path, fmus, nominal):
    """No engine needed: one SSV per component with FMU variable names (where libcosim and
    Ecos read them), connector units, the OSP step annotation, the exact-ns option, and the
    OspSystemStructure.xml."""
    ssp = _export(NOMINAL, tmp_path / "n.ssp", fmus, "--osp", str(tmp_path / "osp"))
    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
        ssv = {n: ET.fromstring(zf.read(n)) for n in zf.namelist() if n.endswith(".ssv")}
    q = lambda p, t: f"{{{NS[p]}}}{t}"  # noqa: E731
    system = root.find(q("ssd", "System"))
    assert system.find(q("ssd", "ParameterBindings")) is None
    for comp in system.iter(q("ssd", "Component")):
        name = comp.get("name")
        (b,) = comp.findall(f"{q('ssd', 'ParameterBindings')}/{q('ssd', 'ParameterBinding')}")
        ps = ssv[b.get("source")]
        assert ps.get("name") == "nominal"
        got = {p.get("name"): float(next(iter(p)).get("value"))
               for p in ps.iter(q("ssv", "Parameter"))}
        assert got == {k: float(v) for k, v in nominal.fmus[name].parameters.items()}
    units = {u.get("name") for u in root.find(q("ssd", "Units"))}
    m1 = [c for c in root.iter(q("ssd", "Connector")) if c.get("name") == "M1"][0]
    assert next(iter(m1)).get("unit") == "N.m" and {"N.m", "rad/s", "m"} <= units
    exp = peers.read_experiment(ssp)
    opts = nominal.master_options()
    assert exp == {"start": opts.start, "stop": opts.stop, "step": opts.step}
    # fmpy's form of the same parameters
    from fmpy.ssp.ssd import read_ssd
    got = {p.name: float(p.value) for p in parameter_set_for_fmpy(read_ssd(ssp)).parameters}
    assert got == {f"{c}.{k}": float(v) for c, e in nominal.fmus.items()
                   for k, v in e.parameters.items()}
    # the OSP system structure
    osp = ET.parse(tmp_path / "osp" / "OspSystemStructure.xml").getroot()
    o = lambda t: f"{{{peers_osp_ns()}}}{t}"  # noqa: E731
    assert float(osp.findtext(o("BaseStepSize"))) == opts.step
    assert sorted(s.get("source") for s in osp.iter(o("Simulator"))) == [
        "GearPair6.fmu", "Load.fmu", "Motor.fmu"]
    assert all((tmp_path / "osp" / f).is_file() for f in ("GearPair6.fmu", "Load.fmu", "Motor.fmu"))
    # --exact-ns-step: whole nanoseconds, same number of steps
    exact = peers.read_experiment(_export(NOMINAL, tmp_path / "x.ssp", fmus, "--exact-ns-step"))
    assert int(exact["step"] * 1e9) == round(exact["step"] * 1e9) == 313430
    assert round(exact["stop"] * 1e9) == 600 * 313430 and exact["stop"] == 600 * 313430 / 1e9


def peers_osp_ns():
    from gearfmu.cosim.ssp import OSP_CONFIG_NS
    return OSP_CONFIG_NS


def test_ns_exact_options_truncate_to_the_intended_nanoseconds():
    """libcosim truncates seconds to nanoseconds; about 2 % of n / 1e9 would lose 1 ns."""
    for n in (1, 3, 7, 313430, 999999, 123456789):
        o = ns_exact_options(MasterOptions(step=n * 1e-9 + 3e-13, start=0.0, stop=10 * n * 1e-9))
        assert int(o.step * 1e9) == n == round(o.step * 1e9)
        assert round((o.stop - o.start) / o.step) == 10
    bad = [n for n in range(1, 20000) if int((n / 1e9) * 1e9) != n]
    assert bad, "the premise: some n / 1e9 truncate to n - 1"
    for n in bad[:200]:
        assert int(ns_exact_options(MasterOptions(step=n / 1e9)).step * 1e9) == n


# ---------------------------------------------------------------------------- each FMU alone
ALONE_STEP, ALONE_STEPS = 1e-4, 10   # 1e-4 s = 100000 ns exactly


def _outputs(path, with_units: bool = False):
    from fmpy import read_model_description
    outs = [(v.name, v.unit) for v in read_model_description(str(path)).modelVariables
            if v.causality == "output" and v.type == "Real"]
    return outs if with_units else [n for n, _ in outs]


@pytest.mark.parametrize("name", FIVE)
def test_each_fmu_alone(engine, fmus, name):
    """Each FMU alone with its default parameters, loaded by the engine's own API: 10 steps
    of 1e-4 s, every Real output at the end equal to gearfmu's master to 1e-9 of the largest
    output of the same unit, forces [N] to 1e-7. The engines' communication points differ
    from the master's in the last bits (libcosim: 3e5 ns -> 0.0003; the master 3 * 1e-4 =
    0.00030000000000000003), and the FMU's adaptive integrator (rtol 1e-9) then takes other
    sub-steps; the stiff oil film turns the tiny displacement differences into larger force
    differences: FlexibleTrain's Fb2y = -573.48 N differs by 9.7e-6 N in Ecos (1.7e-8) and
    1.4e-6 N in libcosim on one machine, 6.8e-5 N (1.2e-7) on another, while its u1 agrees to
    1e-15. Two runs on other sub-step sequences can differ by the integrator's global error:
    about (internal steps) x rtol, ~1e3 x 1e-9 for the stiff train over these 10 steps, so the
    forces are held to 1e-6 of the largest force. Motor and Load agree exactly.
    FlexibleTrain runs at rtol = atol = 1e-9 here (its default is 1e-7 since 2026-12-25,
    docs/fmus.md): the tolerance these bounds were measured and reasoned at."""
    path = fmus.paths[name]
    units = dict(_outputs(path, with_units=True))
    outs = list(units)
    params = {"rtol": 1e-9, "atol": 1e-9} if name == "FlexibleTrain" else {}
    res = _run(dict(engine=engine, route="api", step=ALONE_STEP, steps=ALONE_STEPS,
                    components=[{"name": "x", "path": str(path), "parameters": params}],
                    read=[f"x.{v}" for v in outs]))
    rec = simulate([ComponentSpec("x", path, params)], options=MasterOptions(
        step=ALONE_STEP, stop=ALONE_STEPS * ALONE_STEP), record=[f"x.{v}" for v in outs])
    assert res["time"] == pytest.approx(ALONE_STEPS * ALONE_STEP, rel=1e-12)
    want = {v: float(rec[f"x.{v}"][-1]) for v in outs}
    scale = {}
    for v in outs:
        scale[units[v]] = max(scale.get(units[v], 0.0), abs(want[v]))
    for v in outs:
        tol = (1e-6 if units[v] == "N" else 1e-9) * scale[units[v]] + 1e-300
        assert abs(res["values"][f"x.{v}"] - want[v]) <= tol, (v, res["values"][f"x.{v}"], want[v])
    assert any(res["values"][f"x.{v}"] != 0.0 for v in outs)  # not the silent all-zero run


# ---------------------------------------------------------------------------- the nominal SSP
def test_exported_nominal_ssp_runs_as_the_scenario_means(engine, tmp_path, fmus, nominal,
                                                          master_nominal):
    """``gearfmu export-ssp scenarios/nominal.toml``, loaded with no step given by hand
    (libcosim reads the OSP annotation; Ecos's API needs a step: it is read from the same
    annotation by gearfmu.peers.read_experiment), parameters applied, end as the master."""
    ssp = _export(NOMINAL, tmp_path / "nominal.ssp", fmus)
    res = _run(dict(engine=engine, route="ssp", ssp=str(ssp),
                    read=list(STATES) + list(READ_PARAMS)))
    for name in READ_PARAMS:
        assert res["values"][name] == _scenario_param(nominal, name), name
    t_master, end, opts = master_nominal
    assert res["steps"] == 600
    if engine == "ecos":
        assert res["time"] == pytest.approx(t_master, rel=1e-9, abs=0)
        _assert_states(res["values"], end, "ecos vs master")
    else:
        ns = int(opts.step * 1e9)                         # libcosim truncates: 313429 ns
        assert ns == 313429
        assert round(res["time"] * 1e9) == 600 * ns
        assert 0 < t_master - res["time"] <= 600e-9        # 499 ns early: its clock
        t_ns, end_ns, _ = _master_end(nominal, step=ns * 1e-9, stop=600 * ns * 1e-9)
        _assert_states(res["values"], end_ns, "libcosim vs master at 313429 ns")


def test_exact_ns_step_export_ends_on_the_stop_time(engine, tmp_path, fmus, nominal):
    """``--exact-ns-step``: libcosim ends exactly on the exported stop (600 x 313430 ns);
    both engines agree with the master run at that step."""
    ssp = _export(NOMINAL, tmp_path / "exact.ssp", fmus, "--exact-ns-step")
    exp = peers.read_experiment(ssp)
    res = _run(dict(engine=engine, route="ssp", ssp=str(ssp), read=list(STATES)))
    opts = ns_exact_options(nominal.master_options())
    assert (exp["step"], exp["stop"]) == (opts.step, opts.stop)
    if engine == "libcosim":
        assert round(res["time"] * 1e9) == 600 * 313430 and res["time"] == opts.stop
    else:
        assert res["time"] == pytest.approx(opts.stop, rel=1e-9, abs=0)
    _, end, _ = _master_end(nominal, step=opts.step, stop=opts.stop)
    _assert_states(res["values"], end, f"{engine} vs master at 313430 ns")


def test_libcosim_osp_config_equals_its_ssp_run(tmp_path, fmus):
    """``--osp DIR``: libcosim's own OspSystemStructure.xml runs bit for bit as the SSP."""
    problem = _engine_problem("libcosim")
    if problem:
        pytest.skip(f"libcosim does not run here: {problem}")
    ssp = _export(NOMINAL, tmp_path / "n.ssp", fmus, "--osp", str(tmp_path / "osp"))
    read = list(STATES) + list(READ_PARAMS)
    a = _run(dict(engine="libcosim", route="ssp", ssp=str(ssp), read=read))
    b = _run(dict(engine="libcosim", route="osp",
                  osp=str(tmp_path / "osp" / "OspSystemStructure.xml"), read=read))
    assert (a["time"], a["values"]) == (b["time"], b["values"])


def _nominal_api(nominal, **kw):
    return dict(route="api", step=nominal.run.step, steps=600,
                components=[{"name": e.name, "path": str(e.path), "parameters": dict(e.parameters)}
                            for e in nominal.fmus.values()],
                connections=[str(c) for c in nominal.connections], read=list(STATES), **kw)


_SHELL_EXIT = ("a C/C++ process that loaded pythonfmu kernel-shell FMUs (the ecos program, "
               "proxyfmu's servers; also the plain C host with GearPair6 alone) ends with "
               "SIGSEGV at exit, after the run completed and its results were written: glibc "
               "finds its heap damaged while Py_FinalizeEx (run by pythonfmu's interpreter "
               "thread) frees the kernels' code objects; cause not found (docs/other-tools.md, "
               "Ecos). Not strict: the damage depends on the heap layout (with "
               "PYTHONMALLOC=malloc_debug the same runs exit 0), so a run can pass")


def _shell_exit_known(request, fmus):
    if fmus.backend == "pythonfmu":
        request.applymarker(pytest.mark.xfail(strict=False, reason=_SHELL_EXIT))


def test_ecos_proxyfmu_equals_in_process(nominal, tmp_path, fmus, request):
    """Ecos's out-of-process FMUs (proxyfmu, after gearfmu.peers set its exec bit and
    LD_LIBRARY_PATH) give the in-process results bit for bit."""
    _shell_exit_known(request, fmus)
    problem = _engine_problem("ecos")
    if problem:
        pytest.skip(f"ecos does not run here: {problem}")
    a = _run(dict(engine="ecos", **_nominal_api(nominal)))
    b = _run(dict(engine="ecos", proxy=True, **_nominal_api(nominal)), cwd=tmp_path)
    assert (tmp_path / "logs" / "gear.txt").is_file()     # proxyfmu's log, in the cwd
    assert a["values"] == b["values"] and a["time"] == b["time"]
    assert a["values"]["gear.u1"] != 0.0


# ---------------------------------------------------------------------------- several FMUs
def test_fmus_loaded_one_after_another_in_one_process(engine, fmus):
    """GearPair6, FlexibleTrain, Motor, each loaded, run and freed in turn by one engine
    process, give what each gives alone in a fresh process."""
    if fmus.sequential_problem:
        pytest.skip(fmus.sequential_problem)
    specs = [dict(engine=engine, route="api", step=ALONE_STEP, steps=3,
                  components=[{"name": "x", "path": str(fmus.paths[n]), "parameters": {}}],
                  read=[f"x.{v}" for v in _outputs(fmus.paths[n])])
             for n in ("GearPair6", "FlexibleTrain", "Motor")]
    rc, together, out = peers.run_subprocess(specs)
    assert rc == 0 and len(together) == 3, out[-4000:]
    for spec, got in zip(specs, together):
        assert got["values"] == _run(spec)["values"]


def test_two_gearpair6_instances_are_independent(engine, fmus):
    """Two GearPair6 instances with different parameters in one system: each ends exactly
    where it ends alone (same engine, bit for bit)."""
    path = str(fmus.paths["GearPair6"])
    pa = {"omega1_start": 626.4545383134464}
    pb = {"omega1_start": 400.0, "clearance": 9.0e-5, "viscosity": 0.01}
    read = ["u1", "v1", "omega1", "F_mesh"]

    def spec(comps):
        return dict(engine=engine, route="api", step=ALONE_STEP, steps=ALONE_STEPS,
                    components=[{"name": n, "path": path, "parameters": p} for n, p in comps],
                    read=[f"{n}.{v}" for n, _ in comps for v in read] +
                    [f"{n}.{k}" for n, p in comps for k in p])

    both = _run(spec([("a", pa), ("b", pb)]))["values"]
    alone_a = _run(spec([("a", pa)]))["values"]
    alone_b = _run(spec([("b", pb)]))["values"]
    assert both == {**alone_a, **alone_b}
    assert both["a.omega1_start"] == 626.4545383134464 and both["b.clearance"] == 9.0e-5
    assert both["a.u1"] != both["b.u1"] and both["a.omega1"] != both["b.omega1"]


# ---------------------------------------------------------------------------- a bad parameter
BAD_MESSAGE = "GearPair6: parameter 'clearance' = -1.0 m is invalid; valid range: 0 < clearance"


def test_bad_parameter_message_and_engine_reaction(engine, fmus):
    """clearance = -1 m: the FMU's message names parameter, value and range. libcosim then
    aborts the process (SIGABRT: exit 134 in a shell, -6 from subprocess), with the message
    in its 'terminate called ... cosim::error' line. Ecos goes on: init() returns True, every
    doStep is refused by the FMU ('fmi2DoStep is not allowed in error state'), the outputs
    stay 0.0, and the FMU's messages appear only at log level debug."""
    spec = dict(engine=engine, route="api", step=ALONE_STEP, steps=3,
                components=[{"name": "g", "path": str(fmus.paths["GearPair6"]),
                             "parameters": {"clearance": -1.0}}],
                read=["g.u1", "g.clearance"])
    rc, res, out = peers.run_subprocess(spec)
    if engine == "libcosim":
        assert rc in (-6, 134) and res is None, (rc, out[-3000:])
        assert BAD_MESSAGE in out
        assert "cosim::error" in out and f"Model error: {BAD_MESSAGE}" in out
    else:
        assert rc == 0 and res["initialized"] is True and res["time"] == pytest.approx(3e-4)
        assert res["values"] == {"g.u1": 0.0, "g.clearance": -1.0}
        assert BAD_MESSAGE not in out                       # silent at its default level
        rc, res, out = peers.run_subprocess({**spec, "log_level": "debug"})
        assert rc == 0 and BAD_MESSAGE in out
        assert "fmi2DoStep is not allowed in error state" in out


def test_ecos_command_line_runs_the_exported_ssp(tmp_path, fmus, nominal, request):
    """The ``ecos`` program that ecospy installs (exec bit and LD_LIBRARY_PATH from
    gearfmu.peers), as in docs/other-tools.md: the SSP with ``--parameterSet nominal``
    applies the scenario's parameters (without it Ecos applies none) and writes a CSV."""
    _shell_exit_known(request, fmus)
    problem = _engine_problem("ecos")
    if problem:
        pytest.skip(f"ecos does not run here: {problem}")
    # the nominal scenario with a motor torque other than the FMU's default (the shipped one
    # equals it), so that the CSV tells an applied set from none
    scen = tmp_path / "nominal.toml"
    scen.write_text(NOMINAL.read_text().replace("M0 = 10.571394630814554", "M0 = 9.5"))
    ssp = _export(scen, tmp_path / "nominal.ssp", fmus)
    exe = Path(peers._ecos_binaries()) / "ecos"
    h = nominal.run.step
    env = peers.child_environment()
    for pset in ("nominal", None):
        cwd = tmp_path / f"run-{pset}"
        cwd.mkdir()
        p = subprocess.run([str(exe), "simulate", "--path", str(ssp), "--stepSize", repr(h),
                            "--stopTime", repr(10 * h), "-l", "debug"]
                           + (["--parameterSet", pset] if pset else []),
                           cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stdout + p.stderr
        (csv,) = cwd.glob("*.csv")
        head, *rows = csv.read_text().splitlines()
        cols = [c.strip() for c in head.split(",")]
        last = dict(zip(cols, (c.strip() for c in rows[-1].split(","))))
        m0 = float(last["motor::M0[REAL]"])
        if pset:
            assert "Parameterset 'nominal' applied to 3 instances" in p.stdout + p.stderr
            assert m0 == pytest.approx(9.5, abs=1e-6)
        else:
            assert "applied to" not in p.stdout + p.stderr
            assert m0 == pytest.approx(GearPairParams().M1.M0, abs=1e-6)   # the FMU's default
        assert float(last["gear::u1[REAL]"]) != 0.0


def test_libcosim_without_the_step_annotation_crashes(tmp_path, fmus):
    """Why the export writes the OSP step annotation: the same SSP without it, loaded by
    libcosim with no step given, ends the process with a segmentation fault and no message
    (exit 139 in a shell, -11 from subprocess)."""
    import re
    problem = _engine_problem("libcosim")
    if problem:
        pytest.skip(f"libcosim does not run here: {problem}")
    ssp = _export(NOMINAL, tmp_path / "n.ssp", fmus)
    bare = tmp_path / "no-step.ssp"
    with zipfile.ZipFile(ssp) as a, zipfile.ZipFile(bare, "w") as b:
        for n in a.namelist():
            d = a.read(n)
            if n == "SystemStructure.ssd":
                d = re.sub(rb"<ssd:DefaultExperiment ([^>]*)>.*?</ssd:DefaultExperiment>",
                           rb"<ssd:DefaultExperiment \1/>", d, flags=re.S)
                assert b"FixedStepAlgorithm" not in d
            b.writestr(n, d)
    assert peers.read_experiment(bare)["step"] is None
    rc, res, out = peers.run_subprocess(dict(engine="libcosim", route="ssp", ssp=str(bare),
                                             steps=3, read=["gear.u1"]))
    assert rc in (-11, 139) and res is None, (rc, out[-2000:])


def test_ecos_setup_restores_the_exec_bit_and_library_path():
    """ecospy installs binaries/proxyfmu without its exec bit and needs libtbb.so.12 from the
    tbb package, which is not on the loader's path: gearfmu.peers.setup_ecos() sets the bit
    (when the file is writable) and prepends the tbb directory to LD_LIBRARY_PATH."""
    import os
    import stat
    problem = _engine_problem("ecos")
    if problem:
        pytest.skip(f"ecos does not run here: {problem}")
    d = peers.tbb_library_dir()
    assert (d / "libtbb.so.12").exists()
    assert peers.child_environment({"LD_LIBRARY_PATH": "/x"})["LD_LIBRARY_PATH"] == f"{d}:/x"
    proxy = Path(peers._ecos_binaries()) / "proxyfmu"
    if not os.access(proxy, os.W_OK):
        pytest.skip(f"{proxy} is not writable here")
    mode = proxy.stat().st_mode
    proxy.chmod(mode & ~(stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH))   # as pip installs it
    try:
        p = subprocess.run([sys.executable, "-c", "import gearfmu.peers as p; p.setup_ecos(); "
                            "import os; print(os.environ['LD_LIBRARY_PATH']); "
                            "print(p.ecos_proxy_problem())"],
                           capture_output=True, text=True, timeout=120,
                           env={k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"})
        assert p.returncode == 0, p.stderr
        assert p.stdout.split() == [str(d), "None"]
        assert proxy.stat().st_mode & stat.S_IXUSR
    finally:
        proxy.chmod(proxy.stat().st_mode | (mode & (stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)))


def test_ecos_applies_the_exported_non_default_parameters(tmp_path, fmu_path):
    """Ecos 0.7.2 applies an SSP parameter set only when it is named and that name is given
    to ``init(parameter_set=...)`` (else it runs the FMUs' defaults, silently). The export
    names every component's set after the scenario and gearfmu.peers passes that name
    (the SSD's name): the nominal scenario with motor, load and start speed all different
    from the FMUs' defaults runs in Ecos from the exported SSP with those values read back
    exactly and ends where gearfmu's master ends (tolerances: module docstring). Native
    FMUs only (the pythonfmu case is the same archive format)."""
    problem = _engine_problem("ecos")
    if problem:
        pytest.skip(f"ecos does not run here: {problem}")
    fmus = FmuSet("native", {n: fmu_path(n, "native") for n in ("GearPair6", "Motor", "Load")})
    text = NOMINAL.read_text()
    for old, new in (("M0 = 10.571394630814554", "M0 = 9.5"),
                     ("M20 = 21.142789261629108", "M20 = 19.0"),      # balanced: R2 = 2 R1
                     ("omega1_start = 626.4545383134464", "omega1_start = 600.0")):
        assert old in text
        text = text.replace(old, new)
    scen = tmp_path / "nominal.toml"
    scen.write_text(text)
    sc = load_scenario(scen, fmu_dir=fmus.dir)
    ssp = _export(scen, tmp_path / "nominal.ssp", fmus)
    with zipfile.ZipFile(ssp) as zf:
        assert ET.fromstring(zf.read("SystemStructure.ssd")).get("name") == "nominal"
    res = _run(dict(engine="ecos", route="ssp", ssp=str(ssp),
                    read=list(STATES) + list(READ_PARAMS)))
    want = {"gear.omega1_start": 600.0, "motor.law": 1, "motor.M0": 9.5, "load.M20": 19.0,
            "load.a": 0.0}
    assert {k: res["values"][k] for k in READ_PARAMS} == want
    defaults = GearPairParams()
    assert want["motor.M0"] != defaults.M1.M0 and want["load.M20"] != defaults.M2.M0
    t_master, end, _ = _master_end(sc)
    assert res["steps"] == 600 and res["time"] == pytest.approx(t_master, rel=1e-9, abs=0)
    _assert_states(res["values"], end, "ecos vs master, non-default parameters")
    # the run is not the defaults' run: the speed stays near 600 rad/s, not 626
    assert res["values"]["gear.omega1"] == pytest.approx(600.0, rel=1e-3)


# ---------------------------------------------------------------------------- cofmpy
COFMUPY_HOST = ROOT / "tests" / "cofmupy_host" / "run_nominal.py"


def _cofmpy_python() -> tuple[str | None, str]:
    """(interpreter with cofmupy, or None; why not). cofmpy 0.2.0 installs cofmupy 1.0.0,
    which pins fmpy 0.3.20 and pythonfmu 0.6.3 (gearfmu needs fmpy >= 0.3.32, pythonfmu
    0.7.0), so it lives in its own environment, named by GEARFMU_COFMPY_PYTHON; else this
    interpreter if it imports cofmupy (docs/other-tools.md)."""
    import os
    for py in (os.environ.get("GEARFMU_COFMPY_PYTHON"), sys.executable):
        if py and subprocess.run([py, "-c", "import cofmupy"], capture_output=True,
                                 timeout=300).returncode == 0:
            return py, ""
    return None, ("cofmupy (pip install cofmpy==0.2.0) is not importable here; it pins fmpy "
                  "0.3.20 and pythonfmu 0.6.3: install it in its own venv and set "
                  "GEARFMU_COFMPY_PYTHON to that venv's python")


def _cofmupy(fmu_dir, tmp_path, mode):
    py, why = _cofmpy_python()
    if py is None:
        pytest.skip(why)
    out = tmp_path / f"{mode}.json"
    p = subprocess.run([py, str(COFMUPY_HOST), str(fmu_dir), str(out), mode], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    return p, (json.loads(out.read_text()) if p.returncode == 0 and out.is_file() else None)


@pytest.fixture(scope="module")
def native_chain(fmu_path):
    return FmuSet("native", {n: fmu_path(n, "native") for n in ("GearPair6", "Motor", "Load")})


def test_cofmpy_with_the_workaround_runs_the_nominal_chain_as_the_master(tmp_path, native_chain):
    """cofmupy (cofmpy 0.2.0) with the two workarounds of docs/other-tools.md (outputs read
    by type, inputs' initial values in its configuration), Jacobi, 600 steps of T_M: ends
    where gearfmu's master ends with Jacobi at the same step (cofmupy accumulates t += h as
    Ecos does: the module docstring's tolerances). Skips with the reason where cofmupy is
    missing or fails."""
    p, res = _cofmupy(native_chain.dir, tmp_path, "workaround")
    if res is None:
        pytest.skip(f"cofmupy failed (exit {p.returncode}): "
                    f"{(p.stdout + p.stderr).strip().splitlines()[-1:]}")
    sc = load_scenario(NOMINAL, fmu_dir=native_chain.dir)
    t_master, end, _ = _master_end(sc, algorithm="jacobi")
    assert res["time"] == pytest.approx(t_master, rel=1e-9, abs=0)
    _assert_states(res["values"], end, "cofmupy vs master (jacobi)")


def test_cofmpy_as_it_is_stops_on_the_integer_output(tmp_path, native_chain):
    """cofmupy unpatched reads GearPair6's Integer output n_section with fmi2GetReal; the FMU
    refuses with fmi2Error and says why (FMI 2.0: value references are per type), cofmupy
    raises. Skips (the doc is then out of date) if cofmupy reads by type one day."""
    p, res = _cofmupy(native_chain.dir, tmp_path, "plain")
    if p.returncode == 0:
        pytest.skip("cofmupy now runs GearPair6 unpatched: update docs/other-tools.md")
    out = p.stdout + p.stderr
    assert "fmi2GetReal: no Real variable with value reference" in out, out[-3000:]
    assert "fmi2GetReal failed with status 3" in out


# ---------------------------------------------------------------------------- the two-stage chain
CHAIN_STATES = tuple(f"stage{k}.{v}" for k in (1, 2)
                     for v in ("u1", "v1", "u2", "v2", "omega1", "omega2")) + ("shaft1.T",)
#: read back from the engines: parameters that only the chain scenario sets
CHAIN_PARAMS = ("stage1.k0", "stage1.k_cos2", "stage2.k0", "stage2.R1", "stage2.omega1_start",
                "shaft1.k_t", "shaft1.Delta0", "shaft1.T_start")


@pytest.fixture(scope="module")
def chain_ssp(fmu_path, tmp_path_factory):
    """The two-stage reducer (scenarios/two-stage.toml's stages and shaft) over 2 mesh
    periods of stage 1 at T_M1/128 (256 steps: Jacobi is stable there, omega_t h = 0.11;
    at T_M1/32 it is not, in the master as in both engines), exported with
    ``--exact-ns-step`` (libcosim's clock: 7541 ns): (scenario, SSP, master options)."""
    from gearfmu.scenario.chain import chain_toml, two_stage_reducer

    fmus = FmuSet("native", {n: fmu_path(n, "native")
                             for n in ("GearPair6", "Shaft", "Motor", "Load")})
    stages, shafts, om = two_stage_reducer()
    tmp = tmp_path_factory.mktemp("chain_ssp")
    scen = tmp / "two-stage-short.toml"
    scen.write_text(chain_toml(stages, shafts, om, name="two-stage-short", description="peers",
                               mesh_periods=2.0, steps_per_mesh=128, transient_fraction=0.0,
                               fmu_dir=str(fmus.dir), analyses=(), record=list(CHAIN_STATES)))
    sc = load_scenario(scen)
    ssp = _export(scen, tmp / "two-stage-short.ssp", fmus, "--exact-ns-step")
    return sc, ssp, ns_exact_options(sc.master_options())


def _chain_master_end(sc, opts, algorithm):
    rec = simulate(sc.component_specs(), sc.connections,
                   options=dataclasses.replace(opts, algorithm=algorithm), record=CHAIN_STATES)
    return float(rec.time[-1]), {k: float(rec[k][-1]) for k in CHAIN_STATES}


def test_exported_two_stage_chain_runs_in_the_engines(engine, chain_ssp):
    """The chain's SSP (5 FMUs, 10 connections, the shaft's direct feedthrough) runs in
    both engines: every parameter read back exactly as the scenario sets it, 256 steps,
    the end time of the master's grid (libcosim: exactly, at 7541 ns; Ecos: t += h, within
    1e-9 relative as in the module docstring), speeds near the chain's steady ones."""
    sc, ssp, opts = chain_ssp
    res = _run(dict(engine=engine, route="ssp", ssp=str(ssp),
                    read=list(CHAIN_STATES) + list(CHAIN_PARAMS)))
    for name in CHAIN_PARAMS:
        assert res["values"][name] == _scenario_param(sc, name), name
    assert res["steps"] == 256 and round(opts.step * 1e9) == 7541
    if engine == "libcosim":
        assert res["time"] == opts.stop
    else:
        assert res["time"] == pytest.approx(opts.stop, rel=1e-9, abs=0)
    # not a silent run of the defaults: stage 2 turns at stage 1's output speed (ratio 74/21)
    # within the start's transient (measured at the end: 0.13 % libcosim, 0.21 % Ecos)
    w1 = _scenario_param(sc, "stage1.omega1_start")
    assert res["values"]["stage2.omega1"] == pytest.approx(w1 * 21 / 74, rel=0.05)


@pytest.mark.xfail(strict=True, reason=(
    "the engines start a direct-feedthrough chain differently from gearfmu's master: "
    "libcosim's first step runs the gears with the shaft torque of eq. (1) at the shaft's "
    "default (zero) flange inputs, 232.8 N m instead of T_start = 85.3 N m (it reads the "
    "outputs before the inputs it set reach the FMU); Ecos's first step ends 0.4 rad/s off "
    "in stage 2's pinion speed (its first-step inputs are not the master's initial "
    "outputs). Measured at the end of these 256 steps: shaft torque 1.9 % (libcosim) and "
    "1.4 % (Ecos) from the master's Jacobi run, stage 2's u1 2.5e-9 and 1.0e-9 m "
    "(docs/drivetrain.md section 7)"))
def test_exported_two_stage_chain_ends_as_the_jacobi_master(engine, chain_ssp):
    """Like with like: both engines' fixed-step algorithms are Jacobi (every FMU steps from
    the inputs of the last communication point, then all outputs are transferred); at the
    same nanosecond step gearfmu's Jacobi master should end where they end, within the
    module docstring's tolerances (communication points that differ in the last bits);
    the shaft torque k_t (phi_a - phi_b - Delta0) within k_t x 1e-11 rad (2.5e-6 N m)."""
    sc, ssp, opts = chain_ssp
    res = _run(dict(engine=engine, route="ssp", ssp=str(ssp), read=list(CHAIN_STATES)))
    _, end = _chain_master_end(sc, opts, "jacobi")
    k_t = _scenario_param(sc, "shaft1.k_t")
    for k in CHAIN_STATES:
        got, want = res["values"][k], end[k]
        if k.endswith(".T"):
            assert abs(got - want) <= k_t * 1e-11, (k, got - want)
        elif k.split(".")[1].startswith("omega"):
            assert got == pytest.approx(want, rel=W_RTOL, abs=0), (k, got, want)
        else:
            assert abs(got - want) <= X_ATOL, (k, got - want)
