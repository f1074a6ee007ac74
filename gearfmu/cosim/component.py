"""One FMU instance inside a co-simulated system: an adapter over :class:`fmpy.fmi2.FMU2Slave`
(FMI 2.0) or :class:`fmpy.fmi3.FMU3Slave` (FMI 3.0: the same calls by their FMI 3.0 names;
``fmi3EnterInitializationMode`` takes the experiment that FMI 2.0 sets with
``fmi2SetupExperiment``).

It owns the instance, captures the FMU's log messages (logger callback with fmpy's native
proxy that formats the variadic message), turns every failing FMI call into an
:class:`~gearfmu.cosim.errors.FMUError` naming the instance, the function, the status, the
time and the last log messages, and does the batched value exchange the master asks for.

Batched exchange: per FMU and per FMI type there is one ``fmi2Get<T>`` and one
``fmi2Set<T>`` call per macro step. The value buffers are ctypes arrays that *alias* slices
of the master's numpy signal vectors (``ctypes.Array.from_buffer``), so ``fmi2GetReal``
writes straight into the vector the connections read from, with no Python lists in between.
"""
from __future__ import annotations

import ctypes
import itertools
import logging
import operator
import os
import threading
import time as _time
import weakref
from collections import deque
from ctypes import byref

import numpy as np
from fmpy.fmi1 import FMICallException

from gearfmu.cosim.errors import STATUS_NAMES, ConfigurationError, FMUError
from gearfmu.cosim.model import FMUInfo

__all__ = ["Component", "LogMessage"]

_log = logging.getLogger("gearfmu.cosim.fmu")
_LEVEL = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.INFO, 3: logging.ERROR,
          4: logging.ERROR, 5: logging.INFO}
#: the FMI 2.0 status categories (section 2.1.5) -> the level they call for
_CATEGORY_LEVEL = {"logStatusWarning": logging.WARNING, "logStatusDiscard": logging.INFO,
                   "logStatusError": logging.ERROR, "logStatusFatal": logging.ERROR,
                   "logStatusPending": logging.INFO}
#: the category each status logs under by default (shown only when an FMU uses another)
_DEFAULT_CATEGORY = {1: "logStatusWarning", 2: "logStatusDiscard", 3: "logStatusError",
                     4: "logStatusFatal", 5: "logStatusPending"}


def log_level(status: int, category: str) -> int:
    """The Python logging level of an FMU message: the more severe of its status's and its
    category's. An FMU may log an error under the category ``logStatusError`` with status
    fmi2OK (the status is the function's, the message may describe a failure it recovered
    from); by the status alone it went to DEBUG, out of sight at the default level."""
    return max(_LEVEL.get(int(status), logging.INFO), _CATEGORY_LEVEL.get(category, logging.DEBUG))


def _label(status: int, category: str) -> str:
    """``OK``, or ``OK, logStatusError`` when the category is not the status's own."""
    s = STATUS_NAMES.get(int(status), str(status))
    return s if not category or category in ("logAll", _DEFAULT_CATEGORY.get(int(status))) \
        else f"{s}, {category}"

#: FMI type -> (ctypes element type, numpy dtype, getter name, setter name)
_CTYPES = {
    "Real": (ctypes.c_double, np.float64, "fmi2GetReal", "fmi2SetReal"),
    "Integer": (ctypes.c_int, np.int32, "fmi2GetInteger", "fmi2SetInteger"),
    "Boolean": (ctypes.c_int, np.int32, "fmi2GetBoolean", "fmi2SetBoolean"),
}
#: FMI 3.0: the C type of the values, the getter, the setter (which take nValues too)
_CTYPES3 = {
    "Real": (ctypes.c_double, "fmi3GetFloat64", "fmi3SetFloat64"),
    "Integer": (ctypes.c_int32, "fmi3GetInt32", "fmi3SetInt32"),
    "Boolean": (ctypes.c_bool, "fmi3GetBoolean", "fmi3SetBoolean"),
}


