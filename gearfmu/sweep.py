"""Parameter sweeps with continuation on dask.distributed, building bifurcation diagrams.

A sweep varies one parameter over ``values`` and calls a user *point function* at each value::

    point(value, state_in) -> (result: dict, state_out)

``result["points"]`` (an (N, d) array of Poincare points, optional) is classified with
:func:`gearfmu.response.classify` and drawn in the bifurcation diagram; other entries are
kept (scalars in the table, arrays in the point file). The function must be pickleable (a
module-level function or a small callable object such as :class:`GearPair5Point`); a
co-simulated system provides the same signature.

Design
------
**Continuation.** With ``continuation=True`` each point starts from the final state of the
previous point of its branch, so a branch is a sequential chain: ``"up"`` runs the values in
ascending order, ``"down"`` in descending order (hysteresis shows as different branches).
With ``continuation=False`` every point starts from ``initial_state``; the points are
independent and form one branch, ``"independent"``.

**Parallelism.** Chains cannot be split without losing continuation, so the parallelism is
*across* chains: the up and down branches of a sweep run concurrently, and
:func:`run_sweeps` runs the branches of several sweeps (other parameter sets, or sub-ranges
of one range each with its own initial state) concurrently on one cluster. Each chain keeps
exactly one task in flight: a task runs the next few points of its chain (as many as take
about ``task_seconds``, 1 s by default, by the chain's mean time per point; the first point
runs alone to be timed) and returns them all; the client submits the next task from the last
state and then writes the points to disk. Per point this costs a scheduler round trip divided by the
points per task (tens of milliseconds per task on a 2-core machine, where the client and the
scheduler share the cores with the workers), and recovery stays exact: a failure, an
interruption or a dead worker never invalidates queued work, an interruption loses at most
one task per chain, and a task lost with its worker is rerun one point per task so that the
point that killed it is the one recorded as failed. Independent points (no continuation) are
submitted all at once, one per task.

**Failures.** An exception in the point function is recorded (status ``"failed"``, the
exception type, message and traceback) and the branch goes on from the last good state
(``on_failure="last_good"``) or from ``initial_state`` (``"initial"``). A worker that dies
(e.g. a crashing FMU) is recorded the same way (``KilledWorker``; the scheduler may first
retry the point on another worker, up to its ``allowed-failures`` setting).

**Resume.** Every finished point (ok or failed) is written atomically to
``out_dir/points/<branch>-<index>-<value>.npz`` by the client (temporary file, then
``os.replace``), with its state. A rerun with ``resume=True`` reuses the longest stored prefix
of each branch (the chain restarts from the stored state of its last point) and computes only
the rest; ``KeyboardInterrupt`` (Ctrl-C in the client, or raised by the point function, which
is caught on the worker and re-raised in the client) stops the sweep after writing the tables
of what is done.

**Outputs** (per sweep, in ``out_dir``): ``sweep.csv`` (one row per point: value, branch,
index, status, classification, period, n_distinct, ... and the point's scalar results),
``poincare.csv`` (every Poincare point: value, branch, index, k, x0..), ``bifurcation.png``
and ``sweep.json`` (the sweep's settings).

**Schedulers.** ``scheduler=None`` starts (and afterwards closes) a
``LocalCluster(n_workers=2, threads_per_worker=1, processes=True)`` (the 2-core machines
this runs on; the kernels hold the GIL, so parallel points need processes, one thread each); a string
is a scheduler address, a :class:`distributed.Client` is used as is (and left open);
``"synchronous"`` runs in the calling process without dask (debugging; the reference
behaviour the tests compare against). The local cluster's diagnostics server listens on a
free port (``cluster_options={"dashboard_address": ":8787"}`` fixes it). Its workers are
spawned processes, so a script that starts one needs the usual
``if __name__ == "__main__":`` guard, and the point function must be importable by the
workers or pickleable by value (cloudpickle).
"""
from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import pickle
import sys
import tempfile
import time
import traceback
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .errors import GearfmuError, ParameterError
from .response import classify

__all__ = ["run_sweep", "run_sweeps", "Sweep", "SweepResult", "PointRecord", "SweepSpec",
           "GearPair5Point", "PointStore", "SweepError", "DIRECTIONS", "sweep_values"]

#: the branch names
DIRECTIONS = ("up", "down")
INDEPENDENT = "independent"
_POINTS_DIR = "points"


class SweepError(GearfmuError):
    """A sweep could not be set up or its store is unusable."""


