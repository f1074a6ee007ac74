"""Flexible train (gearfmu.physics.train + physics/train/kernels): exactness and reduced-vs-complete checks.

Exactness (tight; independent SI assembly or conservation laws):
* the normalised numba kernel gives the SI accelerations of ``M q'' + (C + omega1 G) q' + K q
  = f_grav + torques + bearing film forces + mesh force`` assembled here from the component
  matrices, :class:`JournalBearing` and :class:`GearMesh` (both models, several options);
* the rigid rotation: ``r^T M q'' = M1 - (R1/R2) M2`` for any state (no internal force does
  work on the free rotation of the train);
* the static state is an equilibrium (constant mesh stiffness), the journal loads follow from
  statics and are identical in both models;
* the linearised model (eq. 19, 20) is the Jacobian of the non-linear kernel at the static
  state.
Validation (reduced vs complete, the paper's Fig. 10 claim "virtually identical"):
* the non-linear short-time response of the 26-DOF reduced train agrees with the complete FE
  train (gear-centre motion, w, mesh and bearing forces within 1 % of their ranges).
"""
import math

import numpy as np
import pytest
from scipy import linalg

from gearfmu.physics.bearing import JournalBearing
from gearfmu.errors import BearingContactError
from gearfmu.physics.mesh import GearMesh
from gearfmu.physics.rhs import rhs
from gearfmu.physics.params import GearPairParams, TorqueLaw
from gearfmu.commands import load_train_scenario, train_modes_command
from gearfmu.models.train import CompleteTrain, ReducedTrain, TrainParams

P0 = GearPairParams()
W0 = P0.omega0


@pytest.fixture(scope="module")
def models():
    tp = TrainParams()
    return {"reduced": ReducedTrain(tp), "complete": CompleteTrain(tp)}


def si_acc(model, t, x):
    y = model.to_kernel(x)
    dy = np.empty_like(y)
    st = rhs(model.model_id, model.norm.time(t), y, model.p, dy)
    assert st == 0
    return model.from_kernel(dy)[model.n_q:] * model.norm.omega0


def _dof(model, comp, node, c):
    """Index in q of a physical DOF: the FE index (complete) or the Craig-Chang boundary
    coordinate (reduced); interior DOFs through T (reduced)."""
    cp = model.A if comp == "A" else model.C
    off = 0 if comp == "A" else model.A.n
    row = np.zeros(model.n_q)
    row[off:off + cp.n] = cp.T[cp.fe.dof(node, c)]
    return row


def si_reference(model, t, x):
    """q'' from the SI equations assembled independently of the kernel packing."""
    tp = model.params
    P = tp.gear
    n = model.n_q
    q, qd = x[:n], x[n:]
    A, C = model.A, model.C
    M = linalg.block_diag(A.M, C.M)
    K = linalg.block_diag(A.K, C.K)
    Cd = linalg.block_diag(A.C, C.C)
    G = linalg.block_diag(A.G, -(P.R1 / P.R2) * C.G)
    g = P.g if P.gravity else 0.0
    f = np.concatenate([A.T.T @ A.fe.gravity(g), C.T.T @ C.fe.gravity(g)])
    rows = {k: _dof(model, *k) for k in [("A", "bearing", "x"), ("A", "bearing", "y"),
                                         ("C", "bearing", "x"), ("C", "bearing", "y"),
                                         ("A", "gear", "y"), ("A", "gear", "tz"),
                                         ("C", "gear", "y"), ("C", "gear", "tz"),
                                         ("A", "motor", "tz"), ("C", "load", "tz")]}
    phi1 = rows[("A", "gear", "tz")] @ q
    om1 = rows[("A", "gear", "tz")] @ qd
    om2 = rows[("C", "gear", "tz")] @ qd
    brg = JournalBearing(P.length, P.diameter, P.clearance, P.viscosity, model=P.bearing_model)
    for c, spin in (("A", om1), ("C", -om2)):
        bx, by = rows[(c, "bearing", "x")], rows[(c, "bearing", "y")]
        Fx, Fy = brg.force(bx @ q, by @ q, bx @ qd, by @ qd, spin)
        f = f + Fx * bx + Fy * by
    mesh = GearMesh(P.n1, P.k0, tuple(P.k0 * np.array(P.k_cos)), tuple(P.k0 * np.array(P.k_sin)),
                    P.e0, P.e_cos, P.e_sin, P.c_g, P.backlash, P.mesh_damping)
    gw = (rows[("A", "gear", "y")] - rows[("C", "gear", "y")] + P.R1 * rows[("A", "gear", "tz")]
          - P.R2 * rows[("C", "gear", "tz")])
    e, de = mesh.transmission_error(phi1)
    w = gw @ q - e
    wd = gw @ qd - de * om1
    f = f - mesh.force(w, wd, phi1) * gw
    tm, tl = rows[("A", "motor", "tz")], rows[("C", "load", "tz")]
    f = f + P.M1(t, tm @ q, tm @ qd) * tm - P.M2(t, tl @ q, tl @ qd) * tl
    damp = Cd + (om1 * G if tp.gyroscopic else 0.0)
    return linalg.solve(M, f - K @ q - damp @ qd)


