"""The FlexibleTrain FMU's adapter: the CMS-reduced flexible geared train (paper section 4)
over :class:`gearfmu.physics.train.ReducedTrain`, with the gear-pair parameter table of
:mod:`gearfmu.fmus._gearpair` plus the shafts, motor rotor, load and reduction parameters.

Inputs: motor torque ``M1`` at the motor end and load torque ``M2`` at the load end [N m],
held over each communication step. Outputs: gear-centre displacements, ``w``, ``F_mesh``,
film forces on both journals, and the shaft-end speeds ``omega_motor`` and ``omega_load``.
Same state handling (hidden integrator state), error control and bad-input behaviour as the
gear-pair FMUs.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from gearfmu.errors import BearingContactError
from gearfmu.integrate import IntegratorState
from gearfmu.integrate import dop853
from gearfmu.fmus._gearpair import params_from_values, parameter_table
from gearfmu.fmi.slave import FmuSlave, StepDiscard
from gearfmu.fmi.variables import output, parameter

#: TrainGeometry fields exposed as FMU parameters: (quantity, min, max)
GEOMETRY = {
    "d_A": ("Length", 1e-3, 1.0), "span_A": ("Length", 1e-3, 10.0),
    "overhang_A": ("Length", 1e-3, 1.0), "d_C": ("Length", 1e-3, 1.0),
    "span_C": ("Length", 1e-3, 10.0), "overhang_C": ("Length", 1e-3, 1.0),
    "d_journal": ("Length", 1e-3, 1.0),
    "motor_mass": ("Mass", 1e-3, 1e5), "motor_Ip": ("MomentOfInertia", 1e-6, 1e4),
    "motor_Id": ("MomentOfInertia", 1e-6, 1e4), "load_mass": ("Mass", 1e-3, 1e5),
    "load_Ip": ("MomentOfInertia", 1e-6, 1e4), "load_Id": ("MomentOfInertia", 1e-6, 1e4),
    "k_motor": ("TranslationalSpringConstant", 1.0, 1e13),
    "k_load": ("TranslationalSpringConstant", 1.0, 1e13),
    "face_width": ("Length", 1e-3, 1.0),
}
_GEOM_DESC = {
    "d_A": "driving-shaft diameter, motor to pinion", "span_A": "driving-shaft span, motor to pinion",
    "overhang_A": "pinion to journal bearing 1", "d_C": "driven-shaft diameter, driven gear to load",
    "span_C": "driven-shaft span, driven gear to load", "overhang_C": "journal bearing 2 to driven gear",
    "d_journal": "diameter of the journal ends", "motor_mass": "motor rotor mass",
    "motor_Ip": "motor rotor polar inertia", "motor_Id": "motor rotor transverse inertia",
    "load_mass": "load mass", "load_Ip": "load polar inertia", "load_Id": "load transverse inertia",
    "k_motor": "motor support stiffness (x and y)", "k_load": "load support stiffness (x and y)",
    "face_width": "gear face width (transverse inertia of the gears)",
}
PORTS = ("u1", "v1", "u2", "v2", "w", "F_mesh", "Fb1x", "Fb1y", "Fb2x", "Fb2y",
         "omega_motor", "omega_load")
_PORT_KIND = {"omega_motor": ("AngularVelocity", "speed of the motor end of the driving shaft"),
              "omega_load": ("AngularVelocity", "speed of the load end of the driven shaft")}


def train_parameter_table():
    from gearfmu.physics.train.shaft import TrainGeometry
    g = TrainGeometry()
    out = list(parameter_table())
    for name, (kind, lo, hi) in GEOMETRY.items():
        out.append(parameter(name, kind, start=getattr(g, name), min=lo, max=hi,
                             description=f"{_GEOM_DESC[name]} [choice, gearfmu.physics.train.shaft.TrainGeometry]"))
    out += [
        parameter("zeta_s", "Ratio", start=0.02, min=0.0, max=1.0, max_open=True,
                  description="modal damping ratio of the elastic shaft modes [choice]"),
        parameter("gyroscopic", "Boolean", start=False,
                  description="include the gyroscopic terms of shafts and disks (paper Fig. 10, curve 3)"),
        parameter("n_modes", "Integer", start=5, min=1, max=40,
                  description="free-interface elastic modes kept per component (paper: 5)"),
        parameter("omega1_start", "AngularVelocity", start=round(0.15 * 4176.36358875631, 6),
                  min=0.0, max=1e5, min_open=True,
                  description="initial speed of the pinion (state starts in static equilibrium)"),
    ]
    return tuple(out)


def train_params_from_values(values: dict):
    """:class:`~gearfmu.physics.train.TrainParams` from FlexibleTrain parameter values by name
    (names missing from ``values`` keep their start value in :func:`train_parameter_table`)."""
    from gearfmu.physics.train.shaft import TrainGeometry
    from gearfmu.physics.train.model import TrainParams
    start = {v.name: v.start for v in train_parameter_table()}
    values = {**start, **values}
    geom = dataclasses.replace(TrainGeometry(), **{k: values[k] for k in GEOMETRY})
    return TrainParams(gear=params_from_values(values), geometry=geom,
                       zeta_s=values["zeta_s"], gyroscopic=bool(values["gyroscopic"]))


def train_outputs():
    from gearfmu.fmus._gearpair import _OUT_DESC
    out = []
    for n in PORTS:
        kind, desc = _PORT_KIND.get(n) or _OUT_DESC[n]
        out.append(output(n, kind, depends_on=(), description=desc))
    return tuple(out)


class TrainSlave(FmuSlave):
    """Adapter over :class:`gearfmu.physics.train.ReducedTrain` (see module docstring)."""

    uses_numba = True
    hidden_state = ("y", "tau", "h")
    discard_on = (StepDiscard, BearingContactError)

    def setup(self):
        self.y = np.zeros(0)
        self.tau = 0.0
        self.h = 0.0
        self._model = None
        self._integ = None

    @classmethod
    def check_parameters(cls, values):
        train_params_from_values(values)      # the TrainParams rules (raises ParameterError)

    def validate(self):
        from gearfmu.physics.train.model import ReducedTrain
        values = {v.name: getattr(self, v.attr) for v in self.table if v.causality == "parameter"}
        P = train_params_from_values(values)
        self._model = ReducedTrain(P, n_modes=int(self.n_modes), rtol=self.rtol, atol=self.atol)

    def initialize(self):
        m = self._model
        m.set_torques(self.M1, self.M2)
        x0 = m.static_state(self.omega1_start)
        self.y = m.to_kernel(x0)
        self.tau = m.norm.time(self.start_time)
        self.h = 0.0
        self._integ = m.integrator(x0, self.start_time, max_steps=int(self.max_steps))
        self._update_outputs()

    def _update_outputs(self):
        m = self._model
        o = m.outputs(m.norm.time_si(self.tau), m.from_kernel(self.y[None, :]))
        for n in PORTS:
            setattr(self, n, float(o[n][0]))

    def step(self, t, h):
        m = self._model
        m.set_torques(self.M1, self.M2)
        integ = self._integ
        integ.set_state(IntegratorState(self.tau, self.y, self.h))
        r = integ.advance(m.norm.time(t + h))
        if not r.ok:
            if r.status in (dop853.CONTACT1, dop853.CONTACT2):
                raise BearingContactError(1.0, {"t": m.norm.time_si(r.t)}, where=f"bearing {r.status}",
                                          limit=m.params.gear.eps_contact)
            raise StepDiscard(f"integration stopped at t = {m.norm.time_si(r.t):.9g} s: {r.message}")
        self.y, self.tau, self.h = integ.y.copy(), integ.t, integ.h
        self._update_outputs()
