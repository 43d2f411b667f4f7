"""Nothing lost, nothing mixed, no traceback: output directories, what a crash leaves, bounded
work and the run's verdict, each case run through the command a user types (issue: "safe
outputs"). In-process `main([...])` where a real process adds nothing; real processes for
locks, signals and kills."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from twin.cli import main
from twin.config import with_overrides
from twin.outputs.outdir import LOCK, MARKER, read_journal


def cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Exit code and stderr of `twin ARGS` in this process; a traceback reaching the user,
    or an exception (SystemExit, KeyboardInterrupt) leaving `main`, fails the test."""
    try:
        code = main(args)
    except BaseException as exc:
        pytest.fail(f"twin {' '.join(args)} raised {type(exc).__name__}: {exc}")
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return code, err


def _outputs(path: Path) -> set[str]:
    return {p.name for p in path.iterdir() if p.name not in (MARKER, LOCK)}


def _short(tmp_path: Path, paper_text: str, name: str = "paper", duration: str = "0.02") -> Path:
    """The paper scenario, cut short, without its requirements (a short run misses them)."""
    path = tmp_path / f"{name}.toml"
    path.write_text(with_overrides(paper_text, {"requirements": [], "name": name,
                                                "duration_s": float(duration)}))  # fmt: skip
    return path


# ------------------------------------------------------------------- output directories
@pytest.mark.slow
def test_a_rerun_of_another_scenario_replaces_the_directory_whole(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Run A then B into one directory: B's files only, none of A's left beside them."""
    out = tmp_path / "out"
    a, b = _short(tmp_path, paper_text, "first"), _short(tmp_path, paper_text, "second")
    assert cli(["run", str(a), "--out", str(out)], capsys)[0] == 0
    assert {"first.mcap", "first.rrd", "summary.json"} <= _outputs(out)
    assert cli(["run", str(b), "--out", str(out), "--figures", "paper"], capsys)[0] == 0
    names = _outputs(out)
    assert not any(n.startswith("first") for n in names), names
    assert {"second.mcap", "second.rrd", "summary.json", "trajectory.npz", "fig8.png"} <= names
    assert json.loads((out / "summary.json").read_text())["scenario"] == "second"
    assert not [n for n in os.listdir(out) if n.startswith(".staging")]


def test_a_foreign_directory_is_refused_unless_forced(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    scenario = str(_short(tmp_path, paper_text))
    code, err = cli(["run", scenario, "--out", str(out)], capsys)
    assert code == 2 and "is not empty and not made by the twin" in err and "--force" in err
    assert (out / "thesis.tex").read_text() == "precious"
    assert cli(["run", scenario, "--out", str(out), "--force"], capsys)[0] == 0
    assert not (out / "thesis.tex").exists() and (out / "paper.mcap").is_file()


def test_force_never_clears_the_working_directory(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    (tmp_path / "keep.txt").write_text("x")
    monkeypatch.chdir(tmp_path)
    code, err = cli(["run", str(_short(tmp_path, paper_text)), "--out", ".", "--force"], capsys)
    assert code == 2 and "will not clear" in err and (tmp_path / "keep.txt").exists()


@pytest.mark.parametrize("command", ["run", "sweep", "study"])
def test_an_out_that_is_a_file_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    target = tmp_path / "file"
    target.write_text("not a directory")
    args = {"run": ["run", "paper"], "sweep": ["sweep", "envelope"],
            "study": ["study", "noslip", "--quick"]}[command]  # fmt: skip
    code, err = cli([*args, "--out", str(target)], capsys)
    assert code == 2 and f"--out {str(target)!r} is a file" in err


def test_a_second_process_into_the_same_directory_fails_at_once(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """A real process holds the directory's lock: the second run names its pid and leaves
    the directory alone."""
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from twin.outputs.outdir import OutputDir\n"
         f"with OutputDir({str(out)!r}, 'run'):\n    print('held', flush=True); time.sleep(30)"],
        stdout=subprocess.PIPE,
    )  # fmt: skip
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == b"held"
        code, err = cli(["run", str(_short(tmp_path, paper_text)), "--out", str(out)], capsys)
        assert code == 2 and f"in use by another twin process (pid {holder.pid}" in err
    finally:
        holder.kill()
        holder.wait()
        if holder.stdout is not None:
            holder.stdout.close()
    assert cli(["run", str(_short(tmp_path, paper_text)), "--out", str(out)], capsys)[0] == 0


def test_a_scenario_name_is_a_file_name_never_a_path(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "escape.toml"
    path.write_text(with_overrides(paper_text, {"name": "../../escape"}))
    code, err = cli(["run", str(path), "--out", str(tmp_path / "a" / "b")], capsys)
    assert code == 2 and "name must be a file name" in err
    assert not list(tmp_path.rglob("escape.mcap*"))


def test_a_sweep_resumes_only_its_own_spec(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL_SWEEP)
    out = tmp_path / "sweep"
    assert cli(["sweep", str(spec), "--out", str(out), "--workers", "1"], capsys)[0] == 0
    before = (out / "results.parquet").read_bytes()
    other = tmp_path / "other.toml"
    other.write_text(SMALL_SWEEP.replace("grid = [-0.01, 0.01]", "grid = [-0.02, 0.02]"))
    code, err = cli(["sweep", str(other), "--out", str(out), "--workers", "1"], capsys)
    assert code == 2 and "made by `twin sweep`" in err
    assert (out / "results.parquet").read_bytes() == before


def test_a_torn_journal_line_is_cut_and_the_sweep_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A process killed while writing its journal leaves half a line: the next sweep cuts
    it, reruns that one run, and every row of the table is there."""
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL_SWEEP)
    out = tmp_path / "sweep"
    assert cli(["sweep", str(spec), "--out", str(out), "--workers", "1"], capsys)[0] == 0
    journal = out / "runs.jsonl"
    lines = journal.read_bytes().splitlines(keepends=True)
    journal.write_bytes(b"".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])
    assert len(read_journal(journal)) == len(lines) - 1
    assert journal.read_bytes().endswith(b"\n")  # cut back to the last whole line
    assert cli(["sweep", str(spec), "--out", str(out), "--workers", "1"], capsys)[0] == 0
    assert len(read_journal(journal)) == len(lines)


