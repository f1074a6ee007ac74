"""The pythonfmu backend of the gear FMUs: a thin shell over the native kernels.

An FMU definition that subclasses :class:`KernelSlave` names its kernels
(``native_adapter = "module:function"``, a :class:`gearfmu.fmi.native.NativeSpec`); the
native binary compiles them ahead of time and runs them under the C layer
``gearfmu/fmi/native/fmi2_layer.c``. This shell loads the *same* compiled kernels from a
shared library of the kernels only (:mod:`gearfmu.fmi.native.kernel_library`: the native
build's object, linked once and cached by content, bound with ctypes), or, where that
library cannot be built (no C compiler: said once in the FMU log), compiles the kernel
functions in process (``numba.cfunc``, called through their ctypes entry points); and it
does what that C layer does, in Python, so that both backends are one implementation of
the FMU:

* the values: ``r`` (Real) and ``i`` (Integer, Boolean) arrays indexed by value reference,
  start values from the variable table, the work array ``w`` of the kernels;
* the FMI state machine, which variable may be set when (:func:`gearfmu.fmi.variables.settable`),
  the table's range checks at fmi2ExitInitializationMode and on fmi2Set* in step mode;
* the kernels: ``enter`` at fmi2EnterInitializationMode, ``init`` at
  fmi2ExitInitializationMode, ``step`` at fmi2DoStep, ``calc`` before every fmi2GetReal and
  after init and every step; their message templates turned into the same log text;
  a discarded step (kernel status 1, or non-finite outputs) restores r, i, w;
* input and output derivatives (FMI 2.0 section 4.2.1), when the definition lists them
  (``input_derivatives``, ``output_derivatives``): the slot of each input's derivative in w
  (``NativeSpec.input_derivatives``), the inputs advanced by ``u' h`` at the end of each step
  and the slots cleared after it, the ``deriv`` kernel for the outputs'; pythonfmu does not
  pass these two calls on, so the C shim sends them as fmi2SetReal / fmi2GetReal of tagged
  value references (:data:`DERIV_TAG`), decoded here;
* the FMU state: the GFMUSTAT bytes of :mod:`gearfmu.fmi.kernel_state` (the C layer's
  layout), in memory and serialized; after a state is set, the ``restore`` kernel if the
  adapter has one.

The messages are the C layer's, word for word. What pythonfmu needs besides (registration
of the variables, logging through the C shim :mod:`gearfmu.fmi.cbridge`) comes from
:class:`gearfmu.fmi.slave.FmuSlave`. Parameters that the native build fixes at their start
values (``NativeSpec.frozen``: FlexibleTrain's shaft reduction) stay settable here: the
kernels for other values are loaded (their library compiled and cached first) at
fmi2ExitInitializationMode.
"""
from __future__ import annotations

import ctypes
import logging
import math
import re
import sys
from typing import ClassVar

import numpy as np

from gearfmu.errors import ParameterError
from gearfmu.fmi import kernel_state
from gearfmu.fmi.slave import FmuSlave
from gearfmu.fmi.variables import Mode, settable

__all__ = ["KernelSlave", "format_template", "DERIV_TAG"]

#: the C shim's tag of a value reference in fmi2SetReal / fmi2GetReal that stands for
#: fmi2SetRealInputDerivatives / fmi2GetRealOutputDerivatives: ``DERIV_TAG | order << 24 |
#: vr`` (gearfmu/fmi/cbridge/fmi2_shim.c)
DERIV_TAG = 0x80000000

_MODES = tuple(Mode)                       # the C layer's mode numbers are these positions
_NINFO = 16
_OK, _DISCARD, _ERROR = 0, 1, 2
_INTERNAL = 3          # an exception on numba's error path (the C layer's KERNEL_INTERNAL)
_F64P = ctypes.POINTER(ctypes.c_double)
_I32P = ctypes.POINTER(ctypes.c_int32)
_FIELD = re.compile(r"\{(-?\d*)(?::([^}]*))?\}")


