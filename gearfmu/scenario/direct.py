"""``mode = "direct"`` scenarios: the co-simulated drivetrain integrated monolithically.

A scenario of one gear-pair component (model ``GearPair6`` or ``GearPair5``) whose torque
inputs are connected to a ``Motor`` and a ``Load`` component (or left at their values) is
the same physical system as one :class:`~gearfmu.models.gearpair.GearPair6` with the motor and load
laws as :class:`~gearfmu.physics.params.TorqueLaw` s: integrated by the package's kernels with no
FMU boundary and no zero-order hold of the torques. Comparing the two runs measures the
coupling error of the co-simulation.

A scenario of GearPair6 stages coupled by ``Shaft`` components (a chain, docs/drivetrain.md)
is integrated as one :class:`~gearfmu.physics.chain.Chain` (:mod:`gearfmu.scenario.chain`).

A scenario of one ``FlexibleTrain`` component is integrated the same way by
:class:`~gearfmu.models.train.ReducedTrain` (:func:`_run_direct_train`), with the same
columns as its FMU (ports, mesh-force extremes, section crossings).

Supported: Motor laws 1 (constant) and 2 (linear DC characteristic), Load ``M20 + a w^2``.
The Kloss law is not a TorqueLaw: such a scenario is rejected with a ScenarioError.
"""
from __future__ import annotations

import logging
import time

import numpy as np

from gearfmu.fmus._gearpair import params_from_values
from gearfmu.models.gearpair import PORTS, GearPair5, GearPair6
from gearfmu.physics.params import TorqueLaw
from gearfmu.scenario.laws import torque_law
from gearfmu.scenario.load import definition_defaults as _defaults

__all__ = ["run_direct"]

_log = logging.getLogger(__name__)

#: first guess of section crossings per mesh period at the start speed (more: run again)
_SECTION_ROOM = 1.5




