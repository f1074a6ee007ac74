"""The speed-scale study of issue #17 (docs/calibration.md).

A *reading* of the paper is a :class:`~gearfmu.physics.params.PaperMapping` (the map from its
dimensionless data to SI) with **one** free parameter fitted to **one** number, the paper's
linearised onset ``Omega1 = 0.195`` (Fig. 5):

* ``A``: x_c = Cr, the nominal set (no fit; today's numbers).
* ``B1``, ``B2``, ``B3``: the characteristic length x_c free and fitted, with k0 =
  m1 g / (0.0163 x_c); e and b scaled with x_c or Cr (B1: e = 0.05 x_c, b = 1.312 Cr;
  B2: e = 0.05 Cr; B3: both with x_c).
* ``C``: x_c = Cr as printed; both polar inertias multiplied by s (the inertia split
  m1/m = m1 / (s m_nominal)), s fitted.
* ``G``: x_c = Cr as printed; gravity at an angle theta to the line of action, the weight
  balance of M20 = 0.0163 on the weight's part along it (k0 = m1 g cos theta / (0.0163 Cr)),
  theta fitted (issue 28; :mod:`gearfmu.report.gravity_angle` adds n1 as a second fit).

Every other number (:data:`PAPER`) is then a prediction. :func:`measure` computes them: the
linearised onset, the Hopf point of the n = 1 branch at zeta_g = 0.05 and 0.005, the
saddle-nodes and flips of the n = 1 branch, and the flips of the n = 2 branches (the start of
the cascade of Fig. 11). ``bench/calibration.py`` runs the study; the report's ``speed_scale``
scenario runs it too.
"""
from __future__ import annotations

import time
import warnings

from scipy import optimize

from gearfmu.physics.params import GearPairParams, PaperMapping

#: the paper's printed numbers a speed scale must reproduce: key -> (where, value or interval)
PAPER = {
    "onset": ("Fig. 5: linearised onset (the fitted number)", 0.195),
    "hopf": ("Fig. 5 text: Hopf point of the nominal branch, zeta_g = 0.05", 0.198),
    "hopf_z005": ("Fig. 12: Hopf point at zeta_g = 0.005, between the periodic orbit at 0.19 "
                  "and the quasi-periodic one at 0.1963", (0.19, 0.1963)),
    "flip1_z005": ("Fig. 11: first period doubling at zeta_g = 0.005, between the orbits at "
                   "0.08 and 0.1", (0.08, 0.1)),
    "flip2_z005": ("Fig. 11: next period doubling, between the orbits at 0.1 and 0.1053",
                   (0.1, 0.1053)),
}

#: the fitted number (Fig. 5)
TARGET_ONSET = 0.195
#: brentq tolerance of the fits, relative to the fitted parameter
FIT_RTOL = 1e-6
#: the onset's own tolerance (onset_speed's brentq xtol)
ONSET_XTOL = 1e-10


def onset(P: GearPairParams) -> float | None:
    """Linearised onset of instability over Omega1 in [0.005, 1.5]."""
    from gearfmu.analysis.linearised import onset_speed
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return onset_speed(P, (0.005, 1.5), n_scan=80, xtol=ONSET_XTOL)


def fit(make, lo: float, hi: float, target: float = TARGET_ONSET) -> float:
    """The parameter q in [lo, hi] with onset(make(q).params()) = target."""
    return optimize.brentq(lambda q: onset(make(q).params()) - target, lo, hi,
                           xtol=FIT_RTOL * lo, rtol=FIT_RTOL)


def mapping_B(x_c: float, e_ref: str = "x_c", b_ref: str = "Cr", n1: int = 32) -> PaperMapping:
    return PaperMapping(x_c=x_c, e_ref=e_ref, b_ref=b_ref, base=GearPairParams().replace(n1=n1))


def mapping_C(s: float, n1: int = 32) -> PaperMapping:
    g0 = GearPairParams()
    return PaperMapping(base=g0.replace(n1=n1, I1=g0.I1 * s, I2=g0.I2 * s))


