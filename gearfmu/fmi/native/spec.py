"""What a native FMU adds to its FMU definition: :class:`NativeSpec`.

An *adapter* (a function ``adapter(cls) -> NativeSpec``, named by the FMU definition's
``native_adapter = "module:function"``) says how big the kernels' work array is, which
message templates the kernels use, which parameters the native build fixes, and gives the kernels themselves as plain
Python functions that numba compiles to C-ABI functions (``numba.cfunc``) in the build's
compile step (:mod:`gearfmu.fmi.native.compile`). The kernel ABI is described in
``layer.h``:

* ``enter(r, i, w, info) -> int32``: at fmi2EnterInitializationMode;
* ``init(r, i, w, t0, info) -> int32``: at fmi2ExitInitializationMode (t0: the start time),
  after the C layer has checked every parameter and input against the table's ranges;
* ``step(r, i, w, t, h, info) -> int32``: fmi2DoStep from t to t + h;
* ``calc(r, i, w, info) -> int32``: outputs with direct feedthrough (before every
  fmi2GetReal, after init and after every step);
* ``deriv(r, i, w, d, info) -> int32``: the first time derivatives of the outputs the FMU
  definition lists in ``output_derivatives`` into ``d`` (length NV, by value reference), at
  the current state, after ``calc`` (fmi2GetRealOutputDerivatives);
* ``restore(r, i, w, info) -> int32``: a state being restored (fmi2SetFMUstate,
  fmi2DeSerializeFMUstate) in step mode or terminated, after the C layer has checked the
  header, the times and every value of r and i against the table (docs/fmu-state.md), into
  a scratch copy of the instance: recomputes every *derived* work value from r and i (the
  init code paths, so the same rule checks and messages) and checks the rest (the
  integrator state, the step size, flags); ``info[1:4]`` hold on entry the state's time,
  start time and stop time (``inf`` without a stop time). A nonzero return refuses the
  state (message in info) and the instance keeps its values. An FMU with a work array
  must give it.

``r`` holds the Real values and ``i`` the Integer and Boolean values, both indexed by value
reference (length NV = the table's length); ``w`` the work array (length ``n_work``);
``info`` 16 doubles: ``info[0]`` a message number into ``messages``, ``info[1:]`` its
arguments. Return 0 = OK, 1 = discard (the C layer restores r, i, w as before the step),
2 = error.

Early return (FMI 3.0, an instance made with earlyReturnAllowed): ``step`` receives on
entry in ``info[1]`` the flags ``STEP_EARLY_RETURN`` (0 otherwise, always with FMI 2.0 and
the pythonfmu shell: the step is then the one without early return, bit for bit). A step
kernel that stops at an event of its model before t + h returns ``EARLY`` with the state,
the outputs and the work array at the event, ``info[1]`` the event's time [s] and
``info[0]`` the message saying which event (its arguments from ``info[1]``, the time first);
the C layer's time becomes the event's and the host may resume from there. Kernels that
know no such event ignore the flags.

Intermediate update (FMI 3.0, a host's intermediateUpdate callback, an FMU with
``intermediate_outputs``): with ``STEP_SECTIONS`` in the flags the step kernel returns in
``info[14]`` the number of section crossings of the step and in ``info[15]`` the time [s]
of the one its section outputs show: the last, or with ``info[2] = j > 0`` on entry the
j-th (the C layer replays the step from its snapshot for the crossings before the last:
the same integration, bit for bit, only the section outputs differ).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field, replace
from collections.abc import Callable

__all__ = ["NativeSpec", "Layout", "adapter_for", "OK", "DISCARD", "ERROR", "EARLY",
           "STEP_EARLY_RETURN", "STEP_SECTIONS", "NINFO", "KERNELS"]

OK, DISCARD, ERROR = 0, 1, 2
EARLY = 4               # step: stopped at an event before t + h (3 is the C layer's internal error)
STEP_EARLY_RETURN = 1   # step flag in info[1]: return early at the model's events
STEP_SECTIONS = 2       # step flag in info[1]: report the section crossings (info[2], [14], [15])
NINFO = 16
#: the kernels a NativeSpec may give, in the order of the ABI
KERNELS = ("enter", "init", "step", "calc", "restore", "deriv")

@dataclass(frozen=True)
class NativeSpec:
    """A native FMU's kernels and what the generated C layer needs to know about them.

    Attributes
    ----------
    n_work : int
        Length of the work array (saved and restored with the FMU state).
    kernels : callable
        ``kernels() -> {"init": fn, "step": fn, ...}``: plain Python functions with the
        signatures of the module docstring (called only in the compile step).
    messages : tuple of str
        Message templates, indexed by ``info[0]``: ``{k}`` is argument k (``info[1 + k]``)
        written like Python's ``repr``, ``{k:FMT}`` with printf format ``%FMT`` (``d``: as an
        integer).
    frozen : tuple of str
        Parameters whose value is fixed in the native build (their start value); a set to
        another value is refused with a message naming the parameter and `frozen_reason`.
    """

    n_work: int
    kernels: Callable[[], dict]
    messages: tuple = ("internal error",)
    frozen: tuple = ()
    frozen_reason: str = ""
    sources: tuple = field(default=())   # extra files whose content enters the GUID
    #: ``((input name, w index), ...)``: the slot in the work array of the first time
    #: derivative of each input of the definition's ``input_derivatives``
    #: (fmi2SetRealInputDerivatives). The C layer writes it, adds ``du/dt h`` to the input
    #: at the end of each fmi2DoStep (the input varies linearly over the step), and clears
    #: it after each fmi2DoStep (FMI 2.0 section 4.2.1); the step kernel reads it.
    input_derivatives: tuple = ()


class Layout:
    """Value references and Python-side facts of a table, for writing kernels."""

    def __init__(self, cls):
        self.table = cls.table
        self.nv = len(cls.table)

    def __getitem__(self, name: str) -> int:
        return self.table.index(name)

    def get(self, name: str, default=-1) -> int:
        try:
            return self.table.index(name)
        except KeyError:
            return default


def adapter_for(cls, frozen: tuple = ()) -> NativeSpec:
    """The :class:`NativeSpec` of FMU class `cls` (its ``native_adapter``); with `frozen`
    (``((name, value), ...)``), for those values of its frozen parameters instead of their
    start values (the adapter sees a table with these start values)."""
    from gearfmu.errors import BuildError

    key = getattr(cls, "native_adapter", None)
    if key is None:
        raise BuildError(f"{cls.__name__}: no native adapter (native_adapter = "
                         f"'module:function' in its definition); build it with "
                         f"--backend pythonfmu")
    if frozen:
        from ..variables import VariableTable

        values = dict(frozen)
        table = VariableTable(replace(v, start=values[v.name])
                              if v.name in values else v for v in cls.table)
        cls = type(cls.__name__, (), {"table": table, "native_adapter": key})
    module, _, func = key.partition(":")
    return getattr(importlib.import_module(module), func)(cls)
