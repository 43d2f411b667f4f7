"""The no-slip study: its physics claims on small, direct cases, and the quick study end to
end (it runs in CI)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from twin.cli import main
from twin.studies.noslip import run_case
from twin.studies.noslip_cases import Case


@pytest.mark.slow
def test_a_driven_roller_creeps_by_the_law(tmp_path: Path) -> None:
    """Straight feed against 0.5 N of drag: each nip carries 0.25 N, so the sheet lags the
    no-slip kinematics by F V t / K (0.25 / 47 x 0.5 m/s x 80 ms = 213 um for the typical
    roller), and 42 times less at K = 2000 N; x, phi, delta are untouched."""
    drag = {"contact.platen_drag_n": 0.5, "sheet.initial_buckle_m": 0.0}
    rows = {k: run_case(Case(f"K{k}", "open loop", "straight", "physical", k, drag), tmp_path)
            for k in (47.0, 2000.0)}  # fmt: skip
    for k, row in rows.items():
        assert row["error"] is None and row["converged"]
        lag = 0.25 / k * 0.5 * 0.08
        assert row["divergence_h0"]["y_m"] == pytest.approx(lag, rel=0.1), k
        assert row["divergence_h0"]["x_m"] < 1e-6 and row["divergence_h0"]["delta_m"] < 1e-6
    assert not rows[47.0]["holds"] and rows[2000.0]["holds"]


def test_mujocos_own_friction_is_no_roller(tmp_path: Path) -> None:
    """The comparison: MuJoCo's soft friction creeps as if K were ~8e4 N, over 1000 times a
    rubber roller's, so a twin on it cannot answer the no-slip question."""
    row = run_case(Case("solver", "traction", "traction-along", "solver", None), tmp_path)
    assert row["error"] is None and row["equivalent_k_n"] > 1e4


@pytest.mark.slow
def test_the_papers_controller_needs_a_creep_coefficient_no_roller_has(tmp_path: Path) -> None:
    """The headline, at both timesteps: at K = 1500 N the paper's controller loses the buckle
    and misses its targets; at 3000 N it meets them (rubber rollers: 20-200 N)."""
    rows = [run_case(Case(f"K{k}", "closed loop", "closed-loop", "physical", k), tmp_path)
            for k in (1500.0, 3000.0)]  # fmt: skip
    assert all(r["error"] is None and r["converged"] for r in rows)
    assert not rows[0]["meets_targets"] and rows[1]["meets_targets"]
    assert abs(rows[0]["final_error"]["delta_m"]) > 4e-6


@pytest.mark.slow
def test_quick_study_writes_its_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["study", "noslip", "--quick", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "results.json").read_text())
    assert len(rows) >= 12 and all(r["error"] is None for r in rows)
    report = (tmp_path / "report.md").read_text()
    assert "## The verdict" in report and "meets its targets only from K = 3e+03 N" in report
    figures = ("traction_curves.png", "divergence_vs_k.png", "hold_map.png", "controllers_vs_k.png")
    for figure in figures:
        assert (tmp_path / figure).stat().st_size > 10_000
        assert f"({figure})" in report
    # The controllers family: the creep-robust controller holds where the paper's loses it.
    by_name = {r["name"]: r for r in rows}
    assert by_name["controller-creep-robust-K50"]["meets_targets"]
    assert not by_name["controller-paper-K50"]["meets_targets"]
    assert "controller 'creep-robust'** (from the rolling equilibrium" in report
    # Every closed-loop case (4) and every controllers case (4) leaves its recording.
    recordings = sorted((tmp_path / "cases").glob("*.mcap"))
    assert len(recordings) == 8
    assert "holds in" in capsys.readouterr().out
    # A case's recording carries the run's whole summary: `twin info` shows it.
    assert main(["info", str(recordings[0])]) == 0
    shown = capsys.readouterr().out
    assert "scenario / plant" in shown and "(none" not in shown


@pytest.mark.slow
def test_the_study_resumes_through_the_sweep_engine(tmp_path: Path) -> None:
    """One family, twice into one directory: the second run runs no case (the journal holds
    them all) and reports the same rows, in the catalogue's order."""
    from twin.studies.noslip import noslip_study

    calls: list[str] = []
    first = noslip_study(tmp_path, quick=True, workers=1, families=["traction"],
                         progress=lambda i, n, name: calls.append(name))  # fmt: skip
    assert [r["name"] for r in first] == [
        "traction-along-typical", "traction-across-typical", "traction-along-solver"
    ] and len(calls) == 3  # fmt: skip
    calls.clear()
    again = noslip_study(tmp_path, quick=True, workers=1, families=["traction"],
                         progress=lambda i, n, name: calls.append(name))  # fmt: skip
    assert calls == [] and [r["name"] for r in again] == [r["name"] for r in first]
    assert (tmp_path / "report.md").is_file() and len(
        (tmp_path / "cases.jsonl").read_text().splitlines()
    ) == 3


@pytest.mark.slow
def test_a_journalled_case_of_another_scenario_is_run_again(tmp_path: Path) -> None:
    """The journal keys each case by the case and its scenario text: a row whose key no longer
    matches (the base scenario changed) is not reused."""
    import json as _json

    from twin.studies.noslip import noslip_study

    noslip_study(tmp_path, quick=True, workers=1, families=["traction"])
    journal = tmp_path / "cases.jsonl"
    rows = [_json.loads(line) for line in journal.read_text().splitlines()]
    rows[0]["key"] = "stale"
    journal.write_text("".join(_json.dumps(r) + "\n" for r in rows))
    calls: list[str] = []
    noslip_study(tmp_path, quick=True, workers=1, families=["traction"],
                 progress=lambda i, n, name: calls.append(name))  # fmt: skip
    assert calls == [rows[0]["name"]]