# ------------------------------------------------------------------------------------------
# configuration
# ------------------------------------------------------------------------------------------
def sweep_values(values=None, *, start=None, stop=None, num=None) -> tuple[float, ...]:
    """The swept values: explicit ``values``, or ``num`` evenly spaced from ``start`` to
    ``stop`` inclusive (``numpy.linspace``).

    Raises
    ------
    ParameterError
        Both or neither forms given, non-finite values, ``num < 1``.
    """
    explicit = values is not None
    ranged = any(v is not None for v in (start, stop, num))
    if explicit == ranged:
        raise ParameterError("values", values, "either 'values' or 'start', 'stop', 'num'")
    if explicit:
        try:
            vals = tuple(float(v) for v in np.atleast_1d(np.asarray(values, dtype=float)))
        except (TypeError, ValueError):
            raise ParameterError("values", values, "a list of numbers") from None
    else:
        if start is None or stop is None or num is None:
            raise ParameterError("start/stop/num", (start, stop, num), "all three given")
        if not (isinstance(num, (int, np.integer)) and not isinstance(num, bool) and num >= 1):
            raise ParameterError("num", num, "integer >= 1")
        vals = tuple(float(v) for v in np.linspace(float(start), float(stop), int(num)))
    if not vals or not all(math.isfinite(v) for v in vals):
        raise ParameterError("values", vals, "at least one finite value")
    return vals


def _directions(directions) -> tuple[str, ...]:
    if isinstance(directions, str):
        directions = DIRECTIONS if directions == "both" else (directions,)
    d = tuple(directions)
    if not d or any(x not in DIRECTIONS for x in d) or len(set(d)) != len(d):
        raise ParameterError("directions", directions, "'up', 'down', 'both' or a tuple of 'up'/'down'")
    return d


@dataclass(frozen=True)
class SweepSpec:
    """The ``[sweep]`` section of a scenario, validated.

    Keys: ``parameter`` (str), either ``values`` (list of numbers) or ``start``, ``stop``,
    ``num`` (inclusive linspace), ``direction`` (``"up"``, ``"down"`` or ``"both"``, default
    ``"both"``), ``continuation`` (bool, default true).
    """

    parameter: str
    values: tuple
    directions: tuple = DIRECTIONS
    continuation: bool = True

    KEYS = ("parameter", "values", "start", "stop", "num", "direction", "continuation")

    @classmethod
    def from_mapping(cls, section: Mapping) -> "SweepSpec":
        """Parse a mapping (e.g. the TOML table); raises
        :class:`~gearfmu.errors.ParameterError` naming the key."""
        unknown = sorted(set(section) - set(cls.KEYS))
        if unknown:
            raise ParameterError("sweep", unknown, f"keys among {', '.join(cls.KEYS)}")
        par = section.get("parameter")
        if not isinstance(par, str) or not par:
            raise ParameterError("sweep.parameter", par, "a parameter name")
        vals = sweep_values(section.get("values"), start=section.get("start"), stop=section.get("stop"),
                            num=section.get("num"))
        direction = section.get("direction", "both")
        if direction not in ("up", "down", "both"):
            raise ParameterError("sweep.direction", direction, "'up', 'down' or 'both'")
        cont = section.get("continuation", True)
        if not isinstance(cont, bool):
            raise ParameterError("sweep.continuation", cont, "true or false")
        return cls(par, vals, _directions(direction), cont)


@dataclass(frozen=True)
class Sweep:
    """One sweep: what :func:`run_sweeps` runs (see :func:`run_sweep` for the fields)."""

    point: Callable
    values: tuple
    out_dir: Path
    initial_state: Any = None
    directions: tuple = DIRECTIONS
    continuation: bool = True
    on_failure: str = "last_good"
    parameter: str = "value"
    classify_options: dict = field(default_factory=dict)
    coordinate: int = 0
    name: str = ""
    coordinate_label: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "values", sweep_values(self.values))
        object.__setattr__(self, "directions", _directions(self.directions))
        object.__setattr__(self, "out_dir", Path(self.out_dir))
        if not callable(self.point):
            raise ParameterError("point", self.point, "a callable point(value, state_in) -> (dict, state)")
        if self.on_failure not in ("last_good", "initial"):
            raise ParameterError("on_failure", self.on_failure, "'last_good' or 'initial'")
        if not self.name:
            object.__setattr__(self, "name", self.out_dir.name or "sweep")

    def branches(self) -> dict[str, list[tuple[int, float]]]:
        """Branch name -> [(index, value), ...] in the order the chain runs."""
        asc = sorted(self.values)
        if not self.continuation:
            return {INDEPENDENT: list(enumerate(asc))}
        out = {}
        for d in self.directions:
            seq = asc if d == "up" else asc[::-1]
            out[d] = list(enumerate(seq))
        return out


