"""Helpers that several test modules share (FMU stepping, the Motor and Load laws): a test
module imports from here, never from another test module."""
from __future__ import annotations

import math

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave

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


class FmuRun:
    """One instance of an FMU of either FMI version behind the same calls."""

    def __init__(self, path, fmi, name="inst", log=None, early_return=False):
        self.md = read_model_description(str(path))
        self.fmi = fmi
        self.log = log if log is not None else []
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [v.valueReference for v in self.md.modelVariables
                        if v.causality == "output" and v.type in ("Real", "Float64")]
        # the values of the outputs (an FMI 3.0 array counts its elements): FlexibleTrain's
        # q and q_dot are FMI 3.0 arrays, the FMI 2.0 scalars q[k] in the same order
        self.n_outputs = sum(math.prod(v.shape) if v.shape else 1 for v in self.md.modelVariables
                             if v.valueReference in set(self.outputs))
        self.int_outputs = [v.valueReference for v in self.md.modelVariables
                            if v.causality == "output" and v.type in ("Integer", "Int32")]
        d = extract(str(path))
        ident = self.md.coSimulation.modelIdentifier
        if fmi == 2:
            self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=d, modelIdentifier=ident,
                               instanceName=name)
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(
                lambda env, inst, st, cat, msg: self.log.append((st, msg.decode())))
            self.s.instantiate(callbacks=cb)
            self._keep = cb
        else:
            self.s = FMU3Slave(guid=self.md.guid, unzipDirectory=d, modelIdentifier=ident,
                               instanceName=name)
            self.s.instantiate(earlyReturnAllowed=early_return, logMessage=lambda env, st, cat,
                               msg: self.log.append((st, msg.decode())))
        self.t = 0.0

    def start(self, reals=(), ints=()):
        if self.fmi == 2:
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
        else:
            self.s.enterInitializationMode(startTime=0.0)
        for name, x in reals:
            self.set(name, x)
        for name, x in ints:
            (self.s.setInteger if self.fmi == 2 else self.s.setInt32)([self.vr[name]], [x])
        self.s.exitInitializationMode()

    def set(self, name, x):
        (self.s.setReal if self.fmi == 2 else self.s.setFloat64)([self.vr[name]], [x])

    def reals(self, vrs=None):
        if vrs is None:
            vrs = self.outputs
            if self.fmi == 3:
                return list(self.s.getFloat64(vrs, nValues=self.n_outputs))
        return list((self.s.getReal if self.fmi == 2 else self.s.getFloat64)(vrs))

    def real(self, *names):
        vrs = [self.vr[n] for n in names]
        return (self.s.getReal if self.fmi == 2 else self.s.getFloat64)(vrs)

    def vector(self, name):
        """The array `name`: FMI 2.0 its scalars name[1..n], FMI 3.0 the array variable."""
        if self.fmi == 2:
            n = sum(1 for k in self.vr if k.startswith(name + "["))
            return np.array(self.s.getReal([self.vr[f"{name}[{k + 1}]"] for k in range(n)]))
        v = next(v for v in self.md.modelVariables if v.name == name)
        return np.array(self.s.getFloat64([self.vr[name]], nValues=math.prod(v.shape)))

    def ints(self):
        if not self.int_outputs:
            return []
        return list((self.s.getInteger if self.fmi == 2 else self.s.getInt32)(self.int_outputs))

    def step(self, h):
        self.s.doStep(self.t, h)
        self.t += h

    def get_state(self):
        return self.s.getFMUstate() if self.fmi == 2 else self.s.getFMUState()

    def set_state(self, state):
        (self.s.setFMUstate if self.fmi == 2 else self.s.setFMUState)(state)

    def serialize(self, state):
        return bytes(self.s.serializeFMUstate(state) if self.fmi == 2
                     else self.s.serializeFMUState(state))

    def deserialize(self, data):
        return (self.s.deSerializeFMUstate(data) if self.fmi == 2
                else self.s.deserializeFMUState(data))

    def close(self):
        self.s.freeInstance()


#: (the monodromy check's and the integrator's tests at the contact wall) an n = 1 orbit of the speed-scale study's reading C (docs/calibration.md) at zeta_g = 0.05
#: and Omega1 = 0.0155487727, where continue_orbit stopped it (from 0.0975 down): the journal
#: of bearing 2 reaches eps = 0.994992, within 1e-5 of eps_contact = 0.995, so the check's
#: run from y0 + h v slides along the contact wall and stops. Before the one-sided
#: difference the check raised ShootingError there and the study's branch was lost.
EDGE_LAM = 0.0155487727
EDGE_Y0 = [0.13643165947506838, -0.613692037165678, 1.3281264042206984, 0.12521967591959604,
           0.9870811809671085, 0.001562738090894596, -0.0046139651085490155,
           0.0015494929492146459, -3.713716876320267e-05, 5.180800245841793e-06]

#: (the monodromy check's test near a grazing orbit) the period-2 orbit of the nominal set
#: (reading A, docs/calibration.md) at zeta_g = 0.005, Omega1 = GRAZE_LAM, where the check at
#: h = 1e-5 failed in the speed-scale study (relative error 5.2e-4): the flow map bends
#: sharply there, the difference reaches M v at smaller steps
GRAZE_LAM = 0.03191802572363313
GRAZE_Y0 = [0.2447697946202818, -0.3769064362463767, 1.3127015621125337, 0.23296018261204085,
            0.9463423002826916, 0.00040459013121422533, 0.0014837673705097262,
            0.010806811755293109, -2.0383924198005826e-05, -0.00018409262486410692]
