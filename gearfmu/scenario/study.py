"""Study scenarios: a scenario whose ``[study]`` table names a study of the paper (the
files of ``scenarios/paper/``; the format is described in :mod:`gearfmu.report`, which runs
them). This module is the format: the options of every study kind (:data:`STUDY_KINDS`), the
parameter tables and their validation through the one validator (:mod:`.validate`: file, key
and reason on every error); what a kind computes is :mod:`gearfmu.report`'s."""
from __future__ import annotations

import dataclasses
import fnmatch
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from gearfmu.physics.params import GearPairParams
from gearfmu.scenario.types import (
    MissingKeyError,
    ScenarioError,
    ScenarioSyntaxError,
    ScenarioTypeError,
    ScenarioValueError,
    UnknownKeyError,
)
from gearfmu.scenario.validate import REQUIRED, Checker, Opt, check_options, is_number, merge, optional, tname

#: the nominal normalised resisting torque (paper section 5)
M20_NOMINAL = 0.0185


def default_scenario_dir() -> Path:
    """The paper's scenarios shipped with the package (``scenarios/paper/`` of the source tree)."""
    from gearfmu.scenario.catalog import paper_dir
    return paper_dir()


# ==========================================================================================
# the study kinds' options
# ==========================================================================================
@dataclass(frozen=True)
class StudyKind:
    """The format of one study kind: its ``[study]`` options, the options of a ``[[curve]]``,
    the ``[paper]`` keys it compares, and a check across options (``validate(ck, opts,
    curves)``, raising through the checker)."""

    options: dict
    curve_options: dict = field(default_factory=dict)
    paper_keys: tuple = ()
    validate: Callable | None = None


#: the measures of a periodic motion a frequency-response diagram can plot
MEASURES = ("U1_amp", "V1_amp", "F_mesh_max", "U1_pp", "V1_pp")

WHIRL_SWEEP = Opt("table", None, "periodic motions by integration up and down in speed", sub={
    "Omega1": Opt("linspace", REQUIRED, "speeds {start, stop, num}"),
    "transient": Opt("int", 6000, "mesh periods discarded at each speed"),
    "record": Opt("pint", 1000, "mesh periods analysed"),
    "kick": Opt("nnfloat", 0.01, "initial offset of u1 / Cr from the equilibrium")})


HOPF_BRANCH = Opt("table", None, "an autonomous case (Fig. 6(b)): the periodic orbits born at the "
                  "Hopf point of the constant solutions of the first curve, by free-period "
                  "shooting and continuation, and its criticality (docs/analysis.md)", sub={
    "bracket": Opt("range", REQUIRED, "speeds [lo, hi] searched for the Hopf point"),
    "Omega1_max": Opt("pfloat", REQUIRED, "the continuation stops above this speed"),
    "ds_max": Opt("pfloat", 0.2, "largest arclength step (scaled unknowns)"),
    "max_points": Opt("pint", 25, "orbits continued after the first two"),
    "max_U1": Opt("pfloat", 0.95, "the branch is cut where max |U1| exceeds this (near the clearance)")})


def _check_branches(ck, opts, curves):
    hb = opts.get("hopf_branch")
    if hb is not None and not hb["Omega1_max"] > hb["bracket"][0]:
        ck.fail(ScenarioValueError, "study.hopf_branch.Omega1_max",
                f"must be > bracket[0] = {hb['bracket'][0]:g}, got {hb['Omega1_max']!r}")
    for i, c in enumerate(curves):
        if c.options["method"] == "integration" and not c.options["speeds"]:
            ck.fail(MissingKeyError, f"curve[{i}].speeds", "required with method = \"integration\"")
        if c.options["method"] == "integration" and c.options["linearised"]:
            ck.fail(ScenarioValueError, f"curve[{i}].linearised", "only with method = \"continuation\"")


def _check_orbits(ck, opts, curves):
    e = opts["expect"]
    if e is not None and len(e) != len(opts["Omega1"]):
        ck.fail(ScenarioValueError, "study.expect", f"one entry per speed ({len(opts['Omega1'])})")


def _check_six_vs_five(ck, opts, curves):
    al = (opts["alpha_limit"] or {}).get("alpha", ())
    for key, vals in (("study.alpha", opts["alpha"]), ("study.alpha_limit.alpha", al)):
        if any(a <= 0 for a in vals):
            ck.fail(ScenarioValueError, key, "values > 0 (alpha = 0 leaves the free rotation of "
                    "the six-DOF model without a steady speed)")


