"""Scenario files: a co-simulated (or directly integrated) system and its run, in TOML.

A scenario names the FMUs, their parameters, the connections, the run and the analyses.
All quantities are SI (s, m, N, N m, rad, rad/s). Example::

    name = "nominal"                       # results/<name>/ ; default: the file's stem
    description = "six-DOF gear pair driven by a motor, loaded by a brake"
    mode = "cosim"                         # or "direct": same system, monolithic kernels
    main = "gear"                          # default record = its outputs and Real inputs
    # top-level keys must come before the first [table]:
    connections = ["motor.M -> gear.M1", "gear.omega1 -> motor.omega",
                   "load.M -> gear.M2", "gear.omega2 -> load.omega"]

    [fmus.gear]
    path = "GearPair6.fmu"                 # relative to this file, or to --fmu-dir
    [fmus.gear.parameters]
    k_g = 1.0e8

    [fmus.motor]
    path = "Motor.fmu"
    parameters = { M0 = 10.0 }

    [fmus.load]
    path = "Load.fmu"

    [run]
    start = 0.0
    stop = 0.2
    step = 1.0e-5
    algorithm = "gauss-seidel"             # or "jacobi"
    record = ["gear.u1", "gear.v1"]        # default: outputs + Real inputs of `main`
    transient = 0.1                        # seconds not recorded
    max_rejections = 4                     # halvings of a step after fmi2Discard
    checkpoint_interval = 32               # macro steps between rollback checkpoints
    record_every = 1                       # record every n-th communication point

    [analyses.poincare]                    # placeholders for the analysis code
    [analyses.spectrum]
    [analyses.orbit]

    [sweep]                                # executed by the sweep code
    parameter = "motor.Omega"
    start = 0.5
    stop = 3.0
    num = 26                               # or: values = [0.5, 1.0, 1.5]
    direction = "both"                     # "up", "down" or "both" (default)
    continuation = true

Connections may also be written as ``[[connections]]`` tables with ``from``/``to`` keys.

Every problem is a :class:`ScenarioError` whose message starts with the file, the key
(dotted TOML path, e.g. ``fmus.gear.parameters.k_g`` or ``connections[2]``) and the reason;
the subclass says which kind: :class:`ScenarioSyntaxError`, :class:`UnknownKeyError` (with
a did-you-mean), :class:`MissingKeyError`, :class:`ScenarioTypeError`,
:class:`ScenarioValueError`, :class:`MissingFMUError`, :class:`UnknownVariableError`
(checked against the FMU's modelDescription), :class:`CausalityError`.

:func:`run_scenario` runs a cosim scenario and writes ``timeseries.csv`` and
``summary.json``; :func:`export_ssp` writes the system as an SSP 1.0 archive.
"""
from __future__ import annotations

import json
import math
import os
import re
import sys
import time as _time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from gearfmu.cosim.errors import ConfigurationError
from gearfmu.cosim.master import ALGORITHMS, ComponentSpec, Connection, MasterOptions, System
from gearfmu.cosim.model import EXCHANGE_TYPES, FMUInfo, did_you_mean, read_info
from gearfmu.errors import GearfmuError

__all__ = [
    "Scenario", "FMUEntry", "RunConfig", "SweepConfig", "Result",
    "load_scenario", "run_scenario", "export_ssp",
    "ScenarioError", "ScenarioSyntaxError", "UnknownKeyError", "MissingKeyError",
    "ScenarioTypeError", "ScenarioValueError", "MissingFMUError", "UnknownVariableError",
    "CausalityError", "MODES", "ANALYSES", "SWEEP_DIRECTIONS",
]

MODES = ("cosim", "direct")
ANALYSES = ("poincare", "spectrum", "orbit", "mesh_force", "campbell", "frequency_response")
SWEEP_DIRECTIONS = ("up", "down", "both")

_TOP_KEYS = ("name", "description", "mode", "main", "fmus", "connections", "run", "analyses",
             "sweep")
_FMU_KEYS = ("path", "model", "parameters")
_RUN_KEYS = ("start", "stop", "step", "algorithm", "record", "transient", "max_rejections",
             "checkpoint_interval",
             "record_every")
_SWEEP_KEYS = ("parameter", "values", "start", "stop", "num", "direction", "continuation",
               "transient", "points")
_CONNECTION_KEYS = ("from", "to")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_COMPONENT_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


# ---------------------------------------------------------------------- errors
class ScenarioError(GearfmuError, ValueError):
    """A scenario file is wrong.

    Attributes
    ----------
    file : pathlib.Path
        The scenario file.
    key : str
        Dotted TOML path of the offending entry (``"run.step"``, ``"connections[1]"``).
    reason : str
        What is wrong and, where possible, what would be right.
    """

    def __init__(self, file, key: str, reason: str):
        self.file = Path(file)
        self.key = key
        self.reason = reason
        super().__init__(f"{os.fspath(file)}: {key}: {reason}")


class ScenarioSyntaxError(ScenarioError):
    """The file is not valid TOML (the key is the line/column)."""


class UnknownKeyError(ScenarioError):
    """A key that the scenario format does not have (the reason suggests close names)."""


class MissingKeyError(ScenarioError):
    """A required key is absent."""


class ScenarioTypeError(ScenarioError, TypeError):
    """A value has the wrong type (e.g. a string where a number is needed)."""


class ScenarioValueError(ScenarioError):
    """A value is out of range or malformed."""


class MissingFMUError(ScenarioError):
    """An FMU file is not found (the reason lists where it was looked for)."""


class UnknownVariableError(ScenarioError):
    """A component, port or variable that is not in the system / the FMU's modelDescription."""


class CausalityError(ScenarioError):
    """A connection or parameter uses a variable of the wrong causality."""


_KIND_TO_ERROR = {"unknown": UnknownVariableError, "causality": CausalityError,
                  "type": ScenarioTypeError, "value": ScenarioValueError}


