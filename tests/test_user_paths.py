"""The paths a user takes when something is wrong, through the command a user types: a
controller that fails, hangs or exits at any point, outputs that would overwrite what a
command reads or a run owns, and CI verdicts that must never pass a failed or invalid run.

Each case checks the message (the user's own words, the controller, the time), the exit
code, and that nothing is lost: a failed run still leaves a closed recording and a summary.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from tests.test_safety import cli
from twin.cli import main
from twin.config import with_overrides
from twin.outputs.recording import read_recording

ROOT = Path(__file__).resolve().parents[1]

#: A user's controllers, each failing in its own way. `Const` holds a constant command.
CONTROLLERS = """
import math, sys, time
from controllers import Command


class Base:
    def __init__(self, model, reference, **params):
        self.params = params

    def reset(self, observation):
        pass

    def step(self, observation, period_s):
        return Command(u=[0.0] * 4)


class Raises(Base):
    def step(self, observation, period_s):
        raise RuntimeError("my estimator diverged")


class ReturnsNone(Base):
    def step(self, observation, period_s):
        return None


class ReturnsNaN(Base):
    def step(self, observation, period_s):
        return Command(u=[math.nan] * 4)


class WrongShape(Base):
    def step(self, observation, period_s):
        return Command(u=[0.0] * 3)


class ResetRaises(Base):
    def reset(self, observation):
        raise ValueError("no calibration file")


class Exits0(Base):
    def step(self, observation, period_s):
        sys.exit(0)


class Exits3(Base):
    def step(self, observation, period_s):
        sys.exit(3)


class Interrupts(Base):
    def step(self, observation, period_s):
        raise KeyboardInterrupt


class ExitsInInit(Base):
    def __init__(self, model, reference, **params):
        sys.exit("no licence")


class Hangs(Base):
    def step(self, observation, period_s):
        open(__file__ + ".hanging", "w").close()  # for the test: inside the endless step
        while True:
            time.sleep(0.05)


class Const(Base):
    def step(self, observation, period_s):
        return Command(u=list(self.params["u"]))


class GrowsASignal(Base):
    # its signal `trace` is a scalar for two steps, then a 2-vector (a logging bug)

    def reset(self, observation):
        self.calls = 0

    def step(self, observation, period_s):
        self.calls += 1
        trace = 0.0 if self.calls <= 2 else [0.0, 1.0]
        return Command(u=[0.0] * 4, signals={"trace": trace})
"""


@pytest.fixture
def user(tmp_path: Path, paper_text_free: str) -> Path:
    """A folder with the user's controller file (named controllers.py: the tool's own
    package name, which a file path must not collide with) and a 10 ms paper scenario."""
    (tmp_path / "controllers.py").write_text(CONTROLLERS)
    (tmp_path / "base.toml").write_text(with_overrides(paper_text_free, {"duration_s": 0.01}))
    return tmp_path


def scenario(user: Path, cls: str, extra: str = "", name: str = "paper") -> Path:
    """The short scenario with `[controller] kind = "<user>/controllers.py:<cls>"`."""
    controller = {"kind": f"{user / 'controllers.py'}:{cls}", **tomllib.loads(extra)}
    base = (user / "base.toml").read_text()
    text = with_overrides(base, {"controller": controller, "name": name})
    path = user / f"{cls}.toml"
    path.write_text(text)
    return path


def assert_failed_run_kept(out: Path, name: str, message: str) -> None:
    """A run that failed at t = 0: its summary says why, its recording is closed and holds
    the measured start (one sample), and its error quotes the user's words."""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and message in summary["error"], summary["error"]
    assert summary["duration_s"] == 0.0
    rec = read_recording(out / f"{name}.mcap")
    assert rec.complete and rec.summary is not None and not rec.summary.completed
    assert len(rec.messages["/sheet/state"]) == 1


