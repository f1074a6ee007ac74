"""GearPair5 FMU: the five-DOF gear pair with prescribed mean speed (paper eq. 18).

Parameter omega1 (prescribed speed of gear 1); inputs M1, M2 [N m] enter the mesh forcing
F = m (R1 M1/I1 + R2 M2/I2 - e''), eq. (15). Outputs: gear-centre displacements, w, the mesh
force and the film forces on both journals, and the state rates. The initial state is the
static equilibrium; a rising edge of the input ``reset_state`` injects the state ``x0_*``
(the interface :mod:`gearfmu.analysis.fmi_shooting` uses to find periodic orbits and their
Floquet multipliers through FMI).

The FMU's logic is its kernels, :mod:`gearfmu.fmus._native_gearpair`, which both backends
run.
"""
import math

from gearfmu.fmus._gearpair import (injection_table, output_table, params_from_values,
                                    parameter_table, step_statistics_table, torque_inputs)
from gearfmu.fmi.shell import KernelSlave
from gearfmu.fmi.variables import parameter
from gearfmu.models.gearpair import STATE5
from gearfmu.physics.params import GearPairParams
from pythonfmu.default_experiment import DefaultExperiment

_P = GearPairParams()
_PORTS = ("u1", "v1", "u2", "v2", "w", "F_mesh", "Fb1x", "Fb1y", "Fb2x", "Fb2y")
_TM = 2 * math.pi / (_P.n1 * 0.15 * _P.omega0)


class GearPair5(KernelSlave):
    """Spur gear pair on two finite-length journal bearings, prescribed speed (5 DOF)."""

    native_adapter = "gearfmu.fmus._native_gearpair:gearpair5_adapter"

    description = ("Spur gear pair on oil journal bearings, five DOF with prescribed mean "
                   "speed (Theodossiades & Natsiavas 2001, eq. 18)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=200 * _TM, step_size=_TM / 16)
    ports = _PORTS
    #: first-order input and output derivatives (FMI 2.0 section 4.2.1): the torques may vary
    #: linearly over a step (inside the integrator); the outputs' rates from the state and
    #: the right-hand side (gearfmu.fmus._native_gearpair)
    input_derivatives = ("M1", "M2")
    output_derivatives = ("u1", "v1", "u2", "v2")
    injectable = True            # x0_* / reset_state: shooting through FMI (gearfmu.analysis.fmi_shooting)
    step_statistics = True       # F_mesh_max, F_mesh_min, contact_loss over each step
    section_outputs = False      # the mean speed is prescribed: no section on the mesh angle
    #: FMI 3.0 early return (earlyReturnAllowed): fmi3DoStep stops at these events with
    #: earlyReturn and lastSuccessfulTime = the event's time (gearfmu.fmus._native_events)
    early_return_events = ("the teeth separate (contact loss across the backlash)",
                           "journal contact (eccentricity ratio eps_contact)")
    variables = (torque_inputs(_P) + output_table(_PORTS) + step_statistics_table()
                 + parameter_table(_P) + (
        parameter("omega1", "AngularVelocity", start=0.15 * _P.omega0, min=0.0,
                  max=1e5, min_open=True, description="prescribed mean speed of gear 1"),
    ) + injection_table(STATE5))

    @classmethod
    def check_parameters(cls, values):
        params_from_values(values)            # the GearPairParams rules (ParameterError)
