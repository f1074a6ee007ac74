"""Strong-coupling macro steps of a :class:`~gearfmu.cosim.master.System`: extrapolated
inputs, iterated steps from saved FMU states, communication-step control.

Used by the master's Python loop when ``MasterOptions`` asks for any of them
(:func:`gearfmu.cosim.coupling.python_loop_reason`); the plain explicit zero-order-hold
scheme stays in the master (and its compiled loop). The numerics are in
:mod:`gearfmu.cosim.coupling`; rollback uses the master's checkpoint
(``System._checkpoint`` / ``_restore``, the states also used on ``fmi2Discard``).

One macro step ``[a, b]``, ``h = b - a`` (docs/coupling.md):

1. the coupling values ``y_a`` (the Real outputs that drive Real inputs) and a prediction
   ``p(t)`` of them over the step: held, first-order Taylor from the FMUs' output
   derivatives, or the polynomial through the last communication points;
2. every connected Real input gets, from its source's ``p``: its value at ``a`` and the slope
   ``p'(a)`` if the target FMU declares ``canInterpolateInputs``
   (``fmi2SetRealInputDerivatives``, order 1), else the mean of ``p`` over the step, held
   (``p(b)`` for an input with declared direct feedthrough to an output);
3. explicit: the FMUs step (Jacobi, or Gauss-Seidel with the already stepped sources
   interpolated linearly between ``y_a`` and their new ``y_b``);
   iterative: the FMU states at ``a`` are saved; with the iterate ``x`` (first ``p(b)``)
   the inputs are the line from ``y_a`` to ``x`` (with ``iterate_slopes``: the line with
   the end value ``x`` and end slope ``x'``, first ``p'(a)``, compared with the sources'
   output derivatives at ``b``), all FMUs step (Jacobi; or in the master's order with
   ``iteration_order = "gauss-seidel"``, later FMUs reading the new values, and only the
   sources read against the order are unknowns), the obtained ``H(x) = y_b`` is compared
   with ``x``; until ``|H(x) - x| <= tol * scale`` the states are restored and ``x`` is
   updated by the accelerator (Aitken, IQN-ILS, constant);
4. with step control the error estimate ``e = max |y_b - p(b)| / (tol_step * scale)``
   accepts (``e <= 1``) or rejects (roll back) the step and sizes the next one.
"""
from __future__ import annotations

import logging

import numpy as np

from gearfmu.cosim.coupling import IQNILS, StepController, make_accelerator, polynomial_weights
from gearfmu.cosim.errors import ConfigurationError, CouplingError, StepRejectedError

_log = logging.getLogger("gearfmu.cosim.master")

__all__ = ["CouplingStepper"]


class _Failed(Exception):
    """A try of a macro step failed: ``kind`` "discard" (with the component) or "diverged"
    (with the scaled residual)."""

    def __init__(self, kind, a, b, component=None, residual=None, iterations=0):
        super().__init__(kind)
        self.kind, self.a, self.b = kind, a, b
        self.component, self.residual, self.iterations = component, residual, iterations


