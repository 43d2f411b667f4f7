"""The no-slip study: its physics claims on small, direct cases, and the quick study end to
end (it runs in CI)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from twin.cli import main
from twin.study import Case, run_case


def _case(manoeuvre: str, name: str, **overrides: object) -> Case:
    return Case(name, "test", manoeuvre, "test", 0.0, dict(overrides))


def test_generous_friction_holds_the_no_slip_assumption(tmp_path: Path) -> None:
    row = run_case(_case("straight", "generous", **{"contact.nip_force_n": 5.0}), tmp_path)
    assert row["error"] is None
    assert row["slip_ratio_max"] < 1e-4
    assert row["holds"], row["divergence"]


def test_a_cone_below_the_demand_slides(tmp_path: Path) -> None:
    """The buckled sheet pushes each nip with ~1.2 N (measured where it sticks); with
    mu N = 0.25 N the nips cannot supply it: they slide and the controller loses x."""
    sticks = run_case(_case("closed-loop", "N5", **{"contact.nip_force_n": 5.0}), tmp_path)
    slides = run_case(_case("closed-loop", "N025", **{"contact.nip_force_n": 0.25}), tmp_path)
    demand = sticks["traction_steady_n"]
    assert 0.8 < demand < 2.0  # the buckle's push, supplied without sliding at 5 N
    assert slides["mu_n"] < demand
    assert slides["sliding_fraction"] > 5 * sticks["sliding_fraction"]
    assert abs(slides["tracking_error"]["x_m"]) > 20e-6 > abs(sticks["tracking_error"]["x_m"])
    assert Path(sticks["recording"]).stat().st_size > 100_000


def test_slip_grows_as_the_cone_shrinks(tmp_path: Path) -> None:
    """Toe-in (which asks the nips to push the sheet into a buckle): less nip force, more
    slip, monotonically."""
    ratios = [
        run_case(_case("toe-in", f"N{n}", **{"contact.nip_force_n": n}), tmp_path)["slip_ratio_max"]
        for n in (5.0, 2.0, 0.5)
    ]
    assert ratios[0] < ratios[1] < ratios[2], ratios


def test_the_creep_floor_falls_as_the_contact_tightens(tmp_path: Path) -> None:
    """Straight feed with generous friction: the creep is the soft contact's penetration
    (r_eff < r), so it falls with a smaller timestep (and contact time constant)."""
    creep = [
        run_case(
            _case(
                "straight",
                f"h{h}",
                **{
                    "contact.nip_force_n": 5.0,
                    "simulation.timestep_s": h,
                    "contact.contact_timeconst_s": 2 * h,
                },
            ),
            tmp_path,
        )["creep_um_s"]
        for h in (1e-4, 5e-5)
    ]
    assert creep[1] < 0.7 * creep[0], creep  # about proportional to the step


def test_quick_study_writes_its_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["study", "noslip", "--quick", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "results.json").read_text())
    assert len(rows) >= 20 and all(r["error"] is None for r in rows)
    report = (tmp_path / "report.md").read_text()
    assert "## The paper's scenario against the friction cone" in report
    assert (tmp_path / "slip_vs_cone.png").stat().st_size > 10_000
    assert len(list((tmp_path / "cases").glob("*.mcap"))) >= 2
    assert "holds in" in capsys.readouterr().out
