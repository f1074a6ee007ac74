"""The simulators that shooting through FMI works on (:mod:`gearfmu.analysis.fmi_shooting`:
the formulation and the solver): the :class:`Simulator` protocol, the kernel reference
:class:`KernelSimulator`, a co-simulated FMU system :class:`FmuSystemSimulator`, and the two
ways of steering its state, :class:`InputPulses` (any FMU) and :class:`StateInjection` (the
``x0_<state>`` / ``reset_state`` convention of :func:`gearpair5_injection`)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from gearfmu.analysis.shooting import ShootingError
from gearfmu.integrate import STATUS_TEXT, Integrator, IntegratorState

#: SI state components of the five-DOF gear pair (:data:`gearfmu.models.gearpair.STATE5`)
GEARPAIR5_STATES = ("u1", "v1", "w", "u2", "v2", "u1_dot", "v1_dot", "w_dot", "u2_dot",
                    "v2_dot")


class FmuInterfaceError(ShootingError):
    """An FMU lacks a variable the chosen steering needs (e.g. the state-injection interface).

    Attributes
    ----------
    missing : list of str
        What is missing, one item per variable (``"tunable parameter gear.x0_u1"``).
    """

    def __init__(self, message: str, missing=()):
        self.missing = list(missing)
        super().__init__(message)


# ---------------------------------------------------------------------- the protocol
@runtime_checkable
class Simulator(Protocol):
    """What the shooting solver needs from a simulator (kernel or FMU system).

    Attributes
    ----------
    time : float
        Current time.
    observation_names : tuple of str
        Names of the entries of :meth:`observe`.
    steer_names : tuple of str
        Names of the steering coordinates ``a``.
    steer_scale : ndarray or None
        Typical magnitude of each steering coordinate (difference steps and the Newton
        step test are relative to it); None: from the start guess.
    steer_window : float
        Time the steering takes (``t0 - t_s``).
    min_observation_offset : float
        Earliest valid observation after the steering ends (0, or one communication step
        for state injection).
    """

    time: float
    observation_names: tuple
    steer_names: tuple
    steer_scale: np.ndarray
    steer_window: float
    min_observation_offset: float

    def get_state(self) -> Any:
        """Save the whole state (an opaque handle)."""

    def set_state(self, state) -> None:
        """Restore a saved state exactly."""

    def free_state(self, state) -> None:
        """Release a saved state."""

    def advance_to(self, t: float) -> None:
        """Simulate to time ``t`` (>= :attr:`time`) with the inputs as they are."""

    def observe(self) -> np.ndarray:
        """The observed outputs now."""

    def steer(self, state, a) -> None:
        """Restore ``state`` (at ``t_s``) and drive the system with coordinates ``a`` for
        :attr:`steer_window`: the simulator ends at ``t0`` in the state ``x(a)``."""

    def steer_origin(self, state):
        """Coordinates ``a`` that leave ``state`` unchanged, or None if not observable."""


# ---------------------------------------------------------------------- kernel
class KernelSimulator:
    """The kernel :class:`~gearfmu.integrate.Integrator` as a :class:`Simulator`; ``a`` is the
    state (set directly), the reference implementation.

    Parameters
    ----------
    model_id : int
        Model id of :mod:`gearfmu.physics.rhs`.
    p : ndarray
        Kernel parameter array.
    y0 : ndarray
        Initial state at ``t0``.
    t0 : float
    rtol, atol : float
        Integrator tolerances.
    max_steps : int
        Integrator steps per :meth:`advance_to`.
    observe : sequence of int or None
        Indices of the state observed; None: all.
    scale : float or ndarray
        :attr:`steer_scale` (kernel units).
    """

    steer_window = 0.0
    min_observation_offset = 0.0

    def __init__(self, model_id: int, p, y0, t0: float = 0.0, *, rtol: float = 1e-11,
                 atol: float = 1e-11, max_steps: int = 2_000_000, observe=None, scale=1.0):
        y0 = np.array(y0, dtype=float)
        self._it = Integrator(int(model_id), np.array(p, dtype=float), y0, float(t0),
                              rtol=rtol, atol=atol, max_steps=max_steps)
        n = y0.shape[0]
        self._idx = np.arange(n) if observe is None else np.asarray(observe, dtype=int)
        self.observation_names = tuple(f"y[{i}]" for i in self._idx)
        self.steer_names = tuple(f"y[{i}]" for i in range(n))
        self.steer_scale = np.broadcast_to(np.asarray(scale, dtype=float), (n,)).copy()

    @property
    def time(self) -> float:
        return self._it.t

    def get_state(self) -> IntegratorState:
        return self._it.get_state()

    def set_state(self, state: IntegratorState) -> None:
        self._it.set_state(state)

    def free_state(self, state) -> None:
        pass

    def advance_to(self, t: float) -> None:
        if t > self._it.t:
            r = self._it.advance(float(t))
            if not r.ok:
                raise ShootingError(f"kernel integration stopped at t = {r.t:.9g} of {t:.9g}: "
                                    f"{r.message}")

    def observe(self) -> np.ndarray:
        return self._it.y[self._idx].copy()

    def steer(self, state: IntegratorState, a) -> None:
        # a fresh start at the state a (no step-size history), as FlowMap does
        self._it.set_state(IntegratorState(state.t, np.array(a, dtype=float), 0.0))

    def steer_origin(self, state: IntegratorState):
        return np.array(state.y, dtype=float)

    def sensitivities(self, state: IntegratorState, a, times):
        """Steer to ``a`` from ``state`` and integrate through ``times`` (increasing) with
        the variational equations: the observations at each time and their derivatives
        in ``a`` (``a`` is the state, so ``d y / d a`` is the fundamental matrix)."""
        self.steer(state, a)
        Phi = np.eye(self._it.n)
        out = []
        for t in times:
            if t > self._it.t:
                st, Phi, _, _, _ = self._it.advance_variational(float(t), Phi)
                if st != 0:
                    raise ShootingError(f"kernel integration stopped at t = {self._it.t:.9g} "
                                        f"of {t:.9g}: {STATUS_TEXT.get(st, st)}")
            out.append((self._it.y[self._idx].copy(), Phi[self._idx].copy()))
        return out


# ---------------------------------------------------------------------- FMU steering specs
@dataclass(frozen=True)
class StateInjection:
    """Steering by the state-injection convention (module notes): ``a`` is the state.

    Parameters
    ----------
    parameters : sequence of str
        FMU-qualified ``x0_*`` variables, one per state component (tunable parameters or
        inputs, Real).
    flags : sequence of str
        FMU-qualified Boolean ``reset_state`` inputs (one per FMU whose state is injected).
    outputs : sequence of str or None
        Outputs showing each state component (for the default start guess), or None.
    scale : sequence of float or None
        Typical magnitude of each component (difference steps); None: ``|a0|`` per
        component, where zero the largest ``|a0|``, or 1.
    lead : int
        Inject this many communication steps before the section time ``t0`` (the steering
        window is ``lead h``). ``lead = 0``: ``a`` is the state at ``t0``, but the outputs at
        ``t0`` still show the old state, so observations start one step later and no
        injected FMU may drive a connected input (its held output would be stale during the
        first step). ``lead >= 1``: ``a`` is the state injected at ``t0 - lead h``; at
        ``t0`` every FMU state and every held output follows from ``a``, so coupled systems
        and observations at ``t0`` are fine.
    """

    parameters: tuple
    flags: tuple
    outputs: tuple | None = None
    scale: tuple | None = None
    lead: int = 0

    def __post_init__(self):
        object.__setattr__(self, "parameters", tuple(self.parameters))
        object.__setattr__(self, "flags", tuple(self.flags))
        if self.outputs is not None:
            object.__setattr__(self, "outputs", tuple(self.outputs))
            if len(self.outputs) != len(self.parameters):
                raise ValueError("StateInjection: one output per state component")
        if self.scale is not None:
            object.__setattr__(self, "scale", tuple(float(s) for s in self.scale))
            if len(self.scale) != len(self.parameters):
                raise ValueError("StateInjection: one scale per state component")
        if isinstance(self.lead, bool) or not isinstance(self.lead, int) or self.lead < 0:
            raise ValueError(f"StateInjection.lead must be an integer >= 0, got {self.lead!r}")

    @classmethod
    def of(cls, component: str, states, *, prefix: str = "x0_", flag: str = "reset_state",
           outputs: bool = True, scale=None, lead: int = 0) -> "StateInjection":
        """The convention for one FMU: parameters ``<component>.<prefix><state>``, flag
        ``<component>.<flag>``, outputs ``<component>.<state>`` if `outputs`."""
        states = tuple(states)
        return cls(tuple(f"{component}.{prefix}{s}" for s in states), (f"{component}.{flag}",),
                   tuple(f"{component}.{s}" for s in states) if outputs else None, scale,
                   lead)

    def __add__(self, other: "StateInjection") -> "StateInjection":
        """Injection into several FMUs at once (same ``lead``)."""
        if not isinstance(other, StateInjection):
            return NotImplemented
        if self.lead != other.lead:
            raise ValueError("StateInjection: cannot combine different leads")
        outs = (None if self.outputs is None or other.outputs is None
                else self.outputs + other.outputs)
        sc = None if self.scale is None or other.scale is None else self.scale + other.scale
        return StateInjection(self.parameters + other.parameters, self.flags + other.flags,
                              outs, sc, self.lead)


def gearpair5_injection(component: str = "gear", params=None, *,
                        outputs: bool = False) -> StateInjection:
    """The state-injection interface a GearPair5 FMU needs (module notes), for the
    instance `component`, with scales ``Cr`` [m] and ``Cr omega0`` [m/s] of
    :class:`~gearfmu.physics.params.GearPairParams` `params` (default nominal). ``outputs=True``
    also reads the start guess from the outputs ``u1 ... v2_dot`` (needs the rate outputs)."""
    from gearfmu.physics.params import GearPairParams

    P = params if params is not None else GearPairParams()
    Cr, w0 = P.clearance, P.omega0
    scale = tuple(Cr * w0 if s.endswith("_dot") else Cr for s in GEARPAIR5_STATES)
    return StateInjection.of(component, GEARPAIR5_STATES, outputs=outputs, scale=scale)


@dataclass(frozen=True)
class InputPulses:
    """Generic steering by input pulses: ``a[k q + j]`` is the deviation of input ``j`` from
    its value in the reference state over segment ``k`` of the steering window.

    Parameters
    ----------
    inputs : sequence of str
        FMU-qualified Real inputs (unconnected) or tunable parameters, ``q`` of them.
    segments : int
        ``K``; ``q K`` should be at least the state dimension.
    segment_time : float
        Length of each segment [s] (a multiple of the communication step); the window is
        ``W = K segment_time``.
    scale : float or sequence of float
        Typical pulse amplitude per input (difference steps).
    """

    inputs: tuple
    segments: int
    segment_time: float
    scale: Any = 1.0

    def __post_init__(self):
        object.__setattr__(self, "inputs", tuple(self.inputs))
        if not self.inputs:
            raise ValueError("InputPulses: give at least one input")
        if not (isinstance(self.segments, int) and self.segments >= 1):
            raise ValueError(f"InputPulses.segments must be an integer >= 1, got {self.segments!r}")
        if not (math.isfinite(self.segment_time) and self.segment_time > 0):
            raise ValueError(f"InputPulses.segment_time must be > 0, got {self.segment_time!r}")


# ---------------------------------------------------------------------- FMU system
class FmuSystemSimulator:
    """A co-simulated :class:`gearfmu.cosim.System` as a :class:`Simulator`.

    Uses only FMI: whole-system FMU state save/restore, ``set_value`` of inputs and tunable
    parameters, stepping on the communication grid, and outputs.

    Parameters
    ----------
    system : gearfmu.cosim.System
        An initialised system whose FMUs can get and set their state.
    observe : sequence of str
        FMU-qualified outputs observed (``"gear.u1"``).
    steering : InputPulses or StateInjection

    Raises
    ------
    FmuInterfaceError
        A variable the steering needs is missing or of the wrong kind.
    """

    def __init__(self, system, observe, steering):
        from gearfmu.cosim import ConfigurationError

        self.system = system
        self.steering = steering
        self.observation_names = tuple(observe)
        if not self.observation_names:
            raise ValueError("FmuSystemSimulator: observe at least one output")
        if not system.can_rollback:
            raise FmuInterfaceError("FMU state save/restore is needed: "
                                    + ", ".join(n for n, c in system.components.items()
                                                if not c.info.can_get_set_state)
                                    + " cannot get/set its FMU state")
        for n in self.observation_names:
            try:
                system.get(n)
            except ConfigurationError as e:
                raise FmuInterfaceError(f"observed variable: {e}", [n]) from e
        self._pending_clear = False
        h = float(system.options.step)
        if isinstance(steering, StateInjection):
            self._check_injection(steering)
            self.steer_names = steering.parameters
            self.steer_window = steering.lead * h
            self.min_observation_offset = h if steering.lead == 0 else 0.0
            self.steer_scale = None if steering.scale is None else np.array(steering.scale)
        elif isinstance(steering, InputPulses):
            self._check_inputs(steering)
            q = len(steering.inputs)
            self.steer_names = tuple(f"{u}[{k}]" for k in range(steering.segments)
                                     for u in steering.inputs)
            self.steer_window = steering.segments * float(steering.segment_time)
            self.min_observation_offset = 0.0
            sc = np.broadcast_to(np.asarray(steering.scale, dtype=float), (q,))
            self.steer_scale = np.tile(sc, steering.segments)
        else:
            raise TypeError(f"steering must be InputPulses or StateInjection, got "
                            f"{type(steering).__name__}")

    # ---------------------------------------------------------------- interface checks
    def _lookup(self, qualified):
        cname, _, vname = qualified.partition(".")
        comp = self.system.components.get(cname)
        if comp is None:
            return None, None
        return comp, comp.info.variables.get(vname)

    def _settable_kind(self, var, type_):
        return var is not None and var.type == type_ and (
            (var.causality == "input") or (var.causality == "parameter"
                                           and var.variability == "tunable"))

    def _check_injection(self, s: StateInjection):
        checks = ((s.parameters, "tunable Real parameter", lambda v: self._settable_kind(v, "Real")),
                  (s.flags, "Boolean input", lambda v: self._settable_kind(v, "Boolean")),
                  (s.outputs or (), "output", lambda v: v is not None and v.causality == "output"))
        missing = [f"{what} {name}" for names, what, ok in checks for name in names
                   if not ok(self._lookup(name)[1])]
        if s.lead == 0 and not missing:
            injected = {f.partition(".")[0] for f in s.flags + s.parameters}
            fed = [str(c) for c in self.system.connections
                   if c.source.strip().partition(".")[0] in injected]
            if fed:
                raise FmuInterfaceError(
                    f"StateInjection with lead = 0: the injected FMU(s) drive connections "
                    f"({'; '.join(fed)}) whose held values would be stale during the first "
                    f"step; use lead = 1")
        if missing:
            comps = sorted({m.split()[-1].partition(".")[0] for m in missing})
            models = ", ".join(f"{c!r} ({self.system.components[c].info.model_name})"
                               if c in self.system.components else repr(c) for c in comps)
            raise FmuInterfaceError(
                f"FMU {models} lacks the state-injection interface of "
                f"gearfmu.analysis.fmi_shooting (tunable x0_* parameters and a Boolean "
                f"input reset_state with rising-edge re-initialisation): missing "
                + "; ".join(missing), missing)

    def _check_inputs(self, s: InputPulses):
        missing = []
        for u in s.inputs:
            comp, var = self._lookup(u)
            if not self._settable_kind(var, "Real"):
                missing.append(f"Real input or tunable parameter {u}")
            elif any(c.target.strip() == u for c in self.system.connections):
                missing.append(f"unconnected input {u} (it is connected)")
        if missing:
            raise FmuInterfaceError("input pulses: " + "; ".join(missing), missing)

    # ---------------------------------------------------------------- protocol
    @property
    def time(self) -> float:
        return float(self.system.time)

    def get_state(self):
        return self.system.get_state()

    def set_state(self, state) -> None:
        self.system.set_state(state)
        # a state saved with an injection pending (reset_state true) lowers it after a step
        self._pending_clear = isinstance(self.steering, StateInjection) and any(
            bool(self.system.get(f)) for f in self.steering.flags)

    def free_state(self, state) -> None:
        self.system.free_state(state)

    def advance_to(self, t: float) -> None:
        sysm = self.system
        if self._pending_clear and t > sysm.time + sysm.grid.snap:
            sysm.step_to(min(float(t), sysm.grid.time(sysm.step_index + 1)))
            for f in self.steering.flags:
                sysm.set_value(f, False)
            self._pending_clear = False
        sysm.step_to(float(t))

    def observe(self) -> np.ndarray:
        return np.array([float(self.system.get(n)) for n in self.observation_names])

    def steer(self, state, a) -> None:
        a = np.asarray(a, dtype=float)
        self.set_state(state)
        sysm, st = self.system, self.steering
        if isinstance(st, StateInjection):
            for p, v in zip(st.parameters, a):
                sysm.set_value(p, float(v))
            for f in st.flags:
                sysm.set_value(f, True)
            self._pending_clear = True
            if st.lead:
                self.advance_to(sysm.time + self.steer_window)
            return
        q = len(st.inputs)
        nominal = [float(sysm.get(u)) for u in st.inputs]
        t_s = sysm.time
        for k in range(st.segments):
            for j, u in enumerate(st.inputs):
                sysm.set_value(u, nominal[j] + float(a[k * q + j]))
            self.advance_to(t_s + (k + 1) * float(st.segment_time))
        for j, u in enumerate(st.inputs):
            sysm.set_value(u, nominal[j])

    def steer_origin(self, state):
        st = self.steering
        if isinstance(st, InputPulses):
            return np.zeros(len(self.steer_names))
        if st.outputs is None:
            return None
        self.set_state(state)
        return np.array([float(self.system.get(o)) for o in st.outputs])