def mapping_G(theta: float, n1: int = 32) -> PaperMapping:
    """x_c = Cr; gravity at ``theta`` [rad] to the line of action, the weight balance on its
    part along the line of action (k0 = m1 g cos theta / (0.0163 Cr), issue 28)."""
    return PaperMapping(gravity_angle=theta, base=GearPairParams().replace(n1=n1))


#: bracket of the gravity-angle fit [rad] (the onset rises from 0.073 at 0 to above 0.195)
G_BRACKET = (0.1, 1.2)


def reading(name: str):
    """(description, mapping, fitted parameter name, fitted value) of a named reading.
    ``B1-n12`` etc.: reading B1 / C with another tooth count (n1 does not enter the
    linearised onset, so the fit is the same)."""
    base, _, n = name.partition("-n")
    n1 = int(n) if n else 32
    if base == "A":
        return "x_c = Cr, the nominal set", PaperMapping(base=GearPairParams().replace(n1=n1)), None, None
    refs = {"B1": ("x_c", "Cr"), "B2": ("Cr", "Cr"), "B3": ("x_c", "x_c")}
    if base in refs:
        e, b = refs[base]
        xc = fit(lambda q: mapping_B(q, e, b, n1), 2e-4, 1.5e-3)
        return (f"x_c fitted; e = 0.05 {e}, b = 1.312 {b}" + (f", n1 = {n1}" if n else ""),
                mapping_B(xc, e, b, n1), "x_c", xc)
    if base == "G":
        th = fit(lambda q: mapping_G(q, n1), *G_BRACKET)
        return ("x_c = Cr; gravity angle theta fitted" + (f", n1 = {n1}" if n else ""),
                mapping_G(th, n1), "theta", th)
    if base == "C":
        s = fit(lambda q: mapping_C(q, n1), 5.0, 14.0)
        return ("x_c = Cr; inertias x s fitted (m1/m)" + (f", n1 = {n1}" if n else ""),
                mapping_C(s, n1), "s", s)
    raise KeyError(name)


READINGS = ("A", "B1", "B2", "B3", "C")

#: the fitted values docs/calibration.md reports (5 digits): x_c [m] of B1-B3, s of C
FITTED = {"B1": 5.4637e-4, "B2": 5.4637e-4, "B3": 5.4637e-4, "C": 9.0769}


def parameter_set(name: str) -> GearPairParams:
    """The SI set of a reading at its reported fitted value (no fit): ``A`` is the nominal
    set; ``B1``-``B3``, ``C`` as in docs/calibration.md."""
    if name == "A":
        return PaperMapping().params()
    refs = {"B1": ("x_c", "Cr"), "B2": ("Cr", "Cr"), "B3": ("x_c", "x_c")}
    if name in refs:
        return mapping_B(FITTED[name], *refs[name]).params()
    if name == "C":
        return mapping_C(FITTED["C"]).params()
    raise KeyError(name)


def hopf_window(P: GearPairParams, on: float, zeta: float) -> dict:
    """The n = 1 branch at mesh damping ``zeta`` over [0.9, 1.3] x the onset ``on``: its first
    Hopf point, its bifurcations there, and whether the orbit is stable just below the Hopf
    point (the stable n = 1 motion that the Hopf point ends in Fig. 4(c), and the periodic
    orbit at 0.19 of Fig. 12(a); None without a Hopf point or rows below it)."""
    from gearfmu.analysis.diagram import job_branches
    d = job_branches(P.replace(zeta_g=zeta), (0.9 * on, 1.3 * on), [0.9 * on], 1)
    bifs = [{k: b[k] for k in ("kind", "Omega1", "period_multiple")} for b in d["bifurcations"]]
    h = [b["Omega1"] for b in bifs if b["kind"] == "hopf" and b["period_multiple"] == 1]
    hopf = min(h) if h else None
    below = None
    if hopf is not None:
        rows = [(float(om), bool(st)) for br in d["branches"] if br["period_multiple"] == 1
                for om, st in zip(br["rows"]["Omega1"], br["rows"]["stable"]) if om < hopf]
        below = max(rows)[1] if rows else None
    return {"hopf": hopf, "bifurcations": bifs, "stable_below_hopf": below}


