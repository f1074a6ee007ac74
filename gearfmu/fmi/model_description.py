"""modelDescription.xml of a gearfmu FMU, written from the slave's variable table.

pythonfmu 0.7.0 writes no units, min/max, type or unit definitions, no
``ModelStructure/InitialUnknowns`` and no output dependencies, and its capability flags
default to ``needsExecutionTool="true"``, ``canGetAndSetFMUstate="false"``. The build step
replaces its XML with the one produced here: the GUID and generation time are kept from
pythonfmu's file, everything else comes from the class (:class:`gearfmu.fmi.FmuSlave`) and
its table, and the variable list is checked against pythonfmu's (same names, same value
references).

Element order follows the FMI 2.0 schema (``fmi2ModelDescription.xsd``): CoSimulation,
UnitDefinitions, TypeDefinitions, LogCategories, DefaultExperiment, ModelVariables,
ModelStructure.

:func:`build_model_description3` writes the FMI 3.0 description of the same table (the
native FMI 3.0 FMUs, ``gearfmu build --fmi 3``): the same variables, value references,
units, start values and dependencies, in FMI 3.0's elements (``Float64``, ``Int32``,
``Boolean``; ``Float64Type``; ``Output`` / ``InitialUnknown`` by value reference) and
the GUID as ``instantiationToken``; the elements ``q[1]`` .. ``q[n]`` of an array of the
table (:class:`gearfmu.fmi.variables.ArrayOf`) are one array variable ``q`` with
``<Dimension start="n"/>`` and the value reference of ``q[1]``.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from pythonfmu import __version__ as _pythonfmu_version

from gearfmu import __version__ as _gearfmu_version
from gearfmu.fmi.units import quantity_of, unit_of
from gearfmu.fmi.variables import Variable

__all__ = ["build_model_description", "build_model_description3", "rewrite_model_description",
           "kernel_fmu_guid", "ModelDescriptionError"]

_BASE_ORDER = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class ModelDescriptionError(ValueError):
    """pythonfmu's modelDescription does not match the slave class's table."""


def _num(x) -> str:
    return str(x) if isinstance(x, int) and not isinstance(x, bool) else repr(float(x))


def _start_text(v: Variable) -> str:
    if v.type == "Boolean":
        return "true" if v.start else "false"
    if v.type == "String":
        return str(v.start)
    return _num(v.start)


def _variable_attributes(v: Variable, vr: int) -> dict:
    """The attributes of a variable both FMI versions write on the variable's element."""
    attrib = {"name": v.name, "valueReference": str(vr), "description": v.description,
              "causality": v.causality, "variability": v.variability}
    if v.causality != "input" and v.initial is not None:
        attrib["initial"] = v.initial
    return attrib


def _type_attributes(v: Variable, nominal=("Real", "Integer")) -> dict:
    """The type's attributes of a variable (FMI 2.0: on the type element; FMI 3.0: on the
    variable's element): declared type, unit, display unit, bounds, nominal (for the types
    in `nominal`)."""
    typed = {}
    if v.type == "Real":
        if v.quantity:
            typed["declaredType"] = v.quantity
        typed["unit"] = v.unit
        if v.display_unit:
            typed["displayUnit"] = v.display_unit
    if v.type in ("Real", "Integer"):
        for key, bound in (("min", v.min), ("max", v.max)):
            if bound is not None and abs(bound) != float("inf"):
                typed[key] = _num(bound)
        if v.nominal is not None and v.type in nominal:
            typed["nominal"] = _num(v.nominal)
    return typed


def _scalar_variable(v: Variable, vr: int) -> ET.Element:
    sv = ET.Element("ScalarVariable", _variable_attributes(v, vr))
    typed = _type_attributes(v)
    if v.start is not None:
        typed["start"] = _start_text(v)
    ET.SubElement(sv, v.type, typed)
    return sv


def _unit_definitions(names) -> ET.Element:
    defs = ET.Element("UnitDefinitions")
    for name in sorted(names):
        unit = unit_of(name)
        el = ET.SubElement(defs, "Unit", {"name": unit.name})
        ET.SubElement(el, "BaseUnit", {k: str(unit.base[k]) for k in _BASE_ORDER
                                       if unit.base.get(k)})
        for display, factor in unit.display.items():
            ET.SubElement(el, "DisplayUnit", {"name": display, "factor": repr(float(factor))})
    return defs


