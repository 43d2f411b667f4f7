"""The traction-curve rig against the stated creep law: steady creepage = F / K within 5 %
for F from 0.1 to 0.75 mu N, sliding at F >= mu N, the same point at two timesteps."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from twin.cli import main
from twin.config import Scenario, parse_scenario, with_overrides
from twin.traction import traction_curve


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
        assert p.creepage == pytest.approx(p.force_n / k_n, rel=0.05), (p, k_n)
        assert p.force_n == pytest.approx(p.load_n, rel=0.01)  # the nips carry the load
    assert points[-1].sliding and points[-1].load_n >= mu_n  # past the cone it slides
    assert all(not p.sliding for p in points if p.load_n < mu_n)


CASES = [(k, v, h) for k in (50.0, 1000.0) for v in (0.25, 1.0) for h in (5e-5, 1e-4)]
FAST = {(50.0, 1.0, 1e-4), (1000.0, 0.25, 1e-4)}


@pytest.mark.parametrize("direction", ["along", "across"])
@pytest.mark.parametrize(
    ("k_n", "speed", "h"),
    [c if c in FAST else pytest.param(*c, marks=pytest.mark.slow) for c in CASES],
)
def test_creepage_follows_the_stated_law(
    paper: Scenario, k_n: float, speed: float, h: float, direction: str
) -> None:
    """The issue's acceptance: K 50-1000 N, V 0.25-1 m/s, h 5e-5 and 1e-4 s, both directions
    (the two extreme corners in the default suite, all eight with the slow tests)."""
    _check_law(traction_curve(_scenario(paper, k_n, speed, h), direction), k_n, 2.0)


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
