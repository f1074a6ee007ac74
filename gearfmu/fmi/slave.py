"""Base class of every gearfmu co-simulation slave (over :class:`pythonfmu.Fmi2Slave`).

A subclass declares its variables in one table and writes the model in four hooks:

>>> from gearfmu.fmi import FmuSlave, StepDiscard, input_, output, parameter
>>> class Spinner(FmuSlave):
...     '''A flywheel driven by a torque input.'''
...     variables = (
...         input_("M", "Torque", start=0.0, description="Driving torque"),
...         output("omega", "AngularVelocity", depends_on=(), description="Speed"),
...         parameter("I", "MomentOfInertia", start=0.1, min=1e-6, max=1e3,
...                   description="Polar moment of inertia"),
...     )
...     hidden_state = ("phi",)            # saved/restored with the FMU state
...     def setup(self):                   # after construction: allocate hidden state
...         self.phi = 0.0
...     def initialize(self):              # after the parameters were checked
...         self.omega = 0.0
...     def step(self, t, h):              # advance; raise StepDiscard to refuse the step
...         omega = self.omega + h * self.M / self.I
...         if abs(omega) > 1e4:
...             raise StepDiscard(f"overspeed omega = {omega:.6g} rad/s")
...         self.phi += h * omega
...         self.omega = omega
>>> s = Spinner(instance_name="s")
>>> s.setup_experiment(0.0); s.enter_initialization_mode(); s.exit_initialization_mode()
>>> s.set_real([0], [1.0]); s.do_step(0.0, 0.5), s.get_real([1])
(True, [5.0])

What the base does around the hooks, and how it maps onto FMI statuses
(measured on pythonfmu 0.7.0 with the :mod:`gearfmu.fmi.cbridge` shim in front of it):

=====================================  ===================================================
situation                              result
=====================================  ===================================================
parameter out of range at              message naming parameter, value and range; the
``exitInitializationMode``             call returns ``fmi2Error``; the instance refuses
(also ``ParameterError`` raised by     further steps
``validate`` / ``initialize``)
setting a variable the FMI state       message; nothing is set; ``fmi2Error``
machine does not allow (a fixed
parameter after initialisation, an
output, a non-finite or out-of-range
input while stepping)
``step`` raises :class:`StepDiscard`,  state restored to before the step, message;
``BearingContactError`` or             ``fmi2Discard`` (the master may retry with a
``IntegrationError`` (`discard_on`),   smaller step or roll back)
or produces a non-finite output
any other exception in a hook          state restored, message with traceback;
                                       ``fmi2Error``; the instance is then in error state
=====================================  ===================================================

Why not just raise: pythonfmu 0.7.0 turns *any* Python exception into ``fmi2Fatal``,
releases the slave object, and later calls on the same instance touch freed memory. The base
therefore never lets an exception out of an FMI entry point: it logs the message with status
``fmi2Error`` (or ``fmi2Discard``) and returns normally. pythonfmu's own binary cannot
return ``fmi2Error`` without an exception, so every gearfmu FMU has a small C shim as its
binary (:mod:`gearfmu.fmi.cbridge`) that returns the worst status logged during a call.
``do_step`` returns ``False`` for a discard, which pythonfmu already maps to
``fmi2Discard``.

FMU state (``fmi2GetFMUstate`` / ``fmi2SetFMUstate`` / serialisation) is: every stored
variable value, the attributes named in `hidden_state` (numpy arrays are copied), the
communication time and the FMI state of the instance. Serialisation is plain data in the
layout of :mod:`gearfmu.state_format` (bit-exact for floats and arrays; reading it runs no
code), with the identity ``"<model>;<table signature>;<GUID>"``. A state that does not parse
(garbage, truncated, altered: checksum) or that belongs to another FMU (model, table or GUID)
is refused with ``fmi2Error`` naming the reason; the instance stays as it was and usable. The
C shim checks the frame and the GUID already in ``fmi2DeSerializeFMUstate``.
"""
from __future__ import annotations

import copy
import math
import operator
import sys
import traceback
from typing import ClassVar
from collections.abc import Sequence

from pythonfmu import Boolean, Fmi2Slave, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability

from gearfmu import __version__ as _gearfmu_version
from gearfmu.errors import BearingContactError, GearfmuError, IntegrationError, ParameterError
from gearfmu import state_format
from gearfmu.fmi import bundle
from gearfmu.fmi.variables import Mode, Variable, VariableTable, settable as _settable

