"""The reproduction: every paper scenario run, and the Markdown report."""
from __future__ import annotations

import os
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from gearfmu.report.branches import Branches
from gearfmu.report.campbell import Campbell
from gearfmu.report.common import Headline, StudyResult, fmt
from gearfmu.report.compare import paper_table, rows_from_cells, table_lines
from gearfmu.report.execute import execute_plans, say
from gearfmu.report.gravity_angle import GravityAngle
from gearfmu.report.merge import Parts, strip_blank_tail, cells, merge, parse, render
from gearfmu.report.orbits import Orbits
from gearfmu.report.sixfive import SixVsFive
from gearfmu.scenario.study import load_paper_scenarios
from gearfmu.report.speed_scale import SpeedScale
from gearfmu.report.train import TrainModes, TrainResponse
from gearfmu.scenario.types import ScenarioError

KINDS = {"branches": Branches(), "campbell": Campbell(), "orbits": Orbits(),
         "six_vs_five": SixVsFive(), "train_modes": TrainModes(), "train_response": TrainResponse(),
         "speed_scale": SpeedScale(), "gravity_angle": GravityAngle()}


# ==========================================================================================
# the reproduction and its report
# ==========================================================================================
@dataclass
class Reproduction:
    """Outcome of :func:`reproduce`.

    Attributes
    ----------
    results : dict
        Scenario name -> :class:`StudyResult`, in report order.
    report : Path
        ``report.md``.
    wall_time : float
        Seconds, loading to report.
    command : str
        The command line equivalent of the call.
    quick : bool
    """

    results: dict
    report: Path
    wall_time: float
    command: str
    quick: bool = False

    @property
    def failed(self) -> list:
        """Names of the scenarios marked FAILED."""
        return [n for n, r in self.results.items() if r.status == "FAILED"]


def _command(out, only, quick):
    cmd = f"gearfmu reproduce --out {out}"
    if only:
        cmd += " --only " + " ".join(only)
    if quick:
        cmd += " --quick"
    return cmd


def reproduce(out="docs/report", only=None, quick: bool = False, *, scenario_dir=None,
              scheduler=None, progress: bool = True) -> Reproduction:
    """Run the scenarios of ``scenario_dir`` (default ``scenarios/paper/``) and write
    ``out/report.md`` with the figures beside it.

    Parameters
    ----------
    out : path
        Report directory (created). Only ``report.md`` and ``<scenario>.png`` are written.
    only : list of str, optional
        Scenario names or shell patterns (``fig8*``); default all. With ``only``, an existing
        ``out/report.md`` of the same kind (full or quick) is kept and only the parts of these
        scenarios replaced (:mod:`gearfmu.report.merge`); without, the report is written anew.
    quick : bool
        Apply each scenario's ``[study.quick]`` overrides (coarse ranges, for tests).
    scenario_dir : path, optional
    scheduler : None, "synchronous", address or distributed.Client
        None: a local cluster of 2 single-threaded worker processes for the run.
    progress : bool
        Progress lines and bars on stderr.

    Returns
    -------
    Reproduction
        A scenario that fails to load or to run is marked FAILED there and in the report;
        the others are reported normally.
    """
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cmd = _command(out, only, quick)
    loaded = load_paper_scenarios(scenario_dir, only=only, quick=quick)
    results, plans, scs = {}, {}, {}
    for name, sc in loaded:
        if isinstance(sc, ScenarioError):
            results[name] = StudyResult(name, name, "FAILED", f"invalid scenario: {sc}")
            continue
        scs[name] = sc
        try:
            plans[name] = KINDS[sc.kind].plan(sc)
        except Exception as e:  # noqa: BLE001
            results[name] = StudyResult(name, sc.title, "FAILED", f"{type(e).__name__}: {e}", scenario=sc)
    with tempfile.TemporaryDirectory(prefix="gearfmu-reproduce-") as wd:
        jobs, sweeps, secs, warned = execute_plans(plans, scheduler, progress, Path(wd))
    for name in plans:
        sc = scs[name]
        png = out / f"{name}.png"
        if png.exists():
            png.unlink()                 # a failed scenario must not show an old figure
        r = StudyResult(name, sc.title, scenario=sc, seconds=secs[name])
        try:
            KINDS[sc.kind].finish(sc, jobs[name], sweeps[name], out, r)
        except Exception as e:  # noqa: BLE001 - reported, the rest of the report is written
            r.status, r.error = "FAILED", f"{type(e).__name__}: {e}"
            r.numbers["traceback"] = traceback.format_exc()
        if warned[name]:                  # raised by its jobs and not expected by them
            r.findings.append("Warnings raised by its computations (job: warning): "
                              + "; ".join(f"`{w}`" for w in warned[name]))
        if r.status == "FAILED":          # nothing to show: no figure of empty panels
            for fn in r.figures:
                (out / fn).unlink(missing_ok=True)
            r.figures = []
        results[name] = r
    ordered = {n: results[n] for n, _ in loaded if n in results}
    wall = time.perf_counter() - t0
    path = out / "report.md"
    from gearfmu.atomicio import write_text
    core = secs.get("", 0.0)
    text = _merged(path, ordered, wall, cmd, quick, scheduler, core, scenario_dir) if only else None
    if only and text is None:
        say(f"{path}: no report of this kind to merge into; writing the rerun scenarios only", progress)
    write_text(path, text if text is not None else _report(ordered, wall, cmd, quick, scheduler, core))
    say(f"wrote {path} and {sum(len(r.figures) for r in ordered.values())} figures "
         f"({wall:.0f} s; {len([r for r in ordered.values() if r.status == 'FAILED'])} failed)",
         progress)
    return Reproduction(ordered, path, wall, cmd, quick)


