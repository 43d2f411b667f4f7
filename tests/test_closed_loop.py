"""The analytic closed loop: the paper's claims, convergence, accuracy, failures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import variant, with_changes
from twin.config import Scenario, load_scenario
from twin.core.errors import ConfigError, SimulationError
from twin.core.model import DELTA, BuckleConvention
from twin.engine.closed_loop import ClosedLoop, closed_loop_initial_state
from twin.engine.guard import build_controller
from twin.engine.loop import run_analytic
from twin.plants.analytic import AnalyticPlant
from twin.records.summary import STRETCH_THRESHOLD_M, summarise


@pytest.fixture(scope="module")
def continuous(paper: Scenario) -> Scenario:
    """The paper's own simulation: its law inside the ODE (`analytic.loop = "continuous"`)."""
    return variant(paper, **{"analytic.loop": "continuous"})


#: The paper's claims hold for its own continuous simulation, for its controller sampled at
#: the twin's control period, and for the creep-robust controller on the no-slip plant.
CLAIMED = {
    "continuous": {"analytic.loop": "continuous"},
    "sampled": {},
    "creep-robust": {"controller.kind": "creep-robust"},
}


@pytest.fixture(scope="module", params=list(CLAIMED))
def paper_run(paper: Scenario, request: pytest.FixtureRequest):  # type: ignore[no-untyped-def]
    result = run_analytic(variant(paper, **CLAIMED[request.param]))
    assert result.completed
    return result


def test_paper_claims_hold(paper_run) -> None:  # type: ignore[no-untyped-def]
    """Sec. IV-V: delta is never negative and its peak stays below 6 um; the sheet reaches
    (x, phi, delta) = (0, 0, 5 um) on y_d(0.4 s) = 200 mm."""
    s = summarise(paper_run.trajectory)
    assert not s.buckle.stretched
    assert s.buckle.min_m > STRETCH_THRESHOLD_M
    assert 5e-6 < s.buckle.peak_m < 6e-6
    assert abs(s.final_error.x_m) < 5e-6
    assert abs(s.final_error.y_m) < 5e-6
    assert abs(s.final_error.phi_rad) < 1e-4
    assert abs(s.final_error.delta_m) < 1e-9
    assert paper_run.trajectory.p[-1, 1] == pytest.approx(0.2, abs=1e-5)
    assert s.valid and not s.warnings
    # Fig. 6-7: steering returns to zero and the wheel speeds become equal.
    tr = paper_run.trajectory
    assert np.abs(tr.p[-1, 6:8]).max() < 1e-3
    assert abs(tr.pdot[-1, 4] - tr.pdot[-1, 5]) < 1e-2  # of 25 rad/s


def test_errors_decay_exponentially(paper_run) -> None:  # type: ignore[no-untyped-def]
    """The linearised loop has double poles at -30 /s (x, y, phi): their errors decay at
    least at that rate once the transient has passed. delta (poles at -300 /s) settles within
    1 % of its step by 0.1 s and then follows the slower channels through the DSC lag."""
    tr = paper_run.trajectory
    err = np.abs(tr.error)
    t = tr.time_s

    def at(time_s: float) -> np.ndarray:
        return err[round(time_s / (t[1] - t[0]))]

    # (1 + 30 t) exp(-30 t) falls by (1 + 30 t2)/(1 + 30 t1) exp(-30 (t2 - t1)) between t1, t2.
    expected = (1 + 30 * 0.3) / (1 + 30 * 0.15) * math.exp(-30 * 0.15)
    for k in range(3):
        ratio = at(0.3)[k] / at(0.15)[k]
        assert ratio < 2.0 * expected, (k, ratio, expected)
    assert at(0.1)[DELTA] < 1e-2 * 5e-6
    assert at(0.3)[DELTA] < 0.1 * at(0.1)[DELTA]


def test_integrator_converges_at_fourth_order(continuous: Scenario) -> None:
    """Halving the step divides the error by at least about 2^4 (the buckle at its peak and
    the final lateral position; pre-asymptotically the ratio is larger), and the shipped
    step's values sit within 1e-5 of the finest run."""
    runs = [run_analytic(continuous, step_s=h).trajectory for h in (5e-4 / 2, 5e-4 / 4, 5e-4 / 8)]

    def probe(tr) -> np.ndarray:  # type: ignore[no-untyped-def]
        i = round(0.035 / (tr.time_s[1] - tr.time_s[0]))
        return np.array([tr.p[i, DELTA], tr.p[-1, 0]])

    a, b, c = (probe(tr) for tr in runs)
    order = np.log2(np.abs(a - b) / np.abs(b - c))
    assert (order > 3.5).all(), order
    np.testing.assert_allclose(a, c, rtol=1e-5)


