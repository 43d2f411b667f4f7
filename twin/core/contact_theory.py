"""Closed-form contact and sheet physics the twin is calibrated against (pure math, SI units).

This module owns two pieces of textbook theory, with no MuJoCo in sight:

1. Rolling-contact creep coefficients of a rubber-covered nip roller on paper. Paper is far
   stiffer than the rubber tyre, so the counter-surface is treated as rigid. In the linear
   (Kalker) regime the tangential force is F = K * creepage (creepage = slip speed / rolling
   speed), valid up to the Coulomb limit mu N. Point contact (a crowned tyre): Hertz + Kalker's
   linear theory. Line contact (a cylindrical tyre of width w): Hertz + Carter's 2-D solution.

2. The buckle of a sheet on a platen as a heavy-elastica "ruck" (Vella, Boudaoud & Adda-Bedia,
   Phys. Rev. Lett. 103, 174301 (2009)): the lifted length, height, end load and shape of the
   bump a given excess length makes in a sheet of bending rigidity D and weight per area q.

Every public function validates its inputs and raises `twin.core.errors.ConfigError`, naming the
argument and its value, for a non-finite or out-of-range one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from twin.core.errors import ConfigError

__all__ = [
    "DEFAULT_NIP_FORCE_N",
    "GRAVITY_M_S2",
    "KALKER_CIRCULAR_C11",
    "KALKER_CIRCULAR_C22",
    "KALKER_CIRCULAR_POISSON",
    "RUCK_DAMPING_COEFF",
    "RUCK_EXCESS_COEFF",
    "RUCK_HEIGHT_COEFF",
    "RUCK_KL",
    "RUCK_MASS_COEFF",
    "RUCK_PUSH_COEFF",
    "TAN_ROOT",
    "TYPICAL_ROLLER",
    "OperatingPoint",
    "Roller",
    "Ruck",
    "bending_rigidity_n_m",
    "default_creep_coefficients_n",
    "default_relaxation_lengths_m",
    "hertz_point_radius_m",
    "kalker_circular_coefficients",
    "line_contact_creep_n",
    "mindlin_tangential_stiffness_n_m",
    "operating_point",
    "point_contact_creep_n",
    "ruck",
    "ruck_damping_n_s_m",
    "ruck_excess_length_m",
    "ruck_excess_of_height_m",
    "ruck_length_m",
    "ruck_mass_kg",
    "ruck_shape",
    "sheet_weight_n_m2",
]


# --------------------------------------------------------------------------- input checks


def _positive(name: str, value: float) -> float:
    """`value` as a float if it is a finite number > 0, else a `ConfigError` naming it."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a finite positive number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(x) or x <= 0.0:
        raise ConfigError(f"{name} must be a finite positive number, got {value!r}")
    return x


