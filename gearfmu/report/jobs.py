"""Jobs of the studies: module-level functions of pickleable arguments, run on the dask workers
(the branches job, which the speed-scale study runs too, is :mod:`gearfmu.analysis.diagram`)."""
from __future__ import annotations

import math
import warnings

import numpy as np


# ==========================================================================================
# jobs (module-level functions of pickleable arguments, run on the dask workers)
# ==========================================================================================
def job_campbell(params, Omega1_range, n_points, decoupled):
    """Campbell diagram (Figs. 5, 7): natural frequencies and damping ratios against speed,
    the onset of instability and the numbers around it."""
    from gearfmu.analysis import (
        campbell,
        half_speed_crossing,
        onset_speed,
        static_equilibrium,
    )

    lo, hi = Omega1_range
    Om = np.linspace(lo, hi, n_points)
    res = campbell(params, Om)
    out = {"Omega1": Om, "freq": res.freq, "zeta": res.zeta, "growth": res.growth}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        onset = onset_speed(params, (lo, hi), n_scan=max(20, n_points // 4))
    out["onset"] = onset
    out["half_speed"] = half_speed_crossing(params, (lo, hi), n_scan=max(20, n_points // 4))
    if onset is not None:
        one = campbell(params, [onset])
        lam = one.eigenvalues[0]
        crit = lam[np.argmax(lam.real)]
        out["onset_frequency"] = abs(crit.imag)
        out["lowest_at_onset"] = float(one.freq[0, 0])
        out["critical_is_lowest"] = bool(np.isclose(abs(crit), one.freq[0, 0], rtol=1e-9))
        eq = static_equilibrium(params, onset)
        out["eccentricities_at_onset"] = tuple(e / params.clearance for e in eq.eccentricities)
    eq = static_equilibrium(params, 0.5 * (lo + hi))
    g = params.g if params.gravity else 0.0
    out["pinion_load_fraction"] = math.hypot(*eq.loads[0]) / (params.m1 * g) if g else float("nan")
    out["omega0"] = params.omega0
    if decoupled:
        dec = campbell(params, Om, decoupled=True)
        out["dec_freq"], out["dec_gear"], out["dec_zeta"] = dec.freq, dec.gear, dec.zeta
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d_on = onset_speed(params, (lo, hi), n_scan=max(20, n_points // 4), decoupled=True)
        out["dec_onset"] = d_on
        if d_on is not None:
            one = campbell(params, [d_on], decoupled=True)
            out["dec_critical_gear"] = int(one.gear[0, int(np.nanargmin(one.zeta[0]))])
    return out


def job_torque_scan(params, M20_values, bracket):
    """Onset against the torque (Fig. 4 discussion) and the torque at which the mean tooth
    load on the driving gear balances its weight, found from the equilibrium (row 3 of the
    time-averaged eq. 18: F = m (R1 M1/I1 + R2 M2/I2); bearing 1 carries m1 g - F)."""
    from scipy import optimize

    from gearfmu.analysis import mean_tooth_force, onset_speed
    from gearfmu.analysis.linearised import OnsetWarning

    P = params
    om = 0.1 * P.omega0
    g = P.g if P.gravity else 0.0

    def load1(M):
        return P.m1 * g - mean_tooth_force(P.with_normalised_torque(M), om)

    balance = float(optimize.brentq(load1, 1e-4, 0.2, xtol=1e-12))
    rows = []
    for M in M20_values:
        Q = P.with_normalised_torque(M)
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            on = onset_speed(Q, bracket, n_scan=80)
        always = any(issubclass(x.category, OnsetWarning) for x in w)
        rows.append({"M20": M, "onset": on, "unstable_throughout": always,
                     "pinion_load_fraction": load1(M) / (P.m1 * g) if g else float("nan")})
    return {"balance_M20": balance, "weight_over_k0Cr": P.m1 * g / (P.k0 * P.clearance),
            "rows": rows, "bracket": bracket}


def job_train_modes(Omega1, n_modes_list, n_report):
    """Table 1: natural frequencies of the complete and reduced trains (several numbers of
    kept modes: the accuracy control)."""
    from gearfmu.models.train import train_modes

    out = {}
    for n in n_modes_list:
        r = train_modes(Omega1=Omega1, n_modes=n, n_report=n_report)
        out[n] = {k: (np.asarray(v) if isinstance(v, np.ndarray) else v) for k, v in r.items()
                  if k != "path"}
    return out


def convergence(base: dict, refined: dict) -> dict:
    """How far each bifurcation of ``base`` moves in ``refined`` (the same branches with
    tolerances and steps halved): matched by kind and period multiple, nearest in Omega1.
    ``{"moves": [(kind, n, Omega1, shift)], "max_shift", "unmatched"}``."""
    moves, unmatched = [], []
    for b in base["bifurcations"]:
        cand = [r["Omega1"] for r in refined["bifurcations"]
                if r["kind"] == b["kind"] and r["period_multiple"] == b["period_multiple"]]
        if not cand:
            unmatched.append((b["kind"], b["period_multiple"], b["Omega1"]))
            continue
        near = min(cand, key=lambda x: abs(x - b["Omega1"]))
        if abs(near - b["Omega1"]) > 0.01 * b["Omega1"]:
            unmatched.append((b["kind"], b["period_multiple"], b["Omega1"]))
            continue
        moves.append((b["kind"], b["period_multiple"], b["Omega1"], near - b["Omega1"]))
    return {"moves": moves, "max_shift": max((abs(m[3]) for m in moves), default=None),
            "max_rel_shift": max((abs(m[3]) / m[2] for m in moves), default=None),
            "unmatched": unmatched}


def job_force_history(params, Omega1):
    """The mesh force over one period of the n = 1 orbit at Omega1 (Fig. 9's insets): Newton
    shooting from a 300-period transient; where the n = 1 orbit is unstable the transient
    leaves it (at 0.05, inside the flip range of Fig. 9(a), it settles on the n = 2 motion and
    Newton fails with a singular M - I), and shooting starts from the static state instead.
    Returns t / T_M, f_g / (M10/R1), stability and the start used."""
    from gearfmu.analysis import ParameterFamily, orbit_measures, shoot
    from gearfmu.analysis.shooting import ShootingError
    fam = ParameterFamily(params, "Omega1")
    start = "transient"
    try:
        orb = shoot(fam, float(Omega1), transient=300)
    except ShootingError:
        start = "static"
        orb = shoot(fam, float(Omega1))
    meas, tau, Y, fg = orbit_measures(fam, orb)
    Fs = fam.static_tooth_force(float(Omega1))
    return {"t": tau / fam.mesh_period(float(Omega1)), "F": fg / Fs, "stable": bool(orb.stable),
            "F_max": meas.F_mesh_max, "Omega1": float(Omega1), "start": start}


def job_hopf_branch(params, bracket, Omega1_max, ds_max, max_points, max_U1):
    """Fig. 6(b): the periodic orbits born at the Hopf point of the constant solutions of the
    autonomous set, by free-period shooting and continuation from the Hopf point, and the
    verdict sub- / supercritical from the branch and from the first Lyapunov coefficient
    (:func:`gearfmu.analysis.autonomous.hopf_branch`, docs/analysis.md). Each orbit is
    measured as the forced ones are (max |U1|, max |V1| over its period: the diagram's
    axes). The continuation stops above ``Omega1_max``, after ``max_points`` orbits or where
    max |U1| exceeds ``max_U1``."""
    from gearfmu.analysis import ParameterFamily
    from gearfmu.analysis.autonomous import BranchOptions, hopf_branch
    from gearfmu.analysis.shooting import orbit_measures

    fam = ParameterFamily(params, "Omega1")
    lo, hi = bracket
    br = hopf_branch(fam, (lo, hi), eps=0.01, options=BranchOptions(
        max_points=int(max_points), ds_max=float(ds_max), lam_range=(lo, float(Omega1_max))))
    out = br.as_dict()
    U1, V1 = [], []
    for o in br.orbits:
        meas = orbit_measures(fam, o, samples_per_mesh_period=8)[0]
        U1.append(meas.U1_amp)
        V1.append(meas.V1_amp)
    out["branch"]["U1_amp"], out["branch"]["V1_amp"] = U1, V1
    over = [i for i, u in enumerate(U1) if u > max_U1]
    if over:                                   # cut where the orbit nears the clearance
        k = over[0] + 1
        out["branch"] = {c: v[:k] for c, v in out["branch"].items()}
        out["stop"] = f"max |U1| {U1[over[0]]:.4g} above {max_U1:g}"
        out["folds"] = [i for i in out["folds"] if i < k - 1]
        out["stability_changes"] = [i for i in out["stability_changes"] if i < k]
    out["eq_U1"] = float(abs(br.hopf.y_eq[0]))
    return out
