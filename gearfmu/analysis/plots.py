"""Plots of the analyses (matplotlib, Agg): Campbell diagrams (paper Figs. 5, 7) and
frequency-response diagrams (Figs. 4, 8, 9). Kept apart from the physics: these functions
read result objects and write PNG files, nothing else."""
from __future__ import annotations

import numpy as np

_MARK = {"saddle-node": ("s", "saddle-node"), "flip": ("^", "flip"), "hopf": ("o", "Hopf")}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_campbell(res, path, *, decoupled=None, onset=None, title=""):
    """Natural frequencies versus Omega1 with the Omega1/2 line (Fig. 5(a), Fig. 7(a)).

    Coupled modes as black points (sorted by frequency at each speed, so the k-th column is
    not one mode throughout), the lowest as a line; decoupled gear 1 blue, gear 2 red points.
    Log frequency axis: the mesh mode (~1.2 omega0) and the film modes (~0.01-0.3) together.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    X = np.repeat(res.Omega1[:, None], res.n_modes, axis=1)
    ax.plot(X.ravel(), res.freq.ravel(), "k.", ms=2.5, label="coupled (all modes)")
    ax.plot(res.Omega1, res.freq[:, 0], "k-", lw=1.4, label="coupled, lowest")
    if decoupled is not None:
        for gear, c in ((1, "tab:blue"), (2, "tab:red")):
            f = np.where(decoupled.gear == gear, decoupled.freq, np.nan)
            Xd = np.repeat(decoupled.Omega1[:, None], decoupled.n_modes, axis=1)
            ax.plot(Xd.ravel(), f.ravel(), ".", color=c, ms=1.5,
                    label=f"gear {gear} alone (k_g = c_g = 0)")
    ax.plot(res.Omega1, 0.5 * res.Omega1, "--", color="grey", label="Omega1 / 2")
    if onset is not None:
        ax.axvline(onset, color="tab:green", lw=0.8, label=f"onset Omega1 = {onset:.4f}")
    ax.set_yscale("log")
    ax.set_xlabel("Omega1 = omega1 / omega0")
    ax.set_ylabel("natural frequency |lambda| / omega0")
    ax.set_title(title or "linearised gear pair: natural frequencies")
    ax.legend(fontsize=8, markerscale=3)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    from gearfmu.atomicio import save_figure
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def plot_damping(res, path, *, onset=None, title=""):
    """Damping ratios versus Omega1 (Fig. 5(b)); the lowest-frequency mode as a line."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    X = np.repeat(res.Omega1[:, None], res.n_modes, axis=1)
    ax.plot(X.ravel(), res.zeta.ravel(), "k.", ms=2.5, label="all oscillatory modes")
    ax.plot(res.Omega1, res.zeta[:, 0], "-", color="tab:blue", lw=1.4, label="lowest mode")
    ax.axhline(0.0, color="k", lw=0.6)
    if onset is not None:
        ax.axvline(onset, color="tab:green", lw=0.8, label=f"onset Omega1 = {onset:.4f}")
    ax.set_ylim(-1.0, 1.05)
    ax.set_xlabel("Omega1 = omega1 / omega0")
    ax.set_ylabel("damping ratio zeta = -Re lambda / |lambda|")
    ax.set_title(title or "linearised gear pair: damping ratios")
    ax.legend(fontsize=8, markerscale=3)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    from gearfmu.atomicio import save_figure
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def _segments(rows, key):
    """Consecutive runs of equal stability (each run shares its end point with the next)."""
    x = np.array([r["Omega1"] for r in rows])
    y = np.array([r[key] for r in rows])
    st = np.array([r["stable"] for r in rows], dtype=bool)
    out = []
    i = 0
    while i < len(rows):
        j = i
        while j + 1 < len(rows) and st[j + 1] == st[i]:
            j += 1
        out.append((x[i:j + 2], y[i:j + 2], st[i]))
        i = j + 1
    return out


def plot_response(branch, path, *, linear=None, title="", keys=("U1_amp", "V1_amp", "F_mesh_max")):
    """Frequency-response diagram: stable solid, unstable dashed, bifurcations marked; the
    linearised model (Fig. 8(a) curve 1) in grey when given."""
    plt = _plt()
    labels = {"U1_amp": "max |U1| (u1 / Cr)", "V1_amp": "max |V1| (v1 / Cr)",
              "F_mesh_max": "max F_mesh / (M10/R1)", "U1_pp": "U1 max - min",
              "V1_pp": "V1 max - min"}
    fig, axes = plt.subplots(len(keys), 1, figsize=(7.5, 3.0 * len(keys)), sharex=True)
    axes = np.atleast_1d(axes)
    colors = ["k", "tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:olive"]
    for ax, key in zip(axes, keys):
        for k, br in enumerate(branch.all_branches()):
            rows = br.rows(k)
            c = colors[min(br.period_multiple.bit_length() - 1, len(colors) - 1)]
            for x, y, st in _segments(rows, key):
                ax.plot(x, y, "-" if st else "--", color=c, lw=1.2)
            for r in rows:
                if r["bifurcation"]:
                    m, _ = _MARK[r["bifurcation"]]
                    ax.plot(r["Omega1"], r[key], m, color="tab:red", ms=5, mfc="none")
        if linear is not None:
            for x, y, st in _segments(linear.rows(0), key):
                ax.plot(x, y, "-" if st else "--", color="grey", lw=1.0)
        ax.set_ylabel(labels.get(key, key))
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], color="k", ls="-", label="n = 1 stable"),
               plt.Line2D([], [], color="k", ls="--", label="n = 1 unstable"),
               plt.Line2D([], [], color="tab:blue", ls="-", label="n = 2")]
    if any(br.period_multiple >= 4 for br in branch.all_branches()):
        handles.append(plt.Line2D([], [], color="tab:orange", ls="-", label="n = 4"))
    if linear is not None:
        handles.append(plt.Line2D([], [], color="grey", label="linearised (eq. 20, b = 0)"))
    for kind, (m, lab) in _MARK.items():
        handles.append(plt.Line2D([], [], marker=m, color="tab:red", ls="", mfc="none", label=lab))
    axes[0].legend(handles=handles, fontsize=7, ncol=2)
    axes[0].set_title(title or "frequency response of the five-DOF gear pair (eq. 18)")
    axes[-1].set_xlabel("Omega1 = omega1 / omega0")
    fig.tight_layout()
    from gearfmu.atomicio import save_figure
    save_figure(fig, path, dpi=120)
    plt.close(fig)