class CouplingStepper:
    """The macro steps of `system` under its strong-coupling options.

    Raises
    ------
    ConfigurationError
        Iterations or step control with an FMU that cannot save its state, or step control
        with an FMU that cannot vary its communication step.
    """

    def __init__(self, system):
        o = system.options
        self.system = system
        self.options = o
        comps = system.components.values()
        self.iterative = o.coupling == "iterative"
        # iterate the value and the slope at the step's end (a line per step and input)
        self.slopes = self.iterative and o.iterate_slopes
        # FMUs stepped in order, later ones reading the new values of earlier ones
        self.sequential = (o.iteration_order if self.iterative else o.algorithm) \
            == "gauss-seidel"
        self.control = o.step_control
        if self.iterative or self.control:
            bad = [c.name for c in comps if not c.info.can_get_set_state]
            if bad:
                what = "coupling = 'iterative'" if self.iterative else "step_control"
                raise ConfigurationError(f"MasterOptions.{what.split(' ')[0]}",
                                         f"{what} restores FMU states, but FMU(s) {bad} do not "
                                         "declare canGetAndSetFMUstate")
        if self.control:
            bad = [c.name for c in comps if not c.info.can_variable_step]
            if bad:
                raise ConfigurationError("MasterOptions.step_control",
                                         f"FMU(s) {bad} do not declare "
                                         "canHandleVariableCommunicationStepSize")
        self.accelerator = make_accelerator(o.accelerator, o.relaxation, o.iqn_reuse) \
            if self.iterative else None
        self.h_min = o.step / 1000.0 if o.step_min is None else float(o.step_min)
        self.h_max = 100.0 * o.step if o.step_max is None else float(o.step_max)
        self.controller = StepController(self.h_min, self.h_max) if self.control else None
        self.h_next = float(o.step)
        # order of the prediction once the history is long enough
        self.q_full = {"hold": 0, "derivative": 1}.get(o.extrapolation, o.extrapolation_order)
        self._layout = None
        self._hist: list[tuple[float, np.ndarray]] = []  # accepted (t, y) points, last 3
        self._range = None                               # running max |y| per source
        self._noted_fallback = False

    # ------------------------------------------------------------------ layout
    def _bind(self) -> None:
        """Index the Real coupling sources and the inputs they drive in the current
        signal layout of the system."""
        s = self.system
        sources, index = [], {}
        targets = {name: [] for name in s.components}  # comp -> [(vr, source j, feedthrough)]
        conns_of = []
        for conn in s.connections:
            (sc, sv), (tc, tv) = conn.split()
            t, i = s._slots[sc, sv]
            if t != "Real":
                continue
            if (sc, sv) not in index:
                index[sc, sv] = len(sources)
                sources.append((sc, sv, i))
                conns_of.append([])
            j = index[sc, sv]
            conns_of[j].append(str(conn))
            info = s.components[tc].info
            targets[tc].append((info.variables[tv].valueReference, j,
                                info.depends_on_input(tv)))
        self.sources = sources
        self.idx = np.array([i for _, _, i in sources], dtype=np.intp)
        self.conns_of = conns_of
        self.targets = {}
        for name, lst in targets.items():
            if lst:
                c = s.components[name]
                self.targets[name] = ([vr for vr, _, _ in lst],
                                      np.array([j for _, j, _ in lst]),
                                      c.info.can_interpolate_inputs,
                                      np.array([ft for _, _, ft in lst], dtype=bool))
        # sources whose FMU gives output derivatives (extrapolation = "derivative")
        self.deriv = {}
        missing = set()
        if self.options.extrapolation == "derivative" or self.slopes:
            for j, (sc, sv, _) in enumerate(sources):
                c = s.components[sc]
                if c.info.max_output_derivative_order >= 1:
                    vrs, js = self.deriv.setdefault(sc, ([], []))
                    vrs.append(c.info.variables[sv].valueReference)
                    js.append(j)
                else:
                    missing.add(sc)
            if missing and self.slopes:
                raise ConfigurationError(
                    "MasterOptions.iterate_slopes", f"the slopes of the coupling values come "
                    f"from fmi2GetRealOutputDerivatives, but FMU(s) {sorted(missing)} declare "
                    "no output derivatives (maxOutputDerivativeOrder = 0)")
            if missing and not self._noted_fallback:
                _log.info("extrapolation = 'derivative': FMU(s) %s declare no output "
                          "derivatives (maxOutputDerivativeOrder = 0); their outputs are "
                          "extrapolated by the polynomial of order 1", sorted(missing))
                self._noted_fallback = True
            self.deriv = {k: (v[0], np.array(v[1])) for k, v in self.deriv.items()}
        # the prediction from the derivatives (iterate_slopes alone reads them at b only)
        self._predict_deriv = self.options.extrapolation == "derivative" and bool(self.deriv)
        self._all_deriv = self._predict_deriv and not missing  # no polynomial needed
        sources_of = {}
        for j, (sc, _, _) in enumerate(sources):
            sources_of.setdefault(sc, []).append(j)
        self.sources_of = {k: np.array(v) for k, v in sources_of.items()}
        # the unknowns of an iteration: with a sequential (Gauss-Seidel) iteration only the
        # sources read by an FMU stepped before (or as) them; the others reach their
        # targets as this iteration's new values
        n = len(sources)
        self.unknown = np.ones(n, dtype=bool)
        if self.iterative and self.sequential:
            pos = {name: k for k, name in enumerate(s.order)}
            self.unknown[:] = False
            for name, (_, js, _, _) in self.targets.items():
                for j in js:
                    if pos[name] <= pos[sources[j][0]]:
                        self.unknown[j] = True
        self._layout = s._layout
        self._hist = []
        self._range = None

    # ------------------------------------------------------------------ system states
    def save(self, t: float):
        """What a :class:`~gearfmu.cosim.config.SystemState` at `t` keeps of the stepper:
        the history, the value ranges, the next step size and the IQN-ILS columns kept from
        earlier steps (None if the history does not end at `t`)."""
        if not self._hist or self._hist[-1][0] != t:
            return None
        acc = self.accelerator
        old = acc.kept if isinstance(acc, IQNILS) else None
        return (t, self._layout, list(self._hist), self._range.copy(), self.h_next, old)

    def restore(self, saved, t: float) -> None:
        """Back to what :meth:`save` kept (or, without it, a history that starts at `t`)."""
        if saved is None or saved[0] != t or saved[1] is not self.system._layout:
            self._hist, self._range = [], None
            return
        _, _, hist, rng, self.h_next, old = saved
        self._hist, self._range = list(hist), rng.copy()
        if old is not None:
            self.accelerator.kept = old

    # ------------------------------------------------------------------ prediction
    def _y(self) -> np.ndarray:
        return self.system._vectors["Real"][self.idx].copy()

    def _dy(self, t: float, names, out: np.ndarray) -> None:
        """Write into `out` the first output derivatives at `t` of the coupling values of
        the components `names` that give them (fmi2GetRealOutputDerivatives)."""
        s = self.system
        for name in names:
            dv = self.deriv.get(name)
            if dv is None:
                continue
            vrs, js = dv
            c = s.components[name]
            out[js] = c.call("fmi2GetRealOutputDerivatives", t,
                             c.fmu.getRealOutputDerivatives, vrs, [1] * len(vrs))

    def _predict(self, a: float, b: float, y_a: np.ndarray):
        """``(p(b), p'(a), mean of p over [a, b], order q)`` of the coupling values."""
        o = self.options
        h = b - a
        if o.extrapolation == "hold":
            return y_a, np.zeros_like(y_a), y_a, 0
        n = o.extrapolation_order if o.extrapolation == "polynomial" else 1
        pts = self._hist[-(n + 1):]
        q = len(pts) - 1
        if q == 0 or self._all_deriv:
            slope = np.zeros_like(y_a)
            p_end, mean = y_a, y_a
        else:
            w_end, w_slope, w_mean = polynomial_weights([t for t, _ in pts], a, b)
            Y = np.array([y for _, y in pts])
            p_end, slope, mean = w_end @ Y, w_slope @ Y, w_mean @ Y
        if self._predict_deriv:
            p_end, slope, mean = p_end.copy(), slope.copy(), mean.copy()
            d = slope.copy()
            self._dy(a, self.deriv, d)
            for name, (vrs, js) in self.deriv.items():
                d_js = d[js]
                slope[js] = d_js
                p_end[js] = y_a[js] + d_js * h
                mean[js] = y_a[js] + d_js * (0.5 * h)
            q = 1
        return p_end, slope, mean, q

    # ------------------------------------------------------------------ one try
    def _write(self, a: float, names, y_a, slope, mean, end) -> None:
        """Set the connected inputs of the components `names` (all types from the master's
        vectors, then the Real coupling inputs from the prediction: value and slope for
        FMUs that interpolate inputs; else held, the mean over the step, or the value at
        the step's end `end` for inputs with direct feedthrough, so that the outputs at the
        end are consistent with it, as in the plain Gauss-Seidel scheme)."""
        s = self.system
        for name in names:
            c = s.components[name]
            c.write(a)
            tgt = self.targets.get(name)
            if tgt is None:
                continue
            vrs, js, interp, ft = tgt
            if interp:
                c.call("fmi2SetReal", a, c.fmu.setReal, vrs, y_a[js].tolist())
                c.call("fmi2SetRealInputDerivatives", a, c.fmu.setRealInputDerivatives, vrs,
                       [1] * len(vrs), slope[js].tolist())
            else:
                held = np.where(ft, end[js], mean[js]) if ft.any() else mean[js]
                c.call("fmi2SetReal", a, c.fmu.setReal, vrs, held.tolist())
            c._sent = False  # the FMU's Real inputs are not what the vectors hold

    def _step_all(self, a, b, y_a, slope, mean, end, sources_of) -> None:
        """One round: every FMU steps once over ``[a, b]`` (raises _Failed on a discard)."""
        s = self.system
        h = b - a
        comps = s.components
        nsp = False
        if self.sequential:
            y_a, slope, mean, end = y_a.copy(), slope.copy(), mean.copy(), end.copy()
            for name in s.order:
                self._write(a, [name], y_a, slope, mean, end)
                c = comps[name]
                if c.do_step(a, h, nsp):
                    raise _Failed("discard", a, b, component=c)
                c.read(b, True)
                js = sources_of.get(name)
                if js is None:
                    continue
                y_b = s._vectors["Real"][self.idx[js]]
                if self.slopes:  # later FMUs: the line with the new y_b and y'(b)
                    self._dy(b, [name], slope)
                    y_a[js] = y_b - h * slope[js]
                    mean[js] = y_b - (0.5 * h) * slope[js]
                else:  # later FMUs: the line from y_a to the new y_b
                    slope[js] = (y_b - y_a[js]) / h
                    mean[js] = 0.5 * (y_a[js] + y_b)
                end[js] = y_b
        else:
            self._write(a, list(comps), y_a, slope, mean, end)
            for c in comps.values():
                if c.do_step(a, h, nsp):
                    raise _Failed("discard", a, b, component=c)
            for c in comps.values():
                c.read(b, True)
        s.stats.substeps += 1

    def _scale(self, y_a, p_end) -> np.ndarray:
        sc = np.maximum(self._range, np.abs(p_end))
        sc[sc == 0.0] = 1.0
        return sc

    def _try(self, a: float, b: float):
        """One attempt at ``[a, b]`` from the current state at `a`; returns
        ``(iterations, scaled error estimate e, order q of the prediction)`` or raises
        _Failed (the FMUs are then somewhere in the step: the caller restores them)."""
        s = self.system
        h = b - a
        y_a = self._y()
        if not self._hist or self._hist[-1][0] != a or not np.array_equal(self._hist[-1][1],
                                                                           y_a):
            self._hist = [(a, y_a)]  # a new start (or a state of another trajectory)
        self._range = np.abs(y_a) if self._range is None else np.maximum(self._range,
                                                                            np.abs(y_a))
        p_end, slope, mean, q = self._predict(a, b, y_a)
        scale = self._scale(y_a, p_end)
        sources_of = self.sources_of
        if not self.iterative:
            self._step_all(a, b, y_a, slope, mean, p_end, sources_of)
            iterations = 1
        else:
            o = self.options
            acc = self.accelerator
            acc.start_step()
            x = p_end.copy()
            n = x.size
            if self.slopes:  # unknowns: values and (h times) slopes at b, scaled alike
                x = np.concatenate([x, h * slope])
                sc2 = np.concatenate([scale, scale])
                m = np.concatenate([self.unknown, self.unknown])
            else:
                sc2 = scale
                m = self.unknown
            snap = s._ckpt[0]
            for it in range(1, o.max_iterations + 1):
                if it > 1:
                    s._restore(snap, a)
                if self.slopes:
                    xb, xd = x[:n], x[n:] / h
                    self._step_all(a, b, xb - h * xd, xd, xb - (0.5 * h) * xd, xb,
                                   sources_of)
                    hx = self._y()
                    hd = np.zeros(n)
                    self._dy(b, self.deriv, hd)
                    hx = np.concatenate([hx, h * hd])
                else:
                    self._step_all(a, b, y_a, (x - y_a) / h, 0.5 * (y_a + x), x, sources_of)
                    hx = self._y()
                r2 = np.where(m, np.abs(hx - x) / sc2, 0.0)
                res = r2[:n] if not self.slopes else np.maximum(r2[:n], r2[n:])
                if not np.all(np.isfinite(hx)):
                    raise _Failed("diverged", a, b, residual=res, iterations=it)
                if res.max(initial=0.0) <= o.coupling_tolerance:
                    break
                if it == o.max_iterations:
                    raise _Failed("diverged", a, b, residual=res, iterations=it)
                x_new = hx.copy()  # the values that are no unknowns: as obtained
                x_new[m] = sc2[m] * acc.update(x[m] / sc2[m], hx[m] / sc2[m])
                x = x_new
            acc.end_step()
            iterations = it
        y_b = self._y()
        e = 0.0
        if self.control and y_b.size:
            e = float(np.max(np.abs(y_b - p_end) / scale)) / self.options.step_tolerance
        return iterations, e, q

    # ------------------------------------------------------------------ macro steps
    def _accept(self, b: float, iterations: int) -> None:
        y_b = self._y()
        self._hist.append((b, y_b))
        del self._hist[:-3]
        st = self.system.stats
        st.iterations += iterations

    def _raise(self, f: _Failed, attempts: int):
        s = self.system
        if f.kind == "discard":
            c = f.component
            raise StepRejectedError(c.name, f.a, f.b - f.a, attempts, c.recent_log(),
                                    f"the system is back at t = {f.a:.12g} s")
        order = np.argsort(-f.residual)
        res = {}
        for j in order:
            for conn in self.conns_of[j]:
                res[conn] = float(f.residual[j])
        raise CouplingError(f.a, f.b - f.a, f.iterations, res,
                            s.options.coupling_tolerance)

    def _macro(self, a: float, b: float, depth: int) -> int:
        """Fixed-grid macro step ``[a, b]`` with halving on discard (and on non-convergence
        if asked); returns the iterations of its last sub-step."""
        s = self.system
        rollback = s.can_rollback and (self.iterative or s.options.max_rejections > 0)
        if rollback:
            s._checkpoint(a)
        try:
            it, _, _ = self._try(a, b)
        except _Failed as f:
            if not rollback:
                err = StepRejectedError(f.component.name, a, b - a, 1,
                                        f.component.recent_log(), "cannot roll back")
                s._failed = err
                raise err from None
            s._restore(s._ckpt[0], a)
            halve = f.kind == "discard" or s.options.on_no_convergence == "halve"
            if not halve or depth >= s.options.max_rejections:
                self._raise(f, depth + 1)
            s.stats.rejections += 1
            m = a + 0.5 * (b - a)
            self._macro(a, m, depth + 1)
            return self._macro(m, b, depth + 1)
        self._accept(b, it)
        return it

    def _controlled(self, a: float, t_end: float) -> tuple[float, int]:
        """One accepted controlled step from `a` towards `t_end`; returns its end and its
        iterations."""
        s = self.system
        ctrl = self.controller
        attempts = 0
        s._checkpoint(a)
        while True:
            attempts += 1
            h = min(self.h_next, t_end - a)
            if t_end - (a + h) < 1e-3 * h:  # do not leave a sliver before t_end
                h = t_end - a
            b = t_end if h == t_end - a else a + h
            try:
                it, e, q = self._try(a, b)
            except _Failed as f:
                s._restore(s._ckpt[0], a)
                if h <= self.h_min * (1 + 1e-12) or attempts > 50:
                    self._raise(f, attempts)
                s.stats.coupling_rejections += 1
                self.h_next = max(self.h_min, 0.5 * h)
                continue
            if q < self.q_full:
                # start-up (or after a jump in time): the predictor lacks the history of its
                # full order, and its larger error says nothing of the scheme's; keep h
                self._accept(b, it)
                return b, it
            h_prop = ctrl.propose(h, e, q)
            if ctrl.accept(h, e):
                if b < t_end or h >= self.h_next:  # a shortened last step keeps h_next
                    self.h_next = h_prop
                self._accept(b, it)
                return b, it
            s._restore(s._ckpt[0], a)
            s.stats.coupling_rejections += 1
            self.h_next = h_prop

    def run_until(self, t: float) -> None:
        """Advance the system to `t` (the master's ``_run_until`` has checked `t`)."""
        s = self.system
        g = s.grid
        if self._layout is not s._layout:
            self._bind()
        if self.control:
            while t - s.time > g.snap:
                a = s.time
                b, it = self._controlled(a, t)
                s.stats.steps += 1
                s._k += 1
                s.time = b
                s._on_grid = True
                s._last_step = (b - a, it)
                s._sample()
            return
        while True:
            b = g.time(s._k + 1)
            on_grid = True
            if b > t + g.snap:
                if t - s.time <= g.snap:
                    return
                bad = [c.name for c in s.components.values() if not c.info.can_variable_step]
                if bad:
                    raise ConfigurationError(
                        f"step_to({t!r})", f"{t!r} s is not on the grid t0 + k h and FMU(s) "
                        f"{bad} cannot handle a variable communication step")
                b, on_grid = t, False
            a = s.time
            it = self._macro(a, b, 0)
            s.stats.steps += 1
            if on_grid:
                s._k += 1
            s.time = b
            s._on_grid = on_grid
            s._last_step = (b - a, it)
            s._sample()
            if not on_grid:
                return
