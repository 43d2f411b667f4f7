"""The twin's compiled backend (`twin.plants.mujoco.compiled`) against the reference (`run_loop` on
`MujocoPlant`):
the same run to the bit on every recorded field, the same errors, the same recording.

The stated tolerance is zero: both paths do the same floating-point operations in the same
order (sums written out, no BLAS, no hypot: numba's hypot and CPython's differ in the last
bit), so any difference is a bug, not round-off. A closed loop with a 0.1 ms DSC filter turns
one bit into 1e-8 m within a few hundred periods (measured): a tolerance would hide nothing
and catch little.
"""

from __future__ import annotations

import itertools
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controllers.interface import Command, Observation
from twin.config import Scenario, load_scenario, parse_scenario, with_overrides
from twin.core.errors import SimulationError
from twin.engine.blocks import BLOCK_SAMPLES, TAIL_SAMPLES, block_samples
from twin.engine.guard import build_controller
from twin.engine.loop import run_loop, run_mujoco
from twin.outputs.recording import McapRecorder
from twin.plants.mujoco.plant import MujocoPlant
from twin.records.trajectory import RunResult


def _scenario(name: str = "paper", **overrides: Any) -> Scenario:
    scenario = load_scenario(name)
    if not overrides:
        return scenario
    return parse_scenario(with_overrides(scenario.source_text, overrides))