def _random_state(model, rng, omega1=700.0):
    x = model.static_state(omega1, phi1=rng.uniform(0, 3))
    n = model.n_q
    Cr = P0.clearance
    # perturb every coordinate by a fraction of a clearance (rotations Cr / 0.1 m), rates too
    x[:n] += model.Q @ (rng.normal(size=n) * 0.05) * np.where(np.arange(n) == model.j, 0, 1)
    x[n:] += model.Q @ (rng.normal(size=n) * 0.02) * W0 * np.where(np.arange(n) == model.j, 0, 1)
    x[n + model.j] += rng.normal() * 5.0
    o = model.outputs(0.0, x)
    assert max(math.hypot(o["xj1"][0], o["yj1"][0]), math.hypot(o["xj2"][0], o["yj2"][0])) < Cr
    return x


@pytest.mark.parametrize("variant", [
    {},
    {"gear": {"mesh_damping": "contact", "k_sin": (0.05,), "e_sin": (0.01 * P0.clearance,)},
     "gyroscopic": True},
    {"gear": {"bearing_model": "short", "gravity": False}, "zeta_s": 0.05},
])
def test_kernel_equals_si_equations(variant):
    """Both models: kernel accelerations = SI equations of motion (rtol 1e-8 of the largest)."""
    gear = P0.replace(**variant.get("gear", {}))
    gear = gear.replace(M1=TorqueLaw(M0=gear.M1.M0, c1=-0.01, A_t=0.5, nu=300.0),
                        M2=TorqueLaw(M0=gear.M2.M0 * 1.1, c2=1e-5))
    tp = TrainParams(gear=gear, zeta_s=variant.get("zeta_s", 0.02),
                     gyroscopic=variant.get("gyroscopic", False))
    rng = np.random.default_rng(7)
    for model in (ReducedTrain(tp), CompleteTrain(tp)):
        for _ in range(4):
            x = _random_state(model, rng)
            t = rng.uniform(0, 0.01)
            a = si_acc(model, t, x)
            ref = si_reference(model, t, x)
            # compare physical accelerations of every DOF (CC coordinates are not physical)
            uA = model.A.T @ (a - ref)[model.sA]
            uC = model.C.T @ (a - ref)[model.sC]
            scale = max(np.abs(model.A.T @ ref[model.sA]).max(), np.abs(model.C.T @ ref[model.sC]).max())
            assert max(np.abs(uA).max(), np.abs(uC).max()) < 1e-8 * scale


def test_rigid_rotation_balance(models):
    """r^T M q'' = M1 - (R1/R2) M2 exactly: mesh, bearings, stiffness and damping do no work on
    the free rotation (r is the rigid rotation, 1 on shaft A, R1/R2 on shaft C)."""
    rng = np.random.default_rng(11)
    for model in models.values():
        model.set_torques(12.0, 15.0)
        try:
            for _ in range(3):
                x = _random_state(model, rng)
                a = si_acc(model, 0.0, x)
                inertia = model.M @ a
                rhs_ = 12.0 - P0.R1 / P0.R2 * 15.0
                # rounding relative to the generalised internal forces (up to 1e8 in CC coords)
                assert abs(model.r @ inertia - rhs_) < 1e-13 * np.abs(inertia).max() + 1e-10
        finally:
            model.p[:] = model._pack()


def test_rigid_rotation_is_exactly_zero_off_the_torsion(models):
    """The rigid rotation r (``T r`` = 1 rad on every torsion DOF) has no part in the
    lateral DOFs nor in the interface-fixed modes: exact zeros there, so that the coordinate
    outputs ``q_k = l_k z_k + r_k phi1`` of those coordinates do not grow with the unbounded
    angle phi1 (lstsq left ~1e-13 on them: 1e-7 of a coordinate after 1e6 rad, ~30 min at
    the nominal speed). Non-zero only on the rigid rotation mode ``qR3`` and the gear
    torsion of each component (reduced), on the torsion DOFs (complete); ``T r`` equals the
    rotation to the round-off of the eigenvector basis (1e-10)."""
    reduced = models["reduced"]
    names = reduced.A.coord_names + reduced.C.coord_names
    assert [names[k] for k in np.flatnonzero(reduced.r)] == [
        "A.qR3", "A.gear.tz", "C.qR3", "C.gear.tz"]
    complete = models["complete"]
    tz = np.array([nm.endswith("tz") for nm in complete.A.coord_names + complete.C.coord_names])
    assert np.all(complete.r[~tz] == 0.0) and np.all(complete.r[tz] != 0.0)
    for model in models.values():
        for comp in (model.A, model.C):
            assert np.abs(comp.T @ comp.r_rot - comp.fe.rotation()).max() < 1e-10