# ---------------------------------------------------------------------- data
@dataclass(frozen=True)
class FMUEntry:
    """One ``[fmus.<name>]`` table.

    Attributes
    ----------
    name : str
        Instance name in the system.
    path : pathlib.Path or None
        Absolute FMU path (None only in ``mode = "direct"`` when the file does not exist).
    declared_path : str or None
        The ``path`` as written.
    model : str or None
        Model name: the FMU's ``modelName``, else the ``model`` key, else the file stem.
    parameters : dict
        Variable name -> value (converted to the variable's type when the FMU is known).
    """

    name: str
    path: Path | None
    declared_path: str | None
    model: str | None
    parameters: Mapping = field(default_factory=dict)


@dataclass(frozen=True)
class RunConfig:
    """The ``[run]`` table (times in s)."""

    stop: float
    step: float
    start: float = 0.0
    algorithm: str = "gauss-seidel"
    record: tuple = ()
    transient: float = 0.0
    max_rejections: int = 4
    record_every: int = 1
    checkpoint_interval: int = 32


@dataclass(frozen=True)
class SweepConfig:
    """The ``[sweep]`` table (validated here, executed by the sweep code).

    Attributes
    ----------
    parameter : str
        FMU-qualified parameter (``"motor.Omega"``).
    values : tuple of float
        The values, ascending.
    direction : {"up", "down", "both"}
        Default "both" (as :class:`gearfmu.sweep.SweepSpec`).
    continuation : bool
        Start each point from the previous point's final state.
    """

    parameter: str
    values: tuple
    direction: str = "both"
    continuation: bool = True
    transient: int = 300        #: forcing periods simulated and discarded at each value
    points: int = 100           #: Poincare points kept at each value

    def sequence(self) -> tuple:
        """The values in execution order: ascending (up), descending (down), or ascending
        then descending without repeating the turning point (both)."""
        up = tuple(self.values)
        if self.direction == "up":
            return up
        if self.direction == "down":
            return up[::-1]
        return up + up[-2::-1]


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario (see the module docstring for the format)."""

    file: Path
    name: str
    description: str
    mode: str
    main: str
    fmus: Mapping
    connections: tuple
    run: RunConfig
    analyses: Mapping
    sweep: SweepConfig | None = None

    def component_specs(self) -> list[ComponentSpec]:
        """The FMUs as :class:`~gearfmu.cosim.ComponentSpec` (all FMU files must exist)."""
        out = []
        for e in self.fmus.values():
            if e.path is None:
                raise MissingFMUError(self.file, f"fmus.{e.name}.path",
                                      "this FMU file was not found; it is needed to co-simulate "
                                      "or export the scenario")
            out.append(ComponentSpec(e.name, e.path, dict(e.parameters)))
        return out

    def master_options(self, **overrides) -> MasterOptions:
        """:class:`~gearfmu.cosim.MasterOptions` from ``[run]`` (keyword overrides allowed)."""
        r = self.run
        kw = dict(step=r.step, algorithm=r.algorithm, start=r.start, stop=r.stop,
                  max_rejections=r.max_rejections, checkpoint_interval=r.checkpoint_interval)
        kw.update(overrides)
        return MasterOptions(**kw)

    def system(self, *, unzip_dir=None, **overrides) -> System:
        """A (not yet initialised) :class:`~gearfmu.cosim.System` of this scenario."""
        return System(self.component_specs(), self.connections,
                      options=self.master_options(**overrides), unzip_dir=unzip_dir)


#: recorded samples an analysis needs at least (spectrum: a uniform grid of 8, the
#: section interpolation: 4)
_MIN_SAMPLES = {"spectrum": 8, "poincare": 4, "orbit": 2, "mesh_force": 2}
#: at most this many communication steps per run (``step = 1e-300`` fails at load)
MAX_STEPS = 1e9
#: a step must be at least this many ulps of the largest time of the run
_RESOLUTION = 1e6


# ---------------------------------------------------------------------- loading
class _Checker:
    """Helpers that raise errors naming the file and the key."""

    def __init__(self, file: Path):
        self.file = file

    def fail(self, cls, key, reason):
        raise cls(self.file, key, reason)

    def keys(self, table: dict, allowed, prefix: str) -> None:
        for k in table:
            if k not in allowed:
                key = f"{prefix}.{k}" if prefix else k
                self.fail(UnknownKeyError, key, f"unknown key {k!r}" + did_you_mean(k, allowed)
                          + f"; allowed here: {', '.join(allowed)}")

    def table(self, value, key) -> dict:
        if not isinstance(value, dict):
            self.fail(ScenarioTypeError, key, f"must be a table, got {_tname(value)} {value!r}")
        return value

    def number(self, table, name, prefix, *, default=None, required=False) -> float:
        key = f"{prefix}.{name}"
        if name not in table:
            if required:
                self.fail(MissingKeyError, key, "required number (SI units) is missing")
            return default
        v = table[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(ScenarioTypeError, key, f"must be a number, got {_tname(v)} {v!r}")
        if not math.isfinite(v):
            self.fail(ScenarioValueError, key, f"must be finite, got {v!r}")
        return float(v)

    def integer(self, table, name, prefix, *, default, minimum) -> int:
        key = f"{prefix}.{name}"
        if name not in table:
            return default
        v = table[name]
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(ScenarioTypeError, key, f"must be an integer, got {_tname(v)} {v!r}")
        if v < minimum:
            self.fail(ScenarioValueError, key, f"must be >= {minimum}, got {v}")
        return v

    def string(self, table, name, prefix, *, default=None, choices=None) -> str:
        key = f"{prefix}.{name}" if prefix else name
        if name not in table:
            return default
        v = table[name]
        if not isinstance(v, str):
            self.fail(ScenarioTypeError, key, f"must be a string, got {_tname(v)} {v!r}")
        if choices is not None and v not in choices:
            self.fail(ScenarioValueError, key, f"must be one of {list(choices)}, got {v!r}"
                      + did_you_mean(v, choices))
        return v

    def boolean(self, table, name, prefix, *, default) -> bool:
        key = f"{prefix}.{name}"
        if name not in table:
            return default
        v = table[name]
        if not isinstance(v, bool):
            self.fail(ScenarioTypeError, key, f"must be true or false, got {_tname(v)} {v!r}")
        return v


def _tname(v) -> str:
    return {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)


def _resolve_fmu(declared: str, scenario_dir: Path, fmu_dir: Path | None) -> tuple[Path | None, list]:
    p = Path(declared).expanduser()
    if p.is_absolute():
        cands = [p]
    else:
        # with --fmu-dir the file is looked up there (as written, then by its name), first;
        # last in ./fmus, where `gearfmu build` puts them (a shipped scenario's FMUs when
        # gearfmu is installed as a package)
        cands = ([fmu_dir / p, fmu_dir / p.name] if fmu_dir is not None else []) + \
            [scenario_dir / p, Path.cwd() / "fmus" / p.name]
    for c in cands:
        if c.is_file():
            return c.resolve(), cands
    return None, cands


def load_scenario(path, *, fmu_dir=None) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : path-like
        The ``.toml`` scenario.
    fmu_dir : path-like or None
        Extra directory for relative FMU paths; searched before the scenario's directory.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        (a subclass) naming the file, the key and the reason.
    """
    file = Path(path)
    ck = _Checker(file)
    try:
        raw = file.read_bytes()
    except OSError as e:
        raise ScenarioError(file, "(file)", f"cannot read the scenario: {e.strerror or e}") from e
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise ScenarioSyntaxError(file, "(file)", f"not UTF-8 text: {e}") from e
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"\s*\(at line (\d+), column (\d+)\)", str(e))
        where = f"line {m.group(1)}, column {m.group(2)}" if m else "(file)"
        text = str(e).replace(m.group(0), "") if m else str(e)
        raise ScenarioSyntaxError(file, where, f"invalid TOML: {text}") from e
    fmu_dir = None if fmu_dir is None else Path(fmu_dir)
    ck.keys(doc, _TOP_KEYS, "")

    name = ck.string(doc, "name", "", default=file.stem)
    if not _NAME_RE.match(name):
        ck.fail(ScenarioValueError, "name", f"{name!r} is not usable as a directory name "
                "(letters, digits, '_', '-', '.'; starting with a letter or digit)")
    description = ck.string(doc, "description", "", default="")
    mode = ck.string(doc, "mode", "", default="cosim", choices=MODES)

    # ---- FMUs
    if "fmus" not in doc:
        ck.fail(MissingKeyError, "fmus", "no [fmus.<name>] table: a scenario needs at least one FMU")
    fmus_raw = ck.table(doc["fmus"], "fmus")
    if not fmus_raw:
        ck.fail(ScenarioValueError, "fmus", "no FMU given")
    fmus: dict[str, FMUEntry] = {}
    infos: dict[str, FMUInfo] = {}
    for cname, entry in fmus_raw.items():
        prefix = f"fmus.{cname}"
        if not _COMPONENT_RE.match(cname):
            ck.fail(ScenarioValueError, prefix, f"component name {cname!r} must be an identifier "
                    "(letters, digits, '_'; it is the prefix of 'name.variable')")
        entry = ck.table(entry, prefix)
        ck.keys(entry, _FMU_KEYS, prefix)
        declared = ck.string(entry, "path", prefix)
        model = ck.string(entry, "model", prefix)
        params_raw = ck.table(entry.get("parameters", {}), f"{prefix}.parameters")
        resolved = None
        if declared is None:
            if mode == "cosim":
                ck.fail(MissingKeyError, f"{prefix}.path", "the FMU file is required to co-simulate")
            if model is None:
                ck.fail(MissingKeyError, f"{prefix}.model",
                        "give the FMU 'path' or the 'model' name for a direct scenario")
        else:
            resolved, cands = _resolve_fmu(declared, file.parent, fmu_dir)
            if resolved is None and mode == "cosim":
                ck.fail(MissingFMUError, f"{prefix}.path", f"FMU file {declared!r} not found; looked "
                        f"in: {', '.join(os.fspath(c) for c in cands)}")
        info = None
        if resolved is not None:
            try:
                info = read_info(resolved)
            except ConfigurationError as e:
                ck.fail(ScenarioValueError, f"{prefix}.path", e.reason)
            infos[cname] = info
            if model is not None and model != info.model_name:
                ck.fail(ScenarioValueError, f"{prefix}.model", f"{model!r} does not match the "
                        f"FMU's modelName {info.model_name!r} ({os.fspath(resolved)})")
            model = info.model_name
        elif model is None and declared is not None:
            model = Path(declared).stem
        params = {}
        for pname, value in params_raw.items():
            key = f"{prefix}.parameters.{pname}"
            if isinstance(value, (dict, list)) or not isinstance(value, (bool, int, float, str)):
                ck.fail(ScenarioTypeError, key, f"must be a number, boolean or string, got "
                        f"{_tname(value)} {value!r}")
            if info is None:
                params[pname] = value
                continue
            var = info.variables.get(pname)
            if var is None:
                ck.fail(UnknownVariableError, key, f"{info.model_name} ({info.path.name}) has no "
                        f"variable {pname!r}" + did_you_mean(pname, info.settable_names()
                                                             or list(info.variables)))
            if not info.is_settable(var):
                ck.fail(CausalityError, key, f"{pname!r} cannot be set: causality "
                        f"{var.causality!r}, variability {var.variability!r}; settable are "
                        "parameters, inputs and variables with initial='exact'/'approx'")
            params[pname] = _coerce(ck, info, var, value, key)
        _check_rules(ck, model, params, f"{prefix}.parameters")
        fmus[cname] = FMUEntry(cname, resolved, declared, model, params)

    main = ck.string(doc, "main", "", default="gear" if "gear" in fmus else next(iter(fmus)))
    if main not in fmus:
        ck.fail(ScenarioValueError, "main", f"no FMU {main!r} in [fmus]" + did_you_mean(main, fmus))

    # ---- connections
    connections = _connections(ck, doc.get("connections", []), fmus, infos)
    for c in connections:
        tc, _, tv = c.target.partition(".")
        if tv in fmus[tc].parameters:
            ck.fail(ScenarioValueError, f"fmus.{tc}.parameters.{tv}", f"input {c.target} is "
                    f"connected from {c.source}; a start value here would be overwritten")

    # ---- run
    if "run" not in doc:
        ck.fail(MissingKeyError, "run", "no [run] table (stop and step are required)")
    run = _run(ck, ck.table(doc["run"], "run"), fmus, infos, main, connections)

    # ---- analyses
    analyses = {}
    an_raw = ck.table(doc.get("analyses", {}), "analyses")
    ck.keys(an_raw, ANALYSES, "analyses")
    for aname, cfg in an_raw.items():
        analyses[aname] = dict(ck.table(cfg, f"analyses.{aname}"))
    n_samples = math.floor((run.stop - run.start - run.transient)
                           / (run.step * run.record_every) + 1e-9) + 1
    for aname in analyses:
        need = _MIN_SAMPLES.get(aname, 0)
        if n_samples < need:
            ck.fail(ScenarioValueError, f"analyses.{aname}", f"needs at least {need} recorded "
                    f"samples; run.start, run.transient, run.stop, run.step and "
                    f"run.record_every give {n_samples}")

    # ---- sweep
    sweep = None
    if "sweep" in doc:
        sweep = _sweep(ck, ck.table(doc["sweep"], "sweep"), fmus, infos, connections)

    return Scenario(file=file.resolve(), name=name, description=description, mode=mode,
                    main=main, fmus=fmus, connections=tuple(connections), run=run,
                    analyses=analyses, sweep=sweep)