# ------------------------------------------------------------------------------------------
# records and the on-disk store
# ------------------------------------------------------------------------------------------
@dataclass
class PointRecord:
    """One finished sweep point.

    Attributes
    ----------
    branch : str
        ``"up"``, ``"down"`` or ``"independent"``.
    index : int
        Position in its branch's chain.
    value : float
        Parameter value.
    status : str
        ``"ok"`` or ``"failed"``.
    error : str
        ``"Type: message"`` of a failure ("" if ok).
    classification : dict or None
        :meth:`gearfmu.response.Classification.as_dict` of the points, if any.
    points : ndarray or None
        Poincare points (N, d).
    result : dict
        The point function's other results (scalars and arrays).
    state : object
        State handed to the next point of the chain (for a failure: the fallback state).
    elapsed : float
        Wall time of the point function [s].
    reused : bool
        Loaded from the store instead of computed in this run.
    traceback : str
        Traceback of a failure.
    """

    branch: str
    index: int
    value: float
    status: str
    error: str = ""
    classification: dict | None = None
    points: np.ndarray | None = None
    result: dict = field(default_factory=dict)
    state: Any = None
    elapsed: float = 0.0
    reused: bool = False
    traceback: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def label(self) -> str:
        """Classification label (``"period-2"``, ``"chaotic"``, ...), ``"failed"`` or ``""``."""
        if not self.ok:
            return "failed"
        return self.classification["label"] if self.classification else ""


def _value_tag(value: float) -> str:
    return repr(float(value)).replace("/", "_")


def _json_scalar(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else repr(f)
    if v is None or isinstance(v, str):
        return v
    return None


class PointStore:
    """One ``.npz`` file per finished point under ``<out_dir>/points``, keyed by branch,
    index and value, written atomically (temporary file in the same directory, then
    :func:`os.replace`). States that are not numeric arrays are stored pickled; the store is
    meant to be read back only by the process family that wrote it."""

    def __init__(self, out_dir):
        self.root = Path(out_dir)
        self.dir = self.root / _POINTS_DIR

    def path(self, branch: str, index: int, value: float) -> Path:
        return self.dir / f"{branch}-{index:05d}-{_value_tag(value)}.npz"

    def save(self, rec: PointRecord) -> Path:
        self.dir.mkdir(parents=True, exist_ok=True)
        scalars, arrays = {}, {}
        for k, v in rec.result.items():
            s = _json_scalar(v)
            if s is not None or v is None:
                scalars[k] = s
            elif isinstance(v, np.ndarray) and v.dtype != object:
                arrays["result__" + k] = v
            else:
                try:
                    json.dumps(v)
                    scalars[k] = v
                except (TypeError, ValueError):
                    scalars[k] = repr(v)
        meta = {"branch": rec.branch, "index": rec.index, "value": float(rec.value), "status": rec.status,
                "error": rec.error, "traceback": rec.traceback, "classification": rec.classification,
                "result": scalars, "elapsed": rec.elapsed}
        data = {"meta": np.array(json.dumps(meta, default=_json_scalar))}
        if rec.points is not None:
            data["points"] = np.asarray(rec.points, dtype=float)
        st = rec.state
        if isinstance(st, np.ndarray) and st.dtype.kind in "fiub":
            data["state"] = st
        elif st is not None:
            data["state_pickle"] = np.frombuffer(pickle.dumps(st), dtype=np.uint8)
        data.update(arrays)
        final = self.path(rec.branch, rec.index, rec.value)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=self.dir)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, final)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        return final

    def load(self, path: Path) -> PointRecord:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            points = z["points"] if "points" in z.files else None
            if "state" in z.files:
                state = z["state"]
            elif "state_pickle" in z.files:
                state = pickle.loads(z["state_pickle"].tobytes())
            else:
                state = None
            result = dict(meta.get("result", {}))
            for k in z.files:
                if k.startswith("result__"):
                    result[k[len("result__"):]] = z[k]
        return PointRecord(meta["branch"], int(meta["index"]), float(meta["value"]), meta["status"],
                           meta.get("error", ""), meta.get("classification"), points, result, state,
                           float(meta.get("elapsed", 0.0)), True, meta.get("traceback", ""))

    def load_all(self) -> dict[tuple[str, int, float], PointRecord]:
        """Every readable point file, by (branch, index, value); unreadable files are skipped
        with a warning (a crash can leave at most a temporary file, which is ignored)."""
        out = {}
        if not self.dir.is_dir():
            return out
        for p in sorted(self.dir.glob("*.npz")):
            if p.name.startswith(".tmp-"):
                continue
            try:
                rec = self.load(p)
            except Exception as exc:  # noqa: BLE001 - a damaged file means "not done"
                logging.getLogger(__name__).warning("ignoring unreadable point file %s: %s", p, exc)
                continue
            out[(rec.branch, rec.index, rec.value)] = rec
        return out

    def clear(self) -> None:
        if self.dir.is_dir():
            for p in self.dir.glob("*.npz"):
                p.unlink()


