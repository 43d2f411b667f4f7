"""The closed-form nip creep and ruck theory of `twin.core.contact_theory` (no MuJoCo)."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from twin.core.contact_theory import (
    DEFAULT_NIP_FORCE_N,
    RUCK_DAMPING_COEFF,
    RUCK_EXCESS_COEFF,
    RUCK_HEIGHT_COEFF,
    RUCK_KL,
    RUCK_PUSH_COEFF,
    TAN_ROOT,
    TYPICAL_ROLLER,
    Roller,
    Ruck,
    bending_rigidity_n_m,
    default_creep_coefficients_n,
    hertz_point_radius_m,
    kalker_circular_coefficients,
    line_contact_creep_n,
    operating_point,
    point_contact_creep_n,
    ruck,
    ruck_damping_n_s_m,
    ruck_excess_length_m,
    ruck_length_m,
    ruck_mass_kg,
    ruck_shape,
)
from twin.core.errors import ConfigError

R = 0.020  # roller radius, m
PAPER_D = 4e9 * 1e-4**3 / (12 * (1 - 0.3**2))  # office paper, N m
PAPER_Q = 0.08 * 9.81  # 80 g/m^2, N/m^2
FOLD = 0.42  # m


# ----------------------------------------------------------------------------- nip creep


def test_hertz_radius_check_number() -> None:
    assert hertz_point_radius_m(2.0, R, 5e6) == pytest.approx(1.65e-3, rel=0.01)


def test_point_contact_check_number() -> None:
    k_along, k_across = point_contact_creep_n(2.0, R, 5e6)
    assert k_along == pytest.approx(47.0, rel=0.01)
    assert k_across == pytest.approx(36.0, rel=0.01)
    a = hertz_point_radius_m(2.0, R, 5e6)
    g = 2.0 * 5e6 / 3.0  # 2 G1 = E / (1 + nu) at nu = 0.5
    assert k_along == pytest.approx(g * a * a * 5.20, rel=1e-12)
    assert k_across == pytest.approx(g * a * a * 3.98, rel=1e-12)


@pytest.mark.parametrize(
    ("modulus_pa", "force_n", "along", "across"),
    [(2e6, 1.5, 29.0, 22.0), (10e6, 5.0, 110.0, 84.0)],
)
def test_point_contact_range_ends(
    modulus_pa: float, force_n: float, along: float, across: float
) -> None:
    k_along, k_across = point_contact_creep_n(force_n, R, modulus_pa)
    assert k_along == pytest.approx(along, rel=0.015)
    assert k_across == pytest.approx(across, rel=0.015)


def test_point_contact_scaling() -> None:
    k0 = np.array(point_contact_creep_n(2.0, R, 5e6))
    k_force = np.array(point_contact_creep_n(2.0 * 3.0, R, 5e6))
    k_mod = np.array(point_contact_creep_n(2.0, R, 5e6 * 3.0))
    np.testing.assert_allclose(k_force / k0, 3.0 ** (2.0 / 3.0), rtol=1e-12)
    np.testing.assert_allclose(k_mod / k0, 3.0 ** (1.0 / 3.0), rtol=1e-12)


def test_kalker_table_and_interpolation() -> None:
    assert kalker_circular_coefficients(0.5) == pytest.approx((5.20, 3.98))
    assert kalker_circular_coefficients(0.25) == pytest.approx((4.12, 3.67))
    assert kalker_circular_coefficients(0.0) == pytest.approx((3.40, 3.40))
    assert kalker_circular_coefficients(0.375) == pytest.approx(((4.12 + 5.20) / 2, 3.825))


def test_line_contact_check_numbers() -> None:
    assert line_contact_creep_n(2.0, R, 0.010, 5e6) == pytest.approx(90.0, rel=0.02)
    assert line_contact_creep_n(1.5, R, 0.010, 2e6) == pytest.approx(50.0, rel=0.01)
    assert line_contact_creep_n(5.0, R, 0.010, 10e6) == pytest.approx(205.0, rel=0.01)


@pytest.mark.parametrize("mu", [0.3, 1.0, 2.5])
def test_line_contact_is_carters_initial_slope(mu: float) -> None:
    n, w, e = 2.0, 0.010, 5e6
    a = math.sqrt(4.0 * (n / w) * R / (math.pi * e / 0.75))
    q = 1e-7 * mu * n  # a tiny tangential force on Carter's curve
    xi = (mu * a / R) * (1.0 - math.sqrt(1.0 - q / (mu * n)))
    assert q / xi == pytest.approx(line_contact_creep_n(n, R, w, e), rel=1e-6)


def test_roller_point_and_line() -> None:
    assert Roller(R, 5e6).creep_coefficients_n(2.0) == point_contact_creep_n(2.0, R, 5e6)
    k = line_contact_creep_n(2.0, R, 0.010, 5e6)
    assert Roller(R, 5e6, width_m=0.010).creep_coefficients_n(2.0) == (k, k)


def test_typical_roller_defaults() -> None:
    assert (TYPICAL_ROLLER.radius_m, TYPICAL_ROLLER.modulus_pa) == (0.020, 5e6)
    assert (TYPICAL_ROLLER.poisson, TYPICAL_ROLLER.width_m) == (0.5, None)
    assert DEFAULT_NIP_FORCE_N == 2.0
    k_along, k_across = default_creep_coefficients_n()
    assert k_along == pytest.approx(47.0, rel=0.01)
    assert k_across == pytest.approx(36.0, rel=0.01)


# ----------------------------------------------------------------------------- the ruck


def test_bending_rigidity_check_number() -> None:
    assert bending_rigidity_n_m(4e9, 1e-4, 0.3) == pytest.approx(3.66e-4, rel=0.01)
    assert bending_rigidity_n_m(4e9, 1e-4, 0.3) == pytest.approx(PAPER_D, rel=1e-12)


def test_ruck_constants() -> None:
    assert math.tan(TAN_ROOT) == pytest.approx(TAN_ROOT, rel=1e-12)
    assert 3.0 * math.pi / 2.0 > TAN_ROOT > math.pi
    assert abs(RUCK_KL - 8.9868) < 1e-4
    assert abs(RUCK_PUSH_COEFF - 80.76) < 0.01
    assert abs(RUCK_HEIGHT_COEFF / 2.4068e-3 - 1.0) < 1e-4
    assert abs(RUCK_EXCESS_COEFF / 1.5970e-5 - 1.0) < 1e-4


def test_ruck_check_numbers() -> None:
    r = ruck(5e-6, PAPER_D, PAPER_Q, FOLD)
    assert r.length_m == pytest.approx(94.7e-3, rel=0.01)
    assert r.height_m == pytest.approx(0.414e-3, rel=0.01)
    assert r.push_n == pytest.approx(1.39, rel=0.01)
    assert r.excess_length_m == 5e-6
    # "about 2.1 N": the theory gives 2.14 N
    assert ruck(1.1e-6, PAPER_D, PAPER_Q, FOLD).push_n == pytest.approx(2.1, abs=0.05)


def test_ruck_push_is_per_fold_length() -> None:
    unit = ruck(5e-6, PAPER_D, PAPER_Q)
    assert ruck(5e-6, PAPER_D, PAPER_Q, FOLD).push_n == pytest.approx(unit.push_n * FOLD)
    assert unit.push_n * unit.length_m**2 / PAPER_D == pytest.approx(RUCK_PUSH_COEFF)


@pytest.mark.parametrize("length_m", [0.01, 0.0947, 0.3])
def test_length_inverts_excess(length_m: float) -> None:
    delta = ruck_excess_length_m(length_m, PAPER_D, PAPER_Q)
    assert ruck_length_m(delta, PAPER_D, PAPER_Q) == pytest.approx(length_m, rel=1e-12)
    assert ruck(delta, PAPER_D, PAPER_Q).length_m == pytest.approx(length_m, rel=1e-12)
    assert ruck_excess_length_m(2 * length_m, PAPER_D, PAPER_Q) == pytest.approx(2**7 * delta)


def _grid(r: Ruck, n: int) -> np.ndarray:
    return np.linspace(-r.length_m / 2.0, r.length_m / 2.0, n)


def test_excess_length_matches_trapezoid_of_shape() -> None:
    r = ruck(5e-6, PAPER_D, PAPER_Q, FOLD)
    s = _grid(r, 40_001)
    slope = np.gradient(ruck_shape(r, s), s, edge_order=2)
    delta = np.trapezoid(0.5 * slope**2, s)
    assert delta == pytest.approx(r.excess_length_m, rel=1e-4)


def test_shape_height_symmetry_and_support() -> None:
    r = ruck(5e-6, PAPER_D, PAPER_Q, FOLD)
    assert ruck_shape(r, np.array([0.0]))[0] == pytest.approx(r.height_m, rel=1e-12)
    s = _grid(r, 1001)
    w = ruck_shape(r, s)
    np.testing.assert_allclose(w, w[::-1], rtol=0, atol=1e-12 * r.height_m)
    assert np.all(w >= -1e-12 * r.height_m)
    assert w.max() == pytest.approx(r.height_m, rel=1e-12)
    outside = np.array([-r.length_m, -0.5001 * r.length_m, 0.5001 * r.length_m, 1.0])
    np.testing.assert_array_equal(ruck_shape(r, outside), 0.0)


def test_shape_boundary_conditions() -> None:
    r = ruck(5e-6, PAPER_D, PAPER_Q, FOLD)
    half = r.length_m / 2.0
    d = r.length_m * 1e-4
    s = _grid(r, 20_001)
    w = ruck_shape(r, s)
    slope_scale = np.abs(np.gradient(w, s)).max()
    curvature_scale = abs(np.gradient(np.gradient(w, s), s)[len(s) // 2])
    for edge, sign in ((half, 1.0), (-half, -1.0)):
        w0, w1, w2, w3 = ruck_shape(r, edge - sign * d * np.arange(4.0))
        assert abs(w0) <= 1e-12 * r.height_m
        slope = sign * (3 * w0 - 4 * w1 + w2) / (2 * d)  # one-sided, from inside
        curvature = (2 * w0 - 5 * w1 + 4 * w2 - w3) / d**2
        assert abs(slope) <= 1e-3 * slope_scale
        assert abs(curvature) <= 1e-3 * curvature_scale


def test_shape_satisfies_heavy_elastica_ode() -> None:
    r = ruck(5e-6, PAPER_D, PAPER_Q, FOLD)
    p = r.push_n / FOLD
    d = r.length_m * 1e-3
    offsets = np.arange(-2.0, 3.0) * d
    for frac in (0.0, 0.13, -0.27, 0.4):
        w = ruck_shape(r, frac * r.length_m + offsets)
        w2 = (w[1] - 2 * w[2] + w[3]) / d**2
        w4 = (w[0] - 4 * w[1] + 6 * w[2] - 4 * w[3] + w[4]) / d**4
        residual = PAPER_D * w4 + p * w2 + PAPER_Q
        assert abs(residual) <= 1e-3 * PAPER_Q


# ----------------------------------------------------------------------------- bad inputs

BAD_VALUES = [0.0, -1.0, math.nan, math.inf]

GOOD: dict[str, tuple[Callable[..., Any], dict[str, Any]]] = {
    "hertz": (
        hertz_point_radius_m,
        {"normal_force_n": 2.0, "radius_m": R, "modulus_pa": 5e6},
    ),
    "point": (
        point_contact_creep_n,
        {"normal_force_n": 2.0, "radius_m": R, "modulus_pa": 5e6},
    ),
    "line": (
        line_contact_creep_n,
        {"normal_force_n": 2.0, "radius_m": R, "width_m": 0.01, "modulus_pa": 5e6},
    ),
    "roller": (Roller, {"radius_m": R, "modulus_pa": 5e6, "width_m": 0.01}),
    "rigidity": (
        bending_rigidity_n_m,
        {"youngs_modulus_pa": 4e9, "thickness_m": 1e-4, "poisson_ratio": 0.3},
    ),
    "ruck": (
        ruck,
        {
            "excess_length_m": 5e-6,
            "bending_rigidity_n_m": PAPER_D,
            "weight_per_area_n_m2": PAPER_Q,
            "fold_length_m": FOLD,
        },
    ),
    "excess": (
        ruck_excess_length_m,
        {"length_m": 0.1, "bending_rigidity_n_m": PAPER_D, "weight_per_area_n_m2": PAPER_Q},
    ),
    "length": (
        ruck_length_m,
        {"excess_length_m": 5e-6, "bending_rigidity_n_m": PAPER_D, "weight_per_area_n_m2": PAPER_Q},
    ),
}

POSITIVE_CASES = [
    (key, arg, bad)
    for key, (_, kwargs) in GOOD.items()
    for arg in kwargs
    if not arg.startswith("poisson")  # 0 is a valid Poisson's ratio: see test_bad_poisson_raises
    for bad in BAD_VALUES
]


@pytest.mark.parametrize(("key", "arg", "bad"), POSITIVE_CASES)
def test_non_positive_or_non_finite_raises(key: str, arg: str, bad: float) -> None:
    func, kwargs = GOOD[key]
    func(**kwargs)  # the good call works
    with pytest.raises(ConfigError, match=rf"{arg}.*{re.escape(repr(bad))}"):
        func(**{**kwargs, arg: bad})


@pytest.mark.parametrize("bad", [-0.1, 0.6, math.nan, math.inf])
@pytest.mark.parametrize(
    ("func", "kwargs", "arg"),
    [
        (
            hertz_point_radius_m,
            {"normal_force_n": 2.0, "radius_m": R, "modulus_pa": 5e6},
            "poisson",
        ),
        (kalker_circular_coefficients, {}, "poisson"),
        (Roller, {"radius_m": R, "modulus_pa": 5e6}, "poisson"),
        (
            bending_rigidity_n_m,
            {"youngs_modulus_pa": 4e9, "thickness_m": 1e-4},
            "poisson_ratio",
        ),
    ],
)
def test_bad_poisson_raises(
    func: Callable[..., Any], kwargs: dict[str, Any], arg: str, bad: float
) -> None:
    with pytest.raises(ConfigError, match=rf"{arg}.*{re.escape(repr(bad))}"):
        func(**kwargs, **{arg: bad})


def test_rigidity_needs_poisson_and_bad_types_raise() -> None:
    assert bending_rigidity_n_m(4e9, 1e-4, 0.0) == pytest.approx(4e9 * 1e-12 / 12)
    with pytest.raises(ConfigError, match=r"normal_force_n.*'two'"):
        point_contact_creep_n("two", R, 5e6)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="normal_force_n"):
        TYPICAL_ROLLER.creep_coefficients_n(-2.0)
    r = ruck(5e-6, PAPER_D, PAPER_Q)
    with pytest.raises(ConfigError, match="s must be finite"):
        ruck_shape(r, np.array([0.0, math.nan]))
    with pytest.raises(ConfigError, match=r"height_m.*0\.0"):
        Ruck(length_m=0.1, height_m=0.0, push_n=1.0, excess_length_m=1e-6)


# ------------------------------------------------ the ruck's dynamics and an operating point
def _through_shapes(delta: float, fold: float) -> tuple[Any, Any, Any]:
    """The ruck's shape at fixed s for delta -/+ 0.1 %: w and its derivatives by delta, on a
    grid over the larger ruck (independent of the closed forms under test)."""
    lo, hi = (
        ruck(delta * 0.999, PAPER_D, PAPER_Q, fold),
        ruck(delta * 1.001, PAPER_D, PAPER_Q, fold),
    )
    s = np.linspace(-hi.length_m / 2.0, hi.length_m / 2.0, 400_001)
    dd = delta * 0.002
    w_dot = (ruck_shape(hi, s) - ruck_shape(lo, s)) / dd
    ds = s[1] - s[0]
    kappa = [np.gradient(np.gradient(ruck_shape(r, s), ds), ds) for r in (lo, hi)]
    return s, w_dot, (kappa[1] - kappa[0]) / dd


def test_ruck_mass_is_the_kinetic_energy_through_its_shapes() -> None:
    """M delta_dot^2 / 2 = (rho L / 2) int (dw/ddelta)^2 ds delta_dot^2: the closed form against
    the shapes themselves differenced in delta (2.94 kg at 5 um over 0.42 m), ~ delta^(-5/7)."""
    s, w_dot, _ = _through_shapes(5e-6, 0.42)
    numeric = 0.08 * 0.42 * float(np.sum(w_dot**2) * (s[1] - s[0]))
    closed = ruck_mass_kg(ruck(5e-6, PAPER_D, PAPER_Q, 0.42), 0.08, 0.42)
    assert closed == pytest.approx(2.94, abs=0.01)
    assert numeric == pytest.approx(closed, rel=2e-3)
    at_50 = ruck_mass_kg(ruck(5e-5, PAPER_D, PAPER_Q, 0.42), 0.08, 0.42)
    assert at_50 / closed == pytest.approx(10.0 ** (-5.0 / 7.0), rel=1e-9)


def test_ruck_damping_is_the_bending_dissipation_through_its_shapes() -> None:
    """c delta_dot^2 = tau D L int (dkappa/ddelta)^2 ds delta_dot^2 (Kelvin-Voigt bending):
    the closed form (85 N s/m at 5 um, tau = 1 ms) against curvatures differenced numerically,
    ~ delta^(-9/7) and ~ tau."""
    s, _, kappa_dot = _through_shapes(5e-6, 0.42)
    inside = np.abs(s) < ruck(5e-6 * 0.999, PAPER_D, PAPER_Q, 0.42).length_m / 2.0 - 1e-4
    numeric = 1e-3 * PAPER_D * 0.42 * float(np.sum(kappa_dot[inside] ** 2) * (s[1] - s[0]))
    r5 = ruck(5e-6, PAPER_D, PAPER_Q, 0.42)
    closed = ruck_damping_n_s_m(r5, PAPER_D, 0.42, 1e-3)
    assert abs(RUCK_DAMPING_COEFF - 68.507) < 1e-3
    assert closed == pytest.approx(85.3, abs=0.2)
    assert numeric == pytest.approx(closed, rel=0.01)
    r50 = ruck(5e-5, PAPER_D, PAPER_Q, 0.42)
    assert ruck_damping_n_s_m(r50, PAPER_D, 0.42, 1e-3) / closed == pytest.approx(
        10.0 ** (-9.0 / 7.0), rel=1e-9
    )
    assert ruck_damping_n_s_m(r5, PAPER_D, 0.42, 3e-3) == pytest.approx(3.0 * closed, rel=1e-12)
    with pytest.raises(ConfigError, match="bending_damping_s"):
        ruck_damping_n_s_m(r5, PAPER_D, 0.42, -1.0)


def test_operating_point_keeps_both_rules_and_binds_one() -> None:
    """A4 80 g/m^2 short edge first (fold 0.297 m) on the typical roller at 2 N: the ruck at
    most 40 % of mu N and its negative stiffness at most half the patch's; the larger of the
    two rules' buckles is taken, so one binds exactly (here the stiffness: 41.7 um, 27 % of
    the cone); heavier media push harder and are push-limited; more nip force, less buckle."""
    point = operating_point(TYPICAL_ROLLER, PAPER_D, PAPER_Q, 0.297, 1.0, 2.0)
    assert point.buckle_m == pytest.approx(41.7e-6, rel=0.01)
    assert point.limited_by == "stiffness" and point.stiffness_margin == pytest.approx(2.0)
    assert point.push_fraction == pytest.approx(0.27, abs=0.01) and point.push_fraction <= 0.4
    assert point.push_n == pytest.approx(ruck(point.buckle_m, PAPER_D, PAPER_Q, 0.297).push_n)
    heavy_d = bending_rigidity_n_m(4.0e9, 2.5e-4, 0.3)  # 200 g/m^2 board, thickness ~ grammage
    heavy = operating_point(TYPICAL_ROLLER, heavy_d, 0.2 * 9.81, 0.297, 1.0, 2.0)
    assert heavy.limited_by == "push" and heavy.push_fraction == pytest.approx(0.4)
    assert heavy.stiffness_margin >= 2.0 and heavy.buckle_m > 1e-3
    harder = operating_point(TYPICAL_ROLLER, heavy_d, 0.2 * 9.81, 0.297, 1.0, 5.0)
    assert harder.buckle_m < heavy.buckle_m
    with pytest.raises(ConfigError, match="nip_force_n"):
        operating_point(TYPICAL_ROLLER, PAPER_D, PAPER_Q, 0.297, 1.0, 0.0)
