"""Parameter sweeps on dask.distributed (gearfmu.sweep).

Exactness (known answers):
* the logistic map's period-doubling points r = 3 and 1 + sqrt(6) are bracketed by the
  grid values where the sweep's classification changes, on both branches;
* continuation carries the state: a bistable map (x' = mu + x - x^3, folds at
  mu = +-2 / (3 sqrt 3)) shows hysteresis, up and down branches differ between the folds and
  jump exactly across them; without continuation there is no hysteresis;
* failures are recorded with their reason and the branch continues from the last good (or the
  initial) state; an interrupted sweep resumes and computes only the missing points (calls
  counted in a file, across worker processes), with results identical to an uninterrupted run;
* the local cluster starts and shuts down without leaving processes behind.
Validation: the direct five-DOF gear pair as the first user (the cascade of test_response).

One dask cluster serves the module (started once); one test starts its own, to check the
default scheduler and its clean shutdown.
"""
import logging
import math
import os
import sys
import time
from dataclasses import dataclass

import cloudpickle
import numpy as np
import pytest

from gearfmu.errors import ParameterError
from gearfmu.sweep import GearPair5Point, PointStore, Sweep, SweepError, SweepSpec, run_sweep, run_sweeps, sweep_values

# the point functions below are pickled by value: the workers need not import this module
cloudpickle.register_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def cluster():
    import dask
    from distributed import LocalCluster

    # a task that kills its worker is not retried (the crash test below stays fast)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                          silence_logs=logging.ERROR) as c:
            yield c


@dataclass(frozen=True)
class Logistic:
    """x -> r x (1 - x): ``transient`` iterates, then ``n`` section points. Optionally logs
    each call to a file, fails at given r, or raises KeyboardInterrupt at one r while a flag
    file exists."""

    transient: int = 3000
    n: int = 200
    log: str | None = None
    fail_at: tuple = ()
    interrupt_at: float | None = None
    flag: str | None = None
    crash_at: float | None = None

    def __call__(self, r, x):
        if self.log:
            with open(self.log, "a") as fh:
                fh.write(f"{r!r}\n")
        if self.crash_at == r:
            os._exit(3)                      # like a segfaulting FMU: the worker process dies
        if self.interrupt_at == r and (self.flag is None or os.path.exists(self.flag)):
            raise KeyboardInterrupt("test interrupt")
        if r in self.fail_at:
            raise ValueError(f"injected failure at r={r}")
        x_in = 0.3 if x is None else float(x)
        x = x_in
        for _ in range(self.transient):
            x = r * x * (1 - x)
        pts = np.empty(self.n)
        for k in range(self.n):
            x = r * x * (1 - x)
            pts[k] = x
        return {"points": pts, "state_in": x_in, "pid": os.getpid()}, x


@dataclass(frozen=True)
class Bistable:
    """Relaxation of x' = mu + x - x^3 (stable equilibria on two branches for
    |mu| < 2 / (3 sqrt 3))."""

    def __call__(self, mu, x):
        x = -1.5 if x is None else float(x)
        pts = []
        for k in range(650):
            x = x + 0.1 * (mu + x - x ** 3)
            if k >= 600:
                pts.append(x)
        return {"points": pts, "x": x}, x


def _calls(path):
    if not os.path.exists(path):
        return []
    with open(path) as fh:
        return [float(s) for s in fh.read().split()]


R_VALUES = tuple(np.round(np.arange(2.805, 3.536, 0.01), 3))