def _quantity_attributes(name: str) -> dict:
    """The attributes of the real type of quantity `name` (FMI 2.0: on ``SimpleType/Real``;
    FMI 3.0: on ``Float64Type``, after its name)."""
    q = quantity_of(name)
    attrib = {"quantity": q.name, "unit": q.unit}
    if q.display_unit:
        attrib["displayUnit"] = q.display_unit
    return attrib


def _type_definitions(quantities) -> ET.Element:
    defs = ET.Element("TypeDefinitions")
    for name in sorted(quantities):
        el = ET.SubElement(defs, "SimpleType", {"name": quantity_of(name).name})
        ET.SubElement(el, "Real", _quantity_attributes(name))
    return defs


def _header(cls, fmi_version: str, token: tuple, tool: str, generation_date=None) -> ET.Element:
    """The root element of both versions: `token` is ``("guid", ...)`` (FMI 2.0) or
    ``("instantiationToken", ...)`` (FMI 3.0); empty attributes are left out."""
    return ET.Element("fmiModelDescription", {k: v for k, v in (
        ("fmiVersion", fmi_version), ("modelName", cls.__name__), token,
        ("description", cls.description or (cls.__doc__ or "").strip().split("\n")[0]),
        ("author", cls.author), ("version", cls.version), ("copyright", cls.copyright),
        ("license", cls.license),
        ("generationTool", tool),
        ("generationDateAndTime", generation_date),
        ("variableNamingConvention", "structured")) if v})


def _log_and_experiment(root: ET.Element, cls, default_experiment_keys: tuple,
                        describe=lambda text: text) -> None:
    """``LogCategories`` (each category's text through `describe`) and ``DefaultExperiment``
    (its attributes in the order `default_experiment_keys`), both versions."""
    if cls.log_categories:
        cats = ET.SubElement(root, "LogCategories")
        for name, text in cls.log_categories.items():
            ET.SubElement(cats, "Category", {"name": name, "description": describe(text)})
    de = cls.default_experiment
    if de is not None:
        values = {"startTime": de.start_time, "stopTime": de.stop_time,
                  "stepSize": de.step_size, "tolerance": de.tolerance}
        ET.SubElement(root, "DefaultExperiment", {k: _num(values[k]) for k in
                                                  default_experiment_keys
                                                  if values[k] is not None})


def _initial_unknowns(table) -> list:
    """The initial unknowns (both versions): outputs computed during initialisation and
    calculated parameters."""
    return [v for v in table if v.causality == "calculatedParameter" or (
        v.causality == "output" and v.initial in ("approx", "calculated"))]


_GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"


def content_guid(xml: bytes, content: bytes = b"") -> str:
    """A GUID from the content: SHA-256 over the model description (written with the
    placeholder GUID) and ``content`` (the binary's sources), as an RFC 4122 string. Two builds
    of the same FMU from the same sources get the same GUID; any change gives another."""
    import hashlib
    import uuid
    digest = hashlib.sha256(xml + b"\0" + content).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16], version=4)) + "}"