def format_template(template: str, args) -> str:
    """A kernel message: ``{k}`` is ``args[k]`` written like ``repr(float)``, ``{k:FMT}``
    with printf format ``%FMT`` (``d``: as an integer), as the C layer's format_template."""
    def field(m):
        k = int(m[1] or 0)
        if not 0 <= k < len(args):
            return "?"
        x = float(args[k])
        if not m[2]:
            return repr(x)
        if m[2] == "d":
            return str(int(x)) if math.isfinite(x) else "0"
        return ("%" + m[2]) % x
    return _FIELD.sub(field, template)


def _value_property(vr: int, type_: str):
    if type_ == "Real":
        return property(lambda s: float(s._r[vr]), lambda s, x: s._r.__setitem__(vr, x))
    if type_ == "Integer":
        return property(lambda s: int(s._iv[vr]), lambda s, x: s._iv.__setitem__(vr, int(x)))
    if type_ == "Boolean":
        return property(lambda s: bool(s._iv[vr]),
                        lambda s, x: s._iv.__setitem__(vr, 1 if x else 0))
    return property(lambda s: "", lambda s, x: None)


class _Kernels:
    """The compiled kernels of one adapter (one per process and parameter set): ``fn``,
    ``{kernel: ctypes function}`` from the kernel library, else compiled here by numba
    (``in_process``: why the library could not be used)."""

    def __init__(self, cls, frozen_values: tuple):
        from gearfmu.fmi.native import kernel_library
        from gearfmu.fmi.native.spec import adapter_for

        spec = adapter_for(cls, frozen_values)
        self.spec = spec
        self.du_slots = tuple(spec.input_derivatives)    # ((input name, w index), ...)
        self.n_work = int(spec.n_work)
        self.messages = tuple(spec.messages) or ("internal error",)
        self.in_process = ""
        try:
            self.fn = kernel_library.load(cls, frozen_values)
        except kernel_library.Unavailable as e:
            self.in_process = str(e)
            self.fn = _numba_kernels(spec)


def _numba_kernels(spec) -> dict:
    """``{kernel: ctypes function}`` of `spec`, compiled in this process by numba."""
    from numba import cfunc

    from gearfmu.fmi.native.compile import kernel_signatures

    sigs = kernel_signatures()
    cfuncs = {name: cfunc(sigs[name], cache=False)(fn) for name, fn in spec.kernels().items()}
    _CFUNCS.append(cfuncs)                      # the ctypes functions need them alive
    return {name: c.ctypes for name, c in cfuncs.items()}


_COMPILED: dict = {}
_CFUNCS: list = []
_SAID: set = set()          # the reasons for compiling in process already logged
_LOG = logging.getLogger(__name__)


def _kernels(cls, frozen_values: tuple = ()) -> _Kernels:
    """The kernels of `cls` (loaded once per process): for the start values, or for the
    values `frozen_values` of the parameters the native build fixes (``spec.frozen``)."""
    key = (cls, frozen_values)
    k = _COMPILED.get(key)
    if k is None:
        k = _COMPILED[key] = _Kernels(cls, frozen_values)
    return k