def test_logistic_sweep_recovers_period_doubling(cluster, tmp_path):
    """On the local cluster (scheduler given by address), up and down branches: period-1
    below r = 3, period-2 up to 1 + sqrt(6) = 3.4495, period-4 beyond (to r3 = 3.5441);
    the changes happen between the grid values that bracket the exact bifurcation points."""
    res = run_sweep(Logistic(), R_VALUES, out_dir=tmp_path, scheduler=cluster.scheduler_address,
                    parameter="r", progress=False)
    assert res.complete and res.n_computed == 2 * len(R_VALUES) and res.n_failed == 0
    r2 = 1 + math.sqrt(6)
    for branch in ("up", "down"):
        lab = res.labels(branch)
        assert len(lab) == len(R_VALUES)
        for r, label in lab.items():
            expect = "period-1" if r < 3 else ("period-2" if r < r2 else "period-4")
            assert label == expect, (branch, r, label)
        p2 = [r for r, label in lab.items() if label == "period-2"]
        assert min(p2) - 0.01 < 3.0 < min(p2) and max(p2) < r2 < max(p2) + 0.01
    # both workers took part (the two branches ran concurrently)
    assert len({r.result["pid"] for r in res.records}) == 2
    # outputs: one table row per point, every Poincare point, the diagram
    rows = res.table_path.read_text().splitlines()
    assert len(rows) == 1 + 2 * len(R_VALUES) and rows[0].startswith("r,branch,index,status,classification")
    assert len(res.points_path.read_text().splitlines()) == 1 + 2 * len(R_VALUES) * 200
    assert res.figure_path.stat().st_size > 10000
    assert not list((tmp_path / "points").glob(".tmp-*"))


def test_continuation_carries_state_hysteresis(cluster, tmp_path):
    """Bistable map: up (from the lower branch) jumps to the upper branch between
    mu = 0.35 and 0.40, down between -0.35 and -0.40 (folds at +-0.3849); between the folds
    the branches differ. Without continuation every point starts from x = -1.5: no hysteresis."""
    from distributed import Client

    mus = tuple(np.round(np.linspace(-1, 1, 41), 3))
    fold = 2 / (3 * math.sqrt(3))
    with Client(cluster) as client:           # an existing Client is used and left open
        res = run_sweep(Bistable(), mus, out_dir=tmp_path / "cont", scheduler=client, progress=False)
        ind = run_sweep(Bistable(), mus, out_dir=tmp_path / "ind", scheduler=client, continuation=False,
                        progress=False)
        assert client.status == "running"
    up = {r.value: r.result["x"] for r in res.branch("up")}
    down = {r.value: r.result["x"] for r in res.branch("down")}
    for mu in mus:
        assert (up[mu] > 0) == (mu > fold), (mu, up[mu])
        assert (down[mu] > 0) == (mu > -fold), (mu, down[mu])
        # the equilibrium itself: mu + x - x^3 = 0
        assert abs(mu + up[mu] - up[mu] ** 3) < 1e-9 and abs(mu + down[mu] - down[mu] ** 3) < 1e-9
    assert up[0.0] == pytest.approx(-1.0) and down[0.0] == pytest.approx(1.0)
    assert all(r.label == "period-1" for r in res.records)
    assert [r.branch for r in ind.records] == ["independent"] * len(mus)
    assert {r.value: r.result["x"] for r in ind.records}[0.0] == pytest.approx(-1.0)


def test_failures_recorded_branch_continues(cluster, tmp_path):
    """Injected failures: recorded as failed with type and message, the rest completes, the
    next point starts from the last good state; resume reuses failed points unless
    retry_failed, which recomputes each branch from its first failed point on."""
    vals = (3.0, 3.1, 3.2, 3.3, 3.4)
    log = str(tmp_path / "calls.txt")
    point = Logistic(n=50, log=log, fail_at=(3.2, 3.3))
    # the caller's fingerprint stands for the point function: the "fixed" one below is the
    # same setup without the injected failures
    res = run_sweep(point, vals, out_dir=tmp_path / "s", scheduler=cluster.scheduler_address, initial_state=0.3,
                    progress=False, fingerprint="logistic")
    assert res.complete and res.n_failed == 4 and len(_calls(log)) == 10
    for branch in ("up", "down"):
        recs = res.branch(branch)
        bad = [r for r in recs if not r.ok]
        assert sorted(r.value for r in bad) == [3.2, 3.3]
        assert all(r.error == f"ValueError: injected failure at r={r.value}" and "Traceback" in r.traceback
                   for r in bad)
        assert all(r.label == "failed" and r.classification is None for r in bad)
        good = [r for r in recs if r.ok]
        # the point after the failures started from the state of the last good point
        i_after = recs.index(bad[-1]) + 1
        last_good = recs[recs.index(bad[0]) - 1]
        assert recs[i_after].result["state_in"] == last_good.state
        assert len(good) == 3
    table = res.table_path.read_text()
    assert table.count(",failed,") == 4 and "injected failure" in table
    # resume: nothing to do; retry_failed: recompute from the first failure of each branch
    os.remove(log)
    again = run_sweep(point, vals, out_dir=tmp_path / "s", scheduler="synchronous", initial_state=0.3,
                      progress=False, fingerprint="logistic")
    assert again.n_computed == 0 and again.n_reused == 10 and _calls(log) == []
    fixed = Logistic(n=50, log=log)
    retry = run_sweep(fixed, vals, out_dir=tmp_path / "s", scheduler="synchronous", initial_state=0.3,
                      retry_failed=True, progress=False, fingerprint="logistic")
    # up runs 3.0, 3.1 | 3.2 (failed) ...; down runs 3.4 | 3.3 (failed) ...
    assert retry.n_failed == 0 and sorted(_calls(log)) == [3.0, 3.1, 3.2, 3.2, 3.3, 3.3, 3.4]
    assert retry.n_reused == 3


