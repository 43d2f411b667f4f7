"""`twin.run`: the library call the command line is made of, equal to what `twin run` writes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import twin
from twin.cli import main
from twin.core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
#: Fields of summary.json that measure the machine, not the run.
TIMINGS = ("wall_time_s", "real_time_factor")


def _without_timings(summary: dict) -> dict:  # type: ignore[type-arg]
    return {k: v for k, v in summary.items() if k not in TIMINGS}


def test_a_run_in_memory_is_the_command_lines_run(tmp_path: Path) -> None:
    """In memory (no `out`): nothing written, the same summary as `twin run --out`."""
    done = twin.run("paper", plant="analytic")
    assert done.out is None and done.completed and done.passed and done.twin is None
    assert len(done.trajectory) == 2001 and done.summary.scenario == "paper"
    assert main(["run", "paper", "--plant", "analytic", "--out", str(tmp_path / "cli")]) == 0
    written = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert _without_timings(json.loads(done.summary.encode())) == _without_timings(written)


def test_a_run_with_out_writes_what_the_command_line_writes(tmp_path: Path) -> None:
    """With `out`: the same files as `twin run --out`, the same summary; overrides in the
    sweeps' grammar reach the scenario that ran (and its scenario.toml)."""
    overrides = {"duration_s": 0.05, "contact.nip_force_n": 3.0}
    done = twin.run("paper", plant="mujoco", out=tmp_path / "lib", overrides=overrides,
                    figures="none")  # fmt: skip
    assert done.out == tmp_path / "lib" and done.twin is not None
    assert done.scenario.contact.nip_force_n == 3.0
    lib = tmp_path / "lib"
    toml = lib / "scenario.toml"
    cli = tmp_path / "cli"
    code = main(["run", str(toml), "--plant", "mujoco", "--out", str(cli), "--figures", "none"])
    assert code in (0, 3)
    names = {p.name for p in lib.iterdir() if not p.name.startswith(".")}
    assert names == {p.name for p in cli.iterdir() if not p.name.startswith(".")}
    assert {"summary.json", "scenario.toml", "trajectory.npz", "twin.npz", "paper.mcap",
            "paper.rrd"} <= names  # fmt: skip
    a = json.loads((lib / "summary.json").read_text())
    b = json.loads((cli / "summary.json").read_text())
    assert _without_timings(a) == _without_timings(b)
    assert "nip_force_n = 3.0" in toml.read_text()


def test_bad_input_is_refused_before_anything_runs(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"contact\.nip_force_m"):
        twin.run("paper", overrides={"contact.nip_force_m": 3.0})
    with pytest.raises(ConfigError, match="plant must be one of"):
        twin.run("paper", plant="gazebo")
    with pytest.raises(ConfigError, match=r"controller\.k"):
        twin.run("paper", overrides={"controller.k": [1.0]}, out=tmp_path / "x")
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_the_two_controller_example_runs_as_written(tmp_path: Path) -> None:
    """docs/examples/two_controllers.py, as a user runs it: both controllers on the twin, the
    paper's failing and creep-robust meeting every requirement, and its figure."""
    figure = tmp_path / "two.png"
    done = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "examples" / "two_controllers.py"), str(figure)],
        capture_output=True, text=True, check=False, cwd=tmp_path, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "creep-robust: x" in done.stdout and "meets every requirement" in done.stdout
    assert "paper: x" in done.stdout and "fails registers laterally" in done.stdout
    assert figure.stat().st_size > 10_000
