"""The FMI 3.0 native FMUs (``gearfmu build --fmi 3``): the FMI 3.0 face of the one C layer.

Each shipped FMU is built twice from the same definition and sources, for FMI 2.0 and for
FMI 3.0 (linux64 only here: the other platforms link the same layer; tests/test_win64.py
and tests/test_aarch64.py prove those binaries against linux64). Checked:

* fmpy's validation of the FMI 3.0 model description reports no problem, and both FMUs
  have the same GUID (the FMI 3.0 instantiationToken);
* FMI 3.0 == FMI 2.0 bit for bit: every Real and Integer output after every step, over
  1000 mesh periods T_M of the nominal rattling pair for GearPair6 and GearPair5, 100 for
  FlexibleTrain (its kernel is the slow one), 1000 steps of 1 ms with a ramped input for
  Motor, Load and Shaft. Why equal bits are expected: both binaries call the same kernel
  object through the same core (layer.c); the faces only convert arguments;
* FMU states: fmi3GetFMUState / fmi3SetFMUState roll back and the run continues bit for
  bit; a state serialized by the FMI 3.0 face deserializes into a new FMI 3.0 instance and
  continues bit for bit; a state serialized by the FMI 2.0 face restores in the FMI 3.0
  face (the one GFMUSTAT format, docs/fmu-state.md) and continues to the FMI 2.0 outputs;
* bad input gives fmi3Error with the message of the FMI 2.0 face in FMI 3.0 words (a
  parameter out of range at fmi3ExitInitializationMode, fmi3SetFloat64 out of range in
  step mode, a call in the wrong state, a wrong instantiationToken, eventModeUsed).
"""
from __future__ import annotations

import math
import struct

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from helpers import FmuRun as Run     # one instance of either FMI version

from gearfmu.physics.params import GearPairParams

P = GearPairParams()
TM = 2 * math.pi / (P.n1 * 0.15 * P.omega0)      # one mesh period of the nominal pair [s]
NAMES = ("Motor", "Load", "Shaft", "GearPair6", "GearPair5", "FlexibleTrain")
#: steps of a run (the issue: 1000 mesh periods; FlexibleTrain 100, its kernel is slow)
STEPS = {"Motor": 1000, "Load": 1000, "Shaft": 1000, "GearPair6": 1000, "GearPair5": 1000,
         "FlexibleTrain": 100}
#: input ramped by the host for the FMUs without dynamics of their own: (input, u0, du)
RAMP = {"Motor": ("omega", -100.0, 0.4), "Load": ("omega", 0.0, 0.5),
        "Shaft": ("phi_a", 0.0, 1e-4)}
#: a parameter per FMU set to -1 (out of its range) for fmi3Error at exitInitializationMode
BAD = {"Motor": "s_k", "Load": "a", "GearPair6": "viscosity", "GearPair5": "viscosity",
       "FlexibleTrain": "viscosity", "Shaft": "k_t"}
ERROR = 3          # fmi2Error == fmi3Error


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """{(name, fmi): FMU path}, built on first use (linux64)."""
    from gearfmu.fmi.build import build_fmu

    root = tmp_path_factory.mktemp("fmi3")
    cache = {}

    def get(name, fmi):
        if (name, fmi) not in cache:
            cache[name, fmi] = build_fmu(name, root / f"fmi{fmi}", fmi=fmi,
                                         platforms=["linux64"], progress=False)
        return cache[name, fmi]
    return get


def bits(values):
    """The IEEE 754 bit patterns of `values` (-0.0 and NaN payloads distinguished)."""
    return [struct.unpack("<Q", struct.pack("<d", x))[0] for x in values]


