"""Analyses of recorded responses: orbits, spectra and whirl, mesh force, Poincare sections,
classification of the motion, and plotting helpers (paper sections 5-6; physics-notes section 6).

Everything here is a pure function of arrays, except the section builders
(:func:`stroboscopic_section`, :func:`mesh_angle_section`, :func:`hyperplane_section`),
which ask a *simulator* for the exact section points. A simulator is anything with
``simulate(x0, (t0, t1), t_eval=..., event=...) -> solution`` (``solution.t``, ``.x``,
``.t_events``, ``.x_events``), ``state_names``, ``to_kernel`` and ``from_kernel``: the direct
models :class:`~gearfmu.models.GearPair5` and :class:`~gearfmu.models.GearPair6` provide it.
Recorded co-simulation results (arrays ``time`` plus columns such as ``gear.u1``) enter through
:func:`columns`; from samples alone only :func:`stroboscopic_samples` (exact, when the
recording grid contains the section times) and :func:`hermite_section` (an estimate, accuracy
stated there) are offered, never interpolation of a coarse grid at the section.

Units: SI in and out unless a function says "normalised" (lengths by Cr, as the paper's
U1 = u1/Cr). Frequencies in Hz, angular speeds in rad/s.

Plotting helpers build :class:`matplotlib.figure.Figure` objects without pyplot (no global
state; the Agg canvas), return the figure and save a PNG when given ``path``.

References
----------
.. [1] Theodossiades S., Natsiavas S., "On geared rotordynamic systems with oil journal
   bearings", J. Sound Vib. 243(4) (2001) 721-745, sections 5-6, Figs. 9, 11, 12.
.. [2] Rosenstein M. T., Collins J. J., De Luca C. J., "A practical method for calculating
   largest Lyapunov exponents from small data sets", Physica D 65 (1993) 117-134.
.. [3] Grassberger P., Procaccia I., "Measuring the strangeness of strange attractors",
   Physica D 9 (1983) 189-208.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .errors import ParameterError

__all__ = [
    "columns", "window", "Orbit", "orbit", "gear_orbits",
    "Spectrum", "spectrum", "dominant_peak", "Whirl", "whirl",
    "static_mesh_force", "mesh_force_ratio", "MeshForceStats", "mesh_force_stats",
    "Section", "kernel_points", "forcing_period", "stroboscopic_section", "stroboscopic_samples",
    "mesh_angle_section", "hyperplane_section", "kernel_hyperplane", "hermite_section",
    "fmu_section", "fmu_section_names", "FMU_SECTION_STATES",
    "KINDS", "Classification", "classify", "correlation_dimension",
    "plot_orbits", "plot_time_history", "plot_spectrum", "plot_section", "plot_bifurcation",
]

_TIME_KEYS = ("time", "t")


# ------------------------------------------------------------------------------------------
# recorded responses
# ------------------------------------------------------------------------------------------
def columns(record, *names: str, prefix: str = "") -> tuple[np.ndarray, ...]:
    """Float arrays of named columns of a recorded response.

    Parameters
    ----------
    record : Solution, mapping or structured array
        A :class:`~gearfmu.models.Solution` (``sol.t`` and ``sol[name]``, derived outputs
        included), a mapping ``name -> array`` or a numpy structured array, as recorded by a
        co-simulation master (``time`` plus columns such as ``gear.u1``).
    *names : str
        Column names without ``prefix``; ``"time"`` (or ``"t"``) is the time axis.
    prefix : str
        Prepended to every name except the time axis (e.g. ``"gear."``).

    Returns
    -------
    tuple of ndarray
        One array per name, in order.

    Raises
    ------
    KeyError
        A column is missing (the message lists the name looked up).
    """
    out = []
    for name in names:
        if name in _TIME_KEYS:
            arr = getattr(record, "t", None) if not isinstance(record, Mapping) else None
            if arr is None:
                for key in _TIME_KEYS:
                    try:
                        arr = record[key]
                        break
                    except (KeyError, ValueError, IndexError):
                        continue
            if arr is None:
                raise KeyError("no time axis ('time' or 't') in the record")
        else:
            key = prefix + name
            try:
                arr = record[key]
            except (KeyError, ValueError, IndexError):
                raise KeyError(f"column {key!r} not in the record") from None
        out.append(np.asarray(arr, dtype=float))
    return tuple(out)


def window(t, *arrays, t_start: float | None = None, t_end: float | None = None):
    """The part of a time history with ``t_start <= t <= t_end`` (e.g. after the transient).

    Parameters
    ----------
    t : (m,) array_like
        Time [s].
    *arrays : (m, ...) array_like
        Histories sampled at ``t``.
    t_start, t_end : float, optional
        Bounds [s]; ``None`` keeps that end.

    Returns
    -------
    tuple of ndarray
        ``(t_w, a1_w, a2_w, ...)``.
    """
    t = np.asarray(t, dtype=float)
    keep = np.ones(t.shape, dtype=bool)
    if t_start is not None:
        keep &= t >= t_start
    if t_end is not None:
        keep &= t <= t_end
    if not keep.any():
        raise ParameterError("t_start/t_end", (t_start, t_end),
                             f"a window that contains samples (record spans {t[0]:g}..{t[-1]:g} s)", "s")
    return (t[keep],) + tuple(np.asarray(a)[keep] for a in arrays)


# ------------------------------------------------------------------------------------------
# orbits
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Orbit:
    """A gear-centre orbit normalised by the radial clearance: U = u/Cr, V = v/Cr.

    Attributes
    ----------
    t : ndarray
        Time [s].
    U, V : ndarray
        Normalised displacements normal to and along the line of action.
    """

    t: np.ndarray
    U: np.ndarray
    V: np.ndarray

    @property
    def eccentricity(self) -> np.ndarray:
        """Eccentricity ratio |(U, V)| along the orbit (1 = the journal touches the sleeve)."""
        return np.hypot(self.U, self.V)

    @property
    def max_eccentricity(self) -> float:
        """Largest eccentricity ratio reached."""
        return float(self.eccentricity.max())

    @property
    def centre(self) -> tuple[float, float]:
        """Mean position (U, V)."""
        return float(self.U.mean()), float(self.V.mean())

    @property
    def amplitude(self) -> float:
        """Largest distance from the mean position (the orbit's radius for a circular whirl)."""
        cu, cv = self.centre
        return float(np.hypot(self.U - cu, self.V - cv).max())

    @property
    def peak_to_peak(self) -> tuple[float, float]:
        """Peak-to-peak excursions of U and V (the paper's response diagrams plot these)."""
        return float(np.ptp(self.U)), float(np.ptp(self.V))


def orbit(t, u, v, clearance: float, *, t_start: float | None = None) -> Orbit:
    """The orbit (u, v) / Cr of one gear centre after ``t_start``.

    Parameters
    ----------
    t, u, v : (m,) array_like
        Time [s] and displacements [m].
    clearance : float
        Radial clearance Cr [m].
    t_start : float, optional
        Start of the analysed window [s] (skip the transient).

    Returns
    -------
    Orbit
    """
    if not clearance > 0:
        raise ParameterError("clearance", clearance, "> 0", "m")
    t, u, v = window(t, u, v, t_start=t_start)
    return Orbit(t, u / clearance, v / clearance)


def gear_orbits(record, clearance: float, *, t_start: float | None = None,
                prefix: str = "") -> tuple[Orbit, Orbit]:
    """Orbits of both gear centres, normalised by Cr (columns ``u1, v1, u2, v2``).

    Parameters
    ----------
    record : Solution, mapping or structured array
        See :func:`columns`.
    clearance : float
        Radial clearance Cr [m].
    t_start : float, optional
        Start of the analysed window [s].
    prefix : str
        Column prefix of a co-simulation record (e.g. ``"gear."``).

    Returns
    -------
    (Orbit, Orbit)
        Driving gear, driven gear.
    """
    t, u1, v1, u2, v2 = columns(record, "time", "u1", "v1", "u2", "v2", prefix=prefix)
    return (orbit(t, u1, v1, clearance, t_start=t_start), orbit(t, u2, v2, clearance, t_start=t_start))


# ------------------------------------------------------------------------------------------
# spectra and whirl
# ------------------------------------------------------------------------------------------
def _uniform_step(t) -> float:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 8:
        raise ParameterError("t", f"{t.size} samples", "a 1-D uniform grid of at least 8 samples", "s")
    dt = np.diff(t)
    h = float(dt.mean())
    # a master's grid t0 + (n + 1) h is uniform to rounding; anything more is a different grid
    if not (h > 0 and np.max(np.abs(dt - h)) <= 1e-6 * h):
        raise ParameterError("t", f"steps {dt.min():.6g}..{dt.max():.6g} s",
                             "a uniform grid (spectra are not computed on non-uniform samples; "
                             "record or simulate on a uniform t_eval)", "s")
    return h


@dataclass(frozen=True)
class Spectrum:
    """Power spectrum of a uniformly sampled signal.

    Attributes
    ----------
    f : ndarray
        Frequencies [Hz], ascending; two-sided (negative frequencies included) for a complex
        signal, one-sided for a real one.
    power : ndarray
        Power per bin with "spectrum" scaling: a real sinusoid of amplitude A gives a peak of
        A^2/2, a rotating phasor A exp(i 2 pi f t) one of A^2 (before window scalloping).
    onesided : bool
        Whether ``f`` is one-sided (real input).
    resolution : float
        Bin spacing [Hz].
    method : str
        ``"welch"`` or ``"fft"``.
    """

    f: np.ndarray
    power: np.ndarray
    onesided: bool
    resolution: float
    method: str

    @property
    def amplitude(self) -> np.ndarray:
        """Amplitude per bin: sqrt(2 P) (real signal) or sqrt(P) (complex phasor)."""
        return np.sqrt((2.0 if self.onesided else 1.0) * self.power)


def spectrum(t, x, *, t_start: float | None = None, method: str = "welch", window_name: str = "hann",
             nperseg: int | None = None, detrend: str | bool = "constant") -> Spectrum:
    """Windowed FFT or Welch spectrum of a signal on a uniform grid, after ``t_start``.

    Parameters
    ----------
    t : (m,) array_like
        Uniform time grid [s] (checked: relative step deviation <= 1e-6).
    x : (m,) array_like, real or complex
        The signal; a complex ``u + 1j v`` separates forward (f > 0 for counter-clockwise
        whirl) from backward whirl.
    t_start : float, optional
        Discard samples before this time (the transient).
    method : {"welch", "fft"}
        ``"fft"``: one windowed periodogram over the whole window (finest resolution
        1/duration, for line spectra); ``"welch"``: averaged segments of ``nperseg`` samples
        with 50 % overlap (lower variance, for broadband responses).
    window_name : str
        A :func:`scipy.signal.get_window` name.
    nperseg : int, optional
        Welch segment length (default: a quarter of the samples).
    detrend : {"constant", "linear", False}
        Removed from each segment before the transform.

    Returns
    -------
    Spectrum
    """
    from scipy import signal

    t, x = window(t, x, t_start=t_start)
    h = _uniform_step(t)
    x = np.asarray(x)
    cplx = np.iscomplexobj(x)
    n = x.size
    if method == "fft":
        f, p = signal.periodogram(x, fs=1.0 / h, window=window_name, detrend=detrend,
                                  return_onesided=not cplx, scaling="spectrum")
        res = 1.0 / (n * h)
    elif method == "welch":
        seg = int(nperseg) if nperseg is not None else max(8, n // 4)
        seg = min(seg, n)
        f, p = signal.welch(x, fs=1.0 / h, window=window_name, nperseg=seg, noverlap=seg // 2,
                            detrend=detrend, return_onesided=not cplx, scaling="spectrum")
        res = 1.0 / (seg * h)
    else:
        raise ParameterError("method", method, "'welch' or 'fft'")
    order = np.argsort(f)
    return Spectrum(f[order], np.asarray(p)[order], not cplx, res, method)


def dominant_peak(spec: Spectrum, f_lo: float, f_hi: float) -> tuple[float, float]:
    """The largest spectral line with ``f_lo < f < f_hi`` [Hz], refined between bins.

    The peak bin and its two neighbours are fitted with a parabola in log power (Gaussian
    interpolation; for a Hann window the frequency error is a few hundredths of a bin).

    Parameters
    ----------
    spec : Spectrum
    f_lo, f_hi : float
        Open search band [Hz] (signed for a two-sided spectrum).

    Returns
    -------
    (float, float)
        Peak frequency [Hz] and its amplitude (units of the signal, see
        :attr:`Spectrum.amplitude`; corrected for the interpolated peak height).
    """
    sel = np.flatnonzero((spec.f > f_lo) & (spec.f < f_hi))
    if sel.size == 0:
        raise ParameterError("band", (f_lo, f_hi), f"a band containing spectral bins "
                             f"(resolution {spec.resolution:.6g} Hz)", "Hz")
    i = int(sel[np.argmax(spec.power[sel])])
    f0, p0 = float(spec.f[i]), float(spec.power[i])
    if 0 < i < spec.f.size - 1 and spec.power[i - 1] > 0 and spec.power[i + 1] > 0 and p0 > 0:
        a, b, c = np.log(spec.power[i - 1]), np.log(p0), np.log(spec.power[i + 1])
        den = a - 2 * b + c
        if den < 0:
            d = 0.5 * (a - c) / den
            f0 = f0 + d * (spec.f[i + 1] - spec.f[i])
            p0 = math.exp(b - 0.25 * (a - c) * d)
    amp = math.sqrt((2.0 if spec.onesided else 1.0) * p0)
    return f0, amp


@dataclass(frozen=True)
class Whirl:
    """Dominant sub-synchronous whirl component of a gear-centre orbit.

    Attributes
    ----------
    ratio : float
        f_whirl / f_spin, with f_spin = |omega1| / (2 pi) (the paper's oil whirl: near 0.5).
    f_whirl, f_spin : float
        Frequencies [Hz] (f_whirl > 0).
    direction : str
        ``"forward"`` (whirl in the sense of the spin) or ``"backward"``.
    amplitude : float
        Radius of the whirl component (units of the input, e.g. normalised by Cr).
    power_fraction : float
        Share of the fluctuating power within +-3 bins of the peak (near 1: the whirl
        dominates the motion).
    resolution : float
        Spectral resolution expressed as a ratio (bin / f_spin).
    """

    ratio: float
    f_whirl: float
    f_spin: float
    direction: str
    amplitude: float
    power_fraction: float
    resolution: float


def whirl(t, u, v, omega1, *, t_start: float | None = None, band: tuple = (0.05, 0.95),
          method: str = "fft", nperseg: int | None = None) -> Whirl:
    """Dominant sub-synchronous whirl of an orbit (u, v), as a fraction of the spin frequency.

    The spectrum of the complex signal ``z = u + i v`` is searched for its largest line with
    ``band[0] < |f| / f_spin < band[1]``; positive frequencies are counter-clockwise motion,
    so the sign relative to the spin tells forward from backward whirl.

    Parameters
    ----------
    t : (m,) array_like
        Uniform time grid [s].
    u, v : (m,) array_like
        Gear-centre displacements (any consistent unit).
    omega1 : float or (m,) array_like
        Spin speed of that gear's shaft [rad/s], signed (counter-clockwise positive); an array
        (torque-driven model) is averaged over the window.
    t_start : float, optional
        Start of the analysed window [s].
    band : (float, float)
        Search band as fractions of f_spin (sub-synchronous by default).
    method : {"fft", "welch"}
        See :func:`spectrum` (``"fft"`` for the finest resolution).
    nperseg : int, optional
        Welch segment length.

    Returns
    -------
    Whirl
    """
    t = np.asarray(t, dtype=float)
    om = np.broadcast_to(np.asarray(omega1, dtype=float), t.shape)
    tw, uw, vw, omw = window(t, u, v, om, t_start=t_start)
    w_mean = float(np.mean(omw))
    if w_mean == 0.0:
        raise ParameterError("omega1", w_mean, "a non-zero spin speed", "rad/s")
    f_spin = abs(w_mean) / (2 * math.pi)
    spec = spectrum(tw, np.asarray(uw) + 1j * np.asarray(vw), method=method, nperseg=nperseg)
    fp, ap = dominant_peak(spec, band[0] * f_spin, band[1] * f_spin)
    fn, an = dominant_peak(spec, -band[1] * f_spin, -band[0] * f_spin)
    f_peak, amp = (fp, ap) if ap >= an else (fn, an)
    ccw = f_peak > 0
    direction = "forward" if ccw == (w_mean > 0) else "backward"
    near = np.abs(spec.f - f_peak) <= 3.5 * spec.resolution
    total = float(spec.power.sum())
    frac = float(spec.power[near].sum() / total) if total > 0 else 0.0
    return Whirl(abs(f_peak) / f_spin, abs(f_peak), f_spin, direction, amp, frac,
                 spec.resolution / f_spin)


# ------------------------------------------------------------------------------------------
# mesh force (Fig. 9)
# ------------------------------------------------------------------------------------------
def static_mesh_force(params) -> float:
    """Static tooth load M10 / R1 [N] of a :class:`~gearfmu.params.GearPairParams` (constant
    part of the driving torque over the base radius), the normalising value of Fig. 9."""
    return float(params.M1.M0 / params.R1)


def mesh_force_ratio(F_mesh, static_force: float) -> np.ndarray:
    """Mesh force history normalised by its static value: ``F_mesh / (M10 / R1)``.

    Parameters
    ----------
    F_mesh : array_like
        Mesh force c_g w' + k_g f(w) of eq. (9) [N].
    static_force : float
        M10 / R1 [N] (:func:`static_mesh_force`); must be non-zero.

    Returns
    -------
    ndarray
    """
    if not (math.isfinite(static_force) and static_force != 0):
        raise ParameterError("static_force", static_force, "finite, non-zero (M10/R1)", "N")
    return np.asarray(F_mesh, dtype=float) / static_force


@dataclass(frozen=True)
class MeshForceStats:
    """Mesh force over a window, normalised by the static value M10/R1 (paper Fig. 9).

    Attributes
    ----------
    max_ratio : float
        Maximum of F / (M10/R1): the quantity plotted in Fig. 9.
    min_ratio, mean_ratio : float
        Minimum and mean of the ratio.
    dynamic_ratio : float
        Half the peak-to-peak ratio.
    contact_loss_fraction : float
        Share of samples with F <= 0 (teeth apart or back-side impacts).
    """

    max_ratio: float
    min_ratio: float
    mean_ratio: float
    dynamic_ratio: float
    contact_loss_fraction: float


def mesh_force_stats(t, F_mesh, static_force: float, *, t_start: float | None = None) -> MeshForceStats:
    """Statistics of the normalised mesh force after ``t_start`` (see :class:`MeshForceStats`).

    Parameters
    ----------
    t : (m,) array_like
        Time [s].
    F_mesh : (m,) array_like
        Mesh force [N].
    static_force : float
        M10 / R1 [N].
    t_start : float, optional
        Start of the window [s].

    Returns
    -------
    MeshForceStats
    """
    _, F = window(t, F_mesh, t_start=t_start)
    r = mesh_force_ratio(F, static_force)
    return MeshForceStats(float(r.max()), float(r.min()), float(r.mean()),
                          float(0.5 * np.ptp(r)), float(np.mean(F <= 0.0)))


# ------------------------------------------------------------------------------------------
# Poincare sections
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Section:
    """Points of a Poincare section.

    Attributes
    ----------
    t : (k,) ndarray
        Section times [s].
    x : (k, n) ndarray
        SI states at the section, columns ``names``.
    names : tuple of str
        State names.
    method : str
        ``"t_eval"`` / ``"event"`` (exact: the integrator's output at requested times or its
        dense-output root of the event), ``"samples"`` (recorded samples that lie on the
        section), ``"hermite"`` (estimated from samples, :func:`hermite_section`).
    final_state : ndarray or None
        State at the end of the simulated span (to continue from).
    t_final : float or None
        Time of ``final_state`` [s].
    """

    t: np.ndarray
    x: np.ndarray
    names: tuple
    method: str
    final_state: np.ndarray | None = None
    t_final: float | None = None

    def __len__(self):
        return int(self.t.shape[0])

    def column(self, name: str) -> np.ndarray:
        """One state column at the section points."""
        return self.x[:, list(self.names).index(name)]

    def points(self, names: Sequence[str] | None = None, scale=None) -> np.ndarray:
        """Section points restricted to ``names`` (default all), divided by ``scale`` (scalar or
        one value per selected column), ready for :func:`classify`."""
        idx = list(range(len(self.names))) if names is None else [list(self.names).index(n) for n in names]
        p = self.x[:, idx]
        return p / np.asarray(scale, dtype=float) if scale is not None else p.copy()


def kernel_points(model, section: Section, drop: Sequence[str] = ()) -> np.ndarray:
    """Section points in the model's normalised (kernel) units: lengths by Cr, rates by
    Cr omega0 (eq. 13); columns in ``drop`` (e.g. the unbounded ``phi1``) removed."""
    y = model.to_kernel(section.x)
    keep = [i for i, n in enumerate(model.state_names) if n not in drop]
    return y[:, keep]


def forcing_period(model, *, max_multiple: int = 4096) -> float:
    """Period [s] of the time forcing of a prescribed-speed model (eq. 18), the period of its
    stroboscopic Poincare map.

    The mesh period T_M = 2 pi / (n1 omega1) (stiffness and transmission error) when that is
    the only excitation, as in the nominal set; otherwise the smallest multiple q T_M that is
    also a period of every other excitation: unbalances at the shaft speeds omega1 and
    omega2 = omega1 R1 / R2, torque-law harmonics in time (nu) and in angle (k omega).

    Parameters
    ----------
    model : GearPair5
    max_multiple : int
        Largest q tried.

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        The excitations are not commensurate within ``max_multiple`` mesh periods (the
        forcing is quasi-periodic: there is no stroboscopic map).
    """
    P = model.params
    om1 = float(model.omega1)
    TM = float(model.mesh_period)
    om2 = om1 / P.gear_ratio
    freqs = []                                  # angular frequencies [rad/s] besides the mesh
    if P.unbalance1 > 0:
        freqs.append(om1)
    if P.unbalance2 > 0:
        freqs.append(om2)
    for law, om in ((P.M1, om1), (P.M2, om2)):
        if law.A_t != 0 and law.nu > 0:
            freqs.append(law.nu)
        if law.A_phi != 0 and law.k != 0:
            freqs.append(abs(law.k) * om)
    cycles = np.array(freqs) * TM / (2 * math.pi)    # cycles of each excitation per T_M
    for q in range(1, int(max_multiple) + 1):
        c = q * cycles
        if np.all(np.abs(c - np.rint(c)) <= 1e-9 * np.maximum(1.0, c)):
            return q * TM
    raise ParameterError("forcing", [f"{f:.9g} rad/s" for f in freqs],
                         f"excitations commensurate with the mesh period within {max_multiple} periods "
                         "(otherwise the forcing is quasi-periodic and has no stroboscopic map)")


def stroboscopic_section(model, x0, n_points: int, *, transient: int = 0, period: float | None = None,
                         t0: float = 0.0) -> Section:
    """Stroboscopic Poincare section of a prescribed-speed model at its mesh period.

    The model is asked for its state exactly at ``t = t0 + k T`` (``t_eval`` on that grid:
    the integrator returns its error-controlled dense output at requested times), for
    ``k = transient .. transient + n_points - 1``. Nothing is interpolated afterwards.

    Parameters
    ----------
    model : simulator
        E.g. :class:`~gearfmu.models.GearPair5` (``model.mesh_period`` is T_M).
    x0 : (n,) array_like
        SI state at ``t0``.
    n_points : int
        Number of section points (>= 1).
    transient : int
        Periods skipped before the first point.
    period : float, optional
        Section period T [s]; default :func:`forcing_period` (the mesh period T_M unless
        unbalance or torque harmonics add slower excitations). A period-n orbit shows n points.
    t0 : float
        Start time [s] (the forcing phase of the five-DOF model is referred to t = 0; with
        ``t0`` a multiple of the period a continued run sees the same forcing phase).

    Returns
    -------
    Section
        ``method="t_eval"``; ``final_state`` is the last section point (at a section time).
    """
    if int(n_points) < 1 or int(transient) < 0:
        raise ParameterError("n_points/transient", (n_points, transient), "n_points >= 1, transient >= 0")
    if period is None:
        period = forcing_period(model) if hasattr(model, "omega1") else model.mesh_period
    T = float(period)
    if not (math.isfinite(T) and T > 0):
        raise ParameterError("period", T, "> 0 (a stroboscopic section needs a positive speed)", "s")
    k = np.arange(int(transient), int(transient) + int(n_points))
    t_eval = t0 + k * T
    t1 = float(t_eval[-1])
    if t1 <= t0:
        # a single point at t0 (transient 0, n_points 1): the state itself
        x = np.atleast_2d(np.asarray(x0, dtype=float))
        return Section(t_eval, x.copy(), tuple(model.state_names), "t_eval", x[0].copy(), t0)
    sol = model.simulate(x0, (t0, t1), t_eval=t_eval)
    return Section(np.asarray(sol.t), np.asarray(sol.x), tuple(model.state_names), "t_eval",
                   np.asarray(sol.x[-1]).copy(), t1)


def stroboscopic_samples(t, x, period: float, *, t0: float | None = None, transient: int = 0,
                         names: Sequence[str] = (), rtol: float = 1e-6) -> Section:
    """Stroboscopic section from a recording whose grid contains the section times.

    Selects the samples at ``t0 + k period`` (exact when the communication step divides the
    period, as ``h = T_M / N``). Never interpolates: if the grid misses a section time by more
    than ``rtol`` times the step, :class:`~gearfmu.errors.ParameterError` is raised (use
    :func:`hermite_section` or record on a grid that divides the period).

    Parameters
    ----------
    t : (m,) array_like
        Uniform record grid [s].
    x : (m, n) array_like
        Recorded states.
    period : float
        Section period [s].
    t0 : float, optional
        Section phase [s] (default: the first sample).
    transient : int
        Section periods skipped.
    names : sequence of str
        Column names of ``x``.
    rtol : float
        Accepted grid mismatch relative to the step.

    Returns
    -------
    Section
        ``method="samples"``.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    h = _uniform_step(t)
    t0 = float(t[0]) if t0 is None else float(t0)
    k = np.arange(int(transient), int(math.floor((t[-1] - t0) / period + 1e-9)) + 1)
    ts = t0 + k * period
    ts = ts[ts >= t[0] - rtol * h]
    idx = np.rint((ts - t[0]) / h).astype(int)
    ok = (idx >= 0) & (idx < t.size)
    idx, ts = idx[ok], ts[ok]
    miss = np.abs(t[idx] - ts)
    if idx.size == 0 or miss.max() > rtol * h:
        raise ParameterError("period", period, f"a multiple of the record step h = {h:.9g} s "
                             "(section times must be samples; use hermite_section otherwise)", "s")
    return Section(t[idx], x[idx], tuple(names), "samples", x[-1].copy(), float(t[-1]))


def kernel_hyperplane(model, a, c: float = 0.0):
    """A hyperplane ``a . x = c`` over the SI state, rewritten for the kernel state y.

    The SI <-> kernel map is linear and homogeneous (x = F y), so ``a . x = (F^T a) . y``:
    the offset (and any period of a hyperplane family) is unchanged.

    Parameters
    ----------
    model : simulator
    a : (n,) array_like or mapping
        Coefficients over ``model.state_names`` (a mapping ``name -> coefficient`` is allowed).
    c : float

    Returns
    -------
    (ndarray, float)
        Kernel coefficients and offset.
    """
    names = tuple(model.state_names)
    if isinstance(a, Mapping):
        unknown = set(a) - set(names)
        if unknown:
            raise ParameterError("a", sorted(unknown), f"state names of the model: {names}")
        a = np.array([float(a.get(n, 0.0)) for n in names])
    a = np.asarray(a, dtype=float)
    if a.shape != (len(names),) or not np.any(a != 0) or not np.all(np.isfinite(a)):
        raise ParameterError("a", a, f"{len(names)} finite coefficients, not all zero")
    FT = np.asarray(model.from_kernel(np.eye(len(names))))    # row j = F e_j: F transposed
    return FT @ a, float(c)


def _event_capacity(model, x0, duration):
    names = tuple(model.state_names)
    n1 = getattr(getattr(model, "params", None), "n1", 1)
    if "omega1" in names:
        om = abs(float(np.asarray(x0)[names.index("omega1")]))
        return int(2 * n1 * om * duration / (2 * math.pi)) + 1000
    return 100000


def _run_section(model, x0, t0, transient, duration, event, kind):
    x0 = np.asarray(x0, dtype=float)
    t_start = t0
    if transient > 0:
        sol = model.simulate(x0, (t0, t0 + transient), n_out=2)
        x0 = np.asarray(sol.x[-1])
        t_start = t0 + transient
    sol = model.simulate(x0, (t_start, t_start + duration), n_out=2, event=event)
    n_tot = int(sol.stats.get("n_events", len(sol.t_events))) if hasattr(sol, "stats") else len(sol.t_events)
    if n_tot > len(sol.t_events):
        raise ParameterError("capacity", event.capacity,
                             f">= {n_tot} crossings (the {kind} was crossed more often than stored)")
    return Section(np.asarray(sol.t_events), np.asarray(sol.x_events), tuple(model.state_names), "event",
                   np.asarray(sol.x[-1]).copy(), float(t_start + duration))


def mesh_angle_section(model, x0, duration: float, *, phase: float = 0.0, transient: float = 0.0,
                       t0: float = 0.0, capacity: int | None = None) -> Section:
    """Poincare section of the torque-driven model on the mesh angle, n1 phi1 = phase (mod 2 pi).

    Its speed varies, so a time-stroboscopic section would not be a section of the motion;
    the mesh angle is. Crossings (phi1 increasing) are located exactly on the integrator's
    dense output by :meth:`~gearfmu.models.GearPair6.mesh_section_event`.

    Parameters
    ----------
    model : GearPair6
    x0 : (12,) array_like
        SI state at ``t0``.
    duration : float
        Recorded span after the transient [s].
    phase : float
        Section phase [rad] of n1 phi1.
    transient : float
        Span simulated before recording [s].
    t0 : float
        Start time [s].
    capacity : int, optional
        Most crossings stored (default from the initial speed, with margin).

    Returns
    -------
    Section
        ``method="event"``.
    """
    if capacity is None:
        capacity = _event_capacity(model, x0, duration)
    ev = model.mesh_section_event(phase, capacity=int(capacity))
    return _run_section(model, x0, t0, transient, duration, ev, "mesh-angle section")


def hyperplane_section(model, x0, duration: float, a, c: float = 0.0, *, direction: int = 1,
                       period: float = 0.0, transient: float = 0.0, t0: float = 0.0,
                       capacity: int = 100000) -> Section:
    """Poincare section on a general state-space hyperplane ``a . x = c`` (SI state), with the
    exact crossing times of an :class:`~gearfmu.integrate.Event`.

    Parameters
    ----------
    model : simulator
    x0 : (n,) array_like
        SI state at ``t0``.
    duration : float
        Recorded span after the transient [s].
    a : (n,) array_like or mapping
        Plane normal over the SI state (see :func:`kernel_hyperplane`).
    c : float
        Plane offset (SI units of ``a . x``).
    direction : {1, -1, 0}
        Count crossings with ``a . x`` increasing, decreasing, or both.
    period : float
        If non-zero, the family ``a . x = c + k period`` (e.g. an angle modulo 2 pi).
    transient : float
        Span simulated before recording [s].
    t0 : float
        Start time [s].
    capacity : int
        Most crossings stored.

    Returns
    -------
    Section
        ``method="event"``.
    """
    from .integrate import Event

    if direction not in (-1, 0, 1):
        raise ParameterError("direction", direction, "1, -1 or 0")
    ak, ck = kernel_hyperplane(model, a, c)
    ev = Event(ak, c=ck, period=float(period), direction=int(direction), capacity=int(capacity))
    return _run_section(model, x0, t0, transient, duration, ev, "hyperplane")


def _hermite(p0, p1, m0, m1, s):
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0
            + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1)


def _hermite_d(p0, p1, m0, m1, s):
    s2 = s * s
    return (6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * m1


def _lagrange4(t, y, k, tc):
    """Cubic through the four samples around interval k (clamped at the ends)."""
    lo = min(max(k - 1, 0), t.size - 4)
    ti, yi = t[lo:lo + 4], y[lo:lo + 4]
    out = np.zeros(np.shape(yi[0]))
    for i in range(4):
        w = 1.0
        for j in range(4):
            if j != i:
                w *= (tc - ti[j]) / (ti[i] - ti[j])
        out = out + w * yi[i]
    return out


#: the GearPair6 FMU's section outputs (gearfmu.fmi.gearpair.section_table)
FMU_SECTION_STATES = ("u1", "v1", "u2", "v2")


def fmu_section_names(prefix: str = "") -> list[str]:
    """The variables to record for :func:`fmu_section` (``prefix`` e.g. ``"gear."``)."""
    out = [prefix + "n_section"]
    for suffix in ("", "_prev"):
        out.append(f"{prefix}t_section{suffix}")
        out += [f"{prefix}{q}_section{suffix}" for q in FMU_SECTION_STATES]
    return out


def fmu_section(values: Mapping[str, np.ndarray], prefix: str = "") -> tuple[Section, int]:
    """The Poincare section the GearPair6 FMU reports (crossings of n1 phi1 = 0 mod 2 pi that
    its integrator locates inside each doStep), from recorded outputs.

    A record point whose ``n_section`` is one more than at the previous point carries a new
    crossing (``t_section``, ``*_section``), two more two (also ``t_section_prev``,
    ``*_section_prev``); a larger jump means crossings fell between record points (a
    communication step much longer than the mesh period, or a record of every k-th step).

    Parameters
    ----------
    values : mapping
        Recorded columns by name (:func:`fmu_section_names`; without the ``*_prev`` columns
        one crossing per record point is used).
    prefix : str
        Component prefix of the names.

    Returns
    -------
    (Section, int)
        The crossings in time order (SI states u1, v1, u2, v2; method ``"event"``) and the
        number of crossings missed between record points.
    """
    col = lambda name: np.asarray(values[prefix + name], dtype=float)  # noqa: E731
    n = np.rint(col("n_section")).astype(np.int64)
    dn = np.diff(n)
    has_prev = prefix + "t_section_prev" in values
    rows = []                                   # (record index, suffix), in time order
    for k in np.flatnonzero(dn >= 1) + 1:
        if dn[k - 1] >= 2 and has_prev:
            rows.append((k, "_prev"))
        rows.append((k, ""))
    missed = int(np.sum(np.maximum(dn - (2 if has_prev else 1), 0)))
    names = FMU_SECTION_STATES
    T = np.array([col(f"t_section{s}")[k] for k, s in rows])
    X = np.array([[col(f"{q}_section{s}")[k] for q in names] for k, s in rows])
    return Section(T, X.reshape(len(rows), len(names)), names, "event"), missed


def hermite_section(t, phi1, omega1, *, n1: int, phase: float = 0.0, states=None, rates=None,
                    names: Sequence[str] = ()) -> Section:
    """Mesh-angle section n1 phi1 = phase (mod 2 pi) estimated from recorded samples.

    For a co-simulation record, where only samples exist. In each record interval
    [t_k, t_k+1] phi1 is the cubic Hermite interpolant of (phi1, omega1) at both ends (the
    recorded speed is its exact derivative); the crossing time solves H(t) = level by Newton
    iteration safeguarded by bisection. States at the crossing: cubic Hermite where their rates
    are given (``rates``), else the cubic through the four nearest samples.

    Accuracy: where phi1 is smooth the Hermite interpolant's error is at most
    ``h^4 / 384 max|phi1''''|``, so the crossing-time error is at most
    ``h^4 max|omega1'''| / (384 |omega1|)``; for a speed ripple of relative size delta at the
    mesh frequency omega_M this is about ``(omega_M h)^4 delta / (384 omega_M)``. Tooth
    impacts (backlash) make omega1 only piecewise smooth, which lowers the observed order to
    about 3: on the nominal torque-driven model in oil whirl (Omega1 = 0.15, speed ripple
    7e-4) the crossing-time error against the exact event crossings is 6e-10 T_M at
    h = T_M / 3, 6e-11 T_M at T_M / 6 and 8e-12 T_M at T_M / 12; positions (Hermite with
    their recorded rates) are within 3e-8 Cr and rates (four-point cubic) within 3e-4 of their
    largest value at h = T_M / 3 (tests/test_response.py checks T_M / 6 and T_M / 12). Use a
    record step of at most T_M / 3.

    Parameters
    ----------
    t : (m,) array_like
        Record times [s] (need not be uniform).
    phi1, omega1 : (m,) array_like
        Rotation angle [rad] and speed [rad/s] of the driving gear (phi1 increasing).
    n1 : int
        Teeth of the driving gear.
    phase : float
        Section phase of n1 phi1 [rad].
    states : (m, n) array_like, optional
        Recorded columns to evaluate at the crossings.
    rates : (m, n) array_like, optional
        Their time derivatives (NaN columns: no rate, use the four-point cubic).
    names : sequence of str
        Column names of ``states``.

    Returns
    -------
    Section
        ``method="hermite"``; ``x`` holds ``states`` at the crossings (empty columns if none).
    """
    t = np.asarray(t, dtype=float)
    g = n1 * np.asarray(phi1, dtype=float) - phase
    dg = n1 * np.asarray(omega1, dtype=float)
    if t.size < 4:
        raise ParameterError("t", t.size, ">= 4 samples")
    X = np.zeros((t.size, 0)) if states is None else np.asarray(states, dtype=float)
    X = X[:, None] if X.ndim == 1 else X
    R = None if rates is None else np.asarray(rates, dtype=float)
    R = R[:, None] if (R is not None and R.ndim == 1) else R
    twopi = 2 * math.pi
    lev = np.floor(g / twopi)
    tc, xc = [], []
    for k in np.flatnonzero(lev[1:] > lev[:-1]):
        h = t[k + 1] - t[k]
        p0, p1, m0, m1 = g[k], g[k + 1], dg[k] * h, dg[k + 1] * h
        for j in range(int(lev[k]) + 1, int(lev[k + 1]) + 1):
            L = j * twopi
            lo, hi = 0.0, 1.0
            s = (L - p0) / (p1 - p0)
            for _ in range(50):
                fs = _hermite(p0, p1, m0, m1, s) - L
                if fs > 0:
                    hi = s
                else:
                    lo = s
                d = _hermite_d(p0, p1, m0, m1, s)
                s_new = s - fs / d if d > 0 else 0.5 * (lo + hi)
                if not (lo < s_new < hi):
                    s_new = 0.5 * (lo + hi)
                if abs(s_new - s) < 1e-15:
                    s = s_new
                    break
                s = s_new
            tcross = t[k] + s * h
            row = np.empty(X.shape[1])
            for c in range(X.shape[1]):
                if R is not None and np.isfinite(R[k, c]) and np.isfinite(R[k + 1, c]):
                    row[c] = _hermite(X[k, c], X[k + 1, c], R[k, c] * h, R[k + 1, c] * h, s)
                else:
                    row[c] = _lagrange4(t, X[:, c], k, tcross)
            tc.append(tcross)
            xc.append(row)
    xs = np.array(xc).reshape(len(xc), X.shape[1])
    return Section(np.array(tc), xs, tuple(names), "hermite", X[-1].copy() if X.shape[1] else None,
                   float(t[-1]))


# ------------------------------------------------------------------------------------------
# classification of section points
# ------------------------------------------------------------------------------------------
#: kinds returned by :func:`classify`
KINDS = ("periodic", "quasi-periodic", "chaotic", "transient", "noisy", "unresolved")


@dataclass(frozen=True)
class Classification:
    """What a sequence of Poincare points says about the motion (:func:`classify`).

    Attributes
    ----------
    kind : str
        ``"periodic"`` (period-n, n = ``period``); ``"quasi-periodic"`` (many distinct points,
        nearby points stay nearby: a torus section); ``"chaotic"`` (nearby points separate to
        the attractor size, continuously: a deterministic map); ``"transient"`` (the points
        still drift: the motion has not settled, lengthen the transient); ``"noisy"``
        (neighbours scatter after one iterate: noise above ``tol``); ``"unresolved"`` (too
        few points to decide).
    period : int or None
        n for a period-n motion, else None.
    n_distinct : int
        Distinct points: clusters covering the set with balls of radius ``tol``.
    n_points : int
        Points analysed.
    size : float
        Attractor size: diameter of the point set (bounding-box diagonal, after ``scale``).
    tol : float
        Distance tolerance used.
    recurrence : float
        Smallest max_k |x_{k+n} - x_k| over n <= max_period, in units of ``tol``.
    stretch : float or None
        Where the separation of initially nearest neighbours ends after ``horizon`` iterates,
        on a log scale from their initial separation (0) to the random-pair distance (1):
        about 0 for quasi-periodic, about 1 for chaotic motion.
    growth : float or None
        Median growth factor of those separations over ``horizon`` iterates.
    lyapunov : float or None
        Largest Lyapunov exponent estimate of the section map [per iterate] (Rosenstein [2]):
        about 0 for quasi-periodic motion, > 0 for chaos. Reported, not used to decide.
    dimension : float or None
        Correlation dimension estimate [3] (about 1 on a torus section). Reported only.
    drift : float or None
        Ratio of the median recurrence distance in the last and first quarters of the
        sequence (about 1 for settled motion).
    horizon : int or None
        Iterates used by the divergence test.
    """

    kind: str
    period: int | None
    n_distinct: int
    n_points: int
    size: float
    tol: float
    recurrence: float
    stretch: float | None = None
    growth: float | None = None
    lyapunov: float | None = None
    dimension: float | None = None
    drift: float | None = None
    horizon: int | None = None

    @property
    def label(self) -> str:
        """``"period-n"`` for periodic motion, else the kind."""
        return f"period-{self.period}" if self.kind == "periodic" else self.kind

    def __str__(self):
        return self.label

    def as_dict(self) -> dict:
        """Plain-type fields plus ``label`` (for tables and JSON)."""
        keys = ("kind", "period", "n_distinct", "n_points", "size", "tol", "recurrence", "stretch",
                "growth", "lyapunov", "dimension", "drift", "horizon")
        d = {k: getattr(self, k) for k in keys}
        d["label"] = self.label
        return d


def _count_distinct(X, tol):
    """Greedy covering by balls of radius tol: number of clusters and labels."""
    from scipy.spatial import cKDTree

    n = X.shape[0]
    labels = np.full(n, -1, dtype=int)
    tree = cKDTree(X)
    c = 0
    for i in range(n):
        if labels[i] >= 0:
            continue
        nb = np.asarray(tree.query_ball_point(X[i], r=tol), dtype=int)
        nb = nb[labels[nb] < 0]
        labels[nb] = c
        labels[i] = c
        c += 1
    return c, labels


def correlation_dimension(points, *, max_points: int = 1500, q_hi: float = 0.1) -> float:
    """Correlation dimension of a point set (Grassberger-Procaccia [3]).

    The slope of log C(r) against log r between the distances where the correlation sum
    C reaches ``q_lo`` = max(10 / pairs, 4 / N) (above the discreteness of N points) and
    ``q_hi``. About 1 for points on a smooth curve, 0 for a few clusters.

    Parameters
    ----------
    points : (N, d) array_like
    max_points : int
        At most this many (evenly spaced) points are used.
    q_hi : float
        Upper correlation-sum level of the fit.

    Returns
    -------
    float
        NaN if the distances do not span the fit range.
    """
    from scipy.spatial.distance import pdist

    X = np.asarray(points, dtype=float)
    X = X[:, None] if X.ndim == 1 else X
    if X.shape[0] > max_points:
        X = X[np.linspace(0, X.shape[0] - 1, max_points).astype(int)]
    n = X.shape[0]
    d = pdist(X)
    d = d[d > 0]
    if d.size < 20:
        return float("nan")
    q_lo = max(10.0 / d.size, 4.0 / n)
    if q_lo >= q_hi:
        return float("nan")
    r_lo, r_hi = np.quantile(d, [q_lo, q_hi])
    if not r_hi > r_lo > 0:
        return float("nan")
    # the pair counts below r_lo, r_hi are q_lo, q_hi of all pairs by construction
    return float(math.log(q_hi / q_lo) / math.log(r_hi / r_lo))


def _divergence(X, horizon, n_ref, rng):
    """Follow nearest-neighbour pairs for ``horizon`` iterates (after Rosenstein [2])."""
    from scipy.spatial import cKDTree

    N = X.shape[0]
    base = X[: N - horizon]
    tree = cKDTree(base)
    refs = np.unique(np.linspace(0, N - horizon - 1, min(n_ref, N - horizon)).astype(int))
    kq = min(8, base.shape[0])
    dist, idx = tree.query(X[refs], k=kq)
    R, J = [], []
    for r, ds, js in zip(refs, np.atleast_2d(dist), np.atleast_2d(idx)):
        for dd, j in zip(ds, js):
            if j != r and j < base.shape[0] and dd > 0:
                R.append(r)
                J.append(j)
                break
    if len(R) < 5:
        return None
    R, J = np.array(R), np.array(J)
    m = np.arange(horizon + 1)
    D = np.linalg.norm(X[R[:, None] + m[None, :]] - X[J[:, None] + m[None, :]], axis=-1)
    a, b = rng.integers(0, N, 4000), rng.integers(0, N, 4000)
    typical = float(np.median(np.linalg.norm(X[a] - X[b], axis=-1)))
    if typical <= 0:
        return None
    logd = np.log(np.maximum(D, 1e-300))
    log_room = float(np.median(math.log(typical) - logd[:, 0]))      # log(typical / d0)
    log_growth = float(np.median(logd[:, -1] - logd[:, 0]))
    mean_log = logd.mean(axis=0)
    # Rosenstein: slope of the mean log separation while it still grows: fit over the
    # iterates before it first comes within a factor 3 of its saturation level (the size of
    # the attractor, or of one band of a banded attractor)
    sat = np.flatnonzero(mean_log >= mean_log.max() - math.log(3.0))
    m_end = max(int(sat[0]) if sat.size else horizon, min(3, horizon))
    lyap = float(np.polyfit(m[: m_end + 1], mean_log[: m_end + 1], 1)[0])
    return {"stretch": log_growth / log_room if log_room > 0 else float("nan"),
            "growth": math.exp(log_growth), "one": float(np.median(D[:, 1]) / typical), "lyap": lyap}


def classify(points, *, rtol: float = 1e-3, tol: float | None = None, scale=None,
             max_period: int = 32, horizon: int | None = None, qp_stretch: float = 0.5,
             drift_factor: float = 2.0, noise_jump: float = 0.3, min_points: int = 40,
             seed: int = 0) -> Classification:
    """Classify motion from its Poincare points: period-n, quasi-periodic, chaotic.

    1. **Tolerance.** ``tol = rtol * max(size, magnitude)``: relative to the attractor size
       (the diameter of the point set); the magnitude of the points (largest norm) is a floor,
       so that a fixed point, whose diameter is only the residual transient or noise, still
       has a meaningful tolerance. Points should be in comparable units (e.g. normalised by
       Cr: :func:`kernel_points`), or pass ``scale``.
    2. **Periodic.** The smallest n <= ``max_period`` with max_k |x_{k+n} - x_k| <= tol
       (each of the n points repeats) whose points also fall into at most n clusters of
       radius ``tol`` (a slowly turning curve has small steps but many clusters).
       ``n_distinct`` is that cluster count.
    3. **Settled?** If the median recurrence distance |x_{k+n} - x_k| (at the n <=
       ``max_period`` where its median is smallest) changes by
       more than ``drift_factor`` (2) between the first and last quarter of the sequence, the
       motion is still converging or growing: ``"transient"`` (settled motion, periodic,
       quasi-periodic or chaotic, is stationary; its quarter medians agree within about 30 %
       with a few hundred points).
    4. **Quasi-periodic or chaotic.** Many distinct points. On a torus section the section map
       is conjugate to a rotation of a closed curve by a smooth change of coordinates h: it
       does not stretch, so two nearby points stay within the distortion Lip(h) Lip(h^-1) of
       their initial separation for ever (largest Lyapunov exponent 0). Chaos stretches: the
       separation grows like exp(lambda m) until it saturates at the attractor size. The test
       follows each reference point and its nearest neighbour for ``horizon`` iterates
       (default N/4, clipped to 10..200) and measures, on a log scale, how far their median
       separation has moved from its initial value (0) towards the random-pair distance (1):
       the *stretch*. Below ``qp_stretch`` (0.5) -> quasi-periodic, else chaotic. The two
       cases sit near the two ends of that scale (about 0.1 against about 1 on the tests'
       examples), which makes the test robust where thresholding a Lyapunov slope is not: a
       slope near zero is noise-sensitive, while a weak exponent still saturates once
       lambda * horizon exceeds log(size / spacing). Measuring the growth relative to the
       available room also keeps it valid for high-dimensional chaotic sets (little room
       between neighbours and the attractor size) and for banded chaos (saturation at a
       band's size). The Rosenstein exponent [2] and the correlation dimension [3] (about 1
       on a closed curve) are reported alongside, not used. If neighbours already scatter
       after one iterate (median separation > ``noise_jump`` of the random-pair distance)
       there is no continuous map at this resolution: ``"noisy"`` (noise above ``tol``).

    Parameters
    ----------
    points : (N,) or (N, d) array_like
        Successive section points, in iteration order, after the transient.
    rtol : float
        Tolerance relative to the attractor size (default 1e-3).
    tol : float, optional
        Absolute tolerance (overrides ``rtol``), in the units of the scaled points.
    scale : float or (d,) array_like, optional
        Divide the points by this first (per column).
    max_period : int
        Largest period reported as periodic (a longer locked orbit reads quasi-periodic).
    horizon : int, optional
        Iterates of the divergence test.
    qp_stretch : float
        Stretch below which many distinct points are quasi-periodic.
    drift_factor : float
        Change of the recurrence distance between first and last quarter that means
        "not settled".
    noise_jump : float
        One-iterate separation (relative to the random-pair distance) above which the points
        are called noisy.
    min_points : int
        Fewer points than this, and not periodic: ``"unresolved"``.
    seed : int
        Seed of the random pair sample (results are deterministic).

    Returns
    -------
    Classification

    Examples
    --------
    >>> import numpy as np
    >>> x = [0.5]
    >>> for _ in range(600):
    ...     x.append(3.2 * x[-1] * (1 - x[-1]))
    >>> classify(np.array(x[400:])).label
    'period-2'
    """
    X = np.asarray(points, dtype=float)
    X = X[:, None] if X.ndim == 1 else X
    if X.ndim != 2 or X.shape[0] < 2:
        raise ParameterError("points", X.shape, "(N, d) with N >= 2")
    if not np.all(np.isfinite(X)):
        raise ParameterError("points", "non-finite values", "finite section points")
    if scale is not None:
        s = np.asarray(scale, dtype=float)
        if np.any(~(s > 0)):
            raise ParameterError("scale", scale, "> 0")
        X = X / s
    N = X.shape[0]
    size = float(np.linalg.norm(np.ptp(X, axis=0)))
    magnitude = float(np.max(np.linalg.norm(X, axis=1)))
    if tol is None:
        if not rtol > 0:
            raise ParameterError("rtol", rtol, "> 0")
        tol = rtol * max(size, magnitude)
    tol = float(tol)
    if tol <= 0:                 # every point exactly zero: a fixed point at the origin
        tol = np.finfo(float).tiny
    n_distinct, _ = _count_distinct(X, tol)
    best_r, period = math.inf, None
    for n in range(1, min(int(max_period), N - 1) + 1):
        if n > 1 and N < 2 * n:
            break
        dn = np.linalg.norm(X[n:] - X[:-n], axis=1)
        r = float(dn.max())
        best_r = min(best_r, r)
        if r <= tol and n_distinct <= n:
            period = n
            break
    if period is not None:
        return Classification("periodic", period, n_distinct, N, size, tol, best_r / tol)
    dim = correlation_dimension(X) if N >= 20 else None
    if N < min_points:
        return Classification("unresolved", None, n_distinct, N, size, tol, best_r / tol, dimension=dim)
    # settled? the recurrence distance must be stationary, at the n where it is smallest
    # in the median (not the maximum: that would pick a short episode near a periodic orbit)
    meds = [float(np.median(np.linalg.norm(X[n:] - X[:-n], axis=1)))
            for n in range(1, min(int(max_period), N // 2) + 1)]
    n_star = int(np.argmin(meds)) + 1
    dn = np.linalg.norm(X[n_star:] - X[:-n_star], axis=1)
    q = max(1, dn.size // 4)
    first, last = float(np.median(dn[:q])), float(np.median(dn[-q:]))
    drift = last / first if first > 0 else (math.inf if last > 0 else 1.0)
    hz = int(horizon) if horizon is not None else int(np.clip(N // 4, 10, 200))
    hz = max(1, min(hz, N // 2))
    info = _divergence(X, hz, 400, np.random.default_rng(seed))
    if info is None:
        return Classification("unresolved", None, n_distinct, N, size, tol, best_r / tol,
                              dimension=dim, drift=drift, horizon=hz)
    if info["one"] > noise_jump:
        kind = "noisy"
    elif not (1.0 / drift_factor <= drift <= drift_factor):
        kind = "transient"
    elif info["stretch"] < qp_stretch:
        kind = "quasi-periodic"
    else:
        kind = "chaotic"
    return Classification(kind, None, n_distinct, N, size, tol, best_r / tol, info["stretch"],
                          info["growth"], info["lyap"], dim, drift, hz)


# ------------------------------------------------------------------------------------------
# plotting (matplotlib, Agg canvas, no pyplot)
# ------------------------------------------------------------------------------------------
def _figure(ax, figsize):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _save(fig, path):
    if path is not None:
        os.makedirs(os.path.dirname(os.path.abspath(os.fspath(path))), exist_ok=True)
        fig.savefig(os.fspath(path), dpi=120)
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
