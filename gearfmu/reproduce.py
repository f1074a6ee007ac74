r"""Reproduction of the paper's study (Theodossiades & Natsiavas 2001, sections 5-6) on the
nominal parameter set: ``scenarios/paper/*.toml`` -> one Markdown report with its figures.

:func:`reproduce_command` (``gearfmu reproduce [--out DIR] [--only NAME ...] [--quick]``)
loads every scenario of ``scenarios/paper/``, runs them (independent computations and
sweep points in parallel on a dask cluster of 2 worker processes), and writes
``DIR/report.md`` with one PNG per scenario beside it. Each section shows our figure next
to the paper's caption and what the paper's figure shows, lists what ours shows, and says
why the numbers differ where they do; a headline table puts our numbers next to the paper's.
A scenario that fails (invalid file, or an exception while it runs) is marked FAILED in the
report with its error, and the others are reported as usual.

Scenario format
---------------
One small TOML file per result (figure, table) of the study::

    title = "Fig. 4(c): nominal torque"        # required
    [report]                                   # required
    caption = "..."                            # the paper's caption (required)
    paper = "..."                              # what the paper's figure shows (required)
    differs = "..."                            # why ours differs (optional)
    [paper]                                    # the paper's numbers (optional; numbers,
    hopf_Omega1 = 0.198                        # strings or lists, read by the study kind)
    [study]                                    # required
    kind = "branches"                          # see KINDS below
    Omega1_range = [0.015, 0.25]               # ... options of the kind
    [study.quick]                              # overrides with --quick (tables merged one
    Omega1_range = [0.025, 0.08]               # level deep; ``false`` drops an optional table)
    [gearpair]                                 # GearPairParams fields (SI); lists -> tuples
    viscosity = 30e-4
    [torque]                                   # normalised torques of eq. (27), applied last:
    M20 = 0.0185                               # M10 defaults to M20, alpha to 0
    [discs]                                    # gear 2 as a solid disc of the nominal face
    R2_over_R1 = 5.0                           # width and density: R2, m2, I2 scaled k, k^2, k^4
    [[curve]]                                  # variants drawn in the same figure (optional):
    label = "mu = 30e-4 Pa s"                  # label (required), gearpair, torque (merged
    gearpair = { viscosity = 30e-4 }           # over the file's), linearised, method, ...;
    quick = { transient = 320 }                # the curve's own --quick overrides

Every key is checked: an unknown key, a wrong type or a value out of range raises
:class:`gearfmu.scenario.ScenarioError` naming the file, the dotted key and the reason.
The torque is always set through eq. (27) (default M20 = 0.0185), so that a change of k0,
R1 or R2 keeps the paper's normalised loading.

Study kinds (:data:`KINDS`)
---------------------------
``branches``
    Frequency-response diagrams (Figs. 4, 6, 8, 9): periodic orbits of eq. (18) by shooting
    and pseudo-arclength continuation in Omega1 (:func:`gearfmu.analysis.frequency_response`)
    with Floquet stability, bifurcations and the n = 2 branches born at flips; one job per
    curve. ``method = "integration"`` on a curve traces it instead by long-time
    integration (a continuation sweep, up in speed), for forcing periods where shooting is
    costly (unbalance: one revolution = n1 mesh periods). ``whirl_sweep`` adds the
    periodic motions of an autonomous case (no forcing) by integration up and down in speed.
``campbell``
    Eigenvalues of the linearised model against speed (Figs. 5, 7), onset of instability,
    decoupled gears, the torque scan (onset against M20, the weight-balance torque).
``orbits``
    Driving-gear orbits by long-time integration at given speeds (Figs. 11, 12), classified
    from their stroboscopic sections (:func:`gearfmu.response.classify`), a continuation of
    the branch across the range (flip/Hopf locations) and a bifurcation diagram (sweep).
``six_vs_five``
    Fig. 3: speed-dependent load (alpha > 0): long-time integration of the six-DOF model
    (free rotation) against the five-DOF model at the same mean speeds.
``train_modes``
    Table 1: natural frequencies of the reduced (CMS) and complete flexible train.
``train_response``
    Fig. 10: response of the reduced and complete train against speed, and with
    gyroscopics.

Numbers are normalised as the paper's: speeds Omega1 = omega1 / omega0, lengths / Cr,
the mesh force over its static value M10/R1.
"""
from __future__ import annotations

import copy
import dataclasses
import fnmatch
import hashlib
import logging
import math
import os
import pickle
import sys
import tempfile
import time
import tomllib
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .params import GearPairParams
from .scenario import ScenarioError

__all__ = ["reproduce", "reproduce_command", "load_paper_scenario", "load_paper_scenarios",
           "PaperScenario", "Curve", "StudyResult", "Reproduction", "KINDS",
           "ResponsePoint", "SixFivePoint", "TrainPoint", "default_scenario_dir"]

#: the nominal normalised resisting torque (paper section 5)
M20_NOMINAL = 0.0185


def default_scenario_dir() -> Path:
    """``scenarios/paper/`` of the source tree (the package is installed editable)."""
    return Path(__file__).resolve().parents[1] / "scenarios" / "paper"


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
    from .errors import ParameterError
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


def load_paper_scenario(path, *, quick: bool = False) -> PaperScenario:
    """Read and validate one scenario file (see the module docstring).

    Raises
    ------
    ScenarioError
        (file, dotted key, reason) for a missing file, invalid TOML, an unknown key, a wrong
        type or value, an invalid parameter.
    """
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


