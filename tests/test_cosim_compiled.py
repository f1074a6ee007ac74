"""The compiled co-simulation loop (gearfmu.cosim.fastloop) against the Python loop.

Exactness: bit for bit. The compiled loop makes the same FMI calls in the same order with
the same values as the Python master (MasterOptions.compiled_loop = "off"), and hands a
failing step to the same Python logic, so every recorded value, every run statistic, every
error (FMU, function, status, time, the FMU's messages) and the FMU states at the end must
be identical: compared with ``==`` on the bytes, NaN included. Cases:

* the nominal scenario (scenarios/nominal.toml, native Motor + GearPair6 + Load, step T_M,
  600 mesh periods) and the same at T_M/16 with recorder cadence 3 (record_every) and a
  transient, Gauss-Seidel and Jacobi;
* faults in the middle of a run of the compiled loop: journal contact of the native gear
  FMU (fmi2Discard; rollback to a checkpoint 8 steps back, replay, retries, then
  StepRejectedError), a non-finite input refused with fmi2Error by fmi2SetReal, and on the
  toy FMUs of tests/toyfmus (through their C entry points, compiled_loop = "on"): a
  discard that a shorter retry resolves, an older checkpoint replayed, a non-deterministic
  FMU, fmi2Fatal from doStep, Integer / Boolean exchange and off-grid stops;
* the choice: "auto" uses the loop for the native FMUs, keeps pythonfmu FMUs on the Python
  loop and falls back, with one log line, when no compiler is found; "on" refuses then;
  the option and the scenario key ``[run] compiled_loop`` are validated.
"""
from __future__ import annotations

import logging
import math
import re

import numpy as np
import pytest

import toyfmus
from gearfmu.cosim import CosimError, FMUError, MasterOptions, StepRejectedError, System
from gearfmu.cosim import fastloop
from gearfmu.cosim.errors import ConfigurationError
from gearfmu.physics.params import GearPairParams
from gearfmu.scenario.catalog import shipped_scenarios
from gearfmu.scenario.load import load_scenario
from gearfmu.scenario.types import ScenarioError

P = GearPairParams()


def same(a, b) -> bool:
    """Bit for bit (NaN equal to NaN of the same bits)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def facts(s: System) -> tuple:
    st = s.stats
    return (st.steps, st.substeps, st.rejections, st.replayed, st.checkpoints,
            tuple((n, t["do_step_calls"]) for n, t in s.timing().items()), s.time, s.step_index)


def error_facts(e) -> tuple:
    return (type(e), e.component, e.function, e.status, e.time, tuple(e.log),
            getattr(e, "attempts", None), getattr(e, "step", None))


# ---------------------------------------------------------------------- native: nominal
def nominal(fmu_path, tmp_path, **run):
    """scenarios/nominal.toml with the session's native FMUs and `run` keys replaced."""
    text = shipped_scenarios()["nominal"].read_text()
    for name in ("GearPair6", "Motor", "Load"):
        text = text.replace(f'"../fmus/{name}.fmu"', f'"{fmu_path(name).as_posix()}"')
    for k, v in run.items():
        line = f"{k} = {v!r}".replace("'", '"')
        text, n = re.subn(rf"^{k} = .*$", line, text, flags=re.M)
        if not n:
            text = text.replace("[run]\n", f"[run]\n{line}\n")
    p = tmp_path / "nominal.toml"
    p.write_text(text)
    return load_scenario(p)


def run_both(scenario, unzip, **options):
    """Run `scenario` with the Python and the compiled loop: {mode: (recording, facts,
    serialized FMU states at the end)}."""
    out = {}
    r = scenario.run
    for mode in ("off", "on"):
        with scenario.system(unzip_dir=unzip, compiled_loop=mode, **options) as s:
            assert s.compiled_loop is (mode == "on")
            rec = s.recorder(r.record, start_time=r.transient, every=r.record_every)
            s.run()
            blobs = s.serialize_state(s.get_state())["fmu_states"]
            out[mode] = (rec.recording(), facts(s), blobs)
    return out