SMALL_SWEEP = """
name = "small"
base = "paper"
[[vary]]
key = "initial.x_m"
grid = [-0.01, 0.01]
[[requirements]]
name = "never stretched"
metric = "buckle.stretched"
equals = false
"""


# ----------------------------------------------------------- bad input, not tracebacks
@pytest.mark.parametrize(
    ("old", "new", "where", "what"),
    [
        ('key = "initial.x_m"', 'key = "initial.xm"', "vary[0].grid[0]", "unknown key initial.xm"),
        ("grid = [-0.01, 0.01]", "grid = [0.0, nan]", "vary[0].grid[1]",
         "initial.x_m must be finite, got nan"),
        ('key = "initial.x_m"\ngrid = [-0.01, 0.01]', 'key = "initial.phi_deg"\ngrid = [95.0]',
         "vary[0].grid[0]", "initial.phi_deg must be a number < 90.0, got 95.0"),
        ('key = "initial.x_m"\ngrid = [-0.01, 0.01]',
         'key = "mechanism.wheel_radius_m"\ndistribution = "uniform"\nlow = -0.01\nhigh = 0.02',
         "vary[0]", "mechanism.wheel_radius_m must be a number > 0.0, got -0.01"),
    ],
)  # fmt: skip
def test_sweep_specs_are_refused_up_front(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, where: str, what: str
) -> None:
    """A typo in a varied key, a NaN or out-of-range grid entry, a distribution whose range
    leaves the key's: exit 2 naming the entry, before any run."""
    spec = tmp_path / "bad.toml"
    spec.write_text(SMALL_SWEEP.replace(old, new))
    code, err = cli(["sweep", str(spec), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and where in err and what in err, err
    assert not (tmp_path / "o").exists()


def test_draws_outside_a_keys_range_are_redrawn_and_counted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A normal draw of the wheel radius around 1 mm with a 2 mm spread makes negative radii:
    they are redrawn (the stated policy) and counted in the report, which is written."""
    spec = tmp_path / "radii.toml"
    spec.write_text(
        'name = "radii"\nbase = "paper"\nseed = 1\nsamples = 6\n[[vary]]\n'
        'key = "mechanism.wheel_radius_m"\ndistribution = "normal"\nmean = 0.001\nstd = 0.002\n'
    )
    out = tmp_path / "o"
    assert cli(["sweep", str(spec), "--out", str(out), "--workers", "1"], capsys)[0] == 0
    report = (out / "report.md").read_text()
    assert "redrawn (the policy): `mechanism.wheel_radius_m`" in report
    assert (out / "histograms.png").stat().st_size > 1000


def test_file_system_and_encoding_errors_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    code, err = cli(["model", "export", "paper", str(blocker / "sub" / "m.xml")], capsys)
    assert code == 2 and "cannot write" in err and str(blocker) in err and "Not a directory" in err
    latin = tmp_path / "latin.toml"
    latin.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    code, err = cli(["run", str(latin), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "is not UTF-8 text" in err
    code, err = cli(["run", "paper", "--out", str(blocker / "out")], capsys)
    assert code == 2 and "cannot be created" in err


@pytest.mark.parametrize(
    ("change", "flag"),
    [("duration_s = 0.4 => duration_s = 1e9", "--budget-gib"),
     ("[controller] => [analytic]\nstep_s = 1e-9\n[controller]", "--max-steps")],
)  # fmt: skip
def test_unbounded_runs_are_refused_before_they_start(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str], change: str, flag: str
) -> None:
    old, new = change.split(" => ")
    path = tmp_path / "big.toml"
    path.write_text(paper_text.replace(old, new, 1))
    out = tmp_path / "o"
    code, err = cli(["run", str(path), "--out", str(out)], capsys)
    assert code == 2 and flag in err and "integration steps" in err, err
    assert not out.exists()


def test_a_sweep_of_a_billion_runs_is_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "huge.toml"
    spec.write_text(
        'name = "huge"\nbase = "paper"\nsamples = 1000000000\n[[vary]]\n'
        'key = "initial.x_m"\ndistribution = "uniform"\nlow = -0.01\nhigh = 0.01\n'
    )
    start = time.perf_counter()
    code, err = cli(["sweep", str(spec), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "1,000,000,000 runs" in err and "--max-runs" in err
    assert time.perf_counter() - start < 10.0  # refused from the spec, no plan built


def test_workers_beyond_the_cores_are_capped_with_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL_SWEEP.replace("grid = [-0.01, 0.01]", "grid = [0.0]"))
    code, err = cli(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "100"], capsys)
    assert code == 0 and f"capped at this machine's {os.cpu_count()} cores" in err


# ------------------------------------------------------------------------ the verdict
def test_a_stretched_sheet_is_not_valid(tmp_path: Path, paper_text: str) -> None:
    from twin.config import parse_scenario
    from twin.engine.loop import run_analytic
    from twin.outputs.report import ignored_keys, run_summary

    scenario = parse_scenario(with_overrides(paper_text, {"reference.delta_m": -1e-6}))
    summary = run_summary(run_analytic(scenario))
    assert summary.buckle.stretched and not summary.valid
    assert any("stretched" in w for w in summary.warnings)
    paper = parse_scenario(paper_text)
    assert ignored_keys(paper, "analytic") == []
    assert ignored_keys(paper, "mujoco") == []  # the paper's zero start: the analytic plant's
    started = parse_scenario(with_overrides(paper_text, {"initial.delta_m": 2e-6}))
    assert "initial.delta_m = 2e-06 m is not used by the mujoco plant" in ignored_keys(
        started, "mujoco")[0]  # fmt: skip
    assert ignored_keys(started, "analytic") == []


# ------------------------------------------------------------ what a crash leaves behind
@pytest.fixture(scope="module")
def short_recording(tmp_path_factory: pytest.TempPathFactory, paper_text_free: str) -> bytes:
    out = tmp_path_factory.mktemp("rec")
    path = out / "short.toml"
    path.write_text(with_overrides(paper_text_free, {"duration_s": 0.05}))
    assert main(["run", str(path), "--out", str(out / "run"), "--figures", "none"]) == 0
    return (out / "run" / "paper.mcap").read_bytes()


def _info_and_replay(path: Path, capsys: pytest.CaptureFixture[str],
                     into: Path | None = None) -> tuple[int, int]:  # fmt: skip
    """`twin info` and `twin replay --save` of a recording, the replay beside it or `into` a
    folder of its own (a killed run's staging may hold that run's own `.rrd.partial`)."""
    info, _ = cli(["info", str(path)], capsys)
    if into is not None:
        into.mkdir(exist_ok=True)
    rrd = path.with_suffix(".rrd") if into is None else into / (path.name + ".rrd")
    replay, _ = cli(["replay", str(path), "--save", str(rrd)], capsys)
    assert replay in (0, 2) and info in (0, 2)
    assert (replay == 0) == rrd.is_file(), (replay, path)
    assert not rrd.with_name(rrd.name + ".partial").exists()  # never a partial output
    return info, replay


def _cuts(size: int, n: int, seed: int) -> list[int]:
    rng = np.random.default_rng(seed)
    return sorted({0, 8, 40, size - 1, *rng.integers(9, size - 1, n).tolist()})


def test_info_and_replay_survive_a_cut_file(
    tmp_path: Path, short_recording: bytes, capsys: pytest.CaptureFixture[str]
) -> None:
    """Cut at a few offsets (the slow test cuts at many): exit 0 with what is readable, 2
    when nothing is, never a traceback, never a partial .rrd."""
    data = short_recording
    results = []
    for cut in _cuts(len(data), 4, seed=1):
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        results.append((cut, *_info_and_replay(path, capsys)))
    assert results[0][1:] == (2, 2)  # an empty file: nothing readable
    assert any(r[1:] == (0, 0) for r in results), results


@pytest.mark.slow
def test_info_and_replay_survive_cuts_and_flipped_bytes_anywhere(
    tmp_path: Path, short_recording: bytes, capsys: pytest.CaptureFixture[str]
) -> None:
    data = short_recording
    rng = np.random.default_rng(7)
    for cut in _cuts(len(data), 30, seed=2):
        path = tmp_path / "cut.mcap"
        path.write_bytes(data[:cut])
        _info_and_replay(path, capsys)
    for i in range(24):
        corrupt = bytearray(data)
        for at in rng.integers(0, len(data), 20 if i % 2 else 50):
            corrupt[at] ^= 0xFF
        path = tmp_path / f"flip{i}.mcap"
        path.write_bytes(bytes(corrupt))
        _info_and_replay(path, capsys)


def _kill_at(proc: subprocess.Popen[bytes], ready: Callable[[], bool], after_s: float) -> None:
    """SIGKILL `proc` `after_s` seconds after `ready()` first holds; fails if the run ends
    before that (the kill would then test a finished run, not a killed one)."""
    deadline = time.monotonic() + 120.0
    while not ready():
        assert proc.poll() is None, "the run ended before the point it was to be killed at"
        assert time.monotonic() < deadline, "the run never reached the point"
        time.sleep(0.005)
    time.sleep(after_s)
    assert proc.poll() is None, "the run ended before the point it was to be killed at"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)


@pytest.mark.slow
def test_runs_killed_at_random_points_leave_files_every_command_reads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Real twin runs killed (SIGKILL) at seeded random times in each of the run's phases:
    while it starts (imports, the model), in the loop (the recording open: it stays `.partial`,
    its writer closing it) and while the outputs are made (the recording closed, figures
    drawn). The directory keeps no partial output, the staging folder holds the recording so
    far, and `twin info` and `twin replay` read it (exit 0) or say that nothing is readable
    (exit 2). The points are anchored to the files the run writes, not to times from its start:
    the command's length moves with the machine (a kill at 6 s once came after the end)."""
    rng = np.random.default_rng(11)
    for k, phase in enumerate(["starting", "loop", "outputs"]):
        out = tmp_path / f"run{k}"
        proc = subprocess.Popen(
            [sys.executable, "-m", "twin.cli", "run", "paper", "--plant", "mujoco",
             "--out", str(out), "--figures", "all"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        staging = out / f".staging-{proc.pid}"
        partial, closed = staging / "paper.mcap.partial", staging / "paper.mcap"
        if phase == "starting":
            _kill_at(proc, lambda: True, float(rng.uniform(0.1, 0.6)))
        elif phase == "loop":
            _kill_at(proc, partial.exists, float(rng.uniform(0.1, 0.3)))
            assert partial.is_file() and not closed.exists()  # killed in the loop
        else:
            _kill_at(proc, closed.exists, float(rng.uniform(0.0, 0.5)))
            assert closed.is_file() and not partial.exists()
        assert not (out / "paper.mcap").exists()
        left = staging.is_dir()  # not yet, when the kill came while the model was building
        recordings = [p for p in (partial, closed) if p.exists()]
        if recordings:
            _info_and_replay(recordings[0], capsys, into=tmp_path / f"replays{k}")
        code, err = cli(["run", "paper", "--out", str(out)], capsys)
        assert code == 0 and ("was killed" in err) == left  # named, and kept
        assert staging.is_dir() == left and (out / "paper.mcap").is_file()


def test_spawn_finds_the_viewer_the_package_installed() -> None:
    """`--spawn` starts the viewer installed beside this interpreter (a virtual environment's
    bin/ need not be on PATH): it is there, and it is Rerun's, at the SDK's version."""
    import rerun

    from twin.outputs.rerun_view import viewer_executable

    viewer = viewer_executable()
    assert viewer is not None and Path(viewer).parent == Path(sys.executable).parent
    env = {k: v for k, v in os.environ.items() if k != "PATH"}  # found without PATH
    done = subprocess.run([viewer, "--version"], capture_output=True, text=True, env=env,
                          timeout=60, check=False)  # fmt: skip
    assert done.returncode == 0 and rerun.__version__ in done.stdout, done


@pytest.mark.slow
@pytest.mark.parametrize("command", ["sweep", "study"])
def test_ctrl_c_of_a_sweep_or_study_is_exit_130_and_resumable(tmp_path: Path, command: str) -> None:
    """A real process interrupted mid-way (SIGINT to its process group, as a terminal's
    Ctrl-C): one line, exit 130, no traceback from it or its workers, the journal kept; the
    same command then resumes and finishes."""
    spec = tmp_path / "long.toml"
    # 2000 runs (~10 s on 2 workers): long enough that the interrupt lands mid-way (21 runs
    # were all journalled before it arrived once, in CI).
    spec.write_text(
        'name = "long"\nbase = "paper"\nseed = 3\nsamples = 2000\n[[vary]]\n'
        'key = "initial.x_m"\ndistribution = "uniform"\nlow = -0.01\nhigh = 0.01\n'
    )
    out = tmp_path / "out"
    args = (["sweep", str(spec)] if command == "sweep" else ["study", "noslip", "--quick",
            "--family", "open loop"]) + ["--out", str(out), "--workers", "2"]  # fmt: skip
    # As a terminal's foreground job: SIGINT at its default (a background job, as a CI runner
    # may start this test, inherits it ignored, and Python then keeps it ignored).
    proc = subprocess.Popen(
        [sys.executable, "-m", "twin.cli", *args], stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    journal = out / ("runs.jsonl" if command == "sweep" else "cases.jsonl")
    deadline = time.monotonic() + 120
    while not (journal.exists() and journal.stat().st_size > 0) and time.monotonic() < deadline:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert b"Traceback" not in err and b"interrupted" in err
    done = len(read_journal(journal))
    assert done >= 1
    assert main([*args, "--quiet"]) == 0
    assert len(read_journal(journal)) > done


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full")
def test_a_full_disk_is_one_line_with_exit_2(
    tmp_path: Path, paper_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Writes into /dev/full fail with ENOSPC, as on a full disk: the path and the cause in
    one line, no traceback (no second one from a cleanup either)."""
    code, err = cli(["model", "export", "paper", "/dev/full"], capsys)
    assert code == 2 and "/dev/full" in err and "No space left on device" in err
    # A device is no report file: refused before the run, which leaves nothing.
    scenario = str(_short(tmp_path, paper_text))
    code, err = cli(["run", scenario, "--out", str(tmp_path / "o"), "--junit", "/dev/full"],
                    capsys)  # fmt: skip
    assert code == 2 and "'/dev/full' is not a regular file" in err, err
    assert not (tmp_path / "o").exists()


def test_figures_are_drawn_by_workers_and_a_failure_names_its_group(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`twin run` draws its figures in forked workers while it builds the replay: they are
    all there when it returns, and a figure that fails stops the run's publishing with a
    message naming the figures (exit 1), not a worker's traceback."""
    from twin.config import load_scenario, parse_scenario, with_overrides
    from twin.core.errors import TwinError
    from twin.engine.loop import run_mujoco
    from twin.outputs.report import FigureDrawing

    scenario = load_scenario("paper")
    scenario = parse_scenario(with_overrides(scenario.source_text, {"duration_s": 0.01}))
    result = run_mujoco(scenario)
    drawing = FigureDrawing(result, tmp_path, "all")
    assert len(drawing._workers) == (2 if (os.cpu_count() or 1) > 1 else 0)  # in parallel
    drawing.wait()
    names = {p.name for p in tmp_path.glob("*.png")}
    assert names == {"fig5.png", "fig6.png", "fig7.png", "fig8.png", "slip.png", "buckle.png"}

    import twin.outputs.figures

    def broken(*args: object) -> None:
        raise ValueError("no ink")

    monkeypatch.setattr(twin.outputs.figures, "twin_figures", broken)  # the workers are forked
    (tmp_path / "again").mkdir()
    with pytest.raises(
        TwinError, match=r"drawing the figures failed: twin figures: ValueError: no ink$"
    ):
        FigureDrawing(result, tmp_path / "again", "all").wait()


def test_a_forked_helper_leaves_what_it_inherited_to_the_twin(tmp_path: Path) -> None:
    """`release_inherited`, the first call of every forked helper (a figure worker, the
    recording's writer): every descriptor but stdio and those kept is closed (the output
    directory's lock above all), and the inherited objects are frozen, so that the helper's
    garbage collections do not write to, and so copy, every page it shares with its parent."""
    import gc

    from twin.outputs.outdir import release_inherited

    kept = os.open(tmp_path / "kept", os.O_CREAT | os.O_RDWR)
    dropped = os.open(tmp_path / "lock", os.O_CREAT | os.O_RDWR)
    read, write = os.pipe()
    child = os.fork()
    if child == 0:  # pragma: no cover - reports through the pipe
        code = 1
        try:
            release_inherited((kept, write))
            alive = [_open(fd) for fd in (kept, dropped, write)]
            os.write(write, json.dumps([gc.get_freeze_count(), alive]).encode())
            code = 0
        finally:
            os._exit(code)
    os.close(write)
    report = b""
    while chunk := os.read(read, 4096):
        report += chunk
    _, status = os.waitpid(child, 0)
    for fd in (read, kept, dropped):
        os.close(fd)
    assert os.waitstatus_to_exitcode(status) == 0
    frozen, alive = json.loads(report)
    assert frozen > 1000 and gc.get_freeze_count() == 0  # the child's, not ours
    assert alive == [True, False, True]


def _open(fd: int) -> bool:
    try:
        os.fstat(fd)
    except OSError:
        return False
    return True