def trajectory(run, name, first, n):
    """Steps first .. first + n - 1 of the run of `name`: the output bits after each."""
    h = 0.001 if name in RAMP else TM
    out = []
    for k in range(first, first + n):
        if name in RAMP:
            inp, u0, du = RAMP[name]
            run.set(inp, u0 + k * du)
        run.step(h)
        out.append((bits(run.reals()), run.ints()))
    return out


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_fmu_validates_and_has_the_fmi2_guid(built, name):
    """fmpy validates the FMI 3.0 model description with no problem; its
    instantiationToken is the FMI 2.0 FMU's GUID, its variables the same by value
    reference (and the independent variable time after them)."""
    f3, f2 = built(name, 3), built(name, 2)
    assert validate_fmu(str(f3)) == []
    md3, md2 = read_model_description(str(f3)), read_model_description(str(f2))
    assert md3.fmiVersion == "3.0" and md3.guid == md2.guid
    v3 = [(v.valueReference, v.name, v.causality) for v in md3.modelVariables]
    # FMI 2.0 array elements a[1] .. a[n] are one FMI 3.0 array a of a[1]'s value reference
    # (FlexibleTrain's q and q_dot: tests/test_fmi3_arrays.py)
    v2 = [(v.valueReference, v.name.partition("[")[0], v.causality)
          for v in md2.modelVariables if not v.name.endswith("]") or v.name.endswith("[1]")]
    assert v3 == v2 + [(len(md2.modelVariables), "time", "independent")]
    assert md3.coSimulation.canGetAndSetFMUstate and md3.coSimulation.canSerializeFMUstate


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_equals_fmi2_bit_for_bit(built, name):
    """The same outputs, bit for bit, after every step of the run (module docstring)."""
    r2, r3 = Run(built(name, 2), 2), Run(built(name, 3), 3)
    try:
        r2.start(), r3.start()
        assert bits(r3.reals()) == bits(r2.reals())
        n = STEPS[name]
        a, b = trajectory(r2, name, 0, n), trajectory(r3, name, 0, n)
        first_diff = next((k for k in range(n) if a[k] != b[k]), None)
        assert first_diff is None, f"{name}: FMI 3 differs from FMI 2 after step {first_diff}"
        assert r3.reals([r3.vr["time"]]) == [r3.t]
    finally:
        r2.close(), r3.close()


@pytest.mark.parametrize("name", ["GearPair6", "Shaft"])
def test_fmi3_states_roll_back_serialize_and_cross_from_fmi2(built, name):
    """GearPair6 (the integrator state, step size and mesh phase in the work array) and
    the Shaft: a run of 2 x 100 steps, the state taken after the first half. Rolled back
    with fmi3SetFMUState, the second half is the same bits; serialized, deserialized into a
    fresh FMI 3.0 instance, the same bits; and a state serialized by the FMI 2.0 face of the
    definition restores in the FMI 3.0 face and continues to the FMI 2.0 outputs."""
    n = 100
    r2, r3, fresh = Run(built(name, 2), 2), Run(built(name, 3), 3), Run(built(name, 3), 3)
    try:
        r2.start(), r3.start(), fresh.start()
        trajectory(r2, name, 0, n), trajectory(r3, name, 0, n)
        s2, s3 = r2.get_state(), r3.get_state()
        data2, data3 = r2.serialize(s2), r3.serialize(s3)
        assert data3 == data2          # one format, the same instance content
        t_half = r3.t
        ref3 = trajectory(r3, name, n, n)
        ref2 = trajectory(r2, name, n, n)
        assert ref3 == ref2
        r3.set_state(s3)                                           # roll back in place
        r3.t = t_half
        assert trajectory(r3, name, n, n) == ref3
        for data in (data3, data2):                  # FMI 3's bytes, then FMI 2's bytes
            state = fresh.deserialize(data)
            fresh.set_state(state)
            fresh.t = t_half
            assert trajectory(fresh, name, n, n) == ref3
        assert not [m for st, m in r3.log + fresh.log if st >= ERROR]
    finally:
        r2.close(), r3.close(), fresh.close()