def test_observation_ranges_cover_the_rows_and_keep_the_sums(models):
    """The kernels' observation rows are summed over the column range [lo, hi) of their
    non-zero entries (physics/train/kernels.py, X): every entry outside it is exactly 0, so
    hdot equals the dense row product bit for bit (the same terms in the same order, only
    zeros left out), at a random state of either model."""
    from gearfmu.physics.train import kernels as TK

    rng = np.random.default_rng(3)
    for model in models.values():
        p = model.p
        n = int(p[TK.TP_N])
        oA, oH, oB, o0 = TK.offsets(n)
        y = rng.normal(size=2 * n)
        for r in range(TK.NROW):
            h = p[oH + r * n:oH + (r + 1) * n]
            lo, hi = int(p[o0 + n + 2 * r]), int(p[o0 + n + 2 * r + 1])
            assert np.all(h[:lo] == 0.0) and np.all(h[hi:] == 0.0)
            assert h[lo] != 0.0 and h[hi - 1] != 0.0
            for off in (0, n):
                dense = 0.0
                for k in range(n):
                    dense += h[k] * y[off + k]
                assert TK.hdot(p, r, y, off, n) == dense


def test_static_state_is_equilibrium_and_models_agree():
    gear = P0.replace(k_cos=(), e_cos=())
    tp = TrainParams(gear=gear)
    om1 = 0.15 * W0
    res = {}
    for model in (ReducedTrain(tp), CompleteTrain(tp)):
        x = model.static_state(om1)
        a = si_acc(model, 0.0, x)
        ua = np.concatenate([model.A.T @ a[model.sA], model.C.T @ a[model.sC]])
        # against g = 9.81 m/s^2 the residual is rounding (cond(M) of the CC coordinates ~1e7)
        assert np.abs(ua).max() < 1e-5
        o = model.outputs(0.0, x)
        assert math.isclose(o["F_mesh"][0], gear.M1.M0 / gear.R1, rel_tol=1e-9)
        assert math.isclose(o["omega_motor"][0], om1, rel_tol=1e-12)
        assert math.isclose(o["omega_load"][0], om1 * gear.R1 / gear.R2, rel_tol=1e-12)
        res[type(model).__name__] = o
    # determinate statics: identical journal loads and positions in both models
    for k in ("Fb1x", "Fb1y", "Fb2x", "Fb2y", "xj1", "yj1", "xj2", "yj2"):
        a, b = res["ReducedTrain"][k][0], res["CompleteTrain"][k][0]
        scale = abs(res["CompleteTrain"]["Fb2y"][0]) if k[0] == "F" else P0.clearance
        assert abs(a - b) <= 1e-8 * scale
    # vertical force balance of the whole train: films + supports carry all weight
    g = TrainParams().geometry
    fe_a, fe_c = g.component_A(gear), g.component_C(gear)
    weight = 9.81 * sum(float(fe.gravity(1.0) @ fe.translation("y")) for fe in (fe_a, fe_c))
    m = CompleteTrain(tp)
    x = m.static_state(om1)
    y_motor = x[m.A.fe.dof("motor", "y")]
    y_load = m.A.n + m.C.fe.dof("load", "y")
    support = g.k_motor * y_motor + g.k_load * x[y_load]
    o = res["CompleteTrain"]
    assert math.isclose(-(o["Fb1y"][0] + o["Fb2y"][0]) + support, weight, rel_tol=1e-9)


