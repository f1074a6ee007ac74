"""What the integration methods share, in numba: DOP853 (:mod:`.dop853`), its variational twin
(:mod:`.dop853_var`) and Radau IIA (:mod:`.radau5`) add only their own stages, error estimate
and step-size controller (the division of scipy's ``integrate/_ivp``: ``base.py`` and
``common.py`` carry what its methods share).

Shared here:

* the **status codes** every loop returns and their texts;
* the **step bookkeeping** at the end of the interval (:func:`begin_step`: the smallest step at
  ``t``, the step cut to end at ``t_end``, arrival; :func:`next_step`: the next step after an
  accepted one, which keeps the proposed size when the step was cut) and Hairer's
  **starting step** (:func:`initial_step`);
* the **dense output** of either method (:func:`dense_eval`, :func:`dense_dot`), selected by
  an integer kind rather than passed as a function (numba caches neither closures over jitted
  functions nor functions that take them: docs/architecture.md): ``DENSE_DOP853``, Hairer's
  contd8 form ``y0 + F`` (7 coefficient rows), and ``DENSE_RADAU``, RADAU5's CONTR5 form of
  the collocation polynomial (4 rows, ``y0`` unused);
* **one root finder**, the Illinois method (:func:`illinois`), for both kinds of surface:
  the event hyperplanes ``a . y = c + k period`` (:func:`event_root`, the Poincare sections)
  and the models' switching surfaces (:func:`switch_root`, after a scan of ``N_SCAN``
  samples of the branch margin);
* the **capture of states** at output times (:func:`capture_at`, :func:`capture_dense`) and
  at event crossings (:func:`event_levels`, :func:`locate_events`).

Nothing here calls a libm function (portable bits, docs/physics.md section 8): only
``+ - * /``, ``floor``/``ceil``, ``abs``, ``nextafter``, ``sqrt`` (IEEE, correctly rounded).
"""
from __future__ import annotations

import math

import numpy as np

from gearfmu._jit import jit
from gearfmu.integrate._radau5_coefficients import C1M1 as _C1M1
from gearfmu.integrate._radau5_coefficients import C2M1 as _C2M1
from gearfmu.physics.fmath import root8
from gearfmu.physics.rhs import rhs, set_mode, switch_value

# status codes returned by every integration loop
OK = 0
CONTACT1 = 1        # eccentricity >= 1 in bearing 1 (the rhs reported it)
CONTACT2 = 2        # ... in bearing 2
STEP_TOO_SMALL = 10
MAX_STEPS = 11
NONFINITE = 12
EVENT_STOP = 13     # the event buffer is full and stop_on_event_full was set
SWITCHED = 14       # stopped on a switching surface, as asked (stop_switch: the caller resumes)

# the contact limit is the gear pair's eps_contact (0.995 nominal), 1 for the train
STATUS_TEXT = {OK: "ok", CONTACT1: "journal contact in bearing 1 (eps at its contact limit)",
               CONTACT2: "journal contact in bearing 2 (eps at its contact limit)",
               STEP_TOO_SMALL: "step size too small", MAX_STEPS: "maximum number of steps reached",
               NONFINITE: "non-finite state", EVENT_STOP: "event buffer full",
               SWITCHED: "stopped on a switching surface"}

N_SCAN = 32         # dense-output samples scanned for the first switching-surface crossing
GRAZE_TOL = 1e-10   # stage branch margins below -GRAZE_TOL signal an excursion in the step
#: the Illinois iteration stops when its bracket is narrower than this fraction of the step
X_TOL = 4e-16
#: most Illinois iterations (the bracket halves at least every other one: never reached)
MAX_ITER = 200

#: dense-output kinds of :func:`dense_eval`
DENSE_DOP853 = 0    # Hairer's contd8: u(x) = y0 + sum of the 7 rows of F (DOP853)
DENSE_RADAU = 1     # RADAU5's CONTR5: the collocation polynomial in 4 rows (Radau IIA)


# --- a trajectory sliding along the domain's wall --------------------------------------------

