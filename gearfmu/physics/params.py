"""Parameters of the gear-pair models, in SI, with the normalisation of eq. (13) in one place.

:class:`GearPairParams` is the validated SI parameter object; its defaults are the nominal
set of ``docs/physics.md`` section 5. Each field carries its unit, valid range, description
and source ("paper" or "choice") in its metadata (:func:`describe` prints the table); the FMU
variable tables are generated from the same metadata.

:class:`Normalisation` converts between SI and the normalised quantities of the kernels
(eq. 13): lengths by x_c = Cr, time by tau = omega0 t with omega0 = sqrt(k0/m),
m = I1 I2 / (I1 R2^2 + I2 R1^2), forces by k0 Cr, torques on gear i by k0 Cr R_i
(eq. 27: M_hat = M / (k0 x_c R)).
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field

from gearfmu.errors import ParameterError, parameter_message, range_text, within
from gearfmu.physics.geometry import (N_PER_MM_UM, STEEL_DENSITY, STEEL_E,
                                      STEEL_NU, GearGeometry, MeshStiffness, StiffnessSeries,
                                      blank, checked_number, gear_geometry, mesh_stiffness,
                                      stiffness_series)

#: standard gravity used by the nominal set [m/s^2] (the paper does not state g)
G_STANDARD = 9.81

_MODULE = 5e-3                 # gear module [m] (choice)
_PRESSURE_ANGLE = math.radians(20.0)
_CR = 76.2e-6                  # radial clearance, 3 mil (paper)
_M1 = 12.63                    # solid steel disc, pitch radius 80 mm, face 80 mm (choice)
_M20_NOMINAL = 0.0185          # normalised resisting torque (paper, nominal case)
_BALANCE_M20 = 0.0163          # paper: tooth load on gear 1 balances its weight at this M20


# ==========================================================================================
# the parameter rules, written once: the Python checks below raise ParameterError from them,
# the FMU variable tables take their ranges from them (fmus/_gearpair.py) and the FMU kernels
# their message templates and predicates (fmus/_native_gearpair.py, fmus/_native_train.py)
# ==========================================================================================
@dataclass(frozen=True)
class Bound:
    """The valid range ``lo (<|<=) x (<|<=) hi`` of one parameter (finite ends: the FMU
    variable's min and max); `integer`: whole numbers only."""

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False

    def ok(self, x) -> bool:
        """x is a number in the range (a bool is not a number here)."""
        if isinstance(x, bool) or not isinstance(x, numbers.Real):
            return False
        if self.integer and int(x) != x:
            return False
        return within(x, self.lo, self.hi, self.lo_open, self.hi_open)

    def text(self, name: str, unit: str) -> str:
        """``"0 < clearance <= 0.01 m"``: the text of the FMU variable's valid range."""
        return range_text(name, self.lo, self.hi, self.lo_open, self.hi_open, unit)

    def error(self, name: str, value, unit: str) -> ParameterError:
        return ParameterError(name, value, self.text(name, unit), unit)


@dataclass(frozen=True)
class Relation:
    """A rule between parameters: the parameter it names, its unit and the valid range as a
    template (``{0}`` the value, ``{1}``, ``{2:g}``, ... the quantities it is compared with,
    formats that printf writes the same way). :meth:`error` is the Python exception,
    :attr:`template` the FMU kernels' message (the same text once formatted)."""

    name: str
    unit: str
    valid: str

    def error(self, value, *args) -> ParameterError:
        return ParameterError(self.name, value, self.valid.format(value, *args), self.unit)

    @property
    def template(self) -> str:
        return parameter_message(self.name, "{0}", self.valid, self.unit)


#: the cross-parameter rules (checked after every field is in its range)
CLEARANCE = Relation("clearance", "m", "0 < Cr < D/2 = {1:g}")
STIFFNESS_SUM = Relation("k_cos/k_sin", "1", "sum |k| < 1 over k_cos and k_sin (relative "
                         "amplitudes: k_g must stay > 0)")
UNBALANCE = (Relation("unbalance1", "m", ">= 0, < Cr = {1:g}"),
             Relation("unbalance2", "m", ">= 0, < Cr = {1:g}"))
HARMONICS = Relation("harmonics", "1", "at most {1:d} harmonics of k_g and e (the kernels' "
                     "NH_MAX)")


# the relations' predicates: plain functions of floats, compiled into the FMU kernels
def clearance_fits(Cr, D):
    """Cr < D/2 (CLEARANCE)."""
    return Cr < D / 2


def stiffness_sum_fits(s):
    """s = sum |k_cp| + |k_sp| < 1 (STIFFNESS_SUM)."""
    return s < 1


def unbalance_fits(e, Cr):
    """e < Cr (UNBALANCE)."""
    return e < Cr


def _info(unit, source, description, bound=None, valid=None, check=None):
    """A field's metadata: its unit, source, description and its rule: a :class:`Bound`
    (numbers; for a harmonics tuple the bound of each amplitude) or a `check` with its
    `valid` text (choices)."""
    if bound is not None:
        check = bound.ok
    return {"unit": unit, "valid": valid, "source": source, "description": description,
            "check": check, "bound": bound}


def _f(default, unit, source, description, bound=None, valid=None, check=None):
    return field(default=default, metadata=_info(unit, source, description, bound, valid,
                                                 check))


def _pos(x):
    return math.isfinite(x) and x > 0


@dataclass(frozen=True)
class TorqueLaw:
    """An applied torque as a function of time t, rotation angle phi and speed omega [SI]:

    ``M = M0 + c1 omega + c2 omega^2 + A_t cos(nu t) + A_phi cos(k phi)``.

    The load of eq. (27) is ``TorqueLaw(M0=M20, c2=a)``; a DC motor is ``M0 = M_stall,
    c1 = -M_stall/omega_noload``; a torque ripple is ``A_t, nu`` or ``A_phi, k``.
    """

    M0: float = 0.0        #: constant part [N m]
    c1: float = 0.0        #: linear speed coefficient [N m s/rad]
    c2: float = 0.0        #: quadratic speed coefficient [N m s^2/rad^2] (eq. 27: a)
    A_t: float = 0.0       #: amplitude of the time harmonic [N m]
    nu: float = 0.0        #: its angular frequency [rad/s]
    A_phi: float = 0.0     #: amplitude of the angle harmonic [N m]
    k: float = 0.0         #: its order per revolution [-]

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ParameterError(f"TorqueLaw.{f.name}", v, "finite number")
        if self.nu < 0:
            raise ParameterError("TorqueLaw.nu", self.nu, ">= 0", "rad/s")

    def __call__(self, t, phi, omega):
        return (self.M0 + self.c1 * omega + self.c2 * omega * omega
                + self.A_t * math.cos(self.nu * t) + self.A_phi * math.cos(self.k * phi))


@dataclass(frozen=True)
class GearPairParams:
    """SI parameters of the spur gear pair on two identical journal bearings (paper sections 2-3).

    Defaults: the nominal set (docs/physics.md section 5). ``describe()`` lists every value with
    its unit and source. All lengths in m, masses in kg, inertias in kg m^2, torques in N m.
    Harmonic amplitudes are tuples (p = 1, 2, ...). Raises :class:`~gearfmu.errors.ParameterError`
    naming the parameter, its value and the valid range.
    """

    # gears (choice: module 5 mm, 20 deg, solid steel discs, face width 80 mm)
    n1: int = _f(32, "1", "choice", "teeth of the driving gear (mesh harmonics in n1 phi1)",
                 Bound(1, 1000, integer=True))
    R1: float = _f(_MODULE * 32 * math.cos(_PRESSURE_ANGLE) / 2, "m", "choice",
                   "base radius of the driving gear", Bound(0.0, 10.0, lo_open=True))
    R2: float = _f(_MODULE * 64 * math.cos(_PRESSURE_ANGLE) / 2, "m", "paper (R2 = 2 R1)",
                   "base radius of the driven gear", Bound(0.0, 10.0, lo_open=True))
    m1: float = _f(_M1, "kg", "choice", "mass of the driving gear", Bound(0.0, 1e5, lo_open=True))
    m2: float = _f(50.5, "kg", "choice", "mass of the driven gear", Bound(0.0, 1e5, lo_open=True))
    I1: float = _f(0.0404, "kg.m2", "choice", "polar inertia of the driving gear",
                   Bound(0.0, 1e4, lo_open=True))
    I2: float = _f(0.6465, "kg.m2", "choice", "polar inertia of the driven gear",
                   Bound(0.0, 1e4, lo_open=True))
    # journal bearings (paper, section 5)
    length: float = _f(17.145e-3, "m", "paper", "bearing length L", Bound(0.0, 10.0, lo_open=True))
    diameter: float = _f(35.56e-3, "m", "paper", "bearing diameter D = 2R",
                         Bound(0.0, 10.0, lo_open=True))
    clearance: float = _f(_CR, "m", "paper", "radial clearance Cr (also x_c)",
                          Bound(0.0, 1e-2, lo_open=True))
    viscosity: float = _f(68.95e-4, "Pa.s", "paper", "oil viscosity mu",
                          Bound(0.0, 100.0, lo_open=True))
    eps_contact: float = _f(0.995, "1", "choice",
                            "eccentricity ratio taken as journal contact (minimum film thickness "
                            "(1 - eps_contact) Cr, 0.38 um nominal); the film model ends there",
                            Bound(0.0, 1.0, lo_open=True))
    bearing_model: str = _f("finite", "", "paper",
                            "film-force theory: finite-length impedance or short (Ocvirk)",
                            valid="'finite' or 'short'", check=lambda x: x in ("finite", "short"))
    # mesh
    k0: float = _f(_M1 * G_STANDARD / (_BALANCE_M20 * _CR), "N/m", "choice",
                   "mean mesh stiffness (fixed by the weight-balance remark: m1 g / (0.0163 Cr))",
                   Bound(0.0, 1e13, lo_open=True))
    k_cos: tuple = _f((0.2,), "1", "choice", "mesh-stiffness cosine harmonics k_cp / k0, eq. (10)",
                      Bound(-1.0, 1.0))
    k_sin: tuple = _f((), "1", "choice", "mesh-stiffness sine harmonics k_sp / k0, eq. (10)",
                      Bound(-1.0, 1.0))
    e0: float = _f(0.0, "m", "choice", "mean static transmission error e0, eq. (8)",
                   Bound(-1e-2, 1e-2))
    e_cos: tuple = _f((0.05 * _CR,), "m", "paper (e_c1 = 0.05 Cr)",
                      "static transmission error cosine harmonics e_cp, eq. (8)", Bound(-1e-2, 1e-2))
    e_sin: tuple = _f((), "m", "choice", "static transmission error sine harmonics e_sp, eq. (8)",
                      Bound(-1e-2, 1e-2))
    zeta_g: float = _f(0.05, "1", "paper", "mesh damping ratio, c_g = 2 zeta_g sqrt(m k0)",
                       Bound(0.0, 1.0, hi_open=True))
    backlash: float = _f(1.312 * _CR, "m", "paper (b/Cr = 1.312)", "half backlash b (total 2b)",
                         Bound(0.0, 1e-2))
    mesh_damping: str = _f("linear", "", "paper (Fig. 9)",
                           "'contact': no mesh damping while the teeth are apart (Fig. 9(b))",
                           valid="'linear' or 'contact'",
                           check=lambda x: x in ("linear", "contact"))
    # external forces
    gravity: bool = _f(True, "", "choice (along the line of action, +y)",
                       "include the gear weights m_i g along +y", valid="True or False",
                       check=lambda x: isinstance(x, bool))
    g: float = _f(G_STANDARD, "m/s2", "choice", "gravitational acceleration", Bound(0.0, 100.0))
    gravity_angle: float = _f(0.0, "rad", "choice (0: along the line of action)",
                              "angle theta of gravity from the line of action (+y) towards +x: "
                              "weights m_i g (sin theta, cos theta) (docs/physics.md section 1.5)",
                              Bound(-math.pi, math.pi))
    unbalance1: float = _f(0.0, "m", "paper Fig. 6(a) uses 10e-6",
                           "mass eccentricity of the driving gear", Bound(0.0, 1e-2))
    unbalance2: float = _f(0.0, "m", "choice", "mass eccentricity of the driven gear",
                           Bound(0.0, 1e-2))
    # loading (eq. 27 and a general torque law)
    M1: TorqueLaw = _f(TorqueLaw(M0=_M20_NOMINAL * _M1 * G_STANDARD / (_BALANCE_M20 * _CR) * _CR
                                 * _MODULE * 32 * math.cos(_PRESSURE_ANGLE) / 2),
                       "N m", "paper (M10 = M20 = 0.0185)", "driving torque on gear 1",
                       valid="a TorqueLaw", check=lambda x: isinstance(x, TorqueLaw))
    M2: TorqueLaw = _f(TorqueLaw(M0=_M20_NOMINAL * _M1 * G_STANDARD / (_BALANCE_M20 * _CR) * _CR
                                 * _MODULE * 64 * math.cos(_PRESSURE_ANGLE) / 2),
                       "N m", "paper (M20 = 0.0185, alpha = 0)", "resisting torque on gear 2",
                       valid="a TorqueLaw", check=lambda x: isinstance(x, TorqueLaw))

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            meta = f.metadata
            if meta["bound"] is not None and isinstance(f.default, tuple):
                try:
                    vals = tuple(v)
                except TypeError:
                    raise ParameterError(f.name, v, "a sequence of numbers") from None
                for k, x in enumerate(vals):        # named like the FMU's k_cos1, k_cos2, ...
                    if not meta["bound"].ok(x):
                        raise meta["bound"].error(f"{f.name}{k + 1}", x, meta["unit"])
                object.__setattr__(self, f.name, tuple(float(x) for x in vals))
                continue
            ok = False
            try:
                ok = bool(meta["check"](v))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                if meta["bound"] is not None:
                    raise meta["bound"].error(f.name, v, meta["unit"])
                raise ParameterError(f.name, v, meta["valid"], meta["unit"])
        # the relations (in the order of the FMU kernels' check_rules)
        if not clearance_fits(self.clearance, self.diameter):
            raise CLEARANCE.error(self.clearance, self.diameter / 2)
        s = 0.0
        for x in self.k_cos + self.k_sin:
            s += abs(x)
        if not stiffness_sum_fits(s):
            raise STIFFNESS_SUM.error(s)
        for rule, e in zip(UNBALANCE, (self.unbalance1, self.unbalance2)):
            if not unbalance_fits(e, self.clearance):
                raise rule.error(e, self.clearance)

    def harmonic_count(self, nh_max: int) -> int:
        """The number of harmonics of k_g and e the kernels evaluate (the longest of the
        four tuples); ParameterError (HARMONICS) above `nh_max`, the kernels' NH_MAX."""
        nh = max(len(self.k_cos), len(self.k_sin), len(self.e_cos), len(self.e_sin))
        if nh > nh_max:
            raise HARMONICS.error(nh, nh_max)
        return nh

    # derived quantities -------------------------------------------------------------------
    @property
    def m(self) -> float:
        """Equivalent mesh mass m = I1 I2 / (I1 R2^2 + I2 R1^2) [kg] (eq. 13)."""
        return self.I1 * self.I2 / (self.I1 * self.R2 ** 2 + self.I2 * self.R1 ** 2)

    @property
    def omega0(self) -> float:
        """omega0 = sqrt(k0/m) [rad/s] (eq. 13)."""
        return math.sqrt(self.k0 / self.m)

    @property
    def c_g(self) -> float:
        """Mesh damping c_g = 2 zeta_g sqrt(m k0) [N s/m]."""
        return 2.0 * self.zeta_g * math.sqrt(self.m * self.k0)

    @property
    def gear_ratio(self) -> float:
        """R2/R1: omega2 = omega1 / gear_ratio at rolling without slip."""
        return self.R2 / self.R1

    @property
    def weights(self) -> tuple:
        """The gear weights in the model frame [N]: ``((Wx1, Wy1), (Wx2, Wy2))`` with
        ``W_i = m_i g (sin theta, cos theta)``, theta = ``gravity_angle`` (docs/physics.md
        section 1.5); zero without ``gravity``. theta = 0 gives ``(0, m_i g)`` exactly."""
        g = self.g if self.gravity else 0.0
        s, c = math.sin(self.gravity_angle), math.cos(self.gravity_angle)
        return ((self.m1 * g * s, self.m1 * g * c), (self.m2 * g * s, self.m2 * g * c))

    @property
    def norm(self) -> "Normalisation":
        return Normalisation(self)

    def replace(self, **changes) -> "GearPairParams":
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def with_normalised_torque(self, M10: float, M20: float | None = None, alpha: float = 0.0) -> "GearPairParams":
        """A copy loaded like the paper: constant M1 = M10 k0 Cr R1 and
        M2 = (M20 + alpha Omega2^2) k0 Cr R2 (eq. 27); M20 defaults to M10."""
        n = self.norm
        M20 = M10 if M20 is None else M20
        return self.replace(M1=TorqueLaw(M0=n.torque_si(M10, 1)),
                            M2=TorqueLaw(M0=n.torque_si(M20, 2), c2=n.torque_si(alpha, 2) / self.omega0 ** 2))

    @classmethod
    def nominal(cls) -> "GearPairParams":
        return cls()

    @classmethod
    def from_geometry(cls, *, module: float, z1: int, z2: int, face_width: float,
                      **geometry) -> "GearPairParams":
        """A spur gear pair from its geometry (SI): module m_n [m], teeth z1, z2, face width b [m],
        and the keys of :func:`design_gear_pair` (pressure angle,
        profile shifts, basic rack, material, blanks, overrides of k0 / harmonics) plus any
        other field of this class passed through (bearing data, backlash, transmission error,
        zeta_g, torques). R1, R2, n1, masses, inertias, k0 and the stiffness harmonics follow
        from ISO 21771 geometry and ISO 6336-1 method B (docs/physics.md section 9);
        ``design_gear_pair`` also returns every intermediate value and the series error.
        Invalid geometry raises :class:`~gearfmu.errors.ParameterError`."""
        return design_gear_pair(module=module, z1=z1, z2=z2, face_width=face_width, **geometry).params


def describe(params: GearPairParams | None = None) -> str:
    """A Markdown table of every parameter: value, unit, source, description."""
    p = params or GearPairParams()
    rows = ["| parameter | value | unit | source | description |", "| --- | --- | --- | --- | --- |"]
    for f in dataclasses.fields(p):
        v = getattr(p, f.name)
        rows.append(f"| `{f.name}` | {v!r} | {f.metadata['unit']} | {f.metadata['source']} | "
                    f"{f.metadata['description']} |")
    return "\n".join(rows)


class Normalisation:
    """SI <-> normalised conversions of eq. (13) (and eq. 27 for torques), the only place
    where they are written.

    x_c = Cr, tau = omega0 t, forces / (k0 Cr), torque on gear i / (k0 Cr R_i),
    speeds Omega = omega / omega0.
    """

    def __init__(self, p: GearPairParams):
        self.p = p
        self.xc = p.clearance
        self.omega0 = p.omega0
        self.m = p.m
        self.force = p.k0 * p.clearance

    def time(self, t_si):
        return t_si * self.omega0

    def time_si(self, tau):
        return tau / self.omega0

    def speed(self, omega_si):
        return omega_si / self.omega0

    def speed_si(self, Omega):
        return Omega * self.omega0

    def torque(self, M_si, gear: int):
        return M_si / (self.force * (self.p.R1 if gear == 1 else self.p.R2))

    def torque_si(self, M_hat, gear: int):
        return M_hat * self.force * (self.p.R1 if gear == 1 else self.p.R2)

    def torque_law(self, law: TorqueLaw, gear: int):
        """The normalised coefficients of a torque law (kernel order, gearpair.kernels.torque),
        M_hat(tau, phi, Omega); no time-linear term (s_t = tau_0 = 0)."""
        s = 1.0 / (self.force * (self.p.R1 if gear == 1 else self.p.R2))
        w0 = self.omega0
        return (law.M0 * s, law.c1 * w0 * s, law.c2 * w0 * w0 * s,
                law.A_t * s, law.nu / w0, law.A_phi * s, law.k, 0.0, 0.0)


# ==========================================================================================
# from the paper's dimensionless data to SI (docs/calibration.md)
# ==========================================================================================
@dataclass(frozen=True)
class PaperMapping:
    """The map from the paper's dimensionless data to an SI :class:`GearPairParams`.

    The paper prints its model data normalised by eq. (13) with a characteristic length x_c
    (section 5: "the bearing radial clearance is chosen as the characteristic length x_c"):
    ``M20 = 0.0185`` (eq. 27, torque / (k0 x_c R2)), ``b/Cr = 1.312``, ``e_c1 / x_c = 0.05``,
    and the remark that at ``M20 = 0.0163`` the tooth load balances the weight of gear 1,
    ``0.0163 k0 x_c = m1 g``. With the gear data (``base``: n1, R_i, m_i, I_i, bearing, zeta_g)
    this fixes every SI value:

    * ``k0 = m1 g cos(theta) / (balance_M20 x_c)``: with gravity at ``gravity_angle`` theta
      [rad] to the line of action (issue 28's reading; 0: along it, the nominal set) the
      tooth load balances the weight's part along the line of action;
    * ``M_i = M_hat k0 x_c R_i`` (physical torques independent of x_c);
    * ``e_c1 = e_c1_hat x_c`` (``e_ref = "x_c"``, eq. 13) or ``e_c1_hat Cr`` (``"Cr"``);
    * ``b = b_hat Cr`` (``b_ref = "Cr"``: the paper prints b_g = b/Cr) or ``b_hat x_c``.

    ``x_c = None`` means x_c = Cr (the paper's statement), and then :meth:`params` is the
    nominal set :class:`GearPairParams` () bit for bit (``tests/test_calibration.py``).

    The kernels keep their own normalisation by Cr (:class:`Normalisation`): a normalised
    torque of the paper (by ``k0 x_c R``) is ``x_c / Cr`` times the code's (by ``k0 Cr R``);
    :meth:`torque_factor` gives that factor.
    """

    x_c: float | None = None
    M20: float = _M20_NOMINAL
    M10: float | None = None
    balance_M20: float = _BALANCE_M20
    e_c1_hat: float = 0.05
    e_ref: str = "x_c"
    b_hat: float = 1.312
    b_ref: str = "Cr"
    base: GearPairParams | None = None
    gravity_angle: float = 0.0

    def __post_init__(self):
        if self.x_c is not None and not _pos(self.x_c):
            raise ParameterError("x_c", self.x_c, "> 0 or None (= Cr)", "m")
        if not (isinstance(self.gravity_angle, (int, float)) and math.isfinite(self.gravity_angle)
                and abs(self.gravity_angle) < math.pi / 2):
            raise ParameterError("gravity_angle", self.gravity_angle,
                                 "-pi/2 < theta < pi/2 (the weight must have a part along the "
                                 "line of action for the balance remark)", "rad")
        for name in ("e_ref", "b_ref"):
            if getattr(self, name) not in ("x_c", "Cr"):
                raise ParameterError(name, getattr(self, name), "'x_c' or 'Cr'")

    @property
    def gear(self) -> GearPairParams:
        return self.base if self.base is not None else GearPairParams()

    @property
    def xc(self) -> float:
        """The characteristic length [m]."""
        return self.gear.clearance if self.x_c is None else float(self.x_c)

    @property
    def torque_factor(self) -> float:
        """x_c / Cr: the code's normalised torque (by k0 Cr R) per unit of the paper's."""
        return self.xc / self.gear.clearance

    def k0(self) -> float:
        g = self.gear
        return g.m1 * g.g * math.cos(self.gravity_angle) / (self.balance_M20 * self.xc)

    def torque_si(self, M_hat: float, gear: int) -> float:
        """``M_hat k0 x_c R_i`` [N m] (eq. 27, the expression order of the nominal set)."""
        g, xc = self.gear, self.xc
        R = g.R1 if gear == 1 else g.R2
        return M_hat * g.m1 * g.g * math.cos(self.gravity_angle) / (self.balance_M20 * xc) * xc * R

    def params(self, M10: float | None = None, M20: float | None = None,
               alpha: float = 0.0) -> GearPairParams:
        """The SI set, loaded with the paper's normalised torques (default: this mapping's
        M10, M20; ``alpha``: the speed-squared load of eq. 27)."""
        g, xc, Cr = self.gear, self.xc, self.gear.clearance
        M20 = self.M20 if M20 is None else M20
        M10 = (self.M10 if self.M10 is not None else M20) if M10 is None else M10
        e_len = xc if self.e_ref == "x_c" else Cr
        b_len = Cr if self.b_ref == "Cr" else xc
        k0 = self.k0()
        P = g.replace(k0=k0, e_cos=(self.e_c1_hat * e_len,), backlash=self.b_hat * b_len,
                      gravity_angle=float(self.gravity_angle))
        c2 = 0.0
        if alpha:
            c2 = self.torque_si(alpha, 2) / P.omega0 ** 2
        return P.replace(M1=TorqueLaw(M0=self.torque_si(M10, 1)),
                         M2=TorqueLaw(M0=self.torque_si(M20, 2), c2=c2))


# ------------------------------------------------------------- a gear pair from geometry
@dataclass(frozen=True)
class GearPairDesign:
    """A gear pair from geometry: every intermediate value and the parameter set."""

    geometry: GearGeometry
    stiffness: MeshStiffness | None      #: None when k0 was given (override)
    series: StiffnessSeries | None       #: None when k_cos/k_sin were given (override)
    masses: tuple
    inertias: tuple
    notes: tuple
    params: GearPairParams

    def describe(self) -> str:
        """A Markdown table of the design: symbol, value, unit, source (docs/physics.md 9)."""
        g, st, se = self.geometry, self.stiffness, self.series
        rows = [("alpha_w", g.alpha_w, "rad", "ISO 21771, inv alpha_w"), ("a", g.a, "m", "centre distance"),
                ("r_b1, r_b2", (g.rb1, g.rb2), "m", "base radii = R1, R2"),
                ("r_a1, r_a2", (g.ra1, g.ra2), "m", "tip radii (k = %.4g)" % g.k),
                ("r_f1, r_f2", (g.rf1, g.rf2), "m", "root radii"),
                ("s_a1, s_a2", (g.sa1, g.sa2), "m", "tip thicknesses"),
                ("eps_alpha", g.eps_alpha, "1", "transverse contact ratio")]
        if st is not None:
            rows += [("q'", st.q_prime, "mm um/N", "ISO 6336-1 method B, C1..C9"),
                     ("c'_th", st.c_th / N_PER_MM_UM, "N/(mm um)", "1/q'"),
                     ("C_M, C_R, C_B", (st.C_M, st.C_R, st.C_B), "1", "ISO 6336-1 method B"),
                     ("C_E, C_load", (st.C_E, st.C_load), "1", "material, low load"),
                     ("c'", st.c_single / N_PER_MM_UM, "N/(mm um)", "single stiffness"),
                     ("c_gamma_alpha", st.c_gamma_alpha / N_PER_MM_UM, "N/(mm um)",
                      "mesh stiffness (C_eps = %g)" % st.C_eps)]
        rows.append(("k0", self.params.k0, "N/m", "c_gamma_alpha b" if st is not None else "given"))
        if se is not None:
            rows += [("k_cp / k0", se.k_cos, "1", "single/double wave, ratio %g" % se.ratio),
                     ("series rms error", se.rms_error, "k0", "%d harmonics (wave rms %.4g)"
                      % (se.harmonics, se.rms_wave))]
        rows += [("m1, m2", self.masses, "kg", "solid blanks, or given"),
                 ("I1, I2", self.inertias, "kg m2", "solid blanks, or given")]

        def fmt(v):
            return ", ".join("%.6g" % x for x in v) if isinstance(v, tuple) else "%.6g" % v
        out = ["| quantity | value | unit | source |", "| --- | --- | --- | --- |"]
        out += [f"| {n} | {fmt(v)} | {u} | {src} |" for n, v, u, src in rows]
        return "\n".join(out + [f"- {n}" for n in self.notes])



#: GearPairParams fields that the geometry defines (give masses=/inertias=/k0=/k_cos= instead)
_DERIVED = ("n1", "R1", "R2", "m1", "m2", "I1", "I2")


def design_gear_pair(*, module, z1, z2, face_width, pressure_angle=math.radians(20.0), x1=0.0, x2=0.0,
                     h_aP=1.0, h_fP=1.25, rho_fP=0.38, min_tip_thickness=0.2,
                     E=STEEL_E, nu=STEEL_NU, E2=None, nu2=None, density=STEEL_DENSITY,
                     masses=None, inertias=None, specific_load=None, harmonics=None,
                     k0=None, k_cos=None, k_sin=None, **fields) -> GearPairDesign:
    """A spur gear pair from its geometry (SI; docs/physics.md section 9).

    Parameters
    ----------
    module, z1, z2, face_width, pressure_angle, x1, x2
        m_n [m], teeth, b [m], alpha_n [rad] (20 deg), profile shift coefficients.
    h_aP, h_fP, rho_fP
        Basic rack addendum, dedendum, root fillet radius in units of m_n (ISO 53: 1, 1.25, 0.38).
    min_tip_thickness
        Smallest tip thickness accepted, in units of m_n (0.2: a common design limit).
    E, nu, E2, nu2
        Young's modulus [Pa] and Poisson's ratio of gear 1 (and 2; default the same). Steel.
    density, masses, inertias
        Solid disc blanks on the reference circles of the given density [kg/m^3], or given
        (m1, m2) [kg] and (I1, I2) [kg m^2] (masses without inertias: discs of those masses).
    specific_load
        F_t K_A / b [N/m] for ISO's low-load factor (None: >= 100 N/mm).
    harmonics
        Harmonics of the stiffness series (1..NH_MAX of the kernels; default NH_MAX).
    k0, k_cos, k_sin
        Overrides: a given mean mesh stiffness [N/m] instead of ISO's, given relative harmonics
        instead of the rectangular wave's.
    **fields
        Any other :class:`GearPairParams` field, passed through: bearing data (length,
        diameter, clearance, viscosity, eps_contact, bearing_model), zeta_g, backlash (half
        backlash b along the line of action), e0/e_cos/e_sin (static transmission error),
        mesh_damping, gravity, g, unbalance1/2, torques M1, M2 (default: zero torques).
    """
    from gearfmu.physics.gearpair.kernels import NH_MAX     # the kernels' limit (numba: lazily)
    for name in _DERIVED:
        if name in fields:
            raise ParameterError(name, fields[name], "not given with a geometry: it is derived "
                                 "(use masses=, inertias= for the blanks)")
    known = {f.name for f in dataclasses.fields(GearPairParams)}
    for name in fields:
        if name not in known:
            raise ParameterError(name, fields[name], "a GearPairParams field or a geometry key "
                                 "(docs/physics.md section 9.5)")
    g = gear_geometry(module=module, z1=z1, z2=z2, face_width=face_width, pressure_angle=pressure_angle,
                      x1=x1, x2=x2, h_aP=h_aP, h_fP=h_fP, rho_fP=rho_fP, min_tip_thickness=min_tip_thickness)
    notes = []
    stiff = None
    if k0 is None:
        E2 = E if E2 is None else E2
        nu2 = nu if nu2 is None else nu2
        stiff = mesh_stiffness(g, E=(E, E2), nu=(nu, nu2), specific_load=specific_load)
        k0_si = stiff.k0
        if stiff.C_eps < 1:
            notes.append(f"eps_alpha = {g.eps_alpha:.4f} < 1.2: c_gamma_alpha = 0.9 c'(0.75 eps_alpha + 0.25) "
                         "(ISO 6336-1: about 10 % lower than the relation gives)")
        if g.x1 < g.x2:
            notes.append(f"x1 = {g.x1:g} < x2 = {g.x2:g}: the q' series is usually stated for x1 >= x2")
        if stiff.C_load < 1:
            notes.append(f"specific load below 100 N/mm: c' reduced by C_load = {stiff.C_load:.4f}")
    else:
        k0_si = checked_number("k0", k0, "N/m", positive=True)
        notes.append("k0 given (override): ISO 6336-1 stiffness not used")
    series = None
    if k_cos is None and k_sin is None:
        nh = NH_MAX if harmonics is None else harmonics
        if isinstance(nh, bool) or not isinstance(nh, numbers.Real) or int(nh) != nh or not 1 <= nh <= NH_MAX:
            raise ParameterError("harmonics", harmonics, f"integer 1..{NH_MAX} (the kernels' NH_MAX)")
        series = stiffness_series(g.eps_alpha, int(nh))
        kc, ks = series.k_cos, series.k_sin
    else:
        kc = () if k_cos is None else k_cos
        ks = () if k_sin is None else k_sin
        notes.append("k_cos/k_sin given (override): the single/double contact wave not used")
    # blanks
    rho = checked_number("density", density, "kg/m3", positive=True)
    if masses is None:
        mi = (blank(rho, g.r1, g.b)[0], blank(rho, g.r2, g.b)[0])
    else:
        mi = tuple(masses)
        if len(mi) != 2:
            raise ParameterError("masses", masses, "(m1, m2) [kg]")
        mi = (checked_number("masses[0]", mi[0], "kg", positive=True), checked_number("masses[1]", mi[1], "kg", positive=True))
    if inertias is None:
        Ii = (mi[0] * g.r1 * g.r1 / 2, mi[1] * g.r2 * g.r2 / 2)
    else:
        Ii = tuple(inertias)
        if len(Ii) != 2:
            raise ParameterError("inertias", inertias, "(I1, I2) [kg m^2]")
        Ii = (checked_number("inertias[0]", Ii[0], "kg m2", positive=True), checked_number("inertias[1]", Ii[1], "kg m2", positive=True))
    fields.setdefault("M1", TorqueLaw())
    fields.setdefault("M2", TorqueLaw())
    params = GearPairParams(n1=g.z1, R1=g.rb1, R2=g.rb2, m1=mi[0], m2=mi[1], I1=Ii[0], I2=Ii[1],
                            k0=k0_si, k_cos=tuple(kc), k_sin=tuple(ks), **fields)
    return GearPairDesign(g, stiff, series, mi, Ii, tuple(notes), params)
