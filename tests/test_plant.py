"""The analytic plant and the compiled closed loop against independent compositions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import random_states, variant
from twin.config import Scenario
from twin.core.errors import ConfigError, SimulationError
from twin.core.model import BuckleConvention, NipModel
from twin.engine.closed_loop import ClosedLoop, closed_loop_initial_state
from twin.engine.guard import build_controller
from twin.engine.loop import run_analytic, trajectory_from_states
from twin.plants.analytic import AnalyticPlant
from twin.records.summary import summarise


def test_compiled_rhs_equals_array_composition(paper: Scenario) -> None:
    """The compiled right-hand side equals eq 17 (array path) under the controller's u and
    the controller's filter rate (array path): the composition is done right."""
    ctl = build_controller(paper)
    md = paper.model()
    loop = ClosedLoop(ctl)
    p, eta = random_states(30, seed=21)
    pdot = md.velocities(p, eta)
    z = np.random.default_rng(22).normal(size=(30, 2))
    for i in range(30):
        t = 0.01 * i
        x = np.concatenate([p[i], pdot[i], z[i]])
        cmd = ctl.evaluate(t, p[i], pdot[i], z[i])
        expected = np.concatenate([md.state_derivative(x[:16], cmd.u), cmd.filter_rate])
        np.testing.assert_allclose(loop.rhs(t, x), expected, rtol=1e-12, atol=1e-9)


def test_held_command_step_follows_kinematics() -> None:
    """Open loop, u = 0, both wheels steered by alpha: the sheet moves at r thdot (sin alpha,
    cos alpha) and stays on the constraint manifold."""
    md = NipModel(0.1, 0.02)
    plant = AnalyticPlant(md)
    alpha, w = math.radians(5.0), 25.0
    p = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alpha, alpha])
    state = np.concatenate([p, md.velocities(p, np.array([w, w, 0.0, 0.0]))])
    for _ in range(100):
        state = plant.step(state, np.zeros(4), 1e-3)
    np.testing.assert_allclose(state[0], 0.02 * w * math.sin(alpha) * 0.1, rtol=1e-12)
    np.testing.assert_allclose(state[1], 0.02 * w * math.cos(alpha) * 0.1, rtol=1e-12)
    residual = md.constraints(state[:8]) @ state[8:]
    np.testing.assert_allclose(residual, 0.0, atol=1e-14)


def test_paper_controller_on_material_plant_loses_the_buckle(paper: Scenario) -> None:
    """A prediction for the twin: if the physical buckle rate has the material sign, the
    paper's controller (paper sign) closes its delta loop with positive feedback. On the
    analytic plant with the material convention delta runs away negative from the start (the
    sheet is stretched, never buckled), wheel 2 is steered to 90 deg within about 11 ms, and
    the model's geometry fails (delta = -2b) before 50 ms."""
    ctl = build_controller(paper)
    material = NipModel(0.1, 0.02, BuckleConvention.MATERIAL)
    x0 = closed_loop_initial_state(paper, AnalyticPlant(material), ctl)
    with pytest.raises(SimulationError, match="reached -2b") as info:
        ClosedLoop(ctl, material).integrate_rk4(x0, 1600, 2.5e-4)
    assert info.value.time_s is not None and info.value.time_s < 0.05
    states = info.value.partial_states  # type: ignore[attr-defined]
    s = summarise(trajectory_from_states(ctl, np.arange(len(states)) * 2.5e-4, states))
    assert s.buckle.stretched and s.buckle.min_m < -0.1
    assert s.buckle.peak_m <= 0.0  # delta never rose above its initial 0
    assert s.steer_peak_rad[1] > math.radians(85.0)


# --------------------------------------------------------------- the analytic creep law
CREEP = {"analytic.creep": "linear", "analytic.buckle_convention": "material"}


def test_creep_slip_is_traction_over_k_for_a_held_ruck(paper: Scenario) -> None:
    """Unsteered wheels rolling straight, no command, no drag: the nips hold only the ruck's
    push P (equal and opposite, across), so each creeps outwards at V P / K_across and the
    buckle drains at 2 V P / K_across (the material balance)."""
    from twin.plants.analytic import SampledPlant

    sc = variant(paper, **CREEP, **{"initial.x_m": 0.0, "initial.phi_deg": 0.0,
                                    "contact.start": "unsteered"})  # fmt: skip
    plant = SampledPlant(sc)
    meas = plant.reset()
    creep = plant.creep
    assert creep is not None
    v = sc.initial.speed_m_s
    push = creep.push_n(sc.sheet.initial_buckle_m)
    assert push == pytest.approx(1.386, abs=1e-3)  # Vella's ruck at 5 um (contact_theory)
    expected = v * push / creep.k_across_n
    np.testing.assert_allclose(meas.slip_m_s, [[-expected, 0.0], [expected, 0.0]], atol=1e-12)
    assert meas.pdot[3] == pytest.approx(-2.0 * expected, rel=1e-12)


