"""Typed exceptions of gearfmu.

Every error that a user can cause names what was wrong: the parameter, its value and the
valid range (:class:`ParameterError`), or the physical state that ended a computation
(:class:`BearingContactError`, :class:`IntegrationError`).
"""
from __future__ import annotations


class GearfmuError(Exception):
    """Base class of all gearfmu errors."""


class ParameterError(GearfmuError, ValueError):
    """A parameter is outside its valid range.

    Attributes
    ----------
    name : str
        Parameter name as in the public API (e.g. ``"clearance"``).
    value : object
        The rejected value.
    valid : str
        Human-readable valid range, e.g. ``"> 0"`` or ``"0 <= zeta_g < 1"``.
    """

    def __init__(self, name: str, value, valid: str, unit: str = ""):
        self.name = name
        self.value = value
        self.valid = valid
        self.unit = unit
        super().__init__(parameter_message(name, repr(value), valid, unit))


def parameter_message(name: str, value_text: str, valid: str, unit: str = "") -> str:
    """The text of a :class:`ParameterError` (and of an FMU's fmi2Error log message about a
    parameter): ``parameter 'name' = value unit is invalid; valid range: valid``. With
    ``value_text = "{0}"`` it is the message template of an FMU kernel (the value written
    like Python's repr)."""
    u = f" {unit}" if unit and unit != "1" else ""
    return f"parameter {name!r} = {value_text}{u} is invalid; valid range: {valid}"


def number_text(x) -> str:
    """Shortest text that reads back as the same number (``10.57``, ``1e-06``, ``3``)."""
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, int):
        return str(x)
    return repr(float(x)) if abs(x) >= 1e16 or x != int(x) else str(int(x))


def range_text(name: str, lo=None, hi=None, lo_open=False, hi_open=False, unit="") -> str:
    """A valid range as text, e.g. ``"0 < omega_sync <= 10000 rad/s"`` (no unit for "1")."""
    left = "" if lo is None else f"{number_text(lo)} {'<' if lo_open else '<='} "
    right = "" if hi is None else f" {'<' if hi_open else '<='} {number_text(hi)}"
    u = f" {unit}" if unit and unit != "1" else ""
    return f"{left}{name}{right}{u}"


def within(x, lo=None, hi=None, lo_open=False, hi_open=False) -> bool:
    """x in the range of :func:`range_text` (a NaN is in none)."""
    if lo is not None and not (x > lo if lo_open else x >= lo):
        return False
    if hi is not None and not (x < hi if hi_open else x <= hi):
        return False
    return x == x


class BearingContactError(GearfmuError):
    """The journal touches the sleeve (eccentricity ratio >= 1, or the model's contact limit
    ``eps_contact``): the film model ends there.

    Attributes
    ----------
    eps : float
        Eccentricity ratio reached.
    state : dict
        Bearing state at which contact was detected (SI: x, y [m], vx, vy [m/s], spin [rad/s];
        optionally the time and which bearing).
    """

    def __init__(self, eps: float, state: dict | None = None, where: str = "journal bearing",
                 limit: float = 1.0):
        self.eps = float(eps)
        self.limit = float(limit)
        self.state = dict(state or {})
        self.where = where
        details = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                            for k, v in self.state.items())
        super().__init__(
            f"{where}: journal contact, eccentricity ratio eps = {self.eps:.6g} >= {self.limit:g}"
            + (f" ({details})" if details else "")
            + f"; the film-force model is used only for eps < {self.limit:g}")


class IntegrationError(GearfmuError):
    """The time integrator could not proceed (step size underflow, too many steps, non-finite state)."""

    def __init__(self, message: str, t: float | None = None):
        self.t = t
        super().__init__(message if t is None else f"{message} (at t = {t:.9g} s)")


class BuildError(GearfmuError):
    """An FMU could not be built (no definition, no C compiler, a compiler error, ...)."""
