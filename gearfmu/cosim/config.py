"""Configuration objects of the master: MasterOptions, ComponentSpec, Connection, RunStats, SystemState."""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from gearfmu.cosim.coupling import check_coupling_options
from gearfmu.cosim.errors import ConfigurationError
from gearfmu.cosim.model import did_you_mean

ALGORITHMS = ("gauss-seidel", "jacobi")
COMPILED_LOOP = ("auto", "on", "off")
DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32}


# ---------------------------------------------------------------------- configuration objects
@dataclass(frozen=True, kw_only=True)
class MasterOptions:
    """Options of the master (keyword-only).

    Parameters
    ----------
    step : float
        Communication step ``h`` [s], > 0.
    algorithm : {"gauss-seidel", "jacobi"}
        Coupling scheme.
    start : float
        Start time ``t0`` [s].
    stop : float or None
        Stop time [s] passed to ``fmi2SetupExperiment`` (and the default end of
        :meth:`System.run`); None: not defined.
    max_rejections : int
        How many times a macro step may be rolled back and retried with halved sub-steps
        after an ``fmi2Discard``; 0 disables rollback (and the state saving it needs).
    checkpoint_interval : int
        Macro steps between the FMU states the master saves for rollback (>= 1; 1 saves
        before every macro step). On a discard the master restores the last saved state,
        replays the macro steps taken since then (same steps, same inputs: a deterministic
        FMU repeats them bit for bit) and retries the rejected step from there. Saving the
        states of three pythonfmu FMUs costs about as much as a macro step, so the default
        32 makes rollback support nearly free while a rejection costs at most 31 replayed
        steps. An FMU that discards a replayed step it had accepted is not deterministic:
        the run stops with an error that says so (use 1 for such FMUs).
    tolerance : float or None
        Relative tolerance passed to ``fmi2SetupExperiment``.
    logging_on : bool
        ``loggingOn`` of ``fmi2Instantiate``. On by default: pythonfmu 0.7.0 FMUs pass no
        message at all to the logger otherwise, not even the reason for a Discard or Error,
        and the errors of the master quote the FMU's messages.
    order : tuple of str or None
        Explicit Gauss-Seidel order (all component names); None: from the dependencies.
    compiled_loop : {"auto", "on", "off"}
        Run the grid steps in the compiled loop (:mod:`gearfmu.cosim.fastloop`: the same
        calls with the same values, in C): "auto" when every FMU's fmi2 functions are C
        (not pythonfmu FMUs) and a C compiler builds it, else the Python loop with one log
        line saying why; "on": a :class:`ConfigurationError` instead; "off": Python only.
        The options below other than their defaults need the Python loop ("auto" falls back
        to it and logs why).

    Strong coupling (:mod:`gearfmu.cosim.stepper`, numerics in :mod:`gearfmu.cosim.coupling`;
    docs/coupling.md says when to use which):

    coupling : {"explicit", "iterative"}
        "explicit": each macro step once (today's scheme, with `extrapolation`). "iterative":
        each macro step is repeated from the FMU states saved at its start until the coupling
        outputs at its end agree with the values the inputs were built from (to
        `coupling_tolerance`); the inputs vary linearly over the step between the values at
        its start and the iterate at its end (second order). Needs ``canGetAndSetFMUstate``.
        Use it when a stiff connection (a coupling mode whose period is near the step or
        shorter) makes the explicit scheme unstable or inaccurate.
    extrapolation : {"hold", "derivative", "polynomial"}
        How the inputs are predicted over a step from what is known at its start: "hold" the
        values (zero-order hold, first order); "derivative": first-order Taylor from
        ``fmi2GetRealOutputDerivatives`` of FMUs with ``maxOutputDerivativeOrder >= 1`` (the
        others fall back to "polynomial" of order 1, logged once); "polynomial": through the
        last `extrapolation_order` + 1 communication points. An FMU with
        ``canInterpolateInputs`` gets the value at the step start and its slope
        (``fmi2SetRealInputDerivatives``, order 1); others get the prediction's mean over the
        step as a held value (its end value for inputs with direct feedthrough). In
        "iterative" coupling this is the first iterate.
    extrapolation_order : {1, 2}
        Degree of the "polynomial" extrapolation.
    accelerator : {"iqn-ils", "aitken", "constant"}
        Acceleration of the iterations: IQN-ILS quasi-Newton (fewest iterations on coupled
        linear-ish dynamics), Aitken dynamic relaxation (cheap, robust on one or two
        coupling variables), constant relaxation by `relaxation`.
    relaxation : float
        Relaxation factor of the first iteration of a step (0 < w <= 1; "constant": of all).
    iqn_reuse : int
        IQN-ILS: macro steps whose secant columns are reused (>= 0).
    coupling_tolerance : float
        Convergence: every coupling output's change ``|H(x) - x|`` below this times the
        largest magnitude it has had (1 in SI units while it has been 0).
    max_iterations : int
        Iterations (each one doStep of every FMU) allowed per macro step (>= 1).
    iteration_order : {"jacobi", "gauss-seidel"}
        Order of the FMUs inside one iteration of "iterative" coupling. "jacobi": all from the
        iterate. "gauss-seidel": in the master's order (`order`, else from the declared
        dependencies), an FMU after the sources it reads gets their new values of this
        iteration (the line from the step start to them), so that only the connections
        against the order are unknowns of the iteration. Use it when an FMU with direct
        feedthrough and a stiff law (a massless shaft: torque = stiffness times the
        difference of two angles) sits between two others: Jacobi then iterates a two-cycle
        whose loop gain is the stiff one squared.
    iterate_slopes : bool
        "iterative" coupling: the unknowns of a step are each coupling value's value *and
        slope* at the step's end (the slope from ``fmi2GetRealOutputDerivatives`` after the
        step), and every input is the line with that end value and slope (its value at the
        step start ``x - h x'``, by ``fmi2SetReal`` and ``fmi2SetRealInputDerivatives``; a
        held input gets the line's mean). The converged step then also agrees in the rates:
        across a stiff massless element (a shaft) the relative speed of its ends is
        consistent with its torque's rate, which a line from the previous value cannot
        achieve. Needs output derivatives from every coupling source FMU.
    on_no_convergence : {"error", "halve"}
        A step that does not converge: a :class:`~gearfmu.cosim.errors.CouplingError` naming
        the connections with the largest residual ("error"), or rolled back and done as two
        half steps, at most `max_rejections` halvings deep ("halve").
    step_control : bool
        Vary the communication step on the coupling error estimate ``|y(b) - p(b)|``
        (the obtained coupling values against their prediction) to keep it below
        `step_tolerance` times each value's magnitude; rejected steps are rolled back to the
        saved states. `step` is the first step; recorders sample every accepted step. Needs
        ``canGetAndSetFMUstate`` and ``canHandleVariableCommunicationStepSize``.
    step_tolerance : float
        Target of the step control, relative (> 0).
    step_min, step_max : float or None
        Bounds of the controlled step [s]; None: ``step / 1000`` and ``100 step``.
    """

    step: float
    algorithm: str = "gauss-seidel"
    start: float = 0.0
    stop: float | None = None
    max_rejections: int = 4
    checkpoint_interval: int = 32
    tolerance: float | None = None
    logging_on: bool = True
    order: tuple | None = None
    compiled_loop: str = "auto"
    coupling: str = "explicit"
    extrapolation: str = "hold"
    extrapolation_order: int = 1
    accelerator: str = "iqn-ils"
    relaxation: float = 0.5
    iqn_reuse: int = 0
    coupling_tolerance: float = 1e-6
    max_iterations: int = 20
    iteration_order: str = "jacobi"
    iterate_slopes: bool = False
    on_no_convergence: str = "error"
    step_control: bool = False
    step_tolerance: float = 1e-3
    step_min: float | None = None
    step_max: float | None = None

    def __post_init__(self):
        def bad(name, reason):
            raise ConfigurationError(f"MasterOptions.{name}", reason)

        for name in ("step", "start"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                bad(name, f"must be a finite number, got {v!r}")
        if self.step <= 0:
            bad("step", f"must be > 0, got {self.step!r}")
        if self.stop is not None and not (isinstance(self.stop, (int, float))
                                          and math.isfinite(self.stop) and self.stop >= self.start):
            bad("stop", f"must be a finite number >= start = {self.start!r}, got {self.stop!r}")
        if self.algorithm not in ALGORITHMS:
            bad("algorithm", f"must be one of {list(ALGORITHMS)}, got {self.algorithm!r}"
                + did_you_mean(str(self.algorithm), ALGORITHMS))
        if isinstance(self.max_rejections, bool) or not isinstance(self.max_rejections, int) \
                or self.max_rejections < 0:
            bad("max_rejections", f"must be an integer >= 0, got {self.max_rejections!r}")
        if isinstance(self.checkpoint_interval, bool) or not isinstance(
                self.checkpoint_interval, int) or self.checkpoint_interval < 1:
            bad("checkpoint_interval", f"must be an integer >= 1, got "
                f"{self.checkpoint_interval!r}")
        if self.tolerance is not None and not (isinstance(self.tolerance, (int, float))
                                               and self.tolerance > 0):
            bad("tolerance", f"must be > 0 or None, got {self.tolerance!r}")
        if self.compiled_loop not in COMPILED_LOOP:
            bad("compiled_loop", f"must be one of {list(COMPILED_LOOP)}, got "
                f"{self.compiled_loop!r}")
        if self.order is not None:
            object.__setattr__(self, "order", tuple(self.order))
        check_coupling_options(self)


@dataclass(frozen=True)
class ComponentSpec:
    """One FMU of the system: instance `name`, FMU file `path`, `parameters` by variable name."""

    name: str
    path: Path
    parameters: Mapping = field(default_factory=dict)


def split_qualified(qualified: str, where: str) -> tuple[str, str]:
    comp, dot, var = qualified.strip().partition(".")
    if not dot or not comp or not var:
        raise ConfigurationError(where, f"{qualified!r} is not an FMU-qualified variable "
                                 "name like 'gear.u1'")
    return comp, var


@dataclass(frozen=True)
class Connection:
    """A connection from an output to an input, FMU-qualified: ``Connection("motor.M",
    "gear.M1")``. The component name is the part before the first ``.``."""

    source: str
    target: str

    @classmethod
    def parse(cls, text: str) -> "Connection":
        """``Connection.parse("motor.M -> gear.M1")``."""
        src, arrow, dst = str(text).partition("->")
        if not arrow or not src.strip() or not dst.strip():
            raise ConfigurationError(f"connection {text!r}",
                                     "expected 'component.output -> component.input'")
        c = cls(src.strip(), dst.strip())
        c.split()
        return c

    def split(self) -> tuple[tuple[str, str], tuple[str, str]]:
        """``((source component, variable), (target component, variable))``."""
        return (split_qualified(self.source, f"connection {self}"),
                split_qualified(self.target, f"connection {self}"))

    def __str__(self):
        return f"{self.source} -> {self.target}"


@dataclass
class RunStats:
    """Run facts.

    Attributes
    ----------
    steps : int
        Completed macro steps (grid steps and off-grid end steps).
    substeps : int
        Exchange steps actually taken (``steps`` plus the extra sub-steps of retries).
    rejections : int
        Rollbacks after an ``fmi2Discard``.
    replayed : int
        Macro steps repeated after a rollback to an earlier checkpoint
        (:attr:`MasterOptions.checkpoint_interval`).
    checkpoints : int
        FMU states saved for rollback (iterative coupling and step control: one per step).
    iterations : int
        Coupling iterations of the completed macro steps (1 per explicit step; an iteration
        is one doStep of every FMU).
    coupling_rejections : int
        Steps rolled back by the step control (error above tolerance, or no convergence).
    wall_time : float
        Wall time [s] spent stepping (excluding initialisation).
    """

    steps: int = 0
    substeps: int = 0
    rejections: int = 0
    replayed: int = 0
    checkpoints: int = 0
    iterations: int = 0
    coupling_rejections: int = 0
    wall_time: float = 0.0


class SystemState:
    """A saved state of a whole :class:`System` (FMU states + master buffers + time).

    Obtained from :meth:`System.get_state`, restored with :meth:`System.set_state`, released
    with :meth:`System.free_state` (or when the system closes). A state holds FMU-owned
    memory; it is valid only for the system that made it.

    Attributes
    ----------
    time : float
        Simulation time [s].
    step_index : int
        Index ``k`` of the last grid point ``t0 + k h <= time``.
    on_grid : bool
        Whether ``time`` is that grid point.
    """

    __slots__ = ("time", "step_index", "on_grid", "_owner", "_handles", "_layout", "_vectors",
                 "_freed", "_coupling")

    def __init__(self, owner, time, step_index, on_grid, handles, layout, vectors):
        self.time = time
        self.step_index = step_index
        self.on_grid = on_grid
        self._owner = owner
        self._handles = handles
        self._layout = layout
        self._vectors = vectors
        self._freed = False
        # the strong-coupling stepper's history (extrapolation, step size, IQN-ILS columns)
        # at `time`, so that a restored state continues bit for bit (gearfmu.cosim.stepper)
        stepper = getattr(owner, "_stepper", None)
        self._coupling = stepper.save(time) if stepper is not None else None

    @property
    def freed(self) -> bool:
        return self._freed

    def __repr__(self):
        return (f"SystemState(time={self.time!r}, step_index={self.step_index}"
                f"{', freed' if self._freed else ''})")