#: study kind -> its format (the report's kinds of the same names compute them)
STUDY_KINDS = {
    "branches": StudyKind(
        options={"Omega1_range": Opt("range", REQUIRED, "speed range [lo, hi]"),
                 "starts": Opt("pfloats", None, "speeds the branch is started from (default lo)"),
                 "max_period_multiple": Opt("pint", 2, "deepest period multiple switched onto at flips"),
                 "plot": Opt("strs", ("U1_amp",), "measures plotted", choices=MEASURES),
                 "force_insets": Opt("pfloats", None, "speeds of insets with the mesh force over "
                                      "one period of the n = 1 orbit of the first curve (Fig. 9)"),
                 "inset": Opt("range", None, "a zoom of the first panel over [lo, hi] (Fig. 8(c))"),
                 "compare_nonlinearity": Opt("bool", False, "compare the curves' non-linear effects: "
                                              "bifurcation counts, n >= 2 branches, ranges without a "
                                              "stable motion (Fig. 6(a))"),
                 "no_stable_ranges": Opt("bool", False, "shade and list the speed ranges where no "
                                          "computed periodic motion is stable (Fig. 8(c))"),
                 "convergence": Opt("bool", False, "recompute the first non-reference curve with every tolerance "
                                     "and step halved and report how far the bifurcations move"),
                 "whirl_sweep": WHIRL_SWEEP,
                 "hopf_branch": HOPF_BRANCH},
        curve_options={"method": Opt("str", "continuation", choices=("continuation", "integration")),
                       "linearised": Opt("bool", False, "eight-coefficient bearings, b = 0 (Fig. 8(a))"),
                       "reference": Opt("bool", False, "drawn thin as the reference (nominal) curve"),
                       "starts": Opt("pfloats", None, "this curve's start speeds"),
                       "speeds": Opt("linspace", None, "integration: speeds {start, stop, num}"),
                       "transient": Opt("int", 3200, "integration: mesh periods discarded"),
                       "record": Opt("pint", 640, "integration: mesh periods analysed")},
        paper_keys=("hopf_Omega1", "hopf_frequency_ratio", "flips", "saddle_nodes",
                    "peak_mesh_force", "critical_speed", "hopf_kind", "stable_window", "hopf_trend",
                    "hopf_frequency"),
        validate=_check_branches),
    "campbell": StudyKind(
        options={"Omega1_range": Opt("range", REQUIRED, "speed range [lo, hi]"),
                 "n_points": Opt("pint", 200, "speeds of the diagram"),
                 "decoupled": Opt("bool", False, "also the decoupled gears, k_g = c_g = 0 (Fig. 7)"),
                 "damping_panel": Opt("bool", True, "draw the damping ratios (Fig. 5(b))"),
                 "torque_scan": Opt("floats", None, "M20 values: onset against torque, weight balance"),
                 "whirl_sweep": WHIRL_SWEEP},
        paper_keys=("onset_Omega1", "half_speed", "balance_M20", "onset_vs_torque",
                    "critical_mode", "whirl_frequency_ratio", "onset_half_speed_ratio")),
    "orbits": StudyKind(
        options={"Omega1": Opt("pfloats", REQUIRED, "speeds of the orbits"),
                 "expect": Opt("strs", None, "expected motion per speed (period-n, quasi-periodic, chaotic)"),
                 "transient": Opt("int", 3000, "mesh periods discarded"),
                 "section_points": Opt("pint", 256, "stroboscopic points (mesh periods recorded)"),
                 "record": Opt("pint", 64, "mesh periods of orbit drawn"),
                 "samples": Opt("pint", 32, "samples per mesh period"),
                 "lyapunov": Opt("int", 0, "forcing periods of the largest-Lyapunov-exponent estimate "
                                  "at each speed (0: none; gearfmu.analysis.lyapunov)"),
                 "branch": Opt("table", None, "continuation across the range", sub={
                     "Omega1_range": Opt("range", REQUIRED),
                     "max_period_multiple": Opt("pint", 2)}),
                 "diagram": Opt("table", None, "bifurcation diagram (sweep up in speed)", sub={
                     "Omega1": Opt("linspace", REQUIRED), "transient": Opt("int", 1000),
                     "points": Opt("pint", 128)})},
        paper_keys=("cascade", "orbit_speeds", "whirl"),
        validate=_check_orbits),
    "six_vs_five": StudyKind(
        options={"alpha": Opt("floats", REQUIRED, "alpha values of eq. (27), > 0"),
                 "Omega1": Opt("linspace", REQUIRED, "mean speeds {start, stop, num}"),
                 "transient": Opt("int", 1500, "mesh periods discarded"),
                 "record": Opt("pint", 500, "mesh periods analysed"),
                 "low": Opt("table", None, "the lowest speeds, for each alpha (U1 as Omega1 -> 0)", sub={
                     "Omega1": Opt("pfloats", REQUIRED), "transient": Opt("int", 300),
                     "record": Opt("pint", 100)}),
                 "stationary": Opt("table", None, "the stationary position against speed (log-spaced)", sub={
                     "Omega1_range": Opt("range", REQUIRED), "num": Opt("pint", 40)}),
                 "alpha_limit": Opt("table", None, "six- minus five-DOF difference as alpha decreases", sub={
                     "alpha": Opt("floats", REQUIRED), "Omega1": Opt("pfloats", REQUIRED),
                     "transient": Opt("int", 1500), "record": Opt("pint", 500)})},
        paper_keys=("coincide", "U1_limit"),
        validate=_check_six_vs_five),
    "train_modes": StudyKind(
        options={"Omega1": Opt("pfloat", 0.207, "speed of the table"),
                 "n_modes": Opt("pints", (3, 5, 7), "kept elastic modes per component (the paper: 5)"),
                 "n_report": Opt("pint", 18, "frequencies listed"),
                 "n_compare": Opt("pint", 14, "lowest frequencies compared (the paper: 14)")},
        paper_keys=("table1_complete", "table1_reduced", "agreement")),
    "train_response": StudyKind(
        options={"Omega1": Opt("pfloats", REQUIRED, "speeds"),
                 "transient": Opt("int", 800, "mesh periods of the reduced train from its static state"),
                 "settle": Opt("int", 4, "mesh periods both models run from the common state first"),
                 "record": Opt("pint", 64, "mesh periods compared (one whirl cycle is about 64)"),
                 "whirl_record": Opt("pint", 256, "mesh periods of the reduced run for the whirl ratio"),
                 "n_modes": Opt("pint", 5, "kept modes of the reduced train"),
                 "gyroscopic": Opt("bool", True, "also the reduced train with gyroscopics (curve 3)"),
                 "from_rest": Opt("table", None, "reduced and complete train each from its own static "
                                   "state, as the paper runs them", sub={
                     "Omega1": Opt("pfloats", REQUIRED, "speeds"),
                     "periods": Opt("pint", 480, "mesh periods from rest"),
                     "record": Opt("pint", 64, "last mesh periods compared"),
                     "window": Opt("pint", 64, "mesh periods per amplitude window (settling test)"),
                     "method": Opt("str", "auto", "integration method of the models (auto: Radau IIA for the trains)",
                                    choices=("dop853", "radau5", "auto"))})},
        paper_keys=("identical", "gyroscopic")),
    "speed_scale": StudyKind(
        options={"readings": Opt("strs", REQUIRED, "readings (gearfmu.analysis.calibration)"),
                 "full": Opt("bool", True, "low-speed branches too (False: onset and Hopf only)")},
        paper_keys=()),
    "gravity_angle": StudyKind(
        options={"n1": Opt("pints", REQUIRED, "tooth counts measured, the nominal first; the "
                            "others are the candidates of the second fit (to the first doubling)"),
                 "parts": Opt("strs", ("hopf", "cascade"), "measurements: onset and Hopf points, "
                              "cascade start (gearfmu.analysis.calibration.gravity_measure)",
                              choices=("hopf", "cascade"))},
        paper_keys=()),
}


