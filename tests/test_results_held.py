"""The integrator's results held to the last bit across refactorings of gearfmu.integrate
(issue 21: physics below integration, one integrator core).

The expected values are not physics: they are SHA-256 digests (first 24 hex digits) of the
float64 arrays the integrators produced on the code before the integrator core was shared
(commit c3ef8c6), and the code after it must reproduce them bit for bit where the algorithm
is unchanged: the nominal run (DOP853, dense and cubic outputs, Poincare sections), the
rattling five-DOF run (switching surfaces), the Floquet multipliers by the variational
DOP853 (with and without saltation), the onset speed. (Their physics is checked elsewhere:
tests/test_integrator.py, test_variational.py, test_analysis_linearised.py.) Radau IIA is
held at a tolerance where its switching-surface root finder was unified with DOP853's (see
the tests below). A digest changes on any change of a bit: a refactoring that changes one
must say why and record the new digest with the reason.
"""
import hashlib

import numpy as np
import pytest

from gearfmu import GearPair5, GearPair6, ReducedTrain, TrainParams
from gearfmu.analysis.family import ParameterFamily
from gearfmu.analysis.linearised import onset_speed
from gearfmu.analysis.shooting import shoot
from gearfmu.physics.params import GearPairParams

P = GearPairParams()


def _digest(*arrays):
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a)).tobytes())
    return h.hexdigest()[:24]


def test_nominal_run_gearpair6_bit_for_bit():
    """GearPair6 at Omega1 = 0.15 (the nominal scenario's speed) from the static state over
    60 mesh periods: 241 dense outputs and the mesh-phase Poincare sections."""
    m6 = GearPair6(P)
    om = 0.15 * P.omega0
    T = 2 * np.pi / (P.n1 * om)
    sol = m6.simulate(m6.static_state(om), (0, 60 * T), n_out=241, event=m6.mesh_section_event())
    assert sol.stats == {"n_accepted": 426, "n_rejected": 85, "n_fev": 7171, "n_events": 59}
    assert _digest(sol.x, sol.t_events, sol.x_events) == "4973479016bc5fd7eca83e70"


def test_nominal_run_cubic_outputs_bit_for_bit():
    """The FMUs' path: advance_sampled with cubic Hermite outputs and section events."""
    m6 = GearPair6(P)
    om = 0.15 * P.omega0
    T = 2 * np.pi / (P.n1 * om)
    it = m6.integrator(m6.static_state(om))
    tau = np.linspace(0, m6.norm.time(20 * T), 97)
    st, y, te, ye, _ = it.advance_sampled(float(tau[-1]), tau, m6.mesh_section_event(), cubic=True)
    assert st == 0
    assert _digest(y, te, ye, [it.h, it.t]) == "d268c57fafbfff4bbf3be0a0"


def test_rattling_gearpair5_bit_for_bit():
    """GearPair5 at Omega1 = 0.06 (tooth separation: the backlash switching surfaces are
    crossed, located and restarted on) over 80 mesh periods."""
    m5 = GearPair5(P, omega1=0.06 * P.omega0)
    sol = m5.simulate(m5.static_state(), (0, 80 * m5.mesh_period), n_out=321)
    assert (sol.stats["n_accepted"], sol.stats["n_rejected"]) == (798, 238)
    assert _digest(sol.x) == "4a128fb1265f98497fb0985b"


@pytest.mark.parametrize("damping, digest", [("linear", "48d94eb78dc9fc6c030f7e9e"),
                                             ("contact", "049599374484afb1b4e326b2")])
def test_floquet_multipliers_bit_for_bit(damping, digest):
    """Shooting at Omega1 = 0.06 with the variational monodromy (DOP853 on the augmented
    system; with damping only in contact the saltation matrices are applied).

    The digests moved once on purpose, with issue 22's fix (the variational step control
    covers Phi as well as the state: twice the steps on this orbit, the multipliers equal to
    the earlier ones within 1e-10, tests/test_floquet_monodromy.py holds them against the
    flow); c3ef8c6 gave 6e47f9317b51a564a667a5e8 / 5158327a94345d18321e5f19. Recorded on the
    merge of the fix with the shared integrator core, which left DOP853 itself bit for bit."""
    orb = shoot(ParameterFamily(P.replace(mesh_damping=damping)), 0.06, transient=30)
    assert _digest(orb.y0, orb.monodromy, orb.multipliers) == digest


