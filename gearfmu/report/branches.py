"""Study kind 'branches': frequency-response diagrams (paper Figs. 4, 8)."""
from __future__ import annotations

import numpy as np

from gearfmu.report.common import (
    COLORS,
    YLABELS,
    Headline,
    bif_legend,
    bifs_text,
    failed_points,
    first_hopf,
    fmt,
    new_figure,
    paper_value,
    plot_branch_data,
    save_png,
    sweep_rows,
)
from gearfmu.report.execute import Job, JobFailure, Plan, SweepTask
from gearfmu.analysis.diagram import HALVED, job_branches
from gearfmu.report.hopf import hopf_headline, hopf_text, plot_hopf_branch
from gearfmu.report.jobs import convergence, job_force_history, job_hopf_branch
from gearfmu.report.kinds import Kind, whirl_plan, whirl_summary
from gearfmu.report.points import ResponsePoint
from gearfmu.scenario.study import MEASURES


class Branches(Kind):
    """Frequency-response diagrams (module docstring)."""

    def plan(self, sc):
        o = sc.study
        lo, _ = o["Omega1_range"]
        plan = Plan()
        for i, c in enumerate(sc.curves):
            co = c.options
            if co["method"] == "integration":
                plan.sweeps[f"curve{i}"] = SweepTask(
                    ResponsePoint(c.params, co["transient"], co["record"]), co["speeds"],
                    directions=("up",), continuation=True)
            else:
                starts = co["starts"] or o["starts"] or (lo,)
                plan.jobs[f"curve{i}"] = Job(job_branches, (c.params, o["Omega1_range"],
                                                            tuple(starts), o["max_period_multiple"],
                                                            co["linearised"]),
                                             f"{sc.name}: {c.label}")
        for v in o["force_insets"] or ():
            plan.jobs[f"force{v!r}"] = Job(job_force_history, (sc.curves[0].params, v),
                                           f"{sc.name}: mesh force at {v:g}")
        if o["convergence"]:
            c = sc.curves[_checked_curve(sc)]
            starts = c.options["starts"] or o["starts"] or (lo,)
            plan.jobs["converged"] = Job(job_branches, (c.params, o["Omega1_range"], tuple(starts),
                                                        o["max_period_multiple"], c.options["linearised"],
                                                        HALVED), f"{sc.name}: halved tolerances")
        whirl_plan(sc, o, sc.curves[0].params, plan)
        hb = o.get("hopf_branch")
        if hb:
            plan.jobs["hopf"] = Job(job_hopf_branch, (sc.curves[0].params, hb["bracket"],
                                                      hb["Omega1_max"], hb["ds_max"],
                                                      hb["max_points"], hb["max_U1"]),
                                    f"{sc.name}: periodic orbits from the Hopf point")
        return plan

    def finish(self, sc, jobs, sweeps, out_dir, res):
        o = sc.study
        keys = o["plot"]
        zoom = bool(o["inset"])
        fig, axes = new_figure(len(keys) + zoom, 1, (7.5, 2.6 + 2.4 * (len(keys) + zoom)), sharex=not zoom)
        if zoom:                                  # the zoom is a panel of its own, below
            inset, axes = axes[-1, 0], axes[:-1]
        else:
            inset = None
        main = None
        failed = []
        nums = res.numbers
        ci = 0
        for i, c in enumerate(sc.curves):
            co = c.options
            color = "0.55" if co["reference"] else COLORS[ci % len(COLORS)]
            ci += not co["reference"]
            key = f"curve{i}"
            if co["method"] == "integration":
                sw = sweeps[key]
                if isinstance(sw, JobFailure):
                    failed.append(f"{c.label}: {sw}")
                    continue
                rows = [(v, r) for v, r, lab, ok, _ in sweep_rows(sw) if ok]
                bad = failed_points(sw)
                if bad:
                    failed.append(f"{c.label}: {len(bad)} points failed: " + "; ".join(bad[:3]))
                for ax, k in zip(axes[:, 0], keys):
                    ax.plot([v for v, _ in rows], [r[k] for _, r in rows], "o", ms=3.5, mfc="none",
                            color=color, label=f"{c.label} (long-time integration)")
                nums[c.label] = {"integration": [(v, {k: r[k] for k in MEASURES}) for v, r in rows]}
                res.findings.append(
                    f"**{c.label}** (long-time integration, {len(rows)} speeds, forcing period "
                    f"{'one revolution' if c.params.unbalance1 > 0 else 'T_M'}): max |U1| "
                    f"{fmt(min(r['U1_amp'] for _, r in rows) if rows else None)} to "
                    f"{fmt(max(r['U1_amp'] for _, r in rows) if rows else None)}; motions "
                    + label_runs([(v, lab) for v, r, lab, ok, _ in sweep_rows(sw) if ok]) + ".")
                continue
            d = jobs[key]
            if isinstance(d, JobFailure):
                failed.append(f"{c.label}: {d}")
                continue
            for ax, k in zip(axes[:, 0], keys):
                plot_branch_data(ax, d, k, color, c.label, thin=co["reference"],
                                  marks=not co["reference"] or len(sc.curves) == 1)
            if inset is not None:
                plot_branch_data(inset, d, keys[0], color, None, thin=co["reference"],
                                  marks=not co["reference"])
            if o["no_stable_ranges"] and not co["reference"]:
                gaps = _no_stable_ranges(d)
                nums.setdefault("no_stable_ranges", {})[c.label] = gaps
                for ax in axes[:, 0]:
                    for a, b in gaps:
                        ax.axvspan(a, b, color=color, alpha=0.12, lw=0)
                res.findings.append(
                    f"**{c.label}**: speed ranges with no stable periodic motion among the computed "
                    f"branches (n <= {o['max_period_multiple']}; shaded): "
                    + (", ".join(f"[{fmt(a)}, {fmt(b)}]" for a, b in gaps) or "none") + ".")
            if main is None and not co["reference"]:
                main = (c, d)
            nums[c.label] = {"bifurcations": d["bifurcations"], "onset": d["onset"],
                             "half_speed": d["half_speed"], "covered": d["covered"],
                             "hopf": first_hopf(d), "peak_mesh_force": _peak_force(d)}
            res.findings.append(self._curve_text(c, d, "F_mesh_max" in keys))
        if main is None:                     # only reference curves: the first of them
            main = next(((c, jobs[f"curve{i}"]) for i, c in enumerate(sc.curves)
                         if isinstance(jobs.get(f"curve{i}"), dict)), None)
        whirl = None
        if o.get("whirl_sweep"):
            sw = sweeps["whirl"]
            if isinstance(sw, JobFailure):
                failed.append(f"whirl sweep: {sw}")
            else:
                onset = nums.get(sc.curves[0].label, {}).get("onset")
                whirl = whirl_summary(sw, onset)
                nums["whirl_sweep"] = whirl
                for br, m, col in (("up", "^", "tab:blue"), ("down", "v", "tab:red")):
                    rows = [(v, r) for v, r, lab, ok, _ in sweep_rows(sw, br) if ok]
                    for ax, k in zip(axes[:, 0], keys):
                        ax.plot([v for v, _ in rows], [r[k] for _, r in rows], m, ms=4, color=col,
                                mfc="none", label=f"integration, speed {br}")
                res.findings.append(self._whirl_text(whirl, onset))
        hopf = jobs.get("hopf")
        if isinstance(hopf, JobFailure):
            failed.append(f"branch from the Hopf point: {hopf}")
            hopf = None
        if hopf is not None:
            nums["hopf_branch"] = hopf
            for ax, k in zip(axes[:, 0], keys):
                plot_hopf_branch(ax, hopf, k)
            res.findings.append(hopf_text(hopf, whirl, None if isinstance(sweeps.get("whirl"), JobFailure)
                                          else sweeps.get("whirl")))
        for ax, k in zip(axes[:, 0], keys):
            ax.set_ylabel(YLABELS[k])
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("Omega1 = omega1 / omega0")
        axes[0, 0].set_title(sc.title, fontsize=10)
        fi = [jobs.get(f"force{v!r}") for v in o["force_insets"] or ()]
        for v, x in zip(o["force_insets"] or (), fi):
            if isinstance(x, JobFailure):
                res.fail(f"mesh-force inset at {v:g}: {x}")
        fi = [x for x in fi if isinstance(x, dict)]
        if fi:
            k = len(fi)
            for j, h in enumerate(fi):
                ia = axes[0, 0].inset_axes([0.04 + j * 0.96 / k, 0.6, 0.96 / k - 0.05, 0.33])
                ia.plot(h["t"], h["F"], lw=0.8, color="k")
                ia.axhline(1.0, color="tab:red", lw=0.5, ls=":")
                ia.set_title(f"Omega1 = {h['Omega1']:g} ({'stable' if h['stable'] else 'unstable'})",
                             fontsize=6)
                ia.tick_params(labelsize=5)
                ia.set_xlabel("t / T_M", fontsize=5, labelpad=0)
            res.findings.append("Insets: the mesh force over one period of the n = 1 orbit (red dotted: "
                                "its static value 1), at " + "; ".join(
                                    f"{fmt(h['Omega1'])} (peak {fmt(h['F_max'], 3)}, "
                                    f"{'stable' if h['stable'] else 'unstable'}"
                                    + (", shot from the static state: the transient leaves the "
                                       "unstable orbit" if h.get("start") == "static" else "")
                                    + ")" for h in fi) + ".")
        if inset is not None:
            a, b = o["inset"]
            inset.set_xlim(a, b)
            ys = [y for sub in (jobs[f"curve{i}"]["branches"] for i in range(len(sc.curves))
                                if isinstance(jobs.get(f"curve{i}"), dict))
                  for s_ in sub for x, y in zip(s_["rows"]["Omega1"], s_["rows"][keys[0]]) if a <= x <= b]
            if ys:
                inset.set_ylim(min(ys) * 0.95, max(ys) * 1.05)
            for k_, gaps in (nums.get("no_stable_ranges") or {}).items():
                for g0, g1 in gaps:
                    inset.axvspan(g0, g1, color="0.5", alpha=0.15, lw=0)
            inset.set_title(f"zoom of the top panel over Omega1 in [{fmt(a)}, {fmt(b)}] "
                            "(the paper's inset)", fontsize=9)
            inset.set_xlabel("Omega1 = omega1 / omega0")
            inset.set_ylabel(YLABELS[keys[0]])
            inset.grid(alpha=0.3)
        # the legend goes where no inset is
        bif_legend(axes[-1, 0] if (o["force_insets"] and len(axes) > 1) else axes[0, 0],
                   **({"ncol": 1, "loc": "center right"} if hopf is not None else {}))
        res.figures.append(save_png(fig, out_dir, sc.name))
        if o["compare_nonlinearity"]:
            parts = []
            for i, c in enumerate(sc.curves):
                d = jobs.get(f"curve{i}")
                if not isinstance(d, dict):
                    continue
                n1 = [b for b in d["bifurcations"] if b["period_multiple"] == 1 and b["kind"] != "hopf"]
                gaps = _no_stable_ranges(d)
                width = sum(b - a for a, b in gaps if b < (d["onset"] or 1.0))
                amp = max(float(np.max(s_["rows"]["U1_pp"])) for s_ in d["branches"]
                          if s_["period_multiple"] == 1 and s_["rows"]["Omega1"].size)
                nums.setdefault("nonlinearity", {})[c.label] = {
                    "n1_bifurcations": len(n1), "n_sub_branches": sum(s_["period_multiple"] > 1 for s_ in d["branches"]),
                    "unstable_width_below_onset": width, "max_U1_pp": amp}
                parts.append(f"{c.label}: {len(n1)} saddle-nodes and flips on the n = 1 branch, "
                             f"{sum(s_['period_multiple'] > 1 for s_ in d['branches'])} branches of "
                             f"period 2 T_M or more, no stable periodic motion over a total of "
                             f"{fmt(width, 3)} in Omega1 below the onset, largest dynamic |U1| "
                             f"(max - min) {fmt(amp, 3)}")
            if parts:
                res.findings.append("**Non-linear effects compared** (the paper: less forcing "
                                    "weakens them): " + "; ".join(parts) + ".")
        conv = jobs.get("converged")
        if conv is not None:
            d0 = jobs.get(f"curve{_checked_curve(sc)}")
            if isinstance(conv, JobFailure) or not isinstance(d0, dict):
                failed.append(f"convergence check: {conv}")
            else:
                cv = convergence(d0, conv)
                nums["convergence"] = cv
                res.findings.append(
                    f"**Convergence** ({sc.curves[_checked_curve(sc)].label} again with every tolerance, the monodromy's "
                    "difference step and the largest continuation step halved): the "
                    f"{len(cv['moves'])} located bifurcations move by at most {fmt(cv['max_shift'], 2)} "
                    f"in Omega1 ({fmt(cv['max_rel_shift'], 2)} relative)"
                    + (", less than the last of the 4 significant digits reported"
                       if cv["max_rel_shift"] is not None and cv["max_rel_shift"] < 5e-5 else
                       ", more than the 4 significant digits reported: read them to the digits "
                       "that stand") + "; "
                    + ", ".join(f"{k} {fmt(x)}: {s:+.1e}" for k, n, x, s in cv["moves"] if n == 1)
                    + (f"; not found again: {', '.join(f'{k} (n = {n}) {fmt(x)}' for k, n, x in cv['unmatched'])}"
                       if cv["unmatched"] else "") + ".")
        if failed:
            res.fail("; ".join(failed), partial=bool(main or whirl or hopf))
        self._headline(sc, res, main, whirl, hopf)

    @staticmethod
    def _curve_text(c, d, mesh_force=False):
        n1 = [b for b in d["bifurcations"] if b["period_multiple"] == 1]
        name = "" if c.label == "this set" else f"**{c.label}**: "
        txt = f"{name}n = 1 branch: {bifs_text(n1)}"
        h = first_hopf(d)
        if h is not None and h.get("frequency_over_Omega1") is not None:
            txt += f" (emerging frequency {fmt(h['frequency_over_Omega1'], 3)} Omega1)"
        cov = ", ".join(f"[{fmt(a)}, {fmt(b)}]" for a, b in d["covered"])
        txt += f"; followed over {cov}"
        higher = [b for b in d["bifurcations"] if b["period_multiple"] > 1]
        subs = [s for s in d["branches"] if s["period_multiple"] > 1]
        if subs:
            txt += (f"; {len(subs)} branch(es) of period 2 T_M or more born at flips, spanning "
                    + ", ".join(f"[{fmt(s['lam_min'])}, {fmt(s['lam_max'])}]" for s in subs))
            if higher:
                txt += f" ({bifs_text(higher)} on them)"
        if d["onset"] is not None:
            txt += f"; linearised onset {fmt(d['onset'])}"
        win = _stable_window(d)
        if win is not None:
            txt += f"; stable n = 1 window between the last flip and the Hopf: [{fmt(win[0])}, {fmt(win[1])}]"
        if mesh_force:
            pk = _peak_force(d)
            lo = min((float(np.nanmin(x["rows"]["F_mesh_max"])) for x in d["branches"]
                      if x["period_multiple"] == 1), default=float("nan"))
            if pk is not None:
                txt += (f"; peak mesh force on the stable n = 1 motions {fmt(pk[0], 3)} M10/R1 (at "
                        f"{fmt(pk[1])}), {fmt(h['F_mesh_max'], 3) if h else 'n/a'} at the Hopf point, "
                        f"never below {fmt(lo, 3)} on the n = 1 branch")
        if d["errors"]:
            txt += " (" + "; ".join(d["errors"]) + ")"
        return txt + "."

    @staticmethod
    def _whirl_text(w, onset):
        s = (f"**Periodic (whirl) motions by integration** up and down in speed (steps "
             f"{fmt(w['spacing'], 2)}): settled periodic motions are found from {fmt(w['first_up'])} "
             f"going up and down to {fmt(w['last_down'])} going down; linearised onset (Hopf point of "
             f"the constant solutions) {fmt(onset)}. ")
        if w["subcritical"]:
            s += ("A settled periodic motion coexists with the stable constant solution below the "
                  "onset: the Hopf point is subcritical, with hysteresis, as in the paper.")
        else:
            s += ("No settled periodic motion persists below the onset at this resolution: the Hopf "
                  "point is not found subcritical here (any hysteresis is narrower than the step)")
            if w["amp_near_onset"] is not None:
                v, a = w["amp_near_onset"]
                s += (f"; the motion grows steeply, to {fmt(a, 2)} Cr at {fmt(v)}, "
                      f"{fmt(v - onset, 2)} above the onset")
            if w["sqrt_law"] is not None:
                a, spread, n = w["sqrt_law"]
                s += (f"; close above the onset a fit of the settled amplitudes to a sqrt(Omega1 - "
                      f"onset) law gives a = {fmt(a, 3)} with a spread of {fmt(100 * spread, 2)} % over "
                      f"{n} speeds" + (", consistent with a supercritical Hopf point" if spread < 0.05
                                       else ": too scattered to call the Hopf point supercritical; "
                                       "only 'not subcritical at this resolution' is shown"))
            s += "."
        if w["hysteresis"] is not None:
            s += (f" The settled up and down motions differ over [{fmt(w['hysteresis'][0])}, "
                  f"{fmt(w['hysteresis'][1])}] (two coexisting periodic motions).")
        s += f" Largest amplitude {fmt(w['max_amp'], 3)} Cr (distance from the static position)"
        if w["ratio_near_onset"] is not None:
            s += f"; frequency {fmt(w['ratio_near_onset'], 3)} Omega1 just above the onset"
        return s + "."

    def _headline(self, sc, res, main, whirl, hopf=None):
        p = sc.paper
        if main is None:
            return
        c, d = main
        h = first_hopf(d)
        tag = sc.title.split(":")[0]
        who = tag if c.label == "this set" else f"{tag}, {c.label}"
        if "hopf_Omega1" in p:
            on = d["onset"]
            extra = (f"{fmt(100 * (h['Omega1'] / on - 1), 2)} % above the linear onset {fmt(on)}"
                     if h and on else "")
            res.headline.append(Headline(3, f"Hopf point of the periodic branch ({who})",
                                         fmt(h["Omega1"]) if h else "not found", paper_value(sc, "hopf_Omega1"),
                                         extra))
        if "hopf_frequency_ratio" in p:
            res.headline.append(Headline(4, f"frequency of the emerging motion / Omega1 at the Hopf point ({tag})",
                                         fmt(h.get("frequency_over_Omega1"), 3) if h else "not found",
                                         paper_value(sc, "hopf_frequency_ratio"), ""))
        flips = sorted(b["Omega1"] for b in d["bifurcations"] if b["kind"] == "flip"
                       and b["period_multiple"] == 1)
        sns = sorted(b["Omega1"] for b in d["bifurcations"] if b["kind"] == "saddle-node"
                     and b["period_multiple"] == 1)
        M20 = f"M20 = {fmt(sc.base['torque']['M20'], 5)}"
        if "flips" in p:
            res.headline.append(Headline(8, f"{tag} ({M20})", fmt(flips) if flips else "none",
                                         f"{tag}: {paper_value(sc, 'flips')}",
                                         "the flips do not disappear at the highest torque in this set"
                                         if flips and "elim" in str(p["flips"]) else "",
                                         group="flip bifurcations of the n = 1 branch, Omega1"))
        if "saddle_nodes" in p:
            res.headline.append(Headline(8.1, f"{tag} ({M20})", fmt(sns) if sns else "none",
                                         f"{tag}: {paper_value(sc, 'saddle_nodes')}",
                                         _contradicts(p["saddle_nodes"], sns, tag),
                                         group="saddle-node points of the n = 1 branch, Omega1"))
        if "stable_window" in p:
            win = _stable_window(d)
            res.headline.append(Headline(8.2, f"{tag} ({M20})",
                                         f"[{fmt(win[0])}, {fmt(win[1])}]" if win else "none",
                                         f"{tag}: {paper_value(sc, 'stable_window')}",
                                         _contradicts(p["stable_window"], win, tag),
                                         group="stable n = 1 window between the right flip and the Hopf point"))
        if "hopf_trend" in p:
            res.headline.append(Headline(5, M20, fmt(h["Omega1"]) if h else "not found",
                                         paper_value(sc, "hopf_trend"), "",
                                         group="Hopf point against torque (Fig. 4), Omega1"))
        if "peak_mesh_force" in p:
            pk = _peak_force(d)
            res.headline.append(Headline(12, f"peak mesh force / static value M10/R1 on the stable "
                                         f"periodic motions ({who})",
                                         f"{fmt(pk[0], 3)} (at Omega1 = {fmt(pk[1])})" if pk else "n/a",
                                         paper_value(sc, "peak_mesh_force"), ""))
        if "critical_speed" in p:
            parts = []
            for label, nm in res.numbers.items():
                if isinstance(nm, dict) and "onset" in nm:
                    hh = nm["hopf"]
                    parts.append(f"{label}: onset {fmt(nm['onset'])}, Hopf "
                                 f"{fmt(hh['Omega1']) if hh else 'none'}")
            res.headline.append(Headline(9, f"critical speed against viscosity ({tag})",
                                         "; ".join(parts), paper_value(sc, "critical_speed"), ""))
        if "hopf_kind" in p and hopf is not None:
            res.headline.append(hopf_headline(tag, hopf, whirl, paper_value(sc, "hopf_kind")))
        elif "hopf_kind" in p and whirl is not None:
            law = whirl["sqrt_law"]
            res.headline.append(Headline(6, f"Hopf point of the constant solutions ({tag})",
                                         f"at {fmt(d['onset'])} (= linear onset), "
                                         + ("subcritical" if whirl["subcritical"] else
                                            "not subcritical at the sweep's resolution "
                                            f"({fmt(whirl['spacing'], 2)}): no periodic motion below "
                                            "the onset" + (f"; a sqrt(Omega1 - onset) fit of the "
                                                           f"amplitude scatters by {fmt(100 * law[1], 2)} %"
                                                           if law else ""))
                                         + (f"; hysteresis over [{fmt(whirl['hysteresis'][0])}, "
                                            f"{fmt(whirl['hysteresis'][1])}]" if whirl["hysteresis"] else ""),
                                         paper_value(sc, "hopf_kind"),
                                         "" if whirl["subcritical"] else
                                         "a difference: no hysteresis; the amplitude rises so steeply "
                                         "that the motion nears the clearance within 0.01 of the onset"))


