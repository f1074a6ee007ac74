"""The speed-scale study of issue #17 (docs/calibration.md): one command recomputes its numbers.

    python bench/calibration.py                   # every reading and variant (about 15 min)
    python bench/calibration.py --quick           # onset and Hopf points only (about 1 min)
    python bench/calibration.py --only A B1-n12   # some readings

The readings and measurements are :mod:`gearfmu.analysis.calibration`. Results go to
``bench/results/calibration.json`` (not committed); the Markdown table to stdout.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gearfmu.analysis.calibration import PAPER, READINGS, derived, inside, measure, ratio

#: what a second fitted parameter, the tooth count, would need (n1 does not enter the linearised
#: onset, so the first fit is unchanged): not readings of their own
VARIANTS = ("B1-n10", "B1-n11", "B1-n12", "C-n20")


def _fmt(v, nd=4):
    if v is None:
        return "—"
    if isinstance(v, (tuple, list)) and len(v) == 2 and not isinstance(v[0], list):
        return f"{v[0]:g}-{v[1]:g}"
    if isinstance(v, list):
        return ", ".join(f"{x:.{nd}g}" for x in v) or "none"
    return f"{v:.{nd}g}"


def table(results: dict) -> str:
    names = list(results)
    rows = ["| number | paper | " + " | ".join(names) + " |",
            "| --- | --- | " + " | ".join("---" for _ in names) + " |"]
    for key, (src, pv) in PAPER.items():
        cells = []
        for n in names:
            v = results[n].get(key)
            r = ratio(v, pv)
            cells.append("—" if v is None else
                         f"{v:.4g} ({r:.2f}{', ok' if inside(v, pv) else ''})")
        rows.append(f"| {src} | {_fmt(pv)} | " + " | ".join(cells) + " |")
    for key, label in (("flips_z005", "n = 1 flips, zeta_g = 0.005"),
                       ("flips_n2_z005", "n = 2 flips, zeta_g = 0.005"),
                       ("saddle_nodes", "n = 1 saddle-nodes, zeta_g = 0.05"),
                       ("flips", "n = 1 flips, zeta_g = 0.05"),
                       ("x_c", "x_c [m]"), ("omega0", "omega0 [rad/s]"), ("m1_over_m", "m1/m"),
                       ("n1", "n1"), ("onset_rad_s", "onset [rad/s]")):
        rows.append(f"| {label} | | " + " | ".join(_fmt(results[n].get(key)) for n in names) + " |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="onset and Hopf points only")
    ap.add_argument("--only", nargs="*", help="readings or variants to run")
    ap.add_argument("--out", default="bench/results/calibration.json")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    results = json.loads(out.read_text()) if out.exists() and a.only else {}
    for r in results.values():
        if "flips_z005" in r:
            derived(r)
    for name in a.only or list(READINGS) + list(VARIANTS):
        r = measure(name, full=not a.quick)
        results[name] = {**results.get(name, {}), **r}   # a quick run keeps stored branches
        r = results[name]
        print(f"{name}: {r['description']}: onset {r['onset']:.5g}, Hopf {_fmt(r['hopf'])}, "
              f"Hopf(0.005) {_fmt(r['hopf_z005'])}, flips(0.005) {_fmt(r.get('flips_z005'))}, "
              f"n=2 flips(0.005) {_fmt(r.get('flips_n2_z005'))} [{r['seconds']:.0f} s]", flush=True)
        out.write_text(json.dumps(results, indent=1))
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
