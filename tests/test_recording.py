"""Recordings: MCAP round trip and byte determinism, crash safety (SIGTERM, SIGKILL of a real
process), the Rerun replay, and checks by tools nobody here wrote (rerun's verifiers, the
mcap reader with CRCs)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import analytic_blocks
from twin.cli import main
from twin.config import with_overrides
from twin.outputs.recording import RecordingError, read_recording

RERUN = Path(sys.executable).with_name("rerun")


def _run(args: list[str]) -> int:
    return main(args)


@pytest.fixture(scope="module")
def analytic_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("analytic")
    assert _run(["run", "paper", "--plant", "analytic", "--out", str(out)]) == 0
    return out


def test_mcap_round_trip_equals_the_trajectory(analytic_run: Path) -> None:
    rec = read_recording(analytic_run / "paper.mcap")
    assert rec.complete and rec.error is None
    with np.load(analytic_run / "trajectory.npz") as tr:
        np.testing.assert_array_equal(
            rec.time_s("/sheet/state"), np.round(tr["time_s"] * 1e9) * 1e-9
        )
        np.testing.assert_array_equal(rec.column("/sheet/state", "x_m"), tr["p"][:, 0])
        np.testing.assert_array_equal(rec.column("/sheet/state", "deltadot_m_s"), tr["pdot"][:, 3])
        np.testing.assert_array_equal(rec.column("/controller", "u"), tr["u"])
        np.testing.assert_array_equal(rec.column("/wheels", "steer_rad"), tr["p"][:, 6:8])
    assert "toml" in rec.metadata["scenario"] and rec.metadata["run"]["plant"] == "analytic"
    assert set(rec.metadata["versions"]) >= {"nipstwin", "mujoco", "numpy", "python"}
    assert rec.summary is not None and rec.summary.buckle.peak_m < 6e-6


@pytest.mark.slow
def test_same_scenario_gives_byte_identical_mcap(analytic_run: Path, tmp_path: Path) -> None:
    assert _run(["run", "paper", "--plant", "analytic", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "paper.mcap").read_bytes() == (analytic_run / "paper.mcap").read_bytes()


@pytest.mark.slow
def test_twin_recording_has_every_channel_and_is_deterministic(
    tmp_path: Path, paper_text_free: str
) -> None:
    path = tmp_path / "short.toml"
    path.write_text(with_overrides(paper_text_free, {"duration_s": 0.01}))
    for out in ("a", "b"):
        assert _run(["run", str(path), "--plant", "mujoco", "--out", str(tmp_path / out)]) == 0
    a, b = (tmp_path / out / "paper.mcap" for out in ("a", "b"))
    assert a.read_bytes() == b.read_bytes()
    if RERUN.exists():  # the twin's file too, written block by block by the writer process
        check = subprocess.run([str(RERUN), "mcap", "check", str(a)], capture_output=True,
                               text=True, check=False)  # fmt: skip
        assert check.returncode == 0, check.stdout + check.stderr
    rec = read_recording(a)
    assert set(rec.messages) == {"/sheet/state", "/reference", "/wheels", "/controller", "/nips",
                                 "/sheet/buckle", "/analytic", "/tf", "/scene"}  # fmt: skip
    assert len(rec.messages["/sheet/state"]) == 51 and len(rec.messages["/scene"]) == 11
    tf = rec.messages["/tf"][0]["transforms"]
    assert {t["child_frame_id"] for t in tf} == {"sheet", "left_fork", "left_wheel", "right_fork",
                                                 "right_wheel"}  # fmt: skip
    # Every field the scene and frames send is declared in Foxglove's schema (it reads the
    # schema; the hand-written one once omitted five entity fields).
    from tests.test_recording_parts import _undeclared
    from twin.outputs.recording import FOXGLOVE_SCHEMAS

    for topic, name in (("/scene", "foxglove.SceneUpdate"), ("/tf", "foxglove.FrameTransforms")):
        assert all(_undeclared(m, FOXGLOVE_SCHEMAS[name]) == [] for m in rec.messages[topic])
    # The twin's replay and the analytic one of the same scenario are different recordings.
    from twin.outputs.rerun_view import _recording_id

    assert _run(["run", str(path), "--plant", "analytic", "--out", str(tmp_path / "c")]) == 0
    analytic = read_recording(tmp_path / "c" / "paper.mcap")
    assert _recording_id(rec) == _recording_id(read_recording(b))
    assert _recording_id(rec) != _recording_id(analytic)


def test_non_finite_values_are_written_as_json_null(tmp_path: Path, paper_text: str) -> None:
    """JSON has no NaN: a non-finite signal is written as null (a strict parser reads every
    message) and read back as NaN."""
    from twin.config import parse_scenario
    from twin.outputs.recording import McapRecorder

    scenario = parse_scenario(with_overrides(paper_text, {"duration_s": 0.002}))
    (block,) = analytic_blocks(scenario)
    path = tmp_path / "nan.mcap"
    with McapRecorder.for_scenario(path, scenario, "analytic") as recorder:
        n = len(block["time_s"])
        odd = {"gain": np.full(n, math.nan), "pair": np.tile([1.0, math.inf], (n, 1))}
        recorder.write_block({**block, "signals": odd})
        recorder.close(None)
    from mcap.reader import make_reader

    def strict(constant: str) -> None:
        raise ValueError(f"not JSON: {constant}")

    with path.open("rb") as f:
        for _, _, message in make_reader(f).iter_messages():
            json.loads(message.data, parse_constant=strict)
    rec = read_recording(path)
    assert np.isnan(rec.column("/controller", "gain")).all()
    np.testing.assert_array_equal(rec.column("/controller", "pair")[0], [1.0, np.nan])


def test_external_tools_accept_the_files(analytic_run: Path) -> None:
    if not RERUN.exists():
        pytest.skip("the rerun CLI is not installed beside this Python")
    rrd = subprocess.run([str(RERUN), "rrd", "verify", str(analytic_run / "paper.rrd")],
                         capture_output=True, text=True, check=False)  # fmt: skip
    assert rrd.returncode == 0, rrd.stderr
    check = subprocess.run([str(RERUN), "mcap", "check", str(analytic_run / "paper.mcap")],
                           capture_output=True, text=True, check=False)  # fmt: skip
    assert check.returncode == 0, check.stdout + check.stderr


def test_replay_from_the_archive_verifies(analytic_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "replay.rrd"
    assert _run(["replay", str(analytic_run / "paper.mcap"), "--save", str(out)]) == 0
    assert out.stat().st_size > 10_000
    if RERUN.exists():
        done = subprocess.run([str(RERUN), "rrd", "verify", str(out)], capture_output=True,
                              text=True, check=False)  # fmt: skip
        assert done.returncode == 0, done.stderr


@pytest.mark.slow
@pytest.mark.parametrize("started", ["foreground", "background"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_served_replay_stops_on_ctrl_c_however_it_was_started(
    analytic_run: Path, started: str, signum: int
) -> None:
    """`replay --serve` ends cleanly (exit 0) on SIGINT or SIGTERM, also when started as a
    background job, whose shell hands it SIGINT ignored (Python then keeps it ignored: the
    server once served on, until killed, when CI started the suite in the background)."""
    disposition = signal.SIG_DFL if started == "foreground" else signal.SIG_IGN
    with subprocess.Popen(
        [sys.executable, "-m", "twin.cli", "replay", str(analytic_run / "paper.mcap"),
         "--serve", "--web-port", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, disposition),
    ) as server:  # fmt: skip
        try:
            assert server.stdout is not None
            assert "in a browser" in server.stdout.readline()
            server.send_signal(signum)
            assert server.wait(timeout=30) == 0
        finally:
            if server.poll() is None:
                server.kill()


def test_info_prints_the_run(analytic_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(["info", str(analytic_run / "paper.mcap")]) == 0
    out = capsys.readouterr().out
    assert "scenario    paper" in out and "/sheet/state" in out and "2001 messages" in out
    assert "peak buckle" in out


def test_bad_files_get_clear_errors(tmp_path: Path, analytic_run: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    with pytest.raises(RecordingError, match="no recording at"):
        read_recording(tmp_path / "missing.mcap")
    text = tmp_path / "notes.mcap"
    text.write_text("hello")
    with pytest.raises(RecordingError, match="is not an MCAP file"):
        read_recording(text)
    assert _run(["info", str(text)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    cut = tmp_path / "cut.mcap"
    cut.write_bytes((analytic_run / "paper.mcap").read_bytes()[:40])
    with pytest.raises(RecordingError, match="holds no readable message"):
        read_recording(cut)


@pytest.mark.slow
def test_a_run_that_fails_half_way_leaves_a_closed_recording(
    tmp_path: Path, paper_text: str
) -> None:
    path = tmp_path / "ahead.toml"
    path.write_text(with_overrides(paper_text, {"initial.y_m": 0.300}))
    assert _run(["run", str(path), "--plant", "analytic", "--out", str(tmp_path / "out")]) == 1
    rec = read_recording(tmp_path / "out" / "paper.mcap")
    assert rec.complete and rec.summary is not None
    assert rec.summary.completed is False and "wheel 2" in (rec.summary.error or "")
    assert 0 < len(rec.messages["/sheet/state"]) < 2001


def _start_twin_run(out: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "twin.cli", "run", "paper", "--plant", "mujoco", "--out", str(out),
         "--figures", "paper"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip


def _staged(out: Path, proc: subprocess.Popen[bytes]) -> Path:
    """Where a running `twin run` writes its recording (`twin.outputs.outdir`, `McapRecorder`)."""
    return out / f".staging-{proc.pid}" / "paper.mcap.partial"


def _wait_for_bytes(path: Path, size: int, proc: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_size >= size:
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended before writing {size} bytes")
        time.sleep(0.02)
    proc.kill()
    pytest.fail("the recording did not grow")


@pytest.mark.slow
def test_sigkill_leaves_every_chunk_readable(tmp_path: Path) -> None:
    """A real process killed mid-run: every message of its completed chunks can be read."""
    proc = _start_twin_run(tmp_path)
    mcap = _staged(tmp_path, proc)
    _wait_for_bytes(mcap, 300_000, proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert not (tmp_path / "paper.mcap").exists()  # never published: it is not complete
    rec = read_recording(mcap)
    assert not rec.complete and rec.summary is None
    # The writer, killed with its twin or not, closed what it was sent: a well-formed file.
    assert rec.error == "the file ends before its summary (the run was killed)"
    states = rec.messages["/sheet/state"]
    assert 10 < len(states) < 2001
    t = rec.time_s("/sheet/state")
    assert (np.diff(t) > 0).all() and t[0] == 0.0


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.slow
def test_a_stopping_signal_closes_the_recording_validly(tmp_path: Path, signum: int) -> None:
    """The run stops at the next sample, finishes the file, writes the outputs of what it had
    (summary, trajectory, figures: `completed: false`, the signal named) and exits 1."""
    proc = _start_twin_run(tmp_path)
    _wait_for_bytes(_staged(tmp_path, proc), 300_000, proc)
    proc.send_signal(signum)
    assert proc.wait(timeout=60) == 1
    rec = read_recording(tmp_path / "paper.mcap")
    assert rec.complete and rec.summary is not None and rec.summary.completed is False
    assert f"stopped by signal {int(signum)}" in (rec.summary.error or "")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["completed"] is False and f"stopped by signal {int(signum)}" in summary["error"]
    samples = len(rec.messages["/sheet/state"])
    with np.load(tmp_path / "trajectory.npz") as data:
        assert 0 < data["time_s"].shape[0] == samples < 2001
    assert (tmp_path / "fig8.png").stat().st_size > 1000


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_the_recorders_own_copy_equals_the_file_read_back(
    tmp_path: Path, paper_text_free: str, plant: str
) -> None:
    """The replay is built from what the recorder wrote (no second pass over the file): the
    recorder's copy must be exactly what `read_recording` decodes, non-finite values (null)
    included."""
    from twin.config import parse_scenario
    from twin.engine.loop import run_mujoco
    from twin.outputs.recording import McapRecorder

    scenario = parse_scenario(with_overrides(paper_text_free, {"duration_s": 0.004}))
    path = tmp_path / "copy.mcap"
    with McapRecorder.for_scenario(path, scenario, plant) as recorder:
        if plant == "analytic":
            for block in analytic_blocks(scenario):
                gap = np.full(len(block["time_s"]), math.nan)
                recorder.write_block({**block, "signals": {**block["signals"], "gap": gap}})
        else:
            run_mujoco(scenario, sinks=[recorder])
        recorder.close(None)
    copy, back = recorder.recording(), read_recording(path)
    assert copy.complete and back.complete
    assert copy.metadata == back.metadata
    assert copy.times_ns == back.times_ns
    assert copy.messages.keys() == back.messages.keys()
    for topic in back.messages:
        assert copy.messages[topic] == back.messages[topic], topic


_KILLED_AT_A_BLOCK = """
import os, signal, sys
from pathlib import Path
from twin.config import load_scenario
from twin.engine.loop import run_mujoco
from twin.outputs.recording import McapRecorder

