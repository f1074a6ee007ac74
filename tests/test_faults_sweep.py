"""Sweeps under faults (issue 12): planted point files, changed setups, a killed worker and a
corrupted point file.

Expected values come from an undisturbed run of the same sweep (the logistic map, exact and
deterministic: a recomputed point equals the first computation bit for bit).
"""
from __future__ import annotations

import json
import logging
import os
import pickle
import sys
from dataclasses import dataclass

import cloudpickle
import numpy as np
import pytest

from gearfmu.sweep import run_sweep
from gearfmu.sweep.store import FingerprintError, PointFileError, PointStore

cloudpickle.register_pickle_by_value(sys.modules[__name__])

VALS = (2.9, 3.1, 3.3, 3.5)


@dataclass(frozen=True)
class Logistic:
    """x -> r x (1 - x); kills its worker process at ``crash_at`` while ``flag`` exists."""

    crash_at: float | None = None
    flag: str | None = None

    def __call__(self, r, x):
        if self.crash_at == r and self.flag and os.path.exists(self.flag):
            os._exit(3)  # like a segfaulting FMU
        x = 0.3 if x is None else float(x["x"])
        for _ in range(500):
            x = r * x * (1 - x)
        pts = np.empty(32)
        for k in range(32):
            x = r * x * (1 - x)
            pts[k] = x
        return {"points": pts}, {"x": x, "history": pts[-4:].copy(), "tag": "logistic"}


class _Marker:
    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


@pytest.fixture(scope="module")
def cluster():
    import dask
    from distributed import LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=":0", silence_logs=logging.ERROR) as c:
            yield c


def _key(r):
    return (r.branch, r.index, r.value)


def _same(a, b):
    """Two sweeps' records equal: keys, statuses, points and states bit for bit."""
    ra, rb = sorted(a.records, key=_key), sorted(b.records, key=_key)
    assert [_key(r) for r in ra] == [_key(r) for r in rb]
    for x, y in zip(ra, rb, strict=True):
        assert (x.status, x.label) == (y.status, y.label)
        assert x.points.tobytes() == y.points.tobytes()
        assert x.state["x"] == y.state["x"]
        assert x.state["history"].tobytes() == y.state["history"].tobytes()


def test_point_files_hold_plain_data_states(tmp_path):
    res = run_sweep(Logistic(), VALS, out_dir=tmp_path, scheduler="synchronous", progress=False)
    again = run_sweep(Logistic(), VALS, out_dir=tmp_path, scheduler="synchronous",
                      progress=False)
    assert again.n_reused == 8 and again.n_computed == 0
    _same(res, again)
    files = sorted((tmp_path / "points").glob("*.npz"))
    assert len(files) == 8
    with np.load(files[0], allow_pickle=False) as z:
        assert "state_frame" in z.files and "state_pickle" not in z.files
        fp = json.loads(str(z["meta"]))["fingerprint"]
    assert len(fp) == 64 and {r.fingerprint for r in again.records} == {fp}


def test_planted_pickle_point_file_runs_no_code(tmp_path):
    """A point file whose state is a pickle that would write a marker file (what a planted
    file in a results folder did): not read, its point recomputed, the file and the reason
    reported."""
    ref = run_sweep(Logistic(), VALS, out_dir=tmp_path / "ref", directions="up",
                    scheduler="synchronous", progress=False)
    out = tmp_path / "s"
    run_sweep(Logistic(), VALS, out_dir=out, directions="up", scheduler="synchronous",
              progress=False)
    victim = sorted((out / "points").glob("up-00002-*.npz"))[0]
    with np.load(victim, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files if k != "state_frame"}
    marker = tmp_path / "ran"
    data["state_pickle"] = np.frombuffer(pickle.dumps(_Marker(str(marker))), dtype=np.uint8)
    with open(victim, "wb") as fh:
        np.savez(fh, **data)
    with pytest.raises(PointFileError, match="holds a pickled state"):
        PointStore(out).load(victim)
    res = run_sweep(Logistic(), VALS, out_dir=out, directions="up", scheduler="synchronous",
                    progress=False)
    assert not marker.exists()
    assert [(p.name, "holds a pickled state" in why) for p, why in res.rejected] == \
        [(victim.name, True)]
    # with continuation the chain is recomputed from the refused point on: 2 reused, 2 new
    assert (res.n_reused, res.n_computed) == (2, 2)
    _same(ref, res)
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["rejected_point_files"][0]["file"] == victim.name