def test_fmi3_refuses_a_foreign_or_corrupted_state_with_a_message(built):
    """A state of another FMU (Load's bytes into Motor) and a corrupted one (one payload
    byte flipped): fmi3Error, the state checks' messages, the instance unchanged."""
    motor, load = Run(built("Motor", 3), 3), Run(built("Load", 3), 3)
    try:
        motor.start(), load.start()
        before = bits(motor.reals())
        data = bytearray(motor.serialize(motor.get_state()))
        with pytest.raises(FMICallException):
            motor.deserialize(load.serialize(load.get_state()))
        assert "fmi3DeserializeFMUState: the state belongs to another FMU" in motor.log[-1][1]
        data[-1] ^= 1
        with pytest.raises(FMICallException):
            motor.deserialize(bytes(data))
        assert motor.log[-1] == (ERROR, "fmi3DeserializeFMUState: checksum mismatch: the state "
                                        "is corrupted")
        assert bits(motor.reals()) == before
    finally:
        motor.close(), load.close()


@pytest.mark.parametrize("name", ["Motor", "GearPair6"])
def test_fmi3_bad_parameter_gives_fmi3error_with_the_message(built, name):
    """A parameter out of its range: fmi3ExitInitializationMode returns fmi3Error, and the
    message is the FMI 2.0 face's (the same core check, gearfmu.fmi.variables' range
    text)."""
    logs = {}
    for fmi in (2, 3):
        run = Run(built(name, fmi), fmi)
        try:
            with pytest.raises(FMICallException, match="ExitInitializationMode failed with "
                                                       "status 3"):
                run.start([(BAD[name], -1.0)])
            logs[fmi] = [m for st, m in run.log if st == ERROR]
        finally:
            run.close()
    assert logs[3] and logs[3] == logs[2]
    assert f"parameter '{BAD[name]}' = -1.0" in logs[3][0] and "valid range" in logs[3][0]


def test_fmi3_state_machine_and_bad_calls(built):
    """The FMI 3.0 co-simulation state machine of the face: no step before initialisation,
    no set of a fixed parameter or an out-of-range input in step mode, no step after
    fmi3Terminate, fmi3Reset back to a run with the same bits; a wrong instantiationToken and
    eventModeUsed (the FMU has no event mode) give no instance; nValues != the number of
    values of the value references is refused. Every refusal: fmi3Error and a message."""
    path = built("Motor", 3)
    run = Run(path, 3)
    try:
        with pytest.raises(FMICallException):
            run.step(0.001)
        assert run.log[-1] == (ERROR, "fmi3DoStep is not allowed in instantiated")
        run.start()
        first = trajectory(run, "Motor", 0, 5)
        with pytest.raises(FMICallException):
            run.s.setInt32([run.vr["law"]], [2])
        assert run.log[-1][1].startswith("fmi3SetInt32 refused: fixed parameter 'law' cannot be "
                                         "set in step mode")
        with pytest.raises(FMICallException):
            run.set("omega", math.nan)
        assert run.log[-1][1].startswith("fmi3SetFloat64 refused: input 'omega' = nan")
        with pytest.raises(FMICallException):
            run.s.fmi3GetFloat64(run.s.component, _vrs([0, 1]), 2, _doubles(3), 3)
        assert "nValues = 3, but the 2 value references hold 2 values" in run.log[-1][1]
        run.s.terminate()
        with pytest.raises(FMICallException):
            run.step(0.001)
        assert run.log[-1] == (ERROR, "fmi3DoStep is not allowed in terminated")
        run.s.reset()
        run.t = 0.0
        run.start()
        assert trajectory(run, "Motor", 0, 5) == first
    finally:
        run.close()
    md = read_model_description(str(path))
    log = []
    s = FMU3Slave(guid="{not-this-fmu}", unzipDirectory=extract(str(path)),
                  modelIdentifier="Motor", instanceName="x")
    with pytest.raises(Exception, match="Failed to instantiate"):
        s.instantiate(logMessage=lambda env, st, cat, msg: log.append(msg.decode()))
    assert log == [f"Motor: wrong instantiationToken {{not-this-fmu}} (this binary is "
                   f"{md.guid})"]
    s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="Motor",
                  instanceName="y")
    with pytest.raises(Exception, match="Failed to instantiate"):
        s.instantiate(eventModeUsed=True,
                      logMessage=lambda env, st, cat, msg: log.append(msg.decode()))
    assert "this FMU has no event mode" in log[-1]


def _vrs(values):
    import ctypes
    return (ctypes.c_uint32 * len(values))(*values)


