"""Co-simulation master (gearfmu.cosim) on small pythonfmu FMUs (tests/toyfmus).

Exactness (tight; closed forms and replays):
* two mass-spring-dampers coupled by a spring, split into two FMUs that integrate their
  step exactly for held inputs: the co-simulation error against the monolithic solution
  ``expm(A t) z0`` is the pure coupling error; it falls with the communication step at
  order 1.00 +- 0.05 for Jacobi and Gauss-Seidel (zero-order-hold coupling is first order;
  e.g. Gomes et al., "Co-simulation: a survey", ACM CSUR 51(3), 2018, section 4);
* rollback + retry after fmi2Discard reproduces bit for bit the run made with the smaller
  step from the start (dyadic steps, so both grids are exact binary fractions);
* the time grid: after 10**6 steps every communication point is ``t0 + k h`` exactly (as
  seen by the FMU), while accumulating ``t += h`` drifts;
* system get/set state replays bit for bit;
* Gauss-Seidel order from the declared output dependencies (FMI 2.0 section 2.2.8: a
  missing ``dependencies`` attribute means "depends on all inputs"), and a feedthrough
  component stepped after its source returns outputs consistent with its inputs exactly;
* batching: one fmi2GetReal and one fmi2SetReal per FMU per macro step; variables only a
  recorder needs are read only at the recorded points, with identical results;
* Integer and Boolean connections arrive in the FMU; off-grid stops and grid snapping;
* typed errors name the FMU, the FMI function, the status, the time and the FMU's log.
There are no validation-against-literature tests here: the master has no physics.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.linalg import expm

import toyfmus
from gearfmu.cosim import AlgebraicLoopWarning, ComponentSpec, ConfigurationError, Connection, CosimError, FMUError, MasterOptions, StateError, StepRejectedError, System, TimeGrid, coupling_order, simulate

# two coupled oscillators: m x'' + c x' + k x = kc (x_other - x)
M1, K1, C1, M2, K2, C2, KC = 1.0, 1.0, 0.1, 2.0, 3.0, 0.05, 0.5
A_MONO = np.array([[0.0, 1.0, 0.0, 0.0],
                   [-(K1 + KC) / M1, -C1 / M1, KC / M1, 0.0],
                   [0.0, 0.0, 0.0, 1.0],
                   [KC / M2, 0.0, -(K2 + KC) / M2, -C2 / M2]])
Z0 = np.array([1.0, 0.0, 0.0, 0.5])
COUPLED = ["a.x -> b.x_in", "b.x -> a.x_in"]
RECORD = ["a.x", "a.v", "b.x", "b.v"]


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    return toyfmus.toy_fmus(tmp_path_factory)


def oscillators(fmus, **b_extra):
    return {"a": (fmus["ToyOscillator"], dict(m=M1, k=K1, c=C1, kc=KC, x0=Z0[0], v0=Z0[1])),
            "b": (fmus["ToyOscillator"], dict(m=M2, k=K2, c=C2, kc=KC, x0=Z0[2], v0=Z0[3],
                                               **b_extra))}


def three_oscillators(fmus, **a_extra):
    """a, b, c (instantiated in this order); `a_extra` goes to the FIRST one, so that a
    failure is logged by an FMU other than the one instantiated last (issue 12: fmpy's
    logger proxy routed every message to the last instance)."""
    return {"a": (fmus["ToyOscillator"], dict(m=M1, k=K1, c=C1, kc=KC, x0=Z0[0], v0=Z0[1],
                                               **a_extra)),
            "b": (fmus["ToyOscillator"], dict(m=M2, k=K2, c=C2, kc=KC, x0=Z0[2], v0=Z0[3])),
            "c": (fmus["ToyOscillator"], dict(m=M2, k=K2, c=C2, kc=KC, x0=Z0[2], v0=Z0[3]))}


THREE = COUPLED + ["b.x -> c.x_in"]


# ---------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_coupling_error_against_exact_solution_is_first_order(fmus, algorithm):
    T = 4.0
    steps = [0.1, 0.05, 0.025, 0.0125]
    errors = []
    for h in steps:
        rec = simulate(oscillators(fmus), COUPLED, record=RECORD,
                       options=MasterOptions(step=h, stop=T, algorithm=algorithm,
                                             max_rejections=0))
        assert rec.time.shape == (round(T / h) + 1,)
        exact = np.array([expm(A_MONO * t) @ Z0 for t in rec.time])
        errors.append(np.max(np.abs(rec.values - exact)))
    errors = np.array(errors)
    orders = np.log2(errors[:-1] / errors[1:])
    # measured: jacobi 1.005, 1.003, 1.001; gauss-seidel 0.996, 0.998, 0.999
    assert np.all(np.abs(orders - 1.0) < 0.05), orders
    # and the error is really the coupling error: ~0.03 at h = 0.1, ~0.0035 at h = 0.0125
    assert 0.01 < errors[0] < 0.05 and errors[-1] < 5e-3


def test_gauss_seidel_error_is_smaller_than_jacobi(fmus):
    e = {}
    for alg in ("jacobi", "gauss-seidel"):
        rec = simulate(oscillators(fmus), COUPLED, record=RECORD,
                       options=MasterOptions(step=0.025, stop=4.0, algorithm=alg))
        exact = np.array([expm(A_MONO * t) @ Z0 for t in rec.time])
        e[alg] = np.max(np.abs(rec.values - exact))
    # measured ratio 0.82 (same order, smaller constant)
    assert 0.6 < e["gauss-seidel"] / e["jacobi"] < 0.95


def test_initial_point_and_connected_input_recording(fmus):
    with System(oscillators(fmus), COUPLED, options=MasterOptions(step=0.1)) as s:
        rec = s.recorder(["a.x", "b.x", "a.x_in", "b.x_in"])
        s.step_to(1.0)
        r = rec.recording()
    assert r.time[0] == 0.0 and r.values[0, 0] == Z0[0] and r.values[0, 1] == Z0[2]
    # a connected input is recorded as the output that drives it, at the same point
    assert np.array_equal(r["a.x_in"], r["b.x"]) and np.array_equal(r["b.x_in"], r["a.x"])


def test_decimated_recording_equals_full_recording(fmus, tmp_path):
    full = simulate(oscillators(fmus), COUPLED, record=RECORD,
                    options=MasterOptions(step=0.05, stop=3.0))
    # a.v and b.v drive no input: they are read only at the recorded points
    dec = simulate(oscillators(fmus), COUPLED, record=RECORD, start_time=1.0, every=3,
                   options=MasterOptions(step=0.05, stop=3.0), unzip_dir=tmp_path / "unz")
    k = np.arange(21, 61, 3)                    # t_k >= 1.0 with k % 3 == 0
    assert np.array_equal(dec.time, full.time[k])
    assert np.array_equal(dec.values, full.values[k])
    # a stable unzip directory: one folder per FMU content, reused by the next system
    (unz,) = (tmp_path / "unz").iterdir()
    assert unz.name.startswith("ToyOscillator-") and (unz / "modelDescription.xml").is_file()
    stamp = unz.stat().st_mtime_ns
    simulate(oscillators(fmus), COUPLED, record=["a.x"], unzip_dir=tmp_path / "unz",
             options=MasterOptions(step=0.5, stop=1.0))
    assert [p.name for p in (tmp_path / "unz").iterdir()] == [unz.name]
    assert unz.stat().st_mtime_ns == stamp


# ---------------------------------------------------------------------- ordering
def test_coupling_order_pure():
    edges = [("osc", "g1", "osc.x -> g1.u"), ("g1", "g2", "g1.y -> g2.u")]
    o = coupling_order(["g2", "g1", "osc"], edges)
    assert o.order == ("osc", "g1", "g2") and o.loops == () and o.note is None
    loop = coupling_order(["p", "q", "r"], [("p", "q", "p.y -> q.u"), ("q", "p", "q.y -> p.u"),
                                             ("q", "r", "q.y -> r.u")])
    assert loop.order == ("p", "q", "r") and loop.loops == (("p", "q"),)
    assert "p.y -> q.u" in loop.note and "q.y -> p.u" in loop.note


def test_gauss_seidel_order_from_declared_dependencies(fmus):
    comps = {"g2": (fmus["ToyGain"], dict(k=-0.5)), "g1": (fmus["ToyGain"], dict(k=2.0)),
             "osc": (fmus["ToyOscillator"], dict(x0=1.0))}
    conns = ["osc.x -> g1.u", "g1.y -> g2.u", "g2.y -> osc.F"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", AlgebraicLoopWarning)
        s = System(comps, conns, options=MasterOptions(step=0.05))
    # osc.F has no feedthrough (osc outputs depend on no input): osc first, then the chain
    assert s.order == ("osc", "g1", "g2") and s.order_note is None
    with s:
        rec = s.recorder(["osc.x", "g1.y", "g2.y"])
        s.step_to(2.0)
        r = rec.recording()
    # stepped after their sources, the feedthrough outputs are consistent at every point
    assert np.array_equal(r["g1.y"], 2.0 * r["osc.x"])
    assert np.array_equal(r["g2.y"], -0.5 * r["g1.y"])

    # the declared (wrong) order lags one communication step behind
    opts = MasterOptions(step=0.05, order=("g2", "g1", "osc"))
    with System(comps, conns, options=opts) as s:
        rec = s.recorder(["osc.x", "g1.y"])
        s.step_to(2.0)
        r = rec.recording()
    assert np.array_equal(r["g1.y"][2:], 2.0 * r["osc.x"][1:-1])
    assert not np.array_equal(r["g1.y"][2:], 2.0 * r["osc.x"][2:])


def test_missing_dependencies_mean_feedthrough_and_loop_falls_back(fmus, tmp_path):
    # ToyGainNoDeps declares no dependencies: by FMI 2.0 y depends on u; two in a loop
    comps = {"p": (fmus["ToyGainNoDeps"], dict(k=0.5)), "q": (fmus["ToyGain"], dict(k=0.5))}
    with pytest.warns(AlgebraicLoopWarning, match=r"p\.y -> q\.u"):
        s = System(comps, ["p.y -> q.u", "q.y -> p.u"], options=MasterOptions(step=0.1))
    assert s.order == ("p", "q")
    assert "algebraic" in s.order_note and "['p', 'q']" in s.order_note
    s.close()


# ---------------------------------------------------------------------- rejection
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("h_max,retries", [(0.25, 1), (0.125, 2)])
def test_rollback_retry_equals_small_step_run(fmus, algorithm, h_max, retries):
    H, T = 0.5, 8.0
    # b (stepped second) rejects steps > h_max: a has already stepped and must roll back
    with System(oscillators(fmus, h_max=h_max), COUPLED,
                options=MasterOptions(step=H, algorithm=algorithm, max_rejections=4)) as s:
        rec = s.recorder(RECORD)
        s.step_to(T)
        big = rec.recording()
        stats = s.stats
    small = simulate(oscillators(fmus), COUPLED, record=RECORD,
                     options=MasterOptions(step=h_max, stop=T, algorithm=algorithm))
    n_macro = round(T / H)
    assert stats.steps == n_macro
    assert stats.rejections == retries * n_macro
    assert stats.substeps == n_macro * 2 ** retries
    stride = round(H / h_max)
    assert np.array_equal(big.time, small.time[::stride])
    assert np.array_equal(big.values, small.values[::stride])  # bit for bit


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_rollback_to_an_older_checkpoint_replays_bit_for_bit(fmus, algorithm):
    # b rejects steps > 0.25 s from t = 3.3 s on: the first rejection (macro step 7, from
    # 3.5 s) comes after 7 accepted steps since the checkpoint at t = 0 (interval 32), so the
    # master restores t = 0, replays 7 steps, and from then on replays 1 step per rejection:
    # 7 + 8 = 15 replayed steps for the 9 rejected ones (3.5, 4.0, ..., 7.5 s). Interval 1
    # saves before every step and replays nothing. All runs must agree bit for bit.
    H, T = 0.5, 8.0
    runs = {}
    for interval in (1, 4, 32):
        opts = MasterOptions(step=H, algorithm=algorithm, checkpoint_interval=interval)
        with System(oscillators(fmus, h_max=0.25, h_max_from=3.3), COUPLED, options=opts) as s:
            rec = s.recorder(RECORD)
            s.step_to(T)
            runs[interval] = (rec.recording(), s.stats)
    ref, st1 = runs[1]
    for interval, (r, st) in runs.items():
        assert np.array_equal(r.time, ref.time)
        assert np.array_equal(r.values, ref.values), interval
        assert (st.steps, st.rejections, st.substeps) == (16, 9, 16 + 9)
    assert st1.replayed == 0 and st1.checkpoints == 16
    # interval 4: checkpoint at 2.0 s, 3 steps replayed at the first rejection, then 1 each
    assert runs[4][1].replayed == 3 + 8
    assert runs[32][1].replayed == 7 + 8
    assert runs[32][1].checkpoints == 1 + 9


def test_a_step_discarded_on_replay_is_reported_as_non_deterministic(fmus):
    # flaky_after: b discards every call after its 10th, whatever its state (the counter is
    # not part of the FMU state). Macro step 11 is discarded; the replay of the steps since
    # the checkpoint at t = 0 is discarded too: the master says the FMU is not deterministic.
    opts = MasterOptions(step=0.5, checkpoint_interval=32)
    with System(oscillators(fmus, flaky_after=10), COUPLED, options=opts) as s:
        with pytest.raises(StepRejectedError, match="not deterministic") as ei:
            s.step_to(8.0)
        assert ei.value.component == "b" and ei.value.time == 0.0
        with pytest.raises(CosimError, match="failed earlier"):
            s.step()
    # saving before every step (no replay) meets the discard as an ordinary rejection
    opts = MasterOptions(step=0.5, checkpoint_interval=1, max_rejections=2)
    with System(oscillators(fmus, flaky_after=10), COUPLED, options=opts) as s:
        with pytest.raises(StepRejectedError, match="max_rejections = 2 reached"):
            s.step_to(8.0)
        assert s.time == 5.0


def test_rejection_exhausted_names_fmu_time_and_log(fmus):
    with System(three_oscillators(fmus, h_max=0.1), THREE,
                options=MasterOptions(step=0.5, max_rejections=1)) as s:
        with pytest.raises(StepRejectedError) as ei:
            s.step_to(1.0)
        e = ei.value
        assert (e.component, e.function, e.status, e.time) == ("a", "fmi2DoStep", 2, 0.0)
        assert (e.step, e.attempts) == (0.25, 2)
        assert any("0.25 s > h_max = 0.1 s" in m for m in e.log)
        assert "FMU 'a'" in str(e) and "t = 0 s" in str(e) and "h_max" in str(e)
        # the message is in a's own log, and in no other FMU's
        assert any("h_max" in str(m) for m in s.components["a"].log)
        assert not any("h_max" in str(m) for n in "bc" for m in s.components[n].log)
        # the system is back at the start of the step and can go on with a looser FMU
        assert s.time == 0.0 and s.get("a.x") == Z0[0]
        s.set_value("a.h_max", 1.0)
        assert s.step_to(1.0) == 1.0


def test_discard_without_rollback_and_error_status(fmus):
    with System(three_oscillators(fmus, h_max=0.1), THREE,
                options=MasterOptions(step=0.5, max_rejections=0)) as s:
        with pytest.raises(StepRejectedError, match="max_rejections = 0") as ei:
            s.step()
        assert ei.value.component == "a"
        assert any("0.5 s > h_max = 0.1 s" in m for m in ei.value.log), ei.value.log
        with pytest.raises(CosimError, match="failed earlier"):
            s.step()
    # an exception inside a pythonfmu do_step comes back as fmi2Fatal (status 4)
    with System(three_oscillators(fmus, fail_at=0.3), THREE,
                options=MasterOptions(step=0.1)) as s:
        with pytest.raises(FMUError) as ei:
            s.step_to(1.0)
    e = ei.value
    assert not isinstance(e, StepRejectedError)
    assert (e.component, e.function, e.status) == ("a", "fmi2DoStep", 4)
    assert e.time == pytest.approx(0.3, abs=1e-15)
    assert any("fail_at reached" in m for m in e.log)


# ---------------------------------------------------------------------- time grid
def test_time_grid_index_and_snap():
    g = TimeGrid(0.1, 1e-3)
    assert g.index(g.time(12345)) == (12345, True)
    assert g.index(g.time(7) + 1e-12) == (7, True)        # within 1e-6 h: the grid point
    assert g.index(g.time(7) + 0.5e-3) == (7, False)
    assert g.index(0.1) == (0, True)


@pytest.mark.slow
def test_no_drift_after_a_million_steps(fmus):
    t0, h, N = 0.1, 1e-3, 10 ** 6
    with System({"clock": fmus["ToyClock"]},
                options=MasterOptions(step=h, start=t0, max_rejections=0)) as s:
        rec = s.recorder(["clock.t_last", "clock.t_end"], every=1000)
        s.step_to(t0 + N * h)
        r = rec.recording()
        assert s.step_index == N and s.time == t0 + N * h
        # what the FMU was handed at the last step: t_{N-1} and t_N - t_{N-1}, exactly
        assert s.get("clock.t_last") == t0 + (N - 1) * h
        assert s.get("clock.t_end") == t0 + N * h
        assert s.get("clock.n") == N
    k = np.arange(0, N + 1, 1000)
    assert np.array_equal(r.time, t0 + k * h)
    assert np.array_equal(r["clock.t_end"][1:], t0 + k[1:] * h)
    # the test can fail: accumulating the step drifts by ~1e-10 s over these 10**6 steps
    t = t0
    for _ in range(N):
        t += h
    assert abs(t - (t0 + N * h)) > 1e-11


def test_off_grid_stop_and_integer_boolean_exchange(fmus):
    t0, h = 0.1, 0.01
    comps = {"c1": fmus["ToyClock"], "c2": fmus["ToyClock"]}
    with System(comps, ["c1.n -> c2.n_in", "c1.tick -> c2.tick_in"],
                options=MasterOptions(step=h, start=t0)) as s:
        s.step_to(t0 + 2.5 * h)                     # 2 grid steps + a shortened one
        assert s.time == t0 + 2.5 * h and s.step_index == 2
        assert s.get("c1.h_last") == (t0 + 2.5 * h) - (t0 + 2 * h)
        s.step()                                    # back onto the grid
        assert s.time == t0 + 3 * h and s.get("c1.t_end") == t0 + 3 * h
        s.step_to(t0 + 5 * h + 1e-13)               # within 1e-6 h: ends on t_5
        assert s.time == t0 + 5 * h and s.get("c1.t_end") == t0 + 5 * h
        assert s.get("c1.n") == 6                   # doSteps: 2 + 1 + 1 + 2
        # Gauss-Seidel c1 then c2: c2 was set from c1's outputs after c1's last step; read
        # back from the FMU itself, the Integer and the Boolean arrived
        for n_expected, tick_expected in ((6, False), (7, True)):
            n_in, tick_in = s.components["c2"].get_values(["n_in", "tick_in"], s.time)
            assert (n_in, tick_in) == (n_expected, tick_expected)
            assert s.get("c2.n_in") == n_expected and s.get("c2.tick_in") is tick_expected
            s.step()


# ---------------------------------------------------------------------- state
def test_system_state_replays_bit_for_bit(fmus):
    comps = dict(oscillators(fmus))
    comps["g"] = (fmus["ToyGain"], dict(k=0.3))
    conns = COUPLED[:1] + ["b.x -> g.u", "g.y -> a.x_in"]
    with System(comps, conns, options=MasterOptions(step=0.01)) as s:
        s.step_to(1.0)
        saved = s.get_state()
        x_saved = s.get("a.x")
        rec = s.recorder(RECORD + ["g.y"])
        s.step_to(3.0)
        first = rec.recording()
        s.set_state(saved)
        assert s.time == 1.0 and s.step_index == 100 and s.get("a.x") == x_saved
        rec.clear()
        s.step_to(3.0)
        again = rec.recording()
        # (set_state does not sample: the replay starts after the restored point)
        assert np.array_equal(first.time[1:], again.time)
        assert np.array_equal(first.values[1:], again.values)
        # restoring twice works (the FMU state is copied, not consumed)
        s.set_state(saved)
        s.step_to(2.0)
        assert s.get("a.x") == first["a.x"][100]
        s.free_state(saved)
        with pytest.raises(StateError, match="freed"):
            s.set_state(saved)
        with System(oscillators(fmus), COUPLED, options=MasterOptions(step=0.01)) as other:
            foreign = other.get_state()
            with pytest.raises(StateError, match="does not belong to this system"):
                s.set_state(foreign)


def test_close_and_context_manager(fmus):
    s = System(oscillators(fmus), COUPLED, options=MasterOptions(step=0.1))
    with pytest.raises(CosimError, match="not initialised"):
        s.step()
    with s:
        s.step()
        st = s.get_state()
    assert all(c.fmu is None for c in s.components.values()) and st.freed
    s.close()  # idempotent
    with pytest.raises(CosimError, match="closed"):
        s.step()


# ---------------------------------------------------------------------- exchange
def test_one_get_and_one_set_per_fmu_per_step(fmus):
    counts = {}

    def counting(name, fn):
        def wrapped(*args):
            counts[name] = counts.get(name, 0) + 1
            return fn(*args)
        wrapped.restype = fn.restype  # the master calls fmpy's ctypes functions directly
        return wrapped

    for alg in ("jacobi", "gauss-seidel"):
        counts.clear()
        with System(oscillators(fmus), COUPLED, options=MasterOptions(step=0.1,
                                                                       algorithm=alg)) as s:
            for n, c in s.components.items():
                fns = c.fmu._functions
                fns["fmi2GetReal"] = counting(f"{n}.get", fns["fmi2GetReal"])
                fns["fmi2SetReal"] = counting(f"{n}.set", fns["fmi2SetReal"])
            s.recorder(["a.v"])  # re-plans with the counting functions (and reads once)
            counts.clear()
            s.step_to(5.0)
        assert counts == {"a.get": 50, "a.set": 50, "b.get": 50, "b.set": 50}, alg


def test_inputs_unchanged_since_the_last_set_are_not_sent_again(fmus):
    """An FMU whose inputs do not change (ToyGain h fed by ToyGain g, whose own input keeps
    its start value) gets no fmi2SetReal while stepping; the coupled oscillators (inputs
    change every step) get one per step. A rollback restores FMU states, which bring their
    own input values: then the inputs are sent again, once per restore, and the results equal
    those of a run that saves before every step (checkpoint_interval = 1)."""
    counts = {}

    def counting(name, fn):
        def wrapped(*args):
            counts[name] = counts.get(name, 0) + 1
            return fn(*args)
        wrapped.restype = fn.restype
        return wrapped

    comps = {**oscillators(fmus, h_max=0.25, h_max_from=3.3),
             "g": (fmus["ToyGain"], dict(k=2.0, b=0.5)), "h": (fmus["ToyGain"], dict(k=-1.0))}
    conns = COUPLED + ["g.y -> h.u"]
    runs = {}
    for interval in (1, 32):
        opts = MasterOptions(step=0.5, checkpoint_interval=interval)
        with System(comps, conns, options=opts) as s:
            for n, c in s.components.items():
                fns = c.fmu._functions
                fns["fmi2SetReal"] = counting(f"{n}.set", fns["fmi2SetReal"])
            rec = s.recorder(RECORD + ["h.y"])
            counts.clear()
            s.step_to(3.0)                       # no rejection yet: 6 steps
            # h once: adding the recorder rebuilt the exchange plan, which forgets what was sent
            assert counts == {"a.set": 6, "b.set": 6, "h.set": 1}, counts
            counts.clear()
            s.step_to(8.0)                       # 9 rejections (from 3.5 s on)
            assert s.stats.rejections == 9
            assert counts["h.set"] == 9, counts  # once after each restore
            runs[interval] = rec.recording()
    assert np.array_equal(runs[1].values, runs[32].values)
    assert np.all(runs[1]["h.y"] == -(2.0 * 0.0 + 0.5))      # h.y = -g.y, g.u = 0


# ---------------------------------------------------------------------- configuration
def test_configuration_errors(fmus):
    osc = fmus["ToyOscillator"]
    opts = MasterOptions(step=0.1)
    cases = [
        (dict(a=(osc, {"kk": 1.0})), [], "unknown", "no variable 'kk'"),
        (dict(a=(osc, {"k": "stiff"})), [], "type", "expects a Real"),
        (dict(a=(osc, {"x": 1.0})), [], "causality", "cannot be set"),
        (dict(a=osc, b=osc), ["a.x_in -> b.x_in"], "causality", "must start at an output"),
        (dict(a=osc, b=osc), ["a.x -> b.v"], "causality", "must end at an input"),
        (dict(a=osc, b=osc), ["a.x -> c.x_in"], "unknown", "no component 'c'"),
        (dict(a=osc, b=osc), ["a.x -> b.x_in", "a.v -> b.x_in"], "value", "already connected"),
        (dict(a=osc, c=fmus["ToyClock"]), ["c.n -> a.x_in"], "type", "type mismatch"),
        (dict(a=osc, b=(osc, {"x_in": 1.0})), ["a.x -> b.x_in"], "value", "overwritten"),
    ]
    for comps, conns, kind, text in cases:
        with pytest.raises(ConfigurationError, match=text) as ei:
            System(comps, conns, options=opts)
        assert ei.value.kind == kind
    with pytest.raises(ConfigurationError, match="did you mean 'x'"):
        System(dict(a=osc, b=osc), ["a.xx -> b.x_in"], options=opts)
    with pytest.raises(ConfigurationError, match="MasterOptions.step"):
        MasterOptions(step=0.0)
    with pytest.raises(ConfigurationError, match="did you mean 'jacobi'"):
        MasterOptions(step=0.1, algorithm="jakobi")
    with pytest.raises(ConfigurationError, match="file not found"):
        System({"a": "/nonexistent/X.fmu"}, options=opts)
    with pytest.raises(TypeError):
        MasterOptions(0.1)  # keyword-only
    assert Connection.parse(" motor.M ->gear.M1 ") == Connection("motor.M", "gear.M1")
    assert ComponentSpec("a", osc).parameters == {}