# ------------------------------------------------------------------------------------------
# the task run on a worker
# ------------------------------------------------------------------------------------------
def _execute(point, value, state_in, fallback, classify_options) -> dict:
    """Run one point; never raises (KeyboardInterrupt is returned as "interrupted")."""
    t0 = time.perf_counter()
    try:
        out = point(value, state_in)
    except KeyboardInterrupt as exc:
        return {"status": "interrupted", "error": f"KeyboardInterrupt: {exc}", "state": fallback,
                "elapsed": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - any failure of a point is recorded, not fatal
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(), "state": fallback, "elapsed": time.perf_counter() - t0}
    elapsed = time.perf_counter() - t0
    if not (isinstance(out, tuple) and len(out) == 2 and isinstance(out[0], Mapping)):
        return {"status": "failed", "error": "TypeError: the point function must return (dict, state_out)",
                "state": fallback, "elapsed": elapsed}
    result, state_out = dict(out[0]), out[1]
    points = result.pop("points", None)
    cls = None
    if points is not None:
        points = np.asarray(points, dtype=float)
        points = points[:, None] if points.ndim == 1 else points
        try:
            cls = classify(points, **classify_options).as_dict()
        except Exception as exc:  # noqa: BLE001 - keep the point, say why it is unclassified
            result["classify_error"] = f"{type(exc).__name__}: {exc}"
    return {"status": "ok", "error": "", "result": result, "points": points, "classification": cls,
            "state": state_out, "elapsed": elapsed}


def _execute_chain(point, tasks, state_in, initial_state, on_failure, classify_options) -> list:
    """Run consecutive points ``tasks = [(index, value), ...]`` of one branch in this task,
    each continuing from the previous one (after a failure from the last good state or the
    initial state, as the client would do); stops after an "interrupted" point. Returns
    ``[(index, value, outcome), ...]``."""
    out = []
    state = state_in
    for i, v in tasks:
        fb = state if on_failure == "last_good" else initial_state
        o = _execute(point, v, state, fb, classify_options)
        out.append((i, v, o))
        if o["status"] == "interrupted":
            break
        state = o["state"]
    return out


# ------------------------------------------------------------------------------------------
# executors: dask or in-process
# ------------------------------------------------------------------------------------------
class _Deferred:
    """A future of the in-process executor: runs when its result is first asked for, so the
    client loop persists each point before the next one runs."""

    def __init__(self, fn, args):
        self._fn, self._args, self._done = fn, args, False
        self._value = self._exc = None

    def result(self):
        if not self._done:
            self._done = True
            try:
                self._value = self._fn(*self._args)
            except BaseException as exc:  # noqa: BLE001 - delivered like a future's exception
                self._exc = exc
        if self._exc is not None:
            raise self._exc
        return self._value

    def cancel(self):
        pass


class _SyncQueue:
    def __init__(self):
        self._items = []

    def add(self, f):
        self._items.append(f)

    def __iter__(self):
        while self._items:
            yield self._items.pop(0)


class _SyncExecutor:
    n_workers = 1

    def submit(self, fn, *args, key=None):
        return _Deferred(fn, args)

    def as_completed(self):
        return _SyncQueue()

    def close(self):
        pass


class _DaskExecutor:
    def __init__(self, scheduler, cluster_options):
        from distributed import Client, LocalCluster

        self._cluster = None
        self._own_client = True
        if scheduler is None:
            opts = {"n_workers": 2, "threads_per_worker": 1, "processes": True,
                    "dashboard_address": ":0", "silence_logs": logging.WARNING}
            opts.update(cluster_options or {})
            self._cluster = LocalCluster(**opts)
            self.client = Client(self._cluster)
        elif isinstance(scheduler, Client):
            self.client = scheduler
            self._own_client = False
        elif isinstance(scheduler, str):
            self.client = Client(scheduler)
        elif hasattr(scheduler, "scheduler_address"):
            self.client = Client(scheduler)
        else:
            raise ParameterError("scheduler", scheduler, "None, 'synchronous', an address, a Client or a cluster")

    def submit(self, fn, *args, key=None):
        return self.client.submit(fn, *args, key=key, pure=False)

    def as_completed(self):
        from distributed import as_completed

        return as_completed()

    def close(self):
        if self._own_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _executor(scheduler, cluster_options):
    if isinstance(scheduler, str) and scheduler == "synchronous":
        return _SyncExecutor()
    return _DaskExecutor(scheduler, cluster_options)


