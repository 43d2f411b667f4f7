"""The nips' contact: the sheet kinematics kernel, slip measured at the contact point, the
settled initial state against ruck theory, lost contact, and a creep law that no solver
setting moves (impratio, timestep)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import random_states, variant
from twin.config import Scenario
from twin.core.contact_theory import bending_rigidity_n_m, ruck
from twin.core.model import DELTA, NipModel, sheet_rates
from twin.plants.mujoco.nip_law import rolling_equilibrium_sin
from twin.plants.mujoco.plant import MujocoPlant


def test_sheet_rates_at_the_nominal_nips_are_the_papers_kinematics(model: NipModel) -> None:
    """With the no-slip material velocities v_k = r th_k dot (sin phi_k, cos phi_k) at
    (-b, 0), (b, 0), the kernel is G(p) eta (eqs 9-12) for either buckle convention."""
    p, eta = random_states(200)
    b, r = model.nip_half_span_m, model.wheel_radius_m
    v = [(r * eta[:, k] * np.sin(p[:, 6 + k]), r * eta[:, k] * np.cos(p[:, 6 + k])) for k in (0, 1)]
    got = np.stack(
        sheet_rates(model.sigma, p[:, 0], p[:, 1], p[:, 3], -b, 0.0, b, *v[0], *v[1]), axis=1
    )
    expected = model.velocities(p, eta)[:, :4]
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)


@pytest.fixture(scope="module")
def straight(paper: Scenario) -> Scenario:
    return variant(paper, **{"initial.x_m": 0.0, "initial.phi_deg": 0.0,
                              "sheet.initial_buckle_m": 0.0})  # fmt: skip


def test_a_freely_rolling_nip_reads_no_slip_at_its_contact(straight: Scenario) -> None:
    """Unloaded, unsteered, flat: slip at the contact point is below 1e-7 m/s. Read at the
    wheel's lowest point it carried omega x penetration / 2 (~10 um/s here)."""
    plant = MujocoPlant(straight)
    w = straight.initial.speed_m_s / straight.mechanism.wheel_radius_m
    plant.hold(np.array([w, w]), np.zeros(2))
    for _ in range(100):
        plant.step(np.zeros(4), straight.simulation.control_period_s)
    m = plant.measure()
    assert np.abs(m.nips.slip_along_m_s).max() < 1e-7
    assert np.abs(m.nips.slip_across_m_s).max() < 1e-7
    assert m.nips.normal_force_n == pytest.approx([2.0, 2.0], rel=1e-3)


def test_the_run_starts_in_a_settled_ruck_with_the_nips_sticking(paper: Scenario) -> None:
    """t = 0: the initial arch has settled into the heavy-elastica ruck (Vella et al. 2009) of
    the stated excess length: delta within 5 %, height within 5 % of the theory's, the push
    on the nips within 10 % of it (twin 1.31 N, theory 1.39 N), under 0.8 mu N."""
    plant = MujocoPlant(paper)
    m = plant.measure()
    sh = paper.sheet
    d = bending_rigidity_n_m(sh.youngs_modulus_pa, sh.thickness_m, sh.poisson_ratio)
    theory = ruck(m.p[DELTA], d, sh.grammage_g_m2 * 1e-3 * 9.81, sh.length_m)
    assert m.p[DELTA] == pytest.approx(sh.initial_buckle_m, rel=0.05)
    assert m.buckle_height_m == pytest.approx(theory.height_m, rel=0.05)
    push = m.nips.traction_across_n * np.array([1.0, -1.0])  # outwards at both nips
    assert push == pytest.approx([theory.push_n] * 2, rel=0.10)
    assert m.nips.friction_force_n.max() <= 0.8 * paper.contact.cone_n
    assert not m.nips.sliding.any()


def test_a_lifted_wheel_has_lost_contact(straight: Scenario) -> None:
    plant = MujocoPlant(straight)
    plant.data.ctrl[plant.ids.nips[0].nip_force] = 5.0  # lift nip 1
    for _ in range(50):
        plant.step(np.zeros(4), straight.simulation.control_period_s)
    m = plant.measure()
    assert m.nips.lost_contact.tolist() == [True, False]
    assert m.nips.normal_force_n[0] == 0.0


def _held(scenario: Scenario, periods: int, load_n: float = 0.0) -> MujocoPlant:
    """The plant fed straight for `periods` control periods under a drag of 2 x load_n."""
    plant = MujocoPlant(scenario)
    plant.hold(np.array([25.0, 25.0]), np.zeros(2))
    for _ in range(periods):
        plant.sheet.apply_load(np.array([0.0, -2.0 * load_n]))
        plant.step(np.zeros(4), 2e-4)
    return plant


