"""The FMU infrastructure (gearfmu.fmi) on purpose-built test FMUs.

Interface and regression tests, exact where the property is exact: a rollback replays bit
for bit, a discarded step leaves the serialized state byte-identical, exit statuses are the
process's own. Resource bounds (memory over 50 load/free cycles) are stated where asserted.
The test FMU ``Stepper`` stands in for the gear pairs: a numpy state vector changed in place,
an internal integrator step size that adapts over time, an internal time and a phase, a
step that may be discarded (|x| > x_max, as journal contact would) and many parameters. The
Motor and Load FMUs used here are the pythonfmu builds (this module tests that backend).
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gearfmu.physics.params import GearPairParams
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from gearfmu.errors import ParameterError
from gearfmu.fmi import FmuSlave, input_, local, output, parameter
from gearfmu.fmi.bundle import MANIFEST, imported_package_mismatch
from gearfmu.fmi.build import build_fmu, load_definition
from gearfmu.fmi.variables import TableError, Variable, VariableTable

REPO = Path(__file__).resolve().parents[1]
OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3

STEPPER = '''\
"""Test FMU: forced oscillator x'' + w^2 x = F cos(phase) with hidden integrator state."""
import math

import numpy as np

from gearfmu.errors import ParameterError
from gearfmu.fmi import FmuSlave, StepDiscard, input_, output, parameter


def rk4(y, dt, w, force):
    """One RK4 step of (x, v)' = (v, force - w^2 x), in place (as a numba kernel would)."""
    f = lambda s: np.array([s[1], force - w * w * s[0]])
    k1 = f(y); k2 = f(y + 0.5 * dt * k1); k3 = f(y + 0.5 * dt * k2); k4 = f(y + dt * k3)
    y += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


class Stepper(FmuSlave):
    """Forced oscillator, RK4 with an internal step size that grows by 1.3 per sub-step."""

    variables = (
        input_("F", "Acceleration", start=0.0, description="Forcing amplitude"),
        output("x", "Length", depends_on=(), description="Position"),
        output("v", "Velocity", depends_on=(), description="Velocity"),
        parameter("w", "AngularVelocity", start=10.0, min=0.1, max=1e3,
                  description="Natural angular frequency"),
        parameter("Omega", "AngularVelocity", start=7.0, min=0.0, max=1e3,
                  description="Forcing angular frequency"),
        parameter("x0", "Length", start=0.01, min=-1.0, max=1.0, description="Initial position"),
        parameter("x_max", "Length", start=1.0, min=0.0, max=10.0, min_open=True, tunable=True,
                  description="A step reaching |x| > x_max is discarded"),
        parameter("h0", "Time", start=1e-4, min=0.0, max=1e-2, min_open=True,
                  description="Initial internal step size"),
        parameter("crash_at", "Time", start=1e9, min=0.0, max=1e9,
                  description="A step ending after this time raises an unexpected error"),
    )
    hidden_state = ("y", "h_int", "t_int", "phase", "n_sub")

    def setup(self):
        self.y = np.zeros(2)
        self.h_int = self.t_int = self.phase = 0.0
        self.n_sub = 0

    def validate(self):
        if self.Omega > 2 * self.w:
            raise ParameterError("Omega", self.Omega, "Omega <= 2 w", "rad/s")

    def initialize(self):
        self.y[:] = (self.x0, 0.0)
        self.h_int, self.t_int, self.phase = self.h0, self.time, 0.0
        self.x, self.v = self.y

    def step(self, t, h):
        if t + h > self.crash_at:
            raise RuntimeError("crash requested by crash_at")
        end = t + h
        while self.t_int < end:
            dt = min(self.h_int, end - self.t_int)
            rk4(self.y, dt, self.w, self.F * math.cos(self.phase))
            self.phase = (self.phase + self.Omega * dt) % (2.0 * math.pi)
            self.t_int = end if dt == end - self.t_int else self.t_int + dt
            self.n_sub += 1
            self.h_int = min(1.3 * self.h_int, 1e-2)
        self.x, self.v = float(self.y[0]), float(self.y[1])
        if abs(self.x) > self.x_max:
            raise StepDiscard(f"|x| = {abs(self.x):.6g} m > x_max = {self.x_max} m")