def run_direct(scenario, *, progress: bool = True):
    """Integrate a scenario's drivetrain with the kernels; returns a :class:`Result` with the
    same FMU-qualified names and time grid as the co-simulation would record."""
    from gearfmu.scenario.types import ScenarioValueError
    gears = [e for e in scenario.fmus.values() if e.model in ("GearPair6", "GearPair5")]
    trains = [e for e in scenario.fmus.values() if e.model == "FlexibleTrain"]
    if len(trains) == 1 and not gears:
        return _run_direct_train(scenario, trains[0], progress=progress)
    if any(e.model == "Shaft" for e in scenario.fmus.values()):
        from gearfmu.scenario.chain import run_direct_chain     # stages coupled by shafts
        return run_direct_chain(scenario, progress=progress)
    if len(gears) != 1:
        raise ScenarioValueError(scenario.file, "fmus", "direct mode needs exactly one "
                                 "GearPair6, GearPair5 or FlexibleTrain component")
    gear = gears[0]
    gvals = {**_defaults(gear.model), **gear.parameters}
    M1, M2 = _laws(scenario, gear, gvals)
    P = params_from_values(gvals).replace(M1=M1, M2=M2)
    r = scenario.run
    # the start state is the static equilibrium under the torques at the start speed, as the
    # FMUs compute it from the torques the master hands them during initialisation
    if gear.model == "GearPair6":
        model = GearPair6(P, rtol=gvals["rtol"], atol=gvals["atol"])
        om1, ph1 = gvals["omega1_start"], gvals["phi1_start"]
    else:
        model = GearPair5(P, omega1=gvals["omega1"], rtol=gvals["rtol"], atol=gvals["atol"])
        om1, ph1 = gvals["omega1"], 0.0
    om2 = om1 / P.gear_ratio
    M1s = P.M1(r.start, ph1, om1)
    M2s = P.M2(r.start, (P.R1 * ph1) / P.R2, om2)
    F = model.tooth_force_of(M1s, M2s)
    x0 = model.static_state(om1, ph1, F) if gear.model == "GearPair6" else model.static_state(F)
    n = int(round((r.stop - r.start) / r.step))
    grid = r.start + np.arange(n + 1) * r.step
    keep = grid >= r.start + r.transient - 1e-12 * r.step
    # the grid points the co-simulation's recorder keeps: k % record_every == 0
    t_eval = grid[keep & (np.arange(n + 1) % r.record_every == 0)]
    six = gear.model == "GearPair6"
    # what the gear FMUs report besides their ports: mesh-force statistics over the last
    # communication step [t_k - h, t_k] (samples at its ends and round(mesh_samples h / T_M)
    # points; direct mode takes T_M at the start speed, the FMU at the speed at the start of
    # each step: the same count while the speed stays within 3 %) and the Poincare section
    # n1 phi1 = 0 (mod 2 pi) from the integrator's event location (GearPair6)
    h = r.step
    T_M0 = 2 * np.pi / (P.n1 * om1)
    samples, t_all = _step_samples(t_eval, h, T_M0, int(gvals.get("mesh_samples", 16)), r.start)
    t0 = time.perf_counter()
    sol = _simulate(model, x0, (r.start, grid[-1]), t_all, T_M0 if six else None)
    wall = time.perf_counter() - t0
    Y = model.to_kernel(sol.x)
    tau = model.norm.time(sol.t)
    out = np.empty(len(PORTS))
    scales = model.output_scales()
    cols_all = np.empty((len(sol.t), len(PORTS)))
    for k in range(len(sol.t)):
        model.port_outputs(tau[k], Y[k], out)
        cols_all[k] = out * scales
    at = np.searchsorted(sol.t, t_eval)
    cols = cols_all[at]
    # the step statistics (both gear FMUs)
    extra = _step_stats(cols[:, PORTS.index("F_mesh")], cols_all[:, PORTS.index("F_mesh")],
                        sol.t, samples)
    if six:
        from gearfmu.fmus._gearpair import SECTION_STATES
        idx = {st: model.state_names.index(st) for _, st in SECTION_STATES}
        extra.update(_section_columns(
            sol.t_events, t_eval, r.start,
            {st: sol.x_events[:, i] for st, i in idx.items()} if len(sol.t_events) else None,
            {st: float(x0[i]) for st, i in idx.items()}))
    t_rec = sol.t[at]
    # the torque inputs as the FMU sees them: the laws at the recorded speeds (GearPair5:
    # the laws at the prescribed speed)
    if six:
        c = {p: cols[:, PORTS.index(p)] for p in ("phi1", "phi2", "omega1", "omega2")}
        extra["M1"] = np.array([P.M1(t, a, w) for t, a, w in zip(t_rec, c["phi1"], c["omega1"])])
        extra["M2"] = np.array([P.M2(t, a, w) for t, a, w in zip(t_rec, c["phi2"], c["omega2"])])
    else:
        extra["M1"] = np.array([P.M1(t, om1 * t, om1) for t in t_rec])
        extra["M2"] = np.array([P.M2(t, om2 * t, om2) for t in t_rec])
    # default: what the FMU's default record holds (its outputs, then the torque inputs)
    record = r.record or (tuple(f"{gear.name}.{p}" for p in PORTS
                                if six or p not in ("phi1", "phi2", "omega1", "omega2"))
                          + tuple(f"{gear.name}.{p}" for p in extra))

    def column(var):
        if var in extra:
            return extra[var]
        if var in model.state_names and var not in PORTS:
            return sol.x[at, model.state_names.index(var)]   # e.g. GearPair5's u1_dot
        return cols[:, PORTS.index(var)] if var in PORTS else None

    values = _recorded(scenario, gear.name, "gear", record, column)
    return _result(scenario, float(grid[-1]), wall, sol, t_rec, values, progress)


def _recorded(scenario, fmu: str, what: str, record, column) -> dict:
    """The recorded series by name (``run.record``): ``column(var)`` for each variable ``var``
    of the FMU ``fmu`` (None: it has no such output, and records of other FMUs are errors)."""
    from gearfmu.scenario.types import ScenarioValueError
    values = {}
    for name in record:
        comp, var = name.split(".", 1)
        col = column(var) if comp == fmu else None
        if col is None:
            raise ScenarioValueError(scenario.file, "run.record",
                                     f"direct mode records the {what}'s outputs only, not {name!r}")
        values[name] = col
    return values


def _result(scenario, stop, wall, sol, t_rec, values, progress):
    """The Result of a direct run and its summary (logged when ``progress``)."""
    from gearfmu.scenario.types import Result
    r = scenario.run
    summary = {"scenario": scenario.name, "file": str(scenario.file), "mode": "direct",
               "description": scenario.description, "start": r.start, "stop": stop,
               "transient": r.transient, "wall_time_s": wall, "integrator": sol.stats,
               "recorded": list(values), "samples": len(t_rec)}
    if progress:
        _log.info("gearfmu run %s (direct): %d samples, %.2f s", scenario.name, len(t_rec), wall)
    return Result(scenario, t_rec, values, summary)


