"""What the master needs to know from an FMU's ``modelDescription.xml``, without loading it.

:class:`FMUInfo` reads a model description once (through :func:`fmpy.read_model_description`)
and answers: which variables exist, their causality and type, which outputs depend directly
on which inputs (``ModelStructure/Outputs/Unknown/@dependencies``), whether a variable may be
set before initialisation, and how to convert a Python value to the variable's type.

FMI 2.0 rules used here (FMI 2.0.x specification, sections 2.2.7-2.2.8):

* an output ``Unknown`` without a ``dependencies`` attribute depends on *all* inputs;
  ``dependencies=""`` means it depends on none;
* a variable can be given a value before ``fmi2EnterInitializationMode`` when its
  variability is not ``constant`` and it is an input, a parameter, or has
  ``initial="exact"``/``"approx"``.
"""
from __future__ import annotations

import difflib
import math
import os
import warnings
from pathlib import Path

from gearfmu.cosim.errors import ConfigurationError

__all__ = ["FMUInfo", "read_info", "EXCHANGE_TYPES"]

#: variable types the master can exchange through connections and record
EXCHANGE_TYPES = ("Real", "Integer", "Boolean")
#: FMI 3.0 variable types -> the FMI 2.0 names the master uses for them
_FMI3_TYPES = {"Float64": "Real", "Int32": "Integer"}

_INFO_CACHE: dict[tuple[str, int, int], "FMUInfo"] = {}


def did_you_mean(name: str, candidates) -> str:
    """``" (did you mean 'x'?)"`` for the closest candidate, or ``""``."""
    close = difflib.get_close_matches(name, list(candidates), n=3, cutoff=0.6)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"