def assert_same_run(ref: RunResult, fast: RunResult) -> None:
    """Every recorded field equal to the bit, and the same error."""
    assert type(ref.error) is type(fast.error)
    assert str(ref.error) == str(fast.error)
    a, b = ref.trajectory, fast.trajectory
    for name in ("time_s", "p", "pdot", "u", "reference", "reference_rate"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.signals.keys() == b.signals.keys()
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name], b.signals[name], err_msg=name)
    assert ref.twin is not None and fast.twin is not None
    for f in fields(ref.twin):
        if f.name == "real_time_factor":
            continue
        x, y = getattr(ref.twin, f.name), getattr(fast.twin, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype, f.name
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


@pytest.mark.parametrize(
    ("duration_s", "samples"),
    [(0.2, 1001), pytest.param(0.4, 2001, marks=pytest.mark.slow)],
    ids=["skew-correction", "whole-run"],
)
def test_the_paper_scenario_is_the_same_to_the_bit(
    monkeypatch: pytest.MonkeyPatch, duration_s: float, samples: int
) -> None:
    """The reference loop and the compiled one on the paper scenario: through the 10 deg
    skew's correction (the default suite), and over the whole run (the slow one)."""
    backends: list[str] = []
    real = MujocoPlant.backend

    def spy(self: MujocoPlant, fast: bool = True) -> object:
        backend = real(self, fast)
        backends.append(type(backend).__name__)
        return backend

    monkeypatch.setattr(MujocoPlant, "backend", spy)
    scenario = _scenario(duration_s=duration_s)
    ref, fast = run_mujoco(scenario, fast=False), run_mujoco(scenario, fast=True)
    assert backends == ["ReferenceBackend", "CompiledTwin"]  # the one loop, on each backend
    assert ref.completed and len(fast.trajectory) == samples
    assert_same_run(ref, fast)


def test_the_creep_robust_law_compiled_is_the_same_to_the_bit() -> None:
    scenario = _scenario("paper-creep-robust", duration_s=0.1)
    assert_same_run(run_mujoco(scenario, fast=False), run_mujoco(scenario, fast=True))


def test_a_python_controller_on_solver_creep_with_drag_is_the_same_to_the_bit() -> None:
    """A controller that is not built in runs in Python through the fast loop; solver creep
    and the platen drag take the kernels' other branches."""
    scenario = _scenario(
        duration_s=0.05, controller={"kind": "manoeuvre", "manoeuvre": "steer", "steer_rad": 0.01},
        **{"contact.creep": "solver", "contact.platen_drag_n": 0.05},
    )  # fmt: skip
    ref, fast = run_mujoco(scenario, fast=False), run_mujoco(scenario, fast=True)
    assert ref.twin is not None and ref.twin.creep["mode"] == "solver"
    assert np.abs(ref.trajectory.p[-1, 6:8]).max() > 0.009  # it steered
    assert_same_run(ref, fast)


def test_a_singular_law_stops_both_paths_at_the_same_sample_with_the_same_error() -> None:
    # A sheet too short for the entry skew: the nips lose it and a wheel stops rolling.
    scenario = _scenario(**{"sheet.length_m": 0.15, "initial.y_m": 0.06})
    ref, fast = run_mujoco(scenario, fast=False), run_mujoco(scenario, fast=True)
    assert ref.error is not None and "crossed zero" in str(ref.error)
    assert 0 < len(ref.trajectory) < 2001
    assert_same_run(ref, fast)


class _FailsAt:
    """Holds the wheels, then raises at `at_s`."""

    kind = "fails"

    def __init__(self, at_s: float) -> None:
        self.at_s = at_s

    def reset(self, observation: Observation) -> None:
        pass

    def step(self, observation: Observation, period_s: float) -> Command:
        if observation.time_s >= self.at_s:
            raise RuntimeError("lost the encoder")
        return Command(u=np.zeros(4), signals={"t": np.array(observation.time_s)})


class _Blocks:
    def __init__(self) -> None:
        self.blocks: list[dict[str, Any]] = []

    def write_block(self, block: dict[str, Any]) -> None:
        self.blocks.append(block)


def test_a_failing_controller_keeps_the_same_samples_and_the_sinks_get_them_all() -> None:
    scenario = _scenario(duration_s=0.1)
    blocks, ref_blocks = _Blocks(), _Blocks()
    ref = run_loop(scenario, MujocoPlant(scenario), _FailsAt(0.05), [ref_blocks], fast=False)
    fast = run_loop(scenario, MujocoPlant(scenario), _FailsAt(0.05), [blocks])
    assert isinstance(ref.error, SimulationError) and "lost the encoder" in str(ref.error)
    assert_same_run(ref, fast)
    n = len(fast.trajectory)
    assert n == 250  # t = 0 .. 0.0498 s: the sample at 0.05 s raised
    # Blocks of BLOCK_SAMPLES, in order, the last one the samples before the failure.
    sizes = [len(b["time_s"]) for b in blocks.blocks]
    full, rest = divmod(n, BLOCK_SAMPLES)
    assert sizes == [BLOCK_SAMPLES] * full + ([rest] if rest else [])
    sent = np.concatenate([b["p"] for b in blocks.blocks])
    np.testing.assert_array_equal(sent, fast.trajectory.p)
    np.testing.assert_array_equal(np.concatenate([b["signals"]["t"] for b in blocks.blocks]),
                                  fast.trajectory.signals["t"])  # fmt: skip
    # The one sink protocol: both loops hand their sinks the same blocks.
    assert [len(b["time_s"]) for b in ref_blocks.blocks] == sizes
    for ours, theirs in zip(ref_blocks.blocks, blocks.blocks, strict=True):
        assert ours.keys() == theirs.keys()
        np.testing.assert_allclose(ours["p"], theirs["p"], rtol=0, atol=1e-9)
        assert ours["section"].shape == theirs["section"].shape
    assert blocks.blocks[0]["section"].shape[1:] == (scenario.sheet.n_strips + 1, 3)


def test_the_blocks_are_whole_but_short_at_the_end_of_a_run() -> None:
    """A complete run's blocks: whole blocks while two whole blocks of the run are left,
    then each half of what is left, the last at most two `TAIL_SAMPLES`: each block is at
    least a third of the one before it (the loop fills it while the writer writes that one,
    3-6x faster a sample, so the loop never waits for the writer) and the writer's last block
    is short (the run ends by waiting for it); every sample sent once, in order."""
    scenario = _scenario(duration_s=0.1)
    blocks = _Blocks()
    controller = build_controller(scenario, scenario.simulation.controller_convention)
    fast = run_loop(scenario, MujocoPlant(scenario), controller, [blocks])
    sizes = [len(b["time_s"]) for b in blocks.blocks]
    assert sum(sizes) == len(fast.trajectory) == 501
    assert sizes == _plan(501)  # the loop hands over what the rule says
    assert all(3 * b >= a for a, b in itertools.pairwise(sizes))
    assert sizes[-1] <= 2 * TAIL_SAMPLES
    np.testing.assert_array_equal(np.concatenate([b["time_s"] for b in blocks.blocks]),
                                  fast.trajectory.time_s)  # fmt: skip


def _plan(n: int) -> list[int]:
    sizes, left = [], n
    while left:
        sizes.append(block_samples(left))
        left -= sizes[-1]
    return sizes


def test_the_block_rule_keeps_the_loop_ahead_of_the_writer() -> None:
    """For any run length: every sample once, whole blocks first, each block at least a third
    of the one before, the last at most two `TAIL_SAMPLES` (what the run ends waiting for)."""
    for n in range(1, 4 * BLOCK_SAMPLES):
        sizes = _plan(n)
        assert sum(sizes) == n and all(0 < b <= BLOCK_SAMPLES for b in sizes), n
        assert all(3 * b >= a for a, b in itertools.pairwise(sizes)), (n, sizes)
        assert sizes[-1] <= 2 * TAIL_SAMPLES, (n, sizes)
        whole = [b for b in sizes if b == BLOCK_SAMPLES]
        assert sizes[: len(whole)] == whole, (n, sizes)


def test_the_recording_is_the_same_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """What the recorder writes from the compiled backend's run is byte-identical to what it
    writes from the reference backend's, and to what it writes without a writer process (in a
    daemonic pool worker, whose pool already uses every core)."""
    import twin.outputs.recording.writer as writer

    scenario = _scenario(duration_s=0.05)
    files = []
    for fast, daemon in ((False, False), (True, False), (True, True)):
        if daemon:
            worker = type("Worker", (), {"daemon": True})()
            monkeypatch.setattr(writer.multiprocessing, "current_process", lambda w=worker: w)
        path = tmp_path / f"fast-{fast}-{daemon}.mcap"
        with McapRecorder.for_scenario(path, scenario, "mujoco") as recorder:
            assert (recorder.writer_pid is None) == daemon
            run_mujoco(scenario, sinks=[recorder], fast=fast)
            recorder.close(None)
        files.append(path.read_bytes())
    assert files[0] == files[1] == files[2]


@pytest.mark.slow  # the shell settles for 12 s
def test_the_shell_sheet_runs_on_the_reference_path() -> None:
    from twin.core.errors import ModelError
    from twin.plants.backend import ReferenceBackend
    from twin.plants.mujoco.compiled import CompiledTwin

    scenario = _scenario(
        duration_s=0.002,
        **{"sheet.kind": "shell", "contact.creep": "solver", "simulation.integrator": "discrete"},
    )
    plant = MujocoPlant(scenario)
    with pytest.raises(ModelError, match="strip sheet"):
        CompiledTwin(plant)
    assert isinstance(plant.backend(fast=True), ReferenceBackend)  # the plant chooses
    controller = build_controller(scenario, scenario.simulation.controller_convention)
    assert run_loop(scenario, plant, controller).completed


# ------------------------------------------------- the period in one call (MuJoCo by address)
def test_the_data_layout_is_found_reads_back_and_a_wrong_one_is_refused() -> None:
    """The offsets of MjData's moving fields (`twin.plants.mujoco.raw.DataLayout`), found on
    the settled twin, read the bindings' views back after periods of the run (contacts and
    rows moved and resized); one offset off by a word is refused, naming MuJoCo's version."""
    import mujoco

    from twin.core.errors import ModelError
    from twin.plants.mujoco import raw
    from twin.plants.mujoco.compiled import CompiledTwin

    plant = MujocoPlant(_scenario())
    twin = CompiledTwin(plant)
    layout = raw.DataLayout.of(plant.model, plant.data)
    np.testing.assert_array_equal(layout.offsets, twin.layout_offsets)
    seen = set()
    for _ in range(40):
        twin.step(np.array([0.0, 0.0, 5.0, -5.0]))  # toe in: the contacts move
        layout.check(plant.data)
        seen.add((plant.data.ncon, plant.data.nefc))
    assert len(seen) > 1, seen  # checked at more than one size
    for name in (raw.O_NCON, raw.O_NEFC, raw.O_CONTACT, raw.O_EFC_R, raw.C_MU, raw.C_GEOM):
        wrong = layout.offsets.copy()
        wrong[name] += 8
        with pytest.raises(ModelError, match=f"MuJoCo {mujoco.__version__}"):
            raw.DataLayout(wrong).check(plant.data)


def test_a_period_in_one_call_is_the_python_ordered_period_to_the_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """`CompiledTwin.step` (one compiled call a period, MuJoCo's step called by address)
    against `step_from_python` (the same kernels and the bindings' mj_step2 and mj_step1,
    ordered from Python), which is also what the backend falls back to once MuJoCo's arena
    is half used (`ARENA_SHARE`, set to 0 here: every period), where MjData's layout is not
    found (a MuJoCo laid out otherwise) and where MuJoCo's library is not (not Linux's .so)."""
    import twin.plants.mujoco.compiled as compiled

    scenario = _scenario("paper-creep-robust", duration_s=0.1)
    calls = [0]
    real = compiled.period

    def counted(*args: Any) -> int:
        calls[0] += 1
        return int(real(*args))

    monkeypatch.setattr(compiled, "period", counted)
    one_call = run_mujoco(scenario)
    assert calls[0] == len(one_call.trajectory)  # every period (samples - 1), and warm_up's
    monkeypatch.setattr(compiled, "ARENA_SHARE", 0.0)
    calls[0] = 0
    ordered = run_mujoco(scenario)
    assert calls[0] == 0
    assert_same_run(ordered, one_call)
    monkeypatch.undo()
    monkeypatch.setattr(compiled, "period", counted)
    monkeypatch.setattr(compiled.raw.DataLayout, "for_data", classmethod(lambda cls, m, d: None))
    assert_same_run(run_mujoco(scenario), one_call)
    assert calls[0] == 0
    monkeypatch.undo()
    monkeypatch.setattr(compiled, "period", counted)

    def no_library() -> tuple[int, int]:
        raise compiled.ModelError("the MuJoCo library beside the bindings was not found")

    monkeypatch.setattr(compiled.raw, "step_functions", no_library)
    assert_same_run(run_mujoco(scenario), one_call)
    assert calls[0] == 0
