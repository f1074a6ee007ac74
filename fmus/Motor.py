"""Motor FMU: the driving torque of the gear train as a function of shaft speed.

Input ``omega`` [rad/s] (speed of the driving shaft), output ``M`` [N m] (torque the motor
applies to it, positive in the direction of positive ``omega``; the gear pair's ``M1``).
The torque law is chosen by the parameter ``law``:

1. constant torque: ``M = M0``;
2. linear torque-speed characteristic (DC motor): ``M = M_stall (1 - omega / omega_noload)``;
3. induction motor, Kloss curve: ``M = 2 M_k / (s / s_k + s_k / s)`` with the slip
   ``s = (omega_sync - omega) / omega_sync``, evaluated as ``2 M_k s s_k / (s**2 + s_k**2)``
   (the same value, and finite at synchronous speed where ``M = 0``).

The output has direct feedthrough from ``omega``: the kernel ``calc`` of
:mod:`gearfmu.fmus._native_simple` computes it from :func:`motor_torque` whenever it is read
(both backends run that compiled kernel). Derivatives: the input omega may vary linearly over
a step (``fmi2SetRealInputDerivatives``: M at the step's end is M(omega + omega' h)), and
``fmi2GetRealOutputDerivatives`` gives ``M' = dM/domega omega'`` (:func:`motor_torque_slope`,
omega' the input derivative set, else 0).
Defaults: ``M0 = 10.57 N m`` is the gear pair's nominal driving torque (``M20 R1 / R2`` with
the load torque ``M20 = 21.14 N m``); the DC and Kloss defaults give about that torque near
``omega = 836 rad/s`` (``Omega1 = 0.2`` in the paper's normalisation, omega0 = 4177 rad/s):
``M_stall = 2 M0``, ``omega_noload = 1671 rad/s``; ``M_k = 2.5 M0``, ``s_k = 0.2``,
``omega_sync = 875 rad/s`` (nominal slip 0.0417).
"""
from gearfmu.fmi import input_, output, parameter
from gearfmu.fmi.shell import KernelSlave
from gearfmu.physics.params import GearPairParams

CONSTANT, LINEAR, KLOSS = 1, 2, 3
#: the nominal driving torque M10 = M20 R1 / R2 [N m] at full precision (GearPairParams)
_M0 = GearPairParams().M1.M0


def motor_torque(law: int, omega: float, M0: float, M_stall: float, omega_noload: float,
                 M_k: float, s_k: float, omega_sync: float) -> float:
    """Motor torque [N m] at shaft speed `omega` [rad/s] for torque law `law` (1, 2 or 3)."""
    if law == CONSTANT:
        return M0
    if law == LINEAR:
        return M_stall * (1.0 - omega / omega_noload)
    s = (omega_sync - omega) / omega_sync
    return 2.0 * M_k * s * s_k / (s * s + s_k * s_k)


def motor_torque_slope(law: int, omega: float, M0: float, M_stall: float, omega_noload: float,
                       M_k: float, s_k: float, omega_sync: float) -> float:
    """dM/domega [N m s/rad] of :func:`motor_torque` (0, -M_stall / omega_noload, or the
    Kloss curve's 2 M_k s_k (s_k^2 - s^2) / (s^2 + s_k^2)^2 times ds/domega = -1/omega_sync)."""
    if law == CONSTANT:
        return 0.0
    if law == LINEAR:
        return -M_stall / omega_noload
    s = (omega_sync - omega) / omega_sync
    q = s * s + s_k * s_k
    return -2.0 * M_k * s_k * (s_k * s_k - s * s) / (q * q) / omega_sync


class Motor(KernelSlave):
    """Drive motor: torque M(omega) by a constant, linear (DC) or Kloss (induction) law."""

    native_adapter = "gearfmu.fmus._native_simple:motor_adapter"
    variables = (
        input_("omega", "AngularVelocity", start=0.0,
               description="Speed of the driving shaft"),
        output("M", "Torque", depends_on=("omega",),
               description="Motor torque on the driving shaft (positive along omega)"),
        parameter("law", "Integer", start=CONSTANT, min=1, max=3,
                  description="Torque law: 1 = constant M0, 2 = linear (DC motor) "
                              "M_stall (1 - omega/omega_noload), 3 = Kloss (induction motor) "
                              "2 M_k / (s/s_k + s_k/s)"),
        parameter("M0", "Torque", start=_M0, min=-1e4, max=1e4, tunable=True,
                  description="Constant torque (law 1); default: nominal gear-pair torque"),
        parameter("M_stall", "Torque", start=2 * _M0, min=0.0, max=1e4, min_open=True,
                  description="Stall torque at omega = 0 (law 2)"),
        parameter("omega_noload", "AngularVelocity", start=1671.0, min=0.0, max=1e5,
                  min_open=True, description="No-load speed, where M = 0 (law 2)"),
        parameter("M_k", "Torque", start=2.5 * _M0, min=0.0, max=1e4, min_open=True,
                  description="Breakdown (pull-out) torque (law 3)"),
        parameter("s_k", "Ratio", start=0.2, min=0.0, max=1.0, min_open=True,
                  description="Breakdown slip, where M = M_k (law 3)"),
        parameter("omega_sync", "AngularVelocity", start=875.0, min=0.0, max=1e5,
                  min_open=True, description="Synchronous speed, where M = 0 (law 3)"),
    )

    #: the torque law and its slope dM/domega (the kernels compile these functions)
    torque_law = staticmethod(motor_torque)
    torque_slope = staticmethod(motor_torque_slope)
    #: first-order input and output derivatives (FMI 2.0 section 4.2.1): omega varies
    #: linearly over a step; M' = dM/domega omega'
    input_derivatives = ("omega",)
    output_derivatives = ("M",)
