"""The twin in a user's CI: requirements in the scenario, exit codes, JUnit reports that a
JUnit reader parses, `twin check` on a finished run, `twin compare` against a baseline, and
progress for CI logs. Through the command line."""

from __future__ import annotations

import json
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from twin.cli import main
from twin.config import with_overrides

PASSING = """
[[requirements]]
name = "a small buckle"
metric = "buckle.peak_m"
max = 6e-6
[[requirements]]
name = "never stretched"
metric = "buckle.stretched"
equals = false
"""
FAILING = """
[[requirements]]
name = "impossible registration"
metric = "final_error.x_m"
abs_max = 1e-12
[[requirements]]
name = "peak steer of wheel 2"
metric = "steer_peak_rad[1]"
max = 0.1
"""


def cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def _scenario(tmp_path: Path, paper_text: str, requirements: str, name: str = "paper",
              **overrides: Any) -> Path:  # fmt: skip
    """The paper scenario cut to 0.05 s (unless `overrides` say otherwise), its own
    requirements replaced by `requirements` (TOML tables)."""
    stated = tomllib.loads(requirements).get("requirements", [])
    text = with_overrides(paper_text, {"duration_s": 0.05, "requirements": stated, **overrides})
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _junit(path: Path) -> ET.Element:
    root = ET.parse(path).getroot()
    assert root.tag == "testsuites"
    return root


