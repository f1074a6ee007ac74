"""A tiny scenario adapter: a TOML file with a ``[gearpair]`` table of
:class:`~gearfmu.physics.params.GearPairParams` fields (SI) and an ``[analysis]`` table.

Example::

    [gearpair]
    viscosity = 68.95e-4          # any GearPairParams field; lists become tuples
    bearing_model = "finite"
    [gearpair.M1]                 # a TorqueLaw as a table of its fields
    M0 = 10.4

    [analysis]
    Omega1_range = [0.015, 0.3]   # normalised speed range
    n_points = 200                # Campbell speeds
    M20 = 0.0185                  # optional: normalised torques (eq. 27), M10 = M20 unless
    # M10 = 0.0185, alpha = 0.0   # given; applied after the [gearpair] fields

The scenario format proper is a colleague's (``scenarios/*.toml``); this reads only the two
tables above and the top-level ``name``, and ignores everything else (a co-simulation
scenario without ``[gearpair]`` gives the nominal set).
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from gearfmu.errors import ParameterError
from gearfmu.physics.params import GearPairParams, TorqueLaw

__all__ = ["Scenario", "load_scenario", "as_scenario", "system_model", "system_params"]


@dataclass
class Scenario:
    """Parameters and analysis options of one study."""

    params: GearPairParams = field(default_factory=GearPairParams)
    analysis: dict = field(default_factory=dict)
    name: str = "nominal"

    def Omega1_range(self, default=(0.015, 0.3)):
        r = self.analysis.get("Omega1_range", default)
        lo, hi = map(float, r)
        if not 0 < lo < hi:
            raise ParameterError("analysis.Omega1_range", r, "0 < lo < hi")
        return lo, hi


def _params_from_table(tab: dict) -> GearPairParams:
    names = {f.name for f in fields(GearPairParams)}
    kw = {}
    for k, v in tab.items():
        if k not in names:
            raise ParameterError(f"gearpair.{k}", v, "a GearPairParams field: " + ", ".join(sorted(names)))
        if k in ("M1", "M2"):
            v = TorqueLaw(**v) if isinstance(v, dict) else v
        elif isinstance(v, list):
            v = tuple(v)
        kw[k] = v
    return GearPairParams(**kw)


#: the models whose parameters the analysis commands take from a system scenario
GEAR_MODELS = ("GearPair6", "GearPair5")
TRAIN_MODELS = ("FlexibleTrain",)


def system_model(path, data) -> tuple[str, str, dict]:
    """The (component, model, parameter values) of the physical model of a system scenario
    (``[fmus.<name>]``): its ``main`` component, else the one gear-pair or train component.
    The model is the entry's ``model``, or the FMU file's stem; the values are the
    definition's start values updated by the scenario's ``parameters``."""
    from gearfmu.scenario.types import MissingKeyError, ScenarioValueError
    fmus = data.get("fmus") or {}
    known = GEAR_MODELS + TRAIN_MODELS

    def model_of(entry):
        if not isinstance(entry, dict):
            return None
        m = entry.get("model") or (Path(str(entry.get("path", ""))).stem or None)
        return m

    main = data.get("main")
    cands = [main] if main in fmus and model_of(fmus[main]) in known else \
        [c for c, e in fmus.items() if model_of(e) in known]
    if len(cands) != 1:
        raise (MissingKeyError if not cands else ScenarioValueError)(
            path, "fmus", f"{'no' if not cands else 'more than one'} component of model "
            f"{' / '.join(known)} (found: {', '.join(f'{c} = {model_of(e)}' for c, e in fmus.items())})")
    comp = cands[0]
    model = model_of(fmus[comp])
    from gearfmu.scenario.load import definition_defaults
    values = definition_defaults(model)
    params = fmus[comp].get("parameters", {})
    if not isinstance(params, dict):
        raise ScenarioValueError(path, f"fmus.{comp}.parameters", "must be a table")
    for k in params:
        if k not in values:
            raise ScenarioValueError(path, f"fmus.{comp}.parameters.{k}",
                                     f"{model} has no parameter {k!r}")
    values.update(params)
    return comp, model, values


def system_params(path, data, models, from_values, needs, advice):
    """The component's parameter values of a system scenario (see :func:`system_model`) and
    the parameters ``from_values`` makes of them; a ScenarioValueError naming the component
    if its model is not one of ``models`` (``needs``, the model found, ``advice``) or a
    parameter is out of range."""
    from gearfmu.scenario.types import ScenarioValueError
    comp, model, values = system_model(path, data)
    if model not in models:
        raise ScenarioValueError(path, f"fmus.{comp}",
                                 f"{needs}; this scenario's model is {model}{advice}")
    try:
        return values, from_values(values)
    except ParameterError as e:
        raise ScenarioValueError(path, f"fmus.{comp}.parameters", str(e)) from e


def _from_system_scenario(path, data, command):
    """Parameters and options from a system scenario (the gear-pair component's parameters,
    see :func:`system_model`; options in ``[analyses.<command>]``)."""
    from gearfmu.fmus._gearpair import params_from_values
    _, P = system_params(path, data, GEAR_MODELS, params_from_values,
                         f"gearfmu {command or 'this command'} needs a gear-pair component "
                         f"({' or '.join(GEAR_MODELS)})", ": use gearfmu train-modes or gearfmu run")
    analyses = data.get("analyses") or {}
    ana = dict(analyses.get(command, {})) if command else {}
    return P, ana, str(data.get("name", Path(path).stem))


def _from_paper_scenario(path, command):
    """Parameters and options of a paper scenario (``scenarios/paper/``): its parameter set
    and its ``[study]`` options (``Omega1_range``, ``n_points``, ...)."""
    from gearfmu.scenario.study import load_paper_scenario
    sc = load_paper_scenario(path)
    ana = {k: v for k, v in sc.study.items() if k in ("Omega1_range", "n_points")} \
        if isinstance(getattr(sc, "study", None), dict) else {}
    return sc.params, ana, sc.name


def load_scenario(path, command: str | None = None) -> Scenario:
    """Read a scenario TOML: a system scenario (``[fmus]``, options in
    ``[analyses.<command>]``) or the small ``[gearpair]``/``[analysis]`` form above."""
    from gearfmu.scenario.catalog import resolve_scenario
    from gearfmu.scenario.types import ScenarioSyntaxError
    path = resolve_scenario(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ScenarioSyntaxError(path, "(file)", f"not a TOML scenario: {e}") from None
    if not any(k in data for k in ("study", "fmus", "gearpair", "analysis")):
        raise ScenarioSyntaxError(path, "(file)", "not a scenario: it has none of [fmus] (a "
                                  "system), [gearpair] / [analysis] (a parameter set) or study")
    if "study" in data:
        P, ana, name = _from_paper_scenario(path, command)
        return Scenario(P, ana, name)
    if "fmus" in data:
        P, ana, name = _from_system_scenario(path, data, command)
        if "M20" in ana or "M10" in ana:
            M20 = ana.get("M20", ana.get("M10"))
            P = P.with_normalised_torque(float(ana.get("M10", M20)), float(M20), float(ana.get("alpha", 0.0)))
        return Scenario(P, ana, name)
    P = _params_from_table(data.get("gearpair", {}))
    ana = dict(data.get("analysis", {}))
    if "M20" in ana or "M10" in ana:
        M20 = ana.get("M20", ana.get("M10"))
        P = P.with_normalised_torque(float(ana.get("M10", M20)), float(M20), float(ana.get("alpha", 0.0)))
    return Scenario(P, ana, str(data.get("name", path.stem)))


def as_scenario(obj, command: str | None = None) -> Scenario:
    """A Scenario from a path, a GearPairParams or a Scenario (``command`` selects the
    ``[analyses.<command>]`` options of a system scenario)."""
    if isinstance(obj, Scenario):
        return obj
    if isinstance(obj, GearPairParams):
        return Scenario(obj, {}, "params")
    if obj is None:
        return Scenario()
    return load_scenario(obj, command)
