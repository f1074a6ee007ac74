"""The declarative variable table of an FMU.

An FMU lists its variables once, as a tuple of :class:`Variable` (built with
:func:`parameter`, :func:`input_`, :func:`output` and :func:`local`). That one table drives

* the slave: attribute names, start values, registration with pythonfmu, which variable may
  be set in which FMI state, range checks (:mod:`gearfmu.fmi.slave`), and
* the modelDescription.xml: units, declared types, min/max, descriptions, initial, and the
  ``ModelStructure`` (:mod:`gearfmu.fmi.model_description`).

Examples
--------
>>> from gearfmu.fmi.variables import VariableTable, input_, output, parameter
>>> table = VariableTable((
...     input_("omega", "AngularVelocity", start=0.0, description="Shaft speed"),
...     output("M", "Torque", depends_on=("omega",), description="Torque on the shaft"),
...     parameter("M0", "Torque", start=10.57, min=-1e4, max=1e4, description="Torque"),
... ))
>>> table["M0"].unit, table.index("M")
('N.m', 1)
>>> table["M0"].problem(2e4)
"parameter 'M0' = 20000.0 N.m is invalid; valid range: -10000 <= M0 <= 10000 N.m"

"""
from __future__ import annotations

import enum
import functools
import hashlib
import keyword
import math
import re
from dataclasses import dataclass, field, replace as dataclass_replace
from collections.abc import Iterable, Sequence

from gearfmu.errors import ParameterError, range_text, within
from gearfmu.fmi.units import QUANTITIES, quantity_of, unit_of

__all__ = ["Variable", "VariableTable", "Mode", "settable", "parameter", "input_", "output", "local",
           "output_array", "ArrayOf", "TableError"]

TYPES = ("Real", "Integer", "Boolean", "String")
CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local")
VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")

# (causality, variability, initial) combinations allowed by FMI 2.0 (spec section 2.2.7)
_LEGAL = {
    ("parameter", "fixed", "exact"), ("parameter", "tunable", "exact"),
    ("calculatedParameter", "fixed", "calculated"), ("calculatedParameter", "fixed", "approx"),
    ("calculatedParameter", "tunable", "calculated"),
    ("calculatedParameter", "tunable", "approx"),
    ("input", "discrete", None), ("input", "continuous", None),
    ("output", "constant", "exact"),
    ("output", "discrete", "calculated"), ("output", "discrete", "exact"),
    ("output", "discrete", "approx"),
    ("output", "continuous", "calculated"), ("output", "continuous", "exact"),
    ("output", "continuous", "approx"),
    ("local", "constant", "exact"),
    ("local", "fixed", "calculated"), ("local", "fixed", "approx"),
    ("local", "tunable", "calculated"), ("local", "tunable", "approx"),
    ("local", "discrete", "calculated"), ("local", "discrete", "exact"),
    ("local", "discrete", "approx"),
    ("local", "continuous", "calculated"), ("local", "continuous", "exact"),
    ("local", "continuous", "approx"),
}
_DEFAULT_INITIAL = {"parameter": "exact", "calculatedParameter": "calculated", "input": None,
                    "output": "calculated", "local": "calculated"}
_PLACEHOLDER = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}


class TableError(ValueError):
    """A variable table is inconsistent (raised when an FMU class is defined)."""


@dataclass(frozen=True)
class ArrayOf:
    """The FMI 3.0 array variable a scalar of the table is an element of.

    FMI 2.0 has scalars only: an array ``q`` of ``size`` values is its elements ``q[1]`` ..
    ``q[size]`` (the structured naming convention, as Modelica tools export arrays), one row
    of the table each, with consecutive value references. FMI 3.0 has one variable ``q``
    with a ``<Dimension start="size"/>`` and the value reference of ``q[1]``
    (:func:`gearfmu.fmi.model_description.build_model_description3`).

    Attributes
    ----------
    name : str
        The array's name (``q``).
    index : int
        This element's 1-based index.
    size : int
        The number of elements, fixed when the FMU is built.
    description : str
        The array's description (FMI 3.0); each element has its own (FMI 2.0).
    """

    name: str
    index: int
    size: int
    description: str


