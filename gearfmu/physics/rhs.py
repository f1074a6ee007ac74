"""Static dispatch of every model's right-hand side by integer id, for the numba integrator.

``rhs(model, t, y, p, dydt) -> status`` (0 ok; non-zero: the state left the model's domain).
New models (the flexible train, the gear-pair chain) add an id and a branch here.

Each operation (``rhs``, ``set_mode``, ``switch_value``, ``clear_mode``; the Jacobians in
:mod:`gearfmu.physics.jacobian`) repeats the same ``if model == ...`` chain on purpose: numba
has no table of functions it can inline, and a first-class function (a function pointer) per
model would put an opaque call into the integrator's inner loop where these branches compile
to inlined model code. The chains differ only in the function each branch calls.
"""
from gearfmu._jit import jit
from gearfmu.physics.chain import kernels as _c
from gearfmu.physics.gearpair import kernels as _k
from gearfmu.physics.gearpair.kernels import rhs5, rhs6
from gearfmu.physics.linear import rhs_linear
from gearfmu.physics.train import kernels as _t

LINEAR = 0        #: y' = A y + f cos(omega t) (tests, Floquet checks)
GEARPAIR6 = 1     #: six-DOF gear pair, eq. (12)
GEARPAIR5 = 2     #: five-DOF gear pair, eq. (18)
TRAIN = 3         #: flexible geared train, reduced or complete (paper section 4)
CHAIN = 4         #: N six-DOF gear pairs coupled by torsional shafts (docs/drivetrain.md)


@jit
def rhs(model, t, y, p, dydt):
    if model == GEARPAIR6:
        return rhs6(t, y, p, dydt)
    if model == GEARPAIR5:
        return rhs5(t, y, p, dydt)
    if model == TRAIN:
        return _t.rhs_train(t, y, p, dydt)
    if model == CHAIN:
        return _c.rhs_chain(t, y, p, dydt)
    return rhs_linear(t, y, p, dydt)


@jit
def set_mode(model, t, y, p):
    """Freeze the model's piecewise branch at state y for the next step (in p); returns False
    for smooth models. A model with switching surfaces is integrated with its branch frozen
    over each step and the step truncated where :func:`switch_value` turns negative."""
    if model == GEARPAIR6:
        return _k.set_mode(True, t, y, p)
    if model == GEARPAIR5:
        return _k.set_mode(False, t, y, p)
    if model == TRAIN:
        return _t.set_mode_train(t, y, p)
    if model == CHAIN:
        return _c.set_mode_chain(t, y, p)
    return False


@jit
def switch_value(model, t, y, p):
    if model == GEARPAIR6:
        return _k.switch_value(True, t, y, p)
    if model == GEARPAIR5:
        return _k.switch_value(False, t, y, p)
    if model == TRAIN:
        return _t.switch_value_train(t, y, p)
    if model == CHAIN:
        return _c.switch_value_chain(t, y, p)
    return 1.0


@jit
def clear_mode(model, p):
    """Unfreeze the branch: rhs evaluations then follow the state (the default)."""
    if model == GEARPAIR6 or model == GEARPAIR5:
        p[_k.P_MODE] = _k.MODE_FREE_W
    elif model == TRAIN:
        _t.clear_mode_train(p)
    elif model == CHAIN:
        _c.clear_mode_chain(p)
