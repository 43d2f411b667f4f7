"""The analytic model against its own identities, finite differences and closed-form cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import random_states
from twin.core.model import DELTA, PHI, TH1, TH2, BuckleConvention, NipModel, X, Y


def test_constraints_annihilate_kinematics(model: NipModel) -> None:
    """A(p) G(p) = 0 (Sec. II-D): the kinematics satisfy all four constraints."""
    p, _ = random_states(200)
    residual = model.constraints(p) @ model.kinematics(p)
    assert residual.shape == (200, 4, 4)
    np.testing.assert_allclose(residual, 0.0, atol=1e-14)


def test_kinematics_has_full_rank(model: NipModel) -> None:
    """The four columns of G are independent: G spans ker A (dim 8 - 4 = 4)."""
    p, _ = random_states(50, seed=1)
    assert (np.linalg.matrix_rank(model.kinematics(p)) == 4).all()
    assert (np.linalg.matrix_rank(model.constraints(p)) == 4).all()


def test_n_times_closed_form_inverse_is_identity(model: NipModel) -> None:
    """N N^-1 = I with the simplified closed form of erratum 7, under both conventions."""
    p, eta = random_states(200, seed=2)
    pdot = model.velocities(p, eta)
    _, n = model.linearisation(p, pdot)
    ni = model.linearisation_inverse(p, pdot)
    np.testing.assert_allclose(n @ ni, np.broadcast_to(np.eye(4), n.shape), atol=1e-10)


def test_det_n(model: NipModel) -> None:
    """det N = sigma r^4 th1dot th2dot / (2b + delta) (docs/model.md, the coordinates)."""
    p, eta = random_states(100, seed=3)
    pdot = model.velocities(p, eta)
    _, n = model.linearisation(p, pdot)
    r, b = model.wheel_radius_m, model.nip_half_span_m
    expected = model.sigma * r**4 * eta[:, 0] * eta[:, 1] / (2 * b + p[:, DELTA])
    np.testing.assert_allclose(np.linalg.det(n), expected, rtol=1e-9)


def test_printed_inverse_equals_simplified_away_from_90_deg() -> None:
    """Erratum 7: the printed, unsimplified N^-1 entries equal the simplified ones."""
    md = NipModel(0.1, 0.02)
    b, r = md.nip_half_span_m, md.wheel_radius_m
    p, eta = random_states(50, seed=4)
    pdot = md.velocities(p, eta)
    ni = md.linearisation_inverse(p, pdot)
    x, y, d, p1, p2 = p[:, X], p[:, Y], p[:, DELTA], p[:, 6], p[:, 7]
    w1, w2 = eta[:, 0], eta[:, 1]
    c1, s1, c2, s2 = np.cos(p1), np.sin(p1), np.cos(p2), np.sin(p2)
    printed = {
        (0, 0): c1 * s1 / (r * c1),
        (0, 1): (1 - s1**2) / (r * c1),
        (0, 2): (-b - x - s1 * (-y * c1 - (b + x) * s1)) / (r * c1),
        (1, 0): c2 * s2 / (r * c2),
        (1, 1): c2**2 / (r * c2),
        (1, 2): c2 * ((b - x + d) * c2 + y * s2) / (r * c2),
        (1, 3): c2 * s2 / (r * c2),
        (2, 0): c1 / (r * w1),
        (2, 1): -s1 / (r * w1),
        (2, 2): (y * c1 + (b + x) * s1) / (r * w1),
        (3, 0): c2 / (r * w2),
        (3, 1): -s2 / (r * w2),
        (3, 2): (y * c2 - (b - x + d) * s2) / (r * w2),
        (3, 3): c2 / (r * w2),
    }
    for (i, j), value in printed.items():
        np.testing.assert_allclose(
            ni[:, i, j], value, rtol=1e-12, atol=1e-12, err_msg=f"in{i + 1}{j + 1}"
        )
    assert (ni[:, 0, 3] == 0).all() and (ni[:, 2, 3] == 0).all()


def test_inverse_is_regular_at_90_deg_steer() -> None:
    """cos(phi_k) = 0 is not a singularity of the simplified N^-1 (the printed one is 0/0)."""
    md = NipModel(0.1, 0.02)
    p = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2, math.pi / 2])
    pdot = md.velocities(p, np.array([25.0, 25.0, 0.0, 0.0]))
    _, n = md.linearisation(p, pdot)
    ni = md.linearisation_inverse(p, pdot)
    assert np.isfinite(ni).all()
    np.testing.assert_allclose(n @ ni, np.eye(4), atol=1e-12)


def _pddot_fd(model: NipModel, p: np.ndarray, eta: np.ndarray, u: np.ndarray) -> np.ndarray:
    """d/dt [G(p(t)) eta(t)] by central differences along pdot = G eta, eta_dot = u."""
    pdot = model.velocities(p, eta)
    eps = 1e-6
    plus = model.velocities(p + eps * pdot, eta + eps * u)
    minus = model.velocities(p - eps * pdot, eta - eps * u)
    return (plus - minus) / (2 * eps)


def test_dynamics_against_finite_differences(model: NipModel) -> None:
    """C(p, pdot) + B(p) u (eqs 15-17) equals the time derivative of G(p) eta on the manifold:
    this checks every hand-written entry of C and B (and the printed, substituted C,
    erratum 8)."""
    p, eta = random_states(100, seed=5)
    u = np.random.default_rng(6).uniform(-100, 100, (100, 4))
    pdot = model.velocities(p, eta)
    xdot = model.state_derivative(np.concatenate([p, pdot], axis=1), u)
    np.testing.assert_allclose(xdot[:, :8], pdot)
    fd = _pddot_fd(model, p, eta, u)
    np.testing.assert_allclose(xdot[:, 8:], fd, rtol=1e-6, atol=1e-6)
    # B = G (erratum 5): the response to u, by finite differences in u alone, is G's columns.
    du = np.zeros_like(u)
    du[:, 0] = 1.0
    x2 = model.state_derivative(np.concatenate([p, pdot], axis=1), u + du)
    np.testing.assert_allclose(
        x2[:, 8:12] - xdot[:, 8:12], model.kinematics(p)[:, :4, 0], atol=1e-9
    )


def test_linearisation_against_finite_differences(model: NipModel) -> None:
    """yddot = M + N [u1, u2, phi1dot, phi2dot] (eq 19): M and all of N checked against the
    finite-difference output acceleration, N's steering columns by varying phi_k dot."""
    p, eta = random_states(100, seed=7)
    u = np.random.default_rng(8).uniform(-100, 100, (100, 4))
    pdot = model.velocities(p, eta)
    m, n = model.linearisation(p, pdot)
    virtual = np.stack([u[:, 0], u[:, 1], eta[:, 2], eta[:, 3]], axis=1)
    predicted = m + (n @ virtual[:, :, None])[..., 0]
    fd = _pddot_fd(model, p, eta, u)[:, :4]
    np.testing.assert_allclose(predicted, fd, rtol=1e-6, atol=1e-6)