#: A step whose stages leave the model's domain (journal contact) is retried at h / 4 until
#: h is within 1e3 ``min_step``: a trajectory that crosses the wall reaches it so, in some 20
#: retries. One that slides along it (the field pushing outward, the state held just inside
#: by the retries) would instead creep on at steps of ~1e-11 until ``max_steps`` (measured:
#: 2e6 steps over 1e-5 of tau). More than SLIDE_RETRIES retries with fewer than SLIDE_CLEAN
#: steps free of them in between are taken as reaching the wall: the loop stops there with
#: the contact status, as at a crossing.
SLIDE_RETRIES = 64
SLIDE_CLEAN = 8


@jit
def wall_count(ndom, nclean, hit):
    """``(ndom, nclean)`` after an accepted step: ``ndom`` domain retries of the current run
    of them, ``nclean`` steps since the last one that needed a retry (``hit``); a run ends
    after SLIDE_CLEAN clean steps."""
    if hit:
        return ndom, 0
    nclean += 1
    if nclean >= SLIDE_CLEAN:
        return 0, nclean
    return ndom, nclean


# --- step bookkeeping -------------------------------------------------------------------------

#: the verdict of :func:`begin_step` that lets the step be tried; its other verdicts are the
#: status a loop returns (``OK``: arrived, ``STEP_TOO_SMALL``)
STEP = -1


@jit
def begin_step(t, h, t_end, y, t_out, y_out, k_out, n):
    """The step to try from ``t``: ``(t, h, h_prop, clipped, min_step, k_out, verdict)`` with
    ``h`` cut to end at ``t_end`` (``clipped``), ``h_prop`` the size proposed before the cut
    and ``min_step`` ten ulp of ``t``. A step below ``min_step`` is not taken: when it was cut,
    ``t_end`` lies within a few ulp of ``t`` (the rounding of a sum of steps) and the run has
    arrived (verdict ``OK``: ``t`` becomes ``t_end``, the outputs there are captured from
    ``y``); otherwise the step size has collapsed (``STEP_TOO_SMALL``). Either verdict other
    than ``STEP`` is the status the loop returns; in both cases ``h`` is ``h_prop``, the step
    to continue with."""
    min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
    h_prop = h
    clipped = False
    if t + h >= t_end:
        h = t_end - t
        clipped = True
    verdict = STEP
    if h < min_step:
        h = h_prop
        if clipped:
            verdict = OK
            t = t_end
            k_out = capture_at(t, y, t_out, y_out, k_out, n)
        else:
            verdict = STEP_TOO_SMALL
    return t, h, h_prop, clipped, min_step, k_out, verdict


@jit
def next_step(h_new, clipped, h_prop, hmax):
    """The step after an accepted one: the controller's ``h_new`` at most ``hmax``; a step
    cut to end at ``t_end`` keeps the size proposed before the cut (``h_prop <= hmax``), so
    that continuing the run in a next call is not slowed by the cut."""
    h = min(h_new, hmax)
    if clipped:
        h = max(h, h_prop)
    return h


