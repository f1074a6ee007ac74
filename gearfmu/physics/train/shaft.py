r"""Shaft finite elements of the flexible train (paper section 4, eq. 21, Fig. 2).

Beam elements with five DOF per node: bending in the xz plane ``(x, theta_y)``, bending in
the yz plane ``(y, theta_x)`` and torsion ``theta_z``. Rotations are right-handed about the
fixed axes, so ``theta_y = dx/dz`` and ``theta_x = -dy/dz`` (the convention of ROSS and of
Friswell et al., *Dynamics of Rotating Machines*, 2010). Both planes use the same 4x4 beam
element in its plane-local DOFs ``(w, psi = dw/dz)``; the yz plane is mapped by
``D = diag(1, -1, 1, -1)``.

Global DOF order (:class:`ShaftModel`): all xz DOFs ``(x_0, ty_0, x_1, ty_1, ...)``, then
all yz DOFs ``(y_0, tx_0, ...)``, then the torsion DOFs ``(tz_0, ...)``. The stiffness and
the mass matrices are then block diagonal per plane exactly as eq. (21) writes
``K_A = diag(K_Ax, K_Ay, K_Az)``; only the gyroscopic matrix couples the two planes.

Element matrices (uniform circular section, ``phi = 12 E I / (kappa G A L^2)``, zero for
Euler-Bernoulli), Friswell et al. (2010) eqs. (5.86)-(5.95), also ROSS ``ShaftElement``:

* stiffness ``EI / ((1+phi) L^3) [[12, 6L, -12, 6L], [6L, (4+phi)L^2, -6L, (2-phi)L^2], ...]``;
* consistent translational mass ``rho A L / (840 (1+phi)^2) [m1 .. m6]`` and rotary inertia
  ``rho I / (30 L (1+phi)^2) [m7 .. m10]`` (both reduce to the classical 156/22/54/13 and
  36/3/4/1 matrices at ``phi = 0``);
* gyroscopic matrix from the kinetic-energy term ``Omega rho I_p theta_x' theta_y`` with the
  same rotation interpolation as the rotary inertia: per unit spin
  ``G[yz, xz] = -D R_p``, ``G[xz, yz] = R_p D`` with ``R_p`` the rotary matrix for
  ``rho I_p = 2 rho I``. A rigid disk of polar inertia ``I_p`` gives
  ``I_d theta_x'' + Omega I_p theta_y' = M_x``, ``I_d theta_y'' - Omega I_p theta_x' = M_y``
  (forward whirl stiffened);
* torsion: linear element, ``GJ/L [[1, -1], [-1, 1]]`` and ``rho J L / 6 [[2, 1], [1, 2]]``.

The gyroscopic matrices here are per unit spin [rad/s] about +z: multiply by the signed spin.

:class:`TrainGeometry` holds the documented geometry and material of the default train and
assembles its components A (motor + driving shaft + pinion + journal node) and C (journal
node + driven gear + driven shaft + load).

References
----------
.. [1] M. I. Friswell, J. E. T. Penny, S. D. Garvey, A. W. Lees, *Dynamics of Rotating
   Machines*, Cambridge University Press (2010), chapter 5.
.. [2] G. R. Cowper, "The shear coefficient in Timoshenko's beam theory", J. Appl. Mech. 33
   (1966) 335-340.
.. [3] S. Theodossiades, S. Natsiavas, J. Sound Vib. 243(4) (2001) 721-745, section 4.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gearfmu.errors import ParameterError
from gearfmu.physics.params import Bound

__all__ = ["Material", "STEEL", "shear_coefficient", "beam_element", "torsion_element",
           "Segment", "Disk", "PointSpring", "ShaftModel", "TrainGeometry", "NODE_DOFS"]

#: per-node DOF names, in the order of :meth:`ShaftModel.dof`
NODE_DOFS = ("x", "ty", "y", "tx", "tz")

_D = np.diag([1.0, -1.0, 1.0, -1.0])     # (y, theta_x) <-> (y, psi = dy/dz)


@dataclass(frozen=True)
class Material:
    """Linear elastic isotropic material: Young's modulus ``E`` [Pa], Poisson ratio ``nu`` [-],
    density ``rho`` [kg/m^3]; shear modulus ``G = E / (2 (1 + nu))``."""

    E: float
    nu: float
    rho: float

    def __post_init__(self):
        if not (math.isfinite(self.E) and self.E > 0):
            raise ParameterError("E", self.E, "> 0", "Pa")
        if not (-1.0 < self.nu < 0.5):
            raise ParameterError("nu", self.nu, "-1 < nu < 0.5")
        if not (math.isfinite(self.rho) and self.rho >= 0):
            raise ParameterError("rho", self.rho, ">= 0", "kg/m3")

    @property
    def G(self) -> float:
        """Shear modulus [Pa]."""
        return self.E / (2.0 * (1.0 + self.nu))


#: structural steel (E = 211 GPa as ROSS's ``steel``, nu = 0.3; rho = 7850 kg/m^3, the
#: density behind the gear masses of docs/physics.md section 5.1)
STEEL = Material(E=211e9, nu=0.3, rho=7850.0)


def shear_coefficient(nu: float, ratio: float = 0.0) -> float:
    """Timoshenko shear coefficient of a (hollow) circular section, Cowper (1966):
    ``kappa = 6 (1+nu)(1+r^2)^2 / ((7+6nu)(1+r^2)^2 + (20+12nu) r^2)``, ``r = d_in/d_out``
    (``6(1+nu)/(7+6nu)`` for a solid shaft)."""
    r2 = ratio * ratio
    a = (1.0 + r2) ** 2
    return 6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * r2)


def _section(d_out, d_in):
    A = math.pi * (d_out ** 2 - d_in ** 2) / 4.0
    I = math.pi * (d_out ** 4 - d_in ** 4) / 64.0
    return A, I, 2.0 * I


def beam_element(L, E, G, rho, A, I, kappa=None, *, shear=True, rotary_inertia=True):
    r"""Plane beam element in the DOFs ``(w1, psi1, w2, psi2)``, ``psi = dw/dz``.

    Parameters
    ----------
    L : float
        Element length [m].
    E, G, rho : float
        Young's and shear modulus [Pa], density [kg/m^3].
    A, I : float
        Section area [m^2] and second moment of area [m^4].
    kappa : float, optional
        Shear coefficient (needed when ``shear``).
    shear : bool
        Timoshenko shear deformation (``phi = 12 E I / (kappa G A L^2)``); else Euler-Bernoulli.
    rotary_inertia : bool
        Include the rotary inertia ``rho I`` in the mass matrix.

    Returns
    -------
    K, M, R : ndarray (4, 4)
        Stiffness, consistent mass (translational + rotary) and the rotary-inertia matrix per
        unit ``rho I`` (``R * rho * I_p`` is the gyroscopic kernel ``R_p``, see module doc).
    """
    phi = 12.0 * E * I / (kappa * G * A * L * L) if shear else 0.0
    p1 = 1.0 + phi
    L2 = L * L
    K = E * I / (p1 * L ** 3) * np.array([
        [12.0, 6 * L, -12.0, 6 * L],
        [6 * L, (4 + phi) * L2, -6 * L, (2 - phi) * L2],
        [-12.0, -6 * L, 12.0, -6 * L],
        [6 * L, (2 - phi) * L2, -6 * L, (4 + phi) * L2]])
    m1 = 312 + 588 * phi + 280 * phi ** 2
    m2 = (44 + 77 * phi + 35 * phi ** 2) * L
    m3 = 108 + 252 * phi + 140 * phi ** 2
    m4 = -(26 + 63 * phi + 35 * phi ** 2) * L
    m5 = (8 + 14 * phi + 7 * phi ** 2) * L2
    m6 = -(6 + 14 * phi + 7 * phi ** 2) * L2
    Mt = rho * A * L / (840.0 * p1 ** 2) * np.array([
        [m1, m2, m3, m4], [m2, m5, -m4, m6], [m3, -m4, m1, -m2], [m4, m6, -m2, m5]])
    m8 = (3 - 15 * phi) * L
    m9 = (4 + 5 * phi + 10 * phi ** 2) * L2
    m10 = (-1 - 5 * phi + 5 * phi ** 2) * L2
    R = 1.0 / (30.0 * L * p1 ** 2) * np.array([
        [36.0, m8, -36.0, m8], [m8, m9, -m8, m10], [-36.0, -m8, 36.0, -m8], [m8, m10, -m8, m9]])
    M = Mt + (rho * I * R if rotary_inertia else 0.0)
    return K, M, R


def torsion_element(L, G, J, rho):
    """Linear torsion element ``(tz1, tz2)``: stiffness ``GJ/L [[1,-1],[-1,1]]`` and consistent
    mass ``rho J L / 6 [[2,1],[1,2]]``."""
    k = G * J / L
    m = rho * J * L / 6.0
    return k * np.array([[1.0, -1.0], [-1.0, 1.0]]), m * np.array([[2.0, 1.0], [1.0, 2.0]])


@dataclass(frozen=True)
class Segment:
    """A uniform shaft segment of ``length`` [m], outer/inner diameter [m], meshed into
    ``n_elements`` equal beam elements."""

    length: float
    d_out: float
    d_in: float = 0.0
    material: Material = STEEL
    n_elements: int = 1

    def __post_init__(self):
        if not (self.length > 0 and self.d_out > self.d_in >= 0):
            raise ParameterError("Segment", self, "length > 0, d_out > d_in >= 0", "m")
        if int(self.n_elements) != self.n_elements or self.n_elements < 1:
            raise ParameterError("n_elements", self.n_elements, "integer >= 1")


@dataclass(frozen=True)
class Disk:
    """Rigid disk at ``node``: mass [kg], transverse (diametral) inertia ``Id`` and polar inertia
    ``Ip`` [kg m^2] (gyroscopic coupling ``Omega Ip``)."""

    node: int
    mass: float
    Id: float
    Ip: float


@dataclass(frozen=True)
class PointSpring:
    """Linear support spring from ``node`` to ground: ``kxx``, ``kyy`` [N/m] on the lateral DOFs
    (a rolling-element bearing, a motor or load support)."""

    node: int
    kxx: float
    kyy: float


class ShaftModel:
    r"""Assembled FE model of one shaft line with disks and point springs.

    Parameters
    ----------
    segments : sequence of Segment
        Consecutive segments from ``z = 0``; node 0 is at ``z = 0``.
    disks, springs : sequences of Disk, PointSpring
    shear : bool
        Timoshenko shear in every element (default); ``False``: Euler-Bernoulli.
    rotary_inertia : bool
        Rotary inertia of the shaft elements in the consistent mass.
    names : dict, optional
        Named nodes (``{"gear": 12, ...}``).

    Attributes
    ----------
    M, K : ndarray (n, n)
        Mass and stiffness, block diagonal per plane (eq. 21).
    G : ndarray (n, n)
        Gyroscopic matrix per unit spin about +z [kg m^2]; the equations of motion are
        ``M u'' + Omega G u' + K u = f``.
    z : ndarray
        Node positions [m].
    """

    def __init__(self, segments, disks=(), springs=(), *, shear=True, rotary_inertia=True,
                 names=None):
        self.segments = tuple(segments)
        self.disks = tuple(disks)
        self.springs = tuple(springs)
        self.names = dict(names or {})
        z = [0.0]
        elems = []
        for s in self.segments:
            h = s.length / s.n_elements
            for _ in range(s.n_elements):
                elems.append((len(z) - 1, h, s))
                z.append(z[-1] + h)
        self.z = np.array(z)
        nn = len(z)
        self.n_nodes = nn
        n = 5 * nn
        M = np.zeros((n, n))
        K = np.zeros((n, n))
        G = np.zeros((n, n))
        for i, h, s in elems:
            mat = s.material
            A, I, J = _section(s.d_out, s.d_in)
            kap = shear_coefficient(mat.nu, s.d_in / s.d_out)
            Ke, Me, Re = beam_element(h, mat.E, mat.G, mat.rho, A, I, kap, shear=shear,
                                      rotary_inertia=rotary_inertia)
            ix = self._plane_idx(0, i)
            iy = self._plane_idx(1, i)
            K[np.ix_(ix, ix)] += Ke
            M[np.ix_(ix, ix)] += Me
            K[np.ix_(iy, iy)] += _D @ Ke @ _D
            M[np.ix_(iy, iy)] += _D @ Me @ _D
            Rp = mat.rho * J * Re
            G[np.ix_(iy, ix)] += -_D @ Rp
            G[np.ix_(ix, iy)] += Rp @ _D
            Kt, Mt = torsion_element(h, mat.G, J, mat.rho)
            it = [4 * nn + i, 4 * nn + i + 1]
            K[np.ix_(it, it)] += Kt
            M[np.ix_(it, it)] += Mt
        for d in self.disks:
            self._check_node(d.node)
            for c, v in (("x", d.mass), ("y", d.mass), ("tx", d.Id), ("ty", d.Id), ("tz", d.Ip)):
                k = self.dof(d.node, c)
                M[k, k] += v
            a, b = self.dof(d.node, "tx"), self.dof(d.node, "ty")
            G[a, b] += d.Ip
            G[b, a] -= d.Ip
        for sp in self.springs:
            self._check_node(sp.node)
            K[self.dof(sp.node, "x"), self.dof(sp.node, "x")] += sp.kxx
            K[self.dof(sp.node, "y"), self.dof(sp.node, "y")] += sp.kyy
        self.M = 0.5 * (M + M.T)
        self.K = 0.5 * (K + K.T)
        self.G = 0.5 * (G - G.T)

    def _check_node(self, node):
        if not (0 <= node < self.n_nodes):
            raise ParameterError("node", node, f"0 <= node < {self.n_nodes}")

    def _plane_idx(self, plane, i):
        o = 2 * self.n_nodes * plane
        return [o + 2 * i, o + 2 * i + 1, o + 2 * i + 2, o + 2 * i + 3]

    @property
    def n_dof(self) -> int:
        return 5 * self.n_nodes

    def node(self, name_or_index) -> int:
        """Node index of a named node (or the index itself)."""
        if isinstance(name_or_index, str):
            return self.names[name_or_index]
        return int(name_or_index)

    def dof(self, node, comp: str) -> int:
        """Global index of DOF ``comp`` (one of ``x, ty, y, tx, tz``) at ``node`` (index or name)."""
        i = self.node(node)
        nn = self.n_nodes
        return {"x": 2 * i, "ty": 2 * i + 1, "y": 2 * nn + 2 * i, "tx": 2 * nn + 2 * i + 1,
                "tz": 4 * nn + i}[comp]

    def dof_names(self):
        """Names ``"<node>.<comp>"`` of all DOFs in global order (named nodes by name)."""
        inv = {v: k for k, v in self.names.items()}
        out = [""] * self.n_dof
        for i in range(self.n_nodes):
            for c in NODE_DOFS:
                out[self.dof(i, c)] = f"{inv.get(i, 'n%d' % i)}.{c}"
        return tuple(out)

    def kind(self):
        """Per DOF: 0 translation (m), 1 rotation (rad)."""
        k = np.ones(self.n_dof, dtype=int)
        for i in range(self.n_nodes):
            k[self.dof(i, "x")] = 0
            k[self.dof(i, "y")] = 0
        return k

    def translation(self, comp: str) -> np.ndarray:
        """Rigid translation along ``comp`` ('x' or 'y'): 1 on that DOF of every node."""
        u = np.zeros(self.n_dof)
        for i in range(self.n_nodes):
            u[self.dof(i, comp)] = 1.0
        return u

    def rotation(self) -> np.ndarray:
        """Rigid rotation about z: 1 on every torsion DOF."""
        u = np.zeros(self.n_dof)
        u[4 * self.n_nodes:] = 1.0
        return u

    def gravity(self, g: float, comp: str = "y") -> np.ndarray:
        """Consistent gravity load [N, N m] for acceleration ``g`` along +``comp``:
        ``g M u_rigid`` (exact for the consistent mass: the shape functions reproduce a
        rigid translation)."""
        return g * (self.M @ self.translation(comp))

    def modes(self):
        """All undamped natural frequencies [rad/s] and mass-normalised modes of the free
        structure (``scipy.linalg.eigh(K, M)``; near-zero eigenvalues clipped at 0)."""
        from scipy.linalg import eigh
        lam, V = eigh(self.K, self.M)
        return np.sqrt(np.clip(lam, 0.0, None)), V


#: the valid ranges of the TrainGeometry fields, (unit, Bound): the rule the Python check
#: raises ParameterError from and the FlexibleTrain FMU's variable ranges (fmus/_train.py)
GEOMETRY_BOUNDS = {
    "d_A": ("m", Bound(1e-3, 1.0)), "span_A": ("m", Bound(1e-3, 10.0)),
    "overhang_A": ("m", Bound(1e-3, 1.0)), "d_C": ("m", Bound(1e-3, 1.0)),
    "span_C": ("m", Bound(1e-3, 10.0)), "overhang_C": ("m", Bound(1e-3, 1.0)),
    "d_journal": ("m", Bound(1e-3, 1.0)),
    "motor_mass": ("kg", Bound(1e-3, 1e5)), "motor_Ip": ("kg.m2", Bound(1e-6, 1e4)),
    "motor_Id": ("kg.m2", Bound(1e-6, 1e4)), "load_mass": ("kg", Bound(1e-3, 1e5)),
    "load_Ip": ("kg.m2", Bound(1e-6, 1e4)), "load_Id": ("kg.m2", Bound(1e-6, 1e4)),
    "k_motor": ("N/m", Bound(1.0, 1e13)), "k_load": ("N/m", Bound(1.0, 1e13)),
    "face_width": ("m", Bound(1e-3, 1.0)),
}


@dataclass(frozen=True)
class TrainGeometry:
    r"""Geometry and material of the default geared train (paper Fig. 2), SI.

    The paper prints none of these; they are choices, sized around the nominal gear pair
    (docs/physics.md section 5) and its bearings (D = 35.56 mm):

    * stepped steel shafts: the journal ends have the bearing diameter ``D`` = 35.56 mm
      (paper), the spans 40 mm (driving) and 50 mm (driven, it carries twice the torque and
      the heavier gear and load). The nominal torque (10.6 N m on the pinion) stresses them
      below 1 MPa: stiffness, not strength, sets the sizes. The spans (0.30 m / 0.35 m) and
      diameters were chosen so that each component's sixth elastic free-interface mode
      (the first one the paper's 5-mode reduction deletes) lies above the train's 14th
      natural frequency: with thinner, longer shafts (35.56 mm, 0.4/0.5 m) the driven
      shaft's sixth mode falls at 0.27 omega0, inside that range, and modes 10-14 of the
      26-DOF model are 4-9 % off (the reduction is then simply too coarse, as the paper
      says its accuracy "is controlled by the number of flexible modes");
    * component A: motor rotor at ``z = 0`` on its own support (a point spring ``k_motor`` in
      x and y: the motor's rolling bearings lumped), shaft of ``span_A`` to the pinion, then
      ``overhang_A`` to the journal-bearing node at the shaft end (gear face 80 mm, bearing
      length 17 mm: 60 mm clears both);
    * component C mirrored: journal node at ``z = 0``, driven gear at ``overhang_C``, shaft
      of ``span_C`` to the load disk on its support ``k_load``;
    * motor rotor: a 9 kW class induction-motor rotor (the nominal torque at
      Omega1 = 0.2 is 9 kW), 15 kg, diameter 120 mm, length 200 mm: ``Ip = m r^2 / 2``,
      ``Id = m (3 r^2 + l^2) / 12``; load: a 40 kg fan/pump impeller, ``Ip`` = 0.8 kg m^2;
    * support stiffness 5e7 N/m (a pair of deep-groove ball bearings lumped), a few times
      the film stiffness. One point support per component (its journal bearing, part of the
      super-element B, is the other) leaves the free component exactly three rigid-body
      modes, two tilts about the support and the torsional rotation: the paper's count;
    * the complete (unreduced) model meshes every span with elements of at most
      ``element_length`` = 25 mm (about 0.7 D: Timoshenko elements are accurate there).

    Gear masses and inertias come from :class:`gearfmu.physics.params.GearPairParams`; the gears'
    transverse inertia is that of a solid disc of face width ``face_width``:
    ``Id = m (3 r^2 + b^2) / 12`` with ``r`` from ``Ip = m r^2 / 2``.
    """

    material: Material = STEEL
    d_A: float = 40e-3              #: driving-shaft diameter, motor to pinion [m]
    span_A: float = 0.30            #: motor to pinion [m]
    overhang_A: float = 0.06        #: pinion to journal bearing 1 [m]
    d_C: float = 50e-3              #: driven-shaft diameter, driven gear to load [m]
    span_C: float = 0.35            #: driven gear to load [m]
    overhang_C: float = 0.06        #: journal bearing 2 to driven gear [m]
    d_journal: float = 35.56e-3     #: diameter of the journal ends [m] (= bearing D, paper)
    motor_mass: float = 15.0        #: [kg]
    motor_Ip: float = 0.027         #: [kg m^2]
    motor_Id: float = 0.064         #: [kg m^2]
    load_mass: float = 40.0         #: [kg]
    load_Ip: float = 0.8            #: [kg m^2]
    load_Id: float = 0.45           #: [kg m^2]
    k_motor: float = 5e7            #: motor support stiffness, x and y [N/m]
    k_load: float = 5e7             #: load support stiffness, x and y [N/m]
    face_width: float = 0.08        #: gear face width (transverse inertia) [m]
    element_length: float = 0.025   #: largest element of the complete FE model [m]
    shear: bool = True              #: Timoshenko shear deformation
    rotary_inertia: bool = True     #: rotary inertia of the shaft elements

    def __post_init__(self):
        for name, (unit, bound) in GEOMETRY_BOUNDS.items():
            if not bound.ok(getattr(self, name)):
                raise bound.error(name, getattr(self, name), unit)
        v = self.element_length
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ParameterError("element_length", v, "> 0", "m")

    def _n(self, length):
        return max(1, int(math.ceil(length / self.element_length - 1e-9)))

    @staticmethod
    def gear_Id(m, Ip, b):
        """Transverse inertia of a solid disc of mass m, polar inertia Ip, face width b."""
        r2 = 2.0 * Ip / m
        return m * (3.0 * r2 + b * b) / 12.0

    def component_A(self, gear, *, refine: int = 1) -> ShaftModel:
        """Component A: motor rotor (node "motor", support spring) - shaft - pinion ("gear",
        mass m1, polar inertia I1) - journal node ("bearing", shaft end). ``gear`` is a
        :class:`~gearfmu.physics.params.GearPairParams`; ``refine`` multiplies the element count."""
        n1 = self._n(self.span_A) * refine
        n2 = self._n(self.overhang_A) * refine
        segs = [Segment(self.span_A, self.d_A, material=self.material, n_elements=n1),
                Segment(self.overhang_A, self.d_journal, material=self.material, n_elements=n2)]
        names = {"motor": 0, "gear": n1, "bearing": n1 + n2}
        disks = [Disk(0, self.motor_mass, self.motor_Id, self.motor_Ip),
                 Disk(n1, gear.m1, self.gear_Id(gear.m1, gear.I1, self.face_width), gear.I1)]
        springs = [PointSpring(0, self.k_motor, self.k_motor)]
        return ShaftModel(segs, disks, springs, shear=self.shear,
                          rotary_inertia=self.rotary_inertia, names=names)

    def component_C(self, gear, *, refine: int = 1) -> ShaftModel:
        """Component C: journal node ("bearing", shaft end) - driven gear ("gear", m2, I2) -
        shaft - load disk ("load", support spring)."""
        n1 = self._n(self.overhang_C) * refine
        n2 = self._n(self.span_C) * refine
        segs = [Segment(self.overhang_C, self.d_journal, material=self.material, n_elements=n1),
                Segment(self.span_C, self.d_C, material=self.material, n_elements=n2)]
        names = {"bearing": 0, "gear": n1, "load": n1 + n2}
        disks = [Disk(n1, gear.m2, self.gear_Id(gear.m2, gear.I2, self.face_width), gear.I2),
                 Disk(n1 + n2, self.load_mass, self.load_Id, self.load_Ip)]
        springs = [PointSpring(n1 + n2, self.k_load, self.k_load)]
        return ShaftModel(segs, disks, springs, shear=self.shear,
                          rotary_inertia=self.rotary_inertia, names=names)