def _step_samples(t_eval, h, T_M0, mesh_samples, start):
    """The points inside each recorded step where the FMU samples its step statistics
    (``mesh_samples`` per mesh period, at least one a step; rows of the steps that start at
    or after ``start``), and all output times of the run (record points and samples)."""
    m = max(1, int(round(mesh_samples * h / T_M0)))
    starts = t_eval - h
    samples = starts[:, None] + h * np.arange(m + 1)[None, :] / m
    samples[:, -1] = t_eval
    samples = samples[starts >= start - 1e-12 * h]
    return samples, np.unique(np.concatenate([t_eval, samples.ravel()]))


def _simulate(model, x0, span, t_all, T_M0):
    """``model.simulate`` over ``span`` with outputs at ``t_all`` and, unless ``T_M0`` is
    None, the mesh-phase sections (room for them from the mesh period ``T_M0``)."""
    if T_M0 is None:
        return model.simulate(x0, span, t_eval=t_all, event=None)
    cap = int(_SECTION_ROOM * (span[1] - span[0]) / T_M0) + 100
    sol = model.simulate(x0, span, t_eval=t_all, event=model.mesh_section_event(capacity=cap))
    if sol.stats["n_events"] > len(sol.t_events):
        # more crossings than room for them (the speed rose during the run): again, with room
        event = model.mesh_section_event(capacity=int(1.2 * sol.stats["n_events"]) + 100)
        sol = model.simulate(x0, span, t_eval=t_all, event=event)
    return sol


def _step_stats(F_rec, F_all, t, samples):
    """The FMU's step statistics of the mesh force: its maximum, minimum and the fraction
    of samples out of contact over each recorded step (``F_rec`` at the record points,
    ``F_all`` at all output times ``t``); record points without a full step keep the
    recorded value."""
    F_max, F_min = F_rec.copy(), F_rec.copy()
    loss = (F_rec <= 0.0).astype(float)
    first = len(F_rec) - samples.shape[0]          # record points without a full step
    Fs = F_all[np.searchsorted(t, samples)]
    F_max[first:], F_min[first:] = Fs.max(axis=1), Fs.min(axis=1)
    loss[first:] = np.mean(Fs <= 0.0, axis=1)
    return {"F_mesh_max": F_max, "F_mesh_min": F_min, "contact_loss": loss}


def _section_columns(te, t_eval, t_start, at_events, start):
    """The FMU's section outputs at the record points ``t_eval``: the number of sections
    so far, the time and the states of the last and the one before (``_prev``), from the
    section times ``te`` and the states there (``at_events[state]``, None without
    sections); before a section, ``t_start`` and the ``start`` values."""
    from gearfmu.fmus._gearpair import SECTION_STATES
    cnt = np.searchsorted(te, t_eval, side="right")
    cols = {"n_section": cnt.astype(float)}
    for suffix, back in (("", 1), ("_prev", 2)):
        j = cnt - back
        has = j >= 0
        jj = np.maximum(j, 0)
        cols[f"t_section{suffix}"] = np.where(has, te[jj] if len(te) else t_start, t_start)
        for o, st in SECTION_STATES:
            v = at_events[st][jj] if at_events is not None else start[st]
            cols[o + suffix] = np.where(has, v, start[st])
    return cols


def _laws(scenario, comp, defaults):
    """The TorqueLaws connected to `comp`'s M1 and M2 inputs (else constants of its values)."""
    laws = {}
    for c in scenario.connections:
        src, dst = str(c.source), str(c.target)
        if dst.startswith(comp.name + ".") and dst.split(".", 1)[1] in ("M1", "M2"):
            src_comp = scenario.fmus[src.split(".", 1)[0]]
            vals = {**_defaults(src_comp.model), **src_comp.parameters}
            laws[dst.split(".", 1)[1]] = torque_law(scenario, src_comp, vals)
    return (laws.get("M1", TorqueLaw(M0=defaults["M1"])),
            laws.get("M2", TorqueLaw(M0=defaults["M2"])))