def build_model_description(cls, *, guid: str | None = None, generation_date: str | None = None,
                            content: bytes = b"", backend: str = "pythonfmu") -> bytes:
    """The complete modelDescription.xml (UTF-8 bytes) of an :class:`FmuSlave` subclass.

    Parameters
    ----------
    cls : type
        The slave class (its ``table``, ``description``, ``author``, ``version``,
        ``default_experiment``, ``log_categories``).
    guid : str or None
        The GUID the host passes to fmi2Instantiate; default :func:`content_guid` of this
        description and ``content``.
    generation_date : str or None
        Written when given (omitted by default, so that builds are reproducible).
    backend : {"pythonfmu", "native"}
        The binary this description goes with (:mod:`gearfmu.fmi.native`: the generation
        tool says so, and the binary uses the host's memory callbacks).
    """
    if backend not in ("pythonfmu", "native"):
        raise ValueError(f"backend {backend!r} is not 'pythonfmu' or 'native'")
    tool = (f"gearfmu {_gearfmu_version} (native: numba kernels compiled ahead of time)"
            if backend == "native" else f"gearfmu {_gearfmu_version} (PythonFMU {_pythonfmu_version})")
    table = cls.table
    model = cls.__name__
    root = _header(cls, "2.0", ("guid", guid or _GUID_PLACEHOLDER), tool, generation_date)
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        # first-order input and output derivatives of the kernel FMUs (FMI 2.0 section
        # 4.2.1): the definition lists them (gearfmu.fmi.shell.KernelSlave)
        "canInterpolateInputs": "true" if getattr(cls, "input_derivatives", ()) else "false",
        "maxOutputDerivativeOrder": "1" if getattr(cls, "output_derivatives", ()) else "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "false" if backend == "native" else "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    reals = [v for v in table if v.type == "Real"]
    units = {v.unit for v in reals}
    if units:
        root.append(_unit_definitions(units))
    quantities = {v.quantity for v in reals if v.quantity}
    if quantities:
        root.append(_type_definitions(quantities))
    # the order of the attributes is kept as it was written first (it enters the GUID)
    _log_and_experiment(root, cls, ("startTime", "stopTime", "stepSize", "tolerance"))
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(table):
        mv.append(_scalar_variable(v, vr))
    structure = ET.SubElement(root, "ModelStructure")
    index = {v.name: i + 1 for i, v in enumerate(table)}  # 1-based ScalarVariable index
    def unknown(parent, v, deps):
        deps = [str(i) for i in sorted(deps)]
        ET.SubElement(parent, "Unknown", {"index": str(index[v.name]),
                                          "dependencies": " ".join(deps),
                                          "dependenciesKind": " ".join(["dependent"] * len(deps))})

    outputs = table.of("output")
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for v in outputs:
            unknown(node, v, {index[d] for d in v.depends_on})
    # Initial unknowns: outputs computed during initialisation and calculated parameters.
    # They may depend on the inputs they feed through and on every exact parameter.
    params = {index[v.name] for v in table if v.causality == "parameter"}
    unknowns = _initial_unknowns(table)
    if unknowns:
        node = ET.SubElement(structure, "InitialUnknowns")
        for v in unknowns:
            unknown(node, v, {index[d] for d in v.depends_on or ()} | params)
    ET.indent(root, space="  ")
    xml = b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"
    if guid is None:
        xml = xml.replace(_GUID_PLACEHOLDER.encode(), content_guid(xml, content).encode())
    return xml


def rewrite_model_description(pythonfmu_xml: bytes, cls, content: bytes = b"",
                              guid: str | None = None) -> bytes:
    """Replace pythonfmu's modelDescription.xml by :func:`build_model_description`.

    Parameters
    ----------
    pythonfmu_xml : bytes
        The file pythonfmu wrote.
    cls : type
        The slave class the FMU was built from.
    content : bytes
        What else determines the FMU (its sources), hashed into the GUID.
    guid : str or None
        The GUID to write instead (a kernel FMU's :func:`kernel_fmu_guid`).

    Raises
    ------
    ModelDescriptionError
        pythonfmu's variables (names in value-reference order) differ from the table.
    """
    old = ET.fromstring(pythonfmu_xml)
    theirs = [(int(sv.get("valueReference")), sv.get("name"))
              for sv in old.iter("ScalarVariable")]
    ours = [(vr, v.name) for vr, v in enumerate(cls.table)]
    if sorted(theirs) != ours:
        raise ModelDescriptionError(f"{cls.__name__}: pythonfmu registered {sorted(theirs)}, "
                                    f"the table says {ours}")
    return build_model_description(cls, content=content, guid=guid)


def kernel_fmu_guid(cls, sources: bytes = b"") -> str:
    """The GUID of an FMU whose logic is its kernels (:class:`gearfmu.fmi.shell.KernelSlave`),
    the same for both backends: a hash of its model description (native flavour, placeholder
    GUID) and `sources` (what its kernels and the layer around them are built from). Equal
    GUIDs are what lets an FMU state of one backend restore in the other (the state carries
    the GUID: docs/fmu-state.md)."""
    xml = build_model_description(cls, guid=_GUID_PLACEHOLDER, backend="native")
    return content_guid(xml, sources)


_FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def _variable3(v: Variable, vr: int) -> ET.Element:
    """One FMI 3.0 variable element (``Float64``, ``Int32``, ``Boolean``, ``String``)."""
    attrib = {**_variable_attributes(v, vr), **_type_attributes(v, nominal=("Real",))}
    el = ET.Element(_FMI3_TYPE[v.type], {k: x for k, x in attrib.items() if x != ""})
    if v.start is not None:
        if v.type == "String":
            ET.SubElement(el, "Start", {"value": str(v.start)})
        else:
            el.set("start", _start_text(v))
    return el