def test_straight_feed() -> None:
    """Unsteered wheels at equal speed: v = r thdot along y, nothing else moves."""
    md = NipModel(0.1, 0.02)
    p = np.array([0.003, 0.02, 0.0, 2e-6, 0.0, 0.0, 0.0, 0.0])
    pdot = md.velocities(p, np.array([25.0, 25.0, 0.0, 0.0]))
    np.testing.assert_allclose(pdot[:4], [0.0, 0.5, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("convention", list(BuckleConvention))
def test_constant_steer_gives_lateral_speed(convention: BuckleConvention) -> None:
    """Both wheels at the same steer alpha: lateral speed r thdot sin(alpha), no yaw, no
    buckle rate."""
    md = NipModel(0.1, 0.02, convention)
    alpha, w = math.radians(7.0), 25.0
    p = np.array([0.0, 0.01, 0.0, 0.0, 0.0, 0.0, alpha, alpha])
    pdot = md.velocities(p, np.array([w, w, 0.0, 0.0]))
    np.testing.assert_allclose(pdot[X], 0.02 * w * math.sin(alpha), rtol=1e-12)
    np.testing.assert_allclose(pdot[Y], 0.02 * w * math.cos(alpha), rtol=1e-12)
    assert abs(pdot[PHI]) < 1e-15 and abs(pdot[DELTA]) < 1e-15


def test_wheel_speed_difference_gives_yaw_rate() -> None:
    """Unsteered, th2dot > th1dot: phidot = r (th2dot - th1dot) / (2b + delta) (eq 11)."""
    md = NipModel(0.1, 0.02)
    p = np.array([0.0, 0.0, 0.0, 4e-6, 0.0, 0.0, 0.0, 0.0])
    pdot = md.velocities(p, np.array([24.0, 26.0, 0.0, 0.0]))
    np.testing.assert_allclose(pdot[PHI], 0.02 * 2.0 / (0.2 + 4e-6), rtol=1e-12)


def test_buckle_conventions_differ_only_in_sign() -> None:
    """Toe-in (phi1 > 0 > phi2, the nips pointing at each other): the paper's eq 12 shrinks
    delta, the material balance grows it; rows 1-3 agree."""
    p = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05, -0.05])
    eta = np.array([25.0, 25.0, 0.0, 0.0])
    paper = NipModel(0.1, 0.02, BuckleConvention.PAPER).velocities(p, eta)
    material = NipModel(0.1, 0.02, BuckleConvention.MATERIAL).velocities(p, eta)
    assert paper[DELTA] < 0 < material[DELTA]
    np.testing.assert_allclose(paper[DELTA], -material[DELTA])
    np.testing.assert_allclose(paper[:3], material[:3])


def test_batched_equals_single(model: NipModel) -> None:
    p, eta = random_states(5, seed=9)
    pdot = model.velocities(p, eta)
    ni = model.linearisation_inverse(p, pdot)
    for i in range(5):
        np.testing.assert_array_equal(model.linearisation_inverse(p[i], pdot[i]), ni[i])
    assert model.kinematics(p[0]).shape == (8, 4)
    assert model.velocities(p[0], eta[0])[TH1] == eta[0, 0]
    assert model.velocities(p[0], eta[0])[TH2] == eta[0, 1]


def test_bad_geometry_is_rejected() -> None:
    from twin.core.errors import ConfigError

    with pytest.raises(ConfigError, match="wheel_radius_m"):
        NipModel(0.1, 0.0)
    with pytest.raises(ConfigError, match="nip_half_span_m"):
        NipModel(-0.1, 0.02)
