"""Monodromy matrices and the nominal frequency-response branch: variational equations
against central differences (issue 14), in one process, best of ``--repeat`` rounds.

    python bench/bench_variational.py [--range 0.05 0.3] [--repeat 3] [--branch-repeat 1]

1. Monodromy matrix of the nominal five-DOF gear pair (tolerances 1e-11, the shooting
   default) at periodic orbits Omega1 = 0.045, 0.06, 0.1, 0.15 (all rattle: the teeth
   separate in every mesh period): ``FlowMap.monodromy`` with ``monodromy="variational"``
   against ``"central"`` (20 flow maps + 1), and the largest difference of the multipliers.
2. The nominal n = 1 branch end to end (``frequency_response``: 300-period transient,
   shooting, continuation, located bifurcations, orbit measures; no switching at flips)
   with each method.
"""
from __future__ import annotations

import argparse
import os
import time


def _best(fn, repeat):
    best = float("inf")
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--range", type=float, nargs=2, default=(0.05, 0.3))
    ap.add_argument("--repeat", type=int, default=5, help="rounds of the monodromy timing (5)")
    ap.add_argument("--branch-repeat", type=int, default=1, help="rounds of the branch (1)")
    a = ap.parse_args(argv)
    print(f"load average before the run {os.getloadavg()[0]:.2f} (2 cores)")
    import numpy as np

    from gearfmu.analysis import ParameterFamily, frequency_response
    from gearfmu.analysis.shooting import FlowMap, ShootingOptions, shoot, sort_multipliers
    from gearfmu.physics.params import GearPairParams

    P = GearPairParams()
    fam = ParameterFamily(P)
    var, cen = ShootingOptions(), ShootingOptions(monodromy="central")
    print("\nmonodromy matrix, nominal GearPair5, rtol = atol = 1e-11 (best of "
          f"{a.repeat}, 100 matrices per round)")
    hdr = f"{'Omega1':>8}{'central [ms]':>14}{'variational [ms]':>18}{'ratio':>8}{'max |d mu|':>12}"
    print(hdr)
    print("-" * len(hdr))
    ratios = []
    for lam in (0.045, 0.06, 0.1, 0.15):
        orb = shoot(fam, lam, transient=30)
        p = fam.kernel(lam)
        fv, fc = FlowMap(fam.model_id, p, orb.T, var), FlowMap(fam.model_id, p, orb.T, cen)
        fv.monodromy(orb.y0)
        tc = tv = float("inf")
        for _ in range(a.repeat):          # interleaved rounds: load changes hit both
            t, (_, Mc) = _best(lambda: [fc.monodromy(orb.y0) for _ in range(100)][-1], 1)
            tc = min(tc, t)
            t, (_, Mv) = _best(lambda: [fv.monodromy(orb.y0) for _ in range(100)][-1], 1)
            tv = min(tv, t)
        dmu = np.max(np.abs(sort_multipliers(np.linalg.eigvals(Mv))
                            - sort_multipliers(np.linalg.eigvals(Mc))))
        ratios.append(tc / tv)
        print(f"{lam:>8.3f}{tc * 10:>14.3f}{tv * 10:>18.3f}{tc / tv:>8.1f}{dmu:>12.1e}")

    print(f"\nnominal n = 1 branch over Omega1 = {a.range[0]} .. {a.range[1]} "
          f"(frequency_response, best of {a.branch_repeat})")
    frequency_response(P, (a.range[0], a.range[0] + 0.002), switch_flips=False,
                       progress=False, transient=5)
    best = {"central": [float("inf"), None], "variational": [float("inf"), None]}
    for _ in range(a.branch_repeat):       # interleaved rounds
        for name, so in (("central", cen), ("variational", var)):
            t, br = _best(lambda: frequency_response(P, tuple(a.range), switch_flips=False,
                                                     progress=False, shooting=so), 1)
            if t < best[name][0]:
                best[name] = [t, br]
    rows = [(name, t, len(br.points), br) for name, (t, br) in best.items()]
    hdr = f"{'monodromy':<14}{'wall [s]':>10}{'points':>8}{'bifurcations':>40}"
    print(hdr)
    print("-" * len(hdr))
    for name, t, npts, br in rows:
        bif = getattr(br, "bifurcations", [])
        desc = ", ".join(f"{b.kind} {b.orbit.lam:.7f}" for b in bif) if bif else "-"
        print(f"{name:<14}{t:>10.2f}{npts:>8d}  {desc}")
    print(f"\nmonodromy speed-up {min(ratios):.1f}x .. {max(ratios):.1f}x; branch end to end "
          f"{rows[0][1] / rows[1][1]:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