def hopf_points(P: GearPairParams) -> tuple:
    """(onset, Hopf at zeta_g = 0.05, Hopf at zeta_g = 0.005) of a set."""
    on = onset(P)
    return (on,) + tuple(hopf_window(P, on, zeta)["hopf"] for zeta in (0.05, 0.005))


def _bifurcations(P, on, zeta, period_multiple=2):
    """Bifurcations of the n = 1 branch over [0.015, 1.08 onset] (started also at half the
    onset and at 0.92 of it: at low mesh damping the low-speed resonance is a separate folded
    branch), with the n = 2 branches born at its flips when ``period_multiple`` is 2 (the
    Hopf point: :func:`hopf_window`)."""
    from gearfmu.analysis.diagram import job_branches
    d = job_branches(P.replace(zeta_g=zeta), (0.015, 1.08 * on), [0.015, 0.5 * on, 0.92 * on],
                     period_multiple)
    return [{k: b[k] for k in ("kind", "Omega1", "period_multiple")} for b in d["bifurcations"]]


def _summary(bifs):
    n1 = [b for b in bifs if b["period_multiple"] == 1]
    n2 = [b for b in bifs if b["period_multiple"] == 2]
    return {"flips": sorted(b["Omega1"] for b in n1 if b["kind"] == "flip"),
            "saddle_nodes": sorted(b["Omega1"] for b in n1 if b["kind"] == "saddle-node"),
            "flips_n2": sorted(b["Omega1"] for b in n2 if b["kind"] == "flip")}


def cascade_start(flips, flips_n2):
    """(first, second) period doubling of the cascade: the flips of the n = 1 branch pair up
    around the speed ranges where it is unstable through -1 (each with its n = 2 branch); the
    cascade is in the widest such range. Its lower flip is the first doubling (1 -> 2), the
    first flip of the n = 2 branches above it the second (2 -> 4). Narrow pairs (period-2
    bubbles inside a resonance) are not the cascade."""
    f = sorted(flips or [])
    pairs = list(zip(f[0::2], f[1::2]))
    if not pairs:
        return None, None
    a, b = max(pairs, key=lambda p: p[1] - p[0])
    second = [x for x in sorted(flips_n2 or []) if a < x < b]
    return a, (second[0] if second else None)


def derived(out: dict) -> dict:
    """The cascade numbers from the flip lists (also for stored results)."""
    out["flip1_z005"], out["flip2_z005"] = cascade_start(out.get("flips_z005"), out.get("flips_n2_z005"))
    return out


def measure(name: str, full: bool = True) -> dict:
    """Every number of the study for one reading: the onset; the Hopf points at zeta_g =
    0.05 and 0.005 (n = 1 branch over [0.9, 1.3] x onset); with ``full``, the saddle-nodes and
    flips of the n = 1 branch at zeta_g = 0.05 (Fig. 4(c)) and, at 0.005, those of the n = 1
    branch and of its n = 2 branches (Fig. 11), and the cascade's first two doublings."""
    t0 = time.perf_counter()
    desc, mp, pname, pval = reading(name)
    P = mp.params()
    on = onset(P)
    out = {"name": name, "description": desc, "fitted": pname, "fitted_value": pval,
           "x_c": mp.xc, "k0": P.k0, "omega0": P.omega0, "m1_over_m": P.m1 / P.m, "n1": P.n1,
           "e_c1": P.e_cos[0], "backlash": P.backlash, "onset": on,
           "onset_rad_s": on * P.omega0 if on else None}
    for zeta, tag in ((0.05, ""), (0.005, "_z005")):
        out["hopf" + tag] = hopf_window(P, on, zeta)["hopf"]
    if full:
        for zeta, tag, n in ((0.05, "", 1), (0.005, "_z005", 2)):
            for k, v in _summary(_bifurcations(P, on, zeta, n)).items():
                out[k + tag] = v
        derived(out)
    out["seconds"] = time.perf_counter() - t0
    return out