def test_rolling_equilibrium_start_holds_the_buckle(paper: Scenario) -> None:
    """Toed in by asin(P / K) (isotropic K), each wheel's lateral speed cancels its creep:
    the buckle's rate at t = 0 is zero to round-off."""
    from twin.plants.analytic import SampledPlant

    sc = variant(
        paper, **CREEP, **{"initial.x_m": 0.0, "initial.phi_deg": 0.0,
                           "contact.start": "rolling-equilibrium",
                           "contact.creep_coefficient_along_n": 100.0,
                           "contact.creep_coefficient_across_n": 100.0},
    )  # fmt: skip
    meas = SampledPlant(sc).reset()
    assert meas.p[6] == pytest.approx(math.asin(1.386 / 100.0), abs=1e-4)
    assert abs(meas.pdot[3]) < 1e-12


def test_stiff_creep_is_the_no_slip_plant(paper: Scenario) -> None:
    """K -> infinity on an ideal drive (the no-slip model's): the creep plant converges on the
    no-slip plant (measured, largest of x, y, phi, delta: 2.6e-5, 1.9e-7, 6.1e-8 at
    K = 1e4, 1e5, 1e6 N; what is left at 1e6 is the sheet's and the ruck's own inertia)."""
    base = {"analytic.buckle_convention": "material", "initial.delta_m": 5e-6,
            "contact.start": "unsteered"}  # fmt: skip
    no_slip = run_analytic(variant(paper, **base)).trajectory
    gaps = []
    for k in (1e4, 1e5, 1e6):
        stiff = {"contact.creep_coefficient_along_n": k, "contact.creep_coefficient_across_n": k,
                 "actuation.drive_kv": 1e9}  # fmt: skip
        creeping = run_analytic(variant(paper, **{**base, **CREEP, **stiff})).trajectory
        gaps.append(np.abs(creeping.p[:, :4] - no_slip.p[:, :4]).max())
    assert gaps[0] > 10.0 * gaps[1] > 10.0 * gaps[2] and gaps[2] < 1e-7, gaps


def test_the_creep_plant_refuses_what_it_cannot_model(paper: Scenario) -> None:
    from twin.plants.analytic import SampledPlant

    with pytest.raises(ConfigError, match=r"needs analytic\.buckle_convention = 'material'"):
        SampledPlant(variant(paper, **{"analytic.creep": "linear"}))
    with pytest.raises(ConfigError, match=r"needs analytic\.loop = 'sampled'"):
        variant(paper, **CREEP, **{"analytic.loop": "continuous"})
    # A ruck that pushes past the cone: the sheet would start sliding.
    with pytest.raises(ConfigError, match=r"pushes each nip with 1\.39 N, at or past the cone"):
        run_analytic(variant(paper, **CREEP, **{"contact.nip_force_n": 0.5}))


def test_a_nip_past_its_cone_slides_on_it(paper: Scenario) -> None:
    """mu N = 1.5 N against the ruck's 1.39 N: during the manoeuvre the nips need more than the
    cone. Each patch's force then stays on the cone (the return mapping, as the twin's law), the
    plant says it slides, the run goes on, and the summary's sliding fraction is the larger
    nip's share of sliding samples; the compiled loop and the Python loop agree on all of it."""
    from twin.engine.loop import run_loop
    from twin.outputs.report import run_summary
    from twin.plants.analytic import SampledPlant

    sc = variant(load_paper_robust(), **CREEP, **{"contact.nip_force_n": 1.5})
    plant = SampledPlant(sc)
    sizes = []
    step = plant.step

    def recorded(u: np.ndarray, period: float) -> object:
        meas = step(u, period)
        e, cr = plant.state[16:20], plant.creep
        assert cr is not None
        fa = e[0::2] * cr.k_along_n / cr.sigma_along_m
        fc = e[1::2] * cr.k_across_n / cr.sigma_across_m
        sizes.append(np.hypot(fa, fc))
        return meas

    plant.step = recorded  # type: ignore[method-assign]
    slow = run_loop(sc, plant, build_controller(sc), fast=False)
    fast = run_analytic(sc)
    assert slow.completed and fast.completed
    assert max(np.max(x) for x in sizes) <= sc.contact.cone_n * (1.0 + 1e-9)
    assert slow.sliding is not None and fast.sliding is not None
    np.testing.assert_array_equal(slow.sliding, fast.sliding)
    share = slow.sliding.mean(axis=0).max()
    assert 0.01 < share < 0.2
    assert run_summary(fast).sliding_fraction == pytest.approx(share)
    # Where the cone is never reached nothing slides.
    held = run_analytic(variant(sc, **{"contact.nip_force_n": 5.0}))
    assert held.sliding is not None and not held.sliding.any()


def load_paper_robust() -> Scenario:
    from twin.config import load_scenario

    return load_scenario("paper-creep-robust")