# fmpy's logger proxy (fmpy.logging.addLoggerProxy) keeps ONE global Python logger: the one
# of the callbacks it was given last. With a logger per instance every FMU's messages went to
# the instance created last. So there is one logger for the process, and each instance gets
# its own logger context: the componentEnvironment of its callbacks is a key of _CONTEXTS.
_CONTEXTS: "weakref.WeakValueDictionary[int, Component]" = weakref.WeakValueDictionary()
_KEYS = itertools.count(1)
_CONTEXT_LOCK = threading.Lock()


def _dispatch(env, instance, status, category, message):
    try:
        comp = _CONTEXTS.get(int(env or 0))
        if comp is not None:
            comp._logger(env, instance, status, category, message)
        else:  # a message of an instance already collected: keep it in the Python log
            text = message.decode("utf-8", "replace") if message else ""
            name = instance.decode("utf-8", "replace") if instance else "?"
            cat = category.decode("utf-8", "replace") if category else ""
            _log.log(log_level(status, cat), "%s [%s] %s", name, _label(status, cat), text)
    except Exception:  # noqa: BLE001 - never raise into C
        pass


_DISPATCH = None  # the ctypes callback, made on first use and kept for the process


def _dispatcher():
    global _DISPATCH
    if _DISPATCH is None:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE
        _DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)
    return _DISPATCH


def exchange_type(var) -> str:
    """The exchange channel of a variable: Enumeration travels as Integer."""
    return "Integer" if var.type == "Enumeration" else var.type


def _c_function(fmu, name: str):
    """The ctypes function behind fmpy's ``fmu.<name>`` (argument and result types set by
    fmpy), called directly on the hot path: it returns the fmi2Status instead of raising,
    and skips fmpy's per-call Python wrapper (about 0.4 us a call). Falls back to fmpy's
    method (which raises :class:`FMICallException`) if fmpy keeps its functions elsewhere."""
    fn = getattr(fmu, "_functions", {}).get(name)
    return fn if fn is not None and getattr(fn, "restype", None) is ctypes.c_int \
        else getattr(fmu, name)


class LogMessage(tuple):
    """``(status, category, message)`` as logged by the FMU."""

    __slots__ = ()

    def __new__(cls, status: int, category: str, message: str):
        return super().__new__(cls, (status, category, message))

    status = property(lambda self: self[0])
    category = property(lambda self: self[1])
    message = property(lambda self: self[2])

    def __str__(self):
        return f"[{_label(self[0], self[1])}] {self[2]}"


