"""Frequency-response diagrams of the five-DOF model (paper Figs. 4, 8, 9).

:func:`frequency_response` follows the branch of mesh-periodic orbits (n = 1) of eq. (18)
in Omega1 by pseudo-arclength continuation (:mod:`.continuation`), with Floquet stability,
located saddle-node, flip and Hopf (Neimark-Sacker) points, and switches at each flip onto
the n = 2 branch born there. Each orbit is reduced to the quantities the paper plots
(:class:`~gearfmu.analysis.shooting.OrbitMeasures`):

* ``U1_amp = max |U1|``, ``V1_amp = max |V1|`` over the period (U = u/Cr): the overall
  displacement of the driving-gear centre, static part included, as in Figs. 3, 4 and 10(a)
  (the paper: "as Omega1 tends to zero, U1 also tends to zero, corresponding to the
  stationary position of the gear centre"); ``U1_pp``, ``V1_pp`` (max - min) are kept too;
* ``F_mesh_max``: the maximum of the mesh force (eq. 9) over the period over its static
  value M10/R1 (Fig. 9).

``linearised=True`` gives the linearised model of Fig. 8(a) (curve 1): eight-coefficient
bearings at the static equilibrium of each speed (eq. 20) and no backlash;
``bearing_model="short"`` the short-bearing theory of Fig. 8(a) (curve 2).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from gearfmu.physics.params import GearPairParams
from gearfmu.analysis.continuation import FLIP, BranchPoint, ContinuationOptions, continue_orbit, switch_branch_at_flip
from gearfmu.analysis.family import ParameterFamily
from gearfmu.analysis.shooting import PeriodicOrbit, ShootingError, ShootingOptions, orbit_measures, shoot, sort_multipliers

__all__ = ["Branch", "frequency_response", "BRANCH_COLUMNS"]

#: columns of branch.csv (then the extras ``branch``, ``U1_pp``, ``V1_pp``)
BRANCH_COLUMNS = ("Omega1", "period_multiple", "U1_amp", "V1_amp", "F_mesh_max", "stable",
                  "max_abs_multiplier", "bifurcation")


@dataclass
class Branch:
    """A branch of periodic orbits with its measures, bifurcations and sub-branches.

    Attributes
    ----------
    family : ParameterFamily
    period_multiple : int
        n: orbits of period n T_M.
    points : list of BranchPoint
        In continuation order (the branch may fold back in lam).
    measures : list of OrbitMeasures
        One per point.
    bifurcations : list of Bifurcation
        Located along this branch, in order.
    bifurcation_measures : list of OrbitMeasures
        One per bifurcation.
    children : list of Branch
        Branches switched onto at this branch's flips (period 2n).
    stop_reason : str
    wall_time : float
        Seconds spent on this branch (children excluded).
    label : str
    """

    family: ParameterFamily
    period_multiple: int
    points: list
    measures: list
    bifurcations: list
    bifurcation_measures: list
    children: list = field(default_factory=list)
    stop_reason: str = ""
    wall_time: float = 0.0
    label: str = "n=1"

    # ---------------------------------------------------------------- arrays
    # the orbits' lam, Omega1, stability and largest |multiplier|, one per point (PeriodicOrbit)
    lam = property(lambda self: self._orbit_column("lam"))
    Omega1 = property(lambda self: self._orbit_column("Omega1"))
    stable = property(lambda self: self._orbit_column("stable"))
    max_abs_multiplier = property(lambda self: self._orbit_column("max_abs_multiplier"))

    def _orbit_column(self, name: str) -> np.ndarray:
        return np.array([getattr(p.orbit, name) for p in self.points])

    def measure(self, name: str) -> np.ndarray:
        """A column of the measures (``"U1_amp"``, ``"V1_amp"``, ``"F_mesh_max"``, ...)."""
        return np.array([getattr(m, name) for m in self.measures])

    def all_branches(self):
        """This branch and its descendants, depth first."""
        out = [self]
        for c in self.children:
            out.extend(c.all_branches())
        return out

    def bifurcations_of(self, kind: str):
        """Located bifurcations of ``kind`` on this branch and its descendants."""
        return [b for br in self.all_branches() for b in br.bifurcations if b.kind == kind]

    # ---------------------------------------------------------------- output
    def rows(self, branch_id: int = 0):
        """Rows of branch.csv for this branch alone: every point, and at each located
        bifurcation a row for the bifurcation orbit itself, in arclength order."""
        rows = []
        by_index = {}
        for b, m in zip(self.bifurcations, self.bifurcation_measures):
            by_index.setdefault(b.index, []).append((b, m))

        def row(orb, m, kind):
            return {"Omega1": orb.Omega1, "period_multiple": orb.period_multiple,
                    "U1_amp": m.U1_amp, "V1_amp": m.V1_amp, "F_mesh_max": m.F_mesh_max,
                    "stable": int(orb.stable), "max_abs_multiplier": orb.max_abs_multiplier,
                    "bifurcation": kind, "branch": branch_id, "U1_pp": m.U1_pp, "V1_pp": m.V1_pp,
                    "lam": orb.lam}

        for i, (p, m) in enumerate(zip(self.points, self.measures)):
            rows.append(row(p.orbit, m, ""))
            for b, bm in sorted(by_index.get(i, []), key=lambda x: abs(x[0].lam - p.orbit.lam)):
                rows.append(row(b.orbit, bm, b.kind))
        return rows

    def to_csv(self, path) -> None:
        """Write this branch and its children to ``path`` (columns :data:`BRANCH_COLUMNS`,
        then ``branch`` (0 = this branch, 1, 2, ... its descendants depth first),
        ``U1_pp``, ``V1_pp``)."""
        cols = list(BRANCH_COLUMNS) + ["branch", "U1_pp", "V1_pp"]
        lines = [",".join(cols)]
        for k, br in enumerate(self.all_branches()):
            for r in br.rows(k):
                vals = []
                for c in cols:
                    v = r[c]
                    vals.append(v if isinstance(v, str) else
                                (str(v) if isinstance(v, (int, np.integer)) else f"{v:.10g}"))
                lines.append(",".join(vals))
        from gearfmu.atomicio import write_text
        write_text(path, "\n".join(lines) + "\n")

    def summary(self) -> dict:
        """Located bifurcations (all branches) and branch statistics, JSON-ready."""
        out = {"model": self.family.describe(), "branches": [], "bifurcations": []}
        for k, br in enumerate(self.all_branches()):
            lam = br.lam
            checks = [o.check for o in [p.orbit for p in br.points]
                      + [b.orbit for b in br.bifurcations] if o.check is not None]
            out["branches"].append({
                "branch": k, "label": br.label, "period_multiple": br.period_multiple,
                "points": len(br.points), "lam_min": float(lam.min()), "lam_max": float(lam.max()),
                "stop_reason": br.stop_reason, "wall_time_s": br.wall_time,
                # the monodromy self-checks of its orbits (gearfmu.analysis.shooting)
                "monodromy_checks": len(checks),
                "monodromy_checks_failed": sum(not c.passed for c in checks),
                "monodromy_check_max_error": max((c.error for c in checks), default=None)})
            for b, m in zip(br.bifurcations, br.bifurcation_measures):
                d = b.as_dict()
                d.update(branch=k, U1_amp=m.U1_amp, V1_amp=m.V1_amp, F_mesh_max=m.F_mesh_max)
                out["bifurcations"].append(d)
        return out


def _measures(family, orbits, sopt):
    return [orbit_measures(family, o, options=sopt)[0] for o in orbits]


def _start_orbit(family, lam0, n, sopt, transient):
    """Converged orbit at lam0: Newton from a direct-integration transient (a stable orbit
    is approached), else from the static state."""
    errs = []
    for tr in (transient, 0):
        try:
            return shoot(family, lam0, period_multiple=n, options=sopt, transient=tr)
        except ShootingError as e:
            errs.append(str(e))
    raise ShootingError(f"no periodic orbit found at lam = {lam0:g}: " + "; ".join(errs))


def _progress_bar(enabled, desc, lo, hi):
    """A tqdm bar of the share of [lo, hi] spanned by the branch so far (it may fold back),
    with the point count and the current lam."""
    if not enabled:
        return None, None
    from tqdm.auto import tqdm
    bar = tqdm(total=100, desc=desc, leave=False, dynamic_ncols=True,
               bar_format="{desc}: {percentage:3.0f}%|{bar}|{postfix}")
    span = {"n": 0, "min": math.inf, "max": -math.inf}

    def hook(lam):
        span["n"] += 1
        span["min"] = min(span["min"], lam)
        span["max"] = max(span["max"], lam)
        done = int(100 * (span["max"] - span["min"]) / (hi - lo))
        if done > bar.n:
            bar.update(min(done, 100) - bar.n)
        bar.set_postfix_str(f"{span['n']} points, lam = {lam:.5g}")
    return bar, hook


def _make_branch(family, res, sopt, label, wall):
    orbits = [p.orbit for p in res.points]
    return Branch(family, res.period_multiple, res.points, _measures(family, orbits, sopt),
                  res.bifurcations, _measures(family, [b.orbit for b in res.bifurcations], sopt),
                  stop_reason=res.stop_reason, wall_time=wall, label=label)


def _switch_children(branch: Branch, lam_range, copt, sopt, progress, depth, max_multiple):
    """Switch at every flip of ``branch`` onto the 2n branch (recursively up to
    ``max_multiple``); a flip already reached as the end of an earlier child is skipped."""
    reached = []
    for f in [b for b in branch.bifurcations if b.kind == FLIP]:
        if 2 * branch.period_multiple > max_multiple:
            break
        if any(abs(f.lam - r) < 1e-5 * abs(r) for r in reached):
            continue
        t0 = time.perf_counter()
        try:
            o2, t2 = switch_branch_at_flip(branch.family, f, shooting=sopt, options=copt,
                                           lam_range=lam_range)
        except ShootingError:
            continue
        bar, hook = _progress_bar(progress, f"n={o2.period_multiple} branch", *lam_range)
        try:
            res = continue_orbit(branch.family, o2, lam_range, tangent=t2, options=copt,
                                 shooting=sopt, progress=hook,
                                 parent_period=branch.period_multiple)
        finally:
            if bar is not None:
                bar.close()
        # the branch born at a flip starts there: prepend the flip orbit (same orbit,
        # traversed twice); if it ends by rejoining the parent, append the parent's flip
        # where it does
        start = BranchPoint(_doubled(f.orbit), f.tangent, 0.0, 0)
        res.points.insert(0, start)
        for b in res.bifurcations:
            b.index += 1
        if res.extra.get("junction") is not None:
            reached.append(res.extra["junction"].orbit.lam)
        elif res.stop_reason.startswith(("rejoined", "passed a junction")):
            last = res.points[-1].orbit.lam
            others = [b for b in branch.bifurcations if b.kind == FLIP and b is not f]
            if others:
                end = min(others, key=lambda b: abs(b.lam - last))
                res.points.append(BranchPoint(_doubled(end.orbit), end.tangent, 0.0, 0))
                reached.append(end.lam)
        child = _make_branch(branch.family, res, sopt, f"n={o2.period_multiple} from flip at "
                             f"{f.lam:.6g}", time.perf_counter() - t0)
        if depth > 1:
            _switch_children(child, lam_range, copt, sopt, progress, depth - 1, max_multiple)
        branch.children.append(child)
        reached.append(f.lam)


def _doubled(orb):
    """The n-periodic orbit as a 2n-periodic one (its multipliers squared)."""
    M2 = orb.monodromy @ orb.monodromy
    return PeriodicOrbit(orb.lam, orb.Omega1, 2 * orb.period_multiple, 2 * orb.T, orb.y0.copy(),
                         M2, sort_multipliers(orb.multipliers ** 2), [])


def frequency_response(params: GearPairParams, Omega1_range=(0.015, 0.3), *,
                       linearised: bool = False, bearing_model: str | None = None,
                       period_multiple: int = 1, Omega1_start: float | None = None,
                       switch_flips: bool = True, max_period_multiple: int = 2,
                       transient: int = 300, options: ContinuationOptions | None = None,
                       shooting: ShootingOptions | None = None, progress: bool = True) -> Branch:
    """Frequency-response diagram: the branch of periodic orbits of eq. (18) versus Omega1.

    Parameters
    ----------
    params : GearPairParams
    Omega1_range : (float, float)
        Normalised speed range followed.
    linearised : bool
        Linearised model (eight-coefficient bearings at each speed's equilibrium, b = 0;
        Fig. 8(a) curve 1).
    bearing_model : {"finite", "short"}, optional
        Override ``params.bearing_model`` (Fig. 8(a) curve 2: short-bearing theory).
    period_multiple : int
        n of the followed branch (1: mesh-periodic).
    Omega1_start : float, optional
        Speed of the start orbit (default: the lower end); the branch is followed upwards
        from there, and downwards too when it is inside the range.
    switch_flips : bool
        At each flip, switch onto the 2n branch and follow it.
    max_period_multiple : int
        Deepest period multiple switched onto (2: n = 2 only; 4: also the period-4 branches
        at the flips of the n = 2 branches, the start of the cascade of Fig. 11).
    transient : int
        Periods of direct integration from the static state before the first Newton solve.
    options, shooting : ContinuationOptions, ShootingOptions
    progress : bool
        tqdm progress bars.

    Returns
    -------
    Branch
        The n = 1 branch, its children in :attr:`Branch.children`.

    Examples
    --------
    >>> from gearfmu.physics.params import GearPairParams
    >>> br = frequency_response(GearPairParams(), (0.065, 0.09), switch_flips=False,
    ...                         progress=False)
    >>> [(b.kind, round(b.lam, 4)) for b in br.bifurcations]    # the Hopf point of this set
    [('hopf', 0.075)]
    """
    P = params if bearing_model is None else params.replace(bearing_model=bearing_model)
    lo, hi = sorted(map(float, Omega1_range))
    fam = ParameterFamily(P, "Omega1", linearised=linearised)
    copt = options or ContinuationOptions()
    sopt = shooting or ShootingOptions()
    start = lo if Omega1_start is None else float(Omega1_start)
    t0 = time.perf_counter()
    orb = _start_orbit(fam, start, period_multiple, sopt, transient)
    bar, hook = _progress_bar(progress, f"n={orb.period_multiple} branch", lo, hi)
    try:
        up = continue_orbit(fam, orb, (lo, hi), direction=+1, options=copt, shooting=sopt,
                            progress=hook)
        if start > lo:
            down = continue_orbit(fam, orb, (lo, hi), direction=-1, options=copt,
                                  shooting=sopt, progress=hook)
            n_down = len(down.points) - 1
            pts = down.points[::-1][:-1] + up.points
            # re-index bifurcations: downward ones lie between reversed points
            for b in down.bifurcations:
                b.index = n_down - 1 - b.index
            for b in up.bifurcations:
                b.index += n_down
            up.points = pts
            up.bifurcations = sorted(down.bifurcations + up.bifurcations, key=lambda b: b.index)
            up.stop_reason = f"down: {down.stop_reason}; up: {up.stop_reason}"
    finally:
        if bar is not None:
            bar.close()
    main = _make_branch(fam, up, sopt, f"n={orb.period_multiple}", time.perf_counter() - t0)
    if switch_flips:
        depth = max(0, int(round(math.log2(max(1, max_period_multiple) / orb.period_multiple))))
        if depth >= 1:
            _switch_children(main, (lo, hi), copt, sopt, progress, depth, max_period_multiple)
    return main
