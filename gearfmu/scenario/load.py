"""Loading a scenario file: validation of every key against the format and the FMUs' model descriptions (or, in direct mode, their definitions' variable tables), with file, key and reason on every error."""
from __future__ import annotations

import math
import os
import re
import tomllib
from pathlib import Path

import numpy as np

from gearfmu.cosim.errors import ConfigurationError
from gearfmu.cosim.config import COMPILED_LOOP
from gearfmu.cosim.master import ALGORITHMS, Connection, MasterOptions
from gearfmu.cosim.model import EXCHANGE_TYPES, FMUInfo, did_you_mean, read_info
from gearfmu.scenario.types import (
    COMPONENT_RE,
    CONNECTION_KEYS,
    FMU_KEYS,
    KIND_TO_ERROR,
    MIN_SAMPLES,
    NAME_RE,
    RESOLUTION,
    RUN_KEYS,
    SWEEP_KEYS,
    TOP_KEYS,
    ANALYSES,
    MAX_STEPS,
    MODES,
    SWEEP_DIRECTIONS,
    CausalityError,
    FMUEntry,
    MissingFMUError,
    MissingKeyError,
    RunConfig,
    Scenario,
    ScenarioError,
    ScenarioSyntaxError,
    ScenarioTypeError,
    ScenarioValueError,
    SweepConfig,
    UnknownVariableError,
)
from gearfmu.scenario.validate import REQUIRED, Checker, Opt, check_options, tname


# ---------------------------------------------------------------------- loading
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
    ck = Checker(file)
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
    ck.keys(doc, TOP_KEYS, "")

    name = ck.string(doc, "name", "", default=file.stem)
    if not NAME_RE.match(name):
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
        if not COMPONENT_RE.match(cname):
            ck.fail(ScenarioValueError, prefix, f"component name {cname!r} must be an identifier "
                    "(letters, digits, '_'; it is the prefix of 'name.variable')")
        entry = ck.table(entry, prefix)
        ck.keys(entry, FMU_KEYS, prefix)
        declared = ck.string(entry, "path", prefix)
        model = ck.string(entry, "model", prefix)
        fmi = ck.integer(entry, "fmi", prefix, default=None, minimum=2)
        if fmi is not None and fmi not in (2, 3):
            ck.fail(ScenarioValueError, f"{prefix}.fmi", f"FMI version {fmi}: 2 (FMI 2.0) or 3 "
                    "(FMI 3.0)")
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
            if fmi is not None and fmi != info.fmi_version:
                ck.fail(ScenarioValueError, f"{prefix}.fmi", f"fmi = {fmi}, but "
                        f"{os.fspath(resolved)} is an FMI {info.fmi_version}.0 FMU (build the "
                        f"FMI {fmi}.0 one with: gearfmu build --fmi {fmi} --out DIR "
                        f"{info.model_name})")
            if model is not None and model != info.model_name:
                ck.fail(ScenarioValueError, f"{prefix}.model", f"{model!r} does not match the "
                        f"FMU's modelName {info.model_name!r} ({os.fspath(resolved)})")
            model = info.model_name
        elif model is None and declared is not None:
            model = Path(declared).stem
        if "geometry" in entry:
            params_raw = {**params_raw, **_geometry(ck, entry["geometry"], model, params_raw, prefix)}
        params = {}
        for pname, value in params_raw.items():
            key = f"{prefix}.parameters.{pname}"
            if isinstance(value, (dict, list)) or not isinstance(value, (bool, int, float, str)):
                ck.fail(ScenarioTypeError, key, f"must be a number, boolean or string, got "
                        f"{tname(value)} {value!r}")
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
        need = MIN_SAMPLES.get(aname, 0)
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


