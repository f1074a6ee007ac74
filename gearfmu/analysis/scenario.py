"""A tiny scenario adapter: a TOML file with a ``[gearpair]`` table of
:class:`~gearfmu.params.GearPairParams` fields (SI) and an ``[analysis]`` table.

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

from ..errors import ParameterError
from ..params import GearPairParams, TorqueLaw

__all__ = ["Scenario", "load_scenario", "as_scenario"]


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


def _from_system_scenario(path, data, command):
    """Parameters and options from a system scenario (``[fmus.<main>]`` with the gear-pair
    FMU's parameter names; options in ``[analyses.<command>]``), validated by
    :func:`gearfmu.scenario.load_scenario` (file, key, reason on errors)."""
    from ..direct import _defaults
    from ..fmi.gearpair import params_from_values
    from ..scenario import load_scenario as load_system
    sc = load_system(path)
    entry = sc.fmus[sc.main]
    values = {**_defaults(entry.model), **entry.parameters}
    P = params_from_values(values)
    ana = dict(sc.analyses.get(command, {})) if command else {}
    return P, ana, sc.name


def load_scenario(path, command: str | None = None) -> Scenario:
    """Read a scenario TOML: a system scenario (``[fmus]``, options in
    ``[analyses.<command>]``) or the small ``[gearpair]``/``[analysis]`` form above."""
    path = Path(path)
    with open(path, "rb") as fh:
        data = tomllib.load(fh)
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
