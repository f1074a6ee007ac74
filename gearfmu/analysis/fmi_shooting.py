r"""Periodic orbits and Floquet multipliers of co-simulated FMU systems, by shooting through FMI.

The kernel solver (:mod:`gearfmu.analysis.shooting`) finds a T-periodic orbit as a zero of
``phi_T(y) - y`` by Newton's method, perturbing the state ``y`` directly. An FMI 2.0 master
cannot do that: it can save and restore an FMU's state (``fmi2GetFMUstate`` /
``fmi2SetFMUstate``, an opaque handle), set inputs and tunable parameters, step, and read
outputs, but it cannot read or write the continuous state. This module runs the same Newton
shooting using only those operations.

Formulation
-----------
All simulators share one formulation. From a saved *reference state* ``s_ref`` at time
``t_s`` the simulator is *steered* to a state ``x(a)`` at the section time
``t0 = t_s + W`` by ``n_a`` steering coordinates ``a`` (see below). The state is seen only
through an *observation* made of outputs ``y`` at delay offsets ``o_1 < ... < o_m``:

.. math:: O(x) = (y(t_0 + o_1), \dots, y(t_0 + o_m)),  \qquad
          O(\varphi_T x) = (y(t_0 + T + o_1), \dots, y(t_0 + T + o_m)),

both read in one run ``[t_s, t0 + T + o_m]`` because the forcing is T-periodic (``t0`` must
sit at the forcing phase of interest, e.g. ``0 mod T_M`` for the gear pair). Newton
(Gauss-Newton when ``m p > n_a``) solves

.. math:: F(a) = O(\varphi_T\, x(a)) - O(x(a)) = 0 ,

with the Jacobian by central differences in ``a`` (``2 n_a`` runs, each restarting from
``s_ref``): ``D_0 = \partial O(x(a))/\partial a = DO\,B``, ``D_1 = \partial O(\varphi_T x(a))
/\partial a = DO\,M\,B``, ``B = \partial x/\partial a``, ``M`` the monodromy. With ``n`` the
state dimension, ``DO`` of rank n (the outputs and delays observe the state) and ``B`` of
rank n (the steering reaches every direction), ``F = 0`` is a periodic orbit of the full
state and the **observed monodromy** ``U_r^T D_1 V_r S_r^{-1}`` (``D_0 = U S V^T``, rank
``r = n``) is similar to ``M``: its eigenvalues are the Floquet multipliers. Both ranks are
checked numerically: :attr:`FmiPeriodicOrbit.singular_values` are those of the scaled
``D_0``; ``state_dim`` states the rank when it is known.

Steering: three ways to move the state
--------------------------------------
* :class:`KernelSimulator` (the reference): ``a = y`` is the kernel state, set directly
  (``W = 0``); with ``offsets = (0,)`` and full-state observation this is the kernel
  shooting of :func:`gearfmu.analysis.shooting.newton` (same integrator, same differences;
  only the residual scaling and the rounding of ``D_0 = I`` differ).
* :class:`InputPulses` (generic, works with **any** FMU that can save its state and has an
  input that drives the dynamics): ``a`` are the amplitudes of piecewise-constant
  deviations of chosen inputs over ``K`` segments of a steering window ``[t0 - W, t0]``
  before the section. Controllable inputs reach n directions with ``q K >= n`` amplitudes.
  Honest limits: the orbit is found in the steering and observation coordinates, so its
  accuracy and the multipliers' depend on how well conditioned ``D_0`` is (weakly
  controllable or weakly observed modes give small singular values and amplify the
  integration noise by ``1 / s_min``); states that the inputs cannot reach (or outputs not
  see) are not solved for.
* :class:`StateInjection` (exact, needs an FMU convention): the FMU offers tunable
  parameters ``x0_<state>`` and a Boolean input ``reset_state``; ``a`` is then the state
  itself (``W = 0``, or ``lead`` communication steps), and the solver is the kernel
  shooting run through FMI. The convention (what an FMU must implement):

  - one tunable Real parameter ``x0_<name>`` per continuous state component, in the units
    of that component (SI);
  - a Boolean input ``reset_state`` (discrete, start false). **Rising edge**: at the
    start of the first ``fmi2DoStep`` at which ``reset_state`` is true although it was false
    at the previous ``fmi2DoStep`` (or at initialisation), the FMU sets its continuous state
    to the current ``x0_*`` values at the current communication point, starts its
    integrator afresh there (no step-size history) and integrates the step. The FMU keeps the
    last value it saw in its hidden state (saved with the FMU state), so a step rolled back
    after ``fmi2Discard`` and retried in sub-steps injects exactly once. Outputs at the
    communication point where the flag is set still show the old state: the injected state
    is visible after the first step, hence observation offsets ``>=`` one communication step
    (checked), and an injected FMU must not drive connected inputs during that step;
    :attr:`StateInjection.lead` ``>= 1`` injects that many steps before ``t0`` instead,
    which is consistent for coupled systems (``a`` is then the state injected at
    ``t0 - lead h``).
  - optionally, outputs that show each state component (then the start guess is read from
    them; otherwise give ``a0``).

  The master side (this module) sets ``x0_*``, raises the flag, and lowers it after the
  first step, so an FMU that implemented a level-triggered flag also works (except across a
  Discard retry of that first step).

Generic FMI only: nothing here reads or edits a serialised FMU state. FMU states are
opaque handles the master saves, restores and frees (:class:`gearfmu.cosim.SystemState`).

Accuracy
--------
For a linear system ``F`` is affine in ``a``, so central differences are exact to rounding
and Newton converges in one step (a second reaches rounding); the multipliers are then
limited by rounding (and the integration error) over the difference step, about
``eps / fd_step`` times the condition of the scaled ``D_0``: 1e-10 to 1e-9 on the toy FMU
with exact stepping. For non-linear systems the difference truncation error is
``O(fd_step^2)`` and Newton converges quadratically. Measured figures are in
``tests/test_fmi_shooting.py``. Cost: ``2 n_a + 1`` runs of ``W + T + o_m`` per Newton
iteration (Jacobian at every iterate, as the kernel shooting).

The gear pair FMUs
------------------
``fmus/GearPair5.fmu`` has no state injection, and :class:`InputPulses` on its torque
inputs is hopeless: both torques enter only through the mesh force ``m (R1 M1/I1 + R2
M2/I2)`` (eq. 15), a single input along the line of action, and the journal motions are
reached only through the bearings' cross-coupling. Measured at Omega1 = 0.1 (10 pulses of
``M1``, ten observed displacements and film forces, windows of 0.6 to 2.5 mesh periods):
the scaled singular values of ``D_0`` span 1e9 to 1e10, so :func:`shoot_simulator` refuses
(``max_condition``) rather than return multipliers made of integration noise.

Exact shooting of the gear pair through FMI needs the :class:`StateInjection` interface in
the FMU (:func:`gearpair5_injection`): tunable Real parameters ``x0_u1, x0_v1, x0_w,
x0_u2, x0_v2`` [m] and ``x0_u1_dot, x0_v1_dot, x0_w_dot, x0_u2_dot, x0_v2_dot`` [m/s] (the
SI state :data:`gearfmu.models.gearpair.STATE5`), the Boolean input ``reset_state`` (rising
edge at a doStep: ``y := to_kernel(x0)``, ``tau :=`` kernel time of the communication point,
``h := 0``, with the last seen value as hidden state), and, optionally, rate outputs
``u1_dot, v1_dot, w_dot, u2_dot, v2_dot`` [m/s]. gearfmu's ``GearPair5.fmu`` has it
(:func:`gearfmu.fmus._gearpair.injection_table`): shot through FMI it gives the kernel
orbit of :func:`gearfmu.analysis.shooting.shoot` at Omega1 = 0.1 (unstable, |mu| = 1.009)
to 6e-10 Cr and the ten multipliers to 2e-9 observing the five displacements at two delays
(1e-10 and 1e-9 observing displacements and rates), in 105 runs of one mesh period, 0.3 s
(``tests/test_fmi_shooting.py``).

References
----------
R. Seydel, *Practical Bifurcation and Stability Analysis*, Springer (2010), ch. 7;
F. Takens, "Detecting strange attractors in turbulence" (1981), for delay coordinates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gearfmu.analysis.fmi_simulators import (  # noqa: F401 (the simulators: part of this API)
    GEARPAIR5_STATES,
    FmuInterfaceError,
    FmuSystemSimulator,
    InputPulses,
    KernelSimulator,
    Simulator,
    StateInjection,
    gearpair5_injection,
)
from gearfmu.analysis.shooting import FloquetStability, ShootingError, sort_multipliers
from gearfmu.errors import GearfmuError

__all__ = ["Simulator", "KernelSimulator", "FmuSystemSimulator", "StateInjection",
           "InputPulses", "FmuInterfaceError", "FmiShootingOptions", "FmiPeriodicOrbit",
           "shoot_simulator", "sample_orbit", "GEARPAIR5_STATES", "gearpair5_injection"]


# ---------------------------------------------------------------------- solver
@dataclass(frozen=True)
class FmiShootingOptions:
    """Settings of :func:`shoot_simulator`.

    Attributes
    ----------
    fd_step : float
        Central-difference step relative to the steering scale.
    tol : float
        Converged when ``max |F_i| / zscale_i < tol``.
    step_tol : float
        ... or when ``max |da_j| / ascale_j < step_tol`` after an update with the residual
        below ``100 tol`` (the noise floor).
    max_iter : int
        Newton iterations.
    max_condition : float
        Largest accepted condition number ``s_1 / s_n`` of the scaled ``D_0`` (steering
        times observation). With ``state_dim = n`` given, a worse one is an error (the
        inputs do not reach, or the outputs do not see, some state direction well enough:
        integration noise would be amplified by it); without, singular values below
        ``s_1 / max_condition`` do not count (numerical rank). Also the cut-off of the
        least-squares Newton step.
    jacobian : str
        ``"variational"`` (default): ``D_0``, ``D_1`` from the simulator's own derivatives
        where it has them (:meth:`KernelSimulator.sensitivities`: the variational
        equations), central differences otherwise; ``"central"``: always central
        differences.
    """

    fd_step: float = 1e-6
    tol: float = 1e-9
    step_tol: float = 1e-10
    max_iter: int = 12
    max_condition: float = 1e6
    jacobian: str = "variational"


@dataclass
class FmiPeriodicOrbit(FloquetStability):
    """A periodic orbit found through a :class:`Simulator`.

    Attributes
    ----------
    t0, T : float
        Section time and period.
    a : ndarray
        Steering coordinates of the orbit (the state at ``t0`` for kernel and injection).
    z, z_end : ndarray
        Observation ``O(x(a))`` and ``O(phi_T x(a))`` (equal on the orbit), ordered
        offset-major: ``z[k p + i]`` is output ``i`` at ``t0 + offsets[k]``.
    observation_names, steer_names : tuple of str
    offsets : tuple of float
    multipliers : complex ndarray
        Floquet multipliers (``rank`` of them), by decreasing modulus.
    observed_monodromy : ndarray
        ``rank x rank`` matrix similar to the monodromy (scaled observation coordinates).
    D0, D1 : ndarray
        ``dO(x(a))/da`` and ``dO(phi_T x(a))/da`` at the orbit (unscaled).
    singular_values : ndarray
        Of the scaled ``D_0``: conditioning of steering times observation.
    rank : int
    residuals : list of float
        Scaled residual ``max |F|`` per iteration (the last at the returned orbit).
    n_runs : int
        Simulations of one period made.
    state : object or None
        Saved simulator state at ``t0`` on the orbit (``keep_state=True``), owned by the
        caller (free it with the simulator's ``free_state``).
    """

    t0: float
    T: float
    a: np.ndarray
    z: np.ndarray
    z_end: np.ndarray
    observation_names: tuple
    steer_names: tuple
    offsets: tuple
    multipliers: np.ndarray
    observed_monodromy: np.ndarray
    D0: np.ndarray
    D1: np.ndarray
    singular_values: np.ndarray
    rank: int
    residuals: list = field(default_factory=list)
    n_runs: int = 0
    state: Any = None

    @property
    def condition(self) -> float:
        """``s_1 / s_rank`` of the scaled ``D_0``."""
        return float(self.singular_values[0] / self.singular_values[self.rank - 1])


class _Runner:
    """One run per evaluation: steer from the reference, read both observation windows."""

    def __init__(self, sim, ref, t0, T, offsets):
        self.sim, self.ref = sim, ref
        self.times0 = [t0 + o for o in offsets]
        self.times1 = [t0 + T + o for o in offsets]
        self.n_runs = 0

    def __call__(self, a):
        sim = self.sim
        try:
            sim.steer(self.ref, a)
            samples = {}
            for t in sorted(set(self.times0) | set(self.times1)):
                sim.advance_to(t)
                samples[t] = sim.observe()
        except ShootingError:
            raise
        except GearfmuError as e:
            raise ShootingError(f"FMI shooting: the run from a = "
                                f"[{', '.join(f'{x:.6g}' for x in a)}] failed: {e}") from e
        self.n_runs += 1
        return (np.concatenate([samples[t] for t in self.times0]),
                np.concatenate([samples[t] for t in self.times1]))

    def derivatives(self, a):
        """(D0, D1) from the simulator's sensitivities (one run with the variational
        equations); the simulator must have ``sensitivities``."""
        times = sorted(set(self.times0) | set(self.times1))
        res = dict(zip(times, self.sim.sensitivities(self.ref, a, times)))
        self.n_runs += 1
        return (np.vstack([res[t][1] for t in self.times0]),
                np.vstack([res[t][1] for t in self.times1]))


def _observed_monodromy(D0n, D1n, rank):
    U, s, Vt = np.linalg.svd(D0n, full_matrices=False)
    r = rank
    Mr = (U[:, :r].T @ D1n @ Vt[:r].T) / s[:r][None, :]
    return Mr, s


def shoot_simulator(sim: Simulator, period: float, *, offsets=(0.0,), a0=None,
                    observe_scale=None, state_dim: int | None = None, transient: int = 0,
                    options: FmiShootingOptions | None = None,
                    keep_state: bool = False) -> FmiPeriodicOrbit:
    """Periodic orbit of period ``period`` through a :class:`Simulator` (module notes).

    The simulator must sit at ``t_s = t0 - steer_window`` where ``t0`` is the section time
    (the forcing phase at which the orbit is reported); its current state is the
    reference state every run restarts from.

    Parameters
    ----------
    sim : Simulator
    period : float
        T (a multiple of the forcing period; on the communication grid for FMUs).
    offsets : sequence of float
        Observation delays ``o_k >= sim.min_observation_offset``, increasing.
    a0 : array or None
        Start guess of the steering coordinates; default ``sim.steer_origin`` (the current
        state for kernels and observable injection, zero pulses).
    observe_scale : float, sequence (one per observed output) or None
        Scale of each observed output (residual test, scaling of the Jacobians); None: the
        largest magnitude of that output in the first run (1 where zero).
    state_dim : int or None
        The state dimension n, if known: the rank of ``D_0`` used for the multipliers
        (must not exceed the number of steering coordinates or observations), checked
        against ``options.max_condition``. None: the numerical rank (singular values
        within ``max_condition`` of the largest).
    transient : int
        Simulate this many periods without steering first (a better reference for a
        stable orbit).
    options : FmiShootingOptions
    keep_state : bool
        Return the saved state at ``t0`` on the orbit in :attr:`FmiPeriodicOrbit.state`.

    Returns
    -------
    FmiPeriodicOrbit
        On return the simulator is at ``t0`` on the orbit.

    Raises
    ------
    ShootingError
        Newton did not converge, a simulation failed (the FMU or integrator error is
        chained as ``__cause__``), or the problem is ill-posed (bad offsets, too few
        coordinates, ``D_0`` worse conditioned than ``max_condition``); the simulator is
        then back at the reference state.
    """
    o = options or FmiShootingOptions()
    T = float(period)
    if not (math.isfinite(T) and T > 0):
        raise ShootingError(f"period must be > 0, got {period!r}")
    offsets = tuple(float(x) for x in offsets)
    if not offsets or any(b <= a for a, b in zip(offsets, offsets[1:])):
        raise ShootingError(f"offsets must be a non-empty increasing sequence, got {offsets}")
    if offsets[0] < sim.min_observation_offset * (1 - 1e-9):
        raise ShootingError(f"offsets must be >= {sim.min_observation_offset:.9g} (state "
                            f"injection takes effect during the first communication step), "
                            f"got {offsets}")
    for _ in range(int(transient)):
        sim.advance_to(sim.time + T)
    ref = sim.get_state()
    t_s = sim.time
    t0 = t_s + sim.steer_window
    run = _Runner(sim, ref, t0, T, offsets)
    try:
        a = sim.steer_origin(ref) if a0 is None else np.array(a0, dtype=float)
        if a is None:
            raise ShootingError("the start guess a0 is needed: the steering coordinates "
                                "cannot be read from the simulator (no state outputs)")
        a = np.asarray(a, dtype=float)
        n_a = len(sim.steer_names)
        if a.shape != (n_a,):
            raise ShootingError(f"a0 must have {n_a} entries ({', '.join(sim.steer_names)}), "
                                f"got shape {a.shape}")
        ascale = sim.steer_scale
        if ascale is None:
            big = float(np.max(np.abs(a))) if a.size else 0.0
            ascale = np.where(np.abs(a) > 0, np.abs(a), big if big > 0 else 1.0)
        ascale = np.asarray(ascale, dtype=float)
        p = len(sim.observation_names)
        m = len(offsets)
        z0, z1 = run(a)
        if observe_scale is None:
            per = np.max(np.abs(np.stack([z0, z1]).reshape(2 * m, p)), axis=0)
            zs1 = np.where(per > 0, per, 1.0)
        else:
            zs1 = np.broadcast_to(np.asarray(observe_scale, dtype=float), (p,))
        zscale = np.tile(zs1, m)
        if state_dim is not None and not (1 <= state_dim <= min(n_a, m * p)):
            raise ShootingError(f"state_dim = {state_dim} needs at least that many steering "
                                f"coordinates ({n_a}) and observations ({m} offsets x {p} "
                                f"outputs = {m * p})")

        use_sens = o.jacobian == "variational" and hasattr(sim, "sensitivities")

        def jacobian(a):
            if use_sens:
                return run.derivatives(a)
            D0 = np.empty((m * p, n_a))
            D1 = np.empty((m * p, n_a))
            for j in range(n_a):
                h = o.fd_step * ascale[j]
                ap, am = a.copy(), a.copy()
                ap[j] += h
                am[j] -= h
                zp0, zp1 = run(ap)
                zm0, zm1 = run(am)
                D0[:, j] = (zp0 - zm0) / (2 * h)
                D1[:, j] = (zp1 - zm1) / (2 * h)
            return D0, D1

        def rank_of(D0):
            sv = np.linalg.svd(D0 / zscale[:, None] * ascale[None, :], compute_uv=False)
            if not sv[0] > 0:
                raise ShootingError("the steering does not change the observation (D0 = 0)")
            if state_dim is None:
                return int(np.sum(sv >= sv[0] / o.max_condition)), sv
            cond = sv[0] / sv[state_dim - 1]
            if not cond <= o.max_condition:
                steered = ", ".join(dict.fromkeys(n.split("[")[0] for n in sim.steer_names))
                raise ShootingError(
                    f"steering x observation is too ill-conditioned for {state_dim} states: "
                    f"condition {cond:.3g} > max_condition = {o.max_condition:.3g} (scaled "
                    f"singular values of D0: {', '.join(f'{x:.2e}' for x in sv)}); the "
                    f"steering ({steered}) does not reach, or the outputs do not see, every "
                    f"state direction; "
                    f"use more or other inputs and outputs, or StateInjection")
            return int(state_dim), sv

        res = []
        converged = False
        for it in range(o.max_iter + 1):
            F = (z1 - z0) / zscale
            r = float(np.max(np.abs(F)))
            res.append(r)
            if not np.isfinite(r):
                raise ShootingError("FMI shooting: non-finite residual", res)
            D0, D1 = jacobian(a)
            if it == 0:
                rank_of(D0)          # raises on a hopeless conditioning at once
            if r < o.tol:
                converged = True
                break
            if it == o.max_iter:
                break
            J = (D1 - D0) / zscale[:, None] * ascale[None, :]
            dan = np.linalg.lstsq(J, -F, rcond=1.0 / o.max_condition)[0]
            a = a + dan * ascale
            z0, z1 = run(a)
            if np.max(np.abs(dan)) < o.step_tol and r < 100 * o.tol:
                res.append(float(np.max(np.abs((z1 - z0) / zscale))))
                D0, D1 = jacobian(a)
                converged = True
                break
        if not converged:
            raise ShootingError(f"FMI shooting: Newton did not converge in {o.max_iter} "
                                f"iterations (residuals {', '.join(f'{x:.2e}' for x in res)})",
                                res)
        rank, _ = rank_of(D0)
        D0n = D0 / zscale[:, None] * ascale[None, :]
        D1n = D1 / zscale[:, None] * ascale[None, :]
        Mr, s = _observed_monodromy(D0n, D1n, rank)
        mult = sort_multipliers(np.linalg.eigvals(Mr))
        sim.steer(ref, a)            # leave the simulator at t0 on the orbit
        state = sim.get_state() if keep_state else None
    except BaseException:
        try:
            sim.set_state(ref)
        finally:
            sim.free_state(ref)
        raise
    sim.free_state(ref)
    return FmiPeriodicOrbit(t0, T, a, z0, z1, tuple(sim.observation_names),
                            tuple(sim.steer_names), offsets, mult, Mr, D0, D1, s, rank,
                            res, run.n_runs, state)


def sample_orbit(sim: Simulator, state, times) -> np.ndarray:
    """Observations at ``times`` (increasing, >= the state's time) from a saved state, e.g.
    :attr:`FmiPeriodicOrbit.state`: one row per time. The simulator ends at ``times[-1]``."""
    sim.set_state(state)
    out = []
    for t in times:
        sim.advance_to(float(t))
        out.append(sim.observe())
    return np.array(out)