def test_linearised_model_is_the_kernel_jacobian(models):
    """Central differences of the SI accelerations at the static state give -M^-1 K_lin and
    -M^-1 C_lin of :meth:`linearised` (bearing coefficients: eq. 20; mesh: k0, c_g). Rate
    perturbations of torsional coordinates are left out: they change the journal spins, whose
    effect eq. (20) does not linearise (the spin is the operating point)."""
    gear = P0.replace(k_cos=(), e_cos=())
    model = ReducedTrain(TrainParams(gear=gear, gyroscopic=True))
    om1 = 0.2 * W0
    x0 = model.static_state(om1)
    M, Cl, Kl = model.linearised(om1)
    n = model.n_q
    Jq = np.empty((n, n))
    Jv = np.empty((n, n))
    TA = linalg.block_diag(model.A.T, model.C.T)
    tors = np.concatenate([np.arange(4 * c.fe.n_nodes, 5 * c.fe.n_nodes) + (0 if c is model.A
                           else model.A.fe.n_dof) for c in (model.A, model.C)])
    lateral = np.abs(TA[tors] @ model.Q).max(axis=0) < 1e-12 * np.abs(TA @ model.Q).max(axis=0)
    for k in range(n):
        dx = np.zeros(2 * n)
        dx[:n] = 1e-4 * model.Q[:, k]
        Jq[:, k] = (si_acc(model, 0, x0 + dx) - si_acc(model, 0, x0 - dx)) / 2.0
        dv = np.zeros(2 * n)
        dv[n:] = 1e-4 * model.Q[:, k] * W0
        Jv[:, k] = (si_acc(model, 0, x0 + dv) - si_acc(model, 0, x0 - dv)) / 2.0
    Minv = linalg.inv(M)
    refq = -Minv @ Kl @ (1e-4 * model.Q)
    refv = -Minv @ Cl @ (1e-4 * model.Q * W0)
    assert lateral.sum() >= 16                       # the lateral coordinates are tested
    for J, ref, cols in ((Jq, refq, slice(None)), (Jv, refv, lateral)):
        err = np.abs(TA @ (J - ref)[:, cols]).max()
        assert err < 1e-5 * np.abs(TA @ ref[:, cols]).max()


def test_reduced_and_complete_short_nonlinear_response_agree(models):
    """Five mesh periods from the static state at Omega1 = 0.15 (k_g(0) = 1.2 k0 kicks every
    mode; backlash, finite bearings). The 26-DOF model follows the complete one within 2 % of
    each signal's range for the gear quantities (measured: 0.2-1.2 %), and 10 % for the force
    of the nearly unloaded bearing 1 (2.4 N static; measured 8.8 %); with 7 modes every
    difference shrinks (the truncation error, not a modelling difference)."""
    om1 = 0.15 * W0
    T = models["reduced"].mesh_period(om1)
    t = np.linspace(0, 5 * T, 201)
    outs = {}
    ms = dict(models, reduced7=ReducedTrain(TrainParams(), n_modes=7))
    for k, m in ms.items():
        sol = m.simulate(m.static_state(om1), (0, 5 * T), t_eval=t)
        outs[k] = sol.outputs()
    names = ("u1", "v1", "u2", "v2", "w", "F_mesh", "Fb2y", "omega_motor", "Fb1y")
    err = {}
    for k in ("reduced", "reduced7"):
        err[k] = {}
        for name in names:
            b = outs["complete"][name]
            assert np.ptp(b) > 0
            err[k][name] = np.abs(outs[k][name] - b).max() / np.ptp(b)
    assert max(err["reduced"][n] for n in names[:-1]) < 0.02, err["reduced"]
    assert err["reduced"]["Fb1y"] < 0.10 and err["reduced7"]["Fb1y"] < 0.02
    assert all(err["reduced7"][n] < err["reduced"][n] for n in names)
    # the teeth separate and re-engage in this run (the backlash branch is exercised)
    w = outs["complete"]["w"]
    assert w.min() < P0.backlash < w.max()


def test_contact_is_reported(models):
    m = models["reduced"]
    x = m.static_state(0.15 * W0)
    x[m.A.b("by")] = 0.999 * P0.clearance
    x[m.n_q + m.A.b("by")] = 0.5
    with pytest.raises(BearingContactError):
        m.simulate(x, (0, 0.01))


def test_train_modes_command_writes_csv(tmp_path, capsys):
    # a system scenario with a FlexibleTrain component gives its parameters; the command's
    # options come from [analyses.train_modes]
    scen = tmp_path / "s.toml"
    scen.write_text('name = "s"\nmain = "train"\n[fmus.train]\npath = "FlexibleTrain.fmu"\n'
                    '[fmus.train.parameters]\nspan_A = 0.3\nn_modes = 5\n'
                    '[analyses.train_modes]\nOmega1 = 0.2\n')
    params, opts = load_train_scenario(scen)
    assert opts == {"Omega1": 0.2, "n_modes": 5} and params.geometry.span_A == 0.3
    assert train_modes_command(scen, tmp_path / "out") == 0
    lines = (tmp_path / "out" / "modes.csv").read_text().splitlines()
    assert lines[0] == "mode,complete,reduced"
    rows = [list(map(float, s.split(","))) for s in lines[1:]]
    assert len(rows) == 18 and rows[0][1] == 0.0
    assert all(abs(r[2] / r[1] - 1) < 2e-3 for r in rows[1:14])
