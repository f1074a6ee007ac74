"""The paper-scenario format of the reproduction (scenarios/paper/): option specifications, validation, parameter sets."""
from __future__ import annotations

import copy
import dataclasses
import fnmatch
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gearfmu.physics.params import GearPairParams
from gearfmu.scenario.types import ScenarioError

#: the nominal normalised resisting torque (paper section 5)
M20_NOMINAL = 0.0185


def default_scenario_dir() -> Path:
    """The paper's scenarios shipped with the package (``scenarios/paper/`` of the source tree)."""
    from gearfmu.scenario.catalog import paper_dir
    return paper_dir()


# ==========================================================================================
# scenario format: option specifications and validation
# ==========================================================================================
_REQUIRED = object()


@dataclass(frozen=True)
class _Opt:
    """One option: ``type`` one of float, pfloat (> 0), nnfloat (>= 0), int (>= 0),
    pint (>= 1), bool, str, range ([lo, hi], 0 < lo < hi), floats (list of finite numbers,
    non-empty), pfloats (list of numbers > 0), pints, strs, linspace ({start, stop, num}),
    table (with ``sub`` options)."""

    type: str
    default: Any = None
    doc: str = ""
    choices: tuple = ()
    sub: dict | None = None


def _num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check(file, key, opt: _Opt, v):
    """The validated value of option ``opt`` (raises ScenarioError(file, key, reason))."""
    t = opt.type

    def bad(reason):
        raise ScenarioError(file, key, f"{reason} (got {v!r})")

    if t in ("float", "pfloat", "nnfloat"):
        if not _num(v):
            bad("a finite number")
        if t == "pfloat" and not v > 0:
            bad("a number > 0")
        if t == "nnfloat" and not v >= 0:
            bad("a number >= 0")
        return float(v)
    if t in ("int", "pint"):
        if not (isinstance(v, int) and not isinstance(v, bool)):
            bad("an integer")
        if v < (1 if t == "pint" else 0):
            bad(f"an integer >= {1 if t == 'pint' else 0}")
        return int(v)
    if t == "bool":
        if not isinstance(v, bool):
            bad("true or false")
        return v
    if t == "str":
        if not isinstance(v, str):
            bad("a string")
        if opt.choices and v not in opt.choices:
            bad("one of " + ", ".join(repr(c) for c in opt.choices))
        return v
    if t == "range":
        if not (isinstance(v, list) and len(v) == 2 and all(_num(x) for x in v)
                and 0 < v[0] < v[1]):
            bad("[lo, hi] with 0 < lo < hi")
        return (float(v[0]), float(v[1]))
    if t in ("floats", "pfloats"):
        if not (isinstance(v, list) and v and all(_num(x) for x in v)):
            bad("a non-empty list of numbers")
        if t == "pfloats" and not all(x > 0 for x in v):
            bad("a list of numbers > 0")
        return tuple(float(x) for x in v)
    if t == "pints":
        if not (isinstance(v, list) and v and all(isinstance(x, int) and not isinstance(x, bool)
                                                  and x >= 1 for x in v)):
            bad("a non-empty list of integers >= 1")
        return tuple(int(x) for x in v)
    if t == "strs":
        if not (isinstance(v, list) and all(isinstance(x, str) for x in v)):
            bad("a list of strings")
        if opt.choices and any(x not in opt.choices for x in v):
            bad("strings among " + ", ".join(repr(c) for c in opt.choices))
        return tuple(v)
    if t == "linspace":
        if not isinstance(v, dict):
            bad("a table {start, stop, num}")
        _unknown(file, key, v, ("start", "stop", "num"))
        for k in ("start", "stop", "num"):
            if k not in v:
                raise ScenarioError(file, f"{key}.{k}", "missing (needs start, stop, num)")
        a = _check(file, f"{key}.start", _Opt("pfloat"), v["start"])
        b = _check(file, f"{key}.stop", _Opt("pfloat"), v["stop"])
        n = _check(file, f"{key}.num", _Opt("pint"), v["num"])
        if n > 1 and not b > a:
            raise ScenarioError(file, f"{key}.stop", f"> start = {a:g} (got {b!r})")
        return tuple(float(x) for x in np.linspace(a, b, n))
    if t == "table":
        if not isinstance(v, dict):
            bad("a table")
        return _options(file, key, v, opt.sub)
    raise AssertionError(t)