class KernelSlave(FmuSlave):
    """An FMU whose logic is its native kernels (see the module docstring).

    Class attributes to set: ``variables`` (the table), ``native_adapter``
    (``"module:function"`` of the adapter), and what modelDescription.xml says
    (``description``, ``default_experiment``).
    """

    uses_numba = True
    native_adapter: ClassVar[str] = ""
    #: Real inputs that may vary linearly over a step (canInterpolateInputs) and Real
    #: outputs whose first derivative the ``deriv`` kernel gives (maxOutputDerivativeOrder 1)
    input_derivatives: ClassVar[tuple] = ()
    output_derivatives: ClassVar[tuple] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for vr, v in enumerate(cls.table):
            setattr(cls, v.attr, _value_property(vr, v.type))
        cls._vtype = tuple(v.type for v in cls.table)
        cls._checked = tuple(vr for vr, v in enumerate(cls.table)
                             if v.causality in ("parameter", "input"))
        cls._real_output_vrs = tuple(vr for vr, v in enumerate(cls.table)
                                     if v.causality == "output" and v.type == "Real")
        cls._dy_vrs = frozenset(cls.table.index(n) for n in cls.output_derivatives)
        cls._settable_vrs = {m: frozenset(vr for vr, v in enumerate(cls.table) if settable(v, m))
                             for m in _MODES}

    # ------------------------------------------------------------------ construction
    def __init__(self, **kwargs):
        cls = type(self)
        nv = len(cls.table)
        self._r = np.zeros(nv)
        self._iv = np.zeros(nv, np.int32)
        self._info = np.zeros(_NINFO)
        self._use(_kernels(cls))
        super().__init__(**kwargs)      # FmuSlave: the start values (into r, i), registration
        self.stop_defined = 0
        self._say_in_process()

    def _say_in_process(self) -> None:
        """Once per process and reason: the kernels were compiled here, not loaded."""
        why = self._k.in_process
        if why and why not in _SAID:
            _SAID.add(why)
            msg = (f"{type(self).__name__}: the kernels are compiled in this process (numba, "
                   f"each process again), not loaded from a compiled library: {why}")
            _LOG.info(msg)
            self.log(msg, _status("ok"))

    def _use(self, k: _Kernels) -> None:
        self._k = k
        self._w = np.zeros(k.n_work)
        self._du = {self.table.index(name): j for name, j in k.du_slots}
        self._args = _pointers(self._r, self._iv, self._w)
        self._infop = self._info.ctypes.data_as(_F64P)

    def _call(self, name: str, *times) -> int:
        """Run kernel `name` on this instance's arrays (see :func:`_run`)."""
        return _run(self._k, name, self._args, self._infop, times)

    # ------------------------------------------------------------------ messages
    def _kernel_message(self) -> str:
        mid = int(self._info[0])
        if not 0 <= mid < len(self._k.messages):
            return f"kernel message {mid}"
        return format_template(self._k.messages[mid], self._info[1:])

    def _problem(self, vr: int, value) -> str:
        """Why `value` is invalid for variable `vr` ("" if valid): the C layer's problem_of."""
        v = self.table[vr]
        if v.type == "Real":
            x = float(value)
            ok = math.isfinite(x)
        elif v.type == "Integer":
            x = int(value)
            ok = True
        else:
            return ""
        if ok and v.min is not None:
            ok = x > v.min if v.min_open else x >= v.min
        if ok and v.max is not None:
            ok = x < v.max if v.max_open else x <= v.max
        if ok:
            return ""
        unit = v.unit if v.type == "Real" and v.unit and v.unit != "1" else ""
        shown = repr(x) + (f" {unit}" if unit else "") if v.type == "Real" else str(x)
        return f"{v.causality} '{v.name}' = {shown} is invalid; valid range: {v.valid_range}"

    def _nonfinite_outputs(self) -> dict:
        bad = {}
        for vr in self._real_output_vrs:
            x = float(self._r[vr])
            if not math.isfinite(x):
                bad[self.table[vr].name] = x
        return bad

    # ------------------------------------------------------------------ FMI state machine
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        if self.mode is not Mode.INSTANTIATED:
            self.log_error(f"fmi2SetupExperiment is not allowed in {self.mode.value}")
            return
        if not math.isfinite(start_time):
            self.log_error(f"fmi2SetupExperiment: startTime = {start_time:g} is not finite")
            return
        self.start_time = self.time = float(start_time)
        self.stop_defined = 0 if stop_time is None else 1
        self.stop_time = 0.0 if stop_time is None else float(stop_time)
        self.tolerance = tolerance

    def enter_initialization_mode(self):
        entering = self.mode is Mode.INSTANTIATED
        super().enter_initialization_mode()          # the mode check and change
        if entering:
            self._call("enter")

    def exit_initialization_mode(self):
        model = type(self).__name__
        if self.mode is not Mode.INITIALIZATION:
            self.log_error(f"fmi2ExitInitializationMode is not allowed in {self.mode.value}")
            return
        problems = [p for p in (self._problem(vr, self._value(vr)) for vr in self._checked) if p]
        for p in problems:
            self.log_error(f"{model}: {p}")
        if problems:
            self.mode = Mode.ERROR
            return
        try:
            self._compile_for_parameters()
        except ParameterError as e:      # values the definition cannot build kernels for
            self.mode = Mode.ERROR
            self.log_error(f"{model}: {e}")
            return
        self._info[:] = 0.0
        st = self._call("init", float(self.start_time))
        if st == _OK:
            st = self._call("calc")
        if st != _OK:
            self.mode = Mode.ERROR
            self.log_error(f"{model}: internal error in the initialisation kernel"
                           if st == _INTERNAL else f"{model}: {self._kernel_message()}")
            return
        bad = self._nonfinite_outputs()
        if bad:
            self.mode = Mode.ERROR
            self.log_error(f"{model}: initialisation gave non-finite outputs {bad}")
            return
        self.mode = Mode.STEP

    def _compile_for_parameters(self) -> None:
        """Kernels for the values of the parameters the native build fixes (FlexibleTrain:
        its shafts are reduced for them); the start values' kernels if they are those."""
        k = self._kernels_for(self._r, self._iv)
        if k is not self._k:
            self._use(k)
            self._say_in_process()

    def _kernels_for(self, r, iv, compile: bool = True) -> _Kernels | None:
        """The kernels for the values in `r`, `iv` of the parameters the native build fixes;
        with ``compile=False`` None unless they are compiled in this process already."""
        frozen = self._k.spec.frozen
        if not frozen:
            return self._k
        values = tuple(self._frozen_values(r, iv))
        if all(val == self.table[n].start for n, val in values):
            return _kernels(type(self))
        if not compile and (type(self), values) not in _COMPILED:
            return None
        return _kernels(type(self), values)

    def _frozen_values(self, r, iv):
        for name in self._k.spec.frozen:
            vr = self.table.index(name)
            t = self._vtype[vr]
            yield name, (float(r[vr]) if t == "Real" else
                         int(iv[vr]) if t == "Integer" else bool(iv[vr]))

    def _value(self, vr: int):
        t = self._vtype[vr]
        if t == "Real":
            return float(self._r[vr])
        if t == "Integer":
            return int(self._iv[vr])
        return bool(self._iv[vr])

    def do_step(self, current_time: float, step_size: float) -> bool:
        t, h = float(current_time), float(step_size)
        model = type(self).__name__
        if self._step_refused(t, h):
            return True
        if not t + h > t:
            self.log_error(f"fmi2DoStep: step size {h!r} s is below the resolution of the "
                           f"time t = {t!r} s")
            return True
        saved = (self._r.copy(), self._iv.copy(), self._w.copy())
        self._info[:] = 0.0
        st = self._call("step", t, h)
        if st == _OK:
            for vr, j in self._du.items():   # the inputs at t + h (slot 0: unchanged)
                if self._w[j] != 0.0:
                    self._r[vr] += self._w[j] * h
            st = self._call("calc")
        if st != _OK:
            self._restore_values(saved)
            msg = self._kernel_message()
            if st == _DISCARD:
                self.log(f"{model}: step t = {t!r} s, h = {h!r} s discarded, state kept at "
                         f"t = {t!r} s: {msg}", _status("discard"))
                return False
            self.mode = Mode.ERROR
            self.log_error(f"{model}: internal error in the step kernel at t = {t!r} s"
                           if st == _INTERNAL else f"{model}: step at t = {t!r} s failed: {msg}")
            return True
        bad = self._nonfinite_outputs()
        if bad:
            self._restore_values(saved)
            self.log(f"{model}: step t = {t!r} s, h = {h!r} s discarded: non-finite outputs "
                     f"{bad}", _status("discard"))
            return False
        for j in self._du.values():
            self._w[j] = 0.0
        self.time = t + h
        return True

    def _restore_values(self, saved) -> None:
        r, iv, w = saved
        self._r[:] = r
        self._iv[:] = iv
        self._w[:] = w

    def terminate(self):
        self.mode = Mode.TERMINATED

    # ------------------------------------------------------------------ get / set
    def _get(self, type_: str, vrs, convert, fallback):
        out = []
        for vr in vrs:
            if vr >= len(self._vtype) or self._vtype[vr] != type_:
                self.log_error(f"fmi2Get{type_}: no {type_} variable with value reference {vr}")
                out.append(fallback)
            else:
                out.append(convert(self._r[vr] if type_ == "Real" else self._iv[vr]))
        return out

    def get_real(self, vrs):
        if any(_tagged(vr) for vr in vrs):
            return self.get_real_output_derivatives(*_untag(vrs))
        if self._call("calc") == _INTERNAL:
            self.log_error("fmi2GetReal: internal error in the output kernel")
        return self._get("Real", vrs, float, math.nan)

    def set_real(self, vrs, values):
        if any(_tagged(vr) for vr in vrs):
            self.set_real_input_derivatives(*_untag(vrs), values)
        else:
            self._set("Real", vrs, values)

    def set_real_input_derivatives(self, vrs, orders, values) -> None:
        """fmi2SetRealInputDerivatives (the C layer's checks and messages, all or nothing)."""
        fn = "fmi2SetRealInputDerivatives refused"
        problems = []
        for vr, order, x in zip(vrs, orders, values):
            if vr not in self._du:
                problems.append(f"{fn}: no Real input with value reference {vr} that "
                                f"interpolates (canInterpolateInputs)")
            elif self.mode is not Mode.STEP:
                problems.append(f"{fn}: input derivatives can only be set in step mode, not "
                                f"in {self.mode.value}")
            elif order != 1:
                problems.append(f"{fn}: order {order} of input '{self.table[vr].name}': only "
                                f"first derivatives (order 1)")
            elif not math.isfinite(x):
                problems.append(f"{fn}: derivative of input '{self.table[vr].name}' = "
                                f"{float(x)!r} is not finite")
        for p in problems:
            self.log_error(p)
        if not problems:
            for vr, x in zip(vrs, values):
                self._w[self._du[vr]] = float(x)

    def get_real_output_derivatives(self, vrs, orders) -> list:
        """fmi2GetRealOutputDerivatives: the ``deriv`` kernel's values (NaN on an error)."""
        fn = "fmi2GetRealOutputDerivatives"
        bad = [math.nan] * len(vrs)
        if self.mode is not Mode.STEP:
            self.log_error(f"{fn} is not allowed in {self.mode.value}")
            return bad
        for vr, order in zip(vrs, orders):
            if vr not in self._dy_vrs:
                self.log_error(f"{fn}: no Real output with value reference {vr} that gives "
                               f"derivatives")
                return bad
            if order != 1:
                self.log_error(f"{fn}: order {order} of output '{self.table[vr].name}': "
                               f"maxOutputDerivativeOrder is 1")
                return bad
        d = np.zeros(len(self._vtype))
        self._info[:] = 0.0
        st = self._call("calc")
        if st == _OK:
            st = _run(self._k, "deriv", self._args[:3] + (d.ctypes.data_as(_F64P),),
                      self._infop)
        if st != _OK:
            msg = "internal error in the kernel" if st == _INTERNAL else self._kernel_message()
            self.log_error(f"{fn}: {type(self).__name__}: {msg}")
            return bad
        return [float(d[vr]) for vr in vrs]

    def get_string(self, vrs):
        for vr in vrs:
            self.log_error(f"fmi2GetString: no String variable with value reference {vr}")
        return ["" for _ in vrs]

    def _set(self, type_: str, vrs, values):
        problems, updates = [], []
        allowed = self._settable_vrs[self.mode]
        for vr, value in zip(vrs, values):
            if vr >= len(self._vtype) or self._vtype[vr] != type_:
                problems.append(f"no {type_} variable with value reference {vr}")
                continue
            if vr not in allowed:
                problems.append(self._why_not_settable(self.table[vr]))
                continue
            if type_ == "Real":
                value = float(value)
            else:
                value = int(bool(value)) if type_ == "Boolean" else int(value)
            if self.mode is Mode.STEP:
                p = self._problem(vr, value)
                if p:
                    problems.append(p)
                    continue
            updates.append((vr, value))
        if problems:
            for p in problems:                      # all or nothing, as the C layer
                self.log_error(f"fmi2Set{type_} refused: {p}")
            return
        for vr, value in updates:
            (self._r if type_ == "Real" else self._iv)[vr] = value

    def set_string(self, vrs, values):
        for vr in vrs:
            self.log_error(f"fmi2SetString refused: no String variable with value reference {vr}")

    # ------------------------------------------------------------------ FMU state
    def _kernel_state(self) -> kernel_state.KernelState:
        return kernel_state.KernelState(
            self.time, self.start_time, float(self.stop_time or 0.0), _MODES.index(self.mode),
            int(self.stop_defined), self._r, self._iv, self._w)

    def _get_fmu_state(self) -> bytes:
        return kernel_state.pack(self.model_guid, self._kernel_state())

    def _set_fmu_state(self, state) -> None:
        """Validate the state (the C layer's fmi2SetFMUstate: header, FMI state and times,
        every value as fmi2Set* checks it, the work array through the ``restore`` kernel
        and the outputs) on scratch arrays; the instance takes it only if all passed."""
        why, s, k = self._validate(bytes(state))
        if why:
            self.log_error(f"fmi2SetFMUstate: {why}")
            return
        if k is not self._k:
            self._use(k)
        self.time, self.start_time, self.stop_time = s.time, s.start_time, s.stop_time
        self.mode, self.stop_defined = _MODES[s.mode], s.stop_defined
        self._r[:] = s.r
        self._iv[:] = s.i
        self._w[:] = s.w

    def _validate(self, data: bytes):
        """(why, state, kernels): why = "" when `data` can be restored."""
        nw = self._k.n_work
        if self._k.spec.frozen and len(data) >= kernel_state.HEADER_SIZE:
            nw = int.from_bytes(data[76:80], "little")   # checked against its kernels below
        why = kernel_state.problem(data, self.model_guid, type(self).__name__,
                                   len(self._vtype), nw)
        if why:
            return why, None, None
        s = kernel_state.unpack(data)
        # the values first: kernels are looked up for checked values only (a forged
        # out-of-range value of a parameter the kernels are compiled for raised in the
        # compilation, an fmi2Fatal that killed the instance)
        why = _check_times(s) or self._check_values(s)
        if why:
            return why, None, None
        if s.mode in (0, 1):
            # nothing derived yet (the work array is 0): the instance keeps its kernels;
            # fmi2ExitInitializationMode chooses them for the values it then has
            s.w = np.zeros(self._k.n_work)
            return "", s, self._k
        # fmi2SetFMUstate never compiles (minutes, and any forged value would add a kernel
        # set): kernels for other values of the fixed parameters must exist in this process
        k = self._kernels_for(s.r, s.i, compile=False)
        if k is None:
            return self._not_compiled(s), None, None
        if k.n_work != nw:
            return (f"inconsistent sizes in the header ({len(self._vtype)} variables, {nw} "
                    f"work values, {len(data) - kernel_state.HEADER_SIZE} bytes)"), None, None
        return self._restore_work(s, k), s, k

    def _not_compiled(self, s) -> str:
        name, x = next((n, x) for n, x in self._frozen_values(s.r, s.i)
                       if x != self.table[n].start)
        return (f"parameter '{name}' = {x!r} differs from its start value "
                f"{self.table[name].start!r}, and no kernels for the state's values of the "
                f"parameters compiled into them ({', '.join(self._k.spec.frozen[:3])}, ...) "
                f"exist in this process: fmi2SetFMUstate does not compile; initialise an "
                f"instance with these values first (fmi2ExitInitializationMode compiles them)")

    def _check_values(self, s) -> str:
        """Every variable as fmi2Set* checks it (the C layer's check_values)."""
        initialised = s.mode in (2, 3)
        for vr, t in enumerate(self._vtype):
            if t == "Boolean" and s.i[vr] not in (0, 1):
                v = self.table[vr]
                return (f"{v.causality} '{v.name}' = {int(s.i[vr])} is invalid; valid range: "
                        f"0 (false) or 1 (true)")
            if initialised and t in ("Real", "Integer"):
                p = self._problem(vr, s.r[vr] if t == "Real" else s.i[vr])
                if p:
                    return p
        return ""

    def _restore_work(self, s, k: _Kernels) -> str:
        """The work array after initialisation: the ``restore`` kernel checks it and
        recomputes what derives from the parameters; then the outputs (calc)."""
        for name, j in k.du_slots:          # the input derivatives set since the last step
            if not math.isfinite(s.w[j]):
                return (f"derivative of input '{name}' = {float(s.w[j])!r} is invalid; valid "
                        f"range: finite")
        info = np.zeros(_NINFO)
        info[1:4] = s.time, s.start_time, s.stop_time if s.stop_defined else math.inf
        args, infop = _pointers(s.r, s.i, s.w), info.ctypes.data_as(_F64P)
        st = _run(k, "restore", args, infop)
        if st == _OK:
            st = _run(k, "calc", args, infop)
        if st == _INTERNAL:
            return "internal error in the restore kernel"
        if st != _OK:
            mid = int(info[0])
            if not 0 <= mid < len(k.messages):
                return f"kernel message {mid}"
            return format_template(k.messages[mid], info[1:])
        bad = {self.table[vr].name: float(s.r[vr]) for vr in self._real_output_vrs
               if not math.isfinite(s.r[vr])}
        return f"non-finite outputs {bad}" if bad else ""

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        # the C shim checked the frame and the GUID; the sizes are checked at fmi2SetFMUstate
        return bytes(data)