#: the keys of an FMU's ``[fmus.<name>.geometry]`` table: design_gear_pair's (SI, radians;
#: docs/physics.md section 9); harmonics defaults to what the FMU carries
GEOMETRY = {
    "module": Opt("pfloat", REQUIRED, "m_n [m]"), "z1": Opt("pint", REQUIRED, "teeth of gear 1"),
    "z2": Opt("pint", REQUIRED, "teeth of gear 2"),
    "face_width": Opt("pfloat", REQUIRED, "b [m]"), "pressure_angle": Opt("pfloat", None),
    "x1": Opt("float", None), "x2": Opt("float", None), "h_aP": Opt("pfloat", None),
    "h_fP": Opt("pfloat", None), "rho_fP": Opt("nnfloat", None),
    "min_tip_thickness": Opt("nnfloat", None), "E": Opt("pfloat", None),
    "nu": Opt("nnfloat", None), "E2": Opt("pfloat", None), "nu2": Opt("nnfloat", None),
    "density": Opt("pfloat", None), "masses": Opt("pfloats", None),
    "inertias": Opt("pfloats", None), "specific_load": Opt("pfloat", None),
    "harmonics": Opt("pint", None)}
#: the gear-pair FMU parameters a geometry table defines (besides k_cos1.., k_sin1..)
GEOMETRY_DEFINES = ("n1", "R1", "R2", "m1", "m2", "I1", "I2", "k0")
#: the gear-pair FMUs that take a geometry table
GEOMETRY_MODELS = ("GearPair6", "GearPair5")


def _geometry(ck, raw, model, params_raw, prefix) -> dict:
    """The gear-pair FMU parameters that ``[<prefix>.geometry]`` defines: n1, R1, R2, the
    masses and inertias, k0 and the stiffness harmonics, from
    :func:`~gearfmu.physics.params.design_gear_pair` (ISO 21771, ISO 6336-1 method B); the
    other parameters (bearings, backlash, transmission error) stay in ``parameters``."""
    from gearfmu.errors import ParameterError
    from gearfmu.fmus._gearpair import N_HARMONICS, values_from_params
    from gearfmu.physics.params import design_gear_pair

    key = f"{prefix}.geometry"
    if model not in GEOMETRY_MODELS:
        ck.fail(ScenarioValueError, key, f"only the gear-pair FMUs {list(GEOMETRY_MODELS)} take "
                f"a geometry, not {model!r}")
    g = {k: v for k, v in check_options(ck, key, ck.table(raw, key), GEOMETRY).items()
         if v is not None}
    nh = g.setdefault("harmonics", N_HARMONICS)
    if nh > N_HARMONICS:
        ck.fail(ScenarioValueError, f"{key}.harmonics", f"must be <= {N_HARMONICS} (the {model} "
                f"FMU's k_cos1..{N_HARMONICS}), got {nh}")
    try:
        P = design_gear_pair(**g).params
    except ParameterError as e:
        where = f"{key}.{e.name}" if e.name in g else key
        ck.fail(ScenarioValueError, where, f"{e} (gear geometry, docs/physics.md section 9.2)")
    derived = {k: v for k, v in values_from_params(P).items()
               if k in GEOMETRY_DEFINES or k.rstrip("0123456789") in ("k_cos", "k_sin")}
    for k in derived:
        if k in params_raw:
            ck.fail(ScenarioValueError, f"{prefix}.parameters.{k}", f"{k!r} is derived from "
                    f"[{key}] (design_gear_pair): drop it here, or drop the geometry table")
    return derived


def definition_defaults(model: str) -> dict:
    """The start values of the parameters and inputs of gearfmu's FMU definition `model`
    (what a component of that model has before its scenario's parameters)."""
    from gearfmu.fmi.registry import load_definition
    cls = load_definition(model)
    return {v.name: v.start for v in cls.table if v.causality in ("parameter", "input")}


def _definition(model):
    """The gearfmu FMU definition class of `model`, or None for other FMUs."""
    from gearfmu.fmi.registry import REGISTERED_FMUS, load_definition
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
        ck.fail(KIND_TO_ERROR.get(e.kind, ScenarioValueError), key, e.reason)


