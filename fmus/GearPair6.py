"""GearPair6 FMU: the six-DOF gear pair with free rotation and torque inputs (paper eq. 12).

Inputs M1 (driving torque on gear 1) and M2 (resisting torque on gear 2) [N m], held over
each communication step. Outputs: gear-centre displacements, rotations and speeds, the
dynamic transmission error w, the mesh force and the film forces on both journals. Every
physical parameter of :class:`gearfmu.physics.params.GearPairParams` is an FMU parameter with its
nominal start value; the initial state is the static equilibrium at ``omega1_start``.

The FMU's logic is its kernels, :mod:`gearfmu.fmus._native_gearpair` (``init``: the
parameter rules, eq. (13), the static equilibrium; ``step``: DOP853 over each communication
step, the section and the mesh-force statistics), which both backends run.
"""
import math

from gearfmu.fmus._gearpair import (SECTION_STATES, output_table, params_from_values,
                                    parameter_table, section_table, step_statistics_table,
                                    torque_inputs)
from gearfmu.fmi.shell import KernelSlave
from gearfmu.fmi.variables import parameter
from gearfmu.physics.params import GearPairParams
from pythonfmu.default_experiment import DefaultExperiment

_P = GearPairParams()
_PORTS = ("u1", "v1", "u2", "v2", "phi1", "phi2", "omega1", "omega2", "w", "F_mesh",
          "Fb1x", "Fb1y", "Fb2x", "Fb2y")
_TM = 2 * math.pi / (_P.n1 * 0.15 * _P.omega0)


class GearPair6(KernelSlave):
    """Spur gear pair on two finite-length journal bearings, free rotation (6 DOF)."""

    native_adapter = "gearfmu.fmus._native_gearpair:gearpair6_adapter"

    description = ("Spur gear pair on oil journal bearings, six DOF with free rotation "
                   "(Theodossiades & Natsiavas 2001, eq. 12)")
    # one communication step per mesh period at Omega1 = 0.15: the mesh dynamics are resolved
    # inside doStep, the section and mesh-force statistics outputs do not depend on the step
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=200 * _TM, step_size=_TM)
    ports = _PORTS
    step_statistics = True       # F_mesh_max, F_mesh_min, contact_loss over each step
    section_outputs = True       # exact Poincare section on the mesh angle, any step
    #: first-order input and output derivatives (FMI 2.0 section 4.2.1): the torques may vary
    #: linearly over a step (inside the integrator); the outputs' rates from the state and
    #: the right-hand side (gearfmu.fmus._native_gearpair)
    input_derivatives = ("M1", "M2")
    output_derivatives = ("u1", "v1", "u2", "v2", "phi1", "phi2", "omega1", "omega2")
    injectable = False           # no state injection (GearPair5 has it)
    #: FMI 3.0 early return (earlyReturnAllowed): fmi3DoStep stops at these events with
    #: earlyReturn and lastSuccessfulTime = the event's time (gearfmu.fmus._native_events)
    early_return_events = ("the teeth separate (contact loss across the backlash)",
                           "journal contact (eccentricity ratio eps_contact)")
    #: FMI 3.0 intermediate update: with the host's callback, fmi3DoStep calls it at every
    #: Poincare-section crossing, these outputs readable there showing that crossing
    intermediate_outputs = ("n_section", "t_section", "t_section_prev") + tuple(
        name + suffix for name, _ in SECTION_STATES for suffix in ("", "_prev"))
    variables = (torque_inputs(_P) + output_table(_PORTS) + step_statistics_table()
                 + section_table() + parameter_table(_P) + (
        parameter("omega1_start", "AngularVelocity", start=0.15 * _P.omega0, min=0.0,
                  max=1e5, min_open=True,
                  description="initial speed of gear 1 (state starts at the static equilibrium)"),
        parameter("phi1_start", "Angle", start=0.0, min=-1e6, max=1e6,
                  description="initial rotation of gear 1"),
    ))

    @classmethod
    def check_parameters(cls, values):
        params_from_values(values)            # the GearPairParams rules (ParameterError)
