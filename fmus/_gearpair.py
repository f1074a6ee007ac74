"""The gear-pair FMUs' variable tables: the parameter table generated from
:class:`gearfmu.physics.params.GearPairParams` (one source for names, start values, units,
ranges and descriptions), the ports, the step statistics, the section and the state
injection, which ``fmus/GearPair6.py``, ``fmus/GearPair5.py`` and ``fmus/FlexibleTrain.py``
assemble. What the FMUs do is in their kernels (:mod:`gearfmu.fmus._native_gearpair`):
each communication step holds the torque inputs constant (zero-order hold) and integrates
with the package's DOP853 to the FMU tolerance, whatever the step size; the integrator's
state ``(tau, y, h)`` is in the kernels' work array (saved with the FMU state).
"""
from __future__ import annotations

import dataclasses

from gearfmu.physics.params import GearPairParams
from gearfmu.fmi.variables import TableError, input_, output, parameter

#: harmonics of k_g and e exposed as FMU parameters (k_cos1..k_cos3, ...)
N_HARMONICS = 3

# field -> FMI kind (a gearfmu.fmi.units quantity); the range is the field's Bound, the
# rule the Python checks use (gearfmu.physics.params: one table of parameter rules)
_SPEC = {
    "n1": "Integer", "R1": "Length", "R2": "Length", "m1": "Mass", "m2": "Mass",
    "I1": "MomentOfInertia", "I2": "MomentOfInertia", "length": "Length",
    "diameter": "Length", "clearance": "Length", "viscosity": "DynamicViscosity",
    "eps_contact": "Ratio", "k0": "TranslationalSpringConstant", "e0": "Displacement",
    "zeta_g": "Ratio", "backlash": "Displacement", "g": "Acceleration",
    "unbalance1": "Displacement", "unbalance2": "Displacement",
}
_HARMONIC_SPEC = {"k_cos": "Ratio", "k_sin": "Ratio", "e_cos": "Displacement",
                  "e_sin": "Displacement"}
#: enumerations as Integer parameters (FMI has no enumerated Real)
BEARING_MODELS = {1: "finite", 2: "short"}
MESH_DAMPING = {1: "linear", 2: "contact"}


def _field(name):
    return next(f for f in dataclasses.fields(GearPairParams) if f.name == name)


def ranged_parameter(name, kind, start, bound, unit, description, owner):
    """An FMU parameter with a Python rule's Bound (gearfmu.physics.params.Bound) as its
    range; its unit must be the rule's `unit`, so that the FMU's range message is the text
    of the Python ParameterError (`owner`: where the rule is, for the error)."""
    v = parameter(name, kind, start=start, min=bound.lo, max=bound.hi,
                  min_open=bound.lo_open, max_open=bound.hi_open, description=description)
    if (v.unit or "1") != unit:
        raise TableError(f"variable {name!r}: unit {v.unit!r} of {kind} is not the unit "
                         f"{unit!r} of {owner}")
    return v


def _ranged(f, name, kind, start, description):
    """The FMU parameter of GearPairParams field `f` (or one of its harmonics)."""
    return ranged_parameter(name, kind, start, f.metadata["bound"], f.metadata["unit"],
                            description, f"GearPairParams.{f.name}")