who, path = sys.argv[1], Path(sys.argv[2])

class Killer:  # after the recorder in the sinks: it has sent the block when this kills
    blocks = 0
    def write_block(self, block):
        Killer.blocks += 1
        if Killer.blocks == 3:
            os.killpg(0, signal.SIGKILL) if who == "group" else os.kill(os.getpid(), signal.SIGKILL)

with McapRecorder.for_scenario(path, load_scenario("paper"), "mujoco") as recorder:
    run_mujoco(load_scenario("paper"), sinks=[recorder, Killer()])
"""


def _kill_at_the_third_block(tmp_path: Path, who: str) -> Path:
    path = tmp_path / "paper.mcap"
    proc = subprocess.run([sys.executable, "-c", _KILLED_AT_A_BLOCK, who, str(path)],
                          start_new_session=True, capture_output=True, timeout=120,
                          check=False)  # fmt: skip
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    return path.with_name(path.name + ".partial")


@pytest.mark.slow
def test_a_killed_twin_leaves_its_writer_to_close_everything_it_was_sent(tmp_path: Path) -> None:
    """SIGKILL of the twin process alone: its writer process writes the three blocks it was
    sent and closes the file, a valid MCAP (summary section, footer) that reads as
    incomplete and says why."""
    from mcap.reader import make_reader

    from twin.engine.blocks import BLOCK_SAMPLES
    from twin.outputs.recording.writer import ORPHANED

    partial = _kill_at_the_third_block(tmp_path, "twin")
    deadline = time.monotonic() + 30
    while not partial.read_bytes().endswith(b"\x89MCAP0\r\n"):  # the writer finishing
        assert time.monotonic() < deadline, "the writer did not close the file"
        time.sleep(0.05)
    with partial.open("rb") as f:
        assert make_reader(f).get_summary() is not None  # closed, indexed
    rec = read_recording(partial)
    assert not rec.complete and rec.metadata["failure"] == {"error": ORPHANED}
    assert len(rec.messages["/sheet/state"]) == 3 * BLOCK_SAMPLES  # every sample it was sent
    assert "versions" in rec.metadata and "scenario" in rec.metadata


@pytest.mark.slow
def test_a_kill_of_twin_and_writer_loses_at_most_two_blocks(tmp_path: Path) -> None:
    """SIGKILL of both processes at the third block: the two blocks before it were on disk
    (one block in flight at most), so a torn file still holds at least them."""
    from twin.engine.blocks import BLOCK_SAMPLES

    partial = _kill_at_the_third_block(tmp_path, "group")
    rec = read_recording(partial)
    assert not rec.complete
    assert 2 * BLOCK_SAMPLES <= len(rec.messages["/sheet/state"]) <= 3 * BLOCK_SAMPLES


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (Linux)")
def test_a_failing_writer_process_is_reported_in_the_twin_process(tmp_path: Path) -> None:
    """A write that fails in the writer process (a full disk: the file being written is
    /dev/full, where every write fails with ENOSPC) reaches the loop as the OSError, naming
    the file, at the next block: the run stops there."""
    import errno

    from twin.config import load_scenario, parse_scenario, with_overrides
    from twin.engine.loop import run_mujoco
    from twin.outputs.recording import McapRecorder

    (tmp_path / "full.mcap.partial").symlink_to("/dev/full")
    scenario = load_scenario("paper")
    scenario = parse_scenario(with_overrides(scenario.source_text, {"duration_s": 0.1}))
    recorder = McapRecorder.for_scenario(tmp_path / "full.mcap", scenario, "mujoco")
    with pytest.raises(OSError) as failed, recorder:  # the recorder closes on the way out
        run_mujoco(scenario, sinks=[recorder])
    assert failed.value.errno == errno.ENOSPC
    assert str(failed.value.filename).endswith("full.mcap")
    assert recorder.closed and not (tmp_path / "full.mcap").exists()


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc (Linux)")
def test_the_writer_process_shares_no_memory_with_the_twin_process(tmp_path: Path) -> None:
    """The writer is forked from the writer server, not from the twin process: it maps
    none of the twin's libraries (MuJoCo) and its parent is the server. A writer forked from
    the twin would share every page of it, and the loop would copy each page it writes
    first (1.2-3.7 % of the loop, measured against an idle fork)."""
    from twin.config import load_scenario, parse_scenario, with_overrides
    from twin.engine.loop import run_mujoco
    from twin.outputs.recording import McapRecorder

    seen: dict[str, str] = {}

    class Look:  # while the writer runs
        def write_block(self, block: dict[str, object]) -> None:
            pid = recorder.writer_pid
            seen.setdefault("maps", Path(f"/proc/{pid}/maps").read_text())
            seen.setdefault("status", Path(f"/proc/{pid}/status").read_text())

    scenario = load_scenario("paper")
    scenario = parse_scenario(with_overrides(scenario.source_text, {"duration_s": 0.1}))
    with McapRecorder.for_scenario(tmp_path / "run.mcap", scenario, "mujoco") as recorder:
        run_mujoco(scenario, sinks=[recorder, Look()])
        recorder.close(None)
    assert recorder.writer_pid not in (None, os.getpid())
    assert "mujoco" in Path("/proc/self/maps").read_text()  # the twin has it
    assert "mujoco" not in seen["maps"]
    parent = int(seen["status"].split("PPid:")[1].split()[0])
    assert [parent] == _writer_servers(os.getpid())
    assert read_recording(tmp_path / "run.mcap").complete


def _writer_servers(parent: int) -> list[int]:
    """The processes `parent` started that run the writer server, as /proc shows them (its
    children whose command line starts `twin.outputs.recording.server`)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            status = (entry / "status").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:  # it ended while we looked
            continue
        if (
            f"PPid:\t{parent}\n" in status
            and b"from twin.outputs.recording.server import main" in cmdline
        ):
            found.append(int(entry.name))
    return found