@dataclass(frozen=True)
class Variable:
    """One FMU variable (one row of the table).

    Use the constructors :func:`parameter`, :func:`input_`, :func:`output` and :func:`local`;
    they fill in the FMI attributes that follow from the causality.

    Parameters
    ----------
    name : str
        FMI variable name (structured naming allowed, e.g. ``"bearing1.Cr"``).
    causality, variability : str
        FMI 2.0 causality and variability.
    type : {"Real", "Integer", "Boolean", "String"}
    quantity : str or None
        Key into :data:`gearfmu.fmi.units.QUANTITIES`; becomes ``declaredType`` and fixes the
        unit (Real only).
    unit, display_unit : str or None
        Override the quantity's unit / display unit (keys into
        :data:`gearfmu.fmi.units.UNITS`).
    start : float, int, bool, str or None
        Start value (required for parameters and inputs).
    min, max : float or int or None
        Valid range, inclusive unless `min_open` / `max_open` (FMI only knows inclusive
        bounds; an open bound is written as the bound and enforced by the slave).
    nominal : float or None
        Nominal magnitude (Real only).
    initial : str or None
        FMI ``initial``; default from the causality (parameter: exact, output: calculated).
    description : str
        One line, with the symbol's meaning; required.
    depends_on : tuple of str or None
        Outputs only: the inputs with direct feedthrough into this output (``()`` when the
        output depends on the state only). Required for outputs: it becomes
        ``ModelStructure/Outputs/Unknown/@dependencies`` and masters use it to detect
        algebraic loops.
    attr : str or None
        Python attribute holding the value; default: `name` with non-identifier characters
        replaced by ``_``.
    array : ArrayOf or None
        The FMI 3.0 array this scalar is an element of (:func:`output_array`).
    """

    name: str
    causality: str
    variability: str
    type: str = "Real"
    quantity: str | None = None
    unit: str | None = None
    display_unit: str | None = None
    start: object = None
    min: float | int | None = None
    max: float | int | None = None
    min_open: bool = False
    max_open: bool = False
    nominal: float | None = None
    initial: str | None = field(default=None)
    description: str = ""
    depends_on: tuple | None = None
    attr: str | None = None
    array: ArrayOf | None = None

    def __post_init__(self):
        # Derived attributes are filled in here so that every Variable is complete and
        # checked, whether built by the helper constructors or directly.
        set_ = object.__setattr__
        if self.attr is None:
            set_(self, "attr", re.sub(r"\W", "_", self.name))
        if self.initial is None and self.causality in _DEFAULT_INITIAL:
            set_(self, "initial", _DEFAULT_INITIAL[self.causality])
        if self.type == "Real" and self.quantity is not None:
            q = quantity_of(self.quantity)
            if self.unit is None:
                set_(self, "unit", q.unit)
                if self.display_unit is None:
                    set_(self, "display_unit", q.display_unit)
        if isinstance(self.depends_on, str):
            set_(self, "depends_on", (self.depends_on,))
        elif self.depends_on is not None:
            set_(self, "depends_on", tuple(self.depends_on))
        self._check()

    # -- checks made when the table is defined -------------------------------------------
    def _fail(self, what: str):
        raise TableError(f"variable {self.name!r}: {what}")

    def _check(self):
        if self.type not in TYPES:
            self._fail(f"type {self.type!r} is not one of {TYPES}")
        if self.causality not in CAUSALITIES:
            self._fail(f"causality {self.causality!r} is not one of {CAUSALITIES}")
        if self.variability not in VARIABILITIES:
            self._fail(f"variability {self.variability!r} is not one of {VARIABILITIES}")
        if (self.causality, self.variability, self.initial) not in _LEGAL:
            self._fail(f"causality={self.causality}, variability={self.variability}, "
                       f"initial={self.initial} is not allowed by FMI 2.0")
        if self.type != "Real" and self.variability == "continuous":
            self._fail("only Real variables can be continuous")
        if not self.attr.isidentifier() or keyword.iskeyword(self.attr):
            self._fail(f"attribute name {self.attr!r} is not a Python identifier")
        if not self.description.strip():
            self._fail("a description is required")
        if self.type == "Real":
            if self.unit is None:
                self._fail("a Real needs a unit (give a quantity or unit=...; '1' if none)")
            unit = unit_of(self.unit)
            if self.display_unit is not None and self.display_unit not in unit.display:
                self._fail(f"display unit {self.display_unit!r} is not defined for unit "
                           f"{self.unit!r} (defined: {sorted(unit.display)})")
        else:
            if self.quantity or self.unit or self.display_unit or self.nominal is not None:
                self._fail("quantity, unit, display_unit and nominal are for Reals only")
        if self.type in ("Boolean", "String") and (self.min is not None
                                                   or self.max is not None):
            self._fail("min/max are for Real and Integer variables only")
        needs_start = self.causality in ("parameter", "input") or self.initial in (
            "exact", "approx")
        if needs_start and self.start is None:
            self._fail("a start value is required")
        if self.initial == "calculated" and self.start is not None:
            self._fail("initial='calculated' variables must not have a start value")
        if self.causality == "parameter" and self.type in ("Real", "Integer"):
            if self.min is None or self.max is None:
                self._fail("a parameter needs a valid range: give min and max")
        if self.min is not None and self.max is not None and self.min > self.max:
            self._fail(f"min {self.min} > max {self.max}")
        if self.causality == "output":
            if self.depends_on is None:
                self._fail("an output must declare depends_on: the inputs with direct "
                           "feedthrough, () if it depends on the state only")
        elif self.depends_on is not None:
            self._fail("depends_on is for outputs only")
        if self.start is not None:
            problem = self.problem(self.start)
            if problem:
                self._fail(f"start value: {problem}")
        a = self.array
        if a is not None and (not 1 <= a.index <= a.size
                              or self.name != f"{a.name}[{a.index}]"):
            self._fail(f"an element of array {a.name!r} ({a.size} elements) must be named "
                       f"{a.name}[k], 1 <= k <= {a.size}")

    # -- runtime ------------------------------------------------------------------------
    @property
    def placeholder(self):
        """Value an attribute holds before it is computed: start, else 0 / False / ''."""
        return self.start if self.start is not None else _PLACEHOLDER[self.type]

    @property
    def valid_range(self) -> str:
        """Human-readable valid range with unit, e.g. ``"0 < omega_sync <= 10000 rad/s"``."""
        if self.min is None and self.max is None:
            return "any finite value" if self.type == "Real" else ""
        return range_text(self.name, self.min, self.max, self.min_open, self.max_open,
                          self.unit or "")

    def coerce(self, value):
        """Convert a value received through FMI to the variable's Python type."""
        return {"Real": float, "Integer": int, "Boolean": bool, "String": str}[self.type](value)

    def problem(self, value) -> str | None:
        """Why `value` is invalid for this variable, or ``None`` when it is valid.

        Reals must be finite; Reals and Integers must lie in ``[min, max]`` (open ends
        excluded when `min_open` / `max_open`).
        """
        if self.type == "Real":
            ok = isinstance(value, (int, float)) and math.isfinite(value)
        elif self.type == "Integer":
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            return None
        if ok and within(value, self.min, self.max, self.min_open, self.max_open):
            return None
        unit = self.unit if self.unit and self.unit != "1" else ""
        if self.causality == "parameter":
            return str(ParameterError(self.name, value, self.valid_range, unit))
        u = f" {unit}" if unit else ""
        return f"{self.causality} {self.name!r} = {value!r}{u} is invalid; " \
               f"valid range: {self.valid_range}"