# ------------------------------------------------------------------------------------------
# planning and running
# ------------------------------------------------------------------------------------------
class _Plan:
    """Per sweep: stored points, the chains still to run, the records gathered."""

    def __init__(self, sweep: Sweep, resume: bool, retry_failed: bool):
        self.sweep = sweep
        self.store = PointStore(sweep.out_dir)
        sweep.out_dir.mkdir(parents=True, exist_ok=True)
        if not resume:
            self.store.clear()
        stored = self.store.load_all() if resume else {}
        self.branches = sweep.branches()
        self.records: dict[tuple[str, int], PointRecord] = {}
        self.pending: dict[str, list[tuple[int, float]]] = {}
        self.busy: dict[str, list[float]] = {}   # per branch: (sum of point times, count)
        self.solo: set[str] = set()              # branches back to one point per task
        self.state: dict[str, Any] = {}
        self.n_reused = 0
        for name, chain in self.branches.items():
            state = sweep.initial_state
            todo = []
            for k, (i, v) in enumerate(chain):
                rec = stored.get((name, i, v))
                usable = rec is not None and not (retry_failed and not rec.ok)
                if usable and (not sweep.continuation or not todo):
                    self.records[(name, i)] = rec
                    self.n_reused += 1
                    state = rec.state
                else:
                    # with continuation, everything after the first missing point is redone
                    todo.append((i, v))
            self.pending[name] = todo
            self.state[name] = state
        self.n_todo = sum(len(t) for t in self.pending.values())

    def _fallback(self, branch):
        return self.state[branch] if self.sweep.on_failure == "last_good" else self.sweep.initial_state

    def segment(self, branch: str, task_seconds: float) -> int:
        """How many points of `branch` the next task runs: one until a point has been timed,
        then as many as fit in `task_seconds` by the branch's mean time per point."""
        todo = len(self.pending[branch])
        tot, cnt = self.busy.get(branch, (0.0, 0))
        if branch in self.solo or cnt == 0 or task_seconds <= 0:
            return min(1, todo)
        per = tot / cnt
        return max(1, min(todo, int(task_seconds / per) if per > 0 else todo))

    def first_tasks(self, task_seconds: float = 0.0):
        """(branch, [(index, value), ...], state_in, fallback) to submit now."""
        out = []
        for name, todo in self.pending.items():
            if not todo:
                continue
            if self.sweep.continuation:
                out.append(self.next_task(name, task_seconds))
            else:
                while todo:
                    i, v = todo.pop(0)
                    s0 = self.sweep.initial_state
                    out.append((name, [(i, v)], s0, s0))
        return out

    def finish(self, branch, index, value, outcome, save: bool = True) -> PointRecord:
        """Record a finished point (and write it to the store unless ``save`` is False: the
        caller then saves it, e.g. after submitting the chain's next task)."""
        rec = PointRecord(branch, index, value, outcome["status"], outcome.get("error", ""),
                          outcome.get("classification"), outcome.get("points"), outcome.get("result", {}),
                          outcome.get("state"), float(outcome.get("elapsed", 0.0)), False,
                          outcome.get("traceback", ""))
        if save:
            self.store.save(rec)
        self.records[(branch, index)] = rec
        if self.sweep.continuation:
            self.state[branch] = rec.state
        if rec.ok and rec.elapsed > 0:   # a failed point's time says little of the next ones
            tot, cnt = self.busy.get(branch, (0.0, 0))
            self.busy[branch] = (tot + rec.elapsed, cnt + 1)
        return rec

    def next_task(self, branch, task_seconds: float = 0.0):
        todo = self.pending[branch]
        if not (self.sweep.continuation and todo):
            return None
        n = self.segment(branch, task_seconds)
        tasks, self.pending[branch] = todo[:n], todo[n:]
        return (branch, tasks, self.state[branch], self._fallback(branch))

    def give_back(self, branch, tasks) -> None:
        """Return the points of a lost multi-point task to the front of its chain; the
        branch then runs one point per task (so that the point that killed a worker is the
        one recorded as failed)."""
        self.pending[branch] = list(tasks) + self.pending[branch]
        self.solo.add(branch)

    @property
    def n_total(self) -> int:
        return sum(len(chain) for chain in self.branches.values())

    @property
    def n_done(self) -> int:
        return len(self.records)

    def ordered(self) -> list[PointRecord]:
        out = []
        for name, chain in self.branches.items():
            out.extend(self.records[(name, i)] for i, _ in chain if (name, i) in self.records)
        return out


@dataclass
class SweepResult:
    """Outcome of one sweep.

    Attributes
    ----------
    out_dir : Path
    parameter : str
    records : list of PointRecord
        Finished points, by branch, in chain order.
    n_computed, n_reused : int
        Points computed in this run / loaded from the store.
    complete : bool
        Every point of every branch is finished.
    table_path, points_path, figure_path : Path or None
        ``sweep.csv``, ``poincare.csv``, ``bifurcation.png``.
    """

    out_dir: Path
    parameter: str
    records: list
    n_computed: int
    n_reused: int
    complete: bool
    table_path: Path | None = None
    points_path: Path | None = None
    figure_path: Path | None = None

    @property
    def n_failed(self) -> int:
        return sum(not r.ok for r in self.records)

    def branch(self, name: str) -> list[PointRecord]:
        """Records of one branch in chain order."""
        return [r for r in self.records if r.branch == name]

    def labels(self, name: str) -> dict[float, str]:
        """value -> classification label along a branch."""
        return {r.value: r.label for r in self.branch(name)}

    def table(self) -> list[dict]:
        """Rows of ``sweep.csv`` as dicts."""
        return _rows(self.records, self.parameter)