class FMUInfo:
    """Static facts about one FMI 2.0 or FMI 3.0 co-simulation FMU.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.

    Attributes
    ----------
    path : pathlib.Path
        Absolute path of the FMU file.
    model_description : fmpy.model_description.ModelDescription
    fmi_version : int
        2 or 3 (FMI 3.0: Float64 and Int32 variables appear as Real and Integer, and the
        independent variable is left out).
    variables : dict
        Variable name -> fmpy ``ModelVariable``.
    inputs, outputs, parameters : list of str
        Variable names by causality, in modelDescription order.
    feedthrough : dict
        Output name -> frozenset of the input names it depends on directly.
    can_get_set_state, can_serialize_state, can_variable_step, can_interpolate_inputs : bool
        Capability flags of the ``CoSimulation`` element.
    max_output_derivative_order : int
        ``maxOutputDerivativeOrder`` (0: no ``fmi2GetRealOutputDerivatives``).

    Raises
    ------
    ConfigurationError
        Not a file, not FMI 2.0 or 3.0, or no co-simulation interface.
    """

    def __init__(self, path):
        from fmpy import read_model_description

        self.path = Path(path).resolve()
        where = f"FMU {os.fspath(path)!r}"
        if not self.path.is_file():
            raise ConfigurationError(where, "file not found")
        try:
            md = read_model_description(os.fspath(self.path), validate=True)
        except Exception as e:  # noqa: BLE001 - fmpy raises bare Exception on schema errors
            try:
                md = read_model_description(os.fspath(self.path), validate=False)
            except Exception as e2:  # noqa: BLE001
                raise ConfigurationError(where, f"cannot read modelDescription.xml: {e2}") from e2
            warnings.warn(f"{where}: modelDescription.xml does not validate ({e}); using it anyway",
                          stacklevel=3)
        if md.fmiVersion not in ("2.0", "3.0"):
            raise ConfigurationError(where, f"FMI version {md.fmiVersion!r}; the master runs "
                                     f"FMI 2.0 and FMI 3.0")
        self.fmi_version = 3 if md.fmiVersion == "3.0" else 2
        self.arrays = {}
        if self.fmi_version == 3:
            # FMI 3.0's scalar types under the names the master exchanges them by (Float64
            # as Real, Int32 as Integer); the independent variable is no variable to connect
            for v in md.modelVariables:
                v.type = _FMI3_TYPES.get(v.type, v.type)
            md.modelVariables = [v for v in md.modelVariables if v.causality != "independent"]
            # the master exchanges scalars: an array variable (FlexibleTrain's q, q_dot) is
            # neither connected nor recorded (the FMI 2.0 FMU has its elements q[k])
            self.arrays = {v.name: v.shape for v in md.modelVariables if v.shape}
            md.modelVariables = [v for v in md.modelVariables if not v.shape]
            md.outputs = [u for u in md.outputs if not u.variable.shape]
        if md.coSimulation is None:
            raise ConfigurationError(where, "the FMU has no co-simulation interface")
        self.model_description = md
        self.model_name = md.modelName
        self.guid = md.guid
        self.model_identifier = md.coSimulation.modelIdentifier
        cs = md.coSimulation
        self.can_get_set_state = bool(cs.canGetAndSetFMUstate)
        self.can_serialize_state = bool(cs.canSerializeFMUstate)
        self.can_variable_step = bool(cs.canHandleVariableCommunicationStepSize)
        self.can_interpolate_inputs = bool(getattr(cs, "canInterpolateInputs", False)) \
            and self.fmi_version == 2
        # the master's output-derivative extrapolation calls the FMI 2.0 functions: an FMI
        # 3.0 FMU's outputs are extrapolated as those of an FMU without derivatives
        self.max_output_derivative_order = (int(cs.maxOutputDerivativeOrder or 0)
                                            if self.fmi_version == 2 else 0)
        self.variables = {v.name: v for v in md.modelVariables}
        self.inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        self.parameters = [v.name for v in md.modelVariables if v.causality == "parameter"]
        all_inputs = frozenset(self.inputs)
        feed = {name: all_inputs for name in self.outputs}  # FMI default: depends on all inputs
        for unknown in md.outputs:
            if unknown.dependencies is not None:
                feed[unknown.variable.name] = frozenset(
                    d.name for d in unknown.dependencies if d.causality == "input")
        self.feedthrough = feed
        self.default_step = (float(md.defaultExperiment.stepSize)
                             if md.defaultExperiment is not None
                             and md.defaultExperiment.stepSize is not None else None)

    def __repr__(self):
        return f"FMUInfo({self.model_name!r}, {os.fspath(self.path)!r})"

    # ------------------------------------------------------------------ queries
    def variable(self, name: str, where: str):
        """The fmpy ``ModelVariable`` called `name`.

        Raises
        ------
        ConfigurationError
            No such variable (the message suggests close names).
        """
        try:
            return self.variables[name]
        except KeyError:
            array = name.partition("[")[0]
            if array in self.arrays:
                raise ConfigurationError(
                    where, f"{self.model_name} ({self.path.name}): {array!r} is an FMI 3.0 "
                    f"array of {math.prod(self.arrays[array])} values; the master exchanges "
                    f"scalars: use the FMI 2.0 FMU's elements {array}[1] ...",
                    "unknown") from None
            raise ConfigurationError(
                where, f"{self.model_name} ({self.path.name}) has no variable {name!r}"
                + did_you_mean(name, self.variables), "unknown") from None

    @staticmethod
    def is_settable(var) -> bool:
        """Whether `var` may be set before initialisation (see module docstring)."""
        if var.variability == "constant":
            return False
        if var.causality in ("input", "parameter"):
            return True
        return var.initial in ("exact", "approx")

    def settable_names(self) -> list[str]:
        """Names of the variables that :meth:`is_settable` accepts."""
        return [n for n, v in self.variables.items() if self.is_settable(v)]

    def depends_on_input(self, input_name: str) -> bool:
        """Whether any output depends directly on input `input_name` (direct feedthrough)."""
        return any(input_name in deps for deps in self.feedthrough.values())

    @staticmethod
    def coerce(var, value, where: str):
        """`value` converted to `var`'s FMI type, or a :class:`ConfigurationError`.

        Real accepts int and float (not bool); Integer/Enumeration accept int and integral
        float; Boolean accepts bool; String accepts str. Values outside the declared
        ``min``/``max`` are rejected.
        """
        t = var.type
        if t == "Real":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigurationError(where, f"expects a Real number, got "
                                         f"{type(value).__name__} {value!r}", "type")
            out = float(value)
            if not math.isfinite(out):
                raise ConfigurationError(where, f"must be finite, got {value!r}", "value")
        elif t in ("Integer", "Enumeration"):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                    isinstance(value, float) and not value.is_integer()):
                raise ConfigurationError(where, f"expects an Integer, got "
                                         f"{type(value).__name__} {value!r}", "type")
            out = int(value)
        elif t == "Boolean":
            if not isinstance(value, bool):
                raise ConfigurationError(where, f"expects a Boolean (true/false), got "
                                         f"{type(value).__name__} {value!r}", "type")
            out = value
        elif t == "String":
            if not isinstance(value, str):
                raise ConfigurationError(where, f"expects a String, got "
                                         f"{type(value).__name__} {value!r}", "type")
            out = value
        else:
            raise ConfigurationError(where, f"variables of type {t} are not supported", "type")
        if t in ("Real", "Integer"):
            lo = float(var.min) if var.min is not None else -math.inf
            hi = float(var.max) if var.max is not None else math.inf
            if not lo <= out <= hi:
                raise ConfigurationError(where, f"value {out!r} is outside the declared range "
                                         f"[{var.min}, {var.max}]", "value")
        return out


def read_info(path) -> FMUInfo:
    """:class:`FMUInfo` of `path`, cached by (path, size, modification time)."""
    p = Path(path).resolve()
    try:
        st = p.stat()
    except OSError:
        return FMUInfo(path)  # raises the typed "file not found"
    key = (os.fspath(p), st.st_size, st.st_mtime_ns)
    info = _INFO_CACHE.get(key)
    if info is None:
        info = _INFO_CACHE[key] = FMUInfo(p)
    return info