# --------------------------------------------------------------- controllers that fail
@pytest.mark.parametrize(
    ("cls", "message"),
    [
        ("Raises", "step raised RuntimeError: my estimator diverged"),
        ("ReturnsNone", "step returned NoneType, not a Command"),
        ("ReturnsNaN", "u is not finite: [nan, nan, nan, nan]"),
        ("WrongShape", "u has shape (3,), not (4,)"),
        ("ResetRaises", "reset raised ValueError: no calibration file"),
        ("Exits0", "step raised SystemExit (sys.exit(0))"),
        ("Exits3", "step raised SystemExit (sys.exit(3))"),
        ("Interrupts", "step raised KeyboardInterrupt"),
    ],
)
def test_a_controller_failing_at_its_first_step_ends_the_run_with_its_own_words(
    user: Path, capsys: pytest.CaptureFixture[str], cls: str, message: str
) -> None:
    """Exit 1 (never 0 for sys.exit(0), never 3 for sys.exit(3), never 130 for its own
    KeyboardInterrupt), the controller, the time and its problem in one line; the summary and
    a closed recording of the measured start are kept."""
    out = user / "out"
    code, err = cli(["run", str(scenario(user, cls)), "--out", str(out), "--quiet"], capsys)
    kind = f"{user / 'controllers.py'}:{cls}"
    assert code == 1, err
    assert f"controller '{kind}': {message}" in err and "(at t = 0 s)" in err, err
    assert_failed_run_kept(out, "paper", message)


@pytest.mark.slow
def test_a_controller_failing_at_its_first_step_on_the_twin(
    user: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The same on the MuJoCo twin's compiled loop, which runs a user's controller itself."""
    out = user / "out"
    args = ["run", str(scenario(user, "Raises")), "--plant", "mujoco", "--out", str(out), "--quiet"]
    code, err = cli(args, capsys)
    assert code == 1 and "my estimator diverged (at t = 0 s)" in err, err
    assert_failed_run_kept(out, "paper", "my estimator diverged")
    assert (out / "twin.npz").is_file()


def test_a_controller_that_exits_while_it_is_built_is_bad_input(
    user: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = user / "out"
    code, err = cli(["run", str(scenario(user, "ExitsInInit")), "--out", str(out)], capsys)
    assert code == 2 and "SystemExit (sys.exit('no licence'))" in err, err
    assert not out.exists()
    # ... and one that exits as it is imported.
    (user / "quits.py").write_text("import sys\nsys.exit(0)\n")
    path = scenario(user, "Const")
    path.write_text(path.read_text().replace(str(user / "controllers.py"), str(user / "quits.py")))
    code, err = cli(["run", str(path), "--out", str(out)], capsys)
    assert code == 2 and "cannot be imported (SystemExit (sys.exit(0)))" in err, err
    assert not out.exists()


def test_a_controller_that_hangs_ends_at_its_step_budget(
    user: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = user / "out"
    path = scenario(user, "Hangs", "step_timeout_s = 0.3")
    start = time.monotonic()
    code, err = cli(["run", str(path), "--out", str(out), "--quiet"], capsys)
    assert time.monotonic() - start < 60
    assert code == 1
    assert "ran longer than [controller] step_timeout_s = 0.3 s" in err and "Hangs'" in err, err
    assert_failed_run_kept(out, "paper", "step_timeout_s = 0.3 s")


@pytest.mark.parametrize("value", ["0.0", "-1.0", "nan", "true", '"soon"'])
def test_a_bad_step_budget_is_named(
    user: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    code, err = cli(["run", str(scenario(user, "Const", f"step_timeout_s = {value}")),
                     "--out", str(user / "out")], capsys)  # fmt: skip
    assert code == 2 and "controller.step_timeout_s must be a positive number" in err, err


def test_a_controller_file_loads_by_path_whatever_its_name(
    user: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`kind = "path/controllers.py:Const"` is the user's file, not the tool's package of the
    same name (which goes on working: the built-ins are still importable)."""
    out = user / "out"
    path = scenario(user, "Const", "u = [0.0, 0.0, 0.0, 0.0]")
    code, err = cli(["run", str(path), "--out", str(out), "--quiet"], capsys)
    assert code == 0, err
    import controllers.paper  # noqa: F401  (the tool's package, untouched)

    missing = user / "gone.toml"
    missing.write_text(path.read_text().replace("controllers.py:", "nothere.py:"))
    code, err = cli(["run", str(missing), "--out", str(user / "o2")], capsys)
    assert code == 2 and "nothere.py' is not a file" in err, err


@pytest.mark.slow
def test_ctrl_c_stops_a_controller_that_never_returns(user: Path) -> None:
    """A real process: SIGINT while the controller loops forever ends the run at once (not
    at the step budget of 60 s), exit 1, with the summary and a closed recording."""
    out = user / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "twin.cli", "run", str(scenario(user, "Hangs")), "--out", str(out),
         "--quiet"],
        stderr=subprocess.PIPE, text=True, cwd=user,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    deadline, entered = time.monotonic() + 120, user / "controllers.py.hanging"
    while not entered.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - sent < 20
    assert proc.returncode == 1, err
    assert "stopped by signal 2 inside the step of controller" in err, err
    assert_failed_run_kept(out, "paper", "stopped by signal 2")