def _rows(records, parameter):
    keys = sorted({k for r in records for k, v in r.result.items() if not isinstance(v, np.ndarray)})
    rows = []
    # every row gets every key (DictWriter needs one header)
    for r in records:
        c = r.classification or {}
        row = {parameter: r.value, "branch": r.branch, "index": r.index, "status": r.status,
               "classification": r.label, "kind": c.get("kind", ""), "period": c.get("period", ""),
               "n_distinct": c.get("n_distinct", ""), "n_points": c.get("n_points", ""),
               "stretch": c.get("stretch", ""), "lyapunov": c.get("lyapunov", ""),
               "dimension": c.get("dimension", ""), "elapsed_s": round(r.elapsed, 6),
               "reused": r.reused, "error": r.error}
        for k in keys:                       # the point's own scalars; never shadow a column
            row[k if k not in row else f"result_{k}"] = r.result.get(k, "")
        rows.append({k: ("" if v is None else v) for k, v in row.items()})
    return rows


def _write_csv(path: Path, rows: list[dict], header: list[str]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=header, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    tmp = path.with_name(f".tmp-{path.name}")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, path)


def _write_outputs(plan: _Plan, n_computed: int, complete: bool) -> SweepResult:
    sw = plan.sweep
    recs = plan.ordered()
    out = sw.out_dir
    rows = _rows(recs, sw.parameter)
    header = list(rows[0].keys()) if rows else [sw.parameter, "branch", "index", "status", "classification"]
    table = out / "sweep.csv"
    _write_csv(table, rows, header)
    dmax = max((r.points.shape[1] for r in recs if r.points is not None and r.points.ndim == 2), default=0)
    # one line per Poincare point, written directly (repr: shortest round-trip floats); the
    # csv module's per-row dicts made this the slowest table of the serial tail
    lines = [",".join([sw.parameter, "branch", "index", "k"] + [f"x{j}" for j in range(dmax)])]
    for r in recs:
        if r.points is None:
            continue
        head = f"{r.value!r},{r.branch},{r.index},"
        for k, p in enumerate(np.atleast_2d(r.points).tolist()):
            cells = [repr(x) for x in p] + [""] * (dmax - len(p))
            lines.append(head + str(k) + ("," + ",".join(cells) if dmax else ""))
    ppath = out / "poincare.csv"
    tmp = ppath.with_name(f".tmp-{ppath.name}")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, ppath)
    fig_path = out / "bifurcation.png"
    try:
        from .response import plot_bifurcation

        branches, failed = {}, {}
        for name in plan.branches:
            br = [r for r in recs if r.branch == name]
            branches[name] = ([r.value for r in br], [r.points if r.ok else None for r in br])
            failed[name] = [r.value for r in br if not r.ok]
        coord = sw.coordinate if dmax == 0 or sw.coordinate < dmax else 0
        plot_bifurcation(branches, coord=coord, path=fig_path, xlabel=sw.parameter,
                         ylabel=sw.coordinate_label, failed=failed)
    except Exception as exc:  # noqa: BLE001 - a plotting problem must not lose the sweep
        logging.getLogger(__name__).warning("bifurcation diagram not written: %s", exc)
        fig_path = None
    manifest = {"parameter": sw.parameter, "values": list(sw.values), "directions": list(sw.directions),
                "continuation": sw.continuation, "on_failure": sw.on_failure,
                "classify_options": {k: _json_scalar(v) for k, v in sw.classify_options.items()},
                "complete": complete, "n_points": len(recs), "n_failed": sum(not r.ok for r in recs)}
    (out / "sweep.json").write_text(json.dumps(manifest, indent=2))
    return SweepResult(out, sw.parameter, recs, n_computed, plan.n_reused, complete, table, ppath, fig_path)


