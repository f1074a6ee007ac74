"""Study kinds 'train_modes' (Table 1) and 'train_response' (Fig. 10): the flexible train."""
from __future__ import annotations

import numpy as np

from gearfmu.report.common import (Headline, failed_points, fmt, new_figure, paper_value, save_png,
                                  sweep_rows)
from gearfmu.report.execute import Job, JobFailure, Plan, SweepTask
from gearfmu.report.jobs import job_train_modes
from gearfmu.report.kinds import Kind
from gearfmu.report.points import TrainFromRestPoint, TrainPoint


def job_train_onset(gyroscopic, Omega1_values):
    """Linear stability of the reduced train against speed: largest real part of the
    eigenvalues (normalised) other than the zero pair of the free rotation."""
    from scipy import linalg

    from gearfmu.models.train import ReducedTrain, TrainParams

    m = ReducedTrain(TrainParams(gyroscopic=gyroscopic))
    w0 = m.params.gear.omega0
    out = []
    for Om in Omega1_values:
        M, C, K = m.linearised(Om * w0)
        n = M.shape[0]
        Mi = np.linalg.inv(M)
        lam = linalg.eigvals(np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])) / w0
        lam = lam[np.abs(lam) > 1e-4]
        i = int(np.argmax(lam.real))
        out.append((float(Om), float(lam[i].real), float(abs(lam[i].imag))))
    onset = None
    for (a, ga, _), (b, gb, _) in zip(out[:-1], out[1:]):
        if ga < 0 <= gb:
            onset = a + (b - a) * (-ga) / (gb - ga)
            break
    return {"growth": out, "onset": onset}


class TrainModes(Kind):
    """Table 1: reduced against complete natural frequencies (module docstring)."""

    def plan(self, sc):
        o = sc.study
        nm = tuple(sorted(set(o["n_modes"]) | {5}))
        return Plan(jobs={"modes": Job(job_train_modes, (o["Omega1"], nm, o["n_report"]),
                                       f"{sc.name}: natural frequencies")})

    def finish(self, sc, jobs, sweeps, out_dir, res):
        o = sc.study
        d = jobs["modes"]
        if isinstance(d, JobFailure):
            return res.fail(str(d), partial=False)
        five = d[5]
        pc = sc.paper.get("table1_complete") or []
        pr = sc.paper.get("table1_reduced") or []
        k = o["n_compare"]
        fig, axes = new_figure(1, 2, (10, 4.2))
        ax = axes[0, 0]
        modes = five["mode"]
        ax.plot(modes, five["complete"], "ks", mfc="none", label="ours: complete")
        ax.plot(modes, five["reduced"], "k+", ms=9, label="ours: reduced (5 modes)")
        if pc:
            ax.plot(np.arange(1, len(pc) + 1), pc, "o", color="tab:red", mfc="none", label="paper: complete")
            ax.plot(np.arange(1, len(pr) + 1), pr, "x", color="tab:red", label="paper: reduced")
        ax.set_xlabel("mode")
        ax.set_ylabel("natural frequency / omega0")
        ax.set_title(f"natural frequencies at Omega1 = {o['Omega1']:g}", fontsize=10)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        ax = axes[0, 1]
        acc = {}
        for n, r in sorted(d.items()):
            rd = np.abs(np.asarray(r["rel_diff"], float))
            ax.semilogy(r["mode"], np.maximum(rd, 1e-12), "o-", ms=3, label=f"ours: {n} modes "
                        f"({r['n_dof_reduced']} DOF)")
            acc[n] = float(rd[:k].max())
        if pc and pr:
            m = min(len(pc), len(pr))
            prd = [abs(pr[i] / pc[i] - 1) if pc[i] else 0.0 for i in range(m)]
            ax.semilogy(np.arange(1, m + 1), np.maximum(prd, 1e-12), "x--", color="tab:red",
                        label="paper (3 digits printed)")
            acc["paper"] = max(prd[:k])
        ax.axvline(k + 0.5, color="0.5", ls=":")
        ax.set_xlabel("mode")
        ax.set_ylabel("|reduced / complete - 1|")
        ax.set_ylim(1e-10, 1)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
        fig.suptitle(sc.title, fontsize=10)
        res.figures.append(save_png(fig, out_dir, sc.name))
        res.numbers.update({"accuracy": acc, "complete": np.asarray(five["complete"]),
                            "reduced": np.asarray(five["reduced"]),
                            "n_dof": (five["n_dof_complete"], five["n_dof_reduced"])})
        lines = ["| mode | ours: complete | ours: reduced | paper: complete | paper: reduced |",
                 "| --- | --- | --- | --- | --- |"]
        for i in range(len(modes)):
            lines.append(f"| {modes[i]} | {five['complete'][i]:.4f} | {five['reduced'][i]:.4f} | "
                         f"{pc[i] if i < len(pc) else '':} | {pr[i] if i < len(pr) else ''} |")
        res.findings.append(
            f"Complete model {five['n_dof_complete']} DOF, reduced {five['n_dof_reduced']} DOF (3 rigid-body "
            f"+ 5 elastic + 5 boundary per component, as the paper). Lowest {k} frequencies: largest "
            f"relative difference " + ", ".join(f"{fmt(v, 2)} with {n} kept modes" for n, v in acc.items()
                                                if n != "paper")
            + (f" (paper's printed table: {fmt(acc['paper'], 2)})" if "paper" in acc else "")
            + ": the accuracy is set by the number of kept modes. Side by side (normalised by omega0 of "
            "the gear pair; the zero is the free rotation of the train):\n\n" + "\n".join(lines))
        res.headline.append(Headline(13, f"Table 1: lowest {k} frequencies, reduced (26 DOF) against "
                                     "complete", f"within {fmt(acc[5], 2)} (3 / 5 / 7 kept modes: "
                                     + " / ".join(fmt(acc.get(n), 2) for n in (3, 5, 7) if n in acc) + ")",
                                     f"within {fmt(acc.get('paper'), 2)} (\"negligible\")",
                                     "the frequencies themselves differ: the train geometry is not "
                                     "printed (ours: gearfmu.physics.train.shaft.TrainGeometry)"))