def _doubles(n):
    import ctypes
    return (ctypes.c_double * n)()


CONNECTIONS = ["motor.M -> gear.M1", "gear.omega1 -> motor.omega",
               "load.M -> gear.M2", "gear.omega2 -> load.omega"]
RECORD = ["gear.omega1", "gear.u1", "gear.v1", "motor.M", "load.M"]


def test_master_runs_fmi3_fmus_like_fmi2_bit_for_bit(built):
    """The co-simulation master (fmpy's FMU3Slave under gearfmu.cosim.Component) runs the
    motor - GearPair6 - load system of FMI 3.0 FMUs in the Python loop (the compiled loop
    calls fmi2 functions: it says so and is not used) to the recording of the FMI 2.0 FMUs,
    bit for bit, over 200 macro steps of T_M / 2 with rollback states taken."""
    from gearfmu.cosim import ComponentSpec, MasterOptions, System

    recs, notes = {}, {}
    for fmi in (2, 3):
        comps = [ComponentSpec("gear", built("GearPair6", fmi)),
                 ComponentSpec("motor", built("Motor", fmi)),
                 ComponentSpec("load", built("Load", fmi))]
        opts = MasterOptions(step=TM / 2, stop=100 * TM, algorithm="gauss-seidel")
        with System(comps, CONNECTIONS, options=opts) as system:
            rec = system.recorder(RECORD)
            system.run()
            notes[fmi] = (system.compiled_loop, system.compiled_loop_note)
            recs[fmi] = rec.recording()
    assert notes[3][0] is False and "FMI 3.0" in notes[3][1]
    for name in RECORD:
        a, b = recs[2][name], recs[3][name]
        assert len(a) == 201 and bits(a) == bits(b), name


def test_scenario_fmi_key_checks_the_fmu_version(built, tmp_path):
    """``[fmus.<name>] fmi = 3``: the scenario runs the FMI 3.0 FMU; pointing it at an FMI
    2.0 file, or fmi = 4, is a ScenarioValueError naming the file and the key."""
    from gearfmu.scenario.load import load_scenario
    from gearfmu.scenario.types import ScenarioValueError

    def scenario(path, fmi):
        text = (f'name = "m"\n[fmus.motor]\npath = "{path.as_posix()}"\nfmi = {fmi}\n'
                f'[run]\nstop = 0.01\nstep = 0.001\n')
        f = tmp_path / f"s{fmi}.toml"
        f.write_text(text)
        return f

    sc = load_scenario(scenario(built("Motor", 3), 3))
    assert sc.fmus["motor"].path == built("Motor", 3).resolve()
    with pytest.raises(ScenarioValueError, match=r"fmus\.motor\.fmi.*is an FMI 2\.0 FMU"):
        load_scenario(scenario(built("Motor", 2), 3))
    with pytest.raises(ScenarioValueError, match=r"fmus\.motor\.fmi.*FMI version 4"):
        load_scenario(scenario(built("Motor", 3), 4))


def test_cli_build_fmi3_and_pythonfmu_refusal(tmp_path):
    """``gearfmu build --fmi 3`` writes an FMI 3.0 FMU (default folder fmus/fmi3: the file
    names are those of FMI 2.0); ``--backend pythonfmu --fmi 3`` is refused with the reason
    (pythonfmu has no FMI 3.0), exit status 1."""
    import subprocess
    import sys

    run = [sys.executable, "-m", "gearfmu.cli", "build", "--platforms", "linux64", "Motor"]
    ok = subprocess.run(run + ["--fmi", "3"], cwd=tmp_path, capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert "built fmus/fmi3/Motor.fmu (native, FMI 3.0)" in ok.stdout
    assert read_model_description(str(tmp_path / "fmus/fmi3/Motor.fmu")).fmiVersion == "3.0"
    bad = subprocess.run(run + ["--fmi", "3", "--backend", "pythonfmu"], cwd=tmp_path,
                         capture_output=True, text=True)
    assert bad.returncode == 1 and "pythonfmu has no FMI 3.0" in bad.stderr