def _definition(model):
    """The gearfmu FMU definition class of `model`, or None for other FMUs."""
    from gearfmu.fmi.build import REGISTERED_FMUS, load_definition
    if model not in REGISTERED_FMUS:
        return None
    try:
        return load_definition(model)
    except Exception:  # noqa: BLE001 - not loadable here: the FMU checks at initialisation
        return None


def _check_rules(ck, model, params, key, *, what="", fixed_key=None):
    """The FMU's own parameter rules (ranges with exclusive bounds, cross-parameter rules:
    :meth:`gearfmu.fmi.FmuSlave.parameter_problems`) at load, with file and key."""
    cls = _definition(model)
    if cls is None:
        return
    try:
        problems = cls.parameter_problems(params)
    except Exception as e:  # noqa: BLE001 - e.g. a value of the wrong type
        problems = [("", f"{type(e).__name__}: {e}")]
    if problems:
        name, msg = problems[0]
        where = fixed_key or (f"{key}.{name}" if name in params else key)
        ck.fail(ScenarioValueError, where, f"{msg}{what} ({model} refuses it at initialisation)")


def _coerce(ck, info, var, value, key):
    try:
        return info.coerce(var, value, key)
    except ConfigurationError as e:
        ck.fail(_KIND_TO_ERROR.get(e.kind, ScenarioValueError), key, e.reason)


