"""Units and physical quantities written into modelDescription.xml.

FMI 2.0 describes a unit by its exponents of the SI base units (``<BaseUnit kg=.. m=.. s=..
rad=..>``) and offers *display units*, ``value_display = factor * value + offset``, for the
units people think in (rpm for rad/s, deg for rad, um and mm for m). A *quantity* is a named
simple type (``<SimpleType name="Torque"><Real quantity="Torque" unit="N.m"/></SimpleType>``)
that variables reference with ``declaredType``.

Both catalogues are plain dictionaries: a model that needs a new unit or quantity adds one
entry here, and the variable table (:mod:`gearfmu.fmi.variables`) refers to it by name.
Unit names follow the Modelica / FMI convention: ``.`` multiplies, ``/`` divides, exponents
are appended (``kg.m2``, ``m/s2``), and ``1`` is the dimensionless unit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["Unit", "Quantity", "UNITS", "QUANTITIES", "unit_of", "quantity_of"]

_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """An SI unit as a product of base-unit powers, with optional display units.

    Parameters
    ----------
    name : str
        FMI unit name, e.g. ``"N.m"``.
    base : dict of str to int
        Exponents of the base units ``kg, m, s, A, K, mol, cd, rad``; missing ones are 0.
    display : dict of str to float
        Display-unit name -> factor, so that ``value_display = factor * value_SI``.
    """

    name: str
    base: dict = field(default_factory=dict)
    display: dict = field(default_factory=dict)

    def __post_init__(self):
        bad = set(self.base) - set(_BASE)
        if bad:
            raise ValueError(f"unit {self.name!r}: unknown base units {sorted(bad)}")


@dataclass(frozen=True)
class Quantity:
    """A physical quantity: the ``SimpleType`` a variable declares.

    Parameters
    ----------
    name : str
        Type and quantity name, e.g. ``"AngularVelocity"``.
    unit : str
        Key into :data:`UNITS`.
    display_unit : str or None
        Default display unit of variables of this quantity (must be one of the unit's
        display units).
    """

    name: str
    unit: str
    display_unit: str | None = None


_RPM = 60.0 / (2.0 * math.pi)
_DEG = 180.0 / math.pi

UNITS: dict[str, Unit] = {u.name: u for u in (
    Unit("1"),
    Unit("s", {"s": 1}, {"ms": 1e3}),
    Unit("Hz", {"s": -1}, {"rpm": 60.0}),
    Unit("m", {"m": 1}, {"mm": 1e3, "um": 1e6}),
    Unit("m/s", {"m": 1, "s": -1}, {"mm/s": 1e3}),
    Unit("m/s2", {"m": 1, "s": -2}),
    Unit("rad", {"rad": 1}, {"deg": _DEG}),
    Unit("rad/s", {"rad": 1, "s": -1}, {"rpm": _RPM, "deg/s": _DEG}),
    Unit("rad/s2", {"rad": 1, "s": -2}),
    Unit("kg", {"kg": 1}),
    Unit("kg.m2", {"kg": 1, "m": 2}),
    Unit("N", {"kg": 1, "m": 1, "s": -2}, {"kN": 1e-3}),
    Unit("N.m", {"kg": 1, "m": 2, "s": -2}, {"kN.m": 1e-3}),
    # coefficient a of a torque a * omega**2 (rad treated as 1, as SI does)
    Unit("N.m.s2", {"kg": 1, "m": 2}),
    Unit("N/m", {"kg": 1, "s": -2}, {"N/um": 1e-6, "N/mm": 1e-3}),
    Unit("N.s/m", {"kg": 1, "s": -1}),
    Unit("N.m.s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1}),
    Unit("N.m/rad", {"kg": 1, "m": 2, "s": -2, "rad": -1}),
    Unit("Pa", {"kg": 1, "m": -1, "s": -2}, {"bar": 1e-5, "MPa": 1e-6}),
    Unit("Pa.s", {"kg": 1, "m": -1, "s": -1}, {"mPa.s": 1e3}),
    Unit("W", {"kg": 1, "m": 2, "s": -3}, {"kW": 1e-3}),
)}
"""Every unit an FMU variable may use, by FMI name."""

QUANTITIES: dict[str, Quantity] = {q.name: q for q in (
    Quantity("Time", "s"),
    Quantity("Frequency", "Hz"),
    Quantity("Length", "m", "mm"),
    Quantity("Displacement", "m", "um"),
    Quantity("Velocity", "m/s"),
    Quantity("Acceleration", "m/s2"),
    Quantity("Angle", "rad", "deg"),
    Quantity("AngularVelocity", "rad/s", "rpm"),
    Quantity("AngularAcceleration", "rad/s2"),
    Quantity("Mass", "kg"),
    Quantity("MomentOfInertia", "kg.m2"),
    Quantity("Force", "N"),
    Quantity("Torque", "N.m"),
    Quantity("QuadraticTorqueCoefficient", "N.m.s2"),
    Quantity("TranslationalSpringConstant", "N/m", "N/um"),
    Quantity("TranslationalDampingConstant", "N.s/m"),
    Quantity("RotationalSpringConstant", "N.m/rad"),
    Quantity("RotationalDampingConstant", "N.m.s/rad"),
    Quantity("ShearModulus", "Pa", "MPa"),
    Quantity("Pressure", "Pa"),
    Quantity("DynamicViscosity", "Pa.s", "mPa.s"),
    Quantity("Power", "W"),
    Quantity("Ratio", "1"),
)}
"""Every quantity (``declaredType``) an FMU variable may declare, by name."""

for _q in QUANTITIES.values():  # catalogue consistency, checked once at import
    if _q.unit not in UNITS:
        raise ValueError(f"quantity {_q.name!r}: unit {_q.unit!r} is not in UNITS")
    if _q.display_unit is not None and _q.display_unit not in UNITS[_q.unit].display:
        raise ValueError(f"quantity {_q.name!r}: display unit {_q.display_unit!r} "
                         f"is not a display unit of {_q.unit!r}")


def _entry(table: dict, table_name: str, kind: str, name: str):
    try:
        return table[name]
    except KeyError:
        raise KeyError(f"unknown {kind} {name!r}; add it to gearfmu.fmi.units.{table_name} "
                       f"(known: {', '.join(sorted(table))})") from None


def unit_of(name: str) -> Unit:
    """Return the :class:`Unit` called `name`; raise ``KeyError`` naming the known ones."""
    return _entry(UNITS, "UNITS", "unit", name)


def quantity_of(name: str) -> Quantity:
    """Return the :class:`Quantity` called `name`; raise ``KeyError`` naming the known ones."""
    return _entry(QUANTITIES, "QUANTITIES", "quantity", name)