def test_a_failing_requirement_exits_3_with_its_failure_in_junit(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _scenario(tmp_path, paper_text, FAILING)
    junit = tmp_path / "report" / "junit.xml"
    code, _, err = cli(["run", str(path), "--out", str(tmp_path / "o"), "--junit", str(junit)],
                         capsys)  # fmt: skip
    assert code == 3 and "2 of 2 requirements failed" in err
    (suite,) = _junit(junit)
    assert suite.get("name") == "paper (analytic plant)" and suite.get("failures") == "2"
    cases = {case.get("name"): case for case in suite}
    failure = cases["impossible registration"].find("failure")
    assert failure is not None and "breaks abs_max 1e-12" in failure.get("message", "")
    assert "final_error.x_m = " in (failure.text or "") and "|.| <= 1e-12" in (failure.text or "")
    steer = cases["peak steer of wheel 2"].find("failure")
    assert steer is not None and "steer_peak_rad[1]" in steer.get("message", "")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert [r["passed"] for r in summary["requirements"]] == [False, False]


@pytest.mark.parametrize(
    ("requirements", "message"),
    [
        ('[[requirements]]\nname = "a"\nmetric = "final_error.z_m"\nmax = 1.0\n',
         "requirements[0] ('a'): metric 'final_error.z_m' is not a number or a boolean"),
        ('[[requirements]]\nname = "a"\nmetric = "final_error.x_m"\n', "no bound"),
        ('[[requirements]]\nname = "a"\nmetric = "final_error.x_m"\nequals = true\n',
         "equals = True does not match metric 'final_error.x_m' (a number)"),
        ('[[requirements]]\nname = "a"\nmetric = "buckle.stretched"\nmax = 1.0\n',
         "is a boolean: only equals applies"),
        ('[[requirements]]\nname = "a"\nmetric = "buckle.peak_m"\nmax = 1.0\n'
         '[[requirements]]\nname = "a"\nmetric = "buckle.min_m"\nmin = 0.0\n',
         "requirements[1] ('a'): the name is used twice"),
        ('[[requirements]]\nname = "a"\nmetric = "buckle.peak_m"\nbelow = 1.0\n',
         "unknown key requirements[0].below"),
        ('[[requirements]]\nname = "slip"\nmetric = "slip.nip1.sliding_fraction"\nmax = 0.05\n',
         "requirement 'slip': metric 'slip.nip1.sliding_fraction' is produced only by the "
         "mujoco plant"),
    ],
)  # fmt: skip
def test_bad_requirements_are_bad_input_naming_the_requirement(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str], requirements: str,
    message: str,
) -> None:  # fmt: skip
    path = _scenario(tmp_path, paper_text, "\n" + requirements)
    code, _, err = cli(["run", str(path), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and message in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_check_judges_a_finished_run_without_running_it(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    assert cli(["run", str(_scenario(tmp_path, paper_text, PASSING)), "--out", str(out),
                "--figures", "none"], capsys)[0] == 0  # fmt: skip
    assert not list(out.glob("*.png"))  # --figures none draws none
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    code, printed, _ = cli(["check", str(out)], capsys)  # the run's own requirements
    assert code == 0 and printed.count("    pass  ") == 3  # both and the run's validity
    require = tmp_path / "stricter.toml"
    require.write_text(FAILING)
    junit = tmp_path / "check.xml"
    code, _, err = cli(["check", str(out), "--require", str(require), "--junit", str(junit)],
                       capsys)  # fmt: skip
    assert code == 3 and "2 of 2 requirements failed" in err
    assert _junit(junit)[0].get("failures") == "2"
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before  # nothing re-run
    code, _, err = cli(["check", str(tmp_path)], capsys)
    assert code == 2 and "holds no summary.json" in err


@pytest.fixture(scope="module")
def baseline(tmp_path_factory: pytest.TempPathFactory, paper_text: str) -> Path:
    base = tmp_path_factory.mktemp("baseline")
    out = base / "run"
    assert main(["run", str(_scenario(base, paper_text, "")), "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_two_runs_of_one_scenario_compare_exactly_equal(
    tmp_path: Path, baseline: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    again = tmp_path / "again"
    assert cli(["run", str(_scenario(tmp_path, paper_text, "")), "--out", str(again)],
               capsys)[0] == 0  # fmt: skip
    figure = tmp_path / "diff.png"
    code, out, _ = cli(
        [
            "compare",
            str(baseline),
            str(again),
            "--figure",
            str(figure),
            "--atol-m",
            "0",
            "--atol-rad",
            "0",
            "--atol-rate",
            "0",
        ],
        capsys,
    )
    assert code == 0 and "DIFFERS" not in out and figure.stat().st_size > 1000
    assert "final error x" in out and "baseline" in out
    # Without --figure the figure goes beside the --junit report, and without either nowhere
    # (never into the working directory).
    report = tmp_path / "reports" / "compare.xml"
    assert cli(["compare", str(baseline), str(again), "--junit", str(report)], capsys)[0] == 0
    assert (report.parent / "compare.png").stat().st_size > 1000
    _, out, _ = cli(["compare", str(baseline), str(again)], capsys)
    assert "differences over time" not in out and not (Path.cwd() / "compare.png").exists()


def test_a_changed_gain_differs_and_names_the_signal(
    tmp_path: Path, baseline: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    changed = _scenario(tmp_path, paper_text, "", **{"controller.k[0]": 61.0})
    cand = tmp_path / "cand"
    cli(["run", str(changed), "--out", str(cand)], capsys)
    junit = tmp_path / "compare.xml"
    code, out, err = cli(["compare", str(baseline), str(cand), "--figure",
                          str(tmp_path / "d.png"), "--junit", str(junit)], capsys)  # fmt: skip
    assert code == 3 and "DIFFERS" in out
    assert "signals differ beyond their tolerance; most: " in err and " at t = " in err
    zero = ["--atol-m", "0", "--atol-rad", "0", "--atol-rate", "0"]  # exact: no division
    code, _, err = cli(["compare", str(baseline), str(cand), "--figure", str(tmp_path / "z.png"),
                        *zero], capsys)  # fmt: skip
    assert code == 3 and "most: " in err
    (suite,) = _junit(junit)
    failed = {c.get("name") for c in suite if c.find("failure") is not None}
    assert "x" in failed


def test_runs_of_different_durations_are_not_comparable(
    tmp_path: Path, baseline: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    shorter = _scenario(tmp_path, paper_text, "", name="shorter", duration_s=0.02)
    cand = tmp_path / "short"
    cli(["run", str(shorter), "--out", str(cand)], capsys)
    code, _, err = cli(["compare", str(baseline), str(cand), "--figure", str(tmp_path / "d.png")],
                       capsys)  # fmt: skip
    assert code == 2 and "not comparable" in err and "different durations" in err


def test_progress_is_sparse_in_a_log_and_absent_when_quiet(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "s.toml"
    spec.write_text('name = "s"\nbase = "paper"\n[[vary]]\nkey = "initial.x_m"\n'
                    "grid = [-0.01, -0.005, 0.0, 0.005, 0.01]\n")  # fmt: skip
    code, _, err = cli(["sweep", str(spec), "--out", str(tmp_path / "a"), "--workers", "1"],
                       capsys)  # fmt: skip
    lines = [ln for ln in err.splitlines() if ln.strip().startswith("runs:")]
    assert code == 0 and 1 <= len(lines) <= 10 and "5/5 (100%)" in lines[-1]
    assert "\r" not in err  # no bar redrawn in a log
    code, _, err = cli(["sweep", str(spec), "--out", str(tmp_path / "b"), "--workers", "1",
                        "--quiet"], capsys)  # fmt: skip
    assert code == 0 and "runs:" not in err


@pytest.mark.parametrize("workflow", ["github-actions.yml", "gitlab-ci.yml"])
def test_the_ci_workflows_use_the_commands_as_they_are(workflow: str) -> None:
    """Every `twin ...` command in the shipped CI workflows parses with today's command line
    (a renamed flag fails here, not in a user's pipeline)."""
    import shlex

    from twin.cli import _parser

    text = (Path(__file__).parents[1] / "docs" / "ci" / workflow).read_text()
    lines = [ln.strip().removeprefix("- ").removeprefix("run: ") for ln in text.splitlines()]
    commands = [ln.split(" || ")[0] for ln in lines if ln.startswith("twin ")]
    assert {c.split()[1] for c in commands} == {"run", "compare"}, commands
    for command in commands:
        args = shlex.split(command.replace('"$SCENARIO"', "s.toml").replace('"$BASELINE"', "b"))
        _parser().parse_args(args[1:])  # SystemExit (a usage error) fails the test


def test_a_requirement_on_a_run_that_did_not_complete_fails(paper_text: str) -> None:
    """A run stopped at 3.4 ms holds its buckle and was never stretched, so far: each of its
    requirements fails all the same, naming where it stopped."""
    from twin.config import parse_scenario
    from twin.core.errors import SimulationError
    from twin.engine.loop import run_analytic
    from twin.outputs.report import run_summary
    from twin.records.trajectory import RunResult

    scenario = parse_scenario(paper_text)
    done = run_analytic(scenario)
    tr = done.trajectory
    partial = tr.first(int(np.count_nonzero(tr.time_s <= 3.4e-3 + 1e-12)))
    result = RunResult(scenario, "analytic", partial, 0.01,
                       SimulationError("stopped", time_s=3.4e-3))  # fmt: skip
    verdicts = run_summary(result).requirements
    assert verdicts and not any(v.passed for v in verdicts)
    assert all("did not complete" in v.reason and "0.0034 s" in v.reason for v in verdicts)
    assert all(v.passed for v in run_summary(done).requirements)


def test_a_studys_derived_figures_are_judged_by_the_same_bounds() -> None:
    """`meets` (a study's figures from several runs, the no-slip tolerance on an extrapolated
    divergence) applies each bound as `judge` does on a summary, edges included."""
    from twin.experiments.studies.noslip_cases import NO_SLIP_HOLDS
    from twin.records.requirements import Requirement, broken_bound, meets

    req = Requirement(name="r", metric="model_divergence.x_m", max=1e-5, min=0.0)
    assert broken_bound(req, 1e-5) == "" and broken_bound(req, 0.0) == ""
    assert broken_bound(req, 1.1e-5) == "breaks max 1e-05"
    assert broken_bound(req, -1e-9) == "breaks min 0.0"
    values = {r.metric: 0.0 for r in NO_SLIP_HOLDS}
    assert meets(NO_SLIP_HOLDS, values)
    assert not meets(NO_SLIP_HOLDS, {**values, "model_divergence.phi_rad": 1.01e-4})
    assert meets(NO_SLIP_HOLDS, {**values, "model_divergence.phi_rad": 0.99e-4})
