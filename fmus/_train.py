"""The FlexibleTrain FMU's variable table: the CMS-reduced flexible geared train (paper
section 4) of :class:`gearfmu.models.train.ReducedTrain`, with the gear-pair parameter table
of :mod:`gearfmu.fmus._gearpair` plus the shafts, motor rotor, load and reduction
parameters. What the FMU does is in its kernels (:mod:`gearfmu.fmus._native_train`).

Inputs: motor torque ``M1`` at the motor end and load torque ``M2`` at the load end [N m],
held over each communication step. Outputs: gear-centre displacements, ``w``, ``F_mesh``,
film forces on both journals, the shaft-end speeds ``omega_motor`` and ``omega_load``, the
pinion's rotation ``phi1`` and speed ``omega1`` (the train's rigid rotation coordinate, on
which the mesh stiffness and error depend), and the outputs GearPair6 has that do not depend
on the communication step (:func:`gearfmu.fmus._gearpair.step_statistics_table`,
:func:`~gearfmu.fmus._gearpair.section_table`): the mesh-force extremes over each step from
``mesh_samples`` points per mesh period (the Radau IIA steps' collocation polynomials)
and the Poincare section on the mesh angle ``n1 phi1 = 0 (mod 2 pi)``, phi1 increasing,
located by the integrator inside doStep (:meth:`TrainModel.mesh_section_event`), with the
gear-centre displacements ``u1 .. v2`` and the pinion speed ``omega1`` at the last two
crossings. So the train steps once per mesh period as the gear pair does.
And the train's generalised coordinates and their rates, the vectors ``q`` and ``q_dot``
(:func:`coordinate_outputs`: FMI 2.0 scalars ``q[1]`` .. ``q[n]``, FMI 3.0 arrays).
Same state handling (the integrator state in the kernels' work array), error control and
bad-input behaviour as the gear-pair FMUs.
"""
from __future__ import annotations

import dataclasses

from gearfmu.fmus._gearpair import params_from_values, parameter_table, ranged_parameter
from gearfmu.fmi.variables import output, output_array, parameter

#: TrainGeometry fields exposed as FMU parameters: their quantity (the ranges are the
#: fields' rules, gearfmu.physics.train.shaft.GEOMETRY_BOUNDS)
GEOMETRY = {
    "d_A": "Length", "span_A": "Length", "overhang_A": "Length", "d_C": "Length",
    "span_C": "Length", "overhang_C": "Length", "d_journal": "Length", "motor_mass": "Mass",
    "motor_Ip": "MomentOfInertia", "motor_Id": "MomentOfInertia", "load_mass": "Mass",
    "load_Ip": "MomentOfInertia", "load_Id": "MomentOfInertia",
    "k_motor": "TranslationalSpringConstant", "k_load": "TranslationalSpringConstant",
    "face_width": "Length",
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
         "omega_motor", "omega_load", "phi1", "omega1")
_PORT_KIND = {"omega_motor": ("AngularVelocity", "speed of the motor end of the driving shaft"),
              "omega_load": ("AngularVelocity", "speed of the load end of the driven shaft"),
              "phi1": ("Angle", "rotation of the pinion (gear 1), the train's rigid rotation "
                                "coordinate: k_g and e depend on n1 phi1"),
              "omega1": ("AngularVelocity", "speed of the pinion (gear 1)")}
#: TrainModel.outputs column of each port that it gives (omega1: from the state)
FROM_OUTPUTS = tuple(n for n in PORTS if n != "omega1")
#: aux_train column of the section states u1 .. v2 (omega1: the state's phi1')
SECTION_AUX = {"u1": 0, "v1": 1, "u2": 2, "v2": 3}


#: the start value of rtol and atol (Radau IIA): the integration error at it is at most
#: 1/350 of the error of the CMS reduction itself (5 modes against the complete FE model) in
#: every output at Omega1 = 0.03 .. 0.2, measured by bench/bench_train_accuracy.py
#: (docs/fmus.md; 1e-5 and 1e-6 are not enough at Omega1 = 0.05); 1e-9 stays settable
TOLERANCE = 1e-7


def train_parameter_table():
    from gearfmu.physics.train.shaft import GEOMETRY_BOUNDS, TrainGeometry
    g = TrainGeometry()
    out = list(parameter_table(tolerance=TOLERANCE, method="Radau IIA"))
    for name, kind in GEOMETRY.items():
        unit, bound = GEOMETRY_BOUNDS[name]
        out.append(ranged_parameter(
            name, kind, getattr(g, name), bound, unit,
            f"{_GEOM_DESC[name]} [choice, gearfmu.physics.train.shaft.TrainGeometry]",
            f"TrainGeometry.{name}"))
    out += [
        parameter("zeta_s", "Ratio", start=0.02, min=0.0, max=1.0, max_open=True,
                  description="modal damping ratio of the elastic shaft modes [choice]"),
        parameter("gyroscopic", "Boolean", start=False,
                  description="include the gyroscopic terms of shafts and disks (paper Fig. 10, curve 3)"),
        parameter("n_modes", "Integer", start=5, min=1, max=40,
                  description="free-interface elastic modes kept per component (paper: 5)"),
        parameter("omega1_start", "AngularVelocity", start=0.15 * 4176.36358875631,
                  min=0.0, max=1e5, min_open=True,
                  description="initial speed of the pinion (state starts in static equilibrium)"),
    ]
    return tuple(out)


