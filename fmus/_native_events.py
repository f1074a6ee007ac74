"""Early return at the gear pair's events (FMI 3.0 ``earlyReturnAllowed``), for the step
kernels of :mod:`gearfmu.fmus._native_gearpair`: the teeth separate where the mesh deflection
leaves a contact branch of the backlash dead zone for the branch with the teeth apart (paper
eq. 9: the switching surfaces |w| = b); the journal contact (eccentricity ratio reaching
``eps_contact``) is the integrator's contact status.

With early return, the step's DOP853 run is :func:`gearfmu.integrate.dop853.integrate_to_switch`
resumed at every switching surface until the teeth separate: the steps, the branch restarts
and so the states are those of the uninterrupted run, bit for bit (that function's
docstring), up to the stop. docs/fmi3.md says what a host sees.
"""
from __future__ import annotations

import numpy as np

from gearfmu._jit import jit
from gearfmu.integrate import dop853
from gearfmu.physics.gearpair.kernels import MODE_APART, P_MODE
from gearfmu.physics.rhs import clear_mode, set_mode

__all__ = ["branch", "integrate_events"]


@jit
def branch(model, tau, y, p):
    """The backlash branch of the state (:func:`gearfmu.physics.gearpair.kernels.region`;
    ``MODE_FREE_W`` without backlash), the frozen branch in ``p`` left free."""
    set_mode(model, tau, y, p)
    m = p[P_MODE]
    clear_mode(model, p)
    return m


@jit
def integrate_events(model, p, tau, y, tau1, h, atol, rtol, max_steps, tau_s, y_out, ev_a,
                     ev_per, ev_dir, t_ev, y_ev, cubic):
    """The step's integration from ``tau`` to ``tau1`` (kernel units; the arguments of
    :func:`gearfmu.integrate.dop853.integrate`, ``cubic`` its cubic-output variant) that
    stops where the teeth separate. Returns ``(status, t, h_next, n_out, n_events, lost)``
    with ``lost`` true at a contact loss (``t`` its time, ``y`` the state there, status OK);
    the output samples and event crossings of the sub-runs are gathered in ``y_out`` and
    ``t_ev``/``y_ev``, ``max_steps`` bounds the steps of all of them together."""
    t = tau
    k_out = 0
    n_ev = 0
    steps = 0
    while True:
        before = branch(model, t, y, p)
        res = dop853.integrate_to_switch(
            model, p, t, y, tau1, h, atol, rtol, np.inf, max_steps - steps, tau_s[k_out:],
            y_out[k_out:], ev_a, 0.0, ev_per, ev_dir, t_ev[n_ev:], y_ev[n_ev:], cubic)
        t = res[1]
        h = res[2]
        steps += res[3] + res[4]
        k_out += res[6]
        n_ev += res[7]
        if res[0] != dop853.SWITCHED:
            return res[0], t, h, k_out, n_ev, False
        if before != MODE_APART and branch(model, t, y, p) == MODE_APART:
            return dop853.OK, t, h, k_out, n_ev, True