def _variable(ck, qualified, key, fmus, infos):
    """(component, variable name, fmpy variable or None) of ``"comp.var"``."""
    if not isinstance(qualified, str):
        ck.fail(ScenarioTypeError, key, f"must be a string 'component.variable', got "
                f"{_tname(qualified)} {qualified!r}")
    cname, dot, vname = qualified.strip().partition(".")
    if not dot or not cname or not vname:
        ck.fail(ScenarioValueError, key, f"{qualified!r} is not an FMU-qualified name like "
                "'gear.u1'")
    if cname not in fmus:
        ck.fail(UnknownVariableError, key, f"no FMU {cname!r} in [fmus]" + did_you_mean(cname, fmus))
    info = infos.get(cname)
    if info is None:
        return cname, vname, None
    var = info.variables.get(vname)
    if var is None:
        ck.fail(UnknownVariableError, key, f"{info.model_name} ({info.path.name}) has no variable "
                f"{vname!r}" + did_you_mean(vname, info.variables))
    return cname, vname, var


def _connections(ck, raw, fmus, infos) -> list[Connection]:
    if not isinstance(raw, list):
        ck.fail(ScenarioTypeError, "connections", f"must be an array of 'a.out -> b.in' strings "
                f"or [[connections]] tables, got {_tname(raw)}")
    out, targets = [], {}
    for i, item in enumerate(raw):
        key = f"connections[{i}]"
        if isinstance(item, str):
            src, arrow, dst = item.partition("->")
            if not arrow or not src.strip() or not dst.strip():
                ck.fail(ScenarioValueError, key, f"{item!r} is not 'component.output -> "
                        "component.input'")
            src, dst = src.strip(), dst.strip()
        elif isinstance(item, dict):
            ck.keys(item, _CONNECTION_KEYS, key)
            for k in _CONNECTION_KEYS:
                if k not in item:
                    ck.fail(MissingKeyError, f"{key}.{k}", "a connection table needs 'from' and 'to'")
            src, dst = item["from"], item["to"]
        else:
            ck.fail(ScenarioTypeError, key, f"must be a string or a table, got {_tname(item)}")
        sc, sv, svar = _variable(ck, src, key if isinstance(item, str) else f"{key}.from",
                                 fmus, infos)
        tc, tv, tvar = _variable(ck, dst, key if isinstance(item, str) else f"{key}.to",
                                 fmus, infos)
        label = f"{sc}.{sv} -> {tc}.{tv}"
        if svar is not None and svar.causality != "output":
            ck.fail(CausalityError, key, f"{label}: {sc}.{sv} has causality {svar.causality!r}; "
                    "a connection must start at an output")
        if tvar is not None and tvar.causality != "input":
            ck.fail(CausalityError, key, f"{label}: {tc}.{tv} has causality {tvar.causality!r}; "
                    "a connection must end at an input")
        if svar is not None and tvar is not None:
            ts = "Integer" if svar.type == "Enumeration" else svar.type
            tt = "Integer" if tvar.type == "Enumeration" else tvar.type
            if ts != tt or ts not in EXCHANGE_TYPES:
                ck.fail(ScenarioTypeError, key, f"{label}: cannot connect {svar.type} to {tvar.type}")
        if (tc, tv) in targets:
            ck.fail(ScenarioValueError, key, f"{label}: input {tc}.{tv} is already connected "
                    f"by {targets[tc, tv]}")
        targets[tc, tv] = f"connections[{i}]"
        out.append(Connection(f"{sc}.{sv}", f"{tc}.{tv}"))
    return out