def _contradicts(paper_text, ours, tag=""):
    """A note when the paper says something vanishes and this set has it."""
    t = str(paper_text).lower()
    if ours and ("elim" in t or "disappear" in t):
        return f"{tag + ': ' if tag else ''}present in this set, a difference from the paper"
    return ""


def label_runs(pairs):
    """'period-1 0.015-0.03, chaotic 0.031-0.04' from (value, label) in order."""
    out = []
    for v, lab in pairs:
        lab = lab or "?"
        if out and out[-1][0] == lab:
            out[-1][2] = v
        else:
            out.append([lab, v, v])
    return ", ".join(f"{lab} {fmt(a)}" + (f"-{fmt(b)}" if b != a else "") for lab, a, b in out) or "none"


def _peak_force(d):
    """(max F_mesh_max, Omega1) over the stable points of the n = 1 branches."""
    best = None
    for sub in d["branches"]:
        if sub["period_multiple"] != 1:
            continue
        r = sub["rows"]
        ok = np.asarray(r["stable"], bool) & np.isfinite(r["F_mesh_max"])
        if ok.any():
            i = int(np.argmax(np.where(ok, r["F_mesh_max"], -np.inf)))
            if best is None or r["F_mesh_max"][i] > best[0]:
                best = (float(r["F_mesh_max"][i]), float(r["Omega1"][i]))
    return best