def test_the_creep_law_does_not_move_with_impratio(straight: Scenario) -> None:
    """impratio only scales MuJoCo's friction rows' R, which the law writes itself: the run
    is the same to the bit at impratio 1 and 5 (MuJoCo's own creep goes as 1 / impratio)."""
    runs = [_held(variant(straight, **{"simulation.impratio": i}), 50, 0.6) for i in (1.0, 5.0)]
    a, b = (p.measure() for p in runs)
    assert np.array_equal(a.p, b.p) and np.array_equal(a.pdot, b.pdot)
    assert np.array_equal(a.nips.traction_along_n, b.nips.traction_along_n)
    assert np.array_equal(runs[0].nips.state, runs[1].nips.state)


def test_any_coefficient_is_reached(straight: Scenario) -> None:
    """The law has no stiffest K (the old mapping onto the rows' damping stopped at
    V / (R h)): K = 1e5 N creeps by F / K after 0.12 s of a 0.6 N drag per nip."""
    stiff = variant(straight, **{"contact.creep_coefficient_along_n": 1e5,
                                  "contact.relaxation_length_along_m": 1e-3})  # fmt: skip
    plant = _held(stiff, 600, 0.6)
    m = plant.measure()
    creepage = -m.nips.slip_along_m_s / (0.02 * m.pdot[4:6])
    np.testing.assert_allclose(m.nips.traction_along_n, [0.6, 0.6], rtol=1e-3)
    np.testing.assert_allclose(creepage, 0.6 / 1e5, rtol=0.02)


def test_a_rolling_equilibrium_start_holds_the_ruck_against_creep(paper: Scenario) -> None:
    """Unsteered, the ruck's push makes both nips creep outwards at F V / K (18 mm/s each at
    the default roller): the 5 um buckle is gone in 20 ms. Toed in by asin(F / K_across)
    (`rolling_equilibrium_sin`: 37.8 mrad at K 47 / 36 N) the wheels carry the sheet inwards as
    fast: delta holds to 0.1 um."""
    square = {"initial.x_m": 0.0, "initial.phi_deg": 0.0}
    delta = {}
    for start in ("unsteered", "rolling-equilibrium"):
        plant = MujocoPlant(variant(paper, **square, **{"contact.start": start}))
        m0 = plant.measure()
        plant.hold(np.array([25.0, 25.0]), m0.p[6:8].copy())
        for _ in range(100):
            plant.step(np.zeros(4), 2e-4)
        delta[start] = (m0.p[DELTA], plant.measure().p[DELTA], m0)
    start, end, m0 = delta["rolling-equilibrium"]
    k_along, k_across = paper.contact.creep_coefficients_n()
    push = m0.nips.traction_across_n[0] * np.cos(m0.p[6]) + m0.nips.traction_along_n[0] * np.sin(
        m0.p[6]
    )  # world x
    sine = rolling_equilibrium_sin(push, k_along, k_across)
    assert np.sin(m0.p[6]) == pytest.approx(sine, rel=1e-6)
    assert m0.p[6] > 0.0 > m0.p[7]  # toe-in
    assert abs(end - start) < 0.1e-6
    start, end, _ = delta["unsteered"]
    assert end < start - 4e-6


def test_the_buffers_the_law_writes_have_the_layout_it_assumes(paper: Scenario) -> None:
    """The law rotates and rewrites MuJoCo's constraint rows in place
    (`twin.plants.mujoco.nip_law`): a dense
    Jacobian of nefc x nv, and per wheel-sheet contact an elliptic condim-3 block (the normal
    row, then the two friction rows) at `efc_address`, with R, D, aref, vel and force one value
    a row. A MuJoCo that changes this layout must fail here, loudly, not run a wrong law; the
    package pins the minor version it was tested on (pyproject.toml)."""
    import mujoco

    major, minor = (int(v) for v in mujoco.__version__.split(".")[:2])
    assert (major, minor) == (4, 2), mujoco.__version__
    plant = MujocoPlant(paper)
    m, d = plant.model, plant.data
    assert m.opt.jacobian == mujoco.mjtJacobian.mjJAC_DENSE
    assert d.efc_J.size == d.nefc * m.nv
    for name in ("efc_R", "efc_D", "efc_aref", "efc_vel", "efc_force", "efc_type"):
        assert getattr(d, name).shape == (d.nefc,), name
    wheels = {nip.wheel_geom for nip in plant.ids.nips}
    seen = 0
    for i in range(d.ncon):
        c = d.contact[i]
        if c.geom[0] in wheels or c.geom[1] in wheels:
            a = c.efc_address
            assert c.dim == 3 and a >= 0
            assert all(d.efc_type[a + j] == mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC
                       for j in range(3))  # fmt: skip
            seen += 1
    assert seen >= 2
