"""Shaft FMU: a massless torsional shaft or coupling between two flanges (docs/drivetrain.md).

Inputs: the rotation and speed of both flanges, ``phi_a, omega_a`` (the driving end: gear 2
of the stage before, its ``phi2, omega2``) and ``phi_b, omega_b`` (the driven end: gear 1 of
the stage after, its ``phi1, omega1``), each in its own gear's sense (docs/physics.md
section 1.2). Output: the shaft torque (docs/drivetrain.md eq. 1)

``T = k_t (phi_a - phi_b - Delta0) + c_t (omega_a - omega_b)``

positive when it resists flange a (the stage before's ``M2``) and drives flange b (the
stage after's ``M1``), with direct feedthrough. During initialisation the output is
``T_start``: the gear pairs compute their static equilibria from the torque inputs they
see then, and ``Delta0`` (the relative angle of the unstrained shaft) is chosen so that eq.
(1) gives ``T_start`` at the start state (``gearfmu.scenario.chain`` computes both).

Stiffness: ``k_t`` given (``stiffness_from = 1``) or ``G pi d^4 / (32 L)`` from the shear
modulus, diameter and length of a solid shaft (``2``, eq. 2). Damping: ``c_t`` given
(``damping_from = 1``) or ``2 zeta_t sqrt(k_t J_ref)`` from a damping ratio (``2``, eq. 3).
The defaults: a steel shaft of 50 mm diameter and 300 mm length, 1 % damping on the
driven gear of the nominal gear pair.
"""
from gearfmu.fmi import input_, output, parameter
from gearfmu.fmi.shell import KernelSlave
from gearfmu.physics.chain.kernels import ratio_damping, torsional_stiffness
from gearfmu.physics.params import GearPairParams
from gearfmu.physics.train.shaft import STEEL

GIVEN, FROM_GEOMETRY, FROM_RATIO = 1, 2, 2
_D, _L = 0.05, 0.3
_KT = float(torsional_stiffness(STEEL.G, _D, _L))
_J_REF = GearPairParams().I2


def shaft_constants(stiffness_from, k_t, G, d, L, damping_from, c_t, zeta_t, J_ref):
    """(k_t, c_t) [N m/rad, N m s/rad] of the parameter values (eqs. 2, 3)."""
    k = k_t if stiffness_from == GIVEN else torsional_stiffness(G, d, L)
    c = c_t if damping_from == GIVEN else ratio_damping(zeta_t, k, J_ref)
    return k, c


class Shaft(KernelSlave):
    """Massless torsional shaft: T = k_t (phi_a - phi_b - Delta0) + c_t (omega_a - omega_b)."""

    native_adapter = "gearfmu.fmus._native_shaft:shaft_adapter"

    description = "Massless torsional shaft or coupling between two flanges (spring-damper)"
    _FT = ("phi_a", "omega_a", "phi_b", "omega_b")
    variables = (
        input_("phi_a", "Angle", start=0.0, description="Rotation of flange a (driving end)"),
        input_("omega_a", "AngularVelocity", start=0.0, description="Speed of flange a"),
        input_("phi_b", "Angle", start=0.0, description="Rotation of flange b (driven end)"),
        input_("omega_b", "AngularVelocity", start=0.0, description="Speed of flange b"),
        output("T", "Torque", depends_on=_FT,
               description="Shaft torque, resisting at flange a and driving flange b "
                           "(T_start during initialisation)"),
        output("twist", "Angle", depends_on=("phi_a", "phi_b"),
               description="Elastic twist phi_a - phi_b - Delta0"),
        parameter("stiffness_from", "Integer", start=GIVEN, min=1, max=2,
                  description="1: k_t as given; 2: k_t = G pi d^4 / (32 L) (solid shaft)"),
        parameter("k_t", "RotationalSpringConstant", start=_KT, min=0.0, max=1e12,
                  min_open=True, description="Torsional stiffness (stiffness_from = 1)"),
        parameter("G", "ShearModulus", start=STEEL.G, min=0.0, max=1e12, min_open=True,
                  description="Shear modulus (stiffness_from = 2; default: steel)"),
        parameter("d", "Length", start=_D, min=0.0, max=10.0, min_open=True,
                  description="Shaft diameter (stiffness_from = 2)"),
        parameter("L", "Length", start=_L, min=0.0, max=100.0, min_open=True,
                  description="Shaft length between the flanges (stiffness_from = 2)"),
        parameter("damping_from", "Integer", start=FROM_RATIO, min=1, max=2,
                  description="1: c_t as given; 2: c_t = 2 zeta_t sqrt(k_t J_ref)"),
        parameter("c_t", "RotationalDampingConstant", start=0.0, min=0.0, max=1e9,
                  description="Torsional damping (damping_from = 1)"),
        parameter("zeta_t", "Ratio", start=0.01, min=0.0, max=10.0,
                  description="Damping ratio (damping_from = 2)"),
        parameter("J_ref", "MomentOfInertia", start=_J_REF, min=0.0, max=1e6, min_open=True,
                  description="Reference inertia of the damping ratio (damping_from = 2; "
                              "default: the nominal driven gear's I2)"),
        parameter("Delta0", "Angle", start=0.0, min=-1e9, max=1e9,
                  description="Relative angle phi_a - phi_b of the unstrained shaft"),
        parameter("T_start", "Torque", start=0.0, min=-1e7, max=1e7,
                  description="Torque output during initialisation (the pre-load the "
                              "connected gear pairs start in equilibrium with)"),
    )

    #: (k_t, c_t) of the parameters (eqs. 2, 3): the kernels compile this same function
    constants = staticmethod(shaft_constants)
    #: first-order input and output derivatives (FMI 2.0 section 4.2.1): the flange motions
    #: vary linearly over a step; T' = k_t (omega_a - omega_b) + c_t (omega_a' - omega_b'),
    #: twist' = omega_a - omega_b (omega' the input derivatives set, else 0)
    input_derivatives = _FT
    output_derivatives = ("T", "twist")