def _run(ck, t, fmus, infos, main, connections) -> RunConfig:
    ck.keys(t, _RUN_KEYS, "run")
    start = ck.number(t, "start", "run", default=0.0)
    stop = ck.number(t, "stop", "run", required=True)
    step = ck.number(t, "step", "run", required=True)
    if stop <= start:
        ck.fail(ScenarioValueError, "run.stop", f"must be > run.start = {start!r} s, got {stop!r} s")
    if step <= 0:
        ck.fail(ScenarioValueError, "run.step", f"must be > 0 s, got {step!r}")
    if step > stop - start:
        ck.fail(ScenarioValueError, "run.step", f"{step!r} s is longer than the run "
                f"({stop - start!r} s)")
    n_steps = (stop - start) / step
    if not n_steps <= MAX_STEPS:
        ck.fail(ScenarioValueError, "run.step", f"{step!r} s gives {n_steps:.3g} communication "
                f"steps from {start!r} to {stop!r} s; at most {MAX_STEPS:.0e}")
    ulp = math.ulp(max(abs(start), abs(stop)))
    if step < _RESOLUTION * ulp:
        ck.fail(ScenarioValueError, "run.step", f"{step!r} s is below the time resolution at "
                f"t = {max(abs(start), abs(stop)):.6g} s (one ulp = {ulp:.3g} s; a step must "
                f"be at least {_RESOLUTION:.0e} ulp = {_RESOLUTION * ulp:.3g} s so that the "
                "communication points are exact to 1e-6 of a step)")
    algorithm = ck.string(t, "algorithm", "run", default="gauss-seidel", choices=ALGORITHMS)
    transient = ck.number(t, "transient", "run", default=0.0)
    if not 0.0 <= transient < stop - start:
        ck.fail(ScenarioValueError, "run.transient", f"must be >= 0 s and shorter than the run "
                f"({stop - start!r} s), got {transient!r}")
    max_rej = ck.integer(t, "max_rejections", "run", default=4, minimum=0)
    ckpt = ck.integer(t, "checkpoint_interval", "run", default=32, minimum=1)
    every = ck.integer(t, "record_every", "run", default=1, minimum=1)
    if "record" in t:
        rec = t["record"]
        if not isinstance(rec, list) or not rec:
            ck.fail(ScenarioTypeError, "run.record", f"must be a non-empty array of "
                    f"'component.variable' strings, got {_tname(rec)} {rec!r}")
        names = []
        for i, n in enumerate(rec):
            key = f"run.record[{i}]"
            cname, vname, var = _variable(ck, n, key, fmus, infos)
            if var is not None and var.type not in EXCHANGE_TYPES + ("Enumeration",):
                ck.fail(ScenarioTypeError, key, f"{cname}.{vname} is a {var.type}; only "
                        f"{', '.join(EXCHANGE_TYPES)} variables can be recorded")
            q = f"{cname}.{vname}"
            if q in names:
                ck.fail(ScenarioValueError, key, f"{q} is listed twice")
            names.append(q)
        record = tuple(names)
    else:
        info = infos.get(main)
        # every output of `main`, then its Real inputs (e.g. the torques a motor and a load
        # apply to the gear pair: the mesh-force analysis takes the static force from them)
        record = (tuple(f"{main}.{o}" for o in info.outputs
                        if info.variables[o].type in EXCHANGE_TYPES + ("Enumeration",))
                  + tuple(f"{main}.{v.name}" for v in info.variables.values()
                          if v.causality == "input" and v.type == "Real")) \
            if info is not None else ()
    return RunConfig(start=start, stop=stop, step=step, algorithm=algorithm, record=record,
                     transient=transient, max_rejections=max_rej, record_every=every,
                     checkpoint_interval=ckpt)


def _sweep(ck, t, fmus, infos, connections=()) -> SweepConfig:
    ck.keys(t, _SWEEP_KEYS, "sweep")
    if "parameter" not in t:
        ck.fail(MissingKeyError, "sweep.parameter", "name the swept parameter, e.g. 'motor.Omega'")
    cname, vname, var = _variable(ck, t["parameter"], "sweep.parameter", fmus, infos)
    continuation = ck.boolean(t, "continuation", "sweep", default=True)
    direction = ck.string(t, "direction", "sweep", default="both", choices=SWEEP_DIRECTIONS)
    if var is not None:
        if var.causality not in ("parameter", "input"):
            ck.fail(CausalityError, "sweep.parameter", f"{cname}.{vname} has causality "
                    f"{var.causality!r}; only a parameter or an input can be swept")
        if var.type not in ("Real", "Integer"):
            ck.fail(ScenarioTypeError, "sweep.parameter", f"{cname}.{vname} is a {var.type}; "
                    "only Real or Integer variables can be swept")
        if continuation and var.causality == "parameter" and var.variability != "tunable":
            ck.fail(CausalityError, "sweep.continuation", f"continuation changes "
                    f"{cname}.{vname} on a running system, but its variability is "
                    f"{var.variability!r} (not 'tunable'); set continuation = false")
    has_values = "values" in t
    has_range = [k for k in ("start", "stop", "num") if k in t]
    if has_values and has_range:
        ck.fail(ScenarioValueError, "sweep", f"give either 'values' or start/stop/num, not both "
                f"(found values and {', '.join(has_range)})")
    if has_values:
        vals = t["values"]
        if not isinstance(vals, list) or not vals:
            ck.fail(ScenarioTypeError, "sweep.values", f"must be a non-empty array of numbers, "
                    f"got {_tname(vals)} {vals!r}")
        out = []
        for i, v in enumerate(vals):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                ck.fail(ScenarioTypeError, f"sweep.values[{i}]", f"must be a finite number, got "
                        f"{_tname(v)} {v!r}")
            out.append(v)
    elif has_range:
        missing = [k for k in ("start", "stop", "num") if k not in t]
        if missing:
            ck.fail(MissingKeyError, f"sweep.{missing[0]}", "a range needs start, stop and num")
        a = ck.number(t, "start", "sweep")
        b = ck.number(t, "stop", "sweep")
        num = ck.integer(t, "num", "sweep", default=None, minimum=1)
        if num == 1 and a != b:
            ck.fail(ScenarioValueError, "sweep.num", "num = 1 needs start == stop")
        out = [float(x) for x in np.linspace(a, b, num)]
    else:
        ck.fail(MissingKeyError, "sweep.values", "give 'values' or start/stop/num")
    if var is not None:
        out = [_coerce(ck, infos[cname], var, v, "sweep.values") for v in out]
    transient = ck.integer(t, "transient", "sweep", default=300, minimum=0)
    points = ck.integer(t, "points", "sweep", default=100, minimum=1)
    target = f"{cname}.{vname}"
    for c in connections:
        if str(c.target) == target:
            ck.fail(ScenarioValueError, "sweep.parameter", f"{target!r} is an input connected "
                    f"from {c.source}: the connection sets it at every step; sweep a parameter "
                    f"(e.g. of {str(c.source).split('.', 1)[0]}) instead")
    entry = fmus[cname]
    for v in out:
        _check_rules(ck, entry.model, {**entry.parameters, vname: v}, f"fmus.{cname}.parameters",
                     what=f" with the swept value {cname}.{vname} = {v!r}",
                     fixed_key="sweep.values")
    return SweepConfig(parameter=f"{cname}.{vname}", values=tuple(sorted(out)),
                       direction=direction, continuation=continuation,
                       transient=transient, points=points)