def assert_same_runs(out):
    (ra, fa, ba), (rb, fb, bb) = out["off"], out["on"]
    assert ra.names == rb.names
    assert same(ra.time, rb.time) and same(ra.values, rb.values)
    assert fa == fb
    assert ba == bb                               # the FMUs end in the same state


def test_nominal_scenario_equals_the_python_loop(fmu_path, tmp_path):
    """scenarios/nominal.toml as shipped (step T_M, 600 periods, the last 200 recorded)."""
    sc = nominal(fmu_path, tmp_path)
    out = run_both(sc, tmp_path / "unz")
    assert_same_runs(out)
    rec, f, _ = out["on"]
    assert f[0] == 600 and len(rec) == 201        # 600 macro steps; points 400..600
    assert np.all(np.isfinite(rec.values))


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_nominal_at_a_sixteenth_mesh_period_with_decimated_recording(fmu_path, tmp_path,
                                                                      algorithm):
    TM = 2 * math.pi / (P.n1 * 626.4545383134464)
    sc = nominal(fmu_path, tmp_path, stop=100 * TM, step=TM / 16, transient=50 * TM,
                 record_every=3, algorithm=algorithm)
    out = run_both(sc, tmp_path / "unz", checkpoint_interval=8)
    assert_same_runs(out)
    rec, f, _ = out["on"]
    assert f[0] == 1600
    # points k % 3 == 0 with t_k >= 50 T_M (k >= 800): k = 801, 804, ..., 1599
    assert len(rec) == len(range(801, 1601, 3))


# ---------------------------------------------------------------------- native: faults
def drivetrain(fmu_path, **gear):
    comps = {"gear": (fmu_path("GearPair6"), {"omega1_start": 626.4545383134464, **gear}),
             "motor": (fmu_path("Motor"), {"law": 1, "M0": P.M1.M0}),
             "load": (fmu_path("Load"), {"M20": P.M2.M0, "a": 0.0})}
    conns = ["motor.M -> gear.M1", "gear.omega1 -> motor.omega", "load.M -> gear.M2",
             "gear.omega2 -> load.omega"]
    return comps, conns


RECORD = ["gear.u1", "gear.v1", "gear.F_mesh", "gear.M1", "motor.M", "gear.n_section",
          "gear.F_mesh_max"]


def test_journal_contact_in_a_compiled_run_goes_to_the_python_rollback(fmu_path, tmp_path):
    """A torque kick (M0 = 1e4 N m, ~950x nominal) drives bearing 1 into journal contact
    about 28 steps of T_M/16 later: the gear FMU discards a step in the middle of a run of
    the compiled loop (checkpoints every 8 steps). The master restores the checkpoint,
    replays the steps since, retries 4 times with halved steps, and raises; both loops must
    do exactly the same. Then the torque is restored and both go on identically."""
    TM = 2 * math.pi / (P.n1 * 626.4545383134464)
    comps, conns = drivetrain(fmu_path)
    out = {}
    for mode in ("off", "on"):
        o = MasterOptions(step=TM / 16, checkpoint_interval=8, compiled_loop=mode)
        with System(comps, conns, options=o, unzip_dir=tmp_path / "unz") as s:
            rec = s.recorder(RECORD, every=2)
            s.step_to(10 * TM)
            s.set_value("motor.M0", 1e4)
            with pytest.raises(StepRejectedError) as ei:
                s.step_to(40 * TM)
            err = error_facts(ei.value)
            mid = facts(s)
            s.set_value("motor.M0", P.M1.M0)
            try:                                 # whether the journal gets away or not
                s.step_to(80 * TM)
                err2 = None
            except StepRejectedError as e:
                err2 = error_facts(e)
            out[mode] = (rec.recording(), err, mid, err2, facts(s))
    a, b = out["off"], out["on"]
    assert same(a[0].time, b[0].time) and same(a[0].values, b[0].values)
    assert a[1:] == b[1:]
    err, mid = b[1], b[2]
    assert err[1:4] == ("gear", "fmi2DoStep", 2) and err[6] == 5       # 1 + 4 retries
    assert any("journal contact" in m for m in err[5])
    assert mid[3] >= 1                     # steps replayed from an older checkpoint
    assert mid[2] == 4                     # rejections