@pytest.mark.slow
def test_agrees_with_bdf_reference(continuous: Scenario) -> None:
    """An independent integrator (scipy's BDF, rtol 1e-10) on the same right-hand side gives
    the same headline figures to 1e-5 relative."""
    solve_ivp = pytest.importorskip("scipy.integrate").solve_ivp
    from twin.engine.loop import trajectory_from_states

    ctl = build_controller(continuous)
    plant = AnalyticPlant(continuous.model())
    x0 = closed_loop_initial_state(continuous, plant, ctl)  # type: ignore[arg-type]
    ours = run_analytic(continuous).trajectory
    sol = solve_ivp(
        ClosedLoop(ctl).rhs, (0.0, 0.4), x0, method="BDF", rtol=1e-10, atol=1e-13,
        t_eval=ours.time_s,
    )  # fmt: skip
    ref = trajectory_from_states(ctl, sol.t, sol.y.T)  # type: ignore[arg-type]
    s_ours, s_ref = summarise(ours), summarise(ref)
    assert s_ours.buckle.peak_m == pytest.approx(s_ref.buckle.peak_m, rel=1e-5)
    for key in ("x", "y", "phi", "delta"):
        assert getattr(s_ours.settling_time_s, key) == pytest.approx(
            getattr(s_ref.settling_time_s, key), rel=1e-5
        )


def test_paper_x10_variant(paper_text: str) -> None:
    x10 = load_scenario("paper-x10")
    assert x10.initial.x_m == -0.010
    s = summarise(run_analytic(x10).trajectory)
    assert not s.buckle.stretched and s.buckle.peak_m < 6e-6


def test_identical_runs_give_identical_trajectories(paper: Scenario) -> None:
    a, b = run_analytic(paper).trajectory, run_analytic(paper).trajectory
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.u, b.u)


def test_material_convention_runs_consistently(paper_text: str) -> None:
    """Plant and controller under the material convention: the loop is consistent, so it
    tracks as well as the paper's (the sign only matters when plant and model disagree)."""
    sc = with_changes(
        paper_text,
        a='[controller] => [analytic]\nbuckle_convention = "material"\n\n[controller]',
    )
    assert sc.analytic.buckle_convention is BuckleConvention.MATERIAL
    s = summarise(run_analytic(sc).trajectory)
    assert abs(s.final_error.delta_m) < 1e-9 and not s.buckle.stretched


def test_failure_half_way_keeps_trajectory(paper_text: str) -> None:
    """A sheet entering 300 mm ahead makes the controller brake a wheel through zero speed:
    the run stops with a SimulationError and the trajectory up to it, continuous or sampled
    (compiled or generic: the same sample and the same wheel)."""
    sc = with_changes(paper_text, y="y_m = 0.010 => y_m = 0.300")
    continuous = variant(sc, **{"analytic.loop": "continuous"})
    runs = [run_analytic(continuous), run_analytic(sc), run_analytic(sc, fast=False)]
    for result in runs:
        assert isinstance(result.error, SimulationError)
        assert result.error.time_s is not None and 0.0 < result.error.time_s < 0.4
        assert 1 < len(result.trajectory) < 1601
        assert np.isfinite(result.trajectory.p).all()
        assert "wheel 2 rolling speed th2dot" in str(result.error)
    assert "reached zero" in str(runs[0].error)
    assert "crossed zero" in str(runs[2].error)
    assert len(runs[1].trajectory) == len(runs[2].trajectory)
    assert runs[1].error.time_s == runs[2].error.time_s  # type: ignore[union-attr]


def test_steering_past_90_deg_is_flagged(paper_text: str) -> None:
    sc = with_changes(paper_text, x="x_m = -0.012 => x_m = -0.200")
    s = summarise(run_analytic(sc).trajectory)
    assert s.steer_peak_rad[1] > math.pi / 2
    assert not s.valid
    assert any("wheel 2 steered past 90 deg" in w for w in s.warnings)


def test_unstable_step_is_rejected(continuous: Scenario) -> None:
    with pytest.raises(ConfigError, match=r"unstable for RK4.*tau"):
        run_analytic(continuous, step_s=4e-4)
    with pytest.raises(ConfigError, match="integer multiple"):
        run_analytic(continuous, step_s=2.4e-4)