def run_sweeps(sweeps: Sequence[Sweep], *, scheduler=None, resume: bool = True, retry_failed: bool = False,
               progress: bool = True, cluster_options: Mapping | None = None,
               task_seconds: float = 1.0) -> list[SweepResult]:
    """Run several sweeps concurrently on one scheduler (their branches are the parallel
    chains; see the module docstring).

    Parameters
    ----------
    sweeps : sequence of Sweep
        Each with its own ``out_dir`` (distinct).
    scheduler : None, "synchronous", str, distributed.Client or cluster
        None: a local cluster of 2 worker processes, closed afterwards.
    resume : bool
        Reuse stored points (False: clear the store first).
    retry_failed : bool
        Recompute stored failed points (and, with continuation, their successors).
    progress : bool
        Show a tqdm progress bar over completed points (stderr).
    cluster_options : mapping, optional
        Extra ``LocalCluster`` keywords when ``scheduler`` is None.
    task_seconds : float
        With continuation, one task runs as many consecutive points of a branch as take
        about this long (by the branch's mean time per point so far; the first point of a
        branch runs alone to be timed). Fewer, longer tasks cost less scheduling (tens of
        milliseconds per task on a 2-core machine); the price is that an interruption
        loses at most one task's points per branch. 0: one point per task.

    Returns
    -------
    list of SweepResult
        In the order of ``sweeps``.

    Raises
    ------
    KeyboardInterrupt
        Interrupted (in the client or by a point function); finished points are on disk and
        the tables cover them.
    """
    from tqdm.auto import tqdm

    sweeps = list(sweeps)
    dirs = [Path(s.out_dir).resolve() for s in sweeps]
    if len(set(dirs)) != len(dirs):
        raise SweepError("each sweep needs its own out_dir")
    plans = [_Plan(s, resume, retry_failed) for s in sweeps]
    computed = [0] * len(plans)
    total = sum(p.n_todo for p in plans)
    interrupted = False
    ex = _executor(scheduler, cluster_options) if total else None
    bar = tqdm(total=total, desc="sweep", unit="pt", disable=not progress, file=sys.stderr)
    inflight = {}
    try:
        if total:
            ac = ex.as_completed()

            def submit(j, task):
                branch, tasks, s_in, fb = task
                sw = plans[j].sweep
                key = (f"sweep-{sw.name}-{branch}-{tasks[0][0]:05d}-{len(tasks)}-"
                       f"{uuid.uuid4().hex[:8]}")
                f = ex.submit(_execute_chain, sw.point, tasks, s_in, sw.initial_state,
                              sw.on_failure, dict(sw.classify_options), key=key)
                inflight[f] = (j, branch, tasks, fb)
                ac.add(f)

            for j, plan in enumerate(plans):
                for task in plan.first_tasks(task_seconds):
                    submit(j, task)
            n_failed = 0
            for fut in ac:
                j, branch, tasks, fb = inflight.pop(fut)
                try:
                    outcomes = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the point failed
                    if len(tasks) > 1:     # which one? run them again one per task
                        plans[j].give_back(branch, tasks)
                        submit(j, plans[j].next_task(branch, task_seconds))
                        continue
                    i, v = tasks[0]
                    outcomes = [(i, v, {"status": "failed",
                                        "error": f"{type(exc).__name__}: {exc}", "state": fb})]
                recs = []
                try:
                    for i, v, outcome in outcomes:
                        if outcome["status"] == "interrupted":
                            raise KeyboardInterrupt(f"point {branch}[{i}] = {v!r}: "
                                                    f"{outcome.get('error', '')}")
                        recs.append(plans[j].finish(branch, i, v, outcome, save=False))
                    # the chain goes on while the client writes the points
                    nxt = plans[j].next_task(branch, task_seconds)
                    if nxt is not None:
                        submit(j, nxt)
                finally:
                    for rec in recs:
                        plans[j].store.save(rec)
                        computed[j] += 1
                        n_failed += not rec.ok
                        bar.update(1)
                if n_failed:
                    bar.set_postfix(failed=n_failed, refresh=False)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        bar.close()
        for f in list(inflight):
            try:
                f.cancel()
            except Exception:  # noqa: BLE001 - best effort while shutting down
                pass
        if ex is not None:
            ex.close()
        results = []
        for j, plan in enumerate(plans):
            complete = (not interrupted) and plan.n_done == plan.n_total
            results.append(_write_outputs(plan, computed[j], complete))
    return results


def run_sweep(point: Callable, values, *, out_dir, directions=DIRECTIONS, initial_state=None,
              continuation: bool = True, on_failure: str = "last_good", parameter: str = "value",
              classify_options: Mapping | None = None, coordinate: int = 0,
              coordinate_label: str | None = None, scheduler=None,
              resume: bool = True, retry_failed: bool = False, progress: bool = True,
              cluster_options: Mapping | None = None, task_seconds: float = 1.0) -> SweepResult:
    """Sweep a parameter with continuation and build its bifurcation diagram.

    Parameters
    ----------
    point : callable
        ``point(value, state_in) -> (result dict, state_out)``, pickleable. ``state_in`` is
        ``initial_state`` for the first point of a branch (and every point without
        continuation). ``result["points"]``: Poincare points (N, d), optional.
    values : sequence of float
        Parameter values (see :func:`sweep_values`); run ascending on ``"up"``, descending on
        ``"down"``.
    out_dir : path-like
        Output directory (store, tables, diagram).
    directions : "up", "down", "both" or tuple
        Branches to run (ignored without continuation).
    initial_state : object
        Start state of each branch (None lets the point function choose, e.g. a static state).
    continuation : bool
        Start each point from the previous point's final state.
    on_failure : {"last_good", "initial"}
        State the branch continues from after a failed point.
    parameter : str
        Name of the parameter (table header, axis label).
    classify_options : mapping, optional
        Keywords of :func:`gearfmu.response.classify`.
    coordinate : int
        Column of the Poincare points drawn in the diagram.
    coordinate_label : str, optional
        Its axis label.
    scheduler : None, "synchronous", str, distributed.Client or cluster
        See :func:`run_sweeps`.
    resume, retry_failed, progress, cluster_options, task_seconds :
        See :func:`run_sweeps`.

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> def logistic(r, x):
    ...     x = 0.5 if x is None else x
    ...     pts = []
    ...     for k in range(600):
    ...         x = r * x * (1 - x)
    ...         if k >= 400:
    ...             pts.append(x)
    ...     return {"points": pts}, x
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as out:
    ...     res = run_sweep(logistic, [2.9, 3.2, 3.5], out_dir=out, directions="up",
    ...                     scheduler="synchronous", progress=False)
    >>> [r.label for r in res.branch("up")]
    ['period-1', 'period-2', 'period-4']
    """
    sw = Sweep(point, values, Path(out_dir), initial_state, directions, continuation, on_failure,
               parameter, dict(classify_options or {}), coordinate,
               coordinate_label=coordinate_label)
    return run_sweeps([sw], scheduler=scheduler, resume=resume, retry_failed=retry_failed,
                      progress=progress, cluster_options=cluster_options,
                      task_seconds=task_seconds)[0]


