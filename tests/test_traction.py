"""The traction rigs against the stated creep law. The curve: steady creepage = F / K within
1 % for F from 0.1 to 0.75 mu N (every load step settled), sliding at F >= mu N, the same point
at two timesteps. The step: the traction's response to a step in creepage is sigma / V
(within 10 %; measured within 2.1 %) across K, V and both directions, whatever impratio."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from twin.cli import main
from twin.config import Scenario, parse_scenario, with_overrides
from twin.experiments.traction import traction_curve


def _scenario(paper: Scenario, k_n: float, speed: float, h: float) -> Scenario:
    text = with_overrides(paper.source_text, {
        "contact.creep_coefficient_along_n": k_n, "contact.creep_coefficient_across_n": k_n,
        "initial.speed_m_s": speed, "reference.speed_m_s": speed,
        "simulation.timestep_s": h, "simulation.control_period_s": 2 * h,
        "contact.contact_timeconst_s": 2 * h})  # fmt: skip
    return parse_scenario(text)


def _check_law(points: list, k_n: float, mu_n: float) -> None:
    linear = [p for p in points if 0.1 * mu_n - 1e-9 <= p.load_n <= 0.75 * mu_n + 1e-9]
    assert len(linear) == 6
    for p in linear:
        assert not p.sliding
        assert p.creepage == pytest.approx(p.force_n / k_n, rel=0.01), (p, k_n)
        assert p.force_n == pytest.approx(p.load_n, rel=0.01)  # the nips carry the load
    assert points[-1].sliding and points[-1].load_n >= mu_n  # past the cone it slides
    assert all(not p.sliding for p in points if p.load_n < mu_n)


CASES = [(k, v, h) for k in (50.0, 1000.0) for v in (0.25, 1.0) for h in (5e-5, 1e-4)]
FAST = {(50.0, 1.0, 1e-4)}  # the others (settled, 1-8 s each) with the slow tests


@pytest.mark.parametrize("direction", ["along", "across"])
@pytest.mark.parametrize(
    ("k_n", "speed", "h"),
    [c if c in FAST else pytest.param(*c, marks=pytest.mark.slow) for c in CASES],
)
def test_creepage_follows_the_stated_law(
    paper: Scenario, k_n: float, speed: float, h: float, direction: str
) -> None:
    """The issue's acceptance: K 50-1000 N, V 0.25-1 m/s, h 5e-5 and 1e-4 s, both directions
    (one corner in the default suite, all eight with the slow tests)."""
    _check_law(traction_curve(_scenario(paper, k_n, speed, h), direction), k_n, 2.0)


@pytest.mark.parametrize("direction", ["along", "across"])
def test_a_soft_fast_nip_settles_every_load_step(paper: Scenario, direction: str) -> None:
    """The issue's corner: K 20 / 15 N (anisotropic), V = 1 m/s, mu 1.3, N 1.5 N: its traction
    rings and relaxes over tens of ms (20 ms load steps read 0.79-0.98 of the law); settled,
    every point below the cone is within 1 % of the law in both directions."""
    text = with_overrides(_scenario(paper, 20.0, 1.0, 1e-4).source_text, {
        "contact.creep_coefficient_across_n": 15.0, "contact.wheel_friction": 1.3,
        "contact.nip_force_n": 1.5})  # fmt: skip
    k = 20.0 if direction == "along" else 15.0
    points = traction_curve(parse_scenario(text), direction, fractions=(0.1, 0.3, 0.6, 0.9))
    for p in points:
        assert not p.sliding
        assert p.force_n == pytest.approx(k * p.creepage, rel=0.01), p


STEP_CASES = [(k, v) for k in (20.0, 1000.0) for v in (0.25, 1.0)]


@pytest.mark.parametrize("direction", ["along", "across"])
@pytest.mark.parametrize(
    ("k_n", "speed"),
    [c if c == (20.0, 1.0) else pytest.param(*c, marks=pytest.mark.slow) for c in STEP_CASES],
)
def test_a_step_in_creepage_builds_up_over_the_relaxation_length(
    paper: Scenario, k_n: float, speed: float, direction: str
) -> None:
    """The issue's acceptance: the response time within 10 % of sigma / V for K 20-1000 N and
    V 0.25-1 m/s, both directions (sigma the roller's 3.2 / 2.5 mm); the steady traction is
    K x creepage within 1 %."""
    from twin.experiments.traction import step_response

    r = step_response(_scenario(paper, k_n, speed, 1e-4), direction)
    assert r.response_time_s == pytest.approx(r.expected_response_time_s, rel=0.10)
    assert r.response_time_s == pytest.approx(r.expected_response_time_s + r.solver_lag_s, rel=0.03)
    assert r.steady_force_n == pytest.approx(k_n * r.steady_creepage, rel=0.01)


@pytest.mark.slow
def test_the_step_does_not_move_with_impratio_or_the_timestep(paper: Scenario) -> None:
    """For a fixed sigma the response is the same at impratio 1 and 5 (to the bit: the law
    writes the rows impratio would set) and at h / 2 within the lag's own change (h / 4)."""
    from twin.experiments.traction import step_response

    base = _scenario(paper, 47.0, 0.5, 1e-4)
    runs = [
        step_response(parse_scenario(with_overrides(base.source_text,
                                                    {"simulation.impratio": i})), "across")
        for i in (1.0, 5.0)
    ]  # fmt: skip
    assert runs[0].response_time_s == runs[1].response_time_s
    np.testing.assert_array_equal(runs[0].force_n, runs[1].force_n)
    fine = step_response(_scenario(paper, 47.0, 0.5, 5e-5), "across")
    assert fine.response_time_s == pytest.approx(runs[0].response_time_s - 2.5e-5, abs=5e-6)


@pytest.mark.parametrize("direction", ["along", "across"])
@pytest.mark.slow
def test_the_same_point_at_two_timesteps(paper: Scenario, direction: str) -> None:
    """The law is the contact's, not the solver's: halving the timestep moves no point by
    more than 5 % (MuJoCo's own creep is proportional to the timestep)."""
    fine = traction_curve(_scenario(paper, 300.0, 0.5, 5e-5), direction, fractions=(0.3, 0.6))
    coarse = traction_curve(_scenario(paper, 300.0, 0.5, 1e-4), direction, fractions=(0.3, 0.6))
    for a, b in zip(fine, coarse, strict=True):
        assert a.creepage == pytest.approx(b.creepage, rel=0.05)
        assert a.creepage == pytest.approx(a.force_n / 300.0, rel=0.05)


def test_solver_creep_is_the_timestep_artefact(paper: Scenario) -> None:
    """The comparison: MuJoCo's own friction creeps as kappa F with kappa = R / b proportional
    to the timestep (b = 1 / (d_max t_c), t_c = 2 h): its creepage halves with the step, and is
    ~1e3 times below a rubber roller's."""

    def creepage(h: float) -> float:
        text = with_overrides(_scenario(paper, 300.0, 0.5, h).source_text, {
            "contact.creep": "solver", "simulation.impratio": 1.0})  # fmt: skip
        return traction_curve(parse_scenario(text), "along", fractions=(0.3,))[0].creepage

    fine, coarse = creepage(5e-5), creepage(1e-4)
    assert fine / coarse == pytest.approx(0.5, rel=0.05)
    assert coarse < 0.1 * 0.6 / 47.0  # a tenth of the typical roller's at 0.6 N


@pytest.mark.slow
def test_traction_command_writes_its_curve(tmp_path: Path) -> None:
    out = tmp_path / "rig"
    assert main(["traction", "paper", "--direction", "along", "--out", str(out)]) == 0
    data = json.loads((out / "traction.json").read_text())
    assert data["direction"] == "along" and data["mu_n"] == 2.0
    assert data["creep_coefficient_n"] == pytest.approx(47.245, rel=1e-3)  # the typical roller
    first = data["points"][0]
    assert first["creepage"] == pytest.approx(first["force_n"] / data["creep_coefficient_n"], 0.05)
    assert data["points"][-1]["sliding"]
    assert (out / "traction.png").stat().st_size > 10_000


def test_traction_step_command_writes_its_response(tmp_path: Path) -> None:
    """`twin traction --step`: step.json with the response time and the law's sigma / V, and
    its figure."""
    out = tmp_path / "step"
    assert main(["traction", "paper", "--step", "--direction", "across", "--out", str(out)]) == 0
    data = json.loads((out / "step.json").read_text())
    assert data["relaxation_length_m"] == pytest.approx(2.464e-3, rel=1e-3)  # the roller's
    assert data["speed_m_s"] == 0.5
    tau = data["relaxation_length_m"] / data["speed_m_s"]
    assert data["expected_response_time_s"] == pytest.approx(tau, rel=1e-12)
    assert data["response_time_s"] == pytest.approx(tau, rel=0.05)
    assert data["steady_force_n"] == pytest.approx(
        data["creep_coefficient_n"] * data["steady_creepage"], rel=0.01
    )
    assert len(data["time_s"]) == len(data["force_n"]) == len(data["creepage"])
    assert (out / "step.png").stat().st_size > 10_000