# ==========================================================================================
# the parameter tables: [gearpair], [torque], [discs]
# ==========================================================================================
_GP_FIELDS = {f.name: f for f in dataclasses.fields(GearPairParams)}
_TORQUE = {"M20": Opt("float", M20_NOMINAL, "normalised resisting torque, eq. (27)"),
           "M10": Opt("float", None, "normalised driving torque (default M20)"),
           "alpha": Opt("float", 0.0, "speed-squared coefficient of the load, eq. (27)")}
_DISCS = {"R2_over_R1": Opt("pfloat", REQUIRED, "gear ratio; gear 2 a solid disc like the nominal")}


def _gearpair_table(ck, key, tab) -> dict:
    ck.table(tab, key)
    out = {}
    for k, v in tab.items():
        if k in ("M1", "M2"):
            ck.fail(UnknownKeyError, f"{key}.{k}", "set the torques with [torque] (M20, M10, "
                    "alpha, normalised as eq. 27)")
        ck.keys({k: v}, tuple(sorted(_GP_FIELDS)), key)
        ftype = _GP_FIELDS[k].type
        if isinstance(v, list):
            v = tuple(v)
        elif ftype in ("float", float) and is_number(v):
            v = float(v)
        out[k] = v
    return out


def build_params(file, key, gearpair: dict, discs: dict | None, torque: dict) -> GearPairParams:
    """GearPairParams from the ``[gearpair]`` fields, then ``[discs]``, then ``[torque]``
    (eq. 27); a ParameterError becomes a ScenarioValueError at ``key``."""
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
        raise ScenarioValueError(file, k, str(e)) from None
    except TypeError as e:
        raise ScenarioTypeError(file, key, str(e)) from None