# ------------------------------------------------------------------------------------------
# the first user: the direct five-DOF model
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GearPair5Point:
    """Point function for sweeps of the direct five-DOF gear pair (eq. 18): stroboscopic
    Poincare points at the mesh period.

    Parameters
    ----------
    parameter : str
        ``"Omega1"`` (normalised speed omega1/omega0), ``"omega1"`` [rad/s], ``"M10"`` or its
        alias ``"M20"`` (normalised torque, ``GearPairParams.with_normalised_torque``: M10 = M20
        at alpha = 0, as :class:`gearfmu.analysis.ParameterFamily` names it), or any float
        field of :class:`~gearfmu.params.GearPairParams` (SI).
    params : GearPairParams, optional
        Base parameters (default: nominal).
    Omega1 : float
        Normalised speed when the speed is not the swept parameter.
    n_points : int
        Section points kept per value.
    transient : int
        Mesh periods simulated and discarded first.
    rtol, atol : float
        Integrator tolerances (normalised units).

    Notes
    -----
    ``state_in`` None starts from the static state at the point's speed. ``result``:
    ``points`` (the section in kernel units: lengths / Cr, rates / (Cr omega0)),
    ``Omega1``, ``max_eccentricity1``/``2`` (largest |(u, v)|/Cr at the section),
    ``mesh_period`` and ``section_period`` [s] (:func:`gearfmu.response.forcing_period`:
    the mesh period unless unbalance or torque harmonics are on); ``state_out``: the SI state
    at the last section point, a multiple of the forcing period, so the next point starts in
    the same forcing phase at t = 0.
    """

    parameter: str = "Omega1"
    params: Any = None
    Omega1: float = 0.05
    n_points: int = 100
    transient: int = 300
    rtol: float = 1e-9
    atol: float = 1e-9

    def __post_init__(self):
        import dataclasses

        from .params import GearPairParams

        floats = {f.name for f in dataclasses.fields(GearPairParams) if f.type in ("float", float)}
        if self.parameter not in ("Omega1", "omega1", "M10", "M20") and self.parameter not in floats:
            raise ParameterError("parameter", self.parameter,
                                 "'Omega1', 'omega1', 'M10', 'M20' or a float GearPairParams field: "
                                 + ", ".join(sorted(floats)))
        if self.parameter not in ("Omega1", "omega1") and not self.Omega1 > 0:
            raise ParameterError("Omega1", self.Omega1, "> 0 (the fixed speed)")

    def setup(self, value: float):
        """(params, omega1 [rad/s]) at ``value``."""
        from .params import GearPairParams

        P = self.params if self.params is not None else GearPairParams()
        Om = self.Omega1
        if self.parameter == "Omega1":
            Om = value
        elif self.parameter == "omega1":
            Om = value / P.omega0
        elif self.parameter in ("M10", "M20"):
            P = P.with_normalised_torque(value)
        else:
            P = P.replace(**{self.parameter: value})
        return P, Om * P.omega0

    def __call__(self, value, state_in):
        from .models import GearPair5
        from .response import forcing_period, kernel_points, stroboscopic_section

        P, omega1 = self.setup(float(value))
        model = GearPair5(P, omega1=omega1, rtol=self.rtol, atol=self.atol)
        x0 = model.static_state() if state_in is None else np.asarray(state_in, dtype=float)
        T = forcing_period(model)
        sec = stroboscopic_section(model, x0, self.n_points, transient=self.transient, period=T)
        Cr = P.clearance
        e1 = np.hypot(sec.column("u1"), sec.column("v1")) / Cr
        e2 = np.hypot(sec.column("u2"), sec.column("v2")) / Cr
        return ({"points": kernel_points(model, sec), "Omega1": omega1 / P.omega0,
                 "max_eccentricity1": float(e1.max()), "max_eccentricity2": float(e2.max()),
                 "mesh_period": model.mesh_period, "section_period": T}, sec.final_state)