def parameter_table(defaults: GearPairParams | None = None, *, tolerance: float = 1e-9,
                    method: str = "DOP853") -> tuple:
    """FMU parameters of the physical model, generated from the GearPairParams fields, and
    the internal integrator's (``method``) tolerances with start value ``tolerance``."""
    P = defaults or GearPairParams()
    out = []
    for f in dataclasses.fields(GearPairParams):
        meta = f.metadata
        desc = f"{meta['description']} [{meta['source']}]"
        v = getattr(P, f.name)
        if f.name in _SPEC:
            out.append(_ranged(f, f.name, _SPEC[f.name], v, desc))
        elif f.name in _HARMONIC_SPEC:
            for k in range(N_HARMONICS):
                start = v[k] if k < len(v) else 0.0
                out.append(_ranged(f, f"{f.name}{k + 1}", _HARMONIC_SPEC[f.name], start,
                                   f"{meta['description']}, harmonic {k + 1} "
                                   f"[{meta['source']}]"))
        elif f.name == "bearing_model":
            start = {v: k for k, v in BEARING_MODELS.items()}[v]
            out.append(parameter("bearing_model", "Integer", start=start, min=1, max=2,
                                 description="film-force theory: 1 = finite-length impedance "
                                             "(paper), 2 = short bearing (Ocvirk)"))
        elif f.name == "mesh_damping":
            start = {v: k for k, v in MESH_DAMPING.items()}[v]
            out.append(parameter("mesh_damping", "Integer", start=start, min=1, max=2,
                                 description="mesh damping: 1 = linear everywhere, 2 = only "
                                             "while the teeth are in contact (paper Fig. 9(b))"))
        elif f.name == "gravity":
            out.append(parameter("gravity", "Boolean", start=bool(v),
                                 description="include the gear weights m_i g along +y "
                                             "(the line of action)"))
        # M1, M2 (torque laws) are the FMU's inputs
    out.append(parameter("rtol", "Ratio", start=tolerance, min=1e-14, max=1e-3,
                         description=f"relative tolerance of the internal {method} integrator"))
    out.append(parameter("atol", "Ratio", start=tolerance, min=1e-14, max=1e-3,
                         description="absolute tolerance of the internal integrator, in "
                                     "units of Cr (lengths) and Cr omega0 (velocities)"))
    out.append(parameter("max_steps", "Integer", start=200000, min=100, max=1000000000,
                         description="most internal integrator steps per communication step "
                                     "(more: the step is discarded)"))
    return tuple(out)


def params_from_values(values: dict) -> GearPairParams:
    """GearPairParams from FMU parameter values by name (the inverse of
    :func:`parameter_table`; names missing from ``values`` keep their nominal value)."""
    nominal = GearPairParams()
    kw = {}
    for f in dataclasses.fields(GearPairParams):
        if f.name in _SPEC:
            if f.name in values:
                kw[f.name] = values[f.name]
        elif f.name in _HARMONIC_SPEC:
            default = getattr(nominal, f.name)
            vals = [values.get(f"{f.name}{k + 1}", default[k] if k < len(default) else 0.0)
                    for k in range(N_HARMONICS)]
            while vals and vals[-1] == 0.0:
                vals.pop()
            kw[f.name] = tuple(vals)
    if "n1" in kw:
        kw["n1"] = int(kw["n1"])
    if "bearing_model" in values:
        kw["bearing_model"] = BEARING_MODELS.get(int(values["bearing_model"]), values["bearing_model"])
    if "mesh_damping" in values:
        kw["mesh_damping"] = MESH_DAMPING.get(int(values["mesh_damping"]), values["mesh_damping"])
    if "gravity" in values:
        kw["gravity"] = bool(values["gravity"])
    return GearPairParams(**kw)


def values_from_params(P: GearPairParams) -> dict:
    """The GearPair6/GearPair5 FMU parameter values of P (the inverse of :func:`params_from_values`)."""
    out = {}
    for f in dataclasses.fields(GearPairParams):
        v = getattr(P, f.name)
        if f.name in _SPEC:
            out[f.name] = v
        elif f.name in _HARMONIC_SPEC:
            for k in range(N_HARMONICS):
                out[f"{f.name}{k + 1}"] = v[k] if k < len(v) else 0.0
    out["bearing_model"] = {b: a for a, b in BEARING_MODELS.items()}[P.bearing_model]
    out["mesh_damping"] = {b: a for a, b in MESH_DAMPING.items()}[P.mesh_damping]
    out["gravity"] = P.gravity
    return out


def torque_inputs(P: GearPairParams | None = None) -> tuple:
    P = P or GearPairParams()
    return (input_("M1", "Torque", start=P.M1.M0,
                   description="driving torque on gear 1 (motor), positive along omega1"),
            input_("M2", "Torque", start=P.M2.M0,
                   description="resisting torque on gear 2 (load), positive against omega2"))


OUT_DESC = {
    "u1": ("Displacement", "centre of gear 1 normal to the line of action (x)"),
    "v1": ("Displacement", "centre of gear 1 along the line of action (y)"),
    "u2": ("Displacement", "centre of gear 2 normal to the line of action (x)"),
    "v2": ("Displacement", "centre of gear 2 along the line of action (y)"),
    "phi1": ("Angle", "rotation of gear 1 (counter-clockwise about +z)"),
    "phi2": ("Angle", "rotation of gear 2 (measured so that rolling is R1 phi1 = R2 phi2)"),
    "omega1": ("AngularVelocity", "speed of gear 1"),
    "omega2": ("AngularVelocity", "speed of gear 2 (turning opposite to gear 1)"),
    "w": ("Displacement", "dynamic transmission error, eq. (7)"),
    "F_mesh": ("Force", "mesh force c_g w' + k_g f(w), eq. (9)"),
    "Fb1x": ("Force", "film force of bearing 1 on its journal, x"),
    "Fb1y": ("Force", "film force of bearing 1 on its journal, y"),
    "Fb2x": ("Force", "film force of bearing 2 on its journal, x"),
    "Fb2y": ("Force", "film force of bearing 2 on its journal, y"),
}


