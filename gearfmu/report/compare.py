"""The table of every number the paper prints against ours, built from the computed results
(never typed in): the paper's values come from the scenarios' ``[paper]`` tables, ours from
``StudyResult.numbers``; the ratio is ours / paper (the middle of an interval)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Row:
    """One number: where the paper gives it, its value (a number or an interval (lo, hi)), ours,
    ours / paper, and whether it is a speed (the speed-scale column)."""

    quantity: str
    source: str
    paper: object
    ours: float | None
    speed: bool = True
    note: str = ""

    @property
    def ratio(self):
        if self.ours is None or self.paper is None:
            return None
        ref = 0.5 * (self.paper[0] + self.paper[1]) if isinstance(self.paper, tuple) else self.paper
        return self.ours / ref if ref else None

    @property
    def inside(self):
        if self.ours is None or not isinstance(self.paper, tuple):
            return None
        return self.paper[0] <= self.ours <= self.paper[1]


def _num(results, name, *path):
    r = results.get(name)
    if r is None or r.status == "FAILED":
        return None
    v = r.numbers
    for p in path:
        if not isinstance(v, dict) or p not in v or v[p] is None:
            return None
        v = v[p]
    return v


def _paper(results, name, key):
    r = results.get(name)
    return None if r is None or r.scenario is None else r.scenario.paper.get(key)


def _first_hopf(bifs):
    h = [b["Omega1"] for b in bifs or [] if b["kind"] == "hopf" and b["period_multiple"] == 1]
    return min(h) if h else None


def paper_rows(results: dict) -> list:
    """The rows, for the scenarios present in ``results`` (name -> StudyResult)."""
    rows = []
    on, po = _num(results, "fig5", "onset"), _paper(results, "fig5", "onset_Omega1")
    if po is not None:
        rows.append(Row("linearised onset of instability, Omega1", "Fig. 5, section 5", po, on))
    main = _num(results, "fig4c", "this set")
    h = main["hopf"] if isinstance(main, dict) and main.get("hopf") else None
    ph = _paper(results, "fig4c", "hopf_Omega1")
    if ph is not None:
        rows.append(Row("Hopf point of the nominal branch, Omega1", "section 5 (Fig. 4(c))", ph,
                        h["Omega1"] if h else None))
        if po is not None:
            rows.append(Row("Hopf point / linearised onset", "section 5: 0.198 / 0.195", ph / po,
                            h["Omega1"] / on if h and on else None, speed=False))
    pr = _paper(results, "fig5", "onset_half_speed_ratio")
    if pr is not None:
        rows.append(Row("lowest natural frequency / (Omega1/2) at the onset",
                        "Fig. 5: \"exactly\" where Omega1/2 crosses the lowest curve", pr,
                        _num(results, "fig5", "onset_ratio"), speed=False))
    pf = _paper(results, "fig4c", "hopf_frequency")
    if pf is not None:
        rows.append(Row("frequency of the emerging motion / Omega1 at the Hopf point",
                        "section 7: \"close to half\"", pf,
                        h.get("frequency_over_Omega1") if h else None, speed=False))
    pb = _paper(results, "fig5", "balance_M20")
    if pb is not None:
        rows.append(Row("torque M20 at which the tooth load balances the weight of gear 1",
                        "section 5", pb, _num(results, "fig5", "balance_M20"), speed=False,
                        note="by construction of k0"))
    sp = _paper(results, "fig11", "orbit_speeds")
    if sp:
        steps = _num(results, "fig11", "cascade", "steps") or {}
        rows.append(Row("first period doubling (1 -> 2), zeta_g of Fig. 8(c)",
                        f"Fig. 11: between the orbits at {sp[0]:g} and {sp[1]:g}", (sp[0], sp[1]),
                        steps.get("1->2")))
        rows.append(Row("second period doubling (2 -> 4)",
                        f"Fig. 11: between the orbits at {sp[1]:g} and {sp[2]:g}", (sp[1], sp[2]),
                        steps.get("2->4")))
        rows.append(Row("chaos reached by", f"Fig. 11: the last orbits, {sp[-2]:g} and {sp[-1]:g}",
                        (sp[-2], sp[-1]), _num(results, "fig11", "first_chaos"),
                        note="ours: the lowest speed of the diagram classified chaotic"))
    sp12 = _paper(results, "fig12", "orbit_speeds")
    if sp12:
        br = _num(results, "fig12", "branch")
        rows.append(Row("Hopf point, zeta_g of Fig. 8(c)",
                        f"Fig. 12(a): between the periodic orbit at {sp12[0]:g} and the "
                        f"quasi-periodic one at {sp12[1]:g}", (sp12[0], sp12[1]),
                        _first_hopf(br["bifurcations"]) if isinstance(br, dict) else None))
        orbs = _num(results, "fig12", "orbits") or []
        big = [o["Omega1"] for o in orbs if o.get("whirl") and (o.get("radius") or 0) > 0.5]
        rows.append(Row("near-clearance motion present at", f"Fig. 12(b): {sp12[2]:g} and {sp12[3]:g}",
                        sp12[2], min(big) if big else None,
                        note="ours: the lowest orbit speed with a whirl of radius > 0.5 Cr"))
    t1 = _paper(results, "table1", "table1_complete")
    if t1:
        comp = _num(results, "table1", "complete")
        nz = [float(x) for x in comp if x > 1e-6] if comp is not None else []
        rows.append(Row("lowest non-zero natural frequency of the train at Omega1 = 0.207",
                        "Table 1", t1[1], nz[0] if nz else None, speed=False,
                        note="the train geometry is not printed (ours: a choice)"))
        acc = _num(results, "table1", "accuracy")
        if isinstance(acc, dict) and "paper" in acc:
            rows.append(Row("largest relative difference, reduced against complete, lowest 14",
                            "Table 1 (3 printed digits)", acc["paper"], acc.get(5), speed=False))
    return rows


def _g(x):
    if x is None:
        return "—"
    if isinstance(x, tuple):
        return f"{x[0]:.4g}-{x[1]:.4g}"
    return f"{x:.4g}"


def paper_table(results: dict, onset_ratio: float | None = None) -> list:
    """Markdown lines of the table (empty when no row); ``onset_ratio``: the onset's ours /
    paper when fig5 is not in ``results`` (a ``--only`` run merged into a report)."""
    rows = paper_rows(results)
    if not rows:
        return []
    onset = next((r for r in rows if r.quantity.startswith("linearised onset")), None)
    k = onset.ratio if onset is not None else onset_ratio
    L = ["| number | where in the paper | paper | ours | ours / paper | ratio / onset ratio | note |",
         "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        rr = r.ratio
        scaled = (f"{rr / k:.2f}" if (r.speed and rr is not None and k) else "")
        note = r.note
        if r.inside is not None:
            note = ("inside the paper's interval" if r.inside else "outside the paper's interval") \
                + (f"; {note}" if note else "")
        L.append(f"| {r.quantity} | {r.source} | {_g(r.paper)} | {_g(r.ours)} | "
                 f"{'—' if rr is None else f'{rr:.3f}'} | {scaled} | {note} |")
    return L