def reproduce_command(out="docs/report", only=None, quick: bool = False, **kw) -> int:
    """``gearfmu reproduce [--out DIR] [--only NAME ...] [--quick]``: :func:`reproduce`;
    returns 0, or 1 when a scenario failed (the report is written either way)."""
    rep = reproduce(out, only, quick, **kw)
    return 1 if rep.failed else 0


_WHY = """The paper prints only the bearing data, M20 = 0.0185, alpha = 0, zeta_g = 0.05,
b/Cr = 1.312, e_c1 = 0.05 (over x_c = Cr), R2 = 2 R1 and the torque 0.0163 at which the tooth
load balances the driving gear's weight. The gears (module 5 mm, 32/64 teeth, solid steel discs
80 mm wide), the mesh stiffness k0 = m1 g / (0.0163 Cr) that this balance implies, and the
train geometry are this project's documented choice (docs/physics.md section 5;
`python -c "from gearfmu.physics.params import describe; print(describe())"`). With them the
driving-gear bearing carries {load} m1 g at the nominal torque. Every speed of the study sits
below the paper's, and not by one factor. {scales} docs/calibration.md studies readings of the
paper's data: the characteristic length x_c fitted to the onset moves the onset and the Hopf
point onto the paper's but leaves the cascade where it is; the inertia split moves both, by
different factors; no reading with one fitted parameter reproduces all of the paper's speeds
(section "Speed scale" below). Gravity at an angle to the line of action, fitted to the onset
with the tooth count fitted to the cascade, is studied in the section after it (docs/calibration.md
section 5). The numbers are therefore this set's, not tuned to the paper. The table "Every number the paper prints, against ours" gives each number's ratio and
verdict; the figures compare relations and shapes (onset near where Omega1/2 meets the lowest
natural frequency, Hopf frequency near Omega1/2, period doubling at low speed, large whirl above
the Hopf point, mesh force above its static value, reduced train against the complete one),
each section with the number behind it, and where a relation does not hold, it says so."""


def _scales_text(rows) -> str:
    """The two speed scales of the opening, from the table's rows (paper / ours)."""
    from gearfmu.report.compare import scale_factors
    f = scale_factors(rows)
    if "bearing" not in f or "mesh" not in f:
        return ("The speed scale paper / ours of the bearing-controlled and of the mesh-controlled "
                "speeds is given in the table below where both were computed.")
    (b0, b1, bv), (m0, m1, mv) = f["bearing"], f["mesh"]

    def lst(v):
        return "; ".join(f"{q} {x:.2f}" for q, x in v)
    overlap = b1 >= m0 and m1 >= b0
    return (f"Measured as paper / ours (table below, the middle of an interval): the speeds set "
            f"by the driving-gear bearing are lower by {b0:.2f}-{b1:.2f} ({lst(bv)}), those of "
            f"the mesh-controlled period-doubling cascade by {m0:.2f}-{m1:.2f} ({lst(mv)}). "
            + ("The two ranges overlap." if overlap else
               f"The two ranges do not overlap (the mesh side's factor is {m0 / b1:.2f}-"
               f"{m1 / b0:.2f} times the bearing side's): one speed scale does not explain both.")
            )


def _why(load, rows) -> str:
    return _md(_WHY.format(load=fmt(load, 3) if load is not None else "a small fraction of",
                           scales=_scales_text(rows)))


def _md(text):
    return " ".join(str(text).split())


def _cell(text):
    """Text for a Markdown table cell (a literal | would end the cell)."""
    return _md(text).replace("|", "\\|")


def _merge_groups(rows):
    """Rows sharing a group become one row: the group is the quantity, the parts are joined."""
    out, groups = [], {}
    for h in rows:
        if not h.group:
            out.append(h)
            continue
        if h.group not in groups:
            groups[h.group] = []
            out.append(h.group)
        groups[h.group].append(h)

    def join(parts):
        seen = []
        for x in parts:
            if x and x not in seen:
                seen.append(x)
        return "; ".join(seen)

    return [x if isinstance(x, Headline) else
            Headline(groups[x][0].order, x, join(f"{h.quantity}: {h.ours}" for h in groups[x]),
                     join(h.paper for h in groups[x]), join(h.comment for h in groups[x]))
            for x in out]