def test_changed_setup_over_old_points_is_refused(tmp_path):
    """Changing what determines the points (here the caller's description, as a scenario's
    eps_contact; or the values) refuses to mix; resume=False (--fresh) recomputes."""
    setup = {"system": {"gear": {"eps_contact": 0.995}}, "sweep": {"points": 64}}
    run_sweep(Logistic(), VALS, out_dir=tmp_path, scheduler="synchronous", progress=False,
              fingerprint=setup)
    changed = {"system": {"gear": {"eps_contact": 0.99}}, "sweep": {"points": 32}}
    with pytest.raises(FingerprintError) as e:
        run_sweep(Logistic(), VALS, out_dir=tmp_path, scheduler="synchronous", progress=False,
                  fingerprint=changed)
    msg = str(e.value)
    assert "holds 8 point(s) of another sweep setup" in msg
    assert "setup.sweep.points, setup.system.gear.eps_contact" in msg and "--fresh" in msg
    with pytest.raises(FingerprintError, match="changed since they were computed: values"):
        run_sweep(Logistic(), VALS[:3] + (3.4,), out_dir=tmp_path, scheduler="synchronous",
                  progress=False, fingerprint=setup)
    fresh = run_sweep(Logistic(), VALS, out_dir=tmp_path, scheduler="synchronous",
                      progress=False, fingerprint=changed, resume=False)
    assert (fresh.n_computed, fresh.n_reused) == (8, 0)
    again = run_sweep(Logistic(), VALS, out_dir=tmp_path, scheduler="synchronous",
                      progress=False, fingerprint=changed)
    assert (again.n_computed, again.n_reused) == (0, 8)


def test_killed_worker_and_corrupted_point_file(cluster, tmp_path):
    """Fault injection: a worker killed at r = 3.3 on both branches, then a point file
    truncated; the resumed run (retry_failed) ends with every point computed, none
    duplicated, equal to an undisturbed run."""
    ref = run_sweep(Logistic(), VALS, out_dir=tmp_path / "ref", scheduler="synchronous",
                    progress=False)
    flag = tmp_path / "crash"
    flag.touch()
    point = Logistic(crash_at=3.3, flag=str(flag))
    out = tmp_path / "s"
    first = run_sweep(point, VALS, out_dir=out, scheduler=cluster.scheduler_address,
                      progress=False, task_seconds=0)
    # every point computed or recorded failed with its reason; nothing duplicated
    assert first.complete and len(first.records) == 8
    assert len({_key(r) for r in first.records}) == 8
    failed = {(r.branch, r.value): r.error for r in first.records if not r.ok}
    # the two points that killed their worker; a task that waited on a dying worker may be
    # recorded the same way (dask does not say which one killed it), never silently lost
    assert {("down", 3.3), ("up", 3.3)} <= set(failed), failed
    assert all(e.startswith("KilledWorker") for e in failed.values()), failed
    # points before the first failure of their chain equal the undisturbed run
    refs = {_key(r): r for r in ref.records}
    lead = {}
    for b in ("up", "down"):
        recs = first.branch(b)
        n = next(i for i, r in enumerate(recs) if not r.ok)
        lead[b] = n
        for r in recs[:n]:
            assert r.points.tobytes() == refs[_key(r)].points.tobytes()
    assert lead["up"] >= 1 or lead["down"] >= 1
    assert len(list((out / "points").glob("*.npz"))) == 8
    # damage one stored point (the first of the down branch) and stop crashing
    flag.unlink()
    victim = sorted((out / "points").glob("down-00000-*.npz"))[0]
    victim.write_bytes(victim.read_bytes()[:100])
    res = run_sweep(point, VALS, out_dir=out, scheduler=cluster.scheduler_address,
                    progress=False, retry_failed=True, task_seconds=0)
    assert [(p.name, "does not parse" in why) for p, why in res.rejected] == [(victim.name, True)]
    assert res.complete and res.n_failed == 0 and len(res.records) == 8
    # up: its points before the first failure reused, the rest recomputed (continuation);
    # down: all 4 (its first point file is damaged)
    assert (res.n_reused, res.n_computed) == (lead["up"], 8 - lead["up"])
    assert len({_key(r) for r in res.records}) == 8
    assert len(list((out / "points").glob("*.npz"))) == 8
    assert not list((out / "points").glob(".tmp-*"))
    _same(ref, res)