def _record_briefly(path: Path) -> None:
    from twin.config import load_scenario, parse_scenario, with_overrides
    from twin.outputs.recording import McapRecorder

    scenario = load_scenario("paper")
    scenario = parse_scenario(with_overrides(scenario.source_text, {"duration_s": 0.01}))
    with McapRecorder.for_scenario(path, scenario, "analytic") as recorder:
        for block in analytic_blocks(scenario):
            recorder.write_block(block)
        recorder.close(None)


def test_a_writer_server_that_has_gone_is_replaced(tmp_path: Path) -> None:
    """The server killed (by a user's kill of the wrong process, say): the next recording
    starts a new one and is complete."""
    _record_briefly(tmp_path / "one.mcap")
    (first,) = _writer_servers(os.getpid())
    os.kill(first, signal.SIGKILL)
    _record_briefly(tmp_path / "two.mcap")
    (second,) = _writer_servers(os.getpid())
    assert second != first
    assert read_recording(tmp_path / "two.mcap").complete


_RECORD_AND_EXIT = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[2])
import os
from test_recording import _record_briefly, _writer_servers
_record_briefly(Path(sys.argv[1]))
print(*_writer_servers(os.getpid()))
"""


def test_the_writer_server_ends_with_its_twin_process(tmp_path: Path) -> None:
    """A twin process that exits leaves no server behind (it ends when its socket closes),
    and the recording it made is complete."""
    proc = subprocess.run(
        [sys.executable, "-c", _RECORD_AND_EXIT, str(tmp_path / "run.mcap"),
         str(Path(__file__).parent)],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    pid = int(proc.stdout.split()[-1])
    deadline = time.monotonic() + 20
    while Path(f"/proc/{pid}").exists() and "zombie" not in _state(pid):
        assert time.monotonic() < deadline, f"the server {pid} is still running"
        time.sleep(0.05)
    assert read_recording(tmp_path / "run.mcap").complete


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].split("\n")[0]
    except (OSError, IndexError):
        return "gone"


def test_samples_after_the_close_are_refused(tmp_path: Path) -> None:
    """A sample written to a closed recorder is an error that names the file, not a
    sample lost in silence."""
    from twin.config import load_scenario, parse_scenario, with_overrides
    from twin.outputs.recording import McapRecorder, RecordingError

    scenario = load_scenario("paper")
    scenario = parse_scenario(with_overrides(scenario.source_text, {"duration_s": 0.01}))
    blocks = analytic_blocks(scenario)
    recorder = McapRecorder.for_scenario(tmp_path / "run.mcap", scenario, "analytic")
    recorder.close(None)
    with pytest.raises(RecordingError, match=r"run\.mcap.* is closed"):
        recorder.write_block(blocks[0])


@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="needs /proc (Linux)")
def test_the_writer_server_keeps_no_descriptor_of_the_twin(tmp_path: Path) -> None:
    """A descriptor the twin process left inheritable (a library's, say; a lock would be the
    harm) is closed in the server: it holds stdio and its socket only."""
    from twin.outputs.recording import server

    leaked = os.open(tmp_path / "lock", os.O_CREAT | os.O_RDWR)
    os.set_inheritable(leaked, True)
    try:
        server.stop()  # a fresh server, spawned with the descriptor open
        _record_briefly(tmp_path / "run.mcap")  # the server is up once a writer is forked
        (pid,) = _writer_servers(os.getpid())
        held = sorted(int(fd) for fd in os.listdir(f"/proc/{pid}/fd"))
        assert len(held) == 4 and held[:3] == [0, 1, 2], held
    finally:
        os.close(leaked)


def _rewrite(source: Path, target: Path, keep_summary: bool, cut_last_sample: bool) -> int:
    """`source` copied record by record into a well-formed MCAP `target`, without the run's
    summary (as a writer killed after its last chunk leaves it) and, with `cut_last_sample`,
    with the last sample's /sheet/state alone (its other topics lost, as a cut inside a
    sample leaves it). Returns the samples of /sheet/state written."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with source.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        messages = list(reader.iter_messages())
        metadata = list(reader.iter_metadata())
    states = sum(1 for _, channel, _ in messages if channel.topic == "/sheet/state")
    last = max(m.log_time for _, c, m in messages if c.topic == "/sheet/state")
    with target.open("wb") as f:
        out = Writer(f)
        out.start()
        schema_ids = {sid: out.register_schema(s.name, s.encoding, s.data)
                      for sid, s in summary.schemas.items()}  # fmt: skip
        channel_ids = {cid: out.register_channel(c.topic, c.message_encoding,
                                                 schema_ids.get(c.schema_id, 0))
                       for cid, c in summary.channels.items()}  # fmt: skip
        for _, channel, message in messages:
            if cut_last_sample and message.log_time == last and channel.topic != "/sheet/state":
                continue
            out.add_message(channel_ids[channel.id], message.log_time, message.data,
                            message.publish_time)  # fmt: skip
        for record in metadata:
            if keep_summary or record.name != "summary":
                out.add_metadata(record.name, record.metadata)
        out.finish()
    return states