# ---------------------------------------------------------------------- running
@dataclass
class Result:
    """What a run produced.

    Attributes
    ----------
    scenario : Scenario
    time : numpy.ndarray
        Sample times [s] (after the transient).
    values : dict
        FMU-qualified name -> samples.
    summary : dict
        Run facts (and, after the analyses, their figures) as written to ``summary.json``.
    out_dir : pathlib.Path or None
    files : list of pathlib.Path
        The files this run wrote into `out_dir`.
    """

    scenario: Scenario
    time: np.ndarray
    values: dict
    summary: dict
    out_dir: Path | None = None
    files: list = field(default_factory=list)  #: the files this run wrote

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[name]

    @property
    def names(self) -> tuple:
        return tuple(self.values)


def _direct_runner(scenario, *, progress: bool):
    """``mode = "direct"``: :func:`gearfmu.scenario.direct.run_direct` (imported when used:
    it needs the kernels, which a co-simulation does not)."""
    from gearfmu.scenario.direct import run_direct
    return run_direct(scenario, progress=progress)


class _Progress:
    """tqdm on a terminal, else one line every `interval` seconds (and at the end)."""

    def __init__(self, enabled: bool, total: int, label: str, interval: float = 10.0):
        self.enabled = enabled
        self.total = max(int(total), 1)
        self.label = label
        self.interval = interval
        self.t0 = _time.perf_counter()
        self.last = self.t0
        self.bar = None
        self.done = 0
        self.first = None      # (time, done) at the first update
        if enabled and sys.stderr.isatty():
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=self.total, desc=label, unit="step",
                                unit_scale=self.total > 10000,
                                leave=True, file=sys.stderr)
            except ImportError:
                self.bar = None

    def update(self, done: int, t: float) -> None:
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(done - self.done)
        else:
            now = _time.perf_counter()
            if self.first is None:
                # the rate is measured from the first update on: the first step may include
                # one-off work (numba kernels compiled or loaded) that says nothing of the rest
                self.first = (now, done)
            if now - self.last >= self.interval:
                self.last = now
                el = now - self.t0
                frac = done / self.total
                t1, d1 = self.first
                eta = ""
                if done > d1 and now > t1:
                    eta = f", ~{(self.total - done) * (now - t1) / (done - d1):.0f} s left"
                print(f"{self.label}: {100 * frac:5.1f} % (t = {t:.6g} s, {el:.1f} s elapsed"
                      f"{eta})", file=sys.stderr, flush=True)
        self.done = done

    def close(self, t: float, stopped: str = "") -> None:
        """End the display: "done", or `stopped` (why the run ended early)."""
        if not self.enabled:
            return
        if self.bar is not None:
            if not stopped:
                self.bar.update(self.total - self.done)
            self.bar.close()
        if self.bar is None or stopped:
            what = stopped or "done"
            print(f"{self.label}: {what} (t = {t:.6g} s, {_time.perf_counter() - self.t0:.1f} s)",
                  file=sys.stderr, flush=True)