def build_model_description3(cls, *, guid: str) -> bytes:
    """The FMI 3.0 modelDescription.xml (UTF-8 bytes) of the kernel FMU class `cls`, for the
    native backend's FMI 3.0 face (``gearfmu/fmi/native/fmi3_layer.c``): co-simulation
    without event mode, FMU states got, set and serialized, `guid` as the
    ``instantiationToken`` (the GUID of the FMI 2.0 FMU of the same definition and
    sources: :func:`kernel_fmu_guid`). The independent variable ``time`` [s] has the value
    reference after the table's."""
    table = cls.table
    model = cls.__name__
    root = _header(cls, "3.0", ("instantiationToken", guid),
                   f"gearfmu {_gearfmu_version} (native: numba kernels compiled ahead of time)")
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model,
        "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivative": "false",
        "providesAdjointDerivatives": "false",
        "providesPerElementDependencies": "false",
        "maxOutputDerivativeOrder": "1" if getattr(cls, "output_derivatives", ()) else "0",
        "canHandleVariableCommunicationStepSize": "true",
        "hasEventMode": "false",
        # the host's intermediateUpdate callback at each Poincare-section crossing, the
        # intermediate variables (intermediateUpdate="true") the class's intermediate_outputs
        "providesIntermediateUpdate": "true" if getattr(cls, "intermediate_outputs", ())
                                      else "false",
        # early return at the model's events (class attribute early_return_events)
        "mightReturnEarlyFromDoStep": "true" if getattr(cls, "early_return_events", ())
                                      else "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
    })
    reals = [v for v in table if v.type == "Real"]
    root.append(_unit_definitions({v.unit for v in reals} | {"s"}))
    quantities = sorted({v.quantity for v in reals if v.quantity})
    if quantities:
        defs = ET.SubElement(root, "TypeDefinitions")
        for name in quantities:
            ET.SubElement(defs, "Float64Type", {"name": quantity_of(name).name,
                                                **_quantity_attributes(name)})
    _log_and_experiment(root, cls, ("startTime", "stopTime", "tolerance", "stepSize"),
                        describe=lambda text: text.replace("fmi2", "fmi3"))
    mv = ET.SubElement(root, "ModelVariables")
    inter = set(getattr(cls, "intermediate_outputs", ()))
    for vr, v in enumerate(table):
        if v.array is not None and v.array.index > 1:
            continue                    # an element of the array written at its first
        el = _variable3(v, vr)
        if v.array is not None:
            # one array variable of the elements name[1] .. name[n] (FMI 3.0 section
            # 2.4.7.3: a Dimension of fixed size; values serialized in element order)
            el.set("name", v.array.name)
            el.set("description", v.array.description)
            ET.SubElement(el, "Dimension", {"start": str(v.array.size)})
        if v.name in inter:
            el.set("intermediateUpdate", "true")
        mv.append(el)
    # the independent variable (FMI 3.0 requires one), after the table's (fmi3_layer.c:
    # fmi3GetFloat64 of value reference NV gives the FMU's time)
    ET.SubElement(mv, "Float64", {"name": "time", "valueReference": str(len(table)),
                                  "description": "Simulation time", "causality": "independent",
                                  "variability": "continuous", "unit": "s"})
    structure = ET.SubElement(root, "ModelStructure")
    vref = {v.name: i for i, v in enumerate(table)}

    def unknown(tag, v, deps):
        deps = [str(i) for i in sorted(deps)]
        attrib = {"valueReference": str(vref[v.name])}
        if deps:
            attrib.update(dependencies=" ".join(deps),
                          dependenciesKind=" ".join(["dependent"] * len(deps)))
        else:
            attrib["dependencies"] = ""
        ET.SubElement(structure, tag, attrib)

    # an array is one unknown (its first element's value reference): the dependencies are
    # those of whole variables (FMI 3.0 section 2.4.8)
    whole = [v for v in table if v.array is None or v.array.index == 1]
    for v in whole:
        if v.causality == "output":
            unknown("Output", v, {vref[d] for d in v.depends_on})
    params = {vref[v.name] for v in table if v.causality == "parameter"}
    for v in _initial_unknowns(whole):
        unknown("InitialUnknown", v, {vref[d] for d in v.depends_on or ()} | params)
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"
