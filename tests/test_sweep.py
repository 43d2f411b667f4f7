"""Sweeps: the plan, determinism across workers and backends, resume, error rows, and the
envelope refinement against an independent scan."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from twin.cli import main
from twin.core.errors import ConfigError
from twin.experiments.sweep import parse_spec, plan, run_key, sweep

SMALL = """
name = "small"
base = "paper"
plant = "analytic"
seed = 7
samples = 3
[[vary]]
key = "initial.x_m"
grid = [-0.05, 0.0, 0.05]
[[vary]]
key = "initial.phi_deg"
distribution = "truncnormal"
mean = 0.0
std = 8.0
low = -15.0
high = 15.0
[[requirements]]
name = "never stretched"
metric = "buckle.stretched"
equals = false
"""


def _table(path: Path) -> str:
    """The Parquet table as canonical JSON (so that NaN == NaN, as a table's reader means)."""
    return json.dumps(pq.read_table(path).to_pylist(), sort_keys=True)


def test_plan_is_seeded_and_keyed() -> None:
    spec = parse_spec(SMALL)
    a, b = plan(spec), plan(spec)
    assert a == b and len(a) == 9
    assert all(-15.0 <= p["initial.phi_deg"] <= 15.0 for p in a)
    assert len({run_key(spec, p) for p in a}) == 9
    other = parse_spec(SMALL.replace("seed = 7", "seed = 8"))
    assert plan(other) != a


@pytest.mark.slow
def test_same_table_whatever_the_worker_count(tmp_path: Path) -> None:
    spec = parse_spec(SMALL)
    sweep(spec, tmp_path / "one", workers=1)
    sweep(spec, tmp_path / "two", workers=2)
    one, two = (
        _table(tmp_path / "one" / "results.parquet"),
        _table(tmp_path / "two" / "results.parquet"),
    )
    assert one == two
    rows = json.loads(one)
    assert len(rows) == 9 and all(isinstance(r["pass"], bool) for r in rows)


@pytest.mark.slow
def _strict(text: str) -> object:
    def refuse(constant: str) -> None:
        raise AssertionError(f"the journal holds a bare {constant}: not JSON")

    return json.loads(text, parse_constant=refuse)


def test_resume_runs_only_what_is_missing(tmp_path: Path) -> None:
    spec = parse_spec(SMALL)
    out = tmp_path / "resume"
    sweep(spec, out, workers=1)
    fresh = _table(out / "results.parquet")
    journal = out / "runs.jsonl"
    lines = journal.read_text().splitlines()
    # NaN (a settling time never reached: x at x0 = 0 has nothing to settle from) as null,
    # the project's JSON rule; json.dumps wrote a bare NaN.
    rows = [_strict(line) for line in lines]
    assert any(r["settling_x_s"] is None for r in rows)  # type: ignore[index]
    journal.write_text("\n".join(lines[:4]) + "\n")  # as if interrupted after 4 runs
    sweep(spec, out, workers=1)
    assert _table(out / "results.parquet") == fresh  # resumed rows read as fresh ones
    keys = [json.loads(line)["key"] for line in journal.read_text().splitlines()]
    assert len(keys) == 9 and len(set(keys)) == 9  # the 5 missing ones ran, once each
    sweep(spec, out, workers=1)
    assert len(journal.read_text().splitlines()) == 9  # nothing left to run


def test_a_run_that_raises_is_a_row_with_its_error(tmp_path: Path) -> None:
    spec = parse_spec(
        SMALL.replace(
            'key = "initial.x_m"\ngrid = [-0.05, 0.0, 0.05]',
            'key = "initial.y_m"\ngrid = [0.01, 0.3]',
        )
    )
    rows = sweep(spec, tmp_path, workers=1)["rows"]
    failed = [r for r in rows if r["initial.y_m"] == 0.3]
    assert failed and all(not r["pass"] and "rolling speed" in r["error"] for r in failed)
    assert all(r["error"] is None for r in rows if r["initial.y_m"] == 0.01)


@pytest.mark.slow
def test_refinement_locates_a_known_boundary(tmp_path: Path) -> None:
    """At phi0 = 0 the sheet's lateral error at 0.4 s exceeds 10 um beyond some entry offset
    x* (the larger the offset, the longer the correction). A dense, independent scan brackets
    x* to 1 mm; the sweep's bisection on a 4 cm grid must land within its 1 mm tolerance."""
    text = """
name = "edge"
base = "paper"
plant = "analytic"
[[vary]]
key = "initial.phi_deg"
grid = [0.0]
[[vary]]
key = "initial.x_m"
grid = [0.0, 0.04, 0.08, 0.12, 0.16, 0.2]
[[requirements]]
name = "registers laterally"
metric = "final_error.x_m"
abs_max = 1e-5
[refine]
along = "initial.x_m"
across = "initial.phi_deg"
tolerance = 0.001
"""
    spec = parse_spec(text)
    out = sweep(spec, tmp_path / "edge", workers=1)
    (edge,) = out["boundary"]
    dense = json.dumps([round(float(x), 4) for x in np.arange(0.10, 0.20, 0.001)])
    scan_text = text.replace("grid = [0.0, 0.04, 0.08, 0.12, 0.16, 0.2]", f"grid = {dense}")
    scan = parse_spec(scan_text.split("[refine]")[0])
    rows = sweep(scan, tmp_path / "scan", workers=2)["rows"]
    first_fail = min(r["initial.x_m"] for r in rows if not r["pass"])
    assert abs(edge["initial.x_m"] - first_fail) <= 0.001 + 1e-9, (edge, first_fail)


def test_fail_on_requirements_exits_3_naming_the_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`--fail-on requirements`: a sweep whose runs all completed but some missed a requirement
    exits 3 and says how many; the default rule exits 0 on the same table (nothing raised)."""
    spec = tmp_path / "s.toml"
    spec.write_text(
        'name = "s"\nbase = "paper"\nplant = "analytic"\n'
        '[[vary]]\nkey = "initial.x_m"\ngrid = [0.0, 0.19]\n'
        '[[requirements]]\nname = "registers laterally"\nmetric = "final_error.x_m"\n'
        "abs_max = 1e-5\n"
    )
    args = ["sweep", str(spec), "--workers", "1", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "a"), "--fail-on", "requirements"]) == 3
    assert "1 of 2 runs missed their requirements" in capsys.readouterr().err
    rows = pq.read_table(tmp_path / "a" / "results.parquet").to_pylist()
    assert [r["failed"] for r in rows] == ["", "registers laterally"]
    assert main([*args, "--out", str(tmp_path / "b")]) == 0


def test_bad_specs_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(
        ConfigError, match=r"vary\[0\]\.key: key nowhere\.x: 'nowhere' is not a table"
    ):
        parse_spec(SMALL.replace('"initial.x_m"', '"nowhere.x"'))
    with pytest.raises(
        ConfigError,
        match=r"vary\[1\]\.distribution must be one of \['normal', 'truncnormal', 'uniform'\], "
        r"got 'cauchy'",
    ):
        parse_spec(SMALL.replace('"truncnormal"', '"cauchy"'))
    with pytest.raises(ConfigError, match=r"unknown key requirements\[0\]\.speed; allowed"):
        parse_spec(SMALL + "speed = 1\n")
    with pytest.raises(ConfigError, match=r"metric 'buckle\.nowhere' is not a number"):
        parse_spec(SMALL.replace('"buckle.stretched"', '"buckle.nowhere"'))
    with pytest.raises(ConfigError, match=r"\[criteria\] is gone: a sweep states"):
        parse_spec(SMALL + "[criteria]\nno_stretch = true\n")
    assert main(["sweep", str(tmp_path / "none.toml"), "--out", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.slow
def test_the_shipped_envelope_sweep_runs(tmp_path: Path) -> None:
    spec_path = Path(__file__).resolve().parents[1] / "twin" / "sweeps" / "envelope.toml"
    assert main(["sweep", str(spec_path), "--out", str(tmp_path)]) == 0
    table = pq.read_table(tmp_path / "results.parquet").to_pylist()
    report = (tmp_path / "report.md").read_text()
    # The table holds the plan, 9 skews x 11 offsets; the bisection's runs go to boundary.json.
    passed = sum(1 for r in table if r["pass"])
    assert len(table) == 99 and passed == 33  # docs/sweeps.md's figures
    for label, runs in (
        ("registers laterally", 54),
        ("the sheet was stretched", 42),
        ("wheel 1 steered past 90 deg", 11),
        ("wheel 2 steered past 90 deg", 11),
    ):
        assert f"| {label} | {runs} |" in report, label  # fmt: skip
    assert f"{len(table)} runs of `paper` on the analytic plant: {passed} pass" in report
    # One boundary row per skew of the grid, each bracket within the tolerance.
    rows = [line for line in report.splitlines() if re.match(r"^\| -?\d", line)]
    boundary = [line for line in rows if "[" in line]
    assert len({line.split("|")[1] for line in boundary}) == 9
    for line in boundary:
        low, high = (float(v) for v in line.split("[")[1].split("]")[0].split(","))
        assert 0 < high - low <= 0.001 + 1e-12
    assert (tmp_path / "envelope.png").stat().st_size > 10_000


@pytest.mark.slow
def test_ray_backend_gives_the_same_table(tmp_path: Path) -> None:
    """The same sweep on a local Ray instance started here gives the local table."""
    ray = pytest.importorskip("ray")
    spec = parse_spec(SMALL)
    sweep(spec, tmp_path / "local", workers=2)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        sweep(spec, tmp_path / "ray", ray_address="auto")
    finally:
        ray.shutdown()
    assert _table(tmp_path / "local" / "results.parquet") == _table(
        tmp_path / "ray" / "results.parquet"
    )


def test_a_gain_can_be_swept_entry_by_entry(tmp_path: Path) -> None:
    """`controller.k[3]` varies one entry of a gain list (the buckle's damping gain k4)."""
    spec = parse_spec(
        SMALL.split("[[vary]]")[0]
        + """
[[vary]]
key = "controller.k[3]"
grid = [300.0, 600.0]
[[requirements]]
name = "never stretched"
metric = "buckle.stretched"
equals = false
"""
    )
    rows = sweep(spec, tmp_path, workers=1)["rows"]
    assert [r["controller.k[3]"] for r in rows] == [300.0, 600.0]
    assert rows[0]["peak_buckle_m"] != rows[1]["peak_buckle_m"]
    with pytest.raises(ConfigError, match=r"has no entry \[7"):
        sweep(
            parse_spec(
                SMALL.split("[[vary]]")[0] + '[[vary]]\nkey = "controller.k[7]"\ngrid = [1.0]\n'
            ),
            tmp_path / "bad",
            workers=1,
        )


def test_an_integer_key_can_be_swept(tmp_path: Path) -> None:
    """Grid entries keep their type: sheet.n_strips (an integer) sweeps; before, every entry
    was made a float and each run failed with "must be an integer, got 15.0"."""
    spec = parse_spec(
        SMALL.replace('key = "initial.x_m"\ngrid = [-0.05, 0.0, 0.05]',
                      'key = "sheet.n_strips"\ngrid = [15, 30]')
        .replace("samples = 3", "samples = 1")
    )  # fmt: skip
    assert spec.vary[0].grid == (15, 30) and isinstance(spec.vary[0].grid[0], int)
    rows = sweep(spec, tmp_path, workers=1)["rows"]
    assert len(rows) == 2 and all(r["error"] is None for r in rows), rows
    with pytest.raises(
        ConfigError,
        match=r"vary\[0\]\.grid\[0\] must be a boolean or an integer or a number or a string, "
        r"got \[1\.0\]",
    ):
        parse_spec(SMALL.replace("grid = [-0.05, 0.0, 0.05]", "grid = [[1.0], 2.0]"))
