"""Gear mesh kernels (eqs. 7-10): exactness against closed forms and finite differences."""
import math

import numpy as np
import pytest

from gearfmu.errors import ParameterError
from gearfmu.physics.mesh import DAMPING_CONTACT, DAMPING_LINEAR, GearMesh, dead_zone, fourier, mesh_force


def test_dead_zone_is_the_papers_backlash_function():
    b = 1.3
    for w, f in ((2.0, 0.7), (1.3, 0.0), (0.4, 0.0), (-1.3, 0.0), (-2.5, -1.2)):
        assert dead_zone(w, b) == pytest.approx(f, abs=1e-15)
    assert dead_zone(0.37, 0.0) == 0.37          # b = 0: linear mesh, eq. (19)


def test_fourier_derivatives_match_finite_differences():
    """d/dtheta and d2/dtheta2 of the series are exact: central differences (h = 1e-5)
    agree to 1e-8 relative."""
    cc = np.array([0.2, -0.1, 0.05]); cs = np.array([0.03, 0.0, -0.02])
    h = 1e-5
    for th in np.linspace(0, 7, 23):
        f, df, ddf = fourier(th, 1.0, cc, cs, 3)
        fp = fourier(th + h, 1.0, cc, cs, 3)[0]
        fm = fourier(th - h, 1.0, cc, cs, 3)[0]
        assert df == pytest.approx((fp - fm) / (2 * h), rel=1e-8, abs=1e-10)
        assert ddf == pytest.approx((fp - 2 * f + fm) / h ** 2, rel=1e-4, abs=1e-5)
        expect = 1 + sum(cc[k] * math.cos((k + 1) * th) + cs[k] * math.sin((k + 1) * th) for k in range(3))
        assert f == pytest.approx(expect, rel=1e-14)


def test_mesh_force_and_contact_only_damping():
    """Eq. (9); with the Fig. 9(b) option the damping vanishes while |w| < b."""
    kg, b, c = 1e8, 1e-4, 2e3
    assert mesh_force(1.5e-4, 0.1, kg, b, c, DAMPING_LINEAR) == pytest.approx(c * 0.1 + kg * 0.5e-4)
    assert mesh_force(0.5e-4, 0.1, kg, b, c, DAMPING_LINEAR) == pytest.approx(c * 0.1)
    assert mesh_force(0.5e-4, 0.1, kg, b, c, DAMPING_CONTACT) == 0.0
    assert mesh_force(-1.5e-4, 0.1, kg, b, c, DAMPING_CONTACT) == pytest.approx(c * 0.1 - kg * 0.5e-4)


def test_gear_mesh_si_api():
    m = GearMesh(n1=32, k0=1e8, k_cos=(2e7,), e_cos=(3e-6,), c_g=2e3, b=1e-4)
    phi = 0.01
    assert m.stiffness(phi) == pytest.approx(1e8 + 2e7 * math.cos(32 * phi))
    e, de = m.transmission_error(phi)
    assert e == pytest.approx(3e-6 * math.cos(32 * phi))
    assert de == pytest.approx(-32 * 3e-6 * math.sin(32 * phi))
    w = m.dynamic_transmission_error(phi, 0.005, 1e-5, -2e-5, 0.075, 0.15)
    assert w == pytest.approx(0.075 * phi - 0.15 * 0.005 + 1e-5 + 2e-5 - e)


@pytest.mark.parametrize("kw,name", [({"k0": -1.0}, "k0"), ({"b": -1e-6}, "b"), ({"c_g": -1.0}, "c_g"),
                                     ({"n1": 0}, "n1"), ({"damping": "sometimes"}, "damping"),
                                     ({"k_cos": (1.2e8,)}, "k_cos")])
def test_gear_mesh_rejects_bad_parameters(kw, name):
    args = dict(n1=32, k0=1e8)
    args.update(kw)
    with pytest.raises(ParameterError, match=name):
        GearMesh(**args)