class TrainResponse(Kind):
    """Fig. 10: response of the reduced and complete train (module docstring)."""

    def plan(self, sc):
        o = sc.study
        plan = Plan()
        common = (o["n_modes"], o["transient"], o["settle"], o["record"], o["whirl_record"])
        plan.sweeps["both"] = SweepTask(TrainPoint(False, True, *common), o["Omega1"],
                                        continuation=False)
        if o["gyroscopic"]:
            plan.sweeps["gyro"] = SweepTask(TrainPoint(True, False, *common), o["Omega1"],
                                            continuation=False)
        fr = o["from_rest"]
        if fr:
            plan.sweeps["rest"] = SweepTask(TrainFromRestPoint(o["n_modes"], fr["periods"], fr["record"],
                                                               fr["window"], 16, fr["method"]),
                                            fr["Omega1"], continuation=False)
        grid = tuple(float(x) for x in np.linspace(0.01, 0.2, 39))
        plan.jobs["onset"] = Job(job_train_onset, (False, grid), f"{sc.name}: train stability")
        if o["gyroscopic"]:
            plan.jobs["onset_gyro"] = Job(job_train_onset, (True, grid), f"{sc.name}: train stability, gyro")
        return plan

    def finish(self, sc, jobs, sweeps, out_dir, res):
        both = sweeps["both"]
        if isinstance(both, JobFailure):
            return res.fail(str(both), partial=False)
        rows = sorted([(v, r) for v, r, lab, ok, _ in sweep_rows(both) if ok], key=lambda t: t[0])
        gy = sweeps.get("gyro")
        grows = (sorted([(v, r) for v, r, lab, ok, _ in sweep_rows(gy) if ok], key=lambda t: t[0])
                 if gy is not None and not isinstance(gy, JobFailure) else [])
        rest = sweeps.get("rest")
        rrows = (sorted([(v, r) for v, r, lab, ok, _ in sweep_rows(rest) if ok], key=lambda t: t[0])
                 if rest is not None and not isinstance(rest, JobFailure) else [])
        fig, axes = new_figure(1, 3 if rest is not None else 2, (16 if rest is not None else 11, 4.3))
        x = [v for v, _ in rows]
        for ax, q, title in ((axes[0, 0], "overall", "(a) overall lateral displacement"),
                             (axes[0, 1], "dynamic", "(b) deviation from the static position")):
            ax.plot(x, [r[f"{q}_r"] for _, r in rows], "o-", color="tab:blue", label="1: reduced (26 DOF)")
            ax.plot(x, [r[f"{q}_c"] for _, r in rows], "x--", color="k", ms=8,
                    label="2: complete (170 DOF)")
            if grows:
                ax.plot([v for v, _ in grows], [r[f"{q}_r"] for _, r in grows], "s:", color="tab:orange",
                        mfc="none", label="3: reduced with gyroscopics")
            if rrows:
                ax.plot([v for v, _ in rrows], [r[f"{q}_r"] for _, r in rrows], "D", color="tab:blue",
                        mfc="none", ms=9, label="1: reduced, from rest")
                ax.plot([v for v, _ in rrows], [r[f"{q}_c"] for _, r in rrows], "+", color="k", ms=12,
                        label="2: complete, from rest")
            ax.set_title(title, fontsize=9)
            ax.set_xlabel("Omega1 = omega1 / omega0")
            ax.set_ylabel("max |(u1, v1)| / Cr" if q == "overall" else "max |(u1, v1) - static| / Cr")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        if rest is not None:
            self._from_rest(sc, rest, rrows, axes[0, 2], res)
        fig.suptitle(sc.title, fontsize=10)
        res.figures.append(save_png(fig, out_dir, sc.name))
        if rows:
            rel = max(abs(r["dynamic_c"] / r["dynamic_r"] - 1) for _, r in rows if r["dynamic_r"] > 0)
            relo = max(abs(r["overall_c"] / r["overall_r"] - 1) for _, r in rows if r["overall_r"] > 0)
            res.numbers.update({"rows": [(v, {k: r[k] for k in ("overall_r", "overall_c", "dynamic_r",
                                                               "dynamic_c", "whirl_r")})
                                         for v, r in rows], "max_rel_diff": rel, "max_rel_diff_overall": relo})
            res.findings.append(
                f"Reduced and complete train at {len(rows)} speeds, compared over the same "
                f"{sc.study['record']} mesh periods from the same state: the overall and the dynamic "
                f"displacement of the driving gear differ by at most {fmt(100 * relo, 2)} % and "
                f"{fmt(100 * rel, 2)} %; the motion is a whirl at "
                + ", ".join(f"{fmt(r['whirl_r'], 3)}" + ("" if r.get("whirl_forward") else " (backward)")
                            for _, r in rows) + " of the spin frequency (forward unless marked) at "
                "Omega1 = " + fmt(x) + ".")
        on = jobs.get("onset")
        if isinstance(on, dict):
            res.numbers["train_onset"] = on["onset"]
            txt = f"The linearised reduced train loses stability at Omega1 = {fmt(on['onset'])}"
            og = jobs.get("onset_gyro")
            if isinstance(og, dict):
                res.numbers["train_onset_gyro"] = og["onset"]
                txt += f" ({fmt(og['onset'])} with gyroscopics)"
            txt += " (the flexible shafts lower it below the rigid gear pair's 0.0729)"
            if rows:
                txt += (f"; the response is computed at {fmt([v for v, _ in rows])} only: a whirl "
                        f"at {fmt(min(r['whirl_r'] for _, r in rows), 3)}-{fmt(max(r['whirl_r'] for _, r in rows), 3)} "
                        f"of the spin frequency there; between the onset and {fmt(min(v for v, _ in rows))} "
                        "no response is computed")
            res.findings.append(txt + ".")
        if grows and rows:
            common = {v: r for v, r in grows}
            d = [abs(common[v]["dynamic_r"] / r["dynamic_r"] - 1) for v, r in rows if v in common and r["dynamic_r"]]
            if d:
                res.numbers["gyro_effect"] = max(d)
                res.findings.append(f"Gyroscopics change the dynamic displacement by up to {fmt(100 * max(d), 2)} %.")
        bad = failed_points(both) + (failed_points(gy) if gy is not None and not isinstance(gy, JobFailure) else [])
        if bad or isinstance(gy, JobFailure):
            res.fail("; ".join(bad + ([f"gyroscopic: {gy}"] if isinstance(gy, JobFailure) else [])),
                     partial=bool(rows))
        if rows and "identical" in sc.paper:
            fr = res.numbers.get("from_rest")
            ours = f"dynamic displacement within {fmt(100 * res.numbers['max_rel_diff'], 2)} %"
            note = ("from a shared state: the complete train starts from the reduced train's settled "
                    "state (mapped exactly)")
            if fr:
                ours += (f"; each from its own static state at Omega1 = {fmt([v for v, _ in fr])}: within "
                         f"{fmt(100 * max(abs(r['dynamic_c'] / r['dynamic_r'] - 1) for _, r in fr), 2)} %")
                note += (f"; from rest only where the explicit integrator affords the complete train "
                         f"({sc.study['from_rest']['method']})")
            res.headline.append(Headline(14, "Fig. 10: reduced against complete train response", ours,
                                         paper_value(sc, "identical"), note))

    def _from_rest(self, sc, rest, rrows, ax, res):
        """Panel (c) and the finding: both trains from their own static states."""
        fr = sc.study["from_rest"]
        if isinstance(rest, JobFailure):
            return res.fail(f"from rest: {rest}")
        bad = failed_points(rest)
        if bad:
            res.fail("from rest: " + "; ".join(bad), partial=True)
        W = fr["window"]
        for i, (v, r) in enumerate(rrows):
            k = np.arange(1, len(r["amp_r"]) + 1) * W
            ax.plot(k, r["amp_r"], "o-", color=f"C{i}", ms=3, label=f"reduced, Omega1 = {v:g}")
            ax.plot(k, r["amp_c"], "x--", color=f"C{i}", ms=7, label=f"complete, Omega1 = {v:g}")
        ax.set_xlabel(f"mesh periods from the static state (max over each {W})")
        ax.set_ylabel("max |(u1, v1) - static| / Cr")
        ax.set_title(f"(c) from rest, each model alone ({fr['method']})", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        if not rrows:
            return
        res.numbers["from_rest"] = rrows
        parts = []
        for v, r in rrows:
            rel = abs(r["dynamic_c"] / r["dynamic_r"] - 1) if r["dynamic_r"] else float("nan")
            relo = abs(r["overall_c"] / r["overall_r"] - 1) if r["overall_r"] else float("nan")

            def st(tag):
                n = r[f"settled_{tag}"]
                return (f"settled (window amplitude changing by < 1 % per {W} periods) after {n} "
                        f"periods" if n is not None else
                        f"not settled within {fr['periods']} periods (last change {fmt(100 * r[f'last_change_{tag}'], 2)} %)")

            parts.append(f"Omega1 = {fmt(v)}: overall and dynamic displacement over the last "
                         f"{fr['record']} periods differ by {fmt(100 * relo, 2)} % and {fmt(100 * rel, 2)} % "
                         f"(dynamic {fmt(r['dynamic_r'], 4)} reduced, {fmt(r['dynamic_c'], 4)} complete); "
                         f"reduced {st('r')}, complete {st('c')}; wall time {fmt(r['seconds_r'], 2)} s "
                         f"reduced, {fmt(r['seconds_c'], 2)} s complete "
                         f"({fmt(1e3 * r['seconds_c'] / fr['periods'], 3)} ms per mesh period)")
        res.findings.append(
            f"**From rest, as the paper runs it** (panel (c)): the reduced and the complete train, "
            f"each on its own from its static state, {fr['periods']} mesh periods with "
            f"{fr['method']}: " + "; ".join(parts) + ".")


#: the study kinds of the scenario format, by ``[study] kind``