def _stable_window(d):
    """Stable n = 1 interval ending at the (first) Hopf point and starting at the flip
    before it, or None."""
    h = first_hopf(d)
    if h is None:
        return None
    flips = [b["Omega1"] for b in d["bifurcations"] if b["kind"] == "flip"
             and b["period_multiple"] == 1 and b["Omega1"] < h["Omega1"]]
    if not flips:
        return None
    return (max(flips), h["Omega1"])


def _no_stable_ranges(d, min_width=1e-4):
    """Speed intervals of the covered range where none of the computed branches (any n) has a
    stable orbit: the complement of the union of their stable runs."""
    runs = []
    for sub in d["branches"]:
        r = sub["rows"]
        x, st = np.asarray(r["Omega1"], float), np.asarray(r["stable"], bool)
        i = 0
        while i < len(x):
            if st[i]:
                j = i
                while j + 1 < len(x) and st[j + 1]:
                    j += 1
                runs.append((float(min(x[i:j + 1])), float(max(x[i:j + 1]))))
                i = j + 1
            else:
                i += 1
    runs.sort()
    merged = []
    for a, b in runs:
        if merged and a <= merged[-1][1] + 1e-9:
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    lo = min(c[0] for c in d["covered"])
    hi = max(c[1] for c in d["covered"])
    gaps, at = [], lo
    for a, b in merged:
        if a - at > min_width:
            gaps.append((at, a))
        at = max(at, b)
    if hi - at > min_width:
        gaps.append((at, hi))
    return gaps


def _checked_curve(sc):
    """Index of the curve the convergence check repeats: the first continuation curve that is
    not the reference, else the first."""
    for i, c in enumerate(sc.curves):
        if c.options["method"] == "continuation" and not c.options["reference"]:
            return i
    return 0