def _run_direct_train(scenario, train, *, progress: bool = True):
    """:func:`run_direct` for a FlexibleTrain drivetrain: one ReducedTrain integration with
    the motor law on the motor node's speed and the load law on the load node's (the
    co-simulation's connections ``train.omega_motor -> motor.omega`` and ``train.omega_load
    -> load.omega``), the FMU's columns: its ports, its coordinates q and q_dot, the
    mesh-force extremes over each record
    step (its start and ``round(mesh_samples h / T_M)`` points, T_M at the start speed) and
    the section ``n1 phi1 = 0 (mod 2 pi)`` from the integrator's event location.

    The start state is the FMU's: the static state at ``omega1_start`` under the nominal
    torque of its parameter set (the FlexibleTrain FMU's static state does not depend on its
    torque inputs), so that both runs start from the same state."""
    from gearfmu.fmus._gearpair import SECTION_STATES
    from gearfmu.fmus._train import PORTS as TRAIN_PORTS, train_params_from_values
    from gearfmu.models.train import ReducedTrain

    vals = {**_defaults(train.model), **train.parameters}
    P0 = train_params_from_values(vals)
    M1, M2 = _laws(scenario, train, vals)
    P = P0.replace(gear=P0.gear.replace(M1=M1, M2=M2))
    # DOP853 at the FlexibleTrain FMU's tolerances (the FMU steps Radau IIA: the two agree to
    # the tolerance, tests/test_radau5.py), so that direct mode is the co-simulation's
    # reference by an independent method at the same tolerance
    kw = dict(n_modes=int(vals["n_modes"]), rtol=vals["rtol"], atol=vals["atol"],
              method="dop853")
    model = ReducedTrain(P, **kw)
    om1 = float(vals["omega1_start"])
    x0 = ReducedTrain(P0, **kw).static_state(om1)
    r = scenario.run
    n = int(round((r.stop - r.start) / r.step))
    grid = r.start + np.arange(n + 1) * r.step
    keep = grid >= r.start + r.transient - 1e-12 * r.step
    t_eval = grid[keep & (np.arange(n + 1) % r.record_every == 0)]
    h = r.step
    T_M0 = model.mesh_period(om1)
    samples, t_all = _step_samples(t_eval, h, T_M0, int(vals["mesh_samples"]), r.start)
    t0 = time.perf_counter()
    sol = _simulate(model, x0, (r.start, grid[-1]), t_all, T_M0)
    wall = time.perf_counter() - t0
    jd = model.n_q + model.j                      # phi1' in the SI state: omega1
    o_all = model.outputs(sol.t, sol.x)
    o_all["omega1"] = sol.x[:, jd]
    at = np.searchsorted(sol.t, t_eval)
    cols = {k: o_all[k][at] for k in TRAIN_PORTS}
    # the coordinate vectors q, q_dot (the FMU's q[k], q_dot[k]: each coordinate times its
    # length weight, gearfmu.fmus._train.coordinate_outputs)
    weight = np.concatenate([model.A.coord_weight, model.C.coord_weight])
    nq = model.n_q
    for k in range(nq):
        cols[f"q[{k + 1}]"] = weight[k] * sol.x[at, k]
        cols[f"q_dot[{k + 1}]"] = weight[k] * sol.x[at, nq + k]
    extra = _step_stats(cols["F_mesh"], o_all["F_mesh"], sol.t, samples)
    te, xe = sol.t_events, sol.x_events
    oe = model.outputs(te, xe) if len(te) else {}
    s0 = model.outputs(r.start, x0[None, :])
    start = {st: (float(x0[jd]) if st == "omega1" else float(s0[st][0]))
             for _, st in SECTION_STATES}
    at_events = ({st: (xe[:, jd] if st == "omega1" else oe[st]) for _, st in SECTION_STATES}
                 if len(te) else None)
    extra.update(_section_columns(te, t_eval, r.start, at_events, start))
    t_rec = sol.t[at]
    # the torque inputs as the FMU sees them: the laws at the recorded shaft-end speeds
    # (the Motor and Load laws of direct mode have no angle term)
    extra["M1"] = np.array([M1(t, 0.0, w) for t, w in zip(t_rec, cols["omega_motor"])])
    extra["M2"] = np.array([M2(t, 0.0, w) for t, w in zip(t_rec, cols["omega_load"])])
    record = r.record or (tuple(f"{train.name}.{p}" for p in TRAIN_PORTS)
                          + tuple(f"{train.name}.{p}" for p in extra)
                          + tuple(f"{train.name}.{p}" for p in cols if p not in TRAIN_PORTS))
    values = _recorded(scenario, train.name, "train", record,
                       lambda var: extra[var] if var in extra else cols.get(var))
    return _result(scenario, float(grid[-1]), wall, sol, t_rec, values, progress)