# ==========================================================================================
# sweep point functions (pickleable, run on the dask workers)
# ==========================================================================================
def _trend(r):
    """Largest value in the last quarter of a record over that in the first quarter (about 1
    for a settled motion, < 1 for a decaying one)."""
    q = max(1, len(r) // 4)
    a = float(np.max(r[:q]))
    return float(np.max(r[-q:]) / a) if a > 0 else 1.0


@dataclass(frozen=True)
class ResponsePoint:
    """Long-time response of the five-DOF model (eq. 18) at speed ``Omega1`` (the swept
    value): ``transient`` mesh periods discarded, ``record`` kept (both rounded up to whole
    forcing periods, :func:`gearfmu.response.forcing_period`), ``samples`` per mesh period.

    ``state_in`` None starts from the static state, moved by ``kick`` Cr along u1 (an
    autonomous case sits exactly on its equilibrium otherwise). Result: ``U1_amp``,
    ``V1_amp`` (max |u1|, |v1| over Cr), ``amp`` (largest distance from the static position
    over Cr) and ``amp_trend`` (its last-quarter over first-quarter maximum: < 1 decaying),
    ``radius`` (largest distance from the mean position over Cr), ``ecc_max``, ``F_mesh_max`` (max mesh force over M10/R1), ``whirl_ratio`` and
    ``whirl_fraction`` (:func:`gearfmu.response.whirl`), the stroboscopic ``points`` at the
    forcing period (classified by the sweep), and with ``keep_orbit`` the recorded ``U``,
    ``V``. State out: the last state, at a whole forcing period.
    """

    params: GearPairParams
    transient: int = 1000
    record: int = 200
    samples: int = 16
    kick: float = 0.0
    keep_orbit: bool = False

    def __call__(self, Omega1, state_in):
        from .models import GearPair5
        from .response import forcing_period, static_mesh_force, whirl

        P = self.params
        m = GearPair5(P, omega1=float(Omega1) * P.omega0)
        eq = m.static_state()
        if state_in is None:
            x0 = eq.copy()
            x0[0] += self.kick * P.clearance
        else:
            x0 = np.asarray(state_in, dtype=float)
        TM = m.mesh_period
        q = max(1, int(round(forcing_period(m) / TM)))
        ntr = -(-int(self.transient) // q) * q
        nrec = max(q, -(-int(self.record) // q) * q)
        s = int(self.samples)
        t_eval = np.arange(ntr * s, (ntr + nrec) * s + 1) * (TM / s)
        sol = m.simulate(x0, (0.0, float(t_eval[-1])), t_eval=t_eval)
        Cr = P.clearance
        u1, v1 = sol["u1"], sol["v1"]
        strobe = m.to_kernel(sol.x[:: s * q])
        out = {"points": strobe,
               "U1_amp": float(np.abs(u1).max() / Cr), "V1_amp": float(np.abs(v1).max() / Cr),
               "amp": float(np.hypot(u1 - eq[0], v1 - eq[1]).max() / Cr),
               "amp_trend": _trend(np.hypot(u1 - eq[0], v1 - eq[1])),
               "ecc_max": float(np.hypot(u1, v1).max() / Cr),
               "radius": float(np.hypot(u1 - u1.mean(), v1 - v1.mean()).max() / Cr),
               "U1_pp": float(np.ptp(u1) / Cr), "V1_pp": float(np.ptp(v1) / Cr)}
        Fs = static_mesh_force(P)
        out["F_mesh_max"] = float(sol["F_mesh"].max() / Fs) if Fs else float("nan")
        try:
            w = whirl(sol.t, u1, v1, m.omega1)
            out["whirl_ratio"], out["whirl_fraction"] = w.ratio, w.power_fraction
            out["whirl_forward"] = w.direction == "forward"
        except Exception:  # noqa: BLE001 - a constant solution has no whirl line
            out["whirl_ratio"] = out["whirl_fraction"] = float("nan")
        if self.keep_orbit:
            out["U"], out["V"] = u1 / Cr, v1 / Cr
        return out, sol.x[-1].copy()


@dataclass(frozen=True)
class SixFivePoint:
    """Fig. 3 at speed ``Omega1``: the six-DOF model (eq. 12, free rotation) driven by the
    constant M10 = M20 + alpha Omega2^2 against the load M20 + alpha psi2'^2 (eq. 27), which
    makes Omega1 its steady speed, integrated from the static state at that speed; then the
    five-DOF model (eq. 18) at the six-DOF run's measured mean speed with the same torques.
    Result: ``U1_6``, ``V1_6``, ``U1_5``, ``V1_5`` (max |.| over Cr after the transient),
    ``speed_ratio`` (six-DOF mean speed / Omega1), ``M10``; ``points``: the five-DOF
    stroboscopic section."""

    params: GearPairParams
    M20: float
    alpha: float
    transient: int = 1500
    record: int = 500
    samples: int = 16

    def __call__(self, Omega1, state_in):
        from .models import GearPair5, GearPair6

        base = self.params
        Om2 = float(Omega1) / base.gear_ratio
        M10 = self.M20 + self.alpha * Om2 ** 2
        P = base.with_normalised_torque(M10, self.M20, self.alpha)
        om1 = float(Omega1) * P.omega0
        TM = 2 * math.pi / (P.n1 * om1)
        s = int(self.samples)
        t_eval = np.arange(self.transient * s, (self.transient + self.record) * s + 1) * (TM / s)
        m6 = GearPair6(P)
        s6 = m6.simulate(m6.static_state(om1), (0.0, float(t_eval[-1])), t_eval=t_eval)
        om_mean = float(s6["omega1"][:-1].mean())
        m5 = GearPair5(P, omega1=om_mean)
        TM5 = m5.mesh_period
        t5 = np.arange(self.transient * s, (self.transient + self.record) * s + 1) * (TM5 / s)
        s5 = m5.simulate(m5.static_state(), (0.0, float(t5[-1])), t_eval=t5)
        Cr = P.clearance
        return ({"points": m5.to_kernel(s5.x[::s]), "M10": M10, "speed_ratio": om_mean / om1,
                 "U1_6": float(np.abs(s6["u1"]).max() / Cr), "V1_6": float(np.abs(s6["v1"]).max() / Cr),
                 "U1_5": float(np.abs(s5["u1"]).max() / Cr), "V1_5": float(np.abs(s5["v1"]).max() / Cr)},
                None)


def _reduced_to_complete(red, full, x):
    """The complete train's state equal to a reduced train's state: each component's FE
    DOFs are its Craig-Chang basis times the reduced coordinates, u = T q (eq. 22)."""
    n = red.n_q
    A, C = red.A, red.C

    def fe(v):
        return np.concatenate([A.T @ v[:A.n], C.T @ v[A.n:A.n + C.n]])

    return np.concatenate([fe(x[:n]), fe(x[n:])])


@dataclass(frozen=True)
class TrainPoint:
    """Fig. 10 at speed ``Omega1``: the flexible train driven by the nominal constant torques
    (steady rotation at the initial speed). The reduced train (``n_modes`` kept modes) is
    integrated ``transient`` mesh periods from its static state to a state x. From x, the
    reduced train and (``complete=True``) the complete FE train, started at the same
    physical state (u = T q, exact), are integrated ``settle + record`` mesh periods and
    compared over the same last ``record`` periods. The whirl ratio comes from a longer
    reduced run of ``whirl_record`` periods from x. Result (suffix ``_r`` reduced, ``_c``
    complete): ``overall`` (max |(u1, v1)| / Cr of the driving-gear centre, Fig. 10(a)),
    ``dynamic`` (max distance from its static position / Cr, Fig. 10(b)), ``whirl_r``."""

    gyroscopic: bool = False
    complete: bool = False
    n_modes: int = 5
    transient: int = 800
    settle: int = 4
    record: int = 64
    whirl_record: int = 256
    samples: int = 32

    def __call__(self, Omega1, state_in):
        from .response import whirl
        from .train import CompleteTrain, ReducedTrain, TrainParams

        tp = TrainParams(gyroscopic=self.gyroscopic)
        red = ReducedTrain(tp, n_modes=self.n_modes)
        Cr = tp.gear.clearance
        om1 = float(Omega1) * tp.gear.omega0
        T = red.mesh_period(om1)
        s = int(self.samples)
        x = red.simulate(red.static_state(om1), (0.0, self.transient * T), n_out=2).x[-1]
        out = {}
        models = [("r", red, x)]
        if self.complete:
            full = CompleteTrain(tp)
            models.append(("c", full, _reduced_to_complete(red, full, x)))
        for tag, m, x0 in models:
            t_eval = np.arange(self.settle * s, (self.settle + self.record) * s + 1) * (T / s)
            o = m.simulate(x0, (0.0, float(t_eval[-1])), t_eval=t_eval).outputs()
            st = m.outputs(0.0, m.static_state(om1))
            u1, v1 = o["u1"], o["v1"]
            out[f"overall_{tag}"] = float(np.hypot(u1, v1).max() / Cr)
            out[f"dynamic_{tag}"] = float(np.hypot(u1 - st["u1"][0], v1 - st["v1"][0]).max() / Cr)
        t_eval = np.arange(0, self.whirl_record * s + 1) * (T / s)
        sol = red.simulate(x, (0.0, float(t_eval[-1])), t_eval=t_eval)
        o = sol.outputs()
        try:
            w = whirl(sol.t, o["u1"], o["v1"], o["omega_motor"])
            out["whirl_r"], out["whirl_fraction"] = w.ratio, w.power_fraction
            out["whirl_forward"] = w.direction == "forward"
        except Exception:  # noqa: BLE001
            out["whirl_r"] = out["whirl_fraction"] = float("nan")
            out["whirl_forward"] = False
        return out, None


# ==========================================================================================
# jobs (module-level functions of pickleable arguments, run on the dask workers)
# ==========================================================================================
def _branch_data(br, start):
    """Plain data of a Branch and its children (plot rows, bifurcations)."""
    subs, bifs = [], []
    for k, b in enumerate(br.all_branches()):
        rows = b.rows(k)
        cols = {c: np.array([r[c] for r in rows]) for c in
                ("Omega1", "U1_amp", "V1_amp", "F_mesh_max", "stable", "U1_pp", "V1_pp")}
        cols["bifurcation"] = [r["bifurcation"] for r in rows]
        subs.append({"label": b.label, "period_multiple": b.period_multiple, "start": start,
                     "stop_reason": b.stop_reason, "rows": cols,
                     "lam_min": float(b.lam.min()), "lam_max": float(b.lam.max())})
        for bif, m in zip(b.bifurcations, b.bifurcation_measures):
            d = bif.as_dict()
            d.update(U1_amp=m.U1_amp, V1_amp=m.V1_amp, F_mesh_max=m.F_mesh_max, branch=b.label,
                     stable_side=None)
            bifs.append(d)
    return subs, bifs


def _dedupe_bifurcations(bifs):
    out = []
    for b in sorted(bifs, key=lambda d: (d["period_multiple"], d["Omega1"])):
        if any(o["kind"] == b["kind"] and o["period_multiple"] == b["period_multiple"]
               and abs(o["Omega1"] - b["Omega1"]) <= 1e-5 * b["Omega1"] for o in out):
            continue
        out.append(b)
    return sorted(out, key=lambda d: d["Omega1"])


def job_branches(params, Omega1_range, starts, max_period_multiple, linearised=False):
    """Frequency-response diagram of one curve (Figs. 4, 6, 8, 9): the branch of eq. (18)
    followed from each start speed not already covered, with its flip-born branches; the
    linear onset and half-speed crossing of the same parameters."""
    from .analysis import frequency_response, half_speed_crossing, onset_speed
    from .analysis.shooting import ShootingError

    lo, hi = Omega1_range
    subs, bifs, errors, covered = [], [], [], []
    for s in starts:
        if any(a - 1e-9 <= s <= b + 1e-9 for a, b in covered):
            continue
        try:
            br = frequency_response(params, (lo, hi), linearised=linearised, Omega1_start=s,
                                    switch_flips=(max_period_multiple > 1 and not linearised),
                                    max_period_multiple=max_period_multiple, progress=False)
        except ShootingError as e:
            errors.append(f"start Omega1 = {s:g}: {e}")
            continue
        covered.append((float(br.lam.min()), float(br.lam.max())))
        a, b = _branch_data(br, s)
        subs += a
        bifs += b
    if not subs:
        raise RuntimeError("no branch could be started: " + "; ".join(errors))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        onset = onset_speed(params, (min(lo, 0.005), max(hi, 0.4)))
        half = half_speed_crossing(params, (min(lo, 0.005), max(hi, 0.4)))
    return {"branches": subs, "bifurcations": _dedupe_bifurcations(bifs), "errors": errors,
            "covered": covered, "onset": onset, "half_speed": half}


def job_campbell(params, Omega1_range, n_points, decoupled):
    """Campbell diagram (Figs. 5, 7): natural frequencies and damping ratios against speed,
    the onset of instability and the numbers around it."""
    from .analysis import campbell, half_speed_crossing, onset_speed, static_equilibrium

    lo, hi = Omega1_range
    Om = np.linspace(lo, hi, n_points)
    res = campbell(params, Om)
    out = {"Omega1": Om, "freq": res.freq, "zeta": res.zeta, "growth": res.growth}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        onset = onset_speed(params, (lo, hi), n_scan=max(20, n_points // 4))
    out["onset"] = onset
    out["half_speed"] = half_speed_crossing(params, (lo, hi), n_scan=max(20, n_points // 4))
    if onset is not None:
        one = campbell(params, [onset])
        lam = one.eigenvalues[0]
        crit = lam[np.argmax(lam.real)]
        out["onset_frequency"] = abs(crit.imag)
        out["lowest_at_onset"] = float(one.freq[0, 0])
        out["critical_is_lowest"] = bool(np.isclose(abs(crit), one.freq[0, 0], rtol=1e-9))
        eq = static_equilibrium(params, onset)
        out["eccentricities_at_onset"] = tuple(e / params.clearance for e in eq.eccentricities)
    eq = static_equilibrium(params, 0.5 * (lo + hi))
    g = params.g if params.gravity else 0.0
    out["pinion_load_fraction"] = abs(eq.loads[0][1]) / (params.m1 * g) if g else float("nan")
    out["omega0"] = params.omega0
    if decoupled:
        dec = campbell(params, Om, decoupled=True)
        out["dec_freq"], out["dec_gear"], out["dec_zeta"] = dec.freq, dec.gear, dec.zeta
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d_on = onset_speed(params, (lo, hi), n_scan=max(20, n_points // 4), decoupled=True)
        out["dec_onset"] = d_on
        if d_on is not None:
            one = campbell(params, [d_on], decoupled=True)
            out["dec_critical_gear"] = int(one.gear[0, int(np.nanargmin(one.zeta[0]))])
    return out


def job_torque_scan(params, M20_values, bracket):
    """Onset against the torque (Fig. 4 discussion) and the torque at which the mean tooth
    load on the driving gear balances its weight, found from the equilibrium (row 3 of the
    time-averaged eq. 18: F = m (R1 M1/I1 + R2 M2/I2); bearing 1 carries m1 g - F)."""
    from scipy import optimize

    from .analysis import mean_tooth_force, onset_speed
    from .analysis.linearised import OnsetWarning

    P = params
    om = 0.1 * P.omega0
    g = P.g if P.gravity else 0.0

    def load1(M):
        return P.m1 * g - mean_tooth_force(P.with_normalised_torque(M), om)

    balance = float(optimize.brentq(load1, 1e-4, 0.2, xtol=1e-12))
    rows = []
    for M in M20_values:
        Q = P.with_normalised_torque(M)
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            on = onset_speed(Q, bracket, n_scan=80)
        always = any(issubclass(x.category, OnsetWarning) for x in w)
        rows.append({"M20": M, "onset": on, "unstable_throughout": always,
                     "pinion_load_fraction": load1(M) / (P.m1 * g) if g else float("nan")})
    return {"balance_M20": balance, "weight_over_k0Cr": P.m1 * g / (P.k0 * P.clearance),
            "rows": rows, "bracket": bracket}


def job_train_modes(Omega1, n_modes_list, n_report):
    """Table 1: natural frequencies of the complete and reduced trains (several numbers of
    kept modes: the accuracy control)."""
    from .train import train_modes

    out = {}
    for n in n_modes_list:
        r = train_modes(Omega1=Omega1, n_modes=n, n_report=n_report)
        out[n] = {k: (np.asarray(v) if isinstance(v, np.ndarray) else v) for k, v in r.items()
                  if k != "path"}
    return out


# ==========================================================================================
# execution: jobs and sweeps on one dask cluster
# ==========================================================================================
@dataclass(frozen=True)
class Job:
    """A computation of a scenario: ``fn(*args)``; ``label`` for the progress display."""

    fn: Callable
    args: tuple
    label: str = ""

    def digest(self) -> str:
        """Content hash: identical computations of several scenarios run once."""
        return hashlib.sha1(pickle.dumps((self.fn.__module__, self.fn.__qualname__, self.args)))\
            .hexdigest()


@dataclass(frozen=True)
class SweepTask:
    """A sweep of a scenario (:func:`gearfmu.sweep.run_sweeps`)."""

    point: Callable
    values: tuple
    directions: tuple = ("up",)
    continuation: bool = False
    classify_options: dict = field(default_factory=dict)


@dataclass
class JobFailure:
    """A job that raised: ``error`` ("Type: message") and its traceback."""

    error: str
    traceback: str = ""

    def __str__(self):
        return self.error


@dataclass
class Plan:
    """What a scenario needs computed: named jobs and sweeps."""

    jobs: dict = field(default_factory=dict)
    sweeps: dict = field(default_factory=dict)


def _run_job(fn, args):
    """Run a job, never raise: ("ok", value, seconds) or ("failed", JobFailure, seconds)."""
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return "ok", fn(*args), time.perf_counter() - t0
    except Exception as e:  # noqa: BLE001 - a failed scenario is reported, not fatal
        return "failed", JobFailure(f"{type(e).__name__}: {e}", traceback.format_exc()), \
            time.perf_counter() - t0


def _say(msg, progress):
    if progress:
        from tqdm.auto import tqdm
        tqdm.write(msg, file=sys.stderr)


def _execute(plans: dict, scheduler, progress: bool, workdir: Path):
    """Run the jobs and sweeps of all plans; returns ({name: {job: value}}, {name: {sweep:
    SweepResult or JobFailure}}, {name: core seconds, "": total core seconds}); a job shared
    by several scenarios (same content hash) runs once and counts in each."""
    from .sweep import Sweep, run_sweeps

    unique = {}
    for name, plan in plans.items():
        for key, job in plan.jobs.items():
            unique.setdefault(job.digest(), job)
    sweeps, owners = [], []
    for name, plan in plans.items():
        for key, st in plan.sweeps.items():
            sweeps.append(Sweep(st.point, st.values, workdir / f"{name}--{key}",
                                directions=st.directions, continuation=st.continuation,
                                parameter="Omega1", classify_options=dict(st.classify_options),
                                name=f"{name}-{key}"))
            owners.append((name, key))
    n_pts = sum(len(s.values) * (len(s.directions) if s.continuation else 1) for s in sweeps)
    client = cluster = None
    sync = isinstance(scheduler, str) and scheduler == "synchronous"
    if not sync:
        from distributed import Client, LocalCluster
        if scheduler is None:
            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR)
            client = Client(cluster)
        elif isinstance(scheduler, Client):
            client = scheduler
        else:
            client = Client(scheduler)
    nw = 1 if sync else len(client.scheduler_info().get("workers", {})) or 1
    _say(f"gearfmu reproduce: {len(plans)} scenarios, {len(unique)} jobs, {len(sweeps)} sweeps "
         f"({n_pts} points) on {'the calling process' if sync else f'{nw} dask workers'}",
         progress)
    done = {"n": 0}
    results = {}
    try:
        if sync:
            for h, job in unique.items():
                results[h] = _run_job(job.fn, job.args)
                done["n"] += 1
                _say(f"  [{done['n']}/{len(unique)}] {job.label}: {results[h][0]} "
                     f"({results[h][2]:.1f} s)", progress)
        else:
            futures = {}

            def report(fut, label):
                # runs in a callback thread: only the status, never the result (the client may
                # be closing); outcomes and times are gathered below
                done["n"] += 1
                _say(f"  [{done['n']}/{len(unique)}] {label}: "
                     f"{'done' if fut.status == 'finished' else fut.status}", progress)

            for h, job in unique.items():
                f = client.submit(_run_job, job.fn, job.args, key=f"job-{h[:12]}", pure=False)
                f.add_done_callback(lambda fut, lab=job.label: report(fut, lab))
                futures[h] = f
        sweep_out = {}
        if sweeps:
            try:
                with warnings.catch_warnings():      # the sweeps' own (unused) diagrams
                    warnings.simplefilter("ignore")
                    res = run_sweeps(sweeps, scheduler="synchronous" if sync else client,
                                     resume=False, progress=progress)
                for (name, key), r in zip(owners, res):
                    sweep_out[(name, key)] = r
            except Exception as e:  # noqa: BLE001 - every sweep is then failed
                f = JobFailure(f"{type(e).__name__}: {e}", traceback.format_exc())
                for o in owners:
                    sweep_out[o] = f
        if not sync:
            for h, f in futures.items():
                try:
                    results[h] = f.result()
                except Exception as e:  # noqa: BLE001 - e.g. a worker died
                    results[h] = ("failed", JobFailure(f"{type(e).__name__}: {e}"), 0.0)
    finally:
        if cluster is not None:
            client.close()
            cluster.close()
    for h, job in unique.items():
        if results[h][0] != "ok":
            _say(f"  {job.label}: failed: {results[h][1]}", progress)
    total = sum(results[h][2] for h in unique) + sum(
        p.elapsed for r in sweep_out.values() if not isinstance(r, JobFailure) for p in r.records)
    job_values, sweep_values, seconds = {}, {}, {"": total}
    for name, plan in plans.items():
        jv, sec = {}, 0.0
        for key, job in plan.jobs.items():
            st, val, s = results[job.digest()]
            jv[key] = val
            sec += s
        job_values[name] = jv
        sv = {}
        for key in plan.sweeps:
            r = sweep_out.get((name, key), JobFailure("sweep not run"))
            sv[key] = r
            if not isinstance(r, JobFailure):
                sec += sum(p.elapsed for p in r.records)
        sweep_values[name] = sv
        seconds[name] = sec
    return job_values, sweep_values, seconds


# ==========================================================================================
# results, formatting, plotting helpers
# ==========================================================================================
@dataclass(frozen=True)
class Headline:
    """A row of the headline table: ``order`` sorts the rows."""

    order: float
    quantity: str
    ours: str
    paper: str
    comment: str = ""
    group: str = ""           #: rows of one group (several scenarios) merge into one row


@dataclass
class StudyResult:
    """What one scenario contributes to the report.

    Attributes
    ----------
    name, title : str
    status : str
        ``"ok"``, ``"partial"`` (some curves or sweep points failed; the rest is shown) or
        ``"FAILED"``.
    error : str
        Why it failed (or what failed, for partial).
    figures : list of str
        PNG file names written beside the report.
    findings : list of str
        Markdown bullets: what our figure shows, with numbers.
    headline : list of Headline
    numbers : dict
        The scenario's numbers (for tests and the headline table).
    seconds : float
        Compute time of its jobs and sweep points [core s].
    scenario : PaperScenario or None
    """

    name: str
    title: str
    status: str = "ok"
    error: str = ""
    figures: list = field(default_factory=list)
    findings: list = field(default_factory=list)
    headline: list = field(default_factory=list)
    numbers: dict = field(default_factory=dict)
    seconds: float = 0.0
    scenario: PaperScenario | None = None

    def fail(self, message: str, *, partial: bool = True) -> None:
        """Record a failure: the status becomes "partial" (or "FAILED"), never better than
        it was; messages accumulate."""
        rank = {"ok": 0, "partial": 1, "FAILED": 2}
        new = "partial" if partial else "FAILED"
        if rank[new] > rank[self.status]:
            self.status = new
        self.error = f"{self.error}; {message}" if self.error else message


def _g(x, nd=4):
    """A number for the report: 4 significant digits, None as 'none'."""
    if x is None:
        return "none"
    if isinstance(x, (list, tuple)):
        return ", ".join(_g(v, nd) for v in x) if x else "none"
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(xf):
        return "n/a"
    return f"{xf:.{nd}g}"


def _pv(sc, key, default="—"):
    """The paper's value of ``key`` for the report."""
    v = sc.paper.get(key)
    if v is None:
        return default
    return _g(v) if not isinstance(v, str) else v


def _figure(nrows=1, ncols=1, size=(7.5, 4.0), **kw):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _save(fig, out_dir: Path, name: str) -> str:
    fn = f"{name}.png"
    fig.savefig(out_dir / fn, dpi=110)
    return fn


_MARK = {"saddle-node": "s", "flip": "^", "hopf": "o"}
_COLORS = ("k", "tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown")
_YLAB = {"U1_amp": "max |U1| (u1 / Cr)", "V1_amp": "max |V1| (v1 / Cr)",
         "F_mesh_max": "max F_mesh / (M10/R1)", "U1_pp": "U1 max - min", "V1_pp": "V1 max - min"}


def _segments(x, y, st):
    """Runs of equal stability, each sharing its end point with the next."""
    out, i, n = [], 0, len(x)
    while i < n:
        j = i
        while j + 1 < n and st[j + 1] == st[i]:
            j += 1
        out.append((x[i:j + 2], y[i:j + 2], bool(st[i])))
        i = j + 1
    return out


def _plot_branch_data(ax, data, key, color, label, thin=False, marks=True):
    """A job_branches result: n = 1 thick, n >= 2 thinner; stable solid, unstable dashed."""
    first = True
    for sub in data["branches"]:
        r = sub["rows"]
        lw = (0.7 if thin else 1.4) if sub["period_multiple"] == 1 else (0.6 if thin else 0.9)
        for x, y, st in _segments(r["Omega1"], r[key], r["stable"]):
            ax.plot(x, y, "-" if st else "--", color=color, lw=lw,
                    alpha=0.55 if thin else 1.0, label=label if first else None)
            first = False
    if marks:
        for b in data["bifurcations"]:
            if key in b:
                ax.plot(b["Omega1"], b[key], _MARK[b["kind"]], color="tab:red", ms=5, mfc="none")


def _bif_legend(ax):
    from matplotlib.lines import Line2D
    h, lab = ax.get_legend_handles_labels()
    extra = [Line2D([], [], color="0.3", ls="-", label="stable"),
             Line2D([], [], color="0.3", ls="--", label="unstable")]
    extra += [Line2D([], [], marker=m, color="tab:red", ls="", mfc="none", label=k)
              for k, m in _MARK.items()]
    ax.legend(handles=h + extra, fontsize=7, ncol=2)


def _bifs_text(bifs, period_multiple=None):
    """'saddle-node 0.0191, 0.0229; flip 0.0300; hopf 0.0750' of a bifurcation list."""
    parts = []
    for kind in ("saddle-node", "flip", "hopf"):
        v = sorted(b["Omega1"] for b in bifs if b["kind"] == kind and
                   (period_multiple is None or b["period_multiple"] == period_multiple))
        if v:
            parts.append(f"{'Hopf' if kind == 'hopf' else kind} at {_g(v)}")
    return "; ".join(parts) or "no bifurcation"


def _hopf(data, period_multiple=1):
    h = [b for b in data["bifurcations"] if b["kind"] == "hopf"
         and b["period_multiple"] == period_multiple]
    return min(h, key=lambda b: b["Omega1"]) if h else None


def _sweep_rows(res, branch=None):
    """(value, result dict, label, ok) of a SweepResult, in chain order."""
    recs = res.records if branch is None else res.branch(branch)
    return [(r.value, r.result, r.label, r.ok, r.error) for r in recs]


def _failed_points(res):
    return [f"{r.value:.5g} ({r.error.splitlines()[0][:120]})" for r in res.records if not r.ok]


# ==========================================================================================
# study kinds
# ==========================================================================================
class _Kind:
    """A study kind: its options, curve options, the paper keys it compares, how it plans
    its computations and how it turns their results into a section of the report."""

    options: dict = {}
    curve_options: dict = {}
    paper_keys: tuple = ()

    def validate(self, path, opts, curves):
        pass

    def plan(self, sc: PaperScenario) -> Plan:
        raise NotImplementedError

    def finish(self, sc, jobs, sweeps, out_dir: Path, res: StudyResult) -> None:
        raise NotImplementedError


_CURVE = {"label": _Opt("str", _REQUIRED, "legend entry")}
_WHIRL_SWEEP = _Opt("table", None, "periodic motions by integration up and down in speed", sub={
    "Omega1": _Opt("linspace", _REQUIRED, "speeds {start, stop, num}"),
    "transient": _Opt("int", 6000, "mesh periods discarded at each speed"),
    "record": _Opt("pint", 1000, "mesh periods analysed"),
    "kick": _Opt("nnfloat", 0.01, "initial offset of u1 / Cr from the equilibrium")})
_MEASURES = ("U1_amp", "V1_amp", "F_mesh_max", "U1_pp", "V1_pp")


def _whirl_plan(sc, opts, params, plan):
    w = opts.get("whirl_sweep")
    if w:
        plan.sweeps["whirl"] = SweepTask(
            ResponsePoint(params, w["transient"], w["record"], 8, w["kick"]), w["Omega1"],
            directions=("up", "down"), continuation=True)


def _whirl_summary(res, onset, threshold=0.05):
    """Up / down sweep of an autonomous case: where a periodic motion is found going up and
    going down, its amplitude and frequency; whether a settled periodic motion persists below
    the linear onset (a subcritical Hopf point) and where the settled up and down motions
    differ (hysteresis). A motion counts as settled when its amplitude changes by less than
    5 % over the record (``amp_trend``)."""
    def settled(r):
        return 0.95 < r.get("amp_trend", 1.0) < 1.05

    up = {v: r for v, r, lab, ok, _ in _sweep_rows(res, "up") if ok}
    down = {v: r for v, r, lab, ok, _ in _sweep_rows(res, "down") if ok}
    per_up = [v for v, r in up.items() if r["amp"] > threshold and settled(r)]
    per_down = [v for v, r in down.items() if r["amp"] > threshold and settled(r)]
    out = {"first_up": min(per_up) if per_up else None,
           "last_down": min(per_down) if per_down else None,
           "max_amp": max((r["amp"] for r in list(up.values()) + list(down.values())),
                          default=float("nan")),
           "spacing": float(np.min(np.diff(sorted(up)))) if len(up) > 1 else float("nan")}
    out["subcritical"] = bool(onset is not None and per_down and min(per_down) < onset)
    hyst = [v for v in up if v in down and settled(up[v]) and settled(down[v])
            and abs(up[v]["amp"] - down[v]["amp"]) > 0.2 * max(up[v]["amp"], down[v]["amp"], threshold)]
    out["hysteresis"] = (min(hyst), max(hyst)) if hyst else None
    near = sorted(((v, r) for v, r in list(up.items()) + list(down.items())
                   if onset is not None and v >= onset and r["amp"] > threshold
                   and math.isfinite(r.get("whirl_ratio", float("nan")))), key=lambda t: t[0])
    out["ratio_near_onset"] = near[0][1]["whirl_ratio"] if near else None
    out["amp_near_onset"] = (near[0][0], near[0][1]["amp"]) if near else None
    out["ratios"] = [(v, r["whirl_ratio"]) for v, r in sorted(down.items())
                     if r["amp"] > threshold and math.isfinite(r.get("whirl_ratio", float("nan")))]
    # a supercritical Hopf point: amplitude ~ a sqrt(Omega1 - onset) close above it
    fit = [(v, r["amp"]) for v, r in list(up.items()) + list(down.items())
           if onset is not None and 0 < v - onset <= 0.003 and r["amp"] > threshold and settled(r)]
    if len(fit) >= 2:
        a = np.array([amp / math.sqrt(v - onset) for v, amp in fit])
        out["sqrt_law"] = (float(np.median(a)), float(np.ptp(a) / np.median(a)), len(fit))
    else:
        out["sqrt_law"] = None
    return out


class Branches(_Kind):
    """Frequency-response diagrams (module docstring)."""

    options = {"Omega1_range": _Opt("range", _REQUIRED, "speed range [lo, hi]"),
               "starts": _Opt("pfloats", None, "speeds the branch is started from (default lo)"),
               "max_period_multiple": _Opt("pint", 2, "deepest period multiple switched onto at flips"),
               "plot": _Opt("strs", ("U1_amp",), "measures plotted", choices=_MEASURES),
               "whirl_sweep": _WHIRL_SWEEP}
    curve_options = {"method": _Opt("str", "continuation", choices=("continuation", "integration")),
                     "linearised": _Opt("bool", False, "eight-coefficient bearings, b = 0 (Fig. 8(a))"),
                     "reference": _Opt("bool", False, "drawn thin as the reference (nominal) curve"),
                     "starts": _Opt("pfloats", None, "this curve's start speeds"),
                     "speeds": _Opt("linspace", None, "integration: speeds {start, stop, num}"),
                     "transient": _Opt("int", 3200, "integration: mesh periods discarded"),
                     "record": _Opt("pint", 640, "integration: mesh periods analysed")}
    paper_keys = ("hopf_Omega1", "hopf_frequency_ratio", "flips", "saddle_nodes",
                  "peak_mesh_force", "critical_speed", "hopf_kind", "stable_window", "hopf_trend")

    def validate(self, path, opts, curves):
        for i, c in enumerate(curves):
            if c.options["method"] == "integration" and not c.options["speeds"]:
                raise ScenarioError(path, f"curve[{i}].speeds", "required with method = \"integration\"")
            if c.options["method"] == "integration" and c.options["linearised"]:
                raise ScenarioError(path, f"curve[{i}].linearised", "only with method = \"continuation\"")

    def plan(self, sc):
        o = sc.study
        lo, _ = o["Omega1_range"]
        plan = Plan()
        for i, c in enumerate(sc.curves):
            co = c.options
            if co["method"] == "integration":
                plan.sweeps[f"curve{i}"] = SweepTask(
                    ResponsePoint(c.params, co["transient"], co["record"]), co["speeds"],
                    directions=("up",), continuation=True)
            else:
                starts = co["starts"] or o["starts"] or (lo,)
                plan.jobs[f"curve{i}"] = Job(job_branches, (c.params, o["Omega1_range"],
                                                            tuple(starts), o["max_period_multiple"],
                                                            co["linearised"]),
                                             f"{sc.name}: {c.label}")
        _whirl_plan(sc, o, sc.curves[0].params, plan)
        return plan

    def finish(self, sc, jobs, sweeps, out_dir, res):
        o = sc.study
        keys = o["plot"]
        fig, axes = _figure(len(keys), 1, (7.5, 2.6 + 2.4 * len(keys)), sharex=True)
        main = None
        failed = []
        nums = res.numbers
        ci = 0
        for i, c in enumerate(sc.curves):
            co = c.options
            color = "0.55" if co["reference"] else _COLORS[ci % len(_COLORS)]
            ci += not co["reference"]
            key = f"curve{i}"
            if co["method"] == "integration":
                sw = sweeps[key]
                if isinstance(sw, JobFailure):
                    failed.append(f"{c.label}: {sw}")
                    continue
                rows = [(v, r) for v, r, lab, ok, _ in _sweep_rows(sw) if ok]
                bad = _failed_points(sw)
                if bad:
                    failed.append(f"{c.label}: {len(bad)} points failed: " + "; ".join(bad[:3]))
                for ax, k in zip(axes[:, 0], keys):
                    ax.plot([v for v, _ in rows], [r[k] for _, r in rows], "o", ms=3.5, mfc="none",
                            color=color, label=f"{c.label} (long-time integration)")
                nums[c.label] = {"integration": [(v, {k: r[k] for k in _MEASURES}) for v, r in rows]}
                res.findings.append(
                    f"**{c.label}** (long-time integration, {len(rows)} speeds, forcing period "
                    f"{'one revolution' if c.params.unbalance1 > 0 else 'T_M'}): max |U1| "
                    f"{_g(min(r['U1_amp'] for _, r in rows) if rows else None)} to "
                    f"{_g(max(r['U1_amp'] for _, r in rows) if rows else None)}; motions "
                    + _label_runs([(v, lab) for v, r, lab, ok, _ in _sweep_rows(sw) if ok]) + ".")
                continue
            d = jobs[key]
            if isinstance(d, JobFailure):
                failed.append(f"{c.label}: {d}")
                continue
            for ax, k in zip(axes[:, 0], keys):
                _plot_branch_data(ax, d, k, color, c.label, thin=co["reference"],
                                  marks=not co["reference"] or len(sc.curves) == 1)
            if main is None and not co["reference"]:
                main = (c, d)
            nums[c.label] = {"bifurcations": d["bifurcations"], "onset": d["onset"],
                             "half_speed": d["half_speed"], "covered": d["covered"],
                             "hopf": _hopf(d), "peak_mesh_force": _peak_force(d)}
            res.findings.append(self._curve_text(c, d, "F_mesh_max" in keys))
        if main is None:                     # only reference curves: the first of them
            main = next(((c, jobs[f"curve{i}"]) for i, c in enumerate(sc.curves)
                         if isinstance(jobs.get(f"curve{i}"), dict)), None)
        whirl = None
        if o.get("whirl_sweep"):
            sw = sweeps["whirl"]
            if isinstance(sw, JobFailure):
                failed.append(f"whirl sweep: {sw}")
            else:
                onset = nums.get(sc.curves[0].label, {}).get("onset")
                whirl = _whirl_summary(sw, onset)
                nums["whirl_sweep"] = whirl
                for br, m, col in (("up", "^", "tab:blue"), ("down", "v", "tab:red")):
                    rows = [(v, r) for v, r, lab, ok, _ in _sweep_rows(sw, br) if ok]
                    for ax, k in zip(axes[:, 0], keys):
                        ax.plot([v for v, _ in rows], [r[k] for _, r in rows], m, ms=4, color=col,
                                mfc="none", label=f"integration, speed {br}")
                res.findings.append(self._whirl_text(whirl, onset))
        for ax, k in zip(axes[:, 0], keys):
            ax.set_ylabel(_YLAB[k])
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("Omega1 = omega1 / omega0")
        axes[0, 0].set_title(sc.title, fontsize=10)
        _bif_legend(axes[0, 0])
        res.figures.append(_save(fig, out_dir, sc.name))
        if failed:
            res.fail("; ".join(failed), partial=bool(main or whirl))
        self._headline(sc, res, main, whirl)

    @staticmethod
    def _curve_text(c, d, mesh_force=False):
        n1 = [b for b in d["bifurcations"] if b["period_multiple"] == 1]
        name = "" if c.label == "this set" else f"**{c.label}**: "
        txt = f"{name}n = 1 branch: {_bifs_text(n1)}"
        h = _hopf(d)
        if h is not None and h.get("frequency_over_Omega1") is not None:
            txt += f" (emerging frequency {_g(h['frequency_over_Omega1'], 3)} Omega1)"
        cov = ", ".join(f"[{_g(a)}, {_g(b)}]" for a, b in d["covered"])
        txt += f"; followed over {cov}"
        higher = [b for b in d["bifurcations"] if b["period_multiple"] > 1]
        subs = [s for s in d["branches"] if s["period_multiple"] > 1]
        if subs:
            txt += (f"; {len(subs)} branch(es) of period 2 T_M or more born at flips, spanning "
                    + ", ".join(f"[{_g(s['lam_min'])}, {_g(s['lam_max'])}]" for s in subs))
            if higher:
                txt += f" ({_bifs_text(higher)} on them)"
        if d["onset"] is not None:
            txt += f"; linearised onset {_g(d['onset'])}"
        win = _stable_window(d)
        if win is not None:
            txt += f"; stable n = 1 window between the last flip and the Hopf: [{_g(win[0])}, {_g(win[1])}]"
        if mesh_force:
            pk = _peak_force(d)
            lo = min((float(np.nanmin(x["rows"]["F_mesh_max"])) for x in d["branches"]
                      if x["period_multiple"] == 1), default=float("nan"))
            if pk is not None:
                txt += (f"; peak mesh force on the stable n = 1 motions {_g(pk[0], 3)} M10/R1 (at "
                        f"{_g(pk[1])}), {_g(h['F_mesh_max'], 3) if h else 'n/a'} at the Hopf point, "
                        f"never below {_g(lo, 3)} on the n = 1 branch")
        if d["errors"]:
            txt += " (" + "; ".join(d["errors"]) + ")"
        return txt + "."

    @staticmethod
    def _whirl_text(w, onset):
        s = (f"**Periodic (whirl) motions by integration** up and down in speed (steps "
             f"{_g(w['spacing'], 2)}): settled periodic motions are found from {_g(w['first_up'])} "
             f"going up and down to {_g(w['last_down'])} going down; linearised onset (Hopf point of "
             f"the constant solutions) {_g(onset)}. ")
        if w["subcritical"]:
            s += ("A settled periodic motion coexists with the stable constant solution below the "
                  "onset: the Hopf point is subcritical, with hysteresis, as in the paper.")
        else:
            s += ("No settled periodic motion persists below the onset at this resolution: the Hopf "
                  "point is not found subcritical here (any hysteresis is narrower than the step)")
            if w["amp_near_onset"] is not None:
                v, a = w["amp_near_onset"]
                s += (f"; the motion grows steeply, to {_g(a, 2)} Cr at {_g(v)}, "
                      f"{_g(v - onset, 2)} above the onset")
            if w["sqrt_law"] is not None:
                a, spread, n = w["sqrt_law"]
                s += (f"; close above the onset the settled amplitudes follow a sqrt(Omega1 - "
                      f"onset) with a = {_g(a, 3)} (spread {_g(100 * spread, 2)} % over {n} speeds), "
                      "the signature of a supercritical Hopf point")
            s += "."
        if w["hysteresis"] is not None:
            s += (f" The settled up and down motions differ over [{_g(w['hysteresis'][0])}, "
                  f"{_g(w['hysteresis'][1])}] (two coexisting periodic motions).")
        s += f" Largest amplitude {_g(w['max_amp'], 3)} Cr (distance from the static position)"
        if w["ratio_near_onset"] is not None:
            s += f"; frequency {_g(w['ratio_near_onset'], 3)} Omega1 just above the onset"
        return s + "."

    def _headline(self, sc, res, main, whirl):
        p = sc.paper
        if main is None:
            return
        c, d = main
        h = _hopf(d)
        tag = sc.title.split(":")[0]
        who = tag if c.label == "this set" else f"{tag}, {c.label}"
        if "hopf_Omega1" in p:
            on = d["onset"]
            extra = (f"{_g(100 * (h['Omega1'] / on - 1), 2)} % above the linear onset {_g(on)}"
                     if h and on else "")
            res.headline.append(Headline(3, f"Hopf point of the periodic branch ({who})",
                                         _g(h["Omega1"]) if h else "not found", _pv(sc, "hopf_Omega1"),
                                         extra))
        if "hopf_frequency_ratio" in p:
            res.headline.append(Headline(4, f"frequency of the emerging motion / Omega1 at the Hopf point ({tag})",
                                         _g(h.get("frequency_over_Omega1"), 3) if h else "not found",
                                         _pv(sc, "hopf_frequency_ratio"), ""))
        flips = sorted(b["Omega1"] for b in d["bifurcations"] if b["kind"] == "flip"
                       and b["period_multiple"] == 1)
        sns = sorted(b["Omega1"] for b in d["bifurcations"] if b["kind"] == "saddle-node"
                     and b["period_multiple"] == 1)
        M20 = f"M20 = {_g(sc.base['torque']['M20'], 5)}"
        if "flips" in p:
            res.headline.append(Headline(8, f"{tag} ({M20})", _g(flips) if flips else "none",
                                         f"{tag}: {_pv(sc, 'flips')}",
                                         "the flips do not disappear at the highest torque in this set"
                                         if flips and "elim" in str(p["flips"]) else "",
                                         group="flip bifurcations of the n = 1 branch, Omega1"))
        if "saddle_nodes" in p:
            res.headline.append(Headline(8.1, f"{tag} ({M20})", _g(sns) if sns else "none",
                                         f"{tag}: {_pv(sc, 'saddle_nodes')}",
                                         _contradicts(p["saddle_nodes"], sns, tag),
                                         group="saddle-node points of the n = 1 branch, Omega1"))
        if "stable_window" in p:
            win = _stable_window(d)
            res.headline.append(Headline(8.2, f"{tag} ({M20})",
                                         f"[{_g(win[0])}, {_g(win[1])}]" if win else "none",
                                         f"{tag}: {_pv(sc, 'stable_window')}",
                                         _contradicts(p["stable_window"], win, tag),
                                         group="stable n = 1 window between the right flip and the Hopf point"))
        if "hopf_trend" in p:
            res.headline.append(Headline(5, M20, _g(h["Omega1"]) if h else "not found",
                                         _pv(sc, "hopf_trend"), "",
                                         group="Hopf point against torque (Fig. 4), Omega1"))
        if "peak_mesh_force" in p:
            pk = _peak_force(d)
            res.headline.append(Headline(12, f"peak mesh force / static value M10/R1 on the stable "
                                         f"periodic motions ({who})",
                                         f"{_g(pk[0], 3)} (at Omega1 = {_g(pk[1])})" if pk else "n/a",
                                         _pv(sc, "peak_mesh_force"), ""))
        if "critical_speed" in p:
            parts = []
            for label, nm in res.numbers.items():
                if isinstance(nm, dict) and "onset" in nm:
                    hh = nm["hopf"]
                    parts.append(f"{label}: onset {_g(nm['onset'])}, Hopf "
                                 f"{_g(hh['Omega1']) if hh else 'none'}")
            res.headline.append(Headline(9, f"critical speed against viscosity ({tag})",
                                         "; ".join(parts), _pv(sc, "critical_speed"), ""))
        if "hopf_kind" in p and whirl is not None:
            law = whirl["sqrt_law"]
            res.headline.append(Headline(6, f"Hopf point of the constant solutions ({tag})",
                                         f"at {_g(d['onset'])} (= linear onset), "
                                         + ("subcritical" if whirl["subcritical"] else
                                            "supercritical: amplitude "
                                            f"{_g(law[0], 3)} sqrt(Omega1 - {_g(d['onset'])}) Cr, no "
                                            "periodic motion below the onset" if law else
                                            "not subcritical at the sweep's resolution "
                                            f"({_g(whirl['spacing'], 2)})")
                                         + (f"; hysteresis over [{_g(whirl['hysteresis'][0])}, "
                                            f"{_g(whirl['hysteresis'][1])}]" if whirl["hysteresis"] else ""),
                                         _pv(sc, "hopf_kind"),
                                         "" if whirl["subcritical"] else
                                         "a difference: no hysteresis; the amplitude rises so steeply "
                                         "that the motion nears the clearance within 0.01 of the onset"))


def _contradicts(paper_text, ours, tag=""):
    """A note when the paper says something vanishes and this set has it."""
    t = str(paper_text).lower()
    if ours and ("elim" in t or "disappear" in t):
        return f"{tag + ': ' if tag else ''}present in this set, a difference from the paper"
    return ""


def _label_runs(pairs):
    """'period-1 0.015-0.03, chaotic 0.031-0.04' from (value, label) in order."""
    out = []
    for v, lab in pairs:
        lab = lab or "?"
        if out and out[-1][0] == lab:
            out[-1][2] = v
        else:
            out.append([lab, v, v])
    return ", ".join(f"{lab} {_g(a)}" + (f"-{_g(b)}" if b != a else "") for lab, a, b in out) or "none"


def _peak_force(d):
    """(max F_mesh_max, Omega1) over the stable points of the n = 1 branches."""
    best = None
    for sub in d["branches"]:
        if sub["period_multiple"] != 1:
            continue
        r = sub["rows"]
        ok = np.asarray(r["stable"], bool) & np.isfinite(r["F_mesh_max"])
        if ok.any():
            i = int(np.argmax(np.where(ok, r["F_mesh_max"], -np.inf)))
            if best is None or r["F_mesh_max"][i] > best[0]:
                best = (float(r["F_mesh_max"][i]), float(r["Omega1"][i]))
    return best


def _stable_window(d):
    """Stable n = 1 interval ending at the (first) Hopf point and starting at the flip
    before it, or None."""
    h = _hopf(d)
    if h is None:
        return None
    flips = [b["Omega1"] for b in d["bifurcations"] if b["kind"] == "flip"
             and b["period_multiple"] == 1 and b["Omega1"] < h["Omega1"]]
    if not flips:
        return None
    return (max(flips), h["Omega1"])


class Campbell(_Kind):
    """Eigenvalues of the linearised model against speed (module docstring)."""

    options = {"Omega1_range": _Opt("range", _REQUIRED, "speed range [lo, hi]"),
               "n_points": _Opt("pint", 200, "speeds of the diagram"),
               "decoupled": _Opt("bool", False, "also the decoupled gears, k_g = c_g = 0 (Fig. 7)"),
               "damping_panel": _Opt("bool", True, "draw the damping ratios (Fig. 5(b))"),
               "torque_scan": _Opt("floats", None, "M20 values: onset against torque, weight balance"),
               "whirl_sweep": _WHIRL_SWEEP}
    paper_keys = ("onset_Omega1", "half_speed", "balance_M20", "onset_vs_torque",
                  "critical_mode", "whirl_frequency_ratio")

    def plan(self, sc):
        o = sc.study
        plan = Plan()
        plan.jobs["campbell"] = Job(job_campbell, (sc.params, o["Omega1_range"], o["n_points"],
                                                   o["decoupled"]), f"{sc.name}: eigenvalues")
        if o["torque_scan"]:
            plan.jobs["torque"] = Job(job_torque_scan, (sc.params, o["torque_scan"], (0.005, 0.4)),
                                      f"{sc.name}: onset against torque")
        _whirl_plan(sc, o, sc.params, plan)
        return plan

    def finish(self, sc, jobs, sweeps, out_dir, res):
        o = sc.study
        d = jobs["campbell"]
        if isinstance(d, JobFailure):
            return res.fail(str(d), partial=False)
        tq = jobs.get("torque")
        whirl = sweeps.get("whirl")
        panels = 1 + o["damping_panel"] + bool(o["torque_scan"])
        fig, axes = _figure(panels, 1, (7.5, 1.5 + 3.3 * panels))
        ax = axes[0, 0]
        Om = d["Omega1"]
        X = np.repeat(Om[:, None], d["freq"].shape[1], axis=1)
        ax.plot(X.ravel(), d["freq"].ravel(), "k.", ms=2, label="coupled, all modes")
        ax.plot(Om, d["freq"][:, 0], "k-", lw=1.3, label="coupled, lowest")
        if o["decoupled"]:
            for gear, col, ls in ((1, "tab:blue", "broken"), (2, "tab:red", "dashed")):
                f = np.where(d["dec_gear"] == gear, d["dec_freq"], np.nan)
                Xd = np.repeat(Om[:, None], f.shape[1], axis=1)
                ax.plot(Xd.ravel(), f.ravel(), ".", color=col, ms=1.6,
                        label=f"gear {gear} alone (k_g = c_g = 0; paper: {ls})")
        ax.plot(Om, 0.5 * Om, "--", color="0.4", label="Omega1 / 2")
        if d["onset"] is not None:
            ax.axvline(d["onset"], color="tab:green", lw=0.8, label=f"onset {d['onset']:.4f}")
        wsum = None
        if whirl is not None and not isinstance(whirl, JobFailure):
            wsum = _whirl_summary(whirl, d["onset"])
            pts = [(v, r["whirl_ratio"] * v) for v, r, lab, ok, _ in _sweep_rows(whirl)
                   if ok and r["amp"] > 0.05 and math.isfinite(r["whirl_ratio"])]
            if pts:
                pts.sort()
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", color="tab:orange", lw=2.5,
                        ms=3, label="frequency of the periodic motions (integration)")
        ax.set_yscale("log")
        ax.set_ylabel("natural frequency |lambda| / omega0")
        ax.set_title(sc.title, fontsize=10)
        ax.legend(fontsize=7, markerscale=3)
        ax.grid(alpha=0.3, which="both")
        k = 1
        if o["damping_panel"]:
            ax = axes[k, 0]
            k += 1
            ax.plot(X.ravel(), d["zeta"].ravel(), "k.", ms=2, label="all oscillatory modes")
            ax.plot(Om, d["zeta"][:, 0], "-", color="tab:blue", lw=1.3, label="lowest mode")
            ax.axhline(0, color="k", lw=0.6)
            if d["onset"] is not None:
                ax.axvline(d["onset"], color="tab:green", lw=0.8)
            ax.set_ylim(-0.3, 1.05)
            ax.set_ylabel("damping ratio -Re lambda / |lambda|")
            ax.legend(fontsize=7, markerscale=3)
            ax.grid(alpha=0.3)
        for a in axes[: k, 0]:
            a.set_xlabel("Omega1 = omega1 / omega0")
        if o["torque_scan"] and isinstance(tq, dict):
            ax = axes[k, 0]
            rows = tq["rows"]
            ax.plot([r["M20"] for r in rows], [r["onset"] if not r["unstable_throughout"] else 0.0
                                              for r in rows], "o-", color="tab:purple")
            ax.axvline(tq["balance_M20"], color="0.4", ls=":", label=f"tooth load = weight of gear 1 "
                       f"(M20 = {tq['balance_M20']:.4f})")
            ax.set_xlabel("M20 (normalised resisting torque, eq. 27)")
            ax.set_ylabel("linearised onset Omega1\n(0: unstable at all speeds)")
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
        res.figures.append(_save(fig, out_dir, sc.name))
        nums = res.numbers
        nums.update({k: d.get(k) for k in ("onset", "half_speed", "onset_frequency", "lowest_at_onset",
                                          "critical_is_lowest", "pinion_load_fraction", "omega0",
                                          "dec_onset", "dec_critical_gear")})
        P = sc.params
        txt = (f"omega0 = {_g(d['omega0'])} rad/s; mean tooth load F = {_g(P.M1.M0 / P.R1)} N; the "
               f"driving-gear bearing carries |m1 g - F| = {_g(d['pinion_load_fraction'], 3)} m1 g.")
        res.findings.append(txt)
        if d["onset"] is not None:
            ratio = d["lowest_at_onset"] / (0.5 * d["onset"])
            nums["onset_ratio"] = ratio
            res.findings.append(
                f"Linearised onset of instability (a damping ratio through zero): Omega1 = "
                f"{_g(d['onset'])}; the critical mode {'is' if d['critical_is_lowest'] else 'is not'} "
                f"the lowest; its frequency there is {_g(d['onset_frequency'])} = "
                f"{_g(d['onset_frequency'] / d['onset'], 3)} Omega1; lowest natural frequency / "
                f"(Omega1/2) = {_g(ratio, 3)}; the Omega1/2 line meets the lowest frequency at "
                f"{_g(d['half_speed'])}. Journal eccentricities at the onset: "
                f"{_g(d['eccentricities_at_onset'], 3)}.")
        else:
            res.findings.append("The linearised model is stable over the whole range.")
        if o["decoupled"]:
            res.findings.append(
                f"Decoupled gears (k_g = c_g = 0): the onset is {_g(d.get('dec_onset'))}, set by gear "
                f"{d.get('dec_critical_gear', '?')}'s bearing.")
        if o["torque_scan"]:
            if isinstance(tq, JobFailure):
                res.fail(f"torque scan: {tq}")
            else:
                nums["balance_M20"] = tq["balance_M20"]
                nums["torque_scan"] = tq["rows"]
                rows = "; ".join(
                    f"M20 = {_g(r['M20'])}: " + ("unstable at all speeds" if r["unstable_throughout"]
                                                  else _g(r["onset"]))
                    for r in tq["rows"])
                res.findings.append(
                    f"Torque at which the mean tooth load on the driving gear equals its weight, "
                    f"from the equilibrium (bearing-1 load m1 g - F = 0): M20 = "
                    f"{tq['balance_M20']:.6f} (m1 g / (k0 Cr) = {tq['weight_over_k0Cr']:.6f}, k0 was "
                    f"chosen for this). Linearised onset against torque: {rows}.")
        if wsum is not None:
            nums["whirl_sweep"] = wsum
            if wsum["ratios"]:
                r = wsum["ratios"]
                lo = min(r, key=lambda t: t[1])
                mid = (f", falling to {_g(lo[1], 3)} Omega1 at {_g(lo[0])}, then"
                       if r[0] != lo != r[-1] else ",")
                res.findings.append(
                    f"Frequency of the periodic (whirl) motions, by integration (thick curve): "
                    f"{_g(r[0][1], 3)} Omega1 at {_g(r[0][0])}{mid} {_g(r[-1][1], 3)} Omega1 at "
                    f"{_g(r[-1][0])}.")
        elif whirl is not None:
            res.fail(f"whirl sweep: {whirl}")
        self._headline(sc, res, d, tq if isinstance(tq, dict) else None, wsum)

    def _headline(self, sc, res, d, tq, wsum):
        p = sc.paper
        tag = sc.title.split(":")[0]
        if "onset_Omega1" in p:
            res.headline.append(Headline(1, f"linearised onset of instability, Omega1 ({tag})",
                                         _g(d["onset"]), _pv(sc, "onset_Omega1"),
                                         f"driving-gear bearing load only {_g(d['pinion_load_fraction'], 3)} "
                                         "m1 g at the nominal torque (physics-notes section 4)"))
        if "half_speed" in p and d["onset"] is not None:
            res.headline.append(Headline(2, f"lowest natural frequency at the onset / (Omega1/2) ({tag})",
                                         f"{_g(res.numbers['onset_ratio'], 3)} (Omega1/2 meets it at "
                                         f"{_g(d['half_speed'])})", _pv(sc, "half_speed"), ""))
        if "critical_mode" in p:
            lowest = bool(d.get("critical_is_lowest"))
            res.headline.append(Headline(2.5, f"critical mode at the onset ({tag})",
                                         ("the lowest" if lowest else "not the lowest")
                                         + f" (onset {_g(d['onset'])}, Omega1/2 meets "
                                         f"the lowest frequency at {_g(d['half_speed'])})",
                                         _pv(sc, "critical_mode"),
                                         "a difference: still the lowest mode in this set"
                                         if lowest and "not" in str(p["critical_mode"]) else ""))
        if tq is not None and "balance_M20" in p:
            res.headline.append(Headline(7, "torque at which the tooth load balances the weight of gear 1 "
                                         "(from the equilibrium)", f"{tq['balance_M20']:.4f}",
                                         _pv(sc, "balance_M20"),
                                         "by construction: k0 = m1 g / (0.0163 Cr) (the paper prints no k0)"))
        if tq is not None and "onset_vs_torque" in p:
            rows = tq["rows"]
            txt = ", ".join(f"{_g(r['M20'], 3)}: " + ("unstable at all speeds" if r["unstable_throughout"]
                                                       else _g(r["onset"], 3)) for r in rows)
            on = [r for r in rows if not r["unstable_throughout"] and r["onset"] is not None]
            lowest = min(on, key=lambda r: r["onset"]) if on else None
            res.headline.append(Headline(7.1, "linearised onset against M20", txt,
                                         _pv(sc, "onset_vs_torque"),
                                         "lowest at the weight-balance torque (unloaded driving-gear "
                                         "bearing), rising both ways: the paper's trend"
                                         if lowest and abs(lowest["M20"] - tq["balance_M20"]) < 0.002 else ""))
        if wsum is not None and "whirl_frequency_ratio" in p:
            res.headline.append(Headline(4.5, f"frequency of the periodic branch / Omega1 near its Hopf "
                                         f"point ({tag})", _g(wsum["ratio_near_onset"], 3),
                                         _pv(sc, "whirl_frequency_ratio"), ""))


class Orbits(_Kind):
    """Orbits by long-time integration (module docstring)."""

    options = {"Omega1": _Opt("pfloats", _REQUIRED, "speeds of the orbits"),
               "expect": _Opt("strs", None, "expected motion per speed (period-n, quasi-periodic, chaotic)"),
               "transient": _Opt("int", 3000, "mesh periods discarded"),
               "section_points": _Opt("pint", 256, "stroboscopic points (mesh periods recorded)"),
               "record": _Opt("pint", 64, "mesh periods of orbit drawn"),
               "samples": _Opt("pint", 32, "samples per mesh period"),
               "branch": _Opt("table", None, "continuation across the range", sub={
                   "Omega1_range": _Opt("range", _REQUIRED),
                   "max_period_multiple": _Opt("pint", 2)}),
               "diagram": _Opt("table", None, "bifurcation diagram (sweep up in speed)", sub={
                   "Omega1": _Opt("linspace", _REQUIRED), "transient": _Opt("int", 1000),
                   "points": _Opt("pint", 128)})}
    paper_keys = ("cascade", "orbit_speeds", "whirl")

    def validate(self, path, opts, curves):
        e = opts["expect"]
        if e is not None and len(e) != len(opts["Omega1"]):
            raise ScenarioError(path, "study.expect", f"one entry per speed ({len(opts['Omega1'])})")

    def plan(self, sc):
        o = sc.study
        plan = Plan()
        plan.sweeps["orbits"] = SweepTask(
            ResponsePoint(sc.params, o["transient"], o["section_points"], o["samples"], 0.0, True),
            o["Omega1"], continuation=False)
        if o["branch"]:
            b = o["branch"]
            plan.jobs["branch"] = Job(job_branches, (sc.params, b["Omega1_range"],
                                                     (b["Omega1_range"][0],), b["max_period_multiple"],
                                                     False), f"{sc.name}: continuation")
        if o["diagram"]:
            from .sweep import GearPair5Point
            dg = o["diagram"]
            plan.sweeps["diagram"] = SweepTask(
                GearPair5Point("Omega1", sc.params, n_points=dg["points"], transient=dg["transient"]),
                dg["Omega1"], directions=("up",), continuation=True)
        return plan

    def finish(self, sc, jobs, sweeps, out_dir, res):
        o = sc.study
        sw = sweeps["orbits"]
        if isinstance(sw, JobFailure):
            return res.fail(f"orbits: {sw}", partial=False)
        rows = sorted(_sweep_rows(sw), key=lambda r: r[0])
        n = len(rows)
        dg = sweeps.get("diagram")
        have_dg = dg is not None and not isinstance(dg, JobFailure)
        ncol = min(n, 3)
        nrow = -(-n // ncol) + have_dg
        fig = _figure(1, 1, (3.2 * ncol + 0.5, 3.1 * nrow + 0.4))[0]
        fig.clf()
        gs = fig.add_gridspec(nrow, ncol)
        th = np.linspace(0, 2 * np.pi, 361)
        s = o["samples"]
        out_rows = []
        exp = dict(zip(o["Omega1"], o["expect"] or [None] * n))
        for i, (v, r, lab, ok, err) in enumerate(rows):
            ax = fig.add_subplot(gs[i // ncol, i % ncol])
            if ok:
                U, V = r["U"][-o["record"] * s - 1:], r["V"][-o["record"] * s - 1:]
                ax.plot(U, V, lw=0.6, color="tab:blue")
                if lab.startswith("period-") or o["record"] <= 64:
                    # the stroboscopic points at t = k T_M: n of them on a period-n orbit
                    ax.plot(U[::s], V[::s], ".", color="tab:red", ms=4)
                ax.ticklabel_format(useOffset=False)
                ax.locator_params(nbins=5)
                if max(np.ptp(U), np.ptp(V)) > 0.8:          # a whirl: show the clearance
                    ax.plot(np.cos(th), np.sin(th), color="0.7", lw=0.6)
                    ax.set_aspect("equal", adjustable="box")
                ax.margins(0.08)
                ax.set_title(f"Omega1 = {v:g}: {lab}", fontsize=9)
            else:
                ax.text(0.5, 0.5, f"Omega1 = {v:g}\nFAILED", ha="center", transform=ax.transAxes)
            ax.set_xlabel("U1 = u1/Cr", fontsize=8)
            ax.set_ylabel("V1 = v1/Cr", fontsize=8)
            ax.tick_params(labelsize=7)
            out_rows.append({"Omega1": v, "label": lab if ok else "failed", "expected": exp.get(v),
                             "ecc_max": r.get("ecc_max") if ok else None,
                             "amp": r.get("amp") if ok else None,
                             "radius": r.get("radius") if ok else None,
                             "whirl_ratio": r.get("whirl_ratio") if ok else None,
                             # a whirl only when that line dominates the motion
                             "whirl": bool(ok and r.get("whirl_fraction", 0) > 0.5),
                             "F_mesh_max": r.get("F_mesh_max") if ok else None, "error": err})
        if have_dg:
            ax = fig.add_subplot(gs[nrow - 1, :])
            xs, ys = [], []
            for rec in dg.records:
                if rec.ok and rec.points is not None:
                    xs.append(np.full(rec.points.shape[0], rec.value))
                    ys.append(rec.points[:, 0])
            if xs:
                ax.plot(np.concatenate(xs), np.concatenate(ys), ".", ms=1.2, color="tab:blue")
            for v in o["Omega1"]:
                ax.axvline(v, color="0.75", lw=0.6)
            ax.set_xlabel("Omega1 (sweep up, continuation)")
            ax.set_ylabel("U1 at t = k T_M")
            ax.grid(alpha=0.3)
        fig.suptitle(sc.title, fontsize=10)
        res.figures.append(_save(fig, out_dir, sc.name))
        nums = res.numbers
        nums["orbits"] = out_rows
        txt = "; ".join(
            f"{_g(r['Omega1'])}: {r['label']}" + (f" (expected {r['expected']})" if r["expected"] and
                                                  r["expected"] != r["label"] else "")
            + (f", max eccentricity {_g(r['ecc_max'], 3)}" if r["ecc_max"] is not None else "")
            + (f", whirl at {_g(r['whirl_ratio'], 3)} of the spin frequency" if r["whirl"] else "")
            for r in out_rows)
        res.findings.append(f"Orbits of the driving-gear centre after {o['transient']} mesh periods, "
                            f"classified from {o['section_points']} stroboscopic points at T_M: {txt}.")
        mism = [r for r in out_rows if r["expected"] and r["expected"] != r["label"]]
        nums["expected_ok"] = not mism
        bad = [r for r in out_rows if r["label"] == "failed"]
        if bad:
            res.fail("; ".join(f"Omega1 = {_g(r['Omega1'])}: {r['error']}" for r in bad),
                     partial=len(bad) < len(out_rows))
        br = jobs.get("branch")
        if isinstance(br, dict):
            nums["branch"] = br
            flips = {}
            for b in br["bifurcations"]:
                if b["kind"] == "flip":
                    flips.setdefault(b["period_multiple"], []).append(b["Omega1"])
            nums["flips"] = {k: sorted(v) for k, v in flips.items()}
            c = self.cascade(br)
            nums["cascade"] = c
            txt = (f"Continuation over [{_g(br['covered'][0][0])}, {_g(br['covered'][0][1])}]: "
                   + _bifs_text(br["bifurcations"], 1) + " on the n = 1 branch")
            for k in sorted(flips):
                if k > 1:
                    txt += f"; flips of the period-{k} branches at {_g(sorted(flips[k]))}"
            if c["steps"]:
                txt += "; cascade " + ", ".join(f"{k} at {_g(v)}" for k, v in c["steps"].items())
            for a, b, k in c["bubbles"]:
                txt += f"; a period-{k} bubble over [{_g(a)}, {_g(b)}] that closes again"
            if c.get("feigenbaum") is not None:
                txt += (f"; the doubling intervals shrink by {_g(c['feigenbaum'], 3)} "
                        "(Feigenbaum's limit 4.67)")
            res.findings.append(txt + ".")
        elif isinstance(br, JobFailure):
            res.fail(f"continuation: {br}")
        if have_dg:
            labs = [(r.value, r.label) for r in dg.records]
            nums["diagram"] = labs
            chaos = [v for v, lab in labs if lab == "chaotic"]
            nums["first_chaos"] = min(chaos) if chaos else None
            res.findings.append("Bifurcation diagram (sweep up with continuation): " + _label_runs(labs) + ".")
        elif isinstance(dg, JobFailure):
            res.fail(f"diagram: {dg}")
        self._headline(sc, res)

    @staticmethod
    def cascade(br):
        """The period-doubling cascade of a job_branches result: for each step k -> 2k the
        flip where the period-2k branch that carries the cascade on (the one with flips of
        its own) is born, after the previous step; the last step from the flips of the
        period-k branch when no period-2k branch was followed. Branches of period 2k that
        rejoin without flips of their own are doubling bubbles, listed apart."""
        subs = br["branches"]
        own = {s["label"]: sorted(b["Omega1"] for b in br["bifurcations"]
                                  if b["kind"] == "flip" and b["branch"] == s["label"]) for s in subs}
        steps, bubbles, last, k = {}, [], 0.0, 1
        while True:
            kids = [s for s in subs if s["period_multiple"] == 2 * k and s["rows"]["Omega1"][0] > last]
            if kids:
                cont = [s for s in kids if own[s["label"]]]
                pick = min(cont or kids, key=lambda s: s["rows"]["Omega1"][0])
                bubbles += [(s["lam_min"], s["lam_max"], 2 * k) for s in kids
                            if s is not pick and not own[s["label"]]]
                at = float(pick["rows"]["Omega1"][0])
            else:
                fl = [f for s in subs if s["period_multiple"] == k for f in own[s["label"]] if f > last]
                if not fl:
                    break
                at = min(fl)
            steps[f"{k}->{2 * k}"] = at
            last, k = at, 2 * k
        v = list(steps.values())
        feig = (v[1] - v[0]) / (v[2] - v[1]) if len(v) >= 3 and v[2] > v[1] else None
        return {"steps": steps, "bubbles": bubbles, "feigenbaum": feig}

    def _headline(self, sc, res):
        nums, p = res.numbers, sc.paper
        tag = sc.title.split(":")[0]
        if "cascade" in p:
            c = nums.get("cascade", {}).get("steps", {})
            txt = ", ".join(f"{k} at {_g(v)}" for k, v in c.items()) or "not computed"
            if nums.get("first_chaos") is not None:
                txt += f"; chaos from {_g(nums['first_chaos'])}"
            res.headline.append(Headline(10, f"period-doubling cascade, Omega1 ({tag})", txt,
                                         _pv(sc, "cascade") if not isinstance(p["cascade"], list)
                                         else f"{_g(p['cascade'][0])}-{_g(p['cascade'][-1])}",
                                         "at lower speed, with everything else, in this set"))
        if "orbit_speeds" in p:
            txt = ", ".join(f"{_g(r['Omega1'])} {r['label']}" for r in nums["orbits"])
            res.headline.append(Headline(11, f"orbits at the speeds of {tag} (period 1, 2, 4, 8, chaos)",
                                         txt, ", ".join(_g(x) for x in p["orbit_speeds"])
                                         if isinstance(p["orbit_speeds"], list) else str(p["orbit_speeds"]),
                                         "all as expected" if nums.get("expected_ok") else
                                         "differs from the expectation"))
        if "whirl" in p:
            big = [r for r in nums["orbits"] if r["amp"] is not None and r["whirl"]]
            if big:
                r = max(big, key=lambda r: r["Omega1"])
                res.headline.append(Headline(11.5, f"motion above the Hopf point ({tag})",
                                             f"whirl of radius {_g(r['radius'], 3)} Cr about its centre "
                                             f"(max eccentricity {_g(r['ecc_max'], 3)}) at "
                                             f"{_g(r['whirl_ratio'], 3)} of the spin frequency, Omega1 = "
                                             f"{_g(r['Omega1'])}; peak mesh force "
                                             f"{_g(r['F_mesh_max'], 3)} M10/R1",
                                             _pv(sc, "whirl"), ""))


class SixVsFive(_Kind):
    """Fig. 3: six- against five-DOF model with a speed-dependent load (module docstring)."""

    options = {"alpha": _Opt("floats", _REQUIRED, "alpha values of eq. (27), > 0"),
               "Omega1": _Opt("linspace", _REQUIRED, "mean speeds {start, stop, num}"),
               "transient": _Opt("int", 1500, "mesh periods discarded"),
               "record": _Opt("pint", 500, "mesh periods analysed")}
    paper_keys = ("coincide",)

    def validate(self, path, opts, curves):
        if any(a <= 0 for a in opts["alpha"]):
            raise ScenarioError(path, "study.alpha", "values > 0 (alpha = 0 leaves the free "
                                "rotation of the six-DOF model without a steady speed)")

    def plan(self, sc):
        o = sc.study
        M20 = sc.base["torque"]["M20"]
        plan = Plan()
        for a in o["alpha"]:
            plan.sweeps[f"alpha={a:g}"] = SweepTask(
                SixFivePoint(sc.params, M20, a, o["transient"], o["record"]), o["Omega1"],
                continuation=False)
        return plan

    def finish(self, sc, jobs, sweeps, out_dir, res):
        fig, axes = _figure(2, 1, (7.5, 7.0), sharex=True)
        failed, worst = [], []
        for i, (key, sw) in enumerate(sweeps.items()):
            col = _COLORS[(i + 1) % len(_COLORS)]
            if isinstance(sw, JobFailure):
                failed.append(f"{key}: {sw}")
                continue
            rows = sorted([(v, r) for v, r, lab, ok, _ in _sweep_rows(sw) if ok], key=lambda t: t[0])
            bad = _failed_points(sw)
            if bad:
                failed.append(f"{key}: {len(bad)} points failed: " + "; ".join(bad[:3]))
            x = [v for v, _ in rows]
            for ax, q in zip(axes[:, 0], ("U1", "V1")):
                ax.plot(x, [r[f"{q}_5"] for _, r in rows], "-", color=col, lw=1.2,
                        label=f"{key}: five-DOF (eq. 18)")
                ax.plot(x, [r[f"{q}_6"] for _, r in rows], "o", color=col, ms=4, mfc="none",
                        label=f"{key}: six-DOF (eq. 12)")
            if rows:
                dU = max(abs(r["U1_6"] - r["U1_5"]) for _, r in rows)
                dV = max(abs(r["V1_6"] - r["V1_5"]) for _, r in rows)
                dw = max(abs(r["speed_ratio"] - 1) for _, r in rows)
                med = float(np.median([abs(r["U1_6"] - r["U1_5"]) for _, r in rows]))
                labels = {v: lab for v, r, lab, ok, _ in _sweep_rows(sw) if ok}
                worst_at = max(rows, key=lambda t: abs(t[1]["U1_6"] - t[1]["U1_5"]))[0]
                worst.append((key, dU, dV, med, dw, worst_at, labels.get(worst_at, "")))
                res.numbers[key] = {"max_dU1": dU, "max_dV1": dV, "median_dU1": med,
                                    "max_speed_dev": dw, "points": len(rows)}
        for ax, q in zip(axes[:, 0], ("U1", "V1")):
            ax.set_ylabel(f"max |{q}| ({q[0].lower()}1 / Cr)")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, ncol=2)
        axes[0, 0].set_title(sc.title, fontsize=10)
        axes[1, 0].set_xlabel("mean speed Omega1 = omega1 / omega0")
        res.figures.append(_save(fig, out_dir, sc.name))
        for key, dU, dV, med, dw, at, lab in worst:
            res.findings.append(
                f"**{key}** (M10 = M20 + alpha Omega2^2 makes each speed steady): six- and five-DOF "
                f"max |U1| differ by at most {_g(dU, 2)} Cr (median {_g(med, 2)}; largest at Omega1 = "
                f"{_g(at)}, where the five-DOF motion is {lab or 'unclassified'}), max |V1| by "
                f"{_g(dV, 2)} Cr; the six-DOF mean speed stays within {_g(dw, 2)} of the set speed.")
        if failed:
            res.fail("; ".join(failed), partial=bool(worst))
        if worst and "coincide" in sc.paper:
            med = max(w[3] for w in worst)
            res.headline.append(Headline(15, "six-DOF (free rotation) against five-DOF model, alpha > 0 "
                                         "(Fig. 3)", f"max |U1| agree to a median {_g(med, 2)} Cr, at worst "
                                         f"{_g(max(w[1] for w in worst), 2)} Cr", _pv(sc, "coincide"),
                                         "the largest differences are in irregular (chaotic or "
                                         "quasi-periodic) ranges, where a long-time maximum is not unique"))


def job_train_onset(gyroscopic, Omega1_values):
    """Linear stability of the reduced train against speed: largest real part of the
    eigenvalues (normalised) other than the zero pair of the free rotation."""
    from scipy import linalg

    from .train import ReducedTrain, TrainParams

    m = ReducedTrain(TrainParams(gyroscopic=gyroscopic))
    w0 = m.params.gear.omega0
    out = []
    for Om in Omega1_values:
        M, C, K = m.linearised(Om * w0)
        n = M.shape[0]
        Mi = np.linalg.inv(M)
        lam = linalg.eigvals(np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])) / w0
        lam = lam[np.abs(lam) > 1e-4]
        i = int(np.argmax(lam.real))
        out.append((float(Om), float(lam[i].real), float(abs(lam[i].imag))))
    onset = None
    for (a, ga, _), (b, gb, _) in zip(out[:-1], out[1:]):
        if ga < 0 <= gb:
            onset = a + (b - a) * (-ga) / (gb - ga)
            break
    return {"growth": out, "onset": onset}


class TrainModes(_Kind):
    """Table 1: reduced against complete natural frequencies (module docstring)."""

    options = {"Omega1": _Opt("pfloat", 0.207, "speed of the table"),
               "n_modes": _Opt("pints", (3, 5, 7), "kept elastic modes per component (the paper: 5)"),
               "n_report": _Opt("pint", 18, "frequencies listed"),
               "n_compare": _Opt("pint", 14, "lowest frequencies compared (the paper: 14)")}
    paper_keys = ("table1_complete", "table1_reduced", "agreement")

    def plan(self, sc):
        o = sc.study
        nm = tuple(sorted(set(o["n_modes"]) | {5}))
        return Plan(jobs={"modes": Job(job_train_modes, (o["Omega1"], nm, o["n_report"]),
                                       f"{sc.name}: natural frequencies")})

    def finish(self, sc, jobs, sweeps, out_dir, res):
        o = sc.study
        d = jobs["modes"]
        if isinstance(d, JobFailure):
            return res.fail(str(d), partial=False)
        five = d[5]
        pc = sc.paper.get("table1_complete") or []
        pr = sc.paper.get("table1_reduced") or []
        k = o["n_compare"]
        fig, axes = _figure(1, 2, (10, 4.2))
        ax = axes[0, 0]
        modes = five["mode"]
        ax.plot(modes, five["complete"], "ks", mfc="none", label="ours: complete")
        ax.plot(modes, five["reduced"], "k+", ms=9, label="ours: reduced (5 modes)")
        if pc:
            ax.plot(np.arange(1, len(pc) + 1), pc, "o", color="tab:red", mfc="none", label="paper: complete")
            ax.plot(np.arange(1, len(pr) + 1), pr, "x", color="tab:red", label="paper: reduced")
        ax.set_xlabel("mode")
        ax.set_ylabel("natural frequency / omega0")
        ax.set_title(f"natural frequencies at Omega1 = {o['Omega1']:g}", fontsize=10)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        ax = axes[0, 1]
        acc = {}
        for n, r in sorted(d.items()):
            rd = np.abs(np.asarray(r["rel_diff"], float))
            ax.semilogy(r["mode"], np.maximum(rd, 1e-12), "o-", ms=3, label=f"ours: {n} modes "
                        f"({r['n_dof_reduced']} DOF)")
            acc[n] = float(rd[:k].max())
        if pc and pr:
            m = min(len(pc), len(pr))
            prd = [abs(pr[i] / pc[i] - 1) if pc[i] else 0.0 for i in range(m)]
            ax.semilogy(np.arange(1, m + 1), np.maximum(prd, 1e-12), "x--", color="tab:red",
                        label="paper (3 digits printed)")
            acc["paper"] = max(prd[:k])
        ax.axvline(k + 0.5, color="0.5", ls=":")
        ax.set_xlabel("mode")
        ax.set_ylabel("|reduced / complete - 1|")
        ax.set_ylim(1e-10, 1)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
        fig.suptitle(sc.title, fontsize=10)
        res.figures.append(_save(fig, out_dir, sc.name))
        res.numbers.update({"accuracy": acc, "complete": np.asarray(five["complete"]),
                            "reduced": np.asarray(five["reduced"]),
                            "n_dof": (five["n_dof_complete"], five["n_dof_reduced"])})
        lines = ["| mode | ours: complete | ours: reduced | paper: complete | paper: reduced |",
                 "| --- | --- | --- | --- | --- |"]
        for i in range(len(modes)):
            lines.append(f"| {modes[i]} | {five['complete'][i]:.4f} | {five['reduced'][i]:.4f} | "
                         f"{pc[i] if i < len(pc) else '':} | {pr[i] if i < len(pr) else ''} |")
        res.findings.append(
            f"Complete model {five['n_dof_complete']} DOF, reduced {five['n_dof_reduced']} DOF (3 rigid-body "
            f"+ 5 elastic + 5 boundary per component, as the paper). Lowest {k} frequencies: largest "
            f"relative difference " + ", ".join(f"{_g(v, 2)} with {n} kept modes" for n, v in acc.items()
                                                if n != "paper")
            + (f" (paper's printed table: {_g(acc['paper'], 2)})" if "paper" in acc else "")
            + ": the accuracy is set by the number of kept modes. Side by side (normalised by omega0 of "
            "the gear pair; the zero is the free rotation of the train):\n\n" + "\n".join(lines))
        res.headline.append(Headline(13, f"Table 1: lowest {k} frequencies, reduced (26 DOF) against "
                                     "complete", f"within {_g(acc[5], 2)} (3 / 5 / 7 kept modes: "
                                     + " / ".join(_g(acc.get(n), 2) for n in (3, 5, 7) if n in acc) + ")",
                                     f"within {_g(acc.get('paper'), 2)} (\"negligible\")",
                                     "the frequencies themselves differ: the train geometry is not "
                                     "printed (ours: gearfmu.shaft.TrainGeometry)"))


class TrainResponse(_Kind):
    """Fig. 10: response of the reduced and complete train (module docstring)."""

    options = {"Omega1": _Opt("pfloats", _REQUIRED, "speeds"),
               "transient": _Opt("int", 800, "mesh periods of the reduced train from its static state"),
               "settle": _Opt("int", 4, "mesh periods both models run from the common state first"),
               "record": _Opt("pint", 64, "mesh periods compared (one whirl cycle is about 64)"),
               "whirl_record": _Opt("pint", 256, "mesh periods of the reduced run for the whirl ratio"),
               "n_modes": _Opt("pint", 5, "kept modes of the reduced train"),
               "gyroscopic": _Opt("bool", True, "also the reduced train with gyroscopics (curve 3)")}
    paper_keys = ("identical", "gyroscopic")

    def plan(self, sc):
        o = sc.study
        plan = Plan()
        common = (o["n_modes"], o["transient"], o["settle"], o["record"], o["whirl_record"])
        plan.sweeps["both"] = SweepTask(TrainPoint(False, True, *common), o["Omega1"],
                                        continuation=False)
        if o["gyroscopic"]:
            plan.sweeps["gyro"] = SweepTask(TrainPoint(True, False, *common), o["Omega1"],
                                            continuation=False)
        grid = tuple(float(x) for x in np.linspace(0.01, 0.2, 39))
        plan.jobs["onset"] = Job(job_train_onset, (False, grid), f"{sc.name}: train stability")
        if o["gyroscopic"]:
            plan.jobs["onset_gyro"] = Job(job_train_onset, (True, grid), f"{sc.name}: train stability, gyro")
        return plan

    def finish(self, sc, jobs, sweeps, out_dir, res):
        both = sweeps["both"]
        if isinstance(both, JobFailure):
            return res.fail(str(both), partial=False)
        rows = sorted([(v, r) for v, r, lab, ok, _ in _sweep_rows(both) if ok], key=lambda t: t[0])
        gy = sweeps.get("gyro")
        grows = (sorted([(v, r) for v, r, lab, ok, _ in _sweep_rows(gy) if ok], key=lambda t: t[0])
                 if gy is not None and not isinstance(gy, JobFailure) else [])
        fig, axes = _figure(1, 2, (11, 4.3))
        x = [v for v, _ in rows]
        for ax, q, title in ((axes[0, 0], "overall", "(a) overall lateral displacement"),
                             (axes[0, 1], "dynamic", "(b) deviation from the static position")):
            ax.plot(x, [r[f"{q}_r"] for _, r in rows], "o-", color="tab:blue", label="1: reduced (26 DOF)")
            ax.plot(x, [r[f"{q}_c"] for _, r in rows], "x--", color="k", ms=8,
                    label="2: complete (170 DOF)")
            if grows:
                ax.plot([v for v, _ in grows], [r[f"{q}_r"] for _, r in grows], "s:", color="tab:orange",
                        mfc="none", label="3: reduced with gyroscopics")
            ax.set_title(title, fontsize=9)
            ax.set_xlabel("Omega1 = omega1 / omega0")
            ax.set_ylabel("max |(u1, v1)| / Cr" if q == "overall" else "max |(u1, v1) - static| / Cr")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.suptitle(sc.title, fontsize=10)
        res.figures.append(_save(fig, out_dir, sc.name))
        if rows:
            rel = max(abs(r["dynamic_c"] / r["dynamic_r"] - 1) for _, r in rows if r["dynamic_r"] > 0)
            relo = max(abs(r["overall_c"] / r["overall_r"] - 1) for _, r in rows if r["overall_r"] > 0)
            res.numbers.update({"rows": [(v, {k: r[k] for k in ("overall_r", "overall_c", "dynamic_r",
                                                               "dynamic_c", "whirl_r")})
                                         for v, r in rows], "max_rel_diff": rel, "max_rel_diff_overall": relo})
            res.findings.append(
                f"Reduced and complete train at {len(rows)} speeds, compared over the same "
                f"{sc.study['record']} mesh periods from the same state: the overall and the dynamic "
                f"displacement of the driving gear differ by at most {_g(100 * relo, 2)} % and "
                f"{_g(100 * rel, 2)} %; the motion is a whirl at "
                + ", ".join(f"{_g(r['whirl_r'], 3)}" + ("" if r.get("whirl_forward") else " (backward)")
                            for _, r in rows) + " of the spin frequency (forward unless marked) at "
                "Omega1 = " + _g(x) + ".")
        on = jobs.get("onset")
        if isinstance(on, dict):
            res.numbers["train_onset"] = on["onset"]
            txt = f"The linearised reduced train loses stability at Omega1 = {_g(on['onset'])}"
            og = jobs.get("onset_gyro")
            if isinstance(og, dict):
                res.numbers["train_onset_gyro"] = og["onset"]
                txt += f" ({_g(og['onset'])} with gyroscopics)"
            res.findings.append(txt + " (the flexible shafts lower it below the rigid gear pair's 0.0729): "
                                "above it the response is oil whirl, of near-clearance amplitude at the "
                                "higher speeds.")
        if grows and rows:
            common = {v: r for v, r in grows}
            d = [abs(common[v]["dynamic_r"] / r["dynamic_r"] - 1) for v, r in rows if v in common and r["dynamic_r"]]
            if d:
                res.numbers["gyro_effect"] = max(d)
                res.findings.append(f"Gyroscopics change the dynamic displacement by up to {_g(100 * max(d), 2)} %.")
        bad = _failed_points(both) + (_failed_points(gy) if gy is not None and not isinstance(gy, JobFailure) else [])
        if bad or isinstance(gy, JobFailure):
            res.fail("; ".join(bad + ([f"gyroscopic: {gy}"] if isinstance(gy, JobFailure) else [])),
                     partial=bool(rows))
        if rows and "identical" in sc.paper:
            res.headline.append(Headline(14, "Fig. 10: reduced against complete train response",
                                         f"dynamic displacement within {_g(100 * res.numbers['max_rel_diff'], 2)} %",
                                         _pv(sc, "identical"),
                                         "the complete train starts from the reduced train's settled state "
                                         "(mapped exactly): the complete model alone would need far longer runs"))


#: the study kinds of the scenario format, by ``[study] kind``
KINDS = {"branches": Branches(), "campbell": Campbell(), "orbits": Orbits(),
         "six_vs_five": SixVsFive(), "train_modes": TrainModes(), "train_response": TrainResponse()}


# ==========================================================================================
# the reproduction and its report
# ==========================================================================================
@dataclass
class Reproduction:
    """Outcome of :func:`reproduce`.

    Attributes
    ----------
    results : dict
        Scenario name -> :class:`StudyResult`, in report order.
    report : Path
        ``report.md``.
    wall_time : float
        Seconds, loading to report.
    command : str
        The command line equivalent of the call.
    quick : bool
    """

    results: dict
    report: Path
    wall_time: float
    command: str
    quick: bool = False

    @property
    def failed(self) -> list:
        """Names of the scenarios marked FAILED."""
        return [n for n, r in self.results.items() if r.status == "FAILED"]


def _command(out, only, quick):
    cmd = f"gearfmu reproduce --out {out}"
    if only:
        cmd += " --only " + " ".join(only)
    if quick:
        cmd += " --quick"
    return cmd


def reproduce(out="docs/report", only=None, quick: bool = False, *, scenario_dir=None,
              scheduler=None, progress: bool = True) -> Reproduction:
    """Run the scenarios of ``scenario_dir`` (default ``scenarios/paper/``) and write
    ``out/report.md`` with the figures beside it.

    Parameters
    ----------
    out : path
        Report directory (created). Only ``report.md`` and ``<scenario>.png`` are written.
    only : list of str, optional
        Scenario names or shell patterns (``fig8*``); default all.
    quick : bool
        Apply each scenario's ``[study.quick]`` overrides (coarse ranges, for tests).
    scenario_dir : path, optional
    scheduler : None, "synchronous", address or distributed.Client
        None: a local cluster of 2 single-threaded worker processes for the run.
    progress : bool
        Progress lines and bars on stderr.

    Returns
    -------
    Reproduction
        A scenario that fails to load or to run is marked FAILED there and in the report;
        the others are reported normally.
    """
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cmd = _command(out, only, quick)
    loaded = load_paper_scenarios(scenario_dir, only=only, quick=quick)
    results, plans, scs = {}, {}, {}
    for name, sc in loaded:
        if isinstance(sc, ScenarioError):
            results[name] = StudyResult(name, name, "FAILED", f"invalid scenario: {sc}")
            continue
        scs[name] = sc
        try:
            plans[name] = KINDS[sc.kind].plan(sc)
        except Exception as e:  # noqa: BLE001
            results[name] = StudyResult(name, sc.title, "FAILED", f"{type(e).__name__}: {e}", scenario=sc)
    with tempfile.TemporaryDirectory(prefix="gearfmu-reproduce-") as wd:
        jobs, sweeps, secs = _execute(plans, scheduler, progress, Path(wd))
    for name in plans:
        sc = scs[name]
        png = out / f"{name}.png"
        if png.exists():
            png.unlink()                 # a failed scenario must not show an old figure
        r = StudyResult(name, sc.title, scenario=sc, seconds=secs[name])
        try:
            KINDS[sc.kind].finish(sc, jobs[name], sweeps[name], out, r)
        except Exception as e:  # noqa: BLE001 - reported, the rest of the report is written
            r.status, r.error = "FAILED", f"{type(e).__name__}: {e}"
            r.numbers["traceback"] = traceback.format_exc()
        if r.status == "FAILED":          # nothing to show: no figure of empty panels
            for fn in r.figures:
                (out / fn).unlink(missing_ok=True)
            r.figures = []
        results[name] = r
    ordered = {n: results[n] for n, _ in loaded if n in results}
    wall = time.perf_counter() - t0
    path = out / "report.md"
    path.write_text(_report(ordered, wall, cmd, quick, scheduler, secs.get("", 0.0)))
    _say(f"wrote {path} and {sum(len(r.figures) for r in ordered.values())} figures "
         f"({wall:.0f} s; {len([r for r in ordered.values() if r.status == 'FAILED'])} failed)",
         progress)
    return Reproduction(ordered, path, wall, cmd, quick)


def reproduce_command(out="docs/report", only=None, quick: bool = False, **kw) -> int:
    """``gearfmu reproduce [--out DIR] [--only NAME ...] [--quick]``: :func:`reproduce`;
    returns 0, or 1 when a scenario failed (the report is written either way)."""
    rep = reproduce(out, only, quick, **kw)
    return 1 if rep.failed else 0


_WHY = """The paper prints only the bearing data, M20 = 0.0185, alpha = 0, zeta_g = 0.05,
b/Cr = 1.312, e_c1 = 0.05 Cr and R2 = 2 R1. The gears (module 5 mm, 32/64 teeth, solid steel
discs 80 mm wide), the mesh stiffness (k0 = m1 g / (0.0163 Cr), from the paper's remark that
the tooth load balances the driving gear's weight at M20 = 0.0163) and the train geometry
are this project's documented choice (the project's physics notes, section 4;
`python -c "from gearfmu.params import describe; print(describe())"`). With them the
nominal tooth load F = 0.0185 k0 Cr nearly cancels the weight of the driving gear, so its
journal bearing carries only {load} m1 g: a lightly loaded journal whirls early, and every
speed of the study (onset, Hopf point, cascade) sits lower than the paper's, by a factor of
about 2.6. A search over 171 plausible steel gear designs under the paper's constraints found
none that reaches the paper's onset 0.195 at the nominal torque (physics notes, section 4):
the numbers below are this set's, not tuned to the paper, and the comparison is of the
relations and shapes (physics notes, section 6): onset where Omega1/2 meets the lowest
natural frequency, Hopf frequency near Omega1/2, cascade to chaos at low speed, jump to
near-clearance whirl above the Hopf point, mesh force well above its static value, reduced
train matching the complete one. Where a relation itself does not hold, the row says so."""


def _md(text):
    return " ".join(str(text).split())


def _cell(text):
    """Text for a Markdown table cell (a literal | would end the cell)."""
    return _md(text).replace("|", "\\|")


def _merge_groups(rows):
    """Rows sharing a group become one row: the group is the quantity, the parts are joined."""
    out, groups = [], {}
    for h in rows:
        if not h.group:
            out.append(h)
            continue
        if h.group not in groups:
            groups[h.group] = []
            out.append(h.group)
        groups[h.group].append(h)

    def join(parts):
        seen = []
        for x in parts:
            if x and x not in seen:
                seen.append(x)
        return "; ".join(seen)

    return [x if isinstance(x, Headline) else
            Headline(groups[x][0].order, x, join(f"{h.quantity}: {h.ours}" for h in groups[x]),
                     join(h.paper for h in groups[x]), join(h.comment for h in groups[x]))
            for x in out]


def _report(results: dict, wall, cmd, quick, scheduler, core) -> str:
    import datetime
    import platform

    n_ok = sum(r.status == "ok" for r in results.values())
    n_part = sum(r.status == "partial" for r in results.values())
    n_fail = sum(r.status == "FAILED" for r in results.values())
    where = ("in the calling process" if isinstance(scheduler, str) and scheduler == "synchronous"
             else "on a local dask cluster of 2 worker processes" if scheduler is None
             else "on the given dask scheduler")
    L = ["# Reproduction of Theodossiades & Natsiavas (2001), sections 5-6, on the nominal set", ""]
    L.append(f"Generated by `{cmd}` on {datetime.date.today().isoformat()} "
             f"({platform.machine()}, {os.cpu_count()} cores): wall time **{wall / 60:.1f} min** "
             f"({wall:.0f} s) {where}; {core:.0f} core-seconds of computation.")
    if quick:
        L += ["", "**Quick run** (`--quick`): coarse ranges for the tests; the numbers are not "
              "the study's."]
    L += ["", f"Scenarios: {len(results)} ({n_ok} ok, {n_part} partial, {n_fail} FAILED); "
          "sources in `scenarios/paper/`, code in `gearfmu/reproduce.py`.", ""]
    load = next((r.numbers.get("pinion_load_fraction") for r in results.values()
                 if r.numbers.get("pinion_load_fraction") is not None), None)
    L += ["## Why our numbers differ from the paper's", "",
          _md(_WHY.format(load=_g(load, 3) if load is not None else "a small fraction of")), ""]
    rows = _merge_groups(sorted((h for r in results.values() for h in r.headline),
                                key=lambda h: h.order))
    L += ["## Headline numbers", "", "| quantity | this set | paper | note |", "| --- | --- | --- | --- |"]
    for h in rows:
        L.append("| " + " | ".join(_cell(x) for x in (h.quantity, h.ours, h.paper, h.comment)) + " |")
    failed = [r for r in results.values() if r.status != "ok"]
    if failed:
        L += ["", "Not shown or incomplete: " + "; ".join(
            f"**{r.name}** {r.status}" for r in failed) + " (see the scenario status at the end)."]
    L += ["", "## Figures", ""]
    for name, r in results.items():
        sc = r.scenario
        L.append(f"### {r.title}" if sc else f"### {name}")
        L.append("")
        if r.status != "ok":
            L += [f"**{r.status}**: {_md(r.error)}", ""]
        for fn in r.figures:
            L += [f"![{name}]({fn})", ""]
        if sc is not None:
            L += [f"**The paper** ({sc.title.split(':')[0]}): *{_md(sc.report['caption'])}* "
                  f"{_md(sc.report['paper'])}", ""]
            if r.findings:
                L += ["**Ours** (`scenarios/paper/" + sc.path.name + "`):", ""]
                for f in r.findings:
                    if "\n|" in f:                         # a finding with a table
                        head, table = f.split("\n\n", 1)
                        L += [f"- {_md(head)}", "", table, ""]
                    else:
                        L.append(f"- {_md(f)}")
                L.append("")
            if sc.report["differs"]:
                L += [f"**Why ours differs:** {_md(sc.report['differs'])}", ""]
    L += ["## Scenario status", "", "Compute time per scenario in core-seconds (a computation shared "
          "by several scenarios, such as the nominal branch, runs once and counts in each).", "",
          "| scenario | kind | status | compute [core s] | note |",
          "| --- | --- | --- | --- | --- |"]
    for name, r in results.items():
        kind = r.scenario.kind if r.scenario else "—"
        L.append(f"| {name} | {kind} | {r.status} | {r.seconds:.1f} | {_cell(_md(r.error)[:300])} |")
    L.append("")
    return "\n".join(L)