def train_params_from_values(values: dict):
    """:class:`~gearfmu.models.train.TrainParams` from FlexibleTrain parameter values by name
    (names missing from ``values`` keep their start value in :func:`train_parameter_table`)."""
    from gearfmu.physics.train.shaft import TrainGeometry
    from gearfmu.models.train import TrainParams
    start = {v.name: v.start for v in train_parameter_table()}
    values = {**start, **values}
    geom = dataclasses.replace(TrainGeometry(), **{k: values[k] for k in GEOMETRY})
    return TrainParams(gear=params_from_values(values), geometry=geom,
                       zeta_s=values["zeta_s"], gyroscopic=bool(values["gyroscopic"]))


def train_outputs():
    """The ports, then GearPair6's step statistics and section outputs (same names and
    meaning: :mod:`gearfmu.fmus._gearpair`), then the coordinates ``q``, ``q_dot``."""
    from gearfmu.fmus._gearpair import OUT_DESC, section_table, step_statistics_table
    out = []
    for n in PORTS:
        kind, desc = _PORT_KIND.get(n) or OUT_DESC[n]
        out.append(output(n, kind, depends_on=(), description=desc))
    return tuple(out) + step_statistics_table() + section_table() + coordinate_outputs()


#: rigid-body modes of each component (free-free lateral pivot about its elastic support
#: in x and y, and the torsion): gearfmu.physics.train.cms detects them; the native
#: adapter checks that the reduction has these coordinates (fmus/_native_train.py)
N_RIGID = 3
#: the start value of n_modes: the elastic modes kept per component, which fixes the
#: length of q and q_dot when the FMU is built
N_MODES = 5
#: each component's boundary coordinates, in the order of u_b
#: (gearfmu.models.train.BOUNDARY): their name and what they are in component A and C
_BOUNDARY = (("bearing.x", "x of journal {j}'s centre"), ("bearing.y", "y of journal {j}'s centre"),
             ("gear.x", "x of the {gear}'s centre ({u})"), ("gear.y", "y of the {gear}'s centre ({v})"),
             ("gear.tz", "torsion of the {gear} x 0.1 m ({sense}; the rigid rotation included)"))
_COMPONENT = {"A": dict(j=1, gear="pinion", u="u1", v="v1", sense="about +z, phi1's sense",
                        what="component A (motor, driving shaft, pinion)"),
              "C": dict(j=2, gear="driven gear", u="u2", v="v2",
                        sense="about -z, the driven gear's sense of rotation",
                        what="component C (driven gear, driven shaft, load)")}


def coordinate_names(n_modes: int = N_MODES) -> tuple:
    """The names of the train's generalised coordinates, as
    :attr:`gearfmu.models.train.TrainModel.state_names`: per component A, C the rigid-body
    ``qR1..3``, elastic ``qE1..n_modes`` and boundary coordinates."""
    return tuple(f"{c}.{x}" for c in "AC" for x in (
        [f"qR{k + 1}" for k in range(N_RIGID)] + [f"qE{k + 1}" for k in range(n_modes)]
        + [b for b, _ in _BOUNDARY]))


def coordinate_outputs(n_modes: int = N_MODES):
    """The vectors ``q`` [m] and ``q_dot`` [m/s] of the CMS coordinates
    (:class:`gearfmu.models.train.ReducedTrain`, Craig-Chang, paper eqs. 22-24) in SI:
    ``q_k = w_k x_k`` with ``x`` the model's SI state and ``w_k`` the coordinate's length
    weight (0.1 m on the two gear torsions, in rad in the model; 1 elsewhere), so that every
    entry is a length: the modal amplitudes in metres of the largest displacement of their
    column of the Craig-Chang basis T (the free-interface mode less its boundary part,
    rotations weighted by 0.1 m, gearfmu.models.train.ROT_LENGTH), the boundary
    coordinates the physical displacements."""
    elements = []
    for c in "AC":
        d = _COMPONENT[c]
        col = "[m of its basis column's largest displacement, rotations x 0.1 m]"
        elements += [f"{c}.qR{k + 1}, rigid-body mode {k + 1} of {d['what']} (Craig-Chang basis "
                     f"column: the mode less its boundary part) {col}" for k in range(N_RIGID)]
        elements += [f"{c}.qE{k + 1}, elastic free-interface mode {k + 1} of {d['what']} "
                     f"(Craig-Chang basis column) {col}" for k in range(n_modes)]
        elements += [f"{c}.{b}, boundary coordinate: {what.format(**d)} [m]"
                     for b, what in _BOUNDARY]
    n = len(elements)
    what = (f"Craig-Chang coordinates of the reduced train, {n // 2} per component (A: 1 .. "
            f"{n // 2}, C: {n // 2 + 1} .. {n}): {N_RIGID} rigid-body, {n_modes} elastic modal, 5 "
            f"boundary (journal x, y; gear x, y, torsion x 0.1 m), all as lengths")
    return (output_array("q", "Length", elements, depends_on=(), description=what)
            + output_array("q_dot", "Velocity",
                           [f"rate of q[{k + 1}] ({e.split(',')[0]}) [m/s]"
                            for k, e in enumerate(elements)],
                           depends_on=(), description=f"rates of q: {what}"))