def _run_cosim(scenario: Scenario, *, progress: bool, unzip_dir=None) -> Result:
    r = scenario.run
    w0 = _time.perf_counter()
    with scenario.system(unzip_dir=unzip_dir) as system:
        init_s = _time.perf_counter() - w0
        rec = system.recorder(r.record, start_time=r.start + r.transient, every=r.record_every)
        g = system.grid
        k_end, on_grid = g.index(r.stop)
        fixed = [n for n, c in system.components.items() if not c.info.can_variable_step]
        if not on_grid and fixed:
            raise ScenarioValueError(scenario.file, "run.stop", f"{r.stop!r} s is not start + "
                                     f"k * step and FMU(s) {fixed} cannot shorten the last step "
                                     "(canHandleVariableCommunicationStepSize is false)")
        chunk = max(1, k_end // 200)
        bar = _Progress(progress, k_end, f"gearfmu run {scenario.name}")
        stopped = ""
        try:
            for k in range(chunk, k_end + chunk, chunk):
                k = min(k, k_end)
                system.step_to(g.time(k))
                bar.update(k, system.time)
                if k == k_end:
                    break
            system.step_to(r.stop)
        except BaseException as exc:
            t_now = system.time if system.time is not None else r.start
            stopped = (f"interrupted at t = {t_now:.9g} s" if isinstance(exc, KeyboardInterrupt)
                       else f"failed at t = {t_now:.9g} s: {type(exc).__name__}: {exc}")
            try:
                exc.partial_result = _cosim_result(scenario, system, rec, w0, init_s, stopped)
            except Exception:  # noqa: BLE001 - never hide the failure itself
                pass
            raise
        finally:
            bar.close(system.time if system.time is not None else r.start,
                      stopped.split(":", 1)[0] if stopped else "")
        return _cosim_result(scenario, system, rec, w0, init_s, "")


def _cosim_result(scenario, system, rec, w0, init_s, stopped: str) -> "Result":
    """The Result of a co-simulation (also of one that `stopped` early: what it has)."""
    r = scenario.run
    data = rec.recording()
    stats = system.stats
    timing = system.timing()
    summary = {
        "scenario": scenario.name, "file": os.fspath(scenario.file), "mode": scenario.mode,
        "description": scenario.description,
        "algorithm": r.algorithm, "start": r.start, "stop": r.stop, "step": r.step,
        "transient": r.transient, "record_every": r.record_every,
        "checkpoint_interval": r.checkpoint_interval,
        "order": list(system.order), "order_note": system.order_note,
        "steps": stats.steps, "substeps": stats.substeps, "rejections": stats.rejections,
        "checkpoints": stats.checkpoints, "replayed": stats.replayed,
        "wall_time_s": _time.perf_counter() - w0, "init_time_s": init_s,
        "step_time_s": stats.wall_time,
        "fmus": {n: {"path": os.fspath(e.path), "model": e.model, **timing[n]}
                 for n, e in scenario.fmus.items()},
        "parameters": {n: dict(e.parameters) for n, e in scenario.fmus.items()},
        "recorded": list(data.names), "samples": len(data),
        "complete": not stopped, "reason": stopped,
        "time_reached": system.time,
    }
    values = {n: data.values[:, i].copy() for i, n in enumerate(data.names)}
    return Result(scenario, data.time, values, summary)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return os.fspath(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def _write_summary(out: Path, summary: dict) -> Path:
    from gearfmu.atomicio import write_text
    write_text(out / "summary.json",
               json.dumps(summary, indent=2, default=_json_default, allow_nan=True) + "\n")
    return out / "summary.json"


def _write_timeseries(out: Path, result: Result) -> Path:
    from gearfmu.atomicio import atomic_open
    names = list(result.values)
    cols = [result.time] + [result.values[n] for n in names]
    header = ",".join(["time"] + names)
    with atomic_open(out / "timeseries.csv", "w") as fh:
        np.savetxt(fh, np.column_stack(cols) if cols[0].size else np.empty((0, len(cols))),
                   delimiter=",", header=header, comments="", fmt="%.17g")
    return out / "timeseries.csv"


# ---------------------------------------------------------------------- the output folder
#: what gearfmu writes into a results folder (anything else there is not ours)
_OURS = re.compile(r"(summary\.json|timeseries\.csv|report\.md|[\w.-]+\.(png|csv|json|md|txt)"
                   r"|sweep|figures|\.tmp-.*)$")


def scenario_description(scenario: "Scenario", *, for_sweep: bool = False) -> dict:
    """Everything that determines a scenario's results (the fingerprint's description): the
    parsed file, the validated system, run and sweep settings, the FMUs' GUIDs and the
    gearfmu version. `for_sweep`: without the keys that do not change sweep points
    (name, description, analyses)."""
    import dataclasses
    from gearfmu import __version__
    try:
        doc = tomllib.loads(Path(scenario.file).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        doc = None
    if for_sweep and isinstance(doc, dict):
        doc = {k: v for k, v in doc.items() if k not in ("name", "description", "analyses")}
    guids = {}
    for n, e in scenario.fmus.items():
        if e.path is not None:
            try:
                from fmpy import read_model_description
                guids[n] = read_model_description(os.fspath(e.path)).guid
            except Exception as exc:  # noqa: BLE001 - an unreadable FMU fails later, named
                guids[n] = f"unreadable: {type(exc).__name__}"
    return {"gearfmu": __version__, "file": doc, "mode": scenario.mode, "main": scenario.main,
            "fmus": {n: {"model": e.model, "parameters": dict(e.parameters)}
                     for n, e in scenario.fmus.items()},
            "fmu_guids": guids, "connections": [str(c) for c in scenario.connections],
            "run": dataclasses.asdict(scenario.run),
            "sweep": dataclasses.asdict(scenario.sweep) if scenario.sweep else None}


def scenario_fingerprint(scenario: "Scenario", *, for_sweep: bool = False) -> str:
    import hashlib
    from gearfmu.sweep.store import describe
    text = json.dumps(describe(scenario_description(scenario, for_sweep=for_sweep)),
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def prepare_output(out, scenario: "Scenario | None" = None, *, overwrite: bool = False) -> Path:
    """Check and create the output folder before any work.

    A folder that holds files of another run (no ``summary.json`` of this scenario with the
    same fingerprint) is refused unless `overwrite`, which removes them, and only in a
    folder that looks like a gearfmu results folder (every entry a name gearfmu writes).
    A rerun of the same scenario (same fingerprint) keeps the folder: its sweep resumes.

    Raises
    ------
    gearfmu.atomicio.OutputError
        One line: the folder and the reason.
    """
    import shutil
    from gearfmu.atomicio import OutputError, check_output_dir
    out = check_output_dir(out)
    entries = sorted(p for p in out.iterdir() if not p.name.startswith(".tmp-"))
    if not entries:
        return out
    fp = scenario_fingerprint(scenario) if scenario is not None else None
    try:
        prev = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        prev = None
    if isinstance(prev, dict) and fp is not None and prev.get("fingerprint") == fp:
        return out
    if isinstance(prev, dict) and prev.get("scenario"):
        what = (f"of scenario {prev.get('scenario')!r}"
                + (" as it was before a change" if scenario is not None
                   and prev.get("scenario") == scenario.name else ""))
    else:
        what = "of another run (no summary.json of this scenario)"
    names = ", ".join(p.name for p in entries[:4]) + (", ..." if len(entries) > 4 else "")
    if not overwrite:
        raise OutputError(f"output folder {out}: holds files {what} ({names}); use --overwrite "
                          f"to remove them, or another --out")
    foreign = [p.name for p in entries if not _OURS.match(p.name)]
    if foreign:
        raise OutputError(f"output folder {out}: --overwrite refused: it holds files gearfmu "
                          f"does not write ({', '.join(foreign[:4])}); choose another --out")
    try:
        for p in entries:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
    except OSError as e:
        raise OutputError(f"output folder {out}: cannot remove {e.filename}: "
                          f"{e.strerror or e}") from None
    return out


def run_scenario(path, out_dir=None, *, fmu_dir=None, progress: bool = True,
                 analyses: Sequence[Callable] = (), unzip_dir=None,
                 runner: Callable | None = None, overwrite: bool = False) -> Result:
    """Run a scenario and write ``timeseries.csv`` and ``summary.json``.

    The output folder is checked and created first (:func:`prepare_output`: a file, an
    unwritable folder or a folder with files of another run is an
    :class:`~gearfmu.atomicio.OutputError` before any work). ``summary.json`` is written at
    the start (``"complete": false``, ``"reason": "running"``), and again at the end. A run
    that fails or is interrupted writes what it has: the samples so far in
    ``timeseries.csv`` and ``"complete": false`` with the reason in ``summary.json``, then
    the exception goes on. Every file is written to a temporary name and renamed.
    ``Result.files`` lists the files this run wrote.

    Parameters
    ----------
    path : path-like or Scenario
        The scenario file (or an already loaded :class:`Scenario`).
    out_dir : path-like or None
        Output directory; default ``results/<scenario name>/`` (relative to the working
        directory).
    fmu_dir : path-like or None
        Extra directory for relative FMU paths (see :func:`load_scenario`).
    progress : bool
        Show progress: tqdm on a terminal, else a line every 10 s on stderr.
    analyses : sequence of callables
        ``f(result, out_dir) -> dict or None``, called in order after the time series is
        written; each returned dict is merged into ``summary.json`` (a key that is already
        there is an error).
    unzip_dir : path-like or None
        Stable directory to extract the FMUs into (reused across runs).
    runner : callable or None
        ``runner(scenario, *, progress) -> Result`` instead of the one the scenario's ``mode``
        chooses (``"cosim"``: the co-simulation master; ``"direct"``:
        :func:`gearfmu.scenario.direct.run_direct`, the same drivetrain integrated
        monolithically); :func:`run_scenario` then writes the files and runs the analyses
        exactly as for those.
    overwrite : bool
        Remove the files of another run from the output folder (see :func:`prepare_output`).

    Returns
    -------
    Result

    Raises
    ------
    ScenarioError
        The scenario is invalid.
    gearfmu.cosim.CosimError
        The co-simulation failed (typed: FMU, time, log).
    """
    scenario = path if isinstance(path, Scenario) else load_scenario(path, fmu_dir=fmu_dir)
    out = Path(out_dir) if out_dir is not None else Path("results") / scenario.name
    out = prepare_output(out, scenario, overwrite=overwrite)
    fp = scenario_fingerprint(scenario)
    base = {"scenario": scenario.name, "file": os.fspath(scenario.file), "fingerprint": fp}
    _write_summary(out, {**base, "complete": False, "reason": "running (or killed)"})
    try:
        if runner is not None:
            result = runner(scenario, progress=progress)
        elif scenario.mode == "direct":
            result = _direct_runner(scenario, progress=progress)
        else:
            result = _run_cosim(scenario, progress=progress, unzip_dir=unzip_dir)
    except BaseException as exc:
        partial = getattr(exc, "partial_result", None)
        if partial is None:
            why = ("interrupted" if isinstance(exc, KeyboardInterrupt)
                   else f"failed: {type(exc).__name__}: {exc}")
            _write_summary(out, {**base, "mode": scenario.mode, "complete": False,
                                 "reason": why, "samples": 0})
        else:
            partial.summary = {**base, **partial.summary}
            files = [_write_timeseries(out, partial), _write_summary(out, partial.summary)]
            exc.partial_files = files
        raise
    result.summary = {**base, **result.summary}
    result.summary.setdefault("complete", True)
    result.summary.setdefault("reason", "")
    result.out_dir = out
    result.files = [_write_timeseries(out, result), _write_summary(out, result.summary)]
    for f in analyses:
        extra = f(result, out)
        if not extra:
            continue
        clash = sorted(set(extra) & set(result.summary))
        if clash:
            raise ValueError(f"analysis {getattr(f, '__name__', f)!r} returned keys {clash} that "
                             "summary.json already has")
        result.summary.update(extra)
        _write_summary(out, result.summary)
    result.files = sorted(p for p in {*result.files, *_written_since(out, result)})
    return result


def _written_since(out: Path, result: Result) -> list[Path]:
    """Files the analyses wrote into `out` (named in the summary or newer than the run's
    timeseries.csv)."""
    ts = (out / "timeseries.csv").stat().st_mtime_ns
    return [p for p in out.iterdir() if p.is_file() and not p.name.startswith(".tmp-")
            and p.stat().st_mtime_ns >= ts]


def check_ssp_output(path) -> None:
    """An :class:`~gearfmu.atomicio.OutputError` (one line) if `path` cannot be the .ssp file
    to write: a folder, a parent that is a file, or a folder that cannot be written."""
    from gearfmu.atomicio import OutputError, check_output_dir
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"export-ssp output {p}: is a folder; give the .ssp file to write")
    try:
        check_output_dir(p.parent if str(p.parent) else Path("."), "export-ssp output folder")
    except OutputError as e:
        raise OutputError(f"export-ssp output {p}: {e}") from None


def export_ssp(scenario, path, *, fmu_dir=None, exact_ns_step: bool = False,
               osp_dir=None) -> Path:
    """Write the scenario's system as an SSP 1.0 archive: the FMUs, the connectors with
    units, the connections, one SSV parameter set per component (bound at the component,
    where libcosim and Ecos read them), start/stop as ``DefaultExperiment`` with the step as
    the OSP ``FixedStepAlgorithm`` annotation that libcosim reads, and the master settings
    as an annotation. See :mod:`gearfmu.cosim.ssp`.

    Parameters
    ----------
    scenario : Scenario or path-like
    path : path-like
        The ``.ssp`` file.
    fmu_dir : path-like or None
        As for :func:`load_scenario` (when `scenario` is a path).
    exact_ns_step : bool
        Round the step to a whole number of nanoseconds (libcosim's clock) and the stop
        time to the same number of steps (:func:`gearfmu.cosim.ssp.ns_exact_options`).
    osp_dir : path-like or None
        Also write libcosim's ``OspSystemStructure.xml`` and copies of the FMUs into this
        directory (:func:`gearfmu.cosim.ssp.write_osp_config`).
    """
    from gearfmu.cosim.ssp import write_osp_config, write_ssp

    check_ssp_output(path)
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, fmu_dir=fmu_dir)
    out = write_ssp(path, sc.component_specs(), sc.connections, name=sc.name,
                    options=sc.master_options(), exact_ns_step=exact_ns_step)
    if osp_dir is not None:
        write_osp_config(osp_dir, sc.component_specs(), sc.connections,
                         options=sc.master_options(), exact_ns_step=exact_ns_step)
    return out