# ==========================================================================================
# loading
# ==========================================================================================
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
_REPORT = {"caption": Opt("str", REQUIRED, "the paper's caption"),
           "paper": Opt("str", REQUIRED, "what the paper's figure shows"),
           "differs": Opt("str", "", "why our result differs")}
_CURVE = {"label": Opt("str", REQUIRED, "legend entry")}


def load_paper_scenario(path, *, quick: bool = False) -> PaperScenario:
    """Read and validate one study scenario (the format: :mod:`gearfmu.report`).

    Raises
    ------
    ScenarioError
        (a subclass; file, dotted key, reason) for a missing file, invalid TOML, an unknown
        key, a wrong type or value, an invalid parameter.
    """
    path = Path(path)
    ck = Checker(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as e:
        raise ScenarioError(path, "(file)", f"cannot read the scenario: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioSyntaxError(path, "(file)", f"invalid TOML: {e}") from None
    ck.keys(data, _TOP, "")
    if not isinstance(data.get("title"), str) or not data["title"].strip():
        ck.fail(MissingKeyError if "title" not in data else ScenarioTypeError, "title",
                "a non-empty string is required")
    report = check_options(ck, "report", ck.table(data.get("report", {}), "report"), _REPORT)
    paper = ck.table(data.get("paper", {}), "paper")
    for k, v in paper.items():
        if not (is_number(v) or isinstance(v, str) or (isinstance(v, list) and all(is_number(x) for x in v))):
            ck.fail(ScenarioTypeError, f"paper.{k}", f"must be a number, a string or an array of "
                    f"numbers, got {tname(v)} {v!r}")
    if "study" not in data:
        ck.fail(MissingKeyError, "study", "missing table [study] with kind = " + " | ".join(STUDY_KINDS))
    study = ck.table(data["study"], "study")
    kind = ck.string(study, "kind", "study", choices=tuple(STUDY_KINDS))
    if kind is None:
        ck.fail(MissingKeyError, "study.kind", "one of " + ", ".join(repr(k) for k in STUDY_KINDS))
    spec = STUDY_KINDS[kind]
    ck.keys(paper, spec.paper_keys, "paper")
    raw = {k: v for k, v in study.items() if k not in ("kind", "quick")}
    q = ck.table(study.get("quick", {}), "study.quick")
    check_options(ck, "study.quick", q, optional(spec.options))
    opts = check_options(ck, "study", merge(raw, q) if quick else raw, spec.options)
    gearpair = _gearpair_table(ck, "gearpair", data.get("gearpair", {}))
    torque = check_options(ck, "torque", ck.table(data.get("torque", {}), "torque"), _TORQUE)
    discs = None
    if "discs" in data:
        discs = check_options(ck, "discs", ck.table(data["discs"], "discs"), _DISCS)
    params = build_params(path, "gearpair", gearpair, discs, torque)
    curves = []
    raw_curves = data.get("curve", [])
    if not isinstance(raw_curves, list):
        ck.fail(ScenarioTypeError, "curve", f"must be an array of tables [[curve]], got "
                f"{tname(raw_curves)}")
    cspec = dict(_CURVE, **spec.curve_options)
    for i, c in enumerate(raw_curves):
        key = f"curve[{i}]"
        ck.table(c, key)
        co_raw = {k: v for k, v in c.items() if k not in ("gearpair", "torque", "quick")}
        cq = ck.table(c.get("quick", {}), f"{key}.quick")
        check_options(ck, f"{key}.quick", cq, optional({k: o for k, o in cspec.items() if k != "label"}))
        co = check_options(ck, key, merge(co_raw, cq) if quick else co_raw, cspec)
        gp = {**gearpair, **_gearpair_table(ck, f"{key}.gearpair", c.get("gearpair", {}))}
        tq_raw = ck.table(c.get("torque", {}), f"{key}.torque")
        tq = check_options(ck, f"{key}.torque", {**{k: v for k, v in torque.items() if v is not None},
                                                 **tq_raw}, _TORQUE)
        cp = build_params(path, key, gp, discs, tq)
        label = co.pop("label")
        curves.append(Curve(label, cp, co))
    if not curves:
        curves = [Curve("this set", params, check_options(ck, "curve", {"label": "this set"}, cspec))]
        curves[0].options.pop("label")
    if spec.validate is not None:
        spec.validate(ck, opts, curves)
    return PaperScenario(path.stem, path, data["title"].strip(), report, dict(paper), kind, opts,
                         params, curves, quick, {"gearpair": gearpair, "discs": discs,
                                                 "torque": torque})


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
                raise ScenarioValueError(d, "only", f"no scenario matches {pat!r}; scenarios: "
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