def _poisson(name: str, value: float) -> float:
    """`value` as a float if it is a finite Poisson's ratio in [0, 0.5], else a `ConfigError`.

    Negative (auxetic) ratios are rejected: neither rubber nor paper is auxetic, and Kalker's
    table (`kalker_circular_coefficients`) covers 0 <= nu <= 0.5 only.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a finite number in [0, 0.5], got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(x) or not 0.0 <= x <= 0.5:
        raise ConfigError(f"{name} must be a finite number in [0, 0.5], got {value!r}")
    return x


# --------------------------------------------------------------------------- part 1: nip creep

#: Poisson's ratios of Kalker's table, and his linear creep coefficients for a circular
#: contact (semi-axis ratio a/b = 1): C11 longitudinal (along rolling), C22 lateral (across).
#: Source: J. J. Kalker, "On the rolling contact of two elastic bodies in the presence of dry
#: friction", thesis, Delft (1967); the g = a/b = 1 row of his table, as in Kalker,
#: "Three-Dimensional Elastic Bodies in Rolling Contact" (1990) and Johnson, "Contact
#: Mechanics" (1985) ch. 8. At nu = 0 the circular values are C11 = C22 = 3.40 (3.29 is the
#: g = 0.9 row of the same table).
KALKER_CIRCULAR_POISSON: tuple[float, float, float] = (0.0, 0.25, 0.5)
KALKER_CIRCULAR_C11: tuple[float, float, float] = (3.40, 4.12, 5.20)
KALKER_CIRCULAR_C22: tuple[float, float, float] = (3.40, 3.67, 3.98)


def kalker_circular_coefficients(poisson: float = 0.5) -> tuple[float, float]:
    """Kalker's linear creep coefficients (C11, C22) of a circular contact at Poisson's `poisson`.

    Source: Kalker (1967) thesis, the a/b = 1 row of his table of C_ij (reproduced in Kalker
    1990 and Johnson 1985 ch. 8): C11 = 3.40, 4.12, 5.20 and C22 = 3.40, 3.67, 3.98 at
    nu = 0, 0.25, 0.5. Between the tabulated ratios the values are interpolated *linearly in
    nu* (an approximation of this module's; Kalker's CONTACT code interpolates 1/C on a
    parabola instead, which differs by under 1 % here). Exact at the three tabulated ratios.
    """
    nu = _poisson("poisson", poisson)
    c11 = float(np.interp(nu, KALKER_CIRCULAR_POISSON, KALKER_CIRCULAR_C11))
    c22 = float(np.interp(nu, KALKER_CIRCULAR_POISSON, KALKER_CIRCULAR_C22))
    return c11, c22


def hertz_point_radius_m(
    normal_force_n: float, radius_m: float, modulus_pa: float, poisson: float = 0.5
) -> float:
    """Hertz contact radius a of an elastic sphere of radius R pressed on a rigid flat by N.

    a = (3 N R / (4 E*))^(1/3), E* = E / (1 - nu^2) (the rigid counter-surface adds nothing
    to 1/E*). Source: H. Hertz (1882); Johnson, "Contact Mechanics" (1985) ch. 4, the
    circular point contact. Example: R = 20 mm, E = 5 MPa, nu = 0.5, N = 2 N gives 1.65 mm.
    """
    n = _positive("normal_force_n", normal_force_n)
    r = _positive("radius_m", radius_m)
    e = _positive("modulus_pa", modulus_pa)
    nu = _poisson("poisson", poisson)
    e_star = e / (1.0 - nu * nu)
    return (3.0 * n * r / (4.0 * e_star)) ** (1.0 / 3.0)


def point_contact_creep_n(
    normal_force_n: float, radius_m: float, modulus_pa: float, poisson: float = 0.5
) -> tuple[float, float]:
    """Linear creep coefficients (K_along, K_across) in N of a crowned rubber tyre on a rigid sheet.

    Kalker's linear theory for a circular Hertz contact: F_x = G a^2 C11 xi_x and
    F_y = G a^2 C22 xi_y (xi: creepage, slip speed over rolling speed), so
    K = G a^2 (C11, C22), with a from `hertz_point_radius_m` and C from
    `kalker_circular_coefficients`. G is Kalker's combined shear modulus,
    1/G = (1/G1 + 1/G2) / 2; the counter-surface is rigid (G2 infinite), so
    G = 2 G1 = E / (1 + nu) (2E/3 for incompressible rubber). Valid while |F| < mu N.
    Sources: Kalker (1967) thesis; Johnson, "Contact Mechanics" (1985) ch. 8.
    Example: R = 20 mm, E = 5 MPa, nu = 0.5, N = 2 N gives about (47 N, 36 N).
    Scaling: K is proportional to N^(2/3) E^(1/3) R^(2/3).
    """
    a = hertz_point_radius_m(normal_force_n, radius_m, modulus_pa, poisson)
    nu = float(poisson)
    g = float(modulus_pa) / (1.0 + nu)
    c11, c22 = kalker_circular_coefficients(nu)
    return g * a * a * c11, g * a * a * c22


def mindlin_tangential_stiffness_n_m(
    normal_force_n: float, radius_m: float, modulus_pa: float, poisson: float = 0.5
) -> float:
    """Tangential stiffness k_t in N/m of a Hertz point contact of a rubber sphere on a rigid flat.

    Mindlin (1949): a tangential force Q on a circular contact of radius a displaces the
    bodies by Q / k_t with k_t = 8 a / ((2 - nu1) / G1 + (2 - nu2) / G2), here
    k_t = 8 G1 a / (2 - nu1) (the counter-surface rigid), G1 = E / (2 (1 + nu)) the rubber's
    own shear modulus and a from `hertz_point_radius_m`. This is the compliance of the contact
    patch that sits in series with the creep: it is why traction builds up over a rolled
    distance (the relaxation length, `Roller.relaxation_lengths_m`) and does not jump with the
    creepage. Sources: R. D. Mindlin, J. Appl. Mech. 16, 259 (1949); Johnson, "Contact
    Mechanics" (1985) ch. 7. Example: R = 20 mm, E = 5 MPa, nu = 0.5, N = 2 N gives about
    14.7 kN/m.
    """
    a = hertz_point_radius_m(normal_force_n, radius_m, modulus_pa, poisson)
    nu = float(poisson)
    g1 = float(modulus_pa) / (2.0 * (1.0 + nu))
    return 8.0 * g1 * a / (2.0 - nu)


def line_contact_creep_n(
    normal_force_n: float,
    radius_m: float,
    width_m: float,
    modulus_pa: float,
    poisson: float = 0.5,
) -> float:
    """Linear creep coefficient K in N of a cylindrical rubber tyre of width w on a rigid sheet.

    Hertz line contact: half-width a = sqrt(4 P' R / (pi E*)), P' = N / w,
    E* = E / (1 - nu^2). Carter's 2-D rolling solution (F. W. Carter, Proc. R. Soc. Lond. A
    112, 151 (1926); Johnson, "Contact Mechanics" (1985) ch. 8) gives the creep curve
    xi = (mu a / R) (1 - sqrt(1 - Q / (mu N))) for a tangential force Q <= mu N; its initial
    slope K = dQ/dxi at Q = 0 is 2 R N / a, independent of mu. Example: R = 20 mm,
    w = 10 mm, N = 2 N, E = 5 MPa, nu = 0.5 gives about 91 N.

    Carter's theory is longitudinal (along rolling) only. The single K returned here is that
    longitudinal coefficient; using it across the rolling direction too (as `Roller` does) is
    an approximation.
    """
    n = _positive("normal_force_n", normal_force_n)
    r = _positive("radius_m", radius_m)
    w = _positive("width_m", width_m)
    e = _positive("modulus_pa", modulus_pa)
    nu = _poisson("poisson", poisson)
    e_star = e / (1.0 - nu * nu)
    a = math.sqrt(4.0 * (n / w) * r / (math.pi * e_star))
    return 2.0 * r * n / a


@dataclass(frozen=True)
class Roller:
    """A rubber-covered nip roller rolling on paper (treated as a rigid counter-surface).

    `width_m` None means a crowned (spherical) tyre of the roller's radius: a Hertz point
    contact with Kalker's coefficients (`point_contact_creep_n`). A width means a cylindrical
    tyre: a Hertz line contact with Carter's coefficient (`line_contact_creep_n`), used for
    both directions (an approximation across).
    """

    radius_m: float
    modulus_pa: float
    poisson: float = 0.5
    width_m: float | None = None

    def __post_init__(self) -> None:
        """Validate the fields (ConfigError naming the bad one); see `_positive`/`_poisson`."""
        _positive("radius_m", self.radius_m)
        _positive("modulus_pa", self.modulus_pa)
        _poisson("poisson", self.poisson)
        if self.width_m is not None:
            _positive("width_m", self.width_m)

    def creep_coefficients_n(self, normal_force_n: float) -> tuple[float, float]:
        """(K_along, K_across) in N at nip force `normal_force_n`.

        Point contact: Kalker's linear theory (`point_contact_creep_n`). Line contact: Carter's
        initial slope (`line_contact_creep_n`) for both directions.
        """
        if self.width_m is None:
            return point_contact_creep_n(
                normal_force_n, self.radius_m, self.modulus_pa, self.poisson
            )
        k = line_contact_creep_n(
            normal_force_n, self.radius_m, self.width_m, self.modulus_pa, self.poisson
        )
        return k, k

    def relaxation_lengths_m(self, normal_force_n: float) -> tuple[float, float]:
        """(sigma_along, sigma_across) in m: the distance the roller rolls while its traction
        builds up to 1 - 1/e of a step in creepage (the first-order law of rolling contact,
        (sigma / V) dF/dt + F = K x creepage; `twin.plants.mujoco.nip_law`).

        The contact patch's tangential stiffness k_t sits in series with the creep, so
        sigma = K / k_t in each direction. Point contact: k_t is Mindlin's
        (`mindlin_tangential_stiffness_n_m`), and sigma = K / k_t is a multiple of the contact
        radius (about 1.95 a along and 1.5 a across at nu = 0.5; 3.2 and 2.5 mm for the typical
        roller at 2 N), as Kalker's and the tyre models' transient theory gives (Pacejka,
        "Tire and Vehicle Dynamics" (2012) ch. 7; Johnson (1985) ch. 8). Line contact: the
        patch has no finite 2-D tangential stiffness; sigma is taken as the contact width 2a
        (Carter's transient reaches its steady state within about one contact width), an
        approximation stated, in both directions.
        """
        if self.width_m is None:
            along, across = self.creep_coefficients_n(normal_force_n)
            k_t = mindlin_tangential_stiffness_n_m(
                normal_force_n, self.radius_m, self.modulus_pa, self.poisson
            )
            return along / k_t, across / k_t
        e_star = self.modulus_pa / (1.0 - self.poisson * self.poisson)
        n = _positive("normal_force_n", normal_force_n)
        a = math.sqrt(4.0 * (n / self.width_m) * self.radius_m / (math.pi * e_star))
        return 2.0 * a, 2.0 * a


#: A typical nip tyre: rubber (polyurethane or EPDM, Shore A ~60, Young's modulus ~5 MPa,
#: incompressible nu = 0.5) of the paper's 20 mm roller radius, crowned so the contact is
#: point-like (Hertz circle + Kalker).
TYPICAL_ROLLER = Roller(radius_m=0.020, modulus_pa=5e6)

#: The nip's normal force, N.
DEFAULT_NIP_FORCE_N = 2.0


def default_relaxation_lengths_m() -> tuple[float, float]:
    """(sigma_along, sigma_across) of `TYPICAL_ROLLER` at `DEFAULT_NIP_FORCE_N`: about
    (3.2 mm, 2.5 mm). Source: `Roller.relaxation_lengths_m` (Hertz, Kalker, Mindlin)."""
    return TYPICAL_ROLLER.relaxation_lengths_m(DEFAULT_NIP_FORCE_N)


def default_creep_coefficients_n() -> tuple[float, float]:
    """(K_along, K_across) of `TYPICAL_ROLLER` at `DEFAULT_NIP_FORCE_N`: about (47 N, 36 N).

    Source: `point_contact_creep_n` (Hertz; Kalker 1967 linear theory).
    """
    return TYPICAL_ROLLER.creep_coefficients_n(DEFAULT_NIP_FORCE_N)


# --------------------------------------------------------------------------- part 2: the ruck

#: x1, the first positive root of tan x = x (x1 = 4.4934...).
TAN_ROOT = 4.493409457909064

#: k l of the ruck: twice `TAN_ROOT` (8.9868...), k^2 = P / D.
RUCK_KL = 2.0 * TAN_ROOT

#: P = RUCK_PUSH_COEFF * D / l^2 (RUCK_KL^2 = 16 x1^2 = 80.763...).
RUCK_PUSH_COEFF = RUCK_KL**2

#: h = RUCK_HEIGHT_COEFF * q l^4 / D, with
#: RUCK_HEIGHT_COEFF = (x1^2/2 + 1 + sqrt(1 + x1^2)) / (16 x1^4) = 2.4068...e-3.
RUCK_HEIGHT_COEFF = (TAN_ROOT**2 / 2.0 + 1.0 + math.sqrt(1.0 + TAN_ROOT**2)) / (16.0 * TAN_ROOT**4)

#: Delta = RUCK_EXCESS_COEFF * q^2 l^7 / D^2, with RUCK_EXCESS_COEFF = 5 / (768 x1^4)
#: = 1.5970...e-5 (about 1 / 62617).
RUCK_EXCESS_COEFF = 5.0 / (768.0 * TAN_ROOT**4)


#: Standard gravity (m/s^2): a sheet's weight on the platen.
GRAVITY_M_S2 = 9.81


def sheet_weight_n_m2(grammage_g_m2: float) -> float:
    """A sheet's weight per area q (N/m^2) from its grammage: the ruck law's load."""
    return grammage_g_m2 * 1e-3 * GRAVITY_M_S2


def bending_rigidity_n_m(
    youngs_modulus_pa: float, thickness_m: float, poisson_ratio: float
) -> float:
    """Bending rigidity D = E t^3 / (12 (1 - nu^2)) of a plate, N m (per unit fold length).

    Source: the Kirchhoff plate (flexural) rigidity; e.g. Timoshenko & Woinowsky-Krieger,
    "Theory of Plates and Shells" (1959) ch. 1. Example: office paper E = 4 GPa, t = 0.1 mm,
    nu = 0.3 gives 3.66e-4 N m.
    """
    e = _positive("youngs_modulus_pa", youngs_modulus_pa)
    t = _positive("thickness_m", thickness_m)
    nu = _poisson("poisson_ratio", poisson_ratio)
    return e * t**3 / (12.0 * (1.0 - nu * nu))


@dataclass(frozen=True)
class Ruck:
    """A heavy-elastica ruck (Vella et al., PRL 103, 174301 (2009)); built by `ruck`.

    `length_m`: the lifted length l. `height_m`: the height h = w(0) at its centre.
    `push_n`: the compressive end load P times the fold length (the total push on the sheet).
    `excess_length_m`: the excess length Delta stored in the ruck.
    """

    length_m: float
    height_m: float
    push_n: float
    excess_length_m: float

    def __post_init__(self) -> None:
        """Validate the fields (ConfigError naming the bad one)."""
        for name in ("length_m", "height_m", "push_n", "excess_length_m"):
            _positive(name, getattr(self, name))


def ruck_excess_length_m(
    length_m: float, bending_rigidity_n_m: float, weight_per_area_n_m2: float
) -> float:
    """Excess length Delta = RUCK_EXCESS_COEFF q^2 l^7 / D^2 of a ruck of lifted length l.

    Source: Vella, Boudaoud & Adda-Bedia, PRL 103, 174301 (2009), small-slope heavy elastica;
    the constant is derived in `ruck` (Delta = 5 q^2 l^7 / (768 x1^4 D^2)).
    """
    ell = _positive("length_m", length_m)
    d = _positive("bending_rigidity_n_m", bending_rigidity_n_m)
    q = _positive("weight_per_area_n_m2", weight_per_area_n_m2)
    return RUCK_EXCESS_COEFF * q * q * ell**7 / (d * d)


def ruck_length_m(
    excess_length_m: float, bending_rigidity_n_m: float, weight_per_area_n_m2: float
) -> float:
    """Lifted length l = (Delta D^2 / (RUCK_EXCESS_COEFF q^2))^(1/7) of a ruck of excess Delta.

    The inverse of `ruck_excess_length_m`. Source: Vella, Boudaoud & Adda-Bedia, PRL 103,
    174301 (2009); the constant is derived in `ruck`.
    """
    delta = _positive("excess_length_m", excess_length_m)
    d = _positive("bending_rigidity_n_m", bending_rigidity_n_m)
    q = _positive("weight_per_area_n_m2", weight_per_area_n_m2)
    return (delta * d * d / (RUCK_EXCESS_COEFF * q * q)) ** (1.0 / 7.0)


def ruck(
    excess_length_m: float,
    bending_rigidity_n_m: float,
    weight_per_area_n_m2: float,
    fold_length_m: float = 1.0,
) -> Ruck:
    """The ruck a sheet of rigidity D and weight q on a rigid floor forms to store excess Delta.

    Source: D. Vella, A. Boudaoud & M. Adda-Bedia, "Statics and inertial dynamics of a ruck
    in a rug", Phys. Rev. Lett. 103, 174301 (2009); the small-slope solution below is derived
    here. With s from the ruck's centre, L = l/2 and end load P (per unit fold length),
    the lifted part obeys

        D w'''' + P w'' = -q,   w(+-L) = w'(+-L) = w''(+-L) = 0

    (the sheet leaves the floor tangentially with zero curvature). With k^2 = P/D, the
    symmetric solution is w = A + B cos(k s) - q s^2 / (2P). w'(L) = 0 and w''(L) = 0 give
    B = -q L / (P k sin kL) = -q / (P k^2 cos kL), hence tan(kL) = kL: kL = x1 = 4.4934
    (`TAN_ROOT`), k l = 8.9868, P = 16 x1^2 D / l^2 = 80.763 D / l^2. With
    c = q / (P k^2) = q L^4 / (D x1^4) and 1/cos x1 = -sqrt(1 + x1^2) (cos x1 < 0):

        w(s) = c [ (x1^2 - (k s)^2) / 2 + 1 + sqrt(1 + x1^2) cos(k s) ],  |s| <= L

        h = w(0) = c (x1^2/2 + 1 + sqrt(1 + x1^2)) = 2.4068e-3 q l^4 / D

    The excess length, Delta = (1/2) int_{-L}^{L} w'^2 ds = c^2 k int_0^{x1}
    (u - sin u / cos x1)^2 du; with sin x1 = x1 cos x1 the cross term vanishes and the
    integral is x1^3/3 + x1^3/2 = 5 x1^3 / 6, so

        Delta = 5 q^2 l^7 / (768 x1^4 D^2) = 1.5970e-5 q^2 l^7 / D^2,
        l = (Delta D^2 / (1.5970e-5 q^2))^(1/7).

    `push_n` is P times `fold_length_m`. Small-slope theory: valid while h << l. Example:
    D = 3.66e-4 N m, q = 0.08 * 9.81 N/m^2, Delta = 5 um: l = 94.7 mm, h = 0.414 mm and
    over a 0.42 m fold P = 1.39 N.
    """
    d = _positive("bending_rigidity_n_m", bending_rigidity_n_m)
    q = _positive("weight_per_area_n_m2", weight_per_area_n_m2)
    fold = _positive("fold_length_m", fold_length_m)
    ell = ruck_length_m(excess_length_m, d, q)
    return Ruck(
        length_m=ell,
        height_m=RUCK_HEIGHT_COEFF * q * ell**4 / d,
        push_n=RUCK_PUSH_COEFF * d / ell**2 * fold,
        excess_length_m=float(excess_length_m),
    )


def _ruck_mass_coefficient() -> float:
    """The integral over the ruck, xi = s / l from -1/2 to 1/2, of ((4/7) F - (1/7) xi F')^2,
    F the ruck's normalised shape (`ruck_shape`): 0.13459 (trapezoidal rule, 2e5 intervals)."""
    xi = np.linspace(-0.5, 0.5, 200_001)
    x1, root = TAN_ROOT, math.sqrt(1.0 + TAN_ROOT**2)
    norm = x1 * x1 / 2.0 + 1.0 + root
    f = ((x1 * x1 - (2.0 * x1 * xi) ** 2) / 2.0 + 1.0 + root * np.cos(2.0 * x1 * xi)) / norm
    df = (-4.0 * x1 * x1 * xi - 2.0 * x1 * root * np.sin(2.0 * x1 * xi)) / norm
    g = 4.0 / 7.0 * f - 1.0 / 7.0 * xi * df
    return float(np.sum((g[1:] ** 2 + g[:-1] ** 2) / 2.0 * np.diff(xi)))


#: (`ruck_mass_kg`) The ruck's shape integral of its kinetic energy per delta_dot^2.
RUCK_MASS_COEFF = _ruck_mass_coefficient()


def ruck_mass_kg(r: Ruck, mass_per_area_kg_m2: float, fold_length_m: float) -> float:
    """The ruck's effective mass against its excess length delta: its kinetic energy is
    (1/2) M delta_dot^2 while it grows or shrinks through its equilibrium shapes.

    With w = h F(s / l), h ~ delta^(4/7) and l ~ delta^(1/7) (`ruck`), dw/ddelta =
    (h / delta) ((4/7) F - (1/7) xi F'(xi)), xi = s / l, so by Rayleigh's method
    M = rho L l (h / delta)^2 RUCK_MASS_COEFF (rho the sheet's mass per area, L the fold's
    length): 2.9 kg at 5 um for 80 g/m^2 paper over a 0.42 m fold, a 10 g sheet. Filling a
    ruck means lifting it: at 5 um its height grows 83 times faster than delta. Scales as
    delta^(-5/7). This is the inertia that makes a small buckle slow to answer the nips (the
    twin's open loop diverges at 150 1/s at 5 um on the typical roller: `twin.plants.analytic`'s
    buckle mode with this M gives 150-170 1/s)."""
    rho = _positive("mass_per_area_kg_m2", mass_per_area_kg_m2)
    fold = _positive("fold_length_m", fold_length_m)
    return rho * fold * r.length_m * (r.height_m / r.excess_length_m) ** 2 * RUCK_MASS_COEFF


def _ruck_damping_coefficient() -> float:
    """The integral over the ruck, xi = s / l from -1/2 to 1/2, of ((2/7) F2 - (1/7) xi F3)^2,
    F the ruck's normalised shape (`ruck_shape`), F2 and F3 its second and third derivatives:
    68.507 (trapezoidal rule, 2e5 intervals)."""
    xi = np.linspace(-0.5, 0.5, 200_001)
    x1, root = TAN_ROOT, math.sqrt(1.0 + TAN_ROOT**2)
    norm = x1 * x1 / 2.0 + 1.0 + root
    f2 = (-4.0 * x1 * x1 - 4.0 * x1 * x1 * root * np.cos(2.0 * x1 * xi)) / norm
    f3 = 8.0 * x1**3 * root * np.sin(2.0 * x1 * xi) / norm
    g = 2.0 / 7.0 * f2 - 1.0 / 7.0 * xi * f3
    return float(np.sum((g[1:] ** 2 + g[:-1] ** 2) / 2.0 * np.diff(xi)))


#: (`ruck_damping_n_s_m`) The ruck's shape integral of its bending dissipation per delta_dot^2.
RUCK_DAMPING_COEFF = _ruck_damping_coefficient()


def ruck_damping_n_s_m(
    r: Ruck, bending_rigidity_n_m: float, fold_length_m: float, bending_damping_s: float
) -> float:
    """The ruck's viscous damping against its excess length delta, for a sheet whose bending
    moment has a viscous part tau D kappa_dot (Kelvin-Voigt, tau = `bending_damping_s`: the
    twin's strip hinges are damped at stiffness x `sheet.hinge_damping_s`).

    The dissipation tau D L int kappa_dot^2 ds through the ruck's equilibrium shapes, with
    kappa = (h / l^2) F''(xi), h / l^2 ~ delta^(2/7) and l ~ delta^(1/7) (`ruck`), is
    c delta_dot^2 with c = tau D L l (h / (l^2 delta))^2 RUCK_DAMPING_COEFF: 85 N s/m at 5 um
    for 80 g/m^2 paper over a 0.42 m fold at tau = 1 ms. Scales as delta^(-9/7)."""
    d = _positive("bending_rigidity_n_m", bending_rigidity_n_m)
    fold = _positive("fold_length_m", fold_length_m)
    if not (math.isfinite(bending_damping_s) and bending_damping_s >= 0.0):
        raise ConfigError(f"bending_damping_s must be >= 0, got {bending_damping_s!r}")
    curvature_rate = r.height_m / (r.length_m**2 * r.excess_length_m)
    return bending_damping_s * d * fold * r.length_m * curvature_rate**2 * RUCK_DAMPING_COEFF


def ruck_excess_of_height_m(
    height_m: float, bending_rigidity_n_m: float, weight_per_area_n_m2: float
) -> float:
    """The excess length Delta of the ruck that stands `height_m` high: the inverse of `ruck`'s
    h = RUCK_HEIGHT_COEFF q l^4 / D through l, Delta = RUCK_EXCESS_COEFF q^2 l^7 / D^2 (Vella,
    Boudaoud & Adda-Bedia, PRL 103, 174301 (2009)); 0 for a flat sheet (h <= 0).
    What a distance sensor over the ruck gives of the buckle."""
    d = _positive("bending_rigidity_n_m", bending_rigidity_n_m)
    q = _positive("weight_per_area_n_m2", weight_per_area_n_m2)
    if not math.isfinite(height_m):
        raise ConfigError(f"height_m must be finite, got {height_m!r}")
    if height_m <= 0.0:
        return 0.0
    ell = (height_m * d / (RUCK_HEIGHT_COEFF * q)) ** 0.25
    return RUCK_EXCESS_COEFF * q * q * ell**7 / (d * d)


def ruck_shape(r: Ruck, s: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """The ruck's height w(s) at `s` (m, from the ruck's centre); 0 where |s| > l/2.

    w(s) = h [ (x1^2 - (k s)^2)/2 + 1 + sqrt(1 + x1^2) cos(k s) ]
             / (x1^2/2 + 1 + sqrt(1 + x1^2)),  k = 2 x1 / l,
    the small-slope heavy-elastica solution derived in `ruck` (Vella, Boudaoud & Adda-Bedia,
    PRL 103, 174301 (2009)), normalised by its height so it needs only l and h.
    """
    s_arr = np.asarray(s, dtype=np.float64)
    if not np.all(np.isfinite(s_arr)):
        raise ConfigError(f"s must be finite, got {s!r}")
    x1 = TAN_ROOT
    root = math.sqrt(1.0 + x1 * x1)
    k = 2.0 * x1 / r.length_m
    ks = k * s_arr
    inside = np.abs(s_arr) <= r.length_m / 2.0
    w = (
        r.height_m
        * ((x1 * x1 - ks * ks) / 2.0 + 1.0 + root * np.cos(ks))
        / (x1 * x1 / 2.0 + 1.0 + root)
    )
    return np.where(inside, w, 0.0)


# ---------------------------------------------------------------- part 3: an operating point

#: The operating point's rule (`operating_point`): the ruck pushes at most this fraction of the
#: cone mu N ...
PUSH_FRACTION = 0.4
#: ... and its negative stiffness across the span, 2 |dP/ddelta|, is at most the nip patch's
#: tangential stiffness k_t over this margin: then the settled ruck cannot snap through the
#: patches' compliance (below it, it does: at the paper's 5 um on the typical roller
#: 2 |dP/ddelta| is 11 times k_t). Rolling, creep adds the drain instability
#: gamma = 2 V |dP/ddelta| / K whatever the buckle (the twin's open loop at the printer's
#: 42 um drains 1.7 um in 25 ms): what a larger buckle buys is time, gamma 100 1/s there
#: against 2200 1/s at 5 um, for the buckle loop to hold it.
STIFFNESS_MARGIN = 2.0


@dataclass(frozen=True)
class OperatingPoint:
    """A buckle and nip force for a sheet on a roller (`operating_point`)."""

    nip_force_n: float
    buckle_m: float
    push_n: float  # the settled ruck's push on each nip
    push_fraction: float  # of the cone mu N
    ruck_stiffness_n_m: float  # 2 |dP/ddelta|: the ruck's negative stiffness across the span
    patch_stiffness_n_m: float  # k_t of one nip (Mindlin)
    limited_by: str  # "push" or "stiffness": which rule set the buckle

    @property
    def stiffness_margin(self) -> float:
        """k_t / (2 |dP/ddelta|): above 1 the buckle is statically stable on the nips."""
        return self.patch_stiffness_n_m / self.ruck_stiffness_n_m


def operating_point(
    roller: Roller,
    bending_rigidity_n_m: float,
    weight_per_area_n_m2: float,
    fold_length_m: float,
    friction: float,
    nip_force_n: float,
    push_fraction: float = PUSH_FRACTION,
    stiffness_margin: float = STIFFNESS_MARGIN,
) -> OperatingPoint:
    """The smallest buckle a transport can hold with margin: its ruck (`ruck`) pushes each nip
    with at most `push_fraction` of mu N, and its negative stiffness across the span
    2 |dP/ddelta| = (4/7) P / delta (P ~ delta^(-2/7)) is at most the patch's tangential
    stiffness k_t (`mindlin_tangential_stiffness_n_m` of the roller at the nip force) over
    `stiffness_margin`. Both fall as the buckle grows, so the buckle is the larger of the two
    rules' smallest: delta_push = delta_0 (P_0 / (f mu N))^(7/2), delta_stiff =
    ((4/7) P_0 delta_0^(2/7) m / k_t)^(7/9). Example: A4 80 g/m^2 fed short edge first
    (fold 0.297 m) on the typical roller at 2 N: 42 um, stiffness-limited, 27 % of the cone.
    Point contact only (`Roller.width_m` None): Mindlin's k_t."""
    _positive("friction", friction)
    n = _positive("nip_force_n", nip_force_n)
    _positive("push_fraction", push_fraction)
    _positive("stiffness_margin", stiffness_margin)
    if roller.width_m is not None:
        raise ConfigError("operating_point needs a crowned roller (a point contact's k_t)")
    k_t = mindlin_tangential_stiffness_n_m(n, roller.radius_m, roller.modulus_pa, roller.poisson)
    at = 1e-6
    p0 = ruck(at, bending_rigidity_n_m, weight_per_area_n_m2, fold_length_m).push_n
    by_push = at * (p0 / (push_fraction * friction * n)) ** 3.5
    by_stiffness = (4.0 / 7.0 * p0 * at ** (2.0 / 7.0) * stiffness_margin / k_t) ** (7.0 / 9.0)
    buckle = max(by_push, by_stiffness)
    push = ruck(buckle, bending_rigidity_n_m, weight_per_area_n_m2, fold_length_m).push_n
    return OperatingPoint(
        nip_force_n=n,
        buckle_m=buckle,
        push_n=push,
        push_fraction=push / (friction * n),
        ruck_stiffness_n_m=4.0 / 7.0 * push / buckle,
        patch_stiffness_n_m=k_t,
        limited_by="push" if by_push >= by_stiffness else "stiffness",
    )