def _make(name, kind, causality, variability, **kw) -> Variable:
    if kind in TYPES:
        return Variable(name, causality, variability, type=kind, **kw)
    if kind not in QUANTITIES:
        raise TableError(f"variable {name!r}: {kind!r} is neither a type {TYPES} nor a "
                         f"quantity in gearfmu.fmi.units.QUANTITIES")
    return Variable(name, causality, variability, type="Real", quantity=kind, **kw)


def parameter(name: str, kind: str, *, start, min=None, max=None, description: str,
              tunable: bool = False, **kw) -> Variable:
    """A parameter: set before initialisation (or any time if `tunable`).

    Parameters
    ----------
    name : str
    kind : str
        A quantity name (``"Torque"``: a Real with that unit) or ``"Real"`` (then give
        ``unit=``), ``"Integer"``, ``"Boolean"``, ``"String"``.
    start, min, max, description
        See :class:`Variable`; Real and Integer parameters need `min` and `max`.
    tunable : bool
        If True the parameter may be changed between steps, else it is ``fixed``.
    **kw
        Further :class:`Variable` fields (``unit``, ``display_unit``, ``min_open``, ...).
    """
    return _make(name, kind, "parameter", "tunable" if tunable else "fixed", start=start,
                 min=min, max=max, description=description, **kw)


