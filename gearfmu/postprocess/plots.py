"""Plotting helpers: figures without pyplot (Agg canvas), returned and saved as PNG when given a path."""
from __future__ import annotations

import math
import os
from typing import Mapping, Sequence

import numpy as np

from gearfmu.postprocess.orbit import Orbit
from gearfmu.postprocess.spectrum import Spectrum


# ------------------------------------------------------------------------------------------
# plotting (matplotlib, Agg canvas, no pyplot)
# ------------------------------------------------------------------------------------------
def _figure(ax, figsize):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if ax is not None:
        return ax.figure, ax
    # fixed margins, not the constrained-layout engine: that engine lays the figure out again
    # on every draw, which doubled the time to save these figures (issue 27)
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    fixed_margins(fig)
    return fig, fig.add_subplot()


def fixed_margins(fig, *, left: float = 0.8, right: float = 0.2, bottom: float = 0.55,
                  top: float = 0.35, hspace: float | None = None) -> None:
    """Place the subplots of `fig` with margins given in inches (room for the tick labels
    and axis labels of the default font, and a title): the same look at any figure size,
    without a layout engine."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        hspace=hspace)


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def _power_of_ten(y, pos=None) -> str:
    """``10`` with the exponent in Unicode superscripts for an exact power of ten, else no label."""
    if not y > 0:
        return ""
    e = round(math.log10(y))
    return "10" + str(e).translate(_SUPERSCRIPT) if abs(math.log10(y) - e) < 1e-9 else ""


def power_of_ten_labels(axis) -> None:
    """Label the decades of a log-scale `axis` as 10 with a superscript exponent in plain
    text, without minor ticks. matplotlib's default log formatter writes the same label in
    mathtext, whose parser costs about 0.13 s CPU at its first use in a process, and the
    eight minor ticks per decade (each tick is two lines and two texts) cost about a third
    of the figure's drawing: together a fifth of the figures' share of a ``gearfmu run``
    (issue 27)."""
    from matplotlib.ticker import FuncFormatter, NullLocator
    axis.set_major_formatter(FuncFormatter(_power_of_ten))
    axis.set_minor_locator(NullLocator())


def _save(fig, path):
    if path is not None:
        os.makedirs(os.path.dirname(os.path.abspath(os.fspath(path))), exist_ok=True)
        from gearfmu.atomicio import save_figure
        save_figure(fig, path, dpi=120)
    return fig


def plot_orbits(orbits: Sequence[Orbit] | Orbit, *, labels: Sequence[str] | None = None, ax=None,
                path=None, clearance_circle: bool = True):
    """Gear-centre orbits in the (U, V) = (u, v)/Cr plane, with the clearance circle.

    Parameters
    ----------
    orbits : Orbit or sequence of Orbit
    labels : sequence of str, optional
        Legend entries (default "gear 1", "gear 2", ...).
    ax : matplotlib Axes, optional
        Draw into this axes instead of a new figure.
    path : path-like, optional
        Save a PNG here.
    clearance_circle : bool
        Draw the unit circle (eccentricity ratio 1).

    Returns
    -------
    matplotlib.figure.Figure
    """
    orbits = [orbits] if isinstance(orbits, Orbit) else list(orbits)
    labels = labels or [f"gear {i + 1}" for i in range(len(orbits))]
    fig, ax = _figure(ax, (5, 5))
    if clearance_circle:
        th = np.linspace(0, 2 * np.pi, 361)
        ax.plot(np.cos(th), np.sin(th), color="0.6", lw=0.8, label="clearance")
    for o, lab in zip(orbits, labels):
        ax.plot(o.U, o.V, lw=0.8, label=lab)
    ax.set_aspect("equal")
    ax.set_xlabel("U = u / Cr")
    ax.set_ylabel("V = v / Cr")
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def plot_time_history(t, series: Mapping[str, np.ndarray], *, ax=None, path=None, xlabel: str = "t [s]"):
    """Time histories of several signals on one axes (e.g. ``{"F / (M10/R1)": ratio}``).

    Parameters
    ----------
    t : (m,) array_like
        Time [s].
    series : mapping label -> (m,) array
    ax : matplotlib Axes, optional
    path : path-like, optional
        Save a PNG here.
    xlabel : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _figure(ax, (7, 3.5))
    for lab, y in series.items():
        ax.plot(t, y, lw=0.8, label=lab)
    ax.set_xlabel(xlabel)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(True, lw=0.3)
    return _save(fig, path)


