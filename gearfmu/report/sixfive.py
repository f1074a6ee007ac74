"""Study kind 'six_vs_five' (Fig. 3): the six-DOF model (free rotation, eq. 12) with a
speed-dependent load against the five-DOF model (prescribed speed, eq. 18); the paper's two
limits: U1 as Omega1 -> 0, and the two models as alpha -> 0."""
from __future__ import annotations

import math

import numpy as np

from gearfmu.report.common import (COLORS, Headline, failed_points, fmt, new_figure, paper_value,
                                  save_png, sweep_rows)
from gearfmu.report.execute import Job, JobFailure, Plan, SweepTask
from gearfmu.report.kinds import Kind
from gearfmu.report.points import SixFivePoint


def job_stationary_position(params, Omega1s, at=()):
    """The stationary position of the driving-gear centre against speed: U1 = u1/Cr, V1 =
    v1/Cr (total displacements from the bearing centre, the paper's U1 of Fig. 3) and the
    eccentricity ratios of both journals (rows ``(Omega1, U1, V1, eps1, eps2)`` at ``Omega1s``,
    and at the speeds ``at``) of the static equilibrium of eq. (18) at each speed
    (:meth:`gearfmu.models.gearpair.GearPair5.static_state`: both journals at equilibrium
    under weight and static tooth load)."""
    from gearfmu.models.gearpair import GearPair5

    Cr = params.clearance

    def row(Om):
        x = GearPair5(params, omega1=float(Om) * params.omega0).static_state()
        return (float(Om), float(x[0] / Cr), float(x[1] / Cr), float(math.hypot(x[0], x[1]) / Cr),
                float(math.hypot(x[3], x[4]) / Cr))

    return {"rows": [row(v) for v in Omega1s], "at": [row(v) for v in at]}


def _slope(x, y):
    """Least-squares slope of log y against log x (None with fewer than 2 positive pairs)."""
    xy = [(a, b) for a, b in zip(x, y) if a > 0 and b > 0]
    if len(xy) < 2:
        return None
    lx, ly = np.log([a for a, _ in xy]), np.log([b for _, b in xy])
    return float(np.polyfit(lx, ly, 1)[0])