def test_a_recording_without_its_summary_says_the_run_was_killed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A well-formed file that ends before its summary (a writer killed between chunks):
    read as incomplete with that reason, every sample kept; `twin info` says it too."""
    out = tmp_path / "run"
    assert _run(["run", "paper", "--plant", "analytic", "--out", str(out), "--figures", "none",
                 "--quiet"]) == 0  # fmt: skip
    capsys.readouterr()
    target = tmp_path / "killed.mcap"
    states = _rewrite(out / "paper.mcap", target, keep_summary=False, cut_last_sample=False)
    rec = read_recording(target)
    assert not rec.complete and rec.summary is None
    assert rec.error == "the file ends before its summary (the run was killed)"
    assert len(rec.messages["/sheet/state"]) == states == 2001
    assert _run(["info", str(target)]) == 0
    assert "the file ends before its summary (the run was killed)" in capsys.readouterr().out


def test_a_sample_cut_in_the_middle_is_dropped_and_named(tmp_path: Path) -> None:
    """A file whose last sample has its state but not its other topics: the reader keeps the
    whole samples only (every per-sample topic the same length) and names what it cut."""
    out = tmp_path / "run"
    assert _run(["run", "paper", "--plant", "analytic", "--out", str(out), "--figures", "none",
                 "--quiet"]) == 0  # fmt: skip
    target = tmp_path / "cut.mcap"
    states = _rewrite(out / "paper.mcap", target, keep_summary=False, cut_last_sample=True)
    rec = read_recording(target)
    assert not rec.complete
    assert rec.error == (
        "the file ends before its summary (the run was killed); the last sample was cut in "
        f"['/sheet/state'], kept {states - 1} whole samples"
    )
    lengths = {t: len(rec.messages[t]) for t in ("/sheet/state", "/reference", "/wheels")}
    assert set(lengths.values()) == {states - 1}, lengths