'''
X, V = 1, 2        # value references in Stepper
F, X_MAX, CRASH_AT = 0, 6, 8


@pytest.fixture(scope="module")
def stepper_source(tmp_path_factory):
    path = tmp_path_factory.mktemp("stepper_src") / "Stepper.py"
    path.write_text(STEPPER)
    return path


@pytest.fixture(scope="module")
def stepper_fmu(stepper_source, tmp_path_factory):
    return build_fmu(stepper_source, tmp_path_factory.mktemp("stepper"), backend="pythonfmu")


def init(slave, **reals):
    names = {"F": F, "x_max": X_MAX, "crash_at": CRASH_AT, "x0": 5, "w": 3}
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    for name, value in reals.items():
        slave.setReal([names[name]], [value])
    slave.exitInitializationMode()


def run(slave, t0, n, h=0.01, force=2.0):
    """n steps from t0, returning [(x, v)] after each; the grid is t0 + k h."""
    out = []
    for k in range(n):
        slave.setReal([F], [force * (1 + k % 3)])
        slave.doStep(t0 + k * h, h)
        out.append(tuple(slave.getReal([X, V])))
    return out


# ---------------------------------------------------------------- the table
@pytest.mark.parametrize("make, message", [
    (lambda: parameter("k", "TranslationalSpringConstant", start=1.0, description="k"),
     "needs a valid range"),
    (lambda: parameter("k", "Real", start=1.0, min=0, max=2, description="k"), "needs a unit"),
    (lambda: output("y", "Length", depends_on=None, description="y"), "must declare depends_on"),
    (lambda: input_("u", "Torque", start=0.0, description=" "), "description is required"),
    (lambda: parameter("c", "Length", start=2.0, min=0.0, max=1.0, description="c"),
     "start value: parameter 'c' = 2.0 m is invalid"),
    (lambda: parameter("c", "Lenght", start=0.5, min=0, max=1, description="c"), "Lenght"),
    (lambda: output("y", "Length", depends_on=(), start=1.0, description="y"),
     "must not have a start value"),
    (lambda: Variable("p", "parameter", "continuous", unit="m", start=0.0, min=0, max=1,
                      description="p"), "not allowed by FMI 2.0"),
    (lambda: VariableTable([input_("u", "Torque", start=0.0, description="u"),
                            output("y", "Torque", depends_on=("w",), description="y")]),
     "depends on 'w', which is not an input"),
    (lambda: VariableTable([local("a", "Torque", description="a"),
                            local("a", "Torque", description="b")]), "used twice"),
])
def test_inconsistent_tables_are_rejected_when_defined(make, message):
    with pytest.raises((TableError, KeyError), match=message):
        make()


def test_valid_range_texts():
    v = parameter("s_k", "Ratio", start=0.2, min=0.0, max=1.0, min_open=True, description="s")
    assert v.valid_range == "0 < s_k <= 1" and v.problem(0.2) is None
    assert v.problem(0.0) == str(ParameterError("s_k", 0.0, "0 < s_k <= 1"))
    assert input_("u", "Torque", start=0.0, description="u").problem(math.nan) == (
        "input 'u' = nan N.m is invalid; valid range: any finite value")


def test_docstring_examples_run():
    import doctest

    import gearfmu.fmi.slave
    import gearfmu.fmi.variables

    for module in (gearfmu.fmi.slave, gearfmu.fmi.variables):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0, module.__name__


def test_variable_attributes_must_not_shadow_the_base_class():
    with pytest.raises(TypeError, match="'time' clashes"):
        type("Bad", (FmuSlave,), {"variables": (
            local("time", "Time", description="t"),)})


# ---------------------------------------------------------------- the slave in Python
def test_slave_state_machine_without_building_an_fmu(stepper_source):
    cls = load_definition(stepper_source)
    s = cls(instance_name="py")

    def messages():
        return [(m.status, m.msg) for m in s.log_queue]

    assert s.do_step(0.0, 0.1) is True and "not allowed in instantiated" in messages()[-1][1]
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.set_real([3, 4], [1.0, 5.0])  # w = 1 rad/s, Omega = 5 rad/s > 2 w
    s.exit_initialization_mode()
    assert messages()[-1] == (ERROR, "Stepper: parameter 'Omega' = 5.0 rad/s is invalid; "
                                     "valid range: Omega <= 2 w")
    assert s.mode.name == "ERROR"


def test_slave_rollback_restores_arrays_changed_in_place(stepper_source):
    s = load_definition(stepper_source)(instance_name="py")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    s.do_step(0.0, 0.05)
    saved = s._get_fmu_state()
    s.do_step(0.05, 0.05)
    after_one = (s.y.copy(), s.h_int, s.phase)
    s._set_fmu_state(saved)
    s.do_step(0.05, 0.05)
    s._set_fmu_state(saved)  # the same saved state restores twice: it is not aliased
    s.do_step(0.05, 0.05)
    assert (s.y.tolist(), s.h_int, s.phase) == (after_one[0].tolist(), *after_one[1:])


# ---------------------------------------------------------------- the built FMU
def test_stepper_fmu_validates_and_declares_state_only_outputs(stepper_fmu):
    assert validate_fmu(str(stepper_fmu)) == []
    md = read_model_description(str(stepper_fmu))
    assert [(u.variable.name, u.dependencies) for u in md.outputs] == [("x", []), ("v", [])]


def test_rollback_replays_bit_for_bit(open_fmu, stepper_fmu):
    slave, log = open_fmu(stepper_fmu)
    init(slave)
    run(slave, 0.0, 7)
    state = slave.getFMUstate()
    first = run(slave, 0.07, 12)
    slave.setFMUstate(state)
    again = run(slave, 0.07, 12)
    assert again == first  # exact: same bits
    # and the hidden state is what made the replay exact: the saved state holds it
    from gearfmu import state_format
    _, saved = state_format.unpack(bytes(slave.serializeFMUstate(state)))
    assert set(saved["hidden"]) == {"y", "h_int", "t_int", "phase", "n_sub"}
    assert saved["hidden"]["n_sub"] > 7 and 0 < saved["hidden"]["h_int"] <= 1e-2
    slave.freeFMUstate(state)
    assert log == []


def test_serialized_state_restores_into_a_fresh_instance(open_fmu, stepper_fmu):
    a, _ = open_fmu(stepper_fmu, instance_name="a")
    init(a)
    run(a, 0.0, 9)
    blob = a.serializeFMUstate(a.getFMUstate())
    expected = run(a, 0.09, 10)

    b, log = open_fmu(stepper_fmu, instance_name="b")
    init(b, x0=-0.5)  # a different start; everything is replaced by the state
    b.setFMUstate(b.deSerializeFMUstate(blob))
    assert run(b, 0.09, 10) == expected
    assert log == []


def test_discarded_step_leaves_the_state_as_before(open_fmu, stepper_fmu):
    slave, log = open_fmu(stepper_fmu)
    init(slave)
    run(slave, 0.0, 3)
    slave.setReal([X_MAX], [1e-4])  # tunable while stepping
    before = slave.serializeFMUstate(slave.getFMUstate())
    xv = slave.getReal([X, V])
    with pytest.raises(FMICallException) as e:
        slave.doStep(0.03, 0.01)
    assert e.value.status == DISCARD
    assert log[-1][:2] == (DISCARD, "logStatusDiscard")
    assert log[-1][2].startswith("Stepper: step t = 0.03 s, h = 0.01 s discarded, state kept "
                                 "at t = 0.03 s: |x| = ")
    assert slave.getReal([X, V]) == xv
    assert slave.serializeFMUstate(slave.getFMUstate()) == before  # byte for byte
    slave.setReal([X_MAX], [1.0])
    slave.doStep(0.03, 0.01)  # the master may retry from the same time
    assert slave.getReal([X, V]) != xv


def test_unexpected_exception_is_an_error_not_a_crash(open_fmu, stepper_fmu):
    slave, log = open_fmu(stepper_fmu)
    init(slave, crash_at=0.025)
    run(slave, 0.0, 2)
    xv = slave.getReal([X, V])
    with pytest.raises(FMICallException) as e:
        slave.doStep(0.02, 0.01)
    assert e.value.status == ERROR
    assert "unexpected error in step at t = 0.02 s: RuntimeError: crash requested" in log[-1][2]
    assert "Traceback" in log[-1][2]
    assert slave.getReal([X, V]) == xv  # values stay readable, state as before the step
    with pytest.raises(FMICallException):
        slave.doStep(0.02, 0.001)


def test_reset_after_an_error_gives_a_fresh_instance(open_fmu, stepper_fmu):
    slave, log = open_fmu(stepper_fmu)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([X_MAX], [-1.0])
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    slave.reset()
    init(slave)
    assert run(slave, 0.0, 2)[-1] != (0.0, 0.0) and slave.getReal([X_MAX]) == [1.0]


def test_step_must_start_where_the_fmu_is(open_fmu, stepper_fmu):
    slave, log = open_fmu(stepper_fmu)
    init(slave)
    with pytest.raises(FMICallException):
        slave.doStep(0.5, 0.01)
    assert "currentCommunicationPoint = 0.5 s but the FMU is at t = 0.0 s" in log[-1][2]


def test_foreign_state_is_refused(open_fmu, stepper_fmu, fmu_path):
    motor, _ = open_fmu(fmu_path("Motor", "pythonfmu"), instance_name="m")
    motor.setupExperiment(startTime=0.0)
    motor.enterInitializationMode()
    motor.exitInitializationMode()
    blob = motor.serializeFMUstate(motor.getFMUstate())
    slave, log = open_fmu(stepper_fmu)
    init(slave)
    # refused by the shim at deserialisation already (the GUID in the state's header: a
    # kernel FMU's GFMUSTAT state, gearfmu.fmi.kernel_state)
    motor_guid = read_model_description(str(fmu_path("Motor", "pythonfmu"))).guid
    with pytest.raises(FMICallException):
        slave.deSerializeFMUstate(blob)
    assert f"the state belongs to another FMU (GUID {motor_guid}), not to this FMU" \
        in log[-1][2]
    with pytest.raises(FMICallException):
        slave.deSerializeFMUstate(b"garbage")
    assert "shorter than the header" in log[-1][2]


def test_missing_compiler_is_a_clear_build_error(tmp_path):
    from gearfmu.errors import BuildError
    from gearfmu.fmi.cbridge import compile_shim

    with pytest.raises(BuildError, match="needs a C compiler .* 'no-such-cc' was not found"):
        compile_shim(tmp_path / "shim.so", cc="no-such-cc")


def test_bundle_mismatch_is_reported(tmp_path):
    (tmp_path / MANIFEST).write_text('{"gearfmu_hash": "0000", "gearfmu_version": "0"}')
    message = imported_package_mismatch(tmp_path)
    assert message and "differs from the copy bundled in the FMU" in message
    assert imported_package_mismatch(tmp_path / "no-such-dir") is None


# ---------------------------------------------------------------- process lifetime
EXIT_SCRIPT = """
import sys
import fmpy
from fmpy.fmi2 import FMU2Slave
from gearfmu.fmi.process import run_and_exit

def main():
    md = fmpy.read_model_description(sys.argv[1])
    unzipdir = fmpy.extract(sys.argv[1])
    for i in range(3):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.modelName,
                      instanceName=f"i{i}")
        s.instantiate(); s.setupExperiment(startTime=0.0)
        s.enterInitializationMode(); s.exitInitializationMode()
        s.doStep(0.0, 0.1); s.terminate(); s.freeInstance()
    print("done", flush=False)  # exit_now must flush it
    return int(sys.argv[2])

run_and_exit(main)
"""


def _env():
    return dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]))


def test_script_exit_status_is_its_own(fmu_path, tmp_path):
    script = tmp_path / "load_and_exit.py"
    script.write_text(EXIT_SCRIPT)
    wanted = [0, 3] * 3
    procs = [subprocess.Popen([sys.executable, str(script), str(fmu_path("Motor", "pythonfmu")), str(w)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=_env(),
                              text=True) for w in wanted]
    results = [(p.wait(timeout=120), p.stdout.read()) for p in procs]
    assert [rc for rc, _ in results] == wanted, results
    assert all(out.strip().endswith("done") for _, out in results), results


@pytest.mark.skipif(not os.environ.get("GEARFMU_EXIT_PROBE"),
                    reason="run by test_pytest_exit_status_is_its_own")
def test_exit_probe(open_fmu, fmu_path):
    import atexit

    # registered before conftest's exit handler, so it runs after it: never, if the run
    # really ends with os._exit
    atexit.register(lambda: Path(os.environ["GEARFMU_EXIT_MARKER"]).write_text("normal exit"))
    slave, _ = open_fmu(fmu_path("Load", "pythonfmu"))
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(0.0, 0.1)
    assert os.environ["GEARFMU_EXIT_PROBE"] == "pass"


def test_pytest_exit_status_is_its_own(tmp_path):
    def probe(outcome):
        return subprocess.Popen(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0",
             f"{Path(__file__)}::test_exit_probe"], cwd=REPO,
            env=dict(_env(), GEARFMU_EXIT_PROBE=outcome,
                     GEARFMU_EXIT_MARKER=str(tmp_path / outcome)),
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    procs = {outcome: probe(outcome) for outcome in ("pass", "fail")}
    results = {k: (p.wait(timeout=120), p.stdout.read()) for k, p in procs.items()}
    assert results["pass"][0] == 0 and "1 passed" in results["pass"][1], results
    assert results["fail"][0] == 1 and "1 failed" in results["fail"][1], results
    assert list(tmp_path.iterdir()) == []  # the runs ended in conftest's os._exit


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_load_and_free_50_times_in_one_process(fmu_path, _unzipped):
    from fmpy.fmi2 import FMU2Slave

    path = fmu_path("Motor", "pythonfmu")
    md = read_model_description(str(path))
    unzipdir = _unzipped(path)

    def cycle(i):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="Motor",
                      instanceName=f"c{i}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.setReal([0], [float(i)])
        s.doStep(0.0, 0.1)
        value = s.getReal([1])[0]
        s.terminate()
        s.freeInstance()
        return value

    for i in range(10):
        cycle(i)
    rss = _rss_bytes()
    path_entries = len(sys.path)
    assert [cycle(i) for i in range(50)] == [GearPairParams().M1.M0] * 50
    growth = _rss_bytes() - rss
    assert growth < 8e6, f"RSS grew by {growth / 1e6:.1f} MB over 50 load/free cycles"
    assert len(sys.path) == path_entries  # pythonfmu's per-instance sys.path entry is tidied


# ---------------------------------------------------------------- numba cache location
CACHE_KERNELS = '''\
from numba import njit