@jit
def initial_step(model, p, t0, y0, f0, t_end, atol, rtol, ytmp, f1):
    """Hairer's starting-step heuristic (HNW I, sec. II.4) for a method of order 8."""
    n = y0.shape[0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol[i] + abs(y0[i]) * rtol[i]
        d0 += (y0[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, abs(t_end - t0))
    for i in range(n):
        ytmp[i] = y0[i] + h0 * f0[i]
    if rhs(model, t0 + h0, ytmp, p, f1) != 0:
        return h0 * 1e-3
    d2 = 0.0
    for i in range(n):
        sc = atol[i] + abs(y0[i]) * rtol[i]
        d2 += ((f1[i] - f0[i]) / sc) ** 2
    d2 = math.sqrt(d2 / n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = root8(0.01 / max(d1, d2))
    return min(100.0 * h0, h1)


# --- dense output -----------------------------------------------------------------------------

@jit
def _contd8(F, i, x):
    """Component i of Hairer's contd8 sum (the dense output minus y0)."""
    v = 0.0
    for r in range(6, -1, -1):
        v += F[r, i]
        if (6 - r) % 2 == 0:
            v *= x
        else:
            v *= 1.0 - x
    return v


@jit
def _contr5(F, i, s):
    """Component i of RADAU5's collocation polynomial at ``s = x - 1``."""
    return F[0, i] + s * (F[1, i] + (s - _C2M1) * (F[2, i] + (s - _C1M1) * F[3, i]))


@jit
def dense_eval(kind, F, y0, x, out, n):
    """The dense output at fraction ``x`` in [0, 1] of the step into ``out[:n]``: Hairer's
    contd8 (``DENSE_DOP853``: ``y0`` the step's start, ``F`` 7 rows) or RADAU5's CONTR5
    (``DENSE_RADAU``: ``F`` the 4 rows of the collocation polynomial, in ``s = x - 1``)."""
    if kind == DENSE_RADAU:
        s = x - 1.0
        for i in range(n):
            out[i] = _contr5(F, i, s)
        return
    for i in range(n):
        out[i] = y0[i] + _contd8(F, i, x)


@jit
def dense_dot(kind, F, y0, x, a, n):
    """``a . u(x)`` of the dense output (components with ``a_i = 0`` skipped)."""
    g = 0.0
    if kind == DENSE_RADAU:
        s = x - 1.0
        for i in range(n):
            if a[i] != 0.0:
                g += a[i] * _contr5(F, i, s)
        return g
    for i in range(n):
        if a[i] != 0.0:
            g += a[i] * (y0[i] + _contd8(F, i, x))
    return g


# --- the root finder --------------------------------------------------------------------------

@jit
def illinois(kind, F, y0, xa, fa, xb, fb, surface, a, level, model, p, t, h, ytmp, n):
    """Root in ``(xa, xb)`` of a function along the dense output, by the Illinois variant of
    regula falsi (the end value kept twice in a row is halved): ``g(x) = a . u(x) - level``
    (``surface`` false: an event hyperplane) or the branch margin
    ``switch_value(model, t + x h, u(x), p)`` (``surface`` true: a switching surface);
    ``fa``, ``fb`` the values at the ends, of opposite signs (or zero).

    Returns ``(x, g(x), xb)``: the last iterate, its value and the end of the final bracket
    on the side of ``fb`` (a point past the surface for :func:`switch_root`). Stops when
    ``g(x) = 0`` or the bracket is narrower than ``X_TOL``.
    """
    side = 0
    x = xb
    fx = fb
    for _ in range(MAX_ITER):
        x = illinois_point(xa, fa, xb, fb)
        if surface:
            dense_eval(kind, F, y0, x, ytmp, n)
            fx = switch_value(model, t + x * h, ytmp, p)
        else:
            fx = dense_dot(kind, F, y0, x, a, n) - level
        if fx == 0.0 or (xb - xa) < X_TOL:
            break
        xa, fa, xb, fb, side = illinois_update(x, fx, xa, fa, xb, fb, side)
    return x, fx, xb


@jit
def illinois_point(xa, fa, xb, fb):
    """The next iterate of the Illinois method on the bracket ``(xa, xb)`` with end values
    ``fa``, ``fb``: the secant point, or the midpoint when that is not inside."""
    x = (xa * fb - xb * fa) / (fb - fa) if fb != fa else 0.5 * (xa + xb)
    if not (xa < x < xb):
        x = 0.5 * (xa + xb)
    return x


@jit
def illinois_update(x, fx, xa, fa, xb, fb, side):
    """The bracket after the iterate ``x`` with value ``fx``: x replaces the end of the same
    sign; the end kept twice in a row has its value halved (``side``: the end replaced
    last, -1 for b, 1 for a, 0 none). Returns ``(xa, fa, xb, fb, side)``."""
    if (fx > 0) == (fb > 0):
        xb, fb = x, fx
        if side == -1:
            fa *= 0.5
        side = -1
    else:
        xa, fa = x, fx
        if side == 1:
            fb *= 0.5
        side = 1
    return xa, fa, xb, fb, side


@jit
def event_root(kind, F, y0, a, level, g0, g1, xmax, ytmp, n):
    """Root x in (0, xmax] of ``a . u(x) - level`` with ``g0``, ``g1`` its values at 0 and
    ``xmax`` (relative to the level, of opposite signs)."""
    return illinois(kind, F, y0, 0.0, g0, xmax, g1, False, a, level, 0, a, 0.0, 0.0, ytmp, n)[0]


@jit
def switch_root(kind, model, p, t, h, F, y0, ytmp, n):
    """First x in (0, 1] where the branch margin turns negative along the dense output of the
    step ``(t, h)``: scanned at ``N_SCAN`` equally spaced samples, then located by
    :func:`illinois`; the point returned lies past the surface (margin < 0) unless the margin
    is 0 there. -1 if no sample is negative. The margin at ``x = 0`` (the step's start, on its
    branch) enters the iteration as 0: a bisection step first when the first sample is
    already past the surface."""
    xa = 0.0
    sa = 0.0
    xb = -1.0
    sb = 0.0
    for k in range(1, N_SCAN + 1):
        x = k / N_SCAN
        dense_eval(kind, F, y0, x, ytmp, n)
        s = switch_value(model, t + x * h, ytmp, p)
        if s < 0.0:
            xb = x
            sb = s
            break
        xa = x
        sa = s
    if xb < 0.0:
        return -1.0
    x, s, xb = illinois(kind, F, y0, xa, sa, xb, sb, True, ytmp, 0.0, model, p, t, h, ytmp, n)
    return xb if s < 0.0 else x


# --- outputs and events -----------------------------------------------------------------------

@jit
def at_switch(kind, F, y, xs, x_min, margin, t, t_new, h, nrej, clipped, unclip, min_step,
              ynew, n):
    """The step after the switching-surface root ``xs`` of :func:`switch_root` (state ``y``
    at ``t``, step ``h``, dense output ``F`` of ``kind``; one rule for DOP853, its variational
    twin and Radau IIA). With ``x_min < xs < 1`` the step ends at the surface (``ynew`` the
    dense output there, ``t_new = t + xs h``). With no crossing located (``xs < 0``) but a
    stage deeper than ``GRAZE_TOL`` outside the branch (``margin``), a graze too short for
    the scan, the step is tried again with half the size while ``h > 1e3 min_step`` (a
    rejection; ``clipped`` cleared when ``unclip``). Returns ``(truncated, xmax, t_new, h,
    nrej, clipped, again)``, ``xmax`` the end of the step's valid part (1: all of it)."""
    if xs > x_min and xs < 1.0:
        dense_eval(kind, F, y, xs, ynew, n)
        return True, xs, t + xs * h, h, nrej, False, False
    if xs < 0.0 and margin < -GRAZE_TOL and h > 1e3 * min_step:
        return False, 1.0, t_new, h * 0.5, nrej + 1, clipped and not unclip, True
    return False, 1.0, t_new, h, nrej, clipped, False


@jit(inline="always")
def switch_step(kind, model, p, F, y, ytmp, n, margin, t, t_new, h, nrej, clipped, min_step,
                ynew, N):
    """:func:`switch_root` on the first ``n`` components, then :func:`at_switch` on ``N``
    (``N > n``: the variational state) with ``x_min = 1e-9`` and ``clipped`` kept: the
    explicit methods' rule. Returns what :func:`at_switch` returns."""
    xs = switch_root(kind, model, p, t, h, F, y, ytmp, n)
    return at_switch(kind, F, y, xs, 1e-9, margin, t, t_new, h, nrej, clipped, False, min_step,
                     ynew, N)


@jit(inline="always")
def start_run(model, p, t0, y, t_out, y_out, f0, n):
    """The start of a run: the outputs at ``t0`` itself, the model's branch frozen at
    ``(t0, y)``, the first right-hand side into ``f0``. Returns ``(k_out, has_switching,
    status)`` (a non-OK status: the run ends at ``t0``)."""
    k_out = capture_at(t0, y, t_out, y_out, 0, n)
    has_sw = set_mode(model, t0, y, p)
    return k_out, has_sw, rhs(model, t0, y, p, f0)


@jit
def capture_at(t, y, t_out, y_out, k_out, n):
    """Store the state ``y`` at time ``t`` for the output times ``t_out[k_out:] <= t``;
    returns the new ``k_out``."""
    while k_out < t_out.shape[0] and t_out[k_out] <= t:
        for i in range(n):
            y_out[k_out, i] = y[i]
        k_out += 1
    return k_out


@jit
def capture_dense(kind, F, y0, t, h, t_new, t_out, y_out, k_out, ytmp, n):
    """Store the dense output of the step from ``t`` (length ``h``) for the output times
    ``t_out[k_out:] < t_new``; returns the new ``k_out``."""
    while k_out < t_out.shape[0] and t_out[k_out] < t_new:
        dense_eval(kind, F, y0, (t_out[k_out] - t) / h, ytmp, n)
        for i in range(n):
            y_out[k_out, i] = ytmp[i]
        k_out += 1
    return k_out


@jit
def dot(a, y, n):
    """``a . y``: the event function of a state."""
    g = 0.0
    for i in range(n):
        g += a[i] * y[i]
    return g


@jit
def event_levels(g_old, g_new, ev_c, ev_period, ev_dir):
    """Indices k (lo..hi) of the levels ``c + k period`` (``period = 0``: the one level c)
    crossed between ``g_old`` and ``g_new`` in the event's direction (+1 increasing, -1
    decreasing, 0 both; half-open at ``g_old``); hi < lo: none."""
    lo = 0.0
    hi = -1.0
    if ev_period > 0.0:
        if g_new > g_old and ev_dir >= 0:
            lo = math.floor((g_old - ev_c) / ev_period) + 1.0
            hi = math.floor((g_new - ev_c) / ev_period)
        elif g_new < g_old and ev_dir <= 0:
            lo = math.ceil((g_new - ev_c) / ev_period)
            hi = math.ceil((g_old - ev_c) / ev_period) - 1.0
    elif (g_old < ev_c <= g_new and ev_dir >= 0) or (g_old > ev_c >= g_new and ev_dir <= 0):
        lo = 0.0
        hi = 0.0
    return lo, hi


@jit
def step_event_levels(use_ev, ev_a, ynew, n, g_old, ev_c, ev_period, ev_dir):
    """The event function at the step's end and the levels it crossed in the step (see
    :func:`event_levels`): ``(g_new, lo, hi)``, no level (``hi < lo``) without an event."""
    if not use_ev:
        return 0.0, 0.0, -1.0
    g_new = dot(ev_a, ynew, n)
    lo, hi = event_levels(g_old, g_new, ev_c, ev_period, ev_dir)
    return g_new, lo, hi


@jit
def locate_events(kind, F, y0, t, h, ev_a, ev_c, ev_period, lo, hi, g_old, g_new, xmax,
                  t_ev, y_ev, n_ev, ytmp, n):
    """Locate the crossings of levels ``lo..hi`` (:func:`event_levels`) in the step from
    ``t`` (in time order) on its dense output up to fraction ``xmax``; store time and state
    while ``t_ev`` has room, count all. Returns the new count.

    Bounded work: roots are located only for the crossings ``t_ev`` has room for; the others
    are counted without locating them (up to 2^53: a runaway state may cross ~1e300 levels in
    one step, docs/fmu-state.md)."""
    nlev = min(hi - lo + 1.0, 9007199254740992.0)
    nloc = int(min(nlev, float(max(t_ev.shape[0] - n_ev, 0))))
    for q in range(nloc):
        kk = lo + q if g_new > g_old else hi - q
        level = ev_c + kk * ev_period
        x = event_root(kind, F, y0, ev_a, level, g_old - level, g_new - level, xmax, ytmp, n)
        t_ev[n_ev] = t + x * h
        dense_eval(kind, F, y0, x, ytmp, n)
        for i in range(n):
            y_ev[n_ev, i] = ytmp[i]
        n_ev += 1
    if nlev > nloc:
        n_ev = int(min(float(n_ev) + (nlev - nloc), 9007199254740992.0))
    return n_ev
