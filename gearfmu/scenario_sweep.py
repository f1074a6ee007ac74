"""Execution of a scenario's ``[sweep]`` section (``gearfmu run`` with a sweep).

A sweep varies one parameter of the gear component over a range, continuing the state from
value to value up and down the range (:func:`gearfmu.sweep.run_sweep` on dask.distributed:
a local 2-worker cluster, or ``scheduler`` an existing one), and writes the bifurcation
diagram from the stroboscopic Poincare points at each value, a table and one JSON per point
(an interrupted sweep resumes without recomputing finished points).

Supported now: ``mode = "direct"`` scenarios whose gear component is ``GearPair5`` (sweep
parameter ``gear.omega1`` or any float parameter of the gear pair). Sweeps of co-simulated
systems need each worker to own its FMU instances; they are rejected with a ScenarioError.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["run_scenario_sweep"]


def run_scenario_sweep(scenario, out_dir, *, scheduler=None, progress=True):
    from .direct import _defaults
    from .fmi.gearpair import params_from_values
    from .scenario import ScenarioValueError
    from .sweep import GearPair5Point, run_sweep

    cfg = scenario.sweep
    comp, var = cfg.parameter.split(".", 1)
    entry = scenario.fmus[comp]
    if scenario.mode != "direct" or entry.model != "GearPair5":
        raise ScenarioValueError(scenario.file, "sweep", "sweeps run on mode = 'direct' scenarios "
                                 "of a GearPair5 component for now (co-simulated sweeps need one "
                                 "FMU system per worker)")
    vals = {**_defaults(entry.model), **entry.parameters}
    P = params_from_values(vals)
    if var == "omega1":
        parameter = "omega1"
    else:
        parameter = var
    point = GearPair5Point(parameter=parameter, params=P, Omega1=float(vals["omega1"]) / P.omega0,
                           n_points=cfg.points, transient=cfg.transient,
                           rtol=float(vals["rtol"]), atol=float(vals["atol"]))
    directions = ("up", "down") if cfg.direction == "both" else (cfg.direction,)
    res = run_sweep(point, cfg.values, out_dir=Path(out_dir), directions=directions,
                    continuation=cfg.continuation, parameter=cfg.parameter,
                    coordinate=1, coordinate_label="V1 = v1/Cr at t = k T_M",
                    scheduler=scheduler, progress=progress)
    return res