def test_a_refused_input_in_a_compiled_run_raises_the_python_error(fmu_path, tmp_path):
    """A non-finite torque in the master's signal vector (as if the motor had returned
    one) is refused by the gear FMU's fmi2SetReal with fmi2Error; the error names the FMU,
    the function, the time and the FMU's message, and the system cannot go on."""
    TM = 2 * math.pi / (P.n1 * 626.4545383134464)
    comps, conns = drivetrain(fmu_path)
    out = {}
    for mode in ("off", "on"):
        o = MasterOptions(step=TM / 4, compiled_loop=mode)
        with System(comps, conns, options=o, unzip_dir=tmp_path / "unz") as s:
            s.step_to(3 * TM)
            t, i = s._slots["motor", "M"]
            s._vectors[t][i] = math.nan
            with pytest.raises(FMUError) as ei:
                s.step_to(6 * TM)
            with pytest.raises(CosimError, match="failed earlier"):
                s.step()
            out[mode] = (error_facts(ei.value), facts(s))
    assert out["off"] == out["on"]
    e = out["on"][0]
    assert e[1:5] == ("gear", "fmi2SetReal", 3, 3 * TM)
    assert any("input 'M1' = nan N.m is invalid" in m for m in e[5]), e[5]


# ---------------------------------------------------------------------- toy FMUs, forced
@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    return toyfmus.toy_fmus(tmp_path_factory)


def oscillators(toys, **b_extra):
    return {"a": (toys["ToyOscillator"], dict(m=1.0, k=1.0, c=0.1, kc=0.5, x0=1.0, v0=0.0)),
            "b": (toys["ToyOscillator"], dict(m=2.0, k=3.0, c=0.05, kc=0.5, x0=0.0, v0=0.5,
                                               **b_extra))}


COUPLED = ["a.x -> b.x_in", "b.x -> a.x_in"]
TOY_RECORD = ["a.x", "a.v", "b.x", "b.v", "b.x_in"]


def toy_runs(toys, extra, options, stop, start_time=None, every=1):
    out = {}
    for mode in ("off", "on"):
        o = MasterOptions(compiled_loop=mode, **options)
        with System(oscillators(toys, **extra), COUPLED, options=o) as s:
            assert s.compiled_loop is (mode == "on")
            rec = s.recorder(TOY_RECORD, start_time=start_time, every=every)
            try:
                s.step_to(stop)
                err = None
            except FMUError as e:
                err = error_facts(e)
            out[mode] = (rec.recording(), facts(s), err)
    (ra, fa, ea), (rb, fb, eb) = out["off"], out["on"]
    assert same(ra.time, rb.time) and same(ra.values, rb.values)
    assert (fa, ea) == (fb, eb)
    return out["on"]


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_toy_discards_resolved_by_shorter_retries(toys, algorithm):
    # b discards steps > 0.25 s from t = 3.3 s: rejections from macro step 7 on, each
    # retried with 2 sub-steps; checkpoints every 4 steps, so the first is replayed from
    # t = 2.0 s (tests/test_cosim.py, test_rollback_to_an_older_checkpoint...)
    rec, f, err = toy_runs(toys, dict(h_max=0.25, h_max_from=3.3),
                           dict(step=0.5, algorithm=algorithm, checkpoint_interval=4), 8.0,
                           start_time=1.0, every=3)
    assert err is None and f[:4] == (16, 16 + 9, 9, 3 + 8)


def test_toy_non_deterministic_and_fatal_and_exhausted(toys):
    _, _, err = toy_runs(toys, dict(flaky_after=10), dict(step=0.5), 8.0)
    assert err[0] is StepRejectedError and err[1] == "b" and err[4] == 0.0
    _, _, err = toy_runs(toys, dict(h_max=0.1), dict(step=0.5, max_rejections=1), 1.0)
    assert err[0] is StepRejectedError and err[6] == 2
    _, _, err = toy_runs(toys, dict(h_max=0.1), dict(step=0.5, max_rejections=0), 1.0)
    assert err[0] is StepRejectedError and err[6] == 1
    _, f, err = toy_runs(toys, dict(fail_at=0.3), dict(step=0.1), 1.0)
    assert err[0] is FMUError and err[1:4] == ("b", "fmi2DoStep", 4)
    assert err[4] == pytest.approx(0.3, abs=1e-15)


