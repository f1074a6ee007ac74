"""Study kind 'gravity_angle': the gravity-angle reading of the paper's speed scale, fitted
jointly with the tooth count (issue 28, docs/calibration.md section 5).

Reading G keeps x_c = Cr as printed and lets gravity act at an angle theta to the line of
action; the paper's weight balance at M20 = 0.0163 then holds for the weight's part along it,
k0 = m1 g cos(theta) / (0.0163 Cr) (:func:`gearfmu.analysis.calibration.mapping_G`). Two free
numbers, each fitted to one printed speed:

1. theta to the linearised onset 0.195 (Fig. 5; n1 does not enter the linearised model);
2. the tooth count n1 (integer) to the first period doubling of Fig. 11 (0.08-0.1), among the
   scenario's candidates; the mesh-frequency relation n1 Omega1 = const of the cascade
   predicts it from the n1 = 32 run, and the candidates measure it.

Every other printed speed (the Hopf points at zeta_g = 0.05 and 0.005, the second doubling) is
a prediction. A second parameter set is shipped only if every printed speed is within
:data:`SHIP_TOL` of the paper's (inside an interval widened by it).
"""
from __future__ import annotations

import math

from gearfmu.report.common import Headline, fmt, new_figure, save_png
from gearfmu.report.execute import Job, JobFailure, Plan
from gearfmu.report.kinds import Kind

#: "within a few percent": a printed speed counts as reproduced within this relative tolerance
SHIP_TOL = 0.03
#: the printed speeds, in the order of the table (keys of calibration.PAPER)
KEYS = ("onset", "hopf", "hopf_z005", "flip1_z005", "flip2_z005")
#: what the paper prints about the motion the Hopf point ends (booleans a reading must meet)
STRUCTURE = {
    "stable_below_hopf": "Fig. 4(c) and its text, zeta_g = 0.05: a stable n = 1 window between "
                         "the right flip and the Hopf point (the n = 1 orbit stable just below it)",
    "stable_below_hopf_z005": "Fig. 12(a), zeta_g = 0.005: the periodic orbit at 0.19 that the "
                              "Hopf point replaces by a quasi-periodic one (n = 1 stable just below it)",
}
#: the two fitted numbers
FITTED = {"onset": "theta", "flip1_z005": "n1"}


def job_theta():
    """theta [rad] fitted to the onset 0.195, and the onset against theta (both signs)."""
    from gearfmu.analysis.calibration import G_BRACKET, fit, mapping_G, onset
    th = fit(lambda q: mapping_G(q), *G_BRACKET)
    curve = []
    for deg in range(-60, 61, 5):
        try:
            curve.append((deg, onset(mapping_G(math.radians(deg)).params())))
        except Exception:  # noqa: BLE001 - an angle whose equilibrium fails is left out
            curve.append((deg, None))
    return {"theta": th, "onset": onset(mapping_G(th).params()), "curve": curve,
            "onset_minus": onset(mapping_G(-th).params())}


def job_part(n1, part):
    """One part (``"hopf"`` or ``"cascade"``) of reading G with n1 teeth at the fitted theta
    (the fit is repeated in each job: it is cheap and deterministic)."""
    from gearfmu.analysis.calibration import G_BRACKET, fit, gravity_measure, mapping_G
    th = fit(lambda q: mapping_G(q), *G_BRACKET)
    return gravity_measure(th, n1, part)


def _cell(v):
    """A table cell: numbers, or a list of bifurcations as 'kind Omega1'."""
    if isinstance(v, list) and v and isinstance(v[0], dict):
        return ", ".join(f"{b['kind']} {fmt(b['Omega1'])}" for b in v)
    return fmt(v)


def within(value, paper, tol=SHIP_TOL):
    """Whether ``value`` reproduces a printed speed: within ``tol`` of a number, or inside an
    interval widened by ``tol`` at both ends."""
    if value is None:
        return False
    if isinstance(paper, tuple):
        return paper[0] * (1 - tol) <= value <= paper[1] * (1 + tol)
    return abs(value / paper - 1) <= tol