def ratio(value, paper):
    """ours / paper (the middle of an interval), or None."""
    if value is None:
        return None
    ref = 0.5 * (paper[0] + paper[1]) if isinstance(paper, tuple) else paper
    return value / ref


def inside(value, paper):
    """Whether value matches: inside the interval, or within 2 % of a number."""
    if value is None:
        return False
    if isinstance(paper, tuple):
        return paper[0] <= value <= paper[1]
    return abs(value / paper - 1) <= 0.02


# ------------------------------------------------------------------ the gravity-angle study
#: the window in mesh frequency n1 Omega1 where the cascade of Fig. 11 is searched: the
#: cascade of every reading above starts at n1 Omega1 = 0.89-0.93 (A: 32 x 0.02774; B1 at
#: n1 = 10, 11: 0.922, 0.923), its period-2 bubble at 0.72 and its right flip at 2.0 lie outside
CASCADE_WINDOW = (0.8, 1.5)


def cascade_window(P: GearPairParams, window=CASCADE_WINDOW, zeta: float = 0.005) -> dict:
    """The start of the period-doubling cascade of Fig. 11 at zeta_g = ``zeta``, searched on
    the n = 1 branch over the mesh-frequency window ``n1 Omega1`` in ``window`` (started at its
    lower end) with the n = 2 branches born at its flips: the first doubling is the lowest flip
    of the n = 1 branch in the window, the second the first flip of an n = 2 branch above it.
    Cheaper than :func:`measure` ``full``, which traces the whole low-speed range."""
    from gearfmu.analysis.diagram import job_branches
    lo, hi = window[0] / P.n1, window[1] / P.n1
    d = job_branches(P.replace(zeta_g=zeta), (lo, hi), [lo], 2)
    bifs = [{k: b[k] for k in ("kind", "Omega1", "period_multiple")} for b in d["bifurcations"]]
    f1 = sorted(b["Omega1"] for b in bifs if b["kind"] == "flip" and b["period_multiple"] == 1)
    f2 = sorted(b["Omega1"] for b in bifs if b["kind"] == "flip" and b["period_multiple"] == 2)
    first = f1[0] if f1 else None
    second = next((x for x in f2 if first is not None and x > first), None)
    return {"window": (lo, hi), "flips": f1, "flips_n2": f2, "flip1": first, "flip2": second}


def gravity_measure(theta: float, n1: int, part: str) -> dict:
    """One part of the gravity-angle study for reading G (x_c = Cr, gravity at ``theta`` [rad],
    k0 = m1 g cos theta / (0.0163 Cr)) with ``n1`` teeth: ``"hopf"``: the linearised onset,
    the Hopf points at zeta_g = 0.05 and 0.005 and the stability of the n = 1 orbit below them
    (:func:`hopf_window`); ``"cascade"``: the first
    two doublings at zeta_g = 0.005 (:func:`cascade_window`)."""
    t0 = time.perf_counter()
    P = mapping_G(theta, n1).params()
    if part == "hopf":
        on = onset(P)
        out = {"onset": on}
        for zeta, tag in ((0.05, ""), (0.005, "_z005")):
            w = hopf_window(P, on, zeta)
            out["hopf" + tag] = w["hopf"]
            out["stable_below_hopf" + tag] = w["stable_below_hopf"]
            out["hopf_window_bifurcations" + tag] = w["bifurcations"]
    elif part == "cascade":
        c = cascade_window(P)
        out = {"flip1_z005": c["flip1"], "flip2_z005": c["flip2"], "cascade_window": c["window"],
               "flips_z005": c["flips"], "flips_n2_z005": c["flips_n2"]}
    else:
        raise KeyError(part)
    out.update(n1=n1, theta=theta, k0=P.k0, omega0=P.omega0, seconds=time.perf_counter() - t0)
    return out