def input_(name: str, kind: str, *, start, description: str, discrete: bool = False,
           **kw) -> Variable:
    """An input (continuous unless `discrete`); see :func:`parameter` for `kind`."""
    return _make(name, kind, "input",
                 "discrete" if discrete or kind in ("Integer", "Boolean", "String")
                 else "continuous", start=start, description=description, **kw)


def output(name: str, kind: str, *, depends_on: Sequence[str], description: str,
           discrete: bool = False, **kw) -> Variable:
    """An output; `depends_on` lists the inputs with direct feedthrough (``()`` for none)."""
    return _make(name, kind, "output",
                 "discrete" if discrete or kind in ("Integer", "Boolean", "String")
                 else "continuous", depends_on=depends_on, description=description, **kw)


def output_array(name: str, kind: str, elements: Sequence[str], *, depends_on: Sequence[str],
                 description: str, **kw) -> tuple[Variable, ...]:
    """An output vector of ``len(elements)`` values: its scalars ``name[1]`` ..
    ``name[n]`` (FMI 2.0), one FMI 3.0 array variable ``name`` (:class:`ArrayOf`).
    `elements` describes each element (its own description in FMI 2.0); `description` the
    whole array; the other arguments are :func:`output`'s, the same for every element."""
    n = len(elements)
    if n < 1:
        raise TableError(f"array {name!r}: at least one element")
    return tuple(output(f"{name}[{k + 1}]", kind, depends_on=depends_on,
                        description=f"{name}[{k + 1}]: {what}",
                        array=ArrayOf(name, k + 1, n, description), **kw)
                 for k, what in enumerate(elements))


def local(name: str, kind: str, *, description: str, discrete: bool = False,
          **kw) -> Variable:
    """A local (exposed for inspection, never set by the master)."""
    return _make(name, kind, "local",
                 "discrete" if discrete or kind in ("Integer", "Boolean", "String")
                 else "continuous", description=description, **kw)