_PAPER_INTRO = ("Generated from the computed results (`gearfmu/report/compare.py`); the paper's "
                "values from the scenarios' `[paper]` tables. Ratio: ours / paper (the middle of an "
                "interval); paper / ours is the speed scale of a speed. A speed is bearing- or "
                "mesh-controlled (the verdict says which): the two kinds have different scales "
                "(the opening). docs/calibration.md studies the speed scale.")


def _load(results):
    """The driving-gear bearing's load / m1 g of the campbell studies, or None."""
    return next((r.numbers.get("pinion_load_fraction") for r in results.values()
                 if r.numbers.get("pinion_load_fraction") is not None), None)


def _parts(results: dict, wall, cmd, quick, scheduler, core, *, update=False):
    """The report of ``results`` in parts (:class:`gearfmu.report.merge.Parts`); ``update``:
    the run line of a ``--only`` run merged into an existing report."""
    import datetime
    import platform

    where = ("in the calling process" if isinstance(scheduler, str) and scheduler == "synchronous"
             else "on a local dask cluster of 2 worker processes" if scheduler is None
             else "on the given dask scheduler")
    when = (f"on {datetime.date.today().isoformat()} ({platform.machine()}, {os.cpu_count()} cores): "
            f"wall time **{wall / 60:.1f} min** ({wall:.0f} s) {where}; {core:.0f} core-seconds of "
            "computation")
    run = (f"Updated: `{cmd}` {when}; it re-ran " + ", ".join(results) + " (their sections, status "
           "rows, headline rows and numbers of the paper replace the earlier ones; the rest is "
           "kept as it was)." if update else f"Generated by `{cmd}` {when}.")
    P = Parts(runs=[run], quick=quick)
    load = _load(results)
    rows = _merge_groups(sorted((h for r in results.values() for h in r.headline),
                                key=lambda h: h.order))
    P.headline = [[_cell(x) for x in (h.quantity, h.ours, h.paper, h.comment)] for h in rows]
    table = paper_table(results)
    if table:
        P.paper_intro = _PAPER_INTRO
        P.paper = [cells(x) for x in table[2:]]
    if not update:
        P.why = _why(load, rows_from_cells(P.paper))
    for name, r in results.items():
        sc = r.scenario
        L = [f"### {r.title}" if sc else f"### {name}", ""]
        if r.status != "ok":
            L += [f"**{r.status}**: {_md(r.error)}", ""]
        for fn in r.figures:
            L += [f"![{name}]({fn})", ""]
        if sc is not None:
            L += [f"**The paper** ({sc.title.split(':')[0]}): *{_md(sc.report['caption'])}* "
                  f"{_md(sc.report['paper'])}", ""]
            if r.findings:
                L += ["**Ours** (`scenarios/paper/" + sc.path.name + "`):", ""]
                for f in r.findings:
                    if "\n|" in f:                         # a finding with a table
                        head, tab = f.split("\n\n", 1)
                        L += [f"- {_md(head)}", "", tab, ""]
                    else:
                        L.append(f"- {_md(f)}")
                L.append("")
            if sc.report["differs"]:
                L += [f"**Why ours differs:** {_md(sc.report['differs'])}", ""]
        P.sections.append((name, strip_blank_tail(L)))
        kind = r.scenario.kind if r.scenario else "—"
        P.status.append((name, [name, kind, r.status, f"{r.seconds:.1f}", _cell(_md(r.error)[:300])]))
    return P


def _report(results: dict, wall, cmd, quick, scheduler, core) -> str:
    """The Markdown report of ``results``."""
    return render(_parts(results, wall, cmd, quick, scheduler, core))


def _merged(path: Path, results: dict, wall, cmd, quick, scheduler, core, scenario_dir):
    """``path``'s report with the parts of ``results`` replaced (``--only``,
    :mod:`gearfmu.report.merge`); None when there is nothing to merge into (no report, or
    one of the other kind: quick against full)."""
    if not path.is_file():
        return None
    allsc = load_paper_scenarios(scenario_dir, quick=quick)
    order = [n for n, _ in allsc]
    titles = {sc.title: n for n, sc in allsc if not isinstance(sc, ScenarioError)}
    old = parse(path.read_text(), titles)
    if old.quick != quick or not old.status:
        return None
    new = _parts(results, wall, cmd, quick, scheduler, core, update=True)
    groups = {}
    for r in results.values():
        for h in r.headline:
            if h.group:
                groups.setdefault(h.group, []).append(h)
    m = merge(old, new, list(results), order, groups=groups, cell=_cell)
    # every row restated in the current columns, and the opening from the merged numbers
    rows = rows_from_cells(m.paper)
    m.paper = [cells(x) for x in table_lines(rows)[2:]]
    m.paper_intro = _PAPER_INTRO
    load = _load(results)
    if load is None:                          # kept from the report's own opening
        import re
        hit = re.search(r"carries ([0-9.eE+-]+) m1 g at the nominal torque", old.why)
        load = float(hit.group(1)) if hit else None
    m.why = _why(load, rows)
    return render(m)
