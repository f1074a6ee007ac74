"""Command line: ``gearfmu run``, ``gearfmu build``.

``gearfmu run`` is the project's main job. Until the co-simulation master lands it integrates
the nominal six-DOF gear pair directly with the package's kernels and writes
``results/<name>/timeseries.csv``, ``summary.json`` and ``orbit.png``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np


def _direct_nominal(out: Path, Omega1: float, n_periods: int, transient: int) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .models import GearPair6
    from .params import GearPairParams

    P = GearPairParams()
    model = GearPair6(P)
    omega1 = Omega1 * P.omega0
    T_M = 2 * math.pi / (P.n1 * omega1)
    x0 = model.static_state(omega1)
    t_end = n_periods * T_M
    t_eval = np.linspace(0.0, t_end, n_periods * 64 + 1)
    t0 = time.perf_counter()
    print(f"gearfmu run: six-DOF nominal gear pair, Omega1 = {Omega1} ({omega1:.1f} rad/s), "
          f"{n_periods} mesh periods ...", flush=True)
    sol = model.simulate(x0, (0.0, t_end), t_eval=t_eval, event=model.mesh_section_event())
    wall = time.perf_counter() - t0
    outs = sol.outputs()
    out.mkdir(parents=True, exist_ok=True)
    cols = {"time": sol.t}
    for i, name in enumerate(model.state_names):
        cols[f"gear.{name}"] = sol.x[:, i]
    for name in ("w", "F_mesh", "Fb1x", "Fb1y", "Fb2x", "Fb2y"):
        cols[f"gear.{name}"] = outs[name]
    header = ",".join(cols)
    np.savetxt(out / "timeseries.csv", np.column_stack(list(cols.values())), delimiter=",",
               header=header, comments="")
    keep = sol.t >= transient * T_M
    Cr = P.clearance
    ev_keep = sol.t_events >= transient * T_M
    pts = sol.x_events[ev_keep][:, [0, 1]] / Cr
    np.savetxt(out / "poincare.csv", np.column_stack([sol.t_events[ev_keep], pts]), delimiter=",",
               header="time,U1,V1", comments="")
    F_static = P.M1.M0 / P.R1
    summary = {
        "model": "GearPair6 (direct)", "Omega1": Omega1, "omega1_rad_s": omega1,
        "mesh_periods": n_periods, "transient_periods": transient, "wall_time_s": wall,
        "U1_range": [float(sol.x[keep, 0].min() / Cr), float(sol.x[keep, 0].max() / Cr)],
        "V1_range": [float(sol.x[keep, 1].min() / Cr), float(sol.x[keep, 1].max() / Cr)],
        "F_mesh_max_over_static": float(outs["F_mesh"][keep].max() / F_static),
        "poincare_points": int(pts.shape[0]),
        "integrator": sol.stats,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.5))
    ax[0].plot(sol.x[keep, 0] / Cr, sol.x[keep, 1] / Cr, lw=0.6)
    ax[0].plot(pts[:, 0], pts[:, 1], "r.", ms=3, label="Poincare (n1 phi1 = 0 mod 2 pi)")
    ax[0].set_xlabel("U1 = u1/Cr")
    ax[0].set_ylabel("V1 = v1/Cr")
    ax[0].set_title(f"driving-gear orbit, Omega1 = {Omega1}")
    ax[0].set_aspect("equal", "datalim")
    ax[0].legend(fontsize=8)
    ax[1].plot(sol.t[keep] / T_M, outs["F_mesh"][keep] / F_static, lw=0.6)
    ax[1].set_xlabel("t / T_M")
    ax[1].set_ylabel("F_mesh / (M1/R1)")
    ax[1].set_title("mesh force over its static value")
    fig.tight_layout()
    fig.savefig(out / "orbit.png", dpi=120)
    plt.close(fig)
    print(f"wrote {out}/timeseries.csv, poincare.csv, summary.json, orbit.png "
          f"({wall:.2f} s integration)")
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="gearfmu", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the main job (default: nominal gear pair)")
    r.add_argument("scenario", nargs="?", default=None, help="scenario TOML (not yet supported)")
    r.add_argument("--out", default=None, help="output directory (default results/<name>)")
    r.add_argument("--Omega1", type=float, default=0.15, help="normalised spin speed of gear 1")
    r.add_argument("--periods", type=int, default=600, help="mesh periods to integrate")
    r.add_argument("--transient", type=int, default=400, help="mesh periods discarded as transient")
    b = sub.add_parser("build", help="build the FMUs into fmus/")
    b.add_argument("--out", default="fmus", help="output directory")
    a = ap.parse_args(argv)
    if a.cmd == "run":
        if a.scenario is not None:
            ap.error("scenario files are not supported yet; run without arguments")
        out = Path(a.out or "results/nominal-direct")
        _direct_nominal(out, a.Omega1, a.periods, a.transient)
        return 0
    if a.cmd == "build":
        from .fmi.build import build_all
        for path in build_all(a.out):
            print(f"built {path}")
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