def _variable(ck, qualified, key, fmus, infos):
    """(component, variable name, fmpy variable or None) of ``"comp.var"``."""
    if not isinstance(qualified, str):
        ck.fail(ScenarioTypeError, key, f"must be a string 'component.variable', got "
                f"{tname(qualified)} {qualified!r}")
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
                f"or [[connections]] tables, got {tname(raw)}")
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
            ck.keys(item, CONNECTION_KEYS, key)
            for k in CONNECTION_KEYS:
                if k not in item:
                    ck.fail(MissingKeyError, f"{key}.{k}", "a connection table needs 'from' and 'to'")
            src, dst = item["from"], item["to"]
        else:
            ck.fail(ScenarioTypeError, key, f"must be a string or a table, got {tname(item)}")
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


def _array_items(ck, value, key: str, what: str) -> list:
    """``[(key[i], item), ...]`` of the TOML array `value` at `key`, which must be a non-empty
    array (of `what`, for the message)."""
    if not isinstance(value, list) or not value:
        ck.fail(ScenarioTypeError, key, f"must be a non-empty array of {what}, got "
                f"{tname(value)} {value!r}")
    return [(f"{key}[{i}]", item) for i, item in enumerate(value)]


def _run(ck, t, fmus, infos, main, connections) -> RunConfig:
    ck.keys(t, RUN_KEYS, "run")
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
    if step < RESOLUTION * ulp:
        ck.fail(ScenarioValueError, "run.step", f"{step!r} s is below the time resolution at "
                f"t = {max(abs(start), abs(stop)):.6g} s (one ulp = {ulp:.3g} s; a step must "
                f"be at least {RESOLUTION:.0e} ulp = {RESOLUTION * ulp:.3g} s so that the "
                "communication points are exact to 1e-6 of a step)")
    algorithm = ck.string(t, "algorithm", "run", default="gauss-seidel", choices=ALGORITHMS)
    transient = ck.number(t, "transient", "run", default=0.0)
    if not 0.0 <= transient < stop - start:
        ck.fail(ScenarioValueError, "run.transient", f"must be >= 0 s and shorter than the run "
                f"({stop - start!r} s), got {transient!r}")
    max_rej = ck.integer(t, "max_rejections", "run", default=4, minimum=0)
    ckpt = ck.integer(t, "checkpoint_interval", "run", default=32, minimum=1)
    every = ck.integer(t, "record_every", "run", default=1, minimum=1)
    compiled = ck.string(t, "compiled_loop", "run", default="auto", choices=COMPILED_LOOP)
    if "record" in t:
        names = []
        for key, n in _array_items(ck, t["record"], "run.record", "'component.variable' strings"):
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
                     checkpoint_interval=ckpt, compiled_loop=compiled,
                     coupling_options=_coupling_options(ck, t, step))


def _coupling_options(ck, t, step) -> tuple:
    """The strong-coupling keys of ``[run]`` (types here, ranges by MasterOptions)."""
    kinds = {"coupling": str, "extrapolation": str, "accelerator": str,
             "on_no_convergence": str, "extrapolation_order": int, "iqn_reuse": int,
             "max_iterations": int, "relaxation": float, "coupling_tolerance": float,
             "step_tolerance": float, "step_min": float, "step_max": float,
             "step_control": bool, "iteration_order": str, "iterate_slopes": bool}
    given = {}
    for name, kind in kinds.items():
        if name not in t:
            continue
        if kind is str:
            given[name] = ck.string(t, name, "run")
        elif kind is int:
            given[name] = ck.integer(t, name, "run", default=None, minimum=0)
        elif kind is float:
            given[name] = ck.number(t, name, "run")
        else:
            given[name] = ck.boolean(t, name, "run", default=False)
    try:
        MasterOptions(step=step, **given)
    except ConfigurationError as e:
        field = str(e.where).partition(".")[2] or "step"
        ck.fail(ScenarioValueError, f"run.{field}", e.reason)
    return tuple(sorted(given.items()))


def _sweep(ck, t, fmus, infos, connections=()) -> SweepConfig:
    ck.keys(t, SWEEP_KEYS, "sweep")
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
        out = []
        for key, v in _array_items(ck, t["values"], "sweep.values", "numbers"):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                ck.fail(ScenarioTypeError, key, f"must be a finite number, got {tname(v)} {v!r}")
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