def output_table(names) -> tuple:
    """Output ports (no direct feedthrough: all are functions of the state)."""
    return tuple(output(n, OUT_DESC[n][0], depends_on=(), description=OUT_DESC[n][1])
                 for n in names)


def step_statistics_table() -> tuple:
    """Mesh-force statistics over each communication step, sampled from the integrator's
    dense output independently of the step (Fig. 9 needs the peak tooth load; a
    co-simulation at one macro step per mesh period would otherwise see the force at one
    mesh phase only)."""
    return (
        output("F_mesh_max", "Force", depends_on=(),
               description="largest mesh force over the last communication step h: at its "
                           "start and at round(mesh_samples h / T_M) >= 1 equally spaced "
                           "points up to its end (T_M = 2 pi/(n1 omega1) at the start; inside "
                           "the step from the integrator steps' cubic Hermite interpolants)"),
        output("F_mesh_min", "Force", depends_on=(),
               description="smallest mesh force over the last communication step (same "
                           "samples as F_mesh_max)"),
        output("contact_loss", "Ratio", depends_on=(),
               description="fraction of those samples with F_mesh <= 0 (teeth apart)"),
        parameter("mesh_samples", "Integer", start=16, min=1, max=4096,
                  description="mesh-force samples per mesh period 2 pi/(n1 omega1) for "
                              "F_mesh_max, F_mesh_min and contact_loss (nominal set: 16 "
                              "samples miss the true peak by up to 5 % of the static force, "
                              "the cubic interpolation adds at most 0.3 %)"),
    )


#: the state at a section crossing: output name -> state name
SECTION_STATES = (("u1_section", "u1"), ("v1_section", "v1"), ("u2_section", "u2"),
                  ("v2_section", "v2"), ("omega1_section", "omega1"))


def section_table() -> tuple:
    """Poincare-section outputs of the torque-driven model: the integrator locates every
    crossing of the mesh angle n1 phi1 = 0 (mod 2 pi), phi1 increasing, inside doStep (event
    location on the dense output), so the section is exact whatever the communication step.
    The last two crossings are published (``*_section`` and ``*_section_prev``): a step up
    to about a mesh period, which can hold two crossings when they fall near its ends, loses
    none."""
    out = [output("n_section", "Integer", depends_on=(),
                  description="crossings of the Poincare section n1 phi1 = 0 (mod 2 pi), "
                              "phi1 increasing, since the start")]
    for suffix, which in (("", "last"), ("_prev", "second-to-last")):
        out.append(output(f"t_section{suffix}", "Time", depends_on=(),
                          description=f"time of the {which} section crossing (the start time "
                                      "before there was one)"))
        for name, state in SECTION_STATES:
            kind, what = OUT_DESC[state]
            out.append(output(name + suffix, kind, depends_on=(),
                              description=f"{what} at the {which} section crossing"))
    return tuple(out)


def injection_table(state_names) -> tuple:
    """The state-injection interface (:mod:`gearfmu.analysis.fmi_shooting`): tunable
    parameters ``x0_<state>`` (SI) and a Boolean input ``reset_state`` whose rising edge at a
    doStep makes ``x0`` the state at that communication point; plus the rate outputs."""
    out = []
    for s in state_names:
        rate = s.endswith("_dot")
        out.append(parameter(f"x0_{s}", "Velocity" if rate else "Displacement", start=0.0,
                             min=-1e3 if rate else -1.0, max=1e3 if rate else 1.0, tunable=True,
                             description=f"state to inject at the next rising edge of reset_state: {s}"))
    out.append(input_("reset_state", "Boolean", start=False,
                      description="rising edge: the state becomes x0_* at the start of the next "
                                  "doStep (the integrator restarts there)"))
    out += [output(s, "Velocity", depends_on=(), description=f"rate {s} of the state")
            for s in state_names if s.endswith("_dot")]
    return tuple(out)