def test_failure_restart_from_initial_state(tmp_path):
    """on_failure='initial': the point after a failure starts from initial_state."""
    res = run_sweep(Logistic(n=50, fail_at=(3.1,)), (3.0, 3.1, 3.2), out_dir=tmp_path, directions="up",
                    initial_state=0.25, on_failure="initial", scheduler="synchronous", progress=False)
    recs = res.branch("up")
    assert [r.status for r in recs] == ["ok", "failed", "ok"]
    assert recs[2].result["state_in"] == 0.25 and recs[1].state == 0.25


def test_interrupted_sweep_resumes_computing_only_missing_points(cluster, tmp_path):
    """KeyboardInterrupt raised by the point function at the 7th of 10 points (on a worker):
    the sweep stops with KeyboardInterrupt, the 6 finished points are on disk; the resumed run
    calls the point function exactly for the 4 missing ones and gives the same results as an
    uninterrupted run (the chain restarts from the stored state, bit for bit)."""
    vals = tuple(np.round(np.linspace(3.0, 3.5, 10), 4))
    log, flag = str(tmp_path / "calls.txt"), str(tmp_path / "interrupt")
    open(flag, "w").close()
    point = Logistic(n=60, log=log, interrupt_at=vals[6], flag=flag)
    out = tmp_path / "sweep"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(point, vals, out_dir=out, directions="up", scheduler=cluster.scheduler_address, progress=False)
    assert len(list((out / "points").glob("*.npz"))) == 6
    assert len((out / "sweep.csv").read_text().splitlines()) == 1 + 6        # tables cover what is done
    assert '"complete": false' in (out / "sweep.json").read_text()
    # a damaged point file counts as missing (and is rewritten)
    store = PointStore(out)
    store.path("up", 5, vals[5]).write_bytes(b"not an npz")
    os.remove(flag)
    os.remove(log)
    res = run_sweep(point, vals, out_dir=out, directions="up", scheduler=cluster.scheduler_address, progress=False)
    assert sorted(_calls(log)) == sorted(vals[5:]) and res.complete
    assert res.n_reused == 5 and res.n_computed == 5
    ref = run_sweep(Logistic(n=60), vals, out_dir=tmp_path / "ref", directions="up", scheduler="synchronous",
                    progress=False)
    assert [r.label for r in res.records] == [r.label for r in ref.records]
    assert [r.state for r in res.records] == [r.state for r in ref.records]
    np.testing.assert_array_equal(res.records[-1].points, ref.records[-1].points)


def test_gear_pair_sweep_on_cluster(cluster, tmp_path):
    """The direct five-DOF model as point function: the cascade period-1 -> 2 -> 4 -> chaos
    along Omega1 (nominal parameters), with continuation, on the workers."""
    point = GearPair5Point(n_points=150, transient=600)
    res = run_sweep(point, (0.025, 0.03, 0.035, 0.05), out_dir=tmp_path, directions="up",
                    parameter="Omega1", scheduler=cluster.scheduler_address, progress=False)
    assert [r.label for r in res.branch("up")] == ["period-1", "period-2", "period-4", "chaotic"]
    assert all(0.3 < r.result["max_eccentricity1"] < 0.7 for r in res.records)
    assert res.records[0].points.shape == (150, 10) and res.records[0].state.shape == (10,)
    assert res.records[0].result["section_period"] == pytest.approx(res.records[0].result["mesh_period"])
    # the torque as parameter (the paper's Fig. 4 family); unknown names are refused early
    P, om = GearPair5Point(parameter="M20", Omega1=0.045).setup(0.026455)
    assert P.M2.M0 == pytest.approx(P.with_normalised_torque(0.026455).M2.M0) and om == 0.045 * P.omega0
    with pytest.raises(ParameterError, match="GearPairParams field"):
        GearPair5Point(parameter="speed")


