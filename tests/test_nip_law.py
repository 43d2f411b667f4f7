"""The nip law's kernels (`twin.plants.mujoco.nip_law`) against closed forms, on one contact whose
rows obey
the solver's equation a = aref - R f: the relaxation law's step response and its own lag, the
steady creep law on a free mass, stability at any stiffness, and the Coulomb cone's return
mapping (slide past mu N, in the trial's direction; stick again when the trial is inside)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.plants.mujoco import nip_law

H = 1e-4


class OneContact:
    """Nip 1 with one contact (efc rows 0 normal, 1 along, 2 across, in the heading frame),
    nip 2 off the sheet. `solve` is the solver's step for the rows: with the row's velocity
    v+ = v + h a and a = aref - R f, given either the slip it must reach (a kinematic sheet)
    or the sheet's mass and the load on it (a free sheet)."""

    def __init__(self, k_n: tuple[float, float], sigma_m: tuple[float, float], mu: float = 1.0,
                 speed_m_s: float = 0.5, normal_n: float = 2.0) -> None:  # fmt: skip
        self.prm = nip_law.law_parameters(H, 0.02, mu, k_n, sigma_m, physical=True)
        self.state = np.zeros((2, nip_law.N_NIP_STATE))
        self.forces = np.zeros(6)
        nip_law.start_state(self.state, np.array([normal_n, 0.0, 0.0, 0.0, 0.0, 0.0]))
        self.count = np.array([1])
        self.rows_c, self.rows_k, self.rows_a = np.zeros(1, int), np.zeros(1, int), np.zeros(1, int)
        self.rows_rot = np.array([[1.0, 0.0, 0.0, 1.0]])
        self.rows_depth = np.ones(1)
        self.qvel = np.array([speed_m_s / 0.02, 0.0])  # the wheels' rolling rates
        self.roll_dof = np.array([0, 1])
        self.vel, self.aref = np.zeros(3), np.zeros(3)
        self.r, self.d = np.ones(3), np.ones(3)
        self.friction, self.mu = np.zeros((1, 5)), np.zeros(1)
        self.normal_n = normal_n

    def rows(self, slip: np.ndarray) -> None:
        """The law's rows for the slip (along, across) now."""
        self.vel[1:] = slip
        nip_law.apply_law(self.count, self.rows_c, self.rows_k, self.rows_a, self.rows_rot,
                          self.rows_depth, self.qvel, self.roll_dof, self.prm, self.state,
                          self.vel, self.aref, self.r, self.d, self.friction, self.mu)  # fmt: skip

    def solve(self, slip_after: np.ndarray | None = None, mass_kg: float = 0.0,
              load_n: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        """The rows' forces of one step (and the law's state moved on); the new slip."""
        v, aref, r = self.vel[1:], self.aref[1:], self.r[1:]
        if slip_after is not None:  # a = (v+ - v) / h, f = (aref - a) / R
            f = (aref - (slip_after - v) / H) / r
            after = slip_after
        else:  # (load + f) / m = aref - R f
            assert load_n is not None
            f = (mass_kg * aref - load_n) / (1.0 + mass_kg * r)
            after = v + H * (load_n + f) / mass_kg
        efc_force = np.array([self.normal_n, *f])
        nip_law.after_solve(efc_force, self.count, self.rows_k, self.rows_a, self.rows_rot,
                            self.qvel, self.roll_dof, self.prm, self.state,
                            self.forces)  # fmt: skip
        return after

    @property
    def traction(self) -> np.ndarray:
        return self.state[0, : nip_law.F_ACROSS + 1].copy()

    @property
    def sliding(self) -> bool:
        return bool(self.state[0, nip_law.SLIDING])


@pytest.mark.parametrize(("k", "sigma", "speed"),
                         [(20.0, 3e-3, 1.0), (47.0, 3.2e-3, 0.5), (1000.0, 1e-3, 0.25),
                          (3000.0, 0.3e-3, 1.0)])  # fmt: skip
def test_a_step_in_creepage_relaxes_over_sigma(k: float, sigma: float, speed: float) -> None:
    """Slip held at -V xi from t = 0 (a kinematic sheet): the traction follows the backward
    Euler step of (sigma / V) dF/dt + F = K xi exactly, F_n = K xi (1 - (tau / (tau + h))^n),
    and reaches 1 - 1/e of K xi at sigma / V plus `solver_lag_s` (about h / 2)."""
    xi = 0.2 * 2.0 / k
    nip = OneContact((k, k), (sigma, sigma), speed_m_s=speed)
    tau = sigma / speed
    slip = np.array([-speed * xi, speed * xi])
    forces = []
    for _ in range(round(6 * tau / H)):
        nip.rows(slip)
        nip.solve(slip_after=slip)
        forces.append(nip.traction)
    f = np.array(forces)
    n = np.arange(1, len(f) + 1)
    expected = k * xi * (1.0 - (tau / (tau + H)) ** n)
    np.testing.assert_allclose(f[:, 0], expected, rtol=1e-9)
    np.testing.assert_allclose(f[:, 1], -expected, rtol=1e-9)
    t = n * H
    target = (1.0 - math.exp(-1.0)) * k * xi
    i = int(np.argmax(f[:, 0] >= target))
    t63 = t[i - 1] + (target - f[i - 1, 0]) / (f[i, 0] - f[i - 1, 0]) * H
    lag = nip_law.solver_lag_s(sigma, speed, H)
    # The sequence is exp(-t / tau_d) at t = n h with tau_d = tau + lag; between samples the
    # interpolation is linear (an error of a small fraction of h).
    assert (tau / (tau + H)) ** ((tau + lag) / H) == pytest.approx(math.exp(-1.0), rel=1e-12)
    assert t63 == pytest.approx(tau + lag, abs=0.05 * H)
    assert lag == pytest.approx(H / 2.0, rel=0.05)
    assert not nip.sliding


@pytest.mark.parametrize("k", [10.0, 47.0, 3000.0, 1e5])
def test_a_loaded_free_sheet_creeps_by_the_law_at_any_stiffness(k: float) -> None:
    """A 1 g sheet pulled by 0.5 N along and 0.3 N across, held by the nip: the solve is
    stable for K from 10 N to 1e5 N (backward Euler), and in steady rolling the traction
    balances the load and the slip is the creep law's, F V / K (0.5 m/s)."""
    nip = OneContact((k, 0.8 * k), (3.2e-3, 2.5e-3))
    load = np.array([0.5, 0.3])
    slip = np.zeros(2)
    for _ in range(4000):
        nip.rows(slip)
        slip = nip.solve(mass_kg=1e-3, load_n=load)
        assert np.all(np.isfinite(slip)) and np.abs(slip).max() < 1.0
    np.testing.assert_allclose(nip.traction, -load, rtol=1e-6)
    np.testing.assert_allclose(slip, load * 0.5 / np.array([k, 0.8 * k]), rtol=1e-6)


def test_past_the_cone_the_patch_slides_and_sticks_again() -> None:
    """A slip that asks for more than mu N_bar: the nip slides with mu N_bar, in the direction
    of the sticking law's trial force, its rows holding that force whatever the slip; once the
    slip falls back to one the cone can carry, the trial is inside and it sticks from there."""
    mu_n = 2.0
    nip = OneContact((47.0, 36.0), (3.2e-3, 2.5e-3))
    big = np.array([-0.05, 0.03])  # creepage 10 % along: K xi = 4.7 N, past the cone
    for _ in range(400):
        nip.rows(big)
        nip.solve(slip_after=big)
    assert nip.sliding
    f = nip.traction
    assert math.hypot(*f) == pytest.approx(mu_n, rel=1e-12)
    # Coulomb: against the sliding velocity, the slip less the creep that the patch's own
    # creep carries at this force, V F / K (within the 1 % that the directions' different
    # compliances tilt the return mapping).
    sliding = big + 0.5 * f / np.array([47.0, 36.0])
    np.testing.assert_allclose(f / mu_n, -sliding / math.hypot(*sliding), atol=0.01)
    # Sliding, the rows hold the force: a very different slip in one step moves it by < 1e-3.
    nip.rows(big)
    before = nip.traction
    nip.solve(slip_after=10.0 * big)
    applied = [nip.forces[2], nip.forces[4]]  # along and across of nip 1
    np.testing.assert_allclose(applied, before, rtol=1e-3)
    # The slip drops to one inside the cone: stuck again.
    small = np.array([-0.002, 0.001])
    nip.rows(small)
    assert not nip.sliding
    for _ in range(2000):
        nip.rows(small)
        nip.solve(slip_after=small)
    assert not nip.sliding
    np.testing.assert_allclose(nip.traction, -np.array([47.0, 36.0]) * small / 0.5, rtol=1e-6)


def test_the_cone_follows_a_relaxed_normal_force() -> None:
    """The normal force relaxes over the patch's length: a one-step dip to zero (a wheel
    crossing a strip hinge) moves N_bar by h V / (sigma + h V) of it, not to zero; a lasting
    change reaches 1 - 1/e of its size after sigma / V."""
    nip = OneContact((47.0, 36.0), (3.2e-3, 2.5e-3))
    slip = np.zeros(2)
    nip.rows(slip)
    nip.normal_n = 0.0
    nip.solve(slip_after=slip)
    relax = H * 0.5 / (3.2e-3 + H * 0.5)
    assert nip.state[0, nip_law.N_RELAXED] == pytest.approx(2.0 * (1.0 - relax), rel=1e-12)
    nip.normal_n = 1.0
    steps = round(3.2e-3 / 0.5 / H)
    for _ in range(steps):
        nip.rows(slip)
        nip.solve(slip_after=slip)
    reached = (2.0 * (1.0 - relax) - nip.state[0, nip_law.N_RELAXED]) / (2.0 * (1.0 - relax) - 1.0)
    assert reached == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)


def test_the_rows_keep_mujocos_cone_consistent_and_open() -> None:
    """The friction coefficients and regularised mu written for MuJoCo's elliptic cone keep
    R_j friction_j^2 the same for both friction rows and mu = friction_1 sqrt(R_1 / R_0), with
    a cone 1000 times wider than the law's; D is 1 / R."""
    nip = OneContact((47.0, 36.0), (3.2e-3, 2.5e-3))
    nip.r[0] = 7.2  # the normal row's
    nip.rows(np.array([1e-3, -1e-3]))
    r1, r2 = nip.r[1], nip.r[2]
    f1, f2 = nip.friction[0, 0], nip.friction[0, 1]
    assert r1 * f1 * f1 == pytest.approx(r2 * f2 * f2, rel=1e-12)
    assert nip.mu[0] == pytest.approx(f1 * math.sqrt(r1 / 7.2), rel=1e-12)
    assert min(f1, f2) >= nip_law.CONE_OPEN * min(1.0, math.sqrt(r1 / r2))
    np.testing.assert_allclose(nip.d[1:], 1.0 / nip.r[1:], rtol=1e-15)