class VariableTable(Sequence):
    """An ordered, checked collection of :class:`Variable`.

    The position of a variable is its FMI value reference (pythonfmu numbers variables in
    registration order) and its 0-based index into ``ModelVariables``.

    Parameters
    ----------
    variables : iterable of Variable

    Raises
    ------
    TableError
        Duplicate names or attributes, or an output depending on something that is not an
        input of the table.
    """

    def __init__(self, variables: Iterable[Variable]):
        self._vars = tuple(variables)
        self._index = {}
        attrs = set()
        for i, v in enumerate(self._vars):
            if not isinstance(v, Variable):
                raise TableError(f"table entry {i} is not a Variable: {v!r}")
            if v.name in self._index:
                raise TableError(f"variable name {v.name!r} is used twice")
            if v.attr in attrs:
                raise TableError(f"attribute {v.attr!r} (variable {v.name!r}) is used twice")
            self._index[v.name] = i
            attrs.add(v.attr)
        self._check_arrays()
        inputs = {v.name for v in self._vars if v.causality == "input"}
        for v in self._vars:
            for dep in v.depends_on or ():
                if dep not in inputs:
                    raise TableError(f"output {v.name!r} depends on {dep!r}, which is not "
                                     f"an input of this table (inputs: {sorted(inputs)})")

    def _check_arrays(self):
        """The elements of each array: consecutive, in order, alike but for the index."""
        same = ("causality", "variability", "type", "quantity", "unit", "initial",
                "depends_on", "min", "max", "nominal")
        for name, (first, size) in self.arrays.items():
            if name in self._index:
                raise TableError(f"array {name!r}: a scalar variable has the array's name")
            head = self._vars[first]
            for k in range(size):
                v = self._vars[first + k] if first + k < len(self._vars) else None
                if v is None or v.array is None or v.array.name != name or \
                        v.array.index != k + 1 or v.array.size != size:
                    raise TableError(f"array {name!r}: its {size} elements must be "
                                     f"consecutive rows {name}[1] .. {name}[{size}]")
                if v.array != dataclass_replace(head.array, index=k + 1) or any(
                        getattr(v, f) != getattr(head, f) for f in same):
                    raise TableError(f"array {name!r}: element {v.name!r} differs from "
                                     f"{head.name!r} in more than its index")

    @functools.cached_property
    def arrays(self) -> dict:
        """``{array name: (value reference of its first element, size)}`` in table order
        (:class:`ArrayOf`; FMI 3.0 names the array by its first element's value
        reference)."""
        out = {}
        for vr, v in enumerate(self._vars):
            if v.array is not None and v.array.name not in out:
                out[v.array.name] = (vr, v.array.size)
        return out

    def __getitem__(self, key):
        if isinstance(key, str):
            try:
                return self._vars[self._index[key]]
            except KeyError:
                raise KeyError(f"no variable {key!r}") from None
        return self._vars[key]

    def __len__(self):
        return len(self._vars)

    def index(self, name: str) -> int:  # noqa: D401  (Sequence.index, by name)
        """Value reference (= 0-based position) of the variable called `name`."""
        return self._index[name]

    def of(self, causality: str) -> tuple[Variable, ...]:
        """The variables with the given causality, in table order."""
        return tuple(v for v in self._vars if v.causality == causality)

    @functools.cached_property
    def signature(self) -> str:
        """Hash of the table's names, types and causalities (guards saved FMU states)."""
        text = ";".join(f"{v.name}:{v.type}:{v.causality}:{v.variability}" for v in self._vars)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def __repr__(self):
        return f"VariableTable({[v.name for v in self._vars]})"


class Mode(enum.Enum):
    """FMI 2.0 co-simulation state of an instance (what may be called and set)."""

    INSTANTIATED = "instantiated"
    INITIALIZATION = "initialization mode"
    STEP = "step mode"
    TERMINATED = "terminated"
    ERROR = "error state"


def settable(v: "Variable", mode: Mode) -> bool:
    """FMI 2.0 rule for fmi2SetXXX per state (spec section 4.2.4); inputs count as exact."""
    if v.variability == "constant":
        return False
    initial = "exact" if v.causality == "input" else v.initial
    if mode is Mode.INSTANTIATED:
        return initial in ("exact", "approx")
    if mode is Mode.INITIALIZATION:
        return initial == "exact"
    if mode is Mode.STEP:
        return v.causality == "input" or (v.causality == "parameter"
                                          and v.variability == "tunable")
    return False