def _run(k: _Kernels, name: str, args, infop, times=()) -> int:
    """Run kernel `name` of `k` on the pointers `args` (r, i, w) and `infop`: its status, or
    _INTERNAL if it raised (numba's cfunc wrapper reports the exception through
    sys.unraisablehook, as the binary's runtime.c sets a flag)."""
    fn = k.fn.get(name)
    if fn is None:
        return _OK
    raised = []
    hook, sys.unraisablehook = sys.unraisablehook, raised.append
    try:
        st = int(fn(*args, *times, infop))
    finally:
        sys.unraisablehook = hook
    return _INTERNAL if raised else st


def _tagged(vr: int) -> bool:
    return bool(int(vr) & DERIV_TAG) or int(vr) < 0


def _untag(vrs):
    """(value references, orders) of the shim's tagged value references."""
    vs = [int(vr) % (1 << 32) for vr in vrs]
    return [v & 0xFFFFFF for v in vs], [(v >> 24) & 0x7F for v in vs]


def _pointers(r, iv, w):
    return (r.ctypes.data_as(_F64P), iv.ctypes.data_as(_I32P), w.ctypes.data_as(_F64P))


def _check_times(s: kernel_state.KernelState) -> str:
    """The FMI state of a state being restored (the C layer's check_times)."""
    if not 0 <= s.mode <= 3:
        return (f"mode = {s.mode} is invalid; valid range: 0 (instantiated), 1 "
                f"(initialization mode), 2 (step mode), 3 (terminated)"
                + (": a state taken in the error state cannot be restored" if s.mode == 4 else ""))
    if s.stop_defined not in (0, 1):
        return f"stop_defined = {s.stop_defined} is invalid; valid range: 0 or 1"
    if not math.isfinite(s.start_time):
        return f"start_time = {s.start_time!r} s is invalid; valid range: finite"
    if s.stop_defined and not (s.stop_time >= s.start_time and math.isfinite(s.stop_time)):
        return (f"stop_time = {s.stop_time!r} s is invalid; valid range: finite, >= "
                f"start_time = {s.start_time!r} s")
    slack = lambda x: 1e-9 * max(1.0, abs(x))           # noqa: E731 (fmi2DoStep's slack)
    if not (math.isfinite(s.time) and s.time >= s.start_time - slack(s.start_time) and
            (not s.stop_defined or s.time <= s.stop_time + slack(s.stop_time))):
        return (f"time = {s.time!r} s is invalid; valid range: start_time = {s.start_time!r} s"
                f" <= time" + (f" <= stop_time = {s.stop_time!r} s" if s.stop_defined else ""))
    return ""


def _status(name: str):
    from pythonfmu.enums import Fmi2Status
    return getattr(Fmi2Status, name)