class Component:
    """A named FMU instance of the system.

    Parameters
    ----------
    name : str
        Instance name, unique in the system (no ``.``).
    info : FMUInfo
        The FMU's static description.
    parameters : mapping
        Variable name -> value, set after ``fmi2SetupExperiment`` and before
        ``fmi2EnterInitializationMode``; checked and converted to the variable's type here.
    log_size : int
        How many log messages to keep.

    Attributes
    ----------
    log : collections.deque of LogMessage
        The most recent log messages of this instance.
    do_step_time, exchange_time : float
        Wall time [s] spent in ``doStep`` and in get/set calls.
    do_step_calls : int
    """

    def __init__(self, name: str, info: FMUInfo, parameters=None, *, log_size: int = 200):
        self.name = name
        self.info = info
        self.log: deque[LogMessage] = deque(maxlen=log_size)
        # messages received so far (the deque keeps only the last ones), in C memory so that
        # the compiled loop (gearfmu.cosim.fastloop) marks where a doStep's messages start
        self._n_log = ctypes.c_int64(0)
        self._mark = 0      # n_log before the last doStep / checked call
        self.fmu = None
        self.instantiated = False
        self.initialized = False
        self.fatal = False
        self.do_step_time = 0.0
        self.exchange_time = 0.0
        self.do_step_calls = 0
        self._callbacks = None
        self.parameters = {}
        for pname, value in (parameters or {}).items():
            where = f"parameter {name}.{pname}"
            var = info.variable(pname, where)
            if not info.is_settable(var):
                raise ConfigurationError(
                    where, f"cannot be set (causality {var.causality!r}, variability "
                    f"{var.variability!r}, initial {var.initial!r}); settable are parameters, "
                    "inputs and variables with initial='exact' or 'approx'", "causality")
            self.parameters[pname] = info.coerce(var, value, where)
        self._reads_full = []  # (getter, name, vr array, n, value array)
        self._reads_min = []   # the same for the coupling outputs only
        # [setter, name, vr array, n, value array, picker, vector, values sent last, slots]
        self._writes = []
        self._sent = False

    @property
    def n_log(self) -> int:
        return self._n_log.value

    @n_log.setter
    def n_log(self, value: int) -> None:
        self._n_log.value = value

    # ------------------------------------------------------------------ helpers
    def recent_log(self, n: int = 5) -> list[str]:
        """The log messages of the last checked call (doStep etc.), or else the last `n`."""
        new = min(self.n_log - self._mark, len(self.log))
        msgs = list(self.log)[-new:] if new > 0 else list(self.log)[-n:]
        return [str(m) for m in msgs]

    def error(self, function: str, status, t, detail: str = "") -> FMUError:
        """An :class:`FMUError` for this instance (not raised)."""
        return FMUError(self.name, function, status, t, self.recent_log(), detail)

    def _logger(self, env, instance, status, category, message):
        try:
            text = message.decode("utf-8", "replace") if message else ""
            cat = category.decode("utf-8", "replace") if category else ""
            self.log.append(LogMessage(int(status), cat, text))
            self.n_log += 1
            _log.log(log_level(status, cat), "%s [%s] %s", self.name, _label(status, cat), text)
        except Exception:  # noqa: BLE001 - never raise into C
            pass

    # ------------------------------------------------------------------ lifecycle
    def instantiate(self, unzip_dir: str, *, t0: float, stop: float | None,
                    tolerance: float | None, logging_on: bool) -> None:
        """Load the library, instantiate, ``setupExperiment`` and apply the parameters (FMI
        3.0: the experiment is kept for ``fmi3EnterInitializationMode``)."""
        if self.info.fmi_version == 3:
            return self._instantiate3(unzip_dir, t0, stop, tolerance, logging_on)
        from fmpy import calloc, free
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                               fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions)

        self._load(FMU2Slave, unzip_dir, t0)
        cb = fmi2CallbackFunctions()
        with _CONTEXT_LOCK:
            self._context = next(_KEYS)
            _CONTEXTS[self._context] = self
        cb.logger = _dispatcher()
        cb.componentEnvironment = self._context
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(cb))
        except Exception:  # noqa: BLE001 - unformatted messages are still messages
            pass
        self._callbacks = cb  # keep alive as long as the instance
        self._do_step_fn = _c_function(self.fmu, "fmi2DoStep")
        self._instantiate_loaded("fmi2Instantiate", t0, callbacks=cb, loggingOn=logging_on)
        self.call("fmi2SetupExperiment", t0, self.fmu.setupExperiment,
                  tolerance=tolerance, startTime=t0, stopTime=stop)
        self.set_values(self.parameters, t0)

    def _instantiate3(self, unzip_dir, t0, stop, tolerance, logging_on) -> None:
        from fmpy.fmi3 import FMU3Slave

        self._load(FMU3Slave, unzip_dir, t0)
        self._experiment = dict(tolerance=tolerance, startTime=t0, stopTime=stop)
        # fmi3DoStep's outputs (eventHandlingNeeded, terminateSimulation, earlyReturn,
        # lastSuccessfulTime), by reference, kept for the instance's life
        self._step_out = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
        refs = tuple(byref(x) for x in self._step_out)
        fn = _c_function(self.fmu, "fmi3DoStep")
        self._do_step_fn = lambda comp, t, h, no_set: fn(comp, t, h, no_set, *refs)
        self._instantiate_loaded("fmi3InstantiateCoSimulation", t0, loggingOn=logging_on,
                                 logMessage=self._logger3)
        self.set_values(self.parameters, t0)

    def _load(self, slave_class, unzip_dir: str, t0) -> None:
        """Load the FMU's library as ``slave_class`` (fmpy's FMU2Slave or FMU3Slave)."""
        info = self.info
        try:
            self.fmu = slave_class(guid=info.guid, unzipDirectory=os.path.abspath(unzip_dir),
                                   modelIdentifier=info.model_identifier, instanceName=self.name)
        except Exception as e:  # noqa: BLE001 - fmpy raises bare Exception
            raise self.error("load library", None, t0, str(e)) from e

    def _instantiate_loaded(self, function: str, t0, **kwargs) -> None:
        """fmpy's ``instantiate(**kwargs)`` of the loaded library; on failure the library is
        freed and ``function`` (the FMI function's name) reported."""
        try:
            self.fmu.instantiate(**kwargs)
        except Exception as e:  # noqa: BLE001
            self.fmu.freeLibrary()
            self.fmu = None
            raise self.error(function, None, t0, str(e)) from e
        self.instantiated = True

    def _logger3(self, env, status, category, message):
        self._logger(env, None, status, category, message)

    @property
    def _fmi(self) -> str:
        """The prefix of the FMU's functions, ``fmi2`` or ``fmi3`` (for messages)."""
        return "fmi3" if self.info.fmi_version == 3 else "fmi2"

    def call(self, function: str, t, fn, *args, **kwargs):
        """Call ``fn(*args, **kwargs)``; an FMI failure becomes an :class:`FMUError`."""
        self._mark = self.n_log
        try:
            return fn(*args, **kwargs)
        except FMICallException as e:
            if e.status == 4:
                self.fatal = True
            raise self.error(function, e.status, t) from None
        except Exception as e:  # noqa: BLE001 - e.g. a ctypes error
            raise self.error(function, None, t, f"{type(e).__name__}: {e}") from e

    def _accessors(self, verb: str) -> dict:
        """FMI type -> (the fmpy method, the FMI function's name) that gets (``verb = "get"``)
        or sets (``"set"``) values of that type, for the FMU's FMI version."""
        if self.info.fmi_version == 3:
            names = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean",
                     "String": "String"}
        else:
            names = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
                     "Boolean": "Boolean", "String": "String"}
        return {t: (getattr(self.fmu, verb + c), f"{self._fmi}{verb.title()}{c}")
                for t, c in names.items()}

    def set_values(self, values: dict, t) -> None:
        """Set typed values by variable name (not batched: parameters, rare updates)."""
        self._sent = False
        by_type: dict[str, tuple[list, list]] = {}
        for pname, value in values.items():
            var = self.info.variables[pname]
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.valueReference)
            vals.append(value)
        setters = self._accessors("set")
        for t_name, (vrs, vals) in by_type.items():
            fn, fname = setters[t_name]
            self.call(fname, t, fn, vrs, vals)

    def get_values(self, names, t) -> list:
        """Read variables by name (not batched), Python values in the given order."""
        getters = self._accessors("get")
        out = []
        for n in names:
            var = self.info.variables[n]
            fn, fname = getters[var.type]
            v = self.call(fname, t, fn, [var.valueReference])[0]
            if var.type == "Boolean":
                v = bool(v)
            elif var.type == "String" and isinstance(v, bytes):
                v = v.decode("utf-8", "replace")
            out.append(v)
        return out

    def enter_initialization_mode(self, t) -> None:
        if self.info.fmi_version == 3:
            self.call("fmi3EnterInitializationMode", t, self.fmu.enterInitializationMode,
                      **self._experiment)
        else:
            self.call("fmi2EnterInitializationMode", t, self.fmu.enterInitializationMode)

    def exit_initialization_mode(self, t) -> None:
        self.call(f"{self._fmi}ExitInitializationMode", t, self.fmu.exitInitializationMode)
        self.initialized = True

    def close(self) -> None:
        """Terminate (if initialised and not fatal) and free the instance; never raises."""
        if self.fmu is None:
            return
        if self.initialized and not self.fatal:
            try:
                self.fmu.terminate()
            except Exception:  # noqa: BLE001 - closing regardless
                pass
        if self.instantiated and not self.fatal:
            try:
                self.fmu.freeInstance()  # also unloads the library
            except Exception:  # noqa: BLE001
                pass
        self.fmu = None
        self.instantiated = self.initialized = False

    # ------------------------------------------------------------------ state
    def get_state(self, t):
        """A new FMU state handle (``fmi2GetFMUstate``, ``fmi3GetFMUState``)."""
        if self.info.fmi_version == 3:
            return self.call("fmi3GetFMUState", t, self.fmu.getFMUState)
        return self.call("fmi2GetFMUstate", t, self.fmu.getFMUstate)

    def set_state(self, state, t) -> None:
        self._sent = False  # the restored state brings its own input values
        if self.info.fmi_version == 3:
            self.call("fmi3SetFMUState", t, self.fmu.setFMUState, state)
        else:
            self.call("fmi2SetFMUstate", t, self.fmu.setFMUstate, state)

    def free_state(self, state) -> None:
        if self.fmu is not None and not self.fatal:
            try:
                (self.fmu.freeFMUState if self.info.fmi_version == 3
                 else self.fmu.freeFMUstate)(state)
            except Exception:  # noqa: BLE001 - freeing is best effort
                pass

    def serialize_state(self, state, t) -> bytes:
        if self.info.fmi_version == 3:
            return self.call("fmi3SerializeFMUState", t, self.fmu.serializeFMUState, state)
        return self.call("fmi2SerializeFMUstate", t, self.fmu.serializeFMUstate, state)

    def deserialize_state(self, data: bytes, t):
        if self.info.fmi_version == 3:
            return self.call("fmi3DeserializeFMUState", t, self.fmu.deserializeFMUState, data)
        return self.call("fmi2DeSerializeFMUstate", t, self.fmu.deSerializeFMUstate, data)

    # ------------------------------------------------------------------ batched exchange
    def plan(self, reads: dict, writes: dict, vectors: dict) -> None:
        """Prepare the batched calls.

        Parameters
        ----------
        reads : dict
            FMI type -> (list of value references, offset into ``vectors[type]``, number
            of leading entries needed for the coupling): one ``fmi2Get<T>`` writes the
            values into the contiguous slice at that offset. The trailing entries (variables
            only recorders need) are read only when ``read(t, full=True)``.
        writes : dict
            FMI type -> (list of value references, numpy index array into
            ``vectors[type]``): the inputs one ``fmi2Set<T>`` call sets from those slots.
        vectors : dict
            FMI type -> the master's numpy signal vector.
        """
        f = self.fmu
        if self.info.fmi_version == 3:
            return self._plan3(reads, writes, vectors)
        self._reads_full, self._reads_min = [], []
        for t_name, (vrs, offset, n_min) in reads.items():
            n = len(vrs)
            if n == 0:
                continue
            ct, _, getter, _ = _CTYPES[t_name]
            vec = vectors[t_name]
            buf = (ct * n).from_buffer(vec[offset:offset + n])
            full = (_c_function(f, getter), getter, (ctypes.c_uint * n)(*vrs), n, buf)
            self._reads_full.append(full)
            if n_min == n:
                self._reads_min.append(full)
            elif n_min > 0:
                self._reads_min.append((_c_function(f, getter), getter,
                                        (ctypes.c_uint * n_min)(*vrs[:n_min]), n_min,
                                        (ct * n_min).from_buffer(vec[offset:offset + n_min])))
        self._writes = []
        for t_name, (vrs, src) in writes.items():
            n = len(vrs)
            if n == 0:
                continue
            ct, dt, _, setter = _CTYPES[t_name]
            buf = (ct * n)()
            src = [int(i) for i in src]
            pick = operator.itemgetter(*src) if n > 1 else (lambda v, i=src[0]: (v[i],))
            self._writes.append([_c_function(f, setter), setter, (ctypes.c_uint * n)(*vrs), n,
                                 buf, pick, vectors[t_name], None, np.array(src, np.int64)])
        self._sent = False  # whether the last values sent are known (see write)

    def _plan3(self, reads: dict, writes: dict, vectors: dict) -> None:
        """:meth:`plan` for an FMI 3.0 FMU: its getters and setters take nValues, and its
        Boolean is one byte (read into a buffer of its own, then copied to the vector)."""
        f = self.fmu

        def getter(t_name, vrs, vec, offset):
            n = len(vrs)
            ct, name, _ = _CTYPES3[t_name]
            fn = _c_function(f, name)
            vr = (ctypes.c_uint * n)(*vrs)
            if t_name != "Boolean":
                buf = (ct * n).from_buffer(vec[offset:offset + n])
                return (lambda c, vr_, n_, buf_: fn(c, vr_, n_, buf_, n_)), name, vr, n, buf
            buf = (ct * n)()
            view = vec[offset:offset + n]

            def get_boolean(c, vr_, n_, buf_):
                status = fn(c, vr_, n_, buf_, n_)
                view[:] = np.frombuffer(buf_, dtype=np.bool_)
                return status
            return get_boolean, name, vr, n, buf

        self._reads_full, self._reads_min = [], []
        for t_name, (vrs, offset, n_min) in reads.items():
            if not vrs:
                continue
            vec = vectors[t_name]
            full = getter(t_name, vrs, vec, offset)
            self._reads_full.append(full)
            if n_min == len(vrs):
                self._reads_min.append(full)
            elif n_min > 0:
                self._reads_min.append(getter(t_name, vrs[:n_min], vec, offset))
        self._writes = []
        for t_name, (vrs, src) in writes.items():
            n = len(vrs)
            if n == 0:
                continue
            ct, _, name = _CTYPES3[t_name]
            fn = _c_function(f, name)
            src = [int(i) for i in src]
            pick = operator.itemgetter(*src) if n > 1 else (lambda v, i=src[0]: (v[i],))
            self._writes.append([(lambda c, vr_, n_, buf_, fn=fn: fn(c, vr_, n_, buf_, n_)),
                                 name, (ctypes.c_uint * n)(*vrs), n, (ct * n)(), pick,
                                 vectors[t_name], None, np.array(src, np.int64)])
        self._sent = False

    def read(self, t, full: bool = True) -> None:
        """One ``fmi2Get<T>`` per type into the master's vectors (`full`: also the
        variables that only recorders need)."""
        c = self.fmu.component
        t1 = _time.perf_counter()
        try:
            for fn, name, vr, n, buf in (self._reads_full if full else self._reads_min):
                status = fn(c, vr, n, buf)
                if status > 1:
                    raise FMICallException(name, status)
        except FMICallException as e:
            raise self.error(name, e.status, t) from None
        self.exchange_time += _time.perf_counter() - t1

    def write(self, t) -> None:
        """One ``fmi2Set<T>`` per type from the master's vectors, skipped when the inputs of
        that type equal those sent last (an FMU's inputs keep their values; e.g.
        a constant torque is sent once). Anything that may change the FMU's inputs behind
        the master's back (an FMU state restored, values set by name) forgets what was sent."""
        c = self.fmu.component
        t1 = _time.perf_counter()
        sent = self._sent
        try:
            for w in self._writes:
                fn, name, vr, n, buf, pick, vec, last, _ = w
                values = pick(vec)
                if sent and values == last:
                    continue
                buf[:] = values
                status = fn(c, vr, n, buf)
                if status > 1:
                    raise FMICallException(name, status)
                w[7] = values
        except FMICallException as e:
            self._sent = False
            raise self.error(name, e.status, t) from None
        self._sent = True
        self.exchange_time += _time.perf_counter() - t1


    def do_step(self, t: float, h: float, no_set_prior: bool) -> int:
        """``fmi2DoStep(t, h)``; returns 0 (OK/Warning) or 2 (Discard), raises otherwise."""
        self._mark = self.n_log
        t1 = _time.perf_counter()
        try:
            status = self._do_step_fn(self.fmu.component, t, h, 1 if no_set_prior else 0)
            if status > 1:
                raise FMICallException(f"{self._fmi}DoStep", status)
        except FMICallException as e:
            self.do_step_time += _time.perf_counter() - t1
            self.do_step_calls += 1
            if e.status == 2:
                return 2
            if e.status == 4:
                self.fatal = True
            raise self.error(f"{self._fmi}DoStep", e.status, t, f"step {h:.6g} s") from None
        self.do_step_time += _time.perf_counter() - t1
        self.do_step_calls += 1
        return 0