__all__ = ["FmuSlave", "StepDiscard", "Mode"]

_PY_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_IMMUTABLE = (float, int, bool, str, bytes, type(None), complex)


class StepDiscard(GearfmuError):
    """Raise from :meth:`FmuSlave.step` when this step cannot be done.

    The base restores the state of before the step, logs the message and ``fmi2DoStep``
    returns ``fmi2Discard``.
    """


def _getter(attrs):
    """``obj -> tuple of the attributes`` (one C-level call; also for 0 or 1 names)."""
    if not attrs:
        return lambda obj: ()
    if len(attrs) == 1:
        one = operator.attrgetter(attrs[0])
        return lambda obj: (one(obj),)
    return operator.attrgetter(*attrs)


def _copy_value(value):
    """Independent copy of a hidden-state value (arrays copied, immutables shared)."""
    if isinstance(value, _IMMUTABLE):
        return value
    if type(value).__module__ == "numpy" and hasattr(value, "copy"):
        return value.copy()  # ndarray or numpy scalar; no numpy import needed here
    return copy.deepcopy(value)


class FmuSlave(Fmi2Slave):
    """Table-driven FMI 2.0 co-simulation slave; subclass it once per FMU.

    Class attributes to set in a subclass
    -------------------------------------
    variables : sequence of Variable
        The variable table (see :mod:`gearfmu.fmi.variables`). Each variable is an instance
        attribute named ``Variable.attr`` initialised to its start value, unless the class
        defines a ``property`` of that name (a derived output computed on demand, e.g. a
        torque with direct feedthrough from an input).
    hidden_state : tuple of str
        Further attributes that determine the future (state vector, integrator step size,
        internal time, phase). They are saved with the FMU state and restored on rollback.
    discard_on : tuple of exception types
        Exceptions from :meth:`step` that mean "this step cannot be done" (``fmi2Discard``).
    description, author, version, copyright, license : str
        Written into modelDescription.xml.
    default_experiment : pythonfmu.default_experiment.DefaultExperiment
    uses_numba : bool
        If True the build installs the stable numba cache locator
        (:mod:`gearfmu.fmi.numba_cache`) before the FMU script imports its kernels.

    Hooks to override
    -----------------
    setup()
        Called at the end of construction: create hidden state.
    validate()
        Called at ``exitInitializationMode`` after every variable passed its range check:
        cross-parameter checks; raise :class:`gearfmu.errors.ParameterError`.
    initialize()
        Called after :meth:`validate`: compute initial state and outputs.
    step(t, h)
        Advance from `t` to ``t + h``. Raise :class:`StepDiscard` (or a `discard_on` type)
        when the step cannot be done; the base restores the state.
    """

    variables: ClassVar[Sequence[Variable]] = ()
    hidden_state: ClassVar[tuple] = ()
    discard_on: ClassVar[tuple] = (StepDiscard, BearingContactError, IntegrationError)
    uses_numba: ClassVar[bool] = False

    author = "gearfmu"
    version = _gearfmu_version
    description = None
    copyright = None
    license = None
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)

    table: ClassVar[VariableTable] = VariableTable(())
    """The compiled, checked table (built from `variables` when the class is defined)."""

    # ------------------------------------------------------------------ class definition
    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.table = VariableTable(cls.variables)
        reserved = set(dir(FmuSlave)) | _INSTANCE_ATTRS
        derived = set()
        for v in cls.table:
            member = getattr(cls, v.attr, None)
            if isinstance(member, property):
                derived.add(v.attr)
                if v.causality in ("parameter", "input"):
                    raise TypeError(f"{cls.__name__}: {v.causality} {v.name!r} cannot be a "
                                    f"property; only outputs and locals may be derived")
            elif v.attr in reserved:
                raise TypeError(f"{cls.__name__}: variable attribute {v.attr!r} clashes with "
                                f"an attribute of FmuSlave/Fmi2Slave; rename it or set attr=")
        attrs = {v.attr for v in cls.table}
        for name in cls.hidden_state:
            if name in reserved or name in attrs:
                raise TypeError(f"{cls.__name__}: hidden state {name!r} clashes with a "
                                f"variable or a base-class attribute")
        cls._derived = frozenset(derived)
        cls._stored = tuple(v.attr for v in cls.table if v.attr not in derived)
        cls._attr_by_type = {t: {i: v.attr for i, v in enumerate(cls.table) if v.type == t}
                             for t in _PY_TYPES}
        cls._settable_in = {m: frozenset(i for i, v in enumerate(cls.table) if _settable(v, m))
                            for m in Mode}
        cls._real_outputs = tuple(v.attr for v in cls.table
                                  if v.causality == "output" and v.type == "Real")
        # what a step can change: every stored value except parameters and inputs (only
        # fmi2Set* changes those, never between the start and the end of a doStep)
        cls._step_stored = tuple(v.attr for v in cls.table if v.attr not in derived
                                 and v.causality not in ("parameter", "input"))
        cls._get_stored = staticmethod(_getter(cls._stored))
        cls._get_step_stored = staticmethod(_getter(cls._step_stored))
        cls._get_real_outputs = staticmethod(_getter(cls._real_outputs))

    # ------------------------------------------------------------------ construction
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.mode = Mode.INSTANTIATED
        self.start_time = 0.0
        self.stop_time = None
        self.tolerance = None
        self.time = 0.0
        cls = type(self)
        for v in cls.table:
            if v.attr not in cls._derived:
                setattr(self, v.attr, v.placeholder)
        for v in cls.table:
            self.register_variable(self._pythonfmu_variable(v), nested=False)
        self._tidy_sys_path()
        self.model_guid = _model_guid(self.resources)
        mismatch = bundle.imported_package_mismatch(self.resources)
        if mismatch:
            self.log(mismatch, Fmi2Status.warning)
        self.setup()

    def _pythonfmu_variable(self, v: Variable):
        attr = v.attr
        kwargs = dict(causality=Fmi2Causality[v.causality],
                      variability=Fmi2Variability[v.variability],
                      description=v.description,
                      getter=lambda: getattr(self, attr),
                      setter=lambda value: setattr(self, attr, value))
        if v.causality != "input" and v.initial is not None:
            kwargs["initial"] = Fmi2Initial[v.initial]
        return _PY_TYPES[v.type](v.name, **kwargs)

    def _tidy_sys_path(self):
        # pythonfmu inserts the resources directory at sys.path[0] on every instantiation;
        # keep one entry so that loading an FMU many times does not grow sys.path.
        res = self.resources
        if res and sys.path.count(res) > 1:
            first = sys.path.index(res)
            sys.path[first + 1:] = [p for p in sys.path[first + 1:] if p != res]

    # ------------------------------------------------------------------ parameter rules
    @classmethod
    def check_parameters(cls, values: dict) -> None:
        """Cross-parameter rules on the parameter values by variable name (every parameter
        and input present); raise :class:`gearfmu.errors.ParameterError`. The one source of
        these rules: :meth:`validate` of the FMUs and the scenario loader
        (:meth:`parameter_problems`) both call it."""

    @classmethod
    def parameter_problems(cls, values) -> list:
        """``[(variable name, message), ...]`` for parameter / input `values` (by variable
        name) that this FMU would refuse at ``fmi2ExitInitializationMode``: each variable's
        range (exclusive bounds included), then :meth:`check_parameters` on all values
        (start values for those not given). Empty if the FMU accepts them."""
        by_name = {v.name: v for v in cls.table}
        merged = {v.name: v.start for v in cls.table if v.causality in ("parameter", "input")}
        out = []
        for name, value in values.items():
            v = by_name.get(name)
            if v is None or v.causality not in ("parameter", "input"):
                continue
            value = v.coerce(value)
            merged[name] = value
            problem = v.problem(value)
            if problem:
                out.append((name, problem))
        if out:
            return out
        try:
            cls.check_parameters(merged)
        except ParameterError as e:
            out.append((e.name, str(e)))
        return out

    # ------------------------------------------------------------------ hooks
    def setup(self) -> None:
        """Create hidden state (called at the end of ``__init__``)."""

    def validate(self) -> None:
        """Cross-parameter checks; raise :class:`gearfmu.errors.ParameterError`."""

    def initialize(self) -> None:
        """Compute the initial state and outputs from the (checked) parameters."""

    def step(self, t: float, h: float) -> None:
        """Advance the model from `t` to ``t + h`` (default: nothing, a static model)."""

    # ------------------------------------------------------------------ logging
    def log_error(self, msg: str) -> None:
        """Log `msg` with status ``fmi2Error`` (the current FMI call returns ``fmi2Error``)."""
        self.log(msg, Fmi2Status.error)

    def _fail(self, msg: str) -> None:
        """Log an error that leaves the instance unusable (FMI error state)."""
        self.mode = Mode.ERROR
        self.log_error(msg)

    def _unexpected(self, where: str, exc: BaseException) -> None:
        tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        self._fail(f"{type(self).__name__}: unexpected error in {where}: "
                   f"{type(exc).__name__}: {exc}\n{tb}")

    # ------------------------------------------------------------------ FMI state machine
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        """Store start/stop time and tolerance (called from ``fmi2SetupExperiment``)."""
        if self.mode is not Mode.INSTANTIATED:
            self.log_error(f"fmi2SetupExperiment is not allowed in {self.mode.value}")
            return
        self.start_time = float(start_time)
        self.time = self.start_time
        self.stop_time = stop_time
        self.tolerance = tolerance

    def enter_initialization_mode(self):
        """Enter initialisation mode (``fmi2EnterInitializationMode``)."""
        if self.mode is not Mode.INSTANTIATED:
            self.log_error(f"fmi2EnterInitializationMode is not allowed in {self.mode.value}")
            return
        self.mode = Mode.INITIALIZATION

    def exit_initialization_mode(self):
        """Check every variable's range, then :meth:`validate` and :meth:`initialize`.

        On an invalid value: log one message per offending variable (name, value, valid
        range) and go to error state, so ``fmi2ExitInitializationMode`` returns
        ``fmi2Error``.
        """
        if self.mode is not Mode.INITIALIZATION:
            self.log_error(f"fmi2ExitInitializationMode is not allowed in {self.mode.value}")
            return
        problems = [p for p in (v.problem(getattr(self, v.attr)) for v in self.table
                                if v.causality in ("parameter", "input")) if p]
        if problems:
            for p in problems:
                self.log_error(f"{type(self).__name__}: {p}")
            self.mode = Mode.ERROR
            return
        try:
            self.validate()
            self.initialize()
        except ParameterError as e:
            self._fail(f"{type(self).__name__}: {e}")
            return
        except GearfmuError as e:
            self._fail(f"{type(self).__name__}: initialisation failed: {e}")
            return
        except Exception as e:  # noqa: BLE001 - never let an exception reach pythonfmu
            self._unexpected("initialize", e)
            return
        bad = self._nonfinite_outputs()
        if bad:
            self._fail(f"{type(self).__name__}: initialisation gave non-finite outputs {bad}")
            return
        self.mode = Mode.STEP

    def _step_refused(self, t, h) -> bool:
        """The checks of ``fmi2DoStep`` before any work (both backends): the mode, a finite
        positive step size ``h``, the communication point ``t`` at the FMU's time. True, with
        the error logged, when the step must be refused (fmi2Error)."""
        if self.mode is not Mode.STEP:
            self.log_error(f"fmi2DoStep is not allowed in {self.mode.value}")
            return True
        if not (math.isfinite(h) and h > 0.0):
            self.log_error(f"fmi2DoStep: communication step size {h!r} must be > 0")
            return True
        if not (math.isfinite(t) and abs(t - self.time) <= 1e-9 * max(1.0, abs(self.time))):
            self.log_error(f"fmi2DoStep: currentCommunicationPoint = {t!r} s but the FMU is "
                           f"at t = {self.time!r} s (set an FMU state to go back)")
            return True
        return False

    def do_step(self, current_time: float, step_size: float) -> bool:
        """One communication step; see the module docstring for the status mapping.

        Returns
        -------
        bool
            ``False`` for a discarded step (pythonfmu: ``fmi2Discard``), else ``True``.
        """
        if self._step_refused(current_time, step_size):
            return True
        before = self._step_snapshot()
        try:
            self.step(current_time, step_size)
        except self.discard_on as e:
            self._step_restore(before)
            self.log(f"{type(self).__name__}: step t = {current_time!r} s, h = {step_size!r}"
                     f" s discarded, state kept at t = {current_time!r} s: {e}",
                     Fmi2Status.discard)
            return False
        except Exception as e:  # noqa: BLE001
            self._step_restore(before)
            self._unexpected(f"step at t = {current_time!r} s", e)
            return True
        bad = self._nonfinite_outputs()
        if bad:
            self._step_restore(before)
            self.log(f"{type(self).__name__}: step t = {current_time!r} s, h = {step_size!r}"
                     f" s discarded: non-finite outputs {bad}", Fmi2Status.discard)
            return False
        self.time = current_time + step_size
        return True

    def terminate(self):
        """``fmi2Terminate``: no further steps."""
        self.mode = Mode.TERMINATED

    def _nonfinite_outputs(self) -> dict:
        try:  # fast path: a finite sum means finite terms (an overflow only takes the slow one)
            if math.isfinite(sum(self._get_real_outputs(self), 0.0)):
                return {}
        except Exception:  # noqa: BLE001 - find out which one below
            pass
        bad = {}
        for attr in self._real_outputs:
            try:
                value = float(getattr(self, attr))
            except Exception as e:  # noqa: BLE001 - a derived output that cannot be computed
                bad[attr] = f"{type(e).__name__}: {e}"
                continue
            if not math.isfinite(value):
                bad[attr] = value
        return bad

    # ------------------------------------------------------------------ get / set
    def _get(self, type_: str, vrs, convert, fallback):
        attrs = self._attr_by_type[type_]
        try:
            return [convert(getattr(self, attrs[vr])) for vr in vrs]
        except Exception:  # noqa: BLE001 - redo one by one to say which one failed
            pass
        values = []
        for vr in vrs:
            try:
                values.append(convert(getattr(self, attrs[vr])))
            except KeyError:
                self.log_error(f"fmi2Get{type_}: no {type_} variable with value reference {vr}")
                values.append(fallback)
            except Exception as e:  # noqa: BLE001
                self.log_error(f"fmi2Get{type_}: {self.table[vr].name} cannot be computed: "
                               f"{type(e).__name__}: {e}")
                values.append(fallback)
        return values

    def _set(self, type_: str, vrs, values):
        table, allowed, mode = self.table, self._settable_in[self.mode], self.mode
        attrs = self._attr_by_type[type_]
        problems, updates = [], []
        for vr, value in zip(vrs, values):
            if vr not in attrs:
                problems.append(f"no {type_} variable with value reference {vr}")
                continue
            v = table[vr]
            if vr not in allowed:
                problems.append(self._why_not_settable(v))
                continue
            value = v.coerce(value)
            if mode is Mode.STEP:
                problem = v.problem(value)
                if problem:
                    problems.append(problem)
                    continue
            updates.append((v.attr, value))
        if problems:
            # All or nothing: a refused call changes no variable.
            for p in problems:
                self.log_error(f"fmi2Set{type_} refused: {p}")
            return
        for attr, value in updates:
            setattr(self, attr, value)

    def _why_not_settable(self, v: Variable) -> str:
        what = f"{v.variability} {v.causality} {v.name!r}"
        if self.mode in (Mode.TERMINATED, Mode.ERROR):
            return f"{what}: no variable can be set in {self.mode.value}"
        if v.causality == "parameter" and v.variability == "fixed":
            return (f"{what} cannot be set in {self.mode.value}; fixed parameters can only "
                    f"be set before fmi2ExitInitializationMode")
        return f"{what} cannot be set in {self.mode.value}"

    def get_real(self, vrs):
        return self._get("Real", vrs, float, math.nan)

    def get_integer(self, vrs):
        return self._get("Integer", vrs, int, 0)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs, bool, False)

    def get_string(self, vrs):
        return self._get("String", vrs, str, "")

    def set_real(self, vrs, values):
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("String", vrs, values)

    # ------------------------------------------------------------------ FMU state
    def _snapshot(self) -> dict:
        """Everything that determines the future, with arrays copied."""
        return {
            "time": self.time,
            "mode": self.mode.name,
            "experiment": (self.start_time, self.stop_time, self.tolerance),
            "values": dict(zip(self._stored, self._get_stored(self))),
            "hidden": {a: _copy_value(getattr(self, a)) for a in self.hidden_state},
        }

    def _step_snapshot(self) -> tuple:
        """What :meth:`step` may change (outputs, locals, hidden state), for a discard."""
        return (self._get_step_stored(self),
                tuple(_copy_value(getattr(self, a)) for a in self.hidden_state))

    def _step_restore(self, snap: tuple) -> None:
        values, hidden = snap
        for a, value in zip(self._step_stored, values):
            setattr(self, a, value)
        for a, value in zip(self.hidden_state, hidden):
            setattr(self, a, value)  # a private copy: this snapshot is restored only once

    def _restore(self, snap: dict) -> None:
        self.time = snap["time"]
        self.mode = Mode[snap["mode"]]
        self.start_time, self.stop_time, self.tolerance = snap["experiment"]
        for a, value in snap["values"].items():
            setattr(self, a, value)
        for a, value in snap["hidden"].items():
            # copy again: the same saved state may be restored many times
            setattr(self, a, _copy_value(value))

    def _identity(self) -> tuple:
        return (type(self).__name__, self.table.signature, self.model_guid)

    def _get_fmu_state(self) -> dict:
        state = self._snapshot()
        state["model"], state["signature"], state["guid"] = self._identity()
        return state

    def _check_state(self, state) -> str:
        """Why `state` cannot be restored into this instance ("" if it can)."""
        if not isinstance(state, dict):
            return f"not a usable FMU state: {type(state).__name__}"
        if "error" in state:
            return f"not a usable FMU state: {state['error']}"
        model, signature, guid = self._identity()
        if (state.get("model"), state.get("signature")) != (model, signature) or (
                guid and state.get("guid") and state.get("guid") != guid):
            return (f"foreign state: it belongs to model {state.get('model')!r} (table "
                    f"{state.get('signature')}, GUID {state.get('guid')!r}), not to {model} "
                    f"(table {signature}, GUID {guid!r})")
        missing = {"time", "mode", "experiment", "values", "hidden"} - set(state)
        if missing:
            return f"not a usable FMU state: no {sorted(missing)}"
        if state["mode"] not in Mode.__members__:
            return f"not a usable FMU state: unknown mode {state['mode']!r}"
        if not isinstance(state["time"], float) or not math.isfinite(state["time"]):
            return f"not a usable FMU state: time {state['time']!r}"
        exp = state["experiment"]
        if not (isinstance(exp, (tuple, list)) and len(exp) == 3):
            return f"not a usable FMU state: experiment {exp!r}"
        values, hidden = state["values"], state["hidden"]
        if not isinstance(values, dict) or set(values) != set(self._stored):
            return "not a usable FMU state: its variables are not those of this FMU"
        if not isinstance(hidden, dict) or set(hidden) != set(self.hidden_state):
            return "not a usable FMU state: its hidden state is not that of this FMU"
        return ""

    def _set_fmu_state(self, state) -> None:
        why = self._check_state(state)
        if why:
            self.log_error(f"fmi2SetFMUstate: {why}; the instance is unchanged")
            return
        try:
            self._restore(state)
        except Exception as e:  # noqa: BLE001
            self._unexpected("fmi2SetFMUstate", e)

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        ident = ";".join(str(state.get(k) or "") for k in ("model", "signature", "guid"))
        return state_format.pack(ident, state)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        # Called on the class, without an instance to log to: errors travel inside the
        # returned object and are reported by _set_fmu_state as fmi2Error.
        try:
            _, state = state_format.unpack(data)
        except state_format.StateFormatError as e:
            return {"error": f"cannot deserialize the FMU state: {e}"}
        except Exception as e:  # noqa: BLE001 - never let an exception reach pythonfmu
            return {"error": f"cannot deserialize the FMU state: {type(e).__name__}: {e}"}
        if not isinstance(state, dict):
            return {"error": f"the payload is a {type(state).__name__}, not a state"}
        return state


def _model_guid(resources) -> str:
    """The GUID of the FMU's modelDescription.xml next to `resources` ("" if none)."""
    import re
    from pathlib import Path
    if not resources:
        return ""
    try:
        head = (Path(resources).parent / "modelDescription.xml").read_bytes()[:4096]
    except OSError:
        return ""
    m = re.search(rb'\sguid="([^"]*)"', head)
    return m.group(1).decode("utf-8", "replace") if m else ""


# Attributes pythonfmu's Fmi2Slave.__init__ and ours create on the instance.
_INSTANCE_ATTRS = {"vars", "instance_name", "resources", "visible", "log_queue", "guid",
                   "author", "license", "version", "copyright", "modelName", "description",
                   "default_experiment", "mode", "start_time", "stop_time", "tolerance",
                   "time", "model_guid"}
