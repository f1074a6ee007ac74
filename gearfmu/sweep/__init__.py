"""Parameter sweeps with continuation on dask.distributed, building bifurcation diagrams.

A sweep varies one parameter over ``values`` and calls a user *point function* at each value::

    point(value, state_in) -> (result: dict, state_out)

``result["points"]`` (an (N, d) array of Poincare points, optional) is classified with
:func:`gearfmu.postprocess.classify` and drawn in the bifurcation diagram; other entries are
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
workers or pickleable by value (cloudpickle)."""
from gearfmu.sweep.points import GearPair5Point
from gearfmu.sweep.run import SweepResult, run_sweep, run_sweeps
from gearfmu.sweep.spec import DIRECTIONS, Sweep, SweepError, SweepSpec, sweep_values
from gearfmu.sweep.store import PointRecord, PointStore

__all__ = ['run_sweep', 'run_sweeps', 'Sweep', 'SweepResult', 'PointRecord', 'SweepSpec', 'GearPair5Point', 'PointStore', 'SweepError', 'DIRECTIONS', 'sweep_values']