def test_onset_speed_bit_for_bit():
    """The linearised onset of the nominal set in (0.005, 0.4) (no integrator involved: it
    guards the model classes' move)."""
    assert onset_speed(P, (0.005, 0.4)).hex() == "0x1.2a6906689714bp-4"


#: GearPair5 at Omega1 = 0.06 integrated by Radau IIA over 30 mesh periods: the state at the
#: end (kernel units) on commit c3ef8c6, before the integrator core was shared
RADAU5_END = np.array([3.1142483893315365e-01, -3.1920154188572958e-01, 1.2367440705426795e+00,
                       2.7178304347283422e-01, 9.1886987731490999e-01, -1.2983799348696500e-04,
                       -8.5195099381511659e-03, -2.5601306926877405e-02, -4.1154833798222643e-04,
                       -5.9235460878157833e-04])
#: digest of the 61 outputs with the shared root finder (was 0b7ecc48380206b659e3cf7e)
RADAU5_DIGEST = "c238f45d23b03971138290b4"


def test_rattling_gearpair5_radau():
    """Radau IIA through the tooth separations of the rattling orbit. Sharing the switching
    root finder with DOP853 changed how its Illinois iteration starts when the first scan
    sample is already past the surface (the margin at x = 0 enters as 0, a bisection step
    first, where Radau's copy evaluated it): the root is located to the same bracket of 4e-16
    of the step either way, so the steps, Jacobians, factorisations and Newton iterations are
    the same and the states differ by the propagated last bits. Bound: a tenth of the run's
    tolerance (rtol = atol = 1e-9 in clearances); measured 8.9e-13 over the 61 outputs (the
    same order at Omega1 = 0.04 and 0.1), 2.3e-13 at the end."""
    m5 = GearPair5(P, omega1=0.06 * P.omega0)
    it = m5.integrator(m5.static_state(), method="radau5")
    tend = m5.norm.time(30 * m5.mesh_period)
    r = it.advance(tend, np.linspace(0, tend, 61))
    assert r.ok and (r.n_accepted, r.n_rejected) == (1294, 65)
    assert list(it.radau_stats) == [244, 802, 2703, 57]      # Jacobians, LUs, Newton, redone
    assert np.max(np.abs(r.y_out[-1] - RADAU5_END)) < 1e-10
    assert _digest(r.y_out, [it.h]) == RADAU5_DIGEST


#: ReducedTrain (Radau IIA, the method "auto" takes) at Omega1 = 0.15 from the static state
#: over 10 mesh periods: the section times [s] and the digest of outputs and sections.
#: The digest moved once, with the rigid rotation made exactly zero off the torsion
#: coordinates (2026-12-25): the outputs q_k changed by exactly the r_k phi1 and r_k omega1
#: that the round-off entries r_k ~ 6e-15 had added (A.qE1: 1.16e-14 of 2.3e-9, its speed
#: 3.7e-12 of 2.2e-6); the section times stayed within 1e-17 s. It moved again with the
#: sparse factorisation of the Newton matrices (_radau5_linalg, no row interchanges, so other
#: round-off; 2026-12-25): the same 606 + 53 steps and 4249 right-hand sides, the 41 outputs
#: and 9 section states within 3.2e-11 of each output's peak-to-peak range (the run's rtol
#: is 1e-9), the section times within 8.3e-18 s
TRAIN_T_EVENTS = np.array([0.00031347501713039, 0.00062694656677255, 0.00094037187996568,
                           0.00125376452356457, 0.00156716653571796, 0.00188060862380016,
                           0.00219406846459139, 0.00250751437741492, 0.00282093939262587])
TRAIN_DIGEST = "b706ba137ac57075d42e448d"


def test_reduced_train_radau_sections():
    tr = ReducedTrain(TrainParams())
    om = 0.15 * P.omega0
    T = tr.mesh_period(om)
    sol = tr.simulate(tr.static_state(om), (0, 10 * T), n_out=41, event=tr.mesh_section_event())
    assert sol.stats["n_events"] == 9
    assert np.allclose(sol.t_events, TRAIN_T_EVENTS, rtol=0, atol=1e-17)   # 14 digits printed
    assert _digest(sol.x, sol.t_events, sol.x_events) == TRAIN_DIGEST
