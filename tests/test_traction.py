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


def _check_law(points: list, k_n: float, mu_n: float, upto: float = 0.75) -> None:
    linear = [p for p in points if 0.1 * mu_n - 1e-9 <= p.load_n <= upto * mu_n + 1e-9]
    assert len(linear) >= 4
    for p in linear:
        assert not p.sliding
        assert p.creepage == pytest.approx(p.force_n / k_n, rel=0.05), (p, k_n)
        assert p.force_n == pytest.approx(p.load_n, rel=0.01)  # the nips carry the load
    assert points[-1].sliding  # and near or past the cone it slides
    assert all(not p.sliding for p in points if p.load_n <= upto * mu_n)


@pytest.mark.parametrize(("k_n", "speed"), [(50.0, 1.0), (1000.0, 0.25)])
def test_creepage_follows_the_stated_law_along(paper: Scenario, k_n: float, speed: float) -> None:
    points = traction_curve(_scenario(paper, k_n, speed, 1e-4), "along")
    _check_law(points, k_n, 2.0)


@pytest.mark.slow
@pytest.mark.parametrize(("k_n", "speed"), [(50.0, 0.25), (1000.0, 1.0), (300.0, 0.5)])
def test_creepage_follows_the_stated_law_along_slow(
    paper: Scenario, k_n: float, speed: float
) -> None:
    _check_law(traction_curve(_scenario(paper, k_n, speed, 1e-4), "along"), k_n, 2.0)


@pytest.mark.parametrize(("k_n", "speed"), [(300.0, 0.5)])
def test_creepage_follows_the_stated_law_across(paper: Scenario, k_n: float, speed: float) -> None:
    """Across the heading the law holds to 0.6 mu N at K = 300 N; past about 0.7 mu N the
    lateral creep runs away before the cone is reached, and at K = 50 N, V = 1 m/s it is 25 %
    stiffer than stated at 0.45 mu N (open, models/README.md)."""
    points = traction_curve(_scenario(paper, k_n, speed, 1e-4), "across")
    _check_law(points, k_n, 2.0, upto=0.6)


@pytest.mark.parametrize("direction", ["along"])
def test_the_same_point_at_two_timesteps(paper: Scenario, direction: str) -> None:
    """The law is the contact's, not the solver's: halving the timestep moves no point by
    more than 5 % (MuJoCo's own creep is proportional to the timestep)."""
    fine = traction_curve(_scenario(paper, 300.0, 0.5, 5e-5), direction, fractions=(0.3, 0.6))
    coarse = traction_curve(_scenario(paper, 300.0, 0.5, 1e-4), direction, fractions=(0.3, 0.6))
    for a, b in zip(fine, coarse, strict=True):
        assert a.creepage == pytest.approx(b.creepage, rel=0.05)
        assert a.creepage == pytest.approx(a.force_n / 300.0, rel=0.05)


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
