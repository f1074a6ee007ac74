"""Command functions behind ``gearfmu campbell``, ``gearfmu frequency-response`` and
``gearfmu train-modes``: run an analysis on a scenario (a file or shipped name whose system
holds what the command needs, a :class:`~gearfmu.scenario.options.Scenario` or parameters) and
write CSV, JSON and PNG files to an output directory. (The layer just below the command line:
what they print is the command's output.)

* :func:`campbell_command`: ``campbell.csv`` (``Omega1, freq_1, zeta_1, ...`` lowest first),
  ``campbell_decoupled.csv`` (k_g = c_g = 0, with ``gear_k``), ``summary.json``
  (``onset_Omega1``, null if stable over the range, and the numbers around it),
  ``campbell_frequencies.png``, ``campbell_damping.png``.
* :func:`response_command`: ``branch.csv`` (see :meth:`Branch.to_csv`), ``branch_linearised.csv``
  (Fig. 8(a) curve 1), ``summary.json`` (located bifurcations), ``response.png``.
* :func:`train_modes_command`: ``modes.csv``, reduced against complete natural frequencies
  of the flexible train (paper Table 1).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from gearfmu.analysis.linearised import campbell, half_speed_crossing, onset_speed, static_equilibrium
from gearfmu.analysis.plots import plot_campbell, plot_damping, plot_response
from gearfmu.analysis.frequency_response import frequency_response
from dataclasses import replace

from gearfmu.errors import ParameterError
from gearfmu.physics.params import GearPairParams
from gearfmu.models.train import TrainParams, train_modes
from gearfmu.physics.train.shaft import TrainGeometry
from gearfmu.scenario.options import as_scenario

__all__ = ["campbell_command", "response_command", "train_modes_command", "load_train_scenario"]

#: the paper's numbers for the nominal case (section 5), for the summaries
PAPER = {"onset_Omega1": 0.195, "hopf_Omega1": 0.198, "flip_cascade_Omega1": [0.08, 0.11]}


def _torques(P):
    n = P.norm
    return {"M10": n.torque(P.M1.M0, 1), "M20": n.torque(P.M2.M0, 2)}


def _start(scenario, kind, Omega1_range, default_range, out_dir):
    """The scenario of an analysis command, its parameters, its speed range (the argument,
    the scenario's, or ``default_range``) and the output folder, created."""
    sc = as_scenario(scenario, kind)
    lo, hi = Omega1_range or sc.Omega1_range(default_range)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return sc, sc.params, lo, hi, out


def _json(path, obj):
    def conv(o):
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise TypeError(type(o))
    from gearfmu.atomicio import write_text
    write_text(path, json.dumps(obj, indent=2, default=conv, allow_nan=True).replace("NaN", "null"))


def campbell_command(scenario=None, out_dir="results/campbell", *, Omega1_range=None,
                     n_points=None, progress: bool = True) -> dict:
    """Campbell diagram and onset of instability of the linearised model (Figs. 5, 7).

    Parameters
    ----------
    scenario : path, Scenario, GearPairParams or None
        None: the nominal set.
    out_dir : path
    Omega1_range : (float, float), optional
        Default: the scenario's ``analysis.Omega1_range`` or (0.005, 0.4).
    n_points : int, optional
        Speeds of the diagram (default: ``analysis.n_points`` or 200).

    Returns
    -------
    dict
        The summary written to ``summary.json``.
    """
    sc, P, lo, hi, out = _start(scenario, "campbell", Omega1_range, (0.005, 0.4), out_dir)
    n = int(n_points or sc.analysis.get("n_points", 200))
    t0 = time.perf_counter()
    Om = np.linspace(lo, hi, n)
    if progress:
        print(f"gearfmu campbell: {sc.name}, {n} speeds in [{lo:g}, {hi:g}] ...", flush=True)
    res = campbell(P, Om)
    dec = campbell(P, Om, decoupled=True)
    onset = onset_speed(P, (lo, hi), n_scan=max(20, n // 4))
    dec_onset = onset_speed(P, (lo, hi), n_scan=max(20, n // 4), decoupled=True)
    half = half_speed_crossing(P, (lo, hi), n_scan=max(20, n // 4))
    res.to_csv(out / "campbell.csv")
    dec.to_csv(out / "campbell_decoupled.csv")
    summary = {"scenario": sc.name, "Omega1_range": [lo, hi], "n_points": n,
               "omega0_rad_s": P.omega0, **_torques(P), "bearing_model": P.bearing_model,
               "natural_frequency_definition": "|lambda| / omega0 of the damped eigenvalues; "
                                               "zeta = -Re(lambda) / |lambda|",
               "onset_Omega1": onset, "half_speed_crossing_Omega1": half,
               "decoupled_onset_Omega1": dec_onset, "paper_nominal": PAPER}
    if onset is not None:
        one = campbell(P, [onset])
        lam = one.eigenvalues[0]
        crit = lam[np.argmax(lam.real)]
        eq = static_equilibrium(P, onset)
        summary.update({
            "onset_whirl_frequency": abs(crit.imag),
            "onset_whirl_ratio": abs(crit.imag) / onset,
            "lowest_natural_frequency_at_onset": float(one.freq[0, 0]),
            "critical_mode_is_lowest": bool(np.isclose(abs(crit), one.freq[0, 0], rtol=1e-9)),
            "half_onset": 0.5 * onset,
            "eccentricity_at_onset": [e / P.clearance for e in eq.eccentricities],
            "bearing_loads_at_onset_N": [list(ld) for ld in eq.loads]})
    if dec_onset is not None:
        one = campbell(P, [dec_onset], decoupled=True)
        k = int(np.nanargmin(one.zeta[0]))
        summary["decoupled_critical_gear"] = int(one.gear[0, k])
    summary["wall_time_s"] = time.perf_counter() - t0
    plot_campbell(res, out / "campbell_frequencies.png", decoupled=dec, onset=onset,
                  title=f"{sc.name}: natural frequencies (Fig. 5(a), 7(a))")
    plot_damping(res, out / "campbell_damping.png", onset=onset,
                 title=f"{sc.name}: damping ratios (Fig. 5(b))")
    _json(out / "summary.json", summary)
    if progress:
        o = "stable over the range" if onset is None else f"onset Omega1 = {onset:.6f}"
        print(f"wrote {out}/campbell.csv, campbell_decoupled.csv, summary.json, "
              f"campbell_frequencies.png, campbell_damping.png ({o})")
    return summary


def response_command(scenario=None, out_dir="results/response", *, Omega1_range=None,
                     compare_linearised: bool = True, max_period_multiple=None,
                     bearing_model=None, progress: bool = True, **kw) -> dict:
    """Frequency-response diagram with bifurcations (Figs. 4, 8(a), 9).

    Parameters
    ----------
    scenario : path, Scenario, GearPairParams or None
    out_dir : path
    Omega1_range : (float, float), optional
        Default: ``analysis.Omega1_range`` or (0.015, 0.2).
    compare_linearised : bool
        Also follow the linearised model (eight-coefficient bearings, b = 0) and write
        ``branch_linearised.csv``.
    max_period_multiple : int, optional
        Deepest branch switched onto at flips (default ``analysis.max_period_multiple`` or 2).
    bearing_model : {"finite", "short"}, optional
    **kw
        Passed to :func:`~gearfmu.analysis.frequency_response.frequency_response`.

    Returns
    -------
    dict
        The summary written to ``summary.json``.
    """
    sc, P, lo, hi, out = _start(scenario, "frequency_response", Omega1_range, (0.015, 0.2),
                                out_dir)
    mpm = int(max_period_multiple or sc.analysis.get("max_period_multiple", 2))
    t0 = time.perf_counter()
    br = frequency_response(P, (lo, hi), bearing_model=bearing_model, max_period_multiple=mpm,
                            progress=progress, **kw)
    t_nl = time.perf_counter() - t0
    br.to_csv(out / "branch.csv")
    summary = {"scenario": sc.name, "Omega1_range": [lo, hi], **_torques(P),
               "bearing_model": bearing_model or P.bearing_model,
               "amplitude_definition": "U1_amp = max |u1| / Cr over the period (overall "
                                       "displacement, Figs. 3-4); U1_pp = max - min",
               "mesh_force_definition": "max over the period of c_g w' + k_g f_g(w) over M10/R1",
               **br.summary(), "wall_time_s": t_nl, "paper_nominal": PAPER}
    lin = None
    if compare_linearised:
        t1 = time.perf_counter()
        lin = frequency_response(P, (lo, hi), linearised=True, bearing_model=bearing_model,
                                 switch_flips=False, progress=progress)
        lin.to_csv(out / "branch_linearised.csv")
        summary["linearised"] = {**lin.summary(), "wall_time_s": time.perf_counter() - t1}
    onset = onset_speed(P if bearing_model is None else P.replace(bearing_model=bearing_model),
                        (lo, hi))
    summary["linear_onset_Omega1"] = onset
    hopfs = br.bifurcations_of("hopf")
    if hopfs:
        h = hopfs[0]
        summary["hopf"] = {"Omega1": h.lam, "frequency": h.frequency,
                           "frequency_over_Omega1": h.frequency_ratio,
                           "minus_linear_onset": None if onset is None else h.lam - onset}
    plot_response(br, out / "response.png", linear=lin,
                  title=f"{sc.name}: frequency response (Figs. 4, 8(a), 9)")
    _json(out / "summary.json", summary)
    if progress:
        print(f"wrote {out}/branch.csv, summary.json, response.png "
              f"({len(summary['bifurcations'])} bifurcations, {t_nl:.1f} s)")
    return summary


def load_train_scenario(scenario=None):
    """The train and the options of ``gearfmu train-modes``: ``scenario`` is None (nominal), a
    :class:`~gearfmu.models.train.TrainParams`, a mapping, or a scenario (file or shipped
    name) whose system holds a FlexibleTrain component (its parameters,
    ``[analyses.train_modes]`` options) or a paper scenario of kind ``train_modes`` (``[study]``
    options). A mapping's keys (top level or in a ``[train]`` table): ``Omega1``, ``n_modes``,
    ``zeta_s``, ``gyroscopic``, and tables ``gear`` / ``geometry`` of GearPairParams /
    TrainGeometry fields. Returns ``(TrainParams, options)`` with options
    ``{"Omega1": ..., "n_modes": ...}``."""
    opts = {"Omega1": 0.207, "n_modes": 5}
    if scenario is None:
        return TrainParams(), opts
    if isinstance(scenario, TrainParams):
        return scenario, opts
    if isinstance(scenario, (str, Path)):
        return _train_of_scenario(scenario, opts)
    data = dict(scenario)
    data = dict(data.get("train", data))
    for k in ("Omega1", "n_modes"):
        if k in data:
            opts[k] = data.pop(k)
    gear = GearPairParams().replace(**{k: (tuple(v) if isinstance(v, list) else v)
                                       for k, v in data.pop("gear", {}).items()})
    geom = replace(TrainGeometry(), **data.pop("geometry", {}))
    known = {"zeta_s", "gyroscopic"}
    unknown = set(data) - known
    if unknown:
        raise ParameterError("scenario", sorted(unknown), f"keys among {sorted(known)}, "
                             "Omega1, n_modes, [gear], [geometry]")
    return TrainParams(gear=gear, geometry=geom, **data), opts


def _train_of_scenario(path, opts):
    import tomllib
    from gearfmu.scenario.catalog import resolve_scenario
    from gearfmu.scenario.types import ScenarioSyntaxError, ScenarioValueError
    from gearfmu.scenario.options import system_params
    path = resolve_scenario(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ScenarioSyntaxError(path, "(file)", f"not a TOML scenario: {e}") from None
    if "study" in data:
        from gearfmu.scenario.study import load_paper_scenario
        sc = load_paper_scenario(path)
        if sc.kind != "train_modes":
            raise ScenarioValueError(path, "study.kind", f"gearfmu train-modes needs a study of "
                                     f"kind 'train_modes', this one is {sc.kind!r} (gearfmu run "
                                     "runs it)")
        opts = {**opts, **{k: v for k, v in sc.study.items() if k in ("Omega1", "n_modes")}}
        if isinstance(opts["n_modes"], (list, tuple)):   # the study compares several
            opts["n_modes"] = 5 if 5 in opts["n_modes"] else opts["n_modes"][0]
        return TrainParams(gear=sc.params), opts
    from gearfmu.fmus._train import train_params_from_values
    values, P = system_params(path, data, ("FlexibleTrain",), train_params_from_values,
                              "gearfmu train-modes needs a FlexibleTrain component",
                              " (gearfmu campbell and frequency-response take gear pairs)")
    omega1 = values.get("omega1_start")
    opts = {**opts, "n_modes": int(values.get("n_modes", opts["n_modes"]))}
    if omega1 is not None:
        from gearfmu.physics.params import Normalisation
        opts["Omega1"] = float(omega1) / Normalisation(P.gear).omega0
    ana = (data.get("analyses") or {}).get("train_modes") or {}
    opts.update({k: v for k, v in ana.items() if k in ("Omega1", "n_modes")})
    return P, opts


def train_modes_command(scenario=None, out=None) -> int:
    """``gearfmu train-modes SCENARIO [--out DIR]``: writes ``DIR/modes.csv`` (default
    ``results/train-modes``) and prints the Table-1-like comparison. Returns 0."""
    params, opts = load_train_scenario(scenario)
    t0 = time.perf_counter()
    res = train_modes(params, Omega1=float(opts["Omega1"]), n_modes=int(opts["n_modes"]),
                      out=Path(out) if out is not None else Path("results/train-modes"))
    print(f"natural frequencies / omega0 at Omega1 = {opts['Omega1']} "
          f"(complete {res['n_dof_complete']} DOF, reduced {res['n_dof_reduced']} DOF)")
    print(f"{'mode':>4} {'complete':>10} {'reduced':>10} {'rel. diff':>10}")
    for i, c, r, d in zip(res["mode"], res["complete"], res["reduced"], res["rel_diff"]):
        print(f"{i:4d} {c:10.4f} {r:10.4f} {d:10.2e}")
    print(f"wrote {res['path']} ({time.perf_counter() - t0:.1f} s)")
    return 0
