"""Helpers that several test modules share (FMU stepping, the Motor and Load laws): a test
module imports from here, never from another test module."""
from __future__ import annotations

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from gearfmu.physics.params import GearPairParams

# the FMUs' start values: the nominal torques of GearPairParams (M10 = M20 R1 / R2), at full
# precision; the DC and Kloss defaults are 2 M10 and 2.5 M10
M10_NOM = GearPairParams().M1.M0
M20_NOM = GearPairParams().M2.M0
ERROR, DISCARD = 3, 2

# value references = positions in the variable tables of fmus/Motor.py and fmus/Load.py
OMEGA, M, LAW, M0, M_STALL, OMEGA_NOLOAD, M_K, S_K, OMEGA_SYNC = range(9)
M20, A = 2, 3


def motor_law(law, omega, M0=M10_NOM, M_stall=2 * M10_NOM, omega_noload=1671.0, M_k=2.5 * M10_NOM,
              s_k=0.2, omega_sync=875.0):
    """The three torque laws of the issue, as written there."""
    if law == 1:
        return M0 + 0.0 * omega
    if law == 2:
        return M_stall * (1.0 - omega / omega_noload)
    s = (omega_sync - omega) / omega_sync
    return 2.0 * M_k / (s / s_k + s_k / s)


def load_law(omega, M20=M20_NOM, a=0.0):
    return M20 + a * omega ** 2


def start(slave, reals=(), integers=()):
    """setupExperiment .. exitInitializationMode with the given (vr, value) pairs."""
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    for vr, value in reals:
        slave.setReal([vr], [value])
    for vr, value in integers:
        slave.setInteger([vr], [value])
    slave.exitInitializationMode()


def open_slave(path, name="inst", log=None, unzipdir=None):
    import fmpy
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    md = read_model_description(str(path))
    d = unzipdir or fmpy.extract(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    cb = fmi2CallbackFunctions()
    sink = log if log is not None else []
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: sink.append((st, msg.decode())))
    s.instantiate(callbacks=cb)
    s._keep = cb
    return s, md


def output_refs(md):
    reals = [v.valueReference for v in md.modelVariables if v.type == "Real" and v.causality == "output"]
    ints = [v.valueReference for v in md.modelVariables if v.type == "Integer" and v.causality == "output"]
    return reals, ints


def trajectory(path, h, n):
    return trajectory_with(path, h, n, {})


def trajectory_with(path, h, n, start: dict):
    """Outputs (Real, then Integer) after initialisation and after each of n steps of h,
    with the Real parameters `start` set in initialisation mode."""
    s, md = open_slave(path)
    reals, ints = output_refs(md)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for name, value in start.items():
        s.setReal([vr[name]], [value])
    s.exitInitializationMode()
    rows = [s.getReal(reals) + list(map(float, s.getInteger(ints)))]
    for k in range(n):
        s.doStep(k * h, h)
        rows.append(s.getReal(reals) + list(map(float, s.getInteger(ints))))
    s.terminate()
    s.freeInstance()
    return np.array(rows)


def unzip_fmu(fmu, dest):
    """Extract `fmu` into `dest` (for a C host that loads its binary); returns (its model
    description, {variable name: value reference})."""
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    md = read_model_description(str(fmu))
    return md, {v.name: v.valueReference for v in md.modelVariables}


def host_reads(out, command, convert):
    """{instance: [convert(value) of each `command` line ("gr", "grx") in order]} of the
    output of tests/c_host/host.c."""
    import re

    result, current = {}, None
    for line in out.splitlines():
        m = re.match(r"cmd inst:(\w+) status", line)
        if m:
            current = result.setdefault(m[1], [])
        elif line.startswith(command + " "):
            current.append(convert(line.split()[2]))
    return result