@njit(cache=True)
def kernel(x):
    return 2.0 * x
'''

CACHE_DEFINITION = '''\
from gearfmu.fmi import FmuSlave, output
from {package} import kernel


class {name}(FmuSlave):
    """Reports how many of its kernel's signatures numba loaded from the cache."""

    uses_numba = {uses_numba}
    variables = (
        output("y", "Ratio", depends_on=(), description="2 x 21"),
        output("hits", "Integer", depends_on=(), description="numba cache hits of the kernel"),
    )

    def step(self, t, h):
        self.y = kernel(21.0)
        self.hits = int(sum(kernel.stats.cache_hits.values()))
'''

CACHE_PROBE = """
import json, sys, time, fmpy
from fmpy.fmi2 import FMU2Slave
fmu, unzipdir = sys.argv[1], sys.argv[2]
fmpy.extract(fmu, unzipdir=unzipdir)  # a fresh directory each run, like simulate_fmu
md = fmpy.read_model_description(fmu)
t = time.perf_counter()
s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.modelName,
              instanceName="probe")
s.instantiate(); s.setupExperiment(startTime=0.0)
s.enterInitializationMode(); s.exitInitializationMode(); s.doStep(0.0, 0.1)
print(json.dumps({"y": s.getReal([0])[0], "hits": s.getInteger([1])[0],
                  "seconds": time.perf_counter() - t}))
"""


@pytest.fixture(scope="module")
def cache_fmus(tmp_path_factory):
    src = tmp_path_factory.mktemp("cache_src")
    out = tmp_path_factory.mktemp("cache_fmus")
    fmus = {}
    for name, uses_numba in (("CacheStable", True), ("CacheInTree", False)):
        package = f"gft_{name.lower()}_kernels"
        (src / package).mkdir()
        (src / package / "__init__.py").write_text(CACHE_KERNELS)
        (src / f"{name}.py").write_text(CACHE_DEFINITION.format(
            name=name, package=package, uses_numba=uses_numba))
        fmus[name] = build_fmu(src / f"{name}.py", out, packages=[src / package],
                               backend="pythonfmu")
    return fmus


def test_numba_cache_is_reused_across_extractions(cache_fmus, tmp_path):
    import json

    probe = tmp_path / "probe.py"
    probe.write_text(CACHE_PROBE)
    env = dict(_env(), GEARFMU_NUMBA_CACHE_DIR=str(tmp_path / "stable"))

    def run(name, run_index):
        unzipdir = tmp_path / f"{name}-{run_index}"
        result = subprocess.run([sys.executable, str(probe), str(cache_fmus[name]),
                                 str(unzipdir)], capture_output=True, text=True, env=env,
                                timeout=120)
        assert result.returncode == 0, result.stdout + result.stderr
        return json.loads(result.stdout.splitlines()[-1]), unzipdir

    # with uses_numba = True: one cache under GEARFMU_NUMBA_CACHE_DIR for every extraction
    (first, _), (second, unzipdir) = run("CacheStable", 0), run("CacheStable", 1)
    assert (first["y"], first["hits"], second["hits"]) == (42.0, 0, 1)
    assert [p.name for p in (tmp_path / "stable").iterdir()] == [
        next((tmp_path / "stable").iterdir()).name]
    assert not list(unzipdir.rglob("*.nbi"))
    # default numba behaviour: the cache lands in the extraction and is not found again
    (first, unzipdir), (second, _) = run("CacheInTree", 0), run("CacheInTree", 1)
    assert (first["hits"], second["hits"]) == (0, 0)
    assert [p.relative_to(unzipdir).parts[:3] for p in unzipdir.rglob("*.nbi")] == [
        ("resources", "gft_cacheintree_kernels", "__pycache__")]
