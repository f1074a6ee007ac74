"""Load FMU: the resisting torque of the driven machine as a function of shaft speed.

Input ``omega`` [rad/s] (speed of the driven shaft), output ``M`` [N m] (torque the load
resists with, positive against positive ``omega``; the gear pair's ``M2``):

``M = M20 + a omega**2``

the paper's resisting moment (eq. 27, ``M20 + alpha psi2'**2``) in SI units; ``a = 0`` (the
default) is a constant load. ``M20 = 21.14 N m`` is the nominal load torque, the paper's
normalised ``M20 = 0.0185`` times ``k0 Cr R2`` for the nominal parameter set.
The output has direct feedthrough from ``omega``: the kernel ``calc`` of
:mod:`gearfmu.fmus._native_simple` computes it whenever it is read.
"""
from gearfmu.fmi import input_, output, parameter
from gearfmu.fmi.shell import KernelSlave
from gearfmu.physics.params import GearPairParams

#: the nominal load torque M20 [N m] at full precision (GearPairParams)
_M20 = GearPairParams().M2.M0


class Load(KernelSlave):
    """Driven machine: resisting torque M = M20 + a omega^2."""

    native_adapter = "gearfmu.fmus._native_simple:load_adapter"
    variables = (
        input_("omega", "AngularVelocity", start=0.0,
               description="Speed of the driven shaft"),
        output("M", "Torque", depends_on=("omega",),
               description="Load torque on the driven shaft (positive against omega)"),
        parameter("M20", "Torque", start=_M20, min=-1e4, max=1e4,
                  description="Constant part of the load torque (paper eq. 27, SI)"),
        parameter("a", "QuadraticTorqueCoefficient", start=0.0, min=0.0, max=1e3,
                  description="Coefficient of the omega^2 part (fan or propeller load)"),
    )
    #: first-order input and output derivatives (FMI 2.0 section 4.2.1): omega varies
    #: linearly over a step; M' = 2 a omega omega'
    input_derivatives = ("omega",)
    output_derivatives = ("M",)
