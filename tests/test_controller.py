"""The paper's controller: its first command, the singularity, the DSC start and sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import Observation, Reference
from controllers.paper import PaperController, PaperGains
from tests.conftest import random_states
from twin.config import Scenario
from twin.core.errors import ConfigError, SingularControlError
from twin.core.model import NipModel
from twin.core.schema import convert
from twin.engine.closed_loop import closed_loop_initial_state
from twin.engine.guard import build_controller
from twin.plants.analytic import AnalyticPlant


def test_first_command_against_hand_computation(paper: Scenario) -> None:
    """At t = 0 the wheels are unsteered and roll at V/r, so M = 0 and N^-1 is sparse:
    worked by hand from eqs 20-21 with the paper's gains (k = 60.., q = 900..)."""
    ctl = build_controller(paper)
    x0 = AnalyticPlant(paper.model()).initial_state(paper.initial)
    cmd = ctl.evaluate(0.0, x0[:8], x0[8:], np.zeros(2))
    b, r, w = 0.1, 0.02, 25.0
    x, y, phi = -0.012, 0.010, math.radians(10.0)
    v1 = 900.0 * (0.0 - x)  # xdot = xdot_d = 0
    v2 = 900.0 * (0.0 - y)  # ydot = y_d dot = V
    v3 = 900.0 * (0.0 - phi)
    v4 = 90000.0 * 5e-6
    np.testing.assert_allclose(cmd.v, [v1, v2, v3, v4], rtol=1e-14)
    u1 = v2 / r - (x + b) / r * v3  # in12, in13 at phi1 = 0
    u2 = v2 / r + (b - x) / r * v3  # in22, in23 at phi2 = 0, delta = 0
    phibar1 = (v1 + y * v3) / (r * w)  # in31, in33
    phibar2 = (v1 + y * v3 + v4) / (r * w)  # in41, in43, in44
    np.testing.assert_allclose(cmd.u[:2], [u1, u2], rtol=1e-12)
    np.testing.assert_allclose(cmd.steer_rate_unfiltered, [phibar1, phibar2], rtol=1e-12)


def test_command_linearises_outputs(paper: Scenario) -> None:
    """With the steering rates equal to the commanded ones, yddot = v exactly (eq 21)."""
    ctl = build_controller(paper)
    md = paper.model()
    p, eta = random_states(20, seed=11)
    pdot = md.velocities(p, eta)
    cmd = ctl.evaluate(0.05, p, pdot, np.zeros((20, 2)))
    eta2 = eta.copy()
    eta2[:, 2:] = cmd.steer_rate_unfiltered
    pdot2 = md.velocities(p, eta2)
    xdot = md.state_derivative(np.concatenate([p, pdot2], axis=1), cmd.u)
    cmd2 = ctl.evaluate(0.05, p, pdot2, np.zeros((20, 2)))
    np.testing.assert_allclose(xdot[:, 8:12], cmd2.v, rtol=1e-9, atol=1e-9)


def test_dsc_start(paper: Scenario) -> None:
    """docs/model.md correction 16: z(0) = phibar(0); wheels start unsteered so S(0) = z(0) != 0
    and u3, u4 are C S(0)."""
    ctl = build_controller(paper)
    plant = AnalyticPlant(paper.model())
    x0 = closed_loop_initial_state(paper, plant, ctl)
    # z(0) against the hand-worked phibar(0) of test_first_command_against_hand_computation
    # (not against the law's own output): wheels unsteered, rolling at w = V / r.
    r, w = 0.02, 25.0
    x, y, phi = -0.012, 0.010, math.radians(10.0)
    v1, v3, v4 = 900.0 * (0.0 - x), 900.0 * (0.0 - phi), 90000.0 * 5e-6
    phibar = np.array([(v1 + y * v3) / (r * w), (v1 + y * v3 + v4) / (r * w)])
    np.testing.assert_allclose(x0[16:], phibar, rtol=1e-12)
    cmd = ctl.evaluate(0.0, x0[:8], x0[8:16], x0[16:])
    np.testing.assert_allclose(cmd.filter_rate, 0.0, atol=1e-9)  # the filter sits on its input
    np.testing.assert_allclose(cmd.surface, phibar, rtol=1e-12)  # S(0) = z(0) - 0
    np.testing.assert_allclose(cmd.u[2:], 1000.0 * phibar, rtol=1e-12)