def _children():
    """Live descendant processes, except multiprocessing's resource tracker (a helper that
    lives as long as this interpreter once any process has been spawned, by design)."""
    import psutil

    out = set()
    for p in psutil.Process().children(recursive=True):
        try:
            if p.status() == psutil.STATUS_ZOMBIE or "resource_tracker" in " ".join(p.cmdline()):
                continue
        except psutil.NoSuchProcess:
            continue
        out.add(p.pid)
    return out


def test_default_local_cluster_starts_and_stops_cleanly(tmp_path):
    """scheduler=None starts LocalCluster(2 processes, 1 thread each) and closes it: no
    process is left behind."""
    before = _children()
    res = run_sweep(Logistic(n=40), (2.9, 3.2), out_dir=tmp_path, progress=False)
    assert [r.label for r in res.branch("up")] == ["period-1", "period-2"]
    pids = {r.result["pid"] for r in res.records}
    assert os.getpid() not in pids and not pids & before      # ran in the new workers
    deadline = time.time() + 10
    while _children() - before and time.time() < deadline:
        time.sleep(0.1)
    assert _children() - before == set()


def test_run_sweeps_concurrently_and_configuration(tmp_path):
    """Several sweeps on one scheduler; configuration errors name the key."""
    a = Sweep(Logistic(n=40), (2.9, 3.2), tmp_path / "a", directions="up")
    b = Sweep(Bistable(), (0.0, 0.5), tmp_path / "b", directions="down")
    ra, rb = run_sweeps([a, b], scheduler="synchronous", progress=False)
    assert [r.label for r in ra.records] == ["period-1", "period-2"]
    assert [r.branch for r in rb.records] == ["down", "down"] and rb.records[1].result["x"] > 0
    with pytest.raises(SweepError):
        run_sweeps([a, Sweep(Bistable(), (0.0,), tmp_path / "a")], scheduler="synchronous")
    spec = SweepSpec.from_mapping({"parameter": "Omega1", "start": 0.02, "stop": 0.04, "num": 3,
                                   "direction": "up", "continuation": False})
    assert spec.values == pytest.approx((0.02, 0.03, 0.04)) and spec.directions == ("up",)
    assert not spec.continuation
    assert SweepSpec.from_mapping({"parameter": "M20", "values": [0.02, 0.01]}).directions == ("up", "down")
    for bad in ({"parameter": "x", "values": [1], "start": 0, "stop": 1, "num": 2},
                {"parameter": "x", "values": [1], "direction": "sideways"},
                {"parameter": "x", "values": [1], "continuation": "yes"},
                {"parameter": "x", "start": 0, "stop": 1, "num": 0},
                {"parameter": "x", "values": [1], "step": 0.1}):
        with pytest.raises(ParameterError):
            SweepSpec.from_mapping(bad)
    with pytest.raises(ParameterError):
        sweep_values([1.0, float("nan")])


def test_dead_worker_is_a_failed_point(cluster, tmp_path):
    """A point that kills its worker process (as a crashing FMU would) is recorded as failed
    (KilledWorker) and the branch goes on from the last good state."""
    res = run_sweep(Logistic(n=40, crash_at=3.1), (3.0, 3.1, 3.2), out_dir=tmp_path, directions="up",
                    scheduler=cluster.scheduler_address, progress=False)
    recs = res.branch("up")
    assert [r.status for r in recs] == ["ok", "failed", "ok"] and res.complete
    assert recs[1].error.startswith("KilledWorker")
    assert recs[2].result["state_in"] == recs[0].state and recs[2].label == "period-2"