# ------------------------------------------------------------------------ CI verdicts
def test_an_invalid_run_without_requirements_fails_ci(
    user: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A run that stretches the sheet has no requirement to fail, and still exits 3 with the
    reason; its JUnit report holds the validity case, failed."""
    out, junit = user / "out", user / "out" / "junit.xml"
    path = scenario(user, "Const", "u = [0.0, 0.0, 0.0, -500.0]")
    code, err = cli(["run", str(path), "--out", str(out), "--junit", str(junit)], capsys)
    assert code == 3 and "the run is not valid: the sheet was stretched" in err, err
    (suite,) = ET.parse(junit).getroot()
    assert suite.get("tests") == "1" and suite.get("failures") == "1"
    # The same verdict when the finished run is judged again.
    code, err = cli(["check", str(out)], capsys)
    assert code == 3 and "the run is not valid" in err


def test_an_empty_requirements_file_is_refused(
    user: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = user / "out"
    assert cli(["run", str(scenario(user, "Const", "u = [0.0, 0.0, 0.0, 0.0]")),
                "--out", str(out), "--quiet"], capsys)[0] == 0  # fmt: skip
    (user / "empty.toml").write_text("# nothing\n")
    code, err = cli(["check", str(out), "--require", str(user / "empty.toml")], capsys)
    assert code == 2 and "holds no [[requirements]] table" in err, err


def test_a_sweep_says_when_its_runs_failed(user: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Runs that failed make the sweep exit 1 (its table and report still written);
    `--fail-on never` exits 0; a base `twin run` would refuse is refused before any run."""
    spec = user / "sweep.toml"
    spec.write_text(
        f'name = "s"\nbase = "{scenario(user, "Raises")}"\nplant = "analytic"\n'
        '[[vary]]\nkey = "initial.phi_deg"\ngrid = [0.0, 5.0]\n'
        '[[requirements]]\nname = "never stretched"\nmetric = "buckle.stretched"\nequals = false\n'
    )
    code, err = cli(["sweep", str(spec), "--out", str(user / "s1"), "--workers", "1",
                     "--quiet"], capsys)  # fmt: skip
    assert code == 1 and "2 of 2 runs failed" in err, err
    assert (user / "s1" / "results.parquet").is_file()
    assert cli(["sweep", str(spec), "--out", str(user / "s2"), "--workers", "1", "--quiet",
                "--fail-on", "never"], capsys)[0] == 0  # fmt: skip
    spec.write_text(spec.read_text().replace("Raises.toml", "ExitsInInit.toml"))
    scenario(user, "ExitsInInit")
    code, err = cli(["sweep", str(spec), "--out", str(user / "s3")], capsys)
    assert code == 2 and "base" in err and "no licence" in err, err
    assert not (user / "s3").exists()


# --------------------------------------------------------------------- protected outputs
@pytest.fixture
def finished(user: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    out = user / "run"
    path = scenario(user, "Const", "u = [0.0, 0.0, 0.0, 0.0]")
    assert cli(["run", str(path), "--out", str(out), "--quiet", "--figures", "none"],
               capsys)[0] == 0  # fmt: skip
    return out


def test_no_command_overwrites_what_it_reads_or_what_a_run_owns(
    user: Path, finished: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mcap, summary = finished / "paper.mcap", finished / "summary.json"
    before = {p.name: p.read_bytes() for p in (mcap, summary)}
    other = user / "other"
    cases = [
        (["replay", str(mcap), "--save", str(mcap)], "is the file this command reads"),
        (["replay", str(mcap), "--save", str(finished / "again.rrd")], "outputs of another"),
        (["check", str(finished), "--junit", str(summary)], "is the file this command reads"),
        (["compare", str(finished), str(finished), "--figure", str(summary)],
         "is the file this command reads"),
        (["run", "paper", "--out", str(other), "--junit", str(summary)], "outputs of another"),
        (["run", "paper", "--out", str(other), "--junit", str(other / "summary.json")],
         "name it *.xml"),
        (["run", "paper", "--out", str(other), "--junit", str(user)], "is a directory"),
        (["run", "paper", "--out", str(other), "--junit", str(user / "base.toml" / "x.xml")],
         "is not a directory this process may write into"),
        (["traction", "paper", "--out", str(finished)], "made by `twin run`"),
    ]  # fmt: skip
    for args, message in cases:
        code, err = cli(args, capsys)
        assert code == 2 and message in err, (args, err)
    assert {p.name: p.read_bytes() for p in (mcap, summary)} == before
    assert not other.exists()
    # --force writes beside the run where the user insists; never onto a FIFO, even so.
    fifo = user / "fifo"
    os.mkfifo(fifo)
    code, err = cli(["replay", str(mcap), "--save", str(fifo), "--force"], capsys)
    assert code == 2 and "not a regular file" in err
    assert cli(["replay", str(mcap), "--save", str(finished / "again.rrd"), "--force"],
               capsys)[0] == 0  # fmt: skip


def test_a_report_inside_the_run_is_replaced_with_it(
    user: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """JUnit written inside --out is one of the run's files: a later run into the directory
    replaces it, or removes it when it writes none (no stale report beside a new run)."""
    out = user / "out"
    path = scenario(user, "Const", "u = [0.0, 0.0, 0.0, -500.0]")
    assert cli(["run", str(path), "--out", str(out), "--junit", str(out / "junit.xml"),
                "--figures", "none"], capsys)[0] == 3  # fmt: skip
    assert (out / "junit.xml").is_file()
    fine = scenario(user, "Const", "u = [0.0, 0.0, 0.0, 0.0]")
    assert cli(["run", str(fine), "--out", str(out), "--figures", "none"], capsys)[0] == 0
    assert not (out / "junit.xml").exists()


def test_spawning_the_viewer_without_a_display_says_so(
    finished: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    start = time.monotonic()
    code, err = cli(["replay", str(finished / "paper.mcap"), "--spawn"], capsys)
    assert code == 2 and "needs a display" in err and "--serve" in err, err
    assert time.monotonic() - start < 10 and err.count("\n") == 1


@pytest.mark.slow
def test_an_unstable_twin_names_the_quantity_and_the_likely_cause(
    user: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A command violent enough to blow MuJoCo up: exit 1, the quantity in words, MuJoCo's
    own warning, what to change; the summary of what ran; MuJoCo's log not in the working
    directory."""
    monkeypatch.chdir(user)
    out = user / "out"
    path = scenario(user, "Const", "u = [0.0, 0.0, 1e12, 0.0]")
    code, err = cli(["run", str(path), "--plant", "mujoco", "--out", str(out), "--quiet"], capsys)
    assert code == 1
    assert "the simulation went unstable: the accelerations became non-finite" in err, err
    assert "mjWARN_BADQACC" in err and "simulation.timestep_s" in err
    assert json.loads((out / "summary.json").read_text())["completed"] is False
    assert not (user / "MUJOCO_LOG.TXT").exists()


# ------------------------------------------------------------------------------ messages
def test_inputs_that_are_not_text_files_are_named_for_what_they_are(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], paper_text: str
) -> None:
    (tmp_path / "adir").mkdir()
    os.mkfifo(tmp_path / "fifo")
    big = tmp_path / "big.toml"
    with big.open("wb") as f:
        f.truncate(20 * 2**20)
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    digits = paper_text.replace("duration_s = 0.4", "duration_s = " + "9" * 5000)
    (tmp_path / "digits.toml").write_text(digits)
    out = str(tmp_path / "o")
    cases = [
        (["run", str(tmp_path / "adir"), "--out", out], "is a directory, not a file"),
        (["run", str(tmp_path / "fifo"), "--out", out], "is not a regular file (a FIFO"),
        (["run", str(big), "--out", out], "is 20 MiB: not a text file of the twin's"),
        (["run", "paper", "--out", str(tmp_path / "dangling")], "a symbolic link to nothing"),
        (["run", str(tmp_path / "digits.toml"), "--out", out], "a number of more digits"),
        (["run", "/dev/zero", "--out", out], "'/dev/zero' is not a regular file"),
    ]
    for args, message in cases:
        start = time.monotonic()
        code, err = cli(args, capsys)
        assert code == 2 and message in err and err.count("\n") == 1, (args, err)
        assert time.monotonic() - start < 5
    assert not (tmp_path / "o").exists()


def test_a_byte_order_mark_is_no_syntax_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], paper_text_free: str
) -> None:
    path = tmp_path / "bom.toml"
    path.write_bytes(
        b"\xef\xbb\xbf" + with_overrides(paper_text_free, {"duration_s": 0.01}).encode()
    )
    code, err = cli(["run", str(path), "--out", str(tmp_path / "o"), "--figures", "none"], capsys)
    assert code == 0, err


def test_a_huge_value_in_a_message_is_elided(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], paper_text: str
) -> None:
    gains = "k = [" + ", ".join(["1.0"] * 100_000) + "]"
    path = tmp_path / "gains.toml"
    path.write_text(paper_text.replace("k = [60.0, 60.0, 60.0, 600.0]", gains))
    code, err = cli(["run", str(path), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "controller.k must be a list of 4 entries" in err
    assert len(err) < 1000 and "characters]..." in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["compare", "a", "b", "--atol-m", "-1"], "a tolerance is a finite number >= 0"),
        (["compare", "a", "b", "--atol-rad", "nan"], "a tolerance is a finite number >= 0"),
        (["compare", "a", "b", "--atol-rate", "x"], "a tolerance is a finite number >= 0"),
        (["replay", "f.mcap", "--serve", "--web-port", "70000"], "a port is 0"),
        (["sweep", "envelope", "--out", "o", "--max-runs", "0"], "a count is a whole number"),
        (["run", "paper", "--out", "o", "--budget-gib", "nan"], "--budget-gib and --max-steps"),
        (["run", "paper", "--out", "o", "--max-steps", "-5"], "--budget-gib and --max-steps"),
        (["sweep", "envelope", "--out", "o", "--workers", "0"], "--workers must be >= 1"),
        (["creep-coefficient", "--load-n", "-2"], "must be a finite positive number"),
    ],
)
def test_every_command_line_number_is_checked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    args: list[str], message: str,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's own refusal: usage and the error, exit 2
        code = int(exc.code or 0)
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err, err
    assert not (tmp_path / "o").exists()


# -------------------------------------------------------------------- foreign recordings
def _rewritten(src: Path, dst: Path, drop: str = "", spoil: str = "") -> Path:
    """A copy of a recording without the channel `drop`, or with the messages of `spoil`
    replaced by a JSON object the twin never writes."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with src.open("rb") as f, dst.open("wb") as g:
        reader, writer = make_reader(f), Writer(g)
        writer.start()
        for md in reader.iter_metadata():
            writer.add_metadata(md.name, md.metadata)
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic == drop or schema is None:
                continue
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)  # fmt: skip
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata
                )
            data = b'{"steer_rad": 1.0}' if channel.topic == spoil else message.data
            writer.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        writer.finish()
    return dst


def test_replay_and_info_read_any_mcap(
    user: Path, finished: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A foreign MCAP is named as such (info lists it, replay refuses it), a missing channel
    and a malformed message are reported; never a traceback, never a partial .rrd."""
    from mcap.writer import Writer

    foreign = user / "foreign.mcap"
    with foreign.open("wb") as f:
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema("foo.Bar", "jsonschema", b'{"type": "object"}')
        channel = writer.register_channel("/foo", "json", schema)
        for i in range(3):
            writer.add_message(channel, i, json.dumps({"a": i}).encode(), i)
        writer.finish()
    code = main(["info", str(foreign)])
    shown = capsys.readouterr()
    assert code == 0 and "not a recording of the twin" in shown.out and "killed" not in shown.out
    mcap = finished / "paper.mcap"
    cases = [
        (foreign, "is not a recording of the twin"),
        (_rewritten(mcap, user / "missing.mcap", drop="/wheels"), "lacks the channels ['/wheels']"),
        (_rewritten(mcap, user / "spoilt.mcap", spoil="/wheels"), "a message does not hold what"),
    ]
    for path, message in cases:
        save = user / f"{path.stem}.rrd"
        code, err = cli(["replay", str(path), "--save", str(save)], capsys)
        assert code == 2 and message in err, err
        assert not save.exists() and not save.with_name(save.name + ".partial").exists()


def test_sigterm_after_the_loop_still_publishes_the_run(
    tmp_path: Path, paper_text_free: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A SIGTERM while the replay is built (after the loop, before the publish) is noted: the
    finished run is published whole, not stranded in its staging folder."""
    from twin.outputs.recording import McapRecorder

    wait = McapRecorder.wait_replay

    def terminated_meanwhile(self: McapRecorder) -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        wait(self)

    monkeypatch.setattr(McapRecorder, "wait_replay", terminated_meanwhile)
    path = tmp_path / "short.toml"
    path.write_text(with_overrides(paper_text_free, {"duration_s": 0.01}))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--figures", "none"]) == 0
    assert (out / "paper.rrd").is_file() and (out / "summary.json").is_file()
    assert not list(out.glob(".staging-*"))


def test_a_signal_before_the_first_sample_keeps_the_measured_start() -> None:
    from twin.config import load_scenario
    from twin.engine.loop import run_analytic
    from twin.engine.stop import stop_on_signals

    scenario = load_scenario("paper")
    with stop_on_signals():
        os.kill(os.getpid(), signal.SIGINT)
        result = run_analytic(scenario, fast=False)
    assert len(result.trajectory) == 1 and "stopped by signal 2" in str(result.error)


# ---------------------------------------------------------------------------- full disks
@pytest.fixture
def small_disk(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A tmpfs of its own (root only; skipped where mounting is not allowed), resized by
    calling it with a size ("100k", "3m"); unmounted at the end."""
    where = tmp_path / "disk"
    where.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=100k", "tmpfs", str(where)],
                             capture_output=True, text=True)  # fmt: skip
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")

    def resize(size: str) -> Path:
        subprocess.run(["mount", "-o", f"remount,size={size}", str(where)], check=True)
        return where

    try:
        yield resize
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


@pytest.mark.slow
@pytest.mark.parametrize(("size", "failing"), [("100k", "paper.mcap"), ("3m", "paper.rrd")])
def test_a_full_disk_names_the_file_leaves_nothing_behind_and_the_run_can_be_repeated(
    small_disk: Any, capsys: pytest.CaptureFixture[str], size: str, failing: str
) -> None:
    """Full while the recording (100 kB) or the replay (3 MB) is written: exit 2 naming the
    file where it would have been, no temporary file left, the summary (when there is one)
    marked incomplete; with room made, the same command runs."""
    out = small_disk(size) / "o"
    args = ["run", "paper", "--plant", "mujoco", "--out", str(out), "--quiet"]
    code, err = cli(args, capsys)
    assert code == 2 and f"cannot write '{out / failing}': No space left on device" in err, err
    left = {p.name for p in out.iterdir()}
    assert not {n for n in left if n.endswith((".partial", ".tmp")) or n.startswith(".staging")}
    if (out / "summary.json").exists():
        summary = json.loads((out / "summary.json").read_text())
        assert summary["completed"] is False and failing in summary["error"]
    small_disk("64m")
    assert cli(args, capsys)[0] == 3  # the paper's law misses its requirements on the twin
    assert (out / "paper.rrd").is_file() and json.loads((out / "summary.json").read_text())[
        "completed"
    ]


def test_signals_that_change_shape_end_the_run_naming_both_layouts(
    user: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A controller whose signal changes shape mid-run: exit 1 at that step, both layouts
    named; the samples before it are kept (recording closed, summary written)."""
    out = user / "out"
    code, err = cli(["run", str(scenario(user, "GrowsASignal")), "--out", str(out), "--quiet"],
                    capsys)  # fmt: skip
    assert code == 1, err
    assert "signals changed from {'trace': ()} to {'trace': (2,)}" in err, err
    assert "(at t = 0.0004 s)" in err, err  # the third step, at two control periods
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["completed"] and "signals changed" in summary["error"]
    rec = read_recording(out / "paper.mcap")
    assert rec.complete and len(rec.messages["/sheet/state"]) == 2  # the two steps that ran


def test_twin_scenarios_lists_what_twin_run_accepts() -> None:
    """`twin scenarios` (a real process): one shipped name a line, exit 0, each one a name
    `twin run NAME` takes."""
    from twin.config import load_scenario

    proc = subprocess.run([sys.executable, "-m", "twin.cli", "scenarios"], capture_output=True,
                          text=True, cwd=ROOT, check=False)  # fmt: skip
    assert proc.returncode == 0 and proc.stderr == ""
    names = proc.stdout.split()
    assert {"paper", "paper-creep-robust", "printer"} <= set(names)
    assert [load_scenario(n).name for n in names] == names


def _coefficients(*args: str) -> dict[str, float]:
    proc = subprocess.run([sys.executable, "-m", "twin.cli", "creep-coefficient", *args],
                          capture_output=True, text=True, cwd=ROOT, check=True)  # fmt: skip
    out = {}
    for line in proc.stdout.splitlines():
        key, sep, value = line.strip().partition(" = ")
        if sep and key.endswith(("_n", "_m")):
            out[key] = float(value)
    return out


def test_twin_creep_coefficient_prints_the_scenario_keys_by_contact_theory() -> None:
    """`twin creep-coefficient` (a real process) prints the four `[contact]` keys the twin
    uses by default (its typical roller at 2 N: K 47.2 / 36.2 N) and they follow Hertz: a
    point contact's patch grows as N^(1/3), so K (patch area) as N^(2/3) and the relaxation
    length (patch size) as N^(1/3)."""
    from twin.config import load_scenario

    at_2 = _coefficients("--load-n", "2")
    creep = load_scenario("paper").contact
    assert at_2["creep_coefficient_along_n"] == pytest.approx(47.2, abs=0.05)
    assert at_2["creep_coefficient_across_n"] == pytest.approx(36.2, abs=0.05)
    assert (at_2["relaxation_length_along_m"], at_2["relaxation_length_across_m"]) == (
        pytest.approx(creep.relaxation_lengths_m()[0], rel=1e-3),
        pytest.approx(creep.relaxation_lengths_m()[1], rel=1e-3),
    )
    at_16 = _coefficients("--load-n", "16")
    for key, power in (("creep_coefficient_along_n", 2 / 3), ("relaxation_length_along_m", 1 / 3)):
        assert at_16[key] / at_2[key] == pytest.approx(8.0**power, rel=2e-3), key


@pytest.mark.slow
def test_a_run_that_does_not_fit_in_memory_exits_2(tmp_path: Path) -> None:
    """A run past the machine's memory (here a 3 GB address-space limit on the process, a run
    of 75 GiB its budget was raised for): exit 2 with the one-line advice, no traceback, no
    staging left in the output directory."""
    import resource

    path = tmp_path / "long.toml"
    paper = (ROOT / "twin" / "scenarios" / "paper.toml").read_text()
    path.write_text(
        with_overrides(paper, {"duration_s": 4000.0, "requirements": [], "name": "long"})
    )
    out = tmp_path / "out"

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (3_000_000_000, 3_000_000_000))

    proc = subprocess.run(
        [sys.executable, "-m", "twin.cli", "run", str(path), "--plant", "analytic", "--out",
         str(out), "--budget-gib", "100", "--max-steps", "100000000", "--figures", "none"],
        capture_output=True, text=True, cwd=ROOT, preexec_fn=limit, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "twin: out of memory: the work does not fit this machine" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not [p.name for p in out.iterdir() if p.name.startswith(".staging")]