class SixVsFive(Kind):
    """Fig. 3: six- against five-DOF model with a speed-dependent load (module docstring)."""

    def plan(self, sc):
        o = sc.study
        M20 = sc.base["torque"]["M20"]
        plan = Plan()
        for a in o["alpha"]:
            plan.sweeps[f"alpha={a:g}"] = SweepTask(
                SixFivePoint(sc.params, M20, a, o["transient"], o["record"]), o["Omega1"],
                continuation=False)
            if o["low"]:
                lo = o["low"]
                plan.sweeps[f"low:alpha={a:g}"] = SweepTask(
                    SixFivePoint(sc.params, M20, a, lo["transient"], lo["record"]), lo["Omega1"],
                    continuation=False)
        if o["alpha_limit"]:
            al = o["alpha_limit"]
            for a in al["alpha"]:
                plan.sweeps[f"limit:alpha={a:g}"] = SweepTask(
                    SixFivePoint(sc.params, M20, a, al["transient"], al["record"], alpha0=True),
                    al["Omega1"], continuation=False)
        if o["stationary"]:
            st = o["stationary"]
            lo, hi = st["Omega1_range"]
            grid = tuple(float(x) for x in np.geomspace(lo, hi, st["num"]))
            low = tuple(o["low"]["Omega1"]) if o["low"] else (min(o["Omega1"]),)
            plan.jobs["stationary"] = Job(job_stationary_position, (sc.params, grid, low),
                                          f"{sc.name}: stationary position")
        return plan

    def finish(self, sc, jobs, sweeps, out_dir, res):
        o = sc.study
        extra = bool(o["low"] or o["stationary"] or o["alpha_limit"])
        fig, axes = new_figure(2, 2 if extra else 1, (12.5 if extra else 7.5, 8.0))
        failed, worst = [], []
        main = [a for a in o["alpha"]]
        for i, a in enumerate(main):
            key = f"alpha={a:g}"
            col = COLORS[(i + 1) % len(COLORS)]
            rows, labels = [], {}
            for k in (f"low:{key}", key):
                sw = sweeps.get(k)
                if sw is None:
                    continue
                if isinstance(sw, JobFailure):
                    failed.append(f"{k}: {sw}")
                    continue
                rows += [(v, r) for v, r, lab, ok, _ in sweep_rows(sw) if ok]
                labels.update({v: lab for v, r, lab, ok, _ in sweep_rows(sw) if ok})
                bad = failed_points(sw)
                if bad:
                    failed.append(f"{k}: {len(bad)} points failed: " + "; ".join(bad[:3]))
            rows.sort(key=lambda t: t[0])
            x = [v for v, _ in rows]
            for ax, q in zip(axes[:, 0], ("U1", "V1")):
                ax.plot(x, [r[f"{q}_5"] for _, r in rows], "-", color=col, lw=1.2,
                        label=f"{key}: five-DOF (eq. 18)")
                ax.plot(x, [r[f"{q}_6"] for _, r in rows], "o", color=col, ms=4, mfc="none",
                        label=f"{key}: six-DOF (eq. 12)")
            if rows:
                dU = max(abs(r["U1_6"] - r["U1_5"]) for _, r in rows)
                dV = max(abs(r["V1_6"] - r["V1_5"]) for _, r in rows)
                dw = max(abs(r["speed_ratio"] - 1) for _, r in rows)
                med = float(np.median([abs(r["U1_6"] - r["U1_5"]) for _, r in rows]))
                worst_at = max(rows, key=lambda t: abs(t[1]["U1_6"] - t[1]["U1_5"]))[0]
                worst.append((key, dU, dV, med, dw, worst_at, labels.get(worst_at, "")))
                res.numbers[key] = {"max_dU1": dU, "max_dV1": dV, "median_dU1": med,
                                    "max_speed_dev": dw, "points": len(rows),
                                    "U1_lowest": (rows[0][0], rows[0][1]["U1_6"], rows[0][1]["U1_5"])}
        for ax, q in zip(axes[:, 0], ("U1", "V1")):
            ax.set_ylabel(f"max |{q}| ({q[0].lower()}1 / Cr)")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, ncol=2)
        axes[0, 0].set_title("(a) response diagram of U1: six-DOF (points) on five-DOF (lines)", fontsize=9)
        axes[1, 0].set_title("(b) response diagram of V1", fontsize=9)
        axes[1, 0].set_xlabel("mean speed Omega1 = omega1 / omega0")
        if extra:
            self._stationary(sc, jobs, sweeps, axes[0, 1], res, failed)
            self._alpha_limit(sc, sweeps, axes[1, 1], res, failed)
        fig.suptitle(sc.title, fontsize=10)
        res.figures.append(save_png(fig, out_dir, sc.name))
        for key, dU, dV, med, dw, at, lab in worst:
            res.findings.append(
                f"**{key}** (M10 = M20 + alpha Omega2^2 makes each speed steady): six- and five-DOF "
                f"max |U1| differ by at most {fmt(dU, 2)} Cr (median {fmt(med, 2)}; largest at Omega1 = "
                f"{fmt(at)}, where the five-DOF motion is {lab or 'unclassified'}), max |V1| by "
                f"{fmt(dV, 2)} Cr; the six-DOF mean speed stays within {fmt(dw, 2)} of the set speed.")
        if failed:
            res.fail("; ".join(failed), partial=bool(worst))
        if worst and "coincide" in sc.paper:
            med = max(w[3] for w in worst)
            lim = res.numbers.get("alpha_limit")
            w = max(worst, key=lambda t: t[1])
            txt = (f"max |U1| differ by a median {fmt(med, 2)} Cr over the speeds (the largest of the "
                   f"alphas' medians), at worst {fmt(w[1], 2)} Cr ({w[0]}, Omega1 = {fmt(w[5])}, "
                   f"{w[6] or 'unlabelled'} five-DOF motion)")
            note = ("the largest differences at fixed alpha are in irregular (chaotic or "
                    "quasi-periodic) ranges, where a long-time maximum is not unique")
            if lim and lim.get("slope") is not None:
                txt += (f"; as alpha -> 0 (alpha = {fmt(lim['alpha'][:3])}, periodic motions) the difference "
                        f"from the five-DOF model at alpha = 0 falls as alpha^{lim['slope']:.2f} over these, the one "
                        f"from the five-DOF model at the same torques stays at a floor of "
                        f"{fmt(min(lim['max_d_same_U1']), 2)} Cr (slope {lim['slope_same_U1']:+.2f})")
                note = ("the floor is what eq. (18) drops at any alpha (the vibratory rotation in the mesh "
                        "phase and the journal speed); " + note)
            res.headline.append(Headline(15, "six-DOF (free rotation) against five-DOF model, alpha > 0 "
                                         "(Fig. 3)", txt, paper_value(sc, "coincide"), note))
        st = res.numbers.get("stationary")
        if st and "U1_limit" in sc.paper:
            res.headline.append(Headline(15.1, "U1 as Omega1 -> 0 (Fig. 3)",
                                         f"stationary U1 = {fmt(st['U1_at_lowest'], 3)} at Omega1 = "
                                         f"{fmt(st['lowest'])} (~ Omega1^{fmt(st['slope'], 2)}); "
                                         f"dynamic max |U1| {fmt(st['dynamic_lowest'], 3)} at "
                                         f"{fmt(st['dynamic_at'])}", paper_value(sc, "U1_limit"),
                                         "the limit holds for the stationary position, slowly: the "
                                         "journal sinks along the load as the film's capacity vanishes"))

    def _stationary(self, sc, jobs, sweeps, ax, res, failed):
        """Panel (c): U1 as Omega1 -> 0 (log speed axis)."""
        job = jobs.get("stationary")
        if isinstance(job, JobFailure):
            failed.append(f"stationary position: {job}")
        elif isinstance(job, dict):
            R = np.array(job["rows"])
            ax.semilogx(R[:, 0], R[:, 1], "-", color="k", lw=1.5, label="U1, stationary position (eq. 18)")
            ax.semilogx(R[:, 0], -R[:, 2], "--", color="k", lw=1.0, label="-V1, stationary position")
            lowest = R[R[:, 0] <= R[0, 0] * 10.0 * (1 + 1e-9)]     # the lowest decade
            s = _slope(lowest[:, 0], lowest[:, 1])
            res.numbers["stationary"] = {"rows": job["rows"], "slope": s, "lowest": float(R[0, 0]),
                                         "U1_at": {v: u for v, u, *_ in job["at"]},
                                         "eps2_at": {v: e2 for v, u, v1, e1, e2 in job["at"]},
                                         "U1_at_lowest": float(R[0, 1]),
                                         "U1_max": float(R[:, 1].max()),
                                         "Omega1_at_max": float(R[int(np.argmax(R[:, 1])), 0])}
        dyn = []
        for i, a in enumerate(sc.study["alpha"]):
            pts = []
            for k in (f"low:alpha={a:g}", f"alpha={a:g}"):
                sw = sweeps.get(k)
                if sw is not None and not isinstance(sw, JobFailure):
                    pts += [(v, r["U1_6"]) for v, r, lab, ok, _ in sweep_rows(sw) if ok]
            pts.sort()
            if pts:
                ax.semilogx([v for v, _ in pts], [u for _, u in pts], "o", ms=3.5, mfc="none",
                            color=COLORS[(i + 1) % len(COLORS)], label=f"max |U1|, six-DOF, alpha = {a:g}")
                dyn.append(pts[0])
        if dyn and "stationary" in res.numbers:
            v0 = min(v for v, _ in dyn)
            low = [u for i, a in enumerate(sc.study["alpha"]) for k in (f"low:alpha={a:g}",)
                   if sweeps.get(k) is not None and not isinstance(sweeps[k], JobFailure)
                   for v, r, lab, ok, _ in sweep_rows(sweeps[k]) if ok for u in (r["U1_6"],)]
            low = low or [u for _, u in dyn]
            res.numbers["stationary"].update(dynamic_at=v0, dynamic_lowest=max(u for v, u in dyn if v == v0),
                                             dynamic_min=min(low), dynamic_max=max(low))
        ax.set_xlabel("Omega1 (log scale)")
        ax.set_ylabel("U1 = u1 / Cr, -V1 = -v1 / Cr")
        ax.set_title("(c) U1 as Omega1 -> 0: stationary position and max |U1|", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        st = res.numbers.get("stationary")
        if st:
            R = st["rows"]
            ten = min(R, key=lambda r: abs(math.log(r[0] / (10 * st["lowest"]))))
            holds = st["slope"] is not None and st["slope"] > 0 and st["U1_at_lowest"] < 0.5 * st["U1_max"]
            txt = (f"**U1 as Omega1 -> 0** (panel (c); U1 = u1/Cr is the total horizontal displacement "
                   f"of the driving-gear centre from its bearing centre, as the paper defines it): the "
                   f"stationary position (static equilibrium of eq. 18 under weight and static tooth "
                   f"load) has U1 = {fmt(st['U1_max'], 3)} at Omega1 = {fmt(st['Omega1_at_max'], 3)}, "
                   f"{fmt(ten[1], 3)} at {fmt(ten[0], 2)} and {fmt(st['U1_at_lowest'], 3)} at "
                   f"{fmt(st['lowest'])}, about as Omega1^{fmt(st['slope'], 2)} over the lowest decade, "
                   f"while -V1 reaches {fmt(-R[0][2], 4)}: "
                   + ("the limit holds, slowly. Physically the film's load capacity vanishes with "
                      "the speed, so the journal sinks towards the clearance circle along the static "
                      "load (eccentricity ratio -> 1, attitude angle -> 0); that load (tooth load minus "
                      "weight) acts along the line of action y, so the horizontal U1 -> 0 and |V1| -> 1."
                      if holds else "the limit is not reached in this range."))
            if st.get("dynamic_at") is not None:
                at = st["dynamic_at"]
                e2 = st.get("eps2_at", {}).get(at)
                txt += (f" The long-time response reaches down to Omega1 = {fmt(at)} (max |U1| "
                        f"{fmt(st['dynamic_lowest'], 3)}, against the stationary "
                        f"{fmt(st.get('U1_at', {}).get(at), 3)}; the film model is used to an "
                        f"eccentricity ratio of {fmt(sc.params.eps_contact, 4)}"
                        + (f", the driven-gear journal sitting at {fmt(e2, 4)} there" if e2 else "")
                        + "): in the integrated range max |U1| stays between "
                        f"{fmt(st['dynamic_min'], 3)} and {fmt(st['dynamic_max'], 3)}, so the fall to "
                        "zero happens below the speeds a long-time run reaches.")
            res.findings.append(txt)

    def _alpha_limit(self, sc, sweeps, ax, res, failed):
        """Panel (d): six-DOF at alpha against the five-DOF model at the same torques, and
        against the five-DOF model of the rest of the study (alpha = 0), as alpha decreases."""
        al = sc.study["alpha_limit"]
        if not al:
            ax.set_visible(False)
            return
        per = {}                  # Omega1 -> [(alpha, dU same torques, dV, dU vs alpha 0, dV, label)]
        for a in al["alpha"]:
            sw = sweeps.get(f"limit:alpha={a:g}")
            if sw is None or isinstance(sw, JobFailure):
                failed.append(f"alpha limit, alpha = {a:g}: {sw}")
                continue
            for v, r, lab, ok, _ in sweep_rows(sw):
                if ok:
                    per.setdefault(v, []).append(
                        (a, abs(r["U1_6"] - r["U1_5"]), abs(r["V1_6"] - r["V1_5"]),
                         abs(r["U1_6"] - r["U1_50"]), abs(r["V1_6"] - r["V1_50"]), lab))
        for rows in per.values():
            rows.sort()
        periodic = {v: rows for v, rows in per.items() if all(x[5].startswith("period-") for x in rows)}
        use = periodic or per
        for i, (v, rows) in enumerate(sorted(use.items())):
            col = COLORS[(i + 1) % len(COLORS)]
            A = [x[0] for x in rows]
            ax.loglog(A, [max(x[3], 1e-12) for x in rows], "o-", color=col,
                      label=f"|dU1| vs five-DOF at alpha = 0, Omega1 = {v:g} ({rows[0][5]})")
            ax.loglog(A, [max(x[1], 1e-12) for x in rows], "s--", color=col, mfc="none",
                      label=f"|dU1| vs five-DOF, same torques, Omega1 = {v:g}")
        from matplotlib.ticker import NullFormatter
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("alpha (eq. 27)")
        ax.set_ylabel("|six-DOF - five-DOF| of max |U1| (/ Cr)")
        ax.set_title("(d) the six-DOF model as alpha -> 0", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=6)
        alphas = sorted({x[0] for rows in use.values() for x in rows})

        def worst(j):
            return [max(x[j] for rows in use.values() for x in rows if x[0] == a) for a in alphas]

        d = {"same_U1": worst(1), "same_V1": worst(2), "zero_U1": worst(3), "zero_V1": worst(4)}
        # the limit alpha -> 0: the slope over the three smallest alphas (all of them: the
        # whole range, where the response is no longer linear in the torque change at large alpha)
        k3 = min(3, len(alphas))
        sl = {k: _slope(alphas[:k3], v[:k3]) for k, v in d.items()}
        sl_all = {k: _slope(alphas, v) for k, v in d.items()}
        res.numbers["alpha_limit"] = {"alpha": alphas, "speeds": sorted(use), "periodic_only": bool(periodic),
                                      **{f"max_d_{k}": v for k, v in d.items()},
                                      **{f"slope_{k}": v for k, v in sl.items()}, "slope": sl["zero_U1"],
                                      **{f"slope_all_{k}": v for k, v in sl_all.items()},
                                      "per_speed": {float(v): [x[:5] for x in rows] for v, rows in per.items()}}
        if not alphas:
            return

        def trend(s):
            if s is None:
                return "no trend"
            return (f"falls as alpha^{s:.2f}" if s > 0.5 else f"does not fall with alpha (slope {s:+.2f}): a floor")

        res.findings.append(
            f"**As alpha -> 0** (panel (d); alpha = {fmt(alphas)} at Omega1 = {fmt(sorted(use))}"
            + (", where the motion is periodic at every alpha" if periodic else ", not all periodic") + "). "
            "Against the five-DOF model of the rest of the study (alpha = 0, M10 = M20) the largest "
            "difference of max |U1| is " + ", ".join(fmt(x, 2) for x in d["zero_U1"]) + " Cr and of max |V1| "
            + ", ".join(fmt(x, 2) for x in d["zero_V1"]) + f" Cr: it {trend(sl['zero_U1'])} (U1; slope of log "
            f"difference against log alpha over the {k3} smallest alphas {fmt(sl['zero_U1'], 3)}, V1 "
            f"{fmt(sl['zero_V1'], 3)}; over all of them {fmt(sl_all['zero_U1'], 3)} and "
            f"{fmt(sl_all['zero_V1'], 3)}); the "
            "torque difference alpha Omega2^2 between the two loadings is linear in alpha: the "
            "paper's limit. Against "
            "the five-DOF model at the same torques the difference is " + ", ".join(fmt(x, 2) for x in d["same_U1"])
            + f" Cr (U1): it {trend(sl['same_U1'])}; what remains are the terms eq. (18) neglects "
            "whatever alpha (section 3), the vibratory rotation theta1 in the mesh phase n1 phi1 and in the journal speed (the "
            "rigid-body rotation I1 phi1''/R1 + I2 phi2''/R2 = M1/R1 - M2/R2 sees the vibration only "
            "through alpha psi2'^2).")