def fit_n1(readings: dict, target) -> int | None:
    """The candidate n1 != the nominal whose first doubling is nearest (in log ratio) to the
    middle of the paper's interval ``target``."""
    mid = 0.5 * (target[0] + target[1])
    cand = [(abs(math.log(d["flip1_z005"] / mid)), n) for n, d in readings.items()
            if d.get("flip1_z005")]
    return min(cand)[1] if cand else None


class GravityAngle(Kind):
    """The gravity-angle reading with n1 as the second fitted number (module docstring)."""

    def plan(self, sc):
        p = Plan()
        p.jobs["theta"] = Job(job_theta, (), f"{sc.name}: theta fitted to the onset")
        for n1 in sc.study["n1"]:
            for part in sc.study["parts"]:
                p.jobs[(n1, part)] = Job(job_part, (n1, part), f"{sc.name}: n1 = {n1}, {part}")
        return p

    def finish(self, sc, jobs, sweeps, out_dir, res):
        from gearfmu.analysis.calibration import PAPER, ratio
        bad = [f"{k}: {v}" for k, v in jobs.items() if isinstance(v, JobFailure)]
        if isinstance(jobs["theta"], JobFailure):
            return res.fail("; ".join(bad), partial=False)
        if bad:
            res.fail("; ".join(bad))
        fitj = jobs["theta"]
        theta = fitj["theta"]
        nominal = sc.study["n1"][0]
        readings = {}
        for n1 in sc.study["n1"]:
            d = {}
            for part in sc.study["parts"]:
                v = jobs[(n1, part)]
                if isinstance(v, dict):
                    d.update(v)
            d["onset"] = d.get("onset", fitj["onset"])
            readings[n1] = d
        others = {n: d for n, d in readings.items() if n != nominal}
        best = fit_n1(others, PAPER["flip1_z005"][1]) if others else None
        flip32 = readings[nominal].get("flip1_z005")
        mid = 0.5 * sum(PAPER["flip1_z005"][1])
        n1_rel = nominal * flip32 / mid if flip32 else None
        res.numbers.update(theta=theta, theta_deg=math.degrees(theta), n1_fit=best,
                           n1_relation=n1_rel, readings=readings, onset_curve=fitj["curve"])

        # the figure: onset against theta; every printed speed's ratio per reading
        fig, axes = new_figure(1, 2, (10.0, 4.0))
        ax = axes[0, 0]
        pts = [(a, o) for a, o in fitj["curve"] if o is not None]
        ax.plot([a for a, _ in pts], [o for _, o in pts], "-o", ms=3, label="linearised onset")
        ax.axhline(PAPER["onset"][1], color="k", lw=0.8, ls="--", label="paper 0.195")
        ax.plot([math.degrees(theta)], [fitj["onset"]], "r*", ms=10,
                label=f"fit: theta = {math.degrees(theta):.2f} deg")
        ax.set_xlabel("gravity angle theta from the line of action [deg]")
        ax.set_ylabel("onset Omega1")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        ax = axes[0, 1]
        for j, (n1, d) in enumerate(readings.items()):
            y = [ratio(d.get(k), PAPER[k][1]) for k in KEYS]
            x = [i + 0.12 * (j - (len(readings) - 1) / 2) for i in range(len(KEYS))]
            ax.plot([a for a, b in zip(x, y) if b is not None], [b for b in y if b is not None],
                    "o", ms=6, label=f"theta fitted, n1 = {n1}" + (" (fitted)" if n1 == best else ""))
        for i, k in enumerate(KEYS):
            pv = PAPER[k][1]
            lo, hi = (pv if isinstance(pv, tuple) else (pv, pv))
            m = 0.5 * (lo + hi)
            ax.fill_between([i - 0.35, i + 0.35], lo * (1 - SHIP_TOL) / m, hi * (1 + SHIP_TOL) / m,
                            color="0.85")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_yscale("log")
        ax.set_xticks(range(len(KEYS)))
        ax.set_xticklabels(["onset\n(fit theta)", "Hopf\nzeta 0.05", "Hopf\nzeta 0.005",
                            "1st doubling\n(fit n1)", "2nd doubling"], fontsize=8)
        ax.set_ylabel(f"gearfmu / paper (grey: paper's value or interval, +-{SHIP_TOL:.0%})")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
        fig.suptitle(sc.title, fontsize=10)
        res.figures.append(save_png(fig, out_dir, sc.name))

        # the residual table: paper / gearfmu / ratio per printed speed and reading
        names = list(readings)
        head = [f"n1 = {n}" + (" (fitted)" if n == best else "") for n in names]
        lines = ["| printed speed (paper) | paper | " + " | ".join(head) + " |",
                 "| --- | --- | " + " | ".join("---" for _ in names) + " |"]
        misses = {n: [] for n in names}
        unmeasured = {n: {k for k in KEYS + tuple(STRUCTURE) if readings[n].get(k) is None}
                      for n in names}
        for k in KEYS:
            src, pv = PAPER[k]
            cells = []
            for n in names:
                v = readings[n].get(k)
                ok = within(v, pv)
                fitted = FITTED.get(k) == "theta" or (FITTED.get(k) == "n1" and n == best)
                if not ok and not fitted:
                    misses[n].append(k)
                cells.append("—" if v is None else
                             f"{fmt(v)} (ratio {ratio(v, pv):.3f}" + ("; fitted" if fitted else "")
                             + ("; within" if ok and not fitted else "") + ")")
            paper_txt = f"{fmt(pv[0])}-{fmt(pv[1])}" if isinstance(pv, tuple) else fmt(pv)
            lines.append(f"| {src} | {paper_txt} | " + " | ".join(cells) + " |")
        for key, src in STRUCTURE.items():
            cells = []
            for n in names:
                v = readings[n].get(key)
                if v is not True:
                    misses[n].append(key)
                cells.append("—" if v is None else "yes" if v else "**no**")
            lines.append(f"| {src} | yes | " + " | ".join(cells) + " |")
        for key, lab in (("hopf_window_bifurcations", "n = 1 bifurcations, [0.9, 1.3] x onset, zeta_g 0.05"),
                         ("hopf_window_bifurcations_z005", "the same at zeta_g 0.005"),
                         ("k0", "k0 [N/m]"), ("omega0", "omega0 [rad/s]"),
                         ("flips_z005", "flips of the n = 1 branch in the window, zeta_g 0.005"),
                         ("flips_n2_z005", "flips of the n = 2 branches in the window"),
                         ("cascade_window", "cascade window Omega1 (n1 Omega1 in 0.8-1.5)")):
            lines.append(f"| {lab} | | " + " | ".join(_cell(readings[n].get(key)) for n in names) + " |")
        res.findings.append(
            f"**Fit.** Reading G keeps x_c = Cr and lets gravity act at an angle theta to the line "
            f"of action, the weight balance at M20 = 0.0163 holding for its part along the line "
            f"(k0 = m1 g cos theta / (0.0163 Cr)). theta fitted to the onset 0.195: "
            f"**theta = {math.degrees(theta):.3f} deg** (onset {fmt(fitj['onset'], 6)}; the "
            f"opposite sign, -{math.degrees(theta):.3f} deg, gives {fmt(fitj.get('onset_minus'))}: "
            f"the two bearings' coefficients are not symmetric about the line of action, left "
            f"panel). " + (
                f"The tooth count is the second fitted number, to the first doubling of Fig. 11 "
                f"(0.08-0.1): the mesh-frequency relation n1 Omega1 = const of the cascade "
                f"predicts n1 = {nominal} x {fmt(flip32)} / {fmt(mid)} = {fmt(n1_rel, 3)} from the "
                f"n1 = {nominal} run; of the candidates {', '.join(str(n) for n in others)} "
                f"measured, n1 = {best} fits best." if best is not None and n1_rel is not None
                else "The tooth count was not fitted in this run (no cascade measured or no "
                     "candidates besides the nominal)."))
        res.findings.append("Residuals, every printed speed (ratio = gearfmu / paper, the middle "
                            f"of an interval; \"within\": within {SHIP_TOL:.0%} of the number, or "
                            f"inside the interval widened by {SHIP_TOL:.0%}):\n\n" + "\n".join(lines))
        short = {"stable_below_hopf": "the stable n = 1 window before the Hopf point (Fig. 4(c))",
                 "stable_below_hopf_z005": "the stable periodic orbit before the Hopf point (Fig. 12(a))",
                 "hopf": "the Hopf point 0.198 (zeta_g 0.05)",
                 "hopf_z005": "the Hopf point 0.19-0.1963 (zeta_g 0.005, Fig. 12)",
                 "flip1_z005": "the first doubling 0.08-0.1 (Fig. 11)",
                 "flip2_z005": "the second doubling 0.1-0.1053 (Fig. 11)"}
        consistent = [n for n in names if not misses[n]
                      and all(readings[n].get(k) is not None for k in KEYS)]
        numbers_ok = [n for n in names if not [k for k in misses[n] if k in KEYS]]
        if consistent:
            verdict = (f"**Verdict: consistent.** theta = {math.degrees(theta):.3f} deg with n1 = "
                       f"{consistent[0]} reproduces every printed speed within {SHIP_TOL:.0%}.")
        else:
            def missed(n):
                return ", ".join(short.get(k, k) + (" (not measured)" if k in unmeasured[n] else "")
                                 for k in misses[n])
            parts = "; ".join(f"n1 = {n}" + (" (theta only, one free number)" if n == nominal
                                            else " (theta and n1, two free numbers)" if n == best else "")
                              + " misses " + missed(n) for n in names)
            verdict = ("**Verdict: no second parameter set is shipped.** No reading tried "
                       f"reproduces what the paper prints (its speeds within {SHIP_TOL:.0%}, and "
                       f"the stable n = 1 motion that its Hopf point ends): {parts}.")
            for n in numbers_ok:
                if n != nominal:
                    verdict += (f" n1 = {n} puts every printed speed within {SHIP_TOL:.0%}, but its "
                                f"n = 1 orbit is flip-unstable from the first doubling "
                                f"({fmt(readings[n].get('flip1_z005'))}) through the Hopf point.")
            q2, band = [], []
            for n in names:
                d = readings[n]
                f1, f2 = d.get("flip1_z005"), d.get("flip2_z005")
                right = [b["Omega1"] for b in d.get("hopf_window_bifurcations_z005") or ()
                         if b["kind"] == "flip" and b["period_multiple"] == 1]
                if n != nominal and f1 and f2 and right:
                    q2.append(f2 / f1)
                    band.append(right[0] / f1)
            if q2:
                lo2 = PAPER["flip2_z005"][1][0]
                need = max(band) * lo2 / min(q2)
                verdict += (
                    f" Why: for every tooth count measured ({', '.join(str(n) for n in others)}) the "
                    f"second doubling sits at {min(q2):.3f}-{max(q2):.3f} times the first, and the "
                    f"right flip that ends the cascade (the mesh's principal parametric resonance, "
                    f"zeta_g = 0.005) at {min(band):.3f}-{max(band):.3f} times the first: mesh-side ratios "
                    f"that n1 does not change (theta is fixed by the onset). A second doubling at the "
                    f"paper's {fmt(lo2)} or above then puts the right flip at {fmt(need)} or above, "
                    f"beyond the Hopf point near 0.196: the cascade of Fig. 11 and the stable n = 1 "
                    f"motion before the Hopf point (Figs. 4(c), 12(a)) exclude each other here.")
        res.findings.append(verdict)
        res.numbers["consistent"] = consistent
        for n in names:
            d = readings[n]
            res.headline.append(Headline(
                0.55, "speed scale: gravity-angle reading (docs/calibration.md section 5)",
                f"theta = {math.degrees(theta):.2f} deg, n1 = {n}: onset {fmt(d.get('onset'))}, "
                f"Hopf {fmt(d.get('hopf'))}, first doubling {fmt(d.get('flip1_z005'))}",
                "onset 0.195, Hopf 0.198, first doubling 0.08-0.1",
                "misses: " + (", ".join(short.get(k, k) for k in misses[n]) or "nothing"),
                group="speed scale: gravity-angle reading (docs/calibration.md section 5)"))