@pytest.mark.parametrize("wheel", [1, 2])
def test_zero_rolling_speed_raises_naming_wheel_and_time(paper: Scenario, wheel: int) -> None:
    ctl = build_controller(paper)
    md = paper.model()
    p = np.zeros(8)
    eta = np.array([25.0, 25.0, 0.0, 0.0])
    eta[wheel - 1] = 0.0
    pdot = md.velocities(p, eta)
    with pytest.raises(SingularControlError, match=rf"wheel {wheel}.*t = 0.123"):
        ctl.evaluate(0.123, p, pdot, np.zeros(2))
    batch = np.stack([md.velocities(p, [25.0, 25.0, 0, 0]), pdot])
    with pytest.raises(SingularControlError, match=rf"wheel {wheel}.*t = 0.2"):
        ctl.evaluate(np.array([0.1, 0.2]), np.stack([p, p]), batch, np.zeros((2, 2)))


def test_sampled_step_advances_filter_exactly(paper: Scenario) -> None:
    """step(): z+ = phibar + (z - phibar) exp(-T/tau); many short steps with the state held
    converge on phibar, and the steering inputs use the filter's average rate."""
    ctl = build_controller(paper)
    x0 = AnalyticPlant(paper.model()).initial_state(paper.initial)
    obs = Observation(0.0, x0[:8], x0[8:])
    ctl.reset(obs)
    ctl.z = np.zeros(2)  # start the filter away from its input
    cmd = ctl.step(obs, 1e-4)
    phibar = cmd.signals["steer_rate_unfiltered"]
    np.testing.assert_allclose(ctl.z, phibar * (1 - math.exp(-1.0)))
    np.testing.assert_allclose(cmd.signals["filter_rate"], ctl.z / 1e-4)
    np.testing.assert_allclose(cmd.u[2:], ctl.z / 1e-4 + 1000.0 * cmd.signals["surface"])
    for _ in range(50):
        cmd = ctl.step(obs, 1e-4)
    np.testing.assert_allclose(ctl.z, cmd.signals["steer_rate_unfiltered"], rtol=1e-12)
    with pytest.raises(ConfigError, match="control period"):
        ctl.step(obs, 0.0)


def test_reset_starts_the_filter_on_its_input(paper: Scenario) -> None:
    """docs/model.md correction 16 through the interface: after reset, the first sampled step has
    no filter motion (z = phibar), so u3, u4 are C S(0)."""
    ctl = build_controller(paper)
    x0 = AnalyticPlant(paper.model()).initial_state(paper.initial)
    obs = Observation(0.0, x0[:8], x0[8:])
    ctl.reset(obs)
    cmd = ctl.step(obs, 2e-4)
    np.testing.assert_allclose(cmd.signals["filter_rate"], 0.0, atol=1e-9)
    np.testing.assert_allclose(cmd.u[2:], 1000.0 * cmd.signals["surface"], rtol=1e-9)


def test_batched_law_equals_per_sample(paper: Scenario) -> None:
    ctl = build_controller(paper)
    md = paper.model()
    p, eta = random_states(6, seed=12)
    pdot = md.velocities(p, eta)
    z = np.random.default_rng(3).normal(size=(6, 2))
    t = np.linspace(0, 0.3, 6)
    batch = ctl.evaluate(t, p, pdot, z)
    for i in range(6):
        one = ctl.evaluate(float(t[i]), p[i], pdot[i], z[i])
        np.testing.assert_allclose(one.u, batch.u[i], rtol=1e-13)
        np.testing.assert_allclose(one.reference, batch.reference[i], rtol=1e-13)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("k", (60.0, 60.0, -1.0, 600.0), r"controller\.k\[2\].*> 0"),
        ("q", (900.0, 900.0, 900.0), r"controller\.q must be a list of 4 entries"),
        ("tau_s", (0.0, 1e-4), r"controller\.tau_s\[0\]"),
        ("c", (1000.0, math.inf), r"controller\.c\[1\]"),
    ],
)
def test_gains_are_validated(field: str, value: tuple[float, ...], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        convert({field: list(value)}, PaperGains, "controller")


def test_reference_is_validated() -> None:
    with pytest.raises(ConfigError, match="speed_m_s"):
        Reference(speed_m_s=0.0)
    ctl = PaperController(NipModel(0.1, 0.02), Reference())
    cmd = ctl.evaluate(0.4, np.zeros(8), np.full(8, 25.0), np.zeros(2))
    assert cmd.reference[1] == pytest.approx(0.2)