def _unknown(file, key, table, allowed):
    for k in table:
        if k not in allowed:
            near = [a for a in allowed if a.lower().startswith(k[:3].lower())]
            hint = f"; did you mean {', '.join(near)}?" if near else ""
            where = f"{key}.{k}" if key else k
            raise ScenarioError(file, where, "unknown key; allowed: " + ", ".join(allowed) + hint)


def _options(file, key, table: dict, spec: dict) -> dict:
    """Validate ``table`` against ``spec`` (option name -> _Opt), defaults filled in."""
    _unknown(file, key, table, tuple(spec))
    out = {}
    for name, opt in spec.items():
        k = f"{key}.{name}" if key else name
        if name in table:
            v = table[name]
            if opt.type == "table" and v is False and opt.default is None:
                out[name] = None                         # an optional table dropped
                continue
            out[name] = _check(file, k, opt, v)
        elif opt.default is _REQUIRED:
            raise ScenarioError(file, k, "missing" + (f" ({opt.doc})" if opt.doc else ""))
        else:
            out[name] = copy.deepcopy(opt.default)
    return out


def _merge(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``, tables merged one level deep (``false`` kept)."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out


_GP_FIELDS = {f.name: f for f in dataclasses.fields(GearPairParams)}
_TORQUE = {"M20": _Opt("float", M20_NOMINAL, "normalised resisting torque, eq. (27)"),
           "M10": _Opt("float", None, "normalised driving torque (default M20)"),
           "alpha": _Opt("float", 0.0, "speed-squared coefficient of the load, eq. (27)")}
_DISCS = {"R2_over_R1": _Opt("pfloat", _REQUIRED, "gear ratio; gear 2 a solid disc like the nominal")}


def _gearpair_table(file, key, tab) -> dict:
    if not isinstance(tab, dict):
        raise ScenarioError(file, key, f"a table of GearPairParams fields (got {tab!r})")
    out = {}
    for k, v in tab.items():
        if k not in _GP_FIELDS:
            raise ScenarioError(file, f"{key}.{k}", "not a GearPairParams field; fields: "
                                + ", ".join(sorted(_GP_FIELDS)))
        if k in ("M1", "M2"):
            raise ScenarioError(file, f"{key}.{k}", "set the torques with [torque] (M20, M10, "
                                "alpha, normalised as eq. 27)")
        ftype = _GP_FIELDS[k].type
        if isinstance(v, list):
            v = tuple(v)
        elif ftype in ("float", float) and _num(v):
            v = float(v)
        out[k] = v
    return out


def build_params(file, key, gearpair: dict, discs: dict | None, torque: dict) -> GearPairParams:
    """GearPairParams from the ``[gearpair]`` fields, then ``[discs]``, then ``[torque]``
    (eq. 27); a ParameterError becomes a ScenarioError at ``key``."""
    from gearfmu.errors import ParameterError
    try:
        P = GearPairParams(**gearpair)
        if discs:
            # gear 2 a solid disc of the nominal face width and density: m ~ r^2, I ~ r^4
            k = discs["R2_over_R1"] / P.gear_ratio
            P = P.replace(R2=P.R2 * k, m2=P.m2 * k ** 2, I2=P.I2 * k ** 4)
        M20 = torque["M20"]
        M10 = M20 if torque.get("M10") is None else torque["M10"]
        return P.with_normalised_torque(M10, M20, torque["alpha"])
    except ParameterError as e:
        k = f"{key}.{e.name}" if e.name in gearpair else key
        raise ScenarioError(file, k, str(e)) from None
    except TypeError as e:
        raise ScenarioError(file, key, str(e)) from None


@dataclass
class Curve:
    """One variant of a study drawn in the same figure."""

    label: str
    params: GearPairParams
    options: dict = field(default_factory=dict)


@dataclass
class PaperScenario:
    """A validated scenario of ``scenarios/paper/``.

    Attributes
    ----------
    name : str
        File stem (``fig4c``); the PNG is ``<name>.png``.
    path : Path
    title : str
    report : dict
        ``caption``, ``paper``, ``differs`` texts.
    paper : dict
        The paper's numbers.
    kind : str
    study : dict
        Validated options of the kind (quick overrides applied when loaded quick).
    params : GearPairParams
        Base parameters ([gearpair], [discs], [torque]).
    curves : list of Curve
        The file's ``[[curve]]`` entries; one curve "this set" with ``params`` if none.
    quick : bool
    base : dict
        The raw gearpair / discs / torque tables (kinds that rebuild parameters).
    """

    name: str
    path: Path
    title: str
    report: dict
    paper: dict
    kind: str
    study: dict
    params: GearPairParams
    curves: list
    quick: bool = False
    base: dict = field(default_factory=dict)


_TOP = ("title", "report", "paper", "study", "gearpair", "torque", "discs", "curve")
_REPORT = {"caption": _Opt("str", _REQUIRED, "the paper's caption"),
           "paper": _Opt("str", _REQUIRED, "what the paper's figure shows"),
           "differs": _Opt("str", "", "why our result differs")}


_CURVE = {"label": _Opt("str", _REQUIRED, "legend entry")}


def load_paper_scenario(path, *, quick: bool = False) -> PaperScenario:
    """Read and validate one scenario file (see the module docstring).

    Raises
    ------
    ScenarioError
        (file, dotted key, reason) for a missing file, invalid TOML, an unknown key, a wrong
        type or value, an invalid parameter.
    """
    from gearfmu.report.reproduction import KINDS  # the study kinds import this schema
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(path, "", "no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(path, "", f"invalid TOML: {e}") from None
    _unknown(path, "", data, _TOP)
    if not isinstance(data.get("title"), str) or not data["title"].strip():
        raise ScenarioError(path, "title", "missing or not a string")
    report = _options(path, "report", data.get("report", {}) if isinstance(data.get("report"), dict)
                      else _bad_table(path, "report", data.get("report")), _REPORT)
    paper = data.get("paper", {})
    if not isinstance(paper, dict):
        _bad_table(path, "paper", paper)
    for k, v in paper.items():
        ok = _num(v) or isinstance(v, str) or (isinstance(v, list) and all(_num(x) for x in v))
        if not ok:
            raise ScenarioError(path, f"paper.{k}", f"a number, a string or a list of numbers (got {v!r})")
    study = data.get("study")
    if isinstance(study, dict) and study.get("kind") in KINDS:
        allowed = KINDS[study["kind"]].paper_keys
        for k in paper:
            if k not in allowed:
                raise ScenarioError(path, f"paper.{k}", f"not compared by kind {study['kind']!r}; "
                                    "keys: " + ", ".join(allowed))
    if not isinstance(study, dict):
        raise ScenarioError(path, "study", "missing table [study] with kind = " + " | ".join(KINDS))
    kind = study.get("kind")
    if kind not in KINDS:
        raise ScenarioError(path, "study.kind", "one of " + ", ".join(repr(k) for k in KINDS)
                            + f" (got {kind!r})")
    spec = KINDS[kind].options
    raw = {k: v for k, v in study.items() if k not in ("kind", "quick")}
    q = study.get("quick", {})
    if not isinstance(q, dict):
        _bad_table(path, "study.quick", q)
    _options(path, "study.quick", q, _optional(spec))
    if quick:
        raw = _merge(raw, q)
    opts = _options(path, "study", raw, spec)
    gearpair = _gearpair_table(path, "gearpair", data.get("gearpair", {}))
    torque = _options(path, "torque", data.get("torque", {}) if isinstance(data.get("torque", {}), dict)
                      else _bad_table(path, "torque", data.get("torque")), _TORQUE)
    discs = None
    if "discs" in data:
        discs = _options(path, "discs", data["discs"] if isinstance(data["discs"], dict)
                         else _bad_table(path, "discs", data["discs"]), _DISCS)
    params = build_params(path, "gearpair", gearpair, discs, torque)
    curves = []
    raw_curves = data.get("curve", [])
    if not isinstance(raw_curves, list):
        raise ScenarioError(path, "curve", "an array of tables [[curve]]")
    cspec = dict(_CURVE, **KINDS[kind].curve_options)
    for i, c in enumerate(raw_curves):
        key = f"curve[{i}]"
        if not isinstance(c, dict):
            _bad_table(path, key, c)
        co_raw = {k: v for k, v in c.items() if k not in ("gearpair", "torque", "quick")}
        cq = c.get("quick", {})
        if not isinstance(cq, dict):
            _bad_table(path, f"{key}.quick", cq)
        _options(path, f"{key}.quick", cq, _optional({k: o for k, o in cspec.items() if k != "label"}))
        co = _options(path, key, _merge(co_raw, cq) if quick else co_raw, cspec)
        gp = {**gearpair, **_gearpair_table(path, f"{key}.gearpair", c.get("gearpair", {}))}
        tq_raw = c.get("torque", {})
        if not isinstance(tq_raw, dict):
            _bad_table(path, f"{key}.torque", tq_raw)
        tq = _options(path, f"{key}.torque", {**{k: v for k, v in torque.items() if v is not None},
                                              **tq_raw}, _TORQUE)
        cp = build_params(path, key, gp, discs, tq)
        label = co.pop("label")
        curves.append(Curve(label, cp, co))
    if not curves:
        curves = [Curve("this set", params, _options(path, "curve", {"label": "this set"}, cspec))]
        curves[0].options.pop("label")
    KINDS[kind].validate(path, opts, curves)
    return PaperScenario(path.stem, path, data["title"].strip(), report, dict(paper), kind, opts,
                         params, curves, quick, {"gearpair": gearpair, "discs": discs,
                                                 "torque": torque})


def _bad_table(path, key, v):
    raise ScenarioError(path, key, f"a table (got {v!r})")


def _optional(spec):
    """The same options, none required (a quick table overrides only what it names)."""
    return {k: dataclasses.replace(o, default=None) if o.default is _REQUIRED else o
            for k, o in spec.items()}


def load_paper_scenarios(directory=None, *, only=None, quick: bool = False):
    """Load every ``*.toml`` of ``directory`` (default :func:`default_scenario_dir`), in
    name order. ``only``: names or shell patterns (``fig4*``) to keep.

    Returns
    -------
    list of (name, PaperScenario or ScenarioError)
        A file that does not validate is returned with its error, not raised.

    Raises
    ------
    ScenarioError
        ``only`` names something that matches no file.
    """
    d = Path(directory) if directory is not None else default_scenario_dir()
    files = sorted(d.glob("*.toml"), key=lambda p: _natural(p.stem))
    if only:
        keep = []
        for pat in only:
            hit = [f for f in files if fnmatch.fnmatchcase(f.stem, pat)]
            if not hit:
                raise ScenarioError(d, "only", f"no scenario matches {pat!r}; scenarios: "
                                    + ", ".join(f.stem for f in files))
            keep.extend(h for h in hit if h not in keep)
        files = sorted(keep, key=lambda p: _natural(p.stem))
    out = []
    for f in files:
        try:
            out.append((f.stem, load_paper_scenario(f, quick=quick)))
        except ScenarioError as e:
            out.append((f.stem, e))
    return out


def _natural(s):
    """Sort key: fig3 < fig4a < fig10 < table1."""
    import re
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s)]