def plot_spectrum(spec: Spectrum, *, f_spin: float | None = None, ax=None, path=None, label: str | None = None):
    """Amplitude spectrum on a log scale; with ``f_spin`` [Hz] the axis is f / f_spin and
    the synchronous and half-synchronous lines are marked.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _figure(ax, (7, 3.5))
    x = spec.f / f_spin if f_spin else spec.f
    ax.semilogy(x, np.maximum(spec.amplitude, 1e-300), lw=0.8, label=label)
    power_of_ten_labels(ax.yaxis)
    if f_spin:
        for r in (-1.0, -0.5, 0.5, 1.0):
            if x.min() <= r <= x.max():
                ax.axvline(r, color="0.7", lw=0.6, ls="--")
        ax.set_xlabel("f / f_spin")
    else:
        ax.set_xlabel("f [Hz]")
    ax.set_ylabel("amplitude")
    ax.grid(True, lw=0.3)
    if label:
        ax.legend(fontsize=8)
    return _save(fig, path)


def plot_section(points, *, coords: tuple = (0, 1), labels: tuple = ("x0", "x1"), ax=None, path=None,
                 title: str | None = None):
    """Scatter of Poincare points in two coordinates.

    Parameters
    ----------
    points : (N, d) array_like
    coords : (int, int)
        Column indices plotted.
    labels : (str, str)
        Axis labels.
    ax, path, title :
        As in :func:`plot_orbits`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    P = np.asarray(points, dtype=float)
    P = P[:, None] if P.ndim == 1 else P
    fig, ax = _figure(ax, (5, 5))
    if P.shape[1] == 1:
        ax.plot(P[:-1, 0], P[1:, 0], ".", ms=2)
        ax.set_xlabel("x_k")
        ax.set_ylabel("x_k+1")
    else:
        ax.plot(P[:, coords[0]], P[:, coords[1]], ".", ms=2)
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
    if title:
        ax.set_title(title)
    return _save(fig, path)


def plot_bifurcation(branches: Mapping[str, tuple], *, coord: int = 0, path=None,
                     xlabel: str = "parameter", ylabel: str | None = None, failed: Mapping | None = None):
    """Bifurcation (orbit) diagram: Poincare points against the swept parameter, one panel
    per branch (up and down panels side by side show hysteresis).

    Parameters
    ----------
    branches : mapping name -> (values, points_list)
        Per branch (e.g. ``"up"``, ``"down"``) the parameter values and, for each, an (N, d)
        array of section points (None for a failed point).
    coord : int
        Column of the points plotted.
    path : path-like, optional
        Save a PNG here.
    xlabel, ylabel : str
    failed : mapping name -> values, optional
        Parameter values of failed points (marked with crosses on the axis).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = list(branches) or [""]
    height = 2.6 * len(names) + 0.6
    # a fixed layout: the constrained-layout engine doubles the time to save this figure,
    # which is the serial tail of every sweep
    fig = Figure(figsize=(7.5, height))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.1, right=0.98, top=1 - 0.15 / height, bottom=0.55 / height,
                        hspace=0.12)
    axes = fig.subplots(len(names), 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    colors = {"up": "tab:blue", "down": "tab:red"}
    for i, (ax, name) in enumerate(zip(axes, names)):
        vals, pts = branches.get(name, ((), ()))
        xs, ys = [], []
        for v, p in zip(vals, pts):
            if p is None:
                continue
            p = np.asarray(p, dtype=float)
            p = p[:, None] if p.ndim == 1 else p
            if p.size == 0:
                continue
            xs.append(np.full(p.shape[0], v))
            ys.append(p[:, coord])
        if xs:
            ax.plot(np.concatenate(xs), np.concatenate(ys), ".", ms=1.5, alpha=0.7,
                    color=colors.get(name, f"C{i + 2}"), label=f"{name}")
        bad = list((failed or {}).get(name, ()))
        if bad:
            ax.plot(bad, np.zeros(len(bad)), "x", color="k", ms=6, transform=ax.get_xaxis_transform(),
                    clip_on=False, label="failed")
        ax.set_ylabel(ylabel or f"section coordinate {coord}")
        ax.grid(True, lw=0.3)
        if name:
            ax.legend(loc="upper left", fontsize=8, markerscale=4)
    axes[-1].set_xlabel(xlabel)
    return _save(fig, path)
