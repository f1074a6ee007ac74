"""Write a co-simulated system as an SSP 1.0 archive (System Structure and Parameterization).

The archive holds::

    SystemStructure.ssd        the system: components, connectors, connections, a parameter
                               binding, the default experiment, the master settings
    resources/<FMU files>      each FMU once
    resources/<name>.ssv       the parameter values as an SSV parameter set

Parameter names in the SSV are hierarchical names inside the system, ``"<component>.<var>"``
(SSP 1.0, section on ParameterBindings), bound at the system level, which is also the form
that ``fmpy.ssp.simulation.simulate_ssp(..., parameter_set=...)`` applies. Units are written
when the FMU defines them (``UnitDefinitions``), as ``ssc:Unit`` elements of the set.

Connectors: every output of every component, and the inputs that are connected. SSP allows
omitting unconnected ports, and fmpy 0.3.32's ``get_connections`` mis-wires an input
connector that no connection ends at (it reuses the previous loop's source path), so
unconnected inputs are left out on purpose.

The master settings (algorithm, step, max_rejections) have no SSP 1.0 element; they are
written as an ``ssc:Annotation`` of type ``org.gearfmu.master``.
"""
from __future__ import annotations

import datetime
import os
import warnings
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from gearfmu import __version__
from gearfmu.cosim.errors import ConfigurationError, CosimError
from gearfmu.cosim.master import MasterOptions, System

__all__ = ["write_ssp", "NS", "ANNOTATION_TYPE"]

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "gearfmu": "urn:gearfmu:ssp:master",
}
ANNOTATION_TYPE = "org.gearfmu.master"
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _value_text(var_type: str, value) -> tuple[str, str]:
    """(SSV element name, value literal)."""
    if var_type == "Real":
        return "Real", repr(float(value))
    if var_type in ("Integer", "Enumeration"):
        return "Integer", str(int(value))
    if var_type == "Boolean":
        return "Boolean", "true" if value else "false"
    return "String", str(value)


def _type_element(parent, var_type: str) -> None:
    if var_type in ("Real", "Integer", "Boolean", "String"):
        ET.SubElement(parent, _q("ssc", var_type))


def _unit_of(var):
    if var.unit:
        return var.unit
    dt = getattr(var, "declaredType", None)
    return getattr(dt, "unit", None) if dt is not None else None