def test_toy_integer_boolean_exchange_and_off_grid_stops(toys):
    t0, h = 0.1, 0.01
    comps = {"c1": toys["ToyClock"], "c2": toys["ToyClock"]}
    names = ["c1.n", "c1.tick", "c2.n_in", "c2.tick_in", "c1.t_end", "c2.h_last"]
    out = {}
    for mode in ("off", "on"):
        with System(comps, ["c1.n -> c2.n_in", "c1.tick -> c2.tick_in"],
                    options=MasterOptions(step=h, start=t0, compiled_loop=mode)) as s:
            rec = s.recorder(names)
            for t in (t0 + 2.5 * h, t0 + 3 * h, t0 + 5 * h + 1e-13, t0 + 17.25 * h, t0 + 40 * h):
                s.step_to(t)
            out[mode] = (rec.recording(), facts(s))
    (ra, fa), (rb, fb) = out["off"], out["on"]
    assert same(ra.time, rb.time) and same(ra.values, rb.values) and fa == fb
    assert rb["c2.n_in"][-1] == 42 and fb[0] == 42      # 40 grid steps + 2 off-grid ends


# ---------------------------------------------------------------------- the choice
def test_auto_keeps_pythonfmu_fmus_on_the_python_loop(toys, caplog):
    with caplog.at_level(logging.INFO, logger="gearfmu.cosim.master"):
        with System(oscillators(toys), COUPLED, options=MasterOptions(step=0.5)) as s:
            assert s.compiled_loop is False
            assert "pythonfmu" in s.compiled_loop_note
    assert sum("Python loop" in r.getMessage() for r in caplog.records) == 1


def test_no_compiler_falls_back_with_one_log_line_or_refuses(fmu_path, tmp_path,
                                                             monkeypatch, caplog):
    TM = 2 * math.pi / (P.n1 * 626.4545383134464)
    comps, conns = drivetrain(fmu_path)
    monkeypatch.setattr(fastloop, "_LIB", None)
    monkeypatch.setattr(fastloop, "_compiler", lambda: None)
    with caplog.at_level(logging.INFO, logger="gearfmu.cosim.master"):
        o = MasterOptions(step=TM, compiled_loop="auto")
        with System(comps, conns, options=o, unzip_dir=tmp_path / "unz") as s:
            rec = s.recorder(RECORD)
            s.step_to(5 * TM)
            assert s.compiled_loop is False and "no C compiler" in s.compiled_loop_note
    lines = [r.getMessage() for r in caplog.records if "Python loop" in r.getMessage()]
    assert len(lines) == 1 and "no C compiler" in lines[0]
    assert len(rec) == 6 and np.all(np.isfinite(rec.recording().values))
    with pytest.raises(ConfigurationError, match="compiled_loop.*no C compiler"):
        with System(comps, conns, options=MasterOptions(step=TM, compiled_loop="on"),
                    unzip_dir=tmp_path / "unz"):
            pass


def test_option_and_scenario_key_are_validated(fmu_path, tmp_path):
    with pytest.raises(ConfigurationError, match=r"compiled_loop.*\['auto', 'on', 'off'\].*'fast'"):
        MasterOptions(step=1e-3, compiled_loop="fast")
    with pytest.raises(ScenarioError) as ei:
        nominal(fmu_path, tmp_path, compiled_loop="fast")
    assert ei.value.key == "run.compiled_loop" and "'auto', 'on', 'off'" in ei.value.reason
    sc = nominal(fmu_path, tmp_path, compiled_loop="off")
    assert sc.run.compiled_loop == "off" and sc.master_options().compiled_loop == "off"
