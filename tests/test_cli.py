"""`twin run` end to end: outputs, summary schema, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from twin.cli import main
from twin.config import with_overrides


def test_run_paper_writes_everything(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    junit = tmp_path / "report" / "junit.xml"
    out = ["--out", str(tmp_path), "--junit", str(junit), "--figures", "paper"]
    assert main(["run", "paper", "--plant", "analytic", *out]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / "summary.json").read_text())
    # The shipped scenario states the paper's targets and the twin's two (a settled buckle,
    # no sliding); the paper's controller meets all six on the analytic plant: a JUnit suite
    # of six passing cases and the run's validity (docs/ci.md).
    assert [(r["name"], r["passed"]) for r in summary["requirements"]] == [
        ("registers laterally", True), ("registers in skew", True),
        ("holds the buckle", True), ("never stretched", True),
        ("the buckle has settled", True), ("the nips do not slide", True),
    ]  # fmt: skip
    assert printed.count("    pass  ") == 7 and "FAIL" not in printed
    import xml.etree.ElementTree as ET

    (suite,) = ET.parse(junit).getroot()
    assert suite.get("tests") == "7" and suite.get("failures") == "0"
    assert suite[-1].get("name") == "the run completed and is valid"
    # Inside --out, the report is one of the run's files: published with them.
    marker = json.loads((tmp_path / ".nipstwin.json").read_text())
    assert "report/junit.xml" in marker["files"]
    # The terminal shows the summary's own peak, in um to the printed precision.
    peak_line = next(line for line in printed.splitlines() if "peak buckle" in line)
    assert f"{summary['buckle']['peak_m'] * 1e6:.4g} um" in peak_line
    assert summary["scenario"] == "paper" and summary["plant"] == "analytic"
    assert summary["duration_s"] == pytest.approx(0.4)
    assert set(summary["buckle"]) == {"peak_m", "peak_time_s", "min_m", "final_m", "stretched"}
    assert set(summary["settling_time_s"]) == {"x", "y", "phi", "delta"}
    assert set(summary["final_error"]) == {"x_m", "y_m", "phi_rad", "delta_m"}
    assert len(summary["steer_peak_rad"]) == 2
    assert set(summary["wheel_speed_rad_s"]) == {"min", "max"}
    assert summary["valid"] is True and summary["warnings"] == []
    assert summary["wall_time_s"] > 0
    assert summary["buckle"]["peak_m"] < 6e-6 and summary["buckle"]["stretched"] is False
    from twin.records.trajectory import Trajectory

    back = Trajectory.load_npz(tmp_path / "trajectory.npz")  # the record reads back whole
    # Sampled every control period (2e-4 s) over 0.4 s: 2001 samples, signals included.
    assert back.p.shape == (2001, 8) and back.reference_rate.shape == (2001, 4)
    assert back.signals["steer_rate_filtered"].shape == (2001, 2)
    with np.load(tmp_path / "trajectory.npz") as data:
        for key in ("time_s", "p", "pdot", "eta", "u", "reference", "signal.v"):
            assert key in data
        assert data["p"].shape == (2001, 8)
    for k in range(5, 9):
        png = tmp_path / f"fig{k}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "no-such-scenario", "--out", str(tmp_path)]) == 2
    assert "unknown scenario 'no-such-scenario'" in capsys.readouterr().err
    assert not (tmp_path / "summary.json").exists()


@pytest.mark.slow
def test_failed_run_exits_1_and_keeps_its_summary(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "ahead.toml"
    path.write_text(with_overrides(paper_text, {"initial.y_m": 0.300}))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 1
    assert "run failed" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["valid"] is False
    assert "wheel 2" in summary["error"] and summary["duration_s"] < 0.4


@pytest.mark.slow
def test_console_script_runs(tmp_path: Path) -> None:
    """The installed entry point, in a fresh process (as a user or CI calls it)."""
    done = subprocess.run(
        [sys.executable, "-m", "twin.cli", "run", "paper-x10", "--out", str(tmp_path)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["scenario"] == "paper-x10"


def test_the_replay_is_made_by_the_writer_and_figures_only_when_asked(tmp_path: Path) -> None:
    """`twin run` without --figures draws none, and its process never imports Rerun: the
    recording's writer process makes the .rrd from the blocks it wrote, equal (`rerun rrd
    compare`) to the replay of the MCAP file made afterwards; --figures paper draws Figs 5-8."""
    code = ("import sys; from twin.cli import main; code = main(sys.argv[1:]); "
            "print('rerun imported:', 'rerun' in sys.modules); sys.exit(code)")  # fmt: skip
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-c", code, "run", "paper", "--plant", "mujoco", "--quiet",
         "--out", str(out)], capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 3, done.stderr  # the paper's law on the typical roller
    assert "rerun imported: False" in done.stdout
    assert not list(out.glob("*.png")) and not list(out.glob("*.partial"))
    rerun = Path(sys.executable).with_name("rerun")
    again = tmp_path / "again.rrd"
    assert main(["replay", str(out / "paper.mcap"), "--save", str(again)]) == 0
    same = subprocess.run([str(rerun), "rrd", "compare", str(out / "paper.rrd"), str(again)],
                          capture_output=True, text=True, check=False)  # fmt: skip
    assert same.returncode == 0, same.stdout + same.stderr
    assert main(["run", "paper", "--out", str(tmp_path / "figs"), "--figures", "paper"]) == 0
    assert {p.name for p in (tmp_path / "figs").glob("*.png")} == {
        "fig5.png", "fig6.png", "fig7.png", "fig8.png"}  # fmt: skip


def test_the_command_ends_without_the_teardown_once_its_outputs_are_out(
    tmp_path: Path,
) -> None:
    """`python -m twin.cli` (what the installed `twin` calls) skips the interpreter's
    teardown after `main` returns (0.40-0.45 s a command, measured): everything it wrote is
    whole, the printed lines all arrived through the pipe, and the exit code is main's."""
    done = subprocess.run(
        [sys.executable, "-m", "twin.cli", "run", "paper", "--plant", "analytic", "--figures",
         "none", "--out", str(tmp_path)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "outputs in" in done.stdout and "requirements" in done.stdout
    assert json.loads((tmp_path / "summary.json").read_text())["completed"] is True
    assert not list(tmp_path.glob("*.partial")) and (tmp_path / "paper.rrd").stat().st_size > 0
    info = subprocess.run([sys.executable, "-m", "twin.cli", "info", str(tmp_path / "paper.mcap")],
                          capture_output=True, text=True, check=False)  # fmt: skip
    assert info.returncode == 0 and "2001 messages" in info.stdout, info.stdout + info.stderr
    assert "incomplete" not in info.stdout + info.stderr


def test_the_run_path_loads_no_scipy_linalg() -> None:
    """numba's BLAS probe (`import scipy.linalg.cython_blas`, 0.24 s where scipy is
    installed) is kept off the run path: a run in a fresh process loads no `scipy.linalg`,
    numba records no BLAS (no kernel calls one), and a later `import scipy.linalg` works."""
    code = ("import sys, twin; twin.run('paper', plant='analytic'); "
            "import numba.np.arraymath as m; print('scipy.linalg' in sys.modules, m._HAVE_BLAS); "
            "import importlib.util as u; print(u.find_spec('scipy') is None or "
            "bool(__import__('scipy.linalg').linalg.__name__))")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "False", "True"], done.stdout


@pytest.mark.parametrize(("ray", "children", "exits"), [
    (False, False, "os._exit"), (True, False, "sys.exit"), (False, True, "sys.exit"),
])  # fmt: skip
def test_the_command_keeps_the_teardown_where_something_may_need_it(
    monkeypatch: pytest.MonkeyPatch, ray: bool, children: bool, exits: str
) -> None:
    """A Ray session or live multiprocessing children get the interpreter's normal exit."""
    import multiprocessing
    import os

    import twin.cli

    calls: list[tuple[str, int]] = []
    monkeypatch.setattr(twin.cli, "main", lambda: 3)
    monkeypatch.setattr(os, "_exit", lambda code: calls.append(("os._exit", code)))
    monkeypatch.setattr(sys, "exit", lambda code: calls.append(("sys.exit", code)))
    monkeypatch.setattr(multiprocessing, "active_children", lambda: ["worker"] if children else [])
    if ray:
        monkeypatch.setitem(sys.modules, "ray", object())
    else:
        monkeypatch.delitem(sys.modules, "ray", raising=False)
    twin.cli.console()
    assert calls == [(exits, 3)]


@pytest.mark.slow
def test_run_mujoco_writes_twin_outputs(tmp_path: Path) -> None:
    # Exit 3: on the typical roller the paper's law loses the buckle (the sheet pulled taut,
    # past the strips' -10 nm floor) and a nip slides
    # (docs/ci.md; creep-robust holds it: test_twin).
    assert main(["run", "paper", "--plant", "mujoco", "--out", str(tmp_path),
                 "--figures", "all"]) == 3  # fmt: skip
    summary = json.loads((tmp_path / "summary.json").read_text())
    verdicts = {r["name"]: r["passed"] for r in summary["requirements"]}
    assert verdicts == {"registers laterally": False, "registers in skew": True,
                        "holds the buckle": False, "never stretched": False,
                        "the buckle has settled": True, "the nips do not slide": False}  # fmt: skip
    assert summary["plant"] == "mujoco" and summary["buckle_convention"] == "material"
    assert set(summary["slip"]) == {"nip1", "nip2"}
    for nip in summary["slip"].values():
        assert {"max_speed_m_s", "rms_speed_m_s", "max_ratio", "sliding_fraction"} <= set(nip)
    assert set(summary["model_divergence"]) == {"x_m", "y_m", "phi_rad", "delta_m"}
    # The real-time factor is what it says: simulated time over the loop's wall time.
    assert summary["real_time_factor"] == pytest.approx(
        summary["duration_s"] / summary["wall_time_s"], rel=0.05
    )
    for name in ("slip.png", "buckle.png", "fig8.png", "twin.npz"):
        assert (tmp_path / name).stat().st_size > 1000


@pytest.mark.slow
def test_shell_sheet_runs_from_the_cli(tmp_path: Path, paper_text_free: str) -> None:
    """--sheet shell swaps the sheet model (a short run: the shell is ~25x slower)."""
    path = tmp_path / "short.toml"
    short = {"duration_s": 0.004, "contact.creep": "solver", "simulation.integrator": "discrete"}
    path.write_text(with_overrides(paper_text_free, short))
    out = tmp_path / "out"
    args = ["run", str(path), "--plant", "mujoco", "--sheet", "shell", "--out", str(out)]
    # The shell's flat start reads a quarter micrometre of stretch in its first 4 ms: the run
    # completes and is judged invalid for it (exit 3), as any run that stretches the sheet.
    assert main(args) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sheet"] == "shell" and summary["completed"]
    assert summary["buckle"]["stretched"] and not summary["valid"]


def test_model_export(tmp_path: Path) -> None:
    import mujoco

    path = tmp_path / "paper.xml"
    assert main(["model", "export", "paper", str(path)]) == 0
    from twin.config import load_scenario
    from twin.plants.mujoco.mjcf import compile_model

    exported, built = mujoco.MjModel.from_xml_path(str(path)), compile_model(load_scenario("paper"))
    # Option by option, size by size, actuator by actuator ...
    for name in ("nq", "nv", "nu", "nbody", "ngeom", "njnt", "nsensor", "neq"):
        assert getattr(exported, name) == getattr(built, name), name
    for name in ("timestep", "impratio", "integrator", "cone", "solver", "iterations",
                 "tolerance", "noslip_iterations"):  # fmt: skip
        assert getattr(exported.opt, name) == getattr(built.opt, name), name
    np.testing.assert_allclose(exported.opt.gravity, built.opt.gravity)
    np.testing.assert_allclose(exported.actuator_gainprm, built.actuator_gainprm, rtol=1e-9)
    np.testing.assert_allclose(exported.actuator_biasprm, built.actuator_biasprm, rtol=1e-9)
    np.testing.assert_allclose(exported.geom_friction, built.geom_friction, rtol=1e-9)
    # ... and 100 steps from the same state with the same controls land in the same place, to
    # the precision of the text: MJCF prints numbers to 6 significant digits, which moves
    # the generated strips by up to 0.44 um at the start (measured; qpos0 differs by as much)
    # and, through the arched strips' poses and armatures, up to 2.4 um and 0.016 rad/s (a strip
    # hinge's rate) after the 100 steps of random torques.
    np.testing.assert_allclose(exported.qpos0, built.qpos0, rtol=0, atol=5e-7)
    datas = [mujoco.MjData(m) for m in (exported, built)]
    rng = np.random.default_rng(3)
    ctrl = rng.uniform(-0.1, 0.1, built.nu)
    for m, d in zip((exported, built), datas, strict=True):
        d.ctrl[:] = ctrl
        for _ in range(100):
            mujoco.mj_step(m, d)
    np.testing.assert_allclose(datas[0].qpos, datas[1].qpos, rtol=0, atol=5e-6)
    np.testing.assert_allclose(datas[0].qvel, datas[1].qvel, rtol=0, atol=0.05)
    # Reset to its keyframe "home", the exported model feeds the sheet at about V = 0.5 m/s.
    d = mujoco.MjData(exported)
    mujoco.mj_resetDataKeyframe(exported, d, exported.key("home").id)
    mujoco.mj_forward(exported, d)
    from twin.plants.mujoco.names import SHEET_ROOT

    sheet = exported.body(SHEET_ROOT).id
    y0 = float(d.xpos[sheet, 1])
    steps = round(0.02 / exported.opt.timestep)  # 20 ms
    for _ in range(steps):
        mujoco.mj_step(exported, d)
    assert float(d.xpos[sheet, 1]) - y0 == pytest.approx(0.5 * 0.02, rel=0.05)