def write_ssp(path, components, connections=(), *, name: str = "system",
              options: MasterOptions | None = None, validate: bool = True) -> Path:
    """Write the system as an SSP 1.0 archive.

    Parameters
    ----------
    path : path-like
        The ``.ssp`` file to write (overwritten).
    components, connections
        As for :class:`~gearfmu.cosim.System` (checked the same way).
    name : str
        Name of the system structure and of the system.
    options : MasterOptions or None
        Start/stop go to ``DefaultExperiment``; algorithm, step and max_rejections to the
        ``org.gearfmu.master`` annotation.
    validate : bool
        Check the SSD and SSV against the SSP 1.0 schemas shipped with fmpy.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ConfigurationError
        The system description is invalid.
    CosimError
        The written XML does not validate against the SSP 1.0 schema.
    """
    path = Path(path)
    opts = options if options is not None else MasterOptions(step=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an algebraic-loop warning is not the writer's business
        system = System(components, connections, options=opts)  # validation only, not loaded
    try:
        return _write(path, system, name, options, validate)
    finally:
        system.close()


def _write(path: Path, system: System, name: str, options, validate: bool) -> Path:
    if not name or not isinstance(name, str):
        raise ConfigurationError("write_ssp(name=...)", f"must be a non-empty string, got {name!r}")
    # FMU resources, each file once, unique archive names
    sources: dict[str, str] = {}
    used: set[str] = set()
    for comp in system.components.values():
        key = os.fspath(comp.info.path)
        if key in sources:
            continue
        base, n = comp.info.path.stem, 0
        arc = f"resources/{base}.fmu"
        while arc in used:
            n += 1
            arc = f"resources/{base}-{n}.fmu"
        used.add(arc)
        sources[key] = arc
    ssv_name = f"resources/{name}.ssv"
    connected_inputs = {}
    for c in system.connections:
        (_, _), (tc, tv) = c.split()
        connected_inputs.setdefault(tc, set()).add(tv)

    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    root = ET.Element(_q("ssd", "SystemStructureDescription"),
                      {"version": "1.0", "name": name,
                       "generationTool": f"gearfmu {__version__}",
                       "generationDateAndTime": now})
    sysel = ET.SubElement(root, _q("ssd", "System"), {"name": name})
    pbs = ET.SubElement(sysel, _q("ssd", "ParameterBindings"))
    ET.SubElement(pbs, _q("ssd", "ParameterBinding"), {"source": ssv_name})
    elements = ET.SubElement(sysel, _q("ssd", "Elements"))
    for cname, comp in system.components.items():
        el = ET.SubElement(elements, _q("ssd", "Component"),
                           {"name": cname, "source": sources[os.fspath(comp.info.path)],
                            "type": "application/x-fmu-sharedlibrary",
                            "implementation": "CoSimulation"})
        ports = [(v, "output") for v in comp.info.outputs]
        ports += [(v, "input") for v in comp.info.inputs if v in connected_inputs.get(cname, ())]
        if ports:
            conns = ET.SubElement(el, _q("ssd", "Connectors"))
            for vname, kind in ports:
                cel = ET.SubElement(conns, _q("ssd", "Connector"), {"name": vname, "kind": kind})
                _type_element(cel, comp.info.variables[vname].type)
    if system.connections:
        cons = ET.SubElement(sysel, _q("ssd", "Connections"))
        for c in system.connections:
            (sc, sv), (tc, tv) = c.split()
            ET.SubElement(cons, _q("ssd", "Connection"),
                          {"startElement": sc, "startConnector": sv,
                           "endElement": tc, "endConnector": tv})
    if options is not None:
        de = {"startTime": repr(float(options.start))}
        if options.stop is not None:
            de["stopTime"] = repr(float(options.stop))
        ET.SubElement(root, _q("ssd", "DefaultExperiment"), de)
        anns = ET.SubElement(root, _q("ssd", "Annotations"))
        ann = ET.SubElement(anns, _q("ssc", "Annotation"), {"type": ANNOTATION_TYPE})
        ET.SubElement(ann, _q("gearfmu", "Master"),
                      {"algorithm": options.algorithm, "step": repr(float(options.step)),
                       "maxRejections": str(options.max_rejections)})

    # parameter set
    ps = ET.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": name,
                                                 "generationTool": f"gearfmu {__version__}",
                                                 "generationDateAndTime": now})
    params = ET.SubElement(ps, _q("ssv", "Parameters"))
    units = {}
    for cname, comp in system.components.items():
        udefs = {u.name: u for u in comp.info.model_description.unitDefinitions}
        for pname, value in comp.parameters.items():
            var = comp.info.variables[pname]
            tag, text = _value_text(var.type, value)
            p = ET.SubElement(params, _q("ssv", "Parameter"), {"name": f"{cname}.{pname}"})
            attrs = {"value": text}
            unit = _unit_of(var) if tag == "Real" else None
            if unit and unit in udefs:
                attrs["unit"] = unit
                units.setdefault(unit, udefs[unit])
            ET.SubElement(p, _q("ssv", tag), attrs)
    if units:
        uel = ET.SubElement(ps, _q("ssv", "Units"))
        for uname, u in units.items():
            un = ET.SubElement(uel, _q("ssc", "Unit"), {"name": uname})
            b = u.baseUnit
            battrs = {}
            if b is not None:
                for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
                    if getattr(b, k, 0):
                        battrs[k] = str(int(getattr(b, k)))
                if getattr(b, "factor", 1.0) not in (None, 1.0):
                    battrs["factor"] = repr(float(b.factor))
                if getattr(b, "offset", 0.0) not in (None, 0.0):
                    battrs["offset"] = repr(float(b.offset))
            ET.SubElement(un, _q("ssc", "BaseUnit"), battrs)

    ssd_bytes = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    ssv_bytes = ET.tostring(ps, encoding="UTF-8", xml_declaration=True)
    if validate:
        _validate(ssd_bytes, "SystemStructureDescription.xsd", "SystemStructure.ssd")
        _validate(ssv_bytes, "SystemStructureParameterValues.xsd", ssv_name)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", ssd_bytes)
            zf.writestr(ssv_name, ssv_bytes)
            for src, arc in sources.items():
                zf.write(src, arc)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)  # no .part left behind
        raise
    return path


def _validate(data: bytes, schema: str, what: str) -> None:
    from lxml import etree
    from fmpy.ssp.ssd import validate_tree

    try:
        validate_tree(etree.fromstring(data), schema)
    except Exception as e:  # noqa: BLE001 - fmpy raises bare Exception
        raise CosimError(f"{what} does not validate against the SSP 1.0 schema: {e}") from e