def test_cluster_sweep_equals_serial_sweep(cluster, tmp_path):
    """Two dask workers give the same Poincare points as a serial (synchronous) run, bit for
    bit (same kernels, same state chain), including a branch pair up and down."""
    point = GearPair5Point(n_points=40, transient=200)
    vals = (0.02, 0.032, 0.045)
    par = run_sweep(point, vals, out_dir=tmp_path / "par", parameter="Omega1",
                    scheduler=cluster.scheduler_address, progress=False)
    ser = run_sweep(point, vals, out_dir=tmp_path / "ser", parameter="Omega1",
                    scheduler="synchronous", progress=False)
    key = lambda r: (r.branch, r.value)
    # 3 values on 2 branches: 6 points in each run, all computed and all ok (a failed point
    # has points None, and np.array_equal(None, None) is True: check the status first)
    for res in (par, ser):
        assert res.complete and len(res.records) == 6 and res.n_computed == 6
        assert [r.status for r in res.records] == ["ok"] * 6, [r.error for r in res.records]
        assert sorted(map(key, res.records)) == sorted((b, v) for b in ("up", "down") for v in vals)
    for a, b in zip(sorted(par.records, key=key), sorted(ser.records, key=key), strict=True):
        assert key(a) == key(b) and a.label == b.label
        # n_points = 40 section points of the 10 kernel states (5 DOF and their rates)
        assert a.points is not None and a.points.shape == (40, 10)
        assert np.array_equal(a.points, b.points)


def test_multi_point_tasks_equal_one_point_tasks(cluster, tmp_path):
    """Running several points of a chain per task (task_seconds) changes nothing in the
    results: same states, labels and Poincare points as one point per task, bit for bit."""
    vals = tuple(np.round(np.linspace(2.9, 3.5, 9), 4))
    runs = {ts: run_sweep(Logistic(n=60), vals, out_dir=tmp_path / f"t{ts}", initial_state=0.3,
                          scheduler=cluster.scheduler_address, progress=False, task_seconds=ts)
            for ts in (0.0, 1e9)}
    a, b = runs[0.0], runs[1e9]
    assert [(r.branch, r.value, r.state, r.label) for r in a.records] == \
           [(r.branch, r.value, r.state, r.label) for r in b.records]
    for ra, rb in zip(a.records, b.records):
        np.testing.assert_array_equal(ra.points, rb.points)
    # one point runs alone to be timed, then the rest of each branch in one task: one worker
    # process computed all of it
    for name in ("up", "down"):
        assert len({r.result["pid"] for r in b.branch(name)[1:]}) == 1


def test_points_per_task_follow_the_measured_point_time(tmp_path):
    """_Plan.segment: one point until a point is timed, then task_seconds / mean point time
    (at least 1, at most what is left); a branch that lost a multi-point task goes back to
    one point per task."""
    from gearfmu.sweep.run import _Plan

    sw = Sweep(Logistic(n=10), tuple(np.linspace(3.0, 3.5, 40)), tmp_path, 0.3, ("up",))
    plan = _Plan(sw, resume=False, retry_failed=False)
    assert plan.segment("up", 1.0) == 1
    plan.busy["up"] = (0.3, 3)                    # 0.1 s per point
    assert plan.segment("up", 1.0) == 10
    assert plan.segment("up", 0.05) == 1 and plan.segment("up", 0.0) == 1
    assert plan.segment("up", 1e9) == 40
    branch, tasks, s_in, fb = plan.next_task("up", 1.0)
    assert len(tasks) == 10 and len(plan.pending["up"]) == 30 and s_in == 0.3
    plan.give_back("up", tasks)
    assert len(plan.pending["up"]) == 40 and plan.segment("up", 1.0) == 1
    # a failed (or killed: no time) point is not timed: it must not make the next task
    # take the rest of the branch
    plan2 = _Plan(sw, resume=False, retry_failed=False)
    _, tasks, _, fb = plan2.next_task("up", 1.0)
    i, v = tasks[0]
    plan2.finish("up", i, v, {"status": "failed", "error": "KilledWorker: ...", "state": fb})
    assert plan2.segment("up", 1.0) == 1
